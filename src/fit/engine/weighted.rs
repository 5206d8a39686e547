//! The weighted problem of the engine (module docs of [`super`], "Weighted
//! problem"): r_w = L⁻¹·diag(w)·r(p) and J_w, with the evaluations counted,
//! and the crate's view of it.

use crate::fit::Problem;
use crate::fit::whiten::Whitening;
use levenberg_marquardt::LeastSquaresProblem;
use nalgebra::{DMatrix, DVector, Dyn, Owned};
use std::cell::Cell;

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
pub(crate) struct Adapter<'w, 'a, P: Problem> {
    pub(crate) w: &'w Weighted<'a, P>,
    pub(crate) x: DVector<f64>,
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
