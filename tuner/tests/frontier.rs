//! `tuner frontier` and `tuner search --max-instructions`: planner settings priced by
//! the cost model, searched with the weights, the frontier marked; a killed frontier
//! resumes to the same bytes; what cannot be priced or is over the budget is said.

mod support;

use support::{command, dir, output_text, s, text, tuner};

/// A small car grid: 2 iteration counts x 2 initialization counts at horizon 5, a few
/// evaluations each.
fn grid(out: &str) -> Vec<String> {
    [
        "frontier",
        "--scenario",
        "finite-horizon",
        "--iterations",
        "10,40",
        "--planner-inits",
        "1,3",
        "--budget",
        "6",
        "--validate",
        "3",
        "--quiet",
        "--out",
        out,
    ]
    .map(String::from)
    .to_vec()
}

fn args(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

#[test]
fn a_frontier_prices_searches_and_marks_its_points() {
    let d = dir("frontier", "grid");
    let out = d.join("f");
    let mut a = grid(s(&out));
    a.extend(["--max-instructions".into(), "100000".into()]);
    let o = tuner(&args(&a));
    assert!(o.status.success(), "{}", text(&o.stderr));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("frontier.json")).expect("json"))
            .expect("parses");
    let points = report["points"].as_array().expect("points");
    assert_eq!(points.len(), 4);
    let status: Vec<&str> = points
        .iter()
        .map(|p| p["outcome"]["status"].as_str().expect("status"))
        .collect();
    // 40 iterations x 3 initializations is 0.18 M by the cost model: over the budget.
    assert_eq!(status, ["searched", "searched", "searched", "over_budget"]);
    let names: Vec<&str> = points
        .iter()
        .map(|p| p["name"].as_str().expect("name"))
        .collect();
    assert_eq!(names[3], "finite-horizon-k5-i40-s3-lr0p1");
    assert!(!out.join("finite-horizon-k5-i40-s3-lr0p1.json").exists());
    for p in &points[..3] {
        let n = p["instructions"].as_u64().expect("priced");
        assert!(n > 0 && n <= 100_000, "{n}");
        // Each searched point is an ordinary result file of its own scenario file.
        let name = p["name"].as_str().expect("name");
        let r: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out.join(format!("{name}.json"))).expect("result"),
        )
        .expect("parses");
        assert_eq!(r["scenario"].as_str(), Some(name));
        assert_eq!(r["validation"]["starts"].as_array().map(Vec::len), Some(3));
        assert_eq!(
            p["outcome"]["held_out"].as_f64(),
            r["validation"]["best"].as_f64()
        );
    }
    // The cheapest searched point is always on the frontier.
    assert_eq!(points[0]["outcome"]["on_frontier"].as_bool(), Some(true));
    let md = std::fs::read_to_string(out.join("frontier.md")).expect("md");
    assert!(
        md.contains("| finite-horizon-k5-i40-s3-lr0p1 | 5 | 40 | 3 |"),
        "{md}"
    );
    assert!(md.contains("over budget"), "{md}");
    let svg = std::fs::read_to_string(out.join("frontier.svg")).expect("svg");
    assert!(
        svg.contains("<svg") && svg.contains("held-out true cost"),
        "{svg}"
    );

    // Run again over the same folder: every finished point is read back, and the report
    // is the same bytes.
    let before = std::fs::read(out.join("frontier.json")).expect("json");
    let o = tuner(&args(&a));
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(
        std::fs::read(out.join("frontier.json")).expect("json"),
        before
    );

    // A point bakes like any result.
    let rust = d.join("w.rs");
    let header = d.join("w.h");
    let point = out.join("finite-horizon-k5-i10-s1-lr0p1.json");
    let o = tuner(&[
        "bake",
        s(&point),
        "--rust",
        s(&rust),
        "--header",
        s(&header),
        "--allow-worse",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let baked = std::fs::read_to_string(&rust).expect("rust");
    assert!(baked.contains("FINITE_HORIZON_K5_I10_S1_LR0P1"), "{baked}");
}

#[test]
fn a_killed_frontier_resumes_to_the_same_report() {
    let d = dir("frontier", "kill");
    let whole = d.join("whole");
    let o = tuner(&args(&grid(s(&whole))));
    assert!(o.status.success(), "{}", text(&o.stderr));
    let killed = d.join("killed");
    // Kill points are counted across the points' searches: a kill at 12 lands inside
    // the second point's search (each generation and journal write has its own).
    let o = command(&args(&grid(s(&killed))))
        .env(tuner::search::KILL_AT_VAR, "12")
        .output()
        .expect("runs");
    assert!(!o.status.success(), "the kill point was not reached");
    assert!(!killed.join("frontier.json").exists());
    let o = tuner(&args(&grid(s(&killed))));
    assert!(o.status.success(), "{}", text(&o.stderr));
    let read = |p: &std::path::Path| {
        std::fs::read_to_string(p.join("frontier.json"))
            .expect("json")
            // The result files' paths differ between the two folders.
            .replace(s(p), "<out>")
    };
    assert_eq!(read(&killed), read(&whole));
    for f in std::fs::read_dir(&killed).expect("dir") {
        let name = f.expect("entry").file_name();
        let name = name.to_string_lossy();
        assert!(
            !name.ends_with(".checkpoint") && !name.ends_with(".lock"),
            "{name} left"
        );
    }
}

#[test]
fn what_cannot_be_priced_or_searched_is_said() {
    let d = dir("frontier", "refused");
    let out = d.join("f");
    // A horizon the car's build lacks, and a method the car's scenario files do not
    // take: listed as refused, with the reason, and not searched.
    let mut a = grid(s(&out));
    a.extend([
        "--horizons".into(),
        "7".into(),
        "--planner-methods".into(),
        "armijo".into(),
    ]);
    let o = tuner(&args(&a));
    assert!(o.status.success(), "{}", text(&o.stderr));
    let md = std::fs::read_to_string(out.join("frontier.md")).expect("md");
    assert_eq!(md.matches("refused:").count(), 4, "{md}");

    // Maths the cost model does not price, and bad lists, are usage errors before any
    // work.
    for (extra, said) in [
        (vec!["--math", "libm"], "mixed math only"),
        (
            vec!["--planner-methods", "newton"],
            "expected gradient, projected or armijo",
        ),
        (vec!["--learning-rates", "0"], "above 0"),
        (vec!["--validate", "0"], "held-out"),
        (vec!["--planner-inits", "4"], "the scenario has 3"),
    ] {
        let out = d.join(format!("bad-{}", extra[0].trim_start_matches('-')));
        let mut a = grid(s(&out));
        if extra[0] == "--validate" {
            let k = a
                .iter()
                .position(|x| x == "--validate")
                .expect("in the grid");
            a.drain(k..k + 2);
        }
        a.extend(extra.iter().map(|x| x.to_string()));
        let (status, _, err) = output_text(&mut command(&args(&a)));
        if said == "the scenario has 3" {
            // Every point refused: the report says so, the command succeeds.
            assert!(status.success(), "{err}");
            let md = std::fs::read_to_string(out.join("frontier.md")).expect("md");
            assert!(md.contains(said), "{md}");
        } else {
            assert_eq!(status.code(), Some(2), "{extra:?}: {err}");
            assert!(err.contains(said), "{extra:?}: {err}");
        }
    }
}

#[test]
fn search_refuses_a_planner_over_its_budget() {
    let d = dir("frontier", "search");
    let out = d.join("r.json");
    let base = [
        "search",
        "--scenario",
        "finite-horizon",
        "--budget",
        "6",
        "--validate",
        "0",
        "--quiet",
        "--out",
        s(&out),
    ];
    let mut a = base.to_vec();
    a.extend(["--math", "mixed", "--max-instructions", "300000"]);
    let (status, _, err) = output_text(&mut command(&a));
    assert_eq!(status.code(), Some(2), "{err}");
    assert!(
        err.contains("costs") && err.contains("car-l3-n1-k5") && err.contains("300000"),
        "{err}"
    );
    assert!(!out.exists());
    let mut a = base.to_vec();
    a.extend(["--math", "mixed", "--max-instructions", "500000"]);
    let (status, _, err) = output_text(&mut command(&a));
    assert!(status.success(), "{err}");
    let mut a = base.to_vec();
    a.extend(["--math", "libm", "--max-instructions", "500000", "--force"]);
    let (status, _, err) = output_text(&mut command(&a));
    assert_eq!(status.code(), Some(2), "{err}");
    assert!(err.contains("mixed math only"), "{err}");
}
