//! The on-policy driver of A2C and PPO: `n_envs` environments stepped together by the rollout
//! collector, then one update per rollout by the learner, one gradient step for A2C
//! ([`crate::algo::a2c`]), epochs of minibatch steps for PPO ([`crate::algo::ppo`]).

use super::ranks;
use super::{
    stop_requested, Event, LearnerState, Ledger, Next, Observer, ResumeState, RolloutCollector,
    Saver, StepReport, TrainingOutcome, UpdateReport,
};
use crate::algo::{A2cLearner, Losses, NetworkOptimizers, PpoLearner, PpoSettings, Rollout};
use crate::cluster::{self, Cluster};
use crate::config::Config;
use crate::env::{Env, VecEnv, VectorEnv};
use crate::error::Result;
use crate::policy::{ActorCritic, MlpActorCritic};
use crate::rng::{derived_seed, minibatch_rng, worker_rng, RngPurpose};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// What the on-policy driver needs of a learner: one update per rollout, and its model and
/// optimisers to save and restore.
pub trait RolloutLearner<M>: Sized {
    /// The learner of `config`'s algorithm for `model`, averaging its updates over the ranks
    /// of `cluster`.
    fn for_config(model: M, config: &Config, cluster: Cluster) -> Self;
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
    fn for_config(model: M, config: &Config, cluster: Cluster) -> Self {
        let learner = A2cLearner::new(model, config.a2c_settings(), &config.optimization());
        A2cLearner { cluster, ..learner }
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
    fn for_config(model: M, config: &Config, cluster: Cluster) -> Self {
        let settings: PpoSettings = config.ppo_settings();
        let learner = PpoLearner::new(model, settings, &config.optimization());
        PpoLearner { cluster, ..learner }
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

/// An on-policy run: `n_envs` environments, one update of the learner `L` per rollout. In a
/// data-parallel run ([`crate::cluster`]) each rank steps `n_envs` environments of its own and
/// the steps counted are every rank's together. The environments stepped are a [`VecEnv`] of
/// environments of this process, or any other [`VectorEnv`] (`V`: the Python package's
/// `gymnasium.vector` environments).
pub struct OnPolicyRun<E, M, L, V = VecEnv<E>> {
    collector: RolloutCollector<V>,
    learner: L,
    ledger: Ledger<E>,
    cluster: Cluster,
    /// Set from outside to stop the run after its current update, as a stop request does.
    stop: Option<Arc<AtomicBool>>,
    _model: std::marker::PhantomData<M>,
}

impl<E: Env, M: ActorCritic, L: RolloutLearner<M>> OnPolicyRun<E, M, L> {
    /// A fresh run of `model` on `config.n_envs` environments from `make_env`, on the ranks of
    /// [`cluster::for_training`] (this process alone outside `mpirun`).
    pub fn new(make_env: impl Fn() -> E, model: M, config: &Config) -> Self {
        let envs = VecEnv::new((0..config.learner.n_envs).map(|_| make_env()).collect());
        Self::with_envs(envs, make_env, model, config)
    }

    /// A run that continues from `state`, with `model` holding the saved weights; a
    /// data-parallel run continues on as many ranks as it had.
    pub fn resumed(
        make_env: impl Fn() -> E,
        model: M,
        config: &Config,
        state: ResumeState,
    ) -> std::result::Result<Self, String> {
        let (collector, mut other_ranks) = state.learner.into_collectors()?;
        let mut run = Self::new(&make_env, model, config);
        let ranks = other_ranks.len() + 1;
        if ranks != run.cluster.size() {
            return Err(format!(
                "the run was trained on {ranks} process(es); resume it with as many (`mpirun -np {ranks} a2c resume ...`{})",
                if ranks == 1 { ", or without mpirun" } else { "" }
            ));
        }
        let own = match run.cluster.rank() {
            0 => collector,
            rank => other_ranks.swap_remove(rank - 1),
        };
        let steps = own.steps * ranks as u64;
        run.collector.restore(own)?;
        run.learner.optimizers_mut().restore(state.optimizers)?;
        run.ledger = Ledger::resumed(&make_env, config, state.board, steps);
        Ok(run)
    }
}

impl<E: Env, M: ActorCritic, L: RolloutLearner<M>, V: VectorEnv> OnPolicyRun<E, M, L, V> {
    /// A fresh run of `model` on `envs` (`config.n_envs` of them), evaluated during training
    /// on environments from `make_env`, on the ranks of [`cluster::for_training`].
    pub fn with_envs(envs: V, make_env: impl Fn() -> E, model: M, config: &Config) -> Self {
        Self::of_parts(envs, Ledger::new(&make_env, config), model, config)
    }

    /// A run that continues the learning of an earlier one in this process on the fresh
    /// environments `envs` (reset as a fresh run's are): `state` ([`Self::run_carrying`])
    /// gives the step count, the optimisers' moments, the reward statistics, the action-noise
    /// generator and the records, and `model` holds the weights and observation statistics.
    /// The learning-rate schedule runs over `config.max_steps` steps counted from the first
    /// run's start.
    pub fn continuing(
        envs: V,
        make_env: impl Fn() -> E,
        model: M,
        config: &Config,
        state: ResumeState,
    ) -> std::result::Result<Self, String> {
        let (collector, other_ranks) = state.learner.into_collectors()?;
        let ledger = Ledger::resumed(&make_env, config, state.board, state.steps);
        let mut run = Self::of_parts(envs, ledger, model, config);
        if !other_ranks.is_empty() || run.cluster.size() != 1 {
            return Err("a run is continued in one process, not under mpirun".into());
        }
        run.collector.carry_on(collector)?;
        run.learner.optimizers_mut().restore(state.optimizers)?;
        Ok(run)
    }

    /// Stops the run after the update in progress once `flag` is set, as a stop request
    /// ([`super::request_stop`]) does: the outcome says `interrupted`.
    pub fn stopping_when(mut self, flag: Arc<AtomicBool>) -> Self {
        self.stop = Some(flag);
        self
    }

    fn of_parts(envs: V, ledger: Ledger<E>, model: M, config: &Config) -> Self {
        let cluster = cluster::for_training();
        Self {
            collector: RolloutCollector::for_rank(
                envs,
                derived_seed(config.run.seed, RngPurpose::Environments),
                // Rank 0's is the one-process run's generator.
                worker_rng(config.run.seed, cluster.rank()),
                config.a2c_settings(),
                cluster.clone(),
            ),
            learner: L::for_config(model, config, cluster.clone()),
            ledger,
            cluster,
            stop: None,
            _model: std::marker::PhantomData,
        }
    }

    /// Steps so far over every rank's environments.
    fn steps(&self) -> u64 {
        self.collector.steps() * self.cluster.size() as u64
    }

    /// The complete state, or `None` if an environment cannot be saved; on rank 0 of a
    /// data-parallel run it holds every rank's collector (every rank takes part). Taken
    /// between rollouts.
    pub fn state(&self) -> Option<ResumeState> {
        let collector = self.collector.state();
        let other_ranks = ranks::gather_collectors(&self.cluster, collector.as_ref())?;
        let collector = collector?;
        Some(self.ledger.resume_state(
            self.steps(),
            self.learner.model(),
            self.learner.optimizers(),
            collector.rng.clone(),
            LearnerState::OnPolicy {
                collector,
                other_ranks,
            },
        ))
    }

    /// What a later run of this process continues from ([`Self::continuing`]): the complete
    /// state but the environments' (which the later run resets).
    fn carried_state(&self) -> ResumeState {
        let collector = self.collector.carried_state();
        self.ledger.resume_state(
            self.steps(),
            self.learner.model(),
            self.learner.optimizers(),
            collector.rng.clone(),
            LearnerState::OnPolicy {
                collector,
                other_ranks: Vec::new(),
            },
        )
    }

    /// Trains until a stopping rule holds (or a stop is requested on any rank).
    pub fn run(
        mut self,
        observer: &mut Observer<'_>,
        saver: &mut Saver<'_, M>,
    ) -> Result<(M, TrainingOutcome)> {
        let interrupted = self.train(observer, saver)?;
        let steps = self.steps();
        let outcome = self.ledger.outcome(steps, interrupted);
        Ok((self.learner.into_model(), outcome))
    }

    /// [`Self::run`], returning also the state a later run continues from
    /// ([`Self::continuing`]).
    pub fn run_carrying(
        mut self,
        observer: &mut Observer<'_>,
        saver: &mut Saver<'_, M>,
    ) -> Result<(M, TrainingOutcome, ResumeState)> {
        let interrupted = self.train(observer, saver)?;
        let carried = self.carried_state();
        let steps = self.steps();
        let outcome = self.ledger.outcome(steps, interrupted);
        Ok((self.learner.into_model(), outcome, carried))
    }

    /// The training loop of [`Self::run`], ending with a checkpoint; whether a stop request
    /// ended it.
    fn train(&mut self, observer: &mut Observer<'_>, saver: &mut Saver<'_, M>) -> Result<bool> {
        let config = self.ledger.config.clone();
        // Every rollout has the same size, so the steps before one number it.
        let rollout_size = (config.learner.n_envs * config.learner.n_steps) as u64;
        let mut interrupted = false;
        // Rank 0 alone records the episodes and evaluations, so its stopping rules decide.
        while !self
            .cluster
            .root_decides(self.ledger.board.should_stop(self.steps()))
        {
            let before = self.steps();
            if config.run.max_steps > 0 {
                let progress = before as f64 / config.run.max_steps as f64;
                self.learner.optimizers_mut().set_progress(progress);
            }
            let (rollout, finished) = self
                .collector
                .collect(self.learner.model_mut())
                .map_err(|e| self.ledger.checkpoints.error(e, before))?;
            for episode in ranks::gather_episodes(&self.cluster, finished) {
                let record = self
                    .ledger
                    .board
                    .episode(episode.score, episode.collector_steps);
                observer(Event::Episode(record))?;
            }
            let steps = self.steps();
            let learning_rate = self.learner.optimizers().actor_learning_rate();
            let update = self.collector.steps() / rollout_size;
            let losses = self
                .learner
                .update(&rollout, update - 1, config.run.seed)
                .map_err(|e| self.ledger.checkpoints.error(e, steps))?;
            ranks::check_parameters(&self.cluster, self.learner.model(), update)?;
            let update = UpdateReport {
                steps,
                losses,
                learning_rate,
            };
            let step = StepReport {
                steps,
                reward: self.collector.last_reward(),
                episode_score: self.collector.running_score(),
                status: self.collector.status(),
                metrics: self.collector.metrics(),
            };
            let (cluster, stop) = (&self.cluster, &self.stop);
            let stopped = || stop.as_ref().is_some_and(|f| f.load(Ordering::SeqCst));
            let next = self.ledger.after_update(
                update,
                step,
                cluster.is_root().then(|| self.learner.model()),
                observer,
                saver,
                || cluster.any(stop_requested() || stopped()),
            )?;
            match next {
                Next::Stop => {
                    interrupted = true;
                    break;
                }
                Next::Checkpoint => self.save(saver)?,
                Next::Continue => {}
            }
        }
        self.save(saver)?;
        Ok(interrupted)
    }

    fn save(&mut self, saver: &mut Saver<'_, M>) -> Result<()> {
        let resume = self.state();
        let carried = resume.is_none().then(|| self.carried_state());
        let steps = self.steps();
        self.ledger
            .save(saver, self.learner.model(), steps, (resume, carried))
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
