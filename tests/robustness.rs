//! Bad input of every kind a user controls, through the binary: config files, command-line
//! values, price folders and checkpoints. Each case must end with exit status 2, one line on
//! stderr naming the file (and line or field) or the argument, no panic, nothing on stdout, and
//! no output file or run folder left behind.
//!
//! The cases `tests/cli.rs` already covers (an unknown `--set` key, `--set gamma=2`, a negative
//! `actor_lr` in a file, `eval --episodes 0`, a half-truncated or garbage weights file, a wrong
//! format version, mismatched shapes, NaN weights, ...) are not repeated here.
//!
//! Tests marked `#[ignore = "BUG: ..."]` pin down faults found while writing this file; each
//! passes once the fault is fixed (`cargo test --test robustness -- --ignored` lists them).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

/// Runs the binary with `args` from the system's temporary folder, so that nothing it might
/// write by a relative path (a default `runs/` folder, a core dump) lands in the repository.
fn a2c(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_a2c"))
        .current_dir(std::env::temp_dir())
        .args(args)
        .output()
        .expect("the binary runs")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// `path` as a command-line argument.
fn arg(path: &Path) -> &str {
    path.to_str().expect("temporary paths are UTF-8")
}

/// Status 2, nothing on stdout, no panic, and exactly one line on stderr, which is an
/// `error: ` line holding every one of `needles`.
fn check_bad_input(o: &Output, needles: &[&str]) -> Result<(), String> {
    let err = text(&o.stderr);
    let lines: Vec<&str> = err.lines().collect();
    let problem = if o.status.code() != Some(2) {
        format!("exit status {:?}, not 2", o.status.code())
    } else if err.contains("panicked") {
        "a panic".into()
    } else if !o.stdout.is_empty() {
        format!("output on stdout: {}", text(&o.stdout))
    } else if lines.len() != 1 {
        format!("{} lines on stderr, not 1", lines.len())
    } else if !err.starts_with("error: ") {
        "stderr does not start with `error: `".into()
    } else if let Some(missing) = needles.iter().find(|n| !err.contains(*n)) {
        format!("`{missing}` is not in the message")
    } else {
        return Ok(());
    };
    Err(format!(
        "{problem}; stderr ({} bytes): {}",
        err.len(),
        cut(&err)
    ))
}

/// Like [`check_bad_input`], but lines before the last one (warnings) are allowed: status 2,
/// nothing on stdout, no panic, and the last line of stderr is an `error: ` line holding
/// every one of `needles`.
fn check_refused(o: &Output, needles: &[&str]) -> Result<(), String> {
    let err = text(&o.stderr);
    let last = err.lines().last().unwrap_or_default();
    let problem = if o.status.code() != Some(2) {
        format!("exit status {:?}, not 2", o.status.code())
    } else if err.contains("panicked") {
        "a panic".into()
    } else if !o.stdout.is_empty() {
        format!("output on stdout: {}", text(&o.stdout))
    } else if !last.starts_with("error: ") {
        "the last line of stderr is not an `error: ` line".into()
    } else if let Some(missing) = needles.iter().find(|n| !last.contains(*n)) {
        format!("`{missing}` is not in the error line")
    } else {
        return Ok(());
    };
    Err(format!(
        "{problem}; stderr ({} bytes): {}",
        err.len(),
        cut(&err)
    ))
}

/// Like [`check_bad_input`], for values the argument parser (clap) refuses: the first line of
/// stderr holds the needles, and clap may add its list of possible values and its usual
/// `For more information, try '--help'.` hint below it (see `parser_errors_are_one_line`).
fn check_parser_refused(o: &Output, needles: &[&str]) -> Result<(), String> {
    let err = text(&o.stderr);
    let first = err.lines().next().unwrap_or_default();
    let rest_is_hint = err.lines().skip(1).all(|l| {
        l.trim().is_empty()
            || l == "For more information, try '--help'."
            || l.starts_with("  [possible values: ")
    });
    let problem = if o.status.code() != Some(2) {
        format!("exit status {:?}, not 2", o.status.code())
    } else if err.contains("panicked") {
        "a panic".into()
    } else if !o.stdout.is_empty() {
        format!("output on stdout: {}", text(&o.stdout))
    } else if !first.starts_with("error: ") {
        "stderr does not start with `error: `".into()
    } else if let Some(missing) = needles.iter().find(|n| !first.contains(*n)) {
        format!("`{missing}` is not in the first line")
    } else if !rest_is_hint {
        "more than clap's hint follows the first line".into()
    } else {
        return Ok(());
    };
    Err(format!(
        "{problem}; stderr ({} bytes): {}",
        err.len(),
        cut(&err)
    ))
}

/// The first 600 characters of `s`, for failure messages.
fn cut(s: &str) -> String {
    match s.char_indices().nth(600) {
        Some((i, _)) => format!("{}... (cut)", &s[..i]),
        None => s.to_string(),
    }
}

/// Panics with every failure of a table of cases, one per line, if there is any.
fn report(failures: Vec<String>) {
    assert!(
        failures.is_empty(),
        "{} case(s) failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// Runs `a2c train pendulum ARGS --out DIR` with a fresh `DIR` inside `tmp`, checks the
/// outcome with `check`, and checks that no run folder was created.
fn train_refused(
    tmp: &Path,
    args: &[&str],
    check: impl Fn(&Output) -> Result<(), String>,
) -> Result<(), String> {
    let out = tmp.join("run");
    let mut line = vec!["train", "pendulum"];
    line.extend_from_slice(args);
    line.extend_from_slice(&["--out", arg(&out)]);
    let result = check(&a2c(&line));
    let left = out.exists();
    if left {
        std::fs::remove_dir_all(&out).unwrap();
    }
    result.and_then(|()| match left {
        true => Err(format!("the run folder {} was left behind", out.display())),
        false => Ok(()),
    })
}

// ---------------------------------------------------------------------------------------------
// Config files
// ---------------------------------------------------------------------------------------------

/// Every kind of bad value in a `--config` file (unknown keys with and without a near match,
/// wrong types, out-of-range numbers, TOML syntax errors) is refused before any run folder
/// exists, with one line naming the file, the line, the key and what was expected.
#[test]
fn bad_config_files_are_refused_with_file_line_key_and_expectation() {
    let cases: &[(&str, &str, &[&str])] = &[
        (
            "unknown key, near a known one",
            "seed = 1\nentropy_cof = 0.1\n",
            &[
                "cfg.toml, line 2:",
                "unknown key `entropy_cof`",
                "did you mean `entropy_coef`?",
            ],
        ),
        (
            "unknown key, near no known one",
            "zzzzzzzzzz = 1\n",
            &[
                "cfg.toml, line 1:",
                "unknown key `zzzzzzzzzz`",
                "the keys are: actor_lr, adam_beta1",
            ],
        ),
        (
            "a table section",
            "seed = 1\n[network]\nhidden = 1\n",
            &["cfg.toml", "unknown key `network`"],
        ),
        (
            "string for a list",
            "hidden_layers = \"big\"\n",
            &[
                "cfg.toml, line 1:",
                "`hidden_layers`",
                "expected a sequence",
            ],
        ),
        (
            "fraction for a whole number",
            "seed = 1.5\n",
            &["cfg.toml, line 1:", "`seed`", "expected u64"],
        ),
        (
            "quoted number",
            "gamma = \"0.9\"\n",
            &["cfg.toml, line 1:", "`gamma`", "expected f64"],
        ),
        (
            "number for a boolean",
            "normalize_advantage = 1\n",
            &["`normalize_advantage`", "expected a boolean"],
        ),
        (
            "negative learning rate",
            "critic_lr = -0.001\n",
            &[
                "cfg.toml, line 1:",
                "`critic_lr` = -0.001",
                "expected a finite number > 0",
            ],
        ),
        (
            "zero learning rate",
            "actor_lr = 0\n",
            &["`actor_lr` = 0", "> 0"],
        ),
        (
            "infinite learning rate",
            "actor_lr = inf\n",
            &["`actor_lr` = inf", "finite"],
        ),
        ("gamma = 0", "gamma = 0\n", &["`gamma` = 0", "(0, 1]"]),
        (
            "gamma just above 1",
            "seed = 2\ngamma = 1.0000001\n",
            &["cfg.toml, line 2:", "`gamma` = 1.0000001", "(0, 1]"],
        ),
        (
            "negative gamma",
            "gamma = -0.5\n",
            &["`gamma` = -0.5", "(0, 1]"],
        ),
        ("NaN gamma", "gamma = nan\n", &["`gamma` = NaN", "(0, 1]"]),
        (
            "zero environments",
            "n_envs = 0\n",
            &[
                "cfg.toml, line 1:",
                "`n_envs` = 0",
                "a whole number from 1 to",
            ],
        ),
        (
            "negative environments",
            "n_envs = -1\n",
            &["`n_envs` = -1", "expected usize"],
        ),
        (
            "no hidden layer",
            "hidden_layers = []\n",
            &[
                "cfg.toml, line 1:",
                "`hidden_layers` = []",
                "a non-empty list of whole numbers >= 1",
            ],
        ),
        (
            "a hidden layer of zero units",
            "hidden_layers = [64, 0]\n",
            &["`hidden_layers` = [64, 0]", "non-empty list"],
        ),
        (
            "a negative hidden layer",
            "hidden_layers = [64, -1]\n",
            &["`hidden_layers`", "expected usize"],
        ),
        (
            "batch larger than the replay deque",
            "replay_capacity = 10\nbatch_size = 20\n",
            &["`batch_size` = 20", "at most replay_capacity (10)"],
        ),
        (
            "Adam beta of 1",
            "adam_beta1 = 1\n",
            &["`adam_beta1` = 1", "[0, 1)"],
        ),
        (
            "unknown algorithm",
            "algorithm = \"sac\"\n",
            &[
                "`algorithm` = \"sac\"",
                "unknown variant `sac`",
                "`book`",
                "`ppo`",
            ],
        ),
        (
            "unknown log density",
            "log_density = \"weird\"\n",
            &["unknown variant `weird`", "`pdf_plus_epsilon`"],
        ),
        (
            "infinite solve threshold",
            "solve_threshold = inf\n",
            &["`solve_threshold` = inf", "finite"],
        ),
        (
            "integer beyond 64 bits",
            "max_steps = 99999999999999999999\n",
            &["cfg.toml, line 1:", "not valid TOML"],
        ),
        (
            "TOML syntax error",
            "seed = 1\ngamma = 0.9 0.8\n",
            &["cfg.toml, line 2:", "not valid TOML"],
        ),
        (
            "unquoted string",
            "log_density = exact\n",
            &["cfg.toml, line 1:", "not valid TOML", "quoted"],
        ),
        (
            "unclosed array",
            "seed = 1\n\n\nhidden_layers = [64,\n",
            &["cfg.toml, line 4:", "not valid TOML"],
        ),
    ];
    let tmp = tempfile::tempdir().unwrap();
    let cfg = tmp.path().join("cfg.toml");
    let mut failures = Vec::new();
    for (name, contents, needles) in cases {
        std::fs::write(&cfg, contents).unwrap();
        let args = ["--episodes", "1", "--config", arg(&cfg)];
        if let Err(e) = train_refused(tmp.path(), &args, |o| check_bad_input(o, needles)) {
            failures.push(format!("{name}: {e}"));
        }
    }
    report(failures);
}

/// A config file that is not UTF-8, does not exist or is a folder is refused with one line
/// naming it, and no run folder is created.
#[test]
fn unreadable_config_files_are_refused_naming_the_file() {
    let tmp = tempfile::tempdir().unwrap();
    let latin1 = tmp.path().join("latin1.toml");
    std::fs::write(&latin1, b"seed = 1\n# caf\xe9\n").unwrap();
    let missing = tmp.path().join("missing.toml");
    let folder = tmp.path().join("folder.toml");
    std::fs::create_dir(&folder).unwrap();
    let cases: [(&Path, &[&str]); 3] = [
        (&latin1, &["latin1.toml: is not UTF-8 text"]),
        (&missing, &["missing.toml: cannot be read"]),
        (&folder, &["folder.toml: cannot be read"]),
    ];
    let mut failures = Vec::new();
    for (path, needles) in cases {
        let args = ["--config", arg(path)];
        if let Err(e) = train_refused(tmp.path(), &args, |o| check_bad_input(o, needles)) {
            failures.push(format!("{}: {e}", path.display()));
        }
    }
    report(failures);
}

/// A TOML error on the third line is reported on the third line, also when the error starts
/// at the line's first column (a duplicate key, a key-less `=`).
#[test]
fn toml_syntax_errors_at_the_start_of_a_line_name_that_line() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = tmp.path().join("cfg.toml");
    let mut failures = Vec::new();
    for contents in [
        "seed = 1\ngamma = 0.9\ngamma = 0.8\n",
        "seed = 1\ngamma = 0.9\n= 3\n",
    ] {
        std::fs::write(&cfg, contents).unwrap();
        let check = |o: &Output| check_bad_input(o, &["cfg.toml, line 3:"]);
        if let Err(e) = train_refused(tmp.path(), &["--config", arg(&cfg)], check) {
            failures.push(format!("{contents:?}: {e}"));
        }
    }
    report(failures);
}

/// Text of the user's that a config message quotes (a bad value, an unknown key, a `--set`
/// argument) keeps the message on one line even when it holds a line break.
#[test]
fn text_echoed_in_config_messages_stays_on_one_line() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = tmp.path().join("cfg.toml");
    let mut failures = Vec::new();
    for (contents, needle) in [
        ("actor_lr = \"\"\"\nmulti\nline\"\"\"\n", "`actor_lr`"),
        ("\"gam\\nma\" = 0.5\n", "unknown key"),
    ] {
        std::fs::write(&cfg, contents).unwrap();
        let check = |o: &Output| check_bad_input(o, &[needle]);
        if let Err(e) = train_refused(tmp.path(), &["--config", arg(&cfg)], check) {
            failures.push(format!("{contents:?}: {e}"));
        }
    }
    let set = train_refused(tmp.path(), &["--set", "actor_lr='''a\nb'''"], |o| {
        check_bad_input(o, &["`actor_lr`"])
    });
    failures.extend(set.err().map(|e| format!("--set: {e}")));
    report(failures);
}

/// A 10 MB config value, or a 100,000-character key or argument (about the most one argument
/// may hold), is quoted short: the message stays one line (the list of keys included) of at
/// most 2000 bytes.
#[test]
fn huge_values_keys_and_arguments_are_quoted_short() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = tmp.path().join("cfg.toml");
    std::fs::write(&cfg, format!("gamma = \"{}\"\n", "9".repeat(10_000_000))).unwrap();
    let huge = "9".repeat(100_000);
    let cases: Vec<(String, Vec<String>)> = vec![
        (
            "a config value".into(),
            vec!["--config".into(), arg(&cfg).into()],
        ),
        (
            "a --set value".into(),
            vec!["--set".into(), format!("gamma={huge}")],
        ),
        (
            "a --set key".into(),
            vec!["--set".into(), format!("g{huge}=1")],
        ),
        ("an argument".into(), vec!["--seed".into(), huge.clone()]),
    ];
    let mut failures = Vec::new();
    for (name, args) in cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let check = |o: &Output| {
            check_bad_input(o, &[])?;
            match o.stderr.len() {
                n if n > 2000 => Err(format!("{n} bytes on stderr")),
                _ => Ok(()),
            }
        };
        if let Err(e) = train_refused(tmp.path(), &args, check) {
            failures.push(format!("{name}: {e}"));
        }
    }
    report(failures);
}

/// The `config.toml` of a run, given back to `a2c train pendulum --config` as its header
/// says, gives the same config: here an a2c-preset run, which has no solve threshold.
#[test]
fn a_run_config_read_back_with_config_gives_the_same_config() {
    let tmp = tempfile::tempdir().unwrap();
    let first = tmp.path().join("first");
    let again = tmp.path().join("again");
    let run = |args: &[&str], out: &Path| {
        let mut line = vec!["train", "pendulum"];
        line.extend_from_slice(args);
        line.extend_from_slice(&["--out", arg(out)]);
        let o = a2c(&line);
        assert!(o.status.success(), "{}", text(&o.stderr));
        std::fs::read_to_string(out.join("config.toml")).unwrap()
    };
    let written = run(&["--preset", "a2c", "--max-steps", "64"], &first);
    let read_back = run(&["--config", arg(&first.join("config.toml"))], &again);
    assert_eq!(written, read_back);
}

/// Values that pass every range check but ask for an impossible amount of memory (a replay
/// deque of 10^18 transitions) are refused as bad input instead of panicking, and leave no
/// run folder.
#[test]
fn a_huge_replay_capacity_is_refused_before_training() {
    let tmp = tempfile::tempdir().unwrap();
    let args = [
        "--episodes",
        "1",
        "--set",
        "replay_capacity=1000000000000000000",
    ];
    report(
        train_refused(tmp.path(), &args, |o| {
            check_bad_input(o, &["replay_capacity"])
        })
        .err()
        .into_iter()
        .collect(),
    );
}

/// A solve window of 10^18 episodes is refused as bad input instead of aborting the process
/// on a failed allocation, and leaves no run folder.
#[test]
fn a_huge_solve_window_is_refused_before_training() {
    let tmp = tempfile::tempdir().unwrap();
    let args = [
        "--episodes",
        "1",
        "--set",
        "solve_window=1000000000000000000",
    ];
    report(
        train_refused(tmp.path(), &args, |o| check_bad_input(o, &["solve_window"]))
            .err()
            .into_iter()
            .collect(),
    );
}

/// Rollouts of 10^12 environments or 10^15 steps are refused as bad input instead of
/// aborting on a failed allocation, and leave no run folder.
#[test]
fn huge_rollouts_are_refused_before_training() {
    let tmp = tempfile::tempdir().unwrap();
    let mut failures = Vec::new();
    for (set, key) in [
        ("n_envs=1000000000000", "n_envs"),
        ("n_steps=1000000000000000", "n_steps"),
    ] {
        let args = ["--preset", "a2c", "--max-steps", "100", "--set", set];
        let check = |o: &Output| check_bad_input(o, &[key]);
        if let Err(e) = train_refused(tmp.path(), &args, check) {
            failures.push(format!("{set}: {e}"));
        }
    }
    report(failures);
}

/// A hidden layer of 10^12 units is refused as bad input instead of aborting on a failed
/// allocation, and leaves no run folder.
#[test]
fn a_huge_hidden_layer_is_refused_before_training() {
    let tmp = tempfile::tempdir().unwrap();
    let args = ["--episodes", "1", "--set", "hidden_layers=[1000000000000]"];
    report(
        train_refused(tmp.path(), &args, |o| {
            check_bad_input(o, &["hidden_layers"])
        })
        .err()
        .into_iter()
        .collect(),
    );
}

// ---------------------------------------------------------------------------------------------
// Command-line values
// ---------------------------------------------------------------------------------------------

/// Bad values of `train`'s own options and overrides (a `--set` without `=`, zero episodes, a
/// non-finite target, an empty value) are refused with one line naming the key, before any
/// run folder exists.
#[test]
fn bad_train_options_are_refused_naming_the_key() {
    let cases: &[(&[&str], &[&str])] = &[
        (&["--set", "gamma"], &["--set gamma:", "expected KEY=VALUE"]),
        (&["--set", "=0.5"], &["--set =0.5:", "unknown key ``"]),
        (&["--set", "gamma="], &["--set gamma=:", "`gamma`"]),
        (&["--set", "gamma=0.5=0.6"], &["`gamma`"]),
        (&["--episodes", "0"], &["--episodes", "from 1 to"]),
        (
            &["--target=-inf"],
            &["target_eval_return", "expected a finite mean return"],
        ),
        (&["--target", "inf"], &["target_eval_return", "finite"]),
        (&["--preset", ""], &["unknown preset ``", "book"]),
    ];
    let tmp = tempfile::tempdir().unwrap();
    let mut failures = Vec::new();
    for (args, needles) in cases {
        if let Err(e) = train_refused(tmp.path(), args, |o| check_bad_input(o, needles)) {
            failures.push(format!("{args:?}: {e}"));
        }
    }
    report(failures);
}

/// `train --target nan` is refused with a message that calls the value a number, not a
/// string.
#[test]
fn a_nan_target_is_refused_as_a_non_finite_number() {
    let tmp = tempfile::tempdir().unwrap();
    report(
        train_refused(tmp.path(), &["--target", "nan"], |o| {
            check_bad_input(o, &["target_eval_return", "finite"])
        })
        .err()
        .into_iter()
        .collect(),
    );
}

/// Every `--seed` and `--max-steps` that the parser accepts as a u64 trains, or is refused
/// with a message about the range; `18446744073709551615` is a u64.
#[test]
fn seeds_and_step_limits_above_i64_are_handled() {
    let tmp = tempfile::tempdir().unwrap();
    let mut failures = Vec::new();
    for option in ["--seed", "--max-steps"] {
        let out = tmp.path().join(option.trim_start_matches('-'));
        let o = a2c(&[
            "train",
            "pendulum",
            "--episodes",
            "1",
            option,
            "18446744073709551615",
            "--out",
            arg(&out),
        ]);
        let err = text(&o.stderr);
        if !(o.status.success() || (o.status.code() == Some(2) && !err.contains("string"))) {
            failures.push(format!("{option}: {err}"));
        }
    }
    report(failures);
}

/// Bad values of `replay` (non-finite or malformed initial states, non-finite gravity, an
/// empty or non-UTF-8 actions file) are refused with one line naming the argument or file, and
/// nothing is printed to stdout.
#[test]
fn bad_replay_values_are_refused_naming_the_argument() {
    let tmp = tempfile::tempdir().unwrap();
    let actions = tmp.path().join("actions.txt");
    std::fs::write(&actions, "0.5\n").unwrap();
    let empty = tmp.path().join("empty.txt");
    std::fs::write(&empty, "\n\n").unwrap();
    let binary = tmp.path().join("binary.txt");
    std::fs::write(&binary, b"0.5\n\xff\xfe\n").unwrap();
    let infinite = tmp.path().join("infinite.txt");
    std::fs::write(&infinite, "0.5\n1e400\n").unwrap();
    let (a, e, b, i) = (arg(&actions), arg(&empty), arg(&binary), arg(&infinite));
    let cases: &[(&[&str], &[&str])] = &[
        (
            &["--init-state", "nan,0", "--actions", a],
            &["--init-state nan,0", "two finite numbers"],
        ),
        (
            &["--init-state", "0,inf", "--actions", a],
            &["--init-state 0,inf", "two finite numbers"],
        ),
        (
            &["--init-state=-inf,0", "--actions", a],
            &["--init-state -inf,0", "two finite numbers"],
        ),
        (
            &["--init-state", "1,2,3", "--actions", a],
            &["--init-state 1,2,3", "THETA,THETA_DOT"],
        ),
        (
            &["--init-state", "", "--actions", a],
            &["--init-state", "THETA,THETA_DOT"],
        ),
        (
            &["--init-state", "0,0", "--g", "inf", "--actions", a],
            &["--g inf", "expected a number from 0 to"],
        ),
        (
            &["--init-state", "0,0", "--g", "nan", "--actions", a],
            &["--g NaN", "expected a number from 0 to"],
        ),
        (
            &["--init-state", "0,0", "--g=-inf", "--actions", a],
            &["--g -inf", "expected a number from 0 to"],
        ),
        (
            &["--init-state", "0,0", "--actions", e],
            &["empty.txt: holds no action"],
        ),
        (
            &["--init-state", "0,0", "--actions", b],
            &["binary.txt: is not UTF-8 text"],
        ),
        (
            &["--init-state", "0,0", "--actions", i],
            &["infinite.txt: line 2", "not a finite number"],
        ),
    ];
    let mut failures = Vec::new();
    for (args, needles) in cases {
        let mut line = vec!["replay", "pendulum"];
        line.extend_from_slice(args);
        if let Err(e) = check_bad_input(&a2c(&line), needles) {
            failures.push(format!("{args:?}: {e}"));
        }
    }
    report(failures);
}

/// `replay` with a finite but huge gravity is refused (or prints finite numbers) instead of
/// printing NaN observations with status 0.
#[test]
fn replay_with_a_huge_gravity_prints_no_nan() {
    let tmp = tempfile::tempdir().unwrap();
    let actions = tmp.path().join("actions.txt");
    std::fs::write(&actions, "1\n").unwrap();
    let o = a2c(&[
        "replay",
        "pendulum",
        "--init-state",
        "0,0",
        "--g",
        "1e308",
        "--actions",
        arg(&actions),
    ]);
    let refused = check_bad_input(&o, &["--g"]).is_ok();
    let finite = o.status.success() && !text(&o.stdout).contains("NaN");
    assert!(
        refused || finite,
        "stdout: {}\nstderr: {}",
        text(&o.stdout),
        text(&o.stderr)
    );
}

/// `render` refuses a checkpoint that does not exist with one line and writes no GIF.
#[test]
fn render_of_a_missing_checkpoint_writes_no_gif() {
    let tmp = tempfile::tempdir().unwrap();
    let gif = tmp.path().join("p.gif");
    let missing = tmp.path().join("no-such-run");
    let o = a2c(&["render", arg(&missing), "--out", arg(&gif)]);
    let mut failures: Vec<String> = check_bad_input(&o, &["no-such-run", "cannot read"])
        .err()
        .into_iter()
        .collect();
    if gif.exists() {
        failures.push("the GIF was written".into());
    }
    report(failures);
}

/// `render --steps 0` is refused like `eval --episodes 0` (an animation needs a step).
#[test]
fn render_of_zero_steps_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let gif = tmp.path().join("p.gif");
    let o = a2c(&["render", "--random", "--steps", "0", "--out", arg(&gif)]);
    let mut failures: Vec<String> = check_bad_input(&o, &["--steps"])
        .err()
        .into_iter()
        .collect();
    if gif.exists() {
        failures.push("the GIF was written".into());
    }
    report(failures);
}

/// Values the argument parser refuses (a word for a number, a negative or fractional count,
/// a number beyond 64 bits, a malformed date) end with status 2 and a first line naming the
/// option, and create nothing.
#[test]
fn values_the_parser_refuses_name_the_option() {
    let tmp = tempfile::tempdir().unwrap();
    let cases = parser_cases(tmp.path());
    let mut failures = Vec::new();
    for (args, needles) in &cases {
        let line: Vec<&str> = args.iter().map(String::as_str).collect();
        if let Err(e) = check_parser_refused(&a2c(&line), needles) {
            failures.push(format!("{args:?}: {e}"));
        }
    }
    if std::fs::read_dir(tmp.path()).unwrap().next().is_some() {
        failures.push("something was written".into());
    }
    report(failures);
}

/// The cases of [`values_the_parser_refuses_name_the_option`]: arguments, and what the first
/// line of stderr must hold. Outputs go into `tmp`.
fn parser_cases(tmp: &Path) -> Vec<(Vec<String>, &'static [&'static str])> {
    let out = arg(&tmp.join("run")).to_string();
    let gif = arg(&tmp.join("p.gif")).to_string();
    let owned = |args: &[&str]| args.iter().map(|a| a.to_string()).collect::<Vec<_>>();
    let train = |args: &[&str]| {
        let mut line = owned(&["train", "pendulum"]);
        line.extend(owned(args));
        line.extend([String::from("--out"), out.clone()]);
        line
    };
    vec![
        (train(&["--max-steps", "abc"]), &["--max-steps", "abc"][..]),
        (train(&["--seed=-1"]), &["--seed", "-1"]),
        (train(&["--episodes=-3"]), &["--episodes", "-3"]),
        (train(&["--episodes", "1.5"]), &["--episodes", "1.5"]),
        (
            train(&["--seed", "99999999999999999999"]),
            &["--seed", "from 0 to 9223372036854775807"],
        ),
        (train(&["--target", "high"]), &["--target", "high"]),
        (owned(&["train", "cartpole"]), &["cartpole"]),
        (
            owned(&[
                "render",
                "--random",
                "--steps",
                "99999999999999999999",
                "--out",
                &gif,
            ]),
            &["--steps", "too large"],
        ),
        (
            owned(&["render", "--random", "--steps", "ten", "--out", &gif]),
            &["--steps", "ten"],
        ),
        (owned(&["eval", "x", "--seed", "abc"]), &["--seed", "abc"]),
        (
            owned(&["backtest", "cash", "--from", "2005-13-01"]),
            &["--from", "2005-13-01", "YYYY-MM-DD"],
        ),
        (
            owned(&["backtest", "cash", "--to", "20050101"]),
            &["--to", "20050101"],
        ),
        (
            owned(&["backtest", "cash", "--cost-bps", "abc"]),
            &["--cost-bps", "abc"],
        ),
    ]
}

/// Errors of the argument parser are one line, like every other error.
#[test]
fn parser_errors_are_one_line() {
    let tmp = tempfile::tempdir().unwrap();
    let mut failures = Vec::new();
    for (args, needles) in parser_cases(tmp.path()) {
        let line: Vec<&str> = args.iter().map(String::as_str).collect();
        if let Err(e) = check_bad_input(&a2c(&line), needles) {
            failures.push(format!("{args:?}: {e}"));
        }
    }
    report(failures);
}

/// A negative number after an option that takes a number (`--seed -1`) is refused as a bad
/// value of that option, not as an unexpected argument with a tip (`use '-- -1'`) that does
/// not work.
#[test]
fn negative_numbers_after_an_option_name_the_option() {
    let tmp = tempfile::tempdir().unwrap();
    let actions = tmp.path().join("actions.txt");
    std::fs::write(&actions, "1\n").unwrap();
    let cases: [(Vec<&str>, &str); 4] = [
        (vec!["train", "pendulum", "--seed", "-1"], "--seed"),
        (vec!["train", "pendulum", "--episodes", "-3"], "--episodes"),
        (vec!["backtest", "cash", "--cost-bps", "-5"], "--cost-bps"),
        (
            vec![
                "replay",
                "pendulum",
                "--init-state",
                "0,0",
                "--g",
                "-5",
                "--actions",
                arg(&actions),
            ],
            "--g",
        ),
    ];
    let mut failures = Vec::new();
    for (line, option) in cases {
        let o = a2c(&line);
        // Either the value is taken (and then perhaps refused by range), or the message names
        // the option.
        let err = text(&o.stderr);
        let first = err.lines().next().unwrap_or_default();
        if !(o.status.success() || first.contains(option)) {
            failures.push(format!("{line:?}: {}", cut(&err)));
        }
    }
    report(failures);
}

// ---------------------------------------------------------------------------------------------
// Price folders
// ---------------------------------------------------------------------------------------------

/// A folder of price files for one test, inside a temporary folder that also receives the
/// `--daily` and `--plot` outputs (which must never appear when the backtest is refused).
struct Prices {
    tmp: tempfile::TempDir,
}

impl Prices {
    fn new() -> Self {
        let tmp = tempfile::tempdir().unwrap();
        std::fs::create_dir(tmp.path().join("data")).unwrap();
        Prices { tmp }
    }

    fn data(&self) -> PathBuf {
        self.tmp.path().join("data")
    }

    fn write(&self, name: &str, bytes: impl AsRef<[u8]>) -> &Self {
        std::fs::write(self.data().join(name), bytes).unwrap();
        self
    }

    /// `a2c backtest POLICY --data DATA ARGS --daily .. --plot ..`, checked by `check`; the
    /// daily record and the plot must not exist afterwards.
    fn backtest_refused(
        &self,
        data: &Path,
        args: &[&str],
        check: impl Fn(&Output) -> Result<(), String>,
    ) -> Result<(), String> {
        let daily = self.tmp.path().join("daily.csv");
        let plot = self.tmp.path().join("plot.png");
        let mut line = vec!["backtest", "equal-weight", "--data", arg(data)];
        line.extend_from_slice(args);
        line.extend_from_slice(&["--daily", arg(&daily), "--plot", arg(&plot)]);
        check(&a2c(&line))?;
        match (daily.exists(), plot.exists()) {
            (false, false) => Ok(()),
            _ => Err("the daily record or the plot was written".into()),
        }
    }
}

/// `Date,Close` text for `days` consecutive days from `start`, prices from `price(i)`.
fn daily_prices(start: &str, days: u64, price: impl Fn(u64) -> String) -> String {
    let start = chrono::NaiveDate::parse_from_str(start, "%Y-%m-%d").unwrap();
    let mut text = String::from("Date,Close\n");
    for i in 0..days {
        let date = start + chrono::Days::new(i);
        text.push_str(&format!("{date},{}\n", price(i)));
    }
    text
}

/// `--data` that is no usable folder (empty, only other files, a file, missing) and bad
/// ranges and costs are refused with one line naming the folder or the option, and neither
/// `--daily` nor `--plot` is written.
#[test]
fn bad_price_folders_and_backtest_options_are_refused_with_one_line() {
    let empty = Prices::new();
    let others = Prices::new();
    others
        .write("README.md", "prices\n")
        .write(".hidden.csv", "Date,Close\n2005-01-03,1\n")
        .write("AAPL.csv.bak", "Date,Close\n2005-01-03,1\n");
    let file = Prices::new();
    file.write("A.csv", daily_prices("2005-01-03", 200, |_| "10".into()));
    let future = Prices::new();
    future.write(
        "A.csv",
        daily_prices("9999-01-01", 150, |i| format!("{}", 10 + i)),
    );
    let good = Prices::new();
    good.write(
        "A.csv",
        daily_prices("2005-01-03", 200, |i| format!("{}", 10 + i % 3)),
    );

    let missing = good.tmp.path().join("no-such-folder");
    let as_file = file.data().join("A.csv");
    type Case<'a> = (&'a str, &'a Prices, PathBuf, &'a [&'a str], &'a [&'a str]);
    let cases: Vec<Case> = vec![
        (
            "empty folder",
            &empty,
            empty.data(),
            &[],
            &["data: holds 0 usable price files", "1 is needed"],
        ),
        (
            "only other, hidden and backup files",
            &others,
            others.data(),
            &[],
            &["data: holds 0 usable price files"],
        ),
        (
            "a file instead of a folder",
            &file,
            as_file,
            &[],
            &["A.csv: cannot list the data folder"],
        ),
        (
            "a missing path",
            &good,
            missing,
            &[],
            &["no-such-folder: cannot list the data folder"],
        ),
        (
            "--from after --to",
            &good,
            good.data(),
            &["--from", "2010-01-01", "--to", "2009-01-01"],
            &["--to 2009-01-01 is before --from 2010-01-01"],
        ),
        (
            "negative costs",
            &good,
            good.data(),
            &["--cost-bps=-5"],
            &["--cost-bps", "-5 basis points", "from 0 to 10000"],
        ),
        (
            "absurd costs",
            &good,
            good.data(),
            &["--cost-bps=1e308"],
            &["--cost-bps", "from 0 to 10000"],
        ),
        (
            "NaN costs",
            &good,
            good.data(),
            &["--cost-bps=nan"],
            &["--cost-bps", "NaN"],
        ),
        (
            "infinite costs",
            &good,
            good.data(),
            &["--cost-bps=inf"],
            &["--cost-bps", "inf"],
        ),
        (
            "too few days in the far future",
            &future,
            future.data(),
            &["--from", "9999-04-01"],
            &["trading days", "a backtest needs at least 101"],
        ),
    ];
    let mut failures = Vec::new();
    for (name, prices, data, args, needles) in cases {
        if let Err(e) = prices.backtest_refused(&data, args, |o| check_bad_input(o, needles)) {
            failures.push(format!("{name}: {e}"));
        }
    }
    report(failures);
}

/// A folder whose every price file is unusable (garbage, non-UTF-8 bytes, a line of 50,000
/// columns, a date past 9999, a missing price column) is refused with status 2 and a last
/// line naming each file and its problem, and writes nothing.
#[test]
fn unusable_price_files_are_refused_naming_each_file_and_line() {
    let wide_row = |date: &str| format!("{date},10{}\n", ",1".repeat(49_998));
    let header = format!(
        "Date,Close{}\n",
        (2..50_000).map(|i| format!(",c{i}")).collect::<String>()
    );
    let wide = format!(
        "{header}{}2005-01-04,10,1\n{}",
        wide_row("2005-01-03"),
        wide_row("2005-01-05")
    );
    // Name, files (name, bytes), further arguments, what the error line must hold.
    type Case<'a> = (
        &'a str,
        Vec<(&'a str, Vec<u8>)>,
        &'a [&'a str],
        &'a [&'a str],
    );
    let cases: Vec<Case> = vec![
        (
            "garbage files",
            vec![
                ("A.csv", b"hello world\x00\x01".to_vec()),
                ("B.txt", b"nothing to see".to_vec()),
                ("C.csv", Vec::new()),
            ],
            &[],
            &[
                "A.csv: has no `Date` column",
                "B.txt: has no `Date` column",
                "C.csv: is empty",
            ],
        ),
        (
            "non-UTF-8 bytes",
            vec![(
                "A.csv",
                b"Date,Close\n2005-01-03,1\n2005-01-04,\xff\xfe\n".to_vec(),
            )],
            &[],
            &["A.csv: line 3: is not UTF-8 text (byte 35)"],
        ),
        (
            "a line of 50,000 columns",
            vec![("A.csv", wide.into_bytes())],
            &[],
            &[
                "A.csv: line 3: expected 50000 comma-separated fields",
                "found 3",
            ],
        ),
        (
            "a date past 9999",
            vec![(
                "A.csv",
                b"Date,Close\n9999-12-31,1\n10000-01-01,2\n".to_vec(),
            )],
            &["--from", "9999-01-01"],
            &["A.csv: line 3: date `10000-01-01` is not a valid date"],
        ),
        (
            "no such price column",
            vec![(
                "A.csv",
                daily_prices("2005-01-03", 200, |_| "1".into()).into_bytes(),
            )],
            &["--price-column", "Volume"],
            &["A.csv: has no `Volume` column"],
        ),
        (
            "no price inside the range",
            vec![(
                "A.csv",
                daily_prices("2005-01-03", 200, |_| "1".into()).into_bytes(),
            )],
            &["--from", "2030-01-01"],
            // The data's own last day, not each file's count of prices in the range.
            &["--from 2030-01-01: the data in ", "ends on 2005-07-21"],
        ),
    ];
    let mut failures = Vec::new();
    for (name, files, args, needles) in cases {
        let prices = Prices::new();
        for (file, bytes) in files {
            prices.write(file, bytes);
        }
        let check = |o: &Output| check_refused(o, needles);
        if let Err(e) = prices.backtest_refused(&prices.data(), args, check) {
            failures.push(format!("{name}: {e}"));
        }
    }
    report(failures);
}

/// When every file is skipped, stderr is the one error line (which lists every file and its
/// problem), not a warning per file and then the same reasons again.
#[test]
fn a_folder_of_unusable_files_gives_one_line() {
    let prices = Prices::new();
    prices
        .write("A.csv", b"hello world\x00\x01")
        .write("B.txt", "nothing to see");
    let check = |o: &Output| check_bad_input(o, &["A.csv", "B.txt"]);
    report(
        prices
            .backtest_refused(&prices.data(), &[], check)
            .err()
            .into_iter()
            .collect(),
    );
}

/// A line of 50,000 columns is named by its number and field count, not echoed whole: the
/// message stays short.
#[test]
fn a_line_of_50000_columns_is_not_echoed_whole() {
    let prices = Prices::new();
    let header = format!(
        "Date,Close{}\n",
        (2..50_000).map(|i| format!(",c{i}")).collect::<String>()
    );
    prices.write(
        "A.csv",
        format!("{header}2005-01-03,10{}\n", ",1".repeat(50_000)),
    );
    let o = a2c(&["backtest", "cash", "--data", arg(&prices.data())]);
    let err = text(&o.stderr);
    assert!(
        check_refused(&o, &["line 2"]).is_ok() && err.len() < 2_000,
        "{} bytes of stderr: {}",
        err.len(),
        cut(&err)
    );
}

/// Prices whose ratio overflows (1e300 after 1e-300) are refused naming the file and line,
/// instead of turning into infinite returns that a baseline policy is blamed for.
#[test]
fn prices_whose_returns_overflow_are_skipped_naming_the_file() {
    let prices = Prices::new();
    prices
        .write(
            "A.csv",
            daily_prices("2006-01-01", 200, |i| {
                (if i % 2 == 1 { "1e-300" } else { "1e300" }).into()
            }),
        )
        .write(
            "B.csv",
            daily_prices("2006-01-01", 200, |i| format!("{}", 10 + i % 3)),
        );
    // A.csv is a problem of that file: it is skipped with a warning naming it and its line,
    // and the backtest runs on B alone.
    let out = a2c(&["backtest", "cash", "--data", arg(&prices.data())]);
    let err = text(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("A.csv") && err.contains("line 2") && err.contains("1e300"),
        "{err}"
    );
    // With only the bad file, the folder is refused in one line that names it.
    let only = Prices::new();
    only.write(
        "A.csv",
        daily_prices("2006-01-01", 200, |i| {
            (if i % 2 == 1 { "1e-300" } else { "1e300" }).into()
        }),
    );
    let check = |o: &Output| check_bad_input(o, &["A.csv", "line 2"]);
    report(
        only.backtest_refused(&only.data(), &[], check)
            .err()
            .into_iter()
            .collect(),
    );
}

/// Dates far in the future, up to the last one a price file can spell (9999-12-31), are
/// ordinary trading days: the backtest runs and scores up to that day.
#[test]
fn prices_dated_up_to_9999_12_31_are_backtested() {
    let prices = Prices::new();
    let days = 151;
    prices.write(
        "A.csv",
        daily_prices("9999-08-03", days, |i| format!("{}", 10 + i % 3)),
    );
    let o = a2c(&[
        "backtest",
        "cash",
        "--data",
        arg(&prices.data()),
        "--from",
        "9999-01-01",
        "--to",
        "9999-12-31",
        "--json",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let json: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(json["results"][0]["last_day"], "9999-12-31");
    assert_eq!(
        json["results"][0]["metrics"]["days"],
        serde_json::json!(days - 100)
    );
}

// ---------------------------------------------------------------------------------------------
// Checkpoints
// ---------------------------------------------------------------------------------------------

/// A one-episode book run, trained once for all tests.
fn trained_run() -> &'static Path {
    static RUN: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    let (_, dir) = RUN.get_or_init(|| {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("run");
        let o = a2c(&["train", "pendulum", "--episodes", "1", "--out", arg(&dir)]);
        assert!(o.status.success(), "{}", text(&o.stderr));
        (tmp, dir)
    });
    dir
}

/// A copy of the trained run's checkpoint in a fresh folder, changed by `damage`.
fn damaged_checkpoint(damage: impl FnOnce(&Path)) -> tempfile::TempDir {
    let tmp = tempfile::tempdir().unwrap();
    for name in ["checkpoint.json", "checkpoint.safetensors"] {
        std::fs::copy(trained_run().join(name), tmp.path().join(name)).unwrap();
    }
    damage(tmp.path());
    tmp
}

fn edit_json(dir: &Path, edit: impl FnOnce(&mut serde_json::Value)) {
    let path = dir.join("checkpoint.json");
    let mut meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    edit(&mut meta);
    std::fs::write(&path, serde_json::to_vec_pretty(&meta).unwrap()).unwrap();
}

fn edit_weights(dir: &Path, edit: impl FnOnce(&mut Vec<u8>)) {
    let path = dir.join("checkpoint.safetensors");
    let mut bytes = std::fs::read(&path).unwrap();
    edit(&mut bytes);
    std::fs::write(&path, bytes).unwrap();
}

/// Rewrites the weights file with `edit` applied to its tensors.
fn edit_tensors(
    dir: &Path,
    edit: impl FnOnce(&mut std::collections::HashMap<String, candle_core::Tensor>),
) {
    let path = dir.join("checkpoint.safetensors");
    let mut tensors = candle_core::safetensors::load(&path, &candle_core::Device::Cpu).unwrap();
    edit(&mut tensors);
    candle_core::safetensors::save(&tensors, &path).unwrap();
}

type Damage = Box<dyn FnOnce(&Path)>;

/// The checkpoint faults `tests/cli.rs` does not already inject, and what the message must
/// say.
fn checkpoint_cases() -> Vec<(&'static str, Damage, &'static [&'static str])> {
    use serde_json::json;
    vec![
        (
            "wrong format field",
            Box::new(|d| edit_json(d, |m| m["format"] = json!("pytorch"))),
            &["checkpoint.json: format is `pytorch`, expected `a2c-checkpoint`"],
        ),
        (
            "version as a string",
            Box::new(|d| edit_json(d, |m| m["format_version"] = json!("1"))),
            &[
                "checkpoint.json: not a valid checkpoint metadata file",
                "u32",
            ],
        ),
        (
            "version 0",
            Box::new(|d| edit_json(d, |m| m["format_version"] = json!(0))),
            &["checkpoint.json: format version 0 is not supported"],
        ),
        (
            "missing top-level field",
            Box::new(|d| {
                edit_json(d, |m| {
                    m.as_object_mut().unwrap().remove("progress");
                })
            }),
            &["checkpoint.json", "missing field `progress`"],
        ),
        (
            "missing config field",
            Box::new(|d| {
                edit_json(d, |m| {
                    m["config"].as_object_mut().unwrap().remove("gamma");
                })
            }),
            &["checkpoint.json", "missing field `gamma`"],
        ),
        (
            "unknown field",
            Box::new(|d| edit_json(d, |m| m["weights"] = json!("x"))),
            &["checkpoint.json", "unknown field `weights`"],
        ),
        (
            "unknown environment",
            Box::new(|d| edit_json(d, |m| m["env"]["kind"] = json!("portfolio"))),
            &["checkpoint.json", "unknown variant `portfolio`"],
        ),
        (
            "env id that does not match the settings",
            Box::new(|d| edit_json(d, |m| m["env_id"] = json!("Pendulum-v0"))),
            &["checkpoint.json: env_id `Pendulum-v0` does not match"],
        ),
        (
            "wrong action bound",
            Box::new(|d| edit_json(d, |m| m["action_bound"] = json!(3.0))),
            &["checkpoint.json: action_bound 3 does not match"],
        ),
        (
            "weights file outside the folder",
            Box::new(|d| edit_json(d, |m| m["weights_file"] = json!("../x.safetensors"))),
            &["checkpoint.json: weights_file `../x.safetensors` must be a file name"],
        ),
        (
            "weights file naming the folder",
            Box::new(|d| edit_json(d, |m| m["weights_file"] = json!(".."))),
            &["cannot read the weights"],
        ),
        (
            "empty metadata file",
            Box::new(|d| std::fs::write(d.join("checkpoint.json"), b"").unwrap()),
            &["checkpoint.json: not a valid checkpoint metadata file"],
        ),
        (
            "metadata that is not UTF-8",
            Box::new(|d| {
                std::fs::write(d.join("checkpoint.json"), b"{\"format\": \"\xff\"}").unwrap()
            }),
            &["checkpoint.json: not a valid checkpoint metadata file"],
        ),
        (
            "metadata that is a folder",
            Box::new(|d| {
                std::fs::remove_file(d.join("checkpoint.json")).unwrap();
                std::fs::create_dir(d.join("checkpoint.json")).unwrap();
            }),
            &["checkpoint.json: cannot read checkpoint metadata"],
        ),
        (
            "weights cut to nothing",
            Box::new(|d| edit_weights(d, |b| b.clear())),
            &["checkpoint.safetensors: not a valid safetensors file"],
        ),
        (
            "weights cut after the header length",
            Box::new(|d| edit_weights(d, |b| b.truncate(8))),
            &["checkpoint.safetensors: not a valid safetensors file"],
        ),
        (
            "weights cut by one byte",
            Box::new(|d| edit_weights(d, |b| b.truncate(b.len() - 1))),
            &["checkpoint.safetensors: not a valid safetensors file"],
        ),
        (
            "header length of 2^64 - 1",
            Box::new(|d| edit_weights(d, |b| b[..8].copy_from_slice(&u64::MAX.to_le_bytes()))),
            &["checkpoint.safetensors: not a valid safetensors file"],
        ),
        (
            "trailing bytes",
            Box::new(|d| edit_weights(d, |b| b.extend_from_slice(b"junk"))),
            &["checkpoint.safetensors: not a valid safetensors file"],
        ),
        (
            "a dtype that does not fit the data",
            Box::new(|d| {
                edit_weights(d, |b| {
                    let at = b.windows(5).position(|w| w == b"\"F32\"").unwrap();
                    b[at..at + 5].copy_from_slice(b"\"F64\"");
                })
            }),
            &["checkpoint.safetensors: not a valid safetensors file"],
        ),
        (
            "an infinite last weight",
            Box::new(|d| {
                edit_weights(d, |b| {
                    let n = b.len();
                    b[n - 4..].copy_from_slice(&f32::INFINITY.to_le_bytes());
                })
            }),
            &["checkpoint.safetensors: tensor", "non-finite value (inf)"],
        ),
        (
            "a missing tensor",
            Box::new(|d| {
                edit_tensors(d, |t| {
                    t.remove("critic.value.bias");
                })
            }),
            &["checkpoint.safetensors: tensor `critic.value.bias` is missing"],
        ),
        (
            "an integer tensor of the right shape",
            Box::new(|d| {
                edit_tensors(d, |t| {
                    let bias = t["critic.value.bias"].to_dtype(candle_core::DType::I64);
                    t.insert("critic.value.bias".into(), bias.unwrap());
                })
            }),
            // Converting integers to floats loses nothing: accepted, like any value.
            &[],
        ),
    ]
}

/// Every checkpoint fault not covered by `tests/cli.rs` (wrong format field or version type,
/// missing and unknown fields, unknown environment, mismatched env id and action bound,
/// weights outside the folder, empty or non-UTF-8 metadata, weights cut at any point, a
/// header length of 2^64 - 1, a wrong dtype, an infinite weight, a missing tensor) makes
/// `eval` exit with status 2 and one line naming the file and the fault.
#[test]
fn damaged_checkpoints_are_refused_naming_the_file_and_the_fault() {
    let mut failures = Vec::new();
    for (name, damage, needles) in checkpoint_cases() {
        let dir = damaged_checkpoint(damage);
        let o = a2c(&["eval", arg(dir.path()), "--episodes", "1"]);
        let result = if needles.is_empty() {
            match o.status.success() {
                true => Ok(()),
                false => Err(format!("refused: {}", text(&o.stderr))),
            }
        } else {
            check_bad_input(&o, needles)
        };
        if let Err(e) = result {
            failures.push(format!("{name}: {e}"));
        }
    }
    report(failures);
}

/// `render` reads checkpoints with the same checks: a damaged one is refused with one line
/// and no GIF is written.
#[test]
fn render_refuses_a_damaged_checkpoint_and_writes_no_gif() {
    let dir = damaged_checkpoint(|d| edit_json(d, |m| m["format"] = "x".into()));
    let gif = dir.path().join("p.gif");
    let o = a2c(&[
        "render",
        arg(dir.path()),
        "--out",
        arg(&gif),
        "--steps",
        "2",
    ]);
    let mut failures: Vec<String> = check_bad_input(&o, &["checkpoint.json: format is `x`"])
        .err()
        .into_iter()
        .collect();
    if gif.exists() {
        failures.push("the GIF was written".into());
    }
    report(failures);
}

/// A Pendulum checkpoint given to `a2c backtest` (whose POLICY may be a trading run) is
/// refused with one line naming the file and saying what it is, and nothing is written.
#[test]
fn a_pendulum_checkpoint_given_to_backtest_is_refused() {
    let run = trained_run();
    let metadata = run.join("checkpoint.json");
    let weights = run.join("checkpoint.safetensors");
    let needles: &[&str] = &["checkpoint.json", "Pendulum checkpoint", "a2c train trade"];
    let cases: [(&Path, &[&str]); 3] = [(&metadata, needles), (&weights, needles), (run, needles)];
    let prices = Prices::new();
    prices.write(
        "A.csv",
        daily_prices("2005-01-03", 200, |i| format!("{}", 10 + i % 3)),
    );
    let mut failures = Vec::new();
    for (policy, needles) in cases {
        let daily = prices.tmp.path().join("daily.csv");
        let o = a2c(&[
            "backtest",
            arg(policy),
            "--data",
            arg(&prices.data()),
            "--daily",
            arg(&daily),
        ]);
        if let Err(e) = check_bad_input(&o, needles) {
            failures.push(format!("{}: {e}", policy.display()));
        }
        if daily.exists() {
            failures.push(format!(
                "{}: the daily record was written",
                policy.display()
            ));
        }
    }
    report(failures);
}

/// A checkpoint whose config asks for a network too big to allocate is refused as bad input
/// (its weights cannot match it anyway) instead of aborting the process.
#[test]
fn a_checkpoint_with_a_huge_hidden_layer_is_refused() {
    let dir = damaged_checkpoint(|d| {
        edit_json(d, |m| {
            m["config"]["hidden_layers"] = serde_json::json!([1_000_000_000_000u64])
        })
    });
    let o = a2c(&["eval", arg(dir.path()), "--episodes", "1"]);
    report(
        check_bad_input(&o, &["checkpoint"])
            .err()
            .into_iter()
            .collect(),
    );
}

/// A checkpoint whose environment has a time limit of zero steps (or one that differs from
/// its config's `max_episode_steps`) is refused like a config with `max_episode_steps = 0`.
#[test]
fn a_checkpoint_with_a_zero_time_limit_is_refused() {
    let dir = damaged_checkpoint(|d| edit_json(d, |m| m["env"]["max_episode_steps"] = 0.into()));
    let o = a2c(&["eval", arg(dir.path()), "--episodes", "1"]);
    report(
        check_bad_input(&o, &["max_episode_steps"])
            .err()
            .into_iter()
            .collect(),
    );
}
