//! The library of candidate causes: one file per cause, each a
//! [`Cause`]. A cause says which residual it explains ([`Quantity`]), and
//! fits its parameters to the residual left on the training frames,
//! returning its signature on every frame (training and held-out) with
//! those parameters: what it predicts the residual to be.

use super::data::{Data, Twin};
use crate::error::Result;
use std::collections::BTreeMap;

pub mod amplitude_bias;
pub mod fpn;
pub mod intrinsics;
pub mod multipath;
pub mod noise;
pub mod psf;
pub mod range_offset;
pub mod vignetting;
pub mod wiggling;

/// Which residual a cause explains.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Quantity {
    /// `r_meas - r_sim`, metres.
    Range,
    /// `ln(A_meas / A_sim)`.
    LogAmplitude,
    /// `ln(sigma_meas / sigma_law)`: the temporal spread of range per
    /// amplitude bin against the noise law's (the `noise` cause; no twin).
    LogSpread,
    /// The reprojection error of a recording's per-pixel rays through the
    /// lens model, px (the `intrinsics` cause; no twin).
    ReprojectionPx,
}

impl Quantity {
    pub fn label(self) -> &'static str {
        match self {
            Quantity::Range => "range",
            Quantity::LogAmplitude => "log_amplitude",
            Quantity::LogSpread => "log_spread",
            Quantity::ReprojectionPx => "reprojection_px",
        }
    }

    /// The weights of this residual (per frame and pixel; none for
    /// `LogSpread`, whose residual is per amplitude bin: [`Block`]).
    pub fn weights(self, d: &Data) -> &[Vec<f64>] {
        match self {
            Quantity::Range => &d.w_range,
            Quantity::LogAmplitude => &d.w_amp,
            Quantity::LogSpread | Quantity::ReprojectionPx => &[],
        }
    }
}

/// A cause fitted to the training frames.
#[derive(Debug, Clone)]
pub struct Fitted {
    /// Fitted parameters, with the names of the profile's keys under
    /// `sensor.<name>` where the cause is in the sensor model.
    pub parameters: BTreeMap<String, f64>,
    /// The main parameter's name (the one the tests hold to 20 %).
    pub main: &'static str,
    /// Free parameters of the fit (the information criterion's `k`).
    pub k: usize,
    /// Predicted residual per frame (all frames) and pixel.
    pub signature: Vec<Vec<f64>>,
    /// What the cause predicts for the other residual (wiggling and the
    /// rendered causes change the amplitude too): subtracted with the
    /// signature when the cause is named, not part of its criterion.
    pub side: Option<Vec<Vec<f64>>>,
    /// `--set` style assignments that put the fitted cause into the
    /// profile (empty for a cause outside the sensor model).
    pub profile_sets: Vec<String>,
    /// What the reader should know (a cause outside the sensor model, an
    /// equivalent cause, a stability figure).
    pub notes: Vec<String>,
    /// The change of the main parameter from the starting model, fitted on
    /// each time-ordered half of the training frames (the consistency
    /// check: a camera's defect is the same in both). `None` when the
    /// cause checks its own consistency (fpn).
    pub halves: Option<(f64, f64)>,
    /// Set by a cause that checks its own consistency (fpn): why it fails.
    pub inconsistent: Option<String>,
    /// A per-pixel table (fpn's offsets), written beside the diagnosis.
    pub pixel_map: Option<Vec<f64>>,
    /// A cause judged on a residual of its own (the noise law's log spread
    /// per amplitude bin), not on the frames' range or amplitude: its
    /// figures, computed by the cause. Its `signature` is then empty.
    pub block: Option<Block>,
}

/// The criterion's inputs and the held-out check of a cause with a
/// residual of its own ([`Fitted::block`]).
#[derive(Debug, Clone)]
pub struct Block {
    /// The residual's data points (amplitude bins).
    pub n: usize,
    /// Weighted sums of squares before and after the fit.
    pub ssr_before: f64,
    pub ssr_after: f64,
    pub held_out: super::HeldOut,
}

/// A candidate cause.
pub trait Cause: Sync {
    /// Its `sensor.<name>` key, or a documented name outside the sensor
    /// model (`range_offset`, `amplitude_bias`).
    fn name(&self) -> &'static str;
    /// Whether the sensor model has it (`sensor.<name>`).
    fn in_sensor_model(&self) -> bool {
        true
    }
    fn quantity(&self) -> Quantity;
    /// One line: what its signature is.
    fn signature(&self) -> &'static str;
    /// Fits it to `resid` (this cause's quantity, every frame) on the
    /// training frames `cx.data.train`. `None`: it cannot be fitted here
    /// (too few pixels, or no stable pattern).
    fn fit(&self, cx: &Context, resid: &[Vec<f64>]) -> Result<Option<Fitted>>;
}

/// What a fit may use: the data, and the twin to render variants of the
/// baseline.
pub struct Context<'a> {
    pub data: &'a Data,
    pub twin: &'a Twin,
    pub bar: &'a indicatif::ProgressBar,
    /// Renders already made, by profile: a cause re-fitted in a later round
    /// renders nothing again.
    pub cache: std::sync::Mutex<Vec<(String, std::sync::Arc<Vec<super::data::SimFrame>>)>>,
}

impl<'a> Context<'a> {
    pub fn new(data: &'a Data, twin: &'a Twin, bar: &'a indicatif::ProgressBar) -> Self {
        Context { data, twin, bar, cache: Default::default() }
    }

    /// Every frame rendered through `profile` (cached).
    pub fn render(&self, profile: &tofpipe_sim::profile::CameraProfile) -> Result<std::sync::Arc<Vec<super::data::SimFrame>>> {
        let key = format!("{profile:?}");
        if let Ok(c) = self.cache.lock()
            && let Some((_, r)) = c.iter().find(|(k, _)| *k == key)
        {
            return Ok(r.clone());
        }
        let r = std::sync::Arc::new(self.twin.render(profile)?);
        if let Ok(mut c) = self.cache.lock() {
            c.push((key, r.clone()));
        }
        Ok(r)
    }
}

/// Every cause, in the order used to break ties.
pub fn library() -> Vec<Box<dyn Cause>> {
    vec![
        Box::new(range_offset::RangeOffset),
        Box::new(wiggling::Wiggling),
        Box::new(vignetting::Vignetting),
        Box::new(amplitude_bias::AmplitudeBias),
        Box::new(psf::Psf),
        Box::new(multipath::Multipath),
        Box::new(fpn::Fpn),
        Box::new(noise::NoiseCause),
    ]
}

/// The names of every cause, as in `diagnosis.json`.
pub fn names() -> Vec<&'static str> {
    library().iter().map(|c| c.name()).collect()
}

/// A residual or signature: per frame, per pixel.
pub type Maps = Vec<Vec<f64>>;

/// Weighted linear least squares over the frames `frames`: the `K`
/// coefficients `c` minimising `sum w (y - c . x)^2`, with `x = basis(frame,
/// pixel)`. `None` when the normal equations are singular.
pub fn lsq<const K: usize>(w: &[Vec<f64>], y: &[Vec<f64>], frames: &[usize], basis: impl Fn(usize, usize) -> [f64; K]) -> Option<[f64; K]> {
    let mut a = [[0.0f64; K]; K];
    let mut b = [0.0f64; K];
    for &f in frames {
        for (p, &wp) in w[f].iter().enumerate() {
            if wp <= 0.0 {
                continue;
            }
            let x = basis(f, p);
            for i in 0..K {
                b[i] += wp * x[i] * y[f][p];
                for j in 0..K {
                    a[i][j] += wp * x[i] * x[j];
                }
            }
        }
    }
    solve(a, b)
}

/// Gaussian elimination with partial pivoting.
pub fn solve<const K: usize>(mut a: [[f64; K]; K], mut b: [f64; K]) -> Option<[f64; K]> {
    let scale = (0..K).map(|i| a[i][i].abs()).fold(0.0, f64::max);
    if scale <= 0.0 || !scale.is_finite() {
        return None;
    }
    for col in 0..K {
        let piv = (col..K).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[piv][col].abs() <= 1e-12 * scale {
            return None;
        }
        a.swap(col, piv);
        b.swap(col, piv);
        for r in col + 1..K {
            let f = a[r][col] / a[col][col];
            let pivot_row = a[col];
            for (x, y) in a[r][col..].iter_mut().zip(&pivot_row[col..]) {
                *x -= f * y;
            }
            b[r] -= f * b[col];
        }
    }
    let mut x = [0.0; K];
    for r in (0..K).rev() {
        let s: f64 = (r + 1..K).map(|c| a[r][c] * x[c]).sum();
        x[r] = (b[r] - s) / a[r][r];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// The time-ordered halves of the training frames.
pub fn halves(train: &[usize], times: &[f64]) -> (Vec<usize>, Vec<usize>) {
    let mut t = train.to_vec();
    t.sort_by(|&a, &b| times[a].total_cmp(&times[b]).then(a.cmp(&b)));
    let mid = t.len() / 2;
    (t[..mid].to_vec(), t[mid..].to_vec())
}

/// Weighted sum of squares of `resid - sig` over `frames`.
pub fn ssr(w: &[Vec<f64>], resid: &[Vec<f64>], sig: Option<&[Vec<f64>]>, frames: &[usize]) -> f64 {
    let mut s = 0.0;
    for &f in frames {
        for (p, &wp) in w[f].iter().enumerate() {
            if wp > 0.0 {
                let r = resid[f][p] - sig.map_or(0.0, |g| g[f][p]);
                s += wp * r * r;
            }
        }
    }
    s
}

/// Pixels used (non-zero weight) over `frames`.
pub fn used(w: &[Vec<f64>], frames: &[usize]) -> usize {
    frames.iter().map(|&f| w[f].iter().filter(|&&x| x > 0.0).count()).sum()
}

/// A signature `value(frame, pixel)` on every frame, 0 where unused.
pub fn per_pixel(d: &Data, w: &[Vec<f64>], value: impl Fn(usize, usize) -> f64) -> Vec<Vec<f64>> {
    (0..d.measured.len()).map(|f| (0..d.pixels()).map(|p| if w[f][p] > 0.0 { value(f, p) } else { 0.0 }).collect()).collect()
}

/// 1 where either residual uses the pixel, else 0.
pub fn any_weight(d: &Data) -> Vec<Vec<f64>> {
    d.w_range
        .iter()
        .zip(&d.w_amp)
        .map(|(a, b)| a.iter().zip(b).map(|(x, y)| if *x > 0.0 || *y > 0.0 { 1.0 } else { 0.0 }).collect())
        .collect()
}

/// The difference of two renders' range (wrapped) or log amplitude, per
/// frame and pixel, 0 where unused.
pub fn render_difference(d: &Data, q: Quantity, a: &[super::data::SimFrame], b: &[super::data::SimFrame]) -> Vec<Vec<f64>> {
    let w = q.weights(d);
    let amb = d.ambiguity_m();
    per_pixel(d, w, |f, p| match q {
        Quantity::Range => super::data::wrap(a[f].range[p] as f64 - b[f].range[p] as f64, amb),
        Quantity::LogAmplitude => {
            let r = a[f].amplitude[p] as f64 / b[f].amplitude[p] as f64;
            if r > 0.0 && r.is_finite() { r.ln() } else { 0.0 }
        }
        // no per-pixel residual: the noise law's is per amplitude bin
        Quantity::LogSpread | Quantity::ReprojectionPx => 0.0,
    })
}

/// The factor `s` minimising `sum w (y - s g)^2` over `frames`.
pub fn scale_fit(w: &[Vec<f64>], y: &[Vec<f64>], g: &[Vec<f64>], frames: &[usize]) -> Option<f64> {
    lsq::<1>(w, y, frames, |f, p| [g[f][p]]).map(|c| c[0])
}
