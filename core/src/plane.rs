//! Planes in point clouds of ToF frames: a least-squares fit, a robust
//! (M-SAC) fit, multi-plane segmentation and the residual along each
//! pixel's ray.
//!
//! A [`Plane`] is `n . p + d = 0` with `n` a unit normal, oriented so that
//! `d >= 0`: the normal points to the side of the camera centre (the
//! origin), so a floor seen from above has a normal pointing up (`-y` in
//! tofpipe's camera frame, y down).
//!
//! * [`Plane::fit_least_squares`]: orthogonal-distance least squares, the
//!   normal being the eigenvector of the smallest eigenvalue of the points'
//!   covariance ([`sym_eigen3`], a cyclic Jacobi solver: glam has none).
//! * [`fit_plane_robust`]: M-SAC over random 3-point hypotheses (the cost
//!   `R = sum_i min(d_i^2, t^2)` of [`crate::fit`], the pipe-navigation
//!   paper's equation 2), drawn from a seeded PCG generator (same seed, same
//!   result), then least squares on the inliers, iterated until the inlier
//!   set stops changing.
//! * [`segment_planes`]: planes found one after another, largest first, on
//!   the points not yet taken, optionally keeping only the largest
//!   4-connected image region of each plane's inliers.
//! * [`Plane::ray_residual`] and [`ray_residual_image`]: measured range
//!   minus the range at which the pixel's ray meets the plane;
//!   [`smooth_masked`] separates the smooth part of such an image from the
//!   per-pixel noise (a normalised Gaussian blur over the valid pixels).
//!
//! Degenerate input (fewer than three usable points, collinear or
//! coincident points, NaN) gives a [`PlaneError`], never a panic;
//! non-finite points are ignored wherever points are taken.

use glam::DVec3;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

/// Why a plane could not be fitted, or an input was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlaneError {
    #[error("too few usable points: {points} (need {needed})")]
    TooFewPoints { points: usize, needed: usize },
    #[error("the points are collinear or coincident: they fix no plane")]
    Degenerate,
    #[error("the best plane has {inliers} inliers (need {needed})")]
    NoConsensus { inliers: usize, needed: usize },
    #[error("{what}: {got} values, expected {expected}")]
    SizeMismatch { what: &'static str, expected: usize, got: usize },
    #[error("pixel index {index} out of range for {len} pixels")]
    IndexOutOfRange { index: usize, len: usize },
    #[error("invalid setting: {0}")]
    InvalidSetting(String),
}

/// The plane `normal . p + d = 0`, `normal` of unit length, `d >= 0`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Plane {
    pub normal: DVec3,
    pub d: f64,
}

/// Ratio of the middle to the largest covariance eigenvalue below which a
/// point set counts as collinear (a spread ratio of 1e-6 across the line).
const COLLINEAR_EIGEN_RATIO: f64 = 1e-12;

/// Sine of the smallest angle of a sampled triangle below which it counts
/// as degenerate.
const MIN_TRIANGLE_SINE: f64 = 1e-6;

/// `|n . u|` below which a ray counts as parallel to a plane.
const PARALLEL_COS: f64 = 1e-12;

impl Plane {
    /// The plane through `point` with normal `normal` (any length but zero),
    /// oriented so that `d >= 0`; `None` when the normal is zero or
    /// anything is not finite.
    pub fn from_normal_point(normal: DVec3, point: DVec3) -> Option<Plane> {
        if !normal.is_finite() || !point.is_finite() {
            return None;
        }
        let len = normal.length();
        if !(len > 0.0 && len.is_finite()) {
            return None;
        }
        let n = normal / len;
        Some(Plane { normal: n, d: -n.dot(point) }.oriented())
    }

    /// The plane through three points; `None` when they are collinear (or
    /// coincident) or not finite.
    pub fn through_points(a: DVec3, b: DVec3, c: DVec3) -> Option<Plane> {
        let (ab, ac) = (b - a, c - a);
        let n = ab.cross(ac);
        let scale = ab.length() * ac.length();
        // Written so that NaN lengths give `None` too.
        if n.length() > MIN_TRIANGLE_SINE * scale { Plane::from_normal_point(n, a) } else { None }
    }

    /// The same plane with its normal flipped, if needed, so that `d >= 0`.
    fn oriented(self) -> Plane {
        if self.d < 0.0 { Plane { normal: -self.normal, d: -self.d } } else { self }
    }

    /// Signed orthogonal distance of `p` (positive on the camera's side).
    pub fn signed_distance(&self, p: DVec3) -> f64 {
        self.normal.dot(p) + self.d
    }

    /// Orthogonal-distance least squares over the finite points of
    /// `points`: the plane through their centroid whose normal is the
    /// covariance's eigenvector of the smallest eigenvalue.
    pub fn fit_least_squares(points: &[DVec3]) -> Result<Plane, PlaneError> {
        let idx: Vec<usize> = (0..points.len()).filter(|&i| points[i].is_finite()).collect();
        fit_lsq_indexed(points, &idx)
    }

    /// Distance `t > 0` along the unit ray `u` from the camera centre to
    /// the plane, `t = -d / (n . u)`; `None` when the ray is parallel to the
    /// plane or meets it behind the camera.
    pub fn range_along_ray(&self, u: DVec3) -> Option<f64> {
        let nu = self.normal.dot(u);
        let t = -self.d / nu;
        // NaN compares false: a NaN ray or plane gives `None`.
        (nu.abs() > PARALLEL_COS && t > 0.0 && t.is_finite()).then_some(t)
    }

    /// Measured range `r` minus the range at which the unit ray `u` meets
    /// the plane: positive when the measurement lies beyond the plane.
    /// `None` for a non-finite `r` or a ray that misses the plane.
    pub fn ray_residual(&self, u: DVec3, r: f64) -> Option<f64> {
        if !r.is_finite() {
            return None;
        }
        self.range_along_ray(u).map(|t| r - t)
    }

    /// Cosine of the incidence angle of the unit ray `u`, `|n . u|`.
    pub fn cos_incidence(&self, u: DVec3) -> f64 {
        self.normal.dot(u).abs()
    }

    /// Angle between the two planes' normals, ignoring orientation (0 to
    /// pi/2 radians).
    pub fn angle_to(&self, other: &Plane) -> f64 {
        self.normal.dot(other.normal).abs().min(1.0).acos()
    }
}

/// Eigen-decomposition of a symmetric 3x3 matrix: eigenvalues in
/// ascending order, with unit eigenvectors forming an orthonormal basis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SymEigen3 {
    pub values: [f64; 3],
    pub vectors: [DVec3; 3],
}

/// Most Jacobi sweeps; a sweep of three rotations cuts the off-diagonal
/// norm quadratically once it is small, so 5-6 sweeps reach rounding.
const MAX_SWEEPS: usize = 50;

/// Eigenvalues and eigenvectors of the symmetric matrix `m` (row-major;
/// the average of `m[i][j]` and `m[j][i]` is used) by cyclic Jacobi
/// rotations. `None` when an entry is not finite or the sweeps do not
/// converge (which rounding never causes in practice).
pub fn sym_eigen3(m: [[f64; 3]; 3]) -> Option<SymEigen3> {
    let mut a = [[0.0f64; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            a[i][j] = 0.5 * (m[i][j] + m[j][i]);
            if !a[i][j].is_finite() {
                return None;
            }
        }
    }
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let norm2: f64 = a.iter().flatten().map(|x| x * x).sum();
    let mut converged = false;
    for _ in 0..MAX_SWEEPS {
        let off2 = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
        // Off-diagonal mass at rounding level of the whole matrix.
        if off2 <= (f64::EPSILON * f64::EPSILON) * 1e-2 * norm2 {
            converged = true;
            break;
        }
        for (p, q) in [(0usize, 1usize), (0, 2), (1, 2)] {
            let apq = a[p][q];
            if apq == 0.0 {
                continue;
            }
            // The rotation that zeroes a[p][q] (Numerical Recipes 11.1):
            // theta = cot 2phi, t = tan phi, the smaller root.
            let theta = (a[q][q] - a[p][p]) / (2.0 * apq);
            let t = if theta.abs() > 1e150 { 0.5 / theta } else { theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt()) };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            // A <- J^T A J with J = I except J_pp = J_qq = c, J_pq = s,
            // J_qp = -s; V <- V J.
            for row in a.iter_mut() {
                let (akp, akq) = (row[p], row[q]);
                row[p] = c * akp - s * akq;
                row[q] = s * akp + c * akq;
            }
            let (ap, aq) = (a[p], a[q]);
            a[p] = std::array::from_fn(|k| c * ap[k] - s * aq[k]);
            a[q] = std::array::from_fn(|k| s * ap[k] + c * aq[k]);
            a[p][q] = 0.0;
            a[q][p] = 0.0;
            for row in v.iter_mut() {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    if !converged {
        return None;
    }
    let mut order = [0usize, 1, 2];
    order.sort_by(|&i, &j| a[i][i].total_cmp(&a[j][j]));
    let values = order.map(|i| a[i][i]);
    let vectors = order.map(|i| DVec3::new(v[0][i], v[1][i], v[2][i]).normalize_or_zero());
    if values.iter().any(|x| !x.is_finite()) || vectors.iter().any(|x| !x.is_finite()) {
        return None;
    }
    Some(SymEigen3 { values, vectors })
}

/// Least squares over `points[idx]` (all finite).
fn fit_lsq_indexed(points: &[DVec3], idx: &[usize]) -> Result<Plane, PlaneError> {
    if idx.len() < 3 {
        return Err(PlaneError::TooFewPoints { points: idx.len(), needed: 3 });
    }
    let n = idx.len() as f64;
    let centroid = idx.iter().fold(DVec3::ZERO, |s, &i| s + points[i]) / n;
    let mut c = [[0.0f64; 3]; 3];
    for &i in idx {
        let q = points[i] - centroid;
        let q = q.to_array();
        for (row, qr) in c.iter_mut().zip(q) {
            for (v, qk) in row.iter_mut().zip(q) {
                *v += qr * qk;
            }
        }
    }
    let e = sym_eigen3(c).ok_or(PlaneError::Degenerate)?;
    // Collinear (or coincident) when the middle eigenvalue vanishes
    // against the largest; NaN compares false and is refused too.
    if e.values[1] > COLLINEAR_EIGEN_RATIO * e.values[2] {
        Plane::from_normal_point(e.vectors[0], centroid).ok_or(PlaneError::Degenerate)
    } else {
        Err(PlaneError::Degenerate)
    }
}

/// Settings of [`fit_plane_robust`] (and of each plane of
/// [`segment_planes`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlaneFitSettings {
    /// M-SAC threshold `t` (metres): points within it of the plane are
    /// inliers, and each point costs `min(d^2, t^2)`. Default 0.02 m: five
    /// times the SR4000's 4 mm repeatability (shared/notes/sr3000.md), so
    /// noise alone loses almost no inlier, while a table top 2 cm above the
    /// floor is kept apart from it.
    pub inlier_threshold_m: f64,
    /// Random 3-point hypotheses drawn (degenerate draws count). Default
    /// 1000: a plane holding a fraction `w` of the points is missed by
    /// every hypothesis with probability `(1 - w^3)^1000`, 3e-4 for
    /// `w = 0.2`.
    pub iterations: usize,
    /// Seed of the PCG generator: the same seed and points give the same
    /// plane. Default 0.
    pub seed: u64,
    /// Fewest inliers a plane must have. Default 100 (a 10 x 10 pixel
    /// patch, 0.4 % of a 176 x 144 frame).
    pub min_inliers: usize,
    /// Most least-squares refinements on the inliers; they stop earlier
    /// when the inlier set no longer changes. Default 20 (a few suffice).
    pub max_refinements: usize,
}

impl Default for PlaneFitSettings {
    fn default() -> Self {
        PlaneFitSettings { inlier_threshold_m: 0.02, iterations: 1000, seed: 0, min_inliers: 100, max_refinements: 20 }
    }
}

impl PlaneFitSettings {
    fn validate(&self) -> Result<(), PlaneError> {
        if !(self.inlier_threshold_m > 0.0 && self.inlier_threshold_m.is_finite()) {
            return Err(PlaneError::InvalidSetting(format!("inlier_threshold_m = {} (must be > 0)", self.inlier_threshold_m)));
        }
        if self.iterations == 0 {
            return Err(PlaneError::InvalidSetting("iterations = 0 (must be >= 1)".into()));
        }
        Ok(())
    }

    fn needed(&self) -> usize {
        self.min_inliers.max(3)
    }
}

/// A robustly fitted plane.
#[derive(Debug, Clone, PartialEq)]
pub struct PlaneFit {
    pub plane: Plane,
    /// Indices (into the points given) of the inliers, ascending.
    pub inliers: Vec<usize>,
    /// RMS orthogonal distance of the inliers (metres).
    pub rms_m: f64,
    /// M-SAC cost `sum_i min(d_i^2, t^2)` over the usable points (m^2).
    pub cost: f64,
    /// Least-squares refinements run.
    pub refinements: usize,
}

/// M-SAC cost of `plane` over `points[idx]`; stops (returning more than
/// `bound`) once the running sum exceeds `bound`.
fn msac_cost(points: &[DVec3], idx: &[usize], plane: &Plane, t2: f64, bound: f64) -> f64 {
    let mut total = 0.0;
    for chunk in idx.chunks(256) {
        for &i in chunk {
            let d = plane.signed_distance(points[i]);
            total += (d * d).min(t2);
        }
        if total > bound {
            return total;
        }
    }
    total
}

fn inliers_of(points: &[DVec3], idx: &[usize], plane: &Plane, t: f64) -> Vec<usize> {
    idx.iter().copied().filter(|&i| plane.signed_distance(points[i]).abs() < t).collect()
}

fn rms_of(points: &[DVec3], idx: &[usize], plane: &Plane) -> f64 {
    if idx.is_empty() {
        return f64::NAN;
    }
    (idx.iter().map(|&i| plane.signed_distance(points[i]).powi(2)).sum::<f64>() / idx.len() as f64).sqrt()
}

/// The best M-SAC hypothesis over `points[idx]` (all finite).
fn best_hypothesis(points: &[DVec3], idx: &[usize], s: &PlaneFitSettings, rng: &mut rand_pcg::Pcg64) -> Option<(Plane, f64)> {
    let m = idx.len();
    if m < 3 {
        return None;
    }
    let t2 = s.inlier_threshold_m * s.inlier_threshold_m;
    let mut best: Option<(Plane, f64)> = None;
    for _ in 0..s.iterations {
        let a = rng.random_range(0..m);
        let mut b = rng.random_range(0..m - 1);
        if b >= a {
            b += 1;
        }
        let mut c = rng.random_range(0..m - 2);
        for lo in [a.min(b), a.max(b)] {
            if c >= lo {
                c += 1;
            }
        }
        let Some(h) = Plane::through_points(points[idx[a]], points[idx[b]], points[idx[c]]) else { continue };
        let bound = best.map_or(f64::INFINITY, |b| b.1);
        let cost = msac_cost(points, idx, &h, t2, bound);
        if cost < bound {
            best = Some((h, cost));
        }
    }
    best
}

/// M-SAC, then least squares on the inliers until they stop changing.
fn robust_indexed(points: &[DVec3], idx: &[usize], s: &PlaneFitSettings, rng: &mut rand_pcg::Pcg64) -> Result<PlaneFit, PlaneError> {
    let needed = s.needed();
    if idx.len() < needed {
        return Err(PlaneError::TooFewPoints { points: idx.len(), needed });
    }
    let (mut plane, mut cost) = best_hypothesis(points, idx, s, rng).ok_or(PlaneError::Degenerate)?;
    let t = s.inlier_threshold_m;
    let t2 = t * t;
    let mut inliers = inliers_of(points, idx, &plane, t);
    if inliers.len() < needed {
        return Err(PlaneError::NoConsensus { inliers: inliers.len(), needed });
    }
    let mut refinements = 0;
    while refinements < s.max_refinements {
        let refined = fit_lsq_indexed(points, &inliers)?;
        refinements += 1;
        let refined_cost = msac_cost(points, idx, &refined, t2, f64::INFINITY);
        let refined_inliers = inliers_of(points, idx, &refined, t);
        // Least squares minimises the squared distances of the inliers,
        // not the truncated cost: keep a step only if it does not raise it.
        if refined_cost > cost * (1.0 + 1e-12) {
            break;
        }
        let same = refined_inliers == inliers;
        plane = refined;
        cost = refined_cost;
        inliers = refined_inliers;
        if same {
            break;
        }
    }
    if inliers.len() < needed {
        return Err(PlaneError::NoConsensus { inliers: inliers.len(), needed });
    }
    let rms_m = rms_of(points, &inliers, &plane);
    Ok(PlaneFit { plane, inliers, rms_m, cost, refinements })
}

/// Robust plane fit to the finite points of `points`: M-SAC over
/// `s.iterations` random 3-point hypotheses, then least-squares refinement
/// on the inliers. Errors: too few usable points, all hypotheses degenerate
/// (collinear data), or fewer than `s.min_inliers` inliers.
pub fn fit_plane_robust(points: &[DVec3], s: &PlaneFitSettings) -> Result<PlaneFit, PlaneError> {
    s.validate()?;
    let idx: Vec<usize> = (0..points.len()).filter(|&i| points[i].is_finite()).collect();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(s.seed);
    robust_indexed(points, &idx, s, &mut rng)
}

/// Settings of [`segment_planes`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SegmentSettings {
    /// The robust fit of each plane; its `min_inliers` also ends the
    /// segmentation (fewer points left, or a plane smaller than that).
    pub fit: PlaneFitSettings,
    /// Most planes returned. Default 6 (floor, ceiling, walls, a table).
    pub max_planes: usize,
}

impl Default for SegmentSettings {
    fn default() -> Self {
        SegmentSettings { fit: PlaneFitSettings::default(), max_planes: 6 }
    }
}

/// One plane of a segmentation.
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentedPlane {
    pub plane: Plane,
    /// Its pixels (indices into the points given), ascending.
    pub pixels: Vec<usize>,
    /// RMS orthogonal distance of its pixels' points (metres).
    pub rms_m: f64,
}

/// The largest 4-connected region of `mask` in an image of width `w`
/// (ties: the one holding the lowest pixel index), ascending.
fn largest_component(mask: &[bool], w: usize) -> Vec<usize> {
    let n = mask.len();
    let mut seen = vec![false; n];
    let mut best: Vec<usize> = Vec::new();
    let mut stack = Vec::new();
    for start in 0..n {
        if !mask[start] || seen[start] {
            continue;
        }
        let mut comp = Vec::new();
        seen[start] = true;
        stack.push(start);
        while let Some(i) = stack.pop() {
            comp.push(i);
            let (row, col) = (i / w, i % w);
            let mut visit = |j: usize| {
                if mask[j] && !seen[j] {
                    seen[j] = true;
                    stack.push(j);
                }
            };
            if col > 0 {
                visit(i - 1);
            }
            if col + 1 < w {
                visit(i + 1);
            }
            if row > 0 {
                visit(i - w);
            }
            if i + w < n {
                visit(i + w);
            }
        }
        if comp.len() > best.len() {
            best = comp;
        }
    }
    best.sort_unstable();
    best
}

/// Finds planes one after another, largest first, each on the finite
/// points not taken by the planes before it.
///
/// With `image_width = Some(w)` the points are an image (pixel `i` at row
/// `i / w`, column `i % w`) and each plane keeps only the largest
/// 4-connected region of its inliers (refitted by least squares on that
/// region until it stops changing), so that coplanar or nearly coplanar
/// surfaces apart in the image (a floor and a table top, a wall on both
/// sides of a cupboard) come out as separate planes; the rest of the
/// inliers stay available to later planes. A plane whose largest region
/// is smaller than `min_inliers` is not returned and its inliers are set
/// aside. With `None` there is no connectivity requirement.
///
/// Ends after `max_planes` planes, when fewer than `fit.min_inliers`
/// points remain or the best plane has fewer inliers, or after
/// `2 max_planes` robust fits. The random generator is seeded once with
/// `fit.seed`.
pub fn segment_planes(points: &[DVec3], image_width: Option<usize>, s: &SegmentSettings) -> Result<Vec<SegmentedPlane>, PlaneError> {
    s.fit.validate()?;
    if let Some(w) = image_width
        && (w == 0 || !points.len().is_multiple_of(w))
    {
        return Err(PlaneError::SizeMismatch { what: "points of an image of the given width", expected: w, got: points.len() });
    }
    let n = points.len();
    let mut available: Vec<bool> = points.iter().map(|p| p.is_finite()).collect();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(s.fit.seed);
    let t = s.fit.inlier_threshold_m;
    let mut out = Vec::new();
    let mut fits = 0;
    while out.len() < s.max_planes && fits < 2 * s.max_planes {
        let idx: Vec<usize> = (0..n).filter(|&i| available[i]).collect();
        fits += 1;
        let fit = match robust_indexed(points, &idx, &s.fit, &mut rng) {
            Ok(f) => f,
            Err(_) => break,
        };
        let (plane, pixels) = match image_width {
            None => (fit.plane, fit.inliers),
            Some(w) => {
                let mut plane = fit.plane;
                let mut mask = vec![false; n];
                for &i in &fit.inliers {
                    mask[i] = true;
                }
                let mut region = largest_component(&mask, w);
                for _ in 0..s.fit.max_refinements {
                    let Ok(refined) = fit_lsq_indexed(points, &region) else { break };
                    mask.iter_mut().for_each(|m| *m = false);
                    for &i in &idx {
                        mask[i] = refined.signed_distance(points[i]).abs() < t;
                    }
                    let next = largest_component(&mask, w);
                    let same = next == region;
                    plane = refined;
                    region = next;
                    if same {
                        break;
                    }
                }
                if region.len() < s.fit.needed() {
                    for &i in &fit.inliers {
                        available[i] = false;
                    }
                    continue;
                }
                (plane, region)
            }
        };
        for &i in &pixels {
            available[i] = false;
        }
        let rms_m = rms_of(points, &pixels, &plane);
        out.push(SegmentedPlane { plane, pixels, rms_m });
    }
    Ok(out)
}

/// Camera-frame points `u_i r_i` from unit rays and ranges; NaN where the
/// range is not finite and positive (or the ray not finite).
pub fn points_from_ranges(rays: &[DVec3], ranges: &[f32]) -> Result<Vec<DVec3>, PlaneError> {
    if rays.len() != ranges.len() {
        return Err(PlaneError::SizeMismatch { what: "ranges (one per ray)", expected: rays.len(), got: ranges.len() });
    }
    Ok(rays.iter().zip(ranges).map(|(&u, &r)| if r.is_finite() && r > 0.0 && u.is_finite() { u * r as f64 } else { DVec3::NAN }).collect())
}

/// The along-ray residual image of `plane` ([`Plane::ray_residual`]) on
/// `pixels`, NaN elsewhere and where the residual is undefined (a NaN
/// range, a ray missing the plane).
pub fn ray_residual_image(plane: &Plane, rays: &[DVec3], ranges: &[f32], pixels: &[usize]) -> Result<Vec<f64>, PlaneError> {
    if rays.len() != ranges.len() {
        return Err(PlaneError::SizeMismatch { what: "ranges (one per ray)", expected: rays.len(), got: ranges.len() });
    }
    let mut out = vec![f64::NAN; rays.len()];
    for &i in pixels {
        if i >= rays.len() {
            return Err(PlaneError::IndexOutOfRange { index: i, len: rays.len() });
        }
        out[i] = plane.ray_residual(rays[i], ranges[i] as f64).unwrap_or(f64::NAN);
    }
    Ok(out)
}

/// Normalised Gaussian blur of the finite pixels of `values` (an image of
/// width `width`, row-major): each finite pixel becomes the
/// Gaussian-weighted mean (standard deviation `sigma_px` pixels, kernel cut
/// at 3 sigma) of the finite pixels around it; non-finite pixels stay NaN.
/// Separable: blur(v m) / blur(m) with `m` the mask of finite pixels.
/// `sigma_px == 0` returns the finite pixels unchanged.
pub fn smooth_masked(values: &[f64], width: usize, sigma_px: f64) -> Result<Vec<f64>, PlaneError> {
    if width == 0 || !values.len().is_multiple_of(width) {
        return Err(PlaneError::SizeMismatch { what: "pixels of an image of the given width", expected: width, got: values.len() });
    }
    if !(sigma_px >= 0.0 && sigma_px.is_finite()) {
        return Err(PlaneError::InvalidSetting(format!("sigma_px = {sigma_px} (must be finite and >= 0)")));
    }
    let finite = |v: f64| if v.is_finite() { v } else { f64::NAN };
    if sigma_px == 0.0 {
        return Ok(values.iter().map(|&v| finite(v)).collect());
    }
    let height = values.len() / width;
    let radius = (3.0 * sigma_px).ceil() as usize;
    let kernel: Vec<f64> = (0..=radius).map(|k| (-0.5 * (k as f64 / sigma_px).powi(2)).exp()).collect();
    let mut num: Vec<f64> = values.iter().map(|&v| if v.is_finite() { v } else { 0.0 }).collect();
    let mut den: Vec<f64> = values.iter().map(|&v| if v.is_finite() { 1.0 } else { 0.0 }).collect();
    // One 1-D pass along rows (step 1) or columns (step width).
    let pass = |src: &[f64], along_rows: bool| -> Vec<f64> {
        let mut dst = vec![0.0; src.len()];
        for row in 0..height {
            for col in 0..width {
                let (pos, len) = if along_rows { (col, width) } else { (row, height) };
                let at = |p: usize| if along_rows { row * width + p } else { p * width + col };
                let lo = pos.saturating_sub(radius);
                let hi = (pos + radius).min(len - 1);
                let mut acc = 0.0;
                for p in lo..=hi {
                    acc += kernel[p.abs_diff(pos)] * src[at(p)];
                }
                dst[row * width + col] = acc;
            }
        }
        dst
    };
    num = pass(&pass(&num, true), false);
    den = pass(&pass(&den, true), false);
    Ok(values.iter().enumerate().map(|(i, &v)| if v.is_finite() && den[i] > 0.0 { num[i] / den[i] } else { f64::NAN }).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_distr::{Distribution, Normal};

    fn rot(axis: DVec3, angle: f64) -> glam::DMat3 {
        glam::DMat3::from_axis_angle(axis.normalize(), angle)
    }

    fn rows(m: glam::DMat3) -> [[f64; 3]; 3] {
        let c = m.to_cols_array_2d();
        [[c[0][0], c[1][0], c[2][0]], [c[0][1], c[1][1], c[2][1]], [c[0][2], c[1][2], c[2][2]]]
    }

    #[test]
    fn jacobi_recovers_a_known_diagonalisation() {
        // A = R diag(1, 2, 5) R^T: eigenvalues 1, 2, 5 with eigenvectors the
        // columns of R (up to sign). Rounding of a few ulps per rotation:
        // 1e-12 absolute on values of order 1.
        let r = rot(DVec3::new(0.3, -1.0, 0.7), 0.9);
        let d = glam::DMat3::from_diagonal(DVec3::new(5.0, 1.0, 2.0));
        let a = r * d * r.transpose();
        let e = sym_eigen3(rows(a)).unwrap();
        for (got, want) in e.values.iter().zip([1.0, 2.0, 5.0]) {
            assert!((got - want).abs() < 1e-12, "{:?}", e.values);
        }
        for (k, col) in [(0usize, 1usize), (1, 2), (2, 0)] {
            assert!((e.vectors[k].dot(r.col(col)).abs() - 1.0).abs() < 1e-12, "{k}: {:?}", e.vectors);
        }
        // Orthonormal, and A v = lambda v.
        for i in 0..3 {
            assert!((a * e.vectors[i] - e.values[i] * e.vectors[i]).length() < 1e-12);
            for j in 0..3 {
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((e.vectors[i].dot(e.vectors[j]) - want).abs() < 1e-12);
            }
        }
        // A repeated eigenvalue and an already diagonal matrix.
        let a = r * glam::DMat3::from_diagonal(DVec3::new(3.0, 3.0, 0.5)) * r.transpose();
        let e = sym_eigen3(rows(a)).unwrap();
        assert!((e.values[0] - 0.5).abs() < 1e-12 && (e.values[1] - 3.0).abs() < 1e-12 && (e.values[2] - 3.0).abs() < 1e-12);
        assert!((e.vectors[0].dot(r.col(2)).abs() - 1.0).abs() < 1e-12);
        let e = sym_eigen3([[2.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 7.0]]).unwrap();
        assert_eq!(e.values, [-1.0, 2.0, 7.0]);
        assert_eq!(e.vectors[0], DVec3::Y);
        assert!(sym_eigen3([[f64::NAN, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]).is_none());
        assert_eq!(sym_eigen3([[0.0; 3]; 3]).unwrap().values, [0.0; 3]);
    }

    /// A random unit normal and offset, and `n` points on the plane spread
    /// uniformly over a 2 m x 2 m square around its foot point.
    fn random_plane(rng: &mut rand_pcg::Pcg64) -> (Plane, DVec3, DVec3, DVec3) {
        let n = DVec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)).normalize();
        let foot = n * rng.random_range(-3.0..-0.5);
        let e1 = n.any_orthonormal_vector();
        let e2 = n.cross(e1);
        (Plane::from_normal_point(n, foot).unwrap(), foot, e1, e2)
    }

    #[test]
    fn least_squares_is_exact_on_exact_points_and_refuses_degenerate_ones() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
        let (truth, foot, e1, e2) = random_plane(&mut rng);
        let pts: Vec<DVec3> = (0..50).map(|_| foot + e1 * rng.random_range(-1.0..1.0) + e2 * rng.random_range(-1.0..1.0)).collect();
        let p = Plane::fit_least_squares(&pts).unwrap();
        // Exact points: only rounding (1e-12 on coordinates of order 1).
        assert!(p.angle_to(&truth) < 1e-12 && (p.d - truth.d).abs() < 1e-12, "{p:?} vs {truth:?}");
        assert!(p.normal.dot(truth.normal) > 0.0 && p.d >= 0.0);
        // Fewer than three, collinear, coincident, NaN-only: errors.
        assert_eq!(Plane::fit_least_squares(&pts[..2]), Err(PlaneError::TooFewPoints { points: 2, needed: 3 }));
        let line: Vec<DVec3> = (0..10).map(|i| DVec3::new(1.0, 2.0, 3.0) + DVec3::new(0.1, 0.2, -0.3) * i as f64).collect();
        assert_eq!(Plane::fit_least_squares(&line), Err(PlaneError::Degenerate));
        assert_eq!(Plane::fit_least_squares(&[DVec3::ONE; 5]), Err(PlaneError::Degenerate));
        assert_eq!(Plane::fit_least_squares(&[DVec3::NAN; 5]), Err(PlaneError::TooFewPoints { points: 0, needed: 3 }));
        // NaN points are ignored.
        let mut with_nan = pts.clone();
        with_nan.push(DVec3::new(f64::NAN, 0.0, 1.0));
        assert_eq!(Plane::fit_least_squares(&with_nan), Ok(p));
        assert!(Plane::through_points(DVec3::ZERO, DVec3::X, DVec3::X * 2.0).is_none());
        assert!(Plane::from_normal_point(DVec3::ZERO, DVec3::ONE).is_none());
        let s = PlaneFitSettings { min_inliers: 3, ..Default::default() };
        assert_eq!(fit_plane_robust(&line, &s), Err(PlaneError::Degenerate));
        assert!(matches!(fit_plane_robust(&pts[..2], &s), Err(PlaneError::TooFewPoints { .. })));
        assert!(matches!(fit_plane_robust(&[DVec3::NAN; 10], &s), Err(PlaneError::TooFewPoints { .. })));
        assert!(fit_plane_robust(&pts, &PlaneFitSettings { inlier_threshold_m: f64::NAN, ..s }).is_err());
        assert!(fit_plane_robust(&pts, &PlaneFitSettings { iterations: 0, ..s }).is_err());
    }

    #[test]
    fn robust_fit_recovers_noisy_planes_among_30_percent_outliers() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(42);
        let sigma = 0.005;
        let noise = Normal::new(0.0, sigma).unwrap();
        let (n_in, n_out) = (700usize, 300usize);
        let s = PlaneFitSettings { min_inliers: 50, ..Default::default() };
        for trial in 0..20 {
            let (truth, foot, e1, e2) = random_plane(&mut rng);
            let mut pts = Vec::new();
            for _ in 0..n_in {
                pts.push(
                    foot + e1 * rng.random_range(-1.0..1.0) + e2 * rng.random_range(-1.0..1.0) + truth.normal * noise.sample(&mut rng),
                );
            }
            // Outliers uniform in the 2 m cube around the patch.
            for _ in 0..n_out {
                pts.push(foot + DVec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)));
            }
            let fit = fit_plane_robust(&pts, &PlaneFitSettings { seed: trial, ..s }).unwrap();
            // Normal: the least-squares tilt error per axis has std
            // sigma / (sqrt(n) s_u), s_u = 2 / sqrt(12) m the spread of a
            // uniform 2 m side: 5 mm / (26.5 * 0.577 m) = 3.3e-4 rad; the
            // bound is 6 of those (two axes, 20 trials), 2e-3 rad.
            let angle = fit.plane.angle_to(&truth);
            assert!(angle < 2e-3, "trial {trial}: normal off by {angle} rad");
            // Offset at the patch centre: sigma / sqrt(n) = 0.19 mm; outliers
            // that fall within the 2 cm band (about 2 % of 300, uniform
            // across it) bias it by well under that; bound 1 mm.
            let off = fit.plane.signed_distance(foot);
            assert!(off.abs() < 1e-3, "trial {trial}: offset {off} m");
            // Inliers: a 4 sigma band keeps 99.994 % of the true points (at
            // least 695 of 700 allowing a rare tail), plus the outliers
            // inside the band: 2t / 2 m of 300 = 6 expected, 20 allowed.
            let true_in = fit.inliers.iter().filter(|&&i| i < n_in).count();
            let false_in = fit.inliers.len() - true_in;
            assert!(true_in >= 695 && false_in <= 20, "trial {trial}: {true_in} true, {false_in} false inliers");
            // RMS of the inliers close to sigma: a 700-sample RMS has a
            // std of 1 / sqrt(2 n) = 2.7 %, and each false inlier (uniform
            // across the band, RMS t / sqrt(3) = 11.5 mm) adds about 0.4 %
            // (up to 4 % for 10 of them); bound 15 %.
            assert!((fit.rms_m / sigma - 1.0).abs() < 0.15, "trial {trial}: rms {}", fit.rms_m);
            // Orientation convention.
            assert!(fit.plane.d >= 0.0 && (fit.plane.normal.length() - 1.0).abs() < 1e-12);
            // Same seed, same result.
            assert_eq!(fit_plane_robust(&pts, &PlaneFitSettings { seed: trial, ..s }).unwrap(), fit);
        }
    }

    /// Unit rays of a centred pinhole of `w x h` pixels, focal `f` px.
    fn rays(w: usize, h: usize, f: f64) -> Vec<DVec3> {
        let mut out = Vec::new();
        for row in 0..h {
            for col in 0..w {
                out.push(DVec3::new((col as f64 + 0.5 - w as f64 / 2.0) / f, (row as f64 + 0.5 - h as f64 / 2.0) / f, 1.0).normalize());
            }
        }
        out
    }

    /// Ranges of the nearest of `planes` along each ray, with Gaussian noise.
    fn render(rays: &[DVec3], planes: &[Plane], sigma: f64, rng: &mut rand_pcg::Pcg64) -> (Vec<f32>, Vec<usize>) {
        let noise = Normal::new(0.0, sigma).unwrap();
        let mut ranges = Vec::new();
        let mut labels = Vec::new();
        for &u in rays {
            let hit =
                planes.iter().enumerate().filter_map(|(k, p)| p.range_along_ray(u).map(|t| (k, t))).min_by(|a, b| a.1.total_cmp(&b.1));
            match hit {
                Some((k, t)) => {
                    ranges.push((t + noise.sample(rng)) as f32);
                    labels.push(k);
                }
                None => {
                    ranges.push(f32::NAN);
                    labels.push(usize::MAX);
                }
            }
        }
        (ranges, labels)
    }

    #[test]
    fn segmentation_separates_floor_and_wall() {
        // A floor 0.6 m below the camera (y down) and a wall 3 m ahead,
        // 4 mm range noise, 80 x 60 pixels.
        let (w, h) = (80, 60);
        let r = rays(w, h, 70.0);
        let floor = Plane::from_normal_point(DVec3::NEG_Y, DVec3::new(0.0, 0.6, 0.0)).unwrap();
        let wall = Plane::from_normal_point(DVec3::NEG_Z, DVec3::new(0.0, 0.0, 3.0)).unwrap();
        let mut rng = rand_pcg::Pcg64::seed_from_u64(9);
        let (ranges, labels) = render(&r, &[floor, wall], 0.004, &mut rng);
        let pts = points_from_ranges(&r, &ranges).unwrap();
        let s = SegmentSettings { fit: PlaneFitSettings { min_inliers: 50, ..Default::default() }, max_planes: 4 };
        for width in [None, Some(w)] {
            let planes = segment_planes(&pts, width, &s).unwrap();
            assert_eq!(planes.len(), 2, "{width:?}: {planes:?}");
            let (mut seen_floor, mut seen_wall) = (false, false);
            for p in &planes {
                let k = if p.plane.angle_to(&floor) < 0.02 {
                    seen_floor = true;
                    0
                } else {
                    assert!(p.plane.angle_to(&wall) < 0.02, "{:?}", p.plane);
                    seen_wall = true;
                    1
                };
                // Pixels near the floor-wall line lie within the 2 cm band of
                // both planes and go to whichever came first: allow 5 % of
                // the plane's truth pixels to be elsewhere.
                let truth = labels.iter().filter(|&&l| l == k).count();
                let right = p.pixels.iter().filter(|&&i| labels[i] == k).count();
                assert!(right as f64 >= 0.95 * truth as f64, "plane {k}: {right} of {truth}");
                assert!(right as f64 >= 0.99 * p.pixels.len() as f64, "plane {k}: {right} of {}", p.pixels.len());
                // Orthogonal RMS: the 4 mm range noise times the cosine of
                // incidence (at most 1), plus 12 % for the sample RMS.
                assert!(p.rms_m < 0.0045, "{}", p.rms_m);
            }
            assert!(seen_floor && seen_wall);
            // Disjoint pixel sets.
            let mut all: Vec<usize> = planes.iter().flat_map(|p| p.pixels.iter().copied()).collect();
            let total = all.len();
            all.sort_unstable();
            all.dedup();
            assert_eq!(all.len(), total);
        }
        // Deterministic.
        assert_eq!(segment_planes(&pts, Some(w), &s).unwrap(), segment_planes(&pts, Some(w), &s).unwrap());
        // Size checks.
        assert!(matches!(segment_planes(&pts[1..], Some(w), &s), Err(PlaneError::SizeMismatch { .. })));
        assert!(segment_planes(&[DVec3::NAN; 100], Some(10), &s).unwrap().is_empty());
    }

    #[test]
    fn connectivity_splits_coplanar_regions_apart_in_the_image() {
        // A wall 3 m ahead seen left (35 columns) and right (25 columns) of
        // a box face 1.5 m ahead (20 columns), noise-free.
        let (w, h) = (80, 40);
        let r = rays(w, h, 70.0);
        let wall = Plane::from_normal_point(DVec3::NEG_Z, DVec3::new(0.0, 0.0, 3.0)).unwrap();
        let face = Plane::from_normal_point(DVec3::NEG_Z, DVec3::new(0.0, 0.0, 1.5)).unwrap();
        let ranges: Vec<f32> = (0..w * h)
            .map(|i| {
                let col = i % w;
                let p = if (35..55).contains(&col) { face } else { wall };
                p.range_along_ray(r[i]).unwrap_or(f64::NAN) as f32
            })
            .collect();
        let pts = points_from_ranges(&r, &ranges).unwrap();
        let s = SegmentSettings { fit: PlaneFitSettings { min_inliers: 50, ..Default::default() }, max_planes: 5 };
        let loose = segment_planes(&pts, None, &s).unwrap();
        assert_eq!(loose.iter().map(|p| p.pixels.len()).collect::<Vec<_>>(), vec![60 * h, 20 * h]);
        let connected = segment_planes(&pts, Some(w), &s).unwrap();
        assert_eq!(connected.iter().map(|p| p.pixels.len()).collect::<Vec<_>>(), vec![35 * h, 25 * h, 20 * h]);
        assert!(connected[0].pixels.iter().all(|&i| i % w < 35));
        assert!(connected[1].pixels.iter().all(|&i| i % w >= 55));
        // f32 ranges: residuals at 1e-7 relative of 3 m.
        assert!(connected[0].plane.angle_to(&connected[1].plane) < 1e-5);
        assert!(connected.iter().all(|p| p.rms_m < 1e-5));
    }

    #[test]
    fn along_ray_residual_equals_an_added_range_offset() {
        let (w, h) = (40, 30);
        let r = rays(w, h, 35.0);
        let plane = Plane::from_normal_point(DVec3::new(0.2, -1.0, -0.4), DVec3::new(0.1, 0.5, 2.0)).unwrap();
        let offset = 0.037;
        let ranges: Vec<f32> = r.iter().map(|&u| plane.range_along_ray(u).map_or(f32::NAN, |t| (t + offset) as f32)).collect();
        let pixels: Vec<usize> = (0..w * h).filter(|&i| ranges[i].is_finite()).collect();
        assert!(pixels.len() > w * h / 2);
        let res = ray_residual_image(&plane, &r, &ranges, &pixels).unwrap();
        for &i in &pixels {
            // f32 ranges: rounding of half an ulp, 6e-8 of the range (some
            // rays graze the plane at tens of metres); bound twice that.
            assert!((res[i] - offset).abs() < 1.2e-7 * ranges[i] as f64, "{i}: {} at {} m", res[i], ranges[i]);
        }
        // Directly, in f64: exact to rounding.
        let u = r[w * h / 2 + w / 2];
        let t = plane.range_along_ray(u).unwrap();
        assert!((plane.ray_residual(u, t - 0.01).unwrap() + 0.01).abs() < 1e-12);
        assert!(plane.signed_distance(u * t).abs() < 1e-12);
        // Undefined cases: NaN range, parallel ray, plane behind the camera.
        assert_eq!(plane.ray_residual(u, f64::NAN), None);
        let floor = Plane::from_normal_point(DVec3::NEG_Y, DVec3::new(0.0, 0.5, 0.0)).unwrap();
        assert_eq!(floor.range_along_ray(DVec3::Z), None);
        assert_eq!(floor.range_along_ray(DVec3::NEG_Y), None);
        assert!((floor.range_along_ray(DVec3::Y).unwrap() - 0.5).abs() < 1e-15);
        assert!(matches!(ray_residual_image(&plane, &r, &ranges, &[w * h]), Err(PlaneError::IndexOutOfRange { .. })));
        assert!(matches!(ray_residual_image(&plane, &r, &ranges[1..], &[]), Err(PlaneError::SizeMismatch { .. })));
    }

    #[test]
    fn masked_smoothing_keeps_smooth_patterns_and_removes_noise() {
        let (w, h) = (120, 90);
        let mut rng = rand_pcg::Pcg64::seed_from_u64(1);
        let noise = Normal::new(0.0, 0.005).unwrap();
        // A 10 mm sinusoid of 60 px wavelength plus 5 mm white noise, on a
        // mask with a hole and a ragged edge.
        let pattern = |i: usize| 0.01 * (std::f64::consts::TAU * (i % w) as f64 / 60.0).sin();
        let masked = |i: usize| {
            let (row, col) = (i / w, i % w);
            (40..50).contains(&row) && (50..70).contains(&col) || (col + row) % 17 == 0
        };
        let values: Vec<f64> = (0..w * h).map(|i| if masked(i) { f64::NAN } else { pattern(i) + noise.sample(&mut rng) }).collect();
        let sigma = 3.0;
        let smooth = smooth_masked(&values, w, sigma).unwrap();
        let (mut e_raw, mut e_smooth, mut n) = (0.0, 0.0, 0.0);
        for i in 0..w * h {
            if masked(i) {
                assert!(smooth[i].is_nan());
                continue;
            }
            e_raw += (values[i] - pattern(i)).powi(2);
            e_smooth += (smooth[i] - pattern(i)).powi(2);
            n += 1.0;
        }
        let (e_raw, e_smooth) = ((e_raw / n).sqrt(), (e_smooth / n).sqrt());
        // Expected: the noise std falls to 5 mm / (2 sqrt(pi) sigma) = 0.47
        // mm; the blur damps the sinusoid by exp(-2 pi^2 sigma^2 / 60^2) =
        // 0.952, an RMS error of 0.34 mm; together 0.58 mm, more at the
        // image edges and the hole (fewer pixels averaged): bound 1 mm.
        assert!((e_raw - 0.005).abs() < 0.0003, "{e_raw}");
        assert!(e_smooth < 0.001, "{e_smooth}");
        // A constant stays that constant exactly (normalisation), NaN
        // stays NaN, sigma 0 is the identity, bad input is an error.
        let c: Vec<f64> = (0..w * h).map(|i| if masked(i) { f64::NAN } else { 0.25 }).collect();
        assert!(smooth_masked(&c, w, 6.0).unwrap().iter().zip(&c).all(|(a, b)| a.is_nan() && b.is_nan() || (a - b).abs() < 1e-15));
        assert!(smooth_masked(&[f64::NAN; 12], 4, 2.0).unwrap().iter().all(|v| v.is_nan()));
        assert_eq!(smooth_masked(&[1.0, 2.0], 2, 0.0).unwrap(), vec![1.0, 2.0]);
        assert!(smooth_masked(&values, 7, 2.0).is_err());
        assert!(smooth_masked(&values, w, -1.0).is_err());
        assert!(smooth_masked(&values, w, f64::NAN).is_err());
    }
}
