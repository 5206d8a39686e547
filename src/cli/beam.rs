//! `fitcoupling beam`: beam positioning (Takahashi and Ohnishi, paper §4.5),
//! flight duration against feedback gain and latency, with and without spin.

use std::path::PathBuf;
use std::process::ExitCode;

use super::args::{StudyFlight, parse_counts, parse_list, parse_range};
use fitcoupling::io::table_file::write_table;
use fitcoupling::plot::{Chart, Figure, Mark, color, write_figure};
use fitcoupling::sim::studies::beam_positioning::{BeamPoint, BeamStudy, beam_study};
use fitcoupling::sim::studies::map::Axis;
use fitcoupling::table::{ColumnData, Table};

/// Beam positioning: before each pulse the beam moves towards the measured
/// lateral position (noise --noise-m, measured --latency pulses earlier) by
/// the fraction --gain; hover flights of the file's craft from each launch.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Coefficient file (fitcoupling-coefficients/1).
    pub coeffs: PathBuf,
    /// Feedback gains: A:B:N.
    #[arg(long, default_value = "0:1:11")]
    pub gain: String,
    /// Latencies in pulses (comma-separated).
    #[arg(long = "latency-pulses", alias = "latency", default_value = "0,1,2,4")]
    pub latency: String,
    /// Spin rates, rpm (comma-separated; 0 = without spin).
    #[arg(long, default_value = "0,2000")]
    pub spin_rpm: String,
    /// Position measurement noise σ per axis, m.
    #[arg(long, default_value_t = 1e-4)]
    pub noise_m: f64,
    /// Launch offsets r0, m (comma-separated or A:B:N; paired with --theta0-rad).
    #[arg(long = "r0-m", alias = "r0", default_value = "0.001,0.0005", allow_hyphen_values = true)]
    pub r0: String,
    /// Launch inclinations θ0, rad (comma-separated or A:B:N).
    #[arg(long = "theta0-rad", alias = "theta0", default_value = "0,0.005", allow_hyphen_values = true)]
    pub theta0: String,
    #[command(flatten)]
    pub flight: StudyFlight,
    /// Data out (CSV or Parquet by extension).
    #[arg(long, default_value = "beam.csv")]
    pub out: PathBuf,
    /// Figure out (SVG, or PNG for .png).
    #[arg(long, default_value = "beam.svg")]
    pub plot: PathBuf,
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let setup = a.flight.inertia.load_setup(&a.coeffs)?;
    let (lo, hi, n) = parse_range("gain", &a.gain)?;
    let gains = Axis::new(lo, hi, n)?.values();
    let latencies = parse_counts("latency", &a.latency)?;
    let spins = parse_list("spin-rpm", &a.spin_rpm)?;
    let (base, launches) =
        super::simulate::hover_study(&setup, &a.coeffs, (&a.r0, &a.theta0), &a.flight, (&a.out, &a.plot))?;
    let study = BeamStudy {
        gains: &gains,
        latencies: &latencies,
        spins_rpm: &spins,
        noise_m: a.noise_m,
        launches: &launches,
        seed: a.flight.seed,
    };
    let pts = beam_study(&setup, &base, &study)?;
    write_table(&a.out, &table(&pts)?)?;
    write_figure(&a.plot, &figure(&pts, &spins, &latencies, a.flight.duration_s))?;
    println!(
        "Beam positioning (paper §4.5): hover at P = {} W, noise σ = {} m, {} launches, {} s",
        base.power_w,
        a.noise_m,
        launches.len(),
        a.flight.duration_s
    );
    println!("{:>9} {:>8} {:>6} {:>12} {:>8}", "spin/rpm", "latency", "gain", "mean t/s", "full");
    for p in &pts {
        println!(
            "{:>9.0} {:>8} {:>6.2} {:>12.3} {:>8.2}",
            p.spin_rpm, p.latency_pulses, p.gain, p.mean_duration_s, p.fraction_full_duration
        );
    }
    println!("wrote {} and {}", a.out.display(), a.plot.display());
    Ok(ExitCode::SUCCESS)
}

fn table(p: &[BeamPoint]) -> anyhow::Result<Table> {
    let mut t = Table::new();
    let rows: Vec<_> = p
        .iter()
        .map(|x| (x.spin_rpm, x.latency_pulses, x.gain, x.mean_duration_s, x.min_duration_s, x.fraction_full_duration))
        .collect();
    push_flight_columns(&mut t, &rows)?;
    Ok(t)
}

/// The columns `beam` and `beam-control` share: `spin_rpm`,
/// `latency_pulses`, `gain`, `mean_duration_s`, `min_duration_s`,
/// `fraction_full_duration`, from a row of those values per point.
pub(crate) fn push_flight_columns(t: &mut Table, rows: &[(f64, usize, f64, f64, f64, f64)]) -> anyhow::Result<()> {
    t.push("spin_rpm", ColumnData::F64(rows.iter().map(|x| x.0).collect()))?;
    t.push("latency_pulses", ColumnData::I64(rows.iter().map(|x| x.1 as i64).collect()))?;
    t.push("gain", ColumnData::F64(rows.iter().map(|x| x.2).collect()))?;
    t.push("mean_duration_s", ColumnData::F64(rows.iter().map(|x| x.3).collect()))?;
    t.push("min_duration_s", ColumnData::F64(rows.iter().map(|x| x.4).collect()))?;
    t.push("fraction_full_duration", ColumnData::F64(rows.iter().map(|x| x.5).collect()))?;
    Ok(())
}

fn figure(p: &[BeamPoint], spins: &[f64], latencies: &[usize], duration_s: f64) -> Figure {
    let panels = spins
        .iter()
        .map(|&rpm| {
            let title = if rpm == 0.0 {
                "beam positioning, no spin".into()
            } else {
                format!("beam positioning, spin {rpm} rpm")
            };
            let mut c = Chart::new(title, "feedback gain", "mean flight duration / s").sized(640.0, 460.0);
            for (i, &lat) in latencies.iter().enumerate() {
                let pts = p
                    .iter()
                    .filter(|x| x.spin_rpm == rpm && x.latency_pulses == lat)
                    .map(|x| (x.gain, x.mean_duration_s))
                    .collect();
                let name = format!("latency {lat} pulses");
                c.marks.push(Mark::Line { name, pts, color: color(i), dashed: false, dots: true, legend: true });
            }
            c.mark(Mark::hline(duration_s, "simulated time"))
        })
        .collect();
    Figure::grid(panels, 2)
}
