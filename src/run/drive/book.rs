//! The book learner's driver (docs/reference.md section 1): one environment, one update per step on a
//! transition replayed from the deque.

use super::replay_keys::ReplayKeys;
use super::{
    stop_requested, EpisodeInProgress, Event, LearnerState, Ledger, Next, Observer, ResumeState,
    Saver, StepReport, TrainingOutcome, UpdateReport,
};
use crate::algo::{BookLearner, Transition};
use crate::config::Config;
use crate::env::Env;
use crate::error::Result;
use crate::nn::NonFinite;
use crate::policy::{ActorCritic, MlpActorCritic, Tapes};
use crate::rng::{run_rng, RngPurpose, RngState};
use rand_chacha::ChaCha8Rng;

/// The book learner's run: one environment, one update per step (docs/reference.md section 1).
pub struct BookRun<E, M = MlpActorCritic> {
    env: E,
    learner: BookLearner<M>,
    /// The keys of the replay deque's observations, where the environment has them.
    replay_keys: ReplayKeys,
    rng: ChaCha8Rng,
    steps: u64,
    /// The episode in play, while the run saves or stops inside it; also the one a resume
    /// point interrupted, until the run continues it.
    episode: Option<EpisodeInProgress>,
    ledger: Ledger<E>,
}

impl<E: Env, M: ActorCritic + Tapes> BookRun<E, M> {
    /// A fresh run of `model` on environments from `make_env`.
    pub fn new(make_env: impl Fn() -> E, model: M, config: &Config) -> Self {
        Self {
            env: make_env(),
            learner: BookLearner::new(model, config.book_settings(), &config.optimization()),
            replay_keys: ReplayKeys::new(config.learner.replay_capacity),
            rng: run_rng(config.run.seed, RngPurpose::Learner),
            steps: 0,
            episode: None,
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
        let LearnerState::Book {
            env,
            replay,
            keyed_replay,
            episode,
        } = state.learner
        else {
            return Err("the saved state is not the book learner's".into());
        };
        let mut run = Self::new(&make_env, model, config);
        run.env.restore(&env)?;
        run.learner.optimizers.restore(state.optimizers)?;
        let replay = match &keyed_replay {
            Some(keyed) => {
                let (transitions, keys) =
                    ReplayKeys::restore(keyed, &run.env, config.learner.replay_capacity)?;
                run.replay_keys = keys;
                transitions
            }
            None => replay,
        };
        for t in replay {
            run.learner.replay.push(t);
        }
        run.rng = state.learner_rng.restore()?;
        run.steps = state.steps;
        run.episode = episode;
        run.ledger = Ledger::resumed(&make_env, config, state.board, state.steps);
        Ok(run)
    }

    /// The complete state, or `None` if the environment cannot be saved.
    pub fn state(&self) -> Option<ResumeState> {
        let replay = &self.learner.replay;
        let keyed_replay = self.replay_keys.save(replay);
        let learner = LearnerState::Book {
            env: self.env.snapshot()?,
            replay: match keyed_replay {
                Some(_) => Vec::new(),
                None => replay.transitions().cloned().collect(),
            },
            keyed_replay,
            episode: self.episode.clone(),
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
    /// reset is seeded with the run's seed. Checkpoints and stop requests are honoured after
    /// any update, inside episodes too (a book trading episode is thousands of updates).
    pub fn run(
        mut self,
        observer: &mut Observer<'_>,
        saver: &mut Saver<'_, M>,
    ) -> Result<(M, TrainingOutcome)> {
        let config = self.ledger.config.clone();
        let mut interrupted = false;
        while !interrupted && !self.ledger.board.should_stop(self.steps) {
            let (mut observation, mut score) = match self.episode.take() {
                Some(episode) => (episode.observation, episode.score),
                None => {
                    let seed = self
                        .ledger
                        .board
                        .records
                        .is_empty()
                        .then_some(config.run.seed);
                    (self.env.reset(seed), 0.0)
                }
            };
            let mut key = self.env.observation_key();
            loop {
                let (raw, clipped) = self.learner.model.sample(&observation, &mut self.rng)?;
                if let Some(bad) = raw.iter().find(|a| !a.is_finite()) {
                    let e = NonFinite::error(format!("action ({bad})"));
                    return Err(self.ledger.checkpoints.error(e, self.steps));
                }
                let step = self.env.step(&clipped);
                let reward = step.reward * config.learner.reward_scale;
                score += reward;
                self.steps += 1;
                let done =
                    step.terminated || (step.truncated && config.learner.time_limit_is_terminal);
                let ended = step.done();
                let transition = Transition {
                    observation,
                    action: if config.learner.store_clipped_action {
                        clipped
                    } else {
                        raw
                    },
                    reward,
                    next_observation: step.observation,
                    done,
                };
                observation = transition.next_observation.clone();
                let next_key = self.env.observation_key();
                self.replay_keys.push(key, next_key.clone());
                key = next_key;
                let steps = self.steps;
                let learning_rate = self.learner.optimizers.actor_learning_rate();
                let losses = self
                    .learner
                    .observe_and_train(transition, &mut self.rng)
                    .map_err(|e| self.ledger.checkpoints.error(e, steps))?;
                let update = UpdateReport {
                    steps,
                    losses,
                    learning_rate,
                };
                let step = StepReport {
                    steps,
                    reward,
                    episode_score: score,
                    status: self.env.status(),
                    metrics: self.env.metrics(),
                };
                let model = Some(&self.learner.model);
                let next = self.ledger.after_update(
                    update,
                    step,
                    model,
                    observer,
                    saver,
                    stop_requested,
                )?;
                if ended || (config.run.max_steps > 0 && self.steps >= config.run.max_steps) {
                    break;
                }
                if next != Next::Continue {
                    self.episode = Some(EpisodeInProgress {
                        observation: observation.clone(),
                        score,
                    });
                    if next == Next::Stop {
                        interrupted = true;
                        break;
                    }
                    self.save(saver)?;
                    self.episode = None;
                }
            }
            if interrupted {
                break;
            }
            observer(Event::Episode(self.ledger.board.episode(score, self.steps)))?;
            match self.ledger.next(self.steps, stop_requested()) {
                Next::Stop => interrupted = true,
                Next::Checkpoint => self.save(saver)?,
                Next::Continue => {}
            }
        }
        self.save(saver)?;
        let outcome = self.ledger.outcome(self.steps, interrupted);
        Ok((self.learner.model, outcome))
    }

    fn save(&mut self, saver: &mut Saver<'_, M>) -> Result<()> {
        let resume = self.state();
        self.ledger
            .save(saver, &self.learner.model, self.steps, (resume, None))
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
