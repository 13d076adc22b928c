//! The cart-pole through the public path: exact derivatives, scenario files that name
//! their bad fields, and rollouts through the host-sim command line.
#![cfg(feature = "host")]

use cartpole::{registry, CartPole, CartPoleSpec, SwingUp, HORIZON};
use host_sim::task::{PlantFile, TaskRun};
use host_sim::world::MathChoice;
use mpc_core::check::{check_gradient, Ranges};
use mpc_core::{Auto, AutoFeatures, Config, Libm64, Mpc, SVector};

const SCENARIO: &str = include_str!("../scenarios/cartpole-swingup.toml");

#[test]
fn automatic_derivatives_pass_the_gradient_check_with_the_clamp_active() {
    let p = CartPole::CLASSIC;
    let config = Config {
        iterations: 1,
        learning_rate: 1.0,
        inits: mpc_core::heapless::Vec::from_array([SVector::from([0.0])]),
        warm_start: false,
        method: mpc_core::Method::Gradient,
    };
    let mut planner: Mpc<Auto<CartPole, 4, 1>, AutoFeatures<SwingUp, 6>, HORIZON, Libm64> =
        Mpc::new(Auto(p), AutoFeatures(SwingUp(p)), config);
    let w = SVector::from([1.0, 0.1, 0.01, 1.0, 0.5, 0.05]);
    let ranges = Ranges {
        state: (
            SVector::from([-2.2, -2.0, -4.0, -6.0]),
            SVector::from([2.2, 2.0, 4.0, 6.0]),
        ),
        // Forces up to 5 N against a 3 N limit: the clamp is active in many entries.
        control: (SVector::from([-5.0]), SVector::from([5.0])),
    };
    let r = check_gradient(&mut planner, &(), &w, &ranges, 100, 5).unwrap();
    assert_eq!(r.refused, 0);
    assert!(r.compared > 1200, "{r:?}");
    assert!(r.max_error < 1e-6, "{r:?}");
    eprintln!("gradient check, cart-pole: {r:?}");
}

#[test]
fn every_bad_field_of_a_scenario_file_is_named() {
    let cases = [
        ("dt = 0.05", "dt = -0.05", "params.dt"),
        ("force_max = 3.0", "force_max = nan", "params.force_max"),
        ("cart_mass = 1.0\n", "", "params.cart_mass"),
        (
            "upright = 1.0",
            "upright = 1.0\nbogus = 2.0",
            "true_weights.bogus",
        ),
        (
            "inits = [[0.0], [3.0], [-3.0]]",
            "inits = [[0.0, 1.0]]",
            "planner.inits.0",
        ),
        ("horizon = 20", "horizon = 0", "planner.horizon"),
        (
            "[start.x_dot]\nmean = 0.0",
            "[start.v]\nmean = 0.0",
            "start.x_dot",
        ),
        ("steps = 160", "steps = \"many\"", "steps"),
        ("sigma0 = 0.3", "sigma0 = 30.0", "search.sigma0"),
        ("plant = \"cartpole\"", "plant = \"boat\"", "plant"),
    ];
    for (from, to, field) in cases {
        assert!(SCENARIO.contains(from), "{from}");
        let text = SCENARIO.replacen(from, to, 1);
        let e = registry().parse(&text).map(|_| ()).unwrap_err();
        assert_eq!(e.field, field, "{to:?}: {e}");
    }
    assert!(PlantFile::<CartPole>::from_toml::<CartPoleSpec>(SCENARIO).is_ok());
}

#[test]
fn rollouts_are_deterministic_and_cost_what_their_steps_add_up_to() {
    let task = registry().load("cartpole-swingup").unwrap();
    assert_eq!(task.plant(), "cartpole");
    let start = task.sample_start(3);
    assert_eq!(start, task.sample_start(3));
    let w = task.true_weights();
    let mut run = TaskRun::new(&w, &start);
    run.record = true;
    let a = task.rollout(&run).unwrap();
    let b = task.rollout(&run).unwrap();
    assert_eq!(a.true_cost.to_bits(), b.true_cost.to_bits());
    let steps = &a.outcomes[0].steps;
    assert_eq!(steps.len(), 160);
    let sum: f64 = steps.iter().map(|s| f64::from(s.cost)).sum();
    assert_eq!(sum.to_bits(), a.true_cost.to_bits());
    assert!(steps.iter().all(|s| s.control[0].abs() <= 3.0));
    assert_eq!(steps[0].predicted.len(), HORIZON);
    // Wrong weight counts and wind are errors, not numbers.
    assert!(task.rollout(&TaskRun::new(&w[..3], &start)).is_err());
    let mut windy = TaskRun::new(&w, &start);
    windy.wind_seed = Some(1);
    assert!(task.rollout(&windy).is_err());
}

/// `cartpole-sim run --scenario cartpole-swingup <extra> --json -`, which must succeed:
/// its standard output, which must be JSON alone, and its standard error (the summary).
fn sim_json(extra: &[&str]) -> (serde_json::Value, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_cartpole-sim"))
        .args(["run", "--scenario", "cartpole-swingup"])
        .args(extra)
        .args(["--json", "-"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{stderr}");
    let v = serde_json::from_slice(&out.stdout).expect("stdout is JSON only");
    (v, stderr)
}

/// `--math f64`: the planner and the world of a plant written generically over the
/// number type run in `f64` (the reference a user compares the `f32` controller
/// against), with no code of the plant's own for it.
#[test]
fn the_f64_reference_rollout_runs_the_same_plant_in_f64() {
    let task = registry().load("cartpole-swingup").unwrap();
    let start = task.nominal_start();
    let w = task.true_weights();
    let mut run = TaskRun::new(&w, &start);
    run.record = true;
    let f32_run = task.rollout(&run).unwrap();
    run.math = MathChoice::F64;
    let a = task.rollout(&run).unwrap();
    let b = task.rollout(&run).unwrap();
    assert_eq!(a.math, MathChoice::F64);
    assert_eq!(a.true_cost.to_bits(), b.true_cost.to_bits());
    let (s32, s64) = (&f32_run.outcomes[0].steps, &a.outcomes[0].steps);
    assert_eq!(s64.len(), 160);
    // Computed in f64, not in f32 again. From the bottom at rest the swing-up's first
    // push is a tie between left and right that rounding decides (+3 N in f32, -3 N in
    // f64 here), so compare from a state of the f32 swing-up where the control is not
    // at its limit: the first plan is the same to a part in a thousand, not to the bit.
    let calm = s32
        .iter()
        .find(|s| s.control[0].abs() < 2.5)
        .expect("an unsaturated step");
    let mut from = TaskRun::new(&w, &calm.state);
    from.record = true;
    let c32 = task.rollout(&from).unwrap().outcomes[0].steps[0].control[0];
    from.math = MathChoice::F64;
    let c64 = task.rollout(&from).unwrap().outcomes[0].steps[0].control[0];
    assert_eq!(c32.to_bits(), calm.control[0].to_bits());
    assert_ne!(c32.to_bits(), c64.to_bits(), "{c32} {c64}");
    assert!((c32 - c64).abs() <= 1e-3 * c32.abs(), "{c32} {c64}");
    let rel = (a.true_cost - f32_run.true_cost).abs() / f32_run.true_cost;
    assert!(
        rel < 0.05,
        "f64 {} against f32 {}",
        a.true_cost,
        f32_run.true_cost
    );
    assert_eq!(task.reached(&a), Some(vec![true]));
    // The recorded costs still add up to the true cost, and the raw convention is there.
    let sum: f64 = s64.iter().map(|s| f64::from(s.cost)).sum();
    assert!((sum - a.true_cost).abs() <= 1e-4 * a.true_cost);
    assert!(a.outcomes[0]
        .true_cost_raw_before
        .is_some_and(f64::is_finite));
    // And on the command line: the rollout's JSON is the same one.
    let (v, _) = sim_json(&["--math", "f64"]);
    assert_eq!(v["math"], "f64");
    assert_eq!(v["true_cost"].as_f64(), Some(a.true_cost));
}

#[test]
fn the_command_line_runs_the_plant_and_keeps_json_alone_on_stdout() {
    let bin = env!("CARGO_BIN_EXE_cartpole-sim");
    let (v, summary) = sim_json(&["--seed", "2"]);
    assert_eq!(v["plant"], "cartpole");
    assert_eq!(v["feature_names"][4], "energy");
    assert!(summary.contains("true cost"));
    // Each program says its own name, and what it is built on.
    for (program, on) in [
        (bin, "host-sim"),
        (env!("CARGO_BIN_EXE_cartpole-tuner"), "tuner"),
    ] {
        let v = std::process::Command::new(program)
            .arg("--version")
            .output()
            .unwrap();
        let line = String::from_utf8_lossy(&v.stdout).into_owned();
        let name = std::path::Path::new(program)
            .file_stem()
            .unwrap()
            .to_str()
            .unwrap();
        assert!(
            v.status.success() && line.starts_with(&format!("{name} on {on} 0.")),
            "{line}"
        );
    }
    // The summary names the weights once ("true weights", not "true weights weights").
    assert!(
        summary.contains("(plant cartpole), true weights\n")
            && !summary.contains("weights weights"),
        "{summary}"
    );
    let bad = std::process::Command::new(bin)
        .args([
            "run",
            "--scenario",
            "cartpole-swingup",
            "--start",
            "0,0,nan,0",
        ])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    let bad = std::process::Command::new(bin)
        .args([
            "run",
            "--scenario",
            "cartpole-swingup",
            "--weights",
            "1e39,0,0,0,0,0",
        ])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("f32"));
}

/// A NaN plan never wins: under extreme inputs an automatic plant's gradient turns NaN
/// (a dual number's `inf * 0`), and the plant's clamp `u.max(lo).min(hi)` rolls the
/// NaN plan out as a finite one (`max` returns the other operand on NaN). The planner
/// returned `Ok([-22.89331])` here, the lower force limit, with a best plan all NaN.
/// Now a plan with a non-finite entry never wins, and a step whose every plan is
/// non-finite fails with the plant's safe control.
#[test]
fn a_nan_plan_never_wins_on_the_generic_path() {
    use mpc_core::{Error, Libm};
    let p = CartPole {
        dt: 0.18456189620874763,
        cart_mass: 2.531032572058852,
        pole_mass: 1.3261859282005817,
        half_length: 0.8035141397822921,
        gravity: 2.2881132660513255,
        force_max: 22.893310021857353,
        fence: 0.9007569238327782,
    };
    let config = Config {
        iterations: 42,
        learning_rate: 0.5972731,
        inits: mpc_core::heapless::Vec::from_array([SVector::from([0.0f32])]),
        warm_start: false,
        method: mpc_core::Method::Gradient,
    };
    let mut planner: Mpc<Auto<CartPole, 4, 1>, AutoFeatures<SwingUp, 6>, 20, Libm> =
        Mpc::new(Auto(p), AutoFeatures(SwingUp(p)), config);
    let x = SVector::from([-0.675339f32, -4.934809, 3.2316747, 10.93172]);
    let w = SVector::from([
        0.8601045f32,
        0.14189987,
        0.32044324,
        0.5739592,
        -0.7455198,
        -0.9009112,
    ]);
    match planner.plan(&x, &(), 0, &w) {
        Ok(u) => {
            assert!(u[0].is_finite(), "{u}");
            assert!(
                planner.best_plan().iter().all(|u| u[0].is_finite()),
                "Ok({u}) from a plan with a non-finite entry: {:?}",
                planner.best_plan()
            );
        }
        Err(f) => {
            assert_eq!(f.error, Error::NumericalFailure);
            assert_eq!(f.control, SVector::from([0.0f32]), "the safe control");
        }
    }
}

/// The same invariant over random extreme inputs (a fixed xorshift stream): plant
/// constants across and beyond their ranges, states up to ±1e3, weights of either sign,
/// learning rates up to 100, each method. Every step either returns a finite control
/// within the force limit from a plan with no non-finite entry, or fails with the
/// plant's safe control. Before the fix, some of these steps returned the lower force
/// limit as `Ok` from an all-NaN plan.
#[test]
fn no_step_returns_ok_from_a_non_finite_plan() {
    use mpc_core::{Libm, Method};
    let mut s = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut span = |lo: f64, hi: f64| lo + (hi - lo) * next();
    let (mut ok, mut failed) = (0, 0);
    for i in 0..600 {
        let p = CartPole {
            dt: span(0.001, 0.4),
            cart_mass: span(0.01, 5.0),
            pole_mass: span(0.01, 3.0),
            half_length: span(0.05, 2.0),
            gravity: span(0.0, 30.0),
            force_max: span(0.1, 40.0),
            fence: span(0.1, 3.0),
        };
        let method = Method::ALL[i % Method::ALL.len()];
        let config = Config {
            iterations: 1 + (span(0.0, 42.0) as u32),
            learning_rate: span(0.01, 100.0) as f32,
            inits: mpc_core::heapless::Vec::from_array([SVector::from([span(
                -p.force_max,
                p.force_max,
            ) as f32])]),
            warm_start: i % 3 == 0,
            method,
        };
        let mut planner: Mpc<Auto<CartPole, 4, 1>, AutoFeatures<SwingUp, 6>, 20, Libm> =
            Mpc::new(Auto(p), AutoFeatures(SwingUp(p)), config);
        for _ in 0..2 {
            let x = SVector::from([
                span(-1e3, 1e3) as f32,
                span(-1e3, 1e3) as f32,
                span(-1e3, 1e3) as f32,
                span(-1e3, 1e3) as f32,
            ]);
            let w = SVector::from_fn(|_, _| span(-1.0, 1.0) as f32);
            match planner.plan(&x, &(), 0, &w) {
                Ok(u) => {
                    ok += 1;
                    assert!(
                        u[0].is_finite() && f64::from(u[0].abs()) <= p.force_max * 1.000_001,
                        "step {i}: {u}"
                    );
                    assert!(
                        planner.best_plan().iter().all(|u| u[0].is_finite()),
                        "step {i}: Ok({u}) from {:?}",
                        planner.best_plan()
                    );
                }
                Err(f) => {
                    failed += 1;
                    assert_eq!(f.control, SVector::from([0.0f32]), "step {i}: {f}");
                }
            }
        }
    }
    eprintln!("random extreme steps: {ok} returned a control, {failed} the safe control");
    assert!(
        ok > 100 && failed > 10,
        "{ok} / {failed}: the inputs test neither side"
    );
}
