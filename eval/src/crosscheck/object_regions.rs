//! The regions of scenes with free-standing objects (scene version 2): each
//! solid kind, the solids together, each plane object, and the corners
//! where a plane (the table top) meets a solid standing on it.
//!
//! A pixel's region is decided by what its centre ray hits on tofpipe's
//! analytic geometry. Corners: pixels that see a plane object at a point
//! within [`CORNER_MARGIN_M`] of a solid object (its solid grown by the
//! margin, [`Object::contains`]): for a cylinder or box standing on the
//! table a band of that width about its footprint, for a sphere the table
//! within `sqrt(2 r m + m^2)` of its contact point. There the table sees the
//! object's side under large solid angles, and the object the table: the
//! one-bounce inter-reflection is strongest.

use tofpipe_sim::geometry::Owner;
use tofpipe_sim::objects::{Dims, Object};

use super::centre_hits::CentreHit;

/// Width of the corner band about a solid's footprint on a plane (m): the
/// grasping paper's objects are of hand size (radius 3-5 cm in
/// scenes/tabletop.toml), and the table within about one radius of a side
/// sees that side under more than a quarter of its hemisphere (assumed:
/// "a few cm").
pub const CORNER_MARGIN_M: f64 = 0.03;

/// Names of the corner regions begin with this; they are checked with the
/// image mean (the other regions are reported only, unless every region is
/// checked).
pub const CORNER_REGION_PREFIX: &str = "object_corners_";

/// The solid kinds in the order their regions are listed.
const SOLID_KINDS: [&str; 4] = ["box", "cylinder", "cone", "sphere"];

/// Named pixel masks (true: in the region) from the analytic centre-ray
/// hits of the frame; empty for scenes without objects. Region names:
/// `objects` (every solid), `object_<kind>`, `plane_<id>` and
/// `object_corners_<id>` (the corner band on plane `<id>`).
pub(super) fn object_regions(objects: &[Object], hits: &[Option<CentreHit>]) -> Vec<(String, Vec<bool>)> {
    if objects.is_empty() {
        return Vec::new();
    }
    // Per pixel: the object its centre ray hits and the hit point.
    let hits: Vec<Option<(usize, glam::DVec3)>> = hits
        .iter()
        .map(|h| match h {
            Some(CentreHit { owner: Owner::Object(k), point, .. }) => Some((*k, *point)),
            _ => None,
        })
        .collect();
    let is_plane = |o: &Object| matches!(o.dims, Dims::Plane { .. });
    let mask = |f: &dyn Fn(usize, glam::DVec3) -> bool| -> Vec<bool> { hits.iter().map(|h| h.is_some_and(|(k, p)| f(k, p))).collect() };
    let mut out = vec![("objects".to_string(), mask(&|k, _| !is_plane(&objects[k])))];
    for kind in SOLID_KINDS {
        if objects.iter().any(|o| o.kind() == kind) {
            out.push((format!("object_{kind}"), mask(&|k, _| objects[k].kind() == kind)));
        }
    }
    for (j, o) in objects.iter().enumerate().filter(|(_, o)| is_plane(o)) {
        out.push((format!("plane_{}", o.id), mask(&|k, _| k == j)));
        let corner = |k: usize, p: glam::DVec3| k == j && objects.iter().any(|s| !is_plane(s) && s.contains(p, CORNER_MARGIN_M));
        out.push((format!("{CORNER_REGION_PREFIX}{}", o.id), mask(&corner)));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::crosscheck::centre_hits::centre_hits;
    use glam::DMat3;
    use tofpipe_sim::render::Renderer;
    use tofpipe_sim::scene::Scene;

    /// A table with one cylinder (radius 5 cm) seen from above: the corner
    /// band is the annulus r..r + 3 cm about its axis on the table, so its
    /// pixels' hit points lie there; every object pixel is the cylinder's.
    #[test]
    fn corner_band_is_the_annulus_about_the_footprint() {
        let dir = std::env::temp_dir().join(format!("tofpipe_object_regions_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("s.toml");
        std::fs::write(
            &path,
            r#"format = "tofpipe-scene"
version = 2
name = "t"
[[objects]]
id = "table"
kind = "plane"
position = [0.0, 0.0, 0.0]
size_m = [1.0, 1.0]
[[objects]]
id = "can"
kind = "cylinder"
position = [0.0, 0.0, 0.06]
radius_m = 0.05
height_m = 0.12
[trajectory]
fps = 1.0
[[trajectory.poses]]
position = [0.0, 0.0, 0.6]
look_at = [0.01, 0.0, 0.0]
"#,
        )
        .unwrap();
        let scene = Scene::load(&path).unwrap();
        let r = Renderer::new(&scene, tofpipe_sim::profile::CameraProfile::load("ideal", &[]).unwrap()).unwrap();
        let pose = r.pose(0).unwrap();
        let regs = object_regions(&r.net.objects, &centre_hits(&r.geom, &r.camera, &pose));
        let names: Vec<&str> = regs.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["objects", "object_cylinder", "plane_table", "object_corners_table"]);
        let rotm = DMat3::from_quat(pose.rotation);
        let w = r.camera.width;
        let corners = &regs[3].1;
        let n_corner = corners.iter().filter(|&&c| c).count();
        assert!(n_corner > 100, "{n_corner} corner pixels");
        for (i, _) in corners.iter().enumerate().filter(|(_, c)| **c) {
            let d = rotm * r.camera.pixel_ray(i % w, i / w);
            // The table z = 0: the hit point along the centre ray.
            let p = pose.position + d * (-pose.position.z / d.z);
            let rad = p.truncate().length();
            // 1e-9: the trace's round-off.
            assert!((0.05 - 1e-9..=0.08 + 1e-9).contains(&rad), "pixel {i}: {rad} m from the axis");
        }
        assert_eq!(regs[0].1, regs[1].1, "the only solid is the cylinder");
        // Table and objects are disjoint; corners are table pixels.
        assert!((0..regs[0].1.len()).all(|i| !(regs[0].1[i] && regs[2].1[i]) && (!corners[i] || regs[2].1[i])));
        std::fs::remove_dir_all(&dir).ok();
    }
}
