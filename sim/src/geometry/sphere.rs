//! Sphere: a sphere object, seen from outside.

use super::Owner;
use super::shape::{Roots4, Surface};
use crate::lanes::{F4, V4};
use crate::mesh::{Facets, Mesh};
use glam::DVec3;

/// Centre `c`, radius `r`.
#[derive(Debug, Clone, Copy)]
pub struct Sphere {
    pub c: DVec3,
    pub r: f64,
}

impl Surface for Sphere {
    fn bounds(&self) -> (DVec3, DVec3) {
        (self.c - self.r, self.c + self.r)
    }

    /// The stable quadratic of [`super::cylinder::Cylinder`], with the whole
    /// ray in place of its part across the axis.
    #[inline(always)]
    fn candidates(&self, o: DVec3, d: DVec3, tmin: f64, tmax: f64, mut visit: impl FnMut(f64, DVec3) -> bool) {
        let Sphere { c, r } = *self;
        let w = o - c;
        let qa = d.dot(d);
        if qa < 1e-300 {
            return;
        }
        let qb = d.dot(w);
        let qc = w.length_squared() - r * r;
        let disc = qb * qb - qa * qc;
        if disc < 0.0 {
            return;
        }
        let sq = disc.sqrt();
        let q = -(qb + qb.signum() * sq);
        let (mut t0, mut t1) = if q == 0.0 { (-qb / qa, -qb / qa) } else { (q / qa, qc / q) };
        if t0 > t1 {
            std::mem::swap(&mut t0, &mut t1);
        }
        for t in [t0, t1] {
            if t > tmin && t < tmax {
                let p = o + d * t;
                if visit(t, self.normal1(p, 0.0)) {
                    return;
                }
            }
        }
    }

    #[inline(always)]
    fn roots4(&self, o: DVec3, d: &V4, tmin: F4, limit: F4) -> Option<Roots4> {
        let Sphere { c, r } = *self;
        let zero = F4::splat(0.0);
        let w = o - c;
        let qa = d.dot4(d);
        let qb = d.dot(w);
        let qc = w.length_squared() - r * r;
        let disc = qb * qb - qa * qc;
        let ok = qa.ge(F4::splat(1e-300)) & disc.ge(zero);
        if !ok.any() {
            return Some(Roots4::none());
        }
        let sq = disc.sqrt();
        let q = -(qb + qb.signum() * sq);
        let q0 = q.eq(zero);
        let tq = -qb / qa;
        let (t0, t1) = (F4::select(q0, tq, q / qa), F4::select(q0, tq, F4::splat(qc) / q));
        let swap = t0.gt(t1);
        let (t0, t1) = (F4::select(swap, t1, t0), F4::select(swap, t0, t1));
        let v0 = ok & t0.gt(tmin) & t0.lt(limit);
        let v1 = ok & t1.gt(tmin) & t1.lt(limit);
        Some(Roots4 { t: [t0, t1], aux: [zero, zero], valid: [v0, v1] })
    }

    #[inline(always)]
    fn normal4(&self, point: &V4, _aux: F4) -> V4 {
        let (c, inv_r) = (self.c, 1.0 / self.r);
        V4 { x: (point.x - c.x) * inv_r, y: (point.y - c.y) * inv_r, z: (point.z - c.z) * inv_r }
    }

    #[inline(always)]
    fn normal1(&self, p: DVec3, _aux: f64) -> DVec3 {
        (p - self.c) * (1.0 / self.r)
    }

    /// Latitude-longitude quads (`segments` around, `segments / 2` from pole
    /// to pole), vertices on the sphere, facing out. A facet lies behind
    /// the surface by at most the sagittas of its two directions added,
    /// `2 r (1 - cos(pi / segments))`.
    fn tessellate(&self, segments: usize, albedo: f64, owner: Owner, mesh: &mut Mesh) -> Facets {
        let Sphere { c, r } = *self;
        let dpsi = std::f64::consts::TAU / segments as f64;
        let rows = (segments / 2).max(2);
        let at = |i: usize, j: usize| {
            let theta = std::f64::consts::PI * i as f64 / rows as f64;
            let psi = dpsi * j as f64;
            c + DVec3::new(theta.sin() * psi.cos(), theta.sin() * psi.sin(), theta.cos()) * r
        };
        for i in 0..rows {
            for j in 0..segments {
                let q = [at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)];
                let mid = (q[0] + q[1] + q[2] + q[3]) * 0.25;
                if i == 0 {
                    mesh.tri_facing([q[0], q[1], q[2]], mid - c, albedo, owner);
                } else if i + 1 == rows {
                    mesh.tri_facing([q[0], q[1], q[3]], mid - c, albedo, owner);
                } else {
                    mesh.quad(q, mid - c, albedo, owner);
                }
            }
        }
        Facets { front_m: 0.0, behind_m: 2.0 * r * (1.0 - (dpsi / 2.0).cos()) }
    }
}
