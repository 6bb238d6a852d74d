//! Localisation along the route (`tofpipe_core::localise`) on rendered
//! frames of `scenes/network.toml`, against the map derived from the scene
//! (`tofpipe_sim::map`) and the truth position `truth.route_arc_m` of each
//! frame.
//!
//! The localisation error of a frame is the filter's estimate `arc_m`
//! minus the frame's `truth.route_arc_m`. "After the second landmark" is
//! every frame from the first one whose truth position has passed the
//! second landmark of the map (in route order, openings at one arc counted
//! once) by `window_min_m`, so that the landmark has crossed the whole
//! detection window, to the route's end.
//!
//! `cargo test -p tofpipe-tests --test localisation -- --nocapture` prints
//! the figures, on `ideal` and on `sr3000` frames (a render of 343 frames
//! each, minutes on two cores).

mod common;
use common::*;
use tofpipe_core::config::NavConfig;
use tofpipe_core::dataset::{Dataset, DatasetMeta};
use tofpipe_core::localise::LocalisationFrame;
use tofpipe_core::map::LandmarkMap;
use tofpipe_core::nav::{navigate_with_map, write_run};
use tofpipe_sim::network::Network;
use tofpipe_sim::scene::Scene;
use tofpipe_sim::trajectory::Piece;

fn render(scene: &str, camera: &str, dir: &std::path::Path) -> Dataset {
    let opts = tofpipe_sim::output::RenderOptions {
        scene: scene_path(scene),
        out: dir.to_path_buf(),
        camera: camera.into(),
        sets: Vec::new(),
        frames: None,
        seed: None,
        previews: false,
        cancel: None,
    };
    tofpipe_sim::output::render_dataset(&opts, &|_, _| {}).expect("renders");
    Dataset::open(dir).expect("dataset opens")
}

/// Every frame's `truth.route_arc_m`, or a message naming the first frame
/// without one.
fn route_arcs(meta: &DatasetMeta) -> Result<Vec<f64>, String> {
    meta.frames
        .iter()
        .enumerate()
        .map(|(i, f)| {
            f.truth.route_arc_m.ok_or_else(|| {
                format!(
                    "dataset.json frames[{i}] (frame {}): no truth.route_arc_m, which localisation needs as its truth; \
                     the dataset was rendered before tofpipe wrote it, or from explicit poses: render the scene's route again",
                    f.index
                )
            })
        })
        .collect()
}

#[test]
fn map_arc_minus_route_arc_is_the_truth_distance() {
    // The truth's distance is h along the current run's axis from where
    // the focal plane crosses it: on a straight piece (camera on the axis
    // looking along it) exactly `arc_m - s`; on a bend or fillet of radius
    // R, an angle psi before its end, more by R (sin psi + (1 - cos psi)
    // tan psi - psi) (sim/src/map.rs). Both to 1 mm: the node coordinates
    // of the scenes are given to 1e-6 m and the opening's near point is
    // found to 1e-9 m.
    for name in ["network", "y_junction", "t_junction"] {
        let scene = Scene::load(&scene_path(name)).unwrap();
        let net = Network::build(&scene).unwrap();
        let map = tofpipe_sim::map::landmark_map(&scene, &net).unwrap();
        let path = tofpipe_sim::map::route_path(&scene, &net).unwrap();
        let traj = tofpipe_sim::trajectory::trajectory(&scene, &net).unwrap();
        let (mut straight, mut curved, mut skipped, mut worst) = (0usize, 0usize, 0usize, 0.0f64);
        for i in 0..traj.len() {
            let pose = traj.pose(i).unwrap();
            let s = traj.route_arc_m(i).expect("a route frame has an arc");
            let truth = tofpipe_sim::truth::frame_truth(&net, &pose);
            // The piece the camera is on, and how far before its end.
            let (mut start, mut piece) = (0.0, None);
            for (p, _) in &path.pieces {
                if s <= start + p.len() + 1e-12 {
                    piece = Some(p);
                    break;
                }
                start += p.len();
            }
            let piece = piece.expect("s lies on the route");
            let extra = match piece {
                Piece::Line { .. } => 0.0,
                Piece::Arc { radius, .. } => {
                    let psi = (start + piece.len() - s) / radius;
                    if psi.cos() < 0.2 {
                        // Looking nearly across the next run's axis: the
                        // truth's h runs off to infinity (78 degrees and
                        // more before a 90 degree fillet's end).
                        skipped += 1;
                        continue;
                    }
                    radius * (psi.sin() + (1.0 - psi.cos()) * psi.tan() - psi)
                }
            };
            for l in &truth.landmarks {
                let m = map.landmarks.iter().find(|m| m.id == l.id).unwrap_or_else(|| panic!("{name} frame {i}: {} not in the map", l.id));
                let e = (m.arc_m - s + extra) - l.distance_m;
                assert!(
                    e.abs() < 1e-3,
                    "{name} frame {i} ({piece:?}), {}: map {} - s {s} + {extra} vs truth {}",
                    l.id,
                    m.arc_m,
                    l.distance_m
                );
                worst = worst.max(e.abs());
                if extra == 0.0 {
                    straight += 1;
                } else {
                    curved += 1;
                }
            }
            assert!(
                map.run_at(s).is_some_and(|r| r.id == truth.run),
                "{name} frame {i}: s = {s} in {:?}, truth {}",
                map.run_at(s),
                truth.run
            );
        }
        eprintln!(
            "{name}: {straight} landmark-frames on straight pieces, {curved} on curves, {skipped} frames looking across; worst {:.2e} m",
            worst
        );
        assert!(straight > 50, "{name}: {straight}");
    }
}

/// The figures of a run against the truth (module docs).
struct Figures {
    /// First frame "after the second landmark".
    from: usize,
    max_after: f64,
    rms_after: f64,
    rms_route: f64,
    max_route: f64,
}

fn figures(loc: &[LocalisationFrame], truth: &[f64], map: &LandmarkMap, window_min_m: f64, label: &str) -> Figures {
    let mut arcs: Vec<f64> = map.landmarks.iter().map(|l| l.arc_m).collect();
    arcs.sort_by(f64::total_cmp);
    arcs.dedup_by(|a, b| (*a - *b).abs() < 1e-6);
    let second = arcs[1];
    let from = truth.iter().position(|&s| s >= second - window_min_m).expect("the route passes the second landmark");
    let err: Vec<f64> = loc.iter().zip(truth).map(|(l, s)| l.arc_m - s).collect();
    let rms = |e: &[f64]| (e.iter().map(|e| e * e).sum::<f64>() / e.len() as f64).sqrt();
    let max = |e: &[f64]| e.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    for (i, (l, s)) in loc.iter().zip(truth).enumerate() {
        if i % 10 == 0 || i + 1 == loc.len() {
            let hyp: Vec<String> = l.hypotheses.iter().map(|h| format!("{:.2}({:.2})", h.arc_m, h.weight)).collect();
            eprintln!(
                "{label} frame {i:3}: truth {s:6.3} est {:6.3} +- {:.3} err {:+.3} m, {} used, hypotheses {}",
                l.arc_m,
                l.std_m,
                l.arc_m - s,
                l.measurements,
                hyp.join(" ")
            );
        }
    }
    let f = Figures { from, max_after: max(&err[from..]), rms_after: rms(&err[from..]), rms_route: rms(&err), max_route: max(&err) };
    // The first frame from which the error stays under 10 cm.
    let settled = err.iter().rposition(|e| e.abs() >= 0.10).map_or(0, |i| i + 1);
    eprintln!(
        "{label}: second landmark at {second:.3} m, passed from frame {from} (s >= {:.3} m): error after it max {:.1} mm, RMS {:.1} mm \
         over {} frames; over the whole route RMS {:.1} mm, max {:.1} mm ({} frames); under 10 cm from frame {settled} (s = {:.3} m) on",
        second - window_min_m,
        f.max_after * 1e3,
        f.rms_after * 1e3,
        loc.len() - from,
        f.rms_route * 1e3,
        f.max_route * 1e3,
        loc.len(),
        truth.get(settled).copied().unwrap_or(f64::NAN)
    );
    f
}

fn localise_network(camera: &str, cfg: &NavConfig) -> Figures {
    let tmp = tempfile::tempdir().unwrap();
    let ds = render("network", camera, &tmp.path().join("ds"));
    let truth = route_arcs(&ds.meta).unwrap_or_else(|e| panic!("{e}"));
    let map = tofpipe_sim::map::scene_map(&scene_path("network")).unwrap();
    let run = navigate_with_map(&ds, cfg, false, Some(&map)).unwrap();
    let loc = run.localisation.as_ref().expect("a run with a map localises");
    assert_eq!(loc.len(), ds.len());
    // localisation.json is what the run holds (to the last digit or two
    // of JSON's decimal numbers).
    let out = tmp.path().join("run");
    write_run(&out, &run, false).unwrap();
    let written: Vec<LocalisationFrame> = serde_json::from_str(&std::fs::read_to_string(out.join("localisation.json")).unwrap()).unwrap();
    assert_eq!(written.len(), loc.len());
    for (w, l) in written.iter().zip(loc) {
        assert!(w.index == l.index && w.run == l.run && w.hypotheses.len() == l.hypotheses.len(), "{w:?} vs {l:?}");
        assert!((w.arc_m - l.arc_m).abs() < 1e-12 && (w.std_m - l.std_m).abs() < 1e-12, "{w:?} vs {l:?}");
    }
    figures(loc, &truth, &map, cfg.localisation.window_min_m, camera)
}

#[test]
fn ideal_network_localises_within_10_cm_after_the_second_landmark() {
    let f = localise_network("ideal", &NavConfig::default());
    // 10 cm: the required bound.
    assert!(f.max_after < 0.10, "max error after the second landmark {} m (from frame {})", f.max_after, f.from);
}

#[test]
fn sr3000_network_localises_within_10_cm_after_the_second_landmark() {
    let cfg = NavConfig::load(&root().join("configs/nav_counts.toml")).unwrap();
    let f = localise_network("sr3000", &cfg);
    // 10 cm, as on ideal frames (measured 72 mm).
    assert!(f.max_after < 0.10, "max error after the second landmark {} m (from frame {})", f.max_after, f.from);
}

#[test]
fn a_frame_without_route_arc_m_is_named() {
    // dataset.json of an older tofpipe, without the key in frame 3: the
    // dataset still loads, and the test's truth names the frame.
    let scene = Scene::load(&scene_path("network")).unwrap();
    let net = Network::build(&scene).unwrap();
    let traj = tofpipe_sim::trajectory::trajectory(&scene, &net).unwrap();
    let frames: Vec<serde_json::Value> = (0..5)
        .map(|i| {
            let pose = traj.pose(i).unwrap();
            let mut truth = tofpipe_sim::truth::frame_truth(&net, &pose);
            truth.route_arc_m = traj.route_arc_m(i);
            serde_json::json!({
                "index": i,
                "time_s": pose.time_s,
                "file": format!("frames/{i:06}.exr"),
                "pose": tofpipe_core::dataset::Pose::from_glam(pose.position, pose.rotation),
                "truth": truth,
            })
        })
        .collect();
    let mut frames = frames;
    assert!(frames[3]["truth"].as_object_mut().unwrap().remove("route_arc_m").is_some());
    let cam = tofpipe_core::camera::CameraModel::centred(176, 144, 8e-3, 40e-6);
    let meta = serde_json::json!({
        "format": "tofpipe-dataset", "version": 1, "scene": "network.toml", "seed": 1, "generator": "old",
        "camera": tofpipe_core::dataset::CameraInfo::from_model("ideal", &cam, 20e6),
        "channels": ["range"], "labels": {}, "frames": frames,
    });
    let meta: DatasetMeta = serde_json::from_value(meta).expect("a dataset without route_arc_m still loads");
    // Frame 2: 0.2 s at 0.30 m/s from the route's start.
    assert!((meta.frames[2].truth.route_arc_m.unwrap() - 0.06).abs() < 1e-12);
    assert_eq!(meta.frames[3].truth.route_arc_m, None);
    let e = route_arcs(&meta).unwrap_err();
    assert!(e.starts_with("dataset.json frames[3] (frame 3): no truth.route_arc_m"), "{e}");
}
