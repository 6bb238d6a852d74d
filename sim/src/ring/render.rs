//! The ring renderer: a scene seen by the laser-ring profiler of the
//! laser-ring paper (sections 2-3), one frame per trajectory pose.
//!
//! The sensor sits where the trajectory puts the camera (on the robot's
//! axis unless the scene's mount offsets it), sensor frame = camera frame
//! (x right, y down, z forward along the pipe). For every pixel whose
//! centre lies in the mirror's annulus:
//!
//! 1. the ray of [`OmniCamera::pixel_to_ray`], turned to the world, is
//!    traced to its first hit: truth `gt.range` (m along the ray),
//!    `gt.label`, `gt.normal.X/Y/Z` (sensor frame, facing the sensor);
//! 2. `texture`: the hit's radiance under the lamp at the viewpoint
//!    ([`super::texture`]);
//! 3. `laser`: the hit's radiance in the laser sheet ([`super::laser`]),
//!    if the hit sees the sheet's axis point (shadow ray). A sheet of 1 mm
//!    is thinner than a pixel's footprint on the wall, so a pixel where the
//!    sheet may fall is integrated over `n x n` stratified sub-samples
//!    (fixed pattern, `optics.supersample`): those whose 3 x 3
//!    neighbourhood of centre hits spans the plane `z = baseline` widened by
//!    `optics.cutoff_sigmas` sigma. Sub-samples outside the annulus get no
//!    light. Elsewhere the centre value stands (0 beyond the cutoff);
//! 4. both images are blurred by the optics' PSF ([`super::blur`]), turned
//!    to electrons (`electrons_per_radiance` of each channel) and read out
//!    ([`super::noise`]).
//!
//! Pixels whose centre is outside the annulus read 0 and have no truth
//! (range and normal NaN, label "nothing"). The pixel's solid angle and the
//! mirror's reflectance are folded into `electrons_per_radiance` (taken as
//! the same for every pixel: assumed).
//!
//! Rows are rendered in parallel; every pixel's value depends only on the
//! scene, the pose and its own random stream, so the bytes do not depend
//! on the thread count.

use super::laser::Sheet;
use super::profile::RingProfile;
use super::{blur, noise, texture, truth};
use crate::error::{Result, SimError};
use crate::geometry::SceneGeometry;
use crate::network::Network;
use crate::scene::Scene;
use crate::trajectory::{self, CameraPose};
use glam::{DQuat, DVec3};
use rayon::prelude::*;
use tofpipe_core::frame::{Frame, Label};
use tofpipe_core::ring::camera::OmniCamera;
use tofpipe_core::ring::dataset::{RingTruth, channels};

/// Longest primary ray (m): beyond any scene the limits allow (assumed).
const MAX_RAY_M: f64 = 1e4;
/// The shadow ray stops this short of the lit point (m): far above the
/// round-off of a hit (~1e-15 m relative), far below any geometry.
pub const SHADOW_EPS_M: f64 = 1e-6;

/// One rendered frame.
#[derive(Debug, Clone)]
pub struct RingFrame {
    /// Channels [`channels::ALL`].
    pub frame: Frame,
    pub truth: RingTruth,
    pub pose: CameraPose,
    /// Distance along the route (m), see [`RingRenderer::odometry_m`].
    pub odometry_m: f64,
}

/// A pixel ray's first hit, in the sensor frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PixelHit {
    /// Unit ray (sensor frame).
    pub ray: DVec3,
    /// Distance along the ray (m).
    pub range_m: f64,
    /// Hit point (sensor frame, m).
    pub point: DVec3,
    /// Unit normal facing the sensor (sensor frame).
    pub normal: DVec3,
    pub albedo: f64,
    pub label: Label,
}

/// A scene ready to render with a ring profile.
pub struct RingRenderer {
    pub net: Network,
    pub geom: SceneGeometry,
    pub profile: RingProfile,
    pub trajectory: trajectory::Trajectory,
    sheet: Sheet,
    /// Odometry of each frame where the trajectory is a list of poses.
    listed_odometry: Vec<f64>,
}

/// What the centre pass keeps of a pixel.
#[derive(Debug, Clone, Copy)]
struct Centre {
    range: f64,
    /// Sensor-frame z of the hit minus the baseline; NaN for no hit.
    dz: f64,
    normal: DVec3,
    label: f32,
    texture: f64,
    laser: f64,
}

const NO_HIT: Centre = Centre { range: f64::NAN, dz: f64::NAN, normal: DVec3::NAN, label: 0.0, texture: 0.0, laser: 0.0 };

impl RingRenderer {
    /// Builds the network, geometry and trajectory of `scene` for `profile`
    /// (validated again here: a profile built in code gets the checks a
    /// loaded one had).
    pub fn new(scene: &Scene, profile: RingProfile) -> Result<RingRenderer> {
        profile.validate().map_err(|e| SimError::Render(format!("ring profile {}: {e}", profile.name)))?;
        let net = Network::build(scene)?;
        let trajectory = trajectory::trajectory(scene, &net)?;
        let geom = SceneGeometry::from_network(&net);
        let sheet = Sheet::new(&profile.laser, profile.optics.cutoff_sigmas);
        let mut listed_odometry = Vec::new();
        if !trajectory.moves() {
            // Explicit poses: the polyline through them; a route of one pose:
            // its start along the route.
            let t = scene.file.trajectory.get_ref();
            let start = if t.route.is_some() { t.start_m.as_ref().map_or(0.0, |s| *s.get_ref()) } else { 0.0 };
            let mut acc = start;
            let mut prev: Option<DVec3> = None;
            for p in trajectory.poses() {
                if let Some(q) = prev {
                    acc += (p.position - q).length();
                }
                prev = Some(p.position);
                listed_odometry.push(acc);
            }
        }
        check_clearance(&geom, trajectory.poses(), profile.robot.radius_m)?;
        Ok(RingRenderer { net, geom, profile, trajectory, sheet, listed_odometry })
    }

    pub fn camera(&self) -> &OmniCamera {
        &self.profile.camera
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

    /// Distance travelled along the route at frame `index` (m): the route's
    /// arc length for a route, the polyline through the poses for explicit
    /// poses.
    pub fn odometry_m(&self, index: usize) -> f64 {
        self.trajectory
            .route_arc_m(index)
            .or_else(|| self.listed_odometry.get(index).copied())
            .or_else(|| self.listed_odometry.last().copied())
            .unwrap_or(0.0)
    }

    /// The albedo at a hit (albedo patterns included).
    fn albedo(&self, prim: usize, point_world: DVec3) -> f64 {
        self.geom.albedo_at(prim, point_world)
    }

    /// The first hit of the sensor-frame unit ray `ray` from the viewpoint
    /// at `pose`; `same_pipe` as [`Network::same_pipe`] of the pose's run.
    fn hit(&self, pose: &CameraPose, inv: DQuat, ray: DVec3, same_pipe: &[usize]) -> Option<PixelHit> {
        let h = self.geom.trace(pose.position, pose.rotation * ray, 0.0, MAX_RAY_M)?;
        Some(PixelHit {
            ray,
            range_m: h.t,
            point: inv * (h.point - pose.position),
            normal: inv * h.normal,
            albedo: self.albedo(h.prim, h.point),
            label: self.geom.label(h.prim, same_pipe),
        })
    }

    /// The hit of pixel `(u, v)` (pixel centres at integers), `None`
    /// outside the annulus or where the ray meets nothing.
    pub fn pixel_hit(&self, pose: &CameraPose, u: f64, v: f64) -> Option<PixelHit> {
        let ray = self.profile.camera.pixel_to_ray(u, v)?;
        self.hit(pose, pose.rotation.inverse(), ray, &self.net.same_pipe(pose.place.run))
    }

    /// The laser radiance of a hit, shadow ray included.
    fn laser_radiance(&self, pose: &CameraPose, h: &PixelHit) -> f64 {
        if !self.sheet.near(h.point) {
            return 0.0;
        }
        let l = self.sheet.radiance(h.point, h.normal, h.albedo);
        if l <= 0.0 {
            return 0.0;
        }
        let to = h.point - self.sheet.origin;
        let dist = to.length();
        let o = pose.position + pose.rotation * self.sheet.origin;
        if dist > SHADOW_EPS_M && self.geom.occluded(o, pose.rotation * (to / dist), 0.0, dist - SHADOW_EPS_M) {
            return 0.0;
        }
        l
    }

    /// Renders frame `index` with noise streams keyed by `seed`.
    pub fn render(&self, index: usize, seed: u64) -> Result<RingFrame> {
        let pose = self.pose(index)?;
        let mut f = rayon::scope(|_| self.render_pose(&pose, index as u64, seed))?;
        f.odometry_m = self.odometry_m(index);
        Ok(f)
    }

    /// Renders the sensor at `pose`; `stream` keys the frame's noise (the
    /// frame index in [`RingRenderer::render`]).
    pub fn render_pose(&self, pose: &CameraPose, stream: u64, seed: u64) -> Result<RingFrame> {
        let cam = &self.profile.camera;
        let (w, h) = (cam.width, cam.height);
        let inv = pose.rotation.inverse();
        let same_pipe = self.net.same_pipe(pose.place.run);
        let lamp = &self.profile.lamp;
        // 1-2: centre rays, truth, texture, the laser at the centre.
        let mut centres = vec![NO_HIT; w * h];
        centres.par_chunks_mut(w).enumerate().for_each(|(row, out)| {
            for (col, c) in out.iter_mut().enumerate() {
                let Some(ray) = cam.pixel_to_ray(col as f64, row as f64) else { continue };
                let Some(hit) = self.hit(pose, inv, ray, &same_pipe) else { continue };
                *c = Centre {
                    range: hit.range_m,
                    dz: hit.point.z - self.sheet.origin.z,
                    normal: hit.normal,
                    label: hit.label.code(),
                    texture: texture::lamp_radiance(lamp.intensity_w_per_sr, hit.range_m, ray.dot(hit.normal).abs(), hit.albedo),
                    laser: self.laser_radiance(pose, &hit),
                };
            }
        });
        // 3: the laser integrated over the pixel where the sheet may fall.
        let n = self.profile.optics.supersample.max(1) as usize;
        let margin = self.sheet.cutoff_m;
        let mut laser = vec![0.0; w * h];
        laser.par_chunks_mut(w).enumerate().for_each(|(row, out)| {
            for (col, l) in out.iter_mut().enumerate() {
                let c = &centres[row * w + col];
                if c.range.is_nan() {
                    continue;
                }
                let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
                for y in row.saturating_sub(1)..(row + 2).min(h) {
                    for x in col.saturating_sub(1)..(col + 2).min(w) {
                        let dz = centres[y * w + x].dz;
                        if !dz.is_nan() {
                            lo = lo.min(dz);
                            hi = hi.max(dz);
                        }
                    }
                }
                if n == 1 || lo > margin || hi < -margin {
                    *l = c.laser;
                    continue;
                }
                let mut sum = 0.0;
                for j in 0..n {
                    for i in 0..n {
                        let u = col as f64 + (i as f64 + 0.5) / n as f64 - 0.5;
                        let v = row as f64 + (j as f64 + 0.5) / n as f64 - 0.5;
                        if let Some(ray) = cam.pixel_to_ray(u, v)
                            && let Some(hit) = self.hit(pose, inv, ray, &same_pipe)
                        {
                            sum += self.laser_radiance(pose, &hit);
                        }
                    }
                }
                *l = sum / (n * n) as f64;
            }
        });
        let mut tex: Vec<f64> = centres.iter().map(|c| c.texture).collect();
        // 4: optics, electrons, read-out.
        let sigma = self.profile.optics.blur_sigma_px;
        blur::gaussian_blur(&mut laser, w, h, sigma);
        blur::gaussian_blur(&mut tex, w, h, sigma);
        let kl = self.profile.laser.electrons_per_radiance;
        let kt = self.profile.lamp.electrons_per_radiance;
        laser.iter_mut().for_each(|v| *v *= kl);
        tex.iter_mut().for_each(|v| *v *= kt);
        let nz = &self.profile.noise;
        let mut frame = Frame::new(w, h);
        frame.insert(channels::LASER, noise::read_out(&laser, nz, seed, 2 * stream))?;
        frame.insert(channels::TEXTURE, noise::read_out(&tex, nz, seed, 2 * stream + 1))?;
        frame.insert(channels::GT_RANGE, centres.iter().map(|c| c.range as f32).collect())?;
        frame.insert(channels::GT_LABEL, centres.iter().map(|c| c.label).collect())?;
        frame.insert(channels::GT_NORMAL_X, centres.iter().map(|c| c.normal.x as f32).collect())?;
        frame.insert(channels::GT_NORMAL_Y, centres.iter().map(|c| c.normal.y as f32).collect())?;
        frame.insert(channels::GT_NORMAL_Z, centres.iter().map(|c| c.normal.z as f32).collect())?;
        let truth = truth::ring_truth(&self.net, &self.geom, pose, self.profile.laser.baseline_m);
        Ok(RingFrame { frame, truth, pose: *pose, odometry_m: 0.0 })
    }
}

/// Rays around the axis, in the plane of the viewpoint, that look for a
/// wall closer than the robot's radius (1 degree apart: a 40 cm pipe's wall
/// between two of them bulges by 15 um, far under any robot's margin).
pub const CLEARANCE_RAYS: usize = 360;

/// Refuses a trajectory along which the robot does not fit: at some pose a
/// wall comes closer to the sensor's axis than `radius_m` (a duct narrower
/// than the robot, a dent it would hit).
pub fn check_clearance(geom: &SceneGeometry, poses: impl Iterator<Item = CameraPose>, radius_m: f64) -> Result<()> {
    if radius_m <= 0.0 {
        return Ok(());
    }
    for (i, pose) in poses.enumerate() {
        let mut nearest = f64::INFINITY;
        for k in 0..CLEARANCE_RAYS {
            let a = std::f64::consts::TAU * k as f64 / CLEARANCE_RAYS as f64;
            let d = pose.rotation * DVec3::new(a.cos(), a.sin(), 0.0);
            if let Some(h) = geom.trace(pose.position, d, 0.0, radius_m) {
                nearest = nearest.min(h.t);
            }
        }
        if nearest < radius_m {
            return Err(SimError::Render(format!(
                "frame {i}: a wall {:.3} m from the sensor's axis, closer than the robot's radius (robot.radius_m = {radius_m} m in the ring profile): the pipe is narrower than the robot",
                nearest
            )));
        }
    }
    Ok(())
}
