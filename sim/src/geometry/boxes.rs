//! Oriented box: a box obstacle in a pipe, a box object, a plate obstacle
//! in a rect duct.

use super::Owner;
use super::shape::Surface;
use crate::mesh::{Facets, Mesh};
use glam::DVec3;

/// Centre `c`, unit `axes`, `half` extents along them.
#[derive(Debug, Clone, Copy)]
pub struct Cuboid {
    pub c: DVec3,
    pub axes: [DVec3; 3],
    pub half: [f64; 3],
}

impl Surface for Cuboid {
    fn bounds(&self) -> (DVec3, DVec3) {
        let Cuboid { c, axes, half } = *self;
        let e = DVec3::new(
            (0..3).map(|k| (axes[k].x * half[k]).abs()).sum(),
            (0..3).map(|k| (axes[k].y * half[k]).abs()).sum(),
            (0..3).map(|k| (axes[k].z * half[k]).abs()).sum(),
        );
        (c - e, c + e)
    }

    /// Slabs: the entry and the exit, each with its face's normal.
    fn candidates(&self, o: DVec3, d: DVec3, tmin: f64, tmax: f64, mut visit: impl FnMut(f64, DVec3) -> bool) {
        let Cuboid { c, axes, half } = *self;
        let (mut t0, mut t1) = (tmin, tmax);
        let (mut n0, mut n1) = (DVec3::ZERO, DVec3::ZERO);
        let oc = o - c;
        for k in 0..3 {
            let (ok, dk) = (oc.dot(axes[k]), d.dot(axes[k]));
            if dk.abs() < 1e-300 {
                if ok.abs() > half[k] {
                    return;
                }
                continue;
            }
            let (mut ta, mut tb) = ((-half[k] - ok) / dk, (half[k] - ok) / dk);
            let mut na = -axes[k];
            if ta > tb {
                std::mem::swap(&mut ta, &mut tb);
                na = axes[k];
            }
            if ta > t0 {
                t0 = ta;
                n0 = na;
            }
            if tb < t1 {
                t1 = tb;
                n1 = -na;
            }
            if t0 > t1 {
                return;
            }
        }
        if t0 > tmin && n0 != DVec3::ZERO && visit(t0, n0) {
            return;
        }
        if t1 < tmax && t1 > tmin && n1 != DVec3::ZERO {
            visit(t1, n1);
        }
    }

    /// Six quads, facing out: exact.
    fn tessellate(&self, _segments: usize, albedo: f64, owner: Owner, mesh: &mut Mesh) -> Facets {
        let Cuboid { c, axes, half } = *self;
        for k in 0..3 {
            for s in [-1.0, 1.0] {
                let n = axes[k] * s;
                let (u, v) = (axes[(k + 1) % 3] * half[(k + 1) % 3], axes[(k + 2) % 3] * half[(k + 2) % 3]);
                let f = c + n * half[k];
                mesh.quad([f - u - v, f + u - v, f + u + v, f - u + v], n, albedo, owner);
            }
        }
        Facets::EXACT
    }
}
