//! `tofpipe diagnose` on a real camera's frames: the SR4000 recordings of
//! `../shared/measured/sr4000-room` (`Y1`, `Y2`: four frames each of a
//! camera standing still in a room, MESA text exports). Without a twin
//! only the noise law can be fitted (docs/diagnose.md).
//!
//! For each direction (fit on Y1, check on Y2, and the other way round):
//!
//! 1. `diagnose --measured Y1 --camera sr4000 --holdout recording:Y2`
//!    must name `noise` first and at least halve the held-out rms of the
//!    log spread per amplitude bin.
//! 2. Frames rendered through the sr4000 profile with the fitted noise
//!    parameters (the diagnosis's `profile.toml` assignments) must spread
//!    like the held-out recording at the same amplitude: the median over
//!    amplitude bins of `|sigma_sim / sigma_meas - 1|` within 30 %, and
//!    the ratio within 2x in every bin. The rendered scene is a grey wall
//!    filling the view (two albedos at 1, 2 and 3 m), four frames per
//!    pose, so that its amplitudes cover the recording's.
//!
//! The test skips with a message when the measured folder is absent
//! (`tofpipe_core::testdata`; `TOFPIPE_REQUIRE_MEASURED=1` fails instead).

mod common;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use tofpipe_eval::diagnose::spread::{self, FrameView};
use tofpipe_eval::diagnose::{self, Holdout, Options};
use tofpipe_sim::profile::{C, CameraProfile};
use tofpipe_sim::render::Renderer;
use tofpipe_sim::scene::Scene;
use tofpipe_sim::sensor::Sensor;

/// Frames per pose of the simulated recording (as the measured ones).
const PER_POSE: usize = 4;
/// Wall distances (m) and albedos of the simulated recording: raw
/// amplitudes of about 5 to 350 counts through sr4000, the measured
/// recordings' range once their distance compensation is taken out.
const DISTANCES_M: [f64; 3] = [1.0, 2.0, 3.0];
const ALBEDOS: [f64; 2] = [0.03, 0.1];
/// The targets: the median over bins of |ratio - 1|, and the
/// largest factor in any bin.
const MEDIAN_TARGET: f64 = 0.30;
const BIN_FACTOR_TARGET: f64 = 2.0;

fn wall_scene(dir: &Path, albedo: f64) -> PathBuf {
    common::wall_scene(dir, albedo, &DISTANCES_M)
}

/// The spread bins of the simulated recording through each profile: one
/// light image per pose, read out [`PER_POSE`] times. Its amplitudes are
/// given the measured export's distance compensation (`A r^exponent`) and
/// binned as the measured ones are, so that both are binned by the
/// sensor's amplitude.
fn simulated(dir: &Path, profiles: &[&CameraProfile], gate: f64, exponent: f64) -> Vec<BTreeMap<i64, spread::Bin>> {
    let mut samples: Vec<Vec<spread::Sample>> = vec![Vec::new(); profiles.len()];
    for albedo in ALBEDOS {
        let scene = Scene::load(&wall_scene(dir, albedo)).unwrap();
        let r = Renderer::new(&scene, profiles[0].clone()).unwrap();
        for i in 0..DISTANCES_M.len() {
            let pose = r.pose(i).unwrap();
            let (light, _) = r.render_light(&pose, 7, i as u64 * 4);
            for (k, p) in profiles.iter().enumerate() {
                let sensor = Sensor::new(&p.sensor, p.modulation_hz, &p.camera());
                let frames: Vec<(Vec<f32>, Vec<f32>)> = (0..PER_POSE)
                    .map(|f| {
                        let o = sensor.read_out(&light, 11, (i * PER_POSE + f) as u64);
                        let amp = o.amplitude.iter().zip(&o.range).map(|(a, r)| a * r.powf(exponent as f32)).collect();
                        (o.range, amp)
                    })
                    .collect();
                let views: Vec<FrameView> = frames.iter().map(|(r, a)| FrameView { range: r, amplitude: a }).collect();
                samples[k].extend(spread::group_samples_scaled(&views, gate, C / (2.0 * p.modulation_hz), exponent));
            }
        }
    }
    samples.iter().map(|s| spread::bins(s).into_iter().map(|b| (b.index, b)).collect()).collect()
}

#[test]
fn the_sr4000_noise_law_fitted_on_one_recording_holds_on_the_other() {
    let Some(root) = tofpipe_core::testdata::measured_dir("sr4000-room").unwrap() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let mut fitted_e = Vec::new();
    for (fit, check) in [("Y1", "Y2"), ("Y2", "Y1")] {
        let d = diagnose::run(&Options {
            measured: root.join(fit),
            camera: "sr4000".into(),
            holdout: Holdout::Recording(root.join(check)),
            ..Options::default()
        })
        .unwrap();
        let first = d.causes.first().unwrap_or_else(|| panic!("{fit}: nothing named: {:?}", d.candidates));
        assert_eq!(first.cause, "noise", "{fit}: {:?}", d.causes);
        let (e, r) = (first.parameters["electrons_per_count"], first.parameters["read_noise_e"]);
        let h = &first.held_out;
        println!(
            "fit on {fit}, check on {check}: electrons_per_count {e:.2}, read_noise_e {r:.1}; held-out rms of ln spread {:.3} -> {:.3}",
            h.rms_before, h.rms_after
        );
        for n in &first.notes {
            println!("  note: {n}");
        }
        assert!(h.rms_after <= 0.5 * h.rms_before, "{fit}: held-out rms {} -> {}", h.rms_before, h.rms_after);
        // the export's distance compensation (docs/diagnose.md)
        let exponent = d.baseline["amplitude_range_exponent"];
        assert_eq!(exponent, 2.0, "{fit}: amplitude exponent");
        fitted_e.push(e);

        let start = CameraProfile::load("sr4000", &[]).unwrap();
        let after = CameraProfile::load("sr4000", &first.profile_sets).unwrap();
        let gate = start.sensor.confidence.min_amplitude_counts;
        let sims = simulated(tmp.path(), &[&start, &after], gate, exponent);
        let table = d.spread.as_ref().unwrap();
        println!(
            "  {:>4} {:>9} {:>10} {:>10} {:>10} {:>7} {:>7}",
            "bin", "amplitude", "measured", "sim before", "sim after", "before", "after"
        );
        let (mut dev_before, mut dev_after, mut worst_after) = (Vec::new(), Vec::new(), 1.0f64);
        for row in &table.held_out {
            let k = spread::bin_index(row.amplitude);
            let (Some(b), Some(a)) = (sims[0].get(&k), sims[1].get(&k)) else {
                println!("  {k:>4} {:>9.1} {:>8.1} mm  (no simulated pixels at this amplitude)", row.amplitude, 1e3 * row.sigma_m);
                continue;
            };
            let (rb, ra) = (b.sigma_m / row.sigma_m, a.sigma_m / row.sigma_m);
            println!(
                "  {k:>4} {:>9.1} {:>7.1} mm {:>7.1} mm {:>7.1} mm {:>7.2} {:>7.2}",
                row.amplitude,
                1e3 * row.sigma_m,
                1e3 * b.sigma_m,
                1e3 * a.sigma_m,
                rb,
                ra
            );
            dev_before.push((rb - 1.0).abs());
            dev_after.push((ra - 1.0).abs());
            worst_after = worst_after.max(ra.max(1.0 / ra));
        }
        let median = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        // at least half the measured bins must have simulated pixels, or
        // the comparison says little
        assert!(dev_after.len() * 2 >= table.held_out.len(), "{fit}: {} of {} bins simulated", dev_after.len(), table.held_out.len());
        let (mb, ma) = (median(&mut dev_before), median(&mut dev_after));
        println!(
            "  {} bins: median |sigma_sim / sigma_meas - 1| {:.1} % before, {:.1} % after; largest factor after {worst_after:.2}",
            dev_after.len(),
            100.0 * mb,
            100.0 * ma
        );
        assert!(ma <= MEDIAN_TARGET, "{fit} -> {check}: median deviation {ma}");
        assert!(worst_after <= BIN_FACTOR_TARGET, "{fit} -> {check}: a bin off by {worst_after}");
        assert!(ma < mb, "{fit}: the fitted law is no closer than the profile's");
    }
    // One camera: the two recordings give the same electron scale (within
    // 20 %, the tolerance of the hidden-effect tests).
    let rel = (fitted_e[0] - fitted_e[1]).abs() / fitted_e[1];
    assert!(rel < 0.2, "electrons_per_count {fitted_e:?}");
}

#[test]
fn the_command_takes_a_mesa_folder() {
    let Some(root) = tofpipe_core::testdata::measured_dir("sr4000-room").unwrap() else { return };
    let out = tempfile::tempdir().unwrap();
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_tofpipe"))
        .args(["diagnose", "--camera", "sr4000", "--holdout", "every:2", "--measured"])
        .arg(root.join("Y1"))
        .arg("--out")
        .arg(out.path())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    println!("{text}");
    assert!(text.starts_with("1. sensor.noise"), "{text}");
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(out.path().join("diagnosis.json")).unwrap()).unwrap();
    // frames 1 and 3 held out of the four
    assert_eq!(v["held_out_frames"], serde_json::json!([1, 3]));
    assert!(
        v["candidates"].as_array().unwrap().iter().any(|c| c["cause"] == "fpn" && c["verdict"].as_str().unwrap().contains("needs a twin"))
    );
    // profile.toml renders as is
    CameraProfile::load(out.path().join("profile.toml").to_str().unwrap(), &[]).unwrap();
}
