//! The timing measurement: each renderer's time to a per-pixel noise
//! target of the one-bounce multipath range error.

use serde_json::{Value, json};
use tofpipe_sim::geometry::SceneGeometry;
use tofpipe_sim::mesh::Mesh;
use tofpipe_sim::profile::CameraProfile;
use tofpipe_sim::render::Renderer;
use tofpipe_sim::scene::Scene;

use super::Options;
use super::images::{Passes, Side};
use super::range_error::{Use, range_error};
use super::settings::SUBPIXEL_N;
use super::stats::quantile;
use crate::bench::{self, NoisePoint};

/// Per-pixel noise target of the timing measurement ("the time
/// each renderer needs for the one-bounce multipath phasor of
/// straight.toml at 2 mm per-pixel noise").
pub const TIMING_TARGET_MM: f64 = 2.0;

/// One renderer's timing curve as JSON: the points, the noise exponent
/// between the first and the last point (-0.5 for the 1/sqrt(S) law; a
/// stratified estimate such as tofpipe's falls faster), the samples and
/// seconds per frame to the target by the 1/sqrt(S) law from the last
/// point, and, where two measured points bracket the target, by log-log
/// interpolation between them.
fn timing_curve(points: &[NoisePoint], what: &str) -> Value {
    let pts: Vec<Value> = points.iter().map(|p| json!({"spp": p.spp, "seconds_per_frame": p.seconds_per_frame, "pixel_noise_median_mm": p.median_mm, "pixel_noise_p95_mm": p.p95_mm, "mean_range_error_mm": p.mean_error_mm})).collect();
    let (Some(first), Some(last)) = (points.first(), points.last()) else { return json!({"what": what, "points": pts}) };
    let exponent =
        if last.spp != first.spp { (last.median_mm / first.median_mm).ln() / (last.spp as f64 / first.spp as f64).ln() } else { f64::NAN };
    let (s_med, t_med) = last.at_target(last.median_mm, TIMING_TARGET_MM);
    let (s_p95, t_p95) = last.at_target(last.p95_mm, TIMING_TARGET_MM);
    let bracket = points
        .windows(2)
        .find(|w| w[0].median_mm >= TIMING_TARGET_MM && w[1].median_mm <= TIMING_TARGET_MM && w[1].spp > w[0].spp)
        .map(|w| {
            let (a, b) = (&w[0], &w[1]);
            let ls = (b.spp as f64 / a.spp as f64).ln();
            let s = a.spp as f64 * ((a.median_mm / TIMING_TARGET_MM).ln() / (a.median_mm / b.median_mm).ln() * ls).exp();
            let t = a.seconds_per_frame * (s / a.spp as f64).powf((b.seconds_per_frame / a.seconds_per_frame).ln() / ls);
            (s, t)
        });
    json!({
        "what": what, "points": pts, "noise_exponent": exponent,
        "spp_to_target_median_pixel": s_med, "seconds_to_target_median_pixel": t_med,
        "spp_to_target_p95_pixel": s_p95, "seconds_to_target_p95_pixel": t_p95,
        "spp_to_target_median_pixel_interpolated": bracket.map(|b| b.0), "seconds_to_target_median_pixel_interpolated": bracket.map(|b| b.1),
    })
}

/// Mitsuba's timing renders as noise points (the measurement of
/// [`bench::multipath_noise`]: per-pixel standard deviation over the draws of
/// the range error; its median and 95th percentile over the pixels hit).
/// `indirect_only`: the noise of the indirect light alone (the grid's direct
/// light plus the difference of the whole and the direct-only render from
/// the same camera rays), timed as both renders; otherwise the whole
/// phasor as one render gives it, whose noise also holds that of where in
/// the pixel the samples fell.
fn mitsuba_noise_points(mi: &Side, grid: &Passes, spps: &[u32], f: f64, indirect_only: bool) -> Vec<NoisePoint> {
    let px: Vec<usize> = (0..mi.depth.len()).filter(|&i| mi.depth[i] > 0.0).collect();
    spps.iter()
        .zip(mi.timing.iter().zip(&mi.timing_direct))
        .map(|(&spp, (w, d))| {
            let mut p = w.clone();
            let mut secs = w.pass_seconds.clone();
            if indirect_only {
                for k in 0..p.re.len() {
                    for i in 0..p.re[k].len() {
                        p.re[k][i] += grid.re[0][i] - d.re[k][i];
                        p.im[k][i] += grid.im[0][i] - d.im[k][i];
                    }
                }
                secs = secs.iter().zip(&d.pass_seconds).map(|(a, b)| a + b).collect();
            }
            let draws: Vec<Vec<f64>> = (0..p.re.len()).map(|k| range_error(&p, &mi.direct_range, f, Use::Only(k))).collect();
            let m = draws.len() as f64;
            let mut sd: Vec<f64> = px
                .iter()
                .map(|&i| {
                    let mu = draws.iter().map(|d| d[i]).sum::<f64>() / m;
                    (draws.iter().map(|d| (d[i] - mu).powi(2)).sum::<f64>() / (m - 1.0)).sqrt() * 1e3
                })
                .collect();
            let mean_err = draws.iter().map(|d| px.iter().map(|&i| d[i]).sum::<f64>()).sum::<f64>() / (m * px.len() as f64) * 1e3;
            sd.sort_by(f64::total_cmp);
            NoisePoint {
                spp,
                seconds_per_frame: quantile(secs, 0.5),
                median_mm: sd[sd.len() / 2],
                p95_mm: sd[sd.len() * 95 / 100],
                mean_error_mm: mean_err,
            }
        })
        .collect()
}

fn machine() -> Value {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| t.lines().find(|l| l.starts_with("model name")).and_then(|l| l.split_once(':')).map(|(_, v)| v.trim().to_string()));
    let load = std::fs::read_to_string("/proc/loadavg").ok().map(|t| t.split_whitespace().take(3).collect::<Vec<_>>().join(" "));
    json!({"cpu": cpu, "threads": rayon::current_num_threads(), "load_average_1_5_15_min": load})
}

/// The timing measurement: for each renderer the per-pixel noise (median
/// pixel) of the one-bounce multipath range error against samples per
/// pixel and seconds per frame, and the extrapolated samples and seconds
/// to TIMING_TARGET_MM. tofpipe is measured by [`bench::multipath_noise`] as
/// compared here (shared mesh, 4 x 4 sub-pixel grid, which Mitsuba's
/// random positions in the pixel also integrate) and as `tofpipe bench
/// --multipath 1` runs it (analytic geometry, pixel centre).
pub(super) fn timing(scene: &Scene, mesh: &Mesh, opt: &Options, mi: &Side, f: f64) -> Result<Value, String> {
    let e = |e: tofpipe_sim::SimError| e.to_string();
    let before = machine();
    let sub = ["sensor.subpixel.enabled=true".to_string(), format!("sensor.subpixel.n={SUBPIXEL_N}")];
    // Each point in turn, up to the first below the target (the target is
    // then bracketed; larger S would only cost time).
    let curve = |r: &mut Renderer| -> Result<Vec<NoisePoint>, String> {
        let mut pts = Vec::new();
        for &s in &opt.timing {
            pts.extend(bench::multipath_noise(r, opt.frame, 1, &[s], opt.timing_draws).map_err(|e| e.to_string())?);
            if pts.last().is_some_and(|p| p.median_mm < TIMING_TARGET_MM) {
                break;
            }
        }
        Ok(pts)
    };
    let mut rm = Renderer::with_geometry(scene, CameraProfile::load("ideal", &sub).map_err(e)?, SceneGeometry::from_mesh_sided(mesh, true))
        .map_err(e)?;
    let tm = curve(&mut rm)?;
    let mut ra = Renderer::new(scene, CameraProfile::load("ideal", &[]).map_err(e)?).map_err(e)?;
    let ta = curve(&mut ra)?;
    let mp = mitsuba_noise_points(mi, &mi.grid_direct, &opt.timing, f, false);
    let mpi = mitsuba_noise_points(mi, &mi.grid_direct, &opt.timing, f, true);
    Ok(json!({
        "target_mm": TIMING_TARGET_MM,
        "bounces": 1,
        "draws": opt.timing_draws,
        "machine_before": before,
        "machine_after": machine(),
        "tofpipe_mesh_subpixel": timing_curve(&tm, "tofpipe, shared mesh, 4 x 4 sub-pixel grid (as compared), seconds per frame of Renderer::render"),
        "tofpipe_analytic_centre": timing_curve(&ta, "tofpipe, analytic geometry, pixel centre (tofpipe bench --multipath 1), seconds per frame of Renderer::render"),
        "mitsuba": timing_curve(&mp, "Mitsuba transient_path max_depth 3 + phasor_hdr_film, independent sampler (random positions in the pixel), median seconds of mi.render per draw"),
        "mitsuba_indirect_only": timing_curve(&mpi, "Mitsuba as above, the indirect light alone (whole minus direct-only render from the same camera rays, plus the 4 x 4 grid's direct light), median seconds of both renders per draw"),
    }))
}
