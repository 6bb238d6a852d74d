//! The ring dataset folder: what the simulated (or a real) laser-ring
//! profiler of the laser-ring paper (sections 2-3) hands to the
//! reconstruction, with the truth a simulator knows.
//!
//! ```text
//! DIR/dataset.json          this schema (format "tofpipe-ring-dataset", version 1)
//! DIR/frames/000000.exr     one multi-channel f32 EXR per frame
//! DIR/preview/000000_laser.png, 000000_texture.png   8-bit previews
//! DIR/scene.toml            the scene the frames were rendered from
//! ```
//!
//! Channels of a frame ([`channels`]): `laser` (the laser-slice panoramic
//! image, counts), `texture` (the texture panoramic image, counts), truth
//! `gt.range` (m along the pixel's ray; NaN where the ray meets nothing or
//! the pixel lies outside the mirror's annulus), `gt.label`
//! ([`crate::frame::Label`] codes), `gt.normal.X/Y/Z` (unit normal in the
//! sensor frame, facing the sensor; NaN where nothing).
//!
//! `dataset.json` is written last, so a folder without it is not a
//! dataset. [`RingDataset::open`] checks, in this order, that it parses,
//! that `format` is [`FORMAT`] and `version` at most [`VERSION`], the
//! schema (`deny_unknown_fields`: a misspelt key is an error), then the
//! values; every error names `dataset.json`, the line and the field:
//!
//! | field                          | valid                                   | unit |
//! |--------------------------------|-----------------------------------------|------|
//! | `camera`                       | [`OmniCamera::validate`]                 | |
//! | `baseline_m`                   | [-1, 1], not 0                          | m |
//! | `frames[i].file`               | a relative path inside the folder        | |
//! | `frames[i].time_s`             | finite                                  | s |
//! | `frames[i].odometry_m`         | finite, >= 0                            | m |
//! | `frames[i].pose.rotation_xyzw` | unit quaternion (within 1e-6)           | |
//! | `frames[i].truth.cross_section[j][k]` | finite                           | m |
//! | `frames[i].truth.nominal.*`    | > 0, finite                             | m |
//!
//! [`RingDataset::frame`] names the EXR file and its entry in
//! `dataset.json` in every error: a missing file, one that does not read,
//! one of another size than the camera's, one without a channel the
//! schema promises.

use crate::dataset::{Pose, json_error, json_line_of};
use crate::error::{CoreError, Result};
use crate::frame::Frame;
use crate::ring::camera::OmniCamera;
use crate::tomldoc::fmt_num;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Value of the `format` key.
pub const FORMAT: &str = "tofpipe-ring-dataset";
/// Schema version written by this build; readers accept this and older.
pub const VERSION: u32 = 1;
/// The largest |baseline| a ring dataset may state (m): a sheet a metre
/// from the viewpoint is far outside any design of the laser-ring paper
/// (76 mm, section 6.4); assumed bound against unit mistakes (mm for m).
pub const MAX_BASELINE_M: f64 = 1.0;
/// How far a stored rotation may be from a unit quaternion (round-off of
/// the writer's f64 arithmetic is ~1e-15; assumed margin).
pub const UNIT_QUATERNION_TOLERANCE: f64 = 1e-6;

/// Channel names of a ring frame.
pub mod channels {
    pub use crate::frame::channels::{GT_LABEL, GT_NORMAL_X, GT_NORMAL_Y, GT_NORMAL_Z, GT_RANGE};
    /// The laser-slice panoramic image (the paper's Fig. 5b), counts.
    pub const LASER: &str = "laser";
    /// The texture panoramic image (the paper's Fig. 5a), counts.
    pub const TEXTURE: &str = "texture";
    /// Every channel a ring frame holds, in this order in `dataset.json`.
    pub const ALL: [&str; 7] = [LASER, TEXTURE, GT_RANGE, GT_LABEL, GT_NORMAL_X, GT_NORMAL_Y, GT_NORMAL_Z];
}

/// The nominal shape of the pipe at a frame's laser plane (the scene's,
/// not fitted).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Nominal {
    /// A round pipe of inner radius `radius_m`.
    Circle { radius_m: f64 },
    /// A rectangular duct, `width_m` horizontal (across), `height_m`
    /// vertical, centred on the pipe axis.
    Rect { width_m: f64, height_m: f64 },
}

/// A deformation of the pipe that the scene holds, with the definitions of
/// the ring contract (dent and bulge: raised-cosine-squared patch;
/// ovality: elliptical section). `distance_m` is the signed distance along
/// the pipe axis from the frame's laser plane to the patch centre
/// (positive ahead of the plane).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum DeformationTruth {
    /// Inward displacement `depth_m` at the centre.
    Dent { pipe: String, at_m: f64, azimuth_deg: f64, depth_m: f64, width_deg: f64, length_m: f64, distance_m: f64 },
    /// Outward displacement `height_m` at the centre.
    Bulge { pipe: String, at_m: f64, azimuth_deg: f64, height_m: f64, width_deg: f64, length_m: f64, distance_m: f64 },
    /// (D_max - D_min) / D_nominal of the whole pipe, major axis at
    /// `axis_deg` from the horizontal.
    Ovality { pipe: String, ovality: f64, axis_deg: f64 },
}

/// The truth of one frame, computed from the geometry independently of the
/// image.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RingTruth {
    /// The pipe run the sensor is in.
    pub run: String,
    /// The intersection of the laser plane with the geometry: the first
    /// hits of `rays` rays cast in the plane from the laser's axis point,
    /// in order of the azimuth theta = atan2(-y, -x) (0 left, pi/2 up), as
    /// (x, y) in metres in the sensor frame (on the plane z = baseline).
    /// A closed polyline: the last point joins the first. Rays that meet
    /// nothing (an open end, a junction opening seen into nothing) are
    /// dropped: `missed` counts them.
    pub cross_section: Vec<[f64; 2]>,
    /// Rays cast for `cross_section`.
    pub rays: usize,
    /// Rays of `rays` that met nothing.
    pub missed: usize,
    /// The nominal shape at the plane; `None` where the plane is not inside
    /// a pipe run (it lies in a bend or beyond an open end).
    pub nominal: Option<Nominal>,
    /// Deformations of the pipe the sensor is in.
    pub deformations: Vec<DeformationTruth>,
}

impl RingTruth {
    /// True where the laser plane met no wall at all (nothing to measure).
    pub fn is_empty(&self) -> bool {
        self.cross_section.is_empty()
    }
}

/// One frame's entry in `dataset.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RingFrameMeta {
    pub index: usize,
    /// Path of the EXR, relative to the dataset folder.
    pub file: String,
    pub time_s: f64,
    /// Sensor-to-world pose (sensor frame: x right, y down, z forward
    /// along the robot's axis).
    pub pose: Pose,
    /// Distance travelled along the route from its first node (m); for
    /// explicit poses, the length of the polyline through the poses so far.
    pub odometry_m: f64,
    pub truth: RingTruth,
}

/// Contents of `dataset.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RingDatasetMeta {
    pub format: String,
    pub version: u32,
    /// Name of the scene file the dataset was rendered from.
    pub scene: String,
    pub seed: u64,
    /// tofpipe version that wrote it.
    pub generator: String,
    /// The effective ring profile (every value, defaults and overrides
    /// included), as the simulator's profile serialises.
    pub profile: serde_json::Value,
    pub camera: OmniCamera,
    /// The laser plane z = `baseline_m` in the sensor frame (m).
    pub baseline_m: f64,
    /// EXR channels present in every frame.
    pub channels: Vec<String>,
    /// Numeric codes of `gt.label`.
    pub labels: BTreeMap<String, u8>,
    pub frames: Vec<RingFrameMeta>,
}

/// A ring dataset folder opened for reading.
#[derive(Debug, Clone)]
pub struct RingDataset {
    pub dir: PathBuf,
    pub meta: RingDatasetMeta,
}

impl RingDataset {
    /// Opens `dir/dataset.json` and checks it (module docs).
    pub fn open(dir: &Path) -> Result<RingDataset> {
        let path = dir.join("dataset.json");
        if !path.is_file() {
            return Err(CoreError::NotFound { path, message: format!("no dataset.json: {} is not a ring dataset folder", dir.display()) });
        }
        let text = std::fs::read_to_string(&path).map_err(|e| CoreError::Io { path: path.clone(), source: e })?;
        let meta = parse_meta(&text, &path)?;
        Ok(RingDataset { dir: dir.to_path_buf(), meta })
    }

    pub fn len(&self) -> usize {
        self.meta.frames.len()
    }

    pub fn is_empty(&self) -> bool {
        self.meta.frames.is_empty()
    }

    pub fn camera(&self) -> &OmniCamera {
        &self.meta.camera
    }

    /// The path of frame `i`'s EXR (position in `frames`).
    pub fn frame_path(&self, i: usize) -> Option<PathBuf> {
        self.meta.frames.get(i).map(|m| self.dir.join(&m.file))
    }

    /// Reads frame `i` (position in `frames`) and checks its size and
    /// channels against `dataset.json`.
    pub fn frame(&self, i: usize) -> Result<Frame> {
        let json = self.dir.join("dataset.json");
        let meta = self.meta.frames.get(i).ok_or_else(|| CoreError::Invalid {
            path: json.clone(),
            message: format!("frame {i} out of range (dataset has {})", self.len()),
        })?;
        let frame = crate::dataset::read_listed_frame(&self.dir, i, &meta.file, self.meta.camera.width, self.meta.camera.height)?;
        let path = self.dir.join(&meta.file);
        for c in &self.meta.channels {
            if frame.get(c).is_none() {
                return Err(CoreError::FrameChannel {
                    path,
                    channel: c.clone(),
                    available: frame.channel_names().map(String::from).collect(),
                });
            }
        }
        Ok(frame)
    }
}

/// Parses and checks the text of a ring `dataset.json`; `path` names it in
/// errors.
pub fn parse_meta(text: &str, path: &Path) -> Result<RingDatasetMeta> {
    let at = |field: &str, message: String| CoreError::Field {
        path: path.to_path_buf(),
        line: json_line_of(text, field),
        field: field.to_string(),
        message,
    };
    let value: serde_json::Value = serde_json::from_str(text).map_err(|e| json_error(text, path, &e))?;
    match value.get("format") {
        Some(serde_json::Value::String(f)) if f == FORMAT => {}
        Some(f) => return Err(at("format", format!("{f} is not {FORMAT:?}: not a tofpipe ring dataset"))),
        None => return Err(at("format", format!("missing: not a tofpipe ring dataset (expected \"format\": {FORMAT:?})"))),
    }
    match value.get("version").and_then(|v| v.as_u64()) {
        Some(v) if (1..=VERSION as u64).contains(&v) => {}
        Some(v) if v > VERSION as u64 => return Err(at("version", format!("{v} is newer than this build reads (up to {VERSION})"))),
        _ => {
            let shown = value.get("version").map_or("missing".to_string(), |v| format!("{v} is not a version number"));
            return Err(at("version", format!("{shown} (expected a whole number from 1 to {VERSION})")));
        }
    }
    let meta: RingDatasetMeta = serde_json::from_str(text).map_err(|e| json_error(text, path, &e))?;
    check(&meta).map_err(|(field, message)| at(&field, message))?;
    Ok(meta)
}

/// The value checks of the module table: `(field, message)` of the first
/// that fails.
fn check(meta: &RingDatasetMeta) -> std::result::Result<(), (String, String)> {
    meta.camera.validate().map_err(|e| ("camera".to_string(), e.to_string()))?;
    let b = meta.baseline_m;
    if !b.is_finite() || b == 0.0 || b.abs() > MAX_BASELINE_M {
        return Err((
            "baseline_m".into(),
            format!("{} is not a baseline; valid: [-{MAX_BASELINE_M}, {MAX_BASELINE_M}] m, not 0", fmt_num(b)),
        ));
    }
    for (i, f) in meta.frames.iter().enumerate() {
        let field = |k: &str| format!("frames[{i}].{k}");
        let inside = Path::new(&f.file).components().all(|c| matches!(c, std::path::Component::Normal(_)));
        if f.file.is_empty() || !inside {
            return Err((field("file"), format!("{:?} is not a path inside the dataset folder (e.g. \"frames/000000.exr\")", f.file)));
        }
        if !f.time_s.is_finite() {
            return Err((field("time_s"), format!("{} is not a finite number", fmt_num(f.time_s))));
        }
        if !(f.odometry_m.is_finite() && f.odometry_m >= 0.0) {
            return Err((field("odometry_m"), format!("{} is not a distance (finite, >= 0)", fmt_num(f.odometry_m))));
        }
        let q = f.pose.rotation();
        if !(q.is_finite() && (q.length() - 1.0).abs() <= UNIT_QUATERNION_TOLERANCE && f.pose.position().is_finite()) {
            return Err((field("pose"), "position must be finite and rotation_xyzw a unit quaternion".into()));
        }
        for (j, p) in f.truth.cross_section.iter().enumerate() {
            if let Some(k) = p.iter().position(|v| !v.is_finite()) {
                return Err((field(&format!("truth.cross_section[{j}][{k}]")), format!("{} is not a finite number", fmt_num(p[k]))));
            }
        }
        if f.truth.missed > f.truth.rays || f.truth.cross_section.len() != f.truth.rays - f.truth.missed {
            return Err((
                field("truth.missed"),
                format!(
                    "{} rays, {} missed, but {} points in cross_section (expected rays - missed)",
                    f.truth.rays,
                    f.truth.missed,
                    f.truth.cross_section.len()
                ),
            ));
        }
        let positive = |k: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err((field(&format!("truth.nominal.{k}")), format!("{} is not > 0", fmt_num(v))))
            }
        };
        match f.truth.nominal {
            Some(Nominal::Circle { radius_m }) => positive("radius_m", radius_m)?,
            Some(Nominal::Rect { width_m, height_m }) => {
                positive("width_m", width_m)?;
                positive("height_m", height_m)?;
            }
            None => {}
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn meta() -> RingDatasetMeta {
        RingDatasetMeta {
            format: FORMAT.into(),
            version: VERSION,
            scene: "s.toml".into(),
            seed: 1,
            generator: "test".into(),
            profile: serde_json::json!({"name": "asodvs"}),
            camera: OmniCamera::asodvs(),
            baseline_m: 0.076,
            channels: channels::ALL.iter().map(|s| s.to_string()).collect(),
            labels: BTreeMap::new(),
            frames: vec![RingFrameMeta {
                index: 0,
                file: "frames/000000.exr".into(),
                time_s: 0.0,
                pose: Pose { position: [0.0; 3], rotation_xyzw: [0.0, 0.0, 0.0, 1.0] },
                odometry_m: 0.0,
                truth: RingTruth {
                    run: "main".into(),
                    cross_section: vec![[0.2, 0.0], [0.0, 0.2], [-0.2, 0.0]],
                    rays: 4,
                    missed: 1,
                    nominal: Some(Nominal::Circle { radius_m: 0.2 }),
                    deformations: vec![DeformationTruth::Ovality { pipe: "main".into(), ovality: 0.05, axis_deg: 0.0 }],
                },
            }],
        }
    }

    fn write(dir: &Path, text: &str) {
        std::fs::write(dir.join("dataset.json"), text).unwrap();
    }

    fn open_err(text: &str) -> String {
        let d = tempfile::tempdir().unwrap();
        write(d.path(), text);
        RingDataset::open(d.path()).unwrap_err().to_string()
    }

    #[test]
    fn round_trip_and_frame_read() {
        let d = tempfile::tempdir().unwrap();
        let m = meta();
        write(d.path(), &serde_json::to_string_pretty(&m).unwrap());
        let ds = RingDataset::open(d.path()).unwrap();
        assert_eq!(ds.meta, m);
        // Missing frame file: named with its entry.
        let e = ds.frame(0).unwrap_err().to_string();
        assert!(e.contains("000000.exr") && e.contains("no such frame file") && e.contains("frames[0].file"), "{e}");
        // A frame of the wrong size.
        std::fs::create_dir(d.path().join("frames")).unwrap();
        let mut f = Frame::new(4, 3);
        for c in channels::ALL {
            f.insert(c, vec![0.0; 12]).unwrap();
        }
        f.write_exr(&d.path().join("frames/000000.exr")).unwrap();
        let e = ds.frame(0).unwrap_err().to_string();
        assert!(e.contains("frame is 4 x 3 pixels, but the camera"), "{e}");
        // Out of range index.
        assert!(ds.frame(5).unwrap_err().to_string().contains("frame 5 out of range (dataset has 1)"));
    }

    #[test]
    fn missing_channel_is_named() {
        let d = tempfile::tempdir().unwrap();
        let mut m = meta();
        m.camera.width = 4;
        m.camera.height = 3;
        // A 4 x 3 camera cannot hold the annulus (open would refuse it): the
        // frame check alone, on a dataset made in code.
        let ds = RingDataset { dir: d.path().to_path_buf(), meta: m };
        std::fs::create_dir(d.path().join("frames")).unwrap();
        let mut f = Frame::new(4, 3);
        f.insert(channels::LASER, vec![0.0; 12]).unwrap();
        f.write_exr(&d.path().join("frames/000000.exr")).unwrap();
        let e = ds.frame(0).unwrap_err().to_string();
        assert!(e.contains("no channel `texture`") && e.contains("laser"), "{e}");
    }

    #[test]
    fn wrong_format_newer_version_and_bad_values_name_the_field() {
        let good = serde_json::to_string_pretty(&meta()).unwrap();
        let e = open_err(&good.replace("\"tofpipe-ring-dataset\"", "\"tofpipe-dataset\""));
        assert!(e.contains("dataset.json:2: format: \"tofpipe-dataset\" is not \"tofpipe-ring-dataset\""), "{e}");
        let e = open_err(&good.replace("\"version\": 1,", "\"version\": 2,"));
        assert!(e.contains("dataset.json:3: version: 2 is newer than this build reads (up to 1)"), "{e}");
        let e = open_err(&good.replace("\"version\": 1,", "\"version\": 0,"));
        assert!(e.contains("dataset.json:3: version: 0 is not a version number (expected a whole number from 1 to 1)"), "{e}");
        let e = open_err(&good.replace("\"baseline_m\": 0.076", "\"baseline_m\": 76.0"));
        assert!(e.contains("baseline_m: 76 is not a baseline"), "{e}");
        let e = open_err(&good.replace("\"odometry_m\": 0.0", "\"odometry_m\": -1.0"));
        assert!(e.contains("frames[0].odometry_m: -1 is not a distance"), "{e}");
        let e = open_err(&good.replace("\"frames/000000.exr\"", "\"../x.exr\""));
        assert!(e.contains("frames[0].file"), "{e}");
        let e = open_err(&good.replace("\"missed\": 1", "\"missed\": 0"));
        assert!(e.contains("frames[0].truth.missed: 4 rays, 0 missed, but 3 points"), "{e}");
        let e = open_err(&good.replace("\"radius_m\": 0.2", "\"radius_m\": -0.2"));
        assert!(e.contains("frames[0].truth.nominal.radius_m: -0.2 is not > 0"), "{e}");
        // An unknown key is an error with its line.
        let e = open_err(&good.replace("\"seed\": 1,", "\"seed\": 1,\n  \"sead\": 2,"));
        assert!(e.contains("dataset.json:") && e.contains("sead"), "{e}");
        // Not JSON at all.
        let e = open_err("{ nope");
        assert!(e.contains("dataset.json"), "{e}");
        // No dataset.json.
        let d = tempfile::tempdir().unwrap();
        let e = RingDataset::open(d.path()).unwrap_err().to_string();
        assert!(e.contains("no dataset.json"), "{e}");
    }
}
