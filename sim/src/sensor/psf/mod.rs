//! PSF scattering: range smearing by light scattered inside the lens and
//! sensor (the pipe-navigation paper section 2, eq. 1, and the Kavli et al. model it cites).
//!
//! Each pixel's measured signal is its own signal plus the scattered signal,
//! added as complex phasors (the pipe-navigation paper eq. 1): `c_m = c_d + c_psf`. A dim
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
//! Computation, O(N) and O(N log N):
//!
//! - `core`: `K_core * (w_core X)` directly, as two passes of the
//!   one-axis Gaussian (separable), truncated to `|dx|, |dy| <=
//!   ceil(5 s)` and normalised over that square
//!   ([`GAUSSIAN_RADIUS_SIGMAS`]).
//! - `tail`: on bins of `b x b` pixels ([`tail_bin`]: `b = 2` for the
//!   sr3000's 15 px tail, 1 below 15 px). Each pixel's light `w_tail X` is
//!   splatted onto the four nearest bin centres with linear weights
//!   ([`tent`]; they keep its light and its centroid), scattered between
//!   bin centres by the bin kernel ([`binned_value`]: `b^2 K` sampled at
//!   the centres, less `v/2` times its Laplacian to undo the blur of the
//!   splatting and spreading, `v` = [`blur_variance`]), and spread back
//!   with the same weights. The bin-to-bin scattering is one linear
//!   convolution by FFT on the bin grid padded to at least
//!   `(2 W/b - 1) x (2 H/b - 1)` (no wrap-around), re + i im packed in one
//!   complex transform and dc in another: two forward and two inverse 2-D
//!   FFTs of a quarter of the image. Against the same tail at full
//!   resolution the binned one is within 0.6 % of the tail's light at
//!   every pixel of a pipe-like image (test
//!   `binned_tail_matches_the_full_resolution_tail`); `h(p, q)` of the
//!   binned operator is [`PsfModel::kernel`], and the bookkeeping above
//!   holds for it exactly.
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
use tofpipe_core::tomldoc::{FieldError, Limit};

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
        Psf { enabled: false, core: PsfLobe::default(), tail: PsfLobe { width_px: 10.0, ..PsfLobe::default() } }
    }
}

/// Smallest tail scale: the lattice sum of the tail kernel equals its unit
/// integral to within `exp(-2 pi s)` (Poisson summation), 3.5e-6 at 2 px.
pub const MIN_TAIL_WIDTH_PX: f64 = 2.0;

impl Psf {
    /// The range of every number of this table.
    pub const LIMITS: &[Limit] = &[
        Limit::new("sensor.psf.core.weight", 0.0, 1.0, "fraction"),
        Limit::new("sensor.psf.core.weight_edge", 0.0, 1.0, "fraction"),
        Limit::new("sensor.psf.core.width_px", 0.01, 100.0, "px"),
        Limit::new("sensor.psf.tail.weight", 0.0, 1.0, "fraction"),
        Limit::new("sensor.psf.tail.weight_edge", 0.0, 1.0, "fraction"),
        Limit::new("sensor.psf.tail.width_px", MIN_TAIL_WIDTH_PX, 1000.0, "px"),
    ];

    /// The check between fields: the two lobes scatter at most all light.
    pub fn validate(&self) -> Result<(), FieldError> {
        for (k, v) in [("weight", self.core.weight + self.tail.weight), ("weight_edge", self.core.weight_edge + self.tail.weight_edge)] {
            if v > 1.0 {
                return Err(FieldError::new(
                    format!("sensor.psf.tail.{k}"),
                    format!("{v} - sensor.psf.core.{k}: core and tail together scatter {v} of the light; at most 1"),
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
    /// Gaussian: 1 / (sum over |n| <= radius of exp(-n^2 / (2 s^2))), per axis.
    norm1: f64,
}

/// The Gaussian lobe is truncated to the square `|dx|, |dy| <=
/// ceil(GAUSSIAN_RADIUS_SIGMAS s)`; the mass it leaves out, 6e-7 of the
/// lobe, is given back by normalising over the square.
pub const GAUSSIAN_RADIUS_SIGMAS: f64 = 5.0;

impl Kernel {
    pub fn new(shape: Shape, width_px: f64) -> Kernel {
        let mut k = Kernel { shape, width_px, norm1: 1.0 };
        k.norm1 = match shape {
            Shape::Gaussian => {
                let n = k.radius() as i64;
                1.0 / (-n..=n).map(|i| (-(i * i) as f64 / (2.0 * width_px * width_px)).exp()).sum::<f64>()
            }
            Shape::Tail => 1.0 / (2.0 * PI * width_px * width_px),
        };
        k
    }

    /// Gaussian: the truncation radius (pixels); tail: unbounded.
    pub fn radius(&self) -> usize {
        match self.shape {
            Shape::Gaussian => (GAUSSIAN_RADIUS_SIGMAS * self.width_px).ceil() as usize,
            Shape::Tail => usize::MAX,
        }
    }

    /// Gaussian: the normalised one-axis factor at offset `n` (the 2-D
    /// kernel is its product over the axes).
    #[inline]
    pub fn axis(&self, n: i64) -> f64 {
        if n.unsigned_abs() as usize > self.radius() {
            return 0.0;
        }
        (-(n * n) as f64 / (2.0 * self.width_px * self.width_px)).exp() * self.norm1
    }

    /// The Laplacian of the continuous kernel at `(dx, dy)`. Tail:
    /// `K0 (9 u - 6) (1 + u)^(-7/2) / s^2` with `u = r^2 / s^2`.
    pub fn laplacian(&self, dx: i64, dy: i64) -> f64 {
        let s2 = self.width_px * self.width_px;
        let r2 = (dx * dx + dy * dy) as f64;
        match self.shape {
            Shape::Gaussian => self.value(dx, dy) * (r2 / s2 - 2.0) / s2,
            Shape::Tail => {
                let u = r2 / s2;
                self.norm1 * (9.0 * u - 6.0) * (1.0 + u).powf(-3.5) / s2
            }
        }
    }

    /// Fraction of a pixel's scattered light that lands at offset `(dx, dy)`.
    #[inline]
    pub fn value(&self, dx: i64, dy: i64) -> f64 {
        match self.shape {
            Shape::Gaussian => self.axis(dx) * self.axis(dy),
            Shape::Tail => {
                let q = 1.0 + (dx * dx + dy * dy) as f64 / (self.width_px * self.width_px);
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

    /// Inverse row transforms of a transposed spectrum whose column
    /// transforms are done: the first `h` rows of the padded image,
    /// `h x wp`, unnormalised (the kernels carry the `1 / (wp hp)`). Hand
    /// the result back with [`Fft2::give`].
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

/// Largest side of the bins on which the tail lobe is evaluated.
pub const MAX_TAIL_BIN: usize = 4;

/// Tail scale per bin side: a tail of scale `s` is evaluated on bins of
/// `floor(s / TAIL_PX_PER_BIN)` pixels (at most [`MAX_TAIL_BIN`], dividing
/// both image sides; 1 is full resolution).
pub const TAIL_PX_PER_BIN: f64 = 7.5;

/// The bin side for a tail of scale `s` on a `w x h` image.
#[allow(clippy::manual_is_multiple_of)] // is_multiple_of is newer than rust-version
pub fn tail_bin(s: f64, w: usize, h: usize) -> usize {
    (1..=MAX_TAIL_BIN).rev().find(|&b| b as f64 * TAIL_PX_PER_BIN <= s && w % b == 0 && h % b == 0).unwrap_or(1)
}

/// Variance (px^2, per axis) of the blur that splatting a pixel onto the
/// bin centres and spreading it back adds: a pixel at fraction `f`
/// between two centres `b` apart is spread with variance `b^2 f (1 - f)`,
/// twice (there and back), averaged over the pixels of a bin (for `b = 2`
/// every pixel has `f = 1/4` or `3/4`: 1.5 px^2 exactly; 0 for `b = 1`).
pub fn blur_variance(b: usize) -> f64 {
    let bf = b as f64;
    let mean: f64 = (0..b)
        .map(|j| {
            let f = ((j as f64 - (bf - 1.0) / 2.0) / bf).rem_euclid(1.0);
            f * (1.0 - f)
        })
        .sum::<f64>()
        / bf;
    2.0 * bf * bf * mean
}

/// The bin-to-bin kernel of the tail on `b x b` bins, `(dx, dy)` bins
/// apart: the light that lands in a bin from unit light at the centre of
/// another, `b^2 [K - (v / 2) lap K](b dx, b dy)` with `v` the
/// [`blur_variance`]: the Laplacian term undoes, to second order, the blur
/// of the bilinear splatting and spreading (without it the peak of a point
/// source's tail is 2 % low at `s = 15`, `b = 2`). Its sum over all bin
/// offsets is 1 within `exp(-2 pi s / b)` (Poisson summation; the
/// Laplacian integrates to 0), below 1e-16 for `s >= TAIL_PX_PER_BIN b`.
pub fn binned_value(k: &Kernel, b: usize, dx: i64, dy: i64) -> f64 {
    let (b, v) = (b as i64, blur_variance(b));
    let (x, y) = (b * dx, b * dy);
    (b * b) as f64 * (k.value(x, y) - 0.5 * v * k.laplacian(x, y))
}

/// Linear weights between pixels and bin centres along one axis: for each
/// pixel, two neighbouring bins and the weight `f` of the second (`1 - f`
/// of the first). Between the first and last centres this is bilinear
/// interpolation; the half bin beyond them is extrapolated linearly (`f`
/// below 0 or above 1), so that every pixel's weights sum to 1 and keep
/// its centroid: splatting a pixel onto the bins keeps its light and its
/// position, and spreading reproduces any linear field exactly.
pub fn tent(n_px: usize, b: usize) -> Vec<(usize, usize, f64)> {
    let nb = n_px / b;
    (0..n_px)
        .map(|x| {
            if nb == 1 {
                return (0, 0, 0.0);
            }
            let u = (x as f64 - (b as f64 - 1.0) / 2.0) / b as f64;
            let i = (u.floor().max(0.0) as usize).min(nb - 2);
            (i, i + 1, u - i as f64)
        })
        .collect()
}

/// The core lobe: a separable Gaussian applied directly.
struct CoreLobe {
    /// Taps `g(-r) .. g(r)` of the normalised one-axis kernel.
    g: Vec<f32>,
    r: usize,
}

/// Lanes of the register-blocked row loops.
const BLOCK: usize = 8;

crate::simd_fn! {
    /// Horizontal core pass of one row: for each component `c` of `src`,
    /// `out[c w + x] = sum_k g[k] (w_core X_c)(x + k - r)` (zero beyond the
    /// row). `pad` has `w + 2 r` elements, zero at both ends.
    fn core_row(g: &[f32], wc: &[f64], src: [&[f64]; 3], pad: &mut [f32], out: &mut [f32]) {
        let w = wc.len();
        let r = (g.len() - 1) / 2;
        for (c, s) in src.iter().enumerate() {
            for ((p, &wv), &sv) in pad[r..r + w].iter_mut().zip(wc).zip(s.iter()) {
                *p = (wv * sv) as f32;
            }
            let o = &mut out[c * w..(c + 1) * w];
            let mut x = 0;
            while x + 4 * BLOCK <= w {
                conv_block::<{ 4 * BLOCK }>(g, |k| &pad[x + k..], &mut o[x..]);
                x += 4 * BLOCK;
            }
            while x + BLOCK <= w {
                conv_block::<BLOCK>(g, |k| &pad[x + k..], &mut o[x..]);
                x += BLOCK;
            }
            for (x, ov) in o.iter_mut().enumerate().skip(x) {
                let mut a = 0f32;
                for (k, &gk) in g.iter().enumerate() {
                    a += gk * pad[x + k];
                }
                *ov = a;
            }
        }
    }
}

/// `out[j] = sum_k g[k] row(k)[j]` for `j < N`, taps in order: `N / 8`
/// independent chains of adds, so the adds' latency overlaps.
#[inline(always)]
fn conv_block<'a, const N: usize>(g: &[f32], row: impl Fn(usize) -> &'a [f32], out: &mut [f32]) {
    let mut acc = [0f32; N];
    for (k, &gk) in g.iter().enumerate() {
        let v: &[f32; N] = row(k)[..N].try_into().expect("block");
        for j in 0..N {
            acc[j] += gk * v[j];
        }
    }
    out[..N].copy_from_slice(&acc);
}

crate::simd_fn! {
    /// Vertical core pass for one row: `acc[i] = sum_k g[k] rows[k][i]`
    /// over the rows in reach (`None` beyond the image).
    fn core_col(g: &[f32], rows: &[Option<&[f32]>], acc: &mut [f32]) {
        let n = acc.len();
        // Rows out of reach count as zero: `g` and `rows` cut to those in it.
        let first = rows.iter().position(|r| r.is_some()).unwrap_or(rows.len());
        let last = rows.iter().rposition(|r| r.is_some()).map_or(first, |l| l + 1);
        let (g, rows) = (&g[first..last], &rows[first..last]);
        let row = |k: usize| rows[k].expect("rows in reach are contiguous");
        let mut i = 0;
        while i + 4 * BLOCK <= n {
            conv_block::<{ 4 * BLOCK }>(g, |k| &row(k)[i..], &mut acc[i..]);
            i += 4 * BLOCK;
        }
        while i + BLOCK <= n {
            conv_block::<BLOCK>(g, |k| &row(k)[i..], &mut acc[i..]);
            i += BLOCK;
        }
        for (i, av) in acc.iter_mut().enumerate().skip(i) {
            let mut a = 0f32;
            for (k, &gk) in g.iter().enumerate() {
                a += gk * row(k)[i];
            }
            *av = a;
        }
    }
}

crate::simd_fn! {
    /// The last step of one row: the tail's two spread bin rows `(u0, f0)`,
    /// `(u1, f1)` added to the core's `acc`; then each component
    /// `x = (1 - weight) x + acc`, and the row's light removed and lost.
    #[allow(clippy::too_many_arguments)]
    fn finish_row(tail: Option<(&[f32], f32, &[f32], f32)>, acc: &mut [f32], weight: &[f64], loss: &[f64], x: [&mut [f64]; 3], removed: &mut [f64; 3], lost: &mut [f64; 3]) {
        if let Some((u0, f0, u1, f1)) = tail {
            for ((a, v0), v1) in acc.iter_mut().zip(u0).zip(u1) {
                *a += v0 * f0 + v1 * f1;
            }
        }
        let w = weight.len();
        for (k, (xc, s)) in x.into_iter().zip(acc.chunks(w)).enumerate() {
            (removed[k], lost[k]) = (dot4(weight, xc), dot4(loss, xc));
            for ((v, &wv), &sv) in xc.iter_mut().zip(weight).zip(s) {
                *v = (1.0 - wv) * *v + sv as f64;
            }
        }
    }
}

/// The tail lobe on `b x b` bins, by FFT.
struct TailLobe {
    b: usize,
    fft: Fft2,
    /// Spectrum of the bin-to-bin kernel (real: the kernel is even),
    /// transposed, scaled by `1 / (wp hp)`.
    spec: Vec<f32>,
    tx: Vec<(usize, usize, f64)>,
    ty: Vec<(usize, usize, f64)>,
    /// Per bin along x and y, the pixels splatted onto it and their weights.
    into_x: Vec<Vec<(usize, f64)>>,
    into_y: Vec<Vec<(usize, f64)>>,
}

/// Per bin, the pixels whose bilinear weights reach it (see [`tent`]).
fn splat_lists(t: &[(usize, usize, f64)], nb: usize) -> Vec<Vec<(usize, f64)>> {
    let mut v = vec![Vec::new(); nb];
    for (x, &(i0, i1, f)) in t.iter().enumerate() {
        if i0 == i1 {
            v[i0].push((x, 1.0));
        } else {
            v[i0].push((x, 1.0 - f));
            v[i1].push((x, f));
        }
    }
    v
}

impl TailLobe {
    fn new(k: &Kernel, b: usize, w: usize, h: usize) -> TailLobe {
        let (nbx, nby) = (w / b, h / b);
        let (wp, hp) = (next_fft_size(2 * nbx - 1), next_fft_size(2 * nby - 1));
        let fft = Fft2::new(nbx, nby, wp, hp);
        // The kernel image, placed with wrap-around at offsets |dx| < nbx,
        // |dy| < nby.
        let (wi, hi) = (nbx as i64, nby as i64);
        let kimg = |y: usize, row: &mut [Cx]| {
            row.fill(Cx::default());
            let dy = if (y as i64) < hi { y as i64 } else { y as i64 - hp as i64 };
            if dy.abs() >= hi {
                return;
            }
            for (x, v) in row.iter_mut().enumerate() {
                let dx = if (x as i64) < wi { x as i64 } else { x as i64 - wp as i64 };
                if dx.abs() < wi {
                    *v = Cx::new(binned_value(k, b, dx, dy) as f32, 0.0);
                }
            }
        };
        let scale = 1.0 / (wp * hp) as f64;
        let spec = fft.forward(hp, kimg).iter().map(|z| (z.re as f64 * scale) as f32).collect();
        let (tx, ty) = (tent(w, b), tent(h, b));
        let (into_x, into_y) = (splat_lists(&tx, nbx), splat_lists(&ty, nby));
        TailLobe { b, fft, spec, tx, ty, into_x, into_y }
    }

    /// The scattered light on the bins of the binned input `fill` (per bin
    /// row, `nbx` values of `re + i im` or `dc + 0 i`), for both inputs:
    /// `nby` rows of `wp`.
    fn scatter(
        &self,
        fill_c: impl Fn(usize, &mut [Cx]) + Sync + Send,
        fill_d: impl Fn(usize, &mut [Cx]) + Sync + Send,
    ) -> (Vec<Cx>, Vec<Cx>) {
        let fft = &self.fft;
        let nby = fft.h;
        let (mut a, mut c) = rayon::join(move || fft.rows_forward(nby, fill_c), move || fft.rows_forward(nby, fill_d));
        // Column transforms, products with the kernel spectrum and inverse
        // column transforms, one column at a time (it stays in cache).
        let hp = fft.hp;
        let spec = &self.spec[..];
        let scratch_len = fft.col_f.get_inplace_scratch_len().max(fft.col_i.get_inplace_scratch_len());
        a.par_chunks_mut(hp).zip(c.par_chunks_mut(hp)).enumerate().with_min_len(TILE).for_each_init(
            || vec![Cx::default(); scratch_len],
            |scratch, (x, (a, c))| {
                fft.col_f.process_with_scratch(a, scratch);
                fft.col_f.process_with_scratch(c, scratch);
                for ((a, c), &k) in a.iter_mut().zip(c.iter_mut()).zip(&spec[x * hp..(x + 1) * hp]) {
                    *a *= k;
                    *c *= k;
                }
                fft.col_i.process_with_scratch(a, scratch);
                fft.col_i.process_with_scratch(c, scratch);
            },
        );
        rayon::join(|| fft.rows_inverse(a), || fft.rows_inverse(c))
    }

    /// [`TailLobe::scatter`] of the rows splatted along x.
    fn scatter_binned(&self, xs: &[f64]) -> (Vec<Cx>, Vec<Cx>) {
        self.scatter(|by, row| self.splat_y(xs, by, row, true), |by, row| self.splat_y(xs, by, row, false))
    }

    /// Pixel row `y` splatted along x onto the bins: per component (re,
    /// im, dc) of `w_tail X`, `nbx` values.
    fn splat_x(&self, wt: &[f64], src: [&[f64]; 3], out: &mut [f64]) {
        out.fill(0.0);
        let nbx = out.len() / 3;
        for (c, s) in src.iter().enumerate() {
            let o = &mut out[c * nbx..(c + 1) * nbx];
            for ((&(i0, i1, f), &wv), &sv) in self.tx.iter().zip(wt).zip(s.iter()) {
                let v = wv * sv;
                o[i0] += (1.0 - f) * v;
                o[i1] += f * v;
            }
        }
    }

    /// Bin row `by` from the rows splatted along x (`xs`, `3 nbx` values a
    /// pixel row), splatted along y into `row`: `re + i im`, or `dc + 0 i`
    /// when `!phasor`.
    fn splat_y(&self, xs: &[f64], by: usize, row: &mut [Cx], phasor: bool) {
        let nbx = self.into_x.len();
        let (c0, c1) = if phasor { (0, nbx) } else { (2 * nbx, 0) };
        let mut acc = [[0.0f64; 2]; 256];
        for chunk in (0..nbx).step_by(acc.len()) {
            let len = (nbx - chunk).min(acc.len());
            let acc = &mut acc[..len];
            acc.fill([0.0; 2]);
            for &(y, wy) in &self.into_y[by] {
                let r = &xs[y * 3 * nbx..(y + 1) * 3 * nbx];
                let (ra, rb) = (&r[c0 + chunk..c0 + chunk + len], &r[c1 + chunk..c1 + chunk + len]);
                for ((a, &va), &vb) in acc.iter_mut().zip(ra).zip(rb) {
                    a[0] += wy * va;
                    if phasor {
                        a[1] += wy * vb;
                    }
                }
            }
            for (o, a) in row[chunk..chunk + len].iter_mut().zip(acc.iter()) {
                *o = Cx::new(a[0] as f32, a[1] as f32);
            }
        }
    }

    /// The scattered light of the bins (`sc`: re + i im, `sd`: dc)
    /// spread along the rows: per bin row, the three components (re, im,
    /// dc) at every pixel column, `3 w` values, divided by `b^2`.
    fn spread_rows(&self, sc: &[Cx], sd: &[Cx], w: usize) -> Vec<f32> {
        let (wp, nby) = (self.fft.wp, self.fft.h);
        let inv = 1.0 / (self.b * self.b) as f32;
        let mut u = vec![0f32; 3 * w * nby];
        for (by, row) in u.chunks_mut(3 * w).enumerate() {
            let (c, d) = (&sc[by * wp..], &sd[by * wp..]);
            let (re, rest) = row.split_at_mut(w);
            let (im, dc) = rest.split_at_mut(w);
            for (x, &(x0, x1, fx)) in self.tx.iter().enumerate() {
                let (f1, f0) = (fx as f32 * inv, (1.0 - fx) as f32 * inv);
                re[x] = c[x0].re * f0 + c[x1].re * f1;
                im[x] = c[x0].im * f0 + c[x1].im * f1;
                dc[x] = d[x0].re * f0 + d[x1].re * f1;
            }
        }
        u
    }
}

/// `sum_i a_i b_i` in four interleaved partial sums added in a fixed
/// order (vectorisable; the same bits on every run).
fn dot4(a: &[f64], b: &[f64]) -> f64 {
    let mut s = [0.0f64; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..4 {
            s[k] += x[k] * y[k];
        }
    }
    for (k, (x, y)) in ra.iter().zip(rb).enumerate() {
        s[k] += x * y;
    }
    ((s[0] + s[1]) + s[2]) + s[3]
}

/// The precomputed scattering operator of one camera.
pub struct PsfModel {
    w: usize,
    h: usize,
    lobes: [(Kernel, f64, f64); 2],
    /// Per-lobe scattered fractions `w_l(q)`.
    wcore: Vec<f64>,
    wtail: Vec<f64>,
    /// Total scattered fraction `w(q)`.
    weight: Vec<f64>,
    /// Fraction of pixel `q`'s light lost beyond the sensor.
    loss: Vec<f64>,
    /// `None` where the lobe's weights are zero.
    core: Option<CoreLobe>,
    tail: Option<TailLobe>,
}

impl std::fmt::Debug for PsfModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PsfModel")
            .field("w", &self.w)
            .field("h", &self.h)
            .field("core_radius", &self.core.as_ref().map(|c| c.r))
            .field("tail_bin", &self.tail.as_ref().map(|t| t.b))
            .field("tail_padded", &self.tail.as_ref().map(|t| (t.fft.wp, t.fft.hp)))
            .finish()
    }
}

impl PsfModel {
    /// The operator for a `w x h` image with principal point `(cx, cy)`,
    /// the tail on bins of [`tail_bin`] pixels.
    pub fn new(cfg: &Psf, w: usize, h: usize, cx: f64, cy: f64) -> PsfModel {
        Self::with_tail_bin(cfg, w, h, cx, cy, tail_bin(cfg.tail.width_px, w, h))
    }

    /// The same with the tail on bins of `b x b` pixels (`b` divides `w`
    /// and `h`; 1 is full resolution).
    #[allow(clippy::manual_is_multiple_of)] // is_multiple_of is newer than rust-version
    pub fn with_tail_bin(cfg: &Psf, w: usize, h: usize, cx: f64, cy: f64, b: usize) -> PsfModel {
        assert!(b >= 1 && w % b == 0 && h % b == 0, "tail bin {b} does not divide {w} x {h}");
        let core_k = Kernel::new(Shape::Gaussian, cfg.core.width_px);
        let tail_k = Kernel::new(Shape::Tail, cfg.tail.width_px);
        let lobes = [
            (core_k.clone(), cfg.core.weight, cfg.core.weight_edge - cfg.core.weight),
            (tail_k.clone(), cfg.tail.weight, cfg.tail.weight_edge - cfg.tail.weight),
        ];
        let rho2 = rho2_map(w, h, cx, cy);
        let lobe_w = |l: usize| -> Vec<f64> { rho2.iter().map(|&r| lobes[l].1 + lobes[l].2 * r).collect() };
        let (wcore, wtail) = (lobe_w(0), lobe_w(1));
        let weight: Vec<f64> = wcore.iter().zip(&wtail).map(|(a, b)| a + b).collect();
        let core = (cfg.core.weight > 0.0 || cfg.core.weight_edge > 0.0).then(|| {
            let r = core_k.radius() as i64;
            CoreLobe { g: (-r..=r).map(|i| core_k.axis(i) as f32).collect(), r: r as usize }
        });
        let tail = (cfg.tail.weight > 0.0 || cfg.tail.weight_edge > 0.0).then(|| TailLobe::new(&tail_k, b, w, h));
        // Light of pixel q that stays on the sensor. Core: the separable
        // kernel's mass inside the image, per axis. Tail: the bin kernel
        // summed over the image's bins (the spreading keeps each bin's
        // total), i.e. the bin kernel convolved with ones (it is even).
        let mut loss = vec![0.0; w * h];
        if core.is_some() {
            let inside = |n: usize, q: usize| -> f64 { (0..n).map(|p| core_k.axis(p as i64 - q as i64)).sum() };
            let ix: Vec<f64> = (0..w).map(|x| inside(w, x)).collect();
            let iy: Vec<f64> = (0..h).map(|y| inside(h, y)).collect();
            for y in 0..h {
                for x in 0..w {
                    loss[y * w + x] += wcore[y * w + x] * (1.0 - ix[x] * iy[y]);
                }
            }
        }
        if let Some(t) = &tail {
            // Light spread from bin B' reaches the image with weight
            // m(B') = sum_p t(p, B') / b^2 (1 inside, not at the borders,
            // where the spreading extrapolates), so what pixel q keeps is
            // its splat weights times (K_b * m).
            let mass = |into: &[Vec<(usize, f64)>]| -> Vec<f64> {
                into.iter().map(|l| l.iter().map(|&(_, wt)| wt).sum::<f64>() / t.b as f64).collect()
            };
            let (mx, my) = (mass(&t.into_x), mass(&t.into_y));
            let m = |by: usize, row: &mut [Cx]| {
                for (o, &vx) in row[..mx.len()].iter_mut().zip(&mx) {
                    *o = Cx::new((vx * my[by]) as f32, 0.0);
                }
            };
            let (kept, _) = t.scatter(m, |_, row: &mut [Cx]| row[..t.fft.w].fill(Cx::default()));
            // Pixel q's light lands on the bins by its splat weights.
            let wp = t.fft.wp;
            for y in 0..h {
                let (y0, y1, fy) = t.ty[y];
                for x in 0..w {
                    let (x0, x1, fx) = t.tx[x];
                    let k = |by: usize, bx: usize| kept[by * wp + bx].re as f64;
                    let v = (1.0 - fy) * ((1.0 - fx) * k(y0, x0) + fx * k(y0, x1)) + fy * ((1.0 - fx) * k(y1, x0) + fx * k(y1, x1));
                    loss[y * w + x] += wtail[y * w + x] * (1.0 - v);
                }
            }
        }
        for l in &mut loss {
            *l = l.max(0.0);
        }
        PsfModel { w, h, lobes, wcore, wtail, weight, loss, core, tail }
    }

    /// Side of the bins the tail lobe is evaluated on (1: full resolution).
    pub fn tail_bin(&self) -> usize {
        self.tail.as_ref().map_or(1, |t| t.b)
    }

    /// `h(p, q)`: the fraction of pixel `q`'s light that scattering puts on
    /// pixel `p`, as the operator applies it (core lobe at full
    /// resolution, tail lobe binned and spread back; for direct sums in
    /// tests and checks).
    pub fn kernel(&self, p: (usize, usize), q: (usize, usize)) -> f64 {
        let (dx, dy) = (p.0 as i64 - q.0 as i64, p.1 as i64 - q.1 as i64);
        let iq = q.1 * self.w + q.0;
        let core = self.wcore[iq] * self.lobes[0].0.value(dx, dy);
        let Some(t) = &self.tail else { return core };
        let (b, tx, ty) = (t.b, &t.tx, &t.ty);
        let bins = |t: &[(usize, usize, f64)], i: usize| {
            let (i0, i1, f) = t[i];
            [(i0 as i64, 1.0 - f), (i1 as i64, f)]
        };
        let mut tail = 0.0;
        for (py, wpy) in bins(ty, p.1) {
            for (px, wpx) in bins(tx, p.0) {
                for (qy, wqy) in bins(ty, q.1) {
                    for (qx, wqx) in bins(tx, q.0) {
                        tail += wpx * wpy * wqx * wqy * binned_value(&self.lobes[1].0, b, px - qx, py - qy);
                    }
                }
            }
        }
        core + self.wtail[iq] * tail / (b * b) as f64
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
        // Per pixel row: the core's horizontal pass and the tail's splat
        // along x.
        // (A row of one element stands for a lobe that is off.)
        let nbx = self.tail.as_ref().map_or(0, |t| t.into_x.len());
        let hw = if self.core.is_some() { 3 * w } else { 1 };
        let xw = if nbx > 0 { 3 * nbx } else { 1 };
        let mut hpass = vec![0f32; hw * h];
        let mut xs = vec![0f64; xw * h];
        {
            let l: &LightImage = light;
            let r = self.core.as_ref().map_or(0, |c| c.r);
            hpass.par_chunks_mut(hw).zip(xs.par_chunks_mut(xw)).enumerate().for_each_init(
                || vec![0f32; w + 2 * r],
                |pad, (y, (hrow, xrow))| {
                    let q = y * w..(y + 1) * w;
                    let src = [&l.re[q.clone()], &l.im[q.clone()], &l.dc[q.clone()]];
                    if let Some(c) = &self.core {
                        core_row(&c.g, &self.wcore[q.clone()], src, pad, hrow);
                    }
                    if let Some(t) = &self.tail {
                        t.splat_x(&self.wtail[q.clone()], src, xrow);
                    }
                },
            );
        }
        // The tail: bins splatted along y, scattered by FFT, spread back
        // along the rows.
        let spread = self.tail.as_ref().map(|t| {
            let (sc, sd) = t.scatter_binned(&xs);
            let u = t.spread_rows(&sc, &sd, w);
            t.fft.give(sc);
            t.fft.give(sd);
            u
        });
        // Per row: what stays, plus the scattered light of both lobes, and
        // the row's share of the bookkeeping (summed in row order
        // afterwards, so the totals do not depend on how the rows were
        // shared among threads).
        let (weight, loss) = (&self.weight[..], &self.loss[..]);
        let mut rows: Vec<([f64; 3], [f64; 3])> = vec![([0.0; 3], [0.0; 3]); h];
        light
            .re
            .par_chunks_mut(w)
            .zip(light.im.par_chunks_mut(w))
            .zip(light.dc.par_chunks_mut(w))
            .zip(rows.par_iter_mut())
            .enumerate()
            .for_each_init(
                || (vec![0f32; 3 * w], Vec::new()),
                |(acc, reach), (y, (((re, im), dc), (removed, lost)))| {
                    match &self.core {
                        Some(c) => {
                            reach.clear();
                            reach.extend((0..c.g.len()).map(|k| {
                                let yy = (y + k).checked_sub(c.r).filter(|&yy| yy < h);
                                yy.map(|yy| &hpass[yy * 3 * w..(yy + 1) * 3 * w])
                            }));
                            core_col(&c.g, reach, acc);
                        }
                        None => acc.fill(0.0),
                    }
                    let tail = self.tail.as_ref().zip(spread.as_ref()).map(|(t, u)| {
                        let (y0, y1, fy) = t.ty[y];
                        (&u[y0 * 3 * w..(y0 + 1) * 3 * w], (1.0 - fy) as f32, &u[y1 * 3 * w..(y1 + 1) * 3 * w], fy as f32)
                    });
                    let q = y * w..(y + 1) * w;
                    finish_row(tail, acc, &weight[q.clone()], &loss[q], [re, im, dc], removed, lost);
                },
            );
        let mut st = PsfStats::default();
        for (removed, lost) in &rows {
            for k in 0..3 {
                st.removed[k] += removed[k];
                st.lost[k] += lost[k];
            }
        }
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
