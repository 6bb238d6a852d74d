//! tofpipe-sim: scene -> frames.
//!
//! * [`scene`]: scene files (TOML), validated with errors that name file,
//!   line and field.
//! * [`network`]: the pipe network built from a scene: runs, bends,
//!   junctions, end caps, obstacles, in world coordinates.
//! * [`geometry`]: analytic primitives in an obvhs BVH, one kind a file
//!   (`geometry/{cylinder,torus,disk,boxes,triangle,sphere,cone,rect}.rs`:
//!   bounds, interior test, scalar and SIMD-lane intersection side by
//!   side, tessellation), joined in one list in `geometry/shape.rs`; the
//!   free space is the union of the pipe interiors.
//! * [`deform`]: dents, bulges, ovality; tessellated deformed runs and
//!   rectangular ducts.
//! * [`objects`]: free-standing planes, boxes, cylinders, cones and
//!   spheres (scene version 2), for rooms and table tops.
//! * [`pattern`]: albedo patterns on walls (cracks, corrosion, roots).
//! * [`trajectory`]: camera poses along a route.
//! * [`render`]: rays per pixel, radiometry of the camera's own emitter,
//!   phasors at the modulation frequency.
//! * [`sensor`]: light -> range, amplitude, intensity.
//! * [`truth`]: per-frame truth (landmarks, obstacles, pipe axis).
//! * [`mesh`]: the same geometry as a triangle mesh (PLY).
//! * [`profile`]: camera profiles.
//! * [`output`]: a whole render into a dataset folder, atomically.
//! * [`preview`]: colour-mapped PNG previews.

pub mod deform;
pub mod error;
pub mod geometry;
pub mod lanes;
pub mod map;
pub mod mesh;
pub mod multipath;
pub mod network;
pub mod objects;
pub mod outdir;
pub mod output;
pub mod pattern;
pub mod preview;
pub mod profile;
pub mod quartic;
pub mod render;
pub mod ring;
pub mod scene;
pub mod sensor;
pub mod trajectory;
pub mod truth;

pub use error::{Result, SimError};
