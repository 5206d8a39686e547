//! A chain's latent regressors eliminated in O(K): the augmented
//! (Karush–Kuhn–Tucker) system of the chain's weighted least squares, which
//! is block-tridiagonal where the normal matrix is dense.
//!
//! The damped Gauss–Newton step δ of the latent regressors for residual
//! columns f solves (JᵀV⁻¹J + μM)δ = JᵀV⁻¹f, J block-diagonal (one 8 × 4 block
//! per pulse), V the chain's block-tridiagonal noise covariance: V⁻¹ is dense,
//! so is JᵀV⁻¹J, and a dense Cholesky of it costs O(K³). The same δ, with
//! x = V⁻¹(f − Jδ), solves
//!
//! ```text
//! [ V    J  ] [x]   [f]
//! [ Jᵀ  −μM ] [δ] = [0]
//! ```
//!
//! and with the unknowns ordered pulse by pulse, (x_k, δ_k), this matrix is
//! block-tridiagonal with 12 × 12 blocks P_k = [[D_k, J_k], [J_kᵀ, −μM_k]] and
//! the lag blocks E_k = Cov(m_k, m_{k−1}) coupling x_k to x_{k−1}. Block
//! elimination from the first pulse on (the block Thomas algorithm) replaces
//! D_k by A_k = D_k − E_k W_{k−1} E_kᵀ, W the (x, x) block of the previous
//! pivot's inverse; each pivot is solved through A_k's Cholesky factor and the
//! 4 × 4 Schur complement S_k = μM_k + J_kᵀA_k⁻¹J_k. Both stay positive
//! definite (A_k ⪰ D_k − E_k·A_{k−1}⁻¹·E_kᵀ, the pivot of V's own block
//! Cholesky, whenever J_k has full column rank), so no pivoting is needed.
//!
//! * The projected precision Π = V⁻¹ − V⁻¹J(JᵀV⁻¹J + μM)⁻¹JᵀV⁻¹ is the x part
//!   of the solution: Gᵀx = GᵀΠf is the Schur complement of the globals for
//!   G = f.
//! * det of the augmented matrix = det V · det(JᵀV⁻¹J + μM) = Π det A_k ·
//!   det S_k, so log det(JᵀV⁻¹J + μM) = Σ (log det A_k + log det S_k) − log
//!   det V ([`ChainKkt::log_det_pivots`]).
//! * The damping M is diag(J_kᵀA_k⁻¹J_k) pulse by pulse (Marquardt's scaling
//!   with the chain's marginal precision in place of V⁻¹'s diagonal block).

use nalgebra::{Cholesky, Const, DMatrix, SMatrix, SVector};

use super::linalg::Block;
use super::model::N_LATENT;
use crate::pulses::N_JOINT;

/// ∂m/∂ξ of one pulse.
pub type LatentJacobian = SMatrix<f64, N_JOINT, N_LATENT>;

type V8 = SVector<f64, N_JOINT>;
type V4 = SVector<f64, N_LATENT>;

/// The factored augmented system of one chain.
#[derive(Debug, Clone)]
pub struct ChainKkt<'a> {
    a: Vec<Cholesky<f64, Const<N_JOINT>>>,
    s: Vec<Cholesky<f64, Const<N_LATENT>>>,
    /// A_k⁻¹J_k.
    aj: Vec<LatentJacobian>,
    j: &'a [LatentJacobian],
    /// E_k (index k; e[0] unused).
    e: &'a [Block],
    /// Σ log det A_k + Σ log det S_k.
    pub log_det_pivots: f64,
}

impl<'a> ChainKkt<'a> {
    /// Factor the chain with noise blocks `d` (Cov(m_k)), `e` (Cov(m_k,
    /// m_{k−1}); e[0] ignored), latent Jacobians `j` and damping μ ≥ 0.
    /// `None` where a pivot is not positive definite (a latent Jacobian
    /// without full rank, or non-finite values).
    pub fn new(d: &[Block], e: &'a [Block], j: &'a [LatentJacobian], mu: f64) -> Option<Self> {
        let k = d.len();
        let mut out = ChainKkt {
            a: Vec::with_capacity(k),
            s: Vec::with_capacity(k),
            aj: Vec::with_capacity(k),
            j,
            e,
            log_det_pivots: 0.0,
        };
        let mut w_prev = Block::zeros();
        for i in 0..k {
            let mut a = d[i];
            if i > 0 {
                a -= e[i] * w_prev * e[i].transpose();
            }
            let a = (a + a.transpose()) * 0.5;
            let ac = a.cholesky()?;
            let aj = ac.solve(&j[i]);
            let s = j[i].transpose() * aj;
            let mut s = (s + s.transpose()) * 0.5;
            for q in 0..N_LATENT {
                s[(q, q)] *= 1.0 + mu;
            }
            let sc = s.cholesky()?;
            out.log_det_pivots += 2.0 * ac.l().diagonal().iter().map(|v| v.ln()).sum::<f64>()
                + 2.0 * sc.l().diagonal().iter().map(|v| v.ln()).sum::<f64>();
            // W = A⁻¹ − A⁻¹J S⁻¹ JᵀA⁻¹, the (x, x) block of the pivot's inverse.
            w_prev = ac.inverse() - aj * sc.solve(&aj.transpose());
            out.a.push(ac);
            out.s.push(sc);
            out.aj.push(aj);
        }
        if !out.log_det_pivots.is_finite() {
            return None;
        }
        Some(out)
    }

    /// Number of pulses.
    pub fn len(&self) -> usize {
        self.a.len()
    }

    /// A chain of no pulses.
    pub fn is_empty(&self) -> bool {
        self.a.is_empty()
    }

    /// The pivot's inverse applied to (f, 0): (x, δ).
    fn pivot_solve(&self, k: usize, f: &V8) -> (V8, V4) {
        let t = self.a[k].solve(f);
        let y = self.s[k].solve(&(self.j[k].transpose() * t));
        (t - self.aj[k] * y, y)
    }

    /// Solve the augmented system for every column of `f` (8K rows, the δ
    /// part of the right-hand side zero): (x = V⁻¹(f − Jδ), 8K rows; δ, 4K
    /// rows).
    pub fn solve(&self, f: &DMatrix<f64>) -> (DMatrix<f64>, DMatrix<f64>) {
        let n = self.len();
        let nc = f.ncols();
        let mut x = DMatrix::zeros(N_JOINT * n, nc);
        let mut y = DMatrix::zeros(N_LATENT * n, nc);
        let mut qx = vec![V8::zeros(); n];
        let mut qy = vec![V4::zeros(); n];
        for c in 0..nc {
            // Forward: q_k = P_k⁻¹(f_k − E_k q_{k−1,x}).
            for k in 0..n {
                let mut z = V8::from_fn(|i, _| f[(N_JOINT * k + i, c)]);
                if k > 0 {
                    z -= self.e[k] * qx[k - 1];
                }
                (qx[k], qy[k]) = self.pivot_solve(k, &z);
            }
            // Backward: x_k = q_k − P_k⁻¹(E_{k+1}ᵀ x_{k+1,x}, 0).
            for k in (0..n).rev() {
                if k + 1 < n {
                    let next = qx[k + 1];
                    let (bx, by) = self.pivot_solve(k, &(self.e[k + 1].transpose() * next));
                    qx[k] -= bx;
                    qy[k] -= by;
                }
                for i in 0..N_JOINT {
                    x[(N_JOINT * k + i, c)] = qx[k][i];
                }
                for q in 0..N_LATENT {
                    y[(N_LATENT * k + q, c)] = qy[k][q];
                }
            }
        }
        (x, y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A test chain: noise blocks D, E, latent Jacobians, and the dense V and J.
    type TestChain = (Vec<Block>, Vec<Block>, Vec<LatentJacobian>, DMatrix<f64>, DMatrix<f64>);

    fn chain(k: usize) -> TestChain {
        let mut d = Vec::new();
        let mut e = Vec::new();
        let mut j = Vec::new();
        for p in 0..k {
            let a = Block::from_fn(|r, c| ((r * 7 + c * 3 + p) % 5) as f64 * 0.1 + if r == c { 2.0 } else { 0.0 });
            d.push(a * a.transpose() + Block::identity());
            e.push(Block::from_fn(|r, c| ((r + 2 * c + p) % 3) as f64 * 0.3 - 0.25));
            j.push(LatentJacobian::from_fn(
                |r, q| if r == q { 1.0 } else { ((r * 3 + q * 5 + p) % 7) as f64 * 0.2 - 0.5 },
            ));
        }
        let n = N_JOINT * k;
        let mut v = DMatrix::zeros(n, n);
        let mut jd = DMatrix::zeros(n, N_LATENT * k);
        for p in 0..k {
            v.view_mut((N_JOINT * p, N_JOINT * p), (N_JOINT, N_JOINT)).copy_from(&d[p]);
            jd.view_mut((N_JOINT * p, N_LATENT * p), (N_JOINT, N_LATENT)).copy_from(&j[p]);
            if p > 0 {
                v.view_mut((N_JOINT * p, N_JOINT * (p - 1)), (N_JOINT, N_JOINT)).copy_from(&e[p]);
                v.view_mut((N_JOINT * (p - 1), N_JOINT * p), (N_JOINT, N_JOINT)).copy_from(&e[p].transpose());
            }
        }
        (d, e, j, v, jd)
    }

    /// δ, x and the log-determinant agree with the dense normal equations,
    /// damped and undamped.
    #[test]
    fn matches_dense_normal_equations() {
        let k = 6;
        let (d, e, j, v, jd) = chain(k);
        let vc = v.clone().cholesky().expect("V is positive definite");
        let log_det_v = 2.0 * vc.l().diagonal().iter().map(|x| x.ln()).sum::<f64>();
        let f = DMatrix::from_fn(N_JOINT * k, 3, |r, c| ((r * 5 + c * 11) % 7) as f64 - 3.0);
        let vinv_j = vc.solve(&jd);
        let a = jd.transpose() * &vinv_j;
        for mu in [0.0, 0.3] {
            let kkt = ChainKkt::new(&d, &e, &j, mu).expect("positive definite");
            // The damping M: diag(J_kᵀA_k⁻¹J_k), read back from the factor.
            let mut m = DMatrix::zeros(N_LATENT * k, N_LATENT * k);
            for p in 0..k {
                let jaj = j[p].transpose() * kkt.aj[p];
                for q in 0..N_LATENT {
                    m[(N_LATENT * p + q, N_LATENT * p + q)] = mu * jaj[(q, q)];
                }
            }
            let am = &a + &m;
            let amc = am.clone().cholesky().unwrap();
            let want_y = amc.solve(&(vinv_j.transpose() * &f));
            let want_x = vc.solve(&(&f - &jd * &want_y));
            let (x, y) = kkt.solve(&f);
            assert!((&y - &want_y).abs().max() < 1e-9 * want_y.abs().max(), "δ at μ = {mu}");
            assert!((&x - &want_x).abs().max() < 1e-9 * want_x.abs().max(), "x at μ = {mu}");
            let want_ld = 2.0 * amc.l().diagonal().iter().map(|x| x.ln()).sum::<f64>();
            assert!((kkt.log_det_pivots - log_det_v - want_ld).abs() < 1e-9, "log det at μ = {mu}");
        }
        // Π = V⁻¹ − V⁻¹J A⁻¹ JᵀV⁻¹ at μ = 0: fᵀx is the projected quadratic form.
        let kkt = ChainKkt::new(&d, &e, &j, 0.0).unwrap();
        let (x, _) = kkt.solve(&f);
        let pi = vc.inverse() - &vinv_j * a.cholesky().unwrap().inverse() * vinv_j.transpose();
        let want = f.transpose() * pi * &f;
        assert!((f.transpose() * x - &want).abs().max() < 1e-9 * want.abs().max());
    }

    /// A latent Jacobian without full column rank is refused.
    #[test]
    fn rank_deficient_jacobian_is_refused() {
        let (d, e, mut j, _, _) = chain(3);
        j[1] = LatentJacobian::zeros();
        assert!(ChainKkt::new(&d, &e, &j, 0.0).is_none());
    }
}
