//! Loading settings: presets, partial TOML files and `--set key=value` overrides, merged in that
//! order, with messages that name where a bad value came from and what was expected.

use super::schema::{Config, PRESETS};
use crate::error::{Error, Result};
use crate::text::{clip, one_line, quote};
use serde::Deserialize;
use std::path::Path;

impl Config {
    /// The named preset.
    pub fn preset(name: &str) -> Result<Self> {
        let Some((_, text)) = PRESETS.iter().find(|(n, _)| *n == name) else {
            let names: Vec<&str> = PRESETS.iter().map(|(n, _)| *n).collect();
            return Err(Error::Argument(format!(
                "unknown preset `{name}`; the presets are: {}",
                names.join(", ")
            )));
        };
        let origin = format!("preset {name}");
        let table = parse_table(text, &origin)?;
        let config = Config::deserialize(toml::Value::Table(table)).map_err(|e| Error::Config {
            origin: origin.clone(),
            message: e.to_string(),
        })?;
        config.validate(&origin)?;
        Ok(config)
    }

    /// Replaces the values that the TOML `text` sets; `origin` names the text in messages.
    pub fn merge_toml(&self, text: &str, origin: &str) -> Result<Self> {
        let user = parse_table(text, origin)?;
        let mut config = self.clone();
        for (key, value) in user {
            let line = line_of_key(text, &key);
            let origin = match line {
                Some(line) => format!("{origin}, line {line}"),
                None => origin.to_string(),
            };
            config = config.with_value(&key, value, &origin)?;
        }
        Ok(config)
    }

    /// Replaces the values set in the TOML file at `path`.
    pub fn merge_file(&self, path: &Path) -> Result<Self> {
        self.merge_toml(&read_text(path)?, &path.display().to_string())
    }

    /// The config of a Pendulum run: `preset` (if given), else the preset named by the file's
    /// `algorithm` key (so that a run's own `config.toml` reads back exactly, keys it leaves
    /// out included), else `book`; then the values of `file`. Returns the preset's name too.
    pub fn load(preset: Option<&str>, file: Option<&Path>) -> Result<(String, Self)> {
        let preset = preset.map(|p| game_preset(p, Game::Pendulum)).transpose()?;
        Self::load_for("", preset.as_deref(), file)
    }

    /// The config of a trading run, as [`Config::load`] but from the `trade-` presets
    /// (`--preset book` is `trade-book`). Returns the short preset name (`book`).
    pub fn load_trade(preset: Option<&str>, file: Option<&Path>) -> Result<(String, Self)> {
        let preset = preset.map(|p| game_preset(p, Game::Trading)).transpose()?;
        let (name, config) = Self::load_for("trade-", preset.as_deref(), file)?;
        Ok((name.trim_start_matches("trade-").to_string(), config))
    }

    fn load_for(prefix: &str, preset: Option<&str>, file: Option<&Path>) -> Result<(String, Self)> {
        let text = file.map(read_text).transpose()?;
        let named_in_file = text
            .as_deref()
            .and_then(|t| t.parse::<toml::Table>().ok())
            .and_then(|t| t.get("algorithm")?.as_str().map(|a| format!("{prefix}{a}")))
            .filter(|a| PRESETS.iter().any(|(name, _)| name == a));
        let name = preset
            .map(|p| format!("{prefix}{p}"))
            .or(named_in_file)
            .unwrap_or_else(|| format!("{prefix}book"));
        let mut config = Config::preset(&name)?;
        if let (Some(text), Some(path)) = (text, file) {
            config = config.merge_toml(&text, &path.display().to_string())?;
        }
        Ok((name, config))
    }

    /// Applies one `key=value` override; the value is read as TOML (`0.95`, `true`, `"v0"`),
    /// and a bare word is taken as a string (`log_density=exact`).
    pub fn apply_override(&self, assignment: &str) -> Result<Self> {
        let origin = format!("--set {}", quote(assignment));
        let Some((key, raw)) = assignment.split_once('=') else {
            return Err(Error::Config {
                origin,
                message: "expected KEY=VALUE, for example --set gamma=0.95".into(),
            });
        };
        let (key, raw) = (key.trim(), raw.trim());
        let value = match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
            // A bare date (`data_from=2005-01-01`) is TOML's date type; the config holds text.
            Ok(t) if matches!(t.get("v"), Some(toml::Value::Datetime(_))) => {
                toml::Value::String(raw.to_string())
            }
            Ok(mut t) => t.remove("v").expect("the table has the key just parsed"),
            Err(_) => toml::Value::String(raw.to_string()),
        };
        self.with_value(key, value, &origin)
    }

    /// The config with `change` made to its fields, validated as every config is: the typed
    /// way for code to change a setting (a flag of the command line, a fold's dates, a seed),
    /// where [`apply_override`](Self::apply_override) reads a person's `key=value`. An error
    /// names `origin`, where the value came from (`--universe 0`).
    pub fn changed(&self, origin: &str, change: impl FnOnce(&mut Config)) -> Result<Self> {
        let mut config = self.clone();
        change(&mut config);
        config.validate(origin)?;
        Ok(config)
    }

    /// The config with `key` set to `value`, checked for type and range.
    fn with_value(&self, key: &str, value: toml::Value, origin: &str) -> Result<Self> {
        let known = known_keys();
        if !known.contains_key(key) {
            return Err(Error::Config {
                origin: origin.to_string(),
                message: one_line(&unknown_key_message(key, &known)),
            });
        }
        let mut table = self.to_table();
        table.insert(key.to_string(), value.clone());
        let config = Config::deserialize(toml::Value::Table(table)).map_err(|e| Error::Config {
            origin: origin.to_string(),
            // serde's message may quote the value whole.
            message: format!(
                "`{key}` = {}: {}",
                quote(&value.to_string()),
                clip(e.message(), 200)
            ),
        })?;
        config.validate(origin)?;
        Ok(config)
    }

    /// The config as a TOML table.
    fn to_table(&self) -> toml::Table {
        toml::Table::try_from(self).expect("a config always serialises")
    }

    /// The config as TOML text, as the run folder keeps it.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a config always serialises")
    }
}

impl Config {
    /// The name of every key a config can hold, optional ones included.
    pub fn key_names() -> Vec<String> {
        known_keys().keys().cloned().collect()
    }
}

/// Every key a config can hold (optional ones included), as a table.
fn known_keys() -> toml::Table {
    let mut all = Config::preset("book").expect("the book preset is valid");
    all.solve_threshold = Some(0.0);
    all.target_eval_return = Some(0.0);
    all.universe_size = Some(1);
    all.data_to = Some(String::new());
    all.max_gross_exposure = Some(1.0);
    all.initial_variance = Some(1.0);
    all.clip_range_vf = Some(1.0);
    all.features = vec![crate::market::features::Feature::Volatility];
    all.to_table()
}

/// The UTF-8 text of the file at `path`.
fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| match e.kind() {
        std::io::ErrorKind::InvalidData => Error::bad_file(path, "is not UTF-8 text"),
        _ => Error::bad_file(path, format!("cannot be read: {e}")),
    })
}

fn parse_table(text: &str, origin: &str) -> Result<toml::Table> {
    text.parse::<toml::Table>().map_err(|e| {
        let place = e
            .span()
            .map(|span| format!(", line {}", text[..span.start].matches('\n').count() + 1))
            .unwrap_or_default();
        Error::Config {
            origin: format!("{origin}{place}"),
            message: format!("not valid TOML: {}", clip(e.message(), 200)),
        }
    })
}

/// The games whose presets `--preset` names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Game {
    Pendulum,
    Trading,
}

impl Game {
    /// The short names of the game's presets (the trading ones without `trade-`).
    fn presets(self) -> Vec<&'static str> {
        let trading = |n: &&str| n.starts_with("trade-");
        match self {
            Game::Pendulum => PRESETS
                .iter()
                .map(|(n, _)| *n)
                .filter(|n| !trading(n))
                .collect(),
            Game::Trading => PRESETS
                .iter()
                .filter_map(|(n, _)| n.strip_prefix("trade-"))
                .collect(),
        }
    }

    fn name(self) -> &'static str {
        match self {
            Game::Pendulum => "Pendulum",
            Game::Trading => "the trading game",
        }
    }
}

/// The short name of the `game`'s preset that `given` names, in any case (`A2C` is `a2c`;
/// the trading game takes `trade-a2c` for `a2c` too), or a message that suggests the nearest
/// one or says which game the preset belongs to.
fn game_preset(given: &str, game: Game) -> Result<String> {
    let lower = given.to_lowercase();
    let own = game.presets();
    let wanted = match game {
        Game::Trading => lower.strip_prefix("trade-").unwrap_or(&lower).to_string(),
        Game::Pendulum => lower.clone(),
    };
    if own.contains(&wanted.as_str()) {
        return Ok(wanted);
    }
    let listed = own.join(", ");
    let belongs_elsewhere = match game {
        Game::Pendulum => lower
            .strip_prefix("trade-")
            .filter(|short| Game::Trading.presets().contains(short))
            .map(|short| format!("the trading game's (`a2c train trade --preset {short}`)")),
        Game::Trading => Game::Pendulum
            .presets()
            .contains(&wanted.as_str())
            .then(|| format!("Pendulum's only (`a2c train pendulum --preset {wanted}`)")),
    };
    if let Some(whose) = belongs_elsewhere {
        return Err(Error::Argument(format!(
            "preset `{}` is {whose}; {}'s presets are: {listed}",
            quote(given),
            game.name()
        )));
    }
    let nearest = own
        .iter()
        .map(|n| (strsim::levenshtein(&wanted, n), *n))
        .min()
        .filter(|(d, _)| *d <= 2);
    Err(Error::Argument(match nearest {
        Some((_, n)) => format!(
            "unknown preset `{}`; did you mean `{n}`? {}'s presets are: {listed}",
            quote(given),
            game.name()
        ),
        None => format!(
            "unknown preset `{}`; {}'s presets are: {listed}",
            quote(given),
            game.name()
        ),
    }))
}

/// The 1-based line on which `key` is assigned in `text`, if it can be found.
fn line_of_key(text: &str, key: &str) -> Option<usize> {
    text.lines()
        .position(|line| {
            line.trim_start()
                .strip_prefix(key)
                .is_some_and(|rest| rest.trim_start().starts_with('='))
        })
        .map(|i| i + 1)
}

fn unknown_key_message(key: &str, table: &toml::Table) -> String {
    let nearest = table
        .keys()
        .map(|k| (strsim::levenshtein(key, k), k))
        .min()
        .filter(|(d, _)| *d <= 3);
    match nearest {
        Some((_, k)) => format!("unknown key `{}`; did you mean `{k}`?", quote(key)),
        None => {
            let keys: Vec<&str> = table.keys().map(String::as_str).collect();
            format!(
                "unknown key `{}`; the keys are: {}",
                quote(key),
                keys.join(", ")
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Algorithm;
    use crate::env::PendulumVersion;
    use crate::nn::OptimizerKind;
    use crate::policy::{LogDensity, Spread};

    fn book() -> Config {
        Config::preset("book").unwrap()
    }

    fn message(e: Error) -> String {
        assert!(e.is_bad_input(), "{e}");
        e.to_string()
    }

    #[test]
    fn the_book_preset_has_the_reference_values() {
        let c = book();
        assert_eq!(c.algorithm, Algorithm::Book);
        assert_eq!((c.gamma, c.actor_lr, c.critic_lr), (0.9, 1e-4, 1e-3));
        assert_eq!((c.adam_beta1, c.adam_beta2, c.adam_eps), (0.9, 0.999, 1e-7));
        assert_eq!(
            (c.replay_capacity, c.batch_size, c.reward_scale),
            (2000, 1, 0.1)
        );
        assert_eq!((c.max_episodes, c.max_episode_steps), (3000, 200));
        assert!(c.time_limit_is_terminal && c.store_clipped_action);
        assert_eq!(c.log_density, LogDensity::PdfPlusEpsilon);
        assert_eq!((c.solve_threshold, c.solve_window), (Some(-20.0), 10));
        assert_eq!(c.entropy_coef, 0.01);
        assert_eq!(c.hidden_layers, vec![30]);
        assert_eq!(c.policy_spread, Spread::VarianceHead);
        assert_eq!(c.optimizer, OptimizerKind::Adam);
    }

    #[test]
    fn overrides_set_values_of_each_type() {
        let c = book()
            .apply_override("gamma=0.95")
            .unwrap()
            .apply_override("log_density=exact")
            .unwrap()
            .apply_override("time_limit_is_terminal = false")
            .unwrap()
            .apply_override("pendulum_version=\"v0\"")
            .unwrap();
        assert_eq!(c.gamma, 0.95);
        assert_eq!(c.log_density, LogDensity::Exact);
        assert!(!c.time_limit_is_terminal);
        assert_eq!(c.pendulum_version, PendulumVersion::V0);
    }

    #[test]
    fn the_written_config_reads_back_identically() {
        let c = book().apply_override("seed=42").unwrap();
        assert_eq!(book().merge_toml(&c.to_toml(), "x").unwrap(), c);
    }

    #[test]
    fn every_key_is_named_optional_ones_included() {
        let names = Config::key_names();
        for key in [
            "gamma",
            "max_gross_exposure",
            "features",
            "exposure_action",
            "seed",
        ] {
            assert!(names.iter().any(|n| n == key), "{key} in {names:?}");
        }
        // One per field of the config, each once.
        let fields = book().to_table().len();
        assert!(
            names.len() > fields,
            "{} names, {fields} set in the book",
            names.len()
        );
        let mut unique = names.clone();
        unique.dedup();
        assert_eq!(unique, names);
    }

    #[test]
    fn unknown_keys_suggest_the_nearest() {
        let e = message(book().apply_override("gama=0.5").unwrap_err());
        assert!(e.contains("did you mean `gamma`"), "{e}");
        let e = message(
            book()
                .merge_toml("seed = 1\nactor_rl = 0.1\n", "my.toml")
                .unwrap_err(),
        );
        assert!(
            e.starts_with("my.toml, line 2:") && e.contains("`actor_lr`"),
            "{e}"
        );
    }

    #[test]
    fn wrong_types_and_ranges_name_the_key_and_expectation() {
        let e = message(book().apply_override("gamma=fast").unwrap_err());
        assert!(
            e.contains("--set gamma=fast") && e.contains("`gamma`"),
            "{e}"
        );
        let e = message(book().apply_override("gamma=1.5").unwrap_err());
        assert!(e.contains("(0, 1]"), "{e}");
        let e = message(book().apply_override("actor_lr=-1e-3").unwrap_err());
        assert!(e.contains("`actor_lr`") && e.contains("> 0"), "{e}");
        let e = message(book().apply_override("replay_capacity=0").unwrap_err());
        assert!(e.contains("from 1 to"), "{e}");
        let e = message(book().apply_override("batch_size=5000").unwrap_err());
        assert!(e.contains("replay_capacity"), "{e}");
        let e = message(book().apply_override("seed=-3").unwrap_err());
        assert!(e.contains("`seed`"), "{e}");
        let e = message(book().apply_override("nothing").unwrap_err());
        assert!(e.contains("KEY=VALUE"), "{e}");
        let e = message(book().merge_toml("gamma = [", "bad.toml").unwrap_err());
        assert!(
            e.contains("bad.toml, line 1") && e.contains("not valid TOML"),
            "{e}"
        );
        let e = message(book().merge_toml("\n\ngamma = 0\n", "z.toml").unwrap_err());
        assert!(e.starts_with("z.toml, line 3:"), "{e}");
        // The group baseline needs other environments, and a rollout learner.
        let e = message(book().apply_override("group_baseline=true").unwrap_err());
        assert!(
            e.contains("`group_baseline`") && e.contains("n_envs"),
            "{e}"
        );
        let a2c = Config::preset("a2c").unwrap();
        let one = a2c.apply_override("n_envs=1").unwrap();
        let e = message(one.apply_override("group_baseline=true").unwrap_err());
        assert!(e.contains("at least 2"), "{e}");
        assert!(
            a2c.apply_override("group_baseline=true")
                .unwrap()
                .group_baseline
        );
        let trade = Config::preset("trade-a2c").unwrap();
        let e = message(
            trade
                .apply_override("reward={ mean_variance = { risk_aversion = -2.0 } }")
                .unwrap_err(),
        );
        assert!(
            e.contains("reward.mean_variance.risk_aversion") && e.contains("[0, 1000]"),
            "{e}"
        );
        for (allocation, key) in [
            ("residual", "allocation.residual.max_tilt"),
            ("managed_residual", "allocation.managed_residual.max_tilt"),
        ] {
            let e = message(
                trade
                    .apply_override(&format!(
                        "allocation={{ {allocation} = {{ max_tilt = 0.0 }} }}"
                    ))
                    .unwrap_err(),
            );
            assert!(e.contains(key) && e.contains("(0, 100]"), "{e}");
        }
        let managed = Config::preset("trade-managed").unwrap();
        assert_eq!(
            managed.allocation,
            crate::market::trading::Allocation::ManagedResidual { max_tilt: 1.0 }
        );
        assert!(!managed.exposure_action);
    }

    #[test]
    fn features_are_named_options_each_given_once() {
        use crate::market::features::Feature;
        let c = book()
            .apply_override(r#"features=["market", "volatility"]"#)
            .unwrap()
            .apply_override("exposure_action=true")
            .unwrap();
        assert_eq!(c.features, vec![Feature::Market, Feature::Volatility]);
        assert!(c.exposure_action);
        assert_eq!(book().merge_toml(&c.to_toml(), "x").unwrap(), c);
        let e = message(
            book()
                .apply_override(r#"features=["market", "market"]"#)
                .unwrap_err(),
        );
        assert!(e.contains("`features`") && e.contains("distinct"), "{e}");
        let e = message(book().apply_override(r#"features=["carry"]"#).unwrap_err());
        assert!(
            e.contains("`features`") && e.contains("momentum_rank"),
            "{e}"
        );
    }

    #[test]
    fn a_run_config_reads_back_exactly_on_the_preset_it_names() {
        let a2c = Config::preset("a2c").unwrap();
        assert_eq!(a2c.solve_threshold, None);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("config.toml");
        std::fs::write(&path, a2c.to_toml()).unwrap();
        let (name, read) = Config::load(None, Some(&path)).unwrap();
        assert_eq!((name.as_str(), &read), ("a2c", &a2c));
        // An explicit preset still wins, and no file means the book.
        assert_eq!(Config::load(Some("book"), Some(&path)).unwrap().0, "book");
        assert_eq!(
            Config::load(None, None).unwrap().1,
            Config::preset("book").unwrap()
        );
    }

    #[test]
    fn unknown_preset_lists_the_presets() {
        let e = message(Config::preset("fast").unwrap_err());
        assert!(e.contains("book"), "{e}");
    }
}
