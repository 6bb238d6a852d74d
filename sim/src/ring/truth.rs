//! The truth of a ring frame, computed from the geometry and independent
//! of the image: the cross-section the laser sheet cuts from the walls
//! (what the laser-ring paper's section 3 reconstructs from the stripe,
//! eqs. 9 and 13), the nominal shape of the pipe there, and the
//! deformations the scene holds.
//!
//! Cross-section: [`CROSS_SECTION_RAYS`] rays leave the laser's axis point
//! `(0, 0, b)` of the sensor frame in the plane `z = b`, at azimuths
//! `theta_k = 2 pi k / N` with the project's convention `theta =
//! atan2(-y, -x)` (0 left, pi/2 up, pi right): direction `(-cos theta, -sin
//! theta, 0)`. Each ray's first hit, as sensor-frame `(x, y)`, is a vertex
//! of the closed polyline; rays that meet nothing are dropped and counted.
//! The polyline is the exact section at its vertices (the hits are exact
//! to f64 round-off) and a chord between them.

use crate::geometry::SceneGeometry;
use crate::network::{Network, Section};
use crate::trajectory::CameraPose;
use glam::DVec3;
use tofpipe_core::ring::dataset::{DeformationTruth, Nominal, RingTruth};

/// Rays cast for a frame's cross-section (one per 0.1 degree: at the 0.3 m
/// of the section 6.3 duct's far walls a vertex every 0.5 mm, below the
/// 11 mm error the paper reports in Table 3).
pub const CROSS_SECTION_RAYS: usize = 3600;

/// Longest ray of the cross-section (m): far beyond any pipe the scene
/// limits allow around a sensor (assumed).
const MAX_RAY_M: f64 = 1e4;

/// Sensor-frame direction of azimuth `theta` in the laser plane.
pub fn azimuth_dir(theta: f64) -> DVec3 {
    DVec3::new(-theta.cos(), -theta.sin(), 0.0)
}

/// The cross-section of the plane `z = baseline_m` of the sensor at `pose`
/// with `geom`: `(points, missed)`.
pub fn cross_section(geom: &SceneGeometry, pose: &CameraPose, baseline_m: f64, rays: usize) -> (Vec<[f64; 2]>, usize) {
    let origin = pose.position + pose.rotation * DVec3::new(0.0, 0.0, baseline_m);
    let inv = pose.rotation.inverse();
    let mut pts = Vec::with_capacity(rays);
    for k in 0..rays {
        let theta = 2.0 * std::f64::consts::PI * k as f64 / rays as f64;
        let d = pose.rotation * azimuth_dir(theta);
        if let Some(h) = geom.trace(origin, d, 0.0, MAX_RAY_M) {
            let p = inv * (h.point - pose.position);
            pts.push([p.x, p.y]);
        }
    }
    let missed = rays - pts.len();
    (pts, missed)
}

/// The nominal shape at the world point `centre` (the laser plane's axis
/// point): that of the straight run whose trimmed cylinder holds it,
/// preferring `run` (a round run's nominal radius, deformations aside; a
/// rect duct's width and height); `None` in a bend or outside every run.
pub fn nominal(net: &Network, run: usize, centre: DVec3) -> Option<Nominal> {
    let inside = |ri: usize| {
        let r = &net.runs[ri];
        let (a, b) = r.cylinder_ends(&net.nodes);
        let s = (centre - a).dot(r.dir);
        let len = (b - a).length();
        let d = (centre - a - r.dir * s).length();
        (-1e-9..=len + 1e-9).contains(&s) && d < r.radius
    };
    let ri = if run < net.runs.len() && inside(run) { Some(run) } else { (0..net.runs.len()).find(|&i| inside(i)) }?;
    let r = &net.runs[ri];
    Some(match r.section {
        Section::Round => Nominal::Circle { radius_m: r.radius },
        Section::Rect { width, height } => Nominal::Rect { width_m: width, height_m: height },
    })
}

/// The deformations of run `run` (the scene's `[[pipes.dents]]`,
/// `[[pipes.bulges]]`, `ovality`, with the ring contract's definitions),
/// each patch with `distance_m` = its centre's distance from the run's
/// `from` node minus the plane's (`plane_s_m`). Azimuths are the scene's
/// (the pipe frame seen from `from` to `to`; the sensor frame's theta for
/// a level sensor travelling that way).
pub fn deformations(net: &Network, run: usize, plane_s_m: f64) -> Vec<DeformationTruth> {
    let Some(r) = net.runs.get(run) else { return Vec::new() };
    let d = &r.deform;
    let mut out = Vec::new();
    for p in &d.dents {
        out.push(DeformationTruth::Dent {
            pipe: r.id.clone(),
            at_m: p.at_m,
            azimuth_deg: p.azimuth_rad.to_degrees(),
            depth_m: p.amount_m,
            width_deg: 2.0 * p.half_width_rad.to_degrees(),
            length_m: 2.0 * p.half_length_m,
            distance_m: p.at_m - plane_s_m,
        });
    }
    for p in &d.bulges {
        out.push(DeformationTruth::Bulge {
            pipe: r.id.clone(),
            at_m: p.at_m,
            azimuth_deg: p.azimuth_rad.to_degrees(),
            height_m: p.amount_m,
            width_deg: 2.0 * p.half_width_rad.to_degrees(),
            length_m: 2.0 * p.half_length_m,
            distance_m: p.at_m - plane_s_m,
        });
    }
    if d.ovality > 0.0 {
        out.push(DeformationTruth::Ovality { pipe: r.id.clone(), ovality: d.ovality, axis_deg: d.ovality_axis_rad.to_degrees() });
    }
    out
}

/// The whole truth of a frame.
pub fn ring_truth(net: &Network, geom: &SceneGeometry, pose: &CameraPose, baseline_m: f64) -> RingTruth {
    let (cross_section, missed) = cross_section(geom, pose, baseline_m, CROSS_SECTION_RAYS);
    let run = pose.place.run.min(net.runs.len().saturating_sub(1));
    let centre = pose.position + pose.rotation * DVec3::new(0.0, 0.0, baseline_m);
    let plane_s = net.runs.get(run).map_or(0.0, |r| (centre - net.nodes[r.from].position).dot(r.dir));
    RingTruth {
        run: net.runs.get(run).map(|r| r.id.clone()).unwrap_or_default(),
        cross_section,
        rays: CROSS_SECTION_RAYS,
        missed,
        nominal: nominal(net, run, centre),
        deformations: deformations(net, run, plane_s),
    }
}
