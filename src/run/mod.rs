//! Runs: the training loops, evaluation, stopping rules, and the run folder that keeps what
//! happened.
//!
//! A run folder holds `config.toml` (every setting), `scores.csv` (one row per episode),
//! `evals.csv` (one row per evaluation during training, when there are any),
//! `checkpoint.safetensors` + `checkpoint.json` (the final weights and their metadata) and
//! `learning_curve.png`.

pub mod checkpoint;
pub mod eval;
pub mod files;
pub mod loops;
pub mod resume;
pub mod trade;

pub use checkpoint::{Checkpoint, EnvSpec, Metadata, Progress};
pub use eval::{evaluate, EvalSummary};
pub use loops::{train_a2c, train_book};

use crate::config::{Algorithm, Config};
use crate::env::Env;
use crate::error::{Error, Result};
use crate::nn::RunningMeanStd;
use crate::policy::{MlpActorCritic, MlpShape};
use candle_core::{DType, Device};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// Header of `scores.csv`.
pub const SCORES_HEADER: &str = "episode,steps,score,rolling_mean,wall_seconds";
/// Header of `evals.csv`.
pub const EVALS_HEADER: &str = "steps,mean_return,std_return,wall_seconds";

/// What the run records after each episode.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpisodeRecord {
    /// The episode's number, from 1.
    pub episode: usize,
    /// Environment steps since the start of the run (over all environments) when it ended.
    pub steps: u64,
    /// Sum of the episode's rewards times `reward_scale`.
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

/// A deterministic evaluation made during training.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EvalRecord {
    /// Environment steps of training before it.
    pub steps: u64,
    /// Mean raw return.
    pub mean_return: f64,
    /// Standard deviation of the raw returns.
    pub std_return: f64,
    /// Seconds since the start of the run.
    pub wall_seconds: f64,
}

impl EvalRecord {
    /// The record as an `evals.csv` row.
    pub fn csv_row(&self) -> String {
        format!(
            "{},{},{},{:.3}",
            self.steps, self.mean_return, self.std_return, self.wall_seconds
        )
    }
}

/// Something a training loop reports as it happens.
#[derive(Debug, Clone)]
pub enum Event<'a> {
    /// An episode ended.
    Episode(&'a EpisodeRecord),
    /// An evaluation was made.
    Evaluation(&'a EvalRecord),
    /// Training went on (after every step of the book learner, every rollout of A2C): for
    /// progress displays within long episodes.
    Progress(StepReport),
}

/// Where training stands within an episode.
#[derive(Debug, Clone, PartialEq)]
pub struct StepReport {
    /// Environment steps since the start of the run.
    pub steps: u64,
    /// The last reward (times `reward_scale`) of the first environment.
    pub reward: f64,
    /// The sum of those rewards so far in its episode.
    pub episode_score: f64,
    /// The first environment's own account of its episode ([`crate::env::Env::status`]).
    pub status: Option<String>,
}

/// The records of a run so far and its stopping rules: stop when the rolling mean score
/// exceeds `solve_threshold`, when an evaluation reaches `target_eval_return`, after
/// `max_episodes` episodes, or after `max_steps` environment steps.
#[derive(Debug, Clone)]
pub struct Scoreboard {
    window: VecDeque<f64>,
    solve_window: usize,
    solve_threshold: Option<f64>,
    target_eval_return: Option<f64>,
    max_episodes: usize,
    max_steps: u64,
    start: Instant,
    /// Seconds run before this process took over (a resumed run).
    earlier_seconds: f64,
    /// One record per episode.
    pub records: Vec<EpisodeRecord>,
    /// One record per evaluation.
    pub evals: Vec<EvalRecord>,
    /// The episode at which the rolling mean first exceeded the threshold.
    pub solved_at_episode: Option<usize>,
    /// The training steps after which an evaluation first reached the target.
    pub target_reached_at_step: Option<u64>,
}

impl Scoreboard {
    /// An empty scoreboard with the stopping rules of `config`; the clock starts now.
    pub fn new(config: &Config) -> Self {
        Self {
            window: VecDeque::with_capacity(config.solve_window.min(4096)),
            solve_window: config.solve_window,
            solve_threshold: config.solve_threshold,
            target_eval_return: config.target_eval_return,
            max_episodes: config.max_episodes,
            max_steps: config.max_steps,
            start: Instant::now(),
            earlier_seconds: 0.0,
            records: Vec::new(),
            evals: Vec::new(),
            solved_at_episode: None,
            target_reached_at_step: None,
        }
    }

    /// Seconds since the start of the run (over all its processes, for a resumed run).
    pub fn elapsed(&self) -> f64 {
        self.earlier_seconds + self.start.elapsed().as_secs_f64()
    }

    /// What a resumed run needs of the scoreboard.
    pub fn state(&self) -> BoardState {
        BoardState {
            window: self.window.iter().copied().collect(),
            records: self.records.clone(),
            evals: self.evals.clone(),
            solved_at_episode: self.solved_at_episode,
            target_reached_at_step: self.target_reached_at_step,
            elapsed_seconds: self.elapsed(),
        }
    }

    /// A scoreboard with the rules of `config` that continues from `state`.
    pub fn restored(config: &Config, state: BoardState) -> Self {
        let mut board = Self::new(config);
        board.window = state.window.into_iter().collect();
        board.records = state.records;
        board.evals = state.evals;
        board.solved_at_episode = state.solved_at_episode;
        board.target_reached_at_step = state.target_reached_at_step;
        board.earlier_seconds = state.elapsed_seconds;
        board
    }

    /// Records an episode that scored `score` and ended after `steps` steps of the run.
    pub fn episode(&mut self, score: f64, steps: u64) -> &EpisodeRecord {
        if self.window.len() == self.solve_window {
            self.window.pop_front();
        }
        self.window.push_back(score);
        let rolling_mean = self.window.iter().sum::<f64>() / self.window.len() as f64;
        let episode = self.records.len() + 1;
        if self.solved_at_episode.is_none()
            && self.solve_threshold.is_some_and(|t| rolling_mean > t)
        {
            self.solved_at_episode = Some(episode);
        }
        self.records.push(EpisodeRecord {
            episode,
            steps,
            score,
            rolling_mean,
            wall_seconds: self.elapsed(),
        });
        self.records.last().expect("just pushed")
    }

    /// Records an evaluation made after `steps` steps of training.
    pub fn evaluation(&mut self, steps: u64, summary: &EvalSummary) -> &EvalRecord {
        if self.target_reached_at_step.is_none()
            && self
                .target_eval_return
                .is_some_and(|t| summary.mean_return >= t)
        {
            self.target_reached_at_step = Some(steps);
        }
        self.evals.push(EvalRecord {
            steps,
            mean_return: summary.mean_return,
            std_return: summary.std_return,
            wall_seconds: self.elapsed(),
        });
        self.evals.last().expect("just pushed")
    }

    /// Whether a stopping rule holds after `steps` steps.
    pub fn should_stop(&self, steps: u64) -> bool {
        self.solved_at_episode.is_some()
            || self.target_reached_at_step.is_some()
            || self.records.len() >= self.max_episodes
            || (self.max_steps > 0 && steps >= self.max_steps)
    }

    /// Why the run stopped, in words.
    pub fn stop_reason(&self, steps: u64) -> String {
        if let Some(episode) = self.solved_at_episode {
            format!(
                "solved at episode {episode} (mean of the last {} scores above {})",
                self.solve_window,
                self.solve_threshold.unwrap_or_default()
            )
        } else if let Some(at) = self.target_reached_at_step {
            format!(
                "reached the target eval return {} after {at} steps",
                self.target_eval_return.unwrap_or_default()
            )
        } else {
            format!(
                "not solved: stopped after {} episodes and {steps} steps",
                self.records.len()
            )
        }
    }
}

/// The part of a [`Scoreboard`] a resumed run needs.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BoardState {
    /// The scores in the rolling window.
    pub window: Vec<f64>,
    /// Every episode so far.
    pub records: Vec<EpisodeRecord>,
    /// Every evaluation so far.
    pub evals: Vec<EvalRecord>,
    /// See [`Scoreboard::solved_at_episode`].
    pub solved_at_episode: Option<usize>,
    /// See [`Scoreboard::target_reached_at_step`].
    pub target_reached_at_step: Option<u64>,
    /// Seconds run so far.
    pub elapsed_seconds: f64,
}

/// The outcome of a training loop.
#[derive(Debug, Clone)]
pub struct TrainingOutcome {
    /// Episode and evaluation records, and which rule stopped the run.
    pub scoreboard: Scoreboard,
    /// Environment steps taken.
    pub steps: u64,
    /// The run stopped because a stop was requested (Ctrl-C), not by a rule of its config.
    pub interrupted: bool,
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
    /// Action noise and replay sampling (A3C: worker `k` uses stream `Learner + 16 k`).
    Learner = 1,
    /// Seeds of the training environments.
    Environments = 2,
    /// Seed of the evaluation environment.
    Evaluation = 3,
}

/// The seed of the environments of a run, or of its evaluations.
pub fn derived_seed(seed: u64, purpose: RngPurpose) -> u64 {
    use rand::RngCore;
    run_rng(seed, purpose).next_u64()
}

/// The network shape that `config` gives for observations of `observation_size` values and
/// `action_size` actions bounded by `action_bound`.
pub fn model_shape(
    observation_size: usize,
    action_size: usize,
    action_bound: f64,
    config: &Config,
) -> MlpShape {
    MlpShape {
        observation_size,
        action_size,
        hidden_layers: config.hidden_layers.clone(),
        action_bound,
        spread: config.policy_spread,
        log_std_init: config.log_std_init,
        mean_init_scale: config.mean_init_scale,
        squash_mean: config.squash_mean,
    }
}

/// A freshly initialised actor-critic for `env`, its weights drawn from the run's seed, with
/// observation statistics if the config normalises observations.
pub fn new_model(env: &impl Env, config: &Config) -> Result<MlpActorCritic> {
    let action_space = env.action_space();
    let obs_size = env.observation_space().dim();
    let shape = model_shape(obs_size, action_space.dim(), action_space.high[0], config);
    let mut rng = run_rng(config.seed, RngPurpose::Weights);
    let mut model = MlpActorCritic::new(shape, &mut rng, DType::F32, &Device::Cpu)?;
    if config.normalize_observations {
        model.observation_normalizer = Some(RunningMeanStd::new(obs_size));
        model.observation_clip = config.observation_clip;
    }
    Ok(model)
}

/// `scores.csv` for `records`.
pub fn scores_csv(records: &[EpisodeRecord]) -> String {
    csv_text(SCORES_HEADER, records.iter().map(EpisodeRecord::csv_row))
}

/// `evals.csv` for `evals`.
pub fn evals_csv(evals: &[EvalRecord]) -> String {
    csv_text(EVALS_HEADER, evals.iter().map(EvalRecord::csv_row))
}

fn csv_text(header: &str, rows: impl Iterator<Item = String>) -> String {
    let mut out = format!("{header}\n");
    for row in rows {
        out.push_str(&row);
        out.push('\n');
    }
    out
}

/// Writes `config.toml` into the run folder `dir`, with a header saying how `a2c train ENV`
/// reads it back.
fn write_run_config(dir: &Path, config: &Config, env: &str) -> Result<()> {
    let header = format!(
        "# The full config of this run; `a2c train {env} --config config.toml` reads it back.\n"
    );
    files::write_atomic(
        &dir.join("config.toml"),
        format!("{header}{}", config.to_toml()).as_bytes(),
    )
}

/// The files a finished run wrote.
#[derive(Debug, Clone)]
pub struct RunFiles {
    /// The run folder.
    pub dir: PathBuf,
    /// The outcome of training.
    pub outcome: TrainingOutcome,
}

/// The checkpoint metadata of a Pendulum run of `config` after `steps` steps.
fn pendulum_metadata(config: &Config, board: &Scoreboard, steps: u64) -> Metadata {
    let spec = EnvSpec::pendulum_from(config);
    let env = spec.make();
    Metadata {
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
        progress: Progress::of(board, steps),
    }
}

/// Where a Pendulum run starts from: scratch, or a resume file.
enum Start {
    Fresh(MlpActorCritic),
    Resumed(MlpActorCritic, Box<resume::ResumeState>),
}

/// Trains on Pendulum with the learner `config.algorithm` names and writes the run folder
/// `dir`: config, scores and evaluations,
/// checkpoints (every `checkpoint_every_steps` steps and at the end, with the resume file) and
/// the learning curve. `on_event` sees every record (for progress display), `on_start` the
/// initial model (for its summary).
pub fn train_pendulum(
    config: &Config,
    dir: &Path,
    on_event: impl FnMut(Event<'_>),
    on_start: impl FnOnce(&MlpActorCritic),
) -> Result<RunFiles> {
    let model = new_model(&EnvSpec::pendulum_from(config).make(), config)?;
    on_start(&model);
    write_run_config(dir, config, "pendulum")?;
    run_pendulum(config, dir, Start::Fresh(model), on_event)
}

/// Continues the Pendulum run in `dir` from its resume file, with `config` (the saved config,
/// possibly with a new step or episode limit).
pub fn resume_pendulum(
    dir: &Path,
    edit_config: impl FnOnce(Config) -> Result<Config>,
    on_event: impl FnMut(Event<'_>),
) -> Result<RunFiles> {
    let path = dir.join(resume::RESUME_FILE);
    let (tensors, mut state) = resume::load(&path)?;
    let config = edit_config(state.config.clone())?;
    if config.algorithm == Algorithm::A3c {
        return Err(Error::Argument(format!(
            "{}: A3C runs cannot be resumed (their workers are not reproducible); start a new run",
            dir.display()
        )));
    }
    state.config = config.clone();
    let mut model = new_model(&EnvSpec::pendulum_from(&config).make(), &config)?;
    resume::restore_weights(&mut model, tensors, &path)?;
    model.observation_normalizer = state.observation_normalizer.clone();
    run_pendulum(
        &config,
        dir,
        Start::Resumed(model, Box::new(state)),
        on_event,
    )
}

fn run_pendulum(
    config: &Config,
    dir: &Path,
    start: Start,
    mut on_event: impl FnMut(Event<'_>),
) -> Result<RunFiles> {
    let spec = EnvSpec::pendulum_from(config);
    let scores_path = dir.join("scores.csv");
    let evals_path = dir.join("evals.csv");
    // Evaluations are few: evals.csv is rewritten after each. Episodes are many: scores.csv
    // is rewritten at each checkpoint, from the scoreboard, which holds the only copy.
    let mut evals = match &start {
        Start::Fresh(_) => Vec::new(),
        Start::Resumed(_, state) => state.board.evals.clone(),
    };
    let mut observer = |event: Event<'_>| -> Result<()> {
        let evaluation = match &event {
            Event::Evaluation(record) => Some((*record).clone()),
            _ => None,
        };
        on_event(event);
        if let Some(record) = evaluation {
            evals.push(record);
            files::write_atomic(&evals_path, evals_csv(&evals).as_bytes())?;
        }
        Ok(())
    };
    let mut saver = |snapshot: &loops::Snapshot<'_>| -> Result<()> {
        // The resume file first: it is the point a restart continues from; the files a person
        // reads follow it.
        if let Some(state) = &snapshot.resume {
            resume::save(&dir.join(resume::RESUME_FILE), snapshot.model, state)?;
        }
        let metadata = pendulum_metadata(config, snapshot.board, snapshot.steps);
        checkpoint::save(dir, snapshot.model, &metadata)?;
        files::write_atomic(&scores_path, scores_csv(&snapshot.board.records).as_bytes())
    };
    let make_env = || spec.make();
    let name_folder = |e: Error| match e {
        Error::NonFinite {
            step,
            quantity,
            last_checkpoint_step,
            ..
        } => Error::NonFinite {
            step,
            quantity,
            last_checkpoint_step,
            run_dir: Some(dir.to_path_buf()),
        },
        other => other,
    };
    let trained = match (config.algorithm, start) {
        (Algorithm::Book, Start::Fresh(model)) => {
            loops::BookRun::new(make_env, model, config).run(&mut observer, &mut saver)
        }
        (Algorithm::A2c, Start::Fresh(model)) => {
            loops::A2cRun::new(make_env, model, config).run(&mut observer, &mut saver)
        }
        (Algorithm::A3c, Start::Fresh(model)) => {
            crate::algo::a3c::train_a3c(make_env, model, config, &mut observer).and_then(
                |(model, outcome)| {
                    saver(&loops::Snapshot {
                        model: &model,
                        board: &outcome.scoreboard,
                        steps: outcome.steps,
                        resume: None,
                    })?;
                    Ok((model, outcome))
                },
            )
        }
        (Algorithm::Book, Start::Resumed(model, state)) => {
            loops::BookRun::resumed(make_env, model, config, *state)
                .map_err(|e| Error::bad_file(&dir.join(resume::RESUME_FILE), e))?
                .run(&mut observer, &mut saver)
        }
        (_, Start::Resumed(model, state)) => {
            loops::A2cRun::resumed(make_env, model, config, *state)
                .map_err(|e| Error::bad_file(&dir.join(resume::RESUME_FILE), e))?
                .run(&mut observer, &mut saver)
        }
    };
    let (_, outcome) = trained.map_err(name_folder)?;
    let goals = (config.solve_threshold, config.target_eval_return);
    finish_run(dir, config, "Pendulum", goals, outcome)
}

/// The end of every training run: draws the learning curve of `outcome` into `dir` and
/// returns the run's files. `goals` are the solve threshold and the evaluation target to mark
/// on the curve, where the game has them.
fn finish_run(
    dir: &Path,
    config: &Config,
    game: &str,
    goals: (Option<f64>, Option<f64>),
    outcome: TrainingOutcome,
) -> Result<RunFiles> {
    let board = &outcome.scoreboard;
    let title = format!("{game}, {:?}, seed {}", config.algorithm, config.seed);
    crate::report::plot::learning_curve(
        &board.records,
        &board.evals,
        goals.0,
        goals.1,
        config.reward_scale,
        &title,
        &dir.join("learning_curve.png"),
    )?;
    Ok(RunFiles {
        dir: dir.to_path_buf(),
        outcome,
    })
}

static STOP: AtomicBool = AtomicBool::new(false);

/// Asks every running training loop to stop after its current update, write a checkpoint and
/// return (the command line calls this on Ctrl-C).
pub fn request_stop() {
    STOP.store(true, Ordering::SeqCst);
}

/// Whether [`request_stop`] was called.
pub fn stop_requested() -> bool {
    STOP.load(Ordering::SeqCst)
}
