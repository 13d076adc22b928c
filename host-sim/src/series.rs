//! Pictures of any plant's rollout: every state entry, every control entry and the true
//! stage cost over time, one chart each, with one line per rollout (for example MPC on
//! the true cost against a surrogate). For a plant that draws itself ([`Task::sketch`]),
//! [`draw_task`] puts a strip of its poses above the charts: one row per rollout,
//! [`FRAMES`] poses at evenly spaced steps, each labelled with its step.
//!
//! A legend above the charts names each rollout's colour (never over the data); the
//! time axis counts steps in whole numbers; text follows [`crate::chart`] (even sizes,
//! at least [`crate::chart::MIN_TEXT_PX`]).
//!
//! SVG (`.svg`) or PNG (`.png`); both need a TrueType font for their labels (see
//! [`crate::car::plot::ensure_font`]). The same input gives the same bytes.

use crate::chart::{self, Swatch};
use crate::chart::{ensure_font, PlotError};
use crate::task::{Sketch, Task, TaskRollout};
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

/// Poses per rollout in the strip.
pub const FRAMES: usize = 12;

/// The height of one rollout's row of poses, pixels.
const STRIP_ROW: u32 = 160;

/// The height of the title and the legend above everything, pixels.
const HEADER: u32 = 84;

/// The width of the picture, pixels.
pub const WIDTH: u32 = 1400;

/// Draws `rollouts` (`(title, rollout)`, their first outcome) to `path`, without poses.
pub fn draw(rollouts: &[(&str, &TaskRollout)], path: &Path) -> Result<(), PlotError> {
    draw_sketched(rollouts, &|_| None, path)
}

/// Draws `rollouts` of `task` to `path`, with the strip of the plant's poses when the
/// task draws itself ([`Task::sketch`]).
pub fn draw_task(
    task: &dyn Task,
    rollouts: &[(&str, &TaskRollout)],
    path: &Path,
) -> Result<(), PlotError> {
    draw_sketched(rollouts, &|state| task.sketch(state), path)
}

/// The poses of one rollout's strip: `(step, sketch)` at [`FRAMES`] evenly spaced steps
/// (fewer for a shorter rollout), the first and the last step included.
pub fn strip(
    rollout: &TaskRollout,
    sketch: &dyn Fn(&[f32]) -> Option<Sketch>,
) -> Vec<(usize, Sketch)> {
    let Some(o) = rollout.outcomes.first() else {
        return Vec::new();
    };
    let n = o.steps.len();
    let frames = FRAMES.min(n);
    (0..frames)
        .filter_map(|k| {
            let i = if frames > 1 {
                k * (n - 1) / (frames - 1)
            } else {
                0
            };
            let step = &o.steps[i];
            sketch(&step.state).map(|s| (step.t, s))
        })
        .collect()
}

/// Draws `rollouts` to `path` with `sketch` for the strip of poses (none when it gives
/// `None` for every state).
pub fn draw_sketched(
    rollouts: &[(&str, &TaskRollout)],
    sketch: &dyn Fn(&[f32]) -> Option<Sketch>,
    path: &Path,
) -> Result<(), PlotError> {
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
    let strips: Vec<Vec<(usize, Sketch)>> =
        rollouts.iter().map(|(_, r)| strip(r, sketch)).collect();
    let strips = if strips.iter().all(Vec::is_empty) {
        Vec::new()
    } else {
        strips
    };
    let charts = n_state + n_control + 1;
    let cols = 2usize;
    let rows = charts.div_ceil(cols);
    let size = (
        WIDTH,
        HEADER + STRIP_ROW * strips.len() as u32 + 290 * rows as u32,
    );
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
                render(&root, rollouts, &strips, rows, cols)?;
                root.present().map_err(|e| PlotError::Draw(e.to_string()))?;
            }
            std::fs::write(path, buf)
                .map_err(|e| PlotError::Draw(format!("cannot write {}: {e}", path.display())))
        }
        "png" => {
            let root = BitMapBackend::new(path, size).into_drawing_area();
            render(&root, rollouts, &strips, rows, cols)?;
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

/// The bounding box `(x0, x1, y0, y1)` of sketches (`None` for nothing drawn).
fn bounds<'a>(sketches: impl Iterator<Item = &'a Sketch>) -> Option<(f64, f64, f64, f64)> {
    let mut b: Option<(f64, f64, f64, f64)> = None;
    for s in sketches {
        let points = s.lines.iter().flatten().chain(&s.dots);
        for &(x, y) in points.filter(|p| p.0.is_finite() && p.1.is_finite()) {
            b = Some(b.map_or((x, x, y, y), |(a, c, d, e)| {
                (a.min(x), c.max(x), d.min(y), e.max(y))
            }));
        }
    }
    b
}

/// One rollout's row of poses. Every frame has the same scale and height range; each
/// is centred on its own pose, so that a plant that travels (the cart) stays in view.
fn render_strip<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    frames: &[(usize, Sketch)],
    colour: RGBColor,
    span: (f64, f64, f64),
) -> Result<(), PlotError> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| PlotError::Draw(e.to_string());
    let label = chart::font(18.0).into_font().color(&BLACK);
    area.draw_text(title, &label, (20, 2)).map_err(err)?;
    let (width, y0, y1) = span;
    let (w, h) = area.dim_in_pixel();
    let (top, margin) = (26i32, 6i32);
    let cell = (w as i32 - 40) / FRAMES as i32;
    let inner_h = h as i32 - top - 22 - margin;
    let scale = (f64::from(cell - 2 * margin) / width).min(f64::from(inner_h) / (y1 - y0));
    for (k, (t, sk)) in frames.iter().enumerate() {
        let Some((a, b, _, _)) = bounds(std::iter::once(sk)) else {
            continue;
        };
        let cx = 20 + cell * k as i32 + cell / 2;
        let mid = 0.5 * (a + b);
        let px = |(x, y): (f64, f64)| {
            (
                cx + ((x - mid) * scale).round() as i32,
                top + margin + ((y1 - y) * scale).round() as i32,
            )
        };
        let frame = [
            (20 + cell * k as i32, top),
            (20 + cell * (k as i32 + 1) - 2, h as i32 - 22),
        ];
        area.draw(&Rectangle::new(
            frame,
            RGBColor(220, 220, 220).stroke_width(1),
        ))
        .map_err(err)?;
        for seg in &sk.lines {
            if seg.iter().all(|p| p.0.is_finite() && p.1.is_finite()) {
                area.draw(&PathElement::new(
                    vec![px(seg[0]), px(seg[1])],
                    colour.stroke_width(2),
                ))
                .map_err(err)?;
            }
        }
        for &d in sk
            .dots
            .iter()
            .filter(|p| p.0.is_finite() && p.1.is_finite())
        {
            area.draw(&Circle::new(px(d), 3, colour.filled()))
                .map_err(err)?;
        }
        let centred = chart::font(16.0).into_font().color(&BLACK).pos(
            plotters::style::text_anchor::Pos::new(
                plotters::style::text_anchor::HPos::Center,
                plotters::style::text_anchor::VPos::Top,
            ),
        );
        area.draw_text(&format!("t = {t}"), &centred, (cx, h as i32 - 18))
            .map_err(err)?;
    }
    Ok(())
}

fn render<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    rollouts: &[(&str, &TaskRollout)],
    strips: &[Vec<(usize, Sketch)>],
    rows: usize,
    cols: usize,
) -> Result<(), PlotError> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| PlotError::Draw(e.to_string());
    root.fill(&WHITE).map_err(err)?;
    let (top, body) = root.split_vertically(HEADER);
    let scenario = rollouts.first().map_or("", |(_, r)| r.scenario.as_str());
    top.draw_text(
        &format!("{scenario}: the rollouts over time"),
        &chart::font(24.0).into_font().color(&BLACK),
        (20, 14),
    )
    .map_err(err)?;
    // The legend, above the charts: each rollout's colour, name and true cost.
    let legend: Vec<(Swatch, String)> = rollouts
        .iter()
        .enumerate()
        .map(|(k, (t, r))| {
            (
                Swatch::Line(COLOURS[k % COLOURS.len()], 3),
                format!("{t}: true cost {:.4}", r.true_cost),
            )
        })
        .collect();
    chart::legend_row(&top, &legend, (20, 62), 18.0).map_err(PlotError::Draw)?;
    let (strip_area, body) = body.split_vertically(STRIP_ROW * strips.len() as u32);
    if !strips.is_empty() {
        // One scale for every frame of every row: the widest pose and the full height.
        let all = strips.iter().flatten();
        let width = all
            .clone()
            .filter_map(|(_, s)| bounds(std::iter::once(s)).map(|b| b.1 - b.0))
            .fold(0.0f64, f64::max);
        let (_, _, y0, y1) = bounds(all.map(|(_, s)| s)).unwrap_or((0.0, 1.0, 0.0, 1.0));
        let span = (width.max(1e-9) * 1.1, y0, y1.max(y0 + 1e-9));
        let rows = strip_area.split_evenly((strips.len(), 1));
        for (k, ((frames, area), (title, _))) in strips.iter().zip(&rows).zip(rollouts).enumerate()
        {
            let colour = COLOURS[k % COLOURS.len()];
            render_strip(area, &format!("{title}: poses"), frames, colour, span)?;
        }
    }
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
            .caption(&title, chart::font(20.0))
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(64)
            .build_cartesian_2d(0.0..t_max, (lo - pad)..(hi + pad))
            .map_err(|e| PlotError::Draw(e.to_string()))?;
        chart
            .configure_mesh()
            .x_desc("t (steps)")
            .x_labels(10)
            .x_label_formatter(&|x| chart::integer_label(*x))
            .y_label_formatter(&|y| chart::tick_label(*y))
            .label_style(chart::font(16.0))
            .axis_desc_style(chart::font(16.0))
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::task::{TaskOutcome, TaskStep};
    use crate::MathChoice;

    /// A made-up rollout of a plant with two states and one control, `n` steps.
    fn rollout(n: usize, gain: f32) -> TaskRollout {
        let steps = (0..n)
            .map(|t| {
                let x = gain * (t as f32 * 0.2).sin();
                TaskStep {
                    t,
                    state: vec![x, -x],
                    control: vec![0.5 * x],
                    cost: x * x,
                    next_state: None,
                    cost_raw_before: None,
                    features: vec![x * x],
                    predicted: Vec::new(),
                    fault: None,
                    error: None,
                }
            })
            .collect();
        TaskRollout {
            scenario: "made-up".into(),
            plant: "made-up".into(),
            math: MathChoice::Libm,
            start: vec![0.0, 0.0],
            weights: vec![1.0],
            feature_names: vec!["x2".into()],
            state_names: vec!["x".into(), "v".into()],
            control_names: vec!["u".into()],
            true_cost: f64::from(gain),
            cost_convention: crate::task::GENERIC_COST_CONVENTION,
            outcomes: vec![TaskOutcome {
                name: "only".into(),
                probability: 1.0,
                true_cost: f64::from(gain),
                true_cost_raw_before: None,
                faults: 0,
                steps,
            }],
            planner_time: Default::default(),
            planner_steps: 0,
            unit_context: true,
        }
    }

    /// Every `<text>` of an SVG as `(y, size, content)`.
    fn texts(svg: &str) -> Vec<(f64, f64, String)> {
        let texts = crate::chart::svg_texts(svg).into_iter();
        texts.map(|t| (t.y, t.size, t.text)).collect()
    }

    #[test]
    fn the_legend_is_above_the_charts_and_time_ticks_are_whole_steps() {
        let (a, b) = (rollout(160, 1.0), rollout(160, 2.0));
        let path =
            std::env::temp_dir().join(format!("ocd-mpc-series-test-{}.svg", std::process::id()));
        draw(&[("C", &a), ("D", &b)], &path).expect("draws");
        let svg = std::fs::read_to_string(&path).expect("written");
        let _ = std::fs::remove_file(&path);
        let texts = texts(&svg);
        // Readable: every text at least 12 px (the em plotters writes).
        for (_, size, body) in &texts {
            assert!(*size >= 12.0, "`{body}` at {size} px");
        }
        // The legend names both rollouts with their costs, above every chart's title.
        let y_of = |s: &str| {
            texts
                .iter()
                .find(|t| t.2.starts_with(s))
                .map(|t| t.0)
                .unwrap_or_else(|| panic!("no text `{s}`"))
        };
        let legend = y_of("C: true cost 1.0000").max(y_of("D: true cost 2.0000"));
        assert!(legend < f64::from(HEADER), "legend at y = {legend}");
        for chart in ["state x", "state v", "control u", "true stage cost"] {
            assert!(y_of(chart) > f64::from(HEADER), "{chart}");
        }
        // Time ticks: whole numbers, `20` not `20.0`, and no lone `-0`.
        let t20 = texts.iter().filter(|t| t.2 == "20").count();
        assert!(t20 >= 4, "a `20` tick on each chart's time axis ({t20})");
        for (_, _, body) in &texts {
            assert!(
                !body.ends_with(".0") && body != "-0",
                "a label `{body}` in the SVG"
            );
        }
    }
}
