//! Fixed-pattern errors: per-pixel range offsets and response gains that
//! are the same in every frame of one camera (the grasping paper section II.B, stage
//! 2: "a wall may appear vaulted"; a per-pixel offset and multiplier table
//! corrects it).
//!
//! * Range offset `o(x, y)` (metres): a per-pixel delay of the demodulated
//!   signal (signal propagation across the array, pixel-to-pixel timing),
//!   applied as a phase rotation `C -> C exp(-i 4 pi f o / c)` before the
//!   taps, so it wraps with the range. It is a smooth random field of rms
//!   `offset_smooth_m`, plus a radial bowl `offset_radial_m * rho^2`
//!   (`rho` = distance from the principal point, 1 at the farthest
//!   corner: the "vaulted wall"), plus independent pixel-level offsets of
//!   rms `offset_pixel_m`.
//! * Response gain `g(x, y)` (photo-response non-uniformity): multiplies the
//!   light of a pixel; `1 + gain_smooth * S + gain_pixel * n`, clamped at 0.
//!
//! The smooth fields are sums of the 15 lowest non-constant cosine modes
//! `cos(pi kx (x + 1/2) / W) cos(pi ky (y + 1/2) / H)`, `kx, ky in 0..4`,
//! with standard normal weights, scaled to zero mean and unit rms. All
//! draws come from `seed` alone: the pattern belongs to a camera, not to a
//! run.

use super::noise::{normal, seeded_rng};
use serde::{Deserialize, Serialize};
use tofpipe_core::tomldoc::Limit;

/// Fixed-pattern offsets and gains.
///
/// | key | unit | default | source |
/// |---|---|---|---|
/// | `enabled` | | false | |
/// | `seed` | | 1 | identifies the camera unit |
/// | `offset_smooth_m` | m rms | 0.0 | |
/// | `offset_radial_m` | m at the corner | 0.0 | |
/// | `offset_pixel_m` | m rms | 0.0 | |
/// | `gain_smooth` | relative rms | 0.0 | |
/// | `gain_pixel` | relative rms | 0.0 | |
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Fpn {
    pub enabled: bool,
    pub seed: u64,
    pub offset_smooth_m: f64,
    pub offset_radial_m: f64,
    pub offset_pixel_m: f64,
    pub gain_smooth: f64,
    pub gain_pixel: f64,
}

impl Default for Fpn {
    fn default() -> Self {
        Fpn { enabled: false, seed: 1, offset_smooth_m: 0.0, offset_radial_m: 0.0, offset_pixel_m: 0.0, gain_smooth: 0.0, gain_pixel: 0.0 }
    }
}

impl Fpn {
    /// The range of every number of this table (checked with the rest of
    /// the profile, [`crate::profile::CameraProfile::parse`]).
    pub const LIMITS: &[Limit] = &[
        Limit::new("sensor.fpn.seed", 0.0, 9.2e+18, ""),
        Limit::new("sensor.fpn.offset_smooth_m", 0.0, 1.0, "m"),
        Limit::new("sensor.fpn.offset_radial_m", -1.0, 1.0, "m"),
        Limit::new("sensor.fpn.offset_pixel_m", 0.0, 1.0, "m"),
        Limit::new("sensor.fpn.gain_smooth", 0.0, 1.0, ""),
        Limit::new("sensor.fpn.gain_pixel", 0.0, 1.0, ""),
    ];
}

/// The per-pixel maps of one camera.
#[derive(Debug, Clone, PartialEq)]
pub struct FpnMaps {
    /// Range offset, metres.
    pub offset_m: Vec<f64>,
    /// Response gain.
    pub gain: Vec<f64>,
}

/// `rho^2` per pixel: squared distance from the principal point, 1 at the
/// farthest corner.
pub fn rho2_map(width: usize, height: usize, cx: f64, cy: f64) -> Vec<f64> {
    let corners = [(0.0, 0.0), (width as f64 - 1.0, 0.0), (0.0, height as f64 - 1.0), (width as f64 - 1.0, height as f64 - 1.0)];
    let r2max = corners.iter().map(|&(x, y)| (x - cx) * (x - cx) + (y - cy) * (y - cy)).fold(0.0f64, f64::max).max(1e-12);
    let mut m = Vec::with_capacity(width * height);
    for y in 0..height {
        for x in 0..width {
            let (dx, dy) = (x as f64 - cx, y as f64 - cy);
            m.push((dx * dx + dy * dy) / r2max);
        }
    }
    m
}

/// A smooth random field of zero mean and unit rms (module docs).
fn smooth_field(width: usize, height: usize, rng: &mut impl rand::Rng) -> Vec<f64> {
    const MODES: usize = 4;
    let mut coef = [[0.0; MODES]; MODES];
    for (ky, row) in coef.iter_mut().enumerate() {
        for (kx, c) in row.iter_mut().enumerate() {
            *c = if kx == 0 && ky == 0 { 0.0 } else { normal(rng) };
        }
    }
    let basis = |k: usize, i: usize, n: usize| (std::f64::consts::PI * k as f64 * (i as f64 + 0.5) / n as f64).cos();
    let bx: Vec<[f64; MODES]> = (0..width).map(|x| std::array::from_fn(|k| basis(k, x, width))).collect();
    let by: Vec<[f64; MODES]> = (0..height).map(|y| std::array::from_fn(|k| basis(k, y, height))).collect();
    let mut f = Vec::with_capacity(width * height);
    for byy in &by {
        for bxx in &bx {
            let mut v = 0.0;
            for ky in 0..MODES {
                for kx in 0..MODES {
                    v += coef[ky][kx] * byy[ky] * bxx[kx];
                }
            }
            f.push(v);
        }
    }
    normalise(&mut f);
    f
}

fn normalise(f: &mut [f64]) {
    let n = f.len().max(1) as f64;
    let mean = f.iter().sum::<f64>() / n;
    let rms = (f.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n).sqrt();
    for v in f.iter_mut() {
        *v = if rms > 0.0 { (*v - mean) / rms } else { 0.0 };
    }
}

impl FpnMaps {
    /// The maps of camera `cfg.seed` for an image of `width x height` with
    /// principal point `(cx, cy)`.
    pub fn generate(cfg: &Fpn, width: usize, height: usize, cx: f64, cy: f64) -> FpnMaps {
        let mut rng = seeded_rng(cfg.seed);
        let n = width * height;
        let s_off = smooth_field(width, height, &mut rng);
        let s_gain = smooth_field(width, height, &mut rng);
        let rho2 = rho2_map(width, height, cx, cy);
        let mut offset_m = Vec::with_capacity(n);
        let mut gain = Vec::with_capacity(n);
        for i in 0..n {
            let (n1, n2) = (normal(&mut rng), normal(&mut rng));
            offset_m.push(cfg.offset_smooth_m * s_off[i] + cfg.offset_radial_m * rho2[i] + cfg.offset_pixel_m * n1);
            gain.push((1.0 + cfg.gain_smooth * s_gain[i] + cfg.gain_pixel * n2).max(0.0));
        }
        FpnMaps { offset_m, gain }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stats(v: &[f64]) -> (f64, f64) {
        let n = v.len() as f64;
        let m = v.iter().sum::<f64>() / n;
        (m, (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n).sqrt())
    }

    #[test]
    fn maps_have_the_configured_size_and_depend_only_on_the_seed() {
        let cfg = Fpn { enabled: true, offset_smooth_m: 0.01, offset_pixel_m: 0.0, gain_pixel: 0.02, ..Fpn::default() };
        let a = FpnMaps::generate(&cfg, 176, 144, 87.5, 71.5);
        let b = FpnMaps::generate(&cfg, 176, 144, 87.5, 71.5);
        assert_eq!(a, b);
        let c = FpnMaps::generate(&Fpn { seed: 2, ..cfg.clone() }, 176, 144, 87.5, 71.5);
        assert_ne!(a, c);
        // Smooth part alone: exactly the configured rms (it is normalised).
        let (m, s) = stats(&a.offset_m);
        assert!(m.abs() < 1e-12 && (s - 0.01).abs() < 1e-12, "{m} {s}");
        // Pixel gain: sample rms of 25344 normals is within 2 % of 0.02
        // (standard error 1/sqrt(2 n) = 0.44 %).
        let (gm, gs) = stats(&a.gain);
        assert!((gm - 1.0).abs() < 0.001 && (gs - 0.02).abs() < 0.02 * 0.02, "{gm} {gs}");
        // Smooth means smooth: the highest mode (k = 3 over 176 px) changes
        // by at most pi * 3 / 176 = 0.054 of its peak per pixel, and a peak
        // is a few rms, so neighbours differ by well under 0.25 rms (pixel
        // noise of the same rms would give about 1.1 rms).
        let d: f64 = (0..175).map(|x| (a.offset_m[x + 1] - a.offset_m[x]).abs()).fold(0.0, f64::max);
        assert!(d < 0.25 * 0.01, "{d}");
    }

    #[test]
    fn radial_bowl_is_zero_at_the_centre_and_full_at_the_corner() {
        let cfg = Fpn { enabled: true, offset_radial_m: 0.03, ..Fpn::default() };
        let m = FpnMaps::generate(&cfg, 5, 3, 2.0, 1.0);
        assert!(m.offset_m[7].abs() < 1e-15);
        assert!((m.offset_m[0] - 0.03).abs() < 1e-15 && (m.offset_m[14] - 0.03).abs() < 1e-15);
    }
}
