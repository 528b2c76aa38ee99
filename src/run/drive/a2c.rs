//! The synchronous A2C driver (see [`crate::algo::a2c`]): `n_envs` environments stepped
//! together, one update per rollout.

use super::{
    stop_requested, Event, LearnerState, Ledger, Observer, ResumeState, RolloutCollector, Saver,
    StepReport, TrainingOutcome,
};
use crate::algo::A2cLearner;
use crate::config::Config;
use crate::env::{Env, VecEnv};
use crate::error::Result;
use crate::policy::{ActorCritic, MlpActorCritic};
use crate::rng::{derived_seed, run_rng, RngPurpose};

/// A synchronous A2C run (see [`crate::algo::a2c`]): `n_envs` environments, one update per
/// rollout.
pub struct A2cRun<E, M = MlpActorCritic> {
    collector: RolloutCollector<E>,
    learner: A2cLearner<M>,
    ledger: Ledger<E>,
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
            learner: A2cLearner::new(model, settings, &config.optimization()),
            ledger: Ledger::new(make_env(), config),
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
        run.ledger = Ledger::resumed(make_env(), config, state.board, steps);
        Ok(run)
    }

    /// The complete state, or `None` if an environment cannot be saved. Taken between
    /// rollouts.
    pub fn state(&self) -> Option<ResumeState> {
        let collector = self.collector.state()?;
        Some(self.ledger.resume_state(
            collector.steps,
            &self.learner.model,
            &self.learner.optimizers,
            collector.rng.clone(),
            LearnerState::A2c { collector },
        ))
    }

    /// Trains until a stopping rule holds (or a stop is requested).
    pub fn run(
        mut self,
        observer: &mut Observer<'_>,
        saver: &mut Saver<'_, M>,
    ) -> Result<(M, TrainingOutcome)> {
        let config = self.ledger.config.clone();
        let mut interrupted = false;
        while !self.ledger.board.should_stop(self.collector.steps()) {
            let before = self.collector.steps();
            if config.max_steps > 0 {
                let progress = self.collector.steps() as f64 / config.max_steps as f64;
                self.learner.optimizers.set_progress(progress);
            }
            let (rollout, finished) = self
                .collector
                .collect(&mut self.learner.model)
                .map_err(|e| self.ledger.checkpoints.error(e, before))?;
            for episode in finished {
                let record = self
                    .ledger
                    .board
                    .episode(episode.score, episode.collector_steps);
                observer(Event::Episode(record))?;
            }
            let steps = self.collector.steps();
            self.learner
                .update(&rollout)
                .map_err(|e| self.ledger.checkpoints.error(e, steps))?;
            observer(Event::Step(StepReport {
                steps,
                reward: self.collector.last_reward(),
                episode_score: self.collector.running_score(),
                status: self.collector.status(),
            }))?;
            self.ledger
                .evaluate_if_due(&self.learner.model, steps, observer, saver)?;
            if stop_requested() {
                interrupted = true;
                break;
            }
            if self.ledger.checkpoints.due(steps) {
                self.save(saver)?;
            }
        }
        self.save(saver)?;
        let outcome = self.ledger.outcome(self.collector.steps(), interrupted);
        Ok((self.learner.model, outcome))
    }

    fn save(&mut self, saver: &mut Saver<'_, M>) -> Result<()> {
        let resume = self.state();
        let steps = self.collector.steps();
        self.ledger.save(saver, &self.learner.model, steps, resume)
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
