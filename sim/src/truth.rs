//! Per-frame truth: the landmarks ahead in the current pipe run, the
//! obstacles ahead, and the run's axis as the five cylinder parameters of
//! the pipe-navigation paper (Figure 1).
//!
//! Distances are along-axis `h` from the camera's focal plane: the origin is
//! where the run's axis crosses the focal plane (the plane through the
//! camera centre perpendicular to its optical axis), `h` runs along the axis
//! in the direction of travel.
//!
//! * A bend's `distance_m` is `h` of the start of its arc; its `theta` is the
//!   side it turns to.
//! * An opening's `distance_m` is `h` of the nearest point of the curve
//!   where the opening's pipe cuts the wall of the current pipe: for a T seen
//!   from its stem, `L - r` at the sides; for a 45-degree Y seen along the
//!   main pipe, `(1 - sqrt 2) r` before the node. Its `theta` is the side of
//!   the opening's pipe direction.
//!
//! Rect ducts: the pipe axis's radius is the duct's inscribed radius
//! `min(width, height) / 2` ([`crate::network::Run::radius`]); the
//! rectangle itself is [`crate::network::Run::section`], and the wall at
//! any azimuth [`crate::network::Run::wall_distance`]. Deformed pipes keep
//! their nominal radius here.

use crate::network::{Network, NodeKind, STRAIGHT_TOLERANCE_DEG};
use crate::trajectory::CameraPose;
use glam::DVec3;
use tofpipe_core::dataset::{FrameTruth, LandmarkKind, LandmarkTruth, ObstacleTruth};
use tofpipe_core::pipe::{PipeAxis, theta_of};

/// Angular samples of an opening's edge curve when searching its nearest
/// point (refined by golden-section search around the best sample).
const EDGE_SAMPLES: usize = 720;

/// Along-axis frame of a pose in its run.
struct AxisFrame {
    origin: DVec3,
    u: DVec3,
}

impl AxisFrame {
    fn new(net: &Network, pose: &CameraPose) -> AxisFrame {
        let run = &net.runs[pose.place.run];
        let u = if net.runs[pose.place.run].to == pose.place.ahead { run.dir } else { -run.dir };
        let a = net.nodes[run.from].position;
        let f = pose.forward();
        // Axis line a + s u meets the focal plane (p - c) . f = 0.
        let den = u.dot(f);
        let s = if den.abs() > 1e-9 { (pose.position - a).dot(f) / den } else { (pose.position - a).dot(u) };
        AxisFrame { origin: a + u * s, u }
    }
    fn h(&self, p: DVec3) -> f64 {
        (p - self.origin).dot(self.u)
    }
}

/// Nearest axial offset, from the node `q` where both axes meet, of the
/// curve where the wall of pipe `k` (axis along unit `dk`, radius `rk`,
/// `s >= 0` side only) meets the wall of the current pipe (axis along `u`,
/// radius `rc`).
pub fn opening_near_h(u: DVec3, rc: f64, dk: DVec3, rk: f64) -> Option<f64> {
    let a = u.any_orthonormal_vector();
    let b = u.cross(a);
    // On the current wall at angle psi and axial offset x from q, solve
    // |P - q - ((P - q) . dk) dk| = rk for x: a quadratic.
    let solve = |psi: f64| -> Option<f64> {
        let w = (a * psi.cos() + b * psi.sin()) * rc;
        let up = u - dk * u.dot(dk);
        let wp = w - dk * w.dot(dk);
        let qa = up.length_squared();
        let qb = 2.0 * up.dot(wp);
        let qc = wp.length_squared() - rk * rk;
        let disc = qb * qb - 4.0 * qa * qc;
        if qa < 1e-15 || disc < 0.0 {
            return None;
        }
        let sq = disc.sqrt();
        [(-qb - sq) / (2.0 * qa), (-qb + sq) / (2.0 * qa)].into_iter().filter(|&x| (u * x + w).dot(dk) >= -1e-12).min_by(f64::total_cmp)
    };
    let mut best: Option<(f64, f64)> = None;
    for i in 0..EDGE_SAMPLES {
        let psi = std::f64::consts::TAU * i as f64 / EDGE_SAMPLES as f64;
        if let Some(x) = solve(psi)
            && best.is_none_or(|(bx, _)| x < bx)
        {
            best = Some((x, psi));
        }
    }
    let (mut bx, psi0) = best?;
    // Golden-section refinement of the minimum around the best sample.
    let step = std::f64::consts::TAU / EDGE_SAMPLES as f64;
    let (mut lo, mut hi) = (psi0 - step, psi0 + step);
    let g = 0.618_033_988_749_894_9;
    for _ in 0..40 {
        let m1 = hi - g * (hi - lo);
        let m2 = lo + g * (hi - lo);
        let (f1, f2) = (solve(m1).unwrap_or(f64::INFINITY), solve(m2).unwrap_or(f64::INFINITY));
        if f1 < f2 {
            hi = m2
        } else {
            lo = m1
        }
        bx = bx.min(f1).min(f2);
    }
    Some(bx)
}

/// Truth of one pose.
pub fn frame_truth(net: &Network, pose: &CameraPose) -> FrameTruth {
    let place = pose.place;
    if !place.in_pipe() {
        // A scene of objects alone: no pipe, no landmarks, no obstacles.
        return FrameTruth {
            run: String::new(),
            landmarks: vec![],
            obstacles: vec![],
            pipe_axis: None,
            route_arc_m: None,
            objects: vec![],
        };
    }
    let run = &net.runs[place.run];
    let axis = AxisFrame::new(net, pose);
    let to_cam = pose.rotation.inverse();
    let cam_dir = |v: DVec3| to_cam * v;
    let theta = |v: DVec3| theta_of(cam_dir(v - axis.u * v.dot(axis.u)), cam_dir(axis.u));
    let node = &net.nodes[place.ahead];
    let q = node.position;
    let mut landmarks = Vec::new();
    match &node.kind {
        NodeKind::Bend(b) => {
            // Arc start on the side of this run.
            let start = q - axis.u * b.tangent;
            landmarks.push(LandmarkTruth {
                id: format!("{}:bend", node.id),
                kind: LandmarkKind::Bend,
                theta_rad: theta(b.turn),
                distance_m: axis.h(start),
            });
        }
        NodeKind::Junction(j) => {
            for &k in &node.runs {
                if k == place.run {
                    continue;
                }
                let dk = net.runs[k].dir_from(place.ahead);
                if dk.dot(axis.u).clamp(-1.0, 1.0).acos().to_degrees() < STRAIGHT_TOLERANCE_DEG {
                    continue; // straight continuation, not an opening
                }
                if let Some(x) = opening_near_h(axis.u, run.radius, dk, net.runs[k].radius) {
                    landmarks.push(LandmarkTruth {
                        id: format!("{}:{}", node.id, net.runs[k].id),
                        kind: j.kind,
                        theta_rad: theta(dk),
                        distance_m: axis.h(q) + x,
                    });
                }
            }
        }
        _ => {}
    }
    let mut obstacles = Vec::new();
    for o in net.obstacles.iter().filter(|o| o.run == place.run) {
        let hs: Vec<f64> = o.corners().iter().map(|&c| axis.h(c)).collect();
        let near = hs.iter().copied().fold(f64::INFINITY, f64::min);
        let far = hs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if far > 0.0 {
            obstacles.push(ObstacleTruth { id: o.id.clone(), distance_m: near, size_m: o.size_m });
        }
    }
    let p_cam = to_cam * (axis.origin - pose.position);
    let pipe_axis = PipeAxis::from_line(p_cam, cam_dir(axis.u), run.radius);
    // The route position is the trajectory's to give (`Trajectory::route_arc_m`).
    FrameTruth { run: run.id.clone(), landmarks, obstacles, pipe_axis, route_arc_m: None, objects: vec![] }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn t_from_stem_opens_at_l_minus_r() {
        let (u, r) = (DVec3::Z, 0.2);
        let h = opening_near_h(u, r, DVec3::X, r).unwrap();
        assert!((h + r).abs() < 1e-9, "{h}");
    }

    #[test]
    fn y45_along_main_opens_at_one_minus_sqrt2_r() {
        let (u, r) = (DVec3::Z, 0.2);
        let dk = (DVec3::Z + DVec3::X).normalize();
        let h = opening_near_h(u, r, dk, r).unwrap();
        // Obtuse-side wall of the branch meets the main wall at
        // x = (1 - sqrt 2) r (derivation in the module docs).
        assert!((h - (1.0 - 2f64.sqrt()) * r).abs() < 1e-7, "{h}");
    }
}
