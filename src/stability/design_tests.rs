//! Tests of the design margins ([`super`]): the δ = 0 and ε = 0 boundaries
//! against their closed forms, an independent dense scan of the criteria,
//! and the nearest beam-riding point against its definition.

use std::path::Path;

use super::*;
use crate::stability::{FlightMatrix, input_from_file};
use crate::units::*;

fn fixture(name: &str) -> CoefficientFile {
    crate::io::json::read_coefficients(&Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures").join(name)).unwrap()
}

fn opts() -> UncertaintyOptions {
    UncertaintyOptions { samples: 4000, seed: 5 }
}

fn close(x: Option<f64>, want: f64, rel: f64) -> bool {
    x.is_some_and(|x| (x - want).abs() <= rel * want.abs())
}

/// Beam-riding by Eqs. (8), (15) through [`Analysis`], the independent path.
fn rides(s: &PlaneSlopes, drive: &Drive) -> bool {
    Analysis::new(s, drive).verdict == Verdict::BeamRiding
}

fn inside(iv: &[Interval], x: f64) -> bool {
    iv.iter().any(|[lo, hi]| lo.is_none_or(|l| l < x) && hi.is_none_or(|h| x < h))
}

/// Over `n` points of [lo, hi], membership in `iv` equals `f` except within
/// `tol` of an end; every interval that meets [lo, hi] holds a point.
fn scan_agrees(iv: &[Interval], lo: f64, hi: f64, n: usize, tol: f64, f: impl Fn(f64) -> bool, what: &str) {
    let ends: Vec<f64> = iv.iter().flat_map(|[a, b]| [*a, *b]).flatten().collect();
    let mut hits = vec![0usize; iv.len()];
    for k in 0..n {
        let x = lo + (hi - lo) * k as f64 / (n - 1) as f64;
        if ends.iter().any(|e| (x - e).abs() <= tol) {
            continue;
        }
        assert_eq!(inside(iv, x), f(x), "{what}: scan at {x:e} disagrees with {iv:?}");
        if let Some(i) = iv.iter().position(|[a, b]| a.is_none_or(|l| l < x) && b.is_none_or(|h| x < h)) {
            hits[i] += 1;
        }
    }
    for (i, [a, b]) in iv.iter().enumerate() {
        if a.is_none_or(|a| a < hi) && b.is_none_or(|b| b > lo) {
            assert!(hits[i] > 0, "{what}: interval {i} {:?} not seen by the scan", iv[i]);
        }
    }
}

#[test]
fn eq19_b_theta_m_margin_is_the_closed_form_and_the_issue_number() {
    // b_θ^(m,s) = B alone: δ = (a−d)² + 4·(B/m)·c > 0 ⇔ B > −(a−d)²·m/(4c)
    // (c > 0), ε < 0 ⇔ ad − (B/m)·c > 0 ⇔ B < a·d·m/c, a + d < 0 fixed.
    let input = input_from_file(&fixture("paper_eq19.json")).unwrap();
    let (s, dr) = (input.slopes, input.drive);
    let (m, j) = (dr.mass_kg, dr.inertia_kg_m2);
    let (a, c, d) = (s.b_s_m / m, s.b_s_l / j, s.b_theta_l / j);
    let d0 = -(a - d).powi(2) * m / (4.0 * c);
    let e0 = a * d * m / c;
    let mg = slope_margins(&s, &dr).unwrap();
    assert_eq!(mg.b_theta_m.value, s.b_theta_m);
    assert_eq!(mg.b_theta_m.beam_riding.len(), 1);
    let [lo, hi] = mg.b_theta_m.beam_riding[0];
    assert!(close(lo, d0, 1e-13) && close(hi, e0, 1e-13), "{lo:?} {hi:?} vs {d0:e} {e0:e}");
    // The margin of the Eq. 19 craft: −1.035e-4 N·s/(J·rad) already rides the beam, −1.146e-4 does not.
    assert_eq!(format!("{:.3e}", lo.unwrap()), "-1.035e-4");
    assert!(!mg.b_theta_m.contains_value());
    assert!(rides(&PlaneSlopes { b_theta_m: -1.035e-4, ..s }, &dr));
    assert!(!rides(&PlaneSlopes { b_theta_m: -1.036e-4, ..s }, &dr));
    // In the paper's units: −1.8064 N/(MW·deg) instead of −2 (by hand:
    // (a−d)² = 1.182862e-3 J⁻²s⁻², ×m/(4c) = 1.035004e-4, ×1e6·π/180).
    assert!((si_to_n_per_mw_deg(lo.unwrap()) + 1.80642).abs() < 2e-5, "{}", si_to_n_per_mw_deg(lo.unwrap()));
}

/// The closed-form roots in slope i of δ (Eq. 8) and of ad − bc (ε = 0),
/// the others fixed (module docs of `super`).
fn closed_form_ends(s: &PlaneSlopes, dr: &Drive, i: usize) -> Vec<f64> {
    let (m, j) = (dr.mass_kg, dr.inertia_kg_m2);
    let (a, b, c, d) = (s.b_s_m / m, s.b_theta_m / m, s.b_s_l / j, s.b_theta_l / j);
    let sq = |x: f64| if x >= 0.0 { vec![x.sqrt(), -x.sqrt()] } else { vec![] };
    match i {
        // B: δ = (a−d)² + 4(B/m)c, det = ad − (B/m)c.
        0 => vec![-(a - d).powi(2) * m / (4.0 * c), a * d * m / c],
        // A = α·m: δ = (α−d)² + 4bc → α = d ± √(−4bc); det = αd − bc → α = bc/d.
        1 => sq(-4.0 * b * c).into_iter().map(|r| (d + r) * m).chain([b * c / d * m]).collect(),
        // D = δ'·J: symmetric in a ↔ d.
        2 => sq(-4.0 * b * c).into_iter().map(|r| (a + r) * j).chain([b * c / a * j]).collect(),
        // C: δ = (a−d)² + 4b(C/J), det = ad − b(C/J).
        _ => vec![-(a - d).powi(2) * j / (4.0 * b), a * d * j / b],
    }
}

#[test]
fn slope_margins_end_at_the_closed_form_roots_and_agree_with_a_dense_scan() {
    for name in ["paper_eq19.json", "truth_beam_riding.json"] {
        let input = input_from_file(&fixture(name)).unwrap();
        let (s, dr) = (input.slopes, input.drive);
        let mg = slope_margins(&s, &dr).unwrap();
        let x = s.to_array();
        for (i, margin) in mg.as_array().into_iter().enumerate() {
            let want = closed_form_ends(&s, &dr, i);
            let ends: Vec<f64> = margin.beam_riding.iter().flat_map(|[a, b]| [*a, *b]).flatten().collect();
            assert!(!ends.is_empty(), "{name} slope {i}: no finite end");
            for e in &ends {
                assert!(
                    want.iter().any(|w| (e - w).abs() <= 1e-12 * w.abs()),
                    "{name} slope {i}: end {e:e} not in {want:?}"
                );
            }
            // An independent scan of Analysis over ±60·|value| and past every end.
            let span = ends.iter().map(|e| (e - x[i]).abs()).fold(60.0 * x[i].abs(), f64::max);
            let f = |v: f64| {
                let mut y = x;
                y[i] = v;
                rides(&PlaneSlopes::from_array(y), &dr)
            };
            let what = format!("{name} slope {i}");
            scan_agrees(&margin.beam_riding, x[i] - 1.5 * span, x[i] + 1.5 * span, 200_001, 1e-9 * span, f, &what);
            assert_eq!(margin.contains_value(), rides(&s, &dr));
        }
    }
    // The intervals, by hand from the closed forms: Eq. 19's b_s^(m,s) rides
    // the beam for two separate ranges (δ's two roots and ε's one).
    let input = input_from_file(&fixture("paper_eq19.json")).unwrap();
    let mg = slope_margins(&input.slopes, &input.drive).unwrap();
    let iv = &mg.b_s_m.beam_riding;
    assert_eq!(iv.len(), 2, "{iv:?}");
    assert_eq!((iv[0][0], iv[1][1].is_some()), (None, true));
}

#[test]
fn craft_margins_agree_with_a_dense_scan() {
    for name in ["paper_eq19.json", "truth_beam_riding.json"] {
        let file = fixture(name);
        let input = input_from_file(&file).unwrap();
        let (s, dr) = (input.slopes, input.drive);
        let c0 = axial_c0(&file, &dr).unwrap();
        let cm = craft_margins(&s, &dr, c0).unwrap();
        let m = dr.mass_kg;
        let f = |v: f64| rides(&s, &Drive { mass_kg: v, ..dr });
        scan_agrees(&cm.mass_kg.beam_riding, 1e-4 * m, 30.0 * m, 200_001, 1e-9 * m, f, &format!("{name} mass"));
        let j = dr.inertia_kg_m2;
        let f = |v: f64| rides(&s, &Drive { inertia_kg_m2: v, ..dr });
        let what = format!("{name} inertia");
        scan_agrees(&cm.inertia_transverse_kg_m2.beam_riding, 1e-4 * j, 30.0 * j, 200_001, 1e-9 * j, f, &what);
        let f = |h: f64| rides(&s.with_com_shift(c0.0, h), &dr);
        let what = format!("{name} CoM");
        scan_agrees(&cm.com_shift_m.margin.beam_riding, -0.2, 0.2, 200_001, 1e-12, f, &what);
        assert_eq!(cm.mass_kg.contains_value(), rides(&s, &dr));
        assert_eq!(cm.com_shift_m.margin.contains_value(), rides(&s, &dr));
    }
    // Eq. 19: without an axial field c0 is the hover value m·g/P; the
    // truth file has its own c0.
    let dr = input_from_file(&fixture("paper_eq19.json")).unwrap().drive;
    let (c0, src) = axial_c0(&fixture("paper_eq19.json"), &dr).unwrap();
    assert_eq!((c0, src), (0.07 * G0_M_S2 / 2750.0, C0Source::Hover));
    let dr = input_from_file(&fixture("truth_beam_riding.json")).unwrap().drive;
    assert_eq!(axial_c0(&fixture("truth_beam_riding.json"), &dr).unwrap(), (0.0002508719372727273, C0Source::File));
}

#[test]
fn mass_margin_ends_at_the_closed_form_roots() {
    // u = 1/m: δ = (b_s^m·u − d)² + 4·b_θ^m·u·c, det = u·(b_s^m·d − b_θ^m·c).
    // Eq. 19: det > 0 for all u > 0 iff b_s^m·d − b_θ^m·c > 0; the δ roots
    // in u are those of A²u² + (4Bc − 2Ad)u + d² = 0.
    let input = input_from_file(&fixture("paper_eq19.json")).unwrap();
    let (s, dr) = (input.slopes, input.drive);
    let (c, d) = (s.b_s_l / dr.inertia_kg_m2, s.b_theta_l / dr.inertia_kg_m2);
    let (aa, bb) = (s.b_s_m, s.b_theta_m);
    let (qa, qb, qc) = (aa * aa, 4.0 * bb * c - 2.0 * aa * d, d * d);
    let disc = (qb * qb - 4.0 * qa * qc).sqrt();
    let mut m_roots = [2.0 * qa / (-qb + disc), 2.0 * qa / (-qb - disc)];
    m_roots.sort_by(f64::total_cmp);
    let cm = craft_margins(&s, &dr, axial_c0(&fixture("paper_eq19.json"), &dr).unwrap()).unwrap();
    let iv = &cm.mass_kg.beam_riding;
    assert_eq!(iv.len(), 2, "{iv:?}");
    assert_eq!(iv[0][0], Some(0.0));
    assert!(close(iv[0][1], m_roots[0], 1e-12) && close(iv[1][0], m_roots[1], 1e-12), "{iv:?} vs {m_roots:?}");
    assert_eq!(iv[1][1], None);
    // The 70 g craft rides the beam from 75.6 g up.
    assert!((iv[1][0].unwrap() - 0.07563).abs() < 1e-5, "{iv:?}");
}

/// Eq. 19 with 10% errors on each slope and the given correlations
/// (within c_m_s, within c_L_s, and between every c_m_s and c_L_s slope).
fn eq19_cov(rho_in: f64, rho_x: f64) -> StabilityInput {
    let mut input = input_from_file(&fixture("paper_eq19.json")).unwrap();
    let sd = input.slopes.to_array().map(|v| 0.1 * v.abs());
    let mut c = [[0.0; 4]; 4];
    for i in 0..4 {
        for k in 0..4 {
            let same = (i < 2) == (k < 2);
            let rho = if i == k {
                1.0
            } else if same {
                rho_in
            } else {
                rho_x
            };
            c[i][k] = rho * sd[i] * sd[k];
        }
    }
    input.covariance = Some(c);
    input.covariance_source = Some(CovarianceSource::Joint);
    input
}

#[test]
fn nearest_point_with_one_uncertain_slope_is_its_interval_end() {
    // Only b_θ^(m,s) uncertain (σ): the region is reached along that axis
    // alone, d_M = (edge − value)/σ.
    let mut input = input_from_file(&fixture("paper_eq19.json")).unwrap();
    let sigma = 1.0e-5;
    let mut c = [[0.0; 4]; 4];
    c[0][0] = sigma * sigma;
    input.covariance = Some(c);
    input.covariance_source = Some(CovarianceSource::PerField);
    let dz = design(&input, (2.5e-4, C0Source::Hover), &opts()).unwrap();
    let edge = dz.slopes.b_theta_m.beam_riding[0][0].unwrap();
    let n = dz.nearest.unwrap();
    assert!(!n.inside);
    let want = (edge - input.slopes.b_theta_m) / sigma;
    assert!(close(n.mahalanobis_distance, want, 1e-12), "{:?} vs {want}", n.mahalanobis_distance);
    let p = n.slopes.unwrap();
    assert!((p.b_theta_m - edge).abs() <= 1e-12 * edge.abs());
    assert_eq!((p.b_s_m, p.b_theta_l, p.b_s_l), (input.slopes.b_s_m, input.slopes.b_theta_l, input.slopes.b_s_l));
    assert_eq!(n.covariance_source, Some(CovarianceSource::PerField));
    // A zero covariance moves nothing: no distance.
    c = [[0.0; 4]; 4];
    input.covariance = Some(c);
    let n = design(&input, (2.5e-4, C0Source::Hover), &opts()).unwrap().nearest.unwrap();
    assert_eq!(n.mahalanobis_distance, None);
}

/// √((x − x̂)ᵀ Σ⁻¹ (x − x̂)) for a full-rank Σ.
fn mahalanobis(x: &[f64; 4], x0: &[f64; 4], cov: &[[f64; 4]; 4]) -> f64 {
    let s = Matrix4::from_fn(|i, j| cov[i][j]);
    let inv = s.try_inverse().unwrap();
    let v = Vector4::from_fn(|i, _| x[i] - x0[i]);
    (v.transpose() * inv * v)[(0, 0)].sqrt()
}

/// At the nearest point x* of the boundary {g = 0} (g = δ or ad − bc,
/// whichever vanishes there), Σ⁻¹(x* − x̂) is parallel to ∇g (Lagrange).
fn assert_kkt(input: &StabilityInput, xp: &[f64; 4]) {
    let (m, j) = (input.drive.mass_kg, input.drive.inertia_kg_m2);
    let fm = FlightMatrix::new(&PlaneSlopes::from_array(*xp), m, j);
    let (a, b, c, d) = (fm.a, fm.b, fm.c, fm.d);
    let grad_delta = [4.0 * c / m, 2.0 * (a - d) / m, -2.0 * (a - d) / j, 4.0 * b / j];
    let grad_det = [-c / m, d / m, a / j, -b / j];
    let rel_delta = fm.delta().abs() / ((a - d).powi(2) + 4.0 * (b * c).abs());
    let rel_det = (a * d - b * c).abs() / ((a * d).abs() + (b * c).abs());
    let g = if rel_delta < rel_det { grad_delta } else { grad_det };
    let cov = input.covariance.unwrap();
    let inv = Matrix4::from_fn(|i, k| cov[i][k]).try_inverse().unwrap();
    let x0 = input.slopes.to_array();
    let z = inv * Vector4::from_fn(|i, _| xp[i] - x0[i]);
    let gv = Vector4::from(g);
    let cos = z.dot(&gv).abs() / (z.norm() * gv.norm());
    assert!(cos > 1.0 - 1e-6, "not a Lagrange point: cos = {cos}");
}

#[test]
fn nearest_point_is_no_farther_than_any_beam_riding_draw_and_on_the_boundary() {
    for (rho_in, rho_x) in [(0.0, 0.0), (0.4, 0.3), (-0.3, 0.3)] {
        let input = eq19_cov(rho_in, rho_x);
        let cov = input.covariance.unwrap();
        let dz = design(&input, (2.5e-4, C0Source::Hover), &opts()).unwrap();
        let n = dz.nearest.clone().unwrap();
        let dm = n.mahalanobis_distance.unwrap();
        let p = n.slopes.unwrap();
        let x0 = input.slopes.to_array();
        let xp = [p.b_theta_m, p.b_s_m, p.b_theta_l, p.b_s_l];
        assert!((mahalanobis(&xp, &x0, &cov) - dm).abs() < 1e-9 * dm);
        // On the boundary: δ = 0 or ad − bc = 0 there, to rounding.
        let m = FlightMatrix::new(&PlaneSlopes::from_array(xp), input.drive.mass_kg, input.drive.inertia_kg_m2);
        let scale = (m.a - m.d).powi(2) + 4.0 * (m.b * m.c).abs();
        let det = m.a * m.d - m.b * m.c;
        let det_scale = (m.a * m.d).abs() + (m.b * m.c).abs();
        assert!(m.delta().abs() < 1e-9 * scale || det.abs() < 1e-9 * det_scale, "{m:?}");
        // Optimal: x* − x̂ = λ·Σ·∇g for the active boundary g (δ or ad − bc).
        assert_kkt(&input, &xp);
        // Every beam-riding draw of 100,000 is at least d_M away, and the
        // closest of them is within 50% of it (the region near x* holds few
        // draws in four dimensions).
        let draws =
            uncertainty::draws(&input.slopes, cov, &input.drive, &UncertaintyOptions { samples: 100_000, seed: 9 });
        let closest = draws
            .filter(|d| d.verdict == Verdict::BeamRiding)
            .map(|d| mahalanobis(&d.slopes.to_array(), &x0, &cov))
            .fold(f64::INFINITY, f64::min);
        assert!(closest >= dm * (1.0 - 1e-9), "ρ {rho_in}/{rho_x}: a draw at {closest} < d_M {dm}");
        assert!(closest < 1.5 * dm, "ρ {rho_in}/{rho_x}: closest draw {closest} vs d_M {dm}");
        // P(beam-riding) is propagate's.
        let u = uncertainty::propagate(&input.slopes, cov, &input.drive, &opts());
        assert_eq!(dz.p_beam_riding, Some(u.p_beam_riding));
    }
}

#[test]
fn a_beam_riding_estimate_reports_the_distance_to_leaving_the_region() {
    let file = fixture("truth_beam_riding.json");
    let mut input = input_from_file(&file).unwrap();
    let sd = input.slopes.to_array().map(|v| 0.2 * v.abs());
    let mut c = [[0.0; 4]; 4];
    for i in 0..4 {
        c[i][i] = sd[i] * sd[i];
    }
    input.covariance = Some(c);
    let dz = design(&input, axial_c0(&file, &input.drive).unwrap(), &opts()).unwrap();
    assert_eq!(dz.verdict, Verdict::BeamRiding);
    let n = dz.nearest.unwrap();
    assert!(n.inside);
    let dm = n.mahalanobis_distance.unwrap();
    // No draw closer than d_M leaves the region.
    let x0 = input.slopes.to_array();
    let closest = uncertainty::draws(&input.slopes, c, &input.drive, &UncertaintyOptions { samples: 50_000, seed: 2 })
        .filter(|d| d.verdict != Verdict::BeamRiding)
        .map(|d| mahalanobis(&d.slopes.to_array(), &x0, &c))
        .fold(f64::INFINITY, f64::min);
    assert!(closest >= dm * (1.0 - 1e-9), "closest {closest}, d_M {dm}");
    let p = n.slopes.unwrap();
    assert_kkt(&input, &[p.b_theta_m, p.b_s_m, p.b_theta_l, p.b_s_l]);
    assert!(dz.p_beam_riding.unwrap() > 0.5);
}

#[test]
fn design_json_has_the_documented_shape() {
    let dz = from_file(&fixture("paper_eq19.json"), &opts()).unwrap();
    let v = serde_json::to_value(&dz).unwrap();
    let bt = &v["slopes"]["c_m_s.b_theta"];
    assert_eq!(bt["value"].as_f64(), Some(dz.slopes.b_theta_m.value));
    assert!(bt["beam_riding"][0][0].is_f64() && bt["beam_riding"][0][1].is_f64());
    // Open ends are null.
    assert!(v["slopes"]["c_L_s.b_theta"]["beam_riding"][0][0].is_null());
    assert_eq!(v["craft"]["com_shift_m"]["c0_source"], "hover");
    assert!(v["craft"]["mass_kg"]["beam_riding"][1][1].is_null());
    // No covariance in the fixture: no nearest point, no probability.
    assert!(v["nearest"].is_null() && v["p_beam_riding"].is_null());
}
