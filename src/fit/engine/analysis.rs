//! The termination checks at an end point (module docs of [`super`],
//! "Termination checks"): χ², the SVD of J_w through its QR factor, the
//! numerical rank and the length of the Gauss–Newton step.

use super::weighted::Weighted;
use crate::fit::{FitOptions, Problem};
use nalgebra::{DMatrix, DVector};

/// Gauss–Newton steps below this relative size are at working precision.
const PRECISION_STEP: f64 = 1e-10;

/// The singular values of an n × p Jacobian that count for its numerical
/// rank are those above this cutoff (scipy `curve_fit`'s): ε·max(n, p)·s_max.
pub(crate) fn rank_cutoff(n: usize, p: usize, s_max: f64) -> f64 {
    f64::EPSILON * (n.max(p) as f64) * s_max
}

/// Linear-algebra summary of a point: χ², SVD, rank, stationarity.
pub(crate) struct PointAnalysis {
    pub(crate) x: DVector<f64>,
    pub(crate) chi2: f64,
    /// Singular values of J_w.
    pub(crate) s: DVector<f64>,
    /// Right singular vectors (columns), p × p.
    pub(crate) v: DMatrix<f64>,
    pub(crate) rank: usize,
    pub(crate) cutoff: f64,
    pub(crate) condition_number: f64,
    /// Gauss–Newton step length in standard errors (see module docs).
    pub(crate) stationarity: f64,
    /// Gauss–Newton step relative to the parameters, ‖D·δ‖/‖D·p‖.
    pub(crate) relative_step: f64,
}

impl PointAnalysis {
    /// The stationarity check of the module docs.
    pub(crate) fn is_stationary(&self, opts: &FitOptions) -> bool {
        self.stationarity <= opts.stationarity_tol || self.relative_step <= PRECISION_STEP
    }
}

/// Analyse `x`; `Err` says why the point is unusable (non-finite values).
pub(crate) fn analyse<P: Problem>(w: &Weighted<'_, P>, x: &DVector<f64>) -> Result<PointAnalysis, String> {
    if let Some(i) = x.iter().position(|v| !v.is_finite()) {
        return Err(format!("parameter {i} is not finite"));
    }
    let r = w.residuals(x);
    if let Some(i) = r.iter().position(|v| !v.is_finite()) {
        return Err(format!("residual {i} is not finite at the end point"));
    }
    let j = w.jacobian(x);
    if j.iter().any(|v| !v.is_finite()) {
        return Err("the Jacobian is not finite at the end point".to_string());
    }
    let chi2 = r.norm_squared();
    let (n, p) = (w.n, w.p);
    // SVD of J_w through its QR: J_w = Q·R, R = U_r·S·Vᵀ, so J_w = (Q·U_r)·S·Vᵀ
    // with the same singular values and right vectors, and the projections
    // u_jᵀ·r_w = (U_rᵀ·(Qᵀ·r_w)₁..ₚ)_j. The p × p SVD replaces an n × p one
    // with U: several times cheaper for n ≫ p, and as accurate (Householder
    // QR is backward stable).
    let qr = j.clone().qr();
    let mut qtr = r.clone();
    qr.q_tr_mul(&mut qtr);
    let svd = qr.r().svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err("the SVD of the Jacobian failed".to_string());
    };
    let qtr = qtr.rows(0, p).into_owned();
    let s = svd.singular_values;
    let s_max = s.max();
    let s_min = s.min();
    let cutoff = rank_cutoff(n, p, s_max);
    let rank = s.iter().filter(|&&sj| sj > cutoff).count();
    let condition_number = if s_min > 0.0 { s_max / s_min } else { f64::INFINITY };
    // Gauss–Newton step δ = −V_k S_k⁻¹ U_kᵀ r_w and its χ² reduction.
    let v = v_t.transpose();
    let mut dchi2 = 0.0;
    let mut step = DVector::<f64>::zeros(p);
    for (jcol, &sj) in s.iter().enumerate() {
        if sj > cutoff {
            let g = u.column(jcol).dot(&qtr);
            dchi2 += g * g;
            step.axpy(-g / sj, &v.column(jcol), 1.0);
        }
    }
    let dof = (n - p) as f64;
    let stationarity = if chi2 > 0.0 { (dchi2 * dof / chi2).sqrt() } else { 0.0 };
    // The same step relative to the parameters, in MINPACK's scaling
    // D = diag(column norms of J_w): ‖D·δ‖ / ‖D·p‖.
    let (mut num, mut den) = (0.0, 0.0);
    for k in 0..p {
        let dk = j.column(k).norm();
        num += (dk * step[k]).powi(2);
        den += (dk * x[k]).powi(2);
    }
    let relative_step = if num == 0.0 { 0.0 } else { (num / den).sqrt() };
    Ok(PointAnalysis { x: x.clone(), chi2, s, v, rank, cutoff, condition_number, stationarity, relative_step })
}
