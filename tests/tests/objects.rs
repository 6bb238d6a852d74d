//! Free-standing objects (scene version 2): their rendering against
//! analytic formulas and against their own tessellation, their truth, the
//! checkerboard albedo, and the checks of bad input.

mod common;
use common::*;
use glam::{DQuat, DVec3};
use tofpipe_core::frame::{Label, channels as ch};
use tofpipe_sim::geometry::{Owner, SceneGeometry};
use tofpipe_sim::mesh::tessellate;
use tofpipe_sim::network::Network;
use tofpipe_sim::profile::CameraProfile;
use tofpipe_sim::render::Renderer;
use tofpipe_sim::scene::Scene;

/// A scene of `objects` (TOML `[[objects]]` tables) seen from the origin
/// looking along +x.
fn scene_of(objects: &str) -> String {
    format!(
        "format = \"tofpipe-scene\"\nversion = 2\nname = \"t\"\n{objects}\n[trajectory]\nfps = 1.0\n[[trajectory.poses]]\nposition = [0.0, 0.0, 0.0]\nlook_at = [1.0, 0.0, 0.0]\n"
    )
}

/// The first root of the ray `o + t d` with a sphere, analytically.
fn ray_sphere(o: DVec3, d: DVec3, c: DVec3, r: f64) -> Option<f64> {
    let w = o - c;
    let (b, cc) = (d.dot(w), w.length_squared() - r * r);
    let disc = b * b - cc;
    (disc >= 0.0).then(|| -b - disc.sqrt()).filter(|t| *t > 0.0)
}

/// Every pixel of a sphere seen by the ideal camera has the analytic range
/// (within 2e-7 m: f32 storage of ~0.9 m, 1 ulp = 6e-8 m), `gt.label`
/// object and `gt.object` 0; the truth counts those pixels and puts the
/// centre on the optical axis at 1 m.
#[test]
fn a_sphere_renders_at_its_analytic_range() {
    let text = scene_of("[[objects]]\nid = \"ball\"\nkind = \"sphere\"\nposition = [1.0, 0.0, 0.0]\nradius_m = 0.1\n");
    let r = renderer_from_text(&text, "ideal");
    let out = r.render(0, 1).unwrap();
    let (range, label, object) =
        (out.frame.channel(ch::GT_RANGE).unwrap(), out.frame.channel(ch::GT_LABEL).unwrap(), out.frame.channel(ch::GT_OBJECT).unwrap());
    let rot = glam::DMat3::from_quat(out.pose.rotation);
    let (mut hits, mut worst) = (0, 0.0f64);
    for (p, ray) in r.camera.pixel_rays().iter().enumerate() {
        let d = rot * *ray;
        match ray_sphere(out.pose.position, d, DVec3::X, 0.1) {
            Some(t) => {
                assert_eq!(label[p], Label::Object.code(), "pixel {p}");
                assert_eq!(object[p], 0.0);
                worst = worst.max((range[p] as f64 - t).abs());
                hits += 1;
            }
            None => {
                assert_eq!(label[p], Label::Nothing.code(), "pixel {p}");
                assert_eq!(object[p], -1.0);
            }
        }
    }
    assert!(worst < 2e-7, "worst range error {worst} m");
    let t = &out.truth.objects[0];
    assert_eq!(t.visible_px, hits);
    assert!(hits > 500, "{hits}");
    assert!((DVec3::from_array(t.centre_m) - DVec3::Z).length() < 1e-12, "{:?}", t.centre_m);
    assert_eq!((t.kind.as_str(), t.radius_m), ("sphere", Some(0.1)));
}

/// Each kind against its own fine tessellation (a second method): where
/// both see the same object at a pixel, the analytic hit lies within the
/// facets' tolerance of the mesh hit (`sagitta + bulge` over the cosine of
/// incidence, plus 1e-6 m for f32 storage). Pixels of silhouettes and
/// grazing incidence (cos < 0.2) are left out; at least 90 % of the
/// object pixels are compared.
#[test]
fn every_kind_agrees_with_its_tessellation() {
    let r = renderer("tabletop", "ideal", &[]);
    let scene = Scene::load(&scene_path("tabletop")).unwrap();
    let net = Network::build(&scene).unwrap();
    let mesh = tessellate(&net, 512).unwrap();
    for o in 0..net.objects.len() {
        assert!(mesh.owner.contains(&Owner::Object(o)), "object {o} is in the mesh");
    }
    let tol = mesh.sagitta_m + mesh.bulge_m;
    assert!(tol > 0.0 && tol < 1e-3, "{tol}");
    let me = Renderer::with_geometry(&scene, CameraProfile::load("ideal", &[]).unwrap(), SceneGeometry::from_mesh(&mesh)).unwrap();
    let (a, m) = (r.render(0, 1).unwrap(), me.render(0, 1).unwrap());
    let (ra, rm) = (a.frame.channel(ch::GT_RANGE).unwrap(), m.frame.channel(ch::GT_RANGE).unwrap());
    let (oa, om) = (a.frame.channel(ch::GT_OBJECT).unwrap(), m.frame.channel(ch::GT_OBJECT).unwrap());
    let nx = a.frame.channel(ch::GT_NORMAL_X).unwrap();
    let ny = a.frame.channel(ch::GT_NORMAL_Y).unwrap();
    let nz = a.frame.channel(ch::GT_NORMAL_Z).unwrap();
    let rays = r.camera.pixel_rays();
    let (mut compared, mut objects_px) = (vec![0usize; net.objects.len()], 0);
    for p in 0..rays.len() {
        if oa[p] < 0.0 {
            continue;
        }
        objects_px += 1;
        if oa[p] != om[p] {
            continue;
        }
        let cos = -(DVec3::new(nx[p] as f64, ny[p] as f64, nz[p] as f64).dot(rays[p]));
        if cos < 0.2 {
            continue;
        }
        let diff = (ra[p] as f64 - rm[p] as f64).abs();
        assert!(diff <= tol / cos + 1e-6, "pixel {p} object {}: analytic {} mesh {} (tolerance {})", oa[p], ra[p], rm[p], tol / cos);
        compared[oa[p] as usize] += 1;
    }
    let total: usize = compared.iter().sum();
    assert!(total as f64 > 0.9 * objects_px as f64, "{total} of {objects_px}");
    for (o, c) in compared.iter().enumerate() {
        let visible = a.truth.objects[o].visible_px;
        assert!(visible == 0 || *c > visible / 2, "object {o}: {c} of {visible} compared");
    }
}

/// A frontal checkerboard seen by the ideal camera: amplitude x range^2 /
/// cos(incidence) (what the radiometry leaves of the albedo) takes two
/// values in the ratio of the two albedos (9, within 1e-4: f32 storage),
/// and which one each pixel has follows the square its hit point lies in.
#[test]
fn checkerboard_albedo_follows_the_squares() {
    let text = scene_of(
        "[[objects]]\nid = \"board\"\nkind = \"plane\"\nposition = [0.8, 0.0, 0.0]\nsize_m = [0.7, 0.5]\naxis = [-1.0, 0.0, 0.0]\ncheckerboard = { square_m = 0.1, albedo = [0.1, 0.9] }\n",
    );
    let r = renderer_from_text(&text, "ideal");
    let out = r.render(0, 1).unwrap();
    let (amp, range, object) =
        (out.frame.channel(ch::AMPLITUDE).unwrap(), out.frame.channel(ch::GT_RANGE).unwrap(), out.frame.channel(ch::GT_OBJECT).unwrap());
    let rot = glam::DMat3::from_quat(out.pose.rotation);
    let mut vals = Vec::new();
    for (p, ray) in r.camera.pixel_rays().iter().enumerate() {
        if object[p] != 0.0 {
            continue;
        }
        let d = rot * *ray;
        let t = range[p] as f64;
        let hit = out.pose.position + d * t;
        // Board frame: local x = -y (camera right), local y = z, corner at (-0.35, -0.25).
        let (u, v) = (-hit.y + 0.35, hit.z + 0.25);
        let (fu, fv) = ((u / 0.1).fract(), (v / 0.1).fract());
        if fu.min(1.0 - fu) < 0.05 || fv.min(1.0 - fv) < 0.05 {
            continue; // a pixel that may straddle two squares
        }
        let dark = ((u / 0.1).floor() + (v / 0.1).floor()).rem_euclid(2.0) == 0.0;
        let cos = d.x;
        vals.push((dark, amp[p] as f64 * t * t / cos));
    }
    let dark = vals.iter().filter(|v| v.0).map(|v| v.1).fold(f64::NAN, f64::min);
    assert!(vals.len() > 1000, "{}", vals.len());
    for (is_dark, v) in vals {
        let ratio = v / dark;
        let want = if is_dark { 1.0 } else { 9.0 };
        assert!((ratio - want).abs() < 1e-4 * want, "{ratio} for a {} square", if is_dark { "dark" } else { "light" });
    }
}

/// The truth puts every object where the pose says: centres in the
/// camera frame are the world centres moved by the inverse pose, axes are
/// orthonormal; the objects of `tabletop.toml` are all in view.
#[test]
fn object_truth_is_the_pose_inverted() {
    let r = renderer("tabletop", "ideal", &[]);
    let out = r.render(0, 1).unwrap();
    let inv: DQuat = out.pose.rotation.inverse();
    for (t, o) in out.truth.objects.iter().zip(&r.net.objects) {
        let want = inv * (o.centre - out.pose.position);
        assert!((DVec3::from_array(t.centre_m) - want).length() < 1e-12, "{}", t.id);
        let [x, y, z] = t.axes.map(DVec3::from_array);
        assert!((x.cross(y) - z).length() < 1e-12, "{}: right-handed", t.id);
        if t.id != "floor" {
            assert!(t.visible_px > 100, "{} sees {} px", t.id, t.visible_px);
        }
    }
    assert_eq!(out.truth.objects.len(), 11);
}

/// Bad objects give an error naming the file, the line and the field, and
/// what would be valid; never a panic.
#[test]
fn bad_objects_name_file_line_and_field() {
    let ball = "[[objects]]\nid = \"ball\"\nkind = \"sphere\"\nposition = [1.0, 0.0, 0.0]\nradius_m = 0.1\n";
    for (text, line, needle) in [
        (scene_of(&ball.replace("radius_m = 0.1", "radius_m = 0.0")), 8, "radius_m = 0: must be positive"),
        (scene_of(&ball.replace("radius_m = 0.1", "radius_m = -0.1")), 8, "objects[0].radius_m: -0.1 is out of range"),
        (scene_of(&ball.replace("[1.0, 0.0, 0.0]", "[0.05, 0.0, 0.0]")), 13, "the camera at [0.0, 0.0, 0.0] is inside object \"ball\""),
        (scene_of(&ball.replace("radius_m = 0.1", "size_m = [0.1, 0.1]")), 8, "size_m is not a key of a sphere; a sphere takes radius_m"),
        (
            scene_of(&ball.replace("radius_m = 0.1", "radius_m = 0.1\ncheckerboard = { square_m = 0.1, albedo = [0.1, 0.9] }")),
            9,
            "only plane objects take one",
        ),
        (scene_of(&ball.replace("kind = \"sphere\"", "kind = \"torus\"")), 6, "unknown variant `torus`"),
        (
            scene_of(&ball.replace("kind = \"sphere\"", "kind = \"box\"").replace("radius_m = 0.1", "size_m = [0.1, 0.0, 0.1]")),
            8,
            "0 is not a positive size",
        ),
        (scene_of(&ball.replace("radius_m = 0.1", "radius_m = 0.1\naxis = [0.0, 0.0, 1.0]\nyaw_deg = 10.0")), 10, "not both"),
        (scene_of(ball).replace("version = 2", "version = 1"), 4, "[[objects]] need scene version 2"),
    ] {
        let e = Scene::parse(&text, std::path::Path::new("s.toml"))
            .and_then(|s| Renderer::new(&s, CameraProfile::load("ideal", &[]).unwrap()).map(|_| ()));
        let e = e.expect_err(needle).to_string();
        assert!(e.starts_with(&format!("s.toml:{line}: ")), "line {line}: {e}");
        assert!(e.contains(needle), "{needle}: {e}");
    }
}
