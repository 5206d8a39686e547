//! Uncertainty of the criteria: the delta method with the full covariance of
//! the four slopes, and a seeded Monte Carlo that also gives the probability
//! of each verdict.
//!
//! The slopes are ordered [b_θ^(m,s), b_s^(m,s), b_θ^(L,s), b_s^(L,s)]; the
//! covariance is 4×4 (block-diagonal when c_m_s and c_L_s were fitted
//! separately). The delta method linearises each quantity q(b) at the
//! estimate, Var q ≈ ∇qᵀ Σ ∇q, with ∇q by central differences of the robust
//! eigenvalue path. It is accurate when the relative errors are small; δ
//! balances two nearly equal terms, so for real data the Monte Carlo spread and
//! P(verdict) are the honest summary.

use nalgebra::{Matrix4, SymmetricEigen, Vector4};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::Serialize;

use super::{Analysis, Drive, PlaneSlopes, Verdict};

/// Monte Carlo settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UncertaintyOptions {
    pub samples: usize,
    pub seed: u64,
}

impl Default for UncertaintyOptions {
    fn default() -> Self {
        UncertaintyOptions { samples: 20_000, seed: 20_111 }
    }
}

/// One derived quantity with its uncertainty.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Estimate {
    pub value: f64,
    /// Delta-method standard error.
    pub stderr: f64,
    /// value ± 1.96·stderr.
    pub ci95: [f64; 2],
    pub mc_mean: f64,
    pub mc_std: f64,
    /// Monte Carlo 2.5%, 16%, 50%, 84%, 97.5% quantiles.
    pub mc_quantiles: [f64; 5],
    /// Fraction of Monte Carlo draws where the quantity is defined (T needs ω > 0).
    pub mc_defined_fraction: f64,
}

/// Uncertainty of the criteria and the verdict probabilities.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Uncertainty {
    pub delta: Estimate,
    pub epsilon: Estimate,
    pub kappa_per_s: Estimate,
    pub omega_rad_per_s: Estimate,
    /// `None` when the estimate itself has ω = 0.
    pub period_s: Option<Estimate>,
    pub p_beam_riding: f64,
    pub p_unstable_oscillatory: f64,
    pub p_unstable_divergent: f64,
    pub p_marginal: f64,
    pub mc_samples: usize,
    pub mc_seed: u64,
    /// Covariance of [b_θ^(m,s), b_s^(m,s), b_θ^(L,s), b_s^(L,s)] used.
    pub slope_covariance: [[f64; 4]; 4],
}

fn quantities(s: &PlaneSlopes, drive: &Drive) -> ([f64; 4], Option<f64>, Verdict) {
    let an = Analysis::new(s, drive);
    ([an.delta, an.epsilon, an.kappa_per_s, an.omega_rad_per_s], an.period_s, an.verdict)
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let pos = q * (sorted.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64)
}

fn summarise(value: f64, grad: &Vector4<f64>, cov: &Matrix4<f64>, draws: &mut [f64], n_total: usize) -> Estimate {
    let var = (grad.transpose() * cov * grad)[(0, 0)].max(0.0);
    let se = var.sqrt();
    draws.sort_by(f64::total_cmp);
    let n = draws.len().max(1) as f64;
    let mean = draws.iter().sum::<f64>() / n;
    let std = (draws.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0)).sqrt();
    Estimate {
        value,
        stderr: se,
        ci95: [value - 1.96 * se, value + 1.96 * se],
        mc_mean: mean,
        mc_std: std,
        mc_quantiles: [0.025, 0.16, 0.5, 0.84, 0.975].map(|q| quantile(draws, q)),
        mc_defined_fraction: draws.len() as f64 / n_total.max(1) as f64,
    }
}

/// A square root L of a positive semi-definite Σ with L·Lᵀ = Σ (eigen-based,
/// so exact zeros and rank deficiency are fine).
fn psd_sqrt(cov: &Matrix4<f64>) -> Matrix4<f64> {
    let eig = SymmetricEigen::new(*cov);
    let mut l = eig.eigenvectors;
    for j in 0..4 {
        let s = eig.eigenvalues[j].max(0.0).sqrt();
        for i in 0..4 {
            l[(i, j)] *= s;
        }
    }
    l
}

/// Propagate the slope covariance to δ, ε, κ, ω, T, and estimate
/// P(verdict) by Monte Carlo.
pub fn propagate(slopes: &PlaneSlopes, cov: [[f64; 4]; 4], drive: &Drive, opts: &UncertaintyOptions) -> Uncertainty {
    let cov_m = Matrix4::from_fn(|i, j| 0.5 * (cov[i][j] + cov[j][i]));
    let x0 = slopes.to_array();
    let (q0, t0, _) = quantities(slopes, drive);

    // Delta method: central differences with steps small against σ_i.
    let mut grads = [Vector4::<f64>::zeros(); 5];
    for i in 0..4 {
        let sd = cov_m[(i, i)].max(0.0).sqrt();
        if sd == 0.0 {
            continue;
        }
        let h = 1e-4 * sd;
        let (mut xp, mut xm) = (x0, x0);
        xp[i] += h;
        xm[i] -= h;
        let (qp, tp, _) = quantities(&PlaneSlopes::from_array(xp), drive);
        let (qm, tm, _) = quantities(&PlaneSlopes::from_array(xm), drive);
        for k in 0..4 {
            grads[k][i] = (qp[k] - qm[k]) / (2.0 * h);
        }
        if let (Some(tp), Some(tm)) = (tp, tm) {
            grads[4][i] = (tp - tm) / (2.0 * h);
        }
    }

    // Monte Carlo.
    let l = psd_sqrt(&cov_m);
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    let n = opts.samples.max(2);
    let mut draws: [Vec<f64>; 5] = Default::default();
    let mut counts = [0usize; 4];
    for _ in 0..n {
        let z = Vector4::from_fn(|_, _| rng.sample::<f64, _>(StandardNormal));
        let x = Vector4::from(x0) + l * z;
        let (q, t, v) = quantities(&PlaneSlopes::from_array([x[0], x[1], x[2], x[3]]), drive);
        for k in 0..4 {
            draws[k].push(q[k]);
        }
        if let Some(t) = t {
            draws[4].push(t);
        }
        counts[match v {
            Verdict::BeamRiding => 0,
            Verdict::UnstableOscillatory => 1,
            Verdict::UnstableDivergent => 2,
            Verdict::Marginal => 3,
        }] += 1;
    }
    let [d_delta, d_eps, d_kappa, d_omega, d_t] = &mut draws;
    let frac = |c: usize| c as f64 / n as f64;
    Uncertainty {
        delta: summarise(q0[0], &grads[0], &cov_m, d_delta, n),
        epsilon: summarise(q0[1], &grads[1], &cov_m, d_eps, n),
        kappa_per_s: summarise(q0[2], &grads[2], &cov_m, d_kappa, n),
        omega_rad_per_s: summarise(q0[3], &grads[3], &cov_m, d_omega, n),
        period_s: t0.map(|t| summarise(t, &grads[4], &cov_m, d_t, n)),
        p_beam_riding: frac(counts[0]),
        p_unstable_oscillatory: frac(counts[1]),
        p_unstable_divergent: frac(counts[2]),
        p_marginal: frac(counts[3]),
        mc_samples: n,
        mc_seed: opts.seed,
        slope_covariance: cov,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::units::*;

    fn paper() -> (PlaneSlopes, Drive) {
        (
            PlaneSlopes {
                b_theta_m: n_per_mw_deg_to_si(-2.0),
                b_s_m: n_per_mw_mm_to_si(-0.4),
                b_theta_l: mnm_per_mw_deg_to_si(-70.0),
                b_s_l: mnm_per_mw_mm_to_si(20.0),
            },
            Drive { mass_kg: 0.07, inertia_kg_m2: 1e-4, power_w: 2750.0 },
        )
    }

    fn cov_with_rel(s: &PlaneSlopes, rel: f64, rho: f64) -> [[f64; 4]; 4] {
        let x = s.to_array();
        let sd: Vec<f64> = x.iter().map(|v| rel * v.abs()).collect();
        let mut c = [[0.0; 4]; 4];
        for i in 0..4 {
            c[i][i] = sd[i] * sd[i];
        }
        // Within-field correlation (b_θ, b_s of the same fit).
        c[0][1] = rho * sd[0] * sd[1];
        c[1][0] = c[0][1];
        c[2][3] = -rho * sd[2] * sd[3];
        c[3][2] = c[2][3];
        c
    }

    #[test]
    fn delta_method_matches_monte_carlo_for_small_errors() {
        let (s, d) = paper();
        // 0.5% relative errors with correlations: the linearisation is good,
        // so the delta-method σ and the Monte Carlo spread agree within 10%.
        let u = propagate(&s, cov_with_rel(&s, 0.005, 0.4), &d, &UncertaintyOptions { samples: 20_000, seed: 7 });
        for (name, e) in [("delta", u.delta), ("epsilon", u.epsilon), ("kappa", u.kappa_per_s)] {
            let r = e.mc_std / e.stderr;
            assert!((r - 1.0).abs() < 0.10, "{name}: mc {} vs delta {}", e.mc_std, e.stderr);
        }
        let t = u.period_s.unwrap();
        assert!((t.mc_std / t.stderr - 1.0).abs() < 0.10);
        assert_eq!(u.p_unstable_oscillatory, 1.0);
    }

    #[test]
    fn delta_method_variance_of_delta_matches_analytic_gradient() {
        // δ = (a−d)² + 4bc with a = b_s^m/m, b = b_θ^m/m, c = b_s^L/J, d = b_θ^L/J.
        let (s, d) = paper();
        let cov = cov_with_rel(&s, 0.01, 0.3);
        let u = propagate(&s, cov, &d, &UncertaintyOptions { samples: 100, seed: 1 });
        let (m, j) = (d.mass_kg, d.inertia_kg_m2);
        let (a, b, c, dd) = (s.b_s_m / m, s.b_theta_m / m, s.b_s_l / j, s.b_theta_l / j);
        // ∂δ/∂[b_θ^m, b_s^m, b_θ^L, b_s^L]
        let g = [4.0 * c / m, 2.0 * (a - dd) / m, -2.0 * (a - dd) / j, 4.0 * b / j];
        let mut var = 0.0;
        for i in 0..4 {
            for k in 0..4 {
                var += g[i] * cov[i][k] * g[k];
            }
        }
        assert!((u.delta.stderr - var.sqrt()).abs() < 1e-6 * var.sqrt());
    }

    #[test]
    fn probabilities_sum_to_one_and_are_seeded() {
        let (s, d) = paper();
        let cov = cov_with_rel(&s, 0.3, 0.0);
        let o = UncertaintyOptions { samples: 4000, seed: 99 };
        let u1 = propagate(&s, cov, &d, &o);
        let u2 = propagate(&s, cov, &d, &o);
        assert_eq!(u1, u2);
        let sum = u1.p_beam_riding + u1.p_unstable_oscillatory + u1.p_unstable_divergent + u1.p_marginal;
        assert!((sum - 1.0).abs() < 1e-12);
        // With 30% errors δ straddles zero: both signs occur.
        assert!(u1.p_unstable_oscillatory > 0.05 && u1.p_unstable_oscillatory < 0.95);
    }
}
