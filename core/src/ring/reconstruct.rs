//! Stripe pixels -> 3D points on the laser plane, one cross-section per
//! frame, and the point cloud of a run (the laser-ring paper, section 3,
//! eqs. 6, 9 and 13).
//!
//! The laser sheet is the plane `z = H` (`H` = the baseline, 76 mm on the
//! ASODVS, section 6.4) of the sensor frame, perpendicular to the axis. The
//! ray of stripe pixel `(u, v)` ([`OmniCamera::pixel_to_ray`], unit `d`,
//! `d_z = cos alpha` with `alpha` the incidence angle of eq. 6) meets it at
//! range `r = H / cos alpha` (eq. 9), i.e. at `P = r d`:
//!
//! `x = r sin(alpha) cos(phi)`, `y = r sin(alpha) sin(phi)`, `z = H`,
//!
//! with `phi` the ray's direction in the sensor plane. This is eq. 13 with
//! the paper's `cos alpha` read as the cosine of the elevation above the
//! plane (eq. 13 measures the angle from the plane, eq. 9 from the axis);
//! the radial distance is `H tan(alpha)`. Rays that do not cross the plane
//! ahead (`d_z <= 0` for `H > 0`) give no point.
//!
//! Cross-section coordinates are `(x, y)` in metres in the sensor frame;
//! azimuths use the project's convention `theta = atan2(-y, -x)`.
//! [`PointCloud`] stacks sections into the world frame from each frame's
//! camera-to-world pose and writes PLY atomically ([`crate::fsutil`]).

use crate::ring::RingError;
use crate::ring::camera::OmniCamera;
use crate::ring::stripe::StripePoint;
use glam::{DQuat, DVec3};
use std::path::Path;

/// Least `d_z` of a unit ray for it to meet the laser plane (assumed:
/// cos(89.99 deg); a ray closer to parallel meets it beyond any pipe).
const MIN_RAY_DZ: f64 = 1.745e-4;

/// The point where the ray of pixel `(u, v)` meets the laser plane `z =
/// baseline_m` (eq. 9), in the sensor frame; `None` outside the annulus or
/// where the ray does not cross the plane ahead.
pub fn pixel_to_plane(camera: &OmniCamera, baseline_m: f64, u: f64, v: f64) -> Option<DVec3> {
    let d = camera.pixel_to_ray(u, v)?;
    ray_to_plane(d, baseline_m)
}

/// The point where unit ray `d` meets the plane `z = baseline_m`: `r d` with
/// `r = baseline_m / d_z` (eq. 9, `d_z = cos alpha`).
pub fn ray_to_plane(d: DVec3, baseline_m: f64) -> Option<DVec3> {
    if !(baseline_m.is_finite() && baseline_m != 0.0) {
        return None;
    }
    let dz = d.z * baseline_m.signum();
    if dz.is_nan() || dz < MIN_RAY_DZ {
        return None;
    }
    Some(d * (baseline_m / d.z))
}

/// The cross-section of one frame: the laser plane's points, sensor frame.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CrossSection {
    /// `(x, y)` in metres on the plane `z = baseline`, in azimuth order.
    pub points: Vec<[f64; 2]>,
    /// Azimuth `atan2(-y, -x)` of each point (rad, [0, 2 pi)).
    pub azimuths: Vec<f64>,
}

impl CrossSection {
    /// The section of the stripe points (one per azimuth, `None` skipped),
    /// seen by `camera` with the laser plane at `baseline_m`. An error when
    /// no point reaches the plane.
    pub fn from_stripe(camera: &OmniCamera, baseline_m: f64, stripe: &[Option<StripePoint>]) -> Result<CrossSection, RingError> {
        let mut points = Vec::with_capacity(stripe.len());
        let mut azimuths = Vec::with_capacity(stripe.len());
        for p in stripe.iter().flatten() {
            if let Some(q) = pixel_to_plane(camera, baseline_m, p.u, p.v) {
                points.push([q.x, q.y]);
                azimuths.push(azimuth(q.x, q.y));
            }
        }
        if points.is_empty() {
            return Err(RingError::NoStripe(format!(
                "none of {} stripe points meets the laser plane z = {baseline_m} m",
                stripe.iter().flatten().count()
            )));
        }
        Ok(CrossSection { points, azimuths })
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether the section has no point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The section's points in the sensor frame, `z = baseline_m`.
    pub fn sensor_points(&self, baseline_m: f64) -> impl Iterator<Item = DVec3> + '_ {
        self.points.iter().map(move |p| DVec3::new(p[0], p[1], baseline_m))
    }

    /// The section's points in the world frame, from the frame's
    /// camera-to-world pose (`world = rotation * sensor + position`).
    pub fn to_world(&self, baseline_m: f64, position: DVec3, rotation: DQuat) -> Vec<DVec3> {
        self.sensor_points(baseline_m).map(|p| rotation * p + position).collect()
    }
}

/// The project's azimuth `atan2(-y, -x)` in [0, 2 pi) (0 left, pi/2 up, pi
/// right).
pub fn azimuth(x: f64, y: f64) -> f64 {
    let a = (-y).atan2(-x).rem_euclid(std::f64::consts::TAU);
    // rem_euclid can round up to exactly 2 pi.
    if a >= std::f64::consts::TAU { 0.0 } else { a }
}

/// PLY encoding.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlyFormat {
    /// `format ascii 1.0`, shortest round-trip decimals.
    Ascii,
    /// `format binary_little_endian 1.0`.
    BinaryLittleEndian,
}

/// World points of a run, with the index of the frame each came from.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PointCloud {
    /// World points (m).
    pub points: Vec<DVec3>,
    /// Frame index of each point.
    pub frames: Vec<u32>,
}

impl PointCloud {
    /// An empty cloud.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a frame's section, placed by its camera-to-world pose.
    pub fn push_section(&mut self, frame: u32, section: &CrossSection, baseline_m: f64, position: DVec3, rotation: DQuat) {
        let pts = section.to_world(baseline_m, position, rotation);
        self.frames.extend(std::iter::repeat_n(frame, pts.len()));
        self.points.extend(pts);
    }

    /// The PLY bytes: vertices with `double x, y, z` and `uint frame`.
    pub fn to_ply(&self, format: PlyFormat) -> Vec<u8> {
        let name = match format {
            PlyFormat::Ascii => "ascii",
            PlyFormat::BinaryLittleEndian => "binary_little_endian",
        };
        let mut out = format!(
            "ply\nformat {name} 1.0\ncomment tofpipe laser-ring point cloud, world frame, metres\nelement vertex {}\n\
             property double x\nproperty double y\nproperty double z\nproperty uint frame\nend_header\n",
            self.points.len()
        )
        .into_bytes();
        for (p, f) in self.points.iter().zip(&self.frames) {
            match format {
                PlyFormat::Ascii => out.extend(format!("{} {} {} {f}\n", p.x, p.y, p.z).into_bytes()),
                PlyFormat::BinaryLittleEndian => {
                    for c in [p.x, p.y, p.z] {
                        out.extend(c.to_le_bytes());
                    }
                    out.extend(f.to_le_bytes());
                }
            }
        }
        out
    }

    /// Writes the cloud as PLY, atomically.
    pub fn write_ply(&self, path: &Path, format: PlyFormat) -> Result<(), RingError> {
        crate::fsutil::write_atomic(path, &self.to_ply(format))
            .map_err(|e| RingError::Io { path: path.to_path_buf(), message: e.to_string() })
    }
}
