//! What a driver tells the rest of the run: the events it reports as they happen, and the
//! snapshots it hands to the checkpoint writer.

use super::ResumeState;
use crate::algo::Losses;
use crate::error::Result;
use crate::policy::MlpActorCritic;
use crate::records::{EpisodeRecord, EvalRecord};
use crate::run::scoreboard::Scoreboard;

/// Something a training loop reports as it happens.
#[derive(Debug, Clone)]
pub enum Event<'a> {
    /// An episode ended.
    Episode(&'a EpisodeRecord),
    /// An evaluation was made.
    Evaluation(&'a EvalRecord),
    /// Training went on (after every step of the book learner, every rollout of A2C): for
    /// progress displays within long episodes.
    Step(StepReport),
    /// A learner updated (the book learner after every step, A2C and PPO after every
    /// rollout): its losses and measurements, for TensorBoard.
    Update(UpdateReport),
}

/// What one update measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateReport {
    /// Environment steps since the start of the run.
    pub steps: u64,
    /// The update's losses, entropy and gradient norm.
    pub losses: Losses,
    /// The actor's learning rate of the update.
    pub learning_rate: f64,
}

/// Where training stands within an episode.
#[derive(Debug, Clone, PartialEq)]
pub struct StepReport {
    /// Environment steps since the start of the run.
    pub steps: u64,
    /// The last reward (times `reward_scale`) of the first environment.
    pub reward: f64,
    /// The sum of those rewards so far in its episode.
    pub episode_score: f64,
    /// The first environment's own account of its episode ([`crate::env::Env::status`]).
    pub status: Option<String>,
    /// The first environment's numbers about its episode ([`crate::env::Env::metrics`]).
    pub metrics: Vec<(&'static str, f64)>,
}

/// The outcome of a training loop.
#[derive(Debug, Clone)]
pub struct TrainingOutcome {
    /// Episode and evaluation records, and which rule stopped the run.
    pub scoreboard: Scoreboard,
    /// Environment steps taken.
    pub steps: u64,
    /// The run stopped because a stop was requested (Ctrl-C), not by a rule of its config.
    pub interrupted: bool,
}

/// Reports events (episodes, evaluations) as they happen.
pub type Observer<'a> = dyn FnMut(Event<'_>) -> Result<()> + 'a;
/// Writes a checkpoint.
pub type Saver<'a, M = MlpActorCritic> = dyn FnMut(&Snapshot<'_, M>) -> Result<()> + 'a;

/// Why a driver hands its model to the checkpoint writer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SnapshotKind {
    /// The regular checkpoint (every `checkpoint_every_steps` and at the end), with the resume
    /// point.
    Checkpoint,
    /// An evaluation during training has just scored better than every earlier one: the
    /// weights it evaluated.
    BestEvaluation,
}

/// What a loop hands to the checkpoint writer.
pub struct Snapshot<'a, M = MlpActorCritic> {
    /// Why it is handed over.
    pub kind: SnapshotKind,
    /// The model being trained.
    pub model: &'a M,
    /// The records so far.
    pub board: &'a Scoreboard,
    /// Environment steps so far.
    pub steps: u64,
    /// Everything a resumed run needs; `None` if an environment cannot save its state.
    pub resume: Option<ResumeState>,
    /// Where an environment cannot save its state (`resume` is `None`) in a regular
    /// checkpoint of an on-policy run: the learner's state without the environments', which
    /// a run continues with fresh environments (what Python's `learn` carries on from).
    pub carried: Option<ResumeState>,
}
