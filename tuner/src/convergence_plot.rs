//! Convergence plots: the best fitness so far (a mean true cost) against evaluations
//! and against wall time, one line per search, written by `tuner search --plot` and by
//! `tuner reproduce` (SVG, or PNG by the file's extension).
//!
//! The points come from a result file's `trajectory` ([`crate::result::TrajectoryPoint`]),
//! so a plot can be redrawn from saved results.

use crate::result::SearchResult;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

fn err<E: std::fmt::Display>(e: E) -> String {
    format!("plot: {e}")
}

/// A line's colours, by series (method): the first is CMA-ES's, as in the reproduce plots.
pub const PALETTE: [RGBColor; 4] = [
    RGBColor(230, 120, 20),
    RGBColor(70, 110, 200),
    RGBColor(40, 150, 70),
    RGBColor(170, 60, 150),
];

const TRUE: RGBColor = RGBColor(60, 60, 60);

/// One line of a convergence plot.
#[derive(Clone, Debug, PartialEq)]
pub struct Line {
    /// The series it belongs to (its legend label: one entry per series).
    pub series: String,
    /// The series' colour, an index into [`PALETTE`].
    pub color: usize,
    /// `(evaluations, seconds, best)` after each generation.
    pub points: Vec<(f64, f64, f64)>,
}

impl Line {
    /// The line of `result`'s trajectory, its best divided by `scale` (1 for true
    /// costs, the true weights' fitness for costs relative to them). An error for a
    /// result without a trajectory (a search run without `--time` or `--plot`).
    pub fn from_result(
        result: &SearchResult,
        series: &str,
        color: usize,
        scale: f64,
    ) -> Result<Self, String> {
        if result.trajectory.is_empty() {
            return Err(format!(
                "plot: the result of {} (seed {}) has no trajectory (run the search with \
                 --time or --plot)",
                result.scenario, result.settings.seed
            ));
        }
        let points = result
            .trajectory
            .iter()
            .filter_map(|t| t.best.map(|b| (t.evaluations as f64, t.seconds, b / scale)))
            .collect();
        Ok(Self {
            series: series.to_owned(),
            color,
            points,
        })
    }
}

/// A figure: its title, the y axis' name, a reference level (the true weights' cost,
/// drawn as a grey line) and its lines.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    /// The caption.
    pub title: String,
    /// What the y axis shows.
    pub y_label: String,
    /// The true weights' level, if drawn.
    pub reference: Option<f64>,
    /// The lines.
    pub lines: Vec<Line>,
}

/// Writes `figure` to `path`: two panels, best against evaluations and against wall
/// time (both axes of evaluations and seconds logarithmic). `.svg` or `.png`; another
/// extension is an error naming it.
pub fn write(figure: &Figure, path: &Path) -> Result<(), String> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    host_sim::plot::ensure_font().map_err(err)?;
    let size = (1100, 420);
    match ext.as_str() {
        "svg" => {
            let root = SVGBackend::new(path, size).into_drawing_area();
            draw(figure, &root)?;
            root.present().map_err(err)
        }
        "png" => {
            let root = BitMapBackend::new(path, size).into_drawing_area();
            draw(figure, &root)?;
            root.present().map_err(err)
        }
        _ => Err(format!(
            "--plot {}: unknown plot format {ext:?} (use .svg or .png)",
            path.display()
        )),
    }
}

fn draw<DB: DrawingBackend>(figure: &Figure, root: &DrawingArea<DB, Shift>) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(err)?;
    let root = root
        .titled(&figure.title, ("sans-serif", 20))
        .map_err(err)?;
    let panels = root.split_evenly((1, 2));
    let all = || figure.lines.iter().flat_map(|l| l.points.iter());
    let ys = || all().map(|p| p.2).chain(figure.reference);
    let (ylo, yhi) = ys().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
        (a.min(y), b.max(y))
    });
    let (ylo, yhi) = if ylo.is_finite() {
        let pad = ((yhi - ylo) * 0.08).max(1e-9);
        ((ylo - pad).max(0.0), yhi + pad)
    } else {
        (0.0, 1.0)
    };
    for (k, (area, x_label)) in panels
        .iter()
        .zip(["evaluations", "wall time (s)"])
        .enumerate()
    {
        let x = |p: &(f64, f64, f64)| if k == 0 { p.0 } else { p.1 };
        let xlo = all()
            .map(x)
            .filter(|v| *v > 0.0)
            .fold(f64::INFINITY, f64::min);
        let xhi = all().map(x).fold(0.0, f64::max);
        let (xlo, xhi) = if xlo.is_finite() && xhi > xlo {
            (xlo * 0.9, xhi * 1.1)
        } else {
            (1e-3, 1.0)
        };
        let mut chart = ChartBuilder::on(area)
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(64)
            .build_cartesian_2d((xlo..xhi).log_scale(), ylo..yhi)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(&figure.y_label)
            .draw()
            .map_err(err)?;
        let mut labelled: Vec<&str> = Vec::new();
        for line in &figure.lines {
            let color = PALETTE[line.color % PALETTE.len()];
            let pts: Vec<(f64, f64)> = line
                .points
                .iter()
                .filter(|p| x(p) > 0.0)
                .map(|p| (x(p), p.2))
                .collect();
            // The best so far is a staircase: it holds until the next improvement.
            let mut stairs = Vec::with_capacity(2 * pts.len());
            for (i, p) in pts.iter().enumerate() {
                if i > 0 {
                    stairs.push((p.0, pts[i - 1].1));
                }
                stairs.push(*p);
            }
            let series = chart
                .draw_series(LineSeries::new(stairs, color.mix(0.8).stroke_width(2)))
                .map_err(err)?;
            if !labelled.contains(&line.series.as_str()) {
                labelled.push(&line.series);
                series.label(line.series.clone()).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
            }
        }
        if let Some(r) = figure.reference {
            chart
                .draw_series(LineSeries::new(
                    vec![(xlo, r), (xhi, r)],
                    TRUE.stroke_width(1),
                ))
                .map_err(err)?
                .label("true weights")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], TRUE.stroke_width(1)));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(err)?;
    }
    Ok(())
}

/// The convergence plot of one search (`tuner search --plot`): its best fitness (mean
/// true cost on the training starts) with the true weights' as reference.
pub fn search_plot(result: &SearchResult, path: &Path) -> Result<(), String> {
    let strategy = result.settings.strategy.name();
    let line = Line::from_result(result, strategy, 0, 1.0)?;
    let figure = Figure {
        title: format!(
            "{}: best true cost so far ({} {}, seed {}, {} evaluations)",
            result.scenario,
            result.method.name(),
            strategy,
            result.settings.seed,
            result.evaluations.len()
        ),
        y_label: "best mean true cost".into(),
        reference: Some(result.baseline.fitness),
        lines: vec![line],
    };
    write(&figure, path)
}
