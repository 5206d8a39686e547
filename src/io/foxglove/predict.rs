//! The fitted model's prediction at a pulse: each field of the coefficient
//! file evaluated at the pulse's state (the pulse table's geometry) with the
//! evaluations of [`crate::coupling`] (Eq. 18 for the plane fields, Eq. 21
//! for the x/y fields, the axial field), and the impulses they give at the
//! pulse's energy, in the beam frame as the measured ones.

use nalgebra::Vector3;

use crate::coeffs::{CoefficientFile, FieldEntry};
use crate::geometry::{angular_from_plane, angular_from_xy, plane_basis};
use crate::pulses::Field;

/// The state of a pulse that the models take: the pulse table's geometry
/// (beam frame), its `z_m` and `energy_J`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelInputs {
    pub theta_rad: f64,
    pub phi_rad: f64,
    pub r_s_m: f64,
    pub r_k_m: f64,
    pub theta_x_rad: f64,
    pub theta_y_rad: f64,
    pub r_x_m: f64,
    pub r_y_m: f64,
    pub z_m: f64,
    pub energy_j: f64,
}

/// The model that gives a predicted lateral impulse.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LateralModel {
    /// Eq. (18): c_m_s, c_m_k (and c_L_s, c_L_k) in the plane of inclination.
    Plane,
    /// Eq. (21): c_m_x, c_m_y (and c_L_x, c_L_y).
    Xy,
}

impl LateralModel {
    pub fn name(self) -> &'static str {
        match self {
            LateralModel::Plane => "plane",
            LateralModel::Xy => "xy",
        }
    }
}

/// What the coefficient file predicts at one pulse.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    /// Each field the file has, evaluated, in [`Field::ALL`] order.
    pub coefficients: Vec<(Field, f64)>,
    /// The model of the lateral impulses: the plane model where the file has
    /// its c_m_s and c_m_k, else the x/y model where it has c_m_x and c_m_y.
    pub lateral: Option<LateralModel>,
    /// Δp = E·c_m (beam frame), N·s: lateral from `lateral`, z from the
    /// axial field; NaN where the file has no field for it.
    pub dp_n_s: [f64; 3],
    /// The transverse ΔL = E·c_L turned back into beam-frame components
    /// (c_L_x = −ΔL_y/E, c_L_y = ΔL_x/E, `docs/conventions.md`), N·m·s, from
    /// the c_L fields of `lateral`; NaN where it has none.
    pub dl_n_m_s: [f64; 2],
}

/// The file's fields at the state `s`.
pub fn predict(c: &CoefficientFile, s: &ModelInputs) -> Prediction {
    let plane = |f: &Option<FieldEntry>| f.as_ref().map(|f| f.plane_field().eval(s.theta_rad, s.r_s_m, s.r_k_m));
    let xy =
        |f: &Option<FieldEntry>| f.as_ref().map(|f| f.xy_field().eval(s.theta_x_rad, s.r_x_m, s.theta_y_rad, s.r_y_m));
    let p = c.plane.as_ref();
    let x = c.xy.as_ref();
    let value = |field: Field| -> Option<f64> {
        match field {
            Field::CmS => p.and_then(|p| plane(&p.c_m_s)),
            Field::CmK => p.and_then(|p| plane(&p.c_m_k)),
            Field::ClS => p.and_then(|p| plane(&p.c_L_s)),
            Field::ClK => p.and_then(|p| plane(&p.c_L_k)),
            Field::CmX => x.and_then(|x| xy(&x.c_m_x)),
            Field::CmY => x.and_then(|x| xy(&x.c_m_y)),
            Field::ClX => x.and_then(|x| xy(&x.c_L_x)),
            Field::ClY => x.and_then(|x| xy(&x.c_L_y)),
            // The axial model's |r| is hypot(r_s, r_k), as its fit's (`fit::coupling_fit`).
            Field::CmZ => c
                .axial
                .as_ref()
                .and_then(|a| a.c_m_z.as_ref())
                .map(|f| f.axial_field().eval_at(s.theta_rad, s.r_s_m.hypot(s.r_k_m), s.z_m)),
        }
    };
    let coefficients: Vec<(Field, f64)> = Field::ALL.into_iter().filter_map(|f| value(f).map(|v| (f, v))).collect();
    let get = |f: Field| coefficients.iter().find(|(g, _)| *g == f).map(|(_, v)| *v);
    let both = |a: Field, b: Field| get(a).zip(get(b));
    let e = s.energy_j;
    let (s_hat, k_hat) = plane_basis(s.phi_rad);
    let nan2 = Vector3::from_element(f64::NAN);
    let (lateral, cm, dl) = if let Some((cs, ck)) = both(Field::CmS, Field::CmK) {
        let dl = both(Field::ClS, Field::ClK).map_or(nan2, |(ls, lk)| angular_from_plane(ls, lk, s.phi_rad));
        (Some(LateralModel::Plane), s_hat * cs + k_hat * ck, dl)
    } else if let Some((cx, cy)) = both(Field::CmX, Field::CmY) {
        let dl = both(Field::ClX, Field::ClY).map_or(nan2, |(lx, ly)| angular_from_xy(lx, ly));
        (Some(LateralModel::Xy), Vector3::new(cx, cy, 0.0), dl)
    } else {
        (None, nan2, nan2)
    };
    let cz = get(Field::CmZ).unwrap_or(f64::NAN);
    Prediction { lateral, dp_n_s: [e * cm.x, e * cm.y, e * cz], dl_n_m_s: [e * dl.x, e * dl.y], coefficients }
}
