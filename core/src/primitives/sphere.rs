//! Spheres: orthogonal-distance least squares (the grasping paper's
//! equation 6) from an algebraic start or a given pose.
//!
//! The residual of a point is `|p - c| - r`. Without an initial estimate
//! the fit starts from the algebraic sphere, the linear least squares of
//! `|p|^2 = 2 c . p + (r^2 - |c|^2)` over all usable points.

use super::{FitResult, FitSettings, LsqModel, Primitive, PrimitiveError};

use super::{robust_fit, usable};

use glam::DVec3;
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// The sphere of centre `centre` and radius `radius` (metres).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sphere {
    pub centre: DVec3,
    pub radius: f64,
}

impl Sphere {
    /// Signed orthogonal distance of `p`, positive outside.
    pub fn distance(&self, p: DVec3) -> f64 {
        (p - self.centre).length() - self.radius
    }

    /// The sphere of radius `radius` through the measured point `seed` as
    /// a camera at the origin sees it: the centre lies `radius` beyond the
    /// seed along its ray (the manual mode's "selected measurement").
    /// `None` for a non-finite seed, a seed at the origin or a
    /// non-positive radius.
    pub fn from_seed(seed: DVec3, radius: f64) -> Option<Sphere> {
        let len = seed.length();
        (len > 0.0 && len.is_finite() && radius > 0.0 && radius.is_finite()).then(|| Sphere { centre: seed * (1.0 + radius / len), radius })
    }

    /// The algebraic sphere of `points[idx]` (centred on their centroid
    /// for conditioning); `None` when singular (coplanar points).
    pub fn algebraic(points: &[DVec3], idx: &[usize]) -> Option<Sphere> {
        if idx.len() < 4 {
            return None;
        }
        let o = idx.iter().fold(DVec3::ZERO, |s, &i| s + points[i]) / idx.len() as f64;
        let mut m = SMatrix::<f64, 4, 4>::zeros();
        let mut rhs = SVector::<f64, 4>::zeros();
        for &i in idx {
            let q = points[i] - o;
            let row = SVector::<f64, 4>::new(2.0 * q.x, 2.0 * q.y, 2.0 * q.z, 1.0);
            m += row * row.transpose();
            rhs += row * q.length_squared();
        }
        // Refuse near-singular systems: the smallest eigenvalue against the
        // largest (coplanar points leave a null direction).
        let eig = m.symmetric_eigenvalues();
        let (lo, hi) = eig.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &x| (lo.min(x), hi.max(x)));
        if !super::less(1e-12 * hi, lo) {
            return None;
        }
        let sol = m.cholesky()?.solve(&rhs);
        let c = DVec3::new(sol[0], sol[1], sol[2]);
        let r2 = sol[3] + c.length_squared();
        (r2 > 0.0 && r2.is_finite() && c.is_finite()).then(|| Sphere { centre: o + c, radius: r2.sqrt() })
    }

    fn valid(&self) -> bool {
        self.centre.is_finite() && self.radius > 0.0 && self.radius.is_finite()
    }
}

impl LsqModel<4> for Sphere {
    fn residual(&self, p: DVec3) -> f64 {
        self.distance(p)
    }

    fn residual_gradient(&self, p: DVec3) -> (f64, [f64; 4]) {
        let q = p - self.centre;
        let len = q.length();
        // At the centre itself the direction is undefined: no gradient.
        let n = if len > 0.0 { q / len } else { DVec3::ZERO };
        (len - self.radius, [-n.x, -n.y, -n.z, -1.0])
    }

    fn step(&self, d: &[f64; 4]) -> Option<Sphere> {
        let s = Sphere { centre: self.centre + DVec3::new(d[0], d[1], d[2]), radius: self.radius + d[3] };
        s.valid().then_some(s)
    }

    fn diverged(&self, scale: f64) -> bool {
        !super::less(self.radius, 100.0 * scale)
    }
}

/// Fit a sphere to the finite points of `points`: from `init` (manual
/// mode) or the algebraic sphere, then segment-and-fit rounds (see the
/// module [`super`]). Errors: too few usable points, collinear or coplanar
/// points, an invalid `init`, too few inliers, divergence.
pub fn fit_sphere(points: &[DVec3], init: Option<Sphere>, s: &FitSettings) -> Result<FitResult, PrimitiveError> {
    let (idx, needed) = usable(points, s, 4, true)?;
    let start = match init {
        Some(sp) if sp.valid() => sp,
        Some(sp) => return Err(PrimitiveError::InvalidInitial(format!("{sp:?}"))),
        None => Sphere::algebraic(points, &idx).ok_or(PrimitiveError::Degenerate("no algebraic sphere (coplanar points?)"))?,
    };
    let r = robust_fit(start, points, &idx, s, needed, false)?;
    Ok(FitResult { primitive: Primitive::Sphere(r.model), inliers: r.inliers, rms_m: r.rms_m, iterations: r.rounds })
}
