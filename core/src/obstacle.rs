//! Obstacles in the along-axis view (pipe-navigation paper sections 3.4 and
//! 5.3): "the closest object larger than 5 x 5 cm within the along-axis
//! view", here every such object of the frame, the closest first, tracked
//! over frames.
//!
//! 1. **Wall.** The wall maps onto the ring `r' = rho(0)` of the view (the
//!    nominal radius where given, [`crate::axisview`]; `rho(0)` below
//!    stands for either). A cell whose centre lies farther than `rho(0) -
//!    wall_margin_m` from the axis is wall, never obstacle.
//! 2. **Objects.** The other finite cells form objects: 8-connected cells
//!    whose `h` differ by at most `max_step_m` between neighbours, so that
//!    an object in front of a farther one (the box before the pipe's end
//!    wall) is a separate object.
//! 3. **Size.** An object is kept when its bounding box is at least
//!    `min_size_m` wide and high and it covers at least `min_size_m^2`
//!    (the paper's 5 x 5 cm), so that a thin arc of noisy wall cells whose
//!    bounding box is large is still dropped.
//! 4. **Distance.** The `near_quantile` quantile (default the lower decile)
//!    of the `h` of the object's cells. The near face is where the object
//!    starts, the minimum `h` in principle; a low quantile stays on that
//!    face (every cell of a face perpendicular to the axis holds its `h`)
//!    but skips the odd cell the median left in front of it (a flying
//!    pixel, a mixed pixel at the face's rim). The mean or median would
//!    move back as more of the object's top or sides come into view (the
//!    paper's section 3.3 argument for the landmarks' lowest pixel).
//!    `x_m`, `y_m` are the centre of the bounding box, `width_m`,
//!    `height_m` its size (cells times the resolution). The occupancy grid
//!    takes every cell of a kept object at the object's smallest `h`
//!    ([`ObstacleDetector::grid_h`]): conservative, and whole.
//! 5. **Tracking.** Each frame's objects are fed to a
//!    [`crate::track::Tracker`] (the landmarks' gates: 10 cm and 23
//!    degrees, pipe-navigation paper section 3.3) as `(distance, theta)`
//!    with theta the side of the object's centre; an object centred within
//!    `min_size_m / 2` of the axis (a plate filling the pipe) has no side
//!    and is tracked at theta 0. A track's approach speed is minus the slope
//!    of distance over time (section 5.3, Table 2).
//! 6. **Lost ahead.** The camera sees the pipe's bottom only from about
//!    0.55 m on (the SR3000's 19.8 degree half field of view over a 0.20 m
//!    radius), so an obstacle close ahead leaves the view while it is still
//!    in the robot's way, and the along-axis view, which holds what is in
//!    view, would call its place free (the paper's section 5.3: "the
//!    obstacle disappears ... when it gets 0.6-0.7 meter the camera").
//!    A [`LostObstacles`] keeps each confirmed obstacle track (at least
//!    `tracking.confirm_frames` detections) whose last detection lay within
//!    `lost_within_m`; while it goes undetected and its near face,
//!    extrapolated at the track's approach speed, is still ahead (`h > 0`),
//!    the frame is `no_view` ([`crate::path`]): the view cannot place an
//!    obstacle known to be there. A detection within the tracking gates of
//!    its predicted place ends that.
//!
//! ## Settings (`[obstacles]`)
//!
//! | field | default | valid | unit | source |
//! |---|---|---|---|---|
//! | `wall_margin_m` | 0.02 | [0, 0.5] | m | this crate (see field) |
//! | `min_size_m` | 0.05 | (0, 1] | m | pipe-navigation paper section 5.3 |
//! | `max_step_m` | 0.05 | (0, 10] | m | this crate (see field) |
//! | `near_quantile` | 0.10 | [0, 1] | | this crate (see above) |
//! | `lost_within_m` | 1.0 | [0, 100] | m | this crate (see field) |

use crate::axisview::AxisView;
use crate::tomldoc::Limit;
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// Settings of obstacle detection (module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObstacleConfig {
    /// Cells whose centre lies farther than `rho(0) - wall_margin_m` from
    /// the axis are wall (m); the occupancy grid ([`crate::occupancy`])
    /// treats them as occupied. Default 0.02 (this crate): on exact data a
    /// wall point fills cells up to 1.1 cm inside the ring (half a footprint
    /// diagonal at 3 m, [`crate::axisview`]); 2 cm leaves about 1 cm for
    /// range noise and the fit's radius error, and keeps 6 of the 8 cm of
    /// the small obstacle scene's box (`scenes/obstacle_small.toml`,
    /// resting on the bottom) out of the wall, where 3 cm (the deviation
    /// threshold of the paper's section 5.2) would leave it 5 cm, right at
    /// the size threshold.
    pub wall_margin_m: f64,
    /// Smallest object kept, across and up (m): the pipe-navigation paper
    /// section 5.3, "larger than 5 x 5 cm".
    pub min_size_m: f64,
    /// Largest difference in `h` between neighbouring cells of one object
    /// (m). Default 0.05 (this crate): five times the range noise of an
    /// SR3000 at 2 m, and half the 10 cm slice of the occupancy grid, so
    /// that two objects one slice apart stay two.
    pub max_step_m: f64,
    /// Quantile of the object's cell `h` reported as its distance (module
    /// docs, item 4). Default 0.10 (this crate); 0 gives the minimum.
    pub near_quantile: f64,
    /// A confirmed obstacle track last seen within this distance (m) that
    /// goes undetected makes the frame `no_view` while its extrapolated
    /// near face is ahead (module docs, item 6). Default 1.0 (this crate):
    /// beyond the 0.6-0.7 m where the paper lost its obstacles, and short of
    /// the 2.5 m from which it saw them, so that a detection missed far
    /// ahead (a small object at the size threshold) does not stop the
    /// robot. 0 disables it.
    pub lost_within_m: f64,
}

impl Default for ObstacleConfig {
    fn default() -> Self {
        ObstacleConfig { wall_margin_m: 0.02, min_size_m: 0.05, max_step_m: 0.05, near_quantile: 0.10, lost_within_m: 1.0 }
    }
}

impl ObstacleConfig {
    /// Every numeric field with its valid range (section `obstacles`).
    pub fn numeric_fields(&self) -> Vec<(Limit, f64)> {
        vec![
            (Limit::new("obstacles.wall_margin_m", 0.0, 0.5, "m"), self.wall_margin_m),
            (Limit::above("obstacles.min_size_m", 0.0, 1.0, "m"), self.min_size_m),
            (Limit::above("obstacles.max_step_m", 0.0, 10.0, "m"), self.max_step_m),
            (Limit::new("obstacles.near_quantile", 0.0, 1.0, "(a quantile)"), self.near_quantile),
            (Limit::new("obstacles.lost_within_m", 0.0, 100.0, "m"), self.lost_within_m),
        ]
    }
}

/// One obstacle of a frame, as written to `obstacles.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Obstacle {
    /// `h` of its near face (m), module docs item 4.
    pub distance_m: f64,
    /// Centre across the pipe, x to the right and y up (m).
    pub x_m: f64,
    pub y_m: f64,
    /// Bounding box across the pipe (m).
    pub width_m: f64,
    pub height_m: f64,
    /// Track the obstacle was given ([`crate::track::Tracker`]).
    pub track_id: usize,
}

impl Obstacle {
    /// Theta fed to the tracker: the side of the centre (0 left, pi/2 up),
    /// 0 for an object centred within `centre_radius_m` of the axis.
    pub fn track_theta(&self, centre_radius_m: f64) -> f64 {
        if self.x_m.hypot(self.y_m) < centre_radius_m {
            return 0.0;
        }
        let t = self.y_m.atan2(-self.x_m).rem_euclid(TAU);
        if t >= TAU { 0.0 } else { t }
    }
}

/// One obstacle track as [`LostObstacles`] follows it: its detections'
/// count, the last one, and the sums of its least-squares line of distance
/// over time.
#[derive(Debug, Clone, PartialEq)]
struct Followed {
    track_id: usize,
    /// The [`LostObstacles::update`] call that last saw it.
    last_frame: u64,
    n: usize,
    last_time: f64,
    last_distance: f64,
    last_theta: f64,
    sums: [f64; 5],
}

impl Followed {
    /// Approach speed (m/s, positive closing in): minus the slope of
    /// distance over time; 0 before two detections at distinct times.
    fn speed(&self) -> f64 {
        let [n, st, sd, stt, std] = self.sums;
        let den = n * stt - st * st;
        if n < 2.0 || den <= 1e-12 * n * n { 0.0 } else { -(n * std - st * sd) / den }
    }

    fn predicted(&self, time_s: f64) -> f64 {
        self.last_distance - self.speed().max(0.0) * (time_s - self.last_time)
    }
}

/// Obstacles lost from view while still ahead (module docs, item 6).
#[derive(Debug, Clone, Default)]
pub struct LostObstacles {
    followed: Vec<Followed>,
    frame: u64,
}

impl LostObstacles {
    pub fn new() -> Self {
        LostObstacles::default()
    }

    /// Takes one frame's detections (with their track ids and the thetas
    /// they were tracked at); returns how many confirmed tracks are lost
    /// ahead. `gate_m`, `gate_rad`: the tracking gates; `confirm`: the
    /// detections that confirm a track.
    #[allow(clippy::too_many_arguments)]
    pub fn update(
        &mut self,
        time_s: f64,
        detections: &[Obstacle],
        thetas: &[f64],
        cfg: &ObstacleConfig,
        confirm: usize,
        gate_m: f64,
        gate_rad: f64,
    ) -> usize {
        self.frame += 1;
        let frame = self.frame;
        for (o, &th) in detections.iter().zip(thetas) {
            let k = match self.followed.iter().position(|f| f.track_id == o.track_id) {
                Some(k) => k,
                None => {
                    self.followed.push(Followed {
                        track_id: o.track_id,
                        last_frame: frame,
                        n: 0,
                        last_time: time_s,
                        last_distance: o.distance_m,
                        last_theta: th,
                        sums: [0.0; 5],
                    });
                    self.followed.len() - 1
                }
            };
            let f = &mut self.followed[k];
            f.n += 1;
            f.last_frame = frame;
            f.last_time = time_s;
            f.last_distance = o.distance_m;
            f.last_theta = th;
            let (t, d) = (time_s, o.distance_m);
            let s = &mut f.sums;
            *s = [s[0] + 1.0, s[1] + t, s[2] + d, s[3] + t * t, s[4] + t * d];
        }
        // An undetected track found again under another id (a detection
        // within the gates of its predicted place) is dropped, as is one
        // whose near face is predicted to have reached the camera.
        let found_again = |f: &Followed| {
            let p = f.predicted(time_s);
            detections
                .iter()
                .zip(thetas)
                .any(|(o, &th)| (o.distance_m - p).abs() <= gate_m && crate::track::angle_diff(th, f.last_theta).abs() <= gate_rad)
        };
        self.followed.retain(|f| f.last_frame == frame || (f.predicted(time_s) > 0.0 && !found_again(f)));
        self.followed.iter().filter(|f| f.last_frame != frame && f.n >= confirm && f.last_distance <= cfg.lost_within_m).count()
    }
}

/// Segments objects in an along-axis view, with buffers reused from frame
/// to frame.
#[derive(Debug, Clone, Default)]
pub struct ObstacleDetector {
    labels: Vec<u32>,
    stack: Vec<usize>,
    cells: Vec<usize>,
    hs: Vec<f32>,
    grid_h: Vec<f32>,
}

impl ObstacleDetector {
    pub fn new() -> Self {
        ObstacleDetector::default()
    }

    /// The objects of `view` (module docs), the closest first; `track_id`
    /// is left 0.
    pub fn detect(&mut self, view: &AxisView, cfg: &ObstacleConfig) -> Vec<Obstacle> {
        let n = view.n;
        let res = view.resolution_m;
        let mut out = Vec::new();
        if view.model.is_none() {
            return out;
        }
        self.labels.clear();
        self.labels.resize(n * n, 0);
        self.grid_h.clear();
        self.grid_h.extend_from_slice(&view.h);
        let inner = view.rho0 - cfg.wall_margin_m;
        let candidate = |c: usize| view.h[c].is_finite() && view.cell_radius(c % n, c / n) <= inner;
        let step = cfg.max_step_m as f32;
        let eps = 1e-9;
        let mut next = 0u32;
        for start in 0..n * n {
            if self.labels[start] != 0 || !candidate(start) {
                continue;
            }
            next += 1;
            self.labels[start] = next;
            self.stack.clear();
            self.cells.clear();
            self.stack.push(start);
            while let Some(c) = self.stack.pop() {
                self.cells.push(c);
                let (i, j) = ((c % n) as isize, (c / n) as isize);
                for dj in -1isize..=1 {
                    for di in -1isize..=1 {
                        let (ii, jj) = (i + di, j + dj);
                        if (di == 0 && dj == 0) || ii < 0 || jj < 0 || ii >= n as isize || jj >= n as isize {
                            continue;
                        }
                        let d = jj as usize * n + ii as usize;
                        if self.labels[d] == 0 && candidate(d) && (view.h[d] - view.h[c]).abs() <= step {
                            self.labels[d] = next;
                            self.stack.push(d);
                        }
                    }
                }
            }
            let (mut i0, mut i1, mut j0, mut j1) = (usize::MAX, 0usize, usize::MAX, 0usize);
            for &c in &self.cells {
                let (i, j) = (c % n, c / n);
                i0 = i0.min(i);
                i1 = i1.max(i);
                j0 = j0.min(j);
                j1 = j1.max(j);
            }
            let width = (i1 - i0 + 1) as f64 * res;
            let height = (j1 - j0 + 1) as f64 * res;
            let area = self.cells.len() as f64 * res * res;
            let min = cfg.min_size_m;
            if width < min - eps || height < min - eps || area < min * min - eps {
                continue;
            }
            self.hs.clear();
            self.hs.extend(self.cells.iter().map(|&c| view.h[c]));
            let k = ((cfg.near_quantile * (self.hs.len() - 1) as f64).floor() as usize).min(self.hs.len() - 1);
            let (_, q, _) = self.hs.select_nth_unstable_by(k, |a, b| a.total_cmp(b));
            let distance = *q as f64;
            let nearest = self.hs.iter().copied().fold(f32::INFINITY, f32::min);
            for &c in &self.cells {
                self.grid_h[c] = nearest;
            }
            let (xa, ya) = view.cell_centre(i0, j0);
            let (xb, yb) = view.cell_centre(i1, j1);
            out.push(Obstacle {
                distance_m: distance,
                x_m: 0.5 * (xa + xb),
                y_m: 0.5 * (ya + yb),
                width_m: width,
                height_m: height,
                track_id: 0,
            });
        }
        out.sort_by(|a, b| a.distance_m.total_cmp(&b.distance_m));
        out
    }

    /// The view as the occupancy grid takes it ([`crate::occupancy`]),
    /// after [`ObstacleDetector::detect`]: `h_o`, but every cell of a kept
    /// object holding the object's smallest `h`, so that the object enters
    /// the grid whole in the slice where it starts. A face across the axis
    /// whose cells straddle a slice boundary (by f32 rounding on exact
    /// frames, by noise on a camera's) would otherwise put part of itself
    /// into the slice and leave the robot neither the ground nor its top.
    pub fn grid_h(&self) -> &[f32] {
        &self.grid_h
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::axisview::AxisViewConfig;
    use crate::fit::PipeModel;

    /// An empty 1 cm view of a 0.20 m radius pipe on the camera axis.
    fn view() -> AxisView {
        let mut v = AxisView::new(&AxisViewConfig::default());
        v.model = Some(PipeModel::on_camera_axis(0.2));
        v.rho0 = 0.2;
        v
    }

    /// Fills cells with centres in `[x0, x1] x [y0, y1]` (cm) with `h`.
    fn fill(v: &mut AxisView, x0: i32, x1: i32, y0: i32, y1: i32, h: f32) {
        let c = v.centre() as i32;
        for y in y0..=y1 {
            for x in x0..=x1 {
                let k = (y + c) as usize * v.n + (x + c) as usize;
                v.h[k] = h;
            }
        }
    }

    #[test]
    fn five_by_five_is_kept_four_wide_is_not() {
        let mut v = view();
        // 5 x 5 cells at 1.2 m, its centre 7 cm left and 5 cm down.
        fill(&mut v, -9, -5, -7, -3, 1.2);
        // 4 x 8 cells at 0.9 m (too narrow), on the right.
        fill(&mut v, 5, 8, -4, 3, 0.9);
        let o = ObstacleDetector::new().detect(&v, &ObstacleConfig::default());
        assert_eq!(o.len(), 1, "{o:?}");
        let o = &o[0];
        assert!((o.distance_m - 1.2).abs() < 1e-6);
        assert!((o.x_m + 0.07).abs() < 1e-9 && (o.y_m + 0.05).abs() < 1e-9, "{o:?}");
        assert!((o.width_m - 0.05).abs() < 1e-9 && (o.height_m - 0.05).abs() < 1e-9);
        // Left and down (x = -r cos theta < 0, y = r sin theta < 0): theta
        // between 3 pi / 2 and 2 pi.
        let th = o.track_theta(0.025);
        assert!(th > 1.5 * std::f64::consts::PI && th < TAU, "{th}");
    }

    #[test]
    fn objects_split_at_steps_in_h_and_come_closest_first() {
        let mut v = view();
        // A 20 x 10 cm face at 2.0 m with a 10 x 10 cm face at 1.5 m in
        // front of its left half: two objects (0.5 m step), the nearer
        // first. Within an object a 4 cm ramp in h stays one object.
        fill(&mut v, -10, 9, -5, 4, 2.0);
        fill(&mut v, -10, -1, -5, 4, 1.5);
        for x in 0..10 {
            fill(&mut v, x, x, -5, 4, 2.0 + 0.004 * x as f32);
        }
        let o = ObstacleDetector::new().detect(&v, &ObstacleConfig::default());
        assert_eq!(o.len(), 2, "{o:?}");
        assert!((o[0].distance_m - 1.5).abs() < 1e-6);
        assert!((o[1].distance_m - 2.0).abs() < 1e-6);
        assert!((o[0].width_m - 0.10).abs() < 1e-9 && (o[1].width_m - 0.10).abs() < 1e-9);
    }

    #[test]
    fn the_near_quantile_skips_a_stray_cell_in_front() {
        let mut v = view();
        // 10 x 10 cells at 1.0 m, one at 0.97 m (within the 5 cm step, so
        // part of the object): the minimum would say 0.97, the lower decile
        // of 100 cells (the 10th smallest) says 1.0.
        fill(&mut v, -5, 4, -5, 4, 1.0);
        fill(&mut v, 0, 0, 0, 0, 0.97);
        let cfg = ObstacleConfig::default();
        let o = ObstacleDetector::new().detect(&v, &cfg);
        assert!((o[0].distance_m - 1.0).abs() < 1e-6, "{o:?}");
        let o = ObstacleDetector::new().detect(&v, &ObstacleConfig { near_quantile: 0.0, ..cfg });
        assert!((o[0].distance_m - 0.97).abs() < 1e-6, "{o:?}");
    }

    #[test]
    fn the_grid_takes_an_object_whole_at_its_nearest_cell() {
        // A 10 x 10 cm face whose cells alternate 1.5999 and 1.6001 m
        // (straddling a slice boundary at 1.6 m): every cell of it goes to
        // the grid at 1.5999; a cell outside any kept object keeps its h.
        let mut v = view();
        fill(&mut v, -5, 4, -5, 4, 1.6001);
        for x in (-5..5).step_by(2) {
            fill(&mut v, x, x, -5, 4, 1.5999);
        }
        fill(&mut v, 10, 10, 10, 10, 0.9);
        let mut d = ObstacleDetector::new();
        assert_eq!(d.detect(&v, &ObstacleConfig::default()).len(), 1);
        let c = v.centre();
        for y in -5..5i32 {
            for x in -5..5i32 {
                let k = (y + c as i32) as usize * v.n + (x + c as i32) as usize;
                assert_eq!(d.grid_h()[k], 1.5999);
            }
        }
        assert_eq!(d.grid_h()[(10 + c) * v.n + 10 + c], 0.9);
        assert_eq!(d.grid_h()[c * v.n + c + 20], f32::INFINITY);
    }

    #[test]
    fn wall_cells_are_not_obstacles() {
        let mut v = view();
        // Every cell from 18 cm out (rho(0) - 2 cm) holds the wall at 0.8 m:
        // no obstacle. One ring of cells more (from 17 cm) makes a ring
        // object.
        for j in 0..v.n {
            for i in 0..v.n {
                if v.cell_radius(i, j) > 0.18 + 1e-9 {
                    v.h[j * v.n + i] = 0.8;
                }
            }
        }
        let cfg = ObstacleConfig::default();
        assert!(ObstacleDetector::new().detect(&v, &cfg).is_empty());
        for j in 0..v.n {
            for i in 0..v.n {
                if v.cell_radius(i, j) > 0.17 + 1e-9 {
                    v.h[j * v.n + i] = 0.8;
                }
            }
        }
        let o = ObstacleDetector::new().detect(&v, &cfg);
        assert_eq!(o.len(), 1);
        assert!(o[0].x_m.abs() < 1e-9 && o[0].y_m.abs() < 1e-9 && o[0].track_theta(0.025) == 0.0);
    }
}
