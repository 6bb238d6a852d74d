//! `psf`: lens scattering (`sensor.psf`, `sim/src/sensor/psf/`). The
//! scattered light of bright pixels mixes into dim ones as phasors, so dim
//! pixels read towards the bright ones' range: an effect the sim computes,
//! not a closed form.
//!
//! Signature: the range difference between the twin rendered with the
//! long-tailed lobe's weight `tail.weight` at a nominal value and the
//! baseline, scaled by a fitted factor; the weight so found is refined by
//! secant steps on renders (the effect is not linear in the weight), and
//! the signature is the last render's difference. `tail.weight_edge` keeps
//! its ratio to `tail.weight` from the starting profile. k = 1.

use super::{Cause, Context, Fitted, Maps, Quantity, halves, render_difference, scale_fit, ssr};
use crate::error::Result;

pub struct Psf;

/// The largest tail weight tried.
const T_MAX: f64 = 0.5;

impl Psf {
    fn profile(cx: &Context, t: f64) -> Result<tofpipe_sim::profile::CameraProfile> {
        let p0 = &cx.twin.baseline.sensor.psf;
        let ratio = if p0.enabled && p0.tail.weight > 0.0 { p0.tail.weight_edge / p0.tail.weight } else { 1.0 };
        let enabled = p0.enabled;
        cx.twin.variant(|p| {
            if !enabled {
                p.sensor.psf.core.weight = 0.0;
                p.sensor.psf.core.weight_edge = 0.0;
            }
            p.sensor.psf.enabled = true;
            p.sensor.psf.tail.weight = t;
            p.sensor.psf.tail.weight_edge = (t * ratio).min(1.0);
        })
    }
}

impl Cause for Psf {
    fn name(&self) -> &'static str {
        "psf"
    }
    fn quantity(&self) -> Quantity {
        Quantity::Range
    }
    fn signature(&self) -> &'static str {
        "range residual following the rendered difference of more lens scattering (tail.weight)"
    }
    fn fit(&self, cx: &Context, resid: &[Vec<f64>]) -> Result<Option<Fitted>> {
        let d = cx.data;
        let w = &d.w_range;
        let p0 = &cx.twin.baseline.sensor.psf;
        let t0 = if p0.enabled { p0.tail.weight } else { 0.0 };
        let ratio = if p0.enabled && p0.tail.weight > 0.0 { p0.tail.weight_edge / p0.tail.weight } else { 1.0 };
        let render = |t: f64| -> Result<(Maps, Maps)> {
            cx.bar.set_message(format!("psf: rendering tail.weight = {t:.4}"));
            let s = cx.render(&Self::profile(cx, t)?)?;
            Ok((render_difference(d, Quantity::Range, &s, &d.sim), render_difference(d, Quantity::LogAmplitude, &s, &d.sim)))
        };
        let t_nom = (2.0 * t0).max(t0 + 0.03).min(T_MAX);
        let (g_nom, a_nom) = render(t_nom)?;
        let Some(alpha) = scale_fit(w, resid, &g_nom, &d.train) else { return Ok(None) };
        // Points (t, signature, ssr) tried so far; the baseline is t0 with 0.
        let mut tried: Vec<(f64, Vec<Vec<f64>>)> = vec![(t_nom, g_nom)];
        let mut sides: Vec<(f64, Vec<Vec<f64>>)> = vec![(t_nom, a_nom)];
        let mut t = (t0 + alpha * (t_nom - t0)).clamp(0.0, T_MAX);
        for _ in 0..2 {
            if tried.iter().any(|(tt, _)| (tt - t).abs() < 1e-4) {
                break;
            }
            let (g, a) = render(t)?;
            sides.push((t, a));
            // Secant step from the nearest other point.
            let (tp, gp) = tried
                .iter()
                .min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs()))
                .map(|(a, b)| (*a, b.clone()))
                .unwrap_or((t0, vec![vec![0.0; d.pixels()]; d.measured.len()]));
            let dt = t - tp;
            tried.push((t, g.clone()));
            if dt.abs() < 1e-6 {
                break;
            }
            let jac: Vec<Vec<f64>> = g.iter().zip(&gp).map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x - y) / dt).collect()).collect();
            let res: Vec<Vec<f64>> = resid.iter().zip(&g).map(|(r, s)| r.iter().zip(s).map(|(x, y)| x - y).collect()).collect();
            let Some(step) = scale_fit(w, &res, &jac, &d.train) else { break };
            let next = (t + step).clamp(0.0, T_MAX);
            if (next - t).abs() < 0.02 * t.abs().max(1e-3) {
                break;
            }
            t = next;
        }
        // The best point tried.
        let Some((t, sig)) =
            tried.into_iter().min_by(|a, b| ssr(w, resid, Some(&a.1), &d.train).total_cmp(&ssr(w, resid, Some(&b.1), &d.train)))
        else {
            return Ok(None);
        };
        // Consistency: the factor on the final signature, each half.
        let (a, b) = halves(&d.train, &d.times);
        let dt = t - t0;
        let halves = scale_fit(w, resid, &sig, &a).zip(scale_fit(w, resid, &sig, &b)).map(|(x, y)| (x * dt, y * dt));
        Ok(Some(Fitted {
            parameters: [("tail.weight".to_string(), t), ("tail.weight_edge".to_string(), (t * ratio).min(1.0))].into(),
            main: "tail.weight",
            k: 1,
            signature: sig,
            profile_sets: vec![
                "sensor.psf.enabled=true".into(),
                format!("sensor.psf.tail.weight={t}"),
                format!("sensor.psf.tail.weight_edge={}", (t * ratio).min(1.0)),
            ],
            notes: Vec::new(),
            halves,
            side: sides.into_iter().find(|(x, _)| *x == t).map(|(_, a)| a),
            inconsistent: None,
            pixel_map: None,
            block: None,
        }))
    }
}
