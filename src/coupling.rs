//! Coupling-coefficient fields: the Lorentz-damped linear models of the paper.
//!
//! * Eq. (18), plane of inclination:
//!   c = (b_θ·θ + b_s·r_s + b_k·r_k) / ((1+(θ/σ_θ)²)(1+(r_s/σ_s)²)(1+(r_k/σ_k)²))
//! * Eq. (21), x/y model:
//!   c = (b_θx·θx + b_x·r_x + b_θy·θy + b_y·r_y) / (four Lorentz factors)
//! * axial model: c_m_z = c0 / ((1+(θ/σ_θ)²)(1+(r/σ_r)²)), r = |r|.
//!
//! A width of `None` means undamped (σ → ∞, factor 1). All values are SI:
//! b_θ per radian, b_s/b_x per metre, σ in radians or metres; c_m in N·s/J and
//! c_L in N·m·s/J.

use serde::{Deserialize, Serialize};

/// The Lorentz factor 1 + (x/σ)², or 1 when undamped.
#[inline]
pub fn lorentz(x: f64, sigma: Option<f64>) -> f64 {
    match sigma {
        Some(s) => 1.0 + (x / s) * (x / s),
        None => 1.0,
    }
}

/// One Eq. (18) field, e.g. c_m_s(θ, r_s, r_k).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PlaneField {
    pub b_theta: f64,
    pub b_s: f64,
    pub b_k: f64,
    pub sigma_theta: Option<f64>,
    pub sigma_s: Option<f64>,
    pub sigma_k: Option<f64>,
}

impl PlaneField {
    /// Eq. (18).
    #[inline]
    pub fn eval(&self, theta_rad: f64, r_s_m: f64, r_k_m: f64) -> f64 {
        (self.b_theta * theta_rad + self.b_s * r_s_m + self.b_k * r_k_m)
            / (lorentz(theta_rad, self.sigma_theta) * lorentz(r_s_m, self.sigma_s) * lorentz(r_k_m, self.sigma_k))
    }
}

/// One Eq. (21) field, e.g. c_m_x(θx, r_x, θy, r_y).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct XyField {
    pub b_theta_x: f64,
    pub b_x: f64,
    pub b_theta_y: f64,
    pub b_y: f64,
    pub sigma_theta_x: Option<f64>,
    pub sigma_x: Option<f64>,
    pub sigma_theta_y: Option<f64>,
    pub sigma_y: Option<f64>,
}

impl XyField {
    /// Eq. (21).
    #[inline]
    pub fn eval(&self, theta_x_rad: f64, r_x_m: f64, theta_y_rad: f64, r_y_m: f64) -> f64 {
        (self.b_theta_x * theta_x_rad + self.b_x * r_x_m + self.b_theta_y * theta_y_rad + self.b_y * r_y_m)
            / (lorentz(theta_x_rad, self.sigma_theta_x)
                * lorentz(r_x_m, self.sigma_x)
                * lorentz(theta_y_rad, self.sigma_theta_y)
                * lorentz(r_y_m, self.sigma_y))
    }
}

/// The axial coupling c_m_z = c0 / ((1+(θ/σ_θ)²)(1+(r/σ_r)²)).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct AxialField {
    /// On-axis coupling, N·s/J.
    pub c0: f64,
    pub sigma_theta: Option<f64>,
    pub sigma_r: Option<f64>,
}

impl AxialField {
    #[inline]
    pub fn eval(&self, theta_rad: f64, r_m: f64) -> f64 {
        self.c0 / (lorentz(theta_rad, self.sigma_theta) * lorentz(r_m, self.sigma_r))
    }
}

/// The four Eq. (18) fields of the plane of inclination.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[allow(non_snake_case)]
pub struct PlaneModel {
    pub c_m_s: PlaneField,
    pub c_L_s: PlaneField,
    pub c_m_k: PlaneField,
    pub c_L_k: PlaneField,
}

/// The four Eq. (21) fields of the x/y model.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[allow(non_snake_case)]
pub struct XyModel {
    pub c_m_x: XyField,
    pub c_L_x: XyField,
    pub c_m_y: XyField,
    pub c_L_y: XyField,
}

/// Everything a simulator needs to turn a pose into a pulse's impulses.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CouplingModel {
    pub plane: Option<PlaneModel>,
    pub xy: Option<XyModel>,
    pub axial: Option<AxialField>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn undamped_plane_field_is_linear() {
        let f = PlaneField { b_theta: 2.0, b_s: -3.0, b_k: 0.5, ..Default::default() };
        assert_eq!(f.eval(0.1, 0.2, 0.4), 2.0 * 0.1 - 3.0 * 0.2 + 0.5 * 0.4);
    }

    #[test]
    fn damping_halves_at_one_width() {
        let f = PlaneField { b_theta: 1.0, sigma_theta: Some(0.1), ..Default::default() };
        assert!((f.eval(0.1, 0.0, 0.0) - 0.05).abs() < 1e-15);
        let a = AxialField { c0: 3.0, sigma_theta: Some(0.2), sigma_r: Some(0.01) };
        assert!((a.eval(0.2, 0.01) - 0.75).abs() < 1e-15);
    }
}
