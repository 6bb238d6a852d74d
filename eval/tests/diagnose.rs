//! `tofpipe diagnose` proved by hiding an effect: each case renders a
//! small "measured" dataset of `t_junction.toml` (16 frames along its
//! route, 88 x 72 pixels of the sr3000 geometry at the same field of view)
//! with one hidden defect, drawn by seed from the library with a parameter
//! from a realistic range, on top of the starting profile; strips every
//! channel but `range` and `amplitude` and every frame's truth; and hands
//! `diagnose` only the frames and the twin (the dataset's scene and poses).
//!
//! Required per case: the hidden cause ranked first, its main parameter
//! within 20 %, the held-out residual rms at least halved. Seeds per
//! cause: `TOFPIPE_DIAGNOSE_SEEDS` (default 2; the full set is 10:
//! `TOFPIPE_DIAGNOSE_SEEDS=10 cargo test --release -p tofpipe-eval --test
//! diagnose -- --nocapture`).
//!
//! The starting profile of the tests is sr3000 at 88 x 72 with multipath
//! off, except in the multipath cases: a multipath render of 16 frames
//! costs 2 s against 0.3 s without, and each case renders the twin several
//! times. The clean case is run with multipath on as well.

use rand::{Rng, SeedableRng};
use std::path::{Path, PathBuf};
use tofpipe_core::frame::Frame;
use tofpipe_eval::diagnose::{self, Diagnosis, Holdout, Options};
use tofpipe_sim::output::{RenderOptions, render_dataset};

const SMALL: [&str; 3] = ["optics.width=88", "optics.height=72", "optics.pixel_pitch_m=80e-6"];
const FRAMES: usize = 16;
/// The tolerance of a main parameter: the 20 % the diagnosis is held to.
const TOL: f64 = 0.20;

fn start_sets(multipath: bool) -> Vec<String> {
    let mut s: Vec<String> = SMALL.iter().map(|s| s.to_string()).collect();
    if !multipath {
        s.push("sensor.multipath.enabled=false".into());
        // only the multipath candidate's renders use these samples
        s.push("sensor.multipath.samples=4".into());
    }
    s
}

/// t_junction at 2.5 frames per second: 19 poses from 2.5 m to 0.3 m
/// before the openings (the first 16 are used).
fn scene(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/t_junction.toml")).unwrap();
    let p = dir.join("t_junction.toml");
    std::fs::write(&p, text.replace("fps = 10.0", "fps = 2.5")).unwrap();
    p
}

#[derive(Debug, Clone, Copy)]
enum Hidden {
    /// Constant range offset (m), outside the sensor model.
    RangeOffset(f64),
    /// `sensor.wiggling.h3`.
    Wiggling(f64),
    /// `sensor.vignetting.exponent`.
    Vignetting(f64),
    /// `sensor.emitter_pattern.exponent`.
    EmitterPattern(f64),
    /// Range error `slope * ln(A / 1000 counts)` (m per e-fold).
    AmplitudeBias(f64),
    /// `sensor.psf.tail.weight` (edge weight twice it, as sr3000's).
    Psf(f64),
    /// `sensor.multipath.bounces`.
    Multipath(u32),
    /// `sensor.fpn.offset_smooth_m`, `offset_pixel_m`.
    Fpn(f64, f64),
    /// Outside the library: a range drift growing with frame time (m/s).
    Drift(f64),
    /// The noise law: `electrons_per_count` times the first factor (with
    /// `electrons_per_unit_s` and `full_well_e`, so that the amplitudes in
    /// counts stay), `read_noise_e` times the second. Static frames.
    Noise(f64, f64),
}

/// sr3000's electron scale and read noise (sim/profiles/sr3000.toml).
const SR3000_E_PER_COUNT: f64 = 3.0;
const SR3000_E_PER_UNIT_S: f64 = 1.0e7;
const SR3000_FULL_WELL_E: f64 = 190000.0;
const SR3000_READ_NOISE_E: f64 = 50.0;

impl Hidden {
    fn sets(&self) -> Vec<String> {
        match *self {
            Hidden::Wiggling(h) => vec![format!("sensor.wiggling.h3={h}")],
            Hidden::Vignetting(n) => vec![format!("sensor.vignetting.exponent={n}")],
            Hidden::EmitterPattern(n) => vec![format!("sensor.emitter_pattern.exponent={n}")],
            Hidden::Psf(w) => vec![format!("sensor.psf.tail.weight={w}"), format!("sensor.psf.tail.weight_edge={}", 2.0 * w)],
            Hidden::Multipath(b) => vec![format!("sensor.multipath.enabled={}", b > 0), format!("sensor.multipath.bounces={}", b.max(1))],
            Hidden::Fpn(s, p) => vec![format!("sensor.fpn.offset_smooth_m={s}"), format!("sensor.fpn.offset_pixel_m={p}")],
            Hidden::Noise(g, r) => vec![
                format!("sensor.radiometry.electrons_per_count={}", SR3000_E_PER_COUNT * g),
                format!("sensor.radiometry.electrons_per_unit_s={}", SR3000_E_PER_UNIT_S * g),
                format!("sensor.saturation.full_well_e={}", SR3000_FULL_WELL_E * g),
                format!("sensor.noise.read_noise_e={}", SR3000_READ_NOISE_E * r),
            ],
            _ => Vec::new(),
        }
    }

    /// The cause diagnose must name, and the truth of its main parameter.
    fn expect(&self) -> Option<(&'static str, f64)> {
        Some(match *self {
            Hidden::RangeOffset(o) => ("range_offset", o),
            Hidden::Wiggling(h) => ("wiggling", h),
            // exponent_change against sr3000's 4
            Hidden::Vignetting(n) => ("vignetting", n - 4.0),
            // the same signature: reported as vignetting (docs/diagnose.md)
            Hidden::EmitterPattern(n) => ("vignetting", n - 2.0),
            Hidden::AmplitudeBias(s) => ("amplitude_bias", s),
            Hidden::Psf(w) => ("psf", w),
            Hidden::Multipath(b) => ("multipath", b as f64),
            Hidden::Fpn(..) => ("fpn", f64::NAN), // computed from the maps
            Hidden::Noise(g, _) => ("noise", SR3000_E_PER_COUNT * g),
            Hidden::Drift(_) => return None,
        })
    }

    fn multipath(&self) -> bool {
        matches!(self, Hidden::Multipath(_))
    }

    /// Static frames (several per pose) of the calibration wall, not the
    /// T junction's route.
    fn is_static(&self) -> bool {
        matches!(self, Hidden::Noise(..))
    }
}

/// Frames per pose of the static cases.
const PER_POSE: usize = 4;
/// Wall distances of the static cases (m): 1.25 m to 0.5 m.
const WALL_AT: [f64; 5] = [0.75, 0.95, 1.15, 1.35, 1.5];

/// The calibration wall (grey, albedo 0.2, filling the view), the camera
/// standing still for [`PER_POSE`] frames at each of 5 distances.
fn static_scene(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/calibration_wall.toml")).unwrap();
    let head = &text[..text.find("[[trajectory.poses]]").unwrap()];
    let mut t = head.to_string();
    for x in WALL_AT {
        for _ in 0..PER_POSE {
            t += &format!("[[trajectory.poses]]\nposition = [{x}, 0.0, 0.0]\nlook_at = [2.0, 0.0, 0.0]\n\n");
        }
    }
    let p = dir.join("static_wall.toml");
    std::fs::write(&p, t).unwrap();
    p
}

/// Renders the measured dataset: the starting profile plus the hidden
/// effects; then keeps only range and amplitude and blanks every truth.
fn measured(dir: &Path, hidden: &[Hidden], seed: u64, multipath: bool) -> PathBuf {
    let out = dir.join("measured");
    let mut sets = start_sets(multipath);
    for h in hidden {
        sets.extend(h.sets());
    }
    let is_static = hidden.iter().any(Hidden::is_static);
    render_dataset(
        &RenderOptions {
            scene: if is_static { static_scene(dir) } else { scene(dir) },
            out: out.clone(),
            camera: "sr3000".into(),
            sets,
            frames: Some(if is_static { PER_POSE * WALL_AT.len() } else { FRAMES }),
            seed: Some(seed),
            previews: false,
            cancel: None,
        },
        &|_, _| {},
    )
    .unwrap();
    let meta_path = out.join("dataset.json");
    let mut meta: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&meta_path).unwrap()).unwrap();
    meta["channels"] = serde_json::json!(["range", "amplitude"]);
    let frames = meta["frames"].as_array_mut().unwrap();
    for f in frames.iter_mut() {
        f["truth"] = serde_json::json!({"run": "", "landmarks": [], "obstacles": [], "pipe_axis": null});
        let path = out.join(f["file"].as_str().unwrap());
        let t = f["time_s"].as_f64().unwrap();
        let src = Frame::read_exr(&path).unwrap();
        let amp = src.channel("amplitude").unwrap().to_vec();
        let mut range = src.channel("range").unwrap().to_vec();
        for h in hidden {
            for (r, a) in range.iter_mut().zip(&amp) {
                if *r <= 0.0 || *a <= 0.0 {
                    continue;
                }
                *r += match *h {
                    Hidden::RangeOffset(o) => o as f32,
                    Hidden::AmplitudeBias(s) => (s * (*a as f64 / 1000.0).ln()) as f32,
                    Hidden::Drift(k) => (k * t) as f32,
                    _ => 0.0,
                };
            }
        }
        let mut dst = Frame::new(src.width, src.height);
        dst.insert("range", range).unwrap();
        dst.insert("amplitude", amp).unwrap();
        dst.write_exr(&path).unwrap();
    }
    std::fs::write(&meta_path, serde_json::to_string_pretty(&meta).unwrap()).unwrap();
    out
}

fn diagnose_of(data: &Path, multipath: bool) -> Diagnosis {
    diagnose::run(&Options { measured: data.to_path_buf(), sets: start_sets(multipath), holdout: Holdout::Every(4), ..Options::default() })
        .unwrap()
}

/// The static cases hold out every second frame: two of each pose's four,
/// so that the held-out frames have a temporal spread of their own.
fn diagnose_static(data: &Path) -> Diagnosis {
    diagnose::run(&Options { measured: data.to_path_buf(), sets: start_sets(false), holdout: Holdout::Every(2), ..Options::default() })
        .unwrap()
}

/// rms of the fixed-pattern offset change over the pixels diagnose used.
fn fpn_truth(smooth: f64, pixel: f64, map: &[f64]) -> f64 {
    use tofpipe_sim::sensor::fpn::{Fpn, FpnMaps};
    let p = tofpipe_sim::profile::CameraProfile::load("sr3000", &start_sets(false)).unwrap();
    let cam = p.camera();
    let a = FpnMaps::generate(&p.sensor.fpn, cam.width, cam.height, cam.cx, cam.cy);
    let b = FpnMaps::generate(
        &Fpn { offset_smooth_m: smooth, offset_pixel_m: pixel, ..p.sensor.fpn.clone() },
        cam.width,
        cam.height,
        cam.cx,
        cam.cy,
    );
    let d: Vec<f64> = (0..map.len()).filter(|&i| map[i] != 0.0).map(|i| b.offset_m[i] - a.offset_m[i]).collect();
    (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt()
}

/// The verdict of one case: `Ok(line)` or `Err(why)`.
fn check(hidden: Hidden, d: &Diagnosis) -> Result<String, String> {
    let Some((name, mut truth)) = hidden.expect() else { return Err("no expectation".into()) };
    let first = d.causes.first().ok_or_else(|| format!("{hidden:?}: nothing named; candidates {:?}", d.candidates))?;
    if first.cause != name {
        return Err(format!("{hidden:?}: named {} first, not {name}", first.cause));
    }
    if let Hidden::Fpn(s, p) = hidden {
        truth = fpn_truth(s, p, first.pixel_map.as_deref().unwrap_or(&[]));
    }
    let got = first.parameters[&first.main_parameter];
    // (a truth of 0, no bounces: the count must be exact)
    let rel = (got - truth).abs() / truth.abs().max(1.0 * (truth == 0.0) as u8 as f64);
    if rel.is_nan() || rel > TOL {
        return Err(format!("{hidden:?}: {} = {got:.5}, truth {truth:.5} (off by {:.0} %)", first.main_parameter, rel * 100.0));
    }
    let h = &first.held_out;
    if h.rms_after.is_nan() || h.rms_after > 0.5 * h.rms_before {
        return Err(format!("{hidden:?}: held-out rms {:.5} -> {:.5}, not halved", h.rms_before, h.rms_after));
    }
    Ok(format!(
        "{hidden:?}: {name} {} = {got:.5} (truth {truth:.5}, {:+.1} %), held-out {:.5} -> {:.5}",
        first.main_parameter,
        100.0 * (got - truth) / truth,
        h.rms_before,
        h.rms_after
    ))
}

fn seeds() -> u64 {
    std::env::var("TOFPIPE_DIAGNOSE_SEEDS").ok().and_then(|s| s.parse().ok()).unwrap_or(2)
}

/// The hidden effect of cause `c` for seed `s`, drawn from its realistic
/// range.
fn draw(c: usize, s: u64) -> Hidden {
    let mut r = rand_pcg::Pcg64::seed_from_u64(1000 * c as u64 + s);
    let sign = |r: &mut rand_pcg::Pcg64| if r.random::<bool>() { 1.0 } else { -1.0 };
    match c {
        // 2 - 8 cm either way (a calibration constant off); below about
        // 1.8 cm the held-out rms cannot halve: the noise of these frames
        // is 1.0 - 1.1 cm rms (weighted)
        0 => Hidden::RangeOffset(sign(&mut r) * r.random_range(0.02..0.08)),
        // 2.4 - 14 cm peak wiggle (sr3000 starts at 3.6 cm, h3 = 0.03)
        1 => Hidden::Wiggling(r.random_range(0.06..0.12)),
        // a lens falling off as cos^2 .. cos^3 or cos^5 .. cos^6.5
        2 => Hidden::Vignetting(if r.random::<bool>() { r.random_range(1.5..3.0) } else { r.random_range(5.0..6.5) }),
        // LEDs of cos^3.5 .. cos^6 (sr3000 starts at cos^2)
        3 => Hidden::EmitterPattern(r.random_range(3.5..6.0)),
        // 1 - 3 cm per e-fold of amplitude (the grasping paper: up to 7.5 cm between reflectances)
        4 => Hidden::AmplitudeBias(sign(&mut r) * r.random_range(0.01..0.03)),
        // 3 - 8 % of the light in the long tail (sr3000 assumes 1 %)
        5 => Hidden::Psf(r.random_range(0.03..0.08)),
        // 3 indirect bounces, or none (sr3000 renders 1). 2 bounces is found
        // with the right count, but its held-out amplitude rms falls only
        // from 7.6 % to 4.7 %: the multipath estimate's own sampling noise
        // at 16 samples (about 5 % in amplitude) is of the effect's size.
        6 => Hidden::Multipath([0u32, 3][r.random_range(0..2)]),
        // a unit with a 3 - 5 cm smooth pattern and 0.5 - 1 cm pixel offsets
        // (a change of 2 - 4 cm rms; below about 2 cm the held-out rms
        // cannot halve against the frames' 1.1 cm noise)
        7 => Hidden::Fpn(r.random_range(0.03..0.05), r.random_range(0.005..0.01)),
        // an electron scale off by 1.5 - 2.5 times either way (the sr3000's
        // 3 e-/count is assumed, notes), read noise 0.5 - 2 times the
        // assumed 50 e-
        8 => {
            let g = if r.random::<bool>() { r.random_range(1.5..2.5) } else { 1.0 / r.random_range(1.5..2.5) };
            Hidden::Noise(g, r.random_range(0.5..2.0))
        }
        _ => unreachable!(),
    }
}

const CAUSES: [&str; 9] =
    ["range_offset", "wiggling", "vignetting", "emitter_pattern", "amplitude_bias", "psf", "multipath", "fpn", "noise"];

#[test]
fn hidden_effects_are_identified() {
    let n = seeds();
    let mut failures = Vec::new();
    let mut table = Vec::new();
    // TOFPIPE_DIAGNOSE_ONLY=wiggling,psf: only those causes
    let only = std::env::var("TOFPIPE_DIAGNOSE_ONLY").ok();
    for (c, name) in CAUSES.iter().enumerate() {
        if only.as_ref().is_some_and(|o| !o.split(',').any(|x| x == *name)) {
            continue;
        }
        let mut ok = 0;
        for s in 0..n {
            let hidden = draw(c, s);
            let dir = tempfile::tempdir().unwrap();
            let t0 = std::time::Instant::now();
            let data = measured(dir.path(), &[hidden], 100 + s, hidden.multipath());
            let d = if hidden.is_static() { diagnose_static(&data) } else { diagnose_of(&data, hidden.multipath()) };
            let secs = t0.elapsed().as_secs_f64();
            match check(hidden, &d) {
                Ok(line) => {
                    ok += 1;
                    println!("ok   {line} ({secs:.1} s)");
                }
                Err(why) => {
                    println!("FAIL {why} ({secs:.1} s)");
                    failures.push(why);
                }
            }
        }
        table.push((name, ok, n));
    }
    let (hit, all) = table.iter().fold((0, 0), |(a, b), (_, k, n)| (a + k, b + n));
    println!("identification rate per cause:");
    for (name, k, n) in &table {
        println!("  {name}: {k}/{n}");
    }
    println!("identification rate over all seeds: {hit}/{all} = {:.0} %", 100.0 * hit as f64 / all as f64);
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn two_hidden_causes_are_both_found() {
    for (s, pair) in [(0u64, [Hidden::Wiggling(0.09), Hidden::Vignetting(5.5)]), (1, [Hidden::RangeOffset(-0.04), Hidden::Vignetting(2.5)])]
    {
        let dir = tempfile::tempdir().unwrap();
        let data = measured(dir.path(), &pair, 200 + s, false);
        let d = diagnose_of(&data, false);
        let names: Vec<&str> = d.causes.iter().map(|c| c.cause.as_str()).collect();
        println!("{pair:?}: named {names:?}");
        for h in pair {
            let (name, truth) = h.expect().unwrap();
            let c = d
                .causes
                .iter()
                .take(2)
                .find(|c| c.cause == name)
                .unwrap_or_else(|| panic!("{pair:?}: {name} not in the first two: {names:?}"));
            let got = c.parameters[&c.main_parameter];
            assert!((got - truth).abs() <= TOL * truth.abs(), "{pair:?}: {name} {got} against {truth}");
        }
    }
}

#[test]
fn a_clean_camera_names_nothing() {
    for multipath in [false, true] {
        let dir = tempfile::tempdir().unwrap();
        let data = measured(dir.path(), &[], 300, multipath);
        let d = diagnose_of(&data, multipath);
        println!("clean (multipath {multipath}): {:?}", d.candidates.iter().take(3).collect::<Vec<_>>());
        assert!(d.causes.is_empty(), "named {:?}", d.causes.iter().map(|c| &c.cause).collect::<Vec<_>>());
        for (k, l) in &d.unexplained {
            assert!(!l.has_structure, "{k}: {l:?}");
        }
    }
}

#[test]
fn a_clean_static_camera_names_no_noise() {
    // the starting law itself (factors 1): the fit moves it by less than
    // the noise cause's least change, and nothing else is named
    let dir = tempfile::tempdir().unwrap();
    let data = measured(dir.path(), &[Hidden::Noise(1.0, 1.0)], 310, false);
    let d = diagnose_static(&data);
    let noise: Vec<_> = d.candidates.iter().filter(|c| c.cause == "noise").collect();
    println!("clean static: named {:?}; noise candidates {noise:?}", d.causes.iter().map(|c| &c.cause).collect::<Vec<_>>());
    assert!(!noise.is_empty(), "the noise law was not fitted on static frames");
    assert!(d.causes.is_empty(), "named {:?}", d.causes.iter().map(|c| (&c.cause, &c.parameters)).collect::<Vec<_>>());
}

#[test]
fn an_effect_outside_the_library_is_unexplained() {
    // 8 mm/s: 5 cm over the 6 s of the recording
    let dir = tempfile::tempdir().unwrap();
    let data = measured(dir.path(), &[Hidden::Drift(0.008)], 400, false);
    let d = diagnose_of(&data, false);
    println!("drift: named {:?}; left {:?}", d.causes.iter().map(|c| &c.cause).collect::<Vec<_>>(), d.unexplained);
    assert!(d.causes.iter().all(|c| c.quantity != diagnose::causes::Quantity::Range), "a range cause was forced onto the drift");
    assert!(d.unexplained["range"].has_structure, "{:?}", d.unexplained["range"]);
}

#[test]
fn a_twin_that_does_not_fit_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let data = measured(dir.path(), &[], 500, false);
    let wrong = dir.path().join("wide.toml");
    std::fs::write(&wrong, std::fs::read_to_string(scene(dir.path())).unwrap().replace("diameter_m = 0.40", "diameter_m = 0.80")).unwrap();
    let e = diagnose::run(&Options { measured: data, twin: Some(wrong), sets: start_sets(false), ..Options::default() }).unwrap_err();
    assert!(e.to_string().starts_with("twin does not match"), "{e}");
    println!("{e}");
}

#[test]
fn the_command_writes_its_files_the_same_each_time_and_render_takes_the_profile() {
    let dir = tempfile::tempdir().unwrap();
    let data = measured(dir.path(), &[Hidden::Wiggling(0.08)], 600, false);
    let exe = env!("CARGO_BIN_EXE_tofpipe");
    let run = |out: &Path| {
        let mut cmd = std::process::Command::new(exe);
        cmd.args(["diagnose", "--measured"]).arg(&data).arg("--out").arg(out);
        for s in start_sets(false) {
            cmd.args(["--set", &s]);
        }
        let o = cmd.output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stdout).to_string()
    };
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let text = run(&a);
    println!("{text}");
    assert!(text.contains("1. sensor.wiggling"), "{text}");
    run(&b);
    for f in ["diagnosis.json", "report.md", "profile.toml", "maps/range_before.png", "maps/range_after.png", "maps/amplitude_after.png"] {
        let (x, y) = (std::fs::read(a.join(f)).unwrap(), std::fs::read(b.join(f)).unwrap());
        // the report and json name the output-independent inputs only
        assert!(x == y, "{f} differs between two runs");
    }
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(a.join("diagnosis.json")).unwrap()).unwrap();
    let c = &v["causes"][0];
    for k in ["cause", "parameters", "explained_fraction", "criterion_delta", "held_out"] {
        assert!(!c[k].is_null(), "{k} missing: {c}");
    }
    for k in ["quantity", "rms_before", "rms_after"] {
        assert!(!c["held_out"][k].is_null(), "held_out.{k} missing");
    }
    // profile.toml as is: the fitted h3 and a render through it.
    let p = tofpipe_sim::profile::CameraProfile::load(a.join("profile.toml").to_str().unwrap(), &[]).unwrap();
    assert!((p.sensor.wiggling.h3 - 0.08).abs() < 0.016, "{}", p.sensor.wiggling.h3);
    let o = std::process::Command::new(exe)
        .args(["render", "--scene"])
        .arg(scene(dir.path()))
        .arg("--out")
        .arg(dir.path().join("re"))
        .arg("--camera")
        .arg(a.join("profile.toml"))
        .args(["--frames", "1", "--no-preview"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // a folder of someone else's files is refused, untouched
    let foreign = dir.path().join("foreign");
    std::fs::create_dir(&foreign).unwrap();
    std::fs::write(foreign.join("notes.txt"), "mine").unwrap();
    let o = std::process::Command::new(exe).args(["diagnose", "--measured"]).arg(&data).arg("--out").arg(&foreign).output().unwrap();
    assert!(!o.status.success());
    assert_eq!(std::fs::read_dir(&foreign).unwrap().count(), 1);
}

#[test]
fn a_folder_that_is_no_recording_is_refused_with_what_it_holds() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("notes.txt"), "mine").unwrap();
    let e = diagnose::run(&Options { measured: dir.path().to_path_buf(), ..Options::default() }).unwrap_err().to_string();
    println!("{e}");
    assert!(e.contains("is not a recording: it holds notes.txt"), "{e}");
    for kind in ["dataset.json", "MESA", "tofpipe-measured"] {
        assert!(e.contains(kind), "{e}");
    }
    let e = diagnose::run(&Options { measured: dir.path().join("absent"), ..Options::default() }).unwrap_err().to_string();
    assert!(e.contains("no such file or folder"), "{e}");
}
