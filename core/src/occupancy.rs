//! The occupancy grid `O_g(x, y, h)` of the pipe-navigation paper section
//! 3.4, and the robot positions it allows: `O_fit` (the robot fits) and
//! `O_supp` (it fits and stands on ground).
//!
//! ## `O_g`
//!
//! Slices of `slice_m` (10 cm, the paper's 1 x 1 x 10 cm voxels) along the
//! axis over the cells of the along-axis view ([`crate::axisview`]). Slice
//! `k` covers `h` in `[k slice, (k + 1) slice)` and is thresholded at its
//! far end: `O_g = 1` where `h_o(x, y) < (k + 1) slice` (something starts
//! within the slice or before it; the cells of a kept obstacle all at the
//! obstacle's nearest `h`, [`crate::obstacle::ObstacleDetector::grid_h`]),
//! or where the cell is wall, its centre
//! farther than `rho - wall_margin_m` from the axis, `rho` the radius the
//! view maps the pipe onto (`rho(0)`, or the nominal radius,
//! [`crate::axisview`]) and the margin the obstacles'
//! ([`crate::obstacle::ObstacleConfig::wall_margin_m`]). Cells
//! nothing was seen in are free, as in the paper (an along-axis view shows
//! what is in the way, not what was seen to be empty).
//!
//! ## The robot's cross-section in cells
//!
//! The robot stands on its base: position `(i, j)` is the cell at the
//! middle of its bottom edge. With `w = round(width / 2 res)`, `a =
//! round(height / res)`, `c = round(clearance / res)`, `t =
//! round(ground_tolerance / res)`, cell offsets `(di, dj)` from it:
//!
//! - body: `|di| <= w`, `0 <= dj <= a` (the cells whose centres lie in the
//!   robot's `width x height` rectangle, its base on the base cell's
//!   centre);
//! - clearance envelope: `|di| <= w + c`, `c <= dj <= a + c`: the body
//!   grown by the clearance to the sides and above, but not within `c` of
//!   the ground, where the robot touches it (a robot at the bottom of a
//!   round pipe has the wall at its lower corners);
//! - flat free zone: the base row, `|di| <= w`, `dj = 0`;
//! - flat occupied zone: the row `t + 1` below the base, `|di| <= w`, `dj =
//!   -1 - t`;
//! - contact: the row right below the base, `|di| <= w`, `dj = -1`.
//!
//! Cells outside the grid count as occupied.
//!
//! ## `O_fit` and `O_supp`
//!
//! `O_fit` is the erosion of free space by the body and the clearance
//! envelope: every cell of both free. The paper's ground support is "two
//! sets of erosions using flat masks with the same width as the robot.
//! The first searches for flat free zones, the second for flat occupied
//! zones": here the flat free zone must be free (the robot's base row is
//! clear across its width) and the flat occupied zone occupied (ground
//! across the whole width, `t + 1` rows below the base at the lowest), and
//! at least one contact cell occupied (the robot rests on its highest
//! ground point instead of hovering over it). So under every column of the
//! base the ground's top lies in the `t + 1` rows below it: "mostly flat"
//! to within `ground_tolerance_m + resolution`. `O_supp` is the
//! intersection of the four.
//!
//! In a round pipe the free cross-section is a disc, and the robot's base
//! is a chord of it: the ground sags under the base's middle by `rho -
//! sqrt(rho^2 - (width / 2)^2)`, 3.0 cm for the 18 cm free disc (0.20 m
//! radius less the 2 cm wall margin) and a 20 cm base, and on a 1 cm grid
//! the base sits up to a cell higher than the chord: the first wall row
//! under the middle of the base lies 5 rows below it. The default
//! tolerance of 4 cm (`t = 4`) allows that, so the robot finds support at
//! the bottom (tested). Rectangles are counted with a summed-area table, so each
//! erosion costs four look-ups per cell whatever the robot's size.
//!
//! ## Settings (`[robot]`)
//!
//! | field | default | valid | unit | source |
//! |---|---|---|---|---|
//! | `width_m` | 0.20 | (0, 2] | m | assumed (a pipe robot for a 0.40 m pipe) |
//! | `height_m` | 0.12 | (0, 2] | m | assumed |
//! | `clearance_m` | 0.02 | [0, 0.5] | m | assumed |
//! | `turn_radius_m` | 0.5 | [0, 100] | m | assumed ([`crate::path`]) |
//! | `max_climb_m` | 0.12 | [0, 2] | m | assumed ([`crate::path`]) |
//! | `ground_tolerance_m` | 0.04 | [0, 1] | m | this crate (see above) |

use crate::axisview::AxisView;
use crate::tomldoc::Limit;
use serde::{Deserialize, Serialize};

/// The robot the path is planned for (module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotConfig {
    /// Width of the robot's cross-section (m). Default 0.20: half the
    /// 0.40 m sewer pipe of the paper's experiments (section 4); assumed,
    /// the paper gives no robot size.
    pub width_m: f64,
    /// Height of the robot's cross-section from its base (m). Default
    /// 0.12; assumed.
    pub height_m: f64,
    /// Free space the robot keeps to its sides and above (m). Default
    /// 0.02; assumed.
    pub clearance_m: f64,
    /// Smallest radius the robot can turn on (m), in the plane across the
    /// pipe's width ([`crate::path`]). Default 0.5; assumed.
    pub turn_radius_m: f64,
    /// Highest step up or down the robot can take from one slice to the
    /// next (m). Default 0.12, the robot's height; assumed.
    pub max_climb_m: f64,
    /// How far below its base the ground may fall away under the robot
    /// (m): module docs, "mostly flat". Default 0.04 (this crate): the 3.0
    /// cm sag of the default 18 cm free disc under a 20 cm base plus the
    /// grid's quantisation (module docs).
    pub ground_tolerance_m: f64,
}

impl Default for RobotConfig {
    fn default() -> Self {
        RobotConfig { width_m: 0.20, height_m: 0.12, clearance_m: 0.02, turn_radius_m: 0.5, max_climb_m: 0.12, ground_tolerance_m: 0.04 }
    }
}

impl RobotConfig {
    /// Every numeric field with its valid range (section `robot`).
    pub fn numeric_fields(&self) -> Vec<(Limit, f64)> {
        vec![
            (Limit::above("robot.width_m", 0.0, 2.0, "m"), self.width_m),
            (Limit::above("robot.height_m", 0.0, 2.0, "m"), self.height_m),
            (Limit::new("robot.clearance_m", 0.0, 0.5, "m"), self.clearance_m),
            (Limit::new("robot.turn_radius_m", 0.0, 100.0, "m"), self.turn_radius_m),
            (Limit::new("robot.max_climb_m", 0.0, 2.0, "m"), self.max_climb_m),
            (Limit::new("robot.ground_tolerance_m", 0.0, 1.0, "m"), self.ground_tolerance_m),
        ]
    }
}

/// The robot's cross-section in cells (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RobotCells {
    /// `w`: the body spans `2 w + 1` cells.
    pub half_width: usize,
    /// `a`: the body spans `a + 1` rows from the base.
    pub height: usize,
    /// `c`.
    pub clearance: usize,
    /// `t`.
    pub tolerance: usize,
    /// Largest step in rows between slices: `floor(max_climb / res)`.
    pub climb: usize,
}

impl RobotCells {
    pub fn new(robot: &RobotConfig, resolution_m: f64) -> Self {
        let cells = |v: f64| (v / resolution_m).round().max(0.0) as usize;
        RobotCells {
            half_width: cells(robot.width_m / 2.0),
            height: cells(robot.height_m),
            clearance: cells(robot.clearance_m),
            tolerance: cells(robot.ground_tolerance_m),
            climb: (robot.max_climb_m / resolution_m + 1e-9).floor() as usize,
        }
    }
}

/// Rectangle counts over a grid of occupied cells (summed-area table).
#[derive(Debug, Clone, Default)]
pub struct Morphology {
    sat: Vec<u32>,
    nx: usize,
    ny: usize,
}

impl Morphology {
    pub fn new() -> Self {
        Morphology::default()
    }

    /// Tabulates `occ` (`nx x ny`, row-major, true = occupied).
    pub fn build(&mut self, occ: &[bool], nx: usize, ny: usize) {
        self.nx = nx;
        self.ny = ny;
        let w = nx + 1;
        self.sat.clear();
        self.sat.resize(w * (ny + 1), 0);
        for j in 0..ny {
            let mut row = 0u32;
            for i in 0..nx {
                row += occ.get(j * nx + i).copied().unwrap_or(true) as u32;
                self.sat[(j + 1) * w + i + 1] = self.sat[j * w + i + 1] + row;
            }
        }
    }

    /// Occupied cells in `[i0, i1] x [j0, j1]` (inclusive), the cells
    /// outside the grid counting as occupied.
    pub fn occupied(&self, i0: isize, i1: isize, j0: isize, j1: isize) -> usize {
        if i1 < i0 || j1 < j0 {
            return 0;
        }
        let area = ((i1 - i0 + 1) * (j1 - j0 + 1)) as usize;
        let (a0, a1) = (i0.max(0), i1.min(self.nx as isize - 1));
        let (b0, b1) = (j0.max(0), j1.min(self.ny as isize - 1));
        if a1 < a0 || b1 < b0 {
            return area;
        }
        let inside = ((a1 - a0 + 1) * (b1 - b0 + 1)) as usize;
        let w = self.nx + 1;
        let s = |i: isize, j: isize| self.sat[j as usize * w + i as usize] as i64;
        let count = s(a1 + 1, b1 + 1) - s(a0, b1 + 1) - s(a1 + 1, b0) + s(a0, b0);
        count as usize + area - inside
    }

    /// `O_fit` and `O_supp` of the tabulated grid for `robot` (module
    /// docs) into `fit` and `supp` (`nx x ny` each).
    pub fn fit_and_support(&self, robot: &RobotCells, fit: &mut [bool], supp: &mut [bool]) {
        let (w, a, c, t) = (robot.half_width as isize, robot.height as isize, robot.clearance as isize, robot.tolerance as isize);
        let span = (2 * w + 1) as usize;
        for j in 0..self.ny as isize {
            for i in 0..self.nx as isize {
                let k = j as usize * self.nx + i as usize;
                let f = self.occupied(i - w, i + w, j, j + a) == 0 && self.occupied(i - w - c, i + w + c, j + c, j + a + c) == 0;
                fit[k] = f;
                supp[k] = f
                    && self.occupied(i - w, i + w, j, j) == 0
                    && self.occupied(i - w, i + w, j - 1, j - 1) > 0
                    && self.occupied(i - w, i + w, j - 1 - t, j - 1 - t) == span;
            }
        }
    }
}

/// `O_g` of one slice: occupied where `h_o < h` or in the wall, farther
/// than `free_radius_m` from the axis (module docs), into `out` (`n x n`).
/// `h_o` is the view's (or [`crate::obstacle::ObstacleDetector::grid_h`]),
/// `view` gives the cells' places.
pub fn occupancy_slice(view: &AxisView, h_o: &[f32], h: f64, free_radius_m: f64, out: &mut Vec<bool>) {
    let n = view.n;
    out.clear();
    out.resize(n * n, true);
    let inner = free_radius_m;
    let hf = h as f32;
    for j in 0..n {
        for i in 0..n {
            let k = j * n + i;
            out[k] = view.cell_radius(i, j) > inner || h_o.get(k).is_some_and(|&v| v < hf);
        }
    }
}

/// `O_supp` over the slices of one frame, with its buffers.
#[derive(Debug, Clone, Default)]
pub struct OccupancyGrid {
    /// Cells per side of a slice.
    pub n: usize,
    pub slices: usize,
    pub slice_m: f64,
    /// `O_supp`, slice-major (`slices x n x n`).
    pub supp: Vec<bool>,
    occ: Vec<bool>,
    prev: Vec<bool>,
    fit: Vec<bool>,
    morph: Morphology,
}

impl OccupancyGrid {
    pub fn new() -> Self {
        OccupancyGrid::default()
    }

    /// Builds `O_supp` for `slices` slices of `slice_m` from `h_o` over the
    /// cells of `view` ([`occupancy_slice`]). A slice whose `O_g` equals the
    /// previous one's (nothing in the view starts within it) reuses its
    /// erosions.
    pub fn build(&mut self, view: &AxisView, h_o: &[f32], free_radius_m: f64, robot: &RobotCells, slice_m: f64, slices: usize) {
        let n = view.n;
        let m = n * n;
        self.n = n;
        self.slices = slices;
        self.slice_m = slice_m;
        self.supp.clear();
        self.supp.resize(slices * m, false);
        self.fit.clear();
        self.fit.resize(m, false);
        self.prev.clear();
        for k in 0..slices {
            occupancy_slice(view, h_o, (k + 1) as f64 * slice_m, free_radius_m, &mut self.occ);
            let (done, rest) = self.supp.split_at_mut(k * m);
            let out = &mut rest[..m];
            if k > 0 && self.occ == self.prev {
                out.copy_from_slice(&done[(k - 1) * m..]);
            } else {
                self.morph.build(&self.occ, n, n);
                self.morph.fit_and_support(robot, &mut self.fit, out);
            }
            std::mem::swap(&mut self.occ, &mut self.prev);
        }
    }

    /// `O_supp` at slice `k`, cell `(i, j)`.
    pub fn supported(&self, k: usize, i: usize, j: usize) -> bool {
        k < self.slices && i < self.n && j < self.n && self.supp[(k * self.n + j) * self.n + i]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A grid from rows of text, the top row first: `#` occupied, `.` free.
    fn grid(rows: &[&str]) -> (Vec<bool>, usize, usize) {
        let ny = rows.len();
        let nx = rows[0].len();
        let mut occ = vec![false; nx * ny];
        for (r, row) in rows.iter().enumerate() {
            let j = ny - 1 - r;
            for (i, ch) in row.chars().enumerate() {
                occ[j * nx + i] = ch == '#';
            }
        }
        (occ, nx, ny)
    }

    type Cells = Vec<(usize, usize)>;

    /// `O_fit` and `O_supp` of a text grid, as lists of cells.
    fn run(rows: &[&str], robot: RobotCells) -> (Cells, Cells) {
        let (occ, nx, ny) = grid(rows);
        let mut m = Morphology::new();
        m.build(&occ, nx, ny);
        let (mut fit, mut supp) = (vec![false; nx * ny], vec![false; nx * ny]);
        m.fit_and_support(&robot, &mut fit, &mut supp);
        let cells = |v: &[bool]| (0..nx * ny).filter(|&k| v[k]).map(|k| (k % nx, k / nx)).collect::<Vec<_>>();
        (cells(&fit), cells(&supp))
    }

    #[test]
    fn summed_area_counts_match_brute_force() {
        let (occ, nx, ny) = grid(&["#..#.", "..##.", "#...#", ".#..."]);
        let mut m = Morphology::new();
        m.build(&occ, nx, ny);
        for i0 in -2..7isize {
            for i1 in i0..7 {
                for j0 in -2..6isize {
                    for j1 in j0..6 {
                        let mut want = 0;
                        for j in j0..=j1 {
                            for i in i0..=i1 {
                                let inside = i >= 0 && j >= 0 && i < nx as isize && j < ny as isize;
                                want += (!inside || occ[j as usize * nx + i as usize]) as usize;
                            }
                        }
                        assert_eq!(m.occupied(i0, i1, j0, j1), want, "[{i0}, {i1}] x [{j0}, {j1}]");
                    }
                }
            }
        }
    }

    #[test]
    fn erosion_by_the_body_and_clearance() {
        // A 3-wide, 2-row-high body (w = 1, a = 1) in a 7 x 5 room with
        // walls all round (the frame of '#'). Free cells: columns 1-5, rows
        // 1-3. The body at (i, j) takes columns i-1..i+1, rows j..j+1: it
        // fits for i in 2..4, j in 1..2.
        let room = ["#######", "#.....#", "#.....#", "#.....#", "#######"];
        let body = RobotCells { half_width: 1, height: 1, clearance: 0, tolerance: 0, climb: 1 };
        let (fit, supp) = run(&room, body);
        let want: Vec<(usize, usize)> = (1..=2).flat_map(|j| (2..=4).map(move |i| (i, j))).collect();
        assert_eq!(fit, want);
        // Support: the base row (j = 1) stands on the floor (row 0).
        assert_eq!(supp, vec![(2, 1), (3, 1), (4, 1)]);
        // One cell of clearance to the sides and above, not at the ground:
        // columns i-2..i+2 for rows j+1..j+2: only i = 3, and j + 2 <= 3.
        let (fit, supp) = run(&room, RobotCells { clearance: 1, ..body });
        assert_eq!(fit, vec![(3, 1)]);
        assert_eq!(supp, vec![(3, 1)]);
    }

    #[test]
    fn support_needs_contact_and_flat_ground_within_the_tolerance() {
        // A 5-wide body (w = 2), two rows high (a = 1). Rows from the
        // bottom: row 0 solid; row 1 the low floor, with a one-column pit at
        // column 2; row 2 a step up from column 5 on.
        let floor = ["...........", "...........", "...........", ".....######", "##.########", "###########"];
        let robot = RobotCells { half_width: 2, height: 1, clearance: 0, tolerance: 0, climb: 1 };
        let (_, supp) = run(&floor, robot);
        // t = 0: the row right below the base must be full. Low floor (base
        // row 2, free over columns i-2..i+2 inside the grid only for i = 2):
        // row 1 over columns 0-4 holds the pit. On the step (base row 3):
        // row 2 full over i-2..i+2 for i >= 7, and i <= 8 to stay inside.
        assert_eq!(supp, vec![(7, 3), (8, 3)]);
        // t = 1: the row two below the base must be full and the row below
        // touched. Low floor: i = 2 (row 0 full, row 1 touched). On the
        // step: row 1 full over i-2..i+2 needs i >= 5 (past the pit), row 2
        // touched needs i >= 3: i = 5..8, the first three hanging over the
        // low floor by one row.
        let (_, supp) = run(&floor, RobotCells { tolerance: 1, ..robot });
        assert_eq!(supp, vec![(2, 2), (5, 3), (6, 3), (7, 3), (8, 3)]);
    }

    #[test]
    fn a_robot_finds_support_at_the_bottom_of_a_round_pipe() {
        // The default robot (0.20 x 0.12 m, 2 cm clearance, 4 cm tolerance)
        // in a 1 cm grid of the free disc of a 0.40 m pipe less the 2 cm
        // wall margin (radius 0.18 m). By hand: the base's corners (x +-
        // 0.10, y) lie in the disc for y >= -sqrt(0.18^2 - (|x| + 0.1)^2):
        // y = -0.14 for |x| <= 0.01 (corner at 0.1780 m; 0.1844 m for x =
        // 0.02), never y = -0.15 (0.1803 m at x = 0). At y = -0.14 the
        // contact row -0.15 holds wall under the corners, the flat occupied
        // row -0.19 is wall across the base (0.19 > 0.18), and the
        // clearance envelope (|x| + 0.12, -0.12 .. 0.00) lies inside (0.1769
        // m at x = 0.01). One row up (y = -0.13) the contact row -0.14 is
        // free under the whole base: no support.
        let res = 0.01;
        let n = 61;
        let c = 30isize;
        let occ: Vec<bool> = (0..n * n)
            .map(|k| {
                let (x, y) = (((k % n) as isize - c) as f64 * res, ((k / n) as isize - c) as f64 * res);
                (x * x + y * y).sqrt() > 0.18
            })
            .collect();
        let mut m = Morphology::new();
        m.build(&occ, n, n);
        let (mut fit, mut supp) = (vec![false; n * n], vec![false; n * n]);
        m.fit_and_support(&RobotCells::new(&RobotConfig::default(), res), &mut fit, &mut supp);
        let cells: Vec<(isize, isize)> = (0..n * n).filter(|&k| supp[k]).map(|k| ((k % n) as isize - c, (k / n) as isize - c)).collect();
        assert_eq!(cells, vec![(-1, -14), (0, -14), (1, -14)]);
        // The robot fits higher up too (anywhere its envelope is in the
        // disc), just not on the ground.
        assert!(fit.iter().filter(|&&f| f).count() > 50);
    }
}
