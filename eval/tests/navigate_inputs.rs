//! `tofpipe navigate` on its inputs as a user gives them: a tofpipe
//! dataset, a folder of MESA exports (the measured SR4000 room, skipped
//! where `../shared/measured` is absent), and broken inputs, whose errors
//! name the file and the problem and leave no run folder behind.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use tofpipe_core::camera::CameraModel;
use tofpipe_core::dataset::{CameraInfo, DatasetMeta, FORMAT, FrameMeta, FrameTruth, Pose, VERSION};
use tofpipe_core::frame::Frame;
use tofpipe_core::synth::SynthScene;

fn navigate(data: &Path, out: &Path, extra: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tofpipe")).arg("navigate").arg("--data").arg(data).arg("--out").arg(out).args(extra).output().unwrap()
}

fn text(o: &Output) -> (String, String) {
    (String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
}

/// Runs navigate on `data` expecting failure; returns stderr, after
/// checking that no run folder was written.
fn navigate_error(data: &Path) -> String {
    let out = data.parent().unwrap().join("run");
    let o = navigate(data, &out, &[]);
    let (stdout, stderr) = text(&o);
    assert!(!o.status.success(), "should fail: {stdout}");
    assert!(!out.exists(), "run folder written despite: {stderr}");
    stderr
}

// ---- The measured SR4000 room (MESA exports) ----

#[test]
fn a_mesa_folder_navigates_from_the_command_line() {
    let Some(room) = tofpipe_core::testdata::measured_dir("sr4000-room").unwrap_or_else(|e| panic!("{e}")) else { return };
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("RUN");
    let o = navigate(&room.join("Y1"), &out, &[]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stderr}");
    assert!(stdout.contains("MESA folder, 4 frames"), "{stdout}");
    assert!(stdout.contains("raw-count defaults"), "{stdout}");
    assert!(stdout.contains("4 frames (4 fit failures), 0 landmark detections, 0 tracks"), "{stdout}");
    // The run as written: four frames, index and time by position, each a
    // fit failure (a room is not a pipe, core/tests/sr4000.rs), no tracks.
    let det: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("detections.json")).unwrap()).unwrap();
    let det = det.as_array().unwrap();
    assert_eq!(det.len(), 4);
    for (i, d) in det.iter().enumerate() {
        assert_eq!(d["index"], i);
        assert_eq!(d["time_s"], i as f64);
        assert!(d["model"].is_null(), "{d}");
        // The raw-count gates (3000 counts and 1.5 m to fit) leave no
        // point of the room to fit: the default is the counts one.
        assert!(d["fit_failure"].as_str().unwrap().contains("too few points: 0 (need 100)"), "{d}");
        assert_eq!(d["landmarks"].as_array().unwrap().len(), 0);
    }
    let tracks: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("tracks.json")).unwrap()).unwrap();
    assert_eq!(tracks, serde_json::json!([]));

    // A configuration file changes what it sets and keeps the counts.
    let failures = |cfg_text: &str, run: &str| -> (String, Vec<String>) {
        let cfg = tmp.path().join(format!("{run}.toml"));
        std::fs::write(&cfg, cfg_text).unwrap();
        let o = navigate(&room.join("Y1"), &tmp.path().join(run), &["--config", cfg.to_str().unwrap()]);
        let (stdout, stderr) = text(&o);
        assert!(o.status.success(), "{stderr}");
        let det: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(tmp.path().join(run).join("detections.json")).unwrap()).unwrap();
        (stdout, det.as_array().unwrap().iter().map(|d| d["fit_failure"].as_str().unwrap().to_string()).collect())
    };
    let (stdout, f) = failures("[fit]\nmin_points = 200\n", "fit");
    assert!(stdout.contains("fit.toml over the raw-count defaults"), "{stdout}");
    assert!(f.iter().all(|m| m.contains("too few points: 0 (need 200)")), "{f:?}");
    // The simulator's scaling lets every pixel through the amplitude
    // gates: the fits then run and fail on the room's shape instead.
    let (_, f) = failures("[gating]\namplitude_per_count = 1e-5\n", "ideal");
    assert!(f.iter().all(|m| !m.contains("too few points") && m.contains("radius")), "{f:?}");
}

#[test]
fn folders_that_are_no_recording_say_what_they_hold() {
    let tmp = tempfile::tempdir().unwrap();
    // A parent of recordings, like sr4000-room itself.
    let parent = tmp.path().join("room");
    std::fs::create_dir_all(parent.join("Y1")).unwrap();
    std::fs::create_dir_all(parent.join("Y2")).unwrap();
    let e = navigate_error(&parent);
    assert!(e.contains(&format!("{}: not a recording: it holds 2 folders (Y1, Y2)", parent.display())), "{e}");
    assert!(e.contains("dataset.json") && e.contains("*.dat"), "{e}");
    // Files of neither kind.
    let other = tmp.path().join("other");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::write(other.join("notes.txt"), "x").unwrap();
    let e = navigate_error(&other);
    assert!(e.contains("not a recording: it holds 1 file (notes.txt)"), "{e}");
    let e = navigate_error(&tmp.path().join("nowhere"));
    assert!(e.contains("nowhere: no such folder"), "{e}");
    // A .dat file that is not a MESA export names its file and line.
    let bad = tmp.path().join("bad");
    std::fs::create_dir_all(&bad).unwrap();
    std::fs::write(bad.join("frm_0001.dat"), "1 2 3\n").unwrap();
    let e = navigate_error(&bad);
    assert!(e.contains("frm_0001.dat:1: data before the first `%` block header"), "{e}");
}

// ---- Datasets, good and broken ----

const W: usize = 32;
const H: usize = 24;

fn camera() -> CameraModel {
    // The ideal profile's 8 mm lens and 40 um pixels, on a small array.
    CameraModel::centred(W, H, 8e-3, 40e-6)
}

/// Writes a three-frame dataset of the straight analytic pipe into
/// `dir`; returns the dataset.json text.
fn write_dataset(dir: &Path) -> String {
    std::fs::create_dir_all(dir.join("frames")).unwrap();
    let frame = SynthScene::straight().render(&camera());
    let mut frames = Vec::new();
    for i in 0..3 {
        let file = format!("frames/{i:06}.exr");
        frame.write_exr(&dir.join(&file)).unwrap();
        frames.push(FrameMeta {
            index: i,
            time_s: i as f64 * 0.1,
            file,
            pose: Pose { position: [0.0; 3], rotation_xyzw: [0.0, 0.0, 0.0, 1.0] },
            truth: FrameTruth {
                run: "a".into(),
                landmarks: vec![],
                obstacles: vec![],
                pipe_axis: None,
                route_arc_m: None,
                objects: vec![],
            },
        });
    }
    let meta = DatasetMeta {
        format: FORMAT.into(),
        version: VERSION,
        scene: "straight".into(),
        seed: 0,
        generator: "test".into(),
        camera: CameraInfo::from_model("ideal", &camera(), 20e6),
        channels: vec!["range".into(), "amplitude".into(), "gt.label".into()],
        labels: Default::default(),
        frames,
    };
    let text = serde_json::to_string_pretty(&meta).unwrap();
    std::fs::write(dir.join("dataset.json"), &text).unwrap();
    text
}

/// A fresh dataset in a temporary folder: (guard, dataset dir, json text).
fn dataset() -> (tempfile::TempDir, PathBuf, String) {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("ds");
    let text = write_dataset(&dir);
    (tmp, dir, text)
}

/// Replaces frame 1 by a frame with only `channels` of the good one,
/// of size `w` x `h`.
fn replace_frame_1(dir: &Path, channels: &[&str], w: usize, h: usize) -> PathBuf {
    let good = SynthScene::straight().render(&CameraModel::centred(w, h, 8e-3, 40e-6));
    let mut f = Frame::new(w, h);
    for c in channels {
        f.insert(c, good.get(c).unwrap().to_vec()).unwrap();
    }
    let p = dir.join("frames/000001.exr");
    f.write_exr(&p).unwrap();
    p
}

fn line_of(text: &str, needle: &str) -> usize {
    text.lines().position(|l| l.contains(needle)).unwrap_or_else(|| panic!("{needle} not in the text")) + 1
}

#[test]
fn a_good_dataset_navigates() {
    let (tmp, dir, _) = dataset();
    let out = tmp.path().join("run");
    let o = navigate(&dir, &out, &[]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stderr}");
    assert!(stdout.contains("tofpipe dataset, 3 frames, 32 x 24 (ideal camera); configuration: built-in defaults"), "{stdout}");
    assert!(out.join("detections.json").is_file());
}

#[test]
fn a_frame_without_range_names_its_file_and_its_channels() {
    let (_tmp, dir, _) = dataset();
    let p = replace_frame_1(&dir, &["amplitude", "gt.label"], W, H);
    let e = navigate_error(&dir);
    assert!(e.contains(&format!("{}: no channel `range` (the file has: amplitude, gt.label)", p.display())), "{e}");
}

#[test]
fn a_frame_without_amplitude_names_its_file_and_its_channels() {
    let (_tmp, dir, _) = dataset();
    let p = replace_frame_1(&dir, &["range", "gt.label"], W, H);
    let e = navigate_error(&dir);
    assert!(e.contains(&format!("{}: no channel `amplitude` (the file has: gt.label, range)", p.display())), "{e}");
}

#[test]
fn a_missing_frame_file_is_named_with_its_entry() {
    let (_tmp, dir, _) = dataset();
    let p = dir.join("frames/000002.exr");
    std::fs::remove_file(&p).unwrap();
    let e = navigate_error(&dir);
    let json = dir.join("dataset.json");
    assert!(
        e.contains(&format!("{}: no such frame file (frames[2].file = \"frames/000002.exr\" in {})", p.display(), json.display())),
        "{e}"
    );
}

#[test]
fn a_frame_that_is_not_an_exr_names_its_file() {
    let (_tmp, dir, _) = dataset();
    let p = dir.join("frames/000001.exr");
    std::fs::write(&p, b"not an image").unwrap();
    let e = navigate_error(&dir);
    assert!(e.contains(&format!("{}: EXR error", p.display())), "{e}");
}

#[test]
fn a_frame_of_the_wrong_size_names_its_file_and_both_sizes() {
    let (_tmp, dir, _) = dataset();
    let p = replace_frame_1(&dir, &["range", "amplitude"], 16, 12);
    let e = navigate_error(&dir);
    let json = dir.join("dataset.json");
    assert!(e.contains(&format!("{}: frame is 16 x 12 pixels, but the camera in {} is 32 x 24", p.display(), json.display())), "{e}");
}

#[test]
fn nan_and_null_in_dataset_json_are_named_with_line_and_field() {
    let (_tmp, dir, good) = dataset();
    let json = dir.join("dataset.json");
    // JSON has no NaN: a syntax error, at the field.
    assert!(good.contains("\"fx\": 200.0"));
    let text = good.replacen("\"fx\": 200.0", "\"fx\": NaN", 1);
    std::fs::write(&json, &text).unwrap();
    let e = navigate_error(&dir);
    let line = line_of(&text, "\"fx\": NaN");
    assert!(e.contains(&format!("{}:{line}: camera.fx: expected value", json.display())), "{e}");
    // null where a number must be (what a NaN becomes when written by
    // serde_json).
    let mut v: serde_json::Value = serde_json::from_str(&good).unwrap();
    v["frames"][1]["time_s"] = serde_json::Value::Null;
    let text = serde_json::to_string_pretty(&v).unwrap();
    std::fs::write(&json, &text).unwrap();
    let e = navigate_error(&dir);
    let line = line_of(&text, "\"time_s\": null");
    assert!(e.contains(&format!("{}:{line}: frames[1].time_s: invalid type: null, expected f64", json.display())), "{e}");
    // A missing field: the object that lacks it.
    let mut v: serde_json::Value = serde_json::from_str(&good).unwrap();
    v["camera"].as_object_mut().unwrap().remove("fy");
    let text = serde_json::to_string_pretty(&v).unwrap();
    std::fs::write(&json, &text).unwrap();
    let e = navigate_error(&dir);
    assert!(e.contains(&format!("{}:", json.display())) && e.contains(": camera: missing field `fy`"), "{e}");
}

#[test]
fn dataset_json_of_another_format_or_a_newer_version_is_named() {
    let (_tmp, dir, good) = dataset();
    let json = dir.join("dataset.json");
    let text = good.replacen("\"format\": \"tofpipe-dataset\"", "\"format\": \"tofpipe-scene\"", 1);
    std::fs::write(&json, &text).unwrap();
    let e = navigate_error(&dir);
    let line = line_of(&text, "\"format\"");
    assert!(
        e.contains(&format!("{}:{line}: format: \"tofpipe-scene\" is not \"tofpipe-dataset\": not a tofpipe dataset", json.display())),
        "{e}"
    );
    let text = good.replacen(&format!("\"version\": {VERSION}"), "\"version\": 99", 1);
    std::fs::write(&json, &text).unwrap();
    let e = navigate_error(&dir);
    let line = line_of(&text, "\"version\"");
    assert!(e.contains(&format!("{}:{line}: version: 99 is newer than this build reads (up to {VERSION})", json.display())), "{e}");
}

#[test]
fn a_bad_configuration_stops_before_any_frame_is_read() {
    let (tmp, dir, _) = dataset();
    let cfg = tmp.path().join("nav.toml");
    std::fs::write(&cfg, "[fit]\noutlier_threshold_m = nan\n").unwrap();
    let out = tmp.path().join("run");
    let o = navigate(&dir, &out, &["--config", cfg.to_str().unwrap()]);
    let (_, e) = text(&o);
    assert!(!o.status.success() && !out.exists());
    assert!(e.contains(&format!("{}:2: fit.outlier_threshold_m: NaN is not a finite number", cfg.display())), "{e}");
}
