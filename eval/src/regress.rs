//! `tofpipe regress [--update] [--only NAME]`: the named scenarios of
//! `eval/baselines/` rendered, navigated and scored, each metric held
//! against its baseline (`docs/regress.md`).
//!
//! A baseline file `NAME.toml` (format `tofpipe-baseline`, version 1):
//!
//! ```toml
//! format = "tofpipe-baseline"
//! version = 1
//! [scenario]
//! scene = "../../scenes/t_junction.toml"   # relative to this file
//! camera = "sr3000"
//! sets = []                  # profile overrides, as render --set
//! scene_sets = []            # scene overrides, e.g. "defaults.albedo=0.3"
//! seed = 1
//! frames = 40                # optional: the first frames only
//! map = true                 # localise along the route's map
//! [metrics]
//! "landmarks.detection_rate" = { value = 0.93, tolerance = 0.05 }
//! ```
//!
//! A metric is worse when it moved in its bad direction
//! ([`crate::score::better`]) by more than its tolerance, and missing when
//! the scenario no longer produces it; either fails the run. `--update`
//! writes each scenario's metrics as its new baseline, keeping the
//! tolerances and giving new metrics [`default_tolerance`].

use crate::error::{EvalError, Result};
use crate::navigator::Navigator;
use crate::pipeline::Scenario;
use crate::score::{Better, ScoreSettings, better};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// `format` of a baseline file.
pub const FORMAT: &str = "tofpipe-baseline";
pub const VERSION: u32 = 1;

/// `tofpipe regress`'s arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct RegressCli {
    /// Rewrite the baselines with what the scenarios measure now (on
    /// purpose: after a change that is meant to move the figures).
    #[arg(long)]
    pub update: bool,
    /// Run only these scenarios (repeatable; the file name without .toml).
    #[arg(long)]
    pub only: Vec<String>,
    /// Folder of baseline files.
    #[arg(long, default_value = "eval/baselines")]
    pub baselines: PathBuf,
    /// Folder for the scenarios' datasets, runs and scores (one folder each).
    #[arg(long, default_value = "target/regress")]
    pub work: PathBuf,
    /// Navigation configuration (TOML) for the built-in navigator.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Score another navigator: a command with {data} and {run}, e.g. 'python3 nav.py {data} {run}'.
    #[arg(long)]
    pub navigator: Option<String>,
}

/// The `[scenario]` of a baseline file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioSpec {
    /// Scene file, relative to the baseline file.
    pub scene: PathBuf,
    pub camera: String,
    #[serde(default)]
    pub sets: Vec<String>,
    #[serde(default)]
    pub scene_sets: Vec<String>,
    pub seed: u64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frames: Option<usize>,
    #[serde(default)]
    pub map: bool,
}

/// A metric's expected value and how far it may move the bad way.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Expected {
    pub value: f64,
    pub tolerance: f64,
}

/// A baseline file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Baseline {
    pub format: String,
    pub version: u32,
    pub scenario: ScenarioSpec,
    #[serde(default)]
    pub metrics: BTreeMap<String, Expected>,
}

impl Baseline {
    /// Reads and checks a baseline file; errors name the file, and TOML's
    /// line and column.
    pub fn load(path: &Path) -> Result<Baseline> {
        let text = std::fs::read_to_string(path).map_err(|e| EvalError::io(path, e))?;
        let b: Baseline = toml::from_str(&text).map_err(|e| EvalError::input(path.display().to_string(), e.to_string()))?;
        if b.format != FORMAT || b.version != VERSION {
            return Err(EvalError::input(
                path.display().to_string(),
                format!("format {:?} version {}: this build reads {FORMAT:?} version {VERSION}", b.format, b.version),
            ));
        }
        for (name, e) in &b.metrics {
            if !(e.value.is_finite() && e.tolerance.is_finite() && e.tolerance >= 0.0) {
                return Err(EvalError::input(
                    format!("{}: metrics.\"{name}\"", path.display()),
                    format!("value {} tolerance {}: give a finite value and a finite tolerance >= 0", e.value, e.tolerance),
                ));
            }
        }
        Ok(b)
    }

    /// The scenario, its scene resolved against the file's folder.
    pub fn scenario(&self, path: &Path) -> Scenario {
        let base = path.parent().unwrap_or(Path::new("."));
        let s = &self.scenario;
        Scenario {
            scene: base.join(&s.scene),
            camera: s.camera.clone(),
            sets: s.sets.clone(),
            scene_sets: s.scene_sets.clone(),
            seed: Some(s.seed),
            frames: s.frames,
            map: s.map,
            previews: false,
        }
    }
}

/// The tolerance a metric gets when `--update` first writes it: rates and
/// shares 0.05 (a few frames of a window of 50); distances (`_m`) 5 mm
/// or 20 % of the value, whichever is larger (the sr3000 model's
/// range noise moves single errors by millimetres); percentages 3
/// points; counts 1.
pub fn default_tolerance(name: &str, value: f64) -> f64 {
    let leaf = name.rsplit('.').next().unwrap_or(name);
    if leaf.ends_with("_pct") {
        3.0
    } else if leaf.ends_with("_m") {
        (0.2 * value.abs()).max(0.005)
    } else if leaf.ends_with("false_tracks") {
        1.0
    } else if leaf.ends_with("length_ratio_median") {
        0.01
    } else {
        0.05
    }
}

/// One row of the comparison.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub scenario: String,
    pub metric: String,
    pub baseline: Option<Expected>,
    pub now: Option<f64>,
    pub verdict: Verdict,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Within the tolerance.
    Ok,
    /// Better by more than the tolerance (consider `--update`).
    Better,
    /// Worse by more than the tolerance.
    Worse,
    /// In the baseline, not measured now.
    Missing,
    /// Measured now, not in the baseline.
    New,
}

impl Verdict {
    pub fn fails(self) -> bool {
        matches!(self, Verdict::Worse | Verdict::Missing)
    }

    fn name(self) -> &'static str {
        match self {
            Verdict::Ok => "ok",
            Verdict::Better => "better",
            Verdict::Worse => "WORSE",
            Verdict::Missing => "MISSING",
            Verdict::New => "new",
        }
    }
}

/// Compares measured metrics with a baseline's.
pub fn compare(scenario: &str, expected: &BTreeMap<String, Expected>, now: &BTreeMap<String, f64>) -> Vec<Row> {
    let mut names: Vec<&String> = expected.keys().chain(now.keys()).collect();
    names.sort();
    names.dedup();
    names
        .into_iter()
        .map(|name| {
            let (b, n) = (expected.get(name).copied(), now.get(name).copied());
            let verdict = match (b, n) {
                (Some(_), None) => Verdict::Missing,
                (None, _) => Verdict::New,
                (Some(e), Some(v)) => {
                    // Positive: moved the good way.
                    let gain = match better(name) {
                        Better::Higher => v - e.value,
                        Better::Lower => e.value - v,
                    };
                    // A small margin for rounding in the file's decimal.
                    let tol = e.tolerance + 1e-9 * e.value.abs().max(1.0);
                    if gain < -tol {
                        Verdict::Worse
                    } else if gain > tol {
                        Verdict::Better
                    } else {
                        Verdict::Ok
                    }
                }
            };
            Row { scenario: scenario.to_string(), metric: name.clone(), baseline: b, now: n, verdict }
        })
        .collect()
}

/// The baseline files of `dir`, sorted by name, restricted to `only`.
pub fn baseline_files(dir: &Path, only: &[String]) -> Result<Vec<(String, PathBuf)>> {
    let rd = std::fs::read_dir(dir).map_err(|e| EvalError::io(dir, e))?;
    let mut files: Vec<(String, PathBuf)> = rd
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .filter_map(|p| Some((p.file_stem()?.to_string_lossy().into_owned(), p)))
        .collect();
    files.sort();
    for o in only {
        if !files.iter().any(|(n, _)| n == o) {
            let names: Vec<&str> = files.iter().map(|(n, _)| n.as_str()).collect();
            return Err(EvalError::input(
                format!("--only {o}"),
                format!("no {o}.toml in {}; the scenarios are: {}", dir.display(), names.join(", ")),
            ));
        }
    }
    if !only.is_empty() {
        files.retain(|(n, _)| only.contains(n));
    }
    if files.is_empty() {
        return Err(EvalError::input(dir.display().to_string(), "no baseline files (*.toml)"));
    }
    Ok(files)
}

fn fmt_value(v: Option<f64>) -> String {
    v.map_or_else(|| "-".into(), |v| format!("{v:.6}").trim_end_matches('0').trim_end_matches('.').to_string())
}

/// The table `regress` prints.
pub fn table(rows: &[Row]) -> String {
    let mut o = String::new();
    let _ = writeln!(o, "{:<22} {:<42} {:>12} {:>12} {:>10}  verdict", "scenario", "metric", "baseline", "now", "tolerance");
    for r in rows {
        let _ = writeln!(
            o,
            "{:<22} {:<42} {:>12} {:>12} {:>10}  {}",
            r.scenario,
            r.metric,
            fmt_value(r.baseline.map(|b| b.value)),
            fmt_value(r.now),
            fmt_value(r.baseline.map(|b| b.tolerance)),
            r.verdict.name()
        );
    }
    o
}

/// A number with 6 significant digits, as TOML (a float always has a point
/// or an exponent).
fn toml_num(v: f64) -> String {
    let t: toml::Value = toml::Value::Float(format!("{v:.5e}").parse().unwrap_or(v));
    t.to_string()
}

/// Writes `b` to `path` atomically: the scenario as a table, each metric
/// on one line as an inline table, values to 6 significant digits.
fn save(path: &Path, b: &Baseline) -> Result<()> {
    #[derive(Serialize)]
    struct Head<'a> {
        format: &'a str,
        version: u32,
        scenario: &'a ScenarioSpec,
    }
    let head = toml::to_string(&Head { format: &b.format, version: b.version, scenario: &b.scenario })
        .map_err(|e| EvalError::input(path.display().to_string(), e.to_string()))?;
    let mut text = String::from(
        "# A regression scenario of `tofpipe regress` (docs/regress.md). The\n\
         # metrics are rewritten by `tofpipe regress --update`; the\n\
         # tolerances are kept.\n",
    );
    text.push_str(&head);
    text.push_str("\n[metrics]\n");
    for (name, e) in &b.metrics {
        let _ = writeln!(text, "\"{name}\" = {{ value = {}, tolerance = {} }}", toml_num(e.value), toml_num(e.tolerance));
    }
    tofpipe_core::fsutil::write_atomic(path, text.as_bytes())?;
    Ok(())
}

pub fn run(cli: &RegressCli) -> Result<String> {
    let files = baseline_files(&cli.baselines, &cli.only)?;
    let nav = match &cli.navigator {
        Some(c) => Navigator::command(c)?,
        None => Navigator::BuiltIn { config: cli.config.clone() },
    };
    // Every file and scenario is checked before the first render.
    let mut loaded = Vec::new();
    for (name, path) in files {
        let b = Baseline::load(&path)?;
        let s = b.scenario(&path);
        s.validate().map_err(|e| EvalError::input(path.display().to_string(), e.to_string()))?;
        loaded.push((name, path, b, s));
    }
    let mut rows = Vec::new();
    let mut notes = Vec::new();
    for (name, path, mut b, s) in loaded {
        let t0 = std::time::Instant::now();
        eprintln!("regress: {name} ({}, {})", s.scene.display(), s.camera);
        let score = s.run(&nav, &cli.work.join(&name), &ScoreSettings::default(), None)?;
        let now = score.metrics();
        notes.push(format!("{name}: {} frames in {:.1} s -> {}", score.frames, t0.elapsed().as_secs_f64(), cli.work.join(&name).display()));
        if cli.update {
            b.metrics = now
                .iter()
                .map(|(k, &v)| {
                    (k.clone(), Expected { value: v, tolerance: b.metrics.get(k).map_or_else(|| default_tolerance(k, v), |e| e.tolerance) })
                })
                .collect();
            save(&path, &b)?;
            // Compared as written (rounded to 6 digits).
            b = Baseline::load(&path)?;
            notes.push(format!("{name}: baseline rewritten ({} metrics) -> {}", b.metrics.len(), path.display()));
        }
        rows.extend(compare(&name, &b.metrics, &now));
    }
    let mut out = table(&rows);
    for n in &notes {
        let _ = writeln!(out, "{n}");
    }
    let failed: Vec<&Row> = rows.iter().filter(|r| r.verdict.fails()).collect();
    if failed.is_empty() {
        let _ = write!(out, "regress: all {} metrics within their tolerance", rows.len());
        Ok(out)
    } else {
        let _ = write!(out, "regress: FAILED:");
        for r in &failed {
            let _ = write!(
                out,
                "\n  {} {}: {} (baseline {}, tolerance {}, now {})",
                r.scenario,
                r.metric,
                r.verdict.name().to_lowercase(),
                fmt_value(r.baseline.map(|b| b.value)),
                fmt_value(r.baseline.map(|b| b.tolerance)),
                fmt_value(r.now)
            );
        }
        Err(EvalError::Regression(out))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn verdicts_by_direction_and_tolerance() {
        let e = |v, t| Expected { value: v, tolerance: t };
        let expected: BTreeMap<String, Expected> = [
            ("landmarks.detection_rate".to_string(), e(0.90, 0.05)),
            ("landmarks.range_error_median_m".to_string(), e(0.010, 0.005)),
            ("paths.ok_rate".to_string(), e(0.5, 0.05)),
            ("localisation.rms_m".to_string(), e(0.02, 0.01)),
        ]
        .into();
        let now: BTreeMap<String, f64> = [
            ("landmarks.detection_rate".to_string(), 0.84),        // 0.06 lower: worse
            ("landmarks.range_error_median_m".to_string(), 0.014), // 4 mm up: within
            ("paths.ok_rate".to_string(), 0.60),                   // 0.10 higher: better
            ("tracks.false_tracks".to_string(), 0.0),              // not in the baseline
        ]
        .into();
        let rows = compare("s", &expected, &now);
        let v: BTreeMap<&str, Verdict> = rows.iter().map(|r| (r.metric.as_str(), r.verdict)).collect();
        assert_eq!(v["landmarks.detection_rate"], Verdict::Worse);
        assert_eq!(v["landmarks.range_error_median_m"], Verdict::Ok);
        assert_eq!(v["paths.ok_rate"], Verdict::Better);
        assert_eq!(v["localisation.rms_m"], Verdict::Missing);
        assert_eq!(v["tracks.false_tracks"], Verdict::New);
        // A lower-is-better metric 1 mm over its tolerance is worse.
        let rows = compare("s", &expected, &[("landmarks.range_error_median_m".to_string(), 0.016)].into());
        assert_eq!(rows.iter().find(|r| r.metric == "landmarks.range_error_median_m").unwrap().verdict, Verdict::Worse);
    }

    #[test]
    fn baseline_file_errors_name_the_file_and_key() {
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path().join("b.toml");
        std::fs::write(
            &p,
            "format = \"tofpipe-baseline\"\nversion = 1\n[scenario]\nscene = \"x.toml\"\ncamera = \"ideal\"\nseed = 1\nspeed = 3\n",
        )
        .unwrap();
        let e = Baseline::load(&p).unwrap_err().to_string();
        assert!(e.contains("b.toml") && e.contains("speed") && e.contains("line 7"), "{e}");
        std::fs::write(&p, "format = \"tofpipe-baseline\"\nversion = 2\n[scenario]\nscene = \"x.toml\"\ncamera = \"ideal\"\nseed = 1\n")
            .unwrap();
        assert!(Baseline::load(&p).unwrap_err().to_string().contains("version 2"));
    }
}
