//! The `intrinsics` cause (`tofpipe_eval::diagnose::causes::intrinsics`):
//! the lens fitted to a recording's per-pixel rays.
//!
//! - **Real frames.** The SR4000 recordings of
//!   `../shared/measured/sr4000-room` carry x, y, z per pixel: the lens
//!   fitted on `Y1` is checked on `Y2`, and the other way round, against
//!   the sr4000 profile's lens (MRPT's default SR4000 calibration). Skips
//!   with a message when the folder is absent
//!   (`TOFPIPE_REQUIRE_MEASURED=1` fails instead).
//! - **Synthetic frames** in the export's form (points at room depths
//!   along each pixel's ray, coordinates from 1.1 cm in front of the
//!   optical centre, rounded to 0.1 mm, some pixels without a point):
//!   through the sr4000 lens with k1 changed by a seeded amount the cause
//!   is named with k1 and fx recovered; through the sr4000 lens as it is
//!   nothing is named.

use glam::DVec3;
use rand::{Rng, SeedableRng};
use std::path::Path;
use tofpipe_core::camera::CameraModel;
use tofpipe_core::frame::Frame;
use tofpipe_core::mesa::{X, Y, Z, read_mesa};
use tofpipe_eval::diagnose::causes::intrinsics::{self, Assessment, RadiusBand};
use tofpipe_sim::profile::CameraProfile;

fn read_folder(dir: &Path) -> Vec<Frame> {
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "dat"))
        .collect();
    files.sort();
    files.iter().map(|p| read_mesa(p).unwrap()).collect()
}

fn bands_line(b: &[RadiusBand]) -> String {
    b.iter()
        .map(|b| format!("{:.0}-{:.0} px: {:.3} -> {:.4} ({} px)", b.from_px, b.to_px, b.rms_before_px, b.rms_after_px, b.pixels))
        .collect::<Vec<_>>()
        .join("; ")
}

#[test]
fn the_sr4000_lens_fitted_on_one_recording_holds_on_the_other() {
    let Some(root) = tofpipe_core::testdata::measured_dir("sr4000-room").unwrap() else { return };
    let profile = CameraProfile::load("sr4000", &[]).unwrap();
    let (y1, y2) = (read_folder(&root.join("Y1")), read_folder(&root.join("Y2")));
    let mut runs: Vec<(&str, Assessment)> = Vec::new();
    for (name, train, held) in [("fit Y1, check Y2", &y1, &y2), ("fit Y2, check Y1", &y2, &y1)] {
        let t = std::time::Instant::now();
        let a = intrinsics::assess(train, held, &profile).unwrap().expect("the SR4000 export carries x, y, z");
        println!("{name}: {:.2} s", t.elapsed().as_secs_f64());
        runs.push((name, a));
    }
    let start = profile.camera();
    let sd = start.distortion;
    println!("\n| | {} | {} | sr4000 profile (MRPT default) |\n|---|---|---|---|", runs[0].0, runs[1].0);
    let row = |label: &str, f: &dyn Fn(&Assessment) -> String, s: String| {
        println!("| {label} | {} | {} | {s} |", f(&runs[0].1), f(&runs[1].1));
    };
    row("fx (px)", &|a| format!("{:.3}", a.fit.lens.camera.fx), format!("{:.3}", start.fx));
    row("fy (px)", &|a| format!("{:.3}", a.fit.lens.camera.fy), format!("{:.3}", start.fy));
    row("cx (px)", &|a| format!("{:.3}", a.fit.lens.camera.cx), format!("{:.3}", start.cx));
    row("cy (px)", &|a| format!("{:.3}", a.fit.lens.camera.cy), format!("{:.3}", start.cy));
    row("k1", &|a| format!("{:.4}", a.fit.lens.camera.distortion.k1), format!("{:.4}", sd.k1));
    row("k2", &|a| format!("{:.4}", a.fit.lens.camera.distortion.k2), format!("{:.4}", sd.k2));
    row("k3", &|a| format!("{:.4}", a.fit.lens.camera.distortion.k3), format!("{:.4}", sd.k3));
    row(
        "p1, p2",
        &|a| format!("{:.5}, {:.5}", a.fit.lens.camera.distortion.p1, a.fit.lens.camera.distortion.p2),
        format!("{}, {}", sd.p1, sd.p2),
    );
    row("terms chosen", &|a| a.fit.terms.label(), "-".into());
    row("export origin in front of the optical centre (mm)", &|a| format!("{:.2}", -1e3 * a.fit.lens.origin.z), "-".into());
    row("pixels used / rejected", &|a| format!("{} / {}", a.fit.used, a.fit.rejected), "-".into());
    row("explained fraction", &|a| format!("{:.6}", a.explained_fraction), "-".into());
    row("criterion delta", &|a| format!("{:.0}", a.criterion_delta), "-".into());
    row("training rms, start -> fitted (px)", &|a| format!("{:.4} -> {:.4}", a.train_rms_before_px, a.train_rms_after_px), "-".into());
    row("held-out rms, start -> fitted (px)", &|a| format!("{:.4} -> {:.4}", a.held_rms_before_px, a.held_rms_after_px), "-".into());
    row("halves' lenses apart / change (px)", &|a| format!("{:.5} / {:.3}", a.halves_disagreement_px, a.change_px), "-".into());
    row("named", &|a| a.verdict.clone().unwrap_or_else(|| "yes".into()), "-".into());
    for (name, a) in &runs {
        println!("\n{name}, held-out rms by image radius, start -> fitted: {}", bands_line(&a.held_bands));
        println!("{name}, terms tried: {:?}", a.tried.iter().map(|(t, d)| format!("[{}] {d:.0}", t.label())).collect::<Vec<_>>());
        for n in &a.notes {
            println!("  note: {n}");
        }
    }
    for (name, a) in &runs {
        assert!(a.named(), "{name}: {:?}", a.verdict);
        assert!(a.held_rms_after_px < a.held_rms_before_px, "{name}: held-out rms {} -> {}", a.held_rms_before_px, a.held_rms_after_px);
        // The lens does not change between recordings: the held-out rms within
        // 1.5x of the training rms (the bound; the recordings' depths,
        // and so the export's rounding error per pixel, differ).
        assert!(
            a.held_rms_after_px <= 1.5 * a.train_rms_after_px,
            "{name}: held-out {} px against training {} px",
            a.held_rms_after_px,
            a.train_rms_after_px
        );
        // The start's error grows with the image radius; the fitted lens's is
        // flat by comparison: in every band at most a tenth of the start's.
        let b = &a.held_bands;
        assert!(b.windows(2).all(|w| w[1].rms_before_px > w[0].rms_before_px), "{name}: {b:?}");
        assert!(b.iter().all(|b| b.rms_after_px < 0.1 * b.rms_before_px), "{name}: {b:?}");
        // The profile with the fitted lens loads and describes it: the rays of
        // the profile's camera land within 0.01 px of the fitted model's
        // (only the geometric mean of fx and fy differs).
        let mut p = profile.clone();
        intrinsics::apply_to_profile(&mut p, &a.fit.lens.camera).unwrap();
        let moved = tofpipe_core::lens_fit::projection_rms_px(&p.camera(), &a.fit.lens.camera, 1);
        assert!(moved < 0.01, "{name}: the profile's lens is {moved} px from the fitted one");
        let mut table = toml::Table::try_from(&profile).unwrap();
        for s in &a.profile_sets {
            tofpipe_sim::profile::apply_override(&mut table, s).unwrap();
        }
        let text = toml::to_string(&table).unwrap();
        let q = CameraProfile::parse(&text, Path::new("profile.toml"), &[]).unwrap();
        assert_eq!(q.camera(), p.camera(), "{name}: the --set assignments and apply_to_profile disagree");
    }
    // The two recordings' lenses agree (same camera, same lens): where they
    // put the rays, within 0.02 px rms (the fits' own error is under 0.01 px).
    let apart = tofpipe_core::lens_fit::projection_rms_px(&runs[0].1.fit.lens.camera, &runs[1].1.fit.lens.camera, 1);
    println!("\nthe two recordings' lenses are {apart:.4} px apart (rms over every pixel)");
    assert!(apart < 0.02, "{apart}");
}

/// The export's frames of a still camera: per pixel a point at a depth of
/// the room (0.8 - 4.9 m, one per pixel for the recording, with 1 cm of
/// noise per frame) along the pixel's ray through `cam`, coordinates from
/// 11 mm in front of the optical centre, rounded to 0.1 mm as the export
/// writes them; 3 % of the pixels without a point (z = 0) in each frame.
fn export_frames(cam: &CameraModel, rng: &mut rand_pcg::Pcg64, frames: usize) -> Vec<Frame> {
    let origin = DVec3::new(0.0, 0.0, -0.011);
    let rays = cam.pixel_rays();
    let depth: Vec<f64> = rays.iter().map(|_| rng.random_range(0.8..4.9)).collect();
    let round = |v: f64| ((v * 1e4).round() / 1e4) as f32;
    (0..frames)
        .map(|_| {
            let (mut x, mut y, mut z) = (Vec::new(), Vec::new(), Vec::new());
            for (r, d) in rays.iter().zip(&depth) {
                let p = if rng.random_bool(0.03) { DVec3::ZERO } else { *r * ((d + rng.random_range(-0.01..0.01)) / r.z) - origin };
                x.push(round(p.x));
                y.push(round(p.y));
                z.push(round(p.z));
            }
            let mut f = Frame::new(cam.width, cam.height);
            f.insert(X, x).unwrap();
            f.insert(Y, y).unwrap();
            f.insert(Z, z).unwrap();
            f
        })
        .collect()
}

#[test]
fn a_changed_k1_is_named_and_recovered() {
    let profile = CameraProfile::load("sr4000", &[]).unwrap();
    println!("seed | k1 truth | k1 fitted | fx fitted | criterion | explained | held-out rms px before -> after | terms");
    for seed in 0..10u64 {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        // k1 moved by 0.05 - 0.2 either way from the profile's -0.826 (MRPT's
        // value against the 0.09 that the SR4000's own export differs by);
        // draws whose lens folds the image are drawn again.
        let truth = loop {
            let mut c = profile.camera();
            let dk = rng.random_range(0.05..0.2) * if rng.random_bool(0.5) { 1.0 } else { -1.0 };
            c.distortion.k1 += dk;
            if c.validate().is_ok() {
                break c;
            }
        };
        let train = export_frames(&truth, &mut rng, 4);
        let held = export_frames(&truth, &mut rng, 4);
        let a = intrinsics::assess(&train, &held, &profile).unwrap().unwrap();
        let c = &a.fit.lens.camera;
        println!(
            "{seed} | {:.4} | {:.4} | {:.3} | {:.0} | {:.5} | {:.4} -> {:.4} | {}",
            truth.distortion.k1,
            c.distortion.k1,
            c.fx,
            a.criterion_delta,
            a.explained_fraction,
            a.held_rms_before_px,
            a.held_rms_after_px,
            a.fit.terms.label()
        );
        assert!(a.named(), "seed {seed}: {:?}", a.verdict);
        // The main parameter, k1, within 20 % of the truth (the bound of every
        // cause's test; the fit is far closer, since only the export's 0.1 mm
        // rounding is noise).
        let ek1 = (c.distortion.k1 / truth.distortion.k1 - 1.0).abs();
        assert!(ek1 < 0.2, "seed {seed}: k1 {} against {}", c.distortion.k1, truth.distortion.k1);
        // fx within 0.5 % (the bound for the focal length).
        assert!((c.fx / truth.fx - 1.0).abs() < 5e-3, "seed {seed}: fx {} against {}", c.fx, truth.fx);
        assert!(a.held_rms_after_px < a.held_rms_before_px);
        // Where the lens puts the rays: within 0.05 px of the truth (rms over
        // every pixel; rounding to 0.1 mm moves a ray by 0.01 px at 1 m).
        let off = tofpipe_core::lens_fit::projection_rms_px(&truth, c, 1);
        assert!(off < 0.05, "seed {seed}: {off} px");
        // The cause's entry carries what diagnosis.json shows.
        let e = a.entry(tofpipe_eval::diagnose::causes::Quantity::Range);
        assert_eq!((e.cause.as_str(), e.main_parameter.as_str()), ("intrinsics", "k1"));
        assert_eq!(e.parameters["k1"], c.distortion.k1);
        assert_eq!(e.start["k1"], profile.optics.distortion.k1);
    }
}

#[test]
fn the_profile_s_own_lens_names_nothing() {
    // Export frames through the sr4000 lens as the profile has it: the fit
    // has nothing to explain beyond the rounding, and is not named.
    let profile = CameraProfile::load("sr4000", &[]).unwrap();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(42);
    let train = export_frames(&profile.camera(), &mut rng, 4);
    let held = export_frames(&profile.camera(), &mut rng, 4);
    let a = intrinsics::assess(&train, &held, &profile).unwrap().unwrap();
    println!(
        "clean: criterion {:.1}, explained {:.4}, rms {:.4} -> {:.4} px, verdict {:?}",
        a.criterion_delta, a.explained_fraction, a.held_rms_before_px, a.held_rms_after_px, a.verdict
    );
    assert!(!a.named(), "{:?}", a.verdict);
}

#[test]
fn frames_without_rays_are_not_fitted() {
    let profile = CameraProfile::load("sr4000", &[]).unwrap();
    let mut f = Frame::new(176, 144);
    f.insert("range", vec![1.0; 176 * 144]).unwrap();
    assert!(intrinsics::assess(&[f.clone(), f], &[], &profile).unwrap().is_none());
}
