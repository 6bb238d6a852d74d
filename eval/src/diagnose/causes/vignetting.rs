//! `vignetting` (and `emitter_pattern`): an image-space gain
//! `cos^n(theta)` of the pixel's ray angle.
//!
//! Signature: log amplitude ratio `dn * ln cos(theta) + g`, with `dn` the
//! change of the exponent and `g` a global log gain (the twin's albedo and
//! the camera's gain are never known exactly). Linear least squares,
//! k = 2. The fitted exponent is the starting profile's
//! `sensor.vignetting.exponent` plus `dn`.
//!
//! The emitter pattern (`sensor.emitter_pattern.exponent`) multiplies the
//! same light by `cos^m(theta)`: without ambient light the two leave the
//! same signature and only their sum is measurable, so diagnose reports
//! the change as `vignetting` and notes `emitter_pattern` as equivalent.

use super::{Cause, Context, Fitted, Quantity, halves, lsq, per_pixel};
use crate::error::Result;

pub struct Vignetting;

impl Cause for Vignetting {
    fn name(&self) -> &'static str {
        "vignetting"
    }
    fn quantity(&self) -> Quantity {
        Quantity::LogAmplitude
    }
    fn signature(&self) -> &'static str {
        "log amplitude ratio linear in ln cos(ray angle)"
    }
    fn fit(&self, cx: &Context, resid: &[Vec<f64>]) -> Result<Option<Fitted>> {
        let d = cx.data;
        let w = &d.w_amp;
        let lc: Vec<f64> = d.cos_theta.iter().map(|c| c.max(1e-6).ln()).collect();
        let fit = |frames: &[usize]| lsq::<2>(w, resid, frames, |_, p| [lc[p], 1.0]);
        let Some([dn, g]) = fit(&d.train) else { return Ok(None) };
        let (a, b) = halves(&d.train, &d.times);
        let halves = fit(&a).zip(fit(&b)).map(|(a, b)| (a[0], b[0]));
        let v = &cx.twin.start.sensor.vignetting;
        let e = &cx.twin.start.sensor.emitter_pattern;
        let n0 = if v.enabled { v.exponent } else { 0.0 };
        let m0 = if e.enabled { e.exponent } else { 0.0 };
        let n = n0 + dn;
        let mut notes = vec![format!(
            "equivalent: emitter_pattern (without ambient light only the sum of the two exponents is measurable: {:.3} here, {:.3} at the start)",
            n + m0,
            n0 + m0
        )];
        let mut sets = vec!["sensor.vignetting.enabled=true".to_string()];
        if n >= 0.0 {
            sets.push(format!("sensor.vignetting.exponent={n}"));
        } else {
            // A total exponent below the emitter's: move the rest there.
            sets.push("sensor.vignetting.exponent=0.0".to_string());
            sets.push("sensor.emitter_pattern.enabled=true".to_string());
            sets.push(format!("sensor.emitter_pattern.exponent={}", (m0 + n).max(0.0)));
            notes.push("the fitted vignetting exponent is negative: the profile takes it from the emitter pattern".into());
        }
        Ok(Some(Fitted {
            parameters: [("exponent".to_string(), n), ("exponent_change".to_string(), dn), ("log_gain".to_string(), g)].into(),
            main: "exponent_change",
            k: 2,
            signature: per_pixel(d, w, |_, p| dn * lc[p] + g),
            profile_sets: sets,
            notes,
            halves,
            side: None,
            inconsistent: None,
            pixel_map: None,
            block: None,
        }))
    }
}
