//! The laser-ring profiler end to end: scenes rendered with the `asodvs`
//! ring profile, reconstructed by `tofpipe profile` (library entry points)
//! and scored against the dataset's truth. The figures printed here are the
//! README's (the duct against the laser-ring paper's Table 3, the dent and
//! ovality of the 40 cm pipe).

use std::path::{Path, PathBuf};
use tofpipe_eval::ring::profile::{MotionArg, ProfileCli, ShapeArg};
use tofpipe_sim::ring::output::{RingRenderOptions, render_ring_dataset};

fn scene_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes").join(name)
}

/// A copy of a shipped scene with its trajectory's `start_m`, `end_m` and
/// `fps` replaced (shorter renders for the tests; the geometry is the
/// shipped scene's).
fn scene_part(dir: &Path, name: &str, start_m: f64, end_m: f64, fps: f64) -> PathBuf {
    let text = std::fs::read_to_string(scene_path(name)).unwrap();
    let mut out = String::new();
    for line in text.lines() {
        let key = line.split('=').next().unwrap_or("").trim();
        match key {
            "start_m" | "end_m" | "fps" => {}
            _ => {
                out.push_str(line);
                out.push('\n');
            }
        }
        if line.trim() == "[trajectory]" {
            out.push_str(&format!("start_m = {start_m}\nend_m = {end_m}\nfps = {fps}\n"));
        }
    }
    let p = dir.join(name);
    std::fs::write(&p, out).unwrap();
    p
}

fn render(scene: &Path, out: &Path, sets: &[&str]) {
    let opts = RingRenderOptions {
        scene: scene.to_path_buf(),
        out: out.to_path_buf(),
        profile: "asodvs".into(),
        sets: sets.iter().map(|s| s.to_string()).collect(),
        frames: None,
        seed: Some(7),
        previews: false,
        cancel: None,
    };
    render_ring_dataset(&opts, &|_, _| {}).unwrap();
}

fn profile(data: &Path, out: &Path, shape: ShapeArg, motion: MotionArg) -> tofpipe_eval::ring::profile::ProfileSummary {
    let cli = ProfileCli { data: data.to_path_buf(), out: out.to_path_buf(), shape, motion, debug: false };
    tofpipe_eval::ring::profile::run(&cli, &|_, _| {}).unwrap()
}

/// The duct of the laser-ring paper section 6.3 (500 x 600 mm) with the
/// paper's sensor settings (Table 1 camera, 76 mm baseline): the paper
/// measured 486.6 x 591.6 mm, a maximum error of 11 mm and 2.2 %. The goal
/// is to stay under its 11 mm; the simulation models no mirror machining,
/// cone or calibration error (section 6.4 names them as the paper's
/// sources), so it is expected to do much better, and the bounds below are
/// the paper's own figures.
#[test]
fn duct_500x600_against_the_papers_table_3() {
    let tmp = tempfile::tempdir().unwrap();
    // 2.5 frames/s instead of 5 over 0.3-2.7 m: every second frame of the
    // paper's sampling, a 12 cm step.
    let scene = scene_part(tmp.path(), "duct_500x600.toml", 0.3, 2.7, 2.5);
    let data = tmp.path().join("duct");
    render(&scene, &data, &[]);
    let run = tmp.path().join("run");
    let summary = profile(&data, &run, ShapeArg::Rect, MotionArg::Odometry);
    assert_eq!(summary.measured, summary.frames, "every frame of the duct gives a section");
    let (s, md) = tofpipe_eval::ring::score_dirs(&data, &run, &tmp.path().join("score")).unwrap();
    println!("{md}");
    let (w, h) = (s.mean_width_m.unwrap(), s.mean_height_m.unwrap());
    assert!((s.true_width_m.unwrap() - 0.5).abs() < 1e-9 && (s.true_height_m.unwrap() - 0.6).abs() < 1e-9, "truth is the scene's duct");
    assert!(s.max_error_m < 0.011, "largest point error {:.1} mm: the paper's 11 mm is the goal", s.max_error_m * 1e3);
    assert!(s.relative_error < 0.022, "relative error {:.2} %", s.relative_error * 100.0);
    // Width and height: each frame's fit averages over ~300 points per
    // side, each within the sub-millimetre point error, so a fitted side
    // may be off by well under the point error; 2 mm leaves room for the
    // corners, where the stripe bends.
    assert!(s.max_width_error_m.unwrap() < 0.002, "width {:.1} mm, worst error {:.1} mm", w * 1e3, s.max_width_error_m.unwrap() * 1e3);
    assert!(s.max_height_error_m.unwrap() < 0.002, "height {:.1} mm, worst error {:.1} mm", h * 1e3, s.max_height_error_m.unwrap() * 1e3);
    assert!(s.by_distance.len() >= 3, "the error against distance spans the duct's 0.27-0.40 m");
    assert!(run.join("pipe.ply").is_file() && tmp.path().join("score/plots/error_by_distance.png").is_file());
}

/// The 40 cm pipe of scenes/pipe_dent.toml: a 10 mm dent, 40 degrees wide
/// and 0.3 m long, at 1.5 m, measured within 2 mm where the laser plane
/// crosses it (the bound); the oval part (ovality 0.03) within 1 %
/// (absolute: 0.03 +- 0.01); no dent reported away from it.
#[test]
fn dent_and_ovality_of_the_40_cm_pipe() {
    let tmp = tempfile::tempdir().unwrap();
    // Across the dent (the plane is 76 mm ahead of the sensor), then into
    // the oval pipe.
    let scene = scene_part(tmp.path(), "pipe_dent.toml", 1.2, 1.65, 5.0);
    let data = tmp.path().join("dent");
    render(&scene, &data, &[]);
    let run = tmp.path().join("run");
    profile(&data, &run, ShapeArg::Circle, MotionArg::Odometry);
    let (s, md) = tofpipe_eval::ring::score_dirs(&data, &run, &tmp.path().join("score")).unwrap();
    println!("{md}");
    assert!((s.deepest_true_dent_m - 0.010).abs() < 0.002, "the route crosses the dent's deepest part: {}", s.deepest_true_dent_m);
    let e = s.max_dent_error_m.expect("frames with the dent present");
    assert!(e < 0.002, "dent depth error {:.2} mm", e * 1e3);
    assert_eq!(s.false_deformations, 0, "no dent or bulge where there is none");

    let scene = scene_part(tmp.path(), "pipe_dent.toml", 3.5, 4.1, 5.0);
    let data = tmp.path().join("oval");
    render(&scene, &data, &[]);
    let run = tmp.path().join("oval_run");
    profile(&data, &run, ShapeArg::Circle, MotionArg::Odometry);
    let (s, md) = tofpipe_eval::ring::score_dirs(&data, &run, &tmp.path().join("oval_score")).unwrap();
    println!("{md}");
    for f in &s.per_frame {
        assert_eq!(f.true_ovality, Some(0.03), "frame {}: the truth is the scene's ovality", f.index);
    }
    let e = s.max_ovality_error.unwrap();
    assert!(e < 0.01, "ovality error {:.2} %", e * 100.0);
    assert_eq!(s.false_deformations, 0, "an oval section is no dent");
}

/// A clean round pipe reports no dent, no bulge and an ovality under 1 %.
#[test]
fn a_clean_pipe_reports_no_deformation() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("straight");
    let opts = RingRenderOptions {
        scene: scene_path("straight.toml"),
        out: data.clone(),
        profile: "asodvs".into(),
        sets: vec![],
        frames: Some(4),
        seed: Some(3),
        previews: false,
        cancel: None,
    };
    render_ring_dataset(&opts, &|_, _| {}).unwrap();
    let run = tmp.path().join("run");
    profile(&data, &run, ShapeArg::Auto, MotionArg::Odometry);
    let (s, _) = tofpipe_eval::ring::score_dirs(&data, &run, &tmp.path().join("score")).unwrap();
    assert_eq!(s.scored, 4);
    assert_eq!(s.false_deformations, 0);
    assert_eq!(s.deepest_measured_dent_m, 0.0);
    for f in &s.per_frame {
        assert!(f.radius_m.is_some(), "frame {}: a round pipe is fitted as a circle in auto mode", f.index);
        assert!(f.ovality.unwrap() < 0.01, "frame {}: ovality {}", f.index, f.ovality.unwrap());
    }
}

/// The motion between texture panoramas (the paper's section 4) against
/// the dataset's poses, on the duct whose walls carry stains: steps of
/// 10 mm as in the paper's Table 2 (30 frames/s at 0.3 m/s).
#[test]
fn motion_from_the_texture_follows_the_odometry() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = scene_part(tmp.path(), "duct_500x600.toml", 1.0, 1.1, 30.0);
    let data = tmp.path().join("duct");
    render(&scene, &data, &[]);
    let ds = tofpipe_core::ring::dataset::RingDataset::open(&data).unwrap();
    let cam = ds.camera().clone();
    let mut estimated = 0;
    println!(
        "| step | matches | inliers | x (mm) | y (mm) | z (mm) | about x (deg) | about y (deg) | about z (deg) |\n|---|---|---|---|---|---|---|---|---|"
    );
    for i in 1..ds.len() {
        let (a, b) = (ds.frame(i - 1).unwrap(), ds.frame(i).unwrap());
        let truth = ds.meta.frames[i].pose.position() - ds.meta.frames[i - 1].pose.position();
        let cfg = tofpipe_core::ring::motion::MotionConfig { seed: i as u64, ..Default::default() };
        // The translation's length from the wall around frame i-1: its
        // laser section (the reconstruction gives it within a millimetre,
        // `duct_500x600_against_the_papers_table_3`).
        let section = &ds.meta.frames[i - 1].truth.cross_section;
        let m =
            tofpipe_core::ring::motion::estimate(a.channel("texture").unwrap(), b.channel("texture").unwrap(), &cam, Some(section), &cfg);
        let m = match m {
            Ok(m) => m,
            Err(e) => panic!("frame {i}: {e}"),
        };
        let d = m.sensor_displacement(None).expect("a length from the wall");
        // The world displacement in frame i-1's sensor frame (+z is the
        // travel direction).
        let q = ds.meta.frames[i - 1].pose.rotation();
        let t_sensor = q.inverse() * truth;
        let angle = d.angle_between(t_sensor).to_degrees();
        let r = m.sensor_rotation_xyz();
        println!(
            "| {i} | {} | {} | {:.2} | {:.2} | {:.2} | {:.3} | {:.3} | {:.3} |",
            m.matches,
            m.inliers,
            d.x * 1e3,
            d.y * 1e3,
            d.z * 1e3,
            r[0].to_degrees(),
            r[1].to_degrees(),
            r[2].to_degrees()
        );
        // Tolerances: measured 0.3-0.9 deg and lengths within 3 % on this
        // scene; 2 deg and 10 % leave room for other seeds, and are well
        // inside the paper's own Table 2 (0.6 and 1.0 mm sideways, 9.93 mm
        // forward, rotations up to 0.39 deg for a pure 10 mm step).
        assert!(angle < 2.0, "frame {i}: direction {d} against {t_sensor}");
        assert!((d.length() - truth.length()).abs() < 0.1 * truth.length(), "frame {i}: length {} against {}", d.length(), truth.length());
        assert!(r.iter().all(|a| a.to_degrees().abs() < 0.5), "frame {i}: rotation {r:?} where there is none");
        estimated += 1;
    }
    assert_eq!(estimated, ds.len() - 1);
}
/// Bad input: a ToF dataset is not a ring dataset; a laser that is off
/// gives frames that report "no laser stripe", not a panic; a run scored
/// against another dataset is refused; a pipe narrower than the robot is
/// refused before anything is rendered.
#[test]
fn bad_input_is_reported() {
    let tmp = tempfile::tempdir().unwrap();
    let tof = tmp.path().join("tof");
    tofpipe_sim::output::render_dataset(
        &tofpipe_sim::output::RenderOptions {
            scene: scene_path("straight.toml"),
            out: tof.clone(),
            camera: "ideal".into(),
            sets: vec![],
            frames: Some(1),
            seed: None,
            previews: false,
            cancel: None,
        },
        &|_, _| {},
    )
    .unwrap();
    let cli =
        ProfileCli { data: tof.clone(), out: tmp.path().join("r0"), shape: ShapeArg::Auto, motion: MotionArg::Odometry, debug: false };
    let e = tofpipe_eval::ring::profile::run(&cli, &|_, _| {}).unwrap_err().to_string();
    assert!(e.contains("dataset.json") && e.contains("tofpipe-ring-dataset"), "{e}");

    let dark = tmp.path().join("dark");
    let opts = RingRenderOptions {
        scene: scene_path("straight.toml"),
        out: dark.clone(),
        profile: "asodvs".into(),
        sets: vec!["laser.power_w=0".into()],
        frames: Some(2),
        seed: Some(1),
        previews: false,
        cancel: None,
    };
    render_ring_dataset(&opts, &|_, _| {}).unwrap();
    let run = tmp.path().join("dark_run");
    let s = profile(&dark, &run, ShapeArg::Auto, MotionArg::Odometry);
    assert_eq!(s.measured, 0);
    let (cs, _) = tofpipe_eval::ring::profile::read_run(&run).unwrap();
    for f in &cs.frames {
        let why = f.failure.as_deref().unwrap_or("");
        assert!(why.contains("no laser stripe"), "frame {}: {why}", f.index);
    }

    let straight = tmp.path().join("straight3");
    let opts = RingRenderOptions { out: straight.clone(), sets: vec![], frames: Some(3), ..opts };
    render_ring_dataset(&opts, &|_, _| {}).unwrap();
    let e = tofpipe_eval::ring::score_dirs(&straight, &run, &tmp.path().join("s")).unwrap_err().to_string();
    assert!(e.contains("2 frames, but the dataset") && e.contains("has 3"), "{e}");

    // The 40 cm pipe and a robot of 25 cm radius.
    let narrow = tmp.path().join("narrow");
    let opts = RingRenderOptions { out: narrow.clone(), sets: vec!["robot.radius_m=0.25".into()], ..opts };
    let e = render_ring_dataset(&opts, &|_, _| {}).unwrap_err().to_string();
    assert!(e.contains("frame 0: a wall 0.200 m from the sensor's axis") && e.contains("narrower than the robot"), "{e}");
    assert!(!narrow.exists(), "nothing is written for a refused render");
}

/// What a calibration error costs: the duct reconstructed with the camera
/// model's centre point moved, and with its `a0` off by 1 %, against the
/// true model. Prints the README's table of which error reaches the paper's
/// 11 mm; asserts that the error grows with the centre's offset and that
/// the true model does best.
#[test]
fn calibration_errors_against_the_papers_11_mm() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = scene_part(tmp.path(), "duct_500x600.toml", 0.3, 2.7, 1.25);
    let data = tmp.path().join("duct");
    render(&scene, &data, &[]);
    let truth_cam = tofpipe_core::ring::dataset::RingDataset::open(&data).unwrap().camera().clone();
    let mut cases: Vec<(String, tofpipe_core::ring::camera::OmniCamera)> = vec![("the true model".into(), truth_cam.clone())];
    for dx in [1.0, 2.0, 4.0, 8.0] {
        let mut c = truth_cam.clone();
        c.centre[0] += dx;
        cases.push((format!("centre {dx} px to the right"), c));
    }
    for f in [1.01, 1.03] {
        let mut c = truth_cam.clone();
        c.poly[0] *= f;
        cases.push((format!("a0 {:+.0} %", (f - 1.0) * 100.0), c));
    }
    println!("| reconstruction camera | largest error (mm) | relative (%) | width (mm) | height (mm) |\n|---|---|---|---|---|");
    let mut errors = Vec::new();
    for (k, (name, cam)) in cases.into_iter().enumerate() {
        let run = tmp.path().join(format!("run{k}"));
        let cli = ProfileCli { data: data.clone(), out: run.clone(), shape: ShapeArg::Rect, motion: MotionArg::Odometry, debug: false };
        let settings = tofpipe_eval::ring::profile::ProfileSettings { camera: Some(cam), ..Default::default() };
        tofpipe_eval::ring::profile::run_with(&cli, &settings, &|_, _| {}).unwrap();
        let (s, _) = tofpipe_eval::ring::score_dirs(&data, &run, &tmp.path().join(format!("score{k}"))).unwrap();
        println!(
            "| {name} | {:.1} | {:.2} | {:.1} | {:.1} |",
            s.max_error_m * 1e3,
            s.relative_error * 100.0,
            s.mean_width_m.unwrap() * 1e3,
            s.mean_height_m.unwrap() * 1e3
        );
        errors.push(s.max_error_m);
    }
    assert!(errors[1..].iter().all(|e| *e > errors[0]), "the true model does best: {errors:?}");
    assert!(errors[1] < errors[2] && errors[2] < errors[3] && errors[3] < errors[4], "error grows with the centre's offset: {errors:?}");
}
