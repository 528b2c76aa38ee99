//! The complete state of a training driver at a resume point: everything but the weights that
//! a run needs to continue exactly where it stopped (written by [`crate::run::resume`]).

use super::collect::CollectorState;
use super::replay_keys::KeyedReplay;
use crate::algo::Transition;
use crate::config::Config;
use crate::nn::{OptimizerState, RunningMeanStd};
use crate::rng::RngState;
use crate::run::scoreboard::BoardState;
use serde::{Deserialize, Serialize};

/// The version of [`ResumeState`] this build writes and reads.
pub const RESUME_FORMAT_VERSION: u32 = 1;
/// The learner-specific part of a resume point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum LearnerState {
    /// The book learner, saved after any update.
    Book {
        /// The environment's snapshot.
        env: serde_json::Value,
        /// The replay deque, oldest first, where it is not saved by keys.
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        replay: Vec<Transition>,
        /// The replay deque by the environment's observation keys, where it has them.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        keyed_replay: Option<KeyedReplay>,
        /// The episode the run stopped in, if it stopped inside one.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        episode: Option<EpisodeInProgress>,
    },
    /// Synchronous A2C and PPO, saved between rollouts.
    A2c {
        /// The rollout collector (rank 0's, in a data-parallel run).
        collector: CollectorState,
        /// The collectors of ranks 1, 2, ... of a data-parallel run; empty on one process.
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        other_ranks: Vec<CollectorState>,
    },
}

/// An episode of the book learner that a resume point interrupted.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeInProgress {
    /// The observation the environment is in.
    pub observation: Vec<f64>,
    /// The episode's score so far.
    pub score: f64,
}

/// Everything but the weights that a resumed run needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResumeState {
    /// [`RESUME_FORMAT_VERSION`].
    pub format_version: u32,
    /// The run's config.
    pub config: Config,
    /// Environment steps so far.
    pub steps: u64,
    /// Records and stopping-rule state.
    pub board: BoardState,
    /// The learner's generator (action noise, replay sampling).
    pub learner_rng: RngState,
    /// The actor's and the critic's optimiser states.
    pub optimizers: Vec<OptimizerState>,
    /// Observation statistics, if the model normalises.
    pub observation_normalizer: Option<RunningMeanStd>,
    /// The learner-specific state.
    pub learner: LearnerState,
    /// The id of the run this point belongs to (also in its `checkpoint.json`), so that a
    /// resume file copied from another run is recognised. Files from before it was kept have
    /// none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run_id: Option<String>,
}
