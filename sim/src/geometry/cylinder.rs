//! Finite open cylinder: a round pipe run's wall (seen from inside, the
//! free space its interior) or the side of a cylinder object (seen from
//! outside, with [`super::disk::Disk`] caps).

use super::shape::{Roots4, Surface};
use super::{INTERIOR_EPS, Owner};
use crate::lanes::{F4, V4};
use crate::mesh::{Facets, Mesh};
use glam::DVec3;

/// From `a` along unit `u` for `len`, radius `r`.
#[derive(Debug, Clone, Copy)]
pub struct Cylinder {
    pub a: DVec3,
    pub u: DVec3,
    pub len: f64,
    pub r: f64,
    /// The free space is outside (an object) rather than inside (a pipe):
    /// which way its tessellation faces.
    pub outward: bool,
}

impl Cylinder {
    /// A pipe wall (free space inside).
    pub fn pipe(a: DVec3, u: DVec3, len: f64, r: f64) -> Cylinder {
        Cylinder { a, u, len, r, outward: false }
    }
}

/// Half extents of a disk of unit normal (or a segment of unit direction)
/// `n` and radius `r` along the world axes.
pub(crate) fn disk_extent(n: DVec3, r: f64) -> DVec3 {
    DVec3::new((1.0 - n.x * n.x).max(0.0).sqrt(), (1.0 - n.y * n.y).max(0.0).sqrt(), (1.0 - n.z * n.z).max(0.0).sqrt()) * r
}

impl Surface for Cylinder {
    fn bounds(&self) -> (DVec3, DVec3) {
        let b = self.a + self.u * self.len;
        let e = disk_extent(self.u, self.r);
        (self.a.min(b) - e, self.a.max(b) + e)
    }

    #[inline(always)]
    fn contains(&self, p: DVec3) -> bool {
        let q = p - self.a;
        let s = q.dot(self.u);
        s > INTERIOR_EPS && s < self.len - INTERIOR_EPS && (q - self.u * s).length_squared() < (self.r - INTERIOR_EPS).powi(2)
    }

    #[inline(always)]
    fn candidates(&self, o: DVec3, d: DVec3, tmin: f64, tmax: f64, mut visit: impl FnMut(f64, DVec3) -> bool) {
        let Cylinder { a, u, len, r, .. } = *self;
        let w = o - a;
        let (dd, wd) = (d.dot(u), w.dot(u));
        let dp = d - u * dd;
        let wp = w - u * wd;
        let qa = dp.length_squared();
        if qa < 1e-300 {
            return;
        }
        let qb = dp.dot(wp);
        let qc = wp.length_squared() - r * r;
        let disc = qb * qb - qa * qc;
        if disc < 0.0 {
            return;
        }
        // Numerically stable quadratic roots.
        let sq = disc.sqrt();
        let q = -(qb + qb.signum() * sq);
        let (mut t0, mut t1) = if q == 0.0 { (-qb / qa, -qb / qa) } else { (q / qa, qc / q) };
        if t0 > t1 {
            std::mem::swap(&mut t0, &mut t1);
        }
        for t in [t0, t1] {
            if t > tmin && t < tmax {
                let s = wd + t * dd;
                if (0.0..=len).contains(&s) {
                    let p = o + d * t;
                    if visit(t, self.normal1(p, s)) {
                        return;
                    }
                }
            }
        }
    }

    /// The arithmetic of [`Cylinder::candidates`] in four lanes; `aux` is
    /// the axial coordinate `s` of the root.
    #[inline(always)]
    fn roots4(&self, o: DVec3, d: &V4, tmin: F4, limit: F4) -> Option<Roots4> {
        let Cylinder { a, u, len, r, .. } = *self;
        let zero = F4::splat(0.0);
        let w = o - a;
        let wd = w.dot(u);
        let wp = w - u * wd;
        let qc = wp.length_squared() - r * r;
        let dd = d.dot(u);
        let dp = V4 { x: d.x - u.x * dd, y: d.y - u.y * dd, z: d.z - u.z * dd };
        let qa = dp.x * dp.x + dp.y * dp.y + dp.z * dp.z;
        let qb = dp.dot(wp);
        let disc = qb * qb - qa * qc;
        let ok = qa.ge(F4::splat(1e-300)) & disc.ge(zero);
        if !ok.any() {
            return Some(Roots4::none());
        }
        let sq = disc.sqrt();
        let q = -(qb + qb.signum() * sq);
        let q0 = q.eq(zero);
        let tq = -qb / qa;
        let (t0, t1) = (F4::select(q0, tq, q / qa), F4::select(q0, tq, qc / q));
        let swap = t0.gt(t1);
        let (t0, t1) = (F4::select(swap, t1, t0), F4::select(swap, t0, t1));
        let (s0, s1) = (wd + t0 * dd, wd + t1 * dd);
        let lenv = F4::splat(len);
        let v0 = ok & t0.gt(tmin) & t0.lt(limit) & s0.ge(zero) & s0.le(lenv);
        let v1 = ok & t1.gt(tmin) & t1.lt(limit) & s1.ge(zero) & s1.le(lenv);
        Some(Roots4 { t: [t0, t1], aux: [s0, s1], valid: [v0, v1] })
    }

    #[inline(always)]
    fn normal4(&self, point: &V4, s: F4) -> V4 {
        let (a, u, inv_r) = (self.a, self.u, 1.0 / self.r);
        V4 { x: ((point.x - a.x) - u.x * s) * inv_r, y: ((point.y - a.y) - u.y * s) * inv_r, z: ((point.z - a.z) - u.z * s) * inv_r }
    }

    #[inline(always)]
    fn normal1(&self, p: DVec3, s: f64) -> DVec3 {
        (p - self.a - self.u * s) * (1.0 / self.r)
    }

    /// `segments` vertices around, rings every four circumferential steps;
    /// the polygon is inscribed, so facets lie up to the sagitta
    /// `r (1 - cos(pi / segments))` inside the true surface: in front of a
    /// pipe wall, behind an object's side.
    fn tessellate(&self, segments: usize, albedo: f64, owner: Owner, mesh: &mut Mesh) -> Facets {
        let Cylinder { a, u, len, r, outward } = *self;
        let dpsi = std::f64::consts::TAU / segments as f64;
        let e1 = u.any_orthonormal_vector();
        let e2 = u.cross(e1);
        let rings = ((len / (4.0 * r * dpsi)).ceil() as usize).max(1);
        let at = |i: usize, j: usize| {
            let s = len * i as f64 / rings as f64;
            let psi = dpsi * j as f64;
            a + u * s + (e1 * psi.cos() + e2 * psi.sin()) * r
        };
        for i in 0..rings {
            for j in 0..segments {
                let q = [at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)];
                let mid = (q[0] + q[2]) * 0.5;
                let axis_pt = a + u * (mid - a).dot(u);
                let facing = if outward { mid - axis_pt } else { axis_pt - mid };
                mesh.quad(q, facing, albedo, owner);
            }
        }
        let sagitta = r * (1.0 - (dpsi / 2.0).cos());
        if outward { Facets { front_m: 0.0, behind_m: sagitta } } else { Facets { front_m: sagitta, behind_m: 0.0 } }
    }
}
