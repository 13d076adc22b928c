//! Tests of rollouts: determinism, padding, and the paper's behaviour.

use super::*;

fn scenario(name: &str) -> Scenario {
    Scenario::builtin(name).expect("built-in scenario")
}

fn rollout(sc: &Scenario, weights: &[f64], record: bool) -> Rollout {
    let start = sc.robot.start.nominal();
    let mut r = Run::new(sc, weights, start);
    r.record = record;
    run(&r).expect("runs")
}

fn bits(r: &Rollout) -> Vec<u32> {
    r.outcomes
        .iter()
        .flat_map(|o| o.steps.iter())
        .flat_map(|s| s.robot.iter().chain(s.control.iter()).chain([&s.cost]))
        .map(|x| x.to_bits())
        .collect()
}

#[test]
fn padding_with_absent_cars_changes_no_bit() {
    let sc = scenario("finite-horizon");
    let w = sc.true_weights.clone();
    let mut r = Run::new(&sc, &w, sc.robot.start.nominal());
    r.record = true;
    let exact = simulate::<5, 3, 1, Libm>(&r);
    let padded = simulate::<5, 3, 4, Libm>(&r);
    assert_eq!(exact.true_cost.to_bits(), padded.true_cost.to_bits());
    assert_eq!(bits(&exact), bits(&padded));
}

#[test]
fn true_cost_is_taken_before_each_step() {
    let sc = scenario("finite-horizon");
    let r = rollout(&sc, &sc.true_weights, true);
    let s0 = &r.outcomes[0].steps[0];
    assert_eq!(s0.robot, sc.robot.start.nominal());
    let sum: f64 = r.outcomes[0].steps.iter().map(|s| f64::from(s.cost)).sum();
    assert_eq!(sum, r.true_cost);
    assert_eq!(r.outcomes[0].steps.len(), 15);
}

#[test]
fn wind_pushes_the_robot_and_is_reproducible() {
    let sc = scenario("finite-horizon");
    let wind = wind_sequence(&sc, 3);
    assert_eq!(wind, wind_sequence(&sc, 3));
    assert_ne!(wind, wind_sequence(&sc, 4));
    let w = sc.true_weights.clone();
    let mut r = Run::new(&sc, &w, sc.robot.start.nominal());
    r.wind = Some(&wind);
    let windy = run(&r).expect("runs");
    let calm = rollout(&sc, &w, false);
    assert!(
        windy.true_cost > calm.true_cost,
        "{} vs {}",
        windy.true_cost,
        calm.true_cost
    );
}

#[test]
fn f64_and_f32_rollouts_agree_closely() {
    let sc = scenario("finite-horizon");
    let w = sc.true_weights.clone();
    let a = rollout(&sc, &w, false);
    let mut r = Run::new(&sc, &w, sc.robot.start.nominal());
    r.math = MathChoice::F64;
    let b = run(&r).expect("runs");
    assert!((a.true_cost - b.true_cost).abs() < 1e-3 * a.true_cost.max(1e-3));
}

#[test]
fn wrong_weight_count_is_an_error() {
    let sc = scenario("finite-horizon");
    let r = Run::new(&sc, &[1.0, 2.0], sc.robot.start.nominal());
    assert_eq!(
        run(&r).err(),
        Some(RunError::WrongWeightCount {
            expected: 7,
            got: 2
        })
    );
}

/// Reports the compile-time sizes and math it was called with.
struct Shape;

impl PlannerVisitor for Shape {
    type Output = (usize, usize, usize, &'static str);

    fn visit<const K: usize, const L: usize, const N: usize, M: Math>(self) -> Self::Output
    where
        M::R: WorldReal,
    {
        (K, L, N, core::any::type_name::<M>())
    }
}

fn sizes(horizon: usize, lanes: usize, agents: usize, math: MathChoice) -> PlannerSizes {
    PlannerSizes {
        horizon,
        lanes,
        agents,
        math,
    }
}

#[test]
fn dispatch_maps_every_built_size_and_pads_the_agents() {
    for k in HORIZONS {
        for l in crate::car::scenario::MIN_LANES..=crate::car::scenario::MAX_LANES {
            for (agents, n) in [(0, 1), (1, 1), (2, 2), (3, 4), (4, 4)] {
                for math in MathChoice::ALL {
                    let got = dispatch(sizes(k, l, agents, math), Shape);
                    if math == MathChoice::F64 && k != 5 {
                        assert_eq!(got, Err(NotBuilt::F64Horizon(k)));
                        continue;
                    }
                    let (gk, gl, gn, m) = got.expect("built");
                    assert_eq!((gk, gl, gn), (k, l, n), "{k} {l} {agents} {math:?}");
                    let want = match math {
                        MathChoice::Libm => "Libm",
                        MathChoice::Mixed => "Mixed",
                        MathChoice::Fast => "Fast",
                        MathChoice::F64 => "Libm64",
                    };
                    assert!(m.ends_with(&format!("::{want}")), "{m} for {math:?}");
                }
            }
        }
    }
    assert_eq!(planner_agents(MAX_AGENTS), Some(MAX_AGENTS));
    assert_eq!(planner_agents(MAX_AGENTS + 1), None);
    let libm = MathChoice::Libm;
    // Checked in order: horizon, lanes, agents.
    assert_eq!(
        dispatch(sizes(7, 9, 9, libm), Shape),
        Err(NotBuilt::Horizon(7))
    );
    assert_eq!(
        dispatch(sizes(5, 9, 9, libm), Shape),
        Err(NotBuilt::Lanes(9))
    );
    assert_eq!(
        dispatch(sizes(5, 1, 0, libm), Shape),
        Err(NotBuilt::Lanes(1))
    );
    assert_eq!(
        dispatch(sizes(5, 3, 5, libm), Shape),
        Err(NotBuilt::Agents(5))
    );
}

#[test]
fn unbuilt_sizes_keep_their_messages() {
    let mut sc = scenario("finite-horizon");
    let w = sc.true_weights.clone();
    let message = |sc: &Scenario, math: MathChoice| {
        let mut r = Run::new(sc, &w, sc.robot.start.nominal());
        r.math = math;
        run(&r).expect_err("unsupported").to_string()
    };
    sc.planner.horizon = 10;
    assert_eq!(
        message(&sc, MathChoice::F64),
        "unsupported: f64 math with horizon 10"
    );
    sc.planner.horizon = 7;
    assert_eq!(message(&sc, MathChoice::Libm), "unsupported: horizon 7");
    sc.planner.horizon = 5;
    let car = sc.cars[0].clone();
    sc.cars = vec![car; 5];
    assert_eq!(message(&sc, MathChoice::Libm), "unsupported: 5 cars");
}
