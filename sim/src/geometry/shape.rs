//! The primitive kinds, each in its own file, and the one list that joins
//! them: [`shapes!`] makes the [`Shape`] enum and its dispatch from that
//! list, so a new primitive is a new file and one line here.
//!
//! Every kind implements [`Surface`]: its bounds, the interior test that
//! pipe primitives need for clipping, the scalar ray intersection, and,
//! where primary rays meet it often, the same intersection in four SIMD
//! lanes ([`Surface::roots4`]) with the scalar code's arithmetic, so the
//! two give the same bits (`tests/tests/properties.rs` holds them to it).
//! Its tessellation for the PLY export and the Mitsuba cross-check sits in
//! the same file.

use super::boxes::Cuboid;
use super::cone::Frustum;
use super::cylinder::Cylinder;
use super::disk::Disk;
use super::rect::Rect;
use super::sphere::Sphere;
use super::torus::Torus;
use super::triangle::Triangle;
use crate::lanes::{F4, M4, V4};
use crate::mesh::{Facets, Mesh};
use glam::DVec3;

/// The roots of four rays with one surface, in four lanes: up to two per
/// lane, ascending, each with a mask of the lanes where it is valid (in
/// `(tmin, limit)` and on the bounded surface) and `aux`, what the shape
/// needs to compute its normal at that root ([`Surface::normal4`]).
#[derive(Debug, Clone, Copy)]
pub struct Roots4 {
    pub t: [F4; 2],
    pub aux: [F4; 2],
    pub valid: [M4; 2],
}

impl Roots4 {
    /// No valid root in any lane.
    #[inline(always)]
    pub fn none() -> Roots4 {
        Roots4 { t: [F4::splat(0.0); 2], aux: [F4::splat(0.0); 2], valid: [M4::NONE; 2] }
    }
}

/// What every primitive kind provides.
pub trait Surface {
    /// World-space bounds (lo, hi).
    fn bounds(&self) -> (DVec3, DVec3);

    /// True if `p` is strictly inside this pipe primitive's interior (only
    /// pipe walls have one; see [`super::INTERIOR_EPS`]).
    #[inline(always)]
    fn contains(&self, _p: DVec3) -> bool {
        false
    }

    /// Calls `visit` on the roots (ray parameters) of the ray with the
    /// surface in `(tmin, tmax)`, ascending, with the outward surface
    /// normal, until `visit` accepts one (returns true).
    fn candidates(&self, o: DVec3, d: DVec3, tmin: f64, tmax: f64, visit: impl FnMut(f64, DVec3) -> bool);

    /// The roots of four rays from `o` in SIMD lanes, bit for bit those
    /// [`Surface::candidates`] gives lane by lane; `None` for kinds without
    /// lane code (they are intersected lane by lane by the scalar code).
    #[inline(always)]
    fn roots4(&self, _o: DVec3, _d: &V4, _tmin: F4, _limit: F4) -> Option<Roots4> {
        None
    }

    /// The outward normal at lane points `point` of roots with `aux`, as
    /// [`Surface::candidates`] computes it (kinds with [`Surface::roots4`]).
    #[inline(always)]
    fn normal4(&self, _point: &V4, _aux: F4) -> V4 {
        V4::splat(DVec3::ZERO)
    }

    /// [`Surface::normal4`] of one lane.
    #[inline(always)]
    fn normal1(&self, _point: DVec3, _aux: f64) -> DVec3 {
        DVec3::ZERO
    }

    /// Appends the surface's triangles to `mesh` (`segments` vertices
    /// around a full turn), facing the free space, and returns how far
    /// they may lie from the true surface.
    fn tessellate(&self, segments: usize, albedo: f64, owner: super::Owner, mesh: &mut Mesh) -> Facets;
}

macro_rules! shapes {
    ($($(#[$doc:meta])* $variant:ident($ty:ty)),* $(,)?) => {
        /// A primitive's surface (see each kind's file).
        #[derive(Debug, Clone)]
        pub enum Shape {
            $($(#[$doc])* $variant($ty)),*
        }

        /// Static dispatch to each kind's [`Surface`] (the hot paths must
        /// not go through a vtable).
        impl Shape {
            /// The kind's name, as in messages.
            pub fn kind(&self) -> &'static str {
                match self { $(Shape::$variant(_) => stringify!($variant)),* }
            }

            /// World-space bounds (lo, hi).
            pub fn bounds(&self) -> (DVec3, DVec3) {
                match self { $(Shape::$variant(s) => s.bounds()),* }
            }

            /// True if `p` is strictly inside this pipe primitive's interior.
            #[inline(always)]
            pub fn contains(&self, p: DVec3) -> bool {
                match self { $(Shape::$variant(s) => s.contains(p)),* }
            }

            /// [`Surface::candidates`] of the kind.
            #[inline(always)]
            pub fn candidates(&self, o: DVec3, d: DVec3, tmin: f64, tmax: f64, visit: impl FnMut(f64, DVec3) -> bool) {
                match self { $(Shape::$variant(s) => s.candidates(o, d, tmin, tmax, visit)),* }
            }

            /// [`Surface::roots4`] of the kind.
            #[inline(always)]
            pub fn roots4(&self, o: DVec3, d: &V4, tmin: F4, limit: F4) -> Option<Roots4> {
                match self { $(Shape::$variant(s) => s.roots4(o, d, tmin, limit)),* }
            }

            /// [`Surface::normal4`] of the kind.
            #[inline(always)]
            pub fn normal4(&self, point: &V4, aux: F4) -> V4 {
                match self { $(Shape::$variant(s) => s.normal4(point, aux)),* }
            }

            /// [`Surface::normal1`] of the kind.
            #[inline(always)]
            pub fn normal1(&self, point: DVec3, aux: f64) -> DVec3 {
                match self { $(Shape::$variant(s) => s.normal1(point, aux)),* }
            }

            /// [`Surface::tessellate`] of the kind.
            pub fn tessellate(&self, segments: usize, albedo: f64, owner: super::Owner, mesh: &mut Mesh) -> Facets {
                match self { $(Shape::$variant(s) => s.tessellate(segments, albedo, owner, mesh)),* }
            }
        }
    };
}

shapes! {
    /// Finite open cylinder: a pipe run's wall or an object's side.
    Cylinder(Cylinder),
    /// Torus section: a bend's wall.
    Torus(Torus),
    /// Flat disk: an end cap, a plate's face, a cylinder object's cap.
    Disk(Disk),
    /// Oriented box: an obstacle or a box object.
    Box(Cuboid),
    /// Triangle: rect ducts, deformed runs, meshes.
    Triangle(Triangle),
    /// Sphere: a sphere object.
    Sphere(Sphere),
    /// Conical frustum's side: a cone object.
    Cone(Frustum),
    /// Flat rectangle: a plane object (board, wall, table top).
    Rect(Rect),
}
