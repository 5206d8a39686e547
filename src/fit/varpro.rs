//! Variable-projection start values for the Lorentz models, Eqs. (18)/(21).
//!
//! Once the widths w are fixed, the models are linear in the b's: the best
//! b's are a linear least-squares solution (nalgebra SVD), and the residual
//! sum of squares is a function of the widths alone. [`grid_start`] scans a
//! grid of widths (including w = 0, undamped) for the smallest projected RSS;
//! its b's and widths are the start of the Levenberg–Marquardt refinement.
//! No start value is asked of the user.

use nalgebra::{DMatrix, DVector};

use crate::fit::Problem;
use crate::fit::models::LorentzProblem;

/// Scaled widths w = (s/σ)² tried for each free width (s is the RMS of the
/// width coordinate, see [`crate::fit::models`]).
#[derive(Debug, Clone, PartialEq)]
pub struct WidthGrid {
    pub values: Vec<f64>,
    /// At most this many rows (evenly strided) enter the grid scan; the final
    /// linear solve at the best grid point uses all rows.
    pub max_rows: usize,
}

impl Default for WidthGrid {
    /// σ ∈ {∞, 4s, 2s, s, s/2}: undamped, then widths from four RMS to half
    /// an RMS of the data.
    fn default() -> Self {
        WidthGrid { values: vec![0.0, 1.0 / 16.0, 0.25, 1.0, 4.0], max_rows: 160 }
    }
}

/// The best grid point.
#[derive(Debug, Clone, PartialEq)]
pub struct Start {
    /// Scaled linear parameters β.
    pub beta: Vec<f64>,
    /// All J scaled widths (fixed ones at their fixed value).
    pub w: Vec<f64>,
    /// Weighted residual sum of squares at the start (scaled units).
    pub rss: f64,
    /// Grid points scanned.
    pub grid_points: usize,
}

/// The linear least-squares β for fixed widths `w` (all J), over all rows,
/// by SVD of the weighted (and, with row correlations, whitened) design;
/// returns (β, weighted RSS). Rank-deficient designs get the minimum-norm
/// solution.
pub fn linear_solve(p: &LorentzProblem, w: &[f64]) -> (Vec<f64>, f64) {
    let (n, k) = (p.n_points(), p.n_linear());
    let (wt, y) = (p.weights(), p.data());
    let mut m = DMatrix::zeros(n, k);
    let mut rhs = DVector::zeros(n);
    for (i, (a, q)) in p.rows().enumerate() {
        let den: f64 = q.iter().zip(w).map(|(q, w)| 1.0 + w * q).product();
        let s = wt.map_or(1.0, |v| v[i]);
        for (c, ac) in a.iter().enumerate() {
            m[(i, c)] = s * ac / den;
        }
        rhs[i] = s * y[i];
    }
    if let Some(l) = p.whitening() {
        for col in m.as_mut_slice().chunks_exact_mut(n) {
            l.apply(col);
        }
        l.apply(rhs.as_mut_slice());
    }
    let svd = m.clone().svd(true, true);
    let tol = f64::EPSILON * n.max(k) as f64 * svd.singular_values.max();
    let beta = svd.solve(&rhs, tol).map(|b| b.column(0).iter().copied().collect()).unwrap_or_else(|_| vec![0.0; k]);
    let r = &m * DVector::from_column_slice(&beta) - rhs;
    (beta, r.norm_squared())
}

/// Projected RSS yᵀy − bᵀ(Aᵀy) of the K×K normal equations (packed lower
/// triangle `ata`, row c at c(c+1)/2), by Cholesky; `None` when the matrix is
/// not numerically positive definite (the caller falls back to an SVD).
fn cholesky_rss(k: usize, ata: &[f64], aty: &[f64], yy: f64) -> Option<f64> {
    let mut l = [0.0; 16];
    let at = |c: usize, e: usize| ata[c * (c + 1) / 2 + e];
    let dmax = (0..k).map(|c| at(c, c)).fold(0.0, f64::max);
    for c in 0..k {
        for e in 0..=c {
            let mut v = at(c, e);
            for f in 0..e {
                v -= l[c * 4 + f] * l[e * 4 + f];
            }
            if c == e {
                if v.is_nan() || v <= 1e-12 * dmax {
                    return None;
                }
                l[c * 4 + c] = v.sqrt();
            } else {
                l[c * 4 + e] = v / l[e * 4 + e];
            }
        }
    }
    // RSS = yᵀy − ‖L⁻¹ Aᵀy‖².
    let mut z = [0.0; 4];
    let mut zz = 0.0;
    for c in 0..k {
        let mut v = aty[c];
        for f in 0..c {
            v -= l[c * 4 + f] * z[f];
        }
        z[c] = v / l[c * 4 + c];
        zz += z[c] * z[c];
    }
    Some(yy - zz)
}

/// Scan the width grid (free widths only) for the smallest projected RSS.
///
/// Each grid point solves the K×K normal equations of a row subsample
/// (Cholesky; an SVD pseudo-inverse where the design is rank-deficient, so
/// that constant inputs do not fail); the winner is re-solved on all rows
/// with [`linear_solve`]. The scan ignores row correlations (a subsample
/// breaks the chains; the scan only needs a good start), the re-solve uses
/// them.
pub fn grid_start(p: &LorentzProblem, grid: &WidthGrid) -> Start {
    let (n, k, jn) = (p.n_points(), p.n_linear(), p.n_widths());
    let y = p.data();
    let free = p.free_widths();
    let fixed = p.fixed();
    let stride = n.div_ceil(grid.max_rows.max(1)).max(1);
    let rows: Vec<usize> = (0..n).step_by(stride).collect();
    let nr = rows.len();
    let wt = p.weights();
    // Sampled rows: regressors times weight, data times weight, and the
    // Lorentz factor of each fixed width folded into the regressors.
    let mut ar = Vec::with_capacity(nr * k);
    let mut yr = Vec::with_capacity(nr);
    for &i in &rows {
        let (a, q) = p.row(i);
        let s = wt.map_or(1.0, |v| v[i]);
        let base: f64 = (0..jn).filter_map(|j| fixed[j].map(|w| 1.0 + w * q[j])).product();
        ar.extend(a.iter().map(|x| s * x / base));
        yr.push(s * y[i]);
    }
    let yy: f64 = yr.iter().map(|v| v * v).sum();
    // 1/(1 + w·q) of each free width and grid value, per sampled row.
    let g = grid.values.len();
    let rows_ref = &rows;
    let inv: Vec<Vec<f64>> = free
        .iter()
        .flat_map(|&j| {
            grid.values.iter().map(move |w| rows_ref.iter().map(|&i| 1.0 / (1.0 + w * p.row(i).1[j])).collect())
        })
        .collect();
    let total = g.pow(free.len() as u32);
    let mut best: Option<(f64, Vec<usize>)> = None;
    let mut idx = vec![0usize; free.len()];
    let mut d = vec![1.0; nr];
    let nt = k * (k + 1) / 2;
    let mut ata = vec![0.0; nt];
    let mut aty = vec![0.0; k];
    for _ in 0..total {
        d.iter_mut().for_each(|v| *v = 1.0);
        for (f, gi) in idx.iter().enumerate() {
            for (dv, iv) in d.iter_mut().zip(&inv[f * g + gi]) {
                *dv *= iv;
            }
        }
        ata.iter_mut().for_each(|v| *v = 0.0);
        aty.iter_mut().for_each(|v| *v = 0.0);
        for ((a, yv), dd) in ar.chunks_exact(k).zip(&yr).zip(&d) {
            let mut t = 0;
            for c in 0..k {
                let ac = a[c] * dd;
                aty[c] += ac * yv;
                for ae in &a[..=c] {
                    ata[t] += ac * ae * dd;
                    t += 1;
                }
            }
        }
        let rss = if k <= 4 { cholesky_rss(k, &ata, &aty, yy) } else { None }.unwrap_or_else(|| {
            let m =
                DMatrix::from_fn(k, k, |c, e| if e <= c { ata[c * (c + 1) / 2 + e] } else { ata[e * (e + 1) / 2 + c] });
            let b = DVector::from_column_slice(&aty);
            let svd = m.svd(true, true);
            let tol = f64::EPSILON * 16.0 * svd.singular_values.max().max(f64::MIN_POSITIVE);
            svd.solve(&b, tol).map_or(yy, |x| yy - x.dot(&b))
        });
        if best.as_ref().is_none_or(|(r, _)| rss < *r) {
            best = Some((rss, idx.clone()));
        }
        // Next grid point (odometer).
        for v in idx.iter_mut() {
            *v += 1;
            if *v < g {
                break;
            }
            *v = 0;
        }
    }
    let best_idx = best.map(|(_, i)| i).unwrap_or_else(|| vec![0; free.len()]);
    let mut w: Vec<f64> = fixed.iter().map(|f| f.unwrap_or(0.0)).collect();
    for (f, &j) in free.iter().enumerate() {
        w[j] = grid.values.get(best_idx[f]).copied().unwrap_or(0.0);
    }
    let (beta, rss) = linear_solve(p, &w);
    Start { beta, w, rss, grid_points: total }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::coupling::PlaneField;
    use crate::fit::models::{Design, ModelKind};

    #[test]
    fn linear_solve_is_exact_for_undamped_data() {
        let n = 30;
        let th: Vec<f64> = (0..n).map(|i| 0.01 * (i as f64 - 15.0)).collect();
        let rs: Vec<f64> = (0..n).map(|i| 1e-3 * ((i * 7 % 11) as f64 - 5.0)).collect();
        let rk: Vec<f64> = (0..n).map(|i| 1e-3 * ((i * 5 % 13) as f64 - 6.0)).collect();
        let f = PlaneField { b_theta: -1e-4, b_s: -4e-4, b_k: 2e-4, ..Default::default() };
        let y: Vec<f64> = (0..n).map(|i| f.eval(th[i], rs[i], rk[i])).collect();
        let p = LorentzProblem::new(&Design::new(ModelKind::Plane, vec![th, rs, rk], y, None)).unwrap();
        let (beta, rss) = linear_solve(&p, &[0.0; 3]);
        assert!(rss < 1e-25, "{rss}");
        assert!((p.b_of(0, beta[0]) - f.b_theta).abs() < 1e-15);
        assert!((p.b_of(1, beta[1]) - f.b_s).abs() < 1e-15);
        assert!((p.b_of(2, beta[2]) - f.b_k).abs() < 1e-15);
    }

    #[test]
    fn grid_finds_the_damped_basin() {
        // Data generated exactly at a grid point: w = (1, 0, 1/4).
        let n = 200;
        let th: Vec<f64> = (0..n).map(|i| 0.05 * ((i * 37 % 101) as f64 / 50.0 - 1.0)).collect();
        let rs: Vec<f64> = (0..n).map(|i| 3e-3 * ((i * 53 % 97) as f64 / 48.0 - 1.0)).collect();
        let rk: Vec<f64> = (0..n).map(|i| 2e-3 * ((i * 29 % 89) as f64 / 44.0 - 1.0)).collect();
        let probe = LorentzProblem::new(&Design::new(
            ModelKind::Plane,
            vec![th.clone(), rs.clone(), rk.clone()],
            vec![1.0; n],
            None,
        ))
        .unwrap();
        let (st, sk) = (probe.width_scale[0], probe.width_scale[2]);
        let f = PlaneField {
            b_theta: -1e-4,
            b_s: -4e-4,
            b_k: 2e-4,
            sigma_theta: Some(st),
            sigma_s: None,
            sigma_k: Some(2.0 * sk),
        };
        let y: Vec<f64> = (0..n).map(|i| f.eval(th[i], rs[i], rk[i])).collect();
        let p = LorentzProblem::new(&Design::new(ModelKind::Plane, vec![th, rs, rk], y, None)).unwrap();
        let s = grid_start(&p, &WidthGrid::default());
        assert_eq!(s.grid_points, 125);
        assert_eq!(s.w, vec![1.0, 0.0, 0.25]);
        assert!(s.rss < 1e-20, "{}", s.rss);
        assert!((p.b_of(1, s.beta[1]) - f.b_s).abs() < 1e-12);
    }

    #[test]
    fn constant_inputs_do_not_fail() {
        let n = 20;
        let p = LorentzProblem::new(&Design::new(
            ModelKind::Plane,
            vec![vec![0.0; n], vec![1e-3; n], vec![0.0; n]],
            (0..n).map(|i| i as f64 * 1e-7).collect(),
            None,
        ))
        .unwrap();
        let s = grid_start(&p, &WidthGrid::default());
        assert!(s.beta.iter().all(|b| b.is_finite()) && s.rss.is_finite());
    }
}
