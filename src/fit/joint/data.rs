//! The joint estimator's data: per pulse the lab-frame measurement vector m
//! ([`crate::pulses::JOINT_COLUMNS`]), its covariance, the cross-covariance
//! with the previous pulse, and its sensitivity G = ∂m/∂(a, d) to the frame;
//! the pulses grouped in chains of consecutive pulses of one flight (a chain's
//! noise covariance is block-tridiagonal: neighbours share a segment).
//!
//! **Covariance.** From the table's joint covariance columns
//! ([`PulseTable::joint_cov`]) when every kept row has them. Otherwise an
//! approximation from the `_err` and `_corr_prev` columns
//! ([`CovSource::Fallback`]): the eight variances on the diagonal, the
//! coefficients' lag-1 correlation on the diagonal of the neighbour block,
//! and no correlation between geometry and coefficients (the design note
//! measures −0.6 there, so the fallback leaves that part of the
//! errors-in-variables bias in place).
//!
//! **Frame sensitivity**: the caller's, else the pulse table's `dframe__`
//! columns ([`crate::pulses::joint`]) with its joint covariance, else an
//! approximation: the frame tilt a turns
//! the measured tilt by −a and moves the offset by z·a; the beam offset d
//! (where the true beam axis crosses the measured frame's z = 0 plane)
//! moves it by −d; and the lateral impulse picks up a·(Δp_z − m·g·T)/E: the
//! frame rotation adds a·Δp_z, and the segment fits with the tilted gravity
//! shift Δv by −g·a·T, T the time between the centres of the two segments,
//! approximated by the mean spacing of the neighbouring pulses. Without the
//! craft mass that term is left out.

use serde::Serialize;

use super::JointError;
use super::model::{N_FRAME, N_LATENT};
use crate::pulses::{CORR_PREV_SUFFIX, ERR_SUFFIX, FrameBlock, JOINT_COLUMNS, JointBlock, N_JOINT, PulseTable};

/// Where the per-pulse covariance came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum CovSource {
    /// The pulse table's joint covariance columns (from the segment covariances).
    Joint,
    /// `_err` and `_corr_prev` columns (module docs: an approximation).
    Fallback,
}

/// One pulse of a chain.
#[derive(Debug, Clone, PartialEq)]
pub struct PulseObs {
    /// Row in the pulse table.
    pub row: usize,
    pub m: [f64; N_JOINT],
    pub cov: JointBlock,
    /// Cov(m_k, m_{k−1}); zero for the first pulse of a chain.
    pub cov_prev: JointBlock,
    pub frame: FrameBlock,
}

/// Consecutive pulses of one flight.
#[derive(Debug, Clone, PartialEq)]
pub struct Chain {
    pub flight: f64,
    pub pulses: Vec<PulseObs>,
}

/// What the frame sensitivity needs besides the table.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FrameInputs {
    /// Craft mass, kg (for the gravity term of the impulse sensitivity).
    pub mass_kg: Option<f64>,
    /// |g|, m/s².
    pub g_m_s2: f64,
}

/// The data of a joint fit.
#[derive(Debug, Clone, PartialEq)]
pub struct JointData {
    pub source_name: String,
    pub chains: Vec<Chain>,
    pub cov_source: CovSource,
    /// Rows left out (a non-finite value or a non-positive error).
    pub n_excluded: usize,
}

impl JointData {
    pub fn n_pulses(&self) -> usize {
        self.chains.iter().map(|c| c.pulses.len()).sum()
    }
}

fn col<'a>(t: &'a PulseTable, name: &str) -> Result<&'a [f64], JointError> {
    t.column(name, "the joint plane fit").map_err(JointError::from)
}

/// The joint fit's data of a pulse table; `frame` gives each row's frame
/// sensitivity (by row), or `None` for the approximation of the module docs.
pub fn joint_data(t: &PulseTable, frame: Option<&[FrameBlock]>, inputs: FrameInputs) -> Result<JointData, JointError> {
    let n = t.n_rows();
    let source_name = t.source().to_string();
    if n == 0 {
        return Err(JointError::Table { source_name, message: "no pulses".into() });
    }
    if let Some(f) = frame
        && f.len() != n
    {
        return Err(JointError::Table {
            source_name,
            message: format!("{} frame sensitivities for {n} rows", f.len()),
        });
    }
    let m_cols: Vec<&[f64]> = JOINT_COLUMNS.iter().map(|c| col(t, c)).collect::<Result<_, _>>()?;
    let joint: Option<Vec<_>> = (0..n).map(|r| t.joint_cov(r)).collect();
    let cov_source = if joint.is_some() { CovSource::Joint } else { CovSource::Fallback };
    let errs: Vec<&[f64]> = if joint.is_none() {
        JOINT_COLUMNS.iter().map(|c| col(t, &format!("{c}{ERR_SUFFIX}"))).collect::<Result<_, _>>()?
    } else {
        Vec::new()
    };
    let corr_prev: Vec<Option<&[f64]>> =
        JOINT_COLUMNS[N_LATENT..].iter().map(|c| t.get(&format!("{c}{CORR_PREV_SUFFIX}"))).collect();
    let flight = t.get("flight");
    let pulse = t.get("pulse");
    let t_s = t.get("t_s");
    let z = t.get("z_m");
    let (cmz, energy) = (t.get("c_m_z"), t.get("energy_J"));

    // Rows in flight/pulse order; chains break where the pulse index skips.
    let mut order: Vec<usize> = (0..n).collect();
    if let (Some(f), Some(p)) = (flight, pulse) {
        order.sort_by(|&a, &b| f[a].total_cmp(&f[b]).then(p[a].total_cmp(&p[b])));
    }
    let mut n_excluded = 0;
    let mut chains: Vec<Chain> = Vec::new();
    let mut prev: Option<usize> = None;
    for (pos, &r) in order.iter().enumerate() {
        let m: [f64; N_JOINT] = std::array::from_fn(|i| m_cols[i][r]);
        let ok = m.iter().all(|v| v.is_finite())
            && match &joint {
                Some(j) => j[r].cov.iter().flatten().chain(j[r].cov_prev.iter().flatten()).all(|v| v.is_finite()),
                None => errs.iter().all(|e| e[r].is_finite() && e[r] > 0.0),
            };
        if !ok {
            n_excluded += 1;
            prev = None;
            continue;
        }
        let linked = match (prev, flight, pulse) {
            (Some(q), Some(f), Some(p)) => f[q] == f[r] && p[r] == p[q] + 1.0,
            _ => false,
        };
        let (cov, mut cov_prev) = match &joint {
            Some(j) => (j[r].cov, j[r].cov_prev),
            None => {
                let mut c = [[0.0; N_JOINT]; N_JOINT];
                let mut cp = [[0.0; N_JOINT]; N_JOINT];
                for i in 0..N_JOINT {
                    c[i][i] = errs[i][r] * errs[i][r];
                }
                if let Some(q) = prev.filter(|_| linked) {
                    for (i, rho) in corr_prev.iter().enumerate() {
                        let i8 = N_LATENT + i;
                        if let Some(rho) = rho.map(|v| v[r]).filter(|v| v.is_finite()) {
                            cp[i8][i8] = rho * errs[i8][r] * errs[i8][q];
                        }
                    }
                }
                (c, cp)
            }
        };
        if !linked {
            cov_prev = [[0.0; N_JOINT]; N_JOINT];
        }
        let g = match (frame, &joint) {
            (Some(f), _) => f[r],
            (None, Some(j)) => j[r].frame,
            (None, None) => {
                let mut g = [[0.0; N_FRAME]; N_JOINT];
                let zr = z.map_or(0.0, |z| z[r]);
                // The spacing of the neighbouring pulses of the same flight.
                let same = |q: usize| flight.is_none_or(|f| f[q] == f[r]);
                let spacing = t_s.and_then(|ts| {
                    let before = (pos > 0 && same(order[pos - 1])).then(|| ts[r] - ts[order[pos - 1]]);
                    let after = order.get(pos + 1).filter(|&&q| same(q)).map(|&q| ts[q] - ts[r]);
                    match (before, after) {
                        (Some(a), Some(b)) => Some(0.5 * (a + b)),
                        (a, b) => a.or(b),
                    }
                });
                let cm = match (inputs.mass_kg, cmz, energy, spacing) {
                    (Some(mass), Some(c), Some(e), Some(dt)) if e[r] > 0.0 => c[r] - mass * inputs.g_m_s2 * dt / e[r],
                    _ => 0.0,
                };
                for ax in 0..2 {
                    g[ax][ax] = -1.0;
                    g[2 + ax][ax] = zr;
                    g[2 + ax][2 + ax] = -1.0;
                    g[4 + ax][ax] = if cm.is_finite() { cm } else { 0.0 };
                }
                g
            }
        };
        let obs = PulseObs { row: r, m, cov, cov_prev, frame: g };
        match chains.last_mut() {
            Some(c) if linked => c.pulses.push(obs),
            _ => chains.push(Chain { flight: flight.map_or(0.0, |f| f[r]), pulses: vec![obs] }),
        }
        prev = Some(r);
    }
    if chains.is_empty() {
        return Err(JointError::Table { source_name, message: format!("all {n} rows have a non-finite value") });
    }
    Ok(JointData { source_name, chains, cov_source, n_excluded })
}
