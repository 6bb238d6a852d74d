//! `tofpipe crosscheck`: the same frame rendered by tofpipe and by Mitsuba 3
//! (with mitransient), compared quantity by quantity.
//!
//! * Export: the frame's geometry tessellated into triangles (one PLY per
//!   albedo), the pinhole camera, the point emitter at the camera centre
//!   (radiant intensity `pi * I0`, so that Mitsuba's radiance
//!   `rho / pi * I * cos / d^2` equals tofpipe's amplitude
//!   `rho * I0 * cos / d^2`: the global scale between the two is exactly 1)
//!   and the albedos, as `spec.json`, read by `eval/crosscheck/driver.py`.
//! * tofpipe renders the same frame on the same triangles (vertices rounded
//!   to f32 as in the PLY) and on its analytic geometry.
//! * Compared: depth along the pixel-centre ray, direct amplitude at the
//!   pixel centre, and the multipath range error (range of the whole
//!   phasor minus range of the direct phasor over the pixel) with 1 and 2
//!   indirect bounces and without a limit, as image means and ring / label
//!   region means, with the noise of each estimate from independent passes.
//!   Scenes with free-standing objects add regions per solid kind, per
//!   plane and the table-object corners ([`object_regions`]).
//!
//! Surfaces: two-sided Lambertian triangles in both renderers (Mitsuba's
//! `twosided` BSDF, tofpipe's two-sided triangles). The mesh cuts junction
//! openings to within one facet, so a few rays there reach the back of a
//! facet; Mitsuba always stops a ray at a back face (and a one-sided BSDF
//! would make it black) while tofpipe's one-sided triangles let it pass:
//! two-sided surfaces make both treat those facets alike. The same holds
//! for free-standing objects: a solid's facets face outward, but a plane
//! object is one rectangle facing its normal, and tofpipe's analytic
//! rectangle is seen from either side (a wall seen from behind, a board
//! turned away): Mitsuba renders it from both sides only through the
//! two-sided BSDF, which the driver gives every mesh.
//!
//! Camera conventions: tofpipe's camera frame is x right, y down, z forward
//! with pixel centres at integer coordinates; Mitsuba's is x left, y up,
//! z forward with pixel centres at +0.5. The camera-to-world matrix given
//! to Mitsuba is therefore `R diag(-1, -1, 1)` (a half turn about the view
//! axis), and a principal point at tofpipe's `((W - 1) / 2, (H - 1) / 2)` is
//! Mitsuba's film centre.

use serde_json::json;
use std::path::PathBuf;
use std::time::Instant;
use tofpipe_core::fsutil::write_json_atomic;
use tofpipe_sim::geometry::SceneGeometry;
use tofpipe_sim::mesh::tessellate;
use tofpipe_sim::network::Network;
use tofpipe_sim::profile::CameraProfile;
use tofpipe_sim::render::Renderer;
use tofpipe_sim::scene::Scene;

mod centre_hits;
mod compare;
mod export;
#[cfg(test)]
mod fixtures;
mod images;
mod mitsuba_side;
mod object_regions;
mod python_env;
mod range_error;
mod regions;
mod report;
mod settings;
mod stats;
mod timing;
mod tofpipe_side;

pub use compare::{
    AMPLITUDE_OUTLIER_MAX_FRACTION, AMPLITUDE_TOL_REL, ANALYTIC_SLACK_MM, DEPTH_TOL_MM, EDGE_CRACK_MAX_FRACTION, MULTIPATH_TOL_MM,
    MULTIPATH_TOL_REL, compare,
};
pub use images::{Frame, Passes, Side};
pub use object_regions::{CORNER_MARGIN_M, CORNER_REGION_PREFIX};
pub use python_env::target_dir;
pub use regions::{DEPTH_EDGE_REL, RINGS_PX};
pub use report::{summary, write_diff_png};
pub use settings::{MAX_PASS_SPP, SUBPIXEL_N, Setting, passes_for, settings};
pub use timing::TIMING_TARGET_MM;
pub use tofpipe_side::tofpipe_side;

use centre_hits::{centre_hits, facet_normal_tolerance_rad, same_surface};
use export::{export, local_f32_mesh, world_mesh};
use mitsuba_side::mitsuba_side;
use object_regions::object_regions;
use python_env::python_path;
use range_error::{Use, range_error};
use report::write_f32;
use timing::timing;

/// What to run.
#[derive(Debug, Clone)]
pub struct Options {
    pub scene: PathBuf,
    pub frame: usize,
    /// Multipath samples per pixel (each renderer, each bounce setting).
    pub spp: u32,
    /// Mitsuba's multipath samples per pixel with 1 and 2 bounces (default:
    /// spp): its BSDF-sampled estimate converges more slowly.
    pub mitsuba_spp: Option<u32>,
    /// Samples per pixel of the unlimited-bounce render (default: spp; 0:
    /// not rendered).
    pub spp_unlimited: Option<u32>,
    /// Tessellation: segments around each pipe.
    pub segments: usize,
    /// Bounces tofpipe uses for the "unlimited" comparison.
    pub tof_unlimited_bounces: u32,
    pub out: PathBuf,
    /// Deliberate errors on the Mitsuba side: `albedo=FACTOR`,
    /// `camera_offset_m=D` (along the view direction).
    pub perturb: Vec<String>,
    /// Python of the venv with the pinned packages (default
    /// target/crosscheck-venv/bin/python, created by
    /// eval/crosscheck/setup.sh when missing).
    pub python: Option<PathBuf>,
    pub seed: u64,
    /// Check the multipath agreement of every ring / label / object
    /// region, not only of the image mean and the table-object corners.
    pub check_regions: bool,
    /// Time to a per-pixel noise of TIMING_TARGET_MM of the one-bounce
    /// multipath range error: samples per pixel to measure at (empty: not
    /// measured), and draws (independent renders) at each.
    pub timing: Vec<u32>,
    pub timing_draws: usize,
    /// Also compare tof_unlimited_bounces bounces on both sides.
    pub like_for_like: bool,
}

fn parse_perturb(p: &[String]) -> Result<(f64, f64), String> {
    let (mut albedo, mut offset) = (1.0, 0.0);
    for s in p {
        let (k, v) = s.split_once('=').ok_or(format!("--perturb {s}: expected KEY=VALUE"))?;
        let v: f64 = v.parse().map_err(|_| format!("--perturb {s}: not a number"))?;
        match k {
            "albedo" => albedo = v,
            "camera_offset_m" => offset = v,
            _ => return Err(format!("--perturb {k}: known keys are albedo (factor), camera_offset_m (along the view)")),
        }
    }
    Ok((albedo, offset))
}

/// Runs the cross-check; `Ok((report, agree))`.
pub fn run(opt: &Options) -> crate::error::Result<(String, bool)> {
    run_steps(opt).map_err(crate::error::EvalError::Crosscheck)
}

fn run_steps(opt: &Options) -> Result<(String, bool), String> {
    let t_all = Instant::now();
    let perturb = parse_perturb(&opt.perturb)?;
    std::fs::create_dir_all(&opt.out).map_err(|e| format!("{}: {e}", opt.out.display()))?;
    let scene = Scene::load(&opt.scene).map_err(|e| e.to_string())?;
    let net = Network::build(&scene).map_err(|e| e.to_string())?;
    let exact = tessellate(&net, opt.segments).map_err(|e| e.to_string())?;
    let mut sets = settings(opt.tof_unlimited_bounces, opt.like_for_like);
    if opt.spp_unlimited == Some(0) {
        sets.retain(|s| s.checked);
    }
    let spp: Vec<u32> = sets.iter().map(|s| if s.checked { opt.spp } else { opt.spp_unlimited.unwrap_or(opt.spp) }).collect();
    let mi_spp: Vec<u32> =
        sets.iter().map(|s| if s.checked { opt.mitsuba_spp.unwrap_or(opt.spp) } else { opt.spp_unlimited.unwrap_or(opt.spp) }).collect();
    if !opt.timing.is_empty() && opt.timing_draws < 2 {
        return Err("--timing needs at least 2 draws".into());
    }
    let r = Renderer::new(&scene, CameraProfile::load("ideal", &[]).map_err(|e| e.to_string())?).map_err(|e| e.to_string())?;
    let (w, h) = (r.camera.width, r.camera.height);
    let pose = r.pose(opt.frame).map_err(|e| e.to_string())?;
    let origin = pose.position;
    let local = local_f32_mesh(&exact, origin);
    let mesh = world_mesh(&local, origin);
    export(&opt.out, &scene.file.name, &local, origin, &r, opt.frame, &sets, &mi_spp, perturb, opt.seed, &opt.timing, opt.timing_draws)?;
    let py = python_path(opt)?;
    let t0 = Instant::now();
    let mi = mitsuba_side(&py, &opt.out, w * h, r.profile.modulation_hz, &sets, &opt.timing)?;
    let t_mi = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let (mesh_side, label, _) =
        tofpipe_side(&scene, || Some(SceneGeometry::from_mesh_sided(&mesh, true)), opt.frame, &sets, &spp, opt.seed)?;
    let (an_side, label_an, cos_an) = tofpipe_side(&scene, || None, opt.frame, &sets[..0], &[], opt.seed)?;
    let t_tof = t0.elapsed().as_secs_f64();
    let hits_an = centre_hits(&r.geom, &r.camera, &pose);
    let hits_mesh = centre_hits(&SceneGeometry::from_mesh_sided(&mesh, true), &r.camera, &pose);
    let fr = Frame {
        width: w,
        height: h,
        cx: r.camera.cx,
        cy: r.camera.cy,
        modulation_hz: r.profile.modulation_hz,
        label,
        label_analytic: label_an,
        cos_analytic: cos_an,
        sagitta_m: mesh.sagitta_m,
        bulge_m: mesh.bulge_m,
        same_surface: same_surface(&hits_an, &hits_mesh, facet_normal_tolerance_rad(opt.segments)),
        object_regions: object_regions(&net.objects, &hits_an),
    };
    let mut report = compare(&fr, &mesh_side, &an_side, &mi, &sets, opt.check_regions);
    if !opt.timing.is_empty() {
        let t = timing(&scene, &mesh, opt, &mi, r.profile.modulation_hz)?;
        if let Some(o) = report.as_object_mut() {
            o.insert("timing".into(), t);
        }
    }
    // Maps.
    let n = w * h;
    let hit = |s: &Side, i: usize| s.depth[i] > 0.0;
    let both: Vec<bool> = (0..n).map(|i| hit(&mesh_side, i) && hit(&mi, i)).collect();
    let dd: Vec<f64> = (0..n).map(|i| if both[i] { mesh_side.depth[i] - mi.depth[i] } else { 0.0 }).collect();
    write_diff_png(&opt.out.join("depth_diff.png"), w, h, &dd, &both, DEPTH_TOL_MM * 1e-3)?;
    let da: Vec<f64> = (0..n).map(|i| if both[i] && an_side.depth[i] > 0.0 { an_side.depth[i] - mi.depth[i] } else { 0.0 }).collect();
    let ba: Vec<bool> = (0..n).map(|i| both[i] && an_side.depth[i] > 0.0).collect();
    write_diff_png(&opt.out.join("depth_analytic_diff.png"), w, h, &da, &ba, DEPTH_TOL_MM * 1e-3)?;
    let lit: Vec<bool> = (0..n).map(|i| both[i] && mesh_side.direct[i] > 0.0).collect();
    let ar: Vec<f64> = (0..n).map(|i| if lit[i] { mi.direct[i] / mesh_side.direct[i] - 1.0 } else { 0.0 }).collect();
    write_diff_png(&opt.out.join("amplitude_rel_diff.png"), w, h, &ar, &lit, AMPLITUDE_TOL_REL)?;
    for (s, set) in sets.iter().enumerate() {
        let f = r.profile.modulation_hz;
        let e_t = range_error(&mesh_side.multipath[s], &mesh_side.direct_range, f, Use::All);
        let e_m = range_error(&mi.multipath[s], &mi.direct_range, f, Use::All);
        let d: Vec<f64> = (0..n).map(|i| if lit[i] { e_t[i] - e_m[i] } else { 0.0 }).collect();
        write_diff_png(&opt.out.join(format!("multipath_{}_diff.png", set.key)), w, h, &d, &lit, 5e-3)?;
        for (who, e) in [("tofpipe", &e_t), ("mitsuba", &e_m)] {
            write_f32(&opt.out.join(format!("multipath_{}_range_error_{who}.f32", set.key)), e)?;
        }
    }
    if let Some(o) = report.as_object_mut() {
        o.insert("scene".into(), json!(opt.scene.display().to_string()));
        o.insert("frame".into(), json!(opt.frame));
        o.insert("segments".into(), json!(opt.segments));
        o.insert("triangles".into(), json!(mesh.triangles.len()));
        // A triangle carries its primitive's constant albedo: both sides
        // render these boards plain (the analytic side's amplitude, which
        // is reported, not checked, shows the squares).
        let boards: Vec<&str> = net.objects.iter().filter(|o| o.checkerboard.is_some()).map(|o| o.id.as_str()).collect();
        o.insert("checkerboards_rendered_plain".into(), json!(boards));
        o.insert("perturb".into(), json!({"albedo_factor": perturb.0, "camera_offset_m": perturb.1}));
        o.insert("mitsuba_seconds".into(), json!(t_mi));
        o.insert("tofpipe_seconds".into(), json!(t_tof));
        o.insert(
            "maps".into(),
            json!([
                "depth_diff.png (+-0.5 mm)",
                "depth_analytic_diff.png (+-0.5 mm)",
                "amplitude_rel_diff.png (+-0.5 %)",
                "multipath_<setting>_diff.png (+-5 mm)",
                "multipath_<setting>_range_error_{tofpipe,mitsuba}.f32 (m, raw little-endian f32, row-major)"
            ]),
        );
    }
    write_json_atomic(&opt.out.join("report.json"), &report).map_err(|e| e.to_string())?;
    let agree = report["agree"].as_bool().unwrap_or(false);
    Ok((summary(&report, &opt.out, t_all.elapsed().as_secs_f64()), agree))
}
