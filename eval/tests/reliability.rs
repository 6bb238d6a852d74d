//! What `tofpipe render` promises about a user's files, interrupts and bad
//! input (README, "Your files, interrupts and bad input"), one test per
//! class of failure: foreign files survive, an interrupted render leaves
//! nothing, a concurrent render fails at once, and every NaN or absurd
//! value is an error naming the file, the line and the field.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tofpipe"))
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn scene(name: &str) -> PathBuf {
    root().join("scenes").join(name)
}

fn render(scene: &Path, out: &Path, extra: &[&str]) -> Output {
    bin().args(["render", "--no-preview", "--scene"]).arg(scene).arg("--out").arg(out).args(extra).output().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Names in `dir`, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir).unwrap().flatten().map(|e| e.file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

#[test]
fn a_folder_with_foreign_files_survives() {
    let tmp = tempfile::tempdir().unwrap();
    // The reproduction of the report: a dataset.json that is not ours.
    let keep = tmp.path().join("keep");
    std::fs::create_dir(&keep).unwrap();
    std::fs::write(keep.join("dataset.json"), br#"{"x":1}"#).unwrap();
    std::fs::write(keep.join("thesis.txt"), b"data").unwrap();
    let o = render(&scene("straight.toml"), &keep, &["--frames", "1"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--out") && stderr(&o).contains("dataset.json"), "{}", stderr(&o));
    assert_eq!(std::fs::read(keep.join("thesis.txt")).unwrap(), b"data");
    assert_eq!(names(tmp.path()), ["keep"], "no lock or partial folder left");

    // A real dataset with a scene file saved inside it is not replaced.
    let ds = tmp.path().join("ds");
    assert!(render(&scene("straight.toml"), &ds, &["--frames", "2"]).status.success());
    let inner = ds.join("my_scene.toml");
    std::fs::copy(scene("straight.toml"), &inner).unwrap();
    let o = render(&inner, &ds, &["--frames", "1"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("did not write (my_scene.toml)"), "{}", stderr(&o));
    assert!(inner.exists() && ds.join("frames/000001.exr").exists(), "nothing of the old dataset was touched");

    // Without the foreign file, the dataset is replaced, old frames included.
    std::fs::remove_file(&inner).unwrap();
    let o = render(&scene("straight.toml"), &ds, &["--frames", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(names(&ds.join("frames")), ["000000.exr"]);
    assert_eq!(names(tmp.path()), ["ds", "keep"]);

    // A file in place of the folder, and a folder of other things.
    std::fs::write(tmp.path().join("afile"), b"x").unwrap();
    let o = render(&scene("straight.toml"), &tmp.path().join("afile"), &[]);
    assert!(!o.status.success() && stderr(&o).contains("not a folder"), "{}", stderr(&o));
    assert_eq!(std::fs::read(tmp.path().join("afile")).unwrap(), b"x");
}

/// Starts a render that takes minutes (every frame with multipath) and
/// waits until its partial folder exists.
fn start_long_render(dir: &Path, out: &str) -> Child {
    let child = bin()
        .args(["render", "--camera", "sr3000", "--scene"])
        .arg(scene("network.toml"))
        .arg("--out")
        .arg(dir.join(out))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while !names(dir).iter().any(|n| n.starts_with(&format!(".{out}.partial-"))) {
        assert!(t0.elapsed() < Duration::from_secs(60), "the render never started writing");
        std::thread::sleep(Duration::from_millis(20));
    }
    // Let it write a frame or two.
    std::thread::sleep(Duration::from_millis(500));
    child
}

fn signal(child: &Child, sig: &str) {
    assert!(Command::new("kill").args([sig, &child.id().to_string()]).status().unwrap().success());
}

#[test]
fn an_interrupted_render_leaves_nothing() {
    for sig in ["-INT", "-TERM"] {
        let tmp = tempfile::tempdir().unwrap();
        let child = start_long_render(tmp.path(), "out");
        signal(&child, sig);
        let o = child.wait_with_output().unwrap();
        assert_eq!(o.status.code(), Some(130), "{sig}: {}", stderr(&o));
        assert!(stderr(&o).contains("interrupted"), "{}", stderr(&o));
        assert!(names(tmp.path()).is_empty(), "{sig} left {:?}", names(tmp.path()));
    }
}

#[test]
fn a_killed_render_is_cleaned_up_by_the_next() {
    let tmp = tempfile::tempdir().unwrap();
    let mut child = start_long_render(tmp.path(), "out");
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(names(tmp.path()).iter().any(|n| n.starts_with(".out.partial-")));
    // A replaced dataset that a stopped render did not get to remove, and a
    // folder of that name pattern that holds a file no render writes.
    let old = tmp.path().join(".out.old-1");
    std::fs::create_dir_all(old.join("frames")).unwrap();
    std::fs::write(old.join("dataset.json"), b"{}").unwrap();
    std::fs::write(old.join("frames/000000.exr"), b"x").unwrap();
    let odd = tmp.path().join(".out.partial-2");
    std::fs::create_dir(&odd).unwrap();
    std::fs::write(odd.join("notes.txt"), b"mine").unwrap();
    let o = render(&scene("straight.toml"), &tmp.path().join("out"), &["--frames", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("left by an earlier render that did not finish"), "{}", stderr(&o));
    assert!(stderr(&o).contains("left ") && stderr(&o).contains(".out.partial-2 in place"), "{}", stderr(&o));
    assert_eq!(names(tmp.path()), [".out.partial-2", "out"]);
    assert_eq!(std::fs::read(odd.join("notes.txt")).unwrap(), b"mine");
}

#[test]
fn a_concurrent_render_fails_at_once_and_cleanly() {
    let tmp = tempfile::tempdir().unwrap();
    let first = start_long_render(tmp.path(), "out");
    let t0 = Instant::now();
    let o = render(&scene("straight.toml"), &tmp.path().join("out"), &["--frames", "1"]);
    assert!(!o.status.success());
    assert!(t0.elapsed() < Duration::from_secs(10), "it waited instead of failing");
    assert!(stderr(&o).contains("another tofpipe render is writing this folder"), "{}", stderr(&o));
    signal(&first, "-TERM");
    let o = first.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130));
    assert!(names(tmp.path()).is_empty(), "{:?}", names(tmp.path()));
    // And the folder is free again.
    assert!(render(&scene("straight.toml"), &tmp.path().join("out"), &["--frames", "1"]).status.success());
}

/// Renders `text` (as `bad.toml`, with `extra` arguments) and expects an
/// error naming `bad.toml:LINE` and every needle, with nothing written.
fn expect_scene_error(text: &str, extra: &[&str], line: usize, needles: &[&str]) {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("bad.toml");
    std::fs::write(&path, text).unwrap();
    let o = render(&path, &tmp.path().join("out"), extra);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "must fail with an error, not succeed or crash: {err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(err.contains(&format!("bad.toml:{line}: ")), "no bad.toml:{line} in {err}");
    for n in needles {
        assert!(err.contains(n), "{n:?} missing from {err}");
    }
    assert_eq!(names(tmp.path()), ["bad.toml"], "something was written");
}

const STRAIGHT: &str = include_str!("../../scenes/straight.toml");
const BOX: &str = include_str!("../../scenes/obstacle_box.toml");

/// The 1-based line of the first line of `text` that starts with `start`.
fn line(text: &str, start: &str) -> usize {
    text.lines().position(|l| l.starts_with(start)).unwrap_or_else(|| panic!("no line {start:?}")) + 1
}

#[test]
fn nan_and_absurd_scene_values_name_file_line_and_field() {
    // Each NaN the report found rendering silently, at its own line.
    let mount = format!("{STRAIGHT}[trajectory.mount]\nyaw_deg = nan\n");
    expect_scene_error(&mount, &[], line(&mount, "yaw_deg"), &["trajectory.mount.yaw_deg: NaN is not a finite number"]);
    let b = BOX.replace("albedo = 0.6", "albedo = 0.6\noffset_m = nan");
    expect_scene_error(&b, &[], line(&b, "offset_m"), &["obstacles[0].offset_m: NaN is not a finite number"]);
    let poses = STRAIGHT.replace(
        "route = [\"entrance\", \"far\"]\nstart_m = 0.0\nend_m = 0.0          # one pose",
        "[[trajectory.poses]]\nposition = [0.5, 0.0, 0.0]\nlook_at = [1.0, 0.0, nan]",
    );
    expect_scene_error(&poses, &[], line(&poses, "look_at"), &["trajectory.poses[0].look_at[2]: NaN is not a finite number"]);
    let up = poses.replace("look_at = [1.0, 0.0, nan]", "look_at = [1.0, 0.0, 0.0]\nup = [1.0, 0.0, 0.0]");
    expect_scene_error(&up, &[], line(&up, "up ="), &["trajectory.poses[0].up", "parallel to the view"]);
    // Absurd magnitudes: a node far away (obvhs would overflow), a frame rate
    // that would be billions of poses, a camera outside the pipe.
    let far = STRAIGHT.replace("[3.0, 0.0, 0.0]", "[1e300, 0.0, 0.0]");
    expect_scene_error(
        &far,
        &[],
        line(&far, "position = [1e300"),
        &["nodes[1].position[0]: 1e300 is out of range; valid: [-10000, 10000] m"],
    );
    let fps = BOX.replace("fps = 10.0", "fps = 1e9");
    expect_scene_error(&fps, &[], line(&fps, "fps ="), &["trajectory.fps: 1e9 is out of range; valid: [0.01, 1000] frames/s"]);
    let outside = format!("{STRAIGHT}[trajectory.mount]\noffset_m = [0.0, 0.5]\n");
    expect_scene_error(&outside, &[], line(&outside, "offset_m"), &["outside the free space", "radius 0.2 m"]);
    // Ids: empty, and twice the same obstacle.
    let empty = BOX.replace("id = \"obstacle\"", "id = \"\"");
    expect_scene_error(&empty, &[], line(&empty, "id = \"\""), &["obstacle id \"\": must not be empty"]);
    let twice = format!("{}\n{}", BOX, &BOX[BOX.find("[[obstacles]]").unwrap()..BOX.find("[trajectory]").unwrap()]);
    let twice = twice.replacen("at_m = 4.0", "at_m = 5.0", 2).replacen("at_m = 5.0", "at_m = 4.0", 1);
    expect_scene_error(
        &twice,
        &[],
        twice.lines().collect::<Vec<_>>().iter().rposition(|l| l.starts_with("id = \"obstacle\"")).unwrap() + 1,
        &["used twice"],
    );
}

#[test]
fn absurd_frame_counts_and_profiles_are_errors_not_crashes() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    for (args, needle) in [
        (vec!["--frames", "18446744073709551615"], "at most 100000 frames"),
        (vec!["--set", "optics.distortion.k1=-0.5"], "--set optics.distortion.k1=-0.5: optics.distortion: the lens model"),
        (vec!["--set", "modulation_hz=1e300"], "--set modulation_hz=1e300: modulation_hz: 1e300 is out of range; valid: [100000, 1e9] Hz"),
        (vec!["--set", "sensor.noise.read_noise_e=inf"], "is not a finite number"),
        (vec!["--set", "optics.width=1000000"], "optics.width: 1e6 is out of range; valid: [1, 4096] px"),
    ] {
        let o = render(&scene("straight.toml"), &out, &args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {needle:?} missing from {err}");
        assert!(names(tmp.path()).is_empty());
    }
    // A profile file: its line.
    let text = include_str!("../../sim/profiles/sr3000.toml").replace("modulation_hz = 20e6", "modulation_hz = 1e300");
    let prof = tmp.path().join("cam.toml");
    std::fs::write(&prof, &text).unwrap();
    let o = render(&scene("straight.toml"), &out, &["--camera", prof.to_str().unwrap()]);
    let err = stderr(&o);
    assert!(err.contains(&format!("cam.toml:{}: modulation_hz: 1e300 is out of range", line(&text, "modulation_hz"))), "{err}");
}

#[test]
fn a_long_trajectory_costs_nothing_until_rendered() {
    // 1000 fps along 6 m at 1 mm/s: six million poses; the first two render
    // at once, and all of them are refused with the limit named.
    let slow = BOX.replace("speed_mps = 0.30", "speed_mps = 0.001").replace("fps = 10.0", "fps = 1000.0");
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("slow.toml");
    std::fs::write(&path, &slow).unwrap();
    let o = render(&path, &tmp.path().join("out"), &["--frames", "2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let ds = tofpipe_core::dataset::Dataset::open(&tmp.path().join("out")).unwrap();
    assert_eq!(ds.len(), 2);
    assert!((ds.meta.frames[1].time_s - 1e-3).abs() < 1e-12);
    let o = render(&path, &tmp.path().join("all"), &[]);
    assert!(stderr(&o).contains("has 2200001 frames: at most 100000"), "{}", stderr(&o));
}

#[test]
fn the_documented_ranges_are_the_ones_checked() {
    let o = bin().arg("limits").output().unwrap();
    assert!(o.status.success());
    let doc = std::fs::read_to_string(root().join("docs/limits.md")).unwrap();
    assert_eq!(String::from_utf8_lossy(&o.stdout), doc, "docs/limits.md is stale: regenerate it with `tofpipe limits > docs/limits.md`");
    // Spot checks that the table is the one the checks use.
    assert!(doc.contains("| `trajectory.fps` | [0.01, 1000] frames/s |"));
    assert!(doc.contains("| `modulation_hz` | [100000, 1e9] Hz |"));
}

#[test]
fn a_dataset_json_that_points_outside_its_folder_is_refused() {
    // Replacing a dataset deletes the files its dataset.json lists: a list
    // that reaches outside the folder must not be believed.
    let tmp = tempfile::tempdir().unwrap();
    let ds = tmp.path().join("ds");
    assert!(render(&scene("straight.toml"), &ds, &["--frames", "1"]).status.success());
    std::fs::write(tmp.path().join("precious.txt"), b"keep").unwrap();
    std::fs::remove_file(ds.join("frames/000000.exr")).unwrap();
    let json = std::fs::read_to_string(ds.join("dataset.json")).unwrap();
    let bad = json.replace("\"frames/000000.exr\"", "\"../precious.txt\"");
    assert_ne!(bad, json);
    std::fs::write(ds.join("dataset.json"), &bad).unwrap();
    let o = render(&scene("straight.toml"), &ds, &["--frames", "1"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("frames[0].file") && stderr(&o).contains("not a path inside the dataset folder"), "{}", stderr(&o));
    assert_eq!(std::fs::read(tmp.path().join("precious.txt")).unwrap(), b"keep");
    let o = bin().args(["navigate", "--data"]).arg(&ds).arg("--out").arg(tmp.path().join("run")).output().unwrap();
    assert!(!o.status.success() && stderr(&o).contains("frames[0].file"), "{}", stderr(&o));
}
