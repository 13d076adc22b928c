//! Numerical health over hundreds of sampled starts of every paper scenario: every
//! planner step's best plan is finite, its gradient stays bounded, no step is refused,
//! and the f32 controller loses little against an f64 build of the same rollouts.

use host_sim::scenario::Scenario;
use host_sim::world::{run, run_observed, sample_start, MathChoice, PlannerCall, Run};
use mpc_core::{Agent, Control, Driving, Libm, NoTerminal, Observation, Planner, State, Weights};

/// Starts per scenario.
const STARTS: u64 = 150;

/// Replays one planner call with a fresh planner; returns the largest magnitude of a
/// plan entry and of the gradient at the chosen plan.
fn replay<const L: usize, const N: usize>(call: &PlannerCall<'_>) -> (f32, f32) {
    let plans: Vec<Vec<Control>> = call
        .agents
        .iter()
        .map(|a| a.plan.iter().map(|u| Control::new(u[0], u[1])).collect())
        .collect();
    let others: [Agent<'_>; N] = core::array::from_fn(|j| Agent {
        state: State::from_array(call.agents[j].state),
        plan: &plans[j],
        probability: call.agents[j].probability,
    });
    let obs = Observation {
        t: call.t,
        robot: State::from_array(call.robot),
        others,
    };
    let w = Weights::<L>::from_slice(call.weights).expect("weights");
    let mut p = Planner::<5, L, N, Libm>::new(
        call.model,
        Driving::new(call.driving.0, call.driving.1),
        call.config.clone(),
    );
    let u = p.step(&obs, &w).expect("no step is refused");
    assert_eq!([u.acc, u.steer], call.control, "replay equals the rollout");
    let plan = *p.best_plan();
    let biggest = plan
        .iter()
        .map(|u| u.acc.abs().max(u.steer.abs()))
        .fold(0.0f32, f32::max);
    assert!(plan.iter().all(Control::is_finite), "plan {plan:?}");
    let (_, g) = p
        .observed_cost_and_gradient(&obs, &w, &NoTerminal, &plan)
        .expect("gradient");
    assert!(g.iter().all(Control::is_finite), "gradient {g:?}");
    let worst = g
        .iter()
        .map(|u| u.acc.abs().max(u.steer.abs()))
        .fold(0.0f32, f32::max);
    (biggest, worst)
}

#[test]
fn hundreds_of_starts_stay_finite_and_f64_agrees() {
    let mut lines = Vec::new();
    for name in ["finite-horizon", "local-opt", "replanning"] {
        let sc = Scenario::builtin(name).expect("scenario");
        let mut worst_grad = 0.0f32;
        let mut biggest_plan = 0.0f32;
        let mut calls = 0usize;
        let (mut diff_sum, mut diff_max, mut cost_sum) = (0.0f64, 0.0f64, 0.0f64);
        for seed in 0..STARTS {
            let start = sample_start(&sc, 10_000 + seed);
            for weights in [
                sc.true_weights.clone(),
                sc.paper_weights.clone().expect("paper"),
            ] {
                let r = Run::new(&sc, &weights, start);
                let f32_run = run_observed(&r, &mut |call| {
                    let (b, g) = if sc.lanes == 3 {
                        replay::<3, 1>(call)
                    } else {
                        replay::<2, 2>(call)
                    };
                    biggest_plan = biggest_plan.max(b);
                    worst_grad = worst_grad.max(g);
                    calls += 1;
                })
                .expect("runs");
                assert!(f32_run.outcomes.iter().all(|o| o.faults == 0));
                let mut r64 = r;
                r64.math = MathChoice::F64;
                let f64_run = run(&r64).expect("runs");
                let d = (f32_run.true_cost - f64_run.true_cost).abs();
                diff_sum += d;
                diff_max = diff_max.max(d);
                cost_sum += f64_run.true_cost;
            }
        }
        let n = (2 * STARTS) as f64;
        let line = format!(
            "{name}: {calls} planner steps, largest plan entry {biggest_plan:.3}, worst gradient {worst_grad:.3e}, \
             |f32 - f64| true cost mean {:.2e} (relative {:.2e}), max {diff_max:.2e}",
            diff_sum / n,
            diff_sum / cost_sum
        );
        println!("{line}");
        lines.push(line);
        assert!(worst_grad < 1e3, "{name}: gradient {worst_grad}");
        assert!(
            diff_sum / cost_sum < 0.05,
            "{name}: f32 and f64 true costs differ by {}",
            diff_sum / cost_sum
        );
    }
}
