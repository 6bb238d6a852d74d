//! The omnidirectional laser-ring profiler of the laser-ring paper
//! ("Detection of morphology defects in pipeline based on 3D active stereo
//! omnidirectional vision sensor"): a single-viewpoint catadioptric camera
//! looking along the robot's axis and a laser sheet across the pipe at a
//! fixed baseline from the viewpoint. This module holds what any user of
//! such a sensor needs, simulated or real:
//!
//! * [`camera`]: the Scaramuzza omnidirectional camera model (the paper's
//!   eqs. 3-6), pixel <-> ray, with the paper's Table 1 as the `asodvs`
//!   default.
//! * [`stripe`]: laser-stripe extraction along each azimuth, sub-pixel peak
//!   by the paper's eq. 10.
//! * [`link`]: linking of broken stripe pieces by gradient magnitude and
//!   direction (eqs. 11-12).
//! * [`reconstruct`]: stripe pixels -> 3D points on the laser plane
//!   (eqs. 6, 9 and 13), cross-sections, point clouds along the route.
//! * [`motion`]: the camera's motion between two texture panoramas
//!   (section 4: corresponding points, essential matrix in RANSAC).
//! * [`section`]: the nominal shape of a cross-section (circle or
//!   rectangle) fitted to its points.
//! * [`deform`]: deviations from the nominal shape: dents, ovality, bulges,
//!   a duct's width and height.
//! * [`dataset`]: the ring dataset folder (`tofpipe-ring-dataset`), its
//!   versioned schema and per-frame truth.
//! * [`error`]: the module's error type.
//!
//! Conventions, defaults and measured accuracy: docs/laser-ring.md.

pub mod camera;
pub mod dataset;
pub mod deform;
pub mod error;
pub mod link;
pub mod motion;
pub mod reconstruct;
pub mod section;
pub mod stripe;

pub use error::RingError;
