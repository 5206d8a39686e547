//! Ballistic segments between laser pulses, and the pulse phase from the
//! kinematics.
//!
//! Between two pulses the craft flies free (paper §3.A: the momentum changes
//! only at a pulse, Eqs. (1), (2)):
//!
//! * **centre of mass**: a parabola under a known gravity vector **g** (the
//!   free-fall acceleration in the calibration frame: (0, 0, −g₀) for a level
//!   frame, or the campaign's estimate, [`super::gravity::estimate_gravity`]).
//!   With τ = t − t_ref, x_j(τ) − g_j·τ²/2 = x₀_j + v_j·τ for each lab axis
//!   j: three linear least-squares fits in (x₀, v).
//! * **attitude**: torque-free rotation of an axisymmetric body. The angular
//!   momentum L is constant in the lab; the body rotates about L at the rate
//!   |L|/J_t and, relative to that, about its own axis at
//!   λ = (Ω·n)·(J_t − J_a)/J_a, with Ω = L/J_t:
//!   R(τ) = exp([Ω]×τ)·R₀·Rz(λτ). For a non-spinning craft (ω ⊥ n) λ = 0 and
//!   this is a constant angular velocity ω = Ω; with spin the axis n(τ) =
//!   exp([Ω]×τ)·n₀ precesses about L at |L|/J_t. The fit removes the body
//!   spin λτ, takes the rotation vectors ρᵢ = log(Rᵢ·Rz(−λτᵢ)·R₀⁻¹), fits
//!   ρ = a + Ω·τ per component by linear least squares, moves R₀ ← exp(a)·R₀
//!   and repeats until a = 0 and λ is consistent (a Newton step on λ, so
//!   that prolate bodies converge too). Valid while |Ω|·(segment half
//!   length) < π.
//!
//! Then ΔL = J_t·(Ω_after − Ω_before), the full vector (axial part included).
//!
//! Without a laser log, only the repetition rate is known: the pulse phase is
//! found from the velocity jumps ([`estimate_phase`]).

use nalgebra::{Matrix2, Rotation3, Vector2, Vector3};

use super::rigid::log_rotation;
use crate::pose::Pose;

/// Why a segment cannot be fitted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SegmentError {
    #[error("a segment fit needs at least {needed} frames, found {found}")]
    TooFewFrames { found: usize, needed: usize },
    #[error("all frames of the segment have the same time")]
    Degenerate,
    #[error("pulse phase: {what}")]
    Phase { what: String },
}

/// A straight-line least-squares fit y = value + rate·τ, τ = t − t_ref.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineFit {
    /// Value at t_ref.
    pub value: f64,
    /// Slope.
    pub rate: f64,
    /// (XᵀX)⁻¹ of the design [1, τ]: multiply by σ² for the covariance of (value, rate).
    pub cov_unscaled: Matrix2<f64>,
    /// Residual sum of squares.
    pub rss: f64,
    pub n: usize,
}

impl LineFit {
    /// Fit (τᵢ, yᵢ); needs ≥ 2 distinct τ.
    pub fn fit(tau: &[f64], y: &[f64]) -> Option<LineFit> {
        let n = tau.len().min(y.len());
        if n < 2 {
            return None;
        }
        let (mut s1, mut s2, mut sy, mut sty) = (0.0, 0.0, 0.0, 0.0);
        for i in 0..n {
            s1 += tau[i];
            s2 += tau[i] * tau[i];
            sy += y[i];
            sty += tau[i] * y[i];
        }
        let s0 = n as f64;
        let det = s0 * s2 - s1 * s1;
        if det.is_nan() || det <= 1e-14 * s0 * s2.max(f64::MIN_POSITIVE) {
            return None;
        }
        let value = (s2 * sy - s1 * sty) / det;
        let rate = (s0 * sty - s1 * sy) / det;
        let mut rss = 0.0;
        for i in 0..n {
            rss += (y[i] - value - rate * tau[i]).powi(2);
        }
        let cov_unscaled = Matrix2::new(s2, -s1, -s1, s0) / det;
        Some(LineFit { value, rate, cov_unscaled, rss, n })
    }

    #[inline]
    pub fn at(&self, tau: f64) -> f64 {
        self.value + self.rate * tau
    }

    /// Unscaled variance of the value at τ: [1, τ]·(XᵀX)⁻¹·[1, τ]ᵀ.
    #[inline]
    pub fn var_at_unscaled(&self, tau: f64) -> f64 {
        let x = Vector2::new(1.0, tau);
        (x.transpose() * self.cov_unscaled * x)[(0, 0)]
    }

    /// Unscaled variance of the rate.
    #[inline]
    pub fn var_rate_unscaled(&self) -> f64 {
        self.cov_unscaled[(1, 1)]
    }

    /// Degrees of freedom n − 2.
    pub fn dof(&self) -> usize {
        self.n.saturating_sub(2)
    }
}

/// The ballistic, torque-free fit of one segment between pulses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentFit {
    /// Reference time (the mean frame time of the segment), s.
    pub t_ref_s: f64,
    pub t_first_s: f64,
    pub t_last_s: f64,
    pub n_frames: usize,
    /// The gravity vector the fit assumed (free-fall acceleration, calibration frame), m/s².
    pub gravity_m_s2: Vector3<f64>,
    /// Centre-of-mass fits per lab axis j, of x_j − g_j·τ²/2.
    pub com: [LineFit; 3],
    /// Rotation at t_ref (without the fitted offset `att[j].value`, which is ~0 at convergence).
    pub rotation_ref: Rotation3<f64>,
    /// Rotation-vector fits per lab axis: ρ_j = a_j + Ω_j·τ (rate = Ω_j, rad/s).
    pub att: [LineFit; 3],
    /// Ω = L/J_t in the lab, rad/s (the angular velocity for a non-spinning craft).
    pub omega_rad_per_s: Vector3<f64>,
    /// Body spin relative to the precession, λ = (Ω·n)(J_t − J_a)/J_a, rad/s.
    pub spin_rel_rad_per_s: f64,
    /// RMS centre-of-mass residual, m (√(Σ residual²/n_frames), all axes).
    pub rms_m: f64,
    /// RMS rotation residual, rad.
    pub rms_rad: f64,
}

impl SegmentFit {
    #[inline]
    fn tau(&self, t_s: f64) -> f64 {
        t_s - self.t_ref_s
    }

    /// Centre-of-mass position at `t_s`.
    pub fn position(&self, t_s: f64) -> Vector3<f64> {
        let tau = self.tau(t_s);
        Vector3::from_fn(|j, _| self.com[j].at(tau) + 0.5 * self.gravity_m_s2[j] * tau * tau)
    }

    /// Centre-of-mass velocity at `t_s`.
    pub fn velocity(&self, t_s: f64) -> Vector3<f64> {
        let tau = self.tau(t_s);
        Vector3::from_fn(|j, _| self.com[j].rate + self.gravity_m_s2[j] * tau)
    }

    /// Body → lab rotation at `t_s`: exp([a + Ωτ]×)·R₀·Rz(λτ).
    pub fn rotation(&self, t_s: f64) -> Rotation3<f64> {
        let tau = self.tau(t_s);
        let rho = Vector3::new(self.att[0].at(tau), self.att[1].at(tau), self.att[2].at(tau));
        Rotation3::from_scaled_axis(rho)
            * self.rotation_ref
            * Rotation3::from_axis_angle(&Vector3::z_axis(), self.spin_rel_rad_per_s * tau)
    }

    /// Symmetry axis n at `t_s`.
    pub fn axis(&self, t_s: f64) -> Vector3<f64> {
        self.rotation(t_s) * Vector3::z()
    }

    /// Per-axis unscaled variance of the position at `t_s` (multiply by σ²_j).
    pub fn position_var_unscaled(&self, t_s: f64) -> Vector3<f64> {
        let tau = self.tau(t_s);
        Vector3::new(
            self.com[0].var_at_unscaled(tau),
            self.com[1].var_at_unscaled(tau),
            self.com[2].var_at_unscaled(tau),
        )
    }

    /// Per-axis unscaled variance of the rotation vector (lab, left perturbation) at `t_s`.
    pub fn rotation_var_unscaled(&self, t_s: f64) -> Vector3<f64> {
        let tau = self.tau(t_s);
        Vector3::new(
            self.att[0].var_at_unscaled(tau),
            self.att[1].var_at_unscaled(tau),
            self.att[2].var_at_unscaled(tau),
        )
    }

    /// Per-axis residual variances (σ² estimates, dof n − 2) of the
    /// centre-of-mass fit, m², and of the rotation fit, rad².
    pub fn residual_variances(&self) -> (Vector3<f64>, Vector3<f64>) {
        let d = self.com[0].dof().max(1) as f64;
        (
            Vector3::new(self.com[0].rss, self.com[1].rss, self.com[2].rss) / d,
            Vector3::new(self.att[0].rss, self.att[1].rss, self.att[2].rss) / d,
        )
    }
}

/// Centre-of-mass fits only (per lab axis, gravity `g` removed), about
/// `t_ref_s`. Used by the phase search, where the attitude is not needed.
pub fn fit_com(poses: &[Pose], t_ref_s: f64, g: &Vector3<f64>) -> Option<[LineFit; 3]> {
    let n = poses.len();
    let (mut s1, mut s2) = (0.0, 0.0);
    let mut sy = [0.0; 3];
    let mut sty = [0.0; 3];
    for p in poses {
        let tau = p.t_s - t_ref_s;
        s1 += tau;
        s2 += tau * tau;
        let y: [f64; 3] = std::array::from_fn(|j| p.com_m[j] - 0.5 * g[j] * tau * tau);
        for j in 0..3 {
            sy[j] += y[j];
            sty[j] += tau * y[j];
        }
    }
    let s0 = n as f64;
    let det = s0 * s2 - s1 * s1;
    if n < 2 || det.is_nan() || det <= 1e-14 * s0 * s2.max(f64::MIN_POSITIVE) {
        return None;
    }
    let cov = Matrix2::new(s2, -s1, -s1, s0) / det;
    let mut out = [LineFit { value: 0.0, rate: 0.0, cov_unscaled: cov, rss: 0.0, n }; 3];
    for j in 0..3 {
        out[j].value = (s2 * sy[j] - s1 * sty[j]) / det;
        out[j].rate = (s0 * sty[j] - s1 * sy[j]) / det;
    }
    for p in poses {
        let tau = p.t_s - t_ref_s;
        let y: [f64; 3] = std::array::from_fn(|j| p.com_m[j] - 0.5 * g[j] * tau * tau);
        for j in 0..3 {
            out[j].rss += (y[j] - out[j].value - out[j].rate * tau).powi(2);
        }
    }
    Some(out)
}

/// Fit a ballistic, torque-free segment to `poses` (time-ordered, ≥ 3).
/// `j_t`, `j_a`: transverse and axial moments of inertia (only their ratio
/// matters, for the spin term).
pub fn fit_segment(
    poses: &[Pose],
    gravity_m_s2: &Vector3<f64>,
    j_t: f64,
    j_a: f64,
) -> Result<SegmentFit, SegmentError> {
    let n = poses.len();
    if n < 3 {
        return Err(SegmentError::TooFewFrames { found: n, needed: 3 });
    }
    let t_ref = poses.iter().map(|p| p.t_s).sum::<f64>() / n as f64;
    let com = fit_com(poses, t_ref, gravity_m_s2).ok_or(SegmentError::Degenerate)?;
    let kfac = if j_a > 0.0 { (j_t - j_a) / j_a } else { 0.0 };
    // Start from the frame nearest the reference time.
    let mid = poses
        .iter()
        .enumerate()
        .min_by(|a, b| (a.1.t_s - t_ref).abs().total_cmp(&(b.1.t_s - t_ref).abs()))
        .map_or(0, |(i, _)| i);
    let mut r_ref = poses[mid].rotation;
    let mut lambda = 0.0;
    let cov = com[0].cov_unscaled;
    let tau_max = poses.iter().map(|p| (p.t_s - t_ref).abs()).fold(0.0, f64::max);
    for _ in 0..50 {
        let (att, rss_approx) = fit_rotation_vectors(poses, t_ref, &r_ref, lambda, cov, false)?;
        let a = Vector3::new(att[0].value, att[1].value, att[2].value);
        let omega = Vector3::new(att[0].rate, att[1].rate, att[2].rate);
        r_ref = Rotation3::from_scaled_axis(a) * r_ref;
        // Newton step on F(λ) = k·Ω(λ)·n − λ, with dΩ·n/dλ ≈ −1 (derotating by
        // λ about n removes λ from the rate along n): exact for the linear model.
        let step = (kfac * omega.dot(&(r_ref * Vector3::z())) - lambda) / (1.0 + kfac);
        lambda += step;
        // Converged far below the noise (or to rounding for exact data).
        let tol = 1e-15 + 1e-7 * (rss_approx.max(0.0) / n as f64).sqrt();
        if a.norm() <= tol && step.abs() * tau_max <= tol {
            break;
        }
    }
    let (att, _) = fit_rotation_vectors(poses, t_ref, &r_ref, lambda, cov, true)?;
    let omega = Vector3::new(att[0].rate, att[1].rate, att[2].rate);
    let rms_m = ((com[0].rss + com[1].rss + com[2].rss) / n as f64).sqrt();
    let rms_rad = ((att[0].rss + att[1].rss + att[2].rss) / n as f64).sqrt();
    Ok(SegmentFit {
        t_ref_s: t_ref,
        t_first_s: poses[0].t_s,
        t_last_s: poses[n - 1].t_s,
        n_frames: n,
        gravity_m_s2: *gravity_m_s2,
        com,
        rotation_ref: r_ref,
        att,
        omega_rad_per_s: omega,
        spin_rel_rad_per_s: lambda,
        rms_m,
        rms_rad,
    })
}

/// A segment fit of the centre of mass only (the attitude left at identity,
/// Ω = 0): what the phase search needs, at a fraction of the cost.
fn fit_segment_com(poses: &[Pose], gravity_m_s2: &Vector3<f64>) -> Option<SegmentFit> {
    let n = poses.len();
    if n < 3 {
        return None;
    }
    let t_ref = poses.iter().map(|p| p.t_s).sum::<f64>() / n as f64;
    let com = fit_com(poses, t_ref, gravity_m_s2)?;
    let zero = LineFit { value: 0.0, rate: 0.0, cov_unscaled: com[0].cov_unscaled, rss: 0.0, n };
    Some(SegmentFit {
        t_ref_s: t_ref,
        t_first_s: poses[0].t_s,
        t_last_s: poses[n - 1].t_s,
        n_frames: n,
        gravity_m_s2: *gravity_m_s2,
        com,
        rotation_ref: Rotation3::identity(),
        att: [zero; 3],
        omega_rad_per_s: Vector3::zeros(),
        spin_rel_rad_per_s: 0.0,
        rms_m: ((com[0].rss + com[1].rss + com[2].rss) / n as f64).sqrt(),
        rms_rad: 0.0,
    })
}

fn fit_rotation_vectors(
    poses: &[Pose],
    t_ref: f64,
    r_ref: &Rotation3<f64>,
    lambda: f64,
    cov: Matrix2<f64>,
    exact_rss: bool,
) -> Result<([LineFit; 3], f64), SegmentError> {
    let n = poses.len();
    let (mut s1, mut s2) = (0.0, 0.0);
    let mut sy = [0.0; 3];
    let mut sty = [0.0; 3];
    let mut syy = 0.0;
    let inv = r_ref.inverse();
    let rho_of = |p: &Pose| {
        let tau = p.t_s - t_ref;
        if lambda == 0.0 {
            return (tau, log_rotation(&(p.rotation * inv)));
        }
        let derot = Rotation3::from_axis_angle(&Vector3::z_axis(), -lambda * tau);
        (tau, log_rotation(&(p.rotation * derot * inv)))
    };
    for p in poses {
        let (tau, rho) = rho_of(p);
        s1 += tau;
        s2 += tau * tau;
        syy += rho.norm_squared();
        for j in 0..3 {
            sy[j] += rho[j];
            sty[j] += tau * rho[j];
        }
    }
    let s0 = n as f64;
    let det = s0 * s2 - s1 * s1;
    if det.is_nan() || det <= 0.0 {
        return Err(SegmentError::Degenerate);
    }
    let mut out = [LineFit { value: 0.0, rate: 0.0, cov_unscaled: cov, rss: 0.0, n }; 3];
    for j in 0..3 {
        out[j].value = (s2 * sy[j] - s1 * sty[j]) / det;
        out[j].rate = (s0 * sty[j] - s1 * sy[j]) / det;
    }
    // Σ residual² from the sums (cancellation-prone, enough for a convergence scale) …
    let mut rss = syy;
    for j in 0..3 {
        rss -= out[j].value * sy[j] + out[j].rate * sty[j];
    }
    // … or exactly, in a second pass.
    if exact_rss {
        for p in poses {
            let (tau, rho) = rho_of(p);
            for j in 0..3 {
                out[j].rss += (rho[j] - out[j].value - out[j].rate * tau).powi(2);
            }
        }
        rss = out[0].rss + out[1].rss + out[2].rss;
    }
    Ok((out, rss))
}

/// The time at which the before- and after-pulse centre-of-mass fits meet
/// (the position is continuous through an impulse, the velocity jumps):
/// d(t) = p_after(t) − p_before(t) is linear in t, d = α + Δv·t; the
/// weighted least-squares root over the three axes, and its variance.
/// `var_before`, `var_after`: per-axis σ² of the two fits' positions.
pub fn meeting_time(
    before: &SegmentFit,
    after: &SegmentFit,
    var_before: &Vector3<f64>,
    var_after: &Vector3<f64>,
    t_guess_s: f64,
) -> Option<(f64, f64)> {
    let (t1, t2) = (before.t_ref_s, after.t_ref_s);
    if t2 <= t1 {
        return None;
    }
    let d1 = after.position(t1) - before.position(t1);
    let d2 = after.position(t2) - before.position(t2);
    let beta = (d2 - d1) / (t2 - t1);
    let mut t = t_guess_s;
    let mut var_t = f64::INFINITY;
    for _ in 0..3 {
        let vb = before.position_var_unscaled(t).component_mul(var_before);
        let va = after.position_var_unscaled(t).component_mul(var_after);
        let (mut num, mut den) = (0.0, 0.0);
        for j in 0..3 {
            let w = 1.0 / (vb[j] + va[j]).max(f64::MIN_POSITIVE);
            // d_j(t) = d1_j + β_j (t − t1) = 0.
            num += w * beta[j] * (beta[j] * t1 - d1[j]);
            den += w * beta[j] * beta[j];
        }
        if !(den > 0.0 && den.is_finite()) {
            return None;
        }
        t = num / den;
        var_t = 1.0 / den;
    }
    (t.is_finite()).then_some((t, var_t))
}

/// The pulse phase found from the kinematics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseEstimate {
    /// A pulse time: pulses are at t₀ + k/f.
    pub t0_s: f64,
    /// 1σ of t₀, s (scaled by √(χ²/dof) when that exceeds 1).
    pub err_s: f64,
    /// Pulses whose meeting time entered the estimate.
    pub n_pulses: usize,
    /// χ²/dof of the individual meeting times about the common phase (≈ 1 when consistent).
    pub chi2_per_dof: f64,
}

/// Options of the phase search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseOptions {
    pub rep_rate_hz: f64,
    /// The gravity vector (free-fall acceleration, calibration frame), m/s².
    pub gravity_m_s2: Vector3<f64>,
    /// Frames with |t − t_pulse| < guard are excluded.
    pub guard_s: f64,
    /// Segments shorter than this are not used.
    pub min_frames: usize,
}

/// Pulse times t₀ + k/f inside (t_first, t_last).
pub fn pulse_grid(t0_s: f64, rep_rate_hz: f64, t_first_s: f64, t_last_s: f64) -> Vec<f64> {
    let period = 1.0 / rep_rate_hz;
    let mut out = Vec::new();
    let span = (t_last_s - t_first_s) / period;
    if !(t0_s.is_finite() && period.is_finite() && period > 0.0 && span.is_finite() && span < 1e7) {
        return out;
    }
    let k0 = ((t_first_s - t0_s) / period).floor() as i64;
    let mut k = k0;
    loop {
        let t = t0_s + k as f64 * period;
        if t >= t_last_s {
            break;
        }
        if t > t_first_s {
            out.push(t);
        }
        k += 1;
    }
    out
}

/// The segments (index ranges into `poses`) between consecutive pulses,
/// excluding frames within the guard of a pulse: segment i ends before
/// pulse i; the last one follows the last pulse. Returns also the number of
/// frames excluded by the guard.
pub fn split(poses: &[Pose], pulses: &[f64], guard_s: f64) -> (Vec<std::ops::Range<usize>>, usize) {
    let mut out = Vec::with_capacity(pulses.len() + 1);
    let mut guarded = 0;
    let mut i = 0;
    for k in 0..=pulses.len() {
        let end_t = pulses.get(k).copied().unwrap_or(f64::INFINITY);
        // Skip guarded frames at the start.
        while i < poses.len() && poses[i].t_s < end_t && k > 0 && (poses[i].t_s - pulses[k - 1]).abs() < guard_s {
            i += 1;
            guarded += 1;
        }
        let start = i;
        while i < poses.len() && poses[i].t_s < end_t {
            i += 1;
        }
        let mut stop = i;
        while stop > start && (end_t - poses[stop - 1].t_s).abs() < guard_s {
            stop -= 1;
            guarded += 1;
        }
        // Frames after the pulse but within its guard are skipped at the next segment's start.
        out.push(start..stop);
    }
    (out, guarded)
}

/// Find the pulse phase from the velocity jumps, for a pulse train at a
/// known repetition rate: a coarse search over a quarter-frame grid of
/// phases for the smallest pooled residual of the piecewise ballistic
/// centre-of-mass fits, then refinement from the meeting times of the fits on
/// either side of each pulse ([`meeting_time`]), weighted, iterated.
pub fn estimate_phase(poses: &[Pose], opts: &PhaseOptions) -> Result<PhaseEstimate, SegmentError> {
    let n = poses.len();
    if !(opts.rep_rate_hz.is_finite() && opts.rep_rate_hz > 0.0) {
        return Err(SegmentError::Phase { what: format!("repetition rate {} Hz is not positive", opts.rep_rate_hz) });
    }
    if n < 2 * opts.min_frames.max(3) {
        return Err(SegmentError::Phase { what: format!("only {n} frames") });
    }
    let period = 1.0 / opts.rep_rate_hz;
    let (t_first, t_last) = (poses[0].t_s, poses[n - 1].t_s);
    if t_last - t_first < period {
        return Err(SegmentError::Phase { what: "the flight is shorter than one pulse period".into() });
    }
    let mut dts: Vec<f64> = poses.windows(2).map(|w| w[1].t_s - w[0].t_s).collect();
    dts.sort_by(f64::total_cmp);
    let dt = dts[dts.len() / 2];
    let steps = ((4.0 * period / dt).ceil() as usize).clamp(8, 100_000);
    let min_frames = opts.min_frames.max(3);
    let cost = |t0: f64| -> f64 {
        let pulses = pulse_grid(t0, opts.rep_rate_hz, t_first, t_last);
        let (segs, _) = split(poses, &pulses, opts.guard_s);
        let (mut rss, mut dof) = (0.0, 0usize);
        for s in segs {
            if s.len() < min_frames {
                continue;
            }
            let seg = &poses[s.clone()];
            let t_ref = seg.iter().map(|p| p.t_s).sum::<f64>() / seg.len() as f64;
            if let Some(f) = fit_com(seg, t_ref, &opts.gravity_m_s2) {
                rss += f[0].rss + f[1].rss + f[2].rss;
                dof += 3 * (s.len() - 2);
            }
        }
        if dof == 0 { f64::INFINITY } else { rss / dof as f64 }
    };
    let mut best = (f64::INFINITY, t_first);
    for i in 0..steps {
        let t0 = t_first + period * (i as f64 + 0.5) / steps as f64;
        let c = cost(t0);
        if c < best.0 {
            best = (c, t0);
        }
    }
    if !best.0.is_finite() {
        return Err(SegmentError::Phase { what: "no segment long enough for any phase".into() });
    }
    let mut t0 = best.1;
    let mut result = None;
    for _ in 0..4 {
        let pulses = pulse_grid(t0, opts.rep_rate_hz, t_first, t_last);
        let (segs, _) = split(poses, &pulses, opts.guard_s);
        let fits: Vec<Option<SegmentFit>> = segs
            .iter()
            .map(|s| (s.len() >= min_frames).then(|| fit_segment_com(&poses[s.clone()], &opts.gravity_m_s2)).flatten())
            .collect();
        // Pooled per-axis variance.
        let (mut rss, mut dof) = (Vector3::zeros(), 0usize);
        for f in fits.iter().flatten() {
            rss += Vector3::new(f.com[0].rss, f.com[1].rss, f.com[2].rss);
            dof += f.n_frames - 2;
        }
        if dof == 0 {
            return Err(SegmentError::Phase { what: "no segment long enough".into() });
        }
        let var = rss / dof as f64;
        let var = var.map(|v| v.max(1e-300));
        let mut est = Vec::new();
        for (k, tp) in pulses.iter().enumerate() {
            if let (Some(Some(b)), Some(Some(a))) = (fits.get(k), fits.get(k + 1))
                && let Some((t, vt)) = meeting_time(b, a, &var, &var, *tp)
                && (t - tp).abs() < 0.5 * period
            {
                let kk = ((tp - t0) / period).round();
                est.push((t - kk * period, vt));
            }
        }
        if est.is_empty() {
            return Err(SegmentError::Phase { what: "no pulse with fitted segments on both sides".into() });
        }
        let sw: f64 = est.iter().map(|e| 1.0 / e.1).sum();
        let mean = est.iter().map(|e| e.0 / e.1).sum::<f64>() / sw;
        let chi2: f64 = est.iter().map(|e| (e.0 - mean).powi(2) / e.1).sum();
        let chi2_per_dof = if est.len() > 1 { chi2 / (est.len() - 1) as f64 } else { 1.0 };
        let err = (1.0 / sw).sqrt() * chi2_per_dof.max(1.0).sqrt();
        let moved = (mean - t0).abs();
        t0 = mean;
        result = Some(PhaseEstimate { t0_s: mean, err_s: err, n_pulses: est.len(), chi2_per_dof });
        if moved < 1e-3 * err {
            break;
        }
    }
    result.ok_or_else(|| SegmentError::Phase { what: "no estimate".into() })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Attitude;
    use crate::pose::Repairs;

    fn pose(t: f64, p: Vector3<f64>, r: Rotation3<f64>) -> Pose {
        let axis = r * Vector3::z();
        Pose {
            flight: 1,
            frame: 0,
            t_s: t,
            com_m: p,
            rotation: r,
            axis,
            attitude: Attitude::from_axis(&axis),
            rms_residual_m: 0.0,
            n_markers: 8,
            repairs: Repairs::default(),
        }
    }

    #[test]
    fn ballistic_constant_omega_segment_is_recovered_exactly() {
        let g = 9.80665;
        let (x0, v0) = (Vector3::new(0.01, -0.02, 0.06), Vector3::new(0.1, -0.05, 0.4));
        let r0 = Rotation3::from_scaled_axis(Vector3::new(0.05, 0.02, 0.3));
        // Non-spinning: ω ⊥ n (otherwise J_a ≠ J_t makes ω precess).
        let n0 = r0 * Vector3::z();
        let w = Vector3::new(1.5, -0.7, 0.0);
        let w = w - n0 * w.dot(&n0);
        let poses: Vec<Pose> = (0..20)
            .map(|i| {
                let t = 0.1 + i as f64 * 0.002;
                let tau = t - 0.1;
                let p = x0 + v0 * tau - Vector3::new(0.0, 0.0, 0.5 * g * tau * tau);
                pose(t, p, Rotation3::from_scaled_axis(w * tau) * r0)
            })
            .collect();
        let f = fit_segment(&poses, &Vector3::new(0.0, 0.0, -g), 1e-4, 1.2e-4).unwrap();
        assert!((f.velocity(0.1) - v0).norm() < 1e-10);
        assert!((f.position(0.1) - x0).norm() < 1e-12);
        assert!((f.omega_rad_per_s - w).norm() < 1e-9, "{}", f.omega_rad_per_s);
        assert!(f.spin_rel_rad_per_s.abs() < 1e-9);
        assert!(crate::ingest::rigid::rotation_angle_between(&f.rotation(0.1), &r0) < 1e-12);
        assert!(f.rms_m < 1e-12 && f.rms_rad < 1e-12);
    }

    /// A gravity vector off the z axis (a tilted calibration frame): the
    /// parabola is removed along it, exactly.
    #[test]
    fn tilted_gravity_vector_segment_is_recovered_exactly() {
        let g = Vector3::new(0.0294, -0.0098, -9.8066);
        let (x0, v0) = (Vector3::new(0.01, -0.02, 0.06), Vector3::new(0.1, -0.05, 0.4));
        let poses: Vec<Pose> = (0..20)
            .map(|i| {
                let tau = i as f64 * 0.002;
                pose(0.1 + tau, x0 + v0 * tau + 0.5 * g * tau * tau, Rotation3::identity())
            })
            .collect();
        let f = fit_segment(&poses, &g, 1e-4, 1.2e-4).unwrap();
        assert!((f.velocity(0.13) - (v0 + g * 0.03)).norm() < 1e-10, "{}", f.velocity(0.13));
        assert!((f.position(0.1) - x0).norm() < 1e-12);
        assert!(f.rms_m < 1e-12);
        // With the level assumption the lateral parabola is left in the residuals.
        let level = fit_segment(&poses, &Vector3::new(0.0, 0.0, -g.norm()), 1e-4, 1.2e-4).unwrap();
        assert!(level.rms_m > 1e-7, "{}", level.rms_m);
    }

    /// Euler's equations for an axisymmetric body, integrated by RK4 (body
    /// frame ω and the rotation), against the closed-form model of the fit.
    #[test]
    fn spinning_axisymmetric_segment_matches_eulers_equations() {
        // Oblate (J_a > J_t) and strongly prolate (J_a < J_t/2, where a plain
        // fixed-point iteration on λ would diverge).
        for (jt, ja) in [(1.0e-4, 1.6e-4), (1.0e-4, 0.3e-4)] {
            spinning_case(jt, ja);
        }
    }

    fn spinning_case(jt: f64, ja: f64) {
        let mut wb = Vector3::new(2.0, -1.0, 25.0); // body ω: fast spin about the axis
        let mut r = Rotation3::from_scaled_axis(Vector3::new(0.1, -0.05, 0.0));
        let dt = 1e-5;
        let deriv = |w: &Vector3<f64>| Vector3::new((jt - ja) / jt * w.y * w.z, (ja - jt) / jt * w.x * w.z, 0.0);
        let l_lab = r * Vector3::new(jt * wb.x, jt * wb.y, ja * wb.z);
        let mut poses = Vec::new();
        for step in 0..=4000 {
            if step % 200 == 0 {
                poses.push(pose(step as f64 * dt, Vector3::zeros(), r));
            }
            // RK4 on ω, midpoint exponential on R (lab ω = R·ω_b).
            let k1 = deriv(&wb);
            let k2 = deriv(&(wb + k1 * dt / 2.0));
            let k3 = deriv(&(wb + k2 * dt / 2.0));
            let k4 = deriv(&(wb + k3 * dt));
            let wn = wb + (k1 + 2.0 * k2 + 2.0 * k3 + k4) * dt / 6.0;
            let wm = (wb + wn) / 2.0;
            r *= Rotation3::from_scaled_axis(wm * dt);
            wb = wn;
        }
        let f = fit_segment(&poses, &Vector3::new(0.0, 0.0, -9.81), jt, ja).unwrap();
        let l_fit = f.omega_rad_per_s * jt;
        assert!((l_fit - l_lab).norm() < 1e-5 * l_lab.norm(), "{l_fit} vs {l_lab}");
        assert!(f.rms_rad < 1e-5, "{}", f.rms_rad);
    }

    #[test]
    fn split_respects_the_guard_and_never_crosses_a_pulse() {
        let poses: Vec<Pose> =
            (0..10).map(|i| pose(i as f64 * 0.002, Vector3::zeros(), Rotation3::identity())).collect();
        let (segs, guarded) = split(&poses, &[0.0085, 0.014], 0.001);
        // 0.008 is 0.5 ms before the first pulse, 0.014 is at the second: both guarded.
        assert_eq!(segs, vec![0..4, 5..7, 8..10]);
        assert_eq!(guarded, 2);
        let (segs, guarded) = split(&poses, &[0.008], 0.0005);
        assert_eq!(segs, vec![0..4, 5..10]);
        assert_eq!(guarded, 1);
        // Without a guard the frame at the pulse time belongs to the segment after it.
        let (segs, guarded) = split(&poses, &[0.008], 0.0);
        assert_eq!(segs, vec![0..4, 4..10]);
        assert_eq!(guarded, 0);
    }
}
