//! Measured time-of-flight data stored as NumPy arrays (`.npy` files or
//! one `.npz` archive) with a sidecar TOML that says what they hold, read
//! as [`crate::Frame`]s with tofpipe's channels (`range` in radial metres
//! along the pixel's ray, `amplitude`), so that frames of real cameras
//! (the MLX75027 sets in `../shared/measured/`) can be compared with
//! simulated ones and run through the navigator.
//!
//! ```toml
//! format = "tofpipe-measured"
//! version = 1
//! sensor = "Melexis MLX75027 (EVK75027), 940 nm"
//! modulation_hz = 60e6
//! flip_vertical = true          # row 0 of the arrays is the image's bottom
//!
//! [arrays]                      # distance + amplitude, or four taps
//! tap0 = "phase0_avg.npy"
//! tap1 = "phase90_avg.npy"
//! tap2 = "phase180_avg.npy"
//! tap3 = "phase270_avg.npy"
//! tap_phase_deg = [0, 90, 180, 270]
//!
//! [distance]
//! offset_m = -0.4796            # constant subtracted (m)
//!
//! [amplitude]
//! scale = 2.0
//! ```
//!
//! The format's every key, its units and conventions, and its errors:
//! `docs/measured-format.md`. The parts, one concept a file:
//!
//! * [`sidecar`]: the TOML schema ([`Sidecar`]), its ranges and checks;
//!   errors name file, line and key.
//! * [`npy`]: `.npy` and `.npz` arrays of any integer or float type as
//!   `f64` ([`NpyArray`], [`NpzArchive`]), with every size checked against
//!   the bytes present.
//! * [`taps`]: four-tap demodulation: phase, amplitude, range.
//! * [`reader`]: [`MeasuredRecording`]: the sidecar and its arrays as
//!   frames, and as a [`crate::recording::FrameSource`].
//! * [`error`]: [`MeasuredError`], which every function here returns; it
//!   converts into [`crate::CoreError::Measured`].
//!
//! ```no_run
//! use tofpipe_core::measured::MeasuredRecording;
//! let rec = MeasuredRecording::open("recording.toml".as_ref())?;
//! let frame = rec.frame(0)?;
//! let range = frame.channel("range")?;
//! # Ok::<(), tofpipe_core::CoreError>(())
//! ```

pub mod error;
pub mod npy;
pub mod reader;
pub mod sidecar;
pub mod taps;

pub use error::MeasuredError;
pub use npy::{Dtype, NpyArray, NpzArchive, parse_npy, read_npy};
pub use reader::{ArraySource, MEASURED_FRAME_INTERVAL_S, MeasuredRecording};
pub use sidecar::{DistanceKind, DistanceUnit, Inputs, Sidecar};
