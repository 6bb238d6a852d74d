//! Image-space gains that depend only on a pixel's viewing direction: lens
//! fall-off (vignetting) and the emitter's radiation pattern.
//!
//! Both are functions of the angle `theta` between a pixel's ray and the
//! optical axis; for a unit ray `cos(theta)` is its `z` component
//! ([`tofpipe_core::camera::CameraModel::pixel_rays`]).
//!
//! * Vignetting, `cos^n(theta)`: the natural fall-off of image irradiance
//!   of a lens is `cos^4` (the cos-fourth law: inverse square to the
//!   aperture, projected aperture area, projected pixel area). It applies
//!   to all light that passes the lens, ambient included.
//! * Emitter pattern, `cos^n(theta)`: the camera's LEDs sit around the
//!   lens, so the light that returns along a pixel's ray left the emitter
//!   in (almost) that ray's direction; its radiant intensity there is
//!   `I0 * cos^n(theta)`. It applies only to the camera's own light (not to
//!   ambient). For indirect light (multipath) this is an approximation: the
//!   first leg of such a path left the emitter in another direction.

use serde::{Deserialize, Serialize};
use tofpipe_core::tomldoc::Limit;

/// Lens fall-off `cos^exponent(theta)`.
///
/// | key | unit | default | source |
/// |---|---|---|---|
/// | `enabled` | | false | |
/// | `exponent` | | 4.0 | cos-fourth law of a thin lens |
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Vignetting {
    pub enabled: bool,
    pub exponent: f64,
}

impl Default for Vignetting {
    fn default() -> Self {
        Vignetting { enabled: false, exponent: 4.0 }
    }
}

/// Emitter radiation pattern `cos^exponent(theta)` (1 on the axis).
///
/// | key | unit | default | source |
/// |---|---|---|---|
/// | `enabled` | | false | |
/// | `exponent` | | 1.0 | Lambertian LED |
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EmitterPattern {
    pub enabled: bool,
    pub exponent: f64,
}

impl Default for EmitterPattern {
    fn default() -> Self {
        EmitterPattern { enabled: false, exponent: 1.0 }
    }
}

impl Vignetting {
    /// The range of every number of this table (checked with the rest of
    /// the profile, [`crate::profile::CameraProfile::parse`]).
    pub const LIMITS: &[Limit] = &[Limit::new("sensor.vignetting.exponent", 0.0, 100.0, "")];
}

impl EmitterPattern {
    /// The range of every number of this table (checked with the rest of
    /// the profile, [`crate::profile::CameraProfile::parse`]).
    pub const LIMITS: &[Limit] = &[Limit::new("sensor.emitter_pattern.exponent", 0.0, 100.0, "")];
}

/// `cos(theta)^n` per pixel from unit rays (a ray behind the camera, which
/// a pinhole model never yields, gets gain 0).
pub fn cos_power_gains(rays_z: &[f64], n: f64) -> Vec<f64> {
    rays_z.iter().map(|&z| z.max(0.0).powf(n)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use tofpipe_core::camera::CameraModel;

    #[test]
    fn cos4_at_the_sr3000_corner_matches_the_field_angle() {
        // Corner pixel (0, 0) of 176 x 144 at fx = fy = 200: tan(theta) =
        // hypot(87.5, 71.5) / 200 (independent of the ray code).
        let cam = CameraModel::centred(176, 144, 0.008, 40e-6);
        let z: Vec<f64> = cam.pixel_rays().iter().map(|r| r.z).collect();
        let g = cos_power_gains(&z, 4.0);
        let theta = (87.5f64.hypot(71.5) / 200.0).atan();
        assert!((g[0] - theta.cos().powi(4)).abs() < 1e-12);
        // Pixel (87, 71) is half a pixel off the axis in x and y.
        let c = 71 * 176 + 87;
        let theta = (0.5f64.hypot(0.5) / 200.0).atan();
        assert!((g[c] - theta.cos().powi(4)).abs() < 1e-12, "{}", g[c]);
    }
}
