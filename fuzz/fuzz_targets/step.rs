//! Fuzz target: one controller step (twice, for the warm start) on inputs decoded from
//! arbitrary bytes: every state component, the other cars, their plans and
//! probabilities, the weights and the configuration are raw `f32` bit patterns. The
//! step must return a finite control inside the limits or the documented safe control;
//! a panic or a NaN is a crash.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mpc_core::{
    safe_control, Agent, Combine, Config, Control, Driving, Fast, Libm, Math, Mixed, Model,
    Observation, PlanIndexing, Planner, State, Weights,
};

#[path = "input.rs"]
mod input;
use input::Input;

/// A car state from the next four `f32`s.
fn state(input: &mut Input<'_>) -> State {
    State::new(input.f32(), input.f32(), input.f32(), input.f32())
}

fn check(r: Result<Control, mpc_core::Fault<Control>>, m: &Model) {
    match r {
        Ok(u) => {
            assert!(
                u.acc.is_finite() && u.steer.is_finite(),
                "non-finite control {u:?}"
            );
            assert!(
                u.acc >= m.acc_min && u.acc <= m.acc_max,
                "acc out of limits {u:?}"
            );
            assert!(u.steer.abs() <= m.steer_max, "steer out of limits {u:?}");
        }
        Err(f) => assert_eq!(f.control, safe_control::<f32>(), "wrong safe control"),
    }
}

fn run<M: Math<R = f32>>(input: &mut Input<'_>) {
    let mut config = Config::paper();
    // Mostly 0 to 10 iterations (the code path is the same for any count, and short
    // steps let the fuzzer try ten times more inputs), sometimes the paper's 100.
    let it = input.byte();
    config.iterations = if it >= 240 { 100 } else { u32::from(it % 11) };
    config.learning_rate = input.f32();
    let flags = input.byte();
    config.warm_start = flags & 1 != 0;
    let collision = if flags & 2 != 0 {
        Combine::Expectation
    } else {
        Combine::Max
    };
    let plan_indexing = if flags & 4 != 0 {
        PlanIndexing::FromNow
    } else {
        PlanIndexing::FromStart
    };
    if flags & 8 != 0 {
        config.inits.clear();
        for _ in 0..(flags >> 4) % 5 {
            let u = Control::new(input.f32(), input.f32());
            let _ = config.inits.push(u);
        }
    }
    let model = Model::paper(1.0);
    let robot = state(input);
    let a_state = state(input);
    let b_state = state(input);
    let plan: Vec<Control> = (0..input.byte() % 8)
        .map(|_| Control::new(input.f32(), input.f32()))
        .collect();
    let pa = input.f32();
    let pb = input.f32();
    let t = u32::from_le_bytes([input.byte(), input.byte(), input.byte(), input.byte()]);
    let w = Weights::<3>::new(
        input.f32(),
        [input.f32(), input.f32(), input.f32()],
        input.f32(),
        input.f32(),
        input.f32(),
    );
    let mut planner =
        Planner::<5, 3, 2, M>::new(model, Driving::new(collision, plan_indexing), config);
    let obs = Observation {
        t,
        robot,
        others: [
            Agent {
                state: a_state,
                plan: &plan,
                probability: pa,
            },
            Agent {
                state: b_state,
                plan: &[],
                probability: pb,
            },
        ],
    };
    check(planner.step(&obs, &w), &model);
    check(planner.step(&obs, &w), &model);
}

fuzz_target!(|data: &[u8]| {
    let mut input = Input(data);
    match input.byte() % 3 {
        0 => run::<Libm>(&mut input),
        1 => run::<Mixed>(&mut input),
        _ => run::<Fast>(&mut input),
    }
});
