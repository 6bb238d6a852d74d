//! Checks of hand-written TOML input (scenes, camera profiles, navigation
//! configurations) that a serde schema cannot express, in one place:
//!
//! - [`TomlDoc::line_of`]: the line of a field given by its dotted path
//!   (`sensor.psf.core.weight`, `obstacles[2].offset_m`), so that an error
//!   found after deserialising (a value out of range) still names its line;
//! - [`Limit`] and [`check_limits`]: every number of a document (TOML allows
//!   `nan` and `inf`; no number tofpipe reads may be either) held
//!   against a table of documented intervals, one entry per field
//!   (`nodes[].position[]`: `[]` stands for any array index), so that a
//!   file format's ranges are written down once, next to its schema, and
//!   serve both the check and its documentation;
//! - [`check_range`]: one finite value inside a closed interval.

use toml::Spanned;
use toml::de::{DeTable, DeValue};

/// A parsed TOML document with the spans of every key and value.
pub struct TomlDoc<'a> {
    text: &'a str,
    root: Spanned<DeTable<'a>>,
}

/// A value that is not valid: the dotted field and what is wrong (the
/// caller adds the file and line).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {message}")]
#[non_exhaustive]
pub struct FieldError {
    /// Dotted path of the field, e.g. `trajectory.mount.yaw_deg`.
    pub field: String,
    /// The value and why it is invalid, e.g. `NaN is not a finite number;
    /// valid: (0, 10] m`.
    pub message: String,
}

impl FieldError {
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        FieldError { field: field.into(), message: message.into() }
    }
}

/// A number as a person would write it: plain from 1e-4 to below 1e6,
/// otherwise in exponent notation (`1e300`, not 301 digits).
pub fn fmt_num(v: f64) -> String {
    if v == 0.0 || !v.is_finite() || (1e-4..1e6).contains(&v.abs()) { format!("{v}") } else { format!("{v:e}") }
}

/// Checks that `value` is finite and within `[lo, hi]` (`unit` for the
/// message, e.g. "m").
pub fn check_range(field: &str, value: f64, lo: f64, hi: f64, unit: &'static str) -> Result<(), FieldError> {
    Limit { path: "", lo, hi, lo_open: false, unit }.check(field, value)
}

/// The documented range of one numeric field: `[lo, hi]`, or `(lo, hi]`
/// where the lower end is excluded (a width that must be positive).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limit {
    /// Dotted path; `[]` matches any array index (`obstacles[].size_m[]`).
    pub path: &'static str,
    pub lo: f64,
    pub hi: f64,
    /// The lower end is excluded.
    pub lo_open: bool,
    /// Unit for messages and documentation ("m", "degrees", "" for none).
    pub unit: &'static str,
}

impl Limit {
    /// `[lo, hi]`.
    pub const fn new(path: &'static str, lo: f64, hi: f64, unit: &'static str) -> Self {
        Limit { path, lo, hi, lo_open: false, unit }
    }

    /// `(lo, hi]`.
    pub const fn above(path: &'static str, lo: f64, hi: f64, unit: &'static str) -> Self {
        Limit { path, lo, hi, lo_open: true, unit }
    }

    /// True if `v` is finite and in the range.
    pub fn contains(&self, v: f64) -> bool {
        v.is_finite() && (if self.lo_open { v > self.lo } else { v >= self.lo }) && v <= self.hi
    }

    /// The range as written in messages and docs: `(0, 10] m`.
    pub fn range(&self) -> String {
        let unit = if self.unit.is_empty() { String::new() } else { format!(" {}", self.unit) };
        format!("{}{}, {}]{unit}", if self.lo_open { '(' } else { '[' }, fmt_num(self.lo), fmt_num(self.hi))
    }

    /// Checks the value of `field` (a concrete path such as `nodes[2].position[0]`).
    pub fn check(&self, field: &str, v: f64) -> Result<(), FieldError> {
        if !v.is_finite() {
            return Err(FieldError::new(field, format!("{} is not a finite number; valid: {}", fmt_num(v), self.range())));
        }
        if !self.contains(v) {
            return Err(FieldError::new(field, format!("{} is out of range; valid: {}", fmt_num(v), self.range())));
        }
        Ok(())
    }
}

/// `path` with every array index replaced by `[]`.
pub fn pattern_of(path: &str) -> String {
    let mut out = String::with_capacity(path.len());
    let mut in_index = false;
    for c in path.chars() {
        match c {
            '[' => {
                in_index = true;
                out.push_str("[]");
            }
            ']' => in_index = false,
            _ if in_index => {}
            _ => out.push(c),
        }
    }
    out
}

/// Every number (integer or float) of `table` with its dotted path, in
/// key order.
pub fn numbers(table: &toml::Table) -> Vec<(String, f64)> {
    fn walk(prefix: String, v: &toml::Value, out: &mut Vec<(String, f64)>) {
        match v {
            toml::Value::Integer(i) => out.push((prefix, *i as f64)),
            toml::Value::Float(f) => out.push((prefix, *f)),
            toml::Value::Array(a) => a.iter().enumerate().for_each(|(i, v)| walk(format!("{prefix}[{i}]"), v, out)),
            toml::Value::Table(t) => {
                t.iter().for_each(|(k, v)| walk(if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") }, v, out))
            }
            _ => {}
        }
    }
    let mut out = Vec::new();
    table.iter().for_each(|(k, v)| walk(k.clone(), v, &mut out));
    out
}

/// Holds every number of `table` against `limits`; the first that is not
/// finite or outside its field's range is the error. Numbers of fields
/// without an entry are not checked (a test of each format asserts that
/// its table covers every numeric field).
pub fn check_limits(table: &toml::Table, limits: &[Limit]) -> Result<(), FieldError> {
    for (path, v) in numbers(table) {
        let pat = pattern_of(&path);
        if let Some(l) = limits.iter().find(|l| l.path == pat) {
            l.check(&path, v)?;
        } else if !v.is_finite() {
            return Err(FieldError::new(path, format!("{} is not a finite number", fmt_num(v))));
        }
    }
    Ok(())
}

/// The numeric fields of `table` that `limits` has no entry for (for the
/// completeness tests of each format).
pub fn unlimited_fields(table: &toml::Table, limits: &[Limit]) -> Vec<String> {
    let mut out: Vec<String> =
        numbers(table).into_iter().map(|(p, _)| pattern_of(&p)).filter(|p| !limits.iter().any(|l| l.path == p)).collect();
    out.dedup();
    out
}

/// 1-based line of byte offset `offset` in `text`.
pub fn line_of_offset(text: &str, offset: usize) -> usize {
    text.as_bytes()[..offset.min(text.len())].iter().filter(|&&b| b == b'\n').count() + 1
}

/// One step of a dotted path: a key or an array index.
enum Step<'p> {
    Key(&'p str),
    Index(usize),
}

fn steps(path: &str) -> Vec<Step<'_>> {
    let mut out = Vec::new();
    for part in path.split('.') {
        let (key, mut rest) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        if !key.is_empty() {
            out.push(Step::Key(key));
        }
        while let Some(close) = rest.find(']') {
            if let Ok(i) = rest[1..close].parse() {
                out.push(Step::Index(i));
            }
            rest = &rest[close + 1..];
        }
    }
    out
}

impl<'a> TomlDoc<'a> {
    /// Parses `text`; `None` if it is not valid TOML (the serde parse of the
    /// same text reports that error with its line).
    pub fn parse(text: &'a str) -> Option<TomlDoc<'a>> {
        DeTable::parse(text).ok().map(|root| TomlDoc { text, root })
    }

    /// The line of the value at dotted `path`; where the path goes deeper
    /// than the document (a default that was not written), the line of the
    /// deepest table that exists, and `None` if not even the first key does.
    pub fn line_of(&self, path: &str) -> Option<usize> {
        let mut span: Option<std::ops::Range<usize>> = None;
        let mut table: Option<&DeTable<'a>> = Some(self.root.get_ref());
        let mut array: Option<&[Spanned<DeValue<'a>>]> = None;
        for step in steps(path) {
            let next = match (step, table, array) {
                (Step::Key(k), Some(t), _) => t.iter().find(|(key, _)| key.get_ref().as_ref() == k).map(|(_, v)| v),
                (Step::Index(i), _, Some(a)) => a.get(i),
                _ => None,
            };
            let Some(v) = next else { break };
            span = Some(v.span());
            (table, array) = match v.get_ref() {
                DeValue::Table(t) => (Some(t), None),
                DeValue::Array(a) => (None, Some(&a[..])),
                _ => (None, None),
            };
        }
        span.map(|s| line_of_offset(self.text, s.start))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = "a = 1.0\n[b]\nc = 2\n[[d]]\ne = 3.0\n[[d]]\ne = nan\nf = [1.0, -inf]\n";

    #[test]
    fn line_of_finds_keys_tables_and_array_elements() {
        let doc = TomlDoc::parse(TEXT).unwrap();
        assert_eq!(doc.line_of("a"), Some(1));
        assert_eq!(doc.line_of("b.c"), Some(3));
        assert_eq!(doc.line_of("d[0].e"), Some(5));
        assert_eq!(doc.line_of("d[1].e"), Some(7));
        assert_eq!(doc.line_of("d[1].f[1]"), Some(8));
        // A default that was not written: the deepest table that exists.
        assert_eq!(doc.line_of("b.missing"), doc.line_of("b"));
        assert_eq!(doc.line_of("nothing.here"), None);
    }

    #[test]
    fn limits_hold_every_number_against_its_pattern() {
        const L: &[Limit] = &[Limit::new("a", 0.0, 2.0, "m"), Limit::new("d[].e", -1.0, 5.0, ""), Limit::new("d[].f[]", 0.0, 1.0, "")];
        let t: toml::Table = toml::from_str("a = 1.0\n[[d]]\ne = 3\nf = [0.5, 0.25]\n").unwrap();
        assert_eq!(check_limits(&t, L), Ok(()));
        assert_eq!(pattern_of("d[12].f[3]"), "d[].f[]");
        let t: toml::Table = toml::from_str("a = 1.0\n[[d]]\ne = 3\n[[d]]\ne = 2\nf = [0.5, 1.5]\n").unwrap();
        assert_eq!(check_limits(&t, L).unwrap_err().to_string(), "d[1].f[1]: 1.5 is out of range; valid: [0, 1]");
        let t: toml::Table = toml::from_str("a = 1.0\nz = 7\n[b]\nc = 1e300\n").unwrap();
        assert_eq!(unlimited_fields(&t, L), vec!["b.c".to_string(), "z".to_string()]);
        let t: toml::Table = toml::from_str("z = nan\n").unwrap();
        assert!(check_limits(&t, L).unwrap_err().message.contains("finite"));
    }

    #[test]
    fn ranges_reject_nan_inf_and_out_of_bounds() {
        assert!(check_range("x", 0.5, 0.0, 1.0, "").is_ok());
        assert_eq!(check_range("x", f64::NAN, 0.0, 1.0, "").unwrap_err().message, "NaN is not a finite number; valid: [0, 1]");
        assert_eq!(check_range("x", 2.0, 0.0, 1.0, "m").unwrap_err().to_string(), "x: 2 is out of range; valid: [0, 1] m");
        assert_eq!(Limit::above("x", 0.0, 1e300, "").check("x", 0.0).unwrap_err().to_string(), "x: 0 is out of range; valid: (0, 1e300]");
        assert!(Limit::above("x", 0.0, 1.0, "").check("x", 1e-9).is_ok());
    }
}
