//! Ranking: greedy forward selection by the Bayesian information
//! criterion.
//!
//! In each round every remaining cause is fitted to the residual left by
//! the causes named so far (on the training frames). For a cause of `k`
//! parameters on `n` used pixels of its residual (weighted sum of squares
//! `SSR_before` -> `SSR_after`):
//!
//! ```text
//! explained_fraction = 1 - SSR_after / SSR_before
//! criterion_delta    = n ln(SSR_after / SSR_before) + k ln n      (BIC)
//! ```
//!
//! A cause that also predicts the other residual (its side signature:
//! wiggling, psf and multipath change the amplitude as well as the range)
//! is judged on both: `delta = n_r ln(ratio_r) + n_a ln(ratio_a) + k ln(n_r
//! + n_a)`, the criterion of the joint model of two independent blocks.
//!
//! The cause with the lowest delta is named if `delta < -`[`MARGIN`],
//! `explained_fraction >=` [`MIN_EXPLAINED`], and it is consistent: its
//! parameter change fitted on each time-ordered half of the training
//! frames agrees ([`MAX_HALF_DISAGREEMENT`]; fpn: its pattern correlates
//! between the halves). A camera's defect is the same in every part of the
//! data; an effect that changes over the recording (a drift) or with the
//! pose (a wrong twin) is not. A cause that fails is set aside for the
//! round and the next best tried. Its signature is subtracted and the next
//! round starts; selection stops when no cause passes. Then every named
//! cause is fitted again with the others removed ([`backfit`]).

use super::causes::{self, Cause, Context, Fitted, Quantity};
use super::{Candidate, HeldOut, Left, NamedCause};
use crate::error::Result;
use std::collections::BTreeMap;

/// How much a cause must lower the criterion to be named: a BIC
/// difference of 10 is "very strong" evidence (Kass and Raftery 1995);
/// 25 leaves room for model errors that the noise law does not cover.
pub const MARGIN: f64 = 25.0;
/// The least share of the residual (weighted sum of squares) a named
/// cause must explain: below it the effect is lost in the noise and
/// would not change a render that matters.
pub const MIN_EXPLAINED: f64 = 0.02;
/// The most the two halves' parameter changes may differ, relative to
/// their mean magnitude.
pub const MAX_HALF_DISAGREEMENT: f64 = 0.5;
/// Smoothing window (pixels per side) of the structure test.
pub const SMOOTH_PX: usize = 9;
/// The structure index above which the residual left has structure
/// (white noise gives 1).
pub const STRUCTURE_INDEX: f64 = 2.0;

/// The outcome of the selection.
pub struct Ranked {
    pub named: Vec<NamedCause>,
    pub candidates: Vec<Candidate>,
    pub left: BTreeMap<String, Left>,
    /// The residuals after every named cause.
    pub range: Vec<Vec<f64>>,
    pub amp: Vec<Vec<f64>>,
}

/// Weighted rms `sqrt(sum w (r - s)^2 / sum w)` over `frames`.
pub fn wrms(w: &[Vec<f64>], r: &[Vec<f64>], s: Option<&[Vec<f64>]>, frames: &[usize]) -> f64 {
    let sw: f64 = frames.iter().map(|&f| w[f].iter().sum::<f64>()).sum();
    if sw <= 0.0 { 0.0 } else { (causes::ssr(w, r, s, frames) / sw).sqrt() }
}

fn consistency(fit: &Fitted) -> Option<String> {
    if let Some(why) = &fit.inconsistent {
        return Some(why.clone());
    }
    let (a, b) = fit.halves?;
    let scale = 0.5 * (a.abs() + b.abs());
    if scale <= 0.0 {
        return None;
    }
    let dis = (a - b).abs() / scale;
    (dis > MAX_HALF_DISAGREEMENT).then(|| {
        format!("inconsistent: the change fitted on the first and second half of the training frames differs ({a:.4} against {b:.4})")
    })
}

/// Why a fitted cause is not named (`None`: it passes): the criterion,
/// the share explained, the consistency (module docs).
pub fn why_not(fit: &Fitted, delta: f64, explained: f64) -> Option<String> {
    if delta >= -MARGIN {
        Some(format!("not named: criterion delta {delta:.1} is not below -{MARGIN}"))
    } else if explained < MIN_EXPLAINED {
        Some(format!("not named: explains {explained:.4} of the residual, less than {MIN_EXPLAINED}"))
    } else {
        consistency(fit).map(|why| format!("not named: {why}"))
    }
}

struct Tried {
    index: usize,
    fit: Fitted,
    explained: f64,
    side_explained: Option<f64>,
    delta: f64,
    n: usize,
}

/// Greedy forward selection (module docs).
pub fn select(cx: &Context, range0: &[Vec<f64>], amp0: &[Vec<f64>]) -> Result<Ranked> {
    let d = cx.data;
    let lib = causes::library();
    let mut range = range0.to_vec();
    let mut amp = amp0.to_vec();
    let mut remaining: Vec<usize> = (0..lib.len()).collect();
    let mut named: Vec<NamedCause> = Vec::new();
    let mut named_index = Vec::new();
    let mut fits: Vec<Fitted> = Vec::new();
    let mut candidates = Vec::new();
    let mut round = 0;
    while !remaining.is_empty() {
        round += 1;
        let mut tried = Vec::new();
        for &i in &remaining {
            let c: &dyn Cause = lib[i].as_ref();
            cx.bar.set_message(format!("round {round}: fitting {}", c.name()));
            let q = c.quantity();
            let resid = if q == Quantity::Range { &range } else { &amp };
            let w = q.weights(d);
            let Some(fit) = c.fit(cx, resid)? else { continue };
            // A cause with a residual of its own (the noise law): its figures.
            if let Some(b) = &fit.block {
                if b.n == 0 || b.ssr_before <= 0.0 || !b.ssr_after.is_finite() {
                    continue;
                }
                let ratio = (b.ssr_after / b.ssr_before).max(1e-300);
                let delta = b.n as f64 * ratio.ln() + fit.k as f64 * (b.n as f64).ln();
                let n = b.n;
                tried.push(Tried { index: i, fit, explained: 1.0 - ratio, side_explained: None, delta, n });
                continue;
            }
            let n = causes::used(w, &d.train);
            let before = causes::ssr(w, resid, None, &d.train);
            let after = causes::ssr(w, resid, Some(&fit.signature), &d.train);
            if n == 0 || before <= 0.0 || !after.is_finite() {
                continue;
            }
            let ratio = (after / before).max(1e-300);
            // With a side signature, the joint criterion of both residuals.
            let (mut fit_term, mut n_all) = (n as f64 * ratio.ln(), n as f64);
            let mut side_explained = None;
            if let Some(side) = &fit.side {
                let (oq, other) = if q == Quantity::Range { (Quantity::LogAmplitude, &amp) } else { (Quantity::Range, &range) };
                let ow = oq.weights(d);
                let (on, ob) = (causes::used(ow, &d.train), causes::ssr(ow, other, None, &d.train));
                let oa = causes::ssr(ow, other, Some(side), &d.train);
                if on > 0 && ob > 0.0 && oa.is_finite() {
                    let r = (oa / ob).max(1e-300);
                    fit_term += on as f64 * r.ln();
                    n_all += on as f64;
                    side_explained = Some(1.0 - r);
                }
            }
            let delta = fit_term + fit.k as f64 * n_all.ln();
            tried.push(Tried { index: i, fit, explained: 1.0 - ratio, side_explained, delta, n });
        }
        tried.sort_by(|a, b| a.delta.total_cmp(&b.delta).then(a.index.cmp(&b.index)));
        let mut chosen = None;
        for t in tried {
            let name = lib[t.index].name().to_string();
            let verdict = if let Some(why) = why_not(&t.fit, t.delta, t.explained) {
                why
            } else if chosen.is_none() {
                "named".to_string()
            } else {
                "passes; re-fitted next round".to_string()
            };
            let is_named = verdict == "named";
            candidates.push(Candidate { round, cause: name, explained_fraction: t.explained, criterion_delta: t.delta, verdict });
            if is_named {
                chosen = Some(t);
            }
        }
        let Some(t) = chosen else { break };
        let c = lib[t.index].as_ref();
        let q = c.quantity();
        let fit_copy = t.fit.clone();
        let held_out = match (&t.fit.block, q) {
            (Some(b), _) => b.held_out.clone(),
            (None, Quantity::Range) => held_out(d, q, &range, &amp, &t.fit),
            (None, _) => held_out(d, q, &amp, &range, &t.fit),
        };
        let resid = if q == Quantity::Range { &mut range } else { &mut amp };
        for (r, s) in resid.iter_mut().zip(&t.fit.signature) {
            r.iter_mut().zip(s).for_each(|(a, b)| *a -= b);
        }
        if let Some(side) = &t.fit.side {
            let other = if q == Quantity::Range { &mut amp } else { &mut range };
            for (r, s) in other.iter_mut().zip(side) {
                r.iter_mut().zip(s).for_each(|(a, b)| *a -= b);
            }
        }
        named.push(NamedCause {
            cause: c.name().into(),
            key: c.in_sensor_model().then(|| format!("sensor.{}", c.name())),
            quantity: q,
            main_parameter: t.fit.main.into(),
            start: start_values(cx, c.name()),
            parameters: t.fit.parameters,
            explained_fraction: t.explained,
            side_explained_fraction: t.side_explained,
            criterion_delta: t.delta,
            k: t.fit.k,
            n: t.n,
            held_out,
            notes: t.fit.notes,
            profile_sets: t.fit.profile_sets,
            pixel_map: t.fit.pixel_map,
        });
        remaining.retain(|&i| i != t.index);
        named_index.push(t.index);
        fits.push(fit_copy);
    }
    backfit(cx, &lib, &named_index, fits, &mut named, &mut range, &mut amp)?;
    let mut left = BTreeMap::new();
    left.insert("range".to_string(), leftover(d, &d.w_range, &range));
    left.insert("log_amplitude".to_string(), leftover(d, &d.w_amp, &amp));
    Ok(Ranked { named, candidates, left, range, amp })
}

/// Outliers of the held-out figures: pixels whose fitted residual lies
/// beyond this many robust sigmas (1.4826 MAD) of its median (fireflies of
/// the multipath estimate, mixed pixels) are left out of both figures.
pub const HELD_OUT_CLIP: f64 = 5.0;

/// The held-out check of a fitted cause, on the quantity it changes most
/// on the training frames (its own, or its side signature's), robust to
/// outliers ([`HELD_OUT_CLIP`]).
fn held_out(d: &super::data::Data, q: Quantity, own: &[Vec<f64>], other: &[Vec<f64>], f: &Fitted) -> HeldOut {
    let strength = |q: Quantity, s: &[Vec<f64>]| {
        let w = q.weights(d);
        d.train.iter().map(|&i| w[i].iter().zip(&s[i]).map(|(a, b)| a * b * b).sum::<f64>()).sum::<f64>()
    };
    let oq = if q == Quantity::Range { Quantity::LogAmplitude } else { Quantity::Range };
    let (q, r, s) = match &f.side {
        Some(side) if strength(oq, side) > strength(q, &f.signature) => (oq, other, side.as_slice()),
        _ => (q, own, f.signature.as_slice()),
    };
    let w = q.weights(d);
    let mut z: Vec<f64> = Vec::new();
    for &i in &d.held {
        for p in 0..d.pixels() {
            if w[i][p] > 0.0 {
                z.push((r[i][p] - s[i][p]) * w[i][p].sqrt());
            }
        }
    }
    let (lo, hi) = if z.is_empty() {
        (f64::NEG_INFINITY, f64::INFINITY)
    } else {
        z.sort_by(f64::total_cmp);
        let med = z[z.len() / 2];
        let mut dev: Vec<f64> = z.iter().map(|x| (x - med).abs()).collect();
        dev.sort_by(f64::total_cmp);
        let c = HELD_OUT_CLIP * 1.4826 * dev[dev.len() / 2];
        (med - c, med + c)
    };
    let (mut sb, mut sa, mut sw) = (0.0, 0.0, 0.0);
    for &i in &d.held {
        for p in 0..d.pixels() {
            let wp = w[i][p];
            if wp <= 0.0 {
                continue;
            }
            let after = r[i][p] - s[i][p];
            let zz = after * wp.sqrt();
            if zz < lo || zz > hi {
                continue;
            }
            sb += wp * r[i][p] * r[i][p];
            sa += wp * after * after;
            sw += wp;
        }
    }
    let rms = |x: f64| if sw > 0.0 { (x / sw).sqrt() } else { 0.0 };
    HeldOut { quantity: q, rms_before: rms(sb), rms_after: rms(sa) }
}

/// Passes of [`backfit`].
pub const BACKFIT_PASSES: usize = 2;

/// Back-fitting: each named cause is fitted again with every other named
/// cause's signatures removed (a cause named early took up some of what a
/// later one explains: wiggling changes the amplitude too), then the
/// held-out check is made again in rank order with the final fits.
fn backfit(
    cx: &Context,
    lib: &[Box<dyn Cause>],
    index: &[usize],
    mut fits: Vec<Fitted>,
    named: &mut [NamedCause],
    range: &mut [Vec<f64>],
    amp: &mut [Vec<f64>],
) -> Result<()> {
    if index.len() < 2 {
        return Ok(());
    }
    let d = cx.data;
    fn apply(r: &mut [Vec<f64>], s: &[Vec<f64>], sign: f64) {
        for (a, b) in r.iter_mut().zip(s) {
            a.iter_mut().zip(b).for_each(|(x, y)| *x += sign * y);
        }
    }
    fn split<'a>(q: Quantity, r: &'a mut [Vec<f64>], a: &'a mut [Vec<f64>]) -> (&'a mut [Vec<f64>], &'a mut [Vec<f64>]) {
        if q == Quantity::Range { (r, a) } else { (a, r) }
    }
    for _ in 0..BACKFIT_PASSES {
        for (j, &i) in index.iter().enumerate() {
            let c = lib[i].as_ref();
            if fits[j].block.is_some() {
                // its residual is its own: nothing of the others' changes it
                continue;
            }
            let (own, other) = split(c.quantity(), range, amp);
            apply(own, &fits[j].signature, 1.0);
            if let Some(s) = &fits[j].side {
                apply(other, s, 1.0);
            }
            if let Some(f) = c.fit(cx, own)? {
                fits[j] = f;
            }
            apply(own, &fits[j].signature, -1.0);
            if let Some(s) = &fits[j].side {
                apply(other, s, -1.0);
            }
        }
    }
    // Held-out checks again, in rank order, from the residual without any.
    let mut r = range.to_vec();
    let mut a = amp.to_vec();
    for (j, &i) in index.iter().enumerate() {
        let (own, other) = split(lib[i].quantity(), &mut r, &mut a);
        apply(own, &fits[j].signature, 1.0);
        if let Some(s) = &fits[j].side {
            apply(other, s, 1.0);
        }
    }
    for (j, (&i, f)) in index.iter().zip(fits).enumerate() {
        let q = lib[i].quantity();
        let (own, other) = split(q, &mut r, &mut a);
        named[j].held_out = match &f.block {
            Some(b) => b.held_out.clone(),
            None => held_out(d, q, own, other, &f),
        };
        apply(own, &f.signature, -1.0);
        if let Some(s) = &f.side {
            apply(other, s, -1.0);
        }
        named[j].parameters = f.parameters;
        named[j].profile_sets = f.profile_sets;
        named[j].notes = f.notes;
        named[j].pixel_map = f.pixel_map;
    }
    Ok(())
}

/// The starting profile's value of each cause's main parameter.
fn start_values(cx: &Context, name: &str) -> BTreeMap<String, f64> {
    let s = &cx.twin.start.sensor;
    let v = match name {
        "wiggling" => Some(("h3", s.wiggling.weights()[0])),
        "vignetting" => Some(("exponent", if s.vignetting.enabled { s.vignetting.exponent } else { 0.0 })),
        "psf" => Some(("tail.weight", if s.psf.enabled { s.psf.tail.weight } else { 0.0 })),
        "multipath" => Some(("bounces", s.multipath.bounces() as f64)),
        "range_offset" => Some(("offset_m", 0.0)),
        "amplitude_bias" => Some(("slope_m", 0.0)),
        "fpn" => Some(("offset_rms_m", 0.0)),
        "noise" => Some(("electrons_per_count", cx.twin.start.sensor.radiometry.electrons_per_count)),
        _ => None,
    };
    v.into_iter().map(|(k, x)| (k.to_string(), x)).collect()
}

/// Box-smoothed residual of one frame (weighted mean over the window's
/// used pixels) and the window's total weight.
fn smooth(w: &[f64], r: &[f64], width: usize, height: usize) -> (Vec<f64>, Vec<f64>) {
    let h = SMOOTH_PX / 2;
    let mut s = vec![0.0; w.len()];
    let mut sw = vec![0.0; w.len()];
    for y in 0..height {
        for x in 0..width {
            let p = y * width + x;
            if w[p] <= 0.0 {
                continue;
            }
            let (mut a, mut b) = (0.0, 0.0);
            for yy in y.saturating_sub(h)..(y + h + 1).min(height) {
                for xx in x.saturating_sub(h)..(x + h + 1).min(width) {
                    let q = yy * width + xx;
                    a += w[q] * r[q];
                    b += w[q];
                }
            }
            s[p] = a / b;
            sw[p] = b;
        }
    }
    (s, sw)
}

/// What is left of a residual (see [`Left`]).
fn leftover(d: &super::data::Data, w: &[Vec<f64>], r: &[Vec<f64>]) -> Left {
    let rms = wrms(w, r, None, &d.train);
    let n = causes::used(w, &d.train).max(1) as f64;
    let sw: f64 = d.train.iter().map(|&f| w[f].iter().sum::<f64>()).sum();
    let noise_rms = if sw > 0.0 { (n / sw).sqrt() } else { 0.0 };
    let (mut chi_s, mut sm2, mut sws) = (0.0, 0.0, 0.0);
    for &f in &d.train {
        let (s, ws) = smooth(&w[f], &r[f], d.width, d.height);
        for p in 0..s.len() {
            if w[f][p] > 0.0 {
                // Each smoothed value of white noise has variance 1 / ws.
                chi_s += ws[p] * s[p] * s[p];
                sm2 += w[f][p] * s[p] * s[p];
                sws += w[f][p];
            }
        }
    }
    let chi = causes::ssr(w, r, None, &d.train);
    let structure_index = if chi > 0.0 { (chi_s / chi).sqrt() } else { 0.0 };
    Left {
        rms,
        noise_rms,
        smoothed_rms: if sws > 0.0 { (sm2 / sws).sqrt() } else { 0.0 },
        structure_index,
        has_structure: structure_index > STRUCTURE_INDEX,
    }
}
