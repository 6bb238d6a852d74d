//! The nominal shape of a cross-section fitted to its points: a circle, an
//! ellipse (for ovality) or a rectangle (a duct). The laser-ring paper
//! measures its duct's width and height from the reconstructed section
//! (section 6.3, Table 3); these fits give those figures and the reference
//! the deformations of [`crate::ring::deform`] are measured from.
//!
//! Every fit is robust, because a dent, a bulge or a stray reflection must
//! not pull the nominal shape: an initial estimate that tolerates up to
//! half the points being wrong (the least median of squares over
//! deterministic point triples for the circle, a least-median grid search
//! over the angle for the rectangle), then Gauss-Newton (Levenberg-Marquardt
//! damped) on the geometric residuals, iteratively reweighted with Tukey's
//! biweight at `c = 4.685 sigma` (95 % efficiency under Gaussian noise),
//! `sigma` = 1.4826 MAD of the current residuals. Points beyond `c` weigh
//! nothing.
//!
//! * **Circle**: centre and radius; residual `|p - c| - R`.
//! * **Ellipse**: centre, semi-axes `a >= b` and the major axis's angle
//!   `phi` (rad, in [0, pi), measured from the sensor frame's `+x` towards
//!   `+y`, which is the same angle mod pi as the project's azimuth
//!   `atan2(-y, -x)`: 0 horizontal, pi/2 vertical). Initial conic by linear
//!   least squares with `A + C = 1`, then the radial residual `|q| -
//!   rho_e(q)` in the ellipse frame (close to the geometric distance for the
//!   near-circular sections of pipes).
//! * **Rectangle**: centre, width (along the axis at `angle` from
//!   horizontal), height, `angle` in (-pi/4, pi/4]; each point is assigned
//!   to the nearest side each iteration and its distance to that side's
//!   line is the residual.

use crate::ring::RingError;

/// Tukey biweight constant in units of sigma (95 % Gaussian efficiency).
pub const TUKEY_C: f64 = 4.685;

/// Fewest points a fit accepts (assumed: a few times the 5 parameters of
/// the largest model).
pub const MIN_FIT_POINTS: usize = 12;

/// Least sigma (m) of the weights (assumed: 1 um, far below any laser
/// stripe's noise, so noise-free sections do not divide by zero).
const MIN_SIGMA_M: f64 = 1e-6;

/// Iteration cap of the reweighted Gauss-Newton loops.
const MAX_ITER: usize = 100;

/// Relative parameter change at which the loops stop.
const STEP_TOL: f64 = 1e-12;

/// A fitted circle.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Circle {
    /// Centre (m, sensor frame).
    pub centre: [f64; 2],
    /// Radius (m).
    pub radius_m: f64,
    /// Residual sigma (m): the RMS of the inliers' residuals.
    pub sigma_m: f64,
    /// Points with a non-zero final weight.
    pub inliers: usize,
}

impl Circle {
    /// Signed radial deviation of `p`: positive inward (a dent).
    pub fn inward_deviation(&self, p: [f64; 2]) -> f64 {
        self.radius_m - (p[0] - self.centre[0]).hypot(p[1] - self.centre[1])
    }
}

/// A fitted ellipse.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ellipse {
    /// Centre (m, sensor frame).
    pub centre: [f64; 2],
    /// Semi-major axis (m).
    pub a_m: f64,
    /// Semi-minor axis (m).
    pub b_m: f64,
    /// Major axis angle (rad, [0, pi); module docs).
    pub angle_rad: f64,
    /// Residual sigma (m): the RMS of the inliers' residuals.
    pub sigma_m: f64,
    /// Points with a non-zero final weight.
    pub inliers: usize,
}

impl Ellipse {
    /// Ovality `(D_max - D_min) / D_nominal = 2 (a - b) / (a + b)`.
    pub fn ovality(&self) -> f64 {
        2.0 * (self.a_m - self.b_m) / (self.a_m + self.b_m)
    }

    /// The ellipse's radius along the direction of `p` from the centre, and
    /// `p`'s distance from the centre.
    fn radii(&self, p: [f64; 2]) -> (f64, f64) {
        ellipse_radii(&[self.centre[0], self.centre[1], self.a_m, self.b_m, self.angle_rad], p)
    }

    /// Signed radial deviation of `p`: positive inward.
    pub fn inward_deviation(&self, p: [f64; 2]) -> f64 {
        let (re, r) = self.radii(p);
        re - r
    }
}

/// A fitted rectangle.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rect {
    /// Centre (m, sensor frame).
    pub centre: [f64; 2],
    /// Extent along the axis at `angle_rad` (m).
    pub width_m: f64,
    /// Extent across it (m).
    pub height_m: f64,
    /// Angle of the width axis from the sensor's `+x` towards `+y` (rad,
    /// (-pi/4, pi/4]).
    pub angle_rad: f64,
    /// Residual sigma (m): the RMS of the inliers' residuals.
    pub sigma_m: f64,
    /// Points with a non-zero final weight.
    pub inliers: usize,
}

impl Rect {
    /// Signed distance of `p` to the nearest side: positive inside (a dent).
    pub fn inward_deviation(&self, p: [f64; 2]) -> f64 {
        let (x, y) = to_frame(self.centre, self.angle_rad, p);
        let (hw, hh) = (0.5 * self.width_m, 0.5 * self.height_m);
        let dx = hw - x.abs();
        let dy = hh - y.abs();
        if dx >= 0.0 && dy >= 0.0 {
            dx.min(dy)
        } else {
            // Outside: minus the distance to the boundary.
            -(dx.min(0.0).hypot(dy.min(0.0)))
        }
    }
}

fn to_frame(c: [f64; 2], angle: f64, p: [f64; 2]) -> (f64, f64) {
    let (s, co) = angle.sin_cos();
    let (dx, dy) = (p[0] - c[0], p[1] - c[1]);
    (co * dx + s * dy, -s * dx + co * dy)
}

fn check_points(points: &[[f64; 2]]) -> Result<(), RingError> {
    if points.len() < MIN_FIT_POINTS {
        return Err(RingError::Fit(format!("{} points; a shape fit needs at least {MIN_FIT_POINTS}", points.len())));
    }
    if let Some(i) = points.iter().position(|p| !(p[0].is_finite() && p[1].is_finite())) {
        return Err(RingError::Fit(format!("point {i} is not finite ({:?})", points[i])));
    }
    Ok(())
}

fn median(values: &mut [f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    let mid = values.len() / 2;
    let (_, m, _) = values.select_nth_unstable_by(mid, f64::total_cmp);
    *m
}

/// 1.4826 MAD about zero of residuals (the fits' residuals are centred).
fn robust_sigma(residuals: &[f64]) -> f64 {
    let mut a: Vec<f64> = residuals.iter().map(|r| r.abs()).collect();
    (1.4826 * median(&mut a)).max(MIN_SIGMA_M)
}

/// The RMS of the residuals the final weights keep (Tukey weight > 0 at
/// the final MAD sigma) and their count: the noise of the inliers, which
/// the MAD overstates when outliers or a defect are present (with 10 %
/// outliers the median of |r| sits at the inliers' 56th percentile, +13 %).
fn inlier_rms(r: &[f64], mad_sigma: f64) -> (f64, usize) {
    let c = TUKEY_C * mad_sigma;
    let (mut ss, mut n) = (0.0, 0usize);
    for ri in r.iter().filter(|ri| ri.abs() < c) {
        ss += ri * ri;
        n += 1;
    }
    if n == 0 { (mad_sigma, 0) } else { ((ss / n as f64).sqrt().max(MIN_SIGMA_M), n) }
}

fn tukey(r: f64, c: f64) -> f64 {
    let u = r / c;
    if u.abs() >= 1.0 { 0.0 } else { (1.0 - u * u).powi(2) }
}

/// Solves the `n x n` system `m x = b` by Gaussian elimination with partial
/// pivoting; `None` if singular.
#[allow(clippy::needless_range_loop)] // row operations read two rows of `m`
fn solve<const N: usize>(mut m: [[f64; N]; N], mut b: [f64; N]) -> Option<[f64; N]> {
    for col in 0..N {
        let piv = (col..N).max_by(|&i, &j| m[i][col].abs().total_cmp(&m[j][col].abs()))?;
        if m[piv][col].is_nan() || m[piv][col].abs() <= 1e-300 {
            return None;
        }
        m.swap(col, piv);
        b.swap(col, piv);
        for row in col + 1..N {
            let f = m[row][col] / m[col][col];
            for k in col..N {
                m[row][k] -= f * m[col][k];
            }
            b[row] -= f * b[col];
        }
    }
    let mut x = [0.0; N];
    for row in (0..N).rev() {
        let s: f64 = (row + 1..N).map(|k| m[row][k] * x[k]).sum();
        x[row] = (b[row] - s) / m[row][row];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Weighted, damped Gauss-Newton step for residuals `r` with Jacobian rows
/// `j` (d r / d params): `(J^T W J + lambda diag) dx = -J^T W r`.
fn gn_step<const N: usize>(rows: &[([f64; N], f64, f64)], lambda: f64) -> Option<[f64; N]> {
    let mut m = [[0.0; N]; N];
    let mut g = [0.0; N];
    for (jrow, r, w) in rows {
        for a in 0..N {
            g[a] -= w * jrow[a] * r;
            for b in 0..N {
                m[a][b] += w * jrow[a] * jrow[b];
            }
        }
    }
    for (a, row) in m.iter_mut().enumerate() {
        row[a] *= 1.0 + lambda;
    }
    solve(m, g)
}

/// The circle through three points; `None` if collinear.
fn circle3(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> Option<([f64; 2], f64)> {
    let d = 2.0 * (a[0] * (b[1] - c[1]) + b[0] * (c[1] - a[1]) + c[0] * (a[1] - b[1]));
    if d.abs() < 1e-18 {
        return None;
    }
    let (a2, b2, c2) = (a[0] * a[0] + a[1] * a[1], b[0] * b[0] + b[1] * b[1], c[0] * c[0] + c[1] * c[1]);
    let ux = (a2 * (b[1] - c[1]) + b2 * (c[1] - a[1]) + c2 * (a[1] - b[1])) / d;
    let uy = (a2 * (c[0] - b[0]) + b2 * (a[0] - c[0]) + c2 * (b[0] - a[0])) / d;
    let r = (a[0] - ux).hypot(a[1] - uy);
    r.is_finite().then_some(([ux, uy], r))
}

/// Number of deterministic triples the circle's least-median start tries
/// (assumed: with 10-40 % outliers, the chance that none of 64 spread
/// triples is clean is below 1e-9).
const LMEDS_TRIPLES: usize = 64;

/// Fits a circle robustly (module docs).
pub fn fit_circle(points: &[[f64; 2]]) -> Result<Circle, RingError> {
    check_points(points)?;
    let n = points.len();
    // Least median of squares over triples i, i + n/3, i + 2n/3 (spread
    // around the section, so well conditioned) at evenly spaced i.
    let mut best: Option<(f64, [f64; 2], f64)> = None;
    let mut res = vec![0.0; n];
    for t in 0..LMEDS_TRIPLES.min(n) {
        let i = t * n / LMEDS_TRIPLES.min(n);
        let Some((c, r)) = circle3(points[i], points[(i + n / 3) % n], points[(i + 2 * n / 3) % n]) else {
            continue;
        };
        for (k, p) in points.iter().enumerate() {
            res[k] = ((p[0] - c[0]).hypot(p[1] - c[1]) - r).abs();
        }
        let med = median(&mut res);
        if best.is_none_or(|b| med < b.0) {
            best = Some((med, c, r));
        }
    }
    let (_, c0, r0) = best.ok_or_else(|| RingError::Fit("every triple of points is collinear".to_string()))?;
    let mut x = [c0[0], c0[1], r0];
    let resid = |x: &[f64; 3], p: [f64; 2]| (p[0] - x[0]).hypot(p[1] - x[1]) - x[2];
    let mut sigma = 0.0;
    for _ in 0..MAX_ITER {
        let r: Vec<f64> = points.iter().map(|&p| resid(&x, p)).collect();
        sigma = robust_sigma(&r);
        let c = TUKEY_C * sigma;
        let rows: Vec<([f64; 3], f64, f64)> = points
            .iter()
            .zip(&r)
            .map(|(p, &ri)| {
                let d = (p[0] - x[0]).hypot(p[1] - x[1]).max(1e-300);
                ([-(p[0] - x[0]) / d, -(p[1] - x[1]) / d, -1.0], ri, tukey(ri, c))
            })
            .collect();
        let Some(dx) = gn_step(&rows, 1e-9) else { break };
        for k in 0..3 {
            x[k] += dx[k];
        }
        if dx.iter().map(|v| v.abs()).fold(0.0, f64::max) <= STEP_TOL * x[2].abs().max(1.0) {
            break;
        }
    }
    let r: Vec<f64> = points.iter().map(|&p| resid(&x, p)).collect();
    let (sigma, inliers) = inlier_rms(&r, sigma);
    if !(x[2] > 0.0 && x.iter().all(|v| v.is_finite())) {
        return Err(RingError::Fit(format!("the circle fit did not converge (radius {})", x[2])));
    }
    Ok(Circle { centre: [x[0], x[1]], radius_m: x[2], sigma_m: sigma, inliers })
}

/// `(rho_e, |q|)`: the ellipse `[cx, cy, a, b, phi]`'s radius along `p`'s
/// direction from the centre, and `p`'s distance from it.
fn ellipse_radii(e: &[f64; 5], p: [f64; 2]) -> (f64, f64) {
    let (x, y) = to_frame([e[0], e[1]], e[4], p);
    let r = x.hypot(y);
    if r == 0.0 {
        return (e[2].min(e[3]), 0.0);
    }
    let (ct, st) = (x / r, y / r);
    let re = e[2] * e[3] / ((e[3] * ct).powi(2) + (e[2] * st).powi(2)).sqrt();
    (re, r)
}

/// Fits an ellipse robustly (module docs).
pub fn fit_ellipse(points: &[[f64; 2]]) -> Result<Ellipse, RingError> {
    check_points(points)?;
    let circle = fit_circle(points)?;
    let c0 = TUKEY_C * circle.sigma_m;
    // Conic A x^2 + B xy + C y^2 + D x + E y + F = 0 with C = 1 - A, in
    // coordinates centred on the circle and scaled by its radius; the
    // circle's weights keep its outliers out.
    let s = circle.radius_m;
    let mut m = [[0.0; 5]; 5];
    let mut g = [0.0; 5];
    for p in points {
        let w = tukey(circle.inward_deviation(*p), c0);
        if w == 0.0 {
            continue;
        }
        let (x, y) = ((p[0] - circle.centre[0]) / s, (p[1] - circle.centre[1]) / s);
        let row = [x * x - y * y, x * y, x, y, 1.0];
        for a in 0..5 {
            g[a] += w * row[a] * (-y * y);
            for b in 0..5 {
                m[a][b] += w * row[a] * row[b];
            }
        }
    }
    let mut e = match solve(m, g).and_then(|q| conic_to_ellipse(q[0], q[1], 1.0 - q[0], q[2], q[3], q[4])) {
        Some([cx, cy, a, b, phi]) => [circle.centre[0] + cx * s, circle.centre[1] + cy * s, a * s, b * s, phi],
        None => [circle.centre[0], circle.centre[1], circle.radius_m, circle.radius_m, 0.0],
    };
    let resid = |e: &[f64; 5], p: [f64; 2]| {
        let (re, r) = ellipse_radii(e, p);
        r - re
    };
    let mut sigma = circle.sigma_m;
    for _ in 0..MAX_ITER {
        let r: Vec<f64> = points.iter().map(|&p| resid(&e, p)).collect();
        sigma = robust_sigma(&r);
        let c = TUKEY_C * sigma;
        // Central-difference Jacobian (the angle is ill-conditioned near a
        // circle; the damping keeps the step bounded there).
        let h = [1e-7 * s, 1e-7 * s, 1e-7 * s, 1e-7 * s, 1e-7];
        let rows: Vec<([f64; 5], f64, f64)> = points
            .iter()
            .zip(&r)
            .map(|(&p, &ri)| {
                let mut jrow = [0.0; 5];
                for k in 0..5 {
                    let (mut ep, mut em) = (e, e);
                    ep[k] += h[k];
                    em[k] -= h[k];
                    jrow[k] = (resid(&ep, p) - resid(&em, p)) / (2.0 * h[k]);
                }
                (jrow, ri, tukey(ri, c))
            })
            .collect();
        let Some(dx) = gn_step(&rows, 1e-6) else { break };
        for k in 0..5 {
            e[k] += dx[k];
        }
        if dx[..4].iter().map(|v| v.abs()).fold(0.0, f64::max) <= STEP_TOL * s.max(1.0) && dx[4].abs() <= 1e-10 {
            break;
        }
    }
    if !(e.iter().all(|v| v.is_finite()) && e[2] > 0.0 && e[3] > 0.0) {
        return Err(RingError::Fit("the ellipse fit did not converge".to_string()));
    }
    let (mut a, mut b, mut phi) = (e[2], e[3], e[4]);
    if b > a {
        std::mem::swap(&mut a, &mut b);
        phi += std::f64::consts::FRAC_PI_2;
    }
    let phi = phi.rem_euclid(std::f64::consts::PI);
    let r: Vec<f64> = points.iter().map(|&p| resid(&e, p)).collect();
    let (sigma, inliers) = inlier_rms(&r, sigma);
    Ok(Ellipse { centre: [e[0], e[1]], a_m: a, b_m: b, angle_rad: phi, sigma_m: sigma, inliers })
}

/// Centre, semi-axes and angle of the conic `A x^2 + B xy + C y^2 + D x + E
/// y + F = 0`, `None` unless it is a real ellipse.
fn conic_to_ellipse(a: f64, b: f64, c: f64, d: f64, e: f64, f: f64) -> Option<[f64; 5]> {
    let det = 4.0 * a * c - b * b;
    if det.is_nan() || det <= 0.0 {
        return None;
    }
    let cx = (b * e - 2.0 * c * d) / det;
    let cy = (b * d - 2.0 * a * e) / det;
    // Value at the centre: the conic is (q - c)^T M (q - c) = -f0.
    let f0 = f + 0.5 * (d * cx + e * cy);
    let phi = 0.5 * b.atan2(a - c);
    let (s, co) = phi.sin_cos();
    // Eigenvalues of M = [[a, b/2], [b/2, c]] along phi and phi + pi/2.
    let l1 = a * co * co + b * co * s + c * s * s;
    let l2 = a * s * s - b * co * s + c * co * co;
    let (ra, rb) = (-f0 / l1, -f0 / l2);
    if !(ra > 0.0 && rb > 0.0) {
        return None;
    }
    Some([cx, cy, ra.sqrt(), rb.sqrt(), phi])
}

/// Angles the rectangle's start tries (1 deg apart over 90 deg; assumed:
/// the refinement converges from within half a degree).
const RECT_ANGLE_STEPS: usize = 90;

/// Fits a rectangle robustly (module docs).
pub fn fit_rect(points: &[[f64; 2]]) -> Result<Rect, RingError> {
    check_points(points)?;
    let n = points.len();
    // Start: the point-wise median centre; for each trial angle the extents
    // are the 5th / 95th percentiles of the rotated coordinates, scored by
    // the median distance to the nearest side.
    let mut xs: Vec<f64> = points.iter().map(|p| p[0]).collect();
    let mut ys: Vec<f64> = points.iter().map(|p| p[1]).collect();
    let c0 = [median(&mut xs), median(&mut ys)];
    let mut best: Option<(f64, [f64; 5])> = None;
    let mut buf = vec![0.0; n];
    for k in 0..RECT_ANGLE_STEPS {
        let angle = -std::f64::consts::FRAC_PI_4 + (k as f64 + 1.0) * std::f64::consts::FRAC_PI_2 / RECT_ANGLE_STEPS as f64;
        let q: Vec<(f64, f64)> = points.iter().map(|&p| to_frame(c0, angle, p)).collect();
        let pct = |buf: &mut Vec<f64>, f: &dyn Fn(&(f64, f64)) -> f64, lo: bool| {
            for (b, v) in buf.iter_mut().zip(&q) {
                *b = f(v);
            }
            let idx = if lo { n / 20 } else { n - 1 - n / 20 };
            let (_, m, _) = buf.select_nth_unstable_by(idx, f64::total_cmp);
            *m
        };
        let (x0, x1) = (pct(&mut buf, &|v| v.0, true), pct(&mut buf, &|v| v.0, false));
        let (y0, y1) = (pct(&mut buf, &|v| v.1, true), pct(&mut buf, &|v| v.1, false));
        let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
        let (s, co) = angle.sin_cos();
        let centre = [c0[0] + co * cx - s * cy, c0[1] + s * cx + co * cy];
        let cand = [centre[0], centre[1], x1 - x0, y1 - y0, angle];
        for (b, &p) in buf.iter_mut().zip(points) {
            *b = rect_residual(&cand, p).0.abs();
        }
        let med = median(&mut buf);
        if best.is_none_or(|b| med < b.0) {
            best = Some((med, cand));
        }
    }
    let Some((_, mut x)) = best else {
        return Err(RingError::Fit("no rectangle start".to_string()));
    };
    let mut sigma = 0.0;
    for _ in 0..MAX_ITER {
        let rs: Vec<(f64, [f64; 5])> = points.iter().map(|&p| rect_residual(&x, p)).collect();
        let r: Vec<f64> = rs.iter().map(|v| v.0).collect();
        sigma = robust_sigma(&r);
        let c = TUKEY_C * sigma;
        let rows: Vec<([f64; 5], f64, f64)> = rs.iter().map(|(ri, j)| (*j, *ri, tukey(*ri, c))).collect();
        let Some(dx) = gn_step(&rows, 1e-9) else { break };
        for k in 0..5 {
            x[k] += dx[k];
        }
        if dx.iter().map(|v| v.abs()).fold(0.0, f64::max) <= STEP_TOL * x[2].abs().max(1.0) {
            break;
        }
    }
    if !(x.iter().all(|v| v.is_finite()) && x[2] > 0.0 && x[3] > 0.0) {
        return Err(RingError::Fit("the rectangle fit did not converge".to_string()));
    }
    // Normalise the angle to (-pi/4, pi/4], swapping width and height.
    let (mut w, mut h, mut a) = (x[2], x[3], x[4]);
    while a > std::f64::consts::FRAC_PI_4 {
        a -= std::f64::consts::FRAC_PI_2;
        std::mem::swap(&mut w, &mut h);
    }
    while a <= -std::f64::consts::FRAC_PI_4 {
        a += std::f64::consts::FRAC_PI_2;
        std::mem::swap(&mut w, &mut h);
    }
    let r: Vec<f64> = points.iter().map(|&p| rect_residual(&x, p).0).collect();
    let (sigma, inliers) = inlier_rms(&r, sigma);
    Ok(Rect { centre: [x[0], x[1]], width_m: w, height_m: h, angle_rad: a, sigma_m: sigma, inliers })
}

/// Residual of `p` against the rectangle `[cx, cy, w, h, angle]` (distance
/// to the nearest side's line, positive outside) and its gradient.
fn rect_residual(x: &[f64; 5], p: [f64; 2]) -> (f64, [f64; 5]) {
    let (s, co) = x[4].sin_cos();
    let (dx, dy) = (p[0] - x[0], p[1] - x[1]);
    let (u, v) = (co * dx + s * dy, -s * dx + co * dy);
    let (hw, hh) = (0.5 * x[2], 0.5 * x[3]);
    // du/dangle = v, dv/dangle = -u; du/dcx = -co, du/dcy = -s, dv/dcx = s, dv/dcy = -co.
    if (u.abs() - hw).abs() <= (v.abs() - hh).abs() {
        let sg = u.signum();
        (sg * u - hw, [-sg * co, -sg * s, -0.5, 0.0, sg * v])
    } else {
        let sg = v.signum();
        (sg * v - hh, [sg * s, -sg * co, 0.0, -0.5, -sg * u])
    }
}
