//! The scalar type the controller computes in.
//!
//! The controller ships in `f32`; every routine is generic over [`Real`] so the same code
//! also runs in `f64` (a reference for gradient checks and for measuring what `f32`
//! rounding costs) and in instrumented number types that count operations.

use core::fmt::Debug;
use core::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// A real number type: the arithmetic the controller needs and nothing more.
///
/// Implemented for `f32` (what ships) and `f64` (the reference). The transcendental
/// functions are not here but in [`crate::math::Math`], so the choice of math library
/// is independent of the number type.
pub trait Real:
    Copy
    + 'static
    + Debug
    + Default
    + PartialOrd
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
{
    /// Zero.
    const ZERO: Self;
    /// One.
    const ONE: Self;
    /// A constant of the model, rounded to this type (`0.1` becomes `0.1f32` exactly
    /// as the literal would).
    fn lit(x: f64) -> Self;
    /// Converts to `f64` without loss (for reports and tests; not used in the step).
    fn to_f64(self) -> f64;
    /// Absolute value.
    fn abs(self) -> Self;
    /// Square root (correctly rounded for `f32` and `f64`).
    fn sqrt(self) -> Self;
    /// Whether the value is neither NaN nor infinite.
    fn is_finite(self) -> bool;
    /// The remainder of `self` divided by `y`, rounded to the nearest integer multiple
    /// (IEEE `remainder`): the result lies in `[-|y|/2, |y|/2]`.
    fn remainder(self, y: Self) -> Self;

    /// The smaller of two values; `other` when `self` is NaN.
    #[inline(always)]
    fn min(self, other: Self) -> Self {
        if self < other {
            self
        } else {
            other
        }
    }

    /// The larger of two values; `other` when `self` is NaN.
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        if self > other {
            self
        } else {
            other
        }
    }
}

impl Real for f32 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    #[inline(always)]
    fn lit(x: f64) -> Self {
        x as f32
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        libm::fabsf(self)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        libm::sqrtf(self)
    }
    #[inline(always)]
    fn is_finite(self) -> bool {
        f32::is_finite(self)
    }
    #[inline]
    fn remainder(self, y: Self) -> Self {
        libm::remainderf(self, y)
    }
}

impl Real for f64 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    #[inline(always)]
    fn lit(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline(always)]
    fn abs(self) -> Self {
        libm::fabs(self)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        libm::sqrt(self)
    }
    #[inline(always)]
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
    #[inline]
    fn remainder(self, y: Self) -> Self {
        libm::remainder(self, y)
    }
}

#[cfg(test)]
mod tests {
    use super::Real;

    #[test]
    fn lit_rounds_like_a_literal() {
        assert_eq!(<f32 as Real>::lit(0.1), 0.1f32);
        assert_eq!(<f32 as Real>::lit(0.2), 0.2f32);
        assert_eq!(<f64 as Real>::lit(0.1), 0.1f64);
    }

    #[test]
    fn min_max_pick_the_other_on_nan() {
        assert_eq!(Real::min(f32::NAN, 1.0), 1.0);
        assert_eq!(Real::max(f32::NAN, 1.0), 1.0);
        assert_eq!(Real::min(2.0f32, 1.0), 1.0);
        assert_eq!(Real::max(2.0f64, 1.0), 2.0);
    }

    #[test]
    fn remainder_wraps_into_half_period() {
        let two_pi = core::f32::consts::TAU;
        let r = Real::remainder(7.0f32, two_pi);
        assert!((r - (7.0 - two_pi)).abs() < 1e-6);
        assert!(Real::remainder(1.0e30f32, two_pi).abs() <= two_pi / 2.0);
    }
}
