//! The honeycomb array of [`super::array`] in the x/y model of Eq. (21):
//! the craft posed by its projected angles θx, θy and its offsets r_x, r_y
//! (3D), the composed field refitted with the Eq. (21) model.
//!
//! The craft's axis is n = (−tan θx, −tan θy, 1)/|…| (`docs/conventions.md`),
//! reached from ẑ by the minimal rotation (no turn about the axis: the
//! ring's phase stays measured from x̂), with its centre of mass at
//! (r_x, r_y). The coefficients are c_m_x = Δp·x̂, c_m_y = Δp·ŷ,
//! c_L_x = −ΔL·ŷ and c_L_y = ΔL·x̂ per joule. At θy = r_y = 0 (or
//! θx = r_x = 0) this is the plane pose of [`super::array::PlanePose`] with s = x̂
//! (or ŷ), so the x/y fields agree with the plane ones there; Eq. (21)
//! represents the cross-plane couplings as the paper's 3D fits do (§3.A.2).

use nalgebra::Vector3;
use serde::Serialize;

use super::array::{Array, ArrayError, RefitField, RefitGrid, refit_field};
use crate::coeffs::{FieldEntry, XySection};
use crate::geometry::{Attitude, rotation_to_z, tilt_axis};
use crate::pulses;

/// A pose in the projections of Eq. (21).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct XyPose {
    pub theta_x_rad: f64,
    pub r_x_m: f64,
    pub theta_y_rad: f64,
    pub r_y_m: f64,
}

/// The array's refitted Eq. (21) fields.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[allow(non_snake_case)]
pub struct RefitXy {
    pub c_m_x: RefitField,
    pub c_L_x: RefitField,
    pub c_m_y: RefitField,
    pub c_L_y: RefitField,
}

impl RefitXy {
    /// The x/y section of a coefficient file with these fields.
    pub fn xy_section(&self) -> XySection {
        let f = |x: &RefitField| Some(FieldEntry { params: x.params.clone(), ..Default::default() });
        XySection { c_m_x: f(&self.c_m_x), c_L_x: f(&self.c_L_x), c_m_y: f(&self.c_m_y), c_L_y: f(&self.c_L_y) }
    }
}

impl Array {
    /// c_m_x, c_L_x, c_m_y, c_L_y at an x/y pose (module docs).
    pub fn eval_xy(&self, pose: &XyPose) -> [f64; 4] {
        let n = Attitude::axis_from_theta_xy(pose.theta_x_rad, pose.theta_y_rad);
        let attitude = rotation_to_z(&n).inverse();
        let (dp, dl) = self.impulses(&attitude, &Vector3::new(pose.r_x_m, pose.r_y_m, 0.0));
        [dp.x, dl.dot(&tilt_axis(&Vector3::x())), dp.y, dl.dot(&tilt_axis(&Vector3::y()))]
    }

    /// Sample the composed field on the 4D grid θx, θy in ±θ_g and r_x, r_y
    /// in ±r_g (`grid.n` points each) and refit each Eq. (21) field.
    pub fn refit_xy(&self, grid: &RefitGrid) -> Result<RefitXy, ArrayError> {
        grid.check()?;
        let axis =
            |h: f64| -> Vec<f64> { (0..grid.n).map(|i| -h + 2.0 * h * i as f64 / (grid.n - 1) as f64).collect() };
        let (th, r) = (axis(grid.theta_rad), axis(grid.r_m));
        let mut poses = Vec::with_capacity(grid.n.pow(4));
        for &theta_x_rad in &th {
            for &r_x_m in &r {
                for &theta_y_rad in &th {
                    for &r_y_m in &r {
                        poses.push(XyPose { theta_x_rad, r_x_m, theta_y_rad, r_y_m });
                    }
                }
            }
        }
        let values: Vec<[f64; 4]> = poses.iter().map(|p| self.eval_xy(p)).collect();
        let coords = || {
            vec![
                poses.iter().map(|p| p.theta_x_rad).collect(),
                poses.iter().map(|p| p.r_x_m).collect(),
                poses.iter().map(|p| p.theta_y_rad).collect(),
                poses.iter().map(|p| p.r_y_m).collect(),
            ]
        };
        let col = |i: usize| values.iter().map(|v| v[i]).collect::<Vec<f64>>();
        let (linear, th) = (self.fields.is_linear(), self.geometry.inclination_rad);
        use pulses::Field as F;
        Ok(RefitXy {
            c_m_x: refit_field(coords(), col(0), F::CmX, linear, th)?,
            c_L_x: refit_field(coords(), col(1), F::ClX, linear, th)?,
            c_m_y: refit_field(coords(), col(2), F::CmY, linear, th)?,
            c_L_y: refit_field(coords(), col(3), F::ClY, linear, th)?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::super::array::{ArrayGeometry, NozzleFields, PlanePose};
    use super::*;

    fn truth() -> NozzleFields {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/truth_beam_riding.json");
        NozzleFields::from_file(&crate::io::json::read_coefficients(&path).unwrap()).unwrap()
    }

    #[test]
    fn an_xy_pose_in_the_x_plane_is_the_plane_pose() {
        let a = Array::new(truth(), ArrayGeometry::fig7(6)).unwrap();
        for (th, rs, rk) in [(0.05, 0.002, -0.001), (-0.08, -0.003, 0.004), (0.0, 0.001, 0.0)] {
            let xy = a.eval_xy(&XyPose { theta_x_rad: th, r_x_m: rs, theta_y_rad: 0.0, r_y_m: rk });
            let plane = a.eval(&PlanePose { theta_rad: th, r_s_m: rs, r_k_m: rk }).plane();
            for (x, p) in xy.iter().zip(&plane) {
                assert!((x - p).abs() <= 1e-13 * p.abs().max(1e-6), "{xy:?} vs {plane:?}");
            }
        }
    }

    #[test]
    fn the_rings_xy_refit_has_the_same_slopes_in_x_and_y() {
        let a = Array::new(truth(), ArrayGeometry::fig7(6)).unwrap();
        let r = a.refit_xy(&RefitGrid { n: 5, ..Default::default() }).unwrap();
        let b = |f: &RefitField, n: &str| f.params[n].unwrap();
        for (x, y, name) in [
            (b(&r.c_m_x, "b_x"), b(&r.c_m_y, "b_y"), "b_x^(m,x) vs b_y^(m,y)"),
            (b(&r.c_m_x, "b_theta_x"), b(&r.c_m_y, "b_theta_y"), "b_θx^(m,x) vs b_θy^(m,y)"),
            (b(&r.c_L_x, "b_x"), b(&r.c_L_y, "b_y"), "b_x^(L,x) vs b_y^(L,y)"),
            (b(&r.c_L_x, "b_theta_x"), b(&r.c_L_y, "b_theta_y"), "b_θx^(L,x) vs b_θy^(L,y)"),
        ] {
            assert!((x - y).abs() <= 0.02 * x.abs(), "{name}: {x:e} vs {y:e}");
        }
    }
}
