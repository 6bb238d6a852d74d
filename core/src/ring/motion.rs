//! Camera motion between two texture panoramas (the laser-ring paper
//! section 4): corresponding points, their rays, the essential matrix by
//! the eight-point method inside RANSAC, rotation and translation from it,
//! and the translation's length from the wall the laser measured.
//!
//! * **Corresponding points** (section 4.1). The paper matches SURF
//!   features. Here corners come from imageproc's FAST-9 detector on the
//!   panorama scaled to 8 bits, and each corner's patch is found again in
//!   the second panorama by normalised cross-correlation (imageproc's
//!   template matching) within a search window: the motion between two
//!   frames of a pipe robot is a few tens of pixels and no scale change
//!   worth a scale-invariant descriptor. RANSAC removes the false matches,
//!   as in the paper.
//! * **Essential matrix** (eqs. 14-19). Points are related by
//!   `X2 = R X1 + t` (frame-1 coordinates to frame-2 coordinates; the
//!   paper's `R`, `t` relating `O_m1` and `O_m2`), so unit rays satisfy
//!   `p2^T E p1 = 0` with `E = [t]x R`, the paper's eq. 15 with its `E = RS`
//!   written for this direction of the transform. Each pair gives one row
//!   `u` (its eq. 18); `e` is the eigenvector of the smallest eigenvalue of
//!   `U^T U` (its eq. 19), projected onto the essential manifold (two equal
//!   singular values, one zero).
//! * **R and t from E**: the four candidates of the SVD, the one that puts
//!   the most inlier points in front of both viewpoints.
//! * **Scale**: E fixes `t` only up to its length. With the laser's
//!   cross-section of frame 1 (the wall around the sensor, taken as a prism
//!   along the axis, true in a straight run) each inlier ray of frame 1
//!   meets the wall at a point `X1`; the length `s` along `t/|t|` that
//!   brings `R X1 + s t/|t|` onto the matching ray of frame 2 is solved per
//!   point, and the median kept.
//!
//! | parameter | default | unit | source |
//! |---|---|---|---|
//! | `fast_threshold` | 20 | grey levels of 255 | assumed (imageproc's FAST-9) |
//! | `max_corners` | 600 | | assumed |
//! | `patch_radius_px` | 6 | px | assumed |
//! | `search_radius_px` | 40 | px | assumed: a 60 mm step of the paper's 300 mm/s at 5 frames/s moves wall points by up to ~30 px |
//! | `min_correlation` | 0.9 | | assumed |
//! | `ransac_iterations` | 400 | | assumed |
//! | `inlier_sine` | 2e-3 | | assumed: about 0.5 px of the asodvs camera near the horizon |

use super::camera::OmniCamera;
use super::error::RingError;
use glam::{DMat3, DQuat, DVec3};
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

/// Settings of the motion estimate (module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotionConfig {
    pub fast_threshold: u8,
    pub max_corners: usize,
    pub patch_radius_px: u32,
    pub search_radius_px: u32,
    pub min_correlation: f32,
    pub ransac_iterations: usize,
    pub inlier_sine: f64,
    /// Seed of RANSAC's samples.
    pub seed: u64,
}

impl Default for MotionConfig {
    fn default() -> Self {
        MotionConfig {
            fast_threshold: 20,
            max_corners: 600,
            patch_radius_px: 6,
            search_radius_px: 40,
            min_correlation: 0.9,
            ransac_iterations: 400,
            inlier_sine: 2e-3,
            seed: 0,
        }
    }
}

/// A pair of corresponding pixels (frame 1, frame 2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Match {
    pub p1: [f64; 2],
    pub p2: [f64; 2],
    pub correlation: f32,
}

/// The motion between two frames.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Motion {
    /// `X2 = rotation * X1 + translation` (frame 1 to frame 2).
    pub rotation: DQuat,
    /// Unit direction of `translation` (E fixes no length).
    pub direction: DVec3,
    /// The translation with its length from the wall, where one was given.
    pub translation: Option<DVec3>,
    pub matches: usize,
    pub inliers: usize,
}

impl Motion {
    /// Where the sensor of frame 2 stands in frame 1 (the robot's own
    /// motion: forward travel is +z), with `length` for the translation's
    /// length when none was measured.
    pub fn sensor_displacement(&self, length: Option<f64>) -> Option<DVec3> {
        let t = self.translation.or_else(|| length.map(|l| self.direction * l))?;
        Some(-(self.rotation.inverse() * t))
    }

    /// The rotation of the sensor from frame 1 to frame 2 as angles about
    /// its x, y and z axes (radians; z is the roll about the robot's axis),
    /// as the paper's Table 2 reports them.
    pub fn sensor_rotation_xyz(&self) -> [f64; 3] {
        let (x, y, z) = self.rotation.inverse().to_euler(glam::EulerRot::XYZ);
        [x, y, z]
    }
}

/// The essential matrix of at least eight ray pairs (eqs. 18-19), projected
/// onto the essential manifold; `None` for fewer pairs or a degenerate set.
pub fn essential_eight_point(r1: &[DVec3], r2: &[DVec3]) -> Option<DMat3> {
    if r1.len() < 8 || r1.len() != r2.len() {
        return None;
    }
    let mut m = nalgebra::SMatrix::<f64, 9, 9>::zeros();
    for (a, b) in r1.iter().zip(r2) {
        // Row u of eq. 18 for p2^T E p1 = sum_ij b_i E_ij a_j.
        let u = nalgebra::SVector::<f64, 9>::from_iterator((0..9).map(|k| b[k / 3] * a[k % 3]));
        m += u * u.transpose();
    }
    let eig = m.symmetric_eigen();
    let (k, _) = eig.eigenvalues.iter().enumerate().min_by(|x, y| x.1.total_cmp(y.1))?;
    let e = eig.eigenvectors.column(k);
    let em = nalgebra::Matrix3::from_row_slice(e.as_slice());
    let svd = em.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let e = u * nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, 1.0, 0.0)) * vt;
    e.iter().all(|v| v.is_finite()).then(|| to_glam(&e))
}

fn to_glam(m: &nalgebra::Matrix3<f64>) -> DMat3 {
    DMat3::from_cols(
        DVec3::new(m[(0, 0)], m[(1, 0)], m[(2, 0)]),
        DVec3::new(m[(0, 1)], m[(1, 1)], m[(2, 1)]),
        DVec3::new(m[(0, 2)], m[(1, 2)], m[(2, 2)]),
    )
}

fn to_na(m: &DMat3) -> nalgebra::Matrix3<f64> {
    nalgebra::Matrix3::from_fn(|r, c| m.col(c)[r])
}

/// The epipolar error of a pair: the sine of the angle between each ray and
/// the epipolar plane of the other, the larger of the two.
pub fn epipolar_sine(e: &DMat3, a: DVec3, b: DVec3) -> f64 {
    let n2 = *e * a;
    let n1 = e.transpose() * b;
    let s2 = if n2.length() > 0.0 { (b.dot(n2) / n2.length()).abs() } else { 1.0 };
    let s1 = if n1.length() > 0.0 { (a.dot(n1) / n1.length()).abs() } else { 1.0 };
    s1.max(s2) / (a.length() * b.length())
}

/// Depths `(l1, l2)` with `l2 b ~ R (l1 a) + t` (least squares).
fn triangulate(r: &DMat3, t: DVec3, a: DVec3, b: DVec3) -> (f64, f64) {
    // Minimise |l1 (R a) - l2 b + t|^2: the normal equations
    // l1 aa - l2 ab = at and l1 ab - l2 bb = bt.
    let ra = *r * a;
    let (aa, ab, bb) = (ra.dot(ra), ra.dot(b), b.dot(b));
    let (at, bt) = (-ra.dot(t), -b.dot(t));
    let det = aa * bb - ab * ab;
    if det.abs() < 1e-15 {
        return (f64::NAN, f64::NAN);
    }
    let l1 = (at * bb - ab * bt) / det;
    let l2 = (ab * at - aa * bt) / det;
    (l1, l2)
}

/// The rotation and unit translation of `e` that puts most of the pairs in
/// front of both viewpoints.
pub fn decompose(e: &DMat3, r1: &[DVec3], r2: &[DVec3]) -> Option<(DMat3, DVec3)> {
    let svd = to_na(e).svd(true, true);
    let (mut u, mut vt) = (svd.u?, svd.v_t?);
    if u.determinant() < 0.0 {
        u = -u;
    }
    if vt.determinant() < 0.0 {
        vt = -vt;
    }
    let w = nalgebra::Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
    let t = u.column(2);
    let t = DVec3::new(t[0], t[1], t[2]);
    let mut best: Option<(usize, DMat3, DVec3)> = None;
    for rot in [u * w * vt, u * w.transpose() * vt] {
        let r = to_glam(&rot);
        for tt in [t, -t] {
            let front = r1
                .iter()
                .zip(r2)
                .filter(|(a, b)| {
                    let (l1, l2) = triangulate(&r, tt, **a, **b);
                    l1 > 0.0 && l2 > 0.0
                })
                .count();
            if best.as_ref().is_none_or(|b| front > b.0) {
                best = Some((front, r, tt));
            }
        }
    }
    best.map(|(_, r, t)| (r, t))
}

/// Rotation, unit translation and inlier mask of ray pairs by RANSAC over
/// eight-point samples, refitted on the inliers.
pub fn estimate_from_rays(r1: &[DVec3], r2: &[DVec3], cfg: &MotionConfig) -> Result<(DMat3, DVec3, Vec<bool>), RingError> {
    let n = r1.len();
    if n < 8 || r2.len() != n {
        return Err(RingError::Motion(format!("{n} corresponding rays; the eight-point method needs at least 8")));
    }
    let mut rng = rand_pcg::Pcg64::seed_from_u64(cfg.seed);
    let mut best: Option<(usize, DMat3)> = None;
    let mut sample = Vec::with_capacity(8);
    for _ in 0..cfg.ransac_iterations.max(1) {
        sample.clear();
        while sample.len() < 8 {
            let k = rng.random_range(0..n);
            if !sample.contains(&k) {
                sample.push(k);
            }
        }
        let a: Vec<DVec3> = sample.iter().map(|&k| r1[k]).collect();
        let b: Vec<DVec3> = sample.iter().map(|&k| r2[k]).collect();
        let Some(e) = essential_eight_point(&a, &b) else { continue };
        let count = (0..n).filter(|&k| epipolar_sine(&e, r1[k], r2[k]) < cfg.inlier_sine).count();
        if best.as_ref().is_none_or(|b| count > b.0) {
            best = Some((count, e));
        }
    }
    let Some((_, e)) = best else { return Err(RingError::Motion("no sample of eight pairs gave an essential matrix".into())) };
    let inliers: Vec<bool> = (0..n).map(|k| epipolar_sine(&e, r1[k], r2[k]) < cfg.inlier_sine).collect();
    let a: Vec<DVec3> = (0..n).filter(|&k| inliers[k]).map(|k| r1[k]).collect();
    let b: Vec<DVec3> = (0..n).filter(|&k| inliers[k]).map(|k| r2[k]).collect();
    let e = essential_eight_point(&a, &b).unwrap_or(e);
    let inliers: Vec<bool> = (0..n).map(|k| epipolar_sine(&e, r1[k], r2[k]) < cfg.inlier_sine).collect();
    let a: Vec<DVec3> = (0..n).filter(|&k| inliers[k]).map(|k| r1[k]).collect();
    let b: Vec<DVec3> = (0..n).filter(|&k| inliers[k]).map(|k| r2[k]).collect();
    if a.len() < 8 {
        return Err(RingError::Motion(format!("only {} of {n} pairs agree on one motion", a.len())));
    }
    let (r, t) = decompose(&e, &a, &b).ok_or_else(|| RingError::Motion("the essential matrix has no decomposition".into()))?;
    Ok((r, t, inliers))
}

/// The wall's distance from the axis at azimuth `phi = atan2(y, x)` of the
/// sensor frame, interpolated on a cross-section (points in any order).
fn wall_radius(section: &[[f64; 2]], phi: f64) -> Option<f64> {
    let mut pts: Vec<(f64, f64)> = section.iter().map(|p| (p[1].atan2(p[0]), p[0].hypot(p[1]))).collect();
    if pts.len() < 3 {
        return None;
    }
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let i = pts.partition_point(|p| p.0 < phi);
    let (lo, hi) = if i == 0 || i == pts.len() {
        let lo = pts[pts.len() - 1];
        let hi = pts[0];
        ((lo.0 - std::f64::consts::TAU, lo.1), hi)
    } else {
        (pts[i - 1], pts[i])
    };
    let phi = if phi < lo.0 { phi + std::f64::consts::TAU } else { phi };
    let span = hi.0 - lo.0;
    let f = if span > 0.0 { ((phi - lo.0) / span).clamp(0.0, 1.0) } else { 0.0 };
    Some(lo.1 + f * (hi.1 - lo.1))
}

/// The translation's length from the wall (module docs): median over the
/// inlier pairs; `None` where no pair gives one.
pub fn scale_from_wall(r: &DMat3, direction: DVec3, r1: &[DVec3], r2: &[DVec3], section: &[[f64; 2]]) -> Option<f64> {
    let mut s: Vec<f64> = Vec::new();
    for (a, b) in r1.iter().zip(r2) {
        let rad = a.x.hypot(a.y);
        if rad < 1e-9 {
            continue;
        }
        let Some(w) = wall_radius(section, a.y.atan2(a.x)) else { continue };
        let x1 = *a * (w / rad);
        let rx = *r * x1;
        let tb = direction.cross(*b);
        let den = tb.length_squared();
        if den < 1e-12 {
            continue;
        }
        let v = -rx.cross(*b).dot(tb) / den;
        if v.is_finite() {
            s.push(v);
        }
    }
    if s.is_empty() {
        return None;
    }
    s.sort_by(f64::total_cmp);
    Some(s[s.len() / 2])
}

/// An 8-bit copy of a panorama, scaled from its 1st to its 99th
/// percentile of finite values (FAST and the correlation need grey levels).
fn to_gray(img: &[f32], width: usize, height: usize) -> imageproc::image::GrayImage {
    let mut v: Vec<f32> = img.iter().copied().filter(|x| x.is_finite()).collect();
    v.sort_by(f32::total_cmp);
    let (lo, hi) = if v.is_empty() { (0.0, 1.0) } else { (v[v.len() / 100], v[(v.len() * 99) / 100]) };
    let span = if hi > lo { hi - lo } else { 1.0 };
    imageproc::image::GrayImage::from_fn(width as u32, height as u32, |x, y| {
        let p = img[y as usize * width + x as usize];
        let g = if p.is_finite() { ((p - lo) / span * 255.0).clamp(0.0, 255.0) } else { 0.0 };
        imageproc::image::Luma([g as u8])
    })
}

/// Corresponding points of two texture panoramas (module docs): FAST-9
/// corners of the first inside the camera's annulus, each found again in
/// the second by normalised cross-correlation within the search window.
pub fn match_panoramas(tex1: &[f32], tex2: &[f32], cam: &OmniCamera, cfg: &MotionConfig) -> Result<Vec<Match>, RingError> {
    let (w, h) = (cam.width, cam.height);
    if tex1.len() != w * h || tex2.len() != w * h {
        return Err(RingError::Motion(format!("panoramas of {} and {} pixels for a {w} x {h} camera", tex1.len(), tex2.len())));
    }
    let (g1, g2) = (to_gray(tex1, w, h), to_gray(tex2, w, h));
    let pr = cfg.patch_radius_px;
    let sr = cfg.search_radius_px;
    let margin = pr + sr;
    let mut corners: Vec<imageproc::corners::Corner> = imageproc::corners::corners_fast9(&g1, cfg.fast_threshold)
        .into_iter()
        .filter(|c| {
            c.x >= margin && c.y >= margin && c.x + margin < w as u32 && c.y + margin < h as u32 && {
                let rho = cam.pixel_rho(c.x as f64, c.y as f64);
                cam.in_annulus(rho - (margin as f64)) && cam.in_annulus(rho + (margin as f64))
            }
        })
        .collect();
    // Strongest first, then a minimum spacing so matches spread over the
    // panorama; ties broken by position so the order is reproducible.
    corners.sort_by(|a, b| b.score.total_cmp(&a.score).then(a.y.cmp(&b.y)).then(a.x.cmp(&b.x)));
    let mut kept: Vec<imageproc::corners::Corner> = Vec::new();
    let spacing = (2 * pr) as i64;
    for c in corners {
        if kept.len() >= cfg.max_corners {
            break;
        }
        if kept.iter().all(|k| (k.x as i64 - c.x as i64).abs() > spacing || (k.y as i64 - c.y as i64).abs() > spacing) {
            kept.push(c);
        }
    }
    let mut out = Vec::new();
    for c in kept {
        let tpl = imageproc::image::imageops::crop_imm(&g1, c.x - pr, c.y - pr, 2 * pr + 1, 2 * pr + 1).to_image();
        let win = imageproc::image::imageops::crop_imm(&g2, c.x - margin, c.y - margin, 2 * margin + 1, 2 * margin + 1).to_image();
        let score = imageproc::template_matching::match_template(
            &win,
            &tpl,
            imageproc::template_matching::MatchTemplateMethod::CrossCorrelationNormalized,
        );
        let ext = imageproc::template_matching::find_extremes(&score);
        if !ext.max_value.is_finite() || ext.max_value < cfg.min_correlation {
            continue;
        }
        let (mx, my) = ext.max_value_location;
        // Sub-pixel: a parabola through the peak and its neighbours.
        let at = |x: u32, y: u32| score.get_pixel(x, y).0[0] as f64;
        let sub = |m: f64, l: f64, r: f64| {
            let d = l - 2.0 * m + r;
            if d < 0.0 { (0.5 * (l - r) / d).clamp(-0.5, 0.5) } else { 0.0 }
        };
        let (sw, sh) = score.dimensions();
        let dx = if mx > 0 && mx + 1 < sw { sub(at(mx, my), at(mx - 1, my), at(mx + 1, my)) } else { 0.0 };
        let dy = if my > 0 && my + 1 < sh { sub(at(mx, my), at(mx, my - 1), at(mx, my + 1)) } else { 0.0 };
        let u2 = (c.x - margin) as f64 + mx as f64 + pr as f64 + dx;
        let v2 = (c.y - margin) as f64 + my as f64 + pr as f64 + dy;
        // Pixel (i, j) is centred at (u, v) = (i, j), as the camera model has it.
        out.push(Match { p1: [c.x as f64, c.y as f64], p2: [u2, v2], correlation: ext.max_value });
    }
    Ok(out)
}

/// The motion between two texture panoramas, with the translation's
/// length from `section` (frame 1's cross-section from the laser) where
/// given.
pub fn estimate(
    tex1: &[f32],
    tex2: &[f32],
    cam: &OmniCamera,
    section: Option<&[[f64; 2]]>,
    cfg: &MotionConfig,
) -> Result<Motion, RingError> {
    let matches = match_panoramas(tex1, tex2, cam, cfg)?;
    let mut r1 = Vec::new();
    let mut r2 = Vec::new();
    for m in &matches {
        if let (Some(a), Some(b)) = (cam.pixel_to_ray(m.p1[0], m.p1[1]), cam.pixel_to_ray(m.p2[0], m.p2[1])) {
            r1.push(a);
            r2.push(b);
        }
    }
    let (r, t, inliers) = estimate_from_rays(&r1, &r2, cfg)?;
    let a: Vec<DVec3> = r1.iter().zip(&inliers).filter(|x| *x.1).map(|x| *x.0).collect();
    let b: Vec<DVec3> = r2.iter().zip(&inliers).filter(|x| *x.1).map(|x| *x.0).collect();
    let translation = section.and_then(|s| scale_from_wall(&r, t, &a, &b, s)).map(|l| t * l);
    Ok(Motion {
        rotation: DQuat::from_mat3(&r),
        direction: t,
        translation,
        matches: matches.len(),
        inliers: inliers.iter().filter(|x| **x).count(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_distr::{Distribution, Normal};

    /// Points on a pipe wall of radius 0.2 m seen from two poses.
    fn scene(seed: u64, rot: DMat3, t: DVec3, noise: f64, outliers: f64) -> (Vec<DVec3>, Vec<DVec3>) {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let nd = Normal::new(0.0, noise).unwrap();
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for _ in 0..200 {
            let phi = rng.random_range(0.0..std::f64::consts::TAU);
            let z = rng.random_range(-0.3..0.6);
            let x1 = DVec3::new(0.2 * phi.cos(), 0.2 * phi.sin(), z);
            let x2 = rot * x1 + t;
            let jitter = |v: DVec3, rng: &mut rand_pcg::Pcg64| {
                (v.normalize() + DVec3::new(nd.sample(rng), nd.sample(rng), nd.sample(rng))).normalize()
            };
            a.push(jitter(x1, &mut rng));
            if rng.random_bool(outliers) {
                b.push(DVec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)).normalize());
            } else {
                b.push(jitter(x2, &mut rng));
            }
        }
        (a, b)
    }

    #[test]
    fn eight_point_recovers_an_exact_motion() {
        let rot = DMat3::from_rotation_z(3f64.to_radians());
        let t = DVec3::new(0.001, -0.002, -0.010);
        let (a, b) = scene(1, rot, t, 0.0, 0.0);
        let e = essential_eight_point(&a, &b).unwrap();
        for (x, y) in a.iter().zip(&b) {
            // Exact rays: the constraint holds to rounding.
            assert!(epipolar_sine(&e, *x, *y) < 1e-9);
        }
        let (r, d) = decompose(&e, &a, &b).unwrap();
        assert!((r - rot).abs().to_cols_array().iter().all(|v| *v < 1e-9));
        assert!((d - t.normalize()).length() < 1e-9);
    }

    #[test]
    fn ransac_recovers_the_motion_through_noise_and_outliers() {
        for seed in 0..10 {
            let roll = (1.0 + seed as f64 * 0.3).to_radians();
            let rot = DMat3::from_rotation_z(roll);
            let t = DVec3::new(0.0, 0.0, -0.01 - 0.005 * seed as f64);
            // 0.3 mrad of ray noise (a fraction of a pixel), 30 % outliers.
            let (a, b) = scene(100 + seed, rot, t, 3e-4, 0.3);
            let cfg = MotionConfig { seed, ..MotionConfig::default() };
            let (r, d, inl) = estimate_from_rays(&a, &b, &cfg).unwrap();
            let angle = 2.0 * DQuat::from_mat3(&(r * rot.transpose())).w.abs().min(1.0).acos();
            // Tolerances: 0.3 mrad noise over ~140 inliers on a 0.2 m wall
            // determines the rotation to ~0.05 deg and the direction of a
            // 1-5 cm baseline to a few degrees.
            assert!(angle.to_degrees() < 0.1, "seed {seed}: rotation off by {} deg", angle.to_degrees());
            assert!(d.angle_between(t.normalize()).to_degrees() < 5.0, "seed {seed}: direction {d}");
            let l = scale_from_wall(&r, d, &a, &b, &circle(0.2)).unwrap();
            let l_true = t.length();
            // The median over inliers; outliers (30 %) do not reach it.
            assert!((l - l_true).abs() < 0.1 * l_true, "seed {seed}: length {l} against {l_true}");
            assert!(inl.iter().filter(|x| **x).count() >= 120, "seed {seed}");
        }
    }

    fn circle(r: f64) -> Vec<[f64; 2]> {
        (0..720).map(|k| (k as f64).to_radians() * 0.5).map(|a| [r * a.cos(), r * a.sin()]).collect()
    }

    #[test]
    fn too_few_pairs_is_an_error() {
        let (a, b) = scene(3, DMat3::IDENTITY, DVec3::Z * 0.01, 0.0, 0.0);
        let e = estimate_from_rays(&a[..5], &b[..5], &MotionConfig::default()).unwrap_err();
        assert_eq!(e.to_string(), "motion estimate: 5 corresponding rays; the eight-point method needs at least 8");
    }

    #[test]
    fn the_sensor_moves_forward_when_the_wall_comes_closer() {
        // Frame 2 one centimetre further along +z: points have z smaller
        // by 0.01 in frame 2, so X2 = X1 - 0.01 z and the sensor's
        // displacement in frame 1 is +0.01 z.
        let m = Motion { rotation: DQuat::IDENTITY, direction: -DVec3::Z, translation: Some(-DVec3::Z * 0.01), matches: 0, inliers: 0 };
        let d = m.sensor_displacement(None).unwrap();
        assert!((d - DVec3::Z * 0.01).length() < 1e-15);
    }
}
