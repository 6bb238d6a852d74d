//! Seeded property tests of the pipe model fit (the pipe-navigation paper section 3.1):
//! random axes, radii, noise and up to 30 % gross outliers.

use glam::DVec3;
use rand::{Rng, SeedableRng};
use tofpipe_core::camera::CameraModel;
use tofpipe_core::config::FitConfig;
use tofpipe_core::fit::{FitPoints, FitSettings, Loss, ModelKind, PipeModel, fit};
use tofpipe_core::pipe::PipeAxis;

fn gauss(rng: &mut impl Rng) -> f64 {
    // Box-Muller.
    let u1: f64 = rng.random_range(1e-12..1.0);
    let u2: f64 = rng.random_range(0.0..1.0);
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Points of `model` seen by an SR3000-geometry camera (ray-cast per pixel,
/// every 3rd pixel, range < 1.5 m as the seed's gate), with Gaussian range
/// noise `sigma`, and a fraction `outliers` of them replaced by gross
/// outliers: half on a disc across the pipe (an end wall or obstacle, at
/// least 15 cm inside the wall, where the pipe leaves room), the others
/// 25-80 cm outside it (a branch's
/// interior, multipath ghosts). Both lie beyond the M-SAC threshold t =
/// 10 cm; outliers just beyond t would be a different problem (the pipe-navigation paper
/// sets t to reject gross outliers, section 3.1).
fn synthetic_points(rng: &mut impl Rng, model: &PipeModel, sigma: f64, outliers: f64) -> FitPoints {
    let cam = CameraModel::centred(176, 144, 8e-3, 40e-6);
    let rays = cam.pixel_rays();
    let mut pts = FitPoints::default();
    let u = model.axis.direction();
    let left = (DVec3::NEG_X - u * u.x).normalize();
    let up = u.cross(left);
    for d in rays.iter().step_by(3) {
        let Some(t) = model.ray_intersection(*d) else { continue };
        if t >= 1.5 {
            continue;
        }
        if rng.random_bool(outliers) {
            let th = rng.random_range(0.0..std::f64::consts::TAU);
            let hd = rng.random_range(0.6..1.5);
            let (h, rho) = if rng.random_bool(0.5) && model.radius_at(hd) > 0.2 {
                (hd, rng.random_range(0.0..model.radius_at(hd) - 0.15))
            } else {
                let h = rng.random_range(0.3..1.5);
                let r = model.radius_at(h);
                (h, rng.random_range(r + 0.25..r + 0.8))
            };
            let p = model.axis.origin() + u * h + (left * th.cos() + up * th.sin()) * rho;
            pts.push(p);
        } else {
            pts.push(*d * (t + sigma * gauss(rng)));
        }
    }
    pts
}

fn random_axis(rng: &mut impl Rng, r: f64) -> PipeAxis {
    // Camera within 6 cm of the axis, axis tilted up to about 6 degrees:
    // a robot in a pipe looking along it (the pipe-navigation paper section 3.1).
    let x0 = rng.random_range(-0.06..0.06);
    let y0 = rng.random_range(-0.06..0.06);
    PipeAxis { x0, y0, x1: x0 + rng.random_range(-0.07..0.07), y1: y0 + rng.random_range(-0.07..0.07), r }
}

/// (offset at z = 0, offset at z = 1 m, angle in degrees) between axes.
fn axis_error(a: &PipeAxis, b: &PipeAxis) -> (f64, f64, f64) {
    ((a.x0 - b.x0).hypot(a.y0 - b.y0), (a.x1 - b.x1).hypot(a.y1 - b.y1), a.direction().angle_between(b.direction()).to_degrees())
}

fn settings() -> FitSettings {
    FitSettings::from_config(&FitConfig::default())
}

/// The navigator's cold start: on the camera axis, median radial distance.
fn cold_start(pts: &FitPoints) -> PipeModel {
    let mut rad: Vec<f64> = (0..pts.len()).map(|i| pts.get(i).truncate().length()).collect();
    rad.sort_by(f64::total_cmp);
    PipeModel::on_camera_axis(rad[rad.len() / 2])
}

#[test]
fn msac_cylinder_recovered_within_1cm_1deg_with_30pct_outliers() {
    let s = settings();
    let mut ls_failures = 0;
    let mut ls_trials = 0;
    for seed in 0..24u64 {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let r = rng.random_range(0.15..0.35);
        let truth = PipeModel::cylinder(random_axis(&mut rng, r));
        let sigma = rng.random_range(0.0..0.005);
        let outliers = rng.random_range(0.0..0.30);
        let pts = synthetic_points(&mut rng, &truth, sigma, outliers);
        let f = fit(&pts, ModelKind::Cylinder, &cold_start(&pts), 0.05, &s).unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        let (e0, e1, ang) = axis_error(&f.model.axis, &truth.axis);
        // The fit is held to 1 cm and 1 degree.
        assert!(
            e0 < 0.01 && e1 < 0.01 && ang < 1.0 && (f.model.axis.r - r).abs() < 0.01,
            "seed {seed} (sigma {sigma:.4}, outliers {outliers:.2}): errors {e0:.4} {e1:.4} m, {ang:.3} deg, r {:.4} vs {r:.4}",
            f.model.axis.r
        );
        // Least squares on the same points, started at the truth so that
        // only the loss differs.
        if outliers >= 0.15 {
            ls_trials += 1;
            let ls = FitSettings { loss: Loss::LeastSquares, ..s };
            let g = fit(&pts, ModelKind::Cylinder, &truth, 0.01, &FitSettings { min_inlier_fraction: 0.0, min_theta_sectors: 0, ..ls });
            let failed = match g {
                Err(_) => true,
                Ok(g) => {
                    let (e0, e1, ang) = axis_error(&g.model.axis, &truth.axis);
                    e0 >= 0.01 || e1 >= 0.01 || ang >= 1.0 || (g.model.axis.r - r).abs() >= 0.01
                }
            };
            if failed {
                ls_failures += 1;
            }
        }
    }
    // Gross outliers at >= 12 cm pull a least-squares radius by about
    // fraction * mean offset: with >= 15 % outliers every trial misses 1 cm.
    assert!(ls_trials >= 5, "too few trials with many outliers: {ls_trials}");
    assert_eq!(ls_failures, ls_trials, "least squares met the tolerance on some outlier-laden data");
}

#[test]
fn cone_steepness_recovered_and_zero_on_cylinders() {
    let s = settings();
    for seed in 0..12u64 {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(100 + seed);
        let r = rng.random_range(0.2..0.35);
        let k = if seed % 3 == 0 { 0.0 } else { rng.random_range(-0.10..-0.02) };
        let truth = PipeModel { axis: random_axis(&mut rng, r), steepness: k };
        let sigma = rng.random_range(0.0..0.004);
        let outliers = rng.random_range(0.0..0.2);
        let pts = synthetic_points(&mut rng, &truth, sigma, outliers);
        let f = fit(&pts, ModelKind::Cone, &cold_start(&pts), 0.05, &s).unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        // Points span h from about 0.4 to 1.5 m; 4 mm noise over thousands
        // of points pins the slope of radius over h to well under 0.005.
        assert!((f.model.steepness - k).abs() < 0.005, "seed {seed}: k {} vs {k}", f.model.steepness);
        let (e0, e1, ang) = axis_error(&f.model.axis, &truth.axis);
        assert!(e0 < 0.01 && e1 < 0.01 && ang < 1.0, "seed {seed}: {e0} {e1} {ang}");
        assert!((f.model.axis.r - r).abs() < 0.01, "seed {seed}: r {} vs {r}", f.model.axis.r);
    }
}

#[test]
fn warm_start_converges_in_fewer_evaluations() {
    let s = settings();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
    let truth = PipeModel::cylinder(random_axis(&mut rng, 0.2));
    let pts = synthetic_points(&mut rng, &truth, 0.002, 0.1);
    let cold = fit(&pts, ModelKind::Cylinder, &cold_start(&pts), 0.05, &s).unwrap();
    // Warm: last frame's answer, off by a frame's motion (5 mm).
    let mut prev = truth;
    prev.axis.x0 += 0.005;
    prev.axis.y1 -= 0.005;
    let warm = fit(&pts, ModelKind::Cylinder, &prev, 0.005, &s).unwrap();
    assert!((warm.cost - cold.cost).abs() < 1e-6 * cold.cost.max(1e-9) + 1e-9);
    assert!(warm.evaluations < cold.evaluations, "{} vs {}", warm.evaluations, cold.evaluations);
}

#[test]
fn too_few_points_is_a_reported_failure() {
    let mut pts = FitPoints::default();
    for i in 0..50 {
        pts.push(DVec3::new(0.2, 0.0, i as f64 * 0.01 + 0.3));
    }
    let e = fit(&pts, ModelKind::Cone, &PipeModel::on_camera_axis(0.2), 0.05, &settings()).unwrap_err();
    assert_eq!(e.to_string(), "too few points: 50 (need 100)");
}
