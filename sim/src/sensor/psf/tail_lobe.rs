//! The tail lobe, [`TailLobe`]: bins, splatting weights, the bin kernel and its scattering by FFT.

use super::fft::{Cx, Fft2, TILE, next_fft_size};
use super::kernel::Kernel;
use rayon::prelude::*;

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

/// The tail lobe on `b x b` bins, by FFT.
pub(super) struct TailLobe {
    pub(super) b: usize,
    pub(super) fft: Fft2,
    /// Spectrum of the bin-to-bin kernel (real: the kernel is even),
    /// transposed, scaled by `1 / (wp hp)`.
    spec: Vec<f32>,
    pub(super) tx: Vec<(usize, usize, f64)>,
    pub(super) ty: Vec<(usize, usize, f64)>,
    /// Per bin along x and y, the pixels splatted onto it and their weights.
    pub(super) into_x: Vec<Vec<(usize, f64)>>,
    pub(super) into_y: Vec<Vec<(usize, f64)>>,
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
    pub(super) fn new(k: &Kernel, b: usize, w: usize, h: usize) -> TailLobe {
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
    pub(super) fn scatter(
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
    pub(super) fn scatter_binned(&self, xs: &[f64]) -> (Vec<Cx>, Vec<Cx>) {
        self.scatter(|by, row| self.splat_y(xs, by, row, true), |by, row| self.splat_y(xs, by, row, false))
    }

    /// Pixel row `y` splatted along x onto the bins: per component (re,
    /// im, dc) of `w_tail X`, `nbx` values.
    pub(super) fn splat_x(&self, wt: &[f64], src: [&[f64]; 3], out: &mut [f64]) {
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
    pub(super) fn spread_rows(&self, sc: &[Cx], sd: &[Cx], w: usize) -> Vec<f32> {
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
