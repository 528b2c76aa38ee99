//! Run settings, in stages: the **schema** ([`schema`]: every key of a [`Config`], in its
//! section, and what it means), **loading** ([`load`]: presets, partial TOML files and `--set
//! key=value` overrides, merged in that order) with **validation** ([`validate`]: ranges and
//! contradictions, with messages naming where a bad value came from), the **stored** form
//! (`stored`: a config as a flat table, which keys each game's configs hold, and files of
//! earlier versions), and the **settings** each component takes ([`settings`]: one place that
//! turns a validated config into the learners', optimisers', networks' and games' own settings
//! structs).
//!
//! A config is flat in TOML: every key is one setting with a self-explaining name, and `game`
//! names the game whose keys it holds; in the program the keys are grouped in sections. A
//! preset is just a set of values (the TOML files in `presets/`, embedded in the binary); a
//! user file or an override replaces single values on top of it, so a user file may be
//! partial.

pub mod load;
pub mod schema;
pub mod settings;
mod stored;
pub mod validate;

pub use crate::algo::LrSchedule;
pub use schema::{
    Algorithm, Config, ControlSettings, GameKind, GameSettings, LearnerSettings, LstmNetwork,
    MlpNetwork, RunSettings, TradingSettings, PRESETS,
};
pub use validate::MAX_GRAVITY;
