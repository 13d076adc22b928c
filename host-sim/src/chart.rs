//! Small helpers every picture of the workspace shares: text sizes that rasterize
//! cleanly, tick positions and labels (integer axes get integer labels), and a legend
//! drawn as a row of swatches outside the plotting area.
//!
//! host-sim's [`crate::car::plot`] and [`crate::series`] and the tuner's report plots use
//! them; a new plot should too, so that every picture reads the same way.
//!
//! **Why even font sizes.** plotters' `ab_glyph` text rasterizer places each glyph
//! with `(size / 2 + top) as i32`, where `top` is the glyph's (whole-pixel) top edge
//! relative to the baseline. `as i32` truncates toward zero, so with an odd size the
//! tall glyphs (digits, whose top is far above the baseline: a negative sum) move down
//! half a pixel and the short ones (`.`, `-`, `,`: a positive sum) move up: decimal
//! points and minus signs sat a pixel above the baseline. With an even size `size / 2`
//! is a whole number, the sum is exact and every glyph shares one baseline.
//! [`font_px`] rounds every size to an even number of pixels.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::register_font;
use std::fmt;
use std::sync::OnceLock;

/// The smallest text size to ask plotters for, at a picture's natural size (tick
/// labels, notes): an em of 12.9 pixels ([`em_px`]).
pub const MIN_TEXT_PX: f64 = 16.0;

/// The em (the CSS `font-size`) of text plotters draws at `size`: its SVG backend
/// writes `font-size = size / 1.24`, and its PNG text scales glyphs alike.
pub fn em_px(size: f64) -> f64 {
    size / 1.24
}

/// The font size (pixels) to ask plotters for: `size` rounded to an even whole number
/// of pixels (at least 2), so that PNG glyphs share a baseline (see the module docs).
pub fn font_px(size: f64) -> f64 {
    if !size.is_finite() {
        return MIN_TEXT_PX;
    }
    ((size / 2.0).round() * 2.0).max(2.0)
}

/// `(family, size)` for plotters' text APIs, at an even size ([`font_px`]).
pub fn font(size: f64) -> (&'static str, f64) {
    ("sans-serif", font_px(size))
}

/// A step of 1, 2 or 5 times a power of ten that cuts `lo..hi` into at most
/// `max_ticks` intervals (at least 1 for an empty or reversed range).
pub fn nice_step(lo: f64, hi: f64, max_ticks: usize) -> f64 {
    let span = hi - lo;
    if !(span.is_finite() && span > 0.0) {
        return 1.0;
    }
    let raw = span / max_ticks.max(1) as f64;
    let p = 10f64.powf(raw.log10().floor());
    for m in [1.0, 2.0, 5.0, 10.0] {
        if m * p >= raw * (1.0 - 1e-9) {
            return m * p;
        }
    }
    10.0 * p
}

/// The ticks in `lo..=hi` at multiples of [`nice_step`]; with `integer`, the step is a
/// whole number (at least 1), for axes that count things (steps, starts).
pub fn ticks(lo: f64, hi: f64, max_ticks: usize, integer: bool) -> Vec<f64> {
    let mut step = nice_step(lo, hi, max_ticks);
    if integer {
        step = step.round().max(1.0);
    }
    if !(lo.is_finite() && hi.is_finite()) || hi < lo {
        return Vec::new();
    }
    let first = (lo / step - 1e-9).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    (first..=last).map(|i| i as f64 * step).collect()
}

/// Ticks as [`ticks`] (not integer) for at most `max_ticks`, with more allowed until
/// there are at least `min_ticks` (short ranges get finer steps, not a lone tick).
pub fn ticks_at_least(lo: f64, hi: f64, max_ticks: usize, min_ticks: usize) -> Vec<f64> {
    let mut max = max_ticks.max(1);
    loop {
        let t = ticks(lo, hi, max, false);
        if t.len() >= min_ticks || max >= 4 * max_ticks.max(1) {
            return t;
        }
        max += 1;
    }
}

/// A tick's label: a whole number without a decimal point (`3`, not `3.0`), otherwise
/// the shortest of up to six decimals that shows it, and `0` without a sign.
pub fn tick_label(v: f64) -> String {
    if !v.is_finite() {
        return v.to_string();
    }
    if v.abs() < 1e-12 {
        return "0".into();
    }
    let r = v.round();
    if (v - r).abs() <= 1e-9 * v.abs().max(1.0) {
        return format!("{r:.0}");
    }
    for d in 1..=6 {
        let s = format!("{v:.d$}");
        if (s.parse::<f64>().unwrap_or(f64::NAN) - v).abs() <= 1e-9 * v.abs().max(1.0) {
            return s;
        }
    }
    format!("{v:.6}")
}

/// A label for a tick on an integer axis: the whole number, or nothing between whole
/// numbers (for plotters' `x_label_formatter`, which may ask for fractional keys).
pub fn integer_label(v: f64) -> String {
    let r = v.round();
    if (v - r).abs() < 1e-6 {
        tick_label(r)
    } else {
        String::new()
    }
}

/// How a legend entry is drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Swatch {
    /// A line of this colour and width.
    Line(RGBColor, u32),
    /// A dashed line of this colour and width.
    Dashed(RGBColor, u32),
    /// A filled box of this colour.
    Box(RGBColor),
    /// A filled box of this colour at this opacity (`0..=1`).
    Band(RGBColor, f64),
    /// A filled dot of this colour.
    Dot(RGBColor),
}

/// The width a legend [`legend_row`] draws, in pixels, when its text is `size` pixels
/// high: measured with the registered font when there is one, else estimated.
pub fn legend_width<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[(Swatch, String)],
    size: f64,
) -> i32 {
    let style = TextStyle::from(font(size).into_font());
    entries
        .iter()
        .map(|(_, label)| {
            let w = area
                .estimate_text_size(label, &style)
                .map(|(w, _)| w as i32)
                .unwrap_or((0.6 * font_px(size) * label.chars().count() as f64) as i32);
            entry_width(size) + w
        })
        .sum()
}

/// The space before each entry's text plus the gap after it.
fn entry_width(size: f64) -> i32 {
    (font_px(size) * 2.0 + font_px(size) * 2.5) as i32
}

/// Draws a legend as one row of entries (a swatch, then its label) starting at `at`
/// (the row's left end, vertically centred there), text `size` pixels high. Put it
/// outside the plotting area (above or below the charts) so that it never covers data.
/// Returns the x just after the last entry.
pub fn legend_row<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[(Swatch, String)],
    at: (i32, i32),
    size: f64,
) -> Result<i32, String> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let px = font_px(size);
    let sw = (px * 2.0) as i32;
    let half = (px / 2.0) as i32;
    let style = TextStyle::from(font(size).into_font()).color(&BLACK).pos(
        plotters::style::text_anchor::Pos::new(
            plotters::style::text_anchor::HPos::Left,
            plotters::style::text_anchor::VPos::Center,
        ),
    );
    let (mut x, y) = at;
    for (swatch, label) in entries {
        match *swatch {
            Swatch::Line(c, w) => area
                .draw(&PathElement::new(
                    vec![(x, y), (x + sw, y)],
                    c.stroke_width(w),
                ))
                .map_err(err)?,
            Swatch::Dashed(c, w) => area
                .draw(&plotters::element::DashedPathElement::new(
                    vec![(x, y), (x + sw, y)],
                    half.max(2) as u32,
                    (half / 2).max(2) as u32,
                    c.stroke_width(w),
                ))
                .map_err(err)?,
            Swatch::Box(c) => area
                .draw(&Rectangle::new(
                    [(x + sw / 4, y - half), (x + sw * 3 / 4, y + half)],
                    c.filled(),
                ))
                .map_err(err)?,
            Swatch::Band(c, a) => area
                .draw(&Rectangle::new(
                    [(x, y - half), (x + sw, y + half)],
                    c.mix(a).filled(),
                ))
                .map_err(err)?,
            Swatch::Dot(c) => area
                .draw(&Circle::new(
                    (x + sw / 2, y),
                    half.max(2) as u32,
                    c.filled(),
                ))
                .map_err(err)?,
        }
        let text_x = x + sw + half;
        area.draw_text(label, &style, (text_x, y)).map_err(err)?;
        let w = area
            .estimate_text_size(label, &style)
            .map(|(w, _)| w as i32)
            .unwrap_or((0.6 * px * label.chars().count() as f64) as i32);
        x += entry_width(size) + w;
    }
    Ok(x)
}

/// One `<text>` element of an SVG this workspace drew: what a reader of the picture sees.
#[derive(Clone, Debug, PartialEq)]
pub struct SvgText {
    /// Its `y` attribute (pixels from the top; NaN if it has none).
    pub y: f64,
    /// Its `font-size` attribute (the em in pixels; NaN if it has none).
    pub size: f64,
    /// Its content, trimmed, with the five XML entities decoded.
    pub text: String,
}

/// Every `<text>` of an SVG written by plotters' SVG backend (one element per text, the
/// attributes on its opening tag), in document order: how the tests of host-sim's and
/// the tuner's pictures read back what a plot says, at what height and size.
pub fn svg_texts(svg: &str) -> Vec<SvgText> {
    let attr = |tag: &str, name: &str| -> f64 {
        tag.split(&format!(" {name}=\""))
            .nth(1)
            .and_then(|r| r.split('"').next())
            .and_then(|v| v.parse().ok())
            .unwrap_or(f64::NAN)
    };
    svg.split("<text")
        .skip(1)
        .filter_map(|rest| {
            let (tag, body) = rest.split_once('>')?;
            let text = body
                .split("</text>")
                .next()?
                .trim()
                .replace("&apos;", "'")
                .replace("&quot;", "\"")
                .replace("&lt;", "<")
                .replace("&gt;", ">")
                .replace("&amp;", "&");
            Some(SvgText {
                y: attr(tag, "y"),
                size: attr(tag, "font-size"),
                text,
            })
        })
        .collect()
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
pub(crate) fn register_first_font(paths: &[String]) -> Result<String, Vec<String>> {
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
pub(crate) const FAMILY: &str = "sans-serif";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn svg_texts_read_position_size_and_decoded_content() {
        let svg = concat!(
            r##"<svg><text x="3" y="20.5" font-size="12.9" fill="#000">"##,
            " a &lt; b &amp; &quot;c&apos; </text><rect/>",
            r#"<text x="1">no y</text></svg>"#
        );
        let t = svg_texts(svg);
        assert_eq!(t.len(), 2);
        assert_eq!((t[0].y, t[0].size), (20.5, 12.9));
        assert_eq!(t[0].text, "a < b & \"c'");
        assert!(t[1].y.is_nan() && t[1].size.is_nan());
        assert_eq!(t[1].text, "no y");
    }

    #[test]
    fn font_sizes_are_even_whole_pixels() {
        assert_eq!(font_px(11.0), 12.0);
        assert_eq!(font_px(12.9), 12.0);
        assert_eq!(font_px(13.0), 14.0);
        assert_eq!(font_px(0.3), 2.0);
        for s in [9.0, 11.3, 17.0, 23.5] {
            let f = font_px(s);
            assert_eq!(f % 2.0, 0.0, "{s} -> {f}");
            assert!((f - s).abs() <= 1.0, "{s} -> {f}");
        }
    }

    #[test]
    fn integer_ticks_are_whole_numbers_without_a_point() {
        let t = ticks(0.5, 5.5, 10, true);
        assert_eq!(t, vec![1.0, 2.0, 3.0, 4.0, 5.0]);
        let labels: Vec<String> = t.iter().map(|v| tick_label(*v)).collect();
        assert_eq!(labels, ["1", "2", "3", "4", "5"]);
        // Many steps: a whole step, never a fraction.
        let t = ticks(0.0, 159.0, 8, true);
        assert_eq!(t.first(), Some(&0.0));
        assert!(t.windows(2).all(|w| w[1] - w[0] == 20.0), "{t:?}");
        assert!(ticks(0.0, 2.0, 10, true)
            .windows(2)
            .all(|w| w[1] - w[0] >= 1.0));
        assert_eq!(integer_label(2.0), "2");
        assert_eq!(integer_label(2.5), "");
        assert_eq!(tick_label(-0.0), "0");
        assert_eq!(tick_label(0.25), "0.25");
        assert_eq!(tick_label(-1.5), "-1.5");
        assert_eq!(tick_label(1e-13), "0");
        assert_eq!(nice_step(0.0, 1.0, 5), 0.2);
        // A short range gets two ticks at least, not one.
        assert_eq!(ticks(0.6, 1.24, 3, false), vec![1.0]);
        let labels: Vec<String> = ticks_at_least(0.6, 1.24, 3, 2)
            .iter()
            .map(|v| tick_label(*v))
            .collect();
        assert_eq!(labels, ["0.6", "0.8", "1", "1.2"]);
    }

    /// The bottom row of ink of each column range in a rendered line of text.
    fn ink_bottoms(text: &str, size: f64, spans: &[(usize, usize)]) -> Vec<usize> {
        ensure_font().expect("a font for PNG text");
        let (w, h) = (200u32, 60u32);
        let mut buf = vec![255u8; (w * h * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            let style = TextStyle::from(("sans-serif", size).into_font()).color(&BLACK);
            root.draw_text(text, &style, (4, 10)).expect("draws");
            root.present().expect("presents");
        }
        spans
            .iter()
            .map(|&(a, b)| {
                (0..h as usize)
                    .rev()
                    .find(|&y| (a..b).any(|x| buf[(y * w as usize + x) * 3] < 128))
                    .expect("ink in the span")
            })
            .collect()
    }

    /// The column ranges of the three characters of `text` drawn at x = 4.
    fn spans(text: &str, size: f64) -> Vec<(usize, usize)> {
        ensure_font().expect("a font for PNG text");
        let style = TextStyle::from(("sans-serif", size).into_font());
        let mut b = vec![0u8; 3 * 4];
        let r = BitMapBackend::with_buffer(&mut b, (2, 2)).into_drawing_area();
        let width = |s: &str| r.estimate_text_size(s, &style).expect("measures").0 as usize;
        let (a, b, c) = (width(&text[..1]), width(&text[..2]), width(text));
        vec![(4, 4 + a - 1), (4 + a, 4 + b), (4 + b + 1, 4 + c)]
    }

    #[test]
    fn points_and_minus_signs_sit_on_the_baseline_at_even_sizes() {
        for text in ["1.1", "4.4", "1.4"] {
            for size in [font_px(11.0), font_px(13.0), 12.0, 16.0] {
                let bottoms = ink_bottoms(text, size, &spans(text, size));
                assert_eq!(bottoms[0], bottoms[1], "`{text}` at {size}: {bottoms:?}");
                assert_eq!(bottoms[0], bottoms[2], "`{text}` at {size}: {bottoms:?}");
            }
        }
        // At the odd size plotters would otherwise get, the point sits a pixel high:
        // the fault `font_px` avoids (this fails once plotters rounds correctly).
        let odd = ink_bottoms("1.1", 11.0, &spans("1.1", 11.0));
        assert!(odd[1] < odd[0], "at 11 px the point is raised: {odd:?}");
    }
}
