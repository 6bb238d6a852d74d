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
    /// A processing parameter (stripe extraction, linking, fits) out of its
    /// range.
    #[error("invalid parameter: {0}")]
    Parameter(String),
    /// An image whose size does not match the camera's, or that is not
    /// `width * height` long.
    #[error("image: {0}")]
    Image(String),
    /// No laser stripe in the image (no laser, or nothing above the noise
    /// threshold); the message says which.
    #[error("no laser stripe: {0}")]
    NoStripe(String),
    /// A shape fit that has too few points or does not converge.
    #[error("fit failed: {0}")]
    Fit(String),
    /// A file could not be written.
    #[error("{path}: {message}")]
    Io { path: PathBuf, message: String },
    /// The motion between two panoramas could not be estimated (too few
    /// corresponding points, no consistent motion).
    #[error("motion estimate: {0}")]
    Motion(String),
}

impl RingError {
    /// The file the error names, if it names one.
    pub fn path(&self) -> Option<&std::path::Path> {
        match self {
            RingError::Field { path, .. } | RingError::Io { path, .. } => Some(path),
            RingError::Camera(_)
            | RingError::Parameter(_)
            | RingError::Image(_)
            | RingError::NoStripe(_)
            | RingError::Fit(_)
            | RingError::Motion(_) => None,
        }
    }
}
