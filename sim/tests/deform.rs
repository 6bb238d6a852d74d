//! Rect ducts, deformed round pipes and albedo patterns, ray-cast through
//! the scene geometry (`SceneGeometry::from_network` + `trace`) and held
//! against the analytic sections written out here.

use glam::DVec3;
use rand::{Rng, SeedableRng};
use std::f64::consts::{FRAC_PI_2, PI, TAU};
use std::path::Path;
use tofpipe_core::frame::Label;
use tofpipe_sim::deform::TESSELLATION_TOLERANCE_M;
use tofpipe_sim::geometry::SceneGeometry;
use tofpipe_sim::network::Network;
use tofpipe_sim::scene::Scene;

const HEAD: &str = "format = \"tofpipe-scene\"\nversion = 1\n";

/// A scene of one straight pipe along world +x from 0 to `len` with the
/// pipe table's extra lines `pipe`, ends `end0`/`end1`.
fn one_pipe(len: f64, pipe: &str, end1: &str) -> String {
    format!(
        "{HEAD}[[nodes]]\nid = \"a\"\nposition = [0.0, 0.0, 0.0]\n[[nodes]]\nid = \"b\"\nposition = [{len}, 0.0, 0.0]\nend = \"{end1}\"\n[[pipes]]\nid = \"p\"\nfrom = \"a\"\nto = \"b\"\n{pipe}\n[trajectory]\nroute = [\"a\", \"b\"]\nend_m = 0.0\n"
    )
}

fn build(text: &str) -> (Network, SceneGeometry) {
    let scene = Scene::parse(text, Path::new("s.toml")).unwrap();
    let net = Network::build(&scene).unwrap();
    let geom = SceneGeometry::from_network(&net);
    (net, geom)
}

fn error(text: &str) -> String {
    let scene = match Scene::parse(text, Path::new("s.toml")) {
        Ok(s) => s,
        Err(e) => return e.to_string(),
    };
    Network::build(&scene).map(|_| ()).unwrap_err().to_string()
}

/// For a pipe along +x with up = +z: left = +y. Direction at azimuth theta.
fn dir_at(theta: f64) -> DVec3 {
    DVec3::new(0.0, theta.cos(), theta.sin())
}

/// Where the ray from the rectangle's centre at offset (x0, y0) (left, up)
/// in direction (dx, dy) leaves the rectangle |x| <= w/2, |y| <= h/2.
fn rect_exit(x0: f64, y0: f64, dx: f64, dy: f64, w: f64, h: f64) -> f64 {
    let t = |p: f64, d: f64, half: f64| {
        if d > 0.0 {
            (half - p) / d
        } else if d < 0.0 {
            (-half - p) / d
        } else {
            f64::INFINITY
        }
    };
    t(x0, dx, w / 2.0).min(t(y0, dy, h / 2.0))
}

#[test]
fn rect_duct_hits_lie_on_the_rectangle() {
    let (w, h) = (0.5, 0.6);
    let (net, geom) = build(&one_pipe(3.0, "shape = \"rect\"\nwidth_m = 0.5\nheight_m = 0.6", "open"));
    let same = net.same_pipe(0);
    let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
    let mut worst: f64 = 0.0;
    for s in [0.2, 1.0, 1.7, 2.9] {
        for seed in 0..4 {
            // The centre, then seeded origins off the axis.
            let (x0, y0) = if seed == 0 { (0.0, 0.0) } else { (rng.random_range(-0.2..0.2), rng.random_range(-0.25..0.25)) };
            for k in 0..360 {
                let th = TAU * (k as f64 + 0.37) / 360.0;
                let (dx, dy) = (th.cos(), th.sin());
                let o = DVec3::new(s, x0, y0);
                let hit = geom.trace(o, dir_at(th), 1e-9, 100.0).expect("a wall in every direction");
                let want = rect_exit(x0, y0, dx, dy, w, h);
                worst = worst.max((hit.t - want).abs());
                assert_eq!(geom.label(hit.prim, &same), Label::PipeWall);
            }
        }
    }
    // 1e-9 m: flat triangles are the exact walls; only f64 round-off remains.
    assert!(worst < 1e-9, "largest deviation {worst:e} m");
}

#[test]
fn rect_duct_closed_end_is_a_rectangle_with_end_wall_label() {
    let (net, geom) = build(&one_pipe(3.0, "shape = \"rect\"\nwidth_m = 0.5\nheight_m = 0.6", "closed"));
    let same = net.same_pipe(0);
    let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
    for _ in 0..200 {
        // Rays from the axis at 1 m towards points of the end rectangle.
        let target = DVec3::new(3.0, rng.random_range(-0.249..0.249), rng.random_range(-0.299..0.299));
        let o = DVec3::new(1.0, 0.0, 0.0);
        let d = (target - o).normalize();
        let hit = geom.trace(o, d, 1e-9, 100.0).unwrap();
        // 1e-9 m: a flat quad, f64 round-off.
        assert!((hit.point - target).length() < 1e-9, "{:?} vs {target:?}", hit.point);
        assert_eq!(geom.label(hit.prim, &same), Label::EndWall);
    }
}

/// A rect duct with a 90-degree bend and closed ends is watertight: seeded
/// random rays from inside always hit a wall, and in the bend the hits lie
/// on the swept rectangle within the sweep's chord tolerance.
#[test]
fn rect_bend_is_watertight_and_on_the_swept_rectangle() {
    let text = format!(
        "{HEAD}[defaults]\nbend_radius_m = 0.8\n[[nodes]]\nid = \"a\"\nposition = [0.0, 0.0, 0.0]\nend = \"closed\"\n[[nodes]]\nid = \"b\"\nposition = [2.0, 0.0, 0.0]\n[[nodes]]\nid = \"c\"\nposition = [2.0, 2.0, 0.0]\nend = \"closed\"\n[[pipes]]\nid = \"p\"\nfrom = \"a\"\nto = \"b\"\nshape = \"rect\"\nwidth_m = 0.5\nheight_m = 0.6\n[[pipes]]\nid = \"q\"\nfrom = \"b\"\nto = \"c\"\nshape = \"rect\"\nwidth_m = 0.5\nheight_m = 0.6\n[trajectory]\nroute = [\"a\", \"c\"]\nend_m = 0.0\n"
    );
    let (_, geom) = build(&text);
    let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
    for _ in 0..5000 {
        let o = DVec3::new(rng.random_range(0.1..1.1), rng.random_range(-0.24..0.24), rng.random_range(-0.29..0.29));
        let d = DVec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)).normalize();
        assert!(geom.trace(o, d, 1e-9, 100.0).is_some(), "ray from {o:?} along {d:?} escapes");
    }
    // The bend: centre (1.2, 0.8), arc radius 0.8 from (1.2, 0) to (2, 0.8).
    let centre = DVec3::new(1.2, 0.8, 0.0);
    let mut worst: f64 = 0.0;
    for i in 1..40 {
        let phi = FRAC_PI_2 * i as f64 / 40.0;
        let er = DVec3::new(phi.sin(), -phi.cos(), 0.0);
        let axis = centre + er * 0.8;
        for k in 0..72 {
            let th = TAU * (k as f64 + 0.5) / 72.0;
            // In the cross-section: x along -er (towards the centre), y up.
            let (dx, dy) = (th.cos(), th.sin());
            let d = -er * dx + DVec3::Z * dy;
            let hit = geom.trace(axis, d, 1e-9, 100.0).unwrap();
            let want = rect_exit(0.0, 0.0, dx, dy, 0.5, 0.6);
            let (xh, yh) = (dx * want, dy * want);
            if (xh.abs() - 0.25).abs() < 1e-12 && yh.abs() < 0.299 {
                // The curved inner and outer walls: chords of the arc. The
                // distance along the ray times |dx| is the normal offset.
                worst = worst.max((hit.t - want).abs() * dx.abs());
            } else if (yh.abs() - 0.3).abs() < 1e-12 && xh.abs() < 0.249 {
                // The flat top and bottom: exact up to round-off.
                assert!((hit.t - want).abs() < 1e-9, "{} vs {want}", hit.t);
            }
        }
    }
    eprintln!("rect bend: largest normal deviation {worst:e} m");
    // The sweep's chord tolerance, 0.1 mm, bounds the normal error.
    assert!(worst <= tofpipe_sim::deform::RECT_BEND_CHORD_TOLERANCE_M, "{worst:e}");
}

const DENT: &str = "[[pipes.dents]]\nat_m = 1.5\nazimuth_deg = 90.0\ndepth_m = 0.01\nwidth_deg = 40.0\nlength_m = 0.3";

#[test]
fn dent_is_as_deep_as_stated_and_absent_outside_its_extent() {
    let (net, geom) = build(&one_pipe(3.0, DENT, "open"));
    let r = 0.2;
    let o = DVec3::new(1.5, 0.0, 0.0);
    let deepest = geom.trace(o, dir_at(FRAC_PI_2), 1e-9, 10.0).unwrap().t;
    // The tessellation bound.
    assert!((deepest - (r - 0.01)).abs() <= TESSELLATION_TOLERANCE_M, "deepest {deepest}");
    // Across the dent the hits follow the analytic surface within the bound
    // (measured along radial rays; the wall's slope against them is at most
    // rho_theta / rho = 0.01 pi / (2 * 20 deg) / 0.19 = 0.24, so the ray's
    // distance exceeds the normal distance by at most sqrt(1 + 0.24^2) - 1
    // < 3 %).
    let run = &net.runs[0];
    let mut worst: f64 = 0.0;
    for i in 0..=60 {
        let s = 1.3 + 0.4 * i as f64 / 60.0;
        for k in 0..720 {
            let th = TAU * (k as f64 + 0.31) / 720.0;
            let hit = geom.trace(DVec3::new(s, 0.0, 0.0), dir_at(th), 1e-9, 10.0).unwrap();
            worst = worst.max((hit.t - run.wall_distance(th, s)).abs());
        }
    }
    eprintln!("dent: deepest {deepest} m, largest deviation {worst:e} m");
    assert!(worst <= TESSELLATION_TOLERANCE_M * 1.03, "worst {worst:e}");
    // Outside the extent no displacement: the analytic radius is R exactly,
    // and hits at the grid's azimuths (vertices on the exact surface) are R
    // to round-off.
    let around = run.grid.as_ref().unwrap().around;
    for s in [0.5, 1.34, 1.66, 2.5] {
        for th in [0.0, FRAC_PI_2, PI] {
            assert_eq!(run.wall_distance(th, s), r);
        }
        let th = TAU * (around / 4) as f64 / around as f64;
        let t = geom.trace(DVec3::new(s, 0.0, 0.0), dir_at(th), 1e-9, 10.0).unwrap().t;
        // 1e-9: a ray through a mesh vertex, round-off only.
        assert!((t - r).abs() < 1e-9, "s {s}: {t}");
    }
}

#[test]
fn ovality_gives_the_stated_diameters() {
    for axis in [0.0, 30.0] {
        let (_, geom) = build(&one_pipe(3.0, &format!("ovality = 0.03\novality_axis_deg = {axis}"), "closed"));
        let o = DVec3::new(1.0, 0.0, 0.0);
        let t = |deg: f64| geom.trace(o, dir_at(f64::to_radians(deg)), 1e-9, 10.0).unwrap().t;
        let dmax = t(axis) + t(axis + 180.0);
        let dmin = t(axis + 90.0) + t(axis + 270.0);
        // Each radius within the tessellation bound.
        assert!((dmax - 0.4 * 1.015).abs() <= 2.0 * TESSELLATION_TOLERANCE_M, "axis {axis}: D_max {dmax}");
        assert!((dmin - 0.4 * 0.985).abs() <= 2.0 * TESSELLATION_TOLERANCE_M, "axis {axis}: D_min {dmin}");
        // The closed end is the ellipse too: a ray along the axis ends on it at 3 m.
        let end = geom.trace(o, DVec3::X, 1e-9, 10.0).unwrap().t;
        assert!((end - 2.0).abs() < 1e-9, "{end}");
    }
}

/// Seeded random dents, bulges and ovalities: every hit from near the axis
/// lies within the tessellation bound of the analytic surface, and no ray
/// escapes.
#[test]
fn seeded_deformations_stay_within_the_bound() {
    for seed in 0..8 {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let dent = format!(
            "[[pipes.dents]]\nat_m = {}\nazimuth_deg = {}\ndepth_m = {}\nwidth_deg = {}\nlength_m = {}\n",
            rng.random_range(0.8..1.2),
            rng.random_range(0.0..360.0),
            rng.random_range(0.002..0.01),
            rng.random_range(60.0..120.0),
            rng.random_range(0.2..0.6)
        );
        let bulge = format!(
            "[[pipes.bulges]]\nat_m = {}\nazimuth_deg = {}\nheight_m = {}\nwidth_deg = {}\nlength_m = {}\n",
            rng.random_range(0.8..1.2),
            rng.random_range(0.0..360.0),
            rng.random_range(0.002..0.01),
            rng.random_range(60.0..120.0),
            rng.random_range(0.2..0.6)
        );
        let ov = format!("ovality = {}\novality_axis_deg = {}\n", rng.random_range(0.0..0.1), rng.random_range(-90.0..90.0));
        let (net, geom) = build(&one_pipe(2.0, &format!("{ov}{dent}{bulge}"), "closed"));
        let run = &net.runs[0];
        let mut worst: f64 = 0.0;
        for _ in 0..3000 {
            let s = rng.random_range(0.4..1.6);
            let th = rng.random_range(0.0..TAU);
            let hit = geom.trace(DVec3::new(s, 0.0, 0.0), dir_at(th), 1e-9, 10.0).expect("no ray escapes");
            worst = worst.max((hit.t - run.wall_distance(th, s)).abs());
        }
        // Radial vs normal distance: the wall's slope against radial rays
        // stays below 0.45 here (a dent and a bulge of at most 0.01 m each
        // over half-widths of at least 30 deg on at least 0.18 m: 0.33; an
        // ellipse of ovality below 0.1: 0.1), so a ray's distance exceeds
        // the normal distance by under 10 %.
        eprintln!("seed {seed}: largest deviation {worst:e} m");
        assert!(worst <= TESSELLATION_TOLERANCE_M * 1.1, "seed {seed}: {worst:e}");
    }
}

#[test]
fn pattern_albedo_inside_and_outside() {
    let pats = "shape = \"rect\"\nwidth_m = 0.5\nheight_m = 0.6\n\
        [[pipes.patterns]]\nkind = \"crack\"\nalbedo = 0.1\nat_m = 1.0\nazimuth_deg = 270.0\nend_at_m = 2.0\nend_azimuth_deg = 270.0\nwidth_m = 0.01\n\
        [[pipes.patterns]]\nkind = \"dark_branch\"\nalbedo = 0.05\nat_m = 1.5\nazimuth_deg = 0.0\nwidth_m = 0.2\nlength_m = 0.1\n";
    let (_, geom) = build(&one_pipe(3.0, pats, "open"));
    let albedo = |o: DVec3, d: DVec3| {
        let h = geom.trace(o, d, 1e-9, 10.0).unwrap();
        geom.albedo_at(h.prim, h.point)
    };
    let down = DVec3::NEG_Z;
    // The crack runs along the floor's centre line from 1 to 2 m, 1 cm wide.
    assert_eq!(albedo(DVec3::new(1.5, 0.0, 0.0), down), 0.1);
    assert_eq!(albedo(DVec3::new(1.5, 0.0049, 0.0), down), 0.1);
    assert_eq!(albedo(DVec3::new(1.5, 0.0051, 0.0), down), 0.5);
    assert_eq!(albedo(DVec3::new(2.1, 0.0, 0.0), down), 0.5);
    // The dark opening: an ellipse 0.1 m along, 0.2 m around, centred on
    // the left wall (world +y) at 1.5 m.
    let left = DVec3::Y;
    assert_eq!(albedo(DVec3::new(1.5, 0.0, 0.0), left), 0.05);
    assert_eq!(albedo(DVec3::new(1.549, 0.0, 0.0), left), 0.05);
    assert_eq!(albedo(DVec3::new(1.551, 0.0, 0.0), left), 0.5);
    assert_eq!(albedo(DVec3::new(1.5, 0.0, 0.099), left), 0.05);
    assert_eq!(albedo(DVec3::new(1.5, 0.0, 0.101), left), 0.5);
    // Without patterns the lookup is the primitive's albedo.
    let (_, plain) = build(&one_pipe(3.0, "", "open"));
    let h = plain.trace(DVec3::new(1.0, 0.0, 0.0), down, 1e-9, 10.0).unwrap();
    assert_eq!(plain.albedo_at(h.prim, h.point), plain.prims[h.prim].albedo);
}

#[test]
fn corrosion_patch_on_a_round_pipe() {
    let pats = "[[pipes.patterns]]\nkind = \"corrosion\"\nalbedo = 0.3\nat_m = 1.0\nazimuth_deg = 90.0\nradius_m = 0.05\n";
    let (_, geom) = build(&one_pipe(3.0, pats, "open"));
    let albedo = |s: f64, deg: f64| {
        let h = geom.trace(DVec3::new(s, 0.0, 0.0), dir_at(f64::to_radians(deg)), 1e-9, 10.0).unwrap();
        geom.albedo_at(h.prim, h.point)
    };
    // On the crown: 0.05 m along is the edge; around, 0.05 m is 14.3 degrees of a 0.2 m radius.
    assert_eq!(albedo(1.0, 90.0), 0.3);
    assert_eq!(albedo(1.049, 90.0), 0.3);
    assert_eq!(albedo(1.051, 90.0), 0.5);
    assert_eq!(albedo(1.0, 90.0 + 14.0), 0.3);
    assert_eq!(albedo(1.0, 90.0 + 14.6), 0.5);
}

#[test]
fn bad_deformations_and_ducts_are_refused_with_file_line_and_field() {
    let pipe_line = |text: &str, key: &str| text.lines().position(|l| l.starts_with(key)).unwrap() + 1;
    let t = one_pipe(3.0, &DENT.replace("depth_m = 0.01", "depth_m = 0.15"), "open");
    assert_eq!(
        error(&t),
        format!(
            "s.toml:{}: pipes[0].dents[0].depth_m = 0.15: must be positive and less than half the pipe radius (0.1 m)",
            pipe_line(&t, "depth_m")
        )
    );
    let t = one_pipe(3.0, &DENT.replace("width_deg = 40.0", "width_deg = 0.0"), "open");
    assert_eq!(error(&t), format!("s.toml:{}: pipes[0].dents[0].width_deg = 0: must lie in (0, 180] degrees", pipe_line(&t, "width_deg")));
    let t = one_pipe(3.0, &DENT.replace("at_m = 1.5", "at_m = 2.9"), "open");
    assert_eq!(
        error(&t),
        format!(
            "s.toml:{}: pipes[0].dents[0].at_m = 2.9: it spans 2.750..3.050 m, outside the straight part of pipe \"p\", 0.000..3.000 m from its `from` node",
            pipe_line(&t, "at_m")
        )
    );
    let t = one_pipe(3.0, "ovality = 0.5", "open");
    assert_eq!(error(&t), format!("s.toml:{}: pipes[0].ovality = 0.5: must lie in [0, 0.5)", pipe_line(&t, "ovality")));
    // Rect width <= 0: the scene's range check names it first.
    let t = one_pipe(3.0, "shape = \"rect\"\nwidth_m = 0.0\nheight_m = 0.6", "open");
    assert_eq!(error(&t), format!("s.toml:{}: pipes[0].width_m: 0 is out of range; valid: [0.02, 1000] m", pipe_line(&t, "width_m")));
    let t = one_pipe(3.0, "shape = \"rect\"\nheight_m = 0.6", "open");
    assert_eq!(
        error(&t),
        format!("s.toml:{}: pipes[0].width_m: pipe \"p\" has shape = \"rect\" and needs width_m", pipe_line(&t, "shape"))
    );
    // A dent on a rect duct.
    let t = one_pipe(3.0, &format!("shape = \"rect\"\nwidth_m = 0.5\nheight_m = 0.6\n{DENT}"), "open");
    assert_eq!(
        error(&t),
        format!(
            "s.toml:{}: pipes[0].dents: dents, bulges and ovality apply to round pipes; pipe \"p\" has shape = \"rect\"",
            pipe_line(&t, "[[pipes.dents]]")
        )
    );
    // A pattern with a key its kind does not take.
    let t = one_pipe(3.0, "[[pipes.patterns]]\nkind = \"crack\"\nalbedo = 0.1\nat_m = 1.0\nazimuth_deg = 0.0\nradius_m = 0.1", "open");
    assert_eq!(
        error(&t),
        format!(
            "s.toml:{}: pipes[0].patterns[0].radius_m does not apply to kind = \"crack\" (it takes end_at_m, end_azimuth_deg, width_m, seed)",
            pipe_line(&t, "radius_m")
        )
    );
    // A rect duct at a junction.
    let t = format!(
        "{HEAD}[[nodes]]\nid = \"a\"\nposition = [0.0, 0.0, 0.0]\n[[nodes]]\nid = \"b\"\nposition = [2.0, 0.0, 0.0]\n[[nodes]]\nid = \"c\"\nposition = [4.0, 0.0, 0.0]\n[[nodes]]\nid = \"d\"\nposition = [2.0, 2.0, 0.0]\n\
        [[pipes]]\nid = \"p\"\nfrom = \"a\"\nto = \"b\"\nshape = \"rect\"\nwidth_m = 0.4\nheight_m = 0.4\n[[pipes]]\nid = \"q\"\nfrom = \"b\"\nto = \"c\"\n[[pipes]]\nid = \"r\"\nfrom = \"b\"\nto = \"d\"\n[trajectory]\nroute = [\"a\", \"b\"]\nend_m = 0.0\n"
    );
    assert_eq!(
        error(&t),
        format!("s.toml:{}: junction at node \"b\": rect duct \"p\" cannot meet a junction; only round pipes can", pipe_line(&t, "shape"))
    );
}

/// Scenes of the repository with the new keys build, and the camera of
/// each starts inside the free space.
#[test]
fn shipped_scenes_build() {
    for name in ["duct_500x600", "pipe_dent"] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes").join(format!("{name}.toml"));
        let scene = Scene::load(&path).unwrap();
        let net = Network::build(&scene).unwrap();
        let poses = tofpipe_sim::trajectory::poses(&scene, &net).unwrap();
        assert_eq!(poses.len(), if name == "duct_500x600" { 46 } else { 92 }, "{name}");
        let geom = SceneGeometry::from_network(&net);
        // Every pose looks along the axis at a wall or the end: no ray
        // straight ahead escapes in the closed duct and pipe.
        for p in &poses {
            assert!(geom.trace(p.position, p.forward(), 1e-9, 100.0).is_some(), "{name} at {:?}", p.position);
        }
    }
}
