//! The `tuner` command line: a search and its summary, bad arguments, a search killed
//! with SIGKILL (at every kill point, and at random times) and resumed, and an existing
//! checkpoint that is never overwritten without `--resume` or `--force`.

use std::os::unix::process::ExitStatusExt as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::Duration;
mod support;
use support::{s, strs};

fn dir(name: &str) -> PathBuf {
    support::outside_dir("cli", name)
}

fn tuner(args: &[&str]) -> (bool, String, String) {
    let (status, out, err) = support::output_text(&mut support::command(args));
    (status.success(), out, err)
}

#[test]
fn search_prints_the_reduction_and_writes_the_result() {
    let d = dir("summary");
    let out = d.join("r.json");
    let (ok, stdout, err) = tuner(&[
        "search",
        "--scenario",
        "finite-horizon",
        "--out",
        s(&out),
        "--quiet",
    ]);
    assert!(ok, "{err}");
    for line in [
        "true weights' fitness:",
        "best fitness found:",
        "reduction:",
        "best weights:",
    ] {
        assert!(stdout.contains(line), "{stdout}");
    }
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).expect("written")).expect("json");
    assert_eq!(v["evaluations"].as_array().map(Vec::len), Some(85));
    assert!(
        !d.join("r.json.checkpoint").exists(),
        "the checkpoint goes once done"
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bad_arguments_get_a_clear_message_and_a_failure_exit() {
    let d = dir("bad");
    let out = d.join("r.json");
    let o = s(&out);
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec!["search", "--scenario", "nope", "--out", o],
            "no scenario `nope`",
        ),
        (
            vec![
                "search",
                "--scenario",
                "local-opt",
                "--budget",
                "0",
                "--out",
                o,
            ],
            "budget",
        ),
        (
            vec![
                "search",
                "--scenario",
                "local-opt",
                "--method",
                "grid",
                "--out",
                o,
            ],
            "--method",
        ),
        (
            vec![
                "search",
                "--scenario",
                "local-opt",
                "--inits",
                "0",
                "--out",
                o,
            ],
            "--inits",
        ),
        (
            vec!["search", "--scenario", "local-opt", "--resume", "--out", o],
            "no checkpoint",
        ),
    ];
    for (args, message) in &cases {
        let (ok, _, err) = tuner(args);
        assert!(!ok, "{args:?} must fail");
        assert!(err.contains(message), "{args:?}: {err}");
    }
    // A foreign file where the checkpoint should be.
    std::fs::write(d.join("r.json.checkpoint"), "{\"hello\": 1}").expect("write");
    let (ok, _, err) = tuner(&["search", "--scenario", "local-opt", "--resume", "--out", o]);
    assert!(!ok && err.contains("not a checkpoint"), "{err}");
    // An unreadable one (a directory).
    std::fs::remove_file(d.join("r.json.checkpoint")).expect("rm");
    std::fs::create_dir_all(d.join("r.json.checkpoint")).expect("mkdir");
    let (ok, _, err) = tuner(&["search", "--scenario", "local-opt", "--resume", "--out", o]);
    assert!(!ok && err.contains("r.json.checkpoint"), "{err}");
    let _ = std::fs::remove_dir_all(&d);
}

/// Runs the search `args`, killing it with SIGKILL after each of `delays_ms` and
/// resuming (or restarting, when it died before its first checkpoint), then lets it
/// finish. Returns how many times it was killed mid-run.
fn killed_and_resumed(args: &[&str], out: &Path, delays_ms: &[u64]) -> usize {
    let checkpoint = PathBuf::from(format!("{}.checkpoint", out.display()));
    let mut kills = 0;
    for delay in delays_ms {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_tuner"));
        cmd.args(args).stdout(Stdio::null()).stderr(Stdio::null());
        if checkpoint.exists() {
            cmd.arg("--resume");
        }
        let mut child = cmd.spawn().expect("spawn");
        std::thread::sleep(Duration::from_millis(*delay));
        if child.try_wait().expect("wait").is_none() {
            child.kill().expect("SIGKILL");
            kills += 1;
        }
        let _ = child.wait();
        if out.exists() {
            return kills;
        }
    }
    let mut last: Vec<&str> = args.to_vec();
    if checkpoint.exists() {
        last.push("--resume");
    }
    let (ok, _, err) = tuner(&last);
    assert!(ok, "{err}");
    kills
}

#[test]
fn a_search_killed_20_times_with_sigkill_resumes_to_the_uninterrupted_result() {
    let d = dir("kill");
    let reference = d.join("reference.json");
    let out = d.join("killed.json");
    let args = |o: &Path| {
        [
            "search",
            "--scenario",
            "replanning",
            "--budget",
            "1500",
            "--quiet",
            "--out",
        ]
        .iter()
        .map(|s| (*s).to_owned())
        .chain([s(o).to_owned()])
        .collect::<Vec<String>>()
    };
    let reference_args = args(&reference);
    let refs: Vec<&str> = reference_args.iter().map(String::as_str).collect();
    let (ok, _, err) = tuner(&refs);
    assert!(ok, "{err}");
    let killed_args = args(&out);
    let killed: Vec<&str> = killed_args.iter().map(String::as_str).collect();
    // Kill at varied points: before the first checkpoint, between and during writes.
    let delays: Vec<u64> = (0..24).map(|i| 25 + (i * 37) % 70).collect();
    let kills = killed_and_resumed(&killed, &out, &delays);
    assert!(kills >= 20, "the search was killed {kills} times");
    let a = std::fs::read_to_string(&reference).expect("reference");
    let b = std::fs::read_to_string(&out).expect("resumed");
    assert!(
        a == b,
        "the resumed result equals the uninterrupted one byte for byte"
    );
    let _ = std::fs::remove_dir_all(&d);
}

/// The tuner with `args`, killed with SIGKILL at its kill point `kill_at` if given.
fn tuner_killed_at(args: &[&str], kill_at: Option<usize>) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_tuner"));
    cmd.args(args).env_remove(tuner::search::KILL_AT_VAR);
    if let Some(n) = kill_at {
        cmd.env(tuner::search::KILL_AT_VAR, n.to_string());
    }
    cmd.output().expect("tuner runs")
}

/// The phase a run killed at a kill point reports on standard error.
fn killed_phase(o: &Output) -> Option<String> {
    let err = String::from_utf8_lossy(&o.stderr);
    let line = err.lines().find(|l| l.contains("killed at point"))?;
    let (_, rest) = line.split_once("killed at point ")?;
    Some(rest.split_once(": ").map_or(rest, |(_, p)| p).to_owned())
}

/// Kills the search `tuner search <args> --out <dir>/k<n>.json` with SIGKILL at each of
/// its kill points `n` in turn — before every generation (so inside the partial last
/// one too), halfway through every checkpoint write, halfway through the result write
/// and between the result write and the checkpoint's removal — then resumes it (once
/// more killed, at the resumed run's second point) and finishes it. Each must end with
/// the uninterrupted result, byte for byte, and leave no checkpoint or temporary file.
/// Returns the phases killed in.
fn kill_at_every_point(name: &str, args: &[&str]) -> Vec<String> {
    let d = dir(name);
    let with_out = |out: &Path, extra: &[&str]| -> Vec<String> {
        let mut v: Vec<String> = ["search", "--quiet"]
            .iter()
            .chain(args)
            .chain(extra)
            .map(|a| (*a).to_owned())
            .collect();
        v.extend(["--out".to_owned(), s(out).to_owned()]);
        v
    };
    let reference = d.join("reference.json");
    let o = tuner_killed_at(&strs(&with_out(&reference, &[])), None);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let expected = std::fs::read(&reference).expect("reference");
    let mut phases = Vec::new();
    let mut finished = false;
    for n in 1..100 {
        let out = d.join(format!("k{n}.json"));
        let checkpoint = PathBuf::from(format!("{}.checkpoint", out.display()));
        let o = tuner_killed_at(&strs(&with_out(&out, &[])), Some(n));
        if o.status.success() {
            assert!(killed_phase(&o).is_none());
            assert_eq!(std::fs::read(&out).expect("result"), expected);
            finished = true;
            break;
        }
        assert_eq!(
            o.status.signal(),
            Some(9),
            "point {n}: killed by SIGKILL: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let phase = killed_phase(&o).expect("the phase on stderr");
        // Resume (or start again if it died before its first checkpoint), killed once
        // more, then to the end.
        for kill_at in [Some(2), None] {
            let extra: &[&str] = if checkpoint.exists() {
                &["--resume"]
            } else {
                &[]
            };
            let o = tuner_killed_at(&strs(&with_out(&out, extra)), kill_at);
            assert!(
                o.status.success() || (kill_at.is_some() && o.status.signal() == Some(9)),
                "point {n} ({phase}), then {kill_at:?}: {}",
                String::from_utf8_lossy(&o.stderr)
            );
        }
        assert!(
            std::fs::read(&out).ok() == Some(expected.clone()),
            "killed at point {n} ({phase}): the resumed result is not the uninterrupted one"
        );
        for leftover in [
            checkpoint.clone(),
            PathBuf::from(format!("{}.tmp", checkpoint.display())),
            PathBuf::from(format!("{}.tmp", out.display())),
        ] {
            assert!(!leftover.exists(), "point {n} ({phase}): {leftover:?} left");
        }
        phases.push(phase);
    }
    assert!(finished, "still killed after 99 points: {phases:#?}");
    let _ = std::fs::remove_dir_all(&d);
    phases
}

/// Checks the phases of [`kill_at_every_point`] for a budget of `generations`
/// generations of 9, the last one `partial` or not.
/// The journal's phases: its first write (the header, atomically), then per generation
/// the point before it and halfway through appending its record (a torn last line).
fn assert_every_phase(phases: &[String], generations: usize, partial: bool) {
    let count = |what: &str| phases.iter().filter(|p| p.contains(what)).count();
    assert_eq!(phases.len(), 2 * generations + 3, "{phases:#?}");
    assert!(phases[0].ends_with(".checkpoint"), "{phases:#?}");
    assert_eq!(count("before the generation"), generations, "{phases:#?}");
    assert_eq!(count(".checkpoint"), generations + 1, "{phases:#?}");
    assert_eq!(count("halfway through writing generation"), generations);
    assert_eq!(count("the partial last one"), usize::from(partial));
    assert_eq!(count("halfway through writing"), generations + 2);
    assert_eq!(count("after writing the result"), 1);
    let result_write = phases
        .iter()
        .position(|p| p.ends_with(".json"))
        .expect("result");
    assert_eq!(result_write, 2 * generations + 1, "{phases:#?}");
}

/// Kills a finite-horizon search of `method` at every point, for the paper's 85
/// evaluations (10 generations, the last a partial one of 4) and for 81 (9 whole ones).
fn kill_both_budgets(method: &str) {
    let scenario = ["--scenario", "finite-horizon", "--method", method];
    for (budget, generations, partial) in [("85", 10, true), ("81", 9, false)] {
        let phases = kill_at_every_point(
            &format!("points-{method}-{budget}"),
            &[&scenario[..], &["--budget", budget][..]].concat(),
        );
        assert_every_phase(&phases, generations, partial);
    }
}

#[test]
fn cmaes_killed_with_sigkill_at_every_point_resumes_to_the_uninterrupted_result() {
    kill_both_budgets("cmaes");
}

#[test]
fn random_search_killed_with_sigkill_at_every_point_resumes_to_the_uninterrupted_result() {
    kill_both_budgets("random");
}

/// The bipop portfolio (issue 12, item 3): 10 generations of the paper phase (the last
/// of 4 ends it), then the large regime's 3 generations of 9 and a partial one of 8.
#[test]
fn a_portfolio_killed_with_sigkill_at_every_point_resumes_to_the_uninterrupted_result() {
    let args = [
        "--scenario",
        "finite-horizon",
        "--strategy",
        "bipop",
        "--budget",
        "120",
        "--validate",
        "2",
    ];
    let phases = kill_at_every_point("points-bipop-120", &args);
    assert_every_phase(&phases, 14, true);
}

#[test]
fn an_existing_checkpoint_is_kept_unless_resume_or_force_is_given() {
    let d = dir("keep");
    let out = d.join("r.json");
    let checkpoint = d.join("r.json.checkpoint");
    let args = |extra: &[&'static str]| -> Vec<String> {
        [
            "search",
            "--scenario",
            "finite-horizon",
            "--quiet",
            "--out",
            s(&out),
        ]
        .iter()
        .chain(extra)
        .map(|a| (*a).to_owned())
        .collect()
    };
    // An interrupted search: killed before its sixth generation, 45 evaluations saved.
    let o = tuner_killed_at(&strs(&args(&[])), Some(12));
    assert_eq!(o.status.signal(), Some(9));
    let saved = std::fs::read(&checkpoint).expect("a checkpoint");

    // Without --resume or --force: exit code 1, a message naming the checkpoint and both
    // ways on, and the checkpoint untouched.
    let o = tuner_killed_at(&strs(&args(&[])), None);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    for needle in [s(&checkpoint), "--resume", "--force", "start afresh"] {
        assert!(err.contains(needle), "{needle:?} in {err}");
    }
    assert_eq!(std::fs::read(&checkpoint).expect("kept"), saved);
    assert!(!out.exists());

    // Both is a usage error (clap's exit code 2), and touches nothing either.
    let o = tuner_killed_at(&strs(&args(&["--resume", "--force"])), None);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("--resume") && err.contains("--force"), "{err}");
    assert_eq!(std::fs::read(&checkpoint).expect("kept"), saved);

    // --force discards it: the result is that of a fresh, uninterrupted search.
    let o = tuner_killed_at(&strs(&args(&["--force"])), None);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!checkpoint.exists());
    let forced = std::fs::read(&out).expect("result");
    std::fs::remove_file(&out).expect("rm");
    let o = tuner_killed_at(&strs(&args(&[])), None);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(std::fs::read(&out).expect("result"), forced);

    // --force also discards a checkpoint of other settings, and a directory in its
    // place is refused before any work (it is not a file the tuner can replace).
    let o = tuner_killed_at(&strs(&args(&["--budget", "30"])), Some(3));
    assert_eq!(o.status.signal(), Some(9));
    assert!(checkpoint.exists());
    let o = tuner_killed_at(&strs(&args(&["--force"])), None);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(std::fs::read(&out).expect("result"), forced);
    std::fs::create_dir(&checkpoint).expect("mkdir");
    let o = tuner_killed_at(&strs(&args(&[])), None);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("r.json.checkpoint: is a directory"), "{err}");
    let _ = std::fs::remove_dir_all(&d);
}

fn tuner_code(args: &[&str], cwd: &Path) -> (Option<i32>, String, String) {
    let (status, out, err) = support::output_text(support::command(args).current_dir(cwd));
    (status.code(), out, err)
}

#[test]
fn out_dash_writes_the_result_json_alone_to_stdout_and_no_file() {
    let d = dir("dash");
    let args = [
        "search",
        "--scenario",
        "finite-horizon",
        "--budget",
        "6",
        "--seed",
        "2",
        "-o",
        "-",
    ];
    let (code, out, err) = tuner_code(&args, &d);
    assert_eq!(code, Some(0), "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("stdout is the JSON alone");
    assert_eq!(v["scenario"], "finite-horizon");
    assert!(err.contains("best fitness found"), "{err}");
    assert!(!d.join("-").exists() && !d.join("-.checkpoint").exists());
    let (code, _, err) = tuner_code(&[&args[..], &["--resume"]].concat(), &d);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.starts_with("error: --resume with --out -"), "{err}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn tuner_conventions_value_enums_error_prefix_and_version() {
    let d = dir("conv");
    let (code, out, _) = tuner_code(&["search", "--help"], &d);
    assert_eq!(code, Some(0));
    assert!(
        out.contains("cmaes") && out.contains("random") && out.contains("mixed"),
        "{out}"
    );
    assert!(
        out.contains("-o, --out") && out.contains("-q, --quiet"),
        "{out}"
    );
    let (code, out, _) = tuner_code(&["--version"], &d);
    assert_eq!(code, Some(0));
    assert!(out.contains("git commit"), "{out}");
    let (code, _, err) = tuner_code(
        &[
            "search",
            "--scenario",
            "finite-horizon",
            "--method",
            "grid",
            "-o",
            "r.json",
        ],
        &d,
    );
    assert_eq!(code, Some(2), "{err}");
    let (code, _, err) = tuner_code(&["search", "--scenario", "nope", "-o", "r.json"], &d);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.starts_with("error: "), "{err}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_closed_standard_error_is_no_panic() {
    let d = dir("closed-stderr");
    let out = d.join("r.json");
    // (arguments, expected exit code)
    let cases: [(Vec<&str>, i32); 4] = [
        // The summary of `--out -` goes to standard error.
        (
            vec![
                "search",
                "--scenario",
                "finite-horizon",
                "--budget",
                "9",
                "--out",
                "-",
            ],
            0,
        ),
        // A search with its progress and summary, then `bake` of that result
        // (warnings and the held-out check go to standard error).
        (
            vec![
                "search",
                "--scenario",
                "finite-horizon",
                "--budget",
                "9",
                "--out",
                s(&out),
            ],
            0,
        ),
        (vec!["search", "--scenario", "finite-horizon", "--bogus"], 2),
        (vec!["bake", "/nonexistent/r.json"], 1),
    ];
    for (args, code) in cases {
        let (reader, writer) = std::io::pipe().expect("a pipe");
        drop(reader);
        let o = Command::new(env!("CARGO_BIN_EXE_tuner"))
            .args(&args)
            .stdout(Stdio::piped())
            .stderr(writer)
            .output()
            .expect("runs");
        assert_eq!(o.status.code(), Some(code), "{args:?}");
        if args.last() == Some(&"-") {
            let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
            assert!(v.get("best").is_some(), "{args:?}");
        }
    }
    assert!(out.exists());
    std::fs::remove_dir_all(&d).ok();
}
