//! A small SVG chart writer for the HTML report: axes with 1–2–5 ticks, lines,
//! points, error bars, histograms, shaded regions and reference lines, in the
//! style of the study plots ([`crate::plot`]: Tableau 10 palette, light grid,
//! sans-serif labels, quadrants I–IV for phase portraits).
//!
//! Unlike [`crate::plot`] (plotters), the output is a plain string that can be
//! inlined into HTML, and every panel records its data→pixel map in
//! `data-x-range`, `data-y-range` and `data-plot-box` attributes, and every
//! line its name in `data-series`, so that a test can read the plotted data
//! back from the SVG. No fonts are embedded: text asks for `sans-serif`.

use std::fmt::Write as _;

use crate::plot::PALETTE;

/// A colour as `#rrggbb`.
pub fn color(i: usize) -> String {
    let c = PALETTE[i % PALETTE.len()];
    format!("#{:02x}{:02x}{:02x}", c.0, c.1, c.2)
}

/// How a point is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    Dot,
    Cross,
}

/// One thing drawn in a panel, in data coordinates.
#[derive(Debug, Clone, PartialEq)]
pub enum Mark {
    /// A polyline through the points, in order.
    Line { name: String, pts: Vec<(f64, f64)>, color: String, dashed: bool, legend: bool },
    /// Points, with optional 1σ error bars in y.
    Points { name: String, pts: Vec<(f64, f64)>, y_err: Option<Vec<f64>>, color: String, shape: Shape, legend: bool },
    /// A histogram: bin edges (n + 1) and counts (n).
    Bars { name: String, edges: Vec<f64>, counts: Vec<f64>, color: String },
    /// A shaded rectangle; infinite edges extend to the axes.
    Region { name: String, x: (f64, f64), y: (f64, f64), color: String },
    /// A vertical reference line.
    VLine { x: f64, label: String, color: String },
    /// A horizontal reference line.
    HLine { y: f64, label: String, color: String },
}

/// One panel.
#[derive(Debug, Clone, PartialEq)]
pub struct Chart {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    /// A second line under the title (e.g. the paper's units).
    pub note: String,
    pub marks: Vec<Mark>,
    /// Axes through the origin, symmetric ranges, quadrant labels I–IV (Fig. 1).
    pub quadrants: bool,
    /// Fixed ranges; `None` takes the data's, padded by 4%.
    pub x_range: Option<(f64, f64)>,
    pub y_range: Option<(f64, f64)>,
    pub size_px: (f64, f64),
    /// Legend in the lower left corner instead of the upper right.
    pub legend_lower_left: bool,
}

impl Chart {
    pub fn new(title: impl Into<String>, x_label: impl Into<String>, y_label: impl Into<String>) -> Self {
        Chart {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            note: String::new(),
            marks: Vec::new(),
            quadrants: false,
            x_range: None,
            y_range: None,
            size_px: (460.0, 340.0),
            legend_lower_left: false,
        }
    }

    pub fn mark(mut self, m: Mark) -> Self {
        self.marks.push(m);
        self
    }
}

/// Panels on a grid, drawn as one SVG.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// File stem in `OUT/figures/` and the element id in the HTML.
    pub name: String,
    pub caption: String,
    pub charts: Vec<Chart>,
    pub cols: usize,
}

/// The plot box inside a panel: left, top, width, height (px).
const MARGIN: (f64, f64, f64, f64) = (74.0, 48.0, 16.0, 46.0); // left, top, right, bottom

/// The pixel map of a panel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    pub x: (f64, f64),
    pub y: (f64, f64),
    /// left, top, width, height of the plot box, px.
    pub bx: (f64, f64, f64, f64),
}

impl Frame {
    pub fn px(&self, x: f64, y: f64) -> (f64, f64) {
        let (l, t, w, h) = self.bx;
        (l + (x - self.x.0) / (self.x.1 - self.x.0) * w, t + h - (y - self.y.0) / (self.y.1 - self.y.0) * h)
    }
    /// The inverse of [`Frame::px`].
    pub fn data(&self, px: f64, py: f64) -> (f64, f64) {
        let (l, t, w, h) = self.bx;
        (self.x.0 + (px - l) / w * (self.x.1 - self.x.0), self.y.0 + (t + h - py) / h * (self.y.1 - self.y.0))
    }
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

fn finite_span(v: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for x in v.filter(|x| x.is_finite()) {
        lo = lo.min(x);
        hi = hi.max(x);
    }
    (lo <= hi).then_some((lo, hi))
}

fn pad((lo, hi): (f64, f64)) -> (f64, f64) {
    if hi > lo {
        let d = 0.04 * (hi - lo);
        (lo - d, hi + d)
    } else {
        let d = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
        (lo - d, hi + d)
    }
}

/// The data ranges of a chart.
pub fn ranges(c: &Chart) -> ((f64, f64), (f64, f64)) {
    let mut xs = Vec::new();
    let mut ys = Vec::new();
    for m in &c.marks {
        match m {
            Mark::Line { pts, .. } => {
                xs.extend(pts.iter().map(|p| p.0));
                ys.extend(pts.iter().map(|p| p.1));
            }
            Mark::Points { pts, y_err, .. } => {
                xs.extend(pts.iter().map(|p| p.0));
                match y_err {
                    Some(e) => {
                        ys.extend(pts.iter().zip(e).flat_map(|(p, e)| [p.1 - e.abs(), p.1 + e.abs()]));
                    }
                    None => ys.extend(pts.iter().map(|p| p.1)),
                }
            }
            Mark::Bars { edges, counts, .. } => {
                xs.extend(edges.iter().copied());
                ys.push(0.0);
                ys.extend(counts.iter().copied());
            }
            Mark::Region { .. } => {}
            Mark::VLine { x, .. } => xs.push(*x),
            Mark::HLine { y, .. } => ys.push(*y),
        }
    }
    let x = c.x_range.unwrap_or_else(|| pad(finite_span(xs.into_iter()).unwrap_or((0.0, 1.0))));
    let y = c.y_range.unwrap_or_else(|| pad(finite_span(ys.into_iter()).unwrap_or((0.0, 1.0))));
    if c.quadrants {
        let ax = x.0.abs().max(x.1.abs());
        let ay = y.0.abs().max(y.1.abs());
        ((-ax, ax), (-ay, ay))
    } else {
        (x, y)
    }
}

/// Tick positions on 1–2–5 steps, about `n` of them.
pub fn ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    let span = hi - lo;
    if !(span.is_finite() && span > 0.0) {
        return vec![lo];
    }
    let raw = span / n.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0].iter().map(|m| m * mag).find(|s| *s >= raw).unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last).map(|k| k as f64 * step).map(|v| if v.abs() < 1e-12 * step { 0.0 } else { v }).collect()
}

/// A compact tick label: plain for 1e-3 ≤ |v| < 1e4, else scientific.
pub fn tick_label(v: f64, step: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if (1e-3..1e4).contains(&a) && step >= 1e-4 {
        let dec = (-step.log10().floor()).max(0.0) as usize;
        format!("{v:.dec$}")
    } else {
        let e = a.log10().floor() as i32;
        let m = v / 10f64.powi(e);
        let sig = ((step / 10f64.powi(e)).log10().floor()).min(0.0).abs() as usize;
        format!("{m:.sig$}e{e}")
    }
}

fn fmt_pt(o: &mut String, (x, y): (f64, f64)) {
    fixed(o, x, 2);
    o.push(',');
    fixed(o, y, 2);
    o.push(' ');
}

/// Append `x` as `format!("{x:.dec$}")` would, for `dec` 1 or 2 (the
/// per-point coordinates of lines and marks): the digits of `|x| · 10^dec`
/// rounded, taken from the product where it is not within 1e-4 of a tie
/// (there the product's rounding error, < 1e-5 below 1e9, cannot change the
/// rounding of the exact value); anything else (ties, large, not finite) is
/// formatted by `write!`. Same bytes, without the exact decimal expansion.
fn fixed(o: &mut String, x: f64, dec: usize) {
    let scale = if dec == 1 { 10.0 } else { 100.0 };
    let a = x.abs();
    let y = a * scale;
    let fl = y.floor();
    let frac = y - fl;
    if (dec == 1 || dec == 2) && a < 1e9 && (frac - 0.5).abs() > 1e-4 {
        let n = (if frac > 0.5 { fl + 1.0 } else { fl }) as u64;
        let div = if dec == 1 { 10 } else { 100 };
        if x.is_sign_negative() {
            o.push('-');
        }
        let _ = write!(o, "{}.{:0dec$}", n / div, n % div);
    } else {
        let _ = write!(o, "{x:.dec$}");
    }
}

/// Draw one panel at (x0, y0) in the figure, as a nested `<svg>`.
fn chart_svg(o: &mut String, c: &Chart, x0: f64, y0: f64, clip: &str) {
    let (w, h) = c.size_px;
    let (ml, mt, mr, mb) = MARGIN;
    let (xr, yr) = ranges(c);
    let f = Frame { x: xr, y: yr, bx: (ml, mt, w - ml - mr, h - mt - mb) };
    let (l, t, bw, bh) = f.bx;
    let _ = writeln!(
        o,
        r#"<svg class="panel" x="{x0}" y="{y0}" width="{w}" height="{h}" viewBox="0 0 {w} {h}" data-x-range="{:e} {:e}" data-y-range="{:e} {:e}" data-plot-box="{l} {t} {bw} {bh}">"#,
        xr.0, xr.1, yr.0, yr.1
    );
    let _ =
        writeln!(o, r#"<text x="{:.1}" y="18" text-anchor="middle" font-size="14">{}</text>"#, w / 2.0, esc(&c.title));
    if !c.note.is_empty() {
        let _ = writeln!(
            o,
            r##"<text x="{:.1}" y="34" text-anchor="middle" font-size="11" fill="#555">{}</text>"##,
            w / 2.0,
            esc(&c.note)
        );
    }
    let _ = writeln!(o, r##"<rect x="{l}" y="{t}" width="{bw}" height="{bh}" fill="#fff" stroke="#444"/>"##);
    let _ = writeln!(o, r#"<clipPath id="{clip}"><rect x="{l}" y="{t}" width="{bw}" height="{bh}"/></clipPath>"#);
    // Grid and ticks.
    let xt = ticks(xr.0, xr.1, 6);
    let yt = ticks(yr.0, yr.1, 5);
    let xstep = if xt.len() > 1 { xt[1] - xt[0] } else { xr.1 - xr.0 };
    let ystep = if yt.len() > 1 { yt[1] - yt[0] } else { yr.1 - yr.0 };
    for v in &xt {
        let (px, _) = f.px(*v, yr.0);
        let _ = writeln!(
            o,
            r##"<line x1="{px:.2}" y1="{t}" x2="{px:.2}" y2="{:.2}" stroke="#ebebeb"/><text x="{px:.2}" y="{:.2}" text-anchor="middle" font-size="11">{}</text>"##,
            t + bh,
            t + bh + 14.0,
            tick_label(*v, xstep)
        );
    }
    for v in &yt {
        let (_, py) = f.px(xr.0, *v);
        let _ = writeln!(
            o,
            r##"<line x1="{l}" y1="{py:.2}" x2="{:.2}" y2="{py:.2}" stroke="#ebebeb"/><text x="{:.2}" y="{:.2}" text-anchor="end" font-size="11">{}</text>"##,
            l + bw,
            l - 4.0,
            py + 4.0,
            tick_label(*v, ystep)
        );
    }
    let _ = writeln!(
        o,
        r#"<text x="{:.1}" y="{:.1}" text-anchor="middle" font-size="12">{}</text>"#,
        l + bw / 2.0,
        h - 8.0,
        esc(&c.x_label)
    );
    let _ = writeln!(
        o,
        r#"<text transform="translate(14 {:.1}) rotate(-90)" text-anchor="middle" font-size="12">{}</text>"#,
        t + bh / 2.0,
        esc(&c.y_label)
    );
    let _ = writeln!(o, r#"<g clip-path="url(#{clip})">"#);
    let mut legend: Vec<(String, String, bool)> = Vec::new();
    for m in &c.marks {
        match m {
            Mark::Region { name, x, y, color } => {
                let cx = |v: f64| v.clamp(xr.0, xr.1);
                let cy = |v: f64| v.clamp(yr.0, yr.1);
                let (ax, ay) = f.px(cx(x.0), cy(y.1));
                let (bx, by) = f.px(cx(x.1), cy(y.0));
                if bx > ax && by > ay {
                    let _ = writeln!(
                        o,
                        r#"<rect class="region" data-series="{}" x="{ax:.2}" y="{ay:.2}" width="{:.2}" height="{:.2}" fill="{color}" fill-opacity="0.16"/>"#,
                        esc(name),
                        bx - ax,
                        by - ay
                    );
                    if bx - ax > 7.0 * name.chars().count() as f64 {
                        let _ = writeln!(
                            o,
                            r#"<text x="{:.1}" y="{:.1}" text-anchor="middle" font-size="11" fill="{color}">{}</text>"#,
                            (ax + bx) / 2.0,
                            by - 6.0,
                            esc(name)
                        );
                    }
                }
            }
            Mark::Bars { name, edges, counts, color } => {
                let _ =
                    writeln!(o, r#"<g class="bars" data-series="{}" fill="{color}" fill-opacity="0.7">"#, esc(name));
                for (i, n) in counts.iter().enumerate() {
                    let (ax, ay) = f.px(edges[i], *n);
                    let (bx, by) = f.px(edges[i + 1], 0.0);
                    let _ = writeln!(
                        o,
                        r#"<rect x="{ax:.2}" y="{ay:.2}" width="{:.2}" height="{:.2}"/>"#,
                        (bx - ax).max(0.0),
                        (by - ay).max(0.0)
                    );
                }
                let _ = writeln!(o, "</g>");
            }
            _ => {}
        }
    }
    if c.quadrants {
        let (ax, ay) = f.px(xr.0, 0.0);
        let (bx, _) = f.px(xr.1, 0.0);
        let (cx, cy) = f.px(0.0, yr.1);
        let (_, dy) = f.px(0.0, yr.0);
        let _ = writeln!(
            o,
            r##"<line x1="{ax:.2}" y1="{ay:.2}" x2="{bx:.2}" y2="{ay:.2}" stroke="#666"/><line x1="{cx:.2}" y1="{cy:.2}" x2="{cx:.2}" y2="{dy:.2}" stroke="#666"/>"##
        );
        for (name, fx, fy) in [("I", 0.85, 0.85), ("II", -0.85, 0.85), ("III", -0.85, -0.85), ("IV", 0.85, -0.85)] {
            let (px, py) = f.px(fx * xr.1, fy * yr.1);
            let _ = writeln!(
                o,
                r##"<text class="quadrant" x="{px:.1}" y="{:.1}" text-anchor="middle" font-size="20" fill="#777">{name}</text>"##,
                py + 7.0
            );
        }
    }
    for m in &c.marks {
        match m {
            Mark::Line { name, pts, color, dashed, legend: lg } => {
                let mut p = String::new();
                for q in pts.iter().filter(|q| q.0.is_finite() && q.1.is_finite()) {
                    fmt_pt(&mut p, f.px(q.0, q.1));
                }
                let dash = if *dashed { r#" stroke-dasharray="6 4""# } else { "" };
                let _ = writeln!(
                    o,
                    r#"<polyline data-series="{}" points="{}" fill="none" stroke="{color}" stroke-width="1.4"{dash}/>"#,
                    esc(name),
                    p.trim_end()
                );
                if *lg {
                    legend.push((name.clone(), color.clone(), false));
                }
            }
            Mark::Points { name, pts, y_err, color, shape, legend: lg } => {
                // One path for the error bars and one for the marks (dots are
                // zero-length segments with round caps): compact for large tables.
                let mut bars = String::new();
                let mut marks = String::new();
                for (i, q) in pts.iter().enumerate().filter(|(_, q)| q.0.is_finite() && q.1.is_finite()) {
                    let (px, py) = f.px(q.0, q.1);
                    if let Some(e) = y_err.as_ref().and_then(|e| e.get(i)).filter(|e| e.is_finite() && **e > 0.0) {
                        let (_, lo) = f.px(q.0, q.1 - e);
                        let (_, hi) = f.px(q.0, q.1 + e);
                        bars.push('M');
                        fixed(&mut bars, px, 1);
                        bars.push(' ');
                        fixed(&mut bars, lo, 1);
                        bars.push('V');
                        fixed(&mut bars, hi, 1);
                    }
                    match shape {
                        Shape::Dot => {
                            marks.push('M');
                            fixed(&mut marks, px, 2);
                            marks.push(' ');
                            fixed(&mut marks, py, 2);
                            marks.push_str("h0");
                        }
                        Shape::Cross => {
                            marks.push('M');
                            fixed(&mut marks, px - 3.5, 2);
                            marks.push(' ');
                            fixed(&mut marks, py - 3.5, 2);
                            marks.push_str("l7 7m0 -7l-7 7");
                        }
                    }
                }
                let _ = writeln!(o, r#"<g class="points" data-series="{}" fill="none" stroke="{color}">"#, esc(name));
                if !bars.is_empty() {
                    let _ =
                        writeln!(o, r#"<path class="errorbars" d="{bars}" stroke-opacity="0.4" stroke-width="1"/>"#);
                }
                let (width, cap) = match shape {
                    Shape::Dot => ("4", "round"),
                    Shape::Cross => ("2", "butt"),
                };
                let _ =
                    writeln!(o, r#"<path class="marks" d="{marks}" stroke-width="{width}" stroke-linecap="{cap}"/>"#);
                let _ = writeln!(o, "</g>");
                if *lg {
                    legend.push((name.clone(), color.clone(), true));
                }
            }
            Mark::VLine { x, label, color } => {
                let (px, py0) = f.px(*x, yr.1);
                let (_, py1) = f.px(*x, yr.0);
                let _ = writeln!(
                    o,
                    r#"<line class="vline" data-series="{}" x1="{px:.2}" y1="{py0:.2}" x2="{px:.2}" y2="{py1:.2}" stroke="{color}" stroke-dasharray="5 3"/>"#,
                    esc(label)
                );
            }
            Mark::HLine { y, label, color } => {
                let (px0, py) = f.px(xr.0, *y);
                let (px1, _) = f.px(xr.1, *y);
                let _ = writeln!(
                    o,
                    r#"<line class="hline" data-series="{}" x1="{px0:.2}" y1="{py:.2}" x2="{px1:.2}" y2="{py:.2}" stroke="{color}" stroke-dasharray="5 3"/>"#,
                    esc(label)
                );
            }
            _ => {}
        }
    }
    let _ = writeln!(o, "</g>");
    // Legend, top right inside the box (at most 8 entries).
    let shown = legend.len().min(8);
    for (i, (name, col, dot)) in legend.iter().take(8).enumerate() {
        let (x, y) = if c.legend_lower_left {
            let w = 7.0 * legend.iter().map(|e| e.0.chars().count()).max().unwrap_or(0) as f64 + 34.0;
            (l + w, t + bh - 8.0 - 15.0 * (shown - 1 - i) as f64)
        } else {
            (l + bw - 8.0, t + 14.0 + 15.0 * i as f64)
        };
        let sym = if *dot {
            format!(r#"<circle cx="{:.1}" cy="{:.1}" r="3" fill="{col}"/>"#, x - 9.0, y - 4.0)
        } else {
            format!(
                r#"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="{col}" stroke-width="2"/>"#,
                x - 18.0,
                y - 4.0,
                x,
                y - 4.0
            )
        };
        let _ = writeln!(
            o,
            r##"{sym}<text x="{:.1}" y="{y:.1}" text-anchor="end" font-size="11" fill="#222">{}</text>"##,
            x - 22.0,
            esc(name)
        );
    }
    let _ = writeln!(o, "</svg>");
}

/// The whole figure as a standalone SVG document (no XML declaration, so
/// that it also inlines into HTML).
pub fn figure_svg(fig: &Figure) -> String {
    let cols = fig.cols.max(1).min(fig.charts.len().max(1));
    let rows = fig.charts.len().div_ceil(cols).max(1);
    let cw = fig.charts.iter().map(|c| c.size_px.0).fold(0.0, f64::max);
    let ch = fig.charts.iter().map(|c| c.size_px.1).fold(0.0, f64::max);
    let (w, h) = (cw * cols as f64, ch * rows as f64);
    let mut o = String::with_capacity(16_384);
    let _ = writeln!(
        o,
        r#"<svg xmlns="http://www.w3.org/2000/svg" class="figure" id="fig-{}" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="DejaVu Sans, Verdana, sans-serif" role="img" aria-label="{}">"#,
        esc(&fig.name),
        esc(&fig.caption)
    );
    let _ = writeln!(o, r##"<rect width="{w}" height="{h}" fill="#fff"/>"##);
    for (i, c) in fig.charts.iter().enumerate() {
        let clip = format!("clip-{}-{i}", fig.name);
        chart_svg(&mut o, c, cw * (i % cols) as f64, ch * (i / cols) as f64, &clip);
    }
    o.push_str("</svg>\n");
    o
}

#[cfg(test)]
mod tests {
    #[test]
    fn fixed_is_format_precision() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut xs: Vec<f64> =
            vec![0.0, -0.0, 0.005, -0.005, 0.015, 0.125, -0.125, 2.675, 1.005, 0.05, 0.45, 1e9, -1e9, 1e12];
        xs.extend([f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -1e-300, 999.995, 999.9999]);
        for k in -100_000..100_000 {
            xs.push(k as f64 / 8.0);
            xs.push(k as f64 / 200.0);
            xs.push(k as f64 / 20.0 + 0.0049999999999);
        }
        for _ in 0..200_000 {
            let u: f64 = rng.random();
            xs.push((u - 0.5) * 2000.0);
            xs.push((u - 0.5) * 1e-3);
            xs.push((u - 0.5) * 1e10);
        }
        for x in xs {
            for dec in [1, 2] {
                let mut o = String::new();
                super::fixed(&mut o, x, dec);
                assert_eq!(o, format!("{x:.dec$}"), "{x:e} .{dec}");
            }
        }
    }

    use super::*;

    #[test]
    fn ticks_are_round_and_inside() {
        let t = ticks(-0.013, 0.027, 5);
        assert_eq!(t, vec![-0.01, 0.0, 0.01, 0.02]);
        assert!(ticks(3.0, 3.0, 5).len() == 1);
    }

    #[test]
    fn frame_round_trips() {
        let f = Frame { x: (-2.0, 6.0), y: (1e-3, 5e-3), bx: (70.0, 40.0, 300.0, 200.0) };
        let (px, py) = f.px(1.5, 2e-3);
        let (x, y) = f.data(px, py);
        assert!((x - 1.5).abs() < 1e-12 && (y - 2e-3).abs() < 1e-15);
        // y grows upwards.
        assert!(f.px(0.0, 4e-3).1 < py);
    }
}
