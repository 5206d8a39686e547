//! `fitcoupling alignment`: time until drop-off against launch offset and
//! launch inclination over several decades (paper §3.B.1, Fig. 3).

use std::path::PathBuf;
use std::process::ExitCode;

use super::args::{BeamRadius, parse_range};
use anyhow::Context;
use fitcoupling::io::json::read_coefficients;
use fitcoupling::io::table_file::write_table;
use fitcoupling::plot::{Chart, Figure, Mark, Scale, color, write_figure, xy};
use fitcoupling::sim::studies::alignment::{AlignmentPoint, Sweep, alignment_study, logspace};
use fitcoupling::sim::studies::{DropLimits, StudySetup};
use fitcoupling::table::{ColumnData, Table};

/// Time until drop-off vs launch offset r0 (θ0 = 0) and vs launch inclination
/// θ0 (r0 = 0), log-spaced over several decades, and the flight-time gain per
/// decade of better alignment, compared with the paper (< 1 s) and with
/// ln(10)/κ.
///
/// Drop-off in the quasi mode: |r| > --beam-radius-m or |θ| > --theta-max-rad.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Coefficient file (fitcoupling-coefficients/1).
    pub coeffs: PathBuf,
    /// Launch offsets r0, m, log-spaced: A:B:N.
    #[arg(long = "r0-m", alias = "offset-m", default_value = "1e-5:1e-2:31")]
    pub offset_m: String,
    /// Launch inclinations θ0, rad, log-spaced: A:B:N.
    #[arg(long = "theta0-rad", alias = "inclination-rad", default_value = "1e-4:1e-1:31")]
    pub inclination_rad: String,
    /// Longest flight simulated, s.
    #[arg(long, default_value_t = 30.0)]
    pub duration_s: f64,
    #[command(flatten)]
    pub radius: BeamRadius,
    /// Drop-off inclination, rad.
    #[arg(long, default_value_t = fitcoupling::sim::studies::DEFAULT_THETA_MAX_RAD)]
    pub theta_max_rad: f64,
    /// Data out (CSV or Parquet by extension).
    #[arg(long, default_value = "alignment.csv")]
    pub out: PathBuf,
    /// Figure out (SVG, or PNG for .png).
    #[arg(long, default_value = "alignment.svg")]
    pub plot: PathBuf,
    /// Skip the pulsed model (hover: the file's laser, launched at 6 cm).
    #[arg(long)]
    pub no_pulsed: bool,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

fn positive(name: &str, v: f64) -> anyhow::Result<f64> {
    anyhow::ensure!(v.is_finite() && v > 0.0, "--{name}: expected a finite positive number, found {v}");
    Ok(v)
}

fn log_range(name: &str, s: &str) -> anyhow::Result<Vec<f64>> {
    let (a, b, n) = parse_range(name, s)?;
    anyhow::ensure!(a > 0.0 && b > 0.0, "--{name}: log-spaced values must be positive, found {s}");
    Ok(logspace(a, b, n))
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let file = read_coefficients(&a.coeffs)?;
    let setup = StudySetup::from_file(&file).with_context(|| a.coeffs.display().to_string())?;
    let limits = DropLimits {
        r_max_m: positive("beam-radius-m", a.radius.beam_radius_m)?,
        theta_max_rad: positive("theta-max-rad", a.theta_max_rad)?,
    };
    positive("duration-s", a.duration_s)?;
    let offsets = log_range("offset-m", &a.offset_m)?;
    let incls = log_range("inclination-rad", &a.inclination_rad)?;
    fitcoupling::io::ensure_not_input(&a.out, &[&a.coeffs])?;
    fitcoupling::io::ensure_not_input(&a.plot, &[&a.coeffs])?;

    let p = setup.drive.power_w;
    let study = alignment_study(&setup, limits, a.duration_s, &offsets, &incls, !a.no_pulsed)?;
    let (report, (off, inc), pulsed) = (&study.report, &study.quasi, &study.pulsed);
    let kappa = report.quasi.kappa_per_s;

    let mut all: Vec<(&str, &AlignmentPoint)> = off.iter().chain(inc).map(|p| ("quasi-linear", p)).collect();
    if let Some((po, pi)) = pulsed {
        all.extend(po.iter().chain(pi).map(|p| ("pulsed", p)));
    }
    write_table(&a.out, &points_table(&all)?)?;
    write_figure(
        &a.plot,
        &figure(
            off,
            inc,
            pulsed.as_ref().map(|(o, i)| (o.as_slice(), i.as_slice())),
            report.quasi.linear_theory_gain_s_per_decade,
        ),
    )?;

    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        let f = |v: Option<f64>| v.map_or("—".to_string(), |g| format!("{g:.3} s"));
        println!("Alignment accuracy (paper §3.B.1, Fig. 3), P = {p} W");
        println!(
            "  quasi drop-off: |r| > {} m or |θ| > {} rad; pulsed: offset beyond {} m",
            limits.r_max_m, limits.theta_max_rad, limits.r_max_m
        );
        println!("  κ = {kappa:.4} s⁻¹; linear theory ln(10)/κ = {}", f(report.quasi.linear_theory_gain_s_per_decade));
        for s in std::iter::once(&report.quasi).chain(report.pulsed.as_ref()) {
            println!(
                "  {:<13} gain per decade: offset {}, inclination {}",
                s.model,
                f(s.offset_gain_s_per_decade),
                f(s.inclination_gain_s_per_decade)
            );
        }
        println!("  paper: less than 1 s per order of magnitude");
        println!("wrote {} and {}", a.out.display(), a.plot.display());
    }
    Ok(ExitCode::SUCCESS)
}

fn points_table(pts: &[(&str, &AlignmentPoint)]) -> anyhow::Result<Table> {
    let mut t = Table::new();
    t.push("model", ColumnData::Str(pts.iter().map(|(m, _)| m.to_string()).collect()))?;
    t.push("sweep", ColumnData::Str(pts.iter().map(|(_, p)| p.sweep.as_str().to_string()).collect()))?;
    let r0 = pts.iter().map(|(_, p)| if p.sweep == Sweep::Offset { p.x0 } else { 0.0 }).collect();
    let th0 = pts.iter().map(|(_, p)| if p.sweep == Sweep::Inclination { p.x0 } else { 0.0 }).collect();
    t.push("r0_m", ColumnData::F64(r0))?;
    t.push("theta0_rad", ColumnData::F64(th0))?;
    t.push("t_drop_s", ColumnData::F64(pts.iter().map(|(_, p)| p.t_drop_s).collect()))?;
    t.push("reason", ColumnData::Str(pts.iter().map(|(_, p)| p.reason.as_str().to_string()).collect()))?;
    Ok(t)
}

/// Reference line of slope ln(10)/κ per decade, anchored at the smallest x0.
fn theory_line(pts: &[AlignmentPoint], gain: Option<f64>) -> Option<Mark> {
    let g = gain?;
    let first = pts.first()?;
    let pts = pts.iter().map(|p| (p.x0, first.t_drop_s - g * (p.x0 / first.x0).log10())).collect();
    Some(Mark::Line {
        name: "ln(10)/κ per decade".into(),
        pts,
        color: color(7),
        dashed: true,
        dots: false,
        legend: true,
    })
}

type Pair<'a> = (&'a [AlignmentPoint], &'a [AlignmentPoint]);

fn figure(off: &[AlignmentPoint], inc: &[AlignmentPoint], pulsed: Option<Pair<'_>>, gain: Option<f64>) -> Figure {
    let line = |label: &str, pts: &[AlignmentPoint], c: usize| {
        let x: Vec<f64> = pts.iter().map(|p| p.x0).collect();
        let y: Vec<f64> = pts.iter().map(|p| p.t_drop_s).collect();
        Mark::Line { name: label.into(), pts: xy(&x, &y), color: color(c), dashed: false, dots: true, legend: true }
    };
    let panel = |title: &str, xl: &str, pts: &[AlignmentPoint], pulsed: Option<&[AlignmentPoint]>| {
        let mut c = Chart::new(title, xl, "time until drop-off t / s").sized(640.0, 460.0);
        c.x_scale = Scale::Log;
        c.marks.push(line("quasi-continuous", pts, 0));
        if let Some(pp) = pulsed {
            c.marks.push(line("pulsed", pp, 1));
        }
        c.marks.extend(theory_line(pts, gain));
        c
    };
    Figure::grid(
        vec![
            panel("Drop-off vs launch offset (θ0 = 0)", "initial offset r0 / m", off, pulsed.map(|p| p.0)),
            panel("Drop-off vs launch inclination (r0 = 0)", "initial inclination θ0 / rad", inc, pulsed.map(|p| p.1)),
        ],
        2,
    )
}
