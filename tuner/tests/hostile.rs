//! The tuner used as a careless or hostile user would: strings in a result file or a
//! checkpoint that would become code in the baked files, outputs that are not regular
//! files (devices, FIFOs, folders, links), outputs that are inputs, marker links, and
//! a file of the user's at a temporary path. Each is refused before any write, and
//! nothing the user had is changed or removed.

use std::os::unix::fs::FileTypeExt as _;
use std::path::{Path, PathBuf};
use std::process::Command;
mod support;
use support::{root, s, text};

fn dir(name: &str) -> PathBuf {
    support::dir("hostile", name)
}

/// Runs the tuner (no kill point): (exit code, stdout, stderr).
fn tuner(args: &[&str]) -> (i32, String, String) {
    let o = support::tuner(args);
    (
        o.status.code().unwrap_or(-1),
        text(&o.stdout),
        text(&o.stderr),
    )
}

/// The committed car result, as JSON.
fn car_result() -> serde_json::Value {
    let t = std::fs::read_to_string(root().join("results/finite-horizon.json")).expect("result");
    serde_json::from_str(&t).expect("json")
}

fn write_json(path: &Path, v: &serde_json::Value) {
    std::fs::write(path, serde_json::to_string_pretty(v).expect("json")).expect("written");
}

/// FNV-1a, 64 bits: the journal's checksum.
fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(*b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

fn mkfifo(path: &Path) {
    let ok = Command::new("mkfifo")
        .arg(path)
        .status()
        .expect("mkfifo runs")
        .success();
    assert!(ok, "mkfifo {path:?}");
}

#[test]
fn provenance_strings_that_would_become_code_are_refused_naming_the_field() {
    let d = dir("provenance");
    let cases = [
        ("crate_version", "0.1.0\ncompile_error!(\"x\");\n//"),
        ("git_commit", "abc */\n#error x\n/*"),
        ("git_commit", "3b38908ccab5ee16dab7376c27d0c9e845c721a"),
        ("crate_version", ""),
    ];
    for (field, value) in cases {
        let mut r = car_result();
        r["provenance"][field] = value.into();
        let path = d.join("r.json");
        write_json(&path, &r);
        let (rs, h) = (d.join("w.rs"), d.join("w.h"));
        let (code, _, err) = tuner(&["bake", s(&path), "--rust", s(&rs), "--header", s(&h)]);
        assert_eq!(code, 1, "{field} = {value:?}: {err}");
        assert!(err.contains(&format!("provenance.{field}")), "{err}");
        assert!(!rs.exists() && !h.exists(), "{field}: nothing is written");
    }
    // The shipped value passes.
    let path = d.join("r.json");
    write_json(&path, &car_result());
    let (rs, h) = (d.join("w.rs"), d.join("w.h"));
    let (code, _, err) = tuner(&["bake", s(&path), "--rust", s(&rs), "--header", s(&h)]);
    assert_eq!(code, 0, "{err}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_hand_edited_checkpoint_header_cannot_carry_code_into_the_result() {
    let d = dir("journal");
    let out = d.join("r.json");
    let args = [
        "search",
        "--scenario",
        "finite-horizon",
        "--budget",
        "18",
        "--inits",
        "1",
        "--validate",
        "0",
        "--quiet",
        "--out",
        s(&out),
    ];
    // Killed before its first generation: the checkpoint holds the header alone.
    let o = support::command(&args)
        .env(tuner::search::KILL_AT_VAR, "2")
        .output()
        .expect("tuner runs");
    assert!(!o.status.success());
    let checkpoint = d.join("r.json.checkpoint");
    let journal = std::fs::read_to_string(&checkpoint).expect("a checkpoint");
    let first = journal.lines().next().expect("a header");
    let json = &first[first.find(" {").expect("the header JSON") + 1..];
    let mut header: serde_json::Value = serde_json::from_str(json).expect("header JSON");
    header["provenance"]["git_commit"] = "abc */\n#error x\n/*".into();
    let json = serde_json::to_string(&header).expect("json");
    let edited = format!(
        "ocd-mpc tuner journal v2 fnv1a64={:016x} {json}\n",
        fnv1a64(json.as_bytes())
    );
    std::fs::write(&checkpoint, &edited).expect("edited");
    let mut resume = args.to_vec();
    resume.push("--resume");
    let (code, _, err) = tuner(&resume);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("git_commit") && err.contains("40 lowercase"),
        "{err}"
    );
    assert!(!out.exists(), "no result is written");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn outputs_that_are_not_regular_files_are_refused_before_any_work() {
    let d = dir("not-files");
    let fifo = d.join("fifo");
    mkfifo(&fifo);
    let sub = d.join("sub");
    std::fs::create_dir(&sub).expect("dir");
    let target = d.join("target.json");
    std::fs::write(&target, "mine").expect("written");
    let link = d.join("link.json");
    std::os::unix::fs::symlink(&target, &link).expect("link");
    let search = |out: &Path| {
        tuner(&[
            "search",
            "--scenario",
            "finite-horizon",
            "--budget",
            "9",
            "--quiet",
            "--out",
            s(out),
        ])
    };
    for (out, says) in [
        (Path::new("/dev/full"), "not a regular file"),
        (Path::new("/dev/null"), "not a regular file"),
        (fifo.as_path(), "not a regular file"),
        (sub.as_path(), "is a directory"),
        (link.as_path(), "symbolic link"),
    ] {
        let (code, _, err) = search(out);
        assert_eq!(code, 1, "{out:?}: {err}");
        assert!(err.contains(says), "{out:?}: {err}");
    }
    assert!(std::fs::metadata("/dev/full")
        .expect("/dev/full")
        .file_type()
        .is_char_device());
    assert!(std::fs::symlink_metadata(&fifo)
        .expect("fifo")
        .file_type()
        .is_fifo());
    assert!(std::fs::symlink_metadata(&link)
        .expect("link")
        .file_type()
        .is_symlink());
    assert_eq!(std::fs::read_to_string(&target).expect("target"), "mine");
    assert!(
        !d.join("link.json.lock").exists(),
        "the link was not locked"
    );

    // Bake: a device, a FIFO or a folder as either output, before the Rust module is
    // written.
    let good = d.join("good.json");
    write_json(&good, &car_result());
    let rs = d.join("w.rs");
    for (flag, bad) in [
        ("--rust", Path::new("/dev/full")),
        ("--rust", fifo.as_path()),
        ("--header", sub.as_path()),
        ("--header", link.as_path()),
    ] {
        let h = d.join("w.h");
        let (r, h) = if flag == "--rust" {
            (bad, h.as_path())
        } else {
            (rs.as_path(), bad)
        };
        let (code, _, err) = tuner(&["bake", s(&good), "--rust", s(r), "--header", s(h)]);
        assert_eq!(code, 1, "{flag} {bad:?}: {err}");
        assert!(err.contains(flag), "{err}");
        assert!(
            !rs.exists(),
            "{flag} {bad:?}: the Rust module is not written"
        );
        let leftovers: Vec<_> = std::fs::read_dir(&d)
            .expect("dir")
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".tmp"))
            .collect();
        assert!(leftovers.is_empty(), "{leftovers:?}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn an_output_that_is_an_input_is_refused() {
    let d = dir("input");
    let good = d.join("good.json");
    write_json(&good, &car_result());
    let before = std::fs::read(&good).expect("good");
    let h = d.join("w.h");
    let (code, _, err) = tuner(&["bake", s(&good), "--rust", s(&good), "--header", s(&h)]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("is the input"), "{err}");
    // Through a second name (a hard link) too.
    let other = d.join("other.json");
    std::fs::hard_link(&good, &other).expect("hard link");
    let rs = d.join("w.rs");
    let (code, _, err) = tuner(&["bake", s(&good), "--rust", s(&rs), "--header", s(&other)]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("is the input"), "{err}");
    assert_eq!(
        std::fs::read(&good).expect("good"),
        before,
        "the result is unchanged"
    );
    assert!(!rs.exists() && !h.exists());

    // A search whose --out is its scenario file.
    let scenario = d.join("s.toml");
    let toml = std::fs::read_to_string(root().join("results/finite-horizon-budget.toml"))
        .expect("a scenario file");
    std::fs::write(&scenario, &toml).expect("scenario");
    let (code, _, err) = tuner(&[
        "search",
        "--scenario",
        s(&scenario),
        "--budget",
        "9",
        "--quiet",
        "--out",
        s(&scenario),
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("is the input"), "{err}");
    assert_eq!(std::fs::read_to_string(&scenario).expect("scenario"), toml);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_marker_that_is_a_link_is_never_written_through() {
    let d = dir("marker");
    let victim = d.join("victim.txt");
    std::fs::write(&victim, "precious").expect("victim");
    let out = d.join("study");
    std::fs::create_dir(&out).expect("dir");
    std::os::unix::fs::symlink(&victim, out.join(".tuner-study")).expect("link");
    let (code, _, err) = tuner(&[
        "study",
        "--scenario",
        "finite-horizon",
        "--quick",
        "--quiet",
        "--out",
        s(&out),
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("symbolic link"), "{err}");
    assert_eq!(
        std::fs::read_to_string(&victim).expect("victim"),
        "precious"
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_file_of_the_users_at_a_temporary_path_is_never_removed() {
    let d = dir("tmp");
    let out = d.join("r.json");
    let tmp = d.join("r.json.tmp");
    std::fs::write(&tmp, "notes\n").expect("notes");
    // Refused for another reason (no such scenario): the notes stay.
    let (code, _, err) = tuner(&["search", "--scenario", "bogus", "--out", s(&out)]);
    assert_ne!(code, 0, "{err}");
    assert_eq!(std::fs::read_to_string(&tmp).expect("notes"), "notes\n");
    // A search that would write through it is refused before it starts.
    let (code, _, err) = tuner(&[
        "search",
        "--scenario",
        "finite-horizon",
        "--budget",
        "9",
        "--quiet",
        "--out",
        s(&out),
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("r.json.tmp") && err.contains("left alone"),
        "{err}"
    );
    assert_eq!(std::fs::read_to_string(&tmp).expect("notes"), "notes\n");
    // The same for a bake's temporary files.
    let good = d.join("good.json");
    write_json(&good, &car_result());
    let (rs, h) = (d.join("w.rs"), d.join("w.h"));
    std::fs::write(d.join("w.h.tmp"), "my header notes\n").expect("notes");
    let (code, _, err) = tuner(&["bake", s(&good), "--rust", s(&rs), "--header", s(&h)]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("w.h.tmp") && err.contains("left alone"),
        "{err}"
    );
    assert_eq!(
        std::fs::read_to_string(d.join("w.h.tmp")).expect("notes"),
        "my header notes\n"
    );
    assert!(!rs.exists());
    let _ = std::fs::remove_dir_all(&d);
}

/// Bakes `r` (written to `d/<name>.json`): (exit code, stderr).
fn bake_json(d: &Path, name: &str, r: &serde_json::Value) -> (i32, String) {
    let path = d.join(format!("{name}.json"));
    write_json(&path, r);
    let (rs, h) = (d.join(format!("{name}.rs")), d.join(format!("{name}.h")));
    let (code, _, err) = tuner(&["bake", s(&path), "--rust", s(&rs), "--header", s(&h)]);
    assert!(code == 0 || !rs.exists(), "{name}: refused, yet written");
    (code, err)
}

/// `r` with `edit` applied to its best and to the evaluation it is (so that the file's
/// own consistency checks still pass).
fn edit_best(r: &mut serde_json::Value, edit: impl Fn(&mut serde_json::Value)) {
    let best = r["best"].clone();
    for e in r["evaluations"].as_array_mut().expect("evaluations") {
        if *e == best {
            edit(e);
        }
    }
    edit(&mut r["best"]);
}

#[test]
fn a_forged_result_is_refused_by_bake_naming_the_claim() {
    let d = dir("forged");
    // The shipped file bakes (its best rolls out to its fitness bit for bit).
    assert_eq!(bake_json(&d, "good", &car_result()).0, 0);

    // The best's fitness edited (in the best and in its evaluation).
    let mut r = car_result();
    edit_best(&mut r, |b| b["fitness"] = 0.001.into());
    let (code, err) = bake_json(&d, "fitness", &r);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("best.fitness") && err.contains("roll out"),
        "{err}"
    );

    // A best that is not the lowest evaluation.
    let mut r = car_result();
    r["evaluations"][0]["fitness"] = 1e-6.into();
    let (code, err) = bake_json(&d, "lowest", &r);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("not the lowest"), "{err}");

    // Weights x1000 (the fitness unchanged: the planner's argmin is scale-free).
    let mut r = car_result();
    edit_best(&mut r, |b| {
        for w in b["weights"].as_array_mut().expect("weights") {
            *w = (w.as_f64().expect("number") * 1000.0).into();
        }
    });
    let (code, err) = bake_json(&d, "scaled", &r);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("best.weights: length"), "{err}");

    // A made-up held-out check.
    let mut r = car_result();
    r["validation"]["best"] = 0.0001.into();
    let (code, err) = bake_json(&d, "validation", &r);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("validation:") && err.contains("held-out"),
        "{err}"
    );

    // Starts that are not the ones the seed draws.
    let mut r = car_result();
    r["starts"][0][0] = 0.5.into();
    let (code, err) = bake_json(&d, "starts", &r);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("starts: not the"), "{err}");

    // A plant the car's program does not know.
    let mut r = car_result();
    r["plant"] = "other".into();
    let (code, err) = bake_json(&d, "plant", &r);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("plant other") && err.contains("does not know"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

/// Rewrites generation record `k` (1-based line index) of a journal with `edit`,
/// recomputing its checksum as a forger would.
fn forge_record(journal: &str, k: usize, edit: impl Fn(&mut serde_json::Value)) -> String {
    let mut lines: Vec<String> = journal.lines().map(str::to_owned).collect();
    let line = &lines[k];
    let json = &line[line.find(' ').expect("checksum") + 1..];
    let mut v: serde_json::Value = serde_json::from_str(json).expect("record JSON");
    edit(&mut v);
    let json = serde_json::to_string(&v).expect("json");
    lines[k] = format!("fnv1a64={:016x} {json}", fnv1a64(json.as_bytes()));
    lines.join("\n") + "\n"
}

#[test]
fn a_journal_record_with_a_forged_fitness_is_caught_before_the_resumed_search_reports() {
    let d = dir("forged-journal");
    let out = d.join("r.json");
    let args = [
        "search",
        "--scenario",
        "finite-horizon",
        "--method",
        "random",
        "--budget",
        "27",
        "--inits",
        "2",
        "--validate",
        "0",
        "--quiet",
        "--out",
        s(&out),
    ];
    // Killed before its third generation: two generation records.
    let o = support::command(&args)
        .env(tuner::search::KILL_AT_VAR, "4")
        .output()
        .expect("tuner runs");
    assert!(!o.status.success());
    let checkpoint = d.join("r.json.checkpoint");
    let journal = std::fs::read_to_string(&checkpoint).expect("a checkpoint");
    assert!(journal.lines().count() >= 2, "{journal}");
    let forged = forge_record(&journal, 1, |v| {
        v["evaluations"][3]["fitness"] = 1e-9.into();
    });
    std::fs::write(&checkpoint, &forged).expect("forged");
    let mut resume = args.to_vec();
    resume.push("--resume");
    let (code, stdout, err) = tuner(&resume);
    assert_eq!(code, 1, "{stdout}{err}");
    assert!(
        err.contains("best.fitness") && err.contains("roll out"),
        "{err}"
    );
    assert!(!stdout.contains("reduction"), "{stdout}");
    assert!(!out.exists(), "no result is written");
    assert!(checkpoint.exists(), "the checkpoint is kept");
    let _ = std::fs::remove_dir_all(&d);
}
