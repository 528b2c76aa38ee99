//! What every driver keeps beside its learner: the evaluations during training, the
//! checkpoint schedule, and the `Ledger` that holds them with the config and the
//! scoreboard.

use super::{
    Event, LearnerState, Observer, ResumeState, Saver, Snapshot, SnapshotKind, StepReport,
    TrainingOutcome, UpdateReport, RESUME_FORMAT_VERSION,
};
use crate::algo::NetworkOptimizers;
use crate::config::Config;
use crate::env::Env;
use crate::error::{find_wrapped, EnvironmentFailure, Error, Result};
use crate::nn::NonFinite;
use crate::policy::ActorCritic;
use crate::rng::{derived_seed, RngPurpose, RngState};
use crate::run::eval::EvalEnvs;
use crate::run::scoreboard::{BoardState, Scoreboard};

/// Evaluations every `eval_every_steps` steps, on an environment of their own with a fixed
/// seed, so that successive evaluations are comparable.
pub(crate) struct Evaluator<E> {
    /// The environments of the evaluations; none (and none made) when there are none.
    envs: Option<EvalEnvs<E>>,
    seed: u64,
    every: u64,
    episodes: usize,
    next: u64,
}

impl<E: Env> Evaluator<E> {
    /// The evaluations that `config` asks for, on environments from `make_env`, the first
    /// due after `steps` steps.
    pub(crate) fn new(make_env: impl Fn() -> E, config: &Config, steps: u64) -> Self {
        let every = config.run.eval_every_steps;
        Self {
            envs: (every > 0).then(|| EvalEnvs::new(make_env, config.run.eval_episodes)),
            seed: derived_seed(config.run.seed, RngPurpose::Evaluation),
            every,
            episodes: config.run.eval_episodes,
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
        let envs = self
            .envs
            .as_mut()
            .expect("evaluations are due only where there are some");
        let summary = envs.evaluate(model, self.episodes, self.seed)?;
        let best = board.is_best_evaluation(&summary);
        observer(Event::Evaluation(board.evaluation(steps, &summary)))?;
        if best {
            saver(&Snapshot {
                kind: SnapshotKind::BestEvaluation,
                model,
                board,
                steps,
                resume: None,
                carried: None,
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
        let every = config.run.checkpoint_every_steps;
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

    /// Turns a [`NonFinite`] tensor error met at `steps` into [`Error::NonFinite`], and an
    /// [`EnvironmentFailure`] into [`Error::Environment`].
    pub(crate) fn error(&self, e: candle_core::Error, steps: u64) -> Error {
        if let Some(EnvironmentFailure(message)) = find_wrapped(&e) {
            return Error::Environment {
                step: steps,
                message: message.clone(),
            };
        }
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

/// What a driver does after an update ([`Ledger::after_update`]) or an episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Next {
    /// Go on training.
    Continue,
    /// Write a checkpoint (the schedule's), then go on.
    Checkpoint,
    /// Stop, as a stop request asks: the driver writes its last checkpoint and returns.
    Stop,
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
    pub(crate) fn new(make_env: impl Fn() -> E, config: &Config) -> Self {
        Self {
            config: config.clone(),
            evaluator: Evaluator::new(make_env, config, 0),
            board: Scoreboard::new(config),
            checkpoints: Checkpoints::new(config, 0, false),
        }
    }

    /// A resumed run's, `steps` into it, with the records of `board`.
    pub(crate) fn resumed(
        make_env: impl Fn() -> E,
        config: &Config,
        board: BoardState,
        steps: u64,
    ) -> Self {
        Self {
            config: config.clone(),
            evaluator: Evaluator::new(make_env, config, steps),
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

    /// The tail of every update of every driver: reports `update` and then `step` to
    /// `observer`, evaluates `model` if an evaluation is due after the update's steps (`None`
    /// where this process does not evaluate: the ranks of a data-parallel run but rank 0),
    /// and then says what the driver does next: stop, if `stop_requested` says a stop was
    /// asked for, or else write a checkpoint, if one is due.
    pub(crate) fn after_update<M: ActorCritic>(
        &mut self,
        update: UpdateReport,
        step: StepReport,
        model: Option<&M>,
        observer: &mut Observer<'_>,
        saver: &mut Saver<'_, M>,
        stop_requested: impl FnOnce() -> bool,
    ) -> Result<Next> {
        let steps = update.steps;
        observer(Event::Update(update))?;
        observer(Event::Step(step))?;
        if let Some(model) = model {
            self.evaluate_if_due(model, steps, observer, saver)?;
        }
        Ok(self.next(steps, stop_requested()))
    }

    /// What a driver does at a point where it may stop or save, `steps` into the run, with
    /// `stop` whether a stop was asked for.
    pub(crate) fn next(&self, steps: u64, stop: bool) -> Next {
        if stop {
            Next::Stop
        } else if self.checkpoints.due(steps) {
            Next::Checkpoint
        } else {
            Next::Continue
        }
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
            // The pipeline, which knows the run, stamps it.
            run_id: None,
        }
    }

    /// Hands `model`, the records, `resume` and `carried` (see [`Snapshot`]) to `saver` as
    /// the checkpoint after `steps` steps.
    pub(crate) fn save<M>(
        &mut self,
        saver: &mut Saver<'_, M>,
        model: &M,
        steps: u64,
        (resume, carried): (Option<ResumeState>, Option<ResumeState>),
    ) -> Result<()> {
        saver(&Snapshot {
            kind: SnapshotKind::Checkpoint,
            model,
            board: &self.board,
            steps,
            resume,
            carried,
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
