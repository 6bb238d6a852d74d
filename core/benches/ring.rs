//! Laser-ring profiler, one 1280 x 720 frame of the ASODVS (the laser-ring
//! paper's Table 1 camera) seeing the 500 x 600 mm duct of its section 6.3
//! with the 76 mm baseline: stripe extraction (1440 azimuths, eq. 10),
//! linking (eqs. 11-12) and reconstruction onto the laser plane (eq. 9),
//! separately and together, on one core.
//!
//! `cargo bench -p tofpipe-core --bench ring -- --warm-up-time 1 --measurement-time 3`

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use tofpipe_core::ring::camera::OmniCamera;
use tofpipe_core::ring::link::{self, LinkParams};
use tofpipe_core::ring::reconstruct::{self, CrossSection};
use tofpipe_core::ring::stripe::{self, LaserImage, StripeParams};

const BASELINE: f64 = 0.076;

/// The duct's laser image: a Gaussian stripe (sigma 1.5 px) at the radius
/// where each azimuth's wall meets the laser plane, on a 2 % background.
fn duct_frame(cam: &OmniCamera) -> Vec<f32> {
    let (w, h) = (0.5, 0.6);
    let mut img = vec![0.02f32; cam.width * cam.height];
    for v in 0..cam.height {
        for u in 0..cam.width {
            let s = cam.pixel_to_sensor(u as f64, v as f64);
            let rho = s[0].hypot(s[1]);
            if !(rho > 250.0 && rho < 310.0) {
                continue;
            }
            let theta = reconstruct::azimuth(s[0], s[1]);
            let (c, sn) = (theta.cos().abs().max(1e-12), theta.sin().abs().max(1e-12));
            let r = (0.5 * w / c).min(0.5 * h / sn);
            if let Some(rs) = cam.stripe_rho(BASELINE, r) {
                let x = (rho - rs) / 1.5;
                img[v * cam.width + u] += (-0.5 * x * x).exp() as f32;
            }
        }
    }
    img
}

fn bench(c: &mut Criterion) {
    let cam = OmniCamera::asodvs();
    let img = duct_frame(&cam);
    let image = LaserImage::new(cam.width, cam.height, &img).expect("image size");
    let sp = StripeParams::default();
    let lp = LinkParams::default();
    let s = stripe::extract(&cam, &image, &sp).expect("stripe");
    let l = link::link(&cam, &image, &s, &lp).expect("link");
    let mut g = c.benchmark_group("ring_1280x720_duct");
    g.bench_function("extract", |b| b.iter(|| black_box(stripe::extract(&cam, black_box(&image), &sp).map(|s| s.found()))));
    g.bench_function("link", |b| b.iter(|| black_box(link::link(&cam, &image, black_box(&s), &lp).map(|l| l.found()))));
    g.bench_function("reconstruct", |b| {
        b.iter(|| black_box(CrossSection::from_stripe(&cam, BASELINE, black_box(&l.points)).map(|x| x.len())))
    });
    g.bench_function("extract_link_reconstruct", |b| {
        b.iter(|| {
            let s = stripe::extract(&cam, black_box(&image), &sp).expect("stripe");
            let l = link::link(&cam, &image, &s, &lp).expect("link");
            black_box(CrossSection::from_stripe(&cam, BASELINE, &l.points).map(|x| x.len()))
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
