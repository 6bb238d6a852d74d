//! The `confidence` channel: a pixel whose reading is wrong for a known
//! reason is flagged, never silently passed on.
//!
//! Flags (bits of [`SensorOutput::flags`](super::SensorOutput)):
//! [`SATURATED`] (a tap reached the full well or the top ADC code: the
//! taps no longer follow the correlation, phase and amplitude are wrong),
//! [`DARK`] (amplitude below `min_amplitude_counts`: the pipe-navigation paper section 4
//! finds that "very dark pixels in the TOF camera gives erroneous ranges"
//! and ignores amplitudes below 500), [`NO_SIGNAL`] (amplitude exactly 0).
//!
//! `confidence = 0` for a flagged pixel; otherwise
//! `min(1, sigma_ref_m / sigma_d)` with `sigma_d` the range noise the noise
//! law predicts from the pixel's own amplitude and offset
//! ([`super::noise`]), or 1 where noise is off. So `confidence > 0` means
//! "valid", and `confidence >= 0.5` means "predicted range noise at most
//! `2 sigma_ref_m`".
//!
//! | key | unit | default | source |
//! |---|---|---|---|
//! | `enabled` | | false | dark gate and noise grading; saturation is always flagged |
//! | `min_amplitude_counts` | counts | 0.0 | |
//! | `sigma_ref_m` | m | 0.01 | range noise that still earns confidence 1 |

use serde::{Deserialize, Serialize};
use tofpipe_core::tomldoc::Limit;

/// A tap saturated (full well or top ADC code).
pub const SATURATED: u8 = 1;
/// Amplitude below the dark threshold.
pub const DARK: u8 = 2;
/// No modulated light at all.
pub const NO_SIGNAL: u8 = 4;

/// Gating and grading of readings; see the module docs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Confidence {
    pub enabled: bool,
    pub min_amplitude_counts: f64,
    pub sigma_ref_m: f64,
}

impl Default for Confidence {
    fn default() -> Self {
        Confidence { enabled: false, min_amplitude_counts: 0.0, sigma_ref_m: 0.01 }
    }
}

impl Confidence {
    /// The range of every number of this table (checked with the rest of
    /// the profile, [`crate::profile::CameraProfile::parse`]).
    pub const LIMITS: &[Limit] = &[
        Limit::new("sensor.confidence.min_amplitude_counts", 0.0, 1000000000.0, "counts"),
        Limit::new("sensor.confidence.sigma_ref_m", 1e-06, 10.0, "m"),
    ];

    /// Flags from the demodulated amplitude (counts) and the saturation
    /// state, and the confidence value from the predicted range noise.
    #[inline]
    pub fn grade(&self, amplitude_counts: f64, saturated: bool, sigma_d: f64) -> (u8, f32) {
        let mut flags = 0u8;
        if saturated {
            flags |= SATURATED;
        }
        if amplitude_counts <= 0.0 {
            flags |= NO_SIGNAL;
        } else if self.enabled && amplitude_counts < self.min_amplitude_counts {
            flags |= DARK;
        }
        if flags != 0 {
            return (flags, 0.0);
        }
        let c = if self.enabled && sigma_d > self.sigma_ref_m { (self.sigma_ref_m / sigma_d) as f32 } else { 1.0 };
        (flags, c)
    }
}
