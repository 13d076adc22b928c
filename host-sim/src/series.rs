//! Pictures of any plant's rollout: every state entry, every control entry and the true
//! stage cost over time, one chart each, with one line per rollout (for example MPC on
//! the true cost against a surrogate).
//!
//! SVG (`.svg`) or PNG (`.png`); both need a TrueType font for their labels (see
//! [`crate::plot::ensure_font`]). The same input gives the same bytes.

use crate::plot::{ensure_font, PlotError};
use crate::task::TaskRollout;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// The colours of the rollouts' lines, in order.
const COLOURS: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];

/// Draws `rollouts` (`(title, rollout)`, their first outcome) to `path`.
pub fn draw(rollouts: &[(&str, &TaskRollout)], path: &Path) -> Result<(), PlotError> {
    let Some((_, first)) = rollouts.first() else {
        return Err(PlotError::NoPanels);
    };
    let n_state = first.state_names.len();
    let n_control = first.control_names.len();
    for (title, r) in rollouts {
        if r.state_names.len() != n_state || r.control_names.len() != n_control {
            return Err(PlotError::BadPanel {
                title: (*title).to_owned(),
                problem: "not the same plant as the first rollout".into(),
            });
        }
        if r.outcomes.first().is_none_or(|o| o.steps.is_empty()) {
            return Err(PlotError::BadPanel {
                title: (*title).to_owned(),
                problem: "the rollout was not recorded".into(),
            });
        }
    }
    let charts = n_state + n_control + 1;
    let cols = 2usize;
    let rows = charts.div_ceil(cols);
    let size = (1200u32, 60 + 260 * rows as u32);
    ensure_font()?;
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    match ext.as_str() {
        "svg" => {
            let mut buf = String::new();
            {
                let root = SVGBackend::with_string(&mut buf, size).into_drawing_area();
                render(&root, rollouts, rows, cols)?;
                root.present().map_err(|e| PlotError::Draw(e.to_string()))?;
            }
            std::fs::write(path, buf)
                .map_err(|e| PlotError::Draw(format!("cannot write {}: {e}", path.display())))
        }
        "png" => {
            let root = BitMapBackend::new(path, size).into_drawing_area();
            render(&root, rollouts, rows, cols)?;
            root.present().map_err(|e| PlotError::Draw(e.to_string()))
        }
        _ => Err(PlotError::UnknownFormat(ext)),
    }
}

/// One chart's data: its title and, per rollout, the points `(t, value)`.
type Chart = (String, Vec<Vec<(f64, f64)>>);

fn charts(rollouts: &[(&str, &TaskRollout)]) -> Vec<Chart> {
    let Some((_, first)) = rollouts.first() else {
        return Vec::new();
    };
    let series = |pick: &dyn Fn(&crate::task::TaskStep) -> f32| -> Vec<Vec<(f64, f64)>> {
        rollouts
            .iter()
            .map(|(_, r)| {
                r.outcomes
                    .first()
                    .map(|o| {
                        o.steps
                            .iter()
                            .map(|s| (s.t as f64, f64::from(pick(s))))
                            .filter(|(_, v)| v.is_finite())
                            .collect()
                    })
                    .unwrap_or_default()
            })
            .collect()
    };
    let mut out = Vec::new();
    for (i, name) in first.state_names.iter().enumerate() {
        out.push((
            format!("state {name}"),
            series(&|s| s.state.get(i).copied().unwrap_or(f32::NAN)),
        ));
    }
    for (i, name) in first.control_names.iter().enumerate() {
        out.push((
            format!("control {name}"),
            series(&|s| s.control.get(i).copied().unwrap_or(f32::NAN)),
        ));
    }
    out.push(("true stage cost".into(), series(&|s| s.cost)));
    out
}

fn render<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    rollouts: &[(&str, &TaskRollout)],
    rows: usize,
    cols: usize,
) -> Result<(), PlotError> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| PlotError::Draw(e.to_string());
    root.fill(&WHITE).map_err(err)?;
    let (top, body) = root.split_vertically(60);
    let legend: Vec<String> = rollouts
        .iter()
        .map(|(t, r)| format!("{t}: true cost {:.4}", r.true_cost))
        .collect();
    let scenario = rollouts.first().map_or("", |(_, r)| r.scenario.as_str());
    top.draw_text(
        &format!("{scenario} — {}", legend.join(", ")),
        &("sans-serif", 20).into_font().color(&BLACK),
        (20, 20),
    )
    .map_err(err)?;
    let areas = body.split_evenly((rows, cols));
    for ((title, lines), area) in charts(rollouts).into_iter().zip(areas.iter()) {
        let all = lines.iter().flatten();
        let (mut lo, mut hi) = all
            .clone()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                (a.min(p.1), b.max(p.1))
            });
        if !(lo.is_finite() && hi.is_finite()) {
            (lo, hi) = (0.0, 1.0);
        }
        if hi - lo < 1e-9 {
            lo -= 0.5;
            hi += 0.5;
        }
        let pad = 0.05 * (hi - lo);
        let t_max = all.map(|p| p.0).fold(1.0f64, f64::max);
        let mut chart = ChartBuilder::on(area)
            .caption(&title, ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..t_max, (lo - pad)..(hi + pad))
            .map_err(|e| PlotError::Draw(e.to_string()))?;
        chart
            .configure_mesh()
            .x_desc("t (steps)")
            .light_line_style(WHITE.mix(0.0))
            .draw()
            .map_err(|e| PlotError::Draw(e.to_string()))?;
        for (k, points) in lines.into_iter().enumerate() {
            let colour = COLOURS[k % COLOURS.len()];
            chart
                .draw_series(LineSeries::new(points, colour.stroke_width(2)))
                .map_err(|e| PlotError::Draw(e.to_string()))?;
        }
    }
    Ok(())
}
