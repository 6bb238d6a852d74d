//! The plane self-calibration (`tofpipe_core::plane_lens`) on the
//! synthetic 640 x 480 wide-lens frame of `tests/plane_lens.rs` (a wall, a
//! table at a right angle and a block face, 3 mm range noise, ranges 2 cm
//! short): focal length, k1, k2 and the offset from the profile's
//! pinhole, three robust rounds, 4000 points a plane.
//!
//! `cargo bench -p tofpipe-core --bench plane_lens -- --warm-up-time 1 --measurement-time 10`

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use tofpipe_core::plane_lens::{PlaneLensOptions, fit_lens_to_planes};

#[allow(dead_code, unused_imports)]
#[path = "../tests/plane_lens.rs"]
mod scene;

fn bench(c: &mut Criterion) {
    let (truth, range, regions, _) = scene::scene(0.02, 0.003);
    let start = scene::start_camera(&truth);
    let opts = PlaneLensOptions { fit_k2: true, perpendicular: vec![(0, 1)], ..PlaneLensOptions::default() };
    if let Ok(f) = fit_lens_to_planes(&start, &range, &regions, &opts) {
        eprintln!("plane_lens: fx {:.2} (true {:.2}), {} evaluations", f.camera.fx, truth.fx, f.evaluations);
    }
    let mut g = c.benchmark_group("plane_lens");
    g.sample_size(10);
    g.bench_function("three_planes_640x480", |b| b.iter(|| fit_lens_to_planes(black_box(&start), &range, &regions, &opts)));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
