//! The pen every picture of a figure draws with: natural pixels onto any drawing area,
//! text settings, a road frame's coordinates, and text measuring and wrapping.

use super::style::*;
use crate::chart::PlotError;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::FontTransform;

/// A rectangle of the picture that maps road coordinates to natural pixels.
#[derive(Clone, Copy, Debug)]
pub(super) struct Frame {
    pub(super) left: f64,
    pub(super) top: f64,
    pub(super) w: f64,
    pub(super) h: f64,
    pub(super) xr: (f64, f64),
    pub(super) yr: (f64, f64),
}

impl Frame {
    pub(super) fn at(&self, px: f64, py: f64) -> (f64, f64) {
        (
            self.left + (px - self.xr.0) / (self.xr.1 - self.xr.0) * self.w,
            self.top + (self.yr.1 - py) / (self.yr.1 - self.yr.0) * self.h,
        )
    }
}

/// Text settings.
#[derive(Clone, Copy)]
pub(super) struct Txt {
    pub(super) size: f64,
    pub(super) colour: RGBColor,
    pub(super) h: HPos,
    pub(super) v: VPos,
    pub(super) bold: bool,
    pub(super) rotate: bool,
}

impl Txt {
    pub(super) const fn new(size: f64) -> Txt {
        Txt {
            size,
            colour: TEXT,
            h: HPos::Left,
            v: VPos::Top,
            bold: false,
            rotate: false,
        }
    }
    pub(super) const fn at(mut self, h: HPos, v: VPos) -> Txt {
        self.h = h;
        self.v = v;
        self
    }
    pub(super) const fn bold(mut self) -> Txt {
        self.bold = true;
        self
    }
    pub(super) const fn colour(mut self, c: RGBColor) -> Txt {
        self.colour = c;
        self
    }
    pub(super) const fn rotated(mut self) -> Txt {
        self.rotate = true;
        self
    }
}

/// Draws in natural pixels onto a drawing area of any size: `k` scales, `(ox, oy)`
/// centres.
pub(super) struct Pen<'b, DB: DrawingBackend> {
    pub(super) area: &'b DrawingArea<DB, Shift>,
    pub(super) k: f64,
    pub(super) ox: f64,
    pub(super) oy: f64,
}

impl<DB: DrawingBackend> Pen<'_, DB> {
    pub(super) fn pt(&self, (x, y): (f64, f64)) -> (i32, i32) {
        (
            (self.ox + x * self.k).round() as i32,
            (self.oy + y * self.k).round() as i32,
        )
    }

    pub(super) fn width(&self, w: f64) -> u32 {
        (w * self.k).round().max(1.0) as u32
    }

    /// A filled rectangle at `alpha` opacity.
    pub(super) fn band(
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

    pub(super) fn rect(
        &self,
        a: (f64, f64),
        b: (f64, f64),
        colour: RGBColor,
    ) -> Result<(), PlotError> {
        self.area
            .draw(&Rectangle::new([self.pt(a), self.pt(b)], colour.filled()))
            .map_err(draw_err)
    }

    /// A rectangle's outline (as a closed path, which SVG draws with its width).
    pub(super) fn outline(
        &self,
        a: (f64, f64),
        b: (f64, f64),
        colour: RGBColor,
        w: f64,
    ) -> Result<(), PlotError> {
        self.line(&[a, (b.0, a.1), b, (a.0, b.1), a], colour, w)
    }

    pub(super) fn line(
        &self,
        points: &[(f64, f64)],
        colour: RGBColor,
        w: f64,
    ) -> Result<(), PlotError> {
        let pts: Vec<(i32, i32)> = points.iter().map(|p| self.pt(*p)).collect();
        self.area
            .draw(&PathElement::new(pts, colour.stroke_width(self.width(w))))
            .map_err(draw_err)
    }

    pub(super) fn dashed(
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

    pub(super) fn dot(&self, c: (f64, f64), r: f64, fill: RGBColor) -> Result<(), PlotError> {
        self.area
            .draw(&Circle::new(self.pt(c), self.width(r), fill.filled()))
            .map_err(draw_err)
    }

    pub(super) fn ring(
        &self,
        c: (f64, f64),
        r: f64,
        colour: RGBColor,
        w: f64,
    ) -> Result<(), PlotError> {
        let style = colour.stroke_width(self.width(w));
        self.area
            .draw(&Circle::new(self.pt(c), self.width(r), style))
            .map_err(draw_err)
    }

    pub(super) fn text(&self, s: &str, at: (f64, f64), t: Txt) -> Result<(), PlotError> {
        let style = if t.bold {
            FontStyle::Bold
        } else {
            FontStyle::Normal
        };
        // An even number of pixels: see `chart` on why PNG glyphs need it.
        let size = crate::chart::font_px(t.size * self.k);
        let mut font = FontDesc::new(FontFamily::Name(crate::chart::FAMILY), size, style);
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
pub(super) fn wrap(text: &str, size: f64, width: f64) -> Vec<String> {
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

/// A generous estimate of the width of `text` at `size` (natural pixels).
pub(super) fn text_width(text: &str, size: f64) -> f64 {
    0.5 * crate::chart::font_px(size) * text.chars().count() as f64
}

/// A number with about three significant digits (at most six decimals), `0` without a
/// sign (also for a tiny negative number that rounds to zero).
pub(super) fn num(v: f64) -> String {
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

pub(super) fn draw_err<E: std::error::Error + Send + Sync>(
    e: DrawingAreaErrorKind<E>,
) -> PlotError {
    PlotError::Draw(e.to_string())
}
