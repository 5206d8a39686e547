//! `fitcoupling payload`: the coefficients b and the criteria δ, ε against
//! payload mass and centre-of-mass position (paper §3.B.2, Fig. 4).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;

use super::args::parse_range;
use fitcoupling::io::json::read_coefficients;
use fitcoupling::io::table_file::write_table;
use fitcoupling::plot::{Chart, Figure, Mark, color, write_figure, xy};
use fitcoupling::sim::studies::StudySetup;
use fitcoupling::sim::studies::alignment::logspace;
use fitcoupling::sim::studies::map::Axis;
use fitcoupling::sim::studies::payload::{
    ALUMINIUM_KG_M3, PayloadRow, PayloadStudy, covariance_or_assumed, crossings, payload_for_com_z, study,
};
use fitcoupling::table::{ColumnData, Table};
use fitcoupling::units;

/// Payload study: a solid cylinder (diameter --diameter-m, density
/// --density-kg-m3) on a platform at --z-m moves the centre of mass along the
/// axis; the coupling fields are re-referenced to the new CoM (ΔL′ = ΔL −
/// d·n × Δp, r′_s = r_s − d·sin θ), m and J follow the parallel-axis theorem, and
/// the linearised matrix gives δ and ε with their uncertainties (derivation:
/// docs/payload.md).
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Coefficient file (fitcoupling-coefficients/1).
    pub coeffs: PathBuf,
    /// Payload masses, kg: A:B:N (linear; with --log, log-spaced, A > 0).
    #[arg(long, default_value = "0:0.2:41", allow_hyphen_values = true)]
    pub mass_kg: String,
    /// Log-space the payload masses.
    #[arg(long)]
    pub log: bool,
    /// Height of the payload platform above the aperture, m (Fig. 4: 70 mm).
    #[arg(long, default_value_t = 0.070)]
    pub z_m: f64,
    /// Payload cylinder diameter, m (Fig. 4: 16–22 mm).
    #[arg(long, default_value_t = 0.020)]
    pub diameter_m: f64,
    /// Payload density, kg/m³ (aluminium).
    #[arg(long, default_value_t = ALUMINIUM_KG_M3)]
    pub density_kg_m3: f64,
    /// Height of the bare craft's centre of mass above the aperture, m
    /// (not in the paper; the hover craft's 25 mm, see Craft::paper_hover).
    #[arg(long, default_value_t = 0.025)]
    pub com_z_m: f64,
    /// Factor F on the pendulum term d·c0 of b_θ^(L,s)′ (1: the exact
    /// transform; F = 1/(1+(θ_a/σ_θ)²) is the secant of a thrust that falls
    /// with inclination at an amplitude θ_a; 0 leaves the axial impulse out).
    /// An assumption to explore Fig. 4 with, see docs/payload.md.
    #[arg(long, default_value_t = 1.0)]
    pub pendulum_scale: f64,
    /// Also report the criteria at this CoM height of the loaded craft, m
    /// (the paper's z_CMS = 65 mm); the payload mass is found by bisection.
    #[arg(long, default_value_t = 0.065)]
    pub at_com_z_m: f64,
    /// Assume this relative 1σ error on each of the four slopes when the file
    /// has no covariance (an illustration, stated in the output; 0 = none).
    #[arg(long, default_value_t = 0.0)]
    pub assume_rel_stderr: f64,
    /// Monte Carlo draws per mass for P(beam-riding).
    #[arg(long, default_value_t = 2000)]
    pub mc_samples: usize,
    #[arg(long, default_value_t = 20_111)]
    pub seed: u64,
    /// Data out (CSV or Parquet by extension).
    #[arg(long, default_value = "payload.csv")]
    pub out: PathBuf,
    /// Figure out (SVG, or PNG for .png).
    #[arg(long, default_value = "payload.svg")]
    pub plot: PathBuf,
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let file = read_coefficients(&a.coeffs)?;
    let setup = StudySetup::from_file(&file).with_context(|| a.coeffs.display().to_string())?;
    let (lo, hi, n) = parse_range("mass-kg", &a.mass_kg)?;
    anyhow::ensure!(lo >= 0.0 && hi >= 0.0, "--mass-kg: payload masses must be non-negative, found {}", a.mass_kg);
    let masses = if a.log {
        anyhow::ensure!(lo > 0.0, "--mass-kg with --log: A must be positive, found {lo}");
        logspace(lo, hi, n)
    } else {
        Axis::new(lo, hi, n)?.values()
    };
    anyhow::ensure!(
        a.assume_rel_stderr.is_finite() && a.assume_rel_stderr >= 0.0,
        "--assume-rel-stderr: expected a finite non-negative number, found {}",
        a.assume_rel_stderr
    );
    for (name, v) in [("z-m", a.z_m), ("com-z-m", a.com_z_m)] {
        anyhow::ensure!(v.is_finite(), "--{name}: expected a finite number, found {v}");
    }
    // The study checks these too; here the message names the option.
    for (name, v) in [("diameter-m", a.diameter_m), ("density-kg-m3", a.density_kg_m3)] {
        anyhow::ensure!(v.is_finite() && v > 0.0, "--{name}: expected a finite positive number, found {v}");
    }
    anyhow::ensure!(
        a.pendulum_scale.is_finite() && a.pendulum_scale >= 0.0,
        "--pendulum-scale: expected a finite number ≥ 0, found {}",
        a.pendulum_scale
    );
    anyhow::ensure!(a.at_com_z_m.is_finite(), "--at-com-z-m: expected a finite height, found {}", a.at_com_z_m);
    fitcoupling::io::ensure_not_input(&a.out, &[&a.coeffs])?;
    fitcoupling::io::ensure_not_input(&a.plot, &[&a.coeffs])?;
    let (cov5, assumed) = covariance_or_assumed(&setup, a.assume_rel_stderr);
    let cfg = PayloadStudy {
        craft_com_z_m: a.com_z_m,
        platform_z_m: a.z_m,
        diameter_m: a.diameter_m,
        density_kg_m3: a.density_kg_m3,
        pendulum_scale: a.pendulum_scale,
        mc_samples: a.mc_samples,
        seed: a.seed,
    };
    let rows = study(&setup, &cfg, &masses, cov5)?;
    let edges = crossings(&setup, &cfg, &rows)?;
    let at = match payload_for_com_z(&setup, &cfg, a.at_com_z_m)? {
        Some(mp) => Some(study(&setup, &cfg, &[mp], cov5)?.remove(0)),
        None => None,
    };
    write_table(&a.out, &rows_table(&rows)?)?;
    write_figure(&a.plot, &figure(&rows))?;

    println!("Payload study (paper §3.B.2, Fig. 4): cylinder Ø {} m on a platform at z = {} m", a.diameter_m, a.z_m);
    if setup.axial_defaulted {
        println!("  c_m_z: not in the file; hover default c0 = m·g/P = {:.4e} N·s/J", setup.c0());
    }
    match (&cov5, assumed) {
        (None, _) => println!("  no covariance in the file: no error bands (see --assume-rel-stderr)"),
        (Some(_), true) => {
            println!("  ASSUMED {}% relative 1σ on each slope (no covariance in the file)", 100.0 * a.assume_rel_stderr)
        }
        (Some(_), false) => println!("  uncertainties propagated from the file's covariance"),
    }
    println!(
        "{:>10} {:>9} {:>12} {:>12} {:>12} {:>12} {:>21}",
        "payload/kg", "z_CoM/mm", "δ/J⁻²s⁻²", "σ(δ)", "ε/J⁻¹s⁻¹", "σ(ε)", "verdict"
    );
    let step = (rows.len() / 12).max(1);
    for r in rows.iter().step_by(step) {
        println!(
            "{:>10.4} {:>9.2} {:>12.4e} {:>12.2e} {:>12.4e} {:>12.2e} {:>21}",
            r.payload_kg,
            1e3 * r.com_z_m,
            r.delta,
            r.delta_stderr,
            r.epsilon,
            r.epsilon_stderr,
            r.verdict.as_str()
        );
    }
    if a.pendulum_scale != 1.0 {
        println!("  ASSUMED pendulum term scaled by F = {} (1 is the exact transform)", a.pendulum_scale);
    }
    let mm = |z: f64| format!("{:.2} mm", 1e3 * z);
    match edges.delta_turns_positive_com_z_m.as_slice() {
        [] => println!("δ turns positive: nowhere on the grid"),
        zs => println!("δ turns positive at z_CoM = {}", zs.iter().map(|z| mm(*z)).collect::<Vec<_>>().join(", ")),
    }
    match edges.beam_riding_com_z_m.as_slice() {
        [] => println!("beam-riding window (δ ≥ 0, ε < 0): none on the grid"),
        w => println!(
            "beam-riding window (δ ≥ 0, ε < 0): z_CoM {}",
            w.iter().map(|(lo, hi)| format!("{}–{}", mm(*lo), mm(*hi))).collect::<Vec<_>>().join(", ")
        ),
    }
    match &at {
        Some(r) => println!(
            "at z_CoM = {} (payload {:.2} g): δ = {:.4e} ± {:.1e} J⁻²s⁻², {} = {:.4e} ± {:.1e} J⁻¹s⁻¹, {}{}",
            mm(r.com_z_m),
            1e3 * r.payload_kg,
            r.delta,
            r.delta_stderr,
            if r.delta < 0.0 { "a + d (δ < 0, not Eq. 15)" } else { "ε" },
            r.epsilon,
            r.epsilon_stderr,
            r.verdict.as_str(),
            if r.p_beam_riding.is_nan() { String::new() } else { format!(", P(beam-riding) = {:.2}", r.p_beam_riding) }
        ),
        None => println!("at z_CoM = {}: not reachable with this payload geometry", mm(a.at_com_z_m)),
    }
    println!("wrote {} and {}", a.out.display(), a.plot.display());
    Ok(ExitCode::SUCCESS)
}

fn rows_table(rows: &[PayloadRow]) -> anyhow::Result<Table> {
    let mut t = Table::new();
    let mut f = |name: &str, g: &dyn Fn(&PayloadRow) -> f64| {
        t.push(name, ColumnData::F64(rows.iter().map(g).collect())).map(|_| ())
    };
    f("payload_kg", &|r| r.payload_kg)?;
    f("mass_kg", &|r| r.mass_kg)?;
    f("inertia_kg_m2", &|r| r.inertia_kg_m2)?;
    f("com_z_m", &|r| r.com_z_m)?;
    f("com_shift_m", &|r| r.shift_m)?;
    f("b_theta_m_s_per_J_rad", &|r| r.slopes.b_theta_m)?;
    f("b_s_m_s_per_J_m", &|r| r.slopes.b_s_m)?;
    f("b_theta_L_m_s_per_J_rad", &|r| r.slopes.b_theta_l)?;
    f("b_s_L_s_per_J", &|r| r.slopes.b_s_l)?;
    f("b_theta_m_stderr", &|r| r.slopes_stderr[0])?;
    f("b_s_m_stderr", &|r| r.slopes_stderr[1])?;
    f("b_theta_L_stderr", &|r| r.slopes_stderr[2])?;
    f("b_s_L_stderr", &|r| r.slopes_stderr[3])?;
    f("delta_per_J2_s2", &|r| r.delta)?;
    f("delta_stderr", &|r| r.delta_stderr)?;
    f("epsilon_per_J_s", &|r| r.epsilon)?;
    f("epsilon_stderr", &|r| r.epsilon_stderr)?;
    f("hover_power_W", &|r| r.hover_power_w)?;
    f("kappa_per_s", &|r| r.kappa_per_s)?;
    f("p_beam_riding", &|r| r.p_beam_riding)?;
    t.push("verdict", ColumnData::Str(rows.iter().map(|r| r.verdict.as_str().to_string()).collect()))?;
    Ok(t)
}

fn figure(rows: &[PayloadRow]) -> Figure {
    let x: Vec<f64> = rows.iter().map(|r| r.payload_kg * 1e3).collect();
    // A line with its ±1σ band (when any σ is positive): a band, then the line.
    let banded = |label: &str, v: &dyn Fn(&PayloadRow) -> (f64, f64), c: usize| {
        let (y, s): (Vec<f64>, Vec<f64>) = rows.iter().map(v).unzip();
        let mut marks = Vec::new();
        if s.iter().any(|v| *v > 0.0) {
            let lo = y.iter().zip(&s).map(|(a, b)| a - b).collect();
            let hi = y.iter().zip(&s).map(|(a, b)| a + b).collect();
            marks.push(Mark::Band { name: format!("{label} ±1σ"), x: x.clone(), lo, hi, color: color(c) });
        }
        marks.push(Mark::line(label, xy(&x, &y), color(c)));
        marks
    };
    let xl = "payload mass / g";
    let panel = |title: &str, yl: &str, marks: Vec<Vec<Mark>>, zero: bool| {
        let mut c = Chart::new(title, xl, yl).sized(640.0, 460.0);
        c.marks = marks.into_iter().flatten().collect();
        if zero {
            c.marks.push(Mark::hline(0.0, ""));
        }
        c
    };
    Figure::grid(
        vec![
            panel(
                "lateral coupling slopes",
                "b^(m,s): N/(MW·deg), N/(MW·mm)",
                vec![
                    banded(
                        "b_θ^(m,s) / N/(MW·deg)",
                        &|r| {
                            (
                                units::si_to_n_per_mw_deg(r.slopes.b_theta_m),
                                units::si_to_n_per_mw_deg(r.slopes_stderr[0]),
                            )
                        },
                        0,
                    ),
                    banded(
                        "b_s^(m,s) / N/(MW·mm)",
                        &|r| (units::si_to_n_per_mw_mm(r.slopes.b_s_m), units::si_to_n_per_mw_mm(r.slopes_stderr[1])),
                        1,
                    ),
                ],
                true,
            ),
            panel(
                "angular coupling slopes",
                "b^(L,s): mN·m/(MW·deg), mN·m/(MW·mm)",
                vec![
                    banded(
                        "b_θ^(L,s) / mN·m/(MW·deg)",
                        &|r| {
                            (
                                units::si_to_mnm_per_mw_deg(r.slopes.b_theta_l),
                                units::si_to_mnm_per_mw_deg(r.slopes_stderr[2]),
                            )
                        },
                        2,
                    ),
                    banded(
                        "b_s^(L,s) / mN·m/(MW·mm)",
                        &|r| {
                            (units::si_to_mnm_per_mw_mm(r.slopes.b_s_l), units::si_to_mnm_per_mw_mm(r.slopes_stderr[3]))
                        },
                        3,
                    ),
                ],
                true,
            ),
            panel(
                "discriminant δ (Eq. 8), ±1σ",
                "δ / J⁻²s⁻²",
                vec![banded("δ", &|r| (r.delta, r.delta_stderr), 4)],
                true,
            ),
            panel(
                "criterion ε (Eq. 15), ±1σ",
                "ε / J⁻¹s⁻¹",
                vec![banded("ε", &|r| (r.epsilon, r.epsilon_stderr), 5)],
                true,
            ),
            panel(
                "centre-of-mass height",
                "z_CoM / mm",
                vec![vec![Mark::line(
                    "z_CoM",
                    xy(&x, &rows.iter().map(|r| r.com_z_m * 1e3).collect::<Vec<_>>()),
                    color(0),
                )]],
                false,
            ),
            Chart::new("criteria vs centre-of-mass height", "z_CoM / mm", "sign-preserving: δ·1e4, ε·1e2")
                .sized(640.0, 460.0)
                .mark(Mark::line("δ·1e4", rows.iter().map(|r| (r.com_z_m * 1e3, r.delta * 1e4)).collect(), color(4)))
                .mark(Mark::line("ε·1e2", rows.iter().map(|r| (r.com_z_m * 1e3, r.epsilon * 1e2)).collect(), color(5)))
                .mark(Mark::hline(0.0, "")),
        ],
        2,
    )
}
