//! The checkpoint journal (issue 11, items 3, 4, 5 and 13): one line per generation,
//! appended; a torn, truncated or garbage last line dropped and the search resumed to
//! exactly the uninterrupted result; damage before the last line an error naming the
//! line; every field of a hand-edited journal with valid checksums checked, and the
//! first wrong one named; the scenario pinned by its canonical TOML; the output lock.

use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use tuner::search::{fnv1a64, search, Method, OutputLock, Quiet, Search, Settings};
mod support;

fn dir(name: &str) -> PathBuf {
    support::dir("journal", name)
}

fn quick(method: Method, budget: usize) -> Settings {
    let mut s = Settings::paper("finite-horizon");
    s.method = method;
    s.budget = budget;
    s
}

/// The journal of `settings` after `generations` generations, written by the search
/// itself at `<dir>/r.json.checkpoint`.
fn journal(d: &Path, settings: &Settings, generations: usize) -> (PathBuf, String) {
    let cp = d.join("r.json.checkpoint");
    let _ = std::fs::remove_file(&cp);
    let mut s = Search::new(settings.clone()).expect("search");
    s.run_generations(Some(&cp), &mut Quiet, generations)
        .expect("run");
    let text = std::fs::read_to_string(&cp).expect("journal");
    assert_eq!(text, s.journal_text().expect("journal text"));
    (cp, text)
}

/// The journal grows by one line per generation and never rewrites what it wrote: each
/// state's file is a prefix of the next one's.
#[test]
fn the_journal_appends_one_line_per_generation() {
    let d = dir("append");
    let settings = quick(Method::Cmaes, 85);
    let cp = d.join("r.json.checkpoint");
    let mut s = Search::new(settings).expect("search");
    let mut before = String::new();
    for k in 0..=10 {
        s.run_generations(Some(&cp), &mut Quiet, usize::from(k > 0))
            .expect("run");
        let now = std::fs::read_to_string(&cp).expect("journal");
        assert!(
            now.starts_with(&before),
            "generation {k} rewrote the journal"
        );
        assert_eq!(now.lines().count(), 1 + k, "generation {k}");
        let added = &now[before.len()..];
        assert_eq!(added.matches('\n').count(), 1, "one line per generation");
        before = now;
    }
    assert!(s.done());
    let _ = std::fs::remove_dir_all(&d);
}

/// A torn last record (the file cut anywhere inside it, even just its newline) or
/// garbage after the last record is dropped with a warning naming it; nothing before it
/// is lost, the search resumes to exactly the uninterrupted result, and the journal it
/// leaves is whole again (the torn tail cut, not buried under new records).
#[test]
fn a_torn_truncated_or_garbage_last_record_is_dropped_and_the_search_resumes_exactly() {
    for method in [Method::Cmaes, Method::Random] {
        let d = dir(&format!("torn-{}", method.name()));
        let settings = quick(method, 40);
        let full = search(settings.clone()).expect("search").to_json();
        let (cp, text) = journal(&d, &settings, 3);
        let last_start = text[..text.len() - 1].rfind('\n').expect("lines") + 1;
        let last_len = text.len() - last_start;
        let mut cases: Vec<(String, String, usize)> = [1, last_len / 3, last_len / 2, last_len - 1]
            .iter()
            .map(|cut| {
                (
                    format!("cut {cut} bytes into record 3"),
                    text[..last_start + cut].to_owned(),
                    18,
                )
            })
            .collect();
        for garbage in [
            "garbage\n",
            "{\"generation\":4}",
            "\0\0\0\0",
            "fnv1a64=0000000000000000 {}\n",
        ] {
            cases.push((
                format!("{garbage:?} appended"),
                format!("{text}{garbage}"),
                27,
            ));
        }
        for (what, damaged, kept) in cases {
            std::fs::write(&cp, &damaged).expect("write");
            let s = Search::resume(settings.clone(), &cp)
                .unwrap_or_else(|e| panic!("{method:?}, {what}: {e}"));
            assert_eq!(s.result().evaluations.len(), kept, "{what}");
            assert!(
                s.warnings()
                    .iter()
                    .any(|w| w.contains("dropped")
                        && w.contains(&format!("record {}", kept / 9 + 1))),
                "{what}: {:?}",
                s.warnings()
            );
            let resumed = s.run(Some(&cp), &mut Quiet).expect("run");
            assert_eq!(resumed.to_json(), full, "{method:?}, {what}");
            let again = Search::resume(settings.clone(), &cp).expect("the journal is whole");
            assert!(
                again.warnings().is_empty(),
                "{what}: {:?}",
                again.warnings()
            );
            assert!(again.done(), "{what}");
            assert_eq!(
                std::fs::read_to_string(&cp).expect("journal"),
                again.journal_text().expect("text"),
                "{what}"
            );
        }
        let _ = std::fs::remove_dir_all(&d);
    }
}

/// A damaged line with records after it is an error naming the line and the record;
/// so is a damaged header.
#[test]
fn damage_before_the_last_record_is_an_error_naming_the_record() {
    let d = dir("middle");
    let settings = quick(Method::Cmaes, 40);
    let (cp, text) = journal(&d, &settings, 3);
    let lines: Vec<&str> = text.lines().collect();
    for (line, needle) in [
        (0, "line 1 (the header)"),
        (2, "line 3 (record 2) is damaged"),
    ] {
        let mut damaged: Vec<String> = lines.iter().map(|l| (*l).to_owned()).collect();
        damaged[line] = damaged[line].replacen("\"weights\":[", "\"weights\":[ ", 1);
        assert_ne!(damaged[line], lines[line]);
        std::fs::write(&cp, damaged.join("\n") + "\n").expect("write");
        let e = Search::resume(settings.clone(), &cp).expect_err("damaged");
        assert!(e.to_string().contains(needle), "{e}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// Re-checksums a journal line after `edit` on its JSON.
fn edit_line(line: &str, edit: &dyn Fn(&mut Value)) -> String {
    let (tag, rest) = line.split_at(line.find("fnv1a64=").expect("checksum"));
    let json = rest.split_once(' ').expect("json").1;
    let mut v: Value = serde_json::from_str(json).expect("json");
    edit(&mut v);
    let json = serde_json::to_string(&v).expect("json");
    format!("{tag}fnv1a64={:016x} {json}", fnv1a64(json.as_bytes()))
}

/// Issue 11, item 13: every field of a journal whose checksums are all valid is checked
/// as strictly as a scenario file — the header's pins against this build, each record
/// against the optimizer's replay (the candidates bit for bit, the population, the
/// budget) — and the first wrong one is named. A file larger than any journal of the
/// search could be is refused before it is read.
#[test]
fn a_hand_edited_journal_with_valid_checksums_is_refused_naming_the_field() {
    type Edit = Box<dyn Fn(&mut Value)>;
    let d = dir("edited");
    let settings = quick(Method::Cmaes, 27);
    let (cp, text) = journal(&d, &settings, 3);
    let lines: Vec<&str> = text.lines().collect();
    let cases: Vec<(usize, Edit, &str)> = vec![
        (
            0,
            Box::new(|v| v["settings"]["budget"] = json!(1_000_000_000_000u64)),
            "`budget` is 1000000000000",
        ),
        (
            0,
            Box::new(|v| v["optimizer"] = json!("random")),
            "field `optimizer`",
        ),
        (
            0,
            Box::new(|v| v["starts"][0][0] = json!(0.01)),
            "field `starts`",
        ),
        (
            0,
            Box::new(|v| v["baseline"]["fitness"] = json!(0.5)),
            "field `baseline.fitness`",
        ),
        (
            0,
            Box::new(|v| v["baseline"]["weights"][0] = json!(0.5)),
            "field `baseline.weights`",
        ),
        (
            0,
            Box::new(|v| v["provenance"]["crate_version"] = json!("9.9.9")),
            "provenance.crate_version",
        ),
        (
            0,
            Box::new(|v| v["extra"] = json!(1)),
            "unknown field `extra`",
        ),
        (
            0,
            Box::new(|v| {
                let t = v["scenario"]["toml"].as_str().expect("toml").replacen(
                    "steps = 15",
                    "steps = 16",
                    1,
                );
                v["scenario"]["toml"] = json!(t);
            }),
            "field `scenario.fnv1a64`",
        ),
        (
            0,
            Box::new(|v| {
                let t = v["scenario"]["toml"].as_str().expect("toml").replacen(
                    "steps = 15",
                    "steps = 16",
                    1,
                );
                v["scenario"]["fnv1a64"] = json!(format!("{:016x}", fnv1a64(t.as_bytes())));
                v["scenario"]["toml"] = json!(t);
            }),
            "field `steps` is 16 in the checkpoint, 15 in the scenario now",
        ),
        (
            2,
            Box::new(|v| v["generation"] = json!(7)),
            "line 3 (record 2): field `generation`",
        ),
        (
            2,
            Box::new(|v| {
                let e = v["evaluations"][0].clone();
                v["evaluations"].as_array_mut().expect("array").push(e);
            }),
            "10 evaluations, but generation 2 has 9",
        ),
        (
            2,
            Box::new(|v| {
                v["evaluations"][4]["weights"]
                    .as_array_mut()
                    .expect("w")
                    .push(json!(0.0))
            }),
            "field `evaluations[4].weights`: 8 weights for 7 features",
        ),
        (
            2,
            Box::new(|v| v["evaluations"][4]["weights"][2] = json!(0.3)),
            "field `evaluations[4].weights`: not the candidate",
        ),
        (
            2,
            Box::new(|v| v["evaluations"][5]["fitness"] = json!(-1.0)),
            "field `evaluations[5].fitness`",
        ),
        (
            2,
            Box::new(|v| v["evaluations"][5]["fitness"] = json!("lots")),
            "evaluations[5].fitness",
        ),
        (
            2,
            Box::new(|v| v["evaluations"][5]["fitness"] = json!(1e300)),
            "field `evaluations[5].fitness`",
        ),
        (
            2,
            Box::new(|v| v["optimizer_fnv1a64"] = json!("0123456789abcdef")),
            "field `optimizer_fnv1a64`",
        ),
    ];
    for (line, edit, needle) in &cases {
        let mut edited: Vec<String> = lines.iter().map(|l| (*l).to_owned()).collect();
        edited[*line] = edit_line(lines[*line], edit.as_ref());
        std::fs::write(&cp, edited.join("\n") + "\n").expect("write");
        let e = Search::resume(settings.clone(), &cp).expect_err(needle);
        assert!(e.to_string().contains(needle), "{needle:?} in {e}");
    }
    // A record after the budget is spent.
    let extra = edit_line(lines[3], &|v| v["generation"] = json!(4));
    std::fs::write(&cp, format!("{text}{extra}\n")).expect("write");
    let e = Search::resume(settings.clone(), &cp).expect_err("beyond the budget");
    assert!(
        e.to_string()
            .contains("line 5 (record 4): a generation after the budget of 27"),
        "{e}"
    );
    // A terabyte (sparse) file: refused by its size, not read.
    let f = std::fs::OpenOptions::new()
        .write(true)
        .open(&cp)
        .expect("open");
    f.set_len(1 << 40).expect("sparse");
    let e = Search::resume(settings, &cp).expect_err("too large");
    assert!(e.to_string().contains("more than any checkpoint"), "{e}");
    let _ = std::fs::remove_file(&cp);
    let _ = std::fs::remove_dir_all(&d);
}

/// Issue 11, item 3: the scenario is pinned by its canonical TOML (`Task::to_toml`),
/// which is deterministic, a fixed point of parse-and-write, and the same for the same
/// scenario written differently (no comments, other key order, blank lines).
#[test]
fn the_scenario_pin_is_canonical() {
    let registry = host_sim::Registry::car();
    let d = dir("canonical");
    for name in ["finite-horizon", "local-opt", "replanning"] {
        let task = registry.load(name).expect("built-in");
        let toml = task.to_toml();
        assert_eq!(
            toml,
            registry.load(name).expect("again").to_toml(),
            "{name}"
        );
        let file = d.join(format!("{name}.toml"));
        std::fs::write(&file, &toml).expect("write");
        let again = registry
            .load(file.to_str().expect("utf-8"))
            .expect("parses");
        assert_eq!(again.to_toml(), toml, "{name}: a fixed point");
        let source = std::fs::read_to_string(format!(
            "{}/../host-sim/scenarios/{name}.toml",
            env!("CARGO_MANIFEST_DIR")
        ))
        .expect("source");
        let mut lines: Vec<&str> = source.lines().filter(|l| !l.starts_with('#')).collect();
        let top = lines
            .iter()
            .position(|l| l.starts_with('['))
            .expect("a table");
        lines[..top].reverse();
        std::fs::write(&file, lines.join("\n\n")).expect("write");
        let rewritten = registry
            .load(file.to_str().expect("utf-8"))
            .expect("parses");
        assert_eq!(rewritten.to_toml(), toml, "{name}: written differently");
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// Issue 11, item 4: the output lock is exclusive (a second holder, even in the same
/// process, is refused with the holder's process id), goes with its holder, and a lock
/// file left behind without a live lock (a killed search) does not block.
#[test]
fn the_output_lock_is_exclusive_and_a_stale_lock_file_does_not_block() {
    let d = dir("lock");
    let out = d.join("r.json");
    let lock = OutputLock::acquire(&out).expect("first");
    let e = OutputLock::acquire(&out).expect_err("second");
    let m = e.to_string();
    assert!(
        m.contains("another search") && m.contains(&format!("pid {}", std::process::id())),
        "{m}"
    );
    drop(lock);
    assert!(!d.join("r.json.lock").exists());
    std::fs::write(
        d.join("r.json.lock"),
        "pid 999999: a search killed long ago\n",
    )
    .expect("write");
    let lock = OutputLock::acquire(&out).expect("a stale lock file does not block");
    drop(lock);
    let _ = std::fs::remove_dir_all(&d);
}
