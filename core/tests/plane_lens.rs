//! `tofpipe_core::plane_lens`: a lens and a range offset recovered from
//! the flatness of planes seen by a known wide lens (as the MLX75027
//! table top's), from the profile's pinhole and ranges read short. The
//! scene is shared with `benches/plane_lens.rs`.

use glam::DVec3;
use tofpipe_core::camera::{CameraModel, Distortion};
use tofpipe_core::plane::Plane;
use tofpipe_core::plane_lens::{PlaneLensError, PlaneLensOptions, fit_lens_to_planes};

/// A 640 x 480 camera with a wide lens (as the MLX75027 set's), and
/// the ranges of a wall, a table perpendicular to it and a block face,
/// less `delta` (the measured ranges read `delta` short).
pub fn scene(delta: f64, noise_m: f64) -> (CameraModel, Vec<f32>, Vec<Vec<usize>>, [Plane; 3]) {
    let (w, h) = (640usize, 480usize);
    let truth = CameraModel {
        width: w,
        height: h,
        fx: 300.0,
        fy: 300.0,
        cx: 319.5,
        cy: 239.5,
        distortion: Distortion { k1: -0.2, k2: 0.03, k3: 0.0, p1: 0.0, p2: 0.0 },
    };
    // Camera tilted 20 degrees down: the wall ahead, the table below.
    let t = 20f64.to_radians();
    let up = DVec3::new(0.0, -t.cos(), -t.sin()); // the table's normal (towards the camera's up)
    let fwd = DVec3::new(0.0, -t.sin(), t.cos()); // the wall's normal points back along it
    let wall = Plane { normal: -fwd, d: 0.45 };
    let table = Plane { normal: up, d: 0.06 };
    let block = Plane { normal: -(fwd + 0.8 * DVec3::X).normalize(), d: 0.28 };
    let mut rng = 12345u64;
    let mut gauss = || {
        // Box-Muller on a 64-bit LCG: seeded, repeatable.
        let mut u = || {
            rng = rng.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((rng >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let (a, b) = (u(), u());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    };
    let mut range = vec![f32::NAN; w * h];
    let mut regions = vec![Vec::new(), Vec::new(), Vec::new()];
    for row in 0..h {
        for col in 0..w {
            let i = row * w + col;
            let ray = truth.pixel_ray(col, row);
            let (region, plane) = if row < 200 {
                (0, &wall)
            } else if row > 330 && (100..540).contains(&col) {
                (1, &table)
            } else if (200..290).contains(&row) && (250..330).contains(&col) {
                (2, &block)
            } else {
                continue;
            };
            let Some(r) = plane.range_along_ray(ray) else { continue };
            range[i] = (r - delta + noise_m * gauss()) as f32;
            regions[region].push(i);
        }
    }
    (truth, range, regions, [wall, table, block])
}

pub fn start_camera(truth: &CameraModel) -> CameraModel {
    CameraModel { fx: 400.0, fy: 400.0, distortion: Distortion::default(), ..truth.clone() }
}

#[test]
fn recovers_the_lens_and_the_offset_from_three_exact_planes() {
    let (truth, range, regions, _) = scene(0.04, 0.0);
    let opts = PlaneLensOptions { fit_k2: true, perpendicular: vec![(0, 1)], ..PlaneLensOptions::default() };
    let fit = fit_lens_to_planes(&start_camera(&truth), &range, &regions, &opts).unwrap();
    // The start is 33 % off in focal length with no distortion and no
    // offset: the regions bend by centimetres.
    assert!(fit.start_rms_m.iter().any(|&r| r > 0.003), "{:?}", fit.start_rms_m);
    // Exact ranges (f32: 0.03 um at 0.5 m): the flat solution is the
    // true one, to well within what a simplex reaches.
    assert!((fit.camera.fx / truth.fx - 1.0).abs() < 0.003, "fx {}", fit.camera.fx);
    assert!((fit.camera.distortion.k1 - truth.distortion.k1).abs() < 0.01, "k1 {}", fit.camera.distortion.k1);
    assert!((fit.range_offset_m - 0.04).abs() < 0.0005, "delta {}", fit.range_offset_m);
    for r in &fit.regions {
        assert!(r.rms_m < 5e-5, "{:?}", fit.regions);
    }
    assert!((fit.pair_angles_deg[0] - 90.0).abs() < 0.1, "{:?}", fit.pair_angles_deg);
}

#[test]
fn noisy_planes_give_the_lens_within_the_noise() {
    // 3 mm of Gaussian range noise, as the MLX75027 set's per-pixel
    // noise: the lens within 2 %, the offset within 4 mm.
    let (truth, range, regions, _) = scene(0.02, 0.003);
    let opts = PlaneLensOptions { fit_k2: true, perpendicular: vec![(0, 1)], ..PlaneLensOptions::default() };
    let fit = fit_lens_to_planes(&start_camera(&truth), &range, &regions, &opts).unwrap();
    assert!((fit.camera.fx / truth.fx - 1.0).abs() < 0.02, "fx {}", fit.camera.fx);
    assert!((fit.range_offset_m - 0.02).abs() < 0.004, "delta {}", fit.range_offset_m);
    for r in &fit.regions {
        // The residual is the range error: the inliers of a 3-sigma
        // band keep 0.99 of the noise's RMS. 10 %: the sampled RMS of
        // 4000 points (2 %) plus the fitted plane's own error.
        let want = 0.99 * 0.003;
        assert!((r.rms_m / want - 1.0).abs() < 0.1, "{} vs {want}: {:?}", r.rms_m, fit.regions);
    }
}

#[test]
fn bad_input_is_an_error() {
    let (truth, range, regions, _) = scene(0.0, 0.0);
    let o = PlaneLensOptions::default();
    let e = fit_lens_to_planes(&truth, &range[..10], &regions, &o).unwrap_err();
    assert!(matches!(e, PlaneLensError::SizeMismatch { .. }));
    let e = fit_lens_to_planes(&truth, &range, &regions[..1], &o).unwrap_err();
    assert!(matches!(e, PlaneLensError::TooFewRegions(1)));
    let bad = PlaneLensOptions { perpendicular: vec![(0, 3)], ..o.clone() };
    assert!(matches!(fit_lens_to_planes(&truth, &range, &regions, &bad).unwrap_err(), PlaneLensError::BadPair { .. }));
    let mut r2 = regions.clone();
    r2[1] = vec![5, 6];
    assert!(matches!(fit_lens_to_planes(&truth, &range, &r2, &o).unwrap_err(), PlaneLensError::TooFewPoints { region: 1, .. }));
    r2[1] = vec![640 * 480];
    assert!(matches!(fit_lens_to_planes(&truth, &range, &r2, &o).unwrap_err(), PlaneLensError::PixelOutside { .. }));
}
