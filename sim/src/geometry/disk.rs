//! Flat disk: a round pipe's closed end, a plate obstacle's face, the cap
//! of a cylinder or cone object.

use super::Owner;
use super::cylinder::disk_extent;
use super::shape::{Roots4, Surface};
use crate::lanes::{F4, M4, V4};
use crate::mesh::{Facets, Mesh};
use glam::DVec3;

/// Centre `c`, unit normal `n` (its front side, where the free space is),
/// radius `r`.
#[derive(Debug, Clone, Copy)]
pub struct Disk {
    pub c: DVec3,
    pub n: DVec3,
    pub r: f64,
}

impl Surface for Disk {
    fn bounds(&self) -> (DVec3, DVec3) {
        let e = disk_extent(self.n, self.r);
        (self.c - e, self.c + e)
    }

    #[inline(always)]
    fn candidates(&self, o: DVec3, d: DVec3, tmin: f64, tmax: f64, mut visit: impl FnMut(f64, DVec3) -> bool) {
        let Disk { c, n, r } = *self;
        let den = d.dot(n);
        if den.abs() < 1e-300 {
            return;
        }
        let t = (c - o).dot(n) / den;
        if t > tmin && t < tmax && (o + d * t - c).length_squared() <= r * r {
            visit(t, n);
        }
    }

    #[inline(always)]
    fn roots4(&self, o: DVec3, d: &V4, tmin: F4, limit: F4) -> Option<Roots4> {
        let Disk { c, n, r } = *self;
        let den = d.dot(n);
        let num = (c - o).dot(n);
        let t = num / den;
        let point = d.point_at(o, t);
        let (px, py, pz) = (point.x - c.x, point.y - c.y, point.z - c.z);
        let v = den.abs().ge(F4::splat(1e-300)) & t.gt(tmin) & t.lt(limit) & (px * px + py * py + pz * pz).le(F4::splat(r * r));
        Some(Roots4 { t: [t, t], aux: [t, t], valid: [v, M4::NONE] })
    }

    #[inline(always)]
    fn normal4(&self, _point: &V4, _aux: F4) -> V4 {
        V4::splat(self.n)
    }

    #[inline(always)]
    fn normal1(&self, _point: DVec3, _aux: f64) -> DVec3 {
        self.n
    }

    /// A fan of `segments` triangles, inscribed in the rim, facing `n`.
    fn tessellate(&self, segments: usize, albedo: f64, owner: Owner, mesh: &mut Mesh) -> Facets {
        let Disk { c, n, r } = *self;
        let dpsi = std::f64::consts::TAU / segments as f64;
        let e1 = n.any_orthonormal_vector();
        let e2 = n.cross(e1);
        for j in 0..segments {
            let (p0, p1) = (dpsi * j as f64, dpsi * (j + 1) as f64);
            let a = c + (e1 * p0.cos() + e2 * p0.sin()) * r;
            let b = c + (e1 * p1.cos() + e2 * p1.sin()) * r;
            let (a, b) = if (a - c).cross(b - c).dot(n) < 0.0 { (b, a) } else { (a, b) };
            mesh.tri(c, a, b, albedo, owner);
        }
        Facets::EXACT
    }
}
