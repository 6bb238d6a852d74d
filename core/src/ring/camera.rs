//! The omnidirectional (catadioptric) camera of the laser-ring profiler:
//! Scaramuzza's polynomial model as the laser-ring paper uses it (section
//! 2.1, eqs. 3-6), pixel <-> ray, with the paper's Table 1 calibration as
//! the [`OmniCamera::asodvs`] default.
//!
//! | parameter | field | unit | asodvs default | source |
//! |---|---|---|---|---|
//! | image size | `width` x `height` | px | 1280 x 720 | assumed (holds the centre point and the annulus) |
//! | centre point `c` | `centre` | px | (587.096, 348.682) | Table 1 |
//! | affine `A` | `affine` | - | [[0.9999, -10.1e-5], [-9.1e-5, 1]] | Table 1 |
//! | translation `t` | `translation` | px | (49.461, -15.692) | Table 1 (kept, not applied: see below) |
//! | polynomial `a0..a4` | `poly` | px^(1-i) | [-110.210, 0, 0.0023, 0, -0.000] | Table 1 (a1 = a3 = 0) |
//! | inner radius of the mirror's image | `rho_min_px` | px | 120 | assumed (the camera's own reflection inside it) |
//! | outer radius of the mirror's image | `rho_max_px` | px | 340 | assumed (fits the 720 px height around v = 348.7) |
//!
//! # Model
//!
//! A pixel `p = (u, v)` maps to the sensor-plane point (eq. 2)
//! `u'' = A (p - c)`, at `rho = ||u''||` from the centre of the panorama, and
//! to the ray (eqs. 3 and 5)
//!
//! `d = (u''_x, u''_y, f(rho))`, `f(rho) = a0 + a1 rho + a2 rho^2 + ...` (eq. 4).
//!
//! The incidence angle (eq. 6) is `tan(alpha) = rho / f(rho)`; this module
//! returns `alpha = atan2(rho, f(rho))`, the angle between the ray and the
//! forward axis, in `[0, pi]`, which stays continuous through `f(rho) = 0`
//! where `tan(alpha)` has its pole (the ray perpendicular to the axis). With
//! Table 1 that is at `rho0 = sqrt(110.21 / 0.0023) = 218.9 px`: rays with
//! `rho > rho0` look forward (`z > 0`), rays with `rho < rho0` backward.
//!
//! **Table 1's `t`.** Table 1 gives both a centre point and a translation
//! `t`. In Scaramuzza's model the translation of eq. 2 *is* the image of the
//! axis (`t = -A c`), and the paper's eq. 4 measures `||u''||` "to the
//! centre of the panorama". Applying Table 1's `t` on top of the centre
//! would move the image of the axis 52 px away from the centre point, so
//! `translation` is kept for the record (validated finite, written with the
//! camera) and **not applied**: the centre point is the image of the axis.
//!
//! **Conventions.** Pixel `(i, j)` (column, row) has its centre at
//! `(u, v) = (i, j)`, as in [`crate::camera`] (OpenCV). The sensor frame is
//! the project's camera frame: `x` right and `y` down as seen in the image,
//! `z` forward along the robot's axis, the direction of the ray's third
//! component `f(rho)`.
//!
//! **Inverse.** [`OmniCamera::ray_to_pixel`] solves `f(rho) / rho =
//! d_z / |d_xy|` for `rho` in the annulus. [`OmniCamera::validate`] demands
//! that `f(rho) / rho` (i.e. `cot(alpha)`) be strictly monotonic on the
//! annulus, so the root is unique; it is found by Newton's method
//! safeguarded by bisection on the bracket `[rho_min_px, rho_max_px]`.
//!
//! **Where a stripe falls.** A wall at radius `R` crosses the laser plane
//! `z = baseline` where `f(rho) / rho = baseline / R`. With Table 1 and the
//! 76 mm baseline: `R = 0.166 m -> rho = 340 px` (the outer edge),
//! `R = 0.20 m -> 316.6 px` (a 40 cm pipe), `R = 0.25 m -> 294.7 px` (the
//! 500 x 600 mm duct's nearest walls), `R = 0.39 m -> 265.3 px` (its
//! corners), `R -> infinity -> 218.9 px`; all inside the default annulus
//! `[120, 340] px`, which also holds backward rays down to `rho = 120 px`
//! (`alpha = 122.7 deg`).

use crate::ring::RingError;
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Samples per pixel of the annulus width at which [`OmniCamera::validate`]
/// checks that `f(rho) / rho` is monotonic (assumed: a polynomial of the
/// low degree a calibration gives cannot turn twice within a quarter pixel).
const MONOTONIC_SAMPLES_PER_PX: f64 = 4.0;

/// The least number of samples of that check, for very thin annuli
/// (assumed).
const MONOTONIC_MIN_SAMPLES: usize = 1024;

/// `|det A|` at or below which the affine matrix counts as singular
/// (assumed: a calibrated `A` is near the identity, `det ~ 1`).
const SINGULAR_DET: f64 = 1e-9;

/// Relative step at which the Newton iteration of
/// [`OmniCamera::ray_to_pixel`] stops (a few ulps of `rho`).
const NEWTON_REL_TOL: f64 = 4.0 * f64::EPSILON;

/// Iteration cap of that solve (bisection alone halves a 220 px bracket to
/// an ulp in ~60 steps).
const NEWTON_MAX_ITER: usize = 200;

/// The omnidirectional camera: image size, the Scaramuzza model's centre,
/// affine part and polynomial, and the annulus the mirror fills.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OmniCamera {
    /// Image width in pixels.
    pub width: usize,
    /// Image height in pixels.
    pub height: usize,
    /// Image of the axis, the centre of the panorama (px; Table 1 centre
    /// point).
    pub centre: [f64; 2],
    /// The affine matrix `A` of eq. 2, row-major: `u'' = A (p - c)`.
    pub affine: [[f64; 2]; 2],
    /// Table 1's translation `t` (px); kept for the record, not applied
    /// (module docs).
    pub translation: [f64; 2],
    /// `a0, a1, a2, ...` of eq. 4 (`a_i` in px^(1-i)).
    pub poly: Vec<f64>,
    /// Inner radius of the mirror's image (sensor-plane px); no ray inside.
    pub rho_min_px: f64,
    /// Outer radius of the mirror's image (sensor-plane px); no ray outside.
    pub rho_max_px: f64,
}

impl OmniCamera {
    /// The ASODVS of the laser-ring paper: Table 1 calibration, a 1280 x 720
    /// image and the annulus `[120, 340] px` (module docs).
    pub fn asodvs() -> OmniCamera {
        OmniCamera {
            width: 1280,
            height: 720,
            centre: [587.096, 348.682],
            affine: [[0.9999, -10.1e-5], [-9.1e-5, 1.0]],
            translation: [49.461, -15.692],
            poly: vec![-110.210, 0.0, 0.0023, 0.0, -0.000],
            rho_min_px: 120.0,
            rho_max_px: 340.0,
        }
    }

    /// Checks that the parameters describe a camera whose pixel <-> ray map
    /// is defined and one-to-one on the annulus: finite values, a regular
    /// `A`, `0 < rho_min_px < rho_max_px`, the annulus inside the image and
    /// `f(rho) / rho` strictly monotonic on it.
    pub fn validate(&self) -> Result<(), RingError> {
        let bad = |m: String| Err(RingError::Camera(m));
        if self.width == 0 || self.height == 0 {
            return bad(format!("image size {} x {} is empty", self.width, self.height));
        }
        let finite = |name: &str, values: &[f64]| -> Result<(), RingError> {
            match values.iter().position(|x| !x.is_finite()) {
                Some(i) => Err(RingError::Camera(format!("{name}[{i}] is not finite ({})", values[i]))),
                None => Ok(()),
            }
        };
        finite("centre", &self.centre)?;
        finite("affine", &[self.affine[0][0], self.affine[0][1], self.affine[1][0], self.affine[1][1]])?;
        finite("translation", &self.translation)?;
        finite("poly", &self.poly)?;
        finite("rho_min_px", &[self.rho_min_px])?;
        finite("rho_max_px", &[self.rho_max_px])?;
        if self.poly.is_empty() {
            return bad("poly is empty".to_string());
        }
        let det = self.det();
        if det.abs() <= SINGULAR_DET {
            return bad(format!("affine matrix is singular (det = {det:e})"));
        }
        if self.rho_min_px <= 0.0 {
            return bad(format!("rho_min_px = {} must be > 0 (the axis pixel has no azimuth)", self.rho_min_px));
        }
        if self.rho_max_px <= self.rho_min_px {
            return bad(format!("rho_max_px = {} must be > rho_min_px = {}", self.rho_max_px, self.rho_min_px));
        }
        // The annulus's outer circle maps to the ellipse c + A^-1 rho (cos, sin):
        // its extent along u is rho * |row 0 of A^-1|, along v rho * |row 1|.
        let inv = self.inverse_affine();
        let half_u = self.rho_max_px * inv[0][0].hypot(inv[0][1]);
        let half_v = self.rho_max_px * inv[1][0].hypot(inv[1][1]);
        let (u0, u1) = (self.centre[0] - half_u, self.centre[0] + half_u);
        let (v0, v1) = (self.centre[1] - half_v, self.centre[1] + half_v);
        let (w, h) = (self.width as f64 - 0.5, self.height as f64 - 0.5);
        if u0 < -0.5 || u1 > w || v0 < -0.5 || v1 > h {
            return bad(format!(
                "annulus rho_max_px = {} spans u {u0:.3}..{u1:.3}, v {v0:.3}..{v1:.3}, outside the {} x {} image",
                self.rho_max_px, self.width, self.height
            ));
        }
        // f(rho)/rho is strictly monotonic iff g = rho f' - f keeps one strict sign.
        let span = self.rho_max_px - self.rho_min_px;
        let n = ((span * MONOTONIC_SAMPLES_PER_PX).ceil() as usize).max(MONOTONIC_MIN_SAMPLES);
        let mut sign = 0.0;
        for k in 0..=n {
            let rho = self.rho_min_px + span * k as f64 / n as f64;
            let g = rho * self.df(rho) - self.f(rho);
            if g == 0.0 || (sign != 0.0 && g.signum() != sign) {
                return bad(format!(
                    "f(rho)/rho is not strictly monotonic on the annulus (turns near rho = {rho:.3} px), so a ray has no unique pixel"
                ));
            }
            sign = g.signum();
        }
        Ok(())
    }

    /// `f(rho)` of eq. 4 (Horner).
    pub fn f(&self, rho: f64) -> f64 {
        self.poly.iter().rev().fold(0.0, |acc, &a| acc * rho + a)
    }

    /// `df/drho`.
    pub fn df(&self, rho: f64) -> f64 {
        self.poly.iter().enumerate().skip(1).rev().fold(0.0, |acc, (i, &a)| acc * rho + i as f64 * a)
    }

    /// Incidence angle of eq. 6 at sensor-plane radius `rho`: the angle
    /// between the ray and the forward axis, `atan2(rho, f(rho))` in
    /// `[0, pi]` (`pi / 2` where `f(rho) = 0`).
    pub fn incidence_angle(&self, rho: f64) -> f64 {
        rho.atan2(self.f(rho))
    }

    /// A lookup table of [`Self::incidence_angle`] over the annulus every
    /// `step_px` (the paper's "mapping table", section 2.1); `None` for a
    /// step that is not positive and finite.
    pub fn incidence_table(&self, step_px: f64) -> Option<IncidenceTable> {
        if !(step_px > 0.0 && step_px.is_finite()) {
            return None;
        }
        let n = ((self.rho_max_px - self.rho_min_px) / step_px).ceil().max(1.0) as usize;
        let alpha = (0..=n).map(|k| self.incidence_angle(self.rho_min_px + k as f64 * step_px)).collect();
        Some(IncidenceTable { rho_min_px: self.rho_min_px, step_px, alpha })
    }

    /// The image of the axis (the centre of the panorama), px.
    pub fn axis_pixel(&self) -> [f64; 2] {
        self.centre
    }

    /// Sensor-plane point `u'' = A (p - c)` of pixel `(u, v)` (eq. 2).
    pub fn pixel_to_sensor(&self, u: f64, v: f64) -> [f64; 2] {
        let (du, dv) = (u - self.centre[0], v - self.centre[1]);
        let a = &self.affine;
        [a[0][0] * du + a[0][1] * dv, a[1][0] * du + a[1][1] * dv]
    }

    /// Pixel `p = c + A^-1 u''` of sensor-plane point `(x, y)`.
    pub fn sensor_to_pixel(&self, x: f64, y: f64) -> [f64; 2] {
        let inv = self.inverse_affine();
        [self.centre[0] + inv[0][0] * x + inv[0][1] * y, self.centre[1] + inv[1][0] * x + inv[1][1] * y]
    }

    /// Sensor-plane radius `rho = ||A (p - c)||` of pixel `(u, v)`.
    pub fn pixel_rho(&self, u: f64, v: f64) -> f64 {
        let s = self.pixel_to_sensor(u, v);
        s[0].hypot(s[1])
    }

    /// Whether a sensor-plane radius lies in the annulus (inclusive).
    pub fn in_annulus(&self, rho: f64) -> bool {
        rho >= self.rho_min_px && rho <= self.rho_max_px
    }

    /// Unit ray in the sensor frame for pixel `(u, v)` (pixel centres at
    /// integers), `None` outside the annulus or for non-finite input.
    pub fn pixel_to_ray(&self, u: f64, v: f64) -> Option<DVec3> {
        let s = self.pixel_to_sensor(u, v);
        let rho = s[0].hypot(s[1]);
        if !rho.is_finite() || !self.in_annulus(rho) {
            return None;
        }
        Some(DVec3::new(s[0], s[1], self.f(rho)).normalize())
    }

    /// Pixel of a ray direction (need not be unit), `None` if it falls
    /// outside the annulus (or is zero, on the axis or not finite).
    pub fn ray_to_pixel(&self, d: DVec3) -> Option<[f64; 2]> {
        if !d.is_finite() {
            return None;
        }
        let dxy = d.x.hypot(d.y);
        if dxy == 0.0 {
            return None;
        }
        let rho = self.rho_for_slope(d.z / dxy)?;
        let s = rho / dxy;
        Some(self.sensor_to_pixel(d.x * s, d.y * s))
    }

    /// The sensor-plane radius in the annulus where `f(rho) / rho = slope`
    /// (`slope = d_z / |d_xy|` of a ray, `cot(alpha)`), `None` if there is
    /// none. Unique when [`Self::validate`] passes.
    pub fn rho_for_slope(&self, slope: f64) -> Option<f64> {
        if !slope.is_finite() {
            return None;
        }
        // q(rho) = f(rho) - slope rho has the roots of f/rho - slope for rho > 0.
        let q = |r: f64| self.f(r) - slope * r;
        let (mut lo, mut hi) = (self.rho_min_px, self.rho_max_px);
        let (qlo, qhi) = (q(lo), q(hi));
        if qlo == 0.0 {
            return Some(lo);
        }
        if qhi == 0.0 {
            return Some(hi);
        }
        if qlo.signum() == qhi.signum() {
            return None;
        }
        let lo_sign = qlo.signum();
        // Start from the secant point, then Newton, falling back to bisection.
        let mut r = lo + (hi - lo) * qlo / (qlo - qhi);
        for _ in 0..NEWTON_MAX_ITER {
            let qr = q(r);
            if qr == 0.0 {
                return Some(r);
            }
            if qr.signum() == lo_sign {
                lo = r;
            } else {
                hi = r;
            }
            let dq = self.df(r) - slope;
            let newton = r - qr / dq;
            let next = if dq != 0.0 && newton > lo && newton < hi { newton } else { 0.5 * (lo + hi) };
            if (next - r).abs() <= NEWTON_REL_TOL * r.abs() || hi - lo <= NEWTON_REL_TOL * hi {
                return Some(next);
            }
            r = next;
        }
        Some(r)
    }

    /// Sensor-plane radius of the stripe of a wall at radius `radius_m`
    /// from the axis lit by the laser plane `z = baseline_m` (`f(rho) / rho
    /// = baseline_m / radius_m`), `None` outside the annulus.
    pub fn stripe_rho(&self, baseline_m: f64, radius_m: f64) -> Option<f64> {
        if radius_m.is_nan() || radius_m <= 0.0 {
            return None;
        }
        self.rho_for_slope(baseline_m / radius_m)
    }

    fn det(&self) -> f64 {
        let a = &self.affine;
        a[0][0] * a[1][1] - a[0][1] * a[1][0]
    }

    fn inverse_affine(&self) -> [[f64; 2]; 2] {
        let a = &self.affine;
        let det = self.det();
        [[a[1][1] / det, -a[0][1] / det], [-a[1][0] / det, a[0][0] / det]]
    }
}

/// The incidence angle sampled over the annulus (the paper's mapping table
/// between the image and the angles of incidence, section 2.1), linearly
/// interpolated; [`OmniCamera::incidence_angle`] is the exact function.
#[derive(Debug, Clone, PartialEq)]
pub struct IncidenceTable {
    rho_min_px: f64,
    step_px: f64,
    alpha: Vec<f64>,
}

impl IncidenceTable {
    /// The interpolated incidence angle (rad) at `rho`, `None` outside the
    /// table.
    pub fn alpha(&self, rho: f64) -> Option<f64> {
        let x = (rho - self.rho_min_px) / self.step_px;
        if x.is_nan() || x < 0.0 {
            return None;
        }
        let last = self.alpha.len().checked_sub(1)?;
        let i = (x.floor() as usize).min(last.saturating_sub(1));
        if x > last as f64 {
            return None;
        }
        let (a, b) = (self.alpha[i], *self.alpha.get(i + 1).unwrap_or(&self.alpha[i]));
        Some(a + (b - a) * (x - i as f64))
    }
}
