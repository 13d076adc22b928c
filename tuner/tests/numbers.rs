//! Issue 11, the tuner's side of items 6, 9, 10, 11 and 12: a diverging rollout is a
//! recorded worst fitness, bake refuses names that would inject code or collide and
//! writes its pair both-or-neither even under SIGKILL, standard output errors, and the
//! small things (`--budget 1`, a settings mismatch, `--out` a directory).

use host_sim::scenario::Scenario;
use std::os::unix::process::ExitStatusExt as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use tuner::search::{Problem, Search, Settings, DIVERGED_FITNESS, KILL_AT_VAR};
mod support;
use support::{data, s, text, tuner};

fn dir(name: &str) -> PathBuf {
    support::dir("numbers", name)
}

/// A copy of the checked-in result `pendulum-balance.json` in `d` named `file`, its
/// scenario renamed `scenario`.
fn pendulum_result(d: &Path, file: &str, scenario: &str) -> PathBuf {
    let t = std::fs::read_to_string(data("pendulum-balance.json")).expect("checked-in result");
    let mut v: serde_json::Value = serde_json::from_str(&t).expect("json");
    v["scenario"] = serde_json::Value::String(scenario.into());
    let p = d.join(file);
    std::fs::write(&p, serde_json::to_string_pretty(&v).expect("json")).expect("write");
    p
}

// ---- item 6: a diverging rollout inside a search ----

#[test]
fn a_diverging_rollout_is_the_worst_finite_fitness_and_a_baseline_that_diverges_is_refused() {
    let mut sc = Scenario::builtin("finite-horizon").expect("s1");
    // Past the file's checks (the fields are public): friction 30 diverges.
    sc.robot.friction = 30.0;
    let settings = Settings::paper("finite-horizon");
    let problem = Problem::with_scenario(sc, &settings);
    let w = tuner::search::normalize(&[5.0, 0.0, 0.0, 0.0, 6.0, 50.0, 50.0]);
    let f = problem.fitness(&[w]).expect("a fitness, not an error");
    assert_eq!(f, vec![DIVERGED_FITNESS]);
    assert!(DIVERGED_FITNESS.is_finite() && DIVERGED_FITNESS < 1e9);
    // The true weights themselves diverge: no search.
    let e = Search::with_problem(settings, problem).expect_err("diverged baseline");
    assert!(e.to_string().contains("diverge"), "{e}");
}

#[test]
fn a_result_with_a_diverged_evaluation_reads_back() {
    let t = std::fs::read_to_string(data("pendulum-balance.json")).expect("checked-in result");
    let mut v: serde_json::Value = serde_json::from_str(&t).expect("json");
    let evals = v["evaluations"].as_array_mut().expect("evaluations");
    let last = evals.len() - 1;
    evals[last]["fitness"] = serde_json::json!(DIVERGED_FITNESS);
    let text = serde_json::to_string(&v).expect("json");
    assert!(!text.contains("\"fitness\":null"));
    let r = tuner::result::SearchResult::parse(&text).expect("reads");
    assert_eq!(r.evaluations[last].fitness, DIVERGED_FITNESS);
}

// ---- item 9: names in bake ----

#[test]
fn bake_refuses_names_that_would_inject_code_naming_the_rule() {
    let d = dir("inject");
    for (i, name) in [
        "x */ int evil; /*",
        "x\npub fn evil() {}",
        "x\"y",
        "-x",
        "café",
    ]
    .iter()
    .enumerate()
    {
        let r = pendulum_result(&d, &format!("r{i}.json"), name);
        let (rs, h) = (d.join(format!("o{i}.rs")), d.join(format!("o{i}.h")));
        let o = tuner(&["bake", s(&r), "--rust", s(&rs), "--header", s(&h)]);
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{name:?}: {err}");
        assert!(
            err.contains("scenario name") && err.contains("starting with a letter"),
            "{name:?}: {err}"
        );
        assert!(!rs.exists() && !h.exists(), "{name:?}: files written");
    }
    // Names of the allowed alphabet pass the checks and give their constant (read
    // without a rollout: the car's program cannot roll a pendulum out, so its `bake`
    // refuses this file for that reason, after the names).
    let r = pendulum_result(&d, "ok.json", "My-scenario_2.b");
    let baked = tuner::bake::read_with_registry(&host_sim::Registry::car(), &[r]).expect("reads");
    assert!(tuner::bake::generate(&baked).0.contains("MY_SCENARIO_2_B"));
}

#[test]
fn bake_refuses_names_that_give_the_same_constant_naming_both() {
    let d = dir("collide");
    for (a, b, constant) in [("my-s", "my_s", "MY_S"), ("a", "a-len", "OCD_A_LEN")] {
        let ra = pendulum_result(&d, &format!("{a}.json"), a);
        let rb = pendulum_result(&d, &format!("{b}.json"), b);
        let (rs, h) = (d.join("o.rs"), d.join("o.h"));
        let o = tuner(&["bake", s(&ra), s(&rb), "--rust", s(&rs), "--header", s(&h)]);
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(
            err.contains(&format!("`{a}`")) && err.contains(&format!("`{b}`")),
            "{err}"
        );
        assert!(err.contains(constant), "{err}");
        assert!(!rs.exists() && !h.exists());
    }
    // The car's results too: scenario 1's result under two colliding names.
    let t = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../results/finite-horizon.json"),
    )
    .expect("shipped result");
    let mut paths = Vec::new();
    for name in ["fh-1", "fh_1"] {
        let mut v: serde_json::Value = serde_json::from_str(&t).expect("json");
        v["scenario"] = serde_json::Value::String(name.into());
        let p = d.join(format!("car-{name}.json"));
        std::fs::write(&p, serde_json::to_string(&v).expect("json")).expect("write");
        paths.push(p);
    }
    let (rs, h) = (d.join("car.rs"), d.join("car.h"));
    let o = tuner(&[
        "bake",
        s(&paths[0]),
        s(&paths[1]),
        "--rust",
        s(&rs),
        "--header",
        s(&h),
    ]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("`fh-1`") && err.contains("`fh_1`") && err.contains("FH_1"),
        "{err}"
    );
}

// ---- item 10: the pair under SIGKILL ----

/// The bake of `results` to `rs`, `h`, killed at kill point `kill_at` if given.
fn bake_killed_at(results: &[&Path], rs: &Path, h: &Path, kill_at: Option<usize>) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_tuner"));
    cmd.arg("bake");
    for r in results {
        cmd.arg(r);
    }
    cmd.args(["--rust", s(rs), "--header", s(h)])
        .env_remove(KILL_AT_VAR);
    if let Some(n) = kill_at {
        cmd.env(KILL_AT_VAR, n.to_string());
    }
    cmd.output().expect("tuner runs")
}

fn tmp_files(d: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(d)
        .expect("dir")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp"))
        .collect();
    v.sort();
    v
}

#[test]
fn a_bake_killed_at_every_point_leaves_both_or_neither_once_recovered() {
    let d = dir("pair");
    // The car's results (a bake rolls each claimed best out again, so its plant must be
    // one the program knows).
    let result = |name: &str| support::root().join("results").join(name);
    let old_r = [result("local-opt.json")];
    let new_r = [result("finite-horizon.json"), result("local-opt.json")];
    let (rs, h) = (d.join("w.rs"), d.join("w.h"));
    // The two pairs, baked without kills (and elsewhere, for comparison).
    let pair = |results: &[PathBuf], name: &str| {
        let (a, b) = (d.join(format!("{name}.rs")), d.join(format!("{name}.h")));
        let refs: Vec<&Path> = results.iter().map(PathBuf::as_path).collect();
        let o = bake_killed_at(&refs, &a, &b, None);
        assert!(o.status.success(), "{}", text(&o.stderr));
        (
            std::fs::read(&a).expect("rs"),
            std::fs::read(&b).expect("h"),
        )
    };
    let old = pair(&old_r, "old");
    let new = pair(&new_r, "new");
    assert_ne!(old, new);
    let new_refs: Vec<&Path> = new_r.iter().map(PathBuf::as_path).collect();
    let old_refs: Vec<&Path> = old_r.iter().map(PathBuf::as_path).collect();
    let read = || {
        (
            std::fs::read(&rs).unwrap_or_default(),
            std::fs::read(&h).unwrap_or_default(),
        )
    };
    let mut phases = Vec::new();
    for n in 1.. {
        // The old pair in place, then the new bake killed at point n.
        let o = bake_killed_at(&old_refs, &rs, &h, None);
        assert!(o.status.success(), "{}", text(&o.stderr));
        assert_eq!(read(), old);
        let o = bake_killed_at(&new_refs, &rs, &h, Some(n));
        if o.status.signal() != Some(9) {
            assert!(o.status.success(), "point {n}: {}", text(&o.stderr));
            assert_eq!(read(), new, "no kill at point {n}: the new pair");
            assert!(tmp_files(&d).is_empty());
            break;
        }
        let err = text(&o.stderr);
        let phase = err
            .lines()
            .find_map(|l| l.split_once("killed at point ").map(|(_, p)| p.to_owned()))
            .expect("phase");
        phases.push(phase.clone());
        // Right after the kill: the old pair (with temporaries), or the new Rust file
        // with a complete header temporary and nothing else: what `pending` detects.
        let state = read();
        let temps = tmp_files(&d);
        if state == old {
            assert!(temps.len() <= 2, "{phase}: {temps:?}");
        } else if state == new {
            assert!(temps.is_empty(), "{phase}: {temps:?}");
        } else {
            assert_eq!(state.0, new.0, "{phase}");
            assert_eq!(state.1, old.1, "{phase}");
            assert_eq!(temps, vec!["w.h.tmp".to_owned()], "{phase}");
            assert_eq!(std::fs::read(d.join("w.h.tmp")).expect("tmp"), new.1);
        }
        assert_eq!(tuner::bake::pending(&rs, &h), !temps.is_empty(), "{phase}");
        // The repair: both old or both new, no temporary left.
        tuner::bake::recover(&rs, &h).expect("recovers");
        let state = read();
        assert!(state == old || state == new, "{phase}: a mixed pair");
        assert!(tmp_files(&d).is_empty(), "{phase}");
        // And a bake after a kill (without a separate repair) ends with the new pair.
        let o = bake_killed_at(&old_refs, &rs, &h, None);
        assert!(o.status.success());
        let _ = bake_killed_at(&new_refs, &rs, &h, Some(n));
        let o = bake_killed_at(&new_refs, &rs, &h, None);
        assert!(o.status.success(), "{}", text(&o.stderr));
        assert_eq!(read(), new, "{phase}: the next bake");
        assert!(tmp_files(&d).is_empty(), "{phase}");
    }
    let want = [
        "halfway through writing",
        "after writing",
        "between the two renames",
        "after both renames",
    ];
    for w in want {
        assert!(phases.iter().any(|p| p.contains(w)), "{w}: {phases:?}");
    }
    assert_eq!(phases.len(), 6, "{phases:?}");
}

// ---- item 11: standard output ----

/// `tuner args` with its standard output on a full disk (`/dev/full`).
fn to_full_disk(args: &[&str]) -> Output {
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .expect("/dev/full");
    Command::new(env!("CARGO_BIN_EXE_tuner"))
        .args(args)
        .env_remove(KILL_AT_VAR)
        .stdout(full)
        .output()
        .expect("runs")
}

/// `tuner args` with its standard output a pipe whose reader closed it before the
/// first byte.
fn to_closed_pipe(args: &[&str]) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_tuner"))
        .args(args)
        .env_remove(KILL_AT_VAR)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawns");
    drop(child.stdout.take());
    child.wait_with_output().expect("ends")
}

#[test]
fn tuner_output_to_a_full_disk_is_an_error_and_a_closed_pipe_is_quiet() {
    let d = dir("stdout");
    let (rs, h) = (d.join("o.rs"), d.join("o.h"));
    let r = support::root().join("results/finite-horizon.json");
    let out = d.join("r.json");
    let commands: [Vec<&str>; 2] = [
        vec!["bake", s(&r), "--rust", s(&rs), "--header", s(&h)],
        vec![
            "search",
            "--scenario",
            "finite-horizon",
            "--budget",
            "9",
            "--quiet",
            "--force",
            "--out",
            s(&out),
        ],
    ];
    for args in &commands {
        let o = to_full_disk(args);
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains("cannot write to standard output"), "{err}");
        assert!(!err.contains("panicked"), "{err}");
        let o = to_closed_pipe(args);
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(0), "{args:?}: {err}");
        assert!(
            !err.contains("panicked") && !err.contains("tuner:"),
            "{err}"
        );
    }
}

#[test]
fn a_search_to_standard_output_that_cannot_be_written_still_prints_its_summary() {
    // `--out -` has no checkpoint: if the JSON cannot reach its reader, the summary on
    // standard error (the best weights) is what is left of the search; it used to be
    // skipped.
    let args = [
        "search",
        "--scenario",
        "replanning",
        "--budget",
        "3",
        "--validate",
        "0",
        "--quiet",
        "--out",
        "-",
    ];
    let o = to_closed_pipe(&args);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(
        err.contains("best weights:")
            && err.contains(
                "the result JSON was not written in full: standard output was closed by its \
                 reader"
            ),
        "{err}"
    );
    let o = to_full_disk(&args);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("best weights:")
            && err.contains("not written in full: cannot write to standard output"),
        "{err}"
    );
}

// ---- item 12 ----

#[test]
fn a_search_that_beats_nothing_reports_no_reduction() {
    let d = dir("budget1");
    let out = d.join("r.json");
    let o = tuner(&[
        "search",
        "--scenario",
        "finite-horizon",
        "--budget",
        "1",
        "--quiet",
        "--out",
        s(&out),
    ]);
    let stdout = text(&o.stdout);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let r = tuner::result::SearchResult::read(&out).expect("result");
    let best = r.best.as_ref().expect("best").fitness;
    // The one candidate of seed 1 is worse than the true weights (it was "-17.5 %").
    assert!(
        best >= r.baseline.fitness,
        "{best} vs {}",
        r.baseline.fitness
    );
    assert_eq!(r.reduction_percent(), None);
    assert!(
        stdout.contains("no candidate beat the true weights"),
        "{stdout}"
    );
    assert!(!stdout.contains(" %"), "{stdout}");
}

#[test]
fn a_resume_with_other_settings_names_the_setting() {
    let d = dir("mismatch");
    let out = d.join("r.json");
    let cp = tuner::search::checkpoint_path(&out);
    let search = Search::new(Settings {
        budget: 18,
        ..Settings::paper("finite-horizon")
    })
    .expect("search");
    std::fs::write(&cp, search.journal_text().expect("journal")).expect("write");
    let o = tuner(&[
        "search",
        "--scenario",
        "finite-horizon",
        "--budget",
        "27",
        "--seed",
        "3",
        "--quiet",
        "--resume",
        "--out",
        s(&out),
    ]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("`budget` is 18 in the checkpoint, 27 now")
            && err.contains("`seed` is 1 in the checkpoint, 3 now"),
        "{err}"
    );
    assert!(!err.contains("`method`"), "{err}");
}

#[test]
fn an_out_that_cannot_be_written_is_refused_before_the_search() {
    let d = dir("out");
    let missing = d.join("no/such/folder/r.json");
    for out in [d.as_path(), missing.as_path()] {
        let clock = std::time::Instant::now();
        let o = tuner(&[
            "search",
            "--scenario",
            "finite-horizon",
            "--budget",
            "100000",
            "--quiet",
            "--out",
            s(out),
        ]);
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(err.contains("--out"), "{err}");
        // Refused at once, not after 100 000 evaluations.
        assert!(clock.elapsed().as_secs() < 20, "{:?}", clock.elapsed());
        assert!(!tuner::search::checkpoint_path(out).exists());
    }
}
