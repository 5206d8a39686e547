//! The least-squares summary of each ballistic segment with its full
//! covariance (`segments.parquet`), the data of the joint estimators.
//!
//! A segment fit ([`super::segment`]) regresses the six pose coordinates of
//! every frame — the centre of mass (3, m, gravity removed) and the rotation
//! vector (3, rad) — on the same design [1, τ]: a seemingly unrelated
//! regression with identical regressors, where least squares per coordinate
//! is the GLS estimate and the 12 estimates (values and rates) have the
//! covariance Σ ⊗ (XᵀX)⁻¹. Σ is the 6×6 residual covariance of the frame's
//! pose (CoM and rotation vector, with their cross terms: the triangulation
//! noise makes them correlate), pooled over the flight's good segments
//! (`IngestConfig::pool_variance`, else the segment's own), dof Σ(n − 2).
//!
//! The state at the segment's reference time t_ref (its mean frame time) is
//! written **in the beam frame** (the frame of every pulse quantity, see
//! [`crate::lab`]): the centre of mass x (m, from the beam frame's origin),
//! its velocity v, the body → beam rotation R(t_ref) as a rotation vector
//! (its covariance is that of a left perturbation, R = exp([ε]×)·R̂), and
//! Ω = L/J_t (rad/s). The motion is x(t) = x + v·τ + g·τ²/2 and
//! R(t) = exp([Ω·τ]×)·R(t_ref)·Rz(λ·τ) (λ the body spin relative to the
//! precession, `spin_rel_rad_s`). The fitted rate measures the total
//! angular velocity ω, and Ω has its transverse part and (J_a/J_t)·(ω·n)
//! along n ([`super::pulse`]), so the Ω rows are mapped by
//! M = I + (J_a/J_t − 1)·n·nᵀ.
//!
//! **Gravity response.** The fits remove g·τ²/2 with the campaign's gravity;
//! a change δg of it moves the fitted value and rate by
//! (δx, δv) = −½·(XᵀX)⁻¹·(Στ², Στ³)·δg: `gravity_response` holds those two
//! factors, which the frame sensitivity of the pulses needs
//! ([`super::joint`]).

use nalgebra::{Matrix2, Matrix3, Matrix6, Rotation3, SMatrix, Vector3};

use super::rigid::log_rotation;
use super::segment::SegmentFit;
use crate::lab::BeamFrame;
use crate::pose::Pose;
use crate::table::{ColumnData, Table};

/// Entries of a segment's state.
pub const N_STATE: usize = 12;

/// The state's columns in `segments.parquet`, in order.
pub const STATE_COLUMNS: [&str; N_STATE] = [
    "x_m",
    "y_m",
    "z_m",
    "v_x_m_s",
    "v_y_m_s",
    "v_z_m_s",
    "rot_x_rad",
    "rot_y_rad",
    "rot_z_rad",
    "omega_x_rad_s",
    "omega_y_rad_s",
    "omega_z_rad_s",
];

/// The 12×12 covariance of a segment's state.
pub type StateCov = SMatrix<f64, N_STATE, N_STATE>;

/// A segment's residual sums: the 6×6 scatter Σ e·eᵀ of the frames'
/// residuals (CoM, rotation vector, calibration frame), its dof n − 2, and
/// the gravity response (module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Residuals {
    pub scatter: Matrix6<f64>,
    pub dof: usize,
    /// (δx, δv) per unit δg: s² and s.
    pub gravity_response: [f64; 2],
}

/// The residuals of `fit` over its frames `poses` (the ones it was fitted to).
pub fn residuals(fit: &SegmentFit, poses: &[Pose]) -> Residuals {
    let inv = fit.rotation_ref.inverse();
    let mut scatter = Matrix6::zeros();
    let (mut s2, mut s3) = (0.0, 0.0);
    for p in poses {
        let tau = p.t_s - fit.t_ref_s;
        s2 += tau * tau;
        s3 += tau * tau * tau;
        let derot = Rotation3::from_axis_angle(&Vector3::z_axis(), -fit.spin_rel_rad_per_s * tau);
        let rho = log_rotation(&(p.rotation * derot * inv));
        let mut e = nalgebra::Vector6::zeros();
        for j in 0..3 {
            e[j] = p.com_m[j] - 0.5 * fit.gravity_m_s2[j] * tau * tau - fit.com[j].at(tau);
            e[3 + j] = rho[j] - fit.att[j].at(tau);
        }
        scatter += e * e.transpose();
    }
    let c = fit.com[0].cov_unscaled;
    let shift = -0.5 * (c * nalgebra::Vector2::new(s2, s3));
    Residuals { scatter, dof: fit.n_frames.saturating_sub(2), gravity_response: [shift[0], shift[1]] }
}

/// The pooled residual covariance Σ scatter / Σ dof; NaN without dof.
pub fn pooled<'a>(parts: impl Iterator<Item = &'a Residuals>) -> Matrix6<f64> {
    let (mut s, mut dof) = (Matrix6::zeros(), 0usize);
    for r in parts {
        s += r.scatter;
        dof += r.dof;
    }
    if dof == 0 { Matrix6::from_element(f64::NAN) } else { s / dof as f64 }
}

/// One segment's least-squares summary, in the beam frame (module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentSummary {
    pub flight: u32,
    /// Between pulses `segment` and `segment + 1` of the flight (0: before
    /// the first pulse; pulses are numbered from 1 as in the pulse table).
    pub segment: u32,
    pub t_ref_s: f64,
    pub t_first_s: f64,
    pub t_last_s: f64,
    pub n_frames: usize,
    /// Within the flight's quality limit (its pulses may be kept).
    pub good: bool,
    /// The state at t_ref, [`STATE_COLUMNS`] order.
    pub state: [f64; N_STATE],
    /// The body → beam rotation at t_ref.
    pub rotation: Rotation3<f64>,
    pub spin_rel_rad_per_s: f64,
    /// The residual covariance Σ used (beam frame; CoM m², rotation rad²).
    pub residual_cov: Matrix6<f64>,
    /// Its degrees of freedom (pooled or the segment's own).
    pub residual_dof: usize,
    /// (XᵀX)⁻¹ of the design [1, τ].
    pub design_cov: Matrix2<f64>,
    /// M of the Ω rows (beam frame).
    pub spin_map: Matrix3<f64>,
    /// The gravity the fit removed, beam frame, m/s².
    pub gravity_m_s2: [f64; 3],
    /// (δx, δv) per unit gravity change (module doc), s², s.
    pub gravity_response: [f64; 2],
    pub rms_m: f64,
    pub rms_rad: f64,
}

impl SegmentSummary {
    /// The summary of `fit` (its residuals `res`), with the residual
    /// covariance `sigma` (calibration frame) of `dof` degrees of freedom,
    /// in `frame`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        flight: u32,
        segment: u32,
        fit: &SegmentFit,
        res: &Residuals,
        (sigma, dof): (&Matrix6<f64>, usize),
        good: bool,
        frame: &BeamFrame,
        inertia_ratio: f64,
    ) -> Self {
        let f = *frame.rotation.matrix();
        let x = frame.point(&fit.position(fit.t_ref_s));
        let v = frame.vector(&fit.velocity(fit.t_ref_s));
        let rot_cal = Rotation3::from_scaled_axis(Vector3::from_fn(|j, _| fit.att[j].value)) * fit.rotation_ref;
        let rotation = frame.rotation * rot_cal;
        let rho = log_rotation(&rotation);
        let w = frame.vector(&fit.omega_rad_per_s);
        let n = rotation * Vector3::z();
        let spin_map = Matrix3::identity() + (inertia_ratio - 1.0) * n * n.transpose();
        let mut big = Matrix6::zeros();
        big.fixed_view_mut::<3, 3>(0, 0).copy_from(&f);
        big.fixed_view_mut::<3, 3>(3, 3).copy_from(&f);
        let g = frame.vector(&fit.gravity_m_s2);
        let mut state = [0.0; N_STATE];
        for j in 0..3 {
            state[j] = x[j];
            state[3 + j] = v[j];
            state[6 + j] = rho[j];
            state[9 + j] = w[j];
        }
        SegmentSummary {
            flight,
            segment,
            t_ref_s: fit.t_ref_s,
            t_first_s: fit.t_first_s,
            t_last_s: fit.t_last_s,
            n_frames: fit.n_frames,
            good,
            state,
            rotation,
            spin_rel_rad_per_s: fit.spin_rel_rad_per_s,
            residual_cov: big * sigma * big.transpose(),
            residual_dof: dof,
            design_cov: fit.com[0].cov_unscaled,
            spin_map,
            gravity_m_s2: g.into(),
            gravity_response: res.gravity_response,
            rms_m: fit.rms_m,
            rms_rad: fit.rms_rad,
        }
    }

    /// The 12×12 covariance of [`Self::state`]: Σ ⊗ (XᵀX)⁻¹, the Ω rows and
    /// columns mapped by M (module doc).
    pub fn cov(&self) -> StateCov {
        // State index → (pose coordinate 0..6, value 0 / rate 1).
        let coord = |p: usize| match p {
            0..3 => (p, 0),
            3..6 => (p - 3, 1),
            6..9 => (p - 3, 0),
            _ => (p - 6, 1),
        };
        let mut c = StateCov::from_fn(|p, q| {
            let ((i, a), (j, b)) = (coord(p), coord(q));
            self.residual_cov[(i, j)] * self.design_cov[(a, b)]
        });
        let mut t = StateCov::identity();
        t.fixed_view_mut::<3, 3>(9, 9).copy_from(&self.spin_map);
        c = t * c * t.transpose();
        0.5 * (c + c.transpose())
    }

    /// Centre of mass, velocity, rotation and Ω of the state.
    pub fn parts(&self) -> [Vector3<f64>; 4] {
        std::array::from_fn(|b| Vector3::from_fn(|j, _| self.state[3 * b + j]))
    }
}

/// The column of the state covariance entry (a, b), a ≤ b in [`STATE_COLUMNS`] order.
pub fn state_cov_column(a: usize, b: usize) -> String {
    let (a, b) = if a <= b { (a, b) } else { (b, a) };
    format!("cov__{}__{}", STATE_COLUMNS[a], STATE_COLUMNS[b])
}

fn push(t: &mut Table, name: &str, data: ColumnData) {
    // Every column is built from the same slice of records: equal lengths and
    // distinct names hold by construction.
    t.push(name, data).expect("segment table columns are built with equal lengths and distinct names");
}

/// The segment table (`segments.parquet`, `docs/formats.md`): `flight,
/// segment, t_ref_s, t_first_s, t_last_s, n_frames, good`, the state
/// ([`STATE_COLUMNS`]), `spin_rel_rad_s`, the gravity `g_x_m_s2, g_y_m_s2,
/// g_z_m_s2`, `gravity_response_value_s2, gravity_response_rate_s`,
/// `residual_dof`, `rms_m, rms_rad`, then the covariance `cov__{a}__{b}`
/// (a ≤ b).
pub fn segment_table(segments: &[SegmentSummary]) -> Table {
    let mut t = Table::new();
    let col = |f: &dyn Fn(&SegmentSummary) -> f64| ColumnData::F64(segments.iter().map(f).collect());
    let int = |f: fn(&SegmentSummary) -> i64| ColumnData::I64(segments.iter().map(f).collect());
    push(&mut t, "flight", int(|s| i64::from(s.flight)));
    push(&mut t, "segment", int(|s| i64::from(s.segment)));
    push(&mut t, "t_ref_s", col(&|s| s.t_ref_s));
    push(&mut t, "t_first_s", col(&|s| s.t_first_s));
    push(&mut t, "t_last_s", col(&|s| s.t_last_s));
    push(&mut t, "n_frames", int(|s| s.n_frames as i64));
    push(&mut t, "good", int(|s| i64::from(s.good)));
    for (j, name) in STATE_COLUMNS.iter().enumerate() {
        push(&mut t, name, col(&|s| s.state[j]));
    }
    push(&mut t, "spin_rel_rad_s", col(&|s| s.spin_rel_rad_per_s));
    for (j, name) in ["g_x_m_s2", "g_y_m_s2", "g_z_m_s2"].iter().enumerate() {
        push(&mut t, name, col(&|s| s.gravity_m_s2[j]));
    }
    push(&mut t, "gravity_response_value_s2", col(&|s| s.gravity_response[0]));
    push(&mut t, "gravity_response_rate_s", col(&|s| s.gravity_response[1]));
    push(&mut t, "residual_dof", int(|s| s.residual_dof as i64));
    push(&mut t, "rms_m", col(&|s| s.rms_m));
    push(&mut t, "rms_rad", col(&|s| s.rms_rad));
    let covs: Vec<StateCov> = segments.iter().map(SegmentSummary::cov).collect();
    for a in 0..N_STATE {
        for b in a..N_STATE {
            push(&mut t, &state_cov_column(a, b), ColumnData::F64(covs.iter().map(|c| c[(a, b)]).collect()));
        }
    }
    t
}

/// The summaries of one flight's segment fits (`fits[i]` of the frames
/// `poses[ranges[i]]`; `None` where there is no fit): the residual
/// covariance pooled over the fits `good` accepts (`pool`), else each
/// fit's own.
#[allow(clippy::too_many_arguments)]
pub fn summarise(
    flight: u32,
    poses: &[Pose],
    ranges: &[std::ops::Range<usize>],
    fits: &[Option<SegmentFit>],
    good: impl Fn(&SegmentFit) -> bool,
    pool: bool,
    frame: &BeamFrame,
    inertia_ratio: f64,
) -> Vec<Option<SegmentSummary>> {
    let res: Vec<Option<Residuals>> =
        fits.iter().zip(ranges).map(|(f, r)| f.as_ref().map(|f| residuals(f, &poses[r.clone()]))).collect();
    let kept = || fits.iter().zip(&res).filter_map(|(f, r)| f.as_ref().filter(|f| good(f)).and(r.as_ref()));
    let (sigma_pool, dof_pool) = (pooled(kept()), kept().map(|r| r.dof).sum::<usize>());
    fits.iter()
        .zip(&res)
        .enumerate()
        .map(|(i, (f, r))| {
            let (f, r) = (f.as_ref()?, r.as_ref()?);
            let own = pooled(std::iter::once(r));
            let sigma = if pool { (&sigma_pool, dof_pool) } else { (&own, r.dof) };
            Some(SegmentSummary::new(flight, i as u32, f, r, sigma, good(f), frame, inertia_ratio))
        })
        .collect()
}
