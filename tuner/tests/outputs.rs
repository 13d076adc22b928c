//! Where the commands write, and what they draw: `tuner reproduce` by default writes
//! under `target/`, never into the committed `report/`; `reproduce` and `study` refuse
//! a folder with files that they did not write; progress bars appear only on a
//! terminal, so piped output has no progress bytes and is the same with and without
//! `-q`.

use std::path::{Path, PathBuf};
use std::process::Command;
use tuner::outputs::{
    prepare_dir, workspace_root_of, REPRODUCE_DEFAULT, REPRODUCE_MARKER, STUDY_MARKER,
};
mod support;
use support::{root, text};

fn dir(name: &str) -> PathBuf {
    support::outside_dir("outputs", name)
}

/// Runs the tuner in `cwd`: (exit code, stdout bytes, stderr bytes).
fn tuner(cwd: &Path, args: &[&str]) -> (i32, Vec<u8>, Vec<u8>) {
    let out = Command::new(env!("CARGO_BIN_EXE_tuner"))
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("tuner runs");
    (out.status.code().unwrap_or(-1), out.stdout, out.stderr)
}

/// Bytes a progress bar draws with: carriage returns and escape sequences.
fn has_progress_bytes(bytes: &[u8]) -> bool {
    bytes.iter().any(|b| *b == b'\r' || *b == 0x1b)
}

#[test]
fn the_workspace_root_is_found_from_any_folder_of_the_checkout_and_not_outside() {
    let root = root();
    assert_eq!(workspace_root_of(&root).as_deref(), Some(root.as_path()));
    assert_eq!(
        workspace_root_of(&root.join("tuner/src")).as_deref(),
        Some(root.as_path())
    );
    // The cart-pole crate's folder is in the same checkout.
    assert_eq!(
        workspace_root_of(&root.join("examples/cartpole")).as_deref(),
        Some(root.as_path())
    );
    let outside = dir("outside");
    assert_eq!(workspace_root_of(&outside), None);
    let _ = std::fs::remove_dir_all(&outside);
}

#[test]
fn the_committed_outputs_carry_their_markers_so_they_can_be_regenerated_in_place() {
    let root = root();
    assert!(root.join("report").join(REPRODUCE_MARKER).is_file());
    for s in ["cartpole-swingup", "cartpole-swingup-lr2"] {
        assert!(root
            .join("examples/cartpole/study")
            .join(s)
            .join(STUDY_MARKER)
            .is_file());
    }
    // The committed markers are the bytes the commands write.
    let d = dir("markers");
    prepare_dir(&d.join("r"), "tuner reproduce", REPRODUCE_MARKER).expect("new");
    prepare_dir(&d.join("s"), "tuner study", STUDY_MARKER).expect("new");
    assert_eq!(
        std::fs::read(d.join("r").join(REPRODUCE_MARKER)).expect("marker"),
        std::fs::read(root.join("report").join(REPRODUCE_MARKER)).expect("committed")
    );
    assert_eq!(
        std::fs::read(d.join("s").join(STUDY_MARKER)).expect("marker"),
        std::fs::read(
            root.join("examples/cartpole/study/cartpole-swingup")
                .join(STUDY_MARKER)
        )
        .expect("committed")
    );
    let _ = std::fs::remove_dir_all(&d);
    // The default folder is not committed: it is under target/.
    assert!(REPRODUCE_DEFAULT.starts_with("target/"));
}

#[test]
fn an_output_folder_is_new_empty_or_an_earlier_output_of_the_same_command() {
    let d = dir("prepare");
    let new = d.join("new");
    prepare_dir(&new, "tuner reproduce", REPRODUCE_MARKER).expect("a new folder");
    assert!(new.join(REPRODUCE_MARKER).is_file());
    std::fs::write(new.join("README.md"), "old report").expect("write");
    prepare_dir(&new, "tuner reproduce", REPRODUCE_MARKER).expect("its own output again");
    // Another command's output, or a folder of one's own with files: refused.
    let e = prepare_dir(&new, "tuner study", STUDY_MARKER).expect_err("not a study");
    assert!(e.contains("refusing to overwrite"), "{e}");
    let mine = d.join("mine");
    std::fs::create_dir_all(&mine).expect("mkdir");
    std::fs::write(mine.join("README.md"), "my notes").expect("write");
    let e = prepare_dir(&mine, "tuner reproduce", REPRODUCE_MARKER).expect_err("refused");
    assert!(e.contains("--out") && e.contains(".tuner-reproduce"), "{e}");
    assert!(!mine.join(REPRODUCE_MARKER).exists());
    let empty = d.join("empty");
    std::fs::create_dir_all(&empty).expect("mkdir");
    prepare_dir(&empty, "tuner study", STUDY_MARKER).expect("an empty folder");
    let file = d.join("file");
    std::fs::write(&file, "x").expect("write");
    assert!(prepare_dir(&file, "tuner study", STUDY_MARKER)
        .expect_err("a file")
        .contains("not a folder"));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn reproduce_and_study_refuse_a_folder_of_someone_elses_files_before_any_work() {
    let d = dir("refuse");
    std::fs::write(d.join("README.md"), "my notes\n").expect("write");
    let out = d.to_str().expect("utf-8");
    for args in [
        vec!["reproduce", "--quick", "--out", out],
        vec![
            "study",
            "--scenario",
            "finite-horizon",
            "--quick",
            "--out",
            out,
        ],
    ] {
        let clock = std::time::Instant::now();
        let (code, _, err) = tuner(&d, &args);
        assert_eq!(code, 1, "{}", text(&err));
        assert!(
            text(&err).contains("refusing to overwrite"),
            "{}",
            text(&err)
        );
        assert!(
            clock.elapsed().as_secs_f64() < 5.0,
            "refused before the work"
        );
    }
    assert_eq!(
        std::fs::read_to_string(d.join("README.md")).expect("kept"),
        "my notes\n"
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn reproduce_writes_under_target_by_default_and_draws_no_progress_into_a_pipe() {
    let d = dir("reproduce");
    let (code, out, err) = tuner(&d, &["reproduce", "--quick"]);
    assert_eq!(code, 0, "{}", text(&err));
    let folder = d.join(REPRODUCE_DEFAULT);
    for f in [
        "README.md",
        "generalization.svg",
        "reductions.svg",
        REPRODUCE_MARKER,
    ] {
        assert!(folder.join(f).is_file(), "{f}");
    }
    assert!(!d.join("report").exists());
    assert!(!has_progress_bytes(&out) && !has_progress_bytes(&err));
    assert!(err.is_empty(), "{}", text(&err));
    assert!(text(&out).contains("wrote target/reproduce/README.md"));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn study_and_search_draw_no_progress_into_a_pipe_and_print_the_same_as_with_q() {
    let d = dir("pipe");
    let runs: Vec<(Vec<&str>, &str)> = vec![
        (
            vec!["study", "--scenario", "finite-horizon", "--quick", "--out"],
            "study",
        ),
        (
            vec![
                "search",
                "--scenario",
                "finite-horizon",
                "--budget",
                "20",
                "--out",
            ],
            "r.json",
        ),
    ];
    for (args, out) in runs {
        let loud = [args.clone(), vec![out]].concat();
        let quiet_out = format!("q-{out}");
        let quiet = [args, vec![&quiet_out, "-q"]].concat();
        let (code, out1, err1) = tuner(&d, &loud);
        assert_eq!(code, 0, "{}", text(&err1));
        let (code, out2, err2) = tuner(&d, &quiet);
        assert_eq!(code, 0, "{}", text(&err2));
        assert!(!has_progress_bytes(&out1) && !has_progress_bytes(&err1));
        assert_eq!(text(&err1), text(&err2));
        // The same words (but the wall time).
        let words = |b: &[u8]| {
            text(b)
                .replace(&quiet_out, out)
                .lines()
                .filter(|l| !l.contains(" took "))
                .collect::<Vec<_>>()
                .join("\n")
        };
        assert_eq!(words(&out1), words(&out2));
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// On a terminal (a pseudo-terminal from `script`, where it exists) the search draws
/// its bar on standard error.
#[test]
fn search_draws_its_bar_on_a_terminal() {
    if Command::new("script").arg("--version").output().is_err() {
        eprintln!("no `script` program: the terminal case is not checked here");
        return;
    }
    let d = dir("tty");
    let command = format!(
        "{} search --scenario local-opt --budget 40 --out r.json",
        env!("CARGO_BIN_EXE_tuner")
    );
    let out = Command::new("script")
        .args(["-qec", &command, "/dev/null"])
        .current_dir(&d)
        .output()
        .expect("script runs");
    assert!(out.status.success(), "{}", text(&out.stderr));
    let all = text(&out.stdout);
    assert!(all.contains("/40 evaluations"), "the bar: {all}");
    let _ = std::fs::remove_dir_all(&d);
}
