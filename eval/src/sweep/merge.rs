//! `tofpipe sweep merge PART... --out DIR`: one `sweep.csv` and the plots
//! from the folders the shards of a sweep ran in.
//!
//! Every part must be a sweep folder of the same grid (`sweep.json`); the
//! complete points of all parts together must hold every point of the
//! grid exactly once. Otherwise the merge names what is wrong (a part of
//! another grid, a point in two parts, the points missing and which shard
//! they belong to) and writes nothing. `DIR` gets `sweep.json` (the grid
//! and the parts), `sweep.csv` and `plots/`, the same as an unsharded
//! sweep of the grid writes; it may be the folder the parts are in.

use super::manifest::{Kind, Manifest};
use super::rows::{self, Row};
use super::shard::Shard;
use crate::error::{EvalError, Result};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Lists at most this many points in an error.
const LIST_MAX: usize = 8;

/// What a merge wrote.
#[derive(Debug, Clone)]
pub struct MergeSummary {
    pub parts: usize,
    pub points: usize,
    pub metrics: usize,
    /// Plots written (`None`: not asked for).
    pub plots: Option<usize>,
    pub csv: PathBuf,
}

/// The complete points in a part's `points/` folder, by point.
fn complete_points(part: &Path, grid: &super::grid::Grid) -> Result<BTreeMap<usize, Row>> {
    let dir = part.join(rows::POINTS_DIR);
    let mut out = BTreeMap::new();
    let entries = match std::fs::read_dir(&dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(out),
        Err(e) => return Err(EvalError::io(&dir, e)),
    };
    for e in entries.flatten() {
        let name = e.file_name();
        let Some(k) = name.to_str().and_then(|n| n.parse::<usize>().ok()).filter(|&k| k < grid.len()) else { continue };
        if let Some(row) = rows::read_result(&e.path(), grid, k) {
            out.insert(k, row);
        }
    }
    Ok(out)
}

/// Merges `parts` into `out` (module docs), with the plots if `plots`.
pub fn merge(parts: &[PathBuf], out: &Path, plots: bool) -> Result<MergeSummary> {
    if parts.is_empty() {
        return Err(EvalError::input("sweep merge", "give the sweep folders to merge"));
    }
    let mut seen: Vec<(PathBuf, &PathBuf)> = Vec::new();
    let mut manifests = Vec::new();
    for p in parts {
        let canon = p.canonicalize().map_err(|e| EvalError::io(p, e))?;
        if let Some((_, q)) = seen.iter().find(|(c, _)| *c == canon) {
            return Err(EvalError::input(
                format!("sweep merge {}", p.display()),
                format!("is given twice (also as {}): give each part once", q.display()),
            ));
        }
        seen.push((canon, p));
        let m = Manifest::load(p)?.ok_or_else(|| {
            EvalError::input(
                p.display().to_string(),
                format!("is not a sweep folder (no {}): give the --out folders of the shards", super::manifest::FILE),
            )
        })?;
        if m.kind == Kind::Merge {
            return Err(EvalError::input(p.display().to_string(), "is a merged sweep: give the folders the shards ran in"));
        }
        manifests.push(m);
    }
    let first = &manifests[0];
    for (p, m) in parts.iter().zip(&manifests).skip(1) {
        let diff = first.grid.differences(&m.grid, &parts[0].display().to_string(), &p.display().to_string());
        if !diff.is_empty() {
            return Err(EvalError::input(
                format!("sweep merge {}", p.display()),
                format!("is of another grid than {}:\n  {}", parts[0].display(), diff.join("\n  ")),
            ));
        }
    }
    let grid = first.grid.grid()?;
    let mut owner: BTreeMap<usize, usize> = BTreeMap::new();
    let mut table: BTreeMap<usize, Row> = BTreeMap::new();
    for (i, p) in parts.iter().enumerate() {
        for (k, row) in complete_points(p, &grid)? {
            if let Some(&j) = owner.get(&k) {
                return Err(EvalError::input(
                    "sweep merge",
                    format!(
                        "point {k} ({}) is in both {} and {}: each point must come from exactly one part (two runs of the same shard?)",
                        grid.describe(k),
                        parts[j].display(),
                        p.display()
                    ),
                ));
            }
            owner.insert(k, i);
            table.insert(k, row);
        }
    }
    let missing: Vec<usize> = (0..grid.len()).filter(|k| !table.contains_key(k)).collect();
    if !missing.is_empty() {
        let mut lines = Vec::new();
        for &k in missing.iter().take(LIST_MAX) {
            let whose = parts.iter().zip(&manifests).find(|(_, m)| m.shard.is_none_or(|s| s.contains(k)));
            let hint = match (whose, first.shard) {
                (Some((p, _)), _) => format!("not complete in {}: rerun its sweep command, it resumes", p.display()),
                (None, Some(s)) => format!("of shard {}, which is not among the parts", Shard::of(k, s.count)),
                (None, None) => "in no part".into(),
            };
            lines.push(format!("point {k} ({}): {hint}", grid.describe(k)));
        }
        if missing.len() > LIST_MAX {
            lines.push(format!("and {} more", missing.len() - LIST_MAX));
        }
        return Err(EvalError::input(
            "sweep merge",
            format!("{} of the grid's {} points are missing:\n  {}", missing.len(), grid.len(), lines.join("\n  ")),
        ));
    }
    check_out(out, first)?;
    let rows: Vec<Row> = table.into_values().collect();
    std::fs::create_dir_all(out).map_err(|e| EvalError::io(out, e))?;
    let csv = rows::write_csv(out, &grid, &rows)?;
    let metrics = rows::metric_names(&rows);
    let plots = if plots { Some(super::plots::write_all(&out.join("plots"), &grid, &rows, &metrics)?) } else { None };
    let mut m = Manifest::new(Kind::Merge, first.grid.clone(), None);
    m.parts = parts.iter().map(|p| p.display().to_string()).collect();
    m.save(out)?;
    Ok(MergeSummary { parts: parts.len(), points: rows.len(), metrics: metrics.len(), plots, csv })
}

/// `out` may take the merge: new, or without sweep files, or a merge of
/// the same grid (replaced).
fn check_out(out: &Path, first: &Manifest) -> Result<()> {
    let what = format!("--out {}", out.display());
    if out.exists() && !out.is_dir() {
        return Err(EvalError::input(what, "is a file, not a folder"));
    }
    match Manifest::load(out)? {
        Some(m) if m.kind == Kind::Run => {
            Err(EvalError::input(what, "is a folder points were run in: merge into another folder (e.g. the one that holds the parts)"))
        }
        Some(m) => {
            let diff = m.grid.differences(&first.grid, "the folder", "the parts");
            if diff.is_empty() {
                Ok(())
            } else {
                Err(EvalError::input(what, format!("holds the merge of another grid:\n  {}\nmerge into another folder", diff.join("\n  "))))
            }
        }
        None => {
            for name in [rows::CSV_FILE, "plots"] {
                if out.join(name).exists() {
                    return Err(EvalError::input(
                        what,
                        format!("holds {name} but no {}: not replacing what is not a sweep's", super::manifest::FILE),
                    ));
                }
            }
            Ok(())
        }
    }
}
