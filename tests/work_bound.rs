//! The real-time promise, counted: the planner's work does not depend on its input.
//!
//! A number type that counts every floating-point operation and a math library that
//! counts every `sincos` and `exp` run the real planner code (it is generic over both).
//! For ordinary and adversarial inputs the counts of iterations and `sincos` are equal
//! to the figures in mpc-core's crate docs, and `exp` and the float operations stay
//! within the stated bounds.

#![allow(clippy::suspicious_arithmetic_impl)] // the operators count, then compute

use mpc_core::{
    Agent, Config, Control, Driving, Math, Model, Observation, Planner, Real, State, Weights,
};
use std::cell::Cell;
use std::cmp::Ordering;
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

thread_local! {
    static COUNTS: Cell<Counts> = const { Cell::new(Counts::ZERO) };
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
struct Counts {
    add: u64,
    mul: u64,
    div: u64,
    cmp: u64,
    other: u64,
    sincos: u64,
    exp: u64,
}

impl Counts {
    const ZERO: Counts = Counts {
        add: 0,
        mul: 0,
        div: 0,
        cmp: 0,
        other: 0,
        sincos: 0,
        exp: 0,
    };
    fn flops(&self) -> u64 {
        self.add + self.mul + self.div + self.cmp + self.other
    }
}

fn count(f: impl FnOnce(&mut Counts)) {
    COUNTS.with(|c| {
        let mut v = c.get();
        f(&mut v);
        c.set(v);
    });
}

fn take() -> Counts {
    COUNTS.with(|c| c.replace(Counts::ZERO))
}

/// An `f32` that counts the operations done on it.
#[derive(Clone, Copy, Debug, Default)]
struct Counted(f32);

impl PartialEq for Counted {
    fn eq(&self, o: &Self) -> bool {
        count(|c| c.cmp += 1);
        self.0 == o.0
    }
}
impl PartialOrd for Counted {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        count(|c| c.cmp += 1);
        self.0.partial_cmp(&o.0)
    }
}
macro_rules! binop {
    ($tr:ident, $f:ident, $atr:ident, $af:ident, $field:ident, $op:tt) => {
        impl $tr for Counted {
            type Output = Counted;
            fn $f(self, o: Counted) -> Counted {
                count(|c| c.$field += 1);
                Counted(self.0 $op o.0)
            }
        }
        impl $atr for Counted {
            fn $af(&mut self, o: Counted) {
                *self = *self $op o;
            }
        }
    };
}
binop!(Add, add, AddAssign, add_assign, add, +);
binop!(Sub, sub, SubAssign, sub_assign, add, -);
binop!(Mul, mul, MulAssign, mul_assign, mul, *);
impl Div for Counted {
    type Output = Counted;
    fn div(self, o: Counted) -> Counted {
        count(|c| c.div += 1);
        Counted(self.0 / o.0)
    }
}
impl Neg for Counted {
    type Output = Counted;
    fn neg(self) -> Counted {
        count(|c| c.other += 1);
        Counted(-self.0)
    }
}
impl Real for Counted {
    const ZERO: Self = Counted(0.0);
    const ONE: Self = Counted(1.0);
    fn lit(x: f64) -> Self {
        Counted(x as f32)
    }
    fn to_f64(self) -> f64 {
        f64::from(self.0)
    }
    fn abs(self) -> Self {
        count(|c| c.other += 1);
        Counted(self.0.abs())
    }
    fn sqrt(self) -> Self {
        count(|c| c.other += 1);
        Counted(self.0.sqrt())
    }
    fn is_finite(self) -> bool {
        count(|c| c.cmp += 1);
        self.0.is_finite()
    }
    fn remainder(self, y: Self) -> Self {
        count(|c| c.other += 1);
        Counted(libm::remainderf(self.0, y.0))
    }
}

/// libm, counting its calls.
#[derive(Clone, Copy, Debug, Default)]
struct CountingMath;

impl Math for CountingMath {
    type R = Counted;
    fn sincos(x: Counted) -> (Counted, Counted) {
        count(|c| c.sincos += 1);
        let (s, c) = libm::sincosf(x.0);
        (Counted(s), Counted(c))
    }
    fn exp(x: Counted) -> Counted {
        count(|c| c.exp += 1);
        Counted(libm::expf(x.0))
    }
}

fn c(x: f32) -> Counted {
    Counted(x)
}

fn state(a: [f32; 4]) -> State<Counted> {
    State::from_array(a.map(c))
}

const INITS: u64 = 3;
const ITERATIONS: u64 = 100;
const K: u64 = 5;

/// The figures of mpc-core's crate docs: `sincos` per step and the most `exp` per step.
fn stated(n: u64) -> (u64, u64) {
    let passes = INITS * (ITERATIONS + 1);
    (passes * K + 1 + K * n, passes * K * (n + 1))
}

fn scenario1(robot: [f32; 4], human: [f32; 4], w: [f32; 7]) -> Counts {
    let model = Model::paper(1.0).cast::<Counted>();
    let mut p =
        Planner::<5, 3, 1, CountingMath>::new(model, Driving::paper(), Config::paper().cast());
    let obs = Observation {
        t: 0,
        robot: state(robot),
        others: [Agent::constant_velocity(state(human))],
    };
    let w = Weights::<3, Counted>::from_slice(&w.map(c)).expect("7 weights");
    take();
    let r = p.step(&obs, &w);
    assert!(r.is_ok() || !robot[0].is_finite(), "{r:?}");
    take()
}

fn scenario3(robot: [f32; 4], human: [f32; 4]) -> Counts {
    let model = Model::paper(1.2).cast::<Counted>();
    let mut p =
        Planner::<5, 2, 2, CountingMath>::new(model, Driving::paper(), Config::paper().cast());
    let a: Vec<Control<Counted>> = [[0.0, 0.0], [0.7, 2.7], [0.0, 0.0], [0.0, -2.7]]
        .iter()
        .map(|u| Control::new(c(u[0]), c(u[1])))
        .collect();
    let b: Vec<Control<Counted>> = [[0.0, 0.0], [0.7, -2.7], [0.0, 0.0], [0.0, 2.7]]
        .iter()
        .map(|u| Control::new(c(u[0]), c(u[1])))
        .collect();
    let obs = Observation {
        t: 0,
        robot: state(robot),
        others: [
            Agent {
                state: state(human),
                plan: &a,
                probability: c(0.5),
            },
            Agent {
                state: state(human),
                plan: &b,
                probability: c(0.5),
            },
        ],
    };
    let w = Weights::<2, Counted>::from_slice(&[3.0, 0.0, 0.0, 2.0, 10.0, 10.0].map(c)).expect("6");
    take();
    let r = p.step(&obs, &w);
    assert!(r.is_ok(), "{r:?}");
    take()
}

const H: f32 = core::f32::consts::FRAC_PI_2;
const TRUE1: [f32; 7] = [5.0, 0.0, 0.0, 0.0, 6.0, 50.0, 50.0];

#[test]
fn scenario_one_work_is_the_same_for_every_input() {
    let (sincos, exp_max) = stated(1);
    let cases = [
        ("nominal", [0.0, -0.9, 0.8, H], [0.0, -0.6, 0.5, H], TRUE1),
        ("far apart", [0.0, -5.0, 0.8, H], [0.0, 5.0, 0.5, H], TRUE1),
        (
            "on top of the human, at the edge",
            [0.13, -0.6, 0.5, H],
            [0.13, -0.58, 0.5, H],
            TRUE1,
        ),
        (
            "off road, fast, sideways",
            [0.3, 0.0, 3.0, 0.2],
            [0.29, 0.05, 3.0, 0.2],
            TRUE1,
        ),
        (
            "reversing, weird weights",
            [-0.14, -0.6, -1.0, -1.0],
            [-0.14, -0.6, -1.0, -1.0],
            [-1.0, 3.0, -2.0, 5.0, -7.0, 11.0, -13.0],
        ),
        (
            "huge heading",
            [0.0, -0.9, 0.8, 1.0e6],
            [0.0, -0.6, 0.5, -1.0e6],
            TRUE1,
        ),
    ];
    let mut most_exp = 0;
    let mut flops = Vec::new();
    for (name, robot, human, w) in cases {
        let n = scenario1(robot, human, w);
        assert_eq!(n.sincos, sincos, "{name}: sincos per step");
        assert!(n.exp <= exp_max, "{name}: {} exp > {exp_max}", n.exp);
        most_exp = most_exp.max(n.exp);
        flops.push(n.flops());
        println!("scenario 1 {name}: {n:?}, {} float ops", n.flops());
    }
    assert!(
        most_exp > exp_max / 4,
        "an adversarial case drives exp near its bound: {most_exp}"
    );
    let (lo, hi) = (
        flops.iter().min().copied().unwrap_or(0),
        flops.iter().max().copied().unwrap_or(0),
    );
    // The float work varies only through the bounded exp branches: within 40 %.
    assert!(hi as f64 <= 1.4 * lo as f64, "float ops from {lo} to {hi}");
    assert!(
        hi <= FLOPS_BOUND_S1,
        "float ops {hi} above the stated bound {FLOPS_BOUND_S1}"
    );
}

/// The float-operation bounds stated in mpc-core's crate docs: the count with no `exp`
/// branch taken plus 30 operations for each `exp` the bound allows (an active bump or
/// edge step costs about 25 more operations than an inactive one).
const FLOPS_BOUND_S1: u64 = 240_000;
const FLOPS_BOUND_S3: u64 = 290_000;

#[test]
fn scenario_three_work_is_the_same_for_every_input() {
    let (sincos, exp_max) = stated(2);
    for (name, robot, human) in [
        ("nominal", [0.0, -0.9, 1.0, H], [0.0, -0.7, 0.8, H]),
        (
            "tailgating between the lanes",
            [0.0, -0.75, 1.0, H],
            [0.0, -0.7, 0.8, H],
        ),
        ("off road", [0.2, -0.7, 1.5, 1.2], [0.19, -0.7, 0.8, H]),
    ] {
        let n = scenario3(robot, human);
        assert_eq!(n.sincos, sincos, "{name}");
        assert!(n.exp <= exp_max, "{name}: {} exp > {exp_max}", n.exp);
        assert!(
            n.flops() <= FLOPS_BOUND_S3,
            "{name}: {} float ops",
            n.flops()
        );
        println!("scenario 3 {name}: {n:?}, {} float ops", n.flops());
    }
}

#[test]
fn a_refused_step_does_less_than_a_planned_one() {
    let n = scenario1([f32::NAN, -0.9, 0.8, H], [0.0, -0.6, 0.5, H], TRUE1);
    assert_eq!(n.sincos, 0);
    assert_eq!(n.exp, 0);
}
