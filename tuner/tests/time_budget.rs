//! Issue 12, items 3 and 4: the time-budget portfolio starts with exactly the paper's
//! search, a search stopped by the clock is repeated bit for bit by its evaluation
//! count (also after a kill and `--resume`), and `--plot` writes the convergence plot
//! from the trajectory the result records.

use std::path::{Path, PathBuf};
use std::process::Output;
use tuner::portfolio::{PhaseKind, Strategy, PAPER_EVALUATIONS, TIME_STARTS};
use tuner::result::SearchResult;
use tuner::search::{search, Method, Settings, KILL_AT_VAR};
mod support;
use support::s;

fn dir(name: &str) -> PathBuf {
    support::dir("time", name)
}

fn tuner(args: &[&str], kill_at: Option<usize>) -> Output {
    let mut cmd = support::command(args);
    if let Some(n) = kill_at {
        cmd.env(KILL_AT_VAR, n.to_string());
    }
    cmd.output().expect("tuner runs")
}

fn ok(o: &Output) {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn settings(scenario: &str, seed: u64, strategy: Strategy, budget: usize) -> Settings {
    let mut st = Settings::paper(scenario);
    st.seed = seed;
    st.strategy = strategy;
    st.budget = budget;
    st
}

#[test]
fn each_portfolio_starts_with_the_papers_search_bit_for_bit_so_is_never_worse_in_training() {
    for scenario in ["finite-horizon", "local-opt", "replanning"] {
        for seed in [1, 2, 3] {
            let paper = search(settings(scenario, seed, Strategy::Single, 85)).expect("paper");
            for strategy in [Strategy::Bipop, Strategy::Explore] {
                let r = search(settings(scenario, seed, strategy, 200)).expect("portfolio");
                assert_eq!(r.evaluations.len(), 200);
                assert_eq!(
                    r.evaluations[..PAPER_EVALUATIONS],
                    paper.evaluations[..],
                    "{scenario} seed {seed} {strategy:?}"
                );
                let (b, p) = (r.best.expect("best"), paper.best.clone().expect("best"));
                assert!(
                    b.fitness <= p.fitness,
                    "{scenario} seed {seed} {strategy:?}"
                );
                let run = r.run.expect("a portfolio records its run");
                assert_eq!(run.strategy, strategy);
                assert_eq!(run.stopped_by, "budget");
                assert_eq!(run.phases[0].kind, PhaseKind::Paper);
                assert_eq!(run.phases[0].evaluations, PAPER_EVALUATIONS);
                let after = run.phases[1].kind;
                match strategy {
                    Strategy::Bipop => assert_eq!(after, PhaseKind::Large),
                    _ => assert_eq!(after, PhaseKind::Explore),
                }
                let total: usize = run.phases.iter().map(|p| p.evaluations).sum();
                assert_eq!(total, 200);
                // No wall time without --time or --plot: the file is deterministic.
                assert!(r.trajectory.is_empty());
            }
        }
    }
}

#[test]
fn a_portfolio_needs_cmaes_and_says_so() {
    let mut st = settings("local-opt", 1, Strategy::Bipop, 100);
    st.method = Method::Random;
    let e = search(st).expect_err("refused").to_string();
    assert!(
        e.contains("--strategy bipop") && e.contains("--method cmaes"),
        "{e}"
    );
}

/// The fields that the evaluation count determines: everything but the settings'
/// budget and the clock's (`run.time_limit_seconds`, `run.stopped_by`, `trajectory`).
fn same_search(a: &SearchResult, b: &SearchResult) {
    assert_eq!(a.evaluations.len(), b.evaluations.len());
    for (x, y) in a.evaluations.iter().zip(&b.evaluations) {
        assert_eq!(x.fitness.to_bits(), y.fitness.to_bits());
        assert!(x
            .weights
            .iter()
            .zip(&y.weights)
            .all(|(p, q)| p.to_bits() == q.to_bits()));
    }
    assert_eq!(a.best, b.best);
    assert_eq!(a.validation, b.validation);
    let (ra, rb) = (a.run.as_ref().expect("run"), b.run.as_ref().expect("run"));
    assert_eq!(ra.phases, rb.phases);
    assert_eq!(ra.evaluations, rb.evaluations);
}

/// Runs `args` again with `--budget` the evaluation count `timed` reached (and its
/// `bipop` strategy) into `dir`/again.json, checks it is `timed`'s search bit for bit,
/// and returns it.
fn repeat_by_count(args: &[&str], timed: &SearchResult, dir: &Path) -> SearchResult {
    let count = timed.run.as_ref().expect("run").evaluations.to_string();
    let again = dir.join("again.json");
    let budget = [
        "--budget",
        &count,
        "--strategy",
        "bipop",
        "--out",
        s(&again),
    ];
    ok(&tuner(&[args, &budget[..]].concat(), None));
    let a = SearchResult::read(&again).expect("result");
    same_search(timed, &a);
    a
}

#[test]
fn a_search_stopped_by_the_clock_is_repeated_bit_for_bit_by_its_evaluation_count() {
    let d = dir("repeat");
    let timed = d.join("timed.json");
    let args = [
        "search",
        "--quiet",
        "--scenario",
        "local-opt",
        "--seed",
        "2",
        "--validate",
        "3",
        // One start (not --time's 8, tested below), so that 1.5 s buys well over 120
        // evaluations on a loaded machine in a debug build.
        "--inits",
        "1",
    ];
    ok(&tuner(
        &[&args[..], &["--time", "1.5", "--out", s(&timed)]].concat(),
        None,
    ));
    let t = SearchResult::read(&timed).expect("result");
    let run = t.run.clone().expect("run");
    assert_eq!(run.strategy, Strategy::Bipop, "the default with --time");
    assert_eq!(run.stopped_by, "time");
    assert_eq!(run.time_limit_seconds, Some(1.5));
    assert!(run.evaluations > PAPER_EVALUATIONS, "{}", run.evaluations);
    assert_eq!(t.settings.budget, 1_000_000);
    // The trajectory: one point per generation, the best never rising.
    assert_eq!(
        t.trajectory.last().map(|p| p.evaluations),
        Some(run.evaluations)
    );
    assert!(t.trajectory.windows(2).all(|w| w[1].best <= w[0].best
        && w[1].seconds >= w[0].seconds
        && w[1].evaluations > w[0].evaluations));
    let a = repeat_by_count(&args, &t, &d);
    assert_eq!(a.run.as_ref().expect("run").stopped_by, "budget");
    assert!(a.trajectory.is_empty(), "no clock, no wall times");
    // --time with --budget: the budget comes first here.
    let both = d.join("both.json");
    let small = ["--time", "60", "--budget", "120", "--out", s(&both)];
    ok(&tuner(&[&args[..], &small[..]].concat(), None));
    let b = SearchResult::read(&both).expect("result");
    assert_eq!(b.evaluations.len(), 120);
    assert_eq!(b.run.as_ref().expect("run").stopped_by, "budget");
    assert_eq!(b.evaluations[..], t.evaluations[..120]);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_timed_search_killed_and_resumed_is_its_evaluation_counts_search() {
    let d = dir("resume");
    let out = d.join("r.json");
    let checkpoint = d.join("r.json.checkpoint");
    let args = [
        "search",
        "--quiet",
        "--scenario",
        "finite-horizon",
        "--validate",
        "0",
        // One start (not --time's 8), so the kill comes well inside the 3 s.
        "--inits",
        "1",
    ];
    let timed = [
        &args[..],
        &["--time", "3", "--strategy", "bipop", "--out", s(&out)],
    ]
    .concat();
    // Killed before its 40th kill point (about 20 generations in: past the paper phase).
    let o = tuner(&timed, Some(40));
    assert!(!o.status.success());
    assert!(
        checkpoint.exists(),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let o = tuner(&[&timed[..], &["--resume"]].concat(), None);
    ok(&o);
    assert!(String::from_utf8_lossy(&o.stderr).contains("resuming"));
    assert!(!checkpoint.exists());
    let r = SearchResult::read(&out).expect("result");
    let run = r.run.clone().expect("run");
    assert_eq!(run.stopped_by, "time");
    // The trajectory spans both invocations: the first one's generations from the journal.
    assert!(r.trajectory.len() > 20, "{}", r.trajectory.len());
    repeat_by_count(&args, &r, &d);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn plot_writes_the_convergence_plot_and_refuses_an_unknown_format_before_searching() {
    let d = dir("plot");
    let out = d.join("r.json");
    let args = [
        "search",
        "--quiet",
        "--scenario",
        "finite-horizon",
        "--budget",
        "40",
    ];
    for ext in ["svg", "png"] {
        let plot = d.join(format!("conv.{ext}"));
        let o = tuner(
            &[
                &args[..],
                &["--out", s(&out), "--plot", s(&plot), "--force"],
            ]
            .concat(),
            None,
        );
        ok(&o);
        let bytes = std::fs::read(&plot).expect("plot written");
        assert!(bytes.len() > 1000, "{ext}");
        let r = SearchResult::read(&out).expect("result");
        assert_eq!(
            r.trajectory.len(),
            5,
            "one point per generation of 9 (the last of 4)"
        );
        assert!(r.run.is_none(), "a plain search has no run record");
        assert_eq!(r.settings.strategy, Strategy::Single);
        tuner::convergence_plot::search_plot(&r, &d.join("redrawn.svg")).expect("redrawn");
    }
    let bad = d.join("conv.pdf");
    let o = tuner(
        &[
            &args[..],
            &["--out", s(&d.join("x.json")), "--plot", s(&bad)],
        ]
        .concat(),
        None,
    );
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--plot") && err.contains("\"pdf\""), "{err}");
    assert!(!d.join("x.json").exists() && !d.join("x.json.checkpoint").exists());
    let o = tuner(
        &[&args[..], &["--out", s(&d.join("y.json")), "--time=0"]].concat(),
        None,
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--time"));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn results_written_before_strategies_load_and_rewrite_unchanged() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../results");
    for name in ["finite-horizon", "local-opt", "replanning"] {
        let path = Path::new(root).join(format!("{name}.json"));
        let text = std::fs::read_to_string(&path).expect("result");
        let r = SearchResult::parse(&text).expect("loads");
        assert_eq!(r.settings.strategy, Strategy::Single);
        assert!(r.run.is_none() && r.trajectory.is_empty());
        assert_eq!(r.to_json(), text, "{name}: no new keys for a plain search");
    }
}

/// `--time` trains on [`TIME_STARTS`] starts unless told otherwise: `--inits` and
/// `--nominal-start` (one start) win, and the first start is always the paper's.
#[test]
fn a_timed_search_trains_on_eight_starts_unless_told_otherwise() {
    let d = dir("starts");
    let out = d.join("r.json");
    let base = [
        "search",
        "--quiet",
        "--scenario",
        "finite-horizon",
        "--validate",
        "0",
        "--time",
        "0.01",
        "--force",
        "--out",
        s(&out),
    ];
    let paper = search(settings("finite-horizon", 1, Strategy::Single, 85)).expect("paper");
    for (extra, inits, nominal) in [
        (&[][..], TIME_STARTS, false),
        (&["--inits", "3"][..], 3, false),
        (&["--nominal-start"][..], 1, true),
    ] {
        ok(&tuner(&[&base[..], extra].concat(), None));
        let r = SearchResult::read(&out).expect("result");
        assert_eq!(r.settings.inits, inits, "{extra:?}");
        assert_eq!(r.settings.nominal_start, nominal, "{extra:?}");
        assert_eq!(r.starts.len(), inits, "{extra:?}");
        if !nominal {
            assert_eq!(
                r.starts[0], paper.starts[0],
                "{extra:?}: the paper's start first"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&d);
}
