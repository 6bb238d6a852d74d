//! Real SR4000 frames of a room (no pipe in view), read from
//! `../shared/measured/sr4000-room/` beside the workspace (never copied
//! into the repository): the MESA reader, fit failures on a scene that is
//! not a pipe, the jump-edge filter on real flying pixels, and the
//! recording abstraction on a MESA folder. Without the folder each test
//! skips (`tofpipe_core::testdata`), or fails with
//! `TOFPIPE_REQUIRE_MEASURED=1`.

use std::path::PathBuf;
use std::process::Command;
use tofpipe_core::config::NavConfig;
use tofpipe_core::filters::{JumpEdgeFilter, valid_range};
use tofpipe_core::frame::Frame;
use tofpipe_core::mesa::{estimate_camera, read_mesa};
use tofpipe_core::nav::Navigator;
use tofpipe_core::recording::{FrameSource, MESA_FRAME_INTERVAL_S, Recording, RecordingKind};
use tofpipe_core::testdata::{MEASURED_DIR_ENV, REQUIRE_MEASURED_ENV, measured_dir, measured_dir_in, skip_message};

/// The room folder, or `None` (skipped) where it is absent.
fn room() -> Option<PathBuf> {
    measured_dir("sr4000-room").unwrap_or_else(|e| panic!("{e}"))
}

/// The eight frames (Y1 and Y2); empty where the data is absent.
fn frames() -> Vec<(PathBuf, Frame)> {
    let Some(root) = room() else { return Vec::new() };
    let mut out = Vec::new();
    for dir in ["Y1", "Y2"] {
        for k in 1..=4 {
            let p = root.join(dir).join(format!("frm_{k:04}.dat"));
            let f = read_mesa(&p).unwrap_or_else(|e| panic!("{e}"));
            out.push((p, f));
        }
    }
    out
}

#[test]
fn mesa_frames_read_as_176_by_144_with_a_consistent_point_cloud() {
    for (p, f) in frames() {
        assert_eq!((f.width, f.height), (176, 144), "{}", p.display());
        let amp = f.channel("amplitude").unwrap();
        let max = amp.iter().cloned().fold(0.0f32, f32::max);
        // measured/README.md: amplitude in raw counts, 0 to about 3300.
        assert!(max > 1000.0 && max < 70000.0, "{max}");
        assert!(f.get("confidence").is_some());
        // tofpipe's frame: x right (grows with the column), y down.
        let x = f.channel("x").unwrap();
        let y = f.channel("y").unwrap();
        assert!(x[72 * 176 + 170] > x[72 * 176 + 5]);
        assert!(y[140 * 176 + 88] > y[3 * 176 + 88]);
        // The calibrated vectors fit a pinhole of the SR4000's field of
        // view (datasheet 43.6 x 34.6 degrees: fx = 88 / tan 21.8 deg =
        // 220 px, fy = 72 / tan 17.3 deg = 231 px; 10 % for the nominal
        // figures). (The vectors carry the lens distortion, which the
        // pinhole misses by 6-11 px RMS here: the navigator takes its rays
        // from the vectors, `mesa::pixel_rays`.)
        let (cam, _rms) = estimate_camera(&f).unwrap();
        assert!((cam.fx - 220.0).abs() < 22.0 && (cam.fy - 231.0).abs() < 23.0, "{cam:?}");
    }
}

#[test]
fn room_frames_are_fit_failures_with_no_landmarks() {
    for (p, f) in frames() {
        let rays = tofpipe_core::mesa::pixel_rays(&f).unwrap();
        // Both amplitude scalings: the real camera's counts and the
        // default (which lets every pixel through the amplitude gates).
        for cfg in [NavConfig::counts(), NavConfig::default()] {
            let mut nav = Navigator::from_rays(rays.clone(), 176, 144, cfg).unwrap();
            for i in 0..2 {
                let out = nav.process(&f, i, i as f64).unwrap().detections;
                assert!(out.model.is_none(), "{}: {:?}", p.display(), out.model);
                assert!(out.fit_failure.is_some());
                assert!(out.landmarks.is_empty());
            }
        }
    }
}

#[test]
fn jump_edge_filter_flags_flying_pixels_at_range_discontinuities() {
    for (p, f) in frames() {
        let rays = tofpipe_core::mesa::pixel_rays(&f).unwrap();
        let filter = JumpEdgeFilter::new(&rays, 176, 144, 5f64.to_radians());
        let range = f.channel("range").unwrap();
        let mut flags = Vec::new();
        filter.apply(range, &mut flags);
        let (w, h) = (176usize, 144usize);
        let (mut near, mut near_flag, mut smooth, mut smooth_flag) = (0, 0, 0, 0);
        for row in 2..h - 2 {
            for col in 2..w - 2 {
                let i = row * w + col;
                if !valid_range(range[i]) {
                    continue;
                }
                // Independent of the filter: the range span of the 5 x 5
                // window, relative to the pixel's range.
                let (mut lo, mut hi) = (f32::INFINITY, 0.0f32);
                for r in row - 2..=row + 2 {
                    for c in col - 2..=col + 2 {
                        let v = range[r * w + c];
                        if valid_range(v) {
                            lo = lo.min(v);
                            hi = hi.max(v);
                        }
                    }
                }
                let rel = (hi - lo) / range[i];
                if rel > 0.5 {
                    near += 1;
                    near_flag += flags[i] as usize;
                } else if rel < 0.05 {
                    smooth += 1;
                    smooth_flag += flags[i] as usize;
                }
            }
        }
        let fn_ = near_flag as f64 / near as f64;
        let fs = smooth_flag as f64 / smooth as f64;
        // Measured on these frames: 95-97 % near jumps, 0 % on smooth
        // surfaces. A pixel whose 5 x 5 window spans more than half its
        // range sits at a box edge; most such pixels have a neighbour
        // lined up with their ray, but not all (the window is wider than
        // the filter's 3 x 3), hence 80 %. Smooth surfaces (span under
        // 5 %) must stay almost unflagged.
        assert!(near > 1000, "{}: only {near} pixels near jumps", p.display());
        assert!(fn_ > 0.8, "{}: {fn_:.3} of {near} pixels near jumps flagged", p.display());
        assert!(fs < 0.02, "{}: {fs:.4} of {smooth} smooth pixels flagged", p.display());
    }
}

#[test]
fn a_mesa_folder_opens_as_a_recording_and_navigates_to_fit_failures() {
    let Some(root) = room() else { return };
    for dir in ["Y1", "Y2"] {
        let rec = Recording::open(&root.join(dir)).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(rec.kind(), RecordingKind::Mesa);
        assert_eq!(rec.len(), 4);
        assert!(rec.dataset().is_none());
        // The camera is the pinhole estimated from the first file.
        let first = read_mesa(&root.join(dir).join("frm_0001.dat")).unwrap();
        assert_eq!(rec.camera(), estimate_camera(&first).unwrap().0);
        // Frames sorted by name, index = position, times 1 s apart.
        for i in 0..4 {
            let info = rec.frame_info(i).unwrap();
            assert_eq!(info.index, i);
            assert_eq!(info.time_s, i as f64 * MESA_FRAME_INTERVAL_S);
            assert!(info.path.ends_with(format!("frm_{:04}.dat", i + 1)), "{}", info.path.display());
        }
        // Raw counts: the default is the counts configuration.
        assert_eq!(rec.default_config(), NavConfig::counts());
        let run = tofpipe_core::navigate(&rec, &rec.default_config(), false).unwrap();
        assert_eq!(run.detections.len(), 4);
        for d in &run.detections {
            assert!(d.model.is_none() && d.fit_failure.is_some() && d.landmarks.is_empty(), "{d:?}");
        }
        assert!(run.tracks.is_empty());
    }
    // The parent holds two recordings, not one: the error names them.
    let e = Recording::open(&root).unwrap_err().to_string();
    assert!(e.contains("not a recording") && e.contains("2 folders (Y1, Y2)"), "{e}");
}

/// Runs one test of this binary in a child process with the measured root
/// pointed at a folder that does not exist; (passed, stderr).
fn run_with_missing_root(require: bool) -> (bool, String) {
    let missing = tempfile::tempdir().unwrap();
    let root = missing.path().join("absent");
    let mut cmd = Command::new(std::env::current_exe().unwrap());
    cmd.args(["--exact", "mesa_frames_read_as_176_by_144_with_a_consistent_point_cloud", "--nocapture", "--test-threads=1"])
        .env(MEASURED_DIR_ENV, &root)
        .env_remove(REQUIRE_MEASURED_ENV);
    if require {
        cmd.env(REQUIRE_MEASURED_ENV, "1");
    }
    let o = cmd.output().unwrap();
    (o.status.success(), String::from_utf8_lossy(&o.stderr).into_owned() + &String::from_utf8_lossy(&o.stdout))
}

#[test]
fn missing_measured_data_skips_or_fails_as_asked() {
    // The decision itself.
    let tmp = tempfile::tempdir().unwrap();
    std::fs::create_dir(tmp.path().join("here")).unwrap();
    assert_eq!(measured_dir_in(tmp.path(), "here", true).unwrap(), Some(tmp.path().join("here")));
    assert_eq!(measured_dir_in(tmp.path(), "gone", false).unwrap(), None);
    let e = measured_dir_in(tmp.path(), "gone", true).unwrap_err().to_string();
    assert!(e.contains("gone") && e.contains("TOFPIPE_REQUIRE_MEASURED=1"), "{e}");
    assert_eq!(
        skip_message("../shared/measured/sr4000-room"),
        "skipped: ../shared/measured/sr4000-room not found (set TOFPIPE_REQUIRE_MEASURED=1 to make this a failure)"
    );
    // Through the environment, as a test run sees it.
    let (ok, out) = run_with_missing_root(false);
    assert!(ok, "a missing folder must skip: {out}");
    assert!(out.contains("skipped: ") && out.contains("absent/sr4000-room not found (set TOFPIPE_REQUIRE_MEASURED=1"), "{out}");
    let (ok, out) = run_with_missing_root(true);
    assert!(!ok, "TOFPIPE_REQUIRE_MEASURED=1 must turn a missing folder into a failure: {out}");
    assert!(out.contains("measured data not found"), "{out}");
}
