//! The round-trip guarantee: any dataset that `render` writes, `navigate`
//! reads. A seeded random property over valid scenes (straight pipes,
//! bends, T- and Y-junctions, obstacles, routes and explicit poses, camera
//! mounts) and valid profiles (each built-in profile with random `--set`
//! overrides inside the documented ranges): every render succeeds, every
//! number it writes into `dataset.json` and the frames is finite where it
//! must be, and the navigator reads every frame back.

use rand::{Rng, SeedableRng};
use std::fmt::Write;
use tofpipe_core::config::NavConfig;
use tofpipe_core::dataset::Dataset;
use tofpipe_sim::output::{RenderOptions, render_dataset};

/// A random valid scene and a description of it for failure messages.
fn random_scene(rng: &mut impl Rng) -> String {
    let d: f64 = rng.random_range(0.15..1.0);
    let r = d / 2.0;
    let len = rng.random_range(2.0..6.0);
    let mut t = String::new();
    writeln!(t, "format = \"tofpipe-scene\"\nversion = 1\nseed = {}", rng.random_range(0..1000u32)).unwrap();
    writeln!(t, "[defaults]\ndiameter_m = {d}\nalbedo = {}\nbend_radius_m = {}", rng.random_range(0.05..1.0), 1.5 * d).unwrap();
    let node = |t: &mut String, id: &str, p: [f64; 3], closed: bool| {
        writeln!(t, "[[nodes]]\nid = \"{id}\"\nposition = {p:?}\nend = \"{}\"", if closed { "closed" } else { "open" }).unwrap();
    };
    let pipe = |t: &mut String, id: &str, a: &str, b: &str| writeln!(t, "[[pipes]]\nid = \"{id}\"\nfrom = \"{a}\"\nto = \"{b}\"").unwrap();
    let kind = rng.random_range(0..4);
    // Node "a" at the origin, the first pipe along +x to "b".
    let mut t2 = String::new();
    let route: Vec<&str> = match kind {
        0 => {
            node(&mut t2, "a", [0.0, 0.0, 0.0], false);
            node(&mut t2, "b", [len, 0.0, 0.0], rng.random_bool(0.5));
            pipe(&mut t2, "p0", "a", "b");
            vec!["a", "b"]
        }
        1 => {
            // A bend at "b" turning by 20..110 degrees in a random plane.
            let turn = rng.random_range(20.0f64..110.0).to_radians();
            let roll = rng.random_range(0.0..std::f64::consts::TAU);
            let dir = [turn.cos(), turn.sin() * roll.cos(), turn.sin() * roll.sin()];
            let l2 = rng.random_range(2.0..4.0) + 3.0 * d;
            node(&mut t2, "a", [0.0, 0.0, 0.0], false);
            t2.push_str(&format!("[[nodes]]\nid = \"b\"\nposition = [{}, 0.0, 0.0]\n", len + 3.0 * d));
            node(&mut t2, "c", [len + 3.0 * d + l2 * dir[0], l2 * dir[1], l2 * dir[2]], rng.random_bool(0.5));
            pipe(&mut t2, "p0", "a", "b");
            pipe(&mut t2, "p1", "b", "c");
            vec!["a", "b", "c"]
        }
        _ => {
            // A junction at "b": main pipe a-b-c, branch b-e at 45 or 90
            // degrees, narrower or as wide.
            let angle: f64 = if kind == 2 { 90.0 } else { 45.0 };
            let (s, c) = angle.to_radians().sin_cos();
            node(&mut t2, "a", [0.0, 0.0, 0.0], false);
            t2.push_str(&format!("[[nodes]]\nid = \"b\"\nposition = [{len}, 0.0, 0.0]\n"));
            node(&mut t2, "c", [2.0 * len, 0.0, 0.0], true);
            node(&mut t2, "e", [len + 3.0 * c, 3.0 * s, 0.0], true);
            pipe(&mut t2, "p0", "a", "b");
            pipe(&mut t2, "p1", "b", "c");
            t2.push_str(&format!("[[pipes]]\nid = \"br\"\nfrom = \"b\"\nto = \"e\"\ndiameter_m = {}\n", d * rng.random_range(0.6..1.0)));
            if rng.random_bool(0.5) { vec!["a", "b", "c"] } else { vec!["a", "b", "e"] }
        }
    };
    t.push_str(&t2);
    if rng.random_bool(0.5) {
        // A box resting on the bottom of the first pipe, well inside it.
        let h = rng.random_range(0.05..0.6) * r;
        let w = rng.random_range(0.1..0.8) * r;
        writeln!(
            t,
            "[[obstacles]]\nid = \"box\"\npipe = \"p0\"\nkind = \"box\"\nat_m = {}\nsize_m = [{}, {w}, {h}]\nyaw_deg = {}\nalbedo = {}",
            rng.random_range(1.0..len - 0.5),
            rng.random_range(0.02..0.3),
            rng.random_range(-20.0..20.0),
            rng.random_range(0.1..1.0),
        )
        .unwrap();
    }
    if rng.random_bool(0.7) {
        let route: Vec<String> = route.iter().map(|s| format!("\"{s}\"")).collect();
        writeln!(
            t,
            "[trajectory]\nroute = [{}]\nspeed_mps = {}\nfps = {}\nstart_m = {}\nend_m = {}",
            route.join(", "),
            rng.random_range(0.05..1.0),
            rng.random_range(1.0..30.0),
            rng.random_range(0.0..0.5),
            rng.random_range(0.6..0.9),
        )
        .unwrap();
        writeln!(
            t,
            "[trajectory.mount]\noffset_m = [{}, {}]\nyaw_deg = {}\npitch_deg = {}",
            rng.random_range(-0.4..0.4) * r,
            rng.random_range(-0.4..0.4) * r,
            rng.random_range(-30.0..30.0),
            rng.random_range(-30.0..30.0)
        )
        .unwrap();
    } else {
        t.push_str("[trajectory]\n");
        for k in 0..rng.random_range(1..3) {
            let x = 0.1 + 0.3 * k as f64;
            let p = [x, rng.random_range(-0.4..0.4) * r, rng.random_range(-0.4..0.4) * r];
            let look = [x + 1.0, rng.random_range(-0.5..0.5), rng.random_range(-0.5..0.5)];
            writeln!(t, "[[trajectory.poses]]\nposition = {p:?}\nlook_at = {look:?}").unwrap();
            if rng.random_bool(0.3) {
                writeln!(t, "up = [0.0, {}, 1.0]", rng.random_range(-0.5..0.5)).unwrap();
            }
        }
    }
    t
}

/// A built-in profile with random overrides inside the documented ranges,
/// on a small image so that the property is quick.
fn random_profile(rng: &mut impl Rng) -> (&'static str, Vec<String>) {
    let name = ["ideal", "sr3000", "sr4000", "mlx75027"][rng.random_range(0..4)];
    let (w, h) = (rng.random_range(8..48usize) * 2, rng.random_range(8..40usize) * 2);
    let mut sets = vec![format!("optics.width={w}"), format!("optics.height={h}")];
    // The principal point near the centre of the new size (sr4000 gives its own).
    sets.push(format!("optics.cx={}", (w as f64 - 1.0) / 2.0 + rng.random_range(-2.0..2.0)));
    sets.push(format!("optics.cy={}", (h as f64 - 1.0) / 2.0 + rng.random_range(-2.0..2.0)));
    // A narrower image of the same lens: keep the field of view sensible.
    sets.push(format!("optics.focal_length_m={}", rng.random_range(0.002..0.012)));
    sets.push(format!("modulation_hz={}", rng.random_range(10e6..100e6)));
    if rng.random_bool(0.5) {
        sets.push(format!("optics.distortion.k1={}", rng.random_range(-0.3..0.3)));
    }
    if name != "ideal" {
        sets.push(format!("sensor.multipath.bounces={}", rng.random_range(0..2)));
        sets.push(format!("sensor.multipath.samples={}", rng.random_range(1..4)));
        sets.push(format!("sensor.psf.enabled={}", rng.random_bool(0.5)));
        sets.push(format!("sensor.radiometry.integration_time_s={}", rng.random_range(1e-4..0.05)));
        sets.push(format!("sensor.subpixel.n={}", rng.random_range(1..4)));
        sets.push(format!("sensor.write_taps={}", rng.random_bool(0.3)));
    }
    (name, sets)
}

#[test]
fn every_dataset_that_render_writes_navigate_reads() {
    let tmp = tempfile::tempdir().unwrap();
    for seed in 0..64u64 {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let text = random_scene(&mut rng);
        let (camera, sets) = random_profile(&mut rng);
        let scene = tmp.path().join(format!("s{seed}.toml"));
        std::fs::write(&scene, &text).unwrap();
        let out = tmp.path().join(format!("d{seed}"));
        let opts = RenderOptions {
            scene: scene.clone(),
            out: out.clone(),
            camera: camera.into(),
            sets: sets.clone(),
            frames: Some(2),
            seed: Some(seed),
            previews: rng.random_bool(0.3),
            cancel: None,
        };
        let ctx = format!("seed {seed}, camera {camera} {sets:?}, scene:\n{text}");
        // A route shorter than two frames has one pose; --frames 2 draws it twice.
        render_dataset(&opts, &|_, _| {}).unwrap_or_else(|e| panic!("render failed: {e}\n{ctx}"));
        let ds = Dataset::open(&out).unwrap_or_else(|e| panic!("dataset.json does not read back: {e}\n{ctx}"));
        assert_eq!(ds.len(), 2, "{ctx}");
        for f in &ds.meta.frames {
            let p = f.pose.position();
            assert!(p.is_finite() && f.pose.rotation().is_finite() && f.time_s.is_finite(), "{ctx}");
            assert!(f.truth.landmarks.iter().all(|l| l.distance_m.is_finite()), "{ctx}");
            assert!(f.truth.obstacles.iter().all(|o| o.distance_m.is_finite()), "{ctx}");
        }
        let ambiguity = 299_792_458.0 / (2.0 * ds.meta.camera.modulation_hz);
        for i in 0..ds.len() {
            let frame = ds.frame(i).unwrap_or_else(|e| panic!("frame {i}: {e}\n{ctx}"));
            let range = frame.channel("range").unwrap();
            assert!(range.iter().all(|&x| x.is_finite() && (0.0..=ambiguity as f32 * 1.0001).contains(&x)), "{ctx}");
            assert!(frame.channel("amplitude").unwrap().iter().all(|a| a.is_finite() && *a >= 0.0), "{ctx}");
        }
        let cfg = if camera == "ideal" { NavConfig::default() } else { NavConfig::counts() };
        let run = tofpipe_core::nav::navigate_dataset(&ds, &cfg).unwrap_or_else(|e| panic!("navigate failed: {e}\n{ctx}"));
        assert_eq!(run.detections.len(), 2, "{ctx}");
    }
}
