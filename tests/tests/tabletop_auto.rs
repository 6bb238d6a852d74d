//! The automatic primitive recognition (the grasping paper, section III)
//! on the simulator's own rendering of `scenes/tabletop.toml`: points built
//! as `tofpipe fit` builds them (pixel rays times range, the jump-edge
//! filter with the navigation's default half-angle), then
//! `find_primitives`; each object of the scene matched to a found
//! primitive of its kind, against the frame's truth.

mod common;
use common::*;
use glam::DVec3;
use std::time::Instant;
use tofpipe_core::dataset::ObjectTruth;
use tofpipe_core::filters::JumpEdgeFilter;
use tofpipe_core::frame::channels as ch;
use tofpipe_core::primitives::auto::{AutoSettings, Found, Shape, find_primitives};

/// One rendered frame of tabletop as `tofpipe fit` sees it.
struct Frame {
    points: Vec<DVec3>,
    width: usize,
    height: usize,
    objects: Vec<ObjectTruth>,
    /// `gt.object` per pixel (-1: none).
    object: Vec<f32>,
}

fn frame(camera: &str, seed: u64) -> Frame {
    let r = renderer("tabletop", camera, &[]);
    let out = r.render(0, seed).expect("renders");
    let range = out.frame.channel(ch::RANGE).expect("range").to_vec();
    let object = out.frame.channel(ch::GT_OBJECT).expect("gt.object").to_vec();
    let rays = r.camera.pixel_rays();
    let (w, h) = (r.camera.width, r.camera.height);
    let phi = tofpipe_core::NavConfig::default().filters.jump_edge_angle_deg.to_radians();
    let filter = JumpEdgeFilter::new(&rays, w, h, phi);
    let mut edges = Vec::new();
    filter.apply(&range, &mut edges);
    let points = rays
        .iter()
        .zip(&range)
        .zip(&edges)
        .map(|((u, &rg), &e)| if rg > 0.0 && rg.is_finite() && !e { *u * rg as f64 } else { DVec3::NAN })
        .collect();
    Frame { points, width: w, height: h, objects: out.truth.objects, object }
}

/// Errors of a found primitive against an object.
#[derive(Debug, Clone, Copy)]
struct Errors {
    centre_m: f64,
    radius_m: f64,
    axis_deg: f64,
}

fn axis_of(f: &Found) -> Option<DVec3> {
    match f.shape {
        Shape::Cylinder(c) => Some(c.axis),
        Shape::Cone(c) => Some(c.axis),
        Shape::Plane(p) => Some(p.normal),
        Shape::Box(b) => b.axes.iter().copied().max_by(|a, c| a.dot(DVec3::NEG_Y).abs().total_cmp(&c.dot(DVec3::NEG_Y).abs())),
        Shape::Sphere(_) => None,
    }
}

fn errors(f: &Found, t: &ObjectTruth) -> Errors {
    let tc = DVec3::from_array(t.centre_m);
    let tz = DVec3::from_array(t.axes[2]);
    let angle = |a: DVec3, b: DVec3| a.dot(b).abs().min(1.0).acos().to_degrees();
    let axis_deg = match (t.kind.as_str(), axis_of(f)) {
        ("plane", Some(n)) => angle(n, DVec3::from_array(t.axes[2])),
        (_, Some(a)) => angle(a, tz),
        _ => 0.0,
    };
    let radius_m = match (f.shape, t.radius_m) {
        (Shape::Sphere(s), Some(r)) => s.radius - r,
        (Shape::Cylinder(c), Some(r)) => c.radius - r,
        // The cone: its radius at the base plane of the truth.
        (Shape::Cone(c), Some(r)) => {
            let base = tc - 0.5 * t.height_m.unwrap_or(0.0) * tz;
            c.radius_at((base - c.apex).dot(c.axis)).abs() - r
        }
        _ => 0.0,
    };
    let centre_m = match f.shape {
        Shape::Plane(p) => p.signed_distance(tc).abs(),
        s => (s.centre() - tc).length(),
    };
    Errors { centre_m, radius_m, axis_deg }
}

/// The found primitive of `t`'s kind holding most of `t`'s pixels.
fn matched<'a>(fr: &Frame, found: &'a [Found], t: &ObjectTruth) -> Option<&'a Found> {
    found
        .iter()
        .filter(|f| f.kind() == t.kind)
        .map(|f| (f, f.pixels.iter().filter(|&&i| fr.object[i] == t.index as f32).count()))
        .filter(|(_, n)| *n > 0)
        .max_by_key(|(_, n)| *n)
        .map(|(f, _)| f)
}

fn report(camera: &str, fr: &Frame, found: &[Found]) {
    for (k, f) in found.iter().enumerate() {
        let mut counts = std::collections::BTreeMap::new();
        for &i in &f.pixels {
            *counts.entry(fr.object[i] as i64).or_insert(0usize) += 1;
        }
        let extra = match f.shape {
            Shape::Sphere(s) => format!("r {:.1} mm", s.radius * 1e3),
            Shape::Cylinder(c) => format!("r {:.1} mm ext {:.1}..{:.1}", c.radius * 1e3, c.extent[0] * 1e3, c.extent[1] * 1e3),
            Shape::Cone(c) => format!("half {:.1} deg", c.half_angle.to_degrees()),
            Shape::Box(b) => format!("size {:.0?} mm", b.size.map(|x| x * 1e3)),
            Shape::Plane(_) => String::new(),
        };
        println!("{camera}: #{k} {} {} px rms {:.2} mm {extra} objects {counts:?}", f.kind(), f.pixels.len(), f.rms_m * 1e3);
    }
    for t in &fr.objects {
        match matched(fr, found, t) {
            Some(f) => {
                let e = errors(f, t);
                println!(
                    "{camera}: {:15} {:8} found: centre {:5.1} mm radius {:+5.1} mm axis {:4.1} deg",
                    t.id,
                    t.kind,
                    e.centre_m * 1e3,
                    e.radius_m * 1e3,
                    e.axis_deg
                );
            }
            None => println!("{camera}: {:15} {:8} NOT found ({} px visible)", t.id, t.kind, t.visible_px),
        }
    }
}

/// Renders `camera`'s frame 0 (noise seed 1) and runs the automatic mode
/// at the noise level `sigma_m`; prints the result; the time in ms.
fn run(camera: &str, sigma_m: f64) -> (Frame, Vec<Found>, f64) {
    let fr = frame(camera, 1);
    let s = AutoSettings { sigma_m, ..AutoSettings::default() };
    let t0 = Instant::now();
    let found = find_primitives(&fr.points, fr.width, fr.height, &s).expect("runs");
    let ms = t0.elapsed().as_secs_f64() * 1e3;
    println!("{camera}: sigma {sigma_m} m: {} primitives in {ms:.0} ms", found.len());
    report(camera, &fr, &found);
    (fr, found, ms)
}

/// The scene's objects on the table (the floor is out of view, the back
/// wall is not an object of the paper's table top).
const ON_TABLE: [&str; 8] = ["sphere_large", "sphere_small", "cylinder_large", "cylinder_thin", "cylinder_short", "cone", "cube", "brick"];

/// Ideal camera, `tofpipe fit`'s default noise level (4 mm): every
/// object of the table top is found with its kind, the table as a plane.
/// Measured: sphere radii +1.2 / +2.0 mm (the band of 12 mm takes a few
/// table pixels at the contact), cylinders within 0.7 mm, their axes
/// within 0.1 degree, centres within 5 mm (boxes: their hidden far faces
/// are estimated from the visible ones); the cone below.
#[test]
fn ideal_finds_all_eight_objects_with_their_kinds() {
    let (fr, found, ms) = run("ideal", 0.004);
    // The runtime per 176 x 144 frame (release): asserted below 2 s, four
    // times the 0.5 s aimed at, for a loaded 2-core test machine.
    assert!(ms < 2000.0, "{ms} ms");
    let table = fr.objects.iter().find(|t| t.id == "table").expect("table");
    let f = matched(&fr, &found, table).expect("the table is found as a plane");
    let e = errors(f, table);
    // The ideal frame is exact (f32 ranges: 0.1 um): 0.2 degrees and 1 mm
    // leave room for the least-squares fit over the table's 18000 pixels.
    assert!(e.axis_deg < 0.2 && e.centre_m < 1e-3, "table {e:?}");
    for id in ON_TABLE {
        let t = fr.objects.iter().find(|t| t.id == id).expect(id);
        let f = matched(&fr, &found, t).unwrap_or_else(|| panic!("{id}: no {} found", t.kind));
        let e = errors(f, t);
        // Tolerances: the measured errors (above) with about 50 % margin;
        // the centre 8 mm (a box's hidden faces, a cylinder's extent from
        // its cap and the table).
        let (r_tol, c_tol, a_tol): (f64, f64, f64) = match t.kind.as_str() {
            "sphere" => (3e-3, 5e-3, 0.0),
            "cylinder" => (1.5e-3, 8e-3, 1.0),
            // The cone: measured 3.2 mm (base radius), 10.8 mm (middle
            // of its extent against the truth's mid-height: the fitted
            // half-angle is 31.5 degrees for 26.6, its ends from the band)
            // and 5.9 degrees; asserted 5 mm, 15 mm, 8 degrees.
            "cone" => (5e-3, 15e-3, 8.0),
            _ => (0.0, 8e-3, 1.0),
        };
        assert!(e.radius_m.abs() <= r_tol.max(1e-12), "{id} radius {e:?}");
        assert!(e.centre_m <= c_tol, "{id} centre {e:?}");
        assert!(t.kind == "sphere" || e.axis_deg <= a_tol, "{id} axis {e:?}");
    }
}

/// The sr3000 camera (noise, multipath, PSF; its ranges differ from the
/// truth by 9-15 mm standard deviation per object in this frame, the
/// table by 52 mm with multipath at its far end) at a noise level of
/// 8 mm: reported, with a floor that guards what it finds now.
#[test]
fn sr3000_report() {
    let (fr, found, _) = run("sr3000", 0.008);
    let right = ON_TABLE
        .iter()
        .filter(|id| {
            let t = fr.objects.iter().find(|t| t.id == **id).expect("object");
            matched(&fr, &found, t).is_some_and(|f| errors(f, t).centre_m < 0.02)
        })
        .count();
    println!("sr3000: {right} of 8 objects of the right kind within 2 cm");
    let table = fr.objects.iter().find(|t| t.id == "table").expect("table");
    let f = matched(&fr, &found, table).expect("the table is found as a plane");
    // The table's largest plane: within 5 degrees (multipath bends the
    // table's far end; its largest plane holds the near part).
    assert!(errors(f, table).axis_deg < 5.0, "table {:?}", errors(f, table));
    // Floor: the boxes (planar faces survive the noise) as found now.
    assert!(right >= FLOOR_SR3000, "{right} objects right");
}

/// Measured: 1 (the cube); the floor guards it.
const FLOOR_SR3000: usize = 1;
