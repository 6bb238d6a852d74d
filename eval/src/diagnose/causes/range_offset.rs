//! `range_offset`: one constant added to every range (a delay in the
//! camera's electronics, a wrong calibration constant). Outside today's
//! sensor model (no `sensor.range_offset` stage), so `profile.toml`
//! carries it as a comment.
//!
//! Signature: the range residual is the constant `offset_m`. Linear least
//! squares, k = 1.

use super::{Cause, Context, Fitted, Quantity, halves, lsq, per_pixel};
use crate::error::Result;

pub struct RangeOffset;

impl Cause for RangeOffset {
    fn name(&self) -> &'static str {
        "range_offset"
    }
    fn in_sensor_model(&self) -> bool {
        false
    }
    fn quantity(&self) -> Quantity {
        Quantity::Range
    }
    fn signature(&self) -> &'static str {
        "range residual constant over pixels and frames"
    }
    fn fit(&self, cx: &Context, resid: &[Vec<f64>]) -> Result<Option<Fitted>> {
        let d = cx.data;
        let w = &d.w_range;
        let fit = |frames: &[usize]| lsq::<1>(w, resid, frames, |_, _| [1.0]).map(|c| c[0]);
        let Some(o) = fit(&d.train) else { return Ok(None) };
        let (a, b) = halves(&d.train, &d.times);
        let halves = fit(&a).zip(fit(&b));
        Ok(Some(Fitted {
            parameters: [("offset_m".to_string(), o)].into(),
            main: "offset_m",
            k: 1,
            signature: per_pixel(d, w, |_, _| o),
            profile_sets: Vec::new(),
            notes: vec!["not in the sensor model: no sensor.range_offset stage; subtract offset_m from measured ranges".into()],
            halves,
            side: None,
            inconsistent: None,
            pixel_map: None,
            block: None,
        }))
    }
}
