//! The error of reading measured data ([`super`]): every variant names the
//! file it is about, and, for an array inside an `.npz` archive, the array;
//! a sidecar error also names the line and the key.

use crate::error::located;
use std::path::{Path, PathBuf};

/// What can go wrong reading a sidecar and its arrays. Converts into
/// [`crate::CoreError::Measured`].
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MeasuredError {
    /// A file could not be read.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The sidecar does not parse, has an unknown key, or holds a value
    /// that is not valid. `field` is the dotted key (`arrays.tap0`,
    /// `camera.fx`; empty for a syntax error), `line` the 1-based line that
    /// sets it (`None` where the file does not: a key that is missing).
    #[error("{}", located(path, *line, field, message))]
    Sidecar { path: PathBuf, line: Option<usize>, field: String, message: String },
    /// An `.npy` array (a file, or an entry of an `.npz`) whose header does
    /// not parse or describes something this reader does not take (a
    /// pickled object, a record dtype, an array too large).
    #[error("{}: {message}", at(path, array))]
    Npy { path: PathBuf, array: Option<String>, message: String },
    /// An `.npy` array that holds fewer bytes than its header describes
    /// (a file cut short), or a header cut short.
    #[error("{}: truncated: {message}", at(path, array))]
    Truncated { path: PathBuf, array: Option<String>, message: String },
    /// An array of an element type that is not read: `dtype` is NumPy's
    /// descriptor (`<c16`, `|b1`).
    #[error("{}: dtype `{dtype}` is not read; valid: {VALID_DTYPES}", at(path, array))]
    Dtype { path: PathBuf, array: Option<String>, dtype: String },
    /// An `.npz` file that is not a readable zip archive (cut short, or not
    /// an archive at all), or an entry it cannot decompress.
    #[error("{path}: {message}")]
    Npz { path: PathBuf, message: String },
    /// An array the sidecar names is not there: `path` is the `.npz` that
    /// lacks it, or the `.npy` file that does not exist; `available` lists
    /// the arrays of the archive (the `.npy` files of the folder).
    #[error("{}", missing(path, array, available))]
    MissingArray { path: PathBuf, array: String, available: Vec<String> },
    /// An array of the wrong number of dimensions, or of another shape than
    /// the sidecar's other arrays.
    #[error("{}: {message}", at(path, array))]
    Shape { path: PathBuf, array: Option<String>, message: String },
    /// A frame asked for that the recording does not hold; `path` is the
    /// sidecar.
    #[error("{path}: frame {index} out of range (the recording holds {frames})")]
    FrameIndex { path: PathBuf, index: usize, frames: usize },
}

/// The element types an array may have, as the errors list them.
pub const VALID_DTYPES: &str = "uint8, uint16, uint32, uint64, int8, int16, int32, int64, float32, float64 (either byte order)";

fn at(path: &Path, array: &Option<String>) -> String {
    match array {
        Some(a) => format!("{}: array `{a}`", path.display()),
        None => path.display().to_string(),
    }
}

fn missing(path: &Path, array: &str, available: &[String]) -> String {
    let is_npz = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("npz"));
    let list = if available.is_empty() { "none".to_string() } else { available.join(", ") };
    if is_npz {
        format!("{}: no array `{array}` (the archive holds: {list})", path.display())
    } else {
        format!("{}: no such file (array `{array}`; the folder's .npy files: {list})", path.display())
    }
}

impl MeasuredError {
    pub(crate) fn io(path: &Path, source: std::io::Error) -> Self {
        MeasuredError::Io { path: path.to_path_buf(), source }
    }

    /// The file the error is about.
    pub fn path(&self) -> &Path {
        match self {
            MeasuredError::Io { path, .. }
            | MeasuredError::Sidecar { path, .. }
            | MeasuredError::Npy { path, .. }
            | MeasuredError::Truncated { path, .. }
            | MeasuredError::Dtype { path, .. }
            | MeasuredError::Npz { path, .. }
            | MeasuredError::MissingArray { path, .. }
            | MeasuredError::Shape { path, .. }
            | MeasuredError::FrameIndex { path, .. } => path,
        }
    }

    /// The line of the sidecar the error is about, for a sidecar error
    /// that has one.
    pub fn line(&self) -> Option<usize> {
        match self {
            MeasuredError::Sidecar { line, .. } => *line,
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_file_array_and_line() {
        let e =
            MeasuredError::Sidecar { path: "r.toml".into(), line: Some(4), field: "arrays.tap9".into(), message: "unknown field".into() };
        assert_eq!(e.to_string(), "r.toml:4: arrays.tap9: unknown field");
        assert_eq!(e.line(), Some(4));
        let e = MeasuredError::Dtype { path: "d.npz".into(), array: Some("amp".into()), dtype: "<c16".into() };
        assert!(e.to_string().starts_with("d.npz: array `amp`: dtype `<c16` is not read; valid: uint8"), "{e}");
        let e = MeasuredError::MissingArray { path: "d.npz".into(), array: "dist".into(), available: vec!["amp".into()] };
        assert_eq!(e.to_string(), "d.npz: no array `dist` (the archive holds: amp)");
        let e = MeasuredError::MissingArray { path: "x/p0.npy".into(), array: "p0.npy".into(), available: vec![] };
        assert_eq!(e.to_string(), "x/p0.npy: no such file (array `p0.npy`; the folder's .npy files: none)");
        assert_eq!(e.path(), Path::new("x/p0.npy"));
    }
}
