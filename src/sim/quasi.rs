//! The quasi-continuous motion in the plane of inclination, Eq. (3):
//!
//! ```text
//!   m·r̈ = P·c_m_s(θ, r, 0),   J·θ̈ = P·c_L_s(θ, r, 0)
//! ```
//!
//! with the full Lorentz-damped fields of Eq. (18) (nonlinear, integrated by
//! the adaptive RK45 of [`super::ode`]), and its linearisation Eq. (4)
//! (closed form, [`crate::stability::LinearSolution`]). θ is signed in the
//! plane: the fields are odd under (θ, r) → (−θ, −r) as the plane-of-
//! inclination basis flips (s → −s), so c_m_s(θ, r, 0) with a negative θ is
//! the coupling of the mirrored pose. Both solvers start at rest (ṙ = θ̇ = 0)
//! and stop at the duration or when |r| or |θ| leaves its limit (drop-off),
//! the crossing time located to rounding on the dense output.

use serde::Serialize;

use super::SimError;
use super::ode::{self, Control, Rk45Options, Rk45Stats};
use crate::coeffs::CoefficientFile;
use crate::coupling::PlaneField;
use crate::stability::{FlightMatrix, LinearSolution};
use crate::table::{ColumnData, Table};

/// The plane-of-inclination problem.
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(non_snake_case)]
pub struct QuasiParams {
    pub mass_kg: f64,
    /// Transverse moment of inertia J, kg·m².
    pub inertia_kg_m2: f64,
    /// Mean laser power P = E_L·f, W.
    pub power_w: f64,
    pub c_m_s: PlaneField,
    pub c_L_s: PlaneField,
}

impl QuasiParams {
    /// From `$.craft`, `$.laser`, `$.plane.c_m_s` and `$.plane.c_L_s`.
    pub fn from_coefficients(file: &CoefficientFile) -> Result<Self, SimError> {
        let why = "the quasi-continuous simulation";
        let craft = file.require_craft(why)?;
        let laser = file.require_laser(why)?;
        let p = QuasiParams {
            mass_kg: craft.mass_kg,
            inertia_kg_m2: craft.inertia_transverse_kg_m2,
            power_w: laser.power_w(),
            c_m_s: file.require_plane_field("c_m_s", why)?.plane_field(),
            c_L_s: file.require_plane_field("c_L_s", why)?.plane_field(),
        };
        p.validate()?;
        Ok(p)
    }

    pub fn validate(&self) -> Result<(), SimError> {
        for (f, v) in [("mass_kg", self.mass_kg), ("inertia_kg_m2", self.inertia_kg_m2), ("power_W", self.power_w)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(SimError::invalid(f, "a finite positive number", v));
            }
        }
        Ok(())
    }

    /// The Eq. (4) matrix per unit power (the slopes at the origin).
    pub fn linear_matrix(&self) -> FlightMatrix {
        FlightMatrix {
            a: self.c_m_s.b_s / self.mass_kg,
            b: self.c_m_s.b_theta / self.mass_kg,
            c: self.c_L_s.b_s / self.inertia_kg_m2,
            d: self.c_L_s.b_theta / self.inertia_kg_m2,
        }
    }

    /// Eq. (3): (ṙ, θ̇, r̈, θ̈) at state (r, θ, ṙ, θ̇).
    #[inline]
    pub fn rhs(&self, y: &[f64; 4]) -> [f64; 4] {
        [
            y[2],
            y[3],
            self.power_w / self.mass_kg * self.c_m_s.eval(y[1], y[0], 0.0),
            self.power_w / self.inertia_kg_m2 * self.c_L_s.eval(y[1], y[0], 0.0),
        ]
    }
}

/// Sampling, drop-off limits and tolerances.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuasiOptions {
    pub duration_s: f64,
    /// Sample spacing of the output, s.
    pub sample_dt_s: f64,
    /// Drop-off when |r| exceeds this, m (∞: none).
    pub r_limit_m: f64,
    /// Drop-off when |θ| exceeds this, rad (∞: none).
    pub theta_limit_rad: f64,
    /// RK45 tolerances (nonlinear mode).
    pub rtol: f64,
    pub atol: f64,
}

impl Default for QuasiOptions {
    fn default() -> Self {
        QuasiOptions {
            duration_s: 5.0,
            sample_dt_s: 1e-3,
            r_limit_m: f64::INFINITY,
            theta_limit_rad: f64::INFINITY,
            rtol: 1e-10,
            atol: 1e-14,
        }
    }
}

impl QuasiOptions {
    fn validate(&self) -> Result<(), SimError> {
        for (f, v) in [("duration_s", self.duration_s), ("sample_dt_s", self.sample_dt_s)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(SimError::invalid(f, "a finite positive number", v));
            }
        }
        for (f, v) in [("r_limit_m", self.r_limit_m), ("theta_limit_rad", self.theta_limit_rad)] {
            if !(v > 0.0) {
                return Err(SimError::invalid(f, "a positive number (inf for none)", v));
            }
        }
        Ok(())
    }
}

/// Why a quasi-continuous trajectory ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum QuasiEnd {
    Duration,
    /// |r| reached the offset limit.
    OffBeam,
    /// |θ| reached the inclination limit.
    Tilted,
}

impl QuasiEnd {
    pub fn as_str(&self) -> &'static str {
        match self {
            QuasiEnd::Duration => "duration",
            QuasiEnd::OffBeam => "off-beam",
            QuasiEnd::Tilted => "tilted",
        }
    }
}

/// One sample of r(t), θ(t).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct QuasiSample {
    pub t_s: f64,
    pub r_m: f64,
    pub theta_rad: f64,
    pub r_dot_m_per_s: f64,
    pub theta_dot_rad_per_s: f64,
}

impl QuasiSample {
    fn from(t: f64, y: [f64; 4]) -> Self {
        QuasiSample { t_s: t, r_m: y[0], theta_rad: y[1], r_dot_m_per_s: y[2], theta_dot_rad_per_s: y[3] }
    }
}

/// A sampled trajectory; the last sample is at `end_t_s`.
#[derive(Debug, Clone, PartialEq)]
pub struct QuasiTrajectory {
    pub samples: Vec<QuasiSample>,
    pub end_t_s: f64,
    pub end: QuasiEnd,
    /// RK45 counters (zero for the closed form).
    pub stats: Rk45Stats,
}

/// Which limit `y` violates, if any.
fn violated(y: &[f64; 4], o: &QuasiOptions) -> Option<QuasiEnd> {
    if y[0].abs() > o.r_limit_m {
        Some(QuasiEnd::OffBeam)
    } else if y[1].abs() > o.theta_limit_rad {
        Some(QuasiEnd::Tilted)
    } else {
        None
    }
}

/// The first crossing in [a, b] of a limit, given none at `a` and one at `b`.
fn bisect(mut a: f64, mut b: f64, eval: impl Fn(f64) -> [f64; 4], o: &QuasiOptions) -> f64 {
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if m <= a || m >= b {
            break;
        }
        if violated(&eval(m), o).is_some() {
            b = m;
        } else {
            a = m;
        }
    }
    b
}

/// Eq. (3) with the full fields, by RK45 with error control.
pub fn solve_nonlinear(
    p: &QuasiParams,
    r0_m: f64,
    theta0_rad: f64,
    o: &QuasiOptions,
) -> Result<QuasiTrajectory, SimError> {
    p.validate()?;
    o.validate()?;
    let y0 = [r0_m, theta0_rad, 0.0, 0.0];
    let mut samples = vec![QuasiSample::from(0.0, y0)];
    let mut next = 1u64;
    let mut end = (QuasiEnd::Duration, o.duration_s, y0);
    if let Some(e) = violated(&y0, o) {
        return Ok(QuasiTrajectory { samples, end_t_s: 0.0, end: e, stats: Rk45Stats::default() });
    }
    let opts =
        Rk45Options { rtol: o.rtol, atol: o.atol, h_max: o.sample_dt_s.max(o.duration_s / 64.0), ..Default::default() };
    let (_, y_last, stats) = ode::integrate(
        |_, y| p.rhs(y),
        0.0,
        y0,
        o.duration_s,
        &opts,
        |s| {
            let mut t_stop = s.t1;
            let hit = violated(&s.y1, o);
            if hit.is_some() {
                t_stop = bisect(s.t0, s.t1, |t| s.interpolate(t), o);
            }
            loop {
                let tj = next as f64 * o.sample_dt_s;
                if tj > t_stop || tj > o.duration_s {
                    break;
                }
                samples.push(QuasiSample::from(tj, s.interpolate(tj)));
                next += 1;
            }
            if let Some(h) = hit {
                end = (h, t_stop, s.interpolate(t_stop));
                Control::Stop
            } else {
                Control::Continue
            }
        },
    )?;
    if end.0 == QuasiEnd::Duration {
        end.2 = y_last;
    }
    push_end(&mut samples, end.1, end.2);
    Ok(QuasiTrajectory { samples, end_t_s: end.1, end: end.0, stats })
}

fn push_end(samples: &mut Vec<QuasiSample>, t: f64, y: [f64; 4]) {
    if samples.last().is_some_and(|s| s.t_s >= t) {
        samples.pop();
    }
    samples.push(QuasiSample::from(t, y));
}

/// Eq. (4), the linearisation at the origin, in closed form (Eqs. (5)–(9)).
pub fn solve_linear(
    p: &QuasiParams,
    r0_m: f64,
    theta0_rad: f64,
    o: &QuasiOptions,
) -> Result<QuasiTrajectory, SimError> {
    p.validate()?;
    o.validate()?;
    let m = p.linear_matrix();
    let sol = LinearSolution::new(&m, p.power_w);
    let at = |t: f64| {
        let s = sol.state(r0_m, theta0_rad, t);
        [s.r_m, s.theta_rad, s.r_dot_m_per_s, s.theta_dot_rad_per_s]
    };
    // Check for drop-off on a grid fine against the fastest mode.
    let lam = m.lambda(p.power_w).iter().map(|l| l.norm()).fold(0.0, f64::max);
    let check_dt = if lam > 0.0 { (0.02 / lam).min(o.sample_dt_s) } else { o.sample_dt_s };
    let n_check = (o.duration_s / check_dt).ceil() as u64;
    let mut end = (QuasiEnd::Duration, o.duration_s);
    let y0 = at(0.0);
    if let Some(e) = violated(&y0, o) {
        end = (e, 0.0);
    } else {
        let mut a = 0.0;
        for i in 1..=n_check {
            let b = (i as f64 * check_dt).min(o.duration_s);
            if let Some(e) = violated(&at(b), o) {
                end = (e, bisect(a, b, at, o));
                break;
            }
            a = b;
        }
    }
    let n = (end.1 / o.sample_dt_s).floor() as u64;
    let mut samples: Vec<QuasiSample> =
        (0..=n).map(|j| j as f64 * o.sample_dt_s).map(|t| QuasiSample::from(t, at(t))).collect();
    push_end(&mut samples, end.1, at(end.1));
    Ok(QuasiTrajectory { samples, end_t_s: end.1, end: end.0, stats: Rk45Stats::default() })
}

/// Columns t_s, r_m, theta_rad, r_dot_m_per_s, theta_dot_rad_per_s.
pub fn quasi_table(traj: &QuasiTrajectory) -> Table {
    let col = |f: fn(&QuasiSample) -> f64| ColumnData::F64(traj.samples.iter().map(f).collect());
    let mut t = Table::new();
    for (name, data) in [
        ("t_s", col(|s| s.t_s)),
        ("r_m", col(|s| s.r_m)),
        ("theta_rad", col(|s| s.theta_rad)),
        ("r_dot_m_per_s", col(|s| s.r_dot_m_per_s)),
        ("theta_dot_rad_per_s", col(|s| s.theta_dot_rad_per_s)),
    ] {
        // Names are distinct and lengths equal by construction.
        let _ = t.push(name, data);
    }
    t
}
