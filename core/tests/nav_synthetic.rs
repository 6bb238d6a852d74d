//! The navigation pipeline on analytic frames (ray-cast cylinders with a
//! branch opening, `tofpipe_core::synth`), and on bad frames.

use glam::DVec3;
use std::f64::consts::PI;
use tofpipe_core::camera::CameraModel;
use tofpipe_core::config::NavConfig;
use tofpipe_core::fit::{ModelKind, PipeModel};
use tofpipe_core::nav::Navigator;
use tofpipe_core::pipe::PipeAxis;
use tofpipe_core::synth::{Branch, SynthScene};

fn camera() -> CameraModel {
    CameraModel::centred(176, 144, 8e-3, 40e-6)
}

/// A 0.40 m pipe slightly off the camera axis, with (optionally) a T branch
/// of the same radius whose centre line leaves the axis at `hc` towards
/// side angle `theta` (0 left, pi right): its opening's near edge is at
/// h = hc - 0.2.
fn scene(hc: Option<f64>, theta: f64) -> SynthScene {
    let axis = PipeAxis { x0: 0.02, y0: -0.015, x1: 0.035, y1: -0.005, r: 0.2 };
    let mut s = SynthScene { pipe: PipeModel::cylinder(axis), branch: None, end_wall_h: None, albedo: 0.5 };
    if let Some(hc) = hc {
        let u = axis.direction();
        let left = (DVec3::NEG_X - u * u.x).normalize();
        let up = u.cross(left);
        s.branch = Some(Branch { origin: axis.origin() + u * hc, direction: left * theta.cos() + up * theta.sin(), radius: 0.2 });
    }
    s
}

#[test]
fn straight_pipe_fit_is_the_truth_and_a_cylinder() {
    let cam = camera();
    let s = scene(None, 0.0);
    let f = s.render(&cam);
    let mut nav = Navigator::new(&cam, NavConfig::default()).unwrap();
    let out = nav.process(&f, 0, 0.0).unwrap().detections;
    let m = out.model.as_ref().unwrap_or_else(|| panic!("{:?}", out.fit_failure));
    assert_eq!(m.kind, ModelKind::Cone);
    let t = s.pipe.axis;
    // Exact data: the simplex stops at 0.05 mm; allow 1 mm.
    for (a, b) in [(m.x0, t.x0), (m.y0, t.y0), (m.x1, t.x1), (m.y1, t.y1), (m.r, t.r)] {
        assert!((a - b).abs() < 1e-3, "{m:?}");
    }
    assert!(m.steepness.abs() < 1e-3, "{}", m.steepness);
    assert!(out.landmarks.is_empty());
    assert_eq!(out.blobs, 0);
}

#[test]
fn t_openings_left_and_right_are_landmarks_at_their_near_edge() {
    let cam = camera();
    for (theta, name) in [(PI, "right"), (0.0, "left")] {
        for hc in [1.0, 1.2, 1.4, 1.6] {
            let s = scene(Some(hc), theta);
            let f = s.render(&cam);
            let mut nav = Navigator::new(&cam, NavConfig::default()).unwrap();
            let out = nav.process(&f, 0, 0.0).unwrap().detections;
            assert!(out.model.is_some(), "{name} {hc}: {:?}", out.fit_failure);
            assert_eq!(out.landmarks.len(), 1, "{name} {hc}: {out:#?}");
            let l = &out.landmarks[0];
            // Range error at most 3 cm.
            assert!((l.distance_m - (hc - 0.2)).abs() < 0.03, "{name} {hc}: {l:?}");
            let dth = tofpipe_core::track::angle_diff(l.theta_rad, theta);
            // The nearest point of a T opening is on its centre line, but
            // the edge stays within 1.3 cm of its minimum h over +-20
            // degrees, less than a pixel's footprint on the wall (2.6 cm at
            // 1 m, 5.6 cm at 1.5 m), so the lowest pixel can sit anywhere
            // there. What must hold is the tracking gate (23 degrees).
            assert!(dth.abs() < 23f64.to_radians(), "{name} {hc}: theta {}", l.theta_rad);
        }
    }
}

#[test]
fn smoothing_bends_a_grazing_wall_which_is_why_it_is_off_by_default() {
    // On a pipe wall seen at grazing angles the least-span window of a
    // pixel is its neighbour's towards the nearer wall, so the filter
    // returns a neighbour's range: a bias of one pixel's range step that
    // narrows the fitted cone. Independent expectation: the truth is a
    // cylinder (k = 0).
    let cam = camera();
    let f = scene(None, 0.0).render(&cam);
    let k = |smoothing: bool| {
        let mut cfg = NavConfig::default();
        cfg.filters.smoothing = smoothing;
        let mut nav = Navigator::new(&cam, cfg).unwrap();
        nav.process(&f, 0, 0.0).unwrap().detections.cone.unwrap().steepness
    };
    assert!(k(true) < -0.003, "{}", k(true));
    assert!(k(false).abs() < 1e-3, "{}", k(false));
}

#[test]
fn approach_to_a_t_gives_one_confirmed_track_and_the_speed() {
    // The camera drives at 0.3 m/s (25 frames/s) towards a right T whose
    // near edge starts at 1.6 m; the scene moves by -v t along the axis.
    let cam = camera();
    let rays = cam.pixel_rays();
    let v = 0.3;
    let mut nav = Navigator::new(&cam, NavConfig::default()).unwrap();
    let mut detected_in_range = 0;
    let mut frames_in_range = 0;
    for f in 0..75 {
        let t = f as f64 / 25.0;
        let edge = 1.6 - v * t;
        let frame = scene(Some(edge + 0.2), PI).render_rays(&rays, cam.width, cam.height);
        let out = nav.process(&frame, f, t).unwrap().detections;
        assert!(out.model.is_some(), "frame {f}: {:?}", out.fit_failure);
        if (0.7..=1.5).contains(&edge) {
            frames_in_range += 1;
            if out.landmarks.iter().any(|l| (l.distance_m - edge).abs() <= 0.03) {
                detected_in_range += 1;
            }
        }
    }
    // Detected within 3 cm in at least 95 % of the frames where
    // the truth lies in 0.7-1.5 m.
    assert!(detected_in_range as f64 >= 0.95 * frames_in_range as f64, "{detected_in_range} of {frames_in_range}");
    let tracks = nav.tracks();
    let confirmed: Vec<_> = tracks.iter().filter(|t| t.confirmed).collect();
    assert_eq!(confirmed.len(), 1, "{tracks:#?}");
    let tr = confirmed[0];
    assert_eq!(tr.side, tofpipe_core::track::Side::Right);
    // Approach speed within 5 %.
    let s = tr.speed_mps.unwrap();
    assert!((s - v).abs() < 0.05 * v, "speed {s}");
}

#[test]
fn a_smooth_bulge_is_a_blob_but_not_a_landmark() {
    // Negative control: the top wall pushed out by up to 8 cm, smoothly,
    // over h 0.9-1.3 m: it deviates by more than 3 cm over hundreds of
    // pixels, but it has no adjacent edge, so it is no landmark.
    let cam = camera();
    let s = scene(None, 0.0);
    let mut f = s.render(&cam);
    let rays = cam.pixel_rays();
    let u = s.pipe.axis.direction();
    let mut range = f.channel("range").unwrap().to_vec();
    for (i, d) in rays.iter().enumerate() {
        let c = s.pipe.axis.coords(*d * range[i] as f64);
        let (dh, dth) = ((c.h - 1.1) / 0.2, (c.theta - PI / 2.0) / 0.8);
        if dh.abs() < 1.0 && dth.abs() < 1.0 {
            let bump = 0.08 * (dh * PI / 2.0).cos().powi(2) * (dth * PI / 2.0).cos().powi(2);
            range[i] += (bump / d.dot(u)) as f32;
        }
    }
    f.insert("range", range).unwrap();
    let mut nav = Navigator::new(&cam, NavConfig::default()).unwrap();
    let out = nav.process(&f, 0, 0.0).unwrap().detections;
    assert!(out.model.is_some());
    assert!(out.blobs >= 1, "the bulge must be a blob for this test to mean anything");
    assert!(out.landmarks.is_empty(), "{:?}", out.landmarks);
}

#[test]
fn bad_frames_are_fit_failures_without_landmarks() {
    let cam = camera();
    let n = cam.len();
    let mut nav = Navigator::new(&cam, NavConfig::default()).unwrap();
    let good = scene(None, 0.0).render(&cam);
    // A good frame first, so that warm starts are in play.
    assert!(nav.process(&good, 0, 0.0).unwrap().detections.model.is_some());
    let make = |range: Vec<f32>, amp: Vec<f32>| {
        let mut f = tofpipe_core::frame::Frame::new(cam.width, cam.height);
        f.insert("range", range).unwrap();
        f.insert("amplitude", amp).unwrap();
        f
    };
    let cases = [
        ("all zero", make(vec![0.0; n], vec![0.0; n])),
        ("all NaN", make(vec![f32::NAN; n], vec![f32::NAN; n])),
        ("infinite", make(vec![f32::INFINITY; n], vec![1.0; n])),
        ("negative", make(vec![-1.0; n], vec![1.0; n])),
        ("flat wall at 1 m", {
            let rays = cam.pixel_rays();
            make(rays.iter().map(|r| (1.0 / r.z) as f32).collect(), vec![1.0; n])
        }),
    ];
    for (i, (name, f)) in cases.iter().enumerate() {
        let all = nav.process(f, i + 1, 0.1 * (i + 1) as f64).unwrap();
        let out = all.detections;
        assert!(out.model.is_none(), "{name}: {:?}", out.model);
        assert!(out.fit_failure.is_some(), "{name}");
        assert!(out.landmarks.is_empty(), "{name}");
        // No model, no along-axis view: a per-frame status, no path, no
        // obstacle.
        assert_eq!(all.obstacles.path.status, tofpipe_core::path::PathStatus::NoView, "{name}");
        assert!(all.obstacles.path.path_pipe.is_empty() && all.obstacles.path.path_camera.is_empty(), "{name}");
        assert!(all.obstacles.obstacles.obstacles.is_empty(), "{name}");
    }
    // And it recovers on the next good frame.
    assert!(nav.process(&good, 9, 1.0).unwrap().detections.model.is_some());
    // A frame of the wrong size or without range is an error, not a panic.
    let small = tofpipe_core::frame::Frame::new(10, 10);
    assert!(matches!(nav.process(&small, 10, 1.1), Err(tofpipe_core::CoreError::SizeMismatch { .. })));
    let e = nav.process(&tofpipe_core::frame::Frame::new(cam.width, cam.height), 11, 1.2).unwrap_err();
    assert_eq!(e.to_string(), "frame has no channel `range`");
}

#[test]
fn navigate_dataset_writes_detections_tracks_and_deviation_images() {
    use tofpipe_core::dataset::*;
    let dir = tempfile::tempdir().unwrap();
    let cam = camera();
    let rays = cam.pixel_rays();
    std::fs::create_dir_all(dir.path().join("frames")).unwrap();
    let mut frames = Vec::new();
    for f in 0..8usize {
        let t = f as f64 / 25.0;
        let frame = scene(Some(1.4 - 0.3 * t), PI).render_rays(&rays, cam.width, cam.height);
        let file = format!("frames/{f:06}.exr");
        frame.write_exr(&dir.path().join(&file)).unwrap();
        frames.push(FrameMeta {
            index: f,
            time_s: t,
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
        scene: "synthetic".into(),
        seed: 0,
        generator: "test".into(),
        camera: CameraInfo::from_model("ideal", &cam, 20e6),
        channels: vec!["range".into(), "amplitude".into(), "gt.label".into()],
        labels: Default::default(),
        frames,
    };
    tofpipe_core::fsutil::write_json_atomic(&dir.path().join("dataset.json"), &meta).unwrap();
    let ds = Dataset::open(dir.path()).unwrap();
    let run = tofpipe_core::nav::navigate_dataset_with(&ds, &NavConfig::default(), true).unwrap();
    let out = dir.path().join("run");
    tofpipe_core::write_run(&out, &run, true).unwrap();
    let det: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("detections.json")).unwrap()).unwrap();
    let det = det.as_array().unwrap();
    assert_eq!(det.len(), 8);
    let f0 = &det[0];
    for key in ["index", "time_s", "model", "landmarks"] {
        assert!(f0.get(key).is_some(), "{key}");
    }
    assert_eq!(f0["model"]["kind"], "cone");
    for key in ["x0", "y0", "x1", "y1", "r", "steepness", "cost"] {
        assert!(f0["model"][key].is_number(), "{key}");
    }
    let lm = &f0["landmarks"][0];
    for key in ["distance_m", "theta_rad", "r_m", "area_m2", "pixels"] {
        assert!(lm[key].is_number(), "{key}");
    }
    let tracks: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("tracks.json")).unwrap()).unwrap();
    let t0 = &tracks[0];
    for key in ["track_id", "side", "confirmed", "frames", "speed_mps"] {
        assert!(t0.get(key).is_some(), "{key}");
    }
    assert_eq!(t0["side"], "right");
    assert_eq!(t0["confirmed"], true);
    for key in ["index", "time_s", "distance_m", "theta_rad"] {
        assert!(t0["frames"][0][key].is_number(), "{key}");
    }
    let dev = tofpipe_core::frame::Frame::read_exr(&out.join("deviation/000000.exr")).unwrap();
    assert!(dev.get("deviation").is_some() && dev.get("landmark").unwrap().contains(&1.0));
    // The same run without kept images cannot write debug output.
    let bare = tofpipe_core::navigate_dataset(&ds, &NavConfig::default()).unwrap();
    assert!(tofpipe_core::write_run(&dir.path().join("run2"), &bare, true).is_err());
}
