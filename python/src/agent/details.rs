//! The game part of a checkpoint of an agent trained on a Gymnasium environment.

use crate::bridge::check_action_bounds;
use a2c::config::{Config, GameKind};
use a2c::policy::MlpActorCritic;
use a2c::run::checkpoint::{GameDetails, GYMNASIUM_FORMAT};
use a2c::run::new_mlp_model;
use serde::{Deserialize, Serialize};

/// The part of a checkpoint's metadata that describes a Gymnasium environment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GymnasiumDetails {
    /// The environment's id (`env.spec.id`), or its class name.
    pub env_id: String,
    /// Length of an observation.
    pub observation_size: usize,
    /// Lower bound of each action coordinate (the policy acts in `[-1, 1]`, mapped to these).
    pub action_low: Vec<f64>,
    /// Upper bound of each action coordinate.
    pub action_high: Vec<f64>,
}

impl GameDetails for GymnasiumDetails {
    type Model = MlpActorCritic;
    const FORMAT: &'static str = GYMNASIUM_FORMAT;
    const GAME: GameKind = GameKind::Control;

    fn check(&self, _config: &Config) -> Result<(), String> {
        if self.action_low.len() != self.action_high.len() || self.action_low.is_empty() {
            return Err("action_low and action_high must have the same, non-zero length".into());
        }
        if self.observation_size == 0 {
            return Err("observation_size must be at least 1".into());
        }
        check_action_bounds(&self.action_low, &self.action_high)
    }

    fn empty_model(&self, config: &Config) -> a2c::Result<MlpActorCritic> {
        new_mlp_model(self.observation_size, self.action_low.len(), 1.0, config)
    }
}
