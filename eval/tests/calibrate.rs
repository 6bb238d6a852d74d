//! `tofpipe calibrate --stage 1|2` (`tofpipe_eval::calibrate`). Stage 2:
//! on the calibration wall rendered with a camera whose only range errors
//! are a per-pixel fixed pattern, the fitted map must be that pattern's
//! inverse. Stage 1: on `checkerboard.toml` rendered through the sr3000
//! model, the fitted lens must be the profile's. Bad input is refused with
//! a clear error.

use std::path::Path;
use tofpipe_core::calibration::RangeCalibration;
use tofpipe_core::dataset::Dataset;
use tofpipe_core::frame::channels;
use tofpipe_sim::output::{RenderOptions, render_dataset};

fn render(out: &Path, sets: &[&str]) {
    render_scene("calibration_wall", "ideal", out, sets);
}

fn render_scene(name: &str, camera: &str, out: &Path, sets: &[&str]) {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../scenes/{name}.toml"));
    let opts = RenderOptions {
        scene,
        out: out.to_path_buf(),
        camera: camera.into(),
        sets: sets.iter().map(|s| s.to_string()).collect(),
        frames: None,
        seed: Some(5),
        previews: false,
        cancel: None,
    };
    render_dataset(&opts, &|_, _| {}).unwrap();
}

/// The ideal camera with a fixed pattern of 1 cm smooth, 2 cm radial and
/// 3 mm per-pixel offsets and 2 % gains, and nothing else: the calibration
/// must leave under 1 mm of the pattern's range error on the wall (the
/// fixed pattern is affine in the range, so the fit is exact but for the
/// f32 ranges, and the pattern's offset wraps only beyond 7.5 m).
#[test]
fn stage_2_inverts_a_fixed_pattern() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("wall");
    render(
        &data,
        &[
            "sensor.fpn.enabled=true",
            "sensor.fpn.offset_smooth_m=0.01",
            "sensor.fpn.offset_radial_m=0.02",
            "sensor.fpn.offset_pixel_m=0.003",
            "sensor.fpn.gain_smooth=0.02",
            "sensor.fpn.gain_pixel=0.01",
        ],
    );
    let out = tmp.path().join("cal.toml");
    let summary = tofpipe_eval::calibrate::run(2, &data, &out, None, None).unwrap();
    eprintln!("{summary}");
    let cal = RangeCalibration::load(&out).unwrap();
    assert_eq!(cal.poses, 16);
    assert!(cal.rms_before_m > 0.01, "the pattern is there: {}", cal.rms_before_m);
    assert!(cal.rms_after_m < 0.001, "{}", cal.rms_after_m);
    // Applied to a frame, the range is the truth.
    let ds = Dataset::open(&data).unwrap();
    let f = ds.frame(3).unwrap();
    let mut r = f.channel(channels::RANGE).unwrap().to_vec();
    cal.apply(&mut r).unwrap();
    let truth = f.channel(channels::GT_RANGE).unwrap();
    let worst = r.iter().zip(truth).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
    assert!(worst < 0.002, "worst {worst} m");
}

#[test]
fn bad_input_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("wall");
    render(&data, &[]);
    // Stage 1 on a dataset without a checkerboard, and a malformed board.
    let e = tofpipe_eval::calibrate::run(1, &data, &tmp.path().join("c.toml"), None, None).unwrap_err().to_string();
    assert!(e.contains("no checkerboard object") && e.contains("--board"), "{e}");
    let e = tofpipe_eval::calibrate::run(1, &data, &tmp.path().join("c.toml"), Some("6by5"), Some(0.04)).unwrap_err().to_string();
    assert!(e.contains("NXxNY"), "{e}");
    // A board that is not in the frames: every frame is reported.
    let e = tofpipe_eval::calibrate::run(1, &data, &tmp.path().join("c.toml"), Some("6x5"), Some(0.04)).unwrap_err().to_string();
    assert!(e.contains("was found in 0 of 16 frames") && e.contains("frame 15"), "{e}");
    // Stage 3 needs no file.
    let e = tofpipe_eval::calibrate::run(3, &data, &tmp.path().join("c.toml"), None, None).unwrap_err().to_string();
    assert!(e.contains("--known-plane"), "{e}");
    // A file that is not a calibration is not overwritten.
    let precious = tmp.path().join("notes.toml");
    std::fs::write(&precious, "title = \"mine\"\n").unwrap();
    let e = tofpipe_eval::calibrate::run(2, &data, &precious, None, None).unwrap_err().to_string();
    assert!(e.contains("not a calibration of this stage") && e.contains("notes.toml"), "{e}");
    assert_eq!(std::fs::read_to_string(&precious).unwrap(), "title = \"mine\"\n");
    // A folder that is not a dataset.
    let e = tofpipe_eval::calibrate::run(2, tmp.path(), &tmp.path().join("c.toml"), None, None).unwrap_err().to_string();
    assert!(e.contains("dataset.json"), "{e}");
}

/// Stage 1 on the checkerboard rendered through the whole sr3000 model
/// (noise, PSF, vignetting, multipath), every pixel supersampled 4 x 4
/// (adaptive supersampling follows geometric edges, not the squares'):
/// the fitted fx, fy, cx, cy are the profile's within 0.5 % (the issue's
/// bound; the fit's standard error is about 0.3 % with 30 views of this
/// small board), and the fitted distortion moves no pixel of the frame by
/// more than 0.15 px from the profile's (none): the corners' own error is
/// about 0.05 px, extrapolated to the frame's corners, which no view of the
/// board reaches.
#[test]
fn stage_1_recovers_the_sr3000_lens() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("board");
    render_scene("checkerboard", "sr3000", &data, &["sensor.subpixel.n=4", "sensor.subpixel.adaptive=false"]);
    let out = tmp.path().join("lens.toml");
    let summary = tofpipe_eval::calibrate::run(1, &data, &out, None, None).unwrap();
    println!("{summary}");
    let fitted = tofpipe_core::intrinsics::IntrinsicsCalibration::load(&out).unwrap();
    assert_eq!(fitted.views, 30, "the board is found in every frame");
    let truth = Dataset::open(&data).unwrap().camera();
    let cam = fitted.camera();
    for (name, f, t) in [("fx", cam.fx, truth.fx), ("fy", cam.fy, truth.fy), ("cx", cam.cx, truth.cx), ("cy", cam.cy, truth.cy)] {
        assert!(((f - t) / t).abs() < 0.005, "{name}: {f} vs {t}");
    }
    let mut worst: f64 = 0.0;
    for row in (0..truth.height).step_by(4) {
        for col in (0..truth.width).step_by(4) {
            let p = truth.ray(col as f64, row as f64);
            let (u, v) = cam.project(p).unwrap();
            worst = worst.max((u - col as f64).hypot(v - row as f64) - 0.0);
        }
    }
    // The pinhole part differs by the fitted focal lengths too; take it out.
    let pinhole = tofpipe_core::camera::CameraModel { distortion: Default::default(), ..cam.clone() };
    let mut lens: f64 = 0.0;
    for row in (0..truth.height).step_by(4) {
        for col in (0..truth.width).step_by(4) {
            let p = pinhole.ray(col as f64, row as f64);
            let (u, v) = cam.project(p).unwrap();
            lens = lens.max((u - col as f64).hypot(v - row as f64));
        }
    }
    println!("largest displacement of the fitted lens over the frame: {lens:.3} px (with its pinhole: {worst:.3} px)");
    assert!(lens < 0.15, "{lens} px");
    assert!(fitted.rms_px < 0.1, "{}", fitted.rms_px);
}
