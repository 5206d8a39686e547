//! Closed-loop beam positioning designed from the linear model: the beam
//! follows the craft (Takahashi and Ohnishi, paper §4.5) with the attitude
//! feedback the paper's §4 asks for, as a discrete-time LQR per pulse.
//!
//! **The pulse map.** Eqs. (3)–(4) applied once per pulse, in both lateral
//! planes, with the pulsed simulator's conventions (θx = atan2(−n_x, n_z),
//! c_m_x = b_θ^(m)·θx + b_s^(m)·r_x, J·Δθ̇x = E·c_L_x). The state just before
//! pulse k is
//!
//! ```text
//!   z = [X, Y, Vx, Vy, θx, θy, Ωx, Ωy]
//! ```
//!
//! (centre-of-mass position from the lab axis, m; velocity, m/s; tilts, rad;
//! transverse angular momentum per J_t, Ωx = −L_y/J_t, Ωy = L_x/J_t, rad/s).
//! The input is the beam axis u = [u_x, u_y] in the lab, m; the craft's
//! offset from the beam is r = X − u. With a..d of Eq. (4) per unit power
//! ([`FlightMatrix`]) and the pulse energy E:
//!
//! ```text
//!   pulse:  V⁺ = V + E·(a·(X − u) + b·θ)      Ω⁺ = Ω + E·(c·(X − u) + d·θ)
//!   drift:  X′ = X + T·V⁺                      ζ′ = e^{iΛT}·ζ + (e^{iΛT} − 1)/(iΛ)·Ω̃⁺
//! ```
//!
//! with T = 1/f, ζ = θx + i·θy, Ω̃ = Ωx + i·Ωy and the precession rate
//! Λ = J_a·ω_s/J_t of a craft spinning at ω_s (the linearised torque-free
//! motion ṅ = L × n/J_t; Λ = 0 gives ζ′ = ζ + T·Ω̃⁺). Hence
//! z_{k+1} = A·z_k + B·u_k ([`PulseModel::matrices`]). The fields are taken
//! isotropic (the s-plane slopes in every direction); the k-plane slopes of
//! Eq. (20) and the Lorentz widths of Eq. (18) are what the pulsed simulator
//! adds.
//!
//! **The cost.** Σ_k zᵀQz + wᵀRw with w = u − X the beam's position relative
//! to the craft (Bryson's rule: Q = diag(1/X_ref², 1/X_ref², 0, 0,
//! 1/θ_ref², 1/θ_ref², 0, 0), R = I/w_ref², [`Weights`]): the craft is held
//! near the lab axis and upright, with the beam near the craft.
//!
//! **Latency** of L pulses: the controller at pulse k knows the measurements
//! up to pulse k − L and every beam position it commanded. The design state
//! is ξ_k = [z_{k−L}, u_{k−L}, …, u_{k−1}] (the latency as delay states),
//! ξ_{k+1} = Ā·ξ_k + B̄·u_k ([`augment`]), with the stage cost
//! z_{k−L}ᵀQz_{k−L} + (u_k − X̂_k)ᵀR(u_k − X̂_k), X̂_k the craft position
//! that ξ_k predicts, z_k = M·ξ_k. The gain u_k = −K̄·ξ_k solves the
//! discrete algebraic Riccati equation with a cross term ([`dare`], by the
//! structure-preserving doubling iteration). Its closed form: K̄ = K₀·M, the
//! delay-free gain applied to the predicted state, and the closed-loop
//! eigenvalues are those of A − B·K₀ with L·2 more at 0 (tested).
//!
//! **Measurements.** Offset and tilt, y = [X, Y, θx, θy] (the paper's
//! attitude feedback). Two successive measurements and the beam position
//! between them give the state exactly in the linear model (a deadbeat
//! observer, [`LqrDesign::observer`]): z_j = E_y·[y_{j−1}; y_j] + E_u·u_{j−1}.
//! The controller is then a PD law on the measured offset and tilt (the
//! derivative from the last two measurements) with a predictor over the
//! beam positions still in flight: u_k = −G_y·[y_{k−L−1}; y_{k−L}] −
//! G_u·[u_{k−L−1}, …, u_{k−1}] ([`LqrDesign::measurement_gains`]).

use nalgebra::DMatrix;

use super::{FlightMatrix, PlaneSlopes};

/// Dimension of the pulse-map state z.
pub const N_STATE: usize = 8;
/// Inputs: the beam axis (u_x, u_y).
pub const N_INPUT: usize = 2;
/// Measurements: X, Y, θx, θy.
pub const N_OUTPUT: usize = 4;
/// Indices of the measured components of z.
pub const MEASURED: [usize; N_OUTPUT] = [0, 1, 4, 5];

/// Why a design could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControlError {
    #[error("{what}: expected {expected}, found {found}")]
    Invalid { what: &'static str, expected: &'static str, found: String },
    #[error("Riccati equation: {message}")]
    Riccati { message: String },
    #[error(
        "the tilt rate is not observable from one tilt per pulse: the precession per pulse Λ·T = {phase_rad} rad is a multiple of 2π; choose another spin rate"
    )]
    Unobservable { phase_rad: f64 },
}

fn invalid(what: &'static str, expected: &'static str, found: f64) -> ControlError {
    ControlError::Invalid { what, expected, found: found.to_string() }
}

fn positive(what: &'static str, v: f64) -> Result<f64, ControlError> {
    if v.is_finite() && v > 0.0 { Ok(v) } else { Err(invalid(what, "a finite positive number", v)) }
}

/// The craft, laser and spin that set the pulse map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PulseDrive {
    pub mass_kg: f64,
    pub inertia_transverse_kg_m2: f64,
    pub inertia_axial_kg_m2: f64,
    pub pulse_energy_j: f64,
    pub rep_rate_hz: f64,
    /// Spin about the symmetry axis, rad/s.
    pub spin_rad_per_s: f64,
}

/// The linearised pulse map of Eqs. (3)–(4) (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PulseModel {
    /// a..d of Eq. (4) per unit power.
    pub matrix: FlightMatrix,
    /// E, J.
    pub pulse_energy_j: f64,
    /// T = 1/f, s.
    pub period_s: f64,
    /// Λ = J_a·ω_s/J_t, rad/s.
    pub precession_rad_per_s: f64,
}

impl PulseModel {
    pub fn new(slopes: &PlaneSlopes, d: &PulseDrive) -> Result<Self, ControlError> {
        let m = positive("mass_kg", d.mass_kg)?;
        let jt = positive("inertia_transverse_kg_m2", d.inertia_transverse_kg_m2)?;
        let ja = positive("inertia_axial_kg_m2", d.inertia_axial_kg_m2)?;
        let e = positive("pulse_energy_J", d.pulse_energy_j)?;
        let f = positive("rep_rate_Hz", d.rep_rate_hz)?;
        if !d.spin_rad_per_s.is_finite() {
            return Err(invalid("spin_rad_per_s", "a finite spin rate", d.spin_rad_per_s));
        }
        if slopes.to_array().iter().any(|v| !v.is_finite()) {
            return Err(ControlError::Invalid {
                what: "slopes",
                expected: "finite numbers",
                found: format!("{slopes:?}"),
            });
        }
        Ok(PulseModel {
            matrix: FlightMatrix::new(slopes, m, jt),
            pulse_energy_j: e,
            period_s: 1.0 / f,
            precession_rad_per_s: ja * d.spin_rad_per_s / jt,
        })
    }

    /// A (8×8) and B (8×2) of z_{k+1} = A·z_k + B·u_k.
    pub fn matrices(&self) -> (DMatrix<f64>, DMatrix<f64>) {
        let (e, t, lam) = (self.pulse_energy_j, self.period_s, self.precession_rad_per_s);
        let m = self.matrix;
        let mut pz = DMatrix::<f64>::identity(N_STATE, N_STATE);
        let mut pu = DMatrix::<f64>::zeros(N_STATE, N_INPUT);
        for ax in 0..2 {
            let (x, v, th, w) = (ax, 2 + ax, 4 + ax, 6 + ax);
            pz[(v, x)] += e * m.a;
            pz[(v, th)] += e * m.b;
            pu[(v, ax)] -= e * m.a;
            pz[(w, x)] += e * m.c;
            pz[(w, th)] += e * m.d;
            pu[(w, ax)] -= e * m.c;
        }
        let mut d = DMatrix::<f64>::identity(N_STATE, N_STATE);
        d[(0, 2)] = t;
        d[(1, 3)] = t;
        let (sn, cs) = (lam * t).sin_cos();
        // (e^{iΛT} − 1)/(iΛ) = (sin ΛT + i·2 sin²(ΛT/2))/Λ, → T as Λ → 0.
        let (re, im) = if lam == 0.0 { (t, 0.0) } else { (sn / lam, 2.0 * (0.5 * lam * t).sin().powi(2) / lam) };
        d[(4, 4)] = cs;
        d[(4, 5)] = -sn;
        d[(5, 4)] = sn;
        d[(5, 5)] = cs;
        d[(4, 6)] = re;
        d[(4, 7)] = -im;
        d[(5, 6)] = im;
        d[(5, 7)] = re;
        (&d * &pz, &d * &pu)
    }
}

/// The cost weights (Bryson's rule: the inverse squares of the acceptable
/// excursions).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weights {
    /// Acceptable craft position from the lab axis, m.
    pub position_ref_m: f64,
    /// Acceptable tilt, rad.
    pub tilt_ref_rad: f64,
    /// Acceptable beam position relative to the craft, m.
    pub beam_offset_ref_m: f64,
}

impl Default for Weights {
    fn default() -> Self {
        Weights { position_ref_m: 0.005, tilt_ref_rad: 0.02, beam_offset_ref_m: 0.002 }
    }
}

impl Weights {
    /// Every reference finite and positive; the error names the field.
    pub fn check(&self) -> Result<(), ControlError> {
        positive("position_ref_m", self.position_ref_m)?;
        positive("tilt_ref_rad", self.tilt_ref_rad)?;
        positive("beam_offset_ref_m", self.beam_offset_ref_m)?;
        Ok(())
    }

    /// Q (8×8) on z and R (2×2) on w = u − X.
    pub fn matrices(&self) -> (DMatrix<f64>, DMatrix<f64>) {
        let mut q = DMatrix::<f64>::zeros(N_STATE, N_STATE);
        for i in 0..2 {
            q[(i, i)] = self.position_ref_m.powi(-2);
            q[(4 + i, 4 + i)] = self.tilt_ref_rad.powi(-2);
        }
        (q, DMatrix::<f64>::identity(N_INPUT, N_INPUT) * self.beam_offset_ref_m.powi(-2))
    }
}

/// The pulse map with the latency as delay states (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Augmented {
    /// Ā, (n + m·L)².
    pub a: DMatrix<f64>,
    /// B̄, (n + m·L) × m.
    pub b: DMatrix<f64>,
    /// M: z_k = M·ξ_k, M = [A^L, A^{L−1}·B, …, B].
    pub predict: DMatrix<f64>,
}

/// ξ_k = [z_{k−L}, u_{k−L}, …, u_{k−1}], ξ_{k+1} = Ā·ξ_k + B̄·u_k.
pub fn augment(a: &DMatrix<f64>, b: &DMatrix<f64>, latency_pulses: usize) -> Augmented {
    let (n, m, l) = (a.nrows(), b.ncols(), latency_pulses);
    if l == 0 {
        return Augmented { a: a.clone(), b: b.clone(), predict: DMatrix::identity(n, n) };
    }
    let dim = n + m * l;
    let mut aa = DMatrix::<f64>::zeros(dim, dim);
    aa.view_mut((0, 0), (n, n)).copy_from(a);
    aa.view_mut((0, n), (n, m)).copy_from(b);
    for i in 0..l - 1 {
        aa.view_mut((n + m * i, n + m * (i + 1)), (m, m)).fill_with_identity();
    }
    let mut bb = DMatrix::<f64>::zeros(dim, m);
    bb.view_mut((n + m * (l - 1), 0), (m, m)).fill_with_identity();
    let mut predict = DMatrix::<f64>::zeros(n, dim);
    let mut power = DMatrix::<f64>::identity(n, n);
    for j in (0..l).rev() {
        // block j multiplies u_{k−L+j}: A^{L−1−j}·B
        predict.view_mut((0, n + m * j), (n, m)).copy_from(&(&power * b));
        power = &power * a;
    }
    predict.view_mut((0, 0), (n, n)).copy_from(&power);
    Augmented { a: aa, b: bb, predict }
}

/// The stabilising solution P of the discrete algebraic Riccati equation
/// with a cross term, for the stage cost xᵀQx + 2xᵀNu + uᵀRu,
///
/// ```text
///   P = Q + AᵀPA − (AᵀPB + N)(R + BᵀPB)⁻¹(BᵀPA + Nᵀ),
/// ```
///
/// and the gain K = (R + BᵀPB)⁻¹(BᵀPA + Nᵀ) of u = −K·x. The cross term is
/// removed (A − BR⁻¹Nᵀ, Q − NR⁻¹Nᵀ) and the equation solved by the
/// structure-preserving doubling iteration (Chu, Fan and Lin 2005), which
/// converges quadratically; the result must satisfy the equation to 1e-9 of
/// ‖P‖ and make A − BK stable.
pub fn dare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n: &DMatrix<f64>,
) -> Result<(DMatrix<f64>, DMatrix<f64>), ControlError> {
    let fail = |message: String| ControlError::Riccati { message };
    let r_inv = r.clone().try_inverse().ok_or_else(|| fail("R is singular".into()))?;
    let dim = a.nrows();
    let id = DMatrix::<f64>::identity(dim, dim);
    let mut ak = a - b * &r_inv * n.transpose();
    let mut g = b * &r_inv * b.transpose();
    let mut h = q - n * &r_inv * n.transpose();
    let mut converged = false;
    for _ in 0..100 {
        let w = (&id + &g * &h).lu();
        let wa = w.solve(&ak).ok_or_else(|| fail("I + G·H is singular".into()))?;
        let wg = w.solve(&g).ok_or_else(|| fail("I + G·H is singular".into()))?;
        let h_next = &h + ak.transpose() * &h * &wa;
        g = &g + &ak * &wg * ak.transpose();
        g = 0.5 * (&g + g.transpose());
        ak = &ak * &wa;
        let change = (&h_next - &h).norm();
        h = 0.5 * (&h_next + h_next.transpose());
        if !h.iter().all(|v| v.is_finite()) {
            return Err(fail("the doubling iteration diverged (is the pair (A, B) stabilisable?)".into()));
        }
        if change <= 1e-15 * h.norm() {
            converged = true;
            break;
        }
    }
    if !converged {
        return Err(fail("the doubling iteration did not converge in 100 steps".into()));
    }
    let p = h;
    let s = r + b.transpose() * &p * b;
    let k = s
        .clone()
        .lu()
        .solve(&(b.transpose() * &p * a + n.transpose()))
        .ok_or_else(|| fail("R + BᵀPB is singular".into()))?;
    let residual = q + a.transpose() * &p * a - (a.transpose() * &p * b + n) * &k - &p;
    if residual.norm() > 1e-9 * p.norm().max(f64::MIN_POSITIVE) {
        return Err(fail(format!("residual {:.3e} of ‖P‖ = {:.3e}", residual.norm(), p.norm())));
    }
    let rho = spectral_radius(&(a - b * &k));
    if rho >= 1.0 {
        return Err(fail(format!("the closed loop is not stable (spectral radius {rho})")));
    }
    Ok((p, k))
}

/// The largest |eigenvalue| of a square matrix.
pub fn spectral_radius(m: &DMatrix<f64>) -> f64 {
    m.complex_eigenvalues().iter().map(|c| c.norm()).fold(0.0, f64::max)
}

/// The designed controller for one latency (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct LqrDesign {
    pub latency_pulses: usize,
    /// A, B of the pulse map.
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    pub augmented: Augmented,
    /// K̄, 2 × (8 + 2L): u_k = −K̄·ξ_k.
    pub gain: DMatrix<f64>,
    /// The Riccati solution of the augmented problem.
    pub riccati: DMatrix<f64>,
}

impl LqrDesign {
    /// The LQR of the delay-augmented pulse map for the weights.
    pub fn new(model: &PulseModel, weights: &Weights, latency_pulses: usize) -> Result<Self, ControlError> {
        weights.check()?;
        let (a, b) = model.matrices();
        let (q, r) = weights.matrices();
        let aug = augment(&a, &b, latency_pulses);
        let dim = aug.a.nrows();
        let mut cx = DMatrix::<f64>::zeros(N_INPUT, N_STATE);
        cx[(0, 0)] = 1.0;
        cx[(1, 1)] = 1.0;
        let cm = &cx * &aug.predict;
        let mut qbar = DMatrix::<f64>::zeros(dim, dim);
        qbar.view_mut((0, 0), (N_STATE, N_STATE)).copy_from(&q);
        qbar += cm.transpose() * &r * &cm;
        let nbar = -(cm.transpose() * &r);
        let (riccati, gain) = dare(&aug.a, &aug.b, &qbar, &r, &nbar)?;
        Ok(LqrDesign { latency_pulses, a, b, augmented: aug, gain, riccati })
    }

    /// Ā − B̄·K̄: the closed loop with the state known (late).
    pub fn closed_loop(&self) -> DMatrix<f64> {
        &self.augmented.a - &self.augmented.b * &self.gain
    }

    /// E_y (8×8) and E_u (8×2) of the deadbeat observer
    /// z_j = E_y·[y_{j−1}; y_j] + E_u·u_{j−1}, from [y_{j−1}; y_j] =
    /// [C; C·A]·z_{j−1} + [0; C·B]·u_{j−1}; an error where [C; C·A] is
    /// singular (a spin whose precession per pulse is a multiple of 2π).
    pub fn observer(&self, phase_rad: f64) -> Result<(DMatrix<f64>, DMatrix<f64>), ControlError> {
        let c = DMatrix::<f64>::from_fn(N_OUTPUT, N_STATE, |i, j| if MEASURED[i] == j { 1.0 } else { 0.0 });
        let mut o = DMatrix::<f64>::zeros(2 * N_OUTPUT, N_STATE);
        o.view_mut((0, 0), (N_OUTPUT, N_STATE)).copy_from(&c);
        o.view_mut((N_OUTPUT, 0), (N_OUTPUT, N_STATE)).copy_from(&(&c * &self.a));
        let sv = o.clone().svd(false, false).singular_values;
        if sv.min() <= 1e-9 * sv.max() {
            return Err(ControlError::Unobservable { phase_rad });
        }
        let o_inv = o.try_inverse().ok_or(ControlError::Unobservable { phase_rad })?;
        let mut cb = DMatrix::<f64>::zeros(2 * N_OUTPUT, N_INPUT);
        cb.view_mut((N_OUTPUT, 0), (N_OUTPUT, N_INPUT)).copy_from(&(&c * &self.b));
        let ey = &self.a * &o_inv;
        let eu = &self.b - &ey * &cb;
        Ok((ey, eu))
    }

    /// The measurement form of the gain scaled by `scale` (1: the design):
    /// u_k = −G_y·[y_{k−L−1}; y_{k−L}] − G_u·[u_{k−L−1}, u_{k−L}, …, u_{k−1}]
    /// with G_y = K_z·E_y and G_u = [K_z·E_u, K_1, …, K_L] for
    /// K̄ = [K_z, K_1, …, K_L].
    pub fn law(&self, scale: f64, phase_rad: f64) -> Result<MeasurementLaw, ControlError> {
        if !scale.is_finite() {
            return Err(invalid("gain scale", "a finite number", scale));
        }
        let (ey, eu) = self.observer(phase_rad)?;
        let l = self.latency_pulses;
        let kz = self.gain.columns(0, N_STATE).into_owned();
        let gy = &kz * ey;
        let mut gu = DMatrix::<f64>::zeros(N_INPUT, N_INPUT * (l + 1));
        gu.view_mut((0, 0), (N_INPUT, N_INPUT)).copy_from(&(&kz * eu));
        if l > 0 {
            gu.view_mut((0, N_INPUT), (N_INPUT, N_INPUT * l)).copy_from(&self.gain.columns(N_STATE, N_INPUT * l));
        }
        Ok(MeasurementLaw { latency_pulses: l, g_y: gy * scale, g_u: gu * scale })
    }
}

/// The controller in measurement form ([`LqrDesign::law`]).
#[derive(Debug, Clone, PartialEq)]
pub struct MeasurementLaw {
    pub latency_pulses: usize,
    /// G_y, 2×8, on [y_{k−L−1}; y_{k−L}] with y = [X, Y, θx, θy].
    pub g_y: DMatrix<f64>,
    /// G_u, 2 × 2(L+1), on [u_{k−L−1}, …, u_{k−1}].
    pub g_u: DMatrix<f64>,
}

/// Spectral radius of the loop z_{k+1} = A·z_k − B·K·z_{k−L}: a state
/// feedback applied L pulses late without a predictor.
pub fn delayed_radius(a: &DMatrix<f64>, b: &DMatrix<f64>, k: &DMatrix<f64>, latency_pulses: usize) -> f64 {
    let (n, l) = (a.nrows(), latency_pulses);
    let dim = n * (l + 1);
    let mut t = DMatrix::<f64>::zeros(dim, dim);
    t.view_mut((0, 0), (n, n)).copy_from(a);
    {
        let mut v = t.view_mut((0, n * l), (n, n));
        v -= b * k;
    }
    for i in 0..l {
        t.view_mut((n * (i + 1), n * i), (n, n)).fill_with_identity();
    }
    spectral_radius(&t)
}

/// Spectral radius of the linear pulse map under the proportional follower
/// of [`crate::sim::BeamFeedback`] (noise-free): u_k = u_{k−1} +
/// gain·(X_{k−L} − u_{k−1}) per axis. The state is [z_k, u_{k−1}, X_{k−1},
/// …, X_{k−L}].
pub fn proportional_radius(a: &DMatrix<f64>, b: &DMatrix<f64>, gain: f64, latency_pulses: usize) -> f64 {
    let (n, m, l) = (N_STATE, N_INPUT, latency_pulses);
    let dim = n + m + m * l;
    // u_k as a row block over the state.
    let mut uk = DMatrix::<f64>::zeros(m, dim);
    for ax in 0..m {
        uk[(ax, n + ax)] = 1.0 - gain;
        let col = if l == 0 { ax } else { n + m + m * (l - 1) + ax };
        uk[(ax, col)] += gain;
    }
    let mut t = DMatrix::<f64>::zeros(dim, dim);
    let mut top = b * &uk;
    {
        let mut v = top.view_mut((0, 0), (n, n));
        v += a;
    }
    t.view_mut((0, 0), (n, dim)).copy_from(&top);
    t.view_mut((n, 0), (m, dim)).copy_from(&uk);
    if l > 0 {
        for ax in 0..m {
            t[(n + m + ax, ax)] = 1.0;
        }
        for i in 1..l {
            t.view_mut((n + m + m * i, n + m + m * (i - 1)), (m, m)).fill_with_identity();
        }
    }
    spectral_radius(&t)
}

#[cfg(test)]
#[path = "control_tests.rs"]
mod tests;
