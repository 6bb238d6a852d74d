//! The lens fit (`tofpipe_core::lens_fit`) against seeded random truth:
//! rays generated through a known camera model, with noise and outliers.

use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};
use tofpipe_core::camera::{CameraModel, Distortion};
use tofpipe_core::lens_fit::{LensFitOptions, LensTerms, PixelRays, fit_lens, pinhole, projection_rms_px};

const W: usize = 176;
const H: usize = 144;
/// Per-axis noise of the rays, px (the 0.05 px).
const NOISE_PX: f64 = 0.05;
/// Share of outlier pixels.
const OUTLIERS: f64 = 0.05;

/// A camera drawn from the realistic range of the issue: fx 150 - 600 px,
/// fy within 3 % of fx (a non-square pixel, assumed range), the principal
/// point within 5 % of the image size of the centre, k1 in -0.9 .. 0.3, k2
/// in -0.5 .. 0.8. Draws whose lens folds the image or looks beyond 75
/// degrees (`CameraModel::validate`: strong barrel distortion with a short
/// focal length) are drawn again: no camera has them.
fn draw_camera(rng: &mut rand_pcg::Pcg64) -> CameraModel {
    loop {
        let fx = rng.random_range(150.0..600.0);
        let cam = CameraModel {
            width: W,
            height: H,
            fx,
            fy: fx * rng.random_range(0.97..1.03),
            cx: (W as f64 - 1.0) / 2.0 + rng.random_range(-0.05..0.05) * W as f64,
            cy: (H as f64 - 1.0) / 2.0 + rng.random_range(-0.05..0.05) * H as f64,
            distortion: Distortion { k1: rng.random_range(-0.9..0.3), k2: rng.random_range(-0.5..0.8), ..Default::default() },
        };
        if cam.validate().is_ok() {
            return cam;
        }
    }
}

/// Every pixel's ray through `cam`, from the pixel centre moved by
/// Gaussian noise; an outlier's ray is that of a point 2 - 20 px away in a
/// random direction (another pixel's reading). Returns the rays and which
/// pixels are outliers.
fn noisy_rays(cam: &CameraModel, rng: &mut rand_pcg::Pcg64) -> (PixelRays, Vec<bool>) {
    let normal = Normal::new(0.0, NOISE_PX).unwrap();
    let mut rays = Vec::with_capacity(W * H);
    let mut outlier = Vec::with_capacity(W * H);
    for row in 0..H {
        for col in 0..W {
            let (mut u, mut v) = (col as f64 + normal.sample(rng), row as f64 + normal.sample(rng));
            let bad = rng.random_bool(OUTLIERS);
            if bad {
                let (d, a) = (rng.random_range(2.0..20.0), rng.random_range(0.0..std::f64::consts::TAU));
                u += d * a.cos();
                v += d * a.sin();
            }
            rays.push(cam.ray(u, v));
            outlier.push(bad);
        }
    }
    (PixelRays::new(W, H, rays, vec![1.0; W * H]).unwrap(), outlier)
}

/// Largest distance (px) over every pixel between its centre and where its
/// true ray lands through `fit`.
fn max_projection_error_px(truth: &CameraModel, fit: &CameraModel) -> f64 {
    let mut worst = 0.0f64;
    for row in 0..H {
        for col in 0..W {
            let (u, v) = fit.project(truth.pixel_ray(col, row)).unwrap();
            worst = worst.max((u - col as f64).hypot(v - row as f64));
        }
    }
    worst
}

#[test]
fn recovers_seeded_lenses_from_noisy_rays_with_outliers() {
    println!(
        "seed | fx truth | fx err % | fy err % | cx err px | cy err px | k1 truth -> fit | k2 truth -> fit | rms px | max proj px | rejected"
    );
    for seed in 0..10u64 {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let truth = draw_camera(&mut rng);
        let (rays, outlier) = noisy_rays(&truth, &mut rng);
        // The start: a pinhole per axis, as estimate_camera gives.
        let start = pinhole(&rays).unwrap();
        let fit = fit_lens(&rays, &start, &LensFitOptions::default()).unwrap();
        let c = &fit.lens.camera;
        let efx = (c.fx / truth.fx - 1.0).abs();
        let efy = (c.fy / truth.fy - 1.0).abs();
        let (ecx, ecy) = ((c.cx - truth.cx).abs(), (c.cy - truth.cy).abs());
        let worst = max_projection_error_px(&truth, c);
        let n_out = outlier.iter().filter(|&&o| o).count();
        println!(
            "{seed} | {:.1} | {:.4} | {:.4} | {:.4} | {:.4} | {:.3} -> {:.3} | {:.3} -> {:.3} | {:.4} | {:.4} | {} of {n_out} outliers",
            truth.fx,
            100.0 * efx,
            100.0 * efy,
            ecx,
            ecy,
            truth.distortion.k1,
            c.distortion.k1,
            truth.distortion.k2,
            c.distortion.k2,
            fit.rms_px,
            worst,
            fit.rejected
        );
        // 0.5 %: the bound. Over 25 000 pixels with 0.05 px noise the
        // statistical error of fx is far smaller (about 1e-4 relative, the
        // k1 - fx correlation included; under 4e-5 over these seeds); an
        // outlier left in, or a wrong
        // wrong minimum, gives more.
        assert!(efx < 5e-3 && efy < 5e-3, "seed {seed}: fx, fy off by {efx:.2e}, {efy:.2e}");
        // 0.5 px: the bound; the noise alone gives under 1e-3 px.
        assert!(ecx < 0.5 && ecy < 0.5, "seed {seed}: cx, cy off by {ecx:.3}, {ecy:.3} px");
        // The inliers' 2-D error has rms sqrt(2) * 0.05 px; within 2x of it:
        // outliers left in would raise it far beyond (one of 2 - 20 px among
        // 1000 pixels already adds 0.06 - 0.6 px).
        let noise_rms = std::f64::consts::SQRT_2 * NOISE_PX;
        assert!(fit.rms_px < 2.0 * noise_rms, "seed {seed}: rms {:.4} px against noise {noise_rms:.4}", fit.rms_px);
        // k1 and k2 trade off against each other and fx: what they do is
        // held instead, every pixel's true ray within 0.1 px of its centre
        // through the fitted model (the fit's own error over 25 000 pixels of
        // 0.05 px noise is about 0.002 px at the centre and a few times that
        // at the corners, where the lens is least constrained).
        assert!(worst < 0.1, "seed {seed}: a true ray lands {worst:.4} px from its pixel");
        // Every outlier 2 px or more away is rejected (the limit is 5 sigma
        // = 0.25 px below the 0.5 px floor), and at most 1 % of the inliers:
        // a 2-D Gaussian exceeds 0.5 px = 10 sigma with probability e^-50.
        assert!(fit.rejected >= n_out && fit.rejected <= n_out + W * H / 100, "seed {seed}: rejected {} of {n_out}", fit.rejected);
    }
}

#[test]
fn a_distortion_free_camera_fits_to_a_pinhole() {
    // Exact rays of a pinhole: the fit finds k1 = k2 = 0 and the intrinsics
    // to rounding (1e-6 relative leaves room for the stopping rule).
    let truth = CameraModel { width: W, height: H, fx: 262.0, fy: 263.0, cx: 88.3, cy: 70.1, distortion: Default::default() };
    let rays = PixelRays::new(W, H, truth.pixel_rays(), vec![1.0; W * H]).unwrap();
    let fit = fit_lens(&rays, &pinhole(&rays).unwrap(), &LensFitOptions::default()).unwrap();
    let c = &fit.lens.camera;
    assert!((c.fx / truth.fx - 1.0).abs() < 1e-6 && (c.fy / truth.fy - 1.0).abs() < 1e-6, "{c:?}");
    assert!((c.cx - truth.cx).abs() < 1e-6 && (c.cy - truth.cy).abs() < 1e-6, "{c:?}");
    assert!(c.distortion.k1.abs() < 1e-6 && c.distortion.k2.abs() < 1e-6, "{c:?}");
    assert_eq!(fit.rejected, 0);
}

#[test]
fn finds_the_origin_of_points_that_do_not_start_at_the_optical_centre() {
    // The SR4000's export: points at 0.5 - 5 m along each pixel's ray from
    // an optical centre that is not the export's origin (1.1 cm behind it
    // there). With the origin fitted, the lens comes back exactly and the
    // origin to 1e-6 m (exact points; rounding only).
    let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
    let truth = CameraModel {
        width: W,
        height: H,
        fx: 252.5,
        fy: 252.5,
        cx: 87.5,
        cy: 71.5,
        distortion: Distortion { k1: -0.92, k2: 0.68, ..Default::default() },
    };
    let origin = DVec3::new(0.002, -0.001, -0.011);
    let points: Vec<DVec3> = truth.pixel_rays().iter().map(|r| origin + *r * rng.random_range(0.5..5.0)).collect();
    let rays = PixelRays::new(W, H, points, vec![1.0; W * H]).unwrap();
    let start = pinhole(&rays).unwrap();
    let opts = LensFitOptions { terms: LensTerms { origin: true, ..Default::default() }, ..Default::default() };
    let fit = fit_lens(&rays, &start, &opts).unwrap();
    assert!((fit.lens.origin - origin).length() < 1e-6, "{:?}", fit.lens.origin);
    assert!(projection_rms_px(&truth, &fit.lens.camera, 1) < 1e-6);
    // Without the origin the same points leave a residual of tenths of a
    // pixel that grows towards the image edge: a pixel's ray read off its
    // point is off by about fx x tz / z.
    let plain = fit_lens(&rays, &start, &LensFitOptions::default()).unwrap();
    assert!(plain.rms_px > 0.05, "{}", plain.rms_px);
}
