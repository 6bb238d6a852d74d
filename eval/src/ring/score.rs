//! Scoring a profile run against the truth of its ring dataset: how far the
//! reconstructed sections lie from the true ones, the duct's width and
//! height, the error against distance from the viewpoint (the laser-ring
//! paper's Fig. 14), and the deformations against the scene's.
//!
//! The paper's headline (section 6.3, Table 3): a maximum error of 11 mm and
//! a relative error of 2.2 % in a 500 x 600 mm duct. 11 mm / 500 mm is
//! 2.2 %, so its relative error is read here as the largest point error
//! over the smaller nominal dimension (the diameter of a round pipe); the
//! relative errors of the fitted width and height are reported beside it.

use super::run::{CrossSections, Deformations, FittedShape};
use serde::{Deserialize, Serialize};
use tofpipe_core::ring::dataset::{DeformationTruth, Nominal, RingDataset};

/// Width of a bin of the error-against-distance table (m).
pub const DISTANCE_BIN_M: f64 = 0.02;

/// A dent or bulge counts as present in a frame when its true displacement
/// at the frame's laser plane is at least this (m): half the 2 mm the
/// depth must be measured within, so a patch the plane only grazes is not
/// required.
pub const PRESENT_MIN_M: f64 = 0.001;

/// One frame's score.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameScore {
    pub index: usize,
    pub odometry_m: f64,
    /// Points reconstructed.
    pub points: usize,
    /// Distance of each reconstructed point from the true section
    /// (polyline), summarised (m).
    pub max_error_m: f64,
    pub rms_error_m: f64,
    /// Fitted width and height against the truth (ducts).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub width_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub height_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub true_width_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub true_height_m: Option<f64>,
    /// Fitted radius and ovality against the truth (round pipes).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub radius_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub true_radius_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ovality: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub true_ovality: Option<f64>,
    /// The deepest dent measured and the true displacement of the deepest
    /// dent at this section (0 where none is present).
    pub dent_depth_m: f64,
    pub true_dent_depth_m: f64,
    /// The same for bulges.
    pub bulge_height_m: f64,
    pub true_bulge_height_m: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub failure: Option<String>,
}

/// Error against distance from the viewpoint, one bin.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DistanceBin {
    /// Bin centre (m).
    pub distance_m: f64,
    pub points: usize,
    pub mean_error_m: f64,
    pub max_error_m: f64,
}

/// The whole run's score.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RingScore {
    pub scene: String,
    pub frames: usize,
    /// Frames with a true section and a reconstruction.
    pub scored: usize,
    /// Frames where the reconstruction failed though the truth has a section.
    pub failed: usize,
    pub max_error_m: f64,
    pub rms_error_m: f64,
    /// `max_error_m` over the smaller nominal dimension.
    pub relative_error: f64,
    /// Means over the scored frames (ducts).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mean_width_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mean_height_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub true_width_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub true_height_m: Option<f64>,
    /// Largest |measured - true| over the frames (m).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_width_error_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_height_error_m: Option<f64>,
    /// Round pipes: largest ovality error (absolute, as a fraction).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_ovality_error: Option<f64>,
    /// Largest dent depth error over the frames where a dent is present.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_dent_error_m: Option<f64>,
    /// The deepest true dent and the deepest measured one over the run.
    pub deepest_true_dent_m: f64,
    pub deepest_measured_dent_m: f64,
    /// Frames with a dent or bulge measured where none is present (and
    /// none within the patch's extent).
    pub false_deformations: usize,
    pub by_distance: Vec<DistanceBin>,
    pub per_frame: Vec<FrameScore>,
}

/// Distance from `p` to the closed polyline `poly`.
pub fn distance_to_polyline(p: [f64; 2], poly: &[[f64; 2]]) -> f64 {
    let n = poly.len();
    if n == 0 {
        return f64::INFINITY;
    }
    if n == 1 {
        return ((p[0] - poly[0][0]).powi(2) + (p[1] - poly[0][1]).powi(2)).sqrt();
    }
    let mut best = f64::INFINITY;
    for i in 0..n {
        let a = poly[i];
        let b = poly[(i + 1) % n];
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len2 = dx * dx + dy * dy;
        let t = if len2 > 0.0 { (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
        let (qx, qy) = (a[0] + t * dx - p[0], a[1] + t * dy - p[1]);
        best = best.min(qx * qx + qy * qy);
    }
    best.sqrt()
}

/// The true displacement at the laser plane of the deepest patch of each
/// sign (dents, bulges), from the contract's raised-cosine-squared profile:
/// `depth cos^2(pi/2 ds / half_length)` at axial distance `ds` (the
/// azimuthal factor is 1 at the patch's own azimuth, where it is deepest).
fn true_patches(deformations: &[DeformationTruth]) -> (f64, f64, Option<f64>) {
    let along = |depth: f64, length: f64, ds: f64| {
        let half = 0.5 * length;
        if half <= 0.0 || ds.abs() >= half { 0.0 } else { depth * (std::f64::consts::FRAC_PI_2 * ds / half).cos().powi(2) }
    };
    let (mut dent, mut bulge, mut ovality) = (0.0_f64, 0.0_f64, None);
    for d in deformations {
        match d {
            DeformationTruth::Dent { depth_m, length_m, distance_m, .. } => dent = dent.max(along(*depth_m, *length_m, *distance_m)),
            DeformationTruth::Bulge { height_m, length_m, distance_m, .. } => bulge = bulge.max(along(*height_m, *length_m, *distance_m)),
            DeformationTruth::Ovality { ovality: o, .. } => ovality = Some(*o),
        }
    }
    (dent, bulge, ovality)
}

/// Whether a patch of the truth lies within its extent of the frame's plane
/// (a measured patch there is not false, however shallow the truth is).
fn near_patch(deformations: &[DeformationTruth]) -> bool {
    deformations.iter().any(|d| match d {
        DeformationTruth::Dent { length_m, distance_m, .. } | DeformationTruth::Bulge { length_m, distance_m, .. } => {
            distance_m.abs() < 0.5 * length_m
        }
        DeformationTruth::Ovality { .. } => false,
    })
}

/// Scores `sections` and `deformations` (one run) against `ds`.
pub fn score(ds: &RingDataset, sections: &CrossSections, deformations: &Deformations) -> RingScore {
    let b = ds.meta.baseline_m;
    let mut per_frame = Vec::new();
    let mut bins: Vec<(usize, f64, f64)> = Vec::new();
    let (mut sum2, mut count, mut max_err) = (0.0, 0usize, 0.0_f64);
    let mut failed = 0;
    let mut min_dim = f64::INFINITY;
    let (mut deepest_true, mut deepest_meas, mut false_def) = (0.0_f64, 0.0_f64, 0usize);
    for (rec, meta) in sections.frames.iter().zip(&ds.meta.frames) {
        let truth = &meta.truth;
        let measures = deformations.frames.iter().find(|d| d.index == rec.index).and_then(|d| d.measures.as_ref());
        let (true_dent, true_bulge, true_ovality) = true_patches(&truth.deformations);
        deepest_true = deepest_true.max(true_dent);
        let mut fs = FrameScore {
            index: rec.index,
            odometry_m: rec.odometry_m,
            points: rec.points.len(),
            max_error_m: f64::NAN,
            rms_error_m: f64::NAN,
            width_m: None,
            height_m: None,
            true_width_m: None,
            true_height_m: None,
            radius_m: None,
            true_radius_m: None,
            ovality: measures.and_then(|m| m.round).map(|r| r.ovality),
            true_ovality: true_ovality.or(match truth.nominal {
                Some(Nominal::Circle { .. }) => Some(0.0),
                _ => None,
            }),
            dent_depth_m: measures.map(|m| m.dents.iter().map(|p| p.depth_m).fold(0.0, f64::max)).unwrap_or(0.0),
            true_dent_depth_m: true_dent,
            bulge_height_m: measures.map(|m| m.bulges.iter().map(|p| p.depth_m).fold(0.0, f64::max)).unwrap_or(0.0),
            true_bulge_height_m: true_bulge,
            failure: rec.failure.clone(),
        };
        deepest_meas = deepest_meas.max(fs.dent_depth_m);
        match truth.nominal {
            Some(Nominal::Rect { width_m, height_m }) => {
                fs.true_width_m = Some(width_m);
                fs.true_height_m = Some(height_m);
                min_dim = min_dim.min(width_m.min(height_m));
            }
            Some(Nominal::Circle { radius_m }) => {
                fs.true_radius_m = Some(radius_m);
                min_dim = min_dim.min(2.0 * radius_m);
            }
            None => {}
        }
        match rec.fit {
            Some(FittedShape::Rect { width_m, height_m, .. }) => {
                fs.width_m = Some(width_m);
                fs.height_m = Some(height_m);
            }
            Some(FittedShape::Circle { radius_m, .. }) => fs.radius_m = Some(radius_m),
            None => {}
        }
        let present = true_dent >= PRESENT_MIN_M || true_bulge >= PRESENT_MIN_M;
        let measured = fs.dent_depth_m > 0.0 || fs.bulge_height_m > 0.0;
        if measured && !present && !near_patch(&truth.deformations) {
            false_def += 1;
        }
        if truth.is_empty() {
            per_frame.push(fs);
            continue;
        }
        if rec.points.is_empty() {
            failed += 1;
            per_frame.push(fs);
            continue;
        }
        let (mut s2, mut mx) = (0.0, 0.0_f64);
        for p in &rec.points {
            let e = distance_to_polyline(*p, &truth.cross_section);
            s2 += e * e;
            mx = mx.max(e);
            let dist = (p[0] * p[0] + p[1] * p[1] + b * b).sqrt();
            let k = (dist / DISTANCE_BIN_M).floor() as usize;
            if bins.len() <= k {
                bins.resize(k + 1, (0, 0.0, 0.0));
            }
            bins[k].0 += 1;
            bins[k].1 += e;
            bins[k].2 = bins[k].2.max(e);
        }
        sum2 += s2;
        count += rec.points.len();
        max_err = max_err.max(mx);
        fs.max_error_m = mx;
        fs.rms_error_m = (s2 / rec.points.len() as f64).sqrt();
        per_frame.push(fs);
    }
    let scored: Vec<&FrameScore> = per_frame.iter().filter(|f| f.max_error_m.is_finite()).collect();
    let mean = |get: &dyn Fn(&FrameScore) -> Option<f64>| {
        let v: Vec<f64> = scored.iter().filter_map(|f| get(f)).collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    };
    let max_abs = |get: &dyn Fn(&FrameScore) -> Option<f64>| {
        let v: Vec<f64> = scored.iter().filter_map(|f| get(f)).collect();
        (!v.is_empty()).then(|| v.iter().fold(0.0_f64, |a, x| a.max(x.abs())))
    };
    let dent_errors: Vec<f64> =
        scored.iter().filter(|f| f.true_dent_depth_m >= PRESENT_MIN_M).map(|f| (f.dent_depth_m - f.true_dent_depth_m).abs()).collect();
    RingScore {
        scene: ds.meta.scene.clone(),
        frames: sections.frames.len(),
        scored: scored.len(),
        failed,
        max_error_m: max_err,
        rms_error_m: if count > 0 { (sum2 / count as f64).sqrt() } else { f64::NAN },
        relative_error: if min_dim.is_finite() { max_err / min_dim } else { f64::NAN },
        mean_width_m: mean(&|f| f.width_m),
        mean_height_m: mean(&|f| f.height_m),
        true_width_m: mean(&|f| f.true_width_m),
        true_height_m: mean(&|f| f.true_height_m),
        max_width_error_m: max_abs(&|f| Some(f.width_m? - f.true_width_m?)),
        max_height_error_m: max_abs(&|f| Some(f.height_m? - f.true_height_m?)),
        max_ovality_error: max_abs(&|f| Some(f.ovality? - f.true_ovality?)),
        max_dent_error_m: dent_errors.iter().copied().reduce(f64::max),
        deepest_true_dent_m: deepest_true,
        deepest_measured_dent_m: deepest_meas,
        false_deformations: false_def,
        by_distance: bins
            .iter()
            .enumerate()
            .filter(|(_, b)| b.0 > 0)
            .map(|(k, b)| DistanceBin {
                distance_m: (k as f64 + 0.5) * DISTANCE_BIN_M,
                points: b.0,
                mean_error_m: b.1 / b.0 as f64,
                max_error_m: b.2,
            })
            .collect(),
        per_frame,
    }
}

/// `score.md`: the summary beside the laser-ring paper's Table 3.
pub fn markdown(s: &RingScore) -> String {
    let mm = |v: Option<f64>| v.map(|x| format!("{:.1}", x * 1e3)).unwrap_or_else(|| "-".into());
    let mut out = format!("# Profile score: {}\n\n", s.scene);
    out.push_str(&format!(
        "{} frames, {} scored, {} failed. Largest point error {:.1} mm, RMS {:.1} mm, relative {:.2} %.\n\n",
        s.frames,
        s.scored,
        s.failed,
        s.max_error_m * 1e3,
        s.rms_error_m * 1e3,
        s.relative_error * 100.0
    ));
    if s.true_width_m.is_some() {
        out.push_str("| | simulated, measured | truth | the laser-ring paper, measured | its truth |\n|---|---|---|---|---|\n");
        out.push_str(&format!("| width (mm) | {} | {} | 486.6 | 500.0 |\n", mm(s.mean_width_m), mm(s.true_width_m)));
        out.push_str(&format!("| height (mm) | {} | {} | 591.6 | 600.0 |\n", mm(s.mean_height_m), mm(s.true_height_m)));
        out.push_str(&format!("| maximum error (mm) | {:.1} | | 11 | |\n", s.max_error_m * 1e3));
        out.push_str(&format!("| relative error (%) | {:.2} | | 2.2 | |\n\n", s.relative_error * 100.0));
    }
    if let Some(e) = s.max_ovality_error {
        out.push_str(&format!("Largest ovality error: {:.2} % (absolute).\n\n", e * 100.0));
    }
    if s.deepest_true_dent_m > 0.0 || s.deepest_measured_dent_m > 0.0 {
        out.push_str(&format!(
            "Deepest dent: true {:.1} mm, measured {:.1} mm; largest dent depth error {} mm.\n\n",
            s.deepest_true_dent_m * 1e3,
            s.deepest_measured_dent_m * 1e3,
            mm(s.max_dent_error_m)
        ));
    }
    out.push_str(&format!("Frames with a dent or bulge measured where there is none: {}.\n\n", s.false_deformations));
    out.push_str("Error against distance from the viewpoint (the paper's Fig. 14):\n\n| distance (m) | points | mean error (mm) | max error (mm) |\n|---|---|---|---|\n");
    for b in &s.by_distance {
        out.push_str(&format!("| {:.2} | {} | {:.2} | {:.2} |\n", b.distance_m, b.points, b.mean_error_m * 1e3, b.max_error_m * 1e3));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distance_to_a_square_is_analytic() {
        let sq = [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]];
        // Inside, nearest the right side; outside, nearest a corner.
        assert!((distance_to_polyline([0.5, 0.2], &sq) - 0.5).abs() < 1e-12);
        assert!((distance_to_polyline([2.0, 2.0], &sq) - 2f64.sqrt()).abs() < 1e-12);
        // The closing segment (last point to first) counts.
        assert!((distance_to_polyline([-1.2, 0.0], &sq) - 0.2).abs() < 1e-12);
    }

    #[test]
    fn a_patch_displaces_the_plane_by_the_raised_cosine_squared() {
        let dent = |ds: f64| DeformationTruth::Dent {
            pipe: "p".into(),
            at_m: 1.0,
            azimuth_deg: 90.0,
            depth_m: 0.01,
            width_deg: 40.0,
            length_m: 0.4,
            distance_m: ds,
        };
        assert!((true_patches(&[dent(0.0)]).0 - 0.01).abs() < 1e-15);
        // Half-way to the edge: cos^2(pi/4) = 1/2.
        assert!((true_patches(&[dent(0.1)]).0 - 0.005).abs() < 1e-15);
        assert_eq!(true_patches(&[dent(0.2)]).0, 0.0);
    }
}
