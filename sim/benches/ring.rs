//! One 1280 x 720 ring frame (the asodvs profile: 4 x 4 supersampling
//! near the sheet, blur, noise) of a straight 40 cm pipe, and the frame's
//! truth cross-section alone (3600 rays).
//!
//! `cargo bench -p tofpipe-sim --bench ring`

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::path::Path;
use tofpipe_sim::ring::{RingProfile, RingRenderer, truth};
use tofpipe_sim::scene::Scene;

const SCENE: &str = r#"format = "tofpipe-scene"
version = 1
[defaults]
diameter_m = 0.4
albedo = 0.5
[[nodes]]
id = "a"
position = [0.0, 0.0, 0.0]
[[nodes]]
id = "b"
position = [3.0, 0.0, 0.0]
end = "closed"
[[pipes]]
id = "main"
from = "a"
to = "b"
[trajectory]
route = ["a", "b"]
start_m = 1.0
end_m = 1.0
"#;

fn bench(c: &mut Criterion) {
    let scene = Scene::parse(SCENE, Path::new("bench.toml")).expect("bench scene");
    let r = RingRenderer::new(&scene, RingProfile::load("asodvs", &[]).expect("asodvs")).expect("renderer");
    let pose = r.pose(0).expect("pose");
    let mut g = c.benchmark_group("ring");
    g.sample_size(10);
    g.bench_function("frame_1280x720_straight_pipe", |b| b.iter(|| black_box(r.render(0, 1).expect("render"))));
    g.bench_function("truth_cross_section_3600_rays", |b| {
        b.iter(|| black_box(truth::cross_section(&r.geom, &pose, 0.076, truth::CROSS_SECTION_RAYS)))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
