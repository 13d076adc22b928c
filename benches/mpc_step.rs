//! `mpc_step`: one control step of each paper scenario from its nominal start with its
//! true weights (results in `target/criterion/mpc_step/<id>/`).
//!
//! Ids `finite_horizon`, `local_opt`, `replanning` use the default math (libm); the same
//! ids with `_mixed` (micromath `sin`/`cos`, libm `exp`) and `_fast` (micromath
//! everywhere) measure the other choices in the same run.

use criterion::measurement::WallTime;
use criterion::{criterion_group, criterion_main, BenchmarkGroup, Criterion};
use host_sim::scenario::Scenario;
use host_sim::world::initial_agents;
use mpc_core::{
    Agent, Config, Driving, Fast, Libm, Math, Mixed, Observation, Planner, State, Weights,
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

fn mpc_step(c: &mut Criterion) {
    let mut group = c.benchmark_group("mpc_step");
    step::<3, 1, Libm>(&mut group, "finite-horizon", "finite_horizon");
    step::<3, 1, Libm>(&mut group, "local-opt", "local_opt");
    step::<2, 2, Libm>(&mut group, "replanning", "replanning");
    step::<3, 1, Mixed>(&mut group, "finite-horizon", "finite_horizon_mixed");
    step::<3, 1, Mixed>(&mut group, "local-opt", "local_opt_mixed");
    step::<2, 2, Mixed>(&mut group, "replanning", "replanning_mixed");
    step::<3, 1, Fast>(&mut group, "finite-horizon", "finite_horizon_fast");
    step::<3, 1, Fast>(&mut group, "local-opt", "local_opt_fast");
    step::<2, 2, Fast>(&mut group, "replanning", "replanning_fast");
    group.finish();
}

criterion_group!(benches, mpc_step);
criterion_main!(benches);
