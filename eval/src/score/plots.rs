//! The score's plots (PNG, `plotters`), written into `OUT/plots/`.
//!
//! Each plot is drawn into an RGB buffer with the font of [`crate::style`]
//! and encoded as PNG, so the same score gives the same bytes on any
//! machine; each file is written atomically. Only plots with data are
//! written ([`PLOTS`] lists every one, with its caption); a plot of the
//! list that a score does not have is removed from the folder, so that a
//! folder scored again holds no stale plot.

use super::geometry::TrueGeometry;
use super::localisation::{LocalisationScore, SETTLED_STD_M};
use super::matching::match_items;
use super::obstacles::WALL_AHEAD;
use super::paths::AvailabilityBin;
use super::{Score, ScoreSettings, landmarks, obstacles};
use crate::error::{EvalError, Result};
use crate::runformat::{RunData, RunObstacleFrame};
use plotters::coord::Shift;
use plotters::coord::ranged1d::{Ranged, ValueFormatter};
use plotters::prelude::*;
use std::path::Path;
use tofpipe_core::dataset::{Dataset, FrameMeta};

/// Size of every plot (pixels).
pub const WIDTH: u32 = 800;
pub const HEIGHT: u32 = 450;

/// A plot the score may write.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PlotInfo {
    /// File name in the plots folder.
    pub file: &'static str,
    /// The part of the score it belongs to: `landmarks`, `obstacles`,
    /// `paths` or `localisation`.
    pub section: &'static str,
    /// What it shows, one or two sentences.
    pub caption: &'static str,
}

/// Every plot, in the order of the report.
pub const PLOTS: [PlotInfo; 6] = [
    PlotInfo {
        file: "landmarks.png",
        section: "landmarks",
        caption: "Landmark distance against time (the pipe-navigation paper's Figure 12): the truth of each landmark as a line, \
                  the run's detections as points in the colour of the truth landmark they match (grey: no match), \
                  the detection window shaded.",
    },
    PlotInfo {
        file: "landmark_errors.png",
        section: "landmarks",
        caption: "Signed range error of the matched landmark detections in the window (detection minus truth).",
    },
    PlotInfo {
        file: "obstacles.png",
        section: "obstacles",
        caption: "Obstacle distance against time (the pipe-navigation paper's Figure 13): the truth of each obstacle as a line, \
                  the run's obstacle detections as points in the colour of the truth obstacle they match (grey: no match), \
                  the detection window shaded. Where the dataset has its scene, the wall straight ahead on the true axis \
                  (a T junction's far wall, a bend's outer wall, a closed end) is drawn too: detections of it are no \
                  false detections.",
    },
    PlotInfo {
        file: "obstacle_errors.png",
        section: "obstacles",
        caption: "Signed distance error of the matched obstacle detections in the window (detection minus truth).",
    },
    PlotInfo {
        file: "localisation.png",
        section: "localisation",
        caption: "Localisation error (estimate minus truth) against the camera's true arc length along its route.",
    },
    PlotInfo {
        file: "paths.png",
        section: "paths",
        caption: "Planning status of the frames (ok, blocked, no view) against the distance of the nearest true obstacle ahead.",
    },
];

/// Every plot the score may write.
pub fn catalogue() -> &'static [PlotInfo] {
    &PLOTS
}

/// The entry of `file` in [`PLOTS`].
pub fn info(file: &str) -> Option<&'static PlotInfo> {
    PLOTS.iter().find(|p| p.file == file)
}

/// Writes every plot of the score that has data into `dir` and removes
/// those of [`PLOTS`] it has none for; returns the plots written, in the
/// order of [`PLOTS`].
pub fn write_all(dir: &Path, score: &Score, ds: &Dataset, run: &RunData) -> Result<Vec<&'static PlotInfo>> {
    std::fs::create_dir_all(dir).map_err(|e| EvalError::io(dir, e))?;
    let mut written = Vec::new();
    let inputs = Inputs::of(score, ds, run).map_err(|message| EvalError::Plot { path: dir.to_path_buf(), message })?;
    for p in &PLOTS {
        let path = dir.join(p.file);
        match render_with(p.file, score, &inputs).map_err(|message| EvalError::Plot { path: path.clone(), message })? {
            Some(png) => {
                tofpipe_core::fsutil::write_atomic(&path, &png)?;
                written.push(p);
            }
            None => match std::fs::remove_file(&path) {
                Ok(()) => {}
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => return Err(EvalError::io(&path, e)),
            },
        }
    }
    Ok(written)
}

/// The PNG of plot `file`, `None` when the score has no data for it.
pub fn render(file: &str, score: &Score, ds: &Dataset, run: &RunData) -> std::result::Result<Option<Vec<u8>>, String> {
    render_with(file, score, &Inputs::of(score, ds, run)?)
}

/// What the distance plots draw, gathered once for all plots.
struct Inputs {
    landmarks: DistancePlot,
    /// `None` when the run has no `obstacles.json`.
    obstacles: Option<DistancePlot>,
}

impl Inputs {
    fn of(score: &Score, ds: &Dataset, run: &RunData) -> std::result::Result<Inputs, String> {
        let s = &score.settings;
        let obstacles = match &run.obstacles {
            Some(frames) => {
                let geom = TrueGeometry::of(ds).map_err(|e| format!("the true geometry: {e}"))?;
                Some(obstacle_plot(ds, frames, s, geom.as_ref()))
            }
            None => None,
        };
        Ok(Inputs { landmarks: landmark_plot(ds, run, s), obstacles })
    }
}

fn render_with(file: &str, score: &Score, inputs: &Inputs) -> std::result::Result<Option<Vec<u8>>, String> {
    if !crate::style::ensure_registered() {
        return Err("the plot font could not be registered".into());
    }
    let title = |what: &str| format!("{}, camera {}: {what}", score.scene, score.camera);
    match file {
        "landmarks.png" => {
            let p = &inputs.landmarks;
            p.has_data().then(|| png(|a| distance_plot(a, &title("landmark distance against time"), p))).transpose()
        }
        "landmark_errors.png" => {
            let e = inputs.landmarks.window_errors();
            (!e.is_empty())
                .then(|| png(|a| histogram(a, &title("landmark range error in the window"), "signed range error (mm)", &e)))
                .transpose()
        }
        "obstacles.png" => match &inputs.obstacles {
            Some(p) if p.has_data() => png(|a| distance_plot(a, &title("obstacle distance against time"), p)).map(Some),
            _ => Ok(None),
        },
        "obstacle_errors.png" => {
            let e = inputs.obstacles.as_ref().map(|p| p.window_errors()).unwrap_or_default();
            (!e.is_empty())
                .then(|| png(|a| histogram(a, &title("obstacle distance error in the window"), "signed distance error (mm)", &e)))
                .transpose()
        }
        "localisation.png" => match &score.localisation {
            Some(l) if !l.errors.is_empty() => png(|a| localisation(a, &title("localisation error"), l)).map(Some),
            _ => Ok(None),
        },
        "paths.png" => match &score.paths {
            Some(p) if !p.availability_by_distance.is_empty() => {
                png(|a| availability(a, &title("planning status against obstacle distance"), &p.availability_by_distance)).map(Some)
            }
            _ => Ok(None),
        },
        other => Err(format!("no plot named {other:?}")),
    }
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;
type DrawResult = std::result::Result<(), Box<dyn std::error::Error>>;

/// Draws into a white `WIDTH x HEIGHT` RGB buffer and encodes it as PNG.
fn png(draw: impl FnOnce(&Area) -> DrawResult) -> std::result::Result<Vec<u8>, String> {
    use image::ImageEncoder;
    let mut buf = vec![0u8; (WIDTH * HEIGHT * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        draw(&root).map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())?;
    }
    let mut out = Vec::new();
    image::codecs::png::PngEncoder::new(&mut out)
        .write_image(&buf, WIDTH, HEIGHT, image::ExtendedColorType::Rgb8)
        .map_err(|e| format!("PNG encoding: {e}"))?;
    Ok(out)
}

const WINDOW: RGBColor = RGBColor(255, 236, 179);

fn colour(k: usize) -> RGBColor {
    crate::style::PALETTE[k % crate::style::PALETTE.len()]
}

/// Runs of (time, distance) points.
type Segments = Vec<Vec<(f64, f64)>>;

/// A detection of a distance plot: (time, distance), the truth item it
/// matches (index into [`DistancePlot::truth`]) and that item's distance.
#[derive(Debug, Clone, Copy)]
struct Detection {
    t: f64,
    d: f64,
    hit: Option<(usize, f64)>,
}

/// A truth-against-detections plot: truth lines per item and detection
/// points with the item they match.
struct DistancePlot {
    /// Truth items by first appearance: id and the runs of consecutive
    /// frames it is in, as (time, distance).
    truth: Vec<(String, Segments)>,
    /// Detections: (time, distance), the matched item (index into
    /// `truth`) and that item's truth distance.
    detections: Vec<Detection>,
    times: (f64, f64),
    what: &'static str,
    /// The detection window (m).
    window: [f64; 2],
}

impl DistancePlot {
    fn has_data(&self) -> bool {
        !self.truth.is_empty() || !self.detections.is_empty()
    }

    /// Signed errors (detection minus truth, mm) of the matched detections
    /// whose truth is in the window (the wall straight ahead is no truth
    /// obstacle: the score's distance error leaves it out).
    fn window_errors(&self) -> Vec<f64> {
        let w = self.window;
        self.detections
            .iter()
            .filter_map(|x| {
                x.hit.filter(|&(k, t)| (w[0]..=w[1]).contains(&t) && self.truth[k].0 != WALL_AHEAD).map(|(_, t)| 1e3 * (x.d - t))
            })
            .collect()
    }
}

/// A frame's truth items, (id, distance), from its position and entry.
type TruthOf<'a> = dyn Fn(usize, &FrameMeta) -> Vec<(String, f64)> + 'a;

/// `truth(i, f)`: frame `i`'s truth items (id, distance); `detections(i)`: the
/// detection distances of frame `i`; `matches(i)`: the truth item of each.
fn distance_plot_data(
    ds: &Dataset,
    window: [f64; 2],
    truth: &TruthOf<'_>,
    detections: &dyn Fn(usize) -> Vec<f64>,
    matches: &dyn Fn(usize) -> Vec<Option<usize>>,
    what: &'static str,
) -> DistancePlot {
    let mut items: Vec<(String, Segments)> = Vec::new();
    let mut last_seen: Vec<usize> = Vec::new();
    let mut dets = Vec::new();
    for (i, f) in ds.meta.frames.iter().enumerate() {
        let t = truth(i, f);
        let mut keys = Vec::with_capacity(t.len());
        for (id, d) in &t {
            let k = match items.iter().position(|(x, _)| x == id) {
                Some(k) => k,
                None => {
                    items.push((id.clone(), Vec::new()));
                    last_seen.push(usize::MAX);
                    items.len() - 1
                }
            };
            keys.push(k);
            if d.is_finite() {
                if last_seen[k] != usize::MAX && last_seen[k] + 1 == i {
                    if let Some(seg) = items[k].1.last_mut() {
                        seg.push((f.time_s, *d));
                    }
                } else {
                    items[k].1.push(vec![(f.time_s, *d)]);
                }
                last_seen[k] = i;
            }
        }
        let m = matches(i);
        for (j, d) in detections(i).into_iter().enumerate() {
            if d.is_finite() {
                let hit = m.get(j).copied().flatten().and_then(|j| Some((*keys.get(j)?, t[j].1)));
                dets.push(Detection { t: f.time_s, d, hit });
            }
        }
    }
    let times = ds.meta.frames.iter().map(|f| f.time_s);
    let (t0, t1) = (times.clone().fold(f64::INFINITY, f64::min), times.fold(f64::NEG_INFINITY, f64::max));
    DistancePlot { truth: items, detections: dets, times: (t0, t1), what, window }
}

fn landmark_plot(ds: &Dataset, run: &RunData, s: &ScoreSettings) -> DistancePlot {
    let matches = landmarks::frame_matches(ds, run, s);
    distance_plot_data(
        ds,
        s.window_m,
        &|_, f| f.truth.landmarks.iter().map(|l| (l.id.clone(), l.distance_m)).collect(),
        &|i| run.detections.get(i).map(|d| d.landmarks.iter().map(|l| l.distance_m).collect()).unwrap_or_default(),
        &|i| matches.get(i).cloned().unwrap_or_default(),
        "landmark",
    )
}

/// `None` when the run has no `obstacles.json`.
/// The truth obstacles and, with the true geometry, the wall straight
/// ahead: a detection matching no truth obstacle but within the gate of
/// the wall is the wall's, as the score counts it.
fn obstacle_plot(ds: &Dataset, frames: &[RunObstacleFrame], s: &ScoreSettings, geom: Option<&TrueGeometry>) -> DistancePlot {
    let walls: Vec<Option<f64>> = ds.meta.frames.iter().map(|f| geom.and_then(|g| g.wall_ahead_m(f))).collect();
    let matches: Vec<Vec<Option<usize>>> = ds
        .meta
        .frames
        .iter()
        .zip(frames)
        .zip(&walls)
        .map(|((f, d), wall)| {
            let m = match_items(&obstacles::detection_items(d), &obstacles::truth_items(f), s.obstacle_gate_m, 0.0);
            let n = f.truth.obstacles.len();
            m.iter()
                .zip(&d.obstacles)
                .map(|(m, o)| match (m, wall) {
                    (Some(j), _) => Some(*j),
                    (None, Some(w)) if (o.distance_m - w).abs() <= s.obstacle_gate_m => Some(n),
                    _ => None,
                })
                .collect()
        })
        .collect();
    distance_plot_data(
        ds,
        s.window_m,
        &|i, f| {
            let mut v: Vec<(String, f64)> = f.truth.obstacles.iter().map(|o| (o.id.clone(), o.distance_m)).collect();
            if let Some(w) = walls[i] {
                v.push((WALL_AHEAD.to_string(), w));
            }
            v
        },
        &|i| frames.get(i).map(|d| d.obstacles.iter().map(|o| o.distance_m).collect()).unwrap_or_default(),
        &|i| matches.get(i).cloned().unwrap_or_default(),
        "obstacle",
    )
}

/// A padded axis range holding every finite value.
fn range_of(values: impl IntoIterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.into_iter().filter(|v| v.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-9 {
        return (lo - 0.5, hi + 0.5);
    }
    let pad = 0.04 * (hi - lo);
    (lo - pad, hi + pad)
}

fn distance_plot(area: &Area, title: &str, p: &DistancePlot) -> DrawResult {
    let window = p.window;
    let (x0, x1) = range_of([p.times.0, p.times.1]);
    let ys = p.truth.iter().flat_map(|(_, segs)| segs.iter().flatten().map(|&(_, d)| d)).chain(p.detections.iter().map(|x| x.d));
    let (y0, y1) = range_of(ys.chain(window));
    let mut chart = ChartBuilder::on(area)
        .caption(title, (crate::style::FAMILY, 18))
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(56)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .draw_series(std::iter::once(Rectangle::new([(x0, window[0]), (x1, window[1])], WINDOW.filled())))?
        .label(format!("window {:.1}-{:.1} m", window[0], window[1]))
        .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 18, y + 5)], WINDOW.filled()));
    mesh(&mut chart, "time (s)", &format!("{} distance (m)", p.what))?;
    for (k, (id, segs)) in p.truth.iter().enumerate() {
        let c = colour(k);
        for (n, seg) in segs.iter().enumerate() {
            let s = chart.draw_series(LineSeries::new(seg.iter().copied(), c.stroke_width(2)))?;
            if n == 0 {
                s.label(if id == WALL_AHEAD { "wall straight ahead (truth)".to_string() } else { format!("{id} (truth)") })
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2)));
            }
        }
    }
    let unmatched: Vec<(f64, f64)> = p.detections.iter().filter(|x| x.hit.is_none()).map(|x| (x.t, x.d)).collect();
    if !unmatched.is_empty() {
        chart
            .draw_series(unmatched.iter().map(|&xy| Circle::new(xy, 3, crate::style::GREY.filled())))?
            .label("unmatched detection")
            .legend(|(x, y)| Circle::new((x + 9, y), 3, crate::style::GREY.filled()));
    }
    chart.draw_series(p.detections.iter().filter_map(|x| x.hit.map(|(k, _)| Circle::new((x.t, x.d), 3, colour(k).filled()))))?;
    if p.detections.iter().any(|x| x.hit.is_some()) {
        // One legend entry for the coloured points.
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), u32>>())?
            .label("detection (colour of its match)")
            .legend(|(x, y)| Circle::new((x + 9, y), 3, BLACK.filled()));
    }
    let pts = p.truth.iter().flat_map(|(_, segs)| segs.iter().flatten().copied()).chain(p.detections.iter().map(|x| (x.t, x.d)));
    legend(&mut chart, emptiest_corner(pts, (x0, x1), (y0, y1)))
}

/// The corner of the plot that holds the fewest of `points` (a box of 40 %
/// of the width and 35 % of the height), for the legend; ties go to upper
/// right, upper left, lower right, lower left in that order.
fn emptiest_corner(points: impl Iterator<Item = (f64, f64)>, x: (f64, f64), y: (f64, f64)) -> SeriesLabelPosition {
    let mut n = [0usize; 4];
    for (px, py) in points {
        let (u, v) = ((px - x.0) / (x.1 - x.0), (py - y.0) / (y.1 - y.0));
        let (left, right, low, high) = (u < 0.4, u > 0.6, v < 0.35, v > 0.65);
        n[0] += usize::from(right && high);
        n[1] += usize::from(left && high);
        n[2] += usize::from(right && low);
        n[3] += usize::from(left && low);
    }
    let best = (0..4).min_by_key(|&k| (n[k], k)).unwrap_or(0);
    match best {
        0 => SeriesLabelPosition::UpperRight,
        1 => SeriesLabelPosition::UpperLeft,
        2 => SeriesLabelPosition::LowerRight,
        _ => SeriesLabelPosition::LowerLeft,
    }
}

fn mesh<'a, X, Y>(chart: &mut ChartContext<'a, BitMapBackend<'a>, Cartesian2d<X, Y>>, x: &str, y: &str) -> DrawResult
where
    X: Ranged + ValueFormatter<X::ValueType>,
    Y: Ranged + ValueFormatter<Y::ValueType>,
{
    chart
        .configure_mesh()
        .x_desc(x)
        .y_desc(y)
        .label_style((crate::style::FAMILY, 13))
        .axis_desc_style((crate::style::FAMILY, 14))
        .light_line_style(BLACK.mix(0.05))
        .bold_line_style(BLACK.mix(0.15))
        .draw()?;
    Ok(())
}

fn legend<'a, X, Y>(chart: &mut ChartContext<'a, BitMapBackend<'a>, Cartesian2d<X, Y>>, pos: SeriesLabelPosition) -> DrawResult
where
    X: Ranged,
    Y: Ranged,
{
    chart
        .configure_series_labels()
        .position(pos)
        .label_font((crate::style::FAMILY, 12))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .draw()?;
    Ok(())
}

/// A "nice" bin width (1, 2 or 5 times a power of ten) near `w`.
fn nice(w: f64) -> f64 {
    let e = 10f64.powf(w.log10().floor());
    let m = w / e;
    e * if m <= 1.0 {
        1.0
    } else if m <= 2.0 {
        2.0
    } else if m <= 5.0 {
        5.0
    } else {
        10.0
    }
}

/// `v` with at most three decimals, without trailing zeros.
fn trim(v: f64) -> String {
    let s = format!("{v:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s.is_empty() || s == "-" { "0".into() } else { s.into() }
}

/// Bins of `values`: (left edge, width, counts).
fn bins(values: &[f64]) -> (f64, f64, Vec<u32>) {
    let (lo, hi) = values.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    let w = if hi - lo > 1e-9 { nice((hi - lo) / 24.0).max(0.01) } else { 1.0 };
    let start = (lo / w).floor() * w;
    let n = (((hi - start) / w).floor() as usize + 1).max(1);
    let mut counts = vec![0u32; n];
    for &v in values {
        counts[(((v - start) / w).floor().max(0.0) as usize).min(n - 1)] += 1;
    }
    (start, w, counts)
}

fn histogram(area: &Area, title: &str, x_desc: &str, values: &[f64]) -> DrawResult {
    let (start, w, counts) = bins(values);
    let end = start + w * counts.len() as f64;
    let (x0, x1) = range_of([start, end, 0.0]);
    let top = counts.iter().copied().max().unwrap_or(1);
    let mean = values.iter().sum::<f64>() / values.len() as f64;
    let x_desc = format!("{x_desc}: {} detections, mean {mean:+.1} mm, bins of {} mm", values.len(), trim(w));
    let mut chart = ChartBuilder::on(area)
        .caption(title, (crate::style::FAMILY, 18))
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(56)
        .build_cartesian_2d(x0..x1, 0u32..(top + top / 8 + 1))?;
    mesh(&mut chart, &x_desc, "detections")?;
    let fill = crate::style::PALETTE[0];
    chart.draw_series(counts.iter().enumerate().filter(|(_, c)| **c > 0).map(|(k, &c)| {
        let l = start + w * k as f64;
        Rectangle::new([(l, 0), (l + w, c)], fill.filled())
    }))?;
    chart.draw_series(counts.iter().enumerate().filter(|(_, c)| **c > 0).map(|(k, &c)| {
        let l = start + w * k as f64;
        Rectangle::new([(l, 0), (l + w, c)], WHITE.stroke_width(1))
    }))?;
    chart.draw_series(std::iter::once(PathElement::new(vec![(0.0, 0), (0.0, top + top / 8 + 1)], BLACK.stroke_width(1))))?;
    Ok(())
}

fn localisation(area: &Area, title: &str, l: &LocalisationScore) -> DrawResult {
    let errors = &l.errors;
    let (x0, x1) = range_of(errors.iter().map(|e| e[1]));
    let (y0, y1) = range_of(errors.iter().map(|e| e[3]).chain([0.0]));
    let mut chart = ChartBuilder::on(area)
        .caption(title, (crate::style::FAMILY, 18))
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(56)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    mesh(&mut chart, "true arc length along the route (m)", "error, estimate minus truth (m)")?;
    chart.draw_series(std::iter::once(PathElement::new(vec![(x0, 0.0), (x1, 0.0)], BLACK.mix(0.6).stroke_width(1))))?;
    let c = crate::style::PALETTE[0];
    chart.draw_series(LineSeries::new(errors.iter().map(|e| (e[1], e[3])), c.stroke_width(2)))?;
    chart.draw_series(errors.iter().map(|e| Circle::new((e[1], e[3]), 2, c.filled())))?;
    // Where the filter settles (its spread stays small from there on).
    let settled = l.settled_from_index.and_then(|i| errors.iter().find(|e| e[0] == i as f64)).map(|e| e[1]);
    if let Some(x) = settled {
        let g = RGBColor(44, 160, 44);
        chart
            .draw_series(std::iter::once(PathElement::new(vec![(x, y0), (x, y1)], g.stroke_width(2))))?
            .label(format!("settled: spread below {:.0} mm from here", 1e3 * SETTLED_STD_M))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], g.stroke_width(2)));
        let pts = errors.iter().map(|e| (e[1], e[3]));
        legend(&mut chart, emptiest_corner(pts, (x0, x1), (y0, y1)))?;
    }
    Ok(())
}

/// The part of a bin's bar one status covers: (from, to) frames.
type StackSpan = fn(&AvailabilityBin) -> (usize, usize);

fn availability(area: &Area, title: &str, bins: &[AvailabilityBin]) -> DrawResult {
    let x1 = bins.iter().map(|b| b.to_m).fold(0.0, f64::max);
    let x0 = bins.iter().map(|b| b.from_m).fold(x1, f64::min).min(0.0);
    let top = bins.iter().map(|b| b.frames as u32).max().unwrap_or(1);
    let mut chart = ChartBuilder::on(area)
        .caption(title, (crate::style::FAMILY, 18))
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(56)
        .build_cartesian_2d(x0..x1, 0u32..(top + top / 8 + 1))?;
    mesh(&mut chart, "distance of the nearest true obstacle ahead (m)", "frames")?;
    let statuses: [(&str, RGBColor, StackSpan); 3] = [
        ("ok", RGBColor(44, 160, 44), |b| (0, b.ok)),
        ("blocked", RGBColor(214, 39, 40), |b| (b.ok, b.ok + b.blocked)),
        ("no view", crate::style::GREY, |b| (b.ok + b.blocked, b.ok + b.blocked + b.no_view)),
    ];
    for (name, c, span) in statuses {
        chart
            .draw_series(bins.iter().filter(|b| span(b).1 > span(b).0).map(|b| {
                let g = 0.06 * (b.to_m - b.from_m);
                let (lo, hi) = span(b);
                Rectangle::new([(b.from_m + g, lo as u32), (b.to_m - g, hi as u32)], c.filled())
            }))?
            .label(name)
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 18, y + 5)], c.filled()));
    }
    let top = f64::from(top + top / 8 + 1);
    let pts = bins.iter().flat_map(|b| (0..=b.frames).map(move |k| (0.5 * (b.from_m + b.to_m), k as f64)));
    legend(&mut chart, emptiest_corner(pts, (x0, x1), (0.0, top)))
}

/// A small dataset and run for tests: 30 frames at 10 fps approaching two
/// landmarks and an obstacle, with detections, tracks, obstacles, paths
/// and localisation.
#[cfg(test)]
pub(crate) fn sample(dir: &Path) -> (Dataset, RunData) {
    use crate::runformat::{RunFrame, RunLandmark, RunLocalisation, RunManifest, RunObstacle, RunObstacleFrame, RunPath, RunTrack};
    use tofpipe_core::camera::{CameraModel, Distortion};
    use tofpipe_core::dataset::{CameraInfo, DatasetMeta, FrameTruth, LandmarkKind, LandmarkTruth, ObstacleTruth, Pose};
    use tofpipe_core::path::PathStatus;
    use tofpipe_core::track::TrackPoint;
    let cam = CameraModel { width: 16, height: 12, fx: 10.0, fy: 10.0, cx: 8.0, cy: 6.0, distortion: Distortion::default() };
    let n = 30;
    let frames: Vec<FrameMeta> = (0..n)
        .map(|i| {
            let t = 0.1 * i as f64;
            let d = 2.2 - 0.3 * t;
            FrameMeta {
                index: i,
                time_s: t,
                file: format!("frames/{i:06}.exr"),
                pose: Pose { position: [0.3 * t, 0.0, 0.0], rotation_xyzw: [0.0, 0.0, 0.0, 1.0] },
                truth: FrameTruth {
                    run: "stem".into(),
                    landmarks: vec![
                        LandmarkTruth { id: "t:left".into(), kind: LandmarkKind::TJunction, theta_rad: 0.0, distance_m: d },
                        LandmarkTruth {
                            id: "t:right".into(),
                            kind: LandmarkKind::TJunction,
                            theta_rad: std::f64::consts::PI,
                            distance_m: d,
                        },
                    ],
                    obstacles: vec![ObstacleTruth { id: "box".into(), distance_m: d - 0.5, size_m: [0.1, 0.1, 0.1] }],
                    pipe_axis: None,
                    route_arc_m: Some(0.3 * t),
                    objects: vec![],
                },
            }
        })
        .collect();
    let meta = DatasetMeta {
        format: tofpipe_core::dataset::FORMAT.into(),
        version: tofpipe_core::dataset::VERSION,
        scene: "sample.toml".into(),
        seed: 7,
        generator: "test".into(),
        camera: CameraInfo::from_model("ideal", &cam, 20e6),
        channels: vec!["range".into(), "amplitude".into()],
        labels: Default::default(),
        frames,
    };
    let ds = Dataset { dir: dir.to_path_buf(), meta };
    let wobble = |i: usize| 0.004 * ((i * 7 % 11) as f64 - 5.0);
    let detections: Vec<RunFrame> = ds
        .meta
        .frames
        .iter()
        .map(|f| {
            let d = f.truth.landmarks[0].distance_m;
            let mut landmarks = vec![
                RunLandmark { distance_m: d + wobble(f.index), theta_rad: 0.05, track_id: Some(0) },
                RunLandmark { distance_m: d - wobble(f.index + 3), theta_rad: 3.1, track_id: Some(1) },
            ];
            if f.index % 9 == 4 {
                landmarks.push(RunLandmark { distance_m: 0.9, theta_rad: 1.6, track_id: None });
            }
            RunFrame { index: f.index, time_s: f.time_s, landmarks }
        })
        .collect();
    let tracks = (0..2)
        .map(|k| RunTrack {
            track_id: k,
            side: None,
            confirmed: true,
            frames: detections
                .iter()
                .map(|d| TrackPoint {
                    index: d.index,
                    time_s: d.time_s,
                    distance_m: d.landmarks[k].distance_m,
                    theta_rad: d.landmarks[k].theta_rad,
                })
                .collect(),
            speed_mps: Some(0.29),
        })
        .collect();
    let obstacles = ds
        .meta
        .frames
        .iter()
        .map(|f| RunObstacleFrame {
            index: f.index,
            time_s: f.time_s,
            obstacles: vec![RunObstacle {
                distance_m: f.truth.obstacles[0].distance_m + 0.02 + wobble(f.index),
                x_m: 0.0,
                y_m: 0.1,
                width_m: 0.1,
                height_m: 0.1,
                track_id: Some(0),
            }],
        })
        .collect();
    let paths = ds
        .meta
        .frames
        .iter()
        .map(|f| RunPath {
            index: f.index,
            status: match f.index % 5 {
                0..=2 => PathStatus::Ok,
                3 => PathStatus::Blocked,
                _ => PathStatus::NoView,
            },
            path_pipe: Vec::new(),
            path_camera: vec![[0.0, 0.1, 0.2], [0.0, 0.1, 0.6]],
        })
        .collect();
    let localisation = ds
        .meta
        .frames
        .iter()
        .map(|f| RunLocalisation {
            index: f.index,
            time_s: f.time_s,
            arc_m: f.truth.route_arc_m.unwrap_or(0.0) + 0.05 * f.time_s,
            std_m: None,
            run: None,
        })
        .collect();
    let run = RunData {
        dir: dir.join("run"),
        manifest: RunManifest::new("test", &ds),
        detections,
        tracks,
        obstacles: Some(obstacles),
        obstacle_tracks: None,
        paths: Some(paths),
        localisation: Some(localisation),
    };
    (ds, run)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plots_are_deterministic_pngs_of_the_expected_size() {
        let tmp = tempfile::tempdir().unwrap();
        let (ds, run) = sample(tmp.path());
        let score = super::super::score(&ds, &run, &ScoreSettings::default()).unwrap();
        let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
        let wa = write_all(&a, &score, &ds, &run).unwrap();
        let wb = write_all(&b, &score, &ds, &run).unwrap();
        assert_eq!(wa, wb);
        let names: Vec<&str> = wa.iter().map(|p| p.file).collect();
        assert_eq!(names, PLOTS.iter().map(|p| p.file).collect::<Vec<_>>(), "the sample has data for every plot");
        for p in &wa {
            let (x, y) = (std::fs::read(a.join(p.file)).unwrap(), std::fs::read(b.join(p.file)).unwrap());
            assert!(x == y, "{} differs between two writes", p.file);
            let img = image::load_from_memory_with_format(&x, image::ImageFormat::Png).unwrap();
            assert_eq!((img.width(), img.height()), (WIDTH, HEIGHT), "{}", p.file);
            // Not blank: the plot drew something besides the background.
            let rgb = img.to_rgb8();
            assert!(rgb.pixels().filter(|px| px.0 != [255, 255, 255]).count() > 5000, "{} looks blank", p.file);
        }
    }

    #[test]
    fn plots_without_data_are_left_out_and_stale_ones_removed() {
        let tmp = tempfile::tempdir().unwrap();
        let (ds, mut run) = sample(tmp.path());
        let dir = tmp.path().join("plots");
        let score = super::super::score(&ds, &run, &ScoreSettings::default()).unwrap();
        write_all(&dir, &score, &ds, &run).unwrap();
        assert!(dir.join("obstacles.png").is_file());
        run.obstacles = None;
        run.obstacle_tracks = None;
        run.paths = None;
        run.localisation = None;
        let score = super::super::score(&ds, &run, &ScoreSettings::default()).unwrap();
        let w = write_all(&dir, &score, &ds, &run).unwrap();
        assert_eq!(w.iter().map(|p| p.file).collect::<Vec<_>>(), ["landmarks.png", "landmark_errors.png"]);
        for f in ["obstacles.png", "obstacle_errors.png", "localisation.png", "paths.png"] {
            assert!(!dir.join(f).exists(), "{f} left behind");
        }
    }

    #[test]
    fn window_errors_and_bins() {
        let tmp = tempfile::tempdir().unwrap();
        let (ds, run) = sample(tmp.path());
        let s = ScoreSettings::default();
        let p = landmark_plot(&ds, &run, &s);
        assert_eq!(p.truth.len(), 2);
        // The score counts the same matched detections in the window.
        let score = super::super::score(&ds, &run, &s).unwrap();
        assert_eq!(p.window_errors().len(), score.landmarks.detected);
        assert!(p.detections.iter().any(|x| x.hit.is_none()), "the sample has unmatched detections");
        let (start, w, counts) = bins(&[-1.0, 0.0, 2.5, 2.5]);
        assert_eq!(counts.iter().sum::<u32>(), 4);
        assert!(start <= -1.0 && start + w * counts.len() as f64 >= 2.5);
        assert_eq!(nice(0.13), 0.2);
        assert_eq!(nice(3.0), 5.0);
        assert_eq!((trim(nice(0.013)), trim(10.0), trim(0.5)), ("0.02".to_string(), "10".to_string(), "0.5".to_string()));
    }
}
