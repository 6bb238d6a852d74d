//! The error type of `tofpipe-core`.

use std::path::{Path, PathBuf};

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
    /// A field of a file (a navigation configuration, `dataset.json`) that
    /// does not parse or holds a value out of its valid range. `field` is
    /// the field's path in the file (`fit.outlier_threshold_m`,
    /// `frames[3].time_s`); `line` is the 1-based line that sets it, `None`
    /// where the file does not (a default, or a configuration made in
    /// code).
    #[error("{}", located(path, *line, field, message))]
    Field { path: PathBuf, line: Option<usize>, field: String, message: String },
    /// A frame file lacks a channel that is needed; `available` lists the
    /// channels it has.
    #[error("{path}: no channel `{channel}` ({})", channel_list(available))]
    FrameChannel { path: PathBuf, channel: String, available: Vec<String> },
    /// A file or folder that must exist does not.
    #[error("{path}: {message}")]
    NotFound { path: PathBuf, message: String },
    /// An error about the contents of a file, from code that does not know
    /// the file (a frame's size, a camera estimated from it).
    #[error("{path}: {source}")]
    InFile {
        path: PathBuf,
        #[source]
        source: Box<CoreError>,
    },
    /// Measured data stored as NumPy arrays with a sidecar TOML
    /// ([`crate::measured`]); the error names its file.
    #[error(transparent)]
    Measured(#[from] crate::measured::MeasuredError),
    /// The laser-ring profiler ([`crate::ring`]).
    #[error(transparent)]
    Ring(#[from] crate::ring::RingError),
    /// A lens that cannot be fitted to per-pixel rays
    /// ([`crate::lens_fit`]): too few rays, or no camera fits them.
    #[error("lens fit: {0}")]
    LensFit(String),
}

/// `path:line: field: message`, leaving out a missing line or field.
pub(crate) fn located(path: &Path, line: Option<usize>, field: &str, message: &str) -> String {
    let mut s = path.display().to_string();
    if let Some(l) = line {
        s.push_str(&format!(":{l}"));
    }
    s.push_str(": ");
    if !field.is_empty() {
        s.push_str(field);
        s.push_str(": ");
    }
    s.push_str(message);
    s
}

fn channel_list(available: &[String]) -> String {
    if available.is_empty() { "the file has no channels".to_string() } else { format!("the file has: {}", available.join(", ")) }
}

impl CoreError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        CoreError::Io { path: path.into(), source }
    }

    /// The file the error names, if it names one.
    pub fn path(&self) -> Option<&Path> {
        match self {
            CoreError::Io { path, .. }
            | CoreError::Exr { path, .. }
            | CoreError::Json { path, .. }
            | CoreError::Invalid { path, .. }
            | CoreError::Config { path, .. }
            | CoreError::Mesa { path, .. }
            | CoreError::Field { path, .. }
            | CoreError::FrameChannel { path, .. }
            | CoreError::NotFound { path, .. }
            | CoreError::InFile { path, .. } => Some(path),
            CoreError::Measured(e) => Some(e.path()),
            CoreError::Ring(e) => e.path(),
            CoreError::MissingChannel(_) | CoreError::SizeMismatch { .. } | CoreError::Camera(_) | CoreError::LensFit(_) => None,
        }
    }

    /// The error with `path` named: unchanged if it already names a file,
    /// else wrapped in [`CoreError::InFile`]. A missing channel becomes
    /// [`CoreError::FrameChannel`] only where the caller has the frame (see
    /// [`crate::recording::require_channels`]).
    pub fn in_file(self, path: &Path) -> CoreError {
        if self.path().is_some() { self } else { CoreError::InFile { path: path.to_path_buf(), source: Box::new(self) } }
    }
}

pub type Result<T, E = CoreError> = std::result::Result<T, E>;
