//! The dataset folder: the public interface between the simulator (or a
//! converted real recording) and everything that consumes frames.
//!
//! ```text
//! DIR/dataset.json          this schema (format "tofpipe-dataset", version 1)
//! DIR/frames/000000.exr     one multi-channel f32 EXR per frame
//! DIR/preview/000000_range.png, 000000_amplitude.png
//! ```
//!
//! `dataset.json` is written last, so a folder without it is not a dataset.
//! Readers reject a different `format` and a newer major `version`.

use crate::camera::{CameraModel, Distortion};
use crate::error::{CoreError, Result};
use crate::frame::Frame;
use crate::pipe::PipeAxis;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Value of the `format` key.
pub const FORMAT: &str = "tofpipe-dataset";
/// Schema version written by this build; readers accept this and older.
pub const VERSION: u32 = 1;

/// Camera description stored in a dataset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CameraInfo {
    /// Profile name (`ideal`, `sr3000`, ...) or the profile file it came from.
    pub profile: String,
    pub width: usize,
    pub height: usize,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub distortion: Distortion,
    /// Modulation frequency in Hz.
    pub modulation_hz: f64,
    /// Unambiguous range c / (2 f) in metres.
    pub ambiguity_range_m: f64,
    /// Electrons per output count, where the sensor model defines one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub electrons_per_count: Option<f64>,
    /// The full effective camera profile, so a dataset says exactly how it
    /// was made.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub effective_profile: Option<serde_json::Value>,
}

impl CameraInfo {
    /// The description of a camera model at modulation frequency
    /// `modulation_hz` (ambiguity range c / (2 f)); no sensor details.
    pub fn from_model(profile: &str, cam: &CameraModel, modulation_hz: f64) -> Self {
        CameraInfo {
            profile: profile.to_string(),
            width: cam.width,
            height: cam.height,
            fx: cam.fx,
            fy: cam.fy,
            cx: cam.cx,
            cy: cam.cy,
            distortion: cam.distortion,
            modulation_hz,
            ambiguity_range_m: 299_792_458.0 / (2.0 * modulation_hz),
            electrons_per_count: None,
            effective_profile: None,
        }
    }

    pub fn model(&self) -> CameraModel {
        CameraModel {
            width: self.width,
            height: self.height,
            fx: self.fx,
            fy: self.fy,
            cx: self.cx,
            cy: self.cy,
            distortion: self.distortion,
        }
    }
}

/// A camera-to-world pose: position (m) and unit quaternion (x, y, z, w).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub position: [f64; 3],
    pub rotation_xyzw: [f64; 4],
}

impl Pose {
    pub fn from_glam(position: glam::DVec3, rotation: glam::DQuat) -> Self {
        Pose { position: position.to_array(), rotation_xyzw: rotation.to_array() }
    }
    pub fn position(&self) -> glam::DVec3 {
        glam::DVec3::from_array(self.position)
    }
    pub fn rotation(&self) -> glam::DQuat {
        glam::DQuat::from_array(self.rotation_xyzw)
    }
}

/// Kinds of landmark (seed 000 section 3.3: openings and bends).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LandmarkKind {
    YJunction,
    TJunction,
    Bend,
}

/// A landmark ahead of the camera in its current pipe run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LandmarkTruth {
    /// Stable id, `<node>:<run>` for an opening into run `<run>` at node
    /// `<node>`, `<node>:bend` for a bend.
    pub id: String,
    pub kind: LandmarkKind,
    /// Side angle in the pipe frame (0 left, pi/2 up, pi right).
    pub theta_rad: f64,
    /// Along-axis distance h from the focal plane to the landmark's nearest
    /// point (near edge of an opening, start of a bend arc). Negative once
    /// the camera has passed that point but not yet the node.
    pub distance_m: f64,
}

/// An obstacle ahead in the current run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObstacleTruth {
    pub id: String,
    /// Along-axis distance h to the obstacle's nearest face.
    pub distance_m: f64,
    /// Size: along the axis, across (width), height, in metres.
    pub size_m: [f64; 3],
}

/// Per-frame truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameTruth {
    /// The pipe run the camera is in.
    pub run: String,
    pub landmarks: Vec<LandmarkTruth>,
    pub obstacles: Vec<ObstacleTruth>,
    /// The current run's axis in the camera frame (seed 000 Figure 1), or
    /// `None` where it does not cross the focal plane.
    pub pipe_axis: Option<PipeAxis>,
}

/// One frame's entry in `dataset.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameMeta {
    pub index: usize,
    pub time_s: f64,
    /// Path of the EXR, relative to the dataset folder.
    pub file: String,
    pub pose: Pose,
    pub truth: FrameTruth,
}

/// Contents of `dataset.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DatasetMeta {
    pub format: String,
    pub version: u32,
    /// Name of the scene file the dataset was rendered from.
    pub scene: String,
    pub seed: u64,
    /// tofpipe version that wrote it.
    pub generator: String,
    pub camera: CameraInfo,
    /// EXR channels present in every frame.
    pub channels: Vec<String>,
    /// Numeric codes of `gt.label`.
    pub labels: std::collections::BTreeMap<String, u8>,
    pub frames: Vec<FrameMeta>,
}

/// A dataset folder opened for reading.
#[derive(Debug, Clone)]
pub struct Dataset {
    pub dir: PathBuf,
    pub meta: DatasetMeta,
}

impl Dataset {
    /// Opens `dir/dataset.json` and checks format and version.
    pub fn open(dir: &Path) -> Result<Dataset> {
        let path = dir.join("dataset.json");
        let text = std::fs::read_to_string(&path).map_err(|e| CoreError::io(&path, e))?;
        let meta: DatasetMeta = serde_json::from_str(&text).map_err(|e| CoreError::Json { path: path.clone(), message: e.to_string() })?;
        if meta.format != FORMAT {
            return Err(CoreError::Invalid { path, message: format!("format is {:?}, expected {FORMAT:?}", meta.format) });
        }
        if meta.version > VERSION {
            return Err(CoreError::Invalid {
                path,
                message: format!("version {} is newer than this build reads (up to {VERSION})", meta.version),
            });
        }
        Ok(Dataset { dir: dir.to_path_buf(), meta })
    }

    pub fn len(&self) -> usize {
        self.meta.frames.len()
    }

    pub fn is_empty(&self) -> bool {
        self.meta.frames.is_empty()
    }

    /// Reads frame `i` (position in `frames`, not its `index`).
    pub fn frame(&self, i: usize) -> Result<Frame> {
        let meta = self.meta.frames.get(i).ok_or_else(|| CoreError::Invalid {
            path: self.dir.join("dataset.json"),
            message: format!("frame {i} out of range (dataset has {})", self.len()),
        })?;
        Frame::read_exr(&self.dir.join(&meta.file))
    }

    pub fn camera(&self) -> CameraModel {
        self.meta.camera.model()
    }
}
