//! The joint error model of a pulse's Cartesian measurement vector
//! m = (θx, θy, r_x, r_y, c_m_x, c_m_y, c_L_x, c_L_y) ([`crate::pulses::joint`]),
//! derived from the segment summaries ([`super::segments`]).
//!
//! Pulse k's m is a function of its two segments' states: the before
//! segment b (the geometry at the pulse time t and −v_b, −Ω_b in the
//! impulses) and the after segment a (+v_a, +Ω_a), in the beam frame:
//!
//! * r = (x_b + v_b·τ + g·τ²/2)_⊥, τ = t − t_ref,b;
//! * n = exp([δa + Ω_b·τ]×)·R_b·ẑ, the fit's own model (δa the fitted
//!   rotation offset, 0 at the estimate), θx = atan2(−n_x, n_z),
//!   θy = atan2(−n_y, n_z);
//! * c_m = m·(v_a − v_b + g·(t_ref,b − t_ref,a))_⊥/E (Eq. (1)),
//!   c_L_x = −ΔL_y/E, c_L_y = ΔL_x/E, ΔL = J_t·(Ω_a − Ω_b) (Eq. (2)).
//!
//! Linearised, m_k = A_k·s_b + B_k·s_a + c_k·δt with the Jacobians of
//! [`jacobians`]; the segments are independent, so
//! Cov(m_k) = A·S_b·Aᵀ + B·S_a·Bᵀ + c·cᵀ·σ_t², and the segment between
//! pulses k−1 and k (after for k−1, before for k) gives the lag-1 block
//! Cov(m_k, m_{k−1}) = A_k·S_k·B_{k−1}ᵀ. Over a flight these blocks are
//! those of G·diag(S)·Gᵀ + diag(c·cᵀ·σ_t²), positive definite by
//! construction. The pulse-time error (repetition-rate mode, a common phase)
//! is carried in each pulse's own block only.
//!
//! The frame sensitivity ([`frame_sensitivity`], the definitions of
//! [`crate::pulses::joint`]): a beam frame turned by the projected angles
//! a and shifted by d moves n by δn = (a_x·n_z, a_y·n_z, −a_x·n_x − a_y·n_y),
//! r by z·a − d and every vector v by (a_x·v_z, a_y·v_z); where the beam is
//! the estimated vertical, gravity turns with it, δg = |g|·(a_x, a_y, 0),
//! and the segment fits move by their gravity response.

use nalgebra::{Matrix3, Rotation3, SMatrix, SVector, Vector3};

use super::segments::{N_STATE, SegmentSummary};
use crate::pulses::{FrameBlock, JointBlock, JointCov, N_FRAME, N_JOINT};

/// ∂m/∂(segment state), 8×12.
pub type StateJacobian = SMatrix<f64, N_JOINT, N_STATE>;
/// A measurement vector (or its derivative in the pulse time).
pub type MeasVector = SVector<f64, N_JOINT>;

/// What a pulse's model needs beside its two segments.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PulseInputs {
    pub t_s: f64,
    pub energy_j: f64,
    pub mass_kg: f64,
    pub inertia_transverse_kg_m2: f64,
}

/// The left Jacobian of SO(3) at the rotation vector ρ:
/// exp([ρ + δ]×) ≈ exp([J_l(ρ)·δ]×)·exp([ρ]×).
pub fn left_jacobian(rho: &Vector3<f64>) -> Matrix3<f64> {
    let th = rho.norm();
    let k = rho.cross_matrix();
    if th < 1e-6 {
        return Matrix3::identity() + 0.5 * k + k * k / 6.0;
    }
    Matrix3::identity() + (1.0 - th.cos()) / (th * th) * k + (th - th.sin()) / (th * th * th) * k * k
}

/// ∂θx/∂n and ∂θy/∂n.
fn angle_gradients(n: &Vector3<f64>) -> [Vector3<f64>; 2] {
    let dx = n.x * n.x + n.z * n.z;
    let dy = n.y * n.y + n.z * n.z;
    [Vector3::new(-n.z, 0.0, n.x) / dx, Vector3::new(0.0, -n.z, n.y) / dy]
}

/// The axis at the pulse time under the before segment's model, with the
/// rotation offset `da` and rate change `dw` (zero: the estimate).
fn axis(b: &SegmentSummary, t_s: f64, da: &Vector3<f64>, dw: &Vector3<f64>) -> Vector3<f64> {
    let tau = t_s - b.t_ref_s;
    let w = b.parts()[3] + dw;
    Rotation3::from_scaled_axis(da + w * tau) * b.rotation * Vector3::z()
}

/// m as a function of the two segments' state changes `db`, `da` (the
/// segment states plus these; rotation entries as the fit's rotation offset)
/// and a pulse-time change `dt`: the model the Jacobians linearise.
pub fn measure(
    b: &SegmentSummary,
    a: &SegmentSummary,
    p: &PulseInputs,
    db: &SVector<f64, N_STATE>,
    da: &SVector<f64, N_STATE>,
    dt: f64,
) -> MeasVector {
    let part = |d: &SVector<f64, N_STATE>, i: usize| Vector3::new(d[3 * i], d[3 * i + 1], d[3 * i + 2]);
    let [xb, vb, _, wb] = b.parts();
    let [_, va, _, wa] = a.parts();
    let g = Vector3::from(b.gravity_m_s2);
    let t = p.t_s + dt;
    let tau = t - b.t_ref_s;
    let vb = vb + part(db, 1);
    let pos = xb + part(db, 0) + vb * tau + 0.5 * g * tau * tau;
    let n = axis(b, t, &part(db, 2), &part(db, 3));
    let dv = (va + part(da, 1)) - vb + g * (b.t_ref_s - a.t_ref_s);
    let dl = ((wa + part(da, 3)) - (wb + part(db, 3))) * p.inertia_transverse_kg_m2;
    let e = p.energy_j;
    MeasVector::from_column_slice(&[
        (-n.x).atan2(n.z),
        (-n.y).atan2(n.z),
        pos.x,
        pos.y,
        p.mass_kg * dv.x / e,
        p.mass_kg * dv.y / e,
        -dl.y / e,
        dl.x / e,
    ])
}

/// The impulse rows' Jacobian in the after segment (B; the before segment
/// enters the impulses with the opposite sign).
pub fn after_jacobian(p: &PulseInputs) -> StateJacobian {
    let (cm, cl) = (p.mass_kg / p.energy_j, p.inertia_transverse_kg_m2 / p.energy_j);
    let mut j = StateJacobian::zeros();
    j[(4, 3)] = cm;
    j[(5, 4)] = cm;
    j[(6, 10)] = -cl;
    j[(7, 9)] = cl;
    j
}

/// (A, B, c): ∂m/∂s_b, ∂m/∂s_a and ∂m/∂t at the estimate (module doc).
pub fn jacobians(b: &SegmentSummary, p: &PulseInputs) -> (StateJacobian, StateJacobian, MeasVector) {
    let tau = p.t_s - b.t_ref_s;
    let [_, vb, _, wb] = b.parts();
    let g = Vector3::from(b.gravity_m_s2);
    let n = axis(b, p.t_s, &Vector3::zeros(), &Vector3::zeros());
    let jl = left_jacobian(&(wb * tau));
    let bj = after_jacobian(p);
    let mut aj = -bj;
    let mut c = MeasVector::zeros();
    for (row, grad) in angle_gradients(&n).iter().enumerate() {
        // δθ = gradᵀ·(ε × n) = (n × grad)ᵀ·ε, ε = J_l·(δa + τ·δΩ + Ω·δt).
        let h = (n.cross(grad)).transpose() * jl;
        for j in 0..3 {
            aj[(row, 6 + j)] = h[j];
            aj[(row, 9 + j)] = tau * h[j];
        }
        c[row] = (h * wb)[0];
    }
    let v_t = vb + g * tau;
    for j in 0..2 {
        aj[(2 + j, j)] = 1.0;
        aj[(2 + j, 3 + j)] = tau;
        c[2 + j] = v_t[j];
    }
    (aj, bj, c)
}

fn block(m: &SMatrix<f64, N_JOINT, N_JOINT>) -> JointBlock {
    std::array::from_fn(|i| std::array::from_fn(|j| m[(i, j)]))
}

/// ∂m/∂(a_x, a_y, d_x, d_y) (module doc; [`crate::pulses::joint`]).
/// `gravity_coupled`: the beam is the estimated vertical, so gravity turns
/// with the frame.
pub fn frame_sensitivity(b: &SegmentSummary, a: &SegmentSummary, p: &PulseInputs, gravity_coupled: bool) -> FrameBlock {
    let mut out = [[0.0; N_FRAME]; N_JOINT];
    let ([xb, vb, _, wb], [_, va, _, wa]) = (b.parts(), a.parts());
    let gvec = Vector3::from(b.gravity_m_s2);
    let n = axis(b, p.t_s, &Vector3::zeros(), &Vector3::zeros());
    let dn = [Vector3::new(n.z, 0.0, -n.x), Vector3::new(0.0, n.z, -n.y)];
    for (row, grad) in angle_gradients(&n).iter().enumerate() {
        for (col, d) in dn.iter().enumerate() {
            out[row][col] = grad.dot(d);
        }
    }
    let e = p.energy_j;
    let (tau_b, tau_a) = (p.t_s - b.t_ref_s, p.t_s - a.t_ref_s);
    // Height at the pulse, Δp_z and ΔL_z in the beam frame.
    let z_m = xb.z + vb.z * tau_b + 0.5 * gvec.z * tau_b * tau_b;
    let dp_z = p.mass_kg * (va.z - vb.z + gvec.z * (b.t_ref_s - a.t_ref_s));
    let dl_z = p.inertia_transverse_kg_m2 * (wa.z - wb.z);
    let g = gvec.norm();
    let (gx, gv) = if gravity_coupled {
        let pos = |s: &SegmentSummary, tau: f64| s.gravity_response[0] + s.gravity_response[1] * tau + 0.5 * tau * tau;
        let vel = |s: &SegmentSummary, tau: f64| s.gravity_response[1] + tau;
        (g * pos(b, tau_b), g * p.mass_kg * (vel(a, tau_a) - vel(b, tau_b)) / e)
    } else {
        (0.0, 0.0)
    };
    for j in 0..2 {
        out[2 + j][j] = z_m + gx;
        out[2 + j][2 + j] = -1.0;
        out[4 + j][j] = dp_z / e + gv;
    }
    out[6][1] = -dl_z / e;
    out[7][0] = dl_z / e;
    out
}

/// The joint covariance of pulse k (before segment `b`, after `a`, pulse-time
/// variance `var_t_s2`), with the lag-1 block when the previous pulse of
/// the flight was kept (its energy `prev_energy_j`: `b` is its after
/// segment), and the frame sensitivity ([`frame_sensitivity`]).
pub fn joint_cov(
    b: &SegmentSummary,
    a: &SegmentSummary,
    p: &PulseInputs,
    var_t_s2: f64,
    prev_energy_j: Option<f64>,
    gravity_coupled: bool,
) -> JointCov {
    let (aj, bj, c) = jacobians(b, p);
    let sb = b.cov();
    let cov = aj * sb * aj.transpose() + bj * a.cov() * bj.transpose() + c * c.transpose() * var_t_s2;
    let cov_prev = match prev_energy_j {
        Some(e) => aj * sb * after_jacobian(&PulseInputs { energy_j: e, ..*p }).transpose(),
        None => SMatrix::zeros(),
    };
    JointCov {
        cov: block(&(0.5 * (cov + cov.transpose()))),
        cov_prev: block(&cov_prev),
        frame: frame_sensitivity(b, a, p, gravity_coupled),
    }
}

#[cfg(test)]
#[path = "joint_tests.rs"]
mod tests;
