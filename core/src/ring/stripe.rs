//! Laser-stripe extraction: where the laser ring crosses each azimuth of the
//! omnidirectional image, to a sub-pixel radius (the laser-ring paper,
//! section 3, eq. 10).
//!
//! The paper finds the laser by frame difference: two consecutive images
//! of the moving robot differ where the laser falls, and pixels whose
//! difference exceeds a threshold are kept. Our datasets (and a sensor with
//! the paper's infrared filter and second camera unit, section 2.2) deliver
//! a laser-only channel, `laser`, so the difference step is not needed:
//! that channel is read directly, against a threshold tied to its noise.
//!
//! Per azimuth:
//!
//! 1. The image is sampled along the ray from the image of the axis
//!    ([`OmniCamera::axis_pixel`]), at sensor-plane radii `rho_min_px,
//!    rho_min_px + radial_step_px, ... <= rho_max_px` (bicubic by default,
//!    bilinear or nearest: [`Sampling`]). Azimuths are `theta_k = k * 2 pi / n`, in the project's
//!    pipe-frame convention `theta = atan2(-y, -x)` (0 left, pi/2 up, pi
//!    right), so the ray's sensor-plane direction is `(-cos theta, -sin
//!    theta)`.
//! 2. The background `b` is the median of the image's finite pixels inside
//!    the annulus, its noise `sigma = 1.4826 MAD` (the median absolute
//!    deviation scaled to a Gaussian's standard deviation). A sample is lit
//!    when it exceeds `b + max(k sigma, min_contrast)`, `k` =
//!    [`StripeParams::mad_k`].
//! 3. Of the runs of consecutive lit samples, the one with the brightest
//!    sample is the stripe; its brightest sample `i` and its neighbours,
//!    background subtracted, give the sub-pixel offset of eq. 10,
//!    `d = (ln f(i-1) - ln f(i+1)) / (2 (ln f(i-1) - 2 ln f(i) + ln f(i+1)))`,
//!    the vertex of the parabola through the log intensities (exact for a
//!    Gaussian profile). A triple with a non-positive value, or that is not
//!    a strict peak (the log parabola not concave), is rejected: that
//!    azimuth has no point.
//!
//! NaN pixels are ignored: a sample that touches one is unlit, and they do
//! not enter the median. An image with no lit sample is an error
//! ([`RingError::NoStripe`]), never a panic.

use crate::ring::RingError;
use crate::ring::camera::OmniCamera;

/// Default azimuth step (deg): the "one azimuth per 0.25 degree"
/// (1440 azimuths; at the 317 px stripe of a 40 cm pipe, 1.4 px of arc).
pub const DEFAULT_AZIMUTH_STEP_DEG: f64 = 0.25;

/// Default radial sampling step (sensor-plane px): one pixel (assumed; the
/// three samples of eq. 10 then span the stripe's core for sigma >= 0.8 px).
pub const DEFAULT_RADIAL_STEP_PX: f64 = 1.0;

/// Default threshold in units of the MAD noise (assumed: a Gaussian sample
/// exceeds 5 sigma with probability 2.9e-7, ~0.1 false samples in the
/// 318 000 samples of a 1280 x 720 frame).
pub const DEFAULT_MAD_K: f64 = 5.0;

/// Re-centring passes of the eq. 10 fit on samples centred at the current
/// estimate (assumed; measured on rendered rings with bicubic sampling, two
/// passes bring the worst error of a sigma = 1 px stripe from 0.045 to
/// 0.036 px and keep a sigma = 0.8 px one under 0.05 px; a pass whose step
/// would leave the peak sample's neighbourhood is not taken).
pub const REFINE_ITERATIONS: usize = 2;

/// MAD -> standard deviation of a Gaussian (1 / Phi^-1(3/4)).
pub const MAD_TO_SIGMA: f64 = 1.4826;

/// How the image is read between pixel centres.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Sampling {
    /// The nearest pixel.
    Nearest,
    /// Bilinear interpolation of the four nearest pixels.
    Bilinear,
    /// Keys' cubic convolution (a = -0.5, Catmull-Rom) on the 4 x 4 nearest
    /// pixels: third-order accurate, so a stripe's sampled profile keeps its
    /// shape where bilinear interpolation bends it by up to ~0.05 px of peak
    /// position.
    Bicubic,
}

/// Keys' cubic convolution weights (a = -0.5) of the four taps at offsets
/// -1, 0, 1, 2 for fractional position `t` in [0, 1).
fn keys_weights(t: f64) -> [f64; 4] {
    let t2 = t * t;
    let t3 = t2 * t;
    [-0.5 * t3 + t2 - 0.5 * t, 1.5 * t3 - 2.5 * t2 + 1.0, -1.5 * t3 + 2.0 * t2 + 0.5 * t, 0.5 * t3 - 0.5 * t2]
}

/// Settings of the stripe extraction.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StripeParams {
    /// Azimuth step (deg); rounded so a whole number of steps fills 360.
    pub azimuth_step_deg: f64,
    /// Radial sampling step along each azimuth (sensor-plane px).
    pub radial_step_px: f64,
    /// Interpolation of the image.
    pub sampling: Sampling,
    /// Threshold in noise units above the background.
    pub mad_k: f64,
    /// Least intensity above the background a lit sample needs, whatever
    /// the noise (for noise-free images; 0 = any positive excess).
    pub min_contrast: f64,
}

impl Default for StripeParams {
    fn default() -> Self {
        StripeParams {
            azimuth_step_deg: DEFAULT_AZIMUTH_STEP_DEG,
            radial_step_px: DEFAULT_RADIAL_STEP_PX,
            sampling: Sampling::Bicubic,
            mad_k: DEFAULT_MAD_K,
            min_contrast: 0.0,
        }
    }
}

impl StripeParams {
    /// Checks the ranges: `0 < azimuth_step_deg <= 90`, `0 < radial_step_px
    /// <= 10`, `mad_k >= 0`, `min_contrast >= 0`, all finite.
    pub fn validate(&self) -> Result<(), RingError> {
        let bad = |m: String| Err(RingError::Parameter(m));
        if !(self.azimuth_step_deg > 0.0 && self.azimuth_step_deg <= 90.0) {
            return bad(format!("stripe.azimuth_step_deg = {} must be in (0, 90]", self.azimuth_step_deg));
        }
        if !(self.radial_step_px > 0.0 && self.radial_step_px <= 10.0) {
            return bad(format!("stripe.radial_step_px = {} must be in (0, 10]", self.radial_step_px));
        }
        if !(self.mad_k >= 0.0 && self.mad_k.is_finite()) {
            return bad(format!("stripe.mad_k = {} must be finite and >= 0", self.mad_k));
        }
        if !(self.min_contrast >= 0.0 && self.min_contrast.is_finite()) {
            return bad(format!("stripe.min_contrast = {} must be finite and >= 0", self.min_contrast));
        }
        Ok(())
    }

    /// Number of azimuths, `round(360 / azimuth_step_deg)`.
    pub fn azimuth_count(&self) -> usize {
        ((360.0 / self.azimuth_step_deg).round() as usize).max(1)
    }
}

/// A borrowed single-channel image, row-major, pixel `(i, j)` centred at
/// `(u, v) = (i, j)`.
#[derive(Debug, Clone, Copy)]
pub struct LaserImage<'a> {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// `width * height` values.
    pub data: &'a [f32],
}

impl<'a> LaserImage<'a> {
    /// Wraps `data`, checking its length.
    pub fn new(width: usize, height: usize, data: &'a [f32]) -> Result<Self, RingError> {
        if width.checked_mul(height) != Some(data.len()) || width == 0 || height == 0 {
            return Err(RingError::Image(format!("{} values for a {width} x {height} image", data.len())));
        }
        Ok(LaserImage { width, height, data })
    }

    /// The `laser` channel of a frame.
    pub fn from_frame(frame: &'a crate::frame::Frame, channel: &str) -> Result<Self, RingError> {
        let data = frame.get(channel).ok_or_else(|| RingError::Image(format!("frame has no channel `{channel}`")))?;
        Self::new(frame.width, frame.height, data)
    }

    /// Pixel `(i, j)`, NaN outside.
    pub fn at(&self, i: isize, j: isize) -> f64 {
        if i < 0 || j < 0 || i as usize >= self.width || j as usize >= self.height {
            return f64::NAN;
        }
        self.data[j as usize * self.width + i as usize] as f64
    }

    /// The image at `(u, v)`; NaN outside the pixel centres' hull or where a
    /// pixel used is NaN.
    pub fn sample(&self, u: f64, v: f64, sampling: Sampling) -> f64 {
        if !(u.is_finite() && v.is_finite()) {
            return f64::NAN;
        }
        match sampling {
            Sampling::Nearest => self.at(u.round() as isize, v.round() as isize),
            Sampling::Bilinear => {
                let (fu, fv) = (u.floor(), v.floor());
                let (i, j) = (fu as isize, fv as isize);
                let (a, b) = (u - fu, v - fv);
                let p00 = self.at(i, j);
                let p10 = self.at(i + 1, j);
                let p01 = self.at(i, j + 1);
                let p11 = self.at(i + 1, j + 1);
                // A weight of exactly 0 lets the last row/column be read.
                let w = [(1.0 - a) * (1.0 - b), a * (1.0 - b), (1.0 - a) * b, a * b];
                let mut s = 0.0;
                for (wk, pk) in w.iter().zip([p00, p10, p01, p11]) {
                    if *wk != 0.0 {
                        s += wk * pk;
                    }
                }
                s
            }
            Sampling::Bicubic => {
                let (fu, fv) = (u.floor(), v.floor());
                let (i, j) = (fu as isize, fv as isize);
                let (wu, wv) = (keys_weights(u - fu), keys_weights(v - fv));
                let mut s = 0.0;
                for (dj, wj) in wv.iter().enumerate() {
                    if *wj == 0.0 {
                        continue;
                    }
                    let mut row = 0.0;
                    for (di, wi) in wu.iter().enumerate() {
                        if *wi != 0.0 {
                            row += wi * self.at(i + di as isize - 1, j + dj as isize - 1);
                        }
                    }
                    s += wj * row;
                }
                s
            }
        }
    }
}

/// The stripe's crossing of one azimuth.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StripePoint {
    /// Azimuth `theta = atan2(-y, -x)` (rad, [0, 2 pi)).
    pub azimuth_rad: f64,
    /// Sensor-plane radius of the peak (px).
    pub rho_px: f64,
    /// Pixel column of the peak (sub-pixel).
    pub u: f64,
    /// Pixel row of the peak (sub-pixel).
    pub v: f64,
    /// The background-subtracted intensity of the brightest sample.
    pub peak: f64,
}

/// The stripe of one frame: one entry per azimuth.
#[derive(Debug, Clone, PartialEq)]
pub struct Stripe {
    /// Azimuth step (rad), `2 pi / points.len()`.
    pub azimuth_step_rad: f64,
    /// Entry `k` at azimuth `k * azimuth_step_rad`; `None` where no stripe.
    pub points: Vec<Option<StripePoint>>,
    /// Background (median of the annulus).
    pub background: f64,
    /// Noise (1.4826 MAD of the annulus).
    pub noise: f64,
    /// The threshold a sample exceeded to be lit.
    pub threshold: f64,
    /// Azimuths with a lit run whose eq. 10 fit was rejected.
    pub rejected: usize,
}

impl Stripe {
    /// Number of azimuths with a point.
    pub fn found(&self) -> usize {
        self.points.iter().filter(|p| p.is_some()).count()
    }
}

/// Sub-pixel offset of a peak by eq. 10 (Gaussian 3-point fit on the log
/// intensities) from the values at `i - 1`, `i`, `i + 1`: `Some(d)`, `|d| <=
/// 0.5`, or `None` when a value is not positive and finite or `f(i)` is not
/// a strict peak.
pub fn gaussian_peak_offset(fm: f64, f0: f64, fp: f64) -> Option<f64> {
    if !(fm > 0.0 && f0 > 0.0 && fp > 0.0 && fm.is_finite() && f0.is_finite() && fp.is_finite()) {
        return None;
    }
    if f0 < fm || f0 < fp {
        return None;
    }
    let (lm, l0, lp) = (fm.ln(), f0.ln(), fp.ln());
    let curv = lm - 2.0 * l0 + lp;
    if curv.is_nan() || curv >= 0.0 {
        return None;
    }
    Some(((lm - lp) / (2.0 * curv)).clamp(-0.5, 0.5))
}

/// Median and 1.4826 MAD of the finite pixels inside the camera's annulus;
/// `None` if there are none.
pub fn annulus_noise(camera: &OmniCamera, image: &LaserImage) -> Option<(f64, f64)> {
    let [cu, cv] = camera.axis_pixel();
    // The annulus's bounding box (A ~ I; a 2 px margin covers the affine part).
    let r = camera.rho_max_px + 2.0;
    let i0 = ((cu - r).floor().max(0.0)) as usize;
    let j0 = ((cv - r).floor().max(0.0)) as usize;
    let i1 = ((cu + r).ceil().max(0.0) as usize).min(image.width.saturating_sub(1));
    let j1 = ((cv + r).ceil().max(0.0) as usize).min(image.height.saturating_sub(1));
    let mut values = Vec::new();
    for j in j0..=j1 {
        for i in i0..=i1 {
            let x = image.data[j * image.width + i];
            if x.is_finite() && camera.in_annulus(camera.pixel_rho(i as f64, j as f64)) {
                values.push(x as f64);
            }
        }
    }
    let med = median(&mut values)?;
    let mut dev: Vec<f64> = values.iter().map(|x| (x - med).abs()).collect();
    let mad = median(&mut dev)?;
    Some((med, MAD_TO_SIGMA * mad))
}

fn median(values: &mut [f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let mid = values.len() / 2;
    let (_, m, _) = values.select_nth_unstable_by(mid, f64::total_cmp);
    Some(*m)
}

/// Extracts the laser stripe of `image` (the `laser` channel) seen by
/// `camera`, one point per azimuth (module docs).
pub fn extract(camera: &OmniCamera, image: &LaserImage, params: &StripeParams) -> Result<Stripe, RingError> {
    params.validate()?;
    camera.validate()?;
    if image.width != camera.width || image.height != camera.height {
        return Err(RingError::Image(format!(
            "{} x {} image for a {} x {} camera",
            image.width, image.height, camera.width, camera.height
        )));
    }
    let (background, noise) =
        annulus_noise(camera, image).ok_or_else(|| RingError::NoStripe("no finite pixel inside the mirror's annulus".to_string()))?;
    let threshold = background + (params.mad_k * noise).max(params.min_contrast);
    let n_az = params.azimuth_count();
    let step = std::f64::consts::TAU / n_az as f64;
    let n_rho = ((camera.rho_max_px - camera.rho_min_px) / params.radial_step_px).floor() as usize + 1;
    let rhos: Vec<f64> = (0..n_rho).map(|k| camera.rho_min_px + k as f64 * params.radial_step_px).collect();
    let mut profile = vec![f64::NAN; n_rho];
    let mut points = Vec::with_capacity(n_az);
    let mut rejected = 0;
    for k in 0..n_az {
        let theta = k as f64 * step;
        let (dx, dy) = (-theta.cos(), -theta.sin());
        for (p, &rho) in profile.iter_mut().zip(&rhos) {
            let px = camera.sensor_to_pixel(rho * dx, rho * dy);
            *p = image.sample(px[0], px[1], params.sampling) - background;
        }
        let Some(i) = brightest_lit(&profile, threshold - background) else {
            points.push(None);
            continue;
        };
        let fit = if i == 0 || i + 1 >= n_rho { None } else { gaussian_peak_offset(profile[i - 1], profile[i], profile[i + 1]) };
        match fit {
            Some(d) => {
                let mut rho = rhos[i] + d * params.radial_step_px;
                // Re-centre the triple on the estimate: interpolation bends a
                // narrow stripe's sampled profile asymmetrically about an
                // off-centre peak; symmetric samples cancel most of it.
                for _ in 0..REFINE_ITERATIONS {
                    let at = |r: f64| {
                        let px = camera.sensor_to_pixel(r * dx, r * dy);
                        image.sample(px[0], px[1], params.sampling) - background
                    };
                    let h = params.radial_step_px;
                    match gaussian_peak_offset(at(rho - h), at(rho), at(rho + h)) {
                        Some(d2) if (rho + d2 * h - rhos[i]).abs() <= h => rho += d2 * h,
                        _ => break,
                    }
                }
                let px = camera.sensor_to_pixel(rho * dx, rho * dy);
                points.push(Some(StripePoint { azimuth_rad: theta, rho_px: rho, u: px[0], v: px[1], peak: profile[i] }));
            }
            None => {
                rejected += 1;
                points.push(None);
            }
        }
    }
    let stripe = Stripe { azimuth_step_rad: step, points, background, noise, threshold, rejected };
    if stripe.found() == 0 {
        return Err(RingError::NoStripe(format!(
            "no azimuth has a sample above {threshold:.6e} (background {background:.6e} + max({} x noise {noise:.6e}, {})){}",
            params.mad_k,
            params.min_contrast,
            if rejected > 0 { format!("; {rejected} peaks rejected by eq. 10") } else { String::new() }
        )));
    }
    Ok(stripe)
}

/// Index of the brightest sample of the run (of samples above `level`,
/// strictly) that holds the profile's brightest lit sample; NaN samples are
/// unlit.
fn brightest_lit(profile: &[f64], level: f64) -> Option<usize> {
    let mut best: Option<usize> = None;
    for (i, &x) in profile.iter().enumerate() {
        if x > level && best.is_none_or(|b| x > profile[b]) {
            best = Some(i);
        }
    }
    best
}
