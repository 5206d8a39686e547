//! The solver: a wrapper around the MINPACK Levenberg–Marquardt port of the
//! `levenberg-marquardt` crate that adds weights, a checked termination and a
//! restart strategy. It finds the end point; what the end point means (the
//! covariance, intervals, information criteria) is [`super::inference`], and
//! [`super::lm::fit`] composes the two.
//!
//! * `weighted`: the weighted (and whitened) problem and the crate's view of it;
//! * `compressed`: the equivalent (p + 1) × p problem handed to MINPACK with
//!   [`FitOptions::compress`](super::FitOptions::compress);
//! * `analysis`: the termination checks at an end point (rank, stationarity);
//! * `solve`: input validation, the LM runs and the restart strategy;
//! * [`jacobian_check`]: the analytic Jacobian against numerical differences.
//!
//! # Weighted problem
//!
//! With the unweighted residuals r_i(p) = f(x_i; p) − y_i of [`Problem`](super::Problem) and
//! the weights w_i = 1/σ_i, the engine minimises
//!
//! ```text
//! χ²(p) = Σ_i (w_i·r_i(p))² = ‖r_w‖²,   J_w = diag(w)·∂r/∂p.
//! ```
//!
//! With correlated errors ([`Problem::whitening`](super::Problem::whitening), correlation matrix
//! R = L·Lᵀ) r_w = L⁻¹·diag(w)·r and J_w = L⁻¹·diag(w)·∂r/∂p, so that
//! χ² = zᵀR⁻¹z (generalised least squares); everything below holds as
//! written for the whitened r_w and J_w.
//!
//! # Compressed problem
//!
//! With [`FitOptions::compress`](super::FitOptions::compress) the crate is not given the n × p weighted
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
//!   passes when d ≤ [`FitOptions::stationarity_tol`](super::FitOptions::stationarity_tol) (default 1e-4), or
//!   when the step δ = −V_k·S_k⁻¹·U_kᵀ·r_w is below working precision
//!   relative to the parameters, ‖D·δ‖ ≤ 1e-10·‖D·p‖ with MINPACK's scaling
//!   D = diag(‖column j of J_w‖). The second form covers exact and
//!   near-exact fits, where χ² is rounding noise and d measures nothing;
//!   χ² = 0 is stationary by definition. The first form is the scale-free
//!   version of "‖Jᵀr‖ small relative to ‖J‖‖r‖": the cosine between r_w and
//!   the range of J_w is sqrt(Δχ²_GN/χ²) = d/sqrt(n − p).
//!
//! A run is accepted ([`Termination::Converged`](super::Termination::Converged)) only when its end point is
//! finite, stationary and of full rank, whatever the crate reported (its
//! reason is quoted in the report).
//!
//! # Restart strategy
//!
//! When a run fails the checks the engine restarts, up to
//! [`FitOptions::max_restarts`](super::FitOptions::max_restarts) times, deterministically:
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
//! [`Termination::RankDeficient`](super::Termination::RankDeficient) (stationary but rank-deficient) or
//! [`Termination::Failed`](super::Termination::Failed) (with the reason), never as converged.
//!

pub(crate) mod analysis;
pub(crate) mod compressed;
pub mod jacobian_check;
pub(crate) mod solve;
pub(crate) mod weighted;

pub use jacobian_check::check_jacobian;
