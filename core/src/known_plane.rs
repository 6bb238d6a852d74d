//! The grasping paper's calibration stage 3 (section II.B): the on-line
//! correction of one depth map to a known part of the scene, a table board.
//!
//! The stage-2 lookup table ([`crate::calibration`]) holds only under the
//! conditions of its calibration; a board of other reflectance or seen at
//! another angle still comes out "shifted and tilted in depth" (the paper:
//! up to 7.5 cm). Stage 3 fits the board in each frame and corrects every
//! pixel so that it lies on the known plane:
//!
//! 1. Points within `gate_m` of the known plane are the candidates (the
//!    board may be off by centimetres; the objects on it stand above).
//! 2. [`fit_plane_robust`] (M-SAC with inlier segmentation) fits the board
//!    among them, so objects on it do not spoil the fit.
//! 3. Each pixel's range `r` along its ray `u` becomes
//!    `r * r_known(u) / r_measured(u)`, the ranges at which `u` meets the
//!    known and the measured plane: the measured board maps exactly onto
//!    the known one, and what stands on it moves with it.
//!
//! A frame whose board is not found (too few candidates or no consensus)
//! is a [`KnownPlaneError`], never a panic.

use crate::plane::{Plane, PlaneError, PlaneFitSettings, fit_plane_robust};
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Why the correction could not be fitted or applied.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum KnownPlaneError {
    #[error("rays and ranges differ in length: {rays} rays, {ranges} ranges")]
    SizeMismatch { rays: usize, ranges: usize },
    #[error("the known plane is not seen: {candidates} pixels lie within {gate_m} m of it (need {needed}); is there a table in view?")]
    NotSeen { candidates: usize, gate_m: f64, needed: usize },
    #[error("the known plane could not be fitted among the {candidates} pixels near it: {source}")]
    Fit { candidates: usize, source: PlaneError },
    #[error("invalid setting: {0}")]
    InvalidSetting(String),
}

/// Settings of [`KnownPlaneCorrection::fit`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KnownPlaneSettings {
    /// Candidates lie within this of the known plane (m). Default 0.15:
    /// twice the paper's largest shift (7.5 cm).
    pub gate_m: f64,
    /// The board's robust fit (its inlier band, hypotheses, seed). Default
    /// [`PlaneFitSettings::default`] with an inlier band of 0.01 m (a few
    /// times the noise of a board at 0.75 m; objects stand higher).
    pub fit: PlaneFitSettings,
}

impl Default for KnownPlaneSettings {
    fn default() -> Self {
        KnownPlaneSettings { gate_m: 0.15, fit: PlaneFitSettings { inlier_threshold_m: 0.01, ..PlaneFitSettings::default() } }
    }
}

/// One frame's correction.
#[derive(Debug, Clone, PartialEq)]
pub struct KnownPlaneCorrection {
    pub known: Plane,
    /// The board as measured.
    pub measured: Plane,
    /// Pixels of the board (inliers of the measured plane).
    pub inliers: Vec<usize>,
    /// Distance between the two planes along the known normal, at the
    /// board's inlier centroid (m; positive: measured farther away).
    pub shift_m: f64,
    /// Angle between their normals (radians).
    pub tilt_rad: f64,
    /// RMS distance of the board's pixels from the known plane, before and
    /// after the correction (m).
    pub rms_before_m: f64,
    pub rms_after_m: f64,
}

impl KnownPlaneCorrection {
    /// Fits the correction of one frame: `rays` the unit pixel rays (camera
    /// frame), `range` the ranges (0 or non-finite = no measurement),
    /// `known` the board in the camera frame.
    pub fn fit(rays: &[DVec3], range: &[f32], known: &Plane, s: &KnownPlaneSettings) -> Result<KnownPlaneCorrection, KnownPlaneError> {
        if rays.len() != range.len() {
            return Err(KnownPlaneError::SizeMismatch { rays: rays.len(), ranges: range.len() });
        }
        if !(s.gate_m > 0.0 && s.gate_m.is_finite()) {
            return Err(KnownPlaneError::InvalidSetting(format!("gate_m = {} (must be > 0)", s.gate_m)));
        }
        let points: Vec<DVec3> = rays
            .iter()
            .zip(range)
            .map(|(u, &r)| {
                let p = *u * r as f64;
                if r > 0.0 && r.is_finite() && known.signed_distance(p).abs() <= s.gate_m { p } else { DVec3::NAN }
            })
            .collect();
        let candidates = points.iter().filter(|p| p.is_finite()).count();
        let needed = s.fit.min_inliers.max(3);
        if candidates < needed {
            return Err(KnownPlaneError::NotSeen { candidates, gate_m: s.gate_m, needed });
        }
        let fit = fit_plane_robust(&points, &s.fit).map_err(|source| KnownPlaneError::Fit { candidates, source })?;
        // Both planes are oriented with the camera on their positive side
        // (`d >= 0`), so their normals agree in sign.
        let measured = fit.plane;
        let centroid = fit.inliers.iter().map(|&i| points[i]).sum::<DVec3>() / fit.inliers.len() as f64;
        let on_measured = centroid - measured.normal * measured.signed_distance(centroid);
        let shift_m = -known.signed_distance(on_measured);
        let tilt_rad = measured.normal.dot(known.normal).clamp(-1.0, 1.0).acos();
        let mut c =
            KnownPlaneCorrection { known: *known, measured, inliers: fit.inliers, shift_m, tilt_rad, rms_before_m: 0.0, rms_after_m: 0.0 };
        let rms = |pts: &mut dyn Iterator<Item = DVec3>| {
            let (s2, n) = pts.fold((0.0, 0usize), |(s2, n), p| (s2 + known.signed_distance(p).powi(2), n + 1));
            (s2 / n.max(1) as f64).sqrt()
        };
        c.rms_before_m = rms(&mut c.inliers.iter().map(|&i| points[i]));
        c.rms_after_m = rms(&mut c.inliers.iter().map(|&i| rays[i] * c.corrected(rays[i], range[i] as f64)));
        Ok(c)
    }

    /// The corrected range of a measurement `r` along unit ray `u`; `r`
    /// itself where the ray meets either plane behind the camera or not at
    /// all.
    pub fn corrected(&self, u: DVec3, r: f64) -> f64 {
        match (self.known.range_along_ray(u), self.measured.range_along_ray(u)) {
            (Some(k), Some(m)) if k > 0.0 && m > 0.0 => r * k / m,
            _ => r,
        }
    }

    /// Corrects a whole range image in place (0 and non-finite ranges stay).
    pub fn apply(&self, rays: &[DVec3], range: &mut [f32]) -> Result<(), KnownPlaneError> {
        if rays.len() != range.len() {
            return Err(KnownPlaneError::SizeMismatch { rays: rays.len(), ranges: range.len() });
        }
        for (u, r) in rays.iter().zip(range.iter_mut()) {
            if *r > 0.0 && r.is_finite() {
                *r = self.corrected(*u, *r as f64) as f32;
            }
        }
        Ok(())
    }
}
