//! `amplitude_bias`: a range error that depends on the signal strength
//! (the grasping paper: planes of other reflectance "shifted and tilted in depth").
//! Outside today's sensor model.
//!
//! Signature: range residual `slope_m * ln(A_sim / A_ref) + intercept_m`,
//! with `A_sim` the baseline's amplitude and `A_ref` the median amplitude
//! of the training pixels. Linear least squares, k = 2 (so that a pure
//! constant offset ranks as `range_offset`, with one parameter fewer).

use super::{Cause, Context, Fitted, Quantity, halves, lsq, per_pixel};
use crate::error::Result;

pub struct AmplitudeBias;

impl Cause for AmplitudeBias {
    fn name(&self) -> &'static str {
        "amplitude_bias"
    }
    fn in_sensor_model(&self) -> bool {
        false
    }
    fn quantity(&self) -> Quantity {
        Quantity::Range
    }
    fn signature(&self) -> &'static str {
        "range residual linear in the log of the simulated amplitude"
    }
    fn fit(&self, cx: &Context, resid: &[Vec<f64>]) -> Result<Option<Fitted>> {
        let d = cx.data;
        let w = &d.w_range;
        let mut amps: Vec<f64> = d
            .train
            .iter()
            .flat_map(|&f| (0..d.pixels()).filter(move |&p| w[f][p] > 0.0).map(move |p| d.sim[f].amplitude[p] as f64))
            .collect();
        if amps.len() < 16 {
            return Ok(None);
        }
        amps.sort_by(f64::total_cmp);
        let a_ref = amps[amps.len() / 2];
        let x = |f: usize, p: usize| (d.sim[f].amplitude[p] as f64 / a_ref).ln();
        let fit = |frames: &[usize]| lsq::<2>(w, resid, frames, |f, p| [x(f, p), 1.0]);
        let Some([s, c]) = fit(&d.train) else { return Ok(None) };
        let (a, b) = halves(&d.train, &d.times);
        let halves = fit(&a).zip(fit(&b)).map(|(a, b)| (a[0], b[0]));
        Ok(Some(Fitted {
            parameters: [("slope_m".to_string(), s), ("intercept_m".to_string(), c), ("a_ref".to_string(), a_ref)].into(),
            main: "slope_m",
            k: 2,
            signature: per_pixel(d, w, |f, p| s * x(f, p) + c),
            profile_sets: Vec::new(),
            notes: vec!["not in the sensor model: no amplitude-dependent range stage; the range error is slope_m per e-fold of amplitude (about A_ref)".into()],
            halves,
            side: None,
            inconsistent: None,
            pixel_map: None,
            block: None,
        }))
    }
}
