//! The design study (`tuner study`) and the pictures of the cart-pole, through the
//! public path: the goal counted from recorded rollouts, numbers equal to the searches'
//! own, files that are the same bits on every run, and the strip of poses.
#![cfg(feature = "host")]

use cartpole::{describe, ends_upright, registry};
use host_sim::task::TaskRun;
use tuner::result::SearchResult;
use tuner::search::Method;
use tuner::study::{self, StudyPlan};

fn tiny() -> StudyPlan {
    StudyPlan {
        trials: 2,
        budget: 4,
        test_starts: 3,
        ..StudyPlan::quick()
    }
}

#[test]
fn a_study_counts_the_goal_and_reports_the_searches_own_numbers() {
    let reg = registry();
    let st = study::run(
        &reg,
        "cartpole-swingup",
        &tiny(),
        &[Method::Cmaes, Method::Random],
    )
    .unwrap();
    assert_eq!(st.goal.as_deref(), Some("upright"));
    assert_eq!(st.trials.len(), 2);
    let task = reg.load("cartpole-swingup").unwrap();
    for t in &st.trials {
        // Three training starts (the scenario's [search] inits), each method's C′ the
        // search's best as found, with the search's fitness.
        assert_eq!(t.starts.len(), 3);
        assert_eq!(t.baseline.costs.len(), 3);
        for m in &t.methods {
            let best = m.result.best.as_ref().unwrap();
            assert_eq!(m.weights, best.weights);
            assert_eq!(m.fitness.to_bits(), best.fitness.to_bits());
            assert_eq!(m.test.costs.len(), 3);
            // The goal of each held-out rollout is the one `describe` puts in words.
            for (start, reached) in st.test_starts.iter().zip(m.test.reached.as_ref().unwrap()) {
                let mut run = TaskRun::new(&m.weights, start);
                run.record = true;
                let r = task.rollout(&run).unwrap();
                let theta: Vec<(usize, f32)> = r.outcomes[0]
                    .steps
                    .iter()
                    .map(|s| (s.t, s.state[2]))
                    .collect();
                assert_eq!(ends_upright(&theta), *reached);
                assert_eq!(describe(&theta).contains("balances"), *reached);
            }
        }
    }
    // The training baseline is the searches' baseline.
    let t1 = &st.trials[0];
    assert_eq!(
        t1.baseline.mean.to_bits(),
        t1.methods[0].result.baseline.fitness.to_bits()
    );
    let md = study::markdown(&st);
    assert!(
        md.contains("| trial | C | CMA-ES C′ | CMA-ES reduction | random C′ |"),
        "{md}"
    );
    assert!(md.contains("upright CMA-ES C′"), "{md}");
}

#[test]
fn a_study_writes_the_same_files_on_every_run_and_its_results_load() {
    let reg = registry();
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("ocd-study-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let plan = StudyPlan {
        trials: 1,
        ..tiny()
    };
    let read = |name: &str| std::fs::read(dir.join(name)).unwrap();
    let a = study::run(&reg, "cartpole-swingup", &plan, &[Method::Cmaes]).unwrap();
    study::write(&a, &dir).unwrap();
    let first = (
        read("study.json"),
        read("study.md"),
        read("trial-1-cmaes.json"),
    );
    let b = study::run(&reg, "cartpole-swingup", &plan, &[Method::Cmaes]).unwrap();
    study::write(&b, &dir).unwrap();
    assert_eq!(
        first,
        (
            read("study.json"),
            read("study.md"),
            read("trial-1-cmaes.json")
        )
    );
    let r = SearchResult::read(&dir.join("trial-1-cmaes.json")).unwrap();
    assert_eq!(r.plant, "cartpole");
    assert_eq!(r.evaluations.len(), 4);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_study_command_refuses_an_empty_plan_and_an_unknown_scenario() {
    let reg = registry();
    let zero = StudyPlan {
        trials: 0,
        ..tiny()
    };
    assert!(study::run(&reg, "cartpole-swingup", &zero, &[Method::Cmaes]).is_err());
    let e = study::run(&reg, "no-such-scenario", &tiny(), &[Method::Cmaes]).unwrap_err();
    assert!(e.contains("no-such-scenario"), "{e}");
}

#[test]
fn the_pictures_draw_the_cart_and_the_pole() {
    let reg = registry();
    let task = reg.load("cartpole-swingup").unwrap();
    // Upright at x = 0.5: the pole's tip is 2 half-lengths above the hinge.
    let s = task.sketch(&[0.5, 0.0, 0.0, 0.0]).unwrap();
    assert_eq!(s.dots[0], (0.5, 0.0));
    assert_eq!(s.dots[1], (0.5, 1.0));
    // Hanging down: below.
    let s = task.sketch(&[0.0, 0.0, std::f32::consts::PI, 0.0]).unwrap();
    assert!((s.dots[1].1 + 1.0).abs() < 1e-6 && s.dots[1].0.abs() < 1e-6);
    let w = task.true_weights();
    let start = task.nominal_start();
    let mut run = TaskRun::new(&w, &start);
    run.record = true;
    let r = task.rollout(&run).unwrap();
    let frames = host_sim::series::strip(&r, &|x| task.sketch(x));
    assert_eq!(frames.len(), host_sim::series::FRAMES);
    assert_eq!(frames[0].0, 0);
    assert_eq!(frames.last().unwrap().0, r.outcomes[0].steps.len() - 1);
    let path = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("ocd-strip-{}.svg", std::process::id()));
    host_sim::series::draw_task(task.as_ref(), &[("C", &r)], &path).unwrap();
    let svg = std::fs::read_to_string(&path).unwrap();
    assert!(
        svg.contains("C: poses") && svg.contains("t = 159"),
        "no strip in the SVG"
    );
    // Without a sketch, no strip.
    host_sim::series::draw(&[("C", &r)], &path).unwrap();
    assert!(!std::fs::read_to_string(&path).unwrap().contains("poses"));
    let _ = std::fs::remove_file(&path);
}
