//! `tofpipe calibrate --stage 2 --data DATASET --out CAL.toml`: the
//! grasping paper's stage-2 range calibration (`tofpipe_core::calibration`)
//! from a dataset of a known target, such as `scenes/calibration_wall.toml`
//! rendered with the camera to calibrate. The target's true range is the
//! dataset's `gt.range` channel: its geometry is known, as a calibration
//! wall's distance is in the laboratory. `tofpipe navigate --calibration
//! CAL.toml` then corrects every frame's range before navigating.
//!
//! The file is written atomically; an existing `--out` is replaced only if
//! it is a range calibration, so a mistyped path cannot overwrite anything
//! else. Stage 1 (intrinsics from checkerboard corners) and stage 3 (the
//! on-line correction to a known plane) are not implemented: `--stage`
//! accepts 2 only.

use crate::error::{EvalError, Result};
use std::path::Path;
use tofpipe_core::CoreError;
use tofpipe_core::calibration::{FORMAT, RangeCalibration};
use tofpipe_core::dataset::Dataset;
use tofpipe_core::frame::channels;

/// Fits the calibration and writes it; returns a summary.
pub fn run(stage: u8, data: &Path, out: &Path) -> Result<String> {
    if stage != 2 {
        return Err(EvalError::Core(CoreError::Invalid {
            path: data.to_path_buf(),
            message: format!(
                "--stage {stage}: only stage 2 (the per-pixel range map c = m d + o from a wall at known distances) is implemented"
            ),
        }));
    }
    let ds = Dataset::open(data)?;
    let cam = ds.camera();
    let mut views = Vec::with_capacity(ds.len());
    for i in 0..ds.len() {
        let frame = ds.frame(i)?;
        let path = ds.frame_path(i).unwrap_or_else(|| data.to_path_buf());
        tofpipe_core::recording::require_channels(&frame, &path, &[channels::RANGE, channels::GT_RANGE])?;
        views.push((frame.channel(channels::RANGE)?.to_vec(), frame.channel(channels::GT_RANGE)?.to_vec()));
    }
    let ambiguity = ds.meta.camera.ambiguity_range_m;
    let source = format!("{} ({} frames of {}, camera {})", data.display(), ds.len(), ds.meta.scene, ds.meta.camera.profile);
    let cal = RangeCalibration::fit(views.iter().map(|(m, t)| (m.as_slice(), t.as_slice())), cam.width, cam.height, ambiguity, &source)?;
    check_replaceable(out)?;
    cal.save(out)?;
    Ok(format!(
        "stage 2 range calibration from {} poses at {:.2}-{:.2} m: rms of measured - true {:.1} mm before, {:.1} mm after\nwrote {}",
        cal.poses,
        cal.range_min_m,
        cal.range_max_m,
        1e3 * cal.rms_before_m,
        1e3 * cal.rms_after_m,
        out.display()
    ))
}

/// Whether `out` may be replaced: absent, or a range calibration.
fn check_replaceable(out: &Path) -> Result<()> {
    let refuse = |why: &str| {
        EvalError::Core(CoreError::Invalid {
            path: out.to_path_buf(),
            message: format!("{why}; not replaced (remove it or choose another --out)"),
        })
    };
    match std::fs::symlink_metadata(out) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(EvalError::Core(CoreError::Io { path: out.to_path_buf(), source: e })),
        Ok(m) if !m.is_file() => Err(refuse("exists and is not a regular file")),
        Ok(_) => {
            let text = std::fs::read_to_string(out).map_err(|_| refuse("exists and is not a text file"))?;
            let is_cal = text.lines().any(|l| {
                l.trim()
                    .strip_prefix("format")
                    .and_then(|r| r.trim().strip_prefix('='))
                    .is_some_and(|v| v.trim().trim_matches('"') == FORMAT)
            });
            if is_cal { Ok(()) } else { Err(refuse(&format!("exists and is not a range calibration (format = \"{FORMAT}\")"))) }
        }
    }
}
