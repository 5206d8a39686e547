//! The PNG output of the chart model (plotters' bitmap backend): a
//! [`Figure`] or heat maps drawn with the same ranges, ticks and labels as
//! the SVG output, written atomically (to a sibling temporary file, then
//! renamed).
//!
//! There are no system fonts on CI machines, so DejaVu Sans (Bitstream Vera
//! licence, `assets/fonts/DejaVuSans-LICENSE.txt`) is compiled in and
//! registered with plotters' ab_glyph support as `sans-serif`.

use std::path::{Path, PathBuf};
use std::sync::Once;

use std::ops::Range;

use plotters::coord::Shift;
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, Ranged};
use plotters::prelude::*;
use plotters::style::FontStyle;

use super::ticks::AxisTicks;
use super::{Chart, Figure, HeatMap, LegendPlace, Mark, PlotError, Scale, Shape, tr, viridis};

/// The bundled font, DejaVu Sans.
static FONT_BYTES: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
const FONT: &str = "sans-serif";
static REGISTER: Once = Once::new();

fn register_font() {
    REGISTER.call_once(|| {
        // The bytes are a valid TrueType font compiled into the binary; a
        // failure here would be a build defect, reported at draw time.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES);
    });
}

/// `#rrggbb` or `#rgb` as a colour (black when malformed).
fn rgb(s: &str) -> RGBColor {
    let h = s.trim_start_matches('#');
    let digit = |i: usize, n: usize| u8::from_str_radix(h.get(i..i + n).unwrap_or("0"), 16).unwrap_or(0);
    match h.len() {
        3 => RGBColor(digit(0, 1) * 17, digit(1, 1) * 17, digit(2, 1) * 17),
        _ => RGBColor(digit(0, 2), digit(2, 2), digit(4, 2)),
    }
}

/// An f64 axis whose grid lines and labels are at the given ticks (those of
/// [`AxisTicks`]), so that both outputs tick an axis alike.
struct Ticked {
    lo: f64,
    hi: f64,
    keys: Vec<f64>,
}

impl Ticked {
    fn new((lo, hi): (f64, f64), t: &AxisTicks) -> Self {
        Ticked { lo, hi, keys: t.pos.clone() }
    }
}

impl Ranged for Ticked {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        if self.hi == self.lo {
            return (limit.1 - limit.0) / 2;
        }
        let u = (v - self.lo) / (self.hi - self.lo);
        limit.0 + (u * (limit.1 - limit.0) as f64 + 1e-3).floor() as i32
    }

    fn key_points<H: KeyPointHint>(&self, _hint: H) -> Vec<f64> {
        self.keys.clone()
    }

    fn range(&self) -> Range<f64> {
        self.lo..self.hi
    }
}

fn rgb_of((r, g, b): (u8, u8, u8)) -> RGBColor {
    RGBColor(r, g, b)
}

/// Draw `fig` into a PNG at `path`.
pub fn write_png(path: &Path, fig: &Figure) -> Result<(), PlotError> {
    register_font();
    let (_, (w, h)) = fig.size_px();
    let size = (w.round() as u32, h.round() as u32);
    let (cols, rows) = fig.shape();
    write_with(path, size, |root| {
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let areas = root.split_evenly((rows, cols));
        for (c, area) in fig.charts.iter().zip(areas.iter()) {
            draw_chart(area, c)?;
        }
        Ok(())
    })
}

/// Draw heat maps side by side into a PNG at `path`.
pub fn write_heatmap_png(path: &Path, maps: &[HeatMap]) -> Result<(), PlotError> {
    register_font();
    write_with(path, (760 * maps.len() as u32, 640), |root| draw_heatmaps(root, maps))
}

fn write_with(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<(), String>,
) -> Result<(), PlotError> {
    let tmp = tmp_png(path);
    let res = (|| {
        let root = BitMapBackend::new(&tmp, size).into_drawing_area();
        draw(&root)?;
        root.present().map_err(|e| e.to_string())
    })();
    let res = res.map_err(|message| PlotError::Draw { path: path.to_path_buf(), message });
    match res {
        Ok(()) => std::fs::rename(&tmp, path).map_err(|source| {
            let _ = std::fs::remove_file(&tmp);
            PlotError::Io(crate::io::IoError::Io { path: path.to_path_buf(), source })
        }),
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            Err(e)
        }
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

fn draw_chart<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, c: &Chart) -> Result<(), String> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let (sx, sy) = (c.x_scale, c.y_scale);
    let (xr, yr) = c.ranges();
    let xt = AxisTicks::new(sx, xr.0, xr.1, 6);
    let yt = AxisTicks::new(sy, yr.0, yr.1, 5);
    let title = if c.note.is_empty() { c.title.clone() } else { format!("{} — {}", c.title, c.note) };
    let mut chart = ChartBuilder::on(area)
        .caption(&title, (FONT, 15))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(72)
        .build_cartesian_2d(Ticked::new(xr, &xt), Ticked::new(yr, &yt))
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc(&c.x_label)
        .y_desc(&c.y_label)
        .label_style((FONT, 13))
        .axis_desc_style((FONT, 15))
        .x_label_formatter(&|v| xt.label_at(*v))
        .y_label_formatter(&|v| yt.label_at(*v))
        .bold_line_style(RGBColor(225, 225, 225))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(e)?;
    let p = |x: f64, y: f64| (tr(sx, x), tr(sy, y));
    let ok = |q: &(f64, f64)| q.0.is_finite() && q.1.is_finite();
    let mut any_label = false;
    for m in &c.marks {
        match m {
            Mark::Region { x, y, color, .. } => {
                let cx = |v: f64| tr(sx, v).clamp(xr.0, xr.1);
                let cy = |v: f64| tr(sy, v).clamp(yr.0, yr.1);
                let r = Rectangle::new([(cx(x.0), cy(y.0)), (cx(x.1), cy(y.1))], rgb(color).mix(0.16).filled());
                chart.draw_series(std::iter::once(r)).map_err(e)?;
            }
            Mark::Band { x, lo, hi, color, .. } => {
                let poly: Vec<(f64, f64)> =
                    x.iter().zip(lo).chain(x.iter().zip(hi).rev()).map(|(x, y)| p(*x, *y)).filter(ok).collect();
                if poly.len() >= 3 {
                    chart.draw_series(std::iter::once(Polygon::new(poly, rgb(color).mix(0.2).filled()))).map_err(e)?;
                }
            }
            Mark::Bars { edges, counts, color, .. } => {
                let fill = rgb(color).mix(0.7).filled();
                chart
                    .draw_series(
                        counts
                            .iter()
                            .enumerate()
                            .map(|(i, n)| Rectangle::new([p(edges[i], *n), p(edges[i + 1], 0.0)], fill)),
                    )
                    .map_err(e)?;
            }
            _ => {}
        }
    }
    if c.quadrants {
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
    for m in &c.marks {
        let errors = |pts: &[(f64, f64)], y_err: &Option<Vec<f64>>| -> Vec<PathElement<(f64, f64)>> {
            let Some(err) = y_err else { return Vec::new() };
            pts.iter()
                .zip(err)
                .filter(|(_, e)| e.is_finite() && **e > 0.0)
                .map(|(q, e)| (p(q.0, q.1 - e), p(q.0, q.1 + e)))
                .filter(|(a, b)| ok(a) && ok(b))
                .map(|(a, b)| PathElement::new(vec![a, b], BLACK.mix(0.3).stroke_width(1)))
                .collect()
        };
        let (anno, name, st, legend) = match m {
            Mark::Line { name, pts, color, dashed, dots, legend } => {
                let c = rgb(color);
                let data: Vec<(f64, f64)> = pts.iter().map(|q| p(q.0, q.1)).filter(ok).collect();
                let st = c.stroke_width(2);
                if *dots {
                    chart.draw_series(data.iter().map(|q| Circle::new(*q, 3, c.filled()))).map_err(e)?;
                }
                let a = if *dashed {
                    chart.draw_series(DashedLineSeries::new(data, 8, 5, st)).map_err(e)?
                } else {
                    chart.draw_series(LineSeries::new(data, st)).map_err(e)?
                };
                (a, name, st, *legend)
            }
            Mark::Points { name, pts, y_err, color, shape, legend } => {
                let c = rgb(color);
                chart.draw_series(errors(pts, y_err)).map_err(e)?;
                let data: Vec<(f64, f64)> = pts.iter().map(|q| p(q.0, q.1)).filter(ok).collect();
                let a = match shape {
                    Shape::Dot => chart.draw_series(data.into_iter().map(|q| Circle::new(q, 3, c.filled()))),
                    Shape::Cross => chart.draw_series(data.into_iter().map(|q| Cross::new(q, 4, c.stroke_width(2)))),
                }
                .map_err(e)?;
                (a, name, c.stroke_width(2), *legend)
            }
            Mark::Colored { pts, values, range, y_err, .. } => {
                chart.draw_series(errors(pts, y_err)).map_err(e)?;
                let span = range.1 - range.0;
                chart
                    .draw_series(
                        pts.iter()
                            .zip(values)
                            .map(|(q, v)| (p(q.0, q.1), *v))
                            .filter(|(q, _)| ok(q))
                            .map(|(q, v)| Circle::new(q, 3, rgb_of(viridis((v - range.0) / span)).filled())),
                    )
                    .map_err(e)?;
                continue;
            }
            Mark::VLine { x, label, color, legend } => {
                let st = rgb(color).stroke_width(1);
                let x = tr(sx, *x);
                (
                    chart.draw_series(DashedLineSeries::new(vec![(x, yr.0), (x, yr.1)], 6, 4, st)).map_err(e)?,
                    label,
                    st,
                    *legend,
                )
            }
            Mark::HLine { y, label, color, legend } => {
                let st = rgb(color).stroke_width(1);
                let y = tr(sy, *y);
                (
                    chart.draw_series(DashedLineSeries::new(vec![(xr.0, y), (xr.1, y)], 6, 4, st)).map_err(e)?,
                    label,
                    st,
                    *legend,
                )
            }
            _ => continue,
        };
        if legend && !name.is_empty() {
            any_label = true;
            anno.label(name.clone()).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], st));
        }
    }
    if any_label {
        let position = match c.legend {
            LegendPlace::UpperRight | LegendPlace::Outside => SeriesLabelPosition::UpperRight,
            LegendPlace::UpperLeft => SeriesLabelPosition::UpperLeft,
            LegendPlace::LowerLeft => SeriesLabelPosition::LowerLeft,
        };
        chart
            .configure_series_labels()
            .label_font((FONT, 12))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.4))
            .position(position)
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
        let (vmin, vmax) = m.color_range();
        let (hx, hy) = m.half_cell();
        let (nx, ny) = (m.x.len(), m.y.len());
        let xr = (m.x[0] - hx, m.x[nx - 1] + hx);
        let yr = (m.y[0] - hy, m.y[ny - 1] + hy);
        let xt = AxisTicks::new(Scale::Linear, xr.0, xr.1, 6);
        let yt = AxisTicks::new(Scale::Linear, yr.0, yr.1, 6);
        let mut chart = ChartBuilder::on(&plot_area)
            .caption(&m.title, (FONT, 17))
            .margin(12)
            .x_label_area_size(46)
            .y_label_area_size(64)
            .build_cartesian_2d(Ticked::new(xr, &xt), Ticked::new(yr, &yt))
            .map_err(e)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(&m.x_label)
            .y_desc(&m.y_label)
            .label_style((FONT, 13))
            .axis_desc_style((FONT, 15))
            .x_label_formatter(&|v| xt.label_at(*v))
            .y_label_formatter(&|v| yt.label_at(*v))
            .draw()
            .map_err(e)?;
        let span = vmax - vmin;
        chart
            .draw_series((0..ny).flat_map(|iy| {
                (0..nx).map(move |ix| {
                    let v = m.values[iy * nx + ix];
                    let c = if v.is_finite() { rgb_of(viridis((v - vmin) / span)) } else { RGBColor(190, 190, 190) };
                    Rectangle::new([(m.x[ix] - hx, m.y[iy] - hy), (m.x[ix] + hx, m.y[iy] + hy)], c.filled())
                })
            }))
            .map_err(e)?;
        // Colour bar.
        let bt = AxisTicks::new(Scale::Linear, vmin, vmax, 5);
        let mut bar = ChartBuilder::on(&bar_area)
            .margin_top(40)
            .margin_bottom(58)
            .margin_right(8)
            .y_label_area_size(56)
            .set_label_area_size(LabelAreaPosition::Left, 0)
            .set_label_area_size(LabelAreaPosition::Right, 56)
            .build_cartesian_2d(0.0..1.0, Ticked::new((vmin, vmax), &bt))
            .map_err(e)?;
        bar.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_desc(&m.colorbar_label)
            .label_style((FONT, 12))
            .axis_desc_style((FONT, 13))
            .y_label_formatter(&|v| bt.label_at(*v))
            .draw()
            .map_err(e)?;
        let steps = 128;
        bar.draw_series((0..steps).map(|i| {
            let a = vmin + span * i as f64 / steps as f64;
            let b = vmin + span * (i + 1) as f64 / steps as f64;
            Rectangle::new([(0.0, a), (1.0, b)], rgb_of(viridis((i as f64 + 0.5) / steps as f64)).filled())
        }))
        .map_err(e)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colours_parse() {
        assert_eq!(rgb("#1f77b4"), RGBColor(31, 119, 180));
        assert_eq!(rgb("#000"), RGBColor(0, 0, 0));
        assert_eq!(rgb("#fff"), RGBColor(255, 255, 255));
    }
}
