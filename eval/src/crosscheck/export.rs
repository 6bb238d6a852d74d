//! The scene export to Mitsuba: the mesh near the camera in f32, one PLY
//! per albedo, and spec.json (camera, emitter, renders) for the driver.

use serde_json::{Value, json};
use std::path::Path;
use tofpipe_core::fsutil::write_json_atomic;
use tofpipe_sim::mesh::Mesh;
use tofpipe_sim::render::Renderer;

use super::settings::{SUBPIXEL_N, Setting, passes_for};

/// The mesh in a frame with its origin at `origin` (the camera centre),
/// vertices rounded to f32 as the PLY stores them. Mitsuba traces in f32
/// and offsets secondary rays by about 1e-4 (1 + |p|) along the normal, so
/// coordinates near the origin keep both small: with the camera 4 m from
/// the world origin the shadow rays of points seen past an edge at 0.5 mm
/// (the floor under obstacle_box's box) were blocked by the edge.
pub(super) fn local_f32_mesh(m: &Mesh, origin: glam::DVec3) -> Mesh {
    let mut m = m.clone();
    for v in &mut m.vertices {
        *v = (*v - origin).as_vec3().as_dvec3();
    }
    m
}

/// The same triangles back in the world frame (what tofpipe renders).
pub(super) fn world_mesh(local: &Mesh, origin: glam::DVec3) -> Mesh {
    let mut m = local.clone();
    for v in &mut m.vertices {
        *v += origin;
    }
    m
}

/// Writes spec.json and the PLYs of `mesh` (in the frame of `origin`, see
/// [`local_f32_mesh`]); returns the spec.
#[allow(clippy::too_many_arguments)]
pub(super) fn export(
    dir: &Path,
    scene_name: &str,
    mesh: &Mesh,
    origin: glam::DVec3,
    r: &Renderer,
    frame: usize,
    sets: &[Setting],
    spp: &[u32],
    perturb: (f64, f64),
    seed: u64,
    timing: &[u32],
    timing_draws: usize,
) -> Result<Value, String> {
    let cam = &r.camera;
    if (cam.fx - cam.fy).abs() > 1e-9 || cam.distortion != Default::default() {
        return Err("crosscheck supports square pixels without distortion only".into());
    }
    let ppo = [(cam.cx + 0.5 - cam.width as f64 / 2.0) / cam.width as f64, (cam.cy + 0.5 - cam.height as f64 / 2.0) / cam.height as f64];
    if ppo[0].abs() > 1e-12 || ppo[1].abs() > 1e-12 {
        return Err("crosscheck supports a centred principal point ((W - 1) / 2, (H - 1) / 2) only".into());
    }
    let pose = r.pose(frame).map_err(|e| e.to_string())?;
    let rot = pose.rotation;
    let (xm, ym, zm) = (-(rot * glam::DVec3::X), -(rot * glam::DVec3::Y), rot * glam::DVec3::Z);
    let p = pose.position - origin + zm * perturb.1;
    let to_world = json!([[xm.x, ym.x, zm.x, p.x], [xm.y, ym.y, zm.y, p.y], [xm.z, ym.z, zm.z, p.z], [0.0, 0.0, 0.0, 1.0]]);
    let mut albedos: Vec<f64> = mesh.albedo.clone();
    albedos.sort_by(f64::total_cmp);
    albedos.dedup();
    let mut meshes = Vec::new();
    for (k, &a) in albedos.iter().enumerate() {
        let name = format!("mesh_{k}.ply");
        mesh.write_ply_filtered(&dir.join(&name), |i| mesh.albedo[i] == a).map_err(|e| e.to_string())?;
        meshes.push(json!({"file": name, "albedo": a * perturb.0}));
    }
    let i0 = r.profile.emitter.intensity;
    let fov = 2.0 * (cam.width as f64 / (2.0 * cam.fx)).atan().to_degrees();
    let mut renders = vec![
        json!({"name": "depth", "kind": "depth"}),
        json!({"name": "direct", "kind": "direct"}),
        json!({"name": "direct_phasor", "kind": "phasor", "max_depth": 2, "spp": SUBPIXEL_N * SUBPIXEL_N, "sampler": "grid", "passes": 1}),
    ];
    for (s, set) in sets.iter().enumerate() {
        let (passes, per) = passes_for(spp[s]);
        // The same seeds for every setting, and the direct light alone
        // with them too: the indirect light is the difference (see
        // mitsuba_side).
        renders.push(json!({"name": set.key, "kind": "phasor", "max_depth": set.mi_max_depth, "spp": per, "passes": passes, "seed": seed, "with_direct": true}));
    }
    for (j, &t) in timing.iter().enumerate() {
        // Timed: the scene is loaded and the kernels compiled by an untimed
        // call first; each draw's seconds are those of mi.render alone.
        renders.push(json!({"name": format!("timing_{t}"), "kind": "phasor", "max_depth": 3, "spp": t, "passes": timing_draws, "seed": seed + 100 + j as u64, "warm_up": true, "with_direct": true}));
    }
    let spec = json!({
        "scene": scene_name,
        "frame": frame,
        "camera": {"width": cam.width, "height": cam.height, "fov_x_deg": fov, "principal_point_offset": ppo, "to_world": to_world},
        "emitter": {"position": [p.x, p.y, p.z], "intensity": std::f64::consts::PI * i0},
        "meshes": meshes,
        "modulation_hz": r.profile.modulation_hz,
        "renders": renders,
        "perturb": {"albedo_factor": perturb.0, "camera_offset_m": perturb.1},
    });
    write_json_atomic(&dir.join("spec.json"), &spec).map_err(|e| e.to_string())?;
    Ok(spec)
}
