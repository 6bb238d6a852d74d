//! What the Mitsuba cross-check of scenes/tabletop.toml relies on in the
//! mesh it exports (the render itself needs the Python venv and runs from
//! scripts/test): every object is in it, each triangle carries its object's
//! albedo (the export groups triangles by albedo into PLYs), a solid's
//! facets face away from its inside, and a plane object is one rectangle
//! facing its normal (hence the two-sided BSDF for planes seen from
//! behind).

use glam::DVec3;
use std::path::PathBuf;
use tofpipe_sim::geometry::Owner;
use tofpipe_sim::mesh::tessellate;
use tofpipe_sim::network::Network;
use tofpipe_sim::objects::Dims;
use tofpipe_sim::scene::Scene;

#[test]
fn tabletop_mesh_faces_out_with_each_objects_albedo() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenes/tabletop.toml");
    let scene = Scene::load(&path).unwrap();
    let net = Network::build(&scene).unwrap();
    assert_eq!(net.objects.len(), 11, "table, 8 objects, floor, back wall");
    // 128 segments: what scripts/test's call uses.
    let mesh = tessellate(&net, 128).unwrap();
    let mut count = vec![0usize; net.objects.len()];
    for t in 0..mesh.triangles.len() {
        let Owner::Object(k) = mesh.owner[t] else { panic!("triangle {t}: not an object's") };
        let o = &net.objects[k];
        count[k] += 1;
        // Exact: the export compares albedos for equality.
        assert_eq!(mesh.albedo[t], o.albedo, "triangle {t} of {}", o.id);
        let [a, b, c] = mesh.triangle(t);
        let n = (b - a).cross(c - a);
        assert!(n.length() > 0.0, "triangle {t} of {} is degenerate", o.id);
        let n = n.normalize();
        let centroid = (a + b + c) / 3.0;
        match o.dims {
            // The rectangle's normal is the plane's axis (local z), to
            // round-off.
            Dims::Plane { .. } => assert!((n - o.axes[2]).length() < 1e-9, "{}: normal {n:?}, axis {:?}", o.id, o.axes[2]),
            // Convex solids: the facet's plane has the centre behind it,
            // by far more than round-off (the nearest is the cone's side,
            // 2.2 cm from its centre: 2.5 cm of radius at mid-height times
            // the cosine of its 26.6 degree slope).
            _ => {
                let h = (centroid - o.centre).dot(n);
                assert!(h > 0.01, "{} triangle {t}: centre {h} m in front of the facet (facing inward)", o.id);
            }
        }
    }
    for (k, o) in net.objects.iter().enumerate() {
        let want = match o.dims {
            Dims::Plane { .. } => Some(2),
            Dims::Box { .. } => Some(12),
            _ => None,
        };
        match want {
            Some(w) => assert_eq!(count[k], w, "{}", o.id),
            None => assert!(count[k] >= 128, "{}: {} triangles", o.id, count[k]),
        }
    }
    // The table is the only plane the solids stand on: z = 0 under every
    // solid's lowest point (to round-off), inside its rectangle.
    let table = &net.objects[0];
    assert_eq!(table.id, "table");
    for o in net.objects.iter().filter(|o| !matches!(o.dims, Dims::Plane { .. })) {
        let low = match o.dims {
            Dims::Sphere { radius } => o.centre.z - radius,
            _ => (0..mesh.triangles.len())
                .filter(|&t| mesh.owner[t] == Owner::Object(net.objects.iter().position(|x| x.id == o.id).unwrap()))
                .flat_map(|t| mesh.triangle(t))
                .map(|v| v.z)
                .fold(f64::INFINITY, f64::min),
        };
        assert!(low.abs() < 1e-9, "{} stands at z = {low}", o.id);
        assert!(table.contains(DVec3::new(o.centre.x, o.centre.y, 0.0), 0.0), "{} on the table", o.id);
    }
}
