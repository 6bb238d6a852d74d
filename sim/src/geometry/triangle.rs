//! Triangle: the walls of rect ducts and deformed runs ([`crate::deform`])
//! and meshes rendered as geometry.

use super::Owner;
use super::shape::Surface;
use crate::mesh::{Facets, Mesh};
use glam::DVec3;

/// Triangle `a, b, c` with its front side towards `(b - a) x (c - a)` (in
/// [`crate::mesh`] triangles face the free space). One-sided: rays
/// reaching its back pass through; `two_sided`: both sides are hit and
/// reflect alike (as a two-sided Lambertian BSDF in other renderers).
#[derive(Debug, Clone, Copy)]
pub struct Triangle {
    pub a: DVec3,
    pub b: DVec3,
    pub c: DVec3,
    pub two_sided: bool,
}

impl Surface for Triangle {
    fn bounds(&self) -> (DVec3, DVec3) {
        (self.a.min(self.b).min(self.c), self.a.max(self.b).max(self.c))
    }

    /// Moller-Trumbore in f64; back faces (d . n >= 0) are culled unless
    /// two-sided.
    #[inline(always)]
    fn candidates(&self, o: DVec3, d: DVec3, tmin: f64, tmax: f64, mut visit: impl FnMut(f64, DVec3) -> bool) {
        let Triangle { a, b, c, two_sided } = *self;
        let (e1, e2) = (b - a, c - a);
        let n = e1.cross(e2);
        if !two_sided && d.dot(n) >= 0.0 {
            return;
        }
        let pv = d.cross(e2);
        let det = e1.dot(pv);
        if det == 0.0 {
            return;
        }
        let inv = 1.0 / det;
        let tv = o - a;
        let u = tv.dot(pv) * inv;
        if !(0.0..=1.0).contains(&u) {
            return;
        }
        let qv = tv.cross(e1);
        let v = d.dot(qv) * inv;
        if v < 0.0 || u + v > 1.0 {
            return;
        }
        let t = e2.dot(qv) * inv;
        if t > tmin && t < tmax {
            visit(t, n.normalize());
        }
    }

    /// Itself.
    fn tessellate(&self, _segments: usize, albedo: f64, owner: Owner, mesh: &mut Mesh) -> Facets {
        mesh.tri(self.a, self.b, self.c, albedo, owner);
        Facets::EXACT
    }
}
