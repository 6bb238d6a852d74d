//! What `--measured` names, and the diagnosis of a recording without a
//! twin.
//!
//! | `--measured` | input |
//! |---|---|
//! | a folder with `dataset.json` | a tofpipe dataset: the twin-based diagnosis (`data`) |
//! | a folder of `*.dat` files | MESA SwissRanger text exports (`tofpipe_core::mesa`), the camera standing still |
//! | a `.toml` sidecar (`format = "tofpipe-measured"`), or a folder holding exactly one | measured NumPy arrays (`tofpipe_core::measured`), the camera standing still |
//!
//! A recording has no poses, so no twin can be rendered for it: only the
//! causes that need none are fitted, which today is the noise law. The
//! others name a twin's expected value in their signature and are listed
//! as not fitted, with why. `--holdout recording:PATH` holds out another
//! recording of the same camera (the fit is on every frame of
//! `--measured`); `every:N` and `frames:A-B` split the recording's own
//! frames, and need two held-out frames for a held-out spread.
//!
//! **Which spread.** A recording is one pose (the camera standing still).
//! Where its training frames are two or more, the law is fitted to their
//! temporal spread (`spread`). Where it has a single frame (an averaged
//! frame, as the MLX75027 sets hold), there is no temporal spread, and the
//! law is fitted to the spatial spread of that frame (`spatial`: second
//! differences between neighbouring pixels); the held-out recording is
//! then binned the same way, and the halves of the consistency check are
//! the left and right halves of the image. A single frame with `every:N`
//! or `frames:A-B` is fitted without a held-out check. Which statistic was
//! used is said in the noise cause's notes, its candidate verdict and the
//! diagnosis's `twin` line.
//!
//! A recording smaller than the profile's frame in both directions (a crop
//! of the sensor, as the letters set's 640 x 385) is taken, with a note:
//! the noise law does not depend on the pixel's position.

use super::causes::intrinsics;
use super::causes::noise::{self, SpreadBins, SpreadStatistic, StaticFrames};
use super::spatial::{self, Image, Selection};
use super::spread::FrameView;
use super::{Candidate, Diagnosis, Holdout, NamedCause, Options, SpreadTable};
use crate::error::{EvalError, Result};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use tofpipe_core::frame::{Frame, channels};
use tofpipe_core::measured::MeasuredRecording;
use tofpipe_core::recording::{FrameSource, MesaFolder};
use tofpipe_sim::profile::{C, CameraProfile};

/// Format name of a measured-arrays sidecar.
pub const SIDECAR_FORMAT: &str = "tofpipe-measured";

/// What `--measured` names.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Input {
    Dataset(PathBuf),
    Mesa(PathBuf),
    /// The sidecar file.
    Arrays(PathBuf),
}

const VALID: &str = "expected a tofpipe dataset folder (dataset.json), a folder of MESA exports (*.dat), \
                     or a measured-arrays sidecar (.toml with format = \"tofpipe-measured\", or a folder holding one)";

fn is_sidecar(p: &Path) -> bool {
    p.extension().is_some_and(|e| e.eq_ignore_ascii_case("toml"))
        && std::fs::read_to_string(p)
            .ok()
            .and_then(|t| t.parse::<toml::Table>().ok())
            .is_some_and(|t| t.get("format").and_then(|f| f.as_str()) == Some(SIDECAR_FORMAT))
}

/// Decides what `path` is (module docs); an error names what it holds.
pub fn classify(path: &Path) -> Result<Input> {
    let what = format!("--measured {}", path.display());
    if path.is_file() {
        return if is_sidecar(path) {
            Ok(Input::Arrays(path.to_path_buf()))
        } else {
            Err(EvalError::input(what, format!("is a file; {VALID}")))
        };
    }
    if !path.is_dir() {
        return Err(EvalError::input(what, format!("no such file or folder; {VALID}")));
    }
    if path.join("dataset.json").is_file() {
        return Ok(Input::Dataset(path.to_path_buf()));
    }
    let entries: Vec<PathBuf> =
        std::fs::read_dir(path).map_err(|e| EvalError::io(path, e))?.filter_map(|e| e.ok().map(|e| e.path())).collect();
    if entries.iter().any(|p| p.is_file() && p.extension().is_some_and(|e| e.eq_ignore_ascii_case("dat"))) {
        return Ok(Input::Mesa(path.to_path_buf()));
    }
    let sidecars: Vec<&PathBuf> = entries.iter().filter(|p| p.is_file() && is_sidecar(p)).collect();
    match sidecars.as_slice() {
        [one] => Ok(Input::Arrays((*one).clone())),
        [] => {
            let mut names: Vec<String> = entries.iter().filter_map(|p| p.file_name().map(|n| n.to_string_lossy().to_string())).collect();
            names.sort();
            let shown = if names.is_empty() {
                "it is empty".to_string()
            } else {
                format!(
                    "it holds {}{}",
                    names.iter().take(6).cloned().collect::<Vec<_>>().join(", "),
                    if names.len() > 6 { ", ..." } else { "" }
                )
            };
            Err(EvalError::input(what, format!("is not a recording: {shown}; {VALID}")))
        }
        many => Err(EvalError::input(
            what,
            format!(
                "holds {} measured sidecars; name one of them: {}",
                many.len(),
                many.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
            ),
        )),
    }
}

/// The frames of a recording: range (m) and amplitude (counts).
pub struct Recorded {
    pub path: PathBuf,
    pub describe: String,
    pub width: usize,
    pub height: usize,
    /// Its modulation, where the files say (a sidecar does; MESA exports
    /// do not).
    pub modulation_hz: Option<f64>,
    pub frames: Vec<super::data::Measured>,
    /// The whole frames, where they carry per-pixel rays (`x`, `y`, `z`:
    /// MESA exports), for the `intrinsics` cause.
    pub rays: Option<Vec<Frame>>,
}

fn keep(f: &Frame) -> Result<super::data::Measured> {
    Ok(super::data::Measured { range: f.channel(channels::RANGE)?.to_vec(), amplitude: f.channel(channels::AMPLITUDE)?.to_vec() })
}

/// Reads a recording (a MESA folder or a sidecar); `None` for a dataset.
pub fn open(path: &Path) -> Result<Option<Recorded>> {
    match classify(path)? {
        Input::Dataset(_) => Ok(None),
        Input::Mesa(dir) => {
            let m = MesaFolder::open(&dir)?;
            let full = (0..m.len()).map(|i| m.read_frame(i).map_err(EvalError::from)).collect::<Result<Vec<_>>>()?;
            let frames = full.iter().map(keep).collect::<Result<Vec<_>>>()?;
            Ok(Some(Recorded {
                describe: format!("MESA folder, {} frames (*.dat)", m.len()),
                width: m.camera.width,
                height: m.camera.height,
                modulation_hz: None,
                frames,
                rays: Some(full),
                path: dir,
            }))
        }
        Input::Arrays(sidecar) => {
            let r = MeasuredRecording::open(&sidecar).map_err(tofpipe_core::CoreError::from)?;
            let frames = (0..r.len())
                .map(|i| r.frame(i).map_err(|e| EvalError::from(tofpipe_core::CoreError::from(e))).and_then(|f| keep(&f)))
                .collect::<Result<Vec<_>>>()?;
            Ok(Some(Recorded {
                describe: r.describe(),
                width: r.width(),
                height: r.height(),
                modulation_hz: Some(r.sidecar().modulation_hz),
                frames,
                rays: None,
                path: sidecar,
            }))
        }
    }
}

/// The causes that need a twin, and why each cannot be fitted without one.
pub const NEEDS_A_TWIN: [(&str, &str); 7] = [
    ("range_offset", "a constant range error is measured against true distances, which only a twin gives"),
    ("wiggling", "the range error against phase is measured against true distances"),
    ("vignetting", "the amplitude fall-off across the image is measured against the scene's reflectance and geometry"),
    ("amplitude_bias", "the range error against amplitude is measured against true distances"),
    ("psf", "its signature is a render of the twin with more scattering"),
    ("multipath", "its signature is a render of the twin with other bounces"),
    (
        "fpn",
        "per-pixel offsets are measured against true distances; the same pixel's offset is the same in every frame of a static camera, so temporal spread cannot see it",
    ),
];

/// An exponent other than 0 is used when it lowers the range dependence
/// of the spread to this fraction of the amplitude's as given (assumed: a
/// clear gain, not a fluctuation).
pub const AMPLITUDE_EXPONENT_GAIN: f64 = 0.5;

/// Diagnoses a recording (module docs).
pub fn run(opts: &Options, rec: Recorded) -> Result<(Diagnosis, CameraProfile)> {
    if opts.twin.is_some() {
        return Err(EvalError::input(
            "--twin",
            format!("{} is a recording without poses ({}); a twin needs a tofpipe dataset's poses", rec.path.display(), rec.describe),
        ));
    }
    let mut start = CameraProfile::load(&opts.camera, &opts.sets)?;
    let (pw, ph) = (start.optics.width, start.optics.height);
    if rec.width > pw || rec.height > ph {
        return Err(EvalError::input(
            format!("--camera {}", opts.camera),
            format!(
                "the profile's frames are {pw} x {ph} pixels, the recording's {} x {}; give a profile of the measured camera's size",
                rec.width, rec.height
            ),
        ));
    }
    let mut notes = Vec::new();
    if (rec.width, rec.height) != (pw, ph) {
        notes.push(format!(
            "the recording's {} x {} frames are taken as a crop of the profile's {pw} x {ph} (the noise law does not depend on the pixel's position)",
            rec.width, rec.height
        ));
    }
    match rec.modulation_hz {
        Some(f) if (f - start.modulation_hz).abs() > 1e-6 * start.modulation_hz => {
            notes.push(format!("the recording modulates at {f} Hz, the profile at {} Hz: the recording's is used", start.modulation_hz));
            start.modulation_hz = f;
        }
        Some(_) => {}
        None => notes.push(format!("the files do not say the modulation: the profile's {} Hz is assumed", start.modulation_hz)),
    }
    let n = rec.frames.len();
    let mut sizes = vec![(rec.width, rec.height); n];
    let mut frames = rec.frames;
    let rays = rec.rays;
    let mut held_rays: Option<Vec<Frame>> = None;
    let (groups, train, held, holdout_note) = match &opts.holdout {
        Holdout::Recording(other) => {
            let o = open(other)?.ok_or_else(|| {
                EvalError::input(
                    format!("--holdout {}", opts.holdout),
                    "is a tofpipe dataset; recording:PATH takes a recording without poses",
                )
            })?;
            // A single-frame recording's spatial spread is binned frame by
            // frame, so the held-out frames may be another crop of the
            // sensor; the temporal spread pools pixels of one size.
            let spatial = n < 2;
            if (o.width, o.height) != (rec.width, rec.height) && !(spatial && o.width <= pw && o.height <= ph) {
                return Err(EvalError::input(
                    format!("--holdout {}", opts.holdout),
                    format!("its frames are {} x {}, the measured {} x {}", o.width, o.height, rec.width, rec.height),
                ));
            }
            sizes.extend(std::iter::repeat_n((o.width, o.height), o.frames.len()));
            held_rays = o.rays;
            let m = o.frames.len();
            frames.extend(o.frames);
            (
                vec![(0..n).collect(), (n..n + m).collect()],
                (0..n).collect(),
                (n..n + m).collect(),
                format!("{} ({})", other.display(), o.describe),
            )
        }
        // one frame: nothing of it can be held out (module docs)
        _ if n == 1 => (vec![vec![0]], vec![0], Vec::new(), String::new()),
        h => {
            let (t, hd) = h.split_min(n, 2)?;
            (vec![(0..n).collect::<Vec<_>>()], t, hd, String::new())
        }
    };
    let statistic = if train.len() >= 2 { SpreadStatistic::Temporal } else { SpreadStatistic::Spatial };
    let gate = if start.sensor.confidence.enabled { start.sensor.confidence.min_amplitude_counts } else { 0.0 };
    let mut s = StaticFrames {
        frames: frames.iter().map(|m| FrameView { range: &m.range, amplitude: &m.amplitude }).collect(),
        groups,
        train: train.clone(),
        held: held.clone(),
        times: (0..frames.len()).map(|i| i as f64).collect(),
        gate_counts: gate,
        ambiguity_m: C / (2.0 * start.modulation_hz),
        amplitude_exponent: 0.0,
    };
    // An export may have rescaled the amplitude with range: the exponent
    // that leaves the spread a function of amplitude alone.
    let exponent = noise::amplitude_exponent(&s);
    if let Some((p, v, v0)) = exponent {
        if p != 0.0 && v < AMPLITUDE_EXPONENT_GAIN * v0 {
            s.amplitude_exponent = p;
            notes.push(format!(
                "the recording's amplitude is distance-compensated: at one amplitude its spread grows with range, and the spread is a function of A / r^{p} alone \
                 (variance of ln sigma between range bands {v:.4}, against {v0:.4} for A as given); the noise law is fitted against A / r^{p} (r in m)"
            ));
        } else {
            notes.push(format!("the spread is a function of the amplitude as given (range dependence {v0:.4}; best exponent {p}, {v:.4})"));
        }
    }
    let assessment = match statistic {
        SpreadStatistic::Temporal => noise::assess(&s, &start),
        SpreadStatistic::Spatial => {
            notes.push(spatial_note(train.len()));
            noise::assess_bins(spatial_bins(&s, &sizes, &train, &held, &start), &start)
        }
    };
    let mut candidates = Vec::new();
    let mut causes = Vec::new();
    let mut spread = None;
    if let Some(a) = &assessment {
        let f = &a.fitted_cause;
        let b = f.block.as_ref();
        let (n_bins, before, after) = b.map_or((0, 0.0, 0.0), |b| (b.n, b.ssr_before, b.ssr_after));
        let ratio = if before > 0.0 { (after / before).max(1e-300) } else { 1.0 };
        let delta = n_bins as f64 * ratio.ln() + f.k as f64 * (n_bins.max(1) as f64).ln();
        let explained = 1.0 - ratio;
        let why = super::rank::why_not(f, delta, explained);
        candidates.push(Candidate {
            round: 1,
            cause: "noise".into(),
            explained_fraction: explained,
            criterion_delta: delta,
            verdict: why.clone().unwrap_or_else(|| "named".into()),
        });
        if why.is_none() {
            let mut nt = f.notes.clone();
            nt.extend(notes.iter().cloned());
            causes.push(NamedCause {
                cause: "noise".into(),
                key: Some("sensor.noise".into()),
                quantity: super::causes::Quantity::LogSpread,
                parameters: f.parameters.clone(),
                main_parameter: f.main.into(),
                start: [("electrons_per_count".to_string(), start.sensor.radiometry.electrons_per_count)].into(),
                explained_fraction: explained,
                side_explained_fraction: None,
                criterion_delta: delta,
                k: f.k,
                n: n_bins,
                held_out: b.map(|b| b.held_out.clone()).unwrap_or(super::HeldOut {
                    quantity: super::causes::Quantity::LogSpread,
                    rms_before: f64::NAN,
                    rms_after: f64::NAN,
                }),
                notes: nt,
                profile_sets: f.profile_sets.clone(),
                pixel_map: None,
            });
        }
        spread = Some(SpreadTable::new(a));
    } else {
        candidates.push(Candidate {
            round: 1,
            cause: "noise".into(),
            explained_fraction: 0.0,
            criterion_delta: 0.0,
            verdict: format!(
                "not fitted: too few amplitude bins above the dark gate ({} spread of the training frames)",
                statistic.label()
            ),
        });
    }
    // The lens, from the per-pixel rays (MESA exports carry them).
    if let Some(all) = &rays {
        let pick = |idx: &[usize]| -> Vec<Frame> { idx.iter().filter_map(|&i| all.get(i).cloned()).collect() };
        let train_f = pick(&train);
        let held_f = held_rays.take().unwrap_or_else(|| pick(&held));
        let (verdict, named) = match intrinsics::assess(&train_f, &held_f, &start) {
            Ok(Some(a)) => {
                candidates.push(a.candidate(1));
                (None, a.named().then(|| a.entry(super::causes::Quantity::ReprojectionPx)))
            }
            Ok(None) => (Some(intrinsics::NO_RAYS.to_string()), None),
            Err(e) => (Some(format!("not fitted: {e}")), None),
        };
        if let Some(v) = verdict {
            candidates.push(Candidate {
                round: 1,
                cause: intrinsics::NAME.into(),
                explained_fraction: 0.0,
                criterion_delta: 0.0,
                verdict: v,
            });
        }
        causes.extend(named);
    } else {
        candidates.push(Candidate {
            round: 1,
            cause: intrinsics::NAME.into(),
            explained_fraction: 0.0,
            criterion_delta: 0.0,
            verdict: intrinsics::NO_RAYS.into(),
        });
    }
    for (c, why) in NEEDS_A_TWIN {
        candidates.push(Candidate {
            round: 1,
            cause: c.into(),
            explained_fraction: 0.0,
            criterion_delta: 0.0,
            verdict: format!("not fitted: needs a twin ({why}; for a camera in a straight pipe, --twin pipe:DIAMETER derives one)"),
        });
    }
    let used = match statistic {
        SpreadStatistic::Temporal => a_used(&assessment),
        // pixels valid in the training frames (a pixel gives up to two
        // spatial samples)
        SpreadStatistic::Spatial => train.iter().map(|&i| valid_pixels(&s.frames[i], s.gate_counts, s.ambiguity_m)).sum(),
    };
    let px = rec.width * rec.height * if statistic == SpreadStatistic::Spatial { train.len().max(1) } else { 1 };
    let mut baseline = BTreeMap::new();
    baseline.insert("amplitude_range_exponent".to_string(), s.amplitude_exponent);
    if let Some(a) = &assessment {
        baseline.insert("log_spread_rms".to_string(), noise::log_rms(&a.train_bins, &a.start));
        baseline.insert("held_out_log_spread_rms".to_string(), noise::log_rms(&a.held_bins, &a.start));
    }
    let d = Diagnosis {
        format: super::FORMAT.into(),
        version: 1,
        measured: rec.path.display().to_string(),
        twin: format!(
            "none: {} without poses; noise law fitted to the {} spread; held out: {}",
            rec.describe,
            statistic.label(),
            if holdout_note.is_empty() { opts.holdout.to_string() } else { holdout_note }
        ),
        camera: opts.camera.clone(),
        sets: opts.sets.clone(),
        holdout: opts.holdout.to_string(),
        train_frames: train,
        held_out_frames: held,
        valid_fraction: used as f64 / px as f64,
        baseline,
        causes,
        candidates,
        unexplained: BTreeMap::new(),
        spread,
        maps: Default::default(),
    };
    Ok((d, start))
}

/// The note on a spatial fit: what the statistic sees.
fn spatial_note(frames: usize) -> String {
    format!(
        "{} training frame{}: no temporal spread, so the noise law is fitted to the spatial spread (second differences of the range between \
         neighbouring pixels on smooth surfaces, docs/diagnose.md). In an averaged frame that is the temporal noise of one frame divided by \
         the square root of the number of frames averaged (unknown), plus the per-pixel fixed pattern and the surface's curvature: the fitted \
         law is the frame's effective pixel-to-pixel spread, not a single frame's noise",
        frames,
        if frames == 1 { "" } else { "s" }
    )
}

/// The spatial bins of the training and held-out frames, with the left
/// and right halves of the training frames' images as the halves.
fn spatial_bins(s: &StaticFrames, sizes: &[(usize, usize)], train: &[usize], held: &[usize], start: &CameraProfile) -> SpreadBins {
    let sel = |i: usize, half: u8| {
        let w = sizes[i].0;
        Selection {
            gate_counts: s.gate_counts,
            ambiguity_m: s.ambiguity_m,
            amplitude_exponent: s.amplitude_exponent,
            pixel_angle_rad: start.optics.pixel_pitch_m / start.optics.focal_length_m,
            columns: match half {
                1 => (0, w / 2),
                2 => (w / 2, w),
                _ => (0, w),
            },
        }
    };
    let bins_of = |frames: &[usize], half: u8| {
        // frames of one size and selection are binned together
        let mut all: Vec<spatial::Difference> = Vec::new();
        for &i in frames {
            let img = Image { view: s.frames[i], width: sizes[i].0, height: sizes[i].1 };
            all.extend(spatial::differences(&img, &sel(i, half)));
        }
        let angle = start.optics.pixel_pitch_m / start.optics.focal_length_m;
        spatial::bins_of_differences(all, angle)
    };
    SpreadBins {
        statistic: SpreadStatistic::Spatial,
        train: bins_of(train, 0),
        held: bins_of(held, 0),
        halves: Some((bins_of(train, 1), bins_of(train, 2))),
        train_is: "training frames".into(),
        halves_are: "the training frames' images (left and right)".into(),
    }
}

/// Pixels of a frame with a valid range and amplitude above the gate.
fn valid_pixels(f: &FrameView, gate: f64, ambiguity_m: f64) -> usize {
    f.range
        .iter()
        .zip(f.amplitude)
        .filter(|(r, a)| {
            let (r, a) = (**r as f64, **a as f64);
            r.is_finite() && a.is_finite() && r > 0.0 && r < ambiguity_m && a > gate
        })
        .count()
}

/// Pixels of the training bins.
fn a_used(a: &Option<noise::Assessment>) -> usize {
    a.as_ref().map_or(0, |a| a.train_bins.iter().map(|b| b.pixels).sum())
}
