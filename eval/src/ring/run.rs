//! The files of a profile run (`tofpipe profile --data DATASET --out RUN`),
//! what `tofpipe score` reads back. Documented in docs/laser-ring.md.
//!
//! ```text
//! RUN/cross_sections.json   format "tofpipe-ring-run", version 1: per frame
//!                           the reconstructed section and its fitted shape
//! RUN/deformations.json     per frame the deviations from the fitted shape
//! RUN/pipe.ply              every section's points in the world frame
//! RUN/debug/NNNNNN_laser.png, NNNNNN_texture.png   (--debug) the panoramas
//!                           with the extracted stripe drawn in
//! ```

use serde::{Deserialize, Serialize};

/// Value of the `format` key of `cross_sections.json`.
pub const FORMAT: &str = "tofpipe-ring-run";
/// Schema version written by this build; readers accept this and older.
pub const VERSION: u32 = 1;

/// The shape fitted to one cross-section.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum FittedShape {
    /// A circle: centre (x, y) in the sensor frame, radius, RMS distance of
    /// the inliers.
    Circle { centre: [f64; 2], radius_m: f64, rms_m: f64 },
    /// A rectangle: centre, width (along its first axis), height, the angle
    /// of its first axis from the sensor's x axis, RMS distance.
    Rect { centre: [f64; 2], width_m: f64, height_m: f64, angle_deg: f64, rms_m: f64 },
}

/// One frame's reconstruction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SectionRecord {
    pub index: usize,
    pub odometry_m: f64,
    /// Azimuths sampled from the image centre.
    pub azimuths: usize,
    /// Azimuths where a stripe point was found (after linking).
    pub found: usize,
    /// Azimuths filled in by linking across a gap.
    pub linked: usize,
    /// The section's points (x, y) in metres in the sensor frame, on the
    /// plane z = baseline, in order of azimuth.
    pub points: Vec<[f64; 2]>,
    /// The image position (u, v) of each point, in the same order.
    pub pixels: Vec<[f64; 2]>,
    /// The fitted nominal shape; `None` with `failure` saying why.
    pub fit: Option<FittedShape>,
    /// Why nothing could be measured in this frame (no stripe, too few
    /// points, a fit that did not converge).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failure: Option<String>,
}

/// `cross_sections.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CrossSections {
    pub format: String,
    pub version: u32,
    pub generator: String,
    /// The nominal kind the sections were fitted with (`circle`, `rect`).
    pub shape: String,
    pub frames: Vec<SectionRecord>,
}

/// One frame's deformations: the measures of `tofpipe_core::ring::deform`
/// (`None` with `failure` where the section could not be measured).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameDeformations {
    pub index: usize,
    pub odometry_m: f64,
    pub measures: Option<tofpipe_core::ring::deform::Deformations>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failure: Option<String>,
}

/// `deformations.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Deformations {
    pub format: String,
    pub version: u32,
    pub frames: Vec<FrameDeformations>,
}
