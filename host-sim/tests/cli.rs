//! The `host-sim` command line: output, the JSON interface, and errors.

use std::process::Command;

fn host_sim(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_host-sim"))
        .args(args)
        .output()
        .expect("host-sim runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn temp(name: &str) -> std::path::PathBuf {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("host-sim-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir.join(name)
}

#[test]
fn run_prints_a_summary_and_writes_the_json_interface() {
    let path = temp("s3.json");
    let p = path.to_str().expect("utf-8");
    let (ok, out, err) = host_sim(&["run", "--scenario", "replanning", "--json", p]);
    assert!(ok, "{err}");
    assert!(out.contains("true cost: "), "{out}");
    assert!(
        out.contains("outcome A") && out.contains("outcome B"),
        "{out}"
    );
    assert!(out.contains("us per step"), "{out}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).expect("written")).expect("JSON");
    assert_eq!(v["scenario"], "replanning");
    assert!(v["true_cost"].as_f64().is_some());
    assert_eq!(v["weights"].as_array().map(Vec::len), Some(6));
    let outcomes = v["outcomes"].as_array().expect("outcomes");
    assert_eq!(outcomes.len(), 2);
    for o in outcomes {
        assert!(o["true_cost"].as_f64().is_some());
        let steps = o["steps"].as_array().expect("steps");
        assert_eq!(steps.len(), 20);
        let s = &steps[5];
        assert_eq!(s["t"], 5);
        assert_eq!(s["robot"].as_array().map(Vec::len), Some(4));
        assert_eq!(s["control"].as_array().map(Vec::len), Some(2));
        assert!(s["cost"].as_f64().is_some());
        assert_eq!(s["features"].as_array().map(Vec::len), Some(6));
        assert_eq!(s["others"].as_array().map(Vec::len), Some(2));
    }
    let mean = 0.5
        * (outcomes[0]["true_cost"].as_f64().unwrap_or(0.0)
            + outcomes[1]["true_cost"].as_f64().unwrap_or(0.0));
    let total = v["true_cost"].as_f64().unwrap_or(f64::NAN);
    assert!((total - mean).abs() <= 1e-15 * mean, "{total} vs {mean}");
}

#[test]
fn json_to_stdout_and_given_weights_and_start() {
    let (ok, out, err) = host_sim(&[
        "run",
        "--scenario",
        "finite-horizon",
        "--weights",
        "0.2196,0.0118,-0.3438,0.0469,0.0636,0.5414,0.7308",
        "--start",
        "0.01,-0.9,0.8,1.5707964",
        "--json",
        "-",
    ]);
    assert!(ok, "{err}");
    // Standard output is the JSON alone (`| jq .` works); the summary goes to stderr.
    let v: serde_json::Value = serde_json::from_str(&out).expect("stdout is JSON only");
    assert!(err.contains("true cost"), "{err}");
    // f32 values are written in their shortest round-trip form.
    assert_eq!(v["start"][0].as_f64().map(|x| x as f32), Some(0.01f32));
    assert_eq!(v["outcomes"][0]["steps"].as_array().map(Vec::len), Some(15));
}

#[test]
fn seeds_sample_the_start_and_repeat() {
    let a = host_sim(&["run", "--scenario", "local-opt", "--seed", "4", "--wind"]);
    let b = host_sim(&["run", "--scenario", "local-opt", "--seed", "4", "--wind"]);
    assert!(a.0, "{}", a.2);
    let first = |s: &str| s.lines().next().unwrap_or("").to_owned();
    assert_eq!(first(&a.1), first(&b.1), "same seed, same start");
    assert!(a.1.contains("wind"));
    let c = host_sim(&["run", "--scenario", "local-opt", "--seed", "5"]);
    assert_ne!(first(&a.1), first(&c.1));
}

#[test]
fn bad_input_gets_a_clear_message_and_a_failure_exit() {
    let cases: [(&[&str], &str); 5] = [
        (&["run", "--scenario", "nope"], "no scenario `nope`"),
        (
            &["run", "--scenario", "finite-horizon", "--weights", "1,2"],
            "7 features",
        ),
        (
            &["run", "--scenario", "finite-horizon", "--weights", "x"],
            "expected `true`",
        ),
        (
            &["run", "--scenario", "finite-horizon", "--math", "quad"],
            "--math",
        ),
        (
            &[
                "run",
                "--scenario",
                "finite-horizon",
                "--weights",
                "/no/such.json",
            ],
            "cannot read",
        ),
    ];
    for (args, message) in cases {
        let (ok, _, err) = host_sim(args);
        assert!(!ok, "{args:?} must fail");
        assert!(err.contains(message), "{args:?}: {err}");
    }
    let bad = temp("bad.toml");
    std::fs::write(&bad, "name = \"x\"\nlanes = 3\n").expect("write");
    let (ok, _, err) = host_sim(&["run", "--scenario", bad.to_str().expect("utf-8")]);
    assert!(!ok && err.contains("missing field"), "{err}");
}

#[test]
fn list_and_show() {
    let (ok, out, _) = host_sim(&["list"]);
    assert!(ok);
    for name in ["finite-horizon", "local-opt", "replanning"] {
        assert!(out.contains(name));
    }
    let (ok, out, _) = host_sim(&["show", "--scenario", "replanning"]);
    assert!(ok);
    assert!(
        out.contains("reveal = 3") && out.contains("lanes = 2"),
        "{out}"
    );
}

/// Runs host-sim and returns (exit code, stdout, stderr).
fn host_sim_code(args: &[&str]) -> (Option<i32>, String, String) {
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

#[test]
fn json_to_stdout_stays_json_with_a_plot_and_a_comparison() {
    let plot = temp("fh.svg");
    let (ok, out, err) = host_sim(&[
        "run",
        "--scenario",
        "finite-horizon",
        "--weights",
        "paper",
        "--compare-true",
        "--plot",
        plot.to_str().expect("utf-8"),
        "--json",
        "-",
    ]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("stdout is JSON only");
    assert_eq!(v["scenario"], "finite-horizon");
    assert!(err.contains("wrote") && err.contains("true cost"), "{err}");
    // The baseline's panel is named for its weights, not "true cost: true cost …".
    let svg = std::fs::read_to_string(&plot).expect("the plot");
    assert!(
        svg.contains("true weights"),
        "no panel names the true weights"
    );
    assert!(
        !svg.contains("true cost  \u{2014}  true cost"),
        "a title says true cost twice"
    );
}

#[test]
fn seed_k_starts_where_the_tuners_first_start_of_seed_k_does() {
    let (ok, out, err) = host_sim(&[
        "run",
        "--scenario",
        "local-opt",
        "--seed",
        "3",
        "--json",
        "-",
    ]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("JSON");
    let sc = host_sim::Scenario::builtin("local-opt").expect("s2");
    let want = host_sim::world::sample_start(&sc, host_sim::task::start_seed(3, 0));
    let got: Vec<f32> = v["start"]
        .as_array()
        .expect("start")
        .iter()
        .map(|x| x.as_f64().expect("number") as f32)
        .collect();
    assert_eq!(got, want.to_vec());
}

#[test]
fn a_result_file_replays_its_own_starts_and_reproduces_its_fitness_bit_for_bit() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../results/local-opt.json");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root).expect("result")).expect("JSON");
    let best = v["best"]["fitness"].as_f64().expect("fitness");
    let (ok, out, err) = host_sim(&["run", "--scenario", "local-opt", "--weights", root]);
    assert!(ok, "{err}");
    assert!(out.contains("reproduced bit for bit"), "{out}");
    let line = out
        .lines()
        .find(|l| l.starts_with("fitness (mean true cost"))
        .expect("fitness line");
    let printed: f64 = line
        .rsplit(' ')
        .next()
        .expect("value")
        .parse()
        .expect("f64");
    assert_eq!(printed.to_bits(), best.to_bits(), "{line}");
    // The summary's start is the result's first start, at full precision.
    let first = v["starts"][0][1].as_f64().expect("start") as f32;
    assert!(out.contains(&format!("{first}")), "{out}");
}

#[test]
fn a_result_whose_fitness_does_not_reproduce_is_a_failure() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../results/local-opt.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root).expect("result")).expect("JSON");
    let best = v["best"].clone();
    for e in v["evaluations"].as_array_mut().expect("evaluations") {
        if *e == best {
            e["fitness"] = 0.001.into();
        }
    }
    v["best"]["fitness"] = 0.001.into();
    let forged = temp("forged.json");
    std::fs::write(&forged, serde_json::to_string(&v).expect("json")).expect("written");
    let (ok, out, err) = host_sim(&["run", "--weights", forged.to_str().expect("utf-8")]);
    assert!(!ok, "a fitness that does not reproduce fails the run");
    assert!(out.contains("(differs)"), "the numbers are printed: {out}");
    assert!(err.contains("is not reproduced"), "{err}");
    // In another math the fitness is expected to differ: said, not a failure.
    let (ok, out, err) = host_sim(&[
        "run",
        "--weights",
        forged.to_str().expect("utf-8"),
        "--math",
        "libm",
    ]);
    assert!(ok, "{err}");
    assert!(out.contains("differs: math libm"), "{out}");
}

#[test]
fn compare_true_prints_the_true_weights_cost_and_refuses_the_true_weights() {
    let (ok, out, err) = host_sim(&[
        "run",
        "--scenario",
        "finite-horizon",
        "--weights",
        "paper",
        "--compare-true",
    ]);
    assert!(ok, "{err}");
    assert!(
        out.contains("true weights from the same start: true cost"),
        "{out}"
    );
    let (code, out, err) =
        host_sim_code(&["run", "--scenario", "finite-horizon", "--compare-true"]);
    assert_eq!(code, Some(2), "{out}{err}");
    assert!(err.starts_with("error: --compare-true"), "{err}");
}

#[test]
fn arguments_are_checked_before_any_rollout() {
    for (args, message, exit) in [
        (vec!["--plot", "x.jpg"], "--plot x.jpg", 2),
        (vec!["--plot", "/no/such/folder/x.svg"], "no folder", 1),
        (vec!["--json", "/no/such/folder/x.json"], "no folder", 1),
    ] {
        let mut all = vec!["run", "--scenario", "replanning"];
        all.extend(args);
        let (code, out, err) = host_sim_code(&all);
        assert_eq!(code, Some(exit), "{out}{err}");
        assert!(out.is_empty(), "no rollout ran: {out}");
        assert!(err.starts_with("error: ") && err.contains(message), "{err}");
    }
    let (code, _, err) = host_sim_code(&[
        "trace",
        "--scenario",
        "finite-horizon",
        "-o",
        "/no/such/t.txt",
    ]);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.starts_with("error: --out /no/such/t.txt"), "{err}");
}

#[test]
fn conventions_value_enums_quiet_and_version() {
    let (code, out, _) = host_sim_code(&["run", "--help"]);
    assert_eq!(code, Some(0));
    assert!(
        out.contains("libm") && out.contains("f64") && out.contains("-q, --quiet"),
        "{out}"
    );
    let (code, out, _) = host_sim_code(&["--version"]);
    assert_eq!(code, Some(0));
    assert!(out.contains("git commit"), "{out}");
    let (code, _, err) = host_sim_code(&["run", "--scenario", "finite-horizon", "--math", "quad"]);
    assert_eq!(code, Some(2));
    assert!(err.starts_with("error:"), "{err}");
    let (code, out, err) = host_sim_code(&["run", "--scenario", "nope"]);
    assert_eq!(code, Some(1));
    assert!(out.is_empty() && err.starts_with("error: "), "{err}");
    let (ok, out, err) = host_sim(&["run", "-q", "--scenario", "finite-horizon"]);
    assert!(ok && out.is_empty(), "{out}{err}");
}

#[test]
fn list_and_show_say_that_built_ins_are_compiled_in_and_how_to_use_a_file() {
    let (ok, out, err) = host_sim(&["list"]);
    assert!(ok, "{err}");
    assert!(
        out.contains("finite-horizon") && !out.contains("compiled"),
        "{out}"
    );
    assert!(
        err.contains("compiled into this program") && err.contains("--scenario"),
        "{err}"
    );
    let (ok, out, err) = host_sim(&["show", "--scenario", "finite-horizon"]);
    assert!(ok, "{err}");
    assert!(
        out.starts_with("name = "),
        "the TOML alone on stdout: {out}"
    );
    assert!(
        err.contains("built in") && err.contains("--scenario my-finite-horizon.toml"),
        "{err}"
    );
}
