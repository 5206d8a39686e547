//! The pulse-to-pulse scatter τ = (τ_m, τ_L) of the lateral c_m and c_L
//! vectors, from the Laplace marginal likelihood.
//!
//! At fixed τ the states (ξ, g) are at their optimum ([`super::solve`]); the
//! marginal likelihood of τ, with every state integrated out by Laplace's
//! method, is −2 log L(τ) = χ²(τ) + log det V(τ) + log det H(τ) + const, H
//! the Hessian of all the states (log det H = Σ log det A + log det S). It is
//! minimised over each τ in turn, two sweeps (a group is minimised again only
//! where the other group's τ has moved): from a moment estimate (the
//! lateral rows' mean squared residual at the start values less their mean
//! measurement variance), the minimum is bracketed by geometric steps and
//! then located by Brent's method (argmin). Every fit is warm-started from
//! the last one, so that the states stay near their optimum and no fit is
//! made at a τ far from the data's (at τ = 0 with a real scatter the fit is
//! badly misspecified and needs ~10× the iterations). τ = 0 is tried only
//! where the steps descend to it. Maximising jointly over τ and the states
//! would drive τ to 0; integrating them out does not. The 68% profile
//! interval of each τ is where −2 log L rises by 1 over its minimum (the 95%
//! interval: by 3.84), the
//! other τ held at its estimate (bracketed by geometric steps, then a root by
//! Brent; the lower end is 0 when τ = 0 is inside).

use std::cell::{Cell, RefCell};

use argmin::core::{CostFunction, Executor};
use argmin::solver::brent::{BrentOpt, BrentRoot};

use super::JointError;
use super::data::JointData;
use super::solve::{Setup, Solution, State, factors, residual, solve};
use crate::pulses::N_JOINT;

/// The scatter estimate.
#[derive(Debug, Clone)]
pub struct TauFit {
    /// (τ_m, τ_L): N·s/J and N·m·s/J.
    pub tau: [f64; 2],
    /// 68% profile intervals [lower, upper]; an upper end of ∞ where the
    /// profile does not rise by 1 within the search range.
    pub interval_68: [[f64; 2]; 2],
    /// 95% profile intervals (a rise of 3.84).
    pub interval_95: [[f64; 2]; 2],
    /// Joint fits made for τ.
    pub evaluations: usize,
    /// The optimum at τ̂.
    pub solution: Solution,
}

/// The values of −2 log L(τ) already computed in one [`fit_tau`], by the
/// bits of τ: the bracketing walks of the minimisation and of the 68% and 95%
/// intervals step through the same points from the same start, so a point is
/// solved once.
type Memo = RefCell<Vec<([u64; 2], f64)>>;

struct Marginal<'a> {
    data: &'a JointData,
    memo: &'a Memo,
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
        let key = tau.map(f64::to_bits);
        if let Some(&(_, v)) = self.memo.borrow().iter().find(|(k, _)| *k == key) {
            return v;
        }
        let v = self.solve_at(tau);
        self.memo.borrow_mut().push((key, v));
        v
    }

    /// −2 log L at `tau`, from a fit warm-started at the last one.
    fn solve_at(&self, tau: [f64; 2]) -> f64 {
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

/// Per group: the mean squared lateral residual at `st` and the mean
/// measurement variance of those rows.
fn residual_moments(data: &JointData, st: &State) -> ([f64; 2], [f64; 2]) {
    let mut sum = [0.0; 2];
    let mut var = [0.0; 2];
    let mut n = 0.0;
    for (chain, xi) in data.chains.iter().zip(&st.xi) {
        let e = residual(chain, xi, &st.g);
        for (j, p) in chain.pulses.iter().enumerate() {
            for r in 4..N_JOINT {
                sum[(r - 4) / 2] += e[N_JOINT * j + r].powi(2);
                var[(r - 4) / 2] += p.cov[r][r];
            }
            n += 2.0;
        }
    }
    let n = f64::max(n, 1.0);
    (sum.map(|v| v / n), var.map(|v| v / n))
}

/// Geometric step of the bracketing in the first and the second sweep.
const STEP: [f64; 2] = [1.25, 1.1];
/// A group is minimised again in the second sweep only where the other
/// group's τ has moved by more than this fraction.
const MOVED: f64 = 0.01;

/// Minimise the marginal over `m.group`'s τ from `t0`; returns τ̂.
fn minimise(m: &Marginal<'_>, t0: f64, scale: f64, step: f64) -> f64 {
    let floor = 1e-3 * scale;
    let t0 = if t0 > floor { t0 } else { 0.25 * scale };
    let f0 = m.at(t0);
    let (up, down) = (m.at(t0 * step), m.at(t0 / step));
    // The bracket (lo, hi), or the lowest point where the steps descend to τ = 0.
    let (lo, hi) = if f0 <= up && f0 <= down {
        (t0 / step, t0 * step)
    } else if up < down {
        // The step grows (squared, up to ×4) as the descent goes on.
        let (mut a, mut b, mut fb, mut r) = (t0, t0 * step, up, step);
        loop {
            r = (r * r).min(4.0);
            let c = b * r;
            let fc = m.at(c);
            if fc >= fb || c > 1e6 * scale {
                break (a, c);
            }
            (a, b, fb) = (b, c, fc);
        }
    } else {
        let (mut a, mut b, mut fb, mut r) = (t0, t0 / step, down, step);
        loop {
            r = (r * r).min(4.0);
            let c = b / r;
            if c < floor {
                // τ = 0 sits on the bound: the minimum is there unless the
                // marginal rises from the lowest point down to it.
                if m.at(0.0) <= fb {
                    return 0.0;
                }
                break (0.0, a);
            }
            let fc = m.at(c);
            if fc >= fb {
                break (c, a);
            }
            (a, b, fb) = (b, c, fc);
        }
    };
    let solver = BrentOpt::new(lo, hi).set_tolerance(3e-3, 1e-4 * scale);
    let res = Executor::new(ByRef(m), solver).configure(|s| s.max_iters(60)).run();
    res.ok().and_then(|r| r.state.best_param).unwrap_or(t0)
}

/// Estimate τ from `start`, beginning at the moment estimate.
pub fn fit_tau(data: &JointData, setup: &Setup, start: State) -> Result<TauFit, JointError> {
    let (msr, var) = residual_moments(data, &start);
    let tau0 = [0, 1].map(|i| (msr[i] - var[i]).max(0.0).sqrt());
    let sol0 = match solve(data, &factors(data, tau0)?, start.clone(), setup) {
        Ok(s) => s,
        Err(_) => solve(data, &factors(data, [0.0, 0.0])?, start, setup)?,
    };
    // The scale of each τ: the residual rms, measurement noise included.
    let scale = residual_moments(data, &sol0.state).0.map(|v| v.sqrt() + f64::MIN_POSITIVE);
    let mut tau = tau0;
    let mut evaluations = 1;
    let memo = Memo::default();
    let mut best: Option<(f64, [f64; 2], Solution)> = Some((sol0.neg2_log_marginal(), tau, sol0.clone()));
    let mut warm = sol0.state.clone();
    // The τ each group was last minimised at, with the other group's τ then:
    // a group is minimised again only where the other one has moved since.
    let mut other_at: [Option<f64>; 2] = [None, None];
    for step in STEP {
        for group in 0..2 {
            let o = tau[1 - group];
            if other_at[group].is_some_and(|p| (p - o).abs() <= MOVED * o.max(p)) {
                continue;
            }
            other_at[group] = Some(tau[1 - group]);
            let m = Marginal {
                data,
                memo: &memo,
                setup,
                tau: Cell::new(tau),
                group,
                warm: RefCell::new(warm.clone()),
                best: RefCell::new(None),
                evaluations: Cell::new(0),
                offset: 0.0,
            };
            tau[group] = minimise(&m, tau[group], scale[group], step);
            evaluations += m.evaluations.get();
            if let Some(b) = m.best.into_inner()
                && best.as_ref().is_none_or(|x| b.0 <= x.0)
            {
                warm = b.2.state.clone();
                best = Some(b);
            }
        }
    }
    let (n_min, tau_hat, solution) = best.expect("the first fit is kept");
    let mut interval_68 = [[0.0, f64::INFINITY]; 2];
    let mut interval_95 = [[0.0, f64::INFINITY]; 2];
    for group in 0..2 {
        for (rise, out) in [(1.0, &mut interval_68[group]), (RISE_95, &mut interval_95[group])] {
            let m = Marginal {
                data,
                memo: &memo,
                setup,
                tau: Cell::new(tau_hat),
                group,
                warm: RefCell::new(solution.state.clone()),
                best: RefCell::new(None),
                evaluations: Cell::new(0),
                offset: n_min + rise,
            };
            *out = profile_interval(&m, tau_hat[group], n_min + rise, scale[group]);
            evaluations += m.evaluations.get();
        }
    }
    Ok(TauFit { tau: tau_hat, interval_68, interval_95, evaluations, solution })
}

/// The rise of −2 log L over its minimum at the ends of the 95% profile
/// interval (χ²₁ quantile).
const RISE_95: f64 = 3.841_458_820_694_124;

/// Where the profile −2 log L of `m.group`'s τ crosses `level` on each side
/// of its minimum `t` (bracketed by growing geometric steps, then a root by
/// Brent); the lower end is 0 when the profile stays below `level` down to τ
/// = 0, the upper end ∞ when it never reaches it.
fn profile_interval(m: &Marginal<'_>, t: f64, level: f64, scale: f64) -> [f64; 2] {
    let mut out = [0.0, f64::INFINITY];
    let root = |lo: f64, hi: f64| -> Option<f64> {
        let solver = BrentRoot::new(lo, hi, 2e-3 * hi.max(1e-300));
        Executor::new(ByRef(m), solver)
            .configure(|s| s.param(0.5 * (lo + hi)).max_iters(60))
            .run()
            .ok()
            .and_then(|r| r.state.best_param)
    };
    let above = |x: f64| m.at(x) > level;
    if t > 0.0 {
        let (mut hi, mut r) = (t, STEP[1]);
        let mut lo = t / r;
        let mut found = false;
        while lo > 1e-3 * scale {
            if above(lo) {
                found = true;
                break;
            }
            hi = lo;
            r = (r * r).min(4.0);
            lo /= r;
        }
        if !found && above(0.0) {
            lo = 0.0;
            found = true;
        }
        if found {
            out[0] = root(lo, hi).unwrap_or(0.0);
        }
    }
    let t_up = if t > 0.0 { t } else { 0.05 * scale };
    let (mut lo, mut r) = (t, STEP[1]);
    let mut upper = t_up * r;
    while upper < 1e6 * scale {
        if above(upper) {
            out[1] = root(lo, upper).unwrap_or(f64::INFINITY);
            break;
        }
        lo = upper;
        r = (r * r).min(4.0);
        upper *= r;
    }
    out
}
