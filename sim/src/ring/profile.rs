//! Ring profiles: TOML files that say everything about a simulated
//! laser-ring profiler (the laser-ring paper sections 2-3 and 6): the
//! omnidirectional camera, the laser sheet, the lamp that lights the
//! texture image, the optics and the read-out noise. Profiles shipped with
//! tofpipe (`sim/profiles/asodvs.toml`) are compiled in and found by name;
//! any other is given by path. Any value can be overridden with `--set
//! dotted.key=value` ([`crate::profile::apply_override`]).
//!
//! | key | unit | default (asodvs) | source |
//! |---|---|---|---|
//! | `format`, `version` | | `"tofpipe-ring-profile"`, 1 | |
//! | `camera.*` | | Table 1 | [`OmniCamera`] (core/src/ring/camera.rs) |
//! | `laser.baseline_m` | m | 0.076 | section 6.4 |
//! | `laser.fwhm_m` | m | 0.001 | assumed: FWHM of the sheet's Gaussian cross-profile |
//! | `laser.power_w` | W | 0.05 | assumed: power of the whole 360-degree sheet |
//! | `laser.electrons_per_radiance` | e- / (W m^-2 sr^-1) | 2100 | assumed: the laser camera's exposure |
//! | `lamp.intensity_w_per_sr` | W/sr | 0.5 | assumed: isotropic lamp at the viewpoint |
//! | `lamp.electrons_per_radiance` | e- / (W m^-2 sr^-1) | 2000 | assumed: the texture camera's exposure |
//! | `optics.blur_sigma_px` | px | 0.7 | assumed: Gaussian PSF (0 = none) |
//! | `optics.supersample` | | 4 | n x n stratified samples per pixel near the sheet |
//! | `optics.cutoff_sigmas` | | 4 | the sheet's profile is 0 beyond this many sigma |
//! | `noise.enabled` | | true | shot and read noise |
//! | `noise.quantise` | | true | whole counts, clipped to `[0, 2^bits - 1]` |
//! | `noise.bits` | bit | 8 | assumed (USB camera, section 6.1) |
//! | `noise.electrons_per_count` | e-/count | 40 | assumed |
//! | `noise.read_noise_e` | e- | 10 | assumed |
//! | `robot.radius_m` | m | 0.12 | assumed: the body around the axis; a pose where a wall is closer is refused |
//!
//! Checks: every number finite and in [`LIMITS`] (errors name the file and
//! line, or the `--set` that gave the value); the camera passes
//! [`OmniCamera::validate`]; and the laser plane must be visible in the
//! camera's annulus for some wall radius in
//! [[`MIN_WALL_RADIUS_M`], [`MAX_WALL_RADIUS_M`]] (a sheet the camera cannot
//! see measures nothing): [`RingProfile::visible_radii`].

use crate::error::{Result, SimError, line_of};
use crate::profile::apply_override;
use serde::{Deserialize, Serialize};
use std::path::Path;
use tofpipe_core::ring::camera::OmniCamera;
use tofpipe_core::tomldoc::{FieldError, Limit, TomlDoc, check_limits};

/// Value of the `format` key.
pub const FORMAT: &str = "tofpipe-ring-profile";
/// Schema version this build reads.
pub const VERSION: u32 = 1;

/// Profiles compiled into the binary, by name.
pub const BUILTIN: &[(&str, &str)] = &[("asodvs", include_str!("../../profiles/asodvs.toml"))];

/// Smallest wall radius the visibility check considers (m): a 40 mm pipe,
/// below any robot that carries such a sensor (assumed).
pub const MIN_WALL_RADIUS_M: f64 = 0.02;
/// Largest wall radius the visibility check considers (m): a 10 m tunnel
/// (assumed).
pub const MAX_WALL_RADIUS_M: f64 = 5.0;
/// Samples of the annulus radius in [`RingProfile::visible_radii`]
/// (assumed: the answer is a range, not a precise value).
const VISIBILITY_SAMPLES: usize = 512;

/// The range of every number of a ring profile.
pub const LIMITS: &[Limit] = &[
    Limit::new("version", 1.0, VERSION as f64, ""),
    Limit::new("camera.width", 1.0, 16384.0, "px"),
    Limit::new("camera.height", 1.0, 16384.0, "px"),
    Limit::new("camera.centre[]", -1e5, 1e5, "px"),
    Limit::new("camera.affine[][]", -100.0, 100.0, ""),
    Limit::new("camera.translation[]", -1e5, 1e5, "px"),
    Limit::new("camera.poly[]", -1e9, 1e9, "px^(1-i)"),
    Limit::above("camera.rho_min_px", 0.0, 1e5, "px"),
    Limit::above("camera.rho_max_px", 0.0, 1e5, "px"),
    Limit::new("laser.baseline_m", -1.0, 1.0, "m"),
    Limit::above("laser.fwhm_m", 0.0, 0.1, "m"),
    Limit::new("laser.power_w", 0.0, 100.0, "W"),
    Limit::new("laser.electrons_per_radiance", 0.0, 1e12, "e- per W m^-2 sr^-1"),
    Limit::new("lamp.intensity_w_per_sr", 0.0, 1e4, "W/sr"),
    Limit::new("lamp.electrons_per_radiance", 0.0, 1e12, "e- per W m^-2 sr^-1"),
    Limit::new("optics.blur_sigma_px", 0.0, 20.0, "px"),
    Limit::new("optics.supersample", 1.0, 16.0, ""),
    Limit::new("optics.cutoff_sigmas", 1.0, 20.0, ""),
    Limit::new("noise.bits", 1.0, 24.0, "bit"),
    Limit::above("noise.electrons_per_count", 0.0, 1e9, "e-/count"),
    Limit::new("noise.read_noise_e", 0.0, 1e6, "e-"),
    Limit::new("robot.radius_m", 0.0, 10.0, "m"),
];

/// The laser sheet (the paper's omnidirectional laser generator, section
/// 2.2): the plane z = `baseline_m` of the sensor frame, lit radially from
/// the axis point (0, 0, `baseline_m`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LaserSheet {
    pub baseline_m: f64,
    /// Full width at half maximum of the Gaussian cross-profile (m).
    pub fwhm_m: f64,
    /// Optical power of the whole sheet (W).
    pub power_w: f64,
    /// Electrons per pixel per unit radiance over one exposure of the
    /// laser camera.
    pub electrons_per_radiance: f64,
}

impl LaserSheet {
    /// Standard deviation of the cross-profile: FWHM / (2 sqrt(2 ln 2)).
    pub fn sigma_m(&self) -> f64 {
        self.fwhm_m / (2.0 * (2.0 * std::f64::consts::LN_2).sqrt())
    }
}

/// The lamp at the viewpoint that lights the texture image.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Lamp {
    /// Radiant intensity of an isotropic point source (W/sr).
    pub intensity_w_per_sr: f64,
    /// Electrons per pixel per unit radiance over one exposure of the
    /// texture camera.
    pub electrons_per_radiance: f64,
}

/// Optics of mirror and lens, and the pixel integration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RingOptics {
    /// Standard deviation of the Gaussian PSF (px); 0 for none.
    pub blur_sigma_px: f64,
    /// Stratified sub-samples per pixel side where the sheet may fall.
    pub supersample: u32,
    /// The sheet's profile counts as 0 beyond this many sigma.
    pub cutoff_sigmas: f64,
}

/// Read-out: shot and read noise, quantisation, saturation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RingNoise {
    pub enabled: bool,
    pub quantise: bool,
    pub bits: u32,
    pub electrons_per_count: f64,
    pub read_noise_e: f64,
}

impl RingNoise {
    /// The largest count, 2^bits - 1.
    pub fn full_scale(&self) -> f64 {
        ((1u64 << self.bits.min(52)) - 1) as f64
    }
}

/// A ring profile (module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RingProfile {
    pub format: String,
    pub version: u32,
    pub name: String,
    #[serde(default)]
    pub description: String,
    pub camera: OmniCamera,
    pub laser: LaserSheet,
    pub lamp: Lamp,
    pub optics: RingOptics,
    pub noise: RingNoise,
    pub robot: Robot,
}

/// The robot that carries the sensor, as far as the render needs it: a
/// body that must fit the pipe around the sensor's axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Robot {
    /// Radius of the circle around the axis that the robot's body fills
    /// (m): a pose where a wall comes closer to the axis than this is
    /// refused ([`super::render::RingRenderer::new`]).
    pub radius_m: f64,
}

impl RingProfile {
    /// Loads a built-in profile by name or a profile file by path, applies
    /// `--set` overrides and validates the result.
    pub fn load(name_or_path: &str, sets: &[String]) -> Result<RingProfile> {
        let (text, path) = crate::profile::profile_text(name_or_path, BUILTIN, "ring profile")?;
        Self::parse(&text, &path, sets)
    }

    /// Parses profile text; errors name `path` and the line (or the `--set`).
    pub fn parse(text: &str, path: &Path, sets: &[String]) -> Result<RingProfile> {
        let input_err = |e: toml::de::Error| SimError::Input {
            path: path.to_path_buf(),
            line: e.span().map(|s| line_of(text, s.start)),
            message: e.message().trim().to_string(),
        };
        let mut table: toml::Table = toml::from_str(text).map_err(input_err)?;
        // Format and version before the schema: another file need not have it.
        let line = |field: &str| TomlDoc::parse(text).and_then(|d| d.line_of(field));
        match table.get("format").and_then(|v| v.as_str()) {
            Some(FORMAT) => {}
            other => {
                return Err(SimError::Input {
                    path: path.to_path_buf(),
                    line: line("format"),
                    message: format!(
                        "format: {}: expected \"{FORMAT}\" (not a ring profile)",
                        other.map_or("missing".into(), |f| format!("{f:?}"))
                    ),
                });
            }
        }
        match table.get("version").and_then(|v| v.as_integer()) {
            Some(v) if (1..=VERSION as i64).contains(&v) => {}
            v => {
                return Err(SimError::Input {
                    path: path.to_path_buf(),
                    line: line("version"),
                    message: format!(
                        "version: {}: this build reads ring profile version 1 to {VERSION}",
                        v.map_or("missing or not a whole number".into(), |v| v.to_string())
                    ),
                });
            }
        }
        for s in sets {
            apply_override(&mut table, s)?;
        }
        let profile: RingProfile = if sets.is_empty() {
            toml::from_str(text).map_err(input_err)?
        } else {
            table.try_into().map_err(|e: toml::de::Error| SimError::Input {
                path: path.to_path_buf(),
                line: None,
                message: format!("after --set overrides: {}", e.message().trim()),
            })?
        };
        profile.validate().map_err(|e| {
            let from_set =
                |s: &&String| s.split_once('=').is_some_and(|(k, _)| e.field.starts_with(k.trim()) || k.trim().starts_with(&e.field));
            match sets.iter().rev().find(from_set) {
                Some(s) => SimError::Override { assignment: s.clone(), message: e.to_string() },
                None => SimError::Input { path: path.to_path_buf(), line: line(&e.field), message: e.to_string() },
            }
        })?;
        Ok(profile)
    }

    /// Every value in range ([`LIMITS`]), the camera valid, and the sheet
    /// visible in the annulus (module docs).
    pub fn validate(&self) -> std::result::Result<(), FieldError> {
        let table = toml::Table::try_from(self).map_err(|e| FieldError::new("profile", e.to_string()))?;
        check_limits(&table, LIMITS)?;
        if self.laser.baseline_m == 0.0 {
            return Err(FieldError::new(
                "laser.baseline_m",
                "0 puts the sheet through the viewpoint, where it is seen edge-on; give the distance (m) of the sheet ahead (+) or behind (-)",
            ));
        }
        self.camera.validate().map_err(|e| FieldError::new("camera", e.to_string()))?;
        if self.visible_radii().is_none() {
            return Err(FieldError::new(
                "laser.baseline_m",
                format!(
                    "{} m: the laser plane is not seen in the camera's annulus for any wall radius from {MIN_WALL_RADIUS_M} to {MAX_WALL_RADIUS_M} m",
                    self.laser.baseline_m
                ),
            ));
        }
        Ok(())
    }

    /// The wall radii (m, within [`MIN_WALL_RADIUS_M`, `MAX_WALL_RADIUS_M`])
    /// at which the laser plane is seen in the annulus: a wall at radius R
    /// meets the plane at elevation atan(baseline / R) from the viewpoint,
    /// seen where the ray's `z / |xy|` equals `baseline / R`. `None` if no
    /// such radius is seen.
    pub fn visible_radii(&self) -> Option<(f64, f64)> {
        let cam = &self.camera;
        let b = self.laser.baseline_m;
        let mut range: Option<(f64, f64)> = None;
        for k in 0..=VISIBILITY_SAMPLES {
            let rho = cam.rho_min_px + (cam.rho_max_px - cam.rho_min_px) * k as f64 / VISIBILITY_SAMPLES as f64;
            let f = cam.f(rho);
            // z / |xy| = f / rho = b / R  =>  R = b rho / f (same sign as b).
            if f == 0.0 || f.signum() != b.signum() {
                continue;
            }
            let r = b * rho / f;
            if (MIN_WALL_RADIUS_M..=MAX_WALL_RADIUS_M).contains(&r) {
                range = Some(range.map_or((r, r), |(lo, hi)| (lo.min(r), hi.max(r))));
            }
        }
        range
    }

    /// The effective profile as JSON (stored in `dataset.json`).
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::to_value(self).unwrap_or(serde_json::Value::Null)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn asodvs_is_table_1_and_sees_a_40_cm_pipe() {
        let p = RingProfile::load("asodvs", &[]).unwrap();
        assert_eq!(p.camera, OmniCamera::asodvs());
        assert_eq!(p.laser.baseline_m, 0.076);
        // FWHM 1 mm -> sigma = 1 / 2.35482 mm.
        assert!((p.laser.sigma_m() - 0.000_424_661).abs() < 1e-9);
        // rho in [120, 340] px: f(340) = 155.67, R = 0.076 * 340 / 155.67 = 0.166 m;
        // f -> 0 at 218.9 px: R grows beyond MAX_WALL_RADIUS_M.
        let (lo, hi) = p.visible_radii().unwrap();
        assert!((lo - 0.076 * 340.0 / (-110.21 + 0.0023 * 340.0 * 340.0)).abs() < 1e-3, "{lo}");
        assert!((hi - MAX_WALL_RADIUS_M).abs() < 0.5, "{hi}");
    }

    #[test]
    fn every_number_has_a_range() {
        let p = RingProfile::load("asodvs", &[]).unwrap();
        let t = toml::Table::try_from(&p).unwrap();
        assert!(
            tofpipe_core::tomldoc::unlimited_fields(&t, LIMITS).is_empty(),
            "{:?}",
            tofpipe_core::tomldoc::unlimited_fields(&t, LIMITS)
        );
    }

    #[test]
    fn bad_input_names_file_line_field_or_set() {
        let text = include_str!("../../profiles/asodvs.toml");
        let bad = text.replace("fwhm_m = 0.001 ", "fwhm_m = -0.001 ");
        let line = bad.lines().position(|l| l.starts_with("fwhm_m = -0.001")).unwrap() + 1;
        let e = RingProfile::parse(&bad, Path::new("r.toml"), &[]).unwrap_err().to_string();
        assert!(e.starts_with(&format!("r.toml:{line}: laser.fwhm_m: -0.001 is out of range")), "{e}");
        let bad = text.replace("[optics]", "[optics]\nfocus = 1");
        let e = RingProfile::parse(&bad, Path::new("r.toml"), &[]).unwrap_err().to_string();
        assert!(e.contains("r.toml:") && e.contains("focus"), "{e}");
        let e = RingProfile::parse(&text.replace("tofpipe-ring-profile", "tofpipe-profile"), Path::new("r.toml"), &[]).unwrap_err();
        assert!(e.to_string().starts_with("r.toml:7: format: \"tofpipe-profile\": expected"), "{e}");
        let e = RingProfile::parse(&text.replace("version = 1", "version = 2"), Path::new("r.toml"), &[]).unwrap_err();
        assert!(e.to_string().starts_with("r.toml:8: version: 2"), "{e}");
        let e = RingProfile::load("asodvs", &["noise.bits=30".into()]).unwrap_err().to_string();
        assert_eq!(e, "--set noise.bits=30: noise.bits: 30 is out of range; valid: [1, 24] bit");
        let e = RingProfile::load("asodvs", &["laser.fwhm=1".into()]).unwrap_err().to_string();
        assert!(e.contains("fwhm"), "{e}");
        let e = RingProfile::load("nope", &[]).unwrap_err().to_string();
        assert!(e.contains("asodvs"), "{e}");
    }

    #[test]
    fn a_sheet_the_camera_cannot_see_is_refused() {
        // Behind the viewpoint the annulus's backward rays reach alpha = 122.7
        // degrees (rho = 120 px): z / |xy| >= -0.64, so a sheet 1 m behind is
        // seen only on walls beyond 1.55 m; 0.5 m behind only beyond 0.78 m.
        // A sheet 1 m behind with walls of at most 5 m is seen; make the
        // annulus forward-only (rho_min above the 218.9 px of f = 0) instead.
        let e = RingProfile::load("asodvs", &["laser.baseline_m=-0.076".into(), "camera.rho_min_px=230".into()]).unwrap_err().to_string();
        assert!(e.contains("laser plane is not seen"), "{e}");
        let e = RingProfile::load("asodvs", &["laser.baseline_m=0".into()]).unwrap_err().to_string();
        assert!(e.contains("edge-on"), "{e}");
        let p = RingProfile::load("asodvs", &["laser.baseline_m=0.1".into()]).unwrap();
        assert_eq!(p.laser.baseline_m, 0.1);
    }
}
