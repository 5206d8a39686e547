//! The honeycomb nozzle array of the paper's Fig. 7 (§4.1): one central and
//! N outer nozzles, composed from one nozzle's fitted Eq. (18) fields, and
//! the beam-riding criteria (Eqs. 8, 15) of the array craft.
//!
//! **Geometry** (body frame, [`ArrayGeometry`]). The central nozzle's
//! reference point is the array's centre of mass, on the craft axis. Outer
//! nozzle i sits at azimuth α_i = φ_0 + 2πi/N on a ring of radius ρ in the
//! plane through the centre of mass perpendicular to the axis,
//! p_i = ρ·(cos α_i, sin α_i, 0), and its axis is inclined by θ_o towards
//! the craft axis (θ_o > 0, the paper's sign: at the positive offset ρ it
//! leans towards the beam, Fig. 7's "r = ±10 mm, θ = ±10°"):
//! m_i = (−sin θ_o·cos α_i, −sin θ_o·sin α_i, cos θ_o).
//!
//! **Pose.** The craft leans in its plane of inclination s = x̂ by a signed θ
//! (axis n = −sin θ·x̂ + cos θ·ẑ, the rotation R about ŷ by −θ) with its
//! centre of mass at the lateral offset r = r_s·x̂ + r_k·ŷ. Eq. (18) is odd in
//! (θ, r_s, r_k), so a negative θ along x̂ is the positive θ along −x̂.
//!
//! **One nozzle in the beam.** Nozzle i's lab axis is n_i = R·m_i and its
//! reference point P_i = r + R·p_i. Its local inclination θ_i, plane of
//! inclination (s_i, k_i) and local offsets r_s,i = P_i⊥·s_i,
//! r_k,i = P_i⊥·k_i follow from n_i and P_i by the conventions of
//! [`crate::geometry`] (the beam is the lab ẑ axis through the origin), and
//! its coefficients are the fitted nozzle's fields at them. With a share f_i
//! of the pulse energy E, its impulse and angular impulse about its own
//! reference point are (the fields are lab-frame, `docs/conventions.md`)
//!
//! ```text
//!   Δp_i / E = f_i·(c_m_s·s_i + c_m_k·k_i + c_m_z·ẑ)
//!   ΔL_i / E = f_i·(c_L_k·s_i − c_L_s·k_i) + (R·p_i) × Δp_i / E
//! ```
//!
//! the second term the lever arm about the array's centre of mass. Summed
//! over the nozzles and projected on the craft's (s, k) = (x̂, ŷ), they are
//! the array's coefficients per unit pulse energy, c_m_s = Δp·x̂,
//! c_m_k = Δp·ŷ, c_L_s = −ΔL·ŷ, c_L_k = ΔL·x̂, c_m_z = Δp·ẑ (the axial
//! angular impulse ΔL·ẑ, a spin impulse, is not in the models and is
//! dropped).
//!
//! **Assumptions.** Each nozzle is a copy of the fitted one: it couples
//! each joule it receives as the fitted nozzle does at its own local offset
//! and inclination (its fields scale with its energy share f_i; lengths,
//! widths and the beam are not rescaled), and nozzles do not shadow or
//! interact. The fitted fields are axisymmetric in the sense of Eq. (18)
//! (they depend only on the nozzle's own plane of inclination), so a
//! nozzle's rotation about the craft axis enters through (s_i, k_i). The
//! centre nozzle gets 1 − f_out of the pulse energy and each outer nozzle
//! f_out/N. The axial field is the file's `axial.c_m_z`, or, without it, the
//! constant hover value c0 = m·g/P of the fitted craft.
//!
//! **Refit.** The composed field is sampled on a grid of poses (θ, r_s, r_k)
//! ([`RefitGrid`]) and fitted with the project's Eq. (18) fit
//! ([`crate::fit::coupling_fit::fit_data`]); the refitted b's enter
//! Eqs. (3)–(4), (8), (15) for the array craft. The slopes of the composed
//! field at the aligned pose (central differences) are reported beside
//! them: the two agree where the composed field is Eq. (18)-shaped on the
//! grid.
//!
//! The scan over the outer inclination and its optimum are in
//! [`super::array_scan`].

use nalgebra::{Rotation3, Vector3};
use serde::Serialize;

use super::{Analysis, Drive, PlaneSlopes};
use crate::coeffs::{
    AxialSection, CoefficientFile, CoeffsError, CraftSection, FieldEntry, LaserSection, PlaneSection, XySection,
};
use crate::coupling::{AxialField, PlaneField, PlaneModel};
use crate::fit::coupling_fit::{CouplingFitError, CouplingFitOptions, Exclusions, FieldData, fit_data};
use crate::fit::models::{Design, ModelKind};
use crate::geometry::{Attitude, angular_from_plane, plane_basis, tilt_axis};
use crate::pulses;
use crate::units::G0_M_S2;

/// Fig. 7's ring radius, m.
pub const FIG7_RADIUS_M: f64 = 0.010;
/// Fig. 7's outer inclination, 10°, rad.
pub const FIG7_INCLINATION_RAD: f64 = 10.0 * crate::units::RAD_PER_DEG;
/// Fig. 7's number of outer nozzles.
pub const FIG7_N_OUTER: usize = 6;

/// Why the array could not be composed or refitted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ArrayError {
    #[error(transparent)]
    Coeffs(#[from] CoeffsError),
    #[error("{what}: expected {expected}, found {found}")]
    Invalid { what: &'static str, expected: String, found: String },
    #[error("refit of the array's {field} at outer inclination {inclination_rad} rad: {source}")]
    Fit { field: &'static str, inclination_rad: f64, source: Box<CouplingFitError> },
}

fn invalid(what: &'static str, expected: impl Into<String>, found: impl ToString) -> ArrayError {
    ArrayError::Invalid { what, expected: expected.into(), found: found.to_string() }
}

/// The array's layout (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ArrayGeometry {
    /// Number of outer nozzles N (0, or at least 2 so that the aligned pose
    /// is an equilibrium).
    pub n_outer: usize,
    /// Ring radius ρ, m.
    pub radius_m: f64,
    /// Outer inclination θ_o, rad; > 0 leans towards the craft axis.
    pub inclination_rad: f64,
    /// Fraction f_out of the pulse energy that goes to the outer ring, split
    /// equally; the central nozzle gets 1 − f_out.
    pub outer_energy_share: f64,
    /// Azimuth φ_0 of the first outer nozzle from the craft's s axis, rad.
    pub phase_rad: f64,
}

impl Default for ArrayGeometry {
    /// Fig. 7: six outer nozzles at 10 mm and 10°, every nozzle an equal
    /// share of the energy.
    fn default() -> Self {
        ArrayGeometry::fig7(FIG7_N_OUTER)
    }
}

impl ArrayGeometry {
    /// Fig. 7's ring with `n_outer` nozzles and equal shares
    /// f_out = N/(N + 1).
    pub fn fig7(n_outer: usize) -> Self {
        ArrayGeometry {
            n_outer,
            radius_m: FIG7_RADIUS_M,
            inclination_rad: FIG7_INCLINATION_RAD,
            outer_energy_share: n_outer as f64 / (n_outer as f64 + 1.0),
            phase_rad: 0.0,
        }
    }

    /// The same ring at another outer inclination.
    pub fn with_inclination(&self, inclination_rad: f64) -> Self {
        ArrayGeometry { inclination_rad, ..*self }
    }

    /// Finite values, N ≠ 1, 0 ≤ f_out ≤ 1 (0 when N = 0), ρ ≥ 0,
    /// |θ_o| < π/2.
    pub fn check(&self) -> Result<(), ArrayError> {
        if self.n_outer == 1 {
            return Err(invalid(
                "number of outer nozzles",
                "0, or at least 2 (one outer nozzle pushes the aligned craft sideways)",
                1,
            ));
        }
        let f = self.outer_energy_share;
        if !(0.0..=1.0).contains(&f) {
            return Err(invalid("outer energy share", "a fraction in [0, 1]", f));
        }
        if self.n_outer == 0 && f != 0.0 {
            return Err(invalid("outer energy share", "0 with no outer nozzles", f));
        }
        if !(self.radius_m.is_finite() && self.radius_m >= 0.0) {
            return Err(invalid("outer offset (ring radius), m", "a finite non-negative number", self.radius_m));
        }
        if !(self.inclination_rad.is_finite() && self.inclination_rad.abs() < std::f64::consts::FRAC_PI_2) {
            return Err(invalid("outer inclination, rad", "a finite angle with |θ_o| < π/2", self.inclination_rad));
        }
        if !self.phase_rad.is_finite() {
            return Err(invalid("ring phase, rad", "a finite angle", self.phase_rad));
        }
        Ok(())
    }

    /// The central nozzle, then the outer ones.
    pub fn nozzles(&self) -> Vec<Nozzle> {
        let n = self.n_outer;
        let mut out = vec![Nozzle {
            azimuth_rad: 0.0,
            radius_m: 0.0,
            inclination_rad: 0.0,
            energy_share: 1.0 - self.outer_energy_share,
        }];
        for i in 0..n {
            out.push(Nozzle {
                azimuth_rad: self.phase_rad + std::f64::consts::TAU * i as f64 / n as f64,
                radius_m: self.radius_m,
                inclination_rad: self.inclination_rad,
                energy_share: self.outer_energy_share / n as f64,
            });
        }
        out
    }
}

/// One nozzle in the body frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Nozzle {
    /// Azimuth α of its reference point about the craft axis, rad.
    pub azimuth_rad: f64,
    /// Distance ρ of its reference point from the craft axis, m.
    pub radius_m: f64,
    /// Inclination of its axis towards the craft axis, rad.
    pub inclination_rad: f64,
    /// Its share f of the pulse energy.
    pub energy_share: f64,
}

impl Nozzle {
    /// Reference point p = ρ·(cos α, sin α, 0), m.
    pub fn position_m(&self) -> Vector3<f64> {
        let (s, c) = self.azimuth_rad.sin_cos();
        Vector3::new(c, s, 0.0) * self.radius_m
    }

    /// Unit axis m = (−sin θ_o·cos α, −sin θ_o·sin α, cos θ_o).
    pub fn axis(&self) -> Vector3<f64> {
        let (s, c) = self.azimuth_rad.sin_cos();
        let (st, ct) = self.inclination_rad.sin_cos();
        Vector3::new(-st * c, -st * s, ct)
    }
}

/// A pose of the craft in its plane of inclination (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PlanePose {
    pub theta_rad: f64,
    pub r_s_m: f64,
    pub r_k_m: f64,
}

impl PlanePose {
    /// θ = 0, r = 0: the craft coaxial with the beam.
    pub const ALIGNED: PlanePose = PlanePose { theta_rad: 0.0, r_s_m: 0.0, r_k_m: 0.0 };
}

/// The four Eq. (18) coefficients and c_m_z at one pose, per unit pulse
/// energy (N·s/J, N·m·s/J).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[allow(non_snake_case)]
pub struct PoseCoefficients {
    pub c_m_s: f64,
    pub c_L_s: f64,
    pub c_m_k: f64,
    pub c_L_k: f64,
    pub c_m_z: f64,
}

impl PoseCoefficients {
    /// The four plane coefficients in the order of [`PLANE_FIELDS`].
    pub fn plane(&self) -> [f64; 4] {
        [self.c_m_s, self.c_L_s, self.c_m_k, self.c_L_k]
    }
}

/// The plane fields in the order the array reports them.
pub const PLANE_FIELDS: [&str; 4] = ["c_m_s", "c_L_s", "c_m_k", "c_L_k"];

/// The slopes of one Eq. (18) field at the aligned pose.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FieldSlopes {
    pub b_theta: f64,
    pub b_s: f64,
    pub b_k: f64,
}

/// The four fields' slopes, named as in the coefficient file.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[allow(non_snake_case)]
pub struct LocalSlopes {
    pub c_m_s: FieldSlopes,
    pub c_L_s: FieldSlopes,
    pub c_m_k: FieldSlopes,
    pub c_L_k: FieldSlopes,
}

impl LocalSlopes {
    /// From the rows (b_θ, b_s, b_k) of the fields in the order of [`PLANE_FIELDS`].
    pub fn new(j: [[f64; 3]; 4]) -> Self {
        let f = |r: [f64; 3]| FieldSlopes { b_theta: r[0], b_s: r[1], b_k: r[2] };
        LocalSlopes { c_m_s: f(j[0]), c_L_s: f(j[1]), c_m_k: f(j[2]), c_L_k: f(j[3]) }
    }

    /// The four s-plane slopes of Eq. (3).
    pub fn plane_slopes(&self) -> PlaneSlopes {
        PlaneSlopes {
            b_theta_m: self.c_m_s.b_theta,
            b_s_m: self.c_m_s.b_s,
            b_theta_l: self.c_L_s.b_theta,
            b_s_l: self.c_L_s.b_s,
        }
    }
}

/// One nozzle's fitted fields, as the coefficient file has them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NozzleFields {
    pub plane: PlaneModel,
    /// `axial.c_m_z`, or the constant hover value (no widths).
    pub axial: AxialField,
    /// The axial field came from the file (else from m·g/P).
    pub axial_from_file: bool,
}

impl NozzleFields {
    /// The four plane fields (each required) and the axial field of `file`;
    /// without `axial.c_m_z` the hover value c0 = m·g/P of the file's craft
    /// and laser.
    pub fn from_file(file: &CoefficientFile) -> Result<Self, ArrayError> {
        const WHY: &str = "the array composes the four Eq. 18 fields of one nozzle";
        let f = |name| file.require_plane_field(name, WHY).map(FieldEntry::plane_field);
        let plane = PlaneModel { c_m_s: f("c_m_s")?, c_L_s: f("c_L_s")?, c_m_k: f("c_m_k")?, c_L_k: f("c_L_k")? };
        let from_file = file.axial.as_ref().and_then(|a| a.c_m_z.as_ref()).map(FieldEntry::axial_field);
        let axial_from_file = from_file.is_some();
        let axial = match from_file {
            Some(a) => a,
            None => {
                let craft = file.require_craft("the array's hover c_m_z = m·g/P without axial.c_m_z")?;
                let laser = file.require_laser("the array's hover c_m_z = m·g/P without axial.c_m_z")?;
                AxialField { c0: craft.mass_kg * G0_M_S2 / laser.power_w(), ..Default::default() }
            }
        };
        Ok(NozzleFields { plane, axial, axial_from_file })
    }

    /// The slopes b_θ, b_s, b_k of the four plane fields.
    pub fn slopes(&self) -> LocalSlopes {
        let f = |p: &PlaneField| [p.b_theta, p.b_s, p.b_k];
        let p = &self.plane;
        LocalSlopes::new([f(&p.c_m_s), f(&p.c_L_s), f(&p.c_m_k), f(&p.c_L_k)])
    }

    /// Every width of the plane and axial fields is undamped (σ = null).
    pub fn is_linear(&self) -> bool {
        let p = &self.plane;
        [p.c_m_s, p.c_L_s, p.c_m_k, p.c_L_k]
            .iter()
            .all(|f| f.sigma_theta.is_none() && f.sigma_s.is_none() && f.sigma_k.is_none())
            && self.axial.sigma_theta.is_none()
            && self.axial.sigma_r.is_none()
    }
}

/// The composed array: one nozzle's fields and the nozzles.
#[derive(Debug, Clone, PartialEq)]
pub struct Array {
    pub fields: NozzleFields,
    pub geometry: ArrayGeometry,
    nozzles: Vec<Nozzle>,
}

impl Array {
    pub fn new(fields: NozzleFields, geometry: ArrayGeometry) -> Result<Self, ArrayError> {
        geometry.check()?;
        Ok(Array { fields, geometry, nozzles: geometry.nozzles() })
    }

    pub fn nozzles(&self) -> &[Nozzle] {
        &self.nozzles
    }

    /// The array's impulse Δp/E and angular impulse ΔL/E about its centre
    /// of mass (lab frame, per joule of pulse energy; the spin part ΔL·ẑ
    /// included) with the body frame turned by `attitude` and the centre of
    /// mass at the lateral offset `offset_m` from the beam axis.
    pub fn impulses(&self, attitude: &Rotation3<f64>, offset_m: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
        let pm = &self.fields.plane;
        let (mut dp, mut dl) = (Vector3::zeros(), Vector3::zeros());
        for nz in &self.nozzles {
            let f = nz.energy_share;
            if f == 0.0 {
                continue;
            }
            let arm = attitude * nz.position_m();
            let att = Attitude::from_axis(&(attitude * nz.axis()));
            let (s, k) = plane_basis(att.phi_rad);
            let at = offset_m + arm;
            let lateral = Vector3::new(at.x, at.y, 0.0);
            let (th, rs, rk) = (att.theta_rad, lateral.dot(&s), lateral.dot(&k));
            let c_m_z = self.fields.axial.eval(th, lateral.norm());
            let dpi = (s * pm.c_m_s.eval(th, rs, rk) + k * pm.c_m_k.eval(th, rs, rk) + Vector3::z() * c_m_z) * f;
            let own = angular_from_plane(pm.c_L_s.eval(th, rs, rk), pm.c_L_k.eval(th, rs, rk), att.phi_rad) * f;
            dp += dpi;
            dl += own + arm.cross(&dpi);
        }
        (dp, dl)
    }

    /// The array's coefficients at `pose` (module docs).
    pub fn eval(&self, pose: &PlanePose) -> PoseCoefficients {
        let rot = Rotation3::from_axis_angle(&Vector3::y_axis(), -pose.theta_rad);
        let (dp, dl) = self.impulses(&rot, &Vector3::new(pose.r_s_m, pose.r_k_m, 0.0));
        PoseCoefficients {
            c_m_s: dp.x,
            c_L_s: dl.dot(&tilt_axis(&Vector3::x())),
            c_m_k: dp.y,
            c_L_k: dl.dot(&tilt_axis(&Vector3::y())),
            c_m_z: dp.z,
        }
    }

    /// ∂c/∂(θ, r_s, r_k) of the four plane coefficients at the aligned pose
    /// (central differences, steps 1e-5 rad and 1e-6 m), in the order of
    /// [`PLANE_FIELDS`]: the local slopes b_θ, b_s, b_k of each field.
    pub fn local_slopes(&self) -> LocalSlopes {
        const H: [f64; 3] = [1e-5, 1e-6, 1e-6];
        let at = |j: usize, h: f64| {
            let mut q = [0.0; 3];
            q[j] = h;
            self.eval(&PlanePose { theta_rad: q[0], r_s_m: q[1], r_k_m: q[2] }).plane()
        };
        let mut out = [[0.0; 3]; 4];
        for (j, h) in H.iter().enumerate() {
            let (hi, lo) = (at(j, *h), at(j, -*h));
            for i in 0..4 {
                out[i][j] = (hi[i] - lo[i]) / (2.0 * h);
            }
        }
        LocalSlopes::new(out)
    }
}

/// The grid of poses the composed field is refitted on: θ in
/// [−θ_g, θ_g], r_s and r_k in [−r_g, r_g], `n` points on each axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RefitGrid {
    pub theta_rad: f64,
    pub r_m: f64,
    pub n: usize,
}

impl Default for RefitGrid {
    /// ±0.1 rad and ±5 mm, 7 points each (343 poses): the range of the
    /// hover experiments' offsets and inclinations (§3.A.1).
    fn default() -> Self {
        RefitGrid { theta_rad: 0.1, r_m: 0.005, n: 7 }
    }
}

impl RefitGrid {
    pub fn check(&self) -> Result<(), ArrayError> {
        for (what, v) in
            [("refit grid half-width in θ, rad", self.theta_rad), ("refit grid half-width in r, m", self.r_m)]
        {
            if !(v.is_finite() && v > 0.0) {
                return Err(invalid(what, "a finite positive number", v));
            }
        }
        if self.n < 3 {
            return Err(invalid("refit grid points per axis", "at least 3", self.n));
        }
        Ok(())
    }

    /// The poses, θ slowest.
    pub fn poses(&self) -> Vec<PlanePose> {
        let axis =
            |h: f64| -> Vec<f64> { (0..self.n).map(|i| -h + 2.0 * h * i as f64 / (self.n - 1) as f64).collect() };
        let (th, r) = (axis(self.theta_rad), axis(self.r_m));
        let mut out = Vec::with_capacity(self.n.pow(3));
        for &theta_rad in &th {
            for &r_s_m in &r {
                for &r_k_m in &r {
                    out.push(PlanePose { theta_rad, r_s_m, r_k_m });
                }
            }
        }
        out
    }
}

/// One refitted field of the array.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RefitField {
    /// `b_theta`, `b_s`, `b_k` (N·s/(J·rad), N·s/(J·m) or N·m·s/…) and the
    /// widths `sigma_theta` (rad), `sigma_s`, `sigma_k` (m; `null`:
    /// undamped), as in the coefficient file.
    pub params: std::collections::BTreeMap<String, Option<f64>>,
    /// RMS of (refit − composed) over the grid relative to the RMS of the
    /// composed field: how well Eq. (18) represents the array.
    pub rel_rms_residual: f64,
}

impl RefitField {
    fn field(&self) -> FieldEntry {
        FieldEntry { params: self.params.clone(), ..Default::default() }
    }
}

/// The array's refitted Eq. (18) fields.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[allow(non_snake_case)]
pub struct Refit {
    pub c_m_s: RefitField,
    pub c_L_s: RefitField,
    pub c_m_k: RefitField,
    pub c_L_k: RefitField,
}

impl Refit {
    /// The refitted b_θ, b_s, b_k of the four fields.
    pub fn field_slopes(&self) -> LocalSlopes {
        let f = |x: &RefitField| {
            let b = |n: &str| x.params.get(n).copied().flatten().unwrap_or(0.0);
            [b("b_theta"), b("b_s"), b("b_k")]
        };
        LocalSlopes::new([f(&self.c_m_s), f(&self.c_L_s), f(&self.c_m_k), f(&self.c_L_k)])
    }

    /// The four s-plane slopes of Eq. (3).
    pub fn slopes(&self) -> PlaneSlopes {
        self.field_slopes().plane_slopes()
    }

    /// The plane section of a coefficient file with these fields.
    pub fn plane_section(&self) -> PlaneSection {
        PlaneSection {
            c_m_s: Some(self.c_m_s.field()),
            c_L_s: Some(self.c_L_s.field()),
            c_m_k: Some(self.c_m_k.field()),
            c_L_k: Some(self.c_L_k.field()),
        }
    }
}

/// Fit one column of samples `y` at the model's coordinates `coords` (one
/// vector per coordinate: θ, r_s, r_k for Eq. 18; θx, r_x, θy, r_y for
/// Eq. 21) with the project's fit; widths fixed undamped when `linear`. A
/// field that is zero on the whole grid is zero.
pub(super) fn refit_field(
    coords: Vec<Vec<f64>>,
    y: Vec<f64>,
    field: pulses::Field,
    linear: bool,
    inclination_rad: f64,
) -> Result<RefitField, ArrayError> {
    let kind = ModelKind::of(field);
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
    let scale = rms(&y);
    if scale == 0.0 {
        let params = kind
            .param_names()
            .iter()
            .map(|p| (p.to_string(), if p.starts_with("sigma_") { None } else { Some(0.0) }))
            .collect();
        return Ok(RefitField { params, rel_rms_residual: 0.0 });
    }
    let data = FieldData {
        field,
        source_name: "the composed array field".into(),
        design: Design::new(kind, coords.clone(), y.clone(), None),
        exclusions: Exclusions::default(),
    };
    let opts = CouplingFitOptions {
        linear,
        scatter: false,
        errors_in_variables: false,
        pulse_correlations: false,
        ..Default::default()
    };
    let fit = fit_data(&data, &opts).map_err(|e| ArrayError::Fit {
        field: field.column(),
        inclination_rad,
        source: Box::new(e),
    })?;
    let model = |i: usize| match kind {
        ModelKind::Xy => fit.field.xy_field().eval(coords[0][i], coords[1][i], coords[2][i], coords[3][i]),
        _ => fit.field.plane_field().eval(coords[0][i], coords[1][i], coords[2][i]),
    };
    let resid: Vec<f64> = y.iter().enumerate().map(|(i, v)| model(i) - v).collect();
    Ok(RefitField { params: fit.field.params, rel_rms_residual: rms(&resid) / scale })
}

impl Array {
    /// Sample the composed field on `grid` and refit each plane field
    /// (widths fixed undamped when every one of the nozzle's widths is).
    pub fn refit(&self, grid: &RefitGrid) -> Result<Refit, ArrayError> {
        grid.check()?;
        let poses = grid.poses();
        let values: Vec<[f64; 4]> = poses.iter().map(|p| self.eval(p).plane()).collect();
        let linear = self.fields.is_linear();
        let th = self.geometry.inclination_rad;
        let col = |i: usize| values.iter().map(|v| v[i]).collect::<Vec<f64>>();
        let coords = || {
            vec![
                poses.iter().map(|p| p.theta_rad).collect(),
                poses.iter().map(|p| p.r_s_m).collect(),
                poses.iter().map(|p| p.r_k_m).collect(),
            ]
        };
        use pulses::Field as F;
        Ok(Refit {
            c_m_s: refit_field(coords(), col(0), F::CmS, linear, th)?,
            c_L_s: refit_field(coords(), col(1), F::ClS, linear, th)?,
            c_m_k: refit_field(coords(), col(2), F::CmK, linear, th)?,
            c_L_k: refit_field(coords(), col(3), F::ClK, linear, th)?,
        })
    }
}

/// The array craft's mass, inertia and laser.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ArrayCraft {
    pub mass_kg: f64,
    /// Transverse moment of inertia about the centre of mass, kg·m².
    pub inertia_transverse_kg_m2: f64,
    /// Axial moment of inertia, kg·m² ((N+1)·J_a + N·m·ρ² where the file
    /// has J_a; `null` otherwise, and the simulators take the transverse one).
    pub inertia_axial_kg_m2: Option<f64>,
    #[serde(rename = "pulse_energy_J")]
    pub pulse_energy_j: f64,
    #[serde(rename = "rep_rate_Hz")]
    pub rep_rate_hz: f64,
}

impl ArrayCraft {
    /// N + 1 copies of the file's craft: mass (N+1)·m, transverse inertia
    /// (N+1)·J + N·m·ρ²/2 (each nozzle's own inertia about its centre of
    /// mass plus the ring's parallel-axis term Σ m·(ρ·sin α_i)² = N·m·ρ²/2,
    /// N ≥ 2; the outer nozzles' tilt ignored),
    /// the file's repetition rate, and the pulse energy adapted to hover the
    /// array (§3.A.1), E = m·g/(c_m_z·f) with the array's c_m_z at the
    /// aligned pose: (N+1)·E_L when c_m_z is the constant hover value.
    /// The axial inertia is (N+1)·J_a + N·m·ρ² where the file has J_a.
    /// `mass_kg` and `inertia_kg_m2` replace the defaults.
    pub fn hover(
        file: &CoefficientFile,
        array: &Array,
        mass_kg: Option<f64>,
        inertia_kg_m2: Option<f64>,
    ) -> Result<Self, ArrayError> {
        const WHY: &str = "the array craft is N + 1 copies of the file's craft";
        let craft = file.require_craft(WHY)?;
        let laser = file.require_laser(WHY)?;
        let geometry = &array.geometry;
        let copies = geometry.n_outer as f64 + 1.0;
        for (what, v) in [("array mass, kg", mass_kg), ("array transverse inertia, kg·m²", inertia_kg_m2)] {
            if let Some(v) = v
                && !(v.is_finite() && v > 0.0)
            {
                return Err(invalid(what, "a finite positive number", v));
            }
        }
        let mass_kg = mass_kg.unwrap_or(copies * craft.mass_kg);
        let ring = geometry.n_outer as f64 * craft.mass_kg * geometry.radius_m.powi(2);
        let c_m_z = array.eval(&PlanePose::ALIGNED).c_m_z;
        if !(c_m_z.is_finite() && c_m_z > 0.0) {
            return Err(invalid("the array's c_m_z at the aligned pose, N·s/J", "a positive thrust", c_m_z));
        }
        Ok(ArrayCraft {
            mass_kg,
            inertia_transverse_kg_m2: inertia_kg_m2.unwrap_or(copies * craft.inertia_transverse_kg_m2 + 0.5 * ring),
            inertia_axial_kg_m2: craft.inertia_axial_kg_m2.map(|ja| copies * ja + ring),
            pulse_energy_j: mass_kg * G0_M_S2 / (c_m_z * laser.rep_rate_hz),
            rep_rate_hz: laser.rep_rate_hz,
        })
    }

    pub fn drive(&self) -> Drive {
        Drive {
            mass_kg: self.mass_kg,
            inertia_kg_m2: self.inertia_transverse_kg_m2,
            power_w: self.pulse_energy_j * self.rep_rate_hz,
        }
    }

    /// The analysis of Eqs. (3)–(16) for `slopes` on this craft.
    pub fn analyse(&self, slopes: &PlaneSlopes) -> Analysis {
        Analysis::new(slopes, &self.drive())
    }
}

/// The array as a coefficient file: the refitted plane fields (and the x/y
/// section, when given: `array_xy::RefitXy::xy_section`), the array craft and laser, and an axial field
/// c_m_z = c0 (the composed c_m_z at the aligned pose, undamped) when the
/// nozzle's file has one; without it the simulators take the hover value
/// m·g/P of the array craft, as for any typed-in file.
pub fn coefficient_file(array: &Array, refit: &Refit, xy: Option<XySection>, craft: &ArrayCraft) -> CoefficientFile {
    let axial = array.fields.axial_from_file.then(|| {
        let c0 = array.eval(&PlanePose::ALIGNED).c_m_z;
        AxialSection { c_m_z: Some(FieldEntry::from_axial(&AxialField { c0, ..Default::default() })) }
    });
    CoefficientFile {
        craft: Some(CraftSection {
            mass_kg: craft.mass_kg,
            inertia_transverse_kg_m2: craft.inertia_transverse_kg_m2,
            inertia_axial_kg_m2: craft.inertia_axial_kg_m2,
        }),
        laser: Some(LaserSection { pulse_energy_j: craft.pulse_energy_j, rep_rate_hz: craft.rep_rate_hz }),
        plane: Some(refit.plane_section()),
        xy,
        axial,
        ..CoefficientFile::new()
    }
}

#[cfg(test)]
#[path = "array_tests.rs"]
mod tests;
