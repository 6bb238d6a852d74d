//! The sensor model: how the light that reaches each pixel becomes the
//! camera's `range`, `amplitude` and `intensity`.
//!
//! The renderer hands over a [`LightImage`]: per pixel the received light as
//! a complex phasor at the modulation frequency, `sum over paths of
//! a * exp(-i 2 pi f L / c)` with `L` the whole optical path length (camera
//! leg included), plus the total (non-modulated, DC) light. Range, amplitude
//! and intensity come only from demodulating that signal, as the camera does.
//!
//! Each defect sits under `sensor.<name>` with an `enabled` switch. With all
//! defects off (the `ideal` profile) demodulation is exact:
//! `range = c * mod(-arg C, 2 pi) / (4 pi f)`, `amplitude = |C|`,
//! `intensity = DC + ambient`.

use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// Ambient (non-modulated) light added to every pixel.
///
/// | key | unit | default |
/// |---|---|---|
/// | `enabled` | | false |
/// | `level` | amplitude units | 0.0 |
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Ambient {
    pub enabled: bool,
    pub level: f64,
}

/// n x n sub-pixel rays per pixel, summed as phasors (mixed pixels at jump
/// edges come out of this).
///
/// | key | unit | default |
/// |---|---|---|
/// | `enabled` | | false |
/// | `n` | rays per side | 1 |
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Subpixel {
    pub enabled: bool,
    pub n: u32,
}

impl Default for Subpixel {
    fn default() -> Self {
        Subpixel { enabled: false, n: 1 }
    }
}

/// The `[sensor]` table of a camera profile.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct SensorConfig {
    pub ambient: Ambient,
    pub subpixel: Subpixel,
}

impl SensorConfig {
    /// Checks the values; the message names the key.
    pub fn validate(&self) -> Result<(), String> {
        if self.subpixel.n == 0 || self.subpixel.n > 16 {
            return Err(format!(
                "sensor.subpixel.n = {} must be 1..=16",
                self.subpixel.n
            ));
        }
        if !(self.ambient.level.is_finite() && self.ambient.level >= 0.0) {
            return Err(format!(
                "sensor.ambient.level = {} must be >= 0",
                self.ambient.level
            ));
        }
        Ok(())
    }

    /// Sub-pixel rays per side actually used.
    pub fn subpixel_n(&self) -> u32 {
        if self.subpixel.enabled { self.subpixel.n } else { 1 }
    }
}

/// Received light per pixel, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct LightImage {
    pub width: usize,
    pub height: usize,
    /// Real part of the phasor at the modulation frequency.
    pub re: Vec<f64>,
    /// Imaginary part of the phasor.
    pub im: Vec<f64>,
    /// Total received light (the DC term), same units as the phasor.
    pub dc: Vec<f64>,
}

impl LightImage {
    pub fn zeros(width: usize, height: usize) -> Self {
        let n = width * height;
        LightImage {
            width,
            height,
            re: vec![0.0; n],
            im: vec![0.0; n],
            dc: vec![0.0; n],
        }
    }
}

/// What the sensor delivers.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorOutput {
    pub range: Vec<f32>,
    pub amplitude: Vec<f32>,
    pub intensity: Vec<f32>,
}

/// Phase (radians, in `[0, 2 pi)`) of a phasor `re + i im` under the sign
/// convention `C = a * exp(-i phi)`.
pub fn phase_of(re: f64, im: f64) -> f64 {
    (-im).atan2(re).rem_euclid(TAU)
}

/// Range from phase: `c * phi / (4 pi f)`, wrapping at `c / (2 f)`.
pub fn range_of_phase(phi: f64, modulation_hz: f64) -> f64 {
    crate::profile::C * phi / (2.0 * TAU * modulation_hz)
}

/// Phase of a path of optical length `l` (m): `2 pi f l / c`.
pub fn phase_of_path(l: f64, modulation_hz: f64) -> f64 {
    TAU * modulation_hz * l / crate::profile::C
}

/// Demodulates the light image as the configured sensor does. The ideal
/// path: exact phase, amplitude and intensity.
pub fn read_out(cfg: &SensorConfig, modulation_hz: f64, light: &LightImage) -> SensorOutput {
    let n = light.re.len();
    let ambient = if cfg.ambient.enabled { cfg.ambient.level } else { 0.0 };
    let mut out = SensorOutput {
        range: vec![0.0; n],
        amplitude: vec![0.0; n],
        intensity: vec![0.0; n],
    };
    for i in 0..n {
        let (re, im) = (light.re[i], light.im[i]);
        let a = re.hypot(im);
        out.amplitude[i] = a as f32;
        out.intensity[i] = (light.dc[i] + ambient) as f32;
        out.range[i] = if a > 0.0 {
            range_of_phase(phase_of(re, im), modulation_hz) as f32
        } else {
            0.0
        };
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ideal_demodulation_recovers_range_and_wraps() {
        let f = 20e6;
        for d in [0.3, 1.0, 3.0, 7.0, 8.0] {
            let phi = phase_of_path(2.0 * d, f);
            let mut l = LightImage::zeros(1, 1);
            l.re[0] = 0.25 * phi.cos();
            l.im[0] = -0.25 * phi.sin();
            l.dc[0] = 0.25;
            let o = read_out(&SensorConfig::default(), f, &l);
            let amb = crate::profile::C / (2.0 * f);
            let expect = d.rem_euclid(amb);
            assert!((o.range[0] as f64 - expect).abs() < 1e-5, "{d}: {}", o.range[0]);
            assert!((o.amplitude[0] - 0.25).abs() < 1e-7);
        }
    }
}
