//! Tests of the array composition: the closed form for linear fields, the
//! single nozzle given back, rotational symmetry, the refit.

use std::path::Path;

use super::*;
use crate::coupling::PlaneField;

fn fixture(name: &str) -> CoefficientFile {
    crate::io::json::read_coefficients(&Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures").join(name)).unwrap()
}

/// Linear fields with every slope non-zero and b_s ≠ b_k (anisotropic), and
/// a constant c_m_z.
fn linear_fields() -> NozzleFields {
    let f = |b_theta, b_s, b_k| PlaneField { b_theta, b_s, b_k, ..Default::default() };
    NozzleFields {
        plane: PlaneModel {
            c_m_s: f(-1.1e-4, -4.0e-4, 0.3e-4),
            c_L_s: f(-4.0e-6, 2.0e-5, -0.5e-6),
            c_m_k: f(0.2e-4, -0.7e-4, -3.0e-4),
            c_L_k: f(0.8e-6, 0.6e-6, 4.0e-5),
        },
        axial: AxialField { c0: 2.5e-4, ..Default::default() },
        axial_from_file: false,
    }
}

/// The closed form of the composed slopes of linear fields at the aligned
/// pose, for a ring of N ≥ 3 equally spaced nozzles (any phase): with
/// Σcos²α = Σsin²α = N/2 and Σcos α·sin α = 0, c = cot θ_o, f the share of
/// one outer nozzle and f_c the central one's, the first-order changes of
/// each outer nozzle's local inclination (cos α·θ), plane of inclination
/// (ds = −c·sin α·θ·k_i), offsets and lever arm (vertical, ρ·cos α·θ) give
///
/// ```text
///   B_θ^(m,s) = f_c·b_θ^(m,s) + f·N/2·[b_θ^(m,s) + c·(b_θ^(m,s)·θ_o + (b_s^(m,s) − b_k^(m,k))·ρ)]
///   B_s^(m,s) = f_c·b_s^(m,s) + f·N/2·(b_s^(m,s) + b_k^(m,k))
///   B_θ^(L,s) = f_c·b_θ^(L,s) + f·N/2·[b_θ^(L,s) + c·(b_θ^(L,s)·θ_o + (b_s^(L,s) − b_k^(L,k))·ρ)
///                                      − ρ·(b_θ^(m,s)·θ_o + b_s^(m,s)·ρ)]
///   B_s^(L,s) = f_c·b_s^(L,s) + f·N/2·(b_s^(L,s) + b_k^(L,k))
///   B_k^(m,k) = f_c·b_k^(m,k) + f·N/2·(b_s^(m,s) + b_k^(m,k))
///   B_k^(L,k) = f_c·b_k^(L,k) + f·N/2·(b_s^(L,s) + b_k^(L,k))
/// ```
///
/// the rotated slopes (the ring averages the s and k planes), the frame
/// term (each outer nozzle's own coefficient at (θ_o, ρ) turned with its
/// plane of inclination) and the lever arm (its lateral impulse
/// f·c_m_s(θ_o, ρ, 0) on the arm ρ·cos α·θ that the tilt raises).
fn closed_form(n: &NozzleFields, g: &ArrayGeometry) -> [f64; 6] {
    let p = &n.plane;
    let (ms, ls, mk, lk) = (p.c_m_s, p.c_L_s, p.c_m_k, p.c_L_k);
    let (th, rho) = (g.inclination_rad, g.radius_m);
    let c = 1.0 / th.tan();
    let fc = 1.0 - g.outer_energy_share;
    let half = g.outer_energy_share / 2.0; // f·N/2
    let v_ms = ms.b_theta * th + ms.b_s * rho;
    [
        fc * ms.b_theta + half * (ms.b_theta + c * (ms.b_theta * th + (ms.b_s - mk.b_k) * rho)),
        fc * ms.b_s + half * (ms.b_s + mk.b_k),
        fc * ls.b_theta + half * (ls.b_theta + c * (ls.b_theta * th + (ls.b_s - lk.b_k) * rho) - rho * v_ms),
        fc * ls.b_s + half * (ls.b_s + lk.b_k),
        fc * mk.b_k + half * (ms.b_s + mk.b_k),
        fc * lk.b_k + half * (ls.b_s + lk.b_k),
    ]
}

fn six(s: &LocalSlopes) -> [f64; 6] {
    [s.c_m_s.b_theta, s.c_m_s.b_s, s.c_L_s.b_theta, s.c_L_s.b_s, s.c_m_k.b_k, s.c_L_k.b_k]
}

fn close(a: f64, b: f64, rel: f64, scale: f64) -> bool {
    (a - b).abs() <= rel * scale.max(a.abs()).max(b.abs())
}

#[test]
fn linear_fields_compose_to_the_closed_form() {
    let n = linear_fields();
    for (n_outer, th, phase, share) in [(6, 0.1745, 0.0, 6.0 / 7.0), (3, 0.3, 0.4, 0.5), (8, -0.2, 1.0, 0.9)] {
        let g =
            ArrayGeometry { n_outer, radius_m: 0.01, inclination_rad: th, outer_energy_share: share, phase_rad: phase };
        let a = Array::new(n, g).unwrap();
        let got = six(&a.local_slopes());
        let want = closed_form(&n, &g);
        for (i, (x, y)) in got.iter().zip(&want).enumerate() {
            assert!(close(*x, *y, 1e-7, 1e-9), "N={n_outer} θ_o={th}: slope {i}: {x:e} vs closed form {y:e}");
        }
        // The aligned pose is an equilibrium: no lateral impulse, no torque.
        let c0 = a.eval(&PlanePose::ALIGNED);
        assert!(c0.c_m_s.abs() < 1e-18 && c0.c_m_k.abs() < 1e-18, "{c0:?}");
        assert!(c0.c_L_s.abs() < 1e-19 && c0.c_L_k.abs() < 1e-19, "{c0:?}");
        assert!((c0.c_m_z - 2.5e-4).abs() < 1e-18);
    }
    // Without inclination the frame term's limit: θ_o → 0 and ρ → 0 give
    // back the nozzle's slopes at any share.
    let g = ArrayGeometry { radius_m: 0.0, inclination_rad: 1e-4, ..ArrayGeometry::fig7(6) };
    let got = six(&Array::new(n, g).unwrap().local_slopes());
    let want = six(&n.slopes());
    // The ring averages the s and k planes, so only the isotropic parts stay.
    let half = |a: f64, b: f64| (a + b) / 2.0;
    let p = &n.plane;
    let f = 6.0 / 7.0;
    assert!(close(got[0], want[0], 1e-6, 0.0), "{got:?}");
    assert!(close(got[1], (1.0 - f) * want[1] + f * half(p.c_m_s.b_s, p.c_m_k.b_k), 1e-7, 0.0));
}

#[test]
fn no_outer_nozzles_or_no_outer_energy_gives_back_the_single_nozzle() {
    for file in ["paper_eq19.json", "truth_beam_riding.json"] {
        let n = NozzleFields::from_file(&fixture(file)).unwrap();
        let zero_share = ArrayGeometry { outer_energy_share: 0.0, ..ArrayGeometry::fig7(6) };
        for g in [ArrayGeometry::fig7(0), zero_share] {
            let a = Array::new(n, g).unwrap();
            let grid = RefitGrid::default();
            for p in grid.poses() {
                let got = a.eval(&p).plane();
                let f = [n.plane.c_m_s, n.plane.c_L_s, n.plane.c_m_k, n.plane.c_L_k];
                for (x, field) in got.iter().zip(&f) {
                    let want = field.eval(p.theta_rad, p.r_s_m, p.r_k_m);
                    // To rounding: for θ < 0 the plane of inclination is x̂ turned by π.
                    assert!(close(*x, want, 1e-12, 1e-5), "{file} {p:?}: {x:e} vs {want:e}");
                }
            }
            let refit = a.refit(&grid).unwrap();
            let got = refit.field_slopes();
            for (x, y) in six(&got).iter().zip(six(&n.slopes()).iter()) {
                assert!(close(*x, *y, 1e-6, 1e-12), "{file}: {x:e} vs {y:e}");
            }
            // The widths come back too (or stay undamped).
            let sigma = refit.c_m_s.params["sigma_s"];
            match n.plane.c_m_s.sigma_s {
                None => assert_eq!(sigma, None),
                Some(s) => assert!(close(sigma.unwrap(), s, 1e-5, 0.0), "{sigma:?} vs {s}"),
            }
            assert!(refit.c_L_s.rel_rms_residual < 1e-6, "{}", refit.c_L_s.rel_rms_residual);
        }
    }
}

#[test]
fn ring_slopes_do_not_depend_on_the_ring_phase_and_are_the_same_in_x_and_y() {
    let n = NozzleFields::from_file(&fixture("truth_beam_riding.json")).unwrap();
    for n_outer in [3, 6, 7] {
        // The ring alone: its response to an offset is isotropic.
        let ring = ArrayGeometry { outer_energy_share: 1.0, ..ArrayGeometry::fig7(n_outer) };
        let base = Array::new(n, ring).unwrap().local_slopes();
        for phase in [0.3, 1.1, 2.0] {
            let turned = Array::new(n, ArrayGeometry { phase_rad: phase, ..ring }).unwrap().local_slopes();
            for (x, y) in six(&turned).iter().zip(six(&base).iter()) {
                assert!(close(*x, *y, 1e-6, 1e-12), "N={n_outer} phase {phase}: {x:e} vs {y:e}");
            }
        }
        assert!(close(base.c_m_s.b_s, base.c_m_k.b_k, 1e-6, 0.0), "{base:?}");
        assert!(close(base.c_L_s.b_s, base.c_L_k.b_k, 1e-6, 0.0), "{base:?}");
    }
}

#[test]
fn the_refit_of_linear_fields_recovers_the_closed_form() {
    let n = linear_fields();
    let g = ArrayGeometry::fig7(6);
    let a = Array::new(n, g).unwrap();
    // A small grid, where the composed field is linear to 1e-5.
    let refit = a.refit(&RefitGrid { theta_rad: 1e-3, r_m: 1e-4, n: 5 }).unwrap();
    let want = closed_form(&n, &g);
    for (i, (x, y)) in six(&refit.field_slopes()).iter().zip(&want).enumerate() {
        assert!(close(*x, *y, 1e-4, 1e-9), "slope {i}: refit {x:e} vs closed form {y:e}");
    }
    for f in [&refit.c_m_s, &refit.c_L_s, &refit.c_m_k, &refit.c_L_k] {
        assert!(f.params["sigma_theta"].is_none() && f.rel_rms_residual < 1e-4, "{f:?}");
    }
}

#[test]
fn bad_options_and_missing_fields_are_named() {
    let n = linear_fields();
    let e = Array::new(n, ArrayGeometry::fig7(1)).unwrap_err().to_string();
    assert!(e.contains("number of outer nozzles") && e.contains("at least 2"), "{e}");
    let e = Array::new(n, ArrayGeometry { outer_energy_share: 1.5, ..ArrayGeometry::fig7(6) }).unwrap_err();
    assert!(e.to_string().contains("outer energy share"), "{e}");
    let e = Array::new(n, ArrayGeometry { outer_energy_share: 0.5, ..ArrayGeometry::fig7(0) }).unwrap_err();
    assert!(e.to_string().contains("0 with no outer nozzles"), "{e}");
    let e = Array::new(n, ArrayGeometry { inclination_rad: 2.0, ..ArrayGeometry::fig7(6) }).unwrap_err();
    assert!(e.to_string().contains("outer inclination"), "{e}");
    let e = Array::new(n, ArrayGeometry { radius_m: f64::NAN, ..ArrayGeometry::fig7(6) }).unwrap_err();
    assert!(e.to_string().contains("outer offset"), "{e}");
    let e = RefitGrid { n: 2, ..Default::default() }.check().unwrap_err().to_string();
    assert!(e.contains("at least 3"), "{e}");
    let mut file = fixture("paper_eq19.json");
    file.plane.as_mut().unwrap().c_L_k = None;
    let e = NozzleFields::from_file(&file).unwrap_err().to_string();
    assert!(e.contains("$.plane.c_L_k") && e.contains("four Eq. 18 fields"), "{e}");
}
