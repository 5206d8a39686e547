//! The honeycomb array study of `fitcoupling array` (paper §4.1, Fig. 7):
//! the array of [`super::array`] at one design point against the single
//! nozzle, Fig. 7's claim checked, the spin-stabilised (lateral-only)
//! reading of §4.4, and δ and ε (Eqs. 8, 15) of the array craft over the
//! outer inclination with its optimum.
//!
//! **Optimum.** Among the scanned inclinations whose refitted craft rides
//! the beam (δ > 0, ε < 0), the one with the largest margin
//! min(√δ, −ε) (J⁻¹s⁻¹): with ε = (2/P)·μ₁ and √δ = (2/P)·(μ₁ − μ₂) it is
//! the distance of the two eigenvalues μ of Eq. (6) from both boundaries,
//! μ₁ = 0 (ε = 0) and μ₁ = μ₂ (δ = 0, where a Jordan block grows like
//! t·cos ωt), so it vanishes on either; −ε alone would favour δ → 0. When
//! none rides the beam, the one with the smallest growth rate κ = max Re λ. The beam-riding
//! inclinations are listed as the scan's runs of beam-riding points
//! `[first, last]` (to the scan's resolution).
//!
//! **Spin** (§4.4: "beam-riding reduces to the question of lateral
//! restoring impulses"). With the angular motion held by spin, θ ≈ 0 and
//! the lateral motion is m·r̈ = P·b_s^(m,s)·r in the s plane and
//! m·r̈ = P·b_k^(m,k)·r in the k plane: restoring when the slope is
//! negative, with ω = √(−P·b/m). The angular coefficients b_θ^(L,s),
//! b_s^(L,s), b_k^(L,k), which spin must overcome, are reported beside them.

use serde::Serialize;

use super::array::{
    Array, ArrayCraft, ArrayError, ArrayGeometry, LocalSlopes, NozzleFields, PlanePose, Refit, RefitGrid,
};
use super::array_xy::RefitXy;
use super::{Analysis, PlaneSlopes, Verdict};
use crate::coeffs::CoefficientFile;

/// What the study needs besides the coefficient file.
#[derive(Debug, Clone, PartialEq)]
pub struct ArrayOptions {
    /// The design point (its inclination is the one reported in full).
    pub geometry: ArrayGeometry,
    pub grid: RefitGrid,
    /// The array craft's mass, kg (default (N+1)·m, [`ArrayCraft::hover`]).
    pub mass_kg: Option<f64>,
    /// The array craft's transverse inertia, kg·m².
    pub inertia_kg_m2: Option<f64>,
    /// The outer inclinations of the scan, rad.
    pub scan_rad: Vec<f64>,
}

/// δ, ε and what follows, for one craft and one set of slopes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CraftCriteria {
    /// Eq. (8), J⁻²s⁻².
    pub delta: f64,
    /// Eq. (15), J⁻¹s⁻¹.
    pub epsilon: f64,
    pub verdict: Verdict,
    pub kappa_per_s: f64,
    pub period_s: Option<f64>,
}

impl CraftCriteria {
    fn of(a: &Analysis) -> Self {
        CraftCriteria {
            delta: a.delta,
            epsilon: a.epsilon,
            verdict: a.verdict,
            kappa_per_s: a.kappa_per_s,
            period_s: a.period_s,
        }
    }
}

/// The fitted single nozzle, as its file describes it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SingleNozzle {
    pub slopes: LocalSlopes,
    pub mass_kg: f64,
    pub inertia_transverse_kg_m2: f64,
    #[serde(rename = "power_W")]
    pub power_w: f64,
    pub criteria: CraftCriteria,
    /// `file` when the axial field is the file's, `hover` when it is
    /// c0 = m·g/P.
    pub c_m_z_source: &'static str,
    /// c_m_z at the aligned pose, N·s/J.
    pub c_m_z: f64,
}

/// The array at one outer inclination.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ArrayPoint {
    pub geometry: ArrayGeometry,
    pub craft: ArrayCraft,
    /// The refitted Eq. (18) fields.
    pub refit: Refit,
    /// δ, ε of the refitted slopes.
    pub criteria: CraftCriteria,
    /// The composed field's slopes at the aligned pose.
    pub local: LocalSlopes,
    /// δ, ε of the local slopes.
    pub criteria_local: CraftCriteria,
    /// c_m_z at the aligned pose, N·s/J.
    pub c_m_z: f64,
}

/// Fig. 7's claim, "enhanced restoring lateral impulse components".
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Claim {
    /// One outer nozzle's own c_m_s(θ_o, ρ, 0) at the aligned craft, N·s/J
    /// (< 0: towards the craft axis), and its two terms b_θ·θ_o and b_s·ρ
    /// for the fitted nozzle's slopes.
    pub outer_c_m_s: f64,
    pub outer_c_m_s_from_inclination: f64,
    pub outer_c_m_s_from_offset: f64,
    /// The net lateral impulse of the ring at the aligned craft, N·s/J
    /// (0 by symmetry).
    pub ring_c_m_s: f64,
    /// b_s^(m,s) of the single nozzle and of the array (refit), N·s/(J·m).
    pub b_s_m_single: f64,
    pub b_s_m_array: f64,
    /// b_θ^(m,s) of the single nozzle and of the array (refit), N·s/(J·rad).
    pub b_theta_m_single: f64,
    pub b_theta_m_array: f64,
    /// b_s^(m,s) of the same ring uninclined (θ_o = 0, refit), N·s/(J·m).
    pub b_s_m_uninclined: f64,
    /// The array's restoring slope b_s^(m,s) per joule is more negative
    /// (by more than 1e-6 relative) than the single nozzle's.
    pub restoring_enhanced: bool,
    /// … than the uninclined ring's: what the inclination itself does.
    pub restoring_enhanced_by_inclination: bool,
}

/// The lateral-only motion of a spin-held craft (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SpinHeld {
    /// b_s^(m,s), N·s/(J·m), and b_k^(m,k).
    pub b_s_m: f64,
    pub b_k_m: f64,
    /// Both negative: the spin-held craft oscillates about the beam.
    pub restoring: bool,
    /// √(−P·b_s^(m,s)/m), rad/s; `null` unless b_s^(m,s) < 0.
    pub omega_s_rad_per_s: Option<f64>,
    /// √(−P·b_k^(m,k)/m), rad/s; `null` unless b_k^(m,k) < 0.
    pub omega_k_rad_per_s: Option<f64>,
    /// The angular slopes: b_θ^(L,s) (N·m·s/(J·rad)), b_s^(L,s) and
    /// b_k^(L,k) (N·m·s/(J·m)).
    pub b_theta_l: f64,
    pub b_s_l: f64,
    pub b_k_l: f64,
}

impl SpinHeld {
    fn new(s: &LocalSlopes, power_w: f64, mass_kg: f64) -> Self {
        let omega = |b: f64| (b < 0.0).then(|| (-power_w * b / mass_kg).sqrt());
        SpinHeld {
            b_s_m: s.c_m_s.b_s,
            b_k_m: s.c_m_k.b_k,
            restoring: s.c_m_s.b_s < 0.0 && s.c_m_k.b_k < 0.0,
            omega_s_rad_per_s: omega(s.c_m_s.b_s),
            omega_k_rad_per_s: omega(s.c_m_k.b_k),
            b_theta_l: s.c_L_s.b_theta,
            b_s_l: s.c_L_s.b_s,
            b_k_l: s.c_L_k.b_k,
        }
    }
}

/// The spin-held reading of the single nozzle and the array (refit).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Spin {
    pub single: SpinHeld,
    pub array: SpinHeld,
}

/// One inclination of the scan.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ScanPoint {
    pub inclination_rad: f64,
    /// The refitted s-plane slopes.
    pub slopes: PlaneSlopes,
    pub delta: f64,
    pub epsilon: f64,
    pub verdict: Verdict,
    pub kappa_per_s: f64,
    /// δ, ε of the composed field's local slopes.
    pub delta_local: f64,
    pub epsilon_local: f64,
    pub verdict_local: Verdict,
    /// b_k^(m,k) of the refit, N·s/(J·m).
    pub b_k_m: f64,
    /// The largest relative RMS residual of the four refits.
    pub rel_rms_residual: f64,
}

/// The best inclination of the scan (module docs).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Optimum {
    /// `max-margin` (some inclination rides the beam) or `min-kappa` (none
    /// does).
    pub criterion: &'static str,
    pub inclination_rad: f64,
    /// min(√δ, −ε), J⁻¹s⁻¹ (module docs); `null` unless it rides the beam.
    pub margin: Option<f64>,
    pub delta: f64,
    pub epsilon: f64,
    pub kappa_per_s: f64,
    pub verdict: Verdict,
    /// Runs of beam-riding scan points, `[first, last]`, rad.
    pub beam_riding_rad: Vec<[f64; 2]>,
}

/// Everything `fitcoupling array` reports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ArrayStudy {
    pub single: SingleNozzle,
    pub array: ArrayPoint,
    /// The design point's composed field refitted with the x/y model of
    /// Eq. (21) ([`super::array_xy`]).
    pub array_xy: RefitXy,
    pub claim: Claim,
    pub spin: Spin,
    pub grid: RefitGrid,
    pub scan: Vec<ScanPoint>,
    /// `null` for an empty scan.
    pub optimum: Option<Optimum>,
}

/// The array of `fields` at `geometry`, refitted on `grid`, on its craft.
pub fn array_point(
    file: &CoefficientFile,
    fields: &NozzleFields,
    geometry: &ArrayGeometry,
    opts: &ArrayOptions,
) -> Result<(Array, ArrayPoint), ArrayError> {
    let array = Array::new(*fields, *geometry)?;
    let craft = ArrayCraft::hover(file, &array, opts.mass_kg, opts.inertia_kg_m2)?;
    let refit = array.refit(&opts.grid)?;
    let local = array.local_slopes();
    let point = ArrayPoint {
        geometry: *geometry,
        craft,
        criteria: CraftCriteria::of(&craft.analyse(&refit.slopes())),
        criteria_local: CraftCriteria::of(&craft.analyse(&local.plane_slopes())),
        refit,
        local,
        c_m_z: array.eval(&PlanePose::ALIGNED).c_m_z,
    };
    Ok((array, point))
}

fn scan_point(p: &ArrayPoint) -> ScanPoint {
    let r = &p.refit;
    let b_k_m = r.field_slopes().c_m_k.b_k;
    ScanPoint {
        inclination_rad: p.geometry.inclination_rad,
        slopes: r.slopes(),
        delta: p.criteria.delta,
        epsilon: p.criteria.epsilon,
        verdict: p.criteria.verdict,
        kappa_per_s: p.criteria.kappa_per_s,
        delta_local: p.criteria_local.delta,
        epsilon_local: p.criteria_local.epsilon,
        verdict_local: p.criteria_local.verdict,
        b_k_m,
        rel_rms_residual: [&r.c_m_s, &r.c_L_s, &r.c_m_k, &r.c_L_k]
            .iter()
            .map(|f| f.rel_rms_residual)
            .fold(0.0, f64::max),
    }
}

/// min(√δ, −ε) of a scan point (module docs).
pub fn margin(p: &ScanPoint) -> f64 {
    p.delta.max(0.0).sqrt().min(-p.epsilon)
}

/// The optimum of a scan (module docs); `None` when it is empty.
pub fn optimum(scan: &[ScanPoint]) -> Option<Optimum> {
    let rides = |p: &ScanPoint| p.verdict == Verdict::BeamRiding;
    let mut runs: Vec<[f64; 2]> = Vec::new();
    let mut open: Option<[f64; 2]> = None;
    for p in scan {
        match (&mut open, rides(p)) {
            (Some(run), true) => run[1] = p.inclination_rad,
            (None, true) => open = Some([p.inclination_rad; 2]),
            (Some(run), false) => {
                runs.push(*run);
                open = None;
            }
            (None, false) => {}
        }
    }
    runs.extend(open);
    let (criterion, best) = if scan.iter().any(rides) {
        ("max-margin", scan.iter().filter(|p| rides(p)).max_by(|a, b| margin(a).total_cmp(&margin(b)))?)
    } else {
        ("min-kappa", scan.iter().min_by(|a, b| a.kappa_per_s.total_cmp(&b.kappa_per_s))?)
    };
    Some(Optimum {
        criterion,
        inclination_rad: best.inclination_rad,
        margin: rides(best).then(|| margin(best)),
        delta: best.delta,
        epsilon: best.epsilon,
        kappa_per_s: best.kappa_per_s,
        verdict: best.verdict,
        beam_riding_rad: runs,
    })
}

/// The whole study of `file` (module docs).
pub fn study(file: &CoefficientFile, opts: &ArrayOptions) -> Result<ArrayStudy, ArrayError> {
    let fields = NozzleFields::from_file(file)?;
    let input = super::input_from_file(file)?;
    let single_slopes = fields.slopes();
    let single = SingleNozzle {
        slopes: single_slopes,
        mass_kg: input.drive.mass_kg,
        inertia_transverse_kg_m2: input.drive.inertia_kg_m2,
        power_w: input.drive.power_w,
        criteria: CraftCriteria::of(&Analysis::new(&single_slopes.plane_slopes(), &input.drive)),
        c_m_z_source: if fields.axial_from_file { "file" } else { "hover" },
        c_m_z: fields.axial.eval(0.0, 0.0),
    };
    let (array, point) = array_point(file, &fields, &opts.geometry, opts)?;
    let array_xy = array.refit_xy(&opts.grid)?;
    let g = &opts.geometry;
    let p = &fields.plane.c_m_s;
    let outer = if g.n_outer > 0 { p.eval(g.inclination_rad, g.radius_m, 0.0) } else { 0.0 };
    let refit_slopes = point.refit.slopes();
    let uninclined = array_point(file, &fields, &g.with_inclination(0.0), opts)?.1.refit.slopes().b_s_m;
    let more_negative = |x: f64, than: f64| x - than < -1e-6 * than.abs();
    let claim = Claim {
        outer_c_m_s: outer,
        outer_c_m_s_from_inclination: p.b_theta * g.inclination_rad,
        outer_c_m_s_from_offset: p.b_s * g.radius_m,
        ring_c_m_s: array.eval(&PlanePose::ALIGNED).c_m_s,
        b_s_m_single: p.b_s,
        b_s_m_array: refit_slopes.b_s_m,
        b_theta_m_single: p.b_theta,
        b_theta_m_array: refit_slopes.b_theta_m,
        b_s_m_uninclined: uninclined,
        restoring_enhanced: more_negative(refit_slopes.b_s_m, p.b_s),
        restoring_enhanced_by_inclination: more_negative(refit_slopes.b_s_m, uninclined),
    };
    let refit_local = point.refit.field_slopes();
    let spin = Spin {
        single: SpinHeld::new(&single_slopes, single.power_w, single.mass_kg),
        array: SpinHeld::new(&refit_local, point.craft.drive().power_w, point.craft.mass_kg),
    };
    let scan = opts
        .scan_rad
        .iter()
        .map(|&th| array_point(file, &fields, &g.with_inclination(th), opts).map(|(_, p)| scan_point(&p)))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(ArrayStudy { optimum: optimum(&scan), single, array: point, array_xy, claim, spin, grid: opts.grid, scan })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(inclination_rad: f64, verdict: Verdict, epsilon: f64, kappa_per_s: f64) -> ScanPoint {
        ScanPoint {
            inclination_rad,
            slopes: PlaneSlopes::from_array([0.0; 4]),
            delta: 1.0,
            epsilon,
            verdict,
            kappa_per_s,
            delta_local: 1.0,
            epsilon_local: epsilon,
            verdict_local: verdict,
            b_k_m: 0.0,
            rel_rms_residual: 0.0,
        }
    }

    #[test]
    fn the_optimum_is_the_most_negative_epsilon_that_rides_else_the_least_kappa() {
        use Verdict::*;
        // δ = 1 in every point: √δ = 1 caps the margin.
        let mut scan = [
            point(-0.1, UnstableDivergent, 1.0, 3.0),
            point(0.0, BeamRiding, -0.5, 0.0),
            point(0.1, BeamRiding, -0.8, 0.0),
            point(0.2, UnstableOscillatory, -5.0, 0.5),
            point(0.3, BeamRiding, -0.6, 0.0),
        ];
        let o = optimum(&scan).unwrap();
        assert_eq!((o.criterion, o.inclination_rad, o.margin), ("max-margin", 0.1, Some(0.8)));
        // A more negative ε next to δ = 0 is not a better margin.
        scan[4].epsilon = -3.0;
        scan[4].delta = 0.01;
        assert_eq!(optimum(&scan).unwrap().inclination_rad, 0.1);
        scan[4].delta = 1.0;
        assert_eq!(optimum(&scan).unwrap().margin, Some(1.0));
        assert_eq!(o.beam_riding_rad, vec![[0.0, 0.1], [0.3, 0.3]]);
        let none = [point(0.0, UnstableDivergent, 1.0, 2.0), point(0.1, UnstableOscillatory, -1.0, 0.7)];
        let o = optimum(&none).unwrap();
        assert_eq!((o.criterion, o.inclination_rad, o.beam_riding_rad.len(), o.margin), ("min-kappa", 0.1, 0, None));
        assert!(optimum(&[]).is_none());
    }
}
