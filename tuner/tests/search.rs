//! Searches: the budget, determinism across thread counts, checkpoints and resume, and
//! result files.

use tuner::result::SearchResult;
use tuner::search::{search, Method, Quiet, Search, Settings};

fn quick(scenario: &str, method: Method, budget: usize) -> Settings {
    let mut s = Settings::paper(scenario);
    s.method = method;
    s.budget = budget;
    s
}

#[test]
fn cmaes_spends_exactly_the_budget_and_keeps_the_best() {
    let r = search(quick("finite-horizon", Method::Cmaes, 20)).expect("search");
    assert_eq!(
        r.evaluations.len(),
        20,
        "two full generations of 9 and a partial one of 2"
    );
    let best = r.best.clone().expect("a best candidate");
    let min = r
        .evaluations
        .iter()
        .map(|e| e.fitness)
        .fold(f64::INFINITY, f64::min);
    assert_eq!(best.fitness, min);
    for e in &r.evaluations {
        let n: f64 = e.weights.iter().map(|w| w * w).sum();
        assert!((n - 1.0).abs() < 1e-12, "candidates are normalized");
    }
    assert!(
        best.fitness < r.baseline.fitness,
        "CMA-ES improves on the true weights"
    );
}

#[test]
fn random_search_draws_unit_vectors() {
    let r = search(quick("local-opt", Method::Random, 12)).expect("search");
    assert_eq!(r.evaluations.len(), 12);
    let first = &r.evaluations[0].weights;
    assert!(r.evaluations.iter().skip(1).all(|e| &e.weights != first));
    for e in &r.evaluations {
        let n: f64 = e.weights.iter().map(|w| w * w).sum();
        assert!((n - 1.0).abs() < 1e-12);
    }
}

#[test]
fn the_result_is_the_same_bits_whatever_the_thread_count() {
    let settings = {
        let mut s = quick("replanning", Method::Cmaes, 12);
        s.inits = 3;
        s
    };
    let with = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        pool.install(|| search(settings.clone()).expect("search"))
    };
    let one = with(1);
    let two = with(2);
    let four = with(4);
    assert_eq!(one.to_json(), two.to_json());
    assert_eq!(one.to_json(), four.to_json());
}

/// A checkpoint after every generation — including the partial last one of a budget that
/// is not a multiple of the population (85 = 9 × 9 + 4), whose candidates CMA-ES holds as
/// asked but never told — resumes to exactly the uninterrupted result.
#[test]
fn a_checkpoint_after_any_generation_resumes_to_exactly_the_uninterrupted_result() {
    for method in [Method::Cmaes, Method::Random] {
        for budget in [85, 81] {
            let settings = quick("finite-horizon", method, budget);
            let full = search(settings.clone()).expect("search");
            let generations = budget.div_ceil(9);
            for stop_after in 0..=generations {
                let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!(
                    "tuner-resume-{}-{}-{budget}-{stop_after}",
                    std::process::id(),
                    method.name()
                ));
                std::fs::create_dir_all(&dir).expect("dir");
                let cp = dir.join("r.json.checkpoint");
                let mut s = Search::new(settings.clone()).expect("search");
                for _ in 0..stop_after {
                    s.generation().expect("generation");
                }
                assert_eq!(s.done(), stop_after == generations);
                std::fs::write(&cp, s.journal_text().expect("journal")).expect("write");
                drop(s);
                let resumed = Search::resume(settings.clone(), &cp)
                    .unwrap_or_else(|e| {
                        panic!("{method:?}, budget {budget}, after {stop_after}: {e}")
                    })
                    .run(None, &mut Quiet)
                    .expect("run");
                assert_eq!(
                    resumed.to_json(),
                    full.to_json(),
                    "{method:?}, budget {budget}, after {stop_after}"
                );
                let _ = std::fs::remove_dir_all(&dir);
            }
        }
    }
}

#[test]
fn a_checkpoint_of_other_settings_or_damaged_is_refused() {
    let settings = quick("finite-horizon", Method::Cmaes, 30);
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("tuner-refuse-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let cp = dir.join("r.json.checkpoint");
    let mut s = Search::new(settings.clone()).expect("search");
    s.generation().expect("generation");
    s.generation().expect("generation");
    let text = s.journal_text().expect("journal");
    std::fs::write(&cp, &text).expect("write");

    let mut other = settings.clone();
    other.seed = 2;
    let e = Search::resume(other, &cp).expect_err("other seed");
    assert!(e.to_string().contains("other settings"), "{e}");

    // Cut inside the header: refused as damaged.
    let header_end = text.find('\n').expect("a header line");
    std::fs::write(&cp, &text[..header_end / 2]).expect("write");
    let e = Search::resume(settings.clone(), &cp).expect_err("truncated");
    assert!(e.to_string().contains("damaged"), "{e}");

    // A record edited without its checksum, followed by another: refused, naming it.
    let tampered = text.replacen(
        "\"evaluations\":[",
        "\"evaluations\":[{\"weights\":[1.0],\"fitness\":0.1},",
        1,
    );
    std::fs::write(&cp, tampered).expect("write");
    let e = Search::resume(settings, &cp).expect_err("tampered");
    assert!(
        e.to_string().contains("line 2 (record 1) is damaged"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn result_files_round_trip_and_bad_ones_name_the_field() {
    let r = search(quick("local-opt", Method::Cmaes, 9)).expect("search");
    let text = r.to_json();
    assert_eq!(SearchResult::parse(&text), Ok(r.clone()));
    let v: serde_json::Value = serde_json::from_str(&text).expect("json");
    for key in [
        "scenario",
        "method",
        "settings",
        "starts",
        "baseline",
        "best",
        "evaluations",
        "provenance",
    ] {
        assert!(v.get(key).is_some(), "key {key}");
    }
    assert!(v["provenance"]["crate_version"].is_string());
    assert_eq!(v["provenance"]["seed"], 1);

    let foreign = text.replacen("ocd-mpc tuner result v1", "something else", 1);
    assert_eq!(
        SearchResult::parse(&foreign).map_err(|e| e.0),
        Err("format".into())
    );
    let short = text.replacen(&format!("{}", r.baseline.weights[6]), "", 1);
    assert!(SearchResult::parse(&short).is_err());
}

/// The final checkpoint of a search with a partial last generation is accepted only if
/// its last evaluations are the optimizer's pending candidates and fill the budget.
#[test]
fn a_partial_last_generation_must_be_the_pending_candidates() {
    let settings = quick("finite-horizon", Method::Cmaes, 85);
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("tuner-partial-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let cp = dir.join("r.json.checkpoint");
    let mut s = Search::new(settings.clone()).expect("search");
    while !s.done() {
        s.generation().expect("generation");
    }
    let text = s.journal_text().expect("journal");
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    assert_eq!(lines.len(), 11, "a header and 10 generations");
    let last: serde_json::Value =
        serde_json::from_str(lines[10].split_once(' ').expect("checksum").1).expect("json");
    let write = |lines: &[String], v: &serde_json::Value| {
        let json = serde_json::to_string(v).expect("json");
        let sum = tuner::search::fnv1a64(json.as_bytes());
        let mut all = lines[..10].join("\n");
        all += &format!("\nfnv1a64={sum:016x} {json}\n");
        std::fs::write(&cp, all).expect("write");
    };
    write(&lines, &last);
    Search::resume(settings.clone(), &cp).expect("the untouched checkpoint resumes");

    let mut moved = last.clone();
    let w = &mut moved["evaluations"][3]["weights"][0];
    *w = serde_json::json!(w.as_f64().expect("weight") + 1e-9);
    write(&lines, &moved);
    let e = Search::resume(settings.clone(), &cp).expect_err("a foreign last candidate");
    assert!(
        e.to_string().contains("record 10") && e.to_string().contains("evaluations[3].weights"),
        "{e}"
    );

    let mut short = last.clone();
    short["evaluations"]
        .as_array_mut()
        .expect("evaluations")
        .pop();
    write(&lines, &short);
    let e = Search::resume(settings, &cp).expect_err("a partial generation short of the budget");
    assert!(
        e.to_string()
            .contains("3 evaluations, but generation 10 has 4"),
        "{e}"
    );
    lines.clear();
    let _ = std::fs::remove_dir_all(&dir);
}
