//! The sensor model: how the light that reaches each pixel becomes the
//! camera's `range`, `amplitude`, `intensity` and `confidence`.
//!
//! The renderer hands over a [`LightImage`]: per pixel the received light as
//! a complex phasor at the modulation frequency, `sum over paths of
//! a * exp(-i 2 pi f L / c)` with `L` the whole optical path length (camera
//! leg included), plus the total (non-modulated, DC) light. Range, amplitude
//! and intensity come only from demodulating that signal, as the camera does.
//!
//! The chain, one concept per file, in the order the light meets it:
//!
//! 1. [`vignetting`]: emitter radiation pattern (own light) and, after
//!    [`radiometry`]'s ambient light is added, lens fall-off;
//! 2. [`psf`]: scattering in the lens and sensor (the pipe-navigation paper eq. 1);
//! 3. [`fpn`]: per-pixel response gain and range offset;
//! 4. [`radiometry`]: light to electrons, the tap offset `B` and amplitude `A`;
//! 5. [`taps`]: the four correlation samples, with the harmonics that cause
//!    wiggling;
//! 6. [`noise`]: shot and read noise, full-well saturation, ADC;
//! 7. [`taps`] again: demodulation; [`confidence`]: flags and grading.
//!
//! [`capture`] holds the settings the renderer carries out (sub-pixel rays,
//! multipath, motion). Each defect sits under `sensor.<name>` with an
//! `enabled` switch. With all defects off (the `ideal` profile, and
//! `SensorConfig::default()`) demodulation is exact:
//! `range = c * mod(-arg C, 2 pi) / (4 pi f)`, `amplitude = |C|`,
//! `intensity = DC + ambient`. The model, its equations and the noise-law
//! derivation are written up in `sim/SENSOR.md`.
//!
//! | key | meaning |
//! |---|---|
//! | `sensor.radiometry.*` | light -> electrons -> counts ([`radiometry::Radiometry`]) |
//! | `sensor.ambient.*` | ambient light ([`radiometry::Ambient`]) |
//! | `sensor.emitter_pattern.*` | emitter `cos^n` ([`vignetting::EmitterPattern`]) |
//! | `sensor.vignetting.*` | lens fall-off `cos^n` ([`vignetting::Vignetting`]) |
//! | `sensor.psf.*` | PSF scattering ([`psf::Psf`]) |
//! | `sensor.fpn.*` | fixed-pattern offsets and gains ([`fpn::Fpn`]) |
//! | `sensor.wiggling.*` | correlation harmonics ([`taps::Wiggling`]) |
//! | `sensor.noise.*` | shot and read noise ([`noise::Noise`]) |
//! | `sensor.saturation.*` | full well ([`noise::Saturation`]) |
//! | `sensor.quantization.*` | ADC ([`noise::Quantization`]) |
//! | `sensor.confidence.*` | dark gate, grading ([`confidence::Confidence`]) |
//! | `sensor.subpixel.*`, `sensor.multipath.*`, `sensor.motion.*` | renderer side ([`capture`]) |
//! | `sensor.write_taps` | also deliver the four taps (counts) as channels `tap0..tap3` |

pub mod capture;
pub mod confidence;
pub mod fpn;
pub mod noise;
pub mod psf;
pub mod radiometry;
mod readout;
pub mod taps;
#[cfg(test)]
mod tests;
pub mod trig;
pub mod vignetting;

pub use capture::{Motion, Multipath, Subpixel};
pub use confidence::Confidence;
pub use fpn::Fpn;
pub use noise::{Noise, Quantization, Saturation};
pub use psf::Psf;
pub use radiometry::{Ambient, Radiometry};
pub use readout::{Sensor, read_out};
pub use taps::Wiggling;
pub use vignetting::{EmitterPattern, Vignetting};

use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;
use tofpipe_core::tomldoc::{FieldError, Limit};

/// The `[sensor]` table of a camera profile. `Default` is the ideal camera:
/// every defect off, every radiometric factor 1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct SensorConfig {
    pub radiometry: Radiometry,
    pub ambient: Ambient,
    pub emitter_pattern: EmitterPattern,
    pub vignetting: Vignetting,
    pub psf: Psf,
    pub fpn: Fpn,
    pub wiggling: Wiggling,
    pub noise: Noise,
    pub saturation: Saturation,
    pub quantization: Quantization,
    pub confidence: Confidence,
    pub subpixel: Subpixel,
    pub multipath: Multipath,
    pub motion: Motion,
    pub write_taps: bool,
}

impl SensorConfig {
    /// The range of every number of the `[sensor]` table, stage by stage
    /// (each stage's file holds its own).
    pub const LIMITS: &[&[Limit]] = &[
        Radiometry::LIMITS,
        Ambient::LIMITS,
        EmitterPattern::LIMITS,
        Vignetting::LIMITS,
        Psf::LIMITS,
        Fpn::LIMITS,
        Wiggling::LIMITS,
        Noise::LIMITS,
        Saturation::LIMITS,
        Quantization::LIMITS,
        Confidence::LIMITS,
        Subpixel::LIMITS,
        Multipath::LIMITS,
        Motion::LIMITS,
    ];

    /// The checks between fields (ranges are [`SensorConfig::LIMITS`]).
    pub fn validate(&self) -> Result<(), FieldError> {
        self.psf.validate()
    }

    /// Sub-pixel rays per side actually used.
    pub fn subpixel_n(&self) -> u32 {
        if self.subpixel.enabled { self.subpixel.n } else { 1 }
    }

    /// True when some defect acts on the taps themselves, so demodulation
    /// must go through noisy, clipped or distorted taps rather than the
    /// phasor's exact phase.
    pub fn tap_defects(&self) -> bool {
        self.noise.enabled || self.saturation.enabled || self.quantization.enabled || self.wiggling.enabled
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
        LightImage { width, height, re: vec![0.0; n], im: vec![0.0; n], dc: vec![0.0; n] }
    }
}

/// What the sensor delivers, per pixel, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorOutput {
    /// Radial range, metres, in `[0, c / (2 f))`.
    pub range: Vec<f32>,
    /// Demodulated amplitude `A`, counts.
    pub amplitude: Vec<f32>,
    /// Tap offset `B` (mean of the taps), counts.
    pub intensity: Vec<f32>,
    /// 0 for a flagged pixel, else `min(1, sigma_ref / sigma_predicted)`
    /// ([`confidence`]).
    pub confidence: Vec<f32>,
    /// Bits [`confidence::SATURATED`], [`confidence::DARK`],
    /// [`confidence::NO_SIGNAL`].
    pub flags: Vec<u8>,
    /// The four taps in counts, when `sensor.write_taps` is set.
    pub taps: Option<[Vec<f32>; 4]>,
    /// Conversion gain of the read-out, electrons per count.
    pub electrons_per_count: f64,
}

/// Phase (radians, in `[0, 2 pi)`) of a phasor `re + i im` under the sign
/// convention `C = a * exp(-i phi)`.
#[inline]
pub fn phase_of(re: f64, im: f64) -> f64 {
    wrap_phase(trig::atan2(-im, re))
}

/// `p mod 2 pi` for `p` in `[-pi, pi]` (an `atan2` result): the same value
/// as `p.rem_euclid(2 pi)` without the division.
#[inline]
pub fn wrap_phase(p: f64) -> f64 {
    if p < 0.0 { p + TAU } else { p }
}

/// Range from phase: `c * phi / (4 pi f)`, wrapping at `c / (2 f)`.
#[inline]
pub fn range_of_phase(phi: f64, modulation_hz: f64) -> f64 {
    crate::profile::C * phi / (2.0 * TAU * modulation_hz)
}

/// The unit phasor `exp(-i 2 pi f l / c)` of a path of optical length `l`
/// (m), as `(re, im)`.
#[inline]
pub fn phasor_of_path(l: f64, modulation_hz: f64) -> (f64, f64) {
    let (s, c) = trig::sin_cos_turns(modulation_hz * l / crate::profile::C);
    (c, -s)
}

/// Phase of a path of optical length `l` (m): `2 pi f l / c`.
pub fn phase_of_path(l: f64, modulation_hz: f64) -> f64 {
    TAU * modulation_hz * l / crate::profile::C
}
