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

/// The unit of a coupling coefficient c_m (N·s/J).
pub const UNIT_C_M: &str = "N s/J";
/// The unit of a coupling coefficient c_L (N·m·s/J).
pub const UNIT_C_L: &str = "N m s/J";
/// The unit of a dimensionless quantity: counts, indices, correlations.
pub const UNIT_ONE: &str = "1";

/// The SI unit of a base column (no `_err`/`_corr_prev` suffix, no joint
/// covariance), as written in the pulse table's Parquet field metadata
/// (`unit`): `rad`, `m`, `s`, `J`, `N s`, `N m s`, `N s/J`, `N m s/J`, or
/// `1` for counts and indices.
fn base_unit(name: &str) -> Option<&'static str> {
    if let Some(f) = Field::from_column(name) {
        return Some(if f.is_angular() { UNIT_C_L } else { UNIT_C_M });
    }
    match name {
        "flight" | "pulse" | "n_frames_before" | "n_frames_after" => Some(UNIT_ONE),
        "t_s" => Some("s"),
        "energy_J" => Some("J"),
        "rms_before_m" | "rms_after_m" => Some("m"),
        "rms_before_rad" | "rms_after_rad" => Some("rad"),
        _ if IMPULSE_COLUMNS.contains(&name) => Some(if name.ends_with("_Nms") { "N m s" } else { "N s" }),
        _ if POSITION_COLUMNS.contains(&name) => Some("m"),
        _ => GeometryColumn::from_column(name).map(|g| match g {
            GeometryColumn::Theta | GeometryColumn::Phi | GeometryColumn::ThetaX | GeometryColumn::ThetaY => "rad",
            GeometryColumn::RS | GeometryColumn::RK | GeometryColumn::RX | GeometryColumn::RY => "m",
        }),
    }
}

/// The SI unit of a pulse-table column: that of its base column for a
/// `_err` column, `1` for a `_corr_prev` correlation, the product of the two
/// columns' units for a joint covariance `cov__a__b` (e.g. `rad m`,
/// `(N s/J)^2`), the unit of m[a] per unit of the frame unknown for a frame
/// sensitivity `dframe__a__f` (e.g. `(N s/J)/rad`, `1`); `None` for a column the pulse table does not define.
pub fn unit(name: &str) -> Option<String> {
    if let Some((a, b)) = super::joint::covariance_pair(name) {
        let (ua, ub) = (base_unit(a)?, base_unit(b)?);
        let wrap = |u: &str| if u.contains(' ') { format!("({u})") } else { u.to_string() };
        return Some(if ua == ub { format!("{}^2", wrap(ua)) } else { format!("{} {}", wrap(ua), wrap(ub)) });
    }
    if let Some((a, f)) = super::joint::frame_pair(name) {
        let ua = base_unit(a)?;
        let uf = if f.ends_with("_rad") { "rad" } else { "m" };
        let wrap = |u: &str| if u.contains(' ') { format!("({u})") } else { u.to_string() };
        return Some(if ua == uf { UNIT_ONE.to_string() } else { format!("{}/{uf}", wrap(ua)) });
    }
    if let Some(base) = name.strip_suffix(CORR_PREV_SUFFIX) {
        return Field::from_column(base).map(|_| UNIT_ONE.to_string());
    }
    let base = name.strip_suffix(ERR_SUFFIX).unwrap_or(name);
    base_unit(base).map(str::to_string)
}

/// True for the names the fit reads (geometry, coefficients, their `_err`
/// and `_corr_prev` columns, the optional columns, the altitude `z_m` (the
/// frame sensitivity of the joint fit) and the joint covariance columns of
/// [`super::joint`]).
pub fn is_known_column(name: &str) -> bool {
    let base = name.strip_suffix(ERR_SUFFIX).or_else(|| name.strip_suffix(CORR_PREV_SUFFIX)).unwrap_or(name);
    GEOMETRY_COLUMNS.contains(&name)
        || COEFFICIENT_COLUMNS.contains(&name)
        || COEFFICIENT_COLUMNS.contains(&base)
        || (name.ends_with(ERR_SUFFIX) && GEOMETRY_COLUMNS.contains(&base))
        || OPTIONAL_COLUMNS.contains(&name)
        || name == POSITION_COLUMNS[2]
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

    #[test]
    fn units_follow_the_paper_and_the_suffixes() {
        // c_m = Δp/E_L (Eq. 1) in N·s/J, c_L = ΔL/E_L (Eq. 2) in N·m·s/J.
        assert_eq!(unit("c_m_s").as_deref(), Some(UNIT_C_M));
        assert_eq!(unit("c_L_k_err").as_deref(), Some(UNIT_C_L));
        assert_eq!(unit("c_L_x_corr_prev").as_deref(), Some("1"));
        assert_eq!(unit("theta_rad_corr_prev"), None);
        assert_eq!(unit("r_s_m_err").as_deref(), Some("m"));
        assert_eq!(unit("theta_y_rad").as_deref(), Some("rad"));
        assert_eq!(unit("dp_z_Ns").as_deref(), Some("N s"));
        assert_eq!(unit("dL_x_Nms_err").as_deref(), Some("N m s"));
        assert_eq!(unit("energy_J").as_deref(), Some("J"));
        assert_eq!(unit("t_s_err").as_deref(), Some("s"));
        assert_eq!(unit("cov__theta_x_rad__r_x_m").as_deref(), Some("rad m"));
        assert_eq!(unit("cov__c_m_x__c_m_x").as_deref(), Some("(N s/J)^2"));
        assert_eq!(unit("cov_prev__r_y_m__c_L_y").as_deref(), Some("m (N m s/J)"));
        assert_eq!(unit("c_q"), None);
        // Every column the fit knows has a unit.
        for name in MEASURED_COLUMNS.iter().chain(&OPTIONAL_COLUMNS).chain(&IMPULSE_COLUMNS).chain(&QUALITY_COLUMNS) {
            assert!(unit(name).is_some(), "{name}");
        }
    }
}
