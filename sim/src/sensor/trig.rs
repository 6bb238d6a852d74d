//! The two transcendental functions on the renderer's and the read-out's
//! per-pixel path, as polynomials in plain IEEE arithmetic: the phasor
//! `exp(-i 2 pi k)` of a path `k` modulation wavelengths long, and
//! `atan2` for demodulation. Both are accurate to a few units in the last
//! place of an f64 (tests below, against the library functions), cost a
//! fraction of libm's general routines, and give the same bits on every
//! x86-64 or ARM CPU (libm picks FMA or non-FMA code by the CPU it runs on).

use crate::lanes::{F4, M4, lanes};
use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI, TAU};

/// `tan(pi / 8)`: the reduction point of [`atan2`].
const TAN_PI_8: f64 = 0.414_213_562_373_095_03;

/// `atan x = x + x z P(z)`, `z = x^2`, on `|x| <= tan(pi / 8)`: least
/// squares in relative error on 400 Chebyshev nodes, at 60 digits, rounded
/// to f64; largest relative error 3.8e-17 (below half an ulp).
const ATAN_P: [f64; 10] = [
    -0.333_333_333_333_299_4,
    0.199_999_999_990_457_17,
    -0.142_857_141_920_660_68,
    0.111_111_065_346_641_04,
    -0.090_907_798_689_403_32,
    0.076_900_351_150_696_28,
    -0.066_408_526_597_346_61,
    0.056_912_234_889_686_05,
    -0.043_555_219_035_647_214,
    0.021_218_539_805_649_1,
];

/// `atan2(y, x)` for finite `y, x` (either may be zero), in `[-pi, pi]`:
/// octant reduction to `t in [0, 1]`, `atan t = pi/4 + atan((t - 1)/(t + 1))`
/// above `tan(pi/8)`, then a polynomial (`ATAN_P`). Within one ulp of the result of the
/// library's (test below).
#[inline]
pub fn atan2(y: f64, x: f64) -> f64 {
    let (ax, ay) = (x.abs(), y.abs());
    let (num, den, swap) = if ay > ax { (ax, ay, true) } else { (ay, ax, false) };
    if den == 0.0 || !den.is_finite() {
        return y.atan2(x);
    }
    let t = num / den;
    let (u, off) = if t > TAN_PI_8 { ((t - 1.0) / (t + 1.0), FRAC_PI_4) } else { (t, 0.0) };
    let z = u * u;
    let p = &ATAN_P;
    let poly = p[0] + z * (p[1] + z * (p[2] + z * (p[3] + z * (p[4] + z * (p[5] + z * (p[6] + z * (p[7] + z * (p[8] + z * p[9]))))))));
    let mut r = off + (u + u * z * poly);
    if swap {
        r = FRAC_PI_2 - r;
    }
    if x < 0.0 {
        r = PI - r;
    }
    if y < 0.0 { -r } else { r }
}

/// `(sin, cos)` of `2 pi k` (`k` in turns, finite): reduction to the
/// nearest quarter turn, then the Taylor series of sine to `x^15` and of
/// cosine to `x^16` on `|x| <= pi/4` (truncation below 5e-17).
#[inline]
pub fn sin_cos_turns(k: f64) -> (f64, f64) {
    let q = round_near(k * 4.0);
    let x = (k - q * 0.25) * TAU;
    let z = x * x;
    let s = x + x
        * z
        * (-1.0 / 6.0
            + z * (1.0 / 120.0
                + z * (-1.0 / 5040.0
                    + z * (1.0 / 362_880.0 + z * (-1.0 / 39_916_800.0 + z * (1.0 / 6_227_020_800.0 + z * (-1.0 / 1_307_674_368_000.0)))))));
    let c = 1.0 - 0.5 * z
        + z * z
            * (1.0 / 24.0
                + z * (-1.0 / 720.0
                    + z * (1.0 / 40_320.0
                        + z * (-1.0 / 3_628_800.0
                            + z * (1.0 / 479_001_600.0 + z * (-1.0 / 87_178_291_200.0 + z * (1.0 / 20_922_789_888_000.0)))))));
    match (q as i64) & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// [`atan2`] of four lanes, the same bits lane by lane.
#[inline(always)]
pub fn atan2_4(y: F4, x: F4) -> F4 {
    let (ax, ay) = (x.abs(), y.abs());
    let swap = ay.gt(ax);
    let (num, den) = (F4::select(swap, ax, ay), F4::select(swap, ay, ax));
    let t = num / den;
    let big = t.gt(F4::splat(TAN_PI_8));
    let u = F4::select(big, (t - 1.0) / (t + 1.0), t);
    let off = F4::select(big, F4::splat(FRAC_PI_4), F4::splat(0.0));
    let z = u * u;
    let p = &ATAN_P;
    let poly = p[0] + z * (p[1] + z * (p[2] + z * (p[3] + z * (p[4] + z * (p[5] + z * (p[6] + z * (p[7] + z * (p[8] + z * p[9]))))))));
    let mut r = off + (u + u * z * poly);
    r = F4::select(swap, FRAC_PI_2 - r, r);
    r = F4::select(x.lt(F4::splat(0.0)), PI - r, r);
    r = F4::select(y.lt(F4::splat(0.0)), -r, r);
    // Zero or infinite (or NaN) lanes: the scalar function's special case.
    let finite = den.gt(F4::splat(0.0)) & den.lt(F4::splat(f64::INFINITY));
    if finite.all() {
        return r;
    }
    atan2_special(r, y, x)
}

#[cold]
#[inline(never)]
fn atan2_special(mut r: F4, y: F4, x: F4) -> F4 {
    for k in 0..4 {
        r.0[k] = atan2(y.0[k], x.0[k]);
    }
    r
}

/// [`sin_cos_turns`] of four lanes, the same bits lane by lane.
#[inline(always)]
pub fn sin_cos_turns4(k: F4) -> (F4, F4) {
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    let shifted = k * 4.0 + SHIFT;
    let q = shifted - SHIFT;
    let x = (k - q * 0.25) * TAU;
    let z = x * x;
    let s = x + x
        * z
        * (-1.0 / 6.0
            + z * (1.0 / 120.0
                + z * (-1.0 / 5040.0
                    + z * (1.0 / 362_880.0 + z * (-1.0 / 39_916_800.0 + z * (1.0 / 6_227_020_800.0 + z * (-1.0 / 1_307_674_368_000.0)))))));
    let c = 1.0 - 0.5 * z
        + z * z
            * (1.0 / 24.0
                + z * (-1.0 / 720.0
                    + z * (1.0 / 40_320.0
                        + z * (-1.0 / 3_628_800.0
                            + z * (1.0 / 479_001_600.0 + z * (-1.0 / 87_178_291_200.0 + z * (1.0 / 20_922_789_888_000.0)))))));
    // The quarter turn q mod 4 is in the low bits of `shifted`'s mantissa
    // (the shift puts the integer q in units of the last place).
    let bit = |b: u64| M4(lanes(|k| 0u64.wrapping_sub((shifted.0[k].to_bits() >> b) & 1)));
    let (odd, half) = (bit(0), bit(1));
    let (first, second) = (F4::select(odd, c, s), F4::select(odd, -s, c));
    (F4::select(half, -first, first), F4::select(half, -second, second))
}

/// `x` rounded to an integer (ties to even) for `|x| < 2^51`, by the
/// 1.5 * 2^52 shift: one add and one subtract, where `f64::round` is a libm
/// call on baseline x86-64.
#[inline]
fn round_near(x: f64) -> f64 {
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    (x + SHIFT) - SHIFT
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn atan2_of_four_lanes_gives_the_scalar_bits() {
        let mut r = rand_pcg::Pcg64Mcg::seed_from_u64(12);
        for i in 0..100_000 {
            let v = |r: &mut rand_pcg::Pcg64Mcg, j: usize| match (i + j) % 7 {
                0 => 0.0,
                1 => -0.0,
                2 => f64::INFINITY,
                _ => r.random_range(-1e3..1e3) * 10f64.powi(r.random_range(-6..6)),
            };
            let y = F4(std::array::from_fn(|j| v(&mut r, j)));
            let x = F4(std::array::from_fn(|j| v(&mut r, j + 3)));
            let a = atan2_4(y, x);
            for j in 0..4 {
                assert_eq!(a.0[j].to_bits(), atan2(y.0[j], x.0[j]).to_bits(), "atan2({}, {})", y.0[j], x.0[j]);
            }
        }
    }

    #[test]
    fn four_lanes_give_the_scalar_bits() {
        let mut r = rand_pcg::Pcg64Mcg::seed_from_u64(11);
        for i in 0..100_000 {
            let k = F4(std::array::from_fn(|j| match (i + j) % 5 {
                0 => r.random_range(-1.0..1.0),
                1 => r.random_range(-1e6..1e6),
                2 => (r.random_range(-400..400) as f64) * 0.125,
                _ => r.random_range(0.0..0.6),
            }));
            let (s4, c4) = sin_cos_turns4(k);
            for j in 0..4 {
                let (s, c) = sin_cos_turns(k.0[j]);
                assert_eq!((s4.0[j].to_bits(), c4.0[j].to_bits()), (s.to_bits(), c.to_bits()), "k = {}", k.0[j]);
            }
        }
    }

    #[test]
    fn atan2_matches_the_library_to_a_few_ulp() {
        let mut r = rand_pcg::Pcg64Mcg::seed_from_u64(7);
        let mut worst = 0.0f64;
        for i in 0..1_000_000 {
            // wide dynamic range, every quadrant, and exact axes/diagonals
            let (y, x) = match i % 100 {
                0 => (0.0, r.random_range(-1.0..1.0)),
                1 => (r.random_range(-1.0..1.0), 0.0),
                2 => {
                    let v: f64 = r.random_range(-1.0..1.0);
                    (v, v * if i % 200 == 2 { 1.0 } else { -1.0 })
                }
                _ => (
                    r.random_range(-1.0f64..1.0) * 10f64.powf(r.random_range(-8.0..8.0)),
                    r.random_range(-1.0f64..1.0) * 10f64.powf(r.random_range(-8.0..8.0)),
                ),
            };
            worst = worst.max((atan2(y, x) - y.atan2(x)).abs());
        }
        // 5e-16 rad: one ulp of results near pi is 4.4e-16 (the reflection
        // pi - r rounds); a range error of 6e-16 m at 20 MHz.
        assert!(worst <= 5e-16, "worst {worst:e}");
        assert_eq!(atan2(0.0, 0.0), 0.0f64.atan2(0.0));
        assert_eq!(atan2(0.0, -1.0), PI);
    }

    #[test]
    fn sin_cos_turns_matches_the_library() {
        let mut r = rand_pcg::Pcg64Mcg::seed_from_u64(8);
        let mut worst = 0.0f64;
        for _ in 0..1_000_000 {
            // path lengths of up to 30 wavelengths
            let k: f64 = r.random_range(-30.0..30.0);
            let (s, c) = sin_cos_turns(k);
            // reference: the library on the same reduced argument, turned
            // by the quarter turns taken off
            let q = round_near(k * 4.0);
            assert!((k * 4.0 - q).abs() <= 0.5);
            let (s0, c0) = ((k - q * 0.25) * TAU).sin_cos();
            let (s0, c0) = [(s0, c0), (c0, -s0), (-s0, -c0), (-c0, s0)][(q as i64 & 3) as usize];
            worst = worst.max((s - s0).abs()).max((c - c0).abs());
        }
        // 2.5e-16: about one ulp of 1; the truncation of the series is 5e-17.
        assert!(worst < 2.5e-16, "worst {worst:e}");
        // The whole function against the library where 2 pi k is exact enough
        // to compare (|k| < 1: the product's round-off is below 7e-16).
        for i in 0..10_000 {
            let k = i as f64 / 10_000.0 - 0.5;
            let (s, c) = sin_cos_turns(k);
            let (s0, c0) = (TAU * k).sin_cos();
            assert!((s - s0).abs() < 1e-15 && (c - c0).abs() < 1e-15, "k = {k}");
        }
        // Quarter turns land exactly on the axes.
        for q in -8..8 {
            let (s, c) = sin_cos_turns(q as f64 * 0.25);
            let (s0, c0) = [(0.0, 1.0), (1.0, 0.0), (0.0, -1.0), (-1.0, 0.0)][(q & 3) as usize];
            assert!(s == s0 && c == c0, "q = {q}: ({s}, {c})");
        }
    }
}
