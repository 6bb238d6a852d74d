//! Deviations of a cross-section from its nominal shape: a round pipe's
//! radius, ovality, dents and bulges; a rectangular duct's width, height,
//! angle and largest deviation. The laser-ring paper reconstructs the
//! section (section 3) and reports a duct's measured width and height
//! against the nominal (section 6.3, Table 3); the definitions below are
//! the project's shared ones, so that scene truth and measurement agree.
//!
//! **Definitions** (the scene's `[[pipes.dents]]`, `[[pipes.bulges]]`,
//! `ovality` keys use the same):
//!
//! * A *dent* on a round pipe of radius `R` is an inward radial
//!   displacement `w(theta, s) = depth cos^2(pi/2 dtheta / half_width)
//!   cos^2(pi/2 ds / half_length)` inside `|dtheta| < half_width`, `|ds| <
//!   half_length`. A *bulge* is the same outward (`height_m`).
//! * The *measured* dent depth is the largest inward deviation of the
//!   section from its fitted nominal circle; a bulge's height the largest
//!   outward one. Where the section is oval, the circle's deviation would
//!   carry the ovality's `+-R o / 2` as false dents and bulges, so the
//!   reference is the fitted ellipse ([`crate::ring::section::fit_ellipse`]),
//!   which is the fitted circle when the section is round.
//! * A defect is a contiguous azimuth run of points whose deviation exceeds
//!   half the threshold `T = max(k sigma, min_defect_m)` (hysteresis, so
//!   noise on its flank does not split it) and that holds at least
//!   `min_run_points` points above `T` (`sigma` = the RMS deviation of the
//!   reference fit's inliers, `k` = [`DeformParams::k_sigma`]). Its
//!   `depth_m` is the run's largest deviation, `azimuth_deg` the azimuth
//!   of that point, `extent_deg` the azimuth span of its points above `T`
//!   (first to last, plus one point spacing), and `width_deg` twice the
//!   span where the deviation exceeds half the depth: for the cos^2 profile
//!   above the half-depth full width is exactly `half_width`, so
//!   `width_deg` estimates the scene's `width_deg = 2 half_width` (when
//!   the depth exceeds `T`, so that half the depth is inside the run).
//! * *Ovality* `o = (D_max - D_min) / D_nominal = 2 (a - b) / (a + b)` from
//!   the ellipse's semi-axes; its axis angle is the major axis from the
//!   horizontal in the azimuth convention (deg, [0, 180)).
//! * A *rectangular duct*'s width (horizontal), height, angle, and the
//!   largest absolute distance of a point to the fitted rectangle.
//!
//! Azimuths are the project's `theta = atan2(-y, -x)` about the fitted
//! centre (0 left, 90 up, 180 right), in degrees.

use crate::ring::RingError;
use crate::ring::reconstruct::{CrossSection, azimuth};
use crate::ring::section::{Circle, Ellipse, Rect, fit_circle, fit_ellipse, fit_rect};
use serde::{Deserialize, Serialize};

/// Default threshold in noise units (assumed: 4 sigma; a run of 3 points
/// all beyond it by chance has probability ~(3e-5)^3 per position).
pub const DEFAULT_K_SIGMA: f64 = 4.0;

/// Default least defect depth whatever the noise (m; assumed: 1 mm, so a
/// noise-free section does not report rounding as defects).
pub const DEFAULT_MIN_DEFECT_M: f64 = 1e-3;

/// Default fewest points of a defect run (assumed).
pub const DEFAULT_MIN_RUN_POINTS: usize = 3;

/// The nominal shape a section is measured against.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NominalKind {
    /// A round pipe.
    Circle,
    /// A rectangular duct.
    Rect,
}

/// Settings of the defect detection.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeformParams {
    /// Threshold in units of the deviations' robust sigma.
    pub k_sigma: f64,
    /// Least deviation of a defect (m).
    pub min_defect_m: f64,
    /// Fewest points of a defect run.
    pub min_run_points: usize,
}

impl Default for DeformParams {
    fn default() -> Self {
        DeformParams { k_sigma: DEFAULT_K_SIGMA, min_defect_m: DEFAULT_MIN_DEFECT_M, min_run_points: DEFAULT_MIN_RUN_POINTS }
    }
}

impl DeformParams {
    /// Checks the ranges: `k_sigma >= 0`, `min_defect_m >= 0` finite,
    /// `min_run_points >= 1`.
    pub fn validate(&self) -> Result<(), RingError> {
        if !(self.k_sigma >= 0.0 && self.k_sigma.is_finite()) {
            return Err(RingError::Parameter(format!("deform.k_sigma = {} must be finite and >= 0", self.k_sigma)));
        }
        if !(self.min_defect_m >= 0.0 && self.min_defect_m.is_finite()) {
            return Err(RingError::Parameter(format!("deform.min_defect_m = {} must be finite and >= 0", self.min_defect_m)));
        }
        if self.min_run_points == 0 {
            return Err(RingError::Parameter("deform.min_run_points must be >= 1".to_string()));
        }
        Ok(())
    }
}

/// A dent or a bulge (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Defect {
    /// Azimuth of the largest deviation (deg).
    pub azimuth_deg: f64,
    /// Largest deviation (m, positive: inward for a dent, outward for a
    /// bulge).
    pub depth_m: f64,
    /// Azimuth span above the threshold (deg).
    pub extent_deg: f64,
    /// Twice the span above half the depth (deg; the scene's `width_deg`).
    pub width_deg: f64,
    /// Points in the run.
    pub points: usize,
}

/// Measures of a round section.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoundMeasures {
    /// Centre of the fitted circle (m, sensor frame).
    pub centre: [f64; 2],
    /// Radius of the fitted circle (m).
    pub radius_m: f64,
    /// Ovality `2 (a - b) / (a + b)` of the fitted ellipse.
    pub ovality: f64,
    /// Major axis from the horizontal (deg, [0, 180)).
    pub ovality_axis_deg: f64,
    /// Semi-axes of the fitted ellipse (m), major first.
    pub semi_axes_m: [f64; 2],
}

/// Measures of a rectangular section.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RectMeasures {
    /// Centre (m, sensor frame).
    pub centre: [f64; 2],
    /// Width (m): the extent along the axis nearest the horizontal.
    pub width_m: f64,
    /// Height (m).
    pub height_m: f64,
    /// Angle of the width axis (deg, (-45, 45]).
    pub angle_deg: f64,
    /// Largest absolute distance of a point to the rectangle (m).
    pub max_deviation_m: f64,
}

/// The deformations of one cross-section (written into `deformations.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Deformations {
    /// The nominal kind measured against.
    pub kind: NominalKind,
    /// Points of the section.
    pub points: usize,
    /// Robust sigma of the deviations from the reference (m).
    pub noise_m: f64,
    /// The defect threshold used (m).
    pub threshold_m: f64,
    /// Round-pipe measures (kind `circle`).
    pub round: Option<RoundMeasures>,
    /// Duct measures (kind `rect`).
    pub rect: Option<RectMeasures>,
    /// Dents, deepest first.
    pub dents: Vec<Defect>,
    /// Bulges, highest first.
    pub bulges: Vec<Defect>,
}

/// Measures the deformations of `section` against the nominal `kind`
/// (module docs).
pub fn measure(section: &CrossSection, kind: NominalKind, params: &DeformParams) -> Result<Deformations, RingError> {
    params.validate()?;
    let pts = &section.points;
    let (centre, dev, round, rect, noise) = match kind {
        NominalKind::Circle => {
            let c: Circle = fit_circle(pts)?;
            let e: Ellipse = fit_ellipse(pts)?;
            let dev: Vec<f64> = pts.iter().map(|&p| e.inward_deviation(p)).collect();
            let m = RoundMeasures {
                centre: c.centre,
                radius_m: c.radius_m,
                ovality: e.ovality(),
                ovality_axis_deg: e.angle_rad.to_degrees().rem_euclid(180.0),
                semi_axes_m: [e.a_m, e.b_m],
            };
            (e.centre, dev, Some(m), None, e.sigma_m)
        }
        NominalKind::Rect => {
            let r: Rect = fit_rect(pts)?;
            let dev: Vec<f64> = pts.iter().map(|&p| r.inward_deviation(p)).collect();
            let m = RectMeasures {
                centre: r.centre,
                width_m: r.width_m,
                height_m: r.height_m,
                angle_deg: r.angle_rad.to_degrees(),
                max_deviation_m: dev.iter().map(|d| d.abs()).fold(0.0, f64::max),
            };
            (r.centre, dev, None, Some(m), r.sigma_m)
        }
    };
    let threshold = (params.k_sigma * noise).max(params.min_defect_m);
    // Points in azimuth order about the fitted centre.
    let mut order: Vec<(f64, f64)> =
        pts.iter().zip(&dev).map(|(p, &d)| (azimuth(p[0] - centre[0], p[1] - centre[1]).to_degrees(), d)).collect();
    order.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut dents = runs(&order, threshold, params.min_run_points);
    let flipped: Vec<(f64, f64)> = order.iter().map(|&(a, d)| (a, -d)).collect();
    let mut bulges = runs(&flipped, threshold, params.min_run_points);
    dents.sort_by(|a, b| b.depth_m.total_cmp(&a.depth_m));
    bulges.sort_by(|a, b| b.depth_m.total_cmp(&a.depth_m));
    Ok(Deformations { kind, points: pts.len(), noise_m: noise, threshold_m: threshold, round, rect, dents, bulges })
}

/// Defect runs of `(azimuth_deg, deviation)` sorted by azimuth, circularly:
/// maximal runs above `threshold / 2` (hysteresis, so noise on a defect's
/// flank does not split it) holding at least `min_points` points above
/// `threshold`.
fn runs(order: &[(f64, f64)], threshold: f64, min_points: usize) -> Vec<Defect> {
    let n = order.len();
    let low = 0.5 * threshold;
    let above = |i: usize| order[i % n].1 > low;
    if n == 0 || (0..n).all(above) {
        // Everything deviates: no run has an end, nothing is a local defect.
        return Vec::new();
    }
    // Start after a point below the low threshold, so no run straddles it.
    let s = (0..n).find(|&i| !above(i)).unwrap_or(0) + 1;
    let step = mean_step(order);
    let span = |a: usize, b: usize| (order[b].0 - order[a].0).rem_euclid(360.0) + step;
    let mut out = Vec::new();
    let mut k = 0;
    while k < n {
        if !above(s + k) {
            k += 1;
            continue;
        }
        let mut len = 0;
        while len < n && above(s + k + len) {
            len += 1;
        }
        let idx: Vec<usize> = (0..len).map(|j| (s + k + j) % n).collect();
        let high: Vec<usize> = idx.iter().copied().filter(|&i| order[i].1 > threshold).collect();
        if high.len() >= min_points {
            let (imax, depth) = idx.iter().map(|&i| (i, order[i].1)).fold((idx[0], f64::MIN), |b, x| if x.1 > b.1 { x } else { b });
            // Half-depth full width: the first and last run points above depth / 2.
            let half: Vec<usize> = idx.iter().copied().filter(|&i| order[i].1 > 0.5 * depth).collect();
            let fwhm = match (half.first(), half.last()) {
                (Some(&a), Some(&b)) => span(a, b),
                _ => 0.0,
            };
            let extent = match (high.first(), high.last()) {
                (Some(&a), Some(&b)) => span(a, b),
                _ => 0.0,
            };
            out.push(Defect { azimuth_deg: order[imax].0, depth_m: depth, extent_deg: extent, width_deg: 2.0 * fwhm, points: len });
        }
        k += len;
    }
    out
}

/// Mean azimuth spacing of the points (deg): a run of `m` points spans `m`
/// spacings, one per point.
fn mean_step(order: &[(f64, f64)]) -> f64 {
    360.0 / order.len().max(1) as f64
}
