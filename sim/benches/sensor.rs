//! The sensor read-out of one 176 x 144 frame: the whole sr3000 chain, the
//! chain without PSF scattering, and the PSF step alone.
//!
//! `cargo bench -p tofpipe-sim --bench sensor`

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use tofpipe_sim::profile::CameraProfile;
use tofpipe_sim::sensor::{LightImage, Sensor, phase_of_path};

/// A pipe-like image: amplitude falling with the cube of range from the
/// image centre outwards, plus a bright near box.
fn scene(w: usize, h: usize, f: f64) -> LightImage {
    let mut l = LightImage::zeros(w, h);
    for y in 0..h {
        for x in 0..w {
            let r = ((x as f64 - 87.5).hypot(y as f64 - 71.5) / 113.0).max(0.05);
            let (a, d) = if (70..100).contains(&x) && (50..80).contains(&y) {
                (1.0 / 0.16, 0.4)
            } else {
                let d = 0.2 / r;
                (0.5 * 0.2 / (d * d * d), d)
            };
            let phi = phase_of_path(2.0 * d, f);
            let p = y * w + x;
            l.re[p] = a * phi.cos();
            l.im[p] = -a * phi.sin();
            l.dc[p] = a;
        }
    }
    l
}

fn bench(c: &mut Criterion) {
    let p = CameraProfile::load("sr3000", &[]).expect("sr3000 profile");
    let cam = p.camera();
    let light = scene(cam.width, cam.height, p.modulation_hz);
    let full = Sensor::new(&p.sensor, p.modulation_hz, &cam);
    let mut no_psf_cfg = p.sensor.clone();
    no_psf_cfg.psf.enabled = false;
    let no_psf = Sensor::new(&no_psf_cfg, p.modulation_hz, &cam);
    let psf = full.psf_model().expect("sr3000 has PSF on");
    let mut frame = 0u64;
    c.bench_function("sensor/sr3000_full_readout_176x144", |b| {
        b.iter(|| {
            frame += 1;
            black_box(full.read_out(black_box(&light), 1, frame))
        })
    });
    c.bench_function("sensor/sr3000_readout_without_psf_176x144", |b| {
        b.iter(|| {
            frame += 1;
            black_box(no_psf.read_out(black_box(&light), 1, frame))
        })
    });
    c.bench_function("sensor/psf_step_176x144", |b| {
        b.iter_batched_ref(
            || light.clone(),
            |l| black_box(psf.apply(l)),
            criterion::BatchSize::SmallInput,
        )
    });
    let ideal = Sensor::new(&Default::default(), p.modulation_hz, &cam);
    c.bench_function("sensor/ideal_readout_176x144", |b| {
        b.iter(|| black_box(ideal.read_out(black_box(&light), 1, 0)))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
