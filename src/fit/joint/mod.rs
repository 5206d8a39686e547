//! The joint estimator of the four Eq. (18) plane fields: a generalised
//! orthogonal-distance regression with latent Cartesian regressors and the
//! lab frame as unknowns (stage 1 of `../shared/design/estimator.md`).
//!
//! * The response is each pulse's lab-frame lateral vector m = (θx, θy, r_x,
//!   r_y, c_m_x, c_m_y, c_L_x, c_L_y), never rotated by a measured φ; the
//!   model's plane of inclination comes from the latent tilt ([`model`]).
//! * The globals are the 12 b's and the 12 u = 1/σ² (σ_θ, σ_s, σ_k of each
//!   field, u ≥ 0), and the frame: the tilt a (2, rad) and beam offset d (2,
//!   m) of the measured frame against the true one, with a zero-mean Gaussian
//!   prior (the vertical estimate's covariance; held fixed when the frame is
//!   given) ([`FramePrior`]).
//! * The noise of a chain of neighbouring pulses is block-tridiagonal, from
//!   the pulse table's joint covariance or an approximation ([`data`]).
//! * Levenberg–Marquardt with analytic Jacobians; the latent regressors are
//!   eliminated per chain by a Schur complement ([`solve`]), in O(K) for a
//!   chain of K pulses through its block-tridiagonal augmented system
//!   ([`kkt`]).
//! * τ per field group (c_m, c_L) from the Laplace marginal likelihood by
//!   Brent, with profile intervals ([`tau`]).
//! * [`output`]: the coefficient-file fields and the per-field reports;
//!   [`section`]: the main job's "Joint plane fit" section.

pub mod data;
pub mod kkt;
pub mod linalg;
pub mod model;
pub mod output;
pub mod section;
pub mod solve;
pub mod tau;

use serde::Serialize;

pub use crate::pulses::FrameBlock;
pub use data::{CovSource, FrameInputs, JointData, joint_data};
use model::{FRAME0, N_B, N_FRAME, N_GLOBAL, global_name};
pub use section::{JointSection, VerticalTilt};
use solve::{Setup, State, factors};

use crate::coeffs::PlaneSection;
use crate::fit::coupling_fit::{Estimator, TableFit};
use crate::pulses::PulseTable;

/// Why a joint fit could not be made, or has no answer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum JointError {
    #[error("{source_name}: {message}")]
    Table { source_name: String, message: String },
    /// A column the joint fit needs (the error names the table).
    #[error(transparent)]
    Column(#[from] crate::pulses::PulseTableError),
    #[error("{source_name}: row {row}: {message}")]
    Covariance { source_name: String, row: usize, message: String },
    #[error("{source_name}: undetermined: {reason}")]
    Undetermined { source_name: String, reason: String },
    #[error("{source_name}: start values: {message}")]
    Start { source_name: String, message: String },
}

/// The prior on the frame (a_x, a_y, d_x, d_y).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum FramePrior {
    /// The frame is known (gravity given, or the beam from lab.json): a = d = 0.
    Fixed,
    /// Zero-mean Gaussian: the tilt with the vertical estimate's covariance
    /// (rad²), the offset with an sd (m) per axis; an offset sd of 0 holds d
    /// at 0.
    Gaussian { tilt_cov_rad2: [[f64; 2]; 2], offset_sd_m: f64 },
}

/// Options of the joint fit.
#[derive(Debug, Clone, PartialEq)]
pub struct JointOptions {
    /// Estimate τ (the Laplace marginal likelihood); `false`: τ = 0.
    pub scatter: bool,
    /// Hold every width at σ = ∞ (the linear Eq. 17).
    pub linear: bool,
    pub frame: FramePrior,
    pub max_iterations: usize,
}

impl Default for JointOptions {
    fn default() -> Self {
        JointOptions {
            scatter: true,
            linear: false,
            frame: FramePrior::Gaussian { tilt_cov_rad2: [[1e-6, 0.0], [0.0, 1e-6]], offset_sd_m: 2e-3 },
            max_iterations: 200,
        }
    }
}

/// The fitted frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameFit {
    /// a: the measured frame's tilt against the fitted one (θ_meas = θ − a), rad.
    pub tilt_rad: [f64; 2],
    pub tilt_cov_rad2: [[f64; 2]; 2],
    /// d: where the true beam axis crosses the measured frame's z = 0 plane
    /// (r_meas = r + z·a − d), m.
    pub offset_m: [f64; 2],
    pub offset_cov_m2: [[f64; 2]; 2],
    pub prior: FramePrior,
    /// The posterior sd of the tilt is more than half its prior sd: the data
    /// hardly identify the frame (every pulse near θ = 0, r = 0), the prior
    /// holds it.
    pub held_by_prior: bool,
}

/// The scatter of one field group.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TauGroup {
    /// `c_m` (c_m_x, c_m_y: N·s/J) or `c_L` (c_L_x, c_L_y: N·m·s/J).
    pub group: &'static str,
    /// The SI unit of τ (that of the group's coefficients).
    pub unit: &'static str,
    pub tau: f64,
    /// 68% profile interval; an upper end of `null` is unbounded.
    pub interval_68: [Option<f64>; 2],
    /// 95% profile interval (a rise of 3.84); likewise.
    pub interval_95: [Option<f64>; 2],
    /// τ²/(τ² + mean measurement variance of the group's components).
    pub share: f64,
}

/// A joint fit.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JointFit {
    /// Global names ([`model::global_name`]): b's, u's, frame.
    pub names: Vec<String>,
    pub values: Vec<f64>,
    /// Their covariance; zero rows for fixed globals and widths on the bound.
    pub covariance: Vec<Vec<f64>>,
    pub free: Vec<bool>,
    pub frame: FrameFit,
    /// τ per group, when estimated.
    pub tau: Option<[TauGroup; 2]>,
    pub chi2: f64,
    /// 8·pulses − 4·pulses − free globals.
    pub dof: usize,
    pub n_pulses: usize,
    pub n_chains: usize,
    pub n_excluded: usize,
    pub cov_source: CovSource,
    pub iterations: usize,
    /// Joint fits made for τ and its intervals.
    pub tau_evaluations: usize,
}

impl JointFit {
    /// A global by name, and its sd (None when fixed or on a bound).
    pub fn get(&self, name: &str) -> Option<(f64, Option<f64>)> {
        let i = self.names.iter().position(|n| n == name)?;
        Some((self.values[i], self.free[i].then(|| self.covariance[i][i].max(0.0).sqrt())))
    }
}

/// Start values (b's, then u = 1/σ²) from a plane section, e.g. the
/// per-field fits; an absent field or parameter starts at 0.
pub fn start_from(plane: &PlaneSection) -> Vec<f64> {
    let fields = [&plane.c_m_s, &plane.c_L_s, &plane.c_m_k, &plane.c_L_k];
    let mut g = vec![0.0; N_GLOBAL];
    for (f, field) in fields.iter().enumerate() {
        let Some(field) = field else { continue };
        for (j, (b, s)) in [("b_theta", "sigma_theta"), ("b_s", "sigma_s"), ("b_k", "sigma_k")].iter().enumerate() {
            g[3 * f + j] = field.params.get(*b).copied().flatten().unwrap_or(0.0);
            g[N_B + 3 * f + j] = match field.params.get(*s).copied().flatten() {
                Some(sig) if sig > 0.0 && sig.is_finite() => 1.0 / (sig * sig),
                _ => 0.0,
            };
        }
    }
    g
}

fn setup_of(opts: &JointOptions) -> Setup {
    let mut fixed = vec![false; N_GLOBAL];
    let mut precision = [[0.0; N_FRAME]; N_FRAME];
    if opts.linear {
        for f in fixed.iter_mut().take(FRAME0).skip(N_B) {
            *f = true;
        }
    }
    match opts.frame {
        FramePrior::Fixed => {
            for f in fixed.iter_mut().skip(FRAME0) {
                *f = true;
            }
        }
        FramePrior::Gaussian { tilt_cov_rad2: c, offset_sd_m } => {
            let det = c[0][0] * c[1][1] - c[0][1] * c[1][0];
            if det > 0.0 && c[0][0] > 0.0 {
                precision[0][0] = c[1][1] / det;
                precision[1][1] = c[0][0] / det;
                precision[0][1] = -c[0][1] / det;
                precision[1][0] = -c[1][0] / det;
            } else {
                fixed[FRAME0] = true;
                fixed[FRAME0 + 1] = true;
            }
            if offset_sd_m > 0.0 {
                precision[2][2] = 1.0 / (offset_sd_m * offset_sd_m);
                precision[3][3] = precision[2][2];
            } else {
                fixed[FRAME0 + 2] = true;
                fixed[FRAME0 + 3] = true;
            }
        }
    }
    Setup { fixed, frame_precision: precision, max_iterations: opts.max_iterations }
}

/// Fit the plane fields jointly from `start` (b's and u's, [`start_from`];
/// the frame starts at 0).
pub fn fit_joint(data: &JointData, start: &[f64], opts: &JointOptions) -> Result<JointFit, JointError> {
    if start.len() < 2 * N_B || start.iter().take(2 * N_B).any(|v| !v.is_finite()) {
        return Err(JointError::Start {
            source_name: data.source_name.clone(),
            message: format!("expected {} finite b's and u's", 2 * N_B),
        });
    }
    let mut g = vec![0.0; N_GLOBAL];
    g[..2 * N_B].copy_from_slice(&start[..2 * N_B]);
    if opts.linear {
        g[N_B..FRAME0].iter_mut().for_each(|u| *u = 0.0);
    }
    let setup = setup_of(opts);
    let st = State::start(data, g);
    let (sol, tau, tau_evaluations) = if opts.scatter {
        let t = tau::fit_tau(data, &setup, st)?;
        let mut var = [0.0; 2];
        for p in data.chains.iter().flat_map(|c| &c.pulses) {
            for r in 4..8 {
                var[(r - 4) / 2] += p.cov[r][r] / (2 * data.n_pulses()) as f64;
            }
        }
        let groups = [("c_m", "N·s/J", 0usize), ("c_L", "N·m·s/J", 1)].map(|(name, unit, i)| TauGroup {
            group: name,
            unit,
            tau: t.tau[i],
            interval_68: [Some(t.interval_68[i][0]), t.interval_68[i][1].is_finite().then_some(t.interval_68[i][1])],
            interval_95: [Some(t.interval_95[i][0]), t.interval_95[i][1].is_finite().then_some(t.interval_95[i][1])],
            share: t.tau[i] * t.tau[i] / (t.tau[i] * t.tau[i] + var[i]),
        });
        (t.solution, Some(groups), t.evaluations)
    } else {
        (solve::solve(data, &factors(data, [0.0, 0.0])?, st, &setup)?, None, 0)
    };
    let cov: Vec<Vec<f64>> = (0..N_GLOBAL).map(|i| (0..N_GLOBAL).map(|j| sol.covariance[(i, j)]).collect()).collect();
    let fr = |i: usize, j: usize| cov[FRAME0 + i][FRAME0 + j];
    let g = &sol.state.g;
    let held_by_prior = match opts.frame {
        FramePrior::Gaussian { tilt_cov_rad2: c, .. } if sol.free[FRAME0] => {
            fr(0, 0) > 0.25 * c[0][0] || fr(1, 1) > 0.25 * c[1][1]
        }
        _ => false,
    };
    let frame = FrameFit {
        tilt_rad: [g[FRAME0], g[FRAME0 + 1]],
        tilt_cov_rad2: [[fr(0, 0), fr(0, 1)], [fr(1, 0), fr(1, 1)]],
        offset_m: [g[FRAME0 + 2], g[FRAME0 + 3]],
        offset_cov_m2: [[fr(2, 2), fr(2, 3)], [fr(3, 2), fr(3, 3)]],
        prior: opts.frame,
        held_by_prior,
    };
    let n_pulses = data.n_pulses();
    let n_free = sol.free.iter().filter(|f| **f).count();
    Ok(JointFit {
        names: (0..N_GLOBAL).map(global_name).collect(),
        values: g.clone(),
        covariance: cov,
        free: sol.free.clone(),
        frame,
        tau,
        chi2: sol.chi2,
        dof: (4 * n_pulses).saturating_sub(n_free),
        n_pulses,
        n_chains: data.chains.len(),
        n_excluded: data.n_excluded,
        cov_source: data.cov_source,
        iterations: sol.iterations,
        tau_evaluations,
    })
}

/// Whether a pulse table has every lab-frame column the joint fit needs
/// ([`crate::pulses::JOINT_COLUMNS`]).
pub fn has_lab_frame(t: &PulseTable) -> bool {
    crate::pulses::JOINT_COLUMNS.iter().all(|c| t.has(c))
}

/// The estimator of a pulse table's plane fields: the one `requested`, else
/// joint where the table has the lab-frame columns ([`has_lab_frame`]) and
/// per-field where it has not.
pub fn estimator_for(requested: Option<Estimator>, t: &PulseTable) -> Estimator {
    requested.unwrap_or(if has_lab_frame(t) { Estimator::Joint } else { Estimator::PerField })
}

/// The frame prior of a pulse table fitted on its own (no lab summary): the
/// frame tilt and the beam offset zero-mean with sd `tilt_sd_rad` and
/// `offset_sd_m` per axis (0 holds one fixed); `None` unless both are finite
/// and ≥ 0.
pub fn table_frame_prior(tilt_sd_rad: f64, offset_sd_m: f64) -> Option<FramePrior> {
    let ok = |v: f64| v >= 0.0 && v.is_finite();
    (ok(tilt_sd_rad) && ok(offset_sd_m)).then(|| {
        let v = tilt_sd_rad * tilt_sd_rad;
        FramePrior::Gaussian { tilt_cov_rad2: [[v, 0.0], [0.0, v]], offset_sd_m }
    })
}

/// Put a joint fit in place of the per-field plane section and reports.
pub fn replace_plane(fits: &mut TableFit, joint: JointFit) {
    fits.plane = Some(joint.plane_section());
    let mut reports = joint.field_reports();
    reports.extend(fits.reports.drain(..).filter(|r| !model::FIELDS.contains(&r.field.as_str())));
    fits.reports = reports;
    fits.joint = Some(joint);
}

/// The joint fit of a pulse table's plane fields, started from (and put in
/// place of) the per-field plane fits in `fits`.
pub fn fit_table_joint(
    table: &PulseTable,
    fits: &mut TableFit,
    frame: Option<&[FrameBlock]>,
    inputs: FrameInputs,
    opts: &JointOptions,
) -> Result<(), JointError> {
    let data = joint_data(table, frame, inputs)?;
    let start = start_from(fits.plane.as_ref().ok_or_else(|| JointError::Start {
        source_name: table.source().to_string(),
        message: "no per-field plane fit to start from".into(),
    })?);
    let joint = fit_joint(&data, &start, opts)?;
    replace_plane(fits, joint);
    Ok(())
}

#[cfg(test)]
mod tests;
