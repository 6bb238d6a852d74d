//! The evaluator behind the `tofpipe` command: navigation runs scored
//! against the simulator's truth (`score`), the run format navigators
//! write (`runformat`, `schema`), scenarios run end to end (`pipeline`),
//! and the subcommands' implementations.

pub mod bench;
pub mod calibrate;
pub mod calibrate_planes;
pub mod crosscheck;
pub mod demo;
pub mod diagnose;
pub mod error;
pub mod fit_cmd;
pub mod interrupt;
pub mod limits;
pub mod map_cmd;
pub mod navigate;
pub mod navigator;
pub mod pipeline;
pub mod regress;
pub mod report;
pub mod ring;
pub mod runformat;
pub mod schema;
pub mod score;
pub mod style;
pub mod sweep;
