//! `mpc_step`: one control step of each paper scenario from its nominal start with its
//! true weights (results in `target/criterion/mpc_step/<id>/`).
//!
//! Ids `finite_horizon`, `local_opt`, `replanning` use the default math (libm); the same
//! ids with `_mixed` (micromath `sin`/`cos`, libm `exp`) and `_fast` (micromath
//! everywhere) measure the other choices in the same run.
//!
//! `cartpole_swingup` is one step of the cart-pole example (any plant benches this way),
//! and `cartpole_swingup_hand` the same step with the cart-pole's derivatives written by
//! hand (`benches/support/cartpole_hand.rs`, the baseline of the automatic ones).
//! `finite_horizon_autodiff` is the `finite_horizon` step (libm) with the car forced
//! through automatic derivatives (`mpc_core::driving::auto::AutoPlanner`: dual numbers
//! instead of the hand-written pull-back), to measure what they cost.

#[path = "support/cartpole_hand.rs"]
mod cartpole_hand;
#[path = "support/report.rs"]
mod report;

use criterion::measurement::WallTime;
use criterion::{criterion_group, criterion_main, BenchmarkGroup, Criterion};
use host_sim::scenario::Scenario;
use host_sim::world::initial_agents;
use mpc_core::driving::auto::{AutoCar, AutoDriving, AutoPlanner};
use mpc_core::{
    Agent, Auto, AutoFeatures, Config, Driving, Fast, Libm, Math, Mixed, Model, Mpc, Observation,
    Planner, SVector, State, Weights,
};
use std::hint::black_box;

/// Benchmarks one step of scenario `name` with `K = 5`, `L` lanes, `N` cars and math `M`.
fn step<const L: usize, const N: usize, M: Math<R = f32>>(
    group: &mut BenchmarkGroup<'_, WallTime>,
    name: &str,
    id: &str,
) {
    let sc = Scenario::builtin(name).expect("built-in scenario");
    let agents = initial_agents::<f32>(&sc);
    assert_eq!(agents.len(), N);
    let others: [Agent<'_>; N] = core::array::from_fn(|j| Agent {
        state: agents[j].0,
        plan: &agents[j].1,
        probability: agents[j].2,
    });
    let obs = Observation {
        t: 0,
        robot: State::from_array(sc.robot.start.nominal()),
        others,
    };
    let w: Vec<f32> = sc.true_weights.iter().map(|x| *x as f32).collect();
    let w = Weights::<L>::from_slice(&w).expect("weights");
    let mut planner = Planner::<5, L, N, M>::new(sc.car_model(), Driving::paper(), Config::paper());
    assert!(planner.step(&obs, &w).is_ok());
    group.bench_function(id, |b| {
        b.iter(|| planner.step(black_box(&obs), black_box(&w)))
    });
}

/// Benchmarks the step of [`step`] for scenario 1 (`K = 5`, 3 lanes, 1 car, libm) with
/// the car's derivatives automatic: the same state, cars and weights, as `SVector`s.
fn step_autodiff(group: &mut BenchmarkGroup<'_, WallTime>, id: &str) {
    let sc = Scenario::builtin("finite-horizon").expect("built-in scenario");
    let agents = initial_agents::<f32>(&sc);
    assert_eq!(agents.len(), 1);
    let others: [Agent<'_>; 1] = core::array::from_fn(|j| Agent {
        state: agents[j].0,
        plan: &agents[j].1,
        probability: agents[j].2,
    });
    let x0 = SVector::from(sc.robot.start.nominal());
    let w: Vec<f32> = sc.true_weights.iter().map(|x| *x as f32).collect();
    let weights = Weights::<3>::from_slice(&w).expect("weights");
    let w = SVector::<f32, 7>::from_iterator(weights.iter());
    let model = Model::paper(sc.v_target as f32).cast::<f64>();
    let cost = AutoFeatures(AutoDriving {
        model,
        driving: Driving::paper(),
    });
    let mut planner: AutoPlanner<5, 3, 1, 7, Libm> =
        Mpc::new(Auto(AutoCar(model)), cost, Config::paper().cast_to());
    let u = planner.plan(&x0, &others, 0, &w).expect("a control");
    // The same step as `finite_horizon` up to rounding.
    let mut hand = Planner::<5, 3, 1, Libm>::new(
        Model::paper(sc.v_target as f32),
        Driving::paper(),
        Config::paper(),
    );
    let obs = Observation {
        t: 0,
        robot: State::from_array(sc.robot.start.nominal()),
        others,
    };
    let h = hand.step(&obs, &weights).expect("a control");
    assert!((u.x - h.acc).abs() <= 1e-3 && (u.y - h.steer).abs() <= 1e-3);
    group.bench_function(id, |b| {
        b.iter(|| planner.plan(black_box(&x0), black_box(&others), 0, black_box(&w)))
    });
}

/// One control step of the cart-pole example (horizon 20, automatic derivatives) from
/// the swing-up scenario's nominal start with its true weights, planned as its file says.
fn cartpole(group: &mut BenchmarkGroup<'_, WallTime>) {
    use cartpole::{CartPole, CartPoleSpec, SwingUp, HORIZON, SCENARIOS};
    let file = host_sim::PlantFile::from_toml::<CartPoleSpec>(SCENARIOS[0].1).expect("scenario");
    let config = file.config().expect("config");
    let mut planner: Mpc<Auto<CartPole, 4, 1>, AutoFeatures<SwingUp, 6>, HORIZON, Libm> =
        Mpc::new(Auto(file.plant), AutoFeatures(SwingUp(file.plant)), config);
    let x0 = SVector::from([0.0f32, 0.0, std::f32::consts::PI, 0.0]);
    let w: Vec<f32> = file
        .true_weights_for(&cartpole::FEATURES)
        .iter()
        .map(|x| *x as f32)
        .collect();
    let w = SVector::<f32, 6>::from_iterator(w);
    let u = planner.plan(&x0, &(), 0, &w).expect("a control");
    group.bench_function("cartpole_swingup", |b| {
        b.iter(|| planner.plan(black_box(&x0), &(), 0, black_box(&w)))
    });
    let config = file.config().expect("config");
    let mut hand: Mpc<cartpole_hand::HandCartPole<f32>, cartpole_hand::HandSwingUp, HORIZON, Libm> =
        Mpc::new(
            cartpole_hand::HandCartPole::new(&file.plant),
            cartpole_hand::HandSwingUp,
            config.clone(),
        );
    // The hand-written derivatives are exact: central differences agree.
    let mut check: Mpc<
        cartpole_hand::HandCartPole<f64>,
        cartpole_hand::HandSwingUp,
        HORIZON,
        mpc_core::Libm64,
    > = Mpc::new(
        cartpole_hand::HandCartPole::new(&file.plant),
        cartpole_hand::HandSwingUp,
        config.cast_to(),
    );
    let ranges = mpc_core::check::Ranges {
        state: (
            SVector::from([-2.0, -2.0, -4.0, -6.0]),
            SVector::from([2.0, 2.0, 4.0, 6.0]),
        ),
        control: (SVector::from([-5.0]), SVector::from([5.0])),
    };
    let w64 = w.cast::<f64>();
    let report =
        mpc_core::check::check_gradient(&mut check, &(), &w64, &ranges, 20, 1).expect("a check");
    assert!(
        report.max_error < 1e-6 && report.compared > 300,
        "{report:?}"
    );
    // The same step as `cartpole_swingup` up to rounding.
    let h = hand.plan(&x0, &(), 0, &w).expect("a control");
    assert!((u[0] - h[0]).abs() <= 1e-3, "{u} against {h}");
    group.bench_function("cartpole_swingup_hand", |b| {
        b.iter(|| hand.plan(black_box(&x0), &(), 0, black_box(&w)))
    });
}

fn mpc_step(c: &mut Criterion) {
    let mut group = c.benchmark_group("mpc_step");
    cartpole(&mut group);
    step::<3, 1, Libm>(&mut group, "finite-horizon", "finite_horizon");
    step::<3, 1, Libm>(&mut group, "local-opt", "local_opt");
    step::<2, 2, Libm>(&mut group, "replanning", "replanning");
    step::<3, 1, Mixed>(&mut group, "finite-horizon", "finite_horizon_mixed");
    step::<3, 1, Mixed>(&mut group, "local-opt", "local_opt_mixed");
    step::<2, 2, Mixed>(&mut group, "replanning", "replanning_mixed");
    step::<3, 1, Fast>(&mut group, "finite-horizon", "finite_horizon_fast");
    step::<3, 1, Fast>(&mut group, "local-opt", "local_opt_fast");
    step::<2, 2, Fast>(&mut group, "replanning", "replanning_fast");
    step_autodiff(&mut group, "finite_horizon_autodiff");
    group.finish();
}

criterion_group! {
    name = benches;
    config = report::criterion();
    targets = mpc_step
}
criterion_main!(benches);
