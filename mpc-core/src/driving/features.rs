//! The car's cost features and their derivatives (docs/model.md, "Building
//! blocks" and "Features").
//!
//! Every function here returns a value together with its exact derivative, so the
//! planner's reverse pass and the world's true cost use one implementation.

use super::model::{Model, State};
use crate::error::Error;
use crate::math::Math;
use crate::real::Real;
use crate::vector::Vector;

/// One number per feature, in the feature order `[speed, lane_0 .. lane_{L-1}, nearest,
/// collision, fences]`: the type of both weights and feature values.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[repr(C)]
pub struct FeatureVec<const L: usize, R = f32> {
    /// Speed: `min((v sin h - v_target)^2, 4 v_target^2)`.
    pub speed: R,
    /// Lane `i`: `10 (px - lane_i)^2`.
    pub lanes: [R; L],
    /// Nearest lane: the smallest lane feature.
    pub nearest: R,
    /// Collision: the bump over the other cars.
    pub collision: R,
    /// Fences (off-road): the smooth road-edge step times `|px|`.
    pub fences: R,
}

/// Cost weights, one per feature (cost weights: positive penalizes).
pub type Weights<const L: usize, R = f32> = FeatureVec<L, R>;
/// Feature values of one state.
pub type Features<const L: usize, R = f32> = FeatureVec<L, R>;

/// The names of the features of a world with `lanes` lanes, in order; lane names are
/// `lane0`, `lane1`, … (up to eight lanes).
pub const fn feature_name(lanes: usize, i: usize) -> &'static str {
    if i == 0 {
        "speed"
    } else if i <= lanes {
        match i - 1 {
            0 => "lane0",
            1 => "lane1",
            2 => "lane2",
            3 => "lane3",
            4 => "lane4",
            5 => "lane5",
            6 => "lane6",
            7 => "lane7",
            _ => "lane",
        }
    } else if i == lanes + 1 {
        "nearest"
    } else if i == lanes + 2 {
        "collision"
    } else if i == lanes + 3 {
        "fences"
    } else {
        ""
    }
}

impl<const L: usize, R: Real> Default for FeatureVec<L, R> {
    fn default() -> Self {
        Self::zero()
    }
}

impl<const L: usize, R: Real> FeatureVec<L, R> {
    /// The number of features: `L + 4`.
    pub const LEN: usize = L + 4;

    /// All zero.
    pub const fn zero() -> Self {
        Self {
            speed: R::ZERO,
            lanes: [R::ZERO; L],
            nearest: R::ZERO,
            collision: R::ZERO,
            fences: R::ZERO,
        }
    }

    /// From the named parts.
    pub const fn new(speed: R, lanes: [R; L], nearest: R, collision: R, fences: R) -> Self {
        Self {
            speed,
            lanes,
            nearest,
            collision,
            fences,
        }
    }

    /// From a slice in feature order; the slice must have exactly `L + 4` entries.
    pub fn from_slice(v: &[R]) -> Result<Self, Error> {
        if v.len() != Self::LEN {
            return Err(Error::WrongFeatureCount);
        }
        let mut out = Self::zero();
        for (dst, src) in out.iter_mut().zip(v) {
            *dst = *src;
        }
        Ok(out)
    }

    /// Writes the entries in feature order into `out` (at most `L + 4` of them); returns
    /// how many were written.
    pub fn write_to(&self, out: &mut [R]) -> usize {
        let mut n = 0;
        for (dst, src) in out.iter_mut().zip(self.iter()) {
            *dst = src;
            n += 1;
        }
        n
    }

    /// The entries in feature order.
    pub fn iter(&self) -> impl Iterator<Item = R> + '_ {
        core::iter::once(self.speed)
            .chain(self.lanes.iter().copied())
            .chain([self.nearest, self.collision, self.fences])
    }

    /// Mutable references to the entries in feature order.
    pub fn iter_mut(&mut self) -> impl Iterator<Item = &mut R> + '_ {
        core::iter::once(&mut self.speed)
            .chain(self.lanes.iter_mut())
            .chain([&mut self.nearest, &mut self.collision, &mut self.fences])
    }

    /// `sum_i self_i * other_i`, accumulated in feature order.
    #[inline]
    pub fn dot(&self, other: &Self) -> R {
        let mut acc = self.speed * other.speed;
        for (a, b) in self.lanes.iter().zip(other.lanes.iter()) {
            acc += *a * *b;
        }
        acc += self.nearest * other.nearest;
        acc += self.collision * other.collision;
        acc += self.fences * other.fences;
        acc
    }

    /// Whether every entry is finite.
    pub fn is_finite(&self) -> bool {
        self.iter().all(Real::is_finite)
    }

    /// Scaled to unit L2 norm, as the cost always uses weights.
    ///
    /// Errors: [`Error::NonFiniteWeights`] if an entry is NaN or infinite,
    /// [`Error::ZeroWeights`] if all are zero. Weights so large or small that the sum of
    /// squares overflows or underflows are first scaled by their largest magnitude.
    pub fn normalized(&self) -> Result<Self, Error> {
        if !self.is_finite() {
            return Err(Error::NonFiniteWeights);
        }
        let ss = self.dot(self);
        // The plain formula where it is exact enough: bit-compatible with `w / |w|`.
        let tiny = R::lit(f64::from(f32::MIN_POSITIVE));
        let (scaled, ss) = if ss.is_finite() && ss > tiny {
            (*self, ss)
        } else {
            let m = self.iter().fold(R::ZERO, |m, x| m.max(x.abs()));
            if m <= R::ZERO {
                return Err(Error::ZeroWeights);
            }
            let s = self.map(|x| x / m);
            (s, s.dot(&s))
        };
        let norm = ss.sqrt();
        Ok(scaled.map(|x| x / norm))
    }

    /// Each entry through `f`.
    pub fn map(&self, mut f: impl FnMut(R) -> R) -> Self {
        let mut out = *self;
        for x in out.iter_mut() {
            *x = f(*x);
        }
        out
    }

    /// The same values in another number type.
    pub fn cast<S: Real>(&self) -> FeatureVec<L, S> {
        let mut out = FeatureVec::<L, S>::zero();
        for (dst, src) in out.iter_mut().zip(self.iter()) {
            *dst = S::lit(src.to_f64());
        }
        out
    }
}

impl<const L: usize, R: Real> Vector<R> for FeatureVec<L, R> {
    const LEN: usize = L + 4;
    const ZERO: Self = Self::zero();

    #[inline(always)]
    fn get(&self, i: usize) -> Option<R> {
        match i {
            0 => Some(self.speed),
            i if i <= L => self.lanes.get(i - 1).copied(),
            i if i == L + 1 => Some(self.nearest),
            i if i == L + 2 => Some(self.collision),
            i if i == L + 3 => Some(self.fences),
            _ => None,
        }
    }

    #[inline(always)]
    fn get_mut(&mut self, i: usize) -> Option<&mut R> {
        match i {
            0 => Some(&mut self.speed),
            i if i <= L => self.lanes.get_mut(i - 1),
            i if i == L + 1 => Some(&mut self.nearest),
            i if i == L + 2 => Some(&mut self.collision),
            i if i == L + 3 => Some(&mut self.fences),
            _ => None,
        }
    }
}

/// How the collision terms of several other cars combine.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Combine {
    /// The largest bump over all cars, ignoring probabilities: the original code's
    /// worst case, which treats every hypothesis as present.
    #[default]
    Max,
    /// The belief-weighted sum `sum_j p_j bump_j` (the paper's expectation; a car that is
    /// certainly there has `p = 1`).
    Expectation,
}

/// An agent (another car, or a hypothesis of one) as the features see it: its position
/// at one time and the probability that it is real. The planner predicts one per
/// [`crate::Agent`] and stage; the world gives the current ones.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AgentPosition<R = f32> {
    /// Lateral position.
    pub px: R,
    /// Forward position.
    pub py: R,
    /// Probability that this agent (hypothesis) is the real one; `1` for a certain car.
    pub p: R,
}

/// Feature values and their derivatives with respect to the state.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Jet<const L: usize, R> {
    /// The feature values.
    pub value: Features<L, R>,
    /// d speed / d v.
    pub speed_dv: R,
    /// d speed / d h.
    pub speed_dh: R,
    /// d lane_i / d px.
    pub lanes_dpx: [R; L],
    /// d nearest / d px.
    pub nearest_dpx: R,
    /// d collision / d px.
    pub collision_dpx: R,
    /// d collision / d py.
    pub collision_dpy: R,
    /// d fences / d px.
    pub fences_dpx: R,
}

impl<const L: usize, R: Real> Jet<L, R> {
    /// The gradient of the cost `w . phi` with respect to the state.
    #[inline(always)]
    pub fn grad(&self, w: &Weights<L, R>) -> State<R> {
        let mut gpx = w.nearest * self.nearest_dpx
            + w.collision * self.collision_dpx
            + w.fences * self.fences_dpx;
        for (wi, di) in w.lanes.iter().zip(self.lanes_dpx.iter()) {
            gpx += *wi * *di;
        }
        State {
            px: gpx,
            py: w.collision * self.collision_dpy,
            v: w.speed * self.speed_dv,
            h: w.speed * self.speed_dh,
        }
    }

    /// The cost `w . phi`.
    #[inline(always)]
    pub fn cost(&self, w: &Weights<L, R>) -> R {
        w.dot(&self.value)
    }
}

/// The constants the features need, derived from a [`Model`] once (per planner step)
/// rather than at every evaluation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FeatureParams<const L: usize, R> {
    /// The lane centres ([`Model::lane_centres`]).
    pub lanes: [R; L],
    /// Target forward speed.
    pub v_target: R,
    /// The speed feature's cap, `4 v_target^2`.
    pub speed_cap: R,
    /// `1 / collision_dx`.
    pub inv_dx: R,
    /// `1 / collision_dy`.
    pub inv_dy: R,
    /// Where the road-edge step starts rising: `t - w`, with `t` half the road width.
    pub edge_start: R,
    /// The width `w` of the road-edge step (half a lane).
    pub edge_width: R,
    /// `1 / s = w / 5`, the road-edge step's scale.
    pub edge_inv_s: R,
}

impl<const L: usize, R: Real> FeatureParams<L, R> {
    /// The constants of `model` for `L` lanes.
    pub fn new(model: &Model<R>) -> Self {
        let w = model.lane_width * R::lit(0.5);
        let t = model.lane_width * R::lit(L as f64 * 0.5);
        let vt = model.v_target;
        Self {
            lanes: model.lane_centres::<L>(),
            v_target: vt,
            speed_cap: R::lit(4.0) * (vt * vt),
            inv_dx: R::ONE / model.collision_dx,
            inv_dy: R::ONE / model.collision_dy,
            edge_start: t - w,
            edge_width: w,
            edge_inv_s: w / R::lit(5.0),
        }
    }
}

/// `f(z; s) = exp(-1/(s z))` for `z > 0`, else 0, and its derivative `f(z)/(s z^2)`.
///
/// The building block of [`smooth_step`] as docs/model.md ("Building blocks") defines it; the step itself
/// evaluates the same quotient with one `exp` (see there).
#[inline(always)]
#[cfg(test)]
pub(crate) fn smooth_f<M: Math>(z: M::R, s: M::R) -> (M::R, M::R) {
    if z > M::R::ZERO {
        let inv = M::R::ONE / (s * z);
        let f = M::exp(-inv);
        // Where exp underflows the derivative is 0, not 0 * inf.
        let df = if f > M::R::ZERO {
            f * inv / z
        } else {
            M::R::ZERO
        };
        (f, df)
    } else {
        (M::R::ZERO, M::R::ZERO)
    }
}

/// `step(z; t, w) = f(y) / (f(y) + f(w - y))` with `y = z - (t - w)`, `s = 5 / w`:
/// 0 below `t - w`, 1 above `t`, infinitely smooth between; and its derivative.
#[inline(always)]
#[cfg(test)]
pub(crate) fn smooth_step<M: Math>(z: M::R, t: M::R, w: M::R) -> (M::R, M::R) {
    smooth_step_rising::<M>(z - (t - w), w, w / M::R::lit(5.0))
}

/// The step as a function of `y = z - (t - w)`, with `inv_s = w / 5`.
///
/// Between 0 and `w` the quotient `f(y) / (f(y) + f(w - y))` equals the logistic
/// `1 / (1 + e^E)` with `E = (1/y - 1/(w - y)) / s`: one `exp` instead of two, and
/// `d step / dy = step (1 - step) (1/y^2 + 1/(w - y)^2) / s`.
#[inline(always)]
fn smooth_step_rising<M: Math>(y: M::R, w: M::R, inv_s: M::R) -> (M::R, M::R) {
    let zero = M::R::ZERO;
    let one = M::R::ONE;
    if y <= zero {
        return (zero, zero);
    }
    if y >= w {
        return (one, zero);
    }
    let iy = one / y;
    let iw = one / (w - y);
    let e = M::exp((iy - iw) * inv_s);
    // Where `exp` overflows the step is exactly 0 (1 / (1 + inf)) and so is its slope.
    // Saying so before dividing keeps dual numbers (automatic derivatives) from an
    // infinite derivative of `e` and a NaN slope; for plain numbers this returns what
    // the lines below would, bit for bit.
    if !e.is_finite() {
        return (zero, zero);
    }
    let val = one / (one + e);
    let dval = if val > zero && val < one {
        val * (one - val) * ((iy * iy + iw * iw) * inv_s)
    } else {
        zero
    };
    (val, dval)
}

/// `bump(z; c - hw, c + hw)`: 1 at the centre `c`, 0 outside `(c - hw, c + hw)`; and its
/// derivative.
#[inline(always)]
#[cfg(test)]
pub(crate) fn bump<M: Math>(z: M::R, c: M::R, hw: M::R) -> (M::R, M::R) {
    let r = (z - c) / hw;
    let r2 = r * r;
    if r2 < M::R::ONE {
        let q = M::R::ONE - r2;
        let inv = M::R::ONE / q;
        let b = M::exp(M::R::ONE - inv);
        // d/dz exp(1 - 1/q) = b * (-2 r / q^2) / hw
        let db = if b > M::R::ZERO {
            -(b * M::R::lit(2.0) * r * inv * inv / hw)
        } else {
            M::R::ZERO
        };
        (b, db)
    } else {
        (M::R::ZERO, M::R::ZERO)
    }
}

/// `bump(x; ox ± dx) * bump(y; oy ± dy)` and its two partial derivatives, or `None`
/// where it is zero. One `exp` for the product: `exp(2 - 1/qx - 1/qy)`.
#[inline(always)]
fn bump2<M: Math>(
    x: M::R,
    y: M::R,
    ox: M::R,
    oy: M::R,
    inv_dx: M::R,
    inv_dy: M::R,
) -> Option<(M::R, M::R, M::R)> {
    let one = M::R::ONE;
    let rx = (x - ox) * inv_dx;
    let rx2 = rx * rx;
    // Written so that NaN is outside.
    if !matches!(rx2.partial_cmp(&one), Some(core::cmp::Ordering::Less)) {
        return None;
    }
    let ry = (y - oy) * inv_dy;
    let ry2 = ry * ry;
    if !matches!(ry2.partial_cmp(&one), Some(core::cmp::Ordering::Less)) {
        return None;
    }
    let qx = one - rx2;
    let qy = one - ry2;
    let inv = one / (qx * qy);
    let ix = qy * inv;
    let iy = qx * inv;
    let b = M::exp(M::R::lit(2.0) - ix - iy);
    if b > M::R::ZERO {
        let two_b = M::R::lit(2.0) * b;
        Some((
            b,
            -(two_b * rx * ix * ix * inv_dx),
            -(two_b * ry * iy * iy * inv_dy),
        ))
    } else {
        Some((b, M::R::ZERO, M::R::ZERO))
    }
}

/// The features of a robot state, with derivatives.
///
/// `trig = (sin h, cos h)` of `x.h`; `params` from [`FeatureParams::new`]; `others` the
/// other cars at the same time.
#[inline(always)]
pub(crate) fn features<M: Math, const L: usize>(
    params: &FeatureParams<L, M::R>,
    x: &State<M::R>,
    trig: (M::R, M::R),
    others: &[AgentPosition<M::R>],
    combine: Combine,
) -> Jet<L, M::R> {
    let zero = M::R::ZERO;
    let (s, c) = trig;

    // Speed, capped at 4 v_target^2 (min picks the active branch).
    let e = x.v * s - params.v_target;
    let sq = e * e;
    let (speed, speed_dv, speed_dh) = if sq < params.speed_cap {
        let two_e = M::R::lit(2.0) * e;
        (sq, two_e * s, two_e * x.v * c)
    } else {
        (params.speed_cap, zero, zero)
    };

    // Lanes and the nearest lane (the first of equal minima).
    let ten = M::R::lit(10.0);
    let twenty = M::R::lit(20.0);
    let mut lane_v = [zero; L];
    let mut lane_d = [zero; L];
    let mut nearest = zero;
    let mut nearest_dpx = zero;
    let mut first = true;
    for ((centre, val), der) in params
        .lanes
        .iter()
        .zip(lane_v.iter_mut())
        .zip(lane_d.iter_mut())
    {
        let d = x.px - *centre;
        *val = ten * (d * d);
        *der = twenty * d;
        if first || *val < nearest {
            nearest = *val;
            nearest_dpx = *der;
            first = false;
        }
    }

    // Collision: a bump across times a bump along the road, per car.
    let (mut collision, mut collision_dpx, mut collision_dpy) = (zero, zero, zero);
    for o in others {
        let Some((b, dbx, dby)) = bump2::<M>(x.px, x.py, o.px, o.py, params.inv_dx, params.inv_dy)
        else {
            continue;
        };
        match combine {
            Combine::Max => {
                if b > collision {
                    collision = b;
                    collision_dpx = dbx;
                    collision_dpy = dby;
                }
            }
            Combine::Expectation => {
                collision += o.p * b;
                collision_dpx += o.p * dbx;
                collision_dpy += o.p * dby;
            }
        }
    }

    // Fences: (step(px) + step(-px)) |px|. Only the side px points to can be non-zero,
    // and neither is on the road's inner part.
    let ax = x.px.abs();
    let (fences, fences_dpx) = if ax <= params.edge_start {
        (zero, zero)
    } else {
        let (st, dst) =
            smooth_step_rising::<M>(ax - params.edge_start, params.edge_width, params.edge_inv_s);
        let sign = if x.px < zero { -M::R::ONE } else { M::R::ONE };
        (st * ax, sign * (dst * ax + st))
    };

    Jet {
        value: FeatureVec {
            speed,
            lanes: lane_v,
            nearest,
            collision,
            fences,
        },
        speed_dv,
        speed_dh,
        lanes_dpx: lane_d,
        nearest_dpx,
        collision_dpx,
        collision_dpy,
        fences_dpx,
    }
}

/// The features of a state (values only), computing `sin h` and `cos h` itself.
pub fn feature_values<M: Math, const L: usize>(
    model: &Model<M::R>,
    x: &State<M::R>,
    others: &[AgentPosition<M::R>],
    combine: Combine,
) -> Features<L, M::R> {
    let params = FeatureParams::<L, M::R>::new(model);
    features::<M, L>(&params, x, M::sincos(x.h), others, combine).value
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::{Libm, Libm64};
    use core::f64::consts::FRAC_PI_2;

    fn num_deriv(f: impl Fn(f64) -> f64, z: f64) -> f64 {
        let h = 1e-6;
        (f(z + h) - f(z - h)) / (2.0 * h)
    }

    #[test]
    fn step_is_zero_below_one_above_and_smooth_between() {
        let (t, w) = (0.15, 0.05);
        assert_eq!(smooth_step::<Libm64>(0.09, t, w), (0.0, 0.0));
        assert_eq!(smooth_step::<Libm64>(0.16, t, w), (1.0, 0.0));
        let (mid, _) = smooth_step::<Libm64>(0.125, t, w);
        assert!((mid - 0.5).abs() < 1e-12, "symmetric at the middle: {mid}");
        for z in [0.101, 0.11, 0.125, 0.14, 0.149] {
            let (_, d) = smooth_step::<Libm64>(z, t, w);
            let n = num_deriv(|z| smooth_step::<Libm64>(z, t, w).0, z);
            assert!((d - n).abs() < 1e-5 * n.abs().max(1.0), "z={z}: {d} vs {n}");
        }
    }

    #[test]
    fn one_exp_step_equals_the_two_exp_definition() {
        let (t, w) = (0.15, 0.05);
        let s = 5.0 / w;
        let mut z = 0.1;
        while z < 0.15 {
            let y = z - (t - w);
            let a = smooth_f::<Libm64>(y, s).0;
            let b = smooth_f::<Libm64>(w - y, s).0;
            let (v, _) = smooth_step::<Libm64>(z, t, w);
            assert!((v - a / (a + b)).abs() < 1e-12, "z={z}");
            z += 1e-4;
        }
    }

    #[test]
    fn one_exp_bump_product_equals_the_product_of_bumps() {
        let mut g = 0.0f64;
        while g < 1.0 {
            let (x, y) = (0.3 + 0.16 * (g - 0.5), -0.2 + 0.3 * (0.5 - g * g));
            let bx = bump::<Libm64>(x, 0.3, 0.08);
            let by = bump::<Libm64>(y, -0.2, 0.15);
            let p = bump2::<Libm64>(x, y, 0.3, -0.2, 1.0 / 0.08, 1.0 / 0.15);
            let (b, dx, dy) = p.unwrap_or((0.0, 0.0, 0.0));
            assert!((b - bx.0 * by.0).abs() < 1e-12);
            assert!((dx - bx.1 * by.0).abs() < 1e-9 * (1.0 + dx.abs()));
            assert!((dy - bx.0 * by.1).abs() < 1e-9 * (1.0 + dy.abs()));
            g += 0.001;
        }
    }

    #[test]
    fn bump_is_one_at_centre_zero_outside() {
        assert_eq!(bump::<Libm64>(0.3, 0.3, 0.08).0, 1.0);
        assert_eq!(bump::<Libm64>(0.38, 0.3, 0.08), (0.0, 0.0));
        assert_eq!(bump::<Libm64>(0.2, 0.3, 0.08), (0.0, 0.0));
        for z in [0.23, 0.25, 0.29, 0.31, 0.37] {
            let (_, d) = bump::<Libm64>(z, 0.3, 0.08);
            let n = num_deriv(|z| bump::<Libm64>(z, 0.3, 0.08).0, z);
            assert!((d - n).abs() < 1e-6 * n.abs().max(1.0), "z={z}: {d} vs {n}");
        }
    }

    #[test]
    fn bump_derivative_is_finite_at_the_edge() {
        // Just inside the support, exp underflows while 1/q^2 is huge.
        let z = 0.3f32 + 0.08 * 0.999_999;
        let (b, d) = bump::<Libm>(z, 0.3, 0.08);
        assert!(b.is_finite() && d.is_finite());
        let (f, df) = smooth_f::<Libm>(1e-30, 100.0);
        assert_eq!((f, df), (0.0, 0.0));
    }

    #[test]
    fn features_of_the_nominal_scenario_one_start() {
        let m = Model::paper(1.0).cast::<f64>();
        let x = State::new(0.0, -0.9, 0.8, FRAC_PI_2);
        let human = [AgentPosition {
            px: 0.0,
            py: -0.6,
            p: 1.0,
        }];
        let phi = feature_values::<Libm64, 3>(&m, &x, &human, Combine::Max);
        assert!((phi.speed - 0.04).abs() < 1e-9, "(0.8 - 1)^2");
        // The model's constants are the f32 ones, widened: 0.1f32 is 0.1 + 1.5e-9.
        assert!((phi.lanes[0] - 0.1).abs() < 1e-7);
        assert!(phi.lanes[1].abs() < 1e-12);
        assert!((phi.lanes[2] - 0.1).abs() < 1e-7);
        assert!(phi.nearest.abs() < 1e-12);
        // 0.3 behind the human: outside the 0.15 bump along the road.
        assert_eq!(phi.collision, 0.0);
        assert_eq!(phi.fences, 0.0);
        let close = State::new(0.02, -0.65, 0.8, FRAC_PI_2);
        let phi = feature_values::<Libm64, 3>(&m, &close, &human, Combine::Max);
        let r2x: f64 = ((close.px - 0.0) / m.collision_dx).powi(2);
        let r2y: f64 = ((close.py - -0.6) / m.collision_dy).powi(2);
        let expect = (1.0 - 1.0 / (1.0 - r2x)).exp() * (1.0 - 1.0 / (1.0 - r2y)).exp();
        assert!((phi.collision - expect).abs() < 1e-6);
    }

    #[test]
    fn speed_feature_is_capped() {
        let m = Model::paper(1.0).cast::<f64>();
        let fast = State::new(0.0, 0.0, 5.0, FRAC_PI_2);
        let phi = feature_values::<Libm64, 3>(&m, &fast, &[], Combine::Max);
        assert_eq!(phi.speed, 4.0);
    }

    #[test]
    fn fences_grow_off_road() {
        let m = Model::paper(1.0).cast::<f64>();
        let off = State::new(0.2, 0.0, 1.0, FRAC_PI_2);
        let phi = feature_values::<Libm64, 3>(&m, &off, &[], Combine::Max);
        assert!((phi.fences - 0.2).abs() < 1e-12);
        let left = State::new(-0.2, 0.0, 1.0, FRAC_PI_2);
        let phi = feature_values::<Libm64, 3>(&m, &left, &[], Combine::Max);
        assert!((phi.fences - 0.2).abs() < 1e-12);
        // Two lanes: the edge is at 0.1.
        let two = State::new(0.11, 0.0, 1.0, FRAC_PI_2);
        let phi = feature_values::<Libm64, 2>(&m, &two, &[], Combine::Max);
        assert!((phi.fences - 0.11).abs() < 1e-12);
    }

    #[test]
    fn expectation_weights_by_probability_and_max_ignores_it() {
        let m = Model::paper(1.2).cast::<f64>();
        let x = State::new(0.0, 0.0, 1.0, FRAC_PI_2);
        let hyps = [
            AgentPosition {
                px: 0.01,
                py: 0.02,
                p: 0.5,
            },
            AgentPosition {
                px: -0.03,
                py: 0.0,
                p: 0.5,
            },
        ];
        let (dx, dy) = (m.collision_dx, m.collision_dy);
        let bx0 = bump::<Libm64>(0.0, 0.01, dx).0 * bump::<Libm64>(0.0, 0.02, dy).0;
        let bx1 = bump::<Libm64>(0.0, -0.03, dx).0;
        let mx = feature_values::<Libm64, 2>(&m, &x, &hyps, Combine::Max).collision;
        let ex = feature_values::<Libm64, 2>(&m, &x, &hyps, Combine::Expectation).collision;
        assert!((mx - bx0.max(bx1)).abs() < 1e-12);
        assert!((ex - 0.5 * (bx0 + bx1)).abs() < 1e-12);
    }

    #[test]
    fn weights_normalize_to_unit_length_and_reject_bad_input() {
        let w = Weights::<3>::new(5.0, [0.0; 3], 6.0, 50.0, 50.0);
        let n = w.normalized().unwrap_or(w);
        assert!((n.dot(&n) - 1.0).abs() < 1e-6);
        assert_eq!(Weights::<3>::zero().normalized(), Err(Error::ZeroWeights));
        let bad = Weights::<3>::new(f32::NAN, [0.0; 3], 1.0, 1.0, 1.0);
        assert_eq!(bad.normalized(), Err(Error::NonFiniteWeights));
        let huge = Weights::<3>::new(3e30, [0.0; 3], 4e30, 0.0, 0.0);
        let n = huge.normalized().unwrap_or(huge);
        assert!((n.speed - 0.6).abs() < 1e-6 && (n.nearest - 0.8).abs() < 1e-6);
        let tiny = Weights::<3>::new(3e-30, [0.0; 3], 4e-30, 0.0, 0.0);
        let n = tiny.normalized().unwrap_or(tiny);
        assert!((n.speed - 0.6).abs() < 1e-6 && (n.nearest - 0.8).abs() < 1e-6);
    }

    #[test]
    fn slices_round_trip_in_feature_order() {
        let v = [1.0f32, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0];
        let w = Weights::<3>::from_slice(&v).unwrap_or_default();
        assert_eq!(w.lanes, [2.0, 3.0, 4.0]);
        assert_eq!(w.fences, 7.0);
        let mut out = [0.0f32; 7];
        assert_eq!(w.write_to(&mut out), 7);
        assert_eq!(out, v);
        assert_eq!(Weights::<2>::from_slice(&v), Err(Error::WrongFeatureCount));
        let names: [&str; 7] = core::array::from_fn(|i| feature_name(3, i));
        assert_eq!(
            names,
            [
                "speed",
                "lane0",
                "lane1",
                "lane2",
                "nearest",
                "collision",
                "fences"
            ]
        );
    }
}
