//! Free-standing objects (scene version 2, `[[objects]]`): planes (finite
//! rectangles), boxes, cylinders with caps, cones (frustums) with caps and
//! spheres, standing alone (a room, a table top) or inside a pipe network.
//! They are analytic primitives in the BVH like the pipes
//! ([`crate::geometry`]), owned by [`Owner::Object`] so that `gt.label`
//! says "object" and `gt.object` which one.
//!
//! An object's local frame: `position` is its centre; local z is `axis`
//! (a plane's normal, a cylinder's or cone's axis from base to top, a
//! box's third edge), local x is horizontal (`world z x axis`, or world x
//! when the axis is vertical), turned about z by `spin_deg`; or the frame
//! is given by `yaw_deg`, `pitch_deg`, `roll_deg` (z-y-x rotations of the
//! world axes). A plane's checkerboard has its squares aligned with local
//! x and y, counted from the corner at local (-w/2, -h/2).

use crate::error::Result;
use crate::geometry::{Cuboid, Cylinder, Disk, Frustum, Owner, Primitive, Rect, Shape, Sphere};
use crate::scene::{ObjectKind, ObjectSpec, Scene};
use glam::{DMat3, DVec3};
use tofpipe_core::dataset::ObjectTruth;
use toml::Spanned;

/// A checkerboard albedo on a plane object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Checkerboard {
    /// The corner the squares are counted from (local (-w/2, -h/2)).
    pub corner: DVec3,
    pub e1: DVec3,
    pub e2: DVec3,
    pub square_m: f64,
    pub albedo: [f64; 2],
}

impl Checkerboard {
    /// The albedo at a point of the board.
    #[inline(always)]
    pub fn albedo_at(&self, p: DVec3) -> f64 {
        let q = p - self.corner;
        let (i, j) = ((q.dot(self.e1) / self.square_m).floor(), (q.dot(self.e2) / self.square_m).floor());
        self.albedo[((i + j).rem_euclid(2.0)) as usize & 1]
    }
}

/// An object's shape parameters (metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Dims {
    Plane { width: f64, height: f64 },
    Box { size: [f64; 3] },
    Cylinder { radius: f64, height: f64 },
    Cone { radius: f64, top_radius: f64, height: f64 },
    Sphere { radius: f64 },
}

/// One object, in world coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct Object {
    pub id: String,
    pub centre: DVec3,
    /// Local x, y, z axes (world frame, orthonormal, right-handed).
    pub axes: [DVec3; 3],
    pub dims: Dims,
    pub albedo: f64,
    pub checkerboard: Option<Checkerboard>,
}

/// The local frame of an axis turned by `spin` about it: x horizontal
/// (world z x axis), or world x for a vertical axis.
pub fn frame_of_axis(axis: DVec3, spin: f64) -> Option<[DVec3; 3]> {
    let z = axis.try_normalize()?;
    let x0 = DVec3::Z.cross(z).try_normalize().filter(|_| z.z.abs() < 1.0 - 1e-12).unwrap_or(DVec3::X);
    let x0 = (x0 - z * x0.dot(z)).normalize();
    let y0 = z.cross(x0);
    let (s, c) = spin.sin_cos();
    let x = x0 * c + y0 * s;
    Some([x, z.cross(x), z])
}

impl Object {
    /// The object of `spec`, checked: the keys its kind takes, sizes
    /// positive, one way of giving the orientation.
    pub fn from_spec(scene: &Scene, spec: &Spanned<ObjectSpec>, default_albedo: f64) -> Result<Object> {
        let o = spec.get_ref();
        let id = o.id.get_ref().clone();
        let kind = *o.kind.get_ref();
        let kind_name = kind_name(kind);
        let err = |span: std::ops::Range<usize>, m: String| scene.err(span, format!("object {id:?}: {m}"));
        let required = |v: &Option<Spanned<f64>>, key: &str, what: &str| -> Result<f64> {
            match v {
                None => Err(err(o.kind.span(), format!("a {kind_name} needs {key} ({what})"))),
                Some(x) if *x.get_ref() > 0.0 => Ok(*x.get_ref()),
                Some(x) => Err(err(x.span(), format!("{key} = {}: must be positive", x.get_ref()))),
            }
        };
        let refuse = |v: bool, key: &str, span: std::ops::Range<usize>| -> Result<()> {
            if v { Err(err(span, format!("{key} is not a key of a {kind_name}; {}", keys_of(kind)))) } else { Ok(()) }
        };
        let span_of = |v: &Option<Spanned<f64>>| v.as_ref().map_or(0..0, |x| x.span());
        refuse(o.radius_m.is_some() && matches!(kind, ObjectKind::Plane | ObjectKind::Box), "radius_m", span_of(&o.radius_m))?;
        refuse(
            o.height_m.is_some() && matches!(kind, ObjectKind::Plane | ObjectKind::Box | ObjectKind::Sphere),
            "height_m",
            span_of(&o.height_m),
        )?;
        refuse(o.top_radius_m.is_some() && kind != ObjectKind::Cone, "top_radius_m", span_of(&o.top_radius_m))?;
        refuse(
            o.size_m.is_some() && !matches!(kind, ObjectKind::Plane | ObjectKind::Box),
            "size_m",
            o.size_m.as_ref().map_or(0..0, |s| s.span()),
        )?;
        if let Some(c) = &o.checkerboard
            && kind != ObjectKind::Plane
        {
            return Err(err(
                c.span(),
                format!("checkerboard: only plane objects take one (calibration targets are flat), not a {kind_name}"),
            ));
        }
        let size = |n: usize| -> Result<Vec<f64>> {
            let Some(s) = &o.size_m else {
                return Err(err(
                    o.kind.span(),
                    format!("a {kind_name} needs size_m = [{}]", if n == 2 { "width, height" } else { "x, y, z" }),
                ));
            };
            if s.get_ref().len() != n {
                return Err(err(s.span(), format!("size_m = {:?}: a {kind_name} takes {n} sizes", s.get_ref())));
            }
            if let Some(v) = s.get_ref().iter().find(|v| **v <= 0.0) {
                return Err(err(s.span(), format!("size_m = {:?}: {v} is not a positive size", s.get_ref())));
            }
            Ok(s.get_ref().clone())
        };
        let dims = match kind {
            ObjectKind::Plane => {
                let s = size(2)?;
                Dims::Plane { width: s[0], height: s[1] }
            }
            ObjectKind::Box => {
                let s = size(3)?;
                Dims::Box { size: [s[0], s[1], s[2]] }
            }
            ObjectKind::Cylinder => Dims::Cylinder {
                radius: required(&o.radius_m, "radius_m", "m")?,
                height: required(&o.height_m, "height_m", "m, along the axis")?,
            },
            ObjectKind::Cone => {
                let radius = required(&o.radius_m, "radius_m", "m, of the base")?;
                let top_radius = o.top_radius_m.as_ref().map_or(0.0, |t| *t.get_ref());
                if let Some(t) = &o.top_radius_m
                    && !(*t.get_ref() >= 0.0 && *t.get_ref() < radius)
                {
                    return Err(err(t.span(), format!("top_radius_m = {}: must be at least 0 and below radius_m = {radius}", t.get_ref())));
                }
                Dims::Cone { radius, top_radius, height: required(&o.height_m, "height_m", "m, along the axis")? }
            }
            ObjectKind::Sphere => Dims::Sphere { radius: required(&o.radius_m, "radius_m", "m")? },
        };
        let ypr = [&o.yaw_deg, &o.pitch_deg, &o.roll_deg];
        let axes = match (&o.axis, ypr.iter().find_map(|v| v.as_ref())) {
            (Some(a), Some(e)) => {
                return Err(err(
                    e.span(),
                    format!(
                        "give the orientation either as axis = {:?} (and spin_deg) or as yaw_deg/pitch_deg/roll_deg, not both",
                        a.get_ref()
                    ),
                ));
            }
            (None, Some(_)) => {
                if let Some(s) = &o.spin_deg {
                    return Err(err(
                        s.span(),
                        "spin_deg goes with axis, not with yaw_deg/pitch_deg/roll_deg (roll_deg turns about local x)".into(),
                    ));
                }
                let [y, p, r] = ypr.map(|v| v.as_ref().map_or(0.0, |x| x.get_ref().to_radians()));
                let m = DMat3::from_euler(glam::EulerRot::ZYX, y, p, r);
                [m.x_axis, m.y_axis, m.z_axis]
            }
            (axis, None) => {
                let a = axis.as_ref().map_or(DVec3::Z, |a| DVec3::from_array(*a.get_ref()));
                let spin = o.spin_deg.as_ref().map_or(0.0, |s| s.get_ref().to_radians());
                frame_of_axis(a, spin)
                    .ok_or_else(|| err(axis.as_ref().map_or(0..0, |a| a.span()), format!("axis = {:?}: must not be zero", a.to_array())))?
            }
        };
        let albedo = o.albedo.as_ref().map_or(default_albedo, |a| *a.get_ref());
        let centre = DVec3::from_array(*o.position.get_ref());
        let checkerboard = match (&o.checkerboard, dims) {
            (Some(c), Dims::Plane { width, height }) => {
                let cb = c.get_ref();
                if cb.square_m <= 0.0 {
                    return Err(err(c.span(), format!("checkerboard.square_m = {}: must be positive", cb.square_m)));
                }
                Some(Checkerboard {
                    corner: centre - axes[0] * (width / 2.0) - axes[1] * (height / 2.0),
                    e1: axes[0],
                    e2: axes[1],
                    square_m: cb.square_m,
                    albedo: cb.albedo,
                })
            }
            _ => None,
        };
        Ok(Object { id, centre, axes, dims, albedo, checkerboard })
    }

    /// The kind's name, as in scene files.
    pub fn kind(&self) -> &'static str {
        match self.dims {
            Dims::Plane { .. } => "plane",
            Dims::Box { .. } => "box",
            Dims::Cylinder { .. } => "cylinder",
            Dims::Cone { .. } => "cone",
            Dims::Sphere { .. } => "sphere",
        }
    }

    /// Its primitives, owned by object `index`: caps face out.
    pub fn primitives(&self, index: usize) -> Vec<Primitive> {
        let [x, y, z] = self.axes;
        let c = self.centre;
        let prim = |shape: Shape| Primitive { shape, albedo: self.albedo, owner: Owner::Object(index), clip: Vec::new() };
        match self.dims {
            Dims::Plane { width, height } => vec![prim(Shape::Rect(Rect { c, n: z, e1: x, e2: y, half: [width / 2.0, height / 2.0] }))],
            Dims::Box { size } => vec![prim(Shape::Box(Cuboid { c, axes: self.axes, half: size.map(|s| s / 2.0) }))],
            Dims::Cylinder { radius, height } => {
                let a = c - z * (height / 2.0);
                vec![
                    prim(Shape::Cylinder(Cylinder { a, u: z, len: height, r: radius, outward: true })),
                    prim(Shape::Disk(Disk { c: a, n: -z, r: radius })),
                    prim(Shape::Disk(Disk { c: a + z * height, n: z, r: radius })),
                ]
            }
            Dims::Cone { radius, top_radius, height } => {
                let a = c - z * (height / 2.0);
                let mut p = vec![
                    prim(Shape::Cone(Frustum { a, u: z, len: height, r0: radius, r1: top_radius })),
                    prim(Shape::Disk(Disk { c: a, n: -z, r: radius })),
                ];
                if top_radius > 0.0 {
                    p.push(prim(Shape::Disk(Disk { c: a + z * height, n: z, r: top_radius })));
                }
                p
            }
            Dims::Sphere { radius } => vec![prim(Shape::Sphere(Sphere { c, r: radius }))],
        }
    }

    /// Whether `p` lies inside the solid, or within `margin` of its surface
    /// (a plane: within `margin` of the rectangle).
    pub fn contains(&self, p: DVec3, margin: f64) -> bool {
        let q = p - self.centre;
        let l = DVec3::new(q.dot(self.axes[0]), q.dot(self.axes[1]), q.dot(self.axes[2]));
        let radial = (l.x * l.x + l.y * l.y).sqrt();
        match self.dims {
            Dims::Plane { width, height } => l.x.abs() <= width / 2.0 + margin && l.y.abs() <= height / 2.0 + margin && l.z.abs() <= margin,
            Dims::Box { size } => (0..3).all(|k| l[k].abs() <= size[k] / 2.0 + margin),
            Dims::Cylinder { radius, height } => radial <= radius + margin && l.z.abs() <= height / 2.0 + margin,
            Dims::Cone { radius, top_radius, height } => {
                let f = (l.z / height + 0.5).clamp(0.0, 1.0);
                radial <= radius + (top_radius - radius) * f + margin && l.z.abs() <= height / 2.0 + margin
            }
            Dims::Sphere { radius } => l.length() <= radius + margin,
        }
    }

    /// The object as seen from a camera at `position` with camera-to-world
    /// rotation `rotation`, `visible_px` pixels of it in view.
    pub fn truth(&self, index: usize, position: DVec3, rotation: glam::DQuat, visible_px: usize) -> ObjectTruth {
        let inv = rotation.inverse();
        let (mut size_m, mut radius_m, mut top_radius_m, mut height_m) = (None, None, None, None);
        match self.dims {
            Dims::Plane { width, height } => size_m = Some(vec![width, height]),
            Dims::Box { size } => size_m = Some(size.to_vec()),
            Dims::Cylinder { radius, height } => (radius_m, height_m) = (Some(radius), Some(height)),
            Dims::Cone { radius, top_radius, height } => {
                (radius_m, top_radius_m, height_m) = (Some(radius), Some(top_radius), Some(height))
            }
            Dims::Sphere { radius } => radius_m = Some(radius),
        }
        ObjectTruth {
            id: self.id.clone(),
            index,
            kind: self.kind().into(),
            centre_m: (inv * (self.centre - position)).to_array(),
            axes: self.axes.map(|a| (inv * a).to_array()),
            size_m,
            radius_m,
            top_radius_m,
            height_m,
            checkerboard_square_m: self.checkerboard.map(|c| c.square_m),
            visible_px,
        }
    }
}

fn kind_name(kind: ObjectKind) -> &'static str {
    match kind {
        ObjectKind::Plane => "plane",
        ObjectKind::Box => "box",
        ObjectKind::Cylinder => "cylinder",
        ObjectKind::Cone => "cone",
        ObjectKind::Sphere => "sphere",
    }
}

/// What a kind takes, for messages.
fn keys_of(kind: ObjectKind) -> &'static str {
    match kind {
        ObjectKind::Plane => "a plane takes size_m = [width, height] and optionally checkerboard",
        ObjectKind::Box => "a box takes size_m = [x, y, z]",
        ObjectKind::Cylinder => "a cylinder takes radius_m and height_m",
        ObjectKind::Cone => "a cone takes radius_m, height_m and optionally top_radius_m",
        ObjectKind::Sphere => "a sphere takes radius_m",
    }
}

/// Every object of a scene, checked.
pub fn build(scene: &Scene) -> Result<Vec<Object>> {
    let default_albedo = *scene.file.defaults.albedo.get_ref();
    scene.file.objects.iter().map(|o| Object::from_spec(scene, o, default_albedo)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_of_axes_are_right_handed_with_horizontal_x() {
        for (axis, spin) in [(DVec3::new(-1.0, 0.0, 0.0), 0.0), (DVec3::new(0.3, -0.4, 0.8), 0.7), (DVec3::Z, 0.0), (DVec3::NEG_Z, 1.0)] {
            let [x, y, z] = frame_of_axis(axis, spin).unwrap();
            assert!((z - axis.normalize()).length() < 1e-12);
            assert!((x.cross(y) - z).length() < 1e-12, "right-handed");
            assert!(x.dot(y).abs() < 1e-12 && x.dot(z).abs() < 1e-12);
            if spin == 0.0 && axis.z.abs() < 0.9 {
                assert!(x.z.abs() < 1e-12, "local x horizontal: {x:?}");
            }
        }
        // A board facing a camera that looks along +x: local x is the
        // camera's right (-y), local y up.
        let [x, y, _] = frame_of_axis(DVec3::NEG_X, 0.0).unwrap();
        assert!((x - DVec3::NEG_Y).length() < 1e-12 && (y - DVec3::Z).length() < 1e-12);
        assert!(frame_of_axis(DVec3::ZERO, 0.0).is_none());
    }

    #[test]
    fn checkerboard_squares_alternate_from_the_corner() {
        let cb = Checkerboard { corner: DVec3::ZERO, e1: DVec3::X, e2: DVec3::Y, square_m: 0.1, albedo: [0.1, 0.9] };
        assert_eq!(cb.albedo_at(DVec3::new(0.05, 0.05, 0.0)), 0.1);
        assert_eq!(cb.albedo_at(DVec3::new(0.15, 0.05, 0.0)), 0.9);
        assert_eq!(cb.albedo_at(DVec3::new(0.15, 0.15, 0.0)), 0.1);
        assert_eq!(cb.albedo_at(DVec3::new(-0.05, 0.05, 0.0)), 0.9);
    }
}
