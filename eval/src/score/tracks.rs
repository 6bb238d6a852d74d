//! Confirmed tracks against the truth: the approach speed tables of the
//! pipe-navigation paper (Table 1 for landmarks, Table 2 for obstacles),
//! with the truth in place of its stopwatch (`docs/scoring.md`, "Tracks").

use super::ScoreSettings;
use super::matching::{Item, match_items};
use crate::runformat::RunTrack;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use tofpipe_core::dataset::{Dataset, FrameMeta};
use tofpipe_core::track::{Side, regression_slope};

/// One row of the speed table: a confirmed track.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpeedRow {
    /// The pipe run the camera was in at the track's first frame.
    pub section: String,
    pub track_id: usize,
    /// The truth item most of its points match; `None`: a false track.
    pub truth_id: Option<String>,
    /// The truth item's side (landmarks only).
    pub side: Option<Side>,
    pub frames: usize,
    pub first_index: usize,
    pub last_index: usize,
    /// The regression of the truth distances on time over the track's
    /// frames (m/s, positive closing in).
    pub true_speed_mps: Option<f64>,
    /// The track's own speed as the run reports it.
    pub estimated_mps: Option<f64>,
    /// `100 (estimated - true) / true`.
    pub deviation_pct: Option<f64>,
}

/// Tracks of one kind against the truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackScore {
    pub confirmed: usize,
    /// Confirmed tracks that follow a truth item.
    pub matched: usize,
    /// Confirmed tracks that follow none.
    pub false_tracks: usize,
    /// Truth items seen in the window ...
    pub truth_in_window: usize,
    /// ... and of those, followed by at least one confirmed track.
    pub truth_tracked: usize,
    pub rows: Vec<SpeedRow>,
    /// Largest `|deviation_pct|` of the rows.
    pub max_abs_deviation_pct: Option<f64>,
}

/// A truth item of a frame: id, side, and what is matched.
pub struct TruthItem {
    pub id: String,
    pub side: Option<Side>,
    pub item: Item,
}

/// Scores `tracks` against per-frame truth items `truth`.
pub fn score_tracks(
    ds: &Dataset,
    tracks: &[RunTrack],
    truth: &dyn Fn(&FrameMeta) -> Vec<TruthItem>,
    gate_m: f64,
    gate_rad: f64,
    window_m: [f64; 2],
    with_theta: bool,
) -> TrackScore {
    let by_index: BTreeMap<usize, &FrameMeta> = ds.meta.frames.iter().map(|f| (f.index, f)).collect();
    let mut seen: Vec<String> = Vec::new();
    for f in &ds.meta.frames {
        for t in truth(f) {
            if (window_m[0]..=window_m[1]).contains(&t.item.distance_m) && !seen.contains(&t.id) {
                seen.push(t.id);
            }
        }
    }
    let mut rows = Vec::new();
    for t in tracks.iter().filter(|t| t.confirmed) {
        // The truth id each point matches, and the majority.
        let mut votes: Vec<(String, usize)> = Vec::new();
        for p in &t.frames {
            let Some(f) = by_index.get(&p.index) else { continue };
            let items = truth(f);
            let det = [Item { distance_m: p.distance_m, theta_rad: with_theta.then_some(p.theta_rad) }];
            let its: Vec<Item> = items.iter().map(|i| i.item).collect();
            if let Some(j) = match_items(&det, &its, gate_m, gate_rad)[0] {
                match votes.iter_mut().find(|(id, _)| *id == items[j].id) {
                    Some(v) => v.1 += 1,
                    None => votes.push((items[j].id.clone(), 1)),
                }
            }
        }
        // Most votes; a tie goes to the id voted for first.
        let best = votes.iter().enumerate().max_by(|a, b| a.1.1.cmp(&b.1.1).then(b.0.cmp(&a.0))).map(|(_, v)| v.0.clone());
        let first = t.frames.first().and_then(|p| by_index.get(&p.index));
        let mut side = None;
        let true_speed = best.as_ref().and_then(|id| {
            let pts: Vec<(f64, f64)> = t
                .frames
                .iter()
                .filter_map(|p| {
                    let f = by_index.get(&p.index)?;
                    let item = truth(f).into_iter().find(|i| i.id == *id)?;
                    side = side.or(item.side);
                    Some((f.time_s, item.item.distance_m))
                })
                .collect();
            regression_slope(pts.iter().copied()).map(|s| -s)
        });
        let deviation = match (t.speed_mps, true_speed) {
            (Some(v), Some(tv)) if tv != 0.0 => Some(100.0 * (v - tv) / tv),
            _ => None,
        };
        rows.push(SpeedRow {
            section: first.map(|f| f.truth.run.clone()).unwrap_or_default(),
            track_id: t.track_id,
            truth_id: best,
            side,
            frames: t.frames.len(),
            first_index: t.frames.first().map(|p| p.index).unwrap_or(0),
            last_index: t.frames.last().map(|p| p.index).unwrap_or(0),
            true_speed_mps: true_speed,
            estimated_mps: t.speed_mps,
            deviation_pct: deviation,
        });
    }
    let matched = rows.iter().filter(|r| r.truth_id.is_some()).count();
    let truth_tracked = seen.iter().filter(|id| rows.iter().any(|r| r.truth_id.as_ref() == Some(*id))).count();
    let max_abs = rows.iter().filter_map(|r| r.deviation_pct).map(f64::abs).fold(None, |m: Option<f64>, x| Some(m.map_or(x, |m| m.max(x))));
    TrackScore {
        confirmed: rows.len(),
        matched,
        false_tracks: rows.len() - matched,
        truth_in_window: seen.len(),
        truth_tracked,
        rows,
        max_abs_deviation_pct: max_abs,
    }
}

/// Landmark tracks (`tracks.json`) against the truth landmarks.
pub fn score_landmark_tracks(ds: &Dataset, tracks: &[RunTrack], s: &ScoreSettings) -> TrackScore {
    let truth = |f: &FrameMeta| -> Vec<TruthItem> {
        f.truth
            .landmarks
            .iter()
            .map(|l| TruthItem {
                id: l.id.clone(),
                side: Some(Side::of_theta(l.theta_rad)),
                item: Item { distance_m: l.distance_m, theta_rad: Some(l.theta_rad) },
            })
            .collect()
    };
    score_tracks(ds, tracks, &truth, s.gate_m, s.gate_deg.to_radians(), s.window_m, true)
}

impl TrackScore {
    pub fn metrics(&self, prefix: &str, m: &mut BTreeMap<String, f64>) {
        if self.truth_in_window > 0 {
            m.insert(format!("{prefix}.tracked_rate"), self.truth_tracked as f64 / self.truth_in_window as f64);
        }
        m.insert(format!("{prefix}.false_tracks"), self.false_tracks as f64);
        if let Some(d) = self.max_abs_deviation_pct {
            m.insert(format!("{prefix}.speed_deviation_max_pct"), d);
        }
    }
}
