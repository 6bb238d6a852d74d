//! `fpn`: fixed-pattern range offsets (`sensor.fpn`,
//! `sim/src/sensor/fpn.rs`): a per-pixel offset, the same in every frame
//! of one camera.
//!
//! Signature: the per-pixel weighted mean of the range residual over the
//! training frames; k = the pixels it covers. It counts as a cause only if
//! the pattern is stable: the per-pixel means of the two time-ordered
//! halves of the training frames must correlate (centred correlation at
//! least [`MIN_CORRELATION`]); noise alone gives about 0. Parameter: the
//! pattern's rms, `sqrt(mean(m1 m2))` over the pixels seen in both halves
//! (the noise of the halves does not correlate, so it drops out).
//!
//! The sensor model draws its pattern from a seed, so a fitted per-pixel
//! table cannot go into `profile.toml`; diagnose writes it to
//! `DIR/fpn_range_offset.exr` instead.

use super::{Cause, Context, Fitted, Quantity, halves, per_pixel};
use crate::error::Result;

pub struct Fpn;

/// Least centred correlation of the two halves' patterns.
pub const MIN_CORRELATION: f64 = 0.5;

fn mean_map(w: &[Vec<f64>], y: &[Vec<f64>], frames: &[usize], n: usize) -> Vec<Option<f64>> {
    (0..n)
        .map(|p| {
            let (mut s, mut sw) = (0.0, 0.0);
            for &f in frames {
                s += w[f][p] * y[f][p];
                sw += w[f][p];
            }
            (sw > 0.0).then(|| s / sw)
        })
        .collect()
}

impl Cause for Fpn {
    fn name(&self) -> &'static str {
        "fpn"
    }
    fn quantity(&self) -> Quantity {
        Quantity::Range
    }
    fn signature(&self) -> &'static str {
        "per-pixel range offset, the same in every frame (stable between halves of the frames)"
    }
    fn fit(&self, cx: &Context, resid: &[Vec<f64>]) -> Result<Option<Fitted>> {
        let d = cx.data;
        let w = &d.w_range;
        let n = d.pixels();
        let all = mean_map(w, resid, &d.train, n);
        let (a, b) = halves(&d.train, &d.times);
        let (ma, mb) = (mean_map(w, resid, &a, n), mean_map(w, resid, &b, n));
        let pairs: Vec<(f64, f64)> = ma.iter().zip(&mb).filter_map(|(x, y)| x.zip(*y)).collect();
        let k = all.iter().filter(|v| v.is_some()).count();
        if pairs.len() < 16 {
            return Ok(None);
        }
        let m = pairs.len() as f64;
        let (mx, my) = (pairs.iter().map(|p| p.0).sum::<f64>() / m, pairs.iter().map(|p| p.1).sum::<f64>() / m);
        let (mut sxy, mut sxx, mut syy, mut cross) = (0.0, 0.0, 0.0, 0.0);
        for &(x, y) in &pairs {
            sxy += (x - mx) * (y - my);
            sxx += (x - mx) * (x - mx);
            syy += (y - my) * (y - my);
            cross += x * y;
        }
        let corr = if sxx > 0.0 && syy > 0.0 { sxy / (sxx * syy).sqrt() } else { 0.0 };
        let rms = (cross / m).max(0.0).sqrt();
        let map: Vec<f64> = all.iter().map(|v| v.unwrap_or(0.0)).collect();
        let inconsistent = (corr < MIN_CORRELATION)
            .then(|| format!("the per-pixel pattern is not stable: correlation {corr:.2} between the halves (at least {MIN_CORRELATION})"));
        Ok(Some(Fitted {
            parameters: [("offset_rms_m".to_string(), rms), ("correlation".to_string(), corr)].into(),
            main: "offset_rms_m",
            k,
            signature: per_pixel(d, w, |_, p| map[p]),
            profile_sets: Vec::new(),
            notes: vec![
                format!("pattern correlation between the halves of the training frames: {corr:.3}"),
                "the sensor model's pattern is seeded: the fitted per-pixel table is in fpn_range_offset.exr, not in profile.toml".into(),
            ],
            halves: None,
            side: None,
            inconsistent,
            pixel_map: Some(map),
            block: None,
        }))
    }
}
