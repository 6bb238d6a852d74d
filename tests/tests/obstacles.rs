//! Obstacles and paths (pipe-navigation paper sections 3.4 and 5.3) on
//! rendered frames of `scenes/obstacle_box.toml`, `obstacle_small.toml` and
//! `obstacle_blocking.toml`, against the truth in `dataset.json` (each
//! frame's `obstacles[].distance_m`) and the scene's own geometry.
//!
//! Each test prints the figures it measured (`cargo test -p tofpipe-tests
//! --test obstacles -- --nocapture`): per scene, the distance error of the
//! closest obstacle while the truth is beyond 0.7 m, the approach speed of
//! its track against the regression of the truth distances, the truth
//! distance from which every frame is `no_view`, and the ok / blocked /
//! no_view counts.

mod common;
use common::*;
use glam::DVec3;
use serde_json::Value;
use tofpipe_core::axisview::PipeBasis;
use tofpipe_core::config::NavConfig;
use tofpipe_core::dataset::Dataset;
use tofpipe_core::nav::{NavRun, navigate, write_run};
use tofpipe_core::path::PathStatus;
use tofpipe_core::track::regression_slope;
use tofpipe_sim::network::Network;
use tofpipe_sim::scene::Scene;

const SCENES: [&str; 3] = ["obstacle_box", "obstacle_small", "obstacle_blocking"];

fn render(scene: &str, camera: &str, dir: &std::path::Path, frames: Option<usize>) -> Dataset {
    let opts = tofpipe_sim::output::RenderOptions {
        scene: scene_path(scene),
        out: dir.to_path_buf(),
        camera: camera.into(),
        sets: Vec::new(),
        frames,
        seed: None,
        previews: false,
        cancel: None,
    };
    tofpipe_sim::output::render_dataset(&opts, &|_, _| {}).expect("renders");
    Dataset::open(dir).expect("dataset opens")
}

/// Whether world point `p` lies in the scene's free space, as the renderer
/// and the trajectory check it (`sim/src/trajectory.rs`): inside a pipe
/// run (`locate`) and inside no obstacle (`Obstacle::contains`).
fn free(net: &Network, p: DVec3) -> bool {
    tofpipe_sim::trajectory::locate(net, p, DVec3::X).is_some() && !net.obstacles.iter().any(|o| o.contains(p))
}

/// Offsets `(dx, dy)` from the base point that the robot with its
/// clearance must keep free ([`tofpipe_core::occupancy`]: the body `W x H`
/// on its base and the body grown by the clearance to the sides and above
/// from `c` over the ground), each rectangle shrunk by the grid
/// resolution on every side: the grid sees the world through 1 cm cells
/// (a point lands in a cell whose centre is up to half a cell away, and the
/// median moves an outline by up to a cell). Sampled every 1 cm over the
/// whole rectangle (an obstacle smaller than the robot could sit inside
/// it), edges and corners included.
fn envelope(cfg: &NavConfig) -> Vec<(f64, f64)> {
    let r = &cfg.robot;
    let res = cfg.axis_view.resolution_m;
    let (w, h, c) = (r.width_m / 2.0, r.height_m, r.clearance_m);
    let mut out = Vec::new();
    for (x0, x1, y0, y1) in [(-w, w, 0.0, h), (-w - c, w + c, c, h + c)] {
        let (x0, x1, y0, y1) = (x0 + res, x1 - res, y0 + res, y1 - res);
        let nx = ((x1 - x0) / 0.01).ceil() as usize;
        let ny = ((y1 - y0) / 0.01).ceil() as usize;
        for a in 0..=nx {
            for b in 0..=ny {
                out.push((x0 + (x1 - x0) * a as f64 / nx as f64, y0 + (y1 - y0) * b as f64 / ny as f64));
            }
        }
    }
    out
}

/// The figures of one scene on one camera.
#[derive(Debug, Default)]
struct Figures {
    /// Frames with the truth beyond 0.7 m, and those with an obstacle.
    beyond: usize,
    found: usize,
    /// Closest obstacle minus truth (m), frames beyond 0.7 m with one.
    errors: Vec<f64>,
    /// (track speed, truth speed) of the track of the closest obstacles.
    speed: Option<(f64, f64)>,
    track_frames: usize,
    /// Truth distance of the first frame from which all are `no_view`, and
    /// of the first `no_view` frame.
    no_view_from: Option<f64>,
    first_no_view: Option<f64>,
    ok: usize,
    blocked: usize,
    no_view: usize,
    /// Blocked frames with the truth beyond the planning distance, and ok
    /// frames with the truth within it (the obstacle in reach).
    blocked_far: usize,
    ok_near: usize,
    /// Path points checked against the scene, and the failures.
    checked: usize,
    collisions: Vec<String>,
}

impl Figures {
    fn error_stats(&self) -> (f64, f64) {
        let mut e: Vec<f64> = self.errors.iter().map(|e| e.abs()).collect();
        e.sort_by(f64::total_cmp);
        if e.is_empty() { (f64::NAN, f64::NAN) } else { (e[e.len() / 2], e[e.len() - 1]) }
    }

    fn print(&self, scene: &str, camera: &str) {
        let (med, max) = self.error_stats();
        let speed = self.speed.map_or("none".into(), |(v, t)| format!("{v:.4} vs truth {t:.4} m/s ({:+.2} %)", 100.0 * (v - t) / t));
        eprintln!(
            "{scene} [{camera}]: found in {}/{} frames beyond 0.7 m; |error| median {:.1} mm, max {:.1} mm; \
             speed {speed} over {} frames; no_view from truth {} (first at {}); ok {} / blocked {} / no_view {} \
             (blocked beyond planning distance {}, ok within it {}); {} path points checked, {} in collision",
            self.found,
            self.beyond,
            1e3 * med,
            1e3 * max,
            self.track_frames,
            self.no_view_from.map_or("never".into(), |d| format!("{d:.2} m")),
            self.first_no_view.map_or("none".into(), |d| format!("{d:.2} m")),
            self.ok,
            self.blocked,
            self.no_view,
            self.blocked_far,
            self.ok_near,
            self.checked,
            self.collisions.len()
        );
        for c in self.collisions.iter().take(5) {
            eprintln!("  {c}");
        }
    }
}

fn measure(scene: &str, ds: &Dataset, run: &NavRun, cfg: &NavConfig) -> Figures {
    let net = Network::build(&Scene::load(&scene_path(scene)).expect("scene")).expect("network");
    let frames = &ds.meta.frames;
    let truth: Vec<Option<f64>> =
        frames.iter().map(|f| f.truth.obstacles.iter().find(|o| o.id == "obstacle").map(|o| o.distance_m)).collect();
    let mut fig = Figures::default();
    let mut ids: Vec<usize> = Vec::new();
    for (i, det) in run.obstacles.iter().enumerate() {
        assert_eq!(det.index, frames[i].index);
        let Some(d) = truth[i] else { continue };
        if d > 0.7 {
            fig.beyond += 1;
            if let Some(o) = det.obstacles.first() {
                fig.found += 1;
                fig.errors.push(o.distance_m - d);
                ids.push(o.track_id);
            }
        }
    }
    // The track most of the closest obstacles beyond 0.7 m belong to.
    ids.sort_unstable();
    let id = ids.chunk_by(|a, b| a == b).max_by_key(|c| c.len()).map(|c| c[0]);
    if let Some(t) = id.and_then(|id| run.obstacle_tracks.iter().find(|t| t.track_id == id)) {
        let pts: Vec<(f64, f64)> = t
            .frames
            .iter()
            .filter_map(|p| {
                let i = frames.iter().position(|f| f.index == p.index)?;
                truth[i].map(|d| (frames[i].time_s, d))
            })
            .collect();
        let v_truth = -regression_slope(pts.iter().copied()).unwrap_or(f64::NAN);
        fig.speed = t.speed_mps.map(|v| (v, v_truth));
        fig.track_frames = t.frames.len();
    }
    // no_view from: the first frame after which every frame is no_view.
    let last_view = run.paths.iter().rposition(|p| p.status != PathStatus::NoView);
    let first_blind = last_view.map_or(0, |i| i + 1);
    fig.no_view_from = truth.get(first_blind).copied().flatten();
    fig.first_no_view = run.paths.iter().position(|p| p.status == PathStatus::NoView).and_then(|i| truth[i]);
    let env = envelope(cfg);
    for (i, p) in run.paths.iter().enumerate() {
        let near = truth[i].is_some_and(|d| d < cfg.path.planning_distance_m);
        match p.status {
            PathStatus::Ok => {
                fig.ok += 1;
                fig.ok_near += near as usize;
            }
            PathStatus::Blocked => {
                fig.blocked += 1;
                fig.blocked_far += !near as usize;
            }
            PathStatus::NoView => fig.no_view += 1,
        }
        if p.status != PathStatus::Ok {
            continue;
        }
        let model = run.detections[i].model.as_ref().expect("an ok path has a model").model();
        let basis = PipeBasis::of(&model.axis);
        let pose = frames[i].pose;
        assert_eq!(p.path_pipe.len(), cfg.path.slices());
        for (q, c) in p.path_pipe.iter().zip(&p.path_camera) {
            // path_camera is path_pipe in the camera frame.
            assert!((basis.to_camera(q[0], q[1], q[2]) - DVec3::from_array(*c)).length() < 1e-9);
            for &(dx, dy) in &env {
                let cam = basis.to_camera(q[0] + dx, q[1] + dy, q[2]);
                let world = pose.position() + pose.rotation() * cam;
                fig.checked += 1;
                if !free(&net, world) {
                    fig.collisions.push(format!("frame {} point {q:?} offset ({dx:.3}, {dy:.3}): world {world}", p.index));
                }
            }
        }
    }
    fig
}

fn run_scene(scene: &str, camera: &str, cfg: &NavConfig, dir: &std::path::Path) -> (Dataset, NavRun, Figures) {
    let ds = render(scene, camera, dir, None);
    let run = navigate(&ds, cfg, false).expect("navigates");
    let fig = measure(scene, &ds, &run, cfg);
    fig.print(scene, camera);
    (ds, run, fig)
}

#[test]
fn ideal_obstacles_distance_speed_blocking_and_free_paths() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = NavConfig::default();
    for scene in SCENES {
        let (_, _, fig) = run_scene(scene, "ideal", &cfg, &tmp.path().join(scene));
        // The obstacle, the small one too, is found while it is beyond 0.7
        // m (the paper's section 5.3 lost its obstacles at 0.6-0.7 m) in at
        // least 95 % of the frames (the detection rate the landmarks are
        // held to): at 2.5 m the 8 cm box spans 6 pixels, 5 of them above
        // the 2 cm wall margin, right at the 5 cm size threshold. Its
        // distance lies within 3 cm of the truth (the tolerance):
        // ideal frames carry no range noise, so the error is the view's.
        assert!(fig.beyond >= 50, "{scene}: {} frames beyond 0.7 m", fig.beyond);
        assert!(fig.found as f64 >= 0.95 * fig.beyond as f64, "{scene}: found in {} of {} frames", fig.found, fig.beyond);
        let (_, max) = fig.error_stats();
        assert!(max <= 0.03, "{scene}: distance error up to {max} m");
        // Approach speed within 5 % of the truth's (the tolerance).
        let (v, t) = fig.speed.expect("a track with a speed");
        assert!(((v - t) / t).abs() <= 0.05, "{scene}: speed {v} vs truth {t}");
        // Every ok path keeps the robot and its clearance in free space.
        assert!(fig.collisions.is_empty(), "{scene}: {:?}", &fig.collisions[..fig.collisions.len().min(5)]);
        assert!(fig.ok > 0, "{scene}: no ok path to check");
        // Beyond the planning distance nothing blocks the way.
        assert_eq!(fig.blocked_far, 0, "{scene}");
        if scene == "obstacle_blocking" {
            // The plate fills the pipe: blocked whenever it is in reach and
            // in view.
            assert_eq!(fig.ok_near, 0, "{scene}: a path through the plate");
            assert!(fig.blocked >= 30, "{scene}: {} blocked frames", fig.blocked);
        }
    }
}

#[test]
fn sr3000_obstacles_figures() {
    // The same figures on sr3000 frames (amplitude in raw counts:
    // configs/nav_counts.toml). Printed; asserted is only what must hold on
    // any camera: paths that are ok keep the robot in free space.
    let tmp = tempfile::tempdir().unwrap();
    let cfg = NavConfig::load(&root().join("configs/nav_counts.toml")).expect("config");
    for scene in SCENES {
        let (_, _, fig) = run_scene(scene, "sr3000", &cfg, &tmp.path().join(scene));
        assert!(fig.collisions.is_empty(), "{scene}: {:?}", &fig.collisions[..fig.collisions.len().min(5)]);
    }
}

/// `write_run` writes `obstacles.json`, `obstacle_tracks.json` and
/// `paths.json` of the documented shape (core/NAV.md, "Obstacles and
/// paths"), and with `debug` one along-axis view PNG per frame.
#[test]
fn run_files_have_the_documented_shape() {
    let tmp = tempfile::tempdir().unwrap();
    let ds = render("obstacle_blocking", "ideal", &tmp.path().join("data"), Some(6));
    let run = navigate(&ds, &NavConfig::default(), true).unwrap();
    let out = tmp.path().join("run");
    write_run(&out, &run, true).unwrap();
    let read = |name: &str| -> Value { serde_json::from_slice(&std::fs::read(out.join(name)).expect(name)).expect("JSON") };
    let obstacles = read("obstacles.json");
    let obstacles = obstacles.as_array().expect("array");
    assert_eq!(obstacles.len(), 6);
    for (f, m) in obstacles.iter().zip(&ds.meta.frames) {
        assert_eq!(f["index"].as_u64(), Some(m.index as u64));
        assert!((f["time_s"].as_f64().unwrap() - m.time_s).abs() < 1e-12);
        let list = f["obstacles"].as_array().expect("obstacles");
        // The plate 2.5 m ahead and nothing nearer.
        assert!(!list.is_empty());
        for o in list {
            let keys: Vec<&str> = o.as_object().unwrap().keys().map(|k| k.as_str()).collect();
            assert_eq!(keys.len(), 6, "{o}");
            for k in ["distance_m", "x_m", "y_m", "width_m", "height_m"] {
                assert!(o[k].as_f64().is_some_and(f64::is_finite), "{k} in {o}");
            }
            assert!(o["track_id"].as_u64().is_some());
        }
    }
    let tracks = read("obstacle_tracks.json");
    let tracks = tracks.as_array().expect("array");
    assert!(tracks.iter().any(|t| t["frames"].as_array().is_some_and(|f| f.len() == 6)), "{tracks:?}");
    let paths = read("paths.json");
    let paths = paths.as_array().expect("array");
    assert_eq!(paths.len(), 6);
    for p in paths {
        let status = p["status"].as_str().expect("status");
        assert!(["ok", "blocked", "no_view"].contains(&status), "{status}");
        for key in ["path_pipe", "path_camera"] {
            let pts = p[key].as_array().expect(key);
            assert_eq!(pts.is_empty(), status != "ok");
            assert!(pts.iter().all(|q| q.as_array().is_some_and(|q| q.len() == 3 && q.iter().all(|v| v.is_f64()))));
        }
    }
    let pngs = std::fs::read_dir(out.join("axis_view")).unwrap().count();
    assert_eq!(pngs, 6);
    let img = image_size(&out.join("axis_view").join(format!("{:06}.png", ds.meta.frames[0].index)));
    // 61 cells of 1 cm across +-0.30 m, 4 pixels each.
    assert_eq!(img, (244, 244));
}

/// Width and height of a PNG from its IHDR chunk.
fn image_size(path: &std::path::Path) -> (u32, u32) {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[1..4], b"PNG");
    let be = |o: usize| u32::from_be_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]]);
    (be(16), be(20))
}
