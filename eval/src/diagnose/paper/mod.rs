//! `tofpipe diagnose --paper pipe-navigation`: the pipe-navigation paper's
//! measurements of its SR3000 held against the simulation
//! (docs/diagnose.md, "The pipe-navigation paper's observations").
//!
//! 1. [`observations`]: each measurement with the way it is computed from
//!    simulated runs ([`runs`]: render, navigate, score).
//! 2. [`fit`]: the free parameters fitted on a grid to the straight pipe's
//!    observations.
//! 3. [`variants`]: every observation computed with the starting profile,
//!    with each defect off in turn, and with the fitted profile; the defect
//!    whose removal moves an observation most is named as its cause.
//! 4. [`report`]: `DIR/paper.json`, `DIR/paper.md`, `DIR/profile.toml`.

pub mod fit;
pub mod observations;
pub mod report;
pub mod runs;
pub mod variants;

use crate::error::{EvalError, Result};
use observations::{OBSERVATIONS, SceneKey};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use variants::Variant;

/// The papers whose observations `--paper` computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Paper {
    /// "Robot navigation and obstacle detection in pipelines using
    /// time-of-flight imagery".
    PipeNavigation,
    /// "Grasping in depth maps of time-of-flight cameras"
    /// ([`crate::diagnose::grasping`]).
    Grasping,
}

/// What to run.
#[derive(Debug, Clone)]
pub struct PaperOptions {
    pub paper: Paper,
    /// The starting profile (name or file) and its overrides.
    pub camera: String,
    pub sets: Vec<String>,
    /// Only the straight pipe's observations (one frame a variant).
    pub quick: bool,
    pub out: PathBuf,
    pub progress: bool,
}

/// Format name of `paper.json`.
pub const FORMAT: &str = "tofpipe-paper-diagnosis";
/// The marker written first into `DIR`: a folder holding it may be
/// replaced by a later run.
pub const MARKER: &str = ".tofpipe-paper";

/// One observation's results.
#[derive(Debug, Clone, Serialize)]
pub struct ObservationResult {
    pub key: String,
    pub what: String,
    pub source: String,
    pub how: String,
    pub unit: String,
    pub measured: observations::Target,
    /// Per variant key: the simulated value (`None`: the runs gave none;
    /// why is in `notes`).
    pub values: BTreeMap<String, Option<f64>>,
    pub notes: BTreeMap<String, String>,
    /// Change of the value when each defect is switched off, largest
    /// first: `(defect, value(off) - value(defaults))`.
    pub changes: Vec<(String, f64)>,
    /// The defect whose removal moves the value most.
    pub cause: Option<String>,
    pub reproduced_by_defaults: Option<bool>,
    pub reproduced_by_fitted: Option<bool>,
}

/// A fitted free parameter.
#[derive(Debug, Clone, Serialize)]
pub struct FittedParam {
    pub key: String,
    pub why: String,
    pub start: f64,
    pub fitted: f64,
    pub grid: Vec<f64>,
}

/// The whole result (`paper.json`).
#[derive(Debug, Clone, Serialize)]
pub struct PaperDiagnosis {
    pub format: String,
    pub version: u32,
    pub paper: Paper,
    pub camera: String,
    pub sets: Vec<String>,
    pub quick: bool,
    pub variants: Vec<Variant>,
    pub observations: Vec<ObservationResult>,
    pub fit: FitResult,
}

/// The grid fit.
#[derive(Debug, Clone, Serialize)]
pub struct FitResult {
    pub observations: Vec<String>,
    pub params: Vec<FittedParam>,
    pub pull: f64,
    pub cost_start: f64,
    pub cost_fitted: f64,
    /// Every grid point.
    pub grid: Vec<fit::GridPoint>,
}

fn bar(show: bool, total: usize) -> indicatif::ProgressBar {
    if !show {
        return indicatif::ProgressBar::hidden();
    }
    let b = indicatif::ProgressBar::new(total as u64);
    b.set_style(
        indicatif::ProgressStyle::with_template("diagnose --paper {bar:30} {pos}/{len} runs, {msg} [{elapsed} / ~{duration}]")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    b
}

/// `dir` may take the result: it does not exist, is empty, or holds the
/// marker of an earlier run.
fn check_out_dir(dir: &Path) -> Result<()> {
    crate::diagnose::output::check_out_dir_marked(dir, MARKER, None)
}

/// The starting profile's entry at `key` (a dotted path).
pub(crate) fn profile_entry<'a>(table: &'a toml::Table, key: &str) -> Option<&'a toml::Value> {
    let (head, last) = key.rsplit_once('.').unwrap_or(("", key));
    let t = head.split('.').filter(|p| !p.is_empty()).try_fold(table, |t, p| t.get(p)?.as_table())?;
    t.get(last)
}

/// The starting profile's value at `key`, if numeric.
fn profile_value(table: &toml::Table, key: &str) -> Option<f64> {
    profile_entry(table, key).and_then(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)))
}

/// Runs the scenes of `keys` with `variant` under `work`, computes every
/// observation of `keys` from them, and removes the runs.
fn observe(
    opts: &PaperOptions,
    variant: &Variant,
    keys: &[&str],
    work: &Path,
    bar: &indicatif::ProgressBar,
) -> Result<BTreeMap<String, std::result::Result<f64, String>>> {
    let sets: Vec<String> = opts.sets.iter().cloned().chain(variant.sets.iter().cloned()).collect();
    let dir = work.join(&variant.key);
    let mut runs: BTreeMap<SceneKey, runs::SceneRun> = BTreeMap::new();
    for scene in observations::scenes_of(keys) {
        bar.set_message(format!("{} / {}", variant.label, scene.stem()));
        runs.insert(scene, runs::run_scene(scene, &opts.camera, &sets, &dir.join(scene.stem()))?);
        bar.inc(1);
    }
    let mut out = BTreeMap::new();
    for o in OBSERVATIONS.iter().filter(|o| keys.contains(&o.key)) {
        out.insert(o.key.to_string(), observations::compute(o, &runs)?);
    }
    drop(runs);
    std::fs::remove_dir_all(&dir).map_err(|e| EvalError::io(&dir, e))?;
    Ok(out)
}

/// Runs the comparison and writes it into `opts.out`.
pub fn run(opts: &PaperOptions) -> Result<PaperDiagnosis> {
    check_out_dir(&opts.out)?;
    let start = tofpipe_sim::profile::CameraProfile::load(&opts.camera, &opts.sets)?;
    let table = toml::Table::try_from(&start).map_err(|e| EvalError::input("--camera", e.to_string()))?;
    std::fs::create_dir_all(&opts.out).map_err(|e| EvalError::io(&opts.out, e))?;
    tofpipe_core::fsutil::write_atomic(&opts.out.join(MARKER), b"tofpipe diagnose --paper\n")?;
    let work = opts.out.join("work");
    if work.exists() {
        std::fs::remove_dir_all(&work).map_err(|e| EvalError::io(&work, e))?;
    }

    let keys: Vec<&str> = if opts.quick { fit::FITTED_OBSERVATIONS.to_vec() } else { OBSERVATIONS.iter().map(|o| o.key).collect() };
    let enabled = |name: &str| is_on(&table, name);
    let mut variants = vec![variants::defaults()];
    variants.extend(variants::defects_off(&enabled));
    let grid = fit::combinations();
    let per_variant = observations::scenes_of(&keys).len();
    let total = grid.len() + (variants.len() + 1) * per_variant;
    let bar = bar(opts.progress, total);

    // 1. The grid fit on the straight pipe.
    let starts: Vec<f64> = fit::FREE.iter().map(|f| profile_value(&table, f.key).unwrap_or(f.grid[0])).collect();
    let mut points = Vec::with_capacity(grid.len());
    for (i, params) in grid.iter().enumerate() {
        let v = Variant { key: format!("grid_{i:03}"), label: format!("grid {}/{}", i + 1, grid.len()), sets: fit::sets_of(params) };
        let got = observe(opts, &v, &fit::FITTED_OBSERVATIONS, &work, &bar)?;
        let values: Vec<Option<f64>> =
            fit::FITTED_OBSERVATIONS.iter().map(|k| got.get(*k).and_then(|r| r.as_ref().ok().copied())).collect();
        let cost = fit::cost(&values, params, &starts);
        points.push(fit::GridPoint { params: params.clone(), values, cost });
    }
    let best = points.iter().min_by(|a, b| a.cost.total_cmp(&b.cost)).cloned().ok_or_else(|| EvalError::input("fit", "empty grid"))?;
    let start_grid: Vec<f64> = fit::FREE.iter().zip(&starts).map(|(f, &s)| fit::nearest(f, s)).collect();
    let cost_start = points.iter().find(|p| p.params == start_grid).map_or(f64::NAN, |p| p.cost);
    let fitted_sets = fit::sets_of(&best.params);

    // 2. Every observation with each variant, and with the fitted profile.
    variants.push(variants::fitted(fitted_sets.clone()));
    let mut values: BTreeMap<String, BTreeMap<String, std::result::Result<f64, String>>> = BTreeMap::new();
    for v in &variants {
        let got = observe(opts, v, &keys, &work, &bar)?;
        for (k, r) in got {
            values.entry(k).or_default().insert(v.key.clone(), r);
        }
    }
    bar.finish_and_clear();
    if work.exists() {
        std::fs::remove_dir_all(&work).map_err(|e| EvalError::io(&work, e))?;
    }

    let observations = OBSERVATIONS.iter().filter(|o| keys.contains(&o.key)).map(|o| summarise(o, &variants, &values)).collect();
    let d = PaperDiagnosis {
        format: FORMAT.into(),
        version: 1,
        paper: opts.paper,
        camera: opts.camera.clone(),
        sets: opts.sets.clone(),
        quick: opts.quick,
        variants,
        observations,
        fit: FitResult {
            observations: fit::FITTED_OBSERVATIONS.iter().map(|s| s.to_string()).collect(),
            params: fit::FREE
                .iter()
                .zip(&starts)
                .zip(&best.params)
                .map(|((f, &s), &b)| FittedParam { key: f.key.into(), why: f.why.into(), start: s, fitted: b, grid: f.grid.to_vec() })
                .collect(),
            pull: fit::PULL,
            cost_start,
            cost_fitted: best.cost,
            grid: points,
        },
    };
    report::write(&opts.out, &d, &start, &fitted_sets)?;
    Ok(d)
}

/// Whether the starting profile has stage `name` on.
/// Each defect's change of a value (`value(off) - value(defaults)`),
/// largest first, and the defect of the largest change (its cause).
pub(crate) fn changes_and_cause(variants: &[Variant], vals: &BTreeMap<String, Option<f64>>) -> (Vec<(String, f64)>, Option<String>) {
    let def = vals.get("defaults").copied().flatten();
    let mut changes: Vec<(String, f64)> = variants
        .iter()
        .filter_map(|v| {
            let name = v.key.strip_prefix("no_")?;
            Some((name.to_string(), vals.get(&v.key).copied().flatten()? - def?))
        })
        .collect();
    changes.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()));
    let cause = changes.first().filter(|c| c.1 != 0.0).map(|c| c.0.clone());
    (changes, cause)
}

pub(crate) fn is_on(table: &toml::Table, name: &str) -> bool {
    profile_entry(table, &format!("sensor.{name}.enabled")).and_then(|e| e.as_bool()).unwrap_or(false)
}

fn summarise(
    o: &observations::Observation,
    variants: &[Variant],
    values: &BTreeMap<String, BTreeMap<String, std::result::Result<f64, String>>>,
) -> ObservationResult {
    let empty = BTreeMap::new();
    let got = values.get(o.key).unwrap_or(&empty);
    let mut vals = BTreeMap::new();
    let mut notes = BTreeMap::new();
    for v in variants {
        match got.get(&v.key) {
            Some(Ok(x)) => {
                vals.insert(v.key.clone(), Some(*x));
            }
            Some(Err(e)) => {
                vals.insert(v.key.clone(), None);
                notes.insert(v.key.clone(), e.clone());
            }
            None => {}
        }
    }
    let def = vals.get("defaults").copied().flatten();
    let (changes, cause) = changes_and_cause(variants, &vals);
    let fitted = vals.get("fitted").copied().flatten();
    ObservationResult {
        key: o.key.into(),
        what: o.what.into(),
        source: o.source.into(),
        how: o.how.into(),
        unit: o.unit.into(),
        measured: o.target,
        values: vals,
        notes,
        changes,
        cause,
        reproduced_by_defaults: def.map(|x| o.target.reproduced(x)),
        reproduced_by_fitted: fitted.map(|x| o.target.reproduced(x)),
    }
}
