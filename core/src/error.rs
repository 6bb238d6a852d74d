//! The error type of `tofpipe-core`.

use std::path::PathBuf;

/// Everything that can go wrong in `tofpipe-core`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CoreError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// An OpenEXR file could not be read or written.
    #[error("{path}: EXR error: {message}")]
    Exr { path: PathBuf, message: String },
    /// A JSON file did not parse or did not match its schema.
    #[error("{path}: {message}")]
    Json { path: PathBuf, message: String },
    /// A file parsed but holds a value that is not valid.
    #[error("{path}: {message}")]
    Invalid { path: PathBuf, message: String },
    /// A frame lacks a channel that was asked for.
    #[error("frame has no channel `{0}`")]
    MissingChannel(String),
    /// Two images that must have the same size do not.
    #[error("size mismatch: expected {expected_w} x {expected_h}, got {got_w} x {got_h}")]
    SizeMismatch { expected_w: usize, expected_h: usize, got_w: usize, got_h: usize },
    /// Camera parameters that cannot describe a camera.
    #[error("invalid camera model: {0}")]
    Camera(String),
    /// A navigation configuration that does not parse or holds an invalid
    /// value; `path` is `<built-in>` for a configuration made in code.
    #[error("{path}: {message}")]
    Config { path: PathBuf, message: String },
    /// A MESA text export that does not have the expected layout.
    #[error("{path}:{line}: {message}")]
    Mesa { path: PathBuf, line: usize, message: String },
}

impl CoreError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        CoreError::Io { path: path.into(), source }
    }
}

pub type Result<T, E = CoreError> = std::result::Result<T, E>;
