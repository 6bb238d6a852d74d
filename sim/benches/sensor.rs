//! The sensor read-out of one 176 x 144 frame: the whole sr3000 chain, the
//! chain without PSF scattering, and the PSF step alone.
//!
//! `cargo bench -p tofpipe-sim --bench sensor`
//!
//! After criterion's wall-clock figures the bench prints the CPU time per
//! frame (all threads, from `/proc/self/stat`) of the same cases: on a
//! machine shared with other work, wall time measures the neighbours as
//! much as the code, CPU time measures the work. A libm `atan2 + hypot`
//! loop over the same number of pixels calibrates the machine's speed.

use criterion::{Criterion, criterion_group};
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

struct Cases {
    full: Sensor,
    no_psf: Sensor,
    ideal: Sensor,
    light: LightImage,
}

fn cases() -> Cases {
    let p = CameraProfile::load("sr3000", &[]).expect("sr3000 profile");
    let cam = p.camera();
    let light = scene(cam.width, cam.height, p.modulation_hz);
    let full = Sensor::new(&p.sensor, p.modulation_hz, &cam);
    let mut no_psf_cfg = p.sensor.clone();
    no_psf_cfg.psf.enabled = false;
    let no_psf = Sensor::new(&no_psf_cfg, p.modulation_hz, &cam);
    let ideal = Sensor::new(&Default::default(), p.modulation_hz, &cam);
    Cases { full, no_psf, ideal, light }
}

/// CPU seconds (user + system, all threads) used by this process so far.
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // fields after the parenthesised command name; utime, stime are 14, 15
    let rest = stat.rsplit_once(')').map(|(_, r)| r).unwrap_or("");
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    (ticks(11) + ticks(12)) / 100.0
}

fn cpu_per_iter(mut f: impl FnMut(), seconds: f64) -> f64 {
    for _ in 0..20 {
        f();
    }
    let t0 = cpu_seconds();
    let wall = std::time::Instant::now();
    let mut n = 0u64;
    while wall.elapsed().as_secs_f64() < seconds {
        f();
        n += 1;
    }
    (cpu_seconds() - t0) / n as f64
}

fn cpu_report() {
    let c = cases();
    let psf = c.full.psf_model().expect("sr3000 has PSF on");
    let xs: Vec<(f64, f64)> = (0..c.light.re.len()).map(|i| ((i as f64 * 0.37).sin(), (i as f64 * 0.11).cos())).collect();
    let mut frame = 0u64;
    println!("\nCPU time per 176 x 144 frame, all threads ({} rayon threads):", rayon::current_num_threads());
    let rows: Vec<(&str, f64)> = vec![
        (
            "sr3000 full read-out",
            cpu_per_iter(
                || {
                    frame += 1;
                    black_box(c.full.read_out(&c.light, 1, frame));
                },
                4.0,
            ),
        ),
        (
            "sr3000 read-out without PSF",
            cpu_per_iter(
                || {
                    frame += 1;
                    black_box(c.no_psf.read_out(&c.light, 1, frame));
                },
                4.0,
            ),
        ),
        (
            "PSF step alone",
            cpu_per_iter(
                || {
                    let mut l = c.light.clone();
                    black_box(psf.apply(&mut l));
                },
                4.0,
            ),
        ),
        (
            "ideal read-out",
            cpu_per_iter(
                || {
                    black_box(c.ideal.read_out(&c.light, 1, 0));
                },
                3.0,
            ),
        ),
        (
            "calibration: libm atan2 + hypot per pixel",
            cpu_per_iter(
                || {
                    let mut s = 0.0;
                    for &(x, y) in black_box(&xs) {
                        s += y.atan2(x) + x.hypot(y);
                    }
                    black_box(s);
                },
                3.0,
            ),
        ),
    ];
    for (name, t) in rows {
        println!("  {name:45} {:8.3} ms", t * 1e3);
    }
}

fn bench(c: &mut Criterion) {
    let Cases { full, no_psf, ideal, light } = cases();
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
        b.iter_batched_ref(|| light.clone(), |l| black_box(psf.apply(l)), criterion::BatchSize::SmallInput)
    });
    c.bench_function("sensor/ideal_readout_176x144", |b| b.iter(|| black_box(ideal.read_out(black_box(&light), 1, 0))));
}

criterion_group!(benches, bench);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    if std::env::args().any(|a| a == "--bench") {
        cpu_report();
    }
}
