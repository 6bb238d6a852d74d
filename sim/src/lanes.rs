//! Four f64 lanes for tracing and shading four primary rays at once.
//!
//! [`F4`] is a plain `[f64; 4]` whose operations are lane-by-lane loops
//! that the compiler turns into SIMD instructions: two SSE2 instructions
//! per operation on baseline x86-64, one AVX instruction inside functions
//! compiled for AVX (see `simd_fn!`). Every operation is the IEEE
//! operation of the scalar code, in the same order, and the compiler never
//! fuses a multiply and an add, so a lane computes the same bits as the
//! scalar code it mirrors, on every CPU.

use std::ops::{Add, Div, Mul, Neg, Sub};

#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, align(32))]
pub struct F4(pub [f64; 4]);

/// `[f(0), f(1), f(2), f(3)]`, always inlined (`array::map` and
/// `array::from_fn` need not be, which costs a call per use in SIMD code).
#[inline(always)]
pub fn lanes<T>(f: impl Fn(usize) -> T) -> [T; 4] {
    [f(0), f(1), f(2), f(3)]
}

/// A lane mask: all ones (true) or all zeros (false) per lane, the form of
/// SIMD compare results.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(C, align(32))]
pub struct M4(pub [u64; 4]);

impl F4 {
    #[inline(always)]
    pub fn splat(v: f64) -> F4 {
        F4([v; 4])
    }

    #[inline(always)]
    pub fn map(self, f: impl Fn(f64) -> f64) -> F4 {
        F4([f(self.0[0]), f(self.0[1]), f(self.0[2]), f(self.0[3])])
    }

    #[inline(always)]
    fn zip(self, o: F4, f: impl Fn(f64, f64) -> f64) -> F4 {
        F4([f(self.0[0], o.0[0]), f(self.0[1], o.0[1]), f(self.0[2], o.0[2]), f(self.0[3], o.0[3])])
    }

    #[inline(always)]
    fn cmp(self, o: F4, f: impl Fn(f64, f64) -> bool) -> M4 {
        let m = |a, b| if f(a, b) { u64::MAX } else { 0 };
        M4([m(self.0[0], o.0[0]), m(self.0[1], o.0[1]), m(self.0[2], o.0[2]), m(self.0[3], o.0[3])])
    }

    #[inline(always)]
    pub fn sqrt(self) -> F4 {
        self.map(f64::sqrt)
    }

    #[inline(always)]
    pub fn abs(self) -> F4 {
        self.map(f64::abs)
    }

    /// `f64::max` lane by lane (the other operand where one is NaN).
    #[inline(always)]
    pub fn max(self, o: F4) -> F4 {
        self.zip(o, f64::max)
    }

    /// `f64::signum` of each lane (for lanes that are not NaN).
    #[inline(always)]
    pub fn signum(self) -> F4 {
        self.map(|x| 1.0f64.copysign(x))
    }

    #[inline(always)]
    pub fn lt(self, o: F4) -> M4 {
        self.cmp(o, |a, b| a < b)
    }

    #[inline(always)]
    pub fn le(self, o: F4) -> M4 {
        self.cmp(o, |a, b| a <= b)
    }

    #[inline(always)]
    pub fn gt(self, o: F4) -> M4 {
        self.cmp(o, |a, b| a > b)
    }

    #[inline(always)]
    pub fn ge(self, o: F4) -> M4 {
        self.cmp(o, |a, b| a >= b)
    }

    #[inline(always)]
    pub fn eq(self, o: F4) -> M4 {
        self.cmp(o, |a, b| a == b)
    }

    /// `a` where `m`, else `b` (by bits: a blend).
    #[inline(always)]
    pub fn select(m: M4, a: F4, b: F4) -> F4 {
        let s = |k: usize| f64::from_bits((a.0[k].to_bits() & m.0[k]) | (b.0[k].to_bits() & !m.0[k]));
        F4([s(0), s(1), s(2), s(3)])
    }

    /// The largest lane (NaN lanes ignored).
    #[inline(always)]
    pub fn max_lane(self) -> f64 {
        self.0[0].max(self.0[1]).max(self.0[2].max(self.0[3]))
    }
}

impl M4 {
    /// No lane set.
    pub const NONE: M4 = M4([0; 4]);

    #[inline(always)]
    pub fn any(self) -> bool {
        (self.0[0] | self.0[1] | self.0[2] | self.0[3]) != 0
    }

    #[inline(always)]
    pub fn all(self) -> bool {
        (self.0[0] & self.0[1] & self.0[2] & self.0[3]) == u64::MAX
    }

    #[inline(always)]
    pub fn lane(self, k: usize) -> bool {
        self.0[k] != 0
    }
}

impl std::ops::BitAnd for M4 {
    type Output = M4;
    #[inline(always)]
    fn bitand(self, o: M4) -> M4 {
        M4([self.0[0] & o.0[0], self.0[1] & o.0[1], self.0[2] & o.0[2], self.0[3] & o.0[3]])
    }
}

impl std::ops::BitOr for M4 {
    type Output = M4;
    #[inline(always)]
    fn bitor(self, o: M4) -> M4 {
        M4([self.0[0] | o.0[0], self.0[1] | o.0[1], self.0[2] | o.0[2], self.0[3] | o.0[3]])
    }
}

macro_rules! binop {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for F4 {
            type Output = F4;
            #[inline(always)]
            fn $f(self, o: F4) -> F4 {
                self.zip(o, |a, b| a $op b)
            }
        }
        impl $tr<f64> for F4 {
            type Output = F4;
            #[inline(always)]
            fn $f(self, o: f64) -> F4 {
                self.map(|a| a $op o)
            }
        }
        impl $tr<F4> for f64 {
            type Output = F4;
            #[inline(always)]
            fn $f(self, o: F4) -> F4 {
                o.map(|b| self $op b)
            }
        }
    };
}
binop!(Add, add, +);
binop!(Sub, sub, -);
binop!(Mul, mul, *);
binop!(Div, div, /);

impl Neg for F4 {
    type Output = F4;
    #[inline(always)]
    fn neg(self) -> F4 {
        self.map(|a| -a)
    }
}

/// Three [`F4`]: four vectors, one per lane.
#[derive(Debug, Clone, Copy)]
pub struct V4 {
    pub x: F4,
    pub y: F4,
    pub z: F4,
}

impl V4 {
    #[inline(always)]
    pub fn from_lanes(v: [glam::DVec3; 4]) -> V4 {
        V4 { x: F4([v[0].x, v[1].x, v[2].x, v[3].x]), y: F4([v[0].y, v[1].y, v[2].y, v[3].y]), z: F4([v[0].z, v[1].z, v[2].z, v[3].z]) }
    }

    #[inline(always)]
    pub fn splat(v: glam::DVec3) -> V4 {
        V4 { x: F4::splat(v.x), y: F4::splat(v.y), z: F4::splat(v.z) }
    }

    #[inline(always)]
    pub fn select(m: M4, a: V4, b: V4) -> V4 {
        V4 { x: F4::select(m, a.x, b.x), y: F4::select(m, a.y, b.y), z: F4::select(m, a.z, b.z) }
    }

    #[inline(always)]
    pub fn set_lane(&mut self, k: usize, v: glam::DVec3) {
        (self.x.0[k], self.y.0[k], self.z.0[k]) = (v.x, v.y, v.z);
    }

    /// `o + self * t` as glam computes it.
    #[inline(always)]
    pub fn point_at(&self, o: glam::DVec3, t: F4) -> V4 {
        V4 { x: o.x + self.x * t, y: o.y + self.y * t, z: o.z + self.z * t }
    }

    /// `self . v` lane by lane, as glam's `DVec3::dot`.
    #[inline(always)]
    pub fn dot4(&self, v: &V4) -> F4 {
        self.x * v.x + self.y * v.y + self.z * v.z
    }

    /// Each lane's vector turned to face against the ray `d` of its lane:
    /// `-n` where `n . d > 0`.
    #[inline(always)]
    pub fn facing(&self, d: &V4) -> V4 {
        let flip = self.dot4(d).gt(F4::splat(0.0));
        V4::select(flip, V4 { x: -self.x, y: -self.y, z: -self.z }, *self)
    }

    #[inline(always)]
    pub fn lane(&self, k: usize) -> glam::DVec3 {
        glam::DVec3::new(self.x.0[k], self.y.0[k], self.z.0[k])
    }

    /// `self . v` as glam's `DVec3::dot` computes it: `(x vx + y vy) + z vz`.
    #[inline(always)]
    pub fn dot(&self, v: glam::DVec3) -> F4 {
        self.x * v.x + self.y * v.y + self.z * v.z
    }

    /// `m * self` as glam's `DMat3 * DVec3`: `(c0 x + c1 y) + c2 z`.
    #[inline(always)]
    pub fn rotated(&self, m: &glam::DMat3) -> V4 {
        V4 {
            x: self.x * m.x_axis.x + self.y * m.y_axis.x + self.z * m.z_axis.x,
            y: self.x * m.x_axis.y + self.y * m.y_axis.y + self.z * m.z_axis.y,
            z: self.x * m.x_axis.z + self.y * m.y_axis.z + self.z * m.z_axis.z,
        }
    }
}

/// Defines `fn $name` whose body (calling `#[inline(always)]` code) is
/// compiled twice: for the CPU's AVX units, used where the CPU has them
/// (checked at run time, a cached flag), and for baseline x86-64 (or the
/// build's target elsewhere). Both give the same bits: AVX changes the
/// width of the instructions, not the arithmetic.
#[macro_export]
macro_rules! simd_fn {
    ($(#[$m:meta])* $vis:vis fn $name:ident($($arg:ident : $ty:ty),* $(,)?) $(-> $ret:ty)? $body:block) => {
        $(#[$m])*
        $vis fn $name($($arg: $ty),*) $(-> $ret)? {
            #[inline(always)]
            fn inner($($arg: $ty),*) $(-> $ret)? $body
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx")]
                unsafe fn avx($($arg: $ty),*) $(-> $ret)? {
                    inner($($arg),*)
                }
                if std::arch::is_x86_feature_detected!("avx") {
                    // SAFETY: the CPU has AVX (checked just above).
                    return unsafe { avx($($arg),*) };
                }
            }
            inner($($arg),*)
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lanes_compute_what_scalar_code_computes() {
        let a = F4([1.5, -2.0, 0.0, -0.0]);
        let b = F4([3.0, 0.25, -1.0, 2.0]);
        assert_eq!((a + b).0, [4.5, -1.75, -1.0, 2.0]);
        assert_eq!((a * b - 1.0).0, [3.5, -1.5, -1.0, -1.0]);
        assert_eq!((b / a).0[0], 2.0);
        assert_eq!(a.signum().0, [1.0, -1.0, 1.0, -1.0]);
        assert_eq!(a.lt(b).0.map(|m| m != 0), [true, true, false, true]);
        assert_eq!(F4::select(a.gt(b), a, b).0, [3.0, 0.25, 0.0, 2.0]);
        assert_eq!(a.max_lane(), 1.5);
        let v = V4::from_lanes([glam::DVec3::new(1.0, 2.0, 3.0); 4]);
        let m = glam::DMat3::from_rotation_z(0.3);
        assert_eq!(v.rotated(&m).lane(2), m * glam::DVec3::new(1.0, 2.0, 3.0));
        assert_eq!(v.dot(glam::DVec3::new(0.5, 0.25, 1.0)).0[1], glam::DVec3::new(1.0, 2.0, 3.0).dot(glam::DVec3::new(0.5, 0.25, 1.0)));
    }
}
