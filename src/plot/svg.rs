//! The SVG output of the chart model: [`render`] writes a [`Figure`] as one
//! standalone SVG document (no XML declaration, so that it also inlines into
//! HTML), [`render_heatmaps`] the heat maps. Tableau 10 palette, light grid,
//! sans-serif labels (no fonts embedded), quadrants I–IV for phase portraits.
//!
//! Every panel records its data→pixel map in `data-x-range`, `data-y-range`
//! (plotted coordinates: log10 of the value on a log axis, marked by
//! `data-x-scale="log"`) and `data-plot-box`, and every mark its name in
//! `data-series`, so that a test can read the plotted data back. Point
//! coordinates are written with a fixed number of decimals by [`fixed`].

use std::fmt::Write as _;

use super::ticks::AxisTicks;
use super::{Chart, Figure, HeatMap, LegendPlace, Mark, Scale, Shape, hex, tr, viridis};

/// The plot box inside a panel: left, top, right, bottom margins (px).
const MARGIN: (f64, f64, f64, f64) = (74.0, 48.0, 16.0, 46.0);
/// Width kept right of the plot box for a colour bar (px).
const COLORBAR_W: f64 = 80.0;
/// Colour steps of the viridis scale in a [`Mark::Colored`].
const COLOR_STEPS: usize = 16;

/// The pixel map of a panel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlotArea {
    pub x: (f64, f64),
    pub y: (f64, f64),
    /// left, top, width, height of the plot box, px.
    pub bx: (f64, f64, f64, f64),
}

impl PlotArea {
    pub fn px(&self, x: f64, y: f64) -> (f64, f64) {
        let (l, t, w, h) = self.bx;
        (l + (x - self.x.0) / (self.x.1 - self.x.0) * w, t + h - (y - self.y.0) / (self.y.1 - self.y.0) * h)
    }
    /// The inverse of [`PlotArea::px`].
    pub fn data(&self, px: f64, py: f64) -> (f64, f64) {
        let (l, t, w, h) = self.bx;
        (self.x.0 + (px - l) / w * (self.x.1 - self.x.0), self.y.0 + (t + h - py) / h * (self.y.1 - self.y.0))
    }
}

/// Text escaped for XML and HTML (`&`, `<`, `>`, `"`).
pub fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// The legend's width for these names (px): about 6.5 px a character at
/// 11 px, and the symbol.
fn legend_width(names: &[&str]) -> f64 {
    6.5 * names.iter().map(|n| n.chars().count()).max().unwrap_or(0) as f64 + 34.0
}

/// How a legend entry's symbol is drawn.
#[derive(Clone, Copy, PartialEq)]
enum Sym {
    Line,
    Dashed,
    Dot,
    Cross,
    Area,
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
    let (sx, sy) = (c.x_scale, c.y_scale);
    let legend_names: Vec<&str> = c
        .marks
        .iter()
        .filter(|m| match m {
            Mark::Line { legend, .. }
            | Mark::Points { legend, .. }
            | Mark::VLine { legend, .. }
            | Mark::HLine { legend, .. } => *legend,
            Mark::Region { .. } => true,
            _ => false,
        })
        .map(Mark::name)
        .take(8)
        .collect();
    let bar = c.marks.iter().find_map(|m| match m {
        Mark::Colored { range, scale_label, .. } => Some((*range, scale_label.clone())),
        _ => None,
    });
    let (ml, mt, mut mr, mb) = MARGIN;
    if bar.is_some() {
        mr += COLORBAR_W;
    }
    let outside = c.legend == LegendPlace::Outside && !legend_names.is_empty();
    if outside {
        mr += legend_width(&legend_names);
    }
    let (xr, yr) = c.ranges();
    let f = PlotArea { x: xr, y: yr, bx: (ml, mt, w - ml - mr, h - mt - mb) };
    let (l, t, bw, bh) = f.bx;
    let p = |x: f64, y: f64| f.px(tr(sx, x), tr(sy, y));
    let mut scales = String::new();
    for (axis, s) in [("x", sx), ("y", sy)] {
        if s == Scale::Log {
            let _ = write!(scales, r#" data-{axis}-scale="log""#);
        }
    }
    let _ = writeln!(
        o,
        r#"<svg class="panel" x="{x0}" y="{y0}" width="{w}" height="{h}" viewBox="0 0 {w} {h}" data-x-range="{:e} {:e}" data-y-range="{:e} {:e}" data-plot-box="{l} {t} {bw} {bh}"{scales}>"#,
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
    let xt = AxisTicks::new(sx, xr.0, xr.1, 6);
    let yt = AxisTicks::new(sy, yr.0, yr.1, 5);
    for (v, label) in xt.pos.iter().zip(&xt.labels) {
        let (px, _) = f.px(*v, yr.0);
        let _ = writeln!(
            o,
            r##"<line x1="{px:.2}" y1="{t}" x2="{px:.2}" y2="{:.2}" stroke="#ebebeb"/><text x="{px:.2}" y="{:.2}" text-anchor="middle" font-size="11">{label}</text>"##,
            t + bh,
            t + bh + 14.0,
        );
    }
    for (v, label) in yt.pos.iter().zip(&yt.labels) {
        let (_, py) = f.px(xr.0, *v);
        let _ = writeln!(
            o,
            r##"<line x1="{l}" y1="{py:.2}" x2="{:.2}" y2="{py:.2}" stroke="#ebebeb"/><text x="{:.2}" y="{:.2}" text-anchor="end" font-size="11">{label}</text>"##,
            l + bw,
            l - 4.0,
            py + 4.0,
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
    let mut legend: Vec<(String, String, Sym)> = Vec::new();
    // Areas first: regions, bands, bars.
    for m in &c.marks {
        match m {
            Mark::Region { name, x, y, color } => {
                let cx = |v: f64| tr(sx, v).clamp(xr.0, xr.1);
                let cy = |v: f64| tr(sy, v).clamp(yr.0, yr.1);
                let (ax, ay) = f.px(cx(x.0), cy(y.1));
                let (bx, by) = f.px(cx(x.1), cy(y.0));
                legend.push((name.clone(), color.clone(), Sym::Area));
                if bx > ax && by > ay {
                    let _ = writeln!(
                        o,
                        r#"<rect class="region" data-series="{}" x="{ax:.2}" y="{ay:.2}" width="{:.2}" height="{:.2}" fill="{color}" fill-opacity="0.16"/>"#,
                        esc(name),
                        bx - ax,
                        by - ay
                    );
                    if bx - ax > 6.5 * name.chars().count() as f64 {
                        let _ = writeln!(
                            o,
                            r#"<text class="region-label" x="{:.1}" y="{:.1}" text-anchor="middle" font-size="11" fill="{color}">{}</text>"#,
                            (ax + bx) / 2.0,
                            by - 6.0,
                            esc(name)
                        );
                    }
                }
            }
            Mark::Band { name, x, lo, hi, color } => {
                let mut d = String::new();
                let edge = x.iter().zip(lo).chain(x.iter().zip(hi).rev());
                for (x, y) in edge.filter(|(x, y)| tr(sx, **x).is_finite() && tr(sy, **y).is_finite()) {
                    d.push(if d.is_empty() { 'M' } else { 'L' });
                    let (px, py) = p(*x, *y);
                    fixed(&mut d, px, 2);
                    d.push(' ');
                    fixed(&mut d, py, 2);
                }
                if !d.is_empty() {
                    let _ = writeln!(
                        o,
                        r#"<path class="band" data-series="{}" d="{d}Z" fill="{color}" fill-opacity="0.2" stroke="none"/>"#,
                        esc(name)
                    );
                }
            }
            Mark::Bars { name, edges, counts, color } => {
                let _ =
                    writeln!(o, r#"<g class="bars" data-series="{}" fill="{color}" fill-opacity="0.7">"#, esc(name));
                for (i, n) in counts.iter().enumerate() {
                    let (ax, ay) = p(edges[i], *n);
                    let (bx, by) = p(edges[i + 1], 0.0);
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
    let error_bars = |pts: &[(f64, f64)], y_err: &Option<Vec<f64>>| -> String {
        let mut bars = String::new();
        for (i, q) in pts.iter().enumerate() {
            let (px, py) = p(q.0, q.1);
            let Some(e) = y_err.as_ref().and_then(|e| e.get(i)).filter(|e| e.is_finite() && **e > 0.0) else {
                continue;
            };
            let (_, lo) = p(q.0, q.1 - e);
            let (_, hi) = p(q.0, q.1 + e);
            if px.is_finite() && py.is_finite() && lo.is_finite() && hi.is_finite() {
                bars.push('M');
                fixed(&mut bars, px, 1);
                bars.push(' ');
                fixed(&mut bars, lo, 1);
                bars.push('V');
                fixed(&mut bars, hi, 1);
            }
        }
        bars
    };
    let dot = |marks: &mut String, (px, py): (f64, f64)| {
        marks.push('M');
        fixed(marks, px, 2);
        marks.push(' ');
        fixed(marks, py, 2);
        marks.push_str("h0");
    };
    for m in &c.marks {
        match m {
            Mark::Line { name, pts, color, dashed, dots, legend: lg } => {
                let mut line = String::new();
                let mut marks = String::new();
                for q in pts.iter().map(|q| p(q.0, q.1)).filter(|q| q.0.is_finite() && q.1.is_finite()) {
                    fmt_pt(&mut line, q);
                    if *dots {
                        dot(&mut marks, q);
                    }
                }
                let dash = if *dashed { r#" stroke-dasharray="6 4""# } else { "" };
                let _ = writeln!(
                    o,
                    r#"<polyline data-series="{}" points="{}" fill="none" stroke="{color}" stroke-width="1.4"{dash}/>"#,
                    esc(name),
                    line.trim_end()
                );
                if !marks.is_empty() {
                    let _ = writeln!(
                        o,
                        r#"<path class="marks" data-series="{}" d="{marks}" fill="none" stroke="{color}" stroke-width="4" stroke-linecap="round"/>"#,
                        esc(name)
                    );
                }
                if *lg {
                    legend.push((name.clone(), color.clone(), if *dashed { Sym::Dashed } else { Sym::Line }));
                }
            }
            Mark::Points { name, pts, y_err, color, shape, legend: lg } => {
                // One path for the error bars and one for the marks (dots are
                // zero-length segments with round caps): compact for large tables.
                let bars = error_bars(pts, y_err);
                let mut marks = String::new();
                for q in pts.iter().map(|q| p(q.0, q.1)).filter(|q| q.0.is_finite() && q.1.is_finite()) {
                    match shape {
                        Shape::Dot => dot(&mut marks, q),
                        Shape::Cross => {
                            marks.push('M');
                            fixed(&mut marks, q.0 - 3.5, 2);
                            marks.push(' ');
                            fixed(&mut marks, q.1 - 3.5, 2);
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
                    let sym = if *shape == Shape::Cross { Sym::Cross } else { Sym::Dot };
                    legend.push((name.clone(), color.clone(), sym));
                }
            }
            Mark::Colored { name, pts, values, range, y_err, .. } => {
                // One path per colour step.
                let bars = error_bars(pts, y_err);
                let mut steps = vec![String::new(); COLOR_STEPS];
                for (q, v) in pts.iter().zip(values) {
                    let q = p(q.0, q.1);
                    if q.0.is_finite() && q.1.is_finite() {
                        let u = (v - range.0) / (range.1 - range.0);
                        let k = ((u * COLOR_STEPS as f64).floor().max(0.0) as usize).min(COLOR_STEPS - 1);
                        dot(&mut steps[k], q);
                    }
                }
                let _ = writeln!(o, r#"<g class="points" data-series="{}" fill="none">"#, esc(name));
                if !bars.is_empty() {
                    let _ = writeln!(
                        o,
                        r##"<path class="errorbars" d="{bars}" stroke="#999" stroke-opacity="0.5" stroke-width="1"/>"##
                    );
                }
                for (k, d) in steps.iter().enumerate().filter(|(_, d)| !d.is_empty()) {
                    let col = hex(viridis((k as f64 + 0.5) / COLOR_STEPS as f64));
                    let _ = writeln!(
                        o,
                        r#"<path class="marks" d="{d}" stroke="{col}" stroke-width="4" stroke-linecap="round"/>"#
                    );
                }
                let _ = writeln!(o, "</g>");
            }
            Mark::VLine { x, label, color, legend: lg } => {
                let (px, py0) = f.px(tr(sx, *x), yr.1);
                let (_, py1) = f.px(tr(sx, *x), yr.0);
                let _ = writeln!(
                    o,
                    r#"<line class="vline" data-series="{}" x1="{px:.2}" y1="{py0:.2}" x2="{px:.2}" y2="{py1:.2}" stroke="{color}" stroke-dasharray="5 3"/>"#,
                    esc(label)
                );
                if *lg {
                    legend.push((label.clone(), color.clone(), Sym::Dashed));
                }
            }
            Mark::HLine { y, label, color, legend: lg } => {
                let (px0, py) = f.px(xr.0, tr(sy, *y));
                let (px1, _) = f.px(xr.1, tr(sy, *y));
                let _ = writeln!(
                    o,
                    r#"<line class="hline" data-series="{}" x1="{px0:.2}" y1="{py:.2}" x2="{px1:.2}" y2="{py:.2}" stroke="{color}" stroke-dasharray="5 3"/>"#,
                    esc(label)
                );
                if *lg {
                    legend.push((label.clone(), color.clone(), Sym::Dashed));
                }
            }
            _ => {}
        }
    }
    let _ = writeln!(o, "</g>");
    if let Some((range, label)) = &bar {
        colorbar(o, (l + bw + 14.0, t, 12.0, bh), *range, label);
    }
    legend_svg(o, c.legend, &legend, (l, t, bw, bh), if bar.is_some() { COLORBAR_W } else { 0.0 });
    let _ = writeln!(o, "</svg>");
}

/// The legend (at most 8 entries) of a chart whose plot box is `bx`;
/// `skip` px right of the box are taken (by a colour bar).
fn legend_svg(
    o: &mut String,
    place: LegendPlace,
    legend: &[(String, String, Sym)],
    bx: (f64, f64, f64, f64),
    skip: f64,
) {
    let (l, t, bw, bh) = bx;
    let shown = legend.len().min(8);
    let names: Vec<&str> = legend.iter().take(8).map(|e| e.0.as_str()).collect();
    let lw = legend_width(&names);
    let mut first = true;
    for (i, (name, col, sym)) in legend.iter().take(8).enumerate() {
        // (x, y): the right end of the symbol; the text ends 22 px left of it,
        // or, outside the box, the symbol comes first and the text after it.
        let (x, y) = match place {
            LegendPlace::UpperRight => (l + bw - 8.0, t + 14.0 + 15.0 * i as f64),
            LegendPlace::UpperLeft => (l + lw, t + 14.0 + 15.0 * i as f64),
            LegendPlace::LowerLeft => (l + lw, t + bh - 8.0 - 15.0 * (shown - 1 - i) as f64),
            LegendPlace::Outside => (l + bw + skip + 30.0, t + 14.0 + 15.0 * i as f64),
        };
        let symbol = match sym {
            Sym::Dot => format!(r#"<circle cx="{:.1}" cy="{:.1}" r="3" fill="{col}"/>"#, x - 9.0, y - 4.0),
            Sym::Cross => {
                format!(r#"<path d="M{:.1} {:.1}l7 7m0 -7l-7 7" stroke="{col}" stroke-width="2"/>"#, x - 12.5, y - 7.5)
            }
            Sym::Area => format!(
                r#"<rect x="{:.1}" y="{:.1}" width="18" height="9" fill="{col}" fill-opacity="0.3"/>"#,
                x - 18.0,
                y - 8.5
            ),
            Sym::Line | Sym::Dashed => format!(
                r#"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="{col}" stroke-width="2"{}/>"#,
                x - 18.0,
                y - 4.0,
                x,
                y - 4.0,
                if *sym == Sym::Dashed { r#" stroke-dasharray="5 3""# } else { "" }
            ),
        };
        let (tx, anchor) = if place == LegendPlace::Outside { (x + 6.0, "start") } else { (x - 22.0, "end") };
        if first && place != LegendPlace::Outside {
            // A white box under the entries inside the plot box.
            let _ = writeln!(
                o,
                r##"<rect class="legend" x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="#fff" fill-opacity="0.85" stroke="#bbb"/>"##,
                x - lw + 4.0,
                y - 12.0,
                lw,
                15.0 * shown as f64 + 3.0
            );
        }
        first = false;
        let _ = writeln!(
            o,
            r##"{symbol}<text x="{tx:.1}" y="{y:.1}" text-anchor="{anchor}" font-size="11" fill="#222">{}</text>"##,
            esc(name)
        );
    }
}

/// A vertical viridis colour bar in the box (left, top, width, height), its
/// range ticked on the right and `label` along it.
fn colorbar(o: &mut String, (l, t, w, h): (f64, f64, f64, f64), range: (f64, f64), label: &str) {
    let n = 32;
    let _ = writeln!(o, r#"<g class="colorbar" data-range="{:e} {:e}">"#, range.0, range.1);
    for i in 0..n {
        let y = t + h * (n - 1 - i) as f64 / n as f64;
        let _ = writeln!(
            o,
            r#"<rect x="{l:.1}" y="{y:.2}" width="{w:.1}" height="{:.2}" fill="{}"/>"#,
            h / n as f64 + 0.3,
            hex(viridis((i as f64 + 0.5) / n as f64))
        );
    }
    let ticks = AxisTicks::new(Scale::Linear, range.0, range.1, 4);
    for (v, s) in ticks.pos.iter().zip(&ticks.labels) {
        let y = t + h - (v - range.0) / (range.1 - range.0) * h;
        let _ = writeln!(
            o,
            r##"<line x1="{:.1}" y1="{y:.2}" x2="{:.1}" y2="{y:.2}" stroke="#444"/><text x="{:.1}" y="{:.2}" font-size="10">{s}</text>"##,
            l + w,
            l + w + 3.0,
            l + w + 4.0,
            y + 3.5
        );
    }
    let _ = writeln!(
        o,
        r#"<text transform="translate({:.1} {:.1}) rotate(-90)" text-anchor="middle" font-size="11">{}</text></g>"#,
        l + w + 46.0,
        t + h / 2.0,
        esc(label)
    );
}

/// The whole figure as a standalone SVG document; `data-figure` carries its
/// name (the HTML page gives the id to the enclosing `<figure>`).
pub fn render(fig: &Figure) -> String {
    let (cols, _) = fig.shape();
    let ((cw, ch), (w, h)) = fig.size_px();
    let mut o = String::with_capacity(16_384);
    let _ = writeln!(
        o,
        r#"<svg xmlns="http://www.w3.org/2000/svg" class="figure" data-figure="{}" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="DejaVu Sans, Verdana, sans-serif" role="img" aria-label="{}">"#,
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

/// Heat maps side by side as one standalone SVG document: each a grid of
/// cells on the viridis scale (NaN grey) with its colour bar.
pub fn render_heatmaps(maps: &[HeatMap]) -> String {
    let (cw, ch) = (760.0, 640.0);
    let w = cw * maps.len() as f64;
    let mut o = String::new();
    let _ = writeln!(
        o,
        r#"<svg xmlns="http://www.w3.org/2000/svg" class="figure" width="{w}" height="{ch}" viewBox="0 0 {w} {ch}" font-family="DejaVu Sans, Verdana, sans-serif">"#
    );
    let _ = writeln!(o, r##"<rect width="{w}" height="{ch}" fill="#fff"/>"##);
    for (k, m) in maps.iter().enumerate() {
        let (vmin, vmax) = m.color_range();
        let (hx, hy) = m.half_cell();
        let (nx, ny) = (m.x.len(), m.y.len());
        let mut c = Chart::new(m.title.clone(), m.x_label.clone(), m.y_label.clone());
        c.x_range = Some((m.x[0] - hx, m.x[nx - 1] + hx));
        c.y_range = Some((m.y[0] - hy, m.y[ny - 1] + hy));
        c.size_px = (cw, ch);
        // The frame and axes of an empty chart, the cells drawn into it.
        c.marks.push(Mark::Colored {
            name: String::new(),
            pts: Vec::new(),
            values: Vec::new(),
            range: (vmin, vmax),
            scale_label: m.colorbar_label.clone(),
            y_err: None,
        });
        let mut panel = String::new();
        chart_svg(&mut panel, &c, cw * k as f64, 0.0, &format!("clip-map-{k}"));
        let (xr, yr) = c.ranges();
        let (ml, mt, mr, mb) = MARGIN;
        let f = PlotArea { x: xr, y: yr, bx: (ml, mt, cw - ml - mr - COLORBAR_W, ch - mt - mb) };
        let mut cells = format!("<g class=\"cells\" clip-path=\"url(#clip-map-{k})\">\n");
        for iy in 0..ny {
            for ix in 0..nx {
                let v = m.values[iy * nx + ix];
                let col = if v.is_finite() { hex(viridis((v - vmin) / (vmax - vmin))) } else { "#bebebe".into() };
                let (ax, ay) = f.px(m.x[ix] - hx, m.y[iy] + hy);
                let (bx, by) = f.px(m.x[ix] + hx, m.y[iy] - hy);
                let _ = writeln!(
                    cells,
                    r#"<rect x="{ax:.2}" y="{ay:.2}" width="{:.2}" height="{:.2}" fill="{col}"/>"#,
                    bx - ax + 0.05,
                    by - ay + 0.05
                );
            }
        }
        cells.push_str("</g>\n");
        // The cells go under the panel's closing tag.
        let end = panel.rfind("</svg>").unwrap_or(panel.len());
        panel.insert_str(end, &cells);
        o.push_str(&panel);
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
    use crate::plot::{color, xy};

    #[test]
    fn coloured_points_have_a_colour_bar_and_an_outside_legend_sits_beside_the_box() {
        let mut c = Chart::new("t", "x", "y")
            .mark(Mark::Colored {
                name: "data".into(),
                pts: xy(&[0.0, 1.0, 2.0], &[1.0, 2.0, 3.0]),
                values: vec![0.0, 0.5, 1.0],
                range: (0.0, 1.0),
                scale_label: "θ [rad]".into(),
                y_err: Some(vec![0.1, 0.1, 0.1]),
            })
            .mark(Mark::line("model", xy(&[0.0, 2.0], &[1.0, 3.0]), color(1)));
        c.legend = LegendPlace::Outside;
        let svg = render(&Figure { name: "n".into(), caption: "c".into(), charts: vec![c.clone()], cols: 1 });
        assert!(svg.contains(r#"class="colorbar""#) && svg.contains("θ [rad]") && svg.contains(r#"data-figure="n""#));
        assert!(!svg.contains(" id=\"n\""));
        // Three colour steps: the low, middle and high ends of viridis.
        assert_eq!(svg.matches(r#"<path class="marks""#).count(), 3);
        let (l, bw) = (MARGIN.0, c.size_px.0 - MARGIN.0 - MARGIN.2 - COLORBAR_W - legend_width(&["model"]));
        let legend_x: f64 = svg
            .split(r#"text-anchor="start""#)
            .next()
            .and_then(|s| s.rsplit("<text x=\"").next())
            .and_then(|s| s.split('"').next())
            .unwrap()
            .parse()
            .unwrap();
        assert!(legend_x > l + bw, "legend at {legend_x}, plot box ends at {}", l + bw);
    }

    #[test]
    fn frame_round_trips() {
        let f = PlotArea { x: (-2.0, 6.0), y: (1e-3, 5e-3), bx: (70.0, 40.0, 300.0, 200.0) };
        let (px, py) = f.px(1.5, 2e-3);
        let (x, y) = f.data(px, py);
        assert!((x - 1.5).abs() < 1e-12 && (y - 2e-3).abs() < 1e-15);
        // y grows upwards.
        assert!(f.px(0.0, 4e-3).1 < py);
    }
}
