//! The block Cholesky factor of a chain's block-tridiagonal noise covariance,
//! and whitening with it.
//!
//! V has the 8×8 blocks D_k = Cov(m_k) on the diagonal and E_k =
//! Cov(m_k, m_{k−1}) below it. Its Cholesky factor L is lower
//! block-bidiagonal: L_{k,k−1} = E_k·L_{k−1,k−1}⁻ᵀ and L_kk·L_kkᵀ =
//! D_k − L_{k,k−1}·L_{k,k−1}ᵀ, so factoring and whitening (y = L⁻¹x, by
//! y_k = L_kk⁻¹(x_k − L_{k,k−1}·y_{k−1})) cost O(K) in the chain length, and
//! log det V = 2·Σ log diag L_kk.

use nalgebra::{DMatrix, SMatrix};

use crate::pulses::{JointBlock, N_JOINT};

pub type Block = SMatrix<f64, N_JOINT, N_JOINT>;

/// Convert a row-major joint block.
pub fn block(b: &JointBlock) -> Block {
    Block::from_fn(|i, j| b[i][j])
}

/// The factor of one chain.
#[derive(Debug, Clone)]
pub struct BlockCholesky {
    /// The blocks factored: D_k, and E_k (index k; e[0] unused).
    pub d: Vec<Block>,
    pub e: Vec<Block>,
    diag: Vec<Block>,
    /// L_{k,k−1} for k ≥ 1 (index k−1).
    sub: Vec<Block>,
    pub log_det: f64,
}

impl BlockCholesky {
    /// Factor the chain with diagonal blocks `d` and lag-1 blocks `e` (e[k]
    /// = Cov(m_k, m_{k−1}); e[0] is ignored). `None` when V is not positive
    /// definite.
    pub fn new(d: &[Block], e: &[Block]) -> Option<Self> {
        let mut diag: Vec<Block> = Vec::with_capacity(d.len());
        let mut sub = Vec::with_capacity(d.len().saturating_sub(1));
        let mut log_det = 0.0;
        for k in 0..d.len() {
            let mut dk = d[k];
            if k > 0 {
                // L_{k,k−1} = E_k L_{k−1,k−1}⁻ᵀ: solve L_{k−1,k−1} Xᵀ = E_kᵀ.
                let lt = diag[k - 1].solve_lower_triangular(&e[k].transpose())?;
                let l = lt.transpose();
                dk -= l * l.transpose();
                sub.push(l);
            }
            let dk = (dk + dk.transpose()) * 0.5;
            let c = dk.cholesky()?;
            let l = c.l();
            log_det += 2.0 * l.diagonal().iter().map(|v| v.ln()).sum::<f64>();
            if !log_det.is_finite() {
                return None;
            }
            diag.push(l);
        }
        Some(BlockCholesky { d: d.to_vec(), e: e.to_vec(), diag, sub, log_det })
    }

    /// Number of pulses.
    pub fn len(&self) -> usize {
        self.diag.len()
    }

    /// A chain of no pulses.
    pub fn is_empty(&self) -> bool {
        self.diag.is_empty()
    }

    /// y = L⁻¹x in place for every column of `x` (8K rows).
    pub fn whiten(&self, x: &mut DMatrix<f64>) {
        let ncol = x.ncols();
        let mut prev = SMatrix::<f64, N_JOINT, 1>::zeros();
        for c in 0..ncol {
            for k in 0..self.len() {
                let mut v = SMatrix::<f64, N_JOINT, 1>::from_fn(|i, _| x[(N_JOINT * k + i, c)]);
                if k > 0 {
                    v -= self.sub[k - 1] * prev;
                }
                let y = self.diag[k].solve_lower_triangular(&v).unwrap_or(v);
                for i in 0..N_JOINT {
                    x[(N_JOINT * k + i, c)] = y[i];
                }
                prev = y;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The factor agrees with a dense Cholesky of the assembled V: whitened
    /// vectors have the same norm xᵀV⁻¹x, and the log-determinants agree.
    #[test]
    fn matches_dense_cholesky() {
        let k = 5;
        let mut d = Vec::new();
        let mut e = Vec::new();
        for j in 0..k {
            let a = Block::from_fn(|r, c| ((r * 7 + c * 3 + j) % 5) as f64 * 0.1 + if r == c { 2.0 } else { 0.0 });
            d.push(a * a.transpose() + Block::identity());
            e.push(Block::from_fn(|r, c| ((r + 2 * c + j) % 3) as f64 * 0.15 - 0.1));
        }
        let f = BlockCholesky::new(&d, &e).unwrap();
        let n = N_JOINT * k;
        let mut v = DMatrix::zeros(n, n);
        for j in 0..k {
            v.view_mut((N_JOINT * j, N_JOINT * j), (N_JOINT, N_JOINT)).copy_from(&d[j]);
            if j > 0 {
                v.view_mut((N_JOINT * j, N_JOINT * (j - 1)), (N_JOINT, N_JOINT)).copy_from(&e[j]);
                v.view_mut((N_JOINT * (j - 1), N_JOINT * j), (N_JOINT, N_JOINT)).copy_from(&e[j].transpose());
            }
        }
        let dense = v.clone().cholesky().unwrap();
        let want_logdet = 2.0 * dense.l().diagonal().iter().map(|x| x.ln()).sum::<f64>();
        assert!((f.log_det - want_logdet).abs() < 1e-10);
        let x = DMatrix::from_fn(n, 2, |r, c| ((r * 5 + c) % 7) as f64 - 3.0);
        let mut y = x.clone();
        f.whiten(&mut y);
        let want = x.transpose() * dense.solve(&x);
        let got = y.transpose() * &y;
        assert!((got - want).abs().max() < 1e-9);
    }
}
