//! `fitcoupling design`: what it would take for the craft to ride the beam.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;

use fitcoupling::io::json::read_coefficients;
use fitcoupling::report::design_text::render_design;
use fitcoupling::stability::{UncertaintyOptions, design};

/// Design margins (paper §4): for each s-plane slope, the mass, the
/// transverse inertia and the centre-of-mass height, the values (the others
/// fixed) over which the craft rides the beam (δ > 0, ε < 0, Eqs. 8, 15),
/// from the closed forms of δ and ε; the nearest beam-riding point in the
/// slopes' covariance metric (Mahalanobis distance) and P(beam-riding) given
/// the fit's uncertainty.
///
/// Reads what `stability` reads, and `axial.c_m_z.c0` for the centre of mass
/// (without it the hover value m·g/P). The JSON format is in docs/design.md.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Coefficient file (fitcoupling-coefficients/1).
    pub coeffs: PathBuf,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Monte Carlo draws for P(beam-riding), when the file has a covariance.
    #[arg(long, default_value_t = 20_000)]
    pub mc_samples: usize,
    /// Monte Carlo seed.
    #[arg(long, default_value_t = 20_111)]
    pub seed: u64,
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let file = read_coefficients(&a.coeffs)?;
    let opts = UncertaintyOptions { samples: a.mc_samples, seed: a.seed };
    let d = design::from_file(&file, &opts).with_context(|| a.coeffs.display().to_string())?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&d)?);
    } else {
        print!("{}", render_design(&d));
    }
    Ok(ExitCode::SUCCESS)
}
