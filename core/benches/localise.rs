//! One step of the localisation particle filter (`tofpipe_core::localise`)
//! with 1000 particles on a 14 m route of five landmarks, from the state
//! after 150 frames of a simulated drive (two detections in view):
//!
//! - `localise/step`: motion, weighting and systematic resampling (forced,
//!   as if the effective sample size had dropped);
//! - `localise/frame`: what `navigate` runs per frame: motion, weighting,
//!   resampling when needed and the estimate (the hypotheses' clustering).
//!
//! `cargo bench -p tofpipe-core --bench localise`

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use tofpipe_core::dataset::LandmarkKind;
use tofpipe_core::localise::{LocalisationConfig, Localiser, Measurement};
use tofpipe_core::map::{LandmarkMap, MapLandmark, MapRun};
use tofpipe_core::track::Side;

fn bench(c: &mut Criterion) {
    let lms = [(2.5, Side::Left), (5.0, Side::Right), (7.2, Side::Left), (7.2, Side::Right), (12.5, Side::Right)];
    let map = LandmarkMap::new(
        "bench",
        vec![MapRun { id: "a".into(), start_m: 0.0, end_m: 7.0 }, MapRun { id: "b".into(), start_m: 7.0, end_m: 14.0 }],
        lms.iter()
            .enumerate()
            .map(|(i, &(arc_m, side))| MapLandmark { id: format!("l{i}"), kind: LandmarkKind::TJunction, side, arc_m })
            .collect(),
    )
    .expect("map");
    // The robot at 0.3 m/s from 0.4 m, seeing every landmark 0.3-2.4 m
    // ahead (noise-free: the cost does not depend on the noise).
    let seen = |s: f64| -> Vec<Measurement> {
        lms.iter()
            .filter(|l| (0.3..2.4).contains(&(l.0 - s)))
            .map(|&(a, side)| Measurement { distance_m: a - s, side, confirmed: true })
            .collect()
    };
    let mut f = Localiser::new(&map, LocalisationConfig::default()).expect("filter");
    let frames = 150;
    for k in 0..frames {
        let t = k as f64 / 10.0;
        f.step(k, t, &seen(0.4 + 0.3 * t));
    }
    let t = frames as f64 / 10.0;
    let next = seen(0.4 + 0.3 * t);
    assert_eq!(next.len(), 2, "two landmarks in view at s = {}", 0.4 + 0.3 * t);
    c.bench_function("localise/step", |b| {
        b.iter_batched(
            || f.clone(),
            |mut f| {
                f.predict(0.1);
                f.update(black_box(&next));
                f.resample();
                f
            },
            BatchSize::SmallInput,
        )
    });
    c.bench_function("localise/frame", |b| {
        b.iter_batched(|| f.clone(), |mut f| black_box(f.step(frames, t, black_box(&next))), BatchSize::SmallInput)
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
