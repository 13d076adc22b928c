//! Numbers that must not get through (issue 11, items 6, 7, 8, 11 and 12): physical
//! ranges, weights and starts that are not `f32` numbers, lists longer than their type,
//! a rollout that diverges, standard output that cannot be written, and error messages
//! that name the field and stay short.

use host_sim::scenario::{max_friction, max_speed, Scenario, BUILTIN};
use host_sim::world::{run, Run, RunError};
use std::process::{Command, Stdio};

fn host_sim(args: &[&str]) -> (Option<i32>, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_host-sim"))
        .args(args)
        .output()
        .expect("host-sim runs");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn temp(name: &str) -> std::path::PathBuf {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("host-sim-numbers-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir.join(name)
}

/// Scenario 1's file with `from` replaced by `to` (which must be there).
fn s1_with(from: &str, to: &str) -> String {
    let (_, text) = BUILTIN[0];
    assert!(text.contains(from), "{from}");
    text.replacen(from, to, 1)
}

fn field_of(text: &str) -> String {
    Scenario::from_toml(text).expect_err("refused").field
}

#[test]
fn friction_beyond_the_physical_bound_is_refused_naming_the_field() {
    // The paper's constants: 1 / (4 dt² acc_max) = 6.25.
    assert_eq!(max_friction(&Default::default()), 6.25);
    assert_eq!(max_speed(&Default::default(), 0.2), 25.0);
    for mu in ["30.0", "100.0", "6.26"] {
        let text = s1_with("friction = 0.2", &format!("friction = {mu}"));
        let e = Scenario::from_toml(&text).expect_err(mu);
        assert_eq!(e.field, "robot.friction", "{mu}: {e}");
        assert!(e.problem.contains("6.25"), "{e}");
    }
    // At the bound, with a start speed friction 6.25 allows (at most 1 / (2 dt mu) = 0.8).
    let at_bound = s1_with("friction = 0.2", "friction = 6.25").replace(
        "start.v = { mean = 0.8, std = 0.03, min = 0.7, max = 0.9 }",
        "start.v = { mean = 0.8 }",
    );
    assert!(Scenario::from_toml(&at_bound).is_ok());
    let e = Scenario::from_toml(&s1_with("friction = 0.2", "friction = 6.25")).expect_err("0.9");
    assert_eq!(e.field, "robot.start.v.max", "{e}");
    // The bound follows the model: a shorter step allows more friction.
    let short = s1_with("friction = 0.2", "friction = 24.0")
        .replace("[robot]", "[model]\ndt = 0.05\n\n[robot]")
        .replace(
            "start.v = { mean = 0.8, std = 0.03, min = 0.7, max = 0.9 }",
            "start.v = { mean = 0.4 }",
        );
    assert!(Scenario::from_toml(&short).is_ok());
    // Another car's friction, and start speeds friction would reverse.
    assert_eq!(
        field_of(&s1_with("friction = 0.0", "friction = 30.0")),
        "cars[0].friction"
    );
    let fast = s1_with(
        "start.v = { mean = 0.8, std = 0.03, min = 0.7, max = 0.9 }",
        "start.v = { mean = 1e6 }",
    );
    assert_eq!(field_of(&fast), "robot.start.v.mean");
    let backwards = s1_with(
        "start.v = { mean = 0.8, std = 0.03, min = 0.7, max = 0.9 }",
        "start.v = { mean = 0.8, std = 0.03, max = 0.9 }",
    );
    assert_eq!(field_of(&backwards), "robot.start.v.min");
    assert_eq!(
        field_of(&s1_with(
            "start = [0.0, -0.6, 0.5, 1.5707963267948966]\nfriction = 0.0",
            "start = [0.0, -0.6, -0.5, 1.5707963267948966]\nfriction = 0.2"
        )),
        "cars[0].start[2]"
    );
}

#[test]
fn at_the_physical_bounds_every_rollout_stays_finite() {
    // The extremes the checks allow, each alone and together: the rollout is finite.
    let cases = [
        s1_with("friction = 0.2", "friction = 6.25").replace(
            "start.v = { mean = 0.8, std = 0.03, min = 0.7, max = 0.9 }",
            "start.v = { mean = 0.8 }",
        ),
        s1_with(
            "start.v = { mean = 0.8, std = 0.03, min = 0.7, max = 0.9 }",
            "start.v = { mean = 25.0 }",
        ),
        s1_with("friction = 0.2", "friction = 0.25").replace(
            "[robot]",
            "[model]\ndt = 1.0\nacc_min = -100.0\nacc_max = 1.0\nsteer_max = 100.0\n\n[robot]",
        ),
        s1_with("friction = 0.0", "friction = 6.25"),
    ];
    for text in &cases {
        let sc = Scenario::from_toml(text).expect("valid");
        for weights in [
            sc.true_weights.clone(),
            sc.paper_weights.clone().expect("paper"),
        ] {
            let r = run(&Run::new(&sc, &weights, sc.robot.start.nominal())).expect("runs");
            assert!(r.true_cost.is_finite(), "{text}");
        }
    }
}

#[test]
fn a_diverging_car_rollout_is_an_error_not_a_nan() {
    // Past the checks (the fields are public): friction 30 diverges.
    let mut sc = Scenario::builtin("finite-horizon").expect("s1");
    sc.robot.friction = 30.0;
    let e = run(&Run::new(&sc, &sc.true_weights, sc.robot.start.nominal())).expect_err("NaN");
    assert!(matches!(e, RunError::Diverged(_)), "{e}");
    assert!(e.to_string().contains("NaN"), "{e}");
}

#[test]
fn the_command_line_refuses_an_unphysical_file_with_exit_1() {
    let path = temp("friction30.toml");
    std::fs::write(&path, s1_with("friction = 0.2", "friction = 30.0")).expect("write");
    let (code, out, err) = host_sim(&["run", "--scenario", path.to_str().expect("utf-8")]);
    assert_eq!(code, Some(1), "{out}{err}");
    assert!(err.contains("field `robot.friction`"), "{err}");
    assert!(!out.contains("NaN"), "{out}");
}

#[test]
fn true_weights_must_not_be_negative_surrogates_may() {
    let text = s1_with(
        "true_weights = [5.0, 0.0, 0.0, 0.0, 6.0, 50.0, 50.0]",
        "true_weights = [5.0, 0.0, 0.0, 0.0, 6.0, 50.0, -50.0]",
    );
    let e = Scenario::from_toml(&text).expect_err("negative");
    assert_eq!(e.field, "true_weights[6]", "{e}");
    // The paper's surrogate of scenario 1 has a negative weight and still runs.
    let (code, out, err) = host_sim(&["run", "--scenario", "finite-horizon", "--weights", "paper"]);
    assert_eq!(code, Some(0), "{out}{err}");
    let (code, _, err) = host_sim(&[
        "run",
        "--scenario",
        "finite-horizon",
        "--weights",
        "1,-1,0,0,0,1,1",
    ]);
    assert_eq!(code, Some(0), "{err}");
}

#[test]
fn weights_that_are_no_f32_are_refused_with_the_reason() {
    for (weights, reason) in [
        ("1e39,0,0,0,6,50,50", "not a finite f32"),
        ("=-1e39,0,0,0,6,50,50", "not a finite f32"),
        ("1e-300,0,0,0,6,50,50", "becomes zero in f32"),
        ("1e-40,0,0,0,6,50,50", "becomes subnormal in f32"),
    ] {
        let arg = match weights.strip_prefix('=') {
            Some(w) => format!("--weights={w}"),
            None => format!("--weights={weights}"),
        };
        let (code, out, err) = host_sim(&["run", "--scenario", "finite-horizon", &arg]);
        assert_eq!(code, Some(1), "{weights}: {out}{err}");
        assert!(
            err.contains(reason) && err.contains("weight 0"),
            "{weights}: {err}"
        );
        assert!(out.is_empty(), "{weights}: {out}");
    }
    for (tw, reason) in [("1e-300", "zero"), ("1e-39", "subnormal")] {
        let text = s1_with("true_weights = [5.0,", &format!("true_weights = [{tw},"));
        let e = Scenario::from_toml(&text).expect_err(tw);
        assert_eq!(e.field, "true_weights[0]", "{e}");
        assert!(e.problem.contains(reason), "{e}");
    }
}

#[test]
fn an_extreme_start_is_refused_naming_the_component() {
    for (start, component) in [
        ("0,-0.9,3e38,1.57", "`v`"),
        ("0,-0.9,1e6,1.57", "`v`"),
        ("0,-0.9,-1,1.57", "`v`"),
        ("1e30,-0.9,0.8,1.57", "`px`"),
        ("0,-0.9,0.8,1e39", "finite"),
    ] {
        let (code, out, err) = host_sim(&["run", "--scenario", "finite-horizon", "--start", start]);
        assert_eq!(code, Some(1), "{start}: {out}{err}");
        assert!(
            err.contains("--start") && err.contains(component),
            "{start}: {err}"
        );
    }
}

#[test]
fn lists_longer_than_their_type_are_refused_naming_the_field() {
    let (_, s3) = BUILTIN[2];
    let cases = [
        (
            s1_with(
                "start = [0.0, -0.6, 0.5, 1.5707963267948966]",
                "start = [0.0, -0.6, 0.5, 1.5707963267948966, 99.0]",
            ),
            "cars[0].start",
        ),
        (
            s1_with(
                "start = [0.0, -0.6, 0.5, 1.5707963267948966]",
                "start = [0.0, -0.6, 0.5]",
            ),
            "cars[0].start",
        ),
        (
            s1_with(
                "friction = 0.0",
                "friction = 0.0\nplan = [[1.0, 2.0, 3.0, 4.0]]",
            ),
            "cars[0].plan[0]",
        ),
        (
            s1_with(
                "inits = [[0.0, 0.0], [0.0, -0.65]",
                "inits = [[0.0, 0.0, 7.0], [0.0, -0.65]",
            ),
            "planner.inits[0]",
        ),
        (
            s3.replacen(
                "plan = [[0.0, 0.0], [0.7, 2.7],",
                "plan = [[0.0, 0.0], [0.7, 2.7, 1.0],",
                1,
            ),
            "cars[0].hypotheses[0].plan[1]",
        ),
    ];
    for (text, field) in cases {
        let e = Scenario::from_toml(&text).expect_err(field);
        assert_eq!(e.field, field, "{e}");
        assert!(e.problem.contains("exactly"), "{e}");
    }
}

#[test]
fn a_full_disk_is_a_write_error_with_exit_1_for_every_command() {
    let trace = temp("t.trace");
    let commands: [&[&str]; 6] = [
        &["list"],
        &["show", "--scenario", "finite-horizon"],
        &["run", "--scenario", "finite-horizon"],
        &["run", "--scenario", "finite-horizon", "--json", "-"],
        &["trace", "--scenario", "finite-horizon", "--out", "-"],
        &[
            "trace",
            "--scenario",
            "finite-horizon",
            "--out",
            trace.to_str().expect("utf-8"),
        ],
    ];
    for args in commands {
        let full = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .expect("/dev/full");
        let out = Command::new(env!("CARGO_BIN_EXE_host-sim"))
            .args(args)
            .stdout(full)
            .output()
            .expect("runs");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(
            err.contains("cannot write to standard output: No space left on device"),
            "{args:?}: {err}"
        );
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}

#[test]
fn a_closed_pipe_ends_quietly_with_exit_0() {
    for args in [
        &["run", "--scenario", "replanning"][..],
        &["run", "--scenario", "finite-horizon", "--json", "-"][..],
        &["trace", "--scenario", "finite-horizon", "--out", "-"][..],
    ] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_host-sim"))
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawns");
        // The reader goes away before the first line is written (the rollout takes
        // milliseconds): every write then fails with EPIPE.
        drop(child.stdout.take());
        let out = child.wait_with_output().expect("ends");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "{args:?}: {err}");
        // With `--json -` the summary goes to stderr; no error, no panic either way.
        assert!(
            !err.contains("panicked") && !err.contains("host-sim:"),
            "{args:?}: {err}"
        );
    }
}

/// A standard error whose reader is gone before the program starts: every write to it
/// fails with EPIPE (`eprintln!` panics on that, exit 101).
fn closed_stderr() -> std::io::PipeWriter {
    let (reader, writer) = std::io::pipe().expect("a pipe");
    drop(reader);
    writer
}

#[test]
fn a_closed_standard_error_is_no_panic() {
    // (arguments, expected exit code, whether standard output must be JSON)
    let cases: [(&[&str], i32, bool); 4] = [
        // The summary goes to standard error with `--json -`.
        (
            &["run", "--scenario", "finite-horizon", "--json", "-"],
            0,
            true,
        ),
        // A usage error, and a failure: `error: ...` goes nowhere, the code stays.
        (
            &["run", "--scenario", "finite-horizon", "--math", "nope"],
            2,
            false,
        ),
        (&["run", "--scenario", "/nonexistent/s.toml"], 1, false),
        (
            &[
                "run",
                "--scenario",
                "finite-horizon",
                "--weights",
                "/nonexistent.json",
            ],
            1,
            false,
        ),
    ];
    for (args, code, json) in cases {
        let out = Command::new(env!("CARGO_BIN_EXE_host-sim"))
            .args(args)
            .stdout(Stdio::piped())
            .stderr(closed_stderr())
            .output()
            .expect("runs");
        assert_eq!(out.status.code(), Some(code), "{args:?}");
        if json {
            let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
            assert!(v.get("outcomes").is_some(), "{args:?}");
        }
    }
}

#[test]
fn a_syntax_error_names_the_key_never_the_value() {
    for (line, field) in [
        ("steps = 15.5.5", "steps"),
        ("steps = 15 5", "steps"),
        ("v_target = 1.0 x", "v_target"),
    ] {
        let (_, s1) = BUILTIN[0];
        let text = s1.replacen(
            if field == "steps" {
                "steps = 15"
            } else {
                "v_target = 1.0"
            },
            line,
            1,
        );
        let e = Scenario::from_toml(&text).expect_err(line);
        assert_eq!(e.field, field, "{line}: {e}");
    }
    // In a table: the table's path, then the key.
    let text = s1_with("friction = 0.2", "friction = 0.2 0.3");
    assert_eq!(field_of(&text), "robot.friction");
    let text = s1_with("learning_rate = 0.1", "learning_rate = 0.1.5");
    assert_eq!(field_of(&text), "planner.learning_rate");
}

#[test]
fn a_deeply_nested_file_gets_a_short_message() {
    let path = temp("deep.toml");
    let deep = format!(
        "name = \"x\"\nextra = {}{}\n",
        "[".repeat(100_000),
        "]".repeat(100_000)
    );
    std::fs::write(&path, &deep).expect("write");
    let (code, _, err) = host_sim(&["run", "--scenario", path.to_str().expect("utf-8")]);
    assert_eq!(code, Some(1), "{}", &err[..err.len().min(500)]);
    assert!(err.len() < 2_000, "{} bytes of stderr", err.len());
    // A long line in a message is cut, the cut marked.
    let long = host_sim::scenario::capped(&"x".repeat(10_000));
    assert!(long.chars().count() <= 1 + host_sim::scenario::MAX_MESSAGE_LINE);
    assert!(long.ends_with('…'));
}
