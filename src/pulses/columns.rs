//! Column names of the pulse table, with units in their suffixes.
//!
//! Geometry ([`GEOMETRY_COLUMNS`]: θ, φ in rad, the plane-of-inclination
//! offsets r_s, r_k and the x/y projections θx, θy, r_x, r_y), the nine
//! coupling coefficients ([`COEFFICIENT_COLUMNS`], c_m in N·s/J, c_L in
//! N·m·s/J, signs of `docs/conventions.md`), optional 1σ errors
//! `<name>_err` ([`ERR_SUFFIX`]), each coefficient's error correlation with
//! the previous pulse of the flight `<coefficient>_corr_prev`
//! ([`CORR_PREV_SUFFIX`]), and bookkeeping ([`OPTIONAL_COLUMNS`]).

use std::fmt;

/// One of the nine per-pulse coupling coefficients (paper Eqs. (1), (2),
/// (17)): c_m = Δp/E_L along x, y, z and the plane directions s, k, and
/// c_L = ΔL/E_L raising the angle about x, y, s, k.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Field {
    CmX,
    CmY,
    CmZ,
    CmS,
    CmK,
    ClX,
    ClY,
    ClS,
    ClK,
}

impl Field {
    /// All nine, in column order ([`COEFFICIENT_COLUMNS`]).
    pub const ALL: [Field; 9] =
        [Field::CmX, Field::CmY, Field::CmZ, Field::CmS, Field::CmK, Field::ClX, Field::ClY, Field::ClS, Field::ClK];

    /// The column name, e.g. `c_m_s`.
    pub const fn column(self) -> &'static str {
        match self {
            Field::CmX => "c_m_x",
            Field::CmY => "c_m_y",
            Field::CmZ => "c_m_z",
            Field::CmS => "c_m_s",
            Field::CmK => "c_m_k",
            Field::ClX => "c_L_x",
            Field::ClY => "c_L_y",
            Field::ClS => "c_L_s",
            Field::ClK => "c_L_k",
        }
    }

    /// Position in [`Field::ALL`] (and in `corr_prev` arrays).
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The field of a column name, if it is one of the nine.
    pub fn from_column(name: &str) -> Option<Field> {
        Field::ALL.into_iter().find(|f| f.column() == name)
    }

    /// True for the angular-impulse coefficients c_L_*.
    pub const fn is_angular(self) -> bool {
        matches!(self, Field::ClX | Field::ClY | Field::ClS | Field::ClK)
    }
}

impl fmt::Display for Field {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.column())
    }
}

/// One of the eight geometry columns of a pulse (the pose at the pulse).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum GeometryColumn {
    Theta,
    Phi,
    RS,
    RK,
    ThetaX,
    ThetaY,
    RX,
    RY,
}

impl GeometryColumn {
    /// All eight, in column order ([`GEOMETRY_COLUMNS`]).
    pub const ALL: [GeometryColumn; 8] = [
        GeometryColumn::Theta,
        GeometryColumn::Phi,
        GeometryColumn::RS,
        GeometryColumn::RK,
        GeometryColumn::ThetaX,
        GeometryColumn::ThetaY,
        GeometryColumn::RX,
        GeometryColumn::RY,
    ];

    /// The column name, e.g. `r_s_m`.
    pub const fn column(self) -> &'static str {
        match self {
            GeometryColumn::Theta => "theta_rad",
            GeometryColumn::Phi => "phi_rad",
            GeometryColumn::RS => "r_s_m",
            GeometryColumn::RK => "r_k_m",
            GeometryColumn::ThetaX => "theta_x_rad",
            GeometryColumn::ThetaY => "theta_y_rad",
            GeometryColumn::RX => "r_x_m",
            GeometryColumn::RY => "r_y_m",
        }
    }

    /// The geometry column of a name, if it is one of the eight.
    pub fn from_column(name: &str) -> Option<GeometryColumn> {
        GeometryColumn::ALL.into_iter().find(|g| g.column() == name)
    }
}

/// Pose columns: θ, φ (rad), plane-of-inclination offsets, x/y projections.
pub const GEOMETRY_COLUMNS: [&str; 8] = {
    let mut out = [""; 8];
    let mut i = 0;
    while i < 8 {
        out[i] = GeometryColumn::ALL[i].column();
        i += 1;
    }
    out
};
/// Coupling coefficients: c_m in N·s/J, c_L in N·m·s/J (docs/conventions.md).
pub const COEFFICIENT_COLUMNS: [&str; 9] = {
    let mut out = [""; 9];
    let mut i = 0;
    while i < 9 {
        out[i] = Field::ALL[i].column();
        i += 1;
    }
    out
};
/// The columns that ingest writes with a `_err` column, in order: the
/// geometry, then the coefficients.
pub const MEASURED_COLUMNS: [&str; 17] = {
    let mut out = [""; 17];
    let mut i = 0;
    while i < 8 {
        out[i] = GEOMETRY_COLUMNS[i];
        i += 1;
    }
    while i < 17 {
        out[i] = COEFFICIENT_COLUMNS[i - 8];
        i += 1;
    }
    out
};
/// Impulse columns, Δp in N·s and ΔL about the centre of mass in N·m·s.
pub const IMPULSE_COLUMNS: [&str; 6] = ["dp_x_Ns", "dp_y_Ns", "dp_z_Ns", "dL_x_Nms", "dL_y_Nms", "dL_z_Nms"];
/// Centre-of-mass position at the pulse time, m.
pub const POSITION_COLUMNS: [&str; 3] = ["x_m", "y_m", "z_m"];
/// Quality columns of the two segment fits around a pulse.
pub const QUALITY_COLUMNS: [&str; 6] =
    ["n_frames_before", "n_frames_after", "rms_before_m", "rms_after_m", "rms_before_rad", "rms_after_rad"];
/// Optional bookkeeping columns.
pub const OPTIONAL_COLUMNS: [&str; 4] = ["flight", "pulse", "t_s", "energy_J"];
/// Suffix of an uncertainty column.
pub const ERR_SUFFIX: &str = "_err";
/// Suffix of a coefficient's error correlation with the previous pulse of
/// the same flight (the row with `pulse` − 1); 0 where there is none.
pub const CORR_PREV_SUFFIX: &str = "_corr_prev";

/// True for the names the fit reads (geometry, coefficients, their `_err`
/// and `_corr_prev` columns, the optional columns and the joint covariance
/// columns of [`super::joint`]).
pub fn is_known_column(name: &str) -> bool {
    let base = name.strip_suffix(ERR_SUFFIX).or_else(|| name.strip_suffix(CORR_PREV_SUFFIX)).unwrap_or(name);
    GEOMETRY_COLUMNS.contains(&name)
        || COEFFICIENT_COLUMNS.contains(&name)
        || COEFFICIENT_COLUMNS.contains(&base)
        || (name.ends_with(ERR_SUFFIX) && GEOMETRY_COLUMNS.contains(&base))
        || OPTIONAL_COLUMNS.contains(&name)
        || super::joint::is_joint_column(name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_keep_their_order() {
        assert_eq!(
            COEFFICIENT_COLUMNS,
            ["c_m_x", "c_m_y", "c_m_z", "c_m_s", "c_m_k", "c_L_x", "c_L_y", "c_L_s", "c_L_k"]
        );
        assert_eq!(
            GEOMETRY_COLUMNS,
            ["theta_rad", "phi_rad", "r_s_m", "r_k_m", "theta_x_rad", "theta_y_rad", "r_x_m", "r_y_m"]
        );
        assert_eq!(MEASURED_COLUMNS[..8], GEOMETRY_COLUMNS);
        assert_eq!(MEASURED_COLUMNS[8..], COEFFICIENT_COLUMNS);
        for (i, f) in Field::ALL.into_iter().enumerate() {
            assert_eq!(f.index(), i);
            assert_eq!(Field::from_column(f.column()), Some(f));
            assert_eq!(f.is_angular(), f.column().starts_with("c_L"));
        }
        for g in GeometryColumn::ALL {
            assert_eq!(GeometryColumn::from_column(g.column()), Some(g));
        }
        assert_eq!(Field::from_column("c_q"), None);
        assert!(is_known_column("c_L_s_err") && is_known_column("r_x_m") && !is_known_column("c_q"));
        assert!(is_known_column("c_m_s_corr_prev") && !is_known_column("theta_rad_corr_prev"));
    }
}
