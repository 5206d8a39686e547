//! Command-line syntax shared by the simulation commands: the `A:B:N` range
//! and comma-list value syntax (a list also takes a range; docs/cli.md),
//! and the option blocks that several commands repeat (flattened with
//! `#[command(flatten)]`).

use std::path::Path;

use anyhow::Context;

use fitcoupling::io::json::read_coefficients;
use fitcoupling::sim::studies::StudySetup;

/// Parse `A:B:N` (start, stop, count) of the option `--{name}`.
pub(crate) fn parse_range(name: &str, s: &str) -> anyhow::Result<(f64, f64, usize)> {
    let bad = || anyhow::anyhow!("--{name}: expected A:B:N (start:stop:count, e.g. -0.002:0.002:101), found {s}");
    let parts: Vec<&str> = s.split(':').collect();
    if parts.len() != 3 {
        return Err(bad());
    }
    let a: f64 = parts[0].trim().parse().map_err(|_| bad())?;
    let b: f64 = parts[1].trim().parse().map_err(|_| bad())?;
    let n: usize = parts[2].trim().parse().map_err(|_| bad())?;
    if !(a.is_finite() && b.is_finite()) || n == 0 {
        return Err(bad());
    }
    Ok((a, b, n))
}

/// Parse the comma-separated finite numbers of the option `--{name}`, or a
/// range `A:B:N`: its N evenly spaced values from A to B (docs/cli.md).
pub(crate) fn parse_list(name: &str, s: &str) -> anyhow::Result<Vec<f64>> {
    if s.contains(':') {
        let (a, b, n) = parse_range(name, s)?;
        return Ok((0..n).map(|i| if n == 1 { a } else { a + (b - a) * i as f64 / (n - 1) as f64 }).collect());
    }
    s.split(',')
        .map(|p| {
            let v: f64 = p.trim().parse().with_context(|| format!("--{name}: {p:?} is not a number"))?;
            anyhow::ensure!(v.is_finite(), "--{name}: expected finite numbers, found {v}");
            Ok(v)
        })
        .collect()
}

/// A comma-separated list of pulse counts (`--FLAG 0,1,2`).
pub fn parse_counts(flag: &str, s: &str) -> anyhow::Result<Vec<usize>> {
    s.split(',')
        .map(|v| v.trim().parse::<usize>().with_context(|| format!("--{flag}: {v:?} is not a pulse count")))
        .collect()
}

/// The drop-off radius of the pulsed flights.
#[derive(Debug, Clone, clap::Args)]
pub struct BeamRadius {
    /// Drop-off radius, m.
    #[arg(long, default_value_t = fitcoupling::sim::studies::DEFAULT_BEAM_RADIUS_M)]
    pub beam_radius_m: f64,
}

/// The axial moment of inertia override.
#[derive(Debug, Clone, clap::Args)]
pub struct AxialInertia {
    /// Axial moment of inertia, kg·m² (default: the file's, else J_t).
    #[arg(long)]
    pub inertia_axial_kg_m2: Option<f64>,
}

impl AxialInertia {
    /// Read a coefficient file into a study set-up, with the
    /// `--inertia-axial-kg-m2` override (shared by simulate, map, spin and beam).
    pub fn load_setup(&self, coeffs: &Path) -> anyhow::Result<StudySetup> {
        let file = read_coefficients(coeffs)?;
        let mut setup = StudySetup::from_file(&file).with_context(|| coeffs.display().to_string())?;
        if let Some(ja) = self.inertia_axial_kg_m2 {
            anyhow::ensure!(
                ja.is_finite() && ja > 0.0,
                "--inertia-axial-kg-m2: expected a finite positive number, found {ja}"
            );
            setup.inertia_axial_kg_m2 = ja;
        }
        Ok(setup)
    }
}

/// The flight options of the hover studies (spin, beam).
#[derive(Debug, Clone, clap::Args)]
pub struct StudyFlight {
    /// Simulated time per flight, s.
    #[arg(long, default_value_t = 10.0)]
    pub duration_s: f64,
    #[command(flatten)]
    pub radius: BeamRadius,
    #[command(flatten)]
    pub inertia: AxialInertia,
    #[arg(long, default_value_t = 20_111)]
    pub seed: u64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_and_lists() {
        assert_eq!(parse_range("r0", "-0.002:0.002:5").unwrap(), (-0.002, 0.002, 5));
        for bad in ["1:2", "1:2:0", "a:2:3", "1:inf:3", "1:2:3:4"] {
            let e = parse_range("r0", bad).unwrap_err().to_string();
            assert!(e.starts_with("--r0: expected A:B:N"), "{e}");
        }
        assert_eq!(parse_list("theta0", "0, 0.5,-1").unwrap(), vec![0.0, 0.5, -1.0]);
        assert!(parse_list("theta0", "0,x").unwrap_err().to_string().starts_with("--theta0:"));
        // A list takes a range too: N evenly spaced values, both ends included.
        let v = parse_list("r0-m", "-0.002:0.002:5").unwrap();
        assert_eq!(v.len(), 5);
        for (x, want) in v.iter().zip([-0.002, -0.001, 0.0, 0.001, 0.002]) {
            assert!((x - want).abs() < 1e-18, "{v:?}");
        }
        assert_eq!(parse_list("r0-m", "0.5:9:1").unwrap(), vec![0.5]);
        assert!(parse_list("r0-m", "1:2").unwrap_err().to_string().starts_with("--r0-m: expected A:B:N"));
    }
}
