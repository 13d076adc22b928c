//! Tests of the planner: exact gradients against finite differences, the paper's
//! behaviour, bad input, and determinism.

use super::*;
use crate::math::{Libm, Libm64};
use crate::mpc::Config;
use crate::terminal_cost::NoTerminal;
use core::f64::consts::FRAC_PI_2;

/// A small deterministic generator (xorshift64*), enough to spread test points.
struct Gen(u64);

impl Gen {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let x = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        (x >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

const HYP_A: [Control<f64>; 4] = [
    Control::new(0.0, 0.0),
    Control::new(0.7, 2.7),
    Control::new(0.0, 0.0),
    Control::new(0.0, -2.7),
];
const HYP_B: [Control<f64>; 4] = [
    Control::new(0.0, 0.0),
    Control::new(0.7, -2.7),
    Control::new(0.0, 0.0),
    Control::new(0.0, 2.7),
];

fn scenario1_weights() -> Weights<3, f64> {
    Weights::new(5.0, [0.0, 0.0, 0.0], 6.0, 50.0, 50.0)
}

fn scenario3_weights() -> Weights<2, f64> {
    Weights::new(3.0, [0.0, 0.0], 2.0, 10.0, 10.0)
}

/// Central differences of the f64 cost along each control component.
fn central_differences<const L: usize, const N: usize, T: TerminalCost<f64, State<f64>>>(
    planner: &mut Planner<5, L, N, Libm64>,
    obs: &Observation<'_, N, f64>,
    w: &Weights<L, f64>,
    terminal: &T,
    plan: &[Control<f64>; 5],
) -> [Control<f64>; 5] {
    let h = 1e-6;
    let mut out = [Control::zero(); 5];
    for i in 0..5 {
        for comp in 0..2 {
            let mut cost = |delta: f64| {
                let mut p = *plan;
                if let Some(u) = p.get_mut(i) {
                    if comp == 0 {
                        u.acc += delta;
                    } else {
                        u.steer += delta;
                    }
                }
                planner
                    .observed_cost_and_gradient(obs, w, terminal, &p)
                    .map(|r| r.0)
                    .unwrap_or(f64::NAN)
            };
            let d = (cost(h) - cost(-h)) / (2.0 * h);
            if let Some(slot) = out.get_mut(i) {
                if comp == 0 {
                    slot.acc = d;
                } else {
                    slot.steer = d;
                }
            }
        }
    }
    out
}

/// Whether any control component lies within `margin` of a clamp bound (where the
/// derivative jumps and differences straddle the kink).
fn near_clamp(plan: &[Control<f64>; 5], margin: f64) -> bool {
    plan.iter().any(|u| {
        (u.acc - -8.0).abs() < margin
            || (u.acc - 4.0).abs() < margin
            || (u.steer.abs() - 4.0).abs() < margin
    })
}

fn random_plan(g: &mut Gen) -> [Control<f64>; 5] {
    core::array::from_fn(|_| Control::new(g.range(-10.0, 6.0), g.range(-5.0, 5.0)))
}

struct Tally {
    cases: usize,
    collision_active: usize,
    fence_active: usize,
    clamped: usize,
    worst_f64: f64,
    worst_f32: f64,
}

/// Compares the exact gradient (f64 and f32) with f64 central differences at `cases`
/// random points of a scenario-1 world (three lanes, one car in collision range).
fn check_three_lanes(cases: usize, seed: u64) -> Tally {
    let mut g = Gen(seed);
    let model = Model::paper(1.0).cast::<f64>();
    let mut p64 = Planner::<5, 3, 1, Libm64>::new(model, Driving::paper(), Config::paper().cast());
    let mut p32 =
        Planner::<5, 3, 1, Libm>::new(Model::paper(1.0), Driving::paper(), Config::paper());
    let w = scenario1_weights();
    let mut tally = Tally {
        cases: 0,
        collision_active: 0,
        fence_active: 0,
        clamped: 0,
        worst_f64: 0.0,
        worst_f32: 0.0,
    };
    while tally.cases < cases {
        let robot = State::new(
            g.range(-0.22, 0.22),
            g.range(-1.0, -0.5),
            g.range(0.2, 1.4),
            FRAC_PI_2 + g.range(-0.6, 0.6),
        );
        let human = State::new(g.range(-0.1, 0.1), g.range(-0.8, -0.4), 0.5, FRAC_PI_2);
        let plan = random_plan(&mut g);
        if near_clamp(&plan, 1e-3) {
            continue;
        }
        let obs = Observation {
            t: 0,
            robot,
            others: [Agent::constant_velocity(human)],
        };
        let (_, grad) = p64
            .observed_cost_and_gradient(&obs, &w, &NoTerminal, &plan)
            .unwrap_or((f64::NAN, [Control::zero(); 5]));
        let fd = central_differences(&mut p64, &obs, &w, &NoTerminal, &plan);
        // What was active along this prediction.
        let xs = predicted(&model, &robot, &plan);
        let hum = predicted(&model, &human, &[Control::zero(); 5]);
        if xs
            .iter()
            .zip(hum.iter())
            .any(|(x, o)| (x.px - o.px).abs() < 0.08 && (x.py - o.py).abs() < 0.15)
        {
            tally.collision_active += 1;
        }
        if xs.iter().any(|x| x.px.abs() > 0.1) {
            tally.fence_active += 1;
        }
        if plan
            .iter()
            .any(|u| u.acc < -8.0 || u.acc > 4.0 || u.steer.abs() > 4.0)
        {
            tally.clamped += 1;
        }
        let obs32 = Observation {
            t: 0,
            robot: robot.cast::<f32>(),
            others: [Agent::constant_velocity(human.cast::<f32>())],
        };
        let plan32: [Control<f32>; 5] = core::array::from_fn(|i| plan[i].cast());
        let (_, grad32) = p32
            .observed_cost_and_gradient(&obs32, &w.cast(), &NoTerminal, &plan32)
            .unwrap_or((f32::NAN, [Control::zero(); 5]));
        for i in 0..5 {
            for (a, b, c) in [
                (grad[i].acc, fd[i].acc, f64::from(grad32[i].acc)),
                (grad[i].steer, fd[i].steer, f64::from(grad32[i].steer)),
            ] {
                let scale = 1.0 + b.abs();
                tally.worst_f64 = tally.worst_f64.max((a - b).abs() / scale);
                tally.worst_f32 = tally.worst_f32.max((c - b).abs() / scale);
            }
        }
        tally.cases += 1;
    }
    tally
}

fn predicted(model: &Model<f64>, x0: &State<f64>, plan: &[Control<f64>; 5]) -> [State<f64>; 5] {
    let mut x = *x0;
    core::array::from_fn(|i| {
        x = model.car_step::<Libm64>(&x, &plan[i], model.friction, true);
        x
    })
}

/// The error bounds, relative to `1 + |finite difference|`: the f64 adjoint agrees with
/// f64 central differences (step 1e-6) to 1e-8 (measured: 8e-10); the shipped f32
/// gradient to 1e-4 (measured: 5e-6).
const BOUND_F64: f64 = 1e-8;
const BOUND_F32: f64 = 1e-4;

#[test]
fn gradient_matches_finite_differences_three_lanes() {
    let t = check_three_lanes(400, 0x5eed_0001);
    assert!(t.worst_f64 < BOUND_F64, "f64 adjoint error {}", t.worst_f64);
    assert!(t.worst_f32 < BOUND_F32, "f32 adjoint error {}", t.worst_f32);
    // The random cases reach every kind of activity the gradient must handle.
    assert!(
        t.collision_active > 40,
        "collision active in {}",
        t.collision_active
    );
    assert!(
        t.fence_active > 40,
        "road edge active in {}",
        t.fence_active
    );
    assert!(t.clamped > 40, "controls clamped in {}", t.clamped);
    std::println!(
        "three lanes: {} cases, collision {}, edge {}, clamped {}, worst f64 {:e}, worst f32 {:e}",
        t.cases,
        t.collision_active,
        t.fence_active,
        t.clamped,
        t.worst_f64,
        t.worst_f32
    );
}

#[test]
fn gradient_matches_finite_differences_hypotheses_and_terminal() {
    use crate::terminal::{Axis, GridTable};
    let mut g = Gen(0x5eed_0003);
    let model = Model::paper(1.2).cast::<f64>();
    // A smooth-valued table to exercise the terminal gradient (away from cell edges the
    // interpolant is smooth; differences that straddle a cell edge are skipped).
    let mut values = [[[[0.0f64; 4]; 6]; 5]; 1];
    for (i, plane) in values[0].iter_mut().enumerate() {
        for (j, row) in plane.iter_mut().enumerate() {
            for (k, q) in row.iter_mut().enumerate() {
                *q = ((i * 7 + j * 3 + k * 5) % 11) as f64 * 0.01;
            }
        }
    }
    let table = GridTable::new(
        Axis {
            min: -0.2,
            max: 0.2,
        },
        Axis {
            min: -1.0,
            max: 0.0,
        },
        Axis { min: 0.0, max: 2.0 },
        0,
        &values,
    );
    let w = scenario3_weights();
    let mut worst: f64 = 0.0;
    let mut cases = 0;
    for combine in [Combine::Max, Combine::Expectation] {
        let config = Config::paper().cast::<f64>();
        let cost = Driving::new(combine, PlanIndexing::FromStart);
        let mut p = Planner::<5, 2, 2, Libm64>::new(model, cost, config);
        let mut n = 0;
        while n < 150 {
            let robot = State::new(
                g.range(-0.15, 0.15),
                g.range(-1.0, -0.75),
                g.range(0.6, 1.4),
                FRAC_PI_2 + g.range(-0.4, 0.4),
            );
            let human = State::new(0.0, -0.7, 0.8, FRAC_PI_2);
            let plan = random_plan(&mut g);
            if near_clamp(&plan, 1e-3) {
                continue;
            }
            let obs = Observation {
                t: 0,
                robot,
                others: [
                    Agent {
                        state: human,
                        plan: &HYP_A,
                        probability: 0.5,
                    },
                    Agent {
                        state: human,
                        plan: &HYP_B,
                        probability: 0.5,
                    },
                ],
            };
            let xs = predicted(&model, &robot, &plan);
            let last = xs[4];
            // Skip where the difference step would cross a cell edge of the table.
            let cell = |x: f64, lo: f64, hi: f64, n: usize| {
                let u = (x - lo) / (hi - lo) * (n - 1) as f64;
                (u - u.round()).abs() < 1e-4
            };
            if cell(last.px, -0.2, 0.2, 5)
                || cell(last.py, -1.0, 0.0, 6)
                || cell(last.v, 0.0, 2.0, 4)
            {
                continue;
            }
            let (_, grad) = p
                .observed_cost_and_gradient(&obs, &w, &table, &plan)
                .unwrap_or((f64::NAN, [Control::zero(); 5]));
            let fd = central_differences(&mut p, &obs, &w, &table, &plan);
            for i in 0..5 {
                for (a, b) in [(grad[i].acc, fd[i].acc), (grad[i].steer, fd[i].steer)] {
                    worst = worst.max((a - b).abs() / (1.0 + b.abs()));
                }
            }
            n += 1;
            cases += 1;
        }
    }
    assert_eq!(cases, 300);
    assert!(
        worst < BOUND_F64,
        "f64 adjoint error with hypotheses and terminal: {worst}"
    );
}

fn scenario1_obs(robot: State<f32>) -> Observation<'static, 1, f32> {
    Observation {
        t: 0,
        robot,
        others: [Agent::constant_velocity(State::new(
            0.0,
            -0.6,
            0.5,
            core::f32::consts::FRAC_PI_2,
        ))],
    }
}

fn nominal1() -> State<f32> {
    State::new(0.0, -0.9, 0.8, core::f32::consts::FRAC_PI_2)
}

fn w1() -> Weights<3> {
    Weights::new(5.0, [0.0, 0.0, 0.0], 6.0, 50.0, 50.0)
}

#[test]
fn each_bad_input_gets_its_error_and_the_safe_control() {
    let safe = crate::safe_control::<f32>();
    assert!(safe.is_finite() && safe.acc >= -8.0 && safe.acc <= 4.0);
    let model = Model::paper(1.0);
    let mut p = Planner::<5, 3, 1, Libm>::new(model, Driving::paper(), Config::paper());
    let check = |r: Result<Control, Fault<Control>>, e: Error| {
        assert_eq!(
            r,
            Err(Fault {
                error: e,
                control: safe
            }),
            "{e}"
        );
    };
    for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        for k in 0..4 {
            let mut a = nominal1().to_array();
            a[k] = bad;
            check(
                p.step(&scenario1_obs(State::from_array(a)), &w1()),
                Error::NonFiniteState,
            );
        }
        let mut obs = scenario1_obs(nominal1());
        obs.others[0].state.py = bad;
        check(p.step(&obs, &w1()), Error::NonFiniteAgent);
        let mut w = w1();
        w.collision = bad;
        check(
            p.step(&scenario1_obs(nominal1()), &w),
            Error::NonFiniteWeights,
        );
        let mut c = Config::paper();
        c.learning_rate = bad;
        p.set_config(c);
        check(
            p.step(&scenario1_obs(nominal1()), &w1()),
            Error::InvalidLearningRate,
        );
        let mut c = Config::paper();
        c.inits[1].steer = bad;
        p.set_config(c);
        check(
            p.step(&scenario1_obs(nominal1()), &w1()),
            Error::NonFiniteInitialization,
        );
        let plan = [Control::new(0.0, bad)];
        let mut obs = scenario1_obs(nominal1());
        obs.others[0].plan = &plan;
        p.set_config(Config::paper());
        check(p.step(&obs, &w1()), Error::NonFiniteAgentPlan);
        let mut obs = scenario1_obs(nominal1());
        obs.others[0].probability = bad;
        check(p.step(&obs, &w1()), Error::InvalidProbability);
    }
    check(
        p.step(&scenario1_obs(nominal1()), &Weights::zero()),
        Error::ZeroWeights,
    );
    let mut c = Config::paper();
    c.iterations = 0;
    p.set_config(c);
    check(
        p.step(&scenario1_obs(nominal1()), &w1()),
        Error::ZeroIterations,
    );
    let mut c = Config::paper();
    c.learning_rate = 0.0;
    p.set_config(c);
    check(
        p.step(&scenario1_obs(nominal1()), &w1()),
        Error::InvalidLearningRate,
    );
    let mut c = Config::paper();
    c.inits.clear();
    p.set_config(c);
    check(
        p.step(&scenario1_obs(nominal1()), &w1()),
        Error::NoInitializations,
    );
    let mut obs = scenario1_obs(nominal1());
    obs.others[0].probability = 1.5;
    p.set_config(Config::paper());
    check(p.step(&obs, &w1()), Error::InvalidProbability);
    let mut bad_model = model;
    bad_model.dt = -0.1;
    let mut q = Planner::<5, 3, 1, Libm>::new(bad_model, Driving::paper(), Config::paper());
    check(
        q.step(&scenario1_obs(nominal1()), &w1()),
        Error::InvalidModel,
    );
    // After all that the planner still works.
    assert!(p.step(&scenario1_obs(nominal1()), &w1()).is_ok());
}

#[test]
fn extreme_finite_input_fails_safely() {
    let mut p = Planner::<5, 3, 1, Libm>::new(Model::paper(1.0), Driving::paper(), Config::paper());
    // A speed so large that v^2 overflows in the prediction.
    let r = p.step(&scenario1_obs(State::new(0.0, 0.0, -3.0e30, 1.0)), &w1());
    match r {
        Ok(u) => assert!(u.is_finite() && u.acc >= -8.0 && u.acc <= 4.0),
        Err(f) => assert_eq!(f.error, Error::NumericalFailure),
    }
    // A heading far beyond 2 pi plans like its wrapped twin.
    let wrapped = p.step(&scenario1_obs(nominal1()), &w1());
    let far = State::new(
        0.0,
        -0.9,
        0.8,
        core::f32::consts::FRAC_PI_2 + 2.0e4 * core::f32::consts::TAU,
    );
    let r = p.step(&scenario1_obs(far), &w1());
    let (Ok(a), Ok(b)) = (wrapped, r) else {
        panic!("both plan: {wrapped:?} {r:?}");
    };
    assert!((a.acc - b.acc).abs() < 0.05 && (a.steer - b.steer).abs() < 0.05);
}

#[test]
fn returned_controls_are_inside_the_limits() {
    let mut p = Planner::<5, 3, 1, Libm>::new(Model::paper(1.0), Driving::paper(), Config::paper());
    let mut g = Gen(7);
    for _ in 0..50 {
        let x = State::new(
            g.range(-0.3, 0.3) as f32,
            g.range(-1.0, 0.0) as f32,
            g.range(-1.0, 3.0) as f32,
            g.range(-4.0, 4.0) as f32,
        );
        let mut w = w1();
        w.speed = g.range(-5.0, 5.0) as f32;
        w.lanes[0] = g.range(-50.0, 50.0) as f32;
        let u = p.step(&scenario1_obs(x), &w);
        let Ok(u) = u else { continue };
        assert!(
            u.acc >= -8.0 && u.acc <= 4.0 && u.steer.abs() <= 4.0,
            "{u:?}"
        );
    }
}

#[test]
fn paper_scenario_one_behaviour() {
    // True weights keep the centre lane; the authors' surrogate steers right at once.
    let mut p = Planner::<5, 3, 1, Libm>::new(Model::paper(1.0), Driving::paper(), Config::paper());
    let u = p.step(&scenario1_obs(nominal1()), &w1());
    assert!(matches!(u, Ok(u) if u.steer.abs() < 1e-3), "{u:?}");
    let surrogate = Weights::new(0.2196, [0.0118, -0.3438, 0.0469], 0.0636, 0.5414, 0.7308);
    let u = p.step(&scenario1_obs(nominal1()), &surrogate);
    assert!(matches!(u, Ok(u) if u.steer < -0.5), "{u:?}");
    assert_eq!(
        p.info().map(|i| i.init),
        Some(1),
        "the steer-right start wins"
    );
}

#[test]
fn steps_are_deterministic_and_stateless_without_warm_start() {
    let mut a = Planner::<5, 3, 1, Libm>::new(Model::paper(1.0), Driving::paper(), Config::paper());
    let mut b = a.clone();
    let first = a.step(&scenario1_obs(nominal1()), &w1());
    let other = a.step(&scenario1_obs(State::new(0.05, -0.8, 1.0, 1.4)), &w1());
    let again = a.step(&scenario1_obs(nominal1()), &w1());
    assert_eq!(first, again, "no hidden state between steps");
    assert_ne!(first, other);
    assert_eq!(first, b.step(&scenario1_obs(nominal1()), &w1()));
}

#[test]
fn warm_start_adds_one_initialization() {
    let mut c = Config::paper();
    c.warm_start = true;
    let mut p = Planner::<5, 3, 1, Libm>::new(Model::paper(1.0), Driving::paper(), c);
    assert!(p.step(&scenario1_obs(nominal1()), &w1()).is_ok());
    let best = *p.best_plan();
    assert_eq!(crate::mpc::shifted(&best)[0], best[1]);
    assert_eq!(crate::mpc::shifted(&best)[4], best[4]);
    // The warm start from the previous plan can only lower the predicted cost.
    let mut plain =
        Planner::<5, 3, 1, Libm>::new(Model::paper(1.0), Driving::paper(), Config::paper());
    let obs = scenario1_obs(State::new(0.0, -0.82, 0.8, core::f32::consts::FRAC_PI_2));
    assert!(p.step(&obs, &w1()).is_ok() && plain.step(&obs, &w1()).is_ok());
    let (Some(warm), Some(cold)) = (p.info(), plain.info()) else {
        panic!("both planned");
    };
    assert!(warm.cost <= cold.cost);
    // Warm start alone (no fixed inits) is refused on the first step, then works.
    let mut c = Config::paper();
    c.inits.clear();
    c.warm_start = true;
    let mut only = Planner::<5, 3, 1, Libm>::new(Model::paper(1.0), Driving::paper(), c);
    assert_eq!(
        only.step(&obs, &w1()).map_err(|f| f.error),
        Err(Error::NoInitializations)
    );
}

#[test]
fn plan_indexing_reads_the_right_entries() {
    let model = Model::paper(1.2);
    let w = Weights::<2>::new(3.0, [0.0, 0.0], 2.0, 10.0, 10.0);
    let plan_a: [Control; 4] = core::array::from_fn(|i| HYP_A[i].cast());
    let human = State::new(0.0, -0.7, 0.8, core::f32::consts::FRAC_PI_2);
    let obs = |t| Observation {
        t,
        robot: State::new(0.0, -0.9, 1.0, core::f32::consts::FRAC_PI_2),
        others: [Agent {
            state: human,
            plan: &plan_a,
            probability: 1.0,
        }],
    };
    let mut quirk = Planner::<5, 2, 1, Libm>::new(model, Driving::paper(), Config::paper());
    let now = Driving::new(Combine::Max, PlanIndexing::FromNow);
    let mut correct = Planner::<5, 2, 1, Libm>::new(model, now, Config::paper());
    // At t = 0 both read the same entries.
    assert_eq!(quirk.step(&obs(0), &w), correct.step(&obs(0), &w));
    let _ = quirk.step(&obs(6), &w);
    let _ = correct.step(&obs(6), &w);
    // Past the end of the plan the time-correct prediction is constant velocity.
    let cv = Model::paper(1.2).car_step::<Libm>(&human, &Control::zero(), 0.0, false);
    assert_eq!(correct.stages()[0][0].px, cv.px);
    let turned = Model::paper(1.2).car_step::<Libm>(&human, &plan_a[0], 0.0, false);
    assert_eq!(quirk.stages()[0][0].py, turned.py);
    let second = Model::paper(1.2).car_step::<Libm>(&turned, &plan_a[1], 0.0, false);
    assert_eq!(
        quirk.stages()[1][0].px,
        second.px,
        "the quirk replays the plan's start"
    );
    assert_ne!(correct.stages()[1][0].px, second.px);
}

#[test]
fn planner_is_a_const_static() {
    static PLANNER: Planner<5, 3, 1, Libm> =
        Planner::new(Model::paper(1.0), Driving::paper(), Config::paper());
    let mut p = PLANNER.clone();
    assert!(p.step(&scenario1_obs(nominal1()), &w1()).is_ok());
    assert!(core::mem::size_of::<Planner<5, 3, 1, Libm>>() < 1024);
}

mod seam {
    use super::super::auto::{AutoCar, AutoDriving, AutoPlanner};
    use super::*;
    use crate::autodiff::Auto;
    use crate::check::{check_gradient, Ranges};
    use crate::plant::Plant;
    use crate::{AutoFeatures, SVector};

    fn ranges() -> Ranges<State<f64>, Control<f64>> {
        // Controls well past the clamps (acc in [-8, 4], steer in [-4, 4]).
        Ranges {
            state: (
                State::new(-0.2, -1.0, 0.0, 1.2),
                State::new(0.2, -0.3, 1.4, 1.9),
            ),
            control: (Control::new(-12.0, -6.0), Control::new(8.0, 6.0)),
        }
    }

    fn others() -> [Agent<'static, f64>; 1] {
        [Agent::constant_velocity(State::new(
            0.0, -0.6, 0.5, FRAC_PI_2,
        ))]
    }

    #[test]
    fn gradient_check_passes_on_the_car_both_ways() {
        let model = Model::paper(1.0).cast::<f64>();
        let w = scenario1_weights();
        let mut hand =
            Planner::<5, 3, 1, Libm64>::new(model, Driving::paper(), Config::paper().cast());
        let r = check_gradient(&mut hand, &others(), &w, &ranges(), 300, 7).unwrap();
        assert!(r.max_error < 1e-6, "hand-written: {r:?}");
        assert!(r.compared > 2500 && r.refused == 0, "{r:?}");

        let auto_cost = AutoFeatures(AutoDriving::<3, 1> {
            model,
            driving: Driving::paper(),
        });
        let mut auto: AutoPlanner<5, 3, 1, 7, Libm64> =
            Mpc::new(Auto(AutoCar(model)), auto_cost, Config::paper().cast_to());
        let wv = SVector::<f64, 7>::from_iterator(w.iter());
        let r0 = ranges();
        let sv = |x: State<f64>| SVector::from(x.to_array());
        let cv = |u: Control<f64>| SVector::from([u.acc, u.steer]);
        let auto_ranges = Ranges {
            state: (sv(r0.state.0), sv(r0.state.1)),
            control: (cv(r0.control.0), cv(r0.control.1)),
        };
        let ra = check_gradient(&mut auto, &others(), &wv, &auto_ranges, 300, 7).unwrap();
        assert!(ra.max_error < 1e-6, "automatic: {ra:?}");
        std::eprintln!("gradient check, car: hand-written {r:?}, automatic {ra:?}");
        assert_eq!(ra.compared + ra.kinks, r.compared + r.kinks);
    }

    #[test]
    fn automatic_and_hand_written_gradients_agree() {
        let model = Model::paper(1.0).cast::<f64>();
        let w = scenario1_weights();
        let mut hand =
            Planner::<5, 3, 1, Libm64>::new(model, Driving::paper(), Config::paper().cast());
        let cost = AutoFeatures(AutoDriving::<3, 1> {
            model,
            driving: Driving::paper(),
        });
        let mut auto: AutoPlanner<5, 3, 1, 7, Libm64> =
            Mpc::new(Auto(AutoCar(model)), cost, Config::paper().cast_to());
        let wv = SVector::<f64, 7>::from_iterator(w.iter());
        let mut g = Gen(11);
        let mut worst: f64 = 0.0;
        for _ in 0..200 {
            let x0 = State::new(
                g.range(-0.15, 0.15),
                g.range(-0.8, -0.5),
                g.range(0.2, 1.2),
                g.range(1.3, 1.8),
            );
            let plan = random_plan(&mut g);
            let (c1, g1) = hand
                .cost_and_gradient(&x0, &others(), 0, &w, &NoTerminal, &plan)
                .unwrap();
            let xs = SVector::from(x0.to_array());
            let plan2 = plan.map(|u| SVector::from([u.acc, u.steer]));
            let (c2, g2) = auto
                .cost_and_gradient(&xs, &others(), 0, &wv, &NoTerminal, &plan2)
                .unwrap();
            assert!((c1 - c2).abs() <= 1e-12 * (1.0 + c1.abs()));
            for (a, b) in g1.iter().zip(g2.iter()) {
                worst = worst.max((a.acc - b[0]).abs()).max((a.steer - b[1]).abs());
            }
        }
        assert!(worst < 1e-11, "worst difference {worst:e}");
        std::eprintln!("automatic vs hand-written gradient, car: worst difference {worst:e}");
    }

    #[test]
    fn automatic_derivatives_stay_finite_where_the_road_edge_exp_overflows() {
        // Just past the start of the road-edge step (three lanes: 0.1), `exp` of the
        // step's logistic overflows in f32; dual numbers once turned that into a NaN
        // slope that threw away the winning plan.
        let model = Model::paper(1.0);
        let m64 = model.cast::<f64>();
        let w = scenario1_weights().cast::<f32>();
        let wv = SVector::<f32, 7>::from_iterator(w.iter());
        let h = core::f32::consts::FRAC_PI_2;
        let others = [Agent::constant_velocity(State::new(0.0, -0.6, 0.5, h))];
        let mut hand = Planner::<5, 3, 1, Libm>::new(model, Driving::paper(), Config::paper());
        let cost = AutoFeatures(AutoDriving::<3, 1> {
            model: m64,
            driving: Driving::paper(),
        });
        let mut auto: AutoPlanner<5, 3, 1, 7, Libm> =
            Mpc::new(Auto(AutoCar(m64)), cost, Config::paper().cast_to());
        for k in 1..200 {
            let px = 0.1f32 + k as f32 * 2e-5;
            let x0 = State::new(px, -0.9, 0.8, h);
            let plan = [Control::new(0.1f32, -0.2); 5];
            let (c1, g1) = hand
                .cost_and_gradient(&x0, &others, 0, &w, &NoTerminal, &plan)
                .unwrap();
            let (c2, g2) = auto
                .cost_and_gradient(
                    &SVector::from(x0.to_array()),
                    &others,
                    0,
                    &wv,
                    &NoTerminal,
                    &plan.map(|u| SVector::from([u.acc, u.steer])),
                )
                .unwrap();
            assert!(
                c2.is_finite() && (c1 - c2).abs() <= 1e-5 * (1.0 + c1.abs()),
                "px {px}"
            );
            for (a, b) in g1.iter().zip(g2.iter()) {
                assert!(b[0].is_finite() && b[1].is_finite(), "px {px}: {b:?}");
                assert!(
                    (a.acc - b[0]).abs() < 1e-4 && (a.steer - b[1]).abs() < 1e-4,
                    "px {px}"
                );
            }
        }
    }

    /// The car's pull-back with the steering derivative off by 10 %.
    #[derive(Clone, Copy, Debug)]
    struct Wrong(Model<f64>);

    impl Plant<f64> for Wrong {
        type State = State<f64>;
        type Control = Control<f64>;
        type Cache = (f64, f64);
        type Tape = super::super::Tape<f64>;
        const TAPE: Self::Tape = <Model<f64> as Plant<f64>>::TAPE;
        fn validate(&self) -> Result<(), Error> {
            self.0.validate()
        }
        fn safe_control(&self) -> Control<f64> {
            self.0.safe_control()
        }
        fn limit(&self, u: &Control<f64>) -> Control<f64> {
            self.0.limit(u)
        }
        fn cache<M: Math<R = f64>>(&self, x: &State<f64>) -> (f64, f64) {
            self.0.cache::<M>(x)
        }
        fn step<M: Math<R = f64>>(
            &self,
            x: &State<f64>,
            c: &(f64, f64),
            u: &Control<f64>,
        ) -> (State<f64>, Self::Tape) {
            self.0.step::<M>(x, c, u)
        }
        fn vjp(&self, t: &Self::Tape, l: &State<f64>) -> (State<f64>, Control<f64>) {
            let (b, mut d) = self.0.vjp(t, l);
            d.steer *= 1.1;
            (b, d)
        }
    }

    impl Cost<f64, Wrong> for Driving<3, 1> {
        type Features = Weights<3, f64>;
        type Context<'a> = [Agent<'a, f64>; 1];
        type Stage = [AgentPosition<f64>; 1];
        type Params = FeatureParams<3, f64>;
        const STAGE: Self::Stage = <Driving<3, 1> as Cost<f64, Model<f64>>>::STAGE;
        const USES_CONTROL: bool = false;
        fn feature_name(&self, i: usize) -> &'static str {
            feature_name(3, i)
        }
        fn params(&self, p: &Wrong) -> Self::Params {
            FeatureParams::new(&p.0)
        }
        fn prepare<M: Math<R = f64>>(
            &self,
            p: &Wrong,
            c: &[Agent<'_, f64>; 1],
            t: u32,
            s: &mut [Self::Stage],
        ) -> Result<(), Error> {
            <Self as Cost<f64, Model<f64>>>::prepare::<M>(self, &p.0, c, t, s)
        }
        fn eval<M: Math<R = f64>, const COST: bool>(
            &self,
            pa: &Self::Params,
            st: &Self::Stage,
            x: &State<f64>,
            c: &(f64, f64),
            u: &Control<f64>,
            w: &Self::Features,
        ) -> crate::StageEval<f64, State<f64>, Control<f64>> {
            <Self as Cost<f64, Model<f64>>>::eval::<M, COST>(self, pa, st, x, c, u, w)
        }
        fn values<M: Math<R = f64>>(
            &self,
            pa: &Self::Params,
            st: &Self::Stage,
            x: &State<f64>,
            u: &Control<f64>,
        ) -> Self::Features {
            <Self as Cost<f64, Model<f64>>>::values::<M>(self, pa, st, x, u)
        }
    }

    #[test]
    fn gradient_check_catches_a_wrong_derivative() {
        let model = Model::paper(1.0).cast::<f64>();
        let mut p: Mpc<Wrong, Driving<3, 1>, 5, Libm64> =
            Mpc::new(Wrong(model), Driving::paper(), Config::paper().cast());
        let r = check_gradient(&mut p, &others(), &scenario1_weights(), &ranges(), 50, 3).unwrap();
        assert!(r.max_error > 1e-3, "a 10 % error must show: {r:?}");
    }
}
