//! Stage 1 of the grasping paper's calibration (section II.B): checkerboard
//! corners in amplitude images ([`tofpipe_core::checkerboard`]) and Zhang's
//! method ([`tofpipe_core::zhang`]), on boards the test renders itself
//! through the core camera model: per pixel, 4 x 4 sub-pixel rays meet the
//! board plane in a known pose, the albedo of the square they hit is shaded
//! by the cosine of incidence, cos^4 vignetting and 1 / range^2, optionally
//! blurred by a Gaussian point spread, plus Gaussian noise. Every random
//! choice is seeded.

use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64;
use tofpipe_core::camera::{CameraModel, Distortion};
use tofpipe_core::checkerboard::{CheckerboardError, find_corners};
use tofpipe_core::zhang::{BoardGeometry, BoardPose, CalibrationOptions, ZhangError, calibrate};

/// 7 x 6 squares of 4 cm (odd x even: the orientation is unique), 6 x 5
/// inner corners: a square is 4 - 20 px wide at 0.5 - 1.2 m with the tilt.
const BOARD: BoardGeometry = BoardGeometry { inner: (6, 5), square_m: 0.04 };
/// Albedo of the dark and bright squares and of the wall behind the board
/// (assumed: printed black and white paper, a grey wall).
const DARK: f64 = 0.12;
const BRIGHT: f64 = 0.9;
const WALL: f64 = 0.45;

/// The SR3000's nominal camera: 176 x 144 pixels of 40 um behind an 8 mm
/// lens, principal point at the centre.
fn sr3000() -> CameraModel {
    CameraModel::centred(176, 144, 8e-3, 40e-6)
}

/// An SR4000-like lens: fx = fy = 252.55 px with a strong barrel (k1 =
/// -0.929, k2 = 0.74; the ray fit of a real SR4000's exported vectors).
fn sr4000() -> CameraModel {
    CameraModel {
        width: 176,
        height: 144,
        fx: 252.55,
        fy: 252.55,
        cx: 87.5,
        cy: 71.5,
        distortion: Distortion { k1: -0.929, k2: 0.74, ..Distortion::default() },
    }
}

/// Board albedo at board point `(x, y)`: the squares, a white margin of
/// half a square, the wall beyond.
fn albedo(x: f64, y: f64) -> f64 {
    let s = BOARD.square_m;
    let (nx, ny) = BOARD.inner;
    let (sx, sy) = ((x / s).floor() + 1.0, (y / s).floor() + 1.0);
    if sx >= 0.0 && sy >= 0.0 && sx <= nx as f64 && sy <= ny as f64 {
        return if (sx as i64 + sy as i64) % 2 == 0 { DARK } else { BRIGHT };
    }
    let m = 0.5 * s;
    if x >= -s - m && y >= -s - m && x <= nx as f64 * s + m && y <= ny as f64 * s + m { BRIGHT } else { WALL }
}

fn pose_matrix(p: &BoardPose) -> (DVec3, DVec3, DVec3) {
    // Columns: the board's x, y, z axes in the camera frame.
    (p.transform(DVec3::X) - p.translation, p.transform(DVec3::Y) - p.translation, p.normal())
}

/// Rendering settings.
#[derive(Clone, Copy)]
struct Render {
    noise: f64,
    psf_sigma_px: f64,
}

/// The amplitude image of the board in `pose` (module docs).
fn render(cam: &CameraModel, rays: &[DVec3], pose: &BoardPose, r: Render, rng: &mut Pcg64) -> Vec<f32> {
    let (ex, ey, n) = pose_matrix(pose);
    let t = pose.translation;
    let (w, h) = (cam.width, cam.height);
    let mut img = vec![0.0f64; w * h];
    for (i, px) in img.iter_mut().enumerate() {
        let mut s = 0.0;
        for d in &rays[16 * i..16 * i + 16] {
            let den = n.dot(*d);
            // A ray parallel to the board, or hitting it behind the camera,
            // sees the wall at 3 m.
            let (a, range, cos_i) = if den.abs() > 1e-9 && n.dot(t) / den > 0.0 {
                let range = n.dot(t) / den;
                let q = *d * range - t;
                (albedo(q.dot(ex), q.dot(ey)), range, den.abs())
            } else {
                (WALL, 3.0, 1.0)
            };
            s += a * cos_i * d.z.powi(4) * (0.8 / range).powi(2);
        }
        *px = s / 16.0;
    }
    if r.psf_sigma_px > 0.0 {
        img = blur(&img, w, h, r.psf_sigma_px);
    }
    let noise = Normal::new(0.0, r.noise).unwrap();
    img.iter().map(|v| (v + noise.sample(rng)) as f32).collect()
}

fn blur(img: &[f64], w: usize, h: usize, sigma: f64) -> Vec<f64> {
    let r = (3.0 * sigma).ceil() as isize;
    let k: Vec<f64> = (-r..=r).map(|d| (-(d * d) as f64 / (2.0 * sigma * sigma)).exp()).collect();
    let ks: f64 = k.iter().sum();
    let at = |im: &[f64], x: isize, y: isize| im[y.clamp(0, h as isize - 1) as usize * w + x.clamp(0, w as isize - 1) as usize];
    let mut tmp = vec![0.0; w * h];
    for y in 0..h as isize {
        for x in 0..w as isize {
            tmp[y as usize * w + x as usize] = (-r..=r).zip(&k).map(|(d, c)| c * at(img, x + d, y)).sum::<f64>() / ks;
        }
    }
    let mut out = vec![0.0; w * h];
    for y in 0..h as isize {
        for x in 0..w as isize {
            out[y as usize * w + x as usize] = (-r..=r).zip(&k).map(|(d, c)| c * at(&tmp, x, y + d)).sum::<f64>() / ks;
        }
    }
    out
}

/// 4 x 4 sub-pixel rays per pixel, row-major: one sample in each
/// quarter-pixel cell, at a random place in it (stratified jitter, seeded).
/// A regular 4 x 4 grid would put every pixel's samples at the same
/// offsets, so that an edge along a pixel row lands on the same quarter
/// pixel all along: a bias of up to 1/8 px that no corner estimate could
/// average out; the jitter makes it noise that does average out.
fn subpixel_rays(cam: &CameraModel) -> Vec<DVec3> {
    let mut rng = Pcg64::seed_from_u64(0x5eed);
    let mut out = Vec::with_capacity(cam.len() * 16);
    for row in 0..cam.height {
        for col in 0..cam.width {
            for k in 0..16 {
                let (a, b) = ((k % 4) as f64 + rng.random_range(0.0..1.0), (k / 4) as f64 + rng.random_range(0.0..1.0));
                out.push(cam.ray(col as f64 + a / 4.0 - 0.5, row as f64 + b / 4.0 - 0.5));
            }
        }
    }
    out
}

/// The bounding box (columns, rows) of every view's true corners.
fn covered_region(cam: &CameraModel, v: &Views) -> (usize, usize, usize, usize) {
    let pts: Vec<(f64, f64)> = v.poses.iter().flat_map(|p| true_corners(cam, p)).collect();
    let f = |g: fn(&(f64, f64)) -> f64, max: bool| {
        let it = pts.iter().map(g);
        if max { it.fold(f64::MIN, f64::max).floor() as usize } else { it.fold(f64::MAX, f64::min).ceil() as usize }
    };
    (f(|p| p.0, false), f(|p| p.0, true), f(|p| p.1, false), f(|p| p.1, true))
}

/// The projected true corners of `pose`.
fn true_corners(cam: &CameraModel, pose: &BoardPose) -> Vec<(f64, f64)> {
    BOARD.object_points().iter().map(|p| cam.project(pose.transform(*p)).unwrap()).collect()
}

/// `n` board poses at 0.5 - 1.2 m, tilted by 25 - 40 degrees about a
/// random axis in the board plane (a tilt sets the focal length apart from
/// the distance), turned about the normal at random, the whole
/// board with its margin inside the image, 3 px from the border.
fn poses(cam: &CameraModel, n: usize, rng: &mut Pcg64) -> Vec<BoardPose> {
    let s = BOARD.square_m;
    let (nx, ny) = BOARD.inner;
    let centre = DVec3::new((nx - 1) as f64 * s / 2.0, (ny - 1) as f64 * s / 2.0, 0.0);
    let outline = [
        (-1.5 * s, -1.5 * s),
        (nx as f64 * s + 0.5 * s, -1.5 * s),
        (-1.5 * s, ny as f64 * s + 0.5 * s),
        (nx as f64 * s + 0.5 * s, ny as f64 * s + 0.5 * s),
    ];
    let mut out = Vec::new();
    while out.len() < n {
        let roll = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
        let tilt = rng.random_range(25.0..40f64).to_radians();
        let axis_angle = rng.random_range(0.0..std::f64::consts::TAU);
        let axis = glam::DVec3::new(axis_angle.cos(), axis_angle.sin(), 0.0);
        let rot = glam::DQuat::from_axis_angle(axis, tilt) * glam::DQuat::from_rotation_z(roll);
        let dist = rng.random_range(0.5..1.2);
        // The aim cycles through the image's corners, edges and centre, so
        // that the corners of the frame see the board too.
        let k = out.len() % 9;
        let (au, av) = ([0.3, 0.5, 0.7][k % 3] * cam.width as f64, [0.3, 0.5, 0.7][k / 3] * cam.height as f64);
        let aim = cam.ray(au + rng.random_range(-8.0..8.0), av + rng.random_range(-8.0..8.0));
        let t = aim * dist / aim.z - rot * centre;
        let pose = BoardPose { rotation: rot.to_scaled_axis(), translation: t };
        let inside = outline.iter().all(|&(x, y)| {
            let p = pose.transform(DVec3::new(x, y, 0.0));
            cam.project(p).is_some_and(|(u, v)| u >= 3.0 && v >= 3.0 && u <= cam.width as f64 - 4.0 && v <= cam.height as f64 - 4.0)
        });
        if inside && pose.normal().dot(t) > 0.0 {
            out.push(pose);
        }
    }
    out
}

struct Views {
    poses: Vec<BoardPose>,
    images: Vec<Vec<f32>>,
}

fn views(cam: &CameraModel, n: usize, r: Render, seed: u64) -> Views {
    let mut rng = Pcg64::seed_from_u64(seed);
    let rays = subpixel_rays(cam);
    let poses = poses(cam, n, &mut rng);
    let images = poses.iter().map(|p| render(cam, &rays, p, r, &mut rng)).collect();
    Views { poses, images }
}

/// rms distance (px) between detected and true corners over every view.
fn corner_rms(cam: &CameraModel, v: &Views, found: &[Vec<(f64, f64)>]) -> f64 {
    let (mut s, mut n) = (0.0, 0);
    for (pose, f) in v.poses.iter().zip(found) {
        for (a, b) in true_corners(cam, pose).iter().zip(f) {
            s += (a.0 - b.0).powi(2) + (a.1 - b.1).powi(2);
            n += 1;
        }
    }
    (s / n as f64).sqrt()
}

fn detect_all(cam: &CameraModel, v: &Views) -> Vec<Vec<(f64, f64)>> {
    v.images
        .iter()
        .enumerate()
        .map(|(k, img)| find_corners(img, cam.width, cam.height, BOARD.inner).unwrap_or_else(|e| panic!("view {k}: {e}")))
        .collect()
}

/// Largest distance (px), over the pixels of `region` (columns
/// `region.0..=region.1`, rows `region.2..=region.3`), between where the
/// two lenses' distortions move the pixel's ray: the ray of each pixel
/// through `truth`, distorted by either lens, both through `truth`'s `K`.
fn max_distortion_difference_px(truth: &CameraModel, fit: &CameraModel, region: (usize, usize, usize, usize)) -> f64 {
    let mut worst: f64 = 0.0;
    for row in region.2..=region.3 {
        for col in region.0..=region.1 {
            let r = truth.pixel_ray(col, row);
            let (x, y) = (r.x / r.z, r.y / r.z);
            let (a, b) = (truth.distortion.distort(x, y), fit.distortion.distort(x, y));
            worst = worst.max((truth.fx * (a.0 - b.0)).hypot(truth.fy * (a.1 - b.1)));
        }
    }
    worst
}

/// Largest distance (px) over the frame between the pixel and its ray
/// through `truth` projected by `fit` (intrinsics and distortion together).
fn max_model_difference_px(truth: &CameraModel, fit: &CameraModel) -> f64 {
    let mut worst: f64 = 0.0;
    for row in 0..truth.height {
        for col in 0..truth.width {
            let (u, v) = fit.project(truth.pixel_ray(col, row)).unwrap();
            worst = worst.max((u - col as f64).hypot(v - row as f64));
        }
    }
    worst
}

/// Noise of 0.01 on a bright square's 0.9 at 0.8 m (the dark squares' 0.12
/// at 1.2 m and the vignetted corner read about 0.03: a signal-to-noise
/// ratio of 3 there, the low end of an SR3000's amplitude image).
const CLEAN: Render = Render { noise: 0.01, psf_sigma_px: 0.0 };

fn check_calibration(name: &str, truth: &CameraModel, seed: u64, opts: &CalibrationOptions) {
    let v = views(truth, 30, CLEAN, seed);
    let found = detect_all(truth, &v);
    let rms = corner_rms(truth, &v, &found);
    let cal = calibrate(&found, &BOARD, truth.width, truth.height, opts).unwrap();
    let c = &cal.camera;
    let frame = (0, truth.width - 1, 0, truth.height - 1);
    let covered = covered_region(truth, &v);
    let dist = max_distortion_difference_px(truth, c, covered);
    let dist_frame = max_distortion_difference_px(truth, c, frame);
    let model = max_model_difference_px(truth, c);
    println!(
        "{name}: corner rms {rms:.4} px; fx {:.3} fy {:.3} cx {:.3} cy {:.3} k1 {:.4} k2 {:.4}; closed form fx {:.2} fy {:.2} cx {:.2} cy {:.2}; reprojection rms {:.4} px; se fx {:.3} cx {:.3} k1 {:.4}; max distortion difference {dist:.4} px over the corners' box {covered:?}, {dist_frame:.4} px over the frame, max model difference {model:.4} px; {} iterations",
        c.fx,
        c.fy,
        c.cx,
        c.cy,
        c.distortion.k1,
        c.distortion.k2,
        cal.closed_form.fx,
        cal.closed_form.fy,
        cal.closed_form.cx,
        cal.closed_form.cy,
        cal.rms_px,
        cal.std_errors.fx,
        cal.std_errors.cx,
        cal.std_errors.k1,
        cal.iterations
    );
    // 0.5 %: the brief's tolerance. 30 views (the grasping paper used 50)
    // of 30 corners with ~0.06 px error: the standard error of fx is
    // about 0.3 % (15 views gave 0.5 %, too close to the tolerance; a
    // board of 6 x 5 corners that fills a fifth of a 176 x 144 image
    // determines the focal length only weakly).
    for (what, got, want) in [("fx", c.fx, truth.fx), ("fy", c.fy, truth.fy), ("cx", c.cx, truth.cx), ("cy", c.cy, truth.cy)] {
        assert!((got - want).abs() <= 0.005 * want, "{name}: {what} {got} vs {want}");
    }
    // 0.1 px over the box the corners cover (900 corners of ~0.06 px
    // error): beyond it, in the frame's corners that no board reached, the
    // polynomial is extrapolated and the difference is printed, not
    // asserted.
    assert!(dist < 0.1, "{name}: distortion differs by {dist} px");
    // The reprojection rms is the corner noise (rms of both axes) less
    // what the fit absorbs: it must stay within 1.5 times the detector's
    // rms against the truth, else the model does not fit.
    assert!(cal.rms_px <= 1.5 * rms + 1e-3, "{name}: reprojection rms {} vs corner rms {rms}", cal.rms_px);
    // The poses: each translation within 1 % of its range (0.5 % focal
    // error scales the distance by as much), rotation within 1 degree.
    for (k, (got, want)) in cal.poses.iter().zip(&v.poses).enumerate() {
        let dt = (got.translation - want.translation).length();
        assert!(dt < 0.01 * want.translation.length(), "{name}: view {k}: translation off by {dt} m");
        let angle = glam::DQuat::from_scaled_axis(got.rotation).angle_between(glam::DQuat::from_scaled_axis(want.rotation));
        assert!(angle.to_degrees() < 1.0, "{name}: view {k}: rotation off by {} degrees", angle.to_degrees());
    }
    // The standard errors are those of a fit to noise of the corners'
    // size: each true value within 5 standard errors.
    let se = cal.std_errors;
    for (what, got, want, e) in [("fx", c.fx, truth.fx, se.fx), ("cx", c.cx, truth.cx, se.cx), ("cy", c.cy, truth.cy, se.cy)] {
        assert!(e > 0.0 && (got - want).abs() <= 5.0 * e, "{name}: {what} {got} vs {want}, standard error {e}");
    }
}

#[test]
fn sr3000_intrinsics_recovered_from_rendered_boards() {
    check_calibration("sr3000", &sr3000(), 11, &CalibrationOptions::default());
}

#[test]
fn sr4000_barrel_lens_recovered_from_rendered_boards() {
    check_calibration("sr4000", &sr4000(), 12, &CalibrationOptions::default());
}

#[test]
fn corners_match_the_projected_truth() {
    for (name, cam, seed) in [("sr3000", sr3000(), 21u64), ("sr4000", sr4000(), 22)] {
        let v = views(&cam, 12, CLEAN, seed);
        let found = detect_all(&cam, &v);
        let rms = corner_rms(&cam, &v, &found);
        let worst = v
            .poses
            .iter()
            .zip(&found)
            .flat_map(|(p, f)| true_corners(&cam, p).into_iter().zip(f.clone()).map(|(a, b)| (a.0 - b.0).hypot(a.1 - b.1)))
            .fold(0.0, f64::max);
        println!("{name}: corner rms {rms:.4} px, worst {worst:.4} px over {} views", found.len());
        // 0.1 px rms (the brief's figure): at noise 0.01 a corner's
        // gradient estimate over a window of ~20 pixels is good to a few
        // hundredths of a pixel; an order, orientation or refinement bug
        // is off by a square (5 - 15 px) or by tenths of a pixel.
        assert!(rms < 0.1, "{name}: corner rms {rms}");
        // No corner off by more than 0.4 px: a mismatch is a whole square.
        assert!(worst < 0.4, "{name}: worst corner {worst}");
    }
}

#[test]
fn corners_found_through_a_blurring_lens_and_heavier_noise() {
    // What the simulator's SR3000 gives: a point spread of 1 px (sigma)
    // and three times the noise (SNR below 2 on the far dark squares).
    let cam = sr3000();
    let r = Render { noise: 0.03, psf_sigma_px: 1.0 };
    let v = views(&cam, 30, r, 31);
    let found = detect_all(&cam, &v);
    let rms = corner_rms(&cam, &v, &found);
    println!("blur 1 px, noise 0.03: corner rms {rms:.4} px");
    // A blurred corner stays point-symmetric, so the refinement stays
    // unbiased; three times the noise and the blur double the error: 0.2 px.
    assert!(rms < 0.2, "corner rms {rms}");
    let cal = calibrate(&found, &BOARD, cam.width, cam.height, &CalibrationOptions::default()).unwrap();
    println!("blur 1 px, noise 0.03: {:?}, standard errors {:?}", cal.camera, cal.std_errors);
    // 1.5 %: three times the clean tolerance for about twice the corner
    // error, and the truth within 4 standard errors.
    let se = cal.std_errors;
    assert!((cal.camera.fx - cam.fx).abs() < (0.015 * cam.fx).min(4.0 * se.fx), "{:?} {se:?}", cal.camera);
    assert!((cal.camera.cx - cam.cx).abs() < (0.015 * cam.cx).min(4.0 * se.cx), "{:?} {se:?}", cal.camera);
}

#[test]
fn k3_and_tangential_terms_fitted_when_asked() {
    // A lens with tangential terms (a tilted chip): fitted only when asked.
    let mut cam = sr3000();
    cam.distortion = Distortion { k1: -0.25, k2: 0.1, k3: 0.0, p1: 0.002, p2: -0.003 };
    let v = views(&cam, 12, CLEAN, 41);
    let found = detect_all(&cam, &v);
    let plain = calibrate(&found, &BOARD, cam.width, cam.height, &CalibrationOptions::default()).unwrap();
    let full =
        calibrate(&found, &BOARD, cam.width, cam.height, &CalibrationOptions { k3: true, tangential: true, ..Default::default() }).unwrap();
    println!(
        "tangential lens: plain rms {:.4} px ({:?}); full rms {:.4} px ({:?}), se p1 {:.5}",
        plain.rms_px, plain.camera.distortion, full.rms_px, full.camera.distortion, full.std_errors.p1
    );
    assert_eq!((plain.camera.distortion.p1, plain.camera.distortion.k3), (0.0, 0.0));
    // p = 0.002 moves the image corner by ~0.3 px: the plain fit leaves
    // that in its residuals; the full fit does not.
    assert!(full.rms_px < plain.rms_px, "{} vs {}", full.rms_px, plain.rms_px);
    // Each tangential term within 4 of its standard errors (a fit to
    // Gaussian corner noise; the terms are weakly determined by boards in
    // the middle of the image, so the standard error, not the value, sets
    // the scale).
    let (d, se) = (full.camera.distortion, full.std_errors);
    assert!(se.p1 > 0.0 && (d.p1 - 0.002).abs() < 4.0 * se.p1, "{d:?} {se:?}");
    assert!(se.p2 > 0.0 && (d.p2 + 0.003).abs() < 4.0 * se.p2, "{d:?} {se:?}");
}

#[test]
fn no_board_gives_the_typed_error() {
    let (w, h) = (176, 144);
    let uniform = vec![0.5f32; w * h];
    assert_eq!(find_corners(&uniform, w, h, BOARD.inner), Err(CheckerboardError::NoContrast));
    let nan = vec![f32::NAN; w * h];
    assert_eq!(find_corners(&nan, w, h, BOARD.inner), Err(CheckerboardError::NoContrast));
    for seed in 0..5u64 {
        let mut rng = Pcg64::seed_from_u64(seed);
        let noise: Vec<f32> = (0..w * h).map(|_| rng.random_range(0.0..1.0)).collect();
        let e = find_corners(&noise, w, h, BOARD.inner).unwrap_err();
        assert!(matches!(e, CheckerboardError::NotFound { .. }), "seed {seed}: {e:?}");
        // A smooth random field (blurred noise) has real saddles.
        let smooth: Vec<f32> =
            blur(&noise.iter().map(|&v| f64::from(v)).collect::<Vec<_>>(), w, h, 3.0).iter().map(|&v| v as f32).collect();
        let e = find_corners(&smooth, w, h, BOARD.inner).unwrap_err();
        assert!(matches!(e, CheckerboardError::NotFound { .. }), "seed {seed}: {e:?}");
    }
    // A board of another size than the one asked for is not found.
    let v = views(&sr3000(), 2, CLEAN, 51);
    for img in &v.images {
        assert!(matches!(find_corners(img, w, h, (8, 5)), Err(CheckerboardError::NotFound { .. })));
        assert!(matches!(find_corners(img, w, h, (4, 3)), Err(CheckerboardError::NotFound { .. })));
        assert_eq!(find_corners(img, w, h, (6, 6)), Err(CheckerboardError::Ambiguous { nx: 6, ny: 6 }));
        assert!(matches!(find_corners(img, w, h - 1, BOARD.inner), Err(CheckerboardError::Size { .. })));
        assert!(matches!(find_corners(img, w, h, (1, 6)), Err(CheckerboardError::TooSmall { .. })));
    }
}

#[test]
fn nan_pixels_are_tolerated() {
    let cam = sr3000();
    let mut v = views(&cam, 6, CLEAN, 61);
    let mut rng = Pcg64::seed_from_u64(62);
    for img in &mut v.images {
        // 2 % scattered invalid pixels and a 4 x 4 hole.
        for px in img.iter_mut() {
            if rng.random_range(0.0..1.0) < 0.02 {
                *px = f32::NAN;
            }
        }
        for y in 20..24 {
            for x in 30..34 {
                img[y * cam.width + x] = f32::NAN;
            }
        }
    }
    let found = detect_all(&cam, &v);
    let rms = corner_rms(&cam, &v, &found);
    println!("2 % NaN pixels: corner rms {rms:.4} px");
    // A filled pixel near a corner carries its neighbours' mean: 0.15 px,
    // 1.5 times the clean tolerance.
    assert!(rms < 0.15, "{rms}");
}

#[test]
fn calibration_refuses_bad_views() {
    let cam = sr3000();
    let mut rng = Pcg64::seed_from_u64(71);
    let poses = poses(&cam, 4, &mut rng);
    let corners: Vec<Vec<(f64, f64)>> = poses.iter().map(|p| true_corners(&cam, p)).collect();
    let opts = CalibrationOptions::default();
    assert_eq!(calibrate(&corners[..2], &BOARD, 176, 144, &opts).unwrap_err(), ZhangError::TooFewViews { got: 2, need: 3 });
    assert_eq!(calibrate(&[], &BOARD, 176, 144, &opts).unwrap_err(), ZhangError::TooFewViews { got: 0, need: 3 });
    let mut short = corners.clone();
    short[1].pop();
    assert_eq!(calibrate(&short, &BOARD, 176, 144, &opts).unwrap_err(), ZhangError::CornerCount { view: 1, got: 29, expected: 30 });
    let mut nan = corners.clone();
    nan[2][7].0 = f64::NAN;
    assert_eq!(calibrate(&nan, &BOARD, 176, 144, &opts).unwrap_err(), ZhangError::NonFinite { view: 2, corner: 7 });
    // Four copies of one view do not determine the intrinsics: an error
    // or some camera, never a panic.
    let same = vec![corners[0].clone(); 4];
    let _ = calibrate(&same, &BOARD, 176, 144, &opts);
    // Exact corners: the fit is exact (1e-6 px, the LM's stopping point).
    let exact = calibrate(&corners, &BOARD, 176, 144, &opts).unwrap();
    assert!(exact.rms_px < 1e-6, "{}", exact.rms_px);
    assert!((exact.camera.fx - 200.0).abs() < 1e-4 && (exact.camera.cx - 87.5).abs() < 1e-4, "{:?}", exact.camera);
}
