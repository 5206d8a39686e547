//! Drop-off in the quasi-continuous linear model, Eq. (4), from the exact
//! closed form [`LinearSolution`] (Eqs. (5)–(9)).
//!
//! **Drop-off (quasi mode).** The flight ends at the first time t at which
//! |r(t)| > r_max (the beam radius) or |θ(t)| > θ_max ([`DropLimits`]); if
//! neither happens before `t_max`, the reason is [`DropReason::Duration`]. The
//! crossing is found by scanning at `dt` (default 5 ms, ≪ T/4 for the paper's
//! T = 0.786 s) and refining by bisection to 1e-9 s.
//!
//! In the linear model the trajectory scales with the launch values, so for
//! an unstable craft (κ > 0) a launch ten times better aligned reaches the
//! same limit about ln(10)/κ later (the growing mode e^(κt) of Eq. (9)).

use nalgebra::{Matrix2, Vector2};

use super::{DropLimits, DropReason};
use crate::stability::{FlightMatrix, LinearSolution};

/// The quasi-continuous linear model with drop-off limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuasiLinear {
    pub solution: LinearSolution,
    pub limits: DropLimits,
    /// Longest flight considered, s.
    pub t_max_s: f64,
    /// Scan step, s.
    pub dt_s: f64,
}

/// The end of a quasi-continuous flight.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuasiDrop {
    /// Time of drop-off, or `t_max` when still flying.
    pub t_s: f64,
    pub reason: DropReason,
}

impl QuasiLinear {
    pub fn new(m: &FlightMatrix, power_w: f64, limits: DropLimits, t_max_s: f64) -> Self {
        QuasiLinear { solution: LinearSolution::new(m, power_w), limits, t_max_s, dt_s: 5e-3 }
    }

    /// How far outside the limits (r, θ) is (> 0: dropped), and which limit
    /// is closest to being crossed.
    fn excess_at(&self, r: f64, theta: f64) -> (f64, DropReason) {
        let er = r.abs() / self.limits.r_max_m - 1.0;
        let et = theta.abs() / self.limits.theta_max_rad - 1.0;
        if er >= et { (er, DropReason::OffBeam) } else { (et, DropReason::Tilted) }
    }

    /// How far outside the limits the state at `t` is.
    fn excess(&self, r0: f64, th0: f64, t: f64) -> (f64, DropReason) {
        let x = self.solution.position_matrix(t) * Vector2::new(r0, th0);
        self.excess_at(x[0], x[1])
    }

    /// Number of scan steps up to `t_max`.
    fn n_steps(&self) -> usize {
        (self.t_max_s / self.dt_s).ceil() as usize
    }

    /// Time of scan step i.
    fn step_time(&self, i: usize) -> f64 {
        (i as f64 * self.dt_s).min(self.t_max_s)
    }

    /// The drop-off time from r(0) = r0, θ(0) = θ0 at rest.
    pub fn drop(&self, r0_m: f64, theta0_rad: f64) -> QuasiDrop {
        self.drop_by(r0_m, theta0_rad, |i| self.solution.position_matrix(self.step_time(i)))
    }

    /// [`QuasiLinear::drop`] with the scan's propagators C(t_i) precomputed,
    /// for many launches (a launch map): the same results, bit for bit, at a
    /// few flops per scan step instead of a matrix function.
    pub fn scan(&self) -> QuasiScan<'_> {
        let n = self.n_steps().min(SCAN_TABLE_MAX);
        let c = (1..=n).map(|i| self.solution.position_matrix(self.step_time(i))).collect();
        QuasiScan { q: self, c }
    }

    /// The scan at steps i = 1..n with C(t_i) from `c_at`, then bisection.
    fn drop_by(&self, r0_m: f64, theta0_rad: f64, c_at: impl Fn(usize) -> Matrix2<f64>) -> QuasiDrop {
        let (e0, why0) = self.excess(r0_m, theta0_rad, 0.0);
        if e0 > 0.0 {
            return QuasiDrop { t_s: 0.0, reason: why0 };
        }
        let x0 = Vector2::new(r0_m, theta0_rad);
        let mut t_prev = 0.0;
        for i in 1..=self.n_steps() {
            let t = self.step_time(i);
            let x = c_at(i) * x0;
            let (e, _) = self.excess_at(x[0], x[1]);
            if e > 0.0 {
                let (mut lo, mut hi) = (t_prev, t);
                while hi - lo > 1e-9 {
                    let mid = 0.5 * (lo + hi);
                    if self.excess(r0_m, theta0_rad, mid).0 > 0.0 {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                return QuasiDrop { t_s: hi, reason: self.excess(r0_m, theta0_rad, hi).1 };
            }
            t_prev = t;
        }
        QuasiDrop { t_s: self.t_max_s, reason: DropReason::Duration }
    }
}

/// At most this many propagators are stored (32 MB); later steps are computed.
const SCAN_TABLE_MAX: usize = 1 << 20;

/// A [`QuasiLinear`] with its scan propagators precomputed ([`QuasiLinear::scan`]).
#[derive(Debug, Clone)]
pub struct QuasiScan<'a> {
    q: &'a QuasiLinear,
    /// C(t_i), i = 1..n.
    c: Vec<Matrix2<f64>>,
}

impl QuasiScan<'_> {
    /// [`QuasiLinear::drop`], from the precomputed propagators.
    pub fn drop(&self, r0_m: f64, theta0_rad: f64) -> QuasiDrop {
        let q = self.q;
        q.drop_by(r0_m, theta0_rad, |i| {
            self.c.get(i - 1).copied().unwrap_or_else(|| q.solution.position_matrix(q.step_time(i)))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stability::{Analysis, Drive, PlaneSlopes};
    use crate::units::*;

    fn paper() -> (FlightMatrix, Analysis) {
        let s = PlaneSlopes {
            b_theta_m: n_per_mw_deg_to_si(-2.0),
            b_s_m: n_per_mw_mm_to_si(-0.4),
            b_theta_l: mnm_per_mw_deg_to_si(-70.0),
            b_s_l: mnm_per_mw_mm_to_si(20.0),
        };
        let an = Analysis::new(&s, &Drive { mass_kg: 0.07, inertia_kg_m2: 1e-4, power_w: 2750.0 });
        (FlightMatrix::new(&s, 0.07, 1e-4), an)
    }

    #[test]
    fn precomputed_scan_gives_the_same_drops_bit_for_bit() {
        let (m, _) = paper();
        // A short table forces the computed tail too.
        let q = QuasiLinear::new(&m, 2750.0, DropLimits::default(), 3.0);
        let scan = q.scan();
        let mut reasons = std::collections::BTreeSet::new();
        for i in 0..40 {
            for j in 0..40 {
                let (r0, th0) = (-2e-3 + 1e-4 * i as f64, -0.02 + 1e-3 * j as f64);
                let (a, b) = (q.drop(r0, th0), scan.drop(r0, th0));
                assert_eq!(a.t_s.to_bits(), b.t_s.to_bits(), "({r0}, {th0})");
                assert_eq!(a.reason, b.reason);
                reasons.insert(format!("{:?}", a.reason));
            }
        }
        assert!(reasons.len() >= 2, "{reasons:?}");
        let mut short = q.scan();
        short.c.truncate(100);
        assert_eq!(short.drop(1e-6, 1e-5).t_s.to_bits(), q.drop(1e-6, 1e-5).t_s.to_bits());
    }

    #[test]
    fn drop_time_is_a_crossing_of_the_limit() {
        let (m, _) = paper();
        let q = QuasiLinear::new(&m, 2750.0, DropLimits::default(), 30.0);
        let d = q.drop(1e-4, 0.0);
        assert_ne!(d.reason, DropReason::Duration);
        let s = q.solution.state(1e-4, 0.0, d.t_s);
        let hit = match d.reason {
            DropReason::OffBeam => s.r_m.abs() / 0.02,
            _ => s.theta_rad.abs() / 0.35,
        };
        assert!((hit - 1.0).abs() < 1e-6, "{hit}");
        // Before the drop the craft stayed inside both limits.
        for k in 0..200 {
            let st = q.solution.state(1e-4, 0.0, d.t_s * k as f64 / 200.0);
            assert!(st.r_m.abs() <= 0.02 && st.theta_rad.abs() <= 0.35);
        }
    }

    #[test]
    fn beam_riding_craft_never_drops_at_small_amplitude() {
        // ε < 0: μ₁,₂ < 0, bounded oscillation (Eq. (15)).
        let m = FlightMatrix { a: -4.0e-4, b: 1.0e-4, c: -0.75e-4, d: -2.0e-4 };
        let q = QuasiLinear::new(&m, 2750.0, DropLimits::default(), 20.0);
        assert_eq!(q.drop(1e-3, 0.01).reason, DropReason::Duration);
    }

    /// The beam-riding configuration (ε < 0): Eq. (19) with b_s^(L,s) =
    /// −10 mN·m/(MW·mm). Over 100 periods of the slow mode the amplitude
    /// neither grows nor decays: the late maximum of |r| equals the early one.
    #[test]
    fn beam_riding_craft_is_bounded_over_100_periods() {
        let s = PlaneSlopes {
            b_theta_m: n_per_mw_deg_to_si(-2.0),
            b_s_m: n_per_mw_mm_to_si(-0.4),
            b_theta_l: mnm_per_mw_deg_to_si(-70.0),
            b_s_l: mnm_per_mw_mm_to_si(-10.0),
        };
        let an = Analysis::new(&s, &Drive { mass_kg: 0.07, inertia_kg_m2: 1e-4, power_w: 2750.0 });
        assert_eq!(an.verdict, crate::stability::Verdict::BeamRiding);
        assert!(an.epsilon < 0.0 && an.kappa_per_s.abs() < 1e-12);
        let t_period = an.period_s.unwrap();
        let q = QuasiLinear::new(&FlightMatrix::new(&s, 0.07, 1e-4), 2750.0, DropLimits::default(), 100.0 * t_period);
        let (r0, th0) = (1e-3, 0.01);
        assert_eq!(q.drop(r0, th0).reason, DropReason::Duration);
        // Modal energies E_i = ẏ_i² − μ_i·y_i² (μ_i < 0) with y = V⁻¹·x are
        // invariants of ẍ = A·x: bounded motion, no growth after 100 periods.
        let m = FlightMatrix::new(&s, 0.07, 1e-4);
        let mu = m.mu(2750.0);
        assert!(mu.iter().all(|z| z.re < 0.0 && z.im == 0.0));
        let a = q.solution.system_matrix();
        let v = nalgebra::Matrix2::new(a[(0, 1)], a[(0, 1)], mu[0].re - a[(0, 0)], mu[1].re - a[(0, 0)]);
        let vi = v.try_inverse().unwrap();
        let energies = |t: f64| {
            let st = q.solution.state(r0, th0, t);
            let y = vi * nalgebra::Vector2::new(st.r_m, st.theta_rad);
            let yd = vi * nalgebra::Vector2::new(st.r_dot_m_per_s, st.theta_dot_rad_per_s);
            [yd[0] * yd[0] - mu[0].re * y[0] * y[0], yd[1] * yd[1] - mu[1].re * y[1] * y[1]]
        };
        let e0 = energies(0.0);
        for k in [1.0, 37.3, 100.0] {
            let e = energies(k * t_period);
            for i in 0..2 {
                assert!((e[i] / e0[i] - 1.0).abs() < 1e-6, "mode {i} at {k} T: {} vs {}", e[i], e0[i]);
            }
        }
        // And |r| stays far inside the beam for the whole flight.
        let max_r = (0..=50_000)
            .map(|i| q.solution.state(r0, th0, 100.0 * t_period * i as f64 / 5e4).r_m.abs())
            .fold(0.0, f64::max);
        assert!(max_r < 0.5 * DropLimits::default().r_max_m, "{max_r}");
    }

    #[test]
    fn launch_outside_limits_drops_at_once() {
        let (m, _) = paper();
        let q = QuasiLinear::new(&m, 2750.0, DropLimits::default(), 5.0);
        assert_eq!(q.drop(0.03, 0.0), QuasiDrop { t_s: 0.0, reason: DropReason::OffBeam });
    }
}
