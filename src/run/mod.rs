//! Runs: the training loop, evaluation, and the run folder that keeps what happened.
//!
//! A run folder holds `config.toml` (every setting), `scores.csv` (one row per episode),
//! `checkpoint.safetensors` + `checkpoint.json` (the final weights and their metadata) and
//! `learning_curve.png`.

pub mod checkpoint;
pub mod eval;
pub mod files;

pub use checkpoint::{Checkpoint, EnvSpec, Metadata, Progress};
pub use eval::{evaluate, EvalSummary};

use crate::algo::{BookLearner, Transition};
use crate::config::Config;
use crate::env::Env;
use crate::error::Result;
use crate::policy::{MlpActorCritic, MlpShape};
use candle_core::{DType, Device};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Header of `scores.csv`.
pub const SCORES_HEADER: &str = "episode,steps,score,rolling_mean,wall_seconds";
/// How often (in episodes) `scores.csv` is rewritten during a run.
pub const SCORES_FLUSH_EPISODES: usize = 50;

/// What the run records after each episode.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeRecord {
    /// The episode's number, from 1.
    pub episode: usize,
    /// Environment steps since the start of the run, this episode's included.
    pub steps: u64,
    /// Sum of the episode's scaled rewards.
    pub score: f64,
    /// Mean score of the last `solve_window` episodes (fewer at the start).
    pub rolling_mean: f64,
    /// Seconds since the start of the run.
    pub wall_seconds: f64,
}

impl EpisodeRecord {
    /// The record as a `scores.csv` row, numbers in full precision.
    pub fn csv_row(&self) -> String {
        format!(
            "{},{},{},{},{:.3}",
            self.episode, self.steps, self.score, self.rolling_mean, self.wall_seconds
        )
    }
}

/// The outcome of a training loop.
#[derive(Debug, Clone)]
pub struct TrainingOutcome {
    /// One record per episode.
    pub records: Vec<EpisodeRecord>,
    /// The episode at which the rolling mean first exceeded the threshold, if it did.
    pub solved_at_episode: Option<usize>,
    /// Environment steps taken.
    pub steps: u64,
}

/// The random generator of one named purpose in a run: every stream comes from the run's seed,
/// so the same seed gives the same numbers, and the purposes draw independently.
pub fn run_rng(seed: u64, purpose: RngPurpose) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(purpose as u64);
    rng
}

/// What a random stream of a run is used for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RngPurpose {
    /// Initial weights.
    Weights = 0,
    /// Action noise and replay sampling.
    Learner = 1,
}

/// A freshly initialised actor-critic for `env`, its weights drawn from the run's seed.
pub fn new_model(env: &impl Env, config: &Config) -> Result<MlpActorCritic> {
    let action_space = env.action_space();
    let shape = MlpShape {
        observation_size: env.observation_space().dim(),
        action_size: action_space.dim(),
        hidden_units: config.hidden_units,
        action_bound: action_space.high[0],
    };
    let mut rng = run_rng(config.seed, RngPurpose::Weights);
    Ok(MlpActorCritic::new(
        shape,
        &mut rng,
        DType::F32,
        &Device::Cpu,
    )?)
}

/// Trains `learner` on `env` with the book loop of SPEC.md section 1: one stochastic action, one
/// stored transition and one update per environment step, until `max_episodes` episodes have
/// run or the rolling mean score exceeds `solve_threshold`. `on_episode` sees each record as it
/// is made.
pub fn train_book(
    env: &mut impl Env,
    learner: &mut BookLearner,
    config: &Config,
    mut on_episode: impl FnMut(&EpisodeRecord) -> Result<()>,
) -> Result<TrainingOutcome> {
    let start = Instant::now();
    let mut rng = run_rng(config.seed, RngPurpose::Learner);
    let bound = env.action_space();
    let mut window: VecDeque<f64> = VecDeque::with_capacity(config.solve_window);
    let mut records = Vec::new();
    let mut steps = 0u64;
    let mut solved_at_episode = None;

    for episode in 1..=config.max_episodes {
        let seed = (episode == 1).then_some(config.seed);
        let mut observation = env.reset(seed);
        let mut score = 0.0;
        loop {
            let (raw, clipped) = learner.model.sample(&observation, &mut rng)?;
            debug_assert_eq!(clipped.len(), bound.dim());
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
            if ended {
                break;
            }
        }
        if window.len() == config.solve_window {
            window.pop_front();
        }
        window.push_back(score);
        let rolling_mean = window.iter().sum::<f64>() / window.len() as f64;
        let record = EpisodeRecord {
            episode,
            steps,
            score,
            rolling_mean,
            wall_seconds: start.elapsed().as_secs_f64(),
        };
        on_episode(&record)?;
        records.push(record);
        if rolling_mean > config.solve_threshold {
            solved_at_episode = Some(episode);
            break;
        }
    }
    Ok(TrainingOutcome {
        records,
        solved_at_episode,
        steps,
    })
}

/// `scores.csv` for `records`.
pub fn scores_csv(records: &[EpisodeRecord]) -> String {
    let mut out = String::with_capacity(48 * (records.len() + 1));
    out.push_str(SCORES_HEADER);
    out.push('\n');
    for r in records {
        out.push_str(&r.csv_row());
        out.push('\n');
    }
    out
}

/// The files a finished run wrote.
#[derive(Debug, Clone)]
pub struct RunFiles {
    /// The run folder.
    pub dir: PathBuf,
    /// The outcome of training.
    pub outcome: TrainingOutcome,
}

/// Trains the book agent on Pendulum as `config` says and writes the run folder `dir`:
/// config, scores (rewritten every [`SCORES_FLUSH_EPISODES`] episodes), final checkpoint and
/// learning curve. `on_episode` sees every record (for progress display).
pub fn train_pendulum(
    config: &Config,
    dir: &Path,
    mut on_episode: impl FnMut(&EpisodeRecord),
    on_start: impl FnOnce(&MlpActorCritic),
) -> Result<RunFiles> {
    let spec = EnvSpec::pendulum_from(config);
    let mut env = spec.make();
    let model = new_model(&env, config)?;
    on_start(&model);
    let header = "# The full config of this run; `a2c train pendulum --config` reads it back.\n";
    files::write_atomic(
        &dir.join("config.toml"),
        format!("{header}{}", config.to_toml()).as_bytes(),
    )?;
    let mut learner = BookLearner::new(model, config);
    let scores_path = dir.join("scores.csv");
    let mut so_far: Vec<EpisodeRecord> = Vec::new();
    let outcome = train_book(&mut env, &mut learner, config, |record| {
        on_episode(record);
        so_far.push(record.clone());
        if record.episode % SCORES_FLUSH_EPISODES == 0 {
            files::write_atomic(&scores_path, scores_csv(&so_far).as_bytes())?;
        }
        Ok(())
    })?;
    files::write_atomic(&scores_path, scores_csv(&outcome.records).as_bytes())?;

    let metadata = Metadata {
        format: checkpoint::FORMAT.into(),
        format_version: checkpoint::FORMAT_VERSION,
        a2c_version: env!("CARGO_PKG_VERSION").into(),
        env_id: env.id().into(),
        env: spec,
        observation_size: env.observation_space().dim(),
        action_size: env.action_space().dim(),
        action_bound: env.action_space().high[0],
        weights_file: checkpoint::WEIGHTS_FILE.into(),
        config: config.clone(),
        progress: Progress {
            episodes: outcome.records.len(),
            steps: outcome.steps,
            solved_at_episode: outcome.solved_at_episode,
            last_rolling_mean: outcome.records.last().map(|r| r.rolling_mean),
        },
    };
    checkpoint::save(dir, &learner.model, &metadata)?;
    crate::report::plot::learning_curve(
        &outcome.records,
        config.solve_threshold,
        &format!(
            "Pendulum, preset {:?}, seed {}",
            config.algorithm, config.seed
        )
        .to_lowercase(),
        &dir.join("learning_curve.png"),
    )?;
    Ok(RunFiles {
        dir: dir.to_path_buf(),
        outcome,
    })
}
