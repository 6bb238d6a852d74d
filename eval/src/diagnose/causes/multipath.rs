//! `multipath`: diffuse interreflection (`sensor.multipath`,
//! `sim/src/multipath.rs`): indirect light, largest at concave corners and
//! on walls seen at grazing angles, makes ranges read long.
//!
//! Signature: the range difference between the twin rendered with another
//! number of indirect bounces and the baseline. The bounces are a whole
//! number, so the fit is a 1-D search over 0..=4 bounces, each a render;
//! walking from the starting number up and down while the fit improves;
//! the best one is kept. k = 1.

use super::{Cause, Context, Fitted, Maps, Quantity, halves, render_difference, scale_fit, ssr};
use crate::error::Result;

pub struct Multipath;

/// The most bounces tried.
pub const MAX_BOUNCES: u32 = 4;

impl Cause for Multipath {
    fn name(&self) -> &'static str {
        "multipath"
    }
    fn quantity(&self) -> Quantity {
        Quantity::Range
    }
    fn signature(&self) -> &'static str {
        "range residual following the rendered difference of another number of indirect bounces"
    }
    fn fit(&self, cx: &Context, resid: &[Vec<f64>]) -> Result<Option<Fitted>> {
        let d = cx.data;
        let w = &d.w_range;
        let b0 = cx.twin.baseline.sensor.multipath.bounces();
        // Walk away from the start in each direction while the fit improves.
        let try_b = |b: u32| -> Result<(u32, Maps, Maps, f64)> {
            cx.bar.set_message(format!("multipath: rendering {b} bounces"));
            let p = cx.twin.variant(|p| {
                p.sensor.multipath.enabled = b > 0;
                p.sensor.multipath.bounces = b.max(1);
            })?;
            let s = cx.render(&p)?;
            let g = render_difference(d, Quantity::Range, &s, &d.sim);
            let a = render_difference(d, Quantity::LogAmplitude, &s, &d.sim);
            let e = ssr(w, resid, Some(&g), &d.train);
            Ok((b, g, a, e))
        };
        let mut best: Option<(u32, Maps, Maps, f64)> = None;
        let base = ssr(w, resid, None, &d.train);
        for dir in [1i64, -1] {
            let mut last = base;
            let mut b = b0 as i64 + dir;
            while (0..=MAX_BOUNCES as i64).contains(&b) {
                let t = try_b(b as u32)?;
                if t.3 >= last {
                    break;
                }
                last = t.3;
                if best.as_ref().is_none_or(|x| t.3 < x.3) {
                    best = Some(t);
                }
                b += dir;
            }
        }
        let Some((b, sig, side, _)) = best else { return Ok(None) };
        let (ha, hb) = halves(&d.train, &d.times);
        let db = b as f64 - b0 as f64;
        let halves = scale_fit(w, resid, &sig, &ha).zip(scale_fit(w, resid, &sig, &hb)).map(|(x, y)| (x * db, y * db));
        let mut sets = vec![format!("sensor.multipath.enabled={}", b > 0)];
        if b > 0 {
            sets.push(format!("sensor.multipath.bounces={b}"));
        }
        Ok(Some(Fitted {
            parameters: [("bounces".to_string(), b as f64)].into(),
            main: "bounces",
            k: 1,
            signature: sig,
            profile_sets: sets,
            notes: vec![format!("{b0} bounces at the start")],
            halves,
            side: Some(side),
            inconsistent: None,
            pixel_map: None,
            block: None,
        }))
    }
}
