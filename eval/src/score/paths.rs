//! Planned paths against the true geometry (`docs/scoring.md`, "Paths").
//!
//! An `ok` path is driven by the robot of the settings: a box `width_m`
//! wide and `height_m` high standing on each path point (its base centre),
//! facing along the path, kept `clearance_m` from everything to its sides
//! and above. Along the path, every [`PROBE_STEP_M`] and at each point,
//! the probes
//!
//! - the base centre, 1 cm up,
//! - left and right at half height, `width / 2 + clearance` out,
//! - the two top corners and the top centre, `clearance` above,
//!
//! must lie inside the true pipe (a pipe or bend of the dataset's scene,
//! strictly inside its wall) and outside every true obstacle. The robot's
//! up is the camera's up (its -y) made square to the path; the path's
//! camera-frame points are taken to the world by the frame's true pose.
//! A probe outside is a collision of that frame's path.

use super::ScoreSettings;
use super::stats::Stats;
use crate::error::Result;
use crate::runformat::RunPath;
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use tofpipe_core::dataset::{Dataset, SCENE_FILE};
use tofpipe_core::occupancy::RobotConfig;
use tofpipe_core::path::PathStatus;
use tofpipe_sim::geometry::SceneGeometry;
use tofpipe_sim::network::Network;

/// Largest spacing of probe positions along a path (m): finer than the 5
/// cm smallest obstacle the navigator reports.
pub const PROBE_STEP_M: f64 = 0.02;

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

/// The true geometry of a dataset: its network and surfaces.
pub struct TrueGeometry {
    pub net: Network,
    pub geom: SceneGeometry,
}

impl TrueGeometry {
    /// From the dataset's `scene.toml`; `None` when it has none.
    pub fn of(ds: &Dataset) -> Result<Option<TrueGeometry>> {
        let path = ds.dir.join(SCENE_FILE);
        if !path.is_file() {
            return Ok(None);
        }
        let scene = tofpipe_sim::scene::Scene::load(&path)?;
        let net = Network::build(&scene)?;
        let geom = SceneGeometry::from_network(&net);
        Ok(Some(TrueGeometry { net, geom }))
    }

    /// `p` is free: inside a pipe, outside every obstacle.
    pub fn free(&self, p: DVec3) -> bool {
        self.geom.prims.iter().any(|q| q.contains(p)) && !self.net.obstacles.iter().any(|o| o.contains(p))
    }

    /// Whether the robot driving `world` (path points in the world)
    /// touches anything; `up` is the robot's up in the world, `forward` its
    /// heading where the path is a single point.
    pub fn collides(&self, world: &[DVec3], up: DVec3, forward: DVec3, robot: &RobotConfig) -> bool {
        let side = robot.width_m / 2.0 + robot.clearance_m;
        let top = robot.height_m + robot.clearance_m;
        let probe = |q: DVec3, f: DVec3| -> bool {
            let u = (up - f * up.dot(f)).normalize_or_zero();
            let r = f.cross(u);
            let pts = [
                q + u * 0.01,
                q + r * side + u * (robot.height_m / 2.0),
                q - r * side + u * (robot.height_m / 2.0),
                q + r * side + u * top,
                q - r * side + u * top,
                q + u * top,
            ];
            pts.iter().any(|&p| !self.free(p))
        };
        if world.len() == 1 {
            return probe(world[0], forward);
        }
        for w in world.windows(2) {
            let d = w[1] - w[0];
            let len = d.length();
            if len <= 0.0 {
                continue;
            }
            let f = d / len;
            let steps = (len / PROBE_STEP_M).ceil().max(1.0) as usize;
            for k in 0..=steps {
                if probe(w[0] + d * (k as f64 / steps as f64), f) {
                    return true;
                }
            }
        }
        false
    }
}

/// Length of a polyline over the distance between its ends.
pub fn length_ratio(points: &[[f64; 3]]) -> Option<f64> {
    let p: Vec<DVec3> = points.iter().map(|&a| DVec3::from_array(a)).collect();
    let straight = (*p.last()? - *p.first()?).length();
    let len: f64 = p.windows(2).map(|w| (w[1] - w[0]).length()).sum();
    (p.len() >= 2 && straight > 0.0).then(|| len / straight)
}

pub fn score(ds: &Dataset, paths: &[RunPath], s: &ScoreSettings) -> Result<PathScore> {
    let truth = TrueGeometry::of(ds)?;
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
        if let Some(t) = &truth {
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
    Ok(PathScore {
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
    })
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
