//! `fitcoupling spin`: flight duration of the hover craft against its axial
//! spin rate (paper §4.4), in the pulsed simulator.

use std::path::PathBuf;
use std::process::ExitCode;

use super::args::{StudyFlight, parse_range};
use fitcoupling::io::table_file::write_table;
use fitcoupling::plot::{Chart, Figure, Mark, color, write_figure, xy};
use fitcoupling::sim::studies::map::Axis;
use fitcoupling::sim::studies::spin::{SpinPoint, spin_study};
use fitcoupling::table::{ColumnData, Table};

/// Spin stabilisation: for each spin rate, hover flights of the file's craft
/// (laser from the file, launched at rest at 6 cm) from each launch
/// condition; durations, largest inclination and offset.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Coefficient file (fitcoupling-coefficients/1).
    pub coeffs: PathBuf,
    /// Spin rates, rpm: A:B:N.
    #[arg(long, default_value = "0:3000:13")]
    pub spin_rpm: String,
    /// Launch offsets r0, m (comma-separated or A:B:N; paired with --theta0-rad).
    #[arg(long = "r0-m", alias = "r0", default_value = "0.001,0.0005,0", allow_hyphen_values = true)]
    pub r0: String,
    /// Launch inclinations θ0, rad (comma-separated or A:B:N).
    #[arg(long = "theta0-rad", alias = "theta0", default_value = "0,0.005,0.01", allow_hyphen_values = true)]
    pub theta0: String,
    #[command(flatten)]
    pub flight: StudyFlight,
    /// Data out (CSV or Parquet by extension).
    #[arg(long, default_value = "spin.csv")]
    pub out: PathBuf,
    /// Figure out (SVG, or PNG for .png).
    #[arg(long, default_value = "spin.svg")]
    pub plot: PathBuf,
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let setup = a.flight.inertia.load_setup(&a.coeffs)?;
    let (lo, hi, n) = parse_range("spin-rpm", &a.spin_rpm)?;
    let spins = Axis::new(lo, hi, n)?.values();
    let (base, launches) =
        super::simulate::hover_study(&setup, &a.coeffs, (&a.r0, &a.theta0), &a.flight, (&a.out, &a.plot))?;
    let pts = spin_study(&setup, &base, &spins, &launches, a.flight.seed)?;
    write_table(&a.out, &table(&pts)?)?;
    write_figure(&a.plot, &figure(&pts, a.flight.duration_s))?;
    println!(
        "Spin stabilisation (paper §4.4): hover at P = {} W, J_a = {} kg·m², {} launches, {} s",
        base.power_w,
        setup.inertia_axial_kg_m2,
        launches.len(),
        a.flight.duration_s
    );
    println!(
        "{:>9} {:>12} {:>12} {:>10} {:>12} {:>12}",
        "spin/rpm", "mean t/s", "min t/s", "full", "max θ/deg", "max r/mm"
    );
    for p in &pts {
        println!(
            "{:>9.0} {:>12.3} {:>12.3} {:>10.2} {:>12.3} {:>12.3}",
            p.spin_rpm,
            p.mean_duration_s,
            p.min_duration_s,
            p.fraction_full_duration,
            p.max_theta_rad.to_degrees(),
            p.max_offset_m * 1e3
        );
    }
    println!("wrote {} and {}", a.out.display(), a.plot.display());
    Ok(ExitCode::SUCCESS)
}

fn table(p: &[SpinPoint]) -> anyhow::Result<Table> {
    let mut t = Table::new();
    let mut f = |name: &str, g: &dyn Fn(&SpinPoint) -> f64| {
        t.push(name, ColumnData::F64(p.iter().map(g).collect())).map(|_| ())
    };
    f("spin_rpm", &|x| x.spin_rpm)?;
    f("mean_duration_s", &|x| x.mean_duration_s)?;
    f("min_duration_s", &|x| x.min_duration_s)?;
    f("max_duration_s", &|x| x.max_duration_s)?;
    f("fraction_full_duration", &|x| x.fraction_full_duration)?;
    f("max_theta_rad", &|x| x.max_theta_rad)?;
    f("max_offset_m", &|x| x.max_offset_m)?;
    Ok(t)
}

fn figure(p: &[SpinPoint], duration_s: f64) -> Figure {
    let x: Vec<f64> = p.iter().map(|v| v.spin_rpm).collect();
    let col = |g: fn(&SpinPoint) -> f64| p.iter().map(g).collect::<Vec<f64>>();
    let line = |name: &str, y: Vec<f64>, c: usize| Mark::Line {
        name: name.into(),
        pts: xy(&x, &y),
        color: color(c),
        dashed: false,
        dots: true,
        legend: true,
    };
    let band = Mark::Band {
        name: "min to max".into(),
        x: x.clone(),
        lo: col(|v| v.min_duration_s),
        hi: col(|v| v.max_duration_s),
        color: color(0),
    };
    Figure::grid(
        vec![
            Chart::new("flight duration vs spin rate (hover craft)", "spin rate / rpm", "flight duration / s")
                .sized(640.0, 460.0)
                .mark(band)
                .mark(line("mean", col(|v| v.mean_duration_s), 0))
                .mark(Mark::hline(duration_s, "simulated time")),
            Chart::new("largest inclination and offset", "spin rate / rpm", "θ_max / deg, r_max / mm")
                .sized(640.0, 460.0)
                .mark(line("θ_max / deg", col(|v| v.max_theta_rad.to_degrees()), 0))
                .mark(line("r_max / mm", col(|v| v.max_offset_m * 1e3), 1)),
        ],
        2,
    )
}
