//! Pictures of rollouts, like the paper's figures: the road seen from above with the
//! robot's and the other cars' paths, and beside it a heatmap of the cost the planner
//! optimized.
//!
//! [`draw`] writes SVG (a path ending in `.svg`; its text needs no font) or PNG
//! (`.png`; its text is rasterized from a TrueType font found on the system, see
//! [`FONT_PATHS`] and [`FONT_ENV`]). The same input gives the same bytes.
//!
//! One figure holds one or more [`Panel`]s side by side (for example MPC on the true
//! cost and on a surrogate), all drawn to the same scale. A panel has one road picture
//! per outcome of the rollout (scenario 3 has two: the human is hypothesis `A` or `B`)
//! and one heatmap of the panel's cost over the road, with a colour bar.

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
    /// The name of the weights (`"true cost"`, `"paper surrogate"`, ...); the panel's
    /// title states it together with the rollout's true cost.
    pub title: String,
    /// The rollout, recorded (`Run::record`), of the figure's scenario.
    pub rollout: &'a Rollout,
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

// Layout, in natural pixels (scaled by `Pen::k`).
const MARGIN: f64 = 18.0;
const HEADER_H: f64 = 50.0;
const PANEL_TITLE_H: f64 = 48.0;
const SUB_TITLE_H: f64 = 40.0;
const AXIS_LEFT: f64 = 50.0;
const AXIS_BOTTOM: f64 = 40.0;
const GAP_SUB: f64 = 16.0;
const BAR_GAP: f64 = 10.0;
const BAR_W: f64 = 16.0;
const BAR_LABELS: f64 = 56.0;
const PANEL_GAP: f64 = 34.0;
const PLOT_H: f64 = 640.0;
const MIN_PLOT_W: f64 = 250.0;
const LINE_H: f64 = 19.0;
const CELL: f64 = 5.0;
const LEVELS: usize = 40;
const MARKER_R: f64 = 4.5;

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

/// A number with about three significant digits, `0` without a sign.
fn num(v: f64) -> String {
    if v.abs() < 5e-13 {
        return "0".into();
    }
    let digits = (2 - v.abs().log10().floor() as i32).clamp(0, 6) as usize;
    let s = format!("{v:.digits$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_owned()
    } else {
        s
    }
}

/// A tick label: `v` with `decimals` decimals, `0` without a sign.
fn tick(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    if s.trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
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

/// A heatmap: cost values on a grid, row 0 at the top (largest `py`).
struct Heat {
    nx: usize,
    ny: usize,
    values: Vec<f64>,
    scale: Scale,
    v: f32,
    others: Vec<[f32; 2]>,
}

/// A panel, checked, with its heatmap computed.
struct PanelData<'a> {
    title: String,
    rollout: &'a Rollout,
    heat: Heat,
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
        let mut font = FontDesc::new(FontFamily::Name(FAMILY), t.size * self.k, style);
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
    let per_line = ((width / (0.55 * size)) as usize).max(10);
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
    width: f64,
    caption: Vec<String>,
    height: f64,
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
        let yr = (y0 - 0.15, y1 + 0.15);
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
                heat,
            });
        }
        let mut fig = Figure {
            scenario,
            agents,
            panels: data,
            xr,
            yr,
            plot_w,
            stretch,
            width: 0.0,
            caption: Vec::new(),
            height: 0.0,
        };
        let panel_widths: f64 = fig.panels.iter().map(|p| fig.panel_width(p)).sum();
        fig.width = 2.0 * MARGIN + panel_widths + PANEL_GAP * (fig.panels.len() - 1) as f64;
        fig.caption = wrap(&fig.caption_text(), 13.0, fig.width - 2.0 * MARGIN);
        fig.height = MARGIN
            + HEADER_H
            + PANEL_TITLE_H
            + SUB_TITLE_H
            + PLOT_H
            + AXIS_BOTTOM
            + 12.0
            + LINE_H * (1 + fig.caption.len()) as f64
            + MARGIN;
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
        let first = &p.rollout.outcomes[0].steps[0];
        let mut others = Vec::new();
        let mut shown = Vec::new();
        for (c, a) in first.others.iter().zip(&agents) {
            if *c == REMOVED {
                continue;
            }
            others.push(AgentPosition {
                px: c[0],
                py: c[1],
                p: a.probability as f32,
            });
            shown.push([c[0], c[1]]);
        }
        let v = p.rollout.start[2];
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
            v,
            others: shown,
        })
    }

    fn panel_width(&self, p: &PanelData<'_>) -> f64 {
        let n = p.rollout.outcomes.len() as f64;
        n * (AXIS_LEFT + self.plot_w + GAP_SUB)
            + AXIS_LEFT
            + self.plot_w
            + BAR_GAP
            + BAR_W
            + BAR_LABELS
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
        s.push_str(
            " Heatmaps: the cost w\u{b7}\u{3c6} the planner minimized, with the panel's weights \
             (normalized), over the road with the robot at its start speed v and heading \
             \u{3c0}/2 and the other cars at their t = 0 positions (black dots; orange: the \
             robot's start, line: its path). The colour scale is logarithmic above the \
             minimum (see the bars).",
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
        let mut x = MARGIN;
        for (i, p) in self.panels.iter().enumerate() {
            if i > 0 {
                let sep = x - PANEL_GAP / 2.0;
                let top = MARGIN + HEADER_H;
                let bottom = top + PANEL_TITLE_H + SUB_TITLE_H + PLOT_H + AXIS_BOTTOM;
                pen.line(&[(sep, top), (sep, bottom)], RGBColor(200, 200, 200), 1.0)?;
            }
            self.panel(&pen, p, x)?;
            x += self.panel_width(p) + PANEL_GAP;
        }
        self.footer(&pen)
    }

    fn header<DB: DrawingBackend>(&self, pen: &Pen<'_, DB>) -> Result<(), PlotError> {
        let sc = self.scenario;
        pen.text(
            &format!("Scenario `{}`", sc.name),
            (MARGIN, MARGIN),
            Txt::new(20.0).bold(),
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
        if !sc.description.is_empty() {
            line = format!("{}  -  {line}", sc.description);
        }
        pen.text(
            &line,
            (MARGIN, MARGIN + 26.0),
            Txt::new(14.0).colour(SUBTLE),
        )
    }

    fn panel<DB: DrawingBackend>(
        &self,
        pen: &Pen<'_, DB>,
        p: &PanelData<'_>,
        left: f64,
    ) -> Result<(), PlotError> {
        let top = MARGIN + HEADER_H;
        let r = p.rollout;
        pen.text(
            &format!(
                "{}  \u{2014}  true cost of the rollout {}",
                p.title,
                num(r.true_cost)
            ),
            (left, top),
            Txt::new(18.0).bold(),
        )?;
        let weights: Vec<String> = r
            .feature_names
            .iter()
            .zip(&r.weights)
            .map(|(n, w)| format!("{n} {}", num(f64::from(*w))))
            .collect();
        pen.text(
            &format!("weights (normalized): {}", weights.join(", ")),
            (left, top + 24.0),
            Txt::new(12.0).colour(SUBTLE),
        )?;
        let plot_top = top + PANEL_TITLE_H + SUB_TITLE_H;
        let mut x = left;
        for o in &r.outcomes {
            let frame = Frame {
                left: x + AXIS_LEFT,
                top: plot_top,
                w: self.plot_w,
                h: PLOT_H,
                xr: self.xr,
                yr: self.yr,
            };
            let (l1, l2) = outcome_titles(r, o);
            pen.text(
                &l1,
                (frame.left, top + PANEL_TITLE_H),
                Txt::new(14.0).bold(),
            )?;
            pen.text(
                &l2,
                (frame.left, top + PANEL_TITLE_H + 18.0),
                Txt::new(12.0).colour(SUBTLE),
            )?;
            self.road(pen, &frame, false)?;
            self.cars(pen, &frame, o)?;
            self.robot(pen, &frame, &o.steps)?;
            self.axes(pen, &frame)?;
            x += AXIS_LEFT + self.plot_w + GAP_SUB;
        }
        let frame = Frame {
            left: x + AXIS_LEFT,
            top: plot_top,
            w: self.plot_w,
            h: PLOT_H,
            xr: self.xr,
            yr: self.yr,
        };
        pen.text(
            "cost of these weights",
            (frame.left, top + PANEL_TITLE_H),
            Txt::new(14.0).bold(),
        )?;
        pen.text(
            &format!(
                "robot v = {}, heading \u{3c0}/2; cars at t = 0",
                num(f64::from(p.heat.v))
            ),
            (frame.left, top + PANEL_TITLE_H + 18.0),
            Txt::new(12.0).colour(SUBTLE),
        )?;
        self.heatmap(pen, &frame, &p.heat)?;
        self.road(pen, &frame, true)?;
        let start = r.start;
        let path: Vec<(f64, f64)> = r.outcomes[0]
            .steps
            .iter()
            .map(|s| frame.at(f64::from(s.robot[0]), f64::from(s.robot[1])))
            .collect();
        if r.outcomes.len() == 1 {
            pen.line(&path, ROBOT_LINE, 1.5)?;
        }
        for c in &p.heat.others {
            let at = frame.at(f64::from(c[0]), f64::from(c[1]));
            pen.dot(at, MARKER_R + 1.5, WHITE)?;
            pen.dot(at, MARKER_R, CAR)?;
        }
        let at = frame.at(f64::from(start[0]), f64::from(start[1]));
        pen.dot(at, MARKER_R + 1.5, WHITE)?;
        pen.dot(at, MARKER_R, ROBOT_LINE)?;
        self.axes(pen, &frame)?;
        self.colour_bar(pen, &frame, &p.heat.scale)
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
                    Txt::new(11.0).at(HPos::Left, VPos::Center).colour(SUBTLE),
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
        let label = Txt::new(11.0)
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
        let tick = Txt::new(11.0).colour(SUBTLE);
        let mut i = (x0 / 0.1).ceil() as i64;
        while (i as f64) * 0.1 <= x1 + 1e-9 {
            let x = i as f64 * 0.1;
            let (px, py) = f.at(x, y0);
            pen.line(&[(px, py), (px, py + 4.0)], SUBTLE, 1.0)?;
            pen.text(
                &self::tick(x, 1),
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
                &self::tick(y, 1),
                (px - 6.0, py),
                tick.at(HPos::Right, VPos::Center),
            )?;
            j += 1;
        }
        let label = Txt::new(12.0).colour(TEXT);
        pen.text(
            "px (across)",
            (f.left + f.w / 2.0, f.top + f.h + 22.0),
            label.at(HPos::Center, VPos::Top),
        )?;
        pen.text(
            "py (forward)",
            (f.left - 40.0, f.top + f.h / 2.0),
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
        let tick = Txt::new(11.0).colour(SUBTLE).at(HPos::Left, VPos::Center);
        for q in 0..=5 {
            let frac = q as f64 / 5.0;
            let y = f.top + f.h * (1.0 - frac);
            pen.line(&[(right, y), (right + 4.0, y)], SUBTLE, 1.0)?;
            pen.text(&num(scale.value(frac)), (right + 6.0, y), tick)?;
        }
        Ok(())
    }

    fn footer<DB: DrawingBackend>(&self, pen: &Pen<'_, DB>) -> Result<(), PlotError> {
        let mut y = MARGIN
            + HEADER_H
            + PANEL_TITLE_H
            + SUB_TITLE_H
            + PLOT_H
            + AXIS_BOTTOM
            + 12.0
            + LINE_H / 2.0;
        let text = Txt::new(13.0).at(HPos::Left, VPos::Center);
        let mut x = MARGIN + 6.0;
        // The legend: robot, other car, hypothesis.
        pen.dot((x, y), MARKER_R, lerp_colour(ROBOT_EARLY, ROBOT_LATE, 0.5))?;
        let robot = "robot, one marker per step (light to dark: early to late)";
        pen.text(robot, (x + 10.0, y), text)?;
        x += 10.0 + 7.2 * robot.len() as f64 + 24.0;
        pen.dot((x, y), MARKER_R, lerp_colour(CAR_EARLY, CAR, 0.5))?;
        let car = "other car (likewise); boxes: where each car is at the last step";
        pen.text(car, (x + 10.0, y), text)?;
        x += 10.0 + 7.2 * car.len() as f64 + 24.0;
        if let Some(r) = self.hypotheses() {
            pen.dashed(&[(x - 12.0, y), (x + 12.0, y)], HYPOTHESIS, 1.5, 4.0)?;
            pen.dot((x, y), MARKER_R, WHITE)?;
            pen.ring((x, y), MARKER_R, HYPOTHESIS, 1.5)?;
            let s = format!("a hypothesis of the other car before the reveal at t = {r}");
            pen.text(&s, (x + 16.0, y), text)?;
        }
        for line in &self.caption {
            y += LINE_H;
            pen.text(line, (MARGIN, y), text.colour(SUBTLE))?;
        }
        Ok(())
    }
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
        "v {} \u{2192} {}, px {} \u{2192} {} (t = 0 \u{2192} {t})",
        num(f64::from(first[2])),
        num(f64::from(last[2])),
        tick(f64::from(first[0]), 2),
        tick(f64::from(last[0]), 2),
    );
    (l1, l2)
}
