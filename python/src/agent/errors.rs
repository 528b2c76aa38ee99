//! The config an agent is made with, and the Python exceptions of the library's errors.

use crate::bridge::Failure;
use a2c::config::{Algorithm, Config};
use a2c::Error;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::PyErr;
use pyo3::PyResult;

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

/// `preset` with the `key=value` `settings` applied in order, each checked as `--set` is.
pub(super) fn config_of(preset: &str, settings: &[String]) -> PyResult<Config> {
    let mut config =
        Config::preset(preset).map_err(|e| PyValueError::new_err(format!("preset: {e}")))?;
    for assignment in settings {
        config = config
            .apply_override(assignment)
            .map_err(|e| setting_error(assignment, e))?;
    }
    match config.algorithm {
        Algorithm::A2c | Algorithm::Ppo => Ok(config),
        other => Err(PyValueError::new_err(format!(
            "algorithm \"{}\": the Python package trains with \"a2c\" or \"ppo\" (the book \
             learner and A3C run from the command line, `a2c train pendulum --preset {}`)",
            key_value(other),
            key_value(other)
        ))),
    }
}

/// `algorithm` as the config's `algorithm` key and the preset names spell it (`"a3c"`).
pub(super) fn key_value(algorithm: Algorithm) -> String {
    algorithm.name().to_lowercase()
}
