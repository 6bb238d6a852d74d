//! The omnidirectional camera of the laser-ring profiler
//! (`tofpipe_core::ring::camera`): the Scaramuzza model of the laser-ring
//! paper (section 2.1, eqs. 2-6) with its Table 1 calibration.

use glam::DVec3;
use rand::Rng;
use rand::SeedableRng;
use rand_pcg::Pcg64;
use tofpipe_core::ring::RingError;
use tofpipe_core::ring::camera::OmniCamera;

fn camera_error(cam: &OmniCamera) -> String {
    match cam.validate() {
        Err(RingError::Camera(m)) => m,
        other => panic!("expected a camera error, got {other:?}"),
    }
}

#[test]
fn table1_is_the_default() {
    let cam = OmniCamera::asodvs();
    assert_eq!((cam.width, cam.height), (1280, 720));
    assert_eq!(cam.centre, [587.096, 348.682]);
    assert_eq!(cam.affine, [[0.9999, -10.1e-5], [-9.1e-5, 1.0]]);
    assert_eq!(cam.translation, [49.461, -15.692]);
    assert_eq!(cam.poly, vec![-110.210, 0.0, 0.0023, 0.0, 0.0]);
    cam.validate().unwrap();
    // Round trip through JSON, the dataset's carrier, keeps every bit.
    let text = serde_json::to_string(&cam).unwrap();
    let back: OmniCamera = serde_json::from_str(&text).unwrap();
    assert_eq!(back, cam);
    // Unknown fields are refused.
    let extra = text.replacen('{', "{\"focal\":1.0,", 1);
    assert!(serde_json::from_str::<OmniCamera>(&extra).is_err());
}

/// Every pixel of the image: pixel -> ray -> pixel returns the pixel to
/// 1e-6 px inside the annulus, and no ray comes outside it.
#[test]
fn pixel_ray_pixel_over_the_whole_image() {
    let cam = OmniCamera::asodvs();
    let (mut inside, mut worst) = (0usize, 0.0f64);
    for v in 0..cam.height {
        for u in 0..cam.width {
            let (uf, vf) = (u as f64, v as f64);
            let rho = cam.pixel_rho(uf, vf);
            match cam.pixel_to_ray(uf, vf) {
                Some(d) => {
                    assert!(cam.in_annulus(rho));
                    assert!((d.length() - 1.0).abs() < 1e-12);
                    let p = cam.ray_to_pixel(d).expect("a ray of the annulus has a pixel");
                    worst = worst.max((p[0] - uf).hypot(p[1] - vf));
                    inside += 1;
                }
                None => assert!(!cam.in_annulus(rho), "pixel ({u}, {v}) at rho {rho} has no ray"),
            }
        }
    }
    // The annulus 120..340 px covers pi (340^2 - 120^2) ~ 317 900 pixels
    // (A ~ I); 1 % covers the pixel grid's discreteness at the edges.
    let area = std::f64::consts::PI * (340.0f64.powi(2) - 120.0f64.powi(2));
    assert!((inside as f64 - area).abs() < 0.01 * area, "{inside} pixels vs {area}");
    // 1e-6 px: the Newton solve stops at a few ulps of rho (~1e-13 px); the
    // bound leaves room for the 2x2 inverse's rounding.
    assert!(worst < 1e-6, "worst pixel round trip {worst} px");
}

/// Seeded random sub-pixel positions, including the annulus's edges.
#[test]
fn pixel_ray_pixel_sub_pixel_seeded() {
    let cam = OmniCamera::asodvs();
    for seed in 0..8 {
        let mut rng = Pcg64::seed_from_u64(seed);
        for _ in 0..20_000 {
            let rho = rng.random_range(cam.rho_min_px..=cam.rho_max_px);
            let phi = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
            let p = cam.sensor_to_pixel(rho * phi.cos(), rho * phi.sin());
            let d = cam.pixel_to_ray(p[0], p[1]).unwrap();
            let q = cam.ray_to_pixel(d).unwrap();
            // Same bound and reason as the whole-image test.
            assert!((q[0] - p[0]).hypot(q[1] - p[1]) < 1e-6, "seed {seed}: {p:?} -> {q:?}");
        }
    }
}

/// ray -> pixel -> ray returns the direction to 1e-9 rad for seeded rays
/// over the annulus's range of incidence angles.
#[test]
fn ray_pixel_ray_seeded() {
    let cam = OmniCamera::asodvs();
    let (a_lo, a_hi) = (cam.incidence_angle(cam.rho_max_px), cam.incidence_angle(cam.rho_min_px));
    for seed in 0..8 {
        let mut rng = Pcg64::seed_from_u64(100 + seed);
        let mut worst = 0.0f64;
        for _ in 0..20_000 {
            let alpha = rng.random_range(a_lo..=a_hi);
            let beta = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
            let scale = rng.random_range(0.01..100.0);
            let d = scale * DVec3::new(alpha.sin() * beta.cos(), alpha.sin() * beta.sin(), alpha.cos());
            let p = cam.ray_to_pixel(d).unwrap();
            let e = cam.pixel_to_ray(p[0], p[1]).unwrap();
            // atan2(|e x d|, e . d): acos (angle_between) loses half the digits near 0.
            let dn = d.normalize();
            worst = worst.max(e.cross(dn).length().atan2(e.dot(dn)));
        }
        // 1e-9 rad: the bound; the solve is exact to rounding.
        assert!(worst < 1e-9, "seed {seed}: worst {worst} rad");
    }
    // Rays beyond the annulus (straight ahead, straight back, just past the
    // edges) have no pixel.
    assert!(cam.ray_to_pixel(DVec3::Z).is_none());
    assert!(cam.ray_to_pixel(-DVec3::Z).is_none());
    let past = |a: f64| DVec3::new(a.sin(), 0.0, a.cos());
    assert!(cam.ray_to_pixel(past(a_lo - 1e-6)).is_none());
    assert!(cam.ray_to_pixel(past(a_hi + 1e-6)).is_none());
    assert!(cam.ray_to_pixel(DVec3::new(f64::NAN, 0.0, 1.0)).is_none());
    assert!(cam.pixel_to_ray(f64::NAN, 300.0).is_none());
}

/// f(rho0) = 0 at rho0 = sqrt(110.21 / 0.0023): the ray is perpendicular to
/// the axis (alpha = pi / 2, eq. 6's pole of tan(alpha)).
#[test]
fn ray_at_the_zero_of_f_is_perpendicular() {
    let cam = OmniCamera::asodvs();
    let rho0 = (110.21f64 / 0.0023).sqrt();
    assert!((rho0 - 218.9).abs() < 0.05);
    let rho = cam.rho_for_slope(0.0).unwrap();
    // Newton to rounding; 1e-9 px is far above it.
    assert!((rho - rho0).abs() < 1e-9, "{rho} vs {rho0}");
    assert!((cam.incidence_angle(rho0) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    for k in 0..16 {
        let phi = k as f64 * std::f64::consts::TAU / 16.0;
        let p = cam.sensor_to_pixel(rho0 * phi.cos(), rho0 * phi.sin());
        let d = cam.pixel_to_ray(p[0], p[1]).unwrap();
        assert!(d.z.abs() < 1e-12, "azimuth {k}: {d}");
        // Forward beyond rho0, backward inside it.
        let out = cam.sensor_to_pixel((rho0 + 1.0) * phi.cos(), (rho0 + 1.0) * phi.sin());
        let inn = cam.sensor_to_pixel((rho0 - 1.0) * phi.cos(), (rho0 - 1.0) * phi.sin());
        assert!(cam.pixel_to_ray(out[0], out[1]).unwrap().z > 0.0);
        assert!(cam.pixel_to_ray(inn[0], inn[1]).unwrap().z < 0.0);
    }
}

/// The stripe radii the module docs state, against the closed form of
/// a0 + a2 rho^2 = (b / R) rho.
#[test]
fn stripe_radii_match_the_closed_form() {
    let cam = OmniCamera::asodvs();
    let b = 0.076f64;
    for (r, doc) in [(0.2f64, 316.6f64), (0.25, 294.7), (0.39, 265.3)] {
        let c = b / r;
        let closed = (c + (c * c + 4.0 * 0.0023 * 110.21).sqrt()) / (2.0 * 0.0023);
        let rho = cam.stripe_rho(b, r).unwrap();
        assert!((rho - closed).abs() < 1e-9, "R {r}: {rho} vs {closed}");
        // The docs round to 0.1 px.
        assert!((rho - doc).abs() < 0.05, "R {r}: {rho} vs documented {doc}");
    }
    assert!(cam.stripe_rho(b, 0.1).is_none(), "a 10 cm wall falls outside the annulus");
}

#[test]
fn incidence_table_matches_the_exact_function() {
    let cam = OmniCamera::asodvs();
    let table = cam.incidence_table(0.25).unwrap();
    let mut worst = 0.0f64;
    let mut rho = cam.rho_min_px;
    while rho <= cam.rho_max_px {
        worst = worst.max((table.alpha(rho).unwrap() - cam.incidence_angle(rho)).abs());
        rho += 0.0371;
    }
    // Linear interpolation error <= h^2/8 max|alpha''|; alpha'' < 1e-4 rad/px^2
    // on the annulus, so with h = 0.25 px the error is under 1e-6 rad.
    assert!(worst < 1e-6, "worst {worst}");
    assert!(table.alpha(cam.rho_min_px - 1.0).is_none());
    assert!(table.alpha(cam.rho_max_px + 1.0).is_none());
    assert!(cam.incidence_table(0.0).is_none());
}

#[test]
fn validate_errors_have_exact_text() {
    let base = OmniCamera::asodvs();
    let mut c = base.clone();
    c.poly[2] = f64::NAN;
    assert_eq!(camera_error(&c), "poly[2] is not finite (NaN)");
    let mut c = base.clone();
    c.centre[1] = f64::INFINITY;
    assert_eq!(camera_error(&c), "centre[1] is not finite (inf)");
    let mut c = base.clone();
    c.affine = [[1.0, 2.0], [2.0, 4.0]];
    assert_eq!(camera_error(&c), "affine matrix is singular (det = 0e0)");
    let mut c = base.clone();
    c.rho_max_px = 360.0;
    assert_eq!(camera_error(&c), "annulus rho_max_px = 360 spans u 227.060..947.132, v -11.318..708.682, outside the 1280 x 720 image");
    let mut c = base.clone();
    c.rho_min_px = 0.0;
    assert_eq!(camera_error(&c), "rho_min_px = 0 must be > 0 (the axis pixel has no azimuth)");
    let mut c = base.clone();
    c.rho_min_px = 340.0;
    assert_eq!(camera_error(&c), "rho_max_px = 340 must be > rho_min_px = 340");
    let mut c = base.clone();
    c.poly = vec![];
    assert_eq!(camera_error(&c), "poly is empty");
    let mut c = base.clone();
    c.width = 0;
    assert_eq!(camera_error(&c), "image size 0 x 720 is empty");
    // f = -110.21 + 0.0023 rho^2 - 2e-8 rho^4: rho f' - f = 110.21 + 0.0023 rho^2
    // - 6e-8 rho^4 vanishes at rho^2 = (0.0023 + sqrt(0.0023^2 + 4 * 6e-8 * 110.21))
    // / 1.2e-7, rho = 257.1 px, inside the annulus (reported at the first
    // sample past it, 0.25 px apart).
    let mut c = base.clone();
    c.poly[4] = -2e-8;
    let m = camera_error(&c);
    assert!(m.starts_with("f(rho)/rho is not strictly monotonic on the annulus (turns near rho = 257."), "{m}");
    assert!(m.ends_with(" px), so a ray has no unique pixel"), "{m}");
    // A constant f (a perspective-like model) is monotonic: rho f' - f = -a0.
    let mut c = base.clone();
    c.poly = vec![-150.0];
    c.validate().unwrap();
    let mut c = base;
    c.poly = vec![0.0];
    assert!(camera_error(&c).starts_with("f(rho)/rho is not strictly monotonic"));
}
