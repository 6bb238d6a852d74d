//! The temporal spread of range against amplitude: what several frames of
//! a static scene say about the camera's noise law, with no twin.
//!
//! The range noise law of a four-tap camera (the grasping paper section
//! II.A, its equation 1; `sim/src/sensor/noise.rs` for the form the sim
//! uses) gives the spread of one pixel's range over frames as a function
//! of its amplitude. Per pixel of a group of `n >= 2` frames with the same
//! pose, valid in every one of them:
//!
//! ```text
//! A   = mean amplitude over the group (counts)
//! s^2 = sum_k (d_k - mean d)^2 / (n - 1),  d_k = wrap(r_k - r_0)   (m^2)
//! u   = s^2 A^2 (n - 1) / median(chi2_{n-1})                        (m^2 counts^2)
//! ```
//!
//! `u` takes out the `1 / A^2` of the law so that pixels of one amplitude
//! bin can be pooled, and its factor makes the median of `u` over a bin an
//! unbiased estimate of `sigma^2 A^2` for normal noise. Bins are fixed in
//! `ln A`, [`BIN_WIDTH`] wide, the same for every recording, so that two
//! recordings and a simulation compare bin by bin. Per bin:
//!
//! ```text
//! sigma_bin = sqrt(median u) / median A
//! sd(ln sigma_bin) = 1 / (4 sqrt(N) f(m) m)   (the median's large-sample law,
//!                                              f, m: density and median of chi2_nu / nu)
//! ```
//!
//! The median, not the mean: mixed pixels at jump edges and pixels whose
//! range wraps between frames have spreads many times the law's, and a
//! real recording has them.

use super::data::wrap;
use serde::Serialize;

/// Width of an amplitude bin in `ln A` (a bin spans 22 %): narrow enough
/// that the law changes little across it (by 11 % at `1 / A`), wide enough
/// for thousands of pixels in a bin of a 176 x 144 frame (assumed).
pub const BIN_WIDTH: f64 = 0.2;
/// The fewest pixels a bin needs: `sd(ln sigma)` is then under 0.1 for
/// three degrees of freedom (assumed).
pub const MIN_BIN_PIXELS: usize = 30;

/// One frame's range (m) and amplitude (counts).
#[derive(Debug, Clone, Copy)]
pub struct FrameView<'a> {
    pub range: &'a [f32],
    pub amplitude: &'a [f32],
}

/// One pixel of one group: its mean amplitude, normalised spread `u` and
/// degrees of freedom.
#[derive(Debug, Clone, Copy)]
pub struct Sample {
    pub amplitude: f64,
    pub u: f64,
    pub dof: usize,
}

/// One amplitude bin.
#[derive(Debug, Clone, Serialize)]
pub struct Bin {
    /// Bin index: the bin spans `[exp(k w), exp((k + 1) w))` counts.
    pub index: i64,
    /// Median amplitude of its pixels (counts).
    pub amplitude: f64,
    pub pixels: usize,
    /// The spread at that amplitude (m).
    pub sigma_m: f64,
    /// Standard deviation of `ln sigma_m` from the sample size.
    pub log_sd: f64,
}

/// The samples of one group of frames of the same pose: every pixel valid
/// in each frame (finite range in `(0, ambiguity)`, amplitude above
/// `gate_counts`).
pub fn group_samples(frames: &[FrameView], gate_counts: f64, ambiguity_m: f64) -> Vec<Sample> {
    group_samples_scaled(frames, gate_counts, ambiguity_m, 0.0)
}

/// [`group_samples`] with the amplitude of each sample divided by
/// `range^exponent` (m): an export whose amplitude is distance-compensated
/// (multiplied by `r^2`, as MESA's grey-scale conversion does) has the
/// sensor's amplitude back with exponent 2. The gate applies to the
/// amplitude as given.
pub fn group_samples_scaled(frames: &[FrameView], gate_counts: f64, ambiguity_m: f64, exponent: f64) -> Vec<Sample> {
    let n = frames.len();
    if n < 2 {
        return Vec::new();
    }
    let px = frames[0].range.len();
    let dof = n - 1;
    let norm = dof as f64 / chi2_median(dof as f64);
    let mut out = Vec::new();
    'pixel: for p in 0..px {
        let (mut sa, mut sd, mut sdd) = (0.0, 0.0, 0.0);
        let r0 = frames[0].range[p] as f64;
        for f in frames {
            let (r, a) = (f.range[p] as f64, f.amplitude[p] as f64);
            if !(r.is_finite() && a.is_finite() && r > 0.0 && r < ambiguity_m && a > gate_counts) {
                continue 'pixel;
            }
            let d = wrap(r - r0, ambiguity_m);
            sa += a;
            sd += d;
            sdd += d * d;
        }
        let mean_r = r0 + sd / n as f64;
        let a = sa / n as f64 / if exponent != 0.0 { mean_r.powf(exponent) } else { 1.0 };
        let s2 = ((sdd - sd * sd / n as f64) / dof as f64).max(0.0);
        out.push(Sample { amplitude: a, u: s2 * a * a * norm, dof });
    }
    out
}

/// The bin index of amplitude `a`.
pub fn bin_index(a: f64) -> i64 {
    (a.ln() / BIN_WIDTH).floor() as i64
}

/// Pools samples into amplitude bins ([`MIN_BIN_PIXELS`] at least),
/// lowest amplitude first.
pub fn bins(samples: &[Sample]) -> Vec<Bin> {
    let mut by: std::collections::BTreeMap<i64, Vec<Sample>> = Default::default();
    for s in samples {
        if s.amplitude > 0.0 && s.u.is_finite() {
            by.entry(bin_index(s.amplitude)).or_default().push(*s);
        }
    }
    let mut out = Vec::new();
    for (index, mut v) in by {
        if v.len() < MIN_BIN_PIXELS {
            continue;
        }
        let n = v.len();
        v.sort_by(|a, b| a.u.total_cmp(&b.u));
        let u = median_sorted(&v.iter().map(|s| s.u).collect::<Vec<_>>());
        let mut amp: Vec<f64> = v.iter().map(|s| s.amplitude).collect();
        amp.sort_by(f64::total_cmp);
        let a = median_sorted(&amp);
        let mut dofs: Vec<usize> = v.iter().map(|s| s.dof).collect();
        dofs.sort_unstable();
        let nu = dofs[n / 2] as f64;
        let m = chi2_median(nu);
        // f * m is the same for chi2_nu and chi2_nu / nu
        let fm = chi2_pdf(m, nu) * m;
        out.push(Bin { index, amplitude: a, pixels: n, sigma_m: u.sqrt() / a, log_sd: 1.0 / (4.0 * (n as f64).sqrt() * fm) });
    }
    out
}

fn median_sorted(v: &[f64]) -> f64 {
    let n = v.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
}

/// The samples of every group of at least two frames; `frames(i)` gives
/// frame `i`.
pub fn samples_of<'a>(
    groups: &[Vec<usize>],
    frames: impl Fn(usize) -> FrameView<'a>,
    gate_counts: f64,
    ambiguity_m: f64,
    exponent: f64,
) -> Vec<Sample> {
    groups
        .iter()
        .filter(|g| g.len() >= 2)
        .flat_map(|g| {
            let views: Vec<FrameView> = g.iter().map(|&i| frames(i)).collect();
            group_samples_scaled(&views, gate_counts, ambiguity_m, exponent)
        })
        .collect()
}

/// Range bands (m) of [`range_dependence`].
pub const RANGE_BANDS_M: [f64; 5] = [0.0, 1.5, 2.5, 3.5, f64::INFINITY];

/// How much the spread at one amplitude still depends on range: the
/// weighted variance of `ln sigma` between the range bands of each
/// amplitude bin, pooled over bins (0 when the amplitude alone sets the
/// spread, as the noise law says). `ranges[i]` is the mean range of
/// `samples[i]`.
pub fn range_dependence(samples: &[Sample], ranges: &[f64]) -> f64 {
    let mut by: std::collections::BTreeMap<(i64, usize), Vec<Sample>> = Default::default();
    for (s, r) in samples.iter().zip(ranges) {
        if s.amplitude > 0.0 {
            let band = RANGE_BANDS_M.iter().rposition(|b| r >= b).unwrap_or(0);
            by.entry((bin_index(s.amplitude), band)).or_default().push(*s);
        }
    }
    let mut per_bin: std::collections::BTreeMap<i64, Vec<(f64, f64)>> = Default::default();
    for ((k, _), v) in by {
        for b in bins(&v) {
            per_bin.entry(k).or_default().push((b.sigma_m.ln(), 1.0 / (b.log_sd * b.log_sd)));
        }
    }
    let (mut s, mut sw) = (0.0, 0.0);
    for v in per_bin.values().filter(|v| v.len() >= 2) {
        let w: f64 = v.iter().map(|x| x.1).sum();
        let m = v.iter().map(|x| x.0 * x.1).sum::<f64>() / w;
        for (x, wx) in v {
            s += wx * (x - m).powi(2);
            sw += wx;
        }
    }
    if sw > 0.0 { s / sw } else { f64::NAN }
}

/// The mean range of each pixel of a group valid in every frame, in the
/// order of [`group_samples`].
pub fn group_ranges(frames: &[FrameView], gate_counts: f64, ambiguity_m: f64) -> Vec<f64> {
    let px = frames.first().map_or(0, |f| f.range.len());
    (0..px)
        .filter_map(|p| {
            let ok = frames.iter().all(|f| {
                let (r, a) = (f.range[p] as f64, f.amplitude[p] as f64);
                r.is_finite() && a.is_finite() && r > 0.0 && r < ambiguity_m && a > gate_counts
            });
            let r0 = frames[0].range[p] as f64;
            let mean = r0 + frames.iter().map(|f| wrap(f.range[p] as f64 - r0, ambiguity_m)).sum::<f64>() / frames.len() as f64;
            (ok && frames.len() >= 2).then_some(mean)
        })
        .collect()
}

/// `ln Gamma(x)`, x > 0 (Lanczos, g = 7, 9 terms; relative error under
/// 1e-13).
pub fn ln_gamma(x: f64) -> f64 {
    const G: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = G[0];
    let t = x + 7.5;
    for (i, g) in G.iter().enumerate().skip(1) {
        a += g / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// The regularised lower incomplete gamma function `P(a, x)` by its series
/// (x below about 50; enough for the chi2 medians used here).
fn gamma_p(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    let (mut term, mut sum) = (1.0 / a, 1.0 / a);
    for n in 1..2000 {
        term *= x / (a + n as f64);
        sum += term;
        if term < sum * 1e-16 {
            break;
        }
    }
    (sum.ln() - x + a * x.ln() - ln_gamma(a)).exp().min(1.0)
}

/// Density of chi2 with `nu` degrees of freedom at `x`.
pub fn chi2_pdf(x: f64, nu: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    let k = 0.5 * nu;
    ((k - 1.0) * x.ln() - 0.5 * x - k * 2f64.ln() - ln_gamma(k)).exp()
}

/// Median of chi2 with `nu` degrees of freedom (bisection on the CDF).
pub fn chi2_median(nu: f64) -> f64 {
    let (mut lo, mut hi) = (0.0, nu + 10.0);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if gamma_p(0.5 * nu, 0.5 * mid) < 0.5 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// A standard normal draw (Box-Muller).
    fn normal(rng: &mut rand_pcg::Pcg64) -> f64 {
        let (u, v): (f64, f64) = (rng.random::<f64>().max(1e-300), rng.random());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }

    #[test]
    fn chi2_medians_match_tables() {
        // Tabulated medians of chi2 (Abramowitz and Stegun 26.4), to the
        // table's 4 digits.
        for (nu, m) in [(1.0, 0.4549), (2.0, 1.3863), (3.0, 2.3660), (10.0, 9.3418)] {
            assert!((chi2_median(nu) - m).abs() < 1e-4, "{nu}: {}", chi2_median(nu));
        }
        // Gamma(5) = 24
        assert!((ln_gamma(5.0) - 24f64.ln()).abs() < 1e-12);
    }

    #[test]
    fn the_bin_spread_recovers_a_seeded_law_and_its_error() {
        // sigma(A) = 0.5 m / A over 30 seeds of 4-frame groups: the bin
        // estimate is unbiased, and its scatter over seeds matches
        // log_sd.
        let law = |a: f64| 0.5 / a;
        let mut devs = Vec::new();
        let mut sds = Vec::new();
        for seed in 0..30u64 {
            let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
            let px = 4000;
            let amp: Vec<f32> = (0..px).map(|p| 1000.0 + (p % 100) as f32).collect();
            let frames: Vec<Vec<f32>> = (0..4)
                .map(|_| {
                    amp.iter()
                        .map(|&a| {
                            let z = normal(&mut rng);
                            (2.0 + law(a as f64) * z) as f32
                        })
                        .collect()
                })
                .collect();
            let views: Vec<FrameView> = frames.iter().map(|r| FrameView { range: r, amplitude: &amp }).collect();
            let b = bins(&group_samples(&views, 10.0, 5.0));
            let total: usize = b.iter().map(|b| b.pixels).sum();
            assert_eq!(total, px);
            for bin in &b {
                devs.push((bin.sigma_m / law(bin.amplitude)).ln() / bin.log_sd);
                sds.push(bin.log_sd);
            }
        }
        let n = devs.len() as f64;
        let mean = devs.iter().sum::<f64>() / n;
        let var = devs.iter().map(|d| (d - mean) * (d - mean)).sum::<f64>() / (n - 1.0);
        // normalised deviations: mean 0 within 3 standard errors (the
        // float32 ranges add a little), variance 1 within 35 % (n about 60)
        assert!(mean.abs() < 3.0 / n.sqrt() + 0.1, "mean {mean}");
        assert!((var - 1.0).abs() < 0.35, "variance {var}");
    }
}
