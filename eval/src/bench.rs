//! `tofpipe bench`: frames per second and rays per second of the renderer
//! (no file writing), on all cores rayon finds, release build.

use std::path::PathBuf;
use std::time::Instant;
use tofpipe_sim::profile::CameraProfile;
use tofpipe_sim::render::Renderer;
use tofpipe_sim::scene::Scene;

pub fn run(scenes: &[PathBuf], camera: &str, seconds: f64) -> Result<String, String> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let scenes: Vec<PathBuf> = if scenes.is_empty() { vec![root.join("scenes/straight.toml"), root.join("scenes/network.toml")] } else { scenes.to_vec() };
    let mut out = format!("{} threads, camera {camera}\n", rayon::current_num_threads());
    for path in scenes {
        let scene = Scene::load(&path).map_err(|e| e.to_string())?;
        let profile = CameraProfile::load(camera, &[]).map_err(|e| e.to_string())?;
        let t0 = Instant::now();
        let r = Renderer::new(&scene, profile).map_err(|e| e.to_string())?;
        let build = t0.elapsed().as_secs_f64();
        let n = r.len();
        let rays_per_frame = (r.camera.len() as u32 * r.profile.sensor.subpixel_n().pow(2)) as f64;
        // Warm up, then render frames round-robin over the trajectory.
        let _ = r.render(0, 0).map_err(|e| e.to_string())?;
        let t0 = Instant::now();
        let mut frames = 0usize;
        while t0.elapsed().as_secs_f64() < seconds {
            let _ = r.render(frames % n, 0).map_err(|e| e.to_string())?;
            frames += 1;
        }
        let dt = t0.elapsed().as_secs_f64();
        let fps = frames as f64 / dt;
        // The ray tracing alone (light + truth images), for the breakdown.
        let t1 = Instant::now();
        let mut traced = 0usize;
        while t1.elapsed().as_secs_f64() < seconds / 2.0 {
            let pose = r.pose(traced % n).map_err(|e| e.to_string())?;
            let _ = r.render_light(&pose, 0, traced as u64);
            traced += 1;
        }
        let trace_ms = t1.elapsed().as_secs_f64() * 1e3 / traced as f64;
        out += &format!(
            "{}: {:.0} frames/s, {:.1} M primary rays/s ({} frames over the trajectory of {n}; tracing {:.2} ms of {:.2} ms per frame; setup incl. BVH {:.1} ms)\n",
            path.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default(),
            fps,
            fps * rays_per_frame / 1e6,
            frames,
            trace_ms,
            1e3 / fps,
            build * 1e3
        );
    }
    Ok(out.trim_end().to_string())
}
