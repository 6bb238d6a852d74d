//! Planned paths against the true geometry (`docs/scoring.md`, "Paths").
//!
//! Each `ok` path is driven through the true geometry by the robot of
//! the settings ([`super::geometry`] says how a collision is found).

use super::ScoreSettings;
use super::geometry::TrueGeometry;
use super::stats::Stats;
use crate::runformat::RunPath;
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use tofpipe_core::dataset::Dataset;
use tofpipe_core::path::PathStatus;

/// Frames by the distance of the nearest truth obstacle ahead.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AvailabilityBin {
    pub from_m: f64,
    pub to_m: f64,
    pub frames: usize,
    pub ok: usize,
    pub blocked: usize,
    pub no_view: usize,
}

/// `score.json`'s `paths`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PathScore {
    pub frames: usize,
    pub ok: usize,
    pub blocked: usize,
    pub no_view: usize,
    /// `ok / frames`.
    pub ok_rate: f64,
    /// `(ok + blocked) / frames`: frames the planner could decide.
    pub availability: f64,
    /// `ok` paths checked against the true geometry (0 when the dataset
    /// has no `scene.toml`).
    pub checked: usize,
    pub collision_free: usize,
    /// `collision_free / checked`.
    pub collision_free_rate: Option<f64>,
    /// Frame indices of the paths that collide.
    pub collisions: Vec<usize>,
    /// Path length over the straight line between its ends, `ok` paths
    /// with at least two points.
    pub length_ratio: Option<Stats>,
    /// Planning status against the nearest truth obstacle's distance.
    pub availability_by_distance: Vec<AvailabilityBin>,
}

/// Length of a polyline over the distance between its ends.
pub fn length_ratio(points: &[[f64; 3]]) -> Option<f64> {
    let p: Vec<DVec3> = points.iter().map(|&a| DVec3::from_array(a)).collect();
    let straight = (*p.last()? - *p.first()?).length();
    let len: f64 = p.windows(2).map(|w| (w[1] - w[0]).length()).sum();
    (p.len() >= 2 && straight > 0.0).then(|| len / straight)
}

pub fn score(ds: &Dataset, paths: &[RunPath], s: &ScoreSettings, truth: Option<&TrueGeometry>) -> PathScore {
    let count = |st: PathStatus| paths.iter().filter(|p| p.status == st).count();
    let (ok, blocked, no_view) = (count(PathStatus::Ok), count(PathStatus::Blocked), count(PathStatus::NoView));
    let frames = paths.len();
    let (mut checked, mut collision_free, mut collisions, mut ratios) = (0, 0, Vec::new(), Vec::new());
    let mut bins: Vec<AvailabilityBin> = Vec::new();
    for (f, p) in ds.meta.frames.iter().zip(paths) {
        if let Some(d) = f.truth.obstacles.iter().map(|o| o.distance_m).filter(|d| *d >= 0.0).min_by(f64::total_cmp) {
            let k = (d / s.availability_bin_m).floor() as usize;
            while bins.len() <= k {
                let i = bins.len() as f64;
                bins.push(AvailabilityBin {
                    from_m: i * s.availability_bin_m,
                    to_m: (i + 1.0) * s.availability_bin_m,
                    frames: 0,
                    ok: 0,
                    blocked: 0,
                    no_view: 0,
                });
            }
            let b = &mut bins[k];
            b.frames += 1;
            match p.status {
                PathStatus::Ok => b.ok += 1,
                PathStatus::Blocked => b.blocked += 1,
                PathStatus::NoView => b.no_view += 1,
            }
        }
        if p.status != PathStatus::Ok || p.path_camera.is_empty() {
            continue;
        }
        if let Some(r) = length_ratio(&p.path_camera) {
            ratios.push(r);
        }
        if let Some(t) = truth {
            let (pos, rot) = (f.pose.position(), f.pose.rotation());
            let world: Vec<DVec3> = p.path_camera.iter().map(|&c| pos + rot * DVec3::from_array(c)).collect();
            checked += 1;
            if t.collides(&world, rot * DVec3::NEG_Y, rot * DVec3::Z, &s.robot) {
                collisions.push(f.index);
            } else {
                collision_free += 1;
            }
        }
    }
    bins.retain(|b| b.frames > 0);
    PathScore {
        frames,
        ok,
        blocked,
        no_view,
        ok_rate: if frames > 0 { ok as f64 / frames as f64 } else { 0.0 },
        availability: if frames > 0 { (ok + blocked) as f64 / frames as f64 } else { 0.0 },
        checked,
        collision_free,
        collision_free_rate: (checked > 0).then(|| collision_free as f64 / checked as f64),
        collisions,
        length_ratio: Stats::of(&ratios),
        availability_by_distance: bins,
    }
}

impl PathScore {
    pub fn metrics(&self, m: &mut BTreeMap<String, f64>) {
        m.insert("paths.ok_rate".into(), self.ok_rate);
        m.insert("paths.availability".into(), self.availability);
        if let Some(r) = self.collision_free_rate {
            m.insert("paths.collision_free_rate".into(), r);
        }
        if let Some(r) = &self.length_ratio {
            m.insert("paths.length_ratio_median".into(), r.median);
        }
    }
}
