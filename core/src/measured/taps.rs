//! Four-tap continuous-wave demodulation of measured data: phase,
//! amplitude and offset of four correlation samples ("taps") a quarter
//! period apart, and range from phase.
//!
//! With `A0`, `A90`, `A180`, `A270` the taps sampled at those phases
//! (degrees) of the modulation period:
//!
//! ```text
//! phase     = atan2(A0 - A180, A270 - A90)  wrapped to [0, 2 pi)
//! amplitude = hypot(A0 - A180, A270 - A90) / 2
//! intensity = (A0 + A90 + A180 + A270) / 4
//! range     = c / (4 pi f) * phase - offset_m   wrapped to [0, c / (2 f))
//! ```
//!
//! This is the MLX75027's convention (`dist_avg.npy` of the letters set
//! follows it to noise). The simulator's taps (`sim::sensor::taps`) are
//! demodulated as `atan2(N1 - N3, N0 - N2)`, a quarter turn behind: the
//! same four values give a phase `pi / 2` larger here, a range a quarter of
//! the ambiguity range longer. `amplitude` is the sinusoid's amplitude
//! (half the peak-to-peak swing), as in the simulator; a camera that
//! reports `hypot(...)` without the half (the MLX75027's `amp` output) is
//! matched with `[amplitude] scale = 2`.
//!
//! The offset is removed before the wrap: the constant is a phase delay of
//! the camera's electronics, so the range stays in `[0, c / (2 f))` as the
//! camera's own distance output does, instead of going negative (or past
//! the ambiguity range) for the pixels near the wrap.

use std::f64::consts::{PI, TAU};

/// Speed of light in vacuum, m/s.
pub const SPEED_OF_LIGHT_M_S: f64 = 299_792_458.0;

/// Phase, amplitude and offset of one pixel's four taps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Demodulated {
    /// Phase in `[0, 2 pi)`, radians.
    pub phase_rad: f64,
    /// `hypot(A0 - A180, A270 - A90) / 2`, in the taps' unit.
    pub amplitude: f64,
    /// Mean of the four taps (the DC term: reflected light plus ambient).
    pub intensity: f64,
}

/// The distance light travels out and back over one modulation period,
/// halved: `c / (2 f)`, the largest range the phase tells apart.
pub fn ambiguity_range_m(modulation_hz: f64) -> f64 {
    SPEED_OF_LIGHT_M_S / (2.0 * modulation_hz)
}

/// `v` modulo `period`, in `[0, period)` (`rem_euclid` can round up to
/// `period` itself for a tiny negative `v`).
pub fn wrap(v: f64, period: f64) -> f64 {
    let r = v.rem_euclid(period);
    if r >= period { 0.0 } else { r }
}

/// Demodulates the taps sampled at 0, 90, 180 and 270 degrees (module
/// docs). Non-finite taps give non-finite results.
pub fn demodulate(a0: f64, a90: f64, a180: f64, a270: f64) -> Demodulated {
    let (y, x) = (a0 - a180, a270 - a90);
    Demodulated { phase_rad: wrap(y.atan2(x), TAU), amplitude: 0.5 * y.hypot(x), intensity: 0.25 * (a0 + a90 + a180 + a270) }
}

/// Range of a phase: `c / (4 pi f) * phase - offset_m`, wrapped to
/// `[0, c / (2 f))`.
pub fn range_from_phase(phase_rad: f64, modulation_hz: f64, offset_m: f64) -> f64 {
    let metres = SPEED_OF_LIGHT_M_S / (4.0 * PI * modulation_hz) * phase_rad;
    wrap(metres - offset_m, ambiguity_range_m(modulation_hz))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Taps of amplitude `amp` and offset `b` whose phase under this
    /// module's convention is `phase`: `A0 - A180 = 2 amp sin(phase)`,
    /// `A270 - A90 = 2 amp cos(phase)`.
    fn taps(amp: f64, b: f64, phase: f64) -> [f64; 4] {
        [b + amp * phase.sin(), b - amp * phase.cos(), b - amp * phase.sin(), b + amp * phase.cos()]
    }

    #[test]
    fn demodulation_recovers_phase_amplitude_and_offset() {
        for k in 0..64 {
            let phase = k as f64 * TAU / 64.0;
            let [a0, a90, a180, a270] = taps(120.0, 500.0, phase);
            let d = demodulate(a0, a90, a180, a270);
            let dphi = (d.phase_rad - phase + PI).rem_euclid(TAU) - PI;
            assert!(dphi.abs() < 1e-12, "{phase}: {d:?}");
            assert!((0.0..TAU).contains(&d.phase_rad));
            assert!((d.amplitude - 120.0).abs() < 1e-9 && (d.intensity - 500.0).abs() < 1e-9, "{d:?}");
        }
        // A quarter turn by hand: A0 - A180 = 2, A270 - A90 = 0.
        assert_eq!(demodulate(2.0, 0.0, 0.0, 0.0).phase_rad, PI / 2.0);
        assert_eq!(demodulate(0.0, 0.0, 0.0, 0.0).amplitude, 0.0);
        assert!(demodulate(f64::NAN, 0.0, 0.0, 0.0).phase_rad.is_nan());
    }

    #[test]
    fn range_is_c_over_4_pi_f_times_phase_less_the_offset_wrapped() {
        let f = 60e6;
        let amb = ambiguity_range_m(f);
        assert!((amb - 2.49827).abs() < 1e-5, "{amb}");
        assert!((range_from_phase(PI, f, 0.0) - amb / 2.0).abs() < 1e-12);
        assert!((range_from_phase(PI, f, 0.25) - (amb / 2.0 - 0.25)).abs() < 1e-12);
        // Wraps past zero and past the ambiguity range.
        assert!((range_from_phase(0.1, f, 0.5) - (0.1 * amb / TAU - 0.5 + amb)).abs() < 1e-12);
        assert!((range_from_phase(TAU - 0.1, f, -0.5) - ((TAU - 0.1) * amb / TAU + 0.5 - amb)).abs() < 1e-12);
        assert_eq!(wrap(-1e-300, TAU), 0.0);
        assert!(wrap(-1e-300, TAU) < TAU);
    }

    /// The simulator demodulates `atan2(N1 - N3, N0 - N2)` with `N_k` at
    /// `k * 90` degrees: the same taps read here are a quarter turn ahead
    /// (docs/measured-format.md).
    #[test]
    fn the_simulators_convention_is_a_quarter_turn_behind() {
        for k in 0..16 {
            let theta = k as f64 * TAU / 16.0;
            // N0 - N2 = 2 cos(theta), N1 - N3 = 2 sin(theta).
            let n = [1.0 + theta.cos(), 1.0 + theta.sin(), 1.0 - theta.cos(), 1.0 - theta.sin()];
            let d = demodulate(n[0], n[1], n[2], n[3]);
            assert!((wrap(d.phase_rad - theta, TAU) - PI / 2.0).abs() < 1e-12, "{theta}: {d:?}");
            let f = 30e6;
            let dr = wrap(range_from_phase(d.phase_rad, f, 0.0) - range_from_phase(theta, f, 0.0), ambiguity_range_m(f));
            assert!((dr - SPEED_OF_LIGHT_M_S / (8.0 * f)).abs() < 1e-9, "{dr}");
        }
    }
}
