//! The paper's figures as SVG and PNG: the switching function `∂H/∂u =
//! λᵀg(x)` with the switching instants marked (Fig. 2), the joint angles
//! (Fig. 3), the torque (Fig. 4), and the learning curve.
//!
//! The SVG is written here (line plots need little); the PNG is the same
//! SVG rendered by `resvg` with the system's fonts (DejaVu on Debian).
//!
//! # Layout
//!
//! The plot area is a fixed [`PLOT_W`] × [`PLOT_H`] rectangle; the legend is
//! a column to its right, [`LEGEND_GAP`] away, so it never covers data. The
//! canvas grows to the right for wide labels (a label wider than
//! [`LABEL_WRAP_W`] is wrapped at spaces onto more lines) and downwards for
//! many entries; [`Figure::layout`] computes every box.
//!
//! # Reference lines
//!
//! A [`Reference`] is a horizontal or vertical line drawn thin and dashed
//! in the style of its [`RefKind`], under the data, with its own legend
//! entry. An axis range covers the data and every reference value that is
//! not too far from it (see [`Figure::ranges`]); one too far is listed in
//! the legend as "off scale" instead of drawn.
//!
//! # Markers
//!
//! A series with [`Series::dots`] gets a dot per point when it has at most
//! [`MAX_DOTS`] points, and otherwise a dot on every `k`-th point,
//! `k = ⌈n / MAX_DOTS⌉`, counted from the first, plus the last (see
//! [`dot_indices`]); the legend then says "dot every k points".
//!
//! # SVG elements
//!
//! Elements carry a `class` per kind, for tests and for styling: `series`
//! (a data path), `dot` (a marker, inside a `dots` group), `switch` (a
//! switching instant), `ref ref-target|ref-bound|ref-final-time|
//! ref-optimum|ref-tolerance` (a reference line), `plot-area` (the frame),
//! and the legend, a group `id="legend"` with entries
//! `id="legend-entry-I"` and texts `id="legend-text-I"`.

use std::fmt::Write as _;
use std::path::Path;

use crate::error::CliError;

/// One curve.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// `(x, y)` points in order.
    pub points: Vec<(f64, f64)>,
    /// Stroke colour (CSS).
    pub color: &'static str,
    /// Draw as a staircase (piecewise-constant signal).
    pub step: bool,
    /// A dot on each point (thinned beyond [`MAX_DOTS`] points).
    pub dots: bool,
}

impl Default for Series {
    fn default() -> Self {
        Self {
            label: String::new(),
            points: Vec::new(),
            color: "#1f77b4",
            step: false,
            dots: false,
        }
    }
}

/// The kind of a reference line: its stroke and its SVG class.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RefKind {
    /// A target value (θ₁ = π): dotted dark grey.
    Target,
    /// An input bound (±u_max): dashed grey.
    Bound,
    /// The final time tf*: dash-dotted black.
    FinalTime,
    /// A known optimum (the true tf* of a learning curve): dashed green.
    Optimum,
    /// A tolerance (the convergence test): dashed purple.
    Tolerance,
}

impl RefKind {
    /// The SVG class of its lines (besides `ref`).
    pub fn class(self) -> &'static str {
        match self {
            Self::Target => "ref-target",
            Self::Bound => "ref-bound",
            Self::FinalTime => "ref-final-time",
            Self::Optimum => "ref-optimum",
            Self::Tolerance => "ref-tolerance",
        }
    }

    /// `(colour, dash pattern, width)`.
    fn stroke(self) -> (&'static str, &'static str, f64) {
        match self {
            Self::Target => ("#444444", "2,3", 1.5),
            Self::Bound => ("#7f7f7f", "8,4", 1.5),
            Self::FinalTime => ("#000000", "10,3,2,3", 1.2),
            Self::Optimum => ("#2a8a2a", "7,3", 1.5),
            Self::Tolerance => ("#8c3fb8", "7,3", 1.5),
        }
    }
}

/// Which way a reference line runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Orientation {
    /// `y = value` across the plot.
    Horizontal,
    /// `x = value` across the plot.
    Vertical,
}

/// Reference lines of one kind and label (e.g. both of `±u_max`).
#[derive(Clone, Debug)]
pub struct Reference {
    /// Style and class.
    pub kind: RefKind,
    /// Horizontal (at y values) or vertical (at x values).
    pub orientation: Orientation,
    /// Where, in data units.
    pub values: Vec<f64>,
    /// Legend text.
    pub label: String,
}

impl Reference {
    /// Horizontal lines at `values`.
    pub fn horizontal(kind: RefKind, values: Vec<f64>, label: impl Into<String>) -> Self {
        Self {
            kind,
            orientation: Orientation::Horizontal,
            values,
            label: label.into(),
        }
    }

    /// A vertical line at `value`.
    pub fn vertical(kind: RefKind, value: f64, label: impl Into<String>) -> Self {
        Self {
            kind,
            orientation: Orientation::Vertical,
            values: vec![value],
            label: label.into(),
        }
    }
}

/// One figure.
#[derive(Clone, Debug, Default)]
pub struct Figure {
    /// Title.
    pub title: String,
    /// x-axis label, with unit.
    pub x_label: String,
    /// y-axis label, with unit.
    pub y_label: String,
    /// The curves.
    pub series: Vec<Series>,
    /// Vertical markers (switching instants).
    pub markers: Vec<f64>,
    /// Legend text for the markers.
    pub marker_label: Option<String>,
    /// Reference lines (targets, bounds, tf*, tolerances).
    pub references: Vec<Reference>,
    /// Logarithmic y axis.
    pub log_y: bool,
    /// Whole-number ticks on the x axis (trial numbers).
    pub integer_x: bool,
}

/// Left margin (y tick labels and the y label).
pub const LEFT: f64 = 90.0;
/// Top margin (the title).
pub const TOP: f64 = 55.0;
/// Bottom margin (x tick labels and the x label).
pub const BOTTOM: f64 = 70.0;
/// Width of the plot area.
pub const PLOT_W: f64 = 640.0;
/// Height of the plot area.
pub const PLOT_H: f64 = 395.0;
/// Space between the plot area and the legend column.
pub const LEGEND_GAP: f64 = 24.0;
/// Right and bottom margin of the canvas around the legend.
pub const MARGIN: f64 = 16.0;
/// Right margin when there is no legend.
const RIGHT: f64 = 30.0;
/// Legend padding inside its box.
const PAD: f64 = 10.0;
/// Length of a legend entry's line sample.
const SWATCH: f64 = 30.0;
/// Space between the sample and the text.
const SWATCH_GAP: f64 = 8.0;
/// Legend font size.
const FONT: f64 = 14.0;
/// Height of one legend text line.
const LINE_H: f64 = 18.0;
/// Space between legend entries.
const ENTRY_GAP: f64 = 6.0;
/// Title font size.
const TITLE_FONT: f64 = 20.0;
/// Legend labels wider than this (estimated) wrap at spaces.
pub const LABEL_WRAP_W: f64 = 300.0;
/// Most dots drawn per series (see the module docs).
pub const MAX_DOTS: usize = 200;

/// An axis-aligned rectangle in SVG pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rect {
    /// Left.
    pub x: f64,
    /// Top.
    pub y: f64,
    /// Width.
    pub w: f64,
    /// Height.
    pub h: f64,
}

impl Rect {
    /// Right edge.
    pub fn right(&self) -> f64 {
        self.x + self.w
    }

    /// Bottom edge.
    pub fn bottom(&self) -> f64 {
        self.y + self.h
    }

    /// Whether the two overlap in more than an edge.
    pub fn intersects(&self, other: &Rect) -> bool {
        self.x < other.right()
            && other.x < self.right()
            && self.y < other.bottom()
            && other.y < self.bottom()
    }

    /// Whether `other` lies inside (edges included).
    pub fn contains(&self, other: &Rect) -> bool {
        other.x >= self.x
            && other.y >= self.y
            && other.right() <= self.right()
            && other.bottom() <= self.bottom()
    }
}

/// Where everything goes.
#[derive(Clone, Debug, PartialEq)]
pub struct Layout {
    /// Canvas width.
    pub width: f64,
    /// Canvas height.
    pub height: f64,
    /// The plot area (the data and the reference lines).
    pub plot: Rect,
    /// The legend box (zero-sized without entries).
    pub legend: Rect,
    /// Each legend entry's box, in order, inside [`Self::legend`].
    pub entries: Vec<Rect>,
}

/// How a legend entry's sample is drawn.
#[derive(Clone, Debug)]
struct Swatch {
    color: &'static str,
    dash: Option<&'static str>,
    width: f64,
    dot: bool,
}

/// One legend entry: sample and text lines.
#[derive(Clone, Debug)]
struct Entry {
    swatch: Swatch,
    lines: Vec<String>,
}

/// Estimated advance of `text` at `size` px in DejaVu Sans, rounded up:
/// per character class, at least the font's widest member of the class.
pub fn text_width(text: &str, size: f64) -> f64 {
    text.chars()
        .map(|c| match c {
            ' ' => 0.33,
            'i' | 'j' | 'l' | 'I' | 'J' | '!' | '.' | ',' | ':' | ';' | '\'' | '|' => 0.33,
            'f' | 't' | 'r' | '(' | ')' | '[' | ']' | '{' | '}' | '-' | '/' => 0.45,
            'm' | 'w' | 'M' | 'W' | '%' | '@' => 1.0,
            'A'..='Z' => 0.8,
            _ if c.is_ascii() => 0.66,
            _ => 0.85,
        })
        .sum::<f64>()
        * size
}

/// `text` broken at spaces into lines of at most `width` px where it can.
fn wrap(text: &str, width: f64) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    let mut line = String::new();
    for word in text.split(' ').filter(|w| !w.is_empty()) {
        let candidate = if line.is_empty() {
            word.to_string()
        } else {
            format!("{line} {word}")
        };
        if !line.is_empty() && text_width(&candidate, FONT) > width {
            lines.push(std::mem::take(&mut line));
            line = word.to_string();
        } else {
            line = candidate;
        }
    }
    if !line.is_empty() || lines.is_empty() {
        lines.push(line);
    }
    lines
}

/// The points of a series that get a dot: all of `0..n` when `n ≤
/// MAX_DOTS`, else every `k`-th with `k = ⌈n / MAX_DOTS⌉`, plus the last.
/// Returns the indices and `k`.
pub fn dot_indices(n: usize) -> (Vec<usize>, usize) {
    let k = n.div_ceil(MAX_DOTS).max(1);
    let mut v: Vec<usize> = (0..n).step_by(k).collect();
    if n > 0 && v.last() != Some(&(n - 1)) {
        v.push(n - 1);
    }
    (v, k)
}

/// About `count` round tick values covering `[lo, hi]`.
fn ticks(lo: f64, hi: f64, count: usize) -> Vec<f64> {
    let span = (hi - lo).max(1e-300);
    let raw = span / count as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let mut v = (lo / step).ceil() * step;
    let mut out = Vec::new();
    while v <= hi + 1e-9 * step {
        out.push(if v.abs() < 1e-12 * step { 0.0 } else { v });
        v += step;
    }
    out
}

fn label(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 1e4 || v.abs() < 1e-3 {
        format!("{v:.0e}")
    } else {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// A value for a legend label: four significant digits.
pub fn short(v: f64) -> String {
    if v != 0.0 && (v.abs() >= 1e4 || v.abs() < 1e-3) {
        let s = format!("{v:.3e}");
        let (mantissa, exponent) = s.split_once('e').unwrap_or((&s, "0"));
        let mantissa = mantissa.trim_end_matches('0').trim_end_matches('.');
        format!("{mantissa}e{exponent}")
    } else {
        let s = format!("{v:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        if s == "-0" {
            "0".into()
        } else {
            s.to_string()
        }
    }
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// How far outside the data range (in axis units, log10 on a log axis) a
/// reference value may lie and still widen the range to show it.
fn reach(lo: f64, hi: f64, log: bool) -> f64 {
    let span = hi - lo;
    if log {
        (2.0 * span).max(3.0)
    } else {
        (2.0 * span).max(0.1 * lo.abs().max(hi.abs())).max(1e-12)
    }
}

/// The data range `[lo, hi]` widened by the reference values within
/// [`reach`]; `None` without data or references.
fn widen(data: Option<(f64, f64)>, refs: &[f64], log: bool) -> Option<(f64, f64)> {
    let Some((lo, hi)) = data else {
        return refs
            .iter()
            .fold(None, |acc: Option<(f64, f64)>, &v| match acc {
                None => Some((v, v)),
                Some((a, b)) => Some((a.min(v), b.max(v))),
            });
    };
    let r = reach(lo, hi, log);
    Some(
        refs.iter()
            .filter(|&&v| v >= lo - r && v <= hi + r)
            .fold((lo, hi), |(a, b), &v| (a.min(v), b.max(v))),
    )
}

impl Figure {
    /// `y` in axis units (log10 on a log axis); `None` if it cannot be shown.
    fn axis_y(&self, y: f64) -> Option<f64> {
        if !y.is_finite() || (self.log_y && y <= 0.0) {
            None
        } else if self.log_y {
            Some(y.log10())
        } else {
            Some(y)
        }
    }

    fn ref_values(&self, orientation: Orientation) -> Vec<f64> {
        self.references
            .iter()
            .filter(|r| r.orientation == orientation)
            .flat_map(|r| r.values.iter().copied())
            .filter_map(|v| match orientation {
                Orientation::Vertical => v.is_finite().then_some(v),
                Orientation::Horizontal => self.axis_y(v),
            })
            .collect()
    }

    /// The axis ranges `((x0, x1), (y0, y1))`, the y range in log10 units
    /// on a log axis: the data, widened to every reference value within
    /// twice the data's span beyond it (at least a tenth of the data's
    /// magnitude on a linear axis, three decades on a log one), then the y
    /// range padded by 6 % and the x range by 2.5 % on a side where a
    /// vertical line sits on the edge (tf* at the end of the time axis).
    pub fn ranges(&self) -> ((f64, f64), (f64, f64)) {
        let points: Vec<(f64, f64)> = self
            .series
            .iter()
            .flat_map(|s| s.points.iter().copied())
            .filter(|(x, _)| x.is_finite())
            .filter_map(|(x, y)| self.axis_y(y).map(|y| (x, y)))
            .collect();
        let fold = |it: &mut dyn Iterator<Item = f64>| {
            it.fold(None, |acc: Option<(f64, f64)>, v| match acc {
                None => Some((v, v)),
                Some((a, b)) => Some((a.min(v), b.max(v))),
            })
        };
        let xs = fold(&mut points.iter().map(|p| p.0));
        let ys = fold(&mut points.iter().map(|p| p.1));
        let mut xrefs = self.ref_values(Orientation::Vertical);
        xrefs.extend(self.markers.iter().copied().filter(|m| m.is_finite()));
        let (mut x0, mut x1) = widen(xs, &xrefs, false).unwrap_or((0.0, 1.0));
        if x1 <= x0 {
            x1 = x0 + 1.0;
        }
        let edge = 1e-9 * (x1 - x0);
        let vertical = self.ref_values(Orientation::Vertical);
        let span = x1 - x0;
        if vertical.iter().any(|&v| v >= x1 - edge) {
            x1 += 0.025 * span;
        }
        if vertical.iter().any(|&v| v <= x0 + edge) {
            x0 -= 0.025 * span;
        }
        let (y0, y1) =
            widen(ys, &self.ref_values(Orientation::Horizontal), self.log_y).unwrap_or((0.0, 1.0));
        let (y0, y1) = if y1 > y0 {
            let pad = 0.06 * (y1 - y0);
            (y0 - pad, y1 + pad)
        } else if self.log_y {
            (y0 - 0.5, y1 + 0.5)
        } else {
            (y0 - 1.0, y1 + 1.0)
        };
        ((x0, x1), (y0, y1))
    }

    /// Whether reference value `v` (data units) is inside the ranges.
    fn shown(&self, r: &Reference, v: f64) -> bool {
        let ((x0, x1), (y0, y1)) = self.ranges();
        match r.orientation {
            Orientation::Vertical => v.is_finite() && v >= x0 && v <= x1,
            Orientation::Horizontal => self.axis_y(v).is_some_and(|y| y >= y0 && y <= y1),
        }
    }

    fn dot_count(&self, s: &Series) -> usize {
        s.points
            .iter()
            .filter(|(x, y)| x.is_finite() && self.axis_y(*y).is_some())
            .count()
    }

    fn entries(&self) -> Vec<Entry> {
        let mut out = Vec::new();
        for s in &self.series {
            let mut text = s.label.clone();
            if s.dots {
                let (_, k) = dot_indices(self.dot_count(s));
                if k > 1 {
                    let _ = write!(text, " (dot every {k} points)");
                }
            }
            out.push(Entry {
                swatch: Swatch {
                    color: s.color,
                    dash: None,
                    width: 2.0,
                    dot: s.dots,
                },
                lines: wrap(&text, LABEL_WRAP_W),
            });
        }
        if let Some(m) = &self.marker_label {
            out.push(Entry {
                swatch: Swatch {
                    color: "#c03030",
                    dash: Some("5,4"),
                    width: 1.5,
                    dot: false,
                },
                lines: wrap(m, LABEL_WRAP_W),
            });
        }
        for r in &self.references {
            let off: Vec<String> = r
                .values
                .iter()
                .filter(|&&v| !self.shown(r, v))
                .map(|&v| short(v))
                .collect();
            let mut text = r.label.clone();
            if off.len() == r.values.len() && !off.is_empty() {
                text.push_str(" (off scale)");
            } else if !off.is_empty() {
                let _ = write!(text, " (off scale: {})", off.join(", "));
            }
            let (color, dash, width) = r.kind.stroke();
            out.push(Entry {
                swatch: Swatch {
                    color,
                    dash: Some(dash),
                    width,
                    dot: false,
                },
                lines: wrap(&text, LABEL_WRAP_W),
            });
        }
        out
    }

    /// The canvas, plot area and legend boxes.
    pub fn layout(&self) -> Layout {
        self.layout_of(&self.entries())
    }

    fn layout_of(&self, entries: &[Entry]) -> Layout {
        let plot = Rect {
            x: LEFT,
            y: TOP,
            w: PLOT_W,
            h: PLOT_H,
        };
        let text_w = entries
            .iter()
            .flat_map(|e| e.lines.iter())
            .map(|l| text_width(l, FONT))
            .fold(0.0, f64::max)
            .ceil();
        let mut legend = Rect {
            x: plot.right() + LEGEND_GAP,
            y: TOP,
            w: 0.0,
            h: 0.0,
        };
        let mut rects = Vec::new();
        if !entries.is_empty() {
            legend.w = 2.0 * PAD + SWATCH + SWATCH_GAP + text_w;
            let mut y = legend.y + PAD;
            for (i, e) in entries.iter().enumerate() {
                if i > 0 {
                    y += ENTRY_GAP;
                }
                let h = LINE_H * e.lines.len() as f64;
                rects.push(Rect {
                    x: legend.x + PAD,
                    y,
                    w: legend.w - 2.0 * PAD,
                    h,
                });
                y += h;
            }
            legend.h = y + PAD - legend.y;
        }
        let width = if entries.is_empty() {
            plot.right() + RIGHT
        } else {
            legend.right() + MARGIN
        }
        .max(text_width(&self.title, TITLE_FONT) + 40.0)
        .ceil();
        let height = (plot.bottom() + BOTTOM)
            .max(legend.bottom() + MARGIN)
            .ceil();
        Layout {
            width,
            height,
            plot,
            legend,
            entries: rects,
        }
    }

    /// The figure as an SVG document.
    pub fn to_svg(&self) -> String {
        let entries = self.entries();
        let lay = self.layout_of(&entries);
        let (w, h) = (lay.width, lay.height);
        let p = lay.plot;
        let ((x0, x1), (y0, y1)) = self.ranges();
        let sx = |x: f64| p.x + (x - x0) / (x1 - x0) * p.w;
        let sy = |y: f64| p.y + (1.0 - (y - y0) / (y1 - y0)) * p.h;
        let mut s = String::new();
        let _ = write!(
            s,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="DejaVu Sans, sans-serif">
<rect width="100%" height="100%" fill="white"/>
<text class="title" x="{}" y="32" font-size="{TITLE_FONT}" text-anchor="middle">{}</text>
"#,
            w / 2.0,
            escape(&self.title)
        );
        // Grid, ticks and tick labels.
        let xt: Vec<f64> = ticks(x0, x1, 8)
            .into_iter()
            .filter(|t| !self.integer_x || t.fract() == 0.0)
            .collect();
        for t in xt {
            let x = sx(t);
            let _ = writeln!(
                s,
                r##"<line class="grid" x1="{x:.1}" y1="{:.1}" x2="{x:.1}" y2="{:.1}" stroke="#e4e4e4"/><text x="{x:.1}" y="{:.1}" font-size="14" text-anchor="middle">{}</text>"##,
                p.y,
                p.bottom(),
                p.bottom() + 22.0,
                label(t)
            );
        }
        let yt: Vec<f64> = if self.log_y {
            let decades: Vec<i64> = (y0.ceil() as i64..=y1.floor() as i64).collect();
            let every = decades.len().div_ceil(10).max(1) as i64;
            decades
                .into_iter()
                .filter(|e| e.rem_euclid(every) == 0)
                .map(|e| e as f64)
                .collect()
        } else {
            ticks(y0, y1, 7)
        };
        for t in yt {
            let y = sy(t);
            let text = if self.log_y {
                format!("1e{}", t as i64)
            } else {
                label(t)
            };
            let _ = writeln!(
                s,
                r##"<line class="grid" x1="{:.1}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="#e4e4e4"/><text x="{:.1}" y="{:.1}" font-size="14" text-anchor="end">{text}</text>"##,
                p.x,
                p.right(),
                p.x - 8.0,
                y + 5.0
            );
        }
        if !self.log_y && y0 < 0.0 && y1 > 0.0 {
            let _ = writeln!(
                s,
                r##"<line class="zero" x1="{:.1}" y1="{1:.1}" x2="{2:.1}" y2="{1:.1}" stroke="#888"/>"##,
                p.x,
                sy(0.0),
                p.right()
            );
        }
        // Reference lines, under the data.
        for r in &self.references {
            let (color, dash, width) = r.kind.stroke();
            for &v in r.values.iter().filter(|&&v| self.shown(r, v)) {
                let (ax, ay, bx, by) = match r.orientation {
                    Orientation::Vertical => (sx(v), p.y, sx(v), p.bottom()),
                    Orientation::Horizontal => {
                        let y = sy(self.axis_y(v).unwrap_or(y0));
                        (p.x, y, p.right(), y)
                    }
                };
                let _ = writeln!(
                    s,
                    r#"<line class="ref {}" data-value="{v}" x1="{ax:.2}" y1="{ay:.2}" x2="{bx:.2}" y2="{by:.2}" stroke="{color}" stroke-width="{width}" stroke-dasharray="{dash}"/>"#,
                    r.kind.class()
                );
            }
        }
        for &m in self.markers.iter().filter(|m| m.is_finite()) {
            let x = sx(m);
            let _ = writeln!(
                s,
                r##"<line class="switch" x1="{x:.1}" y1="{:.1}" x2="{x:.1}" y2="{:.1}" stroke="#c03030" stroke-width="1.5" stroke-dasharray="5,4"/>"##,
                p.y,
                p.bottom()
            );
        }
        for (i, series) in self.series.iter().enumerate() {
            let mut d = String::new();
            let mut prev: Option<(f64, f64)> = None;
            let mut drawn = Vec::new();
            for &(x, y) in &series.points {
                let Some(ay) = self.axis_y(y).filter(|_| x.is_finite()) else {
                    prev = None;
                    continue;
                };
                let (px, py) = (sx(x), sy(ay));
                drawn.push((px, py));
                match prev {
                    None => {
                        let _ = write!(d, "M{px:.2},{py:.2}");
                    }
                    Some((_, qy)) if series.step => {
                        let _ = write!(d, "L{px:.2},{qy:.2}L{px:.2},{py:.2}");
                    }
                    Some(_) => {
                        let _ = write!(d, "L{px:.2},{py:.2}");
                    }
                }
                prev = Some((px, py));
            }
            let line_w = if series.dots { 1.2 } else { 2.0 };
            let _ = writeln!(
                s,
                r#"<path class="series" id="series-{i}" d="{d}" fill="none" stroke="{}" stroke-width="{line_w}"/>"#,
                series.color
            );
            if series.dots {
                let (idx, k) = dot_indices(drawn.len());
                let r = match (drawn.len(), k) {
                    (n, 1) if n <= 50 => 3.5,
                    (_, 1) => 2.5,
                    _ => 2.0,
                };
                let _ = write!(
                    s,
                    r#"<g class="dots" id="dots-{i}" fill="{}">"#,
                    series.color
                );
                for j in idx {
                    let (cx, cy) = drawn[j];
                    let _ = write!(
                        s,
                        r#"<circle class="dot" cx="{cx:.2}" cy="{cy:.2}" r="{r}"/>"#
                    );
                }
                s.push_str("</g>\n");
            }
        }
        let _ = writeln!(
            s,
            r##"<rect class="plot-area" id="plot-area" x="{}" y="{}" width="{}" height="{}" fill="none" stroke="#333"/>"##,
            p.x, p.y, p.w, p.h
        );
        let _ = writeln!(
            s,
            r#"<text class="x-label" x="{:.1}" y="{:.1}" font-size="16" text-anchor="middle">{}</text>"#,
            p.x + p.w / 2.0,
            p.bottom() + BOTTOM - 18.0,
            escape(&self.x_label)
        );
        let _ = writeln!(
            s,
            r#"<text class="y-label" x="22" y="{0:.1}" font-size="16" text-anchor="middle" transform="rotate(-90 22 {0:.1})">{1}</text>"#,
            p.y + p.h / 2.0,
            escape(&self.y_label)
        );
        // Legend, in its own column right of the plot area.
        if !entries.is_empty() {
            let l = lay.legend;
            let _ = writeln!(
                s,
                r##"<g class="legend" id="legend"><rect class="legend-box" x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="white" stroke="#bbbbbb"/>"##,
                l.x, l.y, l.w, l.h
            );
            for (i, (e, r)) in entries.iter().zip(&lay.entries).enumerate() {
                let cy = r.y + LINE_H / 2.0;
                let sw = &e.swatch;
                let dash = sw
                    .dash
                    .map_or(String::new(), |d| format!(r#" stroke-dasharray="{d}""#));
                let _ = write!(
                    s,
                    r#"<g class="legend-entry" id="legend-entry-{i}"><line x1="{:.1}" y1="{cy:.1}" x2="{:.1}" y2="{cy:.1}" stroke="{}" stroke-width="{}"{dash}/>"#,
                    r.x,
                    r.x + SWATCH,
                    sw.color,
                    sw.width
                );
                if sw.dot {
                    let _ = write!(
                        s,
                        r#"<circle cx="{:.1}" cy="{cy:.1}" r="3" fill="{}"/>"#,
                        r.x + SWATCH / 2.0,
                        sw.color
                    );
                }
                let tx = r.x + SWATCH + SWATCH_GAP;
                let _ = write!(
                    s,
                    r#"<text id="legend-text-{i}" x="{tx:.1}" y="{:.1}" font-size="{FONT}">"#,
                    r.y + LINE_H - 4.5
                );
                for (k, line) in e.lines.iter().enumerate() {
                    let _ = write!(
                        s,
                        r#"<tspan x="{tx:.1}" dy="{}">{}</tspan>"#,
                        if k == 0 { 0.0 } else { LINE_H },
                        escape(line)
                    );
                }
                s.push_str("</text></g>\n");
            }
            s.push_str("</g>\n");
        }
        s.push_str("</svg>\n");
        s
    }

    /// Writes `DIR/NAME.svg` and `DIR/NAME.png`.
    pub fn write(&self, dir: &Path, name: &str) -> Result<(), CliError> {
        let io =
            |e: std::io::Error| CliError::State(format!("writing plots to {}: {e}", dir.display()));
        std::fs::create_dir_all(dir).map_err(io)?;
        let svg = self.to_svg();
        std::fs::write(dir.join(format!("{name}.svg")), &svg).map_err(io)?;
        let mut options = resvg::usvg::Options::default();
        options.fontdb_mut().load_system_fonts();
        let tree = resvg::usvg::Tree::from_str(&svg, &options)
            .map_err(|e| CliError::State(format!("rendering {name}.svg: {e}")))?;
        let size = tree.size().to_int_size();
        let mut pixmap = resvg::tiny_skia::Pixmap::new(size.width(), size.height())
            .ok_or_else(|| CliError::State(format!("rendering {name}.png: empty image")))?;
        resvg::render(
            &tree,
            resvg::tiny_skia::Transform::default(),
            &mut pixmap.as_mut(),
        );
        pixmap
            .save_png(dir.join(format!("{name}.png")))
            .map_err(|e| CliError::State(format!("writing {name}.png: {e}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use resvg::usvg::roxmltree::{Document, Node};

    fn num(n: &Node, a: &str) -> f64 {
        n.attribute(a)
            .unwrap_or_else(|| panic!("{a} missing"))
            .parse()
            .unwrap()
    }

    fn with_class<'a, 'i>(doc: &'a Document<'i>, class: &str) -> Vec<Node<'a, 'i>> {
        doc.descendants()
            .filter(|n| {
                n.attribute("class")
                    .is_some_and(|c| c.split_whitespace().any(|c| c == class))
            })
            .collect()
    }

    /// The box an emitted element covers (text: estimated from its lines).
    fn element_box(n: &Node) -> Option<Rect> {
        match n.tag_name().name() {
            "line" => {
                let (a, b) = (num(n, "x1"), num(n, "x2"));
                let (c, d) = (num(n, "y1"), num(n, "y2"));
                Some(Rect {
                    x: a.min(b),
                    y: c.min(d),
                    w: (a - b).abs(),
                    h: (c - d).abs(),
                })
            }
            "circle" => {
                let r = num(n, "r");
                Some(Rect {
                    x: num(n, "cx") - r,
                    y: num(n, "cy") - r,
                    w: 2.0 * r,
                    h: 2.0 * r,
                })
            }
            "rect" => Some(Rect {
                x: num(n, "x"),
                y: num(n, "y"),
                w: num(n, "width"),
                h: num(n, "height"),
            }),
            "text" => {
                let lines: Vec<&str> = n
                    .children()
                    .filter(|c| c.tag_name().name() == "tspan")
                    .map(|c| c.text().unwrap_or(""))
                    .collect();
                let w = lines
                    .iter()
                    .map(|l| text_width(l, FONT))
                    .fold(0.0, f64::max);
                let top = num(n, "y") - FONT;
                Some(Rect {
                    x: num(n, "x"),
                    y: top,
                    w,
                    h: LINE_H * lines.len() as f64,
                })
            }
            _ => None,
        }
    }

    fn curve(label: &str, n: usize, dots: bool) -> Series {
        Series {
            label: label.into(),
            points: (0..n).map(|i| (i as f64, (i as f64 * 0.3).sin())).collect(),
            dots,
            ..Series::default()
        }
    }

    #[test]
    fn ticks_are_round_and_cover_the_range() {
        assert_eq!(
            ticks(0.0, 7.5, 8),
            vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]
        );
        let t = ticks(-3.2, 3.2, 7);
        assert!(t.contains(&0.0) && t.first().unwrap() >= &-3.2 && t.last().unwrap() <= &3.2);
    }

    #[test]
    fn svg_has_axes_labels_and_a_path_per_series() {
        let fig = Figure {
            title: "t".into(),
            x_label: "time (s)".into(),
            y_label: "angle (rad)".into(),
            series: vec![Series {
                label: "θ1".into(),
                points: vec![(0.0, 0.0), (1.0, 3.1)],
                ..Series::default()
            }],
            markers: vec![0.5],
            marker_label: Some("switch".into()),
            ..Figure::default()
        };
        let svg = fig.to_svg();
        let doc = Document::parse(&svg).unwrap();
        assert!(svg.contains("time (s)") && svg.contains("angle (rad)"));
        assert_eq!(with_class(&doc, "series").len(), 1);
        assert_eq!(with_class(&doc, "switch").len(), 1);
    }

    #[test]
    fn the_legend_never_covers_the_plot_area() {
        let long = "a very long legend label that goes on and on about the terminal error \
                    ‖x_m(tf) − xf‖₁ of every trial, with units (rad, rad/s) and more words";
        let unbroken = "x".repeat(70);
        for (count, text) in [
            (0, "short"),
            (1, "θ1"),
            (3, "λᵀg1"),
            (2, long),
            (1, unbroken.as_str()),
            (40, "entry"),
        ] {
            let fig = Figure {
                title: "legend test".into(),
                series: (0..count)
                    .map(|i| curve(&format!("{text} {i}"), 20, i % 2 == 0))
                    .collect(),
                references: vec![Reference::horizontal(RefKind::Bound, vec![-1.0, 1.0], "±1")],
                marker_label: Some("switching instants".into()),
                markers: vec![3.0],
                ..Figure::default()
            };
            let lay = fig.layout();
            let canvas = Rect {
                x: 0.0,
                y: 0.0,
                w: lay.width,
                h: lay.height,
            };
            assert!(!lay.legend.intersects(&lay.plot), "{count} × {text}");
            assert!(lay.legend.x >= lay.plot.right() + LEGEND_GAP - 1e-9);
            assert!(canvas.contains(&lay.legend) && canvas.contains(&lay.plot));
            assert_eq!(lay.entries.len(), count + 2);
            for (i, e) in lay.entries.iter().enumerate() {
                assert!(lay.legend.contains(e), "entry {i} of {count}");
                if let Some(next) = lay.entries.get(i + 1) {
                    assert!(!e.intersects(next));
                }
            }
            // What is emitted is where the layout says.
            let svg = fig.to_svg();
            let doc = Document::parse(&svg).unwrap();
            let root = doc.root_element();
            assert_eq!(
                (num(&root, "width"), num(&root, "height")),
                (lay.width, lay.height)
            );
            let legend = doc
                .descendants()
                .find(|n| n.attribute("id") == Some("legend"))
                .unwrap();
            let mut boxes = 0;
            for n in legend.descendants() {
                if let Some(b) = element_box(&n) {
                    boxes += 1;
                    assert!(!b.intersects(&lay.plot), "{b:?} over the plot");
                    assert!(lay.legend.contains(&b), "{b:?} outside {:?}", lay.legend);
                    assert!(canvas.contains(&b), "{b:?} clipped");
                }
            }
            assert!(boxes > 2 * (count + 2), "{boxes}");
            let frame = with_class(&doc, "plot-area");
            assert_eq!(element_box(&frame[0]), Some(lay.plot));
            // A long label wraps instead of widening the canvas without end.
            if text == long {
                assert!(lay.width < 1200.0, "{}", lay.width);
            }
        }
    }

    #[test]
    fn without_entries_there_is_no_legend() {
        let fig = Figure {
            series: vec![Series {
                label: String::new(),
                ..curve("", 5, false)
            }],
            ..Figure::default()
        };
        let mut fig = fig;
        fig.series.clear();
        let svg = fig.to_svg();
        assert!(!svg.contains(r#"id="legend""#));
        assert!(fig.layout().entries.is_empty());
    }

    #[test]
    fn reference_lines_are_drawn_inside_the_plot_with_their_class() {
        let fig = Figure {
            series: vec![Series {
                points: vec![(0.0, 0.0), (1.0, 1.0), (2.0, 2.9)],
                ..Series::default()
            }],
            references: vec![
                Reference::horizontal(RefKind::Target, vec![std::f64::consts::PI], "θ1 = π"),
                Reference::vertical(RefKind::FinalTime, 2.0, "tf* = 2"),
                Reference::horizontal(RefKind::Bound, vec![1e6], "far away"),
            ],
            ..Figure::default()
        };
        let lay = fig.layout();
        let svg = fig.to_svg();
        let doc = Document::parse(&svg).unwrap();
        let target = with_class(&doc, "ref-target");
        assert_eq!(target.len(), 1);
        let y = num(&target[0], "y1");
        // π is above the data (2.9) and still strictly inside the plot.
        assert!(y > lay.plot.y && y < lay.plot.bottom(), "{y}");
        let tf = with_class(&doc, "ref-final-time");
        assert_eq!(tf.len(), 1);
        let x = num(&tf[0], "x1");
        // tf* is the end of the data: the range is padded so it is not the frame.
        assert!(x > lay.plot.x && x < lay.plot.right() - 5.0, "{x}");
        // Too far to widen the range: listed, not drawn.
        assert!(with_class(&doc, "ref-bound").is_empty());
        assert!(svg.contains("far away (off scale)"));
        assert_eq!(with_class(&doc, "ref").len(), 2);
        let ((_, _), (y0, y1)) = fig.ranges();
        assert!(y0 <= 0.0 && (std::f64::consts::PI..10.0).contains(&y1));
    }

    #[test]
    fn a_reference_partly_off_scale_lists_what_is_not_drawn() {
        let fig = Figure {
            series: vec![curve("data", 10, false)],
            references: vec![Reference::horizontal(
                RefKind::Bound,
                vec![-1e6, 0.5],
                "bounds",
            )],
            ..Figure::default()
        };
        let svg = fig.to_svg();
        let doc = Document::parse(&svg).unwrap();
        let drawn = with_class(&doc, "ref-bound");
        assert_eq!(drawn.len(), 1);
        assert_eq!(num(&drawn[0], "data-value"), 0.5);
        assert!(svg.contains("bounds (off scale: -1e6)"));
    }

    #[test]
    fn a_tolerance_below_the_data_widens_a_log_axis() {
        let fig = Figure {
            series: vec![Series {
                points: (0..30).map(|i| (i as f64, 10f64.powi(-i / 6))).collect(),
                dots: true,
                ..Series::default()
            }],
            references: vec![
                Reference::horizontal(RefKind::Tolerance, vec![1e-9], "tolerance"),
                Reference::horizontal(RefKind::Optimum, vec![1e-40], "absurd"),
            ],
            log_y: true,
            ..Figure::default()
        };
        let ((_, _), (y0, _)) = fig.ranges();
        assert!(y0 < -9.0 && y0 > -12.0, "{y0}");
        let svg = fig.to_svg();
        let doc = Document::parse(&svg).unwrap();
        assert_eq!(with_class(&doc, "ref-tolerance").len(), 1);
        assert!(with_class(&doc, "ref-optimum").is_empty() && svg.contains("absurd (off scale)"));
    }

    #[test]
    fn a_dot_per_point_and_thinned_beyond_max_dots() {
        assert_eq!(dot_indices(0), (vec![], 1));
        assert_eq!(dot_indices(7), ((0..7).collect(), 1));
        assert_eq!(dot_indices(MAX_DOTS).0.len(), MAX_DOTS);
        let (v, k) = dot_indices(3000);
        assert_eq!(k, 15);
        assert!(v.len() <= MAX_DOTS + 1 && v[0] == 0 && *v.last().unwrap() == 2999);
        assert!(v.windows(2).all(|w| w[1] - w[0] <= k));
        let (v, k) = dot_indices(MAX_DOTS + 1);
        assert_eq!((k, v.len(), *v.last().unwrap()), (2, 101, MAX_DOTS));
        for n in [1, 12, MAX_DOTS, 3000] {
            let fig = Figure {
                series: vec![curve("tf", n, true), curve("no dots", n, false)],
                ..Figure::default()
            };
            let svg = fig.to_svg();
            let doc = Document::parse(&svg).unwrap();
            let dots = with_class(&doc, "dot");
            assert_eq!(dots.len(), dot_indices(n).0.len(), "{n}");
            assert!(dots
                .iter()
                .all(|d| d.parent().and_then(|p| p.attribute("id")) == Some("dots-0")));
            assert_eq!(svg.contains("dot every"), n > MAX_DOTS);
        }
    }

    #[test]
    fn labels_wrap_at_spaces() {
        let lines = wrap("one two three four five six seven eight nine ten eleven twelve thirteen fourteen fifteen sixteen", 200.0);
        assert!(lines.len() > 1);
        assert!(lines.iter().all(|l| text_width(l, FONT) <= 200.0));
        assert_eq!(wrap("", 100.0), vec![String::new()]);
        assert_eq!(short(3.0), "3");
        assert_eq!(short(1e-9), "1e-9");
        assert_eq!(short(-2.5e6), "-2.5e6");
        assert_eq!(short(5.56581234), "5.5658");
    }
}
