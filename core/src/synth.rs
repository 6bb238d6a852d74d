//! Analytic synthetic frames for tests and benchmarks: a camera inside a
//! cylinder or cone (a [`PipeModel`]), optionally with a side branch (a
//! second cylinder whose opening cuts the wall, as at a T or Y junction)
//! and an end wall, ray-cast exactly per pixel centre. Independent of the
//! simulator (which `core` must not depend on): the range is the hit
//! distance along each pixel ray, the amplitude the ideal profile's
//! `albedo * |cos| / d^2`.

use crate::camera::CameraModel;
use crate::fit::PipeModel;
use crate::frame::{Frame, Label, channels};
use glam::DVec3;

/// A branch pipe: an infinite half-cylinder starting on the main axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Branch {
    /// Where the branch axis leaves the main axis (camera frame).
    pub origin: DVec3,
    /// Unit direction of the branch axis (away from the main pipe).
    pub direction: DVec3,
    pub radius: f64,
}

/// A synthetic scene seen from the camera at the origin.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthScene {
    pub pipe: PipeModel,
    pub branch: Option<Branch>,
    /// A flat wall across the pipe at this h (pipe frame).
    pub end_wall_h: Option<f64>,
    pub albedo: f64,
}

/// What one ray hits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    pub t: f64,
    pub normal: DVec3,
    pub label: Label,
}

/// Both roots (ascending) of the ray `t d` against the infinite cylinder
/// through `o` along unit `u` with radius `r`.
fn cylinder_roots(d: DVec3, o: DVec3, u: DVec3, r: f64) -> Option<(f64, f64)> {
    let w = -o;
    let a = d - u * d.dot(u);
    let b = w - u * w.dot(u);
    let qa = a.dot(a);
    if qa < 1e-18 {
        return None;
    }
    let qb = 2.0 * a.dot(b);
    let qc = b.dot(b) - r * r;
    let disc = qb * qb - 4.0 * qa * qc;
    if disc < 0.0 {
        return None;
    }
    let s = disc.sqrt();
    Some(((-qb - s) / (2.0 * qa), (-qb + s) / (2.0 * qa)))
}

impl SynthScene {
    /// The main pipe, a 0.20 m radius cylinder on the camera axis, with
    /// albedo 0.5: `straight.toml`'s pipe.
    pub fn straight() -> Self {
        SynthScene { pipe: PipeModel::on_camera_axis(0.2), branch: None, end_wall_h: None, albedo: 0.5 }
    }

    /// Inside the branch cylinder (and on its side of the main axis)?
    fn in_branch(&self, p: DVec3) -> bool {
        match self.branch {
            Some(b) => {
                let q = p - b.origin;
                let s = q.dot(b.direction);
                s > 0.0 && (q - b.direction * s).length_squared() < b.radius * b.radius
            }
            None => false,
        }
    }

    /// Casts the unit ray `d` from the camera centre.
    pub fn cast(&self, d: DVec3) -> Option<Hit> {
        let axis = self.pipe.axis;
        let u = axis.direction();
        let o = axis.origin();
        let h_of = |p: DVec3| (p - o).dot(u);
        let wall = self.pipe.ray_intersection(d).map(|t| {
            let p = d * t;
            let q = p - o;
            let h = q.dot(u);
            let radial = (q - u * h).normalize_or_zero();
            // Surface rho = r + k h: normal along (radial - k u).
            let n = (radial - u * self.pipe.steepness).normalize_or_zero();
            Hit { t, normal: n, label: Label::PipeWall }
        });
        let end = self.end_wall_h.and_then(|he| {
            let du = d.dot(u);
            let t = (he - h_of(DVec3::ZERO)) / du;
            (du > 1e-12 && t > 0.0).then_some(Hit { t, normal: -u, label: Label::EndWall })
        });
        let first = match (wall, end) {
            (Some(w), Some(e)) => Some(if e.t < w.t { e } else { w }),
            (w, e) => w.or(e),
        }?;
        if first.label == Label::PipeWall && self.in_branch(d * first.t) {
            // Through the opening: the ray runs inside the branch until it
            // leaves the branch cylinder.
            let b = self.branch?;
            let (_, t_out) = cylinder_roots(d, b.origin, b.direction, b.radius)?;
            if t_out > first.t {
                let p = d * t_out;
                let q = p - b.origin;
                let s = q.dot(b.direction);
                let n = (q - b.direction * s).normalize_or_zero();
                let hit = Hit { t: t_out, normal: n, label: Label::BranchOrBend };
                return match end {
                    Some(e) if e.t < t_out && !self.in_branch(d * e.t) => Some(e),
                    _ => Some(hit),
                };
            }
        }
        Some(first)
    }

    /// Renders `range`, `amplitude` and `gt.label` (range 0 and label
    /// "nothing" where a ray hits nothing).
    pub fn render(&self, camera: &CameraModel) -> Frame {
        let rays = camera.pixel_rays();
        self.render_rays(&rays, camera.width, camera.height)
    }

    /// As [`SynthScene::render`] with precomputed unit rays.
    pub fn render_rays(&self, rays: &[DVec3], width: usize, height: usize) -> Frame {
        let n = width * height;
        let (mut range, mut amp, mut label) = (vec![0f32; n], vec![0f32; n], vec![0f32; n]);
        for (i, &d) in rays.iter().enumerate().take(n) {
            if let Some(hit) = self.cast(d) {
                range[i] = hit.t as f32;
                amp[i] = (self.albedo * hit.normal.dot(d).abs() / (hit.t * hit.t)) as f32;
                label[i] = hit.label.code();
            } else {
                label[i] = Label::Nothing.code();
            }
        }
        let mut f = Frame::new(width, height);
        // Sizes match by construction.
        let _ = f.insert(channels::RANGE, range);
        let _ = f.insert(channels::AMPLITUDE, amp);
        let _ = f.insert(channels::GT_LABEL, label);
        f
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn straight_pipe_range_matches_closed_form() {
        // On the axis of a cylinder of radius r, a ray at angle a from the
        // axis meets the wall at t = r / sin a.
        let cam = CameraModel::centred(176, 144, 8e-3, 40e-6);
        let f = SynthScene::straight().render(&cam);
        let rays = cam.pixel_rays();
        for &i in &[0usize, 1000, 5000, 12000, 25000] {
            let a = rays[i].z.acos();
            let want = 0.2 / a.sin();
            assert!((f.channel("range").unwrap()[i] as f64 - want).abs() < 1e-5 * want);
            // amplitude = albedo cos / t^2 with cos = sin a (normal radial).
            let amp = 0.5 * a.sin() / (want * want);
            assert!((f.channel("amplitude").unwrap()[i] as f64 - amp).abs() < 1e-5 * amp);
        }
    }

    #[test]
    fn t_branch_opening_sends_rays_into_the_branch() {
        let mut s = SynthScene::straight();
        s.branch = Some(Branch { origin: DVec3::new(0.0, 0.0, 1.2), direction: DVec3::X, radius: 0.2 });
        // A ray to the right wall at h = 1.2 (inside the opening) exits the
        // branch on its far side: beyond x = 0.2 and at h in (1.0, 1.4).
        let d = DVec3::new(0.2, 0.0, 1.2).normalize();
        let hit = s.cast(d).unwrap();
        assert_eq!(hit.label, Label::BranchOrBend);
        let p = d * hit.t;
        assert!(p.x > 0.2 && p.z > 1.2 && p.z <= 1.4 + 1e-9, "{p}");
        assert!(((p.z - 1.2).powi(2) + p.y * p.y - 0.04).abs() < 1e-9);
        // The same ray to the left wall stays on the pipe wall.
        let d = DVec3::new(-0.2, 0.0, 1.2).normalize();
        assert_eq!(s.cast(d).unwrap().label, Label::PipeWall);
    }
}
