//! tofpipe's side of the comparison: the frame rendered on the shared
//! triangles or on the analytic geometry.

use std::time::Instant;
use tofpipe_sim::geometry::SceneGeometry;
use tofpipe_sim::profile::CameraProfile;
use tofpipe_sim::render::Renderer;
use tofpipe_sim::scene::Scene;

use super::images::{Passes, Side};
use super::settings::{SUBPIXEL_N, Setting, passes_for};

/// tofpipe's side: depth, direct amplitude (pixel centre), direct range
/// over the sub-pixel grid and the multipath passes.
pub fn tofpipe_side(
    scene: &Scene,
    geom: impl Fn() -> Option<SceneGeometry>,
    frame: usize,
    sets: &[Setting],
    spp: &[u32],
    seed: u64,
) -> Result<(Side, Vec<f32>, Vec<f64>), String> {
    let e = |e: tofpipe_sim::SimError| e.to_string();
    let mk = |sets_: &[String]| -> Result<Renderer, String> {
        let p = CameraProfile::load("ideal", sets_).map_err(e)?;
        match geom() {
            Some(g) => Renderer::with_geometry(scene, p, g).map_err(e),
            None => Renderer::new(scene, p).map_err(e),
        }
    };
    let r1 = mk(&[])?;
    let pose = r1.pose(frame).map_err(e)?;
    let (light, truth) = r1.render_light(&pose, seed, frame as u64);
    let depth: Vec<f64> = truth.range.iter().map(|&t| t as f64).collect();
    let n = depth.len();
    let cos: Vec<f64> = (0..n)
        .map(|i| {
            let (c, r) = (i % r1.camera.width, i / r1.camera.width);
            let d = r1.camera.pixel_ray(c, r);
            -(d.x * truth.normal[0][i] as f64 + d.y * truth.normal[1][i] as f64 + d.z * truth.normal[2][i] as f64)
        })
        .collect();
    let mut rn = mk(&["sensor.subpixel.enabled=true".to_string(), format!("sensor.subpixel.n={SUBPIXEL_N}")])?;
    let (_, tn) = rn.render_light(&pose, seed, frame as u64);
    let direct_range: Vec<f64> = tn.range_direct.iter().map(|&t| t as f64).collect();
    let mut multipath: Vec<Passes> = Vec::new();
    for (s, set) in sets.iter().enumerate() {
        // The like-for-like and the unlimited setting share tofpipe's render.
        if let Some(j) = (0..s).find(|&j| sets[j].tof_bounces == set.tof_bounces && spp[j] == spp[s]) {
            multipath.push(multipath[j].clone());
            continue;
        }
        let (passes, per) = passes_for(spp[s]);
        rn.multipath = Some((set.tof_bounces, per));
        let t0 = Instant::now();
        let mut p = Passes { spp_per_pass: per, ..Default::default() };
        for k in 0..passes {
            let (l, _) = rn.render_light(&pose, seed.wrapping_add(1 + s as u64 * 1000 + k as u64), frame as u64);
            p.re.push(l.re);
            p.im.push(l.im);
        }
        p.seconds = t0.elapsed().as_secs_f64();
        multipath.push(p);
    }
    Ok((
        Side {
            depth,
            direct: light.dc.clone(),
            direct_range,
            multipath,
            timing: Vec::new(),
            timing_direct: Vec::new(),
            grid_direct: Passes::default(),
        },
        truth.label,
        cos,
    ))
}
