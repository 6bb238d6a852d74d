//! Path planning over the occupancy grid (pipe-navigation paper section
//! 3.4): "a cost graph between all voxels that correspond to valid robot
//! positions ... The cost is set to the distance between the two voxels if
//! the movement is feasible for the robot, after taking into account
//! restrictions in the robot's turn radius. Final path planning is done
//! using Dijkstra's shortest path algorithm", and the per-frame driver of
//! the along-axis view, obstacles, grid and path ([`ObstacleNavigator`]).
//!
//! ## The graph
//!
//! A node is a valid robot position (`O_supp`, [`crate::occupancy`]) in
//! slice `k`, cell `(i, j)`, together with the lateral step `d` (cells)
//! that led to it: a turn radius bounds how sharply the heading may
//! change, so the heading must be part of the state. An edge goes from
//! slice `k` to `(i + di, j + dj)` in slice `k + 1` where
//!
//! - `|dj| res <= max_climb_m`: steps up onto an obstacle or down from it,
//!   the robot's climbing, bounded per slice, not by the turn radius;
//! - `|di| res <= slice tan(max_heading_deg)`: the robot drives along the
//!   pipe, not across it;
//! - the turn from heading `d` to `di`, in the plane of `x` and `h` (the
//!   robot's steering plane), can be driven on arcs of radius
//!   `turn_radius_m`: the polyline's corner of deflection `a = |atan(di res
//!   / slice) - atan(d res / slice)|` takes a fillet arc of radius `R`
//!   whose tangent points lie `R tan(a / 2)` from the corner, which must
//!   fit in half of each adjacent segment, `R tan(a / 2) <= min(L_in,
//!   L_out) / 2`. With the defaults (R = 0.5 m, 10 cm slices, 1 cm cells)
//!   the heading changes by at most 11.4 degrees per slice: at most 2 cm
//!   sideways on the first slice from a straight start.
//!
//! The edge cost is the 3D distance between the two voxels' centres
//! (micrometres, integers for Dijkstra). The robot starts in slice 0 at
//! heading 0 (along the axis), at the supported cell nearest the camera's
//! position across the pipe (the robot carries the camera above its base),
//! and the path ends at any supported cell of the last slice. Dijkstra is
//! `pathfinding::directed::dijkstra::dijkstra` with a successor closure.
//!
//! ## Per frame
//!
//! `no_view` when there is no model (a fit failure) or the wall coverage
//! of the along-axis view is below `axis_view.min_wall_coverage`
//! ([`crate::axisview::AxisView::wall_coverage`]), and such a frame reports
//! no obstacles; or when an obstacle known to be close ahead has left the
//! view ([`crate::obstacle::LostObstacles`]), where the frame still reports
//! what it sees. A `no_view` frame has no path. Otherwise `blocked` when slice 0 has no valid
//! position or no path reaches the last slice, else `ok` with the path:
//! one point per slice, `[x, y, h]` in the pipe frame (the cell centre,
//! `h = k slice`, the start of the slice, which the grid keeps clear to
//! its far end) and `[x, y, z]` in the camera frame. The along-axis view
//! maps a cone onto the cylinder of radius `rho(0)` (its steepness being
//! the camera's defect, section 3.4), or of the nominal radius, and the
//! camera-frame points lie in that cylinder: `origin + h axis - x left + y
//! up` ([`crate::axisview::PipeBasis`]).
//!
//! ## Settings (`[path]`)
//!
//! | field | default | valid | unit | source |
//! |---|---|---|---|---|
//! | `slice_m` | 0.10 | [0.01, 1] | m | pipe-navigation paper section 3.4 (10 cm voxels along the axis) |
//! | `planning_distance_m` | 2.0 | [0.01, 20] | m | assumed (see field) |
//! | `max_heading_deg` | 45 | (0, 89] | degrees | assumed |

use crate::axisview::{AxisView, AxisViewConfig, ray_pitch};
use crate::config::NavConfig;
use crate::error::{CoreError, Result};
use crate::fit::PipeModel;
use crate::obstacle::{LostObstacles, Obstacle, ObstacleConfig, ObstacleDetector};
use crate::occupancy::{OccupancyGrid, RobotCells, RobotConfig};
use crate::tomldoc::Limit;
use crate::track::{Track, Tracker};
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Settings of the path planner (module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PathConfig {
    /// Slice thickness along the axis (m): the paper's 10 cm voxel depth
    /// (pipe-navigation paper section 3.4).
    pub slice_m: f64,
    /// Length of the planned path (m): slices up to here. Default 2.0
    /// (assumed): the obstacles of the paper's section 5.3 are seen from
    /// 2.5 m, and the pipe's wall, which the view is built on, is lost in
    /// the amplitude gate from 2.7 m.
    pub planning_distance_m: f64,
    /// Largest angle between a path step and the axis, in the plane across
    /// the pipe's width (degrees). Default 45 (assumed): the robot drives
    /// along the pipe.
    pub max_heading_deg: f64,
}

impl Default for PathConfig {
    fn default() -> Self {
        PathConfig { slice_m: 0.10, planning_distance_m: 2.0, max_heading_deg: 45.0 }
    }
}

impl PathConfig {
    /// Every numeric field with its valid range (section `path`).
    pub fn numeric_fields(&self) -> Vec<(Limit, f64)> {
        vec![
            (Limit::new("path.slice_m", 0.01, 1.0, "m"), self.slice_m),
            (Limit::new("path.planning_distance_m", 0.01, 20.0, "m"), self.planning_distance_m),
            (Limit::above("path.max_heading_deg", 0.0, 89.0, "degrees"), self.max_heading_deg),
        ]
    }

    /// Slices planned over: `ceil(planning_distance / slice)`, at least 1.
    pub fn slices(&self) -> usize {
        ((self.planning_distance_m / self.slice_m - 1e-9).ceil() as usize).max(1)
    }
}

/// Whether a polyline corner from a step of lateral offset `d_in` to one
/// of `d_out` (both over `step` along the axis, metres) can be driven on
/// arcs of radius `radius` (module docs: the fillet fits in half of each
/// segment).
pub fn turn_feasible(d_in: f64, d_out: f64, step: f64, radius: f64) -> bool {
    let a = (d_out.atan2(step) - d_in.atan2(step)).abs();
    let (l_in, l_out) = (d_in.hypot(step), d_out.hypot(step));
    radius * (0.5 * a).tan() <= 0.5 * l_in.min(l_out) + 1e-12
}

/// A Dijkstra state: slice, cell and the lateral step that led there.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
struct State {
    k: u32,
    i: u32,
    j: u32,
    d: i32,
}

/// A planned path: the cells `(k, i, j)` of its slices, and its length.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedPath {
    pub cells: Vec<(usize, usize, usize)>,
    /// Sum of the edge costs (m).
    pub length_m: f64,
}

/// The cost graph's moves for one robot and grid (module docs).
#[derive(Debug, Clone)]
pub struct Planner {
    slice_m: f64,
    resolution_m: f64,
    /// Largest lateral step (cells).
    max_lateral: i32,
    /// Largest vertical step (cells).
    climb: i32,
    /// For each incoming step `d` (index `d + max_lateral`), the outgoing
    /// steps the turn radius allows.
    turns: Vec<Vec<i32>>,
    /// Edge costs (micrometres), index `(di + L) * (2 C + 1) + dj + C`.
    costs: Vec<u64>,
}

impl Planner {
    pub fn new(robot: &RobotConfig, path: &PathConfig, resolution_m: f64) -> Self {
        let cells = RobotCells::new(robot, resolution_m);
        let max_lateral = (path.slice_m * path.max_heading_deg.to_radians().tan() / resolution_m + 1e-9).floor() as i32;
        let climb = cells.climb as i32;
        let turns = (-max_lateral..=max_lateral)
            .map(|d| {
                (-max_lateral..=max_lateral)
                    .filter(|&di| turn_feasible(d as f64 * resolution_m, di as f64 * resolution_m, path.slice_m, robot.turn_radius_m))
                    .collect()
            })
            .collect();
        let mut costs = Vec::new();
        for di in -max_lateral..=max_lateral {
            for dj in -climb..=climb {
                let (x, y) = (di as f64 * resolution_m, dj as f64 * resolution_m);
                costs.push(((x * x + y * y + path.slice_m * path.slice_m).sqrt() * 1e6).round() as u64);
            }
        }
        Planner { slice_m: path.slice_m, resolution_m, max_lateral, climb, turns, costs }
    }

    /// Whether the turn from lateral step `d_in` to `d_out` (cells) is
    /// allowed.
    pub fn turn_allowed(&self, d_in: i32, d_out: i32) -> bool {
        d_in.abs() <= self.max_lateral && self.turns[(d_in + self.max_lateral) as usize].contains(&d_out)
    }

    /// The shortest path from `start` in slice 0 (heading along the axis)
    /// to any valid cell of slice `slices - 1`, over the cells of an `nx x
    /// ny` grid where `valid(k, i, j)`. `None` if there is none (or `start`
    /// is not valid).
    pub fn plan<F>(&self, valid: F, nx: usize, ny: usize, slices: usize, start: (usize, usize)) -> Option<PlannedPath>
    where
        F: Fn(usize, usize, usize) -> bool,
    {
        if slices == 0 || start.0 >= nx || start.1 >= ny || !valid(0, start.0, start.1) {
            return None;
        }
        let (l, c) = (self.max_lateral, self.climb);
        let last = (slices - 1) as u32;
        let s0 = State { k: 0, i: start.0 as u32, j: start.1 as u32, d: 0 };
        let successors = |s: &State| -> Vec<(State, u64)> {
            let mut out = Vec::new();
            if s.k >= last {
                return out;
            }
            let k = (s.k + 1) as usize;
            for &di in &self.turns[(s.d + l) as usize] {
                let i = s.i as i64 + di as i64;
                if i < 0 || i >= nx as i64 {
                    continue;
                }
                for dj in -c..=c {
                    let j = s.j as i64 + dj as i64;
                    if j < 0 || j >= ny as i64 || !valid(k, i as usize, j as usize) {
                        continue;
                    }
                    let cost = self.costs[((di + l) * (2 * c + 1) + dj + c) as usize];
                    out.push((State { k: k as u32, i: i as u32, j: j as u32, d: di }, cost));
                }
            }
            out
        };
        let (states, cost) = pathfinding::directed::dijkstra::dijkstra(&s0, successors, |s| s.k == last)?;
        Some(PlannedPath {
            cells: states.iter().map(|s| (s.k as usize, s.i as usize, s.j as usize)).collect(),
            length_m: cost as f64 * 1e-6,
        })
    }

    pub fn slice_m(&self) -> f64 {
        self.slice_m
    }

    pub fn resolution_m(&self) -> f64 {
        self.resolution_m
    }
}

/// A frame's status in `paths.json`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PathStatus {
    /// A path to the planning distance exists.
    Ok,
    /// The along-axis view holds no way through.
    Blocked,
    /// No model, or too little of the pipe in view (module docs).
    NoView,
}

/// One frame of `obstacles.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameObstacles {
    pub index: usize,
    pub time_s: f64,
    /// The kept objects, the closest first ([`crate::obstacle`]).
    pub obstacles: Vec<Obstacle>,
}

/// One frame of `paths.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FramePath {
    pub index: usize,
    pub status: PathStatus,
    /// `[x, y, h]` per slice (m), pipe frame; empty unless `ok`.
    pub path_pipe: Vec<[f64; 3]>,
    /// The same points in the camera frame (m).
    pub path_camera: Vec<[f64; 3]>,
}

/// What the along-axis view looked like, for a debug PNG.
#[derive(Debug, Clone, PartialEq)]
pub struct AxisViewImage {
    pub index: usize,
    /// Cells per side, row 0 at the bottom.
    pub n: usize,
    pub resolution_m: f64,
    /// `h_o` after the median (m), infinite where empty.
    pub h: Vec<f32>,
    pub rho0: f64,
    pub max_h_m: f64,
    /// Cells `(i, j)` of the path, slice by slice.
    pub path: Vec<(usize, usize)>,
}

impl AxisViewImage {
    /// Pixels per cell in the PNG.
    pub const SCALE: usize = 4;

    /// The PNG: grey by `h_o` (black at 0, light grey at `max_h_m`), white
    /// where infinite (nothing seen, or below the amplitude gate, as the
    /// paper's Figure 4b), the model's circle in blue, the path in red (its
    /// start in green). Up is up, right is right.
    pub fn to_rgb(&self) -> image::RgbImage {
        let s = Self::SCALE;
        let n = self.n;
        let c = (n as f64 - 1.0) / 2.0;
        let side = (n * s) as u32;
        let mut img = image::RgbImage::from_fn(side, side, |px, py| {
            let (i, j) = (px as usize / s, n - 1 - py as usize / s);
            let v = self.h[j * n + i];
            if v.is_finite() {
                let g = (200.0 * (v as f64 / self.max_h_m).clamp(0.0, 1.0)) as u8;
                image::Rgb([g, g, g])
            } else {
                image::Rgb([255, 255, 255])
            }
        });
        // The circle r = rho(0), one pixel wide.
        let steps = 720;
        for k in 0..steps {
            let a = std::f64::consts::TAU * k as f64 / steps as f64;
            let px = ((c + self.rho0 * a.cos() / self.resolution_m + 0.5) * s as f64) as i64;
            let py = ((c - self.rho0 * a.sin() / self.resolution_m + 0.5) * s as f64) as i64;
            if px >= 0 && py >= 0 && px < side as i64 && py < side as i64 {
                img.put_pixel(px as u32, py as u32, image::Rgb([40, 90, 255]));
            }
        }
        // The start last, so that the slices above it do not hide it.
        let cells =
            self.path.iter().skip(1).map(|&c| (c, image::Rgb([230, 0, 0]))).chain(self.path.first().map(|&c| (c, image::Rgb([0, 200, 0]))));
        for ((i, j), colour) in cells {
            for dy in 0..s {
                for dx in 0..s {
                    let (px, py) = (i * s + dx, (n - 1 - j) * s + dy);
                    img.put_pixel(px as u32, py as u32, colour);
                }
            }
        }
        img
    }

    /// Writes the PNG atomically ([`crate::fsutil`]).
    pub fn write_png(&self, path: &Path) -> Result<()> {
        let mut bytes = std::io::Cursor::new(Vec::new());
        self.to_rgb()
            .write_to(&mut bytes, image::ImageFormat::Png)
            .map_err(|e| CoreError::Invalid { path: path.to_path_buf(), message: format!("PNG encoding failed: {e}") })?;
        crate::fsutil::write_atomic(path, &bytes.into_inner())
    }
}

/// One frame's results of [`ObstacleNavigator::process`].
#[derive(Debug, Clone, PartialEq)]
pub struct ObstacleFrame {
    pub obstacles: FrameObstacles,
    pub path: FramePath,
    /// [`AxisView::wall_coverage`]; 0 without a model.
    pub wall_coverage: f64,
    /// The along-axis view with the path, when asked for.
    pub image: Option<AxisViewImage>,
}

/// The along-axis view, obstacles, occupancy grid and path of a run, with
/// their state (the obstacle tracker) and buffers.
#[derive(Debug, Clone)]
pub struct ObstacleNavigator {
    view_cfg: AxisViewConfig,
    obstacle_cfg: ObstacleConfig,
    path_cfg: PathConfig,
    cells: RobotCells,
    planner: Planner,
    pitch: Vec<f32>,
    view: AxisView,
    detector: ObstacleDetector,
    tracker: Tracker,
    tracking: crate::config::TrackingConfig,
    /// `pipe.nominal_diameter_m / 2`; 0: unknown.
    nominal_radius_m: f64,
    lost: LostObstacles,
    grid: OccupancyGrid,
}

impl ObstacleNavigator {
    /// For frames whose pixel rays (unit, camera frame, row-major) are
    /// `rays`, with the settings of `cfg` (its `axis_view`, `obstacles`,
    /// `robot`, `path`; `tracking` for the obstacle tracks; the nominal
    /// diameter of `pipe` for the view's scale, [`crate::axisview`]).
    pub fn new(rays: &[DVec3], width: usize, height: usize, cfg: &NavConfig) -> Self {
        let res = cfg.axis_view.resolution_m;
        ObstacleNavigator {
            view_cfg: cfg.axis_view.clone(),
            obstacle_cfg: cfg.obstacles.clone(),
            path_cfg: cfg.path.clone(),
            cells: RobotCells::new(&cfg.robot, res),
            planner: Planner::new(&cfg.robot, &cfg.path, res),
            pitch: ray_pitch(rays, width, height),
            view: AxisView::new(&cfg.axis_view),
            detector: ObstacleDetector::new(),
            tracker: Tracker::new(cfg.tracking.clone()),
            tracking: cfg.tracking.clone(),
            nominal_radius_m: 0.5 * cfg.pipe.nominal_diameter_m,
            lost: LostObstacles::new(),
            grid: OccupancyGrid::new(),
        }
    }

    /// One frame: the camera-frame points `rays[i] * range[i]` of the
    /// pixels with `valid[i]` (finite range, amplitude gate), against the
    /// frame's model (`None` on a fit failure: `no_view`).
    #[allow(clippy::too_many_arguments)]
    pub fn process(
        &mut self,
        rays: &[DVec3],
        range: &[f32],
        valid: &[bool],
        model: Option<PipeModel>,
        index: usize,
        time_s: f64,
        keep_image: bool,
    ) -> ObstacleFrame {
        let mut frame = ObstacleFrame {
            obstacles: FrameObstacles { index, time_s, obstacles: Vec::new() },
            path: FramePath { index, status: PathStatus::NoView, path_pipe: Vec::new(), path_camera: Vec::new() },
            wall_coverage: 0.0,
            image: None,
        };
        let (gate_m, gate_rad, confirm) =
            (self.tracking.gate_distance_m, self.tracking.gate_angle_deg.to_radians(), self.tracking.confirm_frames);
        let Some(model) = model else {
            self.view.clear();
            self.tracker.update(index, time_s, &[]);
            self.lost.update(time_s, &[], &[], &self.obstacle_cfg, confirm, gate_m, gate_rad);
            frame.image = keep_image.then(|| self.image(index, &[]));
            return frame;
        };
        let nominal = (self.nominal_radius_m > 0.0).then_some(self.nominal_radius_m);
        self.view.build(&self.view_cfg, rays, range, valid, &self.pitch, &model, nominal);
        frame.wall_coverage = self.view.wall_coverage(self.obstacle_cfg.wall_margin_m, self.view_cfg.wall_sectors);
        if frame.wall_coverage < self.view_cfg.min_wall_coverage {
            self.tracker.update(index, time_s, &[]);
            self.lost.update(time_s, &[], &[], &self.obstacle_cfg, confirm, gate_m, gate_rad);
            frame.image = keep_image.then(|| self.image(index, &[]));
            return frame;
        }

        // Obstacles and their tracks.
        let mut obstacles = self.detector.detect(&self.view, &self.obstacle_cfg);
        let centre = 0.5 * self.obstacle_cfg.min_size_m;
        let thetas: Vec<f64> = obstacles.iter().map(|o| o.track_theta(centre)).collect();
        let dets: Vec<(f64, f64)> = obstacles.iter().zip(&thetas).map(|(o, &th)| (o.distance_m, th)).collect();
        for (o, id) in obstacles.iter_mut().zip(self.tracker.update(index, time_s, &dets)) {
            o.track_id = id;
        }
        let lost = self.lost.update(time_s, &obstacles, &thetas, &self.obstacle_cfg, confirm, gate_m, gate_rad);
        frame.obstacles.obstacles = obstacles;
        if lost > 0 {
            // An obstacle known to be ahead is out of view.
            frame.image = keep_image.then(|| self.image(index, &[]));
            return frame;
        }

        // Occupancy grid and path.
        let slices = self.path_cfg.slices();
        // The free cross-section: the view's circle less the wall margin.
        let free_radius = self.view.rho0 - self.obstacle_cfg.wall_margin_m;
        self.grid.build(&self.view, self.detector.grid_h(), free_radius, &self.cells, self.path_cfg.slice_m, slices);
        let n = self.view.n;
        // The camera's position across the pipe (scaled like the view).
        let Some(basis) = self.view.basis else { return frame };
        let (xc, yc, hc) = basis.section(DVec3::ZERO);
        let rho = model.radius_at(hc);
        let s = if rho > 1e-9 { self.view.rho0 / rho } else { 1.0 };
        let (xc, yc) = (xc * s, yc * s);
        let start = (0..n * n)
            .filter(|&k| self.grid.supported(0, k % n, k / n))
            .map(|k| {
                let (x, y) = self.view.cell_centre(k % n, k / n);
                ((x - xc).powi(2) + (y - yc).powi(2), k)
            })
            .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
            .map(|(_, k)| (k % n, k / n));
        let planned = start.and_then(|st| self.planner.plan(|k, i, j| self.grid.supported(k, i, j), n, n, slices, st));
        let mut cells = Vec::new();
        match planned {
            Some(path) => {
                frame.path.status = PathStatus::Ok;
                for &(k, i, j) in &path.cells {
                    let (x, y) = self.view.cell_centre(i, j);
                    // (Rounded to the nanometre: 0.3, not 0.30000000000000004.)
                    let h = (k as f64 * self.path_cfg.slice_m * 1e9).round() * 1e-9;
                    frame.path.path_pipe.push([x, y, h]);
                    frame.path.path_camera.push(basis.to_camera(x, y, h).to_array());
                    cells.push((i, j));
                }
            }
            None => frame.path.status = PathStatus::Blocked,
        }
        frame.image = keep_image.then(|| self.image(index, &cells));
        frame
    }

    fn image(&self, index: usize, path: &[(usize, usize)]) -> AxisViewImage {
        AxisViewImage {
            index,
            n: self.view.n,
            resolution_m: self.view.resolution_m,
            h: self.view.h.clone(),
            rho0: self.view.rho0,
            max_h_m: self.view_cfg.max_h_m,
            path: path.to_vec(),
        }
    }

    /// The obstacle tracks so far (`obstacle_tracks.json`).
    pub fn tracks(&self) -> Vec<Track> {
        self.tracker.tracks()
    }

    /// The last frame's along-axis view.
    pub fn view(&self) -> &AxisView {
        &self.view
    }

    /// The last frame's occupancy grid (`O_supp`).
    pub fn grid(&self) -> &OccupancyGrid {
        &self.grid
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fillet_bound_by_hand() {
        // R = 0.5 m, 10 cm steps: from straight ahead, a lateral offset of
        // x turns by atan(x / 0.1); the fillet needs 0.5 tan(a / 2) <= 0.05,
        // a <= 2 atan(0.1) = 11.42 degrees: x <= 0.1 tan(11.42 deg) = 2.02
        // cm.
        assert!(turn_feasible(0.0, 0.02, 0.1, 0.5));
        assert!(!turn_feasible(0.0, 0.021, 0.1, 0.5));
        // Symmetric, and a straight line is always feasible.
        assert!(turn_feasible(0.02, 0.0, 0.1, 0.5) && !turn_feasible(0.021, 0.0, 0.1, 0.5));
        assert!(turn_feasible(0.05, 0.05, 0.1, 100.0));
        // Radius 0: any corner.
        assert!(turn_feasible(-0.1, 0.1, 0.1, 0.0));
    }

    /// Valid cells: slice k holds the cells listed for it, in one row.
    fn cells(k: usize, i: usize, j: usize, lists: &[&[usize]]) -> bool {
        j == 0 && lists.get(k).is_some_and(|l| l.contains(&i))
    }

    #[test]
    fn the_turn_radius_rejects_the_zig_zag_plain_dijkstra_takes() {
        // Lateral cells of 1 cm, slices of 10 cm, start at column 20. Valid
        // cells: a zig-zag 20, 22, 20, 22, 20, 22 and a smooth swerve 20,
        // 21, 23, 26, 30, 34 (steps of 1, 2, 3, 4, 4 cm: 52.23 cm). Turn
        // radius 0.6 m: the fillet allows 2 atan(0.05 / 0.6) = 9.5 degrees
        // per corner. The swerve's corners turn 5.7, 5.6, 5.4, 5.1 and 0
        // degrees; every other path has a corner of at least 11.4 degrees
        // (a 2 cm step from straight ahead, or a reversal of a 1 cm step).
        // The shortest of those, e.g. 20, 21, 20, 22, 20, 22, is two 1 cm
        // and three 2 cm steps: 50.69 cm.
        let zig: [&[usize]; 6] = [&[20], &[22, 21], &[20, 23], &[22, 26], &[20, 30], &[22, 34]];
        let valid = |k: usize, i: usize, j: usize| cells(k, i, j, &zig);
        let robot = RobotConfig { turn_radius_m: 0.6, max_climb_m: 0.0, ..RobotConfig::default() };
        let path = PathConfig { slice_m: 0.1, planning_distance_m: 0.6, max_heading_deg: 45.0 };
        assert_eq!(path.slices(), 6);
        let planner = Planner::new(&robot, &path, 0.01);
        let step = |d: f64| (0.01 * d).hypot(0.1);
        let found = planner.plan(valid, 40, 1, 6, (20, 0)).expect("the swerve");
        let len = found.length_m;
        let xs: Vec<usize> = found.cells.iter().map(|c| c.1).collect();
        assert_eq!(xs, vec![20, 21, 23, 26, 30, 34]);
        let want: f64 = [1.0, 2.0, 3.0, 4.0, 4.0].iter().map(|&d| step(d)).sum();
        // Costs are whole micrometres per edge: 5 edges round by 2.5 um.
        assert!((len - want).abs() < 3e-6, "{len} vs {want}");

        // Plain Dijkstra over (slice, cell) without the heading: shorter,
        // and a turn the robot cannot drive.
        let plain = pathfinding::directed::dijkstra::dijkstra(
            &(0usize, 20usize),
            |&(k, i): &(usize, usize)| {
                (0..40usize)
                    .filter(move |&ii| valid(k + 1, ii, 0) && ii.abs_diff(i) <= 10)
                    .map(move |ii| ((k + 1, ii), (step(ii.abs_diff(i) as f64) * 1e6).round() as u64))
                    .collect::<Vec<_>>()
            },
            |&(k, _)| k == 5,
        )
        .expect("a plain path");
        let plain_len = plain.1 as f64 * 1e-6;
        assert!((plain_len - (2.0 * step(1.0) + 3.0 * step(2.0))).abs() < 3e-6, "{plain_len}");
        let xs: Vec<f64> = plain.0.iter().map(|s| 0.01 * s.1 as f64).collect();
        let mut prev = 0.0;
        let mut infeasible = false;
        for w in xs.windows(2) {
            let d = w[1] - w[0];
            infeasible |= !turn_feasible(prev, d, 0.1, 0.6);
            prev = d;
        }
        assert!(infeasible, "{xs:?}");
        assert!(!planner.turn_allowed(0, 2) && !planner.turn_allowed(1, -1) && planner.turn_allowed(1, 2));
    }

    #[test]
    fn climbs_are_bounded_by_max_climb() {
        // One column; the valid cell rises from row 0 to row 12 between
        // slices 1 and 2: a 12 cm step is allowed with max_climb 0.12 m, a
        // 13 cm one is not.
        for (rise, ok) in [(12usize, true), (13, false)] {
            let valid = move |k: usize, i: usize, j: usize| i == 0 && j == if k < 2 { 0 } else { rise };
            let planner = Planner::new(&RobotConfig::default(), &PathConfig { planning_distance_m: 0.4, ..PathConfig::default() }, 0.01);
            let p = planner.plan(valid, 1, 30, 4, (0, 0));
            assert_eq!(p.is_some(), ok, "rise {rise}");
            if let Some(p) = p {
                assert_eq!(p.cells.iter().map(|c| c.2).collect::<Vec<_>>(), vec![0, 0, rise, rise]);
                assert!((p.length_m - (0.3 + (0.1f64.hypot(0.12) - 0.1))).abs() < 1e-5);
            }
        }
    }
}
