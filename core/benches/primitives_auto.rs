//! The automatic mode of the primitive recognition (the grasping paper,
//! section III) on the full 176 x 144 synthetic table-top frame of
//! `tests/primitives_auto.rs` (eight objects on a table, exact ray casting,
//! 2 mm range noise), default settings but `sigma_m = 0.002`; and the same
//! frame decimated by 2.
//!
//! `cargo bench -p tofpipe-core --bench primitives_auto -- --warm-up-time 1 --measurement-time 5`

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use tofpipe_core::primitives::auto::{AutoSettings, find_primitives};

#[allow(dead_code, unused_imports)]
#[path = "../tests/primitives_auto.rs"]
mod scene;

fn bench(c: &mut Criterion) {
    let pts = scene::render(&scene::scene(), 0.002, 2);
    let s = AutoSettings { sigma_m: 0.002, ..AutoSettings::default() };
    let n = find_primitives(&pts, scene::W, scene::H, &s).map(|v| v.len()).unwrap_or(0);
    eprintln!("primitives_auto: {n} primitives found");
    c.bench_function("primitives_auto/tabletop_176x144", |b| b.iter(|| find_primitives(black_box(&pts), scene::W, scene::H, &s)));
    let s2 = AutoSettings { decimation: 2, min_inliers: 12, window_px: 2, ..s };
    c.bench_function("primitives_auto/tabletop_176x144_decimation2", |b| {
        b.iter(|| find_primitives(black_box(&pts), scene::W, scene::H, &s2))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
