//! Run settings, in three stages: the **schema** ([`schema`]: every key of a [`Config`] and
//! what it means), **loading** ([`load`]: presets, partial TOML files and `--set key=value`
//! overrides, merged in that order) with **validation** ([`validate`]: ranges and
//! contradictions, with messages naming where a bad value came from), and the **settings**
//! each component takes ([`settings`]: one place that turns a validated config into the
//! learners', optimisers', networks' and games' own settings structs).
//!
//! A config is flat: every key is one setting with a self-explaining name. A preset is just a
//! set of values (the TOML files in `presets/`, embedded in the binary); a user file or an
//! override replaces single values on top of it, so a user file may be partial.

pub mod load;
pub mod schema;
pub mod settings;
pub mod validate;

pub use crate::algo::LrSchedule;
pub use schema::{Algorithm, Config, PENDULUM_ONLY_KEYS, PRESETS, TRADING_ONLY_KEYS};
pub use validate::MAX_GRAVITY;
