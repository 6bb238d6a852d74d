//! Torus section: the wall of a round pipe's bend.

use super::shape::Surface;
use super::{INTERIOR_EPS, Owner};
use crate::mesh::{Facets, Mesh};
use crate::quartic;
use crate::sensor::trig;
use glam::DVec3;

/// Centre `c`, unit normal `n`, in-plane unit `e1` (towards the arc start)
/// and `e2` (tangent at the start), arc angle `angle`; `major` the bend
/// radius of the axis, `minor` the pipe's.
#[derive(Debug, Clone, Copy)]
pub struct Torus {
    pub c: DVec3,
    pub n: DVec3,
    pub e1: DVec3,
    pub e2: DVec3,
    pub major: f64,
    pub minor: f64,
    pub angle: f64,
}

impl Surface for Torus {
    fn bounds(&self) -> (DVec3, DVec3) {
        let Torus { c, e1, e2, major, minor, angle, .. } = *self;
        // Bound the arc by sampling it, then pad by the tube radius.
        let mut lo = DVec3::splat(f64::INFINITY);
        let mut hi = DVec3::splat(f64::NEG_INFINITY);
        let steps = 64;
        for i in 0..=steps {
            let phi = angle * i as f64 / steps as f64;
            let p = c + major * (phi.cos() * e1 + phi.sin() * e2);
            lo = lo.min(p);
            hi = hi.max(p);
        }
        // Sampling error of the chord is at most R (1 - cos(dphi/2)).
        let sag = major * (1.0 - (angle / steps as f64 / 2.0).cos());
        (lo - (minor + sag), hi + (minor + sag))
    }

    #[inline(always)]
    fn contains(&self, p: DVec3) -> bool {
        let Torus { c, n, e1, e2, major, minor, angle } = *self;
        let q = p - c;
        let z = q.dot(n);
        let (x, y) = (q.dot(e1), q.dot(e2));
        let phi = trig::atan2(y, x);
        if phi < 1e-12 || phi > angle - 1e-12 {
            return false;
        }
        let rho = (x * x + y * y).sqrt() - major;
        rho * rho + z * z < (minor - INTERIOR_EPS).powi(2)
    }

    fn candidates(&self, o: DVec3, d: DVec3, tmin: f64, tmax: f64, mut visit: impl FnMut(f64, DVec3) -> bool) {
        let Torus { c, n, e1, e2, major, minor, angle } = *self;
        // Local frame: x = e1, y = e2, z = n. Start the ray near the torus
        // (at the entry of its bounding sphere) to keep the quartic well
        // conditioned, then shift back.
        let ol = o - c;
        let bound = major + minor;
        let b = ol.dot(d);
        let disc = b * b - (ol.length_squared() - bound * bound);
        if disc < 0.0 {
            return;
        }
        let sq = disc.sqrt();
        let (s0, s1) = ((-b - sq).max(tmin), (-b + sq).min(tmax));
        if s0 >= s1 {
            return;
        }
        let shift = s0;
        let p0 = ol + d * shift;
        let (ox, oy, oz) = (p0.dot(e1), p0.dot(e2), p0.dot(n));
        let (dx, dy, dz) = (d.dot(e1), d.dot(e2), d.dot(n));
        let (rr, r2) = (major * major, minor * minor);
        let k = ox * ox + oy * oy + oz * oz + rr - r2;
        let e = ox * dx + oy * dy + oz * dz;
        let coeffs = [
            1.0,
            4.0 * e,
            4.0 * e * e + 2.0 * k - 4.0 * rr * (dx * dx + dy * dy),
            4.0 * e * k - 8.0 * rr * (ox * dx + oy * dy),
            k * k - 4.0 * rr * (ox * ox + oy * oy),
        ];
        quartic::for_each_root_in(&coeffs, 0.0, s1 - shift, |tl| {
            let t = tl + shift;
            if t <= tmin || t >= tmax {
                return false;
            }
            let q = ol + d * t;
            let (x, y) = (q.dot(e1), q.dot(e2));
            let phi = trig::atan2(y, x);
            if phi < 0.0 || phi > angle {
                return false;
            }
            let rho = (x * x + y * y).sqrt();
            let centre_pt = (e1 * x + e2 * y) * (major / rho);
            visit(t, (q - centre_pt).normalize())
        });
    }

    /// A ring every `2 pi / segments` (or less) of bend angle, `segments`
    /// vertices around each. The chords along the bend lie in front of the
    /// wall by up to `(R + r) (1 - cos(dphi / 2))` at its outer side (plus
    /// the circumferential sagitta) and behind it by up to
    /// `(R - r) (1 - cos(dphi / 2))` at its inner side, where the torus is
    /// saddle-shaped.
    fn tessellate(&self, segments: usize, albedo: f64, owner: Owner, mesh: &mut Mesh) -> Facets {
        let Torus { c, n, e1, e2, major, minor, angle } = *self;
        let dpsi = std::f64::consts::TAU / segments as f64;
        let steps = ((angle / dpsi).ceil() as usize).max(1);
        let chord = 1.0 - (angle / steps as f64 / 2.0).cos();
        let at = |i: usize, j: usize| {
            let phi = angle * i as f64 / steps as f64;
            let radial = e1 * phi.cos() + e2 * phi.sin();
            let psi = dpsi * j as f64;
            c + radial * major + (radial * psi.cos() + n * psi.sin()) * minor
        };
        for i in 0..steps {
            for j in 0..segments {
                let q = [at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)];
                let mid = (q[0] + q[2]) * 0.5;
                let radial = {
                    let v = mid - c;
                    (v - n * v.dot(n)).normalize()
                };
                mesh.quad(q, c + radial * major - mid, albedo, owner);
            }
        }
        Facets { front_m: minor * (1.0 - (dpsi / 2.0).cos()) + (major + minor) * chord, behind_m: (major - minor) * chord }
    }
}
