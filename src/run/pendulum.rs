//! Pendulum runs: Gymnasium's Pendulum-v1 (or the settings' variant) with the Gaussian MLP
//! actor-critic, as a [`Game`] of the run pipeline, and its checkpoints.

use super::checkpoint::{self, Checkpoint, GameDetails};
use super::drive::Event;
use super::pipeline::{self, Game, RunFiles};
use crate::config::{Config, GameKind};
use crate::env::{Env, EnvSpec, Pendulum, TimeLimit};
use crate::error::Result;
use crate::nn::RunningMeanStd;
use crate::policy::MlpActorCritic;
use crate::rng::{run_rng, RngPurpose};
use candle_core::{DType, Device};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Pendulum as a game of the run pipeline.
#[derive(Debug, Clone)]
pub struct PendulumGame {
    spec: EnvSpec,
}

impl PendulumGame {
    /// The Pendulum that `config` describes; an error where it is the trading game's.
    pub fn new(config: &Config) -> Result<Self> {
        Ok(Self {
            spec: EnvSpec::pendulum_from(config)?,
        })
    }
}

impl Game for PendulumGame {
    type Env = TimeLimit<Pendulum>;
    type Model = MlpActorCritic;
    type Details = PendulumDetails;
    const COMMAND: &'static str = "pendulum";
    const TITLE: &'static str = "Pendulum";
    const SCORE_UNITS: &'static str = "Pendulum's units";

    fn check(&self, config: &Config) -> Result<()> {
        config.control().map(|_| ())
    }

    fn make_env(&self) -> Self::Env {
        self.spec.make()
    }

    fn new_model(&self, config: &Config) -> Result<MlpActorCritic> {
        new_model(&self.make_env(), config)
    }

    fn details(&self) -> PendulumDetails {
        PendulumDetails::of(&self.spec)
    }

    fn goals(&self, config: &Config) -> (Option<f64>, Option<f64>) {
        (config.run.solve_threshold, config.target_eval_return())
    }
}

/// A freshly initialised actor-critic for `env`, its weights drawn from the run's seed, with
/// observation statistics if the config normalises observations.
pub fn new_model(env: &impl Env, config: &Config) -> Result<MlpActorCritic> {
    let action_space = env.action_space();
    let obs_size = env.observation_space().dim();
    new_mlp_model(obs_size, action_space.dim(), action_space.high[0], config)
}

/// A freshly initialised actor-critic for observations of `obs_size` numbers and actions of
/// `action_size` coordinates in `[-action_bound, action_bound]`, as [`new_model`] makes.
pub fn new_mlp_model(
    obs_size: usize,
    action_size: usize,
    action_bound: f64,
    config: &Config,
) -> Result<MlpActorCritic> {
    let network = &config.control()?.network;
    let shape = network.shape(obs_size, action_size, action_bound);
    let mut rng = run_rng(config.run.seed, RngPurpose::Weights);
    let mut model = MlpActorCritic::new(shape, &mut rng, DType::F32, &Device::Cpu)?;
    if network.normalize_observations {
        model.observation_normalizer = Some(RunningMeanStd::new(obs_size));
        model.observation_clip = network.observation_clip;
    }
    Ok(model)
}

/// Trains on Pendulum with the learner `config.algorithm` names and writes the run folder
/// `dir` (see [`pipeline::train`]).
pub fn train_pendulum(
    config: &Config,
    dir: &Path,
    on_event: impl FnMut(Event<'_>),
    on_start: impl FnOnce(&MlpActorCritic),
) -> Result<RunFiles> {
    pipeline::train(&PendulumGame::new(config)?, config, dir, on_event, on_start)
}

/// Continues the Pendulum run in `dir` from its resume file, with the saved config as
/// `edit_config` leaves it (a new step or episode limit).
pub fn resume_pendulum(
    dir: &Path,
    edit_config: impl FnOnce(Config) -> Result<Config>,
    on_event: impl FnMut(Event<'_>),
) -> Result<RunFiles> {
    let make_game = |config: &Config| PendulumGame::new(config);
    pipeline::resume(dir, edit_config, make_game, on_event)
}

/// A loaded Pendulum checkpoint.
pub type PendulumCheckpoint = Checkpoint<PendulumDetails>;

/// Loads the Pendulum checkpoint at `path` (a run folder, or its `checkpoint.json` or
/// `checkpoint.safetensors`), checking it whole.
pub fn load(path: &Path) -> Result<PendulumCheckpoint> {
    checkpoint::load(path)
}

/// The Pendulum part of a checkpoint's metadata.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PendulumDetails {
    /// The environment id, e.g. `Pendulum-v1`.
    pub env_id: String,
    /// The environment and its settings.
    pub env: EnvSpec,
    /// Length of an observation.
    pub observation_size: usize,
    /// Number of action coordinates.
    pub action_size: usize,
    /// Bound of every action coordinate.
    pub action_bound: f64,
}

impl PendulumDetails {
    /// The details of the environment `spec` describes.
    pub fn of(spec: &EnvSpec) -> Self {
        let env = spec.make();
        Self {
            env_id: env.id().into(),
            env: spec.clone(),
            observation_size: env.observation_space().dim(),
            action_size: env.action_space().dim(),
            action_bound: env.action_space().high[0],
        }
    }
}

impl GameDetails for PendulumDetails {
    type Model = MlpActorCritic;
    const FORMAT: &'static str = checkpoint::PENDULUM_FORMAT;
    const GAME: GameKind = GameKind::Control;

    fn check(&self, config: &Config) -> std::result::Result<(), String> {
        let actual = Self::of(&self.env);
        if self.env_id != actual.env_id {
            return Err(format!(
                "env_id `{}` does not match the environment settings (which describe `{}`)",
                self.env_id, actual.env_id
            ));
        }
        let (obs, act) = (actual.observation_size, actual.action_size);
        if (self.observation_size, self.action_size) != (obs, act) {
            return Err(format!(
                "observation/action sizes {}/{} do not match {} ({obs}/{act})",
                self.observation_size, self.action_size, self.env_id
            ));
        }
        if self.action_bound != actual.action_bound {
            return Err(format!(
                "action_bound {} does not match {} ({})",
                self.action_bound, self.env_id, actual.action_bound
            ));
        }
        let differences = self.env.differences(
            "the checkpoint",
            &EnvSpec::pendulum_from(config).map_err(|e| e.to_string())?,
            "its config",
        );
        if !differences.is_empty() {
            return Err(format!(
                "its environment differs from its config's ({})",
                differences.join("; ")
            ));
        }
        Ok(())
    }

    fn empty_model(&self, config: &Config) -> Result<MlpActorCritic> {
        new_model(&self.env.make(), config)
    }
}
