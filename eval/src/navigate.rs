//! `tofpipe navigate --data DATASET --out RUN [--config FILE] [--debug]`:
//! runs the navigation library (`tofpipe_core::nav`) over a dataset and
//! writes `RUN/detections.json`, `RUN/tracks.json` and, with `--debug`,
//! `RUN/deviation/NNNNNN.exr`.

use std::path::Path;
use tofpipe_core::config::NavConfig;
use tofpipe_core::dataset::Dataset;
use tofpipe_core::nav::{navigate_dataset_with, write_run};

/// Runs the navigator; returns a one-line summary or an error message.
pub fn run(data: &Path, out: &Path, config: Option<&Path>, debug: bool) -> Result<String, String> {
    let cfg = match config {
        Some(p) => NavConfig::load(p).map_err(|e| e.to_string())?,
        None => NavConfig::default(),
    };
    let ds = Dataset::open(data).map_err(|e| e.to_string())?;
    let run = navigate_dataset_with(&ds, &cfg, debug).map_err(|e| e.to_string())?;
    write_run(out, &run, debug).map_err(|e| e.to_string())?;
    let failures = run.detections.iter().filter(|d| d.model.is_none()).count();
    let landmarks: usize = run.detections.iter().map(|d| d.landmarks.len()).sum();
    let confirmed = run.tracks.iter().filter(|t| t.confirmed).count();
    Ok(format!(
        "{} frames ({} fit failures), {} landmark detections, {} tracks ({} confirmed) -> {}",
        run.detections.len(),
        failures,
        landmarks,
        run.tracks.len(),
        confirmed,
        out.display()
    ))
}
