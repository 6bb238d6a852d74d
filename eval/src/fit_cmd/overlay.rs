//! The pictures of a fit: `segments.png` (16-bit grey, each pixel the
//! index + 1 of its primitive, 0 none) and `overlay.png` (the amplitude
//! image, each primitive's pixels tinted in its colour and outlined, a
//! legend of kinds and radii below).

use super::output::PrimitivesDoc;
use crate::error::{EvalError, Result};
use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use plotters::prelude::*;
use std::path::Path;

fn png_err(path: &Path, e: impl std::fmt::Display) -> EvalError {
    EvalError::Plot { path: path.to_path_buf(), message: e.to_string() }
}

fn save(path: &Path, bytes: &[u8]) -> Result<()> {
    tofpipe_core::fsutil::write_atomic(path, bytes)?;
    Ok(())
}

/// Writes the segmentation as a 16-bit grey PNG.
pub fn write_segments(path: &Path, w: usize, h: usize, seg: &[u16]) -> Result<()> {
    let bytes: Vec<u8> = seg.iter().flat_map(|v| v.to_be_bytes()).collect();
    let mut png = Vec::new();
    let enc = PngEncoder::new_with_quality(&mut png, CompressionType::Best, FilterType::Adaptive);
    image::ImageEncoder::write_image(enc, &bytes, w as u32, h as u32, image::ExtendedColorType::L16).map_err(|e| png_err(path, e))?;
    save(path, &png)
}

/// Grey levels of the amplitude: log scale between its 2nd and 99.5th
/// percentiles (valid pixels), so dim and bright frames alike show.
fn grey(amplitude: &[f32]) -> Vec<f64> {
    let mut v: Vec<f64> = amplitude.iter().filter(|a| a.is_finite() && **a > 0.0).map(|a| (*a as f64).ln()).collect();
    v.sort_by(f64::total_cmp);
    let q = |f: f64| v.get(((v.len().saturating_sub(1)) as f64 * f) as usize).copied().unwrap_or(0.0);
    let (lo, hi) = (q(0.02), q(0.995));
    let span = (hi - lo).max(1e-9);
    amplitude.iter().map(|a| if a.is_finite() && *a > 0.0 { (((*a as f64).ln() - lo) / span).clamp(0.0, 1.0) } else { 0.0 }).collect()
}

/// Primitives with fewer pixels get no number on the picture and no line
/// in the legend (primitives.json lists them all).
const LABEL_MIN_PIXELS: usize = 150;

/// Writes the overlay: enlarged to at least 480 px wide, each primitive's
/// number on it, a legend below (three columns beyond 16 entries).
pub fn write_overlay(path: &Path, w: usize, h: usize, amplitude: &[f32], seg: &[u16], doc: &PrimitivesDoc) -> Result<()> {
    crate::style::ensure_registered();
    let z = (480 / w).max(1);
    let (iw, ih) = (w * z, h * z);
    // The pixels of each primitive: its number goes at their centroid and
    // into the legend when it has at least LABEL_MIN_PIXELS.
    let mut sums = vec![(0.0f64, 0.0f64, 0usize); doc.primitives.len()];
    for (p, &s) in seg.iter().enumerate() {
        if s > 0 && (s as usize) <= sums.len() {
            let e = &mut sums[s as usize - 1];
            e.0 += (p % w) as f64;
            e.1 += (p / w) as f64;
            e.2 += 1;
        }
    }
    let shown: Vec<usize> = (0..doc.primitives.len()).filter(|&k| sums[k].2 >= LABEL_MIN_PIXELS).collect();
    let columns = if shown.len() > 16 { 3 } else { 2 };
    let rows = shown.len().div_ceil(columns);
    let legend_h = 8 + 18 * rows.max(1);
    let (cw, ch) = (iw.max(480) as u32, (ih + legend_h) as u32);
    let g = grey(amplitude);
    let palette = crate::style::PALETTE;
    let mut buf = vec![255u8; (cw * ch * 3) as usize];
    for y in 0..ih {
        for x in 0..iw {
            let p = (y / z) * w + x / z;
            let base = (g[p] * 230.0) as u8;
            let mut c = [base, base, base];
            let s = seg[p];
            if s > 0 {
                let RGBColor(r, gg, b) = palette[(s as usize - 1) % palette.len()];
                // Outline where a neighbour belongs elsewhere.
                let (px, py) = (x / z, y / z);
                let edge = [(0i64, 1i64), (1, 0), (0, -1), (-1, 0)].iter().any(|(dx, dy)| {
                    let (nx, ny) = (px as i64 + dx, py as i64 + dy);
                    nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 || seg[ny as usize * w + nx as usize] != s
                });
                let a = if edge { 1.0 } else { 0.45 };
                let mix = |u: u8, v: u8| (u as f64 * (1.0 - a) + v as f64 * a) as u8;
                c = [mix(base, r), mix(base, gg), mix(base, b)];
            }
            let o = ((y * cw as usize) + x) * 3;
            buf[o..o + 3].copy_from_slice(&c);
        }
    }
    {
        let root = BitMapBackend::with_buffer(&mut buf, (cw, ch)).into_drawing_area();
        let font = crate::style::FAMILY;
        for (k, &(sx, sy, n)) in sums.iter().enumerate() {
            if n < LABEL_MIN_PIXELS {
                continue;
            }
            let (x, y) = (((sx / n as f64 + 0.5) * z as f64) as i32, ((sy / n as f64 + 0.5) * z as f64) as i32);
            let text = doc.primitives[k].index.to_string();
            let half = 4 * text.len() as i32 + 2;
            root.draw(&Rectangle::new([(x - half, y - 8), (x + half, y + 8)], RGBColor(20, 20, 20).filled()))
                .map_err(|e| png_err(path, e))?;
            root.draw(&Text::new(text, (x - half + 2, y - 7), (font, 13).into_font().color(&WHITE))).map_err(|e| png_err(path, e))?;
        }
        for (slot, &k) in shown.iter().enumerate() {
            let p = &doc.primitives[k];
            let c = palette[k % palette.len()];
            let (x, y) = (8 + (slot % columns) as i32 * (cw as i32 / columns as i32), ih as i32 + 6 + 18 * (slot / columns) as i32);
            root.draw(&Rectangle::new([(x, y + 2), (x + 12, y + 14)], c.filled())).map_err(|e| png_err(path, e))?;
            let mut label = format!("{} {}", p.index, p.kind);
            if let Some(r) = p.radius_m {
                label += &format!(" r {:.1} cm", r * 100.0);
            }
            if let Some(t) = &p.truth {
                label += &format!(" = {}", t.id);
            }
            root.draw(&Text::new(label, (x + 18, y + 1), (font, 13).into_font())).map_err(|e| png_err(path, e))?;
        }
        root.present().map_err(|e| png_err(path, e))?;
    }
    let mut png = Vec::new();
    let enc = PngEncoder::new_with_quality(&mut png, CompressionType::Best, FilterType::Adaptive);
    image::ImageEncoder::write_image(enc, &buf, cw, ch, image::ExtendedColorType::Rgb8).map_err(|e| png_err(path, e))?;
    save(path, &png)
}
