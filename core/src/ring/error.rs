//! The error type of the laser-ring profiler ([`crate::ring`]).

use std::path::PathBuf;

/// Everything that can go wrong in [`crate::ring`].
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RingError {
    /// Camera parameters that cannot describe an omnidirectional camera.
    #[error("invalid omnidirectional camera: {0}")]
    Camera(String),
    /// A file of the ring dataset that does not parse or holds an invalid
    /// value; `field` is its path in the file.
    #[error("{path}: {field}: {message}")]
    Field { path: PathBuf, field: String, message: String },
}

impl RingError {
    /// The file the error names, if it names one.
    pub fn path(&self) -> Option<&std::path::Path> {
        match self {
            RingError::Field { path, .. } => Some(path),
            RingError::Camera(_) => None,
        }
    }
}
