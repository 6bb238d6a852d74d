//! Along-axis view, obstacles, occupancy grid and path of one frame at full
//! resolution (176 x 144, the SR3000 image), on one core
//! (`tofpipe_core::path::ObstacleNavigator::process`): an analytic pipe
//! frame (`tofpipe_core::synth`, the axis of the `pipeline` bench) with a
//! box 30 cm across and 6 cm high resting on the bottom 1.2 m ahead (low
//! enough for the default robot to climb, so that the planner finds a path
//! over it), its ranges computed analytically, and the truth model (no
//! fit: the `pipeline` bench measures that).
//!
//! `cargo bench -p tofpipe-core --bench axisview` (`NAV_BENCH_CPU=N` also
//! reports this thread's CPU time per frame over N frames, for a loaded
//! machine).

mod common;

use criterion::{Criterion, criterion_group, criterion_main};
use glam::DVec3;
use std::hint::black_box;
use tofpipe_core::axisview::PipeBasis;
use tofpipe_core::camera::CameraModel;
use tofpipe_core::config::NavConfig;
use tofpipe_core::fit::PipeModel;
use tofpipe_core::path::{ObstacleNavigator, PathStatus};
use tofpipe_core::pipe::PipeAxis;
use tofpipe_core::synth::SynthScene;

/// Range along unit ray `d` (camera frame, from the camera centre) to the
/// box `lo..hi` given in pipe-frame `(x, y, h)`, slab method.
fn box_range(b: &PipeBasis, d: DVec3, lo: [f64; 3], hi: [f64; 3]) -> Option<f64> {
    let (ox, oy, oh) = b.section(DVec3::ZERO);
    let o = [ox, oy, oh];
    let v = [-d.dot(b.left), d.dot(b.up), d.dot(b.axis)];
    let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
    for k in 0..3 {
        if v[k].abs() < 1e-15 {
            if o[k] < lo[k] || o[k] > hi[k] {
                return None;
            }
            continue;
        }
        let (a, c) = ((lo[k] - o[k]) / v[k], (hi[k] - o[k]) / v[k]);
        t0 = t0.max(a.min(c));
        t1 = t1.min(a.max(c));
    }
    (t0 <= t1 && t0 > 0.0).then_some(t0)
}

fn bench(c: &mut Criterion) {
    let cam = CameraModel::centred(176, 144, 8e-3, 40e-6);
    let rays = cam.pixel_rays();
    let axis = PipeAxis { x0: 0.02, y0: -0.015, x1: 0.035, y1: -0.005, r: 0.2 };
    let model = PipeModel::cylinder(axis);
    let scene = SynthScene { pipe: model, branch: None, end_wall_h: None, albedo: 0.5 };
    let basis = PipeBasis::of(&axis);
    // A box like that of scenes/obstacle_box.toml but 6 cm high: 30 cm
    // across, its bottom where its lower corners meet the wall, 10 cm long.
    let bottom = -(0.04f64 - 0.0225).sqrt();
    let frames: Vec<Vec<f32>> = [1.2, 1.188]
        .iter()
        .map(|&h0| {
            let f = scene.render_rays(&rays, cam.width, cam.height);
            let mut range = f.get("range").expect("range").to_vec();
            for (k, d) in rays.iter().enumerate() {
                if let Some(t) = box_range(&basis, *d, [-0.15, bottom, h0], [0.15, bottom + 0.06, h0 + 0.10])
                    && (range[k] <= 0.0 || t < range[k] as f64)
                {
                    range[k] = t as f32;
                }
            }
            range
        })
        .collect();
    let valids: Vec<Vec<bool>> = frames.iter().map(|r| r.iter().map(|&v| v.is_finite() && v > 0.0).collect()).collect();
    let cfg = NavConfig::default();
    let mut nav = ObstacleNavigator::new(&rays, cam.width, cam.height, &cfg);
    let mut k = 0usize;
    let mut step = |nav: &mut ObstacleNavigator| {
        let i = k % 2;
        let out = nav.process(&rays, &frames[i], &valids[i], Some(model), k, k as f64 * 0.04, false);
        k += 1;
        out
    };
    let first = step(&mut nav);
    eprintln!(
        "obstacles {:?}, status {:?}, wall coverage {:.2}",
        first.obstacles.obstacles.iter().map(|o| (o.distance_m, o.width_m, o.height_m)).collect::<Vec<_>>(),
        first.path.status,
        first.wall_coverage
    );
    assert!(!first.obstacles.obstacles.is_empty() && first.path.status == PathStatus::Ok);
    common::report_cpu_time(|| {
        black_box(step(&mut nav));
    });
    c.bench_function("axis_view_grid_path_176x144", |b| b.iter(|| black_box(step(&mut nav).path.status)));
}

criterion_group!(benches, bench);
criterion_main!(benches);
