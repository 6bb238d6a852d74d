//! Camera profiles: TOML files that say everything about a camera: optics,
//! modulation, emitter and the sensor model with each defect under
//! `sensor.<name>`. Profiles shipped with tofpipe (`sim/profiles/*.toml`) are
//! compiled in and found by name; any other profile is given by path.
//! Any value can be overridden with `--set dotted.key=value` (the value is
//! parsed as a TOML value; a bare word that is not valid TOML is a string).
//!
//! | key | unit | meaning |
//! |---|---|---|
//! | `name` | | profile name |
//! | `optics.width`, `optics.height` | px | image size |
//! | `optics.focal_length_m` | m | lens focal length |
//! | `optics.pixel_pitch_m` | m | pixel pitch; fx = fy = focal / pitch |
//! | `optics.cx`, `optics.cy` | px | principal point (default: centre, (W-1)/2) |
//! | `optics.distortion.{k1,k2,k3,p1,p2}` | | Brown-Conrady (OpenCV) |
//! | `modulation_hz` | Hz | modulation frequency; ambiguity range c / (2 f) |
//! | `emitter.intensity` | amplitude units | I0: a Lambertian surface of albedo 1 facing the camera at 1 m reads amplitude I0 |
//! | `sensor.*` | | the sensor model, see [`crate::sensor`] |
//!
//! Every number must be finite and within the range of its field:
//! [`LIMITS`] for the keys above, each sensor stage's `LIMITS` for its own
//! (`tofpipe limits` prints them all, `docs/limits.md`). Out-of-range values are
//! errors naming the file and line, or the `--set` that gave them.

use crate::error::{Result, SimError, line_of};
use crate::sensor::SensorConfig;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use tofpipe_core::camera::{CameraModel, Distortion, MAX_RENDER_SIDE};
use tofpipe_core::tomldoc::{FieldError, Limit, TomlDoc, check_limits};

/// Speed of light in vacuum, m/s.
pub const C: f64 = 299_792_458.0;

/// The range of every number outside `[sensor]` (the sensor stages hold
/// theirs, [`SensorConfig::LIMITS`]).
pub const LIMITS: &[Limit] = &[
    Limit::new("modulation_hz", 1e5, 1e9, "Hz"),
    Limit::new("emitter.intensity", 1e-9, 1e9, "amplitude units"),
    Limit::new("optics.width", 1.0, MAX_RENDER_SIDE as f64, "px"),
    Limit::new("optics.height", 1.0, MAX_RENDER_SIDE as f64, "px"),
    Limit::new("optics.focal_length_m", 1e-4, 1.0, "m"),
    Limit::new("optics.pixel_pitch_m", 1e-7, 1e-3, "m"),
    Limit::new("optics.cx", -1e4, 1e4, "px"),
    Limit::new("optics.cy", -1e4, 1e4, "px"),
    Limit::new("optics.distortion.k1", -10.0, 10.0, ""),
    Limit::new("optics.distortion.k2", -10.0, 10.0, ""),
    Limit::new("optics.distortion.k3", -10.0, 10.0, ""),
    Limit::new("optics.distortion.p1", -1.0, 1.0, ""),
    Limit::new("optics.distortion.p2", -1.0, 1.0, ""),
];

/// Profiles compiled into the binary, by name.
pub const BUILTIN: &[(&str, &str)] = &[
    ("ideal", include_str!("../profiles/ideal.toml")),
    ("sr3000", include_str!("../profiles/sr3000.toml")),
    ("sr4000", include_str!("../profiles/sr4000.toml")),
    ("mlx75027", include_str!("../profiles/mlx75027.toml")),
];

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Optics {
    pub width: usize,
    pub height: usize,
    pub focal_length_m: f64,
    pub pixel_pitch_m: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cx: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cy: Option<f64>,
    #[serde(default)]
    pub distortion: Distortion,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Emitter {
    /// I0 of the radiometry: amplitude = albedo * I0 * cos(theta) / d^2.
    pub intensity: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraProfile {
    pub name: String,
    #[serde(default)]
    pub description: String,
    pub optics: Optics,
    pub modulation_hz: f64,
    pub emitter: Emitter,
    #[serde(default)]
    pub sensor: SensorConfig,
}

/// The text of a profile given as a built-in name (one of `builtin`, named
/// `<built-in WHAT NAME>` in errors) or as a file path; an unknown name
/// that is no file lists the built-in ones. Camera and ring profiles share it.
pub(crate) fn profile_text(name_or_path: &str, builtin: &[(&str, &str)], what: &str) -> Result<(String, PathBuf)> {
    if let Some((n, t)) = builtin.iter().find(|(n, _)| *n == name_or_path) {
        return Ok((t.to_string(), PathBuf::from(format!("<built-in {what} {n}>"))));
    }
    let p = Path::new(name_or_path);
    if !p.exists() && !name_or_path.ends_with(".toml") {
        return Err(SimError::UnknownProfile {
            name: name_or_path.to_string(),
            known: builtin.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", "),
        });
    }
    let t = std::fs::read_to_string(p).map_err(|e| SimError::Io { path: p.to_path_buf(), source: e })?;
    Ok((t, p.to_path_buf()))
}

impl CameraProfile {
    /// The geometric camera model.
    pub fn camera(&self) -> CameraModel {
        let mut cam = CameraModel::centred(self.optics.width, self.optics.height, self.optics.focal_length_m, self.optics.pixel_pitch_m);
        if let Some(cx) = self.optics.cx {
            cam.cx = cx;
        }
        if let Some(cy) = self.optics.cy {
            cam.cy = cy;
        }
        cam.distortion = self.optics.distortion;
        cam
    }

    /// Unambiguous range c / (2 f) in metres.
    pub fn ambiguity_range_m(&self) -> f64 {
        C / (2.0 * self.modulation_hz)
    }

    /// Loads a built-in profile by name or a profile file by path, applies
    /// `--set` overrides and validates the result.
    pub fn load(name_or_path: &str, sets: &[String]) -> Result<CameraProfile> {
        let (text, path) = profile_text(name_or_path, BUILTIN, "profile")?;
        Self::parse(&text, &path, sets)
    }

    /// Parses profile text (see [`CameraProfile::load`]). Every number of
    /// the effective profile (file, defaults and `--set` overrides) must be
    /// finite and in its documented range ([`CameraProfile::limits`]); an
    /// error names the file and line of the value, or the `--set` that gave
    /// it.
    pub fn parse(text: &str, path: &Path, sets: &[String]) -> Result<CameraProfile> {
        let input_err = |e: toml::de::Error| SimError::Input {
            path: path.to_path_buf(),
            line: e.span().map(|s| line_of(text, s.start)),
            message: e.message().to_string(),
        };
        let mut value: toml::Table = toml::from_str(text).map_err(input_err)?;
        for s in sets {
            apply_override(&mut value, s)?;
        }
        let profile: CameraProfile = if sets.is_empty() {
            toml::from_str(text).map_err(input_err)?
        } else {
            value.try_into().map_err(|e: toml::de::Error| SimError::Input {
                path: path.to_path_buf(),
                line: None,
                message: format!("after --set overrides: {}", e.message()),
            })?
        };
        profile.validate().map_err(|e| {
            // The value came from the last --set of its key (or of a key inside
            // the field's table, for a check between fields), else from the file.
            let from_set =
                |s: &&String| s.split_once('=').is_some_and(|(k, _)| e.field.starts_with(k.trim()) || k.trim().starts_with(&e.field));
            match sets.iter().rev().find(from_set) {
                Some(s) => SimError::Override { assignment: s.clone(), message: e.to_string() },
                None => SimError::Input {
                    path: path.to_path_buf(),
                    line: TomlDoc::parse(text).and_then(|d| d.line_of(&e.field)),
                    message: e.to_string(),
                },
            }
        })?;
        Ok(profile)
    }

    /// The range of every number of a profile: optics, modulation, emitter
    /// and each sensor stage's own table.
    pub fn limits() -> Vec<Limit> {
        LIMITS.iter().chain(SensorConfig::LIMITS.iter().flat_map(|l| l.iter())).copied().collect()
    }

    /// Every value in range, then the checks between fields (the lens model
    /// over the image, the PSF's two lobes).
    pub fn validate(&self) -> std::result::Result<(), FieldError> {
        let table = toml::Table::try_from(self).map_err(|e| FieldError::new("profile", e.to_string()))?;
        check_limits(&table, &Self::limits())?;
        self.camera().validate_fields().map_err(|e| FieldError::new(format!("optics.{}", e.field), e.message))?;
        self.sensor.validate()
    }

    /// The effective profile as JSON (stored in `dataset.json`).
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::to_value(self).unwrap_or(serde_json::Value::Null)
    }
}

/// Applies one `dotted.key=value` assignment to a TOML table. The key must
/// already exist (a typo is an error, not a silently ignored setting), except
/// inside tables that are optional by design.
pub fn apply_override(table: &mut toml::Table, assignment: &str) -> Result<()> {
    let err = |m: String| SimError::Override { assignment: assignment.to_string(), message: m };
    let (key, raw) = assignment.split_once('=').ok_or_else(|| err("expected key=value".into()))?;
    let key = key.trim();
    let raw = raw.trim();
    let value: toml::Value = toml::from_str::<toml::Table>(&format!("v = {raw}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(raw.to_string()));
    if let toml::Value::Float(f) = value
        && !f.is_finite()
    {
        return Err(err(format!("{f} is not a finite number")));
    }
    let parts: Vec<&str> = key.split('.').collect();
    let mut cur = table;
    for (i, part) in parts.iter().enumerate() {
        if i + 1 == parts.len() {
            match cur.get(*part) {
                Some(old) if std::mem::discriminant(old) != std::mem::discriminant(&value) && !(old.is_float() && value.is_integer()) => {
                    return Err(err(format!("`{key}` holds a {}, not a {}", old.type_str(), value.type_str())));
                }
                _ => {}
            }
            let v = match (cur.get(*part), &value) {
                (Some(old), toml::Value::Integer(n)) if old.is_float() => toml::Value::Float(*n as f64),
                _ => value.clone(),
            };
            cur.insert(part.to_string(), v);
            return Ok(());
        }
        let next = cur.entry(part.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
        cur = next.as_table_mut().ok_or_else(|| err(format!("`{}` is not a table", parts[..=i].join("."))))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ideal_profile_matches_the_sr3000_geometry() {
        let p = CameraProfile::load("ideal", &[]).unwrap();
        let cam = p.camera();
        assert_eq!((cam.width, cam.height), (176, 144));
        assert!((cam.fx - 200.0).abs() < 1e-9);
        assert!((cam.cx - 87.5).abs() < 1e-12 && (cam.cy - 71.5).abs() < 1e-12);
        // c / (2 * 20 MHz) = 7.4948 m.
        assert!((p.ambiguity_range_m() - 7.494_811_45).abs() < 1e-6);
    }

    #[test]
    fn mlx75027_profile_is_the_vga_sensor_at_60_mhz() {
        let p = CameraProfile::load("mlx75027", &[]).unwrap();
        // load validates every value; the datasheet's array and pitch
        assert_eq!((p.optics.width, p.optics.height), (640, 480));
        assert_eq!(p.optics.pixel_pitch_m, 10e-6);
        // c / (2 * 60 MHz) = 2.4982 m: the measured sets' 2.498 m, within 1 mm
        assert!((p.ambiguity_range_m() - 2.498).abs() < 1e-3, "{}", p.ambiguity_range_m());
        assert!((p.ambiguity_range_m() - C / 120e6).abs() < 1e-12);
    }

    #[test]
    fn override_changes_value_and_rejects_type_change() {
        let p = CameraProfile::load("ideal", &["modulation_hz=30e6".into()]).unwrap();
        assert_eq!(p.modulation_hz, 30e6);
        let p = CameraProfile::load("ideal", &["modulation_hz=30000000".into()]).unwrap();
        assert_eq!(p.modulation_hz, 30e6);
        let e = CameraProfile::load("ideal", &["modulation_hz=fast".into()]).unwrap_err();
        assert!(e.to_string().contains("holds a float, not a string"), "{e}");
        let e = CameraProfile::load("ideal", &["optics.nonsense=1".into()]).unwrap_err();
        assert!(e.to_string().contains("nonsense"), "{e}");
    }

    #[test]
    fn every_number_of_every_profile_has_a_range_and_the_builtins_are_in_it() {
        for (name, _) in BUILTIN {
            let mut p = CameraProfile::load(name, &[]).unwrap();
            // The optional fields too.
            p.optics.cx = Some(1.0);
            p.optics.cy = Some(1.0);
            let t = toml::Table::try_from(&p).unwrap();
            let missing = tofpipe_core::tomldoc::unlimited_fields(&t, &CameraProfile::limits());
            assert!(missing.is_empty(), "{name}: no range for {missing:?}");
        }
    }

    #[test]
    fn out_of_range_values_name_the_line_or_the_set() {
        // From the file: the line of the value.
        let text = "name = \"x\"\nmodulation_hz = 1e300\n[optics]\nwidth = 10\nheight = 10\nfocal_length_m = 0.008\npixel_pitch_m = 4e-5\n[emitter]\nintensity = 1.0\n";
        let e = CameraProfile::parse(text, Path::new("p.toml"), &[]).unwrap_err().to_string();
        assert_eq!(e, "p.toml:2: modulation_hz: 1e300 is out of range; valid: [100000, 1e9] Hz");
        let e = CameraProfile::parse(&text.replace("1e300", "nan"), Path::new("p.toml"), &[]).unwrap_err().to_string();
        assert!(e.starts_with("p.toml:2: modulation_hz: NaN is not a finite number"), "{e}");
        // A nested default that the file does not write: the stage's range.
        let e = CameraProfile::load("sr3000", &["sensor.psf.core.width_px=1e9".into()]).unwrap_err().to_string();
        assert!(
            e.starts_with("--set sensor.psf.core.width_px=1e9: sensor.psf.core.width_px: 1e9 is out of range; valid: [0.01, 100] px"),
            "{e}"
        );
        let e = CameraProfile::load("sr3000", &["sensor.noise.read_noise_e=nan".into()]).unwrap_err().to_string();
        assert!(e.contains("not a finite number"), "{e}");
        let e = CameraProfile::load("ideal", &["optics.width=100000".into()]).unwrap_err().to_string();
        assert!(e.contains("optics.width: 100000 is out of range; valid: [1, 4096] px"), "{e}");
        // The lens check between fields.
        let e = CameraProfile::load("sr3000", &["optics.distortion.k1=-0.5".into()]).unwrap_err().to_string();
        assert!(e.starts_with("--set optics.distortion.k1=-0.5: optics.distortion: the lens model"), "{e}");
        // A built-in profile's own line.
        let e = CameraProfile::load("sr3000", &[]).map(|_| ());
        assert!(e.is_ok());
        let text = include_str!("../profiles/sr3000.toml").replace("core.weight = 0.02 ", "core.weight = 2.0 ");
        let e = CameraProfile::parse(&text, Path::new("s.toml"), &[]).unwrap_err().to_string();
        let line = text.lines().position(|l| l.starts_with("core.weight = 2.0")).unwrap() + 1;
        assert!(e.starts_with(&format!("s.toml:{line}: sensor.psf.core.weight: 2 is out of range")), "{e}");
    }

    #[test]
    fn unknown_profile_lists_the_known_ones() {
        let e = CameraProfile::load("sr9000", &[]).unwrap_err().to_string();
        assert!(e.contains("sr9000") && e.contains("ideal"), "{e}");
    }

    #[test]
    fn bad_value_names_file_and_line() {
        let text = "name = \"x\"\nmodulation_hz = 2e7\n[optics]\nwidth = 10\nheight = 10\nfocal_length_m = 0.008\npixel_pitch_m = 4e-5\nfocus = 3\n[emitter]\nintensity = 1.0\n";
        let e = CameraProfile::parse(text, Path::new("p.toml"), &[]).unwrap_err().to_string();
        assert!(e.starts_with("p.toml:8:") && e.contains("focus"), "{e}");
    }
}
