//! A found primitive against the frame's truth: the nearest object of the
//! same kind, and the errors of the fit.
//!
//! The translation error is the distance from the object's true centre to
//! the fitted one; for cylinders and cones, whose fitted extent along the
//! axis depends on which caps were seen, to the nearest point of the
//! fitted axis (the paper's "estimation of the translation" of an object
//! standing on a known table, where the height follows from the table).

use glam::DVec3;
use serde::{Deserialize, Serialize};
use tofpipe_core::dataset::ObjectTruth;
use tofpipe_core::primitives::auto::Shape;

/// How a found primitive compares with its object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TruthMatch {
    pub id: String,
    pub kind: String,
    /// Distance from the true centre to the fitted one (m; module docs).
    pub translation_err_m: f64,
    /// Fitted minus true radius (m): sphere, cylinder; cone: at the true
    /// centre's height.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius_err_m: Option<f64>,
    /// Angle between the fitted and the true axis (plane: normal), degrees.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axis_err_deg: Option<f64>,
    /// Plane: distance of the true centre from the fitted plane (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub offset_err_m: Option<f64>,
}

/// The kind of an object that a found kind stands for.
fn same_kind(found: &str, truth: &str) -> bool {
    found == truth
}

fn angle_deg(a: DVec3, b: DVec3) -> f64 {
    a.normalize().dot(b.normalize()).abs().clamp(0.0, 1.0).acos().to_degrees()
}

/// The fitted centre nearest to `c` (module docs).
fn fitted_centre(shape: &Shape, c: DVec3) -> DVec3 {
    match *shape {
        Shape::Cylinder(k) => k.point + k.axis * (c - k.point).dot(k.axis),
        Shape::Cone(k) => k.apex + k.axis * (c - k.apex).dot(k.axis),
        Shape::Plane(p) => c - p.normal * p.signed_distance(c),
        _ => shape.centre(),
    }
}

/// The errors of `shape` against object `o`.
pub fn compare(shape: &Shape, o: &ObjectTruth) -> TruthMatch {
    let c = DVec3::from_array(o.centre_m);
    let z = DVec3::from_array(o.axes[2]);
    let centre = fitted_centre(shape, c);
    let (mut radius_err_m, mut axis_err_deg, mut offset_err_m) = (None, None, None);
    match *shape {
        Shape::Sphere(s) => radius_err_m = o.radius_m.map(|r| s.radius - r),
        Shape::Cylinder(k) => {
            radius_err_m = o.radius_m.map(|r| k.radius - r);
            axis_err_deg = Some(angle_deg(k.axis, z));
        }
        Shape::Cone(k) => {
            // The cone's radius where its axis passes the true centre.
            let t = (c - k.apex).dot(k.axis);
            if let (Some(r0), Some(r1)) = (o.radius_m, o.top_radius_m) {
                radius_err_m = Some(t * k.half_angle.tan() - 0.5 * (r0 + r1));
            }
            axis_err_deg = Some(angle_deg(k.axis, z));
        }
        Shape::Plane(p) => {
            axis_err_deg = Some(angle_deg(p.normal, z));
            offset_err_m = Some(p.signed_distance(c));
        }
        Shape::Box(b) => {
            axis_err_deg = Some(b.axes.iter().map(|a| angle_deg(*a, z)).fold(f64::INFINITY, f64::min));
        }
    }
    TruthMatch {
        id: o.id.clone(),
        kind: o.kind.clone(),
        translation_err_m: (centre - c).length(),
        radius_err_m,
        axis_err_deg,
        offset_err_m,
    }
}

/// The object of the same kind nearest to `shape`, if any within
/// `max_m` (a match farther than that is not the same object).
pub fn match_object(shape: &Shape, objects: &[ObjectTruth], max_m: f64) -> Option<TruthMatch> {
    objects
        .iter()
        .filter(|o| same_kind(shape.kind(), &o.kind) && o.visible_px > 0)
        .map(|o| compare(shape, o))
        .filter(|m| m.translation_err_m <= max_m)
        .min_by(|a, b| a.translation_err_m.total_cmp(&b.translation_err_m))
}
