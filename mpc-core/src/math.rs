//! The math library behind `sin`, `cos` and `exp`.
//!
//! The planner spends nearly all its transcendental work on one `sincos` per predicted
//! step and iteration and a few `exp` in the collision bump and the road-edge step. Which
//! implementation computes them is a type parameter of the planner, so one program (the
//! tuner, a test) can compare them side by side, and a firmware build picks one:
//!
//! | type | `sin`/`cos` | `exp` | number |
//! |------|-------------|-------|--------|
//! | [`Libm`] | `libm::sincosf` | `libm::expf` | `f32` |
//! | [`Fast`] | micromath | micromath | `f32` |
//! | [`Mixed`] | micromath | `libm::expf` | `f32` |
//! | [`Libm64`] | `libm::sincos` | `libm::exp` | `f64` |
//!
//! `libm` is pure software, so [`Libm`] gives the same bits on the host and on a
//! Cortex-M4F. Its `sinf`/`cosf` evaluate their polynomial in `f64`, which the M4F's
//! single-precision FPU must emulate; micromath's `sin`/`cos` are a few `f32` multiplies
//! (absolute error up to 2e-3), while libm's `expf` is pure `f32`, accurate and cheap —
//! hence [`Mixed`]. The crate features `fast-math` and `mixed-math` choose
//! [`DefaultMath`]; [`Fast`] and [`Mixed`] exist whenever the `micromath` dependency is
//! enabled.
//!
//! # Features are unified: pin the math you ship
//!
//! Cargo turns a feature on for every user of a crate in one build as soon as any of
//! them asks for it. So the features only choose a *default*, by a fixed precedence
//! that keeps them additive (any combination builds):
//!
//! | features on (anywhere in the build) | [`DefaultMath`] | [`DEFAULT_MATH`] |
//! |---|---|---|
//! | `fast-math` (with or without the others) | [`Fast`] | `"fast"` |
//! | `mixed-math`, not `fast-math` | [`Mixed`] | `"mixed"` |
//! | neither | [`Libm`] | `"libm"` |
//!
//! A firmware whose bits were checked with one math should not leave that choice to
//! the dependency graph. Two ways to make it a compile-time fact:
//!
//! - name the type instead of the alias — a planner declared with [`Mixed`] (or
//!   [`Libm`]) computes with it whatever features another crate turns on;
//! - or keep [`DefaultMath`] and assert what it is, so a change in the graph stops the
//!   build instead of changing the controls:
//!
//! ```
//! const _: () = assert!(
//!     mpc_core::math::is_default_math(mpc_core::math::DEFAULT_MATH),
//!     "mpc-core's default math changed: some crate turned on another math feature",
//! );
//! // In a firmware built with `mixed-math`: `is_default_math("mixed")`.
//! ```

use crate::real::Real;

/// Transcendental functions for one number type.
pub trait Math: Copy + core::fmt::Debug + Default + 'static {
    /// The number type these functions compute in.
    type R: Real;
    /// `(sin x, cos x)`.
    fn sincos(x: Self::R) -> (Self::R, Self::R);
    /// `e^x`.
    fn exp(x: Self::R) -> Self::R;
}

/// `libm` in `f32`: the default, bit-identical on every target.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Libm;

impl Math for Libm {
    type R = f32;
    #[inline(always)]
    fn sincos(x: f32) -> (f32, f32) {
        libm::sincosf(x)
    }
    #[inline(always)]
    fn exp(x: f32) -> f32 {
        libm::expf(x)
    }
}

/// `libm` in `f64`: the reference the `f32` controller is measured against.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Libm64;

impl Math for Libm64 {
    type R = f64;
    #[inline(always)]
    fn sincos(x: f64) -> (f64, f64) {
        libm::sincos(x)
    }
    #[inline(always)]
    fn exp(x: f64) -> f64 {
        libm::exp(x)
    }
}

/// micromath for everything (feature `fast-math` makes it the default).
#[cfg(feature = "micromath")]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Fast;

#[cfg(feature = "micromath")]
impl Math for Fast {
    type R = f32;
    #[inline(always)]
    fn sincos(x: f32) -> (f32, f32) {
        // Called through the trait: with std present, `x.sin()` would be std's.
        (micromath::F32Ext::sin(x), micromath::F32Ext::cos(x))
    }
    /// micromath's `exp` has no overflow branch: where the result's exponent reaches
    /// 128 it builds a NaN (and trips a debug assertion), so arguments are capped at 88
    /// (`e^88 = 1.65e38`, still finite). NaN stays NaN (micromath would return a
    /// number).
    #[inline(always)]
    fn exp(x: f32) -> f32 {
        if x.is_nan() {
            return x;
        }
        let x = if x > 88.0 { 88.0 } else { x };
        micromath::F32Ext::exp(x)
    }
}

/// micromath's `sin`/`cos` with libm's `expf` (feature `mixed-math` makes it the default).
#[cfg(feature = "micromath")]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Mixed;

#[cfg(feature = "micromath")]
impl Math for Mixed {
    type R = f32;
    #[inline(always)]
    fn sincos(x: f32) -> (f32, f32) {
        Fast::sincos(x)
    }
    #[inline(always)]
    fn exp(x: f32) -> f32 {
        libm::expf(x)
    }
}

/// The math the planner uses unless told otherwise: [`Libm`]; [`Fast`] with the feature
/// `fast-math`; [`Mixed`] with `mixed-math` (and without `fast-math`, which wins when both
/// are on, so that features stay additive).
#[cfg(feature = "fast-math")]
pub type DefaultMath = Fast;
/// The math the planner uses unless told otherwise (see the module docs).
#[cfg(all(feature = "mixed-math", not(feature = "fast-math")))]
pub type DefaultMath = Mixed;
/// The math the planner uses unless told otherwise (see the module docs).
#[cfg(not(any(feature = "fast-math", feature = "mixed-math")))]
pub type DefaultMath = Libm;

/// The [`MathName::NAME`] of [`DefaultMath`] in this build: `"libm"`, `"fast"` or
/// `"mixed"` (see the module docs for how the features choose it).
pub const DEFAULT_MATH: &str = <DefaultMath as MathName>::NAME;

/// Whether [`DefaultMath`] is the math named `name` (a [`MathName::NAME`]), usable in a
/// `const` assertion so that a firmware's build fails if feature unification changed its
/// math (see the module docs).
pub const fn is_default_math(name: &str) -> bool {
    let (mut a, mut b) = (DEFAULT_MATH.as_bytes(), name.as_bytes());
    loop {
        match (a.split_first(), b.split_first()) {
            (None, None) => return true,
            (Some((x, ra)), Some((y, rb))) if *x == *y => (a, b) = (ra, rb),
            _ => return false,
        }
    }
}

/// The name of a math choice, for reports and file provenance.
pub trait MathName {
    /// Short lower-case name: `libm`, `fast`, `mixed` or `libm64`.
    const NAME: &'static str;
}

impl MathName for Libm {
    const NAME: &'static str = "libm";
}
impl MathName for Libm64 {
    const NAME: &'static str = "libm64";
}
#[cfg(feature = "micromath")]
impl MathName for Fast {
    const NAME: &'static str = "fast";
}
#[cfg(feature = "micromath")]
impl MathName for Mixed {
    const NAME: &'static str = "mixed";
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn libm_matches_reference_values() {
        let (s, c) = Libm::sincos(core::f32::consts::FRAC_PI_2);
        assert_eq!(s, 1.0);
        assert!(c.abs() < 1e-7);
        assert_eq!(Libm::exp(0.0), 1.0);
        let (s, c) = Libm64::sincos(1.0);
        assert!((s - 0.841_470_984_807_896_5).abs() < 1e-15);
        assert!((c - 0.540_302_305_868_139_8).abs() < 1e-15);
    }

    #[test]
    fn the_default_math_follows_the_feature_precedence() {
        let expected = if cfg!(feature = "fast-math") {
            "fast"
        } else if cfg!(feature = "mixed-math") {
            "mixed"
        } else {
            "libm"
        };
        assert_eq!(DEFAULT_MATH, expected);
        assert!(is_default_math(expected));
        for other in ["libm", "fast", "mixed", "libm64", "", "mixe", "mixedd"] {
            assert_eq!(is_default_math(other), other == expected, "{other}");
        }
    }

    #[cfg(feature = "micromath")]
    #[test]
    fn micromath_is_within_its_stated_error() {
        let mut x = -10.0f32;
        while x < 10.0 {
            let (s, c) = Fast::sincos(x);
            let (rs, rc) = Libm::sincos(x);
            assert!((s - rs).abs() < 2e-3, "sin({x})");
            assert!((c - rc).abs() < 2e-3, "cos({x})");
            let (ms, mc) = Mixed::sincos(x);
            assert_eq!((ms, mc), (s, c));
            x += 0.01;
        }
        assert_eq!(Mixed::exp(-0.5), Libm::exp(-0.5));
    }

    #[cfg(feature = "micromath")]
    #[test]
    fn fast_exp_never_makes_a_nan_from_a_number() {
        let mut x = -200.0f32;
        while x < 200.0 {
            let e = Fast::exp(x);
            assert!(e.is_finite() && e >= 0.0, "exp({x}) = {e}");
            x += 0.37;
        }
        assert!(Fast::exp(1.0e30).is_finite());
        assert!(Fast::exp(f32::INFINITY).is_finite());
        assert_eq!(Fast::exp(f32::NEG_INFINITY), 0.0);
        assert!(Fast::exp(f32::NAN).is_nan());
    }
}
