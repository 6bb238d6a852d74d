//! Conical frustum: the side of a cone object (with [`super::disk::Disk`]
//! caps), seen from outside.

use super::Owner;
use super::cylinder::disk_extent;
use super::shape::Surface;
use crate::mesh::{Facets, Mesh};
use glam::DVec3;

/// From base centre `a` along unit `u` for `len`: radius `r0` at `a`, `r1`
/// at `a + u len` (either may be 0, not both).
#[derive(Debug, Clone, Copy)]
pub struct Frustum {
    pub a: DVec3,
    pub u: DVec3,
    pub len: f64,
    pub r0: f64,
    pub r1: f64,
}

impl Frustum {
    /// Radius growth along the axis, `(r1 - r0) / len`.
    fn slope(&self) -> f64 {
        (self.r1 - self.r0) / self.len
    }
}

impl Surface for Frustum {
    fn bounds(&self) -> (DVec3, DVec3) {
        let b = self.a + self.u * self.len;
        let (e0, e1) = (disk_extent(self.u, self.r0), disk_extent(self.u, self.r1));
        ((self.a - e0).min(b - e1), (self.a + e0).max(b + e1))
    }

    /// `|w_perp + t d_perp|^2 = (rho(s0) + k (d . u) t)^2`, a quadratic in
    /// `t` (linear where the ray runs parallel to a generator), roots kept
    /// where the axial coordinate lies on the frustum.
    fn candidates(&self, o: DVec3, d: DVec3, tmin: f64, tmax: f64, mut visit: impl FnMut(f64, DVec3) -> bool) {
        let Frustum { a, u, len, r0, .. } = *self;
        let k = self.slope();
        let w = o - a;
        let (dd, wd) = (d.dot(u), w.dot(u));
        let dp = d - u * dd;
        let wp = w - u * wd;
        let rho = r0 + k * wd;
        let qa = dp.length_squared() - k * k * dd * dd;
        let qb = dp.dot(wp) - k * dd * rho;
        let qc = wp.length_squared() - rho * rho;
        let (t0, t1) = if qa.abs() < 1e-12 * dp.length_squared().max(1e-300) {
            if qb == 0.0 {
                return;
            }
            let t = -qc / (2.0 * qb);
            (t, f64::INFINITY)
        } else {
            let disc = qb * qb - qa * qc;
            if disc < 0.0 {
                return;
            }
            let sq = disc.sqrt();
            let q = -(qb + qb.signum() * sq);
            let (t0, t1) = if q == 0.0 { (-qb / qa, -qb / qa) } else { (q / qa, qc / q) };
            if t0 > t1 { (t1, t0) } else { (t0, t1) }
        };
        let norm = (1.0 + k * k).sqrt();
        for t in [t0, t1] {
            if t > tmin && t < tmax {
                let s = wd + t * dd;
                if (0.0..=len).contains(&s) {
                    let p = o + d * t;
                    let Some(radial) = (p - a - u * s).try_normalize() else { continue };
                    if visit(t, (radial - u * k) / norm) {
                        return;
                    }
                }
            }
        }
    }

    /// As [`super::cylinder::Cylinder`]'s, the rings' radii following the
    /// slope; facets lie behind the surface by at most the larger radius's
    /// sagitta.
    fn tessellate(&self, segments: usize, albedo: f64, owner: Owner, mesh: &mut Mesh) -> Facets {
        let Frustum { a, u, len, r0, r1 } = *self;
        let dpsi = std::f64::consts::TAU / segments as f64;
        let e1 = u.any_orthonormal_vector();
        let e2 = u.cross(e1);
        let rmax = r0.max(r1);
        let rings = ((len / (4.0 * rmax * dpsi)).ceil() as usize).max(1);
        let at = |i: usize, j: usize| {
            let f = i as f64 / rings as f64;
            let psi = dpsi * j as f64;
            a + u * (len * f) + (e1 * psi.cos() + e2 * psi.sin()) * (r0 + (r1 - r0) * f)
        };
        for i in 0..rings {
            for j in 0..segments {
                let q = [at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)];
                let mid = (q[0] + q[1] + q[2] + q[3]) * 0.25;
                let axis_pt = a + u * (mid - a).dot(u);
                mesh.quad_or_tri(q, mid - axis_pt, albedo, owner);
            }
        }
        Facets { front_m: 0.0, behind_m: rmax * (1.0 - (dpsi / 2.0).cos()) }
    }
}
