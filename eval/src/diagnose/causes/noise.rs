//! `noise` (`sensor.noise` with `sensor.radiometry`): the camera's
//! temporal noise law, from the spread of range over several frames of a
//! static scene ([`crate::diagnose::spread`]). It needs no twin: only
//! frames of one pose. A recording of a single (averaged) frame has its
//! law fitted to the spread between neighbouring pixels instead
//! ([`crate::diagnose::spatial`], [`assess_bins`], [`SpreadStatistic`]).
//!
//! The sim's law (`sim/src/sensor/noise.rs`; the grasping paper section
//! II.A, eq. 1, with the sampling window's 2 / pi) for a pixel of
//! amplitude `A` counts, offset `B = A / m` counts (no ambient light; m the
//! demodulation contrast), `e` electrons per count, read noise `r`
//! electrons and the ADC's step (1 count):
//!
//! ```text
//! sigma = c / (4 pi f) sqrt((alpha A + beta) / 2) / A
//! alpha = 1 / (m e)                  shot noise, counts
//! beta  = (r / e)^2 + 1 / 12         read noise and quantisation, counts^2
//! ```
//!
//! `alpha` and `beta` are fitted (k = 2) to the binned spread of the
//! training frames by iteratively reweighted least squares on `sigma^2 A^2`
//! (relative errors, which is least squares on `ln sigma` to first order),
//! with `beta` held at or above its quantisation floor. Only `m e` is
//! measurable from the shot term: `m` stays the starting profile's, and
//! the fit sets `electrons_per_count = 1 / (m alpha)` and `read_noise_e =
//! e sqrt(beta - 1/12)`. So that the frames keep their amplitudes in
//! counts, `electrons_per_unit_s` and `full_well_e` are scaled with `e`.
//!
//! Its residual is `ln(sigma_bin / sigma_law(A_bin))` per amplitude bin,
//! weighted by `1 / sd(ln sigma_bin)^2`; `n` is the number of bins. The
//! criterion and the halves' consistency are those of every cause
//! (`rank`); in addition the fitted law must change the predicted spread
//! by [`MIN_LOG_CHANGE`] rms over the bins. The held-out check is the
//! weighted rms of that residual over the bins of the held-out frames
//! (groups of at least two held-out frames of one pose).

use super::{Block, Cause, Context, Fitted, Quantity, halves};
use crate::diagnose::HeldOut;
use crate::diagnose::spread::{self, Bin, FrameView};
use crate::error::Result;
use tofpipe_sim::profile::{C, CameraProfile};

pub struct NoiseCause;

/// The least rms change of `ln sigma` over the training bins for the
/// noise law to be named: 5 %, the size of the law's own spread between
/// pixels of one amplitude (the wiggling's slope changes the range noise
/// by up to `4 h3`, 5 % for the sr4000's h3; assumed as the threshold).
pub const MIN_LOG_CHANGE: f64 = 0.05;
/// The fewest amplitude bins a fit needs (two parameters and a check).
pub const MIN_BINS: usize = 4;

/// The noise law in counts (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Law {
    /// `c / (4 pi f)`, m per radian of phase over 2.
    pub k0_m: f64,
    pub alpha: f64,
    pub beta: f64,
}

impl Law {
    /// The law of a profile's parameters (as if `sensor.noise` were on).
    pub fn of(p: &CameraProfile) -> Law {
        let r = &p.sensor.radiometry;
        let n = &p.sensor.noise;
        let e = r.electrons_per_count;
        let alpha = if n.shot { 1.0 / (r.demodulation_contrast * e) } else { 0.0 };
        Law { k0_m: C / (4.0 * std::f64::consts::PI * p.modulation_hz), alpha, beta: (n.read_noise_e / e).powi(2) + quantisation(p) }
    }

    /// The range spread (m) at amplitude `a` counts.
    pub fn sigma_m(&self, a: f64) -> f64 {
        self.k0_m * ((self.alpha * a + self.beta).max(0.0) / 2.0).sqrt() / a
    }
}

/// The quantisation term of `beta` (counts^2): one count's step.
fn quantisation(p: &CameraProfile) -> f64 {
    if p.sensor.quantization.enabled { 1.0 / 12.0 } else { 0.0 }
}

/// Weighted sum of squares of `ln(sigma_bin / sigma_law)` and the sum of
/// the weights.
pub fn log_ssr(bins: &[Bin], law: &Law) -> (f64, f64) {
    let (mut s, mut sw) = (0.0, 0.0);
    for b in bins {
        let w = 1.0 / (b.log_sd * b.log_sd);
        let r = (b.sigma_m / law.sigma_m(b.amplitude)).ln();
        if r.is_finite() {
            s += w * r * r;
            sw += w;
        }
    }
    (s, sw)
}

/// Weighted rms of `ln(sigma_bin / sigma_law)`.
pub fn log_rms(bins: &[Bin], law: &Law) -> f64 {
    let (s, sw) = log_ssr(bins, law);
    if sw > 0.0 { (s / sw).sqrt() } else { f64::NAN }
}

/// Fits `alpha` and `beta` (module docs); `None` with fewer than
/// [`MIN_BINS`] bins or no positive shot term.
pub fn fit_law(bins: &[Bin], start: &Law, beta_min: f64) -> Option<Law> {
    if bins.len() < MIN_BINS {
        return None;
    }
    let k2 = start.k0_m * start.k0_m;
    // y = 2 A^2 sigma^2 / k0^2 = alpha A + beta
    let y: Vec<f64> = bins.iter().map(|b| 2.0 * (b.amplitude * b.sigma_m).powi(2) / k2).collect();
    let (mut alpha, mut beta) = (start.alpha.max(1e-9), start.beta.max(beta_min));
    for _ in 0..30 {
        let (mut saa, mut sa, mut s1, mut say, mut sy) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (b, &yb) in bins.iter().zip(&y) {
            let pred = (alpha * b.amplitude + beta).max(1e-12);
            // sd of sigma^2 relative: 2 sd(ln sigma)
            let w = 1.0 / (4.0 * b.log_sd * b.log_sd * pred * pred);
            let a = b.amplitude;
            saa += w * a * a;
            sa += w * a;
            s1 += w;
            say += w * a * yb;
            sy += w * yb;
        }
        let (na, nb) = match super::solve([[saa, sa], [sa, s1]], [say, sy]) {
            Some([a, b]) if b >= beta_min => (a, b),
            // beta at its floor: alpha alone
            _ => ((say - beta_min * sa) / saa, beta_min),
        };
        if !(na > 0.0 && na.is_finite()) {
            return None;
        }
        let done = (na - alpha).abs() <= 1e-10 * alpha && (nb - beta).abs() <= 1e-10 * beta.max(1e-12);
        (alpha, beta) = (na, nb);
        if done {
            break;
        }
    }
    Some(Law { alpha, beta, ..*start })
}

/// The profile parameters of a fitted law: `(electrons_per_count,
/// read_noise_e)`.
pub fn parameters_of(law: &Law, start: &CameraProfile) -> (f64, f64) {
    let e = 1.0 / (start.sensor.radiometry.demodulation_contrast * law.alpha);
    let r = e * (law.beta - quantisation(start)).max(0.0).sqrt();
    (e, r)
}

/// `--set` assignments that put a fitted law into `start` with the
/// frames' amplitudes in counts unchanged.
pub fn profile_sets(law: &Law, start: &CameraProfile) -> Vec<String> {
    let (e, r) = parameters_of(law, start);
    let g = e / start.sensor.radiometry.electrons_per_count;
    vec![
        "sensor.noise.enabled=true".into(),
        "sensor.noise.shot=true".into(),
        format!("sensor.noise.read_noise_e={r}"),
        format!("sensor.radiometry.electrons_per_count={e}"),
        format!("sensor.radiometry.electrons_per_unit_s={}", start.sensor.radiometry.electrons_per_unit_s * g),
        format!("sensor.saturation.full_well_e={}", start.sensor.saturation.full_well_e * g),
    ]
}

/// Frames of static poses: the frames, which of them share a pose, and
/// which train and which are held out.
pub struct StaticFrames<'a> {
    pub frames: Vec<FrameView<'a>>,
    /// Frames of one pose, each group in time order.
    pub groups: Vec<Vec<usize>>,
    pub train: Vec<usize>,
    pub held: Vec<usize>,
    /// Frame times (s), for the halves of the training frames.
    pub times: Vec<f64>,
    pub gate_counts: f64,
    pub ambiguity_m: f64,
    /// The amplitude of a pixel is taken as `A / r^exponent` (0: as given;
    /// 2: an export whose amplitude is distance-compensated,
    /// [`amplitude_exponent`]).
    pub amplitude_exponent: f64,
}

/// Exponents tried by [`amplitude_exponent`].
pub const EXPONENTS: [f64; 9] = [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0];

/// The exponent `p` for which the spread at amplitude `A / r^p` depends
/// least on range (`spread::range_dependence`), with that figure for `p`
/// and for 0. The noise law has the spread depend on the sensor's
/// amplitude alone, so a recording whose amplitude was rescaled with range
/// by its export shows the rescaling here.
pub fn amplitude_exponent(s: &StaticFrames) -> Option<(f64, f64, f64)> {
    let groups: Vec<&Vec<usize>> = s.groups.iter().filter(|g| g.iter().filter(|i| s.train.contains(i)).count() >= 2).collect();
    let mut best: Option<(f64, f64)> = None;
    let mut at0 = f64::NAN;
    for p in EXPONENTS {
        let (mut samples, mut ranges) = (Vec::new(), Vec::new());
        for g in &groups {
            let views: Vec<FrameView> = g.iter().filter(|i| s.train.contains(i)).map(|&i| s.frames[i]).collect();
            samples.extend(spread::group_samples_scaled(&views, s.gate_counts, s.ambiguity_m, p));
            ranges.extend(spread::group_ranges(&views, s.gate_counts, s.ambiguity_m));
        }
        let v = spread::range_dependence(&samples, &ranges);
        if p == 0.0 {
            at0 = v;
        }
        if v.is_finite() && best.is_none_or(|b| v < b.1) {
            best = Some((p, v));
        }
    }
    best.map(|(p, v)| (p, v, at0))
}

impl<'a> StaticFrames<'a> {
    /// The static frames of a dataset's diagnosis.
    pub fn of_data(d: &'a crate::diagnose::data::Data) -> StaticFrames<'a> {
        StaticFrames {
            frames: d.measured.iter().map(|m| FrameView { range: &m.range, amplitude: &m.amplitude }).collect(),
            groups: d.groups.clone(),
            train: d.train.clone(),
            held: d.held.clone(),
            times: d.times.clone(),
            gate_counts: d.gate_counts,
            ambiguity_m: d.ambiguity_m(),
            amplitude_exponent: 0.0,
        }
    }

    /// The bins of the groups restricted to `frames`.
    pub fn bins_of(&self, frames: &[usize]) -> Vec<Bin> {
        let keep: std::collections::BTreeSet<usize> = frames.iter().copied().collect();
        let groups: Vec<Vec<usize>> = self.groups.iter().map(|g| g.iter().copied().filter(|i| keep.contains(i)).collect()).collect();
        spread::bins(&spread::samples_of(&groups, |i| self.frames[i], self.gate_counts, self.ambiguity_m, self.amplitude_exponent))
    }

    /// Whether any group has two frames among `frames`.
    pub fn has_spread(&self, frames: &[usize]) -> bool {
        self.groups.iter().any(|g| g.iter().filter(|i| frames.contains(i)).count() >= 2)
    }
}

/// The noise law fitted to static frames, with everything the ranking
/// and the report need.
#[derive(Debug, Clone)]
pub struct Assessment {
    pub start: Law,
    pub fitted: Law,
    pub train_bins: Vec<Bin>,
    pub held_bins: Vec<Bin>,
    /// The spread the law was fitted to.
    pub statistic: SpreadStatistic,
    pub fitted_cause: Fitted,
}

/// Which spread the noise law is fitted to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SpreadStatistic {
    /// Over the frames of one pose (`spread`).
    Temporal,
    /// Between neighbouring pixels of one frame (`spatial`).
    Spatial,
}

impl SpreadStatistic {
    pub fn label(self) -> &'static str {
        match self {
            SpreadStatistic::Temporal => "temporal",
            SpreadStatistic::Spatial => "spatial",
        }
    }
}

/// The binned spread a law is fitted to: the training bins, the held-out
/// bins, and the bins of the training data's two halves (for the
/// consistency check; `None` where there are no halves).
pub struct SpreadBins {
    pub statistic: SpreadStatistic,
    pub train: Vec<Bin>,
    pub held: Vec<Bin>,
    pub halves: Option<(Vec<Bin>, Vec<Bin>)>,
    /// What the training bins are, for the notes ("training frames").
    pub train_is: String,
    /// What the halves are, for the notes ("the training frames").
    pub halves_are: String,
}

/// Fits the law on the training frames of `s` from the starting profile
/// `start`; `None` when the training frames have no two frames of one
/// pose or too few bins.
pub fn assess(s: &StaticFrames, start: &CameraProfile) -> Option<Assessment> {
    if !s.has_spread(&s.train) {
        return None;
    }
    let (ha, hb) = halves(&s.train, &s.times);
    let bins = SpreadBins {
        statistic: SpreadStatistic::Temporal,
        train: s.bins_of(&s.train),
        held: s.bins_of(&s.held),
        halves: Some((s.bins_of(&ha), s.bins_of(&hb))),
        train_is: "training frames".into(),
        halves_are: "the training frames".into(),
    };
    assess_bins(bins, start)
}

/// Fits the law to binned spreads (`assess` for the temporal spread of
/// static frames; the spatial spread of single frames,
/// `diagnose::spatial`, comes here directly); `None` with too few bins.
pub fn assess_bins(bins: SpreadBins, start: &CameraProfile) -> Option<Assessment> {
    let SpreadBins { statistic, train: train_bins, held: held_bins, halves, train_is, halves_are } = bins;
    let law0 = Law::of(start);
    let qmin = quantisation(start);
    let law = fit_law(&train_bins, &law0, qmin)?;
    let e0 = start.sensor.radiometry.electrons_per_count;
    let (e, r) = parameters_of(&law, start);
    let (la, lb) = match &halves {
        Some((a, b)) => (fit_law(a, &law0, qmin), fit_law(b, &law0, qmin)),
        None => (None, None),
    };
    let halves = la.zip(lb).map(|(a, b)| (parameters_of(&a, start).0 - e0, parameters_of(&b, start).0 - e0));
    let (before, _) = log_ssr(&train_bins, &law0);
    let (after, _) = log_ssr(&train_bins, &law);
    let held_out = HeldOut { quantity: Quantity::LogSpread, rms_before: log_rms(&held_bins, &law0), rms_after: log_rms(&held_bins, &law) };
    let change = {
        let v: Vec<f64> = train_bins.iter().map(|b| (law.sigma_m(b.amplitude) / law0.sigma_m(b.amplitude)).ln().powi(2)).collect();
        (v.iter().sum::<f64>() / v.len().max(1) as f64).sqrt()
    };
    let mut notes = vec![
        format!(
            "{} spread over {} amplitude bins of {:.0} - {:.0} counts ({train_is}); held-out bins: {}",
            statistic.label(),
            train_bins.len(),
            train_bins.first().map_or(f64::NAN, |b| b.amplitude),
            train_bins.last().map_or(f64::NAN, |b| b.amplitude),
            held_bins.len()
        ),
        format!(
            "shot term alpha = {:.5} counts (start {:.5}), floor beta = {:.3} counts^2 (start {:.3}); only demodulation_contrast * electrons_per_count is measurable, the contrast is kept at {}",
            law.alpha, law0.alpha, law.beta, law0.beta, start.sensor.radiometry.demodulation_contrast
        ),
        format!("the fitted law changes the predicted spread by {:.1} % rms over the bins", 100.0 * change),
        "electrons_per_unit_s and full_well_e are scaled with electrons_per_count, so that amplitudes in counts stay as they are".into(),
    ];
    if !start.sensor.noise.enabled {
        notes.push("the starting profile has sensor.noise off; its parameters were taken as the starting law".into());
    }
    if held_bins.is_empty() {
        notes.push(match statistic {
            SpreadStatistic::Temporal => {
                "no held-out check: no pose has two held-out frames (hold out whole groups, e.g. every:2 or recording:PATH)".into()
            }
            SpreadStatistic::Spatial => "no held-out check: give another recording of the camera (recording:PATH)".into(),
        });
    }
    // The halves' consistency, on the law's prediction: alpha and beta
    // trade off against each other where one term dominates, and the
    // halves of the training frames (earlier and later poses) see
    // different amplitudes, so their electrons_per_count alone can differ
    // while their laws agree.
    let rms_log = |a: &Law, b: &Law| {
        let v: Vec<f64> = train_bins.iter().map(|x| (a.sigma_m(x.amplitude) / b.sigma_m(x.amplitude)).ln().powi(2)).collect();
        (v.iter().sum::<f64>() / v.len().max(1) as f64).sqrt()
    };
    let disagreement = la.zip(lb).map(|(a, b)| rms_log(&a, &b));
    if disagreement.is_none() {
        notes.push(format!("no consistency check: a half of {halves_are} has too few amplitude bins"));
    }
    if let Some(dis) = disagreement {
        notes.push(format!(
            "the laws fitted on the two halves of {halves_are} differ by {:.1} % rms over the bins (electrons_per_count change {:.4} against {:.4})",
            100.0 * dis,
            halves.map_or(f64::NAN, |h| h.0),
            halves.map_or(f64::NAN, |h| h.1)
        ));
    }
    let inconsistent = if change < MIN_LOG_CHANGE {
        Some(format!(
            "the fitted law changes the predicted spread by only {:.1} % rms (at least {:.0} %)",
            100.0 * change,
            100.0 * MIN_LOG_CHANGE
        ))
    } else {
        match disagreement {
            Some(dis) if dis > crate::diagnose::rank::MAX_HALF_DISAGREEMENT * change => Some(format!(
                "inconsistent: the laws fitted on the two halves of {halves_are} differ by {:.1} % rms, more than half the change ({:.1} %)",
                100.0 * dis,
                100.0 * change
            )),
            _ => None,
        }
    };
    let fitted_cause = Fitted {
        parameters: [
            ("electrons_per_count".to_string(), e),
            ("read_noise_e".to_string(), r),
            ("shot_variance_scale".to_string(), law.alpha / law0.alpha),
        ]
        .into(),
        main: "electrons_per_count",
        k: 2,
        signature: Vec::new(),
        side: None,
        profile_sets: profile_sets(&law, start),
        notes,
        // checked on the laws' prediction instead (above)
        halves: None,
        inconsistent,
        pixel_map: None,
        block: Some(Block { n: train_bins.len(), ssr_before: before, ssr_after: after, held_out }),
    };
    Some(Assessment { start: law0, fitted: law, train_bins, held_bins, statistic, fitted_cause })
}

impl Cause for NoiseCause {
    fn name(&self) -> &'static str {
        "noise"
    }
    fn quantity(&self) -> Quantity {
        Quantity::LogSpread
    }
    fn signature(&self) -> &'static str {
        "temporal spread of range per amplitude bin against the noise law (frames of one pose)"
    }
    fn fit(&self, cx: &Context, _resid: &[Vec<f64>]) -> Result<Option<Fitted>> {
        Ok(assess(&StaticFrames::of_data(cx.data), &cx.twin.start).map(|a| a.fitted_cause))
    }
}
