//! The laser-ring profiler's sensor (the laser-ring paper sections 2-3):
//! an omnidirectional camera ([`tofpipe_core::ring::camera`]) on the
//! robot's axis and a laser sheet across the pipe at the baseline distance,
//! rendered into `laser` and `texture` channels with per-pixel truth and the
//! true cross-section of every frame, written as a ring dataset
//! ([`tofpipe_core::ring::dataset`]).
//!
//! * [`profile`]: ring profiles (TOML, `sim/profiles/asodvs.toml`).
//! * [`laser`]: the sheet's radiance on a wall.
//! * [`texture`]: the lamp's radiance on a wall.
//! * [`blur`]: the optics' Gaussian PSF.
//! * [`noise`]: shot and read noise, quantisation, saturation.
//! * [`render`]: [`RingRenderer`]: rays, supersampling, shadows, channels.
//! * [`truth`]: the laser plane's true cross-section, nominal shape,
//!   deformations.
//! * [`preview`]: 8-bit PNG previews of the two images.
//! * [`output`]: a whole render into a ring dataset folder, atomically.
//!
//! ```no_run
//! # fn main() -> tofpipe_sim::Result<()> {
//! use tofpipe_sim::ring::{RingProfile, RingRenderer};
//! let scene = tofpipe_sim::scene::Scene::load(std::path::Path::new("scenes/straight.toml"))?;
//! let r = RingRenderer::new(&scene, RingProfile::load("asodvs", &[])?)?;
//! let f = r.render(0, 1)?;
//! println!("{} cross-section points", f.truth.cross_section.len());
//! # Ok(()) }
//! ```

pub mod blur;
pub mod laser;
pub mod noise;
pub mod output;
pub mod preview;
pub mod profile;
pub mod render;
pub mod texture;
pub mod truth;

pub use output::{RingRenderOptions, RingRenderSummary, render_ring_dataset, write_ring_dataset};
pub use profile::RingProfile;
pub use render::{PixelHit, RingFrame, RingRenderer};
