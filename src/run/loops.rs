//! The training loops of the book learner and of synchronous A2C. (A3C's loop lives with its
//! workers in [`crate::algo::a3c`].) Both report every episode and evaluation to an observer,
//! stop by the rules of a [`Scoreboard`], hand their complete state to a checkpoint writer every
//! `checkpoint_every_steps` steps and at the end, and can start again from such a state.
//!
//! A loop stops early, cleanly and after a checkpoint, when [`request_stop`](super::request_stop)
//! was called (the command line does so on Ctrl-C).

use super::resume::{LearnerState, ResumeState, RESUME_FORMAT_VERSION};
use super::{
    derived_seed, evaluate, run_rng, stop_requested, Event, RngPurpose, Scoreboard, StepReport,
    TrainingOutcome,
};
use crate::algo::a2c::{A2cLearner, A2cSettings, RolloutCollector};
use crate::algo::{BookLearner, Transition};
use crate::config::Config;
use crate::env::{Env, VecEnv};
use crate::error::{Error, Result};
use crate::nn::NonFinite;
use crate::policy::{ActorCritic, MlpActorCritic};
use crate::rng::RngState;
use rand_chacha::ChaCha8Rng;

/// Reports events (episodes, evaluations) as they happen.
pub type Observer<'a> = dyn FnMut(Event<'_>) -> Result<()> + 'a;
/// Writes a checkpoint.
pub type Saver<'a, M = MlpActorCritic> = dyn FnMut(&Snapshot<'_, M>) -> Result<()> + 'a;

/// What a loop hands to the checkpoint writer.
pub struct Snapshot<'a, M = MlpActorCritic> {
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

    /// Evaluates `model` deterministically, records the result and reports it.
    pub(crate) fn run(
        &mut self,
        model: &impl ActorCritic,
        steps: u64,
        board: &mut Scoreboard,
        observer: &mut Observer<'_>,
    ) -> Result<()> {
        while self.next <= steps {
            self.next += self.every;
        }
        let summary = evaluate(model, &mut self.env, self.episodes, true, self.seed)?;
        observer(Event::Evaluation(board.evaluation(steps, &summary)))
    }
}

/// When checkpoints are due, and the step of the last one written.
struct Checkpoints {
    every: u64,
    next: u64,
    last: Option<u64>,
}

impl Checkpoints {
    fn new(config: &Config, steps: u64, resumed: bool) -> Self {
        let every = config.checkpoint_every_steps;
        Self {
            every,
            next: steps
                .checked_div(every)
                .map_or(u64::MAX, |k| (k + 1) * every),
            last: resumed.then_some(steps),
        }
    }

    fn due(&self, steps: u64) -> bool {
        steps >= self.next
    }

    fn written(&mut self, steps: u64) {
        self.last = Some(steps);
        while self.next <= steps {
            self.next = self.next.saturating_add(self.every);
        }
    }

    /// Turns a [`NonFinite`] tensor error met at `steps` into [`Error::NonFinite`].
    fn error(&self, e: candle_core::Error, steps: u64) -> Error {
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

/// The book learner's run: one environment, one update per step (SPEC.md section 1).
pub struct BookRun<E, M = MlpActorCritic> {
    config: Config,
    env: E,
    evaluator: Evaluator<E>,
    learner: BookLearner<M>,
    rng: ChaCha8Rng,
    steps: u64,
    board: Scoreboard,
    checkpoints: Checkpoints,
}

impl<E: Env, M: ActorCritic> BookRun<E, M> {
    /// A fresh run of `model` on environments from `make_env`.
    pub fn new(make_env: impl Fn() -> E, model: M, config: &Config) -> Self {
        Self {
            env: make_env(),
            evaluator: Evaluator::new(make_env(), config, 0),
            learner: BookLearner::new(model, config),
            rng: run_rng(config.seed, RngPurpose::Learner),
            steps: 0,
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
        let LearnerState::Book { env, replay } = state.learner else {
            return Err("the saved state is not the book learner's".into());
        };
        let mut run = Self::new(&make_env, model, config);
        run.env.restore(&env)?;
        run.learner.optimizers.restore(state.optimizers)?;
        for t in replay {
            run.learner.replay.push(t);
        }
        run.rng = state.learner_rng.restore()?;
        run.steps = state.steps;
        run.board = Scoreboard::restored(config, state.board);
        run.evaluator = Evaluator::new(make_env(), config, state.steps);
        run.checkpoints = Checkpoints::new(config, state.steps, true);
        Ok(run)
    }

    /// The complete state, or `None` if the environment cannot be saved. Taken between
    /// episodes.
    pub fn state(&self) -> Option<ResumeState> {
        Some(ResumeState {
            format_version: RESUME_FORMAT_VERSION,
            config: self.config.clone(),
            steps: self.steps,
            board: self.board.state(),
            learner_rng: RngState::of(&self.rng),
            optimizers: self.learner.optimizers.states(),
            observation_normalizer: self.learner.model.observation_normalizer().cloned(),
            learner: LearnerState::Book {
                env: self.env.snapshot()?,
                replay: self.learner.replay.transitions().cloned().collect(),
            },
        })
    }

    /// Trains until a stopping rule holds (or a stop is requested); the environment's first
    /// reset is seeded with the run's seed.
    pub fn run(
        mut self,
        observer: &mut Observer<'_>,
        saver: &mut Saver<'_, M>,
    ) -> Result<(M, TrainingOutcome)> {
        let config = self.config.clone();
        let mut interrupted = false;
        while !self.board.should_stop(self.steps) {
            let seed = self.board.records.is_empty().then_some(config.seed);
            let mut observation = self.env.reset(seed);
            let mut score = 0.0;
            loop {
                let (raw, clipped) = self.learner.model.sample(&observation, &mut self.rng)?;
                if let Some(bad) = raw.iter().find(|a| !a.is_finite()) {
                    let e = NonFinite::error(format!("action ({bad})"));
                    return Err(self.checkpoints.error(e, self.steps));
                }
                let step = self.env.step(&clipped);
                let reward = step.reward * config.reward_scale;
                score += reward;
                self.steps += 1;
                let done = step.terminated || (step.truncated && config.time_limit_is_terminal);
                let ended = step.done();
                let transition = Transition {
                    observation,
                    action: if config.store_clipped_action {
                        clipped
                    } else {
                        raw
                    },
                    reward,
                    next_observation: step.observation,
                    done,
                };
                observation = transition.next_observation.clone();
                let steps = self.steps;
                self.learner
                    .observe_and_train(transition, &mut self.rng)
                    .map_err(|e| self.checkpoints.error(e, steps))?;
                observer(Event::Progress(StepReport {
                    steps,
                    reward,
                    episode_score: score,
                    status: self.env.status(),
                }))?;
                if self.evaluator.due(self.steps) {
                    let model = &self.learner.model;
                    self.evaluator
                        .run(model, self.steps, &mut self.board, observer)?;
                }
                if ended || (config.max_steps > 0 && self.steps >= config.max_steps) {
                    break;
                }
            }
            observer(Event::Episode(self.board.episode(score, self.steps)))?;
            if stop_requested() {
                interrupted = true;
                break;
            }
            if self.checkpoints.due(self.steps) {
                self.save(saver)?;
            }
        }
        self.save(saver)?;
        let outcome = TrainingOutcome {
            scoreboard: self.board,
            steps: self.steps,
            interrupted,
        };
        Ok((self.learner.model, outcome))
    }

    fn save(&mut self, saver: &mut Saver<'_, M>) -> Result<()> {
        saver(&Snapshot {
            model: &self.learner.model,
            board: &self.board,
            steps: self.steps,
            resume: self.state(),
        })?;
        self.checkpoints.written(self.steps);
        Ok(())
    }
}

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
        Self {
            collector: RolloutCollector::new(
                envs,
                derived_seed(config.seed, RngPurpose::Environments),
                run_rng(config.seed, RngPurpose::Learner),
                A2cSettings::from_config(config),
            ),
            evaluator: Evaluator::new(make_env(), config, 0),
            learner: A2cLearner::new(model, config),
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

/// Trains with the book loop from scratch, reporting to `observer`, without checkpoints.
pub fn train_book<E: Env>(
    make_env: impl Fn() -> E,
    model: MlpActorCritic,
    config: &Config,
    observer: &mut Observer<'_>,
) -> Result<(MlpActorCritic, TrainingOutcome)> {
    BookRun::new(make_env, model, config).run(observer, &mut |_| Ok(()))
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
