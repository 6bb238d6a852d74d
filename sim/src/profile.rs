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

use crate::error::{Result, SimError, line_of};
use crate::sensor::SensorConfig;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use tofpipe_core::camera::{CameraModel, Distortion};

/// Speed of light in vacuum, m/s.
pub const C: f64 = 299_792_458.0;

/// Profiles compiled into the binary, by name.
pub const BUILTIN: &[(&str, &str)] = &[
    ("ideal", include_str!("../profiles/ideal.toml")),
    ("sr3000", include_str!("../profiles/sr3000.toml")),
    ("sr4000", include_str!("../profiles/sr4000.toml")),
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
        let (text, path) = match BUILTIN.iter().find(|(n, _)| *n == name_or_path) {
            Some((n, t)) => (t.to_string(), PathBuf::from(format!("<built-in profile {n}>"))),
            None => {
                let p = Path::new(name_or_path);
                if !p.exists() && !name_or_path.ends_with(".toml") {
                    return Err(SimError::UnknownProfile {
                        name: name_or_path.to_string(),
                        known: BUILTIN.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", "),
                    });
                }
                let t = std::fs::read_to_string(p).map_err(|e| SimError::Io { path: p.to_path_buf(), source: e })?;
                (t, p.to_path_buf())
            }
        };
        Self::parse(&text, &path, sets)
    }

    /// Parses profile text (see [`CameraProfile::load`]).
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
        profile.validate(path)?;
        Ok(profile)
    }

    fn validate(&self, path: &Path) -> Result<()> {
        let bad = |m: String| SimError::Input { path: path.to_path_buf(), line: None, message: m };
        self.camera().validate().map_err(|e| bad(e.to_string()))?;
        if !(self.modulation_hz.is_finite() && self.modulation_hz > 0.0) {
            return Err(bad(format!("modulation_hz = {} must be a positive frequency in Hz", self.modulation_hz)));
        }
        if !(self.emitter.intensity.is_finite() && self.emitter.intensity > 0.0) {
            return Err(bad(format!("emitter.intensity = {} must be positive", self.emitter.intensity)));
        }
        self.sensor.validate().map_err(bad)?;
        Ok(())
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
