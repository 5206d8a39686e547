//! The design margins of [`crate::stability::design`] as text, in SI and in
//! the paper's units, as `fitcoupling design` prints them and report.md
//! quotes them.

use std::fmt::Write;

use crate::stability::design::{C0Source, DesignMargins, Margin};
use crate::units;

/// A conversion from SI to a paper unit, and the paper unit's name.
type PaperUnit = (fn(f64) -> f64, &'static str);

/// A value in SI and, where the paper has a unit for it, in that unit.
struct Unit {
    si: &'static str,
    paper: Option<PaperUnit>,
}

fn num(x: f64, u: &Unit) -> String {
    match u.paper {
        Some((conv, name)) => format!("{x:.4e} {} ({:.4} {name})", u.si, conv(x)),
        None => format!("{x:.4e} {}", u.si),
    }
}

fn end(x: Option<f64>, open: &str, u: &Unit) -> String {
    match x {
        None => open.into(),
        Some(v) => match u.paper {
            Some((conv, _)) => format!("{v:.4e} ({:.4})", conv(v)),
            None => format!("{v:.4e}"),
        },
    }
}

/// "(lo, hi) ∪ …" with the paper's units in brackets, or "nowhere".
fn intervals(m: &Margin, u: &Unit) -> String {
    if m.beam_riding.is_empty() {
        return "nowhere".into();
    }
    m.beam_riding
        .iter()
        .map(|[lo, hi]| format!("({}, {})", end(*lo, "−∞", u), end(*hi, "+∞", u)))
        .collect::<Vec<_>>()
        .join(" ∪ ")
}

fn line(o: &mut String, name: &str, m: &Margin, u: &Unit) {
    let mark = if m.contains_value() { "inside" } else { "outside" };
    let _ = writeln!(o, "  {name:<26} value {}, {mark}", num(m.value, u));
    let unit = u.paper.map_or(u.si.to_string(), |(_, p)| format!("{} ({p})", u.si));
    let _ = writeln!(o, "  {:<26} beam-riding for {} {unit}", "", intervals(m, u));
}

/// The margins as text.
pub fn render_design(d: &DesignMargins) -> String {
    let mut o = String::new();
    let _ = writeln!(o, "Design margins: each quantity alone, the others at the file's values");
    let _ = writeln!(
        o,
        "  verdict {} (δ = {:.4e} J⁻²s⁻², ε = {:.4e} J⁻¹s⁻¹); beam-riding is δ > 0 and ε < 0 (Eqs. 8, 15)",
        d.verdict, d.delta, d.epsilon
    );
    let slopes = [
        (
            "b_θ^(m,s) c_m_s.b_theta",
            &d.slopes.b_theta_m,
            "N·s/(J·rad)",
            units::si_to_n_per_mw_deg as fn(f64) -> f64,
            "N/(MW·deg)",
        ),
        ("b_s^(m,s) c_m_s.b_s", &d.slopes.b_s_m, "N·s/(J·m)", units::si_to_n_per_mw_mm, "N/(MW·mm)"),
        ("b_θ^(L,s) c_L_s.b_theta", &d.slopes.b_theta_l, "N·m·s/(J·rad)", units::si_to_mnm_per_mw_deg, "mN·m/(MW·deg)"),
        ("b_s^(L,s) c_L_s.b_s", &d.slopes.b_s_l, "N·m·s/(J·m)", units::si_to_mnm_per_mw_mm, "mN·m/(MW·mm)"),
    ];
    for (name, m, si, conv, paper) in slopes {
        line(&mut o, name, m, &Unit { si, paper: Some((conv, paper)) });
    }
    let c = &d.craft;
    line(&mut o, "mass m", &c.mass_kg, &Unit { si: "kg", paper: None });
    line(&mut o, "transverse inertia J", &c.inertia_transverse_kg_m2, &Unit { si: "kg·m²", paper: None });
    let src = match c.com_shift_m.c0_source {
        C0Source::File => "axial.c_m_z",
        C0Source::Hover => "hover m·g/P, no axial field in the file",
    };
    line(&mut o, "CoM shift along the axis", &c.com_shift_m.margin, &Unit { si: "m", paper: None });
    let _ = writeln!(o, "  {:<26} (m and J held; c0 = {:.4e} N·s/J from {src})", "", c.com_shift_m.c0);
    match (&d.nearest, d.p_beam_riding) {
        (Some(n), Some(p)) => {
            let src = match n.covariance_source {
                Some(crate::stability::CovarianceSource::Joint) => "joint covariance across fields",
                _ => "per-field covariance, c_m_s and c_L_s independent",
            };
            match (n.mahalanobis_distance, n.slopes) {
                (Some(dm), Some(p)) => {
                    let what =
                        if n.inside { "nearest point where it stops riding" } else { "nearest beam-riding point" };
                    let _ = writeln!(o, "  {what}: Mahalanobis distance {dm:.3} ({src})");
                    let at = super::stability_text::slopes_in_paper_units([p.b_theta_m, p.b_s_m, p.b_theta_l, p.b_s_l]);
                    let _ = writeln!(o, "    at {at}");
                }
                _ => {
                    let _ = writeln!(o, "  no boundary point within the span of the slope covariance ({src})");
                }
            }
            let _ = writeln!(
                o,
                "  P(beam-riding) = {p:.3} given the fit's uncertainty ({} Monte Carlo draws, seed {})",
                d.mc_samples.unwrap_or(0),
                d.mc_seed.unwrap_or(0)
            );
        }
        _ => {
            let _ = writeln!(o, "  no slope covariance: no nearest beam-riding point and no P(beam-riding)");
        }
    }
    o
}
