//! `fitcoupling beam-control`: closed-loop beam positioning with a designed
//! controller (LQR on offset and tilt, the latency as delay states) against
//! the proportional follower of `fitcoupling beam` (paper §4.5), over spin
//! rate, latency and gain.

use std::path::PathBuf;
use std::process::ExitCode;

use serde::Serialize;

use super::args::{StudyFlight, parse_counts, parse_list, parse_range};
use fitcoupling::io::json::write_json;
use fitcoupling::io::table_file::write_table;
use fitcoupling::plot::{Chart, Figure, HeatMap, LegendPlace, Mark, Shape, color, write_figure, write_heatmap};
use fitcoupling::sim::studies::beam_control::{
    Comparison, ControlPoint, ControlStudy, Controller, DesignSummary, LatencyLimit, compare_at, control_study,
    design_summaries, latency_limits,
};
use fitcoupling::sim::studies::map::Axis;
use fitcoupling::sim::{ActuatorLimits, MeasurementNoise};
use fitcoupling::stability::control::Weights;
use fitcoupling::table::{ColumnData, Table};

/// Closed-loop beam positioning: hover flights of the file's craft with the
/// designed controller and with the proportional follower, for each spin
/// rate, latency and gain; measurement noise, latency and actuator limits
/// as given.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Coefficient file (fitcoupling-coefficients/1).
    pub coeffs: PathBuf,
    /// Latencies in pulses (comma-separated).
    #[arg(long = "latency-pulses", default_value = "0,1,2,3,4,5,6,7,8")]
    pub latency: String,
    /// Spin rates, rpm (comma-separated or A:B:N; 0 = without spin).
    #[arg(long, default_value = "0,250,500,1000,2000")]
    pub spin_rpm: String,
    /// Gains of the proportional follower per pulse: A:B:N.
    #[arg(long, default_value = "0:1:11")]
    pub gain: String,
    /// Multiples of the designed gain: A:B:N (1 = the design).
    #[arg(long, default_value = "0:2:9")]
    pub gain_scale: String,
    /// Position measurement noise σ per axis, m.
    #[arg(long, allow_hyphen_values = true, default_value_t = 1e-4)]
    pub noise_m: f64,
    /// Tilt measurement noise σ per axis, rad.
    #[arg(long, allow_hyphen_values = true, default_value_t = 1e-3)]
    pub noise_rad: f64,
    /// Largest beam move per pulse, m (inf: no limit).
    #[arg(long, allow_hyphen_values = true, default_value_t = 0.005)]
    pub max_step_m: f64,
    /// Largest beam offset from the lab axis, m (inf: no limit).
    #[arg(long, allow_hyphen_values = true, default_value_t = 0.05)]
    pub max_offset_m: f64,
    /// LQR weight: acceptable craft position from the lab axis, m.
    #[arg(long, allow_hyphen_values = true, default_value_t = Weights::default().position_ref_m)]
    pub position_ref_m: f64,
    /// LQR weight: acceptable tilt, rad.
    #[arg(long, allow_hyphen_values = true, default_value_t = Weights::default().tilt_ref_rad)]
    pub tilt_ref_rad: f64,
    /// LQR weight: acceptable beam position relative to the craft, m.
    #[arg(long, allow_hyphen_values = true, default_value_t = Weights::default().beam_offset_ref_m)]
    pub beam_offset_ref_m: f64,
    /// Noise streams (seeds) per launch.
    #[arg(long, default_value_t = 4)]
    pub seeds: usize,
    /// Launch offsets r0, m (comma-separated or A:B:N; paired with --theta0-rad).
    #[arg(long = "r0-m", default_value = "0.001,0.0005", allow_hyphen_values = true)]
    pub r0: String,
    /// Launch inclinations θ0, rad (comma-separated or A:B:N).
    #[arg(long = "theta0-rad", default_value = "0,0.005", allow_hyphen_values = true)]
    pub theta0: String,
    #[command(flatten)]
    pub flight: StudyFlight,
    /// The map, one row per (controller, spin, latency, gain) (CSV or Parquet by extension).
    #[arg(long, default_value = "beam_control.csv")]
    pub out: PathBuf,
    /// Heat maps of the mean flight duration over gain and latency (SVG, or PNG for .png).
    #[arg(long, default_value = "beam_control.svg")]
    pub plot: PathBuf,
    /// The largest latency against spin rate (SVG, or PNG for .png).
    #[arg(long, default_value = "beam_control_latency.svg")]
    pub plot_latency: PathBuf,
    /// The designs, latency limits and comparisons (JSON).
    #[arg(long, default_value = "beam_control.json")]
    pub json: PathBuf,
}

#[derive(Debug, Serialize)]
struct Summary<'a> {
    format: &'static str,
    coeffs: String,
    power_w: f64,
    duration_s: f64,
    noise_m: f64,
    noise_rad: f64,
    max_step_m: f64,
    max_offset_m: f64,
    position_ref_m: f64,
    tilt_ref_rad: f64,
    beam_offset_ref_m: f64,
    flights_per_point: usize,
    designs: Vec<DesignSummary>,
    latency_limits: &'a [LatencyLimit],
    latency_1: Vec<Comparison>,
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let setup = a.flight.inertia.load_setup(&a.coeffs)?;
    let latencies = parse_counts("latency-pulses", &a.latency)?;
    let spins = parse_list("spin-rpm", &a.spin_rpm)?;
    let (lo, hi, n) = parse_range("gain", &a.gain)?;
    let gains = Axis::new(lo, hi, n)?.values();
    let (lo, hi, n) = parse_range("gain-scale", &a.gain_scale)?;
    let scales = Axis::new(lo, hi, n)?.values();
    anyhow::ensure!(a.seeds >= 1, "--seeds: expected at least 1, found 0");
    for out in [&a.plot_latency, &a.json] {
        fitcoupling::io::ensure_not_input(out, &[&a.coeffs])?;
    }
    let (base, launches) =
        super::simulate::hover_study(&setup, &a.coeffs, (&a.r0, &a.theta0), &a.flight, (&a.out, &a.plot))?;
    let limits = ActuatorLimits::new(a.max_step_m, a.max_offset_m).map_err(|e| anyhow::anyhow!("{}", flag(&e)))?;
    let weights = Weights {
        position_ref_m: a.position_ref_m,
        tilt_ref_rad: a.tilt_ref_rad,
        beam_offset_ref_m: a.beam_offset_ref_m,
    };
    let study = ControlStudy {
        weights,
        noise: MeasurementNoise { noise_m: a.noise_m, noise_rad: a.noise_rad },
        limits,
        spins_rpm: &spins,
        latencies: &latencies,
        gains: &gains,
        gain_scales: &scales,
        launches: &launches,
        seeds: a.seeds,
        seed: a.flight.seed,
    };
    let pts = control_study(&setup, &base, &study).map_err(|e| anyhow::anyhow!("{}", flag(&e)))?;
    let lims = latency_limits(&pts, &spins, &latencies);
    let designs =
        design_summaries(&setup, &base, &spins, &latencies, &weights).map_err(|e| anyhow::anyhow!("{}", flag(&e)))?;
    let latency_1: Vec<Comparison> = spins.iter().map(|&rpm| compare_at(&pts, rpm, 1)).collect();
    write_table(&a.out, &table(&pts)?)?;
    write_heatmap(&a.plot, &heatmaps(&pts, &spins, &latencies, &gains, &scales, a.flight.duration_s))?;
    write_figure(&a.plot_latency, &latency_figure(&lims, &latencies))?;
    let summary = Summary {
        format: "fitcoupling-beam-control/1",
        coeffs: a.coeffs.display().to_string(),
        power_w: base.power_w,
        duration_s: a.flight.duration_s,
        noise_m: a.noise_m,
        noise_rad: a.noise_rad,
        max_step_m: a.max_step_m,
        max_offset_m: a.max_offset_m,
        position_ref_m: weights.position_ref_m,
        tilt_ref_rad: weights.tilt_ref_rad,
        beam_offset_ref_m: weights.beam_offset_ref_m,
        flights_per_point: launches.len() * a.seeds,
        designs,
        latency_limits: &lims,
        latency_1,
    };
    write_json(&a.json, &summary)?;
    print_summary(&summary, &lims);
    println!("wrote {}, {}, {} and {}", a.out.display(), a.plot.display(), a.plot_latency.display(), a.json.display());
    Ok(ExitCode::SUCCESS)
}

/// A library error with its field named as the flag that sets it.
fn flag(e: &dyn std::fmt::Display) -> String {
    let text = e.to_string();
    for (field, opt) in [
        ("max_step_m", "max-step-m"),
        ("max_offset_m", "max-offset-m"),
        ("noise_m", "noise-m"),
        ("noise_rad", "noise-rad"),
        ("position_ref_m", "position-ref-m"),
        ("tilt_ref_rad", "tilt-ref-rad"),
        ("beam_offset_ref_m", "beam-offset-ref-m"),
        ("gain_scale", "gain-scale"),
    ] {
        if let Some(rest) = text.strip_prefix(&format!("{field}:")) {
            return format!("--{opt}:{rest}");
        }
    }
    text
}

fn print_summary(s: &Summary<'_>, lims: &[LatencyLimit]) {
    println!(
        "Closed-loop beam positioning (paper §4.5): hover at P = {} W, {} s, {} flights per point",
        s.power_w, s.duration_s, s.flights_per_point
    );
    println!(
        "noise σ = {} m, {} rad; actuator ≤ {} m per pulse, ≤ {} m from the axis; LQR refs X {} m, θ {} rad, beam−craft {} m",
        s.noise_m, s.noise_rad, s.max_step_m, s.max_offset_m, s.position_ref_m, s.tilt_ref_rad, s.beam_offset_ref_m
    );
    println!("\nLargest latency at which every flight stays up (best gain of the grid):");
    println!("{:>9} {:>13} {:>9} {:>7}", "spin/rpm", "controller", "latency", "gain");
    for l in lims {
        let lat = match (l.largest_latency_pulses, l.at_list_end) {
            (None, _) => "none".to_string(),
            (Some(v), true) => format!("≥{v}"),
            (Some(v), false) => v.to_string(),
        };
        let gain = l.gain.map_or("-".to_string(), |g| format!("{g:.2}"));
        println!("{:>9.0} {:>13} {:>9} {:>7}", l.spin_rpm, l.controller.as_str(), lat, gain);
    }
    println!(
        "\nAt one pulse of latency (mean flight time, fraction of flights up, offset from the beam, tilt, linear radius ρ):"
    );
    let cell = |p: &Option<ControlPoint>| {
        p.map_or("-".to_string(), |p| {
            format!(
                "g {:.2}: {:.2} s, {:.2} up, rms offset {:.2} mm, max {:.2} mm, rms tilt {:.2} mrad, ρ {:.4}",
                p.gain,
                p.mean_duration_s,
                p.fraction_full_duration,
                1e3 * p.rms_offset_m,
                1e3 * p.max_offset_m,
                1e3 * p.rms_tilt_rad,
                p.linear_radius
            )
        })
    };
    for c in &s.latency_1 {
        println!("  spin {:>5.0} rpm  proportional (best)  {}", c.spin_rpm, cell(&c.proportional_best));
        println!("  {:>14}  lqr (design)         {}", "", cell(&c.designed));
        println!("  {:>14}  lqr (best scale)     {}", "", cell(&c.designed_best));
    }
    println!("\nDesigned loop on the linear pulse map (spectral radius per latency):");
    for d in &s.designs {
        if d.latency_pulses <= 1 {
            println!(
                "  spin {:>5.0} rpm, latency {}: ρ = {:.6}; G_y (u_x row) = {:?}",
                d.spin_rpm,
                d.latency_pulses,
                d.linear_radius,
                d.g_y[0].iter().map(|v| format!("{v:.4e}")).collect::<Vec<_>>()
            );
        }
    }
}

fn table(p: &[ControlPoint]) -> anyhow::Result<Table> {
    let mut t = Table::new();
    t.push("controller", ColumnData::Str(p.iter().map(|x| x.controller.as_str().to_string()).collect()))?;
    let rows: Vec<_> = p
        .iter()
        .map(|x| (x.spin_rpm, x.latency_pulses, x.gain, x.mean_duration_s, x.min_duration_s, x.fraction_full_duration))
        .collect();
    super::beam::push_flight_columns(&mut t, &rows)?;
    t.push("rms_offset_m", ColumnData::F64(p.iter().map(|x| x.rms_offset_m).collect()))?;
    t.push("max_offset_m", ColumnData::F64(p.iter().map(|x| x.max_offset_m).collect()))?;
    t.push("rms_tilt_rad", ColumnData::F64(p.iter().map(|x| x.rms_tilt_rad).collect()))?;
    t.push("flights", ColumnData::I64(p.iter().map(|x| x.flights as i64).collect()))?;
    t.push("linear_radius", ColumnData::F64(p.iter().map(|x| x.linear_radius).collect()))?;
    Ok(t)
}

/// Mean flight duration over (gain, latency): each controller at the first
/// and the last spin rate.
fn heatmaps(
    p: &[ControlPoint],
    spins: &[f64],
    latencies: &[usize],
    gains: &[f64],
    scales: &[f64],
    duration_s: f64,
) -> Vec<HeatMap> {
    let mut which = vec![spins[0]];
    if spins.len() > 1 {
        which.push(spins[spins.len() - 1]);
    }
    let mut maps = Vec::new();
    for &rpm in &which {
        for (c, xs, label) in [
            (Controller::Proportional, gains, "proportional gain per pulse"),
            (Controller::Designed, scales, "multiple of the designed LQR gain"),
        ] {
            let mut values = Vec::with_capacity(xs.len() * latencies.len());
            for &lat in latencies {
                for &g in xs {
                    let v = p
                        .iter()
                        .find(|x| x.controller == c && x.spin_rpm == rpm && x.latency_pulses == lat && x.gain == g)
                        .map_or(f64::NAN, |x| x.mean_duration_s);
                    values.push(v);
                }
            }
            maps.push(HeatMap {
                title: format!("{c}, spin {rpm} rpm"),
                x_label: label.into(),
                y_label: "latency / pulses".into(),
                colorbar_label: "mean flight duration / s".into(),
                x: xs.to_vec(),
                y: latencies.iter().map(|&l| l as f64).collect(),
                values,
                range: Some((0.0, duration_s)),
            });
        }
    }
    maps
}

/// The largest latency against spin rate; −1 where even the smallest
/// latency of the list loses a flight, the largest latency of the list where
/// every one keeps them all (the limit is then at least that).
fn latency_figure(lims: &[LatencyLimit], latencies: &[usize]) -> Figure {
    let top = latencies.iter().max().copied().unwrap_or(0);
    let mut c = Chart::new(
        format!("largest latency with every flight up ({top} = the whole list)"),
        "spin rate / rpm",
        "largest latency / pulses (−1: none)",
    )
    .sized(640.0, 460.0);
    c.legend = LegendPlace::Outside;
    for (i, ctl) in Controller::ALL.into_iter().enumerate() {
        let pts = lims
            .iter()
            .filter(|l| l.controller == ctl)
            .map(|l| (l.spin_rpm, l.largest_latency_pulses.map_or(-1.0, |v| v as f64)))
            .collect();
        let shape = if i == 0 { Shape::Cross } else { Shape::Dot };
        c.marks.push(Mark::Points { name: ctl.to_string(), pts, y_err: None, color: color(i), shape, legend: true });
    }
    Figure::grid(vec![c], 1)
}
