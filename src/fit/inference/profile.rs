//! Profile-likelihood confidence intervals, as lmfit's `conf_interval`.
//!
//! For parameter i the profile χ²_i(v) is the minimum of χ² over the other
//! parameters with p_i fixed at v (refitted by the solver of [`crate::fit::engine`],
//! warm-started from the neighbouring profile point). The interval ends are
//! where the F-test probability that the restricted fit is worse reaches the
//! confidence level α:
//!
//! ```text
//! P(v) = F_cdf( (χ²_i(v) − χ²_min)/χ²_min · (n − p)/1 ;  1, n − p ) = α.
//! ```
//!
//! For a model linear in p_i this reproduces the Student-t interval exactly
//! (F(1, ν) = t²(ν)); for a nonlinear model it follows the curvature of χ²
//! and is generally asymmetric.
//!
//! **Search.** Each side is bracketed by stepping from the optimum p̂_i to
//! p̂_i ± c_k·se_i with c_k = 1.5^k (k = 0, 1, …) up to
//! [`PROFILE_MAX_SE`] = 100 standard errors; the crossing inside the first
//! bracket with P ≥ α is located with argmin's `BrentRoot` to 1e-7·se_i.
//! A side whose profile never reaches α within the range (an unbounded
//! side, e.g. a flat direction), where the model stops being finite, or
//! where the root finder fails, is `None`. A parameter without a standard error (undetermined), or a fit
//! with χ²_min = 0, gets `(None, None)`. A one-parameter problem has nothing
//! to refit: χ²_1(v) = χ²(v).

use crate::fit::engine::solve::solve;
use crate::fit::engine::weighted::Weighted;
use crate::fit::{FitOptions, FitReport, Problem};
use argmin::core::{CostFunction, Executor};
use argmin::solver::brent::BrentRoot;
use nalgebra::{DMatrix, DVector};
use statrs::distribution::{ContinuousCDF, FisherSnedecor};
use std::cell::RefCell;

/// How far (in standard errors) the profile search goes on each side.
pub const PROFILE_MAX_SE: f64 = 100.0;

/// `problem` with parameter `fixed` held at `value`.
struct Fixed<'a, P: Problem> {
    inner: &'a P,
    fixed: usize,
    value: f64,
    p: usize,
}

impl<P: Problem> Fixed<'_, P> {
    fn full(&self, free: &DVector<f64>) -> DVector<f64> {
        let mut x = DVector::zeros(self.p);
        let mut k = 0;
        for j in 0..self.p {
            if j == self.fixed {
                x[j] = self.value;
            } else {
                x[j] = free[k];
                k += 1;
            }
        }
        x
    }
}

impl<P: Problem> Problem for Fixed<'_, P> {
    fn param_names(&self) -> Vec<String> {
        let mut names = self.inner.param_names();
        names.remove(self.fixed);
        names
    }
    fn n_points(&self) -> usize {
        self.inner.n_points()
    }
    fn residuals(&self, p: &DVector<f64>, out: &mut DVector<f64>) {
        self.inner.residuals(&self.full(p), out);
    }
    fn jacobian(&self, p: &DVector<f64>, out: &mut DMatrix<f64>) {
        let mut j = DMatrix::zeros(self.inner.n_points(), self.p);
        self.inner.jacobian(&self.full(p), &mut j);
        let reduced = j.remove_column(self.fixed);
        out.copy_from(&reduced);
    }
    fn weights(&self) -> Option<&DVector<f64>> {
        self.inner.weights()
    }
    fn whitening(&self) -> Option<&crate::fit::whiten::Whitening> {
        self.inner.whitening()
    }
}

/// The profile probability P(v) − α for one parameter, warm-started.
struct ProfileCost<'a, P: Problem> {
    problem: &'a P,
    index: usize,
    best: Vec<f64>,
    chi2_min: f64,
    dof: f64,
    level: f64,
    f_dist: FisherSnedecor,
    opts: FitOptions,
    /// Free parameters of the last refit (the warm start of the next).
    warm: RefCell<DVector<f64>>,
}

impl<P: Problem> ProfileCost<'_, P> {
    /// χ²_i(v); `None` if the model is not finite there.
    fn chi2(&self, v: f64) -> Option<f64> {
        let p = self.best.len();
        let fixed = Fixed { inner: self.problem, fixed: self.index, value: v, p };
        if p == 1 {
            let w = Weighted::new(&fixed, 0);
            let r = w.residuals(&DVector::zeros(0));
            let c = r.norm_squared();
            return c.is_finite().then_some(c);
        }
        let w = Weighted::new(&fixed, p - 1);
        let start = self.warm.borrow().clone();
        let r0 = w.residuals(&start);
        if !r0.iter().all(|x| x.is_finite()) {
            return None;
        }
        let solved = solve(&w, &start, &self.opts).ok()?;
        let c = solved.point.chi2;
        if !c.is_finite() {
            return None;
        }
        *self.warm.borrow_mut() = solved.point.x.clone();
        Some(c)
    }

    fn prob(&self, v: f64) -> Option<f64> {
        let c = self.chi2(v)?;
        let f = ((c - self.chi2_min) / self.chi2_min * self.dof).max(0.0);
        Some(self.f_dist.cdf(f) - self.level)
    }
}

impl<P: Problem> CostFunction for ProfileCost<'_, P> {
    type Param = f64;
    type Output = f64;
    fn cost(&self, v: &f64) -> Result<f64, argmin::core::Error> {
        match self.prob(*v) {
            Some(g) => Ok(g),
            None => Err(argmin::core::Error::msg(format!("profile not finite at {v}"))),
        }
    }
}

/// Profile-likelihood intervals of every parameter of a finished fit
/// (see the module docs); `report` holds the optimum and standard errors.
pub fn profile_intervals<P: Problem>(
    problem: &P,
    report: &FitReport,
    opts: &FitOptions,
) -> Vec<(Option<f64>, Option<f64>)> {
    let p = report.params.len();
    let dof = report.dof as f64;
    let Ok(f_dist) = FisherSnedecor::new(1.0, dof) else {
        return vec![(None, None); p];
    };
    if !(report.chi2 > 0.0 && report.chi2.is_finite()) {
        return vec![(None, None); p];
    }
    let mut inner_opts = opts.clone();
    inner_opts.profile_intervals = false;
    inner_opts.max_restarts = opts.max_restarts.min(2);
    (0..p)
        .map(|i| {
            let Some(se) = report.stderr[i].filter(|s| *s > 0.0 && s.is_finite()) else {
                return (None, None);
            };
            let free: Vec<f64> = (0..p).filter(|&j| j != i).map(|j| report.params[j]).collect();
            let side = |dir: f64| {
                let cost = ProfileCost {
                    problem,
                    index: i,
                    best: report.params.clone(),
                    chi2_min: report.chi2,
                    dof,
                    level: report.confidence_level,
                    f_dist,
                    opts: inner_opts.clone(),
                    warm: RefCell::new(DVector::from_vec(free.clone())),
                };
                one_side(cost, report.params[i], se, dir)
            };
            (side(-1.0), side(1.0))
        })
        .collect()
}

/// Bracket and solve one side: `dir` = −1 (lower) or +1 (upper).
fn one_side<P: Problem>(cost: ProfileCost<'_, P>, centre: f64, se: f64, dir: f64) -> Option<f64> {
    let mut inner = centre;
    let mut c = 1.0;
    while c <= PROFILE_MAX_SE {
        let v = centre + dir * c * se;
        let g = cost.prob(v)?;
        if g >= 0.0 {
            let (lo, hi) = if dir < 0.0 { (v, inner) } else { (inner, v) };
            // Warm start the root search from the refit nearest the bracket.
            let solver = BrentRoot::new(lo, hi, 1e-7 * se);
            let res = Executor::new(cost, solver).configure(|s| s.param(v).max_iters(200)).run().ok()?;
            return res.state.best_param;
        }
        inner = v;
        c *= 1.5;
    }
    None
}

#[allow(clippy::needless_range_loop)]
#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::lm::fit;

    /// y = Σ_k p_k·x^k (k < degree+1) or the saturating y = a·(1 − e^(−b·x)).
    struct Model {
        x: Vec<f64>,
        y: Vec<f64>,
        kind: usize,
    }

    impl Problem for Model {
        fn param_names(&self) -> Vec<String> {
            match self.kind {
                1 => vec!["slope".into()],
                2 => vec!["a".into(), "b".into()],
                _ => vec!["a".into(), "b".into()],
            }
        }
        fn n_points(&self) -> usize {
            self.x.len()
        }
        fn residuals(&self, p: &DVector<f64>, out: &mut DVector<f64>) {
            for (i, (&x, &y)) in self.x.iter().zip(&self.y).enumerate() {
                out[i] = match self.kind {
                    1 => p[0] * x,
                    2 => p[0] + p[1] * x,
                    _ => p[0] * (1.0 - (-p[1] * x).exp()),
                } - y;
            }
        }
        fn jacobian(&self, p: &DVector<f64>, out: &mut DMatrix<f64>) {
            for (i, &x) in self.x.iter().enumerate() {
                match self.kind {
                    1 => out[(i, 0)] = x,
                    2 => {
                        out[(i, 0)] = 1.0;
                        out[(i, 1)] = x;
                    }
                    _ => {
                        let e = (-p[1] * x).exp();
                        out[(i, 0)] = 1.0 - e;
                        out[(i, 1)] = p[0] * x * e;
                    }
                }
            }
        }
    }

    const NOISE: [f64; 8] = [0.31, -0.52, 0.12, 0.77, -0.24, -0.91, 0.45, 0.05];

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    #[test]
    fn linear_profiles_equal_student_t_intervals() {
        // F(1, ν) = t(ν)²: for a linear model the two intervals coincide.
        let x: Vec<f64> = (0..8).map(|i| i as f64).collect();
        for kind in [1, 2] {
            let y = x.iter().zip(NOISE).map(|(x, e)| 0.5 + 2.0 * x + e).collect();
            let m = Model { x: x.clone(), y, kind };
            let opts = FitOptions::default().with_profile_intervals(true).with_confidence_level(0.9);
            let r = fit(&m, &vec![1.0; kind], &opts).unwrap();
            assert!(r.termination.is_converged());
            let prof = r.profile_interval.as_ref().unwrap();
            for i in 0..kind {
                let (tl, th) = r.t_interval[i].unwrap();
                let (pl, ph) = (prof[i].0.unwrap(), prof[i].1.unwrap());
                let se = r.stderr[i].unwrap();
                assert!((pl - tl).abs() < 1e-5 * se && (ph - th).abs() < 1e-5 * se, "{kind}/{i}: {pl} {tl} {ph} {th}");
            }
        }
    }

    #[test]
    fn nonlinear_profile_crosses_the_level_and_reports_an_unbounded_side() {
        // b = 5 nearly saturates before the first sample (10·e^(−5) = 0.067
        // against a noise of 0.05·NOISE): the optimum b ≈ 5.3 is interior, but
        // F(b → ∞) = (χ²(∞) − χ²_min)/χ²_min·6 ≈ 2.7 < F_0.95(1, 6) = 5.99, so
        // the upper side never crosses.
        let x: Vec<f64> = (1..=8).map(|i| i as f64).collect();
        let y: Vec<f64> = x.iter().zip(NOISE).map(|(x, e)| 10.0 * (1.0 - (-5.0 * x).exp()) + 0.05 * e).collect();
        let m = Model { x, y, kind: 3 };
        let opts = FitOptions::default().with_profile_intervals(true);
        let r = fit(&m, &[8.0, 4.0], &opts).unwrap();
        assert!(r.termination.is_converged(), "{:?}", r.termination);
        let prof = r.profile_interval.clone().unwrap();
        // a is well determined: both sides cross, and P(v) = α there.
        let f_dist = FisherSnedecor::new(1.0, r.dof as f64).unwrap();
        for i in 0..2 {
            let cost = ProfileCost {
                problem: &m,
                index: i,
                best: r.params.clone(),
                chi2_min: r.chi2,
                dof: r.dof as f64,
                level: 0.95,
                f_dist,
                opts: FitOptions::default(),
                warm: RefCell::new(DVector::from_element(1, r.params[1 - i])),
            };
            for end in [prof[i].0, prof[i].1].into_iter().flatten() {
                let g = cost.prob(end).unwrap();
                assert!(g.abs() < 1e-6, "parameter {i}: P − α = {g} at {end}");
            }
        }
        assert!(prof[0].0.is_some() && prof[0].1.is_some());
        let b_lo = prof[1].0.expect("lower side of b crosses");
        assert!(b_lo < r.params[1]);
        assert_eq!(prof[1].1, None, "upper side of b is unbounded: {prof:?}");
        // The profile is not the symmetric t-interval for the nonlinear b.
        let (tl, _) = r.t_interval[1].unwrap();
        assert!(rel(b_lo, tl) > 1e-3);
    }
}
