//! Loading settings: presets, partial TOML files and `--set key=value` overrides, merged in that
//! order, with messages that name where a bad value came from and what was expected.

use super::schema::{Config, ControlSettings, GameKind, TradingSettings, PRESETS};
use super::stored::{keys, unknown_key_message, GAME_KEY};
use crate::error::{Error, Result};
use crate::text::{clip, one_line, quote};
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
        let game = match name.starts_with("trade-") {
            true => GameKind::Trading,
            false => GameKind::Control,
        };
        let config = Config::from_stored(parse_table(text, &origin)?, game).map_err(|message| {
            Error::Config {
                origin: origin.clone(),
                message,
            }
        })?;
        config.validate(&origin)?;
        Ok(config)
    }

    /// Replaces the values that the TOML `text` sets; `origin` names the text in messages.
    ///
    /// A file without a `game` key that holds keys of both games (as a `config.toml` written
    /// before configs named their game does) is read without the other game's, with a
    /// warning; anywhere else a key of the other game is an error.
    pub fn merge_toml(&self, text: &str, origin: &str) -> Result<Self> {
        let mut user = parse_table(text, origin)?;
        let game = self.game_kind();
        let only_of = |game: GameKind| -> Vec<String> {
            let own = user
                .keys()
                .filter(|key| keys().only_other_than(game.other(), key));
            own.cloned().collect()
        };
        let (own, other) = (only_of(game), only_of(game.other()));
        if !user.contains_key(GAME_KEY) && !own.is_empty() && !other.is_empty() {
            tracing::warn!(
                "{origin}: left out the keys it holds of {} ({}): they mean nothing for {}",
                game.other().name(),
                other.join(", "),
                game.name()
            );
            user.retain(|key, _| !other.iter().any(|o| o == key));
        }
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
        let preset = preset
            .map(|p| game_preset(p, GameKind::Control))
            .transpose()?;
        Self::load_for("", preset.as_deref(), file)
    }

    /// The config of a trading run, as [`Config::load`] but from the `trade-` presets
    /// (`--preset book` is `trade-book`). Returns the short preset name (`book`).
    pub fn load_trade(preset: Option<&str>, file: Option<&Path>) -> Result<(String, Self)> {
        let preset = preset
            .map(|p| game_preset(p, GameKind::Trading))
            .transpose()?;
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
        self.changed_where(origin, |config| {
            change(config);
            Ok(())
        })
    }

    /// The config with `change` made to its trading settings, validated (see
    /// [`changed`](Self::changed)); an error where the config is not the trading game's.
    pub fn changed_trading(
        &self,
        origin: &str,
        change: impl FnOnce(&mut TradingSettings),
    ) -> Result<Self> {
        self.changed_where(origin, |config| config.trading_mut().map(change))
    }

    /// The config with `change` made to its continuous-control settings, validated (see
    /// [`changed`](Self::changed)); an error where the config is the trading game's.
    pub fn changed_control(
        &self,
        origin: &str,
        change: impl FnOnce(&mut ControlSettings),
    ) -> Result<Self> {
        self.changed_where(origin, |config| config.control_mut().map(change))
    }

    /// The config with `change` made, which fails where the part it changes is not there,
    /// then validated.
    fn changed_where(
        &self,
        origin: &str,
        change: impl FnOnce(&mut Config) -> Result<()>,
    ) -> Result<Self> {
        let mut config = self.clone();
        change(&mut config)?;
        config.validate(origin)?;
        Ok(config)
    }

    /// The config with `key` set to `value`, checked for type and range: the way to change a
    /// setting by its name, as a person's `key=value` and the Python package's keyword
    /// arguments do. `origin` names where the value came from.
    pub fn with_value(&self, key: &str, value: toml::Value, origin: &str) -> Result<Self> {
        let fail = |message: String| Error::Config {
            origin: origin.to_string(),
            message,
        };
        let game = self.game_kind();
        if key == GAME_KEY {
            return match value.as_str() == Some(game.key_value()) {
                true => Ok(self.clone()),
                false => Err(fail(format!(
                    "`{GAME_KEY}` = {}: expected \"{}\" in a config of {} (`{}`)",
                    quote(&value.to_string()),
                    game.key_value(),
                    game.name(),
                    game.command()
                ))),
            };
        }
        if keys().only_other_than(game, key) {
            let other = game.other();
            return Err(fail(format!(
                "`{key}` is {}'s setting (`{}`); it means nothing for {}",
                other.name(),
                other.command(),
                game.name()
            )));
        }
        if !keys().of(game).contains(key) {
            return Err(fail(one_line(&unknown_key_message(key, keys().of(game)))));
        }
        let mut table = self.to_table();
        table.insert(key.to_string(), value.clone());
        // serde's message may quote the value whole.
        let config = Config::try_from(table).map_err(|message| {
            fail(format!(
                "`{key}` = {}: {}",
                quote(&value.to_string()),
                clip(&message, 200)
            ))
        })?;
        config.validate(origin)?;
        Ok(config)
    }

    /// The config as a TOML table.
    pub(super) fn to_table(&self) -> toml::Table {
        toml::Table::try_from(self).expect("a config always serialises")
    }

    /// The config as TOML text, as the run folder keeps it.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a config always serialises")
    }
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

/// The short names of the presets of `game` (the trading ones without `trade-`).
fn presets_of(game: GameKind) -> Vec<&'static str> {
    let names = PRESETS.iter().map(|(n, _)| *n);
    match game {
        GameKind::Control => names.filter(|n| !n.starts_with("trade-")).collect(),
        GameKind::Trading => names.filter_map(|n| n.strip_prefix("trade-")).collect(),
    }
}

/// The short name of the `game`'s preset that `given` names, in any case (`A2C` is `a2c`;
/// the trading game takes `trade-a2c` for `a2c` too), or a message that suggests the nearest
/// one or says which game the preset belongs to.
fn game_preset(given: &str, game: GameKind) -> Result<String> {
    let lower = given.to_lowercase();
    let own = presets_of(game);
    let wanted = match game {
        GameKind::Trading => lower.strip_prefix("trade-").unwrap_or(&lower).to_string(),
        GameKind::Control => lower.clone(),
    };
    if own.contains(&wanted.as_str()) {
        return Ok(wanted);
    }
    let listed = own.join(", ");
    let belongs_elsewhere = match game {
        GameKind::Control => lower
            .strip_prefix("trade-")
            .filter(|short| presets_of(GameKind::Trading).contains(short))
            .map(|short| format!("the trading game's (`a2c train trade --preset {short}`)")),
        GameKind::Trading => presets_of(GameKind::Control)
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
        assert_eq!(c.run.algorithm, Algorithm::Book);
        assert_eq!(
            (c.learner.gamma, c.learner.actor_lr, c.learner.critic_lr),
            (0.9, 1e-4, 1e-3)
        );
        assert_eq!(
            (
                c.learner.adam_beta1,
                c.learner.adam_beta2,
                c.learner.adam_eps
            ),
            (0.9, 0.999, 1e-7)
        );
        assert_eq!(
            (
                c.learner.replay_capacity,
                c.learner.batch_size,
                c.learner.reward_scale
            ),
            (2000, 1, 0.1)
        );
        assert_eq!((c.run.max_episodes, c.run.max_episode_steps), (3000, 200));
        assert!(c.learner.time_limit_is_terminal && c.learner.store_clipped_action);
        assert_eq!(c.learner.log_density, LogDensity::PdfPlusEpsilon);
        assert_eq!(
            (c.run.solve_threshold, c.run.solve_window),
            (Some(-20.0), 10)
        );
        assert_eq!(c.learner.entropy_coef, 0.01);
        let network = &c.control().unwrap().network;
        assert_eq!(network.hidden_layers, vec![30]);
        assert_eq!(network.policy_spread, Spread::VarianceHead);
        assert_eq!(c.learner.optimizer, OptimizerKind::Adam);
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
        assert_eq!(c.learner.gamma, 0.95);
        assert_eq!(c.learner.log_density, LogDensity::Exact);
        assert!(!c.learner.time_limit_is_terminal);
        assert_eq!(c.control().unwrap().pendulum_version, PendulumVersion::V0);
    }

    #[test]
    fn the_written_config_reads_back_identically() {
        let c = book().apply_override("seed=42").unwrap();
        assert_eq!(book().merge_toml(&c.to_toml(), "x").unwrap(), c);
    }

    #[test]
    fn every_key_is_named_optional_ones_included_each_game_its_own() {
        let trading = Config::key_names(GameKind::Trading);
        let control = Config::key_names(GameKind::Control);
        for key in ["game", "gamma", "seed", "mean_init_scale"] {
            assert!(trading.iter().any(|n| n == key), "{key} in {trading:?}");
            assert!(control.iter().any(|n| n == key), "{key} in {control:?}");
        }
        for key in [
            "max_gross_exposure",
            "features",
            "exposure_action",
            "data_to",
        ] {
            assert!(trading.iter().any(|n| n == key), "{key} in {trading:?}");
            assert!(!control.iter().any(|n| n == key), "{key} in {control:?}");
        }
        for key in [
            "pendulum_g",
            "hidden_layers",
            "target_eval_return",
            "sde_sample_freq",
        ] {
            assert!(control.iter().any(|n| n == key), "{key} in {control:?}");
            assert!(!trading.iter().any(|n| n == key), "{key} in {trading:?}");
        }
        // More names than the book sets (the optional ones), each once.
        assert!(control.len() > book().to_table().len());
        let mut unique = control.clone();
        unique.dedup();
        assert_eq!(unique, control);
    }

    /// A config as a file of an earlier version held it: every key of both games, no `game`.
    fn legacy_text(config: &Config) -> String {
        let other = match config.game_kind() {
            GameKind::Control => Config::preset("trade-book").unwrap(),
            GameKind::Trading => book(),
        };
        let own = Config::key_names(config.game_kind());
        let mut table = other.to_table();
        table.retain(|key, _| !own.iter().any(|k| k == key));
        table.extend(config.to_table());
        table.remove(GAME_KEY);
        toml::to_string(&table).unwrap()
    }

    #[test]
    fn files_of_earlier_versions_holding_both_games_keys_read_as_their_game() {
        for (preset, game) in [
            ("a2c", GameKind::Control),
            ("trade-managed", GameKind::Trading),
        ] {
            let config = Config::preset(preset)
                .unwrap()
                .apply_override("seed=7")
                .unwrap();
            let text = legacy_text(&config);
            assert!(
                text.contains("pendulum_g") && text.contains("data_from"),
                "{text}"
            );
            assert_eq!(Config::from_stored_toml(&text, game).unwrap(), config);
            // A user's file: read on the preset, the other game's keys left out.
            let base = Config::preset(preset).unwrap();
            assert_eq!(base.merge_toml(&text, "old.toml").unwrap(), config);
            // The same keys in JSON (a checkpoint's or resume file's config).
            let mut json =
                serde_json::to_value(toml::from_str::<toml::Table>(&text).unwrap()).unwrap();
            Config::upgrade_stored_json(&mut json, game);
            assert_eq!(serde_json::from_value::<Config>(json).unwrap(), config);
        }
    }

    #[test]
    fn a_config_names_its_game_and_refuses_the_other_games_keys() {
        let text = book().to_toml();
        assert!(text.starts_with("algorithm = \"book\"\n"), "{text}");
        assert!(text.contains("\ngame = \"control\"\n"), "{text}");
        let trade = Config::preset("trade-book").unwrap();
        assert!(trade.to_toml().contains("\ngame = \"trading\"\n"));
        assert!(!trade.to_toml().contains("pendulum_g"));
        assert!(!text.contains("data_from"));
        // A key of the other game, by `--set` or in a file that names its game.
        let e = message(trade.apply_override("pendulum_g=9.8").unwrap_err());
        assert!(
            e.contains("`pendulum_g` is Pendulum's setting (`a2c train pendulum`)")
                && e.contains("means nothing for the trading game"),
            "{e}"
        );
        let e = message(book().apply_override("cost_bps=10").unwrap_err());
        assert!(
            e.contains("`cost_bps` is the trading game's setting"),
            "{e}"
        );
        let e = message(
            book()
                .merge_toml("game = \"control\"\ndata_from = \"2010-01-01\"\n", "f.toml")
                .unwrap_err(),
        );
        assert!(
            e.starts_with("f.toml, line 2:") && e.contains("`data_from`"),
            "{e}"
        );
        // A file of the other game only is refused, not read without its keys.
        let e = message(
            trade
                .merge_toml("target_eval_return = 10.0\n", "t.toml")
                .unwrap_err(),
        );
        assert!(
            e.contains("`target_eval_return` is Pendulum's setting"),
            "{e}"
        );
        // The `game` key of a file must be the config's.
        let e = message(
            book()
                .merge_toml("game = \"trading\"\n", "g.toml")
                .unwrap_err(),
        );
        assert!(e.contains("expected \"control\""), "{e}");
        assert_eq!(
            book().merge_toml("game = \"control\"\n", "g.toml").unwrap(),
            book()
        );
        // A stored config without its game, or of an unknown one, does not read.
        let mut table = book().to_table();
        table.remove(GAME_KEY);
        assert!(Config::try_from(table)
            .unwrap_err()
            .contains("no `game` key"));
        let mut table = book().to_table();
        table.insert(GAME_KEY.into(), "chess".into());
        assert!(Config::try_from(table)
            .unwrap_err()
            .contains("\"control\" or \"trading\""));
        let stored = Config::from_stored_toml(&text, GameKind::Trading).unwrap_err();
        assert!(stored.contains("expected \"trading\""), "{stored}");
    }

    #[test]
    fn typed_changes_reach_their_section_and_are_validated() {
        let trade = Config::preset("trade-a2c").unwrap();
        let changed = trade
            .changed_trading("--cost-bps 25", |t| t.cost_bps = 25.0)
            .unwrap();
        assert_eq!(changed.trading().unwrap().cost_bps, 25.0);
        let e = message(
            trade
                .changed_trading("--cost-bps -1", |t| t.cost_bps = -1.0)
                .unwrap_err(),
        );
        assert!(
            e.starts_with("--cost-bps -1:") && e.contains("`cost_bps`"),
            "{e}"
        );
        assert!(book()
            .changed_trading("--cost-bps 25", |t| t.cost_bps = 25.0)
            .is_err());
        assert!(trade
            .changed_control("--target 1", |c| c.pendulum_g = 1.0)
            .is_err());
        let e = book().trading().unwrap_err().to_string();
        assert!(
            e.contains("game = \"control\"") && e.contains("game = \"trading\""),
            "{e}"
        );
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
                .learner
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
        let managed = managed.trading().unwrap();
        assert_eq!(
            managed.allocation,
            crate::market::trading::Allocation::ManagedResidual { max_tilt: 1.0 }
        );
        assert!(!managed.exposure_action);
    }

    #[test]
    fn features_are_named_options_each_given_once() {
        use crate::market::features::Feature;
        let trade = Config::preset("trade-book").unwrap();
        let c = trade
            .apply_override(r#"features=["market", "volatility"]"#)
            .unwrap()
            .apply_override("exposure_action=true")
            .unwrap();
        let trading = c.trading().unwrap();
        assert_eq!(
            trading.network.features,
            vec![Feature::Market, Feature::Volatility]
        );
        assert!(trading.exposure_action);
        assert_eq!(trade.merge_toml(&c.to_toml(), "x").unwrap(), c);
        let e = message(
            trade
                .apply_override(r#"features=["market", "market"]"#)
                .unwrap_err(),
        );
        assert!(e.contains("`features`") && e.contains("distinct"), "{e}");
        let e = message(trade.apply_override(r#"features=["carry"]"#).unwrap_err());
        assert!(
            e.contains("`features`") && e.contains("momentum_rank"),
            "{e}"
        );
    }

    #[test]
    fn a_run_config_reads_back_exactly_on_the_preset_it_names() {
        let a2c = Config::preset("a2c").unwrap();
        assert_eq!(a2c.run.solve_threshold, None);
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
