//! The C program `tests/c/test_step.c`, linked against the static library, gets the same
//! controls as `mpc-core` run from Rust, bit for bit, and the error codes it should.
//!
//! How the C program is built and run: `tests/support/mod.rs`.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use core::f32::consts::FRAC_PI_2;
use mpc_core::{
    Agent, Config, Control, Driving, Error, FeatureVec, Libm, Model, Observation, Planner, State,
};
mod support;

use mpc_ffi::*;
use std::sync::OnceLock;
use support::manifest_dir;

const W1: [f32; 7] = [5.0, 0.0, 0.0, 0.0, 6.0, 50.0, 50.0];
const W3: [f32; 6] = [3.0, 0.0, 0.0, 2.0, 10.0, 10.0];
const PLAN_A: [Control; 4] = [
    Control::new(0.0, 0.0),
    Control::new(0.7, 2.7),
    Control::new(0.0, 0.0),
    Control::new(0.0, -2.7),
];
const PLAN_B: [Control; 4] = [
    Control::new(0.0, 0.0),
    Control::new(0.7, -2.7),
    Control::new(0.0, 0.0),
    Control::new(0.0, 2.7),
];

/// Builds and runs the C program once; its stdout.
fn c_output() -> &'static str {
    static OUTPUT: OnceLock<String> = OnceLock::new();
    OUTPUT.get_or_init(|| {
        let lib = support::static_library(&["--lib"], "mpc_ffi");
        support::build_and_run(
            &manifest_dir().join("tests/c/test_step.c"),
            &[manifest_dir().join("include")],
            &lib,
            &support::tmp_dir("mpc-ffi-c"),
            "test_step",
        )
    })
}

/// The C program's lines that start with `prefix `.
fn lines(prefix: &str) -> Vec<&'static str> {
    support::lines_of(c_output(), prefix)
}

fn step_line(run: &str, t: u32, status: i32, u: Control) -> String {
    format!(
        "{run} {t} {status} {:08x} {:08x}",
        u.acc.to_bits(),
        u.steer.to_bits()
    )
}

/// The control (or the fault's safe control) and status of a step, as the C side
/// reports it.
fn outcome(r: Result<Control, mpc_core::Fault<Control>>) -> (i32, Control) {
    match r {
        Ok(u) => (OCD_OK, u),
        Err(f) => (status_of(f.error), f.control),
    }
}

#[test]
fn scenario1_closed_loop_matches_rust_bit_for_bit() {
    let model = Model::paper(1.0);
    let mut planner = Planner::<5, 3, 1, Libm>::new(model, Driving::paper(), Config::paper());
    let w = FeatureVec::<3>::from_slice(&W1).unwrap();
    let mut robot = State::new(0.0, -0.9, 0.8, FRAC_PI_2);
    let mut human = State::new(0.0, -0.6, 0.5, FRAC_PI_2);
    let mut expected = Vec::new();
    for t in 0..15 {
        let obs = Observation {
            t,
            robot,
            others: [Agent::constant_velocity(human)],
        };
        let (status, u) = outcome(planner.step(&obs, &w));
        assert_eq!(status, OCD_OK);
        expected.push(step_line("l3n1", t, status, u));
        robot = model.robot_step::<Libm>(&robot, &u);
        human = model.car_step::<Libm>(&human, &Control::zero(), 0.0, true);
    }
    assert_eq!(lines("l3n1"), expected);
    // The robot does something over the run, so the comparison means something.
    assert!(expected.windows(2).any(|p| p[0] != p[1]));
}

#[test]
fn scenario3_hypotheses_with_plans_match_rust_bit_for_bit() {
    let model = Model::paper(1.2);
    let mut planner = Planner::<5, 2, 2, Libm>::new(model, Driving::paper(), Config::paper());
    let w = FeatureVec::<2>::from_slice(&W3).unwrap();
    let mut robot = State::new(0.0, -0.9, 1.0, FRAC_PI_2);
    let mut a = State::new(0.0, -0.7, 0.8, FRAC_PI_2);
    let mut b = a;
    let mut expected = Vec::new();
    for t in 0..20u32 {
        if t == 3 {
            b = State::new(10.0, 0.0, 0.0, 0.0);
        }
        let before = t < 3;
        let others = [
            Agent {
                state: a,
                plan: &PLAN_A,
                probability: if before { 0.5 } else { 1.0 },
            },
            Agent {
                state: b,
                plan: if before { &PLAN_B } else { &[] },
                probability: if before { 0.5 } else { 0.0 },
            },
        ];
        let obs = Observation { t, robot, others };
        let (status, u) = outcome(planner.step(&obs, &w));
        assert_eq!(status, OCD_OK);
        expected.push(step_line("l2n2", t, status, u));
        let i = t as usize;
        robot = model.robot_step::<Libm>(&robot, &u);
        let ua = PLAN_A.get(i).copied().unwrap_or_default();
        a = model.car_step::<Libm>(&a, &ua, 0.2, true);
        if let Some(ub) = PLAN_B.get(i).filter(|_| before) {
            b = model.car_step::<Libm>(&b, ub, 0.2, true);
        }
    }
    assert_eq!(lines("l2n2"), expected);
}

#[test]
fn error_paths_from_c_give_their_codes_and_the_safe_control() {
    let safe = mpc_core::safe_control::<f32>();
    let model = Model::paper(1.0);
    let w = FeatureVec::<3>::from_slice(&W1).unwrap();
    let nominal = Observation {
        t: 0,
        robot: State::new(0.0, -0.9, 0.8, FRAC_PI_2),
        others: [Agent::constant_velocity(State::new(
            0.0, -0.6, 0.5, FRAC_PI_2,
        ))],
    };
    // What mpc-core says about the inputs the C program spoils.
    let core = |obs: &Observation<'_, 1>, w: &FeatureVec<3>| {
        outcome(
            Planner::<5, 3, 1, Libm>::new(model, Driving::paper(), Config::paper()).step(obs, w),
        )
    };
    let nan_plan = [Control::zero(), Control::new(f32::NAN, 0.0)];
    let mut nan_state = nominal;
    nan_state.robot.px = f32::NAN;
    let mut inf_agent = nominal;
    inf_agent.others[0].state.v = f32::INFINITY;
    let mut bad_plan = nominal;
    bad_plan.others[0].plan = &nan_plan;
    let mut bad_p = nominal;
    bad_p.others[0].probability = 1.5;
    let mut nan_w = w;
    nan_w.lanes[2] = f32::NAN;
    let wrong_count = FeatureVec::<3>::from_slice(&W3).unwrap_err();
    assert_eq!(wrong_count, Error::WrongFeatureCount);
    let l2n2_fits = ocd_l2n2_size() <= core::mem::size_of::<OcdL3n1Storage>();

    let with_control = |status: i32, u: Control| {
        assert_eq!(u, safe, "a failed step gives the safe control");
        format!("{status} {:08x} {:08x}", u.acc.to_bits(), u.steer.to_bits())
    };
    let interface = |status: i32| with_control(status, safe);
    let no_control = |status: i32| format!("{status} - -");
    let cases = [
        ("init_null", no_control(OCD_ERR_NULL_POINTER)),
        ("init_too_small", no_control(OCD_ERR_BUFFER_TOO_SMALL)),
        ("init_misaligned", no_control(OCD_ERR_MISALIGNED)),
        ("init_nan_v_target", no_control(OCD_ERR_INVALID_MODEL)),
        (
            "init_l2n2_too_small",
            no_control(if l2n2_fits {
                OCD_OK
            } else {
                OCD_ERR_BUFFER_TOO_SMALL
            }),
        ),
        ("step_not_initialized", interface(OCD_ERR_NOT_INITIALIZED)),
        ("step_other_shape", interface(OCD_ERR_NOT_INITIALIZED)),
        ("step_misaligned", interface(OCD_ERR_MISALIGNED)),
        ("step_null_planner", interface(OCD_ERR_NULL_POINTER)),
        ("step_null_obs", interface(OCD_ERR_NULL_POINTER)),
        ("step_null_weights", interface(OCD_ERR_NULL_POINTER)),
        ("step_null_out", no_control(OCD_ERR_NULL_POINTER)),
        ("step_null_plan", interface(OCD_ERR_NULL_POINTER)),
        (
            "step_wrong_feature_count",
            interface(status_of(wrong_count)),
        ),
        ("step_nan_state", {
            let (s, u) = core(&nan_state, &w);
            with_control(s, u)
        }),
        ("step_infinite_agent", {
            let (s, u) = core(&inf_agent, &w);
            with_control(s, u)
        }),
        ("step_nan_plan", {
            let (s, u) = core(&bad_plan, &w);
            with_control(s, u)
        }),
        ("step_bad_probability", {
            let (s, u) = core(&bad_p, &w);
            with_control(s, u)
        }),
        ("step_zero_weights", {
            let (s, u) = core(&nominal, &FeatureVec::zero());
            with_control(s, u)
        }),
        ("step_nan_weights", {
            let (s, u) = core(&nominal, &nan_w);
            with_control(s, u)
        }),
        ("car_step_null", no_control(OCD_ERR_NULL_POINTER)),
        ("car_step_nan_state", no_control(OCD_ERR_NON_FINITE_STATE)),
        ("car_step_nan_control", no_control(OCD_ERR_INVALID_ARGUMENT)),
        (
            "car_step_negative_friction",
            no_control(OCD_ERR_INVALID_ARGUMENT),
        ),
    ];
    let expected: Vec<String> = cases
        .iter()
        .map(|(name, rest)| format!("error {name} {rest}"))
        .collect();
    assert_eq!(lines("error"), expected);

    // The refusals are the controller's own: each has its specific code.
    assert_eq!(core(&nan_state, &w).0, OCD_ERR_NON_FINITE_STATE);
    assert_eq!(core(&inf_agent, &w).0, OCD_ERR_NON_FINITE_AGENT);
    assert_eq!(core(&bad_plan, &w).0, OCD_ERR_NON_FINITE_AGENT_PLAN);
    assert_eq!(core(&bad_p, &w).0, OCD_ERR_INVALID_PROBABILITY);
    assert_eq!(core(&nominal, &FeatureVec::zero()).0, OCD_ERR_ZERO_WEIGHTS);
    assert_eq!(core(&nominal, &nan_w).0, OCD_ERR_NON_FINITE_WEIGHTS);

    // A planner that refused steps plans on as a fresh one.
    let (status, u) = core(&nominal, &w);
    assert_eq!(lines("recovered"), [step_line("recovered", 0, status, u)]);
}

#[test]
fn status_texts_seen_from_c_are_the_library_texts() {
    let seen = lines("status");
    assert_eq!(seen.len(), 20, "{seen:?}");
    for line in seen {
        let (code, text) = line["status ".len()..].split_once(' ').unwrap();
        let code: i32 = code.parse().unwrap();
        assert_eq!(text, status_text(code).to_str().unwrap());
    }
}
