//! The report's figures, built from the typed results of the main job: the
//! paper's Fig. 1 phase portraits θx(r_x), θy(r_y) from the pulse table, the
//! per-flight time series from the poses, the fitted fields (Eqs. 18, 21 and
//! the axial model) over their data with residuals and Q–Q plots, the camera
//! residuals, and the Monte Carlo cloud of the criteria δ (Eq. 8) and ε
//! (Eq. 15). Each builder returns a [`Figure`] of the chart model
//! ([`crate::plot`]), drawn by [`crate::plot::svg::render`]. Nothing here fits or decides anything; the only numbers
//! computed are for display (model curves, normalised residuals, the
//! reprojection of the fitted poses); the Monte Carlo cloud plots the draws
//! of [`crate::stability::uncertainty::draws`].

use std::collections::BTreeMap;

use nalgebra::{Rotation3, Vector3};
use statrs::distribution::{ContinuousCDF, Normal};

use crate::coeffs::FieldEntry;
use crate::fit::coupling_fit::{FieldData, FieldReport};
use crate::fit::models::ModelKind;
use crate::geometry::Attitude;
use crate::ingest::ExcludedPulse;
use crate::ingest::residuals::MarkerResiduals;
use crate::plot::{Chart, Figure, GREY, LegendPlace, Mark, Shape, color, hex, viridis};
use crate::pose::Pose;
use crate::pulses::MeasuredPulse;
use crate::stability::uncertainty::Draw;

const RED: &str = "#d62728";

/// The kept pulses of one flight, in time order.
pub fn flight_pulses(pulses: &[MeasuredPulse], flight: u32) -> Vec<&MeasuredPulse> {
    let mut v: Vec<&MeasuredPulse> = pulses.iter().filter(|p| p.flight == flight).collect();
    v.sort_by(|a, b| a.t_s.value.total_cmp(&b.t_s.value));
    v
}

/// The flights present in the pulse table or the poses, ascending.
pub fn flights(pulses: &[MeasuredPulse], poses: &[Pose]) -> Vec<u32> {
    let mut f: Vec<u32> = pulses.iter().map(|p| p.flight).chain(poses.iter().map(|p| p.flight)).collect();
    f.sort_unstable();
    f.dedup();
    f
}

/// Fig. 1 from the data: θx(r_x) and θy(r_y) of every flight, one polyline
/// per flight through its kept pulses in time order (series `flight N`),
/// the pulses marked, quadrants I–IV as in the paper (I: r > 0, θ > 0).
pub fn portrait(pulses: &[MeasuredPulse], flights: &[u32]) -> Figure {
    let mut cx = Chart::new("θx(r_x), every flight (Fig. 1)", "r_x [m]", "θx [rad]");
    let mut cy = Chart::new("θy(r_y), every flight (Fig. 1)", "r_y [m]", "θy [rad]");
    for c in [&mut cx, &mut cy] {
        c.quadrants = true;
        c.note = "paper's units: ×10³ → mm, ×57.30 → deg; I: right of the beam, pointing to its centre".into();
        c.size_px = (560.0, 460.0);
    }
    for (i, f) in flights.iter().enumerate() {
        let ps = flight_pulses(pulses, *f);
        if ps.is_empty() {
            continue;
        }
        let col = color(i);
        for (c, pick) in [
            (
                &mut cx,
                (|p: &MeasuredPulse| (p.geometry.r_x_m.value, p.geometry.theta_x_rad.value))
                    as fn(&MeasuredPulse) -> (f64, f64),
            ),
            (&mut cy, |p: &MeasuredPulse| (p.geometry.r_y_m.value, p.geometry.theta_y_rad.value)),
        ] {
            let pts: Vec<(f64, f64)> = ps.iter().map(|p| pick(p)).collect();
            c.marks.push(Mark::Line {
                name: format!("flight {f}"),
                pts: pts.clone(),
                color: col.clone(),
                dashed: false,
                dots: false,
                legend: false,
            });
            c.marks.push(Mark::Points {
                name: format!("flight {f} pulses"),
                pts,
                y_err: None,
                color: col.clone(),
                shape: Shape::Dot,
                legend: false,
            });
        }
    }
    Figure {
        name: "fig1_portrait".into(),
        caption:
            "Fig. 1 from the data: phase portraits θx(r_x) and θy(r_y), one line per flight through its kept pulses"
                .into(),
        charts: vec![cx, cy],
        cols: 2,
    }
}

/// The frame the pulse table is in, from the poses' (calibration) frame:
/// x_beam = R·(x − origin), n_beam = R·n. The identity with a zero origin is
/// the paper's vertical beam through the calibration origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseFrame {
    pub rotation: Rotation3<f64>,
    pub origin_m: Vector3<f64>,
}

impl Default for PoseFrame {
    fn default() -> Self {
        PoseFrame { rotation: Rotation3::identity(), origin_m: Vector3::zeros() }
    }
}

/// r(t), θ(t) and z(t) of one flight (named `label` in the titles) from its poses (taken into the pulse
/// table's frame), with the kept pulses marked on the curves and the
/// excluded pulses as red dashed lines.
pub fn flight_time_series(
    flight: u32,
    label: &str,
    poses: &[&Pose],
    pulses: &[&MeasuredPulse],
    excluded: &[&ExcludedPulse],
    frame: &PoseFrame,
) -> Figure {
    let t: Vec<f64> = poses.iter().map(|p| p.t_s).collect();
    let state: Vec<(Vector3<f64>, Attitude)> = poses
        .iter()
        .map(|p| (frame.rotation * (p.com_m - frame.origin_m), Attitude::from_axis(&(frame.rotation * p.axis))))
        .collect();
    type State = (Vector3<f64>, Attitude);
    let series =
        |f: &dyn Fn(&State) -> f64| -> Vec<(f64, f64)> { t.iter().zip(&state).map(|(t, p)| (*t, f(p))).collect() };
    let line = |name: &str, pts: Vec<(f64, f64)>, c: usize| Mark::line(name, pts, color(c));
    let dots = |name: &str, pts: Vec<(f64, f64)>, c: usize| Mark::dots(name, pts, color(c));
    let pt =
        |f: &dyn Fn(&MeasuredPulse) -> f64| -> Vec<(f64, f64)> { pulses.iter().map(|p| (p.t_s.value, f(p))).collect() };
    let mut r = Chart::new(format!("flight {label}: r(t)"), "t [s]", "r [m]")
        .mark(line("r_x", series(&|p| p.0.x), 0))
        .mark(line("r_y", series(&|p| p.0.y), 1))
        .mark(dots("pulses r_x", pt(&|p| p.geometry.r_x_m.value), 0))
        .mark(dots("pulses r_y", pt(&|p| p.geometry.r_y_m.value), 1));
    r.note = "paper's units: ×10³ → mm".into();
    let mut th = Chart::new(format!("flight {label}: θ(t)"), "t [s]", "θ [rad]")
        .mark(line("θx", series(&|p| p.1.theta_x_rad), 0))
        .mark(line("θy", series(&|p| p.1.theta_y_rad), 1))
        .mark(dots("pulses θx", pt(&|p| p.geometry.theta_x_rad.value), 0))
        .mark(dots("pulses θy", pt(&|p| p.geometry.theta_y_rad.value), 1));
    th.note = "paper's units: ×57.30 → deg".into();
    let mut z = Chart::new(format!("flight {label}: z(t)"), "t [s]", "z [m]")
        .mark(line("z", series(&|p| p.0.z), 2))
        .mark(dots("pulses z", pt(&|p| p.position_m[2].value), 2));
    z.note = "dots: kept pulses; red dashed: excluded pulses".into();
    for c in [&mut r, &mut th, &mut z] {
        c.size_px = (400.0, 300.0);
        for e in excluded {
            c.marks.push(Mark::VLine {
                x: e.t_s,
                label: format!("excluded pulse {}: {}", e.pulse, e.reason),
                color: RED.into(),
                legend: false,
            });
        }
    }
    Figure {
        name: format!("flight_{flight:02}_time_series"),
        caption: format!("Flight {label}: r(t), θ(t) and z(t) from the poses, pulses marked"),
        charts: vec![r, th, z],
        cols: 3,
    }
}

/// A field's model c(x) at width coordinates `x`, with the fitted values of
/// the report: Σ b_k·a_k(x) / Π_j (1 + (x_j/σ_j)²) (Eqs. 18, 21; the axial
/// model's only regressor is 1). An undamped width (σ = null) contributes 1.
pub fn model_value(kind: ModelKind, rep: &FieldReport, x: &[f64]) -> f64 {
    model_at(kind, &|n: &str| rep.param(n).and_then(|p| p.value), x)
}

/// [`model_value`] with the parameters by name (`None`: absent b, or an
/// undamped width): the field of [`crate::coupling`] that they describe,
/// evaluated at `x` (the axial field without its altitude factor).
pub fn model_at(kind: ModelKind, val: &dyn Fn(&str) -> Option<f64>, x: &[f64]) -> f64 {
    let field = FieldEntry::from_params(kind.param_names().iter().map(|n| (*n, val(n))));
    match kind {
        ModelKind::Plane => field.plane_field().eval(x[0], x[1], x[2]),
        ModelKind::Xy => field.xy_field().eval(x[0], x[1], x[2], x[3]),
        ModelKind::Axial => field.axial_field().eval(x[0], x[1]),
    }
}

/// Normalised residuals (c − model)/σ of a field's rows. σ is the row's
/// `_err`, with the geometry errors added in quadrature through the model's
/// gradient when the fit used them (effective variance) and the fit's
/// pulse-to-pulse scatter τ²; the neighbouring-pulse correlations are not
/// whitened out. Without `_err` σ is 1.
pub fn normalised_residuals(rep: &FieldReport, data: &FieldData) -> (Vec<f64>, Vec<f64>) {
    let d = &data.design;
    let kind = d.kind;
    let val = |n: &str| rep.param(n).and_then(|p| p.value);
    let b: Vec<f64> = kind.linear_names().iter().map(|n| val(n).unwrap_or(0.0)).collect();
    let u: Vec<f64> = kind.width_names().iter().map(|n| val(n).map_or(0.0, |s| 1.0 / (s * s))).collect();
    // The fit's pulse-to-pulse scatter adds τ² to every point's variance.
    let tau2 = match (&d.y_err, &rep.stats.scatter) {
        (Some(_), Some(sc)) => sc.tau * sc.tau,
        _ => 0.0,
    };
    let mut fitted = Vec::with_capacity(d.n_points());
    let mut norm = Vec::with_capacity(d.n_points());
    for i in 0..d.n_points() {
        let x: Vec<f64> = d.width_coords.iter().map(|c| c[i]).collect();
        let m = model_value(kind, rep, &x);
        let mut var = d.y_err.as_ref().map_or(1.0, |e| e[i] * e[i]) + tau2;
        if rep.stats.errors_in_variables
            && let Some(xe) = &d.x_err
        {
            let g = d.coord_gradient(i, &b, &u);
            var += g.iter().zip(xe).map(|(g, e)| (g * e[i]).powi(2)).sum::<f64>();
        }
        fitted.push(m);
        norm.push((d.y[i] - m) / var.sqrt());
    }
    (fitted, norm)
}

fn quantile(v: &[f64], q: f64) -> f64 {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if s.is_empty() {
        return 0.0;
    }
    // The element a total-order sort would put there (equal in that order is the same bits).
    let k = ((s.len() - 1) as f64 * q).round() as usize;
    *s.select_nth_unstable_by(k, f64::total_cmp).1
}

/// Coordinate names and units of a model's width coordinates.
fn coord_labels(kind: ModelKind) -> Vec<(&'static str, &'static str)> {
    match kind {
        ModelKind::Plane => vec![("θ", "rad"), ("r_s", "m"), ("r_k", "m")],
        ModelKind::Xy => vec![("θx", "rad"), ("r_x", "m"), ("θy", "rad"), ("r_y", "m")],
        ModelKind::Axial => vec![("θ", "rad"), ("|r|", "m")],
    }
}

pub(super) fn field_unit(field: &str) -> &'static str {
    if field.starts_with("c_m") { "N/W" } else { "N·m/W" }
}

/// A field's figures: the data with error bars against θ and against r (the
/// model drawn through slices of the other coordinate at its 10%, 50% and
/// 90% quantiles, the rest at their medians), the points coloured by that
/// other coordinate; the normalised residuals against the fitted value, each
/// coordinate and the pulse (the fit's row order); their normal Q–Q plot.
pub fn field_figures(rep: &FieldReport, data: &FieldData) -> Vec<Figure> {
    let d = &data.design;
    let kind = d.kind;
    let labels = coord_labels(kind);
    let unit = field_unit(&rep.field);
    let f = &rep.field;
    let medians: Vec<f64> = d.width_coords.iter().map(|c| quantile(c, 0.5)).collect();
    let mut data_charts = Vec::new();
    for (axis, other) in [(0usize, 1usize), (1, 0)] {
        let xs = &d.width_coords[axis];
        let (lo, hi) = (quantile(xs, 0.0), quantile(xs, 1.0));
        let (ln, lu) = labels[axis];
        let (on, ou) = labels[other];
        let mut c = Chart::new(format!("{f} against {ln}"), format!("{ln} [{lu}]"), format!("{f} [{unit}]"));
        c.note = format!("colour: {on}; lines: the model at three values of {on}, the rest at medians");
        let others = &d.width_coords[other];
        let range = (quantile(others, 0.0), quantile(others, 1.0));
        let shade = |v: f64| hex(viridis((v - range.0) / (range.1 - range.0)));
        c.marks.push(Mark::Colored {
            name: "data ±1σ".into(),
            pts: xs.iter().copied().zip(d.y.iter().copied()).collect(),
            values: others.clone(),
            range,
            scale_label: format!("{on} [{ou}]"),
            y_err: d.y_err.clone(),
        });
        for q in [0.1, 0.5, 0.9] {
            let s = quantile(others, q);
            let pts: Vec<(f64, f64)> = (0..=120)
                .map(|i| {
                    let v = lo + (hi - lo) * i as f64 / 120.0;
                    let mut x = medians.clone();
                    x[axis] = v;
                    x[other] = s;
                    (v, model_value(kind, rep, &x))
                })
                .collect();
            c.marks.push(Mark::Line {
                name: format!("{on} = {s:.3e} {ou}"),
                pts,
                color: shade(s),
                dashed: false,
                dots: false,
                legend: true,
            });
        }
        data_charts.push(c);
    }
    let (fitted, norm) = normalised_residuals(rep, data);
    let resid_chart = |title: String, xl: String, xs: &[f64]| {
        let mut c = Chart::new(title, xl, "(c − model)/σ")
            .mark(Mark::HLine { y: 0.0, label: "0".into(), color: GREY.into(), legend: false })
            .mark(Mark::HLine { y: 2.0, label: "+2".into(), color: GREY.into(), legend: false })
            .mark(Mark::HLine { y: -2.0, label: "−2".into(), color: GREY.into(), legend: false })
            .mark(Mark::Points {
                name: "normalised residual".into(),
                pts: xs.iter().copied().zip(norm.iter().copied()).collect(),
                y_err: None,
                color: color(0),
                shape: Shape::Dot,
                legend: false,
            });
        c.size_px = (380.0, 300.0);
        c
    };
    let mut res = vec![resid_chart(format!("{f}: residuals against fit"), format!("fitted {f} [{unit}]"), &fitted)];
    for (j, (n, u)) in labels.iter().enumerate() {
        res.push(resid_chart(format!("{f}: residuals against {n}"), format!("{n} [{u}]"), &d.width_coords[j]));
    }
    // The fit's rows are the pulse table's kept rows, in the table's order.
    let row: Vec<f64> = (0..norm.len()).map(|i| i as f64).collect();
    res.push(resid_chart(format!("{f}: residuals against pulse"), "pulse, in pulse-table order".into(), &row));
    let mut sorted: Vec<f64> = norm.iter().copied().filter(|x| x.is_finite()).collect();
    sorted.sort_by(f64::total_cmp);
    let n = sorted.len();
    let std_normal = Normal::standard();
    let qq: Vec<(f64, f64)> =
        sorted.iter().enumerate().map(|(i, r)| (std_normal.inverse_cdf((i as f64 + 0.5) / n as f64), *r)).collect();
    let lim = qq.iter().flat_map(|p| [p.0.abs(), p.1.abs()]).fold(3.0, f64::max);
    let mut qc = Chart::new(format!("{f}: normal Q–Q of the normalised residuals"), "normal quantile", "residual/σ")
        .mark(Mark::Line {
            name: "y = x".into(),
            pts: vec![(-lim, -lim), (lim, lim)],
            color: GREY.into(),
            dashed: true,
            dots: false,
            legend: true,
        })
        .mark(Mark::Points {
            name: "residuals".into(),
            pts: qq,
            y_err: None,
            color: color(0),
            shape: Shape::Dot,
            legend: false,
        });
    qc.note = format!("{n} pulses");
    vec![
        Figure {
            name: format!("field_{f}_data"),
            caption: format!("{f}: data with 1σ error bars and the fitted model through slices"),
            charts: data_charts,
            cols: 2,
        },
        Figure {
            name: format!("field_{f}_residuals"),
            caption: format!("{f}: normalised residuals against the fitted value, each coordinate and the pulse"),
            cols: res.len().min(3),
            charts: res,
        },
        Figure { name: format!("field_{f}_qq"), caption: format!("{f}: normal Q–Q plot"), charts: vec![qc], cols: 1 },
    ]
}

/// Histogram counts of `v` over `bins` equal bins from 0 to the 99.5%
/// quantile (values above go to the last bin).
pub fn histogram(v: &[f64], lo: f64, hi: f64, bins: usize) -> (Vec<f64>, Vec<f64>) {
    let hi = if hi > lo { hi } else { lo + 1.0 };
    let edges: Vec<f64> = (0..=bins).map(|i| lo + (hi - lo) * i as f64 / bins as f64).collect();
    let mut counts = vec![0.0; bins];
    for x in v.iter().filter(|x| x.is_finite()) {
        let k = (((x - lo) / (hi - lo)) * bins as f64).floor().clamp(0.0, (bins - 1) as f64) as usize;
        counts[k] += 1.0;
    }
    (edges, counts)
}

/// A histogram of the reprojection residuals, one panel per camera.
pub fn camera_histograms(res: &MarkerResiduals) -> Option<Figure> {
    if res.by_camera.is_empty() {
        return None;
    }
    let charts = res
        .by_camera
        .iter()
        .enumerate()
        .map(|(i, (cam, v))| {
            let hi = quantile(v, 0.995);
            let (edges, counts) = histogram(v, 0.0, hi, 40);
            let rms = (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt();
            let title = if res.unit == "px" { format!("camera {cam}") } else { "lab (3D tracks)".to_string() };
            let mut c = Chart::new(title, format!("residual [{}]", res.unit), "markers").mark(Mark::Bars {
                name: format!("camera {cam}"),
                edges,
                counts,
                color: color(i),
            });
            c.note = format!("{} markers, RMS {rms:.3} {}", v.len(), res.unit);
            c.size_px = (420.0, 300.0);
            c
        })
        .collect::<Vec<_>>();
    Some(Figure {
        name: "cameras_reprojection".into(),
        caption: "Residuals of the markers against the fitted poses, reprojected into each camera".into(),
        cols: charts.len().min(3),
        charts,
    })
}

/// The (δ, ε) cloud with the verdict regions shaded and the point estimate,
/// and the marginal histogram of δ with 0 marked. At most `max_points` of
/// the draws are plotted in the cloud (the first ones); the histogram uses all.
pub fn criteria_figures(draws: &[Draw], delta: f64, epsilon: f64, max_points: usize) -> Vec<Figure> {
    let ds: Vec<f64> = draws.iter().map(|d| d.delta).collect();
    let es: Vec<f64> = draws.iter().map(|d| d.epsilon).collect();
    let (dlo, dhi) = (quantile(&ds, 0.001).min(0.0).min(delta), quantile(&ds, 0.999).max(0.0).max(delta));
    let (elo, ehi) = (quantile(&es, 0.001).min(0.0).min(epsilon), quantile(&es, 0.999).max(0.0).max(epsilon));
    let padr = |lo: f64, hi: f64| {
        let w = (hi - lo).max(f64::MIN_POSITIVE);
        (lo - 0.08 * w, hi + 0.08 * w)
    };
    let xr = padr(dlo, dhi);
    let yr = padr(elo, ehi);
    let mut cloud =
        Chart::new("Monte Carlo cloud of (δ, ε)", "δ [J⁻²s⁻²] (Eq. 8)", "ε [J⁻¹s⁻¹] (Eq. 15; a + d for δ < 0)")
            .mark(Mark::Region {
                name: "unstable-oscillatory (δ < 0)".into(),
                x: (f64::NEG_INFINITY, 0.0),
                y: (f64::NEG_INFINITY, f64::INFINITY),
                color: "#ff7f0e".into(),
            })
            .mark(Mark::Region {
                name: "unstable-divergent (δ > 0, ε > 0)".into(),
                x: (0.0, f64::INFINITY),
                y: (0.0, f64::INFINITY),
                color: RED.into(),
            })
            .mark(Mark::Region {
                name: "beam-riding (δ > 0, ε < 0)".into(),
                x: (0.0, f64::INFINITY),
                y: (f64::NEG_INFINITY, 0.0),
                color: "#2ca02c".into(),
            });
    let mut by_verdict: BTreeMap<&'static str, Vec<(f64, f64)>> = BTreeMap::new();
    for d in draws.iter().take(max_points) {
        by_verdict.entry(d.verdict.as_str()).or_default().push((d.delta, d.epsilon));
    }
    for (i, (v, pts)) in by_verdict.into_iter().enumerate() {
        cloud.marks.push(Mark::Points {
            name: format!("draws: {v}"),
            pts,
            y_err: None,
            color: color([0, 4, 9, 7][i % 4]),
            shape: Shape::Dot,
            legend: true,
        });
    }
    cloud.marks.push(Mark::Points {
        name: "point estimate".into(),
        pts: vec![(delta, epsilon)],
        y_err: None,
        color: "#000".into(),
        shape: Shape::Cross,
        legend: true,
    });
    cloud.marks.push(Mark::VLine { x: 0.0, label: "δ = 0".into(), color: "#000".into(), legend: false });
    cloud.marks.push(Mark::HLine { y: 0.0, label: "ε = 0".into(), color: "#000".into(), legend: false });
    cloud.x_range = Some(xr);
    cloud.y_range = Some(yr);
    cloud.note = format!("{} of {} draws shown", draws.len().min(max_points), draws.len());
    cloud.size_px = (820.0, 460.0);
    cloud.legend = LegendPlace::Outside;
    let (edges, counts) = histogram(&ds, xr.0, xr.1, 60);
    let mut hist = Chart::new("Marginal distribution of δ", "δ [J⁻²s⁻²]", "draws")
        .mark(Mark::Bars { name: "δ draws".into(), edges, counts, color: color(0) })
        .mark(Mark::VLine { x: 0.0, label: "δ = 0".into(), color: "#000".into(), legend: false })
        .mark(Mark::VLine { x: delta, label: "point estimate".into(), color: RED.into(), legend: false });
    hist.note = "black: δ = 0 (beam-riding needs δ ≥ 0); red: the point estimate".into();
    hist.size_px = (820.0, 400.0);
    vec![
        Figure {
            name: "criteria_mc_cloud".into(),
            caption: "Monte Carlo cloud of (δ, ε) over the fitted slope covariance, verdict regions shaded".into(),
            charts: vec![cloud],
            cols: 1,
        },
        Figure {
            name: "criteria_delta_histogram".into(),
            caption: "Marginal histogram of δ".into(),
            charts: vec![hist],
            cols: 1,
        },
    ]
}

#[cfg(test)]
#[path = "figures_tests.rs"]
mod tests;
