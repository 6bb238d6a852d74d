//! A twin derived from the frames themselves, for a recording without
//! poses: `--twin pipe:DIAMETER`. The camera stood still in a straight
//! pipe of the given (nominal) diameter; where the pipe's axis lies in the
//! camera frame comes from the navigation's cylinder fit (M-SAC cost,
//! simplex) on the per-pixel median of the training frames, refitted
//! [`REFITS`] times to the ranges less what the starting profile itself
//! does to the wall at the pose found. The twin is
//! that pipe, open at both ends, 1 m behind the camera and 8 m ahead, with
//! the camera at its fitted offset and tilt, one pose per frame.
//!
//! Only the axis is fitted, never the radius: a fitted radius would
//! absorb what a range offset or a wiggle does to the wall, and the cause
//! would then be lost in the twin. The diameter must be known.
//!
//! World frame of the twin: the camera at the origin looking along +x
//! with +z up, so a camera-frame vector `(x right, y down, z forward)` is
//! `(z, -x, -y)` in the world.

use crate::error::{EvalError, Result};
use glam::DVec3;
use std::fmt::Write as _;
use tofpipe_core::camera::CameraModel;
use tofpipe_core::fit::{FitPoints, FitSettings, ModelKind, PipeModel};

/// Fits of the axis after the first, each to the ranges less the starting
/// profile's own distortion at the previous fit's pose.
pub const REFITS: usize = 3;

/// `--twin pipe:DIAMETER`: the diameter in metres, or `None` for any
/// other `--twin`.
pub fn parse(spec: &str) -> Option<Result<f64>> {
    let d = spec.strip_prefix("pipe:")?;
    Some(match d.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && (0.05..=5.0).contains(&v) => Ok(v),
        _ => Err(EvalError::input(format!("--twin {spec}"), "give the pipe's inner diameter in metres, 0.05 to 5: pipe:0.40")),
    })
}

/// The fitted axis: a point at camera z = 0 and the unit direction, in
/// the camera frame, with the fit's figures.
#[derive(Debug, Clone, Copy)]
pub struct Axis {
    pub point: DVec3,
    pub direction: DVec3,
    pub points: usize,
    pub inliers: usize,
    /// The fitted radius (not used by the twin; reported).
    pub fitted_radius_m: f64,
}

/// Fits the pipe's axis to one frame (range along each pixel's ray, m;
/// amplitude in the navigation's gate units): a cylinder through the
/// points nearer than 1.5 m above the gate, started on the optical axis
/// at the nominal radius.
pub fn fit_axis(range: &[f32], amplitude: &[f32], cam: &CameraModel, gate: f64, radius_m: f64) -> Result<Axis> {
    let cfg = tofpipe_core::config::NavConfig::default();
    let mut pts = FitPoints::with_capacity(range.len());
    for (i, (&r, &a)) in range.iter().zip(amplitude).enumerate() {
        if !(r.is_finite() && r > 0.0 && (r as f64) < cfg.gating.fit_max_range_m && a.is_finite() && a as f64 >= gate) {
            continue;
        }
        pts.push(cam.pixel_ray(i % cam.width, i / cam.width) * r as f64);
    }
    let mut s = FitSettings::from_config(&cfg.fit);
    // A pipe of another diameter than the nominal one is what this twin
    // must be able to reject, not what the fit must refuse.
    s.min_radius_m = 0.2 * radius_m;
    s.max_radius_m = 5.0 * radius_m;
    let f = tofpipe_core::fit::fit(&pts, ModelKind::Cylinder, &PipeModel::on_camera_axis(radius_m), 0.02, &s)
        .map_err(|e| EvalError::TwinMismatch(format!("no pipe could be fitted to the frames: {e}")))?;
    let a = f.model.axis;
    let p0 = DVec3::new(a.x0, a.y0, 0.0);
    let dir = (DVec3::new(a.x1, a.y1, 1.0) - p0).normalize();
    Ok(Axis { point: p0, direction: dir, points: pts.len(), inliers: f.inliers, fitted_radius_m: a.r })
}

fn world(v: DVec3) -> DVec3 {
    DVec3::new(v.z, -v.x, -v.y)
}

/// The twin's scene text: the pipe around `axis`, `frames` poses of the
/// camera at the origin.
pub fn scene_text(axis: &Axis, diameter_m: f64, frames: usize, source: &str) -> String {
    let (q, d) = (world(axis.point), world(axis.direction));
    let a = q - d;
    let b = q + 8.0 * d;
    let v = |p: DVec3| format!("[{:.6}, {:.6}, {:.6}]", p.x, p.y, p.z);
    let mut s = String::new();
    let _ = writeln!(s, "# The twin of {source}, derived from its frames by tofpipe diagnose --twin pipe:{diameter_m}:");
    let _ = writeln!(s, "# a straight pipe whose axis is the cylinder fitted to the frames (fitted radius {:.4} m,", axis.fitted_radius_m);
    let _ = writeln!(s, "# {} of {} points inliers), at the nominal diameter; the camera at the origin.", axis.inliers, axis.points);
    let _ = writeln!(s, "format = \"tofpipe-scene\"\nversion = 1\nname = \"derived_twin\"\nseed = 1\n");
    let _ = writeln!(s, "[defaults]\ndiameter_m = {diameter_m}\nalbedo = 0.5\n");
    let _ = writeln!(s, "[[nodes]]\nid = \"behind\"\nposition = {}\nend = \"open\"\n", v(a));
    let _ = writeln!(s, "[[nodes]]\nid = \"ahead\"\nposition = {}\nend = \"open\"\n", v(b));
    let _ = writeln!(s, "[[pipes]]\nid = \"pipe\"\nfrom = \"behind\"\nto = \"ahead\"\n");
    let _ = writeln!(s, "[trajectory]");
    for i in 0..frames {
        let _ = writeln!(
            s,
            "[[trajectory.poses]]\nposition = [0.0, 0.0, 0.0]\nlook_at = [1.0, 0.0, 0.0]\nup = [0.0, 0.0, 1.0]\ntime_s = {}\n",
            i as f64
        );
    }
    s
}

/// Loads a recording with a twin derived from its frames (module docs)
/// and renders its baseline; the twin's scene is written as
/// `DIR/twin.toml` with the diagnosis.
pub fn load(
    opts: &super::Options,
    rec: super::recording::Recorded,
    diameter_m: f64,
    bar: &indicatif::ProgressBar,
) -> Result<(super::data::Twin, super::data::Data)> {
    let mut start = tofpipe_sim::profile::CameraProfile::load(&opts.camera, &opts.sets)?;
    let (pw, ph) = (start.optics.width, start.optics.height);
    if (rec.width, rec.height) != (pw, ph) {
        return Err(EvalError::input(
            format!("--camera {}", opts.camera),
            format!(
                "the profile's frames are {pw} x {ph} pixels, the recording's {} x {}: a twin needs the measured camera's own profile",
                rec.width, rec.height
            ),
        ));
    }
    if let Some(f) = rec.modulation_hz {
        start.modulation_hz = f;
    }
    let n = rec.frames.len();
    let (train, held) = opts.holdout.split_min(n, 2)?;
    bar.set_message("fitting the pipe to the frames");
    let range = median_frame(&train.iter().map(|&i| rec.frames[i].range.as_slice()).collect::<Vec<_>>());
    let amplitude = median_frame(&train.iter().map(|&i| rec.frames[i].amplitude.as_slice()).collect::<Vec<_>>());
    let gate = if start.sensor.confidence.enabled { start.sensor.confidence.min_amplitude_counts } else { 0.0 };
    let cam = start.camera();
    let source = rec.path.display().to_string();
    let mut axis = fit_axis(&range, &amplitude, &cam, gate, diameter_m / 2.0)?;
    // The starting profile's own distortions of the wall (fixed pattern,
    // wiggling, scattering, multipath) bend the cloud the cylinder is fitted
    // to, and with it the axis. Render the twin at the fitted pose through
    // the baseline and through the bare geometry, take their difference
    // off the measured ranges, and fit again.
    let mut geometry = start.clone();
    geometry.sensor = Default::default();
    let mut baseline = start.clone();
    baseline.sensor.noise.enabled = false;
    for _ in 0..REFITS {
        let text = scene_text(&axis, diameter_m, 1, &source);
        let scene = tofpipe_sim::scene::Scene::parse(&text, std::path::Path::new("twin.toml"))?;
        let render = |p: &tofpipe_sim::profile::CameraProfile| -> Result<Vec<f32>> {
            let f = tofpipe_sim::render::Renderer::new(&scene, p.clone())?.render(0, super::data::TWIN_SEED)?.frame;
            Ok(f.channel(tofpipe_core::frame::channels::RANGE)?.to_vec())
        };
        let (model, bare) = (render(&baseline)?, render(&geometry)?);
        let corrected: Vec<f32> = range
            .iter()
            .zip(model.iter().zip(&bare))
            .map(|(&r, (&m, &b))| if m.is_finite() && b.is_finite() && m > 0.0 && b > 0.0 { r - (m - b) } else { r })
            .collect();
        axis = fit_axis(&corrected, &amplitude, &cam, gate, diameter_m / 2.0)?;
    }
    let text = scene_text(&axis, diameter_m, n, &source);
    let scene_path = match &opts.out {
        Some(out) => out.join("twin.toml"),
        None => std::path::PathBuf::from(format!("twin derived from {} (pipe:{diameter_m})", rec.path.display())),
    };
    let scene = tofpipe_sim::scene::Scene::parse(&text, &scene_path)?;
    let twin = super::data::own_poses_twin(scene, scene_path, text, start, n);
    let times = (0..n).map(|i| i as f64).collect();
    super::data::baseline_data(twin, rec.frames, times, vec![(0..n).collect()], train, held, bar)
}

/// The per-pixel median of `frames` (NaN where none is finite).
pub fn median_frame(frames: &[&[f32]]) -> Vec<f32> {
    let n = frames.first().map_or(0, |f| f.len());
    (0..n)
        .map(|i| {
            let mut v: Vec<f32> = frames.iter().map(|f| f[i]).filter(|x| x.is_finite()).collect();
            if v.is_empty() {
                return f32::NAN;
            }
            v.sort_by(f32::total_cmp);
            v[v.len() / 2]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_spec_takes_a_diameter_and_names_what_is_valid() {
        assert_eq!(parse("pipe:0.40").unwrap().unwrap(), 0.40);
        assert!(parse("scene.toml").is_none());
        let e = parse("pipe:wide").unwrap().unwrap_err().to_string();
        assert!(e.contains("pipe:0.40"), "{e}");
        assert!(parse("pipe:0").unwrap().is_err());
    }

    #[test]
    fn camera_vectors_map_to_the_twin_world() {
        // Forward is +x, right is -y, down is -z.
        assert_eq!(world(DVec3::Z), DVec3::X);
        assert_eq!(world(DVec3::X), -DVec3::Y);
        assert_eq!(world(DVec3::Y), -DVec3::Z);
    }
}
