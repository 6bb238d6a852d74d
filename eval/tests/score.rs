//! `tofpipe score` on hand-made runs with known errors: the runs are
//! written from a rendered dataset's truth with errors chosen here, and
//! every figure is checked against its value computed by hand in the test.

use serde_json::{Value, json};
use std::path::Path;
use tofpipe_core::dataset::Dataset;
use tofpipe_eval::score::{Score, ScoreSettings, score_dirs};

fn render(scene: &str, dir: &Path, frames: Option<usize>) -> Dataset {
    let opts = tofpipe_sim::output::RenderOptions {
        scene: Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes").join(format!("{scene}.toml")),
        out: dir.to_path_buf(),
        camera: "ideal".into(),
        sets: Vec::new(),
        frames,
        seed: None,
        previews: false,
        cancel: None,
    };
    tofpipe_sim::output::render_dataset(&opts, &|_, _| {}).expect("renders");
    Dataset::open(dir).expect("opens")
}

/// Writes a run folder: the manifest, `detections` (one per frame),
/// `tracks` and any other files given.
fn write_run(dir: &Path, ds: &Dataset, detections: Vec<Value>, tracks: Value, others: &[(&str, Value)]) {
    std::fs::create_dir_all(dir).unwrap();
    let manifest = json!({
        "format": "tofpipe-run", "version": 1, "navigator": "hand-made",
        "dataset": {"scene": ds.meta.scene, "seed": ds.meta.seed, "frames": ds.len()}
    });
    let put = |name: &str, v: &Value| std::fs::write(dir.join(name), serde_json::to_vec_pretty(v).unwrap()).unwrap();
    put("run.json", &manifest);
    put("detections.json", &Value::Array(detections));
    put("tracks.json", &tracks);
    for (n, v) in others {
        put(n, v);
    }
}

fn score(ds: &Dataset, run: &Path) -> Score {
    score_dirs(&ds.dir, run, &ScoreSettings::default()).expect("scores").0
}

fn in_window(d: f64) -> bool {
    (0.7..=1.5).contains(&d)
}

#[test]
fn landmark_and_track_figures_as_computed_by_hand() {
    let tmp = tempfile::tempdir().unwrap();
    let ds = render("t_junction", &tmp.path().join("data"), None);
    // Every truth landmark of every frame detected with a known error: the
    // k-th window detection of each opening off by ((k mod 5) - 2) cm, so
    // the absolute errors are 2, 1, 0, 1, 2 cm repeating.
    let err_of = |k: usize| ((k % 5) as f64 - 2.0) * 0.01;
    let mut count = std::collections::BTreeMap::<String, usize>::new();
    let mut expected_abs = Vec::new();
    let mut detections = Vec::new();
    for f in &ds.meta.frames {
        let mut lms = Vec::new();
        for l in &f.truth.landmarks {
            let mut d = l.distance_m;
            if in_window(l.distance_m) {
                let k = count.entry(l.id.clone()).or_default();
                d += err_of(*k);
                expected_abs.push(err_of(*k).abs());
                *k += 1;
            }
            lms.push(json!({"distance_m": d, "theta_rad": l.theta_rad}));
        }
        detections.push(json!({"index": f.index, "time_s": f.time_s, "landmarks": lms}));
    }
    let n = expected_abs.len();
    assert!(n >= 40, "{n} window landmark-frames");
    // A track per opening: the truth distances, its speed 5 % fast.
    let ids: Vec<String> = count.keys().cloned().collect();
    let tracks: Vec<Value> = ids
        .iter()
        .enumerate()
        .map(|(t, id)| {
            let pts: Vec<Value> = ds
                .meta
                .frames
                .iter()
                .filter_map(|f| f.truth.landmarks.iter().find(|l| &l.id == id).map(|l| (f, l)))
                .map(|(f, l)| json!({"index": f.index, "time_s": f.time_s, "distance_m": l.distance_m, "theta_rad": l.theta_rad}))
                .collect();
            json!({"track_id": t, "confirmed": true, "frames": pts, "speed_mps": 0.30 * 1.05})
        })
        .collect();
    let run = tmp.path().join("run");
    write_run(&run, &ds, detections.clone(), Value::Array(tracks), &[]);
    let s = score(&ds, &run);
    let l = &s.landmarks;
    assert_eq!((l.window_frames, l.detected), (n, n));
    assert_eq!(l.detection_rate, Some(1.0));
    assert_eq!(l.false_detections, 0);
    assert_eq!(l.side_correct, Some(1.0));
    // By hand: the sorted errors and their median, nearest-rank p95, max.
    let mut e = expected_abs.clone();
    e.sort_by(f64::total_cmp);
    let median = if n % 2 == 1 { e[n / 2] } else { (e[n / 2 - 1] + e[n / 2]) / 2.0 };
    let p95 = e[(0.95 * n as f64).ceil() as usize - 1];
    let r = l.range_error_m.expect("errors");
    // 1e-12 m: the error is added to and taken off the truth distance in
    // f64, which rounds at 1e-16 of a metre or so.
    assert!((r.median - median).abs() < 1e-12 && (r.p95 - p95).abs() < 1e-12 && (r.max - 0.02).abs() < 1e-12, "{r:?} vs {median} {p95}");
    assert_eq!(r.count, n);
    // Table 1: each track follows its opening; the truth speed is the
    // scene's 0.30 m/s, the estimate 5 % above it.
    assert_eq!((s.tracks.confirmed, s.tracks.matched, s.tracks.false_tracks), (2, 2, 0));
    for row in &s.tracks.rows {
        let truth = row.true_speed_mps.unwrap();
        assert!((truth - 0.30).abs() < 1e-9, "{truth}");
        assert!((row.deviation_pct.unwrap() - 5.0).abs() < 1e-6, "{row:?}");
        assert_eq!(row.section, "stem");
        assert!(ids.contains(row.truth_id.as_ref().unwrap()));
    }
    assert!((s.tracks.max_abs_deviation_pct.unwrap() - 5.0).abs() < 1e-6);

    // Miss the first 3 window detections of one opening, and add one false
    // detection 3 m beyond everything in frame 10: the rate falls by exactly
    // 3 / n, one false detection in 74 frames.
    let missed_id = &ids[0];
    let mut missed = 0;
    let mut d2 = detections.clone();
    for (f, d) in ds.meta.frames.iter().zip(d2.iter_mut()) {
        if missed == 3 {
            break;
        }
        if let Some(k) = f.truth.landmarks.iter().position(|l| &l.id == missed_id && in_window(l.distance_m)) {
            d["landmarks"].as_array_mut().unwrap().remove(k);
            missed += 1;
        }
    }
    d2[10]["landmarks"].as_array_mut().unwrap().push(json!({"distance_m": 4.5, "theta_rad": 0.0}));
    let run2 = tmp.path().join("run2");
    write_run(&run2, &ds, d2, json!([]), &[]);
    let s2 = score(&ds, &run2);
    assert_eq!(s2.landmarks.detected, n - 3);
    assert_eq!(s2.landmarks.detection_rate, Some((n - 3) as f64 / n as f64));
    assert_eq!(s2.landmarks.false_detections, 1);
    assert_eq!(s2.landmarks.false_per_frame, 1.0 / ds.len() as f64);
    let row = s2.landmarks.per_landmark.iter().find(|r| &r.id == missed_id).unwrap();
    assert_eq!(row.detected, row.window_frames - 3);
    assert_eq!(s2.tracks.confirmed, 0);
    assert_eq!(s2.metrics().get("landmarks.detection_rate"), Some(&((n - 3) as f64 / n as f64)));

    // A detection on the other side of the pipe from the truth (46 degrees
    // off, beyond the 45 degree gate) is false, and its opening missed.
    let mut d3 = detections;
    let f = ds.meta.frames.iter().position(|f| f.truth.landmarks.iter().any(|l| in_window(l.distance_m))).unwrap();
    let th = d3[f]["landmarks"][0]["theta_rad"].as_f64().unwrap();
    d3[f]["landmarks"][0]["theta_rad"] = json!(th + 46f64.to_radians());
    let run3 = tmp.path().join("run3");
    write_run(&run3, &ds, d3, json!([]), &[]);
    let s3 = score(&ds, &run3);
    assert_eq!((s3.landmarks.detected, s3.landmarks.false_detections), (n - 1, 1));
}

/// Path points in the camera frame on the true axis line at the robot's
/// base height: the camera is on the axis of a 0.40 m pipe, y is down,
/// and a 0.20 m wide base rests on the wall 0.17 m below the axis.
fn path(points: &[(f64, f64)]) -> Value {
    json!(points.iter().map(|&(h, y)| [0.0, y, h]).collect::<Vec<_>>())
}

#[test]
fn paths_through_a_true_obstacle_or_a_wall_are_collisions_and_localisation_errors_by_hand() {
    let tmp = tempfile::tempdir().unwrap();
    let ds = render("obstacle_box", &tmp.path().join("data"), Some(40));
    let f30 = &ds.meta.frames[30];
    // The box (10 cm high, 30 cm wide, on the pipe's bottom) 1.6 m ahead.
    assert_eq!(f30.truth.obstacles.len(), 1);
    assert!((f30.truth.obstacles[0].distance_m - 1.6).abs() < 1e-9);
    let base = 0.17;
    let straight: Vec<(f64, f64)> = (0..=20).map(|k| (0.1 * k as f64, base)).collect();
    // The box is 30 cm wide: it rests on the curved wall with its lower
    // edges sqrt(0.2^2 - 0.15^2) = 0.132 m below the axis, its top 0.10 m
    // higher. Frame 29 sees it 1.63-1.73 m ahead; the path climbs onto its
    // top between 1.6 and 1.8 m.
    let top = (0.2f64 * 0.2 - 0.15 * 0.15).sqrt() - 0.10;
    let climb: Vec<(f64, f64)> = straight.iter().map(|&(h, y)| if (1.55..=1.85).contains(&h) { (h, top) } else { (h, y) }).collect();
    // From 1 m ahead on, 2 cm right of the axis: the robot's right side
    // (10 cm + 2 cm clearance out, at half height, 0.11 m below the axis)
    // is then 0.178 m from the axis, inside the 0.20 m wall; 12 cm right it
    // is 0.263 m out, through the wall. In frames 2-4 the box is beyond
    // the paths' 2 m.
    let offset = |dx: f64| json!(straight.iter().map(|&(h, y)| [if h >= 1.0 { dx } else { 0.0 }, y, h]).collect::<Vec<_>>());
    let mut paths = Vec::new();
    let mut detections = Vec::new();
    let mut obstacles = Vec::new();
    let mut loc = Vec::new();
    for (i, f) in ds.meta.frames.iter().enumerate() {
        detections.push(json!({"index": f.index, "time_s": f.time_s, "landmarks": []}));
        let o: Vec<Value> = f
            .truth
            .obstacles
            .iter()
            .map(|o| json!({"distance_m": o.distance_m + 0.03, "x_m": 0.0, "y_m": -0.15, "width_m": 0.3, "height_m": 0.1, "track_id": 0}))
            .collect();
        obstacles.push(json!({"index": f.index, "time_s": f.time_s, "obstacles": o}));
        let (status, pts) = match i {
            2 => ("ok", offset(0.02)),
            3 => ("ok", offset(0.12)),
            4 => ("ok", path(&straight)),
            29 => ("ok", path(&climb)),
            30 => ("ok", path(&straight)),
            0..=9 => ("no_view", json!([])),
            _ => ("blocked", json!([])),
        };
        paths.push(json!({"index": f.index, "status": status, "path_pipe": pts, "path_camera": pts}));
        // Localisation 0.1 m ahead of the truth in every frame but the
        // last, which is 0.4 m behind.
        let t = f.truth.route_arc_m.unwrap();
        let e = if i == 39 { -0.4 } else { 0.1 };
        loc.push(json!({"index": f.index, "time_s": f.time_s, "arc_m": t + e, "std_m": 0.05, "run": "main"}));
    }
    let run = tmp.path().join("run");
    write_run(
        &run,
        &ds,
        detections,
        json!([]),
        &[
            ("paths.json", Value::Array(paths)),
            ("obstacles.json", Value::Array(obstacles)),
            ("obstacle_tracks.json", json!([])),
            ("localisation.json", Value::Array(loc)),
        ],
    );
    let s = score(&ds, &run);
    let p = s.paths.as_ref().expect("paths scored");
    assert_eq!((p.frames, p.ok, p.blocked, p.no_view), (40, 5, 28, 7));
    assert_eq!(p.checked, 5);
    // Through the wall (frame 3) and through the box (frame 30) collide;
    // 2 cm off the axis (2), straight with the box beyond (4) and over the
    // box (29) do not.
    assert_eq!(p.collisions, vec![3, 30]);
    assert_eq!(p.collision_free_rate, Some(0.6));
    assert_eq!(p.ok_rate, 5.0 / 40.0);
    assert_eq!(p.availability, 33.0 / 40.0);
    // The straight paths are exactly their chord; the climb is longer.
    let lr = p.length_ratio.unwrap();
    let climb_len: f64 = climb.windows(2).map(|w| ((w[1].0 - w[0].0).powi(2) + (w[1].1 - w[0].1).powi(2)).sqrt()).sum();
    let offset_len = 0.9 + (0.1f64.powi(2) + 0.02f64.powi(2)).sqrt() + 1.0;
    let offset_chord = (2.0f64.powi(2) + 0.02f64.powi(2)).sqrt();
    assert!((lr.max - climb_len / 2.0).abs() < 1e-12, "{} vs {}", lr.max, climb_len / 2.0);
    // Sorted ratios: two straight (1), 2 cm off, 12 cm off, the climb; the
    // median is the 2 cm one.
    assert!((lr.median - offset_len / offset_chord).abs() < 1e-12, "{lr:?}");
    // Obstacles: every truth obstacle in the window detected 3 cm far.
    let o = s.obstacles.as_ref().unwrap();
    let in_win = ds.meta.frames.iter().flat_map(|f| &f.truth.obstacles).filter(|o| in_window(o.distance_m)).count();
    assert!(in_win > 0);
    assert_eq!((o.window_frames, o.detected, o.false_detections), (in_win, in_win, 0));
    let de = o.distance_error_m.unwrap();
    assert!((de.median - 0.03).abs() < 1e-12 && (de.max - 0.03).abs() < 1e-12, "{de:?}");
    // Localisation: 39 errors of 0.1 m and one of 0.4 m.
    let l = s.localisation.as_ref().unwrap();
    let rms = ((39.0 * 0.01 + 0.16) / 40.0f64).sqrt();
    assert!((l.rms_m - rms).abs() < 1e-12 && (l.max_m - 0.4).abs() < 1e-12 && (l.final_m - 0.4).abs() < 1e-12, "{l:?}");
    assert_eq!(l.settled_from_index, Some(0));
}
