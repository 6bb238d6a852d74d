//! `tofpipe bench`: frames per second (frames in flight, as `render` runs
//! them) and one-frame latency of the renderer
//! (no file writing), on all cores rayon finds, release build.

use crate::error::Result;
use rayon::prelude::*;
use std::path::PathBuf;
use std::time::Instant;
use tofpipe_sim::profile::CameraProfile;
use tofpipe_sim::render::Renderer;
use tofpipe_sim::scene::Scene;

pub fn run(scenes: &[PathBuf], camera: &str, sets: &[String], seconds: f64) -> Result<String> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let scenes: Vec<PathBuf> =
        if scenes.is_empty() { vec![root.join("scenes/straight.toml"), root.join("scenes/network.toml")] } else { scenes.to_vec() };
    let mut out = format!("{} threads, camera {camera} {}\n", rayon::current_num_threads(), sets.join(" "));
    for path in scenes {
        let scene = Scene::load(&path)?;
        let profile = CameraProfile::load(camera, sets)?;
        let t0 = Instant::now();
        let r = Renderer::new(&scene, profile)?;
        let build = t0.elapsed().as_secs_f64();
        let n = r.len();
        // One ray per pixel without sub-pixel rays; with them (adaptive or
        // not) the count varies, so the figure is pixels per second.
        let pixels = r.camera.len() as f64;
        let per_second = if r.profile.sensor.subpixel_n() == 1 { "M primary rays/s" } else { "M pixels/s" };
        // Warm up, then render frames round-robin over the trajectory: one
        // at a time (each spread over all threads: the latency of a frame),
        // and several in flight as `tofpipe render` runs them (throughput).
        let _ = r.render(0, 0)?;
        let t0 = Instant::now();
        let mut frames = 0usize;
        while t0.elapsed().as_secs_f64() < seconds / 2.0 {
            let _ = r.render(frames % n, 0)?;
            frames += 1;
        }
        let latency = t0.elapsed().as_secs_f64() / frames as f64;
        let t0 = Instant::now();
        let batch = 4 * rayon::current_num_threads();
        let mut done = 0usize;
        while t0.elapsed().as_secs_f64() < seconds / 2.0 {
            (done..done + batch).into_par_iter().try_for_each(|i| r.render(i % n, 0).map(|_| ()))?;
            done += batch;
        }
        let dt = t0.elapsed().as_secs_f64();
        let fps = done as f64 / dt;
        frames += done;
        // The ray tracing alone (light + truth images), for the breakdown.
        let t1 = Instant::now();
        let mut traced = 0usize;
        while t1.elapsed().as_secs_f64() < seconds / 2.0 {
            let pose = r.pose(traced % n)?;
            let _ = r.render_light(&pose, 0, traced as u64);
            traced += 1;
        }
        let trace_ms = t1.elapsed().as_secs_f64() * 1e3 / traced as f64;
        out += &format!(
            "{}: {:.0} frames/s, {:.1} {per_second} ({} frames over the trajectory of {n}, {batch} in flight; one frame at a time {:.2} ms, of which tracing {:.2} ms; setup incl. BVH {:.1} ms)\n",
            path.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default(),
            fps,
            fps * pixels / 1e6,
            frames,
            latency * 1e3,
            trace_ms,
            build * 1e3
        );
    }
    Ok(out.trim_end().to_string())
}

/// Per-pixel noise of the one-bounce multipath range error against samples
/// per pixel, on `straight.toml`, and the time to reach `target_mm`.
///
/// For each S, `draws` frames with different seeds are rendered; the
/// per-pixel standard deviation of `range - gt.range_direct` over the draws
/// is the noise of the estimate. Reported: its median and 95th percentile
/// over the pixels, the time per frame, and the S (and time) at which the
/// median reaches the target, from the 1/sqrt(S) law.
pub fn multipath(scene: &std::path::Path, bounces: u32, spps: &[u32], draws: usize, target_mm: f64) -> Result<String> {
    let scene_file = Scene::load(scene)?;
    let profile = CameraProfile::load("ideal", &[])?;
    let mut r = Renderer::new(&scene_file, profile)?;
    let mut out = format!("{} threads, {} indirect bounce(s), {} draws per setting\n", rayon::current_num_threads(), bounces, draws);
    let points = multipath_noise(&mut r, 0, bounces, spps, draws)?;
    for p in &points {
        out += &format!(
            "S = {:5}: {:.3} s/frame, per-pixel noise median {:.2} mm, p95 {:.2} mm, mean range error {:.2} mm\n",
            p.spp, p.seconds_per_frame, p.median_mm, p.p95_mm, p.mean_error_mm
        );
    }
    if let Some(p) = points.last() {
        let (s_med, t_med) = p.at_target(p.median_mm, target_mm);
        let (s_p95, t_p95) = p.at_target(p.p95_mm, target_mm);
        out += &format!(
            "{target_mm} mm per-pixel noise: median pixel at S = {s_med:.0} ({t_med:.3} s/frame), 95 % of pixels at S = {s_p95:.0} ({t_p95:.3} s/frame), by 1/sqrt(S) from S = {}",
            p.spp
        );
    }
    Ok(out)
}

/// One point of [`multipath_noise`].
#[derive(Debug, Clone, Copy)]
pub struct NoisePoint {
    pub spp: u32,
    pub seconds_per_frame: f64,
    /// Median and 95th percentile over the pixels of the per-pixel standard
    /// deviation of the range error (mm).
    pub median_mm: f64,
    pub p95_mm: f64,
    /// Image mean of the range error (mm).
    pub mean_error_mm: f64,
}

impl NoisePoint {
    /// Samples per pixel and seconds per frame at which `noise_mm` (one of
    /// this point's noise figures) falls to `target_mm`, by the 1/sqrt(S)
    /// law.
    pub fn at_target(&self, noise_mm: f64, target_mm: f64) -> (f64, f64) {
        let s = self.spp as f64 * (noise_mm / target_mm).powi(2);
        (s, self.seconds_per_frame * s / self.spp as f64)
    }
}

/// The measurement of [`multipath`] on a prepared renderer (any geometry,
/// any sub-pixel setting): frame `index`, `bounces` indirect bounces, for
/// each S of `spps` `draws` frames with different seeds.
pub fn multipath_noise(r: &mut Renderer, index: usize, bounces: u32, spps: &[u32], draws: usize) -> Result<Vec<NoisePoint>> {
    let mut points = Vec::new();
    for &s in spps {
        r.multipath = Some((bounces, s));
        let n = r.camera.len();
        let mut sum = vec![0.0f64; n];
        let mut sum2 = vec![0.0f64; n];
        let t0 = Instant::now();
        for k in 0..draws {
            let f = r.render(index, 1000 + k as u64)?.frame;
            let (a, b) = (f.channel("range")?, f.channel("gt.range_direct")?);
            for i in 0..n {
                let e = (a[i] - b[i]) as f64;
                sum[i] += e;
                sum2[i] += e * e;
            }
        }
        let per_frame = t0.elapsed().as_secs_f64() / draws as f64;
        let m = draws as f64;
        let mut sd: Vec<f64> = (0..n).map(|i| ((sum2[i] - sum[i] * sum[i] / m) / (m - 1.0)).max(0.0).sqrt() * 1e3).collect();
        let mean_err = sum.iter().sum::<f64>() / (m * n as f64) * 1e3;
        sd.sort_by(f64::total_cmp);
        points.push(NoisePoint {
            spp: s,
            seconds_per_frame: per_frame,
            median_mm: sd[n / 2],
            p95_mm: sd[n * 95 / 100],
            mean_error_mm: mean_err,
        });
    }
    Ok(points)
}
