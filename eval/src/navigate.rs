//! `tofpipe navigate --data DIR --out RUN [--config FILE] [--map MAP.toml]
//! [--calibration CAL.toml] [--debug]`: runs the navigation library (`tofpipe_core::nav`) over a
//! recording and writes `RUN/detections.json`, `RUN/tracks.json`,
//! `RUN/run.json` (the run format's manifest, `crate::runformat`),
//! `RUN/obstacles.json`, `RUN/obstacle_tracks.json`, `RUN/paths.json`, with
//! `--map` `RUN/localisation.json` (the robot's position along the map's
//! route, `tofpipe_core::localise`) and, with `--debug`,
//! `RUN/deviation/NNNNNN.exr` and `RUN/axis_view/NNNNNN.png`.
//!
//! `DIR` is a tofpipe dataset (a folder with `dataset.json`) or a folder of
//! MESA `.dat` exports (`tofpipe_core::recording`). The configuration
//! starts from the recording's default, [`FrameSource::default_config`]:
//! the paper's values with the simulator's amplitude scaling for a dataset
//! of the ideal profile, its raw-count gates for a dataset whose profile
//! reports counts (sr3000, sr4000) and for a MESA folder; `--config FILE` changes
//! what the file sets and keeps the rest. The configuration and the
//! recording are checked before any frame is read, and nothing is written
//! unless every frame was navigated.

use std::path::Path;
use tofpipe_core::calibration::RangeCalibration;
use tofpipe_core::config::NavConfig;
use tofpipe_core::map::LandmarkMap;
use tofpipe_core::nav::{navigate_with_camera, write_run};
use tofpipe_core::path::PathStatus;
use tofpipe_core::recording::{FrameSource, Recording, RecordingKind};

/// Runs the navigator; returns a one-line summary or an error message.
pub fn run(
    data: &Path,
    out: &Path,
    config: Option<&Path>,
    debug: bool,
    map: Option<&Path>,
    calibration: Option<&Path>,
) -> crate::error::Result<String> {
    let rec = Recording::open(data)?;
    let map = map.map(LandmarkMap::load).transpose()?;
    // Either stage's file: the range map (stage 2) or the lens (stage 1).
    let (calibration, camera) = match calibration {
        None => (None, None),
        Some(p) if tofpipe_core::intrinsics::format_of(p)? == tofpipe_core::intrinsics::FORMAT => {
            (None, Some(tofpipe_core::intrinsics::IntrinsicsCalibration::load(p)?))
        }
        Some(p) => (Some(RangeCalibration::load(p)?), None),
    };
    let size = calibration.as_ref().map(|c| (c.width, c.height)).or(camera.as_ref().map(|c| (c.width, c.height)));
    if let Some((w, h)) = size {
        let cam = rec.camera();
        if (w, h) != (cam.width, cam.height) {
            return Err(tofpipe_core::CoreError::Invalid {
                path: data.to_path_buf(),
                message: format!("frames of {} x {} px, but the calibration is for {w} x {h} px (another sensor)", cam.width, cam.height),
            }
            .into());
        }
    }
    let camera = camera.map(|c| c.camera());
    let base = rec.default_config();
    let (cfg, cfg_name) = match config {
        Some(p) => {
            let cfg = NavConfig::load_over(p, &base)?;
            let over = if rec.kind() == RecordingKind::Mesa { " over the raw-count defaults" } else { "" };
            (cfg, format!("{}{over}", p.display()))
        }
        None => {
            let name = match rec.kind() {
                RecordingKind::Mesa => "built-in raw-count defaults (amplitude_per_count = 1)",
                RecordingKind::Dataset if base.gating.amplitude_per_count == 1.0 => {
                    "built-in defaults, raw-count gates (the camera profile reports counts)"
                }
                RecordingKind::Dataset => "built-in defaults",
            };
            (base, name.to_string())
        }
    };
    let run = navigate_with_camera(&rec, &cfg, debug, map.as_ref(), calibration.as_ref(), camera.as_ref())?;
    write_run(out, &run, debug)?;
    // A localisation.json of an earlier run with --map into the same folder
    // would be scored as this run's.
    if run.localisation.is_none() {
        let stale = out.join("localisation.json");
        if stale.is_file() {
            std::fs::remove_file(&stale).map_err(|e| crate::error::EvalError::io(&stale, e))?;
        }
    }
    // The manifest of the run format (crate::runformat); a MESA recording
    // has no dataset to name and cannot be scored, so its run has none.
    if let Recording::Dataset(ds) = &rec {
        crate::runformat::write_manifest(out, &crate::runformat::RunManifest::new(format!("tofpipe {}", env!("CARGO_PKG_VERSION")), ds))?;
    }
    let failures = run.detections.iter().filter(|d| d.model.is_none()).count();
    let landmarks: usize = run.detections.iter().map(|d| d.landmarks.len()).sum();
    let confirmed = run.tracks.iter().filter(|t| t.confirmed).count();
    let localised = match run.localisation.as_ref().and_then(|l| l.last()) {
        Some(l) => format!(
            "\nlocalisation: last frame at {:.3} m +- {:.3} m ({}), {} {} -> localisation.json",
            l.arc_m,
            l.std_m,
            l.run.as_deref().unwrap_or("no run"),
            l.hypotheses.len(),
            if l.hypotheses.len() == 1 { "hypothesis" } else { "hypotheses" }
        ),
        None => String::new(),
    };
    let paths = |s: PathStatus| run.paths.iter().filter(|p| p.status == s).count();
    let obstacle_tracks = run.obstacle_tracks.iter().filter(|t| t.confirmed).count();
    Ok(format!(
        "{}; configuration: {cfg_name}\n{} frames ({} fit failures), {} landmark detections, {} tracks ({} confirmed); \
         paths: {} ok, {} blocked, {} no_view; {} confirmed obstacle tracks -> {}{localised}",
        rec.describe(),
        run.detections.len(),
        failures,
        landmarks,
        run.tracks.len(),
        confirmed,
        paths(PathStatus::Ok),
        paths(PathStatus::Blocked),
        paths(PathStatus::NoView),
        obstacle_tracks,
        out.display()
    ))
}
