//! The plots of a profile score: the error against distance from the
//! viewpoint (the laser-ring paper's Fig. 14) and the fitted size of every
//! frame against the truth.

use super::score::RingScore;
use crate::error::{EvalError, Result};
use plotters::prelude::*;
use std::path::Path;

const WIDTH: u32 = 800;
const HEIGHT: u32 = 480;

/// (odometry, size) points of one series.
type Points = Vec<(f64, f64)>;

type DrawResult = std::result::Result<(), Box<dyn std::error::Error>>;

fn png(path: &Path, draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>) -> DrawResult) -> Result<()> {
    use image::ImageEncoder;
    let plot_err = |m: String| EvalError::Plot { path: path.to_path_buf(), message: m };
    if !crate::style::ensure_registered() {
        return Err(plot_err("the plot font could not be registered".into()));
    }
    let mut buf = vec![0u8; (WIDTH * HEIGHT * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_err(e.to_string()))?;
        draw(&root).map_err(|e| plot_err(e.to_string()))?;
        root.present().map_err(|e| plot_err(e.to_string()))?;
    }
    let mut out = Vec::new();
    image::codecs::png::PngEncoder::new(&mut out)
        .write_image(&buf, WIDTH, HEIGHT, image::ExtendedColorType::Rgb8)
        .map_err(|e| plot_err(format!("PNG encoding: {e}")))?;
    tofpipe_core::fsutil::write_atomic(path, &out)?;
    Ok(())
}

/// `error_by_distance.png`: mean and largest point error per distance bin.
pub fn error_by_distance(path: &Path, s: &RingScore) -> Result<()> {
    png(path, |root| {
        let bins = &s.by_distance;
        let x0 = bins.first().map(|b| b.distance_m).unwrap_or(0.0) - 0.02;
        let x1 = bins.last().map(|b| b.distance_m).unwrap_or(1.0) + 0.02;
        let ymax = bins.iter().map(|b| b.max_error_m * 1e3).fold(1.0, f64::max) * 1.1;
        let mut chart = ChartBuilder::on(root)
            .caption(format!("{}: error against distance from the viewpoint", s.scene), (crate::style::FAMILY, 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(x0..x1, 0.0..ymax)?;
        chart.configure_mesh().x_desc("distance from the viewpoint (m)").y_desc("point error (mm)").draw()?;
        let c0 = crate::style::PALETTE[0];
        let c1 = crate::style::PALETTE[3];
        chart
            .draw_series(LineSeries::new(bins.iter().map(|b| (b.distance_m, b.mean_error_m * 1e3)), c0.stroke_width(2)))?
            .label("mean")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c0.stroke_width(2)));
        chart
            .draw_series(LineSeries::new(bins.iter().map(|b| (b.distance_m, b.max_error_m * 1e3)), c1.stroke_width(2)))?
            .label("largest")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c1.stroke_width(2)));
        chart.configure_series_labels().border_style(BLACK).background_style(WHITE).draw()?;
        Ok(())
    })
}

/// `size.png`: the fitted width and height (ducts) or diameter (round
/// pipes) of every frame against odometry, truth dashed.
pub fn size(path: &Path, s: &RingScore) -> Result<()> {
    png(path, |root| {
        let f = &s.per_frame;
        let series: Vec<(&str, Points, Points)> = vec![
            (
                "width",
                f.iter().filter_map(|x| Some((x.odometry_m, x.width_m? * 1e3))).collect(),
                f.iter().filter_map(|x| Some((x.odometry_m, x.true_width_m? * 1e3))).collect(),
            ),
            (
                "height",
                f.iter().filter_map(|x| Some((x.odometry_m, x.height_m? * 1e3))).collect(),
                f.iter().filter_map(|x| Some((x.odometry_m, x.true_height_m? * 1e3))).collect(),
            ),
            (
                "diameter",
                f.iter().filter_map(|x| Some((x.odometry_m, 2e3 * x.radius_m?))).collect(),
                f.iter().filter_map(|x| Some((x.odometry_m, 2e3 * x.true_radius_m?))).collect(),
            ),
        ];
        let all: Vec<f64> = series.iter().flat_map(|s| s.1.iter().chain(&s.2).map(|p| p.1)).collect();
        let (lo, hi) = all.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, v| (a.0.min(*v), a.1.max(*v)));
        let (lo, hi) = if lo.is_finite() { (lo - 20.0, hi + 20.0) } else { (0.0, 1.0) };
        let t1 = f.iter().map(|x| x.odometry_m).fold(0.0, f64::max).max(1e-3);
        let t0 = f.iter().map(|x| x.odometry_m).fold(t1, f64::min);
        let mut chart = ChartBuilder::on(root)
            .caption(format!("{}: fitted size along the route", s.scene), (crate::style::FAMILY, 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(t0..t1 + 1e-3, lo..hi)?;
        chart.configure_mesh().x_desc("odometry (m)").y_desc("size (mm)").draw()?;
        for (k, (name, meas, truth)) in series.iter().enumerate() {
            if meas.is_empty() && truth.is_empty() {
                continue;
            }
            let c = crate::style::PALETTE[k];
            chart
                .draw_series(LineSeries::new(meas.iter().copied(), c.stroke_width(2)))?
                .label(format!("{name}, measured"))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
            chart.draw_series(DashedLineSeries::new(truth.iter().copied(), 6, 4, c.stroke_width(1)))?;
        }
        chart.configure_series_labels().border_style(BLACK).background_style(WHITE).draw()?;
        Ok(())
    })
}
