//! Best-fit primitives (the grasping paper, section III) on seeded random
//! spheres, cylinders and cones seen as a ToF camera at the origin sees
//! them: only the half of the surface facing the camera, noise along the
//! pixel rays, outliers uniform in the points' bounding box.
//!
//! `cargo test --release -p tofpipe-core --test primitives -- --nocapture`
//! prints the achieved errors per seed.

use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64;
use tofpipe_core::plane::Plane;
use tofpipe_core::primitives::segment;

use tofpipe_core::primitives::{Cone, Cylinder, FitResult, FitSettings, Primitive, PrimitiveError, Sphere};

use tofpipe_core::primitives::{fit_cone, fit_cylinder, fit_sphere};

const SEEDS: u64 = 10;
/// Visible surface points per primitive.
const N_SURFACE: usize = 2000;
/// Range noise (metres, along the ray): 2 mm.
const NOISE: f64 = 0.002;
/// Outlier share of all points.
const OUTLIER_SHARE: f64 = 0.3;

fn unit(rng: &mut Pcg64) -> DVec3 {
    let n = Normal::new(0.0, 1.0).unwrap();
    DVec3::new(n.sample(rng), n.sample(rng), n.sample(rng)).normalize()
}

/// A point 0.6-1.0 m in front of the camera, within about 15 degrees of
/// the optical axis (+z): the grasping paper's table is 0.75 m away.
fn place(rng: &mut Pcg64) -> DVec3 {
    let d = DVec3::new(rng.random_range(-0.25..0.25), rng.random_range(-0.25..0.25), 1.0).normalize();
    d * rng.random_range(0.6..1.0)
}

/// A unit axis at least 45 degrees off the line of sight to `c` (a camera
/// looking along a cylinder's axis sees little of its side).
fn axis_off_sight(rng: &mut Pcg64, c: DVec3) -> DVec3 {
    loop {
        let a = unit(rng);
        if a.dot(c.normalize()).abs() < 45f64.to_radians().cos() {
            return a;
        }
    }
}

fn basis(a: DVec3) -> (DVec3, DVec3) {
    a.any_orthonormal_pair()
}

/// Surface points whose outward normal faces the camera at the origin.
fn visible(mut sample: impl FnMut() -> (DVec3, DVec3)) -> Vec<DVec3> {
    let mut out = Vec::with_capacity(N_SURFACE);
    while out.len() < N_SURFACE {
        let (p, n) = sample();
        if n.dot(p) < 0.0 {
            out.push(p);
        }
    }
    out
}

/// Range noise along each point's ray, then outliers uniform in the
/// bounding box, appended (indices `>= N_SURFACE` are outliers).
fn corrupt(clean: &[DVec3], rng: &mut Pcg64) -> Vec<DVec3> {
    let noise = Normal::new(0.0, NOISE).unwrap();
    let mut pts: Vec<DVec3> = clean.iter().map(|&p| p + noise.sample(rng) * p.normalize()).collect();
    let (lo, hi) = clean.iter().fold((DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)), |(lo, hi), &p| (lo.min(p), hi.max(p)));
    let n_out = (OUTLIER_SHARE / (1.0 - OUTLIER_SHARE) * clean.len() as f64).round() as usize;
    for _ in 0..n_out {
        pts.push(DVec3::new(rng.random_range(lo.x..hi.x), rng.random_range(lo.y..hi.y), rng.random_range(lo.z..hi.z)));
    }
    pts
}

fn sphere_truth(seed: u64) -> (Sphere, Vec<DVec3>, Pcg64) {
    let mut rng = Pcg64::seed_from_u64(1000 + seed);
    let truth = Sphere { centre: place(&mut rng), radius: rng.random_range(0.03..0.10) };
    let pts = visible(|| {
        let n = unit(&mut rng);
        (truth.centre + truth.radius * n, n)
    });
    (truth, pts, rng)
}

/// Truth cylinder (its `point` the middle of the sampled length `len`).
fn cylinder_truth(seed: u64) -> (Cylinder, Vec<DVec3>, Pcg64) {
    let mut rng = Pcg64::seed_from_u64(2000 + seed);
    let c = place(&mut rng);
    let axis = axis_off_sight(&mut rng, c);
    let radius = rng.random_range(0.03..0.06);
    let len = rng.random_range(0.10..0.20);
    let (u, v) = basis(axis);
    let pts = visible(|| {
        let t = rng.random_range(-0.5 * len..0.5 * len);
        let phi = rng.random_range(0.0..std::f64::consts::TAU);
        let n = phi.cos() * u + phi.sin() * v;
        (c + t * axis + radius * n, n)
    });
    (Cylinder { point: c, axis, radius, extent: [-0.5 * len, 0.5 * len] }, pts, rng)
}

/// Truth cone; the middle of its sampled extent lies at `place`.
fn cone_truth(seed: u64) -> (Cone, Vec<DVec3>, Pcg64) {
    let mut rng = Pcg64::seed_from_u64(3000 + seed);
    let c = place(&mut rng);
    let axis = axis_off_sight(&mut rng, c);
    let theta = rng.random_range(10f64.to_radians()..25f64.to_radians());
    // Radius 3-6 cm at the middle of a 10-15 cm extent.
    let r_mid = rng.random_range(0.03..0.06);
    let len = rng.random_range(0.10..0.15);
    let t_mid = r_mid / theta.tan();
    let (t0, t1) = ((t_mid - 0.5 * len).max(0.2 * t_mid), t_mid + 0.5 * len);
    let apex = c - t_mid * axis;
    let (u, v) = basis(axis);
    let (sn, cs) = theta.sin_cos();
    let pts = visible(|| {
        // Uniform over the area: density proportional to t.
        let t = rng.random_range(t0 * t0..t1 * t1).sqrt();
        let phi = rng.random_range(0.0..std::f64::consts::TAU);
        let n = phi.cos() * u + phi.sin() * v;
        (apex + t * axis + t * theta.tan() * n, cs * n - sn * axis)
    });
    (Cone { apex, axis, half_angle: theta, extent: [t0, t1] }, pts, rng)
}

fn settings() -> FitSettings {
    FitSettings { sigma_m: NOISE, ..Default::default() }
}

fn axis_angle_deg(a: DVec3, b: DVec3) -> f64 {
    a.dot(b).abs().min(1.0).acos().to_degrees()
}

fn sphere_of(f: &FitResult) -> Sphere {
    match f.primitive {
        Primitive::Sphere(s) => s,
        p => panic!("not a sphere: {p:?}"),
    }
}
fn cylinder_of(f: &FitResult) -> Cylinder {
    match f.primitive {
        Primitive::Cylinder(s) => s,
        p => panic!("not a cylinder: {p:?}"),
    }
}
fn cone_of(f: &FitResult) -> Cone {
    match f.primitive {
        Primitive::Cone(s) => s,
        p => panic!("not a cone: {p:?}"),
    }
}

/// Errors of a fit against the truth: (shape mm, axis degrees, position
/// mm).
fn sphere_errors(truth: &Sphere, f: &FitResult) -> (f64, f64, f64) {
    let s = sphere_of(f);
    ((s.radius - truth.radius).abs() * 1e3, 0.0, (s.centre - truth.centre).length() * 1e3)
}
fn cylinder_errors(truth: &Cylinder, f: &FitResult) -> (f64, f64, f64) {
    let c = cylinder_of(f);
    ((c.radius - truth.radius).abs() * 1e3, axis_angle_deg(c.axis, truth.axis), c.axis_distance(truth.point) * 1e3)
}
/// Shape: the fitted radius at the axial position of the truth's middle
/// point minus the truth's radius there; axis: the angle between the
/// axes (signed: both point into the opening); position: the distance of
/// the truth's middle point from the fitted axis.
fn cone_errors(truth: &Cone, f: &FitResult) -> (f64, f64, f64) {
    let c = cone_of(f);
    let t_mid = 0.5 * (truth.extent[0] + truth.extent[1]);
    let mid = truth.apex + t_mid * truth.axis;
    let r_true = truth.radius_at(t_mid);
    let r_fit = c.radius_at((mid - c.apex).dot(c.axis));
    let axis_dist = {
        let q = mid - c.apex;
        (q - q.dot(c.axis) * c.axis).length()
    };
    ((r_fit - r_true).abs() * 1e3, c.axis.dot(truth.axis).min(1.0).acos().to_degrees(), axis_dist * 1e3)
}

struct Worst {
    shape: f64,
    axis: f64,
    pos: f64,
}

fn run_kind(name: &str, fit: impl Fn(u64, bool) -> (f64, f64, f64)) -> (Worst, Worst) {
    let mut w = [Worst { shape: 0.0, axis: 0.0, pos: 0.0 }, Worst { shape: 0.0, axis: 0.0, pos: 0.0 }];
    for (k, noisy) in [false, true].into_iter().enumerate() {
        for seed in 0..SEEDS {
            let (s, a, p) = fit(seed, noisy);
            println!("{name} seed {seed} noisy {noisy}: shape {s:.3e} mm, axis {a:.3e} deg, position {p:.3e} mm");
            w[k].shape = w[k].shape.max(s);
            w[k].axis = w[k].axis.max(a);
            w[k].pos = w[k].pos.max(p);
        }
        println!("{name} noisy {noisy}: worst shape {:.3e} mm, axis {:.3e} deg, position {:.3e} mm", w[k].shape, w[k].axis, w[k].pos);
    }
    let [a, b] = w;
    (a, b)
}

#[test]
fn spheres_are_recovered() {
    let (ideal, noisy) = run_kind("sphere", |seed, noisy| {
        let (truth, clean, mut rng) = sphere_truth(seed);
        let pts = if noisy { corrupt(&clean, &mut rng) } else { clean };
        let f = fit_sphere(&pts, None, &settings()).unwrap();
        sphere_errors(&truth, &f)
    });
    assert_ideal(&ideal);
    // 2 mm noise, 30 % outliers, automatic start: the 2 mm holds
    // for radius and centre (measured worst of 10 seeds: 0.25 mm radius,
    // 0.55 mm centre; 2000 points of 2 mm noise give a radius std near
    // 2 mm / sqrt(2000) times a geometry factor of a few for a half
    // sphere).
    assert!(noisy.shape < 2.0 && noisy.pos < 2.0, "noisy: {} / {} mm", noisy.shape, noisy.pos);
}

#[test]
fn cylinders_are_recovered() {
    let (ideal, noisy) = run_kind("cylinder", |seed, noisy| {
        let (truth, clean, mut rng) = cylinder_truth(seed);
        let pts = if noisy { corrupt(&clean, &mut rng) } else { clean };
        let f = fit_cylinder(&pts, None, &settings()).unwrap();
        cylinder_errors(&truth, &f)
    });
    assert_ideal(&ideal);
    // 2 mm noise, 30 % outliers, automatic start: the 2 mm and 1
    // degree hold (measured worst of 10 seeds: 0.34 mm radius, 0.27
    // degrees, 0.55 mm axis position), as does 2 mm for the axis position.
    assert!(noisy.shape < 2.0 && noisy.axis < 1.0 && noisy.pos < 2.0, "noisy: {} mm {} deg {} mm", noisy.shape, noisy.axis, noisy.pos);
}

#[test]
fn cones_are_recovered() {
    let (ideal, noisy) = run_kind("cone", |seed, noisy| {
        let (truth, clean, mut rng) = cone_truth(seed);
        let pts = if noisy { corrupt(&clean, &mut rng) } else { clean };
        let f = fit_cone(&pts, None, &settings()).unwrap();
        cone_errors(&truth, &f)
    });
    assert_ideal(&ideal);
    // 2 mm noise, 30 % outliers, automatic start: the 2 mm (radius
    // at the middle) and 1 degree hold (measured worst of 10 seeds: 0.44
    // mm, 0.62 degrees: the cone's axis is the least determined of the
    // three, its half-angle trading against the tilt over a 10-15 cm
    // extent).
    assert!(noisy.shape < 2.0 && noisy.axis < 1.0 && noisy.pos < 2.0, "noisy: {} mm {} deg {} mm", noisy.shape, noisy.axis, noisy.pos);
}

/// Noise-free points lie on the truth, the least-squares minimum with
/// zero cost: the fit ends at rounding of metre-sized coordinates (1e-13
/// mm measured); the axis angle from `acos` of a dot product rounded at
/// 1e-16 reads up to sqrt(2e-16) rad = 1e-6 degrees. Bounds: 1e-6 mm and
/// 1e-4 degrees, far inside the 2 mm and 1 degree.
fn assert_ideal(w: &Worst) {
    assert!(w.shape < 1e-6 && w.axis < 1e-4 && w.pos < 1e-6, "ideal: {} mm, {} deg, {} mm", w.shape, w.axis, w.pos);
}

/// The truth moved by `offset` across, its axis turned by `deg` degrees
/// and its radius scaled by `scale`: a rough manual-mode initial pose.
fn turned(a: DVec3, deg: f64) -> DVec3 {
    let (u, _) = basis(a);
    (a * deg.to_radians().cos() + u * deg.to_radians().sin()).normalize()
}

#[test]
fn manual_mode_from_rough_initial_poses() {
    // Initial poses 1 cm off, axes 5 degrees off, radii 20 % off (a user's
    // click and guess); 2 mm noise and 30 % outliers. The same 2 mm / 1
    // degree bounds as the automatic start hold (the same minimum is
    // found).
    let s = settings();
    let mut worst: [f64; 3] = [0.0; 3];
    for seed in 0..SEEDS {
        let (truth, clean, mut rng) = sphere_truth(seed);
        let pts = corrupt(&clean, &mut rng);
        let init = Sphere { centre: truth.centre + 0.01 * unit(&mut rng), radius: 1.2 * truth.radius };
        let (e, _, p) = sphere_errors(&truth, &fit_sphere(&pts, Some(init), &s).unwrap());
        assert!(e < 2.0 && p < 2.0, "sphere seed {seed}: {e} mm, {p} mm");
        // From a seed point (the paper's selected measurement) and a radius
        // 20 % off: the nearest surface point to the sphere's centre ray.
        let near = clean
            .iter()
            .copied()
            .min_by(|a, b| a.normalize().dot(truth.centre.normalize()).total_cmp(&b.normalize().dot(truth.centre.normalize())).reverse())
            .unwrap();
        let from_seed = Sphere::from_seed(near, 0.8 * truth.radius).unwrap();
        let (e, _, p) = sphere_errors(&truth, &fit_sphere(&pts, Some(from_seed), &s).unwrap());
        assert!(e < 2.0 && p < 2.0, "sphere from seed {seed}: {e} mm, {p} mm");
        worst[0] = worst[0].max(e);

        let (truth, clean, mut rng) = cylinder_truth(seed);
        let pts = corrupt(&clean, &mut rng);
        let off = basis(truth.axis).1 * 0.01;
        let init = Cylinder { point: truth.point + off, axis: turned(truth.axis, 5.0), radius: 1.2 * truth.radius, extent: [0.0, 0.0] };
        let (e, a, _) = cylinder_errors(&truth, &fit_cylinder(&pts, Some(init), &s).unwrap());
        assert!(e < 2.0 && a < 1.0, "cylinder seed {seed}: {e} mm, {a} deg");
        worst[1] = worst[1].max(a);

        let (truth, clean, mut rng) = cone_truth(seed);
        let pts = corrupt(&clean, &mut rng);
        let init = Cone { apex: truth.apex + off, axis: turned(truth.axis, 5.0), half_angle: 1.2 * truth.half_angle, extent: [0.0, 0.0] };
        let (e, a, _) = cone_errors(&truth, &fit_cone(&pts, Some(init), &s).unwrap());
        assert!(e < 2.0 && a < 1.0, "cone seed {seed}: {e} mm, {a} deg");
        worst[2] = worst[2].max(a);
    }
    println!("manual mode worst: sphere radius {:.3} mm, cylinder axis {:.3} deg, cone axis {:.3} deg", worst[0], worst[1], worst[2]);
}

#[test]
fn segmentation_separates_surface_from_outliers() {
    let s = settings();
    for seed in 0..SEEDS {
        let (truth, clean, mut rng) = cylinder_truth(seed);
        let pts = corrupt(&clean, &mut rng);
        let f = fit_cylinder(&pts, None, &s).unwrap();
        let true_in = f.inliers.iter().filter(|&&i| i < N_SURFACE).count();
        let false_in = f.inliers.len() - true_in;
        // The orthogonal noise is at most the 2 mm range noise (times the
        // cosine of incidence): a 3 sigma band keeps at least 99.7 % of
        // the surface points; allow 99 % (1980 of 2000) for the fitted
        // surface's own error.
        assert!(true_in >= 1980, "seed {seed}: {true_in} surface inliers");
        // Outliers uniform in the box that fall within the band of the
        // true (infinite) cylinder, front and back, are inliers by the
        // definition: the fit takes about as many. Allow 10 % + 5 either
        // way for the fitted surface's own error moving the band.
        let expected = (N_SURFACE..pts.len()).filter(|&i| truth.distance(pts[i]).abs() <= s.band_m()).count();
        println!(
            "seed {seed}: {true_in} surface inliers, {false_in} outlier inliers ({expected} outliers within the true band), {} rounds",
            f.iterations
        );
        assert!(
            (false_in as f64 - expected as f64).abs() <= 0.1 * expected as f64 + 5.0,
            "seed {seed}: {false_in} outliers taken as inliers, {expected} expected"
        );
        // Converged: a re-segmentation at the final band gives the same set.
        assert_eq!(segment(&pts, &f.primitive, s.band_m()), f.inliers, "seed {seed}");
        assert!(f.iterations >= 1 && f.iterations <= s.max_rounds);
        // RMS of the inliers below the 2 mm range noise (orthogonal part),
        // above half of it (grazing points are rare on a half cylinder).
        assert!(f.rms_m < NOISE && f.rms_m > 0.5 * NOISE, "seed {seed}: rms {}", f.rms_m);
        // Same input, same result.
        assert_eq!(fit_cylinder(&pts, None, &s).unwrap(), f);
    }
}

#[test]
fn distances_are_exact() {
    let sphere = Primitive::Sphere(Sphere { centre: DVec3::new(0.0, 0.0, 1.0), radius: 0.1 });
    assert!((sphere.distance(DVec3::new(0.0, 0.3, 1.0)) - 0.2).abs() < 1e-15);
    assert!((sphere.distance(DVec3::new(0.0, 0.0, 1.0)) + 0.1).abs() < 1e-15);
    let cyl = Cylinder { point: DVec3::new(0.0, 0.0, 1.0), axis: DVec3::Y, radius: 0.05, extent: [0.0, 0.0] };
    // Distance to an infinite cylinder ignores the axial position.
    assert!((Primitive::Cylinder(cyl).distance(DVec3::new(0.3, 7.0, 1.4)) - 0.45).abs() < 1e-15);
    // Cone of half-angle 30 degrees, apex at the origin, axis +z: the point
    // (1, 0, 0) lies 60 degrees off the generator (at 30 degrees to the
    // axis), distance sin 60 = cos 30; the point (0, 0, -1) behind the apex
    // is 1 from the apex (its foot on the generator line lies behind it).
    let cone = Cone { apex: DVec3::ZERO, axis: DVec3::Z, half_angle: 30f64.to_radians(), extent: [0.0, 1.0] };
    let c = Primitive::Cone(cone);
    assert!((c.distance(DVec3::X) - 30f64.to_radians().cos()).abs() < 1e-15);
    assert!((c.distance(DVec3::NEG_Z) - 1.0).abs() < 1e-15);
    // On the axis in front of the apex: inside, -h sin(theta).
    assert!((c.distance(DVec3::Z) + 0.5).abs() < 1e-15);
    assert!((cone.radius_at(2.0) - 2.0 * 30f64.to_radians().tan()).abs() < 1e-15);
    assert!((cone.mid_radius() - 0.5 * 30f64.to_radians().tan()).abs() < 1e-15);
    let plane = Primitive::Plane(Plane::from_normal_point(DVec3::NEG_Y, DVec3::new(0.0, 0.5, 0.0)).unwrap());
    assert!((plane.distance(DVec3::new(1.0, 0.2, 3.0)) - 0.3).abs() < 1e-15);
    assert_eq!((sphere.kind(), c.kind(), plane.kind()), ("sphere", "cone", "plane"));
}

#[test]
fn degenerate_input_is_an_error_not_a_panic() {
    let s = settings();
    let three = [DVec3::new(0.0, 0.0, 1.0), DVec3::new(0.1, 0.0, 1.0), DVec3::new(0.0, 0.1, 1.0)];
    let line: Vec<DVec3> = (0..100).map(|i| DVec3::new(0.01 * i as f64, 0.0, 1.0)).collect();
    let flat: Vec<DVec3> = (0..400).map(|i| DVec3::new(0.01 * (i % 20) as f64, 0.01 * (i / 20) as f64, 1.0)).collect();
    let nan = vec![DVec3::NAN; 100];
    let sp = Some(Sphere { centre: DVec3::new(0.0, 0.0, 1.1), radius: 0.1 });
    let cy = Some(Cylinder { point: DVec3::new(0.0, 0.0, 1.1), axis: DVec3::Y, radius: 0.1, extent: [0.0, 0.0] });
    let co = Some(Cone { apex: DVec3::new(0.0, -0.3, 1.1), axis: DVec3::Y, half_angle: 0.3, extent: [0.0, 0.0] });
    for pts in [&three[..], &line, &flat, &nan, &[]] {
        for init in [false, true] {
            let a = fit_sphere(pts, if init { sp } else { None }, &s);
            let b = fit_cylinder(pts, if init { cy } else { None }, &s);
            let c = fit_cone(pts, if init { co } else { None }, &s);
            assert!(a.is_err() && b.is_err() && c.is_err(), "{} points: {a:?} {b:?} {c:?}", pts.len());
        }
    }
    assert!(matches!(fit_sphere(&three, None, &s), Err(PrimitiveError::TooFewPoints { points: 3, .. })));
    assert!(matches!(fit_cylinder(&line, None, &s), Err(PrimitiveError::Degenerate(_))));
    assert!(matches!(fit_cone(&nan, None, &s), Err(PrimitiveError::TooFewPoints { points: 0, .. })));
    assert!(matches!(fit_sphere(&flat, None, &s), Err(PrimitiveError::Degenerate(_))));
    // NaN points among good ones are ignored, never inliers.
    let (truth, mut pts, _) = sphere_truth(0);
    pts[5] = DVec3::NAN;
    pts[9] = DVec3::new(f64::INFINITY, 0.0, 1.0);
    let f = fit_sphere(&pts, None, &s).unwrap();
    assert!(!f.inliers.contains(&5) && !f.inliers.contains(&9));
    assert!(sphere_errors(&truth, &f).0 < 1e-6);
    // Invalid settings and initial poses.
    let bad = FitSettings { sigma_m: f64::NAN, ..s };
    assert!(matches!(fit_sphere(&pts, None, &bad), Err(PrimitiveError::InvalidSetting(_))));
    assert!(matches!(fit_cylinder(&pts, None, &FitSettings { k: 0.0, ..s }), Err(PrimitiveError::InvalidSetting(_))));
    let nan_init = Sphere { centre: DVec3::NAN, radius: 0.1 };
    assert!(matches!(fit_sphere(&pts, Some(nan_init), &s), Err(PrimitiveError::InvalidInitial(_))));
    let behind = Cone { apex: DVec3::new(0.0, 0.0, 5.0), axis: DVec3::Z, half_angle: 0.3, extent: [0.0, 0.0] };
    assert!(matches!(fit_cone(&pts, Some(behind), &s), Err(PrimitiveError::InvalidInitial(_))));
    assert_eq!(Sphere::from_seed(DVec3::ZERO, 0.1), None);
    assert_eq!(Cylinder::from_seed(DVec3::Z, DVec3::Z, 0.1), None);
}
