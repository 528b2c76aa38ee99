//! The book learner's driver (docs/reference.md section 1): one environment, one update per step on a
//! transition replayed from the deque.

use super::{
    stop_requested, Event, LearnerState, Ledger, Observer, ResumeState, Saver, StepReport,
    TrainingOutcome, UpdateReport,
};
use crate::algo::{BookLearner, Transition};
use crate::config::Config;
use crate::env::Env;
use crate::error::Result;
use crate::nn::NonFinite;
use crate::policy::{ActorCritic, MlpActorCritic};
use crate::rng::{run_rng, RngPurpose, RngState};
use rand_chacha::ChaCha8Rng;

/// The book learner's run: one environment, one update per step (docs/reference.md section 1).
pub struct BookRun<E, M = MlpActorCritic> {
    env: E,
    learner: BookLearner<M>,
    rng: ChaCha8Rng,
    steps: u64,
    ledger: Ledger<E>,
}

impl<E: Env, M: ActorCritic> BookRun<E, M> {
    /// A fresh run of `model` on environments from `make_env`.
    pub fn new(make_env: impl Fn() -> E, model: M, config: &Config) -> Self {
        Self {
            env: make_env(),
            learner: BookLearner::new(model, config.book_settings(), &config.optimization()),
            rng: run_rng(config.seed, RngPurpose::Learner),
            steps: 0,
            ledger: Ledger::new(&make_env, config),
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
        run.ledger = Ledger::resumed(&make_env, config, state.board, state.steps);
        Ok(run)
    }

    /// The complete state, or `None` if the environment cannot be saved. Taken between
    /// episodes.
    pub fn state(&self) -> Option<ResumeState> {
        let learner = LearnerState::Book {
            env: self.env.snapshot()?,
            replay: self.learner.replay.transitions().cloned().collect(),
        };
        Some(self.ledger.resume_state(
            self.steps,
            &self.learner.model,
            &self.learner.optimizers,
            RngState::of(&self.rng),
            learner,
        ))
    }

    /// Trains until a stopping rule holds (or a stop is requested); the environment's first
    /// reset is seeded with the run's seed.
    pub fn run(
        mut self,
        observer: &mut Observer<'_>,
        saver: &mut Saver<'_, M>,
    ) -> Result<(M, TrainingOutcome)> {
        let config = self.ledger.config.clone();
        let mut interrupted = false;
        while !self.ledger.board.should_stop(self.steps) {
            let seed = self.ledger.board.records.is_empty().then_some(config.seed);
            let mut observation = self.env.reset(seed);
            let mut score = 0.0;
            loop {
                let (raw, clipped) = self.learner.model.sample(&observation, &mut self.rng)?;
                if let Some(bad) = raw.iter().find(|a| !a.is_finite()) {
                    let e = NonFinite::error(format!("action ({bad})"));
                    return Err(self.ledger.checkpoints.error(e, self.steps));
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
                let learning_rate = self.learner.optimizers.actor_learning_rate();
                let losses = self
                    .learner
                    .observe_and_train(transition, &mut self.rng)
                    .map_err(|e| self.ledger.checkpoints.error(e, steps))?;
                observer(Event::Update(UpdateReport {
                    steps,
                    losses,
                    learning_rate,
                }))?;
                observer(Event::Step(StepReport {
                    steps,
                    reward,
                    episode_score: score,
                    status: self.env.status(),
                    metrics: self.env.metrics(),
                }))?;
                self.ledger
                    .evaluate_if_due(&self.learner.model, self.steps, observer, saver)?;
                if ended || (config.max_steps > 0 && self.steps >= config.max_steps) {
                    break;
                }
            }
            observer(Event::Episode(self.ledger.board.episode(score, self.steps)))?;
            if stop_requested() {
                interrupted = true;
                break;
            }
            if self.ledger.checkpoints.due(self.steps) {
                self.save(saver)?;
            }
        }
        self.save(saver)?;
        let outcome = self.ledger.outcome(self.steps, interrupted);
        Ok((self.learner.model, outcome))
    }

    fn save(&mut self, saver: &mut Saver<'_, M>) -> Result<()> {
        let resume = self.state();
        self.ledger
            .save(saver, &self.learner.model, self.steps, resume)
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
