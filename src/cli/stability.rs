//! `fitcoupling stability`: the flight-dynamics matrix and the criteria.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, bail};

use fitcoupling::io::json::read_coefficients;
use fitcoupling::report::json::StabilityJson;
use fitcoupling::report::stability_text::render_table;
use fitcoupling::stability::{self, Analysis, Drive, PlaneSlopes, UncertaintyOptions};
use fitcoupling::units;

/// Flight-dynamics matrix and beam-riding criteria (paper §2, Table 1).
///
/// Reads `craft`, `laser` and `plane.c_m_s`/`plane.c_L_s` (`b_theta`, `b_s`)
/// from a fitcoupling-coefficients/1 file, or takes the four Eq. 19 numbers in
/// the paper's units with --b-theta-m, --b-s-m, --b-theta-l, --b-s-l plus
/// --mass-kg, --inertia-kg-m2 and --power-w.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Coefficient file (fitcoupling-coefficients/1).
    #[arg(required_unless_present_all = ["b_theta_m", "b_s_m", "b_theta_l", "b_s_l"])]
    pub coeffs: Option<PathBuf>,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
    /// b_θ^(m,s) in N/(MW·deg), as printed in the paper's Eq. 19.
    #[arg(long, allow_hyphen_values = true, requires_all = ["b_s_m", "b_theta_l", "b_s_l", "mass_kg", "inertia_kg_m2", "power_w"], conflicts_with = "coeffs")]
    pub b_theta_m: Option<f64>,
    /// b_s^(m,s) in N/(MW·mm).
    #[arg(long, allow_hyphen_values = true)]
    pub b_s_m: Option<f64>,
    /// b_θ^(L,s) in mN·m/(MW·deg).
    #[arg(long, allow_hyphen_values = true)]
    pub b_theta_l: Option<f64>,
    /// b_s^(L,s) in mN·m/(MW·mm).
    #[arg(long, allow_hyphen_values = true)]
    pub b_s_l: Option<f64>,
    /// Craft mass, kg (with the typed-in slopes).
    #[arg(long)]
    pub mass_kg: Option<f64>,
    /// Transverse moment of inertia, kg·m² (with the typed-in slopes).
    #[arg(long)]
    pub inertia_kg_m2: Option<f64>,
    /// Mean laser power P = E_L·f, W (with the typed-in slopes).
    #[arg(long = "power-w", alias = "power-W")]
    pub power_w: Option<f64>,
    /// Launch offset r0 (m) for the phase φ of Eq. 11.
    #[arg(long, allow_hyphen_values = true, requires = "theta0_rad")]
    pub r0_m: Option<f64>,
    /// Launch inclination θ0 (rad) for the phase φ of Eq. 11.
    #[arg(long, allow_hyphen_values = true, requires = "r0_m")]
    pub theta0_rad: Option<f64>,
    /// Monte Carlo draws for P(verdict), when covariances are given.
    #[arg(long, default_value_t = 20_000)]
    pub mc_samples: usize,
    /// Monte Carlo seed.
    #[arg(long, default_value_t = 20_111)]
    pub seed: u64,
}

fn positive(name: &str, v: Option<f64>) -> anyhow::Result<f64> {
    match v {
        Some(x) if x.is_finite() && x > 0.0 => Ok(x),
        Some(x) => bail!("--{name}: expected a finite positive number, found {x}"),
        None => bail!("--{name} is required with typed-in slopes"),
    }
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let (slopes, drive, cov) = match &a.coeffs {
        Some(path) => {
            let file = read_coefficients(path)?;
            let input = stability::input_from_file(&file).with_context(|| path.display().to_string())?;
            (input.slopes, input.drive, input.covariance)
        }
        None => {
            let s = PlaneSlopes {
                b_theta_m: units::n_per_mw_deg_to_si(a.b_theta_m.unwrap_or_default()),
                b_s_m: units::n_per_mw_mm_to_si(a.b_s_m.unwrap_or_default()),
                b_theta_l: units::mnm_per_mw_deg_to_si(a.b_theta_l.unwrap_or_default()),
                b_s_l: units::mnm_per_mw_mm_to_si(a.b_s_l.unwrap_or_default()),
            };
            for (n, v) in
                [("b-theta-m", s.b_theta_m), ("b-s-m", s.b_s_m), ("b-theta-l", s.b_theta_l), ("b-s-l", s.b_s_l)]
            {
                if !v.is_finite() {
                    bail!("--{n}: expected a finite number, found {v}");
                }
            }
            let d = Drive {
                mass_kg: positive("mass-kg", a.mass_kg)?,
                inertia_kg_m2: positive("inertia-kg-m2", a.inertia_kg_m2)?,
                power_w: positive("power-w", a.power_w)?,
            };
            (s, d, None)
        }
    };
    let analysis = Analysis::new(&slopes, &drive);
    let phase = match (a.r0_m, a.theta0_rad) {
        (Some(r0), Some(t0)) => analysis.phase_eq11(r0, t0),
        _ => None,
    };
    let unc = cov.map(|c| {
        stability::uncertainty::propagate(
            &slopes,
            c,
            &drive,
            &UncertaintyOptions { samples: a.mc_samples, seed: a.seed },
        )
    });
    if a.json {
        let out = StabilityJson { analysis: &analysis, slopes, phase_eq11_rad: phase, uncertainty: unc.as_ref() };
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        print!("{}", render_table(&analysis, &slopes, phase, unc.as_ref()));
    }
    Ok(ExitCode::SUCCESS)
}
