//! Issue 12, items 1 and 2: a method's column is its own best, and the held-out check
//! (`tuner search --validate`) that `tuner bake` enforces.

use host_sim::task::Registry;
use std::path::{Path, PathBuf};
use tuner::reproduce::own_best;
use tuner::result::SearchResult;
use tuner::search::{search, start_seed, validate, Problem, Settings};
mod support;
use support::{s, tuner};

fn dir(name: &str) -> PathBuf {
    support::dir("validate", name)
}

#[test]
fn a_methods_column_is_its_own_best_even_when_worse_than_the_true_weights() {
    // One candidate: on finite-horizon seed 1 it is worse than the true weights.
    let r = search(Settings {
        budget: 1,
        ..Settings::paper("finite-horizon")
    })
    .unwrap();
    let best = r.best.as_ref().unwrap().fitness;
    assert!(best > r.baseline.fitness, "the case needs a worse best");
    assert_eq!(own_best(&r).unwrap().to_bits(), best.to_bits());
}

#[test]
fn the_held_out_check_uses_starts_no_training_seed_draws_and_their_costs() {
    let settings = Settings {
        budget: 9,
        inits: 2,
        ..Settings::paper("finite-horizon")
    };
    let problem = Problem::with_registry(&Registry::car(), &settings).unwrap();
    let r = search(settings).unwrap();
    let v = validate(&problem, &r, 5).unwrap();
    assert_eq!(v.starts.len(), 5);
    for st in &v.starts {
        assert!(!r.starts.contains(st), "a training start is held out");
    }
    // The numbers are the mean true costs of the two weight vectors on those starts.
    let test = Problem::on_starts(
        problem.task.clone(),
        (0..5)
            .map(|j| {
                problem
                    .task
                    .sample_start(start_seed(tuner::reproduce::TEST_SEED, j))
            })
            .collect(),
        vec![None; 5],
        problem.math,
    );
    let f = test
        .fitness(&[r.baseline.weights.clone(), r.best.clone().unwrap().weights])
        .unwrap();
    assert_eq!((v.true_weights, v.best), (f[0], f[1]));
    assert!(validate(&problem, &r, 0).is_err());
}

#[test]
fn the_held_out_seed_as_training_seed_is_refused_before_the_search() {
    // `--seed 32343` draws the training starts from the held-out stream itself.
    let settings = Settings {
        budget: 3,
        inits: 2,
        seed: tuner::reproduce::TEST_SEED,
        ..Settings::paper("replanning")
    };
    let problem = Problem::with_registry(&Registry::car(), &settings).unwrap();
    let r = search(settings).unwrap();
    let e = validate(&problem, &r, 4).unwrap_err().to_string();
    assert!(e.contains("training start 0 is held-out start 0"), "{e}");
    // One held-out start more than the training ones still overlaps; a seed next to
    // it does not.
    assert!(tuner::search::check_held_out(&problem, 1).is_err());
    let other = Problem::with_registry(
        &Registry::car(),
        &Settings {
            inits: 24,
            seed: tuner::reproduce::TEST_SEED + 1,
            ..Settings::paper("replanning")
        },
    )
    .unwrap();
    assert_eq!(tuner::search::check_held_out(&other, 24).unwrap().len(), 24);

    // The command line refuses before searching: no result, no checkpoint, no lock.
    let d = dir("heldseed");
    let out = d.join("r.json");
    let seed = tuner::reproduce::TEST_SEED.to_string();
    let (seed, out_s) = (seed.as_str(), s(&out));
    let args = |validate: &'static str| {
        [
            "search",
            "--scenario",
            "replanning",
            "--seed",
            seed,
            "--inits",
            "2",
            "--budget",
            "3",
            "--quiet",
            "--validate",
            validate,
            "--out",
            out_s,
        ]
    };
    let o = tuner(&args("24"));
    assert_eq!(o.status.code(), Some(2), "{o:?}");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("is held-out start") && err.contains("--validate 0"),
        "{err}"
    );
    assert!(
        std::fs::read_dir(&d).unwrap().next().is_none(),
        "a refused search left files"
    );
    // Too many held-out starts is refused too (2^64-1 was a capacity-overflow panic).
    let huge = u64::MAX.to_string();
    let o = tuner(&[
        "search",
        "--scenario",
        "replanning",
        "--budget",
        "2",
        "--quiet",
        "--validate",
        &huge,
        "--out",
        s(&out),
    ]);
    assert_eq!(o.status.code(), Some(2), "{o:?}");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("at most 10000 held-out starts"), "{err}");
    assert!(std::fs::read_dir(&d).unwrap().next().is_none());
    // The user who means to train on those starts says so.
    let o = tuner(&args("0"));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(SearchResult::read(&out).unwrap().validation.is_none());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn search_records_the_held_out_check_and_bake_refuses_a_worse_result() {
    let d = dir("bake");
    let out = d.join("r.json");
    let o = tuner(&[
        "search",
        "--scenario",
        "finite-horizon",
        "--budget",
        "9",
        "--validate",
        "4",
        "--quiet",
        "--out",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("held out (4 starts):  true weights"),
        "{stdout}"
    );
    let r = SearchResult::read(&out).unwrap();
    let v = r.validation.clone().expect("a validation");
    assert_eq!(v.starts.len(), 4);

    // An edited file whose "held-out" starts include a training start is refused,
    // naming the field (bake reads result files through the same checks).
    let mut edited = r.clone();
    let mut ev = v.clone();
    ev.starts[2] = r.starts[0].clone();
    edited.validation = Some(ev);
    let e = SearchResult::parse(&edited.to_json()).unwrap_err();
    assert_eq!(
        e,
        (
            "validation.starts[2]".to_owned(),
            "is training start 0: not a held-out check".to_owned()
        )
    );

    // The same result, its held-out best made worse than the true weights.
    let mut worse = r.clone();
    let mut wv = v.clone();
    wv.best = wv.true_weights * 1.5;
    worse.validation = Some(wv);
    let worse_path = d.join("worse.json");
    std::fs::write(&worse_path, worse.to_json()).unwrap();
    let (rs, h) = (d.join("t.rs"), d.join("t.h"));
    let bake = |extra: &[&str], file: &Path| {
        let mut args = vec!["bake", s(file), "--rust", s(&rs), "--header", s(&h)];
        args.extend_from_slice(extra);
        tuner(&args)
    };
    // A made-up held-out check is caught: bake runs it again.
    let o = bake(&[], &worse_path);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("validation: the file says best")
            && err.contains(&format!("{}", worse.validation.as_ref().unwrap().best)),
        "{err}"
    );
    assert!(!rs.exists() && !h.exists(), "a refused bake wrote files");
    let o = bake(&["--allow-worse"], &worse_path);
    assert_eq!(
        o.status.code(),
        Some(1),
        "--allow-worse does not bake a forged check"
    );
    // The held-out rule itself (a real worse result is the cart-pole's shipped
    // `cartpole-swingup.json`, baked in examples/cartpole/tests/result_files.rs).
    let read = tuner::bake::read_with_registry(
        &host_sim::Registry::car(),
        std::slice::from_ref(&worse_path),
    )
    .expect("reads");
    let e = tuner::bake::check_validation(&read, false).expect_err("worse");
    assert!(e.contains("--allow-worse"), "{e}");
    let w = tuner::bake::check_validation(&read, true).expect("allowed");
    assert!(w.iter().any(|w| w.contains("baked anyway")), "{w:?}");

    // Without a held-out check: baked, with a warning.
    let mut none = r.clone();
    none.validation = None;
    let none_path = d.join("none.json");
    std::fs::write(&none_path, none.to_json()).unwrap();
    let o = bake(&[], &none_path);
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("no held-out check"));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn the_shipped_results_hold_on_held_out_starts() {
    // Every shipped car result carries a held-out check that its weights pass.
    for name in ["finite-horizon", "local-opt", "replanning"] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../results")
            .join(format!("{name}.json"));
        let r = SearchResult::read(&path).unwrap();
        let v = r.validation.expect("the shipped result is validated");
        assert!(v.holds(), "{name}: {} against {}", v.best, v.true_weights);
        assert_eq!(v.starts.len(), 24);
    }
}
