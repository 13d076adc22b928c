//! The checkpoint from the command line (issue 11): `--resume` refuses an edited scenario
//! and names the field (item 3); two searches with the same `--out` cannot run at once,
//! and a killed one's lock does not block (item 4); a hand-edited checkpoint is refused,
//! quickly, naming the field (item 13); an old-format checkpoint still resumes.

use std::os::unix::process::ExitStatusExt as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};
mod support;
use support::{s, strs};

fn dir(name: &str) -> PathBuf {
    support::dir("checkpoint", name)
}

/// The tuner with `args`, killed with SIGKILL at its kill point `kill_at` if given, or
/// after `timeout` (then the test fails: a hang).
fn tuner(args: &[&str], kill_at: Option<usize>) -> Output {
    let mut cmd = support::command(args);
    cmd.stdout(Stdio::piped()).stderr(Stdio::piped());
    if let Some(n) = kill_at {
        cmd.env(tuner::search::KILL_AT_VAR, n.to_string());
    }
    let mut child = cmd.spawn().expect("tuner runs");
    let start = Instant::now();
    while child.try_wait().expect("wait").is_none() {
        if start.elapsed() > Duration::from_secs(60) {
            let _ = child.kill();
            let o = child.wait_with_output().expect("output");
            panic!(
                "{args:?} hung for 60 s: {}",
                String::from_utf8_lossy(&o.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    child.wait_with_output().expect("output")
}

fn err(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `tuner search --quiet <args> --out <out> <extra>`.
fn search_args(args: &[&str], out: &Path, extra: &[&str]) -> Vec<String> {
    ["search", "--quiet"]
        .iter()
        .chain(args)
        .chain(&["--out", s(out)])
        .chain(extra)
        .map(|a| (*a).to_owned())
        .collect()
}

/// The paper's protocol on `finite-horizon` (85 evaluations) with `method`, as search
/// arguments.
fn paper_protocol(method: &str) -> [&str; 6] {
    [
        "--scenario",
        "finite-horizon",
        "--method",
        method,
        "--budget",
        "85",
    ]
}

/// The uninterrupted result of `args`, written to `<dir>/reference.json`.
fn reference(d: &Path, args: &[&str]) -> Vec<u8> {
    let out = d.join("reference.json");
    let o = tuner(&strs(&search_args(args, &out, &[])), None);
    assert!(o.status.success(), "{}", err(&o));
    let bytes = std::fs::read(&out).expect("reference");
    std::fs::remove_file(&out).expect("rm");
    bytes
}

/// Runs `args` killed at kill points 1, 2, ... until it dies in a phase containing
/// `phase`: the checkpoint it leaves is that of the generations before it.
fn kill_in_phase(args: &[String], checkpoint: &Path, phase: &str) {
    for n in 1..100 {
        let _ = std::fs::remove_file(checkpoint);
        let o = tuner(&strs(args), Some(n));
        assert_eq!(o.status.signal(), Some(9), "{}", err(&o));
        if err(&o).contains(phase) {
            return;
        }
    }
    panic!("never killed in phase {phase:?}");
}

fn scenario_file() -> String {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../host-sim/scenarios/finite-horizon.toml"
    );
    std::fs::read_to_string(path).expect("the scenario file")
}

/// Issue 11, item 3: the checkpoint pins the whole scenario, not only the start states
/// it gives. An edited file (the robot's friction, which leaves the starts alone) is
/// refused and the field named; the same scenario written differently (comments, blank
/// lines, key order) is the same scenario and resumes to the uninterrupted result.
/// Other settings are refused naming the setting.
#[test]
fn resume_refuses_an_edited_scenario_file_naming_the_field() {
    let d = dir("edited");
    let file = d.join("fh.toml");
    let original = scenario_file();
    std::fs::write(&file, &original).expect("write");
    let args = ["--scenario", s(&file), "--budget", "40"];
    let expected = reference(&d, &args);
    let out = d.join("r.json");
    let checkpoint = d.join("r.json.checkpoint");
    kill_in_phase(
        &search_args(&args, &out, &[]),
        &checkpoint,
        "evaluations 19 to",
    );
    let saved = std::fs::read(&checkpoint).expect("a checkpoint");

    let edited = original.replacen("\nfriction = 0.2\n", "\nfriction = 0.25\n", 1);
    assert_ne!(edited, original);
    std::fs::write(&file, &edited).expect("write");
    let o = tuner(&strs(&search_args(&args, &out, &["--resume"])), None);
    let e = err(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    for needle in ["scenario", "robot.friction", "0.2", "0.25"] {
        assert!(e.contains(needle), "{needle:?} in {e}");
    }
    assert_eq!(std::fs::read(&checkpoint).expect("kept"), saved);
    assert!(!out.exists());

    // Other settings: the message names the setting and both values.
    for (extra, needle) in [
        (["--seed", "2"], "seed"),
        (["--math", "fast"], "math"),
        (["--sigma0", "0.07"], "sigma0"),
    ] {
        std::fs::write(&file, &original).expect("write");
        let resumed: Vec<&str> = args.iter().copied().chain(extra).collect();
        let o = tuner(&strs(&search_args(&resumed, &out, &["--resume"])), None);
        let e = err(&o);
        assert_eq!(o.status.code(), Some(1), "{e}");
        assert!(e.contains("other settings") && e.contains(needle), "{e}");
        assert!(e.contains(extra[1]), "the new value in {e}");
    }

    // The same scenario in other words: no comments, blank lines doubled, the top-level
    // keys in another order.
    let mut lines: Vec<&str> = original
        .lines()
        .filter(|l| !l.trim_start().starts_with('#'))
        .collect();
    let top = lines
        .iter()
        .position(|l| l.starts_with('['))
        .expect("a table");
    lines[..top].reverse();
    let rewritten = lines.join("\n\n") + "\n# the same scenario\n";
    std::fs::write(&file, rewritten).expect("write");
    let o = tuner(&strs(&search_args(&args, &out, &["--resume"])), None);
    assert!(o.status.success(), "{}", err(&o));
    assert_eq!(std::fs::read(&out).expect("result"), expected);
    let _ = std::fs::remove_dir_all(&d);
}

/// Waits until `path` exists (at most 20 s).
fn wait_for(path: &Path) {
    let start = Instant::now();
    while !path.exists() {
        assert!(start.elapsed() < Duration::from_secs(20), "no {path:?}");
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// Issue 11, item 4: a second search with the same `--out` while one runs is refused
/// with a message naming the running one (its process id) — with `--resume` or
/// `--force` too, and the running search's checkpoint is left alone; two started at
/// once never both write (one is refused, or they run one after the other); the lock of
/// a search killed with SIGKILL does not block the next one.
#[test]
fn a_second_search_with_the_same_out_is_refused_naming_the_first() {
    let d = dir("lock");
    let args = ["--scenario", "finite-horizon", "--budget", "3000"];
    let expected = reference(&d, &args);
    let out = d.join("r.json");
    let checkpoint = d.join("r.json.checkpoint");
    let mut first = Command::new(env!("CARGO_BIN_EXE_tuner"))
        .args(search_args(&args, &out, &[]))
        .env_remove(tuner::search::KILL_AT_VAR)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn");
    wait_for(&checkpoint);
    let pid = first.id().to_string();
    for extra in [&[][..], &["--resume"][..], &["--force"][..]] {
        let o = tuner(&strs(&search_args(&args, &out, extra)), None);
        let e = err(&o);
        assert_eq!(o.status.code(), Some(1), "{extra:?}: {e}");
        assert!(
            e.contains("another search") && e.contains(&pid) && e.contains("r.json"),
            "{extra:?}: {e}"
        );
    }
    assert!(
        first.try_wait().expect("wait").is_none(),
        "the first search is still running (make the budget larger)"
    );
    first.kill().expect("SIGKILL");
    let _ = first.wait();
    assert!(!out.exists());
    // Its lock died with it: resuming works, to the uninterrupted result.
    let o = tuner(&strs(&search_args(&args, &out, &["--resume"])), None);
    assert!(o.status.success(), "{}", err(&o));
    assert_eq!(std::fs::read(&out).expect("result"), expected);
    assert!(!checkpoint.exists());
    assert!(
        !d.join("r.json.lock").exists(),
        "the lock file goes once done"
    );

    // Two started at once, five times: never a failure other than the lock's message,
    // and the result is always the uninterrupted one.
    let args = ["--scenario", "finite-horizon", "--budget", "300"];
    let expected = reference(&d, &args);
    for round in 0..5 {
        let out = d.join(format!("race{round}.json"));
        let spawn = || {
            Command::new(env!("CARGO_BIN_EXE_tuner"))
                .args(search_args(&args, &out, &[]))
                .env_remove(tuner::search::KILL_AT_VAR)
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .expect("spawn")
        };
        let (a, b) = (spawn(), spawn());
        let (a, b) = (
            a.wait_with_output().expect("a"),
            b.wait_with_output().expect("b"),
        );
        let ok = [&a, &b].iter().filter(|o| o.status.success()).count();
        assert!(ok >= 1, "round {round}: {} / {}", err(&a), err(&b));
        for o in [&a, &b] {
            assert!(
                o.status.success() || err(o).contains("another search"),
                "round {round}: {}",
                err(o)
            );
        }
        assert_eq!(std::fs::read(&out).expect("result"), expected);
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// An old-format checkpoint (`ocd-mpc tuner checkpoint v1`, one JSON document, written
/// by the tuner before the journal; killed before evaluation 28 of 85) of a random search
/// still resumes, to exactly the uninterrupted result.
#[test]
fn an_old_format_checkpoint_resumes_to_the_uninterrupted_result() {
    {
        let method = "random";
        let d = dir(&format!("v1-{method}"));
        let args = paper_protocol(method);
        let expected = reference(&d, &args);
        let out = d.join("r.json");
        let data = format!(
            "{}/tests/data/v1-finite-horizon-{method}-85.checkpoint",
            env!("CARGO_MANIFEST_DIR")
        );
        std::fs::copy(&data, d.join("r.json.checkpoint")).expect("copy");
        let o = tuner(&strs(&search_args(&args, &out, &["--resume"])), None);
        assert!(o.status.success(), "{method}: {}", err(&o));
        assert!(err(&o).contains("after 27 evaluations"), "{}", err(&o));
        // The same result but for the provenance, which is the checkpoint's (the search's
        // start: the data file was written by an older build, of another commit).
        let value = |b: &[u8]| -> serde_json::Value { serde_json::from_slice(b).expect("json") };
        let mut resumed = value(&std::fs::read(&out).expect("result"));
        let mut expected = value(&expected);
        assert_eq!(resumed["provenance"]["crate_version"], "0.1.0");
        resumed["provenance"]["git_commit"] = serde_json::Value::Null;
        expected["provenance"]["git_commit"] = serde_json::Value::Null;
        assert_eq!(resumed, expected, "{method}");
        let _ = std::fs::remove_dir_all(&d);
    }
}

/// An old-format CMA-ES checkpoint was written by a build whose CMA-ES decomposed its
/// covariance with the tuner's own Jacobi solver: its candidates after the first
/// generation are not this build's, so resuming it is refused naming why and what to do,
/// before any replay (and nothing is written).
#[test]
fn an_old_format_cmaes_checkpoint_is_refused_naming_the_eigensolver() {
    let d = dir("v1-eigen");
    let out = d.join("r.json");
    let data = format!(
        "{}/tests/data/v1-finite-horizon-cmaes-85.checkpoint",
        env!("CARGO_MANIFEST_DIR")
    );
    std::fs::copy(&data, d.join("r.json.checkpoint")).expect("copy");
    let args = ["--scenario", "finite-horizon", "--budget", "85"];
    let o = tuner(&strs(&search_args(&args, &out, &["--resume"])), None);
    let e = err(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("result.method") && e.contains("Jacobi") && e.contains("--force"),
        "{e}"
    );
    assert!(!out.exists());
    // --force starts afresh, to the uninterrupted result.
    let expected = reference(&d, &args);
    std::fs::copy(&data, d.join("r.json.checkpoint")).expect("copy");
    let o = tuner(&strs(&search_args(&args, &out, &["--force"])), None);
    assert!(o.status.success(), "{}", err(&o));
    assert_eq!(std::fs::read(&out).expect("result"), expected);
    let _ = std::fs::remove_dir_all(&d);
}

/// A journal written before the header named its eigensolver (a build with the Jacobi
/// solver) or its covariance update (a build without the active update) is refused for a
/// CMA-ES search naming the field, and still resumes for a random search, whose
/// candidates depend on neither.
#[test]
fn a_journal_without_the_cmaes_build_fields_is_refused_for_cmaes_only() {
    for (removed, pinned, names) in [
        ("eigensolver", tuner::cmaes::EIGENSOLVER, "Jacobi"),
        (
            "covariance_update",
            tuner::cmaes::COVARIANCE_UPDATE,
            "positive rank-one and rank-μ updates only",
        ),
    ] {
        for (method, refused) in [("cmaes", true), ("random", false)] {
            let d = dir(&format!("no-{removed}-{method}"));
            let out = d.join("r.json");
            let args = paper_protocol(method);
            let expected = reference(&d, &args);
            let cp = d.join("r.json.checkpoint");
            kill_in_phase(&search_args(&args, &out, &[]), &cp, "evaluations 19 to");
            // The header without the field, with a valid checksum.
            let text = std::fs::read_to_string(&cp).expect("journal");
            let (first, rest) = text.split_once('\n').expect("header line");
            let (tag, json) = first.split_once(" fnv1a64=").expect("tag");
            let json = json.split_once(' ').expect("sum").1;
            let mut h: serde_json::Value = serde_json::from_str(json).expect("header json");
            assert_eq!(h[removed], pinned);
            h.as_object_mut().expect("object").remove(removed);
            let json = serde_json::to_string(&h).expect("json");
            let sum = tuner::search::fnv1a64(json.as_bytes());
            std::fs::write(&cp, format!("{tag} fnv1a64={sum:016x} {json}\n{rest}")).expect("write");
            let o = tuner(&strs(&search_args(&args, &out, &["--resume"])), None);
            let e = err(&o);
            if refused {
                assert_eq!(o.status.code(), Some(1), "{e}");
                assert!(
                    e.contains(&format!("`{removed}`")) && e.contains(names),
                    "{e}"
                );
                assert!(!out.exists());
            } else {
                assert!(o.status.success(), "{e}");
                assert_eq!(std::fs::read(&out).expect("result"), expected);
            }
            let _ = std::fs::remove_dir_all(&d);
        }
    }
}

/// Rewrites an old-format checkpoint with `edit` applied to its JSON and a valid
/// checksum.
fn edited_v1(method: &str, edit: &dyn Fn(&mut serde_json::Value)) -> String {
    let data = format!(
        "{}/tests/data/v1-finite-horizon-{method}-85.checkpoint",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(data).expect("data");
    let (header, json) = text.split_once('\n').expect("header");
    let format = header.split(" fnv1a64=").next().expect("format");
    let mut v: serde_json::Value = serde_json::from_str(json).expect("json");
    edit(&mut v);
    let json = serde_json::to_string(&v).expect("json");
    let sum = tuner::search::fnv1a64(json.as_bytes());
    format!("{format} fnv1a64={sum:016x}\n{json}\n")
}

/// Issue 11, item 13: a hand-edited checkpoint with a valid checksum is refused, in
/// well under a second, naming the field — never an exhausted memory (a population of
/// 10¹²), a hang (the random search's generator state all zero) or a result built on
/// numbers the checkpoint's evaluations do not lead to.
#[test]
fn a_hand_edited_old_checkpoint_is_refused_quickly_naming_the_field() {
    type Edit = Box<dyn Fn(&mut serde_json::Value)>;
    let cases: Vec<(&str, Edit, &str)> = vec![
        (
            "cmaes",
            Box::new(|v| {
                v["optimizer"]["es"]["popsize"] = serde_json::json!(1_000_000_000_000u64);
                v["optimizer"]["es"]["pending"] = serde_json::json!([]);
            }),
            // Every v1 CMA-ES checkpoint is refused (its eigensolver) before its
            // optimizer's state is used: quickly, whatever that state says.
            "result.method",
        ),
        (
            "random",
            Box::new(|v| {
                v["optimizer"]["words"] = serde_json::json!([0, 0, 0, 0]);
                v["optimizer"]["spare"] = serde_json::Value::Null;
            }),
            "words",
        ),
        (
            "random",
            Box::new(|v| {
                v["result"]["evaluations"][3]["weights"][0] = serde_json::json!(0.5);
            }),
            "evaluations[3]",
        ),
        (
            "random",
            Box::new(|v| {
                v["result"]["evaluations"][26]["fitness"] = serde_json::json!(-1.0);
            }),
            "evaluations[26]",
        ),
        (
            "random",
            Box::new(|v| {
                let e = v["result"]["evaluations"].as_array_mut().expect("array");
                let last = e[26].clone();
                e.extend(std::iter::repeat_n(last, 100));
            }),
            "evaluations",
        ),
        (
            "cmaes",
            Box::new(|v| v["result"]["baseline"]["fitness"] = serde_json::json!(0.1)),
            "baseline",
        ),
        (
            "random",
            Box::new(|v| v["result"]["baseline"]["fitness"] = serde_json::json!(0.1)),
            "baseline",
        ),
        (
            "random",
            Box::new(|v| v["result"]["starts"][0][1] = serde_json::json!(-0.8)),
            "starts",
        ),
    ];
    let d = dir("edited-v1");
    let out = d.join("r.json");
    for (method, edit, needle) in &cases {
        std::fs::write(
            d.join("r.json.checkpoint"),
            edited_v1(method, edit.as_ref()),
        )
        .expect("write");
        let args = paper_protocol(method);
        let start = Instant::now();
        let o = tuner(&strs(&search_args(&args, &out, &["--resume"])), None);
        let e = err(&o);
        assert_eq!(o.status.code(), Some(1), "{method} {needle}: {e}");
        assert!(
            e.contains("checkpoint") && e.contains(needle),
            "{needle:?} in {e}"
        );
        assert!(start.elapsed() < Duration::from_secs(5), "{needle}: slow");
        assert!(!out.exists());
    }
    let _ = std::fs::remove_dir_all(&d);
}
