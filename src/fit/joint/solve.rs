//! Levenberg–Marquardt on the arrow-shaped joint problem at fixed τ.
//!
//! The unknowns are the latent regressors ξ of every pulse (4 each) and the
//! globals g (the 12 b's, the 12 u = 1/σ², the frame a, d). A chain's
//! residuals depend on its own ξ and on g only, so the damped normal
//! equations are arrow-shaped: per chain a block A (4K × 4K, dense: the chain
//! noise is correlated between neighbours), a border B (4K × 28) and the
//! chain's share C of the globals' block. Each chain's ξ is eliminated by the
//! Schur complement S = Σ (C − Bᵀ A⁻¹ B), chains in parallel (rayon), without
//! forming A: through the chain's block-tridiagonal augmented system
//! ([`super::kkt`], O(K) where a Cholesky of A is O(K³)). The ~28 × 28
//! reduced system is solved densely (Jacobi-scaled Cholesky, nalgebra), and
//! each chain's ξ step follows by back-substitution. The frame's Gaussian
//! prior adds its precision to S.
//!
//! **Bounds.** u ≥ 0: a step that would take a u below zero puts it on the
//! bound (u = 0, undamped) and the step is re-solved without it; at
//! convergence a u on the bound is released when the χ² gradient points
//! into u > 0. A width in a direction the data do not determine (a field
//! made to vanish by u → ∞) is held undamped and the fit restarted from the
//! start values (at most four such widths).
//!
//! **Latent regressors.** At each step of the globals every chain's ξ is
//! brought to its optimum for the new globals by its own LM (the profile χ²
//! is what the outer LM compares), so that a chain with pulses near θ = 0,
//! where the model is strongly non-linear in ξ, damps only itself.
//!
//! **Result.** The covariance of the free globals is S⁻¹ at the optimum
//! (undamped), with the ξ integrated out; the log-determinants of V, of the
//! A blocks and of S make up the Laplace marginal likelihood of [`super::tau`].

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use super::JointError;
use super::data::{Chain, JointData};
use super::kkt::{ChainKkt, LatentJacobian};
use super::linalg::{BlockCholesky, block};
use super::model::{Eval, FRAME0, N_B, N_FRAME, N_GLOBAL, N_LATENT, eval, global_name};
use crate::pulses::N_JOINT;

/// The estimate at one point: globals and every chain's latent regressors.
#[derive(Debug, Clone, PartialEq)]
pub struct State {
    pub g: Vec<f64>,
    pub xi: Vec<Vec<[f64; N_LATENT]>>,
    /// Widths held on the bound u = 0.
    pub at_bound: Vec<bool>,
}

impl State {
    /// ξ at the measured geometry, g as given.
    pub fn start(data: &JointData, g: Vec<f64>) -> Self {
        let xi =
            data.chains.iter().map(|c| c.pulses.iter().map(|p| std::array::from_fn(|q| p.m[q])).collect()).collect();
        let at_bound = (0..N_GLOBAL).map(|i| (N_B..FRAME0).contains(&i) && g[i] <= 0.0).collect();
        let g = g.iter().enumerate().map(|(i, &v)| if (N_B..FRAME0).contains(&i) { v.max(0.0) } else { v }).collect();
        State { g, xi, at_bound }
    }
}

/// What stays fixed, and the frame prior.
#[derive(Debug, Clone, PartialEq)]
pub struct Setup {
    /// Globals held at their start value (fixed by the caller, or the frame
    /// when its prior is tight).
    pub fixed: Vec<bool>,
    /// Precision of the frame's zero-mean Gaussian prior (a_x, a_y, d_x, d_y).
    pub frame_precision: [[f64; N_FRAME]; N_FRAME],
    pub max_iterations: usize,
}

/// The optimum at fixed τ.
#[derive(Debug, Clone)]
pub struct Solution {
    pub state: State,
    /// χ² of the data (whitened residuals).
    pub chi2: f64,
    /// χ² of the frame prior.
    pub prior_chi2: f64,
    /// Covariance of the globals; rows and columns of fixed ones are zero.
    pub covariance: DMatrix<f64>,
    /// Which globals were free at the optimum.
    pub free: Vec<bool>,
    /// Σ log det V over the chains.
    pub log_det_v: f64,
    /// Σ log det A over the chains (the latent regressors' Hessian /2).
    pub log_det_a: f64,
    /// log det S of the free globals.
    pub log_det_s: f64,
    pub iterations: usize,
}

impl Solution {
    /// −2 × the Laplace log marginal likelihood (constants dropped): χ² +
    /// log det V + log det H, H the Hessian of all the unknowns.
    pub fn neg2_log_marginal(&self) -> f64 {
        self.chi2 + self.prior_chi2 + self.log_det_v + self.log_det_a + self.log_det_s
    }
}

/// The chains' noise factors with the scatter τ = (τ_m, τ_L) added to the
/// lateral c_m and c_L variances.
pub fn factors(data: &JointData, tau: [f64; 2]) -> Result<Vec<BlockCholesky>, JointError> {
    data.chains
        .iter()
        .map(|c| {
            let d: Vec<_> = c
                .pulses
                .iter()
                .map(|p| {
                    let mut b = block(&p.cov);
                    for i in 0..4 {
                        b[(N_LATENT + i, N_LATENT + i)] += tau[i / 2] * tau[i / 2];
                    }
                    b
                })
                .collect();
            let e: Vec<_> = c.pulses.iter().map(|p| block(&p.cov_prev)).collect();
            BlockCholesky::new(&d, &e).ok_or_else(|| JointError::Covariance {
                source_name: data.source_name.clone(),
                row: c.pulses[0].row,
                message: format!(
                    "the noise covariance of the chain of {} pulses of flight {} is not positive definite",
                    c.pulses.len(),
                    c.flight
                ),
            })
        })
        .collect()
}

/// Residual m − prediction of one chain (8K).
pub(super) fn residual(chain: &Chain, xi: &[[f64; N_LATENT]], g: &[f64]) -> DVector<f64> {
    let mut e = DVector::zeros(N_JOINT * chain.pulses.len());
    for (j, p) in chain.pulses.iter().enumerate() {
        let ev = eval(&xi[j], g);
        for r in 0..N_JOINT {
            let fr: f64 = (0..N_FRAME).map(|q| p.frame[r][q] * g[FRAME0 + q]).sum();
            e[N_JOINT * j + r] = p.m[r] - ev.m[r] - fr;
        }
    }
    e
}

fn chain_chi2(chain: &Chain, fac: &BlockCholesky, xi: &[[f64; N_LATENT]], g: &[f64]) -> f64 {
    let e = residual(chain, xi, g);
    let mut m = DMatrix::from_column_slice(e.len(), 1, e.as_slice());
    fac.whiten(&mut m);
    m.norm_squared()
}

/// One chain's contribution to the reduced system.
struct ChainNormal {
    s: DMatrix<f64>,
    r: DVector<f64>,
    c_diag: DVector<f64>,
    ainv_b: DMatrix<f64>,
    ainv_gx: DVector<f64>,
    log_det_a: f64,
}

/// The chain's latent Jacobians and residual at (ξ, g).
fn linearise(chain: &Chain, xi: &[[f64; N_LATENT]], g: &[f64]) -> (Vec<LatentJacobian>, Vec<Eval>) {
    let evs: Vec<Eval> = xi.iter().take(chain.pulses.len()).map(|x| eval(x, g)).collect();
    let jb = evs.iter().map(|ev| LatentJacobian::from_fn(|r, q| ev.d_xi[r][q])).collect();
    (jb, evs)
}

/// The chain's share of the reduced system, its latent regressors eliminated
/// through the augmented system ([`ChainKkt`]): S = GᵀΠG and r = GᵀΠe for
/// the globals' Jacobian G, Π the projected precision. `None` where the
/// latent block is not positive definite (non-finite model values).
fn chain_normal(chain: &Chain, fac: &BlockCholesky, xi: &[[f64; N_LATENT]], g: &[f64]) -> Option<ChainNormal> {
    let k = chain.pulses.len();
    let (jb, evs) = linearise(chain, xi, g);
    let mut rest = DMatrix::zeros(N_JOINT * k, N_GLOBAL + 1);
    for (j, (p, ev)) in chain.pulses.iter().zip(&evs).enumerate() {
        for r in 0..N_JOINT {
            let row = N_JOINT * j + r;
            for c in 0..2 * N_B {
                rest[(row, c)] = ev.d_g[r][c];
            }
            let mut fr = 0.0;
            for q in 0..N_FRAME {
                rest[(row, FRAME0 + q)] = p.frame[r][q];
                fr += p.frame[r][q] * g[FRAME0 + q];
            }
            rest[(row, N_GLOBAL)] = p.m[r] - ev.m[r] - fr;
        }
    }
    let kkt = ChainKkt::new(&fac.d, &fac.e, &jb, 0.0)?;
    let (x, y) = kkt.solve(&rest);
    let n = rest.tr_mul(&x);
    let s = n.view((0, 0), (N_GLOBAL, N_GLOBAL)).clone_owned();
    let r = n.view((0, N_GLOBAL), (N_GLOBAL, 1)).column(0).clone_owned();
    // diag(GᵀV⁻¹G), the globals' damping scale.
    let mut wg = rest.columns(0, N_GLOBAL).clone_owned();
    fac.whiten(&mut wg);
    let c_diag = DVector::from_fn(N_GLOBAL, |i, _| wg.column(i).norm_squared());
    let ainv_b = y.columns(0, N_GLOBAL).clone_owned();
    let ainv_gx = y.column(N_GLOBAL).clone_owned();
    let log_det_a = kkt.log_det_pivots - fac.log_det;
    if !s.iter().all(|v| v.is_finite()) || !log_det_a.is_finite() {
        return None;
    }
    Some(ChainNormal { s, r, c_diag, ainv_b, ainv_gx, log_det_a })
}

/// Inner iterations per chain and outer iteration, at most.
const INNER_MAX: usize = 8;

/// One chain's latent regressors at their optimum for the globals `g`
/// (Levenberg–Marquardt on ξ alone, with the chain's own damping, each step
/// from the augmented system [`ChainKkt`]); returns the chain's χ².
fn inner(chain: &Chain, fac: &BlockCholesky, xi: &mut [[f64; N_LATENT]], g: &[f64]) -> f64 {
    let k = chain.pulses.len();
    let mut cost = chain_chi2(chain, fac, xi, g);
    let mut lambda = 1e-4;
    for _ in 0..INNER_MAX {
        let (jb, evs) = linearise(chain, xi, g);
        let mut e = DMatrix::zeros(N_JOINT * k, 1);
        for (j, (p, ev)) in chain.pulses.iter().zip(&evs).enumerate() {
            for r in 0..N_JOINT {
                let fr: f64 = (0..N_FRAME).map(|q| p.frame[r][q] * g[FRAME0 + q]).sum();
                e[(N_JOINT * j + r, 0)] = p.m[r] - ev.m[r] - fr;
            }
        }
        loop {
            let Some(kkt) = ChainKkt::new(&fac.d, &fac.e, &jb, lambda) else { return cost };
            let (_, dx) = kkt.solve(&e);
            // The Gauss–Newton model's reduction of χ² along dx: χ² − |e − J·dx|²_V⁻¹.
            let mut left = e.clone();
            for (j, b) in jb.iter().enumerate() {
                let d = b * dx.fixed_view::<N_LATENT, 1>(N_LATENT * j, 0);
                for r in 0..N_JOINT {
                    left[(N_JOINT * j + r, 0)] -= d[r];
                }
            }
            fac.whiten(&mut left);
            let pred = cost - left.norm_squared();
            if pred <= 1e-12 * cost + 1e-12 {
                return cost;
            }
            let mut trial = xi.to_vec();
            for (j, x) in trial.iter_mut().enumerate() {
                for q in 0..N_LATENT {
                    x[q] += dx[N_LATENT * j + q];
                }
            }
            let c = chain_chi2(chain, fac, &trial, g);
            if c.is_finite() && c <= cost {
                let gain = cost - c;
                xi.copy_from_slice(&trial);
                cost = c;
                lambda = (lambda / 3.0).max(1e-12);
                if gain <= 1e-12 * cost + 1e-12 {
                    return cost;
                }
                break;
            }
            lambda *= 4.0;
            if lambda > 1e10 {
                return cost;
            }
        }
    }
    cost
}

struct Reduced {
    s: DMatrix<f64>,
    r: DVector<f64>,
    c_diag: DVector<f64>,
    chains: Vec<ChainNormal>,
}

/// The reduced system; `Err` names the flight whose latent block is not
/// positive definite.
fn reduce(data: &JointData, fac: &[BlockCholesky], st: &State, setup: &Setup) -> Result<Reduced, String> {
    let chains: Vec<ChainNormal> = data
        .chains
        .par_iter()
        .zip(fac.par_iter())
        .zip(st.xi.par_iter())
        .map(|((c, f), xi)| {
            chain_normal(c, f, xi, &st.g).ok_or_else(|| {
                format!("the latent regressors of flight {} have a singular or non-finite Hessian", c.flight)
            })
        })
        .collect::<Result<_, _>>()?;
    let mut s = DMatrix::zeros(N_GLOBAL, N_GLOBAL);
    let mut r = DVector::zeros(N_GLOBAL);
    let mut c_diag = DVector::zeros(N_GLOBAL);
    for c in &chains {
        s += &c.s;
        r += &c.r;
        c_diag += &c.c_diag;
    }
    // The frame prior: χ²_prior = fᵀ P f, gradient −P f.
    for i in 0..N_FRAME {
        for j in 0..N_FRAME {
            let p = setup.frame_precision[i][j];
            s[(FRAME0 + i, FRAME0 + j)] += p;
            r[FRAME0 + i] -= p * st.g[FRAME0 + j];
        }
        c_diag[FRAME0 + i] += setup.frame_precision[i][i];
    }
    Ok(Reduced { s, r, c_diag, chains })
}

fn prior_chi2(g: &[f64], setup: &Setup) -> f64 {
    let f = &g[FRAME0..];
    (0..N_FRAME).map(|i| (0..N_FRAME).map(|j| f[i] * setup.frame_precision[i][j] * f[j]).sum::<f64>()).sum()
}

/// Solve S_ff x_f = r_f over the free indices by a Jacobi-scaled Cholesky;
/// `None` when S_ff is not positive definite.
fn solve_free(s: &DMatrix<f64>, r: &DVector<f64>, free: &[usize]) -> Option<DVector<f64>> {
    let n = free.len();
    let d: Vec<f64> = free.iter().map(|&i| s[(i, i)]).collect();
    if d.iter().any(|v| v.is_nan() || *v <= 0.0) {
        return None;
    }
    let sc: Vec<f64> = d.iter().map(|v| 1.0 / v.sqrt()).collect();
    let m = DMatrix::from_fn(n, n, |a, b| s[(free[a], free[b])] * sc[a] * sc[b]);
    let rhs = DVector::from_fn(n, |a, _| r[free[a]] * sc[a]);
    let y = m.cholesky()?.solve(&rhs);
    Some(DVector::from_fn(n, |a, _| y[a] * sc[a]))
}

fn is_width(i: usize) -> bool {
    (N_B..FRAME0).contains(&i)
}

/// The damped step in the globals, with the u ≥ 0 bounds; marks the widths it
/// puts on the bound.
fn global_step(red: &Reduced, st: &mut State, setup: &Setup, lambda: f64) -> Option<DVector<f64>> {
    let mut s = red.s.clone();
    for i in 0..N_GLOBAL {
        s[(i, i)] += lambda * red.c_diag[i];
    }
    let mut step = DVector::zeros(N_GLOBAL);
    loop {
        let free: Vec<usize> = (0..N_GLOBAL).filter(|&i| !setup.fixed[i] && !st.at_bound[i]).collect();
        // A width that has just gone onto the bound moves to exactly 0.
        let mut r = red.r.clone();
        for i in (0..N_GLOBAL).filter(|i| !free.contains(i)) {
            step[i] = if st.at_bound[i] && !setup.fixed[i] { -st.g[i] } else { 0.0 };
        }
        for &i in &free {
            for j in (0..N_GLOBAL).filter(|&j| step[j] != 0.0 && !free.contains(&j)) {
                r[i] -= s[(i, j)] * step[j];
            }
        }
        let x = solve_free(&s, &r, &free)?;
        let mut hit = false;
        for (a, &i) in free.iter().enumerate() {
            step[i] = x[a];
            if is_width(i) && st.g[i] + x[a] < 0.0 {
                st.at_bound[i] = true;
                hit = true;
            }
        }
        if !hit {
            return Some(step);
        }
    }
}

/// The free globals' covariance at the undamped optimum, or why it is
/// undetermined, with the free widths in the undetermined direction.
fn covariance(red: &Reduced, free: &[usize]) -> Result<(DMatrix<f64>, f64), (String, Vec<usize>)> {
    let n = free.len();
    let sc: Vec<f64> = free.iter().map(|&i| 1.0 / red.s[(i, i)].max(f64::MIN_POSITIVE).sqrt()).collect();
    let m = DMatrix::from_fn(n, n, |a, b| red.s[(free[a], free[b])] * sc[a] * sc[b]);
    let eig = m.clone().symmetric_eigen();
    let (imin, &lmin) =
        eig.eigenvalues.iter().enumerate().min_by(|a, b| a.1.total_cmp(b.1)).expect("at least one global is free");
    let lmax = eig.eigenvalues.iter().cloned().fold(0.0, f64::max);
    if lmin.is_nan() || lmin <= 1e-12 * lmax {
        let v = eig.eigenvectors.column(imin);
        let mut parts: Vec<(usize, f64)> = (0..n).map(|a| (free[a], v[a].abs())).collect();
        parts.sort_by(|a, b| b.1.total_cmp(&a.1));
        let names: Vec<String> = parts.iter().take(3).filter(|p| p.1 > 0.1).map(|p| global_name(p.0)).collect();
        let widths = parts.iter().filter(|p| p.1 > 0.1 && is_width(p.0)).map(|p| p.0).collect();
        return Err((
            format!(
                "the data do not determine {} (reduced Hessian condition {:.1e})",
                names.join(", "),
                lmax / lmin.max(f64::MIN_POSITIVE)
            ),
            widths,
        ));
    }
    let chol = m.cholesky().ok_or_else(|| ("the reduced Hessian is not positive definite".to_string(), Vec::new()))?;
    let log_det =
        2.0 * chol.l().diagonal().iter().map(|v| v.ln()).sum::<f64>() - 2.0 * sc.iter().map(|v| v.ln()).sum::<f64>();
    let inv = chol.inverse();
    let mut cov = DMatrix::zeros(N_GLOBAL, N_GLOBAL);
    for a in 0..n {
        for b in 0..n {
            cov[(free[a], free[b])] = inv[(a, b)] * sc[a] * sc[b];
        }
    }
    Ok((cov, log_det))
}

/// Minimise χ² + the frame prior's χ² from `start` at the noise factors `fac`.
pub fn solve(data: &JointData, fac: &[BlockCholesky], start: State, setup: &Setup) -> Result<Solution, JointError> {
    let singular = |reason: String| JointError::Undetermined { source_name: data.source_name.clone(), reason };
    let cost_of = |st: &State| -> f64 {
        let c: f64 = data
            .chains
            .par_iter()
            .zip(fac.par_iter())
            .zip(st.xi.par_iter())
            .map(|((c, f), xi)| chain_chi2(c, f, xi, &st.g))
            .sum();
        c + prior_chi2(&st.g, setup)
    };
    // The profile χ²: every chain's ξ at its optimum for the globals (in place).
    let optimise = |st: &mut State| -> f64 {
        let g = &st.g;
        let c: f64 = data
            .chains
            .par_iter()
            .zip(fac.par_iter())
            .zip(st.xi.par_iter_mut())
            .map(|((c, f), xi)| inner(c, f, xi, g))
            .sum();
        c + prior_chi2(g, setup)
    };
    let first = start.clone();
    let mut st = start;
    if !cost_of(&st).is_finite() {
        return Err(singular("the start values give a non-finite χ²".into()));
    }
    let mut cost = optimise(&mut st);
    let n_res = (N_JOINT * data.n_pulses()) as f64;
    let mut lambda = 1e-3;
    let mut iterations = 0;
    let mut releases = 0;
    // Widths held undamped because the data do not determine them.
    let mut held = [false; N_GLOBAL];
    loop {
        let mut converged = false;
        while iterations < setup.max_iterations {
            iterations += 1;
            let red = reduce(data, fac, &st, setup).map_err(singular)?;
            let mut trial = st.clone();
            let Some(dg) = global_step(&red, &mut trial, setup, lambda) else {
                lambda *= 10.0;
                if lambda > 1e12 {
                    break;
                }
                continue;
            };
            // The reduced Gauss–Newton model's reduction of the profile χ².
            let pred = 2.0 * dg.dot(&red.r) - (&red.s * &dg).dot(&dg);
            for i in 0..N_GLOBAL {
                trial.g[i] += dg[i];
                if is_width(i) && trial.at_bound[i] {
                    trial.g[i] = 0.0;
                }
            }
            for (c, cn) in red.chains.iter().enumerate() {
                let dx = &cn.ainv_gx - &cn.ainv_b * &dg;
                for (j, x) in trial.xi[c].iter_mut().enumerate() {
                    for q in 0..N_LATENT {
                        x[q] += dx[N_LATENT * j + q];
                    }
                }
            }
            let new_cost = optimise(&mut trial);
            if new_cost.is_finite() && new_cost <= cost {
                let gain = cost - new_cost;
                st = trial;
                cost = new_cost;
                lambda = (lambda / 4.0).max(1e-12);
                if (gain <= 1e-9 * cost + 1e-8 && pred <= 1e-6 * cost.max(1.0)) || cost < 1e-24 * n_res {
                    converged = true;
                    break;
                }
            } else {
                lambda *= 5.0;
                if lambda > 1e12 || pred <= 1e-12 * cost.max(1.0) {
                    converged = true;
                    break;
                }
            }
        }
        // Release a width from the bound where χ² falls into u > 0.
        let red = reduce(data, fac, &st, setup).map_err(singular)?;
        let release: Vec<usize> =
            (0..N_GLOBAL).filter(|&i| st.at_bound[i] && !setup.fixed[i] && !held[i] && red.r[i] > 0.0).collect();
        if !converged || release.is_empty() || releases >= 3 {
            let free: Vec<usize> = (0..N_GLOBAL).filter(|&i| !setup.fixed[i] && !st.at_bound[i]).collect();
            if free.is_empty() {
                return Err(singular("every global is fixed".into()));
            }
            if !converged {
                return Err(singular(format!("no convergence in {iterations} iterations")));
            }
            let (cov, log_det_s) = match covariance(&red, &free) {
                Ok(c) => c,
                // A width in the undetermined direction (its field vanishing as
                // u → ∞, or flat in u) is held undamped and the fit repeated.
                Err((_, widths)) if !widths.is_empty() && held.iter().filter(|h| **h).count() < 4 => {
                    // From the start values: the b's of a vanishing field have wandered.
                    held[widths[0]] = true;
                    st = first.clone();
                    for (i, h) in held.iter().enumerate().filter(|(_, h)| **h) {
                        st.at_bound[i] = *h;
                        st.g[i] = 0.0;
                    }
                    cost = optimise(&mut st);
                    lambda = 1e-3;
                    continue;
                }
                Err((reason, _)) => return Err(singular(reason)),
            };
            let prior = prior_chi2(&st.g, setup);
            let mut free_mask = vec![false; N_GLOBAL];
            for &i in &free {
                free_mask[i] = true;
            }
            return Ok(Solution {
                chi2: cost - prior,
                prior_chi2: prior,
                covariance: cov,
                free: free_mask,
                log_det_v: fac.iter().map(|f| f.log_det).sum(),
                log_det_a: red.chains.iter().map(|c| c.log_det_a).sum(),
                log_det_s,
                iterations,
                state: st,
            });
        }
        for i in release {
            st.at_bound[i] = false;
        }
        releases += 1;
        lambda = 1e-3;
    }
}
