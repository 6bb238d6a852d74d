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

mod core_lobe;
mod fft;
mod kernel;
mod tail_lobe;

pub use kernel::{GAUSSIAN_RADIUS_SIGMAS, Kernel, Shape};
pub use tail_lobe::{MAX_TAIL_BIN, TAIL_PX_PER_BIN, binned_value, blur_variance, tail_bin, tent};

use super::LightImage;
use super::fpn::rho2_map;
use core_lobe::{CoreLobe, core_col, core_row};
use fft::Cx;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use tail_lobe::TailLobe;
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

/// Light removed from pixels by scattering and light lost beyond the
/// sensor, per component `[re, im, dc]` (amplitude units).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PsfStats {
    pub removed: [f64; 3],
    pub lost: [f64; 3],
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
