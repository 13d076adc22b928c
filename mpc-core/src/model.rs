//! The car: its state, its control and its dynamics (docs/model.md, "Dynamics").
//!
//! Names follow the paper: `x = [px, py, v, h]` is position, speed and heading
//! (`h = pi/2` drives in `+y`), `u = [acc, steer]` with `steer` the heading rate.

use crate::math::Math;
use crate::real::Real;

/// A car's state `[px, py, v, h]`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[repr(C)]
pub struct State<R = f32> {
    /// Lateral position (across the road; lanes are 0.1 wide).
    pub px: R,
    /// Forward position.
    pub py: R,
    /// Speed.
    pub v: R,
    /// Heading in radians; `pi/2` is straight ahead.
    pub h: R,
}

impl<R: Real> State<R> {
    /// A state from its four components.
    pub const fn new(px: R, py: R, v: R, h: R) -> Self {
        Self { px, py, v, h }
    }

    /// The components in the order `[px, py, v, h]`.
    pub fn to_array(self) -> [R; 4] {
        [self.px, self.py, self.v, self.h]
    }

    /// A state from `[px, py, v, h]`.
    pub fn from_array(a: [R; 4]) -> Self {
        let [px, py, v, h] = a;
        Self { px, py, v, h }
    }

    /// Whether every component is finite.
    pub fn is_finite(&self) -> bool {
        self.px.is_finite() && self.py.is_finite() && self.v.is_finite() && self.h.is_finite()
    }

    /// The same state in another number type (through `f64`, so `f32 -> f64` is exact).
    pub fn cast<S: Real>(self) -> State<S> {
        State {
            px: S::lit(self.px.to_f64()),
            py: S::lit(self.py.to_f64()),
            v: S::lit(self.v.to_f64()),
            h: S::lit(self.h.to_f64()),
        }
    }
}

/// A control `[acc, steer]`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[repr(C)]
pub struct Control<R = f32> {
    /// Acceleration command.
    pub acc: R,
    /// Steering command: the heading rate.
    pub steer: R,
}

impl<R: Real> Control<R> {
    /// A control from its two components.
    pub const fn new(acc: R, steer: R) -> Self {
        Self { acc, steer }
    }

    /// Zero acceleration, straight ahead.
    pub const fn zero() -> Self {
        Self {
            acc: R::ZERO,
            steer: R::ZERO,
        }
    }

    /// Whether both components are finite.
    pub fn is_finite(&self) -> bool {
        self.acc.is_finite() && self.steer.is_finite()
    }

    /// The same control in another number type.
    pub fn cast<S: Real>(self) -> Control<S> {
        Control {
            acc: S::lit(self.acc.to_f64()),
            steer: S::lit(self.steer.to_f64()),
        }
    }
}

/// The constants of the world: time step, the robot's friction and control limits, the
/// road and the size of the collision bump.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Model<R = f32> {
    /// Time step (`0.1`).
    pub dt: R,
    /// The robot's friction `mu` (`0.2`): `a = acc - mu * v^2`.
    pub friction: R,
    /// Lower acceleration limit (`-8`).
    pub acc_min: R,
    /// Upper acceleration limit (`4`).
    pub acc_max: R,
    /// Steering limit: `steer` is clamped to `[-steer_max, steer_max]` (`4`).
    pub steer_max: R,
    /// Target forward speed of the speed feature.
    pub v_target: R,
    /// Lane width (`0.1`); lanes are centred around `px = 0`.
    pub lane_width: R,
    /// Half-width of the collision bump across the road (`0.08`).
    pub collision_dx: R,
    /// Half-length of the collision bump along the road (`0.15`).
    pub collision_dy: R,
}

impl Model<f32> {
    /// The model of the paper's driving world with the given target speed
    /// (`1.0` in scenarios 1 and 2, `1.2` in scenario 3).
    pub const fn paper(v_target: f32) -> Self {
        Self {
            dt: 0.1,
            friction: 0.2,
            acc_min: -8.0,
            acc_max: 4.0,
            steer_max: 4.0,
            v_target,
            lane_width: 0.1,
            collision_dx: 0.08,
            collision_dy: 0.15,
        }
    }
}

impl<R: Real> Model<R> {
    /// The same model in another number type.
    pub fn cast<S: Real>(&self) -> Model<S> {
        let c = |x: R| S::lit(x.to_f64());
        Model {
            dt: c(self.dt),
            friction: c(self.friction),
            acc_min: c(self.acc_min),
            acc_max: c(self.acc_max),
            steer_max: c(self.steer_max),
            v_target: c(self.v_target),
            lane_width: c(self.lane_width),
            collision_dx: c(self.collision_dx),
            collision_dy: c(self.collision_dy),
        }
    }

    /// Whether the constants make sense: all finite, `dt`, lane width and bump sizes
    /// positive, `acc_min < acc_max`, `steer_max > 0`, friction not negative.
    pub fn is_valid(&self) -> bool {
        let all = [
            self.dt,
            self.friction,
            self.acc_min,
            self.acc_max,
            self.steer_max,
            self.v_target,
            self.lane_width,
            self.collision_dx,
            self.collision_dy,
        ];
        all.iter().all(|x| x.is_finite())
            && self.dt > R::ZERO
            && self.friction >= R::ZERO
            && self.acc_min < self.acc_max
            && self.steer_max > R::ZERO
            && self.lane_width > R::ZERO
            && self.collision_dx > R::ZERO
            && self.collision_dy > R::ZERO
    }

    /// The centre `px` of lane `i` of `L` lanes: `(i - (L-1)/2) * lane_width`.
    pub fn lane_centres<const L: usize>(&self) -> [R; L] {
        let mut out = [R::ZERO; L];
        let mid = R::lit((L as f64 - 1.0) / 2.0);
        for (i, c) in out.iter_mut().enumerate() {
            *c = (R::lit(i as f64) - mid) * self.lane_width;
        }
        out
    }

    /// The robot's true dynamics: clamps, friction `self.friction`. One step of `dt`.
    pub fn robot_step<M: Math<R = R>>(&self, x: &State<R>, u: &Control<R>) -> State<R> {
        let trig = M::sincos(x.h);
        advance(self, x, trig, u, self.friction, true).0
    }

    /// One step of a car with the given friction; `clamp` applies the control limits.
    /// The planner predicts other cars with `friction = 0, clamp = false`.
    pub fn car_step<M: Math<R = R>>(
        &self,
        x: &State<R>,
        u: &Control<R>,
        friction: R,
        clamp: bool,
    ) -> State<R> {
        let trig = M::sincos(x.h);
        advance(self, x, trig, u, friction, clamp).0
    }
}

/// What the reverse pass needs to know about one step of the dynamics.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Tape<R> {
    /// `sin h` of the state the step started from.
    pub s: R,
    /// `cos h` of the state the step started from.
    pub c: R,
    /// Distance travelled, `v dt + a dt^2 / 2`.
    pub d: R,
    /// Speed the step started from.
    pub v: R,
    /// 1 where `acc` was inside its clamp, 0 where the clamp cut it.
    pub acc_pass: R,
    /// 1 where `steer` was inside its clamp, 0 where the clamp cut it.
    pub steer_pass: R,
}

/// One step of the car dynamics from `x` with `(sin h, cos h) = trig`.
///
/// Returns the next state and the tape for the reverse pass. Every rollout and every
/// prediction goes through this one function, so the planner's model and the world's
/// dynamics are the same arithmetic.
#[inline(always)]
pub(crate) fn advance<R: Real>(
    m: &Model<R>,
    x: &State<R>,
    trig: (R, R),
    u: &Control<R>,
    friction: R,
    clamp: bool,
) -> (State<R>, Tape<R>) {
    let (s, c) = trig;
    let (acc, acc_pass) = if clamp {
        clamp_pass(u.acc, m.acc_min, m.acc_max)
    } else {
        (u.acc, R::ONE)
    };
    let (steer, steer_pass) = if clamp {
        clamp_pass(u.steer, -m.steer_max, m.steer_max)
    } else {
        (u.steer, R::ONE)
    };
    let dt = m.dt;
    let a = acc - friction * (x.v * x.v);
    let d = x.v * dt + R::lit(0.5) * a * (dt * dt);
    let next = State {
        px: x.px + c * d,
        py: x.py + s * d,
        v: x.v + a * dt,
        h: x.h + steer * dt,
    };
    let tape = Tape {
        s,
        c,
        d,
        v: x.v,
        acc_pass,
        steer_pass,
    };
    (next, tape)
}

/// `clamp(u, lo, hi)` and its derivative: 1 inside `[lo, hi]` (bounds included, as
/// TensorFlow's `clip_by_value`), 0 outside.
#[inline(always)]
fn clamp_pass<R: Real>(u: R, lo: R, hi: R) -> (R, R) {
    if u < lo {
        (lo, R::ZERO)
    } else if u > hi {
        (hi, R::ZERO)
    } else {
        // Also reached by NaN, which then propagates and is caught by the step's check.
        (u, R::ONE)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Libm;

    #[test]
    fn straight_step_follows_the_formula() {
        let m = Model::paper(1.0);
        let x = State::new(0.0f32, -0.9, 0.8, core::f32::consts::FRAC_PI_2);
        let u = Control::new(1.0f32, 0.5);
        let y = m.robot_step::<Libm>(&x, &u);
        let a = 1.0 - 0.2 * 0.8 * 0.8;
        let d = 0.8 * 0.1 + 0.5 * a * 0.01;
        assert!((y.py - (-0.9 + d)).abs() < 1e-6);
        assert!(y.px.abs() < 1e-6);
        assert!((y.v - (0.8 + a * 0.1)).abs() < 1e-6);
        assert!((y.h - (core::f32::consts::FRAC_PI_2 + 0.05)).abs() < 1e-6);
    }

    #[test]
    fn controls_are_clamped() {
        let m = Model::paper(1.0);
        let x = State::new(0.0f32, 0.0, 1.0, 0.0);
        let hard = m.robot_step::<Libm>(&x, &Control::new(100.0, -100.0));
        let limit = m.robot_step::<Libm>(&x, &Control::new(4.0, -4.0));
        assert_eq!(hard, limit);
        let brake = m.robot_step::<Libm>(&x, &Control::new(-100.0, 0.0));
        assert_eq!(brake, m.robot_step::<Libm>(&x, &Control::new(-8.0, 0.0)));
    }

    #[test]
    fn prediction_has_no_friction_and_no_clamp() {
        let m = Model::paper(1.0);
        let x = State::new(0.0f32, 0.0, 1.0, core::f32::consts::FRAC_PI_2);
        let y = m.car_step::<Libm>(&x, &Control::new(10.0, 0.0), 0.0, false);
        assert!((y.v - 2.0).abs() < 1e-6);
        assert!((y.py - (0.1 + 0.5 * 10.0 * 0.01)).abs() < 1e-6);
    }

    #[test]
    fn lane_centres_match_the_paper() {
        let m = Model::paper(1.0);
        assert_eq!(m.lane_centres::<3>(), [-0.1, 0.0, 0.1]);
        assert_eq!(m.lane_centres::<2>(), [-0.05, 0.05]);
    }
}
