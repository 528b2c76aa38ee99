//! Checkpoints: the weights as safetensors plus a JSON metadata file, the same for every game.
//!
//! The metadata ([`Metadata`]) has one header, the same for every game (format and version,
//! the crate version, the weights file, the full config, how far training got), with a
//! game-specific part ([`GameDetails`]: the environment and sizes for Pendulum, the data and
//! stocks for trading) inlined between. Loading checks every part of it against the weights
//! and fails with a message naming the file and the mismatch.

use super::scoreboard::Scoreboard;
use super::tensor_file;
use crate::config::{Config, GameKind};
use crate::error::{Error, Result};
use crate::files::write_atomic;
use crate::nn::RunningMeanStd;
use crate::policy::ActorCritic;
use candle_core::{DType, Device, Tensor};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// The metadata version this build writes and reads.
pub const FORMAT_VERSION: u32 = 1;
/// File name of the weights inside a run folder.
pub const WEIGHTS_FILE: &str = "checkpoint.safetensors";
/// File name of the metadata inside a run folder.
pub const METADATA_FILE: &str = "checkpoint.json";

/// The two files of one checkpoint of a run folder.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CheckpointFiles {
    /// The weights (safetensors).
    pub weights: &'static str,
    /// The metadata (JSON).
    pub metadata: &'static str,
}

/// The latest checkpoint: the weights at the last checkpoint step (the end of a finished run).
pub const LATEST: CheckpointFiles = CheckpointFiles {
    weights: WEIGHTS_FILE,
    metadata: METADATA_FILE,
};

/// The best checkpoint: the weights that scored the highest mean return of the evaluations
/// during training (written only by runs that evaluate).
pub const BEST: CheckpointFiles = CheckpointFiles {
    weights: "best.safetensors",
    metadata: "best.json",
};

/// The `format` field of a Pendulum checkpoint's metadata.
pub const PENDULUM_FORMAT: &str = "a2c-checkpoint";
/// The `format` field of a trading checkpoint's metadata.
pub const TRADING_FORMAT: &str = "a2c-trade-checkpoint";
/// The `format` field of the metadata of an agent the Python package trained on a Gymnasium
/// environment (`python/`).
pub const GYMNASIUM_FORMAT: &str = "a2c-gymnasium-checkpoint";

/// Every game's format, and what to tell someone who gives such a file to a command of
/// another game.
const FORMATS: &[(&str, &str)] = &[
    (
        PENDULUM_FORMAT,
        "this is a Pendulum checkpoint; a backtest needs a run of `a2c train trade`",
    ),
    (
        TRADING_FORMAT,
        "this is a trading agent's checkpoint; `a2c backtest` plays it",
    ),
    (
        GYMNASIUM_FORMAT,
        "this agent was trained in Python on a Gymnasium environment; play it there \
         (`a2c.load(DIR)`, then `a2c.evaluate(model, env)`)",
    ),
];

/// The game-specific part of a checkpoint's metadata, and what it takes to rebuild the
/// network from it.
pub trait GameDetails: Serialize + DeserializeOwned + Clone + std::fmt::Debug {
    /// The actor-critic the game's checkpoints hold.
    type Model: ActorCritic;
    /// The `format` field of the game's metadata files (`PENDULUM_FORMAT`, `TRADING_FORMAT`,
    /// `GYMNASIUM_FORMAT`).
    const FORMAT: &'static str;
    /// The game whose configs the checkpoints hold.
    const GAME: GameKind;

    /// Checks the details against each other and against `config`; the message names the
    /// field that is wrong.
    fn check(&self, config: &Config) -> std::result::Result<(), String>;

    /// A network of the shape the details and `config` describe, for the saved weights (with
    /// observation statistics to fill in if `config` normalises).
    fn empty_model(&self, config: &Config) -> Result<Self::Model>;
}

/// How far training had come when the checkpoint was written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainingProgress {
    /// Episodes completed.
    pub episodes: usize,
    /// Environment steps taken.
    pub steps: u64,
    /// The episode at which the solve criterion was met, if it was.
    pub solved_at_episode: Option<usize>,
    /// The rolling mean score after the last episode.
    pub last_rolling_mean: Option<f64>,
}

impl TrainingProgress {
    /// The progress recorded on `board` after `steps` steps.
    pub fn of(board: &Scoreboard, steps: u64) -> Self {
        Self {
            episodes: board.records.len(),
            steps,
            solved_at_episode: board.solved_at_episode,
            last_rolling_mean: board.records.last().map(|r| r.rolling_mean),
        }
    }
}

/// The metadata file of a checkpoint: one header for every game, with the game's own part
/// `D` inlined (its fields appear between `a2c_version` and `weights_file`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Metadata<D> {
    /// The game's [`GameDetails::FORMAT`].
    pub format: String,
    /// The metadata version, [`FORMAT_VERSION`].
    pub format_version: u32,
    /// The version of this crate that wrote it.
    pub a2c_version: String,
    /// The game-specific part.
    #[serde(flatten)]
    pub details: D,
    /// The weights file, a name beside the metadata file.
    pub weights_file: String,
    /// The full config of the run.
    pub config: Config,
    /// Training progress.
    pub progress: TrainingProgress,
    /// The id of the run (also in its resume file); none in files from before it was kept.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run_id: Option<String>,
}

impl<D: GameDetails> Metadata<D> {
    /// The metadata of a run of `config` with `details`, `progress` into training.
    pub fn new(details: D, config: &Config, progress: TrainingProgress) -> Self {
        Self {
            format: D::FORMAT.into(),
            format_version: FORMAT_VERSION,
            a2c_version: env!("CARGO_PKG_VERSION").into(),
            details,
            weights_file: WEIGHTS_FILE.into(),
            config: config.clone(),
            progress,
            run_id: None,
        }
    }
}

/// A loaded checkpoint.
#[derive(Debug)]
pub struct Checkpoint<D: GameDetails> {
    /// The trained actor-critic.
    pub model: D::Model,
    /// Its metadata.
    pub metadata: Metadata<D>,
    /// The metadata file it was read from.
    pub path: PathBuf,
}

/// Writes the weights of `model` and then `metadata` into `dir` as the checkpoint `files`,
/// each atomically.
pub fn save<D: GameDetails>(
    dir: &Path,
    files: CheckpointFiles,
    model: &D::Model,
    metadata: &Metadata<D>,
) -> Result<()> {
    let metadata = Metadata {
        weights_file: files.weights.into(),
        ..metadata.clone()
    };
    save_weights(&dir.join(files.weights), model, metadata.run_id.as_deref())?;
    let json = serde_json::to_string_pretty(&metadata).expect("metadata always serialises");
    write_atomic(&dir.join(files.metadata), json.as_bytes())
}

/// Writes the weights of `model` (and its observation statistics, if it normalises) to the
/// safetensors file `path`, atomically, with the id of its run (see [`tensor_file`]).
pub fn save_weights(path: &Path, model: &impl ActorCritic, run_id: Option<&str>) -> Result<()> {
    let mut tensors: HashMap<String, Tensor> = model
        .named_vars()
        .into_iter()
        .map(|(name, var)| (name, var.as_tensor().clone()))
        .collect();
    if let Some(stats) = model.observation_normalizer() {
        let device = &Device::Cpu;
        tensors.insert(
            NORM_MEAN.into(),
            Tensor::new(stats.mean.as_slice(), device)?,
        );
        tensors.insert(NORM_VAR.into(), Tensor::new(stats.var.as_slice(), device)?);
        tensors.insert(NORM_COUNT.into(), Tensor::new(&[stats.count], device)?);
    }
    tensor_file::write(path, &tensors, run_id)
}

/// Names of the observation statistics in the weights file.
const NORM_MEAN: &str = "observation_normalizer.mean";
const NORM_VAR: &str = "observation_normalizer.var";
const NORM_COUNT: &str = "observation_normalizer.count";

/// The metadata file that `path` designates: a run folder (its latest checkpoint), a metadata
/// file, or a weights file (whose metadata is `best.json` beside `best.safetensors`, and
/// `checkpoint.json` beside any other).
pub fn metadata_path(path: &Path) -> PathBuf {
    if path.is_dir() {
        path.join(METADATA_FILE)
    } else if path.file_name().is_some_and(|n| n == BEST.weights) {
        path.with_file_name(BEST.metadata)
    } else if path.extension().is_some_and(|e| e == "safetensors") {
        path.with_file_name(METADATA_FILE)
    } else {
        path.to_path_buf()
    }
}

/// The metadata file of the checkpoint a user chose: the one `path` designates (see
/// [`metadata_path`]), or with `best` the best-evaluated checkpoint of the run folder `path`.
pub fn chosen(path: &Path, best: bool) -> Result<PathBuf> {
    if !best {
        return Ok(metadata_path(path));
    }
    if !path.is_dir() {
        return Err(Error::Argument(format!(
            "{}: --best takes a run folder",
            path.display()
        )));
    }
    let best = path.join(BEST.metadata);
    if !best.exists() {
        return Err(Error::bad_file(
            &best,
            "does not exist: runs keep their best-evaluated weights when they evaluate during \
             training (eval_every_steps > 0), since this version",
        ));
    }
    Ok(best)
}

/// Whether `path` (see [`metadata_path`]) holds metadata whose `format` is `format`.
pub fn has_format(path: &Path, format: &str) -> bool {
    let value = std::fs::read(metadata_path(path))
        .ok()
        .and_then(|bytes| serde_json::from_slice::<serde_json::Value>(&bytes).ok());
    value.is_some_and(|v| format_of(&v) == Some(format))
}

/// The `format` field of the JSON object `value`, if there is one.
fn format_of(value: &serde_json::Value) -> Option<&str> {
    value.get("format")?.as_str()
}

/// The `format` field of the checkpoint metadata that `path` designates (see
/// [`metadata_path`]), or `None` where it cannot be read; [`load`] says why.
pub fn format(path: &Path) -> Option<String> {
    let text = std::fs::read(metadata_path(path)).ok()?;
    let value: serde_json::Value = serde_json::from_slice(&text).ok()?;
    format_of(&value).map(str::to_string)
}

/// The game of the checkpoints of `format`, if it is a format of this program.
pub fn game_of_format(format: &str) -> Option<GameKind> {
    match format {
        PENDULUM_FORMAT | GYMNASIUM_FORMAT => Some(GameKind::Control),
        TRADING_FORMAT => Some(GameKind::Trading),
        _ => None,
    }
}

/// Loads the checkpoint that `path` designates (see [`metadata_path`]), checking it whole.
pub fn load<D: GameDetails>(path: &Path) -> Result<Checkpoint<D>> {
    let meta_path = metadata_path(path);
    let text = std::fs::read(&meta_path).map_err(|e| {
        let hint = if path.is_dir() {
            " (is this a run folder written by `a2c train`?)"
        } else {
            ""
        };
        Error::bad_file(
            &meta_path,
            format!("cannot read checkpoint metadata: {e}{hint}"),
        )
    })?;
    let invalid = |e: String| {
        Error::bad_file(
            &meta_path,
            format!("not a valid checkpoint metadata file: {e}"),
        )
    };
    let value: serde_json::Value =
        serde_json::from_slice(&text).map_err(|e| invalid(e.to_string()))?;
    let format = format_of(&value);
    let other_game = FORMATS
        .iter()
        .find(|(f, _)| format == Some(*f) && *f != D::FORMAT);
    if let Some((_, hint)) = other_game {
        return Err(Error::bad_file(&meta_path, *hint));
    }
    let metadata = parse_metadata::<D>(&text, &value).map_err(invalid)?;
    check_metadata(&metadata, &meta_path)?;
    let mut model = metadata.details.empty_model(&metadata.config)?;
    load_weights_into(
        &meta_path.with_file_name(&metadata.weights_file),
        &mut model,
        metadata.run_id.as_deref(),
    )?;
    Ok(Checkpoint {
        model,
        metadata,
        path: meta_path,
    })
}

/// The metadata in `text` (whose JSON is `value`), refusing fields it does not have (serde's
/// `deny_unknown_fields` does not work through the inlined game part, so the keys are
/// compared here).
fn parse_metadata<D: GameDetails>(
    text: &[u8],
    value: &serde_json::Value,
) -> std::result::Result<Metadata<D>, String> {
    let legacy = value
        .get("config")
        .and_then(|config| config.get("game"))
        .is_none();
    let metadata: Metadata<D> = match legacy {
        // Parsed from the text, not from `value`, so that a message names the line and column.
        false => serde_json::from_slice(text).map_err(|e| e.to_string())?,
        // Written before configs named their game: read as one written now.
        true => {
            let mut value = value.clone();
            if let Some(config) = value.get_mut("config") {
                Config::upgrade_stored_json(config, D::GAME);
            }
            serde_json::from_value(value).map_err(|e| e.to_string())?
        }
    };
    let known = serde_json::to_value(&metadata).expect("metadata always serialises");
    if let (Some(given), Some(known)) = (value.as_object(), known.as_object()) {
        if let Some(extra) = given.keys().find(|k| !known.contains_key(*k)) {
            let expected: Vec<String> = known.keys().map(|k| format!("`{k}`")).collect();
            return Err(format!(
                "unknown field `{extra}`, expected one of {}",
                expected.join(", ")
            ));
        }
    }
    Ok(metadata)
}

fn check_metadata<D: GameDetails>(meta: &Metadata<D>, path: &Path) -> Result<()> {
    let bad = |message: String| Err(Error::bad_file(path, message));
    if meta.format != D::FORMAT {
        return bad(format!(
            "format is `{}`, expected `{}`",
            meta.format,
            D::FORMAT
        ));
    }
    if meta.format_version != FORMAT_VERSION {
        return bad(format!(
            "format version {} is not supported by this build (it reads version {FORMAT_VERSION})",
            meta.format_version
        ));
    }
    let game = meta.config.game_kind();
    if game != D::GAME {
        return bad(format!(
            "its config is one of {} (game = \"{}\"); a `{}` checkpoint holds one of {}",
            game.name(),
            game.key_value(),
            D::FORMAT,
            D::GAME.name()
        ));
    }
    if let Err(message) = meta.details.check(&meta.config) {
        return bad(message);
    }
    if meta.weights_file.contains(['/', '\\']) {
        return bad(format!(
            "weights_file `{}` must be a file name beside the metadata",
            meta.weights_file
        ));
    }
    meta.config
        .validate(&format!("{}, field config", path.display()))
}

/// Reads the safetensors file `path` into `model`'s variables (and its observation
/// statistics, if it normalises), checking that it belongs to the run `run_id` and holds
/// exactly them, with their shapes and finite values.
pub fn load_weights_into(
    path: &Path,
    model: &mut impl ActorCritic,
    run_id: Option<&str>,
) -> Result<()> {
    let bytes = std::fs::read(path)
        .map_err(|e| Error::bad_file(path, format!("cannot read the weights: {e}")))?;
    tensor_file::check_run(path, &bytes, run_id)?;
    let mut tensors = candle_core::safetensors::load_buffer(&bytes, &Device::Cpu)
        .map_err(|e| Error::bad_file(path, format!("not a valid safetensors file: {e}")))?;
    take_weights(model, &mut tensors, path)?;
    let size = model.observation_size();
    if let Some(stats) = model.observation_normalizer_mut() {
        *stats = load_normalizer(&mut tensors, path, size)?;
    }
    no_other_tensors(&tensors, path)
}

fn no_other_tensors(tensors: &HashMap<String, Tensor>, path: &Path) -> Result<()> {
    match tensors.keys().next() {
        Some(extra) => Err(Error::bad_file(
            path,
            format!("unexpected tensor `{extra}`: this is not a weights file of this network"),
        )),
        None => Ok(()),
    }
}

/// Moves `model`'s variables out of `tensors` into the model, checking shapes and values.
fn take_weights(
    model: &impl ActorCritic,
    tensors: &mut HashMap<String, Tensor>,
    path: &Path,
) -> Result<()> {
    for (name, var) in model.named_vars() {
        let Some(tensor) = tensors.remove(&name) else {
            return Err(Error::bad_file(path, format!("tensor `{name}` is missing")));
        };
        if tensor.dims() != var.dims() {
            return Err(Error::bad_file(
                path,
                format!(
                    "tensor `{name}` has shape {:?}, but the metadata's network needs {:?}",
                    tensor.dims(),
                    var.dims()
                ),
            ));
        }
        let values: Vec<f32> = tensor.to_dtype(DType::F32)?.flatten_all()?.to_vec1()?;
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(Error::bad_file(
                path,
                format!(
                    "tensor `{name}` holds a non-finite value ({}) at index {i}",
                    values[i]
                ),
            ));
        }
        var.set(&tensor.to_dtype(DType::F32)?)?;
    }
    Ok(())
}

/// Takes the observation statistics out of `tensors`, checking their sizes and values.
fn load_normalizer(
    tensors: &mut HashMap<String, Tensor>,
    path: &Path,
    size: usize,
) -> Result<RunningMeanStd> {
    let mut take = |name: &str, len: usize| -> Result<Vec<f64>> {
        let Some(t) = tensors.remove(name) else {
            return Err(Error::bad_file(
                path,
                format!("tensor `{name}` is missing (the config normalises observations)"),
            ));
        };
        let values: Vec<f64> = t.to_dtype(DType::F64)?.flatten_all()?.to_vec1()?;
        if values.len() != len || values.iter().any(|v| !v.is_finite()) {
            return Err(Error::bad_file(
                path,
                format!("tensor `{name}` must hold {len} finite values"),
            ));
        }
        Ok(values)
    };
    let mean = take(NORM_MEAN, size)?;
    let var = take(NORM_VAR, size)?;
    let count = take(NORM_COUNT, 1)?[0];
    if var.iter().any(|v| *v < 0.0) || count <= 0.0 {
        return Err(Error::bad_file(
            path,
            "observation statistics hold a negative variance or count",
        ));
    }
    Ok(RunningMeanStd { mean, var, count })
}
