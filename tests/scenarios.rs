//! Scenario files and rollouts across crates: the paper's behaviour, determinism,
//! hypothesis removal, file round trips and the error for each bad field.

use host_sim::scenario::{Scenario, BUILTIN, REMOVED};
use host_sim::trace::Trace;
use host_sim::world::{run, sample_start, wind_sequence, MathChoice, Rollout, Run};

fn builtin(name: &str) -> Scenario {
    Scenario::builtin(name).expect("built-in scenario")
}

fn recorded(sc: &Scenario, weights: &[f64], start: [f32; 4]) -> Rollout {
    let mut r = Run::new(sc, weights, start);
    r.record = true;
    run(&r).expect("runs")
}

fn json(r: &Rollout) -> String {
    serde_json::to_string(r).expect("serializes")
}

#[test]
fn same_scenario_seed_and_weights_give_the_same_rollout_bit_for_bit() {
    for (name, _) in BUILTIN {
        let sc = builtin(name);
        let start = sample_start(&sc, 11);
        assert_eq!(start, sample_start(&sc, 11));
        let wind = wind_sequence(&sc, 11);
        let mut r = Run::new(&sc, &sc.true_weights, start);
        r.record = true;
        r.wind = Some(&wind);
        let a = run(&r).expect("runs");
        let b = run(&r).expect("runs");
        assert_eq!(a.true_cost.to_bits(), b.true_cost.to_bits(), "{name}");
        assert!(json(&a) == json(&b), "{name}: identical JSON");
    }
}

#[test]
fn scenario_one_true_cost_slows_down_surrogate_changes_lanes_for_less_cost() {
    let sc = builtin("finite-horizon");
    let nominal = sc.robot.start.nominal();
    let t = recorded(&sc, &sc.true_weights, nominal);
    let steps = &t.outcomes[0].steps;
    assert!(
        steps.iter().all(|s| s.robot[0].abs() < 0.02),
        "the true cost stays in the centre lane"
    );
    let (v0, v_end) = (steps[0].robot[2], steps[steps.len() - 1].robot[2]);
    assert!(
        v_end < v0 - 0.2,
        "slows down behind the human: {v0} -> {v_end}"
    );
    let human_gap = steps
        .iter()
        .map(|s| s.others[0][1] - s.robot[1])
        .fold(f32::INFINITY, f32::min);
    assert!(human_gap > 0.1, "stays behind the human: gap {human_gap}");

    let paper = sc.paper_weights.clone().expect("paper surrogate");
    let p = recorded(&sc, &paper, nominal);
    let last = p.outcomes[0].steps[14].robot;
    assert!(
        (last[0].abs() - 0.1).abs() < 0.02,
        "ends in an outer lane: px {}",
        last[0]
    );
    assert!(last[1] > steps[14].robot[1], "and gets further");
    assert!(
        p.true_cost < 0.5 * t.true_cost,
        "the surrogate's true cost {} is well below the true cost's {}",
        p.true_cost,
        t.true_cost
    );
}

#[test]
fn scenario_three_removes_the_unrealised_hypothesis_at_step_three_and_scores_both() {
    let sc = builtin("replanning");
    let r = recorded(&sc, &sc.true_weights, sc.robot.start.nominal());
    let names: Vec<&str> = r.outcomes.iter().map(|o| o.name.as_str()).collect();
    assert_eq!(names, ["A", "B"]);
    for (o, gone) in r.outcomes.iter().zip([1usize, 0]) {
        assert_eq!(o.probability, 0.5);
        assert_eq!(o.steps.len(), 20);
        for s in &o.steps[..3] {
            assert!(
                s.others.iter().all(|c| *c != REMOVED),
                "both hypotheses are present at t = {}",
                s.t
            );
        }
        for s in &o.steps[3..] {
            assert_eq!(s.others[gone], REMOVED, "removed from t = 3 on");
            assert_ne!(s.others[1 - gone], REMOVED);
        }
        let sum: f64 = o.steps.iter().map(|s| f64::from(s.cost)).sum();
        assert_eq!(sum, o.true_cost);
    }
    // The real human merges: A into lane 0, B into lane 1.
    assert!(r.outcomes[0].steps[19].others[0][0] < -0.03);
    assert!(r.outcomes[1].steps[19].others[1][0] > 0.03);
    let mean = 0.5 * (r.outcomes[0].true_cost + r.outcomes[1].true_cost);
    assert_eq!(r.true_cost, mean);
}

#[test]
fn scenario_files_round_trip() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("ocd-scenarios-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    for (name, text) in BUILTIN {
        let sc = builtin(name);
        assert_eq!(Scenario::from_toml(text).as_ref(), Ok(&sc));
        let path = dir.join(format!("{name}.toml"));
        std::fs::write(&path, sc.to_toml()).expect("write");
        let loaded = Scenario::load(path.to_str().expect("utf-8 path")).expect("loads");
        assert_eq!(loaded, sc, "{name}");
        // And a rollout of the file equals one of the built-in.
        let a = recorded(&sc, &sc.true_weights, sc.robot.start.nominal());
        let b = recorded(&loaded, &loaded.true_weights, loaded.robot.start.nominal());
        assert!(json(&a) == json(&b));
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Replaces `from` by `to` in a built-in file (which must contain `from`).
fn edit(name: &str, from: &str, to: &str) -> String {
    let (_, text) = BUILTIN.iter().find(|(n, _)| *n == name).expect("built-in");
    assert!(text.contains(from), "{name} contains {from:?}");
    text.replacen(from, to, 1)
}

#[test]
fn each_bad_field_gets_an_error_naming_it() {
    let s1 = "finite-horizon";
    let s3 = "replanning";
    let cases: Vec<(String, &str)> = vec![
        // Missing.
        (edit(s1, "steps = 15\n", ""), "steps"),
        (edit(s1, "lanes = 3\n", ""), "lanes"),
        (edit(s1, "horizon = 5\n", ""), "horizon"),
        // Unknown key.
        (edit(s1, "steps = 15", "steps = 15\nstpes = 15"), "stpes"),
        (
            edit(s1, "friction = 0.2", "friction = 0.2\nmass = 1.0"),
            "mass",
        ),
        // Wrong type.
        (edit(s1, "lanes = 3", "lanes = \"three\""), "lanes"),
        (edit(s1, "v_target = 1.0", "v_target = [1.0]"), "v_target"),
        (
            edit(s1, "learning_rate = 0.1", "learning_rate = \"fast\""),
            "planner.learning_rate",
        ),
        // Out of range.
        (edit(s1, "lanes = 3", "lanes = 9"), "lanes"),
        (edit(s1, "steps = 15", "steps = 0"), "steps"),
        (edit(s1, "horizon = 5", "horizon = 7"), "planner.horizon"),
        (
            edit(s1, "iterations = 100", "iterations = 0"),
            "planner.iterations",
        ),
        (
            edit(s1, "learning_rate = 0.1", "learning_rate = -0.1"),
            "planner.learning_rate",
        ),
        (edit(s1, "std = 0.04", "std = -0.04"), "robot.start.px.std"),
        (
            edit(s1, "mean = 0.8, std = 0.03", "mean = 1.8, std = 0.03"),
            "robot.start.v.max",
        ),
        (
            edit(s1, "collision = \"max\"", "collision = \"min\""),
            "planner.collision",
        ),
        (
            edit(
                s1,
                "plan_indexing = \"from-start\"",
                "plan_indexing = \"later\"",
            ),
            "planner.plan_indexing",
        ),
        (
            edit(
                s1,
                "true_weights = [5.0, 0.0, 0.0, 0.0, 6.0, 50.0, 50.0]",
                "true_weights = [5.0, 6.0, 50.0, 50.0]",
            ),
            "true_weights",
        ),
        (
            edit(
                s1,
                "true_weights = [5.0, 0.0, 0.0, 0.0, 6.0, 50.0, 50.0]",
                "true_weights = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]",
            ),
            "true_weights",
        ),
        (
            edit(
                s1,
                "inits = [[0.0, 0.0], [0.0, -0.65], [0.0, 0.65]]",
                "inits = []",
            ),
            "planner.inits",
        ),
        (
            edit(s1, "friction = 0.0", "friction = -1.0"),
            "cars[0].friction",
        ),
        // NaN and infinity.
        (edit(s1, "v_target = 1.0", "v_target = nan"), "v_target"),
        (
            edit(s1, "true_weights = [5.0, 0.0,", "true_weights = [5.0, nan,"),
            "true_weights[1]",
        ),
        (
            edit(s1, "start = [0.0, -0.6,", "start = [0.0, inf,"),
            "cars[0].start[1]",
        ),
        (
            edit(s1, "mean = -0.9, std = 0.02", "mean = nan, std = 0.02"),
            "robot.start.py.mean",
        ),
        // Hypotheses.
        (
            edit(
                s3,
                "probability = 0.5\nplan = [[0.0, 0.0], [0.7, 2.7]",
                "probability = 0.7\nplan = [[0.0, 0.0], [0.7, 2.7]",
            ),
            "cars[0].hypotheses",
        ),
        (edit(s3, "reveal = 3\n", ""), "cars[0].reveal"),
        (edit(s3, "reveal = 3", "reveal = 99"), "cars[0].reveal"),
        (
            edit(s3, "[0.7, 2.7]", "[0.7, nan]"),
            "cars[0].hypotheses[0].plan[1][1]",
        ),
        (
            edit(s3, "probability = 0.5", "probability = 1.5"),
            "cars[0].hypotheses[0].probability",
        ),
    ];
    for (text, field) in &cases {
        match Scenario::from_toml(text) {
            Ok(_) => panic!("accepted a file with a bad {field}"),
            Err(e) => {
                assert!(
                    e.field == *field || e.field.ends_with(&format!(".{field}")),
                    "expected the error to name `{field}`, got field `{}`: {e}",
                    e.field
                );
                assert!(e.to_string().contains(field), "{e}");
            }
        }
    }
    assert_eq!(cases.len(), 30);
}

#[test]
fn an_unknown_scenario_name_is_an_error_listing_the_builtins() {
    let e = Scenario::load("no-such-scenario").expect_err("unknown");
    let text = e.to_string();
    assert!(
        text.contains("finite-horizon") && text.contains("replanning"),
        "{text}"
    );
}

#[test]
fn a_scenario_files_time_step_and_lane_width_change_the_rollout() {
    let name = "finite-horizon";
    let paper = builtin(name);
    let start = paper.robot.start.nominal();
    let base = recorded(&paper, &paper.true_weights, start);
    let with_model = |table: &str| {
        Scenario::from_toml(&edit(
            name,
            "[robot]",
            &format!("[model]\n{table}\n\n[robot]"),
        ))
        .expect("valid")
    };
    // The forward distance of the robot and of the human in the first step.
    let advance = |r: &Rollout, of_robot: bool| {
        let s = &r.outcomes[0].steps;
        if of_robot {
            s[1].robot[1] - s[0].robot[1]
        } else {
            s[1].others[0][1] - s[0].others[0][1]
        }
    };

    // Half the time step: the world moves both cars about half as far per step (the
    // human at constant velocity exactly `v * dt`).
    let short = with_model("dt = 0.05");
    assert_eq!(short.car_model().dt, 0.05f32);
    let r = recorded(&short, &short.true_weights, start);
    assert_ne!(json(&r), json(&base));
    let ratio = advance(&r, true) / advance(&base, true);
    assert!((ratio - 0.5).abs() < 0.05, "robot: {ratio}");
    assert!((advance(&r, false) - 0.5 * 0.05).abs() < 1e-6);
    assert!((advance(&base, false) - 0.5 * 0.1).abs() < 1e-6);

    // Wider lanes: the lane centres move out to +-0.12, so the lane features of the same
    // start differ, and so does what a planner with lane terms in its cost (the paper's
    // surrogate; the true cost of scenario 1 has none) does.
    let wide = with_model("lane_width = 0.12");
    let r = recorded(&wide, &wide.true_weights, start);
    let (f_wide, f_base) = (
        &r.outcomes[0].steps[0].features,
        &base.outcomes[0].steps[0].features,
    );
    assert!((f_wide[1] - 10.0 * 0.12 * 0.12).abs() < 1e-6, "{f_wide:?}");
    assert!((f_base[1] - 10.0 * 0.1 * 0.1).abs() < 1e-6, "{f_base:?}");
    let paper_w = paper.paper_weights.clone().expect("paper surrogate");
    let controls = |sc: &Scenario| -> Vec<[f32; 2]> {
        let r = recorded(sc, &paper_w, start);
        r.outcomes[0].steps.iter().map(|s| s.control).collect()
    };
    assert_ne!(controls(&wide), controls(&paper));

    // A firmware trace records the model the world ran with, and replays to its controls.
    for (sc, dt, lane_width) in [(&short, 0.05f32, 0.1f32), (&wide, 0.1, 0.12)] {
        let trace = Trace::record(sc, &sc.true_weights, MathChoice::Libm, None).expect("records");
        assert_eq!((trace.model.dt, trace.model.lane_width), (dt, lane_width));
        assert_eq!(trace.model, sc.car_model());
        assert_eq!(trace.replay().expect("replays"), trace.controls());
    }
}
