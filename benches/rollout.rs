//! `rollout`: one whole closed-loop rollout of each paper scenario with its true weights
//! from the nominal start (scenario 3: both outcomes), libm math; and of the cart-pole
//! example's swing-up, through the generic `Task` seam (any plant benches this way).

#[path = "support/report.rs"]
mod report;

use criterion::{criterion_group, criterion_main, Criterion};
use host_sim::scenario::Scenario;
use host_sim::task::TaskRun;
use host_sim::world::{run, Run};
use std::hint::black_box;

fn rollout(c: &mut Criterion) {
    let mut group = c.benchmark_group("rollout");
    for (name, id) in [
        ("finite-horizon", "finite_horizon"),
        ("local-opt", "local_opt"),
        ("replanning", "replanning"),
    ] {
        let sc = Scenario::builtin(name).expect("built-in scenario");
        let r = Run::new(&sc, &sc.true_weights, sc.robot.start.nominal());
        assert!(run(&r).is_ok());
        group.bench_function(id, |b| b.iter(|| run(black_box(&r))));
    }
    let task = cartpole::registry()
        .load("cartpole-swingup")
        .expect("the cart-pole scenario");
    let (w, start) = (task.true_weights(), task.nominal_start());
    let r = TaskRun::new(&w, &start);
    assert!(task.rollout(&r).is_ok());
    group.bench_function("cartpole_swingup", |b| {
        b.iter(|| task.rollout(black_box(&r)))
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = report::criterion();
    targets = rollout
}
criterion_main!(benches);
