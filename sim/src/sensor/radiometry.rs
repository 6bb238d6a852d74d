//! Radiometry: how the renderer's light (amplitude units) becomes
//! photo-electrons in the four correlation taps, and how electrons become
//! the counts the camera reports; plus ambient (non-modulated) light.
//!
//! The renderer's amplitude is `albedo * I0 * cos(theta) / d^2` with
//! `I0 = emitter.intensity` (see [`crate::profile`]); its DC term is the
//! total returned light in the same units. Per tap, over one tap's
//! integration time `T`:
//!
//! ```text
//! B = R * T * (DC + ambient)         offset of the tap, electrons
//! A = R * T * m * |C|                correlation amplitude of the tap, electrons
//! counts = electrons / e_per_count   what the ADC reports
//! ```
//!
//! `R` = `electrons_per_unit_s`, `m` = `demodulation_contrast` (the ratio
//! of the tap's correlation amplitude to its offset for fully modulated
//! light: a 50 % duty sampling window alone gives 2/pi, pixel losses lower
//! it). The `amplitude` channel is `A / e_per_count`, the `intensity`
//! channel is `B / e_per_count`. The ideal camera has every factor 1, so
//! counts equal amplitude units and the ideal read-out is the exact
//! demodulation of the renderer's phasor.
//!
//! | key | unit | default (ideal) | meaning |
//! |---|---|---|---|
//! | `electrons_per_unit_s` | e- / (amplitude unit * s) | 1.0 | responsivity `R` of one tap |
//! | `integration_time_s` | s | 1.0 | integration time `T` of one tap |
//! | `demodulation_contrast` | | 1.0 | `m`, in (0, 1] |
//! | `electrons_per_count` | e- / count | 1.0 | conversion gain of the read-out chain |

use serde::{Deserialize, Serialize};
use tofpipe_core::tomldoc::Limit;

/// Light to electrons to counts; see the module table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Radiometry {
    pub electrons_per_unit_s: f64,
    pub integration_time_s: f64,
    pub demodulation_contrast: f64,
    pub electrons_per_count: f64,
}

impl Default for Radiometry {
    fn default() -> Self {
        Radiometry { electrons_per_unit_s: 1.0, integration_time_s: 1.0, demodulation_contrast: 1.0, electrons_per_count: 1.0 }
    }
}

impl Radiometry {
    /// Electrons of tap offset per amplitude unit of DC light: `R * T`.
    pub fn electrons_per_unit(&self) -> f64 {
        self.electrons_per_unit_s * self.integration_time_s
    }

    /// The range of every number of this table (checked with the rest of
    /// the profile, [`crate::profile::CameraProfile::parse`]).
    pub const LIMITS: &[Limit] = &[
        Limit::new("sensor.radiometry.electrons_per_unit_s", 1e-06, 1000000000000000.0, "e-/(unit s)"),
        Limit::new("sensor.radiometry.integration_time_s", 1e-07, 10.0, "s"),
        Limit::new("sensor.radiometry.electrons_per_count", 1e-06, 1000000000.0, "e-/count"),
        Limit::new("sensor.radiometry.demodulation_contrast", 1e-06, 1.0, ""),
    ];
}

/// Ambient (non-modulated) light added to every pixel's DC term before the
/// lens (so it is vignetted and scattered like the camera's own light). It
/// raises the tap offset `B` and so the shot noise, never the amplitude.
///
/// | key | unit | default | source |
/// |---|---|---|---|
/// | `enabled` | | false | |
/// | `level` | amplitude units | 0.0 | a pipe is dark: the camera's own light is the only light |
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Ambient {
    pub enabled: bool,
    pub level: f64,
}

impl Ambient {
    /// The ambient level actually added.
    pub fn level(&self) -> f64 {
        if self.enabled { self.level } else { 0.0 }
    }

    /// The range of every number of this table (checked with the rest of
    /// the profile, [`crate::profile::CameraProfile::parse`]).
    pub const LIMITS: &[Limit] = &[Limit::new("sensor.ambient.level", 0.0, 1000000.0, "amplitude units")];
}
