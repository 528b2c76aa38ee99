//! What lets `a2c resume` finish a `--seeds` folder: the record of the command that made it
//! ([`SeedsRecord`], written before any seed starts), each finished seed's result
//! ([`SEED_RESULT`]), and where each seed stands ([`seed_progress`]).

use super::seed_dir;
use crate::config::{Config, GameKind};
use crate::error::{Error, Result};
use crate::files::write_atomic;
use crate::run::drive::TrainingOutcome;
use crate::run::pipeline::RunFiles;
use crate::run::resume::RESUME_FILE;
use crate::run::scoreboard::Scoreboard;
use serde::{de::DeserializeOwned, Serialize};
use std::path::{Path, PathBuf};

/// The file of a `--seeds` folder that records the command writing it (see [`SeedsRecord`]).
pub const SEEDS_RECORD: &str = "seeds.json";

/// The file of a seed's run folder that holds its result once it is finished (trained and
/// scored), so that `a2c resume` of the `--seeds` folder keeps it as it is.
pub const SEED_RESULT: &str = "seed.json";

/// The game a `--seeds` folder trains.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SeedsGame {
    /// Pendulum, each seed scored by its final evaluations.
    Pendulum,
    /// The trading game, each seed scored by its in-sample backtest.
    Trade,
}

/// What a `--seeds` command was asked to do, written into its folder before any seed starts,
/// so that `a2c resume` of the folder can finish the seeds it did not.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct SeedsRecord {
    /// The game.
    pub game: SeedsGame,
    /// The preset's name (in the summary's title).
    pub preset: String,
    /// The seeds, in the order given.
    pub seeds: Vec<u64>,
    /// The config every seed trains with (each with its own `seed`).
    pub config: Config,
    /// The trading game's data source, as a checkpoint names it (`bundled:sp500` or a folder).
    pub data: Option<PathBuf>,
}

impl SeedsRecord {
    /// Writes the record into the `--seeds` folder `root`, atomically.
    pub fn write(&self, root: &Path) -> Result<()> {
        let json = serde_json::to_vec_pretty(self).expect("a seeds record serialises");
        write_atomic(&root.join(SEEDS_RECORD), &json)
    }

    /// Reads the record of the `--seeds` folder `root`.
    pub fn read(root: &Path) -> Result<SeedsRecord> {
        let path = root.join(SEEDS_RECORD);
        let bytes = std::fs::read(&path).map_err(|e| Error::io(&path, e))?;
        let damaged = |e: serde_json::Error| {
            Error::bad_file(
                &path,
                format!("not the record of a `--seeds` command ({e}); it was edited or damaged, so the seeds cannot be resumed"),
            )
        };
        let mut value: serde_json::Value = serde_json::from_slice(&bytes).map_err(damaged)?;
        // A record written before configs named their game: the record names it.
        let game = match value.get("game").and_then(|g| g.as_str()) {
            Some("trade") => GameKind::Trading,
            _ => GameKind::Control,
        };
        if let Some(config) = value.get_mut("config") {
            Config::upgrade_stored_json(config, game);
        }
        serde_json::from_value(value).map_err(damaged)
    }
}

/// Where one seed of a `--seeds` folder stands.
#[derive(Debug)]
pub enum SeedProgress<R> {
    /// Trained and scored: its result.
    Finished(R),
    /// Stopped with a resume point, or trained to the end but not scored yet.
    Resumable,
    /// Never started, or stopped before its first resume point: it trains from scratch.
    Unstarted,
}

/// Where the seed `seed` of the `--seeds` folder `root` stands.
pub fn seed_progress<R: DeserializeOwned + HasDir>(
    root: &Path,
    seed: u64,
) -> Result<SeedProgress<R>> {
    let dir = seed_dir(root, seed);
    let result_path = dir.join(SEED_RESULT);
    if result_path.is_file() {
        let bytes = std::fs::read(&result_path).map_err(|e| Error::io(&result_path, e))?;
        let mut result: R = serde_json::from_slice(&bytes).map_err(|e| {
            Error::bad_file(
                &result_path,
                format!(
                    "not a seed's result ({e}); remove it, and `a2c resume` scores the seed again"
                ),
            )
        })?;
        // The folder as this command names it.
        result.set_dir(dir);
        return Ok(SeedProgress::Finished(result));
    }
    match dir.join(RESUME_FILE).is_file() {
        true => Ok(SeedProgress::Resumable),
        false => Ok(SeedProgress::Unstarted),
    }
}

/// A seed's result, which knows its run folder.
pub trait HasDir {
    /// Names the seed's run folder.
    fn set_dir(&mut self, dir: PathBuf);
}

/// Writes a finished seed's `result` into its run folder `dir`, atomically.
pub fn write_seed_result(dir: &Path, result: &impl Serialize) -> Result<()> {
    let json = serde_json::to_vec_pretty(result).expect("a seed's result serialises");
    write_atomic(&dir.join(SEED_RESULT), &json)
}

/// `config` with the step and episode limits of `limits` (the saved config of a seed resumed
/// by its `--seeds` folder, which trains every seed to the limits of its command).
pub fn with_limits_of(mut config: Config, limits: &Config) -> Config {
    config.run.max_steps = limits.run.max_steps;
    config.run.max_episodes = limits.run.max_episodes;
    config
}

/// The outcome of the seed in `dir` resumed by `resume`; a seed that had trained to the end
/// (its resume point says so) is not trained again: its outcome is read from the resume file.
pub fn resumed_outcome(
    dir: &Path,
    resume: impl FnOnce() -> Result<RunFiles>,
) -> Result<TrainingOutcome> {
    match resume() {
        Ok(run) => Ok(run.outcome),
        Err(Error::NothingToDo(_)) => {
            let (_, state) = crate::run::resume::load(&dir.join(RESUME_FILE))?;
            Ok(TrainingOutcome {
                scoreboard: Scoreboard::restored(&state.config, state.board),
                steps: state.steps,
                interrupted: false,
            })
        }
        Err(e) => Err(e),
    }
}

/// The seconds a resumed run has trained in all: the clock of its last episode, else
/// `elapsed` (the seconds of this command).
pub fn resumed_wall_seconds(outcome: &TrainingOutcome, elapsed: f64) -> f64 {
    outcome
        .scoreboard
        .records
        .last()
        .map_or(elapsed, |r| r.wall_seconds)
}
