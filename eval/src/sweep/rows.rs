//! A point's result file and the rows of `sweep.csv`.
//!
//! `DIR/points/NNNNNN/result.toml` is the last file a point writes
//! (atomically): a point folder is complete exactly when it holds a result
//! file of its grid point. It holds the point's values and its metrics
//! ([`crate::score::Score::metrics`]); TOML keeps every `f64` exactly
//! (and `nan`, `inf`), so `sweep.csv` reads the same whether a point was
//! run now, before an interruption, or on another machine.
//!
//! `sweep.csv`: a header `point`, one column per parameter (in `--param`
//! order, named by its key), one per metric (the union over the points'
//! metrics, sorted by name); one row per point in point order. A cell of a
//! metric that a point lacks is empty; numbers are written in Rust's
//! shortest form that reads back to the same `f64` (`0.1`, `1`, `NaN`).

use super::grid::Grid;
use crate::error::{EvalError, Result};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The file that marks a point complete.
pub const RESULT_FILE: &str = "result.toml";
/// `format` of a result file.
pub const RESULT_FORMAT: &str = "tofpipe-sweep-point";
/// Its version.
pub const RESULT_VERSION: u32 = 1;
/// The folder of the points in a sweep folder.
pub const POINTS_DIR: &str = "points";
/// The table's file name.
pub const CSV_FILE: &str = "sweep.csv";

/// `points/NNNNNN` of point `k` under `root`.
pub fn point_dir(root: &Path, k: usize) -> PathBuf {
    root.join(POINTS_DIR).join(format!("{k:06}"))
}

/// One point's results.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ResultFile {
    format: String,
    version: u32,
    point: usize,
    /// Parameter key -> value.
    params: BTreeMap<String, String>,
    metrics: BTreeMap<String, f64>,
}

/// A row of `sweep.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub point: usize,
    /// One per parameter, in `--param` order.
    pub values: Vec<String>,
    pub metrics: BTreeMap<String, f64>,
}

/// Writes point `k`'s result file into its folder `dir` (atomically).
pub fn write_result(dir: &Path, grid: &Grid, k: usize, metrics: &BTreeMap<String, f64>) -> Result<()> {
    let r = ResultFile {
        format: RESULT_FORMAT.into(),
        version: RESULT_VERSION,
        point: k,
        params: grid.params.iter().zip(grid.values(k)).map(|(p, v)| (p.key.clone(), v.to_string())).collect(),
        metrics: metrics.clone(),
    };
    let path = dir.join(RESULT_FILE);
    let mut text = format!("# tofpipe sweep point {k} ({}); written last: the point is complete\n", grid.describe(k));
    text += &toml::to_string(&r).map_err(|e| EvalError::input(path.display().to_string(), e.to_string()))?;
    if !text.ends_with('\n') {
        text.push('\n');
    }
    tofpipe_core::fsutil::write_atomic(&path, text.as_bytes())?;
    Ok(())
}

/// Point `k`'s row from its folder `dir`, if the folder is complete: its
/// result file reads and is of point `k` of `grid`. `None` otherwise
/// (missing, half a folder, another grid's point).
pub fn read_result(dir: &Path, grid: &Grid, k: usize) -> Option<Row> {
    let text = std::fs::read_to_string(dir.join(RESULT_FILE)).ok()?;
    let r: ResultFile = toml::from_str(&text).ok()?;
    let values: Vec<String> = grid.values(k).into_iter().map(String::from).collect();
    let same = r.format == RESULT_FORMAT
        && r.version == RESULT_VERSION
        && r.point == k
        && r.params.len() == grid.params.len()
        && grid.params.iter().zip(&values).all(|(p, v)| r.params.get(&p.key) == Some(v));
    same.then_some(Row { point: k, values, metrics: r.metrics })
}

/// The union of the rows' metric names, sorted.
pub fn metric_names(rows: &[Row]) -> Vec<String> {
    rows.iter().flat_map(|r| r.metrics.keys().cloned()).collect::<BTreeSet<_>>().into_iter().collect()
}

/// A metric's cell.
pub fn cell(v: f64) -> String {
    format!("{v}")
}

/// The bytes of `sweep.csv` (module docs); `rows` in point order.
pub fn csv_bytes(grid: &Grid, rows: &[Row]) -> Result<Vec<u8>> {
    let names = metric_names(rows);
    let mut w = csv::WriterBuilder::new().terminator(csv::Terminator::Any(b'\n')).from_writer(Vec::new());
    let err = |e: csv::Error| EvalError::input(CSV_FILE, e.to_string());
    let header = std::iter::once("point").chain(grid.params.iter().map(|p| p.key.as_str())).chain(names.iter().map(String::as_str));
    w.write_record(header).map_err(err)?;
    for r in rows {
        let mut rec = vec![r.point.to_string()];
        rec.extend(r.values.iter().cloned());
        rec.extend(names.iter().map(|n| r.metrics.get(n).map(|&v| cell(v)).unwrap_or_default()));
        w.write_record(&rec).map_err(err)?;
    }
    w.into_inner().map_err(|e| EvalError::input(CSV_FILE, e.to_string()))
}

/// Writes `dir/sweep.csv` atomically.
pub fn write_csv(dir: &Path, grid: &Grid, rows: &[Row]) -> Result<PathBuf> {
    let path = dir.join(CSV_FILE);
    tofpipe_core::fsutil::write_atomic(&path, &csv_bytes(grid, rows)?)?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::grid::Param;

    #[test]
    fn result_file_keeps_every_value_and_marks_its_point() {
        let grid = Grid::new(vec![Param::parse("a=1,2").unwrap(), Param::parse("scene.b=x,y").unwrap()]).unwrap();
        let tmp = tempfile::tempdir().unwrap();
        let mut metrics = BTreeMap::new();
        let mut x = 0.1f64;
        for i in 0..200 {
            x = (x * 3.7 + 0.123).fract() * 10f64.powi(i % 9 - 4);
            metrics.insert(format!("m{i:03}"), x);
        }
        metrics.insert("nan".into(), f64::NAN);
        metrics.insert("inf".into(), f64::INFINITY);
        metrics.insert("third".into(), 1.0 / 3.0);
        write_result(tmp.path(), &grid, 2, &metrics).unwrap();
        let row = read_result(tmp.path(), &grid, 2).unwrap();
        assert_eq!(row.values, ["2", "x"]);
        for (k, v) in &metrics {
            assert!(row.metrics[k].to_bits() == v.to_bits() || v.is_nan() && row.metrics[k].is_nan(), "{k}: {v} != {}", row.metrics[k]);
        }
        // Another point's or a broken file does not count.
        assert!(read_result(tmp.path(), &grid, 3).is_none());
        std::fs::write(tmp.path().join(RESULT_FILE), "point = 2\n").unwrap();
        assert!(read_result(tmp.path(), &grid, 2).is_none());
    }

    #[test]
    fn csv_has_the_union_of_metrics_and_empty_cells() {
        let grid = Grid::new(vec![Param::parse("a=[1,2],3").unwrap()]).unwrap();
        let rows = vec![
            Row { point: 0, values: vec!["[1,2]".into()], metrics: [("z".to_string(), 0.5), ("b".to_string(), 1.0)].into() },
            Row { point: 1, values: vec!["3".into()], metrics: [("c".to_string(), f64::NAN)].into() },
        ];
        let text = String::from_utf8(csv_bytes(&grid, &rows).unwrap()).unwrap();
        assert_eq!(text, "point,a,b,c,z\n0,\"[1,2]\",1,,0.5\n1,3,,NaN,\n");
    }
}
