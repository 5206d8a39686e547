//! The compressed problem (module docs of [`super`], "Compressed problem"):
//! the (p + 1) × p least-squares problem (R, Qᵀr_w) that MINPACK steps on
//! exactly as on the n × p weighted one.

use super::weighted::Weighted;
use crate::fit::Problem;
use levenberg_marquardt::LeastSquaresProblem;
use nalgebra::{DMatrix, DVector, Dyn, Owned};

/// The crate's view of the compressed problem (module docs, "Compressed
/// problem"): at every parameter vector the residuals are (z, ρ) with
/// z = Rᵀ⁻¹·J_wᵀ·r_w, ρ = √(‖r_w‖² − ‖z‖²), and the Jacobian is (R; 0), where
/// R is the Cholesky factor of J_wᵀJ_w (or, when that is not well
/// conditioned, the R of a Householder QR of J_w, with z = (Qᵀr_w)₁..ₚ).
pub(crate) struct Compressed<'w, 'a, P: Problem> {
    w: &'w Weighted<'a, P>,
    pub(crate) x: DVector<f64>,
    /// (R, z, ρ) at `x`; `None` where r_w or J_w is not finite.
    at: Option<(DMatrix<f64>, DVector<f64>, f64)>,
}

/// Below this ratio of the smallest to the largest diagonal entry of the
/// Cholesky factor (≈ 1/cond(J_w)) the normal equations would lose more
/// than ~8 digits, and the QR path is used.
const MIN_PIVOT_RATIO: f64 = 1e-4;

impl<'w, 'a, P: Problem> Compressed<'w, 'a, P> {
    pub(crate) fn new(w: &'w Weighted<'a, P>, x: &DVector<f64>) -> Self {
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
