//! Statistics of the range-error images: quantiles, means, the jackknife
//! (bias-corrected) region mean and the per-pixel noise of one pass.

use super::range_error::ErrorImages;

pub(super) fn quantile(mut v: Vec<f64>, q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

pub(super) fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

fn std_err(v: &[f64]) -> f64 {
    let n = v.len() as f64;
    if n < 2.0 {
        return f64::NAN;
    }
    let m = mean(v);
    (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0) / n).sqrt()
}

/// A region mean of the range error from K passes.
///
/// The range error of a pixel is a nonlinear function (the phase) of its
/// phasor estimate, so the mean over pixels of the range error of a noisy
/// estimate is biased: by O(1/N) at N samples per pixel once the estimate
/// is well converged, and by far more while rare, bright contributions are
/// still missing from most pixels (Mitsuba's BSDF sampling seen from far
/// surfaces: the wall next to the camera, lit hundreds of times brighter,
/// is found by few samples). The plain mean is therefore corrected by the
/// jackknife over the passes: `K m - (K - 1) mean_k m_(-k)`, with `m_(-k)`
/// the region mean of the estimate without pass k; its standard error is
/// the jackknife's `sqrt((K - 1) / K sum_k (m_(-k) - mean)^2)`, and the
/// correction itself (`bias`) is reported: where it is not small, the
/// estimate has not reached the O(1/N) regime and needs more samples.
#[derive(Debug, Clone, Copy)]
pub(super) struct RegionStat {
    /// Jackknife (bias-corrected) mean.
    pub(super) mean: f64,
    pub(super) se: f64,
    /// Plain mean minus the corrected one.
    pub(super) bias: f64,
    /// Plain mean and the standard error of the per-pass means (the figure
    /// reported before the correction; it ignores the bias).
    pub(super) plain: f64,
    pub(super) plain_se: f64,
}

pub(super) fn region_stat(e: &ErrorImages, px: &[usize]) -> RegionStat {
    let m = |img: &[f64]| px.iter().map(|&i| img[i]).sum::<f64>() / px.len() as f64;
    let plain = m(&e.all);
    let means: Vec<f64> = e.per_pass.iter().map(|v| m(v)).collect();
    let loo: Vec<f64> = e.leave_one_out.iter().map(|v| m(v)).collect();
    let k = loo.len() as f64;
    if k < 2.0 {
        return RegionStat { mean: plain, se: f64::NAN, bias: 0.0, plain, plain_se: f64::NAN };
    }
    let lm = mean(&loo);
    let jack = k * plain - (k - 1.0) * lm;
    let se = ((k - 1.0) / k * loo.iter().map(|x| (x - lm).powi(2)).sum::<f64>()).sqrt();
    RegionStat { mean: jack, se, bias: plain - jack, plain, plain_se: std_err(&means) }
}

/// Median over `px` of the per-pixel standard deviation of one pass.
pub(super) fn per_pass_pixel_noise(per_pass: &[Vec<f64>], px: &[usize]) -> f64 {
    let k = per_pass.len() as f64;
    if k < 2.0 {
        return f64::NAN;
    }
    let sd: Vec<f64> = px
        .iter()
        .map(|&i| {
            let m = per_pass.iter().map(|e| e[i]).sum::<f64>() / k;
            (per_pass.iter().map(|e| (e[i] - m).powi(2)).sum::<f64>() / (k - 1.0)).sqrt()
        })
        .collect();
    quantile(sd, 0.5)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::crosscheck::images::Passes;
    use tofpipe_sim::profile::C;

    /// The range error is the phase of a noisy phasor: averaged over
    /// pixels, noise along a direction where the phase curves biases it
    /// (here by about -7 mm with 8 passes). The jackknife over the passes
    /// removes the O(1/N) part; its standard error matches the spread.
    #[test]
    fn jackknife_removes_the_bias_of_the_phase_of_a_noisy_phasor() {
        let (n, k, f) = (20_000, 8, 20e6);
        // splitmix64: uniforms in [0, 1).
        let mut state = 7u64;
        let mut uniform = || {
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            (z ^ (z >> 31)) as f64 / 2f64.powi(64)
        };
        // True phasor 1 at phase 0 (range 0), noise t (1 + i) / sqrt 2 per
        // pass, t uniform with standard deviation a: the phase of the mean
        // is t/sqrt2 - t^2/2 + ..., so its mean is biased by -a^2 / (2 k).
        let a: f64 = 0.3;
        let mut p = Passes { spp_per_pass: 1, ..Default::default() };
        for _ in 0..k {
            let t: Vec<f64> = (0..n).map(|_| a * 3f64.sqrt() * (2.0 * uniform() - 1.0)).collect();
            p.re.push(t.iter().map(|t| 1.0 + t / 2f64.sqrt()).collect());
            // Phase convention: C = a exp(-i phi); a positive phase is a
            // negative imaginary part.
            p.im.push(t.iter().map(|t| -t / 2f64.sqrt()).collect());
        }
        let e = ErrorImages::new(&p, &vec![0.0; n], f);
        let px: Vec<usize> = (0..n).collect();
        let st = region_stat(&e, &px);
        let to_m = C / (4.0 * std::f64::consts::PI * f);
        let expected_bias = -a * a / (2.0 * k as f64) * to_m;
        eprintln!(
            "plain {:.2} mm, corrected {:.2} +- {:.2} mm, expected bias {:.2} mm",
            st.plain * 1e3,
            st.mean * 1e3,
            st.se * 1e3,
            expected_bias * 1e3
        );
        assert!((st.plain - expected_bias).abs() < 0.2 * expected_bias.abs(), "plain {} vs {expected_bias}", st.plain);
        // Residual after the correction: O(1/k^2) plus the noise of the
        // mean (se, ~0.6 mm here).
        assert!(st.mean.abs() < 0.15 * expected_bias.abs() + 3.0 * st.se, "corrected {} (se {})", st.mean, st.se);
        assert!((st.bias - st.plain + st.mean).abs() < 1e-15);
        // The standard error of the region mean: per-pixel phase noise
        // a / sqrt(2 k) over sqrt(n) pixels.
        let se = a / (2.0 * k as f64).sqrt() / (n as f64).sqrt() * to_m;
        assert!((st.se / se - 1.0).abs() < 0.6, "se {} vs {se}", st.se);
    }
}
