//! `wiggling`: the odd harmonics of the correlation waveform
//! (`sensor.wiggling`, `sim/src/sensor/taps.rs`). With four taps the
//! measured phase is
//!
//! ```text
//! phi + arg(1 + h3 u + h5 conj(u) + h7 u^2),   u = exp(-4 i phi)
//! ```
//!
//! so the range error is `E(phi; h) = c/(4 pi f) arg(...)`, periodic in
//! range with period c / (8 f). The sim's own law, so the fitted `h3` IS
//! `sensor.wiggling.h3`.
//!
//! Signature: range residual `E(phi; h3) - E(phi; h3_start)`, with `phi`
//! the phase of the baseline pixel before its own wiggling (the baseline
//! range with the starting wiggle taken out by fixed-point iteration).
//! Fitted by Gauss-Newton on `h3` (`h5`, `h7` stay the profile's: to
//! first order `h5` has the same signature as `-h3`), k = 1.

use super::{Cause, Context, Fitted, Quantity, any_weight, halves, per_pixel};
use crate::error::Result;
use tofpipe_sim::profile::C;

pub struct Wiggling;

/// `arg(1 + h3 u + h5 conj(u) + h7 u^2)` and its derivative in `h3`, for
/// `u = exp(-4 i phi)`.
fn law(phi: f64, h: [f64; 3]) -> (f64, f64) {
    let (s, c) = (4.0 * phi).sin_cos();
    let (ur, ui) = (c, -s);
    let (u2r, u2i) = (ur * ur - ui * ui, 2.0 * ur * ui);
    let zr = 1.0 + h[0] * ur + h[1] * ur + h[2] * u2r;
    let zi = h[0] * ui - h[1] * ui + h[2] * u2i;
    // d arg(z) / d h3 = Im(u / z) = Im(u conj z) / |z|^2
    let d = (ui * zr - ur * zi) / (zr * zr + zi * zi);
    (zi.atan2(zr), d)
}

/// `ln |1 + h3 u + h5 conj(u) + h7 u^2|`: the amplitude's share.
fn law_amp(phi: f64, h: [f64; 3]) -> f64 {
    let (s, c) = (4.0 * phi).sin_cos();
    let (ur, ui) = (c, -s);
    let (u2r, u2i) = (ur * ur - ui * ui, 2.0 * ur * ui);
    let zr = 1.0 + h[0] * ur + h[1] * ur + h[2] * u2r;
    let zi = h[0] * ui - h[1] * ui + h[2] * u2i;
    0.5 * (zr * zr + zi * zi).max(1e-300).ln()
}

/// The largest |h3| fitted (the profile's range).
const H_MAX: f64 = 0.5;

impl Cause for Wiggling {
    fn name(&self) -> &'static str {
        "wiggling"
    }
    fn quantity(&self) -> Quantity {
        Quantity::Range
    }
    fn signature(&self) -> &'static str {
        "range residual periodic in range, period c/(8f), the sim's harmonic law in h3"
    }
    fn fit(&self, cx: &Context, resid: &[Vec<f64>]) -> Result<Option<Fitted>> {
        let d = cx.data;
        let w = &d.w_range;
        let k = C / (4.0 * std::f64::consts::PI * d.modulation_hz);
        let h0 = cx.twin.baseline.sensor.wiggling.weights();
        // The phase before the baseline's own wiggle.
        // (every used pixel of either residual: the amplitude's side too)
        let phi: Vec<Vec<f64>> = per_pixel(d, &any_weight(d), |f, p| {
            let rs = d.sim[f].range[p] as f64;
            let mut r = rs;
            for _ in 0..6 {
                r = rs - k * law(r / k, h0).0;
            }
            r / k
        });
        let e0: Vec<Vec<f64>> = per_pixel(d, w, |f, p| law(phi[f][p], h0).0);
        let fit = |frames: &[usize]| -> Option<f64> {
            let mut h = h0[0];
            for _ in 0..8 {
                let (mut num, mut den) = (0.0, 0.0);
                for &f in frames {
                    for p in 0..d.pixels() {
                        let wp = w[f][p];
                        if wp <= 0.0 {
                            continue;
                        }
                        let (e, de) = law(phi[f][p], [h, h0[1], h0[2]]);
                        let m = k * (e - e0[f][p]);
                        let j = k * de;
                        num += wp * j * (resid[f][p] - m);
                        den += wp * j * j;
                    }
                }
                if den <= 0.0 {
                    return None;
                }
                let step = num / den;
                h = (h + step).clamp(-H_MAX, H_MAX);
                if step.abs() < 1e-7 {
                    break;
                }
            }
            h.is_finite().then_some(h)
        };
        let Some(h) = fit(&d.train) else { return Ok(None) };
        let (a, b) = halves(&d.train, &d.times);
        let halves = fit(&a).zip(fit(&b)).map(|(a, b)| (a - h0[0], b - h0[0]));
        let hw = [h, h0[1], h0[2]];
        Ok(Some(Fitted {
            parameters: [("h3".to_string(), h), ("h3_change".to_string(), h - h0[0])].into(),
            main: "h3",
            k: 1,
            signature: per_pixel(d, w, |f, p| k * (law(phi[f][p], hw).0 - e0[f][p])),
            profile_sets: vec!["sensor.wiggling.enabled=true".into(), format!("sensor.wiggling.h3={h}")],
            notes: vec![format!("peak range error c/(4 pi f) asin(h3) = {:.1} mm", k * h.clamp(-1.0, 1.0).asin() * 1e3)],
            halves,
            side: Some(per_pixel(d, &d.w_amp, |f, p| law_amp(phi[f][p], hw) - law_amp(phi[f][p], h0))),
            inconsistent: None,
            pixel_map: None,
            block: None,
        }))
    }
}
