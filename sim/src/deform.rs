//! Deformations of round pipes (dents, bulges, ovality) and the
//! tessellation of the runs that the analytic primitives cannot express:
//! deformed round runs and rectangular ducts (straight runs, bends, end
//! walls).
//!
//! Why: the laser-ring profiler (the laser-ring paper sections 3 and 6.3,
//! Table 3) measures cross-sections, so the simulator must render pipes whose
//! cross-sections are not circles: the 500 x 600 mm duct of section 6.3 and
//! the dents, bulges and ovality that a profiler is built to find. The
//! definitions are those of the profiler's shared contract, so that scene
//! truth and measurement mean the same thing:
//!
//! * a dent at `(s0, theta0)` of depth `d`, half-width `hw` (rad) and
//!   half-length `hl` (m) displaces the wall inwards by
//!   `w(theta, s) = d cos^2(pi/2 dtheta/hw) cos^2(pi/2 ds/hl)` for
//!   `|dtheta| < hw`, `|ds| < hl`, else 0 (`dtheta` wrapped to (-pi, pi]);
//! * a bulge is the same outwards;
//! * ovality `o` makes the section an ellipse of semi-axes `R (1 + o/2)` and
//!   `R (1 - o/2)`, the major axis at `ovality_axis` from the horizontal, so
//!   `(D_max - D_min) / D = o`.
//!
//! The wall at azimuth `theta` and distance `s` from the run's `from` node is
//! `axis(s) + rho(theta, s) (left cos theta + up sin theta)`, with
//! `rho = ellipse(theta) - sum(dents) + sum(bulges)` ([`Deform::radius`]);
//! azimuth as in the project's pipe frame (0 left, pi/2 up, pi right, seen
//! looking from `from` to `to`; [`crate::network::Run::left`]).
//!
//! ## Tessellation bound
//!
//! A deformed run becomes a grid of vertices on the exact surface, `around`
//! uniform azimuth steps and rings at the run's ends and through every dent
//! and bulge, each grid cell split into two triangles. For linear
//! interpolation on a triangle, the distance of a facet point from the
//! surface point of the same parameters is at most
//! `(1/2) sum_i lambda_i dx_i^T H dx_i` (Taylor about the point, `lambda_i`
//! its barycentric weights, `dx_i` the offsets to the corners in the
//! arc-length parameters `u = R theta`, `s`). With `|P_uu| <= A`,
//! `|P_us| <= B`, `|P_ss| <= C` bounds of the surface's second derivatives
//! and `2 |du ds| <= du^2 + ds^2`, and the barycentric variance of a
//! coordinate over a cell at most a quarter of its side squared, the error
//! is at most `(du^2 (A + B) + ds^2 (C + B)) / 8`. Each of the two terms is
//! given half of [`TESSELLATION_TOLERANCE_M`] (0.05 mm), which fixes the
//! steps `du = 2 sqrt(tol / (A + B))` and `ds = 2 sqrt(tol / (C + B))`
//! ([`grid`]). `A, B, C` come from closed-form bounds of the derivatives of
//! the ellipse radius and of the cos^2 profiles ([`Deform::curvature_bounds`]),
//! summed over every dent and bulge (an upper bound even where they
//! overlap). Between dents the surface is ruled along `s` (the ellipse does
//! not change along the run), so one cell spans the whole gap exactly.
//!
//! Rectangular ducts are flat: their straight walls are exact. A rect bend
//! sweeps the rectangle along the arc in steps whose chord lies within
//! [`RECT_BEND_CHORD_TOLERANCE_M`] of the arc at the outermost edge.

use glam::DVec3;
use serde::Serialize;
use std::f64::consts::{FRAC_PI_2, PI, TAU};

/// Largest distance (m) between a deformed run's facets and the analytic
/// displaced surface: 0.05 mm, a fifth of the 0.25 mm that the profiler's
/// depth truth must resolve (assumed).
pub const TESSELLATION_TOLERANCE_M: f64 = 5e-5;

/// Largest chord error (m) of a rectangular bend's sweep: 0.1 mm (assumed).
pub const RECT_BEND_CHORD_TOLERANCE_M: f64 = 1e-4;

/// Upper bound of azimuth steps of a deformed run (a guard against scenes
/// whose bounds would need more; such a scene is refused).
pub const MAX_AROUND_STEPS: usize = 16_384;

/// Upper bound of rings of a deformed run.
pub const MAX_RINGS: usize = 100_000;

/// One dent or bulge: the contract's cos^2 x cos^2 patch.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Patch {
    /// Distance of the centre from the run's `from` node (m).
    pub at_m: f64,
    /// Azimuth of the centre (rad, the pipe frame).
    pub azimuth_rad: f64,
    /// Depth (dent) or height (bulge), m, positive.
    pub amount_m: f64,
    /// Half the angular width (rad).
    pub half_width_rad: f64,
    /// Half the length along the run (m).
    pub half_length_m: f64,
}

impl Patch {
    /// The displacement magnitude at `(theta, s)`: `amount cos^2 cos^2`
    /// inside the patch, 0 outside.
    pub fn profile(&self, theta: f64, s: f64) -> f64 {
        let dt = wrap_angle(theta - self.azimuth_rad);
        let ds = s - self.at_m;
        if dt.abs() >= self.half_width_rad || ds.abs() >= self.half_length_m {
            return 0.0;
        }
        let g = (FRAC_PI_2 * dt / self.half_width_rad).cos();
        let k = (FRAC_PI_2 * ds / self.half_length_m).cos();
        self.amount_m * g * g * k * k
    }

    /// Along-run extent `(start, end)`.
    pub fn extent(&self) -> (f64, f64) {
        (self.at_m - self.half_length_m, self.at_m + self.half_length_m)
    }
}

/// `a` wrapped to (-pi, pi].
pub fn wrap_angle(a: f64) -> f64 {
    let w = a.rem_euclid(TAU);
    if w > PI { w - TAU } else { w }
}

/// The deformations of one round run (empty: the run is a circular
/// cylinder and stays an analytic primitive).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Deform {
    pub dents: Vec<Patch>,
    pub bulges: Vec<Patch>,
    /// `(D_max - D_min) / D`, in [0, 0.5).
    pub ovality: f64,
    /// Azimuth of the major axis (rad).
    pub ovality_axis_rad: f64,
}

/// Second-derivative bounds of a wall (per metre), see the module docs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurvatureBounds {
    /// `|P_uu|`.
    pub a: f64,
    /// `|P_us|`.
    pub b: f64,
    /// `|P_ss|`.
    pub c: f64,
}

impl Deform {
    /// No deformation at all.
    pub fn is_none(&self) -> bool {
        self.dents.is_empty() && self.bulges.is_empty() && self.ovality == 0.0
    }

    /// Semi-axes `(major, minor)` of the section of nominal radius `r0`.
    pub fn semi_axes(&self, r0: f64) -> (f64, f64) {
        (r0 * (1.0 + self.ovality / 2.0), r0 * (1.0 - self.ovality / 2.0))
    }

    /// Distance from the axis of the undented (elliptical) section at
    /// azimuth `theta`.
    pub fn ellipse_radius(&self, r0: f64, theta: f64) -> f64 {
        if self.ovality == 0.0 {
            return r0;
        }
        let (a, b) = self.semi_axes(r0);
        let (sp, cp) = (theta - self.ovality_axis_rad).sin_cos();
        a * b / ((b * cp).powi(2) + (a * sp).powi(2)).sqrt()
    }

    /// Inward displacement from the elliptical section at `(theta, s)`:
    /// dents minus bulges.
    pub fn inward_m(&self, theta: f64, s: f64) -> f64 {
        self.dents.iter().map(|p| p.profile(theta, s)).sum::<f64>() - self.bulges.iter().map(|p| p.profile(theta, s)).sum::<f64>()
    }

    /// Distance of the wall from the axis at azimuth `theta`, `s` from the
    /// run's `from` node, for nominal radius `r0`.
    pub fn radius(&self, r0: f64, theta: f64, s: f64) -> f64 {
        self.ellipse_radius(r0, theta) - self.inward_m(theta, s)
    }

    /// Closed-form bounds of the wall's second derivatives in the
    /// arc-length parameters `u = r0 theta` and `s` (module docs).
    ///
    /// With `P = axis(s) + rho e_r(theta)`: `P_tt = (rho_tt - rho) e_r +
    /// 2 rho_t e_t`, `P_ts = rho_ts e_r + rho_s e_t`, `P_ss = rho_ss e_r`.
    /// The ellipse `rho = ab / sqrt(q)`, `q = b^2 + (a^2 - b^2) sin^2 phi`,
    /// has `|rho_t| <= ab (a^2 - b^2) / (2 b^3)` and `|rho_tt| <= ab (3/4
    /// (a^2 - b^2)^2 / b^5 + (a^2 - b^2) / b^3)`; a cos^2 profile of
    /// half-width `h` has `|g| <= 1`, `|g'| <= pi / (2h)`, `|g''| <= pi^2 /
    /// (2 h^2)`.
    pub fn curvature_bounds(&self, r0: f64) -> CurvatureBounds {
        let (a, b) = self.semi_axes(r0);
        let d2 = a * a - b * b;
        let (mut rho, mut rt, mut rtt) = (a, a * b * d2 / (2.0 * b.powi(3)), a * b * (0.75 * d2 * d2 / b.powi(5) + d2 / b.powi(3)));
        let (mut rs, mut rss, mut rts) = (0.0, 0.0, 0.0);
        for (p, outward) in self.dents.iter().map(|p| (p, false)).chain(self.bulges.iter().map(|p| (p, true))) {
            let (d, hw, hl) = (p.amount_m, p.half_width_rad, p.half_length_m);
            if outward {
                rho += d;
            }
            rt += d * PI / (2.0 * hw);
            rtt += d * PI * PI / (2.0 * hw * hw);
            rs += d * PI / (2.0 * hl);
            rss += d * PI * PI / (2.0 * hl * hl);
            rts += d * PI * PI / (4.0 * hw * hl);
        }
        CurvatureBounds { a: (rtt + rho + 2.0 * rt) / (r0 * r0), b: (rts + rs) / r0, c: rss }
    }
}

/// The tessellation grid of a deformed run between `s0` and `s1` (its
/// cylinder's ends, from the `from` node): azimuth steps and ring positions.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    pub around: usize,
    pub rings: Vec<f64>,
}

/// The grid that keeps a deformed run within [`TESSELLATION_TOLERANCE_M`]
/// of its surface (module docs); `None` if it would exceed
/// [`MAX_AROUND_STEPS`] or [`MAX_RINGS`].
pub fn grid(def: &Deform, r0: f64, s0: f64, s1: f64) -> Option<Grid> {
    let k = def.curvature_bounds(r0);
    let tol = TESSELLATION_TOLERANCE_M;
    let du = 2.0 * (tol / (k.a + k.b)).sqrt();
    let ds = if k.c + k.b > 0.0 { 2.0 * (tol / (k.c + k.b)).sqrt() } else { f64::INFINITY };
    let around = ((TAU * r0 / du).ceil() as usize).max(8);
    if around > MAX_AROUND_STEPS {
        return None;
    }
    let mut cuts = vec![s0, s1];
    for p in def.dents.iter().chain(&def.bulges) {
        let (a, b) = p.extent();
        cuts.extend([a.clamp(s0, s1), b.clamp(s0, s1)]);
    }
    cuts.sort_by(f64::total_cmp);
    cuts.dedup_by(|a, b| (*a - *b).abs() < 1e-12);
    let mut rings = vec![cuts[0]];
    for w in cuts.windows(2) {
        let (a, b) = (w[0], w[1]);
        let mid = 0.5 * (a + b);
        let deformed = def.dents.iter().chain(&def.bulges).any(|p| {
            let (lo, hi) = p.extent();
            mid > lo && mid < hi
        });
        let n = if deformed { ((b - a) / ds).ceil().max(1.0) as usize } else { 1 };
        if rings.len() + n > MAX_RINGS {
            return None;
        }
        rings.extend((1..=n).map(|i| if i == n { b } else { a + (b - a) * i as f64 / n as f64 }));
    }
    Some(Grid { around, rings })
}

/// The frame of a run's cross-section: axis origin (the `from` node), unit
/// direction, left and up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunFrame {
    pub origin: DVec3,
    pub dir: DVec3,
    pub left: DVec3,
    pub up: DVec3,
}

impl RunFrame {
    /// Unit radial direction at azimuth `theta`.
    pub fn radial(&self, theta: f64) -> DVec3 {
        let (s, c) = theta.sin_cos();
        self.left * c + self.up * s
    }

    /// `(s, theta, r)` of world point `p`: distance along the run from the
    /// origin, azimuth in [0, 2 pi), distance from the axis.
    pub fn coords(&self, p: DVec3) -> (f64, f64, f64) {
        let q = p - self.origin;
        let s = q.dot(self.dir);
        let radial = q - self.dir * s;
        let (x, y) = (radial.dot(self.left), radial.dot(self.up));
        (s, y.atan2(x).rem_euclid(TAU), x.hypot(y))
    }
}

/// The `n` wall vertices at `s` (azimuths `2 pi j / n`) of a deformed run.
pub fn ring(frame: &RunFrame, def: &Deform, r0: f64, s: f64, n: usize) -> Vec<DVec3> {
    (0..n)
        .map(|j| {
            let theta = TAU * j as f64 / n as f64;
            frame.origin + frame.dir * s + frame.radial(theta) * def.radius(r0, theta, s)
        })
        .collect()
}

/// Triangles (inward facing: front side towards the axis) of a deformed
/// round run on `grid`.
pub fn deformed_run_triangles(frame: &RunFrame, def: &Deform, r0: f64, grid: &Grid) -> Vec<[DVec3; 3]> {
    let n = grid.around;
    let rings: Vec<Vec<DVec3>> = grid.rings.iter().map(|&s| ring(frame, def, r0, s, n)).collect();
    let mut tris = Vec::with_capacity(2 * n * grid.rings.len().saturating_sub(1));
    for pair in rings.windows(2) {
        let (r0v, r1v) = (&pair[0], &pair[1]);
        for j in 0..n {
            let k = (j + 1) % n;
            // (b - a) runs along `dir`, (c - a) about along the azimuth
            // tangent e_theta, and dir x e_theta = -e_r: the
            // triangle (a, b, c) faces the axis.
            let (a, b, c, d) = (r0v[j], r1v[j], r1v[k], r0v[k]);
            tris.push([a, b, c]);
            tris.push([a, c, d]);
        }
    }
    tris
}

/// A fan of triangles closing polygon `ring` (convex, around `centre`),
/// facing `facing`.
pub fn fan(centre: DVec3, ring: &[DVec3], facing: DVec3) -> Vec<[DVec3; 3]> {
    let n = ring.len();
    (0..n)
        .map(|j| {
            let (a, b) = (ring[j], ring[(j + 1) % n]);
            if (a - centre).cross(b - centre).dot(facing) >= 0.0 { [centre, a, b] } else { [centre, b, a] }
        })
        .collect()
}

/// The four corners of a `width x height` rectangle centred on `centre`,
/// spanned by unit `left` and `up`, counter-clockwise seen along
/// `left x up`: left-bottom, left-top, right-top, right-bottom.
pub fn rect_corners(centre: DVec3, left: DVec3, up: DVec3, width: f64, height: f64) -> [DVec3; 4] {
    let (l, u) = (left * (width / 2.0), up * (height / 2.0));
    [centre + l - u, centre + l + u, centre - l + u, centre - l - u]
}

/// Quad `q` (a, b, c, d in order) as two triangles facing `facing`.
pub fn quad(q: [DVec3; 4], facing: DVec3) -> [[DVec3; 3]; 2] {
    let n = (q[1] - q[0]).cross(q[3] - q[0]);
    let q = if n.dot(facing) < 0.0 { [q[0], q[3], q[2], q[1]] } else { q };
    [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]
}

/// The walls of a straight rectangular duct from `a` along unit `dir` for
/// `len`, inward facing (8 triangles).
pub fn rect_run_triangles(a: DVec3, dir: DVec3, left: DVec3, up: DVec3, len: f64, width: f64, height: f64) -> Vec<[DVec3; 3]> {
    let c0 = rect_corners(a, left, up, width, height);
    let c1 = rect_corners(a + dir * len, left, up, width, height);
    let mut out = Vec::with_capacity(8);
    for k in 0..4 {
        let m = (k + 1) % 4;
        let mid = (c0[k] + c0[m]) * 0.5;
        out.extend(quad([c0[k], c1[k], c1[m], c0[m]], a - mid));
    }
    out
}

/// The steps of a rect bend of deflection `angle` whose outermost edge lies
/// `outer` from the bend centre: chord error at most
/// [`RECT_BEND_CHORD_TOLERANCE_M`].
pub fn rect_bend_steps(angle: f64, outer: f64) -> usize {
    let dphi = 2.0 * (1.0 - RECT_BEND_CHORD_TOLERANCE_M / outer).clamp(-1.0, 1.0).acos();
    ((angle / dphi).ceil() as usize).max(1)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dent() -> Patch {
        Patch { at_m: 1.5, azimuth_rad: FRAC_PI_2, amount_m: 0.01, half_width_rad: 20f64.to_radians(), half_length_m: 0.15 }
    }

    #[test]
    fn dent_profile_peaks_at_its_centre_and_vanishes_at_its_edge() {
        let p = dent();
        assert!((p.profile(FRAC_PI_2, 1.5) - 0.01).abs() < 1e-15);
        // cos^2(pi/4) cos^2(pi/4) = 1/4 at half the half-width and half-length.
        assert!((p.profile(FRAC_PI_2 + 10f64.to_radians(), 1.575) - 0.0025).abs() < 1e-15);
        // At the edge cos^2 vanishes up to round-off; beyond it exactly.
        assert!(p.profile(FRAC_PI_2, 1.65) < 1e-20);
        assert_eq!(p.profile(FRAC_PI_2, 1.6501), 0.0);
        assert_eq!(p.profile(FRAC_PI_2 + 20.01f64.to_radians(), 1.5), 0.0);
        // Wrapping: a dent at azimuth 0 reaches 2 pi - 10 deg.
        let q = Patch { azimuth_rad: 0.0, ..p };
        assert!(q.profile(TAU - 10f64.to_radians(), 1.5) > 0.0);
    }

    #[test]
    fn ellipse_diameters_are_those_of_the_ovality() {
        let d = Deform { ovality: 0.03, ovality_axis_rad: 30f64.to_radians(), ..Default::default() };
        let r0 = 0.2;
        let dmax = d.ellipse_radius(r0, 30f64.to_radians()) + d.ellipse_radius(r0, 210f64.to_radians());
        let dmin = d.ellipse_radius(r0, 120f64.to_radians()) + d.ellipse_radius(r0, 300f64.to_radians());
        assert!(((dmax - dmin) / (2.0 * r0) - 0.03).abs() < 1e-12);
    }

    /// The closed-form bounds hold against finite differences of the radius
    /// on a fine grid, for seeded random deformations.
    #[test]
    fn curvature_bounds_bound_finite_differences() {
        use rand::{Rng, SeedableRng};
        for seed in 0..20 {
            let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
            let r0 = 0.2;
            let p = Patch {
                at_m: 1.0,
                azimuth_rad: rng.random_range(0.0..TAU),
                amount_m: rng.random_range(0.001..0.05),
                half_width_rad: rng.random_range(0.1..1.5),
                half_length_m: rng.random_range(0.05..0.5),
            };
            let d =
                Deform { dents: vec![p], bulges: vec![], ovality: rng.random_range(0.0..0.3), ovality_axis_rad: rng.random_range(0.0..PI) };
            let k = d.curvature_bounds(r0);
            let h = 1e-4;
            let f = |t: f64| d.radius(r0, t, 1.0 + 0.3 * p.half_length_m);
            for i in 0..2000 {
                let t = TAU * i as f64 / 2000.0;
                let (rho, rt, rtt) = (f(t), (f(t + h) - f(t - h)) / (2.0 * h), (f(t + h) - 2.0 * f(t) + f(t - h)) / (h * h));
                // |P_tt| <= |rho_tt - rho| + 2 |rho_t| computed exactly; 1e-6
                // relative slack for the finite differences' round-off.
                let ptt = ((rtt - rho).powi(2) + 4.0 * rt * rt).sqrt() / (r0 * r0);
                assert!(ptt <= k.a * (1.0 + 1e-6), "seed {seed}: {ptt} > {}", k.a);
            }
        }
    }

    #[test]
    fn grid_steps_follow_the_bound() {
        let d = Deform { dents: vec![dent()], ..Default::default() };
        let g = grid(&d, 0.2, 0.0, 3.0).unwrap();
        let k = d.curvature_bounds(0.2);
        let du = TAU * 0.2 / g.around as f64;
        let ds = g.rings.windows(2).map(|w| w[1] - w[0]).filter(|&x| x < 0.2).fold(0.0, f64::max);
        let err = (du * du * (k.a + k.b) + ds * ds * (k.c + k.b)) / 8.0;
        assert!(err <= TESSELLATION_TOLERANCE_M * (1.0 + 1e-12), "{err}");
        // Rings: the ends, and the dent's extent subdivided.
        assert_eq!(g.rings[0], 0.0);
        assert_eq!(*g.rings.last().unwrap(), 3.0);
        let has = |x: f64| g.rings.iter().any(|&s| (s - x).abs() < 1e-12);
        assert!(has(1.35) && has(1.65));
        assert!(g.rings.iter().all(|&s| s == 0.0 || s == 3.0 || (1.35 - 1e-12..=1.65 + 1e-12).contains(&s)));
    }
}
