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
    /// The on-policy learners (synchronous A2C and PPO), saved between rollouts. Written
    /// with the tag `a2c`, which every resume file of these learners carries.
    #[serde(rename = "a2c")]
    OnPolicy {
        /// The rollout collector (rank 0's, in a data-parallel run).
        collector: CollectorState,
        /// The collectors of ranks 1, 2, ... of a data-parallel run; empty on one process.
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        other_ranks: Vec<CollectorState>,
    },
}

impl LearnerState {
    /// The collectors of the A2C (and PPO) learner's state, rank 0's and the other ranks'; an
    /// error for the book learner's.
    pub fn into_collectors(self) -> Result<(CollectorState, Vec<CollectorState>), String> {
        match self {
            LearnerState::OnPolicy {
                collector,
                other_ranks,
            } => Ok((collector, other_ranks)),
            LearnerState::Book { .. } => Err("the saved state is not the A2C learner's".into()),
        }
    }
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

/// The most environment steps a resume point may count: above it, f64 step counts would no
/// longer be exact, and no run of this program gets there.
const MOST_STEPS: u64 = 1 << 53;

impl ResumeState {
    /// Refuses values no run writes, as a config file's values are refused: counters beyond
    /// what the records say, records out of order, non-finite numbers, statistics with a
    /// negative count or variance, discounts outside [0, 1]. The message names the field.
    pub fn check(&self) -> Result<(), String> {
        let steps = self.steps;
        if steps > MOST_STEPS {
            return Err(format!(
                "steps is {steps}, more than any run takes ({MOST_STEPS})"
            ));
        }
        self.check_board()?;
        for (k, optimizer) in self.optimizers.iter().enumerate() {
            let field = format!("optimizers[{k}]");
            if !(optimizer.lr.is_finite() && optimizer.lr >= 0.0) {
                return Err(format!(
                    "{field}.lr is {}, not a learning rate",
                    optimizer.lr
                ));
            }
            if optimizer.steps > steps {
                return Err(format!(
                    "{field}.steps is {}, more updates than the {steps} environment steps",
                    optimizer.steps
                ));
            }
            finite(
                &format!("{field}.first_moments"),
                optimizer.first_moments.iter().flatten(),
            )?;
            let second = optimizer.second_moments.iter().flatten();
            if let Some(v) = second.clone().find(|v| !(v.is_finite() && **v >= 0.0)) {
                return Err(format!("{field}.second_moments holds {v}, not a square"));
            }
        }
        if let Some(stats) = &self.observation_normalizer {
            statistics("observation_normalizer", stats)?;
        }
        match &self.learner {
            LearnerState::OnPolicy {
                collector,
                other_ranks,
            } => {
                let ranks = other_ranks.len() as u64 + 1;
                if collector.steps.checked_mul(ranks) != Some(steps) {
                    return Err(format!(
                        "steps is {steps}, but the collector counts {} on each of {ranks} process(es)",
                        collector.steps
                    ));
                }
                for (rank, collector) in std::iter::once(collector).chain(other_ranks).enumerate() {
                    collector_values(&format!("learner.collector (rank {rank})"), collector)?;
                }
            }
            LearnerState::Book { episode, .. } => {
                if let Some(episode) = episode {
                    finite("learner.episode.observation", &episode.observation)?;
                    finite("learner.episode.score", [&episode.score])?;
                }
            }
        }
        Ok(())
    }

    /// The records and the stopping rule's state against each other and the step counter.
    fn check_board(&self) -> Result<(), String> {
        let board = &self.board;
        let mut last_steps = 0;
        for (i, record) in board.records.iter().enumerate() {
            if record.episode != i + 1 || record.steps < last_steps || record.steps > self.steps {
                return Err(format!(
                    "board.records[{i}] is episode {} at step {}: episodes count from 1 in order, at steps that grow up to the {} steps taken",
                    record.episode, record.steps, self.steps
                ));
            }
            last_steps = record.steps;
            let values = [&record.score, &record.rolling_mean, &record.wall_seconds];
            finite(&format!("board.records[{i}]"), values)?;
        }
        let episodes = board.records.len();
        if board.window.len() > episodes || board.window.len() > self.config.run.solve_window {
            return Err(format!(
                "board.window holds {} scores, more than the {episodes} episodes or the solve window of {}",
                board.window.len(),
                self.config.run.solve_window
            ));
        }
        finite("board.window", &board.window)?;
        if board.solved_at_episode.is_some_and(|e| e > episodes) {
            return Err(format!(
                "board.solved_at_episode is after the {episodes} episodes"
            ));
        }
        if board.target_reached_at_step.is_some_and(|s| s > self.steps) {
            return Err(format!(
                "board.target_reached_at_step is after the {} steps",
                self.steps
            ));
        }
        if let Some((i, _)) = board
            .evals
            .iter()
            .enumerate()
            .find(|(_, e)| e.steps > self.steps)
        {
            return Err(format!(
                "board.evals[{i}] is after the {} steps",
                self.steps
            ));
        }
        for (i, eval) in board.evals.iter().enumerate() {
            finite(
                &format!("board.evals[{i}]"),
                [&eval.mean_return, &eval.std_return],
            )?;
        }
        if !(board.elapsed_seconds.is_finite() && board.elapsed_seconds >= 0.0) {
            return Err(format!(
                "board.elapsed_seconds is {}",
                board.elapsed_seconds
            ));
        }
        Ok(())
    }
}

/// Refuses a non-finite value among `values`, naming `field`.
fn finite<'a>(field: &str, values: impl IntoIterator<Item = &'a f64>) -> Result<(), String> {
    match values.into_iter().find(|v| !v.is_finite()) {
        Some(v) => Err(format!("{field} holds {v}, not a finite number")),
        None => Ok(()),
    }
}

/// Refuses running statistics that no run computes.
fn statistics(field: &str, stats: &RunningMeanStd) -> Result<(), String> {
    if !(stats.count.is_finite() && stats.count > 0.0) {
        return Err(format!(
            "{field}.count is {}, not a positive count",
            stats.count
        ));
    }
    if stats.mean.len() != stats.var.len() {
        return Err(format!("{field}: mean and var differ in length"));
    }
    finite(&format!("{field}.mean"), &stats.mean)?;
    match stats.var.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
        Some(v) => Err(format!("{field}.var holds {v}, not a variance")),
        None => Ok(()),
    }
}

/// Refuses a collector's values that no run writes.
fn collector_values(field: &str, collector: &CollectorState) -> Result<(), String> {
    finite(&format!("{field}.observations"), &collector.observations)?;
    finite(&format!("{field}.scores"), &collector.scores)?;
    finite(
        &format!("{field}.exploration_draws"),
        &collector.exploration_draws,
    )?;
    if let Some(scaler) = &collector.reward_scaler {
        if !(0.0..=1.0).contains(&scaler.gamma) {
            return Err(format!(
                "{field}.reward_scaler.gamma is {}, not a discount in [0, 1]",
                scaler.gamma
            ));
        }
        statistics(&format!("{field}.reward_scaler.returns"), &scaler.returns)?;
        finite(&format!("{field}.reward_scaler.running"), &scaler.running)?;
    }
    Ok(())
}
