//! One fit of a field's problem: variable-projection start values, then
//! Levenberg–Marquardt with the active set on the widths (a width driven
//! below w = 0 is fixed there, and released again when the χ² gradient at
//! w = 0 points into w > 0; see the module docs of [`super`]).

use nalgebra::{DMatrix, DVector};

use super::options::CouplingFitOptions;
use crate::fit::engine::weighted::Weighted;
use crate::fit::lm;
use crate::fit::models::LorentzProblem;
use crate::fit::scatter::ScatterReport;
use crate::fit::varpro::grid_start;
use crate::fit::{FitError, FitOptions, FitReport};

/// The result of the LM runs with the active set on the widths.
pub(crate) struct Solved {
    pub(crate) problem: LorentzProblem,
    pub(crate) report: FitReport,
    pub(crate) evaluations: usize,
    pub(crate) runs: usize,
    /// The point variances include the geometry errors (effective variance).
    pub(crate) errors_in_variables: bool,
    pub(crate) scatter: Option<ScatterReport>,
    /// Why τ could not be estimated, when it was asked for.
    pub(crate) scatter_failure: Option<String>,
}

impl Solved {
    /// `next`, a refit of this fit's problem with other weights, with the
    /// evaluations and runs of both and this fit's errors-in-variables flag.
    pub(crate) fn refit(self, next: Solved) -> Solved {
        Solved {
            evaluations: self.evaluations + next.evaluations,
            runs: self.runs + next.runs,
            errors_in_variables: self.errors_in_variables,
            ..next
        }
    }
}

/// Half the χ² gradient, J_wᵀ·r_w (weighted and whitened), of the problem with all widths free.
pub(crate) fn chi2_half_gradient(
    p: &LorentzProblem,
    beta: &[f64],
    w: &[f64],
) -> (DVector<f64>, DMatrix<f64>, DVector<f64>) {
    let full = p.all_free();
    let x = DVector::from_vec(full.pack(beta, w));
    let weighted = Weighted::new(&full, x.len());
    let (r, jac) = (weighted.residuals(&x), weighted.jacobian(&x));
    (jac.transpose() * &r, jac, r)
}

pub(crate) fn solve(
    base: &LorentzProblem,
    opts: &CouplingFitOptions,
    fit_opts: &FitOptions,
) -> Result<(Solved, usize), FitError> {
    let start = grid_start(base, &opts.grid);
    let mut prob = base.clone();
    let k = prob.n_linear();
    let jn = prob.n_widths();
    // Linear (Eq. 17): every width fixed at w = 0 and never released.
    let mut released = vec![opts.linear; jn];
    let mut start_w = start.w.clone();
    if opts.linear {
        for (j, w) in start_w.iter_mut().enumerate() {
            prob = prob.with_fixed(j, Some(0.0));
            *w = 0.0;
        }
    }
    let mut p0 = prob.pack(&start.beta, &start_w);
    let (mut evaluations, mut runs) = (0, 0);
    let report = loop {
        let rep = lm::fit(&prob, &p0, fit_opts)?;
        runs += 1;
        evaluations += rep.evaluations;
        let beta = rep.params[..k].to_vec();
        let mut w = prob.widths_of(&rep.params);
        let neg: Vec<usize> = prob.free_widths().into_iter().filter(|&j| w[j] < 0.0).collect();
        if !neg.is_empty() && runs <= 3 * jn + 1 {
            for &j in &neg {
                w[j] = 0.0;
                prob = prob.with_fixed(j, Some(0.0));
            }
            p0 = prob.pack(&beta, &w);
            continue;
        }
        // Release a width fixed at 0 whose χ² gradient points into w > 0.
        let fixed: Vec<usize> = (0..jn).filter(|&j| prob.fixed()[j].is_some() && !released[j]).collect();
        if !fixed.is_empty() && runs <= 3 * jn + 1 {
            let (g, jac, r) = chi2_half_gradient(&prob, &beta, &w);
            let rn = r.norm().max(f64::MIN_POSITIVE);
            let mut any = false;
            for j in fixed {
                let col = jac.column(k + j).norm();
                if col > 0.0 && g[k + j] < -1e-6 * rn * col {
                    prob = prob.with_fixed(j, None);
                    released[j] = true;
                    w[j] = 1e-2;
                    any = true;
                }
            }
            if any {
                p0 = prob.pack(&beta, &w);
                continue;
            }
        }
        break rep;
    };
    let solved = Solved {
        problem: prob,
        report,
        evaluations,
        runs,
        errors_in_variables: false,
        scatter: None,
        scatter_failure: None,
    };
    Ok((solved, start.grid_points))
}
