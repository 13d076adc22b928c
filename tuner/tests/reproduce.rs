//! The pieces of `tuner reproduce`: statistics, the value table, and a tiny end-to-end
//! run that writes the report.

use host_sim::scenario::Scenario;
use host_sim::world::{run, Run};
use mpc_core::State;
use tuner::report_plot::write;
use tuner::reproduce::{bootstrap_ci, markdown, mean_se, run_all, Plan};
use tuner::value::{value_iteration, NT};

#[test]
fn mean_and_standard_error() {
    let m = mean_se(&[1.0, 2.0, 3.0, 4.0]);
    assert_eq!(m.mean, 2.5);
    // sample sd = sqrt(5/3), se = sd / 2
    assert!((m.se - (5.0f64 / 3.0).sqrt() / 2.0).abs() < 1e-12);
    assert_eq!(mean_se(&[7.0]).se, 0.0);
}

#[test]
fn bootstrap_interval_brackets_the_mean_and_repeats() {
    let xs: Vec<f64> = (0..10).map(|i| i as f64).collect();
    let (lo, hi) = bootstrap_ci(&xs, 2000, 3);
    assert!(lo < 4.5 && 4.5 < hi, "[{lo}, {hi}]");
    assert!(
        lo > 2.0 && hi < 7.0,
        "the interval of a mean, not of the data: [{lo}, {hi}]"
    );
    assert_eq!((lo, hi), bootstrap_ci(&xs, 2000, 3));
    let (lo1, hi1) = bootstrap_ci(&[5.0; 10], 500, 1);
    assert_eq!((lo1, hi1), (5.0, 5.0));
}

#[test]
fn the_value_table_is_a_cost_to_go_and_helps_the_planner() {
    let sc = Scenario::builtin("finite-horizon").expect("scenario 1");
    let table = value_iteration(&sc).expect("value iteration");
    let x = State::new(0.0, -0.9, 0.8, core::f32::consts::FRAC_PI_2);
    let early = table.value(&x, 0);
    assert!(early.is_finite() && early > 0.0, "{early}");
    assert_eq!(
        table.value(&x, 14),
        0.0,
        "nothing is left after the last step"
    );
    assert_eq!(table.value(&x, 40), 0.0, "beyond the table: the last slice");
    assert!(NT >= sc.steps);
    // Next to the human, the cost to go is higher than in a free lane.
    let behind = State::new(0.0, -0.75, 0.8, core::f32::consts::FRAC_PI_2);
    let beside = State::new(0.1, -0.75, 0.8, core::f32::consts::FRAC_PI_2);
    assert!(table.value(&behind, 0) > table.value(&beside, 0));
    // MPC on C with the terminal value does better than without.
    let plain = run(&Run::new(&sc, &sc.true_weights, sc.robot.start.nominal())).expect("run");
    let mut r = Run::new(&sc, &sc.true_weights, sc.robot.start.nominal());
    r.terminal = Some(&table);
    let with = run(&r).expect("run");
    assert!(
        with.true_cost < plain.true_cost,
        "{} vs {}",
        with.true_cost,
        plain.true_cost
    );
    assert!(value_iteration(&Scenario::builtin("replanning").expect("s3")).is_err());
}

#[test]
fn a_tiny_reproduction_writes_every_section() {
    let plan = Plan {
        trials: 1,
        n_inits: vec![1, 2],
        replicates: 2,
        test_starts: 2,
        bootstrap: 100,
        budget: 9,
        time_budget_evaluations: 100,
    };
    let report = run_all(plan, true).expect("runs");
    assert_eq!(report.reductions.len(), 3);
    assert_eq!(report.wind.len(), 3);
    for r in report.reductions.iter().chain(&report.wind) {
        assert!(
            r.cmaes[0] <= r.true_cost[0],
            "the best is never worse than the baseline"
        );
    }
    let md = markdown(&report);
    for heading in [
        "## Reductions (no wind)",
        "## Reductions with wind",
        "## Generalization",
        "## Terminal cost",
        "## Tuned with one math choice",
        "## Time budget",
    ] {
        assert!(md.contains(heading), "{heading}");
    }
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("tuner-report-{}", std::process::id()));
    let files = write(&report, &dir).expect("writes");
    for f in &files {
        let text = std::fs::read_to_string(f).expect("written");
        assert!(text.len() > 500, "{}", f.display());
    }
    assert!(std::fs::read_to_string(dir.join("generalization.svg"))
        .expect("svg")
        .contains("<svg"));
    // The time-budget study: the portfolio runs the paper's protocol first, on
    // --time's eight training starts (the first of them the paper's); one convergence
    // plot per scenario.
    assert_eq!(report.time_budget.len(), 3);
    for st in &report.time_budget {
        let [paper, portfolio, random] = &st.methods[..] else {
            panic!("three methods")
        };
        for ((p, q), r) in paper.iter().zip(portfolio).zip(random) {
            assert_eq!(p.result.evaluations.len(), 85);
            assert_eq!(q.result.evaluations.len(), 100);
            assert_eq!(r.result.evaluations.len(), 85);
            assert_eq!(q.result.starts.len(), tuner::portfolio::TIME_STARTS);
            assert_eq!(
                (p.result.starts.len(), &q.result.starts[0]),
                (1, &p.result.starts[0])
            );
            let run = q.result.run.as_ref().expect("run");
            assert_eq!(run.phases[0].kind, tuner::portfolio::PhaseKind::Paper);
            assert_eq!(run.phases[0].evaluations, 85);
            // The same seed stream: the same first generation of candidates.
            let first = |t: &tuner::time_study::Trial| -> Vec<Vec<f64>> {
                t.result.evaluations[..9]
                    .iter()
                    .map(|e| e.weights.clone())
                    .collect()
            };
            assert_eq!(first(q), first(p));
            assert!(!q.result.trajectory.is_empty() && q.result.validation.is_some());
        }
        let svg = dir.join(format!("convergence-{}.svg", st.scenario));
        assert!(files.contains(&svg), "{files:?}");
        assert!(std::fs::read_to_string(&svg).expect("svg").contains("<svg"));
    }
    assert!(
        md.contains("| finite-horizon | bipop portfolio | 8 | 100 |"),
        "{md}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
