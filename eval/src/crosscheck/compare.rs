//! The comparison of tofpipe with Mitsuba: the must-show checks (depth,
//! direct amplitude, multipath range error), their tolerances and the
//! report's figures.

use serde_json::{Value, json};

use super::images::{Frame, Side};
use super::object_regions::CORNER_REGION_PREFIX;
use super::range_error::ErrorImages;
use super::regions::{depth_edges, regions};
use super::settings::Setting;
use super::stats::{mean, per_pass_pixel_noise, quantile, region_stat};

/// Tolerances of the cross-check.
pub const DEPTH_TOL_MM: f64 = 0.5;
pub const AMPLITUDE_TOL_REL: f64 = 0.005;
pub const MULTIPATH_TOL_MM: f64 = 1.0;
pub const MULTIPATH_TOL_REL: f64 = 0.05;
/// Round-off allowance of the analytic depth check on top of the sagitta
/// (Mitsuba intersects in f32: ~1e-6 relative, a few um at 3 m).
pub const ANALYTIC_SLACK_MM: f64 = 0.05;
/// Pixels whose centre ray one renderer sees pass through the mesh and
/// the other not, allowed as a fraction of the image: Mitsuba's f32
/// ray-triangle test is not watertight, and on the axis of a straight pipe
/// the rays of the image diagonals run exactly along the quads' diagonal
/// edges (about 20 such pixels of 25 344 in `straight.toml`, 18 to 26
/// depending on the tessellation).
pub const EDGE_CRACK_MAX_FRACTION: f64 = 5e-3;
/// Direct-amplitude outlier pixels allowed, as a fraction of the image.
pub const AMPLITUDE_OUTLIER_MAX_FRACTION: f64 = 1e-3;

/// The comparison of tofpipe (`mesh` on the shared triangles, `analytic`
/// on its own geometry) with Mitsuba (`mi`). Returns the report; its
/// `agree` is false when any must-show check fails.
pub fn compare(fr: &Frame, mesh: &Side, analytic: &Side, mi: &Side, sets: &[Setting], check_regions: bool) -> Value {
    let n = fr.width * fr.height;
    let f = fr.modulation_hz;
    let mut failures: Vec<String> = Vec::new();
    // Depth on the shared mesh.
    let hit = |s: &Side, i: usize| s.depth[i] > 0.0;
    let hit_mismatch = (0..n).filter(|&i| hit(mesh, i) != hit(mi, i)).count();
    let both_all: Vec<usize> = (0..n).filter(|&i| hit(mesh, i) && hit(mi, i)).collect();
    let depth_max_raw = both_all.iter().map(|&i| (mesh.depth[i] - mi.depth[i]).abs() * 1e3).fold(0.0, f64::max);
    // Crack pixels: the ray slips through a shared triangle edge in one
    // renderer (and hits whatever lies behind, or nothing).
    let crack: Vec<bool> =
        (0..n).map(|i| hit(mesh, i) != hit(mi, i) || (hit(mesh, i) && (mesh.depth[i] - mi.depth[i]).abs() * 1e3 > DEPTH_TOL_MM)).collect();
    let cracks = crack.iter().filter(|&&c| c).count();
    let both: Vec<usize> = both_all.iter().copied().filter(|&i| !crack[i]).collect();
    let depth_diff: Vec<f64> = (0..n).map(|i| if hit(mesh, i) && hit(mi, i) { mesh.depth[i] - mi.depth[i] } else { 0.0 }).collect();
    let depth_abs: Vec<f64> = both.iter().map(|&i| depth_diff[i].abs() * 1e3).collect();
    let depth_max = depth_abs.iter().cloned().fold(0.0, f64::max);
    if depth_max > DEPTH_TOL_MM || cracks as f64 > EDGE_CRACK_MAX_FRACTION * n as f64 {
        failures.push(format!("depth: max |diff| {depth_max:.3} mm (tolerance {DEPTH_TOL_MM}) outside {cracks} crack pixels (at most {:.0} allowed; raw max {depth_max_raw:.1} mm)", EDGE_CRACK_MAX_FRACTION * n as f64));
    }
    // Depth of the analytic geometry: inside the true surface by at most
    // the sagitta, measured along the surface normal, where both see the
    // same surface (junction openings are cut to within one facet).
    // Pixels at junction-opening rims, where the mesh's cut (to within one
    // facet) shows another surface than the exact cut, are counted apart:
    // a gap over 1 mm along the normal.
    // Both must see the same surface: the same label, and the same owner
    // with normals within the facets' tilt (object scenes: every object is
    // labelled "object", a cylinder's cap and side are one object).
    let candidates: Vec<usize> =
        both.iter().copied().filter(|&i| hit(analytic, i) && fr.label_analytic[i] == fr.label[i] && fr.same_surface[i]).collect();
    let rim = |i: usize| ((analytic.depth[i] - mi.depth[i]) * fr.cos_analytic[i]).abs() > 1e-3;
    let rims = candidates.iter().filter(|&&i| rim(i)).count();
    let same: Vec<usize> = candidates.iter().copied().filter(|&i| !rim(i)).collect();
    let gaps: Vec<f64> = same.iter().map(|&i| (analytic.depth[i] - mi.depth[i]) * fr.cos_analytic[i] * 1e3).collect();
    let gap_max = gaps.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let gap_min = gaps.iter().cloned().fold(f64::INFINITY, f64::min);
    let an_abs_max = same.iter().map(|&i| (analytic.depth[i] - mi.depth[i]).abs() * 1e3).fold(0.0, f64::max);
    let (sag_mm, bulge_mm) = (fr.sagitta_m * 1e3, fr.bulge_m * 1e3);
    if gap_max > sag_mm + ANALYTIC_SLACK_MM || gap_min < -bulge_mm - ANALYTIC_SLACK_MM || rims as f64 > 0.01 * n as f64 {
        failures.push(format!("analytic depth: normal gap {gap_min:.4}..{gap_max:.4} mm outside -{bulge_mm:.4}..{sag_mm:.4} mm (bulge..sagitta) or {rims} opening-rim pixels (at most 1 %)"));
    }
    // Direct amplitude, global scale fixed by the units: 1.
    let scale = 1.0;
    let lit: Vec<usize> = both.iter().copied().filter(|&i| mesh.direct[i] > 0.0).collect();
    let amp_rel: Vec<f64> =
        (0..n).map(|i| if mesh.direct[i] > 0.0 && hit(mi, i) { mi.direct[i] * scale / mesh.direct[i] - 1.0 } else { 0.0 }).collect();
    let amp_abs: Vec<f64> = lit.iter().map(|&i| amp_rel[i].abs()).collect();
    let amp_max_raw = amp_abs.iter().cloned().fold(0.0, f64::max);
    // Outlier pixels (single pixels at junction-opening rims, where facets
    // of two pipes cross and the two renderers' shadow-ray offsets decide
    // differently whether the emitter is visible) are counted apart.
    let amp_outliers = amp_abs.iter().filter(|&&a| a > AMPLITUDE_TOL_REL).count();
    let amp_abs: Vec<f64> = amp_abs
        .into_iter()
        .filter(|&a| a <= AMPLITUDE_TOL_REL || amp_outliers as f64 > AMPLITUDE_OUTLIER_MAX_FRACTION * n as f64)
        .collect();
    let amp_max = amp_abs.iter().cloned().fold(0.0, f64::max);
    let fitted = quantile(lit.iter().map(|&i| mi.direct[i] / mesh.direct[i]).collect(), 0.5);
    if amp_max > AMPLITUDE_TOL_REL {
        failures.push(format!("amplitude: max relative diff {amp_max:.5} (tolerance {AMPLITUDE_TOL_REL})"));
    }
    let an_lit: Vec<usize> = same.iter().copied().filter(|&i| analytic.direct[i] > 0.0).collect();
    let an_amp: Vec<f64> = an_lit.iter().map(|&i| (mi.direct[i] / analytic.direct[i] - 1.0).abs()).collect();
    // Multipath.
    let edge = depth_edges(fr, &analytic.depth);
    let edges = edge.iter().filter(|&&e| e).count();
    let valid: Vec<bool> = (0..n).map(|i| hit(mesh, i) && hit(mi, i) && !crack[i] && !edge[i] && mesh.direct[i] > 0.0).collect();
    let edge_px: Vec<usize> = (0..n).filter(|&i| edge[i] && hit(mesh, i) && hit(mi, i) && !crack[i] && mesh.direct[i] > 0.0).collect();
    let regs = regions(fr, &valid);
    let mut mp = serde_json::Map::new();
    for (s, set) in sets.iter().enumerate() {
        let (Some(tp), Some(mp_mi)) = (mesh.multipath.get(s), mi.multipath.get(s)) else { continue };
        if regs.is_empty() {
            failures.push(format!("{}: no pixels to compare", set.key));
            continue;
        }
        let (e_tof, e_mi) = (ErrorImages::new(tp, &mesh.direct_range, f), ErrorImages::new(mp_mi, &mi.direct_range, f));
        let diff: Vec<f64> = (0..n).map(|i| if valid[i] { e_tof.all[i] - e_mi.all[i] } else { 0.0 }).collect();
        let absd: Vec<f64> = (0..n).filter(|&i| valid[i]).map(|i| diff[i].abs() * 1e3).collect();
        let image_px = &regs[0].1;
        let (noise_tof, noise_mi) =
            (per_pass_pixel_noise(&e_tof.per_pass, image_px) * 1e3, per_pass_pixel_noise(&e_mi.per_pass, image_px) * 1e3);
        let mut rows = serde_json::Map::new();
        let mut ok_all = true;
        let mut meaningful_all = true;
        let mut worst: Option<(f64, String)> = None;
        for (name, px) in &regs {
            let (t, m) = (region_stat(&e_tof, px), region_stat(&e_mi, px));
            let tol = (MULTIPATH_TOL_MM * 1e-3).max(MULTIPATH_TOL_REL * m.mean.abs());
            let d = t.mean - m.mean;
            let sigma = t.se.hypot(m.se);
            let ok = d.abs() <= tol;
            // Meaningful: the noise of the difference is under a third of
            // the tolerance, and neither side's bias correction exceeds a
            // third of it (the correction removes the O(1/N) bias; where it
            // is large the next order may not be negligible).
            let meaningful = 3.0 * sigma <= tol && 3.0 * t.bias.abs().max(m.bias.abs()) <= tol;
            ok_all &= ok;
            meaningful_all &= meaningful;
            let line = format!(
                "{name}: tofpipe {:.2} +- {:.2} mm vs mitsuba {:.2} +- {:.2} mm (diff {:+.2}, tolerance {:.2})",
                t.mean * 1e3,
                t.se * 1e3,
                m.mean * 1e3,
                m.se * 1e3,
                d * 1e3,
                tol * 1e3
            );
            if worst.as_ref().is_none_or(|(r, _)| d.abs() / tol > *r) {
                worst = Some((d.abs() / tol, line.clone()));
            }
            rows.insert(
                name.clone(),
                json!({
                    "pixels": px.len(),
                    "tofpipe_mean_mm": t.mean * 1e3, "tofpipe_se_mm": t.se * 1e3, "tofpipe_bias_correction_mm": t.bias * 1e3,
                    "tofpipe_plain_mean_mm": t.plain * 1e3, "tofpipe_plain_se_mm": t.plain_se * 1e3,
                    "mitsuba_mean_mm": m.mean * 1e3, "mitsuba_se_mm": m.se * 1e3, "mitsuba_bias_correction_mm": m.bias * 1e3,
                    "mitsuba_plain_mean_mm": m.plain * 1e3, "mitsuba_plain_se_mm": m.plain_se * 1e3,
                    "diff_mm": d * 1e3, "diff_sigma_mm": sigma * 1e3, "tolerance_mm": tol * 1e3,
                    "within": ok, "noise_small_enough": meaningful,
                }),
            );
            // The image mean is always checked, and so are the corners
            // where a table meets the objects on it (near the camera and
            // thousands of pixels: as well converged as the image mean at
            // the samples that leave far regions biased).
            if set.checked && !ok && (check_regions || name == "image" || name.starts_with(CORNER_REGION_PREFIX)) {
                failures.push(format!("{} {line}", set.key));
            }
        }
        let img = &rows["image"];
        mp.insert(
            set.key.to_string(),
            json!({
                "tofpipe_bounces": set.tof_bounces, "mitsuba_max_depth": set.mi_max_depth, "checked": set.checked,
                "tofpipe_spp": tp.spp_per_pass as usize * tp.re.len(), "tofpipe_passes": tp.re.len(), "tofpipe_seconds": tp.seconds,
                "mitsuba_spp": mp_mi.spp_per_pass as usize * mp_mi.re.len(), "mitsuba_passes": mp_mi.re.len(), "mitsuba_seconds": mp_mi.seconds,
                "multipath_mean_abs_diff_mm": mean(&absd), "multipath_p95_abs_diff_mm": quantile(absd.clone(), 0.95),
                "tofpipe_mean_range_error_mm": img["tofpipe_mean_mm"], "tofpipe_mean_range_error_se_mm": img["tofpipe_se_mm"],
                "mitsuba_mean_range_error_mm": img["mitsuba_mean_mm"], "mitsuba_mean_range_error_se_mm": img["mitsuba_se_mm"],
                "tofpipe_pixel_noise_median_mm": noise_tof / (tp.re.len() as f64).sqrt(),
                "mitsuba_pixel_noise_median_mm": noise_mi / (mp_mi.re.len() as f64).sqrt(),
                "tofpipe_pixel_noise_per_pass_mm": noise_tof, "mitsuba_pixel_noise_per_pass_mm": noise_mi,
                "all_regions_within": ok_all, "all_regions_noise_small_enough": meaningful_all,
                "depth_edge_pixels": edge_px.len(),
                "depth_edge_tofpipe_mean_mm": edge_px.iter().map(|&i| e_tof.all[i]).sum::<f64>() / edge_px.len().max(1) as f64 * 1e3,
                "depth_edge_mitsuba_mean_mm": edge_px.iter().map(|&i| e_mi.all[i]).sum::<f64>() / edge_px.len().max(1) as f64 * 1e3,
                "worst_region": worst.map(|w| w.1),
                "regions": rows,
            }),
        );
    }
    json!({
        "agree": failures.is_empty(),
        "failures": failures,
        "pixels": n,
        "depth_max_abs_mm": depth_max,
        "depth_p95_abs_mm": quantile(depth_abs, 0.95),
        "depth_hit_mismatch_pixels": hit_mismatch,
        "depth_crack_pixels": cracks,
        "depth_max_abs_mm_including_cracks": depth_max_raw,
        "multipath_depth_edge_pixels": edges,
        "multipath_checks": if check_regions { "image and regions" } else { "image mean and object corners (other regions reported)" },
        "depth_analytic_max_abs_mm": an_abs_max,
        "depth_analytic_normal_gap_min_mm": gap_min,
        "depth_analytic_normal_gap_max_mm": gap_max,
        "depth_analytic_compared_pixels": same.len(),
        "depth_analytic_other_surface_pixels": both.len() - candidates.len(),
        "depth_analytic_opening_rim_pixels": rims,
        "sagitta_mm": sag_mm,
        "bulge_mm": bulge_mm,
        "amplitude_scale": scale,
        "amplitude_scale_fitted_median": fitted,
        "amplitude_max_rel": amp_max,
        "amplitude_outlier_pixels": amp_outliers,
        "amplitude_max_rel_including_outliers": amp_max_raw,
        "amplitude_p95_rel": quantile(amp_abs, 0.95),
        "amplitude_analytic_max_rel": an_amp.iter().cloned().fold(0.0, f64::max),
        "amplitude_analytic_p95_rel": quantile(an_amp, 0.95),
        "multipath": mp,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::crosscheck::fixtures::{frame, side};
    use crate::crosscheck::settings::settings;

    #[test]
    fn identical_renders_agree_and_deliberate_errors_are_caught() {
        let (w, h, f) = (40, 30, 20e6);
        let fr = frame(w, h);
        let sets = &settings(8, false)[..2];
        let good = side(w, h, f, 0.0, 0.5, 0.0);
        let r = compare(&fr, &good, &good, &good, sets, true);
        assert_eq!(r["agree"], true, "{r:#}");
        assert!(r["depth_max_abs_mm"].as_f64().unwrap() < 1e-9);
        assert!((r["multipath"]["bounces_1"]["mitsuba_mean_range_error_mm"].as_f64().unwrap() - 50.0).abs() < 1e-3, "{r:#}");
        // A wrong albedo on one side.
        let r = compare(&fr, &good, &good, &side(w, h, f, 0.0, 0.55, 0.0), sets, true);
        assert_eq!(r["agree"], false);
        assert!(r["amplitude_max_rel"].as_f64().unwrap() > 0.09);
        // A camera 1 cm off: every depth 1 cm longer.
        let r = compare(&fr, &good, &good, &side(w, h, f, 0.01, 0.5, 0.0), sets, true);
        assert_eq!(r["agree"], false);
        assert!((r["depth_max_abs_mm_including_cracks"].as_f64().unwrap() - 10.0).abs() < 1e-6);
        // A multipath error 10 % larger (5 mm of 50): outside max(1 mm, 5 %).
        let r = compare(&fr, &good, &good, &side(w, h, f, 0.0, 0.5, 0.005), sets, true);
        assert_eq!(r["agree"], false, "{r:#}");
        assert!(r["failures"].as_array().unwrap().iter().any(|x| x.as_str().unwrap().starts_with("bounces_1 image")));
    }

    /// A multipath error of 5 mm (55 mm for 50) on a tenth of the pixels moves
    /// the image mean by 0.5 mm (inside its 2.6 mm tolerance): checking
    /// the image mean only, it is caught where those pixels are a corner
    /// region and only reported where they are another object region.
    #[test]
    fn corner_regions_are_checked_with_the_image_mean() {
        let (w, h, f) = (40, 30, 20e6);
        let n = w * h;
        let sets = &settings(8, false)[..2];
        let good = side(w, h, f, 0.0, 0.5, 0.0);
        let off = side(w, h, f, 0.0, 0.5, 0.005);
        let mask: Vec<bool> = (0..n).map(|i| i % 10 == 3).collect();
        let mut bad = good.clone();
        for (b, o) in bad.multipath.iter_mut().zip(&off.multipath) {
            for (k, (re, im)) in b.re.iter_mut().zip(b.im.iter_mut()).enumerate() {
                for i in (0..n).filter(|&i| mask[i]) {
                    re[i] = o.re[k][i];
                    im[i] = o.im[k][i];
                }
            }
        }
        for (name, caught) in [("object_corners_table", true), ("object_sphere", false)] {
            let mut fr = frame(w, h);
            fr.object_regions = vec![(name.to_string(), mask.clone())];
            let r = compare(&fr, &good, &good, &bad, sets, false);
            let d = r["multipath"]["bounces_1"]["regions"][name]["diff_mm"].as_f64().unwrap();
            assert!((d + 5.0).abs() < 1e-3, "{name}: {d}");
            assert_eq!(r["agree"], !caught, "{name}: {r:#}");
            let image = r["multipath"]["bounces_1"]["regions"]["image"]["diff_mm"].as_f64().unwrap();
            assert!((image + 0.5).abs() < 1e-3, "{image}");
        }
    }
}
