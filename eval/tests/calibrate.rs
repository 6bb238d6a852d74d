//! `tofpipe calibrate --stage 2` (`tofpipe_eval::calibrate`): on the
//! calibration wall rendered with a camera whose only range errors are a
//! per-pixel fixed pattern, the fitted map must be that pattern's inverse;
//! bad input is refused with a clear error.

use std::path::Path;
use tofpipe_core::calibration::RangeCalibration;
use tofpipe_core::dataset::Dataset;
use tofpipe_core::frame::channels;
use tofpipe_sim::output::{RenderOptions, render_dataset};

fn render(out: &Path, sets: &[&str]) {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/calibration_wall.toml");
    let opts = RenderOptions {
        scene,
        out: out.to_path_buf(),
        camera: "ideal".into(),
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
    let summary = tofpipe_eval::calibrate::run(2, &data, &out).unwrap();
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
    // Stage 1 is not implemented, and says so.
    let e = tofpipe_eval::calibrate::run(1, &data, &tmp.path().join("c.toml")).unwrap_err().to_string();
    assert!(e.contains("only stage 2"), "{e}");
    // A file that is not a calibration is not overwritten.
    let precious = tmp.path().join("notes.toml");
    std::fs::write(&precious, "title = \"mine\"\n").unwrap();
    let e = tofpipe_eval::calibrate::run(2, &data, &precious).unwrap_err().to_string();
    assert!(e.contains("not a range calibration") && e.contains("notes.toml"), "{e}");
    assert_eq!(std::fs::read_to_string(&precious).unwrap(), "title = \"mine\"\n");
    // A folder that is not a dataset.
    let e = tofpipe_eval::calibrate::run(2, tmp.path(), &tmp.path().join("c.toml")).unwrap_err().to_string();
    assert!(e.contains("dataset.json"), "{e}");
}
