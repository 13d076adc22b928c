//! `scripts/ship.sh`, run in a copy of the files it touches (results/, the baked pair,
//! firmware/traces/) with a stand-in for `firmware/check.sh`: a result given from
//! another folder is shipped and baked; when a step fails, every file the script
//! added or changed is put back, its temporary folder is gone and the failing step's
//! status is the script's.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
mod support;
use support::root;

/// A copy of the checkout's parts that ship.sh touches, in a fresh folder, with
/// `firmware/check.sh` replaced by a script that rewrites a trace, adds one, and exits
/// with `check_status`.
fn tree(name: &str, check_status: i32) -> PathBuf {
    let t = std::env::temp_dir().join(format!("tuner-ship-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&t);
    for d in [
        "scripts",
        "results",
        "mpc-core/src/driving",
        "include",
        "firmware/traces",
        "tmp",
    ] {
        std::fs::create_dir_all(t.join(d)).expect("mkdir");
    }
    let copy = |from: &str| {
        std::fs::copy(root().join(from), t.join(from)).expect(from);
    };
    copy("scripts/ship.sh");
    for r in ["finite-horizon", "local-opt", "replanning"] {
        copy(&format!("results/{r}.json"));
    }
    copy("mpc-core/src/driving/tuned.rs");
    copy("include/ocd_weights.h");
    copy("firmware/traces/finite-horizon.trace");
    std::fs::write(
        t.join("firmware/check.sh"),
        format!(
            "echo changed > firmware/traces/finite-horizon.trace\n\
             echo new > firmware/traces/new.trace\n\
             exit {check_status}\n"
        ),
    )
    .expect("check.sh");
    t
}

/// Every file under `dir` with its bytes (the temporary folder `tmp/` left out).
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    fn walk(base: &Path, d: &Path, out: &mut BTreeMap<PathBuf, Vec<u8>>) {
        for e in std::fs::read_dir(d).expect("read_dir") {
            let p = e.expect("entry").path();
            if p.is_dir() {
                if p != base.join("tmp") {
                    walk(base, &p, out);
                }
            } else {
                let rel = p.strip_prefix(base).expect("inside").to_path_buf();
                out.insert(rel, std::fs::read(&p).expect("read"));
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

/// Runs `<tree>/scripts/ship.sh args` in `cwd` with the built tuner: (status, stderr).
fn ship(tree: &Path, cwd: &Path, args: &[&str]) -> (i32, String) {
    let out = Command::new("bash")
        .arg(tree.join("scripts/ship.sh"))
        .args(args)
        .current_dir(cwd)
        .env("OCD_TUNER", env!("CARGO_BIN_EXE_tuner"))
        .env("TMPDIR", tree.join("tmp"))
        .output()
        .expect("bash runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A result of a scenario file of one's own (`my-road`, the car), in a folder `elsewhere`
/// beside the tree, its scenario file deleted.
fn own_result(t: &Path) -> PathBuf {
    let elsewhere = t.join("tmp/elsewhere");
    std::fs::create_dir_all(&elsewhere).expect("mkdir");
    let toml = host_sim::Scenario::builtin("finite-horizon")
        .expect("built-in")
        .to_toml()
        .replacen("name = \"finite-horizon\"", "name = \"my-road\"", 1);
    std::fs::write(elsewhere.join("my.toml"), toml).expect("scenario");
    let out = Command::new(env!("CARGO_BIN_EXE_tuner"))
        .args([
            "search",
            "--scenario",
            "my.toml",
            "--budget",
            "12",
            "--validate",
            "2",
            "-q",
            "--out",
            "my.json",
        ])
        .current_dir(&elsewhere)
        .output()
        .expect("tuner runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::remove_file(elsewhere.join("my.toml")).expect("deleted");
    elsewhere.join("my.json")
}

#[test]
fn a_failing_firmware_check_puts_back_every_file_ship_changed() {
    let t = tree("check-fails", 3);
    let result = own_result(&t);
    let before = snapshot(&t);
    // Given as a path relative to another folder.
    let (code, err) = ship(&t, result.parent().expect("folder"), &["my.json"]);
    assert_eq!(code, 3, "{err}");
    assert!(err.contains("putting back what it changed"), "{err}");
    assert_eq!(snapshot(&t), before, "every file as it was");
    assert!(!t.join("results/my-road.json").exists());
    let left: Vec<_> = std::fs::read_dir(t.join("tmp"))
        .expect("tmp")
        .map(|e| e.expect("entry").file_name())
        .filter(|n| n != "elsewhere")
        .collect();
    assert!(left.is_empty(), "temporary files left: {left:?}");
    let _ = std::fs::remove_dir_all(&t);
}

#[test]
fn a_failing_bake_puts_back_the_results_it_shipped() {
    let t = tree("bake-fails", 0);
    let bad = t.join("tmp/bad.json");
    std::fs::write(&bad, "{\"scenario\": \"bogus\"}\n").expect("write");
    let before = snapshot(&t);
    let (code, err) = ship(&t, &t.join("tmp"), &["bad.json"]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("format"), "the bake's error: {err}");
    assert_eq!(snapshot(&t), before);
    let _ = std::fs::remove_dir_all(&t);
}

#[test]
fn a_result_from_another_folder_is_shipped_and_baked_with_the_others() {
    let t = tree("ships", 0);
    let result = own_result(&t);
    let (code, err) = ship(&t, &t.join("tmp"), &["elsewhere/my.json"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        std::fs::read(t.join("results/my-road.json")).expect("shipped"),
        std::fs::read(&result).expect("result")
    );
    let header = std::fs::read_to_string(t.join("include/ocd_weights.h")).expect("header");
    assert!(header.contains("OCD_MY_ROAD["), "{header}");
    assert!(header.contains("OCD_FINITE_HORIZON["));
    assert!(
        t.join("firmware/traces/new.trace").exists(),
        "the check ran"
    );
    let _ = std::fs::remove_dir_all(&t);
}

#[test]
fn ship_refuses_a_missing_result_and_changes_nothing() {
    let t = tree("missing", 0);
    let before = snapshot(&t);
    let (code, err) = ship(&t, &t, &["nope.json"]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("nope.json: no such file"), "{err}");
    assert_eq!(snapshot(&t), before);
    let _ = std::fs::remove_dir_all(&t);
}
