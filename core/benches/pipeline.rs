//! The whole per-frame navigation pipeline at full resolution (176 x 144,
//! no sub-sampling), warm-started, on one core: an analytic pipe frame
//! with a T opening at 1 m (`tofpipe_core::synth`).
//!
//! `cargo bench -p tofpipe-core --bench pipeline` (`NAV_BENCH_CONFIG=FILE`
//! for another configuration, `NAV_BENCH_VERBOSE=1` for the fits' cost
//! evaluations, `NAV_BENCH_CPU=N` for CPU time per frame over N frames)

mod common;

use criterion::{Criterion, criterion_group, criterion_main};
use glam::DVec3;
use std::hint::black_box;
use tofpipe_core::camera::CameraModel;
use tofpipe_core::config::NavConfig;
use tofpipe_core::fit::PipeModel;
use tofpipe_core::nav::Navigator;
use tofpipe_core::pipe::PipeAxis;
use tofpipe_core::synth::{Branch, SynthScene};

fn bench(c: &mut Criterion) {
    let cam = CameraModel::centred(176, 144, 8e-3, 40e-6);
    let axis = PipeAxis { x0: 0.02, y0: -0.015, x1: 0.035, y1: -0.005, r: 0.2 };
    let u = axis.direction();
    let scene = SynthScene {
        pipe: PipeModel::cylinder(axis),
        branch: Some(Branch { origin: axis.origin() + u * 1.2, direction: (DVec3::X - u * u.x).normalize(), radius: 0.2 }),
        end_wall_h: None,
        albedo: 0.5,
    };
    // Two frames 1.2 cm apart (0.3 m/s at 25 frames/s), alternated, so each
    // fit starts from the other frame's answer as in a run.
    let frames = [scene.render(&cam), {
        let mut s = scene.clone();
        if let Some(b) = s.branch.as_mut() {
            b.origin -= u * 0.012;
        }
        s.render(&cam)
    }];
    // NAV_BENCH_CONFIG=FILE benches another configuration (TOML).
    let cfg = match std::env::var_os("NAV_BENCH_CONFIG") {
        Some(p) => NavConfig::load(std::path::Path::new(&p)).expect("config"),
        None => NavConfig::default(),
    };
    let mut nav = Navigator::new(&cam, cfg).expect("navigator");
    let mut k = 0usize;
    for f in &frames {
        nav.process(f, k, 0.0).expect("frame");
        k += 1;
    }
    if std::env::var_os("NAV_BENCH_VERBOSE").is_some() {
        let out = nav.process(&frames[k % 2], k, 0.0).expect("frame").detections;
        k += 1;
        eprintln!(
            "cylinder evaluations {:?}, cone evaluations {:?}, points {:?}",
            out.cylinder.as_ref().map(|m| m.evaluations),
            out.cone.as_ref().map(|m| m.evaluations),
            out.cone.as_ref().map(|m| m.points)
        );
    }
    common::report_cpu_time(|| {
        black_box(nav.process(&frames[k % 2], k, k as f64 * 0.04).expect("frame"));
        k += 1;
    });
    c.bench_function("nav_frame_176x144_warm", |b| {
        b.iter(|| {
            let out = nav.process(black_box(&frames[k % 2]), k, k as f64 * 0.04).expect("frame");
            k += 1;
            black_box(out.detections.landmarks.len())
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
