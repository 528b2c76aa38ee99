//! The schema of a run's settings: a [`Config`] is a section for the run ([`RunSettings`]),
//! one for the learner ([`LearnerSettings`]) and one for the game ([`GameSettings`]: continuous
//! control or trading, each with its own network), every key documented once, on its field.
//! The TOML a person writes is flat (each key a line of its own, `game = "trading"` naming the
//! game's section); the sections only group the keys in the program. Also the presets shipped
//! with the project.

mod control;
mod learner;
mod run;
mod trading;

pub use control::{ControlSettings, MlpNetwork};
pub use learner::LearnerSettings;
pub use run::RunSettings;
pub use trading::{LstmNetwork, TradingSettings};

use serde::{Deserialize, Serialize};

/// The presets shipped with the project: name, TOML text.
pub const PRESETS: &[(&str, &str)] = &[
    ("book", include_str!("../../presets/book.toml")),
    ("a2c", include_str!("../../presets/a2c.toml")),
    ("a3c", include_str!("../../presets/a3c.toml")),
    ("ppo", include_str!("../../presets/ppo.toml")),
    ("ppo-mujoco", include_str!("../../presets/ppo-mujoco.toml")),
    (
        "ppo-halfcheetah",
        include_str!("../../presets/ppo-halfcheetah.toml"),
    ),
    ("ppo-hopper", include_str!("../../presets/ppo-hopper.toml")),
    (
        "ppo-walker2d",
        include_str!("../../presets/ppo-walker2d.toml"),
    ),
    ("ppo-ant", include_str!("../../presets/ppo-ant.toml")),
    (
        "ppo-humanoid",
        include_str!("../../presets/ppo-humanoid.toml"),
    ),
    (
        "ppo-mountaincar",
        include_str!("../../presets/ppo-mountaincar.toml"),
    ),
    ("a2c-mujoco", include_str!("../../presets/a2c-mujoco.toml")),
    (
        "a2c-mountaincar",
        include_str!("../../presets/a2c-mountaincar.toml"),
    ),
    ("trade-book", include_str!("../../presets/trade-book.toml")),
    ("trade-a2c", include_str!("../../presets/trade-a2c.toml")),
    ("trade-a3c", include_str!("../../presets/trade-a3c.toml")),
    ("trade-ppo", include_str!("../../presets/trade-ppo.toml")),
    (
        "trade-overlay",
        include_str!("../../presets/trade-overlay.toml"),
    ),
    (
        "trade-managed",
        include_str!("../../presets/trade-managed.toml"),
    ),
];

/// The learner that turns experience into updates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Algorithm {
    /// The reference: one update per environment step on transitions replayed from a deque.
    Book,
    /// Synchronous advantage actor-critic: rollouts of `n_steps` on `n_envs` environments,
    /// GAE, one batched update per rollout.
    A2c,
    /// Asynchronous advantage actor-critic: `workers` threads, each running A2C rollouts on its
    /// own environments and applying its gradients to shared parameters without waiting.
    A3c,
    /// Proximal policy optimisation: A2C's rollouts and GAE, then `ppo_epochs` passes of
    /// minibatch steps on the clipped surrogate objective per rollout.
    Ppo,
}

impl Algorithm {
    /// The learner's name as people write it: `book`, `A2C`, `A3C`, `PPO`.
    pub fn name(self) -> &'static str {
        match self {
            Algorithm::Book => "book",
            Algorithm::A2c => "A2C",
            Algorithm::A3c => "A3C",
            Algorithm::Ppo => "PPO",
        }
    }
}

/// Defaults of the keys that the book preset does not set (so older config files and
/// checkpoints still load). Each key, and its default, is documented on its field of `Config`.
mod defaults {
    use crate::nn::OptimizerKind;
    use crate::policy::Spread;
    pub fn one() -> usize {
        1
    }
    pub fn yes() -> bool {
        true
    }
    pub fn one_f64() -> f64 {
        1.0
    }
    pub fn n_steps() -> usize {
        5
    }
    pub fn gae_lambda() -> f64 {
        1.0
    }
    pub fn value_loss_coef() -> f64 {
        0.5
    }
    pub fn optimizer() -> OptimizerKind {
        OptimizerKind::Adam
    }
    pub fn rmsprop_alpha() -> f64 {
        0.99
    }
    pub fn rmsprop_eps() -> f64 {
        1e-5
    }
    pub fn spread() -> Spread {
        Spread::VarianceHead
    }
    pub fn observation_clip() -> f64 {
        10.0
    }
    pub fn ppo_epochs() -> usize {
        10
    }
    pub fn minibatch_size() -> usize {
        64
    }
    pub fn clip_range() -> f64 {
        0.2
    }
    pub fn checkpoint_every_steps() -> u64 {
        50_000
    }
    pub fn eval_episodes() -> usize {
        100
    }
    pub fn lstm_units() -> Vec<usize> {
        vec![120, 100]
    }
    pub fn actor_hidden_units() -> usize {
        100
    }
    pub fn critic_hidden_units() -> usize {
        30
    }
    pub fn data_from() -> String {
        "2005-01-01".into()
    }
}

/// Every setting of a training run, in three sections. In TOML the sections are flat: every
/// key is one line (`gamma = 0.9`), and `game` names the game's section (`"control"` or
/// `"trading"`), whose keys only that game's configs hold. The presets in `presets/` set every
/// key they need and comment only why they chose each value; a file or `--set KEY=VALUE`
/// replaces single values on top of a preset. "Default" below is the value when a preset (or an
/// older config or checkpoint) leaves the key out; a key without one must be set by every
/// preset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "toml::Table")]
pub struct Config {
    /// The learner's name, the seed, when the run stops and what it records.
    #[serde(flatten)]
    pub run: RunSettings,
    /// How experience becomes updates.
    #[serde(flatten)]
    pub learner: LearnerSettings,
    /// The game and its network.
    #[serde(flatten)]
    pub game: GameSettings,
}

/// The game a config plays, with its own keys and network: `game = "control"` (Pendulum, and
/// the Gymnasium environments of the Python package, with the MLP actor-critic) or `game =
/// "trading"` (the portfolio game, with the LSTM actor-critic).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "game", rename_all = "snake_case")]
pub enum GameSettings {
    /// Pendulum and the Gymnasium environments.
    Control(ControlSettings),
    /// The trading game.
    Trading(TradingSettings),
}

/// Which game a config is for, without its settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GameKind {
    /// Pendulum and the Gymnasium environments.
    Control,
    /// The trading game.
    Trading,
}

impl GameKind {
    /// The value of the `game` key.
    pub fn key_value(self) -> &'static str {
        match self {
            GameKind::Control => "control",
            GameKind::Trading => "trading",
        }
    }

    /// The game as people name it in messages.
    pub fn name(self) -> &'static str {
        match self {
            GameKind::Control => "Pendulum",
            GameKind::Trading => "the trading game",
        }
    }

    /// The command that trains the game.
    pub fn command(self) -> &'static str {
        match self {
            GameKind::Control => "a2c train pendulum",
            GameKind::Trading => "a2c train trade",
        }
    }

    /// The other game.
    pub fn other(self) -> GameKind {
        match self {
            GameKind::Control => GameKind::Trading,
            GameKind::Trading => GameKind::Control,
        }
    }
}

impl GameSettings {
    /// Which game these are the settings of.
    pub fn kind(&self) -> GameKind {
        match self {
            GameSettings::Control(_) => GameKind::Control,
            GameSettings::Trading(_) => GameKind::Trading,
        }
    }
}

impl Config {
    /// Which game the config is for.
    pub fn game_kind(&self) -> GameKind {
        self.game.kind()
    }

    /// The mean evaluation return at which the run stops: continuous control's
    /// `target_eval_return` (the trading game has none).
    pub fn target_eval_return(&self) -> Option<f64> {
        self.control()
            .ok()
            .and_then(|control| control.target_eval_return)
    }

    /// The continuous-control settings, or an error where the config is the trading game's.
    pub fn control(&self) -> crate::error::Result<&ControlSettings> {
        match &self.game {
            GameSettings::Control(control) => Ok(control),
            GameSettings::Trading(_) => Err(wrong_game(GameKind::Control, GameKind::Trading)),
        }
    }

    /// The trading settings, or an error where the config is a continuous-control game's.
    pub fn trading(&self) -> crate::error::Result<&TradingSettings> {
        match &self.game {
            GameSettings::Trading(trading) => Ok(trading),
            GameSettings::Control(_) => Err(wrong_game(GameKind::Trading, GameKind::Control)),
        }
    }

    /// The continuous-control settings to change (see [`Config::control`]).
    pub fn control_mut(&mut self) -> crate::error::Result<&mut ControlSettings> {
        match &mut self.game {
            GameSettings::Control(control) => Ok(control),
            GameSettings::Trading(_) => Err(wrong_game(GameKind::Control, GameKind::Trading)),
        }
    }

    /// The trading settings to change (see [`Config::trading`]).
    pub fn trading_mut(&mut self) -> crate::error::Result<&mut TradingSettings> {
        match &mut self.game {
            GameSettings::Trading(trading) => Ok(trading),
            GameSettings::Control(_) => Err(wrong_game(GameKind::Trading, GameKind::Control)),
        }
    }
}

/// The error of a config of the game `found` where one of `wanted` was needed.
fn wrong_game(wanted: GameKind, found: GameKind) -> crate::error::Error {
    crate::error::Error::Argument(format!(
        "a config of {} (game = \"{}\") where one of {} (game = \"{}\") is needed",
        found.name(),
        found.key_value(),
        wanted.name(),
        wanted.key_value()
    ))
}
