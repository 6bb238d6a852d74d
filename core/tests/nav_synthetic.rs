//! The navigation pipeline on analytic frames (ray-cast cylinders with a
//! branch opening, `tofpipe_core::synth`), and on bad frames.

use glam::DVec3;
use std::f64::consts::PI;
use tofpipe_core::camera::CameraModel;
use tofpipe_core::config::NavConfig;
use tofpipe_core::fit::{ModelKind, PipeModel};
use tofpipe_core::nav::Navigator;
use tofpipe_core::pipe::PipeAxis;
use tofpipe_core::synth::{Branch, SynthScene};

fn camera() -> CameraModel {
    CameraModel::centred(176, 144, 8e-3, 40e-6)
}

/// A 0.40 m pipe slightly off the camera axis, with (optionally) a T branch
/// of the same radius whose centre line leaves the axis at `hc` towards
/// side angle `theta` (0 left, pi right): its opening's near edge is at
/// h = hc - 0.2.
fn scene(hc: Option<f64>, theta: f64) -> SynthScene {
    let axis = PipeAxis { x0: 0.02, y0: -0.015, x1: 0.035, y1: -0.005, r: 0.2 };
    let mut s = SynthScene { pipe: PipeModel::cylinder(axis), branch: None, end_wall_h: None, albedo: 0.5 };
    if let Some(hc) = hc {
        let u = axis.direction();
        let left = (DVec3::NEG_X - u * u.x).normalize();
        let up = u.cross(left);
        s.branch = Some(Branch {
            origin: axis.origin() + u * hc,
            direction: left * theta.cos() + up * theta.sin(),
            radius: 0.2,
        });
    }
    s
}

#[test]
fn straight_pipe_fit_is_the_truth_and_a_cylinder() {
    let cam = camera();
    let s = scene(None, 0.0);
    let f = s.render(&cam);
    let mut nav = Navigator::new(&cam, NavConfig::default()).unwrap();
    let out = nav.process(&f, 0, 0.0).unwrap().detections;
    let m = out.model.as_ref().unwrap_or_else(|| panic!("{:?}", out.fit_failure));
    assert_eq!(m.kind, ModelKind::Cone);
    let t = s.pipe.axis;
    // Exact data: the simplex stops at 0.05 mm; allow 1 mm.
    for (a, b) in [(m.x0, t.x0), (m.y0, t.y0), (m.x1, t.x1), (m.y1, t.y1), (m.r, t.r)] {
        assert!((a - b).abs() < 1e-3, "{m:?}");
    }
    assert!(m.steepness.abs() < 1e-3, "{}", m.steepness);
    assert!(out.landmarks.is_empty());
    assert_eq!(out.blobs, 0);
}

#[test]
fn t_openings_left_and_right_are_landmarks_at_their_near_edge() {
    let cam = camera();
    for (theta, name) in [(PI, "right"), (0.0, "left")] {
        for hc in [1.0, 1.2, 1.4, 1.6] {
            let s = scene(Some(hc), theta);
            let f = s.render(&cam);
            let mut nav = Navigator::new(&cam, NavConfig::default()).unwrap();
            let out = nav.process(&f, 0, 0.0).unwrap().detections;
            assert!(out.model.is_some(), "{name} {hc}: {:?}", out.fit_failure);
            assert_eq!(out.landmarks.len(), 1, "{name} {hc}: {out:#?}");
            let l = &out.landmarks[0];
            // Issue 5: range error at most 3 cm.
            assert!((l.distance_m - (hc - 0.2)).abs() < 0.03, "{name} {hc}: {l:?}");
            let dth = tofpipe_core::track::angle_diff(l.theta_rad, theta);
            // The nearest point of a T opening is on its centre line, but
            // the edge stays within 1.3 cm of its minimum h over +-20
            // degrees, less than a pixel's footprint on the wall (2.6 cm at
            // 1 m, 5.6 cm at 1.5 m), so the lowest pixel can sit anywhere
            // there. What must hold is the tracking gate (23 degrees).
            assert!(dth.abs() < 23f64.to_radians(), "{name} {hc}: theta {}", l.theta_rad);
        }
    }
}

