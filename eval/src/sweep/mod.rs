//! `tofpipe sweep`: render, navigate and score every point of a grid of
//! profile and scene parameters.

use crate::error::{EvalError, Result};

/// `tofpipe sweep`'s arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct SweepCli {}

pub fn run(_cli: &SweepCli) -> Result<String> {
    Err(EvalError::input("sweep", "not built yet"))
}
