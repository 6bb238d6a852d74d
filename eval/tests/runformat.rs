//! The run format (`docs/run-format.md`) as a navigator outside tofpipe
//! meets it: the example Python navigator (`eval/examples/navigator.py`)
//! writes a run that `tofpipe score` scores, and runs that are not valid
//! for the dataset get an error naming the file and the problem, with no
//! score folder written.
//!
//! The Python test needs Python 3 with venv and pip and the package index
//! (`eval/examples/setup.sh` installs the pinned numpy and OpenEXR into
//! `target/example-venv-test`, once; later runs reuse it). Without them it
//! fails, saying so.

use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tofpipe"))
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

/// Renders the first `frames` frames of `scenes/t_junction.toml` (ideal
/// camera, all frames with `None`) into `out`.
fn render(out: &Path, frames: Option<usize>) {
    let mut c = bin();
    c.arg("render").arg("--scene").arg(root().join("scenes/t_junction.toml")).arg("--out").arg(out).arg("--no-preview");
    if let Some(n) = frames {
        c.args(["--frames", &n.to_string()]);
    }
    let o = c.output().unwrap();
    assert!(o.status.success(), "render: {}", text(&o));
}

fn score(data: &Path, run: &Path, out: &Path) -> Output {
    bin().arg("score").arg("--data").arg(data).arg("--run").arg(run).arg("--out").arg(out).output().unwrap()
}

fn write(dir: &Path, name: &str, v: &Value) {
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(dir.join(name), serde_json::to_string_pretty(v).unwrap()).unwrap();
}

/// The Python interpreter `setup.sh` uses; a failure that says what is
/// missing when there is none.
fn python() -> String {
    let python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    match Command::new(&python).arg("--version").output() {
        Ok(o) if o.status.success() => python,
        Ok(o) => panic!("`{python} --version` failed: {} (the example navigator's test needs Python 3)", text(&o)),
        Err(e) => panic!(
            "cannot run `{python}`: {e}. The example navigator's test needs Python 3 with venv and pip \
             (Debian: apt-get install python3 python3-venv); set PYTHON to use another interpreter"
        ),
    }
}

#[test]
fn the_python_example_navigator_writes_a_run_that_scores() {
    let python = python();
    let venv = root().join("target/example-venv-test");
    let t0 = std::time::Instant::now();
    let o = Command::new("bash").arg(root().join("eval/examples/setup.sh")).arg(&venv).env("PYTHON", &python).output().unwrap();
    assert!(
        o.status.success(),
        "eval/examples/setup.sh {} failed (it needs Python 3 with venv and pip, and the package index for numpy and OpenEXR):\n{}",
        venv.display(),
        text(&o)
    );
    let setup_s = t0.elapsed().as_secs_f64();

    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    render(&data, None);
    let run = tmp.path().join("run");
    let t1 = std::time::Instant::now();
    let o = Command::new(venv.join("bin/python")).arg(root().join("eval/examples/navigator.py")).arg(&data).arg(&run).output().unwrap();
    assert!(o.status.success(), "navigator.py: {}", text(&o));
    let nav_s = t1.elapsed().as_secs_f64();
    println!("setup.sh {setup_s:.1} s, navigator.py {nav_s:.1} s: {}", text(&o).trim());
    // The optional files are left out.
    let mut names: Vec<String> = std::fs::read_dir(&run).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    names.sort();
    assert_eq!(names, ["detections.json", "run.json", "tracks.json"]);

    let out = tmp.path().join("score");
    let o = score(&data, &run, &out);
    assert!(o.status.success(), "score: {}", text(&o));
    let s: Value = serde_json::from_slice(&std::fs::read(out.join("score.json")).unwrap()).unwrap();
    assert_eq!(s["navigator"], "navigator.py (tofpipe example) 1");
    let lm = &s["landmarks"];
    let rate = lm["detection_rate"].as_f64().unwrap();
    let median = lm["range_error_m"]["median"].as_f64().unwrap();
    let p95 = lm["range_error_m"]["p95"].as_f64().unwrap();
    println!("detection rate {rate}, range error median {median} m, p95 {p95} m, false {}", lm["false_detections"]);
    // Measured: 54 of 54 landmark-frames of the 0.7-1.5 m window, no false
    // detection. The assumption (a straight 0.40 m pipe on the camera
    // axis) is exact on these frames, and the smaller opening, at 1.5 m,
    // still shows 54 pixels (20 needed): every frame in the window must
    // find both openings; 0.95 leaves room for a changed pixel at the
    // window's far end, not for a lost opening.
    assert_eq!(lm["window_frames"], 54);
    assert!(rate >= 0.95, "detection rate {rate}");
    assert_eq!(lm["false_detections"], 0);
    assert_eq!(lm["side_correct"], 1.0);
    // Measured: median 3.0 mm, p95 10.9 mm. The distance is the h of the
    // nearest opening pixel's ray on the wall: it overshoots the rim by
    // less than one pixel's step in h (h^2 / (R f): 12 mm at 0.7 m, 56 mm
    // at 1.5 m), less where the flat rim near theta 0 is sampled by many
    // rows. Twice the measured median; p95 below half the far step.
    assert!(median <= 0.006, "median range error {median} m");
    assert!(p95 <= 0.025, "p95 range error {p95} m");
    // One confirmed track per opening; speeds by least squares over ~50
    // frames within 2 % of the true 0.30 m/s (measured -0.3 %).
    let tracks = &s["tracks"];
    assert_eq!(tracks["confirmed"], 2, "{tracks}");
    assert_eq!(tracks["false_tracks"], 0, "{tracks}");
    let dev = tracks["max_abs_deviation_pct"].as_f64().unwrap();
    assert!(dev < 2.0, "speed deviation {dev} %");
    // The optional parts are absent from the score, not zero.
    assert!(s["obstacles"].is_null() && s["paths"].is_null() && s["localisation"].is_null(), "{s}");
}

/// The minimal run of `docs/run-format.md` ("A minimal run"), for the
/// first three frames of `scenes/t_junction.toml`, written into `dir`: the
/// documented example must stay valid.
fn good_run(dir: &Path) {
    let doc = std::fs::read_to_string(root().join("docs/run-format.md")).unwrap();
    let section = &doc[doc.find("## A minimal run").expect("docs/run-format.md has \"A minimal run\"")..];
    for name in ["run.json", "detections.json", "tracks.json"] {
        let start = section.find(&format!("`{name}`\n\n```json\n")).unwrap_or_else(|| panic!("no {name} in the minimal run"));
        let body = &section[start..];
        let body = &body[body.find("```json\n").unwrap() + 8..];
        let body = &body[..body.find("```").unwrap()];
        let v: Value = serde_json::from_str(body).unwrap_or_else(|e| panic!("{name} of the minimal run: {e}"));
        write(dir, name, &v);
    }
}

/// Scores `run`, expecting failure; returns the error, after checking
/// that the score folder was not created.
fn score_error(data: &Path, run: &Path) -> String {
    let out = run.parent().unwrap().join(format!("{}_score", run.file_name().unwrap().to_string_lossy()));
    let o = score(data, run, &out);
    let msg = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!o.status.success(), "scored: {}", text(&o));
    assert!(!out.exists(), "score folder written despite: {msg}");
    msg
}

#[test]
fn runs_that_do_not_fit_the_dataset_are_refused_and_nothing_is_written() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    render(&data, Some(3));
    // The documented minimal run scores (so each failure below is its one
    // change).
    let good = tmp.path().join("good");
    good_run(&good);
    let o = score(&data, &good, &tmp.path().join("good_score"));
    assert!(o.status.success(), "{}", text(&o));

    // A run of another dataset: more frames, another scene.
    let run = tmp.path().join("frames");
    good_run(&run);
    write(
        &run,
        "run.json",
        &json!({"format": "tofpipe-run", "version": 1, "navigator": "x", "dataset": {"scene": "t_junction.toml", "seed": 1, "frames": 74}}),
    );
    let e = score_error(&data, &run);
    assert!(
        e.contains(&format!("{}: the run was made from scene \"t_junction.toml\" (seed 1, 74 frames)", run.join("run.json").display())),
        "{e}"
    );
    assert!(e.contains("(seed 1, 3 frames)") && e.contains("score a run against the dataset it was navigated on"), "{e}");
    let run = tmp.path().join("scene");
    good_run(&run);
    write(
        &run,
        "run.json",
        &json!({"format": "tofpipe-run", "version": 1, "navigator": "x", "dataset": {"scene": "straight.toml", "seed": 1, "frames": 3}}),
    );
    let e = score_error(&data, &run);
    assert!(e.contains("the run was made from scene \"straight.toml\"") && e.contains("is scene \"t_junction.toml\""), "{e}");
    // The manifest right but a per-frame file of another length.
    let run = tmp.path().join("short");
    good_run(&run);
    write(&run, "detections.json", &json!([{"index": 0, "time_s": 0.0, "landmarks": []}]));
    let e = score_error(&data, &run);
    assert!(e.contains("detections.json: 1 frames, the dataset") && e.contains("has 3"), "{e}");

    // No manifest.
    let run = tmp.path().join("no_manifest");
    good_run(&run);
    std::fs::remove_file(run.join("run.json")).unwrap();
    let e = score_error(&data, &run);
    assert!(e.contains(&format!("{}: missing, and every run must have it", run.join("run.json").display())), "{e}");
    assert!(e.contains("docs/run-format.md"), "{e}");

    // A wrong type: the file, the JSON pointer, the value, what is wanted.
    let run = tmp.path().join("wrong_type");
    good_run(&run);
    let mut det: Value = serde_json::from_slice(&std::fs::read(run.join("detections.json")).unwrap()).unwrap();
    det[2]["landmarks"][0]["distance_m"] = json!("2.44");
    write(&run, "detections.json", &det);
    let e = score_error(&data, &run);
    assert!(
        e.contains(&format!("{}: /2/landmarks/0/distance_m is \"2.44\", the schema wants a number", run.join("detections.json").display())),
        "{e}"
    );
    assert!(e.contains("schemas/run/detections.schema.json#/items/properties/landmarks/items/properties/distance_m/type"), "{e}");
    // A bad path status in an optional file.
    let run = tmp.path().join("bad_status");
    good_run(&run);
    write(&run, "paths.json", &json!([{"index": 0, "status": "ok"}, {"index": 1, "status": "free"}, {"index": 2, "status": "blocked"}]));
    let e = score_error(&data, &run);
    assert!(e.contains("paths.json: /1/status is \"free\", the schema wants one of \"ok\", \"blocked\", \"no_view\""), "{e}");

    // A run of a later version of the format, with a field version 1 does
    // not have: the version is what is reported.
    let run = tmp.path().join("future");
    good_run(&run);
    write(
        &run,
        "run.json",
        &json!({"format": "tofpipe-run", "version": 2, "navigator": "x", "dataset": {"scene": "t_junction.toml", "seed": 1, "frames": 3}, "producer": {}}),
    );
    let e = score_error(&data, &run);
    assert!(e.contains("run.json: format \"tofpipe-run\" version 2, a later version than this build knows"), "{e}");
    assert!(e.contains("this build reads version 1 only"), "{e}");

    // Not JSON at all.
    let run = tmp.path().join("not_json");
    good_run(&run);
    std::fs::write(run.join("tracks.json"), "[{\"track_id\": 0,").unwrap();
    let e = score_error(&data, &run);
    assert!(e.contains("tracks.json: not valid JSON"), "{e}");
}
