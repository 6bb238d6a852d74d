//! Seeded random properties of the renderer.

mod common;
use common::*;
use rand::{Rng, SeedableRng};
use tofpipe_core::frame::channels as ch;

/// Random straight pipes (direction, diameter, length) with random camera
/// poses inside them: every hit lies on the pipe wall (distance from the
/// axis = r) or on the closed end plane, within 1e-5 m.
#[test]
fn hits_lie_on_the_surface_of_random_straight_pipes() {
    for seed in 0..40u64 {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let dir = glam::DVec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-0.5..0.5)).normalize();
        let start = glam::DVec3::new(rng.random_range(-5.0..5.0), rng.random_range(-5.0..5.0), rng.random_range(-2.0..2.0));
        let diameter = rng.random_range(0.1..1.2);
        let r = diameter / 2.0;
        let len = rng.random_range(1.0..8.0);
        let end = start + dir * len;
        // Camera inside: along the axis, off it by up to 0.8 r, looking
        // roughly forwards.
        let s = rng.random_range(0.05..0.6) * len;
        let side = dir.any_orthonormal_vector();
        let side = glam::DQuat::from_axis_angle(dir, rng.random_range(0.0..std::f64::consts::TAU)) * side;
        let pos = start + dir * s + side * (rng.random_range(0.0..0.8) * r);
        let look = pos + dir + glam::DVec3::new(rng.random_range(-0.3..0.3), rng.random_range(-0.3..0.3), rng.random_range(-0.3..0.3));
        let text = format!(
            "format = \"tofpipe-scene\"\nversion = 1\n[[nodes]]\nid = \"a\"\nposition = {:?}\n[[nodes]]\nid = \"b\"\nposition = {:?}\nend = \"closed\"\n[[pipes]]\nid = \"p\"\nfrom = \"a\"\nto = \"b\"\ndiameter_m = {diameter}\n[trajectory]\n[[trajectory.poses]]\nposition = {:?}\nlook_at = {:?}\n",
            start.to_array(),
            end.to_array(),
            pos.to_array(),
            look.to_array()
        );
        let rend = renderer_from_text(&text, "ideal");
        let out = rend.render(0, seed).unwrap();
        let gt = out.frame.channel(ch::GT_RANGE).unwrap();
        let mut hits = 0;
        for row in (0..rend.camera.height).step_by(3) {
            for col in (0..rend.camera.width).step_by(3) {
                let t = gt[row * rend.camera.width + col] as f64;
                if t == 0.0 {
                    continue; // escaped through the open end
                }
                // Recompute the point in f64 from f32 range: f32 rounding of a
                // range up to ~10 m is < 1e-6 m.
                let p = out.pose.position + out.pose.rotation * rend.camera.pixel_ray(col, row) * t;
                let q = p - start;
                let along = q.dot(dir);
                let radial = (q - dir * along).length();
                let on_wall = (radial - r).abs() < 1e-5 && along > -1e-5 && along < len + 1e-5;
                let on_end = (along - len).abs() < 1e-5 && radial < r + 1e-5;
                assert!(on_wall || on_end, "seed {seed} ({col},{row}): radial {radial} vs r {r}, along {along} of {len}");
                hits += 1;
            }
        }
        assert!(hits > 1000, "seed {seed}: {hits}");
    }
}

/// The BVH finds the same closest visible hit as testing every primitive,
/// for rays in random directions from every 10th pose of the network.
#[test]
fn bvh_agrees_with_brute_force_on_the_network() {
    let r = renderer("network", "ideal", &[]);
    let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
    let mut hits = 0;
    for k in (0..r.len()).step_by(10) {
        let pose = r.pose(k).unwrap();
        for _ in 0..500 {
            let d = glam::DVec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)).normalize();
            let a = r.geom.trace(pose.position, d, 1e-6, f64::INFINITY);
            let b = r.geom.trace_brute_force(pose.position, d, 1e-6, f64::INFINITY);
            match (a, b) {
                (Some(a), Some(b)) => {
                    assert_eq!(a.prim, b.prim, "pose {k} dir {d}");
                    assert!((a.t - b.t).abs() < 1e-12, "pose {k}: {} vs {}", a.t, b.t);
                    hits += 1;
                }
                (None, None) => {}
                (a, b) => panic!("pose {k} dir {d}: bvh {a:?} vs brute {b:?}"),
            }
        }
    }
    assert!(hits > 10_000, "{hits}");
}

/// Tracing a bundle of rays among the primitives its pyramid can reach
/// (the renderer's path for primary rays) finds the same closest visible
/// hit as testing every primitive: random bundles of 8 x 8 rays, up to
/// 6 degrees across, from every 10th pose of the network, T-junction and
/// obstacle scenes. Four rays traced together in SIMD lanes give the same
/// bits as one at a time; the shadow-ray query `occluded` agrees.
#[test]
fn culled_bundles_agree_with_brute_force() {
    use tofpipe_sim::geometry::RayPyramid;
    let mut rng = rand_pcg::Pcg64::seed_from_u64(4);
    use tofpipe_sim::lanes::V4;
    let mut hits = 0;
    let mut lane_hits = 0;
    for scene in ["network", "t_junction", "obstacle_box", "obstacle_blocking", "tabletop"] {
        let r = renderer(scene, "ideal", &[]);
        assert!(r.geom.culls(), "{scene}: {} primitives", r.geom.prims.len());
        let mut cands = Vec::new();
        for k in (0..r.len()).step_by(10) {
            let pose = r.pose(k).unwrap();
            for _ in 0..40 {
                let a = glam::DVec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)).normalize();
                let (u, v) = a.any_orthonormal_pair();
                let half = rng.random_range(0.001..0.05);
                let rays: Vec<glam::DVec3> = (0..64)
                    .map(|i| (a + u * (half * ((i % 8) as f64 / 3.5 - 1.0)) + v * (half * ((i / 8) as f64 / 3.5 - 1.0))).normalize())
                    .collect();
                let py = RayPyramid::enclosing(&rays).unwrap();
                assert!(rays.iter().all(|d| py.normals.iter().all(|n| n.dot(*d) <= 0.0)), "pyramid leaves out a ray");
                r.geom.cull(pose.position, &py, &mut cands);
                // Four rays at a time in SIMD lanes: the same bits as one
                // at a time (hit point and normal included).
                for q in rays.chunks(4) {
                    let lanes = r.geom.trace_among4(
                        &cands,
                        pose.position,
                        &V4::from_lanes([q[0], q[1], q[2], q[3]]),
                        1e-6,
                        tofpipe_sim::lanes::F4::splat(f64::INFINITY),
                    );
                    for (k, d) in q.iter().enumerate() {
                        let l = lanes.lane(k);
                        let s = r.geom.trace_among(&cands, pose.position, *d, 1e-6, f64::INFINITY);
                        let bits = |h: Option<tofpipe_sim::geometry::Hit>| {
                            h.map(|h| (h.prim, h.t.to_bits(), h.point.to_array().map(f64::to_bits), h.normal.to_array().map(f64::to_bits)))
                        };
                        assert_eq!(bits(l), bits(s), "{scene} pose {k} dir {d}: four lanes vs one ray");
                        lane_hits += l.is_some() as usize;
                    }
                }
                for d in &rays {
                    let a = r.geom.trace_among(&cands, pose.position, *d, 1e-6, f64::INFINITY);
                    let b = r.geom.trace_brute_force(pose.position, *d, 1e-6, f64::INFINITY);
                    // The shadow-ray query agrees: something in the way over
                    // the whole ray, nothing before the closest hit.
                    assert_eq!(r.geom.occluded(pose.position, *d, 1e-6, f64::INFINITY), b.is_some(), "{scene} pose {k} dir {d}: occluded");
                    if let Some(b) = b {
                        assert!(
                            !r.geom.occluded(pose.position, *d, 1e-6, b.t * (1.0 - 1e-9)),
                            "{scene} pose {k} dir {d}: occluded before the hit"
                        );
                    }
                    match (a, b) {
                        (Some(a), Some(b)) => {
                            // Exact: the same primitive tests in another order.
                            assert_eq!((a.prim, a.t), (b.prim, b.t), "{scene} pose {k} dir {d}");
                            hits += 1;
                        }
                        (None, None) => {}
                        (a, b) => panic!("{scene} pose {k} dir {d}: culled {a:?} vs brute {b:?}"),
                    }
                }
            }
        }
    }
    assert!(hits > 50_000, "{hits}");
    assert_eq!(lane_hits, hits);
}
