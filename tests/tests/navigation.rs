//! The navigation library on rendered `ideal` frames, checked against the
//! truth the renderer writes into `dataset.json`.
//!
//! Each test prints the figures it measured (`cargo test -p tofpipe-tests
//! --test navigation -- --nocapture`).

mod common;
use common::*;
use serde_json::Value;
use std::f64::consts::PI;
use tofpipe_core::config::NavConfig;
use tofpipe_core::dataset::Dataset;
use tofpipe_core::nav::{NavRun, navigate_dataset, write_run};
use tofpipe_core::track::{Side, angle_diff, regression_slope};

fn render(scene: &str, dir: &std::path::Path, frames: Option<usize>, seed: Option<u64>) -> Dataset {
    render_path(&scene_path(scene), dir, frames, seed)
}

fn render_path(scene: &std::path::Path, dir: &std::path::Path, frames: Option<usize>, seed: Option<u64>) -> Dataset {
    render_camera(scene, dir, frames, seed, "ideal")
}

fn render_camera(scene: &std::path::Path, dir: &std::path::Path, frames: Option<usize>, seed: Option<u64>, camera: &str) -> Dataset {
    render_with(scene, dir, frames, seed, camera, &[])
}

fn render_with(
    scene: &std::path::Path,
    dir: &std::path::Path,
    frames: Option<usize>,
    seed: Option<u64>,
    camera: &str,
    sets: &[&str],
) -> Dataset {
    let opts = tofpipe_sim::output::RenderOptions {
        scene: scene.to_path_buf(),
        out: dir.to_path_buf(),
        camera: camera.into(),
        sets: sets.iter().map(|s| s.to_string()).collect(),
        frames,
        seed,
        previews: false,
        cancel: None,
    };
    tofpipe_sim::output::render_dataset(&opts, &|_, _| {}).expect("renders");
    Dataset::open(dir).expect("dataset opens")
}

/// The navigator with both models fitted on every frame, so that the cone
/// and the cylinder can both be compared with the truth.
fn both_models() -> NavConfig {
    let mut cfg = NavConfig::default();
    cfg.fit.always_fit_both = true;
    cfg
}

#[test]
fn straight_pipe_fit_matches_the_truth_axis() {
    let tmp = tempfile::tempdir().unwrap();
    let ds = render("straight", &tmp.path().join("on_axis"), None, None);
    check_straight(&ds);
}

/// The same with the camera 4 cm right and 3 cm up of the axis, yawed 4 and
/// pitched 3 degrees: the first frame's fit starts on the camera axis, off
/// the truth, and must find it.
#[test]
fn straight_pipe_fit_finds_an_axis_off_the_camera_axis() {
    let tmp = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(scene_path("straight")).unwrap().replace(
        "end_m = 0.0          # one pose",
        "end_m = 0.2\n[trajectory.mount]\noffset_m = [0.04, -0.03]\nyaw_deg = 4.0\npitch_deg = -3.0",
    );
    let scene = tmp.path().join("straight_offset.toml");
    std::fs::write(&scene, text).unwrap();
    let ds = render_path(&scene, &tmp.path().join("ds"), None, None);
    assert_eq!(ds.len(), 7);
    check_straight(&ds);
}

fn check_straight(ds: &Dataset) {
    let run = navigate_dataset(ds, &both_models()).unwrap();
    assert!(!run.detections.is_empty());
    for (det, meta) in run.detections.iter().zip(&ds.meta.frames) {
        let truth = meta.truth.pipe_axis.expect("straight.toml has a truth axis");
        let model = det.model.as_ref().unwrap_or_else(|| panic!("frame {}: {:?}", det.index, det.fit_failure));
        let cone = det.cone.as_ref().expect("cone fitted");
        let cyl = det.cylinder.as_ref().expect("cylinder fitted");
        for (name, m) in [("used", model), ("cone", cone), ("cylinder", cyl)] {
            // Axis points at z = 0 and z = 1 m within 1 cm, the axis
            // direction within 1 degree and the radius within 5 mm: the
            // issue's figures.
            let d0 = ((m.x0 - truth.x0).powi(2) + (m.y0 - truth.y0).powi(2)).sqrt();
            let d1 = ((m.x1 - truth.x1).powi(2) + (m.y1 - truth.y1).powi(2)).sqrt();
            let u = glam::DVec3::new(m.x1 - m.x0, m.y1 - m.y0, 1.0).normalize();
            let v = glam::DVec3::new(truth.x1 - truth.x0, truth.y1 - truth.y0, 1.0).normalize();
            let angle = u.dot(v).clamp(-1.0, 1.0).acos().to_degrees();
            let dr = (m.r - truth.r).abs();
            eprintln!(
                "straight frame {} {name}: axis offsets {:.2e} m / {:.2e} m, tilt {:.2e} deg, \
                 r error {:.2e} m, steepness {:.2e}, cost {:.3e} over {} points",
                det.index, d0, d1, angle, dr, m.steepness, m.cost, m.points
            );
            assert!(d0 <= 0.01 && d1 <= 0.01, "{name}: axis offsets {d0} {d1}");
            assert!(angle <= 1.0, "{name}: axis tilt {angle} deg");
            assert!(dr <= 0.005, "{name}: radius {} vs {}", m.r, truth.r);
        }
        // The cone comes out a cylinder. Ideal frames carry no range noise
        // beyond f32 rounding (the fit's residual is ~1e-7 m RMS), so the
        // only "noise" in the steepness is the simplex's convergence
        // tolerance, `fit.tolerance_m` = 3e-4 per parameter. Bound: ten
        // times that, 3e-3, i.e. a radius change of at most 4.5 mm over the
        // 1.5 m fitting range, within the 5 mm radius tolerance.
        let tol = NavConfig::default().fit.tolerance_m;
        assert!(cone.steepness.abs() <= 10.0 * tol, "steepness {}", cone.steepness);
        // And the extra parameter buys nothing: the cone's cost is not
        // below the cylinder's by more than rounding (both ~1e-10 m^2).
        assert!(cyl.cost - cone.cost <= 1e-6, "cone {} cylinder {}", cone.cost, cyl.cost);
    }
}

/// One truth opening of a scene: its id, theta and per-frame distance.
struct Opening {
    id: String,
    theta: f64,
    distance: Vec<Option<f64>>,
}

fn openings(ds: &Dataset) -> Vec<Opening> {
    let mut out: Vec<Opening> = Vec::new();
    for (i, f) in ds.meta.frames.iter().enumerate() {
        for l in &f.truth.landmarks {
            let k = match out.iter().position(|o| o.id == l.id) {
                Some(k) => k,
                None => {
                    out.push(Opening { id: l.id.clone(), theta: l.theta_rad, distance: vec![None; ds.len()] });
                    out.len() - 1
                }
            };
            out[k].distance[i] = Some(l.distance_m);
        }
    }
    out
}

/// What a junction run must reach on one camera.
struct Bounds {
    camera: &'static str,
    /// `--set` overrides of the camera profile.
    sets: &'static [&'static str],
    /// Smallest share of the 0.7-1.5 m frames with a detection.
    detection: f64,
    /// Largest range error of any detection, and of the median (m).
    max_error_m: f64,
    median_error_m: f64,
    /// Largest relative speed error.
    speed: f64,
    /// Navigate with the stage-2 range calibration fitted on
    /// `calibration_wall.toml` rendered with the same camera.
    calibrated: bool,
}

/// Ideal frames: detection in every frame but rounding (95 %), 3 cm range
/// error (the issue's), speed within 1 % (the issue's, after the edge
/// estimate stopped biasing the distance short by half a pixel
/// footprint).
const IDEAL: Bounds =
    Bounds { camera: "ideal", sets: &[], detection: 0.95, max_error_m: 0.03, median_error_m: 0.01, speed: 0.01, calibrated: false };

/// SR3000 frames (multipath, PSF, noise, fixed pattern, wiggling): the
/// figures this library reaches (README, "Landmarks through the SR3000
/// model" in core/NAV.md), each bound a margin above what it measured
/// (y / t left / t right: detection 100 / 100 / 93 %, median error 4.6 /
/// 4.1 / 3.6 cm, speed +8.2 / -12.4 / -0.4 %), so that a change that loses
/// ground fails: detection the issue's 90 %, errors and speed about a
/// third above. The issue's 3 cm and 10 % are not met: the camera unit's
/// fixed pattern (core/NAV.md).
const SR3000: Bounds =
    Bounds { camera: "sr3000", sets: &[], detection: 0.90, max_error_m: 0.15, median_error_m: 0.06, speed: 0.16, calibrated: false };

/// SR3000 frames from a unit whose fixed pattern has been calibrated out
/// (`sensor.fpn.enabled=false`): the fixed pattern is what keeps the
/// uncalibrated figures from the issue's targets (core/NAV.md). Measured on
/// the T junction: detection 27/27 on each opening, median error 9.4 /
/// 9.7 mm, worst 27 mm, speed -4.8 / -5.4 %; bounds: the issue's 90 %,
/// 3 cm and 10 %, and 5 cm at worst.
const SR3000_CALIBRATED: Bounds = Bounds {
    camera: "sr3000",
    sets: &["sensor.fpn.enabled=false"],
    detection: 0.90,
    max_error_m: 0.05,
    median_error_m: 0.03,
    speed: 0.10,
    calibrated: false,
};

/// SR3000 frames navigated with the grasping paper's stage-2 range
/// calibration (`tofpipe calibrate --stage 2`: per pixel `c = m d + o`,
/// fitted on `calibration_wall.toml`, a grey wall at 0.50-1.25 m, rendered
/// with the same camera unit), as the camera would be used. Measured: T
/// left / right 25/27 and 27/27, median 18 / 17 mm, speed -5.3 / -5.0 %;
/// y junction 27/27, 20 mm, -5.2 %. Bounds: the issue's 90 %, 3 cm and
/// 10 %, and 6 cm at worst (measured 45 mm).
const SR3000_STAGE2: Bounds =
    Bounds { camera: "sr3000", sets: &[], detection: 0.90, max_error_m: 0.06, median_error_m: 0.03, speed: 0.10, calibrated: true };

/// Renders `calibration_wall.toml` with `camera` into `dir/cal` and fits
/// the stage-2 calibration on it, as `tofpipe calibrate --stage 2` does.
fn stage2_calibration(dir: &std::path::Path, camera: &str) -> tofpipe_core::calibration::RangeCalibration {
    use tofpipe_core::frame::channels;
    let ds = render_with(&scene_path("calibration_wall"), &dir.join("cal"), None, None, camera, &[]);
    let views: Vec<(Vec<f32>, Vec<f32>)> = (0..ds.len())
        .map(|i| {
            let f = ds.frame(i).unwrap();
            (f.channel(channels::RANGE).unwrap().to_vec(), f.channel(channels::GT_RANGE).unwrap().to_vec())
        })
        .collect();
    let cam = ds.camera();
    let cal = tofpipe_core::calibration::RangeCalibration::fit(
        views.iter().map(|(m, t)| (m.as_slice(), t.as_slice())),
        cam.width,
        cam.height,
        ds.meta.camera.ambiguity_range_m,
        "calibration_wall",
    )
    .unwrap();
    eprintln!(
        "stage-2 calibration on {} poses: rms {:.1} mm before, {:.1} mm after",
        cal.poses,
        1e3 * cal.rms_before_m,
        1e3 * cal.rms_after_m
    );
    // The fit must take out most of the wall's range error (fixed pattern,
    // wiggling): under a quarter of it left.
    assert!(cal.rms_after_m < 0.25 * cal.rms_before_m, "{} -> {}", cal.rms_before_m, cal.rms_after_m);
    cal
}

fn check_junction(scene: &str, expected_openings: usize, b: &Bounds) {
    let tmp = tempfile::tempdir().unwrap();
    let ds = render_with(&scene_path(scene), tmp.path(), None, None, b.camera, b.sets);
    // A profile that reports counts (sr3000) is navigated with the paper's
    // raw-count gates by default, the ideal profile with its own scaling.
    assert_eq!(ds.reports_counts(), b.camera != "ideal", "{}", b.camera);
    let cfg = tofpipe_core::recording::FrameSource::default_config(&ds);
    assert_eq!(cfg, if b.camera == "ideal" { NavConfig::default() } else { NavConfig::counts() });
    let run: NavRun = if b.calibrated {
        let cal = stage2_calibration(tmp.path(), b.camera);
        tofpipe_core::nav::navigate_calibrated(&ds, &cfg, false, None, Some(&cal)).unwrap()
    } else {
        navigate_dataset(&ds, &cfg).unwrap()
    };
    let ops = openings(&ds);
    assert_eq!(ops.len(), expected_openings, "{scene}: truth openings");
    // Detections are matched to openings by side, so the test needs the
    // openings on different sides.
    let sides: Vec<Side> = ops.iter().map(|o| Side::of_theta(o.theta)).collect();
    for (a, sa) in sides.iter().enumerate() {
        assert!(sides[a + 1..].iter().all(|sb| sb != sa), "{scene}: two openings on one side");
    }
    let confirmed: Vec<_> = run.tracks.iter().filter(|t| t.confirmed).collect();
    for (o, &side) in ops.iter().zip(&sides) {
        // Detection rate and range error in the issue's 0.7-1.5 m window.
        let mut window = 0usize;
        let mut found = 0usize;
        let mut worst = 0.0f64;
        let mut errors = Vec::new();
        for (i, det) in run.detections.iter().enumerate() {
            let Some(d) = o.distance[i] else { continue };
            if !(0.7..=1.5).contains(&d) {
                continue;
            }
            window += 1;
            let mine: Vec<_> = det.landmarks.iter().filter(|l| Side::of_theta(l.theta_rad) == side).collect();
            // One opening per side, so at most one detection on its side.
            assert!(mine.len() <= 1, "{scene} frame {i}: {} detections on {side:?}", mine.len());
            if let Some(l) = mine.first() {
                found += 1;
                let e = l.distance_m - d;
                worst = worst.max(e.abs());
                errors.push(e.abs());
                assert!(e.abs() <= b.max_error_m, "{scene} {} frame {i} {}: distance {} vs truth {d}", b.camera, o.id, l.distance_m);
            }
        }
        errors.sort_by(f64::total_cmp);
        let median = errors.get(errors.len() / 2).copied().unwrap_or(f64::NAN);
        assert!(window >= 10, "{scene} {}: only {window} frames in 0.7-1.5 m", o.id);
        let rate = found as f64 / window as f64;
        assert!(rate >= b.detection, "{scene} {} {}: detected in {found} of {window} frames", b.camera, o.id);
        assert!(median <= b.median_error_m, "{scene} {} {}: median range error {median}", b.camera, o.id);

        // Exactly one confirmed track on the opening's side.
        let tracks: Vec<_> = confirmed.iter().filter(|t| t.side == side).collect();
        assert_eq!(tracks.len(), 1, "{scene} {}: confirmed tracks {:#?}", o.id, run.tracks);
        let t = tracks[0];
        // Its detections all belong to this opening (theta on its side,
        // within the 23 degree gate of the opening's truth theta).
        for p in &t.frames {
            let da = angle_diff(p.theta_rad, o.theta).abs();
            assert!(da <= 23f64.to_radians(), "{scene} {}: frame {} theta {}", o.id, p.index, p.theta_rad);
        }
        // Approach speed: the truth is the regression of the truth
        // distances on time over the same frames (no figure hard-coded);
        // within 5 %, the issue's tolerance.
        let frames = &ds.meta.frames;
        let truth_pts: Vec<(f64, f64)> = t
            .frames
            .iter()
            .filter_map(|p| {
                let i = frames.iter().position(|m| m.index == p.index)?;
                o.distance[i].map(|d| (frames[i].time_s, d))
            })
            .collect();
        assert_eq!(truth_pts.len(), t.frames.len());
        let v_truth = -regression_slope(truth_pts.iter().copied()).expect("truth speed");
        let v = t.speed_mps.expect("track speed");
        let rel = (v - v_truth) / v_truth;
        eprintln!(
            "{scene} {} {:?} {} ({side:?}): detected in {found}/{window} frames at 0.7-1.5 m ({:.1} %), \
             range error median {:.1} mm, worst {:.1} mm; track {} over {} frames ({}..{}); speed {v:.4} m/s vs truth \
             {v_truth:.4} m/s ({:+.2} %)",
            b.camera,
            b.sets,
            o.id,
            100.0 * rate,
            1000.0 * median,
            1000.0 * worst,
            t.track_id,
            t.frames.len(),
            t.frames[0].index,
            t.frames.last().unwrap().index,
            100.0 * rel
        );
        assert!(rel.abs() <= b.speed, "{scene} {} {}: speed {v} vs truth {v_truth}", b.camera, o.id);
    }
    // And no confirmed track that is not one of the openings.
    assert_eq!(confirmed.len(), ops.len(), "{scene}: confirmed tracks {:#?}", confirmed);
}

#[test]
fn y_junction_one_track_detection_rate_range_and_speed() {
    check_junction("y_junction", 1, &IDEAL);
}

#[test]
fn t_junction_one_track_per_opening_detection_rate_range_and_speed() {
    check_junction("t_junction", 2, &IDEAL);
}

#[test]
fn y_junction_landmarks_through_the_sr3000_model() {
    check_junction("y_junction", 1, &SR3000);
}

#[test]
fn t_junction_landmarks_through_the_sr3000_model() {
    check_junction("t_junction", 2, &SR3000);
}

#[test]
fn y_junction_landmarks_through_the_sr3000_model_after_stage_2_calibration() {
    check_junction("y_junction", 1, &SR3000_STAGE2);
}

#[test]
fn t_junction_landmarks_through_the_sr3000_model_after_stage_2_calibration() {
    check_junction("t_junction", 2, &SR3000_STAGE2);
}

#[test]
fn t_junction_landmarks_through_a_calibrated_sr3000() {
    check_junction("t_junction", 2, &SR3000_CALIBRATED);
}

fn number(v: &Value, key: &str, ctx: &str) -> f64 {
    v.get(key).and_then(Value::as_f64).unwrap_or_else(|| panic!("{ctx}: {key} is not a number in {v}"))
}

fn integer(v: &Value, key: &str, ctx: &str) -> u64 {
    v.get(key).and_then(Value::as_u64).unwrap_or_else(|| panic!("{ctx}: {key} is not an integer in {v}"))
}

/// `tofpipe navigate` (`eval/src/navigate.rs`: default config,
/// `navigate_dataset`, `write_run`) writes JSON of the issue's shape.
#[test]
fn navigate_output_has_the_issues_shape() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    // Seeded; 40 frames: the T junction's openings are landmarks from
    // frame 30 on (1.6 m, `landmarks.max_distance_m`), enough for
    // confirmed tracks.
    let ds = render("t_junction", &data, Some(40), Some(11));
    let run = navigate_dataset(&ds, &NavConfig::default()).unwrap();
    let out = tmp.path().join("run");
    write_run(&out, &run, false).unwrap();

    let read = |name: &str| -> Value { serde_json::from_slice(&std::fs::read(out.join(name)).expect(name)).expect("valid JSON") };
    let det = read("detections.json");
    let det = det.as_array().expect("detections.json is an array");
    assert_eq!(det.len(), ds.len());
    let mut landmarks = 0;
    for (i, f) in det.iter().enumerate() {
        let ctx = format!("detections[{i}]");
        assert_eq!(integer(f, "index", &ctx), ds.meta.frames[i].index as u64);
        assert!((number(f, "time_s", &ctx) - ds.meta.frames[i].time_s).abs() < 1e-9);
        let m = f.get("model").unwrap_or_else(|| panic!("{ctx}: no model"));
        let m = m.as_object().unwrap_or_else(|| panic!("{ctx}: ideal frames fit, model {m}"));
        let kind = m["kind"].as_str().expect("kind");
        assert!(kind == "cone" || kind == "cylinder", "{ctx}: kind {kind}");
        let mv = Value::Object(m.clone());
        for p in ["x0", "y0", "x1", "y1", "r", "steepness", "cost"] {
            number(&mv, p, &ctx);
        }
        if kind == "cylinder" {
            assert_eq!(number(&mv, "steepness", &ctx), 0.0);
        }
        for l in f["landmarks"].as_array().expect("landmarks array") {
            landmarks += 1;
            for k in ["distance_m", "theta_rad", "r_m", "area_m2"] {
                assert!(number(l, k, &ctx).is_finite());
            }
            let th = number(l, "theta_rad", &ctx);
            assert!((0.0..2.0 * PI).contains(&th), "{ctx}: theta {th}");
            assert!(integer(l, "pixels", &ctx) >= 20);
        }
    }
    assert!(landmarks > 0);

    let tracks = read("tracks.json");
    let tracks = tracks.as_array().expect("tracks.json is an array");
    assert!(tracks.iter().filter(|t| t["confirmed"] == Value::Bool(true)).count() == 2, "{tracks:?}");
    for (k, t) in tracks.iter().enumerate() {
        let ctx = format!("tracks[{k}]");
        integer(t, "track_id", &ctx);
        let side = t["side"].as_str().expect("side");
        assert!(side == "left" || side == "right", "{ctx}: side {side}");
        assert!(t["confirmed"].is_boolean());
        let frames = t["frames"].as_array().expect("frames array");
        assert!(!frames.is_empty());
        for p in frames {
            integer(p, "index", &ctx);
            for key in ["time_s", "distance_m", "theta_rad"] {
                number(p, key, &ctx);
            }
        }
        // A speed needs two detections at distinct times; null otherwise.
        let s = &t["speed_mps"];
        assert!(s.is_f64() || (s.is_null() && frames.len() < 2), "{ctx}: speed {s}");
    }
}

/// The pipe-navigation paper Figure 8: on the camera's own frames the cone fits the pipe far
/// better than the cylinder, while on exact geometry its extra parameter
/// buys nothing. Measured as the relative drop of the M-SAC cost from the
/// cylinder to the cone on `straight.toml`, 4 noise draws of sr3000 against
/// the ideal frame.
#[test]
fn cone_is_steeper_and_cheaper_on_sr3000_frames_than_on_ideal_frames() {
    let tmp = tempfile::tempdir().unwrap();
    let gain = |camera: &str, frames: usize, cfg: &NavConfig| -> Vec<(f64, f64)> {
        let opts = tofpipe_sim::output::RenderOptions {
            scene: scene_path("straight"),
            out: tmp.path().join(camera),
            camera: camera.into(),
            sets: Vec::new(),
            frames: Some(frames),
            seed: Some(3),
            previews: false,
            cancel: None,
        };
        tofpipe_sim::output::render_dataset(&opts, &|_, _| {}).expect("renders");
        let ds = Dataset::open(&tmp.path().join(camera)).unwrap();
        let run = navigate_dataset(&ds, cfg).unwrap();
        run.detections
            .iter()
            .map(|d| {
                let (cyl, cone) = (d.cylinder.as_ref().expect("cylinder"), d.cone.as_ref().expect("cone"));
                (cyl.cost - cone.cost) / cyl.cost
            })
            .zip(run.detections.iter().map(|d| d.cone.as_ref().map_or(f64::NAN, |c| c.steepness)))
            .collect()
    };
    let ideal = gain("ideal", 1, &both_models());
    let mut counts = both_models();
    counts.gating.amplitude_per_count = 1.0; // sr3000 frames are in counts
    let sr = gain("sr3000", 4, &counts);
    eprintln!("(relative cost drop cylinder -> cone, cone steepness): ideal {ideal:?}, sr3000 {sr:?}");
    // Ideal: both models are exact; the costs are rounding (~1e-10 m^2) and
    // the steepness is the simplex's tolerance at most (3e-4).
    assert!(ideal.iter().all(|&(g, k)| g.abs() < 0.01 && k.abs() < 1e-3), "{ideal:?}");
    // sr3000: the cone's steepness is non-zero on every draw, beyond 1e-3
    // (over three times the simplex tolerance, 3e-4) and of one sign
    // (narrowing with range), and it lowers the cost on every draw where on
    // ideal frames it lowers nothing. The drop is small (a few tenths of a
    // percent, the range noise dominating the cost) because the simulated
    // cone is weak with the profile's assumed PSF weights; the pipe-navigation paper saw a
    // clear gain on the real camera (README, "Navigation library").
    assert!(sr.iter().all(|&(g, k)| g > 1e-3 && k < -1e-3), "{sr:?}");
}
