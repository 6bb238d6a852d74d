//! The lobes' kernel shapes: [`Shape`] and the kernel [`Kernel`] at integer pixel offsets.

use std::f64::consts::PI;

/// Shape of a lobe.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// `exp(-r^2 / (2 s^2))`, normalised to unit sum over the pixel lattice.
    Gaussian,
    /// `(1 + r^2 / s^2)^(-3/2) / (2 pi s^2)`, unit integral over the plane.
    Tail,
}

/// A lobe's kernel `K(dx, dy)` at integer pixel offsets.
#[derive(Debug, Clone, PartialEq)]
pub struct Kernel {
    pub shape: Shape,
    pub width_px: f64,
    /// Gaussian: 1 / (sum over |n| <= radius of exp(-n^2 / (2 s^2))), per axis.
    norm1: f64,
}

/// The Gaussian lobe is truncated to the square `|dx|, |dy| <=
/// ceil(GAUSSIAN_RADIUS_SIGMAS s)`; the mass it leaves out, 6e-7 of the
/// lobe, is given back by normalising over the square.
pub const GAUSSIAN_RADIUS_SIGMAS: f64 = 5.0;

impl Kernel {
    pub fn new(shape: Shape, width_px: f64) -> Kernel {
        let mut k = Kernel { shape, width_px, norm1: 1.0 };
        k.norm1 = match shape {
            Shape::Gaussian => {
                let n = k.radius() as i64;
                1.0 / (-n..=n).map(|i| (-(i * i) as f64 / (2.0 * width_px * width_px)).exp()).sum::<f64>()
            }
            Shape::Tail => 1.0 / (2.0 * PI * width_px * width_px),
        };
        k
    }

    /// Gaussian: the truncation radius (pixels); tail: unbounded.
    pub fn radius(&self) -> usize {
        match self.shape {
            Shape::Gaussian => (GAUSSIAN_RADIUS_SIGMAS * self.width_px).ceil() as usize,
            Shape::Tail => usize::MAX,
        }
    }

    /// Gaussian: the normalised one-axis factor at offset `n` (the 2-D
    /// kernel is its product over the axes).
    #[inline]
    pub fn axis(&self, n: i64) -> f64 {
        if n.unsigned_abs() as usize > self.radius() {
            return 0.0;
        }
        (-(n * n) as f64 / (2.0 * self.width_px * self.width_px)).exp() * self.norm1
    }

    /// The Laplacian of the continuous kernel at `(dx, dy)`. Tail:
    /// `K0 (9 u - 6) (1 + u)^(-7/2) / s^2` with `u = r^2 / s^2`.
    pub fn laplacian(&self, dx: i64, dy: i64) -> f64 {
        let s2 = self.width_px * self.width_px;
        let r2 = (dx * dx + dy * dy) as f64;
        match self.shape {
            Shape::Gaussian => self.value(dx, dy) * (r2 / s2 - 2.0) / s2,
            Shape::Tail => {
                let u = r2 / s2;
                self.norm1 * (9.0 * u - 6.0) * (1.0 + u).powf(-3.5) / s2
            }
        }
    }

    /// Fraction of a pixel's scattered light that lands at offset `(dx, dy)`.
    #[inline]
    pub fn value(&self, dx: i64, dy: i64) -> f64 {
        match self.shape {
            Shape::Gaussian => self.axis(dx) * self.axis(dy),
            Shape::Tail => {
                let q = 1.0 + (dx * dx + dy * dy) as f64 / (self.width_px * self.width_px);
                self.norm1 / (q * q.sqrt())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernels_have_unit_mass() {
        // Independent: the tail's mass beyond radius R is
        // 1 / sqrt(1 + R^2 / s^2) (closed-form integral), so the lattice sum
        // within a square of half-size R plus that remainder (a slight
        // over-count at the square's corners: the square holds more than
        // the disc) must be 1 within the corner excess, below 0.6 s / R.
        for s in [2.0, 5.0, 20.0] {
            let k = Kernel::new(Shape::Tail, s);
            let r = 2000i64;
            let mut sum = 0.0;
            for dy in -r..=r {
                for dx in -r..=r {
                    sum += k.value(dx, dy);
                }
            }
            let rem = 1.0 / (1.0 + (r * r) as f64 / (s * s)).sqrt();
            let err = sum + rem - 1.0;
            assert!(err.abs() < 0.6 * s / r as f64, "s {s}: {sum} + {rem}");
            assert!(sum < 1.0 && sum > 1.0 - 1.1 * rem, "s {s}: {sum}");
        }
        for s in [0.3, 1.0, 3.0] {
            let k = Kernel::new(Shape::Gaussian, s);
            let sum: f64 = (-60..=60).flat_map(|y| (-60..=60).map(move |x| (x, y))).map(|(x, y)| k.value(x, y)).sum();
            assert!((sum - 1.0).abs() < 1e-12, "{s}: {sum}");
        }
    }
}
