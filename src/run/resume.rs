//! The resume file: everything a run needs to continue exactly where it stopped.
//!
//! `resume.safetensors` holds the weights (under their checkpoint names) and one more tensor,
//! `resume_state`, the UTF-8 bytes of a JSON [`ResumeState`]: config, counters, records so
//! far, generator states, optimiser moments, normaliser statistics, environment states and the
//! replay deque. One file, written atomically, so a run killed at any moment leaves either the
//! previous resume point or the new one, never a mixture.

use crate::error::{Error, Result};
use crate::files::write_atomic_with;
use crate::policy::ActorCritic;
use crate::run::drive::{ResumeState, RESUME_FORMAT_VERSION};
use candle_core::{DType, Device, Tensor};
use std::collections::HashMap;
use std::path::Path;

/// File name of the resume file inside a run folder.
pub const RESUME_FILE: &str = "resume.safetensors";
/// Name of the tensor holding the JSON state.
const STATE_TENSOR: &str = "resume_state";

/// Writes `model`'s weights and `state` to `path` atomically.
pub fn save(path: &Path, model: &impl ActorCritic, state: &ResumeState) -> Result<()> {
    let json = serde_json::to_vec(state).expect("a resume state serialises");
    let mut tensors: HashMap<String, Tensor> = model
        .named_vars()
        .into_iter()
        .map(|(name, var)| (name, var.as_tensor().clone()))
        .collect();
    let len = json.len();
    tensors.insert(
        STATE_TENSOR.into(),
        Tensor::from_vec(json, len, &Device::Cpu)?,
    );
    write_atomic_with(path, |tmp| {
        candle_core::safetensors::save(&tensors, tmp).map_err(std::io::Error::other)?;
        std::fs::File::open(tmp)?.sync_all()
    })
}

/// Reads a resume file: the saved weights by name, and the state.
pub fn load(path: &Path) -> Result<(HashMap<String, Tensor>, ResumeState)> {
    let bytes = std::fs::read(path).map_err(|e| {
        Error::bad_file(
            path,
            format!("cannot read the resume file: {e} (was the run started by this version?)"),
        )
    })?;
    let mut tensors = candle_core::safetensors::load_buffer(&bytes, &Device::Cpu)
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
    let state: ResumeState = serde_json::from_slice(&json)
        .map_err(|e| Error::bad_file(path, format!("the resume state does not parse: {e}")))?;
    if state.format_version != RESUME_FORMAT_VERSION {
        return Err(Error::bad_file(
            path,
            format!(
                "resume format version {} is not supported (this build reads {RESUME_FORMAT_VERSION})",
                state.format_version
            ),
        ));
    }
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
