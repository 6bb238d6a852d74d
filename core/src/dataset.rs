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
//!
//! [`Dataset::open`] checks the file before anything reads a frame. Every
//! error names `dataset.json`, the line and the field (its path in the
//! file, `camera.fx`, `frames[3].time_s`): a syntax error (JSON has no NaN:
//! `NaN` or `1e999` is one), a missing field or one of the wrong type
//! (`null` where a number must be), another `format` or a newer `version`,
//! and a camera value outside its valid range:
//!
//! | field                         | valid                    | unit |
//! |-------------------------------|--------------------------|------|
//! | `camera.width`, `camera.height` | [1, 16384]             | pixels |
//! | `camera.fx`, `camera.fy`      | (0, 1e6]                 | pixels |
//! | `camera.cx`                   | [-width, 2 width]        | pixels |
//! | `camera.cy`                   | [-height, 2 height]      | pixels |
//! | `camera.distortion.*`         | [-1000, 1000]            | |
//! | `camera.modulation_hz`        | [1e3, 1e11]              | Hz |
//! | `camera.ambiguity_range_m`    | (0, 1e6]                 | m |
//! | `camera.electrons_per_count`  | (0, 1e9] where present   | electrons per count |
//! | `frames[i].time_s`            | finite                   | s |
//!
//! [`Dataset::frame`] names the frame's EXR file in every error, with its
//! place in `dataset.json`: a missing file, one that does not read, and a
//! frame whose size is not the camera's.

use crate::camera::{CameraModel, Distortion};
use crate::error::{CoreError, Result};
use crate::frame::Frame;
use crate::pipe::PipeAxis;
use crate::tomldoc::{Limit, fmt_num};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Value of the `format` key.
pub const FORMAT: &str = "tofpipe-dataset";
/// Schema version written by this build; readers accept this and older.
pub const VERSION: u32 = 1;

/// The scene file a rendered dataset was made from, copied verbatim into
/// the dataset folder (absent in recordings and older datasets).
pub const SCENE_FILE: &str = "scene.toml";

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

/// Kinds of landmark (the pipe-navigation paper section 3.3: openings and bends).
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

/// A free-standing object of the scene (scene version 2 `[[objects]]`) as
/// the camera sees it: its pose in the camera frame and its shape. Which
/// pixels see it: `gt.label` = object and `gt.object` = `index`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectTruth {
    pub id: String,
    /// Its index among the scene's objects: the value of `gt.object`.
    pub index: usize,
    /// "plane", "box", "cylinder", "cone" or "sphere".
    pub kind: String,
    /// The object's centre in the camera frame (m).
    pub centre_m: [f64; 3],
    /// Its local x, y, z axes in the camera frame (unit vectors): the
    /// plane's normal, the cylinder's and cone's axis (base to top) is z.
    pub axes: [[f64; 3]; 3],
    /// Plane: width (local x) and height (local y); box: x, y, z extents.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub size_m: Option<Vec<f64>>,
    /// Sphere, cylinder; cone: the base's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius_m: Option<f64>,
    /// Cone: radius at the top (0 for a full cone).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub top_radius_m: Option<f64>,
    /// Cylinder and cone: along the axis.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub height_m: Option<f64>,
    /// A checkerboard albedo: square size (m), the squares counted from the
    /// corner at local (-w/2, -h/2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub checkerboard_square_m: Option<f64>,
    /// Pixels whose centre ray sees the object.
    pub visible_px: usize,
}

/// Per-frame truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameTruth {
    /// The pipe run the camera is in.
    pub run: String,
    pub landmarks: Vec<LandmarkTruth>,
    pub obstacles: Vec<ObstacleTruth>,
    /// The current run's axis in the camera frame (the pipe-navigation paper Figure 1), or
    /// `None` where it does not cross the focal plane.
    pub pipe_axis: Option<PipeAxis>,
    /// The camera's true position along its route: arc length in metres
    /// from the route's first node (what [`crate::localise`] estimates).
    /// `None` for explicit poses, and in datasets written before it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub route_arc_m: Option<f64>,
    /// The scene's free-standing objects (scene version 2), every one,
    /// seen or not; absent in scenes without.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub objects: Vec<ObjectTruth>,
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
    /// Opens `dir/dataset.json`: checks format and version, then the
    /// schema and the camera (module docs).
    pub fn open(dir: &Path) -> Result<Dataset> {
        let path = dir.join("dataset.json");
        let text = std::fs::read_to_string(&path).map_err(|e| CoreError::io(&path, e))?;
        let meta = parse_meta(&text, &path)?;
        Ok(Dataset { dir: dir.to_path_buf(), meta })
    }

    /// Whether the frames' amplitude is in camera counts rather than the
    /// renderer's amplitude units: the effective profile's read-out gain,
    /// `electrons_per_unit_s * integration_time_s * demodulation_contrast /
    /// electrons_per_count` counts per amplitude unit, is not 1 (the ideal
    /// profile's is 1; sr3000's 16 667). False for datasets that do not
    /// record their profile.
    pub fn reports_counts(&self) -> bool {
        let Some(r) = self.meta.camera.effective_profile.as_ref().and_then(|p| p.pointer("/sensor/radiometry")) else {
            return false;
        };
        let f = |k: &str| r.get(k).and_then(serde_json::Value::as_f64);
        match (f("electrons_per_unit_s"), f("integration_time_s"), f("demodulation_contrast"), f("electrons_per_count")) {
            (Some(rr), Some(t), Some(m), Some(e)) if e > 0.0 => ((rr * t * m / e) - 1.0).abs() > 1e-9,
            _ => false,
        }
    }

    pub fn len(&self) -> usize {
        self.meta.frames.len()
    }

    pub fn is_empty(&self) -> bool {
        self.meta.frames.is_empty()
    }

    /// The path of frame `i`'s EXR (position in `frames`, not its
    /// `index`).
    pub fn frame_path(&self, i: usize) -> Option<PathBuf> {
        self.meta.frames.get(i).map(|m| self.dir.join(&m.file))
    }

    /// Reads frame `i` (position in `frames`, not its `index`) and checks
    /// that it has the camera's size. Errors name the EXR file and its
    /// entry in `dataset.json`.
    pub fn frame(&self, i: usize) -> Result<Frame> {
        let json = self.dir.join("dataset.json");
        let meta = self.meta.frames.get(i).ok_or_else(|| CoreError::Invalid {
            path: json.clone(),
            message: format!("frame {i} out of range (dataset has {})", self.len()),
        })?;
        read_listed_frame(&self.dir, i, &meta.file, self.meta.camera.width, self.meta.camera.height)
    }

    pub fn camera(&self) -> CameraModel {
        self.meta.camera.model()
    }
}

/// Parses and checks the text of a `dataset.json`; `path` names it in
/// errors.
pub fn parse_meta(text: &str, path: &Path) -> Result<DatasetMeta> {
    let at = |field: &str, message: String| CoreError::Field {
        path: path.to_path_buf(),
        line: json_line_of(text, field),
        field: field.to_string(),
        message,
    };
    // Syntax first, then format and version (another format need not have
    // this schema), then the schema with the line of what does not fit.
    let value: serde_json::Value = serde_json::from_str(text).map_err(|e| json_error(text, path, &e))?;
    match value.get("format") {
        Some(serde_json::Value::String(f)) if f == FORMAT => {}
        Some(f) => return Err(at("format", format!("{f} is not {FORMAT:?}: not a tofpipe dataset"))),
        None => {
            return Err(CoreError::Field {
                path: path.to_path_buf(),
                line: None,
                field: "format".into(),
                message: format!("missing: not a tofpipe dataset (expected \"format\": {FORMAT:?})"),
            });
        }
    }
    match value.get("version").and_then(|v| v.as_u64()) {
        Some(v) if v <= VERSION as u64 => {}
        Some(v) => return Err(at("version", format!("{v} is newer than this build reads (up to {VERSION})"))),
        None => {
            let shown = value.get("version").map_or("missing".to_string(), |v| format!("{v} is not a version number"));
            return Err(at("version", format!("{shown} (expected a whole number up to {VERSION})")));
        }
    }
    let meta: DatasetMeta = serde_json::from_str(text).map_err(|e| json_error(text, path, &e))?;
    check_camera(&meta.camera).map_err(|(field, message)| at(&format!("camera.{field}"), message))?;
    for (i, f) in meta.frames.iter().enumerate() {
        if !f.time_s.is_finite() {
            return Err(at(&format!("frames[{i}].time_s"), format!("{} is not a finite number", fmt_num(f.time_s))));
        }
        // A frame file lies inside the dataset folder: readers open it, and a
        // render that replaces the dataset deletes it.
        let inside = Path::new(&f.file).components().all(|c| matches!(c, std::path::Component::Normal(_)));
        if f.file.is_empty() || !inside {
            return Err(at(
                &format!("frames[{i}].file"),
                format!("{:?} is not a path inside the dataset folder (e.g. \"frames/000000.exr\")", f.file),
            ));
        }
    }
    Ok(meta)
}

/// The ranges of the camera values of `dataset.json` that are not the
/// camera model's own (those are [`CameraModel::validate`]'s, shared with
/// the camera profiles that write them).
pub const CAMERA_LIMITS: &[Limit] = &[
    Limit::new("camera.modulation_hz", 1e3, 1e11, "Hz"),
    Limit::above("camera.ambiguity_range_m", 0.0, 1e6, "m"),
    Limit::above("camera.electrons_per_count", 0.0, 1e9, "electrons per count"),
];

/// The camera checks of the module table: `(field, message)` of the first
/// value out of range. The camera model is checked by the same code that
/// checks a camera profile before it renders, so a dataset that `render`
/// writes always passes.
fn check_camera(c: &CameraInfo) -> std::result::Result<(), (String, String)> {
    let limit = |path: &str| CAMERA_LIMITS.iter().find(|l| l.path == path).copied();
    let mut values = vec![("camera.modulation_hz", c.modulation_hz), ("camera.ambiguity_range_m", c.ambiguity_range_m)];
    if let Some(e) = c.electrons_per_count {
        values.push(("camera.electrons_per_count", e));
    }
    for (path, v) in values {
        if let Some(l) = limit(path) {
            l.check(path.trim_start_matches("camera."), v).map_err(|e| (e.field, e.message))?;
        }
    }
    c.model().validate_fields().map_err(|e| (e.field, e.message))
}

/// A serde_json error as a [`CoreError::Field`] with the line and the path
/// of the field it occurred in.
pub(crate) fn json_error(text: &str, path: &Path, e: &serde_json::Error) -> CoreError {
    let full = e.to_string();
    if e.line() == 0 {
        return CoreError::Json { path: path.to_path_buf(), message: full };
    }
    let message = full.strip_suffix(&format!(" at line {} column {}", e.line(), e.column())).unwrap_or(&full).to_string();
    let offset = text.split_inclusive('\n').take(e.line() - 1).map(str::len).sum::<usize>() + e.column().saturating_sub(1);
    CoreError::Field {
        path: path.to_path_buf(),
        line: Some(e.line()),
        field: json_path_at(text, offset),
        message: format!("{message} (column {})", e.column()),
    }
}

/// Walks a JSON text (syntax errors tolerated) and calls `visit(offset,
/// path, start)` where each value starts (`start`) and where each object
/// or array ends, with the value's path (`camera.fx`, `frames[2]`; "" for
/// the top level). Stops when `visit` returns false.
fn walk_json(text: &str, mut visit: impl FnMut(usize, &str, bool) -> bool) {
    struct Open {
        path: String,
        object: bool,
        key: Option<String>,
        expect_key: bool,
        index: usize,
    }
    let join = |p: &str, k: &str| if p.is_empty() { k.to_string() } else { format!("{p}.{k}") };
    let child = |stack: &[Open]| -> String {
        match stack.last() {
            None => String::new(),
            Some(o) if o.object => join(&o.path, o.key.as_deref().unwrap_or("")),
            Some(o) => format!("{}[{}]", o.path, o.index),
        }
    };
    let b = text.as_bytes();
    let mut stack: Vec<Open> = Vec::new();
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b' ' | b'\t' | b'\r' | b'\n' | b':' => i += 1,
            b'"' => {
                let start = i;
                i += 1;
                let mut s = Vec::new();
                while i < b.len() && b[i] != b'"' {
                    if b[i] == b'\\' {
                        i += 1;
                    }
                    if i < b.len() {
                        s.push(b[i]);
                    }
                    i += 1;
                }
                i += 1;
                match stack.last_mut() {
                    Some(o) if o.object && o.expect_key => {
                        o.key = Some(String::from_utf8_lossy(&s).into_owned());
                        o.expect_key = false;
                    }
                    _ => {
                        if !visit(start, &child(&stack), true) {
                            return;
                        }
                    }
                }
            }
            c @ (b'{' | b'[') => {
                let path = child(&stack);
                if !visit(i, &path, true) {
                    return;
                }
                stack.push(Open { path, object: c == b'{', key: None, expect_key: c == b'{', index: 0 });
                i += 1;
            }
            b'}' | b']' => {
                if let Some(o) = stack.pop()
                    && !visit(i, &o.path, false)
                {
                    return;
                }
                i += 1;
            }
            b',' => {
                if let Some(o) = stack.last_mut() {
                    if o.object {
                        o.key = None;
                        o.expect_key = true;
                    } else {
                        o.index += 1;
                    }
                }
                i += 1;
            }
            _ => {
                if !visit(i, &child(&stack), true) {
                    return;
                }
                while i < b.len() && !matches!(b[i], b' ' | b'\t' | b'\r' | b'\n' | b',' | b'}' | b']' | b':' | b'"') {
                    i += 1;
                }
            }
        }
    }
}

/// The path of the JSON value at byte `offset` (the innermost value that
/// starts, or object that ends, at or before it).
fn json_path_at(text: &str, offset: usize) -> String {
    let mut found = String::new();
    walk_json(text, |at, path, _| {
        if at > offset {
            return false;
        }
        found = path.to_string();
        true
    });
    found
}

/// The 1-based line where the JSON value at `field` starts, if the text
/// has it.
pub(crate) fn json_line_of(text: &str, field: &str) -> Option<usize> {
    let mut found = None;
    walk_json(text, |at, path, start| {
        if start && path == field {
            found = Some(at);
            return false;
        }
        true
    });
    found.map(|at| text.as_bytes()[..at].iter().filter(|&&b| b == b'\n').count() + 1)
}

/// Reads the EXR that `DIR/dataset.json` lists as `frames[i].file = file`
/// and checks that it has the camera's `width` x `height` pixels. Errors
/// name the EXR file and its entry in `dataset.json` (the ToF and the ring
/// datasets share this).
pub(crate) fn read_listed_frame(dir: &Path, i: usize, file: &str, width: usize, height: usize) -> Result<Frame> {
    let json = dir.join("dataset.json");
    let path = dir.join(file);
    let entry = || format!("frames[{i}].file = {file:?} in {}", json.display());
    if !path.is_file() {
        return Err(CoreError::NotFound { path, message: format!("no such frame file ({})", entry()) });
    }
    let frame = Frame::read_exr(&path).map_err(|e| e.in_file(&path))?;
    if (frame.width, frame.height) != (width, height) {
        return Err(CoreError::Invalid {
            path,
            message: format!(
                "frame is {} x {} pixels, but the camera in {} is {width} x {height} ({})",
                frame.width,
                frame.height,
                json.display(),
                entry()
            ),
        });
    }
    Ok(frame)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_paths_and_lines() {
        let text = "{\n  \"a\": 1,\n  \"cam\": {\"fx\": null, \"d\": {\"k\": 2}},\n  \"frames\": [{\"t\": 0}, {\"t\": NaN}]\n}\n";
        assert_eq!(json_line_of(text, "a"), Some(2));
        assert_eq!(json_line_of(text, "cam.d.k"), Some(3));
        assert_eq!(json_line_of(text, "frames[1].t"), Some(4));
        assert_eq!(json_line_of(text, "frames[2]"), None);
        let at = |needle: &str| text.find(needle).unwrap();
        assert_eq!(json_path_at(text, at("null") + 3), "cam.fx");
        assert_eq!(json_path_at(text, at("NaN")), "frames[1].t");
        assert_eq!(json_path_at(text, at("}},") + 1), "cam");
    }
}
