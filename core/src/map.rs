//! The landmark map of a pipeline: the route a robot drives as an ordered
//! list of pipe runs with their arc-length spans, and the landmarks along
//! it (junction openings, bends) at the route position of their near point.
//! The pipe-navigation paper (section 3.3) localises the robot by comparing
//! the detected landmarks with "a predefined map of the pipeline,
//! indicating expected position of each landmark"; this is that map, and
//! [`crate::localise`] the comparison.
//!
//! ## File format (`format = "tofpipe-map"`, `version = 1`)
//!
//! ```toml
//! format = "tofpipe-map"
//! version = 1
//! source = "network.toml"      # optional: what the map was made from
//!
//! [[runs]]                     # in route order
//! id = "1-2"
//! start_m = 0.0                # route arc length where the run begins (m)
//! end_m = 2.7515
//!
//! [[landmarks]]
//! id = "2:bend"
//! kind = "bend"                # y_junction | t_junction | bend
//! side = "left"                # left | right | top | bottom
//! arc_m = 2.7515               # route arc length of the near point (m)
//! ```
//!
//! | field                 | valid                                  | unit |
//! |-----------------------|----------------------------------------|------|
//! | `format`              | `"tofpipe-map"`                        | |
//! | `version`             | 1                                      | |
//! | `runs[].id`           | not empty; at least one run            | |
//! | `runs[].start_m`      | [0, 1e6], at or after the previous run's end | m |
//! | `runs[].end_m`        | [0, 1e6], above its `start_m`          | m |
//! | `landmarks[].id`      | not empty                              | |
//! | `landmarks[].arc_m`   | [0, 1e6], inside some run's span       | m |
//!
//! Arc lengths are measured along the route from its first node. A run's
//! span is where the robot is in that run (`[start_m, end_m]`); runs may
//! leave gaps between them but not overlap. A landmark's `arc_m` is where
//! the robot is when the landmark's near point is level with it: the
//! distance a camera in the run measures to the landmark is `arc_m - s` at
//! route position `s`. Unknown keys are errors; every error names the file,
//! the line and the field (`map.toml:12: landmarks[1].arc_m: 13 is off the
//! route; valid: [0, 12.1] m`).

use crate::dataset::LandmarkKind;
use crate::error::{CoreError, Result};
use crate::tomldoc::{Limit, TomlDoc, check_limits, fmt_num, line_of_offset};
use crate::track::Side;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use toml::Spanned;
use toml::de::{DeTable, DeValue};

/// Value of the `format` key.
pub const FORMAT: &str = "tofpipe-map";
/// The format version this build writes and reads.
pub const VERSION: u32 = 1;

/// The range of every numeric field of a map file.
pub const LIMITS: &[Limit] = &[
    Limit::new("version", 1.0, VERSION as f64, ""),
    Limit::new("runs[].start_m", 0.0, 1e6, "m"),
    Limit::new("runs[].end_m", 0.0, 1e6, "m"),
    Limit::new("landmarks[].arc_m", 0.0, 1e6, "m"),
];

/// One pipe run of the route and the span of route arc length spent in it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapRun {
    /// The run's id (a scene's pipe id).
    pub id: String,
    /// Route arc length where the robot enters the run (m).
    pub start_m: f64,
    /// Route arc length where it leaves (m).
    pub end_m: f64,
}

/// One landmark along the route.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapLandmark {
    /// Stable id (a scene's `<node>:<run>` or `<node>:bend`).
    pub id: String,
    pub kind: LandmarkKind,
    /// The side of the pipe the landmark is seen on ([`Side::of_theta`]).
    pub side: Side,
    /// Route arc length of the landmark's near point (m).
    pub arc_m: f64,
}

/// A landmark map (module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LandmarkMap {
    pub format: String,
    pub version: u32,
    /// What the map was made from, e.g. a scene file's name.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub source: String,
    /// The route's runs, in route order.
    pub runs: Vec<MapRun>,
    #[serde(default)]
    pub landmarks: Vec<MapLandmark>,
}

/// Whether `text` is a tofpipe map file, valid or not: TOML whose `format`
/// is [`FORMAT`].
pub fn is_map_text(text: &str) -> bool {
    toml::from_str::<toml::Table>(text).ok().is_some_and(|t| t.get("format").and_then(|f| f.as_str()) == Some(FORMAT))
}

/// The dotted path (`landmarks[1].side`) of the deepest key or value of
/// `text` whose span holds byte `offset`.
fn field_at(text: &str, offset: usize) -> Option<String> {
    fn in_span(s: std::ops::Range<usize>, off: usize) -> bool {
        s.start <= off && off < s.end.max(s.start + 1)
    }
    fn value(v: &Spanned<DeValue<'_>>, path: String, off: usize) -> String {
        match v.get_ref() {
            DeValue::Table(t) => table(t, &path, off).unwrap_or(path),
            DeValue::Array(a) => {
                for (i, e) in a.iter().enumerate() {
                    let p = format!("{path}[{i}]");
                    let deeper = match e.get_ref() {
                        DeValue::Table(t) => table(t, &p, off),
                        _ => None,
                    };
                    if deeper.is_some() {
                        return deeper.unwrap_or(p);
                    }
                    if in_span(e.span(), off) {
                        return value(e, p, off);
                    }
                }
                path
            }
            _ => path,
        }
    }
    fn table(t: &DeTable<'_>, prefix: &str, off: usize) -> Option<String> {
        for (k, v) in t.iter() {
            let path = if prefix.is_empty() { k.get_ref().to_string() } else { format!("{prefix}.{}", k.get_ref()) };
            if in_span(k.span(), off) {
                return Some(path);
            }
            // Arrays of tables: an element's span need not cover its keys,
            // so look inside them whatever the span says.
            if in_span(v.span(), off) || matches!(v.get_ref(), DeValue::Array(_) | DeValue::Table(_)) {
                let found = value(v, path.clone(), off);
                if found != path || in_span(v.span(), off) {
                    return Some(found);
                }
            }
        }
        None
    }
    let root = DeTable::parse(text).ok()?;
    table(root.get_ref(), "", offset)
}

impl LandmarkMap {
    /// A map of `runs` and `landmarks` (validated; errors name
    /// `<built-in>`).
    pub fn new(source: impl Into<String>, runs: Vec<MapRun>, landmarks: Vec<MapLandmark>) -> Result<LandmarkMap> {
        let m = LandmarkMap { format: FORMAT.into(), version: VERSION, source: source.into(), runs, landmarks };
        m.validate_in(Path::new("<built-in>"), None)?;
        Ok(m)
    }

    /// Parses and validates a map; `path` names it in errors.
    pub fn from_toml_str(text: &str, path: &Path) -> Result<LandmarkMap> {
        let doc = TomlDoc::parse(text);
        let field_err = |field: &str, line: Option<usize>, message: String| CoreError::Field {
            path: path.to_path_buf(),
            line,
            field: field.to_string(),
            message,
        };
        let line_of = |field: &str| doc.as_ref().and_then(|d| d.line_of(field));
        // Syntax, then `format` and `version` before the schema: a file that
        // is not a map says so rather than listing its unknown keys.
        let table: toml::Table = toml::from_str(text).map_err(|e| {
            let line = e.span().map(|s| line_of_offset(text, s.start));
            field_err("", line, e.message().trim().to_string())
        })?;
        match table.get("format") {
            Some(toml::Value::String(f)) if f == FORMAT => {}
            Some(v) => return Err(field_err("format", line_of("format"), format!("{v}: expected \"{FORMAT}\" (not a tofpipe map)"))),
            None => return Err(field_err("format", None, format!("missing; a tofpipe map starts with format = \"{FORMAT}\""))),
        }
        match table.get("version") {
            Some(toml::Value::Integer(v)) if *v == VERSION as i64 => {}
            Some(v) => {
                return Err(field_err("version", line_of("version"), format!("{v}: this build reads map version {VERSION}")));
            }
            None => return Err(field_err("version", None, format!("missing; expected version = {VERSION}"))),
        }
        check_limits(&table, LIMITS).map_err(|e| field_err(&e.field, line_of(&e.field), e.message))?;
        let map: LandmarkMap = toml::from_str(text).map_err(|e| {
            let (line, field) = match e.span() {
                Some(s) => (Some(line_of_offset(text, s.start)), field_at(text, s.start).unwrap_or_default()),
                None => (None, String::new()),
            };
            field_err(&field, line, e.message().trim().to_string())
        })?;
        map.validate_in(path, Some(text))?;
        Ok(map)
    }

    /// Reads and validates a map file.
    pub fn load(path: &Path) -> Result<LandmarkMap> {
        let text = std::fs::read_to_string(path).map_err(|e| CoreError::io(path, e))?;
        LandmarkMap::from_toml_str(&text, path)
    }

    /// The map as TOML (with a header comment).
    pub fn to_toml_string(&self) -> Result<String> {
        let body = toml::to_string(self).map_err(|e| CoreError::Invalid { path: PathBuf::from("<built-in>"), message: e.to_string() })?;
        Ok(format!("# tofpipe landmark map (format described in tofpipe-core's map module)\n{body}"))
    }

    /// Writes the map to `path` atomically (temporary name, then rename).
    pub fn save(&self, path: &Path) -> Result<()> {
        self.validate_in(path, None)?;
        crate::fsutil::write_atomic(path, self.to_toml_string()?.as_bytes())
    }

    /// Checks the rules of the module docs.
    pub fn validate(&self) -> Result<()> {
        self.validate_in(Path::new("<built-in>"), None)
    }

    /// Route arc length where the first run starts.
    pub fn route_start_m(&self) -> f64 {
        self.runs.first().map_or(0.0, |r| r.start_m)
    }

    /// Route arc length where the last run ends.
    pub fn route_end_m(&self) -> f64 {
        self.runs.last().map_or(0.0, |r| r.end_m)
    }

    /// The run whose span holds `s` (the later one where two touch).
    pub fn run_at(&self, s: f64) -> Option<&MapRun> {
        self.runs.iter().rev().find(|r| r.start_m <= s && s <= r.end_m)
    }

    fn validate_in(&self, path: &Path, text: Option<&str>) -> Result<()> {
        let doc = text.and_then(TomlDoc::parse);
        let bad = |field: String, message: String| CoreError::Field {
            path: path.to_path_buf(),
            line: doc.as_ref().and_then(|d| d.line_of(&field)),
            field,
            message,
        };
        if self.format != FORMAT {
            return Err(bad("format".into(), format!("{:?}: expected \"{FORMAT}\" (not a tofpipe map)", self.format)));
        }
        if self.version != VERSION {
            return Err(bad("version".into(), format!("{}: this build reads map version {VERSION}", self.version)));
        }
        if self.runs.is_empty() {
            return Err(bad("runs".into(), "a map needs at least one run ([[runs]] id, start_m, end_m)".into()));
        }
        let limit = |p: &'static str| LIMITS.iter().find(|l| l.path == p).copied().unwrap_or(Limit::new(p, 0.0, 1e6, "m"));
        for (i, r) in self.runs.iter().enumerate() {
            let f = |k: &str| format!("runs[{i}].{k}");
            if r.id.trim().is_empty() {
                return Err(bad(f("id"), "must not be empty".into()));
            }
            limit("runs[].start_m").check(&f("start_m"), r.start_m).map_err(|e| bad(e.field, e.message))?;
            limit("runs[].end_m").check(&f("end_m"), r.end_m).map_err(|e| bad(e.field, e.message))?;
            if r.end_m <= r.start_m {
                return Err(bad(
                    f("end_m"),
                    format!("{} must be above start_m = {} (run {:?})", fmt_num(r.end_m), fmt_num(r.start_m), r.id),
                ));
            }
            if i > 0 {
                let prev = &self.runs[i - 1];
                if r.start_m < prev.end_m {
                    return Err(bad(
                        f("start_m"),
                        format!(
                            "{}: run {:?} begins before run {:?} ends at {} (runs must be in route order and must not overlap)",
                            fmt_num(r.start_m),
                            r.id,
                            prev.id,
                            fmt_num(prev.end_m)
                        ),
                    ));
                }
            }
        }
        let (lo, hi) = (self.route_start_m(), self.route_end_m());
        for (i, l) in self.landmarks.iter().enumerate() {
            let f = |k: &str| format!("landmarks[{i}].{k}");
            if l.id.trim().is_empty() {
                return Err(bad(f("id"), "must not be empty".into()));
            }
            limit("landmarks[].arc_m").check(&f("arc_m"), l.arc_m).map_err(|e| bad(e.field, e.message))?;
            if l.arc_m < lo || l.arc_m > hi {
                return Err(bad(
                    f("arc_m"),
                    format!("{} is off the route (landmark {:?}); valid: [{}, {}] m", fmt_num(l.arc_m), l.id, fmt_num(lo), fmt_num(hi)),
                ));
            }
            if self.run_at(l.arc_m).is_none() {
                let before = self.runs.iter().rfind(|r| r.end_m < l.arc_m).map(|r| r.id.as_str()).unwrap_or("");
                let after = self.runs.iter().find(|r| r.start_m > l.arc_m).map(|r| r.id.as_str()).unwrap_or("");
                return Err(bad(
                    f("arc_m"),
                    format!("{} lies in no run (landmark {:?}, in the gap between runs {before:?} and {after:?})", fmt_num(l.arc_m), l.id),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"format = "tofpipe-map"
version = 1
source = "test"

[[runs]]
id = "a"
start_m = 0.0
end_m = 3.0

[[runs]]
id = "b"
start_m = 3.0
end_m = 6.5

[[landmarks]]
id = "n:bend"
kind = "bend"
side = "left"
arc_m = 2.5

[[landmarks]]
id = "m:c"
kind = "t_junction"
side = "top"
arc_m = 5.25
"#;

    fn err(text: &str) -> String {
        LandmarkMap::from_toml_str(text, Path::new("m.toml")).unwrap_err().to_string()
    }

    #[test]
    fn a_map_round_trips_through_its_file() {
        let m = LandmarkMap::from_toml_str(GOOD, Path::new("m.toml")).unwrap();
        assert_eq!(m.runs.len(), 2);
        assert_eq!(m.landmarks[1], MapLandmark { id: "m:c".into(), kind: LandmarkKind::TJunction, side: Side::Top, arc_m: 5.25 });
        assert_eq!(m.run_at(2.9).unwrap().id, "a");
        assert_eq!(m.run_at(3.0).unwrap().id, "b");
        assert!(m.run_at(6.6).is_none());
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.toml");
        // Values that print with many digits survive too.
        let mut m2 = m.clone();
        m2.landmarks[0].arc_m = 0.1 + 0.2;
        m2.save(&p).unwrap();
        assert_eq!(LandmarkMap::load(&p).unwrap(), m2);
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1, "no temporary file left");
        let built = LandmarkMap::new("test", m.runs.clone(), m.landmarks.clone()).unwrap();
        assert_eq!(built, m);
    }

    #[test]
    fn bad_values_name_file_line_and_field() {
        // Off the route (line 25 sets the arc of landmarks[1]).
        let e = err(&GOOD.replace("arc_m = 5.25", "arc_m = 7.0"));
        assert_eq!(e, "m.toml:25: landmarks[1].arc_m: 7 is off the route (landmark \"m:c\"); valid: [0, 6.5] m");
        // In a gap between runs.
        let e = err(&GOOD.replace("start_m = 3.0", "start_m = 5.5").replace("arc_m = 5.25", "arc_m = 4.0"));
        assert_eq!(e, "m.toml:25: landmarks[1].arc_m: 4 lies in no run (landmark \"m:c\", in the gap between runs \"a\" and \"b\")");
        // Overlapping runs.
        let e = err(&GOOD.replace("start_m = 3.0", "start_m = 2.0"));
        assert_eq!(
            e,
            "m.toml:12: runs[1].start_m: 2: run \"b\" begins before run \"a\" ends at 3 (runs must be in route order and must not overlap)"
        );
        // A run that ends where it starts.
        let e = err(&GOOD.replace("end_m = 6.5", "end_m = 3.0").replace("arc_m = 5.25", "arc_m = 3.0"));
        assert_eq!(e, "m.toml:13: runs[1].end_m: 3 must be above start_m = 3 (run \"b\")");
        // NaN and a negative arc.
        let e = err(&GOOD.replace("arc_m = 2.5", "arc_m = nan"));
        assert_eq!(e, "m.toml:19: landmarks[0].arc_m: NaN is not a finite number; valid: [0, 1e6] m");
        let e = err(&GOOD.replace("end_m = 3.0", "end_m = -1.0"));
        assert_eq!(e, "m.toml:8: runs[0].end_m: -1 is out of range; valid: [0, 1e6] m");
        // An empty id.
        let e = err(&GOOD.replace("id = \"a\"", "id = \"\""));
        assert_eq!(e, "m.toml:6: runs[0].id: must not be empty");
    }

    #[test]
    fn schema_errors_name_file_line_and_field() {
        // Unknown key.
        let e = err(&GOOD.replace("side = \"top\"", "side = \"top\"\ncolour = \"red\""));
        assert!(e.starts_with("m.toml:25: landmarks[1].colour: unknown field `colour`"), "{e}");
        // Unknown side and kind.
        let e = err(&GOOD.replace("side = \"top\"", "side = \"up\""));
        assert!(e.starts_with("m.toml:24: landmarks[1].side: unknown variant `up`"), "{e}");
        let e = err(&GOOD.replace("kind = \"bend\"", "kind = \"elbow\""));
        assert!(e.starts_with("m.toml:17: landmarks[0].kind: unknown variant `elbow`"), "{e}");
        // Wrong type.
        let e = err(&GOOD.replace("start_m = 3.0", "start_m = \"3\""));
        assert!(e.starts_with("m.toml:12: runs[1].start_m: invalid type: string"), "{e}");
        // A missing field: the table's line.
        let e = err(&GOOD.replace("arc_m = 2.5\n", ""));
        assert!(e.starts_with("m.toml:") && e.contains("landmarks[0]") && e.contains("missing field `arc_m`"), "{e}");
        // Syntax.
        let e = err("format = \"tofpipe-map\"\nversion = 1\n[[runs]\n");
        assert!(e.starts_with("m.toml:3: "), "{e}");
    }

    #[test]
    fn other_formats_and_versions_are_refused() {
        let e = err(&GOOD.replace("format = \"tofpipe-map\"", "format = \"tofpipe-scene\""));
        assert_eq!(e, "m.toml:1: format: \"tofpipe-scene\": expected \"tofpipe-map\" (not a tofpipe map)");
        let e = err(&GOOD.replace("version = 1", "version = 2"));
        assert_eq!(e, "m.toml:2: version: 2: this build reads map version 1");
        let e = err("[[runs]]\nid = \"a\"\n");
        assert_eq!(e, "m.toml: format: missing; a tofpipe map starts with format = \"tofpipe-map\"");
        let e = err("format = \"tofpipe-map\"\nversion = 1\n");
        assert!(e.starts_with("m.toml: runs: missing field `runs`") || e.contains("runs"), "{e}");
        let e = err("format = \"tofpipe-map\"\nversion = 1\nruns = []\n");
        assert_eq!(e, "m.toml:3: runs: a map needs at least one run ([[runs]] id, start_m, end_m)");
    }
}
