//! The controller survives any input: property tests over arbitrary `f32` bit patterns
//! for every state component, the other cars, the weights and the configuration.
//! Every case returns either a finite control inside the limits or an error with the
//! documented safe control; nothing panics.

use mpc_core::{
    safe_control, Agent, Combine, Config, Control, Driving, Fast, Fault, Libm, Math, Mixed, Model,
    Observation, PlanIndexing, Planner, State, Weights,
};
use proptest::prelude::*;

/// Any `f32`: uniformly random bits half the time, otherwise a value from the corners
/// (NaN, infinities, huge, subnormal, zero, negative, headings far beyond 2 pi) or an
/// ordinary value of the driving model.
fn any_f32() -> impl Strategy<Value = f32> {
    prop_oneof![
        4 => any::<u32>().prop_map(f32::from_bits),
        2 => prop::sample::select(vec![
            f32::NAN, -f32::NAN, f32::INFINITY, f32::NEG_INFINITY, f32::MAX, f32::MIN,
            f32::MIN_POSITIVE, 1.0e-45, -1.0e-45, 0.0, -0.0, 1.0e30, -1.0e30, 1.0e6,
            -3.0, 100.0, 1.0e4 * core::f32::consts::TAU, 0.1, -0.1, 0.15, 0.08,
        ]),
        4 => -2.0f32..2.0,
    ]
}

fn any_state() -> impl Strategy<Value = State> {
    prop::array::uniform4(any_f32()).prop_map(State::from_array)
}

/// How many steps planned (rather than refused), to show the cases reach the planner.
static PLANNED: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
/// How many steps were refused.
static REFUSED: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

fn check(r: Result<Control, Fault<Control>>, model: &Model) -> Result<(), TestCaseError> {
    use std::sync::atomic::Ordering::Relaxed;
    if r.is_ok() {
        PLANNED.fetch_add(1, Relaxed);
    } else {
        REFUSED.fetch_add(1, Relaxed);
    }
    match r {
        Ok(u) => {
            prop_assert!(u.acc.is_finite() && u.steer.is_finite(), "{u:?}");
            prop_assert!(u.acc >= model.acc_min && u.acc <= model.acc_max, "{u:?}");
            prop_assert!(u.steer.abs() <= model.steer_max, "{u:?}");
        }
        Err(f) => prop_assert_eq!(f.control, safe_control::<f32>(), "{}", f),
    }
    Ok(())
}

fn config(
    iterations: u32,
    lr: f32,
    inits: Vec<[f32; 2]>,
    warm: bool,
    expectation: bool,
    from_now: bool,
) -> (Config<f32, Control>, Driving<3, 1>) {
    let mut c = Config::paper();
    c.iterations = iterations;
    c.learning_rate = lr;
    c.inits.clear();
    for u in inits {
        let _ = c.inits.push(Control::new(u[0], u[1]));
    }
    c.warm_start = warm;
    let collision = if expectation {
        Combine::Expectation
    } else {
        Combine::Max
    };
    let plan_indexing = if from_now {
        PlanIndexing::FromNow
    } else {
        PlanIndexing::FromStart
    };
    (c, Driving::new(collision, plan_indexing))
}

fn step3<M: Math<R = f32>>(
    (config, driving): (Config<f32, Control>, Driving<3, 1>),
    robot: State,
    human: State,
    w: Weights<3>,
    plan: &[Control],
    p: f32,
    t: u32,
) -> Result<(), TestCaseError> {
    let model = Model::paper(1.0);
    let mut planner = Planner::<5, 3, 1, M>::new(model, driving, config);
    let obs = Observation {
        t,
        robot,
        others: [Agent {
            state: human,
            plan,
            probability: p,
        }],
    };
    // Twice: the second step also exercises the warm start from the first's plan.
    check(planner.step(&obs, &w), &model)?;
    check(planner.step(&obs, &w), &model)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1500, ..ProptestConfig::default() })]

    #[test]
    fn any_state_weights_and_config_give_a_finite_control_or_the_safe_one(
        robot in any_state(),
        human in any_state(),
        w in prop::array::uniform7(any_f32()),
        plan in prop::collection::vec(prop::array::uniform2(any_f32()), 0..8),
        p in any_f32(),
        iterations in prop_oneof![Just(0u32), 1u32..12, Just(100)],
        lr in any_f32(),
        inits in prop::collection::vec(prop::array::uniform2(any_f32()), 0..4),
        warm in any::<bool>(),
        expectation in any::<bool>(),
        from_now in any::<bool>(),
        t in any::<u32>(),
        math in 0u8..3,
    ) {
        let plan: Vec<Control> = plan.iter().map(|u| Control::new(u[0], u[1])).collect();
        let w = Weights::<3>::from_slice(&w).map_err(|e| TestCaseError::fail(e.to_string()))?;
        let c = config(iterations, lr, inits, warm, expectation, from_now);
        match math {
            0 => step3::<Libm>(c, robot, human, w, &plan, p, t)?,
            1 => step3::<Mixed>(c, robot, human, w, &plan, p, t)?,
            _ => step3::<Fast>(c, robot, human, w, &plan, p, t)?,
        }
    }

    #[test]
    fn ordinary_configs_with_wild_states_never_fail_silently(
        robot in any_state(),
        hyp_a in any_state(),
        hyp_b in any_state(),
        pa in 0.0f32..=1.0,
    ) {
        // Two lanes, two hypotheses, the paper's planner: a NaN never leaks out.
        let model = Model::paper(1.2);
        let mut planner = Planner::<5, 2, 2, Libm>::new(model, Driving::paper(), Config::paper());
        let a = [Control::new(0.0, 0.0), Control::new(0.7, 2.7)];
        let obs = Observation {
            t: 0,
            robot,
            others: [
                Agent { state: hyp_a, plan: &a, probability: pa },
                Agent { state: hyp_b, plan: &[], probability: 1.0 - pa },
            ],
        };
        let w = Weights::<2>::new(3.0, [0.0, 0.0], 2.0, 10.0, 10.0);
        check(planner.step(&obs, &w), &model)?;
    }
}

#[test]
fn the_generated_cases_reach_the_planner() {
    use std::sync::atomic::Ordering::Relaxed;
    // Run the properties here too (in this test's thread) and count the outcomes.
    any_state_weights_and_config_give_a_finite_control_or_the_safe_one();
    ordinary_configs_with_wild_states_never_fail_silently();
    let (planned, refused) = (PLANNED.load(Relaxed), REFUSED.load(Relaxed));
    println!("planned {planned}, refused {refused}");
    assert!(planned > 500, "only {planned} steps planned");
    assert!(refused > 500, "only {refused} steps refused");
}
