//! The per-frame navigation pipeline of the pipe-navigation paper section 3 and its run over
//! a dataset.
//!
//! For each frame ([`Navigator::process`]):
//!
//! 1. Range smoothing (median of least span) and jump-edge flags (scalable
//!    span), the grasping paper section II.C ([`crate::filters`]).
//! 2. Gating: a pixel is valid with a finite positive range and amplitude at
//!    least `min_amplitude`; the fit takes valid, unflagged pixels brighter
//!    than `fit_min_amplitude` and nearer than `fit_max_range_m`, every
//!    `fit_subsample`-th of them.
//! 3. Cylinder and cone fits by M-SAC and simplex ([`crate::fit`]),
//!    warm-started from the previous frame's fits, cold-started on the
//!    camera axis otherwise (and retried cold when a warm start fails).
//!    The cone is used unless its apex lies closer than `min_cone_apex_m`
//!    (the pipe-navigation paper section 5.2) or it failed; the cone is fitted first and the
//!    cylinder only then (or on every frame with `fit.always_fit_both`). A
//!    frame where neither model passes is reported as a fit failure, with
//!    no landmarks. Each fit runs coarse-to-fine: the simplex on every
//!    `fit.coarse_subsample`-th point, then refined on all of them.
//! 4. Deviation image (the pipe-navigation paper Figure 2): for every valid pixel, its ray
//!    meets the model at `A` (range `t_A`) and the measurement is `C` (range
//!    `t_C`); the deviation is `h_C - h_A = (t_C - t_A) (ray . axis)`. An
//!    opening lets the ray run on behind the wall, so openings deviate
//!    positively; obstacles and end walls, in front of the model,
//!    negatively and are not landmark candidates.
//!    The wall's trend along h (per 10 cm bin, a robust quadratic through
//!    the bins' median deviation of wall pixels) is subtracted, and the
//!    wall's noise measured (`landmarks.detrend`, `landmarks.noise_k`).
//! 5. Pixels deviating by more than `deviation_threshold_m`, or `noise_k`
//!    sigma of the wall's noise where that is more, form 8-connected
//!    blobs; blobs of `min_blob_pixels` or more are classified by 3D area,
//!    adjacent and internal edges (the pipe-navigation paper sections 3.2 and 5.2, see
//!    [`BlobFeatures`]; the internal edge is a quantile,
//!    `internal_edge_quantile`). Every kept blob is reported as a
//!    [`Candidate`] with the rule that rejected it.
//! 6. A landmark's theta is the circular mean of its blob's pixels within
//!    `theta_band_m` in h of its lowest-h pixel (not in the seed; see
//!    [`crate::config::LandmarkConfig::theta_band_m`]); its distance comes
//!    from the rim, by `landmarks.edge_estimate` (see
//!    [`crate::config::EdgeEstimate`]): by default a parabola through the
//!    midpoints of the edge pairs (blob pixel, lower wall pixel) around the
//!    rim, scaled to the nominal pipe radius (`pipe.nominal_diameter_m`).
//!    The measured point `C` of a blob pixel lies on the branch's far
//!    wall, up to a branch diameter beyond the opening, so positions are
//!    taken where rays meet the model (`A`) or on the wall next to the
//!    rim. `r_m` is the measured point's distance from the axis.
//! 7. Tracking ([`crate::track`]).
//!
//! [`navigate`] runs the pipeline over any [`FrameSource`]: a dataset or a
//! folder of MESA exports ([`crate::recording::Recording`]).

use crate::camera::CameraModel;
use crate::config::{AreaOn, EdgeEstimate, NavConfig};
use crate::dataset::Dataset;
use crate::error::{CoreError, Result};
use crate::filters::{JumpEdgeFilter, NEIGHBOURS, median_of_least_span, valid_range};
use crate::fit::{Fit, FitFailure, FitPoints, FitSettings, Loss, ModelKind, PipeModel, fit};
use crate::frame::{Frame, channels};
use crate::fsutil::write_json_atomic;
use crate::recording::{FrameSource, NAV_CHANNELS, require_channels};
use crate::track::{Track, Tracker, angle_diff};
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A fitted model as written to `detections.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelReport {
    pub kind: ModelKind,
    pub x0: f64,
    pub y0: f64,
    pub x1: f64,
    pub y1: f64,
    /// Radius at h = 0 (m).
    pub r: f64,
    /// `k = d radius / d h`; 0 for the cylinder.
    pub steepness: f64,
    /// Apex distance ahead of a narrowing cone (m), else `None`.
    pub apex_m: Option<f64>,
    /// M-SAC cost `R` of the pipe-navigation paper equation 2 (m^2) over `points`, with
    /// threshold `threshold_m`.
    pub cost: f64,
    pub threshold_m: f64,
    pub points: usize,
    pub inliers: usize,
    pub evaluations: usize,
}

impl ModelReport {
    pub fn from_fit(f: &Fit) -> Self {
        let a = f.model.axis;
        ModelReport {
            kind: f.kind,
            x0: a.x0,
            y0: a.y0,
            x1: a.x1,
            y1: a.y1,
            r: a.r,
            steepness: f.model.steepness,
            apex_m: f.model.apex_distance(),
            cost: f.cost,
            threshold_m: f.threshold_m,
            points: f.points,
            inliers: f.inliers,
            evaluations: f.evaluations,
        }
    }

    pub fn model(&self) -> PipeModel {
        PipeModel {
            axis: crate::pipe::PipeAxis { x0: self.x0, y0: self.y0, x1: self.x1, y1: self.y1, r: self.r },
            steepness: self.steepness,
        }
    }
}

/// A detected landmark as written to `detections.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Landmark {
    /// h of the landmark's nearest point (m).
    pub distance_m: f64,
    pub theta_rad: f64,
    /// Distance of the measured point from the axis (m).
    pub r_m: f64,
    pub area_m2: f64,
    pub pixels: usize,
    pub adjacent_edge_m: f64,
    pub internal_edge_m: f64,
    /// Pixel of the nearest point.
    pub col: usize,
    pub row: usize,
    /// Track the landmark was given.
    pub track_id: usize,
}

/// Features of one blob (the pipe-navigation paper sections 3.2, 5.2). Edges are 3D
/// distances between the measured points of 8-neighbouring pixels:
/// internal between two unflagged blob pixels, adjacent between a blob
/// pixel and a valid pixel outside the blob. Jump-edge pixels may belong to
/// a blob and count for adjacent edges (an opening's rim is a jump edge)
/// but not for area or internal edges (their points are unreliable).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BlobFeatures {
    pub pixels: usize,
    pub area_m2: f64,
    pub adjacent_edge_m: f64,
    pub internal_edge_m: f64,
    pub is_landmark: bool,
    /// The first rule the blob fails, `None` for a landmark.
    pub rejected_by: Option<Rule>,
}

/// A landmark rule of the pipe-navigation paper (sections 3.2, 5.2), named
/// in [`Candidate::rejected_by`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Rule {
    /// Area not above `landmarks.min_wall_area_m2` (or `min_area_m2` for
    /// the measured area, `landmarks.area_on`).
    Area,
    /// Largest adjacent edge not above `landmarks.min_adjacent_edge_m`.
    AdjacentEdge,
    /// Largest internal edge above `landmarks.max_internal_edge_m`.
    InternalEdge,
    /// Adjacent edge below `landmarks.min_edge_ratio` times the internal.
    EdgeRatio,
    /// Distance beyond `landmarks.max_distance_m` (not in the paper).
    Distance,
}

/// A blob kept by the size threshold, landmark or not, as written to
/// `detections.json`: what the classification saw, and which rule
/// rejected it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    pub pixels: usize,
    pub area_m2: f64,
    pub adjacent_edge_m: f64,
    pub internal_edge_m: f64,
    /// Distance and theta as a landmark would have them.
    pub distance_m: f64,
    pub theta_rad: f64,
    pub rejected_by: Option<Rule>,
}

/// Where a blob lies: its lowest-h pixel, and the landmark distance and
/// theta read off it.
#[derive(Debug, Clone, Copy)]
struct BlobPosition {
    pixel: usize,
    distance: f64,
    theta: f64,
}

/// The wall trend and noise per bin from the bins' own `(median, sigma)`
/// (`None`: too few wall pixels): a quadratic in h through the bins'
/// medians, each bin weighing alike, refitted without the bins that lie
/// off it by more than `max(5 mm, 3 x 1.4826 MAD)` of the residuals. Bins
/// across an opening are such outliers: where a T's two openings take the
/// whole circumference, the pixels within the outlier threshold of the
/// model are the branches' near walls, not the pipe's. Every bin takes the
/// fit's trend (constant beyond the bins on it) and the noise law fitted
/// below. `None` when no bin has wall pixels.
fn smooth_trend(stats: &[Option<(f32, f32)>], bin: f64) -> Option<Vec<(f32, f32)>> {
    let pts: Vec<(f64, f64)> = stats.iter().enumerate().filter_map(|(b, s)| s.map(|(m, _)| ((b as f64 + 0.5) * bin, m as f64))).collect();
    if pts.is_empty() {
        return None;
    }
    // Start from the bins' median (robust to the outlying bins), then fit
    // the quadratic to the bins near the current curve.
    let mut keep = vec![true; pts.len()];
    let mut m: Vec<f32> = pts.iter().map(|p| p.1 as f32).collect();
    let mut coef = [median_in_place(&mut m) as f64, 0.0, 0.0];
    for round in 0..5 {
        let used: Vec<(f64, f64)> = pts.iter().zip(&keep).filter(|(_, k)| **k).map(|(p, _)| *p).collect();
        // Fewer than 4 bins: the constant, no curvature to fit.
        if round > 0 && used.len() >= 4 {
            coef = polyfit2(&used).unwrap_or(coef);
        }
        let eval = |h: f64| coef[0] + h * (coef[1] + h * coef[2]);
        let mut res: Vec<f32> = pts.iter().map(|p| (p.1 - eval(p.0)).abs() as f32).collect();
        let tol = (3.0 * 1.4826 * median_in_place(&mut res.clone()) as f64).max(TREND_TOLERANCE_M);
        let next: Vec<bool> = pts.iter().map(|p| (p.1 - eval(p.0)).abs() <= tol).collect();
        res.clear();
        if (round > 0 && next == keep) || next.iter().filter(|k| **k).count() < 2 {
            break;
        }
        keep = next;
    }
    // Held constant beyond the first and last bins on the fit: no
    // extrapolation of the quadratic.
    let (lo, hi) =
        pts.iter().zip(&keep).filter(|(_, k)| **k).fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (p, _)| (lo.min(p.0), hi.max(p.0)));
    let eval = |h: f64| {
        let h = if lo <= hi { h.clamp(lo, hi) } else { h };
        coef[0] + h * (coef[1] + h * coef[2])
    };
    // Noise: sigma = a h^2 with a the median of sigma / h^2 over the bins
    // (a range noise growing as 1/amplitude^p, the wall's amplitude as
    // 1/h^3 for a camera near the axis; p = 1/2 for shot noise, 1 for read
    // noise: h^1.5 to h^3, taken as h^2). The median keeps the bins across
    // an opening, where the "wall" pixels are the branch's and spread
    // widely, from setting it.
    let mut ratios: Vec<f32> =
        stats.iter().enumerate().filter_map(|(b, s)| s.map(|(_, sigma)| sigma / (((b as f64 + 0.5) * bin).powi(2) as f32))).collect();
    let a = median_in_place(&mut ratios) as f64;
    Some(
        (0..stats.len())
            .map(|b| {
                let h = (b as f64 + 0.5) * bin;
                (eval(h) as f32, (a * h * h) as f32)
            })
            .collect(),
    )
}

/// Least-squares quadratic `c0 + c1 h + c2 h^2` through `pts`; `None` when
/// singular.
/// Floor of the incidence cosine in [`Navigator::wall_footprint`]: a ray
/// that grazes the model (beyond 4 m in a 0.20 m pipe) counts as meeting it
/// at 87 degrees.
const MIN_FOOTPRINT_COS: f64 = 0.05;

/// Solid angle of each pixel (sr): the cross product of the half-steps to
/// the neighbouring rays along the row and the column (a one-sided step at
/// the border).
fn pixel_solid_angles(rays: &[DVec3], width: usize, height: usize) -> Vec<f64> {
    let step = |a: usize, b: usize, k: f64| (rays[a] - rays[b]) * k;
    (0..width * height)
        .map(|i| {
            let (row, col) = (i / width, i % width);
            let along = |lo: usize, hi: usize, stride: usize, at: usize, n: usize| match (at > 0, at + 1 < n) {
                (true, true) => step(hi, lo, 0.5),
                (false, true) => step(i + stride, i, 1.0),
                (true, false) => step(i, i - stride, 1.0),
                (false, false) => DVec3::ZERO,
            };
            let dc = along(i.wrapping_sub(1), i + 1, 1, col, width);
            let dr = along(i.wrapping_sub(width), i + width, width, row, height);
            dc.cross(dr).length()
        })
        .collect()
}

fn polyfit2(pts: &[(f64, f64)]) -> Option<[f64; 3]> {
    // Centre h for conditioning, then shift the polynomial back.
    let hm = pts.iter().map(|p| p.0).sum::<f64>() / pts.len() as f64;
    let mut a = [[0.0f64; 3]; 3];
    let mut r = [0.0f64; 3];
    for &(h, y) in pts {
        let x = h - hm;
        let v = [1.0, x, x * x];
        for i in 0..3 {
            for j in 0..3 {
                a[i][j] += v[i] * v[j];
            }
            r[i] += v[i] * y;
        }
    }
    let det3 = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det3(&a);
    if d.abs() < 1e-18 {
        return None;
    }
    let mut c = [0.0f64; 3];
    for (k, ck) in c.iter_mut().enumerate() {
        let mut m = a;
        for i in 0..3 {
            m[i][k] = r[i];
        }
        *ck = det3(&m) / d;
    }
    // c0 + c1 (h - hm) + c2 (h - hm)^2 in powers of h.
    Some([c[0] - c[1] * hm + c[2] * hm * hm, c[1] - 2.0 * c[2] * hm, c[2]])
}

/// Smallest tolerance of a bin's median about the trend (m): on ideal
/// frames the medians are 0 to 1e-7 m and the opening's bins 8 mm to 4 cm
/// off.
const TREND_TOLERANCE_M: f64 = 0.005;

/// Fewest wall pixels in an h bin for its own trend and noise figures.
pub const MIN_TREND_PIXELS: usize = 20;
/// Most h bins of the trend (1000 bins of 10 cm: 100 m).
const MAX_TREND_BINS: usize = 1000;

/// The median of `v` (upper median for an even count), reordering it; 0
/// for an empty slice.
fn median_in_place(v: &mut [f32]) -> f32 {
    if v.is_empty() {
        return 0.0;
    }
    let mid = v.len() / 2;
    let (_, m, _) = v.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
    *m
}

/// An angle in [0, 2 pi) (`rem_euclid` of a tiny negative angle rounds to
/// 2 pi, which is mapped to 0).
fn wrap_angle(a: f64) -> f64 {
    let t = a.rem_euclid(std::f64::consts::TAU);
    if t >= std::f64::consts::TAU { 0.0 } else { t }
}

/// One frame's results as written to `detections.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameDetections {
    pub index: usize,
    pub time_s: f64,
    /// The model used for the deviation image; `None` on a fit failure.
    pub model: Option<ModelReport>,
    /// Why no model was used.
    pub fit_failure: Option<String>,
    pub cylinder: Option<ModelReport>,
    pub cylinder_failure: Option<String>,
    pub cone: Option<ModelReport>,
    pub cone_failure: Option<String>,
    /// Blobs that passed the size threshold, landmarks or not.
    pub blobs: usize,
    pub landmarks: Vec<Landmark>,
    /// Those blobs, with their features and the rule that rejected each
    /// one that is not a landmark.
    #[serde(default)]
    pub candidates: Vec<Candidate>,
}

/// A navigation run over a dataset.
#[derive(Debug, Clone, Default)]
pub struct NavRun {
    /// Contents of `detections.json`.
    pub detections: Vec<FrameDetections>,
    /// Contents of `tracks.json`.
    pub tracks: Vec<Track>,
    /// Contents of `localisation.json`, one estimate per frame, where the
    /// run had a map ([`navigate_with_map`]).
    pub localisation: Option<Vec<crate::localise::LocalisationFrame>>,
    /// Per-frame deviation images `(index, frame)` when asked for.
    pub deviation_images: Vec<(usize, Frame)>,
    /// Contents of `obstacles.json` ([`crate::path`]).
    pub obstacles: Vec<crate::path::FrameObstacles>,
    /// Contents of `obstacle_tracks.json`.
    pub obstacle_tracks: Vec<Track>,
    /// Contents of `paths.json`.
    pub paths: Vec<crate::path::FramePath>,
    /// Per-frame along-axis views with their paths, with the deviation
    /// images.
    pub axis_views: Vec<crate::path::AxisViewImage>,
}

/// Channels of a deviation image.
pub mod debug_channels {
    /// `h_C - h_A` in metres; NaN where invalid or the ray misses the model.
    pub const DEVIATION: &str = "deviation";
    /// Blob number (1, 2, ...) of candidate pixels in kept blobs, else 0.
    pub const BLOB: &str = "blob";
    /// 1 for pixels of blobs classified as landmarks.
    pub const LANDMARK: &str = "landmark";
    /// 1 for jump-edge pixels.
    pub const JUMP_EDGE: &str = "jump_edge";
    /// 1 for pixels used by the fit.
    pub const FIT: &str = "fit";
}

/// The per-frame pipeline with its state: warm starts, tracker, and
/// buffers reused from frame to frame.
#[derive(Debug)]
pub struct Navigator {
    cfg: NavConfig,
    settings: FitSettings,
    width: usize,
    height: usize,
    rays: Vec<DVec3>,
    /// Each pixel's solid angle (sr), from the steps to its neighbours'
    /// rays (one-sided at the image border).
    solid_angle: Vec<f64>,
    jump: Option<JumpEdgeFilter>,
    warm_cylinder: Option<PipeModel>,
    warm_cone: Option<PipeModel>,
    tracker: Tracker,
    keep_debug: bool,
    // Scratch.
    range: Vec<f32>,
    span: Vec<f32>,
    median: Vec<f32>,
    flags: Vec<bool>,
    valid: Vec<bool>,
    fit_mask: Vec<bool>,
    pts: FitPoints,
    /// Every `coarse_subsample`-th of `pts` (empty: no coarse stage).
    coarse_pts: FitPoints,
    radial: Vec<f32>,
    dev: Vec<f32>,
    h_model: Vec<f32>,
    /// Per-pixel candidate threshold on the deviation.
    cand_thr: Vec<f32>,

    /// Internal edges of the blob being classified.
    internal_edges: std::cell::RefCell<Vec<f64>>,
    labels: Vec<u32>,
    stack: Vec<usize>,
    blob_pixels: Vec<usize>,
    /// Along-axis view, obstacles, occupancy grid and path ([`crate::path`]).
    obstacle_nav: crate::path::ObstacleNavigator,
}

impl Navigator {
    /// A navigator for frames of `camera`.
    pub fn new(camera: &CameraModel, cfg: NavConfig) -> Result<Self> {
        camera.validate()?;
        Navigator::from_rays(camera.pixel_rays(), camera.width, camera.height, cfg)
    }

    /// A navigator for frames whose pixel rays (unit, camera frame,
    /// row-major) are given, e.g. read off a calibrated camera's point
    /// cloud.
    pub fn from_rays(rays: Vec<DVec3>, width: usize, height: usize, cfg: NavConfig) -> Result<Self> {
        cfg.validate()?;
        if rays.len() != width * height || width < 3 || height < 3 {
            return Err(CoreError::Camera(format!(
                "{} rays for a {width} x {height} image (need one per pixel, at least 3 x 3)",
                rays.len()
            )));
        }
        let jump = cfg.filters.jump_edges.then(|| JumpEdgeFilter::new(&rays, width, height, cfg.filters.jump_edge_angle_deg.to_radians()));
        let n = width * height;
        let obstacle_nav = crate::path::ObstacleNavigator::new(&rays, width, height, &cfg);
        let solid_angle = pixel_solid_angles(&rays, width, height);
        Ok(Navigator {
            solid_angle,
            settings: FitSettings::from_config(&cfg.fit),
            tracker: Tracker::new(cfg.tracking.clone()),
            cfg,
            width,
            height,
            rays,
            jump,
            warm_cylinder: None,
            warm_cone: None,
            keep_debug: false,
            range: Vec::with_capacity(n),
            span: Vec::with_capacity(n),
            median: Vec::with_capacity(n),
            flags: vec![false; n],
            valid: vec![false; n],
            fit_mask: vec![false; n],
            pts: FitPoints::with_capacity(n),
            coarse_pts: FitPoints::with_capacity(n),
            radial: Vec::with_capacity(n),
            dev: vec![f32::NAN; n],
            h_model: vec![f32::NAN; n],
            cand_thr: vec![0.0; n],

            internal_edges: std::cell::RefCell::new(Vec::new()),
            labels: vec![0; n],
            stack: Vec::with_capacity(n),
            blob_pixels: Vec::with_capacity(n),
            obstacle_nav,
        })
    }

    /// Also build a deviation image per frame ([`FrameOutput::debug`]).
    pub fn keep_debug_images(&mut self, keep: bool) {
        self.keep_debug = keep;
    }

    pub fn config(&self) -> &NavConfig {
        &self.cfg
    }

    /// Forgets the warm starts (next frame starts on the camera axis).
    pub fn reset_warm_start(&mut self) {
        self.warm_cylinder = None;
        self.warm_cone = None;
    }

    /// The tracks so far.
    pub fn tracks(&self) -> Vec<Track> {
        self.tracker.tracks()
    }

    /// Whether landmark track `track_id` is confirmed as of the last frame.
    pub fn track_confirmed(&self, track_id: usize) -> bool {
        self.tracker.is_confirmed(track_id)
    }

    /// Runs the pipeline on one frame. Errors only for a frame that does
    /// not fit the navigator (size, no `range` channel); bad content (no
    /// pipe, zeros, NaN) is a fit failure in the result.
    pub fn process(&mut self, frame: &Frame, index: usize, time_s: f64) -> Result<FrameOutput> {
        if frame.width != self.width || frame.height != self.height {
            return Err(CoreError::SizeMismatch {
                expected_w: self.width,
                expected_h: self.height,
                got_w: frame.width,
                got_h: frame.height,
            });
        }
        let raw = frame.channel(channels::RANGE)?;
        let amplitude = frame.get(channels::AMPLITUDE);
        let (w, h) = (self.width, self.height);
        let n = w * h;

        // 1. Filters.
        if self.cfg.filters.smoothing {
            median_of_least_span(raw, w, h, &mut self.range, &mut self.span, &mut self.median);
        } else {
            self.range.clear();
            self.range.extend_from_slice(raw);
        }
        match &self.jump {
            Some(j) => j.apply(&self.range, &mut self.flags),
            None => self.flags.iter_mut().for_each(|f| *f = false),
        }

        // 2. Gating.
        let g = &self.cfg.gating;
        let (min_amp, fit_amp) = (g.min_amplitude() as f32, g.fit_min_amplitude() as f32);
        let fit_range = g.fit_max_range_m as f32;
        let sub = g.fit_subsample;
        self.pts.clear();
        let mut gated = 0usize;
        for i in 0..n {
            let r = self.range[i];
            // Without an amplitude channel every pixel passes the amplitude
            // gates.
            let a = amplitude.map_or(f32::INFINITY, |a| a[i]);
            let ok = valid_range(r) && a >= min_amp;
            self.valid[i] = ok;
            let fit_ok = ok && !self.flags[i] && a > fit_amp && r < fit_range;
            self.fit_mask[i] = false;
            if fit_ok {
                if gated.is_multiple_of(sub) {
                    self.pts.push(self.rays[i] * r as f64);
                    self.fit_mask[i] = true;
                }
                gated += 1;
            }
        }

        // 3. Fits: the cone first; the cylinder where the cone is not
        // used (or always, with `always_fit_both`).
        self.coarse_pts.clear();
        let k = self.cfg.fit.coarse_subsample;
        if k > 1 && self.pts.len() / k >= self.cfg.fit.min_points {
            for i in (0..self.pts.len()).step_by(k) {
                self.coarse_pts.push(self.pts.get(i));
            }
        }
        let min_apex = self.cfg.fit.min_cone_apex_m;
        let cone = if self.cfg.fit.cone { Some(self.fit_kind(ModelKind::Cone)) } else { None };
        let cone_usable = matches!(&cone, Some(Ok(c)) if c.model.apex_distance().is_none_or(|a| a >= min_apex));
        let cyl = if cone_usable && !self.cfg.fit.always_fit_both {
            Err(FitFailure::Frame("not fitted: the cone is used".into()))
        } else {
            self.fit_kind(ModelKind::Cylinder)
        };
        let cyl_fitted = !cone_usable || self.cfg.fit.always_fit_both;
        if !cyl_fitted {
            self.warm_cylinder = None;
        }
        let chosen: std::result::Result<Fit, String> = match (&cone, &cyl) {
            (Some(Ok(c)), _) if c.model.apex_distance().is_none_or(|a| a >= min_apex) => Ok(c.clone()),
            (_, Ok(c)) => Ok(c.clone()),
            (Some(Ok(c)), Err(e)) => Err(format!(
                "cone apex {:.2} m ahead (< {min_apex} m) and cylinder failed: {e}",
                c.model.apex_distance().unwrap_or(f64::NAN)
            )),
            (Some(Err(ec)), Err(e)) => Err(format!("cone: {ec}; cylinder: {e}")),
            (None, Err(e)) => Err(format!("cylinder: {e}")),
        };
        let mut out = FrameDetections {
            index,
            time_s,
            model: chosen.as_ref().ok().map(ModelReport::from_fit),
            fit_failure: chosen.as_ref().err().cloned(),
            cylinder: cyl.as_ref().ok().map(ModelReport::from_fit),
            cylinder_failure: if cyl_fitted { cyl.as_ref().err().map(|e| e.to_string()) } else { None },
            cone: cone.as_ref().and_then(|c| c.as_ref().ok()).map(ModelReport::from_fit),
            cone_failure: cone.as_ref().and_then(|c| c.as_ref().err()).map(|e| e.to_string()),
            blobs: 0,
            landmarks: Vec::new(),
            candidates: Vec::new(),
        };

        // 4-6. Deviation, blobs, landmarks.
        self.labels.iter_mut().for_each(|l| *l = 0);
        let mut landmark_blobs: Vec<u32> = Vec::new();
        match &chosen {
            Ok(f) => {
                let model = f.model;
                self.deviation(&model);
                let (blobs, lms, lm_blobs, candidates) = self.landmarks(&model);
                out.blobs = blobs;
                out.landmarks = lms;
                out.candidates = candidates;
                landmark_blobs = lm_blobs;
            }
            Err(_) => {
                self.dev.iter_mut().for_each(|d| *d = f32::NAN);
                self.h_model.iter_mut().for_each(|d| *d = f32::NAN);
            }
        }

        // Along-axis view, obstacles, occupancy grid and path (crate::path).
        let model = chosen.as_ref().ok().map(|f| f.model);
        let obstacles = self.obstacle_nav.process(&self.rays, &self.range, &self.valid, model, index, time_s, self.keep_debug);

        // 7. Tracking.
        let dets: Vec<(f64, f64)> = out.landmarks.iter().map(|l| (l.distance_m, l.theta_rad)).collect();
        let ids = self.tracker.update(index, time_s, &dets);
        for (l, id) in out.landmarks.iter_mut().zip(ids) {
            l.track_id = id;
        }

        let debug = self.keep_debug.then(|| self.debug_frame(&landmark_blobs));
        Ok(FrameOutput { detections: out, debug, obstacles })
    }

    /// Fits one model kind, warm then (on failure) cold, and updates the
    /// warm start.
    fn fit_kind(&mut self, kind: ModelKind) -> std::result::Result<Fit, FitFailure> {
        let warm = match kind {
            // A cylinder not fitted on the previous frame starts from this
            // frame's cone (fitted first), as a cylinder of its radius at
            // h = 1 m.
            ModelKind::Cylinder => self
                .warm_cylinder
                .or_else(|| self.warm_cone.map(|c| PipeModel::cylinder(crate::pipe::PipeAxis { r: c.radius_at(1.0), ..c.axis }))),
            ModelKind::Cone => self.warm_cone.or(self.warm_cylinder),
        };
        let refine = self.cfg.fit.refine_threshold_m;
        let fine = FitSettings { loss: Loss::Msac { t: refine }, ..self.settings };
        let mut result = Err(FitFailure::Frame("not fitted".into()));
        if let Some(init) = warm {
            let s = if refine > 0.0 { fine } else { self.settings };
            let s = FitSettings { max_restarts: 0, ..s };
            result = self.staged_fit(kind, &init, self.cfg.fit.warm_step_m, &s);
        }
        if result.is_err() && !matches!(result, Err(FitFailure::TooFewPoints { .. })) {
            let cold = self.cold_start();
            result = self.staged_fit(kind, &cold, self.cfg.fit.cold_step_m, &self.settings.clone());
            if refine > 0.0
                && let Ok(first) = &result
            {
                let fine = FitSettings { max_restarts: 0, ..fine };
                result = self.staged_fit(kind, &first.model, self.cfg.fit.warm_step_m, &fine);
            }
        }
        let slot = match kind {
            ModelKind::Cylinder => &mut self.warm_cylinder,
            ModelKind::Cone => &mut self.warm_cone,
        };
        *slot = result.as_ref().ok().map(|f| f.model);
        result
    }

    /// One fit from `init`, coarse-to-fine (see
    /// [`crate::config::FitConfig::coarse_subsample`]) when the frame has
    /// a coarse point set: the simplex on the coarse points, then from its
    /// answer on all points with step `refine_step_m` and no restarts. A
    /// failed coarse stage falls back to the full fit from `init`. The
    /// reported evaluations are those of both stages.
    fn staged_fit(&self, kind: ModelKind, init: &PipeModel, step: f64, s: &FitSettings) -> std::result::Result<Fit, FitFailure> {
        if self.coarse_pts.is_empty() {
            return fit(&self.pts, kind, init, step, s);
        }
        match fit(&self.coarse_pts, kind, init, step, s) {
            Ok(c) => {
                let fine = FitSettings { max_restarts: 0, ..*s };
                let mut r = fit(&self.pts, kind, &c.model, self.cfg.fit.refine_step_m, &fine)?;
                r.evaluations += c.evaluations;
                r.iterations += c.iterations;
                Ok(r)
            }
            Err(_) => fit(&self.pts, kind, init, step, s),
        }
    }

    /// The seed's first-frame start: a cylinder on the camera axis, with the
    /// median distance of the fit points from the optical axis as radius.
    fn cold_start(&mut self) -> PipeModel {
        self.radial.clear();
        for i in 0..self.pts.len() {
            let (x, y) = (self.pts.x[i], self.pts.y[i]);
            self.radial.push((x * x + y * y).sqrt());
        }
        let r = if self.radial.is_empty() {
            0.2
        } else {
            let mid = self.radial.len() / 2;
            let (_, m, _) = self.radial.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
            *m as f64
        };
        PipeModel::on_camera_axis(r)
    }

    fn deviation(&mut self, model: &PipeModel) {
        let u = model.axis.direction();
        let h0 = -model.axis.origin().dot(u);
        for i in 0..self.width * self.height {
            self.dev[i] = f32::NAN;
            self.h_model[i] = f32::NAN;
            let d = self.rays[i];
            let Some(t) = model.ray_intersection(d) else { continue };
            let du = d.dot(u);
            self.h_model[i] = (h0 + t * du) as f32;

            if self.valid[i] {
                self.dev[i] = ((self.range[i] as f64 - t) * du) as f32;
            }
        }
        self.wall_trend();
    }

    /// Detrending and the noise-scaled threshold (see
    /// [`crate::config::LandmarkConfig::detrend`] and `noise_k`): per bin of
    /// `trend_bin_m` along the model h, the median and the robust spread of
    /// the deviation of wall pixels (valid, unflagged, within
    /// `fit.outlier_threshold_m` of the model); the median is subtracted
    /// from the bin's deviations and `self.cand_thr` gets each pixel's
    /// candidate threshold. A bin with fewer than [`MIN_TREND_PIXELS`]
    /// wall pixels takes the nearest bin's figures.
    fn wall_trend(&mut self) {
        let lc = &self.cfg.landmarks;
        let base = lc.deviation_threshold_m as f32;
        let n = self.width * self.height;
        self.cand_thr.clear();
        self.cand_thr.resize(n, base);
        if !lc.detrend && lc.noise_k <= 0.0 {
            return;
        }
        let bin = lc.trend_bin_m;
        let t = self.cfg.fit.outlier_threshold_m as f32;
        let max_h = self.h_model.iter().copied().filter(|h| h.is_finite()).fold(0.0f32, f32::max) as f64;
        let nb = ((max_h / bin).ceil() as usize).clamp(1, MAX_TREND_BINS);
        let bin_of = |h: f32| ((h.max(0.0) as f64 / bin) as usize).min(nb - 1);
        let mut samples: Vec<Vec<f32>> = vec![Vec::new(); nb];
        for i in 0..n {
            let d = self.dev[i];
            if self.valid[i] && !self.flags[i] && d.is_finite() && d.abs() < t {
                samples[bin_of(self.h_model[i])].push(d);
            }
        }
        // (median, sigma) per populated bin.
        let stats: Vec<Option<(f32, f32)>> = samples
            .iter_mut()
            .map(|v| {
                if v.len() < MIN_TREND_PIXELS {
                    return None;
                }
                let m = median_in_place(v);
                v.iter_mut().for_each(|d| *d = (*d - m).abs());
                Some((m, 1.4826 * median_in_place(v)))
            })
            .collect();
        let Some(filled) = smooth_trend(&stats, bin) else { return };
        let k = lc.noise_k as f32;
        for i in 0..n {
            let h = self.h_model[i];
            if !h.is_finite() {
                continue;
            }
            let (m, sigma) = filled[bin_of(h)];
            if lc.detrend && self.dev[i].is_finite() {
                self.dev[i] -= m;
            }
            self.cand_thr[i] = base.max(k * sigma);
        }
    }

    fn point(&self, i: usize) -> DVec3 {
        self.rays[i] * self.range[i] as f64
    }

    /// Labels blobs into `self.labels` and classifies them. Returns the
    /// number of blobs kept, the landmarks, their blob labels and every kept
    /// blob as a candidate.
    fn landmarks(&mut self, model: &PipeModel) -> (usize, Vec<Landmark>, Vec<u32>, Vec<Candidate>) {
        let (w, h) = (self.width, self.height);
        let thr = std::mem::take(&mut self.cand_thr);
        let cand = |dev: &[f32], i: usize| dev[i] > thr[i];
        let mut next = 0u32;
        let mut kept = 0usize;
        let mut out = Vec::new();
        let mut lm_labels = Vec::new();
        let mut candidates = Vec::new();
        for start in 0..w * h {
            if self.labels[start] != 0 || !cand(&self.dev, start) {
                continue;
            }
            next += 1;
            let label = next;
            // Flood fill (8-connected).
            self.blob_pixels.clear();
            self.stack.clear();
            self.stack.push(start);
            self.labels[start] = label;
            while let Some(i) = self.stack.pop() {
                self.blob_pixels.push(i);
                let (row, col) = ((i / w) as isize, (i % w) as isize);
                for (dr, dc) in NEIGHBOURS {
                    let (r, c) = (row + dr, col + dc);
                    if r < 0 || c < 0 || r >= h as isize || c >= w as isize {
                        continue;
                    }
                    let j = r as usize * w + c as usize;
                    if self.labels[j] == 0 && cand(&self.dev, j) {
                        self.labels[j] = label;
                        self.stack.push(j);
                    }
                }
            }
            if self.blob_pixels.len() < self.cfg.landmarks.min_blob_pixels {
                // Too small: unlabel so the debug image shows kept blobs only
                // (u32::MAX marks "visited").
                for k in 0..self.blob_pixels.len() {
                    let i = self.blob_pixels[k];
                    self.labels[i] = u32::MAX;
                }
                continue;
            }
            kept += 1;
            let feats = self.blob_features(model, label);
            let Some(pos) = self.blob_position(model, label) else { continue };
            let max_d = self.cfg.landmarks.max_distance_m;
            let feats = if feats.is_landmark && max_d > 0.0 && pos.distance > max_d {
                BlobFeatures { is_landmark: false, rejected_by: Some(Rule::Distance), ..feats }
            } else {
                feats
            };
            candidates.push(Candidate {
                pixels: feats.pixels,
                area_m2: feats.area_m2,
                adjacent_edge_m: feats.adjacent_edge_m,
                internal_edge_m: feats.internal_edge_m,
                distance_m: pos.distance,
                theta_rad: pos.theta,
                rejected_by: feats.rejected_by,
            });
            if !feats.is_landmark {
                continue;
            }
            let best = pos.pixel;
            let c = model.axis.coords(self.point(best));
            out.push(Landmark {
                distance_m: pos.distance,
                theta_rad: pos.theta,
                r_m: c.r,
                area_m2: feats.area_m2,
                pixels: feats.pixels,
                adjacent_edge_m: feats.adjacent_edge_m,
                internal_edge_m: feats.internal_edge_m,
                col: best % w,
                row: best / w,
                track_id: 0,
            });
            lm_labels.push(label);
        }
        self.cand_thr = thr;
        (kept, out, lm_labels, candidates)
    }

    /// The position of the blob in `self.blob_pixels` (label `label`):
    /// its lowest-h pixel (the pipe-navigation paper, section 3.3), its
    /// theta (circular mean over the near band, `theta_band_m`) and its
    /// distance by `landmarks.edge_estimate`. `None` when no blob pixel's
    /// ray meets the model.
    fn blob_position(&self, model: &PipeModel, label: u32) -> Option<BlobPosition> {
        let (w, h) = (self.width, self.height);
        let lc = &self.cfg.landmarks;
        let &best = self
            .blob_pixels
            .iter()
            .filter(|&&i| self.h_model[i].is_finite())
            .min_by(|&&a, &&b| self.h_model[a].total_cmp(&self.h_model[b]))?;
        let theta_at = |i: usize| model.ray_intersection(self.rays[i]).map(|t| model.axis.coords(self.rays[i] * t).theta);
        let lowest_theta = theta_at(best)?;
        let hb = self.h_model[best];
        // Theta: circular mean over the blob's near band (see
        // `LandmarkConfig::theta_band_m`), the single lowest pixel's theta
        // being dominated by where along the flat near edge the pixel grid
        // happens to fall.
        let theta = if lc.theta_band_m > 0.0 {
            let top = hb + lc.theta_band_m as f32;
            let (mut s, mut c) = (0.0f64, 0.0f64);
            for &i in &self.blob_pixels {
                // (NaN: no model height, skipped too)
                if self.h_model[i].is_nan() || self.h_model[i] > top {
                    continue;
                }
                let Some(th) = theta_at(i) else { continue };
                s += th.sin();
                c += th.cos();
            }
            if s == 0.0 && c == 0.0 { lowest_theta } else { wrap_angle(s.atan2(c)) }
        } else {
            lowest_theta
        };
        let four = |i: usize| {
            let (row, col) = ((i / w) as isize, (i % w) as isize);
            [(-1isize, 0isize), (1, 0), (0, -1), (0, 1)].into_iter().filter_map(move |(dr, dc)| {
                let (r, c) = (row + dr, col + dc);
                (r >= 0 && c >= 0 && r < h as isize && c < w as isize).then(|| r as usize * w + c as usize)
            })
        };
        let outside_lower = |i: usize, j: usize| self.labels[j] != label && self.h_model[j] < self.h_model[i];
        let distance = match lc.edge_estimate {
            EdgeEstimate::LowestPixel => hb as f64,
            EdgeEstimate::LowestPairMidpoint => {
                // The edge lies between that pixel's centre and its
                // 4-neighbour outside the blob that is lowest in h.
                let h_out = four(best).filter(|&j| outside_lower(best, j)).map(|j| self.h_model[j]).fold(f32::NAN, f32::min);
                if h_out.is_finite() { 0.5 * (hb as f64 + h_out as f64) } else { hb as f64 }
            }
            EdgeEstimate::RimFit => {
                // Every edge pair: a blob pixel and a valid 4-neighbour
                // outside the blob, lower in h; its offset from the
                // landmark's theta is that of the mean of the two pixels'
                // thetas, its h their midpoint. Least squares of
                // h = a + c dtheta^2 over the pairs within the window.
                let window = lc.edge_window_deg.to_radians();
                let nominal = 0.5 * self.cfg.pipe.nominal_diameter_m;
                // Sums for the normal equations in x = dtheta^2.
                let (mut n, mut sx, mut sxx, mut sy, mut sxy) = (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
                for &i in &self.blob_pixels {
                    if !self.h_model[i].is_finite() {
                        continue;
                    }
                    let Some(ti) = theta_at(i) else { continue };
                    for j in four(i).filter(|&j| self.valid[j] && outside_lower(i, j)) {
                        let Some(tj) = theta_at(j) else { continue };
                        let off = angle_diff(ti + 0.5 * angle_diff(tj, ti), theta);
                        if off.abs() > window {
                            continue;
                        }
                        // The wall pixel's measured point, scaled to the
                        // nominal radius (see `PipeConfig`), plus half the
                        // step to the blob pixel along the model.
                        let c = model.axis.coords(self.point(j));
                        let k = if nominal > 0.0 && c.r > 0.0 { nominal / c.r } else { 1.0 };
                        let y = k * (c.h + 0.5 * (self.h_model[i] - self.h_model[j]) as f64);
                        let x = off * off;
                        n += 1.0;
                        sx += x;
                        sxx += x * x;
                        sy += y;
                        sxy += x * y;
                    }
                }
                let det = n * sxx - sx * sx;
                if n == 0.0 {
                    hb as f64
                } else if n >= 3.0 && det > 1e-12 * n * n && (n * sxy - sx * sy) > 0.0 {
                    (sxx * sy - sx * sxy) / det
                } else {
                    // Too few pairs, all at one offset, or the rim not
                    // rising away from the centre: their mean.
                    sy / n
                }
            }
        };
        // (The rim fit scales each pair itself.)
        let distance = if lc.edge_estimate == EdgeEstimate::RimFit { distance } else { distance * self.cfg.pipe.scale_at(model, distance) };
        Some(BlobPosition { pixel: best, distance, theta })
    }

    /// Area and edges of the blob in `self.blob_pixels` (label `label`).
    fn blob_features(&self, model: &PipeModel, label: u32) -> BlobFeatures {
        let (w, h) = (self.width, self.height);
        let lc = &self.cfg.landmarks;
        let in_blob = |j: usize| self.labels[j] == label;
        let reliable = |j: usize| in_blob(j) && !self.flags[j];
        let neighbour = |i: usize, dr: isize, dc: isize| -> Option<usize> {
            let (r, c) = ((i / w) as isize + dr, (i % w) as isize + dc);
            (r >= 0 && c >= 0 && r < h as isize && c < w as isize).then(|| r as usize * w + c as usize)
        };
        let (mut area, mut adjacent) = (0.0f64, 0.0f64);
        let mut internals = self.internal_edges.borrow_mut();
        internals.clear();
        for &i in &self.blob_pixels {
            let p = self.point(i);
            for (dr, dc) in NEIGHBOURS {
                let Some(j) = neighbour(i, dr, dc) else { continue };
                if in_blob(j) {
                    if reliable(i) && reliable(j) {
                        internals.push(p.distance(self.point(j)));
                    }
                } else if self.valid[j] {
                    adjacent = adjacent.max(p.distance(self.point(j)));
                }
            }
            if !reliable(i) {
                continue;
            }
            // Surface element: cross product of the 3D steps to blob
            // neighbours along the rows and columns (one-sided where one
            // side is outside); a missing direction uses the pixel's
            // angular size at its range.
            let step = |a: Option<usize>, b: Option<usize>| -> Option<DVec3> {
                match (a.filter(|&j| reliable(j)), b.filter(|&j| reliable(j))) {
                    (Some(a), Some(b)) => Some((self.point(a) - self.point(b)) * 0.5),
                    (Some(a), None) => Some(self.point(a) - p),
                    (None, Some(b)) => Some(p - self.point(b)),
                    (None, None) => None,
                }
            };
            let ray_step = |a: Option<usize>, b: Option<usize>| -> f64 {
                let (a, b) = (a.unwrap_or(i), b.unwrap_or(i));
                let k = if a != i && b != i { 0.5 } else { 1.0 };
                (self.rays[a] - self.rays[b]).length() * k * self.range[i] as f64
            };
            let (cr, cl) = (neighbour(i, 0, 1), neighbour(i, 0, -1));
            let (rd, ru) = (neighbour(i, 1, 0), neighbour(i, -1, 0));
            area += match (step(cr, cl), step(rd, ru)) {
                (Some(a), Some(b)) => a.cross(b).length(),
                (Some(a), None) => a.length() * ray_step(rd, ru),
                (None, Some(b)) => b.length() * ray_step(cr, cl),
                (None, None) => ray_step(cr, cl) * ray_step(rd, ru),
            };
        }
        if lc.area_on == AreaOn::Wall {
            area = self.blob_pixels.iter().map(|&i| self.wall_footprint(model, i)).sum();
        }
        // Each internal edge was seen from both of its pixels.
        let internal = if internals.is_empty() {
            0.0
        } else {
            let last = internals.len() - 1;
            let q = ((last as f64 * lc.internal_edge_quantile).round() as usize).min(last);
            let (_, v, _) = internals.select_nth_unstable_by(q, |a, b| a.total_cmp(b));
            *v
        };
        let min_area = if lc.area_on == AreaOn::Wall { lc.min_wall_area_m2 } else { lc.min_area_m2 };
        let rejected_by = if area <= min_area {
            Some(Rule::Area)
        } else if adjacent <= lc.min_adjacent_edge_m {
            Some(Rule::AdjacentEdge)
        } else if internal > lc.max_internal_edge_m {
            Some(Rule::InternalEdge)
        } else if adjacent < lc.min_edge_ratio * internal {
            Some(Rule::EdgeRatio)
        } else {
            None
        };
        BlobFeatures {
            pixels: self.blob_pixels.len(),
            area_m2: area,
            adjacent_edge_m: adjacent,
            internal_edge_m: internal,
            is_landmark: rejected_by.is_none(),
            rejected_by,
        }
    }

    /// Area of pixel `i`'s footprint on the model surface (m^2), 0 where
    /// its ray misses the model (see [`AreaOn::Wall`]).
    fn wall_footprint(&self, model: &PipeModel, i: usize) -> f64 {
        let d = self.rays[i];
        let Some(t) = model.ray_intersection(d) else { return 0.0 };
        let u = model.axis.direction();
        let q = d * t - model.axis.origin();
        let radial = (q - u * q.dot(u)).normalize_or_zero();
        // Gradient of r - (r0 + k h): the outward normal of the cone.
        let normal = (radial - u * model.steepness).normalize_or_zero();
        let cos_i = normal.dot(d).abs().max(MIN_FOOTPRINT_COS);
        t * t * self.solid_angle[i] / cos_i
    }

    fn debug_frame(&self, landmark_blobs: &[u32]) -> Frame {
        let n = self.width * self.height;
        let mut f = Frame::new(self.width, self.height);
        let blob: Vec<f32> = self.labels.iter().map(|&l| if l == u32::MAX { 0.0 } else { l as f32 }).collect();
        let lm: Vec<f32> = self.labels.iter().map(|l| if landmark_blobs.contains(l) { 1.0 } else { 0.0 }).collect();
        let flag = |v: &[bool]| v.iter().map(|&b| if b { 1.0 } else { 0.0 }).collect::<Vec<f32>>();
        // All channels have n values by construction.
        debug_assert_eq!(blob.len(), n);
        let _ = f.insert(debug_channels::DEVIATION, self.dev.clone());
        let _ = f.insert(debug_channels::BLOB, blob);
        let _ = f.insert(debug_channels::LANDMARK, lm);
        let _ = f.insert(debug_channels::JUMP_EDGE, flag(&self.flags));
        let _ = f.insert(debug_channels::FIT, flag(&self.fit_mask));
        let _ = f.insert(channels::RANGE, self.range.clone());
        f
    }
}

/// What [`Navigator::process`] returns.
#[derive(Debug, Clone)]
pub struct FrameOutput {
    pub detections: FrameDetections,
    /// The deviation image, if asked for ([`Navigator::keep_debug_images`]).
    pub debug: Option<Frame>,
    /// Obstacles and path ([`crate::path::ObstacleNavigator`]); the
    /// along-axis view image with the debug images.
    pub obstacles: crate::path::ObstacleFrame,
}

/// Runs the navigator over every frame of a dataset, in order.
pub fn navigate_dataset(ds: &Dataset, cfg: &NavConfig) -> Result<NavRun> {
    navigate(ds, cfg, false)
}

/// As [`navigate_dataset`], keeping each frame's deviation image when
/// `keep_deviation` (for [`write_run`] with `debug`).
pub fn navigate_dataset_with(ds: &Dataset, cfg: &NavConfig, keep_deviation: bool) -> Result<NavRun> {
    navigate(ds, cfg, keep_deviation)
}

/// Runs the navigator over every frame of `source` (a dataset, a MESA
/// folder, any [`FrameSource`]), in order, keeping each frame's deviation
/// image when `keep_deviation`. Every frame must hold the channels of
/// [`crate::recording::NAV_CHANNELS`]; an error reading or using a frame
/// names its file.
pub fn navigate(source: &dyn FrameSource, cfg: &NavConfig, keep_deviation: bool) -> Result<NavRun> {
    navigate_with_map(source, cfg, keep_deviation, None)
}

/// As [`navigate`]; with a map, also localises the robot along its route
/// ([`crate::localise`], settings `cfg.localisation`): after each frame the
/// frame's landmark detections, with whether their tracks are confirmed
/// (only those weigh), and the frame's time go to the particle filter, and
/// [`NavRun::localisation`] holds its estimate per frame.
pub fn navigate_with_map(
    source: &dyn FrameSource,
    cfg: &NavConfig,
    keep_deviation: bool,
    map: Option<&crate::map::LandmarkMap>,
) -> Result<NavRun> {
    navigate_calibrated(source, cfg, keep_deviation, map, None)
}

/// As [`navigate_with_map`], with each frame's range corrected by a
/// per-pixel range calibration first ([`crate::calibration`]; its size must
/// be the recording's).
pub fn navigate_calibrated(
    source: &dyn FrameSource,
    cfg: &NavConfig,
    keep_deviation: bool,
    map: Option<&crate::map::LandmarkMap>,
    calibration: Option<&crate::calibration::RangeCalibration>,
) -> Result<NavRun> {
    navigate_with_camera(source, cfg, keep_deviation, map, calibration, None)
}

/// As [`navigate_calibrated`], with the pixel rays of `camera` (a stage-1
/// calibration, [`crate::intrinsics`]) in place of the source's own.
pub fn navigate_with_camera(
    source: &dyn FrameSource,
    cfg: &NavConfig,
    keep_deviation: bool,
    map: Option<&crate::map::LandmarkMap>,
    calibration: Option<&crate::calibration::RangeCalibration>,
    camera: Option<&CameraModel>,
) -> Result<NavRun> {
    let mut localiser = map.map(|m| crate::localise::Localiser::new(m, cfg.localisation.clone())).transpose()?;
    let mut localisation = Vec::new();
    let mut nav = match camera {
        Some(c) => Navigator::new(c, cfg.clone())?,
        None => source.navigator(cfg.clone())?,
    };
    nav.keep_debug_images(keep_deviation);
    let mut run = NavRun::default();
    for i in 0..source.len() {
        let Some(info) = source.frame_info(i) else { break };
        let mut frame = source.read_frame(i)?;
        require_channels(&frame, &info.path, &NAV_CHANNELS)?;
        if let Some(cal) = calibration {
            let mut range = frame.channel(crate::frame::channels::RANGE)?.to_vec();
            cal.apply(&mut range).map_err(|e| e.in_file(&info.path))?;
            frame.insert(crate::frame::channels::RANGE, range)?;
        }
        let out = nav.process(&frame, info.index, info.time_s).map_err(|e| e.in_file(&info.path))?;
        if let Some(f) = localiser.as_mut() {
            let seen: Vec<crate::localise::Measurement> = (out.detections.landmarks.iter())
                .map(|l| crate::localise::Measurement {
                    distance_m: l.distance_m,
                    side: crate::track::Side::of_theta(l.theta_rad),
                    confirmed: nav.track_confirmed(l.track_id),
                })
                .collect();
            localisation.push(f.step(info.index, info.time_s, &seen));
        }
        if let Some(d) = out.debug {
            run.deviation_images.push((info.index, d));
        }
        run.detections.push(out.detections);
        run.obstacles.push(out.obstacles.obstacles);
        run.paths.push(out.obstacles.path);
        run.axis_views.extend(out.obstacles.image);
    }
    run.tracks = nav.tracks();
    run.localisation = localiser.map(|_| localisation);
    run.obstacle_tracks = nav.obstacle_nav.tracks();
    Ok(run)
}

/// Writes `dir/detections.json`, `dir/tracks.json` and, where the run had a
/// map, `dir/localisation.json` (atomically), and
/// with `debug` each kept deviation image as `dir/deviation/NNNNNN.exr`.
pub fn write_run(dir: &Path, run: &NavRun, debug: bool) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| CoreError::io(dir, e))?;
    if debug {
        if run.deviation_images.is_empty() && !run.detections.is_empty() {
            return Err(CoreError::Invalid {
                path: dir.to_path_buf(),
                message: "debug output asked for, but the run kept no deviation images \
                          (navigate with keep_deviation)"
                    .into(),
            });
        }
        let dev_dir = dir.join("deviation");
        std::fs::create_dir_all(&dev_dir).map_err(|e| CoreError::io(&dev_dir, e))?;
        for (index, frame) in &run.deviation_images {
            frame.write_exr(&dev_dir.join(format!("{index:06}.exr")))?;
        }
    }
    write_json_atomic(&dir.join("detections.json"), &run.detections)?;
    write_json_atomic(&dir.join("tracks.json"), &run.tracks)?;
    if let Some(l) = &run.localisation {
        write_json_atomic(&dir.join("localisation.json"), l)?;
    }
    // Obstacles and paths (crate::path); with `debug` the along-axis views
    // as `dir/axis_view/NNNNNN.png`.
    write_json_atomic(&dir.join("obstacles.json"), &run.obstacles)?;
    write_json_atomic(&dir.join("obstacle_tracks.json"), &run.obstacle_tracks)?;
    write_json_atomic(&dir.join("paths.json"), &run.paths)?;
    if debug {
        let view_dir = dir.join("axis_view");
        std::fs::create_dir_all(&view_dir).map_err(|e| CoreError::io(&view_dir, e))?;
        for v in &run.axis_views {
            v.write_png(&view_dir.join(format!("{:06}.png", v.index)))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod trend_tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn polyfit2_recovers_a_quadratic() {
        // Exact data: the fit is exact up to rounding (1e-9 on values of
        // order 0.1, far above f64's 1e-16 after the centring).
        let pts: Vec<(f64, f64)> = (0..12)
            .map(|i| (0.35 + 0.1 * i as f64, 0.02 - 0.03 * (0.35 + 0.1 * i as f64) + 0.011 * (0.35 + 0.1 * i as f64).powi(2)))
            .collect();
        let c = polyfit2(&pts).expect("not singular");
        for (got, want) in c.iter().zip([0.02, -0.03, 0.011]) {
            assert!((got - want).abs() < 1e-9, "{c:?}");
        }
        // Two points cannot fix three coefficients.
        assert!(polyfit2(&pts[..2]).is_none());
    }

    #[test]
    fn smooth_trend_ignores_the_bins_across_an_opening() {
        // Wall bins on a quadratic with 1 mm scatter (seeded), three bins of
        // an opening 2-4 cm off it: the trend must follow the wall within
        // 2 mm (twice the scatter) at every bin, the opening's included, and
        // hold its last value beyond the data.
        let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
        let bin = 0.1;
        let wall = |h: f64| 0.01 + 0.02 * h - 0.015 * h * h;
        let mut stats: Vec<Option<(f32, f32)>> = (0..25)
            .map(|b| {
                let h = (b as f64 + 0.5) * bin;
                (3..=18).contains(&b).then(|| ((wall(h) + rng.random_range(-0.001..0.001)) as f32, (0.002 * h * h) as f32))
            })
            .collect();
        for (b, off) in [(12, 0.04), (13, 0.02), (14, -0.03)] {
            let h = (b as f64 + 0.5) * bin;
            stats[b] = Some(((wall(h) + off) as f32, 0.05));
        }
        let t = smooth_trend(&stats, bin).expect("a trend");
        for (b, &(m, _)) in t.iter().enumerate().take(19).skip(3) {
            let h = (b as f64 + 0.5) * bin;
            assert!((m as f64 - wall(h)).abs() < 0.002, "bin {b}: {m} vs {}", wall(h));
        }
        assert_eq!(t[24].0, t[18].0, "held beyond the last bin");
        // Noise: sigma = a h^2 with a the median ratio (0.002), the opening's
        // 5 cm spreads notwithstanding.
        let h = 2.45;
        assert!((t[24].1 as f64 - 0.002 * h * h).abs() < 1e-6, "{}", t[24].1);
        // No bin with wall pixels: no trend.
        assert!(smooth_trend(&[None, None], bin).is_none());
    }

    #[test]
    fn median_in_place_is_the_upper_median() {
        assert_eq!(median_in_place(&mut [3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median_in_place(&mut [4.0, 1.0, 3.0, 2.0]), 3.0);
        assert_eq!(median_in_place(&mut []), 0.0);
    }
}

#[cfg(test)]
mod area_tests {
    use super::*;
    use crate::camera::CameraModel;

    /// The footprints of the pixels that see a band of a cylinder add up
    /// to the band's area: h in [1.0, 1.2] m of a 0.20 m pipe on the
    /// optical axis lies wholly in the SR3000's field of view (its ring is
    /// 11.3 degrees off axis, the half-fields are 23.8 and 19.8 degrees),
    /// so the sum must be 2 pi R dh = 0.2513 m^2. Pixels are counted whole
    /// at the band's two edges; a pixel's footprint along h there is
    /// h^2 / R times its 5 mrad, 2.5-3.6 cm, and the edge pixels fall in or
    /// out at random along the ring, so the sum is within a few per cent:
    /// 3 % is asserted.
    #[test]
    fn wall_footprints_add_up_to_the_area_of_a_band_of_the_pipe() {
        let camera = CameraModel::centred(176, 144, 0.008, 40e-6);
        let nav = Navigator::new(&camera, NavConfig::default()).expect("valid camera");
        let model = PipeModel::on_camera_axis(0.20);
        let (lo, hi) = (1.0, 1.2);
        let area: f64 = (0..nav.rays.len())
            .filter(|&i| {
                model.ray_intersection(nav.rays[i]).is_some_and(|t| {
                    let h = model.axis.coords(nav.rays[i] * t).h;
                    (lo..hi).contains(&h)
                })
            })
            .map(|i| nav.wall_footprint(&model, i))
            .sum();
        let want = std::f64::consts::TAU * 0.20 * (hi - lo);
        assert!((area / want - 1.0).abs() < 0.03, "area {area} m^2, band {want} m^2");
    }

    /// The solid angles of all pixels add up to the field of view's: for a
    /// pinhole, the solid angle of the rectangle of half-sizes a, b (in
    /// units of the focal length) is 4 asin(a b / sqrt((1 + a^2)(1 + b^2))).
    /// Border pixels take one-sided steps, exact to first order, so the sum
    /// is within 0.5 % (a pixel's curvature over the field is below that).
    #[test]
    fn pixel_solid_angles_add_up_to_the_field_of_view() {
        let camera = CameraModel::centred(176, 144, 0.008, 40e-6);
        let rays = camera.pixel_rays();
        let total: f64 = pixel_solid_angles(&rays, 176, 144).iter().sum();
        let (a, b) = (88.0 / 200.0, 72.0 / 200.0);
        let want = 4.0 * (a * b / ((1.0f64 + a * a) * (1.0 + b * b)).sqrt()).asin();
        assert!((total / want - 1.0).abs() < 0.005, "sum {total} sr, field {want} sr");
    }
}
