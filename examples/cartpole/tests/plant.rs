//! The cart-pole through the public path: exact derivatives, scenario files that name
//! their bad fields, and rollouts through the host-sim command line.
#![cfg(feature = "host")]

use cartpole::{registry, CartPole, CartPoleSpec, SwingUp, HORIZON};
use host_sim::task::{PlantFile, TaskRun};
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

#[test]
fn the_command_line_runs_the_plant_and_keeps_json_alone_on_stdout() {
    let bin = env!("CARGO_BIN_EXE_cartpole-sim");
    let out = std::process::Command::new(bin)
        .args([
            "run",
            "--scenario",
            "cartpole-swingup",
            "--seed",
            "2",
            "--json",
            "-",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("stdout is JSON only");
    assert_eq!(v["plant"], "cartpole");
    assert_eq!(v["feature_names"][4], "energy");
    assert!(String::from_utf8_lossy(&out.stderr).contains("true cost"));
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
