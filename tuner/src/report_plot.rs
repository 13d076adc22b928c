//! The files of `tuner reproduce`: its report in Markdown ([`write()`]) and SVG plots.
//!
//! Each has its legend in a row above the charts (never over a bar or a point), whole
//! numbers on counting axes (`n_init` is `1, 2, 5`, not `1.0, 2.0`), and text at even
//! sizes of at least [`host_sim::chart::MIN_TEXT_PX`] (see [`host_sim::chart`]).

use crate::reproduce::Report;
use crate::stats::{bootstrap_ci, mean_se};
use host_sim::chart::{self, Swatch};
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// Writes the report (Markdown and SVG plots) into `dir`; returns the files written.
pub fn write(r: &Report, dir: &Path) -> Result<Vec<PathBuf>, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let md = dir.join("README.md");
    std::fs::write(&md, crate::reproduce::markdown(r))
        .map_err(|e| format!("{}: {e}", md.display()))?;
    let gen = dir.join("generalization.svg");
    generalization(r, &gen)?;
    let red = dir.join("reductions.svg");
    reductions(r, &red)?;
    let mut files = vec![md, gen, red];
    files.extend(crate::time_study::write_plots(&r.time_budget, dir)?);
    Ok(files)
}

/// The height of the title and legend row above the charts, pixels.
const HEADER: u32 = 76;

fn err<E: std::fmt::Display>(e: E) -> String {
    format!("plot: {e}")
}

const CMAES: RGBColor = RGBColor(230, 120, 20);
const RANDOM: RGBColor = RGBColor(70, 110, 200);
const TRUE: RGBColor = RGBColor(60, 60, 60);

/// The generalization figure: per scenario the test cost of C' against the number of
/// training starts, with the bootstrapped 95 % interval, and MPC on C as a line.
pub fn generalization(r: &Report, path: &Path) -> Result<(), String> {
    host_sim::plot::ensure_font().map_err(err)?;
    let root = SVGBackend::new(path, (1500, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (top, body) = root.split_vertically(HEADER);
    top.draw_text(
        "Generalization: the true cost on held-out starts against the training starts",
        &chart::font(22.0).into_font().color(&BLACK),
        (16, 10),
    )
    .map_err(err)?;
    let legend = [
        (Swatch::Line(CMAES, 2), "MPC on C' (mean)".to_owned()),
        (
            Swatch::Band(CMAES, 0.25),
            "its 95 % bootstrap interval".to_owned(),
        ),
        (Swatch::Line(TRUE, 2), "MPC on C".to_owned()),
    ];
    chart::legend_row(&top, &legend, (16, 54), 18.0).map_err(err)?;
    let panels = body.split_evenly((1, r.generalization.len().max(1)));
    for (g, area) in r.generalization.iter().zip(panels.iter()) {
        let mut points = Vec::new();
        for (n, costs) in &g.test_costs {
            let (lo, hi) = bootstrap_ci(costs, r.plan.bootstrap, *n as u64);
            points.push((*n as f64, mean_se(costs).mean, lo, hi));
        }
        let ymax = points.iter().map(|p| p.3).fold(g.true_cost, f64::max) * 1.15;
        let xmax = points.iter().map(|p| p.0).fold(1.0, f64::max) + 0.5;
        let mut chart = ChartBuilder::on(area)
            .caption(
                format!("{} (test on {} starts)", g.scenario, r.plan.test_starts),
                chart::font(20.0),
            )
            .margin(14)
            .x_label_area_size(50)
            .y_label_area_size(76)
            .build_cartesian_2d(0.5..xmax, 0.0..ymax)
            .map_err(err)?;
        let whole = (xmax - 0.5).floor().max(1.0) as usize;
        chart
            .configure_mesh()
            .x_labels(whole.min(10))
            .x_label_formatter(&|x| chart::integer_label(*x))
            .y_label_formatter(&|y| chart::tick_label(*y))
            .label_style(chart::font(16.0))
            .axis_desc_style(chart::font(16.0))
            .x_desc("training starts n_init")
            .y_desc("true cost on test starts")
            .draw()
            .map_err(err)?;
        let band: Vec<(f64, f64)> = points
            .iter()
            .map(|p| (p.0, p.3))
            .chain(points.iter().rev().map(|p| (p.0, p.2)))
            .collect();
        chart
            .draw_series(std::iter::once(Polygon::new(band, CMAES.mix(0.25))))
            .map_err(err)?;
        chart
            .draw_series(LineSeries::new(
                points.iter().map(|p| (p.0, p.1)),
                CMAES.stroke_width(2),
            ))
            .map_err(err)?;
        chart
            .draw_series(
                points
                    .iter()
                    .map(|p| Circle::new((p.0, p.1), 4, CMAES.filled())),
            )
            .map_err(err)?;
        chart
            .draw_series(LineSeries::new(
                vec![(0.5, g.true_cost), (xmax, g.true_cost)],
                TRUE.stroke_width(2),
            ))
            .map_err(err)?;
    }
    root.present().map_err(err)
}

/// The reductions figure: per scenario (and with wind) the mean true cost of MPC on C,
/// on CMA-ES's C' and on random search's C', with standard-error whiskers.
pub fn reductions(r: &Report, path: &Path) -> Result<(), String> {
    host_sim::plot::ensure_font().map_err(err)?;
    let root = SVGBackend::new(path, (1400, 540)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (top, body) = root.split_vertically(HEADER);
    top.draw_text(
        "The true cost of MPC on C and on the surrogates C', per scenario",
        &chart::font(22.0).into_font().color(&BLACK),
        (16, 10),
    )
    .map_err(err)?;
    let legend = [
        (Swatch::Box(TRUE), "MPC on C".to_owned()),
        (Swatch::Box(CMAES), "CMA-ES C'".to_owned()),
        (Swatch::Box(RANDOM), "random C'".to_owned()),
        (
            Swatch::Line(BLACK, 1),
            "whiskers: \u{b1} one standard error".to_owned(),
        ),
    ];
    chart::legend_row(&top, &legend, (16, 54), 18.0).map_err(err)?;
    let halves = body.split_evenly((1, 2));
    for (rows, (area, title)) in [&r.reductions, &r.wind]
        .into_iter()
        .zip(halves.iter().zip(["no wind", "wind (scenario 4)"]))
    {
        let ymax = rows
            .iter()
            .flat_map(|x| [&x.true_cost, &x.cmaes, &x.random])
            .map(|v| {
                let m = mean_se(v);
                m.mean + m.se
            })
            .fold(0.0, f64::max)
            * 1.15;
        let n = rows.len() as f64;
        let mut chart = ChartBuilder::on(area)
            .caption(format!("True cost, {title}"), chart::font(20.0))
            .margin(14)
            .x_label_area_size(50)
            .y_label_area_size(76)
            .build_cartesian_2d(0.0..n, 0.0..ymax.max(1e-6))
            .map_err(err)?;
        let names: Vec<String> = rows.iter().map(|x| x.scenario.clone()).collect();
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(rows.len() * 2 + 1)
            .x_label_formatter(&|x| {
                let i = (*x - 0.5).round();
                if (x - 0.5 - i).abs() < 1e-6 && i >= 0.0 {
                    names.get(i as usize).cloned().unwrap_or_default()
                } else {
                    String::new()
                }
            })
            .y_label_formatter(&|y| chart::tick_label(*y))
            .label_style(chart::font(16.0))
            .axis_desc_style(chart::font(16.0))
            .y_desc("mean true cost (± s.e.)")
            .draw()
            .map_err(err)?;
        for (k, color) in [TRUE, CMAES, RANDOM].into_iter().enumerate() {
            let bars: Vec<(f64, f64, f64)> = rows
                .iter()
                .enumerate()
                .map(|(i, x)| {
                    let v = [&x.true_cost, &x.cmaes, &x.random][k];
                    let m = mean_se(v);
                    (i as f64 + 0.15 + 0.25 * k as f64, m.mean, m.se)
                })
                .collect();
            chart
                .draw_series(
                    bars.iter().map(|(x, y, _)| {
                        Rectangle::new([(*x, 0.0), (*x + 0.2, *y)], color.filled())
                    }),
                )
                .map_err(err)?;
            chart
                .draw_series(bars.iter().map(|(x, y, se)| {
                    PathElement::new(
                        vec![(*x + 0.1, y - se), (*x + 0.1, y + se)],
                        BLACK.stroke_width(1),
                    )
                }))
                .map_err(err)?;
        }
    }
    root.present().map_err(err)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reproduce::{Generalization, Plan, Reduction, TerminalStudy};

    /// A made-up report: n_init 1, 3, 5, 7 with a spike at 5 (as the full run had).
    fn report() -> Report {
        let row = |name: &str, base: f64| Reduction {
            scenario: name.into(),
            true_cost: vec![base, base * 1.1],
            cmaes: vec![base * 0.5, base * 0.6],
            random: vec![base * 0.7, base * 0.8],
        };
        let gen = |name: &str| Generalization {
            scenario: name.into(),
            true_cost: 0.4,
            test_costs: vec![
                (1, vec![0.5, 0.6]),
                (3, vec![0.3, 0.35]),
                (5, vec![0.9, 1.4]),
                (7, vec![0.2, 0.25]),
            ],
            train_costs: Vec::new(),
        };
        Report {
            plan: Plan::full(),
            quick: false,
            reductions: vec![row("finite-horizon", 0.2), row("local-opt", 0.7)],
            wind: vec![row("finite-horizon", 0.5)],
            generalization: vec![gen("finite-horizon"), gen("local-opt")],
            terminal: TerminalStudy {
                plain: Vec::new(),
                with_terminal: Vec::new(),
                surrogate: Vec::new(),
                surrogate_with_terminal: Vec::new(),
                value_iteration_seconds: 0.0,
            },
            cross_math: Vec::new(),
            time_budget: Vec::new(),
            seconds: 0.0,
        }
    }

    /// Every `<text>` of an SVG as `(y, font-size, content)`.
    fn texts(svg: &str) -> Vec<(f64, f64, String)> {
        let texts = host_sim::chart::svg_texts(svg).into_iter();
        texts.map(|t| (t.y, t.size, t.text)).collect()
    }

    /// The `y` of every `<tag>` element that has one.
    fn drawn(svg: &str, tag: &str) -> Vec<f64> {
        svg.split(&format!("<{tag} "))
            .skip(1)
            .filter_map(|rest| {
                let y = rest.split(" y=\"").nth(1)?.split('"').next()?;
                y.parse().ok()
            })
            .collect()
    }

    fn draw(f: fn(&Report, &Path) -> Result<(), String>, name: &str) -> String {
        let path = std::env::temp_dir().join(format!("ocd-mpc-{name}-{}.svg", std::process::id()));
        f(&report(), &path).expect("draws");
        let svg = std::fs::read_to_string(&path).expect("written");
        let _ = std::fs::remove_file(&path);
        svg
    }

    #[test]
    fn generalization_has_whole_n_init_ticks_and_its_legend_above_the_charts() {
        let svg = draw(generalization, "gen");
        let texts = texts(&svg);
        for (_, size, body) in &texts {
            assert!(*size >= 12.0, "`{body}` at {size} px");
            assert!(!body.ends_with(".0"), "a label `{body}`");
        }
        // n_init ticks 1 .. 7 under each of the two charts (the y axes may add some),
        // and none between whole numbers.
        for n in 1..=7 {
            let n = n.to_string();
            assert!(texts.iter().filter(|t| t.2 == n).count() >= 2, "tick {n}");
        }
        for half in ["1.5", "2.5", "3.5", "4.5", "5.5", "6.5"] {
            assert!(!texts.iter().any(|t| t.2 == half), "tick {half}");
        }
        // The legend's entries sit in the header, above every chart caption.
        let y = |s: &str| texts.iter().find(|t| t.2 == s).map(|t| t.0).expect(s);
        // (Above the captions: a legend inside a chart sits below its caption.)
        let legend = y("MPC on C' (mean)").max(y("MPC on C"));
        let caption = y("finite-horizon (test on 24 starts)");
        assert!(legend < caption, "legend at {legend}, caption at {caption}");
        assert!(caption > f64::from(HEADER), "caption at {caption}");
    }

    #[test]
    fn reductions_keep_their_legend_off_the_bars() {
        let svg = draw(reductions, "red");
        let texts = texts(&svg);
        for (_, size, body) in &texts {
            assert!(*size >= 12.0, "`{body}` at {size} px");
        }
        let y = |s: &str| texts.iter().find(|t| t.2 == s).map(|t| t.0).expect(s);
        let caption = y("True cost, no wind");
        for label in ["MPC on C", "CMA-ES C'", "random C'"] {
            let at = y(label);
            assert!(at < caption, "{label} at {at}, the caption at {caption}");
        }
        // Every bar (and the chart frames) starts below the legend's row.
        let rects = drawn(&svg, "rect");
        let below = rects.iter().filter(|y| **y >= f64::from(HEADER)).count();
        let legend_boxes = 3;
        // The background, the legend's boxes, and the rest below the header.
        assert_eq!(rects.len() - below, 1 + legend_boxes, "{rects:?}");
        assert!(caption > f64::from(HEADER));
    }
}
