//! A lens and a range offset fitted to planes seen in one range frame: a
//! self-calibration for a camera whose lens and range zero are not
//! recorded (the MLX75027 table-top set: no lens, and a range offset that
//! is only a phase convention).
//!
//! The measured range `r` of pixel `(u, v)` gives the point `(r + delta)
//! ray(u, v)`. A wrong focal length or distortion bends the rays' fan, a
//! wrong offset `delta` moves every point along its own ray: both make a
//! plane of the scene come out curved (a plane `n . p = d` seen with an
//! offset error `e` becomes `n . p = d - e (n . ray)`, which varies across
//! the field of view). The fit finds the focal length scale `s` (`fx, fy`
//! of the start camera times `s`; the principal point stays), the radial
//! distortion `k1` (and `k2` where asked) and `delta` that make the given
//! regions flattest:
//!
//! ```text
//! cost = sum over regions  mean(((n_j . p_i + d_j) / (n_j . ray_i))^2)   (each region's own best plane)
//!      + sum over pairs    (w cos(angle(n_a, n_b)))^2          (pairs known to be perpendicular)
//! ```
//!
//! The residual is the range error along the pixel's ray that the plane
//! explains (the orthogonal distance over the cosine of incidence): the
//! noise is in the range, and an orthogonal distance would let the fit
//! shrink the scene (a negative offset) to make close surfaces look flat.
//! Each region's plane is the least-squares plane of those residuals at
//! the current parameters (a variable projection: the planes never enter
//! the simplex). Planes alone leave a valley: a longer
//! focal length with more barrel distortion and a smaller offset bend the
//! points almost alike, so the flatness of a wall and a table pins the
//! lens only to a few per cent; a pair of planes known to meet at a right
//! angle (a table and the wall behind it, the faces of a block) closes the
//! valley. `w` (metres) says how much a right angle counts: a 1-degree
//! error costs as `w x 0.017` m of RMS.
//!
//! | step | what |
//! |---|---|
//! | points | at most [`PlaneLensOptions::max_points_per_region`] of each region (an even stride), valid ranges only |
//! | solve | Nelder-Mead ([`crate::fit::nelder_mead`]) over `(s, k1, [k2], delta)` |
//! | robust | up to [`PlaneLensOptions::rounds`] rounds: points beyond [`PlaneLensOptions::trim_sigmas`] robust sigmas (1.4826 x the median absolute residual) of their plane are left out of the next round; stops when no point changes side |
//!
//! A parameter set whose distortion cannot be inverted at some pixel of
//! the regions (the lens folds over) costs infinity.

use crate::camera::{CameraModel, Distortion};
use crate::filters::valid_range;
use crate::fit::nelder_mead;
use crate::plane::Plane;
use glam::DVec3;

/// Why a self-calibration could not be done.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PlaneLensError {
    #[error("{got} range values for a {width} x {height} camera")]
    SizeMismatch { width: usize, height: usize, got: usize },
    #[error("region {region} has {points} valid pixels; a plane needs at least {min}")]
    TooFewPoints { region: usize, points: usize, min: usize },
    #[error("pixel {pixel} of region {region} is outside the {width} x {height} image")]
    PixelOutside { region: usize, pixel: usize, width: usize, height: usize },
    #[error("perpendicular pair ({a}, {b}) names a region that is not given ({regions} regions)")]
    BadPair { a: usize, b: usize, regions: usize },
    #[error("{0} regions: the fit needs at least two planes")]
    TooFewRegions(usize),
    #[error("invalid option: {0}")]
    InvalidOption(String),
    #[error("no lens makes the regions flat: every parameter set tried folds the lens inside the image or loses a plane")]
    NoSolution,
}

/// Settings of [`fit_lens_to_planes`].
#[derive(Debug, Clone, PartialEq)]
pub struct PlaneLensOptions {
    /// Fit `k2` too (else it stays at the start camera's). Default false:
    /// two planes pin `k1` at best.
    pub fit_k2: bool,
    /// Fit the range offset `delta` (else it stays 0). Default true.
    pub fit_offset: bool,
    /// Region pairs known to be perpendicular.
    pub perpendicular: Vec<(usize, usize)>,
    /// Weight `w` of a right angle (m). Default 0.1: a 1-degree error
    /// costs as 1.7 mm of RMS, about half the per-pixel noise of the
    /// MLX75027 set, so a right angle holds within a degree or so unless
    /// the flatness asks strongly otherwise (assumed).
    pub perpendicular_weight_m: f64,
    /// Points used per region. Default 4000 (assumed: the RMS of 4000
    /// points is known to 2 %).
    pub max_points_per_region: usize,
    /// Robust rounds. Default 3.
    pub rounds: usize,
    /// Inlier band in robust sigmas. Default 3.
    pub trim_sigmas: f64,
    /// Simplex iterations per round. Default 2000.
    pub max_iterations: usize,
}

impl Default for PlaneLensOptions {
    fn default() -> Self {
        PlaneLensOptions {
            fit_k2: false,
            fit_offset: true,
            perpendicular: Vec::new(),
            perpendicular_weight_m: 0.1,
            max_points_per_region: 4000,
            rounds: 3,
            trim_sigmas: 3.0,
            max_iterations: 2000,
        }
    }
}

/// One region after the fit.
#[derive(Debug, Clone, PartialEq)]
pub struct RegionFit {
    /// Its plane in the fitted camera's frame.
    pub plane: Plane,
    /// RMS range residual of its inliers (m): along each pixel's ray.
    pub rms_m: f64,
    /// Points used and inliers among them.
    pub points: usize,
    pub inliers: usize,
}

/// The fitted lens and offset.
#[derive(Debug, Clone, PartialEq)]
pub struct PlaneLensFit {
    /// The start camera with `fx, fy` scaled and `k1` (and `k2`) fitted.
    pub camera: CameraModel,
    /// Add this to every measured range (m).
    pub range_offset_m: f64,
    pub regions: Vec<RegionFit>,
    /// Angle between the planes of each perpendicular pair (degrees).
    pub pair_angles_deg: Vec<f64>,
    /// The same figures at the start camera and offset 0 (robust plane per
    /// region), for comparison.
    pub start_rms_m: Vec<f64>,
    pub start_pair_angles_deg: Vec<f64>,
    pub evaluations: usize,
    pub converged: bool,
}

/// Fewest valid points of a region.
pub const MIN_POINTS: usize = 30;

/// The camera of parameters `(s, k1, k2)` from `start`.
fn camera_of(start: &CameraModel, s: f64, k1: f64, k2: f64) -> CameraModel {
    CameraModel { fx: start.fx * s, fy: start.fy * s, distortion: Distortion { k1, k2, ..start.distortion }, ..start.clone() }
}

/// The ray of image point `(u, v)`, `None` where the distortion cannot be
/// inverted there (its Newton iteration does not come back to the point).
fn ray_checked(cam: &CameraModel, u: f64, v: f64) -> Option<DVec3> {
    let xd = (u - cam.cx) / cam.fx;
    let yd = (v - cam.cy) / cam.fy;
    let (x, y) = cam.distortion.undistort(xd, yd);
    let (bx, by) = cam.distortion.distort(x, y);
    if !((bx - xd).abs() < 1e-9 && (by - yd).abs() < 1e-9 && x.is_finite() && y.is_finite()) {
        return None;
    }
    Some(DVec3::new(x, y, 1.0).normalize())
}

/// Whether the lens has a ray for every pixel of the image, in order: the
/// normalised radius of the ray grows along the line from the principal
/// point to the farthest corner (64 steps). A radial lens that is
/// invertible along that line is invertible at every pixel nearer the
/// centre, and a lens that folds inside the image (a strong negative `k1`
/// beyond the image circle) is refused, as [`CameraModel::validate`]
/// would refuse it.
fn lens_covers_image(cam: &CameraModel) -> bool {
    let (w, h) = (cam.width as f64 - 1.0, cam.height as f64 - 1.0);
    let corner = [(0.0, 0.0), (w, 0.0), (0.0, h), (w, h)]
        .into_iter()
        .max_by(|a, b| (a.0 - cam.cx).hypot(a.1 - cam.cy).total_cmp(&(b.0 - cam.cx).hypot(b.1 - cam.cy)))
        .unwrap_or((0.0, 0.0));
    let mut last = -1.0;
    for k in 0..=64 {
        let t = k as f64 / 64.0;
        let Some(ray) = ray_checked(cam, cam.cx + t * (corner.0 - cam.cx), cam.cy + t * (corner.1 - cam.cy)) else { return false };
        let r = ray.x.hypot(ray.y) / ray.z;
        if r <= last {
            return false;
        }
        last = r;
    }
    true
}

/// One region's sample: pixel coordinates and measured ranges.
struct Sample {
    uv: Vec<(f64, f64)>,
    range: Vec<f64>,
    keep: Vec<bool>,
}

/// The points of a sample (all of them, or its inliers) at a camera and
/// offset; `None` where any pixel's ray, inlier or not, cannot be formed
/// (a lens that folds over inside a region is no solution).
fn points(cam: &CameraModel, delta: f64, s: &Sample, all: bool) -> Option<Vec<(DVec3, DVec3)>> {
    let mut out = Vec::with_capacity(s.uv.len());
    for ((&(u, v), &r), &k) in s.uv.iter().zip(&s.range).zip(&s.keep) {
        let ray = ray_checked(cam, u, v)?;
        if all || k {
            out.push((ray * (r + delta), ray));
        }
    }
    Some(out)
}

/// A pixel's range residual to a plane: how far along its ray the point
/// is from where the ray meets the plane (`(n . p + d) / (n . ray)`), the
/// error of the measured range that the plane explains. Unlike the
/// orthogonal distance it does not shrink when the scene is scaled down,
/// so a range offset cannot lower the cost by pulling the points in.
fn range_residual(plane: &Plane, (p, ray): (DVec3, DVec3)) -> f64 {
    let c = plane.normal.dot(ray).abs().max(MIN_COS);
    plane.signed_distance(p) / c
}

/// `|n . ray|` below which a pixel counts as grazing (about 84 degrees
/// from the normal): its range residual is taken at this cosine.
const MIN_COS: f64 = 0.1;

/// The plane of least squared range residuals (an orthogonal fit, then
/// one pass weighted by `1 / (n . ray)^2`), and their mean square.
fn plane_ms(pts: &[(DVec3, DVec3)]) -> Option<(Plane, f64)> {
    let xyz: Vec<DVec3> = pts.iter().map(|q| q.0).collect();
    let first = Plane::fit_least_squares(&xyz).ok()?;
    let weights: Vec<f64> = pts.iter().map(|(_, ray)| first.normal.dot(*ray).abs().max(MIN_COS).powi(-2)).collect();
    let plane = weighted_plane(&xyz, &weights).unwrap_or(first);
    let ms = pts.iter().map(|q| range_residual(&plane, *q).powi(2)).sum::<f64>() / pts.len() as f64;
    Some((plane, ms))
}

/// The plane of least weighted squared orthogonal distance.
fn weighted_plane(pts: &[DVec3], w: &[f64]) -> Option<Plane> {
    let total: f64 = w.iter().sum();
    let centroid = pts.iter().zip(w).fold(DVec3::ZERO, |s, (p, w)| s + *p * *w) / total;
    let mut c = [[0.0f64; 3]; 3];
    for (p, &wi) in pts.iter().zip(w) {
        let q = (*p - centroid).to_array();
        for (row, qr) in c.iter_mut().zip(q) {
            for (v, qk) in row.iter_mut().zip(q) {
                *v += wi * qr * qk;
            }
        }
    }
    let e = crate::plane::sym_eigen3(c)?;
    Plane::from_normal_point(e.vectors[0], centroid)
}

/// Angle between two planes' normals folded to [0, 90] degrees.
fn angle_deg(a: &Plane, b: &Plane) -> f64 {
    a.normal.dot(b.normal).abs().min(1.0).acos().to_degrees()
}

/// Fits a lens and a range offset so that each region of `range` (pixel
/// indices, row-major) is as flat as it can be, and each perpendicular
/// pair as square (module docs). `start` gives the principal point, the
/// starting focal length and distortion.
pub fn fit_lens_to_planes(
    start: &CameraModel,
    range: &[f32],
    regions: &[Vec<usize>],
    opts: &PlaneLensOptions,
) -> Result<PlaneLensFit, PlaneLensError> {
    let (w, h) = (start.width, start.height);
    if range.len() != w * h {
        return Err(PlaneLensError::SizeMismatch { width: w, height: h, got: range.len() });
    }
    if regions.len() < 2 {
        return Err(PlaneLensError::TooFewRegions(regions.len()));
    }
    for &(a, b) in &opts.perpendicular {
        if a >= regions.len() || b >= regions.len() || a == b {
            return Err(PlaneLensError::BadPair { a, b, regions: regions.len() });
        }
    }
    if !(opts.perpendicular_weight_m >= 0.0 && opts.perpendicular_weight_m.is_finite()) {
        return Err(PlaneLensError::InvalidOption(format!("perpendicular_weight_m = {}", opts.perpendicular_weight_m)));
    }
    if !(opts.trim_sigmas > 0.0 && opts.trim_sigmas.is_finite()) || opts.max_points_per_region < MIN_POINTS {
        return Err(PlaneLensError::InvalidOption(format!(
            "trim_sigmas = {} (must be > 0), max_points_per_region = {} (at least {MIN_POINTS})",
            opts.trim_sigmas, opts.max_points_per_region
        )));
    }
    let mut samples = Vec::with_capacity(regions.len());
    for (ri, region) in regions.iter().enumerate() {
        if let Some(&p) = region.iter().find(|&&p| p >= w * h) {
            return Err(PlaneLensError::PixelOutside { region: ri, pixel: p, width: w, height: h });
        }
        let valid: Vec<usize> = region.iter().copied().filter(|&p| valid_range(range[p])).collect();
        if valid.len() < MIN_POINTS {
            return Err(PlaneLensError::TooFewPoints { region: ri, points: valid.len(), min: MIN_POINTS });
        }
        let stride = valid.len().div_ceil(opts.max_points_per_region);
        let chosen: Vec<usize> = valid.into_iter().step_by(stride).collect();
        samples.push(Sample {
            uv: chosen.iter().map(|&p| ((p % w) as f64, (p / w) as f64)).collect(),
            range: chosen.iter().map(|&p| range[p] as f64).collect(),
            keep: vec![true; chosen.len()],
        });
    }
    // x = (s, k1, delta, k2): the parameters the options leave free.
    let k2_0 = start.distortion.k2;
    let unpack = |x: &[f64]| -> (f64, f64, f64, f64) {
        let delta = if opts.fit_offset { x[2] } else { 0.0 };
        let k2 = if opts.fit_k2 { x[3] } else { k2_0 };
        (x[0], x[1], delta, k2)
    };
    let cost = |x: &[f64], samples: &[Sample]| -> f64 {
        let (s, k1, delta, k2) = unpack(x);
        if !(s > 0.05 && s < 20.0) {
            return f64::INFINITY;
        }
        let cam = camera_of(start, s, k1, k2);
        if !lens_covers_image(&cam) {
            return f64::INFINITY;
        }
        let mut total = 0.0;
        let mut planes = Vec::with_capacity(samples.len());
        for smp in samples {
            let Some(pts) = points(&cam, delta, smp, false) else { return f64::INFINITY };
            let Some((plane, ms)) = plane_ms(&pts) else { return f64::INFINITY };
            total += ms;
            planes.push(plane);
        }
        for &(a, b) in &opts.perpendicular {
            let c = planes[a].normal.dot(planes[b].normal);
            total += (opts.perpendicular_weight_m * c).powi(2);
        }
        total
    };
    // The figures at the start (robust planes, offset 0).
    let (start_rms_m, start_planes) = {
        let mut rms = Vec::new();
        let mut planes = Vec::new();
        for smp in &samples {
            let pts = points(start, 0.0, smp, true).ok_or(PlaneLensError::NoSolution)?;
            let (plane, r) = robust_plane(&pts, opts.trim_sigmas).ok_or(PlaneLensError::NoSolution)?;
            rms.push(r);
            planes.push(plane);
        }
        (rms, planes)
    };
    let start_pair_angles_deg = opts.perpendicular.iter().map(|&(a, b)| angle_deg(&start_planes[a], &start_planes[b])).collect();

    let mut x = [1.0, start.distortion.k1, 0.0, k2_0];
    let mut evaluations = 0;
    let mut converged = false;
    for _ in 0..opts.rounds.max(1) {
        let (best, ev, conv) = match (opts.fit_offset, opts.fit_k2) {
            (true, true) => {
                let r = nelder_mead(|p: &[f64; 4]| cost(p, &samples), x, [0.05, 0.05, 0.02, 0.02], 1e-7, 1e-14, opts.max_iterations);
                (r.x, r.evaluations, r.converged)
            }
            (true, false) => {
                let r =
                    nelder_mead(|p: &[f64; 3]| cost(p, &samples), [x[0], x[1], x[2]], [0.05, 0.05, 0.02], 1e-7, 1e-14, opts.max_iterations);
                ([r.x[0], r.x[1], r.x[2], x[3]], r.evaluations, r.converged)
            }
            (false, true) => {
                let r = nelder_mead(
                    |p: &[f64; 3]| cost(&[p[0], p[1], 0.0, p[2]], &samples),
                    [x[0], x[1], x[3]],
                    [0.05, 0.05, 0.02],
                    1e-7,
                    1e-14,
                    opts.max_iterations,
                );
                ([r.x[0], r.x[1], 0.0, r.x[2]], r.evaluations, r.converged)
            }
            (false, false) => {
                let r = nelder_mead(
                    |p: &[f64; 2]| cost(&[p[0], p[1], 0.0, k2_0], &samples),
                    [x[0], x[1]],
                    [0.05, 0.05],
                    1e-7,
                    1e-14,
                    opts.max_iterations,
                );
                ([r.x[0], r.x[1], 0.0, k2_0], r.evaluations, r.converged)
            }
        };
        evaluations += ev;
        converged = conv;
        x = best;
        if !cost(&x, &samples).is_finite() {
            return Err(PlaneLensError::NoSolution);
        }
        // Re-segment each region about its plane at the new parameters.
        let (s, k1, delta, k2) = unpack(&x);
        let cam = camera_of(start, s, k1, k2);
        let mut changed = false;
        for smp in samples.iter_mut() {
            let all = points(&cam, delta, smp, true).ok_or(PlaneLensError::NoSolution)?;
            let inl: Vec<(DVec3, DVec3)> = all.iter().zip(&smp.keep).filter(|(_, k)| **k).map(|(p, _)| *p).collect();
            let (plane, _) = plane_ms(&inl).ok_or(PlaneLensError::NoSolution)?;
            let band = opts.trim_sigmas * robust_sigma(&inl, &plane);
            for (p, k) in all.iter().zip(smp.keep.iter_mut()) {
                let now = range_residual(&plane, *p).abs() <= band;
                changed |= now != *k;
                *k = now;
            }
            if smp.keep.iter().filter(|k| **k).count() < MIN_POINTS {
                return Err(PlaneLensError::NoSolution);
            }
        }
        if !changed {
            break;
        }
    }
    let (s, k1, delta, k2) = unpack(&x);
    let camera = camera_of(start, s, k1, k2);
    if camera.validate().is_err() {
        return Err(PlaneLensError::NoSolution);
    }
    let mut out = Vec::with_capacity(samples.len());
    for smp in &samples {
        let pts = points(&camera, delta, smp, false).ok_or(PlaneLensError::NoSolution)?;
        let (plane, ms) = plane_ms(&pts).ok_or(PlaneLensError::NoSolution)?;
        out.push(RegionFit { plane, rms_m: ms.sqrt(), points: smp.uv.len(), inliers: pts.len() });
    }
    let pair_angles_deg = opts.perpendicular.iter().map(|&(a, b)| angle_deg(&out[a].plane, &out[b].plane)).collect();
    Ok(PlaneLensFit {
        camera,
        range_offset_m: delta,
        regions: out,
        pair_angles_deg,
        start_rms_m,
        start_pair_angles_deg,
        evaluations,
        converged,
    })
}

/// 1.4826 x the median absolute range residual of `pts` to `plane`.
fn robust_sigma(pts: &[(DVec3, DVec3)], plane: &Plane) -> f64 {
    let mut d: Vec<f64> = pts.iter().map(|q| range_residual(plane, *q).abs()).collect();
    d.sort_by(f64::total_cmp);
    1.4826 * d.get(d.len() / 2).copied().unwrap_or(0.0)
}

/// A plane refitted twice on the points within `trim` robust sigmas, and
/// the RMS range residual of those inliers.
fn robust_plane(pts: &[(DVec3, DVec3)], trim: f64) -> Option<(Plane, f64)> {
    let (mut plane, mut ms) = plane_ms(pts)?;
    for _ in 0..2 {
        let band = trim * robust_sigma(pts, &plane);
        let inl: Vec<(DVec3, DVec3)> = pts.iter().copied().filter(|q| range_residual(&plane, *q).abs() <= band).collect();
        if inl.len() < MIN_POINTS {
            break;
        }
        (plane, ms) = plane_ms(&inl)?;
    }
    Some((plane, ms.sqrt()))
}
