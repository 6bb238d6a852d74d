//! Per-pixel range calibration: the grasping paper's stage 2 (section
//! II.B, its eq. 2). A white wall facing the camera is recorded at known
//! distances (0.5-1.25 m in the paper; `scenes/calibration_wall.toml`), and
//! each pixel gets the affine map `c = m d + o` from its measured range `d`
//! to the wall's true range `c`, fitted by least squares over the poses.
//! It takes out what stays with the pixel: the camera unit's fixed-pattern
//! offsets and gains, and to first order the wiggling over the swept
//! ranges. Applied to every frame before navigation ([`RangeCalibration::
//! apply`]), the result clamped to `[0, ambiguity range]`.
//!
//! The file (`CAL.toml`, `format = "tofpipe-range-calibration"`, `version =
//! 1`) holds the image size, the poses and ranges it was fitted on, its
//! residual before and after, and `gain` and `offset_m`, one value per
//! pixel in row-major order. A pixel seen in fewer than two poses, or at
//! one distance only, keeps `m = 1` and, where seen once, the offset of that
//! view. Stage 1 (intrinsics from checkerboard corners) and stage 3 (the
//! on-line correction to a known plane) are not part of this module.
//!
//! | key | unit | valid |
//! |---|---|---|
//! | `width`, `height` | px | 3-100 000, and `gain`, `offset_m` of `width * height` values |
//! | `gain` | | (0, 10] |
//! | `offset_m` | m | [-10, 10] |
//! | `ambiguity_m` | m | (0, 1000] |

use crate::error::{CoreError, Result};
use crate::tomldoc::TomlDoc;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// `format` of a calibration file.
pub const FORMAT: &str = "tofpipe-range-calibration";
/// `version` of a calibration file this build reads and writes.
pub const VERSION: u32 = 1;

/// A fitted per-pixel range calibration (module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RangeCalibration {
    pub format: String,
    pub version: u32,
    /// What it was fitted on (free text: the dataset and its camera).
    pub source: String,
    pub width: usize,
    pub height: usize,
    /// Unambiguous range the corrected range is clamped to (m).
    pub ambiguity_m: f64,
    /// Poses fitted on, and the nearest and farthest true range seen.
    pub poses: usize,
    pub range_min_m: f64,
    pub range_max_m: f64,
    /// RMS of `measured - true` over the fitted samples, before and after.
    pub rms_before_m: f64,
    pub rms_after_m: f64,
    /// `m` per pixel, row-major.
    pub gain: Vec<f32>,
    /// `o` per pixel (m), row-major.
    pub offset_m: Vec<f32>,
}

impl RangeCalibration {
    /// Fits `c = m d + o` per pixel over `views`, each a pair (measured
    /// range, true range) of `width * height` values; non-finite or
    /// non-positive values are left out.
    pub fn fit<'a>(
        views: impl IntoIterator<Item = (&'a [f32], &'a [f32])>,
        width: usize,
        height: usize,
        ambiguity_m: f64,
        source: &str,
    ) -> Result<Self> {
        let n = width * height;
        // Sums per pixel for the normal equations.
        let (mut k, mut sd, mut sc, mut sdd, mut sdc) = (vec![0u32; n], vec![0f64; n], vec![0f64; n], vec![0f64; n], vec![0f64; n]);
        let mut poses = 0usize;
        let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
        let mut samples: Vec<(usize, f64, f64)> = Vec::new();
        for (measured, truth) in views {
            if measured.len() != n || truth.len() != n {
                return Err(CoreError::SizeMismatch {
                    expected_w: width,
                    expected_h: height,
                    got_w: measured.len().min(truth.len()),
                    got_h: 1,
                });
            }
            poses += 1;
            for i in 0..n {
                let (d, c) = (measured[i] as f64, truth[i] as f64);
                if !(d.is_finite() && c.is_finite() && d > 0.0 && c > 0.0) {
                    continue;
                }
                k[i] += 1;
                sd[i] += d;
                sc[i] += c;
                sdd[i] += d * d;
                sdc[i] += d * c;
                lo = lo.min(c);
                hi = hi.max(c);
                samples.push((i, d, c));
            }
        }
        if samples.is_empty() {
            return Err(CoreError::Invalid {
                path: source.into(),
                message: "no pixel with both a measured and a true range: nothing to calibrate on".into(),
            });
        }
        let mut gain = vec![1.0f32; n];
        let mut offset = vec![0.0f32; n];
        for i in 0..n {
            let kf = k[i] as f64;
            if k[i] == 0 {
                continue;
            }
            let det = kf * sdd[i] - sd[i] * sd[i];
            // Distances spread by under 1 mm: one distance, offset only.
            if k[i] >= 2 && det > kf * kf * 1e-6 {
                let m = (kf * sdc[i] - sd[i] * sc[i]) / det;
                let o = (sc[i] - m * sd[i]) / kf;
                if m.is_finite() && m > 0.0 && m <= 10.0 {
                    gain[i] = m as f32;
                    offset[i] = o as f32;
                    continue;
                }
            }
            offset[i] = ((sc[i] - sd[i]) / kf) as f32;
        }
        let rms = |f: &dyn Fn(usize, f64) -> f64| {
            (samples.iter().map(|&(i, d, c)| (f(i, d) - c).powi(2)).sum::<f64>() / samples.len() as f64).sqrt()
        };
        let rms_before_m = rms(&|_, d| d);
        let rms_after_m = rms(&|i, d| gain[i] as f64 * d + offset[i] as f64);
        Ok(RangeCalibration {
            format: FORMAT.into(),
            version: VERSION,
            source: source.into(),
            width,
            height,
            ambiguity_m,
            poses,
            range_min_m: lo,
            range_max_m: hi,
            rms_before_m,
            rms_after_m,
            gain,
            offset_m: offset,
        })
    }

    /// Corrects `range` (`width * height` values) in place: `m d + o`,
    /// clamped to `[0, ambiguity_m]`; non-finite values stay as they are.
    pub fn apply(&self, range: &mut [f32]) -> Result<()> {
        if range.len() != self.gain.len() {
            return Err(CoreError::SizeMismatch { expected_w: self.width, expected_h: self.height, got_w: range.len(), got_h: 1 });
        }
        let top = self.ambiguity_m as f32;
        for ((r, &m), &o) in range.iter_mut().zip(&self.gain).zip(&self.offset_m) {
            if r.is_finite() {
                *r = (m * *r + o).clamp(0.0, top);
            }
        }
        Ok(())
    }

    /// Reads and checks a calibration file; errors name the file, the line
    /// and the key.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| CoreError::io(path, e))?;
        Self::from_toml_str(&text, path)
    }

    /// As [`RangeCalibration::load`], from text read from `path`.
    pub fn from_toml_str(text: &str, path: &Path) -> Result<Self> {
        let doc = TomlDoc::parse(text);
        let line_of = |field: &str| doc.as_ref().and_then(|d| d.line_of(field));
        let err = |field: &str, message: String| CoreError::Field {
            path: path.to_path_buf(),
            line: line_of(field),
            field: field.into(),
            message,
        };
        let cal: RangeCalibration = toml::from_str(text).map_err(|e| {
            let line = e.span().map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1);
            CoreError::Field { path: path.to_path_buf(), line, field: String::new(), message: e.message().trim().to_string() }
        })?;
        if cal.format != FORMAT {
            return Err(err("format", format!("\"{}\": expected \"{FORMAT}\" (not a range calibration)", cal.format)));
        }
        if cal.version != VERSION {
            return Err(err("version", format!("{}: this build reads version {VERSION}", cal.version)));
        }
        if !(3..=100_000).contains(&cal.width) || !(3..=100_000).contains(&cal.height) {
            return Err(err("width", format!("{} x {}: each side must be 3-100000 px", cal.width, cal.height)));
        }
        let n = cal.width * cal.height;
        for (name, len) in [("gain", cal.gain.len()), ("offset_m", cal.offset_m.len())] {
            if len != n {
                return Err(err(name, format!("{len} values: expected width * height = {n}")));
            }
        }
        if let Some((i, g)) = cal.gain.iter().enumerate().find(|(_, g)| !(g.is_finite() && **g > 0.0 && **g <= 10.0)) {
            return Err(err("gain", format!("value {i} (row {}, column {}) is {g}: valid is (0, 10]", i / cal.width, i % cal.width)));
        }
        if let Some((i, o)) = cal.offset_m.iter().enumerate().find(|(_, o)| !(o.is_finite() && o.abs() <= 10.0)) {
            return Err(err(
                "offset_m",
                format!("value {i} (row {}, column {}) is {o} m: valid is [-10, 10]", i / cal.width, i % cal.width),
            ));
        }
        if !(cal.ambiguity_m > 0.0 && cal.ambiguity_m <= 1000.0) {
            return Err(err("ambiguity_m", format!("{} m: valid is (0, 1000]", cal.ambiguity_m)));
        }
        Ok(cal)
    }

    /// Writes the calibration to `path` atomically.
    pub fn save(&self, path: &Path) -> Result<()> {
        let body = toml::to_string(self).map_err(|e| CoreError::Invalid { path: path.to_path_buf(), message: e.to_string() })?;
        let text = format!("# tofpipe per-pixel range calibration, c = gain * d + offset_m (tofpipe-core's calibration module)\n{body}");
        crate::fsutil::write_atomic(path, text.as_bytes())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// Seeded per-pixel gains and offsets, 11 distances, 2 mm noise: the
    /// fit recovers each pixel's map. Per pixel the offset's standard error
    /// is about sigma / sqrt(11) times the spread factor of the distances
    /// (0.5-1.25 m: about 4 for o, 4 / 0.25 m for m), so 1.5 cm and 0.03
    /// bound it at four standard errors; the corrected RMS must be within
    /// 20 % of the noise.
    #[test]
    fn fit_recovers_per_pixel_gain_and_offset() {
        let (w, h) = (8usize, 6usize);
        let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
        let gains: Vec<f64> = (0..w * h).map(|_| 1.0 + rng.random_range(-0.05..0.05)).collect();
        let offs: Vec<f64> = (0..w * h).map(|_| rng.random_range(-0.05..0.05)).collect();
        let mut views = Vec::new();
        for k in 0..11 {
            let c = 0.5 + 0.075 * k as f64;
            let truth: Vec<f32> = (0..w * h).map(|i| (c * (1.0 + 0.01 * i as f64)) as f32).collect();
            // measured d with c = m d + o  =>  d = (c - o) / m, plus noise.
            let meas: Vec<f32> = (0..w * h)
                .map(|i| {
                    ((truth[i] as f64 - offs[i]) / gains[i]
                        + 0.002 * rand_distr::Distribution::<f64>::sample(&rand_distr::StandardNormal, &mut rng)) as f32
                })
                .collect();
            views.push((meas, truth));
        }
        let cal = RangeCalibration::fit(views.iter().map(|(m, t)| (m.as_slice(), t.as_slice())), w, h, 7.5, "test").unwrap();
        for i in 0..w * h {
            assert!((cal.gain[i] as f64 - gains[i]).abs() < 0.03, "pixel {i}: gain {} vs {}", cal.gain[i], gains[i]);
            assert!((cal.offset_m[i] as f64 - offs[i]).abs() < 0.015, "pixel {i}: offset {} vs {}", cal.offset_m[i], offs[i]);
        }
        assert!(cal.rms_before_m > 0.02, "{}", cal.rms_before_m);
        assert!(cal.rms_after_m < 0.0024, "{}", cal.rms_after_m);
        let mut r = views[0].0.clone();
        cal.apply(&mut r).unwrap();
        let err: f64 = (r.iter().zip(&views[0].1).map(|(a, b)| ((a - b) as f64).powi(2)).sum::<f64>() / r.len() as f64).sqrt();
        assert!(err < 0.005, "{err}");
    }

    /// A pixel seen at one distance only keeps gain 1 and that view's
    /// offset; the result is clamped to the ambiguity range.
    #[test]
    fn one_distance_gives_an_offset_and_results_are_clamped() {
        let meas = vec![1.0f32; 9];
        let truth = vec![1.1f32; 9];
        let cal = RangeCalibration::fit([(meas.as_slice(), truth.as_slice())], 3, 3, 1.5, "one").unwrap();
        assert!(cal.gain.iter().all(|&g| g == 1.0));
        assert!(cal.offset_m.iter().all(|&o| (o - 0.1).abs() < 1e-6));
        let mut r = vec![1.0f32, 1.45, f32::NAN, 0.0, -0.5, 2.0, 1.0, 1.0, 1.0];
        cal.apply(&mut r).unwrap();
        assert!((r[0] - 1.1).abs() < 1e-6 && r[1] == 1.5 && r[2].is_nan() && (r[3] - 0.1).abs() < 1e-6 && r[4] == 0.0 && r[5] == 1.5);
        assert!(cal.apply(&mut [1.0f32; 4]).is_err());
    }

    /// Round trip through the file, and errors that name key and line.
    #[test]
    fn file_round_trip_and_errors() {
        let meas: Vec<f32> = (0..12).map(|i| 1.0 + i as f32 * 0.01).collect();
        let truth: Vec<f32> = meas.iter().map(|d| d * 1.02 + 0.01).collect();
        let meas2: Vec<f32> = meas.iter().map(|d| d + 0.3).collect();
        let truth2: Vec<f32> = meas2.iter().map(|d| d * 1.02 + 0.01).collect();
        let cal =
            RangeCalibration::fit([(meas.as_slice(), truth.as_slice()), (meas2.as_slice(), truth2.as_slice())], 4, 3, 7.5, "rt").unwrap();
        assert!(cal.gain.iter().all(|&g| (g - 1.02).abs() < 1e-4), "{:?}", cal.gain);
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("cal.toml");
        cal.save(&p).unwrap();
        assert_eq!(RangeCalibration::load(&p).unwrap(), cal);
        let text = std::fs::read_to_string(&p).unwrap();
        let e = RangeCalibration::from_toml_str(&text.replace("poses = 2", "poses = 2\nbogus = 1"), &p).unwrap_err().to_string();
        assert!(e.contains("cal.toml") && e.contains("bogus"), "{e}");
        let e = RangeCalibration::from_toml_str(&text.replace("width = 4", "width = 5"), &p).unwrap_err().to_string();
        assert!(e.contains("gain") && e.contains("expected width * height = 15"), "{e}");
        let e = RangeCalibration::from_toml_str(&text.replace(FORMAT, "tofpipe-map"), &p).unwrap_err().to_string();
        assert!(e.contains("cal.toml:2: format"), "{e}");
    }
}
