//! Obstacle detections against the truth obstacles of each frame
//! (`docs/scoring.md`, "Obstacles").

use super::ScoreSettings;
use super::geometry::TrueGeometry;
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
    /// Detections matching no truth obstacle but the wall straight ahead
    /// on the true axis (a T junction's far wall, a bend's outer wall, a
    /// closed end, [`TrueGeometry::wall_ahead_m`]): real objects in the
    /// robot's way, not false, counted apart.
    pub structure_detections: usize,
    /// Detections matching neither.
    pub false_detections: usize,
    pub false_per_frame: f64,
    /// Confirmed obstacle tracks (`obstacle_tracks.json`): Table 2.
    pub tracks: TrackScore,
}

/// The truth id of the wall straight ahead in the obstacle track table.
pub const WALL_AHEAD: &str = "(wall ahead)";

pub fn truth_items(f: &FrameMeta) -> Vec<Item> {
    f.truth.obstacles.iter().map(|o| Item { distance_m: o.distance_m, theta_rad: None }).collect()
}

pub fn detection_items(f: &RunObstacleFrame) -> Vec<Item> {
    f.obstacles.iter().map(|o| Item { distance_m: o.distance_m, theta_rad: None }).collect()
}

pub fn score(
    ds: &Dataset,
    frames: &[RunObstacleFrame],
    tracks: &[RunTrack],
    s: &ScoreSettings,
    geom: Option<&TrueGeometry>,
) -> ObstacleScore {
    let (mut window_frames, mut detected, mut false_detections, mut structure_detections) = (0, 0, 0, 0);
    let mut errors = Vec::new();
    for (f, d) in ds.meta.frames.iter().zip(frames) {
        let m = match_items(&detection_items(d), &truth_items(f), s.obstacle_gate_m, 0.0);
        let wall = geom.and_then(|g| g.wall_ahead_m(f));
        for (o, _) in d.obstacles.iter().zip(&m).filter(|(_, x)| x.is_none()) {
            match wall {
                Some(w) if (o.distance_m - w).abs() <= s.obstacle_gate_m => structure_detections += 1,
                _ => false_detections += 1,
            }
        }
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
    // Tracks may follow a truth obstacle or the wall straight ahead.
    let truth = |f: &FrameMeta| -> Vec<TruthItem> {
        let mut v: Vec<TruthItem> = f
            .truth
            .obstacles
            .iter()
            .map(|o| TruthItem { id: o.id.clone(), side: None, item: Item { distance_m: o.distance_m, theta_rad: None } })
            .collect();
        if let Some(w) = geom.and_then(|g| g.wall_ahead_m(f)) {
            v.push(TruthItem { id: WALL_AHEAD.into(), side: None, item: Item { distance_m: w, theta_rad: None } });
        }
        v
    };
    ObstacleScore {
        window_frames,
        detected,
        detection_rate: (window_frames > 0).then(|| detected as f64 / window_frames as f64),
        distance_error_m: Stats::of(&errors),
        structure_detections,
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
