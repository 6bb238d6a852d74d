//! Lens intrinsics and distortion fitted to per-pixel rays.
//!
//! A calibrated camera that exports its point cloud (the SR4000's `x, y, z`
//! blocks, [`crate::mesa`]) gives the ray of every pixel. This module fits
//! a [`CameraModel`] to those rays: pinhole `fx, fy, cx, cy`, radial `k1,
//! k2` and, where asked, `k3` and the tangential `p1, p2` (the OpenCV
//! convention of [`crate::camera`]). It minimises the reprojection error in
//! pixels: each pixel's ray is projected through the model and compared
//! with the pixel's own centre `(col, row)` (pixel centres at integer
//! image coordinates, as [`CameraModel::project`] uses them).
//!
//! Where the points lie at different depths, the optical centre's position
//! in their frame (`tx, ty, tz`, [`Lens::origin`]) can be fitted too: an
//! export's coordinates need not start at the optical centre, and a
//! pixel's ray read off a point through the export's origin is then off
//! by about `fx x tz / z` (the SR4000's start 11 mm in front of the
//! centre: 0.3 px at the image edge at 2 m).
//!
//! | step | what |
//! |---|---|
//! | start | the better of the given camera (a pinhole, [`pinhole`]) and a linear fit of `u = cx + fx x (1 + k1 r^2 + k2 r^4 ...)` per axis |
//! | solve | Levenberg-Marquardt (nalgebra, analytic Jacobian, Marquardt's diagonal damping) on the weighted squared error |
//! | robust | up to [`LensFitOptions::rounds`] rounds: pixels whose normalised error is beyond [`LensFitOptions::reject_sigmas`] robust sigmas (and beyond [`LensFitOptions::reject_floor_px`]) are left out of the next round; stops when the set of pixels stays the same |
//!
//! The robust sigma is `median(|e| sqrt(w / mean w)) / 1.1774`: the median
//! of a two-dimensional Gaussian error's length is `sigma sqrt(2 ln 2)`.

use crate::camera::{CameraModel, Distortion, lens_jacobian};
use crate::error::{CoreError, Result};
use crate::frame::Frame;
use crate::mesa::{X, Y, Z};
use glam::DVec3;
use nalgebra::{SMatrix, SVector};

/// Number of parameters of the full model: `fx, fy, cx, cy, k1, k2, k3,
/// p1, p2` and the origin `tx, ty, tz` (m) of the rays ([`LensTerms::origin`]).
pub const PARAMETERS: usize = 12;
/// Their names, in the order of the fit's parameter vector.
pub const PARAMETER_NAMES: [&str; PARAMETERS] = ["fx", "fy", "cx", "cy", "k1", "k2", "k3", "p1", "p2", "tx", "ty", "tz"];
/// Median of the length of a 2-D standard Gaussian vector, `sqrt(2 ln 2)`.
const RAYLEIGH_MEDIAN: f64 = 1.177_410_022_515_474_6;
/// Fewest pixels a fit needs (many more than the 9 parameters: a lens is
/// fitted over the whole image).
pub const MIN_PIXELS: usize = 50;

/// A point on every pixel's ray (row-major) with a weight; a pixel with
/// weight 0, or a point that is not finite or not in front of the camera,
/// has none. Where the origin is not fitted only the points' directions
/// matter.
#[derive(Debug, Clone, PartialEq)]
pub struct PixelRays {
    pub width: usize,
    pub height: usize,
    /// Points (or directions) in the camera frame (x right, y down, z
    /// forward), m.
    pub points: Vec<DVec3>,
    /// Relative inverse variance of each pixel's reprojection error.
    pub weights: Vec<f64>,
}

impl PixelRays {
    /// Points with their weights; both must have `width * height` entries.
    pub fn new(width: usize, height: usize, points: Vec<DVec3>, weights: Vec<f64>) -> Result<PixelRays> {
        let n = width * height;
        if points.len() != n || weights.len() != n {
            return Err(CoreError::LensFit(format!(
                "{} points and {} weights for a {width} x {height} image ({n} pixels)",
                points.len(),
                weights.len()
            )));
        }
        Ok(PixelRays { width, height, points, weights })
    }

    /// The points of frames of one still camera, read off their `x, y, z`
    /// channels ([`crate::mesa`]): per pixel, the mean of the points with
    /// `z > min_depth_m` (a pixel without a point reads about 0 there).
    /// Points of one pixel lie on one line (its ray), and so does their
    /// mean. A point's coordinates are rounded to a fixed step in the
    /// export, so the error of its direction in pixels goes as `1 / z`:
    /// the weight is `n z_mean^2` (m^2) for `n` points.
    pub fn from_frames(frames: &[&Frame], min_depth_m: f64) -> Result<PixelRays> {
        let first = frames.first().ok_or_else(|| CoreError::LensFit("no frames to read rays from".into()))?;
        let (w, h) = (first.width, first.height);
        let mut sum = vec![DVec3::ZERO; w * h];
        let mut count = vec![0usize; w * h];
        for f in frames {
            if (f.width, f.height) != (w, h) {
                return Err(CoreError::SizeMismatch { expected_w: w, expected_h: h, got_w: f.width, got_h: f.height });
            }
            let (x, y, z) = (f.channel(X)?, f.channel(Y)?, f.channel(Z)?);
            for i in 0..w * h {
                let p = DVec3::new(x[i] as f64, y[i] as f64, z[i] as f64);
                if p.is_finite() && p.z > min_depth_m {
                    sum[i] += p;
                    count[i] += 1;
                }
            }
        }
        let points = sum.iter().zip(&count).map(|(s, &n)| if n > 0 { *s / n as f64 } else { DVec3::ZERO }).collect::<Vec<_>>();
        let weights = points.iter().zip(&count).map(|(p, &n)| n as f64 * p.z * p.z).collect();
        PixelRays::new(w, h, points, weights)
    }

    /// Whether pixel `i` has a point.
    pub fn has_ray(&self, i: usize) -> bool {
        let r = self.points[i];
        self.weights[i] > 0.0 && self.weights[i].is_finite() && r.is_finite() && r.z > 0.0
    }

    /// Pixels with a point.
    pub fn count(&self) -> usize {
        (0..self.points.len()).filter(|&i| self.has_ray(i)).count()
    }

    /// The same points with the pixels `keep(col, row)` refuses given weight 0.
    pub fn subset(&self, keep: impl Fn(usize, usize) -> bool) -> PixelRays {
        let weights = self.weights.iter().enumerate().map(|(i, &w)| if keep(i % self.width, i / self.width) { w } else { 0.0 }).collect();
        PixelRays { width: self.width, height: self.height, points: self.points.clone(), weights }
    }
}

/// A camera model and where its optical centre lies in the frame of the
/// points: pixel `(u, v)` sees the point `p` where
/// `camera.project(p - origin) = (u, v)`. An export's coordinates need
/// not start at the optical centre (the SR4000's start about 1 cm in
/// front of it: docs/diagnose.md).
#[derive(Debug, Clone, PartialEq)]
pub struct Lens {
    pub camera: CameraModel,
    /// m; zero for rays through the origin.
    pub origin: DVec3,
}

impl Lens {
    /// `camera` with its centre at the origin.
    pub fn at_origin(camera: CameraModel) -> Lens {
        Lens { camera, origin: DVec3::ZERO }
    }
}

/// Which terms beyond `fx, fy, cx, cy, k1, k2` are fitted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LensTerms {
    /// The sixth-order radial term `k3`.
    pub k3: bool,
    /// The tangential terms `p1, p2`.
    pub tangential: bool,
    /// The optical centre's position `tx, ty, tz` in the points' frame
    /// ([`Lens::origin`]); needs points at different depths.
    pub origin: bool,
}

impl LensTerms {
    /// The fitted parameters, in [`PARAMETER_NAMES`] order.
    pub fn free(self) -> [bool; PARAMETERS] {
        let (k, t, o) = (self.k3, self.tangential, self.origin);
        [true, true, true, true, true, true, k, t, t, o, o, o]
    }

    /// Number of fitted parameters.
    pub fn count(self) -> usize {
        self.free().iter().filter(|&&f| f).count()
    }

    /// `fx fy cx cy k1 k2`, then `+ k3`, `+ p1 p2`, `+ tx ty tz`.
    pub fn label(self) -> String {
        PARAMETER_NAMES.iter().zip(self.free()).filter(|(_, f)| *f).map(|(n, _)| *n).collect::<Vec<_>>().join(" ")
    }
}

/// How the fit runs.
#[derive(Debug, Clone, PartialEq)]
pub struct LensFitOptions {
    pub terms: LensTerms,
    /// Levenberg-Marquardt iterations per round, at most.
    pub max_iterations: usize,
    /// Rounds of fit and rejection, at most.
    pub rounds: usize,
    /// A pixel is left out beyond this many robust sigmas ...
    pub reject_sigmas: f64,
    /// ... and beyond this error in pixels (normalised by the weight), so
    /// that rays as exact as a float's rounding keep every pixel the model
    /// describes to a fraction of a pixel.
    pub reject_floor_px: f64,
}

impl Default for LensFitOptions {
    /// `k1, k2` only; 200 iterations; 6 rounds; 5 sigmas (a Gaussian error
    /// length exceeds 5 sigma with probability `exp(-12.5)` = 4e-6, so
    /// inliers stay in) and 0.5 px (assumed: half a pixel, well below the
    /// 2 px and more of a pixel whose point is another pixel's).
    fn default() -> Self {
        LensFitOptions { terms: LensTerms::default(), max_iterations: 200, rounds: 6, reject_sigmas: 5.0, reject_floor_px: 0.5 }
    }
}

/// A fitted lens.
#[derive(Debug, Clone, PartialEq)]
pub struct LensFit {
    pub lens: Lens,
    pub terms: LensTerms,
    /// Per pixel: used in the final round (has a point and was not rejected).
    pub inliers: Vec<bool>,
    /// Pixels used, and pixels with a point that were rejected.
    pub used: usize,
    pub rejected: usize,
    /// Unweighted rms reprojection error over the used pixels, px (the
    /// length of the 2-D error).
    pub rms_px: f64,
    /// Weighted sum of squared errors over the used pixels (px^2 times
    /// the weights' unit).
    pub ssr: f64,
    /// The robust sigma of the last round (px, per axis).
    pub sigma_px: f64,
    /// Levenberg-Marquardt iterations over every round.
    pub iterations: usize,
}

type Vec12 = SVector<f64, PARAMETERS>;
type Mat12 = SMatrix<f64, PARAMETERS, PARAMETERS>;

fn to_params(l: &Lens) -> Vec12 {
    let (c, d, o) = (&l.camera, &l.camera.distortion, l.origin);
    Vec12::from_column_slice(&[c.fx, c.fy, c.cx, c.cy, d.k1, d.k2, d.k3, d.p1, d.p2, o.x, o.y, o.z])
}

fn to_lens(p: &Vec12, width: usize, height: usize) -> Lens {
    Lens {
        camera: CameraModel {
            width,
            height,
            fx: p[0],
            fy: p[1],
            cx: p[2],
            cy: p[3],
            distortion: Distortion { k1: p[4], k2: p[5], k3: p[6], p1: p[7], p2: p[8] },
        },
        origin: DVec3::new(p[9], p[10], p[11]),
    }
}

/// The reprojection error `(u - col, v - row)` of pixel `i` through
/// `lens`, `None` where the pixel has no point (or it is behind the lens).
pub fn residual(lens: &Lens, rays: &PixelRays, i: usize) -> Option<(f64, f64)> {
    if !rays.has_ray(i) {
        return None;
    }
    let (u, v) = lens.camera.project(rays.points[i] - lens.origin)?;
    let (col, row) = ((i % rays.width) as f64, (i / rays.width) as f64);
    let e = (u - col, v - row);
    (e.0.is_finite() && e.1.is_finite()).then_some(e)
}

/// Unweighted rms reprojection error (px) over the pixels with a point and
/// `mask` (every pixel with a point where `None`); `None` without any.
pub fn rms_px(lens: &Lens, rays: &PixelRays, mask: Option<&[bool]>) -> Option<f64> {
    let (mut s, mut n) = (0.0, 0usize);
    for i in 0..rays.points.len() {
        if mask.is_some_and(|m| !m[i]) {
            continue;
        }
        if let Some((a, b)) = residual(lens, rays, i) {
            s += a * a + b * b;
            n += 1;
        }
    }
    (n > 0).then(|| (s / n as f64).sqrt())
}

/// Weighted sum of squared reprojection errors over `mask`.
pub fn weighted_ssr(lens: &Lens, rays: &PixelRays, mask: &[bool]) -> f64 {
    (0..rays.points.len())
        .filter(|&i| mask[i])
        .filter_map(|i| residual(lens, rays, i).map(|(a, b)| rays.weights[i] * (a * a + b * b)))
        .sum()
}

/// The pinhole (no distortion) fitted per axis to the points' directions
/// by linear least squares, `col = fx x / z + cx`, `row = fy y / z + cy`:
/// the start [`crate::mesa::estimate_camera`] gives for a frame.
pub fn pinhole(rays: &PixelRays) -> Result<CameraModel> {
    let (fx, cx) = axis_fit::<2>(rays, true).map(|a| (a[1], a[0])).ok_or_else(too_few)?;
    let (fy, cy) = axis_fit::<2>(rays, false).map(|a| (a[1], a[0])).ok_or_else(too_few)?;
    Ok(CameraModel { width: rays.width, height: rays.height, fx, fy, cx, cy, distortion: Distortion::default() })
}

fn too_few() -> CoreError {
    CoreError::LensFit(format!("fewer than {MIN_PIXELS} pixels with a point, or points that do not span the image"))
}

/// Per axis: `pixel = a0 + a1 x + a2 x r^2 + a3 x r^4 (+ a4 x r^6)` by
/// weighted least squares over the pixels with a point (`x` the
/// normalised coordinate along the axis), `K` coefficients.
fn axis_fit<const K: usize>(rays: &PixelRays, along_col: bool) -> Option<[f64; K]> {
    let mut a = SMatrix::<f64, K, K>::zeros();
    let mut b = SVector::<f64, K>::zeros();
    let mut n = 0usize;
    for i in 0..rays.points.len() {
        if !rays.has_ray(i) {
            continue;
        }
        let r = rays.points[i];
        let (x, y) = (r.x / r.z, r.y / r.z);
        let r2 = x * x + y * y;
        let (t, pix) = if along_col { (x, (i % rays.width) as f64) } else { (y, (i / rays.width) as f64) };
        let mut basis = SVector::<f64, K>::zeros();
        basis[0] = 1.0;
        let mut m = t;
        for k in 1..K {
            basis[k] = m;
            m *= r2;
        }
        let w = rays.weights[i];
        a += w * basis * basis.transpose();
        b += w * pix * basis;
        n += 1;
    }
    if n < MIN_PIXELS {
        return None;
    }
    let x = a.cholesky()?.solve(&b);
    x.iter().all(|v| v.is_finite()).then(|| std::array::from_fn(|k| x[k]))
}

/// The linear start with radial terms: each axis's fit with `k1, k2 (, k3)`,
/// the two axes' `k` averaged.
fn radial_start(rays: &PixelRays, k3: bool) -> Option<CameraModel> {
    let (ax, ay): (Vec<f64>, Vec<f64>) = if k3 {
        (axis_fit::<5>(rays, true)?.to_vec(), axis_fit::<5>(rays, false)?.to_vec())
    } else {
        (axis_fit::<4>(rays, true)?.to_vec(), axis_fit::<4>(rays, false)?.to_vec())
    };
    let k = |j: usize| 0.5 * (ax[j] / ax[1] + ay[j] / ay[1]);
    let distortion = Distortion { k1: k(2), k2: k(3), k3: if k3 { k(4) } else { 0.0 }, p1: 0.0, p2: 0.0 };
    let cam = CameraModel { width: rays.width, height: rays.height, fx: ax[1], fy: ay[1], cx: ax[0], cy: ay[0], distortion };
    (cam.fx > 0.0 && cam.fy > 0.0).then_some(cam)
}

/// Normal equations `J^T W J`, `J^T W e` and the cost over `mask`.
fn normal_equations(p: &Vec12, rays: &PixelRays, mask: &[bool]) -> (Mat12, Vec12, f64) {
    let (fx, fy, cx, cy) = (p[0], p[1], p[2], p[3]);
    let (k1, k2, k3, p1, p2) = (p[4], p[5], p[6], p[7], p[8]);
    let d = Distortion { k1, k2, k3, p1, p2 };
    let origin = DVec3::new(p[9], p[10], p[11]);
    let mut jtj = Mat12::zeros();
    let mut jte = Vec12::zeros();
    let mut cost = 0.0;
    for (i, _) in mask.iter().enumerate().filter(|(_, m)| **m) {
        let q = rays.points[i] - origin;
        if q.z <= 0.0 {
            continue;
        }
        let (x, y) = (q.x / q.z, q.y / q.z);
        let (xd, yd) = d.distort(x, y);
        let eu = fx * xd + cx - (i % rays.width) as f64;
        let ev = fy * yd + cy - (i / rays.width) as f64;
        if !(eu.is_finite() && ev.is_finite()) {
            continue;
        }
        // d(xd, yd) / d(x, y), for the origin's terms.
        let (dxx, dxy, dyy) = d.jacobian(x, y);
        // d(x, y) / d(tx, ty, tz): x = (X - tx) / (Z - tz).
        let iz = 1.0 / q.z;
        let (dx_t, dy_t) = ([-iz, 0.0, x * iz], [0.0, -iz, y * iz]);
        let du_t: [f64; 3] = std::array::from_fn(|k| fx * (dxx * dx_t[k] + dxy * dy_t[k]));
        let dv_t: [f64; 3] = std::array::from_fn(|k| fy * (dxy * dx_t[k] + dyy * dy_t[k]));
        let (lu, lv) = lens_jacobian(fx, fy, x, y, xd, yd);
        let ju = Vec12::from_iterator(lu.into_iter().chain(du_t));
        let jv = Vec12::from_iterator(lv.into_iter().chain(dv_t));
        let w = rays.weights[i];
        jtj += w * (ju * ju.transpose() + jv * jv.transpose());
        jte += w * (eu * ju + ev * jv);
        cost += w * (eu * eu + ev * ev);
    }
    (jtj, jte, cost)
}

fn cost(p: &Vec12, rays: &PixelRays, mask: &[bool]) -> f64 {
    weighted_ssr(&to_lens(p, rays.width, rays.height), rays, mask)
}

/// Levenberg-Marquardt from `p` over `mask`; returns the parameters and
/// the iterations taken.
fn levenberg_marquardt(mut p: Vec12, rays: &PixelRays, mask: &[bool], free: [bool; PARAMETERS], max_iterations: usize) -> (Vec12, usize) {
    let mut lambda = 1e-3;
    let mut it = 0;
    let (mut jtj, mut jte, mut c) = normal_equations(&p, rays, mask);
    while it < max_iterations {
        it += 1;
        let mut a = jtj;
        let mut g = -jte;
        for k in 0..PARAMETERS {
            if free[k] {
                a[(k, k)] += lambda * jtj[(k, k)].max(1e-12);
            } else {
                for j in 0..PARAMETERS {
                    a[(k, j)] = 0.0;
                    a[(j, k)] = 0.0;
                }
                a[(k, k)] = 1.0;
                g[k] = 0.0;
            }
        }
        let Some(step) = a.cholesky().map(|ch| ch.solve(&g)).or_else(|| a.lu().solve(&g)) else {
            lambda *= 10.0;
            if lambda > 1e12 {
                break;
            }
            continue;
        };
        let q = p + step;
        let cq = cost(&q, rays, mask);
        if cq.is_finite() && cq < c {
            let gain = (c - cq) / c.max(f64::MIN_POSITIVE);
            p = q;
            (jtj, jte, c) = normal_equations(&p, rays, mask);
            lambda = (lambda / 3.0).max(1e-12);
            // A relative decrease below 1e-12 is the rounding of the sum.
            if gain < 1e-12 {
                break;
            }
        } else {
            lambda *= 4.0;
            if lambda > 1e12 {
                break;
            }
        }
    }
    (p, it)
}

/// Fits the lens to `rays` from `start` (module docs). The fitted model
/// must pass [`CameraModel::validate`] (one ray per pixel, in order).
pub fn fit_lens(rays: &PixelRays, start: &CameraModel, opts: &LensFitOptions) -> Result<LensFit> {
    fit_free(rays, &Lens::at_origin(start.clone()), opts.terms.free(), opts)
}

fn fit_free(rays: &PixelRays, start: &Lens, free: [bool; PARAMETERS], opts: &LensFitOptions) -> Result<LensFit> {
    let cam = &start.camera;
    if (cam.width, cam.height) != (rays.width, rays.height) {
        return Err(CoreError::SizeMismatch { expected_w: rays.width, expected_h: rays.height, got_w: cam.width, got_h: cam.height });
    }
    let n = rays.points.len();
    let mut mask: Vec<bool> = (0..n).map(|i| rays.has_ray(i)).collect();
    let with_ray = mask.iter().filter(|&&m| m).count();
    if with_ray < MIN_PIXELS {
        return Err(too_few());
    }
    // The start's terms that are not fitted stay as they are; the linear
    // start has none of them.
    let mut p = to_params(start);
    if let Some(lin) = radial_start(rays, free[6]) {
        let q = to_params(&Lens { camera: lin, origin: start.origin });
        let c0 = cost(&p, rays, &mask);
        let cq = cost(&q, rays, &mask);
        // The linear start where it does better, or where the given one
        // has no finite cost.
        if cq.is_finite() && (c0.is_nan() || cq < c0) {
            p = q;
        }
    }
    let mut iterations = 0;
    let mut sigma = f64::NAN;
    let mean_w = (0..n).filter(|&i| rays.has_ray(i)).map(|i| rays.weights[i]).sum::<f64>() / with_ray as f64;
    for _ in 0..opts.rounds.max(1) {
        let (q, it) = levenberg_marquardt(p, rays, &mask, free, opts.max_iterations);
        p = q;
        iterations += it;
        let lens = to_lens(&p, rays.width, rays.height);
        let norm: Vec<Option<f64>> =
            (0..n).map(|i| residual(&lens, rays, i).map(|(a, b)| a.hypot(b) * (rays.weights[i] / mean_w).sqrt())).collect();
        let mut inl: Vec<f64> = norm.iter().zip(&mask).filter(|(_, m)| **m).filter_map(|(e, _)| *e).collect();
        if inl.is_empty() {
            return Err(too_few());
        }
        inl.sort_by(f64::total_cmp);
        sigma = inl[inl.len() / 2] / RAYLEIGH_MEDIAN;
        let limit = (opts.reject_sigmas * sigma).max(opts.reject_floor_px);
        let next: Vec<bool> = norm.iter().map(|e| e.is_some_and(|e| e <= limit)).collect();
        if next.iter().filter(|&&m| m).count() < MIN_PIXELS {
            return Err(too_few());
        }
        let same = next == mask;
        mask = next;
        if same {
            break;
        }
    }
    // The last round's rejection may have changed the set: refit on it.
    let (q, it) = levenberg_marquardt(p, rays, &mask, free, opts.max_iterations);
    p = q;
    iterations += it;
    let lens = to_lens(&p, rays.width, rays.height);
    lens.camera.validate().map_err(|e| CoreError::LensFit(format!("the fitted lens is no camera: {e}")))?;
    let used = mask.iter().filter(|&&m| m).count();
    Ok(LensFit {
        rms_px: rms_px(&lens, rays, Some(&mask)).unwrap_or(f64::NAN),
        ssr: weighted_ssr(&lens, rays, &mask),
        lens,
        terms: LensTerms { k3: free[6], tangential: free[7], origin: free[9] },
        inliers: mask,
        used,
        rejected: with_ray - used,
        sigma_px: sigma,
        iterations,
    })
}

/// rms distance (px) between where two camera models put the same rays:
/// the rays of `a` through every `stride`-th pixel, projected through `b`.
/// Two models whose parameters differ (k1 against k2) can describe the
/// same lens; this compares what they do.
pub fn projection_rms_px(a: &CameraModel, b: &CameraModel, stride: usize) -> f64 {
    let stride = stride.max(1);
    let (mut s, mut n) = (0.0, 0usize);
    for row in (0..a.height).step_by(stride) {
        for col in (0..a.width).step_by(stride) {
            if let Some((u, v)) = b.project(a.pixel_ray(col, row)) {
                s += (u - col as f64).powi(2) + (v - row as f64).powi(2);
                n += 1;
            }
        }
    }
    if n == 0 { f64::INFINITY } else { (s / n as f64).sqrt() }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobian_matches_central_differences() {
        let cam = CameraModel {
            width: 20,
            height: 16,
            fx: 120.0,
            fy: 118.0,
            cx: 9.7,
            cy: 7.2,
            distortion: Distortion { k1: -0.3, k2: 0.1, k3: 0.02, p1: 0.003, p2: -0.002 },
        };
        // Points at 0.5 - 2.4 m, so that the origin's terms are not degenerate.
        let pts = cam.pixel_rays().iter().enumerate().map(|(i, r)| *r * (0.5 + (i % 7) as f64 * 0.3)).collect();
        let rays = PixelRays::new(20, 16, pts, vec![1.0; 320]).unwrap();
        // A shifted model, so that the residuals are not all zero.
        let mut p = to_params(&Lens { camera: cam, origin: DVec3::new(0.01, -0.02, 0.03) });
        p[2] += 0.3;
        p[4] += 0.05;
        let mask = vec![true; 320];
        let (_, jte, c) = normal_equations(&p, &rays, &mask);
        for k in 0..PARAMETERS {
            let h = 1e-6 * p[k].abs().max(1e-2);
            let (mut a, mut b) = (p, p);
            a[k] += h;
            b[k] -= h;
            // d(cost)/dp = 2 J^T W e.
            let num = (cost(&a, &rays, &mask) - cost(&b, &rays, &mask)) / (2.0 * h);
            // Central differences of a quadratic-ish cost: 1e-5 relative.
            assert!((num - 2.0 * jte[k]).abs() <= 1e-5 * num.abs().max(c), "{}: {num} vs {}", PARAMETER_NAMES[k], 2.0 * jte[k]);
        }
    }
}
