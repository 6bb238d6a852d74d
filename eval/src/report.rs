//! `tofpipe report --dir DIR`: one self-contained `DIR/report.html` of a
//! score folder.

use crate::error::{EvalError, Result};
use std::path::PathBuf;

/// `tofpipe report`'s arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct ReportCli {
    /// A score folder (`tofpipe score --out`, a demo or a scenario folder): holds score.json.
    #[arg(long)]
    pub dir: PathBuf,
}

pub fn run(cli: &ReportCli) -> Result<String> {
    Err(EvalError::input(cli.dir.display().to_string(), "report: not built yet"))
}
