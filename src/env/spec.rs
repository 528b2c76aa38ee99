//! A serialisable description of a built-in environment, from which the same environment can
//! be made again (for checkpoints, evaluation and rendering).

use super::{Pendulum, PendulumSettings, TimeLimit};
use serde::{Deserialize, Serialize};

/// The environment a checkpoint was trained on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum EnvSpec {
    /// Pendulum with the given physics and time limit.
    Pendulum {
        /// Physical settings.
        settings: PendulumSettings,
        /// Steps after which an episode is truncated.
        max_episode_steps: usize,
    },
}

impl EnvSpec {
    /// A new environment as described.
    pub fn make(&self) -> TimeLimit<Pendulum> {
        match self {
            EnvSpec::Pendulum {
                settings,
                max_episode_steps,
            } => TimeLimit::new(Pendulum::new(*settings), *max_episode_steps),
        }
    }
}
