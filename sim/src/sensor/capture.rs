//! Settings of the sensor that the renderer carries out while it
//! accumulates the light image: sub-pixel rays (mixed pixels), multipath
//! bounces and motion during the integration. The sensor model itself does
//! not read them, except that with `motion` the renderer hands it one
//! light image per tap ([`super::Sensor::read_out_taps`]).

use serde::{Deserialize, Serialize};
use tofpipe_core::tomldoc::Limit;

/// n x n sub-pixel rays per pixel, summed as phasors (mixed pixels at jump
/// edges come out of this).
///
/// With `adaptive`, the renderer first traces every pixel's centre ray and
/// supersamples only the pixels at an edge: those whose centre hit or one of
/// their four neighbours' differs in surface (or in hit / miss), or whose
/// range bends by more than [`ADAPTIVE_BEND`] of itself between the
/// neighbours (a jump within one surface). A pixel elsewhere sees one smooth
/// surface and takes its centre ray's light and direct range, the midpoint rule of the same
/// pixel-area integral whose composite form the n x n grid is (their
/// difference: `tests/tests/mixed_pixels.rs`). Features smaller than a pixel
/// that no centre ray hits are missed.
///
/// | key | unit | default |
/// |---|---|---|
/// | `enabled` | | false |
/// | `n` | rays per side | 1 |
/// | `adaptive` | | false |
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Subpixel {
    pub enabled: bool,
    pub n: u32,
    pub adaptive: bool,
}

/// Relative second difference of the centre ranges, `|t_l - 2 t + t_r| / t`
/// (and the same up-down), above which `adaptive` supersamples a pixel
/// whose neighbours hit the same surface. A wall seen at grazing incidence
/// bends by under 1e-3 per pixel in the pipe scenes; a jump of a centimetre
/// at 3 m is 3e-3.
pub const ADAPTIVE_BEND: f64 = 2e-3;

impl Default for Subpixel {
    fn default() -> Self {
        Subpixel { enabled: false, n: 1, adaptive: false }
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
    /// The range of every number of this table (checked with the rest of
    /// the profile, [`crate::profile::CameraProfile::parse`]).
    pub const LIMITS: &[Limit] = &[Limit::new("sensor.subpixel.n", 1.0, 16.0, "rays per side")];
}

impl Multipath {
    /// The range of every number of this table (checked with the rest of
    /// the profile, [`crate::profile::CameraProfile::parse`]).
    pub const LIMITS: &[Limit] =
        &[Limit::new("sensor.multipath.bounces", 0.0, 16.0, ""), Limit::new("sensor.multipath.samples", 1.0, 65536.0, "per pixel")];
}

impl Motion {
    /// The range of every number of this table (checked with the rest of
    /// the profile, [`crate::profile::CameraProfile::parse`]).
    pub const LIMITS: &[Limit] = &[Limit::new("sensor.motion.tap_spacing_s", 0.0, 1.0, "s")];
}
