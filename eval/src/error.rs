//! The error type of the `tofpipe` command.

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
}

pub type Result<T, E = EvalError> = std::result::Result<T, E>;
