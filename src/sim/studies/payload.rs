//! Payload and centre-of-mass study (paper §3.B.2, Fig. 4).
//!
//! A payload moves the centre of mass (CoM) along the symmetry axis by d
//! (body +z, towards the apex). The laser–matter interaction is unchanged, so
//! the impulses Δp, ΔL of a pulse are the same physical vectors; only the
//! reference point of the pose and of the angular impulse moves
//! (derivation: `docs/payload.md`):
//!
//! * the craft leans towards −s (the paper's convention, `docs/conventions.md`),
//!   n = −sin θ·s + cos θ·ẑ, so the new CoM at old + d·n has the offset
//!   r′ = r − d·sin θ along s (r_k and θ are unchanged): a field c(θ, r_s, r_k)
//!   of the old craft is c(θ, r′_s + d·sin θ, r_k) in the new coordinates;
//! * ΔL′ = ΔL − (d·n) × Δp about the new CoM; with c_L_s = ΔL·(s × ẑ)/E =
//!   −ΔL·k/E and c_L_k = ΔL·s/E this gives
//!   c_L_s′ = c_L_s + d·(cos θ·c_m_s + sin θ·c_m_z) and
//!   c_L_k′ = c_L_k + d·cos θ·c_m_k. The d·sin θ·c_m_z term is the inverted
//!   pendulum: thrust along ẑ acting below the raised CoM tips it further;
//! * m′ = m + M and, by the parallel-axis theorem,
//!   J′ = J + m·d² + J_p + M·(z_p − z_c − d)², with d = M·(z_p − z_c)/(m + M).
//!
//! Linearised at the origin (sin θ ≈ θ, cos θ ≈ 1, c_m_z ≈ c0):
//!
//! ```text
//!   b_θ^(m,s)′ = b_θ^(m,s) + d·b_s^(m,s)          b_s^(m,s)′ = b_s^(m,s)
//!   b_θ^(L,s)′ = b_θ^(L,s) + d·b_s^(L,s) + d·b_θ^(m,s) + d²·b_s^(m,s) + d·c0
//!   b_s^(L,s)′ = b_s^(L,s) + d·b_s^(m,s)
//! ```
//!
//! With the paper's b_θ^(m,s) < 0 and b_s^(m,s) < 0, raising the CoM (d > 0)
//! makes the inclination dependence of the lateral coupling more pronounced,
//! as §3.B.2 says.
//!
//! [`PayloadStudy::pendulum_scale`] multiplies the d·c0 term: 1 is the exact
//! transform; a thrust that falls with inclination, c_m_z = c0/(1 + (θ/σ_θ)²),
//! leaves the slope at the origin unchanged (c_m_z is even in θ) but gives
//! the secant 1/(1 + (θ_a/σ_θ)²) at an amplitude θ_a; 0 is a transform that
//! leaves the axial impulse out (`docs/payload.md`, "Reading Fig. 4").
//!
//! This is linear in (b, c0), so the slope covariance propagates exactly as
//! J·Σ·Jᵀ; δ and ε then get their uncertainties from
//! [`crate::stability::uncertainty::propagate`].

use super::{StudiesError, StudySetup, positive};
use crate::coupling::{AxialField, PlaneModel};
use crate::stability::uncertainty::{self, UncertaintyOptions};
use crate::stability::{Analysis, Drive, PlaneSlopes, Verdict};

/// Density of aluminium, kg/m³ (the paper's payload cylinder, Fig. 4).
pub const ALUMINIUM_KG_M3: f64 = 2700.0;

/// A rigid body on the symmetry axis: mass, transverse inertia about its own
/// CoM, and the CoM's height z above the aperture.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxialBody {
    pub mass_kg: f64,
    pub inertia_kg_m2: f64,
    pub com_z_m: f64,
}

impl AxialBody {
    /// A point mass at height z.
    pub fn point(mass_kg: f64, z_m: f64) -> Self {
        AxialBody { mass_kg, inertia_kg_m2: 0.0, com_z_m: z_m }
    }

    /// A solid cylinder of mass M and diameter D standing on a platform at
    /// z: height h = M/(ρ·π·D²/4), CoM at z + h/2, J = M·(3R² + h²)/12.
    pub fn cylinder(mass_kg: f64, diameter_m: f64, platform_z_m: f64, density_kg_m3: f64) -> Self {
        let r = 0.5 * diameter_m;
        let h = mass_kg / (density_kg_m3 * std::f64::consts::PI * r * r);
        AxialBody { mass_kg, inertia_kg_m2: mass_kg * (3.0 * r * r + h * h) / 12.0, com_z_m: platform_z_m + 0.5 * h }
    }
}

/// The craft with a payload.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Combined {
    pub body: AxialBody,
    /// CoM shift d = M·(z_p − z_c)/(m + M), m; exactly 0 for M = 0.
    pub shift_m: f64,
}

/// Combine a craft and a payload (parallel-axis theorem).
pub fn combine(craft: &AxialBody, payload: &AxialBody) -> Combined {
    let (m, mp) = (craft.mass_kg, payload.mass_kg);
    let dz = payload.com_z_m - craft.com_z_m;
    let d = mp * dz / (m + mp);
    let j = craft.inertia_kg_m2 + m * d * d + payload.inertia_kg_m2 + mp * (dz - d) * (dz - d);
    Combined { body: AxialBody { mass_kg: m + mp, inertia_kg_m2: j, com_z_m: craft.com_z_m + d }, shift_m: d }
}

/// The four plane coefficients c_m_s, c_L_s, c_m_k, c_L_k at one pose.
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(non_snake_case)]
pub struct PlaneCoefficients {
    pub c_m_s: f64,
    pub c_L_s: f64,
    pub c_m_k: f64,
    pub c_L_k: f64,
}

/// The exact transformed fields at the pose (θ, r′_s, r′_k) of the new CoM,
/// for a CoM shift d along the axis.
pub fn transformed_fields(
    plane: &PlaneModel,
    axial: &AxialField,
    shift_m: f64,
    theta_rad: f64,
    r_s_m: f64,
    r_k_m: f64,
) -> PlaneCoefficients {
    let (st, ct) = theta_rad.sin_cos();
    let r_old = r_s_m + shift_m * st;
    let r_abs = r_old.hypot(r_k_m);
    let cms = plane.c_m_s.eval(theta_rad, r_old, r_k_m);
    let cls = plane.c_L_s.eval(theta_rad, r_old, r_k_m);
    let cmk = plane.c_m_k.eval(theta_rad, r_old, r_k_m);
    let clk = plane.c_L_k.eval(theta_rad, r_old, r_k_m);
    let cmz = axial.eval(theta_rad, r_abs);
    PlaneCoefficients {
        c_m_s: cms,
        c_L_s: cls + shift_m * (ct * cms + st * cmz),
        c_m_k: cmk,
        c_L_k: clk + shift_m * ct * cmk,
    }
}

/// ∂b′/∂[b_θ^(m,s), b_s^(m,s), b_θ^(L,s), b_s^(L,s), c0] for a shift d.
pub fn slope_jacobian(d: f64) -> [[f64; 5]; 4] {
    [[1.0, d, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0, 0.0], [d, d * d, 1.0, d, d], [0.0, d, 0.0, 1.0, 0.0]]
}

/// The linearised slopes about a CoM shifted by d (module docs):
/// [`PlaneSlopes::with_com_shift`].
pub fn transform_slopes(s: &PlaneSlopes, c0: f64, d: f64) -> PlaneSlopes {
    s.with_com_shift(c0, d)
}

/// Σ′ = J·Σ·Jᵀ for the 5 inputs (4 slopes and c0).
pub fn transform_covariance(cov5: &[[f64; 5]; 5], d: f64) -> [[f64; 4]; 4] {
    let j = slope_jacobian(d);
    let mut out = [[0.0; 4]; 4];
    for (a, row) in out.iter_mut().enumerate() {
        for (b, v) in row.iter_mut().enumerate() {
            let mut acc = 0.0;
            for (k, jak) in j[a].iter().enumerate() {
                for (l, jbl) in j[b].iter().enumerate() {
                    acc += jak * cov5[k][l] * jbl;
                }
            }
            *v = acc;
        }
    }
    out
}

/// The payload study's inputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PayloadStudy {
    /// Height of the bare craft's CoM above the aperture, m.
    pub craft_com_z_m: f64,
    pub platform_z_m: f64,
    pub diameter_m: f64,
    pub density_kg_m3: f64,
    /// Factor F on the pendulum term d·c0 of b_θ^(L,s)′ (1: the exact
    /// transform; see the module docs for what F < 1 stands for).
    pub pendulum_scale: f64,
    /// Monte Carlo draws per payload mass for P(beam-riding).
    pub mc_samples: usize,
    pub seed: u64,
}

/// One payload mass.
#[derive(Debug, Clone, PartialEq)]
pub struct PayloadRow {
    pub payload_kg: f64,
    pub mass_kg: f64,
    pub inertia_kg_m2: f64,
    pub com_z_m: f64,
    pub shift_m: f64,
    pub slopes: PlaneSlopes,
    /// 1σ of the slopes, in the order of [`PlaneSlopes::to_array`].
    pub slopes_stderr: [f64; 4],
    pub delta: f64,
    pub delta_stderr: f64,
    pub epsilon: f64,
    pub epsilon_stderr: f64,
    /// Mean power that hovers the loaded craft, P′ = m′·g/c0, W.
    pub hover_power_w: f64,
    /// κ at the hover power, s⁻¹.
    pub kappa_per_s: f64,
    pub verdict: Verdict,
    /// P(beam-riding) from the propagated covariance (NaN without one).
    pub p_beam_riding: f64,
}

/// The 5×5 input covariance: the file's slope covariance and c0's variance
/// (zeros where the file gives none).
pub fn input_covariance(setup: &StudySetup) -> Option<[[f64; 5]; 5]> {
    if setup.covariance.is_none() && setup.c0_stderr.is_none() {
        return None;
    }
    let mut c = [[0.0; 5]; 5];
    if let Some(s) = setup.covariance {
        for i in 0..4 {
            c[i][..4].copy_from_slice(&s[i]);
        }
    }
    if let Some(se) = setup.c0_stderr {
        c[4][4] = se * se;
    }
    Some(c)
}

/// [`input_covariance`], or, where the file has none and `rel_stderr` > 0,
/// an ASSUMED one: each slope with 1σ = `rel_stderr`·|slope|, uncorrelated,
/// c0 exact (an illustration, to be stated beside the result). The flag says
/// whether it was assumed.
pub fn covariance_or_assumed(setup: &StudySetup, rel_stderr: f64) -> (Option<[[f64; 5]; 5]>, bool) {
    if let Some(c) = input_covariance(setup) {
        return (Some(c), false);
    }
    if rel_stderr.is_nan() || rel_stderr <= 0.0 {
        return (None, false);
    }
    let x = setup.slopes.to_array();
    let mut c = [[0.0; 5]; 5];
    for i in 0..4 {
        c[i][i] = (rel_stderr * x[i]).powi(2);
    }
    (Some(c), true)
}

/// The study's validated constants: the bare craft and the pendulum c0.
struct Prepared {
    craft: AxialBody,
    c0: f64,
    /// F·c0, the coefficient of the pendulum term.
    c0_pendulum: f64,
}

fn prepare(setup: &StudySetup, cfg: &PayloadStudy) -> Result<Prepared, StudiesError> {
    positive("diameter_m", cfg.diameter_m)?;
    positive("density_kg_m3", cfg.density_kg_m3)?;
    if !(cfg.pendulum_scale.is_finite() && cfg.pendulum_scale >= 0.0) {
        return Err(super::invalid("pendulum_scale", "a finite number ≥ 0", cfg.pendulum_scale));
    }
    for (what, v) in [("platform_z_m", cfg.platform_z_m), ("craft_com_z_m", cfg.craft_com_z_m)] {
        if !v.is_finite() {
            return Err(super::invalid(what, "a finite height", v));
        }
    }
    let c0 = setup.c0();
    positive("axial c_m_z c0 (hover needs thrust)", c0)?;
    let craft = AxialBody {
        mass_kg: setup.drive.mass_kg,
        inertia_kg_m2: setup.drive.inertia_kg_m2,
        com_z_m: cfg.craft_com_z_m,
    };
    Ok(Prepared { craft, c0, c0_pendulum: cfg.pendulum_scale * c0 })
}

impl Prepared {
    fn loaded(&self, cfg: &PayloadStudy, mp: f64) -> Result<Combined, StudiesError> {
        if !(mp.is_finite() && mp >= 0.0) {
            return Err(super::invalid("payload mass", "a finite non-negative mass", mp));
        }
        Ok(if mp == 0.0 {
            Combined { body: self.craft, shift_m: 0.0 }
        } else {
            combine(&self.craft, &AxialBody::cylinder(mp, cfg.diameter_m, cfg.platform_z_m, cfg.density_kg_m3))
        })
    }

    /// Slopes, drive and linear analysis of the craft loaded with `mp`.
    fn analyse(&self, setup: &StudySetup, comb: &Combined) -> (PlaneSlopes, Drive, Analysis) {
        let slopes = transform_slopes(&setup.slopes, self.c0_pendulum, comb.shift_m);
        let hover_power_w = comb.body.mass_kg * crate::units::G0_M_S2 / self.c0;
        let drive =
            Drive { mass_kg: comb.body.mass_kg, inertia_kg_m2: comb.body.inertia_kg_m2, power_w: hover_power_w };
        let an = Analysis::new(&slopes, &drive);
        (slopes, drive, an)
    }
}

/// Run the study for each payload mass.
pub fn study(
    setup: &StudySetup,
    cfg: &PayloadStudy,
    masses_kg: &[f64],
    cov5: Option<[[f64; 5]; 5]>,
) -> Result<Vec<PayloadRow>, StudiesError> {
    let prep = prepare(setup, cfg)?;
    // The fifth input of the slope map is F·c0: Var(F·c0) = F²·Var(c0).
    let cov5 = cov5.map(|mut c| {
        for row in c.iter_mut() {
            row[4] *= cfg.pendulum_scale;
        }
        for v in c[4].iter_mut() {
            *v *= cfg.pendulum_scale;
        }
        c
    });
    let mut rows = Vec::with_capacity(masses_kg.len());
    for &mp in masses_kg {
        let comb = prep.loaded(cfg, mp)?;
        let d = comb.shift_m;
        let (slopes, drive, an) = prep.analyse(setup, &comb);
        let (mut se, mut dse, mut ese, mut p) = ([0.0; 4], 0.0, 0.0, f64::NAN);
        if let Some(c5) = &cov5 {
            let c4 = transform_covariance(c5, d);
            for (i, s) in se.iter_mut().enumerate() {
                *s = c4[i][i].max(0.0).sqrt();
            }
            let u = uncertainty::propagate(
                &slopes,
                c4,
                &drive,
                &UncertaintyOptions { samples: cfg.mc_samples, seed: cfg.seed },
            );
            dse = u.delta.stderr;
            ese = u.epsilon.stderr;
            p = u.p_beam_riding;
        }
        rows.push(PayloadRow {
            payload_kg: mp,
            mass_kg: comb.body.mass_kg,
            inertia_kg_m2: comb.body.inertia_kg_m2,
            com_z_m: comb.body.com_z_m,
            shift_m: d,
            slopes,
            slopes_stderr: se,
            delta: an.delta,
            delta_stderr: dse,
            epsilon: an.epsilon,
            epsilon_stderr: ese,
            hover_power_w: drive.power_w,
            kappa_per_s: an.kappa_per_s,
            verdict: an.verdict,
            p_beam_riding: p,
        });
    }
    Ok(rows)
}

/// The payload mass that puts the loaded craft's CoM at `com_z_m`, by
/// bisection (z_CoM rises monotonically with the mass when the payload sits
/// above the bare CoM). `None` when the height cannot be reached: below the
/// bare CoM, or a platform below it.
pub fn payload_for_com_z(setup: &StudySetup, cfg: &PayloadStudy, com_z_m: f64) -> Result<Option<f64>, StudiesError> {
    let prep = prepare(setup, cfg)?;
    if !com_z_m.is_finite() {
        return Err(super::invalid("target centre-of-mass height", "a finite height", com_z_m));
    }
    let zc = prep.craft.com_z_m;
    if com_z_m == zc {
        return Ok(Some(0.0));
    }
    if com_z_m < zc || cfg.platform_z_m < zc {
        return Ok(None);
    }
    let z = |mp: f64| prep.loaded(cfg, mp).map(|c| c.body.com_z_m);
    let mut hi = prep.craft.mass_kg;
    while z(hi)? < com_z_m {
        hi *= 2.0;
        if hi > 1e6 * prep.craft.mass_kg {
            return Ok(None);
        }
    }
    let mut lo = 0.0;
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if z(mid)? < com_z_m { lo = mid } else { hi = mid }
    }
    Ok(Some(0.5 * (lo + hi)))
}

/// Where the criteria change along the CoM height, each edge refined by
/// bisection on the payload mass between the grid rows that bracket it.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Crossings {
    /// Heights z_CoM (m) where δ turns from negative to non-negative as the
    /// payload grows (the CoM rises when the platform is above the bare CoM).
    pub delta_turns_positive_com_z_m: Vec<f64>,
    /// z_CoM intervals (m) with the verdict `beam-riding` (δ ≥ 0, ε < 0); an
    /// interval open at the grid's end ends at the last row.
    pub beam_riding_com_z_m: Vec<(f64, f64)>,
}

/// Locate the criteria's edges on the rows of [`study`] (same inputs), in
/// the order of increasing payload mass.
pub fn crossings(setup: &StudySetup, cfg: &PayloadStudy, rows: &[PayloadRow]) -> Result<Crossings, StudiesError> {
    let prep = prepare(setup, cfg)?;
    let mut rows: Vec<&PayloadRow> = rows.iter().collect();
    rows.sort_by(|a, b| a.payload_kg.total_cmp(&b.payload_kg));
    let at = |mp: f64| -> Result<(f64, Analysis), StudiesError> {
        let comb = prep.loaded(cfg, mp)?;
        let (_, _, an) = prep.analyse(setup, &comb);
        Ok((comb.body.com_z_m, an))
    };
    // Bisection on the mass between two rows where `pred` differs; returns z
    // at the first mass where pred equals pred(hi).
    let edge = |mut lo: f64, mut hi: f64, pred: &dyn Fn(&Analysis) -> bool| -> Result<f64, StudiesError> {
        let want = pred(&at(hi)?.1);
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            if pred(&at(mid)?.1) == want { hi = mid } else { lo = mid }
        }
        Ok(at(hi)?.0)
    };
    let delta_pos = |a: &Analysis| a.delta >= 0.0;
    let riding = |a: &Analysis| a.verdict == Verdict::BeamRiding;
    let mut out = Crossings::default();
    let mut open: Option<f64> = None;
    for (i, r) in rows.iter().enumerate() {
        let is_riding = r.verdict == Verdict::BeamRiding;
        if i == 0 {
            if is_riding {
                open = Some(r.com_z_m);
            }
            continue;
        }
        let prev = rows[i - 1];
        if prev.delta < 0.0 && r.delta >= 0.0 {
            out.delta_turns_positive_com_z_m.push(edge(prev.payload_kg, r.payload_kg, &delta_pos)?);
        }
        let was_riding = prev.verdict == Verdict::BeamRiding;
        if is_riding != was_riding {
            let z = edge(prev.payload_kg, r.payload_kg, &riding)?;
            match open.take() {
                Some(start) => out.beam_riding_com_z_m.push((start, z)),
                None => open = Some(z),
            }
        }
    }
    if let (Some(start), Some(last)) = (open, rows.last()) {
        out.beam_riding_com_z_m.push((start, last.com_z_m));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::coupling::PlaneField;
    use crate::geometry::{Attitude, angular_from_plane, plane_basis, tilt_axis};
    use nalgebra::Vector3;

    fn paper_slopes() -> PlaneSlopes {
        PlaneSlopes {
            b_theta_m: -1.1459155902616463e-4,
            b_s_m: -4.0e-4,
            b_theta_l: -4.010704565915763e-6,
            b_s_l: 2.0e-5,
        }
    }

    #[test]
    fn point_mass_matches_hand_derivation() {
        // Craft m = 70 g, J = 0.1 g·m², CoM at 25 mm; a 70 g point mass at
        // 75 mm. By hand: d = 0.07·0.05/0.14 = 25 mm; the new CoM is at 50 mm;
        // J′ = 1e-4 + 0.07·0.025² + 0.07·0.025² = 1.875e-4 kg·m².
        let c =
            combine(&AxialBody { mass_kg: 0.07, inertia_kg_m2: 1e-4, com_z_m: 0.025 }, &AxialBody::point(0.07, 0.075));
        assert!((c.shift_m - 0.025).abs() < 1e-15);
        assert!((c.body.com_z_m - 0.05).abs() < 1e-15);
        assert!((c.body.inertia_kg_m2 - 1.875e-4).abs() < 1e-18);
        assert_eq!(c.body.mass_kg, 0.14);
        // Angular coupling by hand, d = 0.025 m, c0 = 2.49624e-4 N·s/J (hover at 2.75 kW):
        //   b_θ^(L)′ = b_θ^(L) + d·b_s^(L) + d·b_θ^(m) + d²·b_s^(m) + d·c0
        //            = −4.0107e-6 + 5.0e-7 − 2.8648e-6 − 2.5e-7 + 6.2406e-6 = −0.3849e-6
        //   b_s^(L)′ = 2e-5 + 0.025·(−4e-4) = 1.0e-5
        //   b_θ^(m)′ = −1.1459e-4 + 0.025·(−4e-4) = −1.2459e-4 (more pronounced)
        let c0 = 0.07 * 9.80665 / 2750.0;
        let t = transform_slopes(&paper_slopes(), c0, 0.025);
        assert!((t.b_theta_l + 0.3849e-6).abs() < 0.0001e-6, "{}", t.b_theta_l);
        assert!((t.b_s_l - 1.0e-5).abs() < 1e-18);
        assert!((t.b_theta_m + 1.2459e-4).abs() < 0.0001e-4);
        assert_eq!(t.b_s_m, -4.0e-4);
    }

    #[test]
    fn zero_shift_is_exactly_the_original() {
        let s = paper_slopes();
        assert_eq!(transform_slopes(&s, 2.5e-4, 0.0), s);
        let craft = AxialBody { mass_kg: 0.07, inertia_kg_m2: 1e-4, com_z_m: 0.025 };
        let c = combine(&craft, &AxialBody::cylinder(0.0, 0.02, 0.07, ALUMINIUM_KG_M3));
        assert_eq!(c.shift_m, 0.0);
        assert_eq!(c.body, craft);
    }

    /// The scalar transform agrees with the 3D vectors ΔL′ = ΔL − (d·n) × Δp,
    /// and its slopes at the origin are the linearised ones.
    #[test]
    fn exact_fields_agree_with_vector_algebra_and_linearisation() {
        let plane = PlaneModel {
            c_m_s: PlaneField {
                b_theta: -1.1e-4,
                b_s: -4e-4,
                sigma_theta: Some(0.2),
                sigma_s: Some(0.01),
                ..Default::default()
            },
            c_L_s: PlaneField { b_theta: -4e-6, b_s: 2e-5, sigma_s: Some(0.015), ..Default::default() },
            c_m_k: PlaneField { b_k: -4e-4, ..Default::default() },
            c_L_k: PlaneField { b_k: 4e-5, ..Default::default() },
        };
        let axial = AxialField { c0: 2.5e-4, sigma_theta: Some(0.3), sigma_r: Some(0.02), ..Default::default() };
        let d = 0.031;
        let (theta, rs, rk, phi) = (0.17, 0.004, -0.002, 0.6);
        let got = transformed_fields(&plane, &axial, d, theta, rs, rk);
        // Vector path: old pose, old impulses, moved reference point.
        // The new CoM's offset from the beam, computed from the lab vectors.
        let (s, k) = plane_basis(phi);
        let n = Attitude::axis_from_theta_phi(theta, phi);
        let com_old = Vector3::new(0.0123, -0.004, 0.06);
        let com_new = com_old + d * n;
        let beam = com_old - (rs + d * theta.sin()) * s - rk * k;
        let off = com_new - beam;
        assert!((off.dot(&s) - rs).abs() < 1e-15 && (off.dot(&k) - rk).abs() < 1e-15);
        assert!((Attitude::from_axis(&n).phi_rad - phi).abs() < 1e-14);
        let r_old = (com_old - beam).dot(&s);
        let cms = plane.c_m_s.eval(theta, r_old, rk);
        let dp = cms * s + plane.c_m_k.eval(theta, r_old, rk) * k + axial.eval(theta, r_old.hypot(rk)) * Vector3::z();
        let dl = angular_from_plane(plane.c_L_s.eval(theta, r_old, rk), plane.c_L_k.eval(theta, r_old, rk), phi);
        let dl_new = dl - (d * n).cross(&dp);
        assert!((got.c_L_s - dl_new.dot(&tilt_axis(&s))).abs() < 1e-18);
        assert!((got.c_L_k - dl_new.dot(&tilt_axis(&k))).abs() < 1e-18);
        assert!((got.c_m_s - cms).abs() < 1e-15 * cms.abs());
        // Slopes at the origin by central differences.
        let h = 1e-7;
        let f = |th: f64, r: f64| transformed_fields(&plane, &axial, d, th, r, 0.0);
        let s0 = PlaneSlopes {
            b_theta_m: plane.c_m_s.b_theta,
            b_s_m: plane.c_m_s.b_s,
            b_theta_l: plane.c_L_s.b_theta,
            b_s_l: plane.c_L_s.b_s,
        };
        let lin = transform_slopes(&s0, axial.c0, d);
        let num_th_l = (f(h, 0.0).c_L_s - f(-h, 0.0).c_L_s) / (2.0 * h);
        let num_s_l = (f(0.0, h).c_L_s - f(0.0, -h).c_L_s) / (2.0 * h);
        let num_th_m = (f(h, 0.0).c_m_s - f(-h, 0.0).c_m_s) / (2.0 * h);
        assert!((num_th_l - lin.b_theta_l).abs() < 1e-9 * lin.b_theta_l.abs().max(1e-6));
        assert!((num_s_l - lin.b_s_l).abs() < 1e-9 * lin.b_s_l.abs());
        assert!((num_th_m - lin.b_theta_m).abs() < 1e-9 * lin.b_theta_m.abs());
    }

    #[test]
    fn covariance_transform_is_exact_for_linear_map() {
        // With d = 0 the covariance is unchanged; with only c0 uncertain,
        // Var b_θ^(L)′ = d²·Var c0.
        let mut c5 = [[0.0; 5]; 5];
        c5[4][4] = 4e-10;
        let c4 = transform_covariance(&c5, 0.02);
        assert!((c4[2][2] - 0.02 * 0.02 * 4e-10).abs() < 1e-25);
        assert_eq!(c4[0][0], 0.0);
        let mut e = [[0.0; 5]; 5];
        for (i, row) in e.iter_mut().enumerate().take(4) {
            row[i] = (i + 1) as f64;
        }
        let c4 = transform_covariance(&e, 0.0);
        for (i, row) in c4.iter().enumerate() {
            assert_eq!(row[i], (i + 1) as f64);
        }
    }

    fn fixture_setup() -> StudySetup {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/paper_eq19.json");
        StudySetup::from_file(&crate::io::json::read_coefficients(&path).unwrap()).unwrap()
    }

    fn fig4(pendulum_scale: f64) -> PayloadStudy {
        PayloadStudy {
            craft_com_z_m: 0.025,
            platform_z_m: 0.07,
            diameter_m: 0.02,
            density_kg_m3: ALUMINIUM_KG_M3,
            pendulum_scale,
            mc_samples: 0,
            seed: 1,
        }
    }

    /// The pendulum term from first principles: a purely vertical impulse
    /// through the old CoM of a tilted craft, referred to a CoM raised by d
    /// along the axis, turns the axis further from the vertical (θ grows),
    /// and the transform's c_L_s′ = d·sin θ·c0 is that angular impulse.
    #[test]
    fn pendulum_term_tips_a_raised_com_further() {
        use nalgebra::Rotation3;
        let (theta, phi, d, c0) = (0.12, -0.8, 0.03, 2.5e-4);
        let n = Attitude::axis_from_theta_phi(theta, phi);
        // Angular impulse about the new CoM Q′ = Q + d·n of Δp = c0·ẑ at Q.
        let dl = (-d * n).cross(&(c0 * Vector3::z()));
        let turned = Rotation3::from_scaled_axis(dl * 1e-3) * n;
        let a = Attitude::from_axis(&turned);
        assert!(a.theta_rad > theta, "a raised CoM above the thrust must tip further");
        assert!((a.phi_rad - phi).abs() < 1e-9, "in its own plane of inclination");
        let plane = PlaneModel::default();
        let axial = AxialField { c0, ..Default::default() };
        let got = transformed_fields(&plane, &axial, d, theta, 0.0, 0.0);
        assert!(got.c_L_s > 0.0);
        assert!((got.c_L_s - dl.norm()).abs() < 1e-15 * dl.norm().max(1e-30) + 1e-20);
        assert!((got.c_L_s - d * theta.sin() * c0).abs() < 1e-20);
    }

    /// A thrust that falls with inclination, c_m_z = c0/(1+(θ/σ_θ)²), is even
    /// in θ: the slopes at the origin are those of a constant c0, and the
    /// pendulum torque's secant at an amplitude θ_a is F·d·c0 with
    /// F = 1/(1+(θ_a/σ_θ)²) (what `pendulum_scale` stands for).
    #[test]
    fn falling_thrust_leaves_origin_slopes_and_sets_the_secant_scale() {
        let plane = PlaneModel {
            c_m_s: PlaneField { b_theta: -1.1e-4, b_s: -4e-4, ..Default::default() },
            c_L_s: PlaneField { b_theta: -4e-6, b_s: 2e-5, ..Default::default() },
            ..Default::default()
        };
        let (d, c0, sig) = (0.04, 2.5e-4, 0.05);
        let falling = AxialField { c0, sigma_theta: Some(sig), ..Default::default() };
        let constant = AxialField { c0, ..Default::default() };
        let h = 1e-6;
        let slope = |ax: &AxialField| {
            (transformed_fields(&plane, ax, d, h, 0.0, 0.0).c_L_s
                - transformed_fields(&plane, ax, d, -h, 0.0, 0.0).c_L_s)
                / (2.0 * h)
        };
        let (sf, sc) = (slope(&falling), slope(&constant));
        assert!((sf - sc).abs() < 1e-6 * sc.abs(), "{sf} vs {sc}");
        // Pendulum part alone (no lateral fields): secant at θ_a = σ_θ.
        let bare = PlaneModel::default();
        let th = sig;
        let secant = transformed_fields(&bare, &falling, d, th, 0.0, 0.0).c_L_s / th;
        let f = 1.0 / (1.0 + (th / sig).powi(2));
        assert!((secant - f * d * c0 * th.sin() / th).abs() < 1e-15, "{secant}");
        // and the study's scaled slope is the linear one with F·c0.
        let s0 = paper_slopes();
        let t = transform_slopes(&s0, f * c0, d);
        let t1 = transform_slopes(&s0, c0, d);
        assert!((t1.b_theta_l - t.b_theta_l - (1.0 - f) * d * c0).abs() < 1e-20);
        assert_eq!((t.b_theta_m, t.b_s_m, t.b_s_l), (t1.b_theta_m, t1.b_s_m, t1.b_s_l));
    }

    #[test]
    fn payload_for_com_z_inverts_the_combination() {
        let setup = fixture_setup();
        let cfg = fig4(1.0);
        let mp = payload_for_com_z(&setup, &cfg, 0.065).unwrap().unwrap();
        let craft = AxialBody { mass_kg: 0.07, inertia_kg_m2: 1e-4, com_z_m: 0.025 };
        let c = combine(&craft, &AxialBody::cylinder(mp, 0.02, 0.07, ALUMINIUM_KG_M3));
        assert!((c.body.com_z_m - 0.065).abs() < 1e-12, "{}", c.body.com_z_m);
        assert_eq!(payload_for_com_z(&setup, &cfg, 0.025).unwrap(), Some(0.0));
        assert_eq!(payload_for_com_z(&setup, &cfg, 0.02).unwrap(), None);
        assert!(payload_for_com_z(&setup, &fig4(-1.0), 0.065).is_err());
    }

    /// The edges are zeros of δ (and ε) to bisection accuracy, whatever the
    /// grid; the exact transform has δ ≥ 0 only where ε > 0 already (no
    /// window), a halved pendulum term opens one.
    #[test]
    fn crossings_are_the_zeros_of_the_criteria() {
        let setup = fixture_setup();
        let masses: Vec<f64> = (0..=60).map(|i| 0.005 * i as f64).collect();
        for (scale, windows) in [(1.0, 0), (0.5, 1)] {
            let cfg = fig4(scale);
            let rows = study(&setup, &cfg, &masses, None).unwrap();
            let x = crossings(&setup, &cfg, &rows).unwrap();
            assert_eq!(x.delta_turns_positive_com_z_m.len(), 1, "{x:?}");
            assert_eq!(x.beam_riding_com_z_m.len(), windows, "{x:?}");
            let z0 = x.delta_turns_positive_com_z_m[0];
            let row_at = |z: f64| {
                let mp = payload_for_com_z(&setup, &cfg, z).unwrap().unwrap();
                study(&setup, &cfg, &[mp], None).unwrap().remove(0)
            };
            assert!(row_at(z0 - 1e-9).delta < 0.0 && row_at(z0 + 1e-9).delta >= 0.0);
            // A finer grid finds the same edge.
            let fine: Vec<f64> = (0..=600).map(|i| 0.0005 * i as f64).collect();
            let xf = crossings(&setup, &cfg, &study(&setup, &cfg, &fine, None).unwrap()).unwrap();
            assert!((xf.delta_turns_positive_com_z_m[0] - z0).abs() < 1e-9);
            for (lo, hi) in &x.beam_riding_com_z_m {
                assert!(row_at(lo + 1e-9).verdict == Verdict::BeamRiding);
                assert!(row_at(lo - 1e-9).verdict != Verdict::BeamRiding);
                assert!(row_at(hi - 1e-9).verdict == Verdict::BeamRiding);
                assert!(row_at(hi + 1e-9).verdict != Verdict::BeamRiding);
            }
        }
    }
}
