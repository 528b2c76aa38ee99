//! The book learner's driver (SPEC.md section 1): one environment, one update per step on a
//! transition replayed from the deque.

use super::{
    stop_requested, Checkpoints, Evaluator, Event, Observer, Saver, Snapshot, StepReport,
    TrainingOutcome,
};
use crate::algo::{BookLearner, Transition};
use crate::config::Config;
use crate::env::Env;
use crate::error::Result;
use crate::nn::NonFinite;
use crate::policy::{ActorCritic, MlpActorCritic};
use crate::rng::{run_rng, RngPurpose, RngState};
use crate::run::resume::{LearnerState, ResumeState, RESUME_FORMAT_VERSION};
use crate::run::scoreboard::Scoreboard;
use rand_chacha::ChaCha8Rng;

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
            learner: BookLearner::new(model, config.book_settings(), &config.optimization()),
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

/// Trains with the book loop from scratch, reporting to `observer`, without checkpoints.
pub fn train_book<E: Env>(
    make_env: impl Fn() -> E,
    model: MlpActorCritic,
    config: &Config,
    observer: &mut Observer<'_>,
) -> Result<(MlpActorCritic, TrainingOutcome)> {
    BookRun::new(make_env, model, config).run(observer, &mut |_| Ok(()))
}
