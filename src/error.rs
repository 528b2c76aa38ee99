//! The library's error type.
//!
//! Errors caused by what a user gave us (a config value, an argument, a file) are kept apart
//! from failures of the machine or of the computation, so the command line can exit with
//! status 2 for the first kind and 1 for the second.

use std::path::{Path, PathBuf};

/// Everything that can go wrong in this crate.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A config file, preset or `--set` override is wrong.
    #[error("{origin}: {message}")]
    Config {
        /// Where the value came from: a file name, `preset book`, or `--set key=value`.
        origin: String,
        /// What is wrong and what was expected.
        message: String,
    },
    /// A command-line argument is wrong.
    #[error("{0}")]
    Argument(String),
    /// A file given by the user is unreadable or malformed.
    #[error("{}: {message}", crate::text::path(path))]
    BadFile {
        /// The file.
        path: PathBuf,
        /// What is wrong, with line and field where known.
        message: String,
    },
    /// Reading or writing a file failed.
    #[error("{}: {source}", crate::text::path(path))]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// A tensor operation failed.
    #[error("tensor operation failed: {0}")]
    Tensor(#[from] candle_core::Error),
    /// Training met a NaN or an infinite number and stopped before applying it.
    #[error(
        "training stopped at step {step}: the {quantity} is not finite; {}",
        match (last_checkpoint_step, run_dir) {
            (Some(s), Some(dir)) => format!(
                "the last good checkpoint (step {s}) in {} is intact (`a2c resume {}` continues from it)",
                dir.display(), dir.display()
            ),
            (Some(s), None) => format!("the last good checkpoint (step {s}) is intact"),
            (None, _) => "no checkpoint had been written yet".to_string(),
        }
    )]
    NonFinite {
        /// Environment steps when it happened.
        step: u64,
        /// What was not finite, e.g. "gradient of actor.mean.weight".
        quantity: String,
        /// The step of the last checkpoint written, if any.
        last_checkpoint_step: Option<u64>,
        /// The run folder, where known.
        run_dir: Option<PathBuf>,
    },
    /// The run was stopped by a signal (Ctrl-C, SIGTERM, SIGHUP) after writing its
    /// checkpoint.
    #[error("interrupted")]
    Interrupted,
    /// The command had nothing to do (a resumed run that had already stopped); not a failure.
    #[error("{0}")]
    NothingToDo(String),
    /// The ranks of a data-parallel run no longer hold the same parameters (a fault of the
    /// machine or the MPI library: every rank applies the same averaged step).
    #[error(
        "the parameters of rank(s) {ranks:?} differ from rank 0's after update {update} (checksums \
         compared every {every} updates); the ranks have diverged and the run stopped; its last \
         checkpoint is intact",
        every = crate::cluster::CHECKSUM_EVERY_UPDATES
    )]
    Diverged {
        /// The update after which the checksums differed.
        update: u64,
        /// The ranks whose parameters differ from rank 0's (empty on ranks other than 0,
        /// which learn only that some rank differs).
        ranks: Vec<usize>,
    },
    /// The environment failed: an exception of a Python environment, or a non-finite
    /// observation or reward it returned.
    #[error("the environment failed at step {step}: {message}")]
    Environment {
        /// Environment steps when it happened.
        step: u64,
        /// What went wrong.
        message: String,
    },
    /// Drawing a plot or an animation failed.
    #[error("drawing {}: {message}", crate::text::path(path))]
    Drawing {
        /// The image being drawn.
        path: PathBuf,
        /// What failed.
        message: String,
    },
}

impl Error {
    /// True when the error is the user's input (exit status 2), not a failure of the run.
    pub fn is_bad_input(&self) -> bool {
        matches!(
            self,
            Error::Config { .. } | Error::Argument(_) | Error::BadFile { .. }
        )
    }

    /// A [`Error::BadFile`] for `path`.
    pub fn bad_file(path: &Path, message: impl Into<String>) -> Self {
        Error::BadFile {
            path: path.to_path_buf(),
            message: message.into(),
        }
    }

    /// A [`Error::Io`] for `path`.
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        Error::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    /// The error with the run folder `dir` named where it says where to resume from.
    pub fn in_run_folder(self, dir: &Path) -> Self {
        match self {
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
        }
    }
}

/// A failure of the environments inside a tensor computation's error (see
/// [`EnvironmentFailure::error`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct EnvironmentFailure(pub String);

impl EnvironmentFailure {
    /// The error for `message`, carried like [`crate::nn::NonFinite`] so that the training
    /// loops can tell it apart and name the step.
    pub fn error(message: impl Into<String>) -> candle_core::Error {
        candle_core::Error::WrappedContext {
            wrapped: Box::new(EnvironmentFailure(message.into())),
            context: String::new(),
        }
    }
}

/// The error of type `T` that `error` carries (see [`EnvironmentFailure::error`]), if any.
pub fn find_wrapped<T: std::error::Error + 'static>(error: &candle_core::Error) -> Option<&T> {
    match error {
        candle_core::Error::WrappedContext { wrapped, .. } => wrapped.downcast_ref(),
        candle_core::Error::WithBacktrace { inner, .. } => find_wrapped(inner),
        _ => None,
    }
}

/// A setting's number outside its range, as the check of a settings type finds it: the key a
/// user writes in TOML, the value and what was expected. The config's validation reports it
/// with the file or override it came from; the library's constructors as an
/// [`Error::Argument`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("`{key}` = {value}: expected {expected}")]
pub struct OutOfRange {
    /// The key, dotted into its table: `reward.mean_variance.risk_aversion`.
    pub key: &'static str,
    /// The value given.
    pub value: f64,
    /// What the value should be.
    pub expected: &'static str,
}

impl From<OutOfRange> for Error {
    fn from(e: OutOfRange) -> Self {
        Error::Argument(e.to_string())
    }
}

/// The crate's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;
