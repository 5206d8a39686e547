//! A check of a [`Problem`]'s analytic Jacobian against numerical
//! differentiation (used by the tests of every model).

use crate::fit::Problem;
use nalgebra::{DMatrix, DVector};

/// Largest relative error of the analytic Jacobian of `problem` at `at`
/// against numerical differentiation.
///
/// The reference D is the Richardson-extrapolated central difference
/// D = (4·D(h/2) − D(h))/3, with D(h)_ij = (r_i(p + h·e_j) − r_i(p − h·e_j))/(2h),
/// step h_j = 1e-4·|p_j| (1e-4 if p_j = 0): truncation error O(h⁴). The
/// error of column j is max_i |J_ij − D_ij| / max_i max(|J_ij|, |D_ij|)
/// (relative to the column's scale, so entries near zero do not blow up);
/// the function returns the maximum over the columns (0 for an all-zero
/// column that matches). A correct Jacobian gives ≲ 1e-8; a wrong one
/// O(1). Returns +∞ if any residual or Jacobian entry is not finite, or
/// `at` has the wrong length.
pub fn check_jacobian<P: Problem>(problem: &P, at: &[f64]) -> f64 {
    let p = problem.param_names().len();
    let n = problem.n_points();
    if at.len() != p {
        return f64::INFINITY;
    }
    let x = DVector::from_column_slice(at);
    let mut jac = DMatrix::zeros(n, p);
    problem.jacobian(&x, &mut jac);
    if jac.iter().any(|v| !v.is_finite()) {
        return f64::INFINITY;
    }
    let mut rp = DVector::zeros(n);
    let mut rm = DVector::zeros(n);
    let mut central = |j: usize, h: f64| -> DVector<f64> {
        let mut xp = x.clone();
        let mut xm = x.clone();
        xp[j] += h;
        xm[j] -= h;
        let hh = xp[j] - xm[j];
        problem.residuals(&xp, &mut rp);
        problem.residuals(&xm, &mut rm);
        (&rp - &rm) / hh
    };
    let mut worst: f64 = 0.0;
    for j in 0..p {
        let h = if at[j] == 0.0 { 1e-4 } else { 1e-4 * at[j].abs() };
        let d1 = central(j, h);
        let d2 = central(j, 0.5 * h);
        let mut err: f64 = 0.0;
        let mut scale: f64 = 0.0;
        for i in 0..n {
            let d = (4.0 * d2[i] - d1[i]) / 3.0;
            if !d.is_finite() {
                return f64::INFINITY;
            }
            err = err.max((jac[(i, j)] - d).abs());
            scale = scale.max(jac[(i, j)].abs()).max(d.abs());
        }
        if scale > 0.0 {
            worst = worst.max(err / scale);
        }
    }
    worst
}
