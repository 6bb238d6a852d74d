//! The frame `tofpipe fit` works on: one frame of a dataset, a MESA folder
//! or a measured recording's sidecar, its camera, and its calibration
//! (stage 2 lookup table, stage 3 known plane) applied.

use crate::error::{EvalError, Result};
use glam::DVec3;
use std::path::{Path, PathBuf};
use tofpipe_core::CoreError;
use tofpipe_core::calibration::RangeCalibration;
use tofpipe_core::camera::CameraModel;
use tofpipe_core::dataset::FrameTruth;
use tofpipe_core::frame::channels;
use tofpipe_core::known_plane::{KnownPlaneCorrection, KnownPlaneSettings};
use tofpipe_core::measured::MeasuredRecording;
use tofpipe_core::plane::Plane;
use tofpipe_core::recording::{FrameSource, Recording};

/// One frame ready to fit.
pub struct FitFrame {
    pub camera: CameraModel,
    pub range: Vec<f32>,
    pub amplitude: Vec<f32>,
    /// The frame's truth (datasets only).
    pub truth: Option<FrameTruth>,
    /// What was read, in words.
    pub source: String,
    /// The frame's file.
    pub path: PathBuf,
}

/// Where the known plane of stage 3 comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum KnownPlane {
    /// A plane object of the dataset's truth, by id.
    Object(String),
    /// `n . p + d = 0` in the camera frame.
    Plane(Plane),
}

impl KnownPlane {
    /// `OBJECT_ID` or `NX,NY,NZ,D`.
    pub fn parse(s: &str) -> Result<KnownPlane> {
        let parts: Vec<&str> = s.split(',').collect();
        if parts.len() == 4 {
            let v: Vec<f64> =
                parts.iter().map(|p| p.trim().parse::<f64>()).collect::<std::result::Result<_, _>>().map_err(|_| {
                    EvalError::input(format!("--known-plane {s}"), "expected NX,NY,NZ,D (numbers) or the id of a plane object")
                })?;
            let n = DVec3::new(v[0], v[1], v[2]);
            let point = -n.normalize_or_zero() * (v[3] / n.length().max(f64::MIN_POSITIVE));
            return Plane::from_normal_point(n, point)
                .map(KnownPlane::Plane)
                .ok_or_else(|| EvalError::input(format!("--known-plane {s}"), "the normal must be non-zero and every value finite"));
        }
        if s.trim().is_empty() {
            return Err(EvalError::input("--known-plane", "expected NX,NY,NZ,D or the id of a plane object of the dataset's truth"));
        }
        Ok(KnownPlane::Object(s.trim().to_string()))
    }

    /// The plane in the camera frame of `truth`'s frame.
    pub fn resolve(&self, truth: Option<&FrameTruth>, path: &Path) -> Result<Plane> {
        match self {
            KnownPlane::Plane(p) => Ok(*p),
            KnownPlane::Object(id) => {
                let Some(t) = truth else {
                    return Err(EvalError::input(
                        format!("--known-plane {id}"),
                        "an object id needs a dataset with truth; give NX,NY,NZ,D instead",
                    ));
                };
                let o = t.objects.iter().find(|o| &o.id == id).ok_or_else(|| {
                    let known: Vec<&str> = t.objects.iter().filter(|o| o.kind == "plane").map(|o| o.id.as_str()).collect();
                    EvalError::input(
                        format!("--known-plane {id}"),
                        format!("{} has no object {id:?} in its truth (plane objects: {})", path.display(), known.join(", ")),
                    )
                })?;
                if o.kind != "plane" {
                    return Err(EvalError::input(format!("--known-plane {id}"), format!("object {id:?} is a {}, not a plane", o.kind)));
                }
                Plane::from_normal_point(DVec3::from_array(o.axes[2]), DVec3::from_array(o.centre_m))
                    .ok_or_else(|| EvalError::input(format!("--known-plane {id}"), "the object's plane is degenerate"))
            }
        }
    }
}

/// Reads frame `frame` of `data` (a dataset folder, a MESA folder, or a
/// measured recording's sidecar `.toml`, its arrays in `data_dir` or
/// beside it). `camera` gives the lens where the recording has none.
pub fn read(data: &Path, frame: usize, data_dir: Option<&Path>, camera: Option<&CameraModel>) -> Result<FitFrame> {
    if data.is_file() {
        let rec = match data_dir {
            Some(d) => MeasuredRecording::open_with_data(data, d),
            None => MeasuredRecording::open(data),
        }
        .map_err(CoreError::from)?;
        if frame >= rec.len() {
            return Err(EvalError::input(format!("--frame {frame}"), format!("{} has {} frames", data.display(), rec.len())));
        }
        let f = rec.frame(frame).map_err(CoreError::from)?;
        let cam = match (rec.camera(), camera) {
            (Some(c), _) => c.clone(),
            (None, Some(c)) => c.clone(),
            (None, None) => {
                return Err(EvalError::input(
                    format!("--data {}", data.display()),
                    "the recording has no lens ([camera] in its sidecar): give --camera PROFILE (e.g. mlx75027) for its pixel rays",
                ));
            }
        };
        if (cam.width, cam.height) != (rec.width(), rec.height()) {
            return Err(EvalError::input(
                "--camera",
                format!("the camera is {} x {} but {} is {} x {}", cam.width, cam.height, data.display(), rec.width(), rec.height()),
            ));
        }
        return Ok(FitFrame {
            camera: cam,
            range: f.channel(channels::RANGE)?.to_vec(),
            amplitude: f.channel(channels::AMPLITUDE)?.to_vec(),
            truth: None,
            source: format!("measured recording {} frame {frame}", data.display()),
            path: data.to_path_buf(),
        });
    }
    let rec = Recording::open(data)?;
    let n = match &rec {
        Recording::Dataset(d) => d.len(),
        Recording::Mesa(m) => m.len(),
    };
    if frame >= n {
        return Err(EvalError::input(
            format!("--frame {frame}"),
            format!("{} has {n} frames (0..{})", data.display(), n.saturating_sub(1)),
        ));
    }
    let f = match &rec {
        Recording::Dataset(d) => d.read_frame(frame)?,
        Recording::Mesa(m) => m.read_frame(frame)?,
    };
    let path = match &rec {
        Recording::Dataset(d) => d.frame_info(frame).map(|i| i.path),
        Recording::Mesa(m) => m.frame_info(frame).map(|i| i.path),
    }
    .unwrap_or_else(|| data.to_path_buf());
    tofpipe_core::recording::require_channels(&f, &path, &[channels::RANGE, channels::AMPLITUDE])?;
    let truth = rec.dataset().and_then(|d| d.meta.frames.get(frame)).map(|m| m.truth.clone());
    Ok(FitFrame {
        camera: rec.camera(),
        range: f.channel(channels::RANGE)?.to_vec(),
        amplitude: f.channel(channels::AMPLITUDE)?.to_vec(),
        truth,
        source: format!("{} frame {frame}", rec.describe()),
        path,
    })
}

/// Applies a calibration file: a stage-1 lens (its pixel rays replace the
/// frame's camera) or a stage-2 range map; refused when it was made for
/// another sensor size.
pub fn apply_calibration(frame: &mut FitFrame, cal_path: &Path) -> Result<()> {
    let same_sensor = |size: (usize, usize)| -> Result<()> {
        if size == (frame.camera.width, frame.camera.height) {
            return Ok(());
        }
        Err(EvalError::Core(CoreError::Invalid {
            path: cal_path.to_path_buf(),
            message: format!(
                "width, height = {} x {}: this calibration is for another sensor; the frame {} is {} x {}",
                size.0,
                size.1,
                frame.path.display(),
                frame.camera.width,
                frame.camera.height
            ),
        }))
    };
    if tofpipe_core::intrinsics::format_of(cal_path)? == tofpipe_core::intrinsics::FORMAT {
        let cal = tofpipe_core::intrinsics::IntrinsicsCalibration::load(cal_path)?;
        same_sensor((cal.width, cal.height))?;
        frame.camera = cal.camera();
        return Ok(());
    }
    let cal = RangeCalibration::load(cal_path)?;
    same_sensor((cal.width, cal.height))?;
    cal.apply(&mut frame.range)?;
    Ok(())
}

/// Stage 3: corrects the frame onto the known plane; the correction found.
pub fn apply_known_plane(frame: &mut FitFrame, known: &KnownPlane) -> Result<KnownPlaneCorrection> {
    let plane = known.resolve(frame.truth.as_ref(), &frame.path)?;
    let rays = frame.camera.pixel_rays();
    let c = KnownPlaneCorrection::fit(&rays, &frame.range, &plane, &KnownPlaneSettings::default())
        .map_err(|e| EvalError::input(format!("--known-plane on {}", frame.path.display()), e.to_string()))?;
    c.apply(&rays, &mut frame.range).map_err(|e| EvalError::input("--known-plane", e.to_string()))?;
    Ok(c)
}
