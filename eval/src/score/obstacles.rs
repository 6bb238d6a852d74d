//! Obstacle detections against the truth obstacles of each frame
//! (`docs/scoring.md`, "Obstacles").

use super::ScoreSettings;
use super::landmarks::put_stats;
use super::matching::{Item, match_items};
use super::stats::Stats;
use super::tracks::{TrackScore, TruthItem, score_tracks};
use crate::runformat::{RunObstacleFrame, RunTrack};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use tofpipe_core::dataset::{Dataset, FrameMeta};

/// `score.json`'s `obstacles`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObstacleScore {
    /// Truth obstacle-frames in the window.
    pub window_frames: usize,
    pub detected: usize,
    pub detection_rate: Option<f64>,
    /// Absolute distance error of the matched detections in the window (m).
    pub distance_error_m: Option<Stats>,
    /// Detections matching no truth obstacle of their frame.
    pub false_detections: usize,
    pub false_per_frame: f64,
    /// Confirmed obstacle tracks (`obstacle_tracks.json`): Table 2.
    pub tracks: TrackScore,
}

pub fn truth_items(f: &FrameMeta) -> Vec<Item> {
    f.truth.obstacles.iter().map(|o| Item { distance_m: o.distance_m, theta_rad: None }).collect()
}

pub fn detection_items(f: &RunObstacleFrame) -> Vec<Item> {
    f.obstacles.iter().map(|o| Item { distance_m: o.distance_m, theta_rad: None }).collect()
}

pub fn score(ds: &Dataset, frames: &[RunObstacleFrame], tracks: &[RunTrack], s: &ScoreSettings) -> ObstacleScore {
    let (mut window_frames, mut detected, mut false_detections) = (0, 0, 0);
    let mut errors = Vec::new();
    for (f, d) in ds.meta.frames.iter().zip(frames) {
        let m = match_items(&detection_items(d), &truth_items(f), s.obstacle_gate_m, 0.0);
        false_detections += m.iter().filter(|x| x.is_none()).count();
        for (j, t) in f.truth.obstacles.iter().enumerate() {
            if !(s.window_m[0]..=s.window_m[1]).contains(&t.distance_m) {
                continue;
            }
            window_frames += 1;
            if let Some(i) = m.iter().position(|x| *x == Some(j)) {
                detected += 1;
                errors.push((d.obstacles[i].distance_m - t.distance_m).abs());
            }
        }
    }
    let truth = |f: &FrameMeta| -> Vec<TruthItem> {
        f.truth
            .obstacles
            .iter()
            .map(|o| TruthItem { id: o.id.clone(), side: None, item: Item { distance_m: o.distance_m, theta_rad: None } })
            .collect()
    };
    ObstacleScore {
        window_frames,
        detected,
        detection_rate: (window_frames > 0).then(|| detected as f64 / window_frames as f64),
        distance_error_m: Stats::of(&errors),
        false_detections,
        false_per_frame: if ds.is_empty() { 0.0 } else { false_detections as f64 / ds.len() as f64 },
        tracks: score_tracks(ds, tracks, &truth, s.obstacle_gate_m, 0.0, s.window_m, false),
    }
}

impl ObstacleScore {
    pub fn metrics(&self, m: &mut BTreeMap<String, f64>) {
        if let Some(r) = self.detection_rate {
            m.insert("obstacles.detection_rate".into(), r);
        }
        put_stats(m, "obstacles.distance_error", &self.distance_error_m);
        m.insert("obstacles.false_per_frame".into(), self.false_per_frame);
        self.tracks.metrics("obstacles.tracks", m);
    }
}
