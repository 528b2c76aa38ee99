//! One run pipeline for every game: the [`Game`] trait says how to make the game's
//! environment and agent and what its checkpoints record; [`train`] and [`resume()`] do the
//! rest the same way for each (the run folder's files, the driver the config's algorithm
//! names, checkpoints and resume points, the learning curve).

use super::checkpoint::{GameDetails, Metadata, TrainingProgress};
use super::drive::{self, Event, ResumeState, Saver, Snapshot, SnapshotKind, TrainingOutcome};
use super::folder::{FolderLock, RunWriter};
use super::resume;
use super::scoreboard::{ScoreScale, Scoreboard};
use super::tb_log::TensorBoardLog;
use crate::cluster;
use crate::config::{Algorithm, Config};
use crate::env::Env;
use crate::error::{Error, Result};
use crate::policy::{ActorCritic, Tapes};
use candle_core::Tensor;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// A game the pipeline can train: its environment, its agent and its checkpoints' part.
pub trait Game: Sync {
    /// The environment the drivers step.
    type Env: Env + Send;
    /// The agent it trains.
    type Model: ActorCritic + Tapes;
    /// The game's part of the checkpoint metadata.
    type Details: GameDetails<Model = Self::Model>;

    /// The game's name in `a2c train NAME` (the run's `config.toml` says so).
    const COMMAND: &'static str;
    /// The game's name in titles.
    const TITLE: &'static str;
    /// What its unscaled returns are, for scores of runs with a `reward_scale` ("Pendulum's
    /// units").
    const SCORE_UNITS: &'static str;

    /// Refuses settings this game cannot honour, before anything is written.
    fn check(&self, config: &Config) -> Result<()>;

    /// A fresh environment.
    fn make_env(&self) -> Self::Env;

    /// A freshly initialised agent, its weights drawn from the run's seed.
    fn new_model(&self, config: &Config) -> Result<Self::Model>;

    /// The checkpoint metadata's game part.
    fn details(&self) -> Self::Details;

    /// The solve threshold and the evaluation target to mark on the learning curve.
    fn goals(&self, config: &Config) -> (Option<f64>, Option<f64>);
}

/// The files a finished run wrote.
#[derive(Debug, Clone)]
pub struct RunFiles {
    /// The run folder.
    pub dir: PathBuf,
    /// The outcome of training.
    pub outcome: TrainingOutcome,
}

/// Where a run starts from: scratch, or a resume point.
enum Start<M> {
    Fresh(M),
    Resumed(M, Box<ResumeState>),
}

/// Trains a fresh agent on `game` with `config` and writes the run folder `dir`: config,
/// scores and evaluations, checkpoints (every `checkpoint_every_steps` steps and at the end,
/// with the resume file where the game can save its state) and the learning curve.
/// `on_event` sees every record and progress report, `on_start` the initial model (for its
/// summary). The caller holds the folder (see [`super::folder::create_run_folder`], which
/// makes a fresh one and its lock).
pub fn train<G: Game>(
    game: &G,
    config: &Config,
    dir: &Path,
    on_event: impl FnMut(Event<'_>),
    on_start: impl FnOnce(&G::Model),
) -> Result<RunFiles> {
    game.check(config)?;
    check_distributed(config)?;
    let model = game.new_model(config)?;
    on_start(&model);
    let writer = RunWriter::new(dir, &resume::new_run_id(), config.run.keep_checkpoints);
    if cluster::for_training().is_root() {
        writer.run_config(config, G::COMMAND)?;
    }
    run(game, config, &writer, Start::Fresh(model), on_event)
}

/// Continues the run in `dir` from its resume file, holding the folder's lock: `make_game`
/// builds the game from the saved config after `edit_config` has changed it (a new step or
/// episode limit).
pub fn resume<G: Game>(
    dir: &Path,
    edit_config: impl FnOnce(Config) -> Result<Config>,
    make_game: impl FnOnce(&Config) -> Result<G>,
    on_event: impl FnMut(Event<'_>),
) -> Result<RunFiles> {
    // In a data-parallel run rank 0 reads the folder and hands the resume file to the others,
    // which may run where the folder is not.
    let cluster = cluster::for_training();
    let _lock = match cluster.is_root() {
        true => {
            let lock = FolderLock::take(dir)?;
            lock.remove_stale_temporaries();
            Some(lock)
        }
        false => None,
    };
    let path = dir.join(resume::RESUME_FILE);
    let mut bytes = match cluster.is_root() {
        true => resume::read(&path)?,
        false => Vec::new(),
    };
    cluster.broadcast(&mut bytes);
    let (tensors, mut state) = resume::parse(&bytes, &path)?;
    let config = edit_config(state.config.clone())?;
    if cluster.is_root() {
        resume::check_belongs(dir, &state, &config)?;
    }
    check_new_limits(dir, &state, &config)?;
    if config.run.algorithm == Algorithm::A3c {
        return Err(Error::Argument(format!(
            "{}: A3C runs cannot be resumed (their workers are not reproducible); start a new run",
            dir.display()
        )));
    }
    let board = Scoreboard::restored(&config, state.board.clone());
    if board.should_stop(state.steps) {
        let advice = match board.stopped_by_a_limit(state.steps) {
            true => "give a larger --max-steps or --episodes to train it further",
            false => "its stopping rule holds, so it is finished; train a new run to go further",
        };
        return Err(Error::NothingToDo(format!(
            "{}: the run has already stopped ({}); {advice}",
            dir.display(),
            board.stop_reason(
                state.steps,
                &ScoreScale::new(config.learner.reward_scale, G::SCORE_UNITS)
            )
        )));
    }
    state.config = config.clone();
    let game = make_game(&config)?;
    game.check(&config)?;
    check_distributed(&config)?;
    let model = restored_model(&game, &config, tensors, &state, &path)?;
    // What the run now uses (new limits included), so the folder keeps describing its run.
    let run_id = state.run_id.clone().unwrap_or_else(resume::new_run_id);
    let writer = RunWriter::new(dir, &run_id, config.run.keep_checkpoints);
    if cluster.is_root() {
        writer.run_config(&config, G::COMMAND)?;
    }
    run(
        &game,
        &config,
        &writer,
        Start::Resumed(model, Box::new(state)),
        on_event,
    )
}

/// Refuses a limit given to a resume that the run has already passed (a step limit below its
/// steps, an episode limit below its episodes): it would stop at once, as if it had reached
/// the limit.
fn check_new_limits(dir: &Path, state: &ResumeState, config: &Config) -> Result<()> {
    let (steps, episodes) = (state.steps, state.board.records.len());
    let run = &state.config;
    let passed = if config.run.max_steps != run.run.max_steps
        && config.run.max_steps > 0
        && config.run.max_steps <= steps
    {
        Some(format!(
            "--max-steps {}: the run has already taken {steps} steps",
            config.run.max_steps
        ))
    } else if config.run.max_episodes != run.run.max_episodes
        && config.run.max_episodes > 0
        && config.run.max_episodes <= episodes
    {
        Some(format!(
            "--episodes {}: the run has already played {episodes} episodes",
            config.run.max_episodes
        ))
    } else {
        None
    };
    match passed {
        Some(what) => Err(Error::Argument(format!(
            "{what} in {}; give a larger limit to train it further",
            dir.display()
        ))),
        None => Ok(()),
    }
}

/// Refuses what a data-parallel run cannot do: the book learner (one environment, a replay
/// deque) and A3C (its own threads) have no ranks to average over.
fn check_distributed(config: &Config) -> Result<()> {
    let ranks = cluster::for_training().size();
    match config.run.algorithm {
        Algorithm::Book | Algorithm::A3c if ranks > 1 => Err(Error::Argument(format!(
            "algorithm \"{}\" does not train on {ranks} MPI processes; data-parallel runs are \
             for a2c and ppo (run the others without mpirun, or give seeds to the ranks with \
             --seeds)",
            config.run.algorithm.name()
        ))),
        _ => Ok(()),
    }
}

/// The game's agent with the weights and observation statistics of a resume point.
fn restored_model<G: Game>(
    game: &G,
    config: &Config,
    tensors: HashMap<String, Tensor>,
    state: &ResumeState,
    path: &Path,
) -> Result<G::Model> {
    let mut model = game.new_model(config)?;
    resume::restore_weights(&mut model, tensors, path)?;
    if let (Some(stats), Some(saved)) = (
        model.observation_normalizer_mut(),
        &state.observation_normalizer,
    ) {
        *stats = saved.clone();
    }
    Ok(model)
}

fn run<G: Game>(
    game: &G,
    config: &Config,
    writer: &RunWriter,
    start: Start<G::Model>,
    mut on_event: impl FnMut(Event<'_>),
) -> Result<RunFiles> {
    let dir = writer.dir();
    // A stop request now waits for the driver's checkpoint.
    let _training = drive::Training::begin();
    // Rank 0 alone writes (every rank of a data-parallel run trains the same model).
    let root = cluster::for_training().is_root();
    // Evaluations are few: evals.csv is rewritten after each. Episodes are many: scores.csv
    // is rewritten at each checkpoint, from the scoreboard, which holds the only copy.
    let mut evals = match &start {
        Start::Fresh(_) => Vec::new(),
        Start::Resumed(_, state) => state.board.evals.clone(),
    };
    let log = match config.run.tensorboard && root {
        true => Some(TensorBoardLog::create(dir)?),
        false => None,
    };
    let log = std::cell::RefCell::new(log);
    let mut observer = |event: Event<'_>| -> Result<()> {
        if let Some(log) = log.borrow_mut().as_mut() {
            log.log(&event)?;
        }
        let evaluation = match &event {
            Event::Evaluation(record) => Some((*record).clone()),
            _ => None,
        };
        on_event(event);
        if let (Some(record), true) = (evaluation, root) {
            evals.push(record);
            writer.evals(&evals)?;
        }
        Ok(())
    };
    let details = game.details();
    let mut saver = |snapshot: &Snapshot<'_, G::Model>| -> Result<()> {
        if !root {
            return Ok(());
        }
        let progress = TrainingProgress::of(snapshot.board, snapshot.steps);
        let metadata = Metadata::new(details.clone(), config, progress);
        if snapshot.kind == SnapshotKind::BestEvaluation {
            return writer.best(snapshot.model, &metadata);
        }
        if let Some(log) = log.borrow_mut().as_mut() {
            log.flush()?;
        }
        let records = &snapshot.board.records;
        writer.checkpoint(snapshot.model, &metadata, records, snapshot.resume.as_ref())?;
        if snapshot.resume.is_some() {
            drive::note_checkpoint(dir, snapshot.steps);
        }
        Ok(())
    };
    let resume_error = |e: String| Error::bad_file(&dir.join(resume::RESUME_FILE), e);
    let make_env = || game.make_env();
    let trained = match (config.run.algorithm, start) {
        (Algorithm::Book, Start::Fresh(model)) => {
            drive::BookRun::new(make_env, model, config).run(&mut observer, &mut saver)
        }
        (Algorithm::A2c, Start::Fresh(model)) => {
            drive::A2cRun::new(make_env, model, config).run(&mut observer, &mut saver)
        }
        (Algorithm::Ppo, Start::Fresh(model)) => {
            drive::PpoRun::new(make_env, model, config).run(&mut observer, &mut saver)
        }
        (Algorithm::A3c, Start::Fresh(model)) => {
            drive::train_a3c(make_env, model, config, &mut observer, &mut saver)
                .and_then(|(model, outcome)| save_final(&mut saver, model, outcome))
        }
        (Algorithm::Book, Start::Resumed(model, state)) => {
            drive::BookRun::resumed(make_env, model, config, *state)
                .map_err(resume_error)?
                .run(&mut observer, &mut saver)
        }
        (Algorithm::Ppo, Start::Resumed(model, state)) => {
            drive::PpoRun::resumed(make_env, model, config, *state)
                .map_err(resume_error)?
                .run(&mut observer, &mut saver)
        }
        (_, Start::Resumed(model, state)) => {
            drive::A2cRun::resumed(make_env, model, config, *state)
                .map_err(resume_error)?
                .run(&mut observer, &mut saver)
        }
    };
    let (_, outcome) = trained.map_err(|e| e.in_run_folder(dir))?;
    if !root {
        return Ok(RunFiles {
            dir: dir.to_path_buf(),
            outcome,
        });
    }
    finish_run(writer, config, G::TITLE, game.goals(config), outcome)
}

/// Writes the checkpoint of a driver that does not write its own (A3C).
fn save_final<M>(
    saver: &mut Saver<'_, M>,
    model: M,
    outcome: TrainingOutcome,
) -> Result<(M, TrainingOutcome)> {
    saver(&Snapshot {
        kind: SnapshotKind::Checkpoint,
        model: &model,
        board: &outcome.scoreboard,
        steps: outcome.steps,
        resume: None,
        carried: None,
    })?;
    Ok((model, outcome))
}

/// The end of every training run: draws the learning curve of `outcome` and returns the
/// run's files. `goals` are the solve threshold and the evaluation target to mark on the
/// curve, where the game has them.
fn finish_run(
    writer: &RunWriter,
    config: &Config,
    title: &str,
    goals: (Option<f64>, Option<f64>),
    outcome: TrainingOutcome,
) -> Result<RunFiles> {
    writer.learning_curve(&outcome.scoreboard, config, title, goals)?;
    Ok(RunFiles {
        dir: writer.dir().to_path_buf(),
        outcome,
    })
}
