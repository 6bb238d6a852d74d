//! Landmark detections against the truth landmarks of each frame
//! (`docs/scoring.md`, "Landmarks").

use super::ScoreSettings;
use super::matching::{Item, match_items};
use super::stats::Stats;
use crate::runformat::{RunData, RunFrame};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use tofpipe_core::dataset::{Dataset, FrameMeta};
use tofpipe_core::track::Side;

/// One truth landmark's figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LandmarkRow {
    pub id: String,
    pub kind: String,
    pub side: Side,
    /// Frames with its truth distance in the window.
    pub window_frames: usize,
    /// Of those, frames with a detection matched to it.
    pub detected: usize,
    pub detection_rate: Option<f64>,
    /// Absolute range error of those detections (m).
    pub range_error_m: Option<Stats>,
    /// Mean signed range error (detection minus truth, m): the bias.
    pub bias_m: Option<f64>,
}

/// `score.json`'s `landmarks`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LandmarkScore {
    /// Truth landmark-frames in the window.
    pub window_frames: usize,
    /// Of those, with a matched detection.
    pub detected: usize,
    pub detection_rate: Option<f64>,
    /// Absolute range error of the matched detections in the window (m).
    pub range_error_m: Option<Stats>,
    /// Detections of any frame that match no truth landmark of their frame.
    pub false_detections: usize,
    /// `false_detections` per dataset frame.
    pub false_per_frame: f64,
    /// Share of the matched detections in the window whose side (by
    /// theta, `left`/`right`/`top`/`bottom`) is the truth's.
    pub side_correct: Option<f64>,
    pub per_landmark: Vec<LandmarkRow>,
}

/// A frame's truth landmarks as matching items.
pub fn truth_items(f: &FrameMeta) -> Vec<Item> {
    f.truth.landmarks.iter().map(|l| Item { distance_m: l.distance_m, theta_rad: Some(l.theta_rad) }).collect()
}

/// A frame's detections as matching items.
pub fn detection_items(f: &RunFrame) -> Vec<Item> {
    f.landmarks.iter().map(|l| Item { distance_m: l.distance_m, theta_rad: Some(l.theta_rad) }).collect()
}

/// Per frame, the truth landmark each detection matches.
pub fn frame_matches(ds: &Dataset, run: &RunData, s: &ScoreSettings) -> Vec<Vec<Option<usize>>> {
    ds.meta
        .frames
        .iter()
        .zip(&run.detections)
        .map(|(f, d)| match_items(&detection_items(d), &truth_items(f), s.gate_m, s.gate_deg.to_radians()))
        .collect()
}

fn in_window(d: f64, s: &ScoreSettings) -> bool {
    (s.window_m[0]..=s.window_m[1]).contains(&d)
}

pub fn score(ds: &Dataset, run: &RunData, s: &ScoreSettings) -> LandmarkScore {
    let matches = frame_matches(ds, run, s);
    let mut rows: Vec<LandmarkRow> = Vec::new();
    let mut errors_by: Vec<Vec<f64>> = Vec::new();
    let mut signed_by: Vec<Vec<f64>> = Vec::new();
    let mut all_errors = Vec::new();
    let (mut sides, mut side_ok) = (0usize, 0usize);
    let mut false_detections = 0;
    for ((f, d), m) in ds.meta.frames.iter().zip(&run.detections).zip(&matches) {
        false_detections += m.iter().filter(|x| x.is_none()).count();
        for (j, t) in f.truth.landmarks.iter().enumerate() {
            let k = match rows.iter().position(|r| r.id == t.id) {
                Some(k) => k,
                None => {
                    let kind = serde_json::to_value(t.kind).ok().and_then(|v| v.as_str().map(String::from)).unwrap_or_default();
                    rows.push(LandmarkRow {
                        id: t.id.clone(),
                        kind,
                        side: Side::of_theta(t.theta_rad),
                        window_frames: 0,
                        detected: 0,
                        detection_rate: None,
                        range_error_m: None,
                        bias_m: None,
                    });
                    errors_by.push(Vec::new());
                    signed_by.push(Vec::new());
                    rows.len() - 1
                }
            };
            if !in_window(t.distance_m, s) {
                continue;
            }
            rows[k].window_frames += 1;
            if let Some(i) = m.iter().position(|x| *x == Some(j)) {
                let l = &d.landmarks[i];
                rows[k].detected += 1;
                let e = l.distance_m - t.distance_m;
                errors_by[k].push(e.abs());
                signed_by[k].push(e);
                all_errors.push(e.abs());
                sides += 1;
                side_ok += usize::from(Side::of_theta(l.theta_rad) == Side::of_theta(t.theta_rad));
            }
        }
    }
    for ((r, e), b) in rows.iter_mut().zip(&errors_by).zip(&signed_by) {
        r.detection_rate = (r.window_frames > 0).then(|| r.detected as f64 / r.window_frames as f64);
        r.range_error_m = Stats::of(e);
        r.bias_m = (!b.is_empty()).then(|| b.iter().sum::<f64>() / b.len() as f64);
    }
    let window_frames = rows.iter().map(|r| r.window_frames).sum();
    let detected = rows.iter().map(|r| r.detected).sum();
    LandmarkScore {
        window_frames,
        detected,
        detection_rate: (window_frames > 0).then(|| detected as f64 / window_frames as f64),
        range_error_m: Stats::of(&all_errors),
        false_detections,
        false_per_frame: if ds.is_empty() { 0.0 } else { false_detections as f64 / ds.len() as f64 },
        side_correct: (sides > 0).then(|| side_ok as f64 / sides as f64),
        per_landmark: rows,
    }
}

/// Puts `prefix.median`, `.p95`, `.max` of `s` into `m`.
pub fn put_stats(m: &mut BTreeMap<String, f64>, prefix: &str, s: &Option<Stats>) {
    if let Some(s) = s {
        m.insert(format!("{prefix}_median_m"), s.median);
        m.insert(format!("{prefix}_p95_m"), s.p95);
        m.insert(format!("{prefix}_max_m"), s.max);
    }
}

impl LandmarkScore {
    pub fn metrics(&self, m: &mut BTreeMap<String, f64>) {
        if let Some(r) = self.detection_rate {
            m.insert("landmarks.detection_rate".into(), r);
        }
        put_stats(m, "landmarks.range_error", &self.range_error_m);
        m.insert("landmarks.false_per_frame".into(), self.false_per_frame);
        if let Some(r) = self.side_correct {
            m.insert("landmarks.side_correct".into(), r);
        }
    }
}
