//! `tuner study` on the paper's car, a task without a goal: no goal columns, the
//! searches' own numbers, the command line's files.

use host_sim::task::Registry;
use tuner::search::Method;
use tuner::study::{self, StudyPlan};

#[test]
fn a_study_of_the_car_has_no_goal_columns_and_keeps_the_searches_numbers() {
    let plan = StudyPlan {
        trials: 1,
        budget: 3,
        test_starts: 2,
        ..StudyPlan::quick()
    };
    let st = study::run(&Registry::car(), "finite-horizon", &plan, &[Method::Random]).unwrap();
    assert_eq!(st.goal, None);
    let t = &st.trials[0];
    assert!(t.baseline.reached.is_none() && t.methods[0].test.reached.is_none());
    assert_eq!(
        t.baseline.mean.to_bits(),
        t.methods[0].result.baseline.fitness.to_bits()
    );
    assert_eq!(st.test_baseline.costs.len(), 2);
    let md = study::markdown(&st);
    assert!(
        md.contains("| trial | C | random C′ | random reduction |"),
        "{md}"
    );
    assert!(!md.contains("upright"), "{md}");
}

#[test]
fn the_study_command_writes_its_tables_and_result_files() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("ocd-study-cli-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_tuner"))
        .args(["study", "--scenario", "finite-horizon", "--trials", "1"])
        .args(["--budget", "2", "--test-starts", "1", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for f in [
        "study.md",
        "study.json",
        "trial-1-cmaes.json",
        "trial-1-random.json",
    ] {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
    let bad = std::process::Command::new(env!("CARGO_BIN_EXE_tuner"))
        .args([
            "study",
            "--scenario",
            "finite-horizon",
            "--math",
            "f16",
            "--out",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    // `--math` is a value enum (issue 13, item 7): an unknown value is clap's usage
    // error, exit 2, naming the flag and listing the values.
    assert_eq!(bad.status.code(), Some(2));
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("--math") && err.contains("mixed"), "{err}");
    // An --out that is a file is refused before any search runs.
    let file = dir.join("study.md");
    let started = std::time::Instant::now();
    let bad = std::process::Command::new(env!("CARGO_BIN_EXE_tuner"))
        .args([
            "study",
            "--scenario",
            "finite-horizon",
            "--budget",
            "100000",
            "--out",
        ])
        .arg(&file)
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--out"));
    assert!(
        started.elapsed().as_secs() < 5,
        "refused only after searching"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_study_of_a_bad_scenario_leaves_no_folder_behind() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("ocd-study-bad-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let bad = dir.with_extension("toml");
    std::fs::write(&bad, "steps = \"many\"\n").expect("write");
    for scenario in [bad.to_str().expect("utf-8"), "no-such-scenario"] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_tuner"))
            .args([
                "study",
                "--scenario",
                scenario,
                "--trials",
                "1",
                "--budget",
                "2",
            ])
            .arg("--out")
            .arg(&dir)
            .output()
            .expect("tuner runs");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{scenario}: {err}");
        assert!(err.starts_with("error: scenario: "), "{scenario}: {err}");
        assert!(!dir.exists(), "{scenario}: {} was created", dir.display());
    }
    let _ = std::fs::remove_file(&bad);
}

#[test]
fn a_study_plan_out_of_range_is_refused_by_its_flag_before_anything() {
    // Each would have panicked (a capacity overflow drawing 2^64-1 held-out starts), run
    // a trial whose seed is the held-out stream's (trials ≥ 32343), or divided by zero
    // starts.
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("ocd-study-range-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let huge = u64::MAX.to_string();
    for (flag, value) in [
        ("--trials", "0"),
        ("--trials", "32343"),
        ("--budget", "0"),
        ("--budget", "1000001"),
        ("--test-starts", "0"),
        ("--test-starts", huge.as_str()),
    ] {
        let mut args = vec!["study", "--scenario", "replanning"];
        for (f, v) in [("--trials", "1"), ("--budget", "2"), ("--test-starts", "2")] {
            args.extend([f, if f == flag { value } else { v }]);
        }
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_tuner"))
            .args(&args)
            .arg("--out")
            .arg(&dir)
            .output()
            .expect("tuner runs");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{flag} {value}: {err}");
        assert!(
            err.starts_with(&format!("error: {flag} {value}: must be 1 to ")),
            "{flag} {value}: {err}"
        );
        assert!(
            !dir.exists(),
            "{flag} {value}: {} was created",
            dir.display()
        );
    }
    let plan = StudyPlan {
        trials: study::MAX_TRIALS,
        ..StudyPlan::quick()
    };
    assert_eq!(plan.check(), Ok(()));
    assert!(StudyPlan {
        trials: study::MAX_TRIALS + 1,
        ..plan
    }
    .check()
    .is_err());
}
