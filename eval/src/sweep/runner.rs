//! Running the points of a sweep into its folder, resuming what an
//! earlier run left.
//!
//! ```text
//! DIR/sweep.json                the grid and the shard (manifest)
//! DIR/points/NNNNNN/            point NNNNNN: a scenario folder
//!     NAME.toml, data/, run/,   (crate::pipeline), data/frames removed
//!     score.json, score.md,     unless --keep-data
//!     result.toml               written last: the point is complete
//! DIR/sweep.csv                 every point of the shard (rows::)
//! DIR/plots/PARAM/METRIC.png    unsharded sweeps (plots::)
//! ```
//!
//! A rerun with the same grid skips the complete points and runs the rest
//! from scratch (a point folder without its result file is removed
//! first). A point that fails stops the sweep (the points in flight
//! finish); an interrupt stops it between frames. Either way the complete
//! points are kept and `sweep.csv` is written only once every point of
//! the shard is complete.

use super::grid::Grid;
use super::manifest::{Kind, Manifest};
use super::rows::{self, Row};
use super::shard::Shard;
use crate::error::{EvalError, Result};
use crate::navigator::Navigator;
use crate::pipeline::Scenario;
use crate::score::ScoreSettings;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// The lock file that keeps a second sweep out of the folder.
const LOCK_FILE: &str = ".sweep.lock";

/// A validated sweep, ready to run.
pub struct Sweep {
    pub grid: Grid,
    pub manifest: Manifest,
    /// Scene, camera, seed, frames, map; the points add their overrides.
    pub base: Scenario,
    pub navigator: Navigator,
}

/// How to run it.
pub struct RunOptions {
    pub out: PathBuf,
    /// Points in flight at once.
    pub jobs: usize,
    /// Keep each point's `data/frames`.
    pub keep_data: bool,
    /// Write the plots (an unsharded sweep).
    pub plots: bool,
    pub cancel: Arc<AtomicBool>,
}

/// What a run did.
#[derive(Debug, Clone)]
pub struct Summary {
    /// Points of the shard (of the grid when unsharded).
    pub points: usize,
    /// Complete before this run.
    pub skipped: usize,
    /// Run now.
    pub ran: usize,
    pub seconds: f64,
    /// The table and the number of metric columns.
    pub csv: PathBuf,
    pub metrics: usize,
    /// Plots written (`None`: none asked for, or a shard: plotted after
    /// merging).
    pub plots: Option<usize>,
}

/// How a run ended.
#[derive(Debug, Clone)]
pub enum Outcome {
    Done(Summary),
    /// Stopped by a signal: `done` of `total` points are complete.
    Interrupted {
        done: usize,
        total: usize,
    },
}

impl Sweep {
    /// The shard's points.
    pub fn points(&self) -> Vec<usize> {
        match self.manifest.shard {
            Some(s) => s.points(self.grid.len()).collect(),
            None => (0..self.grid.len()).collect(),
        }
    }

    /// Runs every point of the shard that is not complete, then writes
    /// `sweep.csv` and (unsharded) the plots.
    pub fn run(&self, opts: &RunOptions) -> Result<Outcome> {
        let out = &opts.out;
        let _lock = prepare(out, &self.manifest)?;
        let points = self.points();
        let pending: Vec<usize> =
            points.iter().copied().filter(|&k| rows::read_result(&rows::point_dir(out, k), &self.grid, k).is_none()).collect();
        let skipped = points.len() - pending.len();
        let t0 = Instant::now();
        if !pending.is_empty() {
            let csv = out.join(rows::CSV_FILE);
            if csv.exists() {
                std::fs::remove_file(&csv).map_err(|e| EvalError::io(&csv, e))?;
            }
            let shard = self.manifest.shard.map(|s| format!(" (shard {s})")).unwrap_or_default();
            eprintln!(
                "sweep{shard}: {} of the grid's {} points ({}), {skipped} complete before, running {} with {} job(s) into {}",
                points.len(),
                self.grid.len(),
                self.grid.shape(),
                pending.len(),
                opts.jobs.min(pending.len()),
                out.display()
            );
            if let Some((k, e)) = self.run_points(&pending, skipped, points.len(), opts) {
                return Err(EvalError::input(
                    format!("sweep point {k} ({})", self.grid.describe(k)),
                    format!("{e}\nthe complete points are kept: rerun the same command to resume"),
                ));
            }
            if opts.cancel.load(Ordering::SeqCst) {
                let done = points.iter().filter(|&&k| rows::read_result(&rows::point_dir(out, k), &self.grid, k).is_some()).count();
                return Ok(Outcome::Interrupted { done, total: points.len() });
            }
        }
        let seconds = t0.elapsed().as_secs_f64();
        let mut table: Vec<Row> = Vec::with_capacity(points.len());
        for &k in &points {
            let row = rows::read_result(&rows::point_dir(out, k), &self.grid, k).ok_or_else(|| {
                EvalError::input(
                    format!("sweep point {k} ({})", self.grid.describe(k)),
                    format!("its result file {} is missing after the run", rows::point_dir(out, k).join(rows::RESULT_FILE).display()),
                )
            })?;
            table.push(row);
        }
        let csv = rows::write_csv(out, &self.grid, &table)?;
        let metrics = rows::metric_names(&table);
        let plots = match self.manifest.shard {
            Some(s) if s.count > 1 => None,
            _ if !opts.plots => None,
            _ => Some(super::plots::write_all(&out.join("plots"), &self.grid, &table, &metrics)?),
        };
        Ok(Outcome::Done(Summary { points: points.len(), skipped, ran: pending.len(), seconds, csv, metrics: metrics.len(), plots }))
    }

    /// Runs `pending` with `opts.jobs` workers; the first failure, if any.
    fn run_points(&self, pending: &[usize], skipped: usize, total: usize, opts: &RunOptions) -> Option<(usize, EvalError)> {
        let bar = ProgressBar::new(total as u64);
        bar.set_style(
            ProgressStyle::with_template("sweep [{bar:40}] {pos}/{len} points, {elapsed} elapsed, eta {eta}")
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> "),
        );
        bar.set_position(skipped as u64);
        bar.reset_eta();
        let log = bar.is_hidden();
        let next = AtomicUsize::new(0);
        let stop = AtomicBool::new(false);
        let failed: Mutex<Option<(usize, EvalError)>> = Mutex::new(None);
        std::thread::scope(|s| {
            for _ in 0..opts.jobs.clamp(1, pending.len().max(1)) {
                s.spawn(|| {
                    loop {
                        if stop.load(Ordering::SeqCst) || opts.cancel.load(Ordering::SeqCst) {
                            break;
                        }
                        let i = next.fetch_add(1, Ordering::SeqCst);
                        let Some(&k) = pending.get(i) else { break };
                        let t = Instant::now();
                        match self.run_point(k, opts) {
                            Ok(()) => {
                                bar.inc(1);
                                if log {
                                    eprintln!(
                                        "sweep: point {k} done ({}) in {:.1} s [{}/{total}]",
                                        self.grid.describe(k),
                                        t.elapsed().as_secs_f64(),
                                        bar.position()
                                    );
                                }
                            }
                            Err(_) if opts.cancel.load(Ordering::SeqCst) => break,
                            Err(e) => {
                                stop.store(true, Ordering::SeqCst);
                                let mut f = failed.lock().unwrap_or_else(|p| p.into_inner());
                                f.get_or_insert((k, e));
                                break;
                            }
                        }
                    }
                });
            }
        });
        bar.finish_and_clear();
        failed.into_inner().unwrap_or_else(|p| p.into_inner())
    }

    /// Point `k` from scratch into its folder; the result file last.
    fn run_point(&self, k: usize, opts: &RunOptions) -> Result<()> {
        let dir = rows::point_dir(&opts.out, k);
        if dir.exists() {
            std::fs::remove_dir_all(&dir).map_err(|e| EvalError::io(&dir, e))?;
        }
        let scenario = self.grid.scenario(&self.base, k);
        let score = scenario.run(&self.navigator, &dir, &ScoreSettings::default(), Some(opts.cancel.clone()))?;
        if !opts.keep_data {
            let frames = dir.join("data").join("frames");
            if frames.exists() {
                std::fs::remove_dir_all(&frames).map_err(|e| EvalError::io(&frames, e))?;
            }
        }
        rows::write_result(&dir, &self.grid, k, &score.metrics())
    }
}

/// Makes `out` this sweep's folder: a new or empty folder gets the
/// manifest; a folder with a manifest must be of the same grid and shard.
/// Returns the lock, held while the sweep runs.
fn prepare(out: &Path, manifest: &Manifest) -> Result<std::fs::File> {
    if out.exists() && !out.is_dir() {
        return Err(EvalError::input(format!("--out {}", out.display()), "is a file, not a folder"));
    }
    let existing = Manifest::load(out)?;
    let lock = |out: &Path| -> Result<std::fs::File> {
        let path = out.join(LOCK_FILE);
        let f = std::fs::OpenOptions::new().create(true).truncate(false).write(true).open(&path).map_err(|e| EvalError::io(&path, e))?;
        match f.try_lock() {
            Ok(()) => Ok(f),
            Err(std::fs::TryLockError::WouldBlock) => Err(EvalError::input(
                format!("--out {}", out.display()),
                "another tofpipe sweep is running in this folder (it holds .sweep.lock)",
            )),
            Err(std::fs::TryLockError::Error(e)) => Err(EvalError::io(&path, e)),
        }
    };
    match existing {
        Some(m) => {
            let what = format!("--out {}", out.display());
            if m.kind == Kind::Merge {
                return Err(EvalError::input(what, "holds a merged sweep (tofpipe sweep merge): run a sweep into another folder"));
            }
            let diff = m.grid.differences(&manifest.grid, "the folder", "this run");
            if !diff.is_empty() {
                return Err(EvalError::input(
                    what,
                    format!(
                        "holds a sweep of another grid; a rerun into the same folder must be of the same grid:\n  {}\nrun into another --out, or remove this folder to start over",
                        diff.join("\n  ")
                    ),
                ));
            }
            if m.shard != manifest.shard {
                let s = |s: Option<Shard>| s.map(|s| format!("shard {s}")).unwrap_or_else(|| "the whole grid".into());
                return Err(EvalError::input(
                    what,
                    format!("holds {} of this grid, and this run is of {}: give each shard its own --out", s(m.shard), s(manifest.shard)),
                ));
            }
            lock(out)
        }
        None => {
            if out.is_dir() {
                let names: Vec<String> = std::fs::read_dir(out)
                    .map_err(|e| EvalError::io(out, e))?
                    .flatten()
                    .map(|e| e.file_name().to_string_lossy().into_owned())
                    .collect();
                if !names.is_empty() {
                    let mut names = names;
                    names.sort();
                    let more = if names.len() > 5 { format!(" and {} more", names.len() - 5) } else { String::new() };
                    names.truncate(5);
                    return Err(EvalError::input(
                        format!("--out {}", out.display()),
                        format!(
                            "is not a sweep folder (no {}) and not empty (holds {}{more}): give a new or empty folder",
                            super::manifest::FILE,
                            names.join(", ")
                        ),
                    ));
                }
            }
            std::fs::create_dir_all(out).map_err(|e| EvalError::io(out, e))?;
            let f = lock(out)?;
            manifest.save(out)?;
            Ok(f)
        }
    }
}
