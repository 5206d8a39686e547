//! The flight-dynamics matrix and the beam-riding criteria (paper §2).
//!
//! In the plane of inclination the quasi-continuous motion is Eq. (3)/(4):
//!
//! ```text
//!   m·r̈ = P·(b_s^(m,s)·r + b_θ^(m,s)·θ)        r̈ = P·(a·r + b·θ)
//!   J·θ̈ = P·(b_s^(L,s)·r + b_θ^(L,s)·θ)   ⇔   θ̈ = P·(c·r + d·θ)
//! ```
//!
//! with a = b_s^(m,s)/m, b = b_θ^(m,s)/m, c = b_s^(L,s)/J, d = b_θ^(L,s)/J per
//! unit power (J⁻¹s⁻¹), P = E_L·f the mean laser power and J the transverse
//! moment of inertia. The eigenvalues μ of P·[[a, b], [c, d]] are λ² for the
//! exponential ansatz Eq. (5); the four λ = ±√μ give the growth rate
//! κ = max Re λ, the angular frequency ω and the period T = 2π/ω.
//!
//! **Normalisation.** With a..d per unit power, the discriminant of Eq. (8) is
//! δ = (a−d)² + 4bc in J⁻²s⁻² (the printed prefactor 1/P̄ of Eq. (8) applies
//! to the Eq. (4) matrix and should read 1/P̄²; the right-hand side, which we
//! use, is unaffected), and ε = a + d + √δ (Eq. (15)).
//!
//! **Typo in Eq. (16).** The printed Eq. (16) reads
//! `b_s/m + b_θ/J ≤ −√((b_s/m − b_θ/J)² + b_θ^(m)/m · b_s^(L)/J)`; squaring
//! Eq. (15) shows the coupling term must carry the factor 4 of Eq. (8)/(15):
//! `a + d ≤ −√((a−d)² + 4bc)`. [`Criteria::beam_riding_eq16`] uses the
//! correct form.

pub mod array;
pub mod array_scan;
pub mod array_xy;
pub mod control;
pub mod design;
pub mod headline;
pub mod roots;
pub mod solution;
pub mod uncertainty;

use nalgebra::Complex;
use serde::Serialize;

pub use solution::LinearSolution;
pub use uncertainty::{Uncertainty, UncertaintyOptions};

/// The four slopes of the plane of inclination that enter the matrix, SI.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PlaneSlopes {
    /// b_θ^(m,s), N·s/(J·rad).
    pub b_theta_m: f64,
    /// b_s^(m,s), N·s/(J·m).
    pub b_s_m: f64,
    /// b_θ^(L,s), N·m·s/(J·rad).
    pub b_theta_l: f64,
    /// b_s^(L,s), N·m·s/(J·m).
    pub b_s_l: f64,
}

impl PlaneSlopes {
    /// As an array in the order [b_θ^(m), b_s^(m), b_θ^(L), b_s^(L)], the order
    /// of covariance matrices in [`uncertainty`].
    pub fn to_array(&self) -> [f64; 4] {
        [self.b_theta_m, self.b_s_m, self.b_theta_l, self.b_s_l]
    }

    pub fn from_array(x: [f64; 4]) -> Self {
        PlaneSlopes { b_theta_m: x[0], b_s_m: x[1], b_theta_l: x[2], b_s_l: x[3] }
    }

    /// The slopes about a centre of mass moved by `shift_m` along the
    /// symmetry axis (towards the apex), the laser–matter interaction
    /// unchanged; `c0` is the axial coupling c_m_z at the origin, N·s/J
    /// (derivation in `docs/payload.md`):
    ///
    /// ```text
    ///   b_θ^(m,s)′ = b_θ^(m,s) + d·b_s^(m,s)          b_s^(m,s)′ = b_s^(m,s)
    ///   b_θ^(L,s)′ = b_θ^(L,s) + d·b_s^(L,s) + d·b_θ^(m,s) + d²·b_s^(m,s) + d·c0
    ///   b_s^(L,s)′ = b_s^(L,s) + d·b_s^(m,s)
    /// ```
    ///
    /// A shift of exactly 0 returns the slopes unchanged, bit for bit.
    pub fn with_com_shift(&self, c0: f64, shift_m: f64) -> Self {
        let (s, d) = (self, shift_m);
        if d == 0.0 {
            return *s;
        }
        PlaneSlopes {
            b_theta_m: s.b_theta_m + d * s.b_s_m,
            b_s_m: s.b_s_m,
            b_theta_l: s.b_theta_l + d * s.b_s_l + d * s.b_theta_m + d * d * s.b_s_m + d * c0,
            b_s_l: s.b_s_l + d * s.b_s_m,
        }
    }
}

/// The craft and laser that scale the slopes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Drive {
    pub mass_kg: f64,
    /// Transverse moment of inertia J, kg·m².
    pub inertia_kg_m2: f64,
    /// Mean laser power P = E_L·f, W.
    pub power_w: f64,
}

/// The flight-dynamics matrix per unit power, Eq. (4) divided by P.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FlightMatrix {
    /// a = b_s^(m,s)/m, J⁻¹s⁻¹.
    pub a: f64,
    /// b = b_θ^(m,s)/m.
    pub b: f64,
    /// c = b_s^(L,s)/J.
    pub c: f64,
    /// d = b_θ^(L,s)/J.
    pub d: f64,
}

impl FlightMatrix {
    /// Eq. (3) → Eq. (4): divide the slopes by m and J.
    pub fn new(slopes: &PlaneSlopes, mass_kg: f64, inertia_kg_m2: f64) -> Self {
        FlightMatrix {
            a: slopes.b_s_m / mass_kg,
            b: slopes.b_theta_m / mass_kg,
            c: slopes.b_s_l / inertia_kg_m2,
            d: slopes.b_theta_l / inertia_kg_m2,
        }
    }

    /// δ = (a−d)² + 4bc, Eq. (8), J⁻²s⁻².
    pub fn delta(&self) -> f64 {
        (self.a - self.d).powi(2) + 4.0 * self.b * self.c
    }

    /// δ = 0 (to [`MARGINAL_REL_TOL`] of its terms) with b or c non-zero:
    /// the double eigenvalue μ has a single eigenvector, a Jordan block.
    pub fn is_jordan_block(&self) -> bool {
        let terms = (self.a - self.d).powi(2) + 4.0 * (self.b * self.c).abs();
        (self.b != 0.0 || self.c != 0.0) && self.delta().abs() <= MARGINAL_REL_TOL * terms
    }

    /// μ₁,₂ = P·(a + d ± √δ)/2, Eq. (6), s⁻²; μ₁ has the larger real part
    /// (for δ < 0, μ₁ has the positive imaginary part).
    pub fn mu(&self, power_w: f64) -> [Complex<f64>; 2] {
        let half = 0.5 * power_w;
        let tr = self.a + self.d;
        let delta = self.delta();
        if delta >= 0.0 {
            let s = delta.sqrt();
            [Complex::new(half * (tr + s), 0.0), Complex::new(half * (tr - s), 0.0)]
        } else {
            let s = (-delta).sqrt();
            [Complex::new(half * tr, half * s), Complex::new(half * tr, -half * s)]
        }
    }

    /// The four λ = ±√μ of the ansatz Eq. (5), s⁻¹, sorted by decreasing
    /// real part, then increasing imaginary part.
    pub fn lambda(&self, power_w: f64) -> [Complex<f64>; 4] {
        let [m1, m2] = self.mu(power_w);
        let (l1, l2) = (m1.sqrt(), m2.sqrt());
        let mut l = [l1, -l1, l2, -l2];
        l.sort_by(|x, y| y.re.total_cmp(&x.re).then(x.im.total_cmp(&y.im)));
        l
    }
}

/// The beam-riding verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Verdict {
    /// δ < 0: complex μ, oscillation with growing amplitude.
    #[serde(rename = "unstable-oscillatory")]
    UnstableOscillatory,
    /// δ ≥ 0 and ε > 0: a real positive μ, monotonic divergence.
    #[serde(rename = "unstable-divergent")]
    UnstableDivergent,
    /// δ ≥ 0 and ε < 0: both μ < 0, bounded oscillation.
    #[serde(rename = "beam-riding")]
    BeamRiding,
    /// ε = 0 within tolerance: neutrally stable to first order; or δ = 0
    /// with a non-diagonal matrix, a Jordan block whose double root μ < 0
    /// gives a solution growing like t·cos(ωt).
    #[serde(rename = "marginal")]
    Marginal,
}

impl Verdict {
    pub fn as_str(&self) -> &'static str {
        match self {
            Verdict::UnstableOscillatory => "unstable-oscillatory",
            Verdict::UnstableDivergent => "unstable-divergent",
            Verdict::BeamRiding => "beam-riding",
            Verdict::Marginal => "marginal",
        }
    }
}

impl std::fmt::Display for Verdict {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Relative tolerance for ε = 0 (a marginal verdict), against |a| + |d| + √|δ|.
pub const MARGINAL_REL_TOL: f64 = 1e-9;

/// δ and ε and what follows from them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Criteria {
    /// Eq. (8), J⁻²s⁻².
    pub delta: f64,
    /// Eq. (15), J⁻¹s⁻¹: ε = a + d + √δ. For δ < 0 the root is imaginary and
    /// ε = a + d is reported, so that ε = (2/P)·max Re μ in every case.
    pub epsilon: f64,
    pub verdict: Verdict,
}

impl Criteria {
    pub fn new(m: &FlightMatrix) -> Self {
        let delta = m.delta();
        let epsilon = m.a + m.d + delta.max(0.0).sqrt();
        let scale = m.a.abs() + m.d.abs() + delta.abs().sqrt();
        let verdict = if delta < 0.0 {
            Verdict::UnstableOscillatory
        } else if epsilon.abs() <= MARGINAL_REL_TOL * scale {
            Verdict::Marginal
        } else if epsilon > 0.0 {
            Verdict::UnstableDivergent
        } else if m.is_jordan_block() {
            // A double μ < 0 that is not diagonalisable: r, θ ∝ t·cos(ωt).
            Verdict::Marginal
        } else {
            Verdict::BeamRiding
        };
        Criteria { delta, epsilon, verdict }
    }

    /// Eq. (16), with the factor 4 that the printed equation drops:
    /// a + d ≤ −√((a−d)² + 4bc), given δ ≥ 0.
    pub fn beam_riding_eq16(m: &FlightMatrix) -> bool {
        let delta = m.delta();
        delta >= 0.0 && m.a + m.d <= -delta.sqrt()
    }
}

/// The full linear analysis of one plane of inclination.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Analysis {
    pub a: f64,
    pub b: f64,
    pub c: f64,
    pub d: f64,
    #[serde(rename = "power_W")]
    pub power_w: f64,
    pub mass_kg: f64,
    pub inertia_kg_m2: f64,
    pub delta: f64,
    pub epsilon: f64,
    /// μ₁, μ₂ as [re, im], s⁻².
    pub mu_per_s2: Vec<[f64; 2]>,
    /// The four λ as [re, im], s⁻¹.
    pub lambda_per_s: Vec<[f64; 2]>,
    /// κ = max Re λ, s⁻¹ (robust, from the eigenvalues).
    pub kappa_per_s: f64,
    /// |Im λ| of the dominant mode (the fundamental when all modes are
    /// neutral), rad/s; 0 for a purely real dominant mode.
    pub omega_rad_per_s: f64,
    /// T = 2π/ω, s; `None` when ω = 0.
    pub period_s: Option<f64>,
    /// arg(θ̂/r̂) of the dominant mode, rad (see [`Analysis::phase_shift_rad`]).
    pub phase_shift_rad: Option<f64>,
    /// |θ̂/r̂| of the dominant mode, rad/m.
    pub amplitude_ratio_rad_per_m: Option<f64>,
    /// Closed forms Eqs. (10), (12), (13), (14), evaluated as printed; `None`
    /// where they do not apply (δ ≥ 0).
    pub closed_form: Option<ClosedForm>,
    pub verdict: Verdict,
}

/// The paper's closed forms for δ < 0, as printed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ClosedForm {
    /// Eq. (14), s⁻¹.
    pub kappa_per_s: f64,
    /// Eq. (10), rad/s.
    pub omega_rad_per_s: f64,
    /// Eq. (12): ϱ = √(ad − bc)/b.
    pub rho_eq12: f64,
    /// Eq. (13): Δφ = atan(√(−δ)/(a + d)), rad.
    pub phase_shift_eq13_rad: f64,
}

impl ClosedForm {
    /// Eqs. (10), (12), (13), (14); `None` unless δ < 0.
    pub fn new(m: &FlightMatrix, power_w: f64) -> Option<Self> {
        let delta = m.delta();
        if delta >= 0.0 {
            return None;
        }
        let tr = m.a + m.d;
        // Eq. (14)
        let kappa = 0.5 * (power_w * (tr + (tr * tr - delta).sqrt())).sqrt();
        // Eq. (10)
        let omega = power_w / 4.0 * (-delta).sqrt() / kappa;
        Some(ClosedForm {
            kappa_per_s: kappa,
            omega_rad_per_s: omega,
            rho_eq12: (m.a * m.d - m.b * m.c).sqrt() / m.b,
            phase_shift_eq13_rad: ((-delta).sqrt() / tr).atan(),
        })
    }
}

impl Analysis {
    /// Analyse the plane of inclination for the given slopes and drive.
    pub fn new(slopes: &PlaneSlopes, drive: &Drive) -> Self {
        let m = FlightMatrix::new(slopes, drive.mass_kg, drive.inertia_kg_m2);
        Self::from_matrix(&m, drive)
    }

    pub fn from_matrix(m: &FlightMatrix, drive: &Drive) -> Self {
        let p = drive.power_w;
        let crit = Criteria::new(m);
        let mu = m.mu(p);
        let lambda = m.lambda(p);
        let kappa = lambda[0].re;
        // Dominant modes: those whose real part equals κ (to rounding); of
        // these take the smallest non-zero |Im λ| as the fundamental.
        let tol = 1e-9 * lambda.iter().map(|l| l.norm()).fold(0.0, f64::max);
        let omega = lambda
            .iter()
            .filter(|l| l.re >= kappa - tol)
            .map(|l| l.im.abs())
            .filter(|w| *w > tol)
            .fold(f64::INFINITY, f64::min);
        let omega = if omega.is_finite() { omega } else { 0.0 };
        let period = (omega > 0.0).then(|| 2.0 * std::f64::consts::PI / omega);
        // Mode shape of the dominant μ (μ₁): θ̂/r̂ = (μ − P·a)/(P·b) from the
        // first row of Eq. (4).
        let ratio = (m.b != 0.0).then(|| (mu[0] - p * m.a) / (p * m.b));
        Analysis {
            a: m.a,
            b: m.b,
            c: m.c,
            d: m.d,
            power_w: p,
            mass_kg: drive.mass_kg,
            inertia_kg_m2: drive.inertia_kg_m2,
            delta: crit.delta,
            epsilon: crit.epsilon,
            mu_per_s2: mu.iter().map(|z| [z.re, z.im]).collect(),
            lambda_per_s: lambda.iter().map(|z| [z.re, z.im]).collect(),
            kappa_per_s: kappa,
            omega_rad_per_s: omega,
            period_s: period,
            phase_shift_rad: ratio.filter(|_| crit.delta < 0.0).map(|r| r.arg()),
            amplitude_ratio_rad_per_m: ratio.map(|r| r.norm()),
            closed_form: ClosedForm::new(m, p),
            verdict: crit.verdict,
        }
    }

    /// Eq. (11): the phase φ of Eq. (9) for launch values r0, θ0,
    /// tan φ = cot Δφ − θ0/(r0·ϱ·sin Δφ), with ϱ and Δφ the exact amplitude
    /// ratio and phase shift of the growing mode.
    ///
    /// Eq. (9) matches the positions at t = 0 but not the zero initial rates:
    /// it is the growing half of the exact solution ([`LinearSolution`]) and
    /// agrees with it up to terms of relative size e^(−2κt).
    ///
    /// The printed Eqs. (12) and (13) (ϱ = √(ad−bc)/b, Δφ = atan(√−δ/(a+d)))
    /// are the exact |θ̂/r̂| = √(−bc)/|b| and arg(θ̂/r̂) = arg((μ₁ − Pa)/(Pb))
    /// only when a = 0; we use the exact forms, and report the printed ones
    /// in [`ClosedForm`] for comparison.
    pub fn phase_eq11(&self, r0_m: f64, theta0_rad: f64) -> Option<f64> {
        let dphi = self.phase_shift_rad?;
        let rho = self.amplitude_ratio_rad_per_m?;
        if r0_m == 0.0 {
            // tan φ → ∓∞: φ = ±π/2 with the sign of −θ0/sin Δφ.
            return Some(std::f64::consts::FRAC_PI_2.copysign(-theta0_rad / dphi.sin()));
        }
        Some((1.0 / dphi.tan() - theta0_rad / (r0_m * rho * dphi.sin())).atan())
    }

    /// The linear solution of Eq. (4) for these coefficients.
    pub fn solution(&self) -> LinearSolution {
        LinearSolution::new(&FlightMatrix { a: self.a, b: self.b, c: self.c, d: self.d }, self.power_w)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::units::*;

    pub(crate) fn paper_eq19() -> (PlaneSlopes, Drive) {
        (
            PlaneSlopes {
                b_theta_m: n_per_mw_deg_to_si(-2.0),
                b_s_m: n_per_mw_mm_to_si(-0.4),
                b_theta_l: mnm_per_mw_deg_to_si(-70.0),
                b_s_l: mnm_per_mw_mm_to_si(20.0),
            },
            Drive { mass_kg: 0.070, inertia_kg_m2: 1.0e-4, power_w: 110.0 * 25.0 },
        )
    }

    fn sig3(x: f64, want: f64) -> bool {
        // Equal to 3 significant digits: |x − want| ≤ half a unit in the third digit.
        let scale = 10f64.powf(want.abs().log10().floor() - 2.0);
        (x - want).abs() <= 0.5 * scale
    }

    #[test]
    fn table1_is_reproduced() {
        let (s, d) = paper_eq19();
        let an = Analysis::new(&s, &d);
        assert!(sig3(an.delta, -1.27e-4), "delta = {}", an.delta);
        assert!(sig3(an.kappa_per_s, 0.968), "kappa = {}", an.kappa_per_s);
        // Table 1 prints κ = 0.97 s⁻¹ (two digits; 0.968 to three) and
        // T = 0.78 s (0.786 to three digits).
        assert!((an.kappa_per_s - 0.97).abs() < 0.005);
        assert!(sig3(an.period_s.unwrap(), 0.786), "T = {:?}", an.period_s);
        assert_eq!(an.verdict, Verdict::UnstableOscillatory);
    }

    #[test]
    fn closed_forms_agree_with_eigenvalues() {
        let (s, d) = paper_eq19();
        let an = Analysis::new(&s, &d);
        let cf = an.closed_form.unwrap();
        assert!((cf.kappa_per_s - an.kappa_per_s).abs() < 1e-12 * an.kappa_per_s);
        assert!((cf.omega_rad_per_s - an.omega_rad_per_s).abs() < 1e-12 * an.omega_rad_per_s);
        // λ² = μ for each λ.
        let m = FlightMatrix::new(&s, d.mass_kg, d.inertia_kg_m2);
        let mu = m.mu(d.power_w);
        for l in m.lambda(d.power_w) {
            let l2 = l * l;
            assert!(mu.iter().any(|z| (z - l2).norm() < 1e-10 * z.norm()));
        }
    }

    #[test]
    fn printed_eq12_eq13_match_exact_when_a_is_zero() {
        let m = FlightMatrix { a: 0.0, b: 2.0e-3, c: -0.3, d: -0.04 };
        let drive = Drive { mass_kg: 1.0, inertia_kg_m2: 1.0, power_w: 2750.0 };
        let an = Analysis::from_matrix(&m, &drive);
        assert!(an.delta < 0.0);
        let cf = an.closed_form.unwrap();
        assert!((cf.rho_eq12 - an.amplitude_ratio_rad_per_m.unwrap()).abs() < 1e-12 * cf.rho_eq12);
        // Eq. (13)'s atan is defined mod π.
        let diff = (cf.phase_shift_eq13_rad - an.phase_shift_rad.unwrap()).rem_euclid(std::f64::consts::PI);
        assert!(diff < 1e-12 || (std::f64::consts::PI - diff) < 1e-12, "diff {diff}");
    }

    /// A constructed beam-riding case: a = −4, b = 1, c = −1, d = −2 (per unit
    /// power), P = 1. Characteristic polynomial μ² + 6μ + 9 − 1·(−1)·… :
    /// δ = (a−d)² + 4bc = 4 − 4 = 0 is degenerate, so use c = −0.75:
    /// δ = 4 − 3 = 1, μ = (−6 ± 1)/2 = −2.5, −3.5, λ = ±i√2.5, ±i√3.5.
    #[test]
    fn constructed_beam_riding_case() {
        let m = FlightMatrix { a: -4.0, b: 1.0, c: -0.75, d: -2.0 };
        let drive = Drive { mass_kg: 1.0, inertia_kg_m2: 1.0, power_w: 1.0 };
        let an = Analysis::from_matrix(&m, &drive);
        assert_eq!(an.delta, 1.0);
        assert_eq!(an.epsilon, -5.0);
        assert_eq!(an.verdict, Verdict::BeamRiding);
        assert!(Criteria::beam_riding_eq16(&m));
        let mu = m.mu(1.0);
        assert!((mu[0].re + 2.5).abs() < 1e-15 && (mu[1].re + 3.5).abs() < 1e-15);
        assert!(an.kappa_per_s.abs() < 1e-15);
        // The fundamental is the slower mode, ω = √2.5.
        assert!((an.omega_rad_per_s - 2.5f64.sqrt()).abs() < 1e-14);
        let mut ims: Vec<f64> = an.lambda_per_s.iter().map(|l| l[1]).collect();
        ims.sort_by(f64::total_cmp);
        let want = [-(3.5f64.sqrt()), -(2.5f64.sqrt()), 2.5f64.sqrt(), 3.5f64.sqrt()];
        for (x, w) in ims.iter().zip(want) {
            assert!((x - w).abs() < 1e-14);
        }
    }

    /// A constructed divergent case: a = 3, b = 1, c = 1, d = 1, P = 2.
    /// δ = 4 + 4 = 8, μ = (2/2)(4 ± √8) = 4 ± 2√2, λ_max = √(4 + 2√2).
    #[test]
    fn constructed_unstable_divergent_case() {
        let m = FlightMatrix { a: 3.0, b: 1.0, c: 1.0, d: 1.0 };
        let drive = Drive { mass_kg: 1.0, inertia_kg_m2: 1.0, power_w: 2.0 };
        let an = Analysis::from_matrix(&m, &drive);
        assert_eq!(an.delta, 8.0);
        assert!((an.epsilon - (4.0 + 8f64.sqrt())).abs() < 1e-14);
        assert_eq!(an.verdict, Verdict::UnstableDivergent);
        assert!(!Criteria::beam_riding_eq16(&m));
        let kappa = (4.0 + 2.0 * 2f64.sqrt()).sqrt();
        assert!((an.kappa_per_s - kappa).abs() < 1e-14);
        assert_eq!(an.omega_rad_per_s, 0.0);
        assert_eq!(an.period_s, None);
        // Second mode μ₂ = 4 − 2√2 > 0 is also real.
        assert!((an.mu_per_s2[1][0] - (4.0 - 2.0 * 2f64.sqrt())).abs() < 1e-14);
    }

    #[test]
    fn marginal_when_epsilon_vanishes() {
        // a + d = −√δ: a = −1, d = −1, b = c = 0 gives δ = 0, ε = −2 (riding);
        // a = 1, d = −1, b = c = 0: δ = 4, ε = 0 + 2 = 2 (divergent);
        // a = 0, d = −1, b = c = 0: δ = 1, ε = 0 → marginal.
        let m = FlightMatrix { a: 0.0, b: 0.0, c: 0.0, d: -1.0 };
        let an = Analysis::from_matrix(&m, &Drive { mass_kg: 1.0, inertia_kg_m2: 1.0, power_w: 1.0 });
        assert_eq!(an.verdict, Verdict::Marginal);
    }

    /// δ = 0 with b ≠ 0: a = d = −1, b = 1, c = 0. θ̈ = −θ gives θ = θ0·cos t,
    /// and r̈ = −r + θ is driven at resonance: r = (θ0/2)·t·sin t grows like t.
    /// The same matrix with b = 0 (diagonal, μ = −1 twice with two
    /// eigenvectors) stays bounded and rides the beam.
    #[test]
    fn jordan_block_at_delta_zero_is_marginal_and_grows_linearly() {
        let drive = Drive { mass_kg: 1.0, inertia_kg_m2: 1.0, power_w: 1.0 };
        let m = FlightMatrix { a: -1.0, b: 1.0, c: 0.0, d: -1.0 };
        assert_eq!(m.delta(), 0.0);
        assert!(m.is_jordan_block());
        assert_eq!(Analysis::from_matrix(&m, &drive).verdict, Verdict::Marginal);
        let diag = FlightMatrix { b: 0.0, ..m };
        assert!(!diag.is_jordan_block());
        assert_eq!(Analysis::from_matrix(&diag, &drive).verdict, Verdict::BeamRiding);
        // The growth, by RK4 on y = (r, θ, ṙ, θ̇) against the closed form.
        let f = |y: [f64; 4]| [y[2], y[3], m.a * y[0] + m.b * y[1], m.c * y[0] + m.d * y[1]];
        let (mut y, h, theta0) = ([0.0, 1e-3, 0.0, 0.0], 1e-3, 1e-3);
        let steps = 40_000;
        for _ in 0..steps {
            let add = |y: [f64; 4], k: [f64; 4], s: f64| std::array::from_fn::<f64, 4, _>(|i| y[i] + s * k[i]);
            let k1 = f(y);
            let k2 = f(add(y, k1, h / 2.0));
            let k3 = f(add(y, k2, h / 2.0));
            let k4 = f(add(y, k3, h));
            y = std::array::from_fn(|i| y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
        }
        let t = steps as f64 * h;
        assert!((y[0] - 0.5 * theta0 * t * t.sin()).abs() < 1e-9, "{} vs {}", y[0], 0.5 * theta0 * t * t.sin());
    }
}

/// Where the slopes' covariance of a [`StabilityInput`] comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum CovarianceSource {
    /// The file's `joint_covariance`: the cross-field terms of c_m_s and
    /// c_L_s included.
    Joint,
    /// Each field's own `covariance` (or `stderr`): block-diagonal, the two
    /// fields' errors taken as independent.
    PerField,
}

/// The stability inputs of a coefficient file.
#[derive(Debug, Clone, PartialEq)]
pub struct StabilityInput {
    pub slopes: PlaneSlopes,
    pub drive: Drive,
    /// 4×4 covariance of the slopes in the order of [`PlaneSlopes::to_array`]:
    /// the file's `joint_covariance` when it names them, else block-diagonal
    /// from `covariance` or `stderr` of c_m_s and c_L_s (missing entries
    /// count as exact); `None` when the file has none of these.
    pub covariance: Option<[[f64; 4]; 4]>,
    /// Which of the two `covariance` is; `None` with it.
    pub covariance_source: Option<CovarianceSource>,
}

/// What `stability` needs: `craft`, `laser`, and `plane.c_m_s`/`plane.c_L_s`
/// with `b_theta` and `b_s`; the covariance from `joint_covariance` when it
/// names the four slopes ([`crate::coeffs::STABILITY_SLOPES`]; some but not
/// all of them is an error), else from the two fields.
pub fn input_from_file(file: &crate::coeffs::CoefficientFile) -> Result<StabilityInput, crate::coeffs::CoeffsError> {
    const WHY: &str = "stability needs craft, laser, plane.c_m_s and plane.c_L_s";
    let craft = file.require_craft(WHY)?;
    let laser = file.require_laser(WHY)?;
    let fm = file.require_plane_field("c_m_s", WHY)?;
    let fl = file.require_plane_field("c_L_s", WHY)?;
    let slopes = PlaneSlopes {
        b_theta_m: fm.require("$.plane.c_m_s", "b_theta")?,
        b_s_m: fm.require("$.plane.c_m_s", "b_s")?,
        b_theta_l: fl.require("$.plane.c_L_s", "b_theta")?,
        b_s_l: fl.require("$.plane.c_L_s", "b_s")?,
    };
    let drive =
        Drive { mass_kg: craft.mass_kg, inertia_kg_m2: craft.inertia_transverse_kg_m2, power_w: laser.power_w() };
    if let Some(joint) = &file.joint_covariance {
        let named = crate::coeffs::STABILITY_SLOPES.map(|n| joint.params.iter().any(|p| p == n));
        if named.iter().all(|&x| x) {
            let names = crate::coeffs::STABILITY_SLOPES;
            let c = std::array::from_fn(|i| std::array::from_fn(|j| joint.get(names[i], names[j]).unwrap_or(0.0)));
            return Ok(StabilityInput {
                slopes,
                drive,
                covariance: Some(c),
                covariance_source: Some(CovarianceSource::Joint),
            });
        }
        if let Some(i) = named.iter().position(|&x| !x)
            && named.iter().any(|&x| x)
        {
            return Err(crate::coeffs::CoeffsError::Missing {
                path: "$.joint_covariance.params".into(),
                why: format!(
                    " ({:?}: the stability criteria need all four s-plane slopes {} in it, or none)",
                    crate::coeffs::STABILITY_SLOPES[i],
                    crate::coeffs::STABILITY_SLOPES.join(", ")
                ),
            });
        }
    }
    // 2×2 block (b_theta, b_s) of each field: full covariance if given, else
    // the squared standard errors.
    let block = |f: &crate::coeffs::FieldEntry| -> Option<[[f64; 2]; 2]> {
        let names = ["b_theta", "b_s"];
        if let Some(c) = &f.covariance {
            let g = |a, b| c.get(a, b).unwrap_or(0.0);
            return Some([
                [g(names[0], names[0]), g(names[0], names[1])],
                [g(names[1], names[0]), g(names[1], names[1])],
            ]);
        }
        let se = |n| f.stderr_of(n);
        if se(names[0]).is_none() && se(names[1]).is_none() {
            return None;
        }
        let v = |n| se(n).map(|s| s * s).unwrap_or(0.0);
        Some([[v(names[0]), 0.0], [0.0, v(names[1])]])
    };
    let (bm, bl) = (block(fm), block(fl));
    let covariance = (bm.is_some() || bl.is_some()).then(|| {
        let (bm, bl) = (bm.unwrap_or_default(), bl.unwrap_or_default());
        let mut c = [[0.0; 4]; 4];
        for i in 0..2 {
            for j in 0..2 {
                c[i][j] = bm[i][j];
                c[2 + i][2 + j] = bl[i][j];
            }
        }
        c
    });
    let covariance_source = covariance.map(|_| CovarianceSource::PerField);
    Ok(StabilityInput { slopes, drive, covariance, covariance_source })
}

#[cfg(test)]
mod file_tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn shipped_fixture_reproduces_table1() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/paper_eq19.json");
        let file = crate::io::json::read_coefficients(&path).unwrap();
        let input = input_from_file(&file).unwrap();
        assert!(input.covariance.is_none());
        let an = Analysis::new(&input.slopes, &input.drive);
        assert!((an.delta + 1.2676e-4).abs() < 0.0005e-4, "{}", an.delta);
        assert!((an.period_s.unwrap() - 0.786).abs() < 0.0005);
        assert_eq!(an.verdict, Verdict::UnstableOscillatory);
    }

    #[test]
    fn missing_section_is_named() {
        let file = crate::coeffs::CoefficientFile::new();
        let e = input_from_file(&file).unwrap_err().to_string();
        assert!(e.contains("$.craft") && e.contains("stability needs"), "{e}");
    }

    /// Eq. 19's file with per-field covariances of c_m_s and c_L_s and,
    /// optionally, a joint covariance over `joint` (names, matrix).
    fn eq19_with(joint: Option<(&[&str], Vec<Vec<f64>>)>) -> crate::coeffs::CoefficientFile {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/paper_eq19.json");
        let mut file = crate::io::json::read_coefficients(&path).unwrap();
        let plane = file.plane.as_mut().unwrap();
        for f in [plane.c_m_s.as_mut().unwrap(), plane.c_L_s.as_mut().unwrap()] {
            let (vt, vs) = ((0.1 * f.b("b_theta")).powi(2), (0.1 * f.b("b_s")).powi(2));
            let cts = 0.5 * (vt * vs).sqrt();
            f.covariance = Some(crate::coeffs::Covariance {
                params: vec!["b_theta".into(), "b_s".into()],
                matrix: vec![vec![vt, cts], vec![cts, vs]],
            });
        }
        file.joint_covariance = joint.map(|(names, matrix)| crate::coeffs::Covariance {
            params: names.iter().map(|s| s.to_string()).collect(),
            matrix,
        });
        file.validate().unwrap();
        file
    }

    #[test]
    fn per_field_covariance_is_block_diagonal() {
        let input = input_from_file(&eq19_with(None)).unwrap();
        let c = input.covariance.unwrap();
        assert_eq!(input.covariance_source, Some(CovarianceSource::PerField));
        let f = eq19_with(None);
        let cm = f.plane.as_ref().unwrap().c_m_s.as_ref().unwrap().covariance.clone().unwrap();
        assert_eq!(c[0][0], cm.get("b_theta", "b_theta").unwrap());
        assert_eq!(c[0][1], cm.get("b_theta", "b_s").unwrap());
        for (i, j) in [(0, 2), (0, 3), (1, 2), (1, 3)] {
            assert_eq!((c[i][j], c[j][i]), (0.0, 0.0));
        }
    }

    #[test]
    fn joint_covariance_is_read_in_slope_order_with_its_cross_terms() {
        // The joint matrix lists the slopes in another order, with a c_m_k
        // parameter between them; entry (i, j) is 10·i + j + 100·[i = j]
        // symmetrised, so each read-back value says where it came from.
        let names = ["c_L_s.b_s", "c_m_k.b_k", "c_m_s.b_theta", "c_L_s.b_theta", "c_m_s.b_s"];
        let n = names.len();
        let m: Vec<Vec<f64>> = (0..n)
            .map(|i| (0..n).map(|j| if i == j { 1000.0 } else { (10 * i.max(j) + i.min(j)) as f64 }).collect())
            .collect();
        let input = input_from_file(&eq19_with(Some((&names, m.clone())))).unwrap();
        assert_eq!(input.covariance_source, Some(CovarianceSource::Joint));
        let c = input.covariance.unwrap();
        // Slope order b_θ^m, b_s^m, b_θ^L, b_s^L = joint rows 2, 4, 3, 0.
        let rows = [2, 4, 3, 0];
        for i in 0..4 {
            for j in 0..4 {
                assert_eq!(c[i][j], m[rows[i]][rows[j]], "({i}, {j})");
            }
        }
        assert_eq!(c[0][3], 20.0);
    }

    #[test]
    fn a_joint_covariance_without_all_four_slopes_is_an_error_or_ignored() {
        let id = |n: usize| (0..n).map(|i| (0..n).map(|j| f64::from(u8::from(i == j))).collect()).collect();
        let e = input_from_file(&eq19_with(Some((&["c_m_s.b_theta", "c_m_s.b_s", "c_L_s.b_theta"], id(3)))))
            .unwrap_err()
            .to_string();
        assert!(e.contains("$.joint_covariance.params") && e.contains("\"c_L_s.b_s\""), "{e}");
        // Naming none of them (say, the k-plane only) leaves the per-field blocks.
        let input = input_from_file(&eq19_with(Some((&["c_m_k.b_k", "c_L_k.b_k"], id(2))))).unwrap();
        assert_eq!(input.covariance_source, Some(CovarianceSource::PerField));
    }
}
