//! Reader for the plain-text export of MESA Imaging's SwissRanger sample
//! viewer (SR3000/SR4000): blocks introduced by a line starting with `%`
//! (`% Calibrated Distance`, `% Calibrated xVector`, `% Calibrated
//! yVector`, `% Amplitude`, `% Confidence map`, ...), each followed by one
//! line of whitespace-separated numbers per image row.
//!
//! MESA's camera frame has x to the left and y up (as seen by the camera,
//! z forward): its x is positive in image column 0 and its y in row 0.
//! The frame read here is in tofpipe's camera frame (x right, y down,
//! z forward, DESIGN.md): `x = -x_mesa`, `y = -y_mesa`, `z = z_mesa`,
//! stored as channels `x`, `y`, `z`, with `range = sqrt(x^2 + y^2 + z^2)`
//! (the "Calibrated Distance" block is z), `amplitude` (raw counts) and,
//! where present, `confidence`. Blocks with other names (the time stamp)
//! are skipped.

use crate::camera::CameraModel;
use crate::error::{CoreError, Result};
use crate::frame::{Frame, channels};
use std::path::Path;

/// Channel names of the point cloud read from a MESA export.
pub const X: &str = "x";
pub const Y: &str = "y";
pub const Z: &str = "z";

const DISTANCE: &str = "Calibrated Distance";
const XVEC: &str = "Calibrated xVector";
const YVEC: &str = "Calibrated yVector";
const AMPLITUDE: &str = "Amplitude";
const CONFIDENCE: &str = "Confidence map";

/// One parsed block: its header line number (1-based), rows of values.
struct Block {
    name: String,
    line: usize,
    rows: Vec<(usize, Vec<f32>)>,
}

/// Reads a MESA text export file.
pub fn read_mesa(path: &Path) -> Result<Frame> {
    let text = std::fs::read_to_string(path).map_err(|e| CoreError::io(path, e))?;
    parse_mesa(&text, path)
}

/// Parses a MESA text export; `path` names it in errors.
pub fn parse_mesa(text: &str, path: &Path) -> Result<Frame> {
    let err = |line: usize, message: String| CoreError::Mesa { path: path.to_path_buf(), line, message };
    let mut blocks: Vec<Block> = Vec::new();
    for (k, line) in text.lines().enumerate() {
        let lineno = k + 1;
        let trimmed = line.trim();
        if let Some(name) = trimmed.strip_prefix('%') {
            blocks.push(Block { name: name.trim().to_string(), line: lineno, rows: Vec::new() });
            continue;
        }
        if trimmed.is_empty() {
            continue;
        }
        let Some(block) = blocks.last_mut() else {
            return Err(err(lineno, "data before the first `%` block header".into()));
        };
        if !is_known(&block.name) {
            continue;
        }
        let mut row = Vec::new();
        for (c, tok) in trimmed.split_whitespace().enumerate() {
            let v: f32 =
                tok.parse().map_err(|_| err(lineno, format!("column {}: `{tok}` is not a number (block `{}`)", c + 1, block.name)))?;
            row.push(v);
        }
        block.rows.push((lineno, row));
    }
    let find = |name: &str| blocks.iter().find(|b| b.name.eq_ignore_ascii_case(name));
    let dist = find(DISTANCE).ok_or_else(|| err(1, format!("no `% {DISTANCE}` block")))?;
    let height = dist.rows.len();
    let width = dist.rows.first().map_or(0, |r| r.1.len());
    if height == 0 || width == 0 {
        return Err(err(dist.line, format!("block `{DISTANCE}` holds no numbers")));
    }
    let grid = |b: &Block| -> Result<Vec<f32>> {
        if b.rows.len() != height {
            return Err(err(b.line, format!("block `{}` has {} rows, expected {height} (as `{DISTANCE}`)", b.name, b.rows.len())));
        }
        let mut v = Vec::with_capacity(width * height);
        for (lineno, row) in &b.rows {
            if row.len() != width {
                return Err(err(*lineno, format!("block `{}`: {} numbers in this row, expected {width}", b.name, row.len())));
            }
            v.extend_from_slice(row);
        }
        Ok(v)
    };
    let need = |name: &str| find(name).ok_or_else(|| err(1, format!("no `% {name}` block")));
    let z = grid(dist)?;
    let x: Vec<f32> = grid(need(XVEC)?)?.into_iter().map(|v| -v).collect();
    let y: Vec<f32> = grid(need(YVEC)?)?.into_iter().map(|v| -v).collect();
    let amp = grid(need(AMPLITUDE)?)?;
    let range: Vec<f32> = (0..width * height).map(|i| (x[i] * x[i] + y[i] * y[i] + z[i] * z[i]).sqrt()).collect();
    let mut f = Frame::new(width, height);
    f.insert(channels::RANGE, range)?;
    f.insert(channels::AMPLITUDE, amp)?;
    if let Some(b) = find(CONFIDENCE) {
        f.insert(channels::CONFIDENCE, grid(b)?)?;
    }
    f.insert(X, x)?;
    f.insert(Y, y)?;
    f.insert(Z, z)?;
    Ok(f)
}

fn is_known(name: &str) -> bool {
    [DISTANCE, XVEC, YVEC, AMPLITUDE, CONFIDENCE].iter().any(|k| k.eq_ignore_ascii_case(name))
}

/// Unit pixel rays read off a frame's calibrated `x`, `y`, `z` channels
/// (row-major), for [`crate::nav::Navigator::from_rays`]; pixels without a
/// usable point take the ray of the pinhole from [`estimate_camera`]. The
/// exported vectors carry the camera's own lens calibration, which a
/// pinhole matches only to several pixels at the image corners.
pub fn pixel_rays(frame: &Frame) -> Result<Vec<glam::DVec3>> {
    let (cam, _) = estimate_camera(frame)?;
    let (x, y, z) = (frame.channel(X)?, frame.channel(Y)?, frame.channel(Z)?);
    Ok((0..frame.width * frame.height)
        .map(|i| {
            let p = glam::DVec3::new(x[i] as f64, y[i] as f64, z[i] as f64);
            if p.z > 0.0 && p.is_finite() { p.normalize() } else { cam.pixel_ray(i % frame.width, i / frame.width) }
        })
        .collect())
}

/// A pinhole model fitted to a frame's `x`, `y`, `z` channels by least
/// squares per axis (`col = fx x / z + cx`, `row = fy y / z + cy`) over
/// pixels with `z > 0`; returns it with the RMS residual in pixels (the
/// lens distortion the vectors carry shows up there).
pub fn estimate_camera(frame: &Frame) -> Result<(CameraModel, f64)> {
    let (x, y, z) = (frame.channel(X)?, frame.channel(Y)?, frame.channel(Z)?);
    let w = frame.width;
    let fit = |coord: &[f32], along_col: bool| -> Option<(f64, f64, f64)> {
        let (mut n, mut sa, mut sb, mut saa, mut sab, mut sbb) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        for i in 0..coord.len() {
            let zi = z[i] as f64;
            if !(zi > 0.0 && zi.is_finite() && coord[i].is_finite()) {
                continue;
            }
            let a = coord[i] as f64 / zi;
            let b = if along_col { (i % w) as f64 } else { (i / w) as f64 };
            n += 1.0;
            sa += a;
            sb += b;
            saa += a * a;
            sab += a * b;
            sbb += b * b;
        }
        let var = saa - sa * sa / n;
        if n < 3.0 || var <= 0.0 {
            return None;
        }
        let f = (sab - sa * sb / n) / var;
        let c = (sb - f * sa) / n;
        let sse = sbb - 2.0 * f * sab - 2.0 * c * sb + f * f * saa + 2.0 * f * c * sa + c * c * n;
        Some((f, c, (sse.max(0.0) / n).sqrt()))
    };
    let bad = || CoreError::Camera("too few points with z > 0 to estimate the camera".into());
    let (fx, cx, ex) = fit(x, true).ok_or_else(bad)?;
    let (fy, cy, ey) = fit(y, false).ok_or_else(bad)?;
    let cam = CameraModel { width: frame.width, height: frame.height, fx, fy, cx, cy, distortion: Default::default() };
    cam.validate()?;
    Ok((cam, ex.hypot(ey)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tiny(rows: &[&str]) -> String {
        rows.join("\n")
    }

    #[test]
    fn parses_blocks_and_flips_to_camera_frame() {
        let text = tiny(&[
            "% Calibrated Distance",
            "1.0 2.0",
            "3.0 4.0",
            "% Calibrated xVector",
            "0.5 -0.5",
            "0.5 -0.5",
            "% Calibrated yVector",
            "0.25 0.25",
            "-0.25 -0.25",
            "% Amplitude",
            "100 200",
            "300 400",
            "% Confidence map",
            "7 6",
            "5 4",
            "% additional data / time stamp [ms]",
            "0 nan nan",
        ]);
        let f = parse_mesa(&text, Path::new("t.dat")).unwrap();
        assert_eq!((f.width, f.height), (2, 2));
        assert_eq!(f.at("x", 0, 0), Some(-0.5));
        assert_eq!(f.at("y", 0, 0), Some(-0.25));
        assert_eq!(f.at("z", 1, 1), Some(4.0));
        let want = (0.25f32 + 0.0625 + 1.0).sqrt();
        assert!((f.at("range", 0, 0).unwrap() - want).abs() < 1e-6);
        assert_eq!(f.at("amplitude", 1, 0), Some(200.0));
        assert_eq!(f.at("confidence", 0, 1), Some(5.0));
    }

    #[test]
    fn errors_name_file_line_and_expectation() {
        let text = tiny(&["% Calibrated Distance", "1 2", "3 4", "% Calibrated xVector", "1 2", "3"]);
        let e = parse_mesa(&text, Path::new("t.dat")).unwrap_err().to_string();
        assert_eq!(e, "t.dat:6: block `Calibrated xVector`: 1 numbers in this row, expected 2");
        let text = tiny(&["% Calibrated Distance", "1 2", "3 x4"]);
        let e = parse_mesa(&text, Path::new("t.dat")).unwrap_err().to_string();
        assert_eq!(e, "t.dat:3: column 2: `x4` is not a number (block `Calibrated Distance`)");
        let text = tiny(&["% Calibrated Distance", "1 2", "3 4"]);
        let e = parse_mesa(&text, Path::new("t.dat")).unwrap_err().to_string();
        assert_eq!(e, "t.dat:1: no `% Calibrated xVector` block");
        let e = parse_mesa("1 2\n", Path::new("t.dat")).unwrap_err().to_string();
        assert_eq!(e, "t.dat:1: data before the first `%` block header");
    }

    #[test]
    fn missing_file_is_an_io_error_with_its_path() {
        let e = read_mesa(Path::new("/nonexistent/frm.dat")).unwrap_err().to_string();
        assert!(e.starts_with("/nonexistent/frm.dat: "), "{e}");
    }
}
