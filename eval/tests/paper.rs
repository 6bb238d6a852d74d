//! `tofpipe diagnose --paper pipe-navigation`: the pipe-navigation paper's
//! observations computed from simulated runs.
//!
//! - On the ideal camera, the observations of the straight pipe against
//!   their analytic values (the machinery, not the camera model).
//! - `--quick` on sr3000: the fit reproduces the apparent diameter, the
//!   multipath series widens the pipe bounce by bounce, and the output
//!   folder rules hold.
//!
//! The full run (every observation, about 15 minutes on 2 cores) is the
//! README's table: `tofpipe diagnose --paper pipe-navigation --out DIR`.

use std::collections::BTreeMap;
use tofpipe_eval::diagnose::paper::observations::{self, OBSERVATIONS, SceneKey};
use tofpipe_eval::diagnose::paper::runs::run_scene;
use tofpipe_eval::diagnose::paper::{self, Paper, PaperOptions};

fn obs(key: &str) -> &'static observations::Observation {
    OBSERVATIONS.iter().find(|o| o.key == key).expect("observation")
}

#[test]
fn the_ideal_camera_sees_the_true_pipe() {
    let dir = tempfile::tempdir().unwrap();
    let run = run_scene(SceneKey::Straight, "ideal", &[], dir.path()).unwrap();
    let mut runs = BTreeMap::new();
    runs.insert(SceneKey::Straight, run);
    let value = |k: &str| observations::compute(obs(k), &runs).unwrap().unwrap();
    let d = value("apparent_diameter_m");
    let k = value("cone_steepness");
    let f = value("density_falloff_m");
    eprintln!("ideal: diameter {d:.4} m, steepness {k:.5}, density fall-off {f:.2} m");
    // The 0.40 m pipe; 2 mm covers the fit's convergence tolerance and the
    // f32 ranges (the navigation tests hold the fit to 3e-9 m on exact
    // points; the EXR ranges are f32).
    assert!((d - 0.40).abs() < 0.002, "{d}");
    assert!(k.abs() < 0.002, "{k}");
    // Analytic: the ideal amplitude of the wall is albedo R / d^3 (albedo
    // 0.5, R = 0.2 m); the gate of 500 counts is 0.005 amplitude units for
    // an ideal dataset, so the wall falls under it at d^3 = 20, h =
    // sqrt(20^(2/3) - R^2) = 2.707 m: the bin 2.7-2.8 m, reported at its
    // centre. The tolerance is the bin.
    let h = (20f64.powf(2.0 / 3.0) - 0.04).sqrt();
    assert!((f - h).abs() <= 0.1, "fall-off {f} m, analytic {h:.3} m");
}

#[test]
fn the_quick_run_fits_the_apparent_diameter() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("paper");
    let opts = PaperOptions {
        paper: Paper::PipeNavigation,
        camera: "sr3000".into(),
        sets: vec![],
        quick: true,
        out: out.clone(),
        progress: false,
    };
    let d = paper::run(&opts).unwrap();
    for f in ["paper.json", "paper.md", "profile.toml"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    assert!(!out.join("work").exists(), "the runs are removed");
    let diam = d.observations.iter().find(|o| o.key == "apparent_diameter_m").unwrap();
    let get = |o: &paper::ObservationResult, v: &str| o.values.get(v).copied().flatten().unwrap();
    eprintln!("{}", std::fs::read_to_string(out.join("paper.md")).unwrap());
    // The paper's 60 cm within the 20 %; the defaults (43 cm) are not.
    assert_eq!(diam.reproduced_by_fitted, Some(true));
    assert_eq!(diam.reproduced_by_defaults, Some(false));
    assert!(d.fit.cost_fitted < d.fit.cost_start);
    // Multipath off narrows the pipe below the defaults' (its light arrives
    // later, so ranges grow): the cause of the widening among the defects.
    assert!(get(diam, "no_multipath") < get(diam, "defaults"));
    // Every further bounce adds light that travelled farther: along the
    // bounces slice the diameter grows.
    let start: Vec<f64> = d.fit.params.iter().map(|p| p.start).collect();
    let slice: Vec<(f64, f64)> =
        d.fit.grid.iter().filter(|g| g.params[1..] == start[1..]).map(|g| (g.params[0], g.values[0].unwrap())).collect();
    assert_eq!(slice.len(), 4, "{slice:?}");
    assert!(slice.windows(2).all(|w| w[1].1 > w[0].1), "{slice:?}");
    // The fitted profile loads as is.
    tofpipe_sim::profile::CameraProfile::load(out.join("profile.toml").to_str().unwrap(), &[]).unwrap();
    // A second run may replace the first: the folder passes, and the next
    // check (the camera) is what stops this one.
    let e = paper::run(&PaperOptions { camera: "no_such_camera".into(), ..opts.clone() }).unwrap_err().to_string();
    assert!(e.contains("no_such_camera") && !e.contains("is not empty"), "{e}");
}

#[test]
fn a_folder_of_foreign_files_is_refused_untouched() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("thesis.tex"), "mine").unwrap();
    let opts = PaperOptions {
        paper: Paper::PipeNavigation,
        camera: "sr3000".into(),
        sets: vec![],
        quick: true,
        out: dir.path().to_path_buf(),
        progress: false,
    };
    let e = paper::run(&opts).unwrap_err().to_string();
    assert!(e.contains("is not empty") && e.contains("nothing was written"), "{e}");
    let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names, vec![std::ffi::OsString::from("thesis.tex")]);
}
