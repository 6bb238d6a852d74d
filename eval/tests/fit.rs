//! `tofpipe fit` (`tofpipe_eval::fit_cmd`) and `tofpipe diagnose --paper
//! grasping` on rendered table tops: the manual mode against the truth,
//! stage 3 against a known shift, the grasping observations measured as
//! zero where the ideal camera has no error, and bad input.

use std::path::{Path, PathBuf};
use tofpipe_eval::fit_cmd::{FitArgs, ManualKind, Mode, fit, run};
use tofpipe_sim::output::{RenderOptions, render_dataset};

fn render(name: &str, camera: &str, out: &Path, sets: &[&str]) {
    let opts = RenderOptions {
        scene: Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../scenes/{name}.toml")),
        out: out.to_path_buf(),
        camera: camera.into(),
        sets: sets.iter().map(|s| s.to_string()).collect(),
        frames: None,
        seed: Some(3),
        previews: false,
        cancel: None,
    };
    render_dataset(&opts, &|_, _| {}).unwrap();
}

fn args(data: &Path, out: PathBuf) -> FitArgs {
    FitArgs::new(data.to_path_buf(), out)
}

/// Object `id`'s pixel nearest the centroid of its pixels in frame 0.
fn middle_pixel(data: &Path, id: &str) -> (usize, usize) {
    let ds = tofpipe_core::dataset::Dataset::open(data).unwrap();
    let o = ds.meta.frames[0].truth.objects.iter().find(|o| o.id == id).unwrap().index as f32;
    let f = ds.frame(0).unwrap();
    let obj = f.channel(tofpipe_core::frame::channels::GT_OBJECT).unwrap();
    let w = ds.camera().width;
    let px: Vec<usize> = (0..obj.len()).filter(|&i| obj[i] == o).collect();
    let (cx, cy) = px.iter().fold((0.0, 0.0), |(x, y), &i| (x + (i % w) as f64, y + (i / w) as f64));
    let (cx, cy) = (cx / px.len() as f64, cy / px.len() as f64);
    let d = |i: usize| ((i % w) as f64 - cx).hypot((i / w) as f64 - cy);
    let m = *px.iter().min_by(|a, b| d(**a).total_cmp(&d(**b))).unwrap();
    (m % w, m / w)
}

/// The manual mode on the ideal camera's table top: each curved object,
/// seeded at its middle pixel with a radius 20 % off, is fitted within
/// 1 mm in radius and 2 mm in centre (the ideal camera's ranges are exact
/// to f32; the jump-edge filter leaves the silhouettes out, so the fit
/// sees the object's own surface only, and the bound is the f32 round-off
/// and the segmentation band's few edge pixels), its axis within 1 degree.
#[test]
fn manual_mode_recovers_the_curved_objects() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("top");
    render("tabletop", "ideal", &data, &[]);
    for (id, kind, r) in [
        ("sphere_large", ManualKind::Sphere, 0.045),
        ("sphere_small", ManualKind::Sphere, 0.035),
        ("cylinder_large", ManualKind::Cylinder, 0.05),
        ("cylinder_short", ManualKind::Cylinder, 0.04),
    ] {
        let (c, rw) = middle_pixel(&data, id);
        let mut a = args(&data, tmp.path().join(id));
        a.mode = Mode::Manual;
        a.kind = Some(kind);
        a.seed_pixel = Some(format!("{c},{rw}"));
        a.radius_m = Some(r * 1.2);
        let summary = run(&a).unwrap();
        let doc: serde_json::Value = serde_json::from_slice(&std::fs::read(tmp.path().join(id).join("primitives.json")).unwrap()).unwrap();
        let p = &doc["primitives"][0];
        let t = &p["truth"];
        assert_eq!(t["id"], id, "{summary}");
        let radius = p["radius_m"].as_f64().unwrap();
        assert!((radius - r).abs() < 1e-3, "{id}: radius {radius}\n{summary}");
        assert!(t["translation_err_m"].as_f64().unwrap() < 2e-3, "{id}: {t}");
        if let Some(axis) = t["axis_err_deg"].as_f64() {
            assert!(axis < 1.0, "{id}: axis {axis} deg");
        }
        for f in tofpipe_eval::fit_cmd::files(&tmp.path().join(id)) {
            assert!(f.is_file(), "{}", f.display());
        }
    }
}

/// The paper's manual mode proper: the shape held fixed at the true radius
/// and the start given as a position 2 cm off the true centre (no seed
/// pixel): the pose alone is fitted, within 2 mm (as above), and the
/// radius comes back exactly as given.
#[test]
fn manual_mode_with_fixed_shape_from_an_initial_position() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("top");
    render("tabletop", "ideal", &data, &[]);
    let ds = tofpipe_core::dataset::Dataset::open(&data).unwrap();
    let objects = &ds.meta.frames[0].truth.objects;
    for (id, kind) in [("sphere_large", ManualKind::Sphere), ("cylinder_large", ManualKind::Cylinder)] {
        let o = objects.iter().find(|o| o.id == id).unwrap();
        let r = o.radius_m.unwrap();
        let start = glam::DVec3::from_array(o.centre_m) + glam::DVec3::new(0.014, -0.014, 0.0);
        let mut a = args(&data, tmp.path().join(id));
        a.mode = Mode::Manual;
        a.kind = Some(kind);
        a.position = Some(format!("{},{},{}", start.x, start.y, start.z));
        a.radius_m = Some(r);
        a.fix_shape = true;
        let summary = run(&a).unwrap();
        let doc: serde_json::Value = serde_json::from_slice(&std::fs::read(tmp.path().join(id).join("primitives.json")).unwrap()).unwrap();
        let p = &doc["primitives"][0];
        assert_eq!(p["truth"]["id"], id, "{summary}");
        assert_eq!(p["radius_m"].as_f64().unwrap(), r, "{summary}");
        assert!(p["truth"]["translation_err_m"].as_f64().unwrap() < 2e-3, "{id}: {}", p["truth"]);
    }
    // A cone's shape is fitted, and a seed pixel and a position together
    // are ambiguous: both refused with the flags named.
    let mut a = args(&data, tmp.path().join("cone"));
    a.mode = Mode::Manual;
    a.kind = Some(ManualKind::Cone);
    a.seed_pixel = Some("80,70".into());
    a.fix_shape = true;
    let e = fit(&a).err().expect("refused").to_string();
    assert!(e.contains("--fix-shape") && e.contains("cone"), "{e}");
    a.kind = Some(ManualKind::Sphere);
    a.position = Some("0,0,1".into());
    let e = fit(&a).err().expect("refused").to_string();
    assert!(e.contains("--seed-pixel and --position"), "{e}");
}

/// Stage 3 on the ideal table top whose ranges are all 3 cm too long (the
/// frame rewritten so): the board is found shifted by 1.5-3 cm (the offset
/// is along each ray, the shift is measured along the table's normal at
/// the board's centroid, the two differing by the cosine of the incidence
/// there, about 0.6 for a camera tilted 35 degrees down) and brought back
/// onto the known table within 2 mm rms (a constant offset along the rays
/// does not keep a plane flat: the measured board is curved by about 1 mm
/// across the view, which no plane-to-plane correction removes).
#[test]
fn known_plane_brings_a_shifted_board_back() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("top");
    render("tabletop", "ideal", &data, &[]);
    let exr = data.join("frames/000000.exr");
    let mut frame = tofpipe_core::frame::Frame::read_exr(&exr).unwrap();
    let range: Vec<f32> = frame.channel("range").unwrap().iter().map(|r| if *r > 0.0 { r + 0.03 } else { *r }).collect();
    frame.insert("range", range).unwrap();
    frame.write_exr(&exr).unwrap();
    let mut a = args(&data, tmp.path().join("fit"));
    a.known_plane = Some("table".into());
    let o = fit(&a).unwrap();
    let k = o.known_plane.unwrap();
    println!("shift {:.4} m tilt {:.3} deg rms {:.4} -> {:.4} m", k.shift_m, k.tilt_rad.to_degrees(), k.rms_before_m, k.rms_after_m);
    assert!(k.shift_m > 0.015 && k.shift_m < 0.03, "{}", k.shift_m);
    assert!(k.rms_before_m > 0.015, "{}", k.rms_before_m);
    assert!(k.rms_after_m < 2e-3, "{}", k.rms_after_m);
}

/// The grasping paper's observations with the ideal camera, whose ranges
/// are exact: every deficit, lean, shift and calibration error the
/// diagnosis measures is (near) zero, so what it reports for the sr3000
/// profile is the camera model's, not the measurement's. Bounds: radii
/// within 0.5 mm and leans within 0.5 degrees (the fits' round-off and
/// their few silhouette pixels), board shifts within 0.5 mm, the
/// calibrated table within 0.5 mm.
#[test]
fn grasping_observations_are_zero_for_the_ideal_camera() {
    let tmp = tempfile::tempdir().unwrap();
    let opts = tofpipe_eval::diagnose::grasping::GraspingOptions {
        camera: "ideal".into(),
        sets: vec![],
        out: tmp.path().join("g"),
        progress: false,
    };
    let d = tofpipe_eval::diagnose::grasping::run(&opts).unwrap();
    assert_eq!(d.variants.len(), 1, "the ideal profile has no defect to switch off");
    let value = |k: &str| d.observations.iter().find(|o| o.key == k).unwrap().values["defaults"].unwrap();
    for (k, bound) in [
        ("cylinder_radius_deficit", 0.5),
        ("sphere_radius_deficit", 0.5),
        ("cylinder_lean", 0.5),
        ("board_shift", 0.5),
        ("calibrated_table_error", 0.5),
    ] {
        assert!(value(k).abs() < bound, "{k}: {}", value(k));
    }
    // The manual mode starts at the true radius: its centres are exact
    // within the fit's round-off (measured 0.12 mm). The automatic mode's
    // own errors remain: the cone's centre is off by 1 cm on exact ranges
    // (tests/tests/tabletop_auto.rs) and its one smoothing pass
    // (AUTO_SMOOTH_PASSES) rounds the objects' edges (measured mean
    // 5.5 mm) and costs it two of the eight objects on exact ranges
    // (measured 6 of 8; 8 of 8 unsmoothed).
    assert!(value("translation_error_manual") < 0.5, "{}", value("translation_error_manual"));
    assert!(value("translation_error_auto") < 8.0, "{}", value("translation_error_auto"));
    let (found, of) = d.auto_found["defaults"];
    assert!(of == 8 && found >= 6, "{found} of {of}");
    assert!(tmp.path().join("g/grasping.md").is_file());
}

/// The automatic mode on the sr3000 model's table top (corrected onto the
/// known table): the paper's smoothing filter first lets it find the
/// objects through the model's noise; without it the noise hides their
/// curvature. Measured (seed 3): 5 of the 8 objects of their own kind
/// with `--smooth 1` (cube and brick within 1 cm, the spheres and a
/// cylinder within 5 cm: `diagnose --paper grasping` adds stage 2 and gets
/// 7 of 8 at 13.6 mm), 1 without.
#[test]
fn smoothing_lets_the_automatic_mode_find_objects_under_the_sr3000_model() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("top");
    render("tabletop", "sr3000", &data, &[]);
    let matched = |smooth: usize| {
        let mut a = args(&data, tmp.path().join(format!("fit{smooth}")));
        a.known_plane = Some("table".into());
        a.smooth = smooth;
        let o = fit(&a).unwrap();
        let doc = tofpipe_eval::fit_cmd::output::document(&a, &o);
        let ids: Vec<String> =
            doc.primitives.iter().filter(|p| p.kind != "plane").filter_map(|p| p.truth.as_ref().map(|t| t.id.clone())).collect();
        println!("smooth {smooth}: {ids:?}");
        ids
    };
    let smoothed = matched(1);
    assert!(smoothed.len() >= 4, "{smoothed:?}");
    let raw = matched(0);
    assert!(raw.len() <= 2 && raw.len() < smoothed.len(), "{raw:?}");
}

/// Bad input: a calibration for another sensor size, a known plane that
/// no table matches, a manual mode without its kind, an output folder
/// that holds something else: each a clear error naming what is wrong.
#[test]
fn bad_input_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("walls");
    render("wall_sweep", "ideal", &data, &[]);
    // A stage-1 file of a 640 x 480 camera.
    let cam = tofpipe_core::camera::CameraModel::centred(640, 480, 0.004, 10e-6);
    let cal = tmp.path().join("lens.toml");
    tofpipe_core::intrinsics::IntrinsicsCalibration::new(&cam, "test", 3, 0.1).save(&cal).unwrap();
    let mut a = args(&data, tmp.path().join("f1"));
    a.calibration = Some(cal.display().to_string());
    let e = fit(&a).err().unwrap().to_string();
    assert!(e.contains("lens.toml") && e.contains("another sensor") && e.contains("640 x 480"), "{e}");
    // The wall is no table: a known plane 0.4 m below the camera is not seen.
    let mut a = args(&data, tmp.path().join("f2"));
    a.known_plane = Some("0,-1,0,0.4".into());
    let e = fit(&a).err().unwrap().to_string();
    assert!(e.contains("is there a table in view"), "{e}");
    // An object id that is not in the truth.
    let mut a = args(&data, tmp.path().join("f3"));
    a.known_plane = Some("table".into());
    let e = fit(&a).err().unwrap().to_string();
    assert!(e.contains("no object \"table\"") && e.contains("wall"), "{e}");
    // The manual mode needs a kind and a seed pixel inside the frame.
    let mut a = args(&data, tmp.path().join("f4"));
    a.mode = Mode::Manual;
    let e = fit(&a).err().unwrap().to_string();
    assert!(e.contains("--kind"), "{e}");
    a.kind = Some(ManualKind::Sphere);
    a.seed_pixel = Some("500,10".into());
    let e = fit(&a).err().unwrap().to_string();
    assert!(e.contains("outside the 176 x 144 frame"), "{e}");
    // A folder of someone else's is not written into.
    let foreign = tmp.path().join("mine");
    std::fs::create_dir_all(&foreign).unwrap();
    std::fs::write(foreign.join("notes.txt"), "keep").unwrap();
    let e = run(&args(&data, foreign.clone())).err().unwrap().to_string();
    assert!(e.contains("holds no earlier primitives.json"), "{e}");
    assert_eq!(std::fs::read_dir(&foreign).unwrap().count(), 1);
}
