//! Range-image filters of the grasping paper section II.C.
//!
//! * [`median_of_least_span`] (stage 1): a value-and-criterion filter with
//!   value V = median, criterion C = span (max - min) and selection S =
//!   minimum, all on the same 3 x 3 structuring element. Each pixel `p`
//!   takes the median of the window, among the nine windows centred on the
//!   pixels of its own neighbourhood `N_p`, whose span is least: it averages
//!   over the most homogeneous neighbourhood and so sharpens jump edges that
//!   the camera smoothed (the grasping paper Fig. 2, left). Where several windows tie
//!   the one whose median differs least from the raw value wins (the second
//!   of the seed's two ways to choose).
//! * [`JumpEdgeFilter`] (stage 2), the scalable span filter: a pixel is a
//!   jump edge when a neighbour's point lies inside the line-up cone of its
//!   line of sight, apex at its own point, half-angle `phi`. The neighbour
//!   `q`'s line of sight meets that cone at ranges `d_q r(p)` and
//!   `D_q r(p)`; with `alpha` the angle between the two lines of sight
//!   (triangle focal point - p - q, law of sines):
//!
//!   ```text
//!   d_q = sin(phi) / sin(phi + alpha)
//!   D_q = sin(phi) / sin(phi - alpha)   (infinite when alpha >= phi)
//!   ```
//!
//!   By the intercept theorem both scale with `r(p)`, so lookup tables for
//!   `r(p) = 1` suffice: `d_p = min_q d_q`, `D_p = max_q D_q` over the
//!   8-neighbourhood. `p` is a jump edge if any neighbour has
//!   `r(q) < r(p) d_p` or `r(q) > r(p) D_p`.
//!
//! Invalid ranges (not finite or not positive) take no part: a window that
//! holds one is not selectable, and an invalid neighbour flags nothing.

use glam::DVec3;

/// Is `r` a usable range?
#[inline]
pub fn valid_range(r: f32) -> bool {
    r.is_finite() && r > 0.0
}

/// Median of nine values by a sorting network (no allocation).
#[inline]
fn median9(mut v: [f32; 9]) -> f32 {
    // Paeth's 19-exchange median-of-9 network.
    macro_rules! s {
        ($a:expr, $b:expr) => {
            if v[$a] > v[$b] {
                v.swap($a, $b);
            }
        };
    }
    s!(1, 2);
    s!(4, 5);
    s!(7, 8);
    s!(0, 1);
    s!(3, 4);
    s!(6, 7);
    s!(1, 2);
    s!(4, 5);
    s!(7, 8);
    s!(0, 3);
    s!(5, 8);
    s!(4, 7);
    s!(3, 6);
    s!(1, 4);
    s!(2, 5);
    s!(4, 7);
    s!(4, 2);
    s!(6, 4);
    s!(4, 2);
    v[4]
}

/// The 3 x 3 median-of-least-span filter of the grasping paper section II.C, stage 1.
/// `out` receives the filtered image (same size as `range`); `span` and
/// `median` are scratch buffers of the same size (reused across frames).
/// Windows that leave the image or hold an invalid range are never
/// selected; a pixel with no selectable window, or an invalid one, keeps
/// its raw value.
pub fn median_of_least_span(range: &[f32], width: usize, height: usize, out: &mut Vec<f32>, span: &mut Vec<f32>, median: &mut Vec<f32>) {
    let n = width * height;
    debug_assert_eq!(range.len(), n);
    span.clear();
    span.resize(n, f32::INFINITY);
    median.clear();
    median.resize(n, f32::NAN);
    // Criterion and value of every full, valid window.
    for row in 1..height.saturating_sub(1) {
        for col in 1..width - 1 {
            let mut v = [0.0f32; 9];
            let mut ok = true;
            let mut k = 0;
            for dr in 0..3 {
                let base = (row + dr - 1) * width + col - 1;
                for dc in 0..3 {
                    let x = range[base + dc];
                    ok &= valid_range(x);
                    v[k] = x;
                    k += 1;
                }
            }
            if !ok {
                continue;
            }
            let (mut lo, mut hi) = (v[0], v[0]);
            for &x in &v[1..] {
                lo = lo.min(x);
                hi = hi.max(x);
            }
            let i = row * width + col;
            span[i] = hi - lo;
            median[i] = median9(v);
        }
    }
    out.clear();
    out.extend_from_slice(range);
    for row in 0..height {
        for col in 0..width {
            let i = row * width + col;
            let raw = range[i];
            if !valid_range(raw) {
                continue;
            }
            let mut best_span = f32::INFINITY;
            let mut best_val = raw;
            for r in row.saturating_sub(1)..=(row + 1).min(height - 1) {
                for c in col.saturating_sub(1)..=(col + 1).min(width - 1) {
                    let j = r * width + c;
                    let s = span[j];
                    if !s.is_finite() {
                        continue;
                    }
                    let m = median[j];
                    if s < best_span || (s == best_span && (m - raw).abs() < (best_val - raw).abs()) {
                        best_span = s;
                        best_val = m;
                    }
                }
            }
            out[i] = best_val;
        }
    }
}

/// The 8 neighbour offsets (row, column).
pub const NEIGHBOURS: [(isize, isize); 8] = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)];

/// The scalable span (jump-edge) filter of the grasping paper section II.C, stage 2,
/// with its per-pixel lookup tables for `r(p) = 1`.
#[derive(Debug, Clone)]
pub struct JumpEdgeFilter {
    width: usize,
    height: usize,
    /// `d_p`: a neighbour closer than `r(p) d_p` lines up with p's ray.
    near: Vec<f32>,
    /// `D_p`: a neighbour farther than `r(p) D_p` does (infinite: never).
    far: Vec<f32>,
}

impl JumpEdgeFilter {
    /// Builds the tables from the unit pixel rays (row-major) and the
    /// line-up half-angle `phi` (radians).
    pub fn new(rays: &[DVec3], width: usize, height: usize, phi: f64) -> Self {
        let n = width * height;
        let mut near = vec![1.0f32; n];
        let mut far = vec![1.0f32; n];
        for row in 0..height {
            for col in 0..width {
                let i = row * width + col;
                let (mut dmin, mut dmax) = (f64::INFINITY, 0.0f64);
                for (dr, dc) in NEIGHBOURS {
                    let (r, c) = (row as isize + dr, col as isize + dc);
                    if r < 0 || c < 0 || r >= height as isize || c >= width as isize {
                        continue;
                    }
                    let j = r as usize * width + c as usize;
                    let alpha = rays[i].angle_between(rays[j]);
                    let d = phi.sin() / (phi + alpha).sin();
                    let dd = if alpha < phi { phi.sin() / (phi - alpha).sin() } else { f64::INFINITY };
                    dmin = dmin.min(d);
                    dmax = dmax.max(dd);
                }
                near[i] = dmin as f32;
                far[i] = dmax as f32;
            }
        }
        JumpEdgeFilter { width, height, near, far }
    }

    /// `(d_p, D_p)` of pixel `i`, for `r(p) = 1`.
    pub fn thresholds(&self, i: usize) -> (f32, f32) {
        (self.near[i], self.far[i])
    }

    /// Flags jump edges of `range` into `out` (true = jump edge). Invalid
    /// pixels are not flagged (they are invalid anyway).
    pub fn apply(&self, range: &[f32], out: &mut Vec<bool>) {
        self.apply_above_noise(range, 0.0, out);
    }

    /// As [`Self::apply`], but a neighbour flags `p` only where its range
    /// also differs from `r(p)` by more than `floor_m`. Close to the camera
    /// the line-up cone's band `r(p) (1 - d_p)` shrinks below the range
    /// noise (at 0.1 m and 5 degrees with 0.2-degree pixels: 3.7 mm), and
    /// noise alone would flag a smooth surface; a floor of a few noise
    /// sigmas keeps only steps that noise cannot make. `floor_m = 0` is
    /// the paper's filter.
    pub fn apply_above_noise(&self, range: &[f32], floor_m: f32, out: &mut Vec<bool>) {
        let (w, h) = (self.width, self.height);
        out.clear();
        out.resize(w * h, false);
        for row in 0..h {
            for col in 0..w {
                let i = row * w + col;
                let rp = range[i];
                if !valid_range(rp) {
                    continue;
                }
                let lo = rp * self.near[i];
                let hi = rp * self.far[i];
                let mut flag = false;
                for (dr, dc) in NEIGHBOURS {
                    let (r, c) = (row as isize + dr, col as isize + dc);
                    if r < 0 || c < 0 || r >= h as isize || c >= w as isize {
                        continue;
                    }
                    let rq = range[r as usize * w + c as usize];
                    if valid_range(rq) && (rq < lo || rq > hi) && (rq - rp).abs() > floor_m {
                        flag = true;
                        break;
                    }
                }
                out[i] = flag;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::CameraModel;

    fn mols(range: &[f32], w: usize, h: usize) -> Vec<f32> {
        let (mut o, mut s, mut m) = (Vec::new(), Vec::new(), Vec::new());
        median_of_least_span(range, w, h, &mut o, &mut s, &mut m);
        o
    }

    #[test]
    fn median9_is_the_median() {
        let v = [9.0, 1.0, 8.0, 2.0, 7.0, 3.0, 6.0, 4.0, 5.0];
        assert_eq!(median9(v), 5.0);
        assert_eq!(median9([1.0, 1.0, 1.0, 1.0, 9.0, 9.0, 9.0, 9.0, 2.0]), 2.0);
    }

    #[test]
    fn least_span_sharpens_a_smoothed_step() {
        // Columns: 1 m plateau, a two-column smeared ramp, 2 m plateau (the
        // signal of the grasping paper Fig. 2). Every row is the same, so each column
        // is a 1-D case. Hand-computed: the ramp pixel 1.33 (col 4) has
        // windows centred on cols 3, 4, 5; col 3's window (1, 1, 1.33) has
        // span 0.33, the smallest, median 1 -> it snaps to 1. Col 5 (1.67)
        // snaps to 2 the same way.
        let (w, h) = (10, 5);
        let prof = [1.0, 1.0, 1.0, 1.0, 1.333, 1.667, 2.0, 2.0, 2.0, 2.0];
        let img: Vec<f32> = (0..w * h).map(|i| prof[i % w]).collect();
        let out = mols(&img, w, h);
        for row in 0..h {
            for col in 0..w {
                let want = if col <= 4 { 1.0 } else { 2.0 };
                assert!((out[row * w + col] - want).abs() < 1e-6, "({col},{row}) = {}", out[row * w + col]);
            }
        }
    }

    #[test]
    fn least_span_removes_a_spike_and_keeps_a_ramp() {
        let (w, h) = (9, 9);
        // Linear ramp: every window's median equals its centre, spans are
        // equal, and the tie-break picks the window whose median is the raw
        // value: the ramp is unchanged.
        // Steps of 1/64 are exact in f32, so the spans tie exactly. At the
        // border only windows inside the image count, so there a pixel
        // takes its inner neighbour's value: check the interior.
        let ramp: Vec<f32> = (0..w * h).map(|i| 1.0 + (i % w) as f32 / 64.0).collect();
        let out = mols(&ramp, w, h);
        for row in 1..h - 1 {
            for col in 1..w - 1 {
                let i = row * w + col;
                assert_eq!(out[i], ramp[i], "({col},{row})");
            }
        }
        assert_eq!(out[0], ramp[1]);
        // A single outlier on a plane: every window containing it has a
        // large span; windows without it exist for every pixel but the
        // spike itself is surrounded, and its own least-span windows' median
        // is the plane value.
        let mut spike = vec![2.0f32; w * h];
        spike[4 * w + 4] = 3.0;
        let out = mols(&spike, w, h);
        assert!(out.iter().all(|&v| (v - 2.0).abs() < 1e-6));
    }

    #[test]
    fn least_span_leaves_invalid_pixels_alone() {
        let (w, h) = (6, 6);
        let mut img = vec![1.5f32; w * h];
        img[14] = 0.0;
        img[15] = f32::NAN;
        let out = mols(&img, w, h);
        assert_eq!(out[14], 0.0);
        assert!(out[15].is_nan());
        assert!(out.iter().enumerate().filter(|(i, _)| *i != 14 && *i != 15).all(|(_, &v)| v == 1.5));
    }

    #[test]
    fn thresholds_follow_the_law_of_sines() {
        let cam = CameraModel::centred(40, 30, 8e-3, 40e-6);
        let rays = cam.pixel_rays();
        let phi = 5f64.to_radians();
        let f = JumpEdgeFilter::new(&rays, 40, 30, phi);
        // The tables use the largest neighbour angle (a diagonal one).
        let i = 15 * 40 + 20;
        let alpha = [-41, -40, -39, -1, 1, 39, 40, 41]
            .iter()
            .map(|&o: &isize| rays[i].angle_between(rays[(i as isize + o) as usize]))
            .fold(0.0, f64::max);
        let diag = [-41isize, -39, 39, 41]
            .into_iter()
            .max_by(|&a, &b| {
                let fa = rays[i].angle_between(rays[(i as isize + a) as usize]);
                let fb = rays[i].angle_between(rays[(i as isize + b) as usize]);
                fa.total_cmp(&fb)
            })
            .unwrap();
        let j = (i as isize + diag) as usize;
        assert!((rays[i].angle_between(rays[j]) - alpha).abs() < 1e-15);
        let (d, dd) = f.thresholds(i);
        assert!((d as f64 - phi.sin() / (phi + alpha).sin()).abs() < 1e-6);
        assert!((dd as f64 - phi.sin() / (phi - alpha).sin()).abs() < 1e-6);
        // Independent check of the geometry: place the neighbour's point at
        // range D along its ray; the angle at p between p's line of sight
        // (extended away from the camera) and p->q is phi.
        let p = rays[i];
        let q = rays[j] * dd as f64;
        let ang = (q - p).angle_between(p);
        assert!((ang - phi).abs() < 1e-5, "{} vs {phi}", ang);
        let q = rays[j] * d as f64;
        let ang = (q - p).angle_between(-p);
        assert!((ang - phi).abs() < 1e-5, "{} vs {phi}", ang);
    }

    #[test]
    fn flags_flying_pixels_not_tilted_planes() {
        let (w, h) = (40, 30);
        let cam = CameraModel::centred(w, h, 8e-3, 40e-6);
        let rays = cam.pixel_rays();
        let f = JumpEdgeFilter::new(&rays, w, h, 5f64.to_radians());
        let mut flags = Vec::new();
        // A fronto-parallel wall at z = 2 m with a box face at z = 1 m over
        // columns < 20 and one column of flying pixels (z = 1.5 m) between.
        let range: Vec<f32> = (0..w * h)
            .map(|i| {
                let col = i % w;
                let z = if col < 20 {
                    1.0
                } else if col == 20 {
                    1.5
                } else {
                    2.0
                };
                (z / rays[i].z) as f32
            })
            .collect();
        f.apply(&range, &mut flags);
        for (i, &flag) in flags.iter().enumerate() {
            let col = i % w;
            // Columns 19..=21 touch the jumps; nothing else may be flagged.
            assert_eq!(flag, (19..=21).contains(&col), "col {col}");
        }
        // A plane tilted 60 degrees from fronto-parallel is seen 30 degrees
        // from grazing, far outside the 5-degree line-up cone: no flags.
        let n = DVec3::new(60f64.to_radians().sin(), 0.0, 60f64.to_radians().cos());
        let range: Vec<f32> = rays.iter().map(|r| (1.5 * n.z / r.dot(n)) as f32).collect();
        f.apply(&range, &mut flags);
        assert!(flags.iter().all(|&b| !b));
    }
    #[test]
    fn the_noise_floor_spares_noisy_close_surfaces_but_not_real_steps() {
        // A wall at 0.1 m with +-5 mm of alternating noise: 10 % steps,
        // more than the 5-degree cone's band with these 0.3-degree pixels
        // (7.5 % on the diagonal), so the paper's filter flags it; a 15 mm
        // floor does not, and still flags a 100 mm step.
        let (w, h) = (40, 30);
        let cam = CameraModel::centred(w, h, 8e-3, 40e-6);
        let rays = cam.pixel_rays();
        let f = JumpEdgeFilter::new(&rays, w, h, 5f64.to_radians());
        let range: Vec<f32> = (0..w * h)
            .map(|i| {
                let (row, col) = (i / w, i % w);
                let noise = if (row + col) % 2 == 0 { 0.005 } else { -0.005 };
                let z = if col < 20 { 0.1 + noise } else { 0.2 + noise };
                (z / rays[i].z) as f32
            })
            .collect();
        let mut flags = Vec::new();
        f.apply(&range, &mut flags);
        assert!(flags.iter().filter(|&&b| b).count() > w * h / 3);
        f.apply_above_noise(&range, 0.015, &mut flags);
        for (i, &flag) in flags.iter().enumerate() {
            let col = i % w;
            assert_eq!(flag, (19..=20).contains(&col), "col {col}");
        }
    }
}
