//! The laser-ring profiler's sensor (the laser-ring paper sections 2-3):
//! an omnidirectional camera ([`tofpipe_core::ring::camera`]) on the
//! robot's axis and a laser sheet across the pipe at the baseline distance,
//! rendered into `laser` and `texture` channels with per-pixel truth and the
//! true cross-section of every frame.
