//! The Levenberg–Marquardt engine: a wrapper around the MINPACK port of the
//! `levenberg-marquardt` crate that adds weights, a checked termination, a
//! restart strategy and the statistics of the fit (SVD covariance, Student-t
//! intervals, χ², AIC/BIC, optional profile-likelihood intervals).
//!
//! # Weighted problem
//!
//! With the unweighted residuals r_i(p) = f(x_i; p) − y_i of [`Problem`] and
//! the weights w_i = 1/σ_i, the engine minimises
//!
//! ```text
//! χ²(p) = Σ_i (w_i·r_i(p))² = ‖r_w‖²,   J_w = diag(w)·∂r/∂p.
//! ```
//!
//! With correlated errors ([`Problem::whitening`], correlation matrix
//! R = L·Lᵀ) r_w = L⁻¹·diag(w)·r and J_w = L⁻¹·diag(w)·∂r/∂p, so that
//! χ² = zᵀR⁻¹z (generalised least squares); everything below holds as
//! written for the whitened r_w and J_w.
//!
//! # Compressed problem
//!
//! With [`FitOptions::compress`] the crate is not given the n × p weighted
//! Jacobian but an equivalent (p + 1) × p problem. MINPACK's trust-region
//! step depends on J_w only through its R factor and Qᵀr_w, and on the
//! residuals only through ‖r_w‖; so at every point the engine hands it the
//! residuals (z, ρ), z = R⁻ᵀ·J_wᵀr_w, ρ = √(‖r_w‖² − ‖z‖²) (same norm), and the
//! Jacobian (R; 0) (the last row is exact: ρ is the norm of the part of r_w
//! orthogonal to the range of J_w, whose derivative vanishes there). R is the
//! Cholesky factor of J_wᵀJ_w: one pass over the rows instead of a Householder
//! QR of the n × p matrix, the crate's largest cost for n ≫ p. The normal
//! equations square the condition number, so when the smallest diagonal
//! entry of the Cholesky factor is below 1e-4 of the largest
//! (cond(J_w) ≳ 1e4) the R and Qᵀr of a Householder QR are used instead. The steps are those of the uncompressed
//! run up to rounding; the end-point checks below use the full J_w.
//!
//! # Termination checks
//!
//! The crate's own success flag only says that one of MINPACK's `ftol`,
//! `xtol`, `gtol` tests passed; on BoxBOD from NIST start 1 it stops in the
//! flat valley b2 → ∞ and calls that convergence. After every run the engine
//! therefore judges the end point itself, from the thin SVD J_w = U·S·Vᵀ
//! (computed as the SVD of the R factor of J_w's QR decomposition):
//!
//! * **Rank.** The numerical rank k counts the singular values above scipy
//!   `curve_fit`'s cutoff s_j > ε·max(n, p)·s_max (ε the machine epsilon).
//!   k < p means the point does not determine every parameter.
//! * **Stationarity.** The Gauss–Newton step from the end point would lower
//!   χ² by Δχ²_GN = Σ_{j≤k} (u_jᵀ r_w)² (the squared norm of the residuals'
//!   projection on the range of J_w). Measured in standard errors of the
//!   fit (the covariance scaled by the reduced χ²), the length of that step is
//!
//!   ```text
//!   d = sqrt(Δχ²_GN · (n − p) / χ²)
//!   ```
//!
//!   i.e. the distance, in units of the parameters' own 1σ ellipsoid, to the
//!   point where the local linear model says the minimum is. The check
//!   passes when d ≤ [`FitOptions::stationarity_tol`] (default 1e-4), or
//!   when the step δ = −V_k·S_k⁻¹·U_kᵀ·r_w is below working precision
//!   relative to the parameters, ‖D·δ‖ ≤ 1e-10·‖D·p‖ with MINPACK's scaling
//!   D = diag(‖column j of J_w‖). The second form covers exact and
//!   near-exact fits, where χ² is rounding noise and d measures nothing;
//!   χ² = 0 is stationary by definition. The first form is the scale-free
//!   version of "‖Jᵀr‖ small relative to ‖J‖‖r‖": the cosine between r_w and
//!   the range of J_w is sqrt(Δχ²_GN/χ²) = d/sqrt(n − p).
//!
//! A run is accepted ([`Termination::Converged`]) only when its end point is
//! finite, stationary and of full rank, whatever the crate reported (its
//! reason is quoted in the report).
//!
//! # Restart strategy
//!
//! When a run fails the checks the engine restarts, up to
//! [`FitOptions::max_restarts`] times, deterministically:
//!
//! 1. a full-rank but non-stationary end point (typically the evaluation
//!    limit, or an `xtol` stop while still crawling) is *continued*: the next
//!    run starts from that point with a fresh trust region;
//! 2. a rank-deficient or non-finite end point means the path left the
//!    region where the parameters are determined (BoxBOD and MGH09 from
//!    start 1: the first MINPACK step, bounded by 100·‖D·p0‖, throws one
//!    parameter into an asymptotically flat valley). The next run starts
//!    again from p0 with the initial step bound (MINPACK's `factor`) divided
//!    by 100: 100 → 1 → 0.01 → 1e-4 …, so the trust region first explores
//!    the neighbourhood of the start;
//! 3. once the step-bound schedule has passed 1e-6 the remaining restarts
//!    start from geometric perturbations of the start, p0_j·(1 ± 0.1·m) with
//!    alternating signs (m = 1, 2, …), again with MINPACK's step bound.
//!
//! A run that ends on the evaluation limit is continued (rule 1) even when
//! its end point passes the checks, unless no restart is left, so that the
//! reported point is MINPACK's converged one. If no run is accepted, the end point with the lowest χ² is reported as
//! [`Termination::RankDeficient`] (stationary but rank-deficient) or
//! [`Termination::Failed`] (with the reason), never as converged.
//!
//! # Covariance
//!
//! From the SVD of the final J_w, dropping the singular values under the
//! cutoff above:
//!
//! ```text
//! C = s² · V_k · diag(1/s_j²) · V_kᵀ,   s² = χ²/(n − p)  (default)
//!                                       s² = 1           (SigmaMode::Absolute)
//! ```
//!
//! A parameter whose row of the dropped columns of V is not negligible
//! (|V_jl| > sqrt(ε) for some dropped l) lies partly in the null space: its
//! standard error is `None` and its row and column of the covariance and
//! correlation are NaN. The correlation matrix is scale-free (it is computed
//! from V·diag(1/s²)·Vᵀ). With χ² = 0 (an exact fit) the scaled covariance is
//! exactly zero: standard errors are `Some(0.0)`, the t-intervals are points,
//! and AIC/BIC are −∞; in `Absolute` mode the errors follow from the weights.

use super::whiten::Whitening;
use super::{FitError, FitOptions, FitReport, Problem, SigmaMode, Termination};
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt, TerminationReason};
use nalgebra::{DMatrix, DVector, Dyn, Owned};
use statrs::distribution::{ContinuousCDF, StudentsT};
use std::cell::Cell;

/// MINPACK's default initial step-bound factor.
const DEFAULT_STEPBOUND: f64 = 100.0;
/// Gauss–Newton steps below this relative size are at working precision.
const PRECISION_STEP: f64 = 1e-10;
/// Step-bound factors below this switch the restarts to perturbed starts.
const MIN_STEPBOUND: f64 = 0.5e-6;

/// Evaluates the weighted (and whitened) residuals r_w = L⁻¹·diag(w)·r(p)
/// and counts the calls.
pub(crate) struct Weighted<'a, P: Problem> {
    pub(crate) problem: &'a P,
    pub(crate) weights: Option<&'a DVector<f64>>,
    pub(crate) whitening: Option<&'a Whitening>,
    pub(crate) n: usize,
    pub(crate) p: usize,
    pub(crate) nfev: Cell<usize>,
    pub(crate) njev: Cell<usize>,
}

impl<'a, P: Problem> Weighted<'a, P> {
    pub(crate) fn new(problem: &'a P, n_params: usize) -> Self {
        Weighted {
            problem,
            weights: problem.weights(),
            whitening: problem.whitening(),
            n: problem.n_points(),
            p: n_params,
            nfev: Cell::new(0),
            njev: Cell::new(0),
        }
    }

    pub(crate) fn residuals(&self, x: &DVector<f64>) -> DVector<f64> {
        self.nfev.set(self.nfev.get() + 1);
        let mut r = DVector::zeros(self.n);
        self.problem.residuals(x, &mut r);
        if let Some(w) = self.weights {
            r.component_mul_assign(w);
        }
        if let Some(l) = self.whitening {
            l.apply(r.as_mut_slice());
        }
        r
    }

    pub(crate) fn jacobian(&self, x: &DVector<f64>) -> DMatrix<f64> {
        self.njev.set(self.njev.get() + 1);
        let mut j = DMatrix::zeros(self.n, self.p);
        self.problem.jacobian(x, &mut j);
        if let Some(w) = self.weights {
            for mut col in j.column_iter_mut() {
                col.component_mul_assign(w);
            }
        }
        if let Some(l) = self.whitening {
            // Column-major storage: each column is a contiguous run of n.
            for col in j.as_mut_slice().chunks_exact_mut(self.n) {
                l.apply(col);
            }
        }
        j
    }
}

/// The crate's view of a [`Weighted`] problem at the current parameters.
struct Adapter<'w, 'a, P: Problem> {
    w: &'w Weighted<'a, P>,
    x: DVector<f64>,
}

impl<P: Problem> LeastSquaresProblem<f64, Dyn, Dyn> for Adapter<'_, '_, P> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.x.copy_from(x);
    }

    fn params(&self) -> DVector<f64> {
        self.x.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        let mut r = self.w.residuals(&self.x);
        // MINPACK rejects a trial step whose residual norm is not finite
        // (it shrinks the trust region); make NaN behave like overflow.
        for v in r.iter_mut() {
            if v.is_nan() {
                *v = f64::INFINITY;
            }
        }
        Some(r)
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        let j = self.w.jacobian(&self.x);
        if j.iter().all(|v| v.is_finite()) { Some(j) } else { None }
    }
}

/// The crate's view of the compressed problem (module docs, "Compressed
/// problem"): at every parameter vector the residuals are (z, ρ) with
/// z = Rᵀ⁻¹·J_wᵀ·r_w, ρ = √(‖r_w‖² − ‖z‖²), and the Jacobian is (R; 0), where
/// R is the Cholesky factor of J_wᵀJ_w (or, when that is not well
/// conditioned, the R of a Householder QR of J_w, with z = (Qᵀr_w)₁..ₚ).
struct Compressed<'w, 'a, P: Problem> {
    w: &'w Weighted<'a, P>,
    x: DVector<f64>,
    /// (R, z, ρ) at `x`; `None` where r_w or J_w is not finite.
    at: Option<(DMatrix<f64>, DVector<f64>, f64)>,
}

/// Below this ratio of the smallest to the largest diagonal entry of the
/// Cholesky factor (≈ 1/cond(J_w)) the normal equations would lose more
/// than ~8 digits, and the QR path is used.
const MIN_PIVOT_RATIO: f64 = 1e-4;

impl<'w, 'a, P: Problem> Compressed<'w, 'a, P> {
    fn new(w: &'w Weighted<'a, P>, x: &DVector<f64>) -> Self {
        let mut c = Compressed { w, x: x.clone(), at: None };
        c.compute();
        c
    }

    fn compute(&mut self) {
        let r = self.w.residuals(&self.x);
        if r.iter().any(|v| !v.is_finite()) {
            self.at = None;
            return;
        }
        let j = self.w.jacobian(&self.x);
        if j.iter().any(|v| !v.is_finite()) {
            self.at = None;
            return;
        }
        let rr = r.norm_squared();
        let chol = j.tr_mul(&j).cholesky().filter(|c| {
            let d = c.l_dirty().diagonal();
            d.min() > MIN_PIVOT_RATIO * d.max()
        });
        let (rm, z) = match chol {
            Some(c) => {
                let l = c.unpack();
                let z = l.solve_lower_triangular(&j.tr_mul(&r)).unwrap_or_else(|| DVector::zeros(self.w.p));
                (l.transpose(), z)
            }
            None => {
                let qr = j.qr();
                let mut qtr = r;
                qr.q_tr_mul(&mut qtr);
                (qr.r(), qtr.rows(0, self.w.p).into_owned())
            }
        };
        let rho = (rr - z.norm_squared()).max(0.0).sqrt();
        self.at = Some((rm, z, rho));
    }
}

impl<P: Problem> LeastSquaresProblem<f64, Dyn, Dyn> for Compressed<'_, '_, P> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.x.copy_from(x);
        self.compute();
    }

    fn params(&self) -> DVector<f64> {
        self.x.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        let p = self.w.p;
        Some(match &self.at {
            // A non-finite point: an infinite norm, so MINPACK shrinks the step.
            None => DVector::from_element(p + 1, f64::INFINITY),
            Some((_, z, rho)) => DVector::from_fn(p + 1, |i, _| if i < p { z[i] } else { *rho }),
        })
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        let (rm, _, _) = self.at.as_ref()?;
        let p = self.w.p;
        Some(DMatrix::from_fn(p + 1, p, |i, k| if i < p { rm[(i, k)] } else { 0.0 }))
    }
}

/// One LM run of the crate from `start` with initial step-bound `factor`.
pub(crate) fn run_lm<P: Problem>(
    w: &Weighted<'_, P>,
    start: &DVector<f64>,
    factor: f64,
    opts: &FitOptions,
) -> (DVector<f64>, TerminationReason) {
    let patience = match opts.max_evaluations {
        Some(m) => m.div_ceil(w.p + 1).max(1),
        None => 100,
    };
    let lm = LevenbergMarquardt::new()
        .with_ftol(opts.ftol)
        .with_xtol(opts.xtol)
        .with_gtol(opts.gtol)
        .with_stepbound(factor)
        .with_patience(patience);
    if opts.compress {
        let (adapter, report) = lm.minimize(Compressed::new(w, start));
        return (adapter.x, report.termination);
    }
    let (adapter, report) = lm.minimize(Adapter { w, x: start.clone() });
    (adapter.x, report.termination)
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
    let cutoff = f64::EPSILON * (n.max(p) as f64) * s_max;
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

fn describe(reason: &TerminationReason) -> String {
    match reason {
        TerminationReason::User(s) => format!("evaluation of the {s} failed"),
        TerminationReason::Numerical(s) => format!("non-finite {s}"),
        TerminationReason::ResidualsZero => "residuals are zero".to_string(),
        TerminationReason::Orthogonal => "gtol: residuals orthogonal to the Jacobian".to_string(),
        TerminationReason::Converged { ftol, xtol } => match (ftol, xtol) {
            (true, true) => "ftol and xtol".to_string(),
            (true, false) => "ftol: relative reduction of χ² below tolerance".to_string(),
            _ => "xtol: relative step below tolerance".to_string(),
        },
        TerminationReason::NoImprovementPossible(s) => format!("{s} at machine precision"),
        TerminationReason::LostPatience => "evaluation limit reached".to_string(),
        TerminationReason::NoParameters => "no parameters".to_string(),
        TerminationReason::NoResiduals => "no residuals".to_string(),
        TerminationReason::WrongDimensions(s) => format!("wrong dimensions of the {s}"),
    }
}

/// Validate the inputs of a fit; returns (n_params, start vector).
pub(crate) fn validate<P: Problem>(problem: &P, p0: &[f64], opts: &FitOptions) -> Result<usize, FitError> {
    let what = "fit".to_string();
    let p = problem.param_names().len();
    let n = problem.n_points();
    if p == 0 {
        return Err(FitError::Invalid { what, message: "the problem has no parameters".into() });
    }
    if p0.len() != p {
        return Err(FitError::StartLength { what, found: p0.len(), expected: p });
    }
    if n <= p {
        return Err(FitError::TooFewPoints { what, n_points: n, n_params: p });
    }
    if let Some(i) = p0.iter().position(|v| !v.is_finite()) {
        return Err(FitError::NonFinite { what, item: "start value".into(), index: i });
    }
    if let Some(w) = problem.weights() {
        if w.len() != n {
            return Err(FitError::Invalid { what, message: format!("{} weights for {n} points", w.len()) });
        }
        if let Some(i) = w.iter().position(|v| !v.is_finite() || *v <= 0.0) {
            return Err(FitError::NonFinite { what, item: "weight (need finite, > 0)".into(), index: i });
        }
    }
    if let Some(l) = problem.whitening()
        && l.n_points() != n
    {
        return Err(FitError::Invalid {
            what,
            message: format!("whitening of {} points for {n} points", l.n_points()),
        });
    }
    for (name, t) in [("ftol", opts.ftol), ("xtol", opts.xtol), ("gtol", opts.gtol)] {
        if !(t.is_finite() && t >= 0.0) {
            return Err(FitError::Invalid { what, message: format!("{name} = {t}; need a finite value ≥ 0") });
        }
    }
    if !(opts.stationarity_tol.is_finite() && opts.stationarity_tol > 0.0) {
        return Err(FitError::Invalid {
            what,
            message: format!("stationarity_tol = {}; need a finite value > 0", opts.stationarity_tol),
        });
    }
    if !(opts.confidence_level > 0.0 && opts.confidence_level < 1.0) {
        return Err(FitError::Invalid {
            what,
            message: format!("confidence level {}; need 0 < level < 1", opts.confidence_level),
        });
    }
    if opts.max_evaluations == Some(0) {
        return Err(FitError::Invalid { what, message: "max_evaluations = 0".into() });
    }
    Ok(p)
}

/// Outcome of the checked LM runs (before statistics).
pub(crate) struct Solved {
    pub(crate) point: PointAnalysis,
    pub(crate) termination: Termination,
}

/// Run LM with the termination checks and the restart strategy of the module
/// docs. `Err` only when no run produced a finite end point.
pub(crate) fn solve<P: Problem>(w: &Weighted<'_, P>, p0: &DVector<f64>, opts: &FitOptions) -> Result<Solved, String> {
    let mut best: Option<(PointAnalysis, String)> = None;
    let mut start = p0.clone();
    let mut factor = DEFAULT_STEPBOUND;
    let mut next_factor = DEFAULT_STEPBOUND;
    let mut perturbation = 0usize;
    let mut last_error = String::new();
    let mut history: Vec<String> = Vec::new();
    for attempt in 0..=opts.max_restarts {
        let (x, reason) = run_lm(w, &start, factor, opts);
        let crate_says = describe(&reason);
        let usage = matches!(
            reason,
            TerminationReason::NoParameters | TerminationReason::NoResiduals | TerminationReason::WrongDimensions(_)
        );
        if usage {
            return Err(format!("the problem is malformed: {crate_says}"));
        }
        let continue_from_end;
        match analyse(w, &x) {
            Ok(a) => {
                let stationary = a.is_stationary(opts);
                let full_rank = a.rank == w.p;
                let out_of_patience = reason == TerminationReason::LostPatience;
                if stationary && full_rank && (!out_of_patience || attempt == opts.max_restarts) {
                    let mut reason = format!(
                        "{crate_says}; stationary (Gauss–Newton step {:.2e} standard errors, {:.2e} relative), full rank",
                        a.stationarity, a.relative_step
                    );
                    if !history.is_empty() {
                        reason.push_str(&format!("; restarted after: {}", history.join(" | ")));
                    }
                    return Ok(Solved { point: a, termination: Termination::Converged { reason, restarts: attempt } });
                }
                let why = if stationary && full_rank {
                    "evaluation limit reached at a stationary point: continued to polish".to_string()
                } else if !full_rank {
                    format!("rank {} < {} at the end point (LM: {crate_says})", a.rank, w.p)
                } else {
                    format!(
                        "not stationary: Gauss–Newton step {:.2e} standard errors > {:.1e} (LM: {crate_says})",
                        a.stationarity, opts.stationarity_tol
                    )
                };
                continue_from_end = full_rank;
                history.push(why.clone());
                let better = match &best {
                    None => true,
                    Some((b, _)) => a.chi2 < b.chi2,
                };
                if better {
                    best = Some((a, why));
                }
            }
            Err(e) => {
                last_error = format!("{e} (LM: {crate_says})");
                history.push(last_error.clone());
                continue_from_end = false;
            }
        }
        // Choose the next start (module docs, "Restart strategy").
        if continue_from_end {
            start = x;
            factor = DEFAULT_STEPBOUND;
        } else {
            next_factor /= 100.0;
            if next_factor >= MIN_STEPBOUND {
                start = p0.clone();
                factor = next_factor;
            } else {
                perturbation += 1;
                let m = perturbation as f64;
                start = p0.clone();
                for (jdx, v) in start.iter_mut().enumerate() {
                    let sign = if (jdx + perturbation).is_multiple_of(2) { 1.0 } else { -1.0 };
                    *v *= 1.0 + sign * 0.1 * m;
                }
                factor = DEFAULT_STEPBOUND;
            }
        }
    }
    let restarts = opts.max_restarts;
    match best {
        Some((a, why)) => {
            let stationary = a.is_stationary(opts);
            let termination = if a.rank < w.p && stationary {
                Termination::RankDeficient { rank: a.rank, n_params: w.p }
            } else {
                Termination::Failed { reason: format!("after {restarts} restarts, best end point: {why}") }
            };
            Ok(Solved { point: a, termination })
        }
        None => Err(format!("after {restarts} restarts no finite end point: {last_error}")),
    }
}

/// Fit `problem` from the start `p0`: checked Levenberg–Marquardt with
/// restarts, then the statistics of the module docs.
///
/// Errors ([`FitError`]) are inputs that cannot be fitted: wrong start
/// length, fewer points than parameters, non-finite start, weights or
/// start residuals, invalid options. A fit that runs but does not converge
/// is not an error: it returns a report whose [`Termination`] says so.
pub fn fit<P: Problem>(problem: &P, p0: &[f64], opts: &FitOptions) -> Result<FitReport, FitError> {
    let p = validate(problem, p0, opts)?;
    let n = problem.n_points();
    let w = Weighted::new(problem, p);
    let x0 = DVector::from_column_slice(p0);
    let r0 = w.residuals(&x0);
    if let Some(i) = r0.iter().position(|v| !v.is_finite()) {
        return Err(FitError::NonFinite { what: "fit".into(), item: "residual at the start".into(), index: i });
    }
    let j0 = w.jacobian(&x0);
    if let Some(k) = j0.iter().position(|v| !v.is_finite()) {
        return Err(FitError::NonFinite {
            what: "fit".into(),
            item: format!("Jacobian entry (row {}, column {}) at the start", k % n, k / n),
            index: k % n,
        });
    }
    let solved = match solve(&w, &x0, opts) {
        Ok(s) => s,
        Err(reason) => {
            // No usable end point: report the start, flagged as failed.
            let point = analyse(&w, &x0).map_err(|e| FitError::Invalid { what: "fit".into(), message: e })?;
            Solved { point, termination: Termination::Failed { reason } }
        }
    };
    let mut report = statistics(problem, &solved.point, opts, solved.termination);
    // Profiles around a point that is not a converged optimum would be
    // meaningless: they are computed for converged fits only.
    if opts.profile_intervals && report.termination.is_converged() {
        report.profile_interval = Some(super::profile::profile_intervals(problem, &report, opts));
    }
    report.evaluations = w.nfev.get();
    report.jacobian_evaluations = w.njev.get();
    Ok(report)
}

/// χ², covariance, standard errors, correlation and t-intervals at a point.
pub(crate) fn statistics<P: Problem>(
    problem: &P,
    a: &PointAnalysis,
    opts: &FitOptions,
    termination: Termination,
) -> FitReport {
    let names = problem.param_names();
    let n = problem.n_points();
    let p = names.len();
    let dof = n - p;
    let chi2 = a.chi2;
    let reduced_chi2 = chi2 / dof as f64;
    let scale = match opts.sigma_mode {
        SigmaMode::ScaleByReducedChi2 => reduced_chi2,
        SigmaMode::Absolute => 1.0,
    };
    // Unscaled covariance V_k diag(1/s²) V_kᵀ and the undetermined parameters.
    let mut cov_u = DMatrix::<f64>::zeros(p, p);
    let mut undetermined = vec![false; p];
    let null_tol = f64::EPSILON.sqrt();
    for (l, &sl) in a.s.iter().enumerate() {
        let vl = a.v.column(l);
        if sl > a.cutoff {
            cov_u += (vl * vl.transpose()) / (sl * sl);
        } else {
            for (j, u) in undetermined.iter_mut().enumerate() {
                if vl[j].abs() > null_tol {
                    *u = true;
                }
            }
        }
    }
    let mut covariance = vec![vec![0.0; p]; p];
    let mut correlation = vec![vec![0.0; p]; p];
    for i in 0..p {
        for j in 0..p {
            if undetermined[i] || undetermined[j] {
                covariance[i][j] = f64::NAN;
                correlation[i][j] = f64::NAN;
            } else {
                covariance[i][j] = scale * cov_u[(i, j)];
                correlation[i][j] = if i == j { 1.0 } else { cov_u[(i, j)] / (cov_u[(i, i)] * cov_u[(j, j)]).sqrt() };
            }
        }
    }
    let stderr: Vec<Option<f64>> =
        (0..p).map(|i| if undetermined[i] { None } else { Some(covariance[i][i].max(0.0).sqrt()) }).collect();
    let t_crit = StudentsT::new(0.0, 1.0, dof as f64)
        .map(|t| t.inverse_cdf(0.5 * (1.0 + opts.confidence_level)))
        .unwrap_or(f64::NAN);
    let params: Vec<f64> = a.x.iter().copied().collect();
    let t_interval =
        params.iter().zip(&stderr).map(|(&v, se)| se.map(|se| (v - t_crit * se, v + t_crit * se))).collect();
    let nf = n as f64;
    let ln_term = nf * (chi2 / nf).ln();
    FitReport {
        names,
        params,
        stderr,
        covariance,
        correlation,
        confidence_level: opts.confidence_level,
        t_interval,
        profile_interval: None,
        n_points: n,
        dof,
        chi2,
        reduced_chi2,
        aic: ln_term + 2.0 * p as f64,
        bic: ln_term + nf.ln() * p as f64,
        evaluations: 0,
        jacobian_evaluations: 0,
        rank: a.rank,
        condition_number: a.condition_number,
        stationarity: a.stationarity,
        sigma_mode: opts.sigma_mode,
        termination,
    }
}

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

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;
    use crate::fit::FitError;

    /// y = a + b·x, optionally weighted; linear, so every quantity has a closed form.
    struct Line {
        x: Vec<f64>,
        y: Vec<f64>,
        w: Option<DVector<f64>>,
    }

    impl Problem for Line {
        fn param_names(&self) -> Vec<String> {
            vec!["a".into(), "b".into()]
        }
        fn n_points(&self) -> usize {
            self.x.len()
        }
        fn residuals(&self, p: &DVector<f64>, out: &mut DVector<f64>) {
            for i in 0..self.x.len() {
                out[i] = p[0] + p[1] * self.x[i] - self.y[i];
            }
        }
        fn jacobian(&self, _p: &DVector<f64>, out: &mut DMatrix<f64>) {
            for i in 0..self.x.len() {
                out[(i, 0)] = 1.0;
                out[(i, 1)] = self.x[i];
            }
        }
        fn weights(&self) -> Option<&DVector<f64>> {
            self.w.as_ref()
        }
    }

    /// Fixed pseudo-noise (sum ≠ 0, not orthogonal to x).
    const NOISE: [f64; 12] = [0.31, -0.52, 0.12, 0.77, -0.24, -0.91, 0.45, 0.05, -0.38, 0.66, -0.13, 0.29];

    fn line(weighted: bool) -> Line {
        let x: Vec<f64> = (0..12).map(|i| 0.5 * i as f64 - 1.0).collect();
        let y = x.iter().zip(NOISE).map(|(x, e)| 1.5 - 0.7 * x + e).collect();
        let w = weighted.then(|| DVector::from_iterator(12, (0..12).map(|i| 1.0 / (0.2 + 0.1 * i as f64))));
        Line { x, y, w }
    }

    /// Closed-form weighted least squares: params, (XᵀWX)⁻¹ and χ².
    fn closed_form(l: &Line) -> ([f64; 2], [[f64; 2]; 2], f64) {
        let (mut s, mut sx, mut sxx, mut sy, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for i in 0..l.x.len() {
            let w2 = l.w.as_ref().map_or(1.0, |w| w[i] * w[i]);
            s += w2;
            sx += w2 * l.x[i];
            sxx += w2 * l.x[i] * l.x[i];
            sy += w2 * l.y[i];
            sxy += w2 * l.x[i] * l.y[i];
        }
        let det = s * sxx - sx * sx;
        let b = (s * sxy - sx * sy) / det;
        let a = (sxx * sy - sx * sxy) / det;
        let cov = [[sxx / det, -sx / det], [-sx / det, s / det]];
        let chi2 = (0..l.x.len())
            .map(|i| {
                let w2 = l.w.as_ref().map_or(1.0, |w| w[i] * w[i]);
                w2 * (a + b * l.x[i] - l.y[i]).powi(2)
            })
            .sum();
        ([a, b], cov, chi2)
    }

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    #[test]
    fn straight_line_matches_closed_form_in_both_sigma_modes() {
        for weighted in [false, true] {
            let l = line(weighted);
            let (p, cov, chi2) = closed_form(&l);
            let n = l.x.len();
            for mode in [SigmaMode::ScaleByReducedChi2, SigmaMode::Absolute] {
                let opts = FitOptions::default().with_sigma_mode(mode);
                let r = fit(&l, &[0.0, 0.0], &opts).unwrap();
                assert!(r.termination.is_converged(), "{:?}", r.termination);
                assert_eq!((r.n_points, r.dof, r.rank), (n, n - 2, 2));
                assert!(rel(r.params[0], p[0]) < 1e-12 && rel(r.params[1], p[1]) < 1e-12);
                assert!(rel(r.chi2, chi2) < 1e-12);
                assert!(rel(r.reduced_chi2, chi2 / (n - 2) as f64) < 1e-12);
                let scale = if mode == SigmaMode::Absolute { 1.0 } else { chi2 / (n - 2) as f64 };
                for i in 0..2 {
                    for j in 0..2 {
                        assert!(rel(r.covariance[i][j], scale * cov[i][j]) < 1e-10, "{mode:?} cov {i}{j}");
                    }
                    let se = r.stderr[i].unwrap();
                    assert!(rel(se, (scale * cov[i][i]).sqrt()) < 1e-10);
                    // Student-t with n − 2 = 10 dof at 95 %: t = 2.228138851986274.
                    let (lo, hi) = r.t_interval[i].unwrap();
                    assert!(rel(hi - r.params[i], 2.228138851986274 * se) < 1e-9);
                    assert!(rel(r.params[i] - lo, 2.228138851986274 * se) < 1e-9);
                }
                let rho = cov[0][1] / (cov[0][0] * cov[1][1]).sqrt();
                assert!(rel(r.correlation[0][1], rho) < 1e-10);
                assert_eq!(r.correlation[0][0], 1.0);
                let nf = n as f64;
                assert!(rel(r.aic, nf * (chi2 / nf).ln() + 4.0) < 1e-10);
                assert!(rel(r.bic, nf * (chi2 / nf).ln() + 2.0 * nf.ln()) < 1e-10);
                assert!(r.evaluations >= 2 && r.condition_number >= 1.0);
            }
        }
    }

    #[test]
    fn exact_fit_reports_zero_scaled_errors_and_weight_errors_in_absolute_mode() {
        let x: Vec<f64> = (0..6).map(|i| i as f64).collect();
        let y = x.iter().map(|x| 2.0 + 0.5 * x).collect();
        let mut l = Line { x, y, w: None };
        let r = fit(&l, &[0.0, 0.0], &FitOptions::default()).unwrap();
        assert!(r.termination.is_converged(), "{:?}", r.termination);
        assert!((r.params[0] - 2.0).abs() < 1e-14 && (r.params[1] - 0.5).abs() < 1e-14);
        assert!(r.chi2 < 1e-28);
        // Scaled by χ²/(n−p) ≈ 0: the errors vanish (to rounding).
        assert!(r.stderr.iter().all(|s| s.unwrap() < 1e-13));
        l.w = Some(DVector::from_element(6, 10.0));
        let (_, cov, _) = closed_form(&l);
        let r = fit(&l, &[0.0, 0.0], &FitOptions::default().with_sigma_mode(SigmaMode::Absolute)).unwrap();
        assert!(r.termination.is_converged());
        assert!(rel(r.stderr[1].unwrap(), cov[1][1].sqrt()) < 1e-10);
    }

    /// y = (a + b)·x + c: a and b are not separately determined.
    struct Duplicate(Line);
    impl Problem for Duplicate {
        fn param_names(&self) -> Vec<String> {
            vec!["a".into(), "b".into(), "c".into()]
        }
        fn n_points(&self) -> usize {
            self.0.x.len()
        }
        fn residuals(&self, p: &DVector<f64>, out: &mut DVector<f64>) {
            for i in 0..self.0.x.len() {
                out[i] = (p[0] + p[1]) * self.0.x[i] + p[2] - self.0.y[i];
            }
        }
        fn jacobian(&self, _p: &DVector<f64>, out: &mut DMatrix<f64>) {
            for i in 0..self.0.x.len() {
                out[(i, 0)] = self.0.x[i];
                out[(i, 1)] = self.0.x[i];
                out[(i, 2)] = 1.0;
            }
        }
    }

    #[test]
    fn duplicate_parameter_is_rank_deficient_with_undetermined_errors() {
        let d = Duplicate(line(false));
        assert!(check_jacobian(&d, &[0.3, 0.4, 1.0]) < 1e-8);
        let r = fit(&d, &[0.0, 0.0, 0.0], &FitOptions::default()).unwrap();
        assert_eq!(r.termination, Termination::RankDeficient { rank: 2, n_params: 3 });
        assert!(!r.termination.is_converged());
        assert_eq!(r.rank, 2);
        assert!(r.stderr[0].is_none() && r.stderr[1].is_none() && r.t_interval[0].is_none());
        assert!(r.covariance[0][1].is_nan() && r.correlation[0][2].is_nan());
        // The combination a + b and the intercept c are the straight-line fit.
        let (p, cov, chi2) = closed_form(&line(false));
        assert!(rel(r.params[0] + r.params[1], p[1]) < 1e-10 && rel(r.params[2], p[0]) < 1e-10);
        assert!(rel(r.stderr[2].unwrap(), (chi2 / 9.0 * cov[0][0]).sqrt()) < 1e-8);
        assert!(r.condition_number > 1e12);
    }

    #[test]
    fn bad_inputs_give_clear_errors() {
        let l = Line { x: vec![1.0, 2.0], y: vec![1.0, 2.0], w: None };
        let e = fit(&l, &[0.0, 0.0], &FitOptions::default()).unwrap_err();
        assert_eq!(e, FitError::TooFewPoints { what: "fit".into(), n_points: 2, n_params: 2 });
        let l = line(false);
        let e = fit(&l, &[0.0], &FitOptions::default()).unwrap_err();
        assert!(matches!(e, FitError::StartLength { found: 1, expected: 2, .. }));
        let e = fit(&l, &[0.0, f64::NAN], &FitOptions::default()).unwrap_err();
        assert!(matches!(e, FitError::NonFinite { index: 1, .. }), "{e}");
        let mut l = line(false);
        l.y[4] = f64::NAN;
        let e = fit(&l, &[0.0, 0.0], &FitOptions::default()).unwrap_err();
        assert!(matches!(e, FitError::NonFinite { index: 4, ref item, .. } if item.contains("residual")), "{e}");
        let mut l = line(false);
        l.w = Some(DVector::from_element(12, 0.0));
        assert!(matches!(fit(&l, &[0.0, 0.0], &FitOptions::default()), Err(FitError::NonFinite { index: 0, .. })));
        let l = line(false);
        let bad = FitOptions::default().with_confidence_level(1.0);
        assert!(matches!(fit(&l, &[0.0, 0.0], &bad), Err(FitError::Invalid { .. })));
        let bad = FitOptions::default().with_tolerances(-1.0, 1e-10, 1e-10);
        assert!(matches!(fit(&l, &[0.0, 0.0], &bad), Err(FitError::Invalid { .. })));
    }

    /// A model that is NaN everywhere except at its start: no step can succeed.
    struct NanAway(Line);
    impl Problem for NanAway {
        fn param_names(&self) -> Vec<String> {
            self.0.param_names()
        }
        fn n_points(&self) -> usize {
            self.0.n_points()
        }
        fn residuals(&self, p: &DVector<f64>, out: &mut DVector<f64>) {
            self.0.residuals(p, out);
            if p[0] != 0.0 || p[1] != 0.0 {
                out.fill(f64::NAN);
            }
        }
        fn jacobian(&self, p: &DVector<f64>, out: &mut DMatrix<f64>) {
            self.0.jacobian(p, out);
        }
    }

    #[test]
    fn nan_residuals_during_the_fit_give_failed_not_panic() {
        let r = fit(&NanAway(line(false)), &[0.0, 0.0], &FitOptions::default()).unwrap();
        assert!(matches!(r.termination, Termination::Failed { .. }), "{:?}", r.termination);
        assert!(r.chi2.is_finite());
    }

    #[test]
    fn check_jacobian_flags_a_wrong_derivative() {
        struct Wrong(Line);
        impl Problem for Wrong {
            fn param_names(&self) -> Vec<String> {
                self.0.param_names()
            }
            fn n_points(&self) -> usize {
                self.0.n_points()
            }
            fn residuals(&self, p: &DVector<f64>, out: &mut DVector<f64>) {
                self.0.residuals(p, out);
            }
            fn jacobian(&self, p: &DVector<f64>, out: &mut DMatrix<f64>) {
                self.0.jacobian(p, out);
                out[(3, 1)] *= 1.01;
            }
        }
        let l = line(false);
        assert!(check_jacobian(&l, &[1.0, 2.0]) < 1e-9);
        let e = check_jacobian(&Wrong(line(false)), &[1.0, 2.0]);
        assert!(e > 1e-3 && e < 0.1, "{e}");
        assert_eq!(check_jacobian(&l, &[1.0]), f64::INFINITY);
    }

    /// y = a·e^(−b·x): a nonlinear model for the coverage of the error bars.
    struct Decay {
        x: Vec<f64>,
        y: Vec<f64>,
        w: Option<DVector<f64>>,
    }
    impl Problem for Decay {
        fn param_names(&self) -> Vec<String> {
            vec!["a".into(), "b".into()]
        }
        fn n_points(&self) -> usize {
            self.x.len()
        }
        fn residuals(&self, p: &DVector<f64>, out: &mut DVector<f64>) {
            for i in 0..self.x.len() {
                out[i] = p[0] * (-p[1] * self.x[i]).exp() - self.y[i];
            }
        }
        fn jacobian(&self, p: &DVector<f64>, out: &mut DMatrix<f64>) {
            for i in 0..self.x.len() {
                let e = (-p[1] * self.x[i]).exp();
                out[(i, 0)] = e;
                out[(i, 1)] = -p[0] * self.x[i] * e;
            }
        }
        fn weights(&self) -> Option<&DVector<f64>> {
            self.w.as_ref()
        }
    }

    #[test]
    fn error_bars_cover_the_truth_at_their_nominal_rate() {
        use rand::{RngExt, SeedableRng};
        use rand_chacha::ChaCha8Rng;
        use rand_distr::StandardNormal;
        let truth = [5.0, 0.7];
        let sigma = 0.2;
        let x: Vec<f64> = (0..20).map(|i| 0.2 * i as f64).collect();
        let seeds = 1000;
        // [1σ absolute, 95 % t (scaled), 1σ scaled] hits per parameter; profile 95 % on the first 200 seeds.
        let mut hits = [[0usize; 2]; 3];
        let mut profile_hits = [0usize; 2];
        let profile_seeds = 200;
        for seed in 0..seeds {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let y = x
                .iter()
                .map(|x| {
                    let e: f64 = rng.sample(StandardNormal);
                    truth[0] * (-truth[1] * x).exp() + sigma * e
                })
                .collect();
            let mut d = Decay { x: x.clone(), y, w: Some(DVector::from_element(20, 1.0 / sigma)) };
            let abs = fit(&d, &[1.0, 1.0], &FitOptions::default().with_sigma_mode(SigmaMode::Absolute)).unwrap();
            d.w = None;
            let opts = FitOptions::default().with_profile_intervals(seed < profile_seeds);
            let scaled = fit(&d, &[1.0, 1.0], &opts).unwrap();
            assert!(abs.termination.is_converged() && scaled.termination.is_converged());
            for k in 0..2 {
                hits[0][k] += usize::from((abs.params[k] - truth[k]).abs() <= abs.stderr[k].unwrap());
                let (lo, hi) = scaled.t_interval[k].unwrap();
                hits[1][k] += usize::from(lo <= truth[k] && truth[k] <= hi);
                hits[2][k] += usize::from((scaled.params[k] - truth[k]).abs() <= scaled.stderr[k].unwrap());
                if let Some(prof) = &scaled.profile_interval {
                    let (lo, hi) = (prof[k].0.unwrap(), prof[k].1.unwrap());
                    profile_hits[k] += usize::from(lo <= truth[k] && truth[k] <= hi);
                }
            }
        }
        // Expected rates: Φ(1) − Φ(−1) = 0.6827 with known σ; 0.95 for the
        // t-interval; P(|T₁₈| ≤ 1) = 0.6695 with the reduced-χ² scaling.
        // Binomial sd over 1000 seeds ≤ 1.5 %: windows are ≈ 2.7 sd.
        let t18 = StudentsT::new(0.0, 1.0, 18.0).unwrap();
        let p_t1 = t18.cdf(1.0) - t18.cdf(-1.0);
        println!("coverage hits per parameter (of {seeds}): {hits:?}; profile (of {profile_seeds}): {profile_hits:?}");
        for k in 0..2 {
            let f = |h: usize| h as f64 / seeds as f64;
            assert!((f(hits[0][k]) - 0.6827).abs() < 0.04, "1σ absolute coverage {k}: {}", f(hits[0][k]));
            assert!((f(hits[1][k]) - 0.95).abs() < 0.02, "95 % t coverage {k}: {}", f(hits[1][k]));
            assert!((f(hits[2][k]) - p_t1).abs() < 0.04, "1σ scaled coverage {k}: {}", f(hits[2][k]));
            let fp = profile_hits[k] as f64 / profile_seeds as f64;
            assert!((fp - 0.95).abs() < 0.04, "95 % profile coverage {k}: {fp}");
        }
    }

    fn decay_data() -> Decay {
        let x: Vec<f64> = (0..20).map(|i| 0.2 * i as f64).collect();
        let y = x.iter().zip(NOISE.iter().cycle()).map(|(x, e)| 5.0 * (-0.7 * x).exp() + 0.05 * e).collect();
        Decay { x, y, w: None }
    }

    #[test]
    fn evaluation_limit_is_failed_without_restarts_and_continued_with_them() {
        let d = decay_data();
        let reference = fit(&d, &[1.0, 3.0], &FitOptions::default()).unwrap();
        assert!(reference.termination.is_converged());
        // Three evaluations cannot reach the optimum from (1, 3): never "converged".
        let short = FitOptions::default().with_max_evaluations(3).with_max_restarts(0);
        let r = fit(&d, &[1.0, 3.0], &short).unwrap();
        assert!(matches!(r.termination, Termination::Failed { .. }), "{:?}", r.termination);
        assert!(r.stationarity > 1e-4);
        // Continuing from each end point (restart rule 1) gets there.
        let continued = FitOptions::default().with_max_evaluations(3).with_max_restarts(60);
        let r = fit(&d, &[1.0, 3.0], &continued).unwrap();
        let Termination::Converged { restarts, .. } = r.termination else { panic!("{:?}", r.termination) };
        assert!(restarts > 0);
        for k in 0..2 {
            assert!((r.params[k] - reference.params[k]).abs() < 1e-6 * reference.stderr[k].unwrap());
        }
    }
}
