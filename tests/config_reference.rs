//! `docs/config.md` is generated from the source of the schema (`src/config/schema.rs` and its
//! sections in `src/config/schema/`: every field of each section with its doc comment) and from
//! the presets as the program loads them, so that the reference cannot drift from the code. The
//! test fails when the page differs from the rendering; `A2C_BLESS=1` rewrites the page
//! instead.

use a2c::config::{Config, GameKind, PRESETS};
use std::path::Path;

/// The command that regenerates the page, as the page and the failure message give it.
const REGENERATE: &str = "A2C_BLESS=1 cargo test --locked --test integration config_reference";

/// One key of `Config`: its name, its Rust type and its doc comment (paragraphs joined).
struct Field {
    name: String,
    ty: String,
    doc: String,
}

/// The doc comment lines of `lines` (without `///`), joined into paragraphs.
fn paragraphs(lines: &[String]) -> String {
    lines
        .split(|l| l.is_empty())
        .filter(|p| !p.is_empty())
        .map(|p| p.join(" "))
        .collect::<Vec<_>>()
        .join("\n\n")
}

/// The doc comment of `struct NAME` in `source` and its fields (but those it inlines with
/// `#[serde(flatten)]`, another section), read from the source text.
fn parse_struct(source: &str, name: &str) -> (String, Vec<Field>) {
    let lines: Vec<&str> = source.lines().map(str::trim).collect();
    let start = line_of(&lines, &format!("pub struct {name} {{"));
    let mut fields = Vec::new();
    let mut doc: Vec<String> = Vec::new();
    let mut in_attribute = false;
    let mut flattened = false;
    let mut body = lines[start + 1..].iter();
    for line in body.by_ref() {
        if in_attribute {
            in_attribute = !line.ends_with(']');
        } else if *line == "}" {
            break;
        } else if let Some(text) = line.strip_prefix("///") {
            doc.push(text.trim().to_string());
        } else if *line == "#[serde(flatten)]" {
            flattened = true;
        } else if line.starts_with("#[") {
            in_attribute = !line.ends_with(']');
        } else if let Some(field) = line.strip_prefix("pub ") {
            let (field_name, ty) = field
                .split_once(':')
                .unwrap_or_else(|| panic!("a field of {name} without a type: `{line}`"));
            assert!(
                !doc.is_empty(),
                "the key `{field_name}` of {name} has no doc comment"
            );
            if std::mem::take(&mut flattened) {
                doc.clear();
                continue;
            }
            let name = field_name;
            fields.push(Field {
                name: name.trim().to_string(),
                ty: ty.trim().trim_end_matches(',').trim().to_string(),
                doc: paragraphs(&doc),
            });
            doc.clear();
        } else if !line.is_empty() && !line.starts_with("//") {
            panic!("a line of {name} that this reader does not know: `{line}`");
        }
    }
    (doc_above(&lines, start), fields)
}

/// The doc comment of the item on line `start` of `lines`: the `///` lines above it, past its
/// attributes.
fn doc_above(lines: &[&str], start: usize) -> String {
    let mut above: Vec<String> = lines[..start]
        .iter()
        .rev()
        .take_while(|l| l.starts_with("///") || l.starts_with("#["))
        .filter_map(|l| l.strip_prefix("///"))
        .map(|l| l.trim().to_string())
        .collect();
    above.reverse();
    paragraphs(&above)
}

/// A Rust type of the schema in the words of a config file.
fn toml_type(ty: &str) -> String {
    if let Some(inner) = ty.strip_prefix("Option<").and_then(|t| t.strip_suffix('>')) {
        return format!("{}, optional", toml_type(inner));
    }
    match ty {
        "f64" => "number".into(),
        "usize" | "u64" => "whole number".into(),
        "bool" => "`true` or `false`".into(),
        "String" => "string".into(),
        "Vec<usize>" => "list of whole numbers".into(),
        _ => "one of the values below".into(),
    }
}

/// A section of the config as the page shows it: its source file, its struct, a title, and
/// the games whose configs hold its keys (none: every game's).
struct Section {
    file: &'static str,
    name: &'static str,
    title: &'static str,
    game: Option<GameKind>,
}

/// The sections, in the order of the page.
const SECTIONS: &[Section] = &[
    Section {
        file: "src/config/schema/run.rs",
        name: "RunSettings",
        title: "The run",
        game: None,
    },
    Section {
        file: "src/config/schema/learner.rs",
        name: "LearnerSettings",
        title: "The learner",
        game: None,
    },
    Section {
        file: "src/config/schema/control.rs",
        name: "ControlSettings",
        title: "Continuous control (`game = \"control\"`)",
        game: Some(GameKind::Control),
    },
    Section {
        file: "src/config/schema/control.rs",
        name: "MlpNetwork",
        title: "The MLP actor-critic (`game = \"control\"`)",
        game: Some(GameKind::Control),
    },
    Section {
        file: "src/config/schema/trading.rs",
        name: "TradingSettings",
        title: "The trading game (`game = \"trading\"`)",
        game: Some(GameKind::Trading),
    },
    Section {
        file: "src/config/schema/trading.rs",
        name: "LstmNetwork",
        title: "The LSTM actor-critic (`game = \"trading\"`)",
        game: Some(GameKind::Trading),
    },
];

/// Which games a section's keys mean something for.
fn games(game: Option<GameKind>) -> &'static str {
    match game {
        None => "every game",
        Some(GameKind::Control) => "Pendulum (and Gymnasium environments) only",
        Some(GameKind::Trading) => "the trading game only",
    }
}

/// Every preset's values, as the program loads them (defaults filled in), key by key.
fn preset_values() -> Vec<(&'static str, toml::Table)> {
    PRESETS
        .iter()
        .map(|(name, _)| {
            let config = Config::preset(name).expect("a shipped preset loads");
            let toml::Value::Table(table) = toml::Value::try_from(&config).expect("serialises")
            else {
                panic!("a config serialises to a table");
            };
            (*name, table)
        })
        .collect()
}

/// The page `docs/config.md` as the schema and the presets give it; `read` gives the text of
/// a source file of the schema.
fn render(read: impl Fn(&str) -> String) -> String {
    let (intro, _) = parse_struct(&read("src/config/schema.rs"), "Config");
    let game_doc = parse_enum_doc(&read("src/config/schema.rs"), "GameSettings");
    let sections: Vec<(&Section, String, Vec<Field>)> = SECTIONS
        .iter()
        .map(|section| {
            let (doc, fields) = parse_struct(&read(section.file), section.name);
            (section, doc, fields)
        })
        .collect();
    let presets = preset_values();
    for (name, table) in &presets {
        for key in table.keys().filter(|k| *k != "game") {
            assert!(
                sections
                    .iter()
                    .any(|(_, _, fields)| fields.iter().any(|f| &f.name == key)),
                "preset {name} writes the key `{key}`, which is no field of a section"
            );
        }
    }
    let mut page = String::from("# Configuration reference\n\n");
    page.push_str(&format!(
        "<!-- Generated by tests/config_reference.rs from src/config/schema.rs, its sections in \
         src/config/schema/ and the presets; do not edit by hand: run `{REGENERATE}`. -->\n\n"
    ));
    page.push_str(
        "Every key of a run's config: its meaning, range, the learners and games that use it, and \
         its default, as documented once in `src/config/schema/`, followed by the value each \
         preset gives it. The page is generated from those files and from the presets, and \
         `cargo test` fails when it differs from them; after changing a key or a preset, \
         regenerate it with\n\n",
    );
    page.push_str(&format!("```sh\n{REGENERATE}\n```\n\n"));
    page.push_str(&intro);
    page.push_str(
        "\n\nA preset is chosen with `--preset NAME` (`a2c train trade --preset a2c` loads \
         `trade-a2c`); `--config FILE` lays a partial TOML file over it, and `--set KEY=VALUE` \
         replaces one value on top.\n\n",
    );
    // GitHub's anchors: a heading's text, with `-1`, `-2`, ... after its first repetition.
    let mut seen = std::collections::HashMap::<String, usize>::new();
    let mut anchor = |name: &str| -> String {
        let count = seen.entry(name.to_string()).or_insert(0);
        *count += 1;
        match *count {
            1 => name.to_string(),
            n => format!("{name}-{}", n - 1),
        }
    };
    let mut body = String::new();
    let mut index = Vec::new();
    body.push_str(&format!(
        "\n## The game\n\n### `game`\n\nstring; every game.\n\n{game_doc}\n"
    ));
    index.push(format!("The game: [`game`](#{})", anchor("game")));
    for (section, doc, fields) in &sections {
        body.push_str(&format!("\n## {}\n\n{doc}\n", section.title));
        let mut keys = Vec::new();
        for field in fields {
            keys.push(format!("[`{}`](#{})", field.name, anchor(&field.name)));
            body.push_str(&format!(
                "\n### `{}`\n\n{}; {}.\n\n{}\n",
                field.name,
                toml_type(&field.ty),
                games(section.game),
                field.doc
            ));
        }
        index.push(format!("{}: {}", section.title, keys.join(" · ")));
    }
    page.push_str(&format!(
        "Keys, by section:\n\n- {}.\n",
        index.join(".\n- ")
    ));
    page.push_str(&body);
    page.push_str(
        "\n## The presets' values\n\nAs the program loads each preset (a key a preset leaves out \
         has its default; `none`: not set), one table for each game.\n",
    );
    for game in [GameKind::Control, GameKind::Trading] {
        let of_game: Vec<&(&str, toml::Table)> =
            presets.iter().filter(|(_, t)| is_of(t, game)).collect();
        let names: Vec<&str> = of_game.iter().map(|(name, _)| *name).collect();
        let title = match game {
            GameKind::Control => "Continuous control",
            GameKind::Trading => "Trading",
        };
        page.push_str(&format!(
            "\n### {title} (`game = \"{}\"`)\n\n",
            game.key_value()
        ));
        page.push_str(&format!("| key | {} |\n", names.join(" | ")));
        page.push_str(&format!("|---|{}\n", "---|".repeat(names.len())));
        let mut rows = vec!["game".to_string()];
        for (section, _, fields) in &sections {
            if section.game.is_none_or(|g| g == game) {
                rows.extend(fields.iter().map(|f| f.name.clone()));
            }
        }
        for key in rows {
            let values: Vec<String> = of_game
                .iter()
                .map(|(_, table)| match table.get(&key) {
                    Some(value) => format!("`{value}`"),
                    None => "none".into(),
                })
                .collect();
            page.push_str(&format!("| `{key}` | {} |\n", values.join(" | ")));
        }
    }
    page
}

/// Whether the preset whose values are `table` is of `game`.
fn is_of(table: &toml::Table, game: GameKind) -> bool {
    table.get("game").and_then(|g| g.as_str()) == Some(game.key_value())
}

/// The doc comment of `enum NAME` in `source` (its variants are not keys).
fn parse_enum_doc(source: &str, name: &str) -> String {
    let lines: Vec<&str> = source.lines().map(str::trim).collect();
    doc_above(&lines, line_of(&lines, &format!("pub enum {name} {{")))
}

/// The index of the line `header` in `lines`.
fn line_of(lines: &[&str], header: &str) -> usize {
    lines
        .iter()
        .position(|l| *l == header)
        .unwrap_or_else(|| panic!("the source defines no `{header}`"))
}

#[test]
fn docs_config_md_is_generated_from_the_schema_and_the_presets() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let expected = render(|file| std::fs::read_to_string(root.join(file)).unwrap());
    let page = root.join("docs/config.md");
    if std::env::var_os("A2C_BLESS").is_some_and(|v| v == "1") {
        std::fs::write(&page, &expected).unwrap();
        return;
    }
    let actual = std::fs::read_to_string(&page).unwrap_or_default();
    assert!(
        actual == expected,
        "docs/config.md differs from what src/config/schema/ and the presets give; \
         regenerate it with `{REGENERATE}`"
    );
}

#[test]
fn the_schema_reader_takes_every_documented_field_and_refuses_an_undocumented_one() {
    let source = "/// A config.\n#[derive(Debug)]\npub struct Config {\n    /// The seed,\n    \
                  /// of everything.\n    ///\n    /// Second paragraph.\n    #[serde(default)]\n    \
                  pub seed: u64,\n    /// A limit.\n    pub max_gross_exposure: Option<f64>,\n}\n";
    let (intro, fields) = parse_struct(source, "Config");
    assert_eq!(intro, "A config.");
    let got: Vec<(&str, &str, &str)> = fields
        .iter()
        .map(|f| (f.name.as_str(), f.ty.as_str(), f.doc.as_str()))
        .collect();
    assert_eq!(
        got,
        [
            (
                "seed",
                "u64",
                "The seed, of everything.\n\nSecond paragraph."
            ),
            ("max_gross_exposure", "Option<f64>", "A limit."),
        ]
    );
    assert_eq!(toml_type("Option<f64>"), "number, optional");
    let undocumented = std::panic::catch_unwind(|| {
        parse_struct("pub struct Config {\n    pub seed: u64,\n}\n", "Config");
    });
    assert!(undocumented.is_err());
}
