//! The paper's design studies (§3.B and §4): alignment accuracy (Fig. 3),
//! payload and centre-of-mass position (Fig. 4), launch maps (Fig. 6), spin
//! stabilisation (§4.4) and beam positioning (§4.5), with a designed
//! controller ([`beam_control`]).
//!
//! Every study reads a `fitcoupling-coefficients/1` file through
//! [`StudySetup::from_file`], which fills the documented defaults for what a
//! typed-in file lacks (see `docs/paper-reproduction.md`):
//!
//! * no `axial.c_m_z`: a constant c_m_z = m·g/P, the coupling that holds the
//!   craft in hover at the file's laser power P = E_L·f (§3.A.1: "the average
//!   laser power was adapted to the craft's mass");
//! * no widths: the fields are linear (undamped), and drop-off is decided by
//!   the [`DropLimits`] (beam radius 20 mm, inclination 0.35 rad ≈ 20°).
//!
//! The studies return plain data; tables and figures are made in `src/cli/`.

pub mod alignment;
pub mod beam_control;
pub mod beam_positioning;
pub mod map;
pub mod payload;
pub mod pulsed;
pub mod quasi;
pub mod spin;

use crate::coeffs::{CoefficientFile, CoeffsError};
use crate::coupling::{AxialField, CouplingModel};
use crate::stability::{self, Drive, PlaneSlopes};
use crate::units::G0_M_S2;

pub use crate::sim::DropReason;

/// Default beam radius for drop-off when a file has no widths, m.
pub const DEFAULT_BEAM_RADIUS_M: f64 = 0.02;
/// Default inclination limit for drop-off in the quasi mode, rad (≈ 20°).
pub const DEFAULT_THETA_MAX_RAD: f64 = 0.35;

/// Why a study could not run.
#[derive(Debug, thiserror::Error)]
pub enum StudiesError {
    #[error(transparent)]
    Coeffs(#[from] CoeffsError),
    #[error(transparent)]
    Sim(#[from] crate::sim::SimError),
    #[error(transparent)]
    Control(#[from] crate::stability::control::ControlError),
    #[error("{what}: expected {expected}, found {found}")]
    Invalid { what: String, expected: String, found: String },
    #[error("shard {index}/{count}: expected 0 ≤ i < n and n ≥ 1")]
    Shard { index: usize, count: usize },
    #[error("merge: {message}")]
    Merge { message: String },
    #[error("thread pool: {message}")]
    Pool { message: String },
}

pub(crate) fn invalid(what: impl Into<String>, expected: impl Into<String>, found: impl ToString) -> StudiesError {
    StudiesError::Invalid { what: what.into(), expected: expected.into(), found: found.to_string() }
}

/// Require a finite positive value.
pub(crate) fn positive(what: &str, v: f64) -> Result<f64, StudiesError> {
    if v.is_finite() && v > 0.0 { Ok(v) } else { Err(invalid(what, "a finite positive number", v)) }
}

/// When a flight ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DropLimits {
    /// |r| beyond this leaves the beam, m.
    pub r_max_m: f64,
    /// |θ| beyond this is a drop-off in the quasi mode, rad.
    pub theta_max_rad: f64,
}

impl Default for DropLimits {
    fn default() -> Self {
        DropLimits { r_max_m: DEFAULT_BEAM_RADIUS_M, theta_max_rad: DEFAULT_THETA_MAX_RAD }
    }
}

/// The hover coupling c_m_z = m·g/P: the thrust of a mean power P balances
/// the weight.
pub fn hover_c_m_z(mass_kg: f64, power_w: f64) -> f64 {
    mass_kg * G0_M_S2 / power_w
}

/// What every study needs from a coefficient file, with defaults filled in.
#[derive(Debug, Clone, PartialEq)]
pub struct StudySetup {
    /// The four Eq. (19) slopes of the plane of inclination.
    pub slopes: PlaneSlopes,
    /// m, J and the file's mean power P = E_L·f.
    pub drive: Drive,
    pub pulse_energy_j: f64,
    pub rep_rate_hz: f64,
    /// Axial inertia, kg·m² (the file's, or J_t when absent).
    pub inertia_axial_kg_m2: f64,
    /// The coupling fields; `axial` is always present (the hover default
    /// when the file has none).
    pub model: CouplingModel,
    /// True when `axial` is the hover default m·g/P.
    pub axial_defaulted: bool,
    /// 4×4 covariance of the slopes when the file has one.
    pub covariance: Option<[[f64; 4]; 4]>,
    /// Standard error of c_m_z's c0 when given.
    pub c0_stderr: Option<f64>,
}

impl StudySetup {
    /// Read the study inputs: `craft`, `laser`, `plane.c_m_s` and
    /// `plane.c_L_s` are required (as for `stability`); `axial.c_m_z`
    /// defaults to the hover value.
    pub fn from_file(file: &CoefficientFile) -> Result<Self, StudiesError> {
        let input = stability::input_from_file(file)?;
        let craft = file.require_craft("studies need craft")?;
        let laser = file.require_laser("studies need laser")?;
        let mut model = file.coupling_model();
        let axial_defaulted = model.axial.is_none();
        let c0_stderr = file.axial.as_ref().and_then(|a| a.c_m_z.as_ref()).and_then(|f| f.stderr_of("c0"));
        if axial_defaulted {
            model.axial = Some(AxialField {
                c0: hover_c_m_z(craft.mass_kg, laser.power_w()),
                sigma_theta: None,
                sigma_r: None,
                altitude: None,
            });
        }
        Ok(StudySetup {
            slopes: input.slopes,
            drive: input.drive,
            pulse_energy_j: laser.pulse_energy_j,
            rep_rate_hz: laser.rep_rate_hz,
            inertia_axial_kg_m2: craft.inertia_axial_kg_m2.unwrap_or(craft.inertia_transverse_kg_m2),
            model,
            axial_defaulted,
            covariance: input.covariance,
            c0_stderr,
        })
    }

    /// The on-axis c_m_z (c0), N·s/J.
    pub fn c0(&self) -> f64 {
        self.model.axial.map_or(0.0, |a| a.c0)
    }

    /// The linear analysis at a mean power `power_w`.
    pub fn analysis_at(&self, power_w: f64) -> stability::Analysis {
        stability::Analysis::new(&self.slopes, &Drive { power_w, ..self.drive })
    }
}

/// Least-squares slope and intercept of y against x.
pub fn linear_fit(x: &[f64], y: &[f64]) -> Option<(f64, f64)> {
    let n = x.len().min(y.len());
    if n < 2 {
        return None;
    }
    let mx = x[..n].iter().sum::<f64>() / n as f64;
    let my = y[..n].iter().sum::<f64>() / n as f64;
    let sxx: f64 = x[..n].iter().map(|v| (v - mx) * (v - mx)).sum();
    let sxy: f64 = x[..n].iter().zip(&y[..n]).map(|(a, b)| (a - mx) * (b - my)).sum();
    if sxx == 0.0 {
        return None;
    }
    let slope = sxy / sxx;
    Some((slope, my - slope * mx))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixture_gets_hover_default() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/paper_eq19.json");
        let file = crate::io::json::read_coefficients(&path).unwrap();
        let s = StudySetup::from_file(&file).unwrap();
        assert!(s.axial_defaulted);
        // c0·P = m·g exactly.
        assert!((s.c0() * s.drive.power_w - 0.07 * G0_M_S2).abs() < 1e-15);
        assert_eq!(s.drive.power_w, 2750.0);
    }

    #[test]
    fn linear_fit_recovers_line() {
        let x = [0.0, 1.0, 2.0, 3.0];
        let y: Vec<f64> = x.iter().map(|v| 2.5 - 0.75 * v).collect();
        let (m, c) = linear_fit(&x, &y).unwrap();
        assert!((m + 0.75).abs() < 1e-15 && (c - 2.5).abs() < 1e-15);
    }

    #[test]
    fn drop_reasons_round_trip() {
        for r in DropReason::ALL {
            assert_eq!(DropReason::parse(r.as_str()), Some(r));
        }
    }
}
