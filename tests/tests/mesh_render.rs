//! Rendering the tessellated mesh (one-sided triangles) against the
//! analytic geometry it was made from.

mod common;
use common::*;
use glam::DVec3;
use tofpipe_core::frame::channels as ch;
use tofpipe_sim::geometry::{Owner, Primitive, SceneGeometry, Shape};
use tofpipe_sim::mesh::tessellate;
use tofpipe_sim::network::Network;
use tofpipe_sim::profile::CameraProfile;
use tofpipe_sim::render::Renderer;
use tofpipe_sim::scene::Scene;

/// The facets are inscribed: each mesh hit lies on the ray before the
/// analytic hit, and its distance to the true surface (along the surface
/// normal) is at most the sagitta `r (1 - cos(pi / segments))`.
#[test]
fn straight_mesh_agrees_with_analytic_within_the_sagitta() {
    let scene = Scene::load(&scene_path("straight")).unwrap();
    let net = Network::build(&scene).unwrap();
    let mesh = tessellate(&net, 128).unwrap();
    let sag = mesh.sagitta_m;
    assert!(sag > 1e-5 && sag < 1e-4, "sagitta {sag}");
    let profile = CameraProfile::load("ideal", &[]).unwrap();
    let an = Renderer::new(&scene, profile.clone()).unwrap();
    let me = Renderer::with_geometry(&scene, profile, SceneGeometry::from_mesh(&mesh)).unwrap();
    let (fa, fm) = (an.render(0, 1).unwrap().frame, me.render(0, 1).unwrap().frame);
    let (ta, tm) = (fa.channel(ch::GT_RANGE).unwrap(), fm.channel(ch::GT_RANGE).unwrap());
    let (la, lm) = (fa.channel(ch::GT_LABEL).unwrap(), fm.channel(ch::GT_LABEL).unwrap());
    let (aa, am) = (fa.channel(ch::AMPLITUDE).unwrap(), fm.channel(ch::AMPLITUDE).unwrap());
    let nz = fa.channel(ch::GT_NORMAL_Z).unwrap();
    let nx = fa.channel(ch::GT_NORMAL_X).unwrap();
    let ny = fa.channel(ch::GT_NORMAL_Y).unwrap();
    let cam = &an.camera;
    let mut same = 0;
    let mut worst: f64 = 0.0;
    for row in 0..cam.height {
        for col in 0..cam.width {
            let i = row * cam.width + col;
            if la[i] != lm[i] {
                continue;
            }
            same += 1;
            let d = cam.pixel_ray(col, row);
            let n = DVec3::new(nx[i] as f64, ny[i] as f64, nz[i] as f64);
            let cos = n.dot(-d);
            let dt = ta[i] as f64 - tm[i] as f64;
            // f32 storage of ranges up to 3 m: 0.3 um.
            assert!(dt > -1e-6, "({col},{row}): mesh hit behind the analytic one by {dt}");
            let normal_gap = dt * cos;
            worst = worst.max(normal_gap);
            assert!(normal_gap <= sag + 1e-6, "({col},{row}): {normal_gap} m from the surface, sagitta {sag}");
            // Amplitude: the facet normal is within pi / segments of the true
            // one, and the distance within the gap.
            let rel = (am[i] as f64 / aa[i] as f64 - 1.0).abs();
            let tan = (1.0 - cos * cos).sqrt() / cos;
            let bound = tan * (std::f64::consts::PI / 128.0) + 2.0 * dt / ta[i] as f64 + 1e-5;
            assert!(rel <= bound, "({col},{row}): amplitude {} vs {}, {rel} > {bound}", am[i], aa[i]);
        }
    }
    assert!(same as f64 > 0.99 * cam.len() as f64, "{same} pixels with the same label");
    assert!(worst > 0.1 * sag, "the gap {worst} is far below the sagitta {sag}: mesh not used?");
}

/// A triangle is hit from its front only and reports the exact point.
#[test]
fn triangle_is_one_sided_and_exact() {
    let tri = |a, b, c| Primitive {
        shape: Shape::Triangle(tofpipe_sim::geometry::Triangle { a, b, c, two_sided: false }),
        albedo: 0.5,
        owner: Owner::Obstacle(0),
        clip: Vec::new(),
    };
    // Front side faces -z (towards the ray origin at z = -1).
    let g = SceneGeometry::from_prims(vec![tri(DVec3::new(-1.0, -1.0, 0.0), DVec3::new(0.0, 1.0, 0.0), DVec3::new(1.0, -1.0, 0.0))]);
    let d = DVec3::new(0.1, 0.2, 1.0).normalize();
    let o = DVec3::new(0.0, 0.0, -1.0);
    let h = g.trace(o, d, 0.0, f64::INFINITY).expect("front hit");
    assert!((h.t - 1.0 / d.z).abs() < 1e-12 && h.point.z.abs() < 1e-12);
    assert!((h.normal - DVec3::new(0.0, 0.0, -1.0)).length() < 1e-12);
    assert!(g.trace(DVec3::new(0.0, 0.0, 1.0), -d, 0.0, f64::INFINITY).is_none(), "back face culled");
    assert!(g.trace(o, DVec3::new(2.0, 0.0, 1.0).normalize(), 0.0, f64::INFINITY).is_none(), "outside the edges");
}

/// In a bend the chords along the bend angle add to the circumferential
/// sagitta: facets lie in front of the true wall at the outer side of the
/// bend and behind it at the inner (saddle) side. Every pixel's gap along
/// the normal lies within `-bulge_m .. sagitta_m`, and both bounds are
/// approached (so neither is loose by more than a factor of 2).
#[test]
fn bend_mesh_agrees_with_analytic_within_sagitta_and_bulge() {
    let scene = Scene::load(&scene_path("bend90")).unwrap();
    let net = Network::build(&scene).unwrap();
    let segments = 128;
    let mesh = tessellate(&net, segments).unwrap();
    // bend90: bend radius R = 0.6 m, pipe radius r = 0.2 m, 90 degrees in
    // ceil((pi / 2) / (2 pi / 128)) = 32 steps of 2.8125 degrees.
    let chord = 1.0 - (std::f64::consts::FRAC_PI_2 / 32.0 / 2.0).cos();
    let circ = 0.2 * (1.0 - (std::f64::consts::PI / segments as f64).cos());
    assert!((mesh.sagitta_m - (circ + 0.8 * chord)).abs() < 1e-12, "sagitta {}", mesh.sagitta_m);
    assert!((mesh.bulge_m - 0.4 * chord).abs() < 1e-12, "bulge {}", mesh.bulge_m);
    let profile = CameraProfile::load("ideal", &[]).unwrap();
    let an = Renderer::new(&scene, profile.clone()).unwrap();
    let me = Renderer::with_geometry(&scene, profile, SceneGeometry::from_mesh(&mesh)).unwrap();
    // The last frame: the bend's start 0.3 m ahead, the bend fills the view.
    let k = an.len() - 1;
    let (fa, fm) = (an.render(k, 1).unwrap().frame, me.render(k, 1).unwrap().frame);
    let (ta, tm) = (fa.channel(ch::GT_RANGE).unwrap(), fm.channel(ch::GT_RANGE).unwrap());
    let (la, lm) = (fa.channel(ch::GT_LABEL).unwrap(), fm.channel(ch::GT_LABEL).unwrap());
    let (nx, ny, nz) = (fa.channel(ch::GT_NORMAL_X).unwrap(), fa.channel(ch::GT_NORMAL_Y).unwrap(), fa.channel(ch::GT_NORMAL_Z).unwrap());
    let cam = &an.camera;
    let (mut lo, mut hi): (f64, f64) = (0.0, 0.0);
    let mut same = 0;
    for row in 0..cam.height {
        for col in 0..cam.width {
            let i = row * cam.width + col;
            if la[i] != lm[i] || ta[i] <= 0.0 {
                continue;
            }
            same += 1;
            let d = cam.pixel_ray(col, row);
            let cos = DVec3::new(nx[i] as f64, ny[i] as f64, nz[i] as f64).dot(-d);
            let gap = (ta[i] as f64 - tm[i] as f64) * cos;
            // 1e-6 m: f32 storage of ranges of a few metres.
            assert!(
                gap <= mesh.sagitta_m + 1e-6 && gap >= -mesh.bulge_m - 1e-6,
                "({col},{row}): gap {gap}, bounds -{} .. {}",
                mesh.bulge_m,
                mesh.sagitta_m
            );
            lo = lo.min(gap);
            hi = hi.max(gap);
        }
    }
    assert!(same as f64 > 0.99 * cam.len() as f64, "{same} pixels with the same label");
    eprintln!("gap {lo:.3e} .. {hi:.3e} m, bounds -{:.3e} .. {:.3e}", mesh.bulge_m, mesh.sagitta_m);
    assert!(hi > 0.5 * mesh.sagitta_m, "largest gap {hi} far below the sagitta {}", mesh.sagitta_m);
    assert!(lo < -0.5 * mesh.bulge_m, "no facet behind the wall at the inner side of the bend: {lo}");
}
