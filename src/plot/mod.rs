//! Figures (SVG/PNG via plotters). Never computes physics.
//!
//! The studies hand over plain data — [`Figure`]s of line/point [`Series`]
//! with optional error bands, and [`HeatMap`]s — and this module draws them.
//! The output format follows the extension: `.png` is a bitmap, anything else
//! SVG. Files are written atomically (SVG through
//! [`crate::io::write_atomic`], PNG to a sibling temporary file then renamed).
//!
//! There are no system fonts on CI machines, so DejaVu Sans (Bitstream Vera
//! licence, `assets/fonts/DejaVuSans-LICENSE.txt`) is compiled in and
//! registered with plotters' ab_glyph support as `sans-serif`.

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;

/// The bundled font, DejaVu Sans.
static FONT_BYTES: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
const FONT: &str = "sans-serif";
static REGISTER: Once = Once::new();

/// Why a figure could not be drawn or written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("{path}: cannot draw figure: {message}")]
    Draw { path: PathBuf, message: String },
    #[error("{path}: nothing to plot: {why}")]
    Empty { path: PathBuf, why: String },
    #[error(transparent)]
    Io(#[from] crate::io::IoError),
}

fn register_font() {
    REGISTER.call_once(|| {
        // The bytes are a valid TrueType font compiled into the binary; a
        // failure here would be a build defect, reported at draw time.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES);
    });
}

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mark {
    Line,
    Points,
    LinePoints,
    /// A dashed line (reference curves such as closed forms).
    Dashed,
}

/// One curve.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    pub label: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub mark: Mark,
    /// Lower and upper edges of an error band at each x.
    pub band: Option<(Vec<f64>, Vec<f64>)>,
    /// Palette index; `None` takes the series' position.
    pub color: Option<usize>,
}

impl Series {
    pub fn line(label: impl Into<String>, x: Vec<f64>, y: Vec<f64>) -> Self {
        Series { label: label.into(), x, y, mark: Mark::Line, band: None, color: None }
    }
    pub fn with_mark(mut self, mark: Mark) -> Self {
        self.mark = mark;
        self
    }
    pub fn with_band(mut self, lo: Vec<f64>, hi: Vec<f64>) -> Self {
        self.band = Some((lo, hi));
        self
    }
    pub fn with_color(mut self, i: usize) -> Self {
        self.color = Some(i);
        self
    }
}

/// Axis scaling.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Scale {
    #[default]
    Linear,
    /// log10; non-positive values are dropped.
    Log,
}

/// One panel of a figure.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub x_scale: Scale,
    pub y_scale: Scale,
    pub series: Vec<Series>,
    /// Draw the axes through the origin and mark quadrants I–IV (Fig. 1/2).
    pub quadrants: bool,
    /// Horizontal reference lines (value, label).
    pub hlines: Vec<(f64, String)>,
    /// Vertical reference lines (value, label).
    pub vlines: Vec<(f64, String)>,
}

/// Panels on a grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    pub panels: Vec<Panel>,
    pub cols: usize,
    pub panel_size_px: (u32, u32),
}

impl Figure {
    pub fn new(panels: Vec<Panel>, cols: usize) -> Self {
        Figure { panels, cols: cols.max(1), panel_size_px: (640, 460) }
    }
}

/// A colour-coded grid (Fig. 6): `values[iy * nx + ix]` at `(x[ix], y[iy])`,
/// cell centres on a regular grid. NaN cells are drawn grey.
#[derive(Debug, Clone, PartialEq)]
pub struct HeatMap {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub colorbar_label: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub values: Vec<f64>,
    /// Colour range; `None` takes the finite min..max.
    pub range: Option<(f64, f64)>,
}

/// A qualitative palette (Tableau 10), readable on white.
pub const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Viridis control points (perceptually uniform, colour-blind safe).
const VIRIDIS: [(u8, u8, u8); 9] = [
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

/// The viridis colour at u ∈ [0, 1] (clamped).
pub fn viridis(u: f64) -> RGBColor {
    let u = if u.is_finite() { u.clamp(0.0, 1.0) } else { 0.0 };
    let pos = u * (VIRIDIS.len() - 1) as f64;
    let i = (pos.floor() as usize).min(VIRIDIS.len() - 2);
    let f = pos - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    let mix = |x: u8, y: u8| (x as f64 + (y as f64 - x as f64) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

fn is_png(path: &Path) -> bool {
    path.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("png"))
}

/// Write a figure to `path` (SVG, or PNG for `.png`).
pub fn write_figure(path: &Path, fig: &Figure) -> Result<(), PlotError> {
    register_font();
    if fig.panels.is_empty() {
        return Err(PlotError::Empty { path: path.to_path_buf(), why: "no panels".into() });
    }
    let rows = fig.panels.len().div_ceil(fig.cols);
    let cols = fig.cols.min(fig.panels.len());
    let size = (fig.panel_size_px.0 * cols as u32, fig.panel_size_px.1 * rows as u32);
    let derr = |message: String| PlotError::Draw { path: path.to_path_buf(), message };
    if is_png(path) {
        let tmp = tmp_png(path);
        let res = (|| {
            let root = BitMapBackend::new(&tmp, size).into_drawing_area();
            draw_figure(&root, fig, rows, cols)?;
            root.present().map_err(|e| e.to_string())
        })();
        finish_png(path, &tmp, res.map_err(derr))
    } else {
        let mut s = String::new();
        {
            let root = SVGBackend::with_string(&mut s, size).into_drawing_area();
            draw_figure(&root, fig, rows, cols).map_err(derr)?;
            root.present().map_err(|e| derr(e.to_string()))?;
        }
        crate::io::write_atomic(path, s.as_bytes())?;
        Ok(())
    }
}

/// Write a heat map to `path` (SVG, or PNG for `.png`).
pub fn write_heatmap(path: &Path, maps: &[HeatMap]) -> Result<(), PlotError> {
    register_font();
    if maps.is_empty() || maps.iter().any(|m| m.x.is_empty() || m.y.is_empty()) {
        return Err(PlotError::Empty { path: path.to_path_buf(), why: "empty grid".into() });
    }
    if let Some(m) = maps.iter().find(|m| m.values.len() != m.x.len() * m.y.len()) {
        return Err(PlotError::Draw {
            path: path.to_path_buf(),
            message: format!("{}: {} values for a {}×{} grid", m.title, m.values.len(), m.x.len(), m.y.len()),
        });
    }
    let size = (760 * maps.len() as u32, 640);
    let derr = |message: String| PlotError::Draw { path: path.to_path_buf(), message };
    if is_png(path) {
        let tmp = tmp_png(path);
        let res = (|| {
            let root = BitMapBackend::new(&tmp, size).into_drawing_area();
            draw_heatmaps(&root, maps)?;
            root.present().map_err(|e| e.to_string())
        })();
        finish_png(path, &tmp, res.map_err(derr))
    } else {
        let mut s = String::new();
        {
            let root = SVGBackend::with_string(&mut s, size).into_drawing_area();
            draw_heatmaps(&root, maps).map_err(derr)?;
            root.present().map_err(|e| derr(e.to_string()))?;
        }
        crate::io::write_atomic(path, s.as_bytes())?;
        Ok(())
    }
}

fn tmp_png(path: &Path) -> PathBuf {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path.file_stem().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    dir.join(format!(".{name}.tmp{}.png", std::process::id()))
}

fn finish_png(path: &Path, tmp: &Path, res: Result<(), PlotError>) -> Result<(), PlotError> {
    match res {
        Ok(()) => std::fs::rename(tmp, path).map_err(|source| {
            let _ = std::fs::remove_file(tmp);
            PlotError::Io(crate::io::IoError::Io { path: path.to_path_buf(), source })
        }),
        Err(e) => {
            let _ = std::fs::remove_file(tmp);
            Err(e)
        }
    }
}

fn tr(scale: Scale, v: f64) -> Option<f64> {
    match scale {
        Scale::Linear => v.is_finite().then_some(v),
        Scale::Log => (v.is_finite() && v > 0.0).then(|| v.log10()),
    }
}

/// Data range with a 5% margin (and a unit span for constant data).
fn span(vals: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return None;
    }
    if hi - lo <= 1e-300_f64.max(1e-12 * hi.abs()) {
        let w = if hi == 0.0 { 1.0 } else { 0.1 * hi.abs() };
        return Some((lo - w, hi + w));
    }
    let m = 0.05 * (hi - lo);
    Some((lo - m, hi + m))
}

/// A tick label; `span` is the axis range, so that rounding residue at zero
/// (e.g. 7e-18 on a ±0.05 axis) prints as 0.
fn tick_label(scale: Scale, v: f64, span: f64) -> String {
    match scale {
        Scale::Linear => {
            let v = if v.abs() <= 1e-9 * span { 0.0 } else { v };
            let a = v.abs();
            if a != 0.0 && !(1e-3..1e4).contains(&a) { format!("{v:.1e}") } else { trim_num(v) }
        }
        Scale::Log => {
            let r = v.round();
            if (v - r).abs() < 1e-6 { format!("1e{}", r as i64) } else { format!("{:.2e}", 10f64.powf(v)) }
        }
    }
}

fn trim_num(v: f64) -> String {
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.into() }
}

fn draw_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    fig: &Figure,
    rows: usize,
    cols: usize,
) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let areas = root.split_evenly((rows, cols));
    for (panel, area) in fig.panels.iter().zip(areas.iter()) {
        draw_panel(area, panel)?;
    }
    Ok(())
}

fn draw_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, p: &Panel) -> Result<(), String> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let pts = |s: &Series| -> Vec<(f64, f64)> {
        s.x.iter().zip(&s.y).filter_map(|(x, y)| Some((tr(p.x_scale, *x)?, tr(p.y_scale, *y)?))).collect()
    };
    let mut xs: Vec<f64> = Vec::new();
    let mut ys: Vec<f64> = Vec::new();
    for s in &p.series {
        for (x, y) in pts(s) {
            xs.push(x);
            ys.push(y);
        }
        if let Some((lo, hi)) = &s.band {
            ys.extend(lo.iter().chain(hi).filter_map(|v| tr(p.y_scale, *v)));
        }
    }
    ys.extend(p.hlines.iter().filter_map(|(v, _)| tr(p.y_scale, *v)));
    xs.extend(p.vlines.iter().filter_map(|(v, _)| tr(p.x_scale, *v)));
    if p.quadrants {
        xs.push(0.0);
        ys.push(0.0);
    }
    let (Some(xr), Some(yr)) = (span(xs.into_iter()), span(ys.into_iter())) else {
        // An empty panel: caption only.
        area.titled(&p.title, (FONT, 18)).map_err(e)?;
        return Ok(());
    };
    let (xr, yr) = if p.quadrants {
        // Symmetric about the origin so all four quadrants show.
        let ax = xr.0.abs().max(xr.1.abs());
        let ay = yr.0.abs().max(yr.1.abs());
        ((-ax, ax), (-ay, ay))
    } else {
        (xr, yr)
    };
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, (FONT, 17))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(72)
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
        .map_err(e)?;
    let (xs, ys) = (p.x_scale, p.y_scale);
    chart
        .configure_mesh()
        .x_desc(&p.x_label)
        .y_desc(&p.y_label)
        .label_style((FONT, 13))
        .axis_desc_style((FONT, 15))
        .x_label_formatter(&|v| tick_label(xs, *v, xr.1 - xr.0))
        .y_label_formatter(&|v| tick_label(ys, *v, yr.1 - yr.0))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(e)?;
    if p.quadrants {
        let axis = BLACK.mix(0.6).stroke_width(1);
        chart.draw_series(std::iter::once(PathElement::new(vec![(xr.0, 0.0), (xr.1, 0.0)], axis))).map_err(e)?;
        chart.draw_series(std::iter::once(PathElement::new(vec![(0.0, yr.0), (0.0, yr.1)], axis))).map_err(e)?;
        let grey = BLACK.mix(0.55);
        let style = TextStyle::from((FONT, 22).into_font()).color(&grey);
        for (name, fx, fy) in [("I", 0.85, 0.85), ("II", -0.85, 0.85), ("III", -0.85, -0.85), ("IV", 0.85, -0.85)] {
            chart
                .draw_series(std::iter::once(Text::new(name.to_string(), (fx * xr.1, fy * yr.1), style.clone())))
                .map_err(e)?;
        }
    }
    for (v, label) in &p.hlines {
        if let Some(v) = tr(p.y_scale, *v) {
            let st = BLACK.mix(0.5).stroke_width(1);
            let a = chart.draw_series(DashedLineSeries::new(vec![(xr.0, v), (xr.1, v)], 6, 4, st)).map_err(e)?;
            if !label.is_empty() {
                a.label(label.clone()).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], st));
            }
        }
    }
    for (v, label) in &p.vlines {
        if let Some(v) = tr(p.x_scale, *v) {
            let st = BLACK.mix(0.5).stroke_width(1);
            let a = chart.draw_series(DashedLineSeries::new(vec![(v, yr.0), (v, yr.1)], 6, 4, st)).map_err(e)?;
            if !label.is_empty() {
                a.label(label.clone()).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], st));
            }
        }
    }
    let mut any_label = p.hlines.iter().chain(&p.vlines).any(|(_, l)| !l.is_empty());
    for (i, s) in p.series.iter().enumerate() {
        let c = PALETTE[s.color.unwrap_or(i) % PALETTE.len()];
        if let Some((lo, hi)) = &s.band {
            let mut poly: Vec<(f64, f64)> = Vec::new();
            for (x, l) in s.x.iter().zip(lo) {
                if let (Some(x), Some(l)) = (tr(p.x_scale, *x), tr(p.y_scale, *l)) {
                    poly.push((x, l));
                }
            }
            for (x, h) in s.x.iter().zip(hi).rev() {
                if let (Some(x), Some(h)) = (tr(p.x_scale, *x), tr(p.y_scale, *h)) {
                    poly.push((x, h));
                }
            }
            if poly.len() >= 3 {
                chart.draw_series(std::iter::once(Polygon::new(poly, c.mix(0.2).filled()))).map_err(e)?;
            }
        }
        let data = pts(s);
        let st = c.stroke_width(2);
        let anno = match s.mark {
            Mark::Line => chart.draw_series(LineSeries::new(data, st)).map_err(e)?,
            Mark::Dashed => chart.draw_series(DashedLineSeries::new(data, 8, 5, st)).map_err(e)?,
            Mark::Points => chart.draw_series(data.into_iter().map(|q| Circle::new(q, 3, c.filled()))).map_err(e)?,
            Mark::LinePoints => {
                chart.draw_series(LineSeries::new(data.clone(), st)).map_err(e)?;
                chart.draw_series(data.into_iter().map(|q| Circle::new(q, 3, c.filled()))).map_err(e)?
            }
        };
        if !s.label.is_empty() {
            any_label = true;
            anno.label(s.label.clone()).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], st));
        }
    }
    if any_label {
        chart
            .configure_series_labels()
            .label_font((FONT, 12))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.4))
            // Phase portraits keep the quadrant labels in the corners free.
            .position(if p.quadrants { SeriesLabelPosition::LowerMiddle } else { SeriesLabelPosition::UpperLeft })
            .draw()
            .map_err(e)?;
    }
    Ok(())
}

fn draw_heatmaps<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, maps: &[HeatMap]) -> Result<(), String> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(e)?;
    let areas = root.split_evenly((1, maps.len()));
    for (m, area) in maps.iter().zip(areas.iter()) {
        let (plot_area, bar_area) = area.split_horizontally(area.dim_in_pixel().0 - 120);
        let (vmin, vmax) = m.range.unwrap_or_else(|| {
            let fin = m.values.iter().copied().filter(|v| v.is_finite());
            let (lo, hi) = fin.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
            if lo.is_finite() { (lo, if hi > lo { hi } else { lo + 1.0 }) } else { (0.0, 1.0) }
        });
        let half = |v: &[f64]| if v.len() > 1 { 0.5 * (v[1] - v[0]) } else { 0.5 };
        let (hx, hy) = (half(&m.x), half(&m.y));
        let (nx, ny) = (m.x.len(), m.y.len());
        let xr = (m.x[0] - hx, m.x[nx - 1] + hx);
        let yr = (m.y[0] - hy, m.y[ny - 1] + hy);
        let mut chart = ChartBuilder::on(&plot_area)
            .caption(&m.title, (FONT, 17))
            .margin(12)
            .x_label_area_size(46)
            .y_label_area_size(64)
            .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
            .map_err(e)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(&m.x_label)
            .y_desc(&m.y_label)
            .label_style((FONT, 13))
            .axis_desc_style((FONT, 15))
            .x_label_formatter(&|v| trim_num(*v))
            .y_label_formatter(&|v| trim_num(*v))
            .draw()
            .map_err(e)?;
        let span = vmax - vmin;
        chart
            .draw_series((0..ny).flat_map(|iy| {
                (0..nx).map(move |ix| {
                    let v = m.values[iy * nx + ix];
                    let c = if v.is_finite() { viridis((v - vmin) / span) } else { RGBColor(190, 190, 190) };
                    Rectangle::new([(m.x[ix] - hx, m.y[iy] - hy), (m.x[ix] + hx, m.y[iy] + hy)], c.filled())
                })
            }))
            .map_err(e)?;
        // Colour bar.
        let mut bar = ChartBuilder::on(&bar_area)
            .margin_top(40)
            .margin_bottom(58)
            .margin_right(8)
            .y_label_area_size(56)
            .set_label_area_size(LabelAreaPosition::Left, 0)
            .set_label_area_size(LabelAreaPosition::Right, 56)
            .build_cartesian_2d(0.0..1.0, vmin..vmax)
            .map_err(e)?;
        bar.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_desc(&m.colorbar_label)
            .label_style((FONT, 12))
            .axis_desc_style((FONT, 13))
            .y_label_formatter(&|v| trim_num(*v))
            .draw()
            .map_err(e)?;
        let steps = 128;
        bar.draw_series((0..steps).map(|i| {
            let a = vmin + span * i as f64 / steps as f64;
            let b = vmin + span * (i + 1) as f64 / steps as f64;
            Rectangle::new([(0.0, a), (1.0, b)], viridis((i as f64 + 0.5) / steps as f64).filled())
        }))
        .map_err(e)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn viridis_ends_and_clamps() {
        assert_eq!(viridis(0.0), RGBColor(68, 1, 84));
        assert_eq!(viridis(1.0), RGBColor(253, 231, 37));
        assert_eq!(viridis(2.0), viridis(1.0));
        assert_eq!(viridis(f64::NAN), viridis(0.0));
    }

    #[test]
    fn svg_and_png_are_written_with_text() {
        let dir = tempfile::tempdir().unwrap();
        let panel = Panel {
            title: "θ(r)".into(),
            x_label: "r / mm".into(),
            y_label: "θ / deg".into(),
            series: vec![Series::line("a", vec![-1.0, 0.0, 2.0], vec![0.5, -0.2, 0.1])],
            quadrants: true,
            ..Default::default()
        };
        let fig = Figure::new(vec![panel.clone(), Panel { y_scale: Scale::Log, ..panel }], 2);
        let svg = dir.path().join("f.svg");
        write_figure(&svg, &fig).unwrap();
        let text = std::fs::read_to_string(&svg).unwrap();
        assert!(text.contains("<svg") && text.contains("r / mm") && text.contains("\nII\n</text>"));
        let png = dir.path().join("f.png");
        write_figure(&png, &fig).unwrap();
        assert_eq!(&std::fs::read(&png).unwrap()[1..4], b"PNG");
        let hm = HeatMap {
            title: "t".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            colorbar_label: "c".into(),
            x: vec![0.0, 1.0],
            y: vec![0.0, 1.0, 2.0],
            values: vec![0.0, 1.0, 2.0, f64::NAN, 4.0, 5.0],
            range: None,
        };
        write_heatmap(&dir.path().join("h.png"), std::slice::from_ref(&hm)).unwrap();
        write_heatmap(&dir.path().join("h.svg"), &[hm]).unwrap();
        // Only the outputs remain (no temporary files).
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 4);
    }
}
