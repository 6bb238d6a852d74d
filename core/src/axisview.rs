//! The along-axis view `h_o(x, y)` of the pipe-navigation paper section 3.4:
//! the frame's measured points seen along the pipe axis, each cell of a
//! square grid across the pipe holding the distance along the axis to the
//! nearest thing in it.
//!
//! For every valid pixel (finite range, amplitude over the 500-count gate of
//! section 3.4; [`crate::nav`] decides) the measured point is taken into
//! the pipe frame of the fitted model: `h` along the axis, the radial
//! vector split into its components towards the pipe frame's left and up
//! (the basis of [`crate::pipe::theta_of`], so `theta` 0 is left and pi/2
//! up). The paper maps the cone back onto a cylinder, `r' = rho(0) r /
//! rho(h)` ([`PipeModel::radius_at`]; the cylinder's steepness 0 leaves `r`
//! as it is), and converts `(r', theta)` to `x = -r' cos theta` (to the
//! right) and `y = r' sin theta` (up). Where the pipe's nominal radius `R`
//! is known (`pipe.nominal_diameter_m / 2`), the view maps onto that
//! cylinder instead, `r' = R r / rho(h)`: a camera's range errors scale
//! the fitted pipe (on sr3000 frames of the 0.20 m pipe `rho(0)` comes out
//! 0.22-0.23 m), and the occupancy grid must put the wall, and an
//! obstacle's top, where they are, not 2-3 cm farther out. The distances
//! along the axis stay the camera's. A cell keeps the smallest `h` that
//! falls in it; cells nothing falls in are infinite, as are the pixels the
//! amplitude gate drops (they fall nowhere). A 3 x 3 median then removes
//! single-cell noise (section 3.4: "reduces the risk of false detection of
//! impassable pipelines").
//!
//! Cells are `resolution_m` square (1 cm, the paper's voxel), centred on
//! multiples of the resolution: cell `(i, j)` has its centre at
//! `x = (i - c) res`, `y = (j - c) res` with `c = (n - 1) / 2`, row `j = 0`
//! at the bottom, `n = 2 round(half_extent / res) + 1` cells a side.
//!
//! ## Pixel footprints (not in the paper)
//!
//! A pixel covers `alpha t` across at range `t` (`alpha` its angular
//! pitch, 5 mrad for the SR3000's 40 um pixels behind 8 mm): 1 cm at 2 m,
//! 2 cm at 4 m. Beyond 2 m the pixels of a surface facing the camera no
//! longer reach every 1 cm cell, and the median, seeing more empty cells
//! than full ones in a neighbourhood, erases what lies there. With
//! `footprints` (default) a point fills every cell whose centre lies within
//! its pixel's footprint, a square of side `alpha t` (scaled by
//! `rho(0) / rho(h)` like `r`) around it, or the one cell it falls in when
//! no centre does; neighbouring pixels' footprints tile the surface, so a
//! face is filled without being grown by more than half a footprint. A
//! wall point, at `r' = rho(0)`, then spreads up to `sqrt 2` half a
//! footprint (1.1 cm at 3 m) inside the ring.
//!
//! ## Settings (`[axis_view]`)
//!
//! | field | default | valid | unit | source |
//! |---|---|---|---|---|
//! | `resolution_m` | 0.01 | [0.002, 0.1] | m | pipe-navigation paper section 3.4 (1 x 1 x 10 cm voxels) |
//! | `half_extent_m` | 0.30 | [0.05, 2] | m | assumed: a 0.40 m pipe (rho(0) = 0.20 m) and 10 cm to spare |
//! | `max_h_m` | 3.0 | (0, 100] | m | assumed: beyond the 500-count gate's reach on the wall (2.7 m, [`crate::config`]) |
//! | `median` | true | bool | | pipe-navigation paper section 3.4 |
//! | `footprints` | true | bool | | this crate (see above) |
//! | `min_wall_coverage` | 0.5 | [0, 1] | fraction | this crate (see [`AxisView::wall_coverage`]) |
//! | `wall_sectors` | 36 | [4, 3600] | sectors | this crate |

use crate::fit::PipeModel;
use crate::pipe::PipeAxis;
use crate::tomldoc::Limit;
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// Settings of the along-axis view (module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AxisViewConfig {
    /// Cell size across the pipe (m). Default 0.01: the paper's 1 x 1 cm
    /// voxel cross-section (pipe-navigation paper section 3.4).
    pub resolution_m: f64,
    /// Half the side of the view (m). Default 0.30: covers a fitted 0.40 m
    /// pipe (radius 0.20 m) with 10 cm to spare for a larger fit (assumed).
    pub half_extent_m: f64,
    /// Points farther along the axis than this are left out (m). Default
    /// 3.0: just beyond where the 500-count gate drops the wall of a 0.40 m
    /// pipe (2.7 m on the simulator's ideal profile, [`crate::config`]
    /// module docs); assumed.
    pub max_h_m: f64,
    /// Apply the 3 x 3 median (pipe-navigation paper section 3.4). Default
    /// true.
    pub median: bool,
    /// Fill each pixel's footprint instead of the one cell its point falls
    /// in (module docs). Default true; this crate: beyond 2 m the pixels no
    /// longer reach every 1 cm cell.
    pub footprints: bool,
    /// A frame whose wall coverage ([`AxisView::wall_coverage`]) is below
    /// this has no usable along-axis view: its status is `no_view` and it
    /// reports no obstacles. Default 0.5 (this crate): the view is built
    /// relative to the pipe, so at least half of the pipe's circumference
    /// must be seen for the model's circle to be where the wall is; an
    /// open pipe shows all of it.
    pub min_wall_coverage: f64,
    /// Angular sectors the wall ring is divided into for the coverage.
    /// Default 36 (10 degrees each; this crate).
    pub wall_sectors: usize,
}

impl Default for AxisViewConfig {
    fn default() -> Self {
        AxisViewConfig {
            resolution_m: 0.01,
            half_extent_m: 0.30,
            max_h_m: 3.0,
            median: true,
            footprints: true,
            min_wall_coverage: 0.5,
            wall_sectors: 36,
        }
    }
}

impl AxisViewConfig {
    /// Every numeric field with its valid range (section `axis_view`).
    pub fn numeric_fields(&self) -> Vec<(Limit, f64)> {
        vec![
            (Limit::new("axis_view.resolution_m", 0.002, 0.1, "m"), self.resolution_m),
            (Limit::new("axis_view.half_extent_m", 0.05, 2.0, "m"), self.half_extent_m),
            (Limit::above("axis_view.max_h_m", 0.0, 100.0, "m"), self.max_h_m),
            (Limit::new("axis_view.min_wall_coverage", 0.0, 1.0, "(a fraction)"), self.min_wall_coverage),
            (Limit::new("axis_view.wall_sectors", 4.0, 3600.0, "sectors"), self.wall_sectors as f64),
        ]
    }

    /// Cells per side: `2 round(half_extent / resolution) + 1`.
    pub fn cells(&self) -> usize {
        2 * (self.half_extent_m / self.resolution_m).round().max(1.0) as usize + 1
    }
}

/// The pipe frame's basis in camera coordinates: origin where the axis
/// crosses the focal plane, the axis direction, and the left and up
/// directions of [`crate::pipe::theta_of`] (theta 0 left, pi/2 up).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PipeBasis {
    pub origin: DVec3,
    pub axis: DVec3,
    pub left: DVec3,
    pub up: DVec3,
}

impl PipeBasis {
    pub fn of(axis: &PipeAxis) -> Self {
        let u = axis.direction();
        // The camera's left (-x) made perpendicular to u, and up = u x left
        // (-y for u = +z), as `theta_of` means them. (`theta_of` subtracts
        // `u u_x` where the projection adds it: its up is the same, its
        // left not perpendicular to u for an axis with u_x != 0, which
        // scales the left component of its theta by about 1 - 2 u_x^2.)
        let left = (DVec3::NEG_X + u * u.x).normalize_or_zero();
        let up = u.cross(left).normalize_or_zero();
        PipeBasis { origin: axis.origin(), axis: u, left, up }
    }

    /// `(x, y, h)` of a camera-frame point: `x` to the right, `y` up, from
    /// the axis (not scaled to `rho(0)`), `h` along it.
    pub fn section(&self, p: DVec3) -> (f64, f64, f64) {
        let q = p - self.origin;
        let h = q.dot(self.axis);
        let radial = q - self.axis * h;
        (-radial.dot(self.left), radial.dot(self.up), h)
    }

    /// The camera-frame point at pipe-frame `(x, y, h)`.
    pub fn to_camera(&self, x: f64, y: f64, h: f64) -> DVec3 {
        self.origin + self.axis * h - self.left * x + self.up * y
    }
}

/// Angular pitch of each pixel (rad): the mean angle between its ray and
/// those of its right and lower neighbours (the left and upper ones on the
/// last column and row).
pub fn ray_pitch(rays: &[DVec3], width: usize, height: usize) -> Vec<f32> {
    let mut out = vec![0f32; rays.len()];
    if width < 2 || height < 2 || rays.len() != width * height {
        return out;
    }
    let angle = |a: DVec3, b: DVec3| a.dot(b).clamp(-1.0, 1.0).acos();
    for row in 0..height {
        for col in 0..width {
            let i = row * width + col;
            let h = if col + 1 < width { angle(rays[i], rays[i + 1]) } else { angle(rays[i], rays[i - 1]) };
            let v = if row + 1 < height { angle(rays[i], rays[i + width]) } else { angle(rays[i], rays[i - width]) };
            out[i] = (0.5 * (h + v)) as f32;
        }
    }
    out
}

/// The along-axis view of one frame, with its buffers.
#[derive(Debug, Clone)]
pub struct AxisView {
    /// Cells per side (odd).
    pub n: usize,
    pub resolution_m: f64,
    /// `h_o` after the median, row-major, row 0 at the bottom (m);
    /// `f32::INFINITY` where nothing is.
    pub h: Vec<f32>,
    /// `h_o` before the median.
    pub raw: Vec<f32>,
    /// Radius of the cylinder the view maps the pipe onto (m): the model's
    /// `rho(0)`, or the pipe's nominal radius where one is given (module
    /// docs). The wall lies on this ring.
    pub rho0: f64,
    /// The model and its basis; `None` before a view is built.
    pub model: Option<PipeModel>,
    pub basis: Option<PipeBasis>,
    scratch: [f32; 9],
}

impl AxisView {
    /// An empty view of `cfg`'s size.
    pub fn new(cfg: &AxisViewConfig) -> Self {
        let n = cfg.cells();
        AxisView {
            n,
            resolution_m: cfg.resolution_m,
            h: vec![f32::INFINITY; n * n],
            raw: vec![f32::INFINITY; n * n],
            rho0: 0.0,
            model: None,
            basis: None,
            scratch: [0.0; 9],
        }
    }

    /// Index of the centre cell along either side.
    pub fn centre(&self) -> usize {
        (self.n - 1) / 2
    }

    /// `(x, y)` of cell `(i, j)`'s centre (m).
    pub fn cell_centre(&self, i: usize, j: usize) -> (f64, f64) {
        let c = self.centre() as f64;
        ((i as f64 - c) * self.resolution_m, (j as f64 - c) * self.resolution_m)
    }

    /// The cell `(x, y)` falls in, if inside the view.
    pub fn cell_of(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        let c = self.centre() as f64;
        let (i, j) = ((x / self.resolution_m).round() + c, (y / self.resolution_m).round() + c);
        (i >= 0.0 && j >= 0.0 && i < self.n as f64 && j < self.n as f64).then_some((i as usize, j as usize))
    }

    /// Distance of cell `(i, j)`'s centre from the axis (m).
    pub fn cell_radius(&self, i: usize, j: usize) -> f64 {
        let (x, y) = self.cell_centre(i, j);
        (x * x + y * y).sqrt()
    }

    /// Builds the view from the frame's pixels: camera-frame points
    /// `rays[i] * range[i]` of the pixels with `valid[i]`, `pitch` from
    /// [`ray_pitch`], against `model`, mapped onto the cylinder of radius
    /// `nominal_radius_m` where given (positive), else the model's
    /// `rho(0)`.
    #[allow(clippy::too_many_arguments)]
    pub fn build(
        &mut self,
        cfg: &AxisViewConfig,
        rays: &[DVec3],
        range: &[f32],
        valid: &[bool],
        pitch: &[f32],
        model: &PipeModel,
        nominal_radius_m: Option<f64>,
    ) {
        let basis = PipeBasis::of(&model.axis);
        let rho0 = nominal_radius_m.filter(|&r| r > 0.0).unwrap_or_else(|| model.radius_at(0.0));
        self.rho0 = rho0;
        self.model = Some(*model);
        self.basis = Some(basis);
        self.raw.iter_mut().for_each(|v| *v = f32::INFINITY);
        let n = self.n as isize;
        let c = self.centre() as f64;
        let inv = 1.0 / self.resolution_m;
        let max_h = cfg.max_h_m;
        let count = rays.len().min(range.len()).min(valid.len()).min(pitch.len());
        for k in 0..count {
            if !valid[k] {
                continue;
            }
            let t = range[k] as f64;
            let (x, y, h) = basis.section(rays[k] * t);
            if !(0.0..=max_h).contains(&h) {
                continue;
            }
            let rho = model.radius_at(h);
            if rho <= 1e-9 {
                continue;
            }
            // r' = rho(0) r / rho(h): the cone mapped onto the cylinder (of
            // the nominal radius where given).
            let s = rho0 / rho;
            let (x, y) = (x * s, y * s);
            let hf = h as f32;
            let half = if cfg.footprints { 0.5 * pitch[k] as f64 * t * s } else { 0.0 };
            // Cells whose centre lies within the footprint; the one the
            // point falls in when none does.
            let (mut i0, mut i1) = (((x - half) * inv).ceil() + c, ((x + half) * inv).floor() + c);
            let (mut j0, mut j1) = (((y - half) * inv).ceil() + c, ((y + half) * inv).floor() + c);
            if i0 > i1 {
                i0 = (x * inv).round() + c;
                i1 = i0;
            }
            if j0 > j1 {
                j0 = (y * inv).round() + c;
                j1 = j0;
            }
            let (i0, i1) = ((i0 as isize).max(0), (i1 as isize).min(n - 1));
            let (j0, j1) = ((j0 as isize).max(0), (j1 as isize).min(n - 1));
            for j in j0..=j1 {
                let row = j as usize * self.n;
                for i in i0..=i1 {
                    let cell = &mut self.raw[row + i as usize];
                    if hf < *cell {
                        *cell = hf;
                    }
                }
            }
        }
        if cfg.median {
            self.median();
        } else {
            self.h.copy_from_slice(&self.raw);
        }
    }

    /// Marks the view as not built (no model).
    pub fn clear(&mut self) {
        self.raw.iter_mut().for_each(|v| *v = f32::INFINITY);
        self.h.iter_mut().for_each(|v| *v = f32::INFINITY);
        self.model = None;
        self.basis = None;
        self.rho0 = 0.0;
    }

    /// 3 x 3 median of `raw` into `h`; at the border over the cells that
    /// exist (the upper median of an even count). Infinite cells take part
    /// as infinite values.
    fn median(&mut self) {
        let n = self.n;
        for j in 0..n {
            for i in 0..n {
                let mut m = 0;
                for dj in -1isize..=1 {
                    let jj = j as isize + dj;
                    if jj < 0 || jj >= n as isize {
                        continue;
                    }
                    for di in -1isize..=1 {
                        let ii = i as isize + di;
                        if ii < 0 || ii >= n as isize {
                            continue;
                        }
                        self.scratch[m] = self.raw[jj as usize * n + ii as usize];
                        m += 1;
                    }
                }
                let s = &mut self.scratch[..m];
                s.sort_unstable_by(|a, b| a.total_cmp(b));
                self.h[j * n + i] = s[m / 2];
            }
        }
    }

    /// Fraction of the wall ring seen: the ring (cells whose centre lies
    /// within `margin_m` of `rho(0)`) is cut into `sectors` equal angles, and
    /// a sector counts as seen when one of its cells holds a point before
    /// the median (which thins a ring one or two cells wide). A pipe seen
    /// end to end covers every sector; an obstacle close ahead hides the
    /// wall behind it, and once the camera's field of view reaches the wall
    /// only beyond the obstacle's face the ring is all but empty
    /// (pipe-navigation paper section 5.3: "only small fractions of the
    /// pipe is within the camera field-of-view").
    pub fn wall_coverage(&self, margin_m: f64, sectors: usize) -> f64 {
        if self.model.is_none() || sectors == 0 {
            return 0.0;
        }
        let mut seen = vec![false; sectors];
        for j in 0..self.n {
            for i in 0..self.n {
                if !self.raw[j * self.n + i].is_finite() {
                    continue;
                }
                let (x, y) = self.cell_centre(i, j);
                let r = (x * x + y * y).sqrt();
                if (r - self.rho0).abs() > margin_m {
                    continue;
                }
                let theta = y.atan2(-x).rem_euclid(TAU);
                let s = ((theta / TAU * sectors as f64) as usize).min(sectors - 1);
                seen[s] = true;
            }
        }
        seen.iter().filter(|&&s| s).count() as f64 / sectors as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::CameraModel;
    use crate::synth::SynthScene;
    use rand::{Rng, SeedableRng};

    fn camera() -> CameraModel {
        CameraModel::centred(176, 144, 8e-3, 40e-6)
    }

    /// Range of the unit ray `d` to the axis-aligned box `lo..hi` (camera
    /// frame), slab method.
    fn box_hit(d: DVec3, lo: DVec3, hi: DVec3) -> Option<f64> {
        let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
        for k in 0..3 {
            let (o, v, a, b) = (0.0, d[k], lo[k], hi[k]);
            if v.abs() < 1e-15 {
                if o < a || o > b {
                    return None;
                }
                continue;
            }
            let (mut ta, mut tb) = ((a - o) / v, (b - o) / v);
            if ta > tb {
                std::mem::swap(&mut ta, &mut tb);
            }
            t0 = t0.max(ta);
            t1 = t1.min(tb);
        }
        (t0 <= t1 && t0 > 0.0).then_some(t0)
    }

    fn build(scene: &SynthScene, boxes: &[(DVec3, DVec3)], cfg: &AxisViewConfig) -> AxisView {
        let cam = camera();
        let rays = cam.pixel_rays();
        let f = scene.render_rays(&rays, cam.width, cam.height);
        let mut range = f.channel("range").unwrap().to_vec();
        for (k, d) in rays.iter().enumerate() {
            for &(lo, hi) in boxes {
                if let Some(t) = box_hit(*d, lo, hi)
                    && (range[k] <= 0.0 || t < range[k] as f64)
                {
                    range[k] = t as f32;
                }
            }
        }
        let valid: Vec<bool> = range.iter().map(|&r| r > 0.0 && r.is_finite()).collect();
        let pitch = ray_pitch(&rays, cam.width, cam.height);
        let mut v = AxisView::new(cfg);
        v.build(cfg, &rays, &range, &valid, &pitch, &scene.pipe, None);
        v
    }

    #[test]
    fn basis_matches_pipe_coords() {
        // For random axes and points: h and r as PipeAxis::coords gives
        // them, an orthonormal basis, to_camera the inverse of section; and
        // for axes without a sideways lean (u_x = 0, where theta_of's left
        // is perpendicular to the axis) x = -r cos theta, y = r sin theta.
        let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
        for k in 0..400 {
            let x0 = rng.random_range(-0.05..0.05);
            let x1 = if k % 2 == 0 { x0 } else { rng.random_range(-0.2..0.2) };
            let a = PipeAxis { x0, y0: rng.random_range(-0.05..0.05), x1, y1: rng.random_range(-0.2..0.2), r: 0.2 };
            let p = DVec3::new(rng.random_range(-0.3..0.3), rng.random_range(-0.3..0.3), rng.random_range(0.1..3.0));
            let b = PipeBasis::of(&a);
            for (e, f) in [(b.axis, b.left), (b.axis, b.up), (b.left, b.up)] {
                assert!(e.dot(f).abs() < 1e-12 && (e.length() - 1.0).abs() < 1e-12);
            }
            let (x, y, h) = b.section(p);
            let c = a.coords(p);
            assert!((h - c.h).abs() < 1e-12);
            assert!((x.hypot(y) - c.r).abs() < 1e-12);
            if k % 2 == 0 {
                assert!((x + c.r * c.theta.cos()).abs() < 1e-12, "{x} {c:?}");
                assert!((y - c.r * c.theta.sin()).abs() < 1e-12, "{y} {c:?}");
            }
            assert!((b.to_camera(x, y, h) - p).length() < 1e-12);
        }
    }

    /// The largest distance of a filled cell's centre from its point: half
    /// a cell diagonal, or half a footprint diagonal at the farthest range
    /// (h = max_h seen along a ray at least 7.5 degrees off the axis, the
    /// wall's grazing angle at 1.5 m: range below max_h / cos 7.5 deg),
    /// times the largest `rho(0) / rho(h)` (`scale`).
    fn spread(cfg: &AxisViewConfig, scale: f64) -> f64 {
        let pitch = 40e-6 / 8e-3;
        let t_max = cfg.max_h_m / 7.5f64.to_radians().cos();
        let half_cell = 0.5 * cfg.resolution_m;
        let half_fp = if cfg.footprints { 0.5 * pitch * t_max * scale } else { 0.0 };
        std::f64::consts::SQRT_2 * half_cell.max(half_fp) + 1e-9
    }

    #[test]
    fn straight_pipe_wall_lies_on_the_ring_of_rho0() {
        for footprints in [false, true] {
            let cfg = AxisViewConfig { footprints, ..AxisViewConfig::default() };
            let v = build(&SynthScene::straight(), &[], &cfg);
            let tol = spread(&cfg, 1.0);
            let mut filled = 0;
            for j in 0..v.n {
                for i in 0..v.n {
                    if v.raw[j * v.n + i].is_finite() {
                        filled += 1;
                        let r = v.cell_radius(i, j);
                        assert!((r - 0.2).abs() <= tol, "footprints {footprints}: cell ({i}, {j}) at r = {r}");
                    }
                }
            }
            assert!(filled > 100, "{filled}");
            // The whole circumference is seen.
            assert_eq!(v.wall_coverage(0.02, 36), 1.0);
            // The median removes a ring one or two cells thick (nothing
            // but the ring is there): the view is empty inside 17 cm.
            for j in 0..v.n {
                for i in 0..v.n {
                    if v.cell_radius(i, j) < 0.17 {
                        assert!(v.h[j * v.n + i].is_infinite());
                    }
                }
            }
        }
    }

    #[test]
    fn cone_wall_maps_onto_the_ring_of_rho0() {
        // A narrowing cone (radius 0.2 - 0.02 h): r' = rho(0) r / rho(h)
        // puts its wall on the ring of 0.2 m at every h, where plain r
        // would spread it from 0.2 to 0.14 m.
        let mut s = SynthScene::straight();
        s.pipe.steepness = -0.02;
        let cfg = AxisViewConfig::default();
        let v = build(&s, &[], &cfg);
        let tol = spread(&cfg, 0.2 / (0.2 - 0.02 * cfg.max_h_m));
        for j in 0..v.n {
            for i in 0..v.n {
                if v.raw[j * v.n + i].is_finite() {
                    assert!((v.cell_radius(i, j) - 0.2).abs() <= tol);
                }
            }
        }
    }

    #[test]
    fn a_box_appears_where_it_is_at_its_near_face() {
        // The obstacle_box.toml box: 30 cm across, 10 cm high, resting on
        // the bottom of the 0.40 m pipe (bottom at -sqrt(0.2^2 - 0.15^2) =
        // -0.1323 m, top 0.1 m higher), its near face at h = 1.6 m, 10 cm
        // long. Camera frame y is down: pipe y = -camera y.
        let bottom = -(0.04f64 - 0.0225).sqrt();
        let (x0, x1, y0, y1, h0) = (-0.15, 0.15, bottom, bottom + 0.10, 1.6);
        let bx = (DVec3::new(x0, -y1, h0), DVec3::new(x1, -y0, h0 + 0.10));
        let cfg = AxisViewConfig::default();
        let v = build(&SynthScene::straight(), &[bx], &cfg);
        let res = cfg.resolution_m;
        let mut inside = 0;
        for j in 0..v.n {
            for i in 0..v.n {
                let (x, y) = v.cell_centre(i, j);
                let hv = v.h[j * v.n + i];
                let r = v.cell_radius(i, j);
                // Inside the box's cross-section, a cell away from its
                // outline (1.5 cells: the footprint at 1.6 m is under one
                // cell, the median moves an edge by at most one) and from
                // the wall holds the face's h (f32 ranges: 1e-6 relative).
                if x > x0 + 1.5 * res && x < x1 - 1.5 * res && y > y0 + 1.5 * res && y < y1 - 1.5 * res && r < 0.2 - 0.02 {
                    inside += 1;
                    assert!((hv as f64 - h0).abs() < 1e-5, "({x:.3}, {y:.3}): {hv}");
                }
                // Everything finite inside 17 cm (off the wall ring) is the
                // box, within 1.5 cells of its outline.
                if hv.is_finite() && r < 0.17 {
                    assert!(x > x0 - 1.5 * res && x < x1 + 1.5 * res && y > y0 - 1.5 * res && y < y1 + 1.5 * res, "({x}, {y}) {hv}");
                    assert!(hv as f64 >= h0 - 1e-5 && hv as f64 <= h0 + 0.10 + 1e-5);
                }
            }
        }
        // 30 x 10 cm less the margins: well over 150 cells.
        assert!(inside > 150, "{inside}");
    }

    #[test]
    fn far_faces_stay_whole_with_footprints_and_break_up_without() {
        // A wall across the pipe at h = 2.9 m: 1.5 cm pixel footprints
        // over 1 cm cells. With footprints every cell inside the
        // pipe (off the wall ring) holds the plate after the median;
        // without, most cells are empty and the median leaves holes.
        let mut s = SynthScene::straight();
        s.end_wall_h = Some(2.9);
        let count = |footprints: bool| {
            let cfg = AxisViewConfig { footprints, ..AxisViewConfig::default() };
            let v = build(&s, &[], &cfg);
            let (mut full, mut all) = (0, 0);
            for j in 0..v.n {
                for i in 0..v.n {
                    if v.cell_radius(i, j) < 0.17 {
                        all += 1;
                        full += v.h[j * v.n + i].is_finite() as usize;
                    }
                }
            }
            (full, all)
        };
        let (full, all) = count(true);
        assert_eq!(full, all);
        let (full, all) = count(false);
        assert!((full as f64) < 0.9 * all as f64, "{full} of {all}");
    }
}
