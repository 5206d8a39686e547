//! Design margins (paper §4): what it would take for the craft to ride the
//! beam.
//!
//! Beam-riding is δ > 0 and ε < 0 (Eqs. 8, 15). Since
//! (a + d)² − δ = 4(ad − bc), this is δ > 0, ad − bc > 0 and a + d < 0, so
//! its boundaries are δ = 0 and ε = 0 (ad − bc = 0 with a + d < 0).
//!
//! * **One quantity at a time.** With the others at the file's values, a, b,
//!   c, d of Eq. (4) are polynomials in each of
//!   - each of the four s-plane slopes (degree 1: a = b_s^(m,s)/m,
//!     b = b_θ^(m,s)/m, c = b_s^(L,s)/J, d = b_θ^(L,s)/J), so δ is linear in
//!     b_θ^(m,s) and b_s^(L,s) and quadratic in b_s^(m,s) and b_θ^(L,s);
//!   - u = 1/m and v = 1/J (degree 1, u, v > 0);
//!   - the shift h of the centre of mass along the axis, with m and J held,
//!     through [`PlaneSlopes::with_com_shift`] (b linear, d quadratic in h,
//!     δ quartic).
//!
//!   The beam-riding values are then the intervals between the real roots
//!   of δ, ad − bc and a + d where all three have the right sign
//!   ([`super::roots`]): closed forms up to degree 2, bisection to the last
//!   bit between the roots of the derivative above.
//! * **The nearest beam-riding point** in the slopes' covariance metric,
//!   d_M(x) = √((x − x̂)ᵀ Σ⁻¹ (x − x̂)), over the span of Σ: along each ray
//!   x̂ + t·L·u (L·Lᵀ = Σ, |u| = 1) δ, ad − bc and a + d are polynomials in t,
//!   so the first t where the ray enters the region (or, for a beam-riding
//!   estimate, leaves it) is exact; the smallest over u is found by a seeded
//!   search over directions refined by Nelder–Mead.
//! * **P(beam-riding)** given the fit's uncertainty: the fraction of the
//!   seeded Monte Carlo draws of [`super::uncertainty::draws`] that ride the
//!   beam, the same number as [`super::uncertainty::propagate`]'s.

use nalgebra::{Matrix4, SymmetricEigen, Vector4};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::Serialize;

use super::roots::{Interval, Poly, PolyMatrix, RootsError};
use super::uncertainty::{self, UncertaintyOptions};
use super::{Analysis, CovarianceSource, Drive, PlaneSlopes, StabilityInput, Verdict};
use crate::coeffs::{CoefficientFile, CoeffsError};
use crate::units::G0_M_S2;

/// Why the margins could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DesignError {
    #[error(transparent)]
    Coeffs(#[from] CoeffsError),
    #[error("design margin of {quantity}: {source}")]
    Roots { quantity: &'static str, source: RootsError },
}

/// A quantity's value and the intervals of it over which the craft rides
/// the beam (the others fixed); `[lo, hi]`, `None` for an open end.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Margin {
    pub value: f64,
    pub beam_riding: Vec<Interval>,
}

impl Margin {
    /// `value` lies in one of the intervals.
    pub fn contains_value(&self) -> bool {
        self.beam_riding.iter().any(|[lo, hi]| lo.is_none_or(|l| l < self.value) && hi.is_none_or(|h| self.value < h))
    }
}

/// The margins of the four s-plane slopes, named as in `joint_covariance`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SlopeMargins {
    /// b_θ^(m,s), N·s/(J·rad).
    #[serde(rename = "c_m_s.b_theta")]
    pub b_theta_m: Margin,
    /// b_s^(m,s), N·s/(J·m).
    #[serde(rename = "c_m_s.b_s")]
    pub b_s_m: Margin,
    /// b_θ^(L,s), N·m·s/(J·rad).
    #[serde(rename = "c_L_s.b_theta")]
    pub b_theta_l: Margin,
    /// b_s^(L,s), N·m·s/(J·m).
    #[serde(rename = "c_L_s.b_s")]
    pub b_s_l: Margin,
}

impl SlopeMargins {
    /// In the order of [`PlaneSlopes::to_array`].
    pub fn as_array(&self) -> [&Margin; 4] {
        [&self.b_theta_m, &self.b_s_m, &self.b_theta_l, &self.b_s_l]
    }
}

/// Where the axial coupling c0 of the centre-of-mass transform comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum C0Source {
    /// `axial.c_m_z.params.c0` of the file.
    File,
    /// The hover value m·g/P (the file has no axial field).
    Hover,
}

/// The centre-of-mass shift's margin: `value` is 0 (the file's CoM).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ComMargin {
    #[serde(flatten)]
    pub margin: Margin,
    /// c_m_z at the origin used by the transform, N·s/J.
    pub c0: f64,
    pub c0_source: C0Source,
}

/// The margins of the craft's mass properties.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CraftMargins {
    pub mass_kg: Margin,
    pub inertia_transverse_kg_m2: Margin,
    /// Shift of the centre of mass along the symmetry axis (towards the
    /// apex), m, with m and J held.
    pub com_shift_m: ComMargin,
}

/// The four slopes, named as in `joint_covariance`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SlopeValues {
    #[serde(rename = "c_m_s.b_theta")]
    pub b_theta_m: f64,
    #[serde(rename = "c_m_s.b_s")]
    pub b_s_m: f64,
    #[serde(rename = "c_L_s.b_theta")]
    pub b_theta_l: f64,
    #[serde(rename = "c_L_s.b_s")]
    pub b_s_l: f64,
}

impl From<PlaneSlopes> for SlopeValues {
    fn from(s: PlaneSlopes) -> Self {
        SlopeValues { b_theta_m: s.b_theta_m, b_s_m: s.b_s_m, b_theta_l: s.b_theta_l, b_s_l: s.b_s_l }
    }
}

/// The nearest point of the boundary of the beam-riding region in the
/// slopes' covariance metric.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Nearest {
    /// The estimate rides the beam: the distance is how far it is from not
    /// riding it.
    pub inside: bool,
    /// Mahalanobis distance d_M from the estimate to the boundary; `None`
    /// when no point of the boundary lies in the span of Σ (some slopes
    /// exact).
    pub mahalanobis_distance: Option<f64>,
    /// The boundary point; `None` with the distance.
    pub slopes: Option<SlopeValues>,
    pub covariance_source: Option<CovarianceSource>,
}

/// The design margins of one craft.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DesignMargins {
    /// Verdict of the point estimate (Eqs. 8, 15).
    pub verdict: Verdict,
    pub delta: f64,
    pub epsilon: f64,
    pub slopes: SlopeMargins,
    pub craft: CraftMargins,
    /// `None` without a slope covariance.
    pub nearest: Option<Nearest>,
    /// P(beam-riding) from the Monte Carlo; `None` without a covariance.
    pub p_beam_riding: Option<f64>,
    pub mc_samples: Option<usize>,
    pub mc_seed: Option<u64>,
}

/// The axial coupling at the origin that the centre-of-mass transform
/// needs: the file's `axial.c_m_z.c0`, else the hover value m·g/P.
pub fn axial_c0(file: &CoefficientFile, drive: &Drive) -> Result<(f64, C0Source), CoeffsError> {
    match file.axial.as_ref().and_then(|a| a.c_m_z.as_ref()) {
        Some(f) => Ok((f.require("$.axial.c_m_z", "c0")?, C0Source::File)),
        None => Ok((drive.mass_kg * G0_M_S2 / drive.power_w, C0Source::Hover)),
    }
}

/// The margins of a coefficient file (what `stability` needs, plus
/// `axial.c_m_z.c0` for the centre of mass where the file has it).
pub fn from_file(file: &CoefficientFile, opts: &UncertaintyOptions) -> Result<DesignMargins, DesignError> {
    let input = super::input_from_file(file)?;
    let c0 = axial_c0(file, &input.drive)?;
    design(&input, c0, opts)
}

fn roots(quantity: &'static str) -> impl FnOnce(RootsError) -> DesignError {
    move |source| DesignError::Roots { quantity, source }
}

/// a, b, c, d with slope `i` (in the order of [`PlaneSlopes::to_array`]) as
/// the variable.
fn slope_family(s: &PlaneSlopes, drive: &Drive, i: usize) -> PolyMatrix {
    let x = s.to_array();
    let (um, uj) = (1.0 / drive.mass_kg, 1.0 / drive.inertia_kg_m2);
    let entry = |k: usize, scale: f64| if k == i { Poly::linear(0.0, scale) } else { Poly::constant(x[k] * scale) };
    PolyMatrix { a: entry(1, um), b: entry(0, um), c: entry(3, uj), d: entry(2, uj) }
}

/// Intervals of u > 0 mapped to 1/u, ascending.
fn reciprocal(iv: Vec<Interval>) -> Vec<Interval> {
    let mut out: Vec<Interval> = iv
        .into_iter()
        .map(|[lo, hi]| [Some(hi.map_or(0.0, |h| 1.0 / h)), lo.filter(|l| *l > 0.0).map(|l| 1.0 / l)])
        .collect();
    out.reverse();
    out
}

/// Each slope's margin, the others fixed.
pub fn slope_margins(s: &PlaneSlopes, drive: &Drive) -> Result<SlopeMargins, DesignError> {
    const NAMES: [&str; 4] = ["c_m_s.b_theta", "c_m_s.b_s", "c_L_s.b_theta", "c_L_s.b_s"];
    let x = s.to_array();
    let m = |i: usize| -> Result<Margin, DesignError> {
        Ok(Margin { value: x[i], beam_riding: slope_family(s, drive, i).beam_riding(None).map_err(roots(NAMES[i]))? })
    };
    Ok(SlopeMargins { b_theta_m: m(0)?, b_s_m: m(1)?, b_theta_l: m(2)?, b_s_l: m(3)? })
}

/// The margins of mass, transverse inertia and the centre-of-mass shift.
pub fn craft_margins(s: &PlaneSlopes, drive: &Drive, c0: (f64, C0Source)) -> Result<CraftMargins, DesignError> {
    let (um, uj) = (1.0 / drive.mass_kg, 1.0 / drive.inertia_kg_m2);
    // u = 1/m: a = b_s^(m)·u, b = b_θ^(m)·u.
    let mass = PolyMatrix {
        a: Poly::linear(0.0, s.b_s_m),
        b: Poly::linear(0.0, s.b_theta_m),
        c: Poly::constant(s.b_s_l * uj),
        d: Poly::constant(s.b_theta_l * uj),
    };
    // v = 1/J: c = b_s^(L)·v, d = b_θ^(L)·v.
    let inertia = PolyMatrix {
        a: Poly::constant(s.b_s_m * um),
        b: Poly::constant(s.b_theta_m * um),
        c: Poly::linear(0.0, s.b_s_l),
        d: Poly::linear(0.0, s.b_theta_l),
    };
    // The shift h of [`PlaneSlopes::with_com_shift`], term by term in h.
    let (bm, am, dl, cl) = (s.b_theta_m, s.b_s_m, s.b_theta_l, s.b_s_l);
    let com = PolyMatrix {
        a: Poly::constant(am * um),
        b: Poly::linear(bm, am).scale(um),
        c: Poly::linear(cl, am).scale(uj),
        d: Poly(vec![dl, cl + bm + c0.0, am]).scale(uj),
    };
    Ok(CraftMargins {
        mass_kg: Margin {
            value: drive.mass_kg,
            beam_riding: reciprocal(mass.beam_riding(Some(0.0)).map_err(roots("mass_kg"))?),
        },
        inertia_transverse_kg_m2: Margin {
            value: drive.inertia_kg_m2,
            beam_riding: reciprocal(inertia.beam_riding(Some(0.0)).map_err(roots("inertia_transverse_kg_m2"))?),
        },
        com_shift_m: ComMargin {
            margin: Margin { value: 0.0, beam_riding: com.beam_riding(None).map_err(roots("com_shift_m"))? },
            c0: c0.0,
            c0_source: c0.1,
        },
    })
}

/// The design margins: each quantity alone, the nearest beam-riding point
/// and P(beam-riding) when `input` has a covariance.
pub fn design(
    input: &StabilityInput,
    c0: (f64, C0Source),
    opts: &UncertaintyOptions,
) -> Result<DesignMargins, DesignError> {
    let (s, drive) = (&input.slopes, &input.drive);
    let an = Analysis::new(s, drive);
    let slopes = slope_margins(s, drive)?;
    let craft = craft_margins(s, drive, c0)?;
    let inside = an.verdict == Verdict::BeamRiding;
    let (nearest, p) = match input.covariance {
        Some(cov) => {
            let n = nearest(s, drive, &cov, inside)?;
            let draws = uncertainty::draws(s, cov, drive, opts);
            let riding = draws.filter(|d| d.verdict == Verdict::BeamRiding).count();
            let p = riding as f64 / opts.samples.max(2) as f64;
            (Some(Nearest { covariance_source: input.covariance_source, ..n }), Some(p))
        }
        None => (None, None),
    };
    let has_cov = input.covariance.is_some();
    Ok(DesignMargins {
        verdict: an.verdict,
        delta: an.delta,
        epsilon: an.epsilon,
        slopes,
        craft,
        nearest,
        p_beam_riding: p,
        mc_samples: has_cov.then_some(opts.samples.max(2)),
        mc_seed: has_cov.then_some(opts.seed),
    })
}

/// Seed of the search over directions (fixed: the result does not depend on
/// the Monte Carlo's seed).
const DIRECTION_SEED: u64 = 25;
/// Directions tried before the refinement.
const DIRECTIONS: usize = 2048;
/// Best directions refined by Nelder–Mead.
const REFINED: usize = 6;

/// The exact step t ≥ 0 along x̂ + t·w to the boundary of the region (in, or
/// out when `inside`); ∞ when the ray never crosses it.
fn step_to_boundary(x0: &[f64; 4], w: &[f64; 4], drive: &Drive, inside: bool) -> Result<f64, RootsError> {
    let (um, uj) = (1.0 / drive.mass_kg, 1.0 / drive.inertia_kg_m2);
    let e = |k: usize, scale: f64| Poly::linear(x0[k] * scale, w[k] * scale);
    let ray = PolyMatrix { a: e(1, um), b: e(0, um), c: e(3, uj), d: e(2, uj) };
    let iv = ray.beam_riding(Some(0.0))?;
    let t = if inside {
        iv.first().filter(|[lo, _]| *lo == Some(0.0)).map_or(Some(0.0), |[_, hi]| *hi)
    } else {
        iv.first().and_then(|[lo, _]| *lo)
    };
    Ok(t.unwrap_or(f64::INFINITY))
}

/// The nearest boundary point in the metric of `cov` (module docs).
fn nearest(s: &PlaneSlopes, drive: &Drive, cov: &[[f64; 4]; 4], inside: bool) -> Result<Nearest, DesignError> {
    let none = Nearest { inside, mahalanobis_distance: None, slopes: None, covariance_source: None };
    let eig = SymmetricEigen::new(Matrix4::from_fn(|i, j| 0.5 * (cov[i][j] + cov[j][i])));
    let top = eig.eigenvalues.iter().copied().fold(0.0, f64::max);
    // Columns √λ·v of the square root that span Σ.
    let basis: Vec<Vector4<f64>> = (0..4)
        .filter(|&k| top > 0.0 && eig.eigenvalues[k] > 1e-12 * top)
        .map(|k| eig.eigenvectors.column(k) * eig.eigenvalues[k].sqrt())
        .collect();
    if basis.is_empty() {
        return Ok(none);
    }
    let x0 = s.to_array();
    let dir = |u: &[f64]| -> [f64; 4] {
        let norm = u.iter().map(|v| v * v).sum::<f64>().sqrt();
        let w: Vector4<f64> = basis.iter().zip(u).map(|(b, c)| b * (c / norm)).sum();
        [w[0], w[1], w[2], w[3]]
    };
    let mut err = None;
    let mut f = |u: &[f64]| -> f64 {
        if u.iter().all(|v| *v == 0.0) {
            return f64::INFINITY;
        }
        step_to_boundary(&x0, &dir(u), drive, inside).unwrap_or_else(|e| {
            err = Some(e);
            f64::INFINITY
        })
    };
    let r = basis.len();
    let mut starts: Vec<Vec<f64>> = Vec::new();
    for k in 0..r {
        for sign in [1.0, -1.0] {
            starts.push((0..r).map(|j| if j == k { sign } else { 0.0 }).collect());
        }
    }
    let mut rng = ChaCha8Rng::seed_from_u64(DIRECTION_SEED);
    if r > 1 {
        starts.extend((0..DIRECTIONS).map(|_| (0..r).map(|_| rng.sample::<f64, _>(StandardNormal)).collect()));
    }
    let mut scored: Vec<(f64, Vec<f64>)> = starts.into_iter().map(|u| (f(&u), u)).collect();
    scored.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut best = scored[0].clone();
    if r > 1 {
        for (t, u) in scored.iter().take(REFINED).filter(|(t, _)| t.is_finite()) {
            let (tu, uu) = nelder_mead(&mut f, u, *t);
            if tu < best.0 {
                best = (tu, uu);
            }
        }
    }
    if let Some(e) = err {
        return Err(DesignError::Roots { quantity: "the nearest beam-riding point", source: e });
    }
    if !best.0.is_finite() {
        return Ok(none);
    }
    let w = dir(&best.1);
    let p = std::array::from_fn(|k| x0[k] + best.0 * w[k]);
    Ok(Nearest {
        inside,
        mahalanobis_distance: Some(best.0),
        slopes: Some(PlaneSlopes::from_array(p).into()),
        covariance_source: None,
    })
}

/// Nelder–Mead minimisation of `f` from `x0` (with f(x0) = `f0`): unit
/// directions, so an initial simplex of 0.1 along each axis; stops when the
/// values of the simplex agree to 1e-13 relative, or after 2000 steps.
fn nelder_mead(f: &mut impl FnMut(&[f64]) -> f64, x0: &[f64], f0: f64) -> (f64, Vec<f64>) {
    let n = x0.len();
    let norm = x0.iter().map(|v| v * v).sum::<f64>().sqrt();
    let start: Vec<f64> = x0.iter().map(|v| v / norm).collect();
    let mut simplex: Vec<(f64, Vec<f64>)> = vec![(f0, start.clone())];
    for k in 0..n {
        let mut p = start.clone();
        p[k] += 0.1;
        simplex.push((f(&p), p));
    }
    let lerp = |a: &[f64], b: &[f64], t: f64| -> Vec<f64> { a.iter().zip(b).map(|(x, y)| x + t * (y - x)).collect() };
    for _ in 0..2000 {
        simplex.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (lo, hi) = (simplex[0].0, simplex[n].0);
        if hi.is_finite() && hi - lo <= 1e-13 * lo.abs().max(f64::MIN_POSITIVE) {
            break;
        }
        let centroid: Vec<f64> =
            (0..n).map(|k| simplex[..n].iter().map(|(_, p)| p[k]).sum::<f64>() / n as f64).collect();
        let worst = simplex[n].1.clone();
        let refl = lerp(&centroid, &worst, -1.0);
        let fr = f(&refl);
        if fr < simplex[0].0 {
            let exp = lerp(&centroid, &worst, -2.0);
            let fe = f(&exp);
            simplex[n] = if fe < fr { (fe, exp) } else { (fr, refl) };
        } else if fr < simplex[n - 1].0 {
            simplex[n] = (fr, refl);
        } else {
            let con = lerp(&centroid, &worst, 0.5);
            let fc = f(&con);
            if fc < simplex[n].0 {
                simplex[n] = (fc, con);
            } else {
                let best = simplex[0].1.clone();
                for item in simplex.iter_mut().skip(1) {
                    let p = lerp(&best, &item.1, 0.5);
                    *item = (f(&p), p);
                }
            }
        }
    }
    simplex.sort_by(|a, b| a.0.total_cmp(&b.0));
    simplex.swap_remove(0)
}

#[cfg(test)]
#[path = "design_tests.rs"]
mod tests;
