//! The `fitcoupling-coefficients/1` file: the hand-off between fit, stability
//! and simulation.
//!
//! This module holds the data types and their checks; reading and writing is in
//! [`crate::io::json`]. Each field (c_m_s, c_L_x, …) is a [`FieldEntry`] with
//! `params` (required), and optionally `stderr`, `covariance` and `fit`.
//! Parameter values are SI (b_theta per radian, b_s/b_x per metre, σ in rad or
//! m); a σ of `null` means undamped.
//!
//! A field's own `covariance` says nothing about how two fields' errors
//! correlate. The optional top-level `joint_covariance` does: one
//! [`Covariance`] whose names are `FIELD.PARAM` ([`joint_name`], e.g.
//! `c_m_s.b_theta`) across any fields of the file, written by a joint fit.
//! The stability criteria (Eqs. 3–4, 8, 15) read the four s-plane slopes
//! [`STABILITY_SLOPES`] from it when it names them.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::coupling::{AltitudeFactor, AxialField, CouplingModel, PlaneField, PlaneModel, XyField, XyModel};

/// The format tag this version reads and writes.
pub const FORMAT: &str = "fitcoupling-coefficients/1";

/// Parameter names of an Eq. (18) plane field.
pub const PLANE_PARAMS: [&str; 6] = ["b_theta", "b_s", "b_k", "sigma_theta", "sigma_s", "sigma_k"];
/// Parameter names of an Eq. (21) x/y field.
pub const XY_PARAMS: [&str; 8] =
    ["b_theta_x", "b_x", "b_theta_y", "b_y", "sigma_theta_x", "sigma_x", "sigma_theta_y", "sigma_y"];
/// Parameter names of the axial c_m_z field (the fitted ones).
pub const AXIAL_PARAMS: [&str; 3] = ["c0", "sigma_theta", "sigma_r"];
/// Optional parameters of `axial.c_m_z` that the fit never writes: the
/// altitude factor f(z) = 1/(1+((z−z_focus)/sigma_z)²) of
/// [`crate::coupling::AltitudeFactor`] (m; `sigma_z` absent or null: f ≡ 1).
pub const AXIAL_ALTITUDE_PARAMS: [&str; 2] = ["z_focus", "sigma_z"];
/// Every parameter `axial.c_m_z` accepts.
const AXIAL_FILE_PARAMS: [&str; 5] = ["c0", "sigma_theta", "sigma_r", "z_focus", "sigma_z"];

/// The joint-covariance names of the four s-plane slopes of Eq. (3), in the
/// order of `stability::PlaneSlopes::to_array`: b_θ^(m,s), b_s^(m,s),
/// b_θ^(L,s), b_s^(L,s).
pub const STABILITY_SLOPES: [&str; 4] = ["c_m_s.b_theta", "c_m_s.b_s", "c_L_s.b_theta", "c_L_s.b_s"];

/// Relative tolerance of the joint covariance's symmetry and of its smallest
/// eigenvalue (of the correlation matrix, against 1).
const JOINT_COV_REL_TOL: f64 = 1e-9;

/// The name of a parameter in `joint_covariance`: `FIELD.PARAM`.
pub fn joint_name(field: &str, param: &str) -> String {
    format!("{field}.{param}")
}

/// The whole coefficient file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CoefficientFile {
    pub format: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub craft: Option<CraftSection>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub laser: Option<LaserSection>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plane: Option<PlaneSection>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub xy: Option<XySection>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axial: Option<AxialSection>,
    /// Covariance of parameters across fields, names `FIELD.PARAM`
    /// ([`joint_name`]); absent when the fields were fitted separately.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joint_covariance: Option<Covariance>,
}

/// Mass properties, SI.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CraftSection {
    pub mass_kg: f64,
    pub inertia_transverse_kg_m2: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inertia_axial_kg_m2: Option<f64>,
}

/// Laser pulse energy and repetition rate, SI.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LaserSection {
    #[serde(rename = "pulse_energy_J")]
    pub pulse_energy_j: f64,
    #[serde(rename = "rep_rate_Hz")]
    pub rep_rate_hz: f64,
}

impl LaserSection {
    /// Mean laser power P = E_L·f, W.
    pub fn power_w(&self) -> f64 {
        self.pulse_energy_j * self.rep_rate_hz
    }
}

/// Eq. (18) fields.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case)]
pub struct PlaneSection {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub c_m_s: Option<FieldEntry>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub c_L_s: Option<FieldEntry>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub c_m_k: Option<FieldEntry>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub c_L_k: Option<FieldEntry>,
}

/// Eq. (21) fields.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case)]
pub struct XySection {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub c_m_x: Option<FieldEntry>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub c_L_x: Option<FieldEntry>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub c_m_y: Option<FieldEntry>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub c_L_y: Option<FieldEntry>,
}

/// The axial field.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxialSection {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub c_m_z: Option<FieldEntry>,
}

/// One fitted (or typed-in) field.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FieldEntry {
    /// Parameter values; `null` is allowed only for widths (undamped).
    pub params: BTreeMap<String, Option<f64>>,
    /// 1σ standard errors, same names as `params`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stderr: Option<BTreeMap<String, Option<f64>>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub covariance: Option<Covariance>,
    /// Fit statistics (n_points, chi2, termination, …), as written by `fit`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fit: Option<serde_json::Value>,
}

/// A covariance matrix with the names of its rows/columns.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Covariance {
    pub params: Vec<String>,
    pub matrix: Vec<Vec<f64>>,
}

impl Covariance {
    /// A square matrix of the names' size, finite, with non-negative
    /// variances; `path` is the covariance's JSON path.
    fn check_matrix(&self, path: &str) -> Result<(), CoeffsError> {
        let n = self.params.len();
        if self.matrix.len() != n {
            return Err(invalid(format!("{path}.matrix"), &format!("{n} rows"), self.matrix.len()));
        }
        for (i, row) in self.matrix.iter().enumerate() {
            if row.len() != n {
                return Err(invalid(format!("{path}.matrix[{i}]"), &format!("{n} columns"), row.len()));
            }
            for (j, v) in row.iter().enumerate() {
                if !v.is_finite() {
                    return Err(invalid(format!("{path}.matrix[{i}][{j}]"), "a finite number", v));
                }
            }
            if row[i] < 0.0 {
                return Err(invalid(format!("{path}.matrix[{i}][{i}]"), "a non-negative variance", row[i]));
            }
        }
        Ok(())
    }

    /// Cov(a, b) by name, when both are present.
    pub fn get(&self, a: &str, b: &str) -> Option<f64> {
        let i = self.params.iter().position(|p| p == a)?;
        let j = self.params.iter().position(|p| p == b)?;
        self.matrix.get(i)?.get(j).copied()
    }
}

/// A semantic error in a coefficient file, with the JSON path it concerns.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CoeffsError {
    #[error("{path}: wrong format tag {found:?}, expected {expected:?}")]
    Format { path: String, found: String, expected: &'static str },
    #[error("{path}: required but missing{why}")]
    Missing { path: String, why: String },
    #[error("{path}: unknown parameter; expected one of {expected}")]
    UnknownParam { path: String, expected: String },
    #[error("{path}: expected {expected}, found {found}")]
    Invalid { path: String, expected: String, found: String },
}

fn invalid(path: String, expected: &str, found: impl std::fmt::Display) -> CoeffsError {
    CoeffsError::Invalid { path, expected: expected.into(), found: found.to_string() }
}

impl FieldEntry {
    /// Build a field from plain parameter values.
    pub fn from_params<'a>(params: impl IntoIterator<Item = (&'a str, Option<f64>)>) -> Self {
        FieldEntry { params: params.into_iter().map(|(k, v)| (k.to_string(), v)).collect(), ..Default::default() }
    }

    /// Check parameter names against `allowed`, widths (`sigma_*`) positive or
    /// null, others finite and non-null; `path` is the field's JSON path.
    pub fn validate(&self, path: &str, allowed: &[&str]) -> Result<(), CoeffsError> {
        let expected = allowed.join(", ");
        for (name, value) in &self.params {
            let p = format!("{path}.params.{name}");
            if !allowed.contains(&name.as_str()) {
                return Err(CoeffsError::UnknownParam { path: p, expected });
            }
            let is_width = name.starts_with("sigma_");
            match value {
                None if is_width => {}
                None => return Err(invalid(p, "a finite number", "null")),
                Some(v) if !v.is_finite() => return Err(invalid(p, "a finite number", v)),
                Some(v) if is_width && *v <= 0.0 => {
                    return Err(invalid(p, "a positive width or null (undamped)", v));
                }
                Some(_) => {}
            }
        }
        if let Some(se) = &self.stderr {
            for (name, value) in se {
                let p = format!("{path}.stderr.{name}");
                if !allowed.contains(&name.as_str()) {
                    return Err(CoeffsError::UnknownParam { path: p, expected });
                }
                if let Some(v) = value
                    && !(v.is_finite() && *v >= 0.0)
                {
                    return Err(invalid(p, "a finite non-negative number or null", v));
                }
            }
        }
        if let Some(cov) = &self.covariance {
            for name in &cov.params {
                if !allowed.contains(&name.as_str()) {
                    return Err(CoeffsError::UnknownParam { path: format!("{path}.covariance.params"), expected });
                }
            }
            cov.check_matrix(&format!("{path}.covariance"))?;
        }
        Ok(())
    }

    /// A `b_*` coefficient (missing means 0, i.e. no dependence).
    pub fn b(&self, name: &str) -> f64 {
        self.params.get(name).copied().flatten().unwrap_or(0.0)
    }

    /// A width (missing or null means undamped).
    pub fn sigma(&self, name: &str) -> Option<f64> {
        self.params.get(name).copied().flatten()
    }

    /// A parameter that must be present and finite.
    pub fn require(&self, path: &str, name: &str) -> Result<f64, CoeffsError> {
        match self.params.get(name) {
            Some(Some(v)) => Ok(*v),
            _ => Err(CoeffsError::Missing { path: format!("{path}.params.{name}"), why: String::new() }),
        }
    }

    /// Standard error of a parameter, if given.
    pub fn stderr_of(&self, name: &str) -> Option<f64> {
        self.stderr.as_ref()?.get(name).copied().flatten()
    }

    /// The Eq. (18) field these params describe.
    pub fn plane_field(&self) -> PlaneField {
        PlaneField {
            b_theta: self.b("b_theta"),
            b_s: self.b("b_s"),
            b_k: self.b("b_k"),
            sigma_theta: self.sigma("sigma_theta"),
            sigma_s: self.sigma("sigma_s"),
            sigma_k: self.sigma("sigma_k"),
        }
    }

    /// The Eq. (21) field these params describe.
    pub fn xy_field(&self) -> XyField {
        XyField {
            b_theta_x: self.b("b_theta_x"),
            b_x: self.b("b_x"),
            b_theta_y: self.b("b_theta_y"),
            b_y: self.b("b_y"),
            sigma_theta_x: self.sigma("sigma_theta_x"),
            sigma_x: self.sigma("sigma_x"),
            sigma_theta_y: self.sigma("sigma_theta_y"),
            sigma_y: self.sigma("sigma_y"),
        }
    }

    /// The axial field these params describe; an altitude factor only when
    /// `sigma_z` is given (`z_focus` defaults to 0).
    pub fn axial_field(&self) -> AxialField {
        AxialField {
            c0: self.b("c0"),
            sigma_theta: self.sigma("sigma_theta"),
            sigma_r: self.sigma("sigma_r"),
            altitude: self
                .sigma("sigma_z")
                .map(|z_rayleigh_m| AltitudeFactor { z_focus_m: self.b("z_focus"), z_rayleigh_m }),
        }
    }

    /// The field of an Eq. (18) model, as written to a file (no errors).
    pub fn from_plane(f: &PlaneField) -> Self {
        FieldEntry::from_params([
            ("b_theta", Some(f.b_theta)),
            ("b_s", Some(f.b_s)),
            ("b_k", Some(f.b_k)),
            ("sigma_theta", f.sigma_theta),
            ("sigma_s", f.sigma_s),
            ("sigma_k", f.sigma_k),
        ])
    }

    /// The field of an Eq. (21) model, as written to a file (no errors).
    pub fn from_xy(f: &XyField) -> Self {
        FieldEntry::from_params([
            ("b_theta_x", Some(f.b_theta_x)),
            ("b_x", Some(f.b_x)),
            ("b_theta_y", Some(f.b_theta_y)),
            ("b_y", Some(f.b_y)),
            ("sigma_theta_x", f.sigma_theta_x),
            ("sigma_x", f.sigma_x),
            ("sigma_theta_y", f.sigma_theta_y),
            ("sigma_y", f.sigma_y),
        ])
    }

    /// The axial field, as written to a file (no errors); `z_focus` and
    /// `sigma_z` only when it has an altitude factor.
    pub fn from_axial(f: &AxialField) -> Self {
        let mut field =
            FieldEntry::from_params([("c0", Some(f.c0)), ("sigma_theta", f.sigma_theta), ("sigma_r", f.sigma_r)]);
        if let Some(a) = &f.altitude {
            field.params.insert("z_focus".into(), Some(a.z_focus_m));
            field.params.insert("sigma_z".into(), Some(a.z_rayleigh_m));
        }
        field
    }
}

fn check_positive(path: &str, v: f64) -> Result<(), CoeffsError> {
    if v.is_finite() && v > 0.0 { Ok(()) } else { Err(invalid(path.into(), "a finite positive number", v)) }
}

impl CoefficientFile {
    /// An empty file with the current format tag.
    pub fn new() -> Self {
        CoefficientFile {
            format: FORMAT.into(),
            craft: None,
            laser: None,
            plane: None,
            xy: None,
            axial: None,
            joint_covariance: None,
        }
    }

    /// Check the format tag, the physical sections and every field's params.
    pub fn validate(&self) -> Result<(), CoeffsError> {
        if self.format != FORMAT {
            return Err(CoeffsError::Format { path: "$.format".into(), found: self.format.clone(), expected: FORMAT });
        }
        if let Some(c) = &self.craft {
            check_positive("$.craft.mass_kg", c.mass_kg)?;
            check_positive("$.craft.inertia_transverse_kg_m2", c.inertia_transverse_kg_m2)?;
            if let Some(ja) = c.inertia_axial_kg_m2 {
                check_positive("$.craft.inertia_axial_kg_m2", ja)?;
            }
        }
        if let Some(l) = &self.laser {
            check_positive("$.laser.pulse_energy_J", l.pulse_energy_j)?;
            check_positive("$.laser.rep_rate_Hz", l.rep_rate_hz)?;
        }
        if let Some(p) = &self.plane {
            for (name, f) in [("c_m_s", &p.c_m_s), ("c_L_s", &p.c_L_s), ("c_m_k", &p.c_m_k), ("c_L_k", &p.c_L_k)] {
                if let Some(f) = f {
                    f.validate(&format!("$.plane.{name}"), &PLANE_PARAMS)?;
                }
            }
        }
        if let Some(p) = &self.xy {
            for (name, f) in [("c_m_x", &p.c_m_x), ("c_L_x", &p.c_L_x), ("c_m_y", &p.c_m_y), ("c_L_y", &p.c_L_y)] {
                if let Some(f) = f {
                    f.validate(&format!("$.xy.{name}"), &XY_PARAMS)?;
                }
            }
        }
        if let Some(Some(f)) = self.axial.as_ref().map(|a| &a.c_m_z) {
            f.validate("$.axial.c_m_z", &AXIAL_FILE_PARAMS)?;
        }
        if let Some(cov) = &self.joint_covariance {
            self.validate_joint(cov)?;
        }
        Ok(())
    }

    /// Every field of the file with its name and the parameters it accepts.
    fn fields(&self) -> Vec<(&'static str, &FieldEntry, &'static [&'static str])> {
        let mut out: Vec<(&'static str, &FieldEntry, &'static [&'static str])> = Vec::new();
        if let Some(p) = &self.plane {
            for (n, f) in [("c_m_s", &p.c_m_s), ("c_L_s", &p.c_L_s), ("c_m_k", &p.c_m_k), ("c_L_k", &p.c_L_k)] {
                out.extend(f.as_ref().map(|f| (n, f, &PLANE_PARAMS[..])));
            }
        }
        if let Some(p) = &self.xy {
            for (n, f) in [("c_m_x", &p.c_m_x), ("c_L_x", &p.c_L_x), ("c_m_y", &p.c_m_y), ("c_L_y", &p.c_L_y)] {
                out.extend(f.as_ref().map(|f| (n, f, &XY_PARAMS[..])));
            }
        }
        if let Some(f) = self.axial.as_ref().and_then(|a| a.c_m_z.as_ref()) {
            out.push(("c_m_z", f, &AXIAL_FILE_PARAMS[..]));
        }
        out
    }

    /// `joint_covariance`: names `FIELD.PARAM` of fields in the file, each
    /// once; a square, finite, symmetric, positive semi-definite matrix.
    fn validate_joint(&self, cov: &Covariance) -> Result<(), CoeffsError> {
        const PATH: &str = "$.joint_covariance";
        let fields = self.fields();
        let known: Vec<String> =
            fields.iter().flat_map(|(f, _, ps)| ps.iter().map(move |p| joint_name(f, p))).collect();
        for (i, name) in cov.params.iter().enumerate() {
            if !known.contains(name) {
                let listed = fields.iter().map(|(f, _, _)| format!("{f}.*")).collect::<Vec<_>>().join(", ");
                return Err(CoeffsError::UnknownParam {
                    path: format!("{PATH}.params[{i}] ({name:?})"),
                    expected: format!("FIELD.PARAM of a field in this file ({listed})"),
                });
            }
            if cov.params[..i].contains(name) {
                return Err(invalid(format!("{PATH}.params[{i}]"), "each name once", format!("{name:?} again")));
            }
        }
        cov.check_matrix(PATH)?;
        let n = cov.params.len();
        let m = &cov.matrix;
        let sd: Vec<f64> = (0..n).map(|i| m[i][i].sqrt()).collect();
        for i in 0..n {
            for j in 0..i {
                let (a, b) = (m[i][j], m[j][i]);
                if (a - b).abs() > JOINT_COV_REL_TOL * a.abs().max(b.abs()).max(sd[i] * sd[j]) {
                    return Err(invalid(
                        format!("{PATH}.matrix[{i}][{j}]"),
                        &format!("a symmetric matrix, equal to matrix[{j}][{i}] = {b:e}"),
                        format!("{a:e}"),
                    ));
                }
            }
        }
        // Positive semi-definite: the correlation matrix of the rows with a
        // non-zero variance has no negative eigenvalue (beyond rounding), and
        // a row with zero variance has zero covariances.
        let live: Vec<usize> = (0..n).filter(|&i| sd[i] > 0.0).collect();
        for i in (0..n).filter(|&i| sd[i] == 0.0) {
            if let Some(j) = (0..n).find(|&j| m[i][j] != 0.0) {
                return Err(invalid(
                    format!("{PATH}.matrix[{i}][{j}]"),
                    &format!("0, since {}'s variance is 0", cov.params[i]),
                    m[i][j],
                ));
            }
        }
        let corr = nalgebra::DMatrix::from_fn(live.len(), live.len(), |a, b| {
            let (i, j) = (live[a], live[b]);
            0.5 * (m[i][j] + m[j][i]) / (sd[i] * sd[j])
        });
        if let Some(min) = nalgebra::SymmetricEigen::new(corr).eigenvalues.iter().copied().reduce(f64::min)
            && min < -JOINT_COV_REL_TOL * live.len() as f64
        {
            return Err(invalid(
                format!("{PATH}.matrix"),
                "a positive semi-definite covariance",
                format!("a correlation matrix with eigenvalue {min:.3e}"),
            ));
        }
        Ok(())
    }

    /// The craft section, or an error saying which command needed it.
    pub fn require_craft(&self, why: &str) -> Result<&CraftSection, CoeffsError> {
        self.craft.as_ref().ok_or_else(|| CoeffsError::Missing { path: "$.craft".into(), why: format!(" ({why})") })
    }

    /// The laser section, or an error saying which command needed it.
    pub fn require_laser(&self, why: &str) -> Result<&LaserSection, CoeffsError> {
        self.laser.as_ref().ok_or_else(|| CoeffsError::Missing { path: "$.laser".into(), why: format!(" ({why})") })
    }

    /// A plane field by name (`c_m_s`, `c_L_s`, `c_m_k`, `c_L_k`), or an error.
    pub fn require_plane_field(&self, name: &str, why: &str) -> Result<&FieldEntry, CoeffsError> {
        let p = self.plane.as_ref();
        let f = match name {
            "c_m_s" => p.and_then(|p| p.c_m_s.as_ref()),
            "c_L_s" => p.and_then(|p| p.c_L_s.as_ref()),
            "c_m_k" => p.and_then(|p| p.c_m_k.as_ref()),
            "c_L_k" => p.and_then(|p| p.c_L_k.as_ref()),
            _ => None,
        };
        f.ok_or_else(|| CoeffsError::Missing { path: format!("$.plane.{name}"), why: format!(" ({why})") })
    }

    /// The coupling fields a simulator evaluates; absent fields are zero.
    pub fn coupling_model(&self) -> CouplingModel {
        let pf = |f: &Option<FieldEntry>| f.as_ref().map(FieldEntry::plane_field).unwrap_or_default();
        let xf = |f: &Option<FieldEntry>| f.as_ref().map(FieldEntry::xy_field).unwrap_or_default();
        CouplingModel {
            plane: self.plane.as_ref().map(|p| PlaneModel {
                c_m_s: pf(&p.c_m_s),
                c_L_s: pf(&p.c_L_s),
                c_m_k: pf(&p.c_m_k),
                c_L_k: pf(&p.c_L_k),
            }),
            xy: self.xy.as_ref().map(|p| XyModel {
                c_m_x: xf(&p.c_m_x),
                c_L_x: xf(&p.c_L_x),
                c_m_y: xf(&p.c_m_y),
                c_L_y: xf(&p.c_L_y),
            }),
            axial: self.axial.as_ref().and_then(|a| a.c_m_z.as_ref()).map(FieldEntry::axial_field),
        }
    }
}

impl Default for CoefficientFile {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A file with c_m_s, c_L_s and a joint covariance over `names`.
    fn file_with_joint(names: &[&str], matrix: Vec<Vec<f64>>) -> CoefficientFile {
        let f = FieldEntry::from_plane(&PlaneField { b_theta: -1e-4, b_s: -4e-4, ..Default::default() });
        CoefficientFile {
            plane: Some(PlaneSection { c_m_s: Some(f.clone()), c_L_s: Some(f), ..Default::default() }),
            joint_covariance: Some(Covariance { params: names.iter().map(|s| s.to_string()).collect(), matrix }),
            ..CoefficientFile::new()
        }
    }

    fn err(f: &CoefficientFile) -> String {
        f.validate().unwrap_err().to_string()
    }

    #[test]
    fn a_valid_joint_covariance_passes_and_round_trips() {
        let m = vec![vec![4.0, 1.0, -0.5], vec![1.0, 1.0, 0.2], vec![-0.5, 0.2, 2.0]];
        let f = file_with_joint(&["c_m_s.b_theta", "c_L_s.b_s", "c_L_s.sigma_k"], m);
        f.validate().unwrap();
        let text = serde_json::to_string(&f).unwrap();
        assert!(text.contains(r#""joint_covariance":{"params":["c_m_s.b_theta","c_L_s.b_s","c_L_s.sigma_k"]"#));
        let back: CoefficientFile = serde_json::from_str(&text).unwrap();
        assert_eq!(back, f);
        assert_eq!(back.joint_covariance.unwrap().get("c_L_s.b_s", "c_m_s.b_theta"), Some(1.0));
        // A file without it reads with no joint covariance.
        let old: CoefficientFile = serde_json::from_str(r#"{"format": "fitcoupling-coefficients/1"}"#).unwrap();
        assert_eq!(old.joint_covariance, None);
        assert_eq!(joint_name("c_m_s", "b_theta"), STABILITY_SLOPES[0]);
    }

    #[test]
    fn bad_joint_covariances_name_the_path_and_what_was_expected() {
        let id2 = || vec![vec![1.0, 0.0], vec![0.0, 1.0]];
        // A field the file does not have, a parameter the model does not have.
        let e = err(&file_with_joint(&["c_m_s.b_theta", "c_m_k.b_k"], id2()));
        assert!(e.contains("$.joint_covariance.params[1]") && e.contains("c_m_s.*, c_L_s.*"), "{e}");
        assert!(err(&file_with_joint(&["c_m_s.b_x", "c_m_s.b_s"], id2())).contains("params[0]"));
        let e = err(&file_with_joint(&["c_m_s.b_s", "c_m_s.b_s"], id2()));
        assert!(e.contains("params[1]") && e.contains("each name once"), "{e}");
        let e = err(&file_with_joint(&["c_m_s.b_theta", "c_m_s.b_s"], vec![vec![1.0, 0.0]]));
        assert!(e.contains("$.joint_covariance.matrix: expected 2 rows"), "{e}");
        let e = err(&file_with_joint(&["c_m_s.b_theta", "c_m_s.b_s"], vec![vec![1.0, 0.5], vec![0.4, 1.0]]));
        assert!(e.contains("matrix[1][0]") && e.contains("symmetric"), "{e}");
        let e = err(&file_with_joint(&["c_m_s.b_theta", "c_m_s.b_s"], vec![vec![-1.0, 0.0], vec![0.0, 1.0]]));
        assert!(e.contains("matrix[0][0]") && e.contains("non-negative variance"), "{e}");
        let e = err(&file_with_joint(&["c_m_s.b_theta", "c_m_s.b_s"], vec![vec![f64::NAN, 0.0], vec![0.0, 1.0]]));
        assert!(e.contains("matrix[0][0]") && e.contains("finite"), "{e}");
        // |ρ| > 1 is not a covariance; nor is a zero variance with a covariance.
        let e = err(&file_with_joint(&["c_m_s.b_theta", "c_m_s.b_s"], vec![vec![1.0, 1.5], vec![1.5, 1.0]]));
        assert!(e.contains("positive semi-definite"), "{e}");
        let e = err(&file_with_joint(&["c_m_s.b_theta", "c_m_s.b_s"], vec![vec![0.0, 0.1], vec![0.1, 1.0]]));
        assert!(e.contains("matrix[0][1]") && e.contains("variance is 0"), "{e}");
        // Pairwise |ρ| < 1 but not jointly: ρ = −0.6 between each pair of 3.
        let r = -0.6;
        let m = vec![vec![1.0, r, r], vec![r, 1.0, r], vec![r, r, 1.0]];
        let e = err(&file_with_joint(&["c_m_s.b_theta", "c_m_s.b_s", "c_L_s.b_s"], m));
        assert!(e.contains("positive semi-definite"), "{e}");
        // Exact parameters (zero rows) are fine.
        file_with_joint(&["c_m_s.b_theta", "c_m_s.b_s"], vec![vec![0.0, 0.0], vec![0.0, 1.0]]).validate().unwrap();
    }
}
