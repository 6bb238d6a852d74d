//! `tofpipe diagnose`: hold measured frames against the simulation of
//! their twin, name the defect of the camera model that explains the
//! residual, fit its parameters, and check them on held-out frames
//! (docs/diagnose.md).
//!
//! 1. [`data`]: the measured frames (range and amplitude only), the twin
//!    (scene and poses) and its baseline render (the starting profile,
//!    noise off); residuals `r_meas - r_sim` and `ln(A_meas / A_sim)`,
//!    weighted by the starting profile's noise law.
//! 2. [`causes`]: the library, each cause fitted on the training frames.
//! 3. [`rank`]: greedy forward selection by an information criterion.
//! 4. Held-out frames: each named cause's residual rms before and after.
//! 5. [`output`]: `diagnosis.json`, `report.md` with residual maps,
//!    `profile.toml`.

pub mod causes;
pub mod data;
pub mod grasping;
pub mod holdout;
pub mod output;
pub mod paper;
pub mod rank;
pub mod recording;
pub mod spatial;
pub mod spread;
pub mod twin;

pub use holdout::Holdout;

use crate::error::{EvalError, Result};
use causes::{Context, Quantity};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// What to diagnose.
#[derive(Debug, Clone)]
pub struct Options {
    /// The measured frames: a dataset folder, a MESA folder or a
    /// measured-arrays sidecar ([`recording`]).
    pub measured: PathBuf,
    /// The twin's scene (default: the dataset's `scene.toml`).
    pub twin: Option<PathBuf>,
    /// The starting camera profile (name or file) and its overrides.
    pub camera: String,
    pub sets: Vec<String>,
    pub holdout: Holdout,
    /// Where to write (`None`: nothing is written).
    pub out: Option<PathBuf>,
    /// Show a progress bar.
    pub progress: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            measured: PathBuf::new(),
            twin: None,
            camera: "sr3000".into(),
            sets: Vec::new(),
            holdout: Holdout::default(),
            out: None,
            progress: false,
        }
    }
}

/// Format name of `diagnosis.json`.
pub const FORMAT: &str = "tofpipe-diagnosis";

/// The twin does not match when the median |range residual| of the
/// baseline exceeds this (m): beyond what any cause of the library
/// reaches at realistic values (wiggling and offsets stay within 0.1 m).
pub const MISMATCH_MEDIAN_M: f64 = 0.15;
/// ... or when fewer pixels than this fraction are valid in both.
pub const MISMATCH_MIN_VALID: f64 = 0.2;

/// Held-out check of one named cause.
#[derive(Debug, Clone, Serialize)]
pub struct HeldOut {
    pub quantity: Quantity,
    /// Weighted rms of the held-out residual with the causes ranked above
    /// applied, and with this one applied too.
    pub rms_before: f64,
    pub rms_after: f64,
}

/// One named cause.
#[derive(Debug, Clone, Serialize)]
pub struct NamedCause {
    pub cause: String,
    /// Its profile key (`sensor.<name>`), or `null` outside the sensor model.
    pub key: Option<String>,
    pub quantity: Quantity,
    pub parameters: BTreeMap<String, f64>,
    pub main_parameter: String,
    /// The starting profile's value of the main parameter.
    pub start: BTreeMap<String, f64>,
    pub explained_fraction: f64,
    /// What its side signature explains of the other residual.
    pub side_explained_fraction: Option<f64>,
    pub criterion_delta: f64,
    pub k: usize,
    pub n: usize,
    pub held_out: HeldOut,
    pub notes: Vec<String>,
    #[serde(skip)]
    pub profile_sets: Vec<String>,
    #[serde(skip)]
    pub pixel_map: Option<Vec<f64>>,
}

/// A cause that was tried in a round and not named, with why.
#[derive(Debug, Clone, Serialize)]
pub struct Candidate {
    pub round: usize,
    pub cause: String,
    pub explained_fraction: f64,
    pub criterion_delta: f64,
    pub verdict: String,
}

/// What is left of one residual after the named causes.
#[derive(Debug, Clone, Serialize)]
pub struct Left {
    /// Weighted rms on the training frames (m, or the log ratio).
    pub rms: f64,
    /// The rms the noise law (with its floor) predicts.
    pub noise_rms: f64,
    /// Weighted rms after a 9 x 9 box smoothing of each frame.
    pub smoothed_rms: f64,
    /// `sqrt(chi2 of the smoothed residual / chi2 of the residual)`: 1 for
    /// white noise at any level, large for structure.
    pub structure_index: f64,
    pub has_structure: bool,
}

/// One amplitude bin of the temporal spread, with the noise laws'
/// prediction there.
#[derive(Debug, Clone, Serialize)]
pub struct SpreadRow {
    pub amplitude: f64,
    pub pixels: usize,
    /// The measured spread (m).
    pub sigma_m: f64,
    /// The starting profile's law and the fitted law there (m).
    pub law_start_m: f64,
    pub law_fitted_m: f64,
}

/// The temporal spread per amplitude bin of the training and the held-out
/// frames (`spread`), where some pose has two frames or more.
#[derive(Debug, Clone, Serialize)]
pub struct SpreadTable {
    /// Which spread the bins hold: over the frames of one pose
    /// (`temporal`) or between neighbouring pixels of one frame
    /// (`spatial`).
    pub statistic: causes::noise::SpreadStatistic,
    pub train: Vec<SpreadRow>,
    pub held_out: Vec<SpreadRow>,
}

impl SpreadTable {
    pub fn new(a: &causes::noise::Assessment) -> SpreadTable {
        let rows = |bins: &[spread::Bin]| {
            bins.iter()
                .map(|b| SpreadRow {
                    amplitude: b.amplitude,
                    pixels: b.pixels,
                    sigma_m: b.sigma_m,
                    law_start_m: a.start.sigma_m(b.amplitude),
                    law_fitted_m: a.fitted.sigma_m(b.amplitude),
                })
                .collect()
        };
        SpreadTable { statistic: a.statistic, train: rows(&a.train_bins), held_out: rows(&a.held_bins) }
    }
}

/// The whole diagnosis.
#[derive(Debug, Clone, Serialize)]
pub struct Diagnosis {
    pub format: String,
    pub version: u32,
    pub measured: String,
    pub twin: String,
    pub camera: String,
    pub sets: Vec<String>,
    pub holdout: String,
    pub train_frames: Vec<usize>,
    pub held_out_frames: Vec<usize>,
    pub valid_fraction: f64,
    pub baseline: BTreeMap<String, f64>,
    pub causes: Vec<NamedCause>,
    pub candidates: Vec<Candidate>,
    pub unexplained: BTreeMap<String, Left>,
    /// The temporal spread per amplitude bin (absent without two frames
    /// of one pose).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub spread: Option<SpreadTable>,
    #[serde(skip)]
    pub maps: output::Maps,
}

fn progress(show: bool) -> indicatif::ProgressBar {
    if !show {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new_spinner();
    bar.set_style(
        indicatif::ProgressStyle::with_template("{spinner} diagnose: {msg} [{elapsed}]")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
    );
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    bar
}

/// Runs the diagnosis (and writes it when `opts.out` is set).
pub fn run(opts: &Options) -> Result<Diagnosis> {
    if let Some(out) = &opts.out {
        output::check_out_dir(out)?;
    }
    let derived = opts.twin.as_deref().and_then(|t| twin::parse(&t.to_string_lossy())).transpose()?;
    let rec = recording::open(&opts.measured)?;
    let bar = progress(opts.progress);
    let (twin, data) = match (rec, derived) {
        (Some(rec), Some(diameter)) => twin::load(opts, rec, diameter, &bar)?,
        (Some(rec), None) => {
            bar.finish_and_clear();
            let (d, start) = recording::run(opts, rec)?;
            if let Some(out) = &opts.out {
                output::write(out, &d, &start, None, None)?;
            }
            return Ok(d);
        }
        (None, Some(_)) => {
            return Err(EvalError::input(
                "--twin pipe:DIAMETER",
                format!(
                    "{} is a dataset: its twin is its scene.toml and its poses (or --twin SCENE); pipe:DIAMETER is for a recording without poses",
                    opts.measured.display()
                ),
            ));
        }
        (None, None) => data::load(&opts.measured, opts.twin.as_deref(), &opts.camera, &opts.sets, &opts.holdout, &bar)?,
    };
    let range0 = data.range_residual();
    let amp0 = data.amp_residual();
    check_match(&data, &range0, &twin)?;
    let cx = Context::new(&data, &twin, &bar);
    let ranked = rank::select(&cx, &range0, &amp0)?;
    let baseline = BTreeMap::from([
        ("range_rms_m".to_string(), rank::wrms(&data.w_range, &range0, None, &data.train)),
        ("log_amplitude_rms".to_string(), rank::wrms(&data.w_amp, &amp0, None, &data.train)),
        ("held_out_range_rms_m".to_string(), rank::wrms(&data.w_range, &range0, None, &data.held)),
        ("held_out_log_amplitude_rms".to_string(), rank::wrms(&data.w_amp, &amp0, None, &data.held)),
        ("noise_floor_range_m".to_string(), data.floor_range_m),
        ("noise_floor_log_amplitude".to_string(), data.floor_log_amplitude),
    ]);
    let maps = output::Maps::new(&data, &range0, &amp0, &ranked.range, &ranked.amp);
    let spread = causes::noise::assess(&causes::noise::StaticFrames::of_data(&data), &twin.start).map(|a| SpreadTable::new(&a));
    let d = Diagnosis {
        format: FORMAT.into(),
        version: 1,
        measured: opts.measured.display().to_string(),
        twin: twin.scene_path.display().to_string(),
        camera: opts.camera.clone(),
        sets: opts.sets.clone(),
        holdout: opts.holdout.to_string(),
        train_frames: data.train.clone(),
        held_out_frames: data.held.clone(),
        valid_fraction: data.valid_fraction,
        baseline,
        causes: ranked.named,
        candidates: ranked.candidates,
        unexplained: ranked.left,
        spread,
        maps,
    };
    bar.finish_and_clear();
    if let Some(out) = &opts.out {
        output::write(out, &d, &twin.start, Some(&data), twin.derived_scene.as_deref())?;
    }
    Ok(d)
}

/// A twin that does not fit the frames is an error, not a cause.
fn check_match(d: &data::Data, range0: &[Vec<f64>], twin: &data::Twin) -> Result<()> {
    let name = twin.scene_path.display();
    if d.valid_fraction < MISMATCH_MIN_VALID {
        return Err(EvalError::TwinMismatch(format!(
            "only {:.0} % of the pixels are valid in both the measured frames and the twin {name} (at least {:.0} % needed)",
            100.0 * d.valid_fraction,
            100.0 * MISMATCH_MIN_VALID
        )));
    }
    let mut abs: Vec<f64> =
        d.train.iter().flat_map(|&f| range0[f].iter().zip(&d.w_range[f]).filter(|(_, w)| **w > 0.0).map(|(r, _)| r.abs())).collect();
    if abs.is_empty() {
        return Err(EvalError::TwinMismatch(format!("no pixel of the training frames is valid in the twin {name}")));
    }
    abs.sort_by(f64::total_cmp);
    let med = abs[abs.len() / 2];
    if med > MISMATCH_MEDIAN_M {
        return Err(EvalError::TwinMismatch(format!(
            "the median |range residual| against the twin {name} is {med:.3} m, beyond any cause in the library \
             (a twin must reproduce the measured geometry to within {MISMATCH_MEDIAN_M} m)"
        )));
    }
    Ok(())
}
