//! Robust fit of the pipe model to a point cloud (the pipe-navigation paper section 3.1).
//!
//! The model is the seed's cylinder, five parameters `(x0, y0, x1, y1, r)`
//! ([`PipeAxis`]: the axis crosses `z = 0` at `(x0, y0)` and `z = 1 m` at
//! `(x1, y1)`), optionally widened into a cone by a steepness `k`:
//!
//! ```text
//! radius(h) = r + k h        (k = d radius / d h; k = 0 is the cylinder)
//! ```
//!
//! with `h` the pipe-frame distance along the axis from the focal plane.
//! The seed's Figure 9 plots `rho(1 m) / rho(0) = 1 + k / r`; a narrowing
//! cone (`k < 0`) has its apex at `h = -r / k` ahead of the camera.
//!
//! The orthogonal distance from a point at pipe-frame `(h, rho)` to the
//! (double) cone is exact in the `(h, rho)` half-plane, where the surface is
//! the line `rho = |r + k h|`:
//!
//! ```text
//! d = | rho - |r + k h| | / sqrt(1 + k^2)
//! ```
//!
//! The cost is the M-SAC criterion of the seed's equation 2,
//! `R = sum_i min(d_i^2, t^2)`, minimised by the Nelder-Mead simplex. The
//! cost loop runs over structure-of-arrays f32 points in blocks of eight
//! lanes so that it vectorises; it allocates nothing.

use crate::pipe::PipeAxis;
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Which surface a fit describes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelKind {
    Cylinder,
    Cone,
}

/// A cylinder (`steepness == 0`) or cone around a [`PipeAxis`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PipeModel {
    pub axis: PipeAxis,
    /// `k = d radius / d h` (dimensionless); 0 for a cylinder.
    pub steepness: f64,
}

impl PipeModel {
    /// A cylinder on the camera's optical axis.
    pub fn on_camera_axis(r: f64) -> Self {
        PipeModel { axis: PipeAxis { x0: 0.0, y0: 0.0, x1: 0.0, y1: 0.0, r }, steepness: 0.0 }
    }

    pub fn cylinder(axis: PipeAxis) -> Self {
        PipeModel { axis, steepness: 0.0 }
    }

    /// Radius at pipe-frame distance `h` (never negative: the double cone).
    pub fn radius_at(&self, h: f64) -> f64 {
        (self.axis.r + self.steepness * h).abs()
    }

    /// Distance ahead (along h) of the apex of a narrowing cone; `None` for
    /// a cylinder or a widening cone.
    pub fn apex_distance(&self) -> Option<f64> {
        if self.steepness < 0.0 { Some(-self.axis.r / self.steepness) } else { None }
    }

    /// Orthogonal distance from a camera-frame point to the surface.
    pub fn distance(&self, p: DVec3) -> f64 {
        let c = self.axis.coords(p);
        (c.r - self.radius_at(c.h)).abs() / (1.0 + self.steepness * self.steepness).sqrt()
    }

    /// Distance `t` along the unit ray `d` from the camera centre to where it
    /// first meets the surface (the part with `r + k h >= 0`), or `None`.
    pub fn ray_intersection(&self, d: DVec3) -> Option<f64> {
        let u = self.axis.direction();
        let o = self.axis.origin();
        let k = self.steepness;
        let r = self.axis.r;
        // Point t d: h(t) = du t + h0, radial(t) = a t + b.
        let du = d.dot(u);
        let w = -o;
        let h0 = w.dot(u);
        let a = d - u * du;
        let b = w - u * h0;
        let r0 = r + k * h0;
        // |a t + b|^2 = (r0 + k du t)^2
        let qa = a.dot(a) - k * k * du * du;
        let qb = 2.0 * (a.dot(b) - k * du * r0);
        let qc = b.dot(b) - r0 * r0;
        let valid = |t: f64| t > 0.0 && r0 + k * du * t >= 0.0;
        if qa.abs() < 1e-15 {
            if qb.abs() < 1e-15 {
                return None;
            }
            let t = -qc / qb;
            return valid(t).then_some(t);
        }
        let disc = qb * qb - 4.0 * qa * qc;
        if disc < 0.0 {
            return None;
        }
        let s = disc.sqrt();
        // Numerically stable roots.
        let q = -0.5 * (qb + qb.signum() * s);
        let (mut t1, mut t2) = (q / qa, if q != 0.0 { qc / q } else { q / qa });
        if t1 > t2 {
            std::mem::swap(&mut t1, &mut t2);
        }
        if valid(t1) {
            Some(t1)
        } else if valid(t2) {
            Some(t2)
        } else {
            None
        }
    }

    fn to_params(self) -> [f64; 6] {
        let a = self.axis;
        [a.x0, a.y0, a.x1, a.y1, a.r, self.steepness]
    }

    fn from_params(p: &[f64]) -> Self {
        PipeModel { axis: PipeAxis { x0: p[0], y0: p[1], x1: p[2], y1: p[3], r: p[4] }, steepness: p.get(5).copied().unwrap_or(0.0) }
    }
}

/// Points for fitting, structure of arrays, f32 (sub-micron precision at a
/// few metres, twice the SIMD lanes of f64).
#[derive(Debug, Clone, Default)]
pub struct FitPoints {
    pub x: Vec<f32>,
    pub y: Vec<f32>,
    pub z: Vec<f32>,
}

impl FitPoints {
    pub fn with_capacity(n: usize) -> Self {
        FitPoints { x: Vec::with_capacity(n), y: Vec::with_capacity(n), z: Vec::with_capacity(n) }
    }
    pub fn clear(&mut self) {
        self.x.clear();
        self.y.clear();
        self.z.clear();
    }
    pub fn push(&mut self, p: DVec3) {
        self.x.push(p.x as f32);
        self.y.push(p.y as f32);
        self.z.push(p.z as f32);
    }
    pub fn len(&self) -> usize {
        self.x.len()
    }
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
    pub fn get(&self, i: usize) -> DVec3 {
        DVec3::new(self.x[i] as f64, self.y[i] as f64, self.z[i] as f64)
    }
}

const LANES: usize = 8;

/// Per-point residual loss: `min(d^2, t^2)` (M-SAC) or `d^2` (least
/// squares, for comparison).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Loss {
    /// The pipe-navigation paper equation 2 with threshold `t` (metres).
    Msac { t: f64 },
    /// Plain least squares: what M-SAC is measured against.
    LeastSquares,
}

/// The cost of `model` over `pts`: `sum_i loss(d_i)` (m^2).
pub fn cost(pts: &FitPoints, model: &PipeModel, loss: Loss) -> f64 {
    let a = model.axis;
    let u = a.direction();
    let (x0, y0) = (a.x0 as f32, a.y0 as f32);
    let (ux, uy, uz) = (u.x as f32, u.y as f32, u.z as f32);
    let r = a.r as f32;
    let k = model.steepness as f32;
    let inv_s2 = (1.0 / (1.0 + model.steepness * model.steepness)) as f32;
    let t2 = match loss {
        Loss::Msac { t } => (t * t) as f32,
        Loss::LeastSquares => f32::INFINITY,
    };
    let n = pts.len();
    let body = n - n % LANES;
    let mut total = 0.0f64;
    let mut acc = [0.0f32; LANES];
    let mut block = 0usize;
    let (xs, ys, zs) = (&pts.x[..n], &pts.y[..n], &pts.z[..n]);
    let mut i = 0;
    while i < body {
        let (xc, yc, zc) = (&xs[i..i + LANES], &ys[i..i + LANES], &zs[i..i + LANES]);
        for l in 0..LANES {
            let qx = xc[l] - x0;
            let qy = yc[l] - y0;
            let qz = zc[l];
            let h = qx * ux + qy * uy + qz * uz;
            let rho2 = (qx * qx + qy * qy + qz * qz - h * h).max(0.0);
            let e = rho2.sqrt() - (r + k * h).abs();
            acc[l] += (e * e * inv_s2).min(t2);
        }
        i += LANES;
        block += 1;
        // Flush the f32 lanes into f64 every 64 blocks (512 points) so the
        // sum keeps f64 precision over tens of thousands of points.
        if block == 64 {
            total += acc.iter().map(|&v| v as f64).sum::<f64>();
            acc = [0.0; LANES];
            block = 0;
        }
    }
    total += acc.iter().map(|&v| v as f64).sum::<f64>();
    for j in body..n {
        let qx = xs[j] - x0;
        let qy = ys[j] - y0;
        let qz = zs[j];
        let h = qx * ux + qy * uy + qz * uz;
        let rho2 = (qx * qx + qy * qy + qz * qz - h * h).max(0.0);
        let e = rho2.sqrt() - (r + k * h).abs();
        total += (e * e * inv_s2).min(t2) as f64;
    }
    total
}

/// Relative cost tolerance of [`nelder_mead`], on top of its absolute one.
pub const FTOL_REL: f64 = 1e-6;

/// Outcome of one Nelder-Mead run.
#[derive(Debug, Clone)]
pub struct Simplex<const N: usize> {
    pub x: [f64; N],
    pub f: f64,
    pub iterations: usize,
    pub evaluations: usize,
    pub converged: bool,
}

/// Minimises `f` by the Nelder-Mead simplex method with the
/// dimension-adaptive coefficients of Gao and Han (2012), which keep the
/// method effective in 5-6 dimensions. The initial simplex is `x0` plus
/// `x0 + step[i] e_i`. Converged when every vertex lies within `xtol`
/// (max norm) of the best and their costs within `ftol + FTOL_REL * |f|`
/// of its cost `f`.
pub fn nelder_mead<const N: usize>(
    mut f: impl FnMut(&[f64; N]) -> f64,
    x0: [f64; N],
    step: [f64; N],
    xtol: f64,
    ftol: f64,
    max_iterations: usize,
) -> Simplex<N> {
    let n = N as f64;
    let (alpha, beta, gamma, delta) = (1.0, 1.0 + 2.0 / n, 0.75 - 1.0 / (2.0 * n), 1.0 - 1.0 / n);
    let mut evals = 0usize;
    let mut eval = |x: &[f64; N], evals: &mut usize| {
        *evals += 1;
        let v = f(x);
        if v.is_nan() { f64::INFINITY } else { v }
    };
    let mut xs: Vec<[f64; N]> = Vec::with_capacity(N + 1);
    let mut fs: Vec<f64> = Vec::with_capacity(N + 1);
    xs.push(x0);
    fs.push(eval(&x0, &mut evals));
    for i in 0..N {
        let mut x = x0;
        x[i] += step[i];
        fs.push(eval(&x, &mut evals));
        xs.push(x);
    }
    let mut order: Vec<usize> = (0..=N).collect();
    let mut iterations = 0;
    let mut converged = false;
    loop {
        order.sort_by(|&a, &b| fs[a].total_cmp(&fs[b]));
        let (best, worst, second) = (order[0], order[N], order[N - 1]);
        let spread_x = xs.iter().map(|x| x.iter().zip(&xs[best]).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max)).fold(0.0, f64::max);
        // Costs summed over f32 points carry relative noise near 1e-7, so
        // the cost spread is also measured relative to the best cost.
        if spread_x <= xtol && (fs[worst] - fs[best]).abs() <= ftol + FTOL_REL * fs[best].abs() {
            converged = true;
            break;
        }
        if iterations >= max_iterations {
            break;
        }
        iterations += 1;
        let mut c = [0.0; N];
        for &i in &order[..N] {
            for d in 0..N {
                c[d] += xs[i][d] / n;
            }
        }
        let along = |s: f64, xw: &[f64; N]| {
            let mut x = [0.0; N];
            for d in 0..N {
                x[d] = c[d] + s * (xw[d] - c[d]);
            }
            x
        };
        let xw = xs[worst];
        let xr = along(-alpha, &xw);
        let fr = eval(&xr, &mut evals);
        if fr < fs[best] {
            let xe = along(-alpha * beta, &xw);
            let fe = eval(&xe, &mut evals);
            if fe < fr {
                xs[worst] = xe;
                fs[worst] = fe;
            } else {
                xs[worst] = xr;
                fs[worst] = fr;
            }
            continue;
        }
        if fr < fs[second] {
            xs[worst] = xr;
            fs[worst] = fr;
            continue;
        }
        let (xc, fc, accept) = if fr < fs[worst] {
            let xc = along(-alpha * gamma, &xw);
            let fc = eval(&xc, &mut evals);
            (xc, fc, fc <= fr)
        } else {
            let xc = along(gamma, &xw);
            let fc = eval(&xc, &mut evals);
            (xc, fc, fc < fs[worst])
        };
        if accept {
            xs[worst] = xc;
            fs[worst] = fc;
            continue;
        }
        let xb = xs[best];
        for i in 0..=N {
            if i == best {
                continue;
            }
            for d in 0..N {
                xs[i][d] = xb[d] + delta * (xs[i][d] - xb[d]);
            }
            fs[i] = eval(&xs[i], &mut evals);
        }
    }
    let best = order[0];
    Simplex { x: xs[best], f: fs[best], iterations, evaluations: evals, converged }
}

/// Why a fit was rejected.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, thiserror::Error)]
#[serde(tag = "reason", rename_all = "snake_case")]
pub enum FitFailure {
    #[error("too few points: {points} (need {needed})")]
    TooFewPoints { points: usize, needed: usize },
    #[error("simplex did not converge in {iterations} iterations")]
    NoConvergence { iterations: usize },
    #[error("fitted parameters are not finite")]
    NotFinite,
    #[error("radius {radius_m:.3} m outside [{min_m}, {max_m}] m")]
    Radius { radius_m: f64, min_m: f64, max_m: f64 },
    #[error("axis tilted {tilt_deg:.1} degrees from the optical axis (limit {max_deg})")]
    Tilt { tilt_deg: f64, max_deg: f64 },
    #[error("only {fraction:.2} of the points are inliers (need {needed})")]
    FewInliers { fraction: f64, needed: f64 },
    #[error("inliers cover {sectors} of 8 theta sectors (need {needed})")]
    Coverage { sectors: usize, needed: usize },
    #[error("no frame data: {0}")]
    Frame(String),
}

/// A fit that passed its checks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fit {
    pub kind: ModelKind,
    pub model: PipeModel,
    /// M-SAC cost `R` of equation 2 (m^2).
    pub cost: f64,
    /// Its threshold `t` (infinite for least squares).
    pub threshold_m: f64,
    /// Points the cost ran over.
    pub points: usize,
    /// Points within the outlier threshold.
    pub inliers: usize,
    pub iterations: usize,
    pub evaluations: usize,
}

/// Settings of one fit (taken from [`crate::config::FitConfig`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitSettings {
    pub loss: Loss,
    /// Points within this of the surface are inliers for the checks.
    pub inlier_threshold_m: f64,
    /// Simplex restarts after the first convergence (see [`fit`]).
    pub max_restarts: usize,
    pub tolerance_m: f64,
    pub max_iterations: usize,
    pub min_points: usize,
    pub min_inlier_fraction: f64,
    pub min_theta_sectors: usize,
    pub min_radius_m: f64,
    pub max_radius_m: f64,
    pub max_tilt_deg: f64,
}

impl FitSettings {
    pub fn from_config(c: &crate::config::FitConfig) -> Self {
        FitSettings {
            loss: Loss::Msac { t: c.outlier_threshold_m },
            inlier_threshold_m: c.outlier_threshold_m,
            max_restarts: MAX_RESTARTS,
            tolerance_m: c.tolerance_m,
            max_iterations: c.max_iterations,
            min_points: c.min_points,
            min_inlier_fraction: c.min_inlier_fraction,
            min_theta_sectors: c.min_theta_sectors,
            min_radius_m: c.min_radius_m,
            max_radius_m: c.max_radius_m,
            max_tilt_deg: c.max_tilt_deg,
        }
    }
}

/// Default restarts of the simplex after its first convergence (see
/// [`fit`]); a warm start from the previous frame makes none.
pub const MAX_RESTARTS: usize = 3;

fn run_simplex(
    pts: &FitPoints,
    kind: ModelKind,
    p0: [f64; 6],
    step: f64,
    s: &FitSettings,
    ftol: f64,
) -> ([f64; 6], f64, usize, usize, bool) {
    match kind {
        ModelKind::Cylinder => {
            let x0 = [p0[0], p0[1], p0[2], p0[3], p0[4]];
            let r = nelder_mead(
                |p: &[f64; 5]| cost(pts, &PipeModel::from_params(p), s.loss),
                x0,
                [step; 5],
                s.tolerance_m,
                ftol,
                s.max_iterations,
            );
            let x = [r.x[0], r.x[1], r.x[2], r.x[3], r.x[4], 0.0];
            (x, r.f, r.iterations, r.evaluations, r.converged)
        }
        ModelKind::Cone => {
            let r = nelder_mead(
                |p: &[f64; 6]| cost(pts, &PipeModel::from_params(p), s.loss),
                p0,
                [step; 6],
                s.tolerance_m,
                ftol,
                s.max_iterations,
            );
            (r.x, r.f, r.iterations, r.evaluations, r.converged)
        }
    }
}

/// Fits a cylinder or cone to `pts` from `init` with initial simplex step
/// `step` (metres; the steepness gets the same number), then checks it.
pub fn fit(pts: &FitPoints, kind: ModelKind, init: &PipeModel, step: f64, s: &FitSettings) -> Result<Fit, FitFailure> {
    if pts.len() < s.min_points {
        return Err(FitFailure::TooFewPoints { points: pts.len(), needed: s.min_points });
    }
    let p0 = init.to_params();
    // Costs are sums over points: stop when the simplex's cost spread is
    // below what moving every point by a tenth of the parameter tolerance
    // would change (`n (tol / 10)^2`), so that the cost criterion does not
    // keep the simplex shrinking far below `tolerance_m` (near the minimum
    // the cost changes quadratically: an xtol of 1e-4 m is a cost change of
    // about n 1e-8).
    let ftol = pts.len() as f64 * (0.1 * s.tolerance_m).powi(2);
    // Nelder-Mead can settle on a degenerate simplex short of the minimum;
    // restarting from the best vertex with a fresh simplex (of half the
    // step each time) until the cost stops falling is the usual remedy.
    let mut x = p0;
    let mut step = step;
    let (mut best_f, mut simplex_iters, mut evals) = (f64::INFINITY, 0usize, 0usize);
    let mut converged = false;
    for _attempt in 0..=s.max_restarts {
        let (xn, fval, it, ev, conv) = run_simplex(pts, kind, x, step, s, ftol);
        simplex_iters += it;
        evals += ev;
        converged = conv;
        if !conv {
            break;
        }
        let improved = best_f - fval > ftol;
        if fval < best_f {
            best_f = fval;
            x = xn;
        }
        if !improved {
            break;
        }
        step *= 0.5;
    }
    let model = PipeModel::from_params(&x);
    if !converged {
        return Err(FitFailure::NoConvergence { iterations: simplex_iters });
    }
    let p = model.to_params();
    if p.iter().any(|v| !v.is_finite()) {
        return Err(FitFailure::NotFinite);
    }
    // The double cone is symmetric in the sign of (r, k): report r > 0.
    let mut model = model;
    if model.axis.r < 0.0 {
        model.axis.r = -model.axis.r;
        model.steepness = -model.steepness;
    }
    // The radius at h = 1 m (mid-range of the fitted points) must be a
    // pipe's, and the cone must not flare beyond that at the camera.
    let radius = model.radius_at(1.0);
    if !(s.min_radius_m..=s.max_radius_m).contains(&radius) || model.axis.r > s.max_radius_m {
        return Err(FitFailure::Radius { radius_m: radius, min_m: s.min_radius_m, max_m: s.max_radius_m });
    }
    let tilt = model.axis.tilt_rad().to_degrees();
    if tilt > s.max_tilt_deg {
        return Err(FitFailure::Tilt { tilt_deg: tilt, max_deg: s.max_tilt_deg });
    }
    let (inliers, sectors) = inlier_stats(pts, &model, s.inlier_threshold_m);
    let fraction = inliers as f64 / pts.len() as f64;
    if fraction < s.min_inlier_fraction {
        return Err(FitFailure::FewInliers { fraction, needed: s.min_inlier_fraction });
    }
    if sectors < s.min_theta_sectors {
        return Err(FitFailure::Coverage { sectors, needed: s.min_theta_sectors });
    }
    Ok(Fit {
        kind,
        cost: cost(pts, &model, s.loss),
        threshold_m: match s.loss {
            Loss::Msac { t } => t,
            Loss::LeastSquares => f64::INFINITY,
        },
        model,
        points: pts.len(),
        inliers,
        iterations: simplex_iters,
        evaluations: evals,
    })
}

/// Inlier count and the number of the 8 theta sectors (45 degrees each)
/// that hold at least 1 % of the inliers.
fn inlier_stats(pts: &FitPoints, model: &PipeModel, t: f64) -> (usize, usize) {
    let u = model.axis.direction();
    let left = (DVec3::NEG_X - u * u.x).normalize_or_zero();
    let up = u.cross(left).normalize_or_zero();
    let o = model.axis.origin();
    let inv_s = 1.0 / (1.0 + model.steepness * model.steepness).sqrt();
    let mut counts = [0usize; 8];
    let mut inliers = 0;
    for i in 0..pts.len() {
        let q = pts.get(i) - o;
        let h = q.dot(u);
        let radial = q - u * h;
        let e = (radial.length() - model.radius_at(h)).abs() * inv_s;
        if e < t {
            inliers += 1;
            let (a, b) = (radial.dot(left), radial.dot(up));
            // Octant of (a, b) by sign tests (no atan2 per point).
            let sector = match (a >= 0.0, b >= 0.0, a.abs() >= b.abs()) {
                (true, true, true) => 0,
                (true, true, false) => 1,
                (false, true, false) => 2,
                (false, true, true) => 3,
                (false, false, true) => 4,
                (false, false, false) => 5,
                (true, false, false) => 6,
                (true, false, true) => 7,
            };
            counts[sector] += 1;
        }
    }
    let min = (inliers / 100).max(1);
    (inliers, counts.iter().filter(|&&c| c >= min).count())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn nelder_mead_finds_rosenbrock_minimum() {
        // Independent expectation: Rosenbrock's minimum is (1, 1, 1, 1) with
        // value 0.
        let r = nelder_mead(
            |x: &[f64; 4]| (0..3).map(|i| 100.0 * (x[i + 1] - x[i] * x[i]).powi(2) + (1.0 - x[i]).powi(2)).sum(),
            [-1.2, 1.0, -1.2, 1.0],
            [0.5; 4],
            1e-9,
            1e-14,
            20000,
        );
        assert!(r.converged);
        for v in r.x {
            assert!((v - 1.0).abs() < 1e-5, "{:?}", r.x);
        }
    }

    #[test]
    fn nelder_mead_reports_non_convergence() {
        let r = nelder_mead(|x: &[f64; 2]| x[0] * x[0] + x[1] * x[1], [3.0, 4.0], [1.0; 2], 1e-12, 0.0, 5);
        assert!(!r.converged);
        assert_eq!(r.iterations, 5);
    }

    #[test]
    fn cone_distance_matches_brute_force_nearest_point() {
        // Independent check: the nearest point found by dense sampling of
        // the cone's (h, rho) generator line.
        let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
        for _ in 0..200 {
            let m = PipeModel {
                axis: PipeAxis {
                    x0: rng.random_range(-0.1..0.1),
                    y0: rng.random_range(-0.1..0.1),
                    x1: rng.random_range(-0.1..0.1),
                    y1: rng.random_range(-0.1..0.1),
                    r: rng.random_range(0.15..0.35),
                },
                steepness: rng.random_range(-0.08..0.08),
            };
            let p = DVec3::new(rng.random_range(-0.4..0.4), rng.random_range(-0.4..0.4), rng.random_range(0.2..1.5));
            let c = m.axis.coords(p);
            let mut best = f64::INFINITY;
            for i in 0..=40000 {
                let h = -1.0 + 4.0 * i as f64 / 40000.0;
                let rho = m.radius_at(h);
                best = best.min(((c.h - h).powi(2) + (c.r - rho).powi(2)).sqrt());
            }
            // Sampling step 1e-4 m bounds the brute-force error by 1e-4.
            assert!((m.distance(p) - best).abs() < 1e-4, "{} vs {best}", m.distance(p));
        }
    }

    #[test]
    fn ray_intersection_lands_on_surface() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
        for _ in 0..500 {
            let m = PipeModel {
                axis: PipeAxis {
                    x0: rng.random_range(-0.05..0.05),
                    y0: rng.random_range(-0.05..0.05),
                    x1: rng.random_range(-0.1..0.1),
                    y1: rng.random_range(-0.1..0.1),
                    r: rng.random_range(0.15..0.3),
                },
                steepness: rng.random_range(-0.06..0.06),
            };
            let d = DVec3::new(rng.random_range(-0.4..0.4), rng.random_range(-0.4..0.4), 1.0).normalize();
            if let Some(t) = m.ray_intersection(d) {
                // The camera is inside, so the hit is on the surface and no
                // earlier point of the ray is.
                assert!(m.distance(d * t) < 1e-9);
                assert!(m.axis.coords(d * (t * 0.5)).r < m.radius_at(m.axis.coords(d * (t * 0.5)).h));
            }
        }
    }

    #[test]
    fn f32_cost_matches_f64_reference() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
        let m = PipeModel { axis: PipeAxis { x0: 0.02, y0: -0.01, x1: 0.05, y1: 0.03, r: 0.21 }, steepness: -0.03 };
        let mut pts = FitPoints::default();
        for _ in 0..1003 {
            pts.push(DVec3::new(rng.random_range(-0.3..0.3), rng.random_range(-0.3..0.3), rng.random_range(0.1..1.5)));
        }
        let t = 0.1;
        let reference: f64 = (0..pts.len()).map(|i| m.distance(pts.get(i)).powi(2).min(t * t)).sum();
        let c = cost(&pts, &m, Loss::Msac { t });
        // f32 point arithmetic: relative error ~1e-6 per term.
        assert!((c - reference).abs() < 1e-5 * reference, "{c} vs {reference}");
    }
}
