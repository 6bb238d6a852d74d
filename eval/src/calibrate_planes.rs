//! `tofpipe calibrate --stage 1 --planes ...`: a lens (and a range offset)
//! from flat surfaces of one frame, for a camera with no checkerboard
//! recording and no recorded lens ([`tofpipe_core::plane_lens`]).
//!
//! The regions are rectangles of pixels known to show one plane each (a
//! wall, a table); pairs of them may be declared perpendicular. The lens
//! is written as a stage-1 file (`tofpipe-intrinsics`), the offset, with
//! `--range-out`, as a stage-2 file whose map is the same at every pixel
//! (`c = d + offset`); `tofpipe fit --calibration LENS,RANGE` takes both.

use crate::error::{EvalError, Result};
use std::path::{Path, PathBuf};
use tofpipe_core::calibration::{self, RangeCalibration};
use tofpipe_core::intrinsics::{self, IntrinsicsCalibration};
use tofpipe_core::plane_lens::{PlaneLensFit, PlaneLensOptions, fit_lens_to_planes};

/// What the plane self-calibration is given.
#[derive(Debug, Clone)]
pub struct PlanesArgs {
    /// A dataset, MESA folder or measured sidecar ([`crate::fit_cmd::input::read`]).
    pub data: PathBuf,
    pub frame: usize,
    pub data_dir: Option<PathBuf>,
    /// Camera profile of the start lens where the recording has none.
    pub camera: Option<String>,
    /// `C0,R0,C1,R1;...`: columns `C0..C1` and rows `R0..R1` (ends
    /// excluded) of each planar region.
    pub planes: String,
    /// `A-B,...`: pairs of region indices (0-based) that are perpendicular.
    pub perpendicular: Option<String>,
    pub fit_k2: bool,
    /// The lens file to write.
    pub out: PathBuf,
    /// The range-offset file to write; without it no offset is fitted.
    pub range_out: Option<PathBuf>,
}

/// Parses `--planes` into pixel lists of a `width x height` image.
pub fn parse_regions(s: &str, width: usize, height: usize) -> Result<Vec<Vec<usize>>> {
    let mut out = Vec::new();
    for (k, part) in s.split(';').map(str::trim).filter(|p| !p.is_empty()).enumerate() {
        let bad = |why: String| EvalError::input(format!("--planes region {k} ({part})"), why);
        let v: Vec<usize> = part
            .split(',')
            .map(|x| x.trim().parse::<usize>())
            .collect::<std::result::Result<_, _>>()
            .map_err(|_| bad("expected C0,R0,C1,R1: four whole pixel numbers".into()))?;
        let [c0, r0, c1, r1] = v[..] else { return Err(bad("expected C0,R0,C1,R1: four whole pixel numbers".into())) };
        if !(c0 < c1 && r0 < r1 && c1 <= width && r1 <= height) {
            return Err(bad(format!(
                "needs C0 < C1 <= {width} and R0 < R1 <= {height} (columns C0..C1, rows R0..R1, ends excluded, of the {width} x {height} image)"
            )));
        }
        out.push((r0..r1).flat_map(|r| (c0..c1).map(move |c| r * width + c)).collect());
    }
    if out.len() < 2 {
        return Err(EvalError::input(format!("--planes {s}"), "give at least two regions, separated by ';'"));
    }
    Ok(out)
}

/// Parses `--perpendicular A-B,...` against `n` regions.
pub fn parse_pairs(s: &str, n: usize) -> Result<Vec<(usize, usize)>> {
    s.split(',')
        .map(str::trim)
        .filter(|p| !p.is_empty())
        .map(|p| {
            let ab: Vec<Option<usize>> = p.split('-').map(|x| x.trim().parse().ok()).collect();
            match ab[..] {
                [Some(a), Some(b)] if a < n && b < n && a != b => Ok((a, b)),
                _ => Err(EvalError::input(
                    format!("--perpendicular {p}"),
                    format!("expected A-B, two different region numbers of the {n} regions of --planes (0..{})", n - 1),
                )),
            }
        })
        .collect()
}

/// The modulation ambiguity range of the recording (m).
fn ambiguity_of(data: &Path, data_dir: Option<&Path>) -> Result<f64> {
    const C: f64 = 299_792_458.0;
    let hz = if data.is_file() {
        let rec = match data_dir {
            Some(d) => tofpipe_core::measured::MeasuredRecording::open_with_data(data, d),
            None => tofpipe_core::measured::MeasuredRecording::open(data),
        }
        .map_err(tofpipe_core::CoreError::from)?;
        rec.sidecar().modulation_hz
    } else {
        tofpipe_core::dataset::Dataset::open(data)?.meta.camera.modulation_hz
    };
    Ok(C / (2.0 * hz))
}

/// Fits and writes; returns a summary.
pub fn run(a: &PlanesArgs) -> Result<String> {
    crate::calibrate::check_replaceable(&a.out, intrinsics::FORMAT)?;
    if let Some(r) = &a.range_out {
        crate::calibrate::check_replaceable(r, calibration::FORMAT)?;
    }
    let profile_camera = match &a.camera {
        Some(name) => Some(tofpipe_sim::profile::CameraProfile::load(name, &[])?.camera()),
        None => None,
    };
    let frame = crate::fit_cmd::input::read(&a.data, a.frame, a.data_dir.as_deref(), profile_camera.as_ref())?;
    let (w, h) = (frame.camera.width, frame.camera.height);
    let regions = parse_regions(&a.planes, w, h)?;
    let perpendicular = match &a.perpendicular {
        Some(p) => parse_pairs(p, regions.len())?,
        None => Vec::new(),
    };
    let opts = PlaneLensOptions {
        fit_k2: a.fit_k2,
        fit_offset: a.range_out.is_some(),
        perpendicular: perpendicular.clone(),
        ..PlaneLensOptions::default()
    };
    let fit = fit_lens_to_planes(&frame.camera, &frame.range, &regions, &opts).map_err(|e| {
        let hint = match (&e, a.fit_k2) {
            (tofpipe_core::plane_lens::PlaneLensError::NoSolution, false) => {
                " (k1 alone folds a wide lens inside the image corners: try --fit-k2)"
            }
            _ => "",
        };
        EvalError::input(format!("--planes on {}", frame.source), format!("{e}{hint}"))
    })?;
    let source = format!(
        "flatness of {} planes ({}) of {}{}; plane RMS {} mm",
        regions.len(),
        a.planes,
        frame.source,
        a.perpendicular.as_deref().map(|p| format!(", perpendicular {p}")).unwrap_or_default(),
        fit.regions.iter().map(|r| format!("{:.2}", 1e3 * r.rms_m)).collect::<Vec<_>>().join(", ")
    );
    IntrinsicsCalibration::new(&fit.camera, &source, regions.len(), 0.0).save(&a.out)?;
    if let Some(r) = &a.range_out {
        RangeCalibration {
            format: calibration::FORMAT.into(),
            version: calibration::VERSION,
            source: format!("range offset {:+.4} m at every pixel, from the {source}", fit.range_offset_m),
            width: w,
            height: h,
            ambiguity_m: ambiguity_of(&a.data, a.data_dir.as_deref())?,
            poses: 1,
            range_min_m: 0.0,
            range_max_m: 0.0,
            rms_before_m: 0.0,
            rms_after_m: 0.0,
            gain: vec![1.0; w * h],
            offset_m: vec![fit.range_offset_m as f32; w * h],
        }
        .save(r)?;
    }
    Ok(summary(&fit, &frame.camera, &perpendicular, a))
}

fn summary(fit: &PlaneLensFit, start: &tofpipe_core::camera::CameraModel, pairs: &[(usize, usize)], a: &PlanesArgs) -> String {
    let c = &fit.camera;
    let mut s = format!(
        "stage 1 lens from {} planes ({} evaluations{}):\n  fx {:.2} fy {:.2} (start {:.2}, {:+.1} %) cx {:.2} cy {:.2} k1 {:.4} k2 {:.4}\n",
        fit.regions.len(),
        fit.evaluations,
        if fit.converged { "" } else { ", not converged" },
        c.fx,
        c.fy,
        start.fx,
        100.0 * (c.fx / start.fx - 1.0),
        c.cx,
        c.cy,
        c.distortion.k1,
        c.distortion.k2
    );
    if a.range_out.is_some() {
        s += &format!("  range offset {:+.1} mm (added to every range)\n", 1e3 * fit.range_offset_m);
    }
    for (i, (r, before)) in fit.regions.iter().zip(&fit.start_rms_m).enumerate() {
        s += &format!(
            "  plane {i}: rms {:.2} mm (start lens {:.2} mm), {} of {} points, {:.3} m from the camera\n",
            1e3 * r.rms_m,
            1e3 * before,
            r.inliers,
            r.points,
            r.plane.d
        );
    }
    for ((p, after), before) in pairs.iter().zip(&fit.pair_angles_deg).zip(&fit.start_pair_angles_deg) {
        s += &format!("  planes {}-{}: {:.2} degrees apart (start lens {:.2})\n", p.0, p.1, after, before);
    }
    s += &format!("wrote {}", a.out.display());
    if let Some(r) = &a.range_out {
        s += &format!(" and {}", r.display());
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn regions_are_rectangles_with_their_ends_excluded() {
        let r = parse_regions("1,2,4,4; 0,0,2,1", 10, 5).unwrap();
        assert_eq!(r[0], vec![21, 22, 23, 31, 32, 33]);
        assert_eq!(r[1], vec![0, 1]);
    }

    #[test]
    fn bad_regions_and_pairs_name_the_value_and_what_is_valid() {
        let e = parse_regions("1,2,4;0,0,2,1", 10, 5).unwrap_err().to_string();
        assert!(e.contains("region 0 (1,2,4)") && e.contains("C0,R0,C1,R1"), "{e}");
        let e = parse_regions("0,0,11,2;0,0,2,1", 10, 5).unwrap_err().to_string();
        assert!(e.contains("C1 <= 10"), "{e}");
        let e = parse_regions("0,0,2,2", 10, 5).unwrap_err().to_string();
        assert!(e.contains("at least two regions"), "{e}");
        assert_eq!(parse_pairs("0-1, 2-0", 3).unwrap(), vec![(0, 1), (2, 0)]);
        let e = parse_pairs("0-3", 3).unwrap_err().to_string();
        assert!(e.contains("--perpendicular 0-3") && e.contains("(0..2)"), "{e}");
        assert!(parse_pairs("1-1", 3).is_err());
    }
}
