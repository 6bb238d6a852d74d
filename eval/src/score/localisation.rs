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
    /// The first frame from which on the filter's spread stays below
    /// [`SETTLED_STD_M`]: before it, the filter had not yet seen enough
    /// landmarks to know where it is. `None` if it never settles.
    pub settled_from_index: Option<usize>,
    /// RMS and largest absolute error from that frame on (m).
    pub settled_rms_m: Option<f64>,
    pub settled_max_m: Option<f64>,
    /// Per frame: index, truth, estimate, error (m), for the plots.
    pub errors: Vec<[f64; 4]>,
}

/// A spread (`std_m`) below which the filter counts as settled (m): a
/// quarter of the 0.40 m pipe's diameter.
pub const SETTLED_STD_M: f64 = 0.10;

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
    // Settled: the last frame whose spread is at or above the threshold
    // (or has none) ends the unsettled part.
    let pairs: Vec<(&tofpipe_core::dataset::FrameMeta, &RunLocalisation)> = ds.meta.frames.iter().zip(loc).collect();
    let last_unsettled = pairs.iter().rposition(|(_, l)| l.std_m.is_none_or(|s| s.is_nan() || s >= SETTLED_STD_M));
    let settled_start = match last_unsettled {
        Some(k) if k + 1 < pairs.len() => Some(k + 1),
        Some(_) => None,
        None => Some(0),
    };
    let settled: Vec<f64> = settled_start
        .map(|k| pairs[k..].iter().filter_map(|(f, l)| f.truth.route_arc_m.map(|t| l.arc_m - t)).collect())
        .unwrap_or_default();
    Some(LocalisationScore {
        frames: e.len(),
        rms_m,
        max_m: e.iter().fold(0.0f64, |m, x| m.max(x.abs())),
        final_m: e.last().map(|x| x.abs()).unwrap_or(0.0),
        settled_from_index: settled_start.map(|k| pairs[k].0.index),
        settled_rms_m: Stats::rms(&settled),
        settled_max_m: (!settled.is_empty()).then(|| settled.iter().fold(0.0f64, |m, x| m.max(x.abs()))),
        errors,
    })
}

impl LocalisationScore {
    pub fn metrics(&self, m: &mut BTreeMap<String, f64>) {
        m.insert("localisation.rms_m".into(), self.rms_m);
        m.insert("localisation.max_m".into(), self.max_m);
        m.insert("localisation.final_m".into(), self.final_m);
        if let (Some(r), Some(x)) = (self.settled_rms_m, self.settled_max_m) {
            m.insert("localisation.settled_rms_m".into(), r);
            m.insert("localisation.settled_max_m".into(), x);
        }
    }
}
