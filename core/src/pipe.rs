//! The pipe frame of the pipe-navigation paper (section 3.1, Figure 1).
//!
//! A pipe (cylinder) is parameterised by the points `(x0, y0)` where its axis
//! crosses the camera's focal plane `z = 0` and `(x1, y1)` where it crosses
//! the plane `z = 1 m`, plus its radius `r`: five parameters of the same
//! scale. The pipe frame `(h, r, theta)` has its origin where the axis
//! crosses the focal plane; `h` runs along the axis, `r` is the distance from
//! it, and `theta` is 0 on the left, pi/2 up and pi on the right (camera frame
//! x right, y down), in `[0, 2 pi)`.

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// The seed's five cylinder parameters, in the camera frame (metres).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PipeAxis {
    pub x0: f64,
    pub y0: f64,
    pub x1: f64,
    pub y1: f64,
    pub r: f64,
}

/// A point in the pipe frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PipeCoords {
    pub h: f64,
    pub r: f64,
    pub theta: f64,
}

impl PipeAxis {
    /// The axis through camera-frame point `p` with direction `d` (`d.z`
    /// must not be 0: the axis has to cross the focal plane).
    pub fn from_line(p: DVec3, d: DVec3, r: f64) -> Option<PipeAxis> {
        if d.z.abs() < 1e-12 {
            return None;
        }
        let t0 = -p.z / d.z;
        let t1 = (1.0 - p.z) / d.z;
        let a = p + d * t0;
        let b = p + d * t1;
        Some(PipeAxis { x0: a.x, y0: a.y, x1: b.x, y1: b.y, r })
    }

    /// The origin of the pipe frame (axis at z = 0).
    pub fn origin(&self) -> DVec3 {
        DVec3::new(self.x0, self.y0, 0.0)
    }

    /// Unit axis direction, pointing away from the camera (z > 0).
    pub fn direction(&self) -> DVec3 {
        DVec3::new(self.x1 - self.x0, self.y1 - self.y0, 1.0).normalize()
    }

    /// Angle between the axis and the camera's optical axis.
    pub fn tilt_rad(&self) -> f64 {
        self.direction().z.clamp(-1.0, 1.0).acos()
    }

    /// Pipe-frame coordinates of a camera-frame point.
    pub fn coords(&self, p: DVec3) -> PipeCoords {
        let u = self.direction();
        let q = p - self.origin();
        let h = q.dot(u);
        let radial = q - u * h;
        PipeCoords { h, r: radial.length(), theta: theta_of(radial, u) }
    }
}

/// The side angle of a radial vector `radial` around axis `u`: the camera's
/// left (-x) and up (-y), made perpendicular to `u`, span the cross-section.
pub fn theta_of(radial: DVec3, u: DVec3) -> f64 {
    // -x minus its component along u: -x - u (u . -x) = -x + u u.x.
    let left = (DVec3::NEG_X + u * u.x).normalize_or_zero();
    let up = u.cross(left).normalize_or_zero();
    // For u = +z: left = -x, up = z x (-x) = -y: "up" is -y as it must be.
    let t = radial.dot(up).atan2(radial.dot(left));
    t.rem_euclid(std::f64::consts::TAU)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn theta_convention_left_up_right() {
        let a = PipeAxis { x0: 0.0, y0: 0.0, x1: 0.0, y1: 0.0, r: 0.2 };
        let c = |x: f64, y: f64| a.coords(DVec3::new(x, y, 1.0));
        assert!((c(-0.2, 0.0).theta - 0.0).abs() < 1e-12);
        assert!((c(0.0, -0.2).theta - PI / 2.0).abs() < 1e-12);
        assert!((c(0.2, 0.0).theta - PI).abs() < 1e-12);
        assert!((c(0.0, 0.2).theta - 1.5 * PI).abs() < 1e-12);
        assert!((c(0.2, 0.0).h - 1.0).abs() < 1e-12);
    }

    #[test]
    fn theta_on_a_tilted_axis_is_measured_in_the_cross_section() {
        // An axis leaning 20 degrees to the right: a radial vector that is
        // the camera's -x made perpendicular to the axis is theta 0, and
        // one along u x left is pi/2, exactly (1e-12: rounding).
        let u = DVec3::new(20f64.to_radians().sin(), 0.0, 20f64.to_radians().cos());
        let left = DVec3::new(-u.z, 0.0, u.x);
        assert!(left.dot(u).abs() < 1e-15);
        assert!(theta_of(left, u).abs() < 1e-12 || (theta_of(left, u) - 2.0 * PI).abs() < 1e-12, "{}", theta_of(left, u));
        assert!((theta_of(u.cross(left), u) - PI / 2.0).abs() < 1e-12);
        assert!((theta_of(-left, u) - PI).abs() < 1e-12);
    }

    #[test]
    fn from_line_recovers_offset_axis() {
        let p = DVec3::new(0.05, -0.02, 0.3);
        let d = DVec3::new(0.1, 0.05, 1.0).normalize();
        let a = PipeAxis::from_line(p, d, 0.2).unwrap();
        // The point p lies on the axis: r = 0.
        assert!(a.coords(p).r < 1e-12);
        assert!((a.x1 - a.x0 - 0.1).abs() < 1e-12);
        assert!((a.y1 - a.y0 - 0.05).abs() < 1e-12);
    }
}
