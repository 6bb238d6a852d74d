//! `tofpipe diagnose --paper grasping`: the grasping paper's measurements
//! of its SR3000 (sections V.B-V.D) held against the simulation of its
//! table top (docs/diagnose.md, "The grasping paper's observations").
//!
//! Each observation is computed ([`measure`]) with the starting profile
//! and with each defect of the sensor model switched off in turn (the
//! variants of the pipe-navigation diagnosis); the defect whose removal
//! moves it most is named as its cause. Scenes: `tabletop.toml` (the
//! objects), `tables_reflectance.toml` (boards of three albedos seen at
//! three angles) and `wall_sweep.toml` (the stage-2 target). Writes
//! `DIR/grasping.json` and `DIR/grasping.md`.

pub mod measure;

use super::paper::observations::{Target, fmt};
use super::paper::variants::{self, Variant};
use crate::error::{EvalError, Result};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use tofpipe_sim::profile::CameraProfile;
use tofpipe_sim::scene::Scene;

/// Format name of `grasping.json`.
pub const FORMAT: &str = "tofpipe-grasping-diagnosis";
/// The marker of a folder a later run may replace.
pub const MARKER: &str = ".tofpipe-grasping";

/// One of the paper's observations.
pub struct Observation {
    pub key: &'static str,
    pub what: &'static str,
    pub source: &'static str,
    pub how: &'static str,
    pub unit: &'static str,
    pub target: Target,
}

/// The observations, as the paper states them. "About" is taken as within
/// 50 % of the value: the paper gives one example of each, no spread.
pub const OBSERVATIONS: [Observation; 7] = [
    Observation {
        key: "cylinder_radius_deficit",
        what: "a cylinder of radius 5 cm fitted with radius 4.25 cm",
        source: "section V.C",
        how: "true minus fitted radius of cylinder_large (r 5 cm) in tabletop.toml, fitted to its side's own pixels (gt.object, 1 cm clear of the caps)",
        unit: "mm",
        target: Target::Value { value: 7.5, relative: 0.5 },
    },
    Observation {
        key: "sphere_radius_deficit",
        what: "a sphere of radius 4.5 cm fitted with radius 4 cm",
        source: "section V.C",
        how: "true minus fitted radius of sphere_large (r 4.5 cm)",
        unit: "mm",
        target: Target::Value { value: 5.0, relative: 0.5 },
    },
    Observation {
        key: "cylinder_lean",
        what: "upright cylinders lean towards the camera by about 10 degrees",
        source: "section V.C",
        how: "mean over the three cylinders of the fitted axis's lean towards the camera from the table normal",
        unit: "deg",
        target: Target::Value { value: 10.0, relative: 0.5 },
    },
    Observation {
        key: "board_shift",
        what: "boards of other reflectance shifted in depth by up to 7.5 cm",
        source: "section V.B",
        how: "largest difference of the boards' measured shift (along the board centre's ray, albedo 0.15 / 0.45 / 0.85) at one viewing angle, over 25 / 35 / 50 degrees",
        unit: "mm",
        target: Target::Value { value: 75.0, relative: 0.5 },
    },
    Observation {
        key: "calibrated_table_error",
        what: "after the three-stage calibration the table board is measured with an error less than 5 mm",
        source: "section V.B",
        how: "after stage 2 (fitted on wall_sweep.toml with the same profile) and stage 3 (onto the known table), the rms over the table's pixels of the distance between the plane fitted to them and the true plane (the systematic error; the pixels' noise left out)",
        unit: "mm",
        target: Target::Below { limit: 5.0 },
    },
    Observation {
        key: "translation_error_auto",
        what: "translation errors of about 1.5 cm in automatic mode",
        source: "section V.D",
        how: "mean distance from the true centre of the objects the automatic mode finds, on the calibrated tabletop frame",
        unit: "mm",
        target: Target::Value { value: 15.0, relative: 0.5 },
    },
    Observation {
        key: "translation_error_manual",
        what: "translation errors of about 2.5 cm in manual mode",
        source: "section V.D",
        how: "mean over the curved objects, each fitted from its middle pixel with its radius held at the true one (a cone's shape fitted), as the paper's manual mode holds the shape",
        unit: "mm",
        target: Target::Value { value: 25.0, relative: 0.5 },
    },
];

/// One observation's results.
#[derive(Debug, Clone, Serialize)]
pub struct ObservationResult {
    pub key: String,
    pub what: String,
    pub source: String,
    pub how: String,
    pub unit: String,
    pub measured: Target,
    pub values: BTreeMap<String, Option<f64>>,
    pub notes: BTreeMap<String, String>,
    /// `(defect, value(off) - value(defaults))`, largest first.
    pub changes: Vec<(String, f64)>,
    pub cause: Option<String>,
    pub reproduced_by_defaults: Option<bool>,
}

/// `grasping.json`.
#[derive(Debug, Clone, Serialize)]
pub struct GraspingDiagnosis {
    pub format: String,
    pub version: u32,
    pub camera: String,
    pub sets: Vec<String>,
    pub variants: Vec<Variant>,
    pub observations: Vec<ObservationResult>,
    /// How many of the table top's non-plane objects the automatic mode
    /// found, per variant: (found, in view).
    pub auto_found: BTreeMap<String, (usize, usize)>,
}

/// What to run.
#[derive(Debug, Clone)]
pub struct GraspingOptions {
    pub camera: String,
    pub sets: Vec<String>,
    pub out: PathBuf,
    pub progress: bool,
}

fn scene(name: &str) -> Result<Scene> {
    Ok(Scene::load(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenes").join(format!("{name}.toml")))?)
}

/// Each observation's value, or why there is none, by key.
type Values = BTreeMap<&'static str, std::result::Result<f64, String>>;

/// Every observation of one profile, and (found, in view) of the
/// automatic mode.
fn observe(profile: &CameraProfile, scenes: &[Scene; 3]) -> Result<(Values, (usize, usize))> {
    let seed = 3;
    let [tabletop, boards, walls] = scenes;
    let top = measure::shots(tabletop, profile, seed)?;
    let top = top.first().ok_or_else(|| EvalError::input("tabletop.toml", "no frame"))?;
    let mut out = BTreeMap::new();
    let mm = |r: Result<f64>| r.map(|v| v * 1e3).map_err(|e| e.to_string());
    out.insert("cylinder_radius_deficit", mm(measure::shape_of(top, "cylinder_large").map(|(r, _)| 0.05 - r)));
    out.insert("sphere_radius_deficit", mm(measure::shape_of(top, "sphere_large").map(|(r, _)| 0.045 - r)));
    let leans: Vec<Result<f64>> = ["cylinder_large", "cylinder_thin", "cylinder_short"]
        .iter()
        .map(|id| measure::shape_of(top, id).and_then(|(_, l)| l.ok_or_else(|| EvalError::input(*id, "no axis"))))
        .collect();
    out.insert(
        "cylinder_lean",
        leans.into_iter().collect::<Result<Vec<f64>>>().map(|v| v.iter().sum::<f64>() / v.len() as f64).map_err(|e| e.to_string()),
    );
    // Boards: frames albedo-major, three tilts each.
    let shots = measure::shots(boards, profile, seed)?;
    let ids = ["board_15", "board_45", "board_85"];
    let mut shift = Ok(0.0f64);
    for tilt in 0..3 {
        let s: Result<Vec<f64>> = (0..3).map(|a| measure::board(&shots[3 * a + tilt], ids[a]).map(|(s, _)| s)).collect();
        shift = match (shift, s) {
            (Ok(m), Ok(s)) => {
                let (lo, hi) = s.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| (l.min(*v), h.max(*v)));
                Ok(m.max(hi - lo))
            }
            (Err(e), _) | (_, Err(e)) => Err(e),
        };
    }
    out.insert("board_shift", mm(shift));
    let walls = measure::shots(walls, profile, seed)?;
    let cal = measure::range_calibration(&walls, profile.ambiguity_range_m());
    let calibrated = cal.and_then(|c| measure::calibrated(top, Some(&c), "table"));
    let mut found = (0, 0);
    match calibrated {
        Ok((rms, range)) => {
            out.insert("calibrated_table_error", Ok(rms * 1e3));
            match measure::recognition(top, &range) {
                Ok(((auto, n, of), manual)) => {
                    found = (n, of);
                    out.insert("translation_error_auto", if auto.is_finite() { Ok(auto * 1e3) } else { Err("no object found".into()) });
                    out.insert("translation_error_manual", if manual.is_finite() { Ok(manual * 1e3) } else { Err("no fit".into()) });
                }
                Err(e) => {
                    out.insert("translation_error_auto", Err(e.to_string()));
                    out.insert("translation_error_manual", Err(e.to_string()));
                }
            }
        }
        Err(e) => {
            for k in ["calibrated_table_error", "translation_error_auto", "translation_error_manual"] {
                out.insert(k, Err(e.to_string()));
            }
        }
    }
    Ok((out, found))
}

/// Runs every variant and writes the folder.
pub fn run(opts: &GraspingOptions) -> Result<GraspingDiagnosis> {
    crate::diagnose::output::check_out_dir_marked(&opts.out, MARKER, None)?;
    let start = CameraProfile::load(&opts.camera, &opts.sets)?;
    let table = toml::Table::try_from(&start).map_err(|e| EvalError::input("--camera", e.to_string()))?;
    std::fs::create_dir_all(&opts.out).map_err(|e| EvalError::io(&opts.out, e))?;
    tofpipe_core::fsutil::write_atomic(&opts.out.join(MARKER), b"tofpipe diagnose --paper grasping\n")?;
    let scenes = [scene("tabletop")?, scene("tables_reflectance")?, scene("wall_sweep")?];
    let enabled = |name: &str| super::paper::is_on(&table, name);
    let mut vs = vec![variants::defaults()];
    vs.extend(variants::defects_off(&enabled));
    let bar = if opts.progress { indicatif::ProgressBar::new(vs.len() as u64) } else { indicatif::ProgressBar::hidden() };
    let mut values: BTreeMap<String, Values> = BTreeMap::new();
    let mut auto_found = BTreeMap::new();
    for v in &vs {
        bar.set_message(v.label.clone());
        let mut sets = opts.sets.clone();
        sets.extend(v.sets.iter().cloned());
        let profile = CameraProfile::load(&opts.camera, &sets)?;
        let (got, found) = observe(&profile, &scenes)?;
        values.insert(v.key.clone(), got);
        auto_found.insert(v.key.clone(), found);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let observations = OBSERVATIONS.iter().map(|o| summarise(o, &vs, &values)).collect();
    let d = GraspingDiagnosis {
        format: FORMAT.into(),
        version: 1,
        camera: opts.camera.clone(),
        sets: opts.sets.clone(),
        variants: vs,
        observations,
        auto_found,
    };
    tofpipe_core::fsutil::write_json_atomic(&opts.out.join("grasping.json"), &d)?;
    tofpipe_core::fsutil::write_atomic(&opts.out.join("grasping.md"), markdown(&d).as_bytes())?;
    Ok(d)
}

fn summarise(o: &Observation, vs: &[Variant], values: &BTreeMap<String, Values>) -> ObservationResult {
    let (mut vals, mut notes) = (BTreeMap::new(), BTreeMap::new());
    for v in vs {
        match values.get(&v.key).and_then(|m| m.get(o.key)) {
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
    let (changes, cause) = super::paper::changes_and_cause(vs, &vals);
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
    }
}

/// `grasping.md`: one table, a row per observation, a column per variant.
pub fn markdown(d: &GraspingDiagnosis) -> String {
    let mut s = format!(
        "# The grasping paper's observations against the `{}` profile\n\nEach value is simulated with the profile's defaults, then with each defect off in turn; the cause is the defect whose removal moves the value most.\n\n",
        d.camera
    );
    s += "| observation | measured | defaults |";
    for v in d.variants.iter().skip(1) {
        s += &format!(" {} |", v.label);
    }
    s += " cause |\n|---|---|---|";
    for _ in d.variants.iter().skip(1) {
        s += "---|";
    }
    s += "---|\n";
    for o in &d.observations {
        s += &format!("| {} ({}) | {} |", o.what, o.source, o.measured.describe(&o.unit));
        for v in &d.variants {
            s += &format!(" {} |", o.values.get(&v.key).copied().flatten().map_or("n/a".into(), fmt));
        }
        s += &format!(" {} |\n", o.cause.as_deref().map_or("-".into(), |c| format!("{c} ({})", variants::describe(c))));
    }
    s += "\nHow each is computed:\n\n";
    for o in &d.observations {
        s += &format!("- **{}** ({}): {}.", o.key, o.unit, o.how);
        for (k, n) in &o.notes {
            s += &format!(" {k}: {n}.");
        }
        s += "\n";
    }
    s += "\nThe automatic mode found, of the table top's non-plane objects in view:";
    for (k, (n, of)) in &d.auto_found {
        s += &format!(" {k} {n}/{of};");
    }
    s + "\n"
}

/// A summary for the terminal.
pub fn summary(d: &GraspingDiagnosis, out: &Path) -> String {
    let mut s = String::new();
    for o in &d.observations {
        let def = o.values.get("defaults").copied().flatten().map_or("n/a".into(), fmt);
        s += &format!(
            "{:<26} measured {:>10}  defaults {:>8} {}  cause {}\n",
            o.key,
            o.measured.describe(&o.unit),
            def,
            o.unit,
            o.cause.as_deref().unwrap_or("-")
        );
    }
    s + &format!("wrote {}/grasping.json, grasping.md", out.display())
}
