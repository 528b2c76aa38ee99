//! The resume file: everything a run needs to continue exactly where it stopped.
//!
//! `resume.safetensors` holds the weights (under their checkpoint names), the optimisers'
//! moment estimates (`optimizer.K.first_moment.I` and `optimizer.K.second_moment.I`, f64),
//! and one more tensor, `resume_state`, the UTF-8 bytes of a JSON [`ResumeState`]: config,
//! counters, records so far, generator states, optimiser step counts and rates, normaliser
//! statistics, environment states and the replay deque. One file, written atomically, so a run killed at any moment leaves either the
//! previous resume point or the new one, never a mixture.

use crate::config::Config;
use crate::error::{Error, Result};
use crate::policy::ActorCritic;
use crate::run::checkpoint;
use crate::run::drive::{ResumeState, RESUME_FORMAT_VERSION};
use crate::text::{clip, quote};
use candle_core::{DType, Device, Tensor};
use std::collections::HashMap;
use std::path::Path;

/// File name of the resume file inside a run folder.
pub const RESUME_FILE: &str = "resume.safetensors";
/// Name of the tensor holding the JSON state.
const STATE_TENSOR: &str = "resume_state";

/// The name of the tensor of optimiser `k`'s `which` moments (`first` or `second`) of its
/// variable `i`.
fn moment_tensor(k: usize, which: &str, i: usize) -> String {
    format!("optimizer.{k}.{which}_moment.{i}")
}

/// Writes `model`'s weights and `state` to `path` atomically. The optimisers' moment
/// estimates (two numbers per weight and optimiser: most of the state of a large network)
/// are stored as f64 tensors beside the weights, not in the JSON.
pub fn save(path: &Path, model: &impl ActorCritic, state: &ResumeState) -> Result<()> {
    let mut tensors: HashMap<String, Tensor> = model
        .named_vars()
        .into_iter()
        .map(|(name, var)| (name, var.as_tensor().clone()))
        .collect();
    let mut state = state.clone();
    for (k, optimizer) in state.optimizers.iter_mut().enumerate() {
        let moments = [
            ("first", std::mem::take(&mut optimizer.first_moments)),
            ("second", std::mem::take(&mut optimizer.second_moments)),
        ];
        for (which, vectors) in moments {
            for (i, m) in vectors.into_iter().enumerate() {
                let len = m.len();
                let tensor = Tensor::from_vec(m, len, &Device::Cpu)?;
                tensors.insert(moment_tensor(k, which, i), tensor);
            }
        }
    }
    let json = serde_json::to_vec(&state).expect("a resume state serialises");
    let len = json.len();
    tensors.insert(
        STATE_TENSOR.into(),
        Tensor::from_vec(json, len, &Device::Cpu)?,
    );
    super::tensor_file::write(path, &tensors, state.run_id.as_deref())
}

/// A fresh run id: 16 hex digits from the operating system's randomness (through the
/// standard library's hash keys, which it seeds from there; no run's numbers depend on it).
pub fn new_run_id() -> String {
    use std::hash::{BuildHasher, Hasher};
    let mut hasher = std::collections::hash_map::RandomState::new().build_hasher();
    hasher.write_u128(
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos()),
    );
    format!("{:016x}", hasher.finish())
}

/// The run-length keys a resume may change (through the command line); every other key of a
/// run's config stays what the run started with.
const LIMIT_KEYS: [&str; 2] = ["max_steps", "max_episodes"];

/// Refuses a resume point that does not belong to the run folder `dir`: one whose run id
/// differs from the folder's `checkpoint.json` (a resume file copied from another run), or
/// whose config differs from the folder's `config.toml` in a key other than the limits (the
/// file edited since, or the resume file copied), or in a limit that `resumed` (the config
/// the resume runs with) leaves as the run had it: an edited limit is not silently undone.
pub fn check_belongs(dir: &Path, state: &ResumeState, resumed: &Config) -> Result<()> {
    let resume_path = dir.join(RESUME_FILE);
    let metadata_path = dir.join(checkpoint::METADATA_FILE);
    let metadata = std::fs::read(&metadata_path)
        .ok()
        .and_then(|text| serde_json::from_slice::<serde_json::Value>(&text).ok());
    let folder_run_id = metadata
        .as_ref()
        .and_then(|json| json.get("run_id")?.as_str().map(String::from));
    if let Some(progress) = metadata.as_ref().and_then(|json| json.get("progress")) {
        check_progress(&resume_path, state, progress)?;
    }
    if let (Some(saved), Some(folder)) = (&state.run_id, &folder_run_id) {
        if saved != folder {
            return Err(Error::bad_file(
                &resume_path,
                format!(
                    "belongs to run {saved}, but this folder's checkpoint.json is of run {folder} (copied from another folder?); resume a folder with its own resume file"
                ),
            ));
        }
    }
    let config_path = dir.join("config.toml");
    let Ok(text) = std::fs::read_to_string(&config_path) else {
        // No config.toml: the resume rewrites it.
        return Ok(());
    };
    // Read as a config, so that a key added since the file was written takes its default,
    // as it did when the resume file was read; then both are compared key by key.
    let written = Config::from_stored_toml(&text, state.config.game_kind()).map_err(|e| {
        Error::bad_file(
            &config_path,
            format!("not a valid config: {}", clip(&e, 200)),
        )
    })?;
    let table = |config: &Config| -> toml::Table {
        toml::from_str(&config.to_toml()).expect("a config reads back")
    };
    let (written, saved) = (table(&written), table(&state.config));
    let mut keys: Vec<&String> = written.keys().chain(saved.keys()).collect();
    keys.sort();
    keys.dedup();
    let differing: Vec<String> = keys
        .into_iter()
        .filter(|k| !LIMIT_KEYS.contains(&k.as_str()) && written.get(*k) != saved.get(*k))
        .map(|k| {
            let show =
                |v: Option<&toml::Value>| v.map_or("(none)".into(), |v| quote(&v.to_string()));
            format!(
                "{k}: {} in the run, {} in the file",
                show(saved.get(k)),
                show(written.get(k))
            )
        })
        .collect();
    let resumed = table(resumed);
    let edited_limit = LIMIT_KEYS.iter().find(|k| {
        let key = k.to_string();
        written.get(&key) != resumed.get(&key) && resumed.get(&key) == saved.get(&key)
    });
    if let Some(key) = edited_limit {
        let show = |v: Option<&toml::Value>| v.map_or("(none)".into(), |v| quote(&v.to_string()));
        let option = match *key {
            "max_steps" => "--max-steps",
            _ => "--episodes",
        };
        return Err(Error::bad_file(
            &config_path,
            format!(
                "{key} is {} in the file but {} in the run; a resume keeps the run's limits unless told: give `{option} {}` to use the file's, or restore the file",
                show(written.get(*key)),
                show(saved.get(*key)),
                show(written.get(*key)),
            ),
        ));
    }
    if let Some(first) = differing.first() {
        let more = match differing.len() {
            1 => String::new(),
            n => format!(" and {} more", n - 1),
        };
        return Err(Error::bad_file(
            &config_path,
            format!(
                "differs from the run's own config ({first}{more}); a resumed run keeps the settings it started with: restore the file, or train a new run from it with `--config`; the limits change with `a2c resume --max-steps` or `--episodes`"
            ),
        ));
    }
    Ok(())
}

/// Refuses a resume point that counts more than the folder's checkpoint, `progress` (its
/// `checkpoint.json`'s, written just before the resume file, so at the same step or, where a
/// process was killed between the two, one checkpoint ahead), or fewer episodes at the same
/// step.
fn check_progress(path: &Path, state: &ResumeState, progress: &serde_json::Value) -> Result<()> {
    let (Some(steps), Some(episodes)) = (
        progress.get("steps").and_then(|v| v.as_u64()),
        progress.get("episodes").and_then(|v| v.as_u64()),
    ) else {
        return Ok(());
    };
    let saved = state.board.records.len() as u64;
    let behind = state.steps < steps && saved <= episodes;
    if behind || (state.steps == steps && saved == episodes) {
        return Ok(());
    }
    Err(Error::bad_file(
        path,
        format!(
            "counts {} steps and {saved} episodes, but the folder's checkpoint.json counts {steps} steps and {episodes} episodes (edited, or copied from another run?); a resume file belongs to the checkpoint written with it",
            state.steps
        ),
    ))
}

/// Reads a resume file: the saved weights by name, and the state.
pub fn load(path: &Path) -> Result<(HashMap<String, Tensor>, ResumeState)> {
    parse(&read(path)?, path)
}

/// The bytes of the resume file at `path`.
pub fn read(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(|e| {
        let why = match e.kind() {
            std::io::ErrorKind::NotFound => no_resume_file(path.parent().unwrap_or(Path::new("."))),
            _ => format!("cannot read the resume file: {e}"),
        };
        Error::bad_file(path, why)
    })
}

/// Why the run folder `dir` has no resume file, as far as its files tell, and what to do.
fn no_resume_file(dir: &Path) -> String {
    // The learner's name, as the folder's `config.toml` gives it.
    let algorithm = std::fs::read_to_string(dir.join("config.toml"))
        .ok()
        .and_then(|text| text.parse::<toml::Table>().ok())
        .map(|table| {
            table
                .get("algorithm")
                .and_then(|a| a.as_str())
                .map(str::to_string)
        });
    let has_checkpoint = dir.join(checkpoint::METADATA_FILE).is_file();
    match algorithm {
        Some(Some(algorithm)) if algorithm == "a3c" => {
            "there is no resume file: A3C runs keep none (their workers are not reproducible); start a new run".into()
        }
        Some(_) if !has_checkpoint => {
            "there is no resume file: the run stopped before its first checkpoint was written (a full disk, or a kill), so there is nothing to resume; train it again with --overwrite".into()
        }
        Some(_) => "there is no resume file, though the run has a checkpoint (the file was removed?); its weights can be evaluated, but training cannot continue from them".into(),
        None => "there is no resume file, nor a readable config.toml: is this a run folder written by `a2c train`?".into(),
    }
}

/// The weights and the state in `bytes`, a resume file's (read from `path`).
pub fn parse(bytes: &[u8], path: &Path) -> Result<(HashMap<String, Tensor>, ResumeState)> {
    let mut tensors = candle_core::safetensors::load_buffer(bytes, &Device::Cpu)
        .map_err(|e| Error::bad_file(path, format!("not a valid resume file: {e}")))?;
    let json = tensors
        .remove(STATE_TENSOR)
        .ok_or_else(|| Error::bad_file(path, "holds no resume state"))?;
    if json.dtype() != DType::U8 {
        return Err(Error::bad_file(
            path,
            "the resume state is not stored as bytes",
        ));
    }
    let json: Vec<u8> = json.flatten_all()?.to_vec1()?;
    let does_not_parse = |e: serde_json::Error| {
        Error::bad_file(path, format!("the resume state does not parse: {e}"))
    };
    let mut value: serde_json::Value = serde_json::from_slice(&json).map_err(does_not_parse)?;
    if let Some(config) = value.get_mut("config").filter(|c| c.get("game").is_none()) {
        // Written before configs named their game: the run's checkpoint, written before its
        // resume file, says which game it is.
        let dir = path.parent().unwrap_or(Path::new("."));
        let game = checkpoint::format(dir)
            .and_then(|format| checkpoint::game_of_format(&format))
            .ok_or_else(|| {
                Error::bad_file(
                    path,
                    "the resume state's config names no game, and no checkpoint of the run \
                     says which it is",
                )
            })?;
        Config::upgrade_stored_json(config, game);
    }
    let mut state: ResumeState = serde_json::from_value(value).map_err(does_not_parse)?;
    // The moments stored as tensors (files of earlier builds hold them in the JSON).
    for (k, optimizer) in state.optimizers.iter_mut().enumerate() {
        for (which, moments) in [
            ("first", &mut optimizer.first_moments),
            ("second", &mut optimizer.second_moments),
        ] {
            for i in 0.. {
                let Some(tensor) = tensors.remove(&moment_tensor(k, which, i)) else {
                    break;
                };
                if tensor.dtype() != DType::F64 || tensor.rank() != 1 {
                    return Err(Error::bad_file(
                        path,
                        format!(
                            "tensor `{}` is not a vector of f64",
                            moment_tensor(k, which, i)
                        ),
                    ));
                }
                moments.push(tensor.to_vec1()?);
            }
        }
    }
    if state.format_version != RESUME_FORMAT_VERSION {
        return Err(Error::bad_file(
            path,
            format!(
                "resume format version {} is not supported (this build reads {RESUME_FORMAT_VERSION})",
                state.format_version
            ),
        ));
    }
    state.check().map_err(|e| {
        Error::bad_file(
            path,
            format!("holds a value no run writes: {}", clip(&e, 300)),
        )
    })?;
    Ok((tensors, state))
}

/// Copies the saved weights into `model`, checking names, shapes and values.
pub fn restore_weights(
    model: &mut impl ActorCritic,
    mut tensors: HashMap<String, Tensor>,
    path: &Path,
) -> Result<()> {
    for (name, var) in model.named_vars() {
        let tensor = tensors
            .remove(&name)
            .ok_or_else(|| Error::bad_file(path, format!("tensor `{name}` is missing")))?;
        if tensor.dims() != var.dims() {
            return Err(Error::bad_file(
                path,
                format!(
                    "tensor `{name}` has shape {:?}, the config's network needs {:?}",
                    tensor.dims(),
                    var.dims()
                ),
            ));
        }
        let tensor = tensor.to_dtype(var.dtype())?;
        let finite = tensor
            .to_dtype(DType::F64)?
            .flatten_all()?
            .to_vec1::<f64>()?
            .iter()
            .all(|v| v.is_finite());
        if !finite {
            return Err(Error::bad_file(
                path,
                format!("tensor `{name}` is not finite"),
            ));
        }
        var.set(&tensor)?;
    }
    if let Some(extra) = tensors.keys().next() {
        return Err(Error::bad_file(
            path,
            format!("unexpected tensor `{extra}`"),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::policy::MlpActorCritic;
    use crate::run::drive::A2cRun;

    /// A resume state of a short a2c run, with its model.
    fn saved_run() -> (MlpActorCritic, ResumeState) {
        let config = Config::preset("a2c")
            .unwrap()
            .apply_override("max_steps=256")
            .unwrap();
        let spec = crate::env::EnvSpec::pendulum_from(&config).unwrap();
        let model = crate::run::pendulum::new_model(&spec.make(), &config).unwrap();
        let mut last = None;
        let mut saver = |snapshot: &crate::run::drive::Snapshot<'_, MlpActorCritic>| {
            if let Some(state) = &snapshot.resume {
                last = Some((snapshot.model.deep_copy()?, state.clone()));
            }
            Ok(())
        };
        let run = A2cRun::new(|| spec.make(), model, &config);
        run.run(&mut |_| Ok(()), &mut saver).unwrap();
        last.unwrap()
    }

    #[test]
    fn optimizer_moments_are_tensors_beside_the_weights_and_come_back_exactly() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(RESUME_FILE);
        let (model, state) = saved_run();
        assert!(state.optimizers[0]
            .first_moments
            .iter()
            .any(|m| m.iter().any(|x| *x != 0.0)));
        save(&path, &model, &state).unwrap();
        let (tensors, loaded) = load(&path).unwrap();
        assert_eq!(loaded, state);
        // The JSON holds no moment; the weights are all that is left of the tensors.
        let raw = candle_core::safetensors::load(&path, &Device::Cpu).unwrap();
        let json: Vec<u8> = raw[STATE_TENSOR].to_vec1().unwrap();
        let json: serde_json::Value = serde_json::from_slice(&json).unwrap();
        assert_eq!(
            json["optimizers"][0]["first_moments"],
            serde_json::json!([])
        );
        assert!(raw.contains_key("optimizer.1.second_moment.0"));
        assert_eq!(tensors.len(), model.named_vars().len());
    }

    #[test]
    fn a_resume_file_with_the_moments_in_its_json_still_loads() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(RESUME_FILE);
        let (model, state) = saved_run();
        let json = serde_json::to_vec(&state).unwrap();
        let mut tensors: HashMap<String, Tensor> = model
            .named_vars()
            .into_iter()
            .map(|(name, var)| (name, var.as_tensor().clone()))
            .collect();
        let len = json.len();
        tensors.insert(
            STATE_TENSOR.into(),
            Tensor::from_vec(json, len, &Device::Cpu).unwrap(),
        );
        candle_core::safetensors::save(&tensors, &path).unwrap();
        assert_eq!(load(&path).unwrap().1, state);
    }
}
