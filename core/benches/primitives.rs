//! Best-fit primitives (the grasping paper, section III) on 20 000 points
//! each, one core, seeded synthetic clouds as a ToF camera at the origin
//! sees them (the visible half, 2 mm range noise, outliers uniform in the
//! bounding box):
//!
//! - `primitives/plane_msac_20k`: the existing robust plane fit
//!   (`plane::fit_plane_robust`, default 1000 M-SAC hypotheses, then least
//!   squares until the inliers stop changing) on a table 0.75 m away
//!   tilted 35 degrees to the view (the paper's set-up), 16 000 table
//!   points and 4 000 outliers; the paper took about 100 ms for a plane
//!   best-fit on about 20 000 points;
//! - `primitives/sphere_20k`, `primitives/cylinder_20k`,
//!   `primitives/cone_20k`: automatic start (no initial pose), 14 000
//!   surface points and 6 000 outliers (30 %).
//!
//! `cargo bench -p tofpipe-core --bench primitives -- --warm-up-time 1 --measurement-time 3`

use criterion::Criterion;

use criterion::{criterion_group, criterion_main};

use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64;
use std::hint::black_box;

use tofpipe_core::plane::PlaneFitSettings;

use tofpipe_core::plane::fit_plane_robust;

use tofpipe_core::primitives::FitSettings;

use tofpipe_core::primitives::{fit_cone, fit_cylinder, fit_sphere};

const N: usize = 20_000;

/// `n_in` visible points from `sample` (point, outward normal), range
/// noise `sigma`, then outliers up to `N` uniform in their bounding box.
fn cloud(rng: &mut Pcg64, n_in: usize, sigma: f64, mut sample: impl FnMut(&mut Pcg64) -> (DVec3, DVec3)) -> Vec<DVec3> {
    let noise = Normal::new(0.0, sigma).unwrap();
    let mut pts = Vec::with_capacity(N);
    while pts.len() < n_in {
        let (p, n) = sample(rng);
        if n.dot(p) < 0.0 {
            pts.push(p + noise.sample(rng) * p.normalize());
        }
    }
    let (lo, hi) = pts.iter().fold((DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)), |(lo, hi), &p| (lo.min(p), hi.max(p)));
    while pts.len() < N {
        pts.push(DVec3::new(rng.random_range(lo.x..hi.x), rng.random_range(lo.y..hi.y), rng.random_range(lo.z..hi.z)));
    }
    pts
}

fn bench(c: &mut Criterion) {
    let mut rng = Pcg64::seed_from_u64(7);
    // Table: normal tilted 35 degrees from the view axis, 0.75 m ahead;
    // 0.8 x 0.6 m patch; 4 mm noise (the SR4000's repeatability).
    let tilt = 35f64.to_radians();
    let normal = DVec3::new(0.0, -tilt.cos(), -tilt.sin());
    let centre = DVec3::new(0.0, 0.0, 0.75);
    let (e1, e2) = normal.any_orthonormal_pair();
    let table = cloud(&mut rng, 16_000, 0.004, |r| (centre + r.random_range(-0.4..0.4) * e1 + r.random_range(-0.3..0.3) * e2, normal));
    let ps = PlaneFitSettings::default();
    assert!(fit_plane_robust(&table, &ps).is_ok());
    c.bench_function("primitives/plane_msac_20k", |b| b.iter(|| fit_plane_robust(black_box(&table), &ps)));

    let s = FitSettings { sigma_m: 0.002, ..Default::default() };
    let sc = DVec3::new(0.05, -0.03, 0.8);
    let sphere = cloud(&mut rng, 14_000, 0.002, |r| {
        let n = DVec3::new(r.random_range(-1.0..1.0), r.random_range(-1.0..1.0), r.random_range(-1.0..1.0)).normalize_or(DVec3::X);
        (sc + 0.06 * n, n)
    });
    assert!(fit_sphere(&sphere, None, &s).is_ok());
    c.bench_function("primitives/sphere_20k", |b| b.iter(|| fit_sphere(black_box(&sphere), None, &s)));

    // A cylinder of radius 4 cm, 15 cm long, axis tilted like an upright
    // can on the table (35 degrees towards the camera from vertical).
    let axis = DVec3::new(0.1, -tilt.cos(), -tilt.sin()).normalize();
    let (u, v) = axis.any_orthonormal_pair();
    let cyl = cloud(&mut rng, 14_000, 0.002, |r| {
        let phi = r.random_range(0.0..std::f64::consts::TAU);
        let n = phi.cos() * u + phi.sin() * v;
        (sc + r.random_range(-0.075..0.075) * axis + 0.04 * n, n)
    });
    assert!(fit_cylinder(&cyl, None, &s).is_ok());
    c.bench_function("primitives/cylinder_20k", |b| b.iter(|| fit_cylinder(black_box(&cyl), None, &s)));

    // A cone of half-angle 15 degrees, radius 4 cm at the middle of a 12 cm
    // extent, same axis.
    let theta = 15f64.to_radians();
    let t_mid = 0.04 / theta.tan();
    let apex = sc - t_mid * axis;
    let cone = cloud(&mut rng, 14_000, 0.002, |r| {
        let t = r.random_range((t_mid - 0.06).powi(2)..(t_mid + 0.06).powi(2)).sqrt();
        let phi = r.random_range(0.0..std::f64::consts::TAU);
        let n = phi.cos() * u + phi.sin() * v;
        (apex + t * axis + t * theta.tan() * n, theta.cos() * n - theta.sin() * axis)
    });
    assert!(fit_cone(&cone, None, &s).is_ok());
    c.bench_function("primitives/cone_20k", |b| b.iter(|| fit_cone(black_box(&cone), None, &s)));
}

criterion_group!(benches, bench);
criterion_main!(benches);
