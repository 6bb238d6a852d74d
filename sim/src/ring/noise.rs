//! The read-out of the laser and texture cameras: electrons -> counts.
//! A pixel collecting `e` electrons (its radiance times the channel's
//! `electrons_per_radiance`) reads
//!
//! `counts = (e + sqrt(e) N1 + read_noise_e N2) / electrons_per_count`,
//!
//! with `N1`, `N2` independent standard normal draws (shot noise as the
//! Gaussian limit of the Poisson law, assumed adequate above a few
//! electrons; read noise white and Gaussian: assumed), then rounded to a
//! whole count and clipped to `[0, 2^bits - 1]` (quantisation and
//! saturation). Each pixel of each frame and channel draws from its own
//! stream ([`crate::sensor::noise::pixel_rng`]): the same seed gives the
//! same bytes whatever the thread count.

use super::profile::RingNoise;
use crate::sensor::noise::{normal, pixel_rng};
use rayon::prelude::*;

/// Converts electrons to counts in place of a new vector. `stream` keys the
/// random streams (frame index and channel).
pub fn read_out(electrons: &[f64], noise: &RingNoise, seed: u64, stream: u64) -> Vec<f32> {
    let fs = noise.full_scale();
    electrons
        .par_iter()
        .enumerate()
        .map(|(i, &e)| {
            let mut v = e.max(0.0);
            if noise.enabled {
                let mut rng = pixel_rng(seed, stream, i as u64);
                v += v.sqrt() * normal(&mut rng) + noise.read_noise_e * normal(&mut rng);
            }
            let mut c = v / noise.electrons_per_count;
            if noise.quantise {
                c = c.round().clamp(0.0, fs);
            }
            c as f32
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn noise(enabled: bool) -> RingNoise {
        RingNoise { enabled, quantise: true, bits: 8, electrons_per_count: 40.0, read_noise_e: 10.0 }
    }

    #[test]
    fn quantises_saturates_and_scales() {
        let c = read_out(&[0.0, 39.0, 41.0, 4000.0, 1e9, -5.0], &noise(false), 0, 0);
        assert_eq!(c, vec![0.0, 1.0, 1.0, 100.0, 255.0, 0.0]);
    }

    #[test]
    fn noise_has_the_shot_and_read_variance() {
        // 4000 e-: variance 4000 + 100 e-^2 = 2.5625 counts^2 (before rounding,
        // which adds 1/12). Over 20 000 pixels the sample variance has a
        // relative standard error of sqrt(2 / 20000) = 1 %; 5 % allowed.
        for seed in 0..3u64 {
            let n = 20_000;
            let mut nz = noise(true);
            nz.quantise = false;
            let c = read_out(&vec![4000.0; n], &nz, seed, 7);
            let mean = c.iter().map(|&v| v as f64).sum::<f64>() / n as f64;
            let var = c.iter().map(|&v| (v as f64 - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
            // Mean: standard error sqrt(2.5625 / 20000) = 0.011 counts; 0.05 allowed.
            assert!((mean - 100.0).abs() < 0.05, "{mean}");
            assert!((var / 2.5625 - 1.0).abs() < 0.05, "{var}");
        }
        let a = read_out(&[4000.0; 16], &noise(true), 1, 0);
        assert_eq!(a, read_out(&[4000.0; 16], &noise(true), 1, 0));
        assert_ne!(a, read_out(&[4000.0; 16], &noise(true), 2, 0));
        assert_ne!(a, read_out(&[4000.0; 16], &noise(true), 1, 1));
    }
}
