//! The score's plots (PNG, `plotters`).

use super::Score;
use crate::error::Result;
use crate::runformat::RunData;
use std::path::Path;
use tofpipe_core::dataset::Dataset;

/// Writes every plot of the score into `dir`.
pub fn write_all(_dir: &Path, _score: &Score, _ds: &Dataset, _run: &RunData) -> Result<()> {
    Ok(())
}
