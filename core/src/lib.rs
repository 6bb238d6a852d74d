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
//! * [`config`]: every navigation threshold, seed values as defaults, TOML.
//! * [`filters`]: median-of-least-span smoothing and the scalable-span
//!   jump-edge filter (the grasping paper section II.C).
//! * [`fit`]: M-SAC cylinder/cone fit by Nelder-Mead (the pipe-navigation paper section 3.1).
//! * [`nav`]: deviation image, blobs, landmarks and the per-frame
//!   [`nav::Navigator`]; [`nav::navigate`], [`nav::navigate_dataset`] and
//!   [`nav::write_run`].
//! * [`intrinsics`]: the stage-1 calibration file (a fitted lens).
//! * [`checkerboard`] and [`zhang`]: the grasping paper's calibration stage 1,
//!   checkerboard corners in amplitude images and Zhang's method.
//! * [`known_plane`]: the grasping paper's calibration stage 3, each
//!   frame's range corrected onto a known table board.
//! * [`track`]: landmark tracking and approach speed (the pipe-navigation paper section 3.3).
//! * [`mesa`]: reader for MESA SwissRanger text exports.
//! * [`recording`]: a folder of frames of either kind (dataset or MESA
//!   exports) as one [`recording::FrameSource`] the navigator runs on.
//! * [`testdata`]: where tests find the measured data beside the checkout,
//!   and whether its absence skips or fails them.
//! * [`ring`]: the omnidirectional laser-ring profiler of the laser-ring
//!   paper: camera model, stripe extraction, reconstruction, deformations.
//! * [`synth`]: analytic pipe/branch frames for tests and benchmarks.
//!
//! `core` never depends on the simulator.

pub mod axisview;
pub mod calibration;
pub mod camera;
pub mod checkerboard;
pub mod config;
pub mod dataset;
pub mod error;
pub mod filters;
pub mod fit;
pub mod frame;
pub mod fsutil;
pub mod intrinsics;
pub mod known_plane;
pub mod lens_fit;
pub mod localise;
pub mod map;
pub mod measured;
pub mod mesa;
pub mod nav;
pub mod obstacle;
pub mod occupancy;
pub mod path;
pub mod pipe;
pub mod plane;
pub mod plane_lens;
pub mod primitives;
pub mod recording;
pub mod ring;
pub mod synth;
pub mod testdata;
pub mod tomldoc;
pub mod track;
pub mod zhang;

pub use camera::{CameraModel, Distortion};
pub use config::NavConfig;
pub use error::CoreError;
pub use frame::Frame;
pub use nav::{NavRun, Navigator, navigate, navigate_dataset, write_run};
pub use recording::{FrameSource, Recording};
