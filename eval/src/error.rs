//! The error type of the `tofpipe` command.

use std::path::PathBuf;
use tofpipe_core::CoreError;
use tofpipe_sim::SimError;

/// Everything a `tofpipe` subcommand can fail with.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EvalError {
    /// Scenes, profiles, rendering, output folders.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// Frames, datasets, recordings, navigation configurations.
    #[error(transparent)]
    Core(#[from] CoreError),
    /// The Mitsuba cross-check could not run: the message names the step
    /// (Python environment, scene export, a file).
    #[error("{0}")]
    Crosscheck(String),
    /// The cross-check ran and the two renderers disagree; the report.
    #[error("{0}\ncrosscheck: MISMATCH")]
    Mismatch(String),
    /// A run folder that is not a valid tofpipe run (`docs/run-format.md`),
    /// or that does not belong to the dataset it is scored against.
    #[error("{}: {message}", path.display())]
    Run { path: PathBuf, message: String },
    /// A bad command-line value or input file (`--param`, `--navigator`, a
    /// baseline file): what was given and what would be valid.
    #[error("{what}: {message}")]
    Input { what: String, message: String },
    /// Reading or writing a file of the evaluator (scores, plots, reports,
    /// sweeps).
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    /// Drawing a plot failed.
    #[error("plot {}: {message}", path.display())]
    Plot { path: PathBuf, message: String },
    /// An external navigator (`--navigator`) failed.
    #[error("navigator `{command}`: {message}")]
    Navigator { command: String, message: String },
    /// `diagnose`: the twin does not fit the measured frames (wrong scene,
    /// poses outside it, most pixels invalid), so no cause is named.
    #[error("twin does not match: {0}")]
    TwinMismatch(String),
    /// `regress`: metrics got worse beyond their tolerance (the table
    /// names each one).
    #[error("{0}")]
    Regression(String),
}

impl EvalError {
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        EvalError::Io { path: path.into(), source }
    }

    pub fn run(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        EvalError::Run { path: path.into(), message: message.into() }
    }

    pub fn input(what: impl Into<String>, message: impl Into<String>) -> Self {
        EvalError::Input { what: what.into(), message: message.into() }
    }
}

pub type Result<T, E = EvalError> = std::result::Result<T, E>;
