//! The true geometry of a dataset, from the `scene.toml` it carries: where
//! the robot may be, and what lies straight ahead along the true axis.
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
//! A probe outside is a collision of that frame's path. The path's first
//! point, where the robot stands now, is not probed.

use crate::error::Result;
use glam::DVec3;
use tofpipe_core::dataset::{Dataset, FrameMeta, SCENE_FILE};
use tofpipe_core::occupancy::RobotConfig;
use tofpipe_sim::geometry::SceneGeometry;
use tofpipe_sim::network::Network;

/// Largest spacing of probe positions along a path (m): finer than the 5
/// cm smallest obstacle the navigator reports.
pub const PROBE_STEP_M: f64 = 0.02;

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
        for (n, w) in world.windows(2).enumerate() {
            let d = w[1] - w[0];
            let len = d.length();
            if len <= 0.0 {
                continue;
            }
            let f = d / len;
            let steps = (len / PROBE_STEP_M).ceil().max(1.0) as usize;
            // The first point is where the robot stands now (at the start
            // of an open pipe, half of it is outside): the path ahead of it
            // is what is checked.
            for k in usize::from(n == 0)..=steps {
                if probe(w[0] + d * (k as f64 / steps as f64), f) {
                    return true;
                }
            }
        }
        false
    }
}

impl TrueGeometry {
    /// Distance along the frame's true pipe axis from the focal plane to
    /// the first surface the axis meets: the far wall of a T junction, the
    /// outer wall of a bend, a closed end, an obstacle. `None` where the
    /// frame has no truth axis or the axis leaves the scene unhit.
    pub fn wall_ahead_m(&self, f: &FrameMeta) -> Option<f64> {
        let a = f.truth.pipe_axis?;
        let (pos, rot) = (f.pose.position(), f.pose.rotation());
        let o = pos + rot * DVec3::new(a.x0, a.y0, 0.0);
        let d = (rot * DVec3::new(a.x1 - a.x0, a.y1 - a.y0, 1.0)).normalize();
        self.geom.trace(o, d, 1e-6, 1e3).map(|h| h.t)
    }
}
