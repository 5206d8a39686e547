//! Physical constants and conversions between SI and the paper's units.
//!
//! Every file and API of fitcoupling is in SI. The paper (Scharring, Eckel,
//! Röser) quotes the coefficients of Eq. (19)/(20) in N/(MW·deg), N/(MW·mm),
//! mN·m/(MW·deg) and mN·m/(MW·mm); those units are accepted only where a person
//! types numbers from the paper, and are converted here.
//!
//! Coupling coefficients are c_m = Δp/E_L in N·s/J (= N/W) and
//! c_L = ΔL/E_L in N·m·s/J (= N·m/W).

/// Standard gravity, m/s².
pub const G0_M_S2: f64 = 9.80665;

/// Radians per degree.
pub const RAD_PER_DEG: f64 = std::f64::consts::PI / 180.0;

/// Watts per megawatt.
const W_PER_MW: f64 = 1.0e6;

/// N/(MW·deg) → N·s/(J·rad): a lateral coupling slope per inclination.
pub fn n_per_mw_deg_to_si(x: f64) -> f64 {
    x / W_PER_MW / RAD_PER_DEG
}

/// N/(MW·mm) → N·s/(J·m): a lateral coupling slope per offset.
pub fn n_per_mw_mm_to_si(x: f64) -> f64 {
    x / W_PER_MW / 1.0e-3
}

/// mN·m/(MW·deg) → N·m·s/(J·rad): an angular coupling slope per inclination.
pub fn mnm_per_mw_deg_to_si(x: f64) -> f64 {
    x * 1.0e-3 / W_PER_MW / RAD_PER_DEG
}

/// mN·m/(MW·mm) → N·m·s/(J·m): an angular coupling slope per offset.
pub fn mnm_per_mw_mm_to_si(x: f64) -> f64 {
    x * 1.0e-3 / W_PER_MW / 1.0e-3
}

/// N·s/(J·rad) → N/(MW·deg), the inverse of [`n_per_mw_deg_to_si`].
pub fn si_to_n_per_mw_deg(x: f64) -> f64 {
    x * W_PER_MW * RAD_PER_DEG
}

/// N·s/(J·m) → N/(MW·mm), the inverse of [`n_per_mw_mm_to_si`].
pub fn si_to_n_per_mw_mm(x: f64) -> f64 {
    x * W_PER_MW * 1.0e-3
}

/// N·m·s/(J·rad) → mN·m/(MW·deg), the inverse of [`mnm_per_mw_deg_to_si`].
pub fn si_to_mnm_per_mw_deg(x: f64) -> f64 {
    x * 1.0e3 * W_PER_MW * RAD_PER_DEG
}

/// N·m·s/(J·m) → mN·m/(MW·mm), the inverse of [`mnm_per_mw_mm_to_si`].
pub fn si_to_mnm_per_mw_mm(x: f64) -> f64 {
    x * 1.0e3 * W_PER_MW * 1.0e-3
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_units_round_trip() {
        for x in [-70.0, -2.0, -0.4, 0.0, 20.0, 40.0] {
            assert!((si_to_n_per_mw_deg(n_per_mw_deg_to_si(x)) - x).abs() < 1e-12);
            assert!((si_to_n_per_mw_mm(n_per_mw_mm_to_si(x)) - x).abs() < 1e-12);
            assert!((si_to_mnm_per_mw_deg(mnm_per_mw_deg_to_si(x)) - x).abs() < 1e-12);
            assert!((si_to_mnm_per_mw_mm(mnm_per_mw_mm_to_si(x)) - x).abs() < 1e-12);
        }
    }

    #[test]
    fn eq19_values_in_si() {
        // -0.4 N/(MW·mm) = -0.4e-6 N/W per 1e-3 m = -4e-4 N·s/(J·m).
        assert!((n_per_mw_mm_to_si(-0.4) + 4.0e-4).abs() < 1e-18);
        // +20 mN·m/(MW·mm) = 2e-5 N·m·s/(J·m).
        assert!((mnm_per_mw_mm_to_si(20.0) - 2.0e-5).abs() < 1e-18);
        // -2 N/(MW·deg) = -2e-6 · (180/π) N·s/(J·rad).
        assert!((n_per_mw_deg_to_si(-2.0) + 2.0e-6 * 180.0 / std::f64::consts::PI).abs() < 1e-18);
    }
}
