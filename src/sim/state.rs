//! Rigid-body state of an axisymmetric craft and its exact propagation
//! between laser pulses (paper §3.B.3, "Pulsed motion": "ballistic segments
//! from pulse to pulse").
//!
//! Between two pulses no force but gravity and no torque acts, so nothing is
//! integrated:
//!
//! * the centre of mass flies a parabola, r(τ) = r + v·τ − ½·g·τ²·ẑ;
//! * the angular momentum L about the centre of mass is constant, and the
//!   symmetry axis n of an axisymmetric body (J_t, J_t, J_a) cones about L at
//!   the rate |L|/J_t: n(τ) is n rotated about L̂ by |L|·τ/J_t (Rodrigues).
//!   This covers spin: a spin ω_s about n contributes J_a·ω_s·n to L.
//!
//! The full orientation (needed for markers) follows the exact torque-free
//! solution R(τ) = Rot(L̂, |L|·τ/J_t) · R · Rot(ẑ_body, Ω_b·τ) with the body
//! rate Ω_b = (L·n)·(1/J_a − 1/J_t); the lab angular velocity is
//! ω = L/J_t + Ω_b·n, and J·ω = L holds exactly.
//!
//! [`RigidState`] carries the axis only (all the pulse loop needs);
//! [`BodyState`] adds the full orientation for the recorded frames and the
//! synthetic cameras ([`crate::sim::synth`]), and [`BodyPose`] is what a camera
//! sees of it. A beam that is not vertical gives gravity a lateral part
//! ([`Gravity`]).

use nalgebra::{UnitQuaternion, Vector3};

/// Mass properties of the axisymmetric craft, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassProperties {
    pub mass_kg: f64,
    /// Moment of inertia J_t about a transverse axis through the centre of mass.
    pub inertia_transverse_kg_m2: f64,
    /// Moment of inertia J_a about the symmetry axis.
    pub inertia_axial_kg_m2: f64,
}

impl MassProperties {
    /// Ω_b = (L·n)·(1/J_a − 1/J_t), the rate of the body about its own axis
    /// relative to the frame that precesses with L, rad/s.
    #[inline]
    pub fn body_rate(&self, l: &Vector3<f64>, n: &Vector3<f64>) -> f64 {
        l.dot(n) * (1.0 / self.inertia_axial_kg_m2 - 1.0 / self.inertia_transverse_kg_m2)
    }

    /// Lab-frame angular velocity ω = L/J_t + Ω_b·n for momentum `l` and axis `n`.
    #[inline]
    pub fn angular_velocity(&self, l: &Vector3<f64>, n: &Vector3<f64>) -> Vector3<f64> {
        l / self.inertia_transverse_kg_m2 + n * self.body_rate(l, n)
    }

    /// Angular momentum L = J_t·ω + (J_a − J_t)·(ω·n)·n of angular velocity `omega`.
    #[inline]
    pub fn angular_momentum(&self, omega: &Vector3<f64>, n: &Vector3<f64>) -> Vector3<f64> {
        omega * self.inertia_transverse_kg_m2
            + n * ((self.inertia_axial_kg_m2 - self.inertia_transverse_kg_m2) * omega.dot(n))
    }

    /// Rotational kinetic energy |L|²/(2J_t) + (L·n)²·(1/J_a − 1/J_t)/2, J.
    pub fn rotational_energy(&self, l: &Vector3<f64>, n: &Vector3<f64>) -> f64 {
        let ln = l.dot(n);
        0.5 * l.norm_squared() / self.inertia_transverse_kg_m2
            + 0.5 * ln * ln * (1.0 / self.inertia_axial_kg_m2 - 1.0 / self.inertia_transverse_kg_m2)
    }
}

/// The dynamical state: what the pulses change and the ballistic segments carry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidState {
    /// Time, s.
    pub t_s: f64,
    /// Centre-of-mass position in the lab frame, m.
    pub position_m: Vector3<f64>,
    /// Centre-of-mass velocity, m/s.
    pub velocity_m_per_s: Vector3<f64>,
    /// Unit symmetry axis n (body +z) in the lab frame.
    pub axis: Vector3<f64>,
    /// Angular momentum about the centre of mass, kg·m²/s (= N·m·s).
    pub angular_momentum: Vector3<f64>,
}

impl RigidState {
    /// Exact torque-free, ballistic propagation by `dt_s` under gravity `g`
    /// (−z), for transverse inertia `j_t`.
    #[inline(always)]
    pub fn drift(&mut self, dt_s: f64, g_m_s2: f64, j_t: f64) {
        self.position_m += self.velocity_m_per_s * dt_s;
        self.position_m.z -= 0.5 * g_m_s2 * dt_s * dt_s;
        self.velocity_m_per_s.z -= g_m_s2 * dt_s;
        self.axis = precess_axis(&self.axis, &self.angular_momentum, dt_s / j_t);
        self.t_s += dt_s;
    }

    /// The lateral part of gravity (x, y), m/s², over a ballistic segment of
    /// `dt_s` (a beam that is not vertical); nothing when it is zero.
    #[inline(always)]
    pub fn drift_lateral(&mut self, dt_s: f64, g_lateral_m_s2: [f64; 2]) {
        let [gx, gy] = g_lateral_m_s2;
        if gx != 0.0 || gy != 0.0 {
            self.position_m.x += 0.5 * gx * dt_s * dt_s;
            self.position_m.y += 0.5 * gy * dt_s * dt_s;
            self.velocity_m_per_s.x += gx * dt_s;
            self.velocity_m_per_s.y += gy * dt_s;
        }
    }

    /// Translational kinetic plus potential energy per unit mass,
    /// ½|v|² + g·z, J/kg (conserved between pulses).
    pub fn specific_mechanical_energy(&self, g_m_s2: f64) -> f64 {
        0.5 * self.velocity_m_per_s.norm_squared() + g_m_s2 * self.position_m.z
    }
}

/// Gravity in the simulation (beam) frame, m/s²: |g_z| along −z and the
/// lateral part (x, y) of a beam that is not vertical.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gravity {
    pub g_m_s2: f64,
    pub lateral_m_s2: [f64; 2],
}

/// The pose of the craft: centre of mass in the lab and body → lab orientation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyPose {
    pub com_m: Vector3<f64>,
    pub orientation: UnitQuaternion<f64>,
}

impl BodyPose {
    /// The lab position of a body-frame point, for a centre of mass at
    /// `com_body` (body frame).
    pub fn to_lab(&self, com_body: &Vector3<f64>, p_body: &Vector3<f64>) -> Vector3<f64> {
        self.com_m + self.orientation * (p_body - com_body)
    }

    /// The symmetry axis n (body +z) in the lab.
    pub fn axis(&self) -> Vector3<f64> {
        self.orientation * Vector3::z()
    }
}

/// A [`RigidState`] with the full orientation (body → lab), which the markers
/// need: the roll about the axis that the axis alone does not give.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyState {
    pub state: RigidState,
    pub orientation: UnitQuaternion<f64>,
}

impl BodyState {
    /// The exact free flight after `dt_s`: [`RigidState::drift`] with the
    /// lateral part of gravity, and the torque-free orientation
    /// ([`propagate_orientation`]).
    pub fn advanced(&self, mass: &MassProperties, gravity: &Gravity, dt_s: f64) -> BodyState {
        let mut state = self.state;
        state.drift(dt_s, gravity.g_m_s2, mass.inertia_transverse_kg_m2);
        state.drift_lateral(dt_s, gravity.lateral_m_s2);
        let orientation = propagate_orientation(&self.orientation, &self.state.angular_momentum, mass, dt_s);
        BodyState { state, orientation }
    }

    pub fn t_s(&self) -> f64 {
        self.state.t_s
    }

    pub fn pose(&self) -> BodyPose {
        BodyPose { com_m: self.state.position_m, orientation: self.orientation }
    }
}

/// The axis `n` rotated about L̂ by the angle |L|·`dt_over_jt` (Rodrigues'
/// formula); the exact torque-free motion of the symmetry axis.
#[inline(always)]
pub fn precess_axis(n: &Vector3<f64>, l: &Vector3<f64>, dt_over_jt: f64) -> Vector3<f64> {
    let l2 = l.norm_squared();
    if l2 == 0.0 {
        return *n;
    }
    let lnorm = l2.sqrt();
    let (s, c) = (lnorm * dt_over_jt).sin_cos();
    let u = l * (1.0 / lnorm);
    n * c + u.cross(n) * s + u * (u.dot(n) * (1.0 - c))
}

/// Full orientation (body → lab) of the craft after `dt_s` of torque-free
/// motion from orientation `q` with angular momentum `l`: Rot(L̂, |L|·dt/J_t)
/// · q · Rot(ẑ, Ω_b·dt).
pub fn propagate_orientation(
    q: &UnitQuaternion<f64>,
    l: &Vector3<f64>,
    mass: &MassProperties,
    dt_s: f64,
) -> UnitQuaternion<f64> {
    let n = q * Vector3::z();
    let omega_b = mass.body_rate(l, &n);
    let spin = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), omega_b * dt_s);
    let lnorm = l.norm();
    let prec = if lnorm > 0.0 {
        UnitQuaternion::from_scaled_axis(l * (dt_s / mass.inertia_transverse_kg_m2))
    } else {
        UnitQuaternion::identity()
    };
    prec * q * spin
}

/// The orientation whose body +z is the axis of inclination `theta` in the
/// plane of azimuth `phi` (leaning towards −s, [`crate::geometry`]): a roll
/// by `roll` about the body axis, then a tilt by θ about s × ẑ = −k.
pub fn orientation_from_angles(theta_rad: f64, phi_rad: f64, roll_rad: f64) -> UnitQuaternion<f64> {
    let (s, _) = crate::geometry::plane_basis(phi_rad);
    UnitQuaternion::from_scaled_axis(crate::geometry::tilt_axis(&s) * theta_rad)
        * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), roll_rad)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mass() -> MassProperties {
        MassProperties { mass_kg: 0.07, inertia_transverse_kg_m2: 1e-4, inertia_axial_kg_m2: 1.2e-4 }
    }

    #[test]
    fn orientation_from_angles_points_the_axis() {
        let q = orientation_from_angles(0.3, 2.0, 0.7);
        let n = q * Vector3::z();
        let want = crate::geometry::Attitude::axis_from_theta_phi(0.3, 2.0);
        assert!((n - want).norm() < 1e-14);
    }

    #[test]
    fn angular_momentum_and_velocity_are_inverse() {
        let m = mass();
        let n = Vector3::new(0.3, -0.2, 0.9).normalize();
        let w = Vector3::new(1.0, 2.0, -3.0);
        let l = m.angular_momentum(&w, &n);
        assert!((m.angular_velocity(&l, &n) - w).norm() < 1e-12);
    }

    #[test]
    fn orientation_solves_eulers_equations() {
        // The exact solution must satisfy dq/dt = ½ ω q with ω = L/J_t + Ω_b n:
        // check by a central difference.
        let m = mass();
        let q0 = orientation_from_angles(0.4, 0.3, 0.1);
        let l = Vector3::new(2e-4, -1e-4, 3e-4);
        let t = 0.37;
        let h = 1e-5;
        let qp = propagate_orientation(&q0, &l, &m, t + h);
        let qm = propagate_orientation(&q0, &l, &m, t - h);
        let q = propagate_orientation(&q0, &l, &m, t);
        // Rotation from q(t−h) to q(t+h) is exp(2h·ω).
        let rel = qp * qm.inverse();
        let omega_fd = rel.scaled_axis() / (2.0 * h);
        let n = q * Vector3::z();
        let omega = m.angular_velocity(&l, &n);
        assert!((omega_fd - omega).norm() < 1e-7 * omega.norm(), "{omega_fd} vs {omega}");
        // And the axis from the quaternion equals the Rodrigues axis.
        let n_rod = precess_axis(&(q0 * Vector3::z()), &l, t / m.inertia_transverse_kg_m2);
        assert!((n - n_rod).norm() < 1e-14);
    }

    #[test]
    fn torque_free_axis_cones_about_l_and_returns_after_a_period() {
        let m = mass();
        let g = Gravity { g_m_s2: 9.80665, lateral_m_s2: [0.0, 0.0] };
        let q = orientation_from_angles(0.1, 0.0, 0.3);
        let l = Vector3::new(1e-5, 2e-5, 3e-5);
        let n0 = q * Vector3::z();
        let st = RigidState {
            t_s: 0.0,
            position_m: Vector3::zeros(),
            velocity_m_per_s: Vector3::zeros(),
            axis: n0,
            angular_momentum: l,
        };
        let s0 = BodyState { state: st, orientation: q };
        // n·L is conserved, and the quaternion's axis is the Rodrigues axis.
        let s = s0.advanced(&m, &g, 0.37);
        assert!((s.pose().axis().dot(&l) - n0.dot(&l)).abs() < 1e-18);
        assert!((s.pose().axis() - s.state.axis).norm() < 1e-14);
        // After one precession period the axis is back.
        let tp = 2.0 * std::f64::consts::PI * m.inertia_transverse_kg_m2 / l.norm();
        assert!((s0.advanced(&m, &g, tp).pose().axis() - n0).norm() < 1e-12);
    }
}
