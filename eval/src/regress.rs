//! `tofpipe regress`: named scenarios scored against their baselines.

use crate::error::{EvalError, Result};

/// `tofpipe regress`'s arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct RegressCli {}

pub fn run(_cli: &RegressCli) -> Result<String> {
    Err(EvalError::input("regress", "not built yet"))
}
