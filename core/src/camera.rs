//! The camera model: pinhole intrinsics with Brown-Conrady lens distortion
//! (radial k1, k2, k3 and tangential p1, p2, the OpenCV convention).
//!
//! Conventions (DESIGN.md): camera frame x right, y down, z forward. Pixel
//! `(i, j)` (column, row) has its centre at image coordinates `(u, v) = (i, j)`
//! (OpenCV), so a principal point "at the centre" of a W x H sensor is
//! `((W - 1) / 2, (H - 1) / 2)`.
//!
//! `range` is the radial distance along a pixel's ray (what the phase of a ToF
//! camera measures); `depth` is the z coordinate of the point.

use crate::error::{CoreError, Result};
use crate::tomldoc::{FieldError, Limit, check_range};
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Largest image side of a camera model, pixels (the cameras of interest
/// have at most 640 x 480; the bound keeps a typo from allocating
/// gigabytes). Camera profiles, which the renderer allocates rays for,
/// allow at most [`MAX_RENDER_SIDE`].
pub const MAX_IMAGE_SIDE: usize = 16384;
/// Largest image side a camera profile may render, pixels.
pub const MAX_RENDER_SIDE: usize = 4096;
/// Largest angle between a pixel's ray and the optical axis, degrees: the
/// renderer bounds bundles of rays by planes through their mean, which
/// needs every ray well in front of the camera.
pub const MAX_FIELD_ANGLE_DEG: f64 = 75.0;
/// Pixel stride of [`CameraModel::validate`]'s lens check.
pub const LENS_CHECK_STRIDE_PX: usize = 4;

/// Lens distortion coefficients (OpenCV's `k1, k2, p1, p2, k3`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Distortion {
    pub k1: f64,
    pub k2: f64,
    pub k3: f64,
    pub p1: f64,
    pub p2: f64,
}

impl Distortion {
    pub fn is_zero(&self) -> bool {
        *self == Distortion::default()
    }

    /// Maps ideal normalised coordinates to distorted ones.
    pub fn distort(&self, x: f64, y: f64) -> (f64, f64) {
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        let xd = x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y;
        (xd, yd)
    }

    /// The Jacobian of [`Distortion::distort`] at `(x, y)`:
    /// `(dxd/dx, dxd/dy, dyd/dy)` (`dyd/dx = dxd/dy`).
    pub fn jacobian(&self, x: f64, y: f64) -> (f64, f64, f64) {
        let Distortion { k1, k2, k3, p1, p2 } = *self;
        let r2 = x * x + y * y;
        let r4 = r2 * r2;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        let dr = k1 + 2.0 * k2 * r2 + 3.0 * k3 * r4;
        let dxx = radial + 2.0 * x * x * dr + 2.0 * p1 * y + 6.0 * p2 * x;
        let dxy = 2.0 * x * y * dr + 2.0 * p1 * x + 2.0 * p2 * y;
        let dyy = radial + 2.0 * y * y * dr + 6.0 * p1 * y + 2.0 * p2 * x;
        (dxx, dxy, dyy)
    }

    /// Inverts [`Distortion::distort`] by Newton's method on the 2 x 2
    /// Jacobian (converges in a few steps for any lens a ToF camera has;
    /// stops at 1e-14 in normalised units).
    pub fn undistort(&self, xd: f64, yd: f64) -> (f64, f64) {
        if self.is_zero() {
            return (xd, yd);
        }
        let (mut x, mut y) = (xd, yd);
        for _ in 0..30 {
            let (fx, fy) = self.distort(x, y);
            let (ex, ey) = (fx - xd, fy - yd);
            if ex.abs() < 1e-14 && ey.abs() < 1e-14 {
                break;
            }
            // Jacobian by central differences (h small relative to 1).
            let h = 1e-7;
            let (ax, ay) = self.distort(x + h, y);
            let (bx, by) = self.distort(x - h, y);
            let (cx, cy) = self.distort(x, y + h);
            let (dx, dy) = self.distort(x, y - h);
            let j11 = (ax - bx) / (2.0 * h);
            let j21 = (ay - by) / (2.0 * h);
            let j12 = (cx - dx) / (2.0 * h);
            let j22 = (cy - dy) / (2.0 * h);
            let det = j11 * j22 - j12 * j21;
            if det.abs() < 1e-12 {
                break;
            }
            x -= (j22 * ex - j12 * ey) / det;
            y -= (-j21 * ex + j11 * ey) / det;
        }
        (x, y)
    }
}

/// The derivatives of a pixel `(u, v) = (fx xd + cx, fy yd + cy)` with
/// respect to the lens terms `fx, fy, cx, cy, k1, k2, k3, p1, p2`, at the
/// ideal normalised point `(x, y)` that the distortion maps to `(xd, yd)`:
/// the rows of the lens fits' Jacobians ([`crate::lens_fit`],
/// [`crate::zhang`]).
pub fn lens_jacobian(fx: f64, fy: f64, x: f64, y: f64, xd: f64, yd: f64) -> ([f64; 9], [f64; 9]) {
    let r2 = x * x + y * y;
    let (r4, r6) = (r2 * r2, r2 * r2 * r2);
    (
        [xd, 0.0, 1.0, 0.0, fx * x * r2, fx * x * r4, fx * x * r6, fx * 2.0 * x * y, fx * (r2 + 2.0 * x * x)],
        [0.0, yd, 0.0, 1.0, fy * y * r2, fy * y * r4, fy * y * r6, fy * (r2 + 2.0 * y * y), fy * 2.0 * x * y],
    )
}

/// Pinhole intrinsics plus distortion: the geometric part of a camera
/// profile, shared by the simulator (projection) and the navigation library
/// (unprojection).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraModel {
    /// Image width in pixels.
    pub width: usize,
    /// Image height in pixels.
    pub height: usize,
    /// Focal length in pixels along x (focal length / pixel pitch).
    pub fx: f64,
    /// Focal length in pixels along y.
    pub fy: f64,
    /// Principal point x in pixels (pixel centres at integers).
    pub cx: f64,
    /// Principal point y in pixels.
    pub cy: f64,
    /// Lens distortion.
    #[serde(default)]
    pub distortion: Distortion,
}

impl CameraModel {
    /// A camera with the principal point at the image centre and no
    /// distortion, from focal length and pixel pitch in metres.
    pub fn centred(width: usize, height: usize, focal_m: f64, pitch_m: f64) -> Self {
        let f = focal_m / pitch_m;
        CameraModel {
            width,
            height,
            fx: f,
            fy: f,
            cx: (width as f64 - 1.0) / 2.0,
            cy: (height as f64 - 1.0) / 2.0,
            distortion: Distortion::default(),
        }
    }

    /// The ranges of the camera model's values: a size of 1 to
    /// [`MAX_IMAGE_SIDE`] pixels a side, focal lengths in pixels, the
    /// principal point within the image or beside it, distortion
    /// coefficients.
    pub const LIMITS: &[Limit] = &[
        Limit::new("width", 1.0, MAX_IMAGE_SIDE as f64, "pixels"),
        Limit::new("height", 1.0, MAX_IMAGE_SIDE as f64, "pixels"),
        Limit::above("fx", 0.0, 1e6, "pixels"),
        Limit::above("fy", 0.0, 1e6, "pixels"),
        Limit::new("distortion.k1", -1000.0, 1000.0, ""),
        Limit::new("distortion.k2", -1000.0, 1000.0, ""),
        Limit::new("distortion.k3", -1000.0, 1000.0, ""),
        Limit::new("distortion.p1", -1000.0, 1000.0, ""),
        Limit::new("distortion.p2", -1000.0, 1000.0, ""),
    ];

    /// Checks that the parameters describe a camera: [`CameraModel::LIMITS`],
    /// a principal point within one image size of the image
    /// (`cx` in `[-width, 2 width]`, `cy` likewise), and a lens model that
    /// maps every pixel to one ray, at most [`MAX_FIELD_ANGLE_DEG`] off the
    /// optical axis, and back.
    pub fn validate(&self) -> Result<()> {
        self.validate_fields().map_err(|e| CoreError::Camera(e.to_string()))
    }

    /// [`CameraModel::validate`] with the offending field named.
    pub fn validate_fields(&self) -> std::result::Result<(), FieldError> {
        let d = &self.distortion;
        let values = [self.width as f64, self.height as f64, self.fx, self.fy, d.k1, d.k2, d.k3, d.p1, d.p2];
        for (l, v) in Self::LIMITS.iter().zip(values) {
            l.check(l.path, v)?;
        }
        let (w, h) = (self.width as f64, self.height as f64);
        check_range("cx", self.cx, -w, 2.0 * w, "pixels")?;
        check_range("cy", self.cy, -h, 2.0 * h, "pixels")?;
        self.check_lens().map_err(|e| FieldError::new("distortion", e))
    }

    /// The lens model is invertible over the image: along every image row
    /// and column (every [`LENS_CHECK_STRIDE_PX`]-th pixel, and the last),
    /// the ray of a pixel is finite, within [`MAX_FIELD_ANGLE_DEG`] of the
    /// axis, projects back onto the pixel, and the rays keep the pixels'
    /// order (a lens that folds the image back on itself, such as a strong
    /// negative k1 at the corners, maps two pixels to one ray).
    fn check_lens(&self) -> std::result::Result<(), String> {
        let d = &self.distortion;
        let max_tan = MAX_FIELD_ANGLE_DEG.to_radians().tan();
        let samples = |n: usize| (0..n).step_by(LENS_CHECK_STRIDE_PX).chain(std::iter::once(n - 1));
        let check = |u: f64, v: f64| -> std::result::Result<(f64, f64), String> {
            let (xd, yd) = ((u - self.cx) / self.fx, (v - self.cy) / self.fy);
            let (x, y) = d.undistort(xd, yd);
            let (bx, by) = d.distort(x, y);
            let back = (bx - xd).hypot(by - yd) * self.fx.min(self.fy);
            if !(x.is_finite() && y.is_finite() && back < 1e-6) {
                return Err(format!(
                    "the lens model {d:?} has no inverse at pixel ({u}, {v}): no ray projects onto it (off by {back:.3e} px)"
                ));
            }
            if x.hypot(y) > max_tan {
                return Err(format!(
                    "the lens model {d:?} puts the ray of pixel ({u}, {v}) {:.1} degrees off the axis; at most {MAX_FIELD_ANGLE_DEG}",
                    x.hypot(y).atan().to_degrees()
                ));
            }
            Ok((x, y))
        };
        if d.is_zero() {
            return check(-0.5, -0.5).and(check(self.width as f64 - 0.5, self.height as f64 - 0.5)).map(|_| ());
        }
        // Along each sampled row x must grow with the column; along each
        // sampled column y must grow with the row.
        for along_rows in [true, false] {
            let (outer, inner) = if along_rows { (self.height, self.width) } else { (self.width, self.height) };
            for a in samples(outer) {
                let mut last = f64::NEG_INFINITY;
                for b in samples(inner) {
                    let (col, row) = if along_rows { (b, a) } else { (a, b) };
                    let (x, y) = check(col as f64, row as f64)?;
                    let c = if along_rows { x } else { y };
                    if c <= last {
                        let (line, at) = if along_rows {
                            (format!("row {row}"), format!("column {col}"))
                        } else {
                            (format!("column {col}"), format!("row {row}"))
                        };
                        return Err(format!("the lens model {d:?} folds the image: {line} turns back at {at}"));
                    }
                    last = c;
                }
            }
        }
        Ok(())
    }

    /// Number of pixels.
    pub fn len(&self) -> usize {
        self.width * self.height
    }

    /// True for a camera with no pixels.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Horizontal and vertical field of view in radians, edge to edge.
    pub fn fov_rad(&self) -> (f64, f64) {
        (2.0 * (self.width as f64 / 2.0 / self.fx).atan(), 2.0 * (self.height as f64 / 2.0 / self.fy).atan())
    }

    /// Unit ray direction (camera frame) through image point `(u, v)`.
    pub fn ray(&self, u: f64, v: f64) -> DVec3 {
        let xd = (u - self.cx) / self.fx;
        let yd = (v - self.cy) / self.fy;
        let (x, y) = self.distortion.undistort(xd, yd);
        DVec3::new(x, y, 1.0).normalize()
    }

    /// Unit ray direction through the centre of pixel `(col, row)`.
    pub fn pixel_ray(&self, col: usize, row: usize) -> DVec3 {
        self.ray(col as f64, row as f64)
    }

    /// Image point `(u, v)` of a camera-frame point in front of the camera,
    /// or `None` behind it.
    pub fn project(&self, p: DVec3) -> Option<(f64, f64)> {
        if p.z <= 0.0 {
            return None;
        }
        let (xd, yd) = self.distortion.distort(p.x / p.z, p.y / p.z);
        Some((self.fx * xd + self.cx, self.fy * yd + self.cy))
    }

    /// The camera-frame point at radial distance `range` along the ray of
    /// image point `(u, v)`.
    pub fn point_from_range(&self, u: f64, v: f64, range: f64) -> DVec3 {
        self.ray(u, v) * range
    }

    /// Depth (z) of the point at radial distance `range` along `(u, v)`.
    pub fn depth_from_range(&self, u: f64, v: f64, range: f64) -> f64 {
        self.ray(u, v).z * range
    }

    /// Unit rays of every pixel centre, row-major. Computing them once per
    /// camera keeps undistortion out of per-frame loops.
    pub fn pixel_rays(&self) -> Vec<DVec3> {
        let mut rays = Vec::with_capacity(self.len());
        for row in 0..self.height {
            for col in 0..self.width {
                rays.push(self.pixel_ray(col, row));
            }
        }
        rays
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn ideal_profile_fov_matches_sr3000_optics() {
        // 176 x 144 pixels of 40 um behind an 8 mm lens: fx = 200 px,
        // FOV = 2 atan(88 / 200) = 47.50 deg, 2 atan(72 / 200) = 39.60 deg.
        let cam = CameraModel::centred(176, 144, 8e-3, 40e-6);
        let (h, v) = cam.fov_rad();
        assert!((cam.fx - 200.0).abs() < 1e-9);
        assert!((h.to_degrees() - 47.499).abs() < 1e-3, "{}", h.to_degrees());
        assert!((v.to_degrees() - 39.597).abs() < 1e-3, "{}", v.to_degrees());
        let c = cam.pixel_ray(0, 0);
        assert!(c.x < 0.0 && c.y < 0.0);
    }

    #[test]
    fn project_inverts_ray_with_distortion() {
        for seed in 0..50u64 {
            let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
            let mut cam = CameraModel::centred(176, 144, 8e-3, 40e-6);
            cam.distortion = Distortion {
                k1: rng.random_range(-0.3..0.3),
                k2: rng.random_range(-0.1..0.1),
                k3: rng.random_range(-0.02..0.02),
                p1: rng.random_range(-0.005..0.005),
                p2: rng.random_range(-0.005..0.005),
            };
            let u = rng.random_range(0.0..175.0);
            let v = rng.random_range(0.0..143.0);
            let range = rng.random_range(0.1..7.0);
            let p = cam.point_from_range(u, v, range);
            assert!((p.length() - range).abs() < 1e-12);
            let (u2, v2) = cam.project(p).unwrap();
            // Newton converges to 1e-14 normalised = 2e-12 px.
            assert!((u - u2).abs() < 1e-8 && (v - v2).abs() < 1e-8, "seed {seed}: {u},{v} vs {u2},{v2}");
        }
    }

    #[test]
    fn barrel_distortion_pulls_corners_inwards() {
        let mut cam = CameraModel::centred(176, 144, 8e-3, 40e-6);
        let undist = cam.pixel_ray(0, 0);
        cam.distortion.k1 = -0.2;
        let dist = cam.pixel_ray(0, 0);
        // With k1 < 0 the image corner sees further out than the pinhole.
        assert!(dist.z < undist.z);
    }

    #[test]
    fn validate_rejects_lenses_that_fold_or_look_backwards() {
        let mut cam = CameraModel::centred(176, 144, 8e-3, 40e-6);
        cam.validate().unwrap();
        // A mild barrel lens is fine.
        cam.distortion.k1 = -0.2;
        cam.validate().unwrap();
        // k1 = -0.5: r (1 - 0.5 r^2) peaks at r = 0.816 (d/dr = 1 - 1.5 r^2 = 0);
        // the corner's distorted radius hypot(88, 72) / 200 = 0.569 is beyond the peak value
        // 0.544, so the corner pixel has no ray at all.
        cam.distortion.k1 = -0.5;
        let e = cam.validate().unwrap_err().to_string();
        assert!(e.contains("no inverse") || e.contains("folds"), "{e}");
        // A wide field: fx = 20 px puts the corner 79 degrees off axis.
        let mut wide = CameraModel::centred(176, 144, 8e-4, 40e-6);
        wide.fx = 20.0;
        wide.fy = 20.0;
        let e = wide.validate().unwrap_err().to_string();
        assert!(e.contains("degrees off the axis"), "{e}");
        let huge = CameraModel::centred(100_000, 10, 8e-3, 40e-6);
        assert!(huge.validate().unwrap_err().to_string().contains("width: 100000 is out of range; valid: [1, 16384] pixels"));
        let mut off = CameraModel::centred(64, 28, 8e-3, 40e-6);
        off.cy = 69.0;
        assert_eq!(off.validate().unwrap_err().to_string(), "invalid camera model: cy: 69 is out of range; valid: [-28, 56] pixels");
    }

    #[test]
    fn validate_rejects_bad_focal_length() {
        let mut cam = CameraModel::centred(176, 144, 8e-3, 40e-6);
        cam.fx = -1.0;
        let e = cam.validate().unwrap_err().to_string();
        assert!(e.contains("fx: -1 is out of range; valid: (0, 1e6] pixels"), "{e}");
    }
}
