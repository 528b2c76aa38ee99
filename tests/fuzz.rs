//! Property tests of the three readers of user files: the price-file loader, the config parser
//! and the checkpoint reader. Each is fed random bytes and random well-formed-but-odd values,
//! and must answer with a value or with a bad-input error (the kind that makes the command line
//! exit with status 2) whose message is one line, and never panic.
//!
//! proptest catches a panic inside a property, shrinks the input and reports it, so a panic
//! shows up as a failed test with the smallest input that causes it. Failures are not persisted
//! to a regressions file (the repository holds none).

use a2c::config::{Config, PRESETS};
use a2c::market::file::{parse_iso_date, parse_prices};
use a2c::market::{load_folder, DateRange, LoadOptions};
use a2c::run::checkpoint::{METADATA_FILE, WEIGHTS_FILE};
use a2c::run::pendulum;
use a2c::Error;
use chrono::NaiveDate;
use proptest::prelude::*;
use proptest::test_runner::Config as ProptestConfig;
use std::path::PathBuf;
use std::sync::OnceLock;

/// `cases` cases (or as many as the environment variable `PROPTEST_CASES` says, for a deeper
/// search), a fixed seed so that every run of the suite tries the same inputs (set
/// `PROPTEST_RNG_SEED` to explore others), and no regressions file written into the repository
/// on failure.
fn cases(cases: u32) -> ProptestConfig {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|n| n.parse().ok())
        .unwrap_or(cases);
    let seed = std::env::var("PROPTEST_RNG_SEED")
        .ok()
        .and_then(|n| n.parse().ok())
        .unwrap_or(2026);
    ProptestConfig {
        cases,
        failure_persistence: None,
        rng_seed: proptest::test_runner::RngSeed::Fixed(seed),
        ..ProptestConfig::default()
    }
}

/// The error is the user's input (exit status 2), its message is one line and starts with
/// `origin` (a path, a file name or `--set`).
fn check_bad_input(e: &Error, origin: &str) -> Result<(), TestCaseError> {
    let message = e.to_string();
    prop_assert!(e.is_bad_input(), "not a bad-input error: {message}");
    prop_assert!(!message.contains('\n'), "more than one line: {message}");
    prop_assert!(
        message.starts_with(origin),
        "the message does not start with `{origin}`: {message}"
    );
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Price files
// ---------------------------------------------------------------------------------------------

/// Loader options that accept as much as possible, so that random files get far into the
/// loader: any date, a single price, a single stock.
fn permissive() -> LoadOptions {
    LoadOptions {
        range: DateRange {
            from: None,
            to: None,
        },
        price_column: None,
        min_stocks: 1,
        min_days: 1,
    }
}

/// Writes `files` (name, bytes) into a fresh folder and loads it with `options`; the result
/// must be a market or a bad-input error naming the folder.
fn load_files(files: &[(String, Vec<u8>)], options: &LoadOptions) -> Result<(), TestCaseError> {
    let dir = tempfile::tempdir().unwrap();
    for (name, bytes) in files {
        std::fs::write(dir.path().join(name), bytes).unwrap();
    }
    match load_folder(dir.path(), options) {
        Ok(loaded) => {
            let market = &loaded.market;
            prop_assert_eq!(market.returns().len(), market.n_days() * market.n_stocks());
            prop_assert!(market.dates().windows(2).all(|w| w[0] < w[1]));
        }
        Err(e) => check_bad_input(&e, &dir.path().display().to_string())?,
    }
    Ok(())
}

/// A date as a price file may spell it: mostly valid ISO dates from year 0 to 9999 (the far
/// future included), some invalid or differently written ones.
fn date_text() -> impl Strategy<Value = String> {
    prop_oneof![
        6 => (0i32..=9999, 1u32..=12, 1u32..=31)
            .prop_map(|(y, m, d)| format!("{y:04}-{m:02}-{d:02}")),
        1 => Just("9999-12-31".to_string()),
        1 => Just("0000-01-01".to_string()),
        1 => Just("10000-01-01".to_string()),
        1 => Just("2005-02-30".to_string()),
        1 => Just("2005-1-3".to_string()),
        1 => Just("3/1/2005".to_string()),
        1 => Just(String::new()),
        1 => "[0-9-]{10}",
        1 => "\\PC{0,12}",
    ]
}

/// A price as a file may spell it: mostly ordinary, now and then tiny, huge, zero, negative,
/// non-finite, or not a number at all (one odd price makes the whole file unusable, so they
/// are rare enough for many files to load).
fn price_text() -> impl Strategy<Value = String> {
    prop_oneof![
        100 => (1e-3f64..1e4).prop_map(|p| p.to_string()),
        1 => any::<f64>().prop_map(|p| p.to_string()),
        1 => prop::sample::select(vec![
            "1e308", "1e-308", "5e-324", "1e309", "0", "-0", "-1", "NaN", "nan", "inf",
            "-inf", "infinity", "0x10", "1,5", "\"12.5\"", "", " 7 ", "1e", "+3",
        ])
        .prop_map(String::from),
        1 => "\\PC{0,8}",
    ]
}

/// A header: a `Date` column and a price column under several spellings (either may be
/// missing), and other columns, in any order. Also says which column holds dates.
fn header() -> impl Strategy<Value = (Vec<String>, Option<usize>)> {
    let date = prop::option::weighted(
        0.9,
        prop::sample::select(vec!["Date", "date", " DATE ", "\"Date\""]),
    );
    let price = prop::option::weighted(
        0.9,
        prop::sample::select(vec!["Close", "close", "Adj Close", "\"Adj Close\"", "Open"]),
    );
    let others = prop::collection::vec(
        prop::sample::select(vec![
            "Open", "High", "Volume", "OpenInt", "", "Close", "Date",
        ]),
        0..3,
    );
    (date, price, others)
        .prop_flat_map(|(date, price, others)| {
            let mut columns: Vec<(bool, &str)> = others.into_iter().map(|c| (false, c)).collect();
            columns.extend(date.map(|d| (true, d)));
            columns.extend(price.map(|p| (false, p)));
            Just(columns).prop_shuffle()
        })
        .prop_map(|columns| {
            let date_at = columns.iter().position(|(is_date, _)| *is_date);
            (
                columns.into_iter().map(|(_, c)| c.to_string()).collect(),
                date_at,
            )
        })
}

/// The dates of a file's rows: mostly increasing from any day of years 0 to 9999 (running into
/// the far future, and past 9999-12-31), sometimes repeated or going back, sometimes replaced
/// by odd text.
fn row_dates(rows: usize) -> impl Strategy<Value = Vec<String>> {
    let gap = prop_oneof![200 => 1i64..5, 1 => Just(0i64), 1 => -3i64..0];
    let odd = prop::option::weighted(0.01, date_text());
    let start = prop_oneof![
        4 => (1990i32..2030, 1u32..=365),
        1 => (0i32..=9999, 1u32..=365),
        1 => (9999i32..=9999, 330u32..=365),
    ]
    .prop_map(|(y, d)| NaiveDate::from_yo_opt(y, d).unwrap_or(NaiveDate::MIN));
    (start, prop::collection::vec((gap, odd), rows)).prop_map(|(mut day, steps)| {
        steps
            .into_iter()
            .map(|(gap, odd)| {
                day = day
                    .checked_add_signed(chrono::TimeDelta::days(gap))
                    .unwrap_or(day);
                odd.unwrap_or_else(|| day.format("%Y-%m-%d").to_string())
            })
            .collect()
    })
}

/// A well-formed-but-odd price file: a header, then rows with a date (see [`row_dates`]) in
/// the date column and a price (see [`price_text`]) in every other, now and then a field too
/// few or too many, joined with `\n` or `\r\n`, perhaps after a byte-order mark.
fn price_file() -> impl Strategy<Value = Vec<u8>> {
    (header(), 0usize..40, any::<bool>(), any::<bool>()).prop_flat_map(
        |((columns, date_at), rows, crlf, bom)| {
            let width = columns.len();
            let fields = prop::collection::vec(prop::collection::vec(price_text(), width), rows);
            let miscount = prop::collection::vec(prop::option::weighted(0.03, any::<bool>()), rows);
            (row_dates(rows), fields, miscount).prop_map(move |(dates, fields, miscount)| {
                let mut lines = vec![columns.join(",")];
                for ((date, mut row), miscount) in dates.into_iter().zip(fields).zip(miscount) {
                    if let Some(i) = date_at {
                        row[i] = date;
                    }
                    match miscount {
                        Some(true) => row.push("1".into()),
                        Some(false) => drop(row.pop()),
                        None => {}
                    }
                    lines.push(row.join(","));
                }
                let end = if crlf { "\r\n" } else { "\n" };
                let mut bytes = if bom {
                    "\u{feff}".as_bytes().to_vec()
                } else {
                    vec![]
                };
                bytes.extend_from_slice(lines.join(end).as_bytes());
                bytes
            })
        },
    )
}

/// A file name: mostly price files by their extension, some hidden or other files.
fn file_name() -> impl Strategy<Value = String> {
    let extension = prop_oneof![
        8 => prop::sample::select(vec![".csv", ".txt", ".CSV", ".us.txt"]),
        1 => prop::sample::select(vec![".md", "", ".csv.bak"]),
    ];
    (
        "[A-Za-z0-9][A-Za-z0-9._ -]{0,10}",
        extension,
        prop::bool::weighted(0.1),
    )
        .prop_map(|(stem, ext, hidden)| format!("{}{stem}{ext}", if hidden { "." } else { "" }))
}

/// A range of days, each end missing or anywhere in years 0 to 9999 (mostly near the dates
/// the files hold), `from` after `to` included.
fn date_range() -> impl Strategy<Value = DateRange> {
    let year = prop_oneof![4 => 1990i32..2030, 1 => 0i32..=9999];
    let day = prop::option::weighted(
        0.5,
        (year, 1u32..=365)
            .prop_map(|(y, d)| NaiveDate::from_yo_opt(y, d).unwrap_or(NaiveDate::MIN)),
    );
    (day.clone(), day).prop_map(|(from, to)| DateRange { from, to })
}

/// Options: any range, mostly the default price column (else one that may be missing), and
/// from zero to a few stocks and zero to many days required.
fn load_options() -> impl Strategy<Value = LoadOptions> {
    (
        date_range(),
        prop::option::weighted(
            0.3,
            prop::sample::select(vec!["Close", "Adj Close", "Open", "Date", "Missing", ""]),
        ),
        0usize..3,
        prop_oneof![4 => 0usize..5, 1 => 0usize..150],
    )
        .prop_map(|(range, column, min_stocks, min_days)| LoadOptions {
            range,
            price_column: column.map(String::from),
            min_stocks,
            min_days,
        })
}

proptest! {
    #![proptest_config(cases(256))]

    /// Random bytes are parsed as a price file without a panic, and a problem is one line.
    #[test]
    fn random_bytes_never_panic_the_price_parser(bytes in prop::collection::vec(any::<u8>(), 0..1024)) {
        for column in [None, Some("Close"), Some("Date")] {
            if let Err(problem) = parse_prices(&bytes, "X", column) {
                prop_assert!(!problem.0.contains('\n'), "more than one line: {}", problem.0);
            }
        }
    }

    /// Random text and text made of date-like characters never panic the strict date parser,
    /// and whatever it accepts prints back as itself.
    #[test]
    fn random_text_never_panics_the_date_parser(text in prop_oneof!["\\PC{0,12}", "[0-9-]{8,12}"]) {
        if let Some(date) = parse_iso_date(&text) {
            prop_assert_eq!(format!("{}", date.format("%Y-%m-%d")), text);
        }
    }
}

proptest! {
    #![proptest_config(cases(96))]

    /// A folder holding one file of random bytes gives a market or a bad-input error.
    #[test]
    fn a_file_of_random_bytes_never_panics_the_folder_loader(
        bytes in prop::collection::vec(any::<u8>(), 0..1024),
    ) {
        load_files(&[("X.csv".into(), bytes)], &permissive())?;
    }

    /// Folders of odd but well-formed price files (odd dates, prices, headers, line ends, file
    /// names), loaded with odd options (any date range, `from` after `to`, any price column,
    /// zero or many required stocks and days), give a market or a bad-input error.
    #[test]
    fn odd_price_files_and_options_never_panic_the_folder_loader(
        files in prop::collection::vec((file_name(), price_file()), 0..5),
        options in load_options(),
    ) {
        load_files(&files, &options)?;
    }
}

// ---------------------------------------------------------------------------------------------
// Config files and overrides
// ---------------------------------------------------------------------------------------------

/// Every key a config knows, plus near misses.
fn config_key() -> impl Strategy<Value = String> {
    let known: Vec<String> = toml::Table::try_from(Config::preset("book").unwrap())
        .unwrap()
        .keys()
        .cloned()
        .chain(["solve_threshold".into(), "target_eval_return".into()])
        .collect();
    prop_oneof![
        8 => prop::sample::select(known),
        1 => "[a-z_]{1,20}",
        1 => Just("gama".to_string()),
    ]
}

/// A TOML value as text: huge and negative integers (some beyond 64 bits), NaN, infinities,
/// tiny and huge floats, booleans, strings (bare words too, which `--set` reads as strings),
/// dates, and arrays and inline tables of all of these.
///
/// Strings never hold a line break: the parser echoes a bad value as it was written, so a
/// multi-line string gives a message of several lines (a known fault, see
/// `robustness::text_echoed_in_config_messages_stays_on_one_line`).
fn toml_value() -> impl Strategy<Value = String> {
    let leaf = prop_oneof![
        any::<i64>().prop_map(|i| i.to_string()),
        (0u64..20).prop_map(|i| i.to_string()),
        any::<f64>().prop_map(|f| format!("{f:?}")),
        (0.0f64..1.5).prop_map(|f| format!("{f:?}")),
        prop::sample::select(vec![
            "nan",
            "+nan",
            "-nan",
            "inf",
            "+inf",
            "-inf",
            "1e308",
            "-1e308",
            "1e309",
            "5e-324",
            "0",
            "-0",
            "-1",
            "1",
            "0.0",
            "-0.0",
            "9223372036854775807",
            "-9223372036854775808",
            "9223372036854775808",
            "18446744073709551615",
            "99999999999999999999",
            "1_000",
            "0x10",
            "0o7",
            "0b1",
            "true",
            "false",
            "\"\"",
            "\"book\"",
            "\"a2c\"",
            "\"exact\"",
            "\"v0\"",
            "\"log_std\"",
            "\"rmsprop\"",
            "\"linear\"",
            "exact",
            "fast",
            "1979-05-27",
            "1979-05-27T07:32:00Z",
            "07:32:00",
        ])
        .prop_map(String::from),
        "\\PC{0,10}".prop_map(|s| format!("{s:?}")),
    ];
    leaf.prop_recursive(3, 24, 6, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..6).prop_map(|v| format!("[{}]", v.join(", "))),
            prop::collection::vec(("[a-z_]{1,8}", inner), 0..4).prop_map(|v| {
                let pairs: Vec<String> = v.iter().map(|(k, x)| format!("{k} = {x}")).collect();
                format!("{{ {} }}", pairs.join(", "))
            }),
        ]
    })
}

/// A TOML document of assignments of odd values to known and unknown keys, some of them inside
/// `[table]` sections, with blank lines and comments.
fn toml_document() -> impl Strategy<Value = String> {
    let line = prop_oneof![
        8 => (config_key(), toml_value()).prop_map(|(k, v)| format!("{k} = {v}")),
        1 => config_key().prop_map(|k| format!("[{k}]")),
        1 => Just("# a comment".to_string()),
        1 => Just(String::new()),
    ];
    prop::collection::vec(line, 0..8).prop_map(|lines| lines.join("\n"))
}

/// The preset named by `index` (book, a2c or a3c).
fn preset(index: usize) -> Config {
    Config::preset(PRESETS[index % PRESETS.len()].0).unwrap()
}

/// A config that was accepted on top of preset `which` is valid and survives being written
/// and read back onto that preset unchanged.
fn check_accepted(config: &Config, which: usize) -> Result<(), TestCaseError> {
    prop_assert!(config.validate("check").is_ok());
    let again = preset(which)
        .merge_toml(&config.to_toml(), "again.toml")
        .ok();
    prop_assert_eq!(again.as_ref(), Some(config));
    Ok(())
}

proptest! {
    #![proptest_config(cases(256))]

    /// Random text (from random bytes, decoded lossily) given as a config file is a config or
    /// a bad-input error naming the file.
    #[test]
    fn random_text_never_panics_the_config_parser(
        bytes in prop::collection::vec(any::<u8>(), 0..512),
        which in 0usize..3,
    ) {
        let text = String::from_utf8_lossy(&bytes);
        match preset(which).merge_toml(&text, "fuzz.toml") {
            Ok(config) => check_accepted(&config, which)?,
            Err(e) => check_bad_input(&e, "fuzz.toml")?,
        }
    }

    /// TOML documents that assign odd values (huge numbers, NaN, infinities, negatives,
    /// strings, arrays, nested tables) to known and unknown keys are a valid config or a
    /// bad-input error naming the file.
    #[test]
    fn odd_toml_values_never_panic_the_config_parser(text in toml_document(), which in 0usize..3) {
        match preset(which).merge_toml(&text, "fuzz.toml") {
            Ok(config) => check_accepted(&config, which)?,
            Err(e) => check_bad_input(&e, "fuzz.toml")?,
        }
    }

    /// Chains of `--set KEY=VALUE` overrides with odd values, odd spacing, missing `=` and
    /// unknown keys are a valid config or a bad-input error naming the override.
    #[test]
    fn odd_overrides_never_panic_the_config_parser(
        overrides in prop::collection::vec(
            prop_oneof![
                8 => (config_key(), toml_value(), prop::sample::select(vec!["=", " = ", "==", "=\t"]))
                    .prop_map(|(k, v, eq)| format!("{k}{eq}{v}")),
                1 => config_key(),
                1 => "\\PC{0,20}",
            ],
            1..5,
        ),
        which in 0usize..3,
    ) {
        let mut config = preset(which);
        for assignment in &overrides {
            match config.apply_override(assignment) {
                Ok(next) => {
                    check_accepted(&next, which)?;
                    config = next;
                }
                Err(e) => check_bad_input(&e, "--set ")?,
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Checkpoints
// ---------------------------------------------------------------------------------------------

/// A valid checkpoint's two files, written once by a short run: the book preset, and the a2c
/// preset with observation statistics (which the weights file then also holds).
struct Valid {
    metadata: Vec<u8>,
    weights: Vec<u8>,
}

fn valid_checkpoints() -> &'static [Valid; 2] {
    static VALID: OnceLock<[Valid; 2]> = OnceLock::new();
    VALID.get_or_init(|| {
        let book = Config::preset("book")
            .and_then(|c| c.apply_override("max_episodes=1"))
            .unwrap();
        let a2c = Config::preset("a2c")
            .and_then(|c| c.apply_override("max_steps=64"))
            .and_then(|c| c.apply_override("normalize_observations=true"))
            .unwrap();
        [book, a2c].map(|config| {
            let dir = tempfile::tempdir().unwrap();
            a2c::run::train_pendulum(&config, dir.path(), |_| {}, |_| {}).unwrap();
            let read = |name: &str| std::fs::read(dir.path().join(name)).unwrap();
            let valid = Valid {
                metadata: read(METADATA_FILE),
                weights: read(WEIGHTS_FILE),
            };
            assert!(pendulum::load(dir.path()).is_ok(), "the fixture loads");
            valid
        })
    })
}

/// Writes the given checkpoint files (`None`: absent) into a fresh folder and loads it by the
/// folder, the metadata file and the weights file: each must give a checkpoint or a bad-input
/// error naming the folder.
fn load_checkpoint(metadata: Option<&[u8]>, weights: Option<&[u8]>) -> Result<(), TestCaseError> {
    let dir = tempfile::tempdir().unwrap();
    if let Some(bytes) = metadata {
        std::fs::write(dir.path().join(METADATA_FILE), bytes).unwrap();
    }
    if let Some(bytes) = weights {
        std::fs::write(dir.path().join(WEIGHTS_FILE), bytes).unwrap();
    }
    let paths: [PathBuf; 3] = [
        dir.path().to_path_buf(),
        dir.path().join(METADATA_FILE),
        dir.path().join(WEIGHTS_FILE),
    ];
    for path in &paths {
        if let Err(e) = pendulum::load(path) {
            check_bad_input(&e, &dir.path().display().to_string())?;
        }
    }
    Ok(())
}

/// A change to a file's bytes: flip bytes, cut the file short, or insert bytes.
#[derive(Debug, Clone)]
enum Damage {
    /// Set the byte at each (fraction of the length) to the value.
    Flip(Vec<(f64, u8)>),
    /// Keep this fraction of the file.
    Truncate(f64),
    /// Insert these bytes at this fraction of the length.
    Insert(f64, Vec<u8>),
}

fn damage() -> impl Strategy<Value = Damage> {
    // At most four flips: enough to hit every field, too few to write a network size that
    // cannot be allocated (see `robustness::a_checkpoint_with_a_huge_hidden_layer_is_refused`).
    prop_oneof![
        4 => prop::collection::vec((0.0f64..1.0, any::<u8>()), 1..5).prop_map(Damage::Flip),
        2 => (0.0f64..1.0).prop_map(Damage::Truncate),
        1 => (0.0f64..1.0, prop::collection::vec(any::<u8>(), 1..8))
            .prop_map(|(at, b)| Damage::Insert(at, b)),
    ]
}

fn apply(damage: &Damage, bytes: &[u8]) -> Vec<u8> {
    let at = |f: f64| ((f * bytes.len() as f64) as usize).min(bytes.len());
    let mut out = bytes.to_vec();
    match damage {
        Damage::Flip(flips) => {
            for (f, b) in flips {
                if let Some(byte) = out.get_mut(at(*f)) {
                    *byte = *b;
                }
            }
        }
        Damage::Truncate(f) => out.truncate(at(*f)),
        Damage::Insert(f, extra) => {
            let i = at(*f);
            out.splice(i..i, extra.iter().copied());
        }
    }
    out
}

/// An odd JSON value for a metadata field.
fn odd_json() -> impl Strategy<Value = serde_json::Value> {
    use serde_json::{json, Value};
    prop_oneof![
        any::<i64>().prop_map(Value::from),
        any::<u64>().prop_map(Value::from),
        any::<f64>()
            .prop_filter("JSON has no NaN or infinity", |f| f.is_finite())
            .prop_map(Value::from),
        prop::sample::select(vec![
            json!(null),
            json!(true),
            json!(0),
            json!(-1),
            json!(1),
            json!(2),
            json!(u64::MAX),
            json!(i64::MIN),
            json!(1e308),
            json!(-1e308),
            json!(5e-324),
            json!(0.5),
            json!(""),
            json!("pendulum"),
            json!("a2c-checkpoint"),
            json!("checkpoint.safetensors"),
            json!("checkpoint.json"),
            json!(".."),
            json!("../checkpoint.safetensors"),
            json!([]),
            json!([1, 2]),
            json!({}),
            json!({"kind": "pendulum"}),
        ]),
        "\\PC{0,12}".prop_map(Value::from),
    ]
}

/// The metadata fields that can be changed at random. `config.hidden_layers` is left out on
/// purpose: a huge layer size makes the reader try to allocate the network and abort the whole
/// process (see `robustness::a_checkpoint_with_a_huge_hidden_layer_is_refused`), which no
/// property can catch; its other damage is covered by the flips.
const FIELDS: &[&str] = &[
    "/format",
    "/format_version",
    "/a2c_version",
    "/env_id",
    "/env",
    "/env/kind",
    "/env/settings",
    "/env/settings/g",
    "/env/settings/version",
    "/env/max_episode_steps",
    "/observation_size",
    "/action_size",
    "/action_bound",
    "/weights_file",
    "/config",
    "/config/algorithm",
    "/config/seed",
    "/config/gamma",
    "/config/actor_lr",
    "/config/policy_spread",
    "/config/squash_mean",
    "/config/normalize_observations",
    "/config/observation_clip",
    "/config/log_std_init",
    "/config/solve_threshold",
    "/progress",
    "/progress/steps",
    "/progress/last_rolling_mean",
];

/// An edit of the metadata: set a field, remove it, or add an unknown one.
#[derive(Debug, Clone)]
enum Edit {
    Set(&'static str, serde_json::Value),
    Remove(&'static str),
    Add(String, serde_json::Value),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        6 => (prop::sample::select(FIELDS), odd_json()).prop_map(|(f, v)| Edit::Set(f, v)),
        2 => prop::sample::select(FIELDS).prop_map(Edit::Remove),
        1 => ("[a-z_]{1,10}", odd_json()).prop_map(|(k, v)| Edit::Add(k, v)),
    ]
}

fn apply_edit(edit: &Edit, meta: &mut serde_json::Value) {
    match edit {
        Edit::Set(pointer, value) => {
            if let Some(field) = meta.pointer_mut(pointer) {
                *field = value.clone();
            }
        }
        Edit::Remove(pointer) => {
            let (parent, key) = pointer.rsplit_once('/').unwrap();
            if let Some(serde_json::Value::Object(map)) = meta.pointer_mut(parent) {
                map.remove(key);
            }
        }
        Edit::Add(key, value) => {
            if let serde_json::Value::Object(map) = meta {
                map.insert(key.clone(), value.clone());
            }
        }
    }
}

proptest! {
    #![proptest_config(cases(128))]

    /// Random bytes as the metadata file, the weights file or both (the other absent, or
    /// valid) give a checkpoint or a bad-input error.
    #[test]
    fn random_bytes_never_panic_the_checkpoint_reader(
        bytes in prop::collection::vec(any::<u8>(), 0..2048),
        which in 0usize..4,
        fixture in 0usize..2,
    ) {
        let valid = &valid_checkpoints()[fixture];
        match which {
            0 => load_checkpoint(Some(&bytes), None)?,
            1 => load_checkpoint(Some(&bytes), Some(&valid.weights))?,
            2 => load_checkpoint(Some(&valid.metadata), Some(&bytes))?,
            _ => load_checkpoint(Some(&bytes), Some(&bytes))?,
        }
    }

    /// Random bytes that start like a safetensors file (a header length, then a JSON header
    /// naming tensors with random dtypes, shapes and offsets) beside valid metadata give a
    /// checkpoint or a bad-input error.
    #[test]
    fn random_safetensors_headers_never_panic_the_checkpoint_reader(
        tensors in prop::collection::vec((
            prop::sample::select(vec![
                "actor.hidden.0.weight", "actor.hidden.0.bias", "actor.mean.weight",
                "critic.value.bias", "observation_normalizer.mean", "other",
            ]),
            prop::sample::select(vec![
                "F32", "F64", "F16", "BF16", "I64", "U8", "U32", "BOOL", "F8_E4M3", "X",
            ]),
            prop::collection::vec(0usize..40, 0..3),
            0usize..2000,
            0usize..2000,
        ), 0..6),
        length_delta in -4i64..4,
        data in prop::collection::vec(any::<u8>(), 0..1500),
        fixture in 0usize..2,
    ) {
        let entries: Vec<String> = tensors
            .iter()
            .map(|(name, dtype, shape, a, b)| {
                format!(r#""{name}":{{"dtype":"{dtype}","shape":{shape:?},"data_offsets":[{a},{b}]}}"#)
            })
            .collect();
        let header = format!("{{{}}}", entries.join(","));
        let length = (header.len() as i64 + length_delta).max(0) as u64;
        let mut bytes = length.to_le_bytes().to_vec();
        bytes.extend_from_slice(header.as_bytes());
        bytes.extend_from_slice(&data);
        load_checkpoint(Some(&valid_checkpoints()[fixture].metadata), Some(&bytes))?;
    }

    /// A valid checkpoint with a few bytes flipped, cut short or inserted, in its metadata, its
    /// weights or both, gives a checkpoint or a bad-input error.
    #[test]
    fn damaged_valid_checkpoints_never_panic_the_checkpoint_reader(
        metadata_damage in prop::option::of(damage()),
        weights_damage in prop::option::of(damage()),
        fixture in 0usize..2,
    ) {
        let valid = &valid_checkpoints()[fixture];
        let metadata = metadata_damage.map_or(valid.metadata.clone(), |d| apply(&d, &valid.metadata));
        let weights = weights_damage.map_or(valid.weights.clone(), |d| apply(&d, &valid.weights));
        load_checkpoint(Some(&metadata), Some(&weights))?;
    }

    /// Valid metadata with fields set to odd values (huge, negative, fractional, wrong types,
    /// null, paths), removed, or unknown ones added, gives a checkpoint or a bad-input error.
    #[test]
    fn odd_metadata_values_never_panic_the_checkpoint_reader(
        edits in prop::collection::vec(edit(), 1..4),
        fixture in 0usize..2,
    ) {
        let valid = &valid_checkpoints()[fixture];
        let mut meta: serde_json::Value = serde_json::from_slice(&valid.metadata).unwrap();
        for e in &edits {
            apply_edit(e, &mut meta);
        }
        let text = serde_json::to_vec_pretty(&meta).unwrap();
        load_checkpoint(Some(&text), Some(&valid.weights))?;
    }
}

/// The fixture checkpoints themselves load, through each of the three paths that name them.
#[test]
fn the_valid_checkpoints_load_by_folder_metadata_and_weights() {
    for valid in valid_checkpoints() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join(METADATA_FILE), &valid.metadata).unwrap();
        std::fs::write(dir.path().join(WEIGHTS_FILE), &valid.weights).unwrap();
        for path in [
            dir.path().to_path_buf(),
            dir.path().join(METADATA_FILE),
            dir.path().join(WEIGHTS_FILE),
        ] {
            let loaded = pendulum::load(&path).unwrap();
            assert_eq!(loaded.path, dir.path().join(METADATA_FILE));
        }
    }
}
