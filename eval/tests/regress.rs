//! `tofpipe regress` on a copy of a committed baseline: it passes as
//! committed, fails naming the metric when a harmful navigation setting is
//! switched on, passes again after `--update`, and refuses a bad baseline
//! file before rendering anything.

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// `eval/baselines/NAME.toml` copied into `dir`, its scene made absolute.
fn copy_baseline(name: &str, dir: &Path) -> PathBuf {
    let src = root().join("eval/baselines").join(format!("{name}.toml"));
    let text = std::fs::read_to_string(&src).unwrap();
    let scene = root().join("scenes");
    let text = text.replace("\"../../scenes/", &format!("\"{}/", scene.display()));
    std::fs::create_dir_all(dir).unwrap();
    let dst = dir.join(format!("{name}.toml"));
    std::fs::write(&dst, text).unwrap();
    dst
}

fn regress(baselines: &Path, work: &Path, extra: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_tofpipe"))
        .arg("regress")
        .arg("--baselines")
        .arg(baselines)
        .arg("--work")
        .arg(work)
        .args(extra)
        .output()
        .unwrap();
    (out.status.success(), format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr)))
}

#[test]
fn regress_passes_fails_on_a_harmful_setting_and_update_makes_it_pass() {
    let tmp = tempfile::tempdir().unwrap();
    let b = tmp.path().join("baselines");
    let committed = std::fs::read_to_string(copy_baseline("t_junction_ideal", &b)).unwrap();
    let work = tmp.path().join("work");
    let (ok, log) = regress(&b, &work, &[]);
    assert!(ok, "the committed baseline must pass:\n{log}");
    assert!(log.contains("landmarks.detection_rate") && log.contains("within their tolerance"), "{log}");

    // Landmarks only within 1.2 m instead of 1.6 m lose the openings'
    // frames at 1.2-1.5 m of the 0.7-1.5 m window: the detection rate falls
    // from 1.0 to 0.63 (17 of 27), beyond its 0.05 tolerance.
    let harmful = tmp.path().join("strict.toml");
    std::fs::write(&harmful, "[landmarks]\nmax_distance_m = 1.2\n").unwrap();
    let h = harmful.to_str().unwrap();
    let (ok, log) = regress(&b, &work, &["--config", h]);
    assert!(!ok, "a harmful setting must fail:\n{log}");
    let failed = log.split("FAILED:").nth(1).unwrap_or_else(|| panic!("no FAILED list:\n{log}"));
    assert!(failed.contains("t_junction_ideal landmarks.detection_rate: worse"), "{log}");

    // --update rewrites the baseline on purpose; then the same setting passes.
    let (ok, log) = regress(&b, &work, &["--config", h, "--update"]);
    assert!(ok, "{log}");
    let updated = std::fs::read_to_string(b.join("t_junction_ideal.toml")).unwrap();
    assert_ne!(updated, committed);
    let (ok, log) = regress(&b, &work, &["--config", h]);
    assert!(ok, "after --update:\n{log}");
}

#[test]
fn a_bad_baseline_file_is_refused_before_anything_is_written() {
    let tmp = tempfile::tempdir().unwrap();
    let b = tmp.path().join("baselines");
    let path = copy_baseline("t_junction_ideal", &b);
    let text = std::fs::read_to_string(&path).unwrap().replace("seed = 1", "seed = 1\nspeed_mps = 0.3");
    std::fs::write(&path, text).unwrap();
    let work = tmp.path().join("work");
    let (ok, log) = regress(&b, &work, &[]);
    assert!(!ok);
    assert!(log.contains("t_junction_ideal.toml") && log.contains("speed_mps") && log.contains("line"), "{log}");
    assert!(!work.exists(), "nothing may be written");

    // A metric with a negative tolerance, an unknown scenario name.
    let path = copy_baseline("t_junction_ideal", &b);
    let text = std::fs::read_to_string(&path).unwrap().replace("tolerance = 0.05 }", "tolerance = -0.05 }");
    std::fs::write(&path, text).unwrap();
    let (ok, log) = regress(&b, &work, &[]);
    assert!(!ok && log.contains("tolerance -0.05"), "{log}");
    let (ok, log) = regress(&b, &work, &["--only", "nonesuch"]);
    assert!(!ok && log.contains("no nonesuch.toml") && log.contains("t_junction_ideal"), "{log}");
    assert!(!work.exists(), "nothing may be written");
}
