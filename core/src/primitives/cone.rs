//! Cones: orthogonal-distance least squares (the grasping paper's
//! equation 6) from a given pose or from cylinder starts.
//!
//! A [`Cone`] is given by its apex, the unit axis pointing into its
//! opening, the half-angle and the inliers' extent along the axis. The fit
//! works in a form that stays well-conditioned for small half-angles: a
//! reference point on the axis (kept at the foot of the inliers'
//! centroid), the radius `r0` there and the half-angle `theta`; a point at
//! axial position `h` and distance `rho` from the axis has the residual
//! `(rho - r0) cos theta - h sin theta`, its distance to the generator
//! line in its half-plane through the axis. That equals the exact distance
//! to the cone ([`Cone::distance`]) wherever the foot lies on the cone's
//! side of the apex, which holds for every point near the surface; the
//! final inliers and RMS are taken with the exact distance. Without an
//! initial estimate the starts are the cylinder's circle fits (half-angle
//! 0) across the covariance axes; the one of lowest truncated cost
//! after its first round at the final band is fitted to the end.

use super::cylinder::circle_start;
use super::{FitResult, FitSettings, LsqModel, Primitive, PrimitiveError};

use super::{basis, moments, rotate_axis, spread, usable};

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// The cone with apex `apex`, unit `axis` (from the apex into the
/// opening) and half-angle `half_angle` (radians, in `(0, pi/2)`);
/// `extent` is the interval `[t0, t1]` of the inliers' positions
/// `(p - apex) . axis` along the axis (metres).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cone {
    pub apex: DVec3,
    pub axis: DVec3,
    pub half_angle: f64,
    pub extent: [f64; 2],
}

impl Cone {
    /// Signed orthogonal distance of `p` to the infinite cone surface (the
    /// one sheet from the apex along the axis), positive outside: to the
    /// nearest generator where the foot lies on it, else to the apex.
    pub fn distance(&self, p: DVec3) -> f64 {
        let q = p - self.apex;
        let h = q.dot(self.axis);
        let rho = (q - h * self.axis).length();
        let (sn, cs) = self.half_angle.sin_cos();
        if h * cs + rho * sn < 0.0 {
            return q.length();
        }
        rho * cs - h * sn
    }

    /// Radius of the cone at axial position `t` from the apex.
    pub fn radius_at(&self, t: f64) -> f64 {
        t * self.half_angle.tan()
    }

    /// Radius at the middle of `extent`.
    pub fn mid_radius(&self) -> f64 {
        self.radius_at(0.5 * (self.extent[0] + self.extent[1]))
    }
}

/// Largest half-angle the fit accepts (89 degrees; beyond, a plane).
const MAX_HALF_ANGLE: f64 = 89.0 * std::f64::consts::PI / 180.0;

/// The fit's working form (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ConeWork {
    point: DVec3,
    axis: DVec3,
    r0: f64,
    theta: f64,
}

impl ConeWork {
    fn valid(&self) -> bool {
        self.point.is_finite()
            && self.axis.is_finite()
            && (self.axis.length() - 1.0).abs() < 1e-9
            && self.r0 > 0.0
            && self.r0.is_finite()
            && self.theta.abs() < MAX_HALF_ANGLE
    }

    /// The cone, axis into the opening (theta > 0); `None` when the apex
    /// lies beyond `max_apex` (the points fit a cylinder).
    fn to_cone(self, max_apex: f64) -> Option<Cone> {
        let (axis, theta) = if self.theta < 0.0 { (-self.axis, -self.theta) } else { (self.axis, self.theta) };
        let t = self.r0 / theta.tan();
        (t.is_finite() && t < max_apex).then(|| Cone { apex: self.point - t * axis, axis, half_angle: theta, extent: [0.0, 0.0] })
    }
}

impl LsqModel<6> for ConeWork {
    fn residual(&self, p: DVec3) -> f64 {
        let q = p - self.point;
        let h = q.dot(self.axis);
        let rho = (q - h * self.axis).length();
        let (sn, cs) = self.theta.sin_cos();
        (rho - self.r0) * cs - h * sn
    }

    fn residual_gradient(&self, p: DVec3) -> (f64, [f64; 6]) {
        let (u, v) = basis(self.axis);
        let q = p - self.point;
        let h = q.dot(self.axis);
        let w = q - h * self.axis;
        let rho = w.length();
        let n = if rho > 0.0 { w / rho } else { DVec3::ZERO };
        let (nu, nv) = (n.dot(u), n.dot(v));
        let (sn, cs) = self.theta.sin_cos();
        let turn = h * cs + rho * sn;
        let d = (rho - self.r0) * cs - h * sn;
        (d, [-cs * nu, -cs * nv, -turn * nu, -turn * nv, -cs, -(rho - self.r0) * sn - h * cs])
    }

    fn step(&self, d: &[f64; 6]) -> Option<ConeWork> {
        let (u, v) = basis(self.axis);
        let c = ConeWork {
            point: self.point + d[0] * u + d[1] * v,
            axis: rotate_axis(self.axis, d[2], d[3]),
            r0: self.r0 + d[4],
            theta: self.theta + d[5],
        };
        c.valid().then_some(c)
    }

    fn recentre(&self, points: &[DVec3], idx: &[usize]) -> ConeWork {
        if idx.is_empty() {
            return *self;
        }
        let m = idx.iter().map(|&i| (points[i] - self.point).dot(self.axis)).sum::<f64>() / idx.len() as f64;
        let moved = ConeWork { point: self.point + m * self.axis, r0: self.r0 + m * self.theta.tan(), ..*self };
        if !moved.valid() {
            return *self;
        }
        moved
    }

    fn diverged(&self, scale: f64) -> bool {
        !super::less(self.r0, 100.0 * scale)
    }
}

/// Fit a cone to the finite points of `points`: from `init` (manual mode;
/// its `extent` is ignored) or cylinder starts, then segment-and-fit rounds
/// (see the module [`super`]). Errors: too few usable points, collinear
/// points, an invalid `init` (or one whose apex lies beyond the points'
/// centroid), too few inliers, divergence, or a half-angle so small that
/// the apex lies beyond 100 times the data's extent (the points fit a
/// cylinder).
pub fn fit_cone(points: &[DVec3], init: Option<Cone>, s: &FitSettings) -> Result<FitResult, PrimitiveError> {
    let (idx, needed) = usable(points, s, 6, false)?;
    let (o, e) = moments(points, &idx, false)?;
    let scale = spread(points, &idx);
    let starts: Vec<ConeWork> = match init {
        Some(c) => {
            let axis = c.axis.normalize_or_zero();
            let t = (o - c.apex).dot(axis);
            let w = ConeWork { point: c.apex + t * axis, axis, r0: t * c.half_angle.tan(), theta: c.half_angle };
            if !(w.valid() && c.half_angle > 0.0) {
                return Err(PrimitiveError::InvalidInitial(format!("{c:?} (the points' centroid must lie in front of the apex)")));
            }
            vec![w]
        }
        None => e
            .vectors
            .iter()
            .filter_map(|&a| circle_start(points, &idx, o, a))
            .map(|c| ConeWork { point: c.point, axis: c.axis, r0: c.radius, theta: 0.0 })
            .filter(|w| w.valid())
            .collect(),
    };
    if starts.is_empty() {
        return Err(PrimitiveError::Degenerate("no circle fits the points across any covariance axis"));
    }
    let r = super::best_of_starts(starts, points, &idx, s, needed)?;
    let cone = r.model.to_cone(100.0 * scale).ok_or(PrimitiveError::Diverged("half-angle near 0: the points fit a cylinder"))?;
    // Final segmentation with the exact distance.
    let band = s.band_m();
    let inliers: Vec<usize> = idx.iter().copied().filter(|&i| cone.distance(points[i]).abs() <= band).collect();
    if inliers.len() < needed {
        return Err(PrimitiveError::NoConsensus { inliers: inliers.len(), needed });
    }
    let rms_m = (inliers.iter().map(|&i| cone.distance(points[i]).powi(2)).sum::<f64>() / inliers.len() as f64).sqrt();
    let (lo, hi) = inliers
        .iter()
        .map(|&i| (points[i] - cone.apex).dot(cone.axis))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), h| (lo.min(h), hi.max(h)));
    let cone = Cone { extent: [lo, hi], ..cone };
    Ok(FitResult { primitive: Primitive::Cone(cone), inliers, rms_m, iterations: r.rounds })
}
