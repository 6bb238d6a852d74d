//! The four correlation samples (taps) of a pixel and their demodulation.
//!
//! A lock-in pixel correlates the received light with the reference signal
//! at four phase offsets `theta_k = k * pi / 2`. With `B` the tap offset and
//! `A` the correlation amplitude (electrons, see
//! [`super::radiometry`]) and `phi` the phase of the received phasor
//! (`C = |C| exp(-i phi)`, [`super::phase_of`]), the mean of tap `k` is
//!
//! ```text
//! mu_k = B + A * g(phi - theta_k)
//! g(psi) = cos(psi) + h3 cos(3 psi) + h5 cos(5 psi) + h7 cos(7 psi)
//! ```
//!
//! `g` is the correlation waveform: a pure sinusoid (`h = 0`) or with the
//! odd harmonics that square-ish LED and reference waveforms give (a square
//! emitter correlated with a square reference gives a triangle:
//! `h_n = 1 / n^2`). Demodulation (as the camera does it):
//!
//! ```text
//! X = N0 - N2,  Y = N1 - N3
//! phase = atan2(Y, X) mod 2 pi,   amplitude = hypot(X, Y) / 2,
//! offset = (N0 + N1 + N2 + N3) / 4,   range = c phase / (4 pi f)
//! ```
//!
//! so range wraps at the ambiguity range `c / (2 f)`.
//!
//! Wiggling: with four taps harmonic `n` aliases onto the fundamental:
//! `X + i Y = 2 A [e^{i phi} + h3 e^{-3 i phi} + h5 e^{5 i phi} +
//! h7 e^{-7 i phi}]`, so the measured phase is
//! `phi + arg(1 + h3 e^{-4 i phi} + h5 e^{4 i phi} + h7 e^{-8 i phi})`: an
//! error periodic in `phi` with period `pi / 2`, i.e. in range with period
//! `c / (8 f)` (a quarter of the ambiguity range). With one harmonic its
//! peak is exactly `asin(h) * c / (4 pi f)`; for small weights the
//! `sin(4 phi)` term has amplitude `|h5 - h3| * c / (4 pi f)`.
//! The harmonics are applied to each pixel's resultant phasor, which is
//! exact for a single light path; for a sum of paths (multipath, PSF
//! scattering, mixed pixels) it is an approximation, since harmonic `n` of
//! each path would carry phase `n phi_path`.

use serde::{Deserialize, Serialize};
use tofpipe_core::tomldoc::Limit;

/// Odd harmonics of the correlation waveform (weights relative to the
/// fundamental).
///
/// | key | unit | default | source |
/// |---|---|---|---|
/// | `enabled` | | false | |
/// | `h3` | | 0.0 | weight of the 3rd harmonic |
/// | `h5` | | 0.0 | weight of the 5th harmonic |
/// | `h7` | | 0.0 | weight of the 7th harmonic |
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Wiggling {
    pub enabled: bool,
    pub h3: f64,
    pub h5: f64,
    pub h7: f64,
}

impl Wiggling {
    /// The range of every number of this table (checked with the rest of
    /// the profile, [`crate::profile::CameraProfile::parse`]).
    pub const LIMITS: &[Limit] = &[
        Limit::new("sensor.wiggling.h3", -0.5, 0.5, ""),
        Limit::new("sensor.wiggling.h5", -0.5, 0.5, ""),
        Limit::new("sensor.wiggling.h7", -0.5, 0.5, ""),
    ];

    /// The harmonic weights `[h3, h5, h7]` in use (zeros when off).
    pub fn weights(&self) -> [f64; 3] {
        if self.enabled { [self.h3, self.h5, self.h7] } else { [0.0; 3] }
    }
}

/// Mean electrons of the four taps, `B + A g(phi - k pi / 2)`, clamped at 0
/// (a waveform with large harmonics and full contrast could dip below
/// zero; light cannot).
///
/// `cs = (cos phi, sin phi)`; harmonics are evaluated from powers of
/// `e^{i phi}`, so no trigonometric call is needed here. Every harmonic is
/// odd, so tap 2 mirrors tap 0 and tap 3 mirrors tap 1 about `B`.
#[inline]
pub fn tap_means(b: f64, a: f64, cs: (f64, f64), h: &[f64; 3]) -> [f64; 4] {
    let (c1, s1) = cs;
    // cos(n (phi - k pi/2)) = Re(e^{i n phi} (-i)^{n k}); (-i)^m cycles
    // 1, -i, -1, i, giving cn, sn, -cn, -sn. For n = 3 and 7, n k mod 4
    // runs 0, 3, 2, 1 (cn, -sn, -cn, sn); for n = 5 it runs 0, 1, 2, 3.
    let (mut ge, mut go) = (c1, s1); // g0 = ge, g1 = go, g2 = -ge, g3 = -go
    if h[0] != 0.0 || h[1] != 0.0 || h[2] != 0.0 {
        let (c2, s2) = (c1 * c1 - s1 * s1, 2.0 * c1 * s1);
        let (c3, s3) = (c1 * c2 - s1 * s2, s1 * c2 + c1 * s2);
        let (c5, s5) = (c3 * c2 - s3 * s2, s3 * c2 + c3 * s2);
        let (c7, s7) = (c5 * c2 - s5 * s2, s5 * c2 + c5 * s2);
        ge += h[0] * c3 + h[1] * c5 + h[2] * c7;
        go += -h[0] * s3 + h[1] * s5 - h[2] * s7;
    }
    [(b + a * ge).max(0.0), (b + a * go).max(0.0), (b - a * ge).max(0.0), (b - a * go).max(0.0)]
}

/// Phase (radians in `[0, 2 pi)`), amplitude and offset from four taps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Demodulated {
    pub phase: f64,
    pub amplitude: f64,
    pub offset: f64,
}

/// Four-tap demodulation (module docs).
#[inline]
pub fn demodulate(t: [f64; 4]) -> Demodulated {
    let x = t[0] - t[2];
    let y = t[1] - t[3];
    Demodulated {
        phase: super::wrap_phase(super::trig::atan2(y, x)),
        amplitude: 0.5 * (x * x + y * y).sqrt(),
        offset: 0.25 * (t[0] + t[1] + t[2] + t[3]),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use std::f64::consts::TAU;

    #[test]
    fn taps_of_a_pure_sinusoid_demodulate_exactly() {
        for seed in 0..200u64 {
            let mut r = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
            let phi = r.random::<f64>() * TAU;
            let a = r.random::<f64>() * 100.0;
            let b = a + r.random::<f64>() * 100.0;
            let d = demodulate(tap_means(b, a, (phi.cos(), phi.sin()), &[0.0; 3]));
            let dphi = (d.phase - phi + TAU / 2.0).rem_euclid(TAU) - TAU / 2.0;
            // rounding of the taps and of atan2
            assert!(dphi.abs() < 3e-10, "{seed}: {dphi}");
            assert!((d.amplitude - a).abs() < 1e-10 && (d.offset - b).abs() < 1e-10);
        }
    }

    #[test]
    fn harmonics_match_direct_cosines() {
        // Independent: evaluate g(phi - k pi/2) with library cosines.
        let h = [0.11, -0.04, 0.02];
        for i in 0..100 {
            let phi = i as f64 * 0.0731;
            let t = tap_means(5.0, 2.0, (phi.cos(), phi.sin()), &h);
            for (k, tk) in t.iter().enumerate() {
                let psi = phi - k as f64 * TAU / 4.0;
                let g = psi.cos() + h[0] * (3.0 * psi).cos() + h[1] * (5.0 * psi).cos() + h[2] * (7.0 * psi).cos();
                assert!((tk - (5.0 + 2.0 * g)).abs() < 1e-12, "{i} {k}");
            }
        }
    }
}
