//! Attitude and plane-of-inclination conventions: the paper's reading of
//! Fig. 1 and Eqs. (1)–(4), (17)–(21) (derivation: `docs/conventions.md`).
//!
//! The lab frame is right-handed with z vertical and up. The craft's symmetry
//! axis is the unit vector n in the lab frame (body +z, aperture → apex); its
//! horizontal part n_⊥ points where the craft *leans*.
//!
//! Every lateral quantity is measured along a horizontal unit direction e
//! (x̂, ŷ, or the plane-of-inclination s, k), and the sign of its angle is the
//! paper's: an angle is positive when the axis leans towards −e, i.e. towards
//! the beam axis for a craft at a positive offset r·e (Fig. 1, quadrant I:
//! "the craft is on the right hand side of the beam and points to the beam
//! center"). With it:
//!
//! * θ = acos(n_z) ≥ 0, and s = −n_⊥/|n_⊥| (s = x̂ at θ = 0), φ = atan2(s_y, s_x):
//!   the craft leans towards −s, so θ > 0 at r_s > 0 leans towards the beam;
//! * k = ẑ × s = (−sin φ, cos φ, 0), so s × k = ẑ;
//! * θx = atan2(−n_x, n_z), θy = atan2(−n_y, n_z), so tan²θ = tan²θx + tan²θy;
//! * the angular coefficient along e is the angular impulse about e × ẑ
//!   ([`tilt_axis`]), the rotation that raises that angle: Eq. (3),
//!   J·θ̈ = c_L·P. So c_L_s = −ΔL·k/E, c_L_k = ΔL·s/E, c_L_x = −ΔL_y/E,
//!   c_L_y = ΔL_x/E.

use nalgebra::{Rotation3, Unit, Vector3};

/// Angles of the symmetry axis in the lab frame, all in radians.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Attitude {
    /// Inclination θ = acos(n_z) ≥ 0.
    pub theta_rad: f64,
    /// Azimuth φ of s = −n_⊥/|n_⊥|, the plane-of-inclination direction
    /// opposite to the lean (0 at θ = 0).
    pub phi_rad: f64,
    /// Projection into the x–z plane, θx = atan2(−n_x, n_z) (positive when
    /// leaning towards −x).
    pub theta_x_rad: f64,
    /// Projection into the y–z plane, θy = atan2(−n_y, n_z).
    pub theta_y_rad: f64,
}

impl Attitude {
    /// Angles of the (not necessarily normalised) axis `n`.
    pub fn from_axis(n: &Vector3<f64>) -> Self {
        let n = n.normalize();
        let phi_rad = if n.x == 0.0 && n.y == 0.0 { 0.0 } else { (-n.y).atan2(-n.x) };
        Attitude {
            theta_rad: n.z.clamp(-1.0, 1.0).acos(),
            phi_rad,
            theta_x_rad: (-n.x).atan2(n.z),
            theta_y_rad: (-n.y).atan2(n.z),
        }
    }

    /// The unit axis with inclination θ in the plane of azimuth φ: it leans
    /// towards −s, n = −sin θ·s + cos θ·ẑ.
    pub fn axis_from_theta_phi(theta_rad: f64, phi_rad: f64) -> Vector3<f64> {
        let (s, _) = plane_basis(phi_rad);
        -s * theta_rad.sin() + Vector3::z() * theta_rad.cos()
    }

    /// The unit axis with projected angles θx, θy (tan θx = −n_x/n_z, tan θy = −n_y/n_z).
    pub fn axis_from_theta_xy(theta_x_rad: f64, theta_y_rad: f64) -> Vector3<f64> {
        Vector3::new(-theta_x_rad.tan(), -theta_y_rad.tan(), 1.0).normalize()
    }
}

/// The plane-of-inclination basis (s, k) for azimuth φ: s = (cos φ, sin φ, 0),
/// k = ẑ × s = (−sin φ, cos φ, 0).
pub fn plane_basis(phi_rad: f64) -> (Vector3<f64>, Vector3<f64>) {
    let (sp, cp) = phi_rad.sin_cos();
    (Vector3::new(cp, sp, 0.0), Vector3::new(-sp, cp, 0.0))
}

/// e × ẑ for a horizontal direction e: the rotation axis that raises the
/// lean angle measured along e (tilts n towards −e). The angular coupling
/// coefficient along e is c_L_e = ΔL·(e × ẑ)/E (Eq. (2) with Eq. (3)'s sign).
#[inline]
pub fn tilt_axis(e: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(e.y, -e.x, 0.0)
}

/// The lab angular impulse per unit energy ΔL/E of the plane components
/// c_L_s, c_L_k at azimuth φ (inverse of [`tilt_axis`] projections).
pub fn angular_from_plane(c_l_s: f64, c_l_k: f64, phi_rad: f64) -> Vector3<f64> {
    let (s, k) = plane_basis(phi_rad);
    tilt_axis(&s) * c_l_s + tilt_axis(&k) * c_l_k
}

/// The lab angular impulse per unit energy ΔL/E of the x/y components:
/// (c_L_y, −c_L_x, 0).
pub fn angular_from_xy(c_l_x: f64, c_l_y: f64) -> Vector3<f64> {
    tilt_axis(&Vector3::x()) * c_l_x + tilt_axis(&Vector3::y()) * c_l_y
}

/// The minimal rotation taking the unit vector `d` (with d_z > −1) to ẑ.
pub fn rotation_to_z(d: &Vector3<f64>) -> Rotation3<f64> {
    // About d × ẑ by atan2(|d × ẑ|, d·ẑ): accurate at small angles.
    let axis = d.cross(&Vector3::z());
    let s = axis.norm();
    if s.is_nan() || s <= 0.0 {
        return Rotation3::identity();
    }
    Rotation3::from_axis_angle(&Unit::new_unchecked(axis / s), s.atan2(d.z))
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
        assert!((Vector3::z().cross(&s) - k).norm() < 1e-15);
    }

    /// Fig. 1, quadrant I: a craft at r_x > 0 whose apex points back to the
    /// beam axis (n_x < 0) has θx > 0, θ > 0 and r_s = r_x > 0 (s = x̂).
    #[test]
    fn quadrant_one_leans_towards_the_beam_with_positive_angles() {
        let n = Vector3::new(-0.05_f64, 0.0, 1.0).normalize();
        let a = Attitude::from_axis(&n);
        assert!(a.theta_x_rad > 0.0 && a.theta_rad > 0.0);
        assert!((a.theta_x_rad - a.theta_rad).abs() < 1e-12);
        assert!(a.phi_rad.abs() < 1e-15, "s = x̂");
        let (s, _) = plane_basis(a.phi_rad);
        let r = Vector3::new(0.002, 0.0, 0.0);
        assert!(r.dot(&s) > 0.0);
    }

    /// A rotation about e × ẑ raises the angle measured along e, for x̂, ŷ, s and k.
    #[test]
    fn tilt_axis_raises_the_angle() {
        use nalgebra::Rotation3;
        let n0 = Attitude::axis_from_theta_phi(0.1, 0.4);
        let a0 = Attitude::from_axis(&n0);
        let (s, k) = plane_basis(a0.phi_rad);
        let turn = |e: &Vector3<f64>| Attitude::from_axis(&(Rotation3::from_scaled_axis(tilt_axis(e) * 1e-6) * n0));
        assert!(turn(&s).theta_rad - a0.theta_rad > 0.99e-6);
        assert!(turn(&Vector3::x()).theta_x_rad > a0.theta_x_rad);
        assert!(turn(&Vector3::y()).theta_y_rad > a0.theta_y_rad);
        // About tilt_axis(k) = s the axis moves towards −k, i.e. φ turns so
        // that the craft leans towards the beam for r_k > 0.
        let n1 = Rotation3::from_scaled_axis(tilt_axis(&k) * 1e-6) * n0;
        assert!((n1 - n0).dot(&k) < 0.0);
        // The inverses.
        let dl = Vector3::new(0.3, -0.7, 0.0);
        let back = angular_from_plane(dl.dot(&tilt_axis(&s)), dl.dot(&tilt_axis(&k)), a0.phi_rad);
        assert!((back - dl).norm() < 1e-15);
        let back = angular_from_xy(dl.dot(&tilt_axis(&Vector3::x())), dl.dot(&tilt_axis(&Vector3::y())));
        assert!((back - dl).norm() < 1e-15);
    }
}
