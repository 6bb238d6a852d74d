//! The core lobe, [`CoreLobe`]: the separable Gaussian's horizontal and vertical passes.

/// The core lobe: a separable Gaussian applied directly.
pub(super) struct CoreLobe {
    /// Taps `g(-r) .. g(r)` of the normalised one-axis kernel.
    pub(super) g: Vec<f32>,
    pub(super) r: usize,
}

/// Lanes of the register-blocked row loops.
const BLOCK: usize = 8;

crate::simd_fn! {
    /// Horizontal core pass of one row: for each component `c` of `src`,
    /// `out[c w + x] = sum_k g[k] (w_core X_c)(x + k - r)` (zero beyond the
    /// row). `pad` has `w + 2 r` elements, zero at both ends.
    pub(super) fn core_row(g: &[f32], wc: &[f64], src: [&[f64]; 3], pad: &mut [f32], out: &mut [f32]) {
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
    pub(super) fn core_col(g: &[f32], rows: &[Option<&[f32]>], acc: &mut [f32]) {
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
