//! Settings of the sensor that the renderer carries out while it
//! accumulates the light image: sub-pixel rays (mixed pixels), multipath
//! bounces and motion during the integration. The sensor model itself does
//! not read them, except that with `motion` the renderer hands it one
//! light image per tap ([`super::Sensor::read_out_taps`]).

use serde::{Deserialize, Serialize};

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

/// Diffuse interreflection (multipath). `bounces` indirect bounces
/// (Mitsuba's `max_depth = bounces + 2`), `samples` indirect samples per
/// pixel.
///
/// | key | unit | default |
/// |---|---|---|
/// | `enabled` | | false |
/// | `bounces` | | 1 |
/// | `samples` | per pixel | 16 |
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Multipath {
    pub enabled: bool,
    pub bounces: u32,
    pub samples: u32,
}

impl Default for Multipath {
    fn default() -> Self {
        Multipath { enabled: false, bounces: 1, samples: 16 }
    }
}

impl Multipath {
    /// Indirect bounces actually rendered (0 = off).
    pub fn bounces(&self) -> u32 {
        if self.enabled { self.bounces } else { 0 }
    }
}

/// Motion during the integration: the four taps are integrated one after
/// another, tap `k` starting `k * tap_spacing_s` after tap 0, while the
/// camera moves along its trajectory.
///
/// | key | unit | default |
/// |---|---|---|
/// | `enabled` | | false |
/// | `tap_spacing_s` | s | 0.0 |
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Motion {
    pub enabled: bool,
    pub tap_spacing_s: f64,
}

impl Subpixel {
    pub fn validate(&self) -> Result<(), String> {
        if self.n == 0 || self.n > 16 {
            return Err(format!("sensor.subpixel.n = {} must be 1..=16", self.n));
        }
        Ok(())
    }
}

impl Multipath {
    pub fn validate(&self) -> Result<(), String> {
        if self.bounces > 16 {
            return Err(format!("sensor.multipath.bounces = {} must be 0..=16", self.bounces));
        }
        if self.samples == 0 {
            return Err("sensor.multipath.samples = 0 must be at least 1".into());
        }
        Ok(())
    }
}

impl Motion {
    pub fn validate(&self) -> Result<(), String> {
        if !(self.tap_spacing_s.is_finite() && self.tap_spacing_s >= 0.0) {
            return Err(format!(
                "sensor.motion.tap_spacing_s = {} must be >= 0",
                self.tap_spacing_s
            ));
        }
        Ok(())
    }
}
