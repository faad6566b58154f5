//! The paper's figures as SVG and PNG: the switching function `∂H/∂u =
//! λᵀg(x)` with the switching instants marked (Fig. 2), the joint angles
//! (Fig. 3), the torque (Fig. 4), and the learning curve.
//!
//! The SVG is written here (line plots need little); the PNG is the same
//! SVG rendered by `resvg` with the system's fonts (DejaVu on Debian).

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
    /// Logarithmic y axis.
    pub log_y: bool,
    /// Whole-number ticks on the x axis (trial numbers).
    pub integer_x: bool,
}

const W: f64 = 900.0;
const H: f64 = 520.0;
const LEFT: f64 = 90.0;
const RIGHT: f64 = 30.0;
const TOP: f64 = 55.0;
const BOTTOM: f64 = 70.0;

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

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

impl Figure {
    /// The figure as an SVG document.
    pub fn to_svg(&self) -> String {
        let ty = |y: f64| if self.log_y { y.max(1e-300).log10() } else { y };
        let finite: Vec<(f64, f64)> = self
            .series
            .iter()
            .flat_map(|s| s.points.iter().copied())
            .filter(|(x, y)| x.is_finite() && y.is_finite() && (!self.log_y || *y > 0.0))
            .map(|(x, y)| (x, ty(y)))
            .collect();
        let (mut x0, mut x1, mut y0, mut y1) = finite.iter().fold(
            (
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
            ),
            |(a, b, c, d), (x, y)| (a.min(*x), b.max(*x), c.min(*y), d.max(*y)),
        );
        if !x0.is_finite() {
            (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
        }
        if x1 <= x0 {
            x1 = x0 + 1.0;
        }
        let pad = 0.06 * (y1 - y0).max(1e-12);
        let (y0, y1) = if y1 > y0 {
            (y0 - pad, y1 + pad)
        } else {
            (y0 - 1.0, y1 + 1.0)
        };
        let (pw, ph) = (W - LEFT - RIGHT, H - TOP - BOTTOM);
        let sx = |x: f64| LEFT + (x - x0) / (x1 - x0) * pw;
        let sy = |y: f64| TOP + (1.0 - (y - y0) / (y1 - y0)) * ph;
        let mut s = String::new();
        let _ = write!(
            s,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" viewBox="0 0 {W} {H}" font-family="DejaVu Sans, sans-serif">
<rect width="100%" height="100%" fill="white"/>
<text x="{}" y="32" font-size="20" text-anchor="middle">{}</text>
"#,
            W / 2.0,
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
                r##"<line x1="{x:.1}" y1="{TOP}" x2="{x:.1}" y2="{:.1}" stroke="#e4e4e4"/><text x="{x:.1}" y="{:.1}" font-size="14" text-anchor="middle">{}</text>"##,
                TOP + ph,
                TOP + ph + 22.0,
                label(t)
            );
        }
        let yt: Vec<f64> = if self.log_y {
            (y0.ceil() as i64..=y1.floor() as i64)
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
                r##"<line x1="{LEFT}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="#e4e4e4"/><text x="{:.1}" y="{:.1}" font-size="14" text-anchor="end">{text}</text>"##,
                LEFT + pw,
                LEFT - 8.0,
                y + 5.0
            );
        }
        if !self.log_y && y0 < 0.0 && y1 > 0.0 {
            let _ = writeln!(
                s,
                r##"<line x1="{LEFT}" y1="{0:.1}" x2="{1:.1}" y2="{0:.1}" stroke="#888"/>"##,
                sy(0.0),
                LEFT + pw
            );
        }
        for &m in &self.markers {
            let x = sx(m);
            let _ = writeln!(
                s,
                r##"<line x1="{x:.1}" y1="{TOP}" x2="{x:.1}" y2="{:.1}" stroke="#c03030" stroke-dasharray="5,4"/>"##,
                TOP + ph
            );
        }
        for series in &self.series {
            let mut d = String::new();
            let mut prev: Option<(f64, f64)> = None;
            for &(x, y) in &series.points {
                if !(x.is_finite() && y.is_finite()) || (self.log_y && y <= 0.0) {
                    prev = None;
                    continue;
                }
                let (px, py) = (sx(x), sy(ty(y)));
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
            let _ = writeln!(
                s,
                r#"<path d="{d}" fill="none" stroke="{}" stroke-width="2"/>"#,
                series.color
            );
        }
        let _ = writeln!(
            s,
            r##"<rect x="{LEFT}" y="{TOP}" width="{pw}" height="{ph}" fill="none" stroke="#333"/>"##
        );
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{:.1}" font-size="16" text-anchor="middle">{}</text>"#,
            LEFT + pw / 2.0,
            H - 18.0,
            escape(&self.x_label)
        );
        let _ = writeln!(
            s,
            r#"<text x="22" y="{0:.1}" font-size="16" text-anchor="middle" transform="rotate(-90 22 {0:.1})">{1}</text>"#,
            TOP + ph / 2.0,
            escape(&self.y_label)
        );
        // Legend, top right inside the plot.
        let mut entries: Vec<(&str, String, bool)> = self
            .series
            .iter()
            .map(|s| (s.color, s.label.clone(), false))
            .collect();
        if let Some(m) = &self.marker_label {
            entries.push(("#c03030", m.clone(), true));
        }
        let lx = LEFT + pw - 250.0;
        for (i, (color, text, dashed)) in entries.iter().enumerate() {
            let y = TOP + 22.0 + 22.0 * i as f64;
            let dash = if *dashed {
                r#" stroke-dasharray="5,4""#
            } else {
                ""
            };
            let _ = writeln!(
                s,
                r#"<line x1="{lx:.1}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="{color}" stroke-width="2"{dash}/><text x="{:.1}" y="{:.1}" font-size="14">{}</text>"#,
                lx + 30.0,
                lx + 38.0,
                y + 5.0,
                escape(text)
            );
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
                color: "#1f77b4",
                step: false,
            }],
            markers: vec![0.5],
            marker_label: Some("switch".into()),
            log_y: false,
            integer_x: false,
        };
        let svg = fig.to_svg();
        assert!(
            svg.contains("time (s)")
                && svg.contains("angle (rad)")
                && svg.matches("<path").count() == 1
        );
    }
}
