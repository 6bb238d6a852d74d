//! The error type of `tofpipe-sim`.

use std::path::PathBuf;

/// Everything that can go wrong in the simulator. Scene and profile errors
/// carry the file and, where known, the line.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// A file could not be read.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A scene or profile file that does not parse, or holds an invalid value.
    /// `line` is 1-based; `field` names the offending key.
    #[error("{}{}: {message}", path.display(), line.map(|l| format!(":{l}")).unwrap_or_default())]
    Input { path: PathBuf, line: Option<usize>, message: String },
    /// A camera profile that cannot be found.
    #[error("unknown camera profile `{name}`: give one of {known} or a path to a .toml file")]
    UnknownProfile { name: String, known: String },
    /// A `--set key=value` override that does not apply.
    #[error("--set {assignment}: {message}")]
    Override { assignment: String, message: String },
    /// Error from `tofpipe-core` (frames, datasets).
    #[error(transparent)]
    Core(#[from] tofpipe_core::CoreError),
    /// An output folder that may not be written or replaced.
    #[error("--out {}: {message}", path.display())]
    Output { path: PathBuf, message: String },
    /// The render was stopped by a signal (SIGINT, SIGTERM) or its caller;
    /// nothing was left behind.
    #[error("interrupted: stopped after {done} of {total} frames; nothing was written")]
    Interrupted { done: usize, total: usize },
    /// Something that cannot be rendered (e.g. a frame index beyond the trajectory).
    #[error("{0}")]
    Render(String),
}

pub type Result<T, E = SimError> = std::result::Result<T, E>;

/// 1-based line of byte offset `offset` in `text`.
pub fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].bytes().filter(|&b| b == b'\n').count() + 1
}
