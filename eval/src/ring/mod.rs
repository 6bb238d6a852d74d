//! The laser-ring profiler in the evaluator: `tofpipe profile` (the
//! laser-ring paper's reconstruction over a ring dataset) and the scoring
//! of its run against the dataset's truth (`tofpipe score` on a ring
//! dataset).

pub mod plots;
pub mod profile;
pub mod run;
pub mod score;

use crate::error::{EvalError, Result};
use std::path::Path;
use tofpipe_core::ring::dataset::RingDataset;

/// Whether `dir/dataset.json` says it is a ring dataset (its `format`),
/// without validating the rest.
pub fn is_ring_dataset(dir: &Path) -> bool {
    #[derive(serde::Deserialize)]
    struct Head {
        format: String,
    }
    std::fs::read_to_string(dir.join("dataset.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<Head>(&t).ok())
        .is_some_and(|h| h.format == tofpipe_core::ring::dataset::FORMAT)
}

/// `tofpipe score` on a ring dataset: scores the profile run `run` and
/// writes `out/score.json`, `out/score.md`, `out/plots/*.png`; returns the
/// markdown.
pub fn score_dirs(data: &Path, run: &Path, out: &Path) -> Result<(score::RingScore, String)> {
    let ds = RingDataset::open(data)?;
    let (cs, defs) = profile::read_run(run)?;
    if cs.frames.len() != ds.len() {
        return Err(EvalError::run(
            run.join("cross_sections.json"),
            format!("{} frames, but the dataset {} has {}: a run of another dataset?", cs.frames.len(), data.display(), ds.len()),
        ));
    }
    let s = score::score(&ds, &cs, &defs);
    let md = score::markdown(&s);
    let plots = out.join("plots");
    std::fs::create_dir_all(&plots).map_err(|e| EvalError::io(&plots, e))?;
    tofpipe_core::fsutil::write_json_atomic(&out.join("score.json"), &s)?;
    tofpipe_core::fsutil::write_atomic(&out.join("score.md"), md.as_bytes())?;
    plots::error_by_distance(&plots.join("error_by_distance.png"), &s)?;
    plots::size(&plots.join("size.png"), &s)?;
    Ok((s, md))
}
