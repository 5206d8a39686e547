//! Alignment accuracy (paper §3.B.1, Fig. 3): the time until drop-off as a
//! function of the launch offset r0 (θ0 = 0) and, separately, of the launch
//! inclination θ0 (r0 = 0), over several decades.
//!
//! The paper states that one order of magnitude better alignment buys "less
//! than one second" of flight. The linear theory predicts ln(10)/κ per decade
//! (the growing mode e^(κt) of Eq. (9) must grow ten times more), which for
//! Table 1 (κ = 0.968 s⁻¹) is 2.38 s. [`gain_per_decade`] measures the gain
//! as the least-squares slope of t_drop against −log10(x0).

use serde::Serialize;

use super::pulsed::{PulsedMap, PulsedMapOptions};
use super::quasi::QuasiLinear;
use super::{DropLimits, DropReason, StudiesError, StudySetup, linear_fit};
use crate::stability::FlightMatrix;

/// Which launch value is varied.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sweep {
    /// r0 varies, θ0 = 0.
    Offset,
    /// θ0 varies, r0 = 0.
    Inclination,
}

impl Sweep {
    pub fn as_str(&self) -> &'static str {
        match self {
            Sweep::Offset => "offset",
            Sweep::Inclination => "inclination",
        }
    }
}

/// One launch of the study.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlignmentPoint {
    pub sweep: Sweep,
    /// r0 in m or θ0 in rad.
    pub x0: f64,
    pub t_drop_s: f64,
    pub reason: DropReason,
}

/// `n` logarithmically spaced values from `lo` to `hi` (inclusive).
pub fn logspace(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if n == 1 {
        return vec![lo];
    }
    let (a, b) = (lo.log10(), hi.log10());
    (0..n).map(|i| 10f64.powf(a + (b - a) * i as f64 / (n - 1) as f64)).collect()
}

/// Drop-off times in the quasi-continuous linear model for each launch value.
pub fn quasi_sweep(q: &QuasiLinear, sweep: Sweep, x0: &[f64]) -> Vec<AlignmentPoint> {
    x0.iter()
        .map(|&x| {
            let (r0, th0) = match sweep {
                Sweep::Offset => (x, 0.0),
                Sweep::Inclination => (0.0, x),
            };
            let d = q.drop(r0, th0);
            AlignmentPoint { sweep, x0: x, t_drop_s: d.t_s, reason: d.reason }
        })
        .collect()
}

/// The flight-time gain per decade of better alignment, s: minus the slope of
/// t_drop against log10(x0), over the points that dropped off (a flight that
/// lasted the whole simulated time says nothing about its drop-off). `None`
/// with fewer than two such points.
pub fn gain_per_decade(points: &[AlignmentPoint]) -> Option<f64> {
    let (x, y): (Vec<f64>, Vec<f64>) = points
        .iter()
        .filter(|p| p.reason != DropReason::Duration && p.x0 > 0.0 && p.t_drop_s > 0.0)
        .map(|p| (p.x0.log10(), p.t_drop_s))
        .unzip();
    linear_fit(&x, &y).map(|(slope, _)| -slope)
}

/// The linear-theory gain ln(10)/κ, s; `None` unless κ > 0.
pub fn linear_theory_gain(kappa_per_s: f64) -> Option<f64> {
    (kappa_per_s > 0.0).then(|| std::f64::consts::LN_10 / kappa_per_s)
}

/// One model's summary of the study (Fig. 3): the measured gains per decade
/// beside the linear theory's and the paper's bound.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AlignmentSummary {
    /// "quasi-linear" or "pulsed".
    pub model: String,
    pub kappa_per_s: f64,
    /// ln(10)/κ, s.
    pub linear_theory_gain_s_per_decade: Option<f64>,
    pub offset_gain_s_per_decade: Option<f64>,
    pub inclination_gain_s_per_decade: Option<f64>,
    /// The paper's statement: less than one second per decade.
    pub paper_gain_bound_s_per_decade: f64,
}

/// The summaries of both models (`fitcoupling alignment --json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AlignmentReport {
    pub quasi: AlignmentSummary,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pulsed: Option<AlignmentSummary>,
}

/// The offset and the inclination sweeps of one model.
pub type Sweeps = (Vec<AlignmentPoint>, Vec<AlignmentPoint>);

/// The whole study: each model's sweeps and the summaries.
#[derive(Debug, Clone, PartialEq)]
pub struct AlignmentStudy {
    pub quasi: Sweeps,
    /// The pulsed hover flights, where asked for.
    pub pulsed: Option<Sweeps>,
    pub report: AlignmentReport,
}

/// The study for the craft of `setup` at its hover power: drop-off against
/// the launch `offsets_m` (θ0 = 0) and `inclinations_rad` (r0 = 0), in the
/// quasi-continuous linear model with the drop-off `limits` and, with
/// `pulsed`, in the pulsed simulator (hover flights, off the beam beyond
/// `limits.r_max_m`), each over `duration_s`.
pub fn alignment_study(
    setup: &StudySetup,
    limits: DropLimits,
    duration_s: f64,
    offsets_m: &[f64],
    inclinations_rad: &[f64],
    pulsed: bool,
) -> Result<AlignmentStudy, StudiesError> {
    let p = setup.drive.power_w;
    let m = FlightMatrix::new(&setup.slopes, setup.drive.mass_kg, setup.drive.inertia_kg_m2);
    let kappa = setup.analysis_at(p).kappa_per_s;
    let q = QuasiLinear::new(&m, p, limits, duration_s);
    let quasi = (quasi_sweep(&q, Sweep::Offset, offsets_m), quasi_sweep(&q, Sweep::Inclination, inclinations_rad));
    let summary = AlignmentSummary {
        model: "quasi-linear".into(),
        kappa_per_s: kappa,
        linear_theory_gain_s_per_decade: linear_theory_gain(kappa),
        offset_gain_s_per_decade: gain_per_decade(&quasi.0),
        inclination_gain_s_per_decade: gain_per_decade(&quasi.1),
        paper_gain_bound_s_per_decade: 1.0,
    };
    let pulsed = if pulsed {
        let opts = PulsedMapOptions { beam_radius_m: limits.r_max_m, ..PulsedMapOptions::hover(setup, duration_s) };
        let pm = PulsedMap::new(setup, &opts)?;
        let sweep = |sweep: Sweep, xs: &[f64]| -> Result<Vec<AlignmentPoint>, StudiesError> {
            xs.iter()
                .map(|&x| {
                    let (r0, th0) = if sweep == Sweep::Offset { (x, 0.0) } else { (0.0, x) };
                    let s = pm.summary(r0, th0, 0)?;
                    Ok(AlignmentPoint { sweep, x0: x, t_drop_s: s.duration_s, reason: s.reason })
                })
                .collect()
        };
        Some((sweep(Sweep::Offset, offsets_m)?, sweep(Sweep::Inclination, inclinations_rad)?))
    } else {
        None
    };
    let report = AlignmentReport {
        pulsed: pulsed.as_ref().map(|(po, pi)| AlignmentSummary {
            model: "pulsed".into(),
            offset_gain_s_per_decade: gain_per_decade(po),
            inclination_gain_s_per_decade: gain_per_decade(pi),
            ..summary.clone()
        }),
        quasi: summary,
    };
    Ok(AlignmentStudy { quasi, pulsed, report })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::studies::DropLimits;
    use crate::stability::{Analysis, Drive, FlightMatrix, PlaneSlopes};
    use crate::units::*;

    #[test]
    fn linear_regime_gain_is_ln10_over_kappa() {
        let s = PlaneSlopes {
            b_theta_m: n_per_mw_deg_to_si(-2.0),
            b_s_m: n_per_mw_mm_to_si(-0.4),
            b_theta_l: mnm_per_mw_deg_to_si(-70.0),
            b_s_l: mnm_per_mw_mm_to_si(20.0),
        };
        let drive = Drive { mass_kg: 0.07, inertia_kg_m2: 1e-4, power_w: 2750.0 };
        let an = Analysis::new(&s, &drive);
        let m = FlightMatrix::new(&s, 0.07, 1e-4);
        let q = QuasiLinear::new(&m, 2750.0, DropLimits::default(), 40.0);
        let want = linear_theory_gain(an.kappa_per_s).unwrap();
        assert!((want - 2.379).abs() < 0.002, "{want}");
        // Small launch errors (far below the limits): the asymptotic e^(κt) regime.
        for (sweep, lo, hi) in [(Sweep::Offset, 1e-10, 1e-5), (Sweep::Inclination, 1e-9, 1e-4)] {
            let pts = quasi_sweep(&q, sweep, &logspace(lo, hi, 41));
            assert!(pts.iter().all(|p| p.reason != DropReason::Duration));
            let g = gain_per_decade(&pts).unwrap();
            assert!((g / want - 1.0).abs() < 0.05, "{sweep:?}: gain {g} vs ln10/κ {want}");
        }
    }

    #[test]
    fn stable_craft_has_no_gain() {
        let m = FlightMatrix { a: -4.0e-4, b: 1.0e-4, c: -0.75e-4, d: -2.0e-4 };
        let q = QuasiLinear::new(&m, 2750.0, DropLimits::default(), 10.0);
        let pts = quasi_sweep(&q, Sweep::Offset, &logspace(1e-5, 1e-3, 5));
        assert!(pts.iter().all(|p| p.reason == DropReason::Duration));
        assert_eq!(gain_per_decade(&pts), None);
        assert_eq!(linear_theory_gain(0.0), None);
    }

    #[test]
    fn logspace_ends() {
        let v = logspace(1e-5, 1e-2, 4);
        for (a, b) in v.iter().zip([1e-5, 1e-4, 1e-3, 1e-2]) {
            assert!((a / b - 1.0).abs() < 1e-12);
        }
    }
}
