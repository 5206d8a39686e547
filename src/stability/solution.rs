//! The quasi-continuous linear solution of Eq. (4), Eqs. (5)–(9).
//!
//! For ẍ = A·x with x = (r, θ), A = P·[[a, b], [c, d]] and zero initial
//! rates, the exact solution is x(t) = cosh(√A·t)·x₀ and
//! ẋ(t) = √A·sinh(√A·t)·x₀. Both matrix functions are built from the
//! eigenvalues μ₁,₂ of A (Eq. (6)) by Sylvester's formula in divided-difference
//! form, F = f(μ₂)·I + f[μ₁, μ₂]·(A − μ₂·I), which is the sum over the four
//! λ = ±√μ of the exponential ansatz Eq. (5)/(7) and stays exact when μ₁ = μ₂
//! (δ = 0), where the eigenvectors degenerate.

use nalgebra::{Complex, Matrix2, Vector2};

use super::FlightMatrix;

/// Below this relative separation μ₁ ≈ μ₂ and the divided difference is
/// replaced by the derivative at the midpoint (error O(Δμ²), far below 1e-10).
const DEGENERATE_REL: f64 = 1e-6;

/// r(t), θ(t) of Eq. (4) from launch values with zero initial rates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearSolution {
    /// A = P·M, s⁻².
    a: Matrix2<f64>,
    mu: [Complex<f64>; 2],
}

/// State of the linear solution at one time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearState {
    pub t_s: f64,
    pub r_m: f64,
    pub theta_rad: f64,
    pub r_dot_m_per_s: f64,
    pub theta_dot_rad_per_s: f64,
}

type Cfun = fn(Complex<f64>, f64) -> Complex<f64>;

/// cosh(√μ·t)
fn f_cosh(mu: Complex<f64>, t: f64) -> Complex<f64> {
    (mu.sqrt() * t).cosh()
}
/// d/dμ cosh(√μ·t) = t·sinh(√μ t)/(2√μ) → t²/2 at μ = 0.
fn df_cosh(mu: Complex<f64>, t: f64) -> Complex<f64> {
    let s = mu.sqrt();
    if (s * t).norm() < 1e-4 {
        // Series: t²/2 + μ t⁴/24 + μ² t⁶/720
        let t2 = t * t;
        return Complex::new(t2 / 2.0, 0.0) + mu * (t2 * t2 / 24.0) + mu * mu * (t2 * t2 * t2 / 720.0);
    }
    (s * t).sinh() * t / (s * 2.0)
}
/// √μ·sinh(√μ·t)
fn f_sinh(mu: Complex<f64>, t: f64) -> Complex<f64> {
    let s = mu.sqrt();
    s * (s * t).sinh()
}
/// d/dμ √μ·sinh(√μ t) = sinh(√μ t)/(2√μ) + t·cosh(√μ t)/2 → t at μ = 0.
fn df_sinh(mu: Complex<f64>, t: f64) -> Complex<f64> {
    let s = mu.sqrt();
    if (s * t).norm() < 1e-4 {
        // Series: t + μ t³/3 + μ² t⁵/60
        let t3 = t * t * t;
        return Complex::new(t, 0.0) + mu * (t3 / 3.0) + mu * mu * (t3 * t * t / 60.0);
    }
    (s * t).sinh() / (s * 2.0) + (s * t).cosh() * (t / 2.0)
}

impl LinearSolution {
    pub fn new(m: &FlightMatrix, power_w: f64) -> Self {
        let a = Matrix2::new(m.a, m.b, m.c, m.d) * power_w;
        LinearSolution { a, mu: m.mu(power_w) }
    }

    /// f(A) by Sylvester's formula; `df` is f′, used when μ₁ ≈ μ₂.
    fn matrix_fn(&self, f: Cfun, df: Cfun, t: f64) -> Matrix2<f64> {
        let [m1, m2] = self.mu;
        let scale = m1.norm().max(m2.norm()).max(f64::MIN_POSITIVE);
        let dd = if (m1 - m2).norm() <= DEGENERATE_REL * scale {
            df((m1 + m2) * 0.5, t)
        } else {
            (f(m1, t) - f(m2, t)) / (m1 - m2)
        };
        let f2 = f(m2, t);
        // F = f(μ₂)·I + f[μ₁,μ₂]·(A − μ₂ I); the imaginary parts cancel for
        // real A (μ₂ = conj μ₁ or both real), so keep the real part.
        let mut out = Matrix2::zeros();
        for i in 0..2 {
            for j in 0..2 {
                let am = Complex::new(self.a[(i, j)], 0.0) - if i == j { m2 } else { Complex::new(0.0, 0.0) };
                let id = if i == j { f2 } else { Complex::new(0.0, 0.0) };
                out[(i, j)] = (id + dd * am).re;
            }
        }
        out
    }

    /// The position propagator C(t) = cosh(√A·t): (r, θ)(t) = C(t)·(r0, θ0)
    /// for a launch at rest (the position part of [`LinearSolution::state`]).
    pub fn position_matrix(&self, t_s: f64) -> Matrix2<f64> {
        self.matrix_fn(f_cosh, df_cosh, t_s)
    }

    /// The state at `t_s` from r(0) = r0, θ(0) = θ0, ṙ(0) = θ̇(0) = 0.
    pub fn state(&self, r0_m: f64, theta0_rad: f64, t_s: f64) -> LinearState {
        let x0 = Vector2::new(r0_m, theta0_rad);
        let x = self.position_matrix(t_s) * x0;
        // ẋ = √A sinh(√A t) x₀ = A·(sinh(√A t)/√A)·x₀; h(μ) = √μ sinh(√μ t).
        let v = self.matrix_fn(f_sinh, df_sinh, t_s) * x0;
        LinearState { t_s, r_m: x[0], theta_rad: x[1], r_dot_m_per_s: v[0], theta_dot_rad_per_s: v[1] }
    }

    /// The system matrix A = P·M, s⁻².
    pub fn system_matrix(&self) -> Matrix2<f64> {
        self.a
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stability::{Analysis, Drive, PlaneSlopes};
    use crate::units::*;

    fn rk4(a: &Matrix2<f64>, x0: Vector2<f64>, t_end: f64, n: usize) -> (Vector2<f64>, Vector2<f64>) {
        // y = (x, v), ẏ = (v, A x)
        let h = t_end / n as f64;
        let (mut x, mut v) = (x0, Vector2::zeros());
        for _ in 0..n {
            let k1x = v;
            let k1v = a * x;
            let k2x = v + k1v * (h / 2.0);
            let k2v = a * (x + k1x * (h / 2.0));
            let k3x = v + k2v * (h / 2.0);
            let k3v = a * (x + k2x * (h / 2.0));
            let k4x = v + k3v * h;
            let k4v = a * (x + k3x * h);
            x += (k1x + k2x * 2.0 + k3x * 2.0 + k4x) * (h / 6.0);
            v += (k1v + k2v * 2.0 + k3v * 2.0 + k4v) * (h / 6.0);
        }
        (x, v)
    }

    fn check(m: FlightMatrix, p: f64, r0: f64, th0: f64, t: f64) {
        let sol = LinearSolution::new(&m, p);
        let s = sol.state(r0, th0, t);
        let (x, v) = rk4(&sol.system_matrix(), Vector2::new(r0, th0), t, 40_000);
        let rel = |a: f64, b: f64, scale: f64| (a - b).abs() / scale;
        let sx = x.abs().max().max(1e-300);
        let sv = v.abs().max().max(1e-300);
        assert!(rel(s.r_m, x[0], sx) < 1e-8, "r {} vs {}", s.r_m, x[0]);
        assert!(rel(s.theta_rad, x[1], sx) < 1e-8, "θ {} vs {}", s.theta_rad, x[1]);
        assert!(rel(s.r_dot_m_per_s, v[0], sv) < 1e-8, "ṙ {} vs {}", s.r_dot_m_per_s, v[0]);
        assert!(rel(s.theta_dot_rad_per_s, v[1], sv) < 1e-8);
    }

    #[test]
    fn agrees_with_numerical_integration_paper_case() {
        let slopes = PlaneSlopes {
            b_theta_m: n_per_mw_deg_to_si(-2.0),
            b_s_m: n_per_mw_mm_to_si(-0.4),
            b_theta_l: mnm_per_mw_deg_to_si(-70.0),
            b_s_l: mnm_per_mw_mm_to_si(20.0),
        };
        let m = FlightMatrix::new(&slopes, 0.07, 1e-4);
        for (r0, th0) in [(1e-3, 0.0), (0.0, 0.01), (-2e-3, 0.005)] {
            check(m, 2750.0, r0, th0, 3.0);
        }
    }

    #[test]
    fn agrees_with_numerical_integration_other_regimes() {
        // beam-riding, divergent, degenerate δ = 0 with a Jordan block, and μ = 0.
        check(FlightMatrix { a: -4.0, b: 1.0, c: -0.75, d: -2.0 }, 1.0, 0.3, -0.2, 20.0);
        check(FlightMatrix { a: 3.0, b: 1.0, c: 1.0, d: 1.0 }, 2.0, 0.1, 0.1, 2.0);
        check(FlightMatrix { a: -1.0, b: 1.0, c: 0.0, d: -1.0 }, 3.0, 0.2, 0.1, 5.0);
        check(FlightMatrix { a: 0.0, b: 1.0, c: 0.0, d: 0.0 }, 1.0, 0.2, 0.1, 5.0);
    }

    #[test]
    fn eq9_is_the_growing_part_of_the_exact_solution() {
        // For κt ≫ 1 the exact solution approaches Eq. (9) with the exact
        // phases; the residual shrinks like e^(−2κt).
        let slopes = PlaneSlopes {
            b_theta_m: n_per_mw_deg_to_si(-2.0),
            b_s_m: n_per_mw_mm_to_si(-0.4),
            b_theta_l: mnm_per_mw_deg_to_si(-70.0),
            b_s_l: mnm_per_mw_mm_to_si(20.0),
        };
        let an = Analysis::new(&slopes, &Drive { mass_kg: 0.07, inertia_kg_m2: 1e-4, power_w: 2750.0 });
        let sol = an.solution();
        let (r0, th0) = (1e-3, 0.0);
        let (k, w) = (an.kappa_per_s, an.omega_rad_per_s);
        let rho = an.amplitude_ratio_rad_per_m.unwrap();
        let dphi = an.phase_shift_rad.unwrap();
        let t = 6.0;
        let s = sol.state(r0, th0, t);
        // Growing mode z(t) = R·e^{λt} with Re z = r and Re(λz) = ṙ, so
        // Im z = (κr − ṙ)/ω; Eq. (9) then predicts θ = Re[ϱ e^{iΔφ} z].
        let z = Complex::new(s.r_m, (k * s.r_m - s.r_dot_m_per_s) / w);
        let ratio = Complex::from_polar(rho, dphi);
        let theta_pred = (ratio * z).re;
        let rel = (theta_pred - s.theta_rad).abs() / (ratio * z).norm();
        assert!(rel < 1e-4 && rel > 0.0, "rel {rel}");
        // Eq. (11) gives a phase consistent with r0 at t = 0: tan φ relation.
        let phi = an.phase_eq11(r0, th0).unwrap();
        assert!(((phi + dphi).cos() / phi.cos() * rho * r0 - th0).abs() < 1e-12);
    }
}
