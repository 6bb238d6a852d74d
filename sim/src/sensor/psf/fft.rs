//! The 2-D FFT of a padded image, [`Fft2`], with its size choice and row transforms.

use rayon::prelude::*;
use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};
use std::sync::{Arc, Mutex};

pub(super) type Cx = Complex<f32>;

#[allow(clippy::manual_is_multiple_of)] // is_multiple_of is newer than rust-version
pub(super) fn next_fft_size(n: usize) -> usize {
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
pub(super) const TILE: usize = 16;

/// 2-D FFT of an image of `h x w` padded to `hp x wp`. Spectra are kept
/// transposed (`wp` rows of `hp`), which is all the pointwise products need.
/// Work buffers are pooled: a frame allocates nothing once warm.
pub(super) struct Fft2 {
    pub(super) w: usize,
    pub(super) h: usize,
    pub(super) wp: usize,
    pub(super) hp: usize,
    row_f: Arc<dyn Fft<f32>>,
    row_i: Arc<dyn Fft<f32>>,
    pub(super) col_f: Arc<dyn Fft<f32>>,
    pub(super) col_i: Arc<dyn Fft<f32>>,
    pool: Mutex<Vec<Vec<Cx>>>,
}

impl Fft2 {
    pub(super) fn new(w: usize, h: usize, wp: usize, hp: usize) -> Fft2 {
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
    pub(super) fn give(&self, v: Vec<Cx>) {
        let mut pool = self.pool.lock().unwrap_or_else(|e| e.into_inner());
        if pool.len() < 16 {
            pool.push(v);
        }
    }

    /// Forward transform of an image whose row `y < rows` is written by
    /// `fill(y, row)` into `row[..w]` (rows of a kernel image, `rows = hp`,
    /// fill all `wp`); everything else is zero.
    pub(super) fn forward(&self, rows: usize, fill: impl Fn(usize, &mut [Cx]) + Sync) -> Vec<Cx> {
        let mut b = self.rows_forward(rows, fill);
        run_rows(&self.col_f, &mut b);
        b
    }

    /// The first half of [`Fft2::forward`]: row transforms, transposed;
    /// the column transforms are left to the caller.
    pub(super) fn rows_forward(&self, rows: usize, fill: impl Fn(usize, &mut [Cx]) + Sync) -> Vec<Cx> {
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
    pub(super) fn rows_inverse(&self, b: Vec<Cx>) -> Vec<Cx> {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fft_sizes_are_smooth_and_large_enough() {
        assert_eq!(next_fft_size(351), 352);
        assert_eq!(next_fft_size(287), 288);
        assert_eq!(next_fft_size(13), 14);
    }
}
