//! The synchronous A2C driver (see [`crate::algo::a2c`]): `n_envs` environments stepped
//! together, one update per rollout.

use super::{
    stop_requested, Checkpoints, Evaluator, Event, Observer, RolloutCollector, Saver, Snapshot,
    StepReport, TrainingOutcome,
};
use crate::algo::A2cLearner;
use crate::config::Config;
use crate::env::{Env, VecEnv};
use crate::error::Result;
use crate::policy::{ActorCritic, MlpActorCritic};
use crate::rng::{derived_seed, run_rng, RngPurpose};
use crate::run::resume::{LearnerState, ResumeState, RESUME_FORMAT_VERSION};
use crate::run::scoreboard::Scoreboard;

/// A synchronous A2C run (see [`crate::algo::a2c`]): `n_envs` environments, one update per
/// rollout.
pub struct A2cRun<E, M = MlpActorCritic> {
    config: Config,
    collector: RolloutCollector<E>,
    evaluator: Evaluator<E>,
    learner: A2cLearner<M>,
    board: Scoreboard,
    checkpoints: Checkpoints,
}

impl<E: Env, M: ActorCritic> A2cRun<E, M> {
    /// A fresh run of `model` on environments from `make_env`.
    pub fn new(make_env: impl Fn() -> E, model: M, config: &Config) -> Self {
        let envs = VecEnv::new((0..config.n_envs).map(|_| make_env()).collect());
        let settings = config.a2c_settings();
        Self {
            collector: RolloutCollector::new(
                envs,
                derived_seed(config.seed, RngPurpose::Environments),
                run_rng(config.seed, RngPurpose::Learner),
                settings,
            ),
            evaluator: Evaluator::new(make_env(), config, 0),
            learner: A2cLearner::new(model, settings, &config.optimization()),
            board: Scoreboard::new(config),
            checkpoints: Checkpoints::new(config, 0, false),
            config: config.clone(),
        }
    }

    /// A run that continues from `state`, with `model` holding the saved weights.
    pub fn resumed(
        make_env: impl Fn() -> E,
        model: M,
        config: &Config,
        state: ResumeState,
    ) -> std::result::Result<Self, String> {
        let LearnerState::A2c { collector } = state.learner else {
            return Err("the saved state is not the A2C learner's".into());
        };
        let steps = collector.steps;
        let mut run = Self::new(&make_env, model, config);
        run.collector.restore(collector)?;
        run.learner.optimizers.restore(state.optimizers)?;
        run.board = Scoreboard::restored(config, state.board);
        run.evaluator = Evaluator::new(make_env(), config, steps);
        run.checkpoints = Checkpoints::new(config, steps, true);
        Ok(run)
    }

    /// The complete state, or `None` if an environment cannot be saved. Taken between
    /// rollouts.
    pub fn state(&self) -> Option<ResumeState> {
        let collector = self.collector.state()?;
        Some(ResumeState {
            format_version: RESUME_FORMAT_VERSION,
            config: self.config.clone(),
            steps: collector.steps,
            board: self.board.state(),
            learner_rng: collector.rng.clone(),
            optimizers: self.learner.optimizers.states(),
            observation_normalizer: self.learner.model.observation_normalizer().cloned(),
            learner: LearnerState::A2c { collector },
        })
    }

    /// Trains until a stopping rule holds (or a stop is requested).
    pub fn run(
        mut self,
        observer: &mut Observer<'_>,
        saver: &mut Saver<'_, M>,
    ) -> Result<(M, TrainingOutcome)> {
        let config = self.config.clone();
        let mut interrupted = false;
        while !self.board.should_stop(self.collector.steps()) {
            let before = self.collector.steps();
            if config.max_steps > 0 {
                let progress = self.collector.steps() as f64 / config.max_steps as f64;
                self.learner.optimizers.set_progress(progress);
            }
            let (rollout, finished) = self
                .collector
                .collect(&mut self.learner.model)
                .map_err(|e| self.checkpoints.error(e, before))?;
            for episode in finished {
                observer(Event::Episode(
                    self.board.episode(episode.score, episode.collector_steps),
                ))?;
            }
            let steps = self.collector.steps();
            self.learner
                .update(&rollout)
                .map_err(|e| self.checkpoints.error(e, steps))?;
            observer(Event::Progress(StepReport {
                steps,
                reward: self.collector.last_reward(),
                episode_score: self.collector.running_score(),
                status: self.collector.status(),
            }))?;
            if self.evaluator.due(steps) {
                self.evaluator
                    .run(&self.learner.model, steps, &mut self.board, observer)?;
            }
            if stop_requested() {
                interrupted = true;
                break;
            }
            if self.checkpoints.due(steps) {
                self.save(saver)?;
            }
        }
        self.save(saver)?;
        let steps = self.collector.steps();
        let outcome = TrainingOutcome {
            scoreboard: self.board,
            steps,
            interrupted,
        };
        Ok((self.learner.model, outcome))
    }

    fn save(&mut self, saver: &mut Saver<'_, M>) -> Result<()> {
        saver(&Snapshot {
            model: &self.learner.model,
            board: &self.board,
            steps: self.collector.steps(),
            resume: self.state(),
        })?;
        self.checkpoints.written(self.collector.steps());
        Ok(())
    }
}

/// Trains with synchronous A2C from scratch, reporting to `observer`, without checkpoints.
pub fn train_a2c<E: Env>(
    make_env: impl Fn() -> E,
    model: MlpActorCritic,
    config: &Config,
    observer: &mut Observer<'_>,
) -> Result<(MlpActorCritic, TrainingOutcome)> {
    A2cRun::new(make_env, model, config).run(observer, &mut |_| Ok(()))
}
