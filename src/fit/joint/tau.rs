//! The pulse-to-pulse scatter τ = (τ_m, τ_L) of the lateral c_m and c_L
//! vectors, from the Laplace marginal likelihood.
//!
//! At fixed τ the states (ξ, g) are at their optimum ([`super::solve`]); the
//! marginal likelihood of τ, with every state integrated out by Laplace's
//! method, is −2 log L(τ) = χ²(τ) + log det V(τ) + log det H(τ) + const, H
//! the Hessian of all the states (log det H = Σ log det A + log det S). It is
//! minimised over each τ in turn by Brent's method (argmin), two sweeps (a
//! group is minimised again only where the other group's τ has moved).
//! Maximising jointly over τ and the states would drive τ to 0; integrating
//! them out does not. The 68% profile interval of each τ is where −2 log L
//! rises by 1 over its minimum, the other τ held at its estimate (a root by
//! Brent on each side; the lower end is 0 when τ = 0 is inside).

use std::cell::{Cell, RefCell};

use argmin::core::{CostFunction, Executor};
use argmin::solver::brent::{BrentOpt, BrentRoot};

use super::JointError;
use super::data::JointData;
use super::solve::{Setup, Solution, State, factors, solve};
use crate::pulses::N_JOINT;

/// The scatter estimate.
#[derive(Debug, Clone)]
pub struct TauFit {
    /// (τ_m, τ_L): N·s/J and N·m·s/J.
    pub tau: [f64; 2],
    /// 68% profile intervals [lower, upper]; an upper end of ∞ where the
    /// profile does not rise by 1 within the search range.
    pub interval_68: [[f64; 2]; 2],
    /// Joint fits made for τ.
    pub evaluations: usize,
    /// The optimum at τ̂.
    pub solution: Solution,
}

struct Marginal<'a> {
    data: &'a JointData,
    setup: &'a Setup,
    tau: Cell<[f64; 2]>,
    group: usize,
    warm: RefCell<State>,
    best: RefCell<Option<(f64, [f64; 2], Solution)>>,
    evaluations: Cell<usize>,
    offset: f64,
}

impl Marginal<'_> {
    fn at(&self, t: f64) -> f64 {
        let mut tau = self.tau.get();
        tau[self.group] = t.max(0.0);
        self.evaluations.set(self.evaluations.get() + 1);
        let Ok(fac) = factors(self.data, tau) else { return f64::INFINITY };
        let start = self.warm.borrow().clone();
        match solve(self.data, &fac, start, self.setup) {
            Ok(sol) => {
                let v = sol.neg2_log_marginal();
                *self.warm.borrow_mut() = sol.state.clone();
                let better = self.best.borrow().as_ref().is_none_or(|b| v < b.0);
                if better {
                    *self.best.borrow_mut() = Some((v, tau, sol));
                }
                v
            }
            Err(_) => f64::INFINITY,
        }
    }
}

/// The marginal as argmin's cost, borrowed (the solver takes its problem by value).
struct ByRef<'m, 'a>(&'m Marginal<'a>);

impl CostFunction for ByRef<'_, '_> {
    type Param = f64;
    type Output = f64;
    fn cost(&self, t: &f64) -> Result<f64, argmin::core::Error> {
        let v = self.0.at(*t) - self.0.offset;
        Ok(if v.is_finite() { v } else { 1e300 })
    }
}

/// The rms of each group's residuals (unwhitened) at a solution: the scale
/// of τ's search range.
fn residual_rms(data: &JointData, sol: &Solution) -> [f64; 2] {
    let mut sum = [0.0; 2];
    let mut n = 0.0;
    for (c, chain) in data.chains.iter().enumerate() {
        for (j, p) in chain.pulses.iter().enumerate() {
            let ev = super::model::eval(&sol.state.xi[c][j], &sol.state.g);
            for r in 4..N_JOINT {
                let fr: f64 = (0..4).map(|q| p.frame[r][q] * sol.state.g[super::model::FRAME0 + q]).sum();
                let e = p.m[r] - ev.m[r] - fr;
                sum[(r - 4) / 2] += e * e;
            }
            n += 2.0;
        }
    }
    [(sum[0] / n).sqrt(), (sum[1] / n).sqrt()]
}

/// Estimate τ from `start` (the τ = 0 optimum is computed first).
pub fn fit_tau(data: &JointData, setup: &Setup, start: State) -> Result<TauFit, JointError> {
    let sol0 = solve(data, &factors(data, [0.0, 0.0])?, start, setup)?;
    let hi = residual_rms(data, &sol0).map(|v| 1.5 * v + f64::MIN_POSITIVE);
    let mut tau = [0.0; 2];
    let mut evaluations = 1;
    let mut best: Option<(f64, [f64; 2], Solution)> = Some((sol0.neg2_log_marginal(), tau, sol0.clone()));
    let mut warm = sol0.state.clone();
    // The τ each group was last minimised at, with the other group's τ then:
    // a group is minimised again only where the other one has moved since.
    let mut other_at: [Option<f64>; 2] = [None, None];
    for _sweep in 0..2 {
        for group in 0..2 {
            if other_at[group] == Some(tau[1 - group]) {
                continue;
            }
            other_at[group] = Some(tau[1 - group]);
            let m = Marginal {
                data,
                setup,
                tau: Cell::new(tau),
                group,
                warm: RefCell::new(warm.clone()),
                best: RefCell::new(None),
                evaluations: Cell::new(0),
                offset: 0.0,
            };
            let solver = BrentOpt::new(0.0, hi[group]).set_tolerance(1e-3, 1e-4 * hi[group]);
            let res = Executor::new(ByRef(&m), solver).configure(|s| s.max_iters(60)).run();
            let t_hat = res.ok().and_then(|r| r.state.best_param).unwrap_or(tau[group]);
            // τ = 0 sits on the bound, where Brent only approaches it.
            let at_hat = m.at(t_hat);
            let at_zero = m.at(0.0);
            tau[group] = if at_zero <= at_hat { 0.0 } else { t_hat };

            evaluations += m.evaluations.get();
            if let Some(b) = m.best.into_inner()
                && best.as_ref().is_none_or(|x| b.0 <= x.0)
            {
                warm = b.2.state.clone();
                best = Some(b);
            }
        }
    }
    let (n_min, tau_hat, solution) = best.expect("the τ = 0 fit is kept");
    let mut interval_68 = [[0.0, f64::INFINITY]; 2];
    for group in 0..2 {
        let m = Marginal {
            data,
            setup,
            tau: Cell::new(tau_hat),
            group,
            warm: RefCell::new(solution.state.clone()),
            best: RefCell::new(None),
            evaluations: Cell::new(0),
            offset: n_min + 1.0,
        };
        let t = tau_hat[group];
        let root = |lo: f64, hi: f64| -> Option<f64> {
            let solver = BrentRoot::new(lo, hi, 1e-4 * hi.max(1e-300));
            Executor::new(ByRef(&m), solver)
                .configure(|s| s.param(0.5 * (lo + hi)).max_iters(60))
                .run()
                .ok()
                .and_then(|r| r.state.best_param)
        };
        if t > 0.0 && m.at(0.0) > n_min + 1.0 {
            interval_68[group][0] = root(0.0, t).unwrap_or(0.0);
        }
        let mut upper = (2.0 * t).max(0.25 * hi[group]);
        let mut found = false;
        for _ in 0..12 {
            if m.at(upper) > n_min + 1.0 {
                found = true;
                break;
            }
            upper *= 2.0;
        }
        if found {
            interval_68[group][1] = root(t, upper).unwrap_or(f64::INFINITY);
        }
        evaluations += m.evaluations.get();
    }
    Ok(TauFit { tau: tau_hat, interval_68, evaluations, solution })
}
