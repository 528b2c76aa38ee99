//! Checkpoints: the weights as safetensors plus a small JSON metadata file.
//!
//! The metadata says what the weights are for (format version, environment and its settings,
//! observation and action sizes, the full config) and how far training got. Loading checks
//! every part of it against the weights and fails with a message naming the file and the
//! mismatch.

use crate::config::Config;
use crate::env::{Pendulum, PendulumSettings, TimeLimit};
use crate::error::{Error, Result};
use crate::nn::RunningMeanStd;
use crate::policy::{ActorCritic, MlpActorCritic};
use crate::run::files::{write_atomic, write_atomic_with};
use crate::run::model_shape;
use candle_core::{DType, Device, Tensor};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// The `format` field every metadata file carries.
pub const FORMAT: &str = "a2c-checkpoint";
/// The metadata version this build writes and reads.
pub const FORMAT_VERSION: u32 = 1;
/// File name of the weights inside a run folder.
pub const WEIGHTS_FILE: &str = "checkpoint.safetensors";
/// File name of the metadata inside a run folder.
pub const METADATA_FILE: &str = "checkpoint.json";

/// The environment a checkpoint was trained on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum EnvSpec {
    /// Pendulum with the given physics and time limit.
    Pendulum {
        /// Physical settings.
        settings: PendulumSettings,
        /// Steps after which an episode is truncated.
        max_episode_steps: usize,
    },
}

impl EnvSpec {
    /// The Pendulum of a config.
    pub fn pendulum_from(config: &Config) -> Self {
        EnvSpec::Pendulum {
            settings: PendulumSettings {
                g: config.pendulum_g,
                version: config.pendulum_version,
            },
            max_episode_steps: config.max_episode_steps,
        }
    }

    /// A new environment as described.
    pub fn make(&self) -> TimeLimit<Pendulum> {
        match self {
            EnvSpec::Pendulum {
                settings,
                max_episode_steps,
            } => TimeLimit::new(Pendulum::new(*settings), *max_episode_steps),
        }
    }
}

/// How far training had come when the checkpoint was written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Progress {
    /// Episodes completed.
    pub episodes: usize,
    /// Environment steps taken.
    pub steps: u64,
    /// The episode at which the solve criterion was met, if it was.
    pub solved_at_episode: Option<usize>,
    /// The rolling mean score after the last episode.
    pub last_rolling_mean: Option<f64>,
}

impl Progress {
    /// The progress recorded on `board` after `steps` steps.
    pub fn of(board: &crate::run::Scoreboard, steps: u64) -> Self {
        Self {
            episodes: board.records.len(),
            steps,
            solved_at_episode: board.solved_at_episode,
            last_rolling_mean: board.records.last().map(|r| r.rolling_mean),
        }
    }
}

/// The metadata file of a checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Metadata {
    /// Always [`FORMAT`].
    pub format: String,
    /// The metadata version, [`FORMAT_VERSION`].
    pub format_version: u32,
    /// The version of this crate that wrote it.
    pub a2c_version: String,
    /// The environment id, e.g. `Pendulum-v1`.
    pub env_id: String,
    /// The environment and its settings.
    pub env: EnvSpec,
    /// Length of an observation.
    pub observation_size: usize,
    /// Number of action coordinates.
    pub action_size: usize,
    /// Bound of every action coordinate.
    pub action_bound: f64,
    /// The weights file, relative to the metadata file.
    pub weights_file: String,
    /// The full config of the run.
    pub config: Config,
    /// Training progress.
    pub progress: Progress,
}

/// A loaded checkpoint.
#[derive(Debug)]
pub struct Checkpoint {
    /// The trained actor-critic.
    pub model: MlpActorCritic,
    /// Its metadata.
    pub metadata: Metadata,
    /// The metadata file it was read from.
    pub path: PathBuf,
}

/// Writes the weights of `model` and then `metadata` into `dir`, each atomically.
pub fn save(dir: &Path, model: &MlpActorCritic, metadata: &Metadata) -> Result<()> {
    save_weights(&dir.join(&metadata.weights_file), model)?;
    let json = serde_json::to_string_pretty(metadata).expect("metadata always serialises");
    write_atomic(&dir.join(METADATA_FILE), json.as_bytes())
}

/// Writes the weights of `model` (and its observation statistics, if it normalises) to the
/// safetensors file `path`, atomically.
pub fn save_weights(path: &Path, model: &impl ActorCritic) -> Result<()> {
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
    write_atomic_with(path, |tmp| {
        candle_core::safetensors::save(&tensors, tmp).map_err(std::io::Error::other)
    })
}

/// Names of the observation statistics in the weights file.
const NORM_MEAN: &str = "observation_normalizer.mean";
const NORM_VAR: &str = "observation_normalizer.var";
const NORM_COUNT: &str = "observation_normalizer.count";

/// The metadata file that `path` designates: a run folder, a metadata file, or a weights file
/// (whose metadata is `checkpoint.json` beside it).
pub fn metadata_path(path: &Path) -> PathBuf {
    if path.is_dir() {
        path.join(METADATA_FILE)
    } else if path.extension().is_some_and(|e| e == "safetensors") {
        path.with_file_name(METADATA_FILE)
    } else {
        path.to_path_buf()
    }
}

/// Loads the checkpoint that `path` designates (see [`metadata_path`]), checking it whole.
pub fn load(path: &Path) -> Result<Checkpoint> {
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
    if crate::run::trade::is_trade_metadata(&text) {
        return Err(Error::bad_file(
            &meta_path,
            "this is a trading agent's checkpoint; `a2c backtest` plays it",
        ));
    }
    let metadata: Metadata = serde_json::from_slice(&text).map_err(|e| {
        Error::bad_file(
            &meta_path,
            format!("not a valid checkpoint metadata file: {e}"),
        )
    })?;
    check_metadata(&metadata, &meta_path)?;
    let weights_path = meta_path.with_file_name(&metadata.weights_file);
    let model = load_weights(&weights_path, &metadata)?;
    Ok(Checkpoint {
        model,
        metadata,
        path: meta_path,
    })
}

fn check_metadata(meta: &Metadata, path: &Path) -> Result<()> {
    let bad = |message: String| Err(Error::bad_file(path, message));
    if meta.format != FORMAT {
        return bad(format!("format is `{}`, expected `{FORMAT}`", meta.format));
    }
    if meta.format_version != FORMAT_VERSION {
        return bad(format!(
            "format version {} is not supported by this build (it reads version {FORMAT_VERSION})",
            meta.format_version
        ));
    }
    let env = meta.env.make();
    use crate::env::Env;
    if meta.env_id != env.id() {
        return bad(format!(
            "env_id `{}` does not match the environment settings (which describe `{}`)",
            meta.env_id,
            env.id()
        ));
    }
    let (obs, act) = (env.observation_space().dim(), env.action_space().dim());
    if (meta.observation_size, meta.action_size) != (obs, act) {
        return bad(format!(
            "observation/action sizes {}/{} do not match {} ({obs}/{act})",
            meta.observation_size, meta.action_size, meta.env_id
        ));
    }
    let bound = env.action_space().high[0];
    if meta.action_bound != bound {
        return bad(format!(
            "action_bound {} does not match {} ({bound})",
            meta.action_bound, meta.env_id
        ));
    }
    if meta.env != EnvSpec::pendulum_from(&meta.config) {
        return bad(format!(
            "the environment settings {:?} do not match those of the config (`pendulum_g`, \
             `pendulum_version`, `max_episode_steps`)",
            meta.env
        ));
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

fn load_weights(path: &Path, meta: &Metadata) -> Result<MlpActorCritic> {
    let bytes = std::fs::read(path)
        .map_err(|e| Error::bad_file(path, format!("cannot read the weights: {e}")))?;
    let mut tensors = candle_core::safetensors::load_buffer(&bytes, &Device::Cpu)
        .map_err(|e| Error::bad_file(path, format!("not a valid safetensors file: {e}")))?;
    let shape = model_shape(
        meta.observation_size,
        meta.action_size,
        meta.action_bound,
        &meta.config,
    );
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut model = MlpActorCritic::new(shape, &mut rng, DType::F32, &Device::Cpu)?;
    take_weights(&model, &mut tensors, path)?;
    if meta.config.normalize_observations {
        model.observation_clip = meta.config.observation_clip;
        model.observation_normalizer = Some(load_normalizer(&mut tensors, path, meta)?);
    }
    no_other_tensors(&tensors, path)?;
    Ok(model)
}

/// Reads the safetensors file `path` into `model`'s variables, checking that it holds exactly
/// them, with their shapes and finite values.
pub fn load_weights_into(path: &Path, model: &impl ActorCritic) -> Result<()> {
    let bytes = std::fs::read(path)
        .map_err(|e| Error::bad_file(path, format!("cannot read the weights: {e}")))?;
    let mut tensors = candle_core::safetensors::load_buffer(&bytes, &Device::Cpu)
        .map_err(|e| Error::bad_file(path, format!("not a valid safetensors file: {e}")))?;
    take_weights(model, &mut tensors, path)?;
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
    meta: &Metadata,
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
    let mean = take(NORM_MEAN, meta.observation_size)?;
    let var = take(NORM_VAR, meta.observation_size)?;
    let count = take(NORM_COUNT, 1)?[0];
    if var.iter().any(|v| *v < 0.0) || count <= 0.0 {
        return Err(Error::bad_file(
            path,
            "observation statistics hold a negative variance or count",
        ));
    }
    Ok(RunningMeanStd { mean, var, count })
}
