//! `tofpipe calibrate --stage 1|2 --data DATASET --out CAL.toml`: the
//! grasping paper's calibration (section II.B) from a dataset of a known
//! target rendered (or recorded) with the camera to calibrate.
//!
//! * Stage 1 (`tofpipe_core::checkerboard`, `tofpipe_core::zhang`): the
//!   inner corners of a checkerboard found in each frame's amplitude image,
//!   then Zhang's method: intrinsics and lens distortion, written as a
//!   `tofpipe-intrinsics` file (`tofpipe_core::intrinsics`). The board's
//!   corner count and square size come from the dataset's truth (a plane
//!   object with a checkerboard, `scenes/checkerboard.toml`) or from
//!   `--board NXxNY --square-m S`.
//! * Stage 2 (`tofpipe_core::calibration`): the per-pixel range map
//!   `c = m d + o` from a wall at known distances (`scenes/wall_sweep.toml`,
//!   `scenes/calibration_wall.toml`); the true range is the dataset's
//!   `gt.range`, as a calibration wall's distance is known in the
//!   laboratory.
//!
//! Stage 3, the on-line correction of each frame to a known table board,
//! needs no file: `tofpipe fit --known-plane` does it frame by frame
//! (`tofpipe_core::known_plane`). `tofpipe navigate --calibration` and
//! `tofpipe fit --calibration` take either file.
//!
//! The file is written atomically; an existing `--out` is replaced only if
//! it is a calibration of the same stage, so a mistyped path cannot
//! overwrite anything else.

use crate::error::{EvalError, Result};
use std::path::Path;
use tofpipe_core::CoreError;
use tofpipe_core::calibration::{FORMAT, RangeCalibration};
use tofpipe_core::checkerboard;
use tofpipe_core::dataset::Dataset;
use tofpipe_core::frame::channels;
use tofpipe_core::intrinsics::{self, IntrinsicsCalibration};
use tofpipe_core::zhang::{self, BoardGeometry, CalibrationOptions};

/// Fits the calibration of `stage` and writes it; returns a summary.
pub fn run(stage: u8, data: &Path, out: &Path, board: Option<&str>, square_m: Option<f64>) -> Result<String> {
    match stage {
        1 => stage1(data, out, board, square_m),
        2 if board.is_some() || square_m.is_some() => Err(EvalError::input("--board/--square-m", "belong to --stage 1 (the checkerboard)")),
        2 => stage2(data, out),
        _ => Err(EvalError::input(
            format!("--stage {stage}"),
            "stage 3 (the on-line correction to a known plane) needs no file: give `tofpipe fit --known-plane`; valid stages here are 1 and 2",
        )),
    }
}

/// The board: from `--board NXxNY` and `--square-m`, else from the first
/// checkerboard object of the dataset's truth.
fn board_of(ds: &Dataset, board: Option<&str>, square_m: Option<f64>) -> Result<BoardGeometry> {
    match (board, square_m) {
        (Some(b), Some(s)) => {
            let parts: Vec<&str> = b.split(['x', 'X']).collect();
            let (Some(nx), Some(ny)) =
                (parts.first().and_then(|v| v.trim().parse().ok()), parts.get(1).and_then(|v| v.trim().parse().ok()))
            else {
                return Err(EvalError::input(format!("--board {b}"), "expected NXxNY inner corners, e.g. 6x5"));
            };
            if parts.len() != 2 || !(s > 0.0 && s.is_finite()) {
                return Err(EvalError::input(
                    format!("--board {b} --square-m {s}"),
                    "expected NXxNY inner corners and a positive square size in metres",
                ));
            }
            Ok(BoardGeometry { inner: (nx, ny), square_m: s })
        }
        (None, None) => {
            let o = ds.meta.frames.iter().flat_map(|f| f.truth.objects.iter()).find(|o| o.checkerboard_square_m.is_some()).ok_or_else(
                || {
                    EvalError::input(
                        format!("--data {}", ds.dir.display()),
                        "its truth holds no checkerboard object: give --board NXxNY (inner corners) and --square-m",
                    )
                },
            )?;
            let (Some(s), Some(size)) = (o.checkerboard_square_m, o.size_m.as_ref()) else {
                return Err(EvalError::input(format!("object {:?}", o.id), "a checkerboard without a size"));
            };
            let count = |len: f64| (len / s).round() as usize;
            let (nx, ny) = (count(size[0]).saturating_sub(1), count(size[1]).saturating_sub(1));
            Ok(BoardGeometry { inner: (nx, ny), square_m: s })
        }
        _ => Err(EvalError::input("--board/--square-m", "give both, or neither (the board then comes from the dataset's truth)")),
    }
}

/// Stage 1: checkerboard corners in every frame, then Zhang's method.
fn stage1(data: &Path, out: &Path, board: Option<&str>, square_m: Option<f64>) -> Result<String> {
    let ds = Dataset::open(data)?;
    let board = board_of(&ds, board, square_m)?;
    let cam = ds.camera();
    let mut views = Vec::new();
    let mut skipped = Vec::new();
    for i in 0..ds.len() {
        let frame = ds.frame(i)?;
        let path = ds.frame_path(i).unwrap_or_else(|| data.to_path_buf());
        tofpipe_core::recording::require_channels(&frame, &path, &[channels::AMPLITUDE])?;
        match checkerboard::find_corners(frame.channel(channels::AMPLITUDE)?, cam.width, cam.height, board.inner) {
            Ok(c) => views.push(c),
            Err(e) => skipped.push(format!("frame {i}: {e}")),
        }
    }
    if views.len() < zhang::MIN_VIEWS {
        return Err(EvalError::input(
            format!("--data {}", data.display()),
            format!(
                "the board ({} x {} inner corners) was found in {} of {} frames; stage 1 needs {}:\n  {}",
                board.inner.0,
                board.inner.1,
                views.len(),
                ds.len(),
                zhang::MIN_VIEWS,
                skipped.join("\n  ")
            ),
        ));
    }
    let cal = zhang::calibrate(&views, &board, cam.width, cam.height, &CalibrationOptions::default())
        .map_err(|e| EvalError::input(format!("--data {}", data.display()), e.to_string()))?;
    let source =
        format!("{} ({} of {} frames of {}, camera {})", data.display(), views.len(), ds.len(), ds.meta.scene, ds.meta.camera.profile);
    let file = IntrinsicsCalibration::new(&cal.camera, &source, views.len(), cal.rms_px);
    check_replaceable(out, intrinsics::FORMAT)?;
    file.save(out)?;
    let c = &cal.camera;
    let rel = |fit: f64, truth: f64| 100.0 * (fit - truth) / truth;
    let skipped_text = if skipped.is_empty() { String::new() } else { format!("\n  skipped (board not found): {}", skipped.join("; ")) };
    Ok(format!(
        "stage 1 intrinsics from {} views ({} skipped), rms reprojection {:.3} px{skipped_text}\n  fx {:.2} fy {:.2} cx {:.2} cy {:.2} k1 {:.4} k2 {:.4}\n  the dataset's camera: fx {:.2} ({:+.2} %) fy {:.2} ({:+.2} %) cx {:.2} ({:+.2} %) cy {:.2} ({:+.2} %)\nwrote {}",
        views.len(),
        skipped.len(),
        cal.rms_px,
        c.fx,
        c.fy,
        c.cx,
        c.cy,
        c.distortion.k1,
        c.distortion.k2,
        cam.fx,
        rel(c.fx, cam.fx),
        cam.fy,
        rel(c.fy, cam.fy),
        cam.cx,
        rel(c.cx, cam.cx),
        cam.cy,
        rel(c.cy, cam.cy),
        out.display()
    ))
}

/// Stage 2: the per-pixel range map.
fn stage2(data: &Path, out: &Path) -> Result<String> {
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
    check_replaceable(out, FORMAT)?;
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

/// Whether `out` may be replaced: absent, or a calibration of `format`.
pub(crate) fn check_replaceable(out: &Path, format: &str) -> Result<()> {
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
                    .is_some_and(|v| v.trim().trim_matches('"') == format)
            });
            if is_cal { Ok(()) } else { Err(refuse(&format!("exists and is not a calibration of this stage (format = \"{format}\")"))) }
        }
    }
}
