//! Pictures of rollouts, like the paper's figures: the road seen from above with the
//! robot's and the other cars' paths, and beside it a heatmap of the cost the planner
//! optimized.
//!
//! [`draw`] writes SVG (a path ending in `.svg`; its text needs no font) or PNG
//! (`.png`; its text is rasterized from a TrueType font found on the system, see
//! [`FONT_PATHS`] and [`FONT_ENV`]). The same input gives the same bytes.
//!
//! One figure holds one or more [`Panel`]s one under the other (for example MPC on the
//! true cost and on a surrogate), all drawn to the same scale. A panel is a row: one
//! road picture per outcome of the rollout (scenario 3 has two: the human is hypothesis
//! `A` or `B`), one heatmap of the panel's cost over the road at the step of the
//! closest approach to another car, with a colour bar, and charts over time of the
//! robot's speed, its controls (acceleration, steering), the wind when it blew, and
//! the true stage cost. Steps in collision (collision bump above [`COLLIDES`]) are
//! marked in red on the maps and on the time axis; a blowing wind is an arrow on the
//! maps, labelled with its strength.

use crate::scenario::{Scenario, REMOVED};
use crate::world::{Outcome, Rollout, Step};
use mpc_core::{features::feature_values, AgentPosition, Libm, State, Weights};
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{register_font, FontTransform};
use std::fmt;
use std::path::Path;
use std::sync::OnceLock;

#[cfg(test)]
mod tests;

/// One panel of a figure: a rollout and the name of the weights it ran with.
#[derive(Clone, Debug)]
pub struct Panel<'a> {
    /// The name of the weights (`"true weights"`, `"paper weights"`, ...); the panel's
    /// title states it together with the rollout's true cost.
    pub title: String,
    /// The rollout, recorded (`Run::record`), of the figure's scenario.
    pub rollout: &'a Rollout,
    /// The lateral wind speed at each step when the wind blew (`Run::wind`): drawn as
    /// an arrow with its strength on the maps and as a chart over time.
    pub wind: Option<&'a [f32]>,
}

/// Why a figure could not be drawn.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum PlotError {
    /// The path does not end in `.svg` or `.png`; the extension found (empty if none).
    UnknownFormat(String),
    /// There were no panels to draw.
    NoPanels,
    /// The requested picture size has a zero side.
    ZeroSize,
    /// A panel cannot be drawn.
    BadPanel {
        /// The panel's title.
        title: String,
        /// What is wrong with it.
        problem: String,
    },
    /// PNG text needs a TrueType font and none of these could be read.
    NoFont {
        /// The files tried, in order.
        tried: Vec<String>,
    },
    /// Drawing or writing the file failed.
    Draw(String),
}

impl fmt::Display for PlotError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PlotError::UnknownFormat(ext) if ext.is_empty() => write!(
                f,
                "the picture's file name has no extension: use .svg or .png"
            ),
            PlotError::UnknownFormat(ext) => {
                write!(f, "cannot draw a `.{ext}` picture: use .svg or .png")
            }
            PlotError::NoPanels => write!(f, "nothing to draw: no panels"),
            PlotError::ZeroSize => write!(f, "the picture's width and height must be positive"),
            PlotError::BadPanel { title, problem } => write!(f, "panel `{title}`: {problem}"),
            PlotError::NoFont { tried } => write!(
                f,
                "PNG text needs a TrueType font and none was found (tried {}); install one \
                 (Debian: apt-get install fonts-dejavu-core), name one in ${FONT_ENV}, \
                 or draw SVG instead",
                tried.join(", ")
            ),
            PlotError::Draw(e) => write!(f, "drawing failed: {e}"),
        }
    }
}

impl std::error::Error for PlotError {}

/// The environment variable that names a TrueType font file for PNG text; it is tried
/// before [`FONT_PATHS`].
pub const FONT_ENV: &str = "OCD_MPC_FONT";

/// The font files PNG text is looked for in, in order (after [`FONT_ENV`]). The first
/// is what Debian's `fonts-dejavu-core` installs.
pub const FONT_PATHS: [&str; 10] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu-sans-fonts/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/liberation-sans/LiberationSans-Regular.ttf",
    "/usr/share/fonts/truetype/noto/NotoSans-Regular.ttf",
    "/System/Library/Fonts/Supplemental/Arial.ttf",
    "/Library/Fonts/Arial.ttf",
    "C:\\Windows\\Fonts\\arial.ttf",
];

/// How much the lateral axis is stretched against the forward axis at least (more for
/// narrow roads on long pictures, so that lane changes stay visible).
pub const MIN_X_STRETCH: f64 = 2.0;

/// Draws `panels` (rollouts of `scenario`) side by side into `path`, at the size the
/// content needs ([`natural_size`]). SVG for `.svg`, PNG for `.png`.
pub fn draw(scenario: &Scenario, panels: &[Panel<'_>], path: &Path) -> Result<(), PlotError> {
    let figure = Figure::new(scenario, panels)?;
    let size = figure.natural_size();
    write(&figure, path, size)
}

/// Like [`draw`], at `size = (width, height)` pixels: the figure is scaled to fit and
/// centred.
pub fn draw_sized(
    scenario: &Scenario,
    panels: &[Panel<'_>],
    path: &Path,
    size: (u32, u32),
) -> Result<(), PlotError> {
    let figure = Figure::new(scenario, panels)?;
    write(&figure, path, size)
}

/// The size in pixels [`draw`] uses for these panels.
pub fn natural_size(scenario: &Scenario, panels: &[Panel<'_>]) -> Result<(u32, u32), PlotError> {
    Ok(Figure::new(scenario, panels)?.natural_size())
}

/// The figure as SVG text, at `size` (or the natural size).
pub fn svg_string(
    scenario: &Scenario,
    panels: &[Panel<'_>],
    size: Option<(u32, u32)>,
) -> Result<String, PlotError> {
    let figure = Figure::new(scenario, panels)?;
    let size = size.unwrap_or_else(|| figure.natural_size());
    svg_text(&figure, size)
}

fn write(figure: &Figure<'_>, path: &Path, size: (u32, u32)) -> Result<(), PlotError> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    if size.0 == 0 || size.1 == 0 {
        return Err(PlotError::ZeroSize);
    }
    match ext.as_str() {
        "svg" => {
            let text = svg_text(figure, size)?;
            std::fs::write(path, text)
                .map_err(|e| PlotError::Draw(format!("cannot write {}: {e}", path.display())))
        }
        "png" => {
            ensure_font()?;
            let root = BitMapBackend::new(path, size).into_drawing_area();
            figure.render(&root)?;
            root.present().map_err(draw_err)
        }
        _ => Err(PlotError::UnknownFormat(ext)),
    }
}

fn svg_text(figure: &Figure<'_>, size: (u32, u32)) -> Result<String, PlotError> {
    if size.0 == 0 || size.1 == 0 {
        return Err(PlotError::ZeroSize);
    }
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, size).into_drawing_area();
        figure.render(&root)?;
        root.present().map_err(draw_err)?;
    }
    Ok(buf)
}

fn draw_err<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> PlotError {
    PlotError::Draw(e.to_string())
}

/// Registers a system font for text that plotters must measure or rasterize (PNG text,
/// chart captions and axis labels), once per process (its bytes stay in memory).
pub fn ensure_font() -> Result<(), PlotError> {
    static FONT: OnceLock<Result<String, Vec<String>>> = OnceLock::new();
    let found = FONT.get_or_init(|| {
        let env = std::env::var(FONT_ENV).ok().filter(|p| !p.is_empty());
        let paths: Vec<String> = env
            .into_iter()
            .chain(FONT_PATHS.iter().map(|p| (*p).to_owned()))
            .collect();
        register_first_font(&paths)
    });
    match found {
        Ok(_) => Ok(()),
        Err(tried) => Err(PlotError::NoFont {
            tried: tried.clone(),
        }),
    }
}

/// Registers the first of `paths` that is a readable font (and its bold face beside
/// it, if any) for [`FAMILY`]; returns its path, or else every path tried. The bytes of
/// a registered font stay in memory for the rest of the process.
fn register_first_font(paths: &[String]) -> Result<String, Vec<String>> {
    for path in paths {
        let Ok(bytes) = std::fs::read(path) else {
            continue;
        };
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        if register_font(FAMILY, FontStyle::Normal, bytes).is_err() {
            continue;
        }
        // The bold face beside it, if there is one (else bold falls back to normal).
        let bold = if path.contains("-Regular") {
            path.replace("-Regular", "-Bold")
        } else {
            path.replace(".ttf", "-Bold.ttf")
        };
        if let Ok(b) = std::fs::read(&bold) {
            let _ = register_font(FAMILY, FontStyle::Bold, Box::leak(b.into_boxed_slice()));
        }
        return Ok(path.clone());
    }
    Err(paths.to_vec())
}

/// The font family of all text (a generic family for SVG viewers).
const FAMILY: &str = "sans-serif";

// Colours.
const ROBOT_LINE: RGBColor = RGBColor(232, 120, 20);
/// The outline of the robot's step markers (and of nothing else).
const ROBOT_OUTLINE: RGBColor = RGBColor(122, 52, 0);
const ROBOT_EARLY: RGBColor = RGBColor(255, 205, 130);
const ROBOT_LATE: RGBColor = RGBColor(200, 78, 0);
const CAR: RGBColor = RGBColor(20, 20, 20);
const CAR_EARLY: RGBColor = RGBColor(175, 175, 175);
/// The outline of hypothesis markers before the reveal (and of nothing else).
const HYPOTHESIS: RGBColor = RGBColor(125, 125, 125);
const OFF_ROAD: RGBColor = RGBColor(240, 242, 232);
const ROAD: RGBColor = RGBColor(212, 212, 212);
const ROAD_EDGE: RGBColor = RGBColor(70, 70, 70);
const TEXT: RGBColor = RGBColor(25, 25, 25);
const SUBTLE: RGBColor = RGBColor(90, 90, 90);

/// Steps in collision: the collision bump above this (what [`crate::report::behaviour`]
/// calls "collides"); marked in red on the maps and on the time axis.
pub const COLLIDES: f32 = 0.5;

/// Collision markers and bands.
const COLLISION: RGBColor = RGBColor(200, 0, 0);
/// The wind arrow.
const WIND: RGBColor = RGBColor(20, 90, 200);
/// The lines of the charts over time, one per outcome.
const OUTCOME_LINES: [RGBColor; 2] = [RGBColor(232, 120, 20), RGBColor(31, 119, 180)];

// Layout, in natural pixels (scaled by `Pen::k`). Text sizes are plotters' (the em is
// `size / 1.24`, see `chart::em_px`): at least `chart::MIN_TEXT_PX` at the natural size.
const MARGIN: f64 = 20.0;
const HEADER_H: f64 = 76.0;
const PANEL_TITLE_H: f64 = 62.0;
const SUB_TITLE_H: f64 = 54.0;
const AXIS_LEFT: f64 = 72.0;
const AXIS_BOTTOM: f64 = 62.0;
const GAP_SUB: f64 = 18.0;
const BAR_GAP: f64 = 10.0;
const BAR_W: f64 = 16.0;
const BAR_LABELS: f64 = 80.0;
/// Between the rows of two panels.
const PANEL_GAP: f64 = 30.0;
const PLOT_H: f64 = 600.0;
const MIN_PLOT_W: f64 = 190.0;
const LINE_H: f64 = 26.0;
const CELL: f64 = 5.0;
const LEVELS: usize = 40;
const MARKER_R: f64 = 4.5;
/// The charts over time: space before their y labels, the labels, their width.
const SERIES_GAP: f64 = 12.0;
const SERIES_LEFT: f64 = 72.0;
const SERIES_W: f64 = 400.0;
const SERIES_RIGHT: f64 = 10.0;
/// Above each chart over time, for its title.
const STRIP_TITLE: f64 = 26.0;
const STRIP_GAP: f64 = 10.0;
/// Text sizes.
const TICK: f64 = 16.0;
const NOTE: f64 = 16.0;
const LABEL: f64 = 18.0;

/// One other car (or hypothesis) as the steps list it.
#[derive(Clone, Debug)]
struct Agent {
    label: String,
    /// For a hypothesis: the step at whose start the unrealised ones are removed.
    reveal: Option<usize>,
    probability: f64,
}

/// The agents in the order of `Step::others`.
fn agents(sc: &Scenario) -> Vec<Agent> {
    let mut out = Vec::new();
    for car in &sc.cars {
        if car.hypotheses.is_empty() {
            out.push(Agent {
                label: car.name.clone(),
                reveal: None,
                probability: 1.0,
            });
        } else {
            for h in &car.hypotheses {
                out.push(Agent {
                    label: format!("{} {}", car.name, h.name),
                    reveal: Some(car.reveal.unwrap_or(0)),
                    probability: h.probability,
                });
            }
        }
    }
    out
}

/// The cost of `weights` at the cell centres `xs` x `ys` (rows along `ys`).
fn cost_field<const L: usize>(
    sc: &Scenario,
    weights: &[f32],
    v: f32,
    others: &[AgentPosition<f32>],
    xs: &[f64],
    ys: &[f64],
) -> Result<Vec<f64>, String> {
    let model = sc.car_model();
    let w = Weights::<L>::from_slice(weights)
        .and_then(|w| w.normalized())
        .map_err(|e| format!("its weights: {e}"))?;
    let combine = sc.collision();
    let mut out = Vec::with_capacity(xs.len() * ys.len());
    for &y in ys {
        for &x in xs {
            let state = State::new(x as f32, y as f32, v, core::f32::consts::FRAC_PI_2);
            let phi = feature_values::<Libm, L>(&model, &state, others, combine);
            out.push(f64::from(w.dot(&phi)));
        }
    }
    Ok(out)
}

/// A colour scale: logarithmic in the cost above the minimum, so that both the small
/// lane terms and the large collision bump show.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Scale {
    min: f64,
    max: f64,
    /// Costs this far above the minimum take the first tenth of the scale or so.
    soft: f64,
}

impl Scale {
    fn new(values: &[f64]) -> Scale {
        let min = values.iter().copied().fold(f64::INFINITY, f64::min);
        let max = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let (min, max) = if min.is_finite() && max.is_finite() {
            (min, max)
        } else {
            (0.0, 0.0)
        };
        Scale {
            min,
            max,
            soft: ((max - min) / 1000.0).max(1e-12),
        }
    }

    /// Where `c` sits on the scale, `0..=1`.
    fn frac(&self, c: f64) -> f64 {
        if self.max - self.min <= 1e-12 {
            return 0.5;
        }
        let top = (1.0 + (self.max - self.min) / self.soft).ln();
        ((1.0 + (c - self.min).max(0.0) / self.soft).ln() / top).clamp(0.0, 1.0)
    }

    /// The cost at fraction `f` of the scale (the inverse of [`Scale::frac`]).
    fn value(&self, f: f64) -> f64 {
        if self.max - self.min <= 1e-12 {
            return self.min;
        }
        let top = (1.0 + (self.max - self.min) / self.soft).ln();
        self.min + self.soft * ((f * top).exp() - 1.0)
    }

    /// The colour level (`0..LEVELS`) of `c`.
    fn level(&self, c: f64) -> usize {
        ((self.frac(c) * LEVELS as f64) as usize).min(LEVELS - 1)
    }
}

/// The viridis colour map at `t` in `0..=1`.
fn viridis(t: f64) -> RGBColor {
    const STOPS: [(u8, u8, u8); 9] = [
        (68, 1, 84),
        (71, 44, 122),
        (59, 81, 139),
        (44, 113, 142),
        (33, 144, 141),
        (39, 173, 129),
        (92, 200, 99),
        (170, 220, 50),
        (253, 231, 37),
    ];
    let t = t.clamp(0.0, 1.0) * (STOPS.len() - 1) as f64;
    let i = (t as usize).min(STOPS.len() - 2);
    let f = t - i as f64;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    let mix = |x: u8, y: u8| (f64::from(x) + (f64::from(y) - f64::from(x)) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// The colour of level `l` of `LEVELS`.
fn level_colour(l: usize) -> RGBColor {
    viridis((l as f64 + 0.5) / LEVELS as f64)
}

fn lerp_colour(a: RGBColor, b: RGBColor, t: f64) -> RGBColor {
    let mix = |x: u8, y: u8| (f64::from(x) + (f64::from(y) - f64::from(x)) * t).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// A number with about three significant digits (at most six decimals), `0` without a
/// sign (also for a tiny negative number that rounds to zero).
fn num(v: f64) -> String {
    if v.abs() < 5e-13 {
        return "0".into();
    }
    let digits = (2 - v.abs().log10().floor() as i32).clamp(0, 6) as usize;
    let s = format!("{v:.digits$}");
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_owned()
    } else {
        s
    };
    if s == "-0" {
        "0".into()
    } else {
        s
    }
}

/// The states of agent `j` in `outcome` that are on the map: `(t, state, before the
/// reveal)`.
fn agent_track(outcome: &Outcome, j: usize, agent: &Agent) -> Vec<(usize, [f32; 4], bool)> {
    outcome
        .steps
        .iter()
        .filter_map(|s| s.others.get(j).map(|c| (s.t, *c)))
        .filter(|(_, c)| *c != REMOVED)
        .map(|(t, c)| (t, c, agent.reveal.is_some_and(|r| t < r)))
        .collect()
}

/// A heatmap: cost values on a grid, row 0 at the top (largest `py`), at one step of
/// one outcome (the closest approach, [`closest_approach`]).
struct Heat {
    nx: usize,
    ny: usize,
    values: Vec<f64>,
    scale: Scale,
    /// The outcome and the step (index into its steps) the heatmap shows.
    outcome: usize,
    t: usize,
    /// The robot's speed there (the heatmap's robot drives at it, heading `pi/2`).
    v: f32,
    /// The other cars present at that step (`true`: a hypothesis before the reveal).
    others: Vec<([f32; 2], bool)>,
}

/// The outcome and step of a rollout at which the robot is closest to another car, in
/// the collision bump's scaled distance `(dx / collision_dx)^2 + (dy / collision_dy)^2`
/// (the first on a tie; `(0, 0)` without other cars).
fn closest_approach(sc: &Scenario, r: &Rollout) -> (usize, usize) {
    let (dx, dy) = (sc.model.collision_dx, sc.model.collision_dy);
    let mut best = (f64::INFINITY, 0, 0);
    for (k, o) in r.outcomes.iter().enumerate() {
        for (i, s) in o.steps.iter().enumerate() {
            for c in s.others.iter().filter(|c| **c != REMOVED) {
                let ex = f64::from(s.robot[0] - c[0]) / dx;
                let ey = f64::from(s.robot[1] - c[1]) / dy;
                let d = ex * ex + ey * ey;
                if d < best.0 {
                    best = (d, k, i);
                }
            }
        }
    }
    (best.1, best.2)
}

/// The steps of `outcome` in collision (its collision feature above [`COLLIDES`]).
fn collisions(sc: &Scenario, outcome: &Outcome) -> Vec<usize> {
    outcome
        .steps
        .iter()
        .filter(|s| s.features.get(sc.lanes + 2).is_some_and(|b| *b > COLLIDES))
        .map(|s| s.t)
        .collect()
}

/// A panel, checked, with its heatmap computed.
struct PanelData<'a> {
    title: String,
    rollout: &'a Rollout,
    wind: Option<&'a [f32]>,
    heat: Heat,
}

/// What one chart over time shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Quantity {
    Speed,
    Acceleration,
    Steering,
    Wind,
    StageCost,
}

impl Quantity {
    /// Its value at `step` (`wind`: the rollout's wind, if it blew).
    fn at(self, step: &Step, wind: Option<&[f32]>) -> Option<f64> {
        let v = match self {
            Quantity::Speed => step.robot[2],
            Quantity::Acceleration => step.control[0],
            Quantity::Steering => step.control[1],
            Quantity::Wind => *wind?.get(step.t)?,
            Quantity::StageCost => step.cost,
        };
        Some(f64::from(v)).filter(|v| v.is_finite())
    }
}

/// One chart over time: what, its title, and its value range (shared by all panels).
#[derive(Clone, Debug)]
struct Strip {
    quantity: Quantity,
    title: String,
    range: (f64, f64),
}

/// A rectangle of the picture that maps road coordinates to natural pixels.
#[derive(Clone, Copy, Debug)]
struct Frame {
    left: f64,
    top: f64,
    w: f64,
    h: f64,
    xr: (f64, f64),
    yr: (f64, f64),
}

impl Frame {
    fn at(&self, px: f64, py: f64) -> (f64, f64) {
        (
            self.left + (px - self.xr.0) / (self.xr.1 - self.xr.0) * self.w,
            self.top + (self.yr.1 - py) / (self.yr.1 - self.yr.0) * self.h,
        )
    }
}

/// Text settings.
#[derive(Clone, Copy)]
struct Txt {
    size: f64,
    colour: RGBColor,
    h: HPos,
    v: VPos,
    bold: bool,
    rotate: bool,
}

impl Txt {
    const fn new(size: f64) -> Txt {
        Txt {
            size,
            colour: TEXT,
            h: HPos::Left,
            v: VPos::Top,
            bold: false,
            rotate: false,
        }
    }
    const fn at(mut self, h: HPos, v: VPos) -> Txt {
        self.h = h;
        self.v = v;
        self
    }
    const fn bold(mut self) -> Txt {
        self.bold = true;
        self
    }
    const fn colour(mut self, c: RGBColor) -> Txt {
        self.colour = c;
        self
    }
    const fn rotated(mut self) -> Txt {
        self.rotate = true;
        self
    }
}

/// Draws in natural pixels onto a drawing area of any size: `k` scales, `(ox, oy)`
/// centres.
struct Pen<'b, DB: DrawingBackend> {
    area: &'b DrawingArea<DB, Shift>,
    k: f64,
    ox: f64,
    oy: f64,
}

impl<DB: DrawingBackend> Pen<'_, DB> {
    fn pt(&self, (x, y): (f64, f64)) -> (i32, i32) {
        (
            (self.ox + x * self.k).round() as i32,
            (self.oy + y * self.k).round() as i32,
        )
    }

    fn width(&self, w: f64) -> u32 {
        (w * self.k).round().max(1.0) as u32
    }

    /// A filled rectangle at `alpha` opacity.
    fn band(
        &self,
        a: (f64, f64),
        b: (f64, f64),
        colour: RGBColor,
        alpha: f64,
    ) -> Result<(), PlotError> {
        self.area
            .draw(&Rectangle::new(
                [self.pt(a), self.pt(b)],
                colour.mix(alpha).filled(),
            ))
            .map_err(draw_err)
    }

    fn rect(&self, a: (f64, f64), b: (f64, f64), colour: RGBColor) -> Result<(), PlotError> {
        self.area
            .draw(&Rectangle::new([self.pt(a), self.pt(b)], colour.filled()))
            .map_err(draw_err)
    }

    /// A rectangle's outline (as a closed path, which SVG draws with its width).
    fn outline(
        &self,
        a: (f64, f64),
        b: (f64, f64),
        colour: RGBColor,
        w: f64,
    ) -> Result<(), PlotError> {
        self.line(&[a, (b.0, a.1), b, (a.0, b.1), a], colour, w)
    }

    fn line(&self, points: &[(f64, f64)], colour: RGBColor, w: f64) -> Result<(), PlotError> {
        let pts: Vec<(i32, i32)> = points.iter().map(|p| self.pt(*p)).collect();
        self.area
            .draw(&PathElement::new(pts, colour.stroke_width(self.width(w))))
            .map_err(draw_err)
    }

    fn dashed(
        &self,
        points: &[(f64, f64)],
        colour: RGBColor,
        w: f64,
        dash: f64,
    ) -> Result<(), PlotError> {
        let pts: Vec<(i32, i32)> = points.iter().map(|p| self.pt(*p)).collect();
        let d = (dash * self.k).round().max(1.0) as i32;
        self.area
            .draw(&DashedPathElement::new(
                pts,
                d,
                d,
                colour.stroke_width(self.width(w)),
            ))
            .map_err(draw_err)
    }

    fn dot(&self, c: (f64, f64), r: f64, fill: RGBColor) -> Result<(), PlotError> {
        self.area
            .draw(&Circle::new(self.pt(c), self.width(r), fill.filled()))
            .map_err(draw_err)
    }

    fn ring(&self, c: (f64, f64), r: f64, colour: RGBColor, w: f64) -> Result<(), PlotError> {
        let style = colour.stroke_width(self.width(w));
        self.area
            .draw(&Circle::new(self.pt(c), self.width(r), style))
            .map_err(draw_err)
    }

    fn text(&self, s: &str, at: (f64, f64), t: Txt) -> Result<(), PlotError> {
        let style = if t.bold {
            FontStyle::Bold
        } else {
            FontStyle::Normal
        };
        // An even number of pixels: see `chart` on why PNG glyphs need it.
        let size = crate::chart::font_px(t.size * self.k);
        let mut font = FontDesc::new(FontFamily::Name(FAMILY), size, style);
        if t.rotate {
            font = font.transform(FontTransform::Rotate270);
        }
        let style = TextStyle::from(font)
            .color(&t.colour)
            .pos(Pos::new(t.h, t.v));
        self.area
            .draw(&Text::new(s.to_owned(), self.pt(at), style))
            .map_err(draw_err)
    }
}

/// Splits `text` into lines of at most about `width` natural pixels at font `size`.
fn wrap(text: &str, size: f64, width: f64) -> Vec<String> {
    let per_line = ((width / (0.5 * size)) as usize).max(10);
    let mut lines = Vec::new();
    let mut line = String::new();
    for word in text.split_whitespace() {
        if !line.is_empty() && line.chars().count() + 1 + word.chars().count() > per_line {
            lines.push(std::mem::take(&mut line));
        }
        if !line.is_empty() {
            line.push(' ');
        }
        line.push_str(word);
    }
    if !line.is_empty() {
        lines.push(line);
    }
    lines
}

/// Everything a figure shows, checked and computed, in natural pixels.
struct Figure<'a> {
    scenario: &'a Scenario,
    agents: Vec<Agent>,
    panels: Vec<PanelData<'a>>,
    xr: (f64, f64),
    yr: (f64, f64),
    plot_w: f64,
    stretch: f64,
    /// The charts over time, in order from the top.
    strips: Vec<Strip>,
    /// The last step of the longest outcome.
    t_max: usize,
    /// Whether the wind blew in any panel (the maps then have room for its arrow).
    wind: bool,
    width: f64,
    legend: Vec<Vec<LegendItem>>,
    caption: Vec<String>,
    height: f64,
}

/// One entry of the footer's legend.
#[derive(Clone, Debug)]
enum LegendItem {
    /// The robot's markers.
    Robot(String),
    /// Another car's markers.
    Car(String),
    /// A hypothesis before the reveal.
    Hypothesis(String),
    /// A collision marker.
    Collision(String),
    /// A line of the charts over time, in this colour.
    Line(RGBColor, String),
}

impl LegendItem {
    fn text(&self) -> &str {
        match self {
            LegendItem::Robot(s)
            | LegendItem::Car(s)
            | LegendItem::Hypothesis(s)
            | LegendItem::Collision(s)
            | LegendItem::Line(_, s) => s,
        }
    }

    /// Its width in natural pixels, generously estimated (SVG text is measured by the
    /// viewer's font, which may be wider than ours).
    fn width(&self) -> f64 {
        32.0 + text_width(self.text(), LABEL) + 28.0
    }
}

/// A generous estimate of the width of `text` at `size` (natural pixels).
fn text_width(text: &str, size: f64) -> f64 {
    0.5 * crate::chart::font_px(size) * text.chars().count() as f64
}

impl<'a> Figure<'a> {
    fn new(scenario: &'a Scenario, panels: &[Panel<'a>]) -> Result<Figure<'a>, PlotError> {
        if panels.is_empty() {
            return Err(PlotError::NoPanels);
        }
        let agents = agents(scenario);
        let road = scenario.model.lane_width / 2.0 * scenario.lanes as f64;
        let mut half = road + 0.07;
        let (mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY);
        for p in panels {
            let bad = |problem: String| PlotError::BadPanel {
                title: p.title.clone(),
                problem,
            };
            let r = p.rollout;
            if r.scenario != scenario.name {
                return Err(bad(format!(
                    "it is a rollout of scenario `{}`, not `{}`",
                    r.scenario, scenario.name
                )));
            }
            if r.weights.len() != scenario.num_features() {
                return Err(bad(format!(
                    "it has {} weights, the scenario {} features",
                    r.weights.len(),
                    scenario.num_features()
                )));
            }
            if r.outcomes.is_empty() || r.outcomes.iter().any(|o| o.steps.is_empty()) {
                return Err(bad(
                    "the rollout has no steps: run it with `record = true`".into()
                ));
            }
            for o in &r.outcomes {
                for s in &o.steps {
                    if s.others.len() != agents.len() {
                        return Err(bad(format!(
                            "step {} has {} other cars, the scenario {}",
                            s.t,
                            s.others.len(),
                            agents.len()
                        )));
                    }
                    let cars = s.others.iter().filter(|c| **c != REMOVED);
                    for c in std::iter::once(&s.robot).chain(cars) {
                        let (x, y) = (f64::from(c[0]), f64::from(c[1]));
                        if !(x.is_finite() && y.is_finite()) {
                            return Err(bad(format!("step {} has a non-finite position", s.t)));
                        }
                        half = half.max(x.abs() + 0.04);
                        y0 = y0.min(y);
                        y1 = y1.max(y);
                    }
                }
            }
        }
        let xr = (-half, half);
        let wind = panels.iter().any(|p| p.wind.is_some());
        // With wind, a free band at the top of the maps for its arrow.
        let yr = (y0 - 0.15, y1 + if wind { 0.4 } else { 0.15 });
        let sy = PLOT_H / (yr.1 - yr.0);
        let mut stretch = MIN_X_STRETCH;
        while 2.0 * half * sy * stretch < MIN_PLOT_W {
            stretch += 0.5;
        }
        let plot_w = 2.0 * half * sy * stretch;

        let mut data = Vec::new();
        for p in panels {
            let heat = Self::heat(scenario, p, xr, yr, plot_w)?;
            data.push(PanelData {
                title: p.title.clone(),
                rollout: p.rollout,
                wind: p.wind,
                heat,
            });
        }
        let m = &scenario.model;
        let mut quantities = vec![
            (Quantity::Speed, "speed v".to_owned()),
            (
                Quantity::Acceleration,
                format!("acceleration (control, limit \u{b1}{})", num(m.acc_max)),
            ),
            (
                Quantity::Steering,
                format!("steering (control, limit \u{b1}{})", num(m.steer_max)),
            ),
        ];
        if wind {
            quantities.push((Quantity::Wind, "wind (lateral speed)".to_owned()));
        }
        quantities.push((Quantity::StageCost, "true stage cost".to_owned()));
        let strips = quantities
            .into_iter()
            .map(|(quantity, title)| {
                let values = panels.iter().flat_map(|p| {
                    p.rollout
                        .outcomes
                        .iter()
                        .flat_map(|o| o.steps.iter().filter_map(|s| quantity.at(s, p.wind)))
                });
                let floor = if quantity == Quantity::StageCost {
                    0.0
                } else {
                    f64::INFINITY
                };
                let (lo, hi) =
                    values.fold((floor, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
                let (lo, hi) = if lo.is_finite() && hi.is_finite() {
                    (lo, hi)
                } else {
                    (0.0, 1.0)
                };
                let (lo, hi) = if hi - lo < 1e-9 {
                    (lo - 0.5, hi + 0.5)
                } else {
                    (lo, hi)
                };
                let pad = 0.08 * (hi - lo);
                Strip {
                    quantity,
                    title,
                    range: (lo - pad, hi + pad),
                }
            })
            .collect();
        let t_max = panels
            .iter()
            .flat_map(|p| &p.rollout.outcomes)
            .filter_map(|o| o.steps.last().map(|s| s.t))
            .max()
            .unwrap_or(0);
        let mut fig = Figure {
            scenario,
            agents,
            panels: data,
            xr,
            yr,
            plot_w,
            stretch,
            strips,
            t_max,
            wind,
            width: 0.0,
            legend: Vec::new(),
            caption: Vec::new(),
            height: 0.0,
        };
        let row_width = fig
            .panels
            .iter()
            .map(|p| fig.panel_width(p))
            .fold(0.0, f64::max);
        fig.width = 2.0 * MARGIN + row_width;
        fig.legend = fig.legend_lines(fig.width - 2.0 * MARGIN);
        fig.caption = wrap(&fig.caption_text(), LABEL, fig.width - 2.0 * MARGIN);
        fig.height =
            fig.footer_top() + LINE_H * (fig.legend.len() + fig.caption.len()) as f64 + MARGIN;
        Ok(fig)
    }

    fn heat(
        sc: &Scenario,
        p: &Panel<'_>,
        xr: (f64, f64),
        yr: (f64, f64),
        plot_w: f64,
    ) -> Result<Heat, PlotError> {
        let nx = ((plot_w / CELL).round() as usize).max(2);
        let ny = ((PLOT_H / CELL).round() as usize).max(2);
        let xs: Vec<f64> = (0..nx)
            .map(|i| xr.0 + (i as f64 + 0.5) / nx as f64 * (xr.1 - xr.0))
            .collect();
        let ys: Vec<f64> = (0..ny)
            .map(|j| yr.1 - (j as f64 + 0.5) / ny as f64 * (yr.1 - yr.0))
            .collect();
        let agents = agents(sc);
        let (outcome, t) = closest_approach(sc, p.rollout);
        let step = &p.rollout.outcomes[outcome].steps[t];
        let mut others = Vec::new();
        let mut shown = Vec::new();
        for (c, a) in step.others.iter().zip(&agents) {
            if *c == REMOVED {
                continue;
            }
            let hypothesis = a.reveal.is_some_and(|r| step.t < r);
            let p = if a.reveal.is_some() && !hypothesis {
                1.0
            } else {
                a.probability
            };
            others.push(AgentPosition {
                px: c[0],
                py: c[1],
                p: p as f32,
            });
            shown.push(([c[0], c[1]], hypothesis));
        }
        let v = step.robot[2];
        let w = &p.rollout.weights;
        let values = match sc.lanes {
            2 => cost_field::<2>(sc, w, v, &others, &xs, &ys),
            3 => cost_field::<3>(sc, w, v, &others, &xs, &ys),
            4 => cost_field::<4>(sc, w, v, &others, &xs, &ys),
            l => Err(format!("{l} lanes cannot be drawn")),
        }
        .map_err(|problem| PlotError::BadPanel {
            title: p.title.clone(),
            problem,
        })?;
        let scale = Scale::new(&values);
        Ok(Heat {
            nx,
            ny,
            values,
            scale,
            outcome,
            t,
            v,
            others: shown,
        })
    }

    fn panel_width(&self, p: &PanelData<'_>) -> f64 {
        self.series_left(p) + SERIES_W + SERIES_RIGHT
    }

    /// The left edge of a panel's charts over time, from the panel's left edge.
    fn series_left(&self, p: &PanelData<'_>) -> f64 {
        let n = p.rollout.outcomes.len() as f64;
        n * (AXIS_LEFT + self.plot_w + GAP_SUB)
            + AXIS_LEFT
            + self.plot_w
            + BAR_GAP
            + BAR_W
            + BAR_LABELS
            + SERIES_GAP
            + SERIES_LEFT
    }

    /// The height of one panel's row.
    const fn row_height() -> f64 {
        PANEL_TITLE_H + SUB_TITLE_H + PLOT_H + AXIS_BOTTOM
    }

    /// The top of panel `i`'s row.
    fn row_top(i: usize) -> f64 {
        MARGIN + HEADER_H + i as f64 * (Self::row_height() + PANEL_GAP)
    }

    /// The top of the footer (legend and caption).
    fn footer_top(&self) -> f64 {
        Self::row_top(self.panels.len()) - PANEL_GAP + 8.0
    }

    /// Whether any outcome of any panel has a step in collision.
    fn collides(&self) -> bool {
        self.panels.iter().any(|p| {
            p.rollout
                .outcomes
                .iter()
                .any(|o| !collisions(self.scenario, o).is_empty())
        })
    }

    /// The footer's legend, wrapped into lines of at most `width` natural pixels.
    fn legend_lines(&self, width: f64) -> Vec<Vec<LegendItem>> {
        let mut items = vec![
            LegendItem::Robot("robot, one marker per step (light to dark: early to late)".into()),
            LegendItem::Car(
                "other car (likewise); boxes: where each car is at the last step".into(),
            ),
        ];
        if let Some(r) = self.hypotheses() {
            items.push(LegendItem::Hypothesis(format!(
                "a hypothesis of the other car before the reveal at t = {r}"
            )));
        }
        if self.collides() {
            items.push(LegendItem::Collision(format!(
                "collision (bump above {}): ringed on the maps, shaded over time",
                num(f64::from(COLLIDES))
            )));
        }
        let outcomes = &self.panels[0].rollout.outcomes;
        if outcomes.len() > 1 {
            for (k, o) in outcomes.iter().enumerate() {
                items.push(LegendItem::Line(
                    OUTCOME_LINES[k % OUTCOME_LINES.len()],
                    format!("over time: outcome {}", o.name),
                ));
            }
        } else {
            items.push(LegendItem::Line(
                OUTCOME_LINES[0],
                "over time: the robot".into(),
            ));
        }
        let mut lines: Vec<Vec<LegendItem>> = Vec::new();
        let mut used = 0.0;
        for item in items {
            let w = item.width();
            match lines.last_mut() {
                Some(line) if used + w <= width => line.push(item),
                _ => {
                    lines.push(vec![item]);
                    used = 0.0;
                }
            }
            used += w;
        }
        lines
    }

    fn natural_size(&self) -> (u32, u32) {
        (self.width.ceil() as u32, self.height.ceil() as u32)
    }

    fn hypotheses(&self) -> Option<usize> {
        self.agents.iter().find_map(|a| a.reveal)
    }

    fn caption_text(&self) -> String {
        let mut s = format!(
            "Road seen from above, forward (py) is up; across (px) is drawn {}x stretched. \
             Lanes are {} wide; dashed: lane lines, solid: road edges. One marker per step \
             (dt = {}): close markers mean slow driving.",
            num(self.stretch),
            num(self.scenario.model.lane_width),
            num(self.scenario.model.dt)
        );
        if let Some(r) = self.hypotheses() {
            s.push_str(&format!(
                " Hollow grey markers, dashed: the other car's hypotheses, both in the world \
                 until the reveal at the start of step {r}; then only the real one (black)."
            ));
        }
        if self.wind {
            s.push_str(
                " Blue arrow: the wind across the road (its mean over the rollout; it moves \
                 the robot by wind \u{b7} dt each step, and the planner does not know it).",
            );
        }
        s.push_str(
            " Heatmaps: the cost w\u{b7}\u{3c6} the planner minimized, with the panel's weights \
             (normalized), over the road with the robot at its speed v and heading \
             \u{3c0}/2 and the other cars where they are at the step of the closest approach \
             (black dots; orange: the robot there, white dashes: the plan it chose then, \
             line: its path). The colour scale is logarithmic above the minimum (see the \
             bars). Right: the robot's speed, controls and true stage cost over time, on \
             the same scales in every panel.",
        );
        s
    }

    fn render<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        area.fill(&WHITE).map_err(draw_err)?;
        let (w, h) = area.dim_in_pixel();
        let k = (f64::from(w) / self.width).min(f64::from(h) / self.height);
        let pen = Pen {
            area,
            k,
            ox: (f64::from(w) - self.width * k) / 2.0,
            oy: (f64::from(h) - self.height * k) / 2.0,
        };
        self.header(&pen)?;
        for (i, p) in self.panels.iter().enumerate() {
            let top = Self::row_top(i);
            if i > 0 {
                let sep = top - PANEL_GAP / 2.0;
                pen.line(
                    &[(MARGIN, sep), (self.width - MARGIN, sep)],
                    RGBColor(200, 200, 200),
                    1.0,
                )?;
            }
            self.panel(&pen, p, MARGIN, top)?;
        }
        self.footer(&pen)
    }

    fn header<DB: DrawingBackend>(&self, pen: &Pen<'_, DB>) -> Result<(), PlotError> {
        let sc = self.scenario;
        pen.text(
            &format!("Scenario `{}`", sc.name),
            (MARGIN, MARGIN),
            Txt::new(26.0).bold(),
        )?;
        let start = self.panels[0].rollout.start;
        let mut line = format!("{} lanes, T = {} steps", sc.lanes, sc.steps);
        if self.panels.iter().all(|p| p.rollout.start == start) {
            line.push_str(&format!(
                ", start [px, py, v] = [{}, {}, {}]",
                num(f64::from(start[0])),
                num(f64::from(start[1])),
                num(f64::from(start[2])),
            ));
        } else {
            line.push_str(", the panels start from different states");
        }
        if self.wind {
            let w = sc.wind();
            line.push_str(&format!(
                ", wind N({}, {}) across the road",
                num(w.mean),
                num(w.std)
            ));
        }
        if !sc.description.is_empty() {
            line = format!("{}  -  {line}", sc.description);
        }
        pen.text(
            &line,
            (MARGIN, MARGIN + 38.0),
            Txt::new(LABEL).colour(SUBTLE),
        )
    }

    fn panel<DB: DrawingBackend>(
        &self,
        pen: &Pen<'_, DB>,
        p: &PanelData<'_>,
        left: f64,
        top: f64,
    ) -> Result<(), PlotError> {
        let r = p.rollout;
        pen.text(
            &format!(
                "{}  \u{2014}  true cost of the rollout {}",
                p.title,
                num(r.true_cost)
            ),
            (left, top),
            Txt::new(22.0).bold(),
        )?;
        let weights: Vec<String> = r
            .feature_names
            .iter()
            .zip(&r.weights)
            .map(|(n, w)| format!("{n} {}", num(f64::from(*w))))
            .collect();
        pen.text(
            &format!("weights (normalized): {}", weights.join(", ")),
            (left, top + 32.0),
            Txt::new(NOTE).colour(SUBTLE),
        )?;
        let plot_top = top + PANEL_TITLE_H + SUB_TITLE_H;
        let frame_at = |x: f64| Frame {
            left: x + AXIS_LEFT,
            top: plot_top,
            w: self.plot_w,
            h: PLOT_H,
            xr: self.xr,
            yr: self.yr,
        };
        let mut x = left;
        for o in &r.outcomes {
            let frame = frame_at(x);
            let (l1, l2) = outcome_titles(r, o);
            pen.text(
                &l1,
                (frame.left, top + PANEL_TITLE_H),
                Txt::new(LABEL).bold(),
            )?;
            pen.text(
                &l2,
                (frame.left, top + PANEL_TITLE_H + 25.0),
                Txt::new(NOTE).colour(SUBTLE),
            )?;
            self.road(pen, &frame, false)?;
            self.cars(pen, &frame, o)?;
            self.robot(pen, &frame, &o.steps)?;
            self.collision_rings(pen, &frame, o)?;
            if let Some(wind) = p.wind {
                wind_arrow(pen, &frame, wind, o.steps.len())?;
            }
            self.axes(pen, &frame)?;
            x += AXIS_LEFT + self.plot_w + GAP_SUB;
        }
        let frame = frame_at(x);
        let heat = &p.heat;
        let at_outcome = &r.outcomes[heat.outcome];
        let step = &at_outcome.steps[heat.t];
        pen.text(
            "cost of these weights",
            (frame.left, top + PANEL_TITLE_H),
            Txt::new(LABEL).bold(),
        )?;
        let which = if r.outcomes.len() > 1 {
            format!(" ({})", at_outcome.name)
        } else {
            String::new()
        };
        pen.text(
            &format!(
                "at t = {}{which}, the closest approach; v = {}",
                step.t,
                num(f64::from(heat.v))
            ),
            (frame.left, top + PANEL_TITLE_H + 25.0),
            Txt::new(NOTE).colour(SUBTLE),
        )?;
        self.heatmap(pen, &frame, heat)?;
        self.road(pen, &frame, true)?;
        let path: Vec<(f64, f64)> = at_outcome
            .steps
            .iter()
            .map(|s| frame.at(f64::from(s.robot[0]), f64::from(s.robot[1])))
            .collect();
        pen.line(&path, ROBOT_LINE, 1.5)?;
        let here = frame.at(f64::from(step.robot[0]), f64::from(step.robot[1]));
        let plan: Vec<(f64, f64)> = std::iter::once(here)
            .chain(
                step.predicted
                    .iter()
                    .map(|x| frame.at(f64::from(x[0]), f64::from(x[1]))),
            )
            .collect();
        if plan.len() > 1 {
            pen.dashed(&plan, WHITE, 2.0, 5.0)?;
        }
        for (c, hypothesis) in &heat.others {
            let at = frame.at(f64::from(c[0]), f64::from(c[1]));
            pen.dot(at, MARKER_R + 1.5, WHITE)?;
            if *hypothesis {
                pen.ring(at, MARKER_R, HYPOTHESIS, 1.5)?;
            } else {
                pen.dot(at, MARKER_R, CAR)?;
            }
        }
        pen.dot(here, MARKER_R + 1.5, WHITE)?;
        pen.dot(here, MARKER_R, ROBOT_LINE)?;
        self.axes(pen, &frame)?;
        self.colour_bar(pen, &frame, &heat.scale)?;
        self.series(pen, p, left + self.series_left(p), plot_top)
    }

    /// A red ring around the robot's marker at every step in collision, and the steps
    /// beside the first.
    fn collision_rings<DB: DrawingBackend>(
        &self,
        pen: &Pen<'_, DB>,
        f: &Frame,
        o: &Outcome,
    ) -> Result<(), PlotError> {
        let hits = collisions(self.scenario, o);
        for t in &hits {
            if let Some(s) = o.steps.iter().find(|s| s.t == *t) {
                let at = f.at(f64::from(s.robot[0]), f64::from(s.robot[1]));
                pen.ring(at, MARKER_R + 3.5, COLLISION, 2.5)?;
            }
        }
        if let (Some(first), Some(last)) = (hits.first(), hits.last()) {
            if let Some(s) = o.steps.iter().find(|s| s.t == *first) {
                let at = f.at(f64::from(s.robot[0]), f64::from(s.robot[1]));
                let when = if first == last {
                    format!("collision t={first}")
                } else {
                    format!("collision t={first}-{last}")
                };
                pen.text(
                    &when,
                    (at.0 + 12.0, at.1 + 12.0),
                    Txt::new(TICK)
                        .at(HPos::Left, VPos::Center)
                        .colour(COLLISION),
                )?;
            }
        }
        Ok(())
    }

    /// The charts over time of one panel, stacked, in the box at `(left, top)`
    /// [`SERIES_W`] wide and [`PLOT_H`] high: one line per outcome, the steps in
    /// collision shaded, the time axis labelled under the last chart.
    fn series<DB: DrawingBackend>(
        &self,
        pen: &Pen<'_, DB>,
        p: &PanelData<'_>,
        left: f64,
        top: f64,
    ) -> Result<(), PlotError> {
        let n = self.strips.len();
        let h = (PLOT_H - n as f64 * STRIP_TITLE - (n - 1) as f64 * STRIP_GAP) / n as f64;
        let t_max = self.t_max as f64;
        let xr = (-0.5, t_max + 0.5);
        let time_ticks = crate::chart::ticks(0.0, t_max, 8, true);
        for (k, strip) in self.strips.iter().enumerate() {
            let y = top + k as f64 * (STRIP_TITLE + h + STRIP_GAP) + STRIP_TITLE;
            let f = Frame {
                left,
                top: y,
                w: SERIES_W,
                h,
                xr,
                yr: strip.range,
            };
            pen.text(
                &strip.title,
                (left, y - 4.0),
                Txt::new(NOTE).bold().at(HPos::Left, VPos::Bottom),
            )?;
            for o in &p.rollout.outcomes {
                for t in collisions(self.scenario, o) {
                    let t = t as f64;
                    let a = f.at(t - 0.5, strip.range.1);
                    let b = f.at(t + 0.5, strip.range.0);
                    pen.band(a, b, COLLISION, 0.25)?;
                }
            }
            let (lo, hi) = strip.range;
            if lo < 0.0 && hi > 0.0 {
                pen.line(
                    &[f.at(xr.0, 0.0), f.at(xr.1, 0.0)],
                    RGBColor(200, 200, 200),
                    1.0,
                )?;
            }
            for (j, o) in p.rollout.outcomes.iter().enumerate() {
                let pts: Vec<(f64, f64)> = o
                    .steps
                    .iter()
                    .filter_map(|s| strip.quantity.at(s, p.wind).map(|v| f.at(s.t as f64, v)))
                    .collect();
                let colour = OUTCOME_LINES[j % OUTCOME_LINES.len()];
                pen.line(&pts, colour, 2.0)?;
            }
            pen.outline(f.at(xr.0, hi), f.at(xr.1, lo), SUBTLE, 1.0)?;
            let tick = Txt::new(TICK).colour(SUBTLE);
            for v in crate::chart::ticks_at_least(lo, hi, 4, 2) {
                let (px, py) = f.at(xr.0, v);
                pen.line(&[(px - 4.0, py), (px, py)], SUBTLE, 1.0)?;
                pen.text(
                    &crate::chart::tick_label(v),
                    (px - 6.0, py),
                    tick.at(HPos::Right, VPos::Center),
                )?;
            }
            for t in &time_ticks {
                let (px, py) = f.at(*t, lo);
                pen.line(&[(px, py), (px, py + 4.0)], SUBTLE, 1.0)?;
                if k + 1 == n {
                    pen.text(
                        &crate::chart::tick_label(*t),
                        (px, py + 6.0),
                        tick.at(HPos::Center, VPos::Top),
                    )?;
                }
            }
        }
        pen.text(
            "t (steps)",
            (left + SERIES_W / 2.0, top + PLOT_H + 30.0),
            Txt::new(LABEL).at(HPos::Center, VPos::Top),
        )
    }

    /// The road: off-road, road surface (not on heatmaps), lane lines, edges.
    fn road<DB: DrawingBackend>(
        &self,
        pen: &Pen<'_, DB>,
        f: &Frame,
        over_heatmap: bool,
    ) -> Result<(), PlotError> {
        let lanes = self.scenario.lanes;
        let width = self.scenario.model.lane_width;
        let edge = width / 2.0 * lanes as f64;
        let (y0, y1) = self.yr;
        if !over_heatmap {
            pen.rect(f.at(f.xr.0, y1), f.at(f.xr.1, y0), OFF_ROAD)?;
            pen.rect(f.at(-edge, y1), f.at(edge, y0), ROAD)?;
        }
        let (line, edge_colour) = if over_heatmap {
            (RGBColor(235, 235, 235), RGBColor(250, 250, 250))
        } else {
            (WHITE, ROAD_EDGE)
        };
        for i in 1..lanes {
            let x = -edge + width * i as f64;
            pen.dashed(&[f.at(x, y0), f.at(x, y1)], line, 2.0, 12.0)?;
        }
        for x in [-edge, edge] {
            pen.line(&[f.at(x, y0), f.at(x, y1)], edge_colour, 2.0)?;
        }
        Ok(())
    }

    fn cars<DB: DrawingBackend>(
        &self,
        pen: &Pen<'_, DB>,
        f: &Frame,
        o: &Outcome,
    ) -> Result<(), PlotError> {
        for (j, a) in self.agents.iter().enumerate() {
            let track = agent_track(o, j, a);
            for w in track.windows(2) {
                let (p, q) = (&w[0], &w[1]);
                if q.0 != p.0 + 1 {
                    continue;
                }
                let seg = [
                    f.at(f64::from(p.1[0]), f64::from(p.1[1])),
                    f.at(f64::from(q.1[0]), f64::from(q.1[1])),
                ];
                if p.2 || q.2 {
                    pen.dashed(&seg, HYPOTHESIS, 1.5, 4.0)?;
                } else {
                    pen.line(&seg, CAR, 2.0)?;
                }
            }
            let n = o.steps.len().max(2) - 1;
            for (t, c, hyp) in &track {
                let at = f.at(f64::from(c[0]), f64::from(c[1]));
                if *hyp {
                    pen.dot(at, MARKER_R, WHITE)?;
                    pen.ring(at, MARKER_R, HYPOTHESIS, 1.5)?;
                } else {
                    let colour = lerp_colour(CAR_EARLY, CAR, *t as f64 / n as f64);
                    pen.dot(at, MARKER_R, colour)?;
                    pen.ring(at, MARKER_R, CAR, 1.0)?;
                }
            }
            if let Some((t, c, _)) = track.last() {
                let real = a.reveal.is_none_or(|r| *t >= r);
                if real {
                    body(pen, f, c, CAR)?;
                }
                let label = if real {
                    a.label.clone()
                } else {
                    format!("{} (not real)", a.label)
                };
                let x = f64::from(c[0]) + if real { BODY.0 } else { 0.0 };
                let at = f.at(x, f64::from(c[1]));
                pen.text(
                    &label,
                    (at.0 + 7.0, at.1),
                    Txt::new(TICK).at(HPos::Left, VPos::Center).colour(SUBTLE),
                )?;
            }
        }
        Ok(())
    }

    fn robot<DB: DrawingBackend>(
        &self,
        pen: &Pen<'_, DB>,
        f: &Frame,
        steps: &[Step],
    ) -> Result<(), PlotError> {
        let pts: Vec<(f64, f64)> = steps
            .iter()
            .map(|s| f.at(f64::from(s.robot[0]), f64::from(s.robot[1])))
            .collect();
        pen.line(&pts, ROBOT_LINE, 2.0)?;
        let n = steps.len().max(2) - 1;
        for (i, at) in pts.iter().enumerate() {
            let c = lerp_colour(ROBOT_EARLY, ROBOT_LATE, i as f64 / n as f64);
            pen.dot(*at, MARKER_R, c)?;
            pen.ring(*at, MARKER_R, ROBOT_OUTLINE, 1.0)?;
        }
        if let Some(last) = steps.last() {
            body(pen, f, &last.robot, ROBOT_LATE)?;
        }
        let label = Txt::new(TICK)
            .at(HPos::Right, VPos::Center)
            .colour(ROBOT_OUTLINE);
        if let (Some(first), Some(last)) = (steps.first(), steps.last()) {
            let a = pts[0];
            pen.text(&format!("t={}", first.t), (a.0 - 8.0, a.1), label)?;
            if steps.len() > 1 {
                let b = f.at(f64::from(last.robot[0]) - BODY.0, f64::from(last.robot[1]));
                pen.text(&format!("t={}", last.t), (b.0 - 6.0, b.1), label)?;
            }
        }
        Ok(())
    }

    fn axes<DB: DrawingBackend>(&self, pen: &Pen<'_, DB>, f: &Frame) -> Result<(), PlotError> {
        let (x0, x1) = f.xr;
        let (y0, y1) = f.yr;
        pen.outline(f.at(x0, y1), f.at(x1, y0), SUBTLE, 1.0)?;
        let tick = Txt::new(TICK).colour(SUBTLE);
        let mut i = (x0 / 0.1).ceil() as i64;
        while (i as f64) * 0.1 <= x1 + 1e-9 {
            let x = i as f64 * 0.1;
            let (px, py) = f.at(x, y0);
            pen.line(&[(px, py), (px, py + 4.0)], SUBTLE, 1.0)?;
            pen.text(
                &crate::chart::tick_label(x),
                (px, py + 6.0),
                tick.at(HPos::Center, VPos::Top),
            )?;
            i += 1;
        }
        let step = if y1 - y0 > 2.5 { 0.5 } else { 0.2 };
        let mut j = (y0 / step).ceil() as i64;
        while (j as f64) * step <= y1 + 1e-9 {
            let y = j as f64 * step;
            let (px, py) = f.at(x0, y);
            pen.line(&[(px - 4.0, py), (px, py)], SUBTLE, 1.0)?;
            pen.text(
                &crate::chart::tick_label(y),
                (px - 6.0, py),
                tick.at(HPos::Right, VPos::Center),
            )?;
            j += 1;
        }
        let label = Txt::new(LABEL).colour(TEXT);
        pen.text(
            "px (across)",
            (f.left + f.w / 2.0, f.top + f.h + 30.0),
            label.at(HPos::Center, VPos::Top),
        )?;
        pen.text(
            "py (forward)",
            (f.left - 62.0, f.top + f.h / 2.0),
            label.at(HPos::Center, VPos::Top).rotated(),
        )
    }

    fn heatmap<DB: DrawingBackend>(
        &self,
        pen: &Pen<'_, DB>,
        f: &Frame,
        heat: &Heat,
    ) -> Result<(), PlotError> {
        let cx = |i: usize| f.left + i as f64 / heat.nx as f64 * f.w;
        let cy = |j: usize| f.top + j as f64 / heat.ny as f64 * f.h;
        let levels: Vec<usize> = heat.values.iter().map(|c| heat.scale.level(*c)).collect();
        let row = |j: usize| &levels[j * heat.nx..(j + 1) * heat.nx];
        // Runs of equal colour along a row; rows equal to the one above share its
        // rectangles (keeps the SVG small).
        let mut j = 0;
        while j < heat.ny {
            let mut j_end = j + 1;
            while j_end < heat.ny && row(j_end) == row(j) {
                j_end += 1;
            }
            let r = row(j);
            let mut i = 0;
            while i < heat.nx {
                let mut end = i + 1;
                while end < heat.nx && r[end] == r[i] {
                    end += 1;
                }
                pen.rect((cx(i), cy(j)), (cx(end), cy(j_end)), level_colour(r[i]))?;
                i = end;
            }
            j = j_end;
        }
        Ok(())
    }

    fn colour_bar<DB: DrawingBackend>(
        &self,
        pen: &Pen<'_, DB>,
        f: &Frame,
        scale: &Scale,
    ) -> Result<(), PlotError> {
        let left = f.left + f.w + BAR_GAP;
        let right = left + BAR_W;
        let band = f.h / LEVELS as f64;
        for l in 0..LEVELS {
            let bottom = f.top + f.h - l as f64 * band;
            pen.rect((left, bottom - band), (right, bottom), level_colour(l))?;
        }
        pen.outline((left, f.top), (right, f.top + f.h), SUBTLE, 1.0)?;
        let tick = Txt::new(TICK).colour(SUBTLE).at(HPos::Left, VPos::Center);
        for q in 0..=5 {
            let frac = q as f64 / 5.0;
            let y = f.top + f.h * (1.0 - frac);
            pen.line(&[(right, y), (right + 4.0, y)], SUBTLE, 1.0)?;
            pen.text(&num(scale.value(frac)), (right + 6.0, y), tick)?;
        }
        Ok(())
    }

    fn footer<DB: DrawingBackend>(&self, pen: &Pen<'_, DB>) -> Result<(), PlotError> {
        let mut y = self.footer_top() + LINE_H / 2.0;
        let text = Txt::new(LABEL).at(HPos::Left, VPos::Center);
        for line in &self.legend {
            let mut x = MARGIN + 16.0;
            for item in line {
                match item {
                    LegendItem::Robot(_) => {
                        pen.dot((x, y), MARKER_R, lerp_colour(ROBOT_EARLY, ROBOT_LATE, 0.5))?;
                        pen.ring((x, y), MARKER_R, ROBOT_OUTLINE, 1.0)?;
                    }
                    LegendItem::Car(_) => {
                        pen.dot((x, y), MARKER_R, lerp_colour(CAR_EARLY, CAR, 0.5))?;
                        pen.ring((x, y), MARKER_R, CAR, 1.0)?;
                    }
                    LegendItem::Hypothesis(_) => {
                        pen.dashed(&[(x - 12.0, y), (x + 12.0, y)], HYPOTHESIS, 1.5, 4.0)?;
                        pen.dot((x, y), MARKER_R, WHITE)?;
                        pen.ring((x, y), MARKER_R, HYPOTHESIS, 1.5)?;
                    }
                    LegendItem::Collision(_) => {
                        pen.band((x - 12.0, y - 7.0), (x + 12.0, y + 7.0), COLLISION, 0.25)?;
                        pen.ring((x, y), MARKER_R + 3.5, COLLISION, 2.5)?;
                    }
                    LegendItem::Line(c, _) => {
                        pen.line(&[(x - 12.0, y), (x + 12.0, y)], *c, 2.0)?;
                    }
                }
                pen.text(item.text(), (x + 18.0, y), text)?;
                x += item.width();
            }
            y += LINE_H;
        }
        for line in &self.caption {
            pen.text(line, (MARGIN, y), text.colour(SUBTLE))?;
            y += LINE_H;
        }
        Ok(())
    }
}

/// The wind as an arrow in the free band at the top of a map (see `Figure::new`): its
/// direction and length from the mean over the rollout's `steps` steps, labelled with
/// that mean and the largest gust.
fn wind_arrow<DB: DrawingBackend>(
    pen: &Pen<'_, DB>,
    f: &Frame,
    wind: &[f32],
    steps: usize,
) -> Result<(), PlotError> {
    let w = &wind[..steps.min(wind.len())];
    if w.is_empty() {
        return Ok(());
    }
    let mean = w.iter().map(|x| f64::from(*x)).sum::<f64>() / w.len() as f64;
    let gust = w.iter().map(|x| f64::from(x.abs())).fold(0.0, f64::max);
    // 0.3 across the road (twice the paper-like mean) is 40 % of the map's width.
    let len = (mean.abs() / 0.3 * 0.4 * f.w).clamp(14.0, 0.45 * f.w);
    let dir = if mean < 0.0 { -1.0 } else { 1.0 };
    let (cx, y) = (f.left + f.w / 2.0, f.top + 20.0);
    let (a, b) = ((cx - dir * len / 2.0, y), (cx + dir * len / 2.0, y));
    pen.line(&[a, b], WIND, 3.0)?;
    pen.line(
        &[(b.0 - dir * 9.0, y - 6.0), b, (b.0 - dir * 9.0, y + 6.0)],
        WIND,
        3.0,
    )?;
    let label = format!("wind {} (mean; gusts to {})", num(mean), num(gust));
    let half = text_width(&label, TICK) / 2.0 + 4.0;
    pen.band((cx - half, y + 8.0), (cx + half, y + 30.0), WHITE, 0.8)?;
    pen.text(
        &label,
        (cx, y + 10.0),
        Txt::new(TICK).at(HPos::Center, VPos::Top).colour(WIND),
    )
}

/// Half the width and half the length of a car's outline.
const BODY: (f64, f64) = (0.02, 0.05);

/// The outline of a car at its last step.
fn body<DB: DrawingBackend>(
    pen: &Pen<'_, DB>,
    f: &Frame,
    c: &[f32; 4],
    colour: RGBColor,
) -> Result<(), PlotError> {
    let (x, y) = (f64::from(c[0]), f64::from(c[1]));
    let a = f.at(x - BODY.0, y + BODY.1);
    let b = f.at(x + BODY.0, y - BODY.1);
    pen.outline(a, b, colour, 2.0)
}

/// The two title lines of an outcome's road picture.
fn outcome_titles(r: &Rollout, o: &Outcome) -> (String, String) {
    let l1 = if r.outcomes.len() > 1 {
        format!(
            "outcome {} (p = {}): cost {}",
            o.name,
            num(o.probability),
            num(o.true_cost)
        )
    } else {
        format!("the rollout: cost {}", num(o.true_cost))
    };
    let (first, last) = match (o.steps.first(), o.steps.last()) {
        (Some(a), Some(b)) => (a.robot, b.robot),
        _ => ([0.0; 4], [0.0; 4]),
    };
    let t = o.steps.last().map(|s| s.t).unwrap_or(0);
    let l2 = format!(
        "v {} \u{2192} {}, px {} \u{2192} {}, t = 0 \u{2192} {t}",
        num(f64::from(first[2])),
        num(f64::from(last[2])),
        num(f64::from(first[0])),
        num(f64::from(last[0])),
    );
    (l1, l2)
}
