//! The joint per-pulse error model: the covariance of the Cartesian
//! measurement vector of a pulse, and its cross-covariance with the previous
//! pulse of the same flight (the two share a ballistic segment).
//!
//! The measurement vector, in the lab (beam) frame and never rotated by a
//! measured φ, is [`JOINT_COLUMNS`]: the latent regressors' measurements
//! θx, θy, r_x, r_y and the lateral impulse coefficients c_m_x, c_m_y,
//! c_L_x, c_L_y (paper Eqs. (1), (2); signs of `docs/conventions.md`).
//! Ingest derives both blocks from the segment covariances; the joint
//! estimator in `fit` reads them ([`super::PulseTable::joint_cov`]). In the pulse table they are the columns
//! `cov__{a}__{b}` (a ≤ b in [`JOINT_COLUMNS`] order, diagonal included) and
//! `cov_prev__{a}__{b}` (every a, b: Cov(m_k[a], m_{k−1}[b])).
//!
//! **The frame sensitivity** [`JointCov::frame`]: how an error of the beam
//! frame the ingest measured in moves each entry of m. The frame unknowns
//! are [`FRAME_COLUMNS`]: the true beam axis, seen in the ingest's beam
//! frame, has the projected angles (a_x, a_y) (the convention of θx, θy:
//! its direction is ∝ (−tan a_x, −tan a_y, 1)) and crosses the frame's
//! z = 0 plane at (d_x, d_y). Measured against the true axis, m becomes
//! m + F·(a_x, a_y, d_x, d_y) to first order, F = `frame` (8×4): θ moves by
//! −a, r by z·a − d (z the height above the frame's origin), the impulse
//! vectors by the rotation (c_m_x += a_x·c_m_z, …); and where the beam is
//! the estimated vertical (no beam axis given), the same a is the error of
//! the vertical, so the segment fits' gravity moves with it and adds its
//! term to r and to the impulses. Columns `dframe__{m}__{f}`, m in
//! [`JOINT_COLUMNS`], f in [`FRAME_COLUMNS`].

/// Number of entries of the joint measurement vector.
pub const N_JOINT: usize = 8;

/// The joint measurement vector's columns, in order.
pub const JOINT_COLUMNS: [&str; N_JOINT] =
    ["theta_x_rad", "theta_y_rad", "r_x_m", "r_y_m", "c_m_x", "c_m_y", "c_L_x", "c_L_y"];

/// Prefix of a same-pulse covariance column.
pub const COV_PREFIX: &str = "cov__";
/// Prefix of a covariance column with the previous pulse.
pub const COV_PREV_PREFIX: &str = "cov_prev__";
/// Prefix of a frame-sensitivity column.
pub const FRAME_PREFIX: &str = "dframe__";

/// Number of frame unknowns.
pub const N_FRAME: usize = 4;

/// The frame unknowns (module doc): the beam axis' tilt (rad) and offset (m)
/// relative to the ingest's beam frame.
pub const FRAME_COLUMNS: [&str; N_FRAME] = ["a_x_rad", "a_y_rad", "d_x_m", "d_y_m"];

/// A joint covariance block, row-major in [`JOINT_COLUMNS`] order (SI units
/// of the two columns multiplied).
pub type JointBlock = [[f64; N_JOINT]; N_JOINT];

/// The joint covariance of one pulse's measurement vector.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointCov {
    /// Cov(m_k, m_k): symmetric.
    pub cov: JointBlock,
    /// Cov(m_k, m_{k−1}) with the previous pulse of the flight when it was
    /// kept (they share a segment); zeros otherwise.
    pub cov_prev: JointBlock,
    /// ∂m/∂(a_x, a_y, d_x, d_y), row-major in [`JOINT_COLUMNS`] ×
    /// [`FRAME_COLUMNS`] order (module doc).
    pub frame: FrameBlock,
}

/// The frame sensitivity of one pulse: `[m entry][frame unknown]`.
pub type FrameBlock = [[f64; N_FRAME]; N_JOINT];

/// The column name of the same-pulse covariance entry (a, b), a ≤ b.
pub fn cov_column(a: usize, b: usize) -> String {
    let (a, b) = if a <= b { (a, b) } else { (b, a) };
    format!("{COV_PREFIX}{}__{}", JOINT_COLUMNS[a], JOINT_COLUMNS[b])
}

/// The column name of the cross-covariance entry Cov(m_k[a], m_{k−1}[b]).
pub fn cov_prev_column(a: usize, b: usize) -> String {
    format!("{COV_PREV_PREFIX}{}__{}", JOINT_COLUMNS[a], JOINT_COLUMNS[b])
}

/// The prior of the frame unknowns (zero mean), as the ingest knows it.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct FrameCovariance {
    /// Cov(a_x, a_y), rad²: where the beam is the estimated vertical, the
    /// vertical estimate's covariance in the beam frame (zeros where gravity
    /// was given: the frame is then taken as exact); `None` where the beam
    /// axis was given, which carries no uncertainty.
    pub tilt_cov_rad2: Option<[[f64; 2]; 2]>,
    /// Cov(d_x, d_y), m²: `None` where nothing measured the beam's position
    /// (an assumed or a given axis).
    pub offset_cov_m2: Option<[[f64; 2]; 2]>,
}

/// The column name of the frame sensitivity ∂m[a]/∂frame[f].
pub fn frame_column(a: usize, f: usize) -> String {
    format!("{FRAME_PREFIX}{}__{}", JOINT_COLUMNS[a], FRAME_COLUMNS[f])
}

/// True for a joint-covariance or frame-sensitivity column name.
pub fn is_joint_column(name: &str) -> bool {
    covariance_pair(name).is_some() || frame_pair(name).is_some()
}

/// The measurement column and the frame unknown (a, f) of a frame-sensitivity
/// column `dframe__a__f`, if `name` is one.
pub fn frame_pair(name: &str) -> Option<(&str, &str)> {
    name.strip_prefix(FRAME_PREFIX)?
        .split_once("__")
        .filter(|(a, f)| JOINT_COLUMNS.contains(a) && FRAME_COLUMNS.contains(f))
}

/// The two measurement columns (a, b) of a joint-covariance column
/// `cov__a__b` or `cov_prev__a__b`, if `name` is one.
pub fn covariance_pair(name: &str) -> Option<(&str, &str)> {
    let rest = match name.strip_prefix(COV_PREV_PREFIX) {
        Some(rest) => rest,
        None => name.strip_prefix(COV_PREFIX)?,
    };
    rest.split_once("__").filter(|(a, b)| JOINT_COLUMNS.contains(a) && JOINT_COLUMNS.contains(b))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn column_names_are_recognised_and_ordered() {
        assert_eq!(cov_column(3, 0), "cov__theta_x_rad__r_y_m");
        assert_eq!(cov_prev_column(3, 0), "cov_prev__r_y_m__theta_x_rad");
        assert_eq!(frame_column(2, 3), "dframe__r_x_m__d_y_m");
        for a in 0..N_JOINT {
            for b in 0..N_JOINT {
                assert!(is_joint_column(&cov_column(a, b)));
                assert!(is_joint_column(&cov_prev_column(a, b)));
            }
            for f in 0..N_FRAME {
                assert!(is_joint_column(&frame_column(a, f)));
                let wrong = frame_column(a, f).replacen(FRAME_PREFIX, COV_PREFIX, 1);
                assert!(!is_joint_column(&wrong));
            }
        }
        assert!(!is_joint_column("cov__theta_rad__r_x_m"));
        assert!(!is_joint_column("cov_prev__r_x_m"));
        assert!(!is_joint_column("dframe__r_x_m__theta_x_rad"));
    }
}
