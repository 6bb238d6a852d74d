//! The file of a stage-1 calibration (the grasping paper section II.B:
//! intrinsics and lens distortion from checkerboard corners,
//! [`crate::zhang`]): format `tofpipe-intrinsics`, version 1, TOML.
//! `tofpipe calibrate --stage 1` writes it; `--calibration` of `navigate`
//! and `fit` reads it (or a stage-2 range calibration,
//! [`crate::calibration`]) and takes its pixel rays from it.

use crate::camera::{CameraModel, Distortion};
use crate::error::{CoreError, Result};
use crate::tomldoc::TomlDoc;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Value of the `format` key.
pub const FORMAT: &str = "tofpipe-intrinsics";
/// Version written and read.
pub const VERSION: u32 = 1;

/// A fitted camera.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntrinsicsCalibration {
    pub format: String,
    pub version: u32,
    /// What it was fitted on (free text).
    pub source: String,
    pub width: usize,
    pub height: usize,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub k1: f64,
    pub k2: f64,
    pub k3: f64,
    pub p1: f64,
    pub p2: f64,
    /// Views (checkerboard poses, or planes) the fit used, and its RMS
    /// reprojection error (px; 0 for a lens fitted to planes, which has no
    /// image points to reproject).
    pub views: usize,
    pub rms_px: f64,
}

impl IntrinsicsCalibration {
    /// The file of a fitted camera.
    pub fn new(camera: &CameraModel, source: &str, views: usize, rms_px: f64) -> Self {
        let d = camera.distortion;
        IntrinsicsCalibration {
            format: FORMAT.into(),
            version: VERSION,
            source: source.into(),
            width: camera.width,
            height: camera.height,
            fx: camera.fx,
            fy: camera.fy,
            cx: camera.cx,
            cy: camera.cy,
            k1: d.k1,
            k2: d.k2,
            k3: d.k3,
            p1: d.p1,
            p2: d.p2,
            views,
            rms_px,
        }
    }

    /// The camera it describes.
    pub fn camera(&self) -> CameraModel {
        CameraModel {
            width: self.width,
            height: self.height,
            fx: self.fx,
            fy: self.fy,
            cx: self.cx,
            cy: self.cy,
            distortion: Distortion { k1: self.k1, k2: self.k2, k3: self.k3, p1: self.p1, p2: self.p2 },
        }
    }

    /// Reads and checks a file; errors name the file, the line and the key.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| CoreError::io(path, e))?;
        Self::from_toml_str(&text, path)
    }

    /// As [`IntrinsicsCalibration::load`], from text read from `path`.
    pub fn from_toml_str(text: &str, path: &Path) -> Result<Self> {
        let doc = TomlDoc::parse(text);
        let err = |field: &str, message: String| CoreError::Field {
            path: path.to_path_buf(),
            line: doc.as_ref().and_then(|d| d.line_of(field)),
            field: field.into(),
            message,
        };
        let cal: IntrinsicsCalibration = toml::from_str(text).map_err(|e| {
            let line = e.span().map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1);
            CoreError::Field { path: path.to_path_buf(), line, field: String::new(), message: e.message().trim().to_string() }
        })?;
        if cal.format != FORMAT {
            return Err(err("format", format!("\"{}\": expected \"{FORMAT}\" (not a stage-1 calibration)", cal.format)));
        }
        if cal.version != VERSION {
            return Err(err("version", format!("{}: this build reads version {VERSION}", cal.version)));
        }
        cal.camera().validate_fields().map_err(|e| err(&e.field, e.message))?;
        Ok(cal)
    }

    /// Writes the file atomically.
    pub fn save(&self, path: &Path) -> Result<()> {
        let body = toml::to_string(self).map_err(|e| CoreError::Invalid { path: path.to_path_buf(), message: e.to_string() })?;
        let text = format!(
            "# tofpipe stage-1 calibration: pinhole intrinsics (px) and Brown-Conrady distortion, fitted as `source` says (checkerboard corners: tofpipe-core's zhang module; flat surfaces: its plane_lens module)\n{body}"
        );
        crate::fsutil::write_atomic(path, text.as_bytes())
    }
}

/// The format of a calibration file, read from its `format` key.
pub fn format_of(path: &Path) -> Result<String> {
    let text = std::fs::read_to_string(path).map_err(|e| CoreError::io(path, e))?;
    let table: toml::Table =
        toml::from_str(&text).map_err(|e| CoreError::Invalid { path: path.to_path_buf(), message: e.message().trim().into() })?;
    match table.get("format").and_then(|f| f.as_str()) {
        Some(f) => Ok(f.to_string()),
        None => Err(CoreError::Invalid { path: path.to_path_buf(), message: "no `format` key: not a tofpipe calibration file".into() }),
    }
}
