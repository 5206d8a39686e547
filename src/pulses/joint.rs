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

/// Number of entries of the joint measurement vector.
pub const N_JOINT: usize = 8;

/// The joint measurement vector's columns, in order.
pub const JOINT_COLUMNS: [&str; N_JOINT] =
    ["theta_x_rad", "theta_y_rad", "r_x_m", "r_y_m", "c_m_x", "c_m_y", "c_L_x", "c_L_y"];

/// Prefix of a same-pulse covariance column.
pub const COV_PREFIX: &str = "cov__";
/// Prefix of a covariance column with the previous pulse.
pub const COV_PREV_PREFIX: &str = "cov_prev__";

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
}

/// The column name of the same-pulse covariance entry (a, b), a ≤ b.
pub fn cov_column(a: usize, b: usize) -> String {
    let (a, b) = if a <= b { (a, b) } else { (b, a) };
    format!("{COV_PREFIX}{}__{}", JOINT_COLUMNS[a], JOINT_COLUMNS[b])
}

/// The column name of the cross-covariance entry Cov(m_k[a], m_{k−1}[b]).
pub fn cov_prev_column(a: usize, b: usize) -> String {
    format!("{COV_PREV_PREFIX}{}__{}", JOINT_COLUMNS[a], JOINT_COLUMNS[b])
}

/// True for a joint-covariance column name.
pub fn is_joint_column(name: &str) -> bool {
    covariance_pair(name).is_some()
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
        for a in 0..N_JOINT {
            for b in 0..N_JOINT {
                assert!(is_joint_column(&cov_column(a, b)));
                assert!(is_joint_column(&cov_prev_column(a, b)));
            }
        }
        assert!(!is_joint_column("cov__theta_rad__r_x_m"));
        assert!(!is_joint_column("cov_prev__r_x_m"));
    }
}
