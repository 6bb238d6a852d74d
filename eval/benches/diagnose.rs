//! `tofpipe diagnose` on a 20-frame dataset: the T junction at 3 frames
//! per second (the tests use 2.5, which gives 19), rendered once with a hidden
//! wiggle, then diagnosed per iteration. Two cases: 88 x 72 pixels of the
//! sr3000 geometry with multipath off in the starting profile (as the
//! tests), and the full 176 x 144 sr3000 with multipath on.
//!
//! `cargo bench -p tofpipe-eval --bench diagnose`

use criterion::{Criterion, criterion_group, criterion_main};
use std::path::{Path, PathBuf};
use tofpipe_eval::diagnose::{self, Holdout, Options};
use tofpipe_sim::output::{RenderOptions, render_dataset};

const FRAMES: usize = 20;

fn dataset(dir: &Path, sets: &[String]) -> PathBuf {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/t_junction.toml")).unwrap();
    let scene = dir.join("t_junction.toml");
    std::fs::write(&scene, text.replace("fps = 10.0", "fps = 3.0")).unwrap();
    let out = dir.join("measured");
    let mut s = sets.to_vec();
    s.push("sensor.wiggling.h3=0.08".into());
    render_dataset(
        &RenderOptions {
            scene,
            out: out.clone(),
            camera: "sr3000".into(),
            sets: s,
            frames: Some(FRAMES),
            seed: Some(1),
            previews: false,
            cancel: None,
        },
        &|_, _| {},
    )
    .unwrap();
    out
}

fn bench(c: &mut Criterion) {
    let small: Vec<String> = ["optics.width=88", "optics.height=72", "optics.pixel_pitch_m=80e-6", "sensor.multipath.enabled=false"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let mut g = c.benchmark_group("diagnose");
    g.sample_size(10);
    for (name, sets) in [("20_frames_88x72_multipath_off", small), ("20_frames_176x144_multipath_on", Vec::new())] {
        let dir = tempfile::tempdir().unwrap();
        let data = dataset(dir.path(), &sets);
        let opts = Options { measured: data, sets: sets.clone(), holdout: Holdout::Every(4), ..Options::default() };
        g.bench_function(name, |b| b.iter(|| diagnose::run(&opts).unwrap()));
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
