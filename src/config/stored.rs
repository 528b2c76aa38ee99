//! Configs as tables: which keys each game's configs hold (read from the sections' fields,
//! the only list of them), the reading of a flat table into the sections, and the files
//! written before configs named their game (which hold every key of both games).

use super::schema::{Config, GameKind, GameSettings, LearnerSettings, RunSettings, PRESETS};
use crate::text::{clip, quote};
use serde::Deserialize;
use std::collections::BTreeSet;
use std::sync::OnceLock;

impl Config {
    /// The config that `table` holds whole, as a preset, a run folder's `config.toml` or a
    /// checkpoint keeps it, for the game `game`. A table without a `game` key is a preset or a
    /// file written before configs named their game (those hold every key of both games): it
    /// is read as `game`'s, without the other game's keys.
    pub fn from_stored(
        mut table: toml::Table,
        game: GameKind,
    ) -> std::result::Result<Self, String> {
        if let Some(named) = table
            .get(GAME_KEY)
            .filter(|g| g.as_str() != Some(game.key_value()))
        {
            return Err(format!(
                "`{GAME_KEY}` = {}: expected \"{}\", a config of {} (`{}`)",
                quote(&named.to_string()),
                game.key_value(),
                game.name(),
                game.command()
            ));
        }
        if !table.contains_key(GAME_KEY) {
            table.retain(|key, _| !keys().only_other_than(game, key));
            table.insert(GAME_KEY.into(), game.key_value().into());
        }
        Config::try_from(table)
    }

    /// The config of the TOML text `text`, as [`Config::from_stored`] reads a table.
    pub fn from_stored_toml(text: &str, game: GameKind) -> std::result::Result<Self, String> {
        let table = text
            .parse::<toml::Table>()
            .map_err(|e| format!("not valid TOML: {}", clip(e.message(), 200)))?;
        Config::from_stored(table, game)
    }

    /// Gives the config that `value` (a JSON object) holds the key `game` of `game` where it
    /// has none, without the other game's keys: a checkpoint, resume file or record written
    /// before configs named their game reads as one written now.
    pub fn upgrade_stored_json(value: &mut serde_json::Value, game: GameKind) {
        if let Some(object) = value.as_object_mut() {
            if !object.contains_key(GAME_KEY) {
                object.retain(|key, _| !keys().only_other_than(game, key));
                object.insert(GAME_KEY.into(), game.key_value().into());
            }
        }
    }

    /// The name of every key a config of `game` can hold, optional ones included.
    pub fn key_names(game: GameKind) -> Vec<String> {
        keys().of(game).iter().cloned().collect()
    }
}

/// The key that names a config's game.
pub(super) const GAME_KEY: &str = "game";

impl TryFrom<toml::Table> for Config {
    type Error = String;

    /// The config that `table` holds: its `game` key says which game's section the table
    /// holds; each section takes its own keys, and a key of no section is refused.
    fn try_from(table: toml::Table) -> std::result::Result<Self, String> {
        let game = match table.get(GAME_KEY) {
            None => return Err(format!("no `{GAME_KEY}` key (\"control\" or \"trading\")")),
            Some(value) => [GameKind::Control, GameKind::Trading]
                .into_iter()
                .find(|game| value.as_str() == Some(game.key_value()))
                .ok_or_else(|| {
                    format!(
                        "`{GAME_KEY}` = {}: expected \"control\" or \"trading\"",
                        quote(&value.to_string())
                    )
                })?,
        };
        if let Some(key) = table.keys().find(|key| !keys().of(game).contains(*key)) {
            return Err(match keys().only_other_than(game, key) {
                true => format!(
                    "`{key}` is {}'s setting; it means nothing for {}",
                    game.other().name(),
                    game.name()
                ),
                false => unknown_key_message(key, keys().of(game)),
            });
        }
        read_sections(table)
    }
}

/// Each section of a config read from the flat `table`, which holds a `game` key.
fn read_sections(table: toml::Table) -> std::result::Result<Config, String> {
    let value = toml::Value::Table(table);
    let message = |e: toml::de::Error| e.message().to_string();
    Ok(Config {
        run: RunSettings::deserialize(value.clone()).map_err(message)?,
        learner: LearnerSettings::deserialize(value.clone()).map_err(message)?,
        game: GameSettings::deserialize(value).map_err(message)?,
    })
}

/// The keys of each game's configs, optional ones included, read from complete configs (so
/// that the sections' fields are the only list of them).
pub(super) struct Keys {
    control: BTreeSet<String>,
    trading: BTreeSet<String>,
}

impl Keys {
    /// The keys of `game`'s configs, `game` included.
    pub(super) fn of(&self, game: GameKind) -> &BTreeSet<String> {
        match game {
            GameKind::Control => &self.control,
            GameKind::Trading => &self.trading,
        }
    }

    /// Whether `key` is a key of the game other than `game` only.
    pub(super) fn only_other_than(&self, game: GameKind, key: &str) -> bool {
        self.of(game.other()).contains(key) && !self.of(game).contains(key)
    }
}

/// The keys of each game's configs.
pub(super) fn keys() -> &'static Keys {
    static KEYS: OnceLock<Keys> = OnceLock::new();
    KEYS.get_or_init(|| {
        let names =
            |config: Config| -> BTreeSet<String> { config.to_table().keys().cloned().collect() };
        Keys {
            control: names(Config::complete(GameKind::Control)),
            trading: names(Config::complete(GameKind::Trading)),
        }
    })
}

impl Config {
    /// A config of `game` with every optional key set, so that it names every key.
    fn complete(game: GameKind) -> Config {
        let name = match game {
            GameKind::Control => "book",
            GameKind::Trading => "trade-book",
        };
        let text = PRESETS
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, text)| *text)
            .expect("the book presets are shipped");
        let mut table = text
            .parse::<toml::Table>()
            .expect("a shipped preset parses");
        // Not `Config::preset`, whose check of the keys needs `keys`, made from this.
        table.insert(GAME_KEY.into(), game.key_value().into());
        let mut all = read_sections(table).expect("a shipped preset reads");
        all.run.solve_threshold = Some(0.0);
        all.learner.clip_range_vf = Some(1.0);
        match &mut all.game {
            GameSettings::Control(control) => control.target_eval_return = Some(0.0),
            GameSettings::Trading(trading) => {
                trading.universe_size = Some(1);
                trading.data_to = Some(String::new());
                trading.max_gross_exposure = Some(1.0);
                trading.network.initial_variance = Some(1.0);
                trading.network.features = vec![crate::market::features::Feature::Volatility];
            }
        }
        all
    }
}

pub(super) fn unknown_key_message(key: &str, known: &BTreeSet<String>) -> String {
    // `game` is left out of the suggestions: `gama` means `gamma`.
    let nearest = known
        .iter()
        .filter(|k| *k != GAME_KEY)
        .map(|k| (strsim::levenshtein(key, k), k))
        .min()
        .filter(|(d, _)| *d <= 3);
    match nearest {
        Some((_, k)) => format!("unknown key `{}`; did you mean `{k}`?", quote(key)),
        None => {
            let keys: Vec<&str> = known.iter().map(String::as_str).collect();
            format!(
                "unknown key `{}`; the keys are: {}",
                quote(key),
                keys.join(", ")
            )
        }
    }
}
