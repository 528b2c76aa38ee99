//! The training drivers: the loops that gather experience and hand it to a learner of
//! [`crate::algo`], one file each: [`book`] (one update per environment step on replayed
//! transitions), [`on_policy`] (A2C and PPO: one update per rollout of [`collect`]'s
//! collector) and [`a3c`]
//! (worker threads on shared parameters). Every driver reports each episode and evaluation to
//! an [`Observer`], stops by the rules of a [`Scoreboard`], hands its complete state to a
//! [`Saver`] every `checkpoint_every_steps` steps and at the end, and (book and A2C) can start
//! again from such a state.
//!
//! A driver stops early, cleanly and after a checkpoint, when [`request_stop`] was called (the
//! command line does so on Ctrl-C).

pub mod a3c;
pub mod book;
pub mod collect;
pub mod on_policy;
pub mod state;

pub use a3c::train_a3c;
pub use book::{train_book, BookRun};
pub use collect::{CollectorState, FinishedEpisode, RolloutCollector};
pub use on_policy::{train_a2c, A2cRun, OnPolicyRun, PpoRun, RolloutLearner};
pub use state::{LearnerState, ResumeState, RESUME_FORMAT_VERSION};

use super::eval::evaluate;
use super::scoreboard::{BoardState, Scoreboard};
use crate::algo::NetworkOptimizers;
use crate::config::Config;
use crate::env::Env;
use crate::error::{Error, Result};
use crate::nn::NonFinite;
use crate::policy::{ActorCritic, MlpActorCritic};
use crate::records::{EpisodeRecord, EvalRecord};
use crate::rng::{derived_seed, RngPurpose, RngState};
use std::sync::atomic::{AtomicBool, Ordering};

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
}

/// Evaluations every `eval_every_steps` steps, on an environment of their own with a fixed
/// seed, so that successive evaluations are comparable.
pub(crate) struct Evaluator<E> {
    env: E,
    seed: u64,
    every: u64,
    episodes: usize,
    next: u64,
}

impl<E: Env> Evaluator<E> {
    /// The evaluations that `config` asks for, on `env`, the first due after `steps` steps.
    pub(crate) fn new(env: E, config: &Config, steps: u64) -> Self {
        let every = config.eval_every_steps;
        Self {
            env,
            seed: derived_seed(config.seed, RngPurpose::Evaluation),
            every,
            episodes: config.eval_episodes,
            next: steps.checked_div(every).map_or(0, |k| (k + 1) * every),
        }
    }

    /// Whether an evaluation is due after `steps` steps.
    pub(crate) fn due(&self, steps: u64) -> bool {
        self.every > 0 && steps >= self.next
    }

    /// Evaluates `model` deterministically, records the result, reports it, and hands the
    /// model to `saver` as the best so far if it scored better than every earlier evaluation.
    pub(crate) fn run<M: ActorCritic>(
        &mut self,
        model: &M,
        steps: u64,
        board: &mut Scoreboard,
        observer: &mut Observer<'_>,
        saver: &mut Saver<'_, M>,
    ) -> Result<()> {
        while self.next <= steps {
            self.next += self.every;
        }
        let summary = evaluate(model, &mut self.env, self.episodes, true, self.seed)?;
        let best = board.is_best_evaluation(&summary);
        observer(Event::Evaluation(board.evaluation(steps, &summary)))?;
        if best {
            saver(&Snapshot {
                kind: SnapshotKind::BestEvaluation,
                model,
                board,
                steps,
                resume: None,
            })?;
        }
        Ok(())
    }
}

/// When checkpoints are due, and the step of the last one written.
pub(crate) struct Checkpoints {
    every: u64,
    next: u64,
    last: Option<u64>,
}

impl Checkpoints {
    pub(crate) fn new(config: &Config, steps: u64, resumed: bool) -> Self {
        let every = config.checkpoint_every_steps;
        Self {
            every,
            next: steps
                .checked_div(every)
                .map_or(u64::MAX, |k| (k + 1) * every),
            last: resumed.then_some(steps),
        }
    }

    pub(crate) fn due(&self, steps: u64) -> bool {
        steps >= self.next
    }

    pub(crate) fn written(&mut self, steps: u64) {
        self.last = Some(steps);
        while self.next <= steps {
            self.next = self.next.saturating_add(self.every);
        }
    }

    /// Turns a [`NonFinite`] tensor error met at `steps` into [`Error::NonFinite`].
    pub(crate) fn error(&self, e: candle_core::Error, steps: u64) -> Error {
        match NonFinite::find(&e) {
            Some(bad) => Error::NonFinite {
                step: steps,
                quantity: bad.quantity.clone(),
                last_checkpoint_step: self.last,
                run_dir: None,
            },
            None => Error::Tensor(e),
        }
    }
}

/// What every driver keeps beside its learner and its environments: the config, the
/// evaluations, the records with their stopping rules, and the checkpoint schedule.
pub(crate) struct Ledger<E> {
    pub(crate) config: Config,
    pub(crate) evaluator: Evaluator<E>,
    pub(crate) board: Scoreboard,
    pub(crate) checkpoints: Checkpoints,
}

impl<E: Env> Ledger<E> {
    /// A fresh run's, evaluating on `eval_env`.
    pub(crate) fn new(eval_env: E, config: &Config) -> Self {
        Self {
            config: config.clone(),
            evaluator: Evaluator::new(eval_env, config, 0),
            board: Scoreboard::new(config),
            checkpoints: Checkpoints::new(config, 0, false),
        }
    }

    /// A resumed run's, `steps` into it, with the records of `board`.
    pub(crate) fn resumed(eval_env: E, config: &Config, board: BoardState, steps: u64) -> Self {
        Self {
            config: config.clone(),
            evaluator: Evaluator::new(eval_env, config, steps),
            board: Scoreboard::restored(config, board),
            checkpoints: Checkpoints::new(config, steps, true),
        }
    }

    /// Evaluates `model` if an evaluation is due after `steps` steps (see
    /// [`Evaluator::run`]).
    pub(crate) fn evaluate_if_due<M: ActorCritic>(
        &mut self,
        model: &M,
        steps: u64,
        observer: &mut Observer<'_>,
        saver: &mut Saver<'_, M>,
    ) -> Result<()> {
        if self.evaluator.due(steps) {
            let board = &mut self.board;
            self.evaluator.run(model, steps, board, observer, saver)?;
        }
        Ok(())
    }

    /// The resume point of a driver `steps` into the run, whose learner has `model` and
    /// `optimizers`, draws from `learner_rng`, and keeps `learner`.
    pub(crate) fn resume_state(
        &self,
        steps: u64,
        model: &impl ActorCritic,
        optimizers: &NetworkOptimizers,
        learner_rng: RngState,
        learner: LearnerState,
    ) -> ResumeState {
        ResumeState {
            format_version: RESUME_FORMAT_VERSION,
            config: self.config.clone(),
            steps,
            board: self.board.state(),
            learner_rng,
            optimizers: optimizers.states(),
            observation_normalizer: model.observation_normalizer().cloned(),
            learner,
        }
    }

    /// Hands `model`, the records and `resume` to `saver` as the checkpoint after `steps`
    /// steps.
    pub(crate) fn save<M>(
        &mut self,
        saver: &mut Saver<'_, M>,
        model: &M,
        steps: u64,
        resume: Option<ResumeState>,
    ) -> Result<()> {
        saver(&Snapshot {
            kind: SnapshotKind::Checkpoint,
            model,
            board: &self.board,
            steps,
            resume,
        })?;
        self.checkpoints.written(steps);
        Ok(())
    }

    /// The outcome of a run that stopped after `steps` steps.
    pub(crate) fn outcome(self, steps: u64, interrupted: bool) -> TrainingOutcome {
        TrainingOutcome {
            scoreboard: self.board,
            steps,
            interrupted,
        }
    }
}

static STOP: AtomicBool = AtomicBool::new(false);

/// Asks every running training loop to stop after its current update, write a checkpoint and
/// return (the command line calls this on Ctrl-C).
pub fn request_stop() {
    STOP.store(true, Ordering::SeqCst);
}

/// Whether [`request_stop`] was called.
pub fn stop_requested() -> bool {
    STOP.load(Ordering::SeqCst)
}
