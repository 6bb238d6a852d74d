//! The `tofpipe` command as a user runs it: bad input gets a clear error
//! naming the file, line and field, a non-zero exit code, and no output.

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tofpipe"))
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

const GOOD: &str = r#"format = "tofpipe-scene"
version = 1
[[nodes]]
id = "a"
position = [0.0, 0.0, 0.0]
[[nodes]]
id = "b"
position = [3.0, 0.0, 0.0]
end = "closed"
[[pipes]]
id = "p"
from = "a"
to = "b"
[[obstacles]]
id = "box"
pipe = "p"
kind = "box"
at_m = 2.0
size_m = [0.1, 0.2, 0.1]
[trajectory]
route = ["a", "b"]
end_m = 0.3
"#;

/// Renders `text` as `bad.toml`; returns (exit ok, stderr, out dir exists).
fn render_text(dir: &Path, text: &str) -> (bool, String, bool) {
    let scene = dir.join("bad.toml");
    std::fs::write(&scene, text).unwrap();
    let out = dir.join("out");
    let o = bin().args(["render", "--scene"]).arg(&scene).arg("--out").arg(&out).output().unwrap();
    (o.status.success(), String::from_utf8_lossy(&o.stderr).into_owned(), out.exists())
}

fn expect_error(text: &str, line: usize, needles: &[&str]) {
    let tmp = tempfile::tempdir().unwrap();
    let (ok, err, exists) = render_text(tmp.path(), text);
    assert!(!ok, "should fail: {text}");
    assert!(!exists, "output folder left behind");
    let leftovers: Vec<_> = std::fs::read_dir(tmp.path()).unwrap().flatten().map(|e| e.file_name()).collect();
    assert_eq!(leftovers.len(), 1, "only the scene file remains: {leftovers:?}");
    assert!(err.contains(&format!("bad.toml:{line}:")), "no file:line {line} in {err}");
    for n in needles {
        assert!(err.contains(n), "{n:?} missing from {err}");
    }
}

#[test]
fn good_scene_renders() {
    let tmp = tempfile::tempdir().unwrap();
    let (ok, err, exists) = render_text(tmp.path(), GOOD);
    assert!(ok && exists, "{err}");
    let ds = tofpipe_core::dataset::Dataset::open(&tmp.path().join("out")).unwrap();
    assert_eq!(ds.len(), 11);
    // The box's near face is 2.0 m into the pipe, the camera starts at 0.
    let o = &ds.meta.frames[0].truth.obstacles[0];
    assert!((o.distance_m - 2.0).abs() < 1e-9, "{}", o.distance_m);
    assert!((ds.meta.frames[10].truth.obstacles[0].distance_m - 1.7).abs() < 1e-9);
}

#[test]
fn unknown_field_is_named_with_its_line() {
    expect_error(
        &GOOD.replace("to = \"b\"\n", "to = \"b\"\ncolour = 3\n"),
        14,
        &["unknown field `colour`", "expected one of", "diameter_m"],
    );
}

#[test]
fn pipe_to_missing_node() {
    expect_error(&GOOD.replace("to = \"b\"\n[[obs", "to = \"c\"\n[[obs"), 13, &["to = \"c\" is not a node id", "known: a, b"]);
}

#[test]
fn non_positive_diameter() {
    expect_error(
        &GOOD.replace("to = \"b\"\n[[obs", "to = \"b\"\ndiameter_m = -0.4\n[[obs"),
        14,
        &["pipes[0].diameter_m: -0.4 is out of range; valid: [0.02, 1000] m"],
    );
}

#[test]
fn zero_length_run() {
    expect_error(&GOOD.replace("[3.0, 0.0, 0.0]", "[0.0, 0.0, 0.0]"), 13, &["zero length"]);
}

#[test]
fn obstacle_that_does_not_fit() {
    expect_error(&GOOD.replace("[0.1, 0.2, 0.1]", "[0.1, 0.2, 0.35]"), 19, &["does not fit", "pipe radius is 0.200"]);
    expect_error(&GOOD.replace("at_m = 2.0", "at_m = 2.95"), 18, &["at_m = 2.95", "outside pipe"]);
}

#[test]
fn route_not_connected() {
    let text = GOOD
        .replace(
            "[trajectory]",
            "[[nodes]]\nid = \"c\"\nposition = [0.0, 3.0, 0.0]\n[[pipes]]\nid = \"q\"\nfrom = \"a\"\nto = \"c\"\n[trajectory]",
        )
        .replace("route = [\"a\", \"b\"]", "route = [\"b\", \"c\"]");
    expect_error(&text, 28, &["route is not connected", "no pipe joins \"b\" and \"c\""]);
}

#[test]
fn unreadable_file() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let o = bin().args(["render", "--scene", "/nonexistent/scene.toml", "--out"]).arg(&out).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && !out.exists());
    assert!(err.contains("/nonexistent/scene.toml") && err.contains("No such file"), "{err}");
}

#[test]
fn bad_override_and_unknown_camera() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let scene = root().join("scenes/straight.toml");
    let o = bin().args(["render", "--camera", "sr9000", "--scene"]).arg(&scene).arg("--out").arg(&out).output().unwrap();
    assert!(!o.status.success() && !out.exists());
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown camera profile `sr9000`"));
    let o = bin().args(["render", "--set", "sensor.subpixel.n=0", "--scene"]).arg(&scene).arg("--out").arg(&out).output().unwrap();
    assert!(!o.status.success() && !out.exists());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("sensor.subpixel.n: 0 is out of range; valid: [1, 16]"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn refuses_to_overwrite_a_folder_that_is_not_a_dataset() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("precious");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("thesis.tex"), b"x").unwrap();
    let o = bin().args(["render", "--scene"]).arg(root().join("scenes/straight.toml")).arg("--out").arg(&out).output().unwrap();
    assert!(!o.status.success());
    assert!(out.join("thesis.tex").exists());
}

#[test]
fn frames_option_renders_n_draws_of_a_single_pose_and_a_prefix_of_a_trajectory() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("s");
    let o = bin()
        .args(["render", "--frames", "3", "--no-preview", "--scene"])
        .arg(root().join("scenes/straight.toml"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success());
    let ds = tofpipe_core::dataset::Dataset::open(&out).unwrap();
    assert_eq!(ds.len(), 3);
    assert_eq!(ds.meta.frames[2].pose, ds.meta.frames[0].pose);
    assert!(!out.join("preview").exists());
    let out = tmp.path().join("t");
    let o = bin()
        .args(["render", "--frames", "4", "--scene"])
        .arg(root().join("scenes/t_junction.toml"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success());
    let ds = tofpipe_core::dataset::Dataset::open(&out).unwrap();
    assert_eq!(ds.len(), 4);
    assert!((ds.meta.frames[3].time_s - 0.3).abs() < 1e-12);
    assert!(out.join("preview/000003_amplitude.png").exists());
}

#[test]
fn mesh_export_writes_a_ply() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("t.ply");
    let o = bin()
        .args(["mesh", "--segments", "64", "--scene"])
        .arg(root().join("scenes/t_junction.toml"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let bytes = std::fs::read(&out).unwrap();
    let header_end = bytes.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
    let header = String::from_utf8_lossy(&bytes[..header_end]);
    let faces: usize = header.lines().find_map(|l| l.strip_prefix("element face ")).unwrap().parse().unwrap();
    // Each face: 3 vertices x 12 bytes + 1 + 12 bytes of indices.
    assert_eq!(bytes.len() - header_end, faces * (36 + 13));
}
