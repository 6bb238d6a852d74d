//! Colour-mapped PNG previews of a frame, for a person to look at.
//!
//! Scales (fixed, so previews of different frames compare):
//! * `_range.png`: turbo colour map, 0 m (dark blue) to [`RANGE_MAX_M`]
//!   (dark red); pixels with no return are black.
//! * `_amplitude.png`: grey, log10 of amplitude from [`AMP_LOG_MIN`] (black)
//!   to [`AMP_LOG_MAX`] (white), in the profile's amplitude units.
//!
//! Below the image a colour bar runs from the low end of the scale (left)
//! to the high end (right), with tick marks at each metre (range) or decade
//! (amplitude).

use crate::error::{Result, SimError};
use std::path::Path;
use tofpipe_core::fsutil::write_atomic_with;

/// Top of the range colour scale (m).
pub const RANGE_MAX_M: f64 = 5.0;
/// Amplitude scale: log10 limits.
pub const AMP_LOG_MIN: f64 = -3.0;
pub const AMP_LOG_MAX: f64 = 1.0;
const BAR_H: usize = 10;

/// Turbo colour map (Mikhailov 2019), polynomial approximation, `x` in [0, 1].
pub fn turbo(x: f64) -> [u8; 3] {
    let x = x.clamp(0.0, 1.0);
    let r = 0.13572138 + x * (4.61539260 + x * (-42.66032258 + x * (132.13108234 + x * (-152.94239396 + x * 59.28637943))));
    let g = 0.09140261 + x * (2.19418839 + x * (4.84296658 + x * (-14.18503333 + x * (4.27729857 + x * 2.82956604))));
    let b = 0.10667330 + x * (12.64194608 + x * (-60.58204836 + x * (110.36276771 + x * (-89.90310912 + x * 27.34824973))));
    let c = |v: f64| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
    [c(r), c(g), c(b)]
}

fn save(path: &Path, w: usize, h: usize, pix: Vec<u8>) -> Result<()> {
    let img = image::RgbImage::from_raw(w as u32, h as u32, pix).ok_or_else(|| SimError::Render("preview buffer size".into()))?;
    write_atomic_with(path, |tmp| {
        img.save_with_format(tmp, image::ImageFormat::Png)
            .map_err(|e| tofpipe_core::CoreError::Invalid { path: path.to_path_buf(), message: e.to_string() })
    })?;
    Ok(())
}

fn with_bar(w: usize, h: usize, img: impl Fn(usize) -> [u8; 3], bar: impl Fn(f64) -> [u8; 3], ticks: &[f64]) -> Vec<u8> {
    let mut pix = Vec::with_capacity(w * (h + BAR_H) * 3);
    for i in 0..w * h {
        pix.extend_from_slice(&img(i));
    }
    for row in 0..BAR_H {
        for col in 0..w {
            let x = col as f64 / (w - 1).max(1) as f64;
            let tick = row < 3 && ticks.iter().any(|&t| ((t * (w - 1) as f64).round() as usize) == col);
            pix.extend_from_slice(&if tick { [255, 255, 255] } else { bar(x) });
        }
    }
    pix
}

/// Writes the range preview of `range` (m; 0 = no return).
pub fn write_range(path: &Path, w: usize, h: usize, range: &[f32]) -> Result<()> {
    let ticks: Vec<f64> = (0..=RANGE_MAX_M as usize).map(|m| m as f64 / RANGE_MAX_M).collect();
    let pix = with_bar(
        w,
        h,
        |i| if range[i] > 0.0 && range[i].is_finite() { turbo(range[i] as f64 / RANGE_MAX_M) } else { [0, 0, 0] },
        turbo,
        &ticks,
    );
    save(path, w, h + BAR_H, pix)
}

/// Writes the amplitude preview (log scale).
pub fn write_amplitude(path: &Path, w: usize, h: usize, amp: &[f32]) -> Result<()> {
    let span = AMP_LOG_MAX - AMP_LOG_MIN;
    let grey = |x: f64| {
        let v = (x.clamp(0.0, 1.0) * 255.0).round() as u8;
        [v, v, v]
    };
    let ticks: Vec<f64> = (0..=span as usize).map(|k| k as f64 / span).collect();
    let pix = with_bar(w, h, |i| if amp[i] > 0.0 { grey(((amp[i] as f64).log10() - AMP_LOG_MIN) / span) } else { [0, 0, 0] }, grey, &ticks);
    save(path, w, h + BAR_H, pix)
}
