//! A search whose fitness is computed elsewhere (issue 14, the Python package's Dask
//! cluster): `Search::generation_with` gives the same result and the same journal as
//! the search that evaluates its own candidates, its journal resumes with the
//! command line's `Search::resume`, and a wrong evaluator is an error, not a result.

use std::path::PathBuf;
use tuner::search::{search, Error, Method, Quiet, Search, Settings};
mod support;

fn dir(name: &str) -> PathBuf {
    support::dir("evaluator", name)
}

fn settings(method: Method, budget: usize) -> Settings {
    let mut s = Settings::paper("finite-horizon");
    s.method = method;
    s.budget = budget;
    s.inits = 2;
    s
}

/// Every generation through the evaluator hook, each candidate's fitness computed one
/// by one (not in one batch): the result is the in-memory search's, bit for bit, for
/// both methods and a budget that ends in a partial generation.
#[test]
fn an_outside_evaluator_gives_the_same_result() {
    for method in [Method::Cmaes, Method::Random] {
        let s = settings(method, 23);
        let expected = search(s.clone()).expect("search");
        let mut outside = Search::new(s).expect("search");
        let problem = outside.problem().clone();
        let mut generations = 0;
        while outside
            .generation_with(None, &mut |c: &[Vec<f64>]| {
                c.iter()
                    .map(|w| problem.fitness(std::slice::from_ref(w)).map(|f| f[0]))
                    .collect()
            })
            .expect("generation")
        {
            generations += 1;
        }
        assert!(generations >= 2, "{generations} generations");
        assert_eq!(outside.result(), &expected, "{method:?}");
    }
}

/// The journal the hook writes is the one `run_generations` writes, and a search
/// stopped after two generations resumes from it to the uninterrupted result.
#[test]
fn its_journal_is_the_command_lines_and_resumes() {
    let s = settings(Method::Cmaes, 23);
    let d = dir("resume");
    let (mine, theirs) = (d.join("a.json.checkpoint"), d.join("b.json.checkpoint"));
    let mut outside = Search::new(s.clone()).expect("search");
    let problem = outside.problem().clone();
    for _ in 0..2 {
        assert!(outside
            .generation_with(Some(&mine), &mut |c: &[Vec<f64>]| problem.fitness(c))
            .expect("generation"));
    }
    let mut inside = Search::new(s.clone()).expect("search");
    inside
        .run_generations(Some(&theirs), &mut Quiet, 2)
        .expect("run");
    let text = std::fs::read_to_string(&mine).expect("journal");
    assert_eq!(text, std::fs::read_to_string(&theirs).expect("journal"));
    assert_eq!(text.lines().count(), 3);
    let resumed = Search::resume(s.clone(), &mine)
        .expect("resume")
        .run(None, &mut Quiet)
        .expect("run");
    assert_eq!(resumed, search(s).expect("search"));
    let _ = std::fs::remove_dir_all(&d);
}

/// An evaluator that returns too few values, or a negative cost, is refused with a
/// message saying so, and nothing is recorded.
#[test]
fn a_wrong_evaluator_is_an_error() {
    let s = settings(Method::Cmaes, 12);
    let mut a = Search::new(s.clone()).expect("search");
    let e = a
        .generation_with(None, &mut |c: &[Vec<f64>]| Ok(vec![1.0; c.len() - 1]))
        .expect_err("short");
    assert!(e.to_string().contains("fitness values for"), "{e}");
    assert!(a.result().evaluations.is_empty());
    let mut b = Search::new(s).expect("search");
    let e = b
        .generation_with(None, &mut |c: &[Vec<f64>]| Ok(vec![-1.0; c.len()]))
        .expect_err("negative");
    assert!(e.to_string().contains("fitness 0: -1 is not a cost"), "{e}");
    let e = b
        .generation_with(None, &mut |_: &[Vec<f64>]| {
            Err(Error::Settings("the cluster is gone".into()))
        })
        .expect_err("failing");
    assert_eq!(e.to_string(), "the cluster is gone");
}
