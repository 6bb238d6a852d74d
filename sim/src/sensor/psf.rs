//! PSF scattering: range smearing by light scattered inside the lens and
//! sensor (seed 000 section 2, eq. 1, and the Kavli et al. model it cites).
//!
//! Each pixel's measured signal is its own signal plus the scattered signal,
//! added as complex phasors (seed 000 eq. 1): `c_m = c_d + c_psf`. A dim
//! pixel next to a bright near object receives a scattered phasor of
//! comparable size but nearer phase, so it reads too close.
//!
//! Model (energy kept track of): a fraction `w(q)` of the light reaching
//! pixel `q` is scattered; the rest stays. The scattered light is spread by
//! lobes `l` with normalised kernels `K_l` (unit mass over the whole plane):
//!
//! ```text
//! w_l(q) = weight_l + (weight_edge_l - weight_l) * rho(q)^2
//! M(p)   = (1 - sum_l w_l(p)) X(p) + sum_q sum_l w_l(q) K_l(p - q) X(q)
//! ```
//!
//! for `X` each of the phasor's real and imaginary parts and the DC light.
//! `rho` is the distance from the principal point, 1 at the farthest
//! corner, so the kernel `h(p, q) = sum_l w_l(q) K_l(p - q)` varies with
//! image position (Kavli: "h(r, c) varies strongly with image position,
//! and has response in most of the image"). Two lobes: `core`, a Gaussian
//! of standard deviation `width_px`, and `tail`, a long-tailed lobe
//! `(1 + r^2 / s^2)^(-3/2) / (2 pi s^2)` with `s = width_px` (its mass
//! beyond radius `R` falls only as `s / R`). A lobe whose edge weight is
//! larger than its centre weight, beside one where it is smaller, moves
//! the mix of widths with position as well.
//!
//! Bookkeeping: light scattered beyond the sensor is lost;
//! `sum_p M(p) + lost = sum_q X(q)` exactly, with
//! `lost = sum_q X(q) sum_l w_l(q) (1 - sum_{p in image} K_l(p - q))`
//! ([`PsfStats`]).
//!
//! Computation: since `w_l` is affine in `rho^2`, the scattered light is
//! `K_a * X + K_b * (rho^2 X)` with `K_a = sum_l weight_l K_l` and
//! `K_b = sum_l (weight_edge_l - weight_l) K_l`: two space-invariant
//! convolutions however many lobes, done by FFT on an image padded to at
//! least `(2W - 1) x (2H - 1)` (exact linear convolution, no wrap-around).
//! The real kernels commute with packing two real images into one complex
//! one: three forward and two inverse 2-D FFTs per frame, O(N log N).
//!
//! | key | unit | default | source |
//! |---|---|---|---|
//! | `enabled` | | false | |
//! | `core.weight` | fraction | 0.0 | scattered into the core lobe at the image centre |
//! | `core.weight_edge` | fraction | 0.0 | the same at the farthest corner |
//! | `core.width_px` | px | 1.0 | Gaussian standard deviation |
//! | `tail.weight` | fraction | 0.0 | scattered into the tail lobe at the image centre |
//! | `tail.weight_edge` | fraction | 0.0 | the same at the farthest corner |
//! | `tail.width_px` | px | 10.0 | scale `s` of the tail, >= 2 |

use super::LightImage;
use super::fpn::rho2_map;
use rayon::prelude::*;
use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::sync::{Arc, Mutex};

/// One scattering lobe.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PsfLobe {
    pub weight: f64,
    pub weight_edge: f64,
    pub width_px: f64,
}

impl Default for PsfLobe {
    fn default() -> Self {
        PsfLobe { weight: 0.0, weight_edge: 0.0, width_px: 1.0 }
    }
}

/// PSF scattering; see the module table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Psf {
    pub enabled: bool,
    pub core: PsfLobe,
    pub tail: PsfLobe,
}

impl Default for Psf {
    fn default() -> Self {
        Psf {
            enabled: false,
            core: PsfLobe::default(),
            tail: PsfLobe { width_px: 10.0, ..PsfLobe::default() },
        }
    }
}

/// Smallest tail scale: the lattice sum of the tail kernel equals its unit
/// integral to within `exp(-2 pi s)` (Poisson summation), 3.5e-6 at 2 px.
pub const MIN_TAIL_WIDTH_PX: f64 = 2.0;

impl Psf {
    pub fn validate(&self) -> Result<(), String> {
        for (name, l) in [("core", &self.core), ("tail", &self.tail)] {
            for (k, v) in [("weight", l.weight), ("weight_edge", l.weight_edge)] {
                if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                    return Err(format!("sensor.psf.{name}.{k} = {v} must be in 0..=1"));
                }
            }
        }
        if !(self.core.width_px.is_finite() && self.core.width_px > 0.0) {
            return Err(format!("sensor.psf.core.width_px = {} must be positive", self.core.width_px));
        }
        if !(self.tail.width_px.is_finite() && self.tail.width_px >= MIN_TAIL_WIDTH_PX) {
            return Err(format!(
                "sensor.psf.tail.width_px = {} must be >= {MIN_TAIL_WIDTH_PX}",
                self.tail.width_px
            ));
        }
        for (k, v) in [
            ("weight", self.core.weight + self.tail.weight),
            ("weight_edge", self.core.weight_edge + self.tail.weight_edge),
        ] {
            if v > 1.0 {
                return Err(format!(
                    "sensor.psf.core.{k} + sensor.psf.tail.{k} = {v} must be at most 1"
                ));
            }
        }
        Ok(())
    }
}

/// Shape of a lobe.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// `exp(-r^2 / (2 s^2))`, normalised to unit sum over the pixel lattice.
    Gaussian,
    /// `(1 + r^2 / s^2)^(-3/2) / (2 pi s^2)`, unit integral over the plane.
    Tail,
}

/// A lobe's kernel `K(dx, dy)` at integer pixel offsets.
#[derive(Debug, Clone, PartialEq)]
pub struct Kernel {
    pub shape: Shape,
    pub width_px: f64,
    /// Gaussian: 1 / (sum over n of exp(-n^2 / (2 s^2))), per axis.
    norm1: f64,
}

impl Kernel {
    pub fn new(shape: Shape, width_px: f64) -> Kernel {
        let norm1 = match shape {
            Shape::Gaussian => {
                let n = (12.0 * width_px).ceil() as i64 + 2;
                1.0 / (-n..=n).map(|i| (-(i * i) as f64 / (2.0 * width_px * width_px)).exp()).sum::<f64>()
            }
            Shape::Tail => 1.0 / (2.0 * PI * width_px * width_px),
        };
        Kernel { shape, width_px, norm1 }
    }

    /// Fraction of a pixel's scattered light that lands at offset `(dx, dy)`.
    #[inline]
    pub fn value(&self, dx: i64, dy: i64) -> f64 {
        let s2 = self.width_px * self.width_px;
        match self.shape {
            Shape::Gaussian => {
                let gx = (-(dx * dx) as f64 / (2.0 * s2)).exp();
                let gy = (-(dy * dy) as f64 / (2.0 * s2)).exp();
                gx * gy * self.norm1 * self.norm1
            }
            Shape::Tail => {
                let q = 1.0 + (dx * dx + dy * dy) as f64 / s2;
                self.norm1 / (q * q.sqrt())
            }
        }
    }
}

/// Light removed from pixels by scattering and light lost beyond the
/// sensor, per component `[re, im, dc]` (amplitude units).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PsfStats {
    pub removed: [f64; 3],
    pub lost: [f64; 3],
}

type Cx = Complex<f32>;

#[allow(clippy::manual_is_multiple_of)] // is_multiple_of is newer than rust-version
fn next_fft_size(n: usize) -> usize {
    let mut m = n.max(1);
    loop {
        let mut r = m;
        for p in [2, 3, 5, 7, 11] {
            while r % p == 0 {
                r /= p;
            }
        }
        if r == 1 {
            return m;
        }
        m += 1;
    }
}

/// Row FFTs of a buffer of consecutive rows, split over the thread pool.
fn run_rows(fft: &Arc<dyn Fft<f32>>, buf: &mut [Cx]) {
    let len = fft.len();
    let rows = buf.len() / len;
    if rows == 0 {
        return;
    }
    let per = rows.div_ceil(rayon::current_num_threads().max(1)).max(1);
    buf.par_chunks_mut(per * len).for_each(|chunk| {
        let mut scratch = vec![Cx::default(); fft.get_inplace_scratch_len()];
        fft.process_with_scratch(chunk, &mut scratch);
    });
}

/// Side of the tiles of the blocked transposes.
const TILE: usize = 16;

/// 2-D FFT of an image of `h x w` padded to `hp x wp`. Spectra are kept
/// transposed (`wp` rows of `hp`), which is all the pointwise products need.
/// Work buffers are pooled: a frame allocates nothing once warm.
struct Fft2 {
    w: usize,
    h: usize,
    wp: usize,
    hp: usize,
    row_f: Arc<dyn Fft<f32>>,
    row_i: Arc<dyn Fft<f32>>,
    col_f: Arc<dyn Fft<f32>>,
    col_i: Arc<dyn Fft<f32>>,
    pool: Mutex<Vec<Vec<Cx>>>,
}

impl Fft2 {
    fn new(w: usize, h: usize, wp: usize, hp: usize) -> Fft2 {
        let mut p = FftPlanner::<f32>::new();
        Fft2 {
            w,
            h,
            wp,
            hp,
            row_f: p.plan_fft_forward(wp),
            row_i: p.plan_fft_inverse(wp),
            col_f: p.plan_fft_forward(hp),
            col_i: p.plan_fft_inverse(hp),
            pool: Mutex::new(Vec::new()),
        }
    }

    /// A buffer of `len` elements with arbitrary contents (every caller
    /// overwrites all of it). Only a pooled buffer of exactly that length
    /// is reused, so a warm frame fills nothing twice.
    fn take(&self, len: usize) -> Vec<Cx> {
        let mut pool = self.pool.lock().unwrap_or_else(|e| e.into_inner());
        match pool.iter().position(|b| b.len() == len) {
            Some(i) => pool.swap_remove(i),
            None => vec![Cx::default(); len],
        }
    }

    /// Returns a buffer to the pool.
    fn give(&self, v: Vec<Cx>) {
        let mut pool = self.pool.lock().unwrap_or_else(|e| e.into_inner());
        if pool.len() < 16 {
            pool.push(v);
        }
    }

    /// Forward transform of an image whose row `y < rows` is written by
    /// `fill(y, row)` into `row[..w]` (rows of a kernel image, `rows = hp`,
    /// fill all `wp`); everything else is zero.
    fn forward(&self, rows: usize, fill: impl Fn(usize, &mut [Cx]) + Sync) -> Vec<Cx> {
        let mut b = self.rows_forward(rows, fill);
        run_rows(&self.col_f, &mut b);
        b
    }

    /// The first half of [`Fft2::forward`]: row transforms, transposed;
    /// the column transforms are left to the caller.
    fn rows_forward(&self, rows: usize, fill: impl Fn(usize, &mut [Cx]) + Sync) -> Vec<Cx> {
        let (w, wp, hp) = (self.w, self.wp, self.hp);
        let mut a = self.take(rows * wp);
        a.par_chunks_mut(wp).enumerate().for_each(|(y, row)| {
            if rows < hp {
                row[w..].fill(Cx::default());
            }
            fill(y, row)
        });
        run_rows(&self.row_f, &mut a);
        // b[x hp + y] = a[y wp + x], by tiles; zero for y >= rows
        let mut b = self.take(wp * hp);
        b.par_chunks_mut(hp * TILE).enumerate().for_each(|(bx, blk)| {
            let x0 = bx * TILE;
            let nx = blk.len() / hp;
            for y0 in (0..rows).step_by(TILE) {
                for y in y0..(y0 + TILE).min(rows) {
                    let src = &a[y * wp + x0..y * wp + x0 + nx];
                    for (dx, v) in src.iter().enumerate() {
                        blk[dx * hp + y] = *v;
                    }
                }
            }
            for dx in 0..nx {
                blk[dx * hp + rows..(dx + 1) * hp].fill(Cx::default());
            }
        });
        self.give(a);
        b
    }

    /// Inverse transform of a transposed spectrum: the first `h` rows of
    /// the padded image, `h x wp`, unnormalised (the kernels carry the
    /// `1 / (wp hp)`). Hand the result back with [`Fft2::give`].
    fn inverse(&self, mut b: Vec<Cx>) -> Vec<Cx> {
        run_rows(&self.col_i, &mut b);
        self.rows_inverse(b)
    }

    /// The second half of [`Fft2::inverse`], after the column transforms.
    fn rows_inverse(&self, b: Vec<Cx>) -> Vec<Cx> {
        let (wp, hp, h) = (self.wp, self.hp, self.h);
        let mut a = self.take(h * wp);
        a.par_chunks_mut(wp * TILE).enumerate().for_each(|(by, blk)| {
            let y0 = by * TILE;
            let ny = blk.len() / wp;
            for x0 in (0..wp).step_by(TILE) {
                for x in x0..(x0 + TILE).min(wp) {
                    let src = &b[x * hp + y0..x * hp + y0 + ny];
                    for (dy, v) in src.iter().enumerate() {
                        blk[dy * wp + x] = *v;
                    }
                }
            }
        });
        self.give(b);
        run_rows(&self.row_i, &mut a);
        a
    }
}

/// The precomputed scattering operator of one camera.
pub struct PsfModel {
    w: usize,
    h: usize,
    fft: Fft2,
    lobes: [(Kernel, f64, f64); 2],
    rho2: Vec<f64>,
    /// Total scattered fraction `w(q)`.
    weight: Vec<f64>,
    /// Fraction of pixel `q`'s light lost beyond the sensor.
    loss: Vec<f64>,
    /// Spectra of `K_a` and `K_b` (real: the kernels are even), transposed,
    /// scaled by `1 / (wp hp)`.
    ka: Vec<f32>,
    kb: Vec<f32>,
}

impl std::fmt::Debug for PsfModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PsfModel")
            .field("w", &self.w)
            .field("h", &self.h)
            .field("padded", &(self.fft.wp, self.fft.hp))
            .finish()
    }
}

impl PsfModel {
    /// The operator for a `w x h` image with principal point `(cx, cy)`.
    pub fn new(cfg: &Psf, w: usize, h: usize, cx: f64, cy: f64) -> PsfModel {
        let wp = next_fft_size(2 * w - 1);
        let hp = next_fft_size(2 * h - 1);
        let fft = Fft2::new(w, h, wp, hp);
        let lobes = [
            (Kernel::new(Shape::Gaussian, cfg.core.width_px), cfg.core.weight, cfg.core.weight_edge - cfg.core.weight),
            (Kernel::new(Shape::Tail, cfg.tail.width_px), cfg.tail.weight, cfg.tail.weight_edge - cfg.tail.weight),
        ];
        let rho2 = rho2_map(w, h, cx, cy);
        let weight: Vec<f64> = rho2
            .iter()
            .map(|&r| lobes.iter().map(|(_, a, b)| a + b * r).sum())
            .collect();
        // Kernel images K_a + i K_b, placed with wrap-around at offsets
        // |dx| < w, |dy| < h.
        let (wi, hi) = (w as i64, h as i64);
        let kimg = |y: usize, row: &mut [Cx]| {
            row.fill(Cx::default());
            let dy = if (y as i64) < hi { y as i64 } else { y as i64 - hp as i64 };
            if dy.abs() >= hi {
                return;
            }
            for (x, v) in row.iter_mut().enumerate() {
                let dx = if (x as i64) < wi { x as i64 } else { x as i64 - wp as i64 };
                if dx.abs() >= wi {
                    continue;
                }
                let (mut a, mut b) = (0.0, 0.0);
                for (k, wa, wb) in &lobes {
                    let kv = k.value(dx, dy);
                    a += wa * kv;
                    b += wb * kv;
                }
                *v = Cx::new(a as f32, b as f32);
            }
        };
        let spec = fft.forward(hp, kimg);
        // K_a and K_b are real and even, so their spectra are real; the
        // packed transform holds FT(K_a) + i FT(K_b).
        let scale = 1.0 / (wp * hp) as f64;
        let n = wp * hp;
        let mut ka = vec![0f32; n];
        let mut kb = vec![0f32; n];
        for kx in 0..wp {
            for ky in 0..hp {
                let z = spec[kx * hp + ky];
                let zc = spec[((wp - kx) % wp) * hp + (hp - ky) % hp].conj();
                // Hermitian split of the packed transform.
                let fa = (z + zc) * 0.5;
                let fb = (z - zc) * Cx::new(0.0, -0.5);
                ka[kx * hp + ky] = (fa.re as f64 * scale) as f32;
                kb[kx * hp + ky] = (fb.re as f64 * scale) as f32;
            }
        }
        let mut model = PsfModel { w, h, fft, lobes, rho2, weight, loss: vec![0.0; w * h], ka, kb };
        // Light of pixel q that stays on the sensor: (K_a * 1)(q) +
        // rho^2(q) (K_b * 1)(q) (even kernels: scatter from q summed over
        // the image equals the kernel convolved with the indicator at q).
        let ones = model.fft.forward(h, |_, row| row[..w].fill(Cx::new(1.0, 0.0)));
        let mut spec = ones;
        for (i, v) in spec.iter_mut().enumerate() {
            *v *= Cx::new(model.ka[i], model.kb[i]);
        }
        let wp = model.fft.wp;
        let inside = model.fft.inverse(spec);
        for q in 0..w * h {
            let v = inside[(q / w) * wp + q % w];
            let kept = v.re as f64 + model.rho2[q] * v.im as f64;
            model.loss[q] = (model.weight[q] - kept).max(0.0);
        }
        model
    }

    /// `h(p, q)`: the fraction of pixel `q`'s light that scattering puts on
    /// pixel `p` (for direct sums in tests and checks).
    pub fn kernel(&self, p: (usize, usize), q: (usize, usize)) -> f64 {
        let (dx, dy) = (p.0 as i64 - q.0 as i64, p.1 as i64 - q.1 as i64);
        let r2 = self.rho2[q.1 * self.w + q.0];
        self.lobes.iter().map(|(k, a, b)| (a + b * r2) * k.value(dx, dy)).sum()
    }

    /// Total fraction of pixel `q`'s light that is scattered.
    pub fn scattered_fraction(&self, q: usize) -> f64 {
        self.weight[q]
    }

    /// Fraction of pixel `q`'s light that is scattered beyond the sensor.
    pub fn lost_fraction(&self, q: usize) -> f64 {
        self.loss[q]
    }

    /// Applies the scattering to a light image in place.
    pub fn apply(&self, light: &mut LightImage) -> PsfStats {
        let (w, h) = (self.w, self.h);
        assert_eq!((light.width, light.height), (w, h), "PSF model and light image sizes differ");
        let rho2 = &self.rho2;
        let (re, im, dc) = (&light.re, &light.im, &light.dc);
        let f_c = |y: usize, row: &mut [Cx]| {
            let q = y * w;
            for (x, v) in row[..w].iter_mut().enumerate() {
                *v = Cx::new(re[q + x] as f32, im[q + x] as f32);
            }
        };
        let f_rc = |y: usize, row: &mut [Cx]| {
            let q = y * w;
            for (x, v) in row[..w].iter_mut().enumerate() {
                let r = rho2[q + x];
                *v = Cx::new((r * re[q + x]) as f32, (r * im[q + x]) as f32);
            }
        };
        let f_dc = |y: usize, row: &mut [Cx]| {
            let q = y * w;
            for (x, v) in row[..w].iter_mut().enumerate() {
                *v = Cx::new(dc[q + x] as f32, (rho2[q + x] * dc[q + x]) as f32);
            }
        };
        let fft = &self.fft;
        let ((mut b1, mut b2), mut b3) = rayon::join(
            || rayon::join(|| fft.rows_forward(h, f_c), || fft.rows_forward(h, f_rc)),
            || fft.rows_forward(h, f_dc),
        );
        // Column transforms, products with the kernel spectra and inverse
        // column transforms, one column at a time (it stays in cache).
        let hp = fft.hp;
        let (ka, kb) = (&self.ka[..], &self.kb[..]);
        let scratch_len = fft.col_f.get_inplace_scratch_len().max(fft.col_i.get_inplace_scratch_len());
        b1.par_chunks_mut(hp)
            .zip(b2.par_chunks_mut(hp))
            .zip(b3.par_chunks_mut(hp))
            .enumerate()
            .with_min_len(TILE)
            .for_each_init(
                || vec![Cx::default(); scratch_len],
                |scratch, (x, ((a, b), c))| {
                    fft.col_f.process_with_scratch(a, scratch);
                    fft.col_f.process_with_scratch(b, scratch);
                    fft.col_f.process_with_scratch(c, scratch);
                    let (ka, kb) = (&ka[x * hp..(x + 1) * hp], &kb[x * hp..(x + 1) * hp]);
                    for i in 0..hp {
                        let (u, v) = (ka[i], kb[i]);
                        a[i] = Cx::new(a[i].re * u + b[i].re * v, a[i].im * u + b[i].im * v);
                        // (u - i v) c
                        c[i] = Cx::new(c[i].re * u + c[i].im * v, c[i].im * u - c[i].re * v);
                    }
                    fft.col_i.process_with_scratch(a, scratch);
                    fft.col_i.process_with_scratch(c, scratch);
                },
            );
        fft.give(b2);
        let (sc, sd) = rayon::join(|| fft.rows_inverse(b1), || fft.rows_inverse(b3));
        let wp = self.fft.wp;
        // Per row: the scattered light added back, and the row's share of
        // the bookkeeping (summed in row order afterwards, so the totals do
        // not depend on how the rows were shared among threads).
        let (weight, loss) = (&self.weight[..], &self.loss[..]);
        let mut rows: Vec<([f64; 3], [f64; 3])> = vec![([0.0; 3], [0.0; 3]); h];
        light
            .re
            .par_chunks_mut(w)
            .zip(light.im.par_chunks_mut(w))
            .zip(light.dc.par_chunks_mut(w))
            .zip(rows.par_iter_mut())
            .enumerate()
            .for_each(|(y, (((re, im), dc), (removed, lost)))| {
                for xq in 0..w {
                    let q = y * w + xq;
                    let (wq, lq) = (weight[q], loss[q]);
                    let x = [re[xq], im[xq], dc[xq]];
                    for k in 0..3 {
                        removed[k] += wq * x[k];
                        lost[k] += lq * x[k];
                    }
                    let keep = 1.0 - wq;
                    let j = y * wp + xq;
                    re[xq] = keep * x[0] + sc[j].re as f64;
                    im[xq] = keep * x[1] + sc[j].im as f64;
                    dc[xq] = keep * x[2] + sd[j].re as f64;
                }
            });
        let mut st = PsfStats::default();
        for (removed, lost) in &rows {
            for k in 0..3 {
                st.removed[k] += removed[k];
                st.lost[k] += lost[k];
            }
        }
        self.fft.give(sc);
        self.fft.give(sd);
        st
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernels_have_unit_mass() {
        // Independent: the tail's mass beyond radius R is
        // 1 / sqrt(1 + R^2 / s^2) (closed-form integral), so the lattice sum
        // within a square of half-size R plus that remainder (a slight
        // over-count at the square's corners: the square holds more than
        // the disc) must be 1 within the corner excess, below 0.6 s / R.
        for s in [2.0, 5.0, 20.0] {
            let k = Kernel::new(Shape::Tail, s);
            let r = 2000i64;
            let mut sum = 0.0;
            for dy in -r..=r {
                for dx in -r..=r {
                    sum += k.value(dx, dy);
                }
            }
            let rem = 1.0 / (1.0 + (r * r) as f64 / (s * s)).sqrt();
            let err = sum + rem - 1.0;
            assert!(err.abs() < 0.6 * s / r as f64, "s {s}: {sum} + {rem}");
            assert!(sum < 1.0 && sum > 1.0 - 1.1 * rem, "s {s}: {sum}");
        }
        for s in [0.3, 1.0, 3.0] {
            let k = Kernel::new(Shape::Gaussian, s);
            let sum: f64 = (-60..=60).flat_map(|y| (-60..=60).map(move |x| (x, y))).map(|(x, y)| k.value(x, y)).sum();
            assert!((sum - 1.0).abs() < 1e-12, "{s}: {sum}");
        }
    }

    #[test]
    fn fft_sizes_are_smooth_and_large_enough() {
        assert_eq!(next_fft_size(351), 352);
        assert_eq!(next_fft_size(287), 288);
        assert_eq!(next_fft_size(13), 14);
    }
}
