//! The chart module: one chart model, drawn as SVG text ([`svg::render`]) or
//! as a PNG bitmap ([`raster`], plotters), for the report and the studies
//! alike. Never computes physics: callers hand over plain data.
//!
//! A [`Figure`] is panels ([`Chart`]s) on a grid; a chart holds [`Mark`]s in
//! data coordinates (lines, points with error bars or coloured by a third
//! value, bands, histograms, shaded regions, reference lines). A
//! [`HeatMap`] is a colour-coded grid (the stability map). Tick positions
//! and their labels come from [`ticks`], shared by both outputs. Files are
//! written atomically by [`write_figure`] and [`write_heatmap`]: the
//! extension picks the output, `.png` a bitmap, anything else SVG.

pub mod raster;
pub mod svg;
pub mod ticks;

use std::path::{Path, PathBuf};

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

/// A qualitative palette (Tableau 10), readable on white.
pub const PALETTE: [(u8, u8, u8); 10] = [
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
];

/// Palette colour `i` (modulo its length) as `#rrggbb`.
pub fn color(i: usize) -> String {
    hex(PALETTE[i % PALETTE.len()])
}

/// An RGB triple as `#rrggbb`.
pub fn hex((r, g, b): (u8, u8, u8)) -> String {
    format!("#{r:02x}{g:02x}{b:02x}")
}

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

/// The viridis colour at u ∈ [0, 1] (clamped; NaN is the low end).
pub fn viridis(u: f64) -> (u8, u8, u8) {
    let u = if u.is_finite() { u.clamp(0.0, 1.0) } else { 0.0 };
    let pos = u * (VIRIDIS.len() - 1) as f64;
    let i = (pos.floor() as usize).min(VIRIDIS.len() - 2);
    let f = pos - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    let mix = |x: u8, y: u8| (x as f64 + (y as f64 - x as f64) * f).round() as u8;
    (mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// How a point is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    Dot,
    Cross,
}

/// Axis scaling.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Scale {
    #[default]
    Linear,
    /// log10; non-positive values are dropped.
    Log,
}

/// Where a chart's legend goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LegendPlace {
    /// Inside the plot box, top right.
    #[default]
    UpperRight,
    /// Inside the plot box, top left.
    UpperLeft,
    /// Inside the plot box, bottom left.
    LowerLeft,
    /// Right of the plot box, which narrows to make room: nothing drawn
    /// over the data.
    Outside,
}

/// One thing drawn in a chart, in data coordinates. Colours are `#rrggbb`
/// (or `#rgb`); `legend` puts the mark's name in the chart's legend.
#[derive(Debug, Clone, PartialEq)]
pub enum Mark {
    /// A polyline through the points, in order; `dots` marks every vertex.
    Line { name: String, pts: Vec<(f64, f64)>, color: String, dashed: bool, dots: bool, legend: bool },
    /// Points, with optional 1σ error bars in y.
    Points { name: String, pts: Vec<(f64, f64)>, y_err: Option<Vec<f64>>, color: String, shape: Shape, legend: bool },
    /// Points coloured by `values` on the viridis scale over `range`, with
    /// a colour bar titled `scale_label` beside the plot box, and optional
    /// 1σ error bars in y (grey).
    Colored {
        name: String,
        pts: Vec<(f64, f64)>,
        values: Vec<f64>,
        range: (f64, f64),
        scale_label: String,
        y_err: Option<Vec<f64>>,
    },
    /// A shaded band between `lo` and `hi` at each `x`.
    Band { name: String, x: Vec<f64>, lo: Vec<f64>, hi: Vec<f64>, color: String },
    /// A histogram: bin edges (n + 1) and counts (n).
    Bars { name: String, edges: Vec<f64>, counts: Vec<f64>, color: String },
    /// A shaded rectangle, labelled with its name; infinite edges extend to the axes.
    Region { name: String, x: (f64, f64), y: (f64, f64), color: String },
    /// A vertical reference line (dashed).
    VLine { x: f64, label: String, color: String, legend: bool },
    /// A horizontal reference line (dashed).
    HLine { y: f64, label: String, color: String, legend: bool },
}

impl Mark {
    /// A solid line in the legend.
    pub fn line(name: impl Into<String>, pts: Vec<(f64, f64)>, color: String) -> Self {
        Mark::Line { name: name.into(), pts, color, dashed: false, dots: false, legend: true }
    }

    /// Dots without error bars, not in the legend.
    pub fn dots(name: impl Into<String>, pts: Vec<(f64, f64)>, color: String) -> Self {
        Mark::Points { name: name.into(), pts, y_err: None, color, shape: Shape::Dot, legend: false }
    }

    /// A dashed grey horizontal line, in the legend when `label` is not empty.
    pub fn hline(y: f64, label: impl Into<String>) -> Self {
        let label = label.into();
        Mark::HLine { y, legend: !label.is_empty(), label, color: GREY.into() }
    }

    /// The name shown in the legend and written as `data-series`.
    pub fn name(&self) -> &str {
        match self {
            Mark::Line { name, .. }
            | Mark::Points { name, .. }
            | Mark::Colored { name, .. }
            | Mark::Band { name, .. }
            | Mark::Bars { name, .. }
            | Mark::Region { name, .. } => name,
            Mark::VLine { label, .. } | Mark::HLine { label, .. } => label,
        }
    }
}

/// The palette's grey, for reference lines.
pub const GREY: &str = "#7f7f7f";

/// `x` and `y` zipped into points.
pub fn xy(x: &[f64], y: &[f64]) -> Vec<(f64, f64)> {
    x.iter().copied().zip(y.iter().copied()).collect()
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
    pub x_scale: Scale,
    pub y_scale: Scale,
    /// Width and height, px.
    pub size_px: (f64, f64),
    pub legend: LegendPlace,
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
            x_scale: Scale::Linear,
            y_scale: Scale::Linear,
            size_px: (460.0, 340.0),
            legend: LegendPlace::UpperRight,
        }
    }

    pub fn mark(mut self, m: Mark) -> Self {
        self.marks.push(m);
        self
    }

    pub fn sized(mut self, w: f64, h: f64) -> Self {
        self.size_px = (w, h);
        self
    }
}

/// `v` in plotted coordinates: itself, or log10 on a log axis (NaN where
/// not positive, so that it is not drawn).
pub fn tr(scale: Scale, v: f64) -> f64 {
    match scale {
        Scale::Linear => v,
        Scale::Log if v > 0.0 => v.log10(),
        Scale::Log => f64::NAN,
    }
}

fn finite_span(v: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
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

impl Chart {
    /// The plotted ranges (log10 on a log axis): the fixed ones, or the
    /// data's padded by 4%; symmetric about 0 with quadrants.
    pub fn ranges(&self) -> ((f64, f64), (f64, f64)) {
        let (sx, sy) = (self.x_scale, self.y_scale);
        let mut xs = Vec::new();
        let mut ys = Vec::new();
        let with_err = |pts: &[(f64, f64)], err: &Option<Vec<f64>>, xs: &mut Vec<f64>, ys: &mut Vec<f64>| {
            xs.extend(pts.iter().map(|p| tr(sx, p.0)));
            match err {
                Some(e) => ys.extend(
                    pts.iter().zip(e).flat_map(|(p, e)| [tr(sy, p.1 - e.abs()), tr(sy, p.1 + e.abs()), tr(sy, p.1)]),
                ),
                None => ys.extend(pts.iter().map(|p| tr(sy, p.1))),
            }
        };
        for m in &self.marks {
            match m {
                Mark::Line { pts, .. } => with_err(pts, &None, &mut xs, &mut ys),
                Mark::Points { pts, y_err, .. } | Mark::Colored { pts, y_err, .. } => {
                    with_err(pts, y_err, &mut xs, &mut ys)
                }
                Mark::Band { x, lo, hi, .. } => {
                    xs.extend(x.iter().map(|v| tr(sx, *v)));
                    ys.extend(lo.iter().chain(hi).map(|v| tr(sy, *v)));
                }
                Mark::Bars { edges, counts, .. } => {
                    xs.extend(edges.iter().map(|v| tr(sx, *v)));
                    ys.push(tr(sy, 0.0));
                    ys.extend(counts.iter().map(|v| tr(sy, *v)));
                }
                Mark::Region { .. } => {}
                Mark::VLine { x, .. } => xs.push(tr(sx, *x)),
                Mark::HLine { y, .. } => ys.push(tr(sy, *y)),
            }
        }
        let x = self.x_range.unwrap_or_else(|| pad(finite_span(xs.into_iter()).unwrap_or((0.0, 1.0))));
        let y = self.y_range.unwrap_or_else(|| pad(finite_span(ys.into_iter()).unwrap_or((0.0, 1.0))));
        if self.quadrants {
            let ax = x.0.abs().max(x.1.abs());
            let ay = y.0.abs().max(y.1.abs());
            ((-ax, ax), (-ay, ay))
        } else {
            (x, y)
        }
    }
}

/// Panels on a grid, drawn as one picture.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// File stem (the report's `figures/<name>.svg`, and its element id in the HTML).
    pub name: String,
    pub caption: String,
    pub charts: Vec<Chart>,
    pub cols: usize,
}

impl Figure {
    /// A figure without a name or caption (a study's plot file).
    pub fn grid(charts: Vec<Chart>, cols: usize) -> Self {
        Figure { name: String::new(), caption: String::new(), charts, cols: cols.max(1) }
    }

    /// Columns and rows of the grid.
    pub fn shape(&self) -> (usize, usize) {
        let cols = self.cols.max(1).min(self.charts.len().max(1));
        (cols, self.charts.len().div_ceil(cols).max(1))
    }

    /// Cell size (the largest chart) and the whole figure's size, px.
    pub fn size_px(&self) -> ((f64, f64), (f64, f64)) {
        let (cols, rows) = self.shape();
        let cw = self.charts.iter().map(|c| c.size_px.0).fold(0.0, f64::max);
        let ch = self.charts.iter().map(|c| c.size_px.1).fold(0.0, f64::max);
        ((cw, ch), (cw * cols as f64, ch * rows as f64))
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

impl HeatMap {
    /// The colour range: [`HeatMap::range`], or the finite min..max.
    pub fn color_range(&self) -> (f64, f64) {
        self.range.unwrap_or_else(|| {
            let fin = self.values.iter().copied().filter(|v| v.is_finite());
            let (lo, hi) = fin.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
            if lo.is_finite() { (lo, if hi > lo { hi } else { lo + 1.0 }) } else { (0.0, 1.0) }
        })
    }

    /// Half the cell size in x and y.
    pub fn half_cell(&self) -> (f64, f64) {
        let half = |v: &[f64]| if v.len() > 1 { 0.5 * (v[1] - v[0]) } else { 0.5 };
        (half(&self.x), half(&self.y))
    }
}

fn is_png(path: &Path) -> bool {
    path.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("png"))
}

/// Write a figure to `path`: PNG for `.png`, else SVG ([`svg::render`]).
pub fn write_figure(path: &Path, fig: &Figure) -> Result<(), PlotError> {
    if fig.charts.is_empty() {
        return Err(PlotError::Empty { path: path.to_path_buf(), why: "no panels".into() });
    }
    if is_png(path) {
        raster::write_png(path, fig)
    } else {
        crate::io::write_atomic(path, svg::render(fig).as_bytes())?;
        Ok(())
    }
}

/// Write heat maps side by side to `path`: PNG for `.png`, else SVG.
pub fn write_heatmap(path: &Path, maps: &[HeatMap]) -> Result<(), PlotError> {
    if maps.is_empty() || maps.iter().any(|m| m.x.is_empty() || m.y.is_empty()) {
        return Err(PlotError::Empty { path: path.to_path_buf(), why: "empty grid".into() });
    }
    if let Some(m) = maps.iter().find(|m| m.values.len() != m.x.len() * m.y.len()) {
        return Err(PlotError::Draw {
            path: path.to_path_buf(),
            message: format!("{}: {} values for a {}×{} grid", m.title, m.values.len(), m.x.len(), m.y.len()),
        });
    }
    if is_png(path) {
        raster::write_heatmap_png(path, maps)
    } else {
        crate::io::write_atomic(path, svg::render_heatmaps(maps).as_bytes())?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn viridis_ends_and_clamps() {
        assert_eq!(viridis(0.0), (68, 1, 84));
        assert_eq!(viridis(1.0), (253, 231, 37));
        assert_eq!(viridis(2.0), viridis(1.0));
        assert_eq!(viridis(f64::NAN), viridis(0.0));
        assert_eq!(color(10), "#1f77b4");
    }

    #[test]
    fn svg_and_png_are_written_with_text() {
        let dir = tempfile::tempdir().unwrap();
        let mut chart = Chart::new("θ(r)", "r / mm", "θ / deg")
            .mark(Mark::line("a", vec![(-1.0, 0.5), (0.0, -0.2), (2.0, 0.1)], color(0)))
            .mark(Mark::Band {
                name: "band".into(),
                x: vec![0.0, 1.0],
                lo: vec![0.0, 0.1],
                hi: vec![0.2, 0.3],
                color: color(1),
            })
            .mark(Mark::hline(0.3, "limit"));
        chart.quadrants = true;
        let mut log = chart.clone();
        log.quadrants = false;
        log.y_scale = Scale::Log;
        let fig = Figure::grid(vec![chart, log], 2);
        let svg = dir.path().join("f.svg");
        write_figure(&svg, &fig).unwrap();
        let text = std::fs::read_to_string(&svg).unwrap();
        assert!(text.starts_with("<svg") && text.contains("r / mm") && text.contains(">II</text>"));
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
