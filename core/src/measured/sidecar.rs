//! The sidecar: a small TOML file (`format = "tofpipe-measured"`,
//! `version = 1`) that says what a folder of NumPy arrays measured by a
//! real camera holds: which arrays are the distance and amplitude (or the
//! four raw taps), in what unit, what the distance means, the constant to
//! subtract, the orientation, the modulation frequency and, optionally,
//! the camera's intrinsics. `docs/measured-format.md` documents every key;
//! [`LIMITS`] holds the valid range of every number.
//!
//! Parsing goes: TOML syntax, then `format` and `version` (a file that is
//! not a sidecar says so rather than listing its unknown keys), then the
//! schema (unknown keys, wrong types), then every number against
//! [`LIMITS`], then the rules between keys ([`Sidecar::inputs`],
//! [`Sidecar::camera_model`]). Every error names the file, the line and
//! the key, and what would be valid.

use super::error::MeasuredError;
use crate::camera::{CameraModel, Distortion};
use crate::tomldoc::{FieldError, Limit, TomlDoc, check_limits, fmt_num, line_of_offset};
use serde::{Deserialize, Serialize};
use std::path::Path;
use toml::Spanned;
use toml::de::{DeTable, DeValue};

/// Value of the `format` key.
pub const FORMAT: &str = "tofpipe-measured";
/// The sidecar version this build reads.
pub const VERSION: u32 = 1;
/// The phases (degrees) the four taps must be sampled at, in some order.
pub const TAP_PHASES_DEG: [f64; 4] = [0.0, 90.0, 180.0, 270.0];

/// The range of every numeric key of a sidecar.
pub const LIMITS: &[Limit] = &[
    Limit::new("version", 1.0, VERSION as f64, ""),
    Limit::above("modulation_hz", 0.0, 1e10, "Hz"),
    Limit::new("arrays.tap_phase_deg[]", 0.0, 270.0, "degrees (each of 0, 90, 180, 270 once)"),
    Limit::new("distance.offset_m", -1000.0, 1000.0, "m"),
    Limit::above("amplitude.scale", 0.0, 1e12, ""),
    Limit::above("camera.fx", 0.0, 1e6, "pixels"),
    Limit::above("camera.fy", 0.0, 1e6, "pixels"),
    Limit::new("camera.cx", -1e6, 1e6, "pixels"),
    Limit::new("camera.cy", -1e6, 1e6, "pixels"),
    Limit::above("camera.horizontal_fov_deg", 0.0, 170.0, "degrees"),
    Limit::above("camera.vertical_fov_deg", 0.0, 170.0, "degrees"),
];

/// A sidecar (module docs; `docs/measured-format.md`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sidecar {
    /// [`FORMAT`].
    pub format: String,
    /// [`VERSION`].
    pub version: u32,
    /// The camera, free text (`Melexis MLX75027 (EVK75027), 940 nm`).
    pub sensor: String,
    /// Free text: where the data comes from, the scene.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub notes: String,
    /// Modulation frequency of the light, Hz.
    pub modulation_hz: f64,
    /// The arrays are stored upside down: row 0 of the file is the bottom
    /// of the image.
    #[serde(default)]
    pub flip_vertical: bool,
    /// The arrays are stored mirrored: column 0 of the file is the right
    /// edge of the image.
    #[serde(default)]
    pub flip_horizontal: bool,
    /// Which arrays hold what.
    pub arrays: ArraysSpec,
    /// What the distance array holds, and the constant to subtract.
    #[serde(default)]
    pub distance: DistanceSpec,
    /// The scale of the amplitude.
    #[serde(default)]
    pub amplitude: AmplitudeSpec,
    /// The camera's intrinsics or field of view (optional).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera: Option<CameraSpec>,
}

/// `[arrays]`: the arrays' names. Either `distance` and `amplitude`, or
/// `tap0` to `tap3` (with `tap_phase_deg`). With `npz`, the names are
/// arrays of that archive (`dist`, or `dist.npy`); without, `.npy` files,
/// relative to the data folder (the sidecar's own, unless the reader is
/// given another).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArraysSpec {
    /// An `.npz` archive that holds every array.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub npz: Option<String>,
    /// The distance array.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distance: Option<String>,
    /// The amplitude array.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub amplitude: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tap0: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tap1: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tap2: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tap3: Option<String>,
    /// The phase each of `tap0` .. `tap3` is sampled at, degrees: each of
    /// 0, 90, 180, 270 once. Default `[0, 90, 180, 270]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tap_phase_deg: Option<[f64; 4]>,
}

/// Unit of a distance array.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DistanceUnit {
    /// Millimetres.
    Mm,
    /// Metres.
    M,
}

impl DistanceUnit {
    /// Metres per unit.
    pub fn metres(self) -> f64 {
        match self {
            DistanceUnit::Mm => 1e-3,
            DistanceUnit::M => 1.0,
        }
    }
}

/// What a distance array measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DistanceKind {
    /// The distance along the pixel's ray (what a ToF camera's phase
    /// measures; tofpipe's `range`).
    Radial,
    /// The depth: the z coordinate along the optical axis (converted to
    /// radial range with the camera's intrinsics).
    Z,
}

/// `[distance]`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DistanceSpec {
    /// Unit of the distance array: required with one, not allowed with taps
    /// (whose range is computed in metres).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unit: Option<DistanceUnit>,
    /// What the distance array measures: required with one; with taps only
    /// `radial` (the phase measures radial distance).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kind: Option<DistanceKind>,
    /// Constant subtracted from the distance (after the unit conversion;
    /// for taps, from the distance of the phase, before the wrap), m.
    /// Default 0.
    #[serde(default)]
    pub offset_m: f64,
}

/// `[amplitude]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AmplitudeSpec {
    /// Factor applied to the amplitude array, or to the taps' amplitude
    /// `hypot(A0 - A180, A270 - A90) / 2`. Default 1.
    #[serde(default = "one")]
    pub scale: f64,
}

fn one() -> f64 {
    1.0
}

impl Default for AmplitudeSpec {
    fn default() -> Self {
        AmplitudeSpec { scale: 1.0 }
    }
}

/// `[camera]`: either all four intrinsics (pixels, of the image as read,
/// after the flips; pixel centres at integers) or a field of view.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSpec {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fx: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fy: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cx: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cy: Option<f64>,
    /// Horizontal field of view, edge to edge, degrees (a pinhole centred
    /// on the image).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub horizontal_fov_deg: Option<f64>,
    /// Vertical field of view, degrees; default: square pixels (`fy = fx`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vertical_fov_deg: Option<f64>,
}

/// What the arrays hold, resolved from `[arrays]` and `[distance]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Inputs<'a> {
    /// A distance and an amplitude array.
    Distance { distance: &'a str, amplitude: &'a str, unit: DistanceUnit, kind: DistanceKind },
    /// Four taps: the arrays sampled at 0, 90, 180 and 270 degrees, in that
    /// order, with the sidecar keys (`arrays.tap2`) that name them.
    Taps { by_phase: [&'a str; 4], keys: [&'static str; 4] },
}

const TAP_KEYS: [&str; 4] = ["arrays.tap0", "arrays.tap1", "arrays.tap2", "arrays.tap3"];

impl Sidecar {
    /// Parses and validates a sidecar; `path` names it in errors.
    pub fn from_toml_str(text: &str, path: &Path) -> Result<Sidecar, MeasuredError> {
        let doc = TomlDoc::parse(text);
        let line_of = |field: &str| doc.as_ref().and_then(|d| d.line_of(field));
        let err = |field: &str, line: Option<usize>, message: String| MeasuredError::Sidecar {
            path: path.to_path_buf(),
            line,
            field: field.to_string(),
            message,
        };
        let table: toml::Table = toml::from_str(text).map_err(|e| {
            let line = e.span().map(|s| line_of_offset(text, s.start));
            err("", line, e.message().trim().to_string())
        })?;
        match table.get("format") {
            Some(toml::Value::String(f)) if f == FORMAT => {}
            Some(v) => {
                return Err(err("format", line_of("format"), format!("{v}: expected \"{FORMAT}\" (not a tofpipe measured-data sidecar)")));
            }
            None => return Err(err("format", None, format!("missing; a measured-data sidecar starts with format = \"{FORMAT}\""))),
        }
        match table.get("version") {
            Some(toml::Value::Integer(v)) if *v == VERSION as i64 => {}
            Some(v) => return Err(err("version", line_of("version"), format!("{v}: this build reads sidecar version {VERSION}"))),
            None => return Err(err("version", None, format!("missing; expected version = {VERSION}"))),
        }
        let sidecar: Sidecar = toml::from_str(text).map_err(|e| {
            let message = e.message().trim();
            // Every required key is at the top level; its error spans the
            // whole document, so it is named without a line.
            if let Some(key) = message.strip_prefix("missing field `").and_then(|m| m.strip_suffix('`')) {
                return err(key, None, "missing (required)".to_string());
            }
            let (line, field) = match e.span() {
                Some(s) => (Some(line_of_offset(text, s.start)), field_at(text, s.start)),
                None => (None, String::new()),
            };
            err(&field, line, message.to_string())
        })?;
        check_limits(&table, LIMITS).map_err(|e| err(&e.field, line_of(&e.field), e.message))?;
        sidecar.validate().map_err(|e| err(&e.field, line_of(&e.field), e.message))?;
        Ok(sidecar)
    }

    /// Reads and validates a sidecar file.
    pub fn load(path: &Path) -> Result<Sidecar, MeasuredError> {
        let text = std::fs::read_to_string(path).map_err(|e| MeasuredError::io(path, e))?;
        Sidecar::from_toml_str(&text, path)
    }

    /// The sidecar as TOML.
    pub fn to_toml_string(&self) -> Result<String, toml::ser::Error> {
        toml::to_string(self)
    }

    /// Checks a sidecar (one made in code, say): every number in its
    /// [`LIMITS`] range, and the rules between keys that a schema does not
    /// express.
    pub fn validate(&self) -> Result<(), FieldError> {
        for (l, v) in LIMITS.iter().zip(self.numbers()) {
            if let Some(v) = v {
                l.check(l.path.trim_end_matches("[]"), v)?;
            }
        }
        if self.sensor.trim().is_empty() {
            return Err(FieldError::new("sensor", "must not be empty (name the camera, free text)"));
        }
        self.inputs()?;
        if let Some(c) = &self.camera {
            c.check()?;
        }
        if self.distance.kind == Some(DistanceKind::Z) && self.camera.is_none() {
            return Err(FieldError::new(
                "distance.kind",
                "\"z\" needs a [camera] table (fx, fy, cx, cy or horizontal_fov_deg) to convert depth to range along the ray",
            ));
        }
        Ok(())
    }

    /// The scalar numbers in [`LIMITS`] order (`None`: not set, or an
    /// array checked element by element by [`check_limits`]).
    fn numbers(&self) -> [Option<f64>; 11] {
        let c = self.camera.clone().unwrap_or_default();
        [
            Some(self.version as f64),
            Some(self.modulation_hz),
            None,
            Some(self.distance.offset_m),
            Some(self.amplitude.scale),
            c.fx,
            c.fy,
            c.cx,
            c.cy,
            c.horizontal_fov_deg,
            c.vertical_fov_deg,
        ]
    }

    /// What the arrays hold: a distance and an amplitude array, or four
    /// taps ordered by phase. The error names the key that is missing, or
    /// the one that may not be there.
    pub fn inputs(&self) -> Result<Inputs<'_>, FieldError> {
        let a = &self.arrays;
        let taps = [&a.tap0, &a.tap1, &a.tap2, &a.tap3];
        let any_tap = taps.iter().any(|t| t.is_some()) || a.tap_phase_deg.is_some();
        let any_dist = a.distance.is_some() || a.amplitude.is_some();
        for (key, name) in [("arrays.npz", &a.npz), ("arrays.distance", &a.distance), ("arrays.amplitude", &a.amplitude)]
            .into_iter()
            .chain(TAP_KEYS.into_iter().zip(taps))
        {
            if name.as_ref().is_some_and(|n| n.trim().is_empty()) {
                return Err(FieldError::new(key, "must not be empty (an array's name or file)"));
            }
        }
        const EITHER: &str = "give either distance and amplitude, or tap0, tap1, tap2 and tap3";
        match (any_dist, any_tap) {
            (true, true) => {
                let key = if a.distance.is_some() { "arrays.distance" } else { "arrays.amplitude" };
                Err(FieldError::new(key, format!("a distance array and taps at once; {EITHER}")))
            }
            (false, false) => Err(FieldError::new("arrays", format!("names no array; {EITHER}"))),
            (true, false) => {
                let (Some(distance), Some(amplitude)) = (&a.distance, &a.amplitude) else {
                    let key = if a.distance.is_none() { "arrays.distance" } else { "arrays.amplitude" };
                    return Err(FieldError::new(key, format!("missing; {EITHER}")));
                };
                let Some(unit) = self.distance.unit else {
                    return Err(FieldError::new("distance.unit", "missing; the unit of the distance array: \"mm\" or \"m\""));
                };
                let Some(kind) = self.distance.kind else {
                    return Err(FieldError::new(
                        "distance.kind",
                        "missing; what the distance array measures: \"radial\" (along the ray) or \"z\" (depth)",
                    ));
                };
                Ok(Inputs::Distance { distance, amplitude, unit, kind })
            }
            (false, true) => {
                let mut names = [""; 4];
                for (i, t) in taps.iter().enumerate() {
                    match t {
                        Some(n) => names[i] = n.as_str(),
                        None => return Err(FieldError::new(TAP_KEYS[i], format!("missing; {EITHER}"))),
                    }
                }
                if self.distance.unit.is_some() {
                    return Err(FieldError::new("distance.unit", "not used with taps (their range is computed in metres); remove it"));
                }
                if self.distance.kind == Some(DistanceKind::Z) {
                    return Err(FieldError::new("distance.kind", "taps measure radial distance: only \"radial\" is valid with taps"));
                }
                let phases = a.tap_phase_deg.unwrap_or(TAP_PHASES_DEG);
                let mut by_phase = [""; 4];
                let mut keys = [""; 4];
                for (slot, want) in TAP_PHASES_DEG.iter().enumerate() {
                    let holders: Vec<usize> = (0..4).filter(|&i| phases[i] == *want).collect();
                    let [i] = holders[..] else {
                        return Err(FieldError::new(
                            "arrays.tap_phase_deg",
                            format!(
                                "[{}]: each of 0, 90, 180 and 270 must appear once ({} appears {} times)",
                                phases.iter().map(|p| fmt_num(*p)).collect::<Vec<_>>().join(", "),
                                fmt_num(*want),
                                holders.len()
                            ),
                        ));
                    };
                    by_phase[slot] = names[i];
                    keys[slot] = TAP_KEYS[i];
                }
                Ok(Inputs::Taps { by_phase, keys })
            }
        }
    }

    /// The camera of a `width` x `height` image: from the intrinsics, or a
    /// pinhole centred on the image with the field of view (edge to edge,
    /// as [`CameraModel::fov_rad`]: `fx = width / 2 / tan(fov / 2)`);
    /// `None` without a `[camera]` table. The error names the `camera.*`
    /// key that gives no valid camera of that size.
    pub fn camera_model(&self, width: usize, height: usize) -> Result<Option<CameraModel>, FieldError> {
        let Some(c) = &self.camera else { return Ok(None) };
        c.check()?;
        let (w, h) = (width as f64, height as f64);
        let model = match (c.fx, c.fy, c.cx, c.cy, c.horizontal_fov_deg) {
            (Some(fx), Some(fy), Some(cx), Some(cy), None) => {
                CameraModel { width, height, fx, fy, cx, cy, distortion: Distortion::default() }
            }
            (None, None, None, None, Some(hfov)) => {
                let fx = w / 2.0 / (hfov.to_radians() / 2.0).tan();
                let fy = c.vertical_fov_deg.map_or(fx, |v| h / 2.0 / (v.to_radians() / 2.0).tan());
                CameraModel { width, height, fx, fy, cx: (w - 1.0) / 2.0, cy: (h - 1.0) / 2.0, distortion: Distortion::default() }
            }
            _ => return Err(FieldError::new("camera", "give fx, fy, cx and cy, or horizontal_fov_deg")),
        };
        model.validate_fields().map_err(|e| {
            let key = if c.horizontal_fov_deg.is_some() { "camera.horizontal_fov_deg".to_string() } else { format!("camera.{}", e.field) };
            FieldError::new(key, format!("{} (for the {width} x {height} image of the arrays)", e.message))
        })?;
        Ok(Some(model))
    }
}

impl CameraSpec {
    /// All four intrinsics, or a field of view, not both.
    fn check(&self) -> Result<(), FieldError> {
        let intr = [("camera.fx", self.fx), ("camera.fy", self.fy), ("camera.cx", self.cx), ("camera.cy", self.cy)];
        let given = intr.iter().filter(|(_, v)| v.is_some()).count();
        if given > 0 && (self.horizontal_fov_deg.is_some() || self.vertical_fov_deg.is_some()) {
            let key = if self.horizontal_fov_deg.is_some() { "camera.horizontal_fov_deg" } else { "camera.vertical_fov_deg" };
            return Err(FieldError::new(key, "intrinsics and a field of view at once; give fx, fy, cx and cy, or horizontal_fov_deg"));
        }
        if given > 0 && given < 4 {
            let (missing, _) = intr.iter().find(|(_, v)| v.is_none()).copied().unwrap_or(intr[0]);
            return Err(FieldError::new(missing, "missing; intrinsics are fx, fy, cx and cy together (or give horizontal_fov_deg)"));
        }
        if given == 0 && self.horizontal_fov_deg.is_none() {
            let key = if self.vertical_fov_deg.is_some() { "camera.horizontal_fov_deg" } else { "camera" };
            return Err(FieldError::new(key, "missing; give fx, fy, cx and cy, or horizontal_fov_deg (and optionally vertical_fov_deg)"));
        }
        Ok(())
    }
}

/// The dotted key (`arrays.tap0`, `arrays.tap_phase_deg[2]`) of the
/// deepest key or value of `text` whose span holds byte `offset`; empty
/// where none does.
fn field_at(text: &str, offset: usize) -> String {
    fn holds(s: std::ops::Range<usize>, off: usize) -> bool {
        s.start <= off && off < s.end.max(s.start + 1)
    }
    fn in_table(t: &DeTable<'_>, prefix: &str, off: usize) -> Option<String> {
        for (k, v) in t.iter() {
            let path = if prefix.is_empty() { k.get_ref().to_string() } else { format!("{prefix}.{}", k.get_ref()) };
            if holds(k.span(), off) {
                return Some(path);
            }
            if let Some(p) = in_value(v, &path, off) {
                return Some(p);
            }
        }
        None
    }
    fn in_value(v: &Spanned<DeValue<'_>>, path: &str, off: usize) -> Option<String> {
        match v.get_ref() {
            DeValue::Table(t) => in_table(t, path, off).or_else(|| holds(v.span(), off).then(|| path.to_string())),
            DeValue::Array(a) => a
                .iter()
                .enumerate()
                .find_map(|(i, e)| in_value(e, &format!("{path}[{i}]"), off))
                .or_else(|| holds(v.span(), off).then(|| path.to_string())),
            _ => holds(v.span(), off).then(|| path.to_string()),
        }
    }
    DeTable::parse(text).ok().and_then(|root| in_table(root.get_ref(), "", offset)).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) const TAPS: &str = r#"format = "tofpipe-measured"
version = 1
sensor = "Melexis MLX75027"
modulation_hz = 60e6
flip_vertical = true

[arrays]
tap0 = "p0.npy"
tap1 = "p90.npy"
tap2 = "p180.npy"
tap3 = "p270.npy"

[distance]
offset_m = 0.25

[amplitude]
scale = 2.0
"#;

    const DIST: &str = r#"format = "tofpipe-measured"
version = 1
sensor = "cam"
modulation_hz = 20000000

[arrays]
npz = "d.npz"
distance = "dist"
amplitude = "amp"

[distance]
unit = "mm"
kind = "z"

[camera]
fx = 500.0
fy = 500.0
cx = 319.5
cy = 239.5
"#;

    fn err(text: &str) -> String {
        Sidecar::from_toml_str(text, Path::new("r.toml")).unwrap_err().to_string()
    }

    #[test]
    fn good_sidecars_parse_with_their_defaults() {
        let s = Sidecar::from_toml_str(TAPS, Path::new("r.toml")).unwrap();
        assert_eq!(s.modulation_hz, 60e6);
        assert!(s.flip_vertical && !s.flip_horizontal);
        assert_eq!(s.amplitude.scale, 2.0);
        assert_eq!(s.inputs().unwrap(), Inputs::Taps { by_phase: ["p0.npy", "p90.npy", "p180.npy", "p270.npy"], keys: TAP_KEYS });
        assert_eq!(s.camera_model(640, 480).unwrap(), None);
        let s = Sidecar::from_toml_str(DIST, Path::new("r.toml")).unwrap();
        assert_eq!(
            s.inputs().unwrap(),
            Inputs::Distance { distance: "dist", amplitude: "amp", unit: DistanceUnit::Mm, kind: DistanceKind::Z }
        );
        assert_eq!(s.amplitude.scale, 1.0);
        assert_eq!(s.distance.offset_m, 0.0);
        let cam = s.camera_model(640, 480).unwrap().unwrap();
        assert_eq!((cam.fx, cam.cy), (500.0, 239.5));
        // The sidecar round-trips through TOML.
        let again = Sidecar::from_toml_str(&s.to_toml_string().unwrap(), Path::new("r.toml")).unwrap();
        assert_eq!(again, s);
    }

    #[test]
    fn tap_phases_reorder_the_taps() {
        let text = TAPS.replace("tap3 = \"p270.npy\"\n", "tap3 = \"p270.npy\"\ntap_phase_deg = [90, 180, 270, 0]\n");
        let s = Sidecar::from_toml_str(&text, Path::new("r.toml")).unwrap();
        let Inputs::Taps { by_phase, keys } = s.inputs().unwrap() else { panic!() };
        assert_eq!(by_phase, ["p270.npy", "p0.npy", "p90.npy", "p180.npy"]);
        assert_eq!(keys, ["arrays.tap3", "arrays.tap0", "arrays.tap1", "arrays.tap2"]);
        let text = TAPS.replace("tap3 = \"p270.npy\"\n", "tap3 = \"p270.npy\"\ntap_phase_deg = [0, 90, 90, 270]\n");
        assert_eq!(
            err(&text),
            "r.toml:12: arrays.tap_phase_deg: [0, 90, 90, 270]: each of 0, 90, 180 and 270 must appear once (90 appears 2 times)"
        );
        let text = TAPS.replace("tap3 = \"p270.npy\"\n", "tap3 = \"p270.npy\"\ntap_phase_deg = [0, 90, 180, 360]\n");
        assert_eq!(
            err(&text),
            "r.toml:12: arrays.tap_phase_deg[3]: 360 is out of range; valid: [0, 270] degrees (each of 0, 90, 180, 270 once)"
        );
        let text = TAPS.replace("tap3 = \"p270.npy\"\n", "tap3 = \"p270.npy\"\ntap_phase_deg = [0, 90, 180]\n");
        assert!(
            err(&text).starts_with("r.toml:12: arrays.tap_phase_deg: invalid length 3, expected an array of length 4"),
            "{}",
            err(&text)
        );
    }

    #[test]
    fn unknown_keys_name_file_line_key_and_the_valid_keys() {
        let e = err(&TAPS.replace("tap1 =", "tap_1 ="));
        assert!(
            e.starts_with("r.toml:9: arrays.tap_1: unknown field `tap_1`, expected one of `npz`, `distance`, `amplitude`, `tap0`"),
            "{e}"
        );
        let e = err(&TAPS.replace("flip_vertical", "flip_vert"));
        assert!(e.starts_with("r.toml:5: flip_vert: unknown field `flip_vert`, expected one of `format`, `version`, `sensor`"), "{e}");
        let e = err(&format!("{TAPS}\n[lens]\nk1 = 0.1\n"));
        assert!(e.starts_with("r.toml:19: lens: unknown field `lens`"), "{e}");
        let e = err(&TAPS.replace("scale = 2.0", "scale = 2.0\ngain = 3"));
        assert!(e.starts_with("r.toml:18: amplitude.gain: unknown field `gain`, expected `scale`"), "{e}");
    }

    #[test]
    fn wrong_values_name_file_line_key_and_what_is_valid() {
        let cases: &[(&str, &str, &str)] = &[
            ("modulation_hz = 60e6", "modulation_hz = -5", "r.toml:4: modulation_hz: -5 is out of range; valid: (0, 1e10] Hz"),
            ("modulation_hz = 60e6", "modulation_hz = nan", "r.toml:4: modulation_hz: NaN is not a finite number; valid: (0, 1e10] Hz"),
            (
                "modulation_hz = 60e6",
                "modulation_hz = \"60 MHz\"",
                "r.toml:4: modulation_hz: invalid type: string \"60 MHz\", expected f64",
            ),
            ("modulation_hz = 60e6\n", "", "r.toml: modulation_hz: missing (required)"),
            (
                "offset_m = 0.25",
                "offset_m = 0.25\nunit = \"mm\"",
                "r.toml:15: distance.unit: not used with taps (their range is computed in metres); remove it",
            ),
            (
                "offset_m = 0.25",
                "kind = \"z\"",
                "r.toml:14: distance.kind: taps measure radial distance: only \"radial\" is valid with taps",
            ),
            ("offset_m = 0.25", "offset_m = 1e9", "r.toml:14: distance.offset_m: 1e9 is out of range; valid: [-1000, 1000] m"),
            ("scale = 2.0", "scale = 0", "r.toml:17: amplitude.scale: 0 is out of range; valid: (0, 1e12]"),
            (
                "tap2 = \"p180.npy\"\n",
                "",
                "r.toml:7: arrays.tap2: missing; give either distance and amplitude, or tap0, tap1, tap2 and tap3",
            ),
            ("tap2 = \"p180.npy\"", "tap2 = \"\"", "r.toml:10: arrays.tap2: must not be empty (an array's name or file)"),
            (
                "tap0 = \"p0.npy\"",
                "tap0 = \"p0.npy\"\ndistance = \"d.npy\"",
                "r.toml:9: arrays.distance: a distance array and taps at once; give either distance and amplitude, or tap0, tap1, tap2 and tap3",
            ),
            ("sensor = \"Melexis MLX75027\"", "sensor = \" \"", "r.toml:3: sensor: must not be empty (name the camera, free text)"),
            ("flip_vertical = true", "flip_vertical = 1", "r.toml:5: flip_vertical: invalid type: integer `1`, expected a boolean"),
            ("version = 1", "version = 2", "r.toml:2: version: 2: this build reads sidecar version 1"),
            (
                "format = \"tofpipe-measured\"",
                "format = \"tofpipe-map\"",
                "r.toml:1: format: \"tofpipe-map\": expected \"tofpipe-measured\" (not a tofpipe measured-data sidecar)",
            ),
            ("sensor = \"Melexis MLX75027\"", "sensor = = 3", "r.toml:3: "),
        ];
        for (from, to, want) in cases {
            let text = TAPS.replace(from, to);
            assert_ne!(text, TAPS, "{from}");
            let e = err(&text);
            assert!(e.starts_with(want), "{from} -> {to}:\n got {e}\nwant {want}");
        }
        let dist_cases: &[(&str, &str, &str)] = &[
            ("unit = \"mm\"", "unit = \"cm\"", "r.toml:12: distance.unit: unknown variant `cm`, expected `mm` or `m`"),
            ("unit = \"mm\"\n", "", "r.toml:11: distance.unit: missing; the unit of the distance array: \"mm\" or \"m\""),
            ("kind = \"z\"", "kind = \"depth\"", "r.toml:13: distance.kind: unknown variant `depth`, expected `radial` or `z`"),
            ("amplitude = \"amp\"\n", "", "r.toml:6: arrays.amplitude: missing; give either distance and amplitude"),
            ("cy = 239.5\n", "", "r.toml:15: camera.cy: missing; intrinsics are fx, fy, cx and cy together"),
            (
                "cy = 239.5",
                "cy = 239.5\nhorizontal_fov_deg = 60",
                "r.toml:20: camera.horizontal_fov_deg: intrinsics and a field of view at once",
            ),
            ("fx = 500.0", "fx = 0.0", "r.toml:16: camera.fx: 0 is out of range; valid: (0, 1e6] pixels"),
        ];
        for (from, to, want) in dist_cases {
            let text = DIST.replace(from, to);
            assert_ne!(text, DIST, "{from}");
            let e = err(&text);
            assert!(e.starts_with(want), "{from} -> {to}:\n got {e}\nwant {want}");
        }
        // z depth without a camera.
        let text = DIST.split("[camera]").next().unwrap_or_default().to_string();
        assert_eq!(
            err(&text),
            "r.toml:13: distance.kind: \"z\" needs a [camera] table (fx, fy, cx, cy or horizontal_fov_deg) to convert depth to range along the ray"
        );
    }

    #[test]
    fn camera_from_field_of_view_and_checked_against_the_image() {
        let text = DIST.replace("fx = 500.0\nfy = 500.0\ncx = 319.5\ncy = 239.5\n", "horizontal_fov_deg = 90\n");
        let s = Sidecar::from_toml_str(&text, Path::new("r.toml")).unwrap();
        let cam = s.camera_model(640, 480).unwrap().unwrap();
        assert!((cam.fx - 320.0).abs() < 1e-9 && cam.fy == cam.fx, "{cam:?}");
        assert_eq!((cam.cx, cam.cy), (319.5, 239.5));
        let text = DIST.replace("fx = 500.0\nfy = 500.0\ncx = 319.5\ncy = 239.5\n", "horizontal_fov_deg = 90\nvertical_fov_deg = 60\n");
        let cam = Sidecar::from_toml_str(&text, Path::new("r.toml")).unwrap().camera_model(640, 480).unwrap().unwrap();
        assert!((cam.fy - 240.0 / (30f64).to_radians().tan()).abs() < 1e-9, "{cam:?}");
        // A principal point far off a small image.
        let s = Sidecar::from_toml_str(&DIST.replace("cx = 319.5", "cx = 5000"), Path::new("r.toml")).unwrap();
        let e = s.camera_model(640, 480).unwrap_err();
        assert_eq!(e.field, "camera.cx");
        assert!(e.message.contains("for the 640 x 480 image of the arrays"), "{e}");
        // A field of view too wide for the pinhole's corners.
        let text = DIST.replace("fx = 500.0\nfy = 500.0\ncx = 319.5\ncy = 239.5\n", "horizontal_fov_deg = 160\n");
        let e = Sidecar::from_toml_str(&text, Path::new("r.toml")).unwrap().camera_model(640, 480).unwrap_err();
        assert_eq!(e.field, "camera.horizontal_fov_deg", "{e}");
    }

    #[test]
    fn limits_cover_every_number_of_a_full_sidecar() {
        let full = "format = \"tofpipe-measured\"\nversion = 1\nsensor = \"c\"\nmodulation_hz = 1e7\n\
            [arrays]\ntap0 = \"a\"\ntap1 = \"b\"\ntap2 = \"c\"\ntap3 = \"d\"\ntap_phase_deg = [0, 90, 180, 270]\n\
            [distance]\noffset_m = 0.1\n[amplitude]\nscale = 1.0\n\
            [camera]\nfx = 1.0\nfy = 1.0\ncx = 1.0\ncy = 1.0\nhorizontal_fov_deg = 1.0\nvertical_fov_deg = 1.0\n";
        let t: toml::Table = toml::from_str(full).unwrap();
        assert_eq!(crate::tomldoc::unlimited_fields(&t, LIMITS), Vec::<String>::new());
        // `validate` holds the scalars against LIMITS in the same order.
        let s = Sidecar::from_toml_str(TAPS, Path::new("r.toml")).unwrap();
        assert_eq!(s.numbers().len(), LIMITS.len());
        let mut bad = s.clone();
        bad.amplitude.scale = -1.0;
        assert_eq!(bad.validate().unwrap_err().to_string(), "amplitude.scale: -1 is out of range; valid: (0, 1e12]");
    }
}
