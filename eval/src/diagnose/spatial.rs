//! The spatial spread of range against amplitude: what ONE frame says
//! about the range noise, for a recording whose frames are single
//! averaged frames (the MLX75027 sets), where no temporal spread exists.
//!
//! Per pixel `(i, j)` and each image direction, the second difference of
//! the range,
//!
//! ```text
//! d_row = r(i, j) - (r(i, j - 1) + r(i, j + 1)) / 2
//! d_col = r(i, j) - (r(i - 1, j) + r(i + 1, j)) / 2
//! ```
//!
//! cancels a plane (and any surface linear across the three pixels), and
//! for white noise of `sigma` per pixel has variance `1.5 sigma^2`
//! ([`DIFFERENCE_VARIANCE`]). Each direction's `d` is one sample with one
//! degree of freedom:
//!
//! ```text
//! u = d^2 A^2 / (1.5 median(chi2_1))       A: the centre pixel's amplitude
//! ```
//!
//! so that the median of `u` over a bin estimates `sigma^2 A^2` as the
//! temporal `u` of `spread` does, and the bins are `spread`'s (the same
//! fixed bins of `ln A`, [`spread::BIN_WIDTH`] wide, [`spread::MIN_BIN_PIXELS`]
//! samples at least), so that the same law fit takes them and recordings
//! and simulations compare bin by bin.
//!
//! A sample counts where its three pixels are valid (range in `(0,
//! ambiguity)`, amplitude above the gate) and the outer two do not differ
//! by more than the step limit ([`step_limit`]): a jump edge, a mixed pixel
//! or a surface seen at grazing incidence. For normal noise of one `sigma`
//! the outer difference `r(j + 1) - r(j - 1)` is independent of `d` (their
//! covariance is 0), so the cut removes samples without biasing the
//! spread of the rest. Edges the cut misses are why the bin takes the
//! median, not the mean.
//!
//! **Ties.** A range stored in whole millimetres (the MLX75027 emulation
//! set) makes `|d|` a multiple of 0.5 mm, and the median of `u` jumps
//! between those steps. Where the median falls in a group of equal `|d|`,
//! the group is taken as spread evenly over its step (half-way to the
//! neighbouring values) and the median interpolated in it ([`tied_median`]);
//! continuous data have no ties and keep their plain median.
//!
//! **Correlation.** Neighbouring samples share pixels (`d_row` at `j` and
//! `j + 1` correlate at -2/3, `d_row` and `d_col` of one pixel at +2/3), so
//! a bin holds fewer independent samples than it counts.
//! [`SD_INFLATION`] scales the median's standard error for that; it is
//! measured on seeded white noise (the test below).
//!
//! **What it sees in an averaged frame.** The sum of three things, not
//! separable from one frame: the temporal noise of the frames averaged
//! (their number `N` unknown: `sigma_1 / sqrt(N)`), the per-pixel part of
//! the fixed-pattern offsets (the same in every averaged frame, so not
//! reduced by averaging), and the surface's own curvature across three
//! pixels. docs/diagnose.md has the figures of the MLX75027 sets.

use super::data::wrap;
use super::spread::{self, Bin, FrameView};

/// `Var(d) / sigma^2` for white noise: `1 + 1/4 + 1/4`.
pub const DIFFERENCE_VARIANCE: f64 = 1.5;

/// Factor on the median's standard error for the correlation of
/// neighbouring samples (module docs): 1.3, measured on seeded white
/// noise frames (`the_spatial_spread_recovers_a_seeded_law_and_its_error`:
/// the bins' scatter over 30 seeds is 1.30 times the independent-sample
/// figure).
pub const SD_INFLATION: f64 = 1.3;

/// Outer-difference limit of a smooth surface, in units of the range times
/// the pixel's angle: `2 tan(76 deg)`, a surface at up to 76 degrees
/// incidence (assumed: steeper surfaces are mostly mixed pixels).
pub const SMOOTH_SLOPE: f64 = 8.0;
/// The limit is at least this many standard deviations of the outer
/// difference from noise alone (`sqrt(2) sigma`, sigma from a first pass
/// over the bin without the cut), so that noisy pixels stay in (assumed:
/// 4 sd keeps all but 6e-5 of them).
pub const NOISE_STEPS: f64 = 4.0;

/// One frame with its size.
#[derive(Debug, Clone, Copy)]
pub struct Image<'a> {
    pub view: FrameView<'a>,
    pub width: usize,
    pub height: usize,
}

/// Which pixels of a frame count.
#[derive(Debug, Clone, Copy)]
pub struct Selection {
    pub gate_counts: f64,
    pub ambiguity_m: f64,
    /// The amplitude is taken as `A / r^exponent` (as in `spread`).
    pub amplitude_exponent: f64,
    /// The angle one pixel subtends (rad): pitch / focal length.
    pub pixel_angle_rad: f64,
    /// Columns `[from, to)` of the centre pixels (the whole width: `0..width`).
    pub columns: (usize, usize),
}

/// One sample: the centre pixel's (scaled) amplitude, `d` (m), the outer
/// difference (m) and the centre's range (m).
#[derive(Debug, Clone, Copy)]
pub struct Difference {
    pub amplitude: f64,
    pub d_m: f64,
    pub outer_m: f64,
    pub range_m: f64,
}

/// Every second difference of a frame, both directions, before the step
/// cut: row direction first, then column direction, each in pixel order.
pub fn differences(img: &Image, sel: &Selection) -> Vec<Difference> {
    let (w, h) = (img.width, img.height);
    let r = img.view.range;
    let a = img.view.amplitude;
    if w < 3 || h < 3 || r.len() != w * h || a.len() != w * h {
        return Vec::new();
    }
    let valid = |p: usize| {
        let (rr, aa) = (r[p] as f64, a[p] as f64);
        rr.is_finite() && aa.is_finite() && rr > 0.0 && rr < sel.ambiguity_m && aa > sel.gate_counts
    };
    let amb = sel.ambiguity_m;
    let mut out = Vec::new();
    let (c0, c1) = (sel.columns.0.max(1), sel.columns.1.min(w - 1));
    for (step, lo_i, hi_i, lo_j, hi_j) in [(1usize, 0usize, h, c0, c1), (w, 1, h - 1, sel.columns.0, sel.columns.1.min(w))] {
        for i in lo_i..hi_i {
            for j in lo_j..hi_j {
                let p = i * w + j;
                if !(valid(p) && valid(p - step) && valid(p + step)) {
                    continue;
                }
                let rc = r[p] as f64;
                let (dl, dr) = (wrap(r[p - step] as f64 - rc, amb), wrap(r[p + step] as f64 - rc, amb));
                let scale = if sel.amplitude_exponent != 0.0 { rc.powf(sel.amplitude_exponent) } else { 1.0 };
                out.push(Difference { amplitude: a[p] as f64 / scale, d_m: -(dl + dr) / 2.0, outer_m: dr - dl, range_m: rc });
            }
        }
    }
    out
}

/// The step limit of a sample (m): a smooth surface's outer difference
/// ([`SMOOTH_SLOPE`] `r` times the pixel angle), or [`NOISE_STEPS`] times
/// the outer difference's noise where that is larger.
pub fn step_limit(range_m: f64, pixel_angle_rad: f64, sigma_m: f64) -> f64 {
    (SMOOTH_SLOPE * range_m * pixel_angle_rad).max(NOISE_STEPS * std::f64::consts::SQRT_2 * sigma_m)
}

/// Values of `|d|` closer than this (m) are ties: the float32 rounding of
/// ranges of a few metres (3e-7 m at 2.5 m, three of them in `d`) is
/// under it, a millimetre grid's 0.5 mm step far above it.
pub const TIE_TOLERANCE_M: f64 = 2e-6;

/// The median of `v` (sorted ascending, non-negative, on a grid where
/// quantised) with ties (within `tol`) spread over their step (module
/// docs).
pub fn tied_median(v: &[f64], tol: f64) -> f64 {
    let n = v.len();
    if n == 0 {
        return f64::NAN;
    }
    let m = if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) };
    let eq = |x: f64| (x - m).abs() <= tol;
    let below = v.partition_point(|&x| x < m && !eq(x));
    let above = v.partition_point(|&x| x <= m || eq(x));
    let ties = above - below;
    if ties < 2 {
        return m;
    }
    let prev = if below > 0 { v[below - 1] } else { 0.0f64.min(m) };
    let next = if above < n { v[above] } else { m };
    let (lo, hi) = (m - 0.5 * (m - prev), m + 0.5 * (next - m));
    let frac = (0.5 * n as f64 - below as f64) / ties as f64;
    lo + frac * (hi - lo)
}

/// The bins of the samples of `images` (module docs), lowest amplitude
/// first.
pub fn bins(images: &[Image], sel: &Selection) -> Vec<Bin> {
    bins_of_differences(images.iter().flat_map(|img| differences(img, sel)).collect(), sel.pixel_angle_rad)
}

/// [`bins`] of samples already taken ([`differences`]); `pixel_angle_rad`
/// as in [`Selection`].
pub fn bins_of_differences(samples: Vec<Difference>, pixel_angle_rad: f64) -> Vec<Bin> {
    let mut by: std::collections::BTreeMap<i64, Vec<Difference>> = Default::default();
    for s in samples {
        if s.amplitude > 0.0 && s.d_m.is_finite() {
            by.entry(spread::bin_index(s.amplitude)).or_default().push(s);
        }
    }
    let m1 = spread::chi2_median(1.0);
    // f * m of chi2_1 at its median, for the median's standard error
    let fm = spread::chi2_pdf(m1, 1.0) * m1;
    let mut out = Vec::new();
    for (index, v) in by {
        // first pass: the bin's spread without the step cut
        let abs_sorted = |v: &[&Difference]| {
            let mut x: Vec<f64> = v.iter().map(|s| s.d_m.abs()).collect();
            x.sort_by(f64::total_cmp);
            x
        };
        let all: Vec<&Difference> = v.iter().collect();
        let sigma0 = (tied_median(&abs_sorted(&all), TIE_TOLERANCE_M).powi(2) / (DIFFERENCE_VARIANCE * m1)).sqrt();
        let kept: Vec<&Difference> = v.iter().filter(|s| s.outer_m.abs() <= step_limit(s.range_m, pixel_angle_rad, sigma0)).collect();
        let n = kept.len();
        if n < spread::MIN_BIN_PIXELS {
            continue;
        }
        let d = tied_median(&abs_sorted(&kept), TIE_TOLERANCE_M);
        let mut amp: Vec<f64> = kept.iter().map(|s| s.amplitude).collect();
        amp.sort_by(f64::total_cmp);
        let a = amp[n / 2];
        let sigma = d / (DIFFERENCE_VARIANCE * m1).sqrt();
        out.push(Bin { index, amplitude: a, pixels: n, sigma_m: sigma, log_sd: SD_INFLATION / (4.0 * (n as f64).sqrt() * fm) });
    }
    out
}

/// The rms (m) of a range map's deviation from its median over the
/// pixels where `keep` holds, and the rms of its pixel-to-pixel part (the
/// spread of its row second differences, as [`bins`] measures it, pooled
/// over amplitude): for a per-pixel offset map such as a camera's own
/// calibration.
pub fn map_spread(map: &[f64], width: usize, keep: impl Fn(usize) -> bool) -> (f64, f64) {
    let mut v: Vec<f64> = (0..map.len()).filter(|&p| keep(p) && map[p].is_finite()).map(|p| map[p]).collect();
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let med = v[v.len() / 2];
    let rms = (v.iter().map(|x| (x - med).powi(2)).sum::<f64>() / v.len() as f64).sqrt();
    let mut d: Vec<f64> = (1..map.len().saturating_sub(1))
        .filter(|&p| p % width != 0 && p % width != width - 1 && keep(p - 1) && keep(p) && keep(p + 1))
        .map(|p| (map[p] - 0.5 * (map[p - 1] + map[p + 1])).abs())
        .filter(|x| x.is_finite())
        .collect();
    d.sort_by(f64::total_cmp);
    let m1 = spread::chi2_median(1.0);
    (rms, (tied_median(&d, TIE_TOLERANCE_M).powi(2) / (DIFFERENCE_VARIANCE * m1)).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn normal(rng: &mut rand_pcg::Pcg64) -> f64 {
        let (u, v): (f64, f64) = (rng.random::<f64>().max(1e-300), rng.random());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }

    fn sel(w: usize) -> Selection {
        Selection { gate_counts: 1.0, ambiguity_m: 5.0, amplitude_exponent: 0.0, pixel_angle_rad: 2.5e-3, columns: (0, w) }
    }

    #[test]
    fn the_spatial_spread_recovers_a_seeded_law_and_its_error() {
        // A tilted plane (cancelled by the second difference) with white
        // noise sigma(A) = 0.5 m / A, amplitudes in stripes of 4 bins;
        // 30 seeds: unbiased, and the bins' scatter over seeds matches
        // log_sd with SD_INFLATION.
        let (w, h) = (200, 100);
        let law = |a: f64| 0.5 / a;
        let amp: Vec<f32> = (0..w * h).map(|p| (1000.0 * (0.2 * ((p % w) / 50) as f64).exp()) as f32).collect();
        let (mut devs, mut n_bins) = (Vec::new(), 0);
        for seed in 0..30u64 {
            let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
            let range: Vec<f32> = (0..w * h)
                .map(|p| {
                    let (i, j) = ((p / w) as f64, (p % w) as f64);
                    (1.5 + 1e-3 * i + 2e-3 * j + law(amp[p] as f64) * normal(&mut rng)) as f32
                })
                .collect();
            let img = Image { view: FrameView { range: &range, amplitude: &amp }, width: w, height: h };
            let b = bins(&[img], &sel(w));
            n_bins = b.len();
            for bin in &b {
                devs.push((bin.sigma_m / law(bin.amplitude)).ln() / bin.log_sd);
            }
        }
        // 4 stripes, the outer columns of the two edge stripes lose a few
        assert_eq!(n_bins, 4);
        let n = devs.len() as f64;
        let mean = devs.iter().sum::<f64>() / n;
        let var = devs.iter().map(|d| (d - mean) * (d - mean)).sum::<f64>() / (n - 1.0);
        // mean 0 within 3 standard errors (+0.1 for the float32 ranges and
        // the stripes' edges, where a neighbour's sigma is 20 % off),
        // variance 1 within 30 % (120 normalised deviations: the sample
        // variance's own sd is 13 %)
        assert!(mean.abs() < 3.0 / n.sqrt() + 0.1, "mean {mean}");
        assert!((var - 1.0).abs() < 0.3, "variance {var}");
    }

    #[test]
    fn jump_edges_do_not_count_and_ties_are_interpolated() {
        // Two planes 0.3 m apart, a jump down the middle, sigma 2 mm and
        // the range rounded to whole millimetres: the bin's sigma is the
        // noise with the rounding's variance (1 mm^2 / 12) added, within
        // 5 % (about 19 000 samples: the median's sd is about 2.5 %).
        let (w, h) = (120, 80);
        let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
        let amp = vec![500.0f32; w * h];
        let range: Vec<f32> = (0..w * h)
            .map(|p| {
                let base = if p % w < w / 2 { 1.0 } else { 1.3 };
                ((base + 0.002 * normal(&mut rng)) * 1e3).round() as f32 * 1e-3
            })
            .collect();
        let img = Image { view: FrameView { range: &range, amplitude: &amp }, width: w, height: h };
        let b = bins(&[img], &sel(w));
        assert_eq!(b.len(), 1);
        let expect = (0.002f64.powi(2) + 1e-6 / 12.0).sqrt();
        assert!((b[0].sigma_m / expect - 1.0).abs() < 0.05, "{} against {expect}", b[0].sigma_m);
        // the samples straddling the jump (2 per row) are cut
        let all = differences(&img, &sel(w)).len();
        assert_eq!(all - b[0].pixels, 2 * h);
        // tied median: 0, 1, 1, 1, 2 (grid 1): the ties span [0.5, 1.5],
        // 1.5 of 5 below the half-way point lie in it at 1.5 / 3
        assert!((tied_median(&[0.0, 1.0, 1.0, 1.0, 2.0], 1e-9) - 1.0).abs() < 1e-12);
        assert!((tied_median(&[0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 2.0, 3.0], 1e-9) - (0.5 + 2.0 / 4.0)).abs() < 1e-12);
        assert_eq!(tied_median(&[0.1, 0.2, 0.4], 1e-9), 0.2);
    }
}
