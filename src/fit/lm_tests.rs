//! Tests of [`super::fit`]: the engine and the statistics together.

use super::*;
use crate::fit::SigmaMode;
use nalgebra::DMatrix;
use statrs::distribution::{ContinuousCDF, StudentsT};

/// y = a + b·x, optionally weighted; linear, so every quantity has a closed form.
struct Line {
    x: Vec<f64>,
    y: Vec<f64>,
    w: Option<DVector<f64>>,
}

impl Problem for Line {
    fn param_names(&self) -> Vec<String> {
        vec!["a".into(), "b".into()]
    }
    fn n_points(&self) -> usize {
        self.x.len()
    }
    fn residuals(&self, p: &DVector<f64>, out: &mut DVector<f64>) {
        for i in 0..self.x.len() {
            out[i] = p[0] + p[1] * self.x[i] - self.y[i];
        }
    }
    fn jacobian(&self, _p: &DVector<f64>, out: &mut DMatrix<f64>) {
        for i in 0..self.x.len() {
            out[(i, 0)] = 1.0;
            out[(i, 1)] = self.x[i];
        }
    }
    fn weights(&self) -> Option<&DVector<f64>> {
        self.w.as_ref()
    }
}

/// Fixed pseudo-noise (sum ≠ 0, not orthogonal to x).
const NOISE: [f64; 12] = [0.31, -0.52, 0.12, 0.77, -0.24, -0.91, 0.45, 0.05, -0.38, 0.66, -0.13, 0.29];

fn line(weighted: bool) -> Line {
    let x: Vec<f64> = (0..12).map(|i| 0.5 * i as f64 - 1.0).collect();
    let y = x.iter().zip(NOISE).map(|(x, e)| 1.5 - 0.7 * x + e).collect();
    let w = weighted.then(|| DVector::from_iterator(12, (0..12).map(|i| 1.0 / (0.2 + 0.1 * i as f64))));
    Line { x, y, w }
}

/// Closed-form weighted least squares: params, (XᵀWX)⁻¹ and χ².
fn closed_form(l: &Line) -> ([f64; 2], [[f64; 2]; 2], f64) {
    let (mut s, mut sx, mut sxx, mut sy, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for i in 0..l.x.len() {
        let w2 = l.w.as_ref().map_or(1.0, |w| w[i] * w[i]);
        s += w2;
        sx += w2 * l.x[i];
        sxx += w2 * l.x[i] * l.x[i];
        sy += w2 * l.y[i];
        sxy += w2 * l.x[i] * l.y[i];
    }
    let det = s * sxx - sx * sx;
    let b = (s * sxy - sx * sy) / det;
    let a = (sxx * sy - sx * sxy) / det;
    let cov = [[sxx / det, -sx / det], [-sx / det, s / det]];
    let chi2 = (0..l.x.len())
        .map(|i| {
            let w2 = l.w.as_ref().map_or(1.0, |w| w[i] * w[i]);
            w2 * (a + b * l.x[i] - l.y[i]).powi(2)
        })
        .sum();
    ([a, b], cov, chi2)
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn straight_line_matches_closed_form_in_both_sigma_modes() {
    for weighted in [false, true] {
        let l = line(weighted);
        let (p, cov, chi2) = closed_form(&l);
        let n = l.x.len();
        for mode in [SigmaMode::ScaleByReducedChi2, SigmaMode::Absolute] {
            let opts = FitOptions::default().with_sigma_mode(mode);
            let r = fit(&l, &[0.0, 0.0], &opts).unwrap();
            assert!(r.termination.is_converged(), "{:?}", r.termination);
            assert_eq!((r.n_points, r.dof, r.rank), (n, n - 2, 2));
            assert!(rel(r.params[0], p[0]) < 1e-12 && rel(r.params[1], p[1]) < 1e-12);
            assert!(rel(r.chi2, chi2) < 1e-12);
            assert!(rel(r.reduced_chi2, chi2 / (n - 2) as f64) < 1e-12);
            let scale = if mode == SigmaMode::Absolute { 1.0 } else { chi2 / (n - 2) as f64 };
            for i in 0..2 {
                for j in 0..2 {
                    assert!(rel(r.covariance[i][j], scale * cov[i][j]) < 1e-10, "{mode:?} cov {i}{j}");
                }
                let se = r.stderr[i].unwrap();
                assert!(rel(se, (scale * cov[i][i]).sqrt()) < 1e-10);
                // Student-t with n − 2 = 10 dof at 95 %: t = 2.228138851986274.
                let (lo, hi) = r.t_interval[i].unwrap();
                assert!(rel(hi - r.params[i], 2.228138851986274 * se) < 1e-9);
                assert!(rel(r.params[i] - lo, 2.228138851986274 * se) < 1e-9);
            }
            let rho = cov[0][1] / (cov[0][0] * cov[1][1]).sqrt();
            assert!(rel(r.correlation[0][1], rho) < 1e-10);
            assert_eq!(r.correlation[0][0], 1.0);
            let nf = n as f64;
            assert!(rel(r.aic, nf * (chi2 / nf).ln() + 4.0) < 1e-10);
            assert!(rel(r.bic, nf * (chi2 / nf).ln() + 2.0 * nf.ln()) < 1e-10);
            assert!(r.evaluations >= 2 && r.condition_number >= 1.0);
        }
    }
}

#[test]
fn exact_fit_reports_zero_scaled_errors_and_weight_errors_in_absolute_mode() {
    let x: Vec<f64> = (0..6).map(|i| i as f64).collect();
    let y = x.iter().map(|x| 2.0 + 0.5 * x).collect();
    let mut l = Line { x, y, w: None };
    let r = fit(&l, &[0.0, 0.0], &FitOptions::default()).unwrap();
    assert!(r.termination.is_converged(), "{:?}", r.termination);
    assert!((r.params[0] - 2.0).abs() < 1e-14 && (r.params[1] - 0.5).abs() < 1e-14);
    assert!(r.chi2 < 1e-28);
    // Scaled by χ²/(n−p) ≈ 0: the errors vanish (to rounding).
    assert!(r.stderr.iter().all(|s| s.unwrap() < 1e-13));
    l.w = Some(DVector::from_element(6, 10.0));
    let (_, cov, _) = closed_form(&l);
    let r = fit(&l, &[0.0, 0.0], &FitOptions::default().with_sigma_mode(SigmaMode::Absolute)).unwrap();
    assert!(r.termination.is_converged());
    assert!(rel(r.stderr[1].unwrap(), cov[1][1].sqrt()) < 1e-10);
}

/// y = (a + b)·x + c: a and b are not separately determined.
struct Duplicate(Line);
impl Problem for Duplicate {
    fn param_names(&self) -> Vec<String> {
        vec!["a".into(), "b".into(), "c".into()]
    }
    fn n_points(&self) -> usize {
        self.0.x.len()
    }
    fn residuals(&self, p: &DVector<f64>, out: &mut DVector<f64>) {
        for i in 0..self.0.x.len() {
            out[i] = (p[0] + p[1]) * self.0.x[i] + p[2] - self.0.y[i];
        }
    }
    fn jacobian(&self, _p: &DVector<f64>, out: &mut DMatrix<f64>) {
        for i in 0..self.0.x.len() {
            out[(i, 0)] = self.0.x[i];
            out[(i, 1)] = self.0.x[i];
            out[(i, 2)] = 1.0;
        }
    }
}

#[test]
fn duplicate_parameter_is_rank_deficient_with_undetermined_errors() {
    let d = Duplicate(line(false));
    assert!(check_jacobian(&d, &[0.3, 0.4, 1.0]) < 1e-8);
    let r = fit(&d, &[0.0, 0.0, 0.0], &FitOptions::default()).unwrap();
    assert_eq!(r.termination, Termination::RankDeficient { rank: 2, n_params: 3 });
    assert!(!r.termination.is_converged());
    assert_eq!(r.rank, 2);
    assert!(r.stderr[0].is_none() && r.stderr[1].is_none() && r.t_interval[0].is_none());
    assert!(r.covariance[0][1].is_nan() && r.correlation[0][2].is_nan());
    // The combination a + b and the intercept c are the straight-line fit.
    let (p, cov, chi2) = closed_form(&line(false));
    assert!(rel(r.params[0] + r.params[1], p[1]) < 1e-10 && rel(r.params[2], p[0]) < 1e-10);
    assert!(rel(r.stderr[2].unwrap(), (chi2 / 9.0 * cov[0][0]).sqrt()) < 1e-8);
    assert!(r.condition_number > 1e12);
}

#[test]
fn bad_inputs_give_clear_errors() {
    let l = Line { x: vec![1.0, 2.0], y: vec![1.0, 2.0], w: None };
    let e = fit(&l, &[0.0, 0.0], &FitOptions::default()).unwrap_err();
    assert_eq!(e, FitError::TooFewPoints { what: "fit".into(), n_points: 2, n_params: 2 });
    let l = line(false);
    let e = fit(&l, &[0.0], &FitOptions::default()).unwrap_err();
    assert!(matches!(e, FitError::StartLength { found: 1, expected: 2, .. }));
    let e = fit(&l, &[0.0, f64::NAN], &FitOptions::default()).unwrap_err();
    assert!(matches!(e, FitError::NonFinite { index: 1, .. }), "{e}");
    let mut l = line(false);
    l.y[4] = f64::NAN;
    let e = fit(&l, &[0.0, 0.0], &FitOptions::default()).unwrap_err();
    assert!(matches!(e, FitError::NonFinite { index: 4, ref item, .. } if item.contains("residual")), "{e}");
    let mut l = line(false);
    l.w = Some(DVector::from_element(12, 0.0));
    assert!(matches!(fit(&l, &[0.0, 0.0], &FitOptions::default()), Err(FitError::NonFinite { index: 0, .. })));
    let l = line(false);
    let bad = FitOptions::default().with_confidence_level(1.0);
    assert!(matches!(fit(&l, &[0.0, 0.0], &bad), Err(FitError::Invalid { .. })));
    let bad = FitOptions::default().with_tolerances(-1.0, 1e-10, 1e-10);
    assert!(matches!(fit(&l, &[0.0, 0.0], &bad), Err(FitError::Invalid { .. })));
}

/// A [`Line`] whose residuals or Jacobian are altered after evaluation.
struct Altered {
    line: Line,
    residuals: fn(&DVector<f64>, &mut DVector<f64>),
    jacobian: fn(&mut DMatrix<f64>),
}
impl Problem for Altered {
    fn param_names(&self) -> Vec<String> {
        self.line.param_names()
    }
    fn n_points(&self) -> usize {
        self.line.n_points()
    }
    fn residuals(&self, p: &DVector<f64>, out: &mut DVector<f64>) {
        self.line.residuals(p, out);
        (self.residuals)(p, out);
    }
    fn jacobian(&self, p: &DVector<f64>, out: &mut DMatrix<f64>) {
        self.line.jacobian(p, out);
        (self.jacobian)(out);
    }
    fn weights(&self) -> Option<&DVector<f64>> {
        self.line.weights()
    }
}

/// A model that is NaN everywhere except at its start: no step can succeed.
fn nan_away(line: Line) -> Altered {
    let residuals = |p: &DVector<f64>, out: &mut DVector<f64>| {
        if p[0] != 0.0 || p[1] != 0.0 {
            out.fill(f64::NAN);
        }
    };
    Altered { line, residuals, jacobian: |_| {} }
}

#[test]
fn nan_residuals_during_the_fit_give_failed_not_panic() {
    let r = fit(&nan_away(line(false)), &[0.0, 0.0], &FitOptions::default()).unwrap();
    assert!(matches!(r.termination, Termination::Failed { .. }), "{:?}", r.termination);
    assert!(r.chi2.is_finite());
}

#[test]
fn check_jacobian_flags_a_wrong_derivative() {
    // A 1 % error in one entry of the slope column.
    let wrong = Altered { line: line(false), residuals: |_, _| {}, jacobian: |j| j[(3, 1)] *= 1.01 };
    let l = line(false);
    assert!(check_jacobian(&l, &[1.0, 2.0]) < 1e-9);
    let e = check_jacobian(&wrong, &[1.0, 2.0]);
    assert!(e > 1e-3 && e < 0.1, "{e}");
    assert_eq!(check_jacobian(&l, &[1.0]), f64::INFINITY);
}

/// y = a·e^(−b·x) on the data of a [`Line`]: a nonlinear model for the
/// coverage of the error bars.
struct Decay(Line);
impl Problem for Decay {
    fn param_names(&self) -> Vec<String> {
        self.0.param_names()
    }
    fn n_points(&self) -> usize {
        self.0.n_points()
    }
    fn residuals(&self, p: &DVector<f64>, out: &mut DVector<f64>) {
        let Line { x, y, .. } = &self.0;
        for i in 0..x.len() {
            out[i] = p[0] * (-p[1] * x[i]).exp() - y[i];
        }
    }
    fn jacobian(&self, p: &DVector<f64>, out: &mut DMatrix<f64>) {
        let x = &self.0.x;
        for i in 0..x.len() {
            let e = (-p[1] * x[i]).exp();
            out[(i, 0)] = e;
            out[(i, 1)] = -p[0] * x[i] * e;
        }
    }
    fn weights(&self) -> Option<&DVector<f64>> {
        self.0.weights()
    }
}

#[test]
fn error_bars_cover_the_truth_at_their_nominal_rate() {
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::StandardNormal;
    let truth = [5.0, 0.7];
    let sigma = 0.2;
    let x: Vec<f64> = (0..20).map(|i| 0.2 * i as f64).collect();
    let seeds = 1000;
    // [1σ absolute, 95 % t (scaled), 1σ scaled] hits per parameter; profile 95 % on the first 200 seeds.
    let mut hits = [[0usize; 2]; 3];
    let mut profile_hits = [0usize; 2];
    let profile_seeds = 200;
    for seed in 0..seeds {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let y = x
            .iter()
            .map(|x| {
                let e: f64 = rng.sample(StandardNormal);
                truth[0] * (-truth[1] * x).exp() + sigma * e
            })
            .collect();
        let mut d = Decay(Line { x: x.clone(), y, w: Some(DVector::from_element(20, 1.0 / sigma)) });
        let abs = fit(&d, &[1.0, 1.0], &FitOptions::default().with_sigma_mode(SigmaMode::Absolute)).unwrap();
        d.0.w = None;
        let opts = FitOptions::default().with_profile_intervals(seed < profile_seeds);
        let scaled = fit(&d, &[1.0, 1.0], &opts).unwrap();
        assert!(abs.termination.is_converged() && scaled.termination.is_converged());
        for k in 0..2 {
            hits[0][k] += usize::from((abs.params[k] - truth[k]).abs() <= abs.stderr[k].unwrap());
            let (lo, hi) = scaled.t_interval[k].unwrap();
            hits[1][k] += usize::from(lo <= truth[k] && truth[k] <= hi);
            hits[2][k] += usize::from((scaled.params[k] - truth[k]).abs() <= scaled.stderr[k].unwrap());
            if let Some(prof) = &scaled.profile_interval {
                let (lo, hi) = (prof[k].0.unwrap(), prof[k].1.unwrap());
                profile_hits[k] += usize::from(lo <= truth[k] && truth[k] <= hi);
            }
        }
    }
    // Expected rates: Φ(1) − Φ(−1) = 0.6827 with known σ; 0.95 for the
    // t-interval; P(|T₁₈| ≤ 1) = 0.6695 with the reduced-χ² scaling.
    // Binomial sd over 1000 seeds ≤ 1.5 %: windows are ≈ 2.7 sd.
    let t18 = StudentsT::new(0.0, 1.0, 18.0).unwrap();
    let p_t1 = t18.cdf(1.0) - t18.cdf(-1.0);
    println!("coverage hits per parameter (of {seeds}): {hits:?}; profile (of {profile_seeds}): {profile_hits:?}");
    for k in 0..2 {
        let f = |h: usize| h as f64 / seeds as f64;
        assert!((f(hits[0][k]) - 0.6827).abs() < 0.04, "1σ absolute coverage {k}: {}", f(hits[0][k]));
        assert!((f(hits[1][k]) - 0.95).abs() < 0.02, "95 % t coverage {k}: {}", f(hits[1][k]));
        assert!((f(hits[2][k]) - p_t1).abs() < 0.04, "1σ scaled coverage {k}: {}", f(hits[2][k]));
        let fp = profile_hits[k] as f64 / profile_seeds as f64;
        assert!((fp - 0.95).abs() < 0.04, "95 % profile coverage {k}: {fp}");
    }
}

fn decay_data() -> Decay {
    let x: Vec<f64> = (0..20).map(|i| 0.2 * i as f64).collect();
    let y = x.iter().zip(NOISE.iter().cycle()).map(|(x, e)| 5.0 * (-0.7 * x).exp() + 0.05 * e).collect();
    Decay(Line { x, y, w: None })
}

#[test]
fn evaluation_limit_is_failed_without_restarts_and_continued_with_them() {
    let d = decay_data();
    let reference = fit(&d, &[1.0, 3.0], &FitOptions::default()).unwrap();
    assert!(reference.termination.is_converged());
    // Three evaluations cannot reach the optimum from (1, 3): never "converged".
    let short = FitOptions::default().with_max_evaluations(3).with_max_restarts(0);
    let r = fit(&d, &[1.0, 3.0], &short).unwrap();
    assert!(matches!(r.termination, Termination::Failed { .. }), "{:?}", r.termination);
    assert!(r.stationarity > 1e-4);
    // Continuing from each end point (restart rule 1) gets there.
    let continued = FitOptions::default().with_max_evaluations(3).with_max_restarts(60);
    let r = fit(&d, &[1.0, 3.0], &continued).unwrap();
    let Termination::Converged { restarts, .. } = r.termination else { panic!("{:?}", r.termination) };
    assert!(restarts > 0);
    for k in 0..2 {
        assert!((r.params[k] - reference.params[k]).abs() < 1e-6 * reference.stderr[k].unwrap());
    }
}
