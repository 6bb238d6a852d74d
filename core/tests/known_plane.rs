//! Calibration stage 3 (the on-line correction to a known table board)
//! against seeded synthetic frames: a board measured shifted and tilted,
//! with objects standing on it and range noise.

use glam::{DMat3, DVec3};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use tofpipe_core::camera::CameraModel;
use tofpipe_core::known_plane::{KnownPlaneCorrection, KnownPlaneError, KnownPlaneSettings};
use tofpipe_core::plane::Plane;

/// The sr3000 camera (176 x 144, fx = fy = 200 px) looking down 35
/// degrees at a table 0.43 m below it; the table in the camera frame.
fn setup() -> (CameraModel, Vec<DVec3>, Plane) {
    let cam = CameraModel::centred(176, 144, 0.008, 40e-6);
    let rays = cam.pixel_rays();
    // World z up; the camera's optical axis 35 degrees below horizontal.
    let tilt = 35f64.to_radians();
    let n_cam = DMat3::from_rotation_x(tilt) * DVec3::new(0.0, -1.0, 0.0);
    let table = Plane::from_normal_point(n_cam, n_cam * -0.43).unwrap();
    (cam, rays, table)
}

/// A frame of `truth` (the board as the camera measures it) with a box
/// 8 cm high standing on it over the pixels `box_px`, and noise.
fn frame(rays: &[DVec3], truth: &Plane, box_px: impl Fn(usize) -> bool, sigma: f64, seed: u64) -> Vec<f32> {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let noise = Normal::new(0.0, sigma).unwrap();
    rays.iter()
        .enumerate()
        .map(|(i, u)| {
            let Some(t) = truth.range_along_ray(*u) else { return 0.0 };
            // The box's top: 8 cm nearer than the board along its normal.
            let raised = Plane { normal: truth.normal, d: truth.d - 0.08 };
            let t = if box_px(i) { raised.range_along_ray(*u).unwrap_or(t) } else { t };
            (t + noise.sample(&mut rng)) as f32
        })
        .collect()
}

/// Seeded boards measured up to 7.5 cm off and 4 degrees tilted, a fifth
/// of the view covered by objects: the fit recovers the tilt within 0.05
/// degrees (2 mm noise over ~20 000 pixels leaves
/// far less; the bound is the objects' edge pixels the band may take),
/// and the corrected board lies on the known one within 3 mm rms (the
/// 2 mm noise itself, plus 1 mm for the fit's error).
#[test]
fn a_shifted_tilted_board_is_corrected_onto_the_known_one() {
    let (cam, rays, known) = setup();
    for seed in 0..6u64 {
        let shift = 0.015 * (seed as f64) - 0.0375 + 0.075 * (seed % 2) as f64 * 0.5;
        let tilt = (1.0 + seed as f64 * 0.5).to_radians();
        // A turn about an axis in the board's plane tilts it by `tilt`.
        let a = DVec3::new(1.0, 0.3 * seed as f64, 0.0);
        let axis = (a - known.normal * a.dot(known.normal)).normalize();
        let n = glam::DQuat::from_axis_angle(axis, tilt) * known.normal;
        let centre = rays[72 * 176 + 88] * known.range_along_ray(rays[72 * 176 + 88]).unwrap();
        // Measured board: through the centre point moved `shift` away from the camera.
        let measured = Plane::from_normal_point(n, centre - known.normal * shift).unwrap();
        let box_px = |i: usize| {
            let (c, r) = (i % cam.width, i / cam.width);
            (40..80).contains(&c) && (60..100).contains(&r) || (110..150).contains(&c) && (30..70).contains(&r)
        };
        let mut range = frame(&rays, &measured, box_px, 0.002, seed);
        let c = KnownPlaneCorrection::fit(&rays, &range, &known, &KnownPlaneSettings::default()).unwrap();
        assert!((c.tilt_rad - tilt).abs() < 0.05f64.to_radians(), "seed {seed}: tilt {} vs {}", c.tilt_rad.to_degrees(), tilt.to_degrees());
        assert!(c.rms_before_m > 0.005, "seed {seed}: the board was off: {}", c.rms_before_m);
        assert!(c.rms_after_m < 0.003, "seed {seed}: rms after {}", c.rms_after_m);
        assert!(c.inliers.iter().all(|&i| !box_px(i)), "seed {seed}: an object pixel is an inlier of the board");
        c.apply(&rays, &mut range).unwrap();
        let off: Vec<f64> =
            (0..rays.len()).filter(|&i| !box_px(i) && range[i] > 0.0).map(|i| known.signed_distance(rays[i] * range[i] as f64)).collect();
        let rms = (off.iter().map(|d| d * d).sum::<f64>() / off.len() as f64).sqrt();
        assert!(rms < 0.003, "seed {seed}: corrected board rms {rms}");
    }
}

/// The shift is measured along the known normal at the board's centroid:
/// a pure shift of 5 cm away from the camera reads +5 cm (within 1 mm:
/// noise-free, the fit is exact to the f32 ranges).
#[test]
fn a_pure_shift_reads_as_its_distance() {
    let (_, rays, known) = setup();
    let measured = Plane { normal: known.normal, d: known.d + 0.05 };
    let range = frame(&rays, &measured, |_| false, 0.0, 0);
    let c = KnownPlaneCorrection::fit(&rays, &range, &known, &KnownPlaneSettings::default()).unwrap();
    assert!((c.shift_m - 0.05).abs() < 1e-3, "{}", c.shift_m);
    assert!(c.tilt_rad < 1e-4, "{}", c.tilt_rad);
}

/// A frame with no table in view (a wall 3 m away) is a reported failure,
/// as are mismatched sizes.
#[test]
fn no_table_is_a_reported_failure() {
    let (_, rays, known) = setup();
    let range = vec![3.0f32; rays.len()];
    match KnownPlaneCorrection::fit(&rays, &range, &known, &KnownPlaneSettings::default()) {
        Err(e @ KnownPlaneError::NotSeen { .. }) => assert!(e.to_string().contains("is there a table in view"), "{e}"),
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        KnownPlaneCorrection::fit(&rays[1..], &range, &known, &KnownPlaneSettings::default()),
        Err(KnownPlaneError::SizeMismatch { .. })
    ));
    let nan = vec![f32::NAN; rays.len()];
    assert!(KnownPlaneCorrection::fit(&rays, &nan, &known, &KnownPlaneSettings::default()).is_err());
}
