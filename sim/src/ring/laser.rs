//! The laser sheet's light on a surface: the radiance a Lambertian wall
//! sends back where the omnidirectional laser generator's sheet (the
//! laser-ring paper section 2.2: a circular laser and a conical mirror
//! that spread one plane of light across the pipe) meets it.
//!
//! In the sensor frame the sheet is the plane `z = b` (`b` = the
//! baseline, section 6.4), lit radially from the axis point `o = (0, 0, b)`.
//! At a surface point `p` with unit normal `n`, albedo `a`:
//!
//! * `rho = |(p - o)_xy|` is the distance from `o` in the plane: a sheet of
//!   power `P` spread over the full circle carries `P / (2 pi rho)` per unit
//!   length across the sheet's thickness (a sheet spreads in one
//!   dimension, so its irradiance falls as `1 / rho`, not `1 / rho^2`);
//! * across the plane the power is Gaussian in `dz = (p - o)_z` with
//!   standard deviation `sigma` (the profile's FWHM / 2.3548), normalised
//!   to unit integral: `g(dz) = exp(-dz^2 / (2 sigma^2)) / (sqrt(2 pi) sigma)`;
//!   the sheet's thickness is taken constant with distance (no divergence:
//!   assumed);
//! * the irradiance on the surface is `E = P / (2 pi rho) g(dz) cos(i)`, `i`
//!   the angle between the light's direction `(p - o) / |p - o|` and the
//!   surface normal, and the Lambertian radiance `L = a E / pi`.
//!
//! Whether `p` sees `o` (the shadow ray) is the renderer's test; these
//! functions give the unshadowed radiance.

use super::profile::LaserSheet;
use glam::DVec3;

/// The sheet's geometry and power, prepared for many evaluations.
#[derive(Debug, Clone, Copy)]
pub struct Sheet {
    /// Axis point of the sheet, sensor frame.
    pub origin: DVec3,
    pub sigma_m: f64,
    /// `dz` beyond which the profile is taken as 0 (m).
    pub cutoff_m: f64,
    pub power_w: f64,
}

impl Sheet {
    pub fn new(laser: &LaserSheet, cutoff_sigmas: f64) -> Sheet {
        let sigma_m = laser.sigma_m();
        Sheet { origin: DVec3::new(0.0, 0.0, laser.baseline_m), sigma_m, cutoff_m: cutoff_sigmas * sigma_m, power_w: laser.power_w }
    }

    /// The normalised cross-profile `g(dz)` (1/m); 0 beyond the cutoff.
    pub fn profile(&self, dz: f64) -> f64 {
        if dz.abs() > self.cutoff_m {
            return 0.0;
        }
        let s = self.sigma_m;
        (-0.5 * (dz / s) * (dz / s)).exp() / ((2.0 * std::f64::consts::PI).sqrt() * s)
    }

    /// Unshadowed radiance (W m^-2 sr^-1) of a Lambertian point `p`
    /// (sensor frame) with unit normal `n` (either side) and albedo `a`.
    pub fn radiance(&self, p: DVec3, n: DVec3, albedo: f64) -> f64 {
        let v = p - self.origin;
        let g = self.profile(v.z);
        if g == 0.0 {
            return 0.0;
        }
        let rho = v.x.hypot(v.y);
        let dist = v.length();
        if rho <= 0.0 || dist <= 0.0 {
            return 0.0;
        }
        // The light travels along v; it lights the side of the surface that
        // faces o, which for a normal facing the camera is -v . n > 0.
        let cos_i = (-v.dot(n) / dist).max(0.0);
        let e = self.power_w / (2.0 * std::f64::consts::PI * rho) * g * cos_i;
        albedo * e / std::f64::consts::PI
    }

    /// Whether `p` (sensor frame) can be lit at all: within the cutoff of
    /// the plane.
    pub fn near(&self, p: DVec3) -> bool {
        (p.z - self.origin.z).abs() <= self.cutoff_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sheet() -> Sheet {
        Sheet::new(&LaserSheet { baseline_m: 0.076, fwhm_m: 0.001, power_w: 0.05, electrons_per_radiance: 1.0 }, 4.0)
    }

    #[test]
    fn profile_integrates_to_one_and_has_the_fwhm() {
        let s = sheet();
        // Trapezoid over +-cutoff: 1 - erfc(4 / sqrt 2) = 1 - 6.3e-5.
        let n = 20_000;
        let h = 2.0 * s.cutoff_m / n as f64;
        let sum: f64 = (0..=n).map(|k| s.profile(-s.cutoff_m + k as f64 * h) * if k == 0 || k == n { 0.5 } else { 1.0 }).sum::<f64>() * h;
        assert!((sum - (1.0 - 6.334e-5)).abs() < 1e-6, "{sum}");
        // Half maximum at +-FWHM / 2.
        let r = s.profile(0.0005) / s.profile(0.0);
        assert!((r - 0.5).abs() < 1e-12, "{r}");
    }

    #[test]
    fn white_wall_facing_the_sheet_at_0_3_m() {
        let s = sheet();
        // p on the plane at rho = 0.3, normal towards o: E = P / (2 pi 0.3) g(0).
        let p = DVec3::new(0.3, 0.0, 0.076);
        let g0 = 1.0 / ((2.0 * std::f64::consts::PI).sqrt() * s.sigma_m);
        let want = 0.05 / (2.0 * std::f64::consts::PI * 0.3) * g0 / std::f64::consts::PI;
        assert!((s.radiance(p, DVec3::new(-1.0, 0.0, 0.0), 1.0) - want).abs() < 1e-12 * want);
        // Tilted 60 degrees: half. Facing away: nothing.
        let n = DVec3::new(-0.5, 0.0, 3f64.sqrt() / 2.0);
        assert!((s.radiance(p, n, 1.0) - 0.5 * want).abs() < 1e-12 * want);
        assert_eq!(s.radiance(p, DVec3::X, 1.0), 0.0);
        // 1 / rho in the plane.
        let far = s.radiance(DVec3::new(0.6, 0.0, 0.076), DVec3::new(-1.0, 0.0, 0.0), 1.0);
        assert!((far - 0.5 * want).abs() < 1e-12 * want);
    }
}
