//! Localisation along the route by a particle filter over the robot's arc
//! length `s`, comparing the confirmed landmark detections of each frame
//! with a [`LandmarkMap`]: the pipe-navigation paper, section 3.3 ("The
//! robot position is estimated by forwarding the estimated location of the
//! detected landmarks to a particle filter, which compares the detected
//! landmarks with a predefined map of the pipeline"). The paper gives no
//! details of its filter; everything below is this crate's.
//!
//! ## The filter
//!
//! - **State**: N particles `s_i` (route arc length, m) with weights `w_i`.
//!   Without a start the particles are spread uniformly over the route
//!   (stratified: one uniform draw in each of N equal slices); with one,
//!   drawn from a Gaussian around it. The run is the one whose span holds
//!   `s` ([`LandmarkMap::run_at`]).
//! - **Motion** (each frame, `dt` the time since the previous one):
//!   `s_i += v dt + sigma_v dt z_i`, `z_i` standard normal, `v` the
//!   commanded speed `speed_mps`, `sigma_v` = `speed_noise_mps`; clamped to
//!   the route.
//! - **Measurement**: the frame's landmark detections whose tracks are
//!   confirmed, each a distance `d` (h of its near point) and a [`Side`],
//!   those with `d` inside the detection window `[window_min_m,
//!   window_max_m]`. A map
//!   landmark at `a` is expected by particle `s` at `d = a - s`. Each
//!   detection `j` contributes
//!   `L_j = p_c / W + (1 - p_c) mean_k N(d_j; a_k - s, sigma)`, the mean
//!   over the map landmarks `k` of the detection's side whose prediction
//!   lies within the window widened by the gate (3 sigma), 0 if there is
//!   none; `p_c` = `clutter_probability`, `W` the window's width: a
//!   detection no landmark explains is clutter, not a zero. Each map
//!   landmark predicted inside the window by more than the gate that no
//!   detection of its side matches within the gate multiplies the
//!   likelihood by `miss_probability`: a landmark not seen is evidence, but
//!   never enough to kill a particle. Here a detection whose track is not
//!   yet confirmed counts too: a landmark being tracked is not missed for
//!   the five frames its track needs to be confirmed. One sigma serves every kind of
//!   landmark: with a sharper one for openings than for bends, a bend
//!   seen (say) 5 cm beyond its arc's start would be explained better, per
//!   frame, by an opening elsewhere on the route, and over the 27 frames a
//!   landmark spends in the window that decides between places which
//!   only the next landmark can tell apart. The weights are multiplied by the
//!   product and normalised (reset to uniform should they all vanish).
//! - **Resampling**: systematic (one uniform draw), when the effective
//!   sample size `1 / sum w_i^2` falls below `ess_fraction * N`.
//! - **Sensor resetting** (after Lenser and Veloso, "Sensor resetting
//!   localization for poorly modelled mobile robots", ICRA 2000): on a
//!   frame with a detection the belief does not explain (its predictive
//!   density, the weighted mean of its likelihood factor over the
//!   particles, below twice the clutter density), or where more than half
//!   the belief expected a landmark that was not seen, a fraction
//!   `injection_fraction` of the particles is replaced by positions the
//!   (unexplained, else all) detections imply (a map landmark of the
//!   detection's side, minus its distance), at weight `1 / N`. A filter
//!   that has lost the robot (places the landmarks seen so far cannot tell
//!   apart keep similar weights only as long as the detections fit both
//!   equally well, and a few centimetres of bias over the 27 frames a
//!   landmark spends in the window can empty the right one) finds it again
//!   at the next landmark its wrong place does not explain; a filter that
//!   explains its detections is left alone.
//! - **Estimate**: the particles sorted by `s` split into clusters wherever
//!   two neighbours lie more than `cluster_gap_m` apart; each cluster is a
//!   hypothesis with its weight, weighted mean and standard deviation.
//!   `arc_m` and `std_m` are those of the heaviest; hypotheses of at least
//!   `min_hypothesis_weight` are listed, heaviest first, so that an
//!   ambiguous map keeps several.
//!
//! Every draw comes from one PCG64 generator seeded with `seed`: the same
//! map, configuration and measurements give the same bits.
//!
//! ## Settings (`[localisation]` of a navigation configuration)
//!
//! | field                   | default | valid        | unit | source |
//! |-------------------------|---------|--------------|------|--------|
//! | `speed_mps`             | 0.30    | [0, 100]     | m/s  | the pipe-navigation paper, Table 1 (odometry 0.27-0.34 m/s); the speed of tofpipe's scenes |
//! | `speed_noise_mps`       | 0.03    | [0, 100]     | m/s  | assumed: the spread of the paper's odometry speeds, 10 % |
//! | `particles`             | 1000    | [1, 1e6]     | particles | assumed |
//! | `ess_fraction`          | 0.5     | [0, 1]       |      | assumed (a common choice) |
//! | `injection_fraction`    | 0.02    | [0, 1]       |      | assumed |
//! | `measurement_sigma_m`   | 0.08    | (0, 10]      | m    | assumed: the detector's errors on rendered frames (see field) |
//! | `window_min_m`          | 0.7     | [0, 100], below `window_max_m` | m | the pipe-navigation paper, section 5.3: nearer than 0.6-0.7 m the pipe no longer fills the view |
//! | `window_max_m`          | 1.5     | (0, 100]     | m    | the pipe-navigation paper, section 5.1.2: the fit uses points nearer than 1.5 m |
//! | `clutter_probability`   | 0.05    | (0, 1]       |      | assumed |
//! | `miss_probability`      | 0.5     | (0, 1]       |      | assumed (see field) |
//! | `seed`                  | 0       | [0, 9.2e18]  |      | this crate |
//! | `cluster_gap_m`         | 0.25    | (0, 1e6]     | m    | assumed: ten times the spread of a converged filter |
//! | `min_hypothesis_weight` | 0.01    | [0, 1]       |      | assumed |

use crate::error::{CoreError, Result};
use crate::map::{LandmarkMap, MapRun};
use crate::tomldoc::{FieldError, Limit, fmt_num};
use crate::track::Side;
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// A detection matches a prediction within this many sigmas.
pub const MATCH_GATE_SIGMAS: f64 = 3.0;

/// A detection is unexplained when the belief's predictive density for it
/// (the mean over the particles of its likelihood factor) is below this
/// many times the clutter density: the belief then gives it no better a
/// landmark explanation than clutter has.
pub const UNEXPLAINED_CLUTTER_RATIO: f64 = 2.0;

/// Sensor resetting also runs where more than this fraction of the belief
/// expected a landmark that no detection came for.
pub const MISSED_BELIEF_FRACTION: f64 = 0.5;

/// The particle filter's settings (module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LocalisationConfig {
    /// Commanded speed along the route (m/s): 0.30. The pipe-navigation
    /// paper's platform moved "with constant speed" (section 4), 0.27 to
    /// 0.34 m/s by tape measure and stopwatch (Table 1); every scene in
    /// `scenes/` drives at 0.30 m/s.
    pub speed_mps: f64,
    /// Standard deviation of the true speed about the commanded one, drawn
    /// afresh each frame (m/s). Assumed: 0.03, the spread of the paper's
    /// odometry speeds (10 %): a random walk of about 3 cm over the 3 m
    /// between landmarks.
    pub speed_noise_mps: f64,
    /// Number of particles. Assumed: 1000, about one per centimetre on a
    /// 10 m route before the first landmark.
    pub particles: usize,
    /// Resample when the effective sample size falls below this fraction
    /// of `particles`. Assumed: 0.5.
    pub ess_fraction: f64,
    /// Fraction of the particles replaced, on each frame with a detection
    /// the belief does not explain, by positions that detection implies
    /// (sensor resetting, module docs). Assumed: 0.02, 20 of 1000
    /// particles, a few per landmark of the detection's side on the routes
    /// of `scenes/`: the right place gets some on the first such frame.
    pub injection_fraction: f64,
    /// Standard deviation of a detection's distance about the map's (m),
    /// bends and openings alike (module docs). Assumed: 0.08. In the
    /// window, on frames of `network.toml`, openings come out within 8 mm
    /// (`ideal`) and 10 cm (`sr3000`) of the truth, bends 2.5 to 7 cm
    /// (`ideal`) and up to 11 cm (`sr3000`) beyond the start of their arc,
    /// where the map (like the truth) puts them: the wall leaves the
    /// straight pipe's model by the detector's 3 cm only some way into the
    /// arc. That bias is the same in every frame of a landmark, so the
    /// frames' likelihoods multiply it: with 0.03 or 0.05 the first bend
    /// of `network.toml` (seen from the route's start, where the right
    /// place has no room behind it to absorb the bias) went to the wrong
    /// place for two or three filter seeds of eight on `ideal` frames (with
    /// 0.03 for all eight on `sr3000` frames); with 0.08 for none, and the
    /// error after the second landmark fell (NAV.md).
    pub measurement_sigma_m: f64,
    /// Nearest distance a detection is used at (m): the pipe-navigation
    /// paper, section 5.3, loses the pipe model nearer than 0.6-0.7 m.
    pub window_min_m: f64,
    /// Farthest distance a detection is used at (m): the fit's range gate,
    /// the pipe-navigation paper, section 5.1.2.
    pub window_max_m: f64,
    /// Probability that a detection is clutter (explained by no map
    /// landmark). Assumed: 0.05; it keeps a wrong detection from zeroing
    /// the weights of the right particles.
    pub clutter_probability: f64,
    /// Likelihood factor of a map landmark expected well inside the window
    /// but not detected. Assumed: 0.5: the detector may miss a landmark in
    /// a frame (on `sr3000` frames of `network.toml` it found the T
    /// junction's right opening in 17 of its 27 frames in the window and
    /// the bend at the route's end in 17 of 23), but not in most of them;
    /// 0.7 gave the same figures. 1 ignores misses.
    pub miss_probability: f64,
    /// Seed of the filter's random draws (this crate: every draw is
    /// seeded, DESIGN.md).
    pub seed: u64,
    /// Two particles further apart than this (m) belong to different
    /// hypotheses. Assumed: 0.25, ten times the spread of a converged
    /// filter and well below the spacing of landmarks.
    pub cluster_gap_m: f64,
    /// Hypotheses lighter than this are not listed. Assumed: 0.01.
    pub min_hypothesis_weight: f64,
}

impl Default for LocalisationConfig {
    fn default() -> Self {
        LocalisationConfig {
            speed_mps: 0.30,
            speed_noise_mps: 0.03,
            particles: 1000,
            ess_fraction: 0.5,
            injection_fraction: 0.02,
            measurement_sigma_m: 0.08,
            window_min_m: 0.7,
            window_max_m: 1.5,
            clutter_probability: 0.05,
            miss_probability: 0.5,
            seed: 0,
            cluster_gap_m: 0.25,
            min_hypothesis_weight: 0.01,
        }
    }
}

impl LocalisationConfig {
    /// Every numeric field (as `localisation.FIELD`) with its valid range.
    pub fn numeric_fields(&self) -> Vec<(Limit, f64)> {
        vec![
            (Limit::new("localisation.speed_mps", 0.0, 100.0, "m/s"), self.speed_mps),
            (Limit::new("localisation.speed_noise_mps", 0.0, 100.0, "m/s"), self.speed_noise_mps),
            (Limit::new("localisation.particles", 1.0, 1e6, "particles"), self.particles as f64),
            (Limit::new("localisation.ess_fraction", 0.0, 1.0, "(a fraction)"), self.ess_fraction),
            (Limit::new("localisation.injection_fraction", 0.0, 1.0, "(a fraction)"), self.injection_fraction),
            (Limit::above("localisation.measurement_sigma_m", 0.0, 10.0, "m"), self.measurement_sigma_m),
            (Limit::new("localisation.window_min_m", 0.0, 100.0, "m"), self.window_min_m),
            (Limit::above("localisation.window_max_m", 0.0, 100.0, "m"), self.window_max_m),
            (Limit::above("localisation.clutter_probability", 0.0, 1.0, "(a probability)"), self.clutter_probability),
            (Limit::above("localisation.miss_probability", 0.0, 1.0, "(a likelihood factor)"), self.miss_probability),
            (Limit::new("localisation.seed", 0.0, 9.2e18, ""), self.seed as f64),
            (Limit::above("localisation.cluster_gap_m", 0.0, 1e6, "m"), self.cluster_gap_m),
            (Limit::new("localisation.min_hypothesis_weight", 0.0, 1.0, "(a fraction)"), self.min_hypothesis_weight),
        ]
    }

    /// What the ranges cannot say: the window is not empty.
    pub fn check(&self) -> std::result::Result<(), FieldError> {
        if self.window_min_m >= self.window_max_m {
            return Err(FieldError::new(
                "localisation.window_min_m",
                format!(
                    "localisation.window_min_m = {} must be below localisation.window_max_m = {}",
                    fmt_num(self.window_min_m),
                    fmt_num(self.window_max_m)
                ),
            ));
        }
        Ok(())
    }

    /// Every range and [`LocalisationConfig::check`]; errors name
    /// `<built-in>`.
    pub fn validate(&self) -> Result<()> {
        let bad = |e: FieldError| CoreError::Field { path: PathBuf::from("<built-in>"), line: None, field: e.field, message: e.message };
        for (l, v) in self.numeric_fields() {
            l.check(l.path, v).map_err(bad)?;
        }
        self.check().map_err(bad)
    }
}

/// One landmark detection of a frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Measurement {
    /// h of the landmark's near point (m).
    pub distance_m: f64,
    pub side: Side,
    /// Its track is confirmed ([`crate::track`]). Only confirmed
    /// detections are weighed; an unconfirmed one only keeps the landmark
    /// it lies near from counting as missed.
    pub confirmed: bool,
}

/// A cluster of particles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hypothesis {
    /// Weighted mean route arc length (m).
    pub arc_m: f64,
    /// Weighted standard deviation (m).
    pub std_m: f64,
    /// Sum of its particles' weights (all hypotheses sum to 1).
    pub weight: f64,
}

/// The filter's answer after a frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    /// Route arc length of the heaviest hypothesis (m).
    pub arc_m: f64,
    /// Its standard deviation (m).
    pub std_m: f64,
    /// The map run holding `arc_m`, `None` in a gap between runs.
    pub run: Option<String>,
    /// Hypotheses of at least `min_hypothesis_weight`, heaviest first.
    pub hypotheses: Vec<Hypothesis>,
}

/// One frame of `localisation.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LocalisationFrame {
    pub index: usize,
    pub time_s: f64,
    pub arc_m: f64,
    pub std_m: f64,
    pub run: Option<String>,
    /// Detections used (confirmed, inside the window).
    pub measurements: usize,
    pub hypotheses: Vec<Hypothesis>,
}

/// The particle filter (module docs).
#[derive(Debug, Clone)]
pub struct Localiser {
    cfg: LocalisationConfig,
    /// Map landmarks `(arc_m, side)` by increasing arc.
    landmarks: Vec<(f64, Side)>,
    runs: Vec<MapRun>,
    lo: f64,
    hi: f64,
    s: Vec<f64>,
    w: Vec<f64>,
    scratch: Vec<f64>,
    order: Vec<(f64, f64)>,
    used: Vec<Measurement>,
    /// The predictive density of each of `used` under the belief before
    /// the update.
    predictive: Vec<f64>,
    /// Those of `used` sensor resetting draws from.
    reset_from: Vec<Measurement>,
    rng: Pcg64,
    last_time_s: Option<f64>,
}

impl Localiser {
    /// A filter over `map`'s route, particles spread uniformly over it.
    pub fn new(map: &LandmarkMap, cfg: LocalisationConfig) -> Result<Localiser> {
        let mut l = Localiser::empty(map, cfg)?;
        let n = l.cfg.particles;
        let span = l.hi - l.lo;
        for i in 0..n {
            let u: f64 = l.rng.random();
            l.s.push(l.lo + span * (i as f64 + u) / n as f64);
        }
        Ok(l)
    }

    /// A filter whose particles start around `start_m` with standard
    /// deviation `std_m` (m), clamped to the route.
    pub fn with_start(map: &LandmarkMap, cfg: LocalisationConfig, start_m: f64, std_m: f64) -> Result<Localiser> {
        let mut l = Localiser::empty(map, cfg)?;
        if !(start_m.is_finite() && std_m.is_finite() && std_m >= 0.0) {
            return Err(CoreError::Invalid {
                path: PathBuf::from("<built-in>"),
                message: format!("localisation start {start_m} m +- {std_m} m: needs finite values and std >= 0"),
            });
        }
        for _ in 0..l.cfg.particles {
            let z: f64 = l.rng.sample(StandardNormal);
            l.s.push((start_m + std_m * z).clamp(l.lo, l.hi));
        }
        Ok(l)
    }

    fn empty(map: &LandmarkMap, cfg: LocalisationConfig) -> Result<Localiser> {
        map.validate()?;
        cfg.validate()?;
        let mut landmarks: Vec<(f64, Side)> = map.landmarks.iter().map(|l| (l.arc_m, l.side)).collect();
        landmarks.sort_by(|a, b| a.0.total_cmp(&b.0));
        let n = cfg.particles;
        Ok(Localiser {
            rng: Pcg64::seed_from_u64(cfg.seed),
            landmarks,
            runs: map.runs.clone(),
            lo: map.route_start_m(),
            hi: map.route_end_m(),
            s: Vec::with_capacity(n),
            w: vec![1.0 / n as f64; n],
            scratch: Vec::with_capacity(n),
            order: Vec::with_capacity(n),
            used: Vec::new(),
            predictive: Vec::new(),
            reset_from: Vec::new(),
            last_time_s: None,
            cfg,
        })
    }

    pub fn config(&self) -> &LocalisationConfig {
        &self.cfg
    }

    /// The particles' arc lengths (m).
    pub fn particles(&self) -> &[f64] {
        &self.s
    }

    /// The particles' normalised weights.
    pub fn weights(&self) -> &[f64] {
        &self.w
    }

    /// Motion over `dt_s` seconds at the commanded speed, with noise.
    pub fn predict(&mut self, dt_s: f64) {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return;
        }
        let (mean, sd) = (self.cfg.speed_mps * dt_s, self.cfg.speed_noise_mps * dt_s);
        for s in &mut self.s {
            let z: f64 = self.rng.sample(StandardNormal);
            *s = (*s + mean + sd * z).clamp(self.lo, self.hi);
        }
    }

    /// Weights the particles by the frame's detections (module docs);
    /// returns how many were used (inside the window).
    pub fn update(&mut self, measurements: &[Measurement]) -> usize {
        let c = &self.cfg;
        let (wmin, wmax, sigma) = (c.window_min_m, c.window_max_m, c.measurement_sigma_m);
        let gate = MATCH_GATE_SIGMAS * sigma;
        self.used.clear();
        self.used.extend(measurements.iter().filter(|m| m.confirmed && m.distance_m >= wmin && m.distance_m <= wmax).copied());
        let clutter = c.clutter_probability / (wmax - wmin);
        let norm = (1.0 - c.clutter_probability) / ((2.0 * std::f64::consts::PI).sqrt() * sigma);
        let k = -0.5 / (sigma * sigma);
        let (miss, lms, used) = (c.miss_probability, &self.landmarks, &self.used);
        // The belief's predictive density of each detection.
        let pred = &mut self.predictive;
        pred.clear();
        pred.resize(used.len(), 0.0);
        let (mut total, mut missed_weight) = (0.0, 0.0);
        for (s, w) in self.s.iter().zip(self.w.iter_mut()) {
            let a = lms.partition_point(|l| l.0 < s + wmin - gate);
            let b = lms.partition_point(|l| l.0 <= s + wmax + gate);
            let cands = &lms[a..b];
            let mut lik = 1.0;
            for (m, p) in used.iter().zip(pred.iter_mut()) {
                let (mut sum, mut n) = (0.0, 0usize);
                for &(arc, side) in cands {
                    if side == m.side {
                        let e = m.distance_m - (arc - s);
                        sum += (k * e * e).exp();
                        n += 1;
                    }
                }
                let l = clutter + if n > 0 { norm * sum / n as f64 } else { 0.0 };
                *p += *w * l;
                lik *= l;
            }
            let mut missed = false;
            for &(arc, side) in cands {
                let d = arc - s;
                if d >= wmin + gate && d <= wmax - gate && !measurements.iter().any(|m| m.side == side && (m.distance_m - d).abs() <= gate)
                {
                    lik *= miss;
                    missed = true;
                }
            }
            if missed {
                missed_weight += *w;
            }
            *w *= lik;
            total += *w;
        }
        let n = self.w.len() as f64;
        if total.is_finite() && total > 0.0 {
            self.w.iter_mut().for_each(|w| *w /= total);
        } else {
            self.w.iter_mut().for_each(|w| *w = 1.0 / n);
        }
        // What sensor resetting draws from: the detections the belief does
        // not explain, or all of them where most of the belief expected a
        // landmark that was not seen.
        self.reset_from.clear();
        if missed_weight > MISSED_BELIEF_FRACTION {
            self.reset_from.extend_from_slice(&self.used);
        } else {
            let unexplained = self.used.iter().zip(&self.predictive).filter(|(_, p)| **p < UNEXPLAINED_CLUTTER_RATIO * clutter);
            self.reset_from.extend(unexplained.map(|(m, _)| *m));
        }
        self.used.len()
    }

    /// `1 / sum w_i^2`.
    pub fn effective_sample_size(&self) -> f64 {
        1.0 / self.w.iter().map(|w| w * w).sum::<f64>()
    }

    /// Systematic resampling if the effective sample size is below
    /// `ess_fraction * N`; returns whether it resampled.
    pub fn resample_if_needed(&mut self) -> bool {
        let n = self.s.len();
        if n == 0 || self.effective_sample_size() >= self.cfg.ess_fraction * n as f64 {
            return false;
        }
        self.resample();
        true
    }

    /// Systematic resampling: N evenly spaced pointers, one uniform offset.
    pub fn resample(&mut self) {
        let n = self.s.len();
        let step = 1.0 / n as f64;
        let u0: f64 = self.rng.random::<f64>() * step;
        self.scratch.clear();
        let (mut j, mut cum) = (0usize, self.w[0]);
        for k in 0..n {
            let u = u0 + k as f64 * step;
            while u > cum && j + 1 < n {
                j += 1;
                cum += self.w[j];
            }
            self.scratch.push(self.s[j]);
        }
        std::mem::swap(&mut self.s, &mut self.scratch);
        self.w.iter_mut().for_each(|w| *w = step);
    }

    /// Sensor resetting (module docs): if the last update had unexplained
    /// detections, `injection_fraction` of the particles, evenly spaced
    /// from a random one, are replaced by draws from where those
    /// detections put the robot: for unexplained detection `j` in turn, a
    /// map landmark of its side chosen at random, at `a - d_j` plus
    /// Gaussian noise of `measurement_sigma_m`. Each gets weight `1 / N`,
    /// then the weights are normalised. Returns how many were replaced.
    pub fn inject(&mut self) -> usize {
        let n = self.s.len();
        let m = (self.cfg.injection_fraction * n as f64).round() as usize;
        if m == 0 || self.reset_from.is_empty() {
            return 0;
        }
        let first = self.rng.random_range(0..n);
        let sigma = self.cfg.measurement_sigma_m;
        let mut replaced = 0;
        for j in 0..m {
            let meas = self.reset_from[j % self.reset_from.len()];
            let count = self.landmarks.iter().filter(|l| l.1 == meas.side).count();
            if count == 0 {
                continue;
            }
            let pick = self.rng.random_range(0..count);
            let Some(&(arc, _)) = self.landmarks.iter().filter(|l| l.1 == meas.side).nth(pick) else { continue };
            let z: f64 = self.rng.sample(StandardNormal);
            let i = (first + j * n / m) % n;
            self.s[i] = (arc - meas.distance_m + sigma * z).clamp(self.lo, self.hi);
            self.w[i] = 1.0 / n as f64;
            replaced += 1;
        }
        let total: f64 = self.w.iter().sum();
        self.w.iter_mut().for_each(|w| *w /= total);
        replaced
    }

    /// The hypotheses and the estimate (module docs).
    pub fn estimate(&mut self) -> Estimate {
        self.order.clear();
        self.order.extend(self.s.iter().copied().zip(self.w.iter().copied()));
        self.order.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut all: Vec<Hypothesis> = Vec::new();
        let mut start = 0;
        for i in 1..=self.order.len() {
            if i < self.order.len() && self.order[i].0 - self.order[i - 1].0 <= self.cfg.cluster_gap_m {
                continue;
            }
            let c = &self.order[start..i];
            let wsum: f64 = c.iter().map(|p| p.1).sum();
            let mean = if wsum > 0.0 {
                c.iter().map(|p| p.0 * p.1).sum::<f64>() / wsum
            } else {
                c.iter().map(|p| p.0).sum::<f64>() / c.len() as f64
            };
            let var = if wsum > 0.0 { c.iter().map(|p| p.1 * (p.0 - mean).powi(2)).sum::<f64>() / wsum } else { 0.0 };
            all.push(Hypothesis { arc_m: mean, std_m: var.max(0.0).sqrt(), weight: wsum });
            start = i;
        }
        all.sort_by(|a, b| b.weight.total_cmp(&a.weight).then(a.arc_m.total_cmp(&b.arc_m)));
        let best = all.first().cloned().unwrap_or(Hypothesis { arc_m: self.lo, std_m: 0.0, weight: 0.0 });
        let run = self.runs.iter().rev().find(|r| r.start_m <= best.arc_m && best.arc_m <= r.end_m).map(|r| r.id.clone());
        let min_w = self.cfg.min_hypothesis_weight;
        let mut hypotheses: Vec<Hypothesis> = all.into_iter().filter(|h| h.weight >= min_w).collect();
        if hypotheses.is_empty() {
            hypotheses.push(best.clone());
        }
        Estimate { arc_m: best.arc_m, std_m: best.std_m, run, hypotheses }
    }

    /// One frame: motion since the previous frame's time (none for the
    /// first), weighting by `measurements`, resampling if needed, sensor
    /// resetting, and the estimate.
    pub fn step(&mut self, index: usize, time_s: f64, measurements: &[Measurement]) -> LocalisationFrame {
        if let Some(t0) = self.last_time_s {
            self.predict(time_s - t0);
        }
        if time_s.is_finite() {
            self.last_time_s = Some(time_s);
        }
        let used = self.update(measurements);
        self.resample_if_needed();
        self.inject();
        let e = self.estimate();
        LocalisationFrame { index, time_s, arc_m: e.arc_m, std_m: e.std_m, run: e.run, measurements: used, hypotheses: e.hypotheses }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::LandmarkKind;
    use crate::map::{MapLandmark, MapRun};
    use rand::Rng;

    fn map(end: f64, lms: &[(f64, Side)]) -> LandmarkMap {
        let runs =
            vec![MapRun { id: "a".into(), start_m: 0.0, end_m: end / 2.0 }, MapRun { id: "b".into(), start_m: end / 2.0, end_m: end }];
        let landmarks = lms
            .iter()
            .enumerate()
            .map(|(i, &(arc_m, side))| MapLandmark { id: format!("l{i}"), kind: LandmarkKind::TJunction, side, arc_m })
            .collect();
        LandmarkMap::new("test", runs, landmarks).unwrap()
    }

    /// The frames of a robot at `v` m/s from `s0`, 10 frames/s, seeing every
    /// map landmark between 0.3 and 2.4 m (where the detector finds them)
    /// with Gaussian noise `noise_m`, dropping each with probability
    /// `p_drop`, plus a clutter detection in 5 % of the frames.
    fn drive(m: &LandmarkMap, s0: f64, v: f64, frames: usize, noise_m: f64, p_drop: f64, seed: u64) -> Vec<(f64, f64, Vec<Measurement>)> {
        let mut rng = Pcg64::seed_from_u64(seed);
        (0..frames)
            .map(|f| {
                let t = f as f64 / 10.0;
                let s = s0 + v * t;
                let mut meas = Vec::new();
                for l in &m.landmarks {
                    let d = l.arc_m - s;
                    if (0.3..2.4).contains(&d) && rng.random::<f64>() >= p_drop {
                        let z: f64 = rng.sample(StandardNormal);
                        meas.push(Measurement { distance_m: d + noise_m * z, side: l.side, confirmed: true });
                    }
                }
                if rng.random::<f64>() < 0.05 {
                    meas.push(Measurement { distance_m: rng.random_range(0.7..1.5), side: Side::Bottom, confirmed: true });
                }
                (t, s, meas)
            })
            .collect()
    }

    #[test]
    fn converges_on_a_landmark_sequence_and_stays_within_5_cm() {
        // A 14 m route with five landmarks, the robot at 0.30 m/s (the
        // commanded speed) from 0.4 m, 1 cm detection noise, a fifth of the
        // detections dropped, clutter in 5 % of the frames.
        let m = map(14.0, &[(2.5, Side::Left), (5.0, Side::Right), (7.2, Side::Left), (9.0, Side::Top), (12.5, Side::Right)]);
        for seed in 0..5u64 {
            let cfg = LocalisationConfig { seed, ..LocalisationConfig::default() };
            let mut f = Localiser::new(&m, cfg).unwrap();
            let frames = drive(&m, 0.4, 0.30, 420, 0.01, 0.2, 100 + seed);
            let mut worst: f64 = 0.0;
            for (i, (t, s, meas)) in frames.iter().enumerate() {
                let out = f.step(i, *t, meas);
                // Converged once the second landmark (5.0 m) has left the
                // window: s > 5.0 - 0.7.
                if *s > 4.3 {
                    worst = worst.max((out.arc_m - s).abs());
                }
            }
            eprintln!("seed {seed}: worst error after the second landmark {:.1} mm", worst * 1e3);
            // 5 cm: the required bound. A converged filter's spread is set by
            // the 1 cm noise over ~20 detections per landmark (2-3 mm) and
            // the speed noise's random walk between landmarks, 3 mm/frame *
            // sqrt(110 frames) = 3 cm at 2 sigma before the next fix.
            assert!(worst < 0.05, "seed {seed}: worst error {worst} m after the second landmark");
        }
    }

    #[test]
    fn a_filter_started_in_the_wrong_place_finds_the_robot() {
        // Every particle 2.6 m ahead of the robot, which then sees the
        // landmarks: sensor resetting puts particles where the detections
        // say, and there they win. Held to the same 5 cm after the second
        // landmark as a filter started without a position.
        let m = map(14.0, &[(2.5, Side::Left), (5.0, Side::Right), (7.2, Side::Left), (9.0, Side::Top), (12.5, Side::Right)]);
        for seed in 0..5u64 {
            let mut f = Localiser::with_start(&m, LocalisationConfig { seed, ..LocalisationConfig::default() }, 3.0, 0.05).unwrap();
            let frames = drive(&m, 0.4, 0.30, 420, 0.01, 0.2, 200 + seed);
            let mut worst: f64 = 0.0;
            for (i, (t, s, meas)) in frames.iter().enumerate() {
                let out = f.step(i, *t, meas);
                if *s > 4.3 {
                    worst = worst.max((out.arc_m - s).abs());
                }
            }
            assert!(worst < 0.05, "seed {seed}: worst error {worst} m after the second landmark");
            // Without resetting it never does: nothing moves particles
            // 2.6 m back.
            let cfg = LocalisationConfig { seed, injection_fraction: 0.0, ..LocalisationConfig::default() };
            let mut f = Localiser::with_start(&m, cfg, 3.0, 0.05).unwrap();
            let last = frames.iter().enumerate().map(|(i, (t, _, meas))| f.step(i, *t, meas)).last().unwrap();
            assert!((last.arc_m - frames[419].1).abs() > 1.0, "seed {seed}: {last:?}");
        }
    }

    #[test]
    fn an_ambiguous_map_keeps_both_hypotheses_until_a_distinguishing_landmark() {
        // Two identical patterns (left at +0, right at +0.4 m) 4 m apart,
        // then a top landmark 4 m after the second one. A robot from 0.2 m
        // sees the first pattern; being before the first or before the
        // second pattern explains it equally well (the route gives nothing
        // to tell them apart until the robot reaches the second pattern,
        // when the second hypothesis expects the top landmark instead).
        let m = map(13.0, &[(3.0, Side::Left), (3.4, Side::Right), (7.0, Side::Left), (7.4, Side::Right), (11.0, Side::Top)]);
        let cfg = LocalisationConfig::default();
        let mut f = Localiser::new(&m, cfg).unwrap();
        let frames = drive(&m, 0.2, 0.30, 260, 0.01, 0.0, 7);
        for (i, (t, s, meas)) in frames.iter().enumerate() {
            let out = f.step(i, *t, meas);
            // Between the patterns: the first pattern has left the window
            // (s > 3.4 - 0.7) and the second not yet reached it (s + 1.5 <
            // 7.0).
            if *s > 3.0 && *s < 5.4 {
                let near = |x: f64| out.hypotheses.iter().find(|h| (h.arc_m - x).abs() < 0.1);
                let (a, b) = (near(*s), near(s + 4.0));
                assert!(a.is_some() && b.is_some(), "frame {i}, s = {s}: {:?}", out.hypotheses);
                // Each holds a fair share: the two are equally good, up to
                // the particle noise of a few hundred particles each.
                assert!(a.unwrap().weight > 0.2 && b.unwrap().weight > 0.2, "frame {i}: {:?}", out.hypotheses);
            }
            // After the second pattern's first landmark has been in the
            // window for a second: one hypothesis, at the truth.
            if *s > 6.0 {
                assert!(out.hypotheses[0].weight > 0.95, "frame {i}, s = {s}: {:?}", out.hypotheses);
                assert!((out.arc_m - s).abs() < 0.05, "frame {i}: {} vs {s}", out.arc_m);
                assert_eq!(out.run.as_deref(), Some(if *s < 6.5 { "a" } else { "b" }));
            }
        }
    }

    #[test]
    fn the_same_seed_gives_the_same_bits() {
        let m = map(10.0, &[(2.0, Side::Left), (6.0, Side::Right)]);
        let frames = drive(&m, 0.0, 0.30, 200, 0.02, 0.3, 3);
        let run = |seed: u64| {
            let mut f = Localiser::new(&m, LocalisationConfig { seed, ..LocalisationConfig::default() }).unwrap();
            let out: Vec<_> = frames.iter().enumerate().map(|(i, (t, _, meas))| f.step(i, *t, meas)).collect();
            (out, f.particles().iter().map(|s| s.to_bits()).collect::<Vec<_>>())
        };
        let (a, pa) = run(1);
        let (b, pb) = run(1);
        assert_eq!(pa, pb);
        let bits = |v: &[LocalisationFrame]| v.iter().flat_map(|f| [f.arc_m.to_bits(), f.std_m.to_bits()]).collect::<Vec<_>>();
        assert_eq!(bits(&a), bits(&b));
        assert_eq!(a, b);
        let (c, _) = run(2);
        assert_ne!(bits(&a), bits(&c), "another seed draws other particles");
    }

    #[test]
    fn resampling_is_systematic_and_keeps_the_weights_proportions() {
        // Weights 0.5, 0.25, 0.25, 0 over four particles: systematic
        // resampling of 4 gives exactly 2, 1, 1, 0 copies whatever the
        // offset.
        let m = map(10.0, &[]);
        let cfg = LocalisationConfig { particles: 4, injection_fraction: 0.0, ..LocalisationConfig::default() };
        let mut f = Localiser::new(&m, cfg).unwrap();
        f.s = vec![1.0, 2.0, 3.0, 4.0];
        f.w = vec![0.5, 0.25, 0.25, 0.0];
        assert!((f.effective_sample_size() - 1.0 / (0.25 + 0.0625 + 0.0625)).abs() < 1e-12);
        // ESS 2.67 is not below 0.5 * 4.
        assert!(!f.resample_if_needed());
        f.resample();
        assert_eq!(f.s, vec![1.0, 1.0, 2.0, 3.0]);
        assert!(f.w.iter().all(|&w| w == 0.25));
    }

    #[test]
    fn a_start_seeds_the_particles_and_motion_moves_them() {
        let m = map(10.0, &[]);
        let cfg = LocalisationConfig { speed_noise_mps: 0.0, ..LocalisationConfig::default() };
        let mut f = Localiser::with_start(&m, cfg, 3.0, 0.0).unwrap();
        assert!(f.particles().iter().all(|&s| s == 3.0));
        // 2 s at 0.30 m/s without noise: exactly 0.6 m (to rounding).
        f.step(0, 0.0, &[]);
        let out = f.step(1, 2.0, &[]);
        assert!((out.arc_m - 3.6).abs() < 1e-12 && out.std_m < 1e-12, "{out:?}");
        assert_eq!(out.run.as_deref(), Some("a"));
        // Clamped at the route's end.
        // (The mean of 1000 particles at 10.0 m, to rounding.)
        let out = f.step(2, 100.0, &[]);
        assert!(f.particles().iter().all(|&s| s == 10.0));
        assert!((out.arc_m - 10.0).abs() < 1e-9);
        assert!(Localiser::with_start(&m, LocalisationConfig::default(), f64::NAN, 1.0).is_err());
    }

    #[test]
    fn settings_out_of_range_are_refused() {
        let m = map(10.0, &[]);
        let e = Localiser::new(&m, LocalisationConfig { window_min_m: 1.5, ..LocalisationConfig::default() }).unwrap_err();
        assert_eq!(
            e.to_string(),
            "<built-in>: localisation.window_min_m: localisation.window_min_m = 1.5 must be below localisation.window_max_m = 1.5"
        );
        let e = Localiser::new(&m, LocalisationConfig { particles: 0, ..LocalisationConfig::default() }).unwrap_err();
        assert_eq!(e.to_string(), "<built-in>: localisation.particles: 0 is out of range; valid: [1, 1e6] particles");
        let e = Localiser::new(&m, LocalisationConfig { measurement_sigma_m: f64::NAN, ..LocalisationConfig::default() }).unwrap_err();
        assert!(e.to_string().contains("localisation.measurement_sigma_m: NaN is not a finite number"), "{e}");
    }
}
