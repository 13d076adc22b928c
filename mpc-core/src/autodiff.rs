//! Exact derivatives for a plant that writes only its dynamics and features.
//!
//! A plant implements [`Dynamics`] (one step `x' = f(x, u)`) and a cost implements
//! [`AutoCost`] (its features `phi(x, u)`), both written once for any number type
//! ([`Real`], with the transcendental functions of a [`Math`]). Wrapped in [`Auto`] and
//! [`AutoFeatures`] they are a [`Plant`] and a [`Cost`]: at every predicted step the
//! planner evaluates them on forward-mode dual numbers ([`Dual`]) seeded with the state
//! and the control, which gives the Jacobians `A = df/dx`, `B = df/du` and the feature
//! gradients exactly (to rounding), and feeds them to its usual reverse pass. Nothing
//! allocates: a dual number carries `NX + NU` derivative entries in fixed arrays.
//!
//! # Examples
//!
//! A damped point mass pushed by a force, with features "distance to the target" and
//! "effort":
//!
//! ```
//! use mpc_core::{Auto, AutoCost, AutoFeatures, Config, Error, Libm, Math, Mpc, Real, SVector};
//! use mpc_core::autodiff::Lift;
//!
//! struct Mass { dt: f64 }
//! impl mpc_core::Dynamics<2, 1> for Mass {
//!     fn step<M: Math>(&self, x: &SVector<M::R, 2>, u: &SVector<M::R, 1>) -> SVector<M::R, 2> {
//!         let dt = M::R::lit(self.dt);
//!         let v = x[1] + (u[0] - M::R::lit(0.5) * x[1]) * dt;
//!         SVector::from([x[0] + v * dt, v])
//!     }
//!     fn control_limits(&self) -> ([f64; 1], [f64; 1]) { ([-1.0], [1.0]) }
//!     fn safe_control(&self) -> [f64; 1] { [0.0] }
//! }
//!
//! struct Reach;
//! impl<R: Real> AutoCost<R, 2, 1, 2> for Reach {
//!     type Context<'a> = ();
//!     type Stage = ();
//!     const STAGE: () = ();
//!     const NAMES: [&'static str; 2] = ["distance", "effort"];
//!     const USES_CONTROL: bool = true;
//!     fn prepare<M: Math<R = R>>(&self, _: &(), _t: u32, _: &mut [()]) -> Result<(), Error> {
//!         Ok(())
//!     }
//!     fn features<T: Lift<R>, M: Math<R = T>>(
//!         &self, _: &(), x: &SVector<T, 2>, u: &SVector<T, 1>,
//!     ) -> SVector<T, 2> {
//!         let d = x[0] - T::lit(1.0);
//!         SVector::from([d * d, u[0] * u[0]])
//!     }
//! }
//!
//! let config = Config { iterations: 50, learning_rate: 0.5, inits: heapless::Vec::from_array([SVector::from([0.0])]), warm_start: false, method: mpc_core::Method::Gradient };
//! let mut mpc: Mpc<Auto<Mass, 2, 1>, AutoFeatures<Reach, 2>, 10, Libm> =
//!     Mpc::new(Auto(Mass { dt: 0.1 }), AutoFeatures(Reach), config);
//! let u = mpc.plan(&SVector::from([0.0, 0.0]), &(), 0, &SVector::from([1.0, 0.1])).unwrap();
//! assert!(u[0] > 0.5, "pushes towards the target: {u}");
//! ```

use crate::error::Error;
use crate::math::Math;
use crate::plant::{Cost, Plant, StageEval};
use crate::real::Real;
use crate::vector::Vector;
use core::marker::PhantomData;
use core::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};
use nalgebra::{ArrayStorage, SMatrix, SVector};

/// A dual number: a value and its derivatives with respect to the `NX` state and the
/// `NU` control entries of one predicted step.
///
/// Each dual number also carries a mask of the derivative entries that may be non-zero
/// (bit `k` for state entry `k`, bit `NX + j` for control entry `j`; `NX + NU <= 32`).
/// Arithmetic combines the masks and computes only the entries they allow: a constant
/// ([`Real::lit`], [`Dual::constant`]) carries no derivatives at all, and a product of
/// a constant and a variable costs one multiplication per entry of the variable. The
/// masks are integers, so where the planner's step is inlined the compiler works them
/// out at compile time and removes the derivative arithmetic that is zero by the
/// structure of the plant — as a hand-written derivative would leave it out. An entry
/// whose bit is clear is exactly zero.
///
/// Comparisons look at the value only, so a branch (`min`, `max`, a clamp) takes the
/// derivative of the branch it picks; [`Real::min`] and [`Real::max`] keep the union of
/// both masks, so that the mask does not depend on the data.
#[derive(Clone, Copy, Debug)]
pub struct Dual<R, const NX: usize, const NU: usize> {
    re: R,
    dx: [R; NX],
    du: [R; NU],
    mask: u32,
}

/// `x` if `has`, else `-0.0`: the zero that leaves a sum's other term unchanged, sign
/// of zero included.
#[inline(always)]
fn or_neg_zero<R: Real>(x: R, has: bool) -> R {
    if has {
        x
    } else {
        -R::ZERO
    }
}

/// `x` if `has`, else `+0.0`: the zero whose subtraction leaves the other term unchanged.
#[inline(always)]
fn or_zero<R: Real>(x: R, has: bool) -> R {
    if has {
        x
    } else {
        R::ZERO
    }
}

/// Whether bit `k` of `mask` is set (`false` past 31).
#[inline(always)]
const fn bit(mask: u32, k: usize) -> bool {
    k < 32 && (mask >> k) & 1 != 0
}

impl<R: Real, const NX: usize, const NU: usize> Dual<R, NX, NU> {
    /// A constant (all derivatives zero).
    pub const fn constant(re: R) -> Self {
        const {
            assert!(
                NX + NU <= 32,
                "a dual number has at most 32 derivative entries"
            );
        }
        Self {
            re,
            dx: [R::ZERO; NX],
            du: [R::ZERO; NU],
            mask: 0,
        }
    }

    /// State entry `i` of value `re`: derivative 1 along state entry `i` (a constant
    /// if `i >= NX`).
    pub fn state(re: R, i: usize) -> Self {
        let mut out = Self::constant(re);
        if let Some(d) = out.dx.get_mut(i) {
            *d = R::ONE;
            out.mask = 1 << i;
        }
        out
    }

    /// Control entry `j` of value `re`: derivative 1 along control entry `j` (a
    /// constant if `j >= NU`).
    pub fn control(re: R, j: usize) -> Self {
        let mut out = Self::constant(re);
        if let Some(d) = out.du.get_mut(j) {
            *d = R::ONE;
            out.mask = 1 << (NX + j);
        }
        out
    }

    /// The value.
    #[inline(always)]
    pub fn value(&self) -> R {
        self.re
    }

    /// The derivatives with respect to the state entries.
    #[inline(always)]
    pub fn dx(&self) -> &[R; NX] {
        &self.dx
    }

    /// The derivatives with respect to the control entries.
    #[inline(always)]
    pub fn du(&self) -> &[R; NU] {
        &self.du
    }

    /// `f(self)` given `f(re)` and `f'(re)`: the chain rule.
    #[inline(always)]
    pub fn chain(self, f: R, df: R) -> Self {
        let mut out = Self::constant(f);
        out.mask = self.mask;
        for (k, (o, d)) in out.dx.iter_mut().zip(self.dx.iter()).enumerate() {
            *o = if bit(self.mask, k) { df * *d } else { R::ZERO };
        }
        for (j, (o, d)) in out.du.iter_mut().zip(self.du.iter()).enumerate() {
            *o = if bit(self.mask, NX + j) {
                df * *d
            } else {
                R::ZERO
            };
        }
        out
    }

    /// The derivative entries of a binary operation: `f(a, b, has_a, has_b)` for each
    /// entry that either operand has (`a`, `b` the operands' entries, `has_*` whether
    /// their bits are set), zero for the others.
    ///
    /// Each operation's `f` substitutes the operand an entry lacks by a zero of the
    /// sign that leaves the other term's bits unchanged (`-0.0` in a sum, `+0.0` in a
    /// difference), so the result is what the full formula gives up to the sign of a
    /// zero; and it uses selects, not branches, so that masks the compiler cannot work
    /// out cost a select per entry rather than a branch.
    #[inline(always)]
    fn combine(self, other: Self, re: R, f: impl Fn(R, R, bool, bool) -> R) -> Self {
        let mut out = Self::constant(re);
        let (ma, mb) = (self.mask, other.mask);
        out.mask = ma | mb;
        for (k, ((o, a), b)) in out
            .dx
            .iter_mut()
            .zip(self.dx.iter())
            .zip(other.dx.iter())
            .enumerate()
        {
            let (ha, hb) = (bit(ma, k), bit(mb, k));
            *o = if ha || hb { f(*a, *b, ha, hb) } else { R::ZERO };
        }
        for (j, ((o, a), b)) in out
            .du
            .iter_mut()
            .zip(self.du.iter())
            .zip(other.du.iter())
            .enumerate()
        {
            let (ha, hb) = (bit(ma, NX + j), bit(mb, NX + j));
            *o = if ha || hb { f(*a, *b, ha, hb) } else { R::ZERO };
        }
        out
    }

    /// The value `re` with the derivatives of `self` where `take`, else of `other`,
    /// and the union of both masks.
    #[inline(always)]
    fn select(self, other: Self, take: bool) -> Self {
        let mut out = if take { self } else { other };
        out.mask = self.mask | other.mask;
        out
    }
}

impl<R: Real, const NX: usize, const NU: usize> Default for Dual<R, NX, NU> {
    fn default() -> Self {
        Self::constant(R::ZERO)
    }
}

impl<R: Real, const NX: usize, const NU: usize> PartialEq for Dual<R, NX, NU> {
    fn eq(&self, other: &Self) -> bool {
        self.re == other.re
    }
}

impl<R: Real, const NX: usize, const NU: usize> PartialOrd for Dual<R, NX, NU> {
    fn partial_cmp(&self, other: &Self) -> Option<core::cmp::Ordering> {
        self.re.partial_cmp(&other.re)
    }
}

impl<R: Real, const NX: usize, const NU: usize> Add for Dual<R, NX, NU> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        self.combine(o, self.re + o.re, |a, b, ha, hb| {
            or_neg_zero(a, ha) + or_neg_zero(b, hb)
        })
    }
}

impl<R: Real, const NX: usize, const NU: usize> Sub for Dual<R, NX, NU> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        self.combine(o, self.re - o.re, |a, b, ha, hb| {
            or_neg_zero(a, ha) - or_zero(b, hb)
        })
    }
}

// The product and quotient rules use `+` and `-` inside `Mul` and `Div`.
#[allow(clippy::suspicious_arithmetic_impl)]
impl<R: Real, const NX: usize, const NU: usize> Mul for Dual<R, NX, NU> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        let (x, y) = (self.re, o.re);
        self.combine(o, x * y, |a, b, ha, hb| {
            or_neg_zero(a * y, ha) + or_neg_zero(x * b, hb)
        })
    }
}

#[allow(clippy::suspicious_arithmetic_impl)]
impl<R: Real, const NX: usize, const NU: usize> Div for Dual<R, NX, NU> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        let (x, y) = (self.re, o.re);
        let q = x / y;
        self.combine(o, q, |a, b, ha, hb| {
            (or_neg_zero(a, ha) - or_zero(q * b, hb)) / y
        })
    }
}

impl<R: Real, const NX: usize, const NU: usize> Neg for Dual<R, NX, NU> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.chain(-self.re, -R::ONE)
    }
}

impl<R: Real, const NX: usize, const NU: usize> AddAssign for Dual<R, NX, NU> {
    #[inline(always)]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}

impl<R: Real, const NX: usize, const NU: usize> SubAssign for Dual<R, NX, NU> {
    #[inline(always)]
    fn sub_assign(&mut self, o: Self) {
        *self = *self - o;
    }
}

impl<R: Real, const NX: usize, const NU: usize> MulAssign for Dual<R, NX, NU> {
    #[inline(always)]
    fn mul_assign(&mut self, o: Self) {
        *self = *self * o;
    }
}

impl<R: Real, const NX: usize, const NU: usize> Real for Dual<R, NX, NU> {
    const ZERO: Self = Self::constant(R::ZERO);
    const ONE: Self = Self::constant(R::ONE);

    #[inline(always)]
    fn lit(x: f64) -> Self {
        Self::constant(R::lit(x))
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self.re.to_f64()
    }
    #[inline(always)]
    fn abs(self) -> Self {
        if self.re < R::ZERO {
            -self
        } else {
            self
        }
    }
    #[inline(always)]
    fn min(self, other: Self) -> Self {
        self.select(other, self.re < other.re)
    }
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        self.select(other, self.re > other.re)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        let r = self.re.sqrt();
        // d sqrt(x) = dx / (2 sqrt x); at 0 the derivative is infinite, as it is.
        self.chain(r, R::ONE / (R::lit(2.0) * r))
    }
    #[inline(always)]
    fn is_finite(self) -> bool {
        self.re.is_finite()
            && self.dx.iter().all(|d| d.is_finite())
            && self.du.iter().all(|d| d.is_finite())
    }
    #[inline(always)]
    fn remainder(self, y: Self) -> Self {
        // x - n y with n constant almost everywhere.
        let r = self.re.remainder(y.re);
        let n = (self.re - r) / y.re;
        self.combine(y, r, |a, b, ha, hb| or_neg_zero(a, ha) - or_zero(n * b, hb))
    }
}

/// Numbers a plant's constants and stage data (stored in the base type `R`) can be
/// lifted into: `R` itself and the dual numbers over it.
pub trait Lift<R: Real>: Real {
    /// `r` as a constant of this type.
    fn lift(r: R) -> Self;
}

impl<R: Real> Lift<R> for R {
    #[inline(always)]
    fn lift(r: R) -> Self {
        r
    }
}

impl<R: Real, const NX: usize, const NU: usize> Lift<R> for Dual<R, NX, NU> {
    #[inline(always)]
    fn lift(r: R) -> Self {
        Self::constant(r)
    }
}

/// The math of `M` on dual numbers: `sin`, `cos` and `exp` with their exact derivatives.
#[derive(Debug)]
pub struct DualMath<M, const NX: usize, const NU: usize>(PhantomData<M>);

impl<M, const NX: usize, const NU: usize> Clone for DualMath<M, NX, NU> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<M, const NX: usize, const NU: usize> Copy for DualMath<M, NX, NU> {}
impl<M, const NX: usize, const NU: usize> Default for DualMath<M, NX, NU> {
    fn default() -> Self {
        Self(PhantomData)
    }
}

impl<M: Math, const NX: usize, const NU: usize> Math for DualMath<M, NX, NU> {
    type R = Dual<M::R, NX, NU>;
    #[inline(always)]
    fn sincos(x: Self::R) -> (Self::R, Self::R) {
        let (s, c) = M::sincos(x.re);
        (x.chain(s, c), x.chain(c, -s))
    }
    #[inline(always)]
    fn exp(x: Self::R) -> Self::R {
        let e = M::exp(x.re);
        x.chain(e, e)
    }
}

/// A plant's dynamics, written once for any number type.
///
/// `NX` is the state dimension, `NU` the control dimension. Constants enter through
/// [`Real::lit`] (`M::R::lit(self.g)`); `sin`, `cos` and `exp` through `M`. Clamp the
/// control inside `step` where the real plant saturates (with `min`/`max`, whose
/// derivative is that of the branch taken).
pub trait Dynamics<const NX: usize, const NU: usize> {
    /// One step of the dynamics: the state after one control period from `x` under `u`.
    fn step<M: Math>(&self, x: &SVector<M::R, NX>, u: &SVector<M::R, NU>) -> SVector<M::R, NX>;

    /// The control limits `(lower, upper)` the planner's returned control is kept in.
    fn control_limits(&self) -> ([f64; NU], [f64; NU]);

    /// The control applied when a step fails (finite, inside the limits).
    fn safe_control(&self) -> [f64; NU];

    /// Whether the plant's constants are usable; [`Error::InvalidModel`] if not.
    fn validate(&self) -> Result<(), Error> {
        Ok(())
    }
}

/// A plant with automatic derivatives: wraps a [`Dynamics`] into a [`Plant`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Auto<P, const NX: usize, const NU: usize>(pub P);

/// The Jacobians of one step, `A = df/dx` and `B = df/du`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Jacobians<R, const NX: usize, const NU: usize> {
    /// `df/dx`, `NX x NX`.
    pub a: SMatrix<R, NX, NX>,
    /// `df/du`, `NX x NU`.
    pub b: SMatrix<R, NX, NU>,
}

/// The state seeded as dual numbers: entry `i` has derivative 1 along state entry `i`.
fn seed_state<R: Real, const NX: usize, const NU: usize>(
    x: &SVector<R, NX>,
) -> SVector<Dual<R, NX, NU>, NX> {
    let mut out = SVector::<Dual<R, NX, NU>, NX>::ZERO;
    for (i, (o, v)) in out.iter_mut().zip(x.iter()).enumerate() {
        *o = Dual::state(*v, i);
    }
    out
}

/// The control seeded as dual numbers: entry `j` has derivative 1 along control `j`.
fn seed_control<R: Real, const NX: usize, const NU: usize>(
    u: &SVector<R, NU>,
) -> SVector<Dual<R, NX, NU>, NU> {
    let mut out = SVector::<Dual<R, NX, NU>, NU>::ZERO;
    for (j, (o, v)) in out.iter_mut().zip(u.iter()).enumerate() {
        *o = Dual::control(*v, j);
    }
    out
}

/// `M^T v` for a column-major fixed-size matrix, accumulated in row order.
#[inline(always)]
fn tr_mul<R: Real, const N: usize, const C: usize>(
    m: &SMatrix<R, N, C>,
    v: &SVector<R, N>,
) -> SVector<R, C> {
    let mut out = SVector::<R, C>::ZERO;
    for (o, col) in out.iter_mut().zip(m.column_iter()) {
        let mut acc = R::ZERO;
        for (a, b) in col.iter().zip(v.iter()) {
            acc += *a * *b;
        }
        *o = acc;
    }
    out
}

impl<R, P, const NX: usize, const NU: usize> Plant<R> for Auto<P, NX, NU>
where
    R: Real,
    P: Dynamics<NX, NU>,
{
    type State = SVector<R, NX>;
    type Control = SVector<R, NU>;
    type Cache = ();
    type Tape = Jacobians<R, NX, NU>;
    const TAPE: Jacobians<R, NX, NU> = Jacobians {
        a: SMatrix::from_array_storage(ArrayStorage([[R::ZERO; NX]; NX])),
        b: SMatrix::from_array_storage(ArrayStorage([[R::ZERO; NX]; NU])),
    };

    fn validate(&self) -> Result<(), Error> {
        self.0.validate()
    }

    fn safe_control(&self) -> SVector<R, NU> {
        SVector::from(self.0.safe_control().map(R::lit))
    }

    fn limit(&self, u: &SVector<R, NU>) -> SVector<R, NU> {
        let (lo, hi) = self.0.control_limits();
        let mut out = *u;
        for ((o, l), h) in out.iter_mut().zip(lo).zip(hi) {
            *o = o.max(R::lit(l)).min(R::lit(h));
        }
        out
    }

    #[inline(always)]
    fn cache<M: Math<R = R>>(&self, _x: &SVector<R, NX>) {}

    #[inline(always)]
    fn step<M: Math<R = R>>(
        &self,
        x: &SVector<R, NX>,
        _cache: &(),
        u: &SVector<R, NU>,
    ) -> (SVector<R, NX>, Jacobians<R, NX, NU>) {
        let next = self.0.step::<DualMath<M, NX, NU>>(
            &seed_state::<R, NX, NU>(x),
            &seed_control::<R, NX, NU>(u),
        );
        let mut out = SVector::<R, NX>::ZERO;
        let mut tape = Self::TAPE;
        for (i, d) in next.iter().enumerate() {
            if let Some(o) = out.get_mut(i) {
                *o = d.re;
            }
            for (k, v) in d.dx.iter().enumerate() {
                if let Some(a) = tape.a.get_mut((i, k)) {
                    *a = *v;
                }
            }
            for (j, v) in d.du.iter().enumerate() {
                if let Some(b) = tape.b.get_mut((i, j)) {
                    *b = *v;
                }
            }
        }
        (out, tape)
    }

    #[inline(always)]
    fn vjp(
        &self,
        tape: &Jacobians<R, NX, NU>,
        lambda: &SVector<R, NX>,
    ) -> (SVector<R, NX>, SVector<R, NU>) {
        (tr_mul(&tape.a, lambda), tr_mul(&tape.b, lambda))
    }
}

/// A stage cost whose features are written once for any number type: wrapped in
/// [`AutoFeatures`] it is a [`Cost`] with exact gradients.
///
/// `R` is the base number type, `NX`/`NU` the plant's dimensions and `F` the number of
/// features. Stage data are prepared in `R` and lifted into the number type the
/// features are evaluated in with [`Lift::lift`].
pub trait AutoCost<R: Real, const NX: usize, const NU: usize, const F: usize> {
    /// What the caller gives the planner each control step besides the state (`()` if
    /// nothing).
    type Context<'a>;
    /// What the features need at one predicted step (`()` if nothing).
    type Stage: Copy + core::fmt::Debug;
    /// A stage to fill the planner's buffers with.
    const STAGE: Self::Stage;
    /// The feature names, in order: what the tuner, the baked constants and the C
    /// header call them.
    const NAMES: [&'static str; F];
    /// Whether a feature depends on the control.
    const USES_CONTROL: bool;

    /// Checks the context and prepares the stages of the predicted steps
    /// `t + 1 ..= t + stages.len()`.
    fn prepare<M: Math<R = R>>(
        &self,
        context: &Self::Context<'_>,
        t: u32,
        stages: &mut [Self::Stage],
    ) -> Result<(), Error>;

    /// The feature values at the predicted state `x`, reached under `u`.
    fn features<T: Lift<R>, M: Math<R = T>>(
        &self,
        stage: &Self::Stage,
        x: &SVector<T, NX>,
        u: &SVector<T, NU>,
    ) -> SVector<T, F>;
}

/// A cost with automatic gradients: wraps an [`AutoCost`] with `F` features.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AutoFeatures<C, const F: usize>(pub C);

impl<R, P, C, const NX: usize, const NU: usize, const F: usize> Cost<R, Auto<P, NX, NU>>
    for AutoFeatures<C, F>
where
    R: Real,
    P: Dynamics<NX, NU>,
    C: AutoCost<R, NX, NU, F>,
{
    type Features = SVector<R, F>;
    type Context<'a> = C::Context<'a>;
    type Stage = C::Stage;
    type Params = ();
    const STAGE: C::Stage = C::STAGE;
    const USES_CONTROL: bool = C::USES_CONTROL;

    fn feature_name(&self, i: usize) -> &'static str {
        C::NAMES.get(i).copied().unwrap_or("")
    }

    fn params(&self, _plant: &Auto<P, NX, NU>) {}

    fn prepare<M: Math<R = R>>(
        &self,
        _plant: &Auto<P, NX, NU>,
        context: &C::Context<'_>,
        t: u32,
        stages: &mut [C::Stage],
    ) -> Result<(), Error> {
        self.0.prepare::<M>(context, t, stages)
    }

    #[inline(always)]
    fn eval<M: Math<R = R>, const COST: bool>(
        &self,
        _params: &(),
        stage: &C::Stage,
        x: &SVector<R, NX>,
        _cache: &(),
        u: &SVector<R, NU>,
        w: &SVector<R, F>,
    ) -> StageEval<R, SVector<R, NX>, SVector<R, NU>> {
        let phi = self.0.features::<Dual<R, NX, NU>, DualMath<M, NX, NU>>(
            stage,
            &seed_state::<R, NX, NU>(x),
            &seed_control::<R, NX, NU>(u),
        );
        let mut cost = R::ZERO;
        let mut dx = SVector::<R, NX>::ZERO;
        let mut du = SVector::<R, NU>::ZERO;
        for (f, wi) in phi.iter().zip(w.iter()) {
            if COST {
                cost += *wi * f.re;
            }
            // Every entry, masked or not (a masked entry is zero and adds a zero): a
            // branch-free loop the compiler vectorizes on the host, where a masked one is
            // not unrolled and tests a bit per entry (x86-64: 4 times slower for the
            // car); on the M4F the masked loop saved 1–6 %.
            for (o, d) in dx.iter_mut().zip(f.dx.iter()) {
                *o += *wi * *d;
            }
            for (o, d) in du.iter_mut().zip(f.du.iter()) {
                *o += *wi * *d;
            }
        }
        StageEval { cost, dx, du }
    }

    fn values<M: Math<R = R>>(
        &self,
        _params: &(),
        stage: &C::Stage,
        x: &SVector<R, NX>,
        u: &SVector<R, NU>,
    ) -> SVector<R, F> {
        self.0.features::<R, M>(stage, x, u)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Libm64;

    type D = Dual<f64, 2, 1>;

    fn var(re: f64, i: usize) -> D {
        D::state(re, i)
    }

    #[test]
    fn masks_follow_which_entries_an_expression_depends_on() {
        let (x, y) = (var(3.0, 0), var(2.0, 1));
        let c = D::lit(5.0);
        assert_eq!(c.mask, 0, "a constant carries no derivatives");
        assert_eq!((c * x).mask, 0b001);
        assert_eq!((c * x).dx, [5.0, 0.0]);
        assert_eq!((x * y).mask, 0b011);
        assert_eq!((c / y).dx, [0.0, -5.0 / 4.0]);
        assert_eq!(((c - x) / c).dx, [-0.2, 0.0]);
        // min and max keep both masks whichever branch they take.
        assert_eq!(Real::min(x, c).mask, 0b001);
        assert_eq!(Real::min(x, c).dx, [1.0, 0.0], "took x");
        assert_eq!(Real::max(x, c).dx, [0.0, 0.0], "took the constant");
        assert_eq!(Real::max(x, c).mask, 0b001);
        assert_eq!(Real::max(x, c * y).mask, 0b011);
        let u = D::control(1.5, 0);
        assert_eq!(u.mask, 0b100);
        assert_eq!((u * x).du, [3.0]);
        assert_eq!(D::state(1.0, 7).mask, 0, "past the end: a constant");
        // Against the full formulas (every entry computed) on the same expression.
        let e = (x * x + y / x + c * y).sqrt();
        let full = |a: f64, b: f64| (a * a + b / a + 5.0 * b).sqrt();
        let h = 1e-6;
        let da = (full(3.0 + h, 2.0) - full(3.0 - h, 2.0)) / (2.0 * h);
        let db = (full(3.0, 2.0 + h) - full(3.0, 2.0 - h)) / (2.0 * h);
        assert!((e.dx[0] - da).abs() < 1e-8 && (e.dx[1] - db).abs() < 1e-8);
    }

    #[test]
    fn arithmetic_follows_the_rules_of_differentiation() {
        let (x, y) = (var(3.0, 0), var(2.0, 1));
        let p = x * y + x / y - (-x);
        // d/dx = y + 1/y + 1, d/dy = x - x/y^2
        assert_eq!(p.re, 6.0 + 1.5 + 3.0);
        assert!((p.dx[0] - (2.0 + 0.5 + 1.0)).abs() < 1e-15);
        assert!((p.dx[1] - (3.0 - 0.75)).abs() < 1e-15);
        let s = x.sqrt();
        assert!((s.dx[0] - 0.5 / 3f64.sqrt()).abs() < 1e-15);
        let (si, co) = DualMath::<Libm64, 2, 1>::sincos(x);
        assert!((si.dx[0] - 3f64.cos()).abs() < 1e-15);
        assert!((co.dx[0] + 3f64.sin()).abs() < 1e-15);
        let e = DualMath::<Libm64, 2, 1>::exp(y);
        assert!((e.dx[1] - 2f64.exp()).abs() < 1e-12);
        assert_eq!(
            Real::max(x, y).dx,
            [1.0, 0.0],
            "max takes the branch's derivative"
        );
        assert_eq!((-x).abs().dx, [1.0, 0.0]);
        let r = var(7.0, 0).remainder(D::lit(core::f64::consts::TAU));
        assert!((r.re - (7.0 - core::f64::consts::TAU)).abs() < 1e-12);
        assert_eq!(r.dx[0], 1.0);
    }
}
