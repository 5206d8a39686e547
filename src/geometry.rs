//! Attitude and plane-of-inclination conventions (see `docs/conventions.md`).
//!
//! The lab frame is right-handed with z vertical and up. The craft's symmetry
//! axis is the unit vector n in the lab frame (body +z, aperture → apex).
//!
//! * θ = acos(n_z) ≥ 0, φ = atan2(n_y, n_x);
//! * θx = atan2(n_x, n_z), θy = atan2(n_y, n_z), so tan²θ = tan²θx + tan²θy;
//! * plane of inclination: s = (cos φ, sin φ, 0), k = (−sin φ, cos φ, 0).

use nalgebra::Vector3;

/// Angles of the symmetry axis in the lab frame, all in radians.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Attitude {
    /// Inclination θ = acos(n_z) ≥ 0.
    pub theta_rad: f64,
    /// Azimuth φ = atan2(n_y, n_x) of the plane of inclination.
    pub phi_rad: f64,
    /// Projection into the x–z plane, θx = atan2(n_x, n_z).
    pub theta_x_rad: f64,
    /// Projection into the y–z plane, θy = atan2(n_y, n_z).
    pub theta_y_rad: f64,
}

impl Attitude {
    /// Angles of the (not necessarily normalised) axis `n`.
    pub fn from_axis(n: &Vector3<f64>) -> Self {
        let n = n.normalize();
        Attitude {
            theta_rad: n.z.clamp(-1.0, 1.0).acos(),
            phi_rad: n.y.atan2(n.x),
            theta_x_rad: n.x.atan2(n.z),
            theta_y_rad: n.y.atan2(n.z),
        }
    }

    /// The unit axis with inclination θ in the direction φ.
    pub fn axis_from_theta_phi(theta_rad: f64, phi_rad: f64) -> Vector3<f64> {
        Vector3::new(theta_rad.sin() * phi_rad.cos(), theta_rad.sin() * phi_rad.sin(), theta_rad.cos())
    }

    /// The unit axis with projected angles θx, θy (tan θx = n_x/n_z, tan θy = n_y/n_z).
    pub fn axis_from_theta_xy(theta_x_rad: f64, theta_y_rad: f64) -> Vector3<f64> {
        Vector3::new(theta_x_rad.tan(), theta_y_rad.tan(), 1.0).normalize()
    }
}

/// The plane-of-inclination basis (s, k) for azimuth φ.
pub fn plane_basis(phi_rad: f64) -> (Vector3<f64>, Vector3<f64>) {
    let (sp, cp) = phi_rad.sin_cos();
    (Vector3::new(cp, sp, 0.0), Vector3::new(-sp, cp, 0.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn projected_angles_satisfy_tan_identity() {
        let n = Attitude::axis_from_theta_phi(0.3, 2.1);
        let a = Attitude::from_axis(&n);
        assert!((a.theta_rad - 0.3).abs() < 1e-14);
        assert!((a.phi_rad - 2.1).abs() < 1e-14);
        let lhs = a.theta_rad.tan().powi(2);
        let rhs = a.theta_x_rad.tan().powi(2) + a.theta_y_rad.tan().powi(2);
        assert!((lhs - rhs).abs() < 1e-13);
        let back = Attitude::axis_from_theta_xy(a.theta_x_rad, a.theta_y_rad);
        assert!((back - n).norm() < 1e-14);
    }

    #[test]
    fn plane_basis_is_right_handed_with_z() {
        let (s, k) = plane_basis(0.7);
        assert!((s.cross(&k) - Vector3::z()).norm() < 1e-15);
        // A rotation about +k tilts +z towards +s, i.e. increases θ.
        assert!((k.cross(&Vector3::z()) - s).norm() < 1e-15);
    }
}
