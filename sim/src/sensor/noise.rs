//! Temporal noise, full-well saturation and the ADC, all per tap in
//! electrons (the grasping paper section II.A: "noise (thermal, electronic, photon
//! shot)"; its equation 1 is the resulting range noise law).
//!
//! Per tap `k` with mean `mu_k` electrons ([`super::taps`]):
//!
//! ```text
//! N_k = Poisson(mu_k) + Normal(0, read_noise_e)      (noise)
//! N_k = min(N_k, full_well_e)                        (saturation)
//! counts_k = clamp(round(N_k / e_per_count), 0, 2^bits - 1)  (quantization)
//! ```
//!
//! Range noise law of this tap model: with `x = N0 - N2`, `y = N1 - N3`,
//! `Var x = Var y = 2 (B + s^2)` (shot noise of two taps whose means add to
//! `2B`, plus read noise `s` and ADC step `q` as `s^2 = read^2 + q^2 / 12`,
//! q in electrons), and `phase = atan2(y, x)`:
//! `Var(phase) = (y^2 Var x + x^2 Var y) / (x^2 + y^2)^2 = 2 (B + s^2) / (4 A^2)`,
//! so
//!
//! ```text
//! sigma_d = c / (4 pi f) * sqrt(B + s^2) / (sqrt(2) A)
//!         = (d_max / sqrt(8)) * sqrt(B + s^2) / (2 A) * (2 / pi)
//! ```
//!
//! with `A` the demodulated amplitude and `B` the offset of one tap, in
//! electrons, and `d_max = c / (2 f)`. The grasping paper eq. 1 (Lange's law) has
//! the constant `pi / 2` larger: it holds as written when its `A` is the
//! modulation amplitude of the light collected in a tap window, which a
//! 50 % duty sampling window turns into the tap amplitude `(2 / pi) A`.
//! See `sim/SENSOR.md`.
//!
//! Random draws: one PCG stream per pixel, seeded by a mix of the run's
//! seed, the frame index and the pixel index, so any pixel of any frame can
//! be reproduced alone and the same inputs give the same bytes.

use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};
use tofpipe_core::tomldoc::Limit;

/// Photon shot noise and read noise.
///
/// | key | unit | default | source |
/// |---|---|---|---|
/// | `enabled` | | false | |
/// | `shot` | | true | photon shot noise (Poisson in the electrons of each tap) |
/// | `read_noise_e` | e- rms per tap | 0.0 | read-out (kTC, amplifier) noise |
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Noise {
    pub enabled: bool,
    pub shot: bool,
    pub read_noise_e: f64,
}

impl Default for Noise {
    fn default() -> Self {
        Noise { enabled: false, shot: true, read_noise_e: 0.0 }
    }
}

impl Noise {
    /// The range of every number of this table (checked with the rest of
    /// the profile, [`crate::profile::CameraProfile::parse`]).
    pub const LIMITS: &[Limit] = &[Limit::new("sensor.noise.read_noise_e", 0.0, 1000000.0, "e-")];
}

/// Full-well saturation of each tap's storage site.
///
/// | key | unit | default | source |
/// |---|---|---|---|
/// | `enabled` | | false | |
/// | `full_well_e` | e- per tap | 200000 | |
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Saturation {
    pub enabled: bool,
    pub full_well_e: f64,
}

impl Default for Saturation {
    fn default() -> Self {
        Saturation { enabled: false, full_well_e: 200_000.0 }
    }
}

impl Saturation {
    /// The range of every number of this table (checked with the rest of
    /// the profile, [`crate::profile::CameraProfile::parse`]).
    pub const LIMITS: &[Limit] = &[Limit::new("sensor.saturation.full_well_e", 1.0, 1000000000.0, "e-")];
}

/// ADC quantisation of the taps: round to counts, clip at `2^bits - 1`
/// (a tap at the top code is flagged saturated).
///
/// | key | unit | default | source |
/// |---|---|---|---|
/// | `enabled` | | false | |
/// | `bits` | bits | 16 | |
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Quantization {
    pub enabled: bool,
    pub bits: u32,
}

impl Default for Quantization {
    fn default() -> Self {
        Quantization { enabled: false, bits: 16 }
    }
}

impl Quantization {
    /// The range of every number of this table (checked with the rest of
    /// the profile, [`crate::profile::CameraProfile::parse`]).
    pub const LIMITS: &[Limit] = &[Limit::new("sensor.quantization.bits", 1.0, 24.0, "bits")];

    /// The top ADC code.
    pub fn max_code(&self) -> f64 {
        ((1u64 << self.bits) - 1) as f64
    }
}

fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The random stream of one pixel of one frame.
pub fn pixel_rng(seed: u64, frame_index: u64, pixel: u64) -> Pcg64Mcg {
    let a = splitmix64(seed);
    let b = splitmix64(a ^ frame_index);
    let c = splitmix64(b ^ pixel);
    let d = splitmix64(c ^ 0x5EED_F7AB_5EED_F7AB);
    Pcg64Mcg::new(((c as u128) << 64) | d as u128)
}

/// A stream seeded by one number (fixed patterns).
pub fn seeded_rng(seed: u64) -> Pcg64Mcg {
    Pcg64Mcg::seed_from_u64(splitmix64(seed))
}

/// A standard normal draw.
#[inline]
pub fn normal<R: Rng>(rng: &mut R) -> f64 {
    rng.sample(StandardNormal)
}

/// Means below this are drawn from the exact Poisson law (Knuth's
/// product of uniforms); at and above it from the normal law with the same
/// mean and variance (skewness `1 / sqrt(mu) <= 0.18`, and the range noise
/// depends only on the variance).
pub const POISSON_EXACT_BELOW: f64 = 30.0;

/// A photon-count draw of mean `mu` electrons.
#[inline]
pub fn shot<R: Rng>(rng: &mut R, mu: f64) -> f64 {
    if mu <= 0.0 {
        return 0.0;
    }
    if mu < POISSON_EXACT_BELOW {
        let l = (-mu).exp();
        let mut k = 0u32;
        let mut p = 1.0f64;
        loop {
            p *= rng.random::<f64>();
            if p <= l {
                return k as f64;
            }
            k += 1;
        }
    }
    mu + mu.sqrt() * normal(rng)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn moments(mu: f64, n: usize) -> (f64, f64) {
        let mut r = seeded_rng(7);
        let xs: Vec<f64> = (0..n).map(|_| shot(&mut r, mu)).collect();
        let m = xs.iter().sum::<f64>() / n as f64;
        let v = xs.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1) as f64;
        (m, v)
    }

    #[test]
    fn shot_noise_has_poisson_mean_and_variance() {
        // Poisson: mean = variance = mu, on both sides of the switch to the
        // normal approximation. n = 200000: standard error of the mean
        // sqrt(mu/n), of the variance about mu*sqrt(2/n) = 0.3 % of mu;
        // tolerance 2 % of mu is over 6 standard errors.
        for mu in [0.5, 4.0, 29.0, 31.0, 1000.0] {
            let (m, v) = moments(mu, 200_000);
            assert!((m - mu).abs() < 0.02 * mu.max(1.0), "{mu}: mean {m}");
            assert!((v - mu).abs() < 0.02 * mu.max(1.0), "{mu}: var {v}");
        }
    }

    #[test]
    fn pixel_streams_differ_by_seed_frame_and_pixel() {
        let first = |s, f, p| pixel_rng(s, f, p).random::<u64>();
        let base = first(1, 2, 3);
        assert_eq!(base, first(1, 2, 3));
        assert_ne!(base, first(2, 2, 3));
        assert_ne!(base, first(1, 3, 3));
        assert_ne!(base, first(1, 2, 4));
        // swapping frame and pixel index must not give the same stream
        assert_ne!(first(1, 2, 3), first(1, 3, 2));
    }
}
