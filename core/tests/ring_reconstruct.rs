//! The laser-ring profiler's library from stripe to deformation
//! (`tofpipe_core::ring::{stripe, link, reconstruct, section, deform}`):
//! the laser-ring paper's eqs. 9-13 and the project's deformation
//! definitions, on synthetic images and sections whose answer is known.

use glam::{DQuat, DVec3};
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64;
use std::f64::consts::{PI, TAU};
use tofpipe_core::ring::RingError;
use tofpipe_core::ring::camera::OmniCamera;
use tofpipe_core::ring::deform::{self, DeformParams, Deformations, NominalKind};
use tofpipe_core::ring::link::{self, LinkParams};
use tofpipe_core::ring::reconstruct::{self, CrossSection, PlyFormat, PointCloud};
use tofpipe_core::ring::section;
use tofpipe_core::ring::stripe::{self, LaserImage, StripeParams, StripePoint, gaussian_peak_offset};

const BASELINE: f64 = 0.076;

/// Renders a laser image: at each pixel, `amp exp(-(rho - rho_s(theta))^2 /
/// (2 sigma^2)) + background`, with `rho`, `theta` the pixel's sensor-plane
/// radius and azimuth (atan2(-y, -x)), `rho_s` the stripe's radius there.
fn render(cam: &OmniCamera, sigma: f64, amp: f64, background: f64, rho_s: impl Fn(f64) -> Option<f64>) -> Vec<f32> {
    let mut img = vec![background as f32; cam.width * cam.height];
    for v in 0..cam.height {
        for u in 0..cam.width {
            let s = cam.pixel_to_sensor(u as f64, v as f64);
            let rho = s[0].hypot(s[1]);
            if !(rho > cam.rho_min_px - 10.0 && rho < cam.rho_max_px + 10.0) {
                continue;
            }
            let theta = reconstruct::azimuth(s[0], s[1]);
            if let Some(rs) = rho_s(theta) {
                let x = (rho - rs) / sigma;
                if x.abs() < 8.0 {
                    img[v * cam.width + u] += (amp * (-0.5 * x * x).exp()) as f32;
                }
            }
        }
    }
    img
}

/// The 500 x 600 mm duct's wall distance along azimuth `theta` (sensor
/// direction (-cos, -sin)).
fn duct_radius(theta: f64, w: f64, h: f64) -> f64 {
    let (c, s) = (theta.cos().abs(), theta.sin().abs());
    let tx = if c > 1e-12 { 0.5 * w / c } else { f64::INFINITY };
    let ty = if s > 1e-12 { 0.5 * h / s } else { f64::INFINITY };
    tx.min(ty)
}

/// Eq. 10 on sampled Gaussian stripes: exact (to rounding) without a
/// background, within 0.05 px with a constant background that the median
/// of the profile estimates and subtracts, as the extractor does.
#[test]
fn eq10_subpixel_on_gaussian_stripes() {
    let (mut worst_clean, mut worst_bg) = (0.0f64, 0.0f64);
    for seed in 0..16 {
        let mut rng = Pcg64::seed_from_u64(seed);
        for _ in 0..1000 {
            let centre = 50.0 + rng.random_range(-0.5..0.5);
            let sigma = rng.random_range(0.8..3.0);
            let amp = rng.random_range(0.1..1000.0);
            let bg = rng.random_range(0.0..0.5) * amp;
            let g = |i: usize| amp * (-0.5 * ((i as f64 - centre) / sigma).powi(2)).exp();
            let clean: Vec<f64> = (0..101).map(g).collect();
            let i = (0..101).max_by(|&a, &b| clean[a].total_cmp(&clean[b])).unwrap();
            let d = gaussian_peak_offset(clean[i - 1], clean[i], clean[i + 1]).unwrap();
            worst_clean = worst_clean.max((i as f64 + d - centre).abs());
            let with_bg: Vec<f64> = clean.iter().map(|x| x + bg).collect();
            let mut sorted = with_bg.clone();
            sorted.sort_by(f64::total_cmp);
            let med = sorted[50];
            let d = gaussian_peak_offset(with_bg[i - 1] - med, with_bg[i] - med, with_bg[i + 1] - med).unwrap();
            worst_bg = worst_bg.max((i as f64 + d - centre).abs());
        }
    }
    // ln of a Gaussian is a parabola: eq. 10 is exact up to rounding.
    assert!(worst_clean < 1e-9, "clean {worst_clean}");
    // The median of 101 samples is the background plus the Gaussian's tail
    // at ~25 px (< 1e-30 amp): the residual bias is far below the bound.
    assert!(worst_bg < 0.05, "with background {worst_bg}");
    // Rejections: non-positive values, a non-peak, a flat top.
    assert_eq!(gaussian_peak_offset(0.0, 1.0, 0.5), None);
    assert_eq!(gaussian_peak_offset(0.5, 1.0, -0.1), None);
    assert_eq!(gaussian_peak_offset(1.2, 1.0, 0.5), None);
    assert_eq!(gaussian_peak_offset(1.0, 1.0, 1.0), None);
    assert_eq!(gaussian_peak_offset(f64::NAN, 1.0, 0.5), None);
    // A symmetric triple peaks at 0.
    assert_eq!(gaussian_peak_offset(0.5, 1.0, 0.5), Some(0.0));
}

/// A ring image of a known radius: the extracted rho is within 0.05 px at
/// every azimuth (1440 azimuths), for several widths and radii.
#[test]
fn ring_image_radius_at_every_azimuth() {
    let cam = OmniCamera::asodvs();
    let params = StripeParams::default();
    for (rho_true, sigma) in [(300.0, 1.5), (265.3, 1.0), (316.6, 2.5), (250.25, 0.8)] {
        let img = render(&cam, sigma, 1.0, 0.02, |_| Some(rho_true));
        let image = LaserImage::new(cam.width, cam.height, &img).unwrap();
        let s = stripe::extract(&cam, &image, &params).unwrap();
        assert_eq!(s.points.len(), 1440);
        let mut worst = 0.0f64;
        for (k, p) in s.points.iter().enumerate() {
            let p = p.unwrap_or_else(|| panic!("rho {rho_true}: azimuth {k} has no point"));
            worst = worst.max((p.rho_px - rho_true).abs());
            assert!((p.azimuth_rad - k as f64 * TAU / 1440.0).abs() < 1e-12);
            // (u, v) is the pixel of (rho, azimuth).
            assert!((cam.pixel_rho(p.u, p.v) - p.rho_px).abs() < 1e-9);
            assert!(
                (reconstruct::azimuth(cam.pixel_to_sensor(p.u, p.v)[0], cam.pixel_to_sensor(p.u, p.v)[1]) - p.azimuth_rad).abs() < 1e-9
                    || k == 0
            );
        }
        // The 0.05 px; bilinear interpolation of the ring is the
        // only error source (eq. 10 is exact on the radial Gaussian).
        assert!(worst < 0.05, "rho {rho_true}, sigma {sigma}: worst {worst} px");
        eprintln!("ring rho {rho_true} sigma {sigma}: worst |rho error| {worst:.4} px");
    }
}

/// Noise sets the threshold; NaN pixels are ignored; no laser is a
/// reported failure, never a panic.
#[test]
fn bad_images_are_reported_not_panicked() {
    let cam = OmniCamera::asodvs();
    let params = StripeParams::default();
    // Noise 0.01 around the ring: the MAD estimate finds it.
    let mut img = render(&cam, 1.5, 1.0, 0.1, |_| Some(290.0));
    let mut rng = Pcg64::seed_from_u64(7);
    let normal = Normal::new(0.0, 0.01).unwrap();
    for x in img.iter_mut() {
        *x += normal.sample(&mut rng) as f32;
    }
    // NaN pixels everywhere off the ring.
    for k in 0..5000 {
        let i = (k * 7919) % img.len();
        let (u, v) = ((i % cam.width) as f64, (i / cam.width) as f64);
        if (cam.pixel_rho(u, v) - 290.0).abs() > 8.0 {
            img[i] = f32::NAN;
        }
    }
    let image = LaserImage::new(cam.width, cam.height, &img).unwrap();
    let s = stripe::extract(&cam, &image, &params).unwrap();
    // 1.4826 MAD of N(0.1, 0.01) plus a ring covering ~3 % of the annulus:
    // within 20 % of 0.01.
    assert!((s.noise - 0.01).abs() < 0.002, "noise {}", s.noise);
    assert!((s.background - 0.1).abs() < 0.002, "background {}", s.background);
    assert_eq!(s.found(), 1440);
    let worst = s.points.iter().flatten().map(|p| (p.rho_px - 290.0).abs()).fold(0.0, f64::max);
    // Noise 0.01 on a unit peak: eq. 10's error is ~ sigma_n sigma / amp ~
    // 0.02 px; 0.1 px is five times that.
    assert!(worst < 0.1, "worst {worst}");

    let dark = vec![0.0f32; cam.width * cam.height];
    let e = stripe::extract(&cam, &LaserImage::new(cam.width, cam.height, &dark).unwrap(), &params).unwrap_err();
    assert!(matches!(e, RingError::NoStripe(_)), "{e}");
    assert_eq!(
        e.to_string(),
        "no laser stripe: no azimuth has a sample above 0.000000e0 (background 0.000000e0 + max(5 x noise 0.000000e0, 0))"
    );
    let nan = vec![f32::NAN; cam.width * cam.height];
    let e = stripe::extract(&cam, &LaserImage::new(cam.width, cam.height, &nan).unwrap(), &params).unwrap_err();
    assert_eq!(e.to_string(), "no laser stripe: no finite pixel inside the mirror's annulus");
    let e = LaserImage::new(10, 10, &dark).unwrap_err();
    assert_eq!(e.to_string(), "image: 921600 values for a 10 x 10 image");
    let small = vec![0.0f32; 100];
    let e = stripe::extract(&cam, &LaserImage::new(10, 10, &small).unwrap(), &params).unwrap_err();
    assert_eq!(e.to_string(), "image: 10 x 10 image for a 1280 x 720 camera");
    let bad = StripeParams { azimuth_step_deg: 0.0, ..StripeParams::default() };
    assert_eq!(
        stripe::extract(&cam, &LaserImage::new(cam.width, cam.height, &dark).unwrap(), &bad).unwrap_err().to_string(),
        "invalid parameter: stripe.azimuth_step_deg = 0 must be in (0, 90]"
    );
    // An empty section: the fits and the deformation measure report it.
    let empty = CrossSection { points: vec![], azimuths: vec![] };
    let e = deform::measure(&empty, NominalKind::Circle, &DeformParams::default()).unwrap_err();
    assert_eq!(e.to_string(), "fit failed: 0 points; a shape fit needs at least 12");
}

/// Gaps of 1..=max_gap_steps azimuths are closed by interpolation, longer
/// ones are left open.
#[test]
fn link_closes_gaps_up_to_the_documented_size() {
    let cam = OmniCamera::asodvs();
    let step_deg = 1.0;
    let params = StripeParams { azimuth_step_deg: step_deg, ..StripeParams::default() };
    let lp = LinkParams::default();
    assert_eq!(lp.max_gap_steps, link::DEFAULT_MAX_GAP_STEPS);
    let max_gap = lp.max_gap_steps;
    // (first azimuth index, gap size): sizes 1, 3, max, max + 1, max + 4.
    let gaps = [(10usize, 1usize), (60, 3), (120, max_gap), (200, max_gap + 1), (280, max_gap + 4)];
    let in_gap = |theta: f64| {
        let deg = theta.to_degrees();
        gaps.iter().any(|&(a, g)| deg > a as f64 - 0.5 * step_deg && deg < (a + g - 1) as f64 + 0.5 * step_deg)
    };
    let img = render(&cam, 1.5, 1.0, 0.0, |t| (!in_gap(t)).then_some(300.0));
    let image = LaserImage::new(cam.width, cam.height, &img).unwrap();
    let s = stripe::extract(&cam, &image, &params).unwrap();
    for &(a, g) in &gaps {
        for k in a..a + g {
            assert!(s.points[k].is_none(), "azimuth {k} of a gap has a point");
        }
        assert!(s.points[a - 1].is_some() && s.points[a + g].is_some(), "gap {a}+{g} is wider than drawn");
    }
    let l = link::link(&cam, &image, &s, &lp).unwrap();
    for &(a, g) in &gaps {
        for k in a..a + g {
            if g <= max_gap {
                let p = l.points[k].unwrap_or_else(|| panic!("gap {g} at {a} not closed"));
                assert!(l.filled[k]);
                // Interpolation between two ends at 300 px (each within the
                // extraction's 0.05 px).
                assert!((p.rho_px - 300.0).abs() < 0.05, "{}", p.rho_px);
                assert!((p.azimuth_rad - (k as f64).to_radians()).abs() < 1e-12);
            } else {
                assert!(l.points[k].is_none(), "gap {g} at {a} was closed beyond the limit");
            }
        }
    }
    assert_eq!(l.gaps_closed, 3);
    assert_eq!(l.filled.iter().filter(|&&f| f).count(), 1 + 3 + max_gap);
    assert_eq!(l.dropped, 0);
}

/// A bright spot off the ring wins a few azimuths' brightest run; linking
/// drops it as a short piece and closes the ring behind it.
#[test]
fn link_rejects_a_spurious_blob() {
    let cam = OmniCamera::asodvs();
    let params = StripeParams::default();
    let mut img = render(&cam, 1.5, 1.0, 0.0, |_| Some(300.0));
    // A Gaussian spot of sigma 1.5 px, three times brighter, at rho 250,
    // azimuth 100 deg.
    let t = 100f64.to_radians();
    let c = cam.sensor_to_pixel(-250.0 * t.cos(), -250.0 * t.sin());
    for v in (c[1] as usize - 10)..(c[1] as usize + 10) {
        for u in (c[0] as usize - 10)..(c[0] as usize + 10) {
            let d2 = (u as f64 - c[0]).powi(2) + (v as f64 - c[1]).powi(2);
            img[v * cam.width + u] += (3.0 * (-0.5 * d2 / 2.25).exp()) as f32;
        }
    }
    let image = LaserImage::new(cam.width, cam.height, &img).unwrap();
    let s = stripe::extract(&cam, &image, &params).unwrap();
    let on_blob = s.points.iter().flatten().filter(|p| (p.rho_px - 250.0).abs() < 2.0).count();
    assert!(on_blob >= 2, "the spot should win some azimuths ({on_blob})");
    let l = link::link(&cam, &image, &s, &LinkParams::default()).unwrap();
    assert_eq!(l.dropped, on_blob);
    assert_eq!(l.found(), 1440);
    let worst = l.points.iter().flatten().map(|p| (p.rho_px - 300.0).abs()).fold(0.0, f64::max);
    // Every point is the ring's (0.05 px as above), none the spot's.
    assert!(worst < 0.05, "worst {worst}");
    assert_eq!(l.filled.iter().filter(|&&f| f).count(), on_blob);
}

/// The analytic 500 x 600 mm duct section -> pixels (ray_to_pixel) ->
/// reconstruction (eq. 9) -> the same points within 1e-6 m.
#[test]
fn duct_section_round_trip() {
    let cam = OmniCamera::asodvs();
    let mut stripe_pts = Vec::new();
    let mut truth = Vec::new();
    let mut worst = 0.0f64;
    for k in 0..1440 {
        let theta = k as f64 * TAU / 1440.0;
        let r = duct_radius(theta, 0.5, 0.6);
        let p = DVec3::new(-r * theta.cos(), -r * theta.sin(), BASELINE);
        let px = cam.ray_to_pixel(p).expect("the duct's stripe is inside the annulus");
        let q = reconstruct::pixel_to_plane(&cam, BASELINE, px[0], px[1]).unwrap();
        worst = worst.max(q.distance(p));
        // Eq. 9: range r = H / cos(alpha), alpha from eq. 6 at the pixel's rho.
        let alpha = cam.incidence_angle(cam.pixel_rho(px[0], px[1]));
        assert!((q.length() - BASELINE / alpha.cos()).abs() < 1e-9);
        let rho = cam.pixel_rho(px[0], px[1]);
        stripe_pts.push(Some(StripePoint { azimuth_rad: theta, rho_px: rho, u: px[0], v: px[1], peak: 1.0 }));
        truth.push([p.x, p.y]);
    }
    // 1e-6 m: the pixel round trip is exact to ~1e-12 px, 1 px is ~4 mm here.
    assert!(worst < 1e-6, "worst {worst} m");
    let sec = CrossSection::from_stripe(&cam, BASELINE, &stripe_pts).unwrap();
    assert_eq!(sec.len(), 1440);
    for (k, (p, t)) in sec.points.iter().zip(&truth).enumerate() {
        assert!((p[0] - t[0]).hypot(p[1] - t[1]) < 1e-6);
        let a = sec.azimuths[k];
        let want = k as f64 * TAU / 1440.0;
        let d = (a - want).rem_euclid(TAU);
        assert!(d.min(TAU - d) < 1e-9, "azimuth {k}: {a} vs {want}");
    }
    // The duct's fit gives back its size (noise-free: to the fit's tolerance).
    let r = section::fit_rect(&sec.points).unwrap();
    assert!((r.width_m - 0.5).abs() < 1e-6 && (r.height_m - 0.6).abs() < 1e-6, "{r:?}");
    assert!(r.angle_rad.abs() < 1e-6 && r.centre[0].abs() < 1e-6 && r.centre[1].abs() < 1e-6);
    // Rays that miss the plane: none behind, none outside the annulus.
    assert!(reconstruct::ray_to_plane(DVec3::new(1.0, 0.0, -0.1).normalize(), BASELINE).is_none());
    assert!(reconstruct::pixel_to_plane(&cam, BASELINE, cam.centre[0], cam.centre[1]).is_none());
    let none = vec![None; 4];
    assert!(matches!(CrossSection::from_stripe(&cam, BASELINE, &none), Err(RingError::NoStripe(_))));
}

/// Sections stack into the world from each frame's camera-to-world pose;
/// PLY files read back and are the same bytes for the same input.
#[test]
fn point_cloud_from_poses_and_ply() {
    let sec = CrossSection { points: vec![[0.1, -0.2], [-0.3, 0.05]], azimuths: vec![0.0, 0.0] };
    // Frame 0: identity at the origin; frame 1: a quarter turn about world
    // +y (the route turning), placed at (1, 0, 2).
    let mut cloud = PointCloud::new();
    cloud.push_section(0, &sec, BASELINE, DVec3::ZERO, DQuat::IDENTITY);
    let rot = DQuat::from_rotation_y(PI / 2.0);
    cloud.push_section(1, &sec, BASELINE, DVec3::new(1.0, 0.0, 2.0), rot);
    assert_eq!(cloud.points.len(), 4);
    assert_eq!(cloud.frames, vec![0, 0, 1, 1]);
    assert!(cloud.points[0].distance(DVec3::new(0.1, -0.2, BASELINE)) < 1e-15);
    // R_y(90 deg) (x, y, z) = (z, y, -x).
    let want = DVec3::new(1.0 + BASELINE, -0.2, 2.0 - 0.1);
    assert!(cloud.points[2].distance(want) < 1e-12, "{}", cloud.points[2]);

    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("cloud.ply");
    let b = dir.path().join("cloud_bin.ply");
    cloud.write_ply(&a, PlyFormat::Ascii).unwrap();
    cloud.write_ply(&b, PlyFormat::BinaryLittleEndian).unwrap();
    let text = std::fs::read_to_string(&a).unwrap();
    let body: Vec<&str> = text.split("end_header\n").collect();
    assert!(body[0].contains("format ascii 1.0") && body[0].contains("element vertex 4"));
    for (line, (p, f)) in body[1].lines().zip(cloud.points.iter().zip(&cloud.frames)) {
        let v: Vec<f64> = line.split(' ').map(|x| x.parse().unwrap()).collect();
        assert_eq!(v, vec![p.x, p.y, p.z, *f as f64]);
    }
    let bytes = std::fs::read(&b).unwrap();
    let head = b"end_header\n";
    let start = bytes.windows(head.len()).position(|w| w == head).unwrap() + head.len();
    assert_eq!(bytes.len() - start, 4 * 28);
    let x2 = f64::from_le_bytes(bytes[start + 56..start + 64].try_into().unwrap());
    assert_eq!(x2, cloud.points[2].x);
    assert_eq!(std::fs::read(&a).unwrap(), cloud.to_ply(PlyFormat::Ascii));
    // A folder that does not exist: an error naming the file.
    let bad = dir.path().join("missing/cloud.ply");
    let e = cloud.write_ply(&bad, PlyFormat::Ascii).unwrap_err();
    assert_eq!(e.path(), Some(bad.as_path()));
}

/// Points on a curve at `n` azimuths about `centre` with isotropic noise
/// `sigma` and a fraction `outliers` moved radially by 20-150 mm either way.
fn noisy(rng: &mut Pcg64, n: usize, sigma: f64, outliers: f64, at: impl Fn(f64) -> [f64; 2]) -> Vec<[f64; 2]> {
    let normal = Normal::new(0.0, sigma).unwrap();
    (0..n)
        .map(|k| {
            let theta = k as f64 * TAU / n as f64;
            let mut p = at(theta);
            if rng.random_bool(outliers) {
                let off = rng.random_range(0.02..0.15) * if rng.random_bool(0.5) { 1.0 } else { -1.0 };
                p[0] -= off * theta.cos();
                p[1] -= off * theta.sin();
            }
            [p[0] + normal.sample(rng), p[1] + normal.sample(rng)]
        })
        .collect()
}

const N_FIT: usize = 720;
const NOISE: f64 = 1e-3;

/// Seeded circles, 1 mm noise, 10 % outliers.
#[test]
fn circle_fit_seeded() {
    // Standard errors with n = 720 points and 1 mm noise (Tukey's 95 %
    // efficiency, 90 % inliers): radius sigma / sqrt(0.9 * 0.95 n) = 0.04 mm,
    // centre sqrt(2) times that. Bound: 6 standard errors.
    let se = NOISE / (0.9 * 0.95 * N_FIT as f64).sqrt();
    let (mut wr, mut wc) = (0.0f64, 0.0f64);
    for seed in 0..20 {
        let mut rng = Pcg64::seed_from_u64(1000 + seed);
        let r = rng.random_range(0.15..0.4);
        let c = [rng.random_range(-0.02..0.02), rng.random_range(-0.02..0.02)];
        let pts = noisy(&mut rng, N_FIT, NOISE, 0.1, |t| [c[0] - r * t.cos(), c[1] - r * t.sin()]);
        let f = section::fit_circle(&pts).unwrap();
        wr = wr.max((f.radius_m - r).abs());
        wc = wc.max((f.centre[0] - c[0]).hypot(f.centre[1] - c[1]));
        // sigma is the inliers' RMS radial residual: the 1 mm noise, to its
        // sampling error (1/sqrt(2 * 648) = 3 %) and Tukey's truncation at
        // 4.7 sigma; 10 %.
        assert!((f.sigma_m - NOISE).abs() < 0.1 * NOISE, "sigma {}", f.sigma_m);
    }
    eprintln!("circle: worst radius error {:.4} mm, centre {:.4} mm (6 SE = {:.4} mm)", wr * 1e3, wc * 1e3, 6.0 * se * 1e3);
    assert!(wr < 6.0 * se, "radius error {wr}");
    assert!(wc < 6.0 * se * 2f64.sqrt(), "centre error {wc}");
}

/// Seeded ellipses (ovality 0-6 %), 1 mm noise, 10 % outliers.
#[test]
fn ellipse_fit_seeded() {
    // Each semi-axis is set by ~half the points: SE = sigma / sqrt(0.9 *
    // 0.95 n / 2) = 0.056 mm; bound 6 SE. The axis angle's SE is ~SE / (a -
    // b) rad, checked (at 6 SE) where a - b > 3 mm.
    let se = NOISE / (0.9 * 0.95 * N_FIT as f64 / 2.0).sqrt();
    let (mut wa, mut wo) = (0.0f64, 0.0f64);
    for seed in 0..20 {
        let mut rng = Pcg64::seed_from_u64(2000 + seed);
        let r = rng.random_range(0.15..0.4);
        let o = rng.random_range(0.0..0.06);
        let phi = rng.random_range(0.0..PI);
        let (a, b) = (r * (1.0 + o / 2.0), r * (1.0 - o / 2.0));
        let c = [rng.random_range(-0.02..0.02), rng.random_range(-0.02..0.02)];
        let at = |t: f64| {
            // The ellipse's point along the azimuth direction (-cos t, -sin t).
            let (dx, dy) = (-t.cos(), -t.sin());
            let (x, y) = (phi.cos() * dx + phi.sin() * dy, -phi.sin() * dx + phi.cos() * dy);
            let re = a * b / ((b * x).powi(2) + (a * y).powi(2)).sqrt();
            [c[0] + re * dx, c[1] + re * dy]
        };
        let pts = noisy(&mut rng, N_FIT, NOISE, 0.1, at);
        let e = section::fit_ellipse(&pts).unwrap();
        wa = wa.max((e.a_m - a).abs()).max((e.b_m - b).abs());
        wo = wo.max((e.ovality() - o).abs());
        if a - b > 3e-3 {
            let d = (e.angle_rad - phi).rem_euclid(PI);
            let d = d.min(PI - d);
            assert!(d < 6.0 * se / (a - b), "seed {seed}: angle {} vs {phi}", e.angle_rad);
        }
    }
    eprintln!("ellipse: worst semi-axis error {:.4} mm, ovality {:.5} (6 SE = {:.4} mm)", wa * 1e3, wo, 6.0 * se * 1e3);
    assert!(wa < 6.0 * se, "semi-axis error {wa}");
    // o = 2 (a - b) / (a + b): its error is ~ sqrt(2) SE / R <= 6 SE * 1.42 / 0.15 m.
    assert!(wo < 6.0 * se * 2f64.sqrt() / 0.15, "ovality error {wo}");
}

/// Seeded rectangles, 1 mm noise, 10 % outliers.
#[test]
fn rect_fit_seeded() {
    // A side's offset is set by ~n/4 points: SE = sigma / sqrt(0.9 * 0.95 n
    // / 4) = 0.08 mm; width and height are differences of two sides (sqrt 2
    // SE); the angle's SE ~ sqrt(12) SE / side length. Bounds: 6 SE.
    let se = NOISE / (0.9 * 0.95 * N_FIT as f64 / 4.0).sqrt();
    let (mut ws, mut wa) = (0.0f64, 0.0f64);
    for seed in 0..20 {
        let mut rng = Pcg64::seed_from_u64(3000 + seed);
        let (w, h) = (rng.random_range(0.4..0.7), rng.random_range(0.4..0.7));
        let ang = rng.random_range(-10f64..10.0).to_radians();
        let c = [rng.random_range(-0.02..0.02), rng.random_range(-0.02..0.02)];
        let at = |t: f64| {
            let (dx, dy) = (-t.cos(), -t.sin());
            let (x, y) = (ang.cos() * dx + ang.sin() * dy, -ang.sin() * dx + ang.cos() * dy);
            let r = duct_radius((-y).atan2(-x), w, h);
            [c[0] + r * dx, c[1] + r * dy]
        };
        let pts = noisy(&mut rng, N_FIT, NOISE, 0.1, at);
        let f = section::fit_rect(&pts).unwrap();
        ws = ws.max((f.width_m - w).abs()).max((f.height_m - h).abs());
        wa = wa.max((f.angle_rad - ang).abs());
        assert!((f.centre[0] - c[0]).hypot(f.centre[1] - c[1]) < 6.0 * se * 2f64.sqrt(), "seed {seed}: {f:?}");
    }
    eprintln!("rect: worst size error {:.4} mm, angle {:.5} deg", ws * 1e3, wa.to_degrees());
    assert!(ws < 6.0 * se * 2f64.sqrt(), "size error {ws}");
    assert!(wa < 6.0 * 12f64.sqrt() * se / 0.4, "angle error {wa}");
}

/// A round section of radius `r` with the contract's dent / bulge profile
/// (`amp` > 0 inward) at azimuth `at_deg`, width `width_deg`, ovality `o`
/// with its major axis at `axis_deg`, and radial noise.
fn round_section(rng: &mut Pcg64, n: usize, r: f64, o: f64, axis_deg: f64, defects: &[(f64, f64, f64)], noise: f64) -> CrossSection {
    let normal = Normal::new(0.0, noise).unwrap();
    let phi = axis_deg.to_radians();
    let (a, b) = (r * (1.0 + o / 2.0), r * (1.0 - o / 2.0));
    let mut points = Vec::new();
    for k in 0..n {
        let t = k as f64 * TAU / n as f64;
        let (dx, dy) = (-t.cos(), -t.sin());
        // The axis angle is the same mod pi in sensor (x, y) and azimuth terms.
        let (x, y) = (phi.cos() * dx + phi.sin() * dy, -phi.sin() * dx + phi.cos() * dy);
        let mut re = a * b / ((b * x).powi(2) + (a * y).powi(2)).sqrt();
        for &(at_deg, amp, width_deg) in defects {
            let d = (t.to_degrees() - at_deg + 180.0).rem_euclid(360.0) - 180.0;
            let half = 0.5 * width_deg;
            if d.abs() < half {
                re -= amp * (0.5 * PI * d / half).cos().powi(2);
            }
        }
        re += normal.sample(rng);
        points.push([re * dx, re * dy]);
    }
    let azimuths = points.iter().map(|p| reconstruct::azimuth(p[0], p[1])).collect();
    CrossSection { points, azimuths }
}

#[test]
fn dented_circle_is_measured() {
    for seed in 0..10 {
        let mut rng = Pcg64::seed_from_u64(4000 + seed);
        let at = rng.random_range(0.0..360.0);
        let sec = round_section(&mut rng, 1440, 0.2, 0.0, 0.0, &[(at, 0.010, 40.0)], 0.5e-3);
        let d: Deformations = deform::measure(&sec, NominalKind::Circle, &DeformParams::default()).unwrap();
        assert_eq!(d.dents.len(), 1, "seed {seed}: {:?}", d.dents);
        let dent = d.dents[0];
        // The 2 mm on depth (noise 0.5 mm: the deepest of ~40 noisy
        // points near the bottom overshoots by ~1-1.5 mm at most).
        assert!((dent.depth_m - 0.010).abs() < 2e-3, "seed {seed}: depth {}", dent.depth_m);
        let da = (dent.azimuth_deg - at + 180.0).rem_euclid(360.0) - 180.0;
        // The bottom is flat to 0.5 mm within +-5 deg, so noise picks the
        // deepest point anywhere there.
        assert!(da.abs() < 6.0, "seed {seed}: azimuth {} vs {at}", dent.azimuth_deg);
        // Half-depth full width = 20 deg, read to a few points' spacing plus
        // noise on the flanks (slope 0.8 mm/deg at half depth: 0.5 mm of
        // noise moves each edge by < 1.5 deg at 3 sigma).
        assert!((dent.width_deg - 40.0).abs() < 6.0, "seed {seed}: width {}", dent.width_deg);
        assert!(d.bulges.is_empty(), "seed {seed}: {:?}", d.bulges);
        let round = d.round.unwrap();
        // The robust fit ignores the dent: the radius within 0.2 mm.
        assert!((round.radius_m - 0.2).abs() < 2e-4, "seed {seed}: {}", round.radius_m);
        assert!(round.ovality < 0.01);
        assert!((d.noise_m - 0.5e-3).abs() < 0.15e-3, "noise {}", d.noise_m);
    }
}

#[test]
fn bulge_is_measured_outward() {
    let mut rng = Pcg64::seed_from_u64(5);
    let sec = round_section(&mut rng, 1440, 0.2, 0.0, 0.0, &[(200.0, -0.008, 30.0)], 0.5e-3);
    let d = deform::measure(&sec, NominalKind::Circle, &DeformParams::default()).unwrap();
    assert!(d.dents.is_empty());
    assert_eq!(d.bulges.len(), 1);
    // As for dents.
    assert!((d.bulges[0].depth_m - 0.008).abs() < 2e-3);
    assert!((d.bulges[0].azimuth_deg - 200.0).abs() < 6.0);
}

#[test]
fn ovality_is_recovered_and_clean_circles_report_nothing() {
    for seed in 0..10 {
        let mut rng = Pcg64::seed_from_u64(6000 + seed);
        let axis = rng.random_range(0.0..180.0);
        let sec = round_section(&mut rng, 1440, 0.2, 0.03, axis, &[], 0.5e-3);
        let d = deform::measure(&sec, NominalKind::Circle, &DeformParams::default()).unwrap();
        let r = d.round.unwrap();
        // "Ovality within 1 %", read as 0.01 absolute (3 % +- 1 point).
        // The fit's own error is ~sqrt(2) 0.5 mm / sqrt(720) / 0.2 m = 1e-4.
        assert!((r.ovality - 0.03).abs() < 0.01, "seed {seed}: ovality {}", r.ovality);
        assert!((r.ovality - 0.03).abs() < 1e-3, "seed {seed}: ovality {} (fit error)", r.ovality);
        let da = (r.ovality_axis_deg - axis + 90.0).rem_euclid(180.0) - 90.0;
        // Angle SE ~ 0.5 mm / sqrt(720) / (a - b = 6 mm) = 0.2 deg; 1 deg.
        assert!(da.abs() < 1.0, "seed {seed}: axis {} vs {axis}", r.ovality_axis_deg);
        // The ellipse is the reference: ovality makes no dents.
        assert!(d.dents.is_empty() && d.bulges.is_empty(), "seed {seed}: {:?} {:?}", d.dents, d.bulges);

        let clean = round_section(&mut rng, 1440, 0.2, 0.0, 0.0, &[], 0.5e-3);
        let d = deform::measure(&clean, NominalKind::Circle, &DeformParams::default()).unwrap();
        assert!(d.dents.is_empty() && d.bulges.is_empty(), "seed {seed}: {:?} {:?}", d.dents, d.bulges);
        // The fit's ovality of a circle is noise: ~1e-4 (above); < 1 %.
        assert!(d.round.unwrap().ovality < 0.01);
        assert!(d.round.unwrap().ovality < 1e-3, "seed {seed}: {}", d.round.unwrap().ovality);
    }
    // deformations.json: round trip through serde.
    let mut rng = Pcg64::seed_from_u64(1);
    let sec = round_section(&mut rng, 720, 0.2, 0.0, 0.0, &[(90.0, 0.01, 40.0)], 0.5e-3);
    let d = deform::measure(&sec, NominalKind::Circle, &DeformParams::default()).unwrap();
    let text = serde_json::to_string(&d).unwrap();
    assert!(text.contains("\"kind\":\"circle\""));
    // serde_json's default float parsing may differ in the last ulp.
    let back: Deformations = serde_json::from_str(&text).unwrap();
    assert_eq!(back.dents.len(), d.dents.len());
    assert!((back.dents[0].depth_m - d.dents[0].depth_m).abs() < 1e-15);
    assert!((back.round.unwrap().radius_m - d.round.unwrap().radius_m).abs() < 1e-15);
    assert_eq!(back.kind, d.kind);
}

/// The whole chain on a rendered duct frame: extraction, linking,
/// reconstruction and the rectangle fit give the 500 x 600 mm back.
#[test]
fn rendered_duct_frame_end_to_end() {
    let cam = OmniCamera::asodvs();
    let rho_s = |t: f64| cam.stripe_rho(BASELINE, duct_radius(t, 0.5, 0.6));
    let img = render(&cam, 1.5, 1.0, 0.02, rho_s);
    let image = LaserImage::new(cam.width, cam.height, &img).unwrap();
    let s = stripe::extract(&cam, &image, &StripeParams::default()).unwrap();
    let l = link::link(&cam, &image, &s, &LinkParams::default()).unwrap();
    let sec = CrossSection::from_stripe(&cam, BASELINE, &l.points).unwrap();
    // Corners may lose a few azimuths (the ridge turns there).
    assert!(sec.len() >= 1400, "{} points", sec.len());
    let d = deform::measure(&sec, NominalKind::Rect, &DeformParams::default()).unwrap();
    let r = d.rect.unwrap();
    // 0.05 px of stripe error is ~0.25 mm at these ranges (drho/dR ~ 200
    // px/m); 1 mm leaves room for the corners' interpolation.
    assert!((r.width_m - 0.5).abs() < 1e-3 && (r.height_m - 0.6).abs() < 1e-3, "{r:?}");
    assert!(r.angle_deg.abs() < 0.1);
    eprintln!(
        "duct frame: {} points, width {:.3} mm, height {:.3} mm, max deviation {:.3} mm, dents {}",
        sec.len(),
        r.width_m * 1e3,
        r.height_m * 1e3,
        r.max_deviation_m * 1e3,
        d.dents.len()
    );
    assert!(d.dents.is_empty() && d.bulges.is_empty(), "{:?} {:?}", d.dents, d.bulges);
}
