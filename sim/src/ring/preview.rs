//! 8-bit grey PNG previews of a ring frame's `laser` and `texture` images,
//! for a person to look at: counts scaled so that the profile's full scale
//! (2^bits - 1) is white, values clipped to [0, full scale].

use crate::error::{Result, SimError};
use std::path::Path;
use tofpipe_core::fsutil::write_atomic_with;

/// Writes `img` (`w x h` counts) as an 8-bit grey PNG, `full_scale` white.
pub fn write_grey(path: &Path, w: usize, h: usize, img: &[f32], full_scale: f64) -> Result<()> {
    let scale = if full_scale > 0.0 { 255.0 / full_scale } else { 0.0 };
    let pix: Vec<u8> = img.iter().map(|&v| ((v as f64) * scale).round().clamp(0.0, 255.0) as u8).collect();
    let im = image::GrayImage::from_raw(w as u32, h as u32, pix).ok_or_else(|| SimError::Render("preview buffer size".into()))?;
    write_atomic_with(path, |tmp| {
        im.save_with_format(tmp, image::ImageFormat::Png)
            .map_err(|e| tofpipe_core::CoreError::Invalid { path: path.to_path_buf(), message: e.to_string() })
    })?;
    Ok(())
}
