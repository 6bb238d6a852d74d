//! Best-fit geometric primitives in point clouds, with inlier/outlier
//! segmentation (the grasping paper, section III).
//!
//! A [`Primitive`] is a plane, sphere, cylinder or cone given by its pose
//! and shape parameters. [`Primitive::distance`] is the signed orthogonal
//! (Euclidean) distance of a point to its surface, positive outside: exact
//! for the plane, the sphere and the infinite cylinder; for the cone the
//! distance to the infinite one-sheeted cone surface from the apex along
//! the axis.
//!
//! Fitting minimises the sum of squared orthogonal distances (the grasping
//! paper's equation 6 with the weighting `P'P = I`) by Levenberg-Marquardt
//! on nalgebra normal equations ([`sphere::fit_sphere`],
//! [`cylinder::fit_cylinder`], [`cone::fit_cone`]). The caller names the
//! primitive kind and may give an initial pose (the paper's manual mode);
//! without one, a closed-form estimate starts the fit (algebraic sphere,
//! circle fits across the covariance axes for the cylinder, the same
//! circle fits as cones of half-angle 0 for the cone). Planes are fitted by [`crate::plane`].
//!
//! Segmentation: points within `k * sigma` of the surface are inliers,
//! `sigma` the noise level the caller gives (the paper takes the error of
//! fit "an order of magnitude of the noise level"). The fit alternates
//! least squares on the inliers and re-segmentation until the inlier set
//! stops changing, or the truncated cost `sum min(d^2, (k sigma)^2)` over
//! all points (the M-SAC cost of [`crate::fit`]) falls by less than 1e-6
//! of itself. The band
//! starts wider (three times the median distance to the initial estimate)
//! and halves each round down to `k * sigma`, so that a rough start still
//! collects its surface. With several starts (the automatic cylinder and
//! cone), each is fitted until its first round at the final band and the
//! one of lowest truncated cost is fitted to the end.
//!
//! Degenerate input (too few usable points, collinear or coplanar points
//! where they fix no primitive, NaN) gives a [`PrimitiveError`], never a
//! panic; non-finite points are ignored. Nothing here draws random
//! numbers: the same points give the same fit.

/// The automatic mode: hypotheses from principal curvatures, composites (caps, boxes).
pub mod auto;
pub mod cone;
pub mod cylinder;
pub mod fixed;
pub mod sphere;

use crate::plane::sym_eigen3;
use crate::plane::{Plane, SymEigen3};
use glam::DVec3;
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

pub use cone::Cone;
pub use cylinder::Cylinder;
pub use sphere::Sphere;

pub use cone::fit_cone;
pub use cylinder::fit_cylinder;
pub use fixed::{fit_cylinder_fixed_radius, fit_sphere_fixed_radius};
pub use sphere::fit_sphere;

/// Why a primitive could not be fitted, or an input was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PrimitiveError {
    #[error("too few usable points: {points} (need {needed})")]
    TooFewPoints { points: usize, needed: usize },
    #[error("degenerate points: {0}")]
    Degenerate(&'static str),
    #[error("the fit has {inliers} inliers (need {needed})")]
    NoConsensus { inliers: usize, needed: usize },
    #[error("the fit diverged: {0}")]
    Diverged(&'static str),
    #[error("invalid initial estimate: {0}")]
    InvalidInitial(String),
    #[error("invalid setting: {0}")]
    InvalidSetting(String),
}

/// A geometric primitive with its pose and shape parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Primitive {
    Plane(Plane),
    Sphere(Sphere),
    Cylinder(Cylinder),
    Cone(Cone),
}

impl Primitive {
    /// Signed orthogonal distance of `p` to the surface (metres), positive
    /// outside (for the plane: on the camera's side).
    pub fn distance(&self, p: DVec3) -> f64 {
        match self {
            Primitive::Plane(x) => x.signed_distance(p),
            Primitive::Sphere(x) => x.distance(p),
            Primitive::Cylinder(x) => x.distance(p),
            Primitive::Cone(x) => x.distance(p),
        }
    }

    /// The kind's name: "plane", "sphere", "cylinder" or "cone".
    pub fn kind(&self) -> &'static str {
        match self {
            Primitive::Plane(_) => "plane",
            Primitive::Sphere(_) => "sphere",
            Primitive::Cylinder(_) => "cylinder",
            Primitive::Cone(_) => "cone",
        }
    }
}

/// Settings of the primitive fits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FitSettings {
    /// Noise level `sigma` of the points (metres, orthogonal to the
    /// surface). Default 0.004 m: the SR4000's 4 mm repeatability
    /// (shared/notes/sr3000.md), as in [`crate::plane::PlaneFitSettings`].
    pub sigma_m: f64,
    /// Points within `k * sigma` of the surface are inliers. Default 3
    /// (assumed: keeps 99.7 % of Gaussian noise).
    pub k: f64,
    /// Most segment-and-fit rounds; they stop earlier when the inlier set
    /// no longer changes at the final band. Default 30 (the band halves
    /// each round, so a start 1000 times too wide narrows in 10).
    pub max_rounds: usize,
    /// Most Levenberg-Marquardt iterations per round. Default 50 (assumed;
    /// near the minimum it converges quadratically, a few suffice).
    pub max_lm_iterations: usize,
    /// Fewest inliers a fit must keep. Default 20 (assumed; a few times
    /// the six parameters of a cone).
    pub min_inliers: usize,
}

impl Default for FitSettings {
    fn default() -> Self {
        FitSettings { sigma_m: 0.004, k: 3.0, max_rounds: 30, max_lm_iterations: 50, min_inliers: 20 }
    }
}

impl FitSettings {
    /// The inlier band `k * sigma` (metres).
    pub fn band_m(&self) -> f64 {
        self.k * self.sigma_m
    }

    pub(crate) fn validate(&self) -> Result<(), PrimitiveError> {
        if !(self.sigma_m > 0.0 && self.sigma_m.is_finite()) {
            return Err(PrimitiveError::InvalidSetting(format!("sigma_m = {} (must be > 0)", self.sigma_m)));
        }
        if !(self.k > 0.0 && self.k.is_finite()) {
            return Err(PrimitiveError::InvalidSetting(format!("k = {} (must be > 0)", self.k)));
        }
        if self.max_rounds == 0 || self.max_lm_iterations == 0 {
            return Err(PrimitiveError::InvalidSetting("max_rounds and max_lm_iterations must be >= 1".into()));
        }
        Ok(())
    }
}

/// A fitted primitive and its segmentation.
#[derive(Debug, Clone, PartialEq)]
pub struct FitResult {
    pub primitive: Primitive,
    /// Indices (into the points given) of the inliers, ascending.
    pub inliers: Vec<usize>,
    /// RMS orthogonal distance of the inliers (metres).
    pub rms_m: f64,
    /// Segment-and-fit rounds run.
    pub iterations: usize,
}

/// Inliers of `primitive` among `points`: the finite points within
/// `band_m` of its surface, ascending.
pub fn segment(points: &[DVec3], primitive: &Primitive, band_m: f64) -> Vec<usize> {
    (0..points.len()).filter(|&i| points[i].is_finite() && primitive.distance(points[i]).abs() <= band_m).collect()
}

/// A model refined by least squares: its residual (signed orthogonal
/// distance) and gradient in `N` local parameters, and the step.
pub(crate) trait LsqModel<const N: usize>: Sized + Clone {
    fn residual(&self, p: DVec3) -> f64;
    fn residual_gradient(&self, p: DVec3) -> (f64, [f64; N]);
    /// The model moved by `delta` in the local parameters; `None` when it
    /// becomes invalid (non-finite, non-positive radius, ...).
    fn step(&self, delta: &[f64; N]) -> Option<Self>;
    /// The same surface, re-expressed after a round (e.g. the reference
    /// point moved to the inliers' centroid along the axis).
    fn recentre(&self, _points: &[DVec3], _idx: &[usize]) -> Self {
        self.clone()
    }
    /// Whether the model is out of the plausible range for data of
    /// diameter `scale` (a radius far larger than the data).
    fn diverged(&self, scale: f64) -> bool;
}

fn cost_of<const N: usize, M: LsqModel<N>>(m: &M, points: &[DVec3], idx: &[usize]) -> f64 {
    idx.iter().map(|&i| m.residual(points[i]).powi(2)).sum()
}

/// Levenberg-Marquardt (Marquardt's diagonal scaling) on `points[idx]`.
pub(crate) fn levenberg_marquardt<const N: usize, M: LsqModel<N>>(
    start: M,
    points: &[DVec3],
    idx: &[usize],
    max_iterations: usize,
) -> Result<M, PrimitiveError> {
    let mut m = start;
    let mut cost = cost_of(&m, points, idx);
    if !cost.is_finite() {
        return Err(PrimitiveError::Diverged("non-finite residuals"));
    }
    let mut lambda = 1e-3;
    for _ in 0..max_iterations {
        let mut jtj = SMatrix::<f64, N, N>::zeros();
        let mut jtr = SVector::<f64, N>::zeros();
        for &i in idx {
            let (r, g) = m.residual_gradient(points[i]);
            let g = SVector::<f64, N>::from_column_slice(&g);
            jtj += g * g.transpose();
            jtr += g * r;
        }
        if !jtj.iter().all(|x| x.is_finite()) || !jtr.iter().all(|x| x.is_finite()) {
            return Err(PrimitiveError::Diverged("non-finite normal equations"));
        }
        let diag_max = (0..N).map(|k| jtj[(k, k)]).fold(0.0f64, f64::max);
        let mut improved = false;
        // Raise the damping until a step lowers the cost (at most 1e10x).
        for _ in 0..12 {
            let mut a = jtj;
            for k in 0..N {
                // Scaled damping, floored so that a zero column stays solvable.
                a[(k, k)] += lambda * jtj[(k, k)].max(1e-12 * diag_max).max(f64::MIN_POSITIVE);
            }
            let Some(ch) = a.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let delta = ch.solve(&(-jtr));
            // Decrease the linearised model predicts for this step; at the
            // minimum it falls to rounding and no step can be verified: stop
            // there rather than raise the damping in vain.
            let predicted = -(jtr.dot(&delta)) - 0.5 * (delta.transpose() * jtj * delta)[(0, 0)];
            if !less(1e-12 * cost, predicted) {
                break;
            }
            let d: [f64; N] = std::array::from_fn(|k| delta[k]);
            if let Some(next) = m.step(&d) {
                let c = cost_of(&next, points, idx);
                if c.is_finite() && c <= cost {
                    let rel = (cost - c) / cost.max(f64::MIN_POSITIVE);
                    m = next;
                    cost = c;
                    lambda = (lambda * 0.1).max(1e-12);
                    improved = rel > 1e-10;
                    break;
                }
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    Ok(m)
}

/// `sum min(d^2, band^2)` over `points[idx]`.
fn truncated_cost<const N: usize, M: LsqModel<N>>(m: &M, points: &[DVec3], idx: &[usize], band: f64) -> f64 {
    let b2 = band * band;
    idx.iter().map(|&i| m.residual(points[i]).powi(2).min(b2)).sum()
}

/// Points of `points[idx]` within `band` of `m`.
fn inliers_of<const N: usize, M: LsqModel<N>>(m: &M, points: &[DVec3], idx: &[usize], band: f64) -> Vec<usize> {
    idx.iter().copied().filter(|&i| m.residual(points[i]).abs() <= band).collect()
}

/// Most Levenberg-Marquardt iterations of a round whose band is wider
/// than the final one (assumed: enough to move the start well into the
/// surface's basin; the rounds at the final band converge fully).
const WIDE_LM_ITERATIONS: usize = 8;

/// Result of [`robust_fit`]: the model, its inliers, their RMS distance,
/// the truncated cost `sum min(d^2, (k sigma)^2)` over all usable points
/// and the rounds run.
pub(crate) struct Robust<M> {
    pub model: M,
    pub inliers: Vec<usize>,
    pub rms_m: f64,
    pub cost: f64,
    pub rounds: usize,
}

/// Segment, fit the inliers, re-segment, until the inlier set at the
/// final band `k * sigma` stops changing (or the truncated cost no longer
/// falls). `idx`: the finite points. `probe`: stop after the first round
/// at the final band (to compare starts cheaply).
pub(crate) fn robust_fit<const N: usize, M: LsqModel<N>>(
    start: M,
    points: &[DVec3],
    idx: &[usize],
    s: &FitSettings,
    needed: usize,
    probe: bool,
) -> Result<Robust<M>, PrimitiveError> {
    let band = s.band_m();
    let scale = spread(points, idx);
    let mut d: Vec<f64> = idx.iter().map(|&i| start.residual(points[i]).abs()).collect();
    let median = median_of(&mut d);
    if !median.is_finite() {
        return Err(PrimitiveError::InvalidInitial("non-finite distances".into()));
    }
    let mut t = (3.0 * median).max(band);
    let mut m = start;
    let mut inliers = inliers_of(&m, points, idx, t);
    let mut rounds = 0;
    // Truncated cost `sum min(d^2, band^2)` of the last round at the final
    // band (the M-SAC cost of `crate::fit`): each round can only lower it
    // (least squares lowers the inliers' sum, re-segmentation each
    // point's term), so the rounds stop once it no longer falls, which
    // also ends a set flipping points at the band's edge back and forth.
    let mut last_cost = f64::INFINITY;
    while rounds < s.max_rounds {
        if inliers.len() < needed {
            return Err(PrimitiveError::NoConsensus { inliers: inliers.len(), needed });
        }
        // While the band is still wide its inliers hold outliers: a rough
        // fit suffices (it is refitted on the narrower set next round).
        let lm_iterations = if t <= band { s.max_lm_iterations } else { s.max_lm_iterations.min(WIDE_LM_ITERATIONS) };
        let fitted = levenberg_marquardt(m.clone(), points, &inliers, lm_iterations)?.recentre(points, &inliers);
        rounds += 1;
        if fitted.diverged(scale) {
            return Err(PrimitiveError::Diverged("radius far beyond the data's extent (points near a plane?)"));
        }
        let at_band = t <= band;
        t = (0.5 * t).max(band);
        let next = inliers_of(&fitted, points, idx, t);
        if !at_band {
            m = fitted;
            inliers = next;
            continue;
        }
        let cost = truncated_cost(&fitted, points, idx, band);
        // Rounding can raise the cost by a hair at the minimum: keep the
        // previous model and its inliers then.
        if cost > last_cost {
            break;
        }
        let same = next == inliers;
        m = fitted;
        inliers = next;
        if probe || same || cost >= last_cost * (1.0 - 1e-6) {
            break;
        }
        last_cost = cost;
    }
    if inliers.len() < needed {
        return Err(PrimitiveError::NoConsensus { inliers: inliers.len(), needed });
    }
    // Coplanar inliers (a circle) fit a sphere, a cylinder and a cone
    // alike, whatever their axis length: no primitive is determined.
    moments(points, &inliers, true).map_err(|_| PrimitiveError::Degenerate("the inliers are collinear or coplanar (a circle?)"))?;
    let rms_m = (cost_of(&m, points, &inliers) / inliers.len() as f64).sqrt();
    let cost = truncated_cost(&m, points, idx, band);
    Ok(Robust { model: m, inliers, rms_m, cost, rounds })
}

/// [`robust_fit`] from several starts: each is probed (fitted until its
/// first round at the final band), the one of lowest truncated cost is
/// fitted to the end; its rounds count the winner's probe and the final
/// fit. Errors: the first start's
/// error when none succeeds.
pub(crate) fn best_of_starts<const N: usize, M: LsqModel<N>>(
    starts: Vec<M>,
    points: &[DVec3],
    idx: &[usize],
    s: &FitSettings,
    needed: usize,
) -> Result<Robust<M>, PrimitiveError> {
    if starts.len() == 1 {
        let st = starts.into_iter().next().ok_or(PrimitiveError::Degenerate("no start"))?;
        return robust_fit(st, points, idx, s, needed, false);
    }
    let mut best: Option<Robust<M>> = None;
    let mut first_err = None;
    for st in starts {
        match robust_fit(st, points, idx, s, needed, true) {
            Ok(r) => {
                if best.as_ref().is_none_or(|b| r.cost < b.cost) {
                    best = Some(r);
                }
            }
            Err(e) => {
                first_err.get_or_insert(e);
            }
        }
    }
    let Some(b) = best else {
        return Err(first_err.unwrap_or(PrimitiveError::Degenerate("no start")));
    };
    let mut r = robust_fit(b.model, points, idx, s, needed, false)?;
    r.rounds += b.rounds;
    Ok(r)
}

/// `a < b`, false when either is NaN (so that `!less(a, b)` refuses NaN).
pub(crate) fn less(a: f64, b: f64) -> bool {
    a < b
}

/// Median of `v` (reordered); NaN when empty.
pub(crate) fn median_of(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mid = v.len() / 2;
    v.select_nth_unstable_by(mid, f64::total_cmp);
    v[mid]
}

/// Indices of the finite points.
pub(crate) fn finite_indices(points: &[DVec3]) -> Vec<usize> {
    (0..points.len()).filter(|&i| points[i].is_finite()).collect()
}

/// Diagonal of the bounding box of `points[idx]`.
pub(crate) fn spread(points: &[DVec3], idx: &[usize]) -> f64 {
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for &i in idx {
        lo = lo.min(points[i]);
        hi = hi.max(points[i]);
    }
    (hi - lo).length()
}

/// Ratio of an eigenvalue to the largest below which the spread along it
/// counts as none (a spread ratio of 1e-6).
const FLAT_EIGEN_RATIO: f64 = 1e-12;

/// Centroid and covariance eigen-decomposition of `points[idx]`, refusing
/// collinear (or coincident) points, and coplanar ones when
/// `need_volume`.
pub(crate) fn moments(points: &[DVec3], idx: &[usize], need_volume: bool) -> Result<(DVec3, SymEigen3), PrimitiveError> {
    if idx.is_empty() {
        return Err(PrimitiveError::TooFewPoints { points: 0, needed: 1 });
    }
    let n = idx.len() as f64;
    let centroid = idx.iter().fold(DVec3::ZERO, |s, &i| s + points[i]) / n;
    let mut c = [[0.0f64; 3]; 3];
    for &i in idx {
        let q = (points[i] - centroid).to_array();
        for (row, qr) in c.iter_mut().zip(q) {
            for (v, qk) in row.iter_mut().zip(q) {
                *v += qr * qk / n;
            }
        }
    }
    let e = sym_eigen3(c).ok_or(PrimitiveError::Degenerate("covariance not decomposable"))?;
    // NaN compares false and is refused too.
    if !less(FLAT_EIGEN_RATIO * e.values[2], e.values[1]) {
        return Err(PrimitiveError::Degenerate("the points are collinear or coincident"));
    }
    if need_volume && !less(FLAT_EIGEN_RATIO * e.values[2], e.values[0]) {
        return Err(PrimitiveError::Degenerate("the points are coplanar"));
    }
    Ok((centroid, e))
}

/// The finite points, checked for count and spread: the first step of
/// every fit.
pub(crate) fn usable(points: &[DVec3], s: &FitSettings, params: usize, need_volume: bool) -> Result<(Vec<usize>, usize), PrimitiveError> {
    s.validate()?;
    let idx = finite_indices(points);
    let needed = s.min_inliers.max(params + 1);
    if idx.len() < needed {
        return Err(PrimitiveError::TooFewPoints { points: idx.len(), needed });
    }
    moments(points, &idx, need_volume)?;
    Ok((idx, needed))
}

/// Unit vectors `(u, v)` completing the unit `axis` to a right-handed
/// orthonormal basis; the same axis always gives the same pair.
pub(crate) fn basis(axis: DVec3) -> (DVec3, DVec3) {
    axis.any_orthonormal_pair()
}

/// `axis` turned by the small rotation `alpha u + beta v`, renormalised.
pub(crate) fn rotate_axis(axis: DVec3, alpha: f64, beta: f64) -> DVec3 {
    let (u, v) = basis(axis);
    (axis + alpha * u + beta * v).normalize_or_zero()
}

/// `axis` with the sign that makes its largest-magnitude component
/// positive (a convention for axes whose sign means nothing).
pub(crate) fn canonical_axis(axis: DVec3) -> DVec3 {
    let a = axis.to_array();
    let k = (0..3).max_by(|&i, &j| a[i].abs().total_cmp(&a[j].abs())).unwrap_or(0);
    if a[k] < 0.0 {
        return -axis;
    }
    axis
}

/// Kasa's algebraic circle fit to 2-D points: centre and radius, `None`
/// when singular.
pub(crate) fn circle_fit(xy: &[(f64, f64)]) -> Option<(f64, f64, f64)> {
    // Minimise sum (x^2 + y^2 - 2 a x - 2 b y - c)^2.
    let mut m = SMatrix::<f64, 3, 3>::zeros();
    let mut rhs = SVector::<f64, 3>::zeros();
    for &(x, y) in xy {
        let row = SVector::<f64, 3>::new(2.0 * x, 2.0 * y, 1.0);
        m += row * row.transpose();
        rhs += row * (x * x + y * y);
    }
    let sol = m.cholesky()?.solve(&rhs);
    let (a, b, c) = (sol[0], sol[1], sol[2]);
    let r2 = c + a * a + b * b;
    (r2 > 0.0 && r2.is_finite()).then(|| (a, b, r2.sqrt()))
}
