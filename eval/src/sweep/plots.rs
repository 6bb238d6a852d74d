//! The sweep's plots: each metric against each parameter with more than
//! one value, `DIR/plots/PARAM/METRIC.png`, one line per combination of
//! the other parameters' values (those with more than one value), each
//! point marked.
//! A parameter whose values are all numbers is drawn on a linear axis,
//! any other one with its values evenly spaced in `--param` order.
//! Points that lack the metric (or where it is not finite) are left out.
//! Each PNG is drawn in memory and written atomically.

use super::grid::Grid;
use super::rows::Row;
use crate::error::{EvalError, Result};
use image::codecs::png::{CompressionType, FilterType};
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Plot size (px) without and with the legend panel.
const SIZE: (u32, u32) = (640, 420);
const LEGEND_W: u32 = 230;
/// More lines than this get no legend (the caption says how many).
const MAX_LEGEND: usize = 16;

/// A file name from a key or metric name: letters, digits, `.`, `_`, `-`.
pub fn file_name(name: &str) -> String {
    name.chars().map(|c| if c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-') { c } else { '_' }).collect()
}

/// The path of a plot under `dir`.
pub fn plot_path(dir: &Path, key: &str, metric: &str) -> PathBuf {
    dir.join(file_name(key)).join(format!("{}.png", file_name(metric)))
}

/// Writes every plot into `dir`; returns how many.
pub fn write_all(dir: &Path, grid: &Grid, rows: &[Row], metrics: &[String]) -> Result<usize> {
    if !crate::style::ensure_registered() {
        return Err(EvalError::Plot { path: dir.to_path_buf(), message: "the plots' font could not be registered".into() });
    }
    let mut n = 0;
    for (i, p) in grid.params.iter().enumerate().filter(|(_, p)| p.values.len() > 1) {
        let sub = dir.join(file_name(&p.key));
        std::fs::create_dir_all(&sub).map_err(|e| EvalError::io(&sub, e))?;
        for m in metrics {
            let path = plot_path(dir, &p.key, m);
            let png = draw(grid, i, rows, m).map_err(|message| EvalError::Plot { path: path.clone(), message })?;
            tofpipe_core::fsutil::write_atomic(&path, &png)?;
            n += 1;
        }
    }
    Ok(n)
}

/// One line of a plot.
struct Line {
    label: String,
    points: Vec<(f64, f64)>,
}

/// The lines of `metric` against parameter `i`.
fn lines(grid: &Grid, i: usize, rows: &[Row], metric: &str, xs: &[f64]) -> Vec<Line> {
    let others: Vec<usize> = (0..grid.params.len()).filter(|&j| j != i && grid.params[j].values.len() > 1).collect();
    let mut groups: BTreeMap<Vec<usize>, Vec<(f64, f64)>> = BTreeMap::new();
    for r in rows {
        let idx = grid.indices(r.point);
        let key: Vec<usize> = others.iter().map(|&j| idx[j]).collect();
        let entry = groups.entry(key).or_default();
        if let Some(&y) = r.metrics.get(metric).filter(|y| y.is_finite()) {
            entry.push((xs[idx[i]], y));
        }
    }
    groups
        .into_iter()
        .map(|(key, mut points)| {
            points.sort_by(|a, b| a.0.total_cmp(&b.0));
            let label = others
                .iter()
                .zip(&key)
                .map(|(&j, &v)| format!("{}={}", short_name(grid, j), grid.params[j].values[v]))
                .collect::<Vec<_>>()
                .join(", ");
            Line { label, points }
        })
        .collect()
}

/// Parameter `j`'s key in a legend: its shortest dotted suffix that no
/// other key of the grid ends with (`albedo` for `scene.defaults.albedo`).
pub fn short_name(grid: &Grid, j: usize) -> String {
    let key = &grid.params[j].key;
    let parts: Vec<&str> = key.split('.').collect();
    for n in 1..parts.len() {
        let suffix = parts[parts.len() - n..].join(".");
        let clash = grid.params.iter().enumerate().any(|(i, p)| i != j && (p.key == suffix || p.key.ends_with(&format!(".{suffix}"))));
        if !clash {
            return suffix;
        }
    }
    key.clone()
}

fn padded(lo: f64, hi: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-12 * lo.abs().max(1.0) {
        let d = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
        return (lo - d, hi + d);
    }
    let d = 0.06 * (hi - lo);
    (lo - d, hi + d)
}

/// Draws one plot; the PNG's bytes.
fn draw(grid: &Grid, i: usize, rows: &[Row], metric: &str) -> std::result::Result<Vec<u8>, String> {
    let p = &grid.params[i];
    let numeric = p.numeric();
    let xs: Vec<f64> = numeric.clone().unwrap_or_else(|| (0..p.values.len()).map(|v| v as f64).collect());
    let lines = lines(grid, i, rows, metric, &xs);
    let legend = lines.len() > 1 && lines.len() <= MAX_LEGEND;
    let (w, h) = (SIZE.0 + if legend { LEGEND_W } else { 0 }, SIZE.1);
    let (x0, x1) = match &numeric {
        Some(v) => padded(v.iter().copied().fold(f64::INFINITY, f64::min), v.iter().copied().fold(f64::NEG_INFINITY, f64::max)),
        None => (-0.5, p.values.len() as f64 - 0.5),
    };
    let ys = lines.iter().flat_map(|l| l.points.iter().map(|q| q.1));
    let (ylo, yhi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| (a.min(y), b.max(y)));
    let (y0, y1) = padded(ylo, yhi);
    let mut buf = vec![0u8; (w * h * 3) as usize];
    {
        let err = |e: &dyn std::fmt::Display| e.to_string();
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let (plot, side) = root.split_horizontally(SIZE.0);
        let font = crate::style::FAMILY;
        let caption = if lines.len() > MAX_LEGEND {
            format!("{metric} ({} lines: the other parameters)", lines.len())
        } else if lines.iter().all(|l| l.points.is_empty()) {
            format!("{metric} (no point has it)")
        } else {
            metric.to_string()
        };
        let mut chart = ChartBuilder::on(&plot)
            .caption(caption, (font, 17))
            .margin(12)
            .x_label_area_size(42)
            .y_label_area_size(64)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| err(&e))?;
        let labels = p.values.clone();
        let categorical = numeric.is_none();
        let x_fmt = move |x: &f64| -> String {
            if !categorical {
                return format!("{}", (x * 1e9).round() / 1e9);
            }
            let r = x.round();
            if (x - r).abs() < 1e-6 && r >= 0.0 && (r as usize) < labels.len() { labels[r as usize].clone() } else { String::new() }
        };
        let mut mesh = chart.configure_mesh();
        mesh.x_desc(p.key.as_str())
            .y_desc(metric)
            .label_style((font, 12))
            .axis_desc_style((font, 13))
            .light_line_style(RGBColor(238, 238, 238))
            .x_label_formatter(&x_fmt);
        if categorical {
            mesh.x_labels(4 * p.values.len() + 1);
        }
        mesh.draw().map_err(|e| err(&e))?;
        // Earlier lines wider, so that lines on top of each other show.
        let n = lines.len();
        let widen = |k: usize| if (2..=MAX_LEGEND).contains(&n) { ((n - 1 - k) * 6 / (n - 1)) as u32 } else { 0 };
        for (k, l) in lines.iter().enumerate() {
            let c = crate::style::PALETTE[k % crate::style::PALETTE.len()];
            chart.draw_series(LineSeries::new(l.points.clone(), c.stroke_width(2 + widen(k)))).map_err(|e| err(&e))?;
            chart.draw_series(l.points.iter().map(|&q| Circle::new(q, 3 + widen(k) / 2, c.filled()))).map_err(|e| err(&e))?;
        }
        if legend {
            for (k, l) in lines.iter().enumerate() {
                let c = crate::style::PALETTE[k % crate::style::PALETTE.len()];
                let y = 40 + 20 * k as i32;
                side.draw(&PathElement::new(vec![(4, y), (26, y)], c.stroke_width(2 + widen(k)))).map_err(|e| err(&e))?;
                side.draw(&Circle::new((15, y), 3 + widen(k) / 2, c.filled())).map_err(|e| err(&e))?;
                side.draw(&Text::new(l.label.clone(), (32, y - 7), (font, 12).into_font())).map_err(|e| err(&e))?;
            }
        }
        root.present().map_err(|e| err(&e))?;
    }
    let mut png = Vec::new();
    let encoder = image::codecs::png::PngEncoder::new_with_quality(&mut png, CompressionType::Best, FilterType::Adaptive);
    image::ImageEncoder::write_image(encoder, &buf, w, h, image::ExtendedColorType::Rgb8).map_err(|e| e.to_string())?;
    Ok(png)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::grid::Param;

    #[test]
    fn legend_names_are_the_shortest_unique_suffixes() {
        let keys = ["sensor.psf.tail.weight", "sensor.psf.core.weight", "scene.defaults.albedo", "modulation_hz"];
        let grid = Grid::new(keys.iter().map(|k| Param::parse(&format!("{k}=1,2")).unwrap()).collect()).unwrap();
        let names: Vec<String> = (0..4).map(|j| short_name(&grid, j)).collect();
        assert_eq!(names, ["tail.weight", "core.weight", "albedo", "modulation_hz"]);
        assert_eq!(file_name("a/b c.png"), "a_b_c.png");
    }
}
