//! What each pixel-centre ray hits first (owner, point, normal), on the
//! analytic geometry and on the shared mesh, and whether the two hits lie
//! on the same surface: the analytic depth check compares only those.
//!
//! Labels alone do not tell surfaces apart in object scenes: every object
//! is labelled "object", and a cylinder's cap and side belong to one
//! object. A pixel whose analytic ray hits a cap just inside its circle
//! while the mesh ray passes outside the inscribed polygon and hits the
//! side facets below (or the table) sees two surfaces: the owner or the
//! normal differs (by 90 degrees at a cap's rim, by the cone's slope plus
//! 90 degrees at its base).

use glam::{DMat3, DVec3};
use tofpipe_core::camera::CameraModel;
use tofpipe_sim::geometry::{Owner, SceneGeometry};
use tofpipe_sim::render::NEAR_CLIP_M;
use tofpipe_sim::trajectory::CameraPose;

/// The first hit of a pixel-centre ray (world frame).
#[derive(Debug, Clone, Copy)]
pub(super) struct CentreHit {
    pub owner: Owner,
    pub point: DVec3,
    /// Unit normal facing the camera.
    pub normal: DVec3,
}

/// The centre-ray hits of every pixel (row-major), `None` where the ray
/// escapes.
pub(super) fn centre_hits(geom: &SceneGeometry, camera: &CameraModel, pose: &CameraPose) -> Vec<Option<CentreHit>> {
    let rotm = DMat3::from_quat(pose.rotation);
    let w = camera.width;
    (0..w * camera.height)
        .map(|i| {
            let h = geom.trace(pose.position, rotm * camera.pixel_ray(i % w, i / w), NEAR_CLIP_M, f64::INFINITY)?;
            Some(CentreHit { owner: geom.prims[h.prim].owner, point: h.point, normal: h.normal })
        })
        .collect()
}

/// Largest angle between the true normal at a point and the normal of the
/// facet over it, with `segments` facets around a circle: half a facet's
/// angle along each of a sphere's two directions, `sqrt(2) pi / segments`;
/// twice that is allowed (2.0 degrees at 256 segments, 4.0 at 128), far
/// under the angle of any crease of the solids (90 degrees between a cap
/// and its side or across a box's edge, 117 at the base of the cone of
/// scenes/tabletop.toml).
pub(super) fn facet_normal_tolerance_rad(segments: usize) -> f64 {
    2.0 * std::f64::consts::SQRT_2 * std::f64::consts::PI / segments as f64
}

/// Per pixel: both hits on the same object (or neither on an object's:
/// a pipe's run and its bend meet without a crease, and labels tell pipes'
/// surfaces apart), normals within `tol_rad` (true where either ray
/// escapes: the depth check counts those apart).
pub(super) fn same_surface(analytic: &[Option<CentreHit>], mesh: &[Option<CentreHit>], tol_rad: f64) -> Vec<bool> {
    let cos_tol = tol_rad.min(std::f64::consts::PI).cos();
    analytic
        .iter()
        .zip(mesh)
        .map(|(a, m)| match (a, m) {
            (Some(a), Some(m)) => {
                let object = |h: &CentreHit| matches!(h.owner, Owner::Object(_));
                (a.owner == m.owner || !(object(a) || object(m))) && a.normal.dot(m.normal) >= cos_tol
            }
            _ => true,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hit(owner: Owner, normal: DVec3) -> Option<CentreHit> {
        Some(CentreHit { owner, point: DVec3::ZERO, normal: normal.normalize() })
    }

    /// A facet 2 degrees off the true normal is the same surface at 128
    /// segments (tolerance 4.0 degrees), a cap against its side (90
    /// degrees) or another object is not; escaping rays are left to the
    /// hit check; a run and its bend meeting at the seam are one wall.
    #[test]
    fn owners_and_normals_tell_surfaces_apart() {
        let tol = facet_normal_tolerance_rad(128);
        assert!((tol.to_degrees() - 3.977).abs() < 0.001, "{}", tol.to_degrees());
        let up = DVec3::Z;
        let tilted = DVec3::new(2f64.to_radians().sin(), 0.0, 2f64.to_radians().cos());
        let a = [hit(Owner::Object(1), up), hit(Owner::Object(1), up), hit(Owner::Object(1), up), None, hit(Owner::Run(0), up)];
        let m = [
            hit(Owner::Object(1), tilted),
            hit(Owner::Object(1), DVec3::X),
            hit(Owner::Object(0), up),
            hit(Owner::Object(1), up),
            hit(Owner::Bend(1), tilted),
        ];
        assert_eq!(same_surface(&a, &m, tol), [true, false, false, true, true]);
    }
}
