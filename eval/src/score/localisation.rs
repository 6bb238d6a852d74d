//! The localisation estimate against the camera's true route position
//! (`docs/scoring.md`, "Localisation").

use super::stats::Stats;
use crate::runformat::RunLocalisation;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use tofpipe_core::dataset::Dataset;

/// `score.json`'s `localisation`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LocalisationScore {
    /// Frames with a true `route_arc_m`.
    pub frames: usize,
    /// RMS and largest absolute error of `arc_m` (m).
    pub rms_m: f64,
    pub max_m: f64,
    /// The absolute error of the last frame (m).
    pub final_m: f64,
    /// Per frame: index, truth, estimate, error (m), for the plots.
    pub errors: Vec<[f64; 4]>,
}

/// `None` without truth (`route_arc_m`) in any frame.
pub fn score(ds: &Dataset, loc: &[RunLocalisation]) -> Option<LocalisationScore> {
    let errors: Vec<[f64; 4]> = ds
        .meta
        .frames
        .iter()
        .zip(loc)
        .filter_map(|(f, l)| f.truth.route_arc_m.map(|t| [f.index as f64, t, l.arc_m, l.arc_m - t]))
        .collect();
    let e: Vec<f64> = errors.iter().map(|x| x[3]).collect();
    let rms_m = Stats::rms(&e)?;
    Some(LocalisationScore {
        frames: e.len(),
        rms_m,
        max_m: e.iter().fold(0.0f64, |m, x| m.max(x.abs())),
        final_m: e.last().map(|x| x.abs()).unwrap_or(0.0),
        errors,
    })
}

impl LocalisationScore {
    pub fn metrics(&self, m: &mut BTreeMap<String, f64>) {
        m.insert("localisation.rms_m".into(), self.rms_m);
        m.insert("localisation.max_m".into(), self.max_m);
        m.insert("localisation.final_m".into(), self.final_m);
    }
}
