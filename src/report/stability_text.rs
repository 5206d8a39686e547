//! The flight-dynamics matrix and the beam-riding criteria as a table
//! (paper §2, Table 1: δ of Eq. 8, ε of Eq. 15, κ, ω, T, μ of Eq. 6), as
//! `fitcoupling stability` prints it and report.md and report.html quote it.

use crate::stability::uncertainty::Estimate;
use crate::stability::{self, Analysis, PlaneSlopes, Uncertainty};
use crate::units;

/// The four s-plane slopes b_θ^(m,s), b_s^(m,s), b_θ^(L,s), b_s^(L,s)
/// (SI, in that order) written in the paper's units (Eqs. 19, 20).
pub(super) fn slopes_in_paper_units([b_theta_m, b_s_m, b_theta_l, b_s_l]: [f64; 4]) -> String {
    format!(
        "b_θ^(m,s) = {:.4} N/(MW·deg), b_s^(m,s) = {:.4} N/(MW·mm), b_θ^(L,s) = {:.4} mN·m/(MW·deg), b_s^(L,s) = {:.4} mN·m/(MW·mm)",
        units::si_to_n_per_mw_deg(b_theta_m),
        units::si_to_n_per_mw_mm(b_s_m),
        units::si_to_mnm_per_mw_deg(b_theta_l),
        units::si_to_mnm_per_mw_mm(b_s_l)
    )
}

fn pm(value: f64, e: Option<&Estimate>) -> String {
    match e {
        Some(e) => format!("{value:>12.4e} ± {:.2e}", e.stderr),
        None => format!("{value:>12.4e}"),
    }
}

/// The human-readable table.
pub fn render_table(an: &Analysis, s: &PlaneSlopes, phase: Option<f64>, u: Option<&Uncertainty>) -> String {
    use std::fmt::Write;
    let mut o = String::new();
    let _ = writeln!(o, "Flight-dynamics matrix, plane of inclination (paper Eqs. 3-4)");
    let _ = writeln!(o, "  m = {:.6} kg, J = {:.4e} kg·m², P = {:.1} W", an.mass_kg, an.inertia_kg_m2, an.power_w);
    let _ = writeln!(o, "  slopes: {}", slopes_in_paper_units([s.b_theta_m, s.b_s_m, s.b_theta_l, s.b_s_l]));
    let _ = writeln!(o, "  a = {:.6e}  b = {:.6e}  c = {:.6e}  d = {:.6e}   [J⁻¹s⁻¹]", an.a, an.b, an.c, an.d);
    let _ = writeln!(o);
    let _ = writeln!(o, "{:<34} {:>28}  unit", "figure of merit", "value");
    let row = |o: &mut String, name: &str, v: String, unit: &str| {
        let _ = writeln!(o, "{name:<34} {v:>28}  {unit}");
    };
    row(&mut o, "beam-riding discriminant δ (Eq. 8)", pm(an.delta, u.map(|u| &u.delta)), "J⁻²s⁻²");
    // Eq. (15) is the sufficient criterion only where δ ≥ 0; for δ < 0 the
    // root is imaginary and what is reported is the trace a + d.
    let eps_label =
        if an.delta < 0.0 { "a + d (trace; ε needs δ ≥ 0)" } else { "sufficient criterion ε (Eq. 15)" };
    row(&mut o, eps_label, pm(an.epsilon, u.map(|u| &u.epsilon)), "J⁻¹s⁻¹");
    row(&mut o, "damping constant κ", pm(an.kappa_per_s, u.map(|u| &u.kappa_per_s)), "s⁻¹");
    row(&mut o, "angular frequency ω", pm(an.omega_rad_per_s, u.map(|u| &u.omega_rad_per_s)), "rad/s");
    match an.period_s {
        Some(t) => row(&mut o, "oscillation period T = 2π/ω", pm(t, u.and_then(|u| u.period_s.as_ref())), "s"),
        None => row(&mut o, "oscillation period T = 2π/ω", "— (no oscillation)".into(), ""),
    }
    if let Some(dphi) = an.phase_shift_rad {
        row(&mut o, "phase shift Δφ of θ against r", format!("{dphi:>12.4}"), "rad");
    }
    if let Some(rho) = an.amplitude_ratio_rad_per_m {
        row(&mut o, "amplitude ratio ϱ = |θ̂/r̂|", format!("{rho:>12.4}"), "rad/m");
    }
    if let Some(p) = phase {
        row(&mut o, "phase φ (Eq. 11)", format!("{p:>12.4}"), "rad");
    }
    for (i, m) in an.mu_per_s2.iter().enumerate() {
        row(&mut o, &format!("μ{} (Eq. 6)", i + 1), format!("{:.4} {:+.4}i", m[0], m[1]), "s⁻²");
    }
    if let Some(cf) = &an.closed_form {
        let _ = writeln!(
            o,
            "closed forms: κ (Eq. 14) = {:.6} s⁻¹, ω (Eq. 10) = {:.6} rad/s; as printed ϱ (Eq. 12) = {:.4}, Δφ (Eq. 13) = {:.4} rad",
            cf.kappa_per_s, cf.omega_rad_per_s, cf.rho_eq12, cf.phase_shift_eq13_rad
        );
    }
    if an.delta < 0.0 {
        let _ = writeln!(
            o,
            "note: δ < 0, so μ is complex and the motion oscillates with growing amplitude whatever ε; \
             the a + d row is (2/P)·Re μ, not Eq. 15's sufficient criterion."
        );
    }
    let fm = stability::FlightMatrix { a: an.a, b: an.b, c: an.c, d: an.d };
    if an.verdict == stability::Verdict::Marginal && fm.is_jordan_block() {
        let _ = writeln!(o, "note: δ = 0 with a non-diagonal matrix is a Jordan block: r and θ grow like t.");
    }
    let _ = writeln!(o);
    let _ = writeln!(o, "verdict: {}", an.verdict);
    if let Some(u) = u {
        let _ = writeln!(
            o,
            "P(beam-riding) = {:.3}, P(unstable-oscillatory) = {:.3}, P(unstable-divergent) = {:.3}  (Monte Carlo, {} draws, seed {})",
            u.p_beam_riding, u.p_unstable_oscillatory, u.p_unstable_divergent, u.mc_samples, u.mc_seed
        );
        let _ = writeln!(
            o,
            "δ 95% (Monte Carlo): [{:.3e}, {:.3e}] J⁻²s⁻²",
            u.delta.mc_quantiles[0], u.delta.mc_quantiles[4]
        );
    }
    o
}
