//! The measurements behind the grasping paper's observations, on frames
//! rendered in memory: primitive fits on an object's own pixels, board
//! planes, the calibrations, and the two recognition modes.
//!
//! Every fit runs on the sensor's range after the grasping paper's
//! jump-edge filter ([`crate::fit_cmd::points_of`]); "an object's pixels"
//! are those whose `gt.object` names it, so the figures measure what the
//! camera model does to a shape, not how well a segmentation finds it
//! (the recognition modes are measured separately, [`recognition`]).

use crate::error::{EvalError, Result};
use crate::fit_cmd::{self, ManualKind, ManualRequest};
use glam::DVec3;
use tofpipe_core::calibration::RangeCalibration;
use tofpipe_core::dataset::{FrameTruth, ObjectTruth};
use tofpipe_core::frame::channels;
use tofpipe_core::known_plane::{KnownPlaneCorrection, KnownPlaneSettings};
use tofpipe_core::plane::{Plane, PlaneFitSettings, fit_plane_robust};
use tofpipe_core::primitives::auto::{AutoSettings, find_primitives};
use tofpipe_core::primitives::{FitSettings, Primitive, fit_cylinder, fit_sphere};
use tofpipe_sim::profile::CameraProfile;
use tofpipe_sim::render::Renderer;
use tofpipe_sim::scene::Scene;

/// The noise level the fits assume (m): the SR3000/SR4000 repeatability
/// of a few millimetres (shared/notes/sr3000.md), as the fits' default.
pub const SIGMA_M: f64 = 0.004;

/// One rendered frame: range, object index, truth.
pub struct Shot {
    pub range: Vec<f32>,
    pub object: Vec<f32>,
    pub truth: FrameTruth,
    pub camera: tofpipe_core::camera::CameraModel,
}

/// Renders every frame of `scene` with `profile`.
pub fn shots(scene: &Scene, profile: &CameraProfile, seed: u64) -> Result<Vec<Shot>> {
    let r = Renderer::new(scene, profile.clone())?;
    (0..r.len())
        .map(|i| {
            let out = r.render(i, seed)?;
            Ok(Shot {
                range: out.frame.channel(channels::RANGE)?.to_vec(),
                object: out.frame.channel(channels::GT_OBJECT)?.to_vec(),
                truth: out.truth,
                camera: r.camera.clone(),
            })
        })
        .collect()
}

/// The object `id` of a frame's truth.
pub fn object<'a>(t: &'a FrameTruth, id: &str) -> Result<&'a ObjectTruth> {
    t.objects
        .iter()
        .find(|o| o.id == id)
        .ok_or_else(|| EvalError::input("diagnose --paper grasping", format!("the scene has no object {id:?}")))
}

/// The filtered points of the pixels of object `index`.
fn object_points(shot: &Shot, range: &[f32], index: usize) -> Vec<DVec3> {
    let (pts, _) = fit_cmd::points_of(&shot.camera, range);
    pts.into_iter().zip(&shot.object).filter(|(p, o)| **o == index as f32 && p.is_finite()).map(|(p, _)| p).collect()
}

/// A cylinder's side: its pixels farther than [`CAP_MARGIN_M`] (along the
/// true axis) from its caps, so that the caps do not enter a side's fit.
fn side_points(shot: &Shot, o: &ObjectTruth) -> Vec<DVec3> {
    let (c, z) = (DVec3::from_array(o.centre_m), DVec3::from_array(o.axes[2]));
    let half = o.height_m.unwrap_or(0.0) / 2.0 - CAP_MARGIN_M;
    object_points(shot, &shot.range, o.index).into_iter().filter(|p| (*p - c).dot(z).abs() < half).collect()
}

/// How far from its caps a cylinder's side pixels must lie (m): more than
/// the few millimetres by which the camera model moves the points.
pub const CAP_MARGIN_M: f64 = 0.01;

/// The radius of a sphere or cylinder fitted to object `id`'s pixels, and
/// (cylinders) the signed lean of its axis towards the camera (degrees:
/// positive when the top leans towards the camera).
pub fn shape_of(shot: &Shot, id: &str) -> Result<(f64, Option<f64>)> {
    let o = object(&shot.truth, id)?;
    let pts = if o.kind == "cylinder" { side_points(shot, o) } else { object_points(shot, &shot.range, o.index) };
    let s = FitSettings { sigma_m: SIGMA_M, ..FitSettings::default() };
    let fail = |e: tofpipe_core::primitives::PrimitiveError| EvalError::input(format!("fit of {id}"), e.to_string());
    match o.kind.as_str() {
        "sphere" => match fit_sphere(&pts, None, &s).map_err(fail)?.primitive {
            Primitive::Sphere(x) => Ok((x.radius, None)),
            _ => Err(EvalError::input(id, "not a sphere")),
        },
        "cylinder" => match fit_cylinder(&pts, None, &s).map_err(fail)?.primitive {
            Primitive::Cylinder(c) => Ok((c.radius, Some(lean_deg(o, c.axis)))),
            _ => Err(EvalError::input(id, "not a cylinder")),
        },
        k => Err(EvalError::input(id, format!("a {k}: no radius"))),
    }
}

/// The signed angle between a fitted axis and the object's true axis, in
/// the vertical plane through the object and the camera: positive when
/// the top leans towards the camera.
pub fn lean_deg(o: &ObjectTruth, fitted: DVec3) -> f64 {
    let up = DVec3::from_array(o.axes[2]);
    let a = if fitted.dot(up) < 0.0 { -fitted } else { fitted };
    // Horizontal direction from the object to the camera (at the origin).
    let to_cam = -DVec3::from_array(o.centre_m);
    let Some(towards) = (to_cam - up * to_cam.dot(up)).try_normalize() else { return 0.0 };
    a.dot(towards).atan2(a.dot(up)).to_degrees()
}

/// A board's plane as measured (robust fit over its pixels) against the
/// true one: the shift along the board's centre ray (m; positive: measured
/// farther) and the tilt between the normals (degrees).
pub fn board(shot: &Shot, id: &str) -> Result<(f64, f64)> {
    let o = object(&shot.truth, id)?;
    let truth = Plane::from_normal_point(DVec3::from_array(o.axes[2]), DVec3::from_array(o.centre_m))
        .ok_or_else(|| EvalError::input(id, "degenerate board"))?;
    let pts = object_points(shot, &shot.range, o.index);
    let fit = fit_plane_robust(&pts, &PlaneFitSettings { inlier_threshold_m: 3.0 * SIGMA_M, ..PlaneFitSettings::default() })
        .map_err(|e| EvalError::input(format!("plane of {id}"), e.to_string()))?;
    let ray = DVec3::from_array(o.centre_m).normalize();
    let (Some(t), Some(m)) = (truth.range_along_ray(ray), fit.plane.range_along_ray(ray)) else {
        return Err(EvalError::input(id, "the board's centre ray misses a plane"));
    };
    Ok((m - t, fit.plane.normal.dot(truth.normal).abs().clamp(0.0, 1.0).acos().to_degrees()))
}

/// Stage 2 from the wall sweep's shots.
pub fn range_calibration(walls: &[Shot], ambiguity_m: f64) -> Result<RangeCalibration> {
    let cam = &walls.first().ok_or_else(|| EvalError::input("wall_sweep", "no frames"))?.camera;
    let truths: Vec<Vec<f32>> = walls
        .iter()
        .map(|s| {
            let rays = s.camera.pixel_rays();
            // The wall's true range: the ray meets its plane.
            let o = &s.truth.objects[0];
            let plane = Plane::from_normal_point(DVec3::from_array(o.axes[2]), DVec3::from_array(o.centre_m));
            rays.iter().map(|u| plane.and_then(|p| p.range_along_ray(*u)).map_or(0.0, |t| t as f32)).collect()
        })
        .collect();
    Ok(RangeCalibration::fit(
        walls.iter().zip(&truths).map(|(s, t)| (s.range.as_slice(), t.as_slice())),
        cam.width,
        cam.height,
        ambiguity_m,
        "diagnose --paper grasping: wall_sweep.toml",
    )?)
}

/// The table board's error after stage 2 (`cal`) and stage 3 (the
/// correction onto the known table): the rms, over the table's pixels, of
/// the distance between the plane fitted to them and the true plane (m;
/// the systematic error the paper's "error less than 5 mm" speaks of, the
/// pixels' own noise left out); and the range after both.
pub fn calibrated(shot: &Shot, cal: Option<&RangeCalibration>, table: &str) -> Result<(f64, Vec<f32>)> {
    let mut range = shot.range.clone();
    if let Some(c) = cal {
        c.apply(&mut range)?;
    }
    let o = object(&shot.truth, table)?;
    let known = Plane::from_normal_point(DVec3::from_array(o.axes[2]), DVec3::from_array(o.centre_m))
        .ok_or_else(|| EvalError::input(table, "degenerate table"))?;
    let rays = shot.camera.pixel_rays();
    let k = KnownPlaneCorrection::fit(&rays, &range, &known, &KnownPlaneSettings::default())
        .map_err(|e| EvalError::input("stage 3", e.to_string()))?;
    k.apply(&rays, &mut range).map_err(|e| EvalError::input("stage 3", e.to_string()))?;
    let pts = object_points(shot, &range, o.index);
    let fit = fit_plane_robust(&pts, &PlaneFitSettings { inlier_threshold_m: 3.0 * SIGMA_M, ..PlaneFitSettings::default() })
        .map_err(|e| EvalError::input("the calibrated table", e.to_string()))?;
    // Each inlier's foot on the fitted plane, against the true plane.
    let feet = fit.inliers.iter().map(|&i| pts[i] - fit.plane.normal * fit.plane.signed_distance(pts[i]));
    let rms = (feet.map(|p| known.signed_distance(p).powi(2)).sum::<f64>() / fit.inliers.len().max(1) as f64).sqrt();
    Ok((rms, range))
}

/// Passes of the grasping paper's median-of-least-span filter (its first
/// filter, section II.C) before the automatic mode. One (assumed): the
/// `sr3000` model's 4-9 mm of noise on the objects otherwise hides a 2-5 cm
/// radius in the mode's 7 x 7 curvature window (no object found); a pass
/// lets it find five of the eight (`tofpipe fit --smooth 1` on the table
/// top), and a second pass rounds the objects' edges away.
pub const AUTO_SMOOTH_PASSES: usize = 1;

/// The recognition modes on a calibrated table-top frame: the mean
/// translation error of the objects the automatic mode finds (and how many
/// of the curved and box objects it finds), and that of the manual mode
/// seeded at each curved object's central pixel with its true radius.
pub fn recognition(shot: &Shot, range: &[f32]) -> Result<((f64, usize, usize), f64)> {
    let (pts, _) = fit_cmd::points_of(&shot.camera, range);
    let (w, h) = (shot.camera.width, shot.camera.height);
    let objects: Vec<&ObjectTruth> = shot.truth.objects.iter().filter(|o| o.kind != "plane" && o.visible_px > 0).collect();
    // The automatic mode sees the range after the paper's first filter too
    // (`tofpipe fit --smooth`), AUTO_SMOOTH_PASSES times.
    let (auto_pts, _) = fit_cmd::points_of(&shot.camera, &fit_cmd::smoothed(range, w, h, AUTO_SMOOTH_PASSES));
    let found = find_primitives(&auto_pts, w, h, &AutoSettings { sigma_m: SIGMA_M, ..AutoSettings::default() })
        .map_err(|e| EvalError::input("automatic mode", e.to_string()))?;
    let mut auto_errs = Vec::new();
    for o in &objects {
        let best = found
            .iter()
            .filter(|f| f.kind() == o.kind)
            .map(|f| fit_cmd::truth::compare(&f.shape, o))
            .filter(|m| m.translation_err_m <= crate::fit_cmd::output::MATCH_MAX_M)
            .min_by(|a, b| a.translation_err_m.total_cmp(&b.translation_err_m));
        if let Some(m) = best {
            auto_errs.push(m.translation_err_m);
        }
    }
    let auto_mean = if auto_errs.is_empty() { f64::NAN } else { auto_errs.iter().sum::<f64>() / auto_errs.len() as f64 };
    let mut manual_errs = Vec::new();
    for o in objects.iter().filter(|o| matches!(o.kind.as_str(), "sphere" | "cylinder" | "cone")) {
        // The object's valid pixel nearest the centroid of its pixels.
        let px: Vec<usize> = (0..shot.object.len()).filter(|&i| shot.object[i] == o.index as f32 && pts[i].is_finite()).collect();
        if px.is_empty() {
            continue;
        }
        let (sx, sy) = px.iter().fold((0.0, 0.0), |(x, y), &i| (x + (i % w) as f64, y + (i / w) as f64));
        let (cx, cy) = (sx / px.len() as f64, sy / px.len() as f64);
        let d = |i: usize| ((i % w) as f64 - cx).hypot((i / w) as f64 - cy);
        let Some(&mid) = px.iter().min_by(|a, b| d(**a).total_cmp(&d(**b))) else { continue };
        let kind = match o.kind.as_str() {
            "sphere" => ManualKind::Sphere,
            "cylinder" => ManualKind::Cylinder,
            _ => ManualKind::Cone,
        };
        // The paper's manual mode holds the shape parameters fixed (its
        // section IV); here at the object's true radius. A cone's shape is
        // fitted.
        let req = ManualRequest {
            kind,
            seed: (mid % w, mid / w),
            position: None,
            fix_shape: kind != ManualKind::Cone,
            radius_m: o.radius_m.unwrap_or(0.05),
            axis: None,
            sigma_m: SIGMA_M,
        };
        if let Ok(f) = fit_cmd::manual(&req, &pts, w, h) {
            manual_errs.push(fit_cmd::truth::compare(&f.shape, o).translation_err_m);
        }
    }
    let manual_mean = if manual_errs.is_empty() { f64::NAN } else { manual_errs.iter().sum::<f64>() / manual_errs.len() as f64 };
    Ok(((auto_mean, auto_errs.len(), objects.len()), manual_mean))
}
