//! The on-policy driver of A2C and PPO: `n_envs` environments stepped together by the rollout
//! collector, then one update per rollout by the learner, one gradient step for A2C
//! ([`crate::algo::a2c`]), epochs of minibatch steps for PPO ([`crate::algo::ppo`]).

use super::{
    stop_requested, Event, LearnerState, Ledger, Observer, ResumeState, RolloutCollector, Saver,
    StepReport, TrainingOutcome, UpdateReport,
};
use crate::algo::{A2cLearner, Losses, NetworkOptimizers, PpoLearner, PpoSettings, Rollout};
use crate::config::Config;
use crate::env::{Env, VecEnv};
use crate::error::Result;
use crate::policy::{ActorCritic, MlpActorCritic};
use crate::rng::{derived_seed, minibatch_rng, run_rng, RngPurpose};

/// What the on-policy driver needs of a learner: one update per rollout, and its model and
/// optimisers to save and restore.
pub trait RolloutLearner<M>: Sized {
    /// The learner of `config`'s algorithm for `model`.
    fn for_config(model: M, config: &Config) -> Self;
    /// One update on `rollout`, the `index`-th of the run (from 0), with `seed` the run's.
    fn update(&mut self, rollout: &Rollout, index: u64, seed: u64) -> candle_core::Result<Losses>;
    /// The model being trained.
    fn model(&self) -> &M;
    /// The same, for the collector to update its observation statistics.
    fn model_mut(&mut self) -> &mut M;
    /// The optimisers.
    fn optimizers(&self) -> &NetworkOptimizers;
    /// The same, to restore or to set their learning rates.
    fn optimizers_mut(&mut self) -> &mut NetworkOptimizers;
    /// The trained model.
    fn into_model(self) -> M;
}

/// The accessors of a learner with `model` and `optimizers` fields, as both learners have.
macro_rules! learner_parts {
    () => {
        fn model(&self) -> &M {
            &self.model
        }
        fn model_mut(&mut self) -> &mut M {
            &mut self.model
        }
        fn optimizers(&self) -> &NetworkOptimizers {
            &self.optimizers
        }
        fn optimizers_mut(&mut self) -> &mut NetworkOptimizers {
            &mut self.optimizers
        }
        fn into_model(self) -> M {
            self.model
        }
    };
}

impl<M: ActorCritic> RolloutLearner<M> for A2cLearner<M> {
    fn for_config(model: M, config: &Config) -> Self {
        A2cLearner::new(model, config.a2c_settings(), &config.optimization())
    }
    fn update(
        &mut self,
        rollout: &Rollout,
        _index: u64,
        _seed: u64,
    ) -> candle_core::Result<Losses> {
        A2cLearner::update(self, rollout)
    }
    learner_parts!();
}

impl<M: ActorCritic> RolloutLearner<M> for PpoLearner<M> {
    fn for_config(model: M, config: &Config) -> Self {
        let settings: PpoSettings = config.ppo_settings();
        PpoLearner::new(model, settings, &config.optimization())
    }
    /// The minibatches of update `index` are drawn from a generator of their own, a function
    /// of the run's seed and `index` alone, so a resumed run draws them as the uninterrupted
    /// one does without saving any state.
    fn update(&mut self, rollout: &Rollout, index: u64, seed: u64) -> candle_core::Result<Losses> {
        PpoLearner::update(self, rollout, &mut minibatch_rng(seed, index))
    }
    learner_parts!();
}

/// A synchronous A2C run: one gradient step per rollout.
pub type A2cRun<E, M = MlpActorCritic> = OnPolicyRun<E, M, A2cLearner<M>>;
/// A PPO run: epochs of minibatch steps per rollout.
pub type PpoRun<E, M = MlpActorCritic> = OnPolicyRun<E, M, PpoLearner<M>>;

/// An on-policy run: `n_envs` environments, one update of the learner `L` per rollout.
pub struct OnPolicyRun<E, M, L> {
    collector: RolloutCollector<E>,
    learner: L,
    ledger: Ledger<E>,
    _model: std::marker::PhantomData<M>,
}

impl<E: Env, M: ActorCritic, L: RolloutLearner<M>> OnPolicyRun<E, M, L> {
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
            learner: L::for_config(model, config),
            ledger: Ledger::new(&make_env, config),
            _model: std::marker::PhantomData,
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
        run.learner.optimizers_mut().restore(state.optimizers)?;
        run.ledger = Ledger::resumed(&make_env, config, state.board, steps);
        Ok(run)
    }

    /// The complete state, or `None` if an environment cannot be saved. Taken between
    /// rollouts.
    pub fn state(&self) -> Option<ResumeState> {
        let collector = self.collector.state()?;
        Some(self.ledger.resume_state(
            collector.steps,
            self.learner.model(),
            self.learner.optimizers(),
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
        // Every rollout has the same size, so the steps before one number it.
        let rollout_size = (config.n_envs * config.n_steps) as u64;
        let mut interrupted = false;
        while !self.ledger.board.should_stop(self.collector.steps()) {
            let before = self.collector.steps();
            if config.max_steps > 0 {
                let progress = self.collector.steps() as f64 / config.max_steps as f64;
                self.learner.optimizers_mut().set_progress(progress);
            }
            let (rollout, finished) = self
                .collector
                .collect(self.learner.model_mut())
                .map_err(|e| self.ledger.checkpoints.error(e, before))?;
            for episode in finished {
                let record = self
                    .ledger
                    .board
                    .episode(episode.score, episode.collector_steps);
                observer(Event::Episode(record))?;
            }
            let steps = self.collector.steps();
            let learning_rate = self.learner.optimizers().actor_learning_rate();
            let losses = self
                .learner
                .update(&rollout, before / rollout_size, config.seed)
                .map_err(|e| self.ledger.checkpoints.error(e, steps))?;
            observer(Event::Update(UpdateReport {
                steps,
                losses,
                learning_rate,
            }))?;
            observer(Event::Step(StepReport {
                steps,
                reward: self.collector.last_reward(),
                episode_score: self.collector.running_score(),
                status: self.collector.status(),
                metrics: self.collector.metrics(),
            }))?;
            self.ledger
                .evaluate_if_due(self.learner.model(), steps, observer, saver)?;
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
        Ok((self.learner.into_model(), outcome))
    }

    fn save(&mut self, saver: &mut Saver<'_, M>) -> Result<()> {
        let resume = self.state();
        let steps = self.collector.steps();
        self.ledger.save(saver, self.learner.model(), steps, resume)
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
