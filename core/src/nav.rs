//! The per-frame navigation pipeline of seed 000 section 3 and its run over
//! a dataset.
//!
//! For each frame ([`Navigator::process`]):
//!
//! 1. Range smoothing (median of least span) and jump-edge flags (scalable
//!    span), seed 003 section II.C ([`crate::filters`]).
//! 2. Gating: a pixel is valid with a finite positive range and amplitude at
//!    least `min_amplitude`; the fit takes valid, unflagged pixels brighter
//!    than `fit_min_amplitude` and nearer than `fit_max_range_m`, every
//!    `fit_subsample`-th of them.
//! 3. Cylinder and cone fits by M-SAC and simplex ([`crate::fit`]),
//!    warm-started from the previous frame's fits, cold-started on the
//!    camera axis otherwise (and retried cold when a warm start fails).
//!    The cone is used unless its apex lies closer than `min_cone_apex_m`
//!    (seed 000 section 5.2) or it failed; the cone is fitted first and the
//!    cylinder only then (or on every frame with `fit.always_fit_both`). A
//!    frame where neither model passes is reported as a fit failure, with
//!    no landmarks. Each fit runs coarse-to-fine: the simplex on every
//!    `fit.coarse_subsample`-th point, then refined on all of them.
//! 4. Deviation image (seed 000 Figure 2): for every valid pixel, its ray
//!    meets the model at `A` (range `t_A`) and the measurement is `C` (range
//!    `t_C`); the deviation is `h_C - h_A = (t_C - t_A) (ray . axis)`. An
//!    opening lets the ray run on behind the wall, so openings deviate
//!    positively; obstacles and end walls, in front of the model,
//!    negatively and are not landmark candidates.
//! 5. Pixels deviating by more than `deviation_threshold_m` form 8-connected
//!    blobs; blobs of `min_blob_pixels` or more are classified by 3D area,
//!    adjacent and internal edges (seed 000 sections 3.2 and 5.2, see
//!    [`BlobFeatures`]).
//! 6. A landmark's position is its blob pixel with the lowest h (seed 000
//!    section 3.3), taken at `A`, its theta averaged over the blob's pixels
//!    within `theta_band_m` in h of it (not in the seed; see
//!    [`crate::config::LandmarkConfig::theta_band_m`]), where that ray crosses the pipe surface
//!    (and refined to the midpoint with its nearest-in-h neighbour outside
//!    the blob, as the edge lies between the two):
//!    the measured point `C` lies on the branch's far wall, up to a branch
//!    diameter beyond the opening, while `A` is the opening's near edge.
//!    `r_m` is the measured point's distance from the axis.
//! 7. Tracking ([`crate::track`]).
//!
//! [`navigate`] runs the pipeline over any [`FrameSource`]: a dataset or a
//! folder of MESA exports ([`crate::recording::Recording`]).

use crate::camera::CameraModel;
use crate::config::NavConfig;
use crate::dataset::Dataset;
use crate::error::{CoreError, Result};
use crate::filters::{JumpEdgeFilter, NEIGHBOURS, median_of_least_span, valid_range};
use crate::fit::{Fit, FitFailure, FitPoints, FitSettings, Loss, ModelKind, PipeModel, fit};
use crate::frame::{Frame, channels};
use crate::fsutil::write_json_atomic;
use crate::recording::{FrameSource, NAV_CHANNELS, require_channels};
use crate::track::{Track, Tracker};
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
    /// M-SAC cost `R` of seed 000 equation 2 (m^2) over `points`, with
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

/// Features of one blob (seed 000 sections 3.2, 5.2). Edges are 3D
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
}

/// A navigation run over a dataset.
#[derive(Debug, Clone, Default)]
pub struct NavRun {
    /// Contents of `detections.json`.
    pub detections: Vec<FrameDetections>,
    /// Contents of `tracks.json`.
    pub tracks: Vec<Track>,
    /// Per-frame deviation images `(index, frame)` when asked for.
    pub deviation_images: Vec<(usize, Frame)>,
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
    labels: Vec<u32>,
    stack: Vec<usize>,
    blob_pixels: Vec<usize>,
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
        Ok(Navigator {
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
            labels: vec![0; n],
            stack: Vec::with_capacity(n),
            blob_pixels: Vec::with_capacity(n),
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
        };

        // 4-6. Deviation, blobs, landmarks.
        self.labels.iter_mut().for_each(|l| *l = 0);
        let mut landmark_blobs: Vec<u32> = Vec::new();
        match &chosen {
            Ok(f) => {
                let model = f.model;
                self.deviation(&model);
                let (blobs, lms, lm_blobs) = self.landmarks(&model);
                out.blobs = blobs;
                out.landmarks = lms;
                landmark_blobs = lm_blobs;
            }
            Err(_) => {
                self.dev.iter_mut().for_each(|d| *d = f32::NAN);
                self.h_model.iter_mut().for_each(|d| *d = f32::NAN);
            }
        }

        // 7. Tracking.
        let dets: Vec<(f64, f64)> = out.landmarks.iter().map(|l| (l.distance_m, l.theta_rad)).collect();
        let ids = self.tracker.update(index, time_s, &dets);
        for (l, id) in out.landmarks.iter_mut().zip(ids) {
            l.track_id = id;
        }

        let debug = self.keep_debug.then(|| self.debug_frame(&landmark_blobs));
        Ok(FrameOutput { detections: out, debug })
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
    }

    fn point(&self, i: usize) -> DVec3 {
        self.rays[i] * self.range[i] as f64
    }

    /// Labels blobs into `self.labels` and classifies them. Returns the
    /// number of blobs kept, the landmarks and their blob labels.
    fn landmarks(&mut self, model: &PipeModel) -> (usize, Vec<Landmark>, Vec<u32>) {
        let (w, h) = (self.width, self.height);
        let thr = self.cfg.landmarks.deviation_threshold_m as f32;
        let cand = |dev: &[f32], i: usize| dev[i] > thr;
        let mut next = 0u32;
        let mut kept = 0usize;
        let mut out = Vec::new();
        let mut lm_labels = Vec::new();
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
            let feats = self.blob_features(label);
            if !feats.is_landmark {
                continue;
            }
            // Nearest point: the blob pixel with the lowest model h.
            let Some(&best) = self
                .blob_pixels
                .iter()
                .filter(|&&i| self.h_model[i].is_finite())
                .min_by(|&&a, &&b| self.h_model[a].total_cmp(&self.h_model[b]))
            else {
                continue;
            };
            let Some(t) = model.ray_intersection(self.rays[best]) else { continue };
            let a = model.axis.coords(self.rays[best] * t);
            // The edge lies between that pixel's centre and its 4-neighbour
            // outside the blob that is lowest in h: take the midpoint,
            // which halves the error of sampling the edge by pixels.
            let hb = self.h_model[best];
            let (row, col) = ((best / w) as isize, (best % w) as isize);
            let h_out = [(-1isize, 0isize), (1, 0), (0, -1), (0, 1)]
                .iter()
                .filter_map(|&(dr, dc)| {
                    let (r, c) = (row + dr, col + dc);
                    (r >= 0 && c >= 0 && r < h as isize && c < w as isize).then(|| r as usize * w + c as usize)
                })
                .filter(|&j| self.labels[j] != label && self.h_model[j] < hb)
                .map(|j| self.h_model[j])
                .fold(f32::NAN, f32::min);
            let distance = if h_out.is_finite() { 0.5 * (a.h + h_out as f64) } else { a.h };
            // Theta: circular mean over the blob's near band (see
            // `LandmarkConfig::theta_band_m`), the single lowest pixel's
            // theta being dominated by where along the flat near edge the
            // pixel grid happens to fall.
            let band = self.cfg.landmarks.theta_band_m;
            let theta = if band > 0.0 {
                let top = hb + band as f32;
                let (mut s, mut c) = (0.0f64, 0.0f64);
                for &i in &self.blob_pixels {
                    // (NaN: no model height, skipped too)
                    if self.h_model[i].is_nan() || self.h_model[i] > top {
                        continue;
                    }
                    let Some(t) = model.ray_intersection(self.rays[i]) else { continue };
                    let th = model.axis.coords(self.rays[i] * t).theta;
                    s += th.sin();
                    c += th.cos();
                }
                if s == 0.0 && c == 0.0 {
                    a.theta
                } else {
                    // rem_euclid of a tiny negative angle rounds to TAU.
                    let th = s.atan2(c).rem_euclid(std::f64::consts::TAU);
                    if th >= std::f64::consts::TAU { 0.0 } else { th }
                }
            } else {
                a.theta
            };
            let c = model.axis.coords(self.point(best));
            out.push(Landmark {
                distance_m: distance,
                theta_rad: theta,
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
        (kept, out, lm_labels)
    }

    /// Area and edges of the blob in `self.blob_pixels` (label `label`).
    fn blob_features(&self, label: u32) -> BlobFeatures {
        let (w, h) = (self.width, self.height);
        let lc = &self.cfg.landmarks;
        let in_blob = |j: usize| self.labels[j] == label;
        let reliable = |j: usize| in_blob(j) && !self.flags[j];
        let neighbour = |i: usize, dr: isize, dc: isize| -> Option<usize> {
            let (r, c) = ((i / w) as isize + dr, (i % w) as isize + dc);
            (r >= 0 && c >= 0 && r < h as isize && c < w as isize).then(|| r as usize * w + c as usize)
        };
        let (mut area, mut adjacent, mut internal) = (0.0f64, 0.0f64, 0.0f64);
        for &i in &self.blob_pixels {
            let p = self.point(i);
            for (dr, dc) in NEIGHBOURS {
                let Some(j) = neighbour(i, dr, dc) else { continue };
                if in_blob(j) {
                    if reliable(i) && reliable(j) {
                        internal = internal.max(p.distance(self.point(j)));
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
        let is_landmark = area > lc.min_area_m2
            && adjacent > lc.min_adjacent_edge_m
            && internal <= lc.max_internal_edge_m
            && adjacent >= lc.min_edge_ratio * internal;
        BlobFeatures { pixels: self.blob_pixels.len(), area_m2: area, adjacent_edge_m: adjacent, internal_edge_m: internal, is_landmark }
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
    let mut nav = source.navigator(cfg.clone())?;
    nav.keep_debug_images(keep_deviation);
    let mut run = NavRun::default();
    for i in 0..source.len() {
        let Some(info) = source.frame_info(i) else { break };
        let frame = source.read_frame(i)?;
        require_channels(&frame, &info.path, &NAV_CHANNELS)?;
        let out = nav.process(&frame, info.index, info.time_s).map_err(|e| e.in_file(&info.path))?;
        if let Some(d) = out.debug {
            run.deviation_images.push((info.index, d));
        }
        run.detections.push(out.detections);
    }
    run.tracks = nav.tracks();
    Ok(run)
}

/// Writes `dir/detections.json` and `dir/tracks.json` (atomically), and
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
    Ok(())
}
