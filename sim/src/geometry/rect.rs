//! Flat rectangle: a plane object (a board, a wall, a table top), seen
//! from either side.

use super::Owner;
use super::shape::{Roots4, Surface};
use crate::lanes::{F4, M4, V4};
use crate::mesh::{Facets, Mesh};
use glam::DVec3;

/// Centre `c`, unit normal `n`, unit in-plane axes `e1`, `e2` (with
/// `e1 x e2 = n`), half sizes `half` along them.
#[derive(Debug, Clone, Copy)]
pub struct Rect {
    pub c: DVec3,
    pub n: DVec3,
    pub e1: DVec3,
    pub e2: DVec3,
    pub half: [f64; 2],
}

impl Surface for Rect {
    fn bounds(&self) -> (DVec3, DVec3) {
        let Rect { c, e1, e2, half, .. } = *self;
        let e = (e1 * half[0]).abs() + (e2 * half[1]).abs();
        (c - e, c + e)
    }

    #[inline(always)]
    fn candidates(&self, o: DVec3, d: DVec3, tmin: f64, tmax: f64, mut visit: impl FnMut(f64, DVec3) -> bool) {
        let Rect { c, n, e1, e2, half } = *self;
        let den = d.dot(n);
        if den.abs() < 1e-300 {
            return;
        }
        let t = (c - o).dot(n) / den;
        if t > tmin && t < tmax {
            let q = o + d * t - c;
            if q.dot(e1).abs() <= half[0] && q.dot(e2).abs() <= half[1] {
                visit(t, n);
            }
        }
    }

    #[inline(always)]
    fn roots4(&self, o: DVec3, d: &V4, tmin: F4, limit: F4) -> Option<Roots4> {
        let Rect { c, n, e1, e2, half } = *self;
        let den = d.dot(n);
        let num = (c - o).dot(n);
        let t = num / den;
        let point = d.point_at(o, t);
        let q = V4 { x: point.x - c.x, y: point.y - c.y, z: point.z - c.z };
        let v = den.abs().ge(F4::splat(1e-300))
            & t.gt(tmin)
            & t.lt(limit)
            & q.dot(e1).abs().le(F4::splat(half[0]))
            & q.dot(e2).abs().le(F4::splat(half[1]));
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

    /// Two triangles facing `n`: exact.
    fn tessellate(&self, _segments: usize, albedo: f64, owner: Owner, mesh: &mut Mesh) -> Facets {
        let Rect { c, n, e1, e2, half } = *self;
        let (u, v) = (e1 * half[0], e2 * half[1]);
        mesh.quad([c - u - v, c + u - v, c + u + v, c - u + v], n, albedo, owner);
        Facets::EXACT
    }
}
