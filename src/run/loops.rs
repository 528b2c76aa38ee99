//! The training loops of the book learner and of synchronous A2C. (A3C's loop lives with its
//! workers in [`crate::algo::a3c`].) Both report every episode and evaluation to an observer
//! and stop by the rules of a [`Scoreboard`].

use super::{derived_seed, evaluate, run_rng, Event, RngPurpose, Scoreboard, TrainingOutcome};
use crate::algo::a2c::{A2cLearner, A2cSettings, RolloutCollector};
use crate::algo::{BookLearner, Transition};
use crate::config::Config;
use crate::env::{Env, VecEnv};
use crate::error::Result;
use crate::policy::MlpActorCritic;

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
    /// The evaluations that `config` asks for, on `env`.
    pub(crate) fn new(env: E, config: &Config) -> Self {
        Self {
            env,
            seed: derived_seed(config.seed, RngPurpose::Evaluation),
            every: config.eval_every_steps,
            episodes: config.eval_episodes,
            next: config.eval_every_steps,
        }
    }

    /// Whether an evaluation is due after `steps` steps.
    pub(crate) fn due(&self, steps: u64) -> bool {
        self.every > 0 && steps >= self.next
    }

    /// Evaluates `model` deterministically, records the result and reports it.
    pub(crate) fn run(
        &mut self,
        model: &MlpActorCritic,
        steps: u64,
        board: &mut Scoreboard,
        observer: &mut dyn FnMut(Event<'_>) -> Result<()>,
    ) -> Result<()> {
        while self.next <= steps {
            self.next += self.every;
        }
        let summary = evaluate(model, &mut self.env, self.episodes, true, self.seed)?;
        observer(Event::Evaluation(board.evaluation(steps, &summary)))
    }
}

/// Trains with the book loop of SPEC.md section 1: one stochastic action, one stored
/// transition and one update per environment step, until a stopping rule of the config holds.
/// The environment's first reset is seeded with the run's seed.
pub fn train_book<E: Env>(
    make_env: impl Fn() -> E,
    model: MlpActorCritic,
    config: &Config,
    observer: &mut dyn FnMut(Event<'_>) -> Result<()>,
) -> Result<(MlpActorCritic, TrainingOutcome)> {
    let mut board = Scoreboard::new(config);
    let mut env = make_env();
    let mut evaluator = Evaluator::new(make_env(), config);
    let mut learner = BookLearner::new(model, config);
    let mut rng = run_rng(config.seed, RngPurpose::Learner);
    let mut steps = 0u64;
    while !board.should_stop(steps) {
        let seed = board.records.is_empty().then_some(config.seed);
        let mut observation = env.reset(seed);
        let mut score = 0.0;
        loop {
            let (raw, clipped) = learner.model.sample(&observation, &mut rng)?;
            let step = env.step(&clipped);
            let reward = step.reward * config.reward_scale;
            score += reward;
            steps += 1;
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
            learner.observe_and_train(transition, &mut rng)?;
            if evaluator.due(steps) {
                evaluator.run(&learner.model, steps, &mut board, observer)?;
            }
            if ended || (config.max_steps > 0 && steps >= config.max_steps) {
                break;
            }
        }
        observer(Event::Episode(board.episode(score, steps)))?;
    }
    Ok((
        learner.model,
        TrainingOutcome {
            scoreboard: board,
            steps,
        },
    ))
}

/// Trains with synchronous A2C (see [`crate::algo::a2c`]) on `n_envs` environments from
/// `make_env`, one update per rollout, until a stopping rule of the config holds.
pub fn train_a2c<E: Env>(
    make_env: impl Fn() -> E,
    model: MlpActorCritic,
    config: &Config,
    observer: &mut dyn FnMut(Event<'_>) -> Result<()>,
) -> Result<(MlpActorCritic, TrainingOutcome)> {
    let mut board = Scoreboard::new(config);
    let envs = VecEnv::new((0..config.n_envs).map(|_| make_env()).collect());
    let mut collector = RolloutCollector::new(
        envs,
        derived_seed(config.seed, RngPurpose::Environments),
        run_rng(config.seed, RngPurpose::Learner),
        A2cSettings::from_config(config),
    );
    let mut evaluator = Evaluator::new(make_env(), config);
    let mut learner = A2cLearner::new(model, config);
    while !board.should_stop(collector.steps()) {
        if config.max_steps > 0 {
            let progress = collector.steps() as f64 / config.max_steps as f64;
            learner.optimizers.set_progress(progress);
        }
        let (rollout, finished) = collector.collect(&mut learner.model)?;
        for episode in finished {
            observer(Event::Episode(
                board.episode(episode.score, episode.collector_steps),
            ))?;
        }
        learner.update(&rollout)?;
        let steps = collector.steps();
        if evaluator.due(steps) {
            evaluator.run(&learner.model, steps, &mut board, observer)?;
        }
    }
    let steps = collector.steps();
    Ok((
        learner.model,
        TrainingOutcome {
            scoreboard: board,
            steps,
        },
    ))
}
