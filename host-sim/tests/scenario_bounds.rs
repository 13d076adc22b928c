//! Scenario files that load but would be wrong, refused at load for every consumer,
//! naming the field: names that are not one word of the safe characters (a space, a
//! line break, a NUL, `*/`), constants that `f32` turns into 0 or a subnormal (`dt =
//! 1e-300`: a robot that never moves), and a rollout whose planner work would take
//! hours (refused naming the product, allowed with `[planner] max_work`).

use host_sim::scenario::{Scenario, DEFAULT_MAX_WORK};

fn builtin_text() -> String {
    std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenarios/finite-horizon.toml"
    ))
    .expect("scenario file")
}

/// The error of the scenario 1 file with `from` replaced by `to`.
fn refused(from: &str, to: &str) -> host_sim::scenario::Error {
    let text = builtin_text();
    assert!(text.contains(from), "{from:?}");
    Scenario::from_toml(&text.replacen(from, to, 1)).expect_err(to)
}

#[test]
fn names_that_are_not_one_safe_word_are_refused_at_load() {
    for bad in [
        "finite horizon",
        "finite\\nhorizon",
        "finite\\u0000horizon",
        "x */ y",
        "1st",
        "",
    ] {
        let e = refused("name = \"finite-horizon\"", &format!("name = \"{bad}\""));
        assert_eq!(e.field, "name", "{bad:?}: {e}");
        assert!(e.to_string().contains("ASCII letters"), "{e}");
    }
    let e = refused("name = \"human\"", "name = \"the human\"");
    assert_eq!(e.field, "cars[0].name", "{e}");
    // The shipped names load.
    Scenario::from_toml(&builtin_text()).expect("scenario 1 loads");
}

#[test]
fn constants_that_f32_turns_into_zero_or_a_subnormal_are_refused() {
    let e = refused("friction = 0.2", "friction = 1e-300");
    assert_eq!(e.field, "robot.friction", "{e}");
    assert!(e.to_string().contains("in f32"), "{e}");
    let text = builtin_text() + "\n[model]\ndt = 1e-300\n";
    let e = Scenario::from_toml(&text).expect_err("dt 1e-300");
    assert_eq!(e.field, "model.dt", "{e}");
    let text = builtin_text() + "\n[model]\ndt = 1e-5\n";
    let e = Scenario::from_toml(&text).expect_err("dt 1e-5");
    assert_eq!(e.field, "model.dt", "{e}");
    let text = builtin_text() + "\n[model]\ndt = 0.05\n";
    Scenario::from_toml(&text).expect("dt 0.05 loads");
}

#[test]
fn a_rollout_of_hours_is_refused_naming_the_product_unless_the_scenario_allows_it() {
    let text = builtin_text()
        .replacen("steps = 15", "steps = 10000", 1)
        .replacen("iterations = 100", "iterations = 100000", 1)
        .replacen(
            "inits = [[0.0, 0.0], [0.0, -0.65], [0.0, 0.65]]",
            "inits = [[0.0, 0.0], [0.0, -0.65], [0.0, 0.65], [0.1, 0.0], [0.1, 0.1], \
             [0.1, -0.1], [0.2, 0.0], [0.2, 0.1]]",
            1,
        );
    let e = Scenario::from_toml(&text).expect_err("8e9 iterations");
    assert_eq!(e.field, "planner", "{e}");
    let m = e.to_string();
    assert!(
        m.contains("steps 10000 x starts 8 x iterations 100000 x horizon 5 = 40000000000"),
        "{m}"
    );
    assert!(m.contains("max_work = 40000000000"), "{m}");
    let allowed = text.replacen(
        "plan_indexing = \"from-start\"",
        "plan_indexing = \"from-start\"\nmax_work = 40000000000",
        1,
    );
    let s = Scenario::from_toml(&allowed).expect("allowed explicitly");
    assert_eq!(s.planner.max_work, Some(40_000_000_000));
    // The shipped scenario is far below the bound.
    assert!(host_sim::scenario::planner_work(15, 3, 100, 5) < DEFAULT_MAX_WORK);
}

#[test]
fn a_uniform_start_component_covers_its_interval_and_is_checked() {
    use host_sim::Task as _;
    let text = builtin_text().replacen(
        "start.h = { mean = 1.5707963267948966 }",
        "start.h = { uniform = true, min = 1.0, max = 2.0, mean = 1.5 }",
        1,
    );
    let s = Scenario::from_toml(&text).expect("a uniform heading loads");
    let h: Vec<f32> = (0..400).map(|seed| s.sample_start(seed)[3]).collect();
    assert!(
        h.iter().all(|x| (1.0..=2.0).contains(x)),
        "inside [min, max]"
    );
    let below = |t: f32| h.iter().filter(|x| **x < t).count();
    // Uniform: about a quarter below 1.25 and half below 1.5 (400 draws).
    assert!((70..=130).contains(&below(1.25)), "{}", below(1.25));
    assert!((170..=230).contains(&below(1.5)), "{}", below(1.5));
    assert!(below(1.05) > 0 && below(1.95) < 400, "reaches both ends");
    // The same seed, the same start.
    assert_eq!(s.sample_start(7), s.sample_start(7));
    // The canonical text keeps it.
    assert!(s.to_toml().contains("uniform = true"), "{}", s.to_toml());
    for (bad, field) in [
        (
            "{ uniform = true, min = 2.0, max = 2.0, mean = 2.0 }",
            "robot.start.h",
        ),
        ("{ uniform = true, mean = 1.5 }", "robot.start.h"),
        (
            "{ uniform = true, std = 0.1, min = 1.0, max = 2.0, mean = 1.5 }",
            "robot.start.h.std",
        ),
    ] {
        let text = builtin_text().replacen(
            "start.h = { mean = 1.5707963267948966 }",
            &format!("start.h = {bad}"),
            1,
        );
        let e = Scenario::from_toml(&text).expect_err(bad);
        assert_eq!(e.field, field, "{bad}: {e}");
    }
}
