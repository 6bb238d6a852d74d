//! `intrinsics`: the lens's intrinsics and distortion (`optics.focal_length_m`,
//! `optics.cx`, `optics.cy`, `optics.distortion.*`), fitted to the
//! per-pixel rays a recording carries. A calibrated camera that exports its
//! point cloud (the SR4000's `x, y, z` blocks) says where each pixel looks;
//! a wrong lens model shows as a reprojection error that grows with the
//! image radius.
//!
//! This is not a [`super::Cause`]: it explains no range or amplitude
//! residual of a twin, but the reprojection error of the recording's own
//! points (quantity `reprojection_px`).
//!
//! | step | what |
//! |---|---|
//! | rays | per pixel, the mean of the frames' points with `z > MIN_DEPTH_M`, weight `n z^2` (the export rounds coordinates to a fixed step: [`PixelRays::from_frames`]), training and held-out frames apart |
//! | origin | the export's coordinates need not start at the optical centre (the SR4000's start 11 mm in front of it): `tx, ty, tz` are fitted with the lens, and are not part of the profile |
//! | fit | Levenberg-Marquardt from the pinhole per axis (`tofpipe_core::lens_fit`), pixels beyond 5 robust sigmas and 0.5 px rejected; the terms `fx fy cx cy k1 k2`, with `k3` and `p1 p2` where the data ask for them: each set of [`TERM_SETS`] is fitted, and a richer set replaces the one chosen so far when it lowers the criterion by more than 25 and the rms by [`MIN_TERM_GAIN`] or more |
//! | start | the starting profile's lens at the fitted origin ("before"). Fitted with the profile's lens held, the origin takes up the lens's error instead (195 mm on the SR4000, against 11 mm) |
//! | criterion | on the training rays, over the pixels every tried fit kept: weighted SSR of the start and of the fit, `n` = 2 per pixel (the column and the row error), `k` every term fitted, the origin's three included |
//! | halves | the same fit on the even and on the odd pixel rows of the training rays (frames of a still camera all carry the same rays, so time-ordered halves would agree trivially); consistent when the two halves' models put the rays within half the change (rms over every pixel) of each other |
//! | held out | rms reprojection error (px, unweighted) over the held-out rays, before and after, leaving out pixels beyond the fit's rejection limit under the fitted lens |

use super::Quantity;
use crate::diagnose::rank::{MARGIN, MAX_HALF_DISAGREEMENT, MIN_EXPLAINED};
use crate::diagnose::{Candidate, HeldOut, NamedCause};
use crate::error::{EvalError, Result};
use std::collections::BTreeMap;
use tofpipe_core::camera::CameraModel;
use tofpipe_core::frame::Frame;
use tofpipe_core::lens_fit::{self, Lens, LensFit, LensFitOptions, LensTerms, PixelRays};
use tofpipe_core::mesa::{X, Y, Z};
use tofpipe_sim::profile::CameraProfile;

/// The cause's name in `diagnosis.json`.
pub const NAME: &str = "intrinsics";
/// The label of its quantity: reprojection error in pixels.
pub const QUANTITY_LABEL: &str = "reprojection_px";
/// The main parameter: what a wrong lens model gets wrong most (the
/// barrel distortion of a ToF camera's short lens).
pub const MAIN: &str = "k1";
/// A pixel without a point reads about 0 in the SR4000's export (its
/// smallest real depth is 0.1 m and more, the room's closest 0.8 m):
/// points nearer than this are none.
pub const MIN_DEPTH_M: f64 = 0.02;
/// Radius bands of the figures (equal widths from the image centre to the
/// corner).
pub const RADIUS_BANDS: usize = 4;
/// The focal lengths may differ by this fraction before `apply_to_profile`
/// notes that the profile (one focal length, square pixels) cannot carry
/// the difference (assumed: 0.1 % is 0.1 px at the SR4000's image edge).
pub const ASPECT_TOLERANCE: f64 = 1e-3;
/// The term sets tried, beyond `fx fy cx cy k1 k2` and the origin; the one
/// with the lowest criterion is fitted.
pub const TERM_SETS: [LensTerms; 4] = [
    LensTerms { k3: false, tangential: false, origin: true },
    LensTerms { k3: true, tangential: false, origin: true },
    LensTerms { k3: false, tangential: true, origin: true },
    LensTerms { k3: true, tangential: true, origin: true },
];
/// The least share by which a richer term set must lower the rms
/// reprojection error to be chosen (assumed: the export's rounding is not
/// Gaussian, and over 50 000 residuals the criterion alone takes terms that
/// move the rays by 1e-4 px).
pub const MIN_TERM_GAIN: f64 = 0.05;
/// The verdict where the frames carry no rays.
pub const NO_RAYS: &str = "not fitted: the frames carry no per-pixel rays (x, y, z channels)";

/// The rms reprojection error in one band of image radius.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RadiusBand {
    /// Distance from the image centre `((W - 1) / 2, (H - 1) / 2)`, px.
    pub from_px: f64,
    pub to_px: f64,
    pub pixels: usize,
    pub rms_before_px: f64,
    pub rms_after_px: f64,
}

/// The intrinsics fitted to a recording's rays, and how they do.
#[derive(Debug, Clone)]
pub struct Assessment {
    /// The fit on the training rays.
    pub fit: LensFit,
    /// The starting profile's lens, at the fitted origin.
    pub start: Lens,
    /// Every term set tried, with its criterion against the start.
    pub tried: Vec<(LensTerms, f64)>,
    /// Training rays: pixels of the criterion, rms before and after (px).
    pub train_pixels: usize,
    pub train_rms_before_px: f64,
    pub train_rms_after_px: f64,
    pub train_bands: Vec<RadiusBand>,
    /// Held-out rays (NaN and empty without held-out frames).
    pub held_pixels: usize,
    pub held_rms_before_px: f64,
    pub held_rms_after_px: f64,
    pub held_bands: Vec<RadiusBand>,
    pub explained_fraction: f64,
    pub criterion_delta: f64,
    /// Fitted terms (the origin's included), and residuals (2 per pixel).
    pub k: usize,
    pub n: usize,
    /// The models fitted on the even and the odd pixel rows.
    pub halves: [CameraModel; 2],
    /// rms distance between where the halves' models put the rays, and
    /// between the start's and the fit's (px, every pixel).
    pub halves_disagreement_px: f64,
    pub change_px: f64,
    /// Why it is not named; `None`: named.
    pub verdict: Option<String>,
    /// `--set` assignments that put the fitted lens into the profile.
    pub profile_sets: Vec<String>,
    pub notes: Vec<String>,
}

impl Assessment {
    /// Whether the cause is named (criterion, share explained, halves).
    pub fn named(&self) -> bool {
        self.verdict.is_none()
    }

    /// Fitted parameters: the lens terms fitted, and the origin (m).
    pub fn parameters(&self) -> BTreeMap<String, f64> {
        let mut p = lens_parameters(&self.fit.lens.camera, self.fit.terms);
        let o = self.fit.lens.origin;
        p.insert("origin_x_m".into(), o.x);
        p.insert("origin_y_m".into(), o.y);
        p.insert("origin_z_m".into(), o.z);
        p
    }

    /// The entry of `diagnosis.json`'s `causes` (its `quantity` and
    /// `held_out.quantity` are `quantity`: the reprojection error, px).
    pub fn entry(&self, quantity: Quantity) -> NamedCause {
        NamedCause {
            cause: NAME.into(),
            key: Some("optics".into()),
            quantity,
            parameters: self.parameters(),
            main_parameter: MAIN.into(),
            start: lens_parameters(&self.start.camera, self.fit.terms),
            explained_fraction: self.explained_fraction,
            side_explained_fraction: None,
            criterion_delta: self.criterion_delta,
            k: self.k,
            n: self.n,
            held_out: HeldOut { quantity, rms_before: self.held_rms_before_px, rms_after: self.held_rms_after_px },
            notes: self.notes.clone(),
            profile_sets: self.profile_sets.clone(),
            pixel_map: None,
        }
    }

    /// The line of `diagnosis.json`'s `candidates`.
    pub fn candidate(&self, round: usize) -> Candidate {
        Candidate {
            round,
            cause: NAME.into(),
            explained_fraction: self.explained_fraction,
            criterion_delta: self.criterion_delta,
            verdict: self.verdict.clone().unwrap_or_else(|| "named".into()),
        }
    }
}

/// `fx fy cx cy k1 k2` and the other fitted terms of `cam`.
fn lens_parameters(cam: &CameraModel, terms: LensTerms) -> BTreeMap<String, f64> {
    let d = &cam.distortion;
    let mut p: BTreeMap<String, f64> = [("fx", cam.fx), ("fy", cam.fy), ("cx", cam.cx), ("cy", cam.cy), ("k1", d.k1), ("k2", d.k2)]
        .map(|(k, v)| (k.to_string(), v))
        .into();
    if terms.k3 {
        p.insert("k3".into(), d.k3);
    }
    if terms.tangential {
        p.insert("p1".into(), d.p1);
        p.insert("p2".into(), d.p2);
    }
    p
}

fn has_rays(frames: &[Frame]) -> bool {
    !frames.is_empty() && frames.iter().all(|f| f.get(X).is_some() && f.get(Y).is_some() && f.get(Z).is_some())
}

/// rms of the reprojection error per radius band, before and after.
fn bands(rays: &PixelRays, mask: &[bool], before: &Lens, after: &Lens) -> Vec<RadiusBand> {
    let (cx, cy) = ((rays.width as f64 - 1.0) / 2.0, (rays.height as f64 - 1.0) / 2.0);
    let r_max = cx.hypot(cy);
    let width = r_max / RADIUS_BANDS as f64;
    let mut acc = [(0usize, 0.0, 0.0); RADIUS_BANDS];
    for (i, _) in mask.iter().enumerate().filter(|(_, m)| **m) {
        let (Some(b), Some(a)) = (lens_fit::residual(before, rays, i), lens_fit::residual(after, rays, i)) else { continue };
        let r = ((i % rays.width) as f64 - cx).hypot((i / rays.width) as f64 - cy);
        let k = ((r / width) as usize).min(RADIUS_BANDS - 1);
        acc[k].0 += 1;
        acc[k].1 += b.0 * b.0 + b.1 * b.1;
        acc[k].2 += a.0 * a.0 + a.1 * a.1;
    }
    acc.iter()
        .enumerate()
        .map(|(k, &(n, sb, sa))| {
            let rms = |s: f64| if n > 0 { (s / n as f64).sqrt() } else { f64::NAN };
            RadiusBand {
                from_px: k as f64 * width,
                to_px: (k + 1) as f64 * width,
                pixels: n,
                rms_before_px: rms(sb),
                rms_after_px: rms(sa),
            }
        })
        .collect()
}

/// Pixels with a ray whose error under `lens`, normalised by the weight
/// as in the fit, is within `limit_px`.
fn within(lens: &Lens, rays: &PixelRays, limit_px: f64) -> Vec<bool> {
    let n = rays.points.len();
    let with: Vec<usize> = (0..n).filter(|&i| rays.has_ray(i)).collect();
    let mean_w = with.iter().map(|&i| rays.weights[i]).sum::<f64>() / with.len().max(1) as f64;
    let mut m = vec![false; n];
    for i in with {
        if let Some((a, b)) = lens_fit::residual(lens, rays, i) {
            m[i] = a.hypot(b) * (rays.weights[i] / mean_w).sqrt() <= limit_px;
        }
    }
    m
}

fn opts(terms: LensTerms) -> LensFitOptions {
    LensFitOptions { terms, ..LensFitOptions::default() }
}

/// The fit's rejection limit (px, normalised), as in `lens_fit`.
fn limit_px(fit: &LensFit) -> f64 {
    let o = LensFitOptions::default();
    (o.reject_sigmas * fit.sigma_px).max(o.reject_floor_px)
}

fn count(m: &[bool]) -> usize {
    m.iter().filter(|&&x| x).count()
}

/// Fits the intrinsics to the rays of the training frames and checks them
/// on the held-out frames (module docs). `start` is the starting profile;
/// its size must be the frames'. `Ok(None)` where the frames carry no
/// `x, y, z` channels ([`NO_RAYS`]).
pub fn assess(train: &[Frame], held: &[Frame], start: &CameraProfile) -> Result<Option<Assessment>> {
    if !has_rays(train) || !(held.is_empty() || has_rays(held)) {
        return Ok(None);
    }
    let refs: Vec<&Frame> = train.iter().collect();
    let rays = PixelRays::from_frames(&refs, MIN_DEPTH_M)?;
    let start_cam = start.camera();
    if (start_cam.width, start_cam.height) != (rays.width, rays.height) {
        return Err(EvalError::input(
            "intrinsics",
            format!(
                "the profile's frames are {} x {}, the recording's {} x {}",
                start_cam.width, start_cam.height, rays.width, rays.height
            ),
        ));
    }
    let pinhole = lens_fit::pinhole(&rays)?;
    let fits = TERM_SETS.iter().map(|&t| lens_fit::fit_lens(&rays, &pinhole, &opts(t))).collect::<std::result::Result<Vec<_>, _>>()?;
    // One set of pixels for every criterion: those every fit kept.
    let mask: Vec<bool> = (0..rays.points.len()).map(|i| fits.iter().all(|f| f.inliers[i])).collect();
    let pixels = count(&mask);
    let n = 2 * pixels;
    let ln_n = (n.max(1) as f64).ln();
    let ssr = |l: &Lens| lens_fit::weighted_ssr(l, &rays, &mask);
    let rms = |l: &Lens, r: &PixelRays, m: &[bool]| lens_fit::rms_px(l, r, Some(m)).unwrap_or(f64::NAN);
    // The terms: a richer set replaces the one chosen so far where it lowers
    // the criterion by more than the naming margin and the rms by at least
    // MIN_TERM_GAIN (module docs).
    let bic = |f: &LensFit| n as f64 * ssr(&f.lens).max(1e-300).ln() + f.terms.count() as f64 * ln_n;
    let mut best = 0;
    for j in 1..fits.len() {
        if bic(&fits[j]) < bic(&fits[best]) - MARGIN
            && rms(&fits[j].lens, &rays, &mask) <= (1.0 - MIN_TERM_GAIN) * rms(&fits[best].lens, &rays, &mask)
        {
            best = j;
        }
    }
    let fit = fits[best].clone();
    // The start: the profile's lens at the fitted origin.
    let start_lens = Lens { camera: start_cam.clone(), origin: fit.lens.origin };
    let ssr0 = ssr(&start_lens);
    let criterion = |f: &LensFit| {
        let ratio = (ssr(&f.lens) / ssr0).max(1e-300);
        (n as f64 * ratio.ln() + f.terms.count() as f64 * ln_n, ratio)
    };
    let tried: Vec<(LensTerms, f64)> = fits.iter().map(|f| (f.terms, criterion(f).0)).collect();
    let (criterion_delta, ratio) = criterion(&fit);
    let k = fit.terms.count();
    let explained_fraction = if ssr0 > 0.0 { 1.0 - ratio } else { 0.0 };
    let train_rms_before_px = rms(&start_lens, &rays, &mask);
    let train_rms_after_px = rms(&fit.lens, &rays, &mask);
    let train_bands = bands(&rays, &mask, &start_lens, &fit.lens);

    // Halves: even and odd pixel rows.
    let half = |parity: usize| lens_fit::fit_lens(&rays.subset(|_, row| row % 2 == parity), &pinhole, &opts(fit.terms));
    let (ha, hb) = (half(0)?, half(1)?);
    let halves_disagreement_px = lens_fit::projection_rms_px(&ha.lens.camera, &hb.lens.camera, 1);
    let change_px = lens_fit::projection_rms_px(&start_lens.camera, &fit.lens.camera, 1);

    // Held out.
    let (mut held_pixels, mut held_rms_before_px, mut held_rms_after_px, mut held_bands) = (0, f64::NAN, f64::NAN, Vec::new());
    if !held.is_empty() {
        let hrefs: Vec<&Frame> = held.iter().collect();
        let hrays = PixelRays::from_frames(&hrefs, MIN_DEPTH_M)?;
        if (hrays.width, hrays.height) != (rays.width, rays.height) {
            return Err(EvalError::from(tofpipe_core::CoreError::SizeMismatch {
                expected_w: rays.width,
                expected_h: rays.height,
                got_w: hrays.width,
                got_h: hrays.height,
            }));
        }
        let hmask = within(&fit.lens, &hrays, limit_px(&fit));
        held_pixels = count(&hmask);
        if held_pixels > 0 {
            held_rms_before_px = rms(&start_lens, &hrays, &hmask);
            held_rms_after_px = rms(&fit.lens, &hrays, &hmask);
            held_bands = bands(&hrays, &hmask, &start_lens, &fit.lens);
        }
    }

    let verdict = if criterion_delta >= -MARGIN {
        Some(format!("not named: criterion delta {criterion_delta:.1} is not below -{MARGIN}"))
    } else if explained_fraction < MIN_EXPLAINED {
        Some(format!("not named: explains {explained_fraction:.4} of the residual, less than {MIN_EXPLAINED}"))
    } else if halves_disagreement_px > MAX_HALF_DISAGREEMENT * change_px {
        Some(format!(
            "not named: inconsistent: the lenses fitted on the even and the odd pixel rows put the rays {halves_disagreement_px:.4} px apart (rms), more than {MAX_HALF_DISAGREEMENT} of the change {change_px:.4} px"
        ))
    } else {
        None
    };
    let c = &fit.lens.camera;
    let mut notes = vec![
        format!(
            "fitted to {} pixels' rays (x, y, z) of {} training frames ({} rejected); terms {} chosen (criterion lower by more than 25 and rms by 5 % or more than a smaller set) over {}",
            fit.used,
            train.len(),
            fit.rejected,
            fit.terms.label(),
            tried.iter().map(|(t, d)| format!("[{}] {d:.0}", t.label())).collect::<Vec<_>>().join(", ")
        ),
        format!(
            "the export's coordinates start at ({:.4}, {:.4}, {:.4}) m from the optical centre (fitted with the lens; the start is judged at the same origin; not part of the profile)",
            -fit.lens.origin.x, -fit.lens.origin.y, -fit.lens.origin.z
        ),
        format!(
            "rms reprojection error on the training rays {train_rms_before_px:.4} -> {train_rms_after_px:.4} px; by image radius (px from the centre) {}",
            band_text(&train_bands)
        ),
        format!(
            "halves (even / odd pixel rows): k1 {:.4} / {:.4}, fx {:.3} / {:.3}; their lenses {halves_disagreement_px:.5} px apart against a change of {change_px:.4} px",
            ha.lens.camera.distortion.k1, hb.lens.camera.distortion.k1, ha.lens.camera.fx, hb.lens.camera.fx
        ),
    ];
    if !held_bands.is_empty() {
        notes.push(format!("held-out rays ({held_pixels} pixels) by image radius: {}", band_text(&held_bands)));
    }
    let aspect = c.fx / c.fy - 1.0;
    if aspect.abs() > ASPECT_TOLERANCE {
        notes.push(aspect_note(c));
    }
    let profile_sets = profile_sets(c, start.optics.pixel_pitch_m);
    Ok(Some(Assessment {
        start: start_lens,
        tried,
        train_pixels: pixels,
        train_rms_before_px,
        train_rms_after_px,
        train_bands,
        held_pixels,
        held_rms_before_px,
        held_rms_after_px,
        held_bands,
        explained_fraction,
        criterion_delta,
        k,
        n,
        halves: [ha.lens.camera, hb.lens.camera],
        halves_disagreement_px,
        change_px,
        verdict,
        profile_sets,
        notes,
        fit,
    }))
}

fn band_text(b: &[RadiusBand]) -> String {
    b.iter()
        .map(|b| format!("{:.0}-{:.0}: {:.3} -> {:.4}", b.from_px, b.to_px, b.rms_before_px, b.rms_after_px))
        .collect::<Vec<_>>()
        .join(", ")
}

fn aspect_note(c: &CameraModel) -> String {
    format!(
        "fx {:.3} and fy {:.3} px differ by {:.3} %: a profile has one focal length (square pixels), so their geometric mean is set",
        c.fx,
        c.fy,
        100.0 * (c.fx / c.fy - 1.0)
    )
}

/// The `--set` assignments that put `camera`'s intrinsics into a profile
/// of pixel pitch `pitch_m`: the focal length of the geometric mean of
/// `fx` and `fy`, the principal point, all five distortion coefficients.
pub fn profile_sets(camera: &CameraModel, pitch_m: f64) -> Vec<String> {
    let d = &camera.distortion;
    vec![
        format!("optics.focal_length_m={:e}", (camera.fx * camera.fy).sqrt() * pitch_m),
        format!("optics.cx={:?}", camera.cx),
        format!("optics.cy={:?}", camera.cy),
        format!("optics.distortion.k1={:?}", d.k1),
        format!("optics.distortion.k2={:?}", d.k2),
        format!("optics.distortion.k3={:?}", d.k3),
        format!("optics.distortion.p1={:?}", d.p1),
        format!("optics.distortion.p2={:?}", d.p2),
    ]
}

/// Writes `camera`'s intrinsics into `profile` (as [`profile_sets`]), and
/// checks the profile. Returns what the reader should know: a difference
/// of `fx` and `fy` the profile cannot carry.
pub fn apply_to_profile(profile: &mut CameraProfile, camera: &CameraModel) -> Result<Vec<String>> {
    if (camera.width, camera.height) != (profile.optics.width, profile.optics.height) {
        return Err(EvalError::input(
            "intrinsics",
            format!(
                "a {} x {} camera cannot go into a profile of {} x {} pixels",
                camera.width, camera.height, profile.optics.width, profile.optics.height
            ),
        ));
    }
    let mut notes = Vec::new();
    if (camera.fx / camera.fy - 1.0).abs() > ASPECT_TOLERANCE {
        notes.push(aspect_note(camera));
    }
    profile.optics.focal_length_m = (camera.fx * camera.fy).sqrt() * profile.optics.pixel_pitch_m;
    profile.optics.cx = Some(camera.cx);
    profile.optics.cy = Some(camera.cy);
    profile.optics.distortion = camera.distortion;
    profile.validate().map_err(|e| EvalError::input(format!("intrinsics: {}", e.field), e.message))?;
    Ok(notes)
}
