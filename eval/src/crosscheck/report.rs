//! The report's outputs besides report.json: the difference maps, the raw
//! range-error images and the one-screen summary.

use serde_json::Value;
use std::path::Path;
use tofpipe_core::error::CoreError;
use tofpipe_core::fsutil::write_atomic_with;

use super::compare::{AMPLITUDE_TOL_REL, DEPTH_TOL_MM};

/// Diverging colour map (blue - white - red) of `v / scale`; pixels
/// `!valid` are grey.
pub fn write_diff_png(path: &Path, w: usize, h: usize, v: &[f64], valid: &[bool], scale: f64) -> Result<(), String> {
    let mut img = image::RgbImage::new(w as u32, h as u32);
    for i in 0..w * h {
        let px = if !valid[i] {
            [96, 96, 96]
        } else {
            let x = (v[i] / scale).clamp(-1.0, 1.0);
            let a = (255.0 * (1.0 - x.abs())).round() as u8;
            if x >= 0.0 { [255, a, a] } else { [a, a, 255] }
        };
        img.put_pixel((i % w) as u32, (i / w) as u32, image::Rgb(px));
    }
    write_atomic_with(path, |tmp| {
        img.save_with_format(tmp, image::ImageFormat::Png)
            .map_err(|e| CoreError::Invalid { path: tmp.to_path_buf(), message: e.to_string() })
    })
    .map_err(|e| e.to_string())
}

/// Raw little-endian f32 image (row-major), written atomically.
pub(super) fn write_f32(path: &Path, v: &[f64]) -> Result<(), String> {
    let bytes: Vec<u8> = v.iter().flat_map(|&x| (x as f32).to_le_bytes()).collect();
    tofpipe_core::fsutil::write_atomic(path, &bytes).map_err(|e| e.to_string())
}

/// One screen of text from a report.
pub fn summary(r: &Value, out: &Path, seconds: f64) -> String {
    let g = |k: &str| r[k].as_f64().unwrap_or(f64::NAN);
    let mut s = format!(
        "crosscheck {} frame {} ({} triangles, sagitta {:.1} um, bulge {:.1} um) in {:.0} s: {}\n",
        r["scene"].as_str().unwrap_or("?"),
        r["frame"],
        r["triangles"],
        g("sagitta_mm") * 1e3,
        g("bulge_mm") * 1e3,
        seconds,
        if r["agree"].as_bool() == Some(true) { "AGREE" } else { "MISMATCH" }
    );
    s += &format!(
        "  depth, shared mesh:   max |diff| {:.4} mm (tol {DEPTH_TOL_MM}), {} crack pixels (edge leaks, raw max {:.1} mm)\n",
        g("depth_max_abs_mm"),
        r["depth_crack_pixels"],
        g("depth_max_abs_mm_including_cracks")
    );
    s += &format!(
        "  depth, analytic:      normal gap {:.4}..{:.4} mm (-{:.4}..{:.4}), max |diff| along ray {:.3} mm, {} pixels see another surface, {} at opening rims\n",
        g("depth_analytic_normal_gap_min_mm"),
        g("depth_analytic_normal_gap_max_mm"),
        g("bulge_mm"),
        g("sagitta_mm"),
        g("depth_analytic_max_abs_mm"),
        r["depth_analytic_other_surface_pixels"],
        r["depth_analytic_opening_rim_pixels"]
    );
    s += &format!(
        "  amplitude (scale {}): max rel {:.2e} (tol {AMPLITUDE_TOL_REL}), fitted scale {:.6}, {} outlier pixels; analytic p95 rel {:.2e}\n",
        g("amplitude_scale"),
        g("amplitude_max_rel"),
        g("amplitude_scale_fitted_median"),
        r["amplitude_outlier_pixels"],
        g("amplitude_analytic_p95_rel")
    );
    s += "  multipath range error, image mean (mm, jackknife)  tofpipe    mitsuba     |diff| mean  p95   regions\n";
    if let Some(m) = r["multipath"].as_object() {
        for (k, v) in m {
            let f = |x: &str| v[x].as_f64().unwrap_or(f64::NAN);
            s += &format!(
                "    {:10} (tof {} / mi {:2}) {:7.2} +- {:.2}  {:7.2} +- {:.2}   {:6.2} {:6.2}  {}\n",
                k,
                v["tofpipe_bounces"],
                v["mitsuba_max_depth"],
                f("tofpipe_mean_range_error_mm"),
                f("tofpipe_mean_range_error_se_mm"),
                f("mitsuba_mean_range_error_mm"),
                f("mitsuba_mean_range_error_se_mm"),
                f("multipath_mean_abs_diff_mm"),
                f("multipath_p95_abs_diff_mm"),
                if v["all_regions_within"].as_bool() == Some(true) {
                    "all within"
                } else if v["checked"].as_bool() == Some(true) {
                    "OUTSIDE"
                } else {
                    "differ (reported only)"
                }
            );
        }
    }
    if let Some(m) = r["multipath"].as_object() {
        for (k, v) in m {
            if let Some(w) = v["worst_region"].as_str() {
                s += &format!(
                    "    {k:10} worst region {w}{}\n",
                    if v["all_regions_noise_small_enough"].as_bool() == Some(false) {
                        " [some regions too noisy or unconverged to judge]"
                    } else {
                        ""
                    }
                );
            }
        }
    }
    // Object scenes: the solids and the corners where they meet a plane.
    if let Some(m) = r["multipath"].as_object() {
        for (k, v) in m {
            let Some(regs) = v["regions"].as_object() else { continue };
            let cells: Vec<String> = regs
                .iter()
                .filter(|(name, _)| name.as_str() == "objects" || name.starts_with("object_corners_"))
                .map(|(name, x)| {
                    let f = |key: &str| x[key].as_f64().unwrap_or(f64::NAN);
                    format!(
                        "{name} {:.2} / {:.2} mm (diff {:+.2}, tol {:.2})",
                        f("tofpipe_mean_mm"),
                        f("mitsuba_mean_mm"),
                        f("diff_mm"),
                        f("tolerance_mm")
                    )
                })
                .collect();
            if !cells.is_empty() {
                s += &format!("    {k:10} {}\n", cells.join(", "));
            }
        }
    }
    if let Some(t) = r["timing"].as_object() {
        s += &format!(
            "  time to {} mm per-pixel noise (median pixel), one bounce, {} draws per point, {} threads, {}:\n",
            t["target_mm"],
            t["draws"],
            t["machine_after"]["threads"],
            t["machine_after"]["cpu"].as_str().unwrap_or("?")
        );
        for key in ["tofpipe_mesh_subpixel", "tofpipe_analytic_centre", "mitsuba", "mitsuba_indirect_only"] {
            let c = &t[key];
            let pts: Vec<String> = c["points"]
                .as_array()
                .map(|a| {
                    a.iter()
                        .map(|p| {
                            format!(
                                "S={} {:.2} mm {:.2} s",
                                p["spp"],
                                p["pixel_noise_median_mm"].as_f64().unwrap_or(f64::NAN),
                                p["seconds_per_frame"].as_f64().unwrap_or(f64::NAN)
                            )
                        })
                        .collect()
                })
                .unwrap_or_default();
            let interp =
                match (c["spp_to_target_median_pixel_interpolated"].as_f64(), c["seconds_to_target_median_pixel_interpolated"].as_f64()) {
                    (Some(s), Some(t)) => format!("; interpolated S = {s:.0}, {t:.2} s"),
                    _ => String::new(),
                };
            s += &format!(
                "    {key:24} 1/sqrt(S) law: S = {:6.0}, {:7.2} s per frame{interp} (exponent {:.2}; {})\n",
                c["spp_to_target_median_pixel"].as_f64().unwrap_or(f64::NAN),
                c["seconds_to_target_median_pixel"].as_f64().unwrap_or(f64::NAN),
                c["noise_exponent"].as_f64().unwrap_or(f64::NAN),
                pts.join(", ")
            );
        }
    }
    if let Some(f) = r["failures"].as_array() {
        for x in f.iter().take(6) {
            s += &format!("  FAIL {}\n", x.as_str().unwrap_or(""));
        }
    }
    s += &format!("  report: {}/report.json, maps: *_diff.png", out.display());
    s
}
