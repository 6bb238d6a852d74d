//! The simulated laser-ring profiler against analytic geometry: truth
//! ranges, the stripe's position in the image, the true cross-section,
//! determinism, a sheet that meets no wall, and the dataset round trip.

use glam::DVec3;
use std::path::Path;
use tofpipe_core::ring::dataset::{Nominal, RingDataset, channels};
use tofpipe_sim::ring::{RingProfile, RingRenderOptions, RingRenderer, render_ring_dataset};
use tofpipe_sim::scene::Scene;

/// Pipe radius of the test scenes (m): the 40 cm pipe.
const R: f64 = 0.2;

/// A straight round pipe along world x from 0 to 3 m, both ends open, one
/// pose on the axis at `at_m`.
fn scene_text(radius: f64, albedo: f64, at_m: f64) -> String {
    format!(
        r#"format = "tofpipe-scene"
version = 1
seed = 3
[defaults]
diameter_m = {d}
albedo = {albedo}
[[nodes]]
id = "a"
position = [0.0, 0.0, 0.0]
[[nodes]]
id = "b"
position = [3.0, 0.0, 0.0]
[[pipes]]
id = "main"
from = "a"
to = "b"
[trajectory]
route = ["a", "b"]
start_m = {at_m}
end_m = {at_m}
"#,
        d = 2.0 * radius
    )
}

fn scene(radius: f64, albedo: f64, at_m: f64) -> Scene {
    Scene::parse(&scene_text(radius, albedo, at_m), Path::new("ring_test.toml")).unwrap()
}

/// The ideal settings: no noise, no quantisation, no blur, 8 x 8 sub-samples.
fn ideal() -> Vec<String> {
    ["noise.enabled=false", "noise.quantise=false", "optics.blur_sigma_px=0.0", "optics.supersample=8"].map(String::from).to_vec()
}

#[test]
fn gt_range_is_the_analytic_distance_to_the_wall() {
    let r = RingRenderer::new(&scene(R, 0.5, 1.5), RingProfile::load("asodvs", &ideal()).unwrap()).unwrap();
    let pose = r.pose(0).unwrap();
    let f = r.render(0, 1).unwrap();
    let range = f.frame.channel(channels::GT_RANGE).unwrap();
    let cam = r.camera().clone();
    let (mut checked, mut worst) = (0, 0.0f64);
    for row in (0..cam.height).step_by(7) {
        for col in (0..cam.width).step_by(7) {
            let Some(d) = cam.pixel_to_ray(col as f64, row as f64) else {
                assert!(range[row * cam.width + col].is_nan());
                continue;
            };
            // Sensor on the axis, z along it: the wall is |xy| = R.
            let t = R / d.x.hypot(d.y);
            let x_along = 1.5 + t * d.z;
            let h = r.pixel_hit(&pose, col as f64, row as f64);
            if !(0.0..=3.0).contains(&x_along) {
                // Out of the open ends: nothing (a margin of a mm for the ends' own
                // round-off is not needed: no pixel of this grid lands within it).
                assert!(h.is_none(), "pixel ({col}, {row}) beyond the ends hit {h:?}");
                continue;
            }
            let h = h.unwrap();
            let rel = (h.range_m - t).abs() / t;
            worst = worst.max(rel);
            // f64 hit against the analytic root: round-off only.
            assert!(rel < 1e-9, "pixel ({col}, {row}): {} vs {t}", h.range_m);
            // The channel stores the same value, rounded once to f32.
            assert_eq!(range[row * cam.width + col], h.range_m as f32);
            // Normal: radial, facing the axis.
            assert!((h.normal - DVec3::new(-h.point.x, -h.point.y, 0.0) / R).length() < 1e-9);
            checked += 1;
        }
    }
    assert!(checked > 5000, "{checked}");
    eprintln!("gt.range: {checked} pixels, worst relative error {worst:e}");
}

/// The crossing of the stripe's analytic image with the scan line
/// `coord[axis] = line` near azimuth `phi0` (sensor-frame atan2(y, x)).
fn analytic_crossing(cam: &tofpipe_core::ring::camera::OmniCamera, b: f64, axis: usize, line: f64, phi0: f64) -> Option<f64> {
    let pix = |phi: f64| cam.ray_to_pixel(DVec3::new(R * phi.cos(), R * phi.sin(), b));
    let (mut lo, mut hi) = (phi0 - 0.6, phi0 + 0.6);
    let g = |phi: f64| pix(phi).map(|p| p[axis] - line);
    let (glo, ghi) = (g(lo)?, g(hi)?);
    if glo.signum() == ghi.signum() {
        return None;
    }
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if g(mid)?.signum() == glo.signum() {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    pix(0.5 * (lo + hi)).map(|p| p[1 - axis])
}

#[test]
fn stripe_peak_lies_where_the_wall_plane_intersection_projects() {
    let profile = RingProfile::load("asodvs", &ideal()).unwrap();
    let b = profile.laser.baseline_m;
    let r = RingRenderer::new(&scene(R, 0.5, 1.5), profile).unwrap();
    let f = r.render(0, 1).unwrap();
    let laser = f.frame.channel(channels::LASER).unwrap();
    let cam = r.camera().clone();
    let w = cam.width;
    let mut offsets = Vec::new();
    // Rows across the stripe's left and right arcs, columns across its top
    // and bottom (where the stripe runs within 30 degrees of the scan line's
    // normal, so that a scan line crosses it once, cleanly).
    let (cu, cv) = (cam.centre[0], cam.centre[1]);
    for (axis, phis) in [(1usize, [0.0, std::f64::consts::PI]), (0usize, [std::f64::consts::FRAC_PI_2, -std::f64::consts::FRAC_PI_2])] {
        for phi0 in phis {
            let c = if axis == 1 { cv } else { cu };
            for k in -150i32..=150 {
                let line = (c + k as f64).round();
                let Some(star) = analytic_crossing(&cam, b, axis, line, phi0) else { continue };
                // Within 30 degrees of the scan direction's normal.
                let p = if axis == 1 { [star - cu, line - cv] } else { [line - cu, star - cv] };
                let az = p[1].atan2(p[0]) - phi0;
                if az.sin().abs() > 0.5 {
                    continue;
                }
                let at = |s: i64| -> f32 {
                    let (col, row) = if axis == 1 { (s as usize, line as usize) } else { (line as usize, s as usize) };
                    laser[row * w + col]
                };
                let s0 = star.round() as i64;
                let best = (s0 - 4..=s0 + 4).max_by(|&a, &bb| at(a).total_cmp(&at(bb))).unwrap();
                assert!(at(best) > 0.0, "no stripe at line {line} near {star}");
                offsets.push(best as f64 - star);
            }
        }
    }
    assert!(offsets.len() > 400, "{}", offsets.len());
    let worst = offsets.iter().fold(0.0f64, |m, o| m.max(o.abs()));
    let mean_abs = offsets.iter().map(|o| o.abs()).sum::<f64>() / offsets.len() as f64;
    let mean = offsets.iter().sum::<f64>() / offsets.len() as f64;
    eprintln!("stripe peak: {} scan lines, worst |offset| {worst:.6} px, mean |offset| {mean_abs:.3} px, mean {mean:.4} px", offsets.len());
    // The brightest pixel is the one whose centre is nearest the peak:
    // within 0.5 px, plus 0.01 px where two pixels straddle the peak almost
    // equally and the 8 x 8 sub-sample integration or the stripe's 1/rho
    // asymmetry picks the farther (measured: 0.499996).
    assert!(worst <= 0.51, "{worst}");
    // Offsets of a pixel grid against arbitrary crossings: uniform on
    // [-0.5, 0.5], |.| with mean 0.25 (standard error 0.29 / sqrt(N) < 0.015);
    // a bias or a pixel-centre convention off by half a pixel moves these.
    assert!((mean_abs - 0.25).abs() < 0.06, "{mean_abs}");
    assert!(mean.abs() < 0.06, "{mean}");
}

#[test]
fn truth_cross_section_of_a_round_pipe_is_a_circle() {
    let r = RingRenderer::new(&scene(R, 0.5, 1.5), RingProfile::load("asodvs", &ideal()).unwrap()).unwrap();
    let t = r.render(0, 1).unwrap().truth;
    assert_eq!((t.rays, t.missed, t.cross_section.len()), (3600, 0, 3600));
    assert_eq!(t.nominal, Some(Nominal::Circle { radius_m: R }));
    assert_eq!(t.run, "main");
    for (k, p) in t.cross_section.iter().enumerate() {
        // Exact hits: f64 round-off of the intersection and the rotation.
        assert!((p[0].hypot(p[1]) - R).abs() < 1e-9, "{k}: {p:?}");
        // Azimuth order theta = atan2(-y, -x) = 2 pi k / N.
        let theta = (-p[1]).atan2(-p[0]).rem_euclid(2.0 * std::f64::consts::PI);
        let want = 2.0 * std::f64::consts::PI * k as f64 / 3600.0;
        let d = (theta - want).abs();
        assert!(d.min(2.0 * std::f64::consts::PI - d) < 1e-9, "{k}: {theta} vs {want}");
    }
    // theta = pi / 2 is up: y < 0 in the sensor frame (y down).
    assert!(t.cross_section[900][1] < -0.19);
}

#[test]
fn white_wall_at_0_3_m_gives_a_bright_unsaturated_stripe() {
    let sets = vec!["noise.enabled=false".to_string()];
    let p = RingProfile::load("asodvs", &sets).unwrap();
    let fs = p.noise.full_scale();
    let r = RingRenderer::new(&scene(0.3, 1.0, 1.5), p).unwrap();
    let f = r.render(0, 1).unwrap();
    let max = f.frame.channel(channels::LASER).unwrap().iter().fold(0.0f32, |m, &v| m.max(v)) as f64;
    eprintln!("white wall at 0.3 m: brightest laser pixel {max} of {fs}");
    // The profile's calibration claim: about 200 of 255, i.e. bright (above
    // half scale) but below saturation.
    assert!(max > 0.5 * fs && max < fs, "{max}");
}

#[test]
fn same_seed_same_bytes_other_seed_differs() {
    let r = RingRenderer::new(&scene(R, 0.5, 1.5), RingProfile::load("asodvs", &[]).unwrap()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let write = |seed: u64, name: &str| {
        let f = r.render(0, seed).unwrap();
        let p = dir.path().join(name);
        f.frame.write_exr(&p).unwrap();
        (std::fs::read(&p).unwrap(), f)
    };
    let (a, fa) = write(5, "a.exr");
    let (b, _) = write(5, "b.exr");
    let (c, fc) = write(6, "c.exr");
    assert!(a == b, "same seed, different bytes");
    assert!(a != c, "another seed, same bytes");
    // The noise differs; the truth does not.
    assert_ne!(fa.frame.channel(channels::LASER).unwrap(), fc.frame.channel(channels::LASER).unwrap());
    assert_ne!(fa.frame.channel(channels::TEXTURE).unwrap(), fc.frame.channel(channels::TEXTURE).unwrap());
    let bits =
        |f: &tofpipe_sim::ring::RingFrame| f.frame.channel(channels::GT_RANGE).unwrap().iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&fa), bits(&fc));
}

#[test]
fn a_sheet_that_meets_no_wall_reports_an_empty_cross_section() {
    // The sensor 5 cm inside the open entrance, the sheet 76 mm behind it:
    // the plane lies outside the pipe.
    let sets: Vec<String> = ["laser.baseline_m=-0.076", "noise.enabled=false"].map(String::from).to_vec();
    let r = RingRenderer::new(&scene(R, 0.5, 0.05), RingProfile::load("asodvs", &sets).unwrap()).unwrap();
    let f = r.render(0, 1).unwrap();
    assert!(f.truth.is_empty());
    assert_eq!((f.truth.rays, f.truth.missed), (3600, 3600));
    assert_eq!(f.truth.nominal, None);
    let laser = f.frame.channel(channels::LASER).unwrap();
    assert!(laser.iter().all(|&v| v == 0.0), "a stripe where the sheet meets nothing");
    // The texture still sees the pipe ahead.
    assert!(f.frame.channel(channels::TEXTURE).unwrap().iter().any(|&v| v > 0.0));
    // And a render says so.
    let dir = tempfile::tempdir().unwrap();
    let scene_path = dir.path().join("s.toml");
    std::fs::write(&scene_path, scene_text(R, 0.5, 0.05)).unwrap();
    let opts = RingRenderOptions {
        scene: scene_path,
        out: dir.path().join("out"),
        profile: "asodvs".into(),
        sets,
        frames: Some(1),
        seed: None,
        previews: false,
        cancel: None,
    };
    let s = render_ring_dataset(&opts, &|_, _| {}).unwrap();
    assert_eq!(s.empty_sections, vec![0]);
    assert!(s.notes.iter().any(|n| n.contains("the laser plane meets no wall")), "{:?}", s.notes);
}

#[test]
fn dataset_round_trip_replace_and_refuse() {
    let dir = tempfile::tempdir().unwrap();
    let scene_path = dir.path().join("s.toml");
    // A moving sensor: 2 frames, 0.3 m/s at 5 frames/s (section 6.3).
    let text = scene_text(R, 0.5, 1.0).replace("end_m = 1\n", "end_m = 1.1\nspeed_mps = 0.3\nfps = 5.0\n");
    std::fs::write(&scene_path, &text).unwrap();
    let out = dir.path().join("ring");
    let mut opts = RingRenderOptions {
        scene: scene_path,
        out: out.clone(),
        profile: "asodvs".into(),
        sets: vec![],
        frames: Some(2),
        seed: Some(9),
        previews: true,
        cancel: None,
    };
    let s = render_ring_dataset(&opts, &|_, _| {}).unwrap();
    assert_eq!(s.frames, 2);
    let ds = RingDataset::open(&out).unwrap();
    assert_eq!(ds.len(), 2);
    assert_eq!(ds.meta.baseline_m, 0.076);
    assert_eq!(ds.meta.seed, 9);
    // 0.3 m/s at 5 frames/s: 0.06 m between frames.
    assert!((ds.meta.frames[1].odometry_m - ds.meta.frames[0].odometry_m - 0.06).abs() < 1e-12);
    assert!((ds.meta.frames[0].odometry_m - 1.0).abs() < 1e-12);
    let f = ds.frame(1).unwrap();
    assert_eq!((f.width, f.height), (1280, 720));
    assert!(out.join("preview/000001_laser.png").is_file() && out.join("preview/000001_texture.png").is_file());
    assert!(out.join("scene.toml").is_file());
    // Replacing its own ring dataset is allowed ...
    opts.frames = Some(1);
    render_ring_dataset(&opts, &|_, _| {}).unwrap();
    assert_eq!(RingDataset::open(&out).unwrap().len(), 1);
    // ... a folder with a foreign file in it is not.
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let e = render_ring_dataset(&opts, &|_, _| {}).unwrap_err().to_string();
    assert!(e.contains("notes.txt"), "{e}");
    assert!(out.join("notes.txt").is_file());
}

#[test]
fn truth_of_a_rect_duct_lies_on_its_rectangle() {
    // The 500 x 600 mm duct of the laser-ring paper section 6.3.
    let text = scene_text(R, 0.5, 1.5).replace("to = \"b\"\n", "to = \"b\"\nshape = \"rect\"\nwidth_m = 0.50\nheight_m = 0.60\n");
    let sc = Scene::parse(&text, Path::new("duct.toml")).unwrap();
    let r = RingRenderer::new(&sc, RingProfile::load("asodvs", &ideal()).unwrap()).unwrap();
    let t = r.render(0, 1).unwrap().truth;
    assert_eq!(t.nominal, Some(Nominal::Rect { width_m: 0.5, height_m: 0.6 }));
    assert_eq!(t.missed, 0);
    for p in &t.cross_section {
        // On the rectangle |x| <= 0.25, |y| <= 0.30 with one side touched
        // (exact planar hits: round-off only).
        let m = (p[0].abs() / 0.25).max(p[1].abs() / 0.30);
        assert!((m - 1.0).abs() < 1e-9, "{p:?}");
    }
}

#[test]
fn truth_of_a_dent_names_it_and_the_section_shows_its_depth() {
    // A 10 mm dent on top (azimuth 90 degrees: up), 40 degrees wide, 0.3 m
    // long, at 1.5 m; the sensor 76 mm before it so the sheet cuts its centre.
    let text = scene_text(R, 0.5, 1.5 - 0.076).replace(
        "to = \"b\"\n",
        "to = \"b\"\n[[pipes.dents]]\nat_m = 1.5\nazimuth_deg = 90.0\ndepth_m = 0.010\nwidth_deg = 40.0\nlength_m = 0.30\n",
    );
    let sc = Scene::parse(&text, Path::new("dent.toml")).unwrap();
    let r = RingRenderer::new(&sc, RingProfile::load("asodvs", &ideal()).unwrap()).unwrap();
    let t = r.render(0, 1).unwrap().truth;
    assert_eq!(t.deformations.len(), 1);
    match &t.deformations[0] {
        tofpipe_core::ring::dataset::DeformationTruth::Dent { depth_m, width_deg, length_m, distance_m, azimuth_deg, .. } => {
            assert_eq!((*depth_m, *azimuth_deg), (0.010, 90.0));
            assert!((width_deg - 40.0).abs() < 1e-9 && (length_m - 0.30).abs() < 1e-12);
            // The plane is at 1.5 m: distance 0 up to the f64 sum 1.424 + 0.076.
            assert!(distance_m.abs() < 1e-12, "{distance_m}");
        }
        d => panic!("not a dent: {d:?}"),
    }
    // Largest inward deviation from R: the depth, at theta = 90 deg (up, y < 0).
    let (k, dev) = t.cross_section.iter().enumerate().map(|(k, p)| (k, R - p[0].hypot(p[1]))).max_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
    // The deformed wall is tessellated within 5e-5 m (sim::deform's
    // TESSELLATION_TOLERANCE_M); 1e-4 allowed.
    assert!((dev - 0.010).abs() < 1e-4, "{dev}");
    let p = t.cross_section[k];
    assert!(p[1] < 0.0 && p[0].abs() < 0.01, "{p:?}");
}
