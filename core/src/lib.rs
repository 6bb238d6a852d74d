//! tofpipe-core: what any time-of-flight user needs, simulated or real camera
//! alike.
//!
//! * [`camera`]: pinhole intrinsics with radial/tangential lens distortion,
//!   pixel <-> ray and range <-> point. The simulator projects with the same
//!   code the navigation library unprojects with.
//! * [`frame`]: a frame as named f32 channels, read from and written to
//!   multi-channel OpenEXR.
//! * [`dataset`]: the dataset folder (`dataset.json` + `frames/*.exr`), its
//!   versioned schema and the per-frame truth.
//! * [`fsutil`]: atomic file writes (temporary name, then rename).
//!
//! `core` never depends on the simulator.

pub mod camera;
pub mod dataset;
pub mod error;
pub mod frame;
pub mod fsutil;
pub mod pipe;

pub use camera::{CameraModel, Distortion};
pub use error::CoreError;
pub use frame::Frame;
