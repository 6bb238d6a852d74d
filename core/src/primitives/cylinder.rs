//! Cylinders: orthogonal-distance least squares (the grasping paper's
//! equation 6) from circle fits across the covariance axes or a given
//! pose.
//!
//! The residual of a point is its distance to the axis minus the radius
//! (the exact distance to the infinite cylinder). The local parameters of
//! a step are a shift of the axis point across the axis (2), a small
//! rotation of the axis (2) and the radius. Without an initial estimate,
//! each eigenvector of the points' covariance is tried as the axis: the
//! points projected across it get an algebraic circle fit, which starts a
//! fit; the one of lowest truncated cost after its first round at the
//! final band is fitted to the end. This covers long cylinders (axis
//! along the largest spread) and short wide ones (axis along the
//! smallest).

use super::{FitResult, FitSettings, LsqModel, Primitive, PrimitiveError};

use super::{basis, canonical_axis, circle_fit, moments, rotate_axis, usable};

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// The cylinder of radius `radius` around the line through `point` along
/// the unit `axis`; `extent` is the interval `[t0, t1]` of the inliers'
/// positions `(p - point) . axis` along the axis (metres; the fit puts
/// `point` at the foot of the inliers' centroid). The axis's sign is a
/// convention: its largest-magnitude component is positive.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cylinder {
    pub point: DVec3,
    pub axis: DVec3,
    pub radius: f64,
    pub extent: [f64; 2],
}

impl Cylinder {
    /// Distance of `p` from the axis.
    pub fn axis_distance(&self, p: DVec3) -> f64 {
        let q = p - self.point;
        (q - q.dot(self.axis) * self.axis).length()
    }

    /// Signed orthogonal distance of `p` to the infinite cylinder,
    /// positive outside.
    pub fn distance(&self, p: DVec3) -> f64 {
        self.axis_distance(p) - self.radius
    }

    /// The cylinder of radius `radius` along `axis` through the measured
    /// point `seed`, as a camera at the origin sees it: the axis lies
    /// `radius` beyond the seed, across the axis, along the seed's ray.
    /// `None` for non-finite input, a zero axis, a non-positive radius or
    /// a ray along the axis.
    pub fn from_seed(seed: DVec3, axis: DVec3, radius: f64) -> Option<Cylinder> {
        let a = axis.try_normalize()?;
        let dir = seed.try_normalize()?;
        let across = (dir - dir.dot(a) * a).try_normalize()?;
        (radius > 0.0 && radius.is_finite()).then(|| Cylinder { point: seed + radius * across, axis: a, radius, extent: [0.0, 0.0] })
    }

    fn valid(&self) -> bool {
        self.point.is_finite()
            && self.axis.is_finite()
            && (self.axis.length() - 1.0).abs() < 1e-9
            && self.radius > 0.0
            && self.radius.is_finite()
    }
}

impl LsqModel<5> for Cylinder {
    fn residual(&self, p: DVec3) -> f64 {
        self.distance(p)
    }

    fn residual_gradient(&self, p: DVec3) -> (f64, [f64; 5]) {
        let (u, v) = basis(self.axis);
        let q = p - self.point;
        let h = q.dot(self.axis);
        let w = q - h * self.axis;
        let rho = w.length();
        let n = if rho > 0.0 { w / rho } else { DVec3::ZERO };
        let (nu, nv) = (n.dot(u), n.dot(v));
        // d = rho - r; moving the point by e (across the axis) changes rho
        // by -n.e; turning the axis by alpha u changes it by -h alpha n.u.
        (rho - self.radius, [-nu, -nv, -h * nu, -h * nv, -1.0])
    }

    fn step(&self, d: &[f64; 5]) -> Option<Cylinder> {
        let (u, v) = basis(self.axis);
        let c = Cylinder {
            point: self.point + d[0] * u + d[1] * v,
            axis: rotate_axis(self.axis, d[2], d[3]),
            radius: self.radius + d[4],
            extent: self.extent,
        };
        c.valid().then_some(c)
    }

    fn recentre(&self, points: &[DVec3], idx: &[usize]) -> Cylinder {
        if idx.is_empty() {
            return *self;
        }
        let mean_h = idx.iter().map(|&i| (points[i] - self.point).dot(self.axis)).sum::<f64>() / idx.len() as f64;
        Cylinder { point: self.point + mean_h * self.axis, ..*self }
    }

    fn diverged(&self, scale: f64) -> bool {
        !super::less(self.radius, 100.0 * scale)
    }
}

/// The circle-fit start with `axis` through the centroid `o` of
/// `points[idx]`.
pub(crate) fn circle_start(points: &[DVec3], idx: &[usize], o: DVec3, axis: DVec3) -> Option<Cylinder> {
    let (u, v) = basis(axis);
    let xy: Vec<(f64, f64)> = idx.iter().map(|&i| ((points[i] - o).dot(u), (points[i] - o).dot(v))).collect();
    let (a, b, r) = circle_fit(&xy)?;
    let c = Cylinder { point: o + a * u + b * v, axis, radius: r, extent: [0.0, 0.0] };
    c.valid().then_some(c)
}

/// The finished cylinder: canonical axis sign and the inliers' extent.
pub(crate) fn finish(c: Cylinder, points: &[DVec3], inliers: &[usize]) -> Cylinder {
    let axis = canonical_axis(c.axis);
    let (lo, hi) = inliers
        .iter()
        .map(|&i| (points[i] - c.point).dot(axis))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), h| (lo.min(h), hi.max(h)));
    Cylinder { axis, extent: [lo, hi], ..c }
}

/// Fit a cylinder to the finite points of `points`: from `init` (manual
/// mode; its `extent` is ignored) or circle fits across the covariance
/// axes, then segment-and-fit rounds (see the module [`super`]). Errors:
/// too few usable points, collinear points, an invalid `init`, too few
/// inliers, divergence (a radius beyond 100 times the data's extent, as
/// for points on a plane).
pub fn fit_cylinder(points: &[DVec3], init: Option<Cylinder>, s: &FitSettings) -> Result<FitResult, PrimitiveError> {
    let (idx, needed) = usable(points, s, 5, false)?;
    let starts: Vec<Cylinder> = match init {
        Some(c) => {
            let c = Cylinder { axis: c.axis.normalize_or_zero(), ..c };
            if !c.valid() {
                return Err(PrimitiveError::InvalidInitial(format!("{init:?}")));
            }
            vec![c]
        }
        None => {
            let (o, e) = moments(points, &idx, false)?;
            e.vectors.iter().filter_map(|&a| circle_start(points, &idx, o, a)).collect()
        }
    };
    if starts.is_empty() {
        return Err(PrimitiveError::Degenerate("no circle fits the points across any covariance axis"));
    }
    let r = super::best_of_starts(starts, points, &idx, s, needed)?;
    let c = finish(r.model, points, &r.inliers);
    Ok(FitResult { primitive: Primitive::Cylinder(c), inliers: r.inliers, rms_m: r.rms_m, iterations: r.rounds })
}
