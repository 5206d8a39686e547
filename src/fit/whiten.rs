//! Generalised least squares for errors correlated between neighbouring
//! points: the whitening transform of a chain-structured correlation matrix.
//!
//! **Why.** Consecutive pulses of a flight share the ballistic segment between
//! them: pulse k uses it as its "after" fit and pulse k + 1 as its "before"
//! fit, so Δp_k = m·(v_{k+1} − v_k) and Δp_{k+1} = m·(v_{k+2} − v_{k+1}) have
//! Cov = −m²·Var(v_{k+1}) (ρ ≈ −½ for equal segments), and the same for ΔL.
//! A fit that treats the pulses as independent overstates its errors: the
//! telescoping sums of the differences are much better determined than
//! independent errors would allow (see `docs/fitting.md`).
//!
//! **Model.** With the weights w_i = 1/σ_i the scaled residuals z_i = w_i·r_i
//! have the correlation matrix R: R_ii = 1 and R_{i,p(i)} = ρ_i, where p(i)
//! is the point's predecessor (the previous pulse of the same flight, when
//! both are in the fit). The points form disjoint chains, so R is
//! tridiagonal per chain, and its Cholesky factor R = L·Lᵀ is lower
//! bidiagonal along each chain:
//!
//! d_1 = 1,  l_i = ρ_i / d_{p(i)},  d_i = √(1 − l_i²),
//!
//! The whitened residuals u = L⁻¹·z (forward substitution,
//! u_i = (z_i − l_i·u_{p(i)}) / d_i) are independent with unit variance, and
//! χ² = uᵀu = zᵀR⁻¹z is the generalised least-squares cost. The engine
//! applies the same transform to the weighted Jacobian, so the covariance
//! (JᵀR⁻¹J)⁻¹ and every statistic downstream are those of GLS.
//!
//! Leaving a point out of a fit removes its row and column from R, which
//! splits its chain: the marginal covariance of the kept points is again
//! chain-structured, so exclusions need no special treatment.

/// The bidiagonal whitening of chain-correlated errors (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Whitening {
    n: usize,
    /// Every point, each after its predecessor.
    order: Vec<usize>,
    /// Predecessor of each point.
    prev: Vec<Option<usize>>,
    /// l_i (0 without a predecessor).
    off: Vec<f64>,
    /// d_i.
    diag: Vec<f64>,
    pairs: usize,
}

/// Why a set of correlations cannot be whitened.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WhiteningError {
    #[error("the link from point {index} to predecessor {prev} is out of range (there are {n} points)")]
    OutOfRange { index: usize, prev: usize, n: usize },
    #[error("point {index}: correlation {value} with point {prev}; expected a number in (−1, 1)")]
    BadCorrelation { index: usize, prev: usize, value: f64 },
    #[error("point {index}: has two correlations with earlier points, or is its own predecessor")]
    NotAChain { index: usize },
    #[error("point {prev} is the predecessor of both points {first} and {second}; each point has one successor")]
    Branch { prev: usize, first: usize, second: usize },
    #[error("the predecessors form a cycle through point {index}")]
    Cycle { index: usize },
    #[error(
        "point {index}: the correlations along its chain are not positive definite (pivot {pivot:.3e}); \
         the neighbour correlations are too strong to be a covariance"
    )]
    NotPositiveDefinite { index: usize, pivot: f64 },
}

/// Pivots d_i² below this are treated as a singular correlation matrix.
const MIN_PIVOT: f64 = 1e-10;

impl Whitening {
    /// The whitening of `n` points with correlations `links`: (point,
    /// predecessor, ρ). Links with ρ = 0 are dropped; a point has at most
    /// one predecessor and one successor.
    pub fn new(n: usize, links: &[(usize, usize, f64)]) -> Result<Self, WhiteningError> {
        let mut prev = vec![None; n];
        let mut next: Vec<Option<usize>> = vec![None; n];
        let mut rho = vec![0.0; n];
        for &(i, p, r) in links {
            if i >= n || p >= n {
                return Err(WhiteningError::OutOfRange { index: i, prev: p, n });
            }
            if !(r.is_finite() && r.abs() < 1.0) {
                return Err(WhiteningError::BadCorrelation { index: i, prev: p, value: r });
            }
            if r == 0.0 {
                continue;
            }
            if i == p || prev[i].is_some() {
                return Err(WhiteningError::NotAChain { index: i });
            }
            if let Some(first) = next[p] {
                return Err(WhiteningError::Branch { prev: p, first, second: i });
            }
            prev[i] = Some(p);
            next[p] = Some(i);
            rho[i] = r;
        }
        // Walk each chain from its head; a point never reached lies on a cycle.
        let mut order = Vec::with_capacity(n);
        let mut off = vec![0.0; n];
        let mut diag = vec![1.0; n];
        for head in (0..n).filter(|&i| prev[i].is_none()) {
            let mut cur = Some(head);
            while let Some(i) = cur {
                if let Some(p) = prev[i] {
                    let l = rho[i] / diag[p];
                    let pivot = 1.0 - l * l;
                    if pivot.is_nan() || pivot <= MIN_PIVOT {
                        return Err(WhiteningError::NotPositiveDefinite { index: i, pivot });
                    }
                    off[i] = l;
                    diag[i] = pivot.sqrt();
                }
                order.push(i);
                cur = next[i];
            }
        }
        if order.len() < n {
            let mut seen = vec![false; n];
            order.iter().for_each(|&i| seen[i] = true);
            let index = seen.iter().position(|s| !s).unwrap_or(0);
            return Err(WhiteningError::Cycle { index });
        }
        let pairs = prev.iter().filter(|p| p.is_some()).count();
        Ok(Whitening { n, order, prev, off, diag, pairs })
    }

    /// Number of points.
    pub fn n_points(&self) -> usize {
        self.n
    }

    /// Number of correlated neighbour pairs.
    pub fn n_pairs(&self) -> usize {
        self.pairs
    }

    /// z ← L⁻¹·z in place (`z.len()` must be `n_points`).
    pub fn apply(&self, z: &mut [f64]) {
        debug_assert_eq!(z.len(), self.n);
        for &i in &self.order {
            if let Some(p) = self.prev[i] {
                z[i] = (z[i] - self.off[i] * z[p]) / self.diag[i];
            }
        }
    }

    /// ln det R = 2·Σ ln d_i (for likelihood-based criteria).
    pub fn log_det(&self) -> f64 {
        2.0 * self.diag.iter().map(|d| d.ln()).sum::<f64>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    fn dense(n: usize, links: &[(usize, usize, f64)]) -> DMatrix<f64> {
        let mut r = DMatrix::identity(n, n);
        for &(i, p, v) in links {
            r[(i, p)] = v;
            r[(p, i)] = v;
        }
        r
    }

    #[test]
    fn whitened_quadratic_form_equals_the_dense_gls_cost() {
        // Two chains in scrambled order, one isolated point.
        let links = [(4, 0, -0.5), (2, 4, -0.45), (1, 5, 0.3), (6, 2, -0.49)];
        let n = 7;
        let w = Whitening::new(n, &links).unwrap();
        assert_eq!(w.n_pairs(), 4);
        let r = dense(n, &links);
        let z = DVector::from_fn(n, |i, _| (i as f64 * 1.7).sin() + 0.3);
        let exact = (z.transpose() * r.clone().try_inverse().unwrap() * &z)[(0, 0)];
        let mut u = z.as_slice().to_vec();
        w.apply(&mut u);
        let cost: f64 = u.iter().map(|v| v * v).sum();
        assert!((cost - exact).abs() < 1e-12 * exact, "{cost} vs {exact}");
        // L·Lᵀ = R: whitening each unit vector gives columns of L⁻¹, and
        // (L⁻¹)ᵀ(L⁻¹) = R⁻¹.
        let mut linv = DMatrix::zeros(n, n);
        for c in 0..n {
            let mut e = vec![0.0; n];
            e[c] = 1.0;
            w.apply(&mut e);
            linv.set_column(c, &DVector::from_vec(e));
        }
        let rinv = linv.transpose() * &linv;
        assert!((rinv * &r - DMatrix::identity(n, n)).amax() < 1e-12);
        assert!((w.log_det() - r.determinant().ln()).abs() < 1e-12);
    }

    #[test]
    fn differences_of_independent_values_are_whitened_exactly() {
        // Δ_k = v_{k+1} − v_k of unit-variance v: ρ = −1/2 exactly, and the
        // GLS cost of Δ is the cost of the v's projected on the differences.
        let n = 30;
        let links: Vec<_> = (1..n).map(|i| (i, i - 1, -0.5)).collect();
        let w = Whitening::new(n, &links).unwrap();
        let r = dense(n, &links);
        assert!(r.clone().cholesky().is_some());
        let z = DVector::from_fn(n, |i, _| ((i * i) as f64 * 0.37).cos());
        let exact = (z.transpose() * r.try_inverse().unwrap() * &z)[(0, 0)];
        let mut u = z.as_slice().to_vec();
        w.apply(&mut u);
        let cost: f64 = u.iter().map(|v| v * v).sum();
        assert!((cost - exact).abs() < 1e-9 * exact);
    }

    #[test]
    fn no_links_is_the_identity() {
        let w = Whitening::new(3, &[(1, 0, 0.0)]).unwrap();
        assert_eq!(w.n_pairs(), 0);
        let mut z = vec![1.0, 2.0, 3.0];
        w.apply(&mut z);
        assert_eq!(z, [1.0, 2.0, 3.0]);
    }

    #[test]
    fn bad_correlations_are_errors() {
        assert!(matches!(Whitening::new(2, &[(1, 0, 1.0)]), Err(WhiteningError::BadCorrelation { .. })));
        assert!(matches!(Whitening::new(2, &[(1, 0, f64::NAN)]), Err(WhiteningError::BadCorrelation { .. })));
        assert!(matches!(Whitening::new(2, &[(1, 2, 0.1)]), Err(WhiteningError::OutOfRange { .. })));
        assert!(matches!(Whitening::new(2, &[(1, 1, 0.1)]), Err(WhiteningError::NotAChain { index: 1 })));
        assert!(matches!(
            Whitening::new(3, &[(1, 0, 0.1), (2, 0, 0.1)]),
            Err(WhiteningError::Branch { prev: 0, first: 1, second: 2 })
        ));
        assert!(matches!(Whitening::new(2, &[(1, 0, 0.1), (0, 1, 0.1)]), Err(WhiteningError::Cycle { .. })));
        // Each |ρ| < 1, but the chain is not positive definite (ρ = 0.9 > 1/(2·cos(π/5)) ≈ 0.62).
        let links: Vec<_> = (1..4).map(|i| (i, i - 1, 0.9)).collect();
        assert!(matches!(Whitening::new(4, &links), Err(WhiteningError::NotPositiveDefinite { .. })));
    }
}
