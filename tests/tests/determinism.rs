//! The same scene and seed give byte-identical datasets.

mod common;
use common::*;
use tofpipe_sim::output::{RenderOptions, render_dataset};

fn render_to(dir: &std::path::Path) {
    let opts = RenderOptions {
        scene: scene_path("y_junction"),
        out: dir.to_path_buf(),
        camera: "ideal".into(),
        sets: vec!["sensor.subpixel.enabled=true".into(), "sensor.subpixel.n=2".into()],
        frames: Some(5),
        seed: Some(7),
        previews: true,
        cancel: None,
    };
    let s = render_dataset(&opts, &|_, _| {}).unwrap();
    assert_eq!(s.frames, 5);
}

fn files(dir: &std::path::Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    for sub in ["", "frames", "preview"] {
        let d = dir.join(sub);
        let mut names: Vec<_> = std::fs::read_dir(&d).unwrap().flatten().filter(|e| e.path().is_file()).map(|e| e.path()).collect();
        names.sort();
        for p in names {
            out.push((p.strip_prefix(dir).unwrap().display().to_string(), std::fs::read(&p).unwrap()));
        }
    }
    out
}

#[test]
fn same_scene_and_seed_give_the_same_bytes() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    render_to(&a);
    render_to(&b);
    let (fa, fb) = (files(&a), files(&b));
    // dataset.json, scene.toml, 5 frames, 10 previews.
    assert_eq!(fa.len(), 2 + 5 + 10);
    for ((na, ba), (nb, bb)) in fa.iter().zip(&fb) {
        assert_eq!(na, nb);
        assert!(ba == bb, "{na} differs");
    }
    // Read back through core: the dataset opens and its frames have the channels.
    let ds = tofpipe_core::dataset::Dataset::open(&a).unwrap();
    assert_eq!(ds.len(), 5);
    let f = ds.frame(4).unwrap();
    for c in ["range", "amplitude", "intensity", "gt.range", "gt.depth", "gt.label", "gt.normal.X", "gt.normal.Y", "gt.normal.Z"] {
        assert!(f.get(c).is_some(), "channel {c}");
    }
    assert_eq!(ds.meta.frames[4].truth.landmarks.len(), 1);
    assert_eq!(ds.meta.camera.fx, 200.0);
}

/// Tracing and shading four pixels at a time in SIMD lanes writes the same
/// bits as the one-ray-at-a-time code, in every channel: every 7th frame of
/// the network, the obstacle and the table-top scenes, ideal camera (one ray per pixel)
/// and sr3000 without multipath (adaptive sub-pixel rays, all defects).
#[test]
fn simd_lanes_give_the_bits_of_one_ray_at_a_time() {
    let mut compared = 0;
    for (scene, camera, sets) in [
        ("network", "ideal", &[][..]),
        ("obstacle_box", "ideal", &[][..]),
        ("obstacle_blocking", "ideal", &[][..]),
        ("t_junction", "sr3000", &["sensor.multipath.enabled=false"][..]),
        // free-standing objects: spheres, rectangles, cones, caps
        ("tabletop", "ideal", &[][..]),
        ("tabletop", "sr3000", &["sensor.multipath.enabled=false"][..]),
        // every pixel supersampled, 9 rays: a short last group of lanes
        ("obstacle_box", "sr3000", &["sensor.multipath.enabled=false", "sensor.subpixel.adaptive=false", "sensor.subpixel.n=3"][..]),
    ] {
        let mut r = renderer(scene, camera, sets);
        for k in (0..r.len()).step_by(7) {
            r.lanes = true;
            let a = r.render(k, 3).unwrap().frame;
            r.lanes = false;
            let b = r.render(k, 3).unwrap().frame;
            for name in a.channel_names() {
                let (x, y) = (a.channel(name).unwrap(), b.channel(name).unwrap());
                assert!(x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits()), "{scene} {camera} frame {k} channel {name} differs");
                compared += 1;
            }
        }
    }
    assert!(compared > 300, "{compared}");
}
