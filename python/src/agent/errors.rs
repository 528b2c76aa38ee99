//! The config an agent is made with, and the Python exceptions of the library's errors.

use crate::bridge::Failure;
use a2c::config::{Algorithm, Config};
use a2c::Error;
use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyFloat, PyList, PyString, PyTuple};

/// The Python exception for `error`: the environment's own exception where it raised one.
pub(super) fn to_python(error: Error, failure: &Failure) -> PyErr {
    if let Some(raised) = failure.take() {
        return raised;
    }
    match error {
        Error::Config { message, .. } => PyValueError::new_err(message),
        Error::Environment { .. } | Error::Argument(_) | Error::BadFile { .. } => {
            PyValueError::new_err(error.to_string())
        }
        other => PyRuntimeError::new_err(other.to_string()),
    }
}

/// A message of the run folder's rules, worded for `save`: its `dir` and `overwrite=True`
/// where the command line's says `--out DIR` and `--overwrite`.
pub(super) fn python_wording(message: &str) -> String {
    let message = message.strip_prefix("--out ").unwrap_or(message);
    message
        .replace("add --overwrite", "pass overwrite=True")
        .replace("--overwrite", "overwrite=True")
}

/// A config error for `assignment` as the Python keyword argument it came from.
pub(super) fn setting_error(assignment: &str, error: Error) -> PyErr {
    match error {
        Error::Config { message, .. } => {
            PyValueError::new_err(format!("setting {assignment}: {message}"))
        }
        other => PyValueError::new_err(other.to_string()),
    }
}

/// `preset` with the keyword arguments `settings` applied in order, each checked as `--set`
/// is: their Python values become the config's values directly (no TOML text in between).
pub(super) fn config_of(preset: &str, settings: &[(String, Bound<'_, PyAny>)]) -> PyResult<Config> {
    let mut config =
        Config::preset(preset).map_err(|e| PyValueError::new_err(format!("preset: {e}")))?;
    for (key, value) in settings {
        let value = setting_value(value)
            .map_err(|message| PyTypeError::new_err(format!("setting {key}: {message}")))?;
        let assignment = format!("{key}={value}");
        config = config
            .with_value(key, value, &assignment)
            .map_err(|e| setting_error(&assignment, e))?;
    }
    match config.run.algorithm {
        Algorithm::A2c | Algorithm::Ppo => Ok(config),
        other => Err(PyValueError::new_err(format!(
            "algorithm \"{}\": the Python package trains with \"a2c\" or \"ppo\" (the book \
             learner and A3C run from the command line, `a2c train pendulum --preset {}`)",
            key_value(other),
            key_value(other)
        ))),
    }
}

/// The config value of the Python value `value`: a bool, a whole number (Python's or NumPy's),
/// a float, a string, or a list or tuple of them.
fn setting_value(value: &Bound<'_, PyAny>) -> Result<toml::Value, String> {
    if let Ok(flag) = value.cast::<PyBool>() {
        return Ok(toml::Value::Boolean(flag.is_true()));
    }
    if value.is_instance_of::<PyFloat>() {
        let number: f64 = value.extract().map_err(|e: PyErr| e.to_string())?;
        return Ok(toml::Value::Float(number));
    }
    if let Ok(text) = value.cast::<PyString>() {
        return Ok(toml::Value::String(text.to_string()));
    }
    if value.is_instance_of::<PyList>() || value.is_instance_of::<PyTuple>() {
        let items: Vec<Bound<'_, PyAny>> = value.extract().map_err(|e: PyErr| e.to_string())?;
        return items
            .iter()
            .map(setting_value)
            .collect::<Result<_, _>>()
            .map(toml::Value::Array);
    }
    // Python's and NumPy's whole numbers (through `__index__`), then NumPy's floats.
    if let Ok(whole) = value.extract::<i64>() {
        return Ok(toml::Value::Integer(whole));
    }
    if let Ok(number) = value.extract::<f64>() {
        return Ok(toml::Value::Float(number));
    }
    let type_name = value
        .get_type()
        .name()
        .map_or_else(|_| "?".to_string(), |n| n.to_string());
    Err(format!(
        "a setting must be a bool, number, string or list, not {type_name}"
    ))
}

/// `algorithm` as the config's `algorithm` key and the preset names spell it (`"a3c"`).
pub(super) fn key_value(algorithm: Algorithm) -> String {
    algorithm.name().to_lowercase()
}
