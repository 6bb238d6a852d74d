//! Multipath: diffuse interreflection of the camera's own light.
//!
//! A pixel's first hit `x_1` (at distance `d_1` from the camera centre `c`)
//! also receives light that the emitter sent to other surfaces first. With
//! `N` indirect bounces, the path tracer follows, from `x_1`, cosine-weighted
//! directions to `x_2, ..., x_{N+1}` and at each `x_k` (k >= 2) adds next-event
//! estimation towards the point emitter at `c`:
//!
//! ```text
//! a_k = rho_1 rho_2 ... rho_k * I0 * cos(theta_k,e) / |x_k - c|^2 * V(x_k, c)
//! L_k = d_1 + |x_1 x_2| + ... + |x_{k-1} x_k| + |x_k - c|      (whole path)
//! C  += a_k exp(-i 2 pi f L_k / c0) / S
//! ```
//!
//! The cosine-weighted pdf `cos / pi` cancels the Lambertian BRDF `rho / pi`
//! and the cosine, so each bounce only multiplies the throughput by the albedo
//! (Mitsuba's `path` integrator with `max_depth = N + 2` computes the same
//! quantity: Mitsuba counts the emitter vertex and the camera vertex).
//!
//! Sampling: the one-bounce term is estimated by two strategies (BSDF and
//! emitter sampling) combined by multiple importance sampling, see
//! [`indirect_pixel`]. Both are stratified over each pixel's `S` samples on
//! a `sqrt(S) x sqrt(S)` grid (or `S` strata in one dimension when S is not
//! a square) and jittered; later bounces use independent uniforms. Every
//! draw comes from a PCG stream seeded by (seed, frame, pixel), so the same
//! seed gives the same bytes. The estimate is unbiased; its standard
//! deviation falls as `1 / sqrt(S)` for most pixels (measured figures in
//! the README).
//!
//! Speed: a pixel's samples are traced four at a time. Their emitter rays
//! and the shadow rays of their BSDF vertices start at the camera, their
//! BSDF rays and the shadow rays of their emitter vertices at `x1` (a
//! shadow ray runs from the shared end towards the sampled point and stops
//! just short of it), so [`SceneGeometry::trace4`] takes them together.

use crate::geometry::SceneGeometry;
use crate::lanes::{F4, V4, lanes};
use crate::sensor::trig;
use glam::DVec3;
use rand::Rng;
use std::f64::consts::TAU;

/// Offset of secondary ray origins along the ray (m): far below any range a
/// ToF camera resolves, far above f64 round-off of hit points (~1e-15 m).
pub const SECONDARY_TMIN_M: f64 = 1e-7;

/// Parameters of the indirect estimate.
#[derive(Debug, Clone, Copy)]
pub struct MultipathParams {
    /// Indirect bounces N (0 = direct light only).
    pub bounces: u32,
    /// Samples per pixel S.
    pub samples: u32,
    /// Emitter intensity I0 (amplitude units).
    pub i0: f64,
    /// Modulation frequency (Hz).
    pub modulation_hz: f64,
}

/// Key that separates the multipath streams from the sensor noise streams
/// drawn for the same (seed, frame, pixel).
const MULTIPATH_STREAM: u64 = 0x6D75_6C74_6970_6174;

/// The per-pixel random stream of the multipath estimate: the sensor's
/// per-pixel PCG stream ([`crate::sensor::noise::pixel_rng`]) under its own
/// key.
pub fn pixel_rng(seed: u64, frame: u64, pixel: u64) -> rand_pcg::Pcg64Mcg {
    crate::sensor::noise::pixel_rng(seed ^ MULTIPATH_STREAM, frame, pixel)
}

/// Cosine-weighted direction about unit normal `n` from two uniforms.
fn cosine_dir(n: DVec3, u1: f64, u2: f64) -> DVec3 {
    let r = u1.sqrt();
    let (s, c) = trig::sin_cos_turns(u2);
    let t = n.any_orthonormal_vector();
    let b = n.cross(t);
    (t * (r * c) + b * (r * s) + n * (1.0 - u1).max(0.0).sqrt()).normalize()
}

/// Uniform direction on the unit sphere from two uniforms.
fn sphere_dir(u1: f64, u2: f64) -> DVec3 {
    let z = 1.0 - 2.0 * u1;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let (s, c) = trig::sin_cos_turns(u2);
    DVec3::new(r * c, r * s, z)
}

/// Indirect light of one pixel whose first hit is at `x1` (normal `n1`
/// facing the camera, albedo `rho1`, distance `d1` from the camera centre
/// `cam`). Returns the phasor (re, im) and the DC term to add.
///
/// The one-bounce term (emitter -> x2 -> x1 -> camera) is estimated with two
/// strategies combined by the balance heuristic (multiple importance
/// sampling), because its integrand peaks where the emitter lights the wall
/// right next to the camera (irradiance ~ 1 / d^2):
/// * BSDF sampling: a cosine-weighted direction from `x1` finds `x2`; area
///   pdf `p_b = cos_1 / pi * cos_2 / s^2` (s = |x1 x2|).
/// * Emitter sampling: a uniform direction from the emitter finds `x2` (lit
///   by construction); area pdf `p_e = cos_e / (4 pi d_2^2)`, which cancels
///   the 1/d^2 of the irradiance: `f / p_e = 4 rho_1 rho_2 I0 G(x1, x2)`.
///
/// Each of the `S` samples draws one of each (both stratified over the
/// sample index). Deeper bounces continue the BSDF path with next-event
/// estimation at each further vertex.
#[allow(clippy::too_many_arguments)]
pub fn indirect_pixel(
    geom: &SceneGeometry,
    cam: DVec3,
    x1: DVec3,
    n1: DVec3,
    rho1: f64,
    d1: f64,
    p: &MultipathParams,
    rng: &mut impl Rng,
) -> (f64, f64, f64) {
    if p.bounces == 0 || p.samples == 0 {
        return (0.0, 0.0, 0.0);
    }
    let s = p.samples as usize;
    let grid = (s as f64).sqrt().round() as usize;
    let (gx, gy) = if grid * grid == s { (grid, grid) } else { (s, 1) };
    let (mut re, mut im, mut dc) = (0.0, 0.0, 0.0);
    let mut add = |a: f64, length: f64| {
        let (c, s) = crate::sensor::phasor_of_path(length, p.modulation_hz);
        re += a * c;
        im += a * s;
        dc += a;
    };
    // Area pdfs of the two strategies for a point x2 with normal n2 facing
    // x1 (and, for a lit point, the emitter).
    let pdfs = |x2: DVec3, n2: DVec3| -> Option<(f64, f64, f64, f64)> {
        let v = x2 - x1;
        let s2 = v.length_squared();
        let sd = s2.sqrt();
        let w = v / sd;
        let (cos1, cos2) = (n1.dot(w), -n2.dot(w));
        let to_cam = cam - x2;
        let d2 = to_cam.length();
        let cos_e = n2.dot(to_cam / d2);
        if cos1 <= 0.0 || cos2 <= 0.0 || cos_e <= 0.0 {
            return None;
        }
        let pb = cos1 / std::f64::consts::PI * cos2 / s2;
        let pe = cos_e / (2.0 * TAU * d2 * d2);
        // Integrand (area measure): rho1/pi * rho2 I0 cos_e / d2^2 * G (without rho2, V).
        let f = rho1 / std::f64::consts::PI * p.i0 * cos_e / (d2 * d2) * cos1 * cos2 / s2;
        Some((pb, pe, f, sd + d2))
    };
    // Four samples at a time: their rays share an origin (the emitter
    // rays and the shadow rays towards the emitter start at the camera,
    // the BSDF rays and the emitter-sample shadow rays at x1), so they
    // are traced together ([`SceneGeometry::trace4`]). Shadow rays run from
    // the shared end towards the sampled point, stopping just short of it.
    let inf = F4::splat(f64::INFINITY);
    let mut j0 = 0;
    while j0 < s {
        let count = (s - j0).min(4);
        let (mut u, mut v) = ([(0.0, 0.0); 4], [(0.0, 0.0); 4]);
        for k in 0..4 {
            // Short groups repeat their first sample's strata in unused lanes.
            let j = j0 + if k < count { k } else { 0 };
            let (sx, sy) = (j % gx, j / gx);
            if k < count {
                u[k] = ((sx as f64 + rng.random::<f64>()) / gx as f64, (sy as f64 + rng.random::<f64>()) / gy as f64);
                v[k] = ((sx as f64 + rng.random::<f64>()) / gx as f64, (sy as f64 + rng.random::<f64>()) / gy as f64);
            } else {
                (u[k], v[k]) = (u[0], v[0]);
            }
        }
        // Emitter sampling of the one-bounce term.
        let we = V4::from_lanes(lanes(|k| sphere_dir(v[k].0, v[k].1)));
        let he = geom.trace4(cam, &we, SECONDARY_TMIN_M, inf);
        let mut found = [None; 4];
        let (mut to_x2, mut reach) = ([n1; 4], F4::splat(0.0));
        for k in 0..count {
            let Some(h) = he.lane(k) else { continue };
            let Some(q) = pdfs(h.point, h.normal) else { continue };
            let v = h.point - x1;
            let dist = v.length();
            (to_x2[k], reach.0[k]) = (v / dist, dist * (1.0 - 1e-9));
            found[k] = Some((h, q));
        }
        let blocked = geom.occluded4(x1, &V4::from_lanes(to_x2), SECONDARY_TMIN_M, reach);
        for k in 0..count {
            if let Some((h, (pb, pe, f, len))) = found[k]
                && !blocked[k]
            {
                add(geom.albedo_at(h.prim, h.point) * f / (pb + pe), d1 + len);
            }
        }
        // BSDF sampling: the one-bounce term (MIS-weighted) by next-event
        // estimation at x2, then deeper bounces.
        let wb = V4::from_lanes(lanes(|k| cosine_dir(n1, u[k].0, u[k].1)));
        let hb = geom.trace4(x1, &wb, SECONDARY_TMIN_M, inf);
        let (mut from_cam, mut reach) = ([n1; 4], F4::splat(0.0));
        let mut lit = [None; 4];
        for k in 0..count {
            let Some(h) = hb.lane(k) else { continue };
            let to_cam = cam - h.point;
            let dist = to_cam.length();
            let cos_e = h.normal.dot(to_cam / dist);
            if cos_e > 0.0 {
                (from_cam[k], reach.0[k]) = (-to_cam / dist, dist * (1.0 - 1e-9));
                lit[k] = Some((cos_e, dist));
            }
        }
        let blocked = geom.occluded4(cam, &V4::from_lanes(from_cam), SECONDARY_TMIN_M, reach);
        for k in 0..count {
            let Some(h) = hb.lane(k) else { continue };
            let throughput = rho1 * geom.albedo_at(h.prim, h.point);
            let length = d1 + h.t;
            if let Some((cos_e, dist)) = lit[k]
                && !blocked[k]
            {
                let weight = match pdfs(h.point, h.normal) {
                    Some((pb, pe, _, _)) => pb / (pb + pe),
                    None => 0.0,
                };
                add(throughput * p.i0 * cos_e / (dist * dist) * weight, length + dist);
            }
            // Deeper bounces, one path at a time, next-event estimation at
            // each further vertex.
            let (mut x, mut n, mut throughput, mut length) = (h.point, h.normal, throughput, length);
            for _ in 1..p.bounces {
                let dir = cosine_dir(n, rng.random(), rng.random());
                let Some(hit) = geom.trace(x, dir, SECONDARY_TMIN_M, f64::INFINITY) else { break };
                throughput *= geom.albedo_at(hit.prim, hit.point);
                length += hit.t;
                (x, n) = (hit.point, hit.normal);
                let to_cam = cam - x;
                let dist = to_cam.length();
                let w = to_cam / dist;
                let cos_e = n.dot(w);
                if cos_e > 0.0 && !geom.occluded(x, w, SECONDARY_TMIN_M, dist * (1.0 - 1e-9)) {
                    add(throughput * p.i0 * cos_e / (dist * dist), length + dist);
                }
            }
        }
        j0 += count;
    }
    let inv = 1.0 / s as f64;
    (re * inv, im * inv, dc * inv)
}
