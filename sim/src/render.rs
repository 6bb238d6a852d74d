//! Rendering: per pixel the closest visible hit of each of its n x n
//! sub-pixel rays, the light the camera's own emitter returns along it as a
//! phasor at the modulation frequency, and the truth channels of the
//! pixel-centre ray.
//!
//! Radiometry: a point emitter at the camera centre lights a Lambertian
//! surface of albedo rho at distance d with incidence cos(theta); the
//! surface sends back amplitude `rho * I0 * cos(theta) / d^2` (I0 =
//! `emitter.intensity`, see [`crate::profile`]). The path length of the
//! direct return is `2 d`, so its phasor is `a * exp(-i 2 pi f 2 d / c)`.
//! There is no lens fall-off in the ideal profile.

use crate::error::{Result, SimError};
use crate::geometry::{Hit, Hits4, Owner, RayPyramid, SceneGeometry};
use crate::lanes::{F4, M4, V4, lanes};
use crate::multipath::{MultipathParams, indirect_pixel, pixel_rng};
use crate::network::Network;
use crate::profile::CameraProfile;
use crate::scene::Scene;
use crate::sensor::capture::ADAPTIVE_BEND;
use crate::sensor::trig;
use crate::sensor::{self, LightImage, Sensor};
use crate::trajectory::{self, CameraPose};
use crate::truth::frame_truth;
use glam::DVec3;
use rayon::prelude::*;
use std::mem::MaybeUninit;
use tofpipe_core::camera::CameraModel;
use tofpipe_core::dataset::FrameTruth;
use tofpipe_core::frame::{Frame, Label, channels};

/// Rays start this far from the camera centre (m), far below any range a
/// ToF camera can resolve, so the camera never sees its own mount.
pub const NEAR_CLIP_M: f64 = 1e-6;

/// Side of the square pixel tiles whose primary rays are culled together
/// (pixels): small enough that a tile sees few primitives, large enough
/// that culling costs little next to tracing.
pub const TILE_PX: usize = 8;

/// The hits of a set of rays, one element a ray, as a struct of arrays
/// (`prim` is [`Hits4::NONE`] where a ray hit nothing).
#[derive(Debug, Default)]
struct HitList {
    t: Vec<f64>,
    prim: Vec<u32>,
    point: Vec<DVec3>,
    normal: Vec<DVec3>,
}

/// One row of a [`HitList`].
struct HitRow<'a> {
    t: &'a mut [f64],
    prim: &'a mut [u32],
    point: &'a mut [DVec3],
    normal: &'a mut [DVec3],
}

impl HitList {
    fn with_len(n: usize) -> HitList {
        HitList { t: vec![0.0; n], prim: vec![Hits4::NONE; n], point: vec![DVec3::ZERO; n], normal: vec![DVec3::ZERO; n] }
    }

    /// Ray parameters and primitives only (no points, no normals: [`HitList::get`]
    /// must not be asked for a hit).
    fn lean(n: usize) -> HitList {
        HitList { t: vec![0.0; n], prim: vec![Hits4::NONE; n], point: Vec::new(), normal: Vec::new() }
    }

    #[inline(always)]
    fn get(&self, i: usize) -> Option<Hit> {
        let prim = self.prim[i];
        (prim != Hits4::NONE).then(|| Hit { t: self.t[i], point: self.point[i], normal: self.normal[i], prim: prim as usize })
    }

    /// The whole list as one row.
    fn row(&mut self) -> HitRow<'_> {
        HitRow { t: &mut self.t, prim: &mut self.prim, point: &mut self.point, normal: &mut self.normal }
    }

    /// Rows of `w` elements.
    fn rows(&mut self, w: usize) -> Vec<HitRow<'_>> {
        let (mut t, mut prim, mut point, mut normal) = (&mut self.t[..], &mut self.prim[..], &mut self.point[..], &mut self.normal[..]);
        let wp = if point.is_empty() { 0 } else { w };
        let mut v = Vec::with_capacity(t.len() / w.max(1));
        while !t.is_empty() {
            let (t0, t1) = std::mem::take(&mut t).split_at_mut(w);
            let (p0, p1) = std::mem::take(&mut prim).split_at_mut(w);
            let (q0, q1) = std::mem::take(&mut point).split_at_mut(wp);
            let (n0, n1) = std::mem::take(&mut normal).split_at_mut(wp);
            v.push(HitRow { t: t0, prim: p0, point: q0, normal: n0 });
            (t, prim, point, normal) = (t1, p1, q1, n1);
        }
        v
    }
}

impl HitRow<'_> {
    #[inline(always)]
    fn set(&mut self, i: usize, h: Option<Hit>) {
        match h {
            Some(h) => (self.t[i], self.prim[i], self.point[i], self.normal[i]) = (h.t, h.prim as u32, h.point, h.normal),
            None => self.prim[i] = Hits4::NONE,
        }
    }

    #[inline(always)]
    fn set4(&mut self, i: usize, h: &Hits4) {
        self.set_lanes(i, h, 4);
    }

    /// The first `n` lanes of `h` at `i..i + n`.
    #[inline(always)]
    fn set_lanes(&mut self, i: usize, h: &Hits4, n: usize) {
        if self.point.is_empty() {
            for k in 0..n {
                (self.t[i + k], self.prim[i + k]) = (h.t.0[k], h.prim[k]);
            }
            return;
        }
        for k in 0..n {
            (self.t[i + k], self.prim[i + k], self.point[i + k], self.normal[i + k]) =
                (h.t.0[k], h.prim[k], h.point.lane(k), h.normal.lane(k));
        }
    }
}

crate::simd_fn! {
    /// The hits of one row's rays `rays` (camera frame, turned by `rotm`)
    /// from `o` into `out`: among each tile's culled primitives `culled`
    /// (four rays at a time where four neighbours share a tile), else
    /// through the BVH.
    #[allow(clippy::too_many_arguments)]
    fn trace_row(geom: &SceneGeometry, culled: Option<&[Vec<(f64, u32)>]>, tiles_x: usize, rays: &[DVec3], rotm: &glam::DMat3, o: DVec3, row: usize, lanes: bool, out: &mut HitRow) {
        let w = rays.len();
        let Some(tiles) = culled else {
            for (col, &r) in rays.iter().enumerate() {
                out.set(col, geom.trace(o, *rotm * r, NEAR_CLIP_M, f64::INFINITY));
            }
            return;
        };
        let tile_row = &tiles[(row / TILE_PX) * tiles_x..];
        let mut col = 0;
        while col < w {
            let cands = &tile_row[col / TILE_PX];
            if lanes && col + 4 <= w && col / TILE_PX == (col + 3) / TILE_PX {
                let d = V4::from_lanes([rays[col], rays[col + 1], rays[col + 2], rays[col + 3]]).rotated(rotm);
                out.set4(col, &geom.trace_among4(cands, o, &d, NEAR_CLIP_M, F4::splat(f64::INFINITY)));
                col += 4;
            } else {
                out.set(col, geom.trace_among(cands, o, *rotm * rays[col], NEAR_CLIP_M, f64::INFINITY));
                col += 1;
            }
        }
    }
}

/// What [`direct_row`] needs of a frame.
struct DirectFrame<'a> {
    geom: &'a SceneGeometry,
    /// Culled candidates of each tile.
    tiles: &'a [Vec<(f64, u32)>],
    tiles_x: usize,
    /// One ray per pixel, camera frame.
    rays: &'a [DVec3],
    rotm: glam::DMat3,
    invm: glam::DMat3,
    o: DVec3,
    labels: &'a [f32],
    i0: f64,
    modulation_hz: f64,
    ambiguity: f64,
}

/// One row of the light and truth images.
/// One row of the light and truth images, unwritten: [`direct_row`]
/// writes every element.
struct RowOut<'a> {
    re: &'a mut [MaybeUninit<f64>],
    im: &'a mut [MaybeUninit<f64>],
    dc: &'a mut [MaybeUninit<f64>],
    range: &'a mut [MaybeUninit<f32>],
    depth: &'a mut [MaybeUninit<f32>],
    label: &'a mut [MaybeUninit<f32>],
    range_direct: &'a mut [MaybeUninit<f32>],
    normal: [&'a mut [MaybeUninit<f32>]; 3],
}

/// Writes four lanes into four unwritten elements.
#[inline(always)]
fn write4<T: Copy>(o: &mut [MaybeUninit<T>], v: [T; 4]) {
    let o: &mut [MaybeUninit<T>; 4] = o.try_into().expect("four elements");
    *o = lanes(|k| MaybeUninit::new(v[k]));
}

/// `n` values not yet written; see [`assume_written`].
fn unwritten<T>(n: usize) -> Vec<MaybeUninit<T>> {
    let mut v = Vec::with_capacity(n);
    v.resize_with(n, MaybeUninit::uninit);
    v
}

/// The values of `v` once written.
///
/// # Safety
/// Every element of `v` has been written.
unsafe fn assume_written<T>(v: Vec<MaybeUninit<T>>) -> Vec<T> {
    let mut v = std::mem::ManuallyDrop::new(v);
    // SAFETY: `MaybeUninit<T>` has the layout of `T`; the caller guarantees
    // that every element is initialised; the allocation is handed over whole.
    unsafe { Vec::from_raw_parts(v.as_mut_ptr().cast::<T>(), v.len(), v.capacity()) }
}

/// The camera's own light returned along four rays `d` from their hits
/// `h`, with the arithmetic of [`Renderer::shade`]: `(hit, re, im, dc)`,
/// zero in the lanes that hit nothing.
#[inline(always)]
fn direct4(geom: &SceneGeometry, h: &Hits4, d: &V4, i0: f64, modulation_hz: f64) -> (M4, F4, F4, F4) {
    let hit = M4(lanes(|k| if h.prim[k] != Hits4::NONE { u64::MAX } else { 0 }));
    let rho = F4(lanes(|k| if h.prim[k] != Hits4::NONE { geom.albedo_at(h.prim[k] as usize, h.point.lane(k)) } else { 0.0 }));
    let minus_d = V4 { x: -d.x, y: -d.y, z: -d.z };
    let cos = h.normal.dot4(&minus_d).max(F4::splat(0.0));
    let a = rho * i0 * cos / (h.t * h.t);
    let (sin, cosp) = trig::sin_cos_turns4(modulation_hz * (2.0 * h.t) / crate::profile::C);
    let zero = F4::splat(0.0);
    (hit, F4::select(hit, a * cosp, zero), F4::select(hit, a * -sin, zero), F4::select(hit, a, zero))
}

/// The noise-free range of the direct light of a pixel whose rays summed
/// to the phasor `(dre, dim)`, with `centre` its centre ray's hit.
#[inline(always)]
fn direct_range(centre: Option<Hit>, n2: usize, dre: f64, dim: f64, ambiguity: f64, modulation_hz: f64) -> f32 {
    match centre {
        // One ray: the direct phase is that of 2 t exactly.
        Some(hit) if n2 == 1 => (if hit.t < ambiguity { hit.t } else { hit.t.rem_euclid(ambiguity) }) as f32,
        _ if dre != 0.0 || dim != 0.0 => sensor::range_of_phase(sensor::phase_of(dre, dim), modulation_hz) as f32,
        _ => 0.0,
    }
}

/// Writes pixel `col`'s truth channels from its centre ray's hit (`dcam`
/// its direction in the camera frame).
#[inline(always)]
fn write_truth(out: &mut RowOut, col: usize, hit: Option<Hit>, dcam: DVec3, labels: &[f32], invm: &glam::DMat3) {
    let (range, depth, label, nc) = match hit {
        Some(hit) => (hit.t as f32, (hit.t * dcam.z) as f32, labels[hit.prim], (*invm * hit.normal).as_vec3()),
        None => (0.0, 0.0, Label::Nothing.code(), glam::Vec3::ZERO),
    };
    out.range[col].write(range);
    out.depth[col].write(depth);
    out.label[col].write(label);
    out.normal[0][col].write(nc.x);
    out.normal[1][col].write(nc.y);
    out.normal[2][col].write(nc.z);
}

/// What [`edge_row`] needs of a frame: [`DirectFrame`] with its `rays`
/// the `n2` sub-pixel rays of each pixel, and the centre rays' hits.
struct EdgeFrame<'a> {
    fr: DirectFrame<'a>,
    centres: &'a HitList,
    n2: usize,
    adaptive: bool,
    height: usize,
}

/// One row of the light images and direct range.
struct LightRow<'a> {
    re: &'a mut [f64],
    im: &'a mut [f64],
    dc: &'a mut [f64],
    range_direct: &'a mut [f32],
}

/// With `adaptive` sub-pixel rays: whether pixel `(row, col)` sees one
/// smooth surface (or nothing) at its centre and its four neighbours', so
/// that its centre ray stands for all its rays.
#[inline(always)]
fn smooth(centres: &HitList, w: usize, h: usize, row: usize, col: usize) -> bool {
    let p = row * w + col;
    let nb =
        [row * w + col.saturating_sub(1), row * w + (col + 1).min(w - 1), row.saturating_sub(1) * w + col, (row + 1).min(h - 1) * w + col];
    let prim = centres.prim[p];
    if nb.iter().any(|&q| centres.prim[q] != prim) {
        return false;
    }
    if prim == Hits4::NONE {
        return true;
    }
    let t = |q: usize| centres.t[q];
    let (c, limit) = (t(p), ADAPTIVE_BEND * t(p));
    (t(nb[0]) - 2.0 * c + t(nb[1])).abs() <= limit && (t(nb[2]) - 2.0 * c + t(nb[3])).abs() <= limit
}

crate::simd_fn! {
    /// The second pass of a frame with `n2 > 1` sub-pixel rays and direct
    /// light only, after [`direct_row`] has lit every pixel from its centre
    /// ray: the pixels that [`smooth`] does not pass get the sum of their
    /// rays, traced and shaded four at a time
    /// ([`SceneGeometry::trace_among4`], [`direct4`]) and summed in ray
    /// order, with the arithmetic of the per-pixel code: the same bits.
    fn edge_row(s: &EdgeFrame, row: usize, out: &mut LightRow) {
        let fr = &s.fr;
        let w = out.re.len();
        let n2 = s.n2;
        let inv_n = 1.0 / n2 as f64;
        let tile_row = &fr.tiles[(row / TILE_PX) * fr.tiles_x..];
        for col in 0..w {
            if s.adaptive && smooth(s.centres, w, s.height, row, col) {
                continue;
            }
            let p = row * w + col;
            let rays = &fr.rays[p * n2..(p + 1) * n2];
            let mut acc = [0.0f64; 3];
            for g0 in (0..n2).step_by(4) {
                let cnt = (n2 - g0).min(4);
                let d = V4::from_lanes(lanes(|k| rays[g0 + k.min(cnt - 1)])).rotated(&fr.rotm);
                let h = fr.geom.trace_among4(&tile_row[col / TILE_PX], fr.o, &d, NEAR_CLIP_M, F4::splat(f64::INFINITY));
                let (_, re, im, dc) = direct4(fr.geom, &h, &d, fr.i0, fr.modulation_hz);
                for k in 0..cnt {
                    acc[0] += re.0[k];
                    acc[1] += im.0[k];
                    acc[2] += dc.0[k];
                }
            }
            // As the per-pixel path: (direct + 0 indirect) / n2.
            out.re[col] = (acc[0] + 0.0) * inv_n;
            out.im[col] = (acc[1] + 0.0) * inv_n;
            out.dc[col] = (acc[2] + 0.0) * inv_n;
            // (n2 > 1: the centre hit does not enter)
            out.range_direct[col] = direct_range(None, n2, acc[0], acc[1], fr.ambiguity, fr.modulation_hz);
        }
    }
}

crate::simd_fn! {
    /// One row of a frame with one ray per pixel (`fr.rays`: with sub-pixel
    /// rays, the centre rays) and direct light only, four pixels at a time:
    /// trace ([`SceneGeometry::trace_among4`]), radiometry and phasor
    /// ([`trig::sin_cos_turns4`]) and truth in SIMD lanes, with the
    /// arithmetic of [`Renderer::shade`] and the per-pixel code, so that it
    /// writes the same bits. The hits go to `hits` too, where given (for
    /// [`edge_row`]).
    fn direct_row(fr: &DirectFrame, row: usize, out: &mut RowOut, hits: Option<&mut HitRow>) {
        let mut hits = hits;
        let w = out.re.len();
        let rays = &fr.rays[row * w..(row + 1) * w];
        let tile_row = &fr.tiles[(row / TILE_PX) * fr.tiles_x..];
        let nothing = Label::Nothing.code();
        let mut col = 0;
        while col < w {
            // Up to four pixels of one tile; a short group repeats its last ray.
            let end = (col + 4).min(w).min((col / TILE_PX + 1) * TILE_PX);
            let lane_col = |k: usize| (col + k).min(end - 1);
            let dcam = V4::from_lanes([rays[lane_col(0)], rays[lane_col(1)], rays[lane_col(2)], rays[lane_col(3)]]);
            let d = dcam.rotated(&fr.rotm);
            let h = fr.geom.trace_among4(&tile_row[col / TILE_PX], fr.o, &d, NEAR_CLIP_M, F4::splat(f64::INFINITY));
            if let Some(hr) = hits.as_deref_mut() {
                hr.set_lanes(col, &h, end - col);
            }
            let (hit, re, im, dc) = direct4(fr.geom, &h, &d, fr.i0, fr.modulation_hz);
            // As the per-pixel path sums them: 0 + direct, + 0 indirect, / 1 ray.
            let zero = F4::splat(0.0);
            let sum = |v: F4| F4::select(hit, ((0.0 + v) + 0.0) * 1.0, zero);
            let (re, im, dc) = (sum(re), sum(im), sum(dc));
            let nc = h.normal.rotated(&fr.invm);
            // Truth: zero (label "nothing") where the ray hit nothing.
            let range = F4::select(hit, h.t, zero);
            let depth = F4::select(hit, h.t * dcam.z, zero);
            let mut range_direct = range;
            if (hit & h.t.ge(F4::splat(fr.ambiguity))).any() {
                range_direct = range.map(|t| if t < fr.ambiguity { t } else { t.rem_euclid(fr.ambiguity) });
            }
            let label = lanes(|k| if h.prim[k] != Hits4::NONE { fr.labels[h.prim[k] as usize] } else { nothing });
            let f32s = |v: F4| lanes(|k| v.0[k] as f32);
            let normal = [f32s(F4::select(hit, nc.x, zero)), f32s(F4::select(hit, nc.y, zero)), f32s(F4::select(hit, nc.z, zero))];
            let lanes64 = [(&mut *out.re, re), (&mut *out.im, im), (&mut *out.dc, dc)];
            let [n0, n1, n2] = &mut out.normal;
            let lanes32 = [(&mut *out.range, f32s(range)), (&mut *out.depth, f32s(depth)), (&mut *out.label, label), (&mut *out.range_direct, f32s(range_direct)), (&mut **n0, normal[0]), (&mut **n1, normal[1]), (&mut **n2, normal[2])];
            if end - col == 4 {
                for (o, v) in lanes64 {
                    write4(&mut o[col..col + 4], v.0);
                }
                for (o, v) in lanes32 {
                    write4(&mut o[col..col + 4], v);
                }
            } else {
                for (o, v) in lanes64 {
                    for (d, x) in o[col..end].iter_mut().zip(v.0) {
                        d.write(x);
                    }
                }
                for (o, v) in lanes32 {
                    for (d, x) in o[col..end].iter_mut().zip(v) {
                        d.write(x);
                    }
                }
            }
            col = end;
        }
    }
}

/// Per-pixel truth of the pixel-centre ray.
#[derive(Debug, Clone)]
pub struct TruthImages {
    pub range: Vec<f32>,
    pub depth: Vec<f32>,
    pub label: Vec<f32>,
    /// Noise-free range from the direct light alone (the phase of the
    /// direct phasor of all sub-pixel rays; differs from `range` only
    /// by multipath).
    pub range_direct: Vec<f32>,
    /// Unit surface normal facing the camera, in the camera frame.
    pub normal: [Vec<f32>; 3],
}

/// One rendered frame before it is written.
pub struct Rendered {
    pub frame: Frame,
    pub truth: FrameTruth,
    pub pose: CameraPose,
}

/// A scene ready to render: network, BVH, camera, precomputed rays.
pub struct Renderer {
    pub net: Network,
    pub geom: SceneGeometry,
    pub profile: CameraProfile,
    pub camera: CameraModel,
    pub trajectory: trajectory::Trajectory,
    /// Sub-pixel rays of each pixel (camera frame), `n * n` per pixel.
    rays: Vec<DVec3>,
    /// Pixel-centre rays.
    centre_rays: Vec<DVec3>,
    n_sub: usize,
    /// For each tile of `TILE_PX` x `TILE_PX` pixels (row-major), the
    /// pyramid (camera frame) containing all its rays.
    pyramids: Vec<RayPyramid>,
    tiles_x: usize,
    /// Indirect bounces and samples per pixel, or `None` for direct light
    /// only (from `sensor.multipath`; may be changed before rendering).
    pub multipath: Option<(u32, u32)>,
    /// The sensor model, prepared once (fixed patterns, PSF kernels).
    pub sensor: Sensor,
    /// Trace and shade four pixels at a time in SIMD lanes where the
    /// frame allows (default). `false` runs the one-ray-at-a-time code:
    /// the same bits, slower; the reference the lanes are tested against.
    pub lanes: bool,
}

impl Renderer {
    pub fn new(scene: &Scene, profile: CameraProfile) -> Result<Renderer> {
        Self::build(scene, profile, None)
    }

    /// The same renderer on other geometry of the same scene, e.g. its
    /// tessellation (`SceneGeometry::from_mesh`): network, trajectory,
    /// camera and radiometry are those of `scene`; only the surfaces that
    /// rays hit come from `geom`.
    pub fn with_geometry(scene: &Scene, profile: CameraProfile, geom: SceneGeometry) -> Result<Renderer> {
        Self::build(scene, profile, Some(geom))
    }

    fn build(scene: &Scene, profile: CameraProfile, geom: Option<SceneGeometry>) -> Result<Renderer> {
        let net = Network::build(scene)?;
        let trajectory = trajectory::trajectory(scene, &net)?;
        let geom = geom.unwrap_or_else(|| SceneGeometry::from_network(&net));
        let camera = profile.camera();
        let n = profile.sensor.subpixel_n() as usize;
        let mut rays = Vec::with_capacity(camera.len() * n * n);
        for row in 0..camera.height {
            for col in 0..camera.width {
                for j in 0..n {
                    for i in 0..n {
                        let du = (i as f64 + 0.5) / n as f64 - 0.5;
                        let dv = (j as f64 + 0.5) / n as f64 - 0.5;
                        rays.push(camera.ray(col as f64 + du, row as f64 + dv));
                    }
                }
            }
        }
        let centre_rays = camera.pixel_rays();
        let (w, h) = (camera.width, camera.height);
        let (tiles_x, tiles_y) = (w.div_ceil(TILE_PX), h.div_ceil(TILE_PX));
        let mut pyramids = Vec::with_capacity(tiles_x * tiles_y);
        let mut bundle = Vec::new();
        for ty in 0..tiles_y {
            for tx in 0..tiles_x {
                bundle.clear();
                for row in ty * TILE_PX..((ty + 1) * TILE_PX).min(h) {
                    for col in tx * TILE_PX..((tx + 1) * TILE_PX).min(w) {
                        let p = row * w + col;
                        bundle.extend_from_slice(&rays[p * n * n..(p + 1) * n * n]);
                        bundle.push(centre_rays[p]);
                    }
                }
                pyramids.push(RayPyramid::enclosing(&bundle).ok_or_else(|| {
                    SimError::Render(format!(
                        "the rays of pixels ({}, {}) .. ({}, {}) span more than 80 degrees: the lens model (optics.distortion) folds the image",
                        tx * TILE_PX,
                        ty * TILE_PX,
                        ((tx + 1) * TILE_PX).min(w) - 1,
                        ((ty + 1) * TILE_PX).min(h) - 1
                    ))
                })?);
            }
        }
        let mp = &profile.sensor.multipath;
        let multipath = (mp.bounces() > 0).then_some((mp.bounces(), mp.samples));
        let sensor = Sensor::new(&profile.sensor, profile.modulation_hz, &camera);
        Ok(Renderer {
            net,
            geom,
            profile,
            camera,
            trajectory,
            rays,
            centre_rays,
            n_sub: n,
            pyramids,
            tiles_x,
            multipath,
            sensor,
            lanes: true,
        })
    }

    /// Number of frames of the trajectory.
    pub fn len(&self) -> usize {
        self.trajectory.len()
    }

    pub fn is_empty(&self) -> bool {
        self.trajectory.is_empty()
    }

    /// The pose of frame `index` (a single-pose trajectory repeats its pose).
    pub fn pose(&self, index: usize) -> Result<CameraPose> {
        self.trajectory.frame_pose(index)
    }

    /// Light and truth images of one pose; `seed` and `frame` key the random
    /// streams of the multipath estimate.
    pub fn render_light(&self, pose: &CameraPose, seed: u64, frame: u64) -> (LightImage, TruthImages) {
        self.render_light_with(pose, seed, frame, self.multipath)
    }

    /// Direct light only (and truth) of one pose.
    pub fn render_light_direct(&self, pose: &CameraPose) -> (LightImage, TruthImages) {
        self.render_light_with(pose, 0, 0, None)
    }

    fn render_light_with(&self, pose: &CameraPose, seed: u64, frame: u64, multipath: Option<(u32, u32)>) -> (LightImage, TruthImages) {
        let cam = &self.camera;
        let (w, h) = (cam.width, cam.height);
        let n2 = self.n_sub * self.n_sub;
        let i0 = self.profile.emitter.intensity;
        let f = self.profile.modulation_hz;
        let same_pipe = self.net.same_pipe(pose.place.run);
        // Rotations as matrices: 15 flops a vector instead of a quaternion's 30.
        let rotm = glam::DMat3::from_quat(pose.rotation);
        let invm = rotm.transpose();
        // Label codes of the primitives as seen from this pose's pipe run.
        let labels: Vec<f32> = (0..self.geom.prims.len()).map(|i| self.geom.label(i, &same_pipe).code()).collect();
        let o = pose.position;
        let ambiguity = self.profile.ambiguity_range_m();
        let mp = multipath.map(|(bounces, samples)| MultipathParams {
            bounces,
            samples: samples.div_ceil(n2 as u32).max(1),
            i0,
            modulation_hz: f,
        });
        // Primary rays: with few primitives, each tile's rays test only the
        // primitives its pyramid can reach, nearest first; else the BVH.
        let culled: Option<Vec<Vec<(f64, u32)>>> = self.geom.culls().then(|| {
            self.pyramids
                .par_iter()
                .map(|py| {
                    let mut c = Vec::new();
                    self.geom.cull(o, &py.rotated(&rotm), &mut c);
                    c
                })
                .collect()
        });
        let primary = |row: usize, col: usize, d: DVec3| match &culled {
            Some(tiles) => self.geom.trace_among(&tiles[(row / TILE_PX) * self.tiles_x + col / TILE_PX], o, d, NEAR_CLIP_M, f64::INFINITY),
            None => self.geom.trace(o, d, NEAR_CLIP_M, f64::INFINITY),
        };
        // The pixel-centre ray's hit of every pixel of a row, four rays at a
        // time where they share a tile.
        let row_hits = |row: usize, out: &mut HitRow| {
            let rays = if n2 == 1 { &self.rays[..] } else { &self.centre_rays[..] };
            trace_row(&self.geom, culled.as_deref(), self.tiles_x, &rays[row * w..(row + 1) * w], &rotm, o, row, self.lanes, out)
        };
        // Direct light only: whole rows in SIMD lanes (below).
        let lane_path = self.lanes && mp.is_none() && culled.is_some();
        // With sub-pixel rays, every pixel's centre ray first: it gives the
        // truth and, with `adaptive`, tells the edges from smooth surfaces
        // (the SIMD path records them as it goes).
        let centres = if n2 > 1 && !lane_path {
            let mut c = HitList::with_len(w * h);
            c.rows(w).into_par_iter().enumerate().for_each(|(row, mut out)| row_hits(row, &mut out));
            c
        } else {
            HitList::default()
        };
        let adaptive = n2 > 1 && self.profile.sensor.subpixel.adaptive;
        let shade = |hit: &Hit, d: DVec3, key: usize, direct: &mut [f64; 3], indirect: &mut [f64; 3], with_direct: bool| {
            self.shade(o, hit, d, mp.as_ref(), (seed, frame, key as u64), direct, indirect, with_direct)
        };
        // Direct light only: whole rows in SIMD lanes. With sub-pixel rays,
        // every pixel lit from its centre ray first, then the edge pixels
        // from all their rays.
        let frame = |tiles, rays| DirectFrame {
            geom: &self.geom,
            tiles,
            tiles_x: self.tiles_x,
            rays,
            rotm,
            invm,
            o,
            labels: &labels,
            i0,
            modulation_hz: f,
            ambiguity,
        };
        let (direct, edges) = match &culled {
            Some(tiles) if lane_path && n2 == 1 => (Some(frame(tiles, &self.rays)), None),
            Some(tiles) if lane_path => (Some(frame(tiles, &self.centre_rays)), Some(frame(tiles, &self.rays))),
            _ => (None, None),
        };
        // The centre hits the first pass records for the second.
        let mut lit_centres = if edges.is_some() { HitList::lean(w * h) } else { HitList::default() };
        let mut hit_rows: Vec<Option<HitRow>> =
            if edges.is_some() { lit_centres.rows(w).into_iter().map(Some).collect() } else { (0..h).map(|_| None).collect() };
        // Every element of these is written exactly once below (each row
        // loop writes every column of every channel), so they start
        // unwritten rather than zeroed: zeroing them cost 20 % of an ideal
        // frame.
        let n = w * h;
        let (mut re_b, mut im_b, mut dc_b) = (unwritten::<f64>(n), unwritten::<f64>(n), unwritten::<f64>(n));
        let mut t_b: [Vec<MaybeUninit<f32>>; 7] = std::array::from_fn(|_| unwritten(n));
        let [t_range, t_depth, t_label, t_range_direct, nx, ny, nz] = &mut t_b;
        re_b.par_chunks_mut(w)
            .zip(im_b.par_chunks_mut(w))
            .zip(dc_b.par_chunks_mut(w))
            .zip(t_range.par_chunks_mut(w))
            .zip(t_depth.par_chunks_mut(w))
            .zip(t_label.par_chunks_mut(w))
            .zip(t_range_direct.par_chunks_mut(w))
            .zip(nx.par_chunks_mut(w))
            .zip(ny.par_chunks_mut(w))
            .zip(nz.par_chunks_mut(w))
            .zip(hit_rows.par_iter_mut())
            .enumerate()
            .for_each_init(HitList::default, |hits, (row, ((((((((((re, im), dc), tr), td), tl), trd), tnx), tny), tnz), hit_row))| {
                let mut out = RowOut { re, im, dc, range: tr, depth: td, label: tl, range_direct: trd, normal: [tnx, tny, tnz] };
                if let Some(fr) = &direct {
                    direct_row(fr, row, &mut out, hit_row.as_mut());
                    return;
                }
                if n2 == 1 {
                    if hits.t.len() != w {
                        *hits = HitList::with_len(w);
                    }
                    row_hits(row, &mut hits.row());
                }
                for col in 0..w {
                    let p = row * w + col;
                    let (mut direct, mut indirect) = ([0.0f64; 3], [0.0f64; 3]);
                    // A smooth pixel is lit as its centre ray: its direct
                    // light and range are that ray's, its indirect light the
                    // mean of all n x n streams from its hit.
                    let mut lit_by_centre = n2 == 1;
                    let centre_hit = if n2 == 1 {
                        let d = rotm * self.rays[p];
                        let hit = hits.get(col);
                        if let Some(hit) = &hit {
                            shade(hit, d, p, &mut direct, &mut indirect, true);
                        }
                        hit
                    } else if adaptive && smooth(&centres, w, h, row, col) {
                        // One smooth surface: the centre ray's direct light,
                        // and the indirect light of all n x n streams from its
                        // hit.
                        if let Some(hit) = &centres.get(p) {
                            let d = rotm * self.centre_rays[p];
                            shade(hit, d, p * n2, &mut direct, &mut indirect, true);
                            if mp.is_some() {
                                for k in 1..n2 {
                                    shade(hit, d, p * n2 + k, &mut direct, &mut indirect, false);
                                }
                            }
                        }
                        lit_by_centre = true;
                        centres.get(p)
                    } else {
                        for k in 0..n2 {
                            let d = rotm * self.rays[p * n2 + k];
                            if let Some(hit) = &primary(row, col, d) {
                                shade(hit, d, p * n2 + k, &mut direct, &mut indirect, true);
                            }
                        }
                        centres.get(p)
                    };
                    let inv_n = 1.0 / n2 as f64;
                    let light = |k: usize| {
                        if lit_by_centre && n2 > 1 { direct[k] + indirect[k] * inv_n } else { (direct[k] + indirect[k]) * inv_n }
                    };
                    out.re[col].write(light(0));
                    out.im[col].write(light(1));
                    out.dc[col].write(light(2));
                    out.range_direct[col].write(direct_range(
                        centre_hit,
                        if lit_by_centre { 1 } else { n2 },
                        direct[0],
                        direct[1],
                        ambiguity,
                        f,
                    ));
                    // With sub-pixel rays the truth is that of the pixel centre.
                    write_truth(&mut out, col, centre_hit, self.centre_rays[p], &labels, &invm);
                }
            });
        // SAFETY: the row loops above wrote every element (all columns of
        // all rows, every channel, in both branches).
        let [range, depth, label, range_direct, nx, ny, nz] = t_b.map(|v| unsafe { assume_written(v) });
        let mut light = LightImage {
            width: w,
            height: h,
            re: unsafe { assume_written(re_b) },
            im: unsafe { assume_written(im_b) },
            dc: unsafe { assume_written(dc_b) },
        };
        let mut range_direct = range_direct;
        if let Some(fr) = edges {
            drop(hit_rows);
            let ef = EdgeFrame { fr, centres: &lit_centres, n2, adaptive, height: h };
            light
                .re
                .par_chunks_mut(w)
                .zip(light.im.par_chunks_mut(w))
                .zip(light.dc.par_chunks_mut(w))
                .zip(range_direct.par_chunks_mut(w))
                .enumerate()
                .for_each(|(row, (((re, im), dc), range_direct))| edge_row(&ef, row, &mut LightRow { re, im, dc, range_direct }));
        }
        (light, TruthImages { range, depth, label, range_direct, normal: [nx, ny, nz] })
    }

    /// The camera's own light returned along ray `d` from `o` from its first hit
    /// (added to `direct` as phasor and DC, when `with_direct`) and, with
    /// multipath, the indirect light of the random stream `key` (added to
    /// `indirect`).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn shade(
        &self,
        o: DVec3,
        hit: &Hit,
        d: DVec3,
        mp: Option<&MultipathParams>,
        key: (u64, u64, u64),
        direct: &mut [f64; 3],
        indirect: &mut [f64; 3],
        with_direct: bool,
    ) {
        let rho = self.geom.albedo_at(hit.prim, hit.point);
        if with_direct {
            let cos = hit.normal.dot(-d).max(0.0);
            let a = rho * self.profile.emitter.intensity * cos / (hit.t * hit.t);
            let (c, s) = sensor::phasor_of_path(2.0 * hit.t, self.profile.modulation_hz);
            direct[0] += a * c;
            direct[1] += a * s;
            direct[2] += a;
        }
        if let Some(mp) = mp {
            let mut rng = pixel_rng(key.0, key.1, key.2);
            let (ire, iim, idc) = indirect_pixel(&self.geom, o, hit.point, hit.normal, rho, hit.t, mp, &mut rng);
            indirect[0] += ire;
            indirect[1] += iim;
            indirect[2] += idc;
        }
    }

    /// Renders frame `index` into channels plus truth.
    ///
    /// The frame runs inside the thread pool: called from a thread outside
    /// it, each of the frame's parallel phases would otherwise be handed to
    /// the pool while the caller sleeps, a round trip per phase.
    pub fn render(&self, index: usize, seed: u64) -> Result<Rendered> {
        rayon::scope(|_| self.render_in_pool(index, seed))
    }

    /// `gt.object`: the index of the object each pixel's centre ray sees,
    /// -1 elsewhere. The rays of pixels labelled "object" are traced again
    /// (the same hit as the render's: [`SceneGeometry::trace`] and the
    /// culled lane path agree bit for bit); only those, so pipe scenes pay
    /// nothing.
    fn object_image(&self, pose: &CameraPose, label: &[f32]) -> Vec<f32> {
        let object = Label::Object.code();
        let rotm = glam::DMat3::from_quat(pose.rotation);
        label
            .par_iter()
            .enumerate()
            .map(|(p, &l)| {
                if l != object {
                    return -1.0;
                }
                match self.geom.trace(pose.position, rotm * self.centre_rays[p], NEAR_CLIP_M, f64::INFINITY) {
                    Some(h) => match self.geom.prims[h.prim].owner {
                        Owner::Object(i) => i as f32,
                        _ => -1.0,
                    },
                    None => -1.0,
                }
            })
            .collect()
    }

    fn render_in_pool(&self, index: usize, seed: u64) -> Result<Rendered> {
        let pose = self.pose(index)?;
        let (light, t) = self.render_light(&pose, seed, index as u64 * 4);
        let out = if self.profile.sensor.motion.enabled && self.profile.sensor.motion.tap_spacing_s > 0.0 && self.trajectory.moves() {
            // Taps integrated one after another while the camera moves: tap k
            // sees the scene from the pose k * tap_spacing_s after the frame's.
            // Its direct light is rendered from that pose; its indirect light
            // is tap 0's (multipath changes by far less than its own
            // sampling noise over the few centimetres of one exposure).
            let dt = self.profile.sensor.motion.tap_spacing_s;
            let indirect = self.multipath.map(|_| {
                let (d0, _) = self.render_light_direct(&pose);
                (
                    light.re.iter().zip(&d0.re).map(|(a, b)| a - b).collect::<Vec<_>>(),
                    light.im.iter().zip(&d0.im).map(|(a, b)| a - b).collect::<Vec<_>>(),
                    light.dc.iter().zip(&d0.dc).map(|(a, b)| a - b).collect::<Vec<_>>(),
                )
            });
            let lights: Vec<LightImage> = (0..4)
                .map(|k| {
                    if k == 0 {
                        return light.clone();
                    }
                    let (mut l, _) = self.render_light_direct(&self.trajectory.at_time(pose.time_s + k as f64 * dt));
                    if let Some((re, im, dc)) = &indirect {
                        for i in 0..l.re.len() {
                            l.re[i] += re[i];
                            l.im[i] += im[i];
                            l.dc[i] += dc[i];
                        }
                    }
                    l
                })
                .collect();
            self.sensor.read_out_taps([&lights[0], &lights[1], &lights[2], &lights[3]], seed, index as u64)
        } else {
            self.sensor.read_out(&light, seed, index as u64)
        };
        let (w, h) = (self.camera.width, self.camera.height);
        let mut frame = Frame::new(w, h);
        frame.insert(channels::RANGE, out.range)?;
        frame.insert(channels::AMPLITUDE, out.amplitude)?;
        frame.insert(channels::INTENSITY, out.intensity)?;
        frame.insert(channels::CONFIDENCE, out.confidence)?;
        if let Some(taps) = out.taps {
            for (k, t) in taps.into_iter().enumerate() {
                frame.insert(&format!("tap{k}"), t)?;
            }
        }
        frame.insert(channels::GT_RANGE, t.range)?;
        frame.insert(channels::GT_DEPTH, t.depth)?;
        frame.insert(channels::GT_LABEL, t.label)?;
        frame.insert(channels::GT_RANGE_DIRECT, t.range_direct)?;
        let [x, y, z] = t.normal;
        frame.insert(channels::GT_NORMAL_X, x)?;
        frame.insert(channels::GT_NORMAL_Y, y)?;
        frame.insert(channels::GT_NORMAL_Z, z)?;
        let mut truth = frame_truth(&self.net, &pose);
        truth.route_arc_m = self.trajectory.route_arc_m(index);
        if !self.net.objects.is_empty() {
            let index_image = self.object_image(&pose, frame.channel(channels::GT_LABEL)?);
            let mut visible = vec![0usize; self.net.objects.len()];
            for &v in &index_image {
                if v >= 0.0 {
                    visible[v as usize] += 1;
                }
            }
            truth.objects =
                self.net.objects.iter().enumerate().map(|(i, o)| o.truth(i, pose.position, pose.rotation, visible[i])).collect();
            frame.insert(channels::GT_OBJECT, index_image)?;
        }
        Ok(Rendered { frame, truth, pose })
    }
}
