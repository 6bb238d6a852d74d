//! The configuration of the navigation library: every threshold in one
//! struct, the seed paper's value as its default, loadable from TOML.
//!
//! Every numeric field must be finite and lie in its `valid` range, checked
//! when a configuration is loaded (and by [`NavConfig::validate`]) before
//! any frame is read; an error names the file, the line that sets the field
//! and the field (`nav.toml:3: fit.outlier_threshold_m: NaN is not a finite
//! number; valid: (0, 10] m`). The upper bounds are far beyond any pipe a
//! ToF camera can see into; they are there so that a typo such as `1e30`
//! is an error, not a run that silently gates everything away.
//!
//! | section      | field                       | default | valid        | unit        | source |
//! |--------------|-----------------------------|---------|--------------|-------------|--------|
//! | `pipe`       | `nominal_diameter_m`        | 0.40    | [0, 100]     | m (0: unknown) | the paper's pipe; this crate (see field) |
//! | `gating`     | `amplitude_per_count`       | 1e-5    | (0, 1e6]     | camera amplitude unit per SR3000 count | this crate (see below) |
//! | `gating`     | `fit_min_amplitude_counts`  | 3000    | [0, 1e6]     | SR3000 counts | the pipe-navigation paper section 5.1.2 |
//! | `gating`     | `fit_max_range_m`           | 1.5     | (0, 100]     | m           | the pipe-navigation paper section 5.1.2 |
//! | `gating`     | `min_amplitude_counts`      | 500     | [0, 1e6]     | SR3000 counts | the pipe-navigation paper section 3.4 |
//! | `gating`     | `fit_subsample`             | 1       | [1, 1000]    | points      | the pipe-navigation paper section 5.2 used 10 |
//! | `filters`    | `smoothing`                 | false   | bool         |             | the grasping paper section II.C, stage 1 |
//! | `filters`    | `jump_edges`                | true    | bool         |             | the grasping paper section II.C, stage 2 |
//! | `filters`    | `jump_edge_angle_deg`       | 5       | (0, 89]      | degrees     | not given in the grasping paper (see field) |
//! | `fit`        | `outlier_threshold_m`       | 0.10    | (0, 10]      | m           | the pipe-navigation paper section 5.1.2 (`t`) |
//! | `fit`        | `refine_threshold_m`        | 0.015   | [0, 10]      | m           | this crate (see field) |
//! | `fit`        | `cone`                      | true    | bool         |             | the pipe-navigation paper section 3.1 |
//! | `fit`        | `always_fit_both`           | false   | bool         |             | this crate |
//! | `fit`        | `coarse_subsample`          | 16      | [1, 1000]    | points      | this crate |
//! | `fit`        | `refine_step_m`             | 0.0005  | (0, 10]      | m           | this crate |
//! | `fit`        | `min_cone_apex_m`           | 2.0     | [0, 1000]    | m           | the pipe-navigation paper section 5.2 |
//! | `fit`        | `min_points`                | 100     | [7, 1e7]     | points      | this crate |
//! | `fit`        | `max_iterations`            | 4000    | [1, 1e7]     | iterations  | this crate |
//! | `fit`        | `tolerance_m`               | 3e-4    | (0, 1]       | m           | this crate |
//! | `fit`        | `cold_step_m`               | 0.05    | (0, 10]      | m           | this crate |
//! | `fit`        | `warm_step_m`               | 0.005   | (0, 10]      | m           | this crate |
//! | `fit`        | `min_inlier_fraction`       | 0.5     | [0, 1]       |             | this crate |
//! | `fit`        | `min_theta_sectors`         | 6       | [0, 8]       | sectors     | this crate |
//! | `fit`        | `min_radius_m`              | 0.05    | (0, 100], below `max_radius_m` | m | this crate |
//! | `fit`        | `max_radius_m`              | 1.0     | (0, 100]     | m           | this crate |
//! | `fit`        | `max_tilt_deg`              | 45      | (0, 89]      | degrees     | this crate |
//! | `landmarks`  | `deviation_threshold_m`     | 0.03    | (0, 10]      | m           | the pipe-navigation paper section 5.2 |
//! | `landmarks`  | `min_blob_pixels`           | 20      | [1, 1e7]     | pixels      | the pipe-navigation paper section 3.2 |
//! | `landmarks`  | `min_area_m2`               | 0.01    | [0, 100]     | m^2         | the pipe-navigation paper section 5.2 |
//! | `landmarks`  | `min_adjacent_edge_m`       | 0.10    | [0, 100]     | m           | the pipe-navigation paper section 5.2 |
//! | `landmarks`  | `max_internal_edge_m`       | 0.10    | (0, 100]     | m           | the pipe-navigation paper section 5.2 |
//! | `landmarks`  | `min_edge_ratio`            | 2.0     | [0, 1000]    |             | the pipe-navigation paper section 5.2 |
//! | `landmarks`  | `theta_band_m`              | 0.10    | [0, 100]     | m           | this crate (see field) |
//! | `landmarks`  | `edge_estimate`             | `rim_fit` | `lowest_pixel`, `lowest_pair_midpoint`, `rim_fit` | | paper: `lowest_pixel` (see field) |
//! | `landmarks`  | `edge_window_deg`           | 30      | (0, 180]     | degrees     | this crate (see field) |
//! | `landmarks`  | `detrend`                   | true    | bool         |             | this crate (see field); false: paper |
//! | `landmarks`  | `trend_bin_m`               | 0.10    | (0.001, 10]  | m           | this crate |
//! | `landmarks`  | `noise_k`                   | 3       | [0, 100]     | sigma       | this crate (see field); 0: paper |
//! | `landmarks`  | `internal_edge_quantile`    | 0.9     | (0, 1]       |             | this crate (see field); 1: paper |
//! | `landmarks`  | `area_on`                   | `wall`  | `measured`, `wall` |       | this crate (see [`AreaOn`]); `measured`: paper |
//! | `landmarks`  | `min_wall_area_m2`          | 0.01    | [0, 100]     | m^2         | the paper's 100 cm^2, on the wall (see field) |
//! | `landmarks`  | `max_distance_m`            | 1.6     | [0, 1000]    | m           | this crate (see field); 0: paper |
//! | `tracking`   | `gate_distance_m`           | 0.10    | (0, 100]     | m           | the pipe-navigation paper section 3.3 |
//! | `tracking`   | `gate_angle_deg`            | 23      | (0, 180]     | degrees     | the pipe-navigation paper section 3.3 |
//! | `tracking`   | `confirm_frames`            | 5       | [1, 1e6]     | frames      | the pipe-navigation paper section 3.3 |
//! | `tracking`   | `max_missed_frames`         | 1       | [0, 1e6]     | frames      | the pipe-navigation paper section 3.3 |
//! | `tracking`   | `predict`                   | true    | bool         |             | this crate (see field) |
//! | `tracking`   | `prediction_window_frames`  | 10      | [1, 1e6]     | frames      | this crate |
//! | `localisation` | every field              |         |              |             | [`crate::localise`] module docs |
//!
//! Fields marked "this crate" are not in the seed; each field's doc says
//! why it has its default.
//!
//! ## Files and defaults
//!
//! A TOML file states only what differs from a base configuration; unknown
//! keys are errors. [`NavConfig::load`] starts from [`NavConfig::default`];
//! [`NavConfig::load_over`] from another base, which `tofpipe navigate`
//! uses for inputs whose amplitude is in raw counts (a MESA recording:
//! [`NavConfig::counts`]), so that a file tuning, say, the fit keeps the
//! counts scaling without restating it.
//!
//! ## Amplitude units
//!
//! The pipe-navigation paper states its amplitude thresholds in SR3000 raw counts. A camera's
//! amplitude is compared with `counts * amplitude_per_count`. For real
//! SR3000/SR4000 recordings set `amplitude_per_count = 1.0`. The default,
//! 1e-5, is for the simulator's ideal profile, whose amplitude is
//! `albedo * cos / d^2` (I0 = 1): on the axis of a 0.40 m pipe of albedo 0.5
//! the wall reads `0.5 * 0.2 / d^3`, so 3000 counts -> 0.03 is the wall at
//! d = 1.49 m (the fitting gate then coincides with the seed's 1.5 m range
//! gate, as the seed's point density did, section 5.1.1), and 500 counts
//! -> 0.005 is the wall at d = 2.7 m.

use crate::error::{CoreError, Result};
use crate::localise::LocalisationConfig;
use crate::tomldoc::{Limit, TomlDoc, fmt_num};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The pipe-navigation paper section 5.1.2: fitting uses only points brighter than 3000
/// SR3000 counts.
pub const SEED_FIT_MIN_AMPLITUDE_COUNTS: f64 = 3000.0;
/// The pipe-navigation paper section 5.1.2: fitting uses only points closer than 1.5 m.
pub const SEED_FIT_MAX_RANGE_M: f64 = 1.5;
/// The pipe-navigation paper section 3.4: pixels darker than 500 counts give erroneous ranges.
pub const SEED_MIN_AMPLITUDE_COUNTS: f64 = 500.0;
/// The pipe-navigation paper section 5.2: each image was subsampled by a factor of ten.
pub const SEED_SUBSAMPLE: usize = 10;
/// The pipe-navigation paper section 5.1.2: the M-SAC outlier threshold `t` of equation 2
/// ("t^2 ... was set to ten cm", read as t = 10 cm).
pub const SEED_OUTLIER_THRESHOLD_M: f64 = 0.10;
/// The pipe-navigation paper section 5.2: a cone converging closer than 2 m is replaced by
/// the cylinder fit.
pub const SEED_MIN_CONE_APEX_M: f64 = 2.0;
/// The pipe-navigation paper section 5.2: deviations beyond 3 cm are landmark candidates.
pub const SEED_DEVIATION_THRESHOLD_M: f64 = 0.03;
/// The pipe-navigation paper section 3.2: blobs under 20 pixels are dropped.
pub const SEED_MIN_BLOB_PIXELS: usize = 20;
/// The pipe-navigation paper section 5.2: a landmark's 3D area exceeds 100 cm^2.
pub const SEED_MIN_AREA_M2: f64 = 0.01;
/// The pipe-navigation paper section 5.2: a landmark has an adjacent edge over 10 cm.
pub const SEED_MIN_ADJACENT_EDGE_M: f64 = 0.10;
/// The pipe-navigation paper section 5.2: a landmark has no internal edge over 10 cm.
pub const SEED_MAX_INTERNAL_EDGE_M: f64 = 0.10;
/// The pipe-navigation paper section 5.2: adjacent edges at least twice the internal ones.
pub const SEED_MIN_EDGE_RATIO: f64 = 2.0;
/// The pipe-navigation paper section 3.3: association gate in distance.
pub const SEED_GATE_DISTANCE_M: f64 = 0.10;
/// The pipe-navigation paper section 3.3: association gate in angle.
pub const SEED_GATE_ANGLE_DEG: f64 = 23.0;
/// The pipe-navigation paper section 3.3: tracks seen in fewer than 5 consecutive images are
/// outliers.
pub const SEED_CONFIRM_FRAMES: usize = 5;
/// The pipe-navigation paper section 3.3: landmarks may disappear from single images.
pub const SEED_MAX_MISSED_FRAMES: usize = 1;

/// What the robot knows of its pipe.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PipeConfig {
    /// The pipe's true inner diameter (m); 0: unknown. Not used by the
    /// paper, which measured its 40 cm pipe as about 60 cm. A ToF camera's
    /// systematic range errors (multipath, wiggling, offsets) stretch or
    /// shrink the measured points along their rays, which scales the fitted
    /// radius and every distance alike; knowing the diameter undoes that
    /// scale: distances along the axis are multiplied by `R / rho(h)`, the
    /// true radius over the model's radius where it is read (exact for a
    /// camera on the axis whose errors lie along its rays; the identity on
    /// ideal frames). The default is the 40 cm pipe of the paper and of the
    /// scenes in `scenes/`; set your pipe's, or 0 to trust the camera's
    /// scale.
    pub nominal_diameter_m: f64,
}

impl Default for PipeConfig {
    fn default() -> Self {
        PipeConfig { nominal_diameter_m: 0.40 }
    }
}

impl PipeConfig {
    /// The factor that turns a model distance `h` into the pipe's true
    /// scale (1 without a nominal diameter or where the model's radius is
    /// not positive).
    pub fn scale_at(&self, model: &crate::fit::PipeModel, h: f64) -> f64 {
        let rho = model.radius_at(h);
        if self.nominal_diameter_m > 0.0 && rho > 0.0 { 0.5 * self.nominal_diameter_m / rho } else { 1.0 }
    }
}

/// Amplitude and range gates (the pipe-navigation paper sections 3.1, 3.4, 5.1.2, 5.2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GatingConfig {
    /// Camera amplitude units per SR3000 raw count: every `*_counts`
    /// threshold is multiplied by it. 1.0 for real SR3000/SR4000 counts;
    /// the default 1e-5 suits the simulator's ideal profile (module docs).
    pub amplitude_per_count: f64,
    /// Points used for the fit must be brighter than this many counts
    /// (the pipe-navigation paper section 5.1.2: 3000).
    pub fit_min_amplitude_counts: f64,
    /// Points used for the fit must have range below this (the pipe-navigation paper
    /// section 5.1.2: 1.5 m).
    pub fit_max_range_m: f64,
    /// Pixels darker than this many counts are discarded everywhere (the
    /// pipe-navigation paper section 3.4: 500).
    pub min_amplitude_counts: f64,
    /// The fit uses every `fit_subsample`-th gated point in raster order,
    /// cutting the fit's point count by this factor; the deviation image
    /// and the blobs keep every pixel. The pipe-navigation paper section 5.2 subsampled by
    /// 10 (it does not say how); 1 = no subsampling.
    pub fit_subsample: usize,
}

impl Default for GatingConfig {
    fn default() -> Self {
        GatingConfig {
            amplitude_per_count: 1e-5,
            fit_min_amplitude_counts: SEED_FIT_MIN_AMPLITUDE_COUNTS,
            fit_max_range_m: SEED_FIT_MAX_RANGE_M,
            min_amplitude_counts: SEED_MIN_AMPLITUDE_COUNTS,
            fit_subsample: 1,
        }
    }
}

impl GatingConfig {
    /// The fitting amplitude gate in the camera's amplitude unit.
    pub fn fit_min_amplitude(&self) -> f64 {
        self.fit_min_amplitude_counts * self.amplitude_per_count
    }
    /// The general amplitude gate in the camera's amplitude unit.
    pub fn min_amplitude(&self) -> f64 {
        self.min_amplitude_counts * self.amplitude_per_count
    }
}

/// The range filters of the grasping paper section II.C.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FilterConfig {
    /// Apply the 3 x 3 median-of-least-span smoothing filter (stage 1).
    pub smoothing: bool,
    /// Apply the scalable-span jump-edge filter (stage 2); flagged pixels
    /// are left out of the fit and of blob area and internal edges.
    pub jump_edges: bool,
    /// Half-angle phi of the line-up cone around a pixel's line of sight:
    /// a neighbour whose point lies within phi of that line marks the pixel
    /// as a jump edge. The grasping paper gives no value; 5 degrees flags the flying
    /// pixels of a jump (their neighbours lie within about 1 degree of the
    /// line of sight) while a 0.40 m pipe wall, which the axis camera sees
    /// at 7.6 degrees or more up to 1.5 m, stays unflagged.
    pub jump_edge_angle_deg: f64,
}

impl Default for FilterConfig {
    fn default() -> Self {
        FilterConfig { smoothing: false, jump_edges: true, jump_edge_angle_deg: 5.0 }
    }
}

/// The pipe model fit (the pipe-navigation paper section 3.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FitConfig {
    /// Outlier threshold `t` of the M-SAC cost, equation 2 (the pipe-navigation paper
    /// section 5.1.2: ten cm).
    pub outlier_threshold_m: f64,
    /// Second-stage M-SAC threshold (m); 0 disables the stage. Not in the
    /// seed. With t = 10 cm the wall seen through an opening lies within t
    /// of the surface and pulls the fit outwards by about a centimetre,
    /// which the 3 cm deviation threshold cannot afford. A cold start fits
    /// with `outlier_threshold_m` first and then refines with this; a warm
    /// start (already close) refines only. Default 1.5 cm, half the
    /// deviation threshold, so that what the deviation image calls a
    /// candidate does not pull the model (on analytic T junctions it cut
    /// the near-edge error from 2 cm to under 1 cm at 0.8-1.0 m); raise it
    /// towards 3 cm for cameras whose range noise approaches 1 cm.
    pub refine_threshold_m: f64,
    /// Fit the cone (the seed's model) as well as the cylinder.
    pub cone: bool,
    /// Fit both models on every frame. Off by default: the cone is fitted
    /// first and the cylinder only where the cone is not used (its apex
    /// closer than `min_cone_apex_m`, or its fit failed), which is all the
    /// seed's model choice needs and halves the fitting time. On for the
    /// cone-versus-cylinder cost comparison (the pipe-navigation paper Figure 8), where
    /// `detections.json` then reports both on every frame.
    pub always_fit_both: bool,
    /// Coarse-to-fine fitting: the simplex first runs on every
    /// `coarse_subsample`-th fit point, then refines on all of them from
    /// the coarse answer with the initial step `refine_step_m`. Not in the
    /// seed; 1 disables the coarse stage. The refinement uses the same
    /// convergence tolerance on all points, so the answer is the
    /// full-resolution fit's; the coarse stage only does the travelling
    /// at a fraction of the cost per evaluation. The coarse stage is
    /// skipped when it would have fewer than `min_points` points.
    pub coarse_subsample: usize,
    /// Initial simplex step of the full-resolution refinement after the
    /// coarse stage (m). 0.5 mm: the coarse answer is within that of the
    /// full one (on ideal frames within the tolerance; with 1 cm range
    /// noise its statistical error over 1400 points is a few tenths of a
    /// mm), and the simplex expands if not.
    pub refine_step_m: f64,
    /// A cone whose apex lies closer than this ahead is replaced by the
    /// cylinder fit (the pipe-navigation paper section 5.2: 2 m).
    pub min_cone_apex_m: f64,
    /// Fewest gated points a fit needs. Not in the seed: 100 points still
    /// over-determine five parameters twentyfold.
    pub min_points: usize,
    /// Simplex iteration limit; reaching it is a failed fit ("no
    /// convergence"). Not in the seed.
    pub max_iterations: usize,
    /// Simplex convergence: every vertex within this of the best, in
    /// metres (and steepness units). 0.3 mm: 30 times finer than the 1 cm
    /// the fit is held to, and 1.3 ms per frame cheaper than 0.1 mm.
    pub tolerance_m: f64,
    /// Initial simplex step for a cold start (first frame, or after a
    /// failure), in metres: the size of the camera's offset from the axis
    /// it can recover from.
    pub cold_step_m: f64,
    /// Initial simplex step when warm-started from the previous frame: the
    /// motion expected between two frames.
    pub warm_step_m: f64,
    /// A fit with fewer inliers (points within `outlier_threshold_m` of the
    /// surface) than this fraction of its points is a failure. Not in the
    /// seed: in a pipe most points are wall; a room is not a pipe.
    pub min_inlier_fraction: f64,
    /// Inliers must lie in at least this many of 8 equal theta sectors
    /// around the axis. Not in the seed: the walls of a pipe surround the
    /// camera; a floor and a wall do not.
    pub min_theta_sectors: usize,
    /// Plausible radius range (of the cone at h = 1 m). Not in the seed:
    /// the pipe-navigation paper's 0.20 m pipe measured 0.30 m; this admits 5 cm to 1 m.
    pub min_radius_m: f64,
    pub max_radius_m: f64,
    /// Largest angle between the fitted axis and the optical axis. Not in
    /// the seed, whose parameterisation assumes the two are "fairly
    /// parallel" (section 3.1).
    pub max_tilt_deg: f64,
}

impl Default for FitConfig {
    fn default() -> Self {
        FitConfig {
            outlier_threshold_m: SEED_OUTLIER_THRESHOLD_M,
            refine_threshold_m: 0.015,
            cone: true,
            always_fit_both: false,
            coarse_subsample: 16,
            refine_step_m: 0.0005,
            min_cone_apex_m: SEED_MIN_CONE_APEX_M,
            min_points: 100,
            max_iterations: 4000,
            tolerance_m: 3e-4,
            cold_step_m: 0.05,
            warm_step_m: 0.005,
            min_inlier_fraction: 0.5,
            min_theta_sectors: 6,
            min_radius_m: 0.05,
            max_radius_m: 1.0,
            max_tilt_deg: 45.0,
        }
    }
}

/// Deviation image, blobs and landmark classification (the pipe-navigation paper sections
/// 3.2, 5.2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LandmarkConfig {
    /// Pixels whose measured h exceeds the model's by more than this are
    /// landmark candidates (the pipe-navigation paper section 5.2: 3 cm).
    pub deviation_threshold_m: f64,
    /// Smallest blob kept (the pipe-navigation paper section 3.2: 20 pixels).
    pub min_blob_pixels: usize,
    /// Smallest 3D area of a landmark (the pipe-navigation paper section 5.2: 100 cm^2).
    pub min_area_m2: f64,
    /// A landmark has an adjacent edge larger than this (the pipe-navigation paper section
    /// 5.2: 10 cm).
    pub min_adjacent_edge_m: f64,
    /// A landmark has no internal edge larger than this (the pipe-navigation paper section
    /// 5.2: 10 cm).
    pub max_internal_edge_m: f64,
    /// Adjacent edges at least this many times the internal ones (the pipe-navigation paper
    /// section 5.2: 2).
    pub min_edge_ratio: f64,
    /// The landmark's theta is the circular mean of the model-surface
    /// theta of its blob pixels whose h lies within this of the lowest
    /// (its h stays that of the lowest pixel, the pipe-navigation paper section 3.3). Not in
    /// the seed, whose single lowest pixel gives 0 here. An opening's near
    /// edge is nearly flat in h around its lowest point, so which pixel of
    /// that edge comes out lowest jumps from frame to frame: on rendered
    /// ideal junction frames its theta scattered by up to 35 degrees,
    /// beyond the 23 degree tracking gate. The default 0.10 m spans the
    /// near edge of a 0.2-0.4 m branch and gives a theta a few degrees
    /// from the opening's centre.
    pub theta_band_m: f64,
    /// How the landmark's distance is read off the opening's near edge (see
    /// [`EdgeEstimate`]). Default `rim_fit`; `lowest_pixel` is the paper's.
    pub edge_estimate: EdgeEstimate,
    /// Subtract the wall's trend from the deviation image: in bins of
    /// `trend_bin_m` along h, the median deviation of the valid, unflagged
    /// pixels within `fit.outlier_threshold_m` of the model (the wall, not
    /// an opening's far wall) is subtracted from every pixel of the bin. Not
    /// in the paper. A ToF camera's range error varies with range
    /// (wiggling, multipath, offsets) in ways a cone follows only to first
    /// order, and the deviation amplifies any radial misfit by h / r: on
    /// rendered SR3000 junction frames the wall at 1.0-1.1 m reads 8 cm
    /// deeper than at 0.4 m, so wall before an opening crossed the 3 cm
    /// threshold and grew the opening's blob. False: the paper's raw
    /// deviation.
    pub detrend: bool,
    /// Bin length along h of the trend and the noise estimate (m).
    pub trend_bin_m: f64,
    /// Scale the deviation threshold with the measured noise: a pixel is a
    /// candidate when its deviation exceeds `max(deviation_threshold_m,
    /// noise_k * sigma)`, where sigma is the robust spread (1.4826 MAD) of
    /// the wall pixels' deviation in its h bin. Not in the paper (0 gives
    /// its fixed 3 cm). The deviation's noise is the range noise, which
    /// grows as the wall darkens with distance: on SR3000 frames 3 cm is
    /// about one sigma at 1.5 m, so far wall pixels crossed it at random
    /// and made ragged blobs with large internal edges. Ideal frames have
    /// sigma near 0 and keep 3 cm.
    pub noise_k: f64,
    /// The internal edge compared with `max_internal_edge_m` (and in the
    /// edge ratio) is this quantile of the blob's internal edges; 1 is the
    /// largest, the paper's rule. Not in the paper: one flying pixel inside
    /// an opening, from noise or a mixed pixel, is enough for a 10 cm
    /// internal edge. 0.9 keeps a blob that is smooth but for a tenth of
    /// its edges; an over-sized blob from a poor fit, which the rule is
    /// there to reject, has large internal edges throughout.
    pub internal_edge_quantile: f64,
    /// Half-width of the theta window around the landmark's theta from
    /// which `rim_fit` takes its edge pairs (degrees). Over 30 degrees the
    /// near edge of a branch as wide as the pipe rises by R (1 - cos 30)
    /// = 2.7 cm, which the parabola follows to 0.6 mm.
    pub edge_window_deg: f64,
    /// Which area the area rule judges: `wall` (default, not in the
    /// paper) against `min_wall_area_m2`, `measured` against
    /// `min_area_m2`; see [`AreaOn`].
    pub area_on: AreaOn,
    /// Smallest area a landmark's blob covers on the fitted wall (m^2),
    /// with `area_on = "wall"`: by default the paper's 100 cm^2, applied
    /// to the hole rather than to the surface behind it. Through the SR3000
    /// model an opening 1.3-1.5 m ahead covers 110-230 cm^2 of the wall;
    /// 300 cm^2 (the hole of a branch of half the pipe's diameter) lost it
    /// again in 6 of 27 frames. The cost of 100 cm^2: blobs of 100-160
    /// cm^2 in the shadow of a box obstacle pass too (0.11 false
    /// landmarks per frame on `obstacle_box.toml`, none before).
    pub min_wall_area_m2: f64,
    /// A blob whose distance lies beyond this is no landmark (m; 0: no
    /// limit, the paper). Not in the paper. The fit takes points out to
    /// `gating.fit_max_range_m` (1.5 m), so beyond it the model is
    /// extrapolated: through the SR3000 model, blobs at 1.6-2.5 m that
    /// `area_on = "wall"` lets through came out 10-25 cm short, and the
    /// track they started broke when its opening came into the fit's range.
    /// The default, 1.6 m, is that range plus one tracking gate.
    pub max_distance_m: f64,
}

/// The 3D area of a blob that the area rule (`min_area_m2`) judges.
///
/// Through the SR3000 model, a T junction's opening 1.3-1.5 m ahead was a
/// blob of 100-130 pixels with a measured area of 55-90 cm^2 and lost to
/// the 100 cm^2 rule in 5 of 27 frames, on one side only: the pixels that
/// look deep into the branch pass the 500-count amplitude gate no more, and
/// those that stay see the branch's own walls nearly face on, so their
/// measured surface is small. The hole they look through is the same size
/// in every frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AreaOn {
    /// The surface of the blob's measured points: the sum over its pixels
    /// of the cross product of the 3D steps to their neighbours (the
    /// paper's "3D area", read literally).
    Measured,
    /// The area the blob covers on the fitted pipe wall (judged against
    /// `min_wall_area_m2`): each pixel's
    /// footprint where its ray meets the model, `t^2 omega / cos i`
    /// (omega the pixel's solid angle, i the incidence on the model
    /// surface, `cos i` floored at 0.05). An opening's size in the wall,
    /// whatever lies behind it and however dark it is.
    Wall,
}

/// Where a landmark's distance comes from. An opening's near edge lies
/// between its blob's pixels and the wall pixels next to them; its h is
/// sampled by pixels whose footprint along the wall grows as h^2 (5 cm at
/// 1.5 m for the SR3000).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EdgeEstimate {
    /// The h of the blob pixel with the lowest h, on the model surface (the
    /// pipe-navigation paper, section 3.3): always beyond the edge, by up
    /// to one footprint.
    LowestPixel,
    /// The midpoint between that pixel and its lowest 4-neighbour outside
    /// the blob (navigation library I). The lowest blob pixel is the one of
    /// many along the rim that happens to fall closest behind the edge,
    /// while its outside neighbour lies a whole footprint before it, so the
    /// midpoint is biased short by up to half a footprint (-23 mm at 1.5 m
    /// on ideal junction frames, and the tracked speed 3 % low).
    LowestPairMidpoint,
    /// A fit of the rim: every edge pair (a blob pixel and a valid
    /// 4-neighbour outside the blob, lower in h) whose theta lies within
    /// `edge_window_deg` of the landmark's theta gives the midpoint of its
    /// two pixels' h; the least-squares parabola h = a + c dtheta^2 through
    /// them gives the distance a. A pair is chosen by where it lies around
    /// the rim, not by its h, so the edge falls anywhere between its two
    /// pixels and the midpoint is unbiased; pairs from several pixel rows
    /// and columns average the sampling by pixels, so the distance moves
    /// smoothly from frame to frame instead of in footprint steps. With
    /// fewer than 3 pairs, all at one offset, or a rim that does not rise
    /// away from the centre, the pairs' mean.
    RimFit,
}

impl Default for LandmarkConfig {
    fn default() -> Self {
        LandmarkConfig {
            deviation_threshold_m: SEED_DEVIATION_THRESHOLD_M,
            min_blob_pixels: SEED_MIN_BLOB_PIXELS,
            min_area_m2: SEED_MIN_AREA_M2,
            min_adjacent_edge_m: SEED_MIN_ADJACENT_EDGE_M,
            max_internal_edge_m: SEED_MAX_INTERNAL_EDGE_M,
            min_edge_ratio: SEED_MIN_EDGE_RATIO,
            theta_band_m: 0.10,
            edge_estimate: EdgeEstimate::RimFit,
            edge_window_deg: 30.0,
            detrend: true,
            trend_bin_m: 0.10,
            noise_k: 3.0,
            internal_edge_quantile: 0.9,
            area_on: AreaOn::Wall,
            min_wall_area_m2: SEED_MIN_AREA_M2,
            max_distance_m: 1.6,
        }
    }
}

/// Landmark tracking (the pipe-navigation paper section 3.3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackingConfig {
    /// Largest change in h between associated detections (10 cm).
    pub gate_distance_m: f64,
    /// Largest change in theta between associated detections (23 degrees).
    pub gate_angle_deg: f64,
    /// A track is confirmed once seen in this many frames (5).
    pub confirm_frames: usize,
    /// Frames in a row a track may miss and go on (1: single-frame
    /// drop-outs).
    pub max_missed_frames: usize,
    /// Gate against the track's predicted position rather than its last
    /// detection. Not in the seed, whose nearest neighbour in (h, theta)
    /// compares with the last detection (`false` here). The prediction is
    /// h extrapolated to the frame's time along the least-squares line of
    /// h over time of the track's last `prediction_window_frames`
    /// detections (the last h while it has one), and the circular mean of
    /// their thetas: the gates then bound the detection noise, not noise
    /// plus motion plus the last detection's own noise.
    pub predict: bool,
    /// Detections a prediction is taken from (the most recent ones).
    pub prediction_window_frames: usize,
}

impl Default for TrackingConfig {
    fn default() -> Self {
        TrackingConfig {
            gate_distance_m: SEED_GATE_DISTANCE_M,
            gate_angle_deg: SEED_GATE_ANGLE_DEG,
            confirm_frames: SEED_CONFIRM_FRAMES,
            max_missed_frames: SEED_MAX_MISSED_FRAMES,
            predict: true,
            prediction_window_frames: 10,
        }
    }
}

/// Everything the navigation library can be told.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NavConfig {
    pub pipe: PipeConfig,
    pub gating: GatingConfig,
    pub filters: FilterConfig,
    pub fit: FitConfig,
    pub landmarks: LandmarkConfig,
    pub tracking: TrackingConfig,
    /// Localisation against a landmark map ([`crate::localise`]); used only
    /// where a map is given.
    pub localisation: LocalisationConfig,
    /// The along-axis view (`[axis_view]`, [`crate::axisview`]).
    #[serde(default)]
    pub axis_view: crate::axisview::AxisViewConfig,
    /// Obstacle detection (`[obstacles]`, [`crate::obstacle`]).
    #[serde(default)]
    pub obstacles: crate::obstacle::ObstacleConfig,
    /// The robot the path is planned for (`[robot]`, [`crate::occupancy`]).
    #[serde(default)]
    pub robot: crate::occupancy::RobotConfig,
    /// Path planning (`[path]`, [`crate::path`]).
    #[serde(default)]
    pub path: crate::path::PathConfig,
}

impl NavConfig {
    /// The seed's settings for a real SR3000/SR4000 (amplitude in counts).
    pub fn counts() -> Self {
        let mut c = NavConfig::default();
        c.gating.amplitude_per_count = 1.0;
        c
    }

    /// Parses a TOML configuration over the defaults; `path` only names it
    /// in errors.
    pub fn from_toml_str(text: &str, path: &Path) -> Result<NavConfig> {
        NavConfig::from_toml_str_over(text, path, &NavConfig::default())
    }

    /// Parses a TOML configuration: the keys it sets replace those of
    /// `base`, the others keep `base`'s values. Unknown keys and values of
    /// the wrong type are errors with the line; the result is validated
    /// ([`NavConfig::validate`]) with the line of the offending key.
    pub fn from_toml_str_over(text: &str, path: &Path, base: &NavConfig) -> Result<NavConfig> {
        let config_err = |message: String| CoreError::Config { path: path.to_path_buf(), message: message.trim_end().to_string() };
        // Parsed once as a whole configuration for errors with their line
        // (unknown keys, types), then merged over the base.
        let parsed: NavConfig = toml::from_str(text).map_err(|e| config_err(e.to_string()))?;
        let cfg = if *base == NavConfig::default() {
            parsed
        } else {
            let file: toml::Table = toml::from_str(text).map_err(|e| config_err(e.to_string()))?;
            let mut merged = toml::Table::try_from(base).map_err(|e| config_err(format!("base configuration: {e}")))?;
            merge(&mut merged, file);
            merged.try_into().map_err(|e: toml::de::Error| config_err(e.to_string()))?
        };
        cfg.validate_in(path, Some(text))?;
        Ok(cfg)
    }

    /// Reads and validates a TOML configuration file over the defaults.
    pub fn load(path: &Path) -> Result<NavConfig> {
        NavConfig::load_over(path, &NavConfig::default())
    }

    /// Reads and validates a TOML configuration file over `base` (see
    /// [`NavConfig::from_toml_str_over`]).
    pub fn load_over(path: &Path, base: &NavConfig) -> Result<NavConfig> {
        let text = std::fs::read_to_string(path).map_err(|e| CoreError::io(path, e))?;
        NavConfig::from_toml_str_over(&text, path, base)
    }

    /// Checks that every value can work: each numeric field finite and in
    /// its valid range (module docs), and the radius range not empty.
    pub fn validate(&self) -> Result<()> {
        self.validate_in(Path::new("<built-in>"), None)
    }

    /// Every numeric field with its valid range and unit, in the order of
    /// the module's table.
    /// The range of every numeric field (as `tofpipe limits` lists them).
    pub fn limits() -> Vec<Limit> {
        NavConfig::default().numeric_fields().into_iter().map(|(l, _)| l).collect()
    }

    fn numeric_fields(&self) -> Vec<(Limit, f64)> {
        let (g, f, fit, l, t) = (&self.gating, &self.filters, &self.fit, &self.landmarks, &self.tracking);
        vec![
            (Limit::above("gating.amplitude_per_count", 0.0, 1e6, "camera amplitude units per count"), g.amplitude_per_count),
            (Limit::new("gating.fit_min_amplitude_counts", 0.0, 1e6, "counts"), g.fit_min_amplitude_counts),
            (Limit::above("gating.fit_max_range_m", 0.0, 100.0, "m"), g.fit_max_range_m),
            (Limit::new("gating.min_amplitude_counts", 0.0, 1e6, "counts"), g.min_amplitude_counts),
            (Limit::new("gating.fit_subsample", 1.0, 1000.0, "points"), g.fit_subsample as f64),
            (Limit::above("filters.jump_edge_angle_deg", 0.0, 89.0, "degrees"), f.jump_edge_angle_deg),
            (Limit::above("fit.outlier_threshold_m", 0.0, 10.0, "m"), fit.outlier_threshold_m),
            (Limit::new("fit.refine_threshold_m", 0.0, 10.0, "m"), fit.refine_threshold_m),
            (Limit::new("fit.coarse_subsample", 1.0, 1000.0, "points"), fit.coarse_subsample as f64),
            (Limit::above("fit.refine_step_m", 0.0, 10.0, "m"), fit.refine_step_m),
            (Limit::new("fit.min_cone_apex_m", 0.0, 1000.0, "m"), fit.min_cone_apex_m),
            (Limit::new("fit.min_points", 7.0, 1e7, "points (the cone has 6 parameters)"), fit.min_points as f64),
            (Limit::new("fit.max_iterations", 1.0, 1e7, "iterations"), fit.max_iterations as f64),
            (Limit::above("fit.tolerance_m", 0.0, 1.0, "m"), fit.tolerance_m),
            (Limit::above("fit.cold_step_m", 0.0, 10.0, "m"), fit.cold_step_m),
            (Limit::above("fit.warm_step_m", 0.0, 10.0, "m"), fit.warm_step_m),
            (Limit::new("fit.min_inlier_fraction", 0.0, 1.0, "(a fraction)"), fit.min_inlier_fraction),
            (Limit::new("fit.min_theta_sectors", 0.0, 8.0, "of 8 sectors"), fit.min_theta_sectors as f64),
            (Limit::above("fit.min_radius_m", 0.0, 100.0, "m"), fit.min_radius_m),
            (Limit::above("fit.max_radius_m", 0.0, 100.0, "m"), fit.max_radius_m),
            (Limit::above("fit.max_tilt_deg", 0.0, 89.0, "degrees"), fit.max_tilt_deg),
            (Limit::above("landmarks.deviation_threshold_m", 0.0, 10.0, "m"), l.deviation_threshold_m),
            (Limit::new("landmarks.min_blob_pixels", 1.0, 1e7, "pixels"), l.min_blob_pixels as f64),
            (Limit::new("landmarks.min_area_m2", 0.0, 100.0, "m^2"), l.min_area_m2),
            (Limit::new("landmarks.min_adjacent_edge_m", 0.0, 100.0, "m"), l.min_adjacent_edge_m),
            (Limit::above("landmarks.max_internal_edge_m", 0.0, 100.0, "m"), l.max_internal_edge_m),
            (Limit::new("landmarks.min_edge_ratio", 0.0, 1000.0, "(a ratio)"), l.min_edge_ratio),
            (Limit::new("landmarks.theta_band_m", 0.0, 100.0, "m"), l.theta_band_m),
            (Limit::above("landmarks.edge_window_deg", 0.0, 180.0, "degrees"), l.edge_window_deg),
            (Limit::above("landmarks.trend_bin_m", 0.001, 10.0, "m"), l.trend_bin_m),
            (Limit::new("landmarks.noise_k", 0.0, 100.0, "sigma"), l.noise_k),
            (Limit::above("landmarks.internal_edge_quantile", 0.0, 1.0, "(a quantile)"), l.internal_edge_quantile),
            (Limit::new("landmarks.max_distance_m", 0.0, 1000.0, "m (0: no limit)"), l.max_distance_m),
            (Limit::new("landmarks.min_wall_area_m2", 0.0, 100.0, "m^2"), l.min_wall_area_m2),
            (Limit::new("pipe.nominal_diameter_m", 0.0, 100.0, "m (0: unknown)"), self.pipe.nominal_diameter_m),
            (Limit::above("tracking.gate_distance_m", 0.0, 100.0, "m"), t.gate_distance_m),
            (Limit::above("tracking.gate_angle_deg", 0.0, 180.0, "degrees"), t.gate_angle_deg),
            (Limit::new("tracking.confirm_frames", 1.0, 1e6, "frames"), t.confirm_frames as f64),
            (Limit::new("tracking.max_missed_frames", 0.0, 1e6, "frames"), t.max_missed_frames as f64),
            (Limit::new("tracking.prediction_window_frames", 1.0, 1e6, "frames"), t.prediction_window_frames as f64),
        ]
        .into_iter()
        .chain(self.localisation.numeric_fields())
        .chain(self.axis_view.numeric_fields())
        .chain(self.obstacles.numeric_fields())
        .chain(self.robot.numeric_fields())
        .chain(self.path.numeric_fields())
        .collect()
    }

    /// Validates; `text` (the TOML the configuration came from, if any)
    /// gives the line of an offending field.
    fn validate_in(&self, path: &Path, text: Option<&str>) -> Result<()> {
        let doc = text.and_then(TomlDoc::parse);
        let line_of = |field: &str| doc.as_ref().and_then(|d| d.line_of(field));
        let bad = |field: &str, message: String| CoreError::Field {
            path: path.to_path_buf(),
            line: line_of(field),
            field: field.to_string(),
            message,
        };
        for (limit, v) in self.numeric_fields() {
            limit.check(limit.path, v).map_err(|e| bad(&e.field, e.message))?;
        }
        self.localisation.check().map_err(|e| bad(&e.field, e.message))?;
        let fit = &self.fit;
        if fit.min_radius_m >= fit.max_radius_m {
            // Reported where the file sets the minimum, else the maximum
            // (`line_of` gives the `[fit]` table's line for a key the file
            // does not set).
            let field = if line_of("fit.min_radius_m") == line_of("fit") { "fit.max_radius_m" } else { "fit.min_radius_m" };
            return Err(bad(
                field,
                format!("fit.min_radius_m = {} must be below fit.max_radius_m = {}", fmt_num(fit.min_radius_m), fmt_num(fit.max_radius_m)),
            ));
        }
        Ok(())
    }
}

/// Recursively replaces `base`'s entries by `over`'s (tables merged key by
/// key, everything else replaced).
fn merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_seed_values() {
        let c = NavConfig::default();
        assert_eq!(c.gating.fit_min_amplitude_counts, 3000.0);
        assert_eq!(c.gating.fit_max_range_m, 1.5);
        assert_eq!(c.gating.min_amplitude_counts, 500.0);
        assert_eq!(c.fit.outlier_threshold_m, 0.10);
        assert_eq!(c.fit.min_cone_apex_m, 2.0);
        assert_eq!(c.landmarks.deviation_threshold_m, 0.03);
        assert_eq!(c.landmarks.min_blob_pixels, 20);
        assert_eq!(c.landmarks.min_area_m2, 0.01);
        assert_eq!(c.tracking.gate_angle_deg, 23.0);
        assert_eq!(c.tracking.confirm_frames, 5);
        c.validate().unwrap();
        // Ideal-profile scaling: 3000 counts -> 0.03, the amplitude
        // 0.5 * 0.2 / d^3 of a 0.4 m albedo-0.5 pipe wall at d = 1.49 m.
        let d = (0.5f64 * 0.2 / c.gating.fit_min_amplitude()).cbrt();
        assert!((d - 1.494).abs() < 1e-3, "{d}");
        assert_eq!(NavConfig::counts().gating.min_amplitude(), 500.0);
    }

    #[test]
    fn toml_partial_override_keeps_other_defaults() {
        let text = "[gating]\namplitude_per_count = 1.0\nfit_subsample = 10\n\n[tracking]\ngate_angle_deg = 30\n";
        let c = NavConfig::from_toml_str(text, Path::new("nav.toml")).unwrap();
        assert_eq!(c.gating.amplitude_per_count, 1.0);
        assert_eq!(c.gating.fit_subsample, 10);
        assert_eq!(c.tracking.gate_angle_deg, 30.0);
        assert_eq!(c.fit, FitConfig::default());
    }

    #[test]
    fn toml_unknown_field_names_file_line_and_field() {
        let text = "[fit]\noutlier_threshold_m = 0.1\nouter_threshold = 3\n";
        let e = NavConfig::from_toml_str(text, Path::new("nav.toml")).unwrap_err().to_string();
        assert!(e.starts_with("nav.toml: "), "{e}");
        assert!(e.contains("line 3"), "{e}");
        assert!(e.contains("outer_threshold"), "{e}");
    }

    #[test]
    fn invalid_values_are_rejected_with_the_field() {
        let text = "[gating]\nfit_subsample = 0\n";
        let e = NavConfig::from_toml_str(text, Path::new("a.toml")).unwrap_err().to_string();
        assert_eq!(e, "a.toml:2: gating.fit_subsample: 0 is out of range; valid: [1, 1000] points");
        let mut c = NavConfig::default();
        c.fit.outlier_threshold_m = -0.1;
        let e = c.validate().unwrap_err().to_string();
        assert_eq!(e, "<built-in>: fit.outlier_threshold_m: -0.1 is out of range; valid: (0, 10] m");
    }

    #[test]
    fn a_file_over_a_base_keeps_the_base_where_it_is_silent() {
        let text = "[fit]\nmin_points = 200\n";
        let c = NavConfig::from_toml_str_over(text, Path::new("a.toml"), &NavConfig::counts()).unwrap();
        assert_eq!(c.gating.amplitude_per_count, 1.0);
        assert_eq!(c.fit.min_points, 200);
        let c = NavConfig::from_toml_str_over("[gating]\namplitude_per_count = 1e-5\n", Path::new("a.toml"), &NavConfig::counts()).unwrap();
        assert_eq!(c, NavConfig::default());
        // Errors keep their line over a base too.
        let e = NavConfig::from_toml_str_over("\n[fit]\nmin_pionts = 3\n", Path::new("a.toml"), &NavConfig::counts()).unwrap_err();
        assert!(e.to_string().contains("line 3"), "{e}");
    }

    #[test]
    fn an_empty_radius_range_is_named_where_the_file_sets_it() {
        let e = NavConfig::from_toml_str("[fit]\nmax_radius_m = 0.04\n", Path::new("a.toml")).unwrap_err().to_string();
        assert_eq!(e, "a.toml:2: fit.max_radius_m: fit.min_radius_m = 0.05 must be below fit.max_radius_m = 0.04");
        let e = NavConfig::from_toml_str("[fit]\n\nmin_radius_m = 2.0\n", Path::new("a.toml")).unwrap_err().to_string();
        assert_eq!(e, "a.toml:3: fit.min_radius_m: fit.min_radius_m = 2 must be below fit.max_radius_m = 1");
    }
}
