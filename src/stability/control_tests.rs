//! Closed forms of the beam-positioning design ([`super`]).

use nalgebra::DMatrix;

use super::*;

/// The paper's Eq. (19) craft (fixtures/paper_eq19.json) at its hover laser.
fn eq19(spin_rad_per_s: f64) -> PulseModel {
    let slopes =
        PlaneSlopes { b_theta_m: -1.1459155902616463e-4, b_s_m: -4e-4, b_theta_l: -4.010704565915763e-6, b_s_l: 2e-5 };
    let drive = PulseDrive {
        mass_kg: 0.07,
        inertia_transverse_kg_m2: 1e-4,
        inertia_axial_kg_m2: 1.2e-4,
        pulse_energy_j: 110.0,
        rep_rate_hz: 25.0,
        spin_rad_per_s,
    };
    PulseModel::new(&slopes, &drive).unwrap()
}

fn rel(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    (a - b).norm() / b.norm()
}

#[test]
fn scalar_riccati_matches_its_quadratic() {
    // p = q + a²p − a²b²p²/(r + b²p)  ⇔  b²p² + (r(1 − a²) − b²q)p − rq = 0.
    for (a, b, q, r) in [(1.2, 0.5, 2.0, 0.3), (0.9, -2.0, 1.0, 5.0), (3.0, 1.0, 0.1, 1.0)] {
        let m = |v: f64| DMatrix::from_element(1, 1, v);
        let (p, k) = dare(&m(a), &m(b), &m(q), &m(r), &m(0.0)).unwrap();
        let s = r * (1.0 - a * a) - b * b * q;
        let p_exact = (-s + (s * s + 4.0 * b * b * r * q).sqrt()) / (2.0 * b * b);
        assert!((p[(0, 0)] - p_exact).abs() <= 1e-12 * p_exact, "{p} vs {p_exact}");
        let k_exact = a * b * p_exact / (r + b * b * p_exact);
        assert!((k[(0, 0)] - k_exact).abs() <= 1e-12 * k_exact.abs());
        assert!((a - b * k_exact).abs() < 1.0);
    }
}

#[test]
fn a_cross_term_is_a_change_of_input() {
    // Cost xᵀQx + (u − Fx)ᵀR(u − Fx) with u = v + Fx: the gain in v is the
    // plain LQR of (A + BF, B, Q, R), and K_u = K_v − F.
    let model = eq19(0.0);
    let (a, b) = model.matrices();
    let (q, r) = Weights::default().matrices();
    let mut f = DMatrix::<f64>::zeros(N_INPUT, N_STATE);
    f[(0, 0)] = 1.0;
    f[(1, 1)] = 1.0;
    let (_, ku) = dare(&a, &b, &(&q + f.transpose() * &r * &f), &r, &-(f.transpose() * &r)).unwrap();
    let (_, kv) = dare(&(&a + &b * &f), &b, &q, &r, &DMatrix::zeros(N_STATE, N_INPUT)).unwrap();
    assert!(rel(&ku, &(&kv - &f)) < 1e-9, "{ku} vs {kv}");
}

#[test]
fn the_designed_loop_is_stable_on_the_linear_map_of_both_fixtures() {
    // Eq. (19) and the truth file's slopes (fixtures/truth_beam_riding.json),
    // without and with spin: every closed-loop eigenvalue is inside the unit
    // circle, while the open loop (beam fixed) of Eq. (19) is not.
    let truth =
        PlaneSlopes { b_theta_m: -1.1459155902616463e-4, b_s_m: -1e-3, b_theta_l: -4.010704565915763e-6, b_s_l: -2e-6 };
    let eq19_slopes = eq19(0.0);
    for spin in [0.0, 100.0, 300.0] {
        let m = eq19(spin);
        let mt = PulseModel { matrix: FlightMatrix::new(&truth, 0.07, 1e-4), ..m };
        for model in [m, mt] {
            for lat in [0, 1, 3] {
                let d = LqrDesign::new(&model, &Weights::default(), lat).unwrap();
                let rho = spectral_radius(&d.closed_loop());
                assert!(rho < 1.0, "spin {spin}, latency {lat}: {rho}");
            }
        }
    }
    let (a, _) = eq19_slopes.matrices();
    assert!(spectral_radius(&a) > 1.0);
}

#[test]
fn the_delay_states_give_the_delay_free_gain_on_the_predicted_state() {
    // K̄ = K₀·M and the spectrum of the augmented loop is that of A − B·K₀
    // with zeros: the latency costs nothing on the noise-free linear map.
    let model = eq19(150.0);
    let w = Weights::default();
    let d0 = LqrDesign::new(&model, &w, 0).unwrap();
    let rho0 = spectral_radius(&d0.closed_loop());
    for lat in [1, 2, 4] {
        let d = LqrDesign::new(&model, &w, lat).unwrap();
        let want = &d0.gain * &d.augmented.predict;
        assert!(rel(&d.gain, &want) < 1e-7, "latency {lat}: {}", rel(&d.gain, &want));
        let rho = spectral_radius(&d.closed_loop());
        assert!((rho - rho0).abs() < 1e-6, "latency {lat}: {rho} vs {rho0}");
        // M predicts z_k from ξ_k: check against L steps of the map.
        let (a, b) = (&d.a, &d.b);
        let mut xi = DMatrix::<f64>::zeros(d.augmented.a.nrows(), 1);
        let mut z = DMatrix::<f64>::from_fn(N_STATE, 1, |i, _| 1e-3 * (i as f64 + 1.0));
        xi.view_mut((0, 0), (N_STATE, 1)).copy_from(&z);
        for j in 0..lat {
            let u = DMatrix::<f64>::from_fn(N_INPUT, 1, |i, _| 1e-3 * (j as f64 - i as f64));
            xi.view_mut((N_STATE + N_INPUT * j, 0), (N_INPUT, 1)).copy_from(&u);
            z = a * &z + b * &u;
        }
        assert!(rel(&(&d.augmented.predict * &xi), &z) < 1e-12);
    }
}

#[test]
fn the_latency_limit_of_a_delayed_integrator_is_the_hand_derived_bound() {
    // x_{k+1} = x_k − g·x_{k−L}: stable iff 0 < g < 2·sin(π/(2(2L + 1)))
    // (L = 0: g < 2; L = 1: z² − z + g, g < 1).
    let one = DMatrix::from_element(1, 1, 1.0);
    for lat in 0..6 {
        let bound = 2.0 * (std::f64::consts::PI / (2.0 * (2 * lat + 1) as f64)).sin();
        let k = |g: f64| DMatrix::from_element(1, 1, g);
        assert!(delayed_radius(&one, &one, &k(bound * (1.0 - 1e-6)), lat) < 1.0, "L = {lat}");
        assert!(delayed_radius(&one, &one, &k(bound * (1.0 + 1e-6)), lat) > 1.0, "L = {lat}");
    }
}

#[test]
fn the_proportional_follower_on_the_linear_map() {
    // Latency 0, gain 1 puts the beam on the craft: the Eq. (19) tilt
    // oscillates undamped (d < 0) and the position drifts, radius 1. One
    // pulse of latency makes every gain of (0, 1] unstable: the pulsed
    // study's "one pulse of latency loses every flight" on the linear map.
    let (a, b) = eq19(0.0).matrices();
    assert!((proportional_radius(&a, &b, 1.0, 0) - 1.0).abs() < 1e-6);
    for g in [0.1, 0.3, 0.5, 0.7, 1.0] {
        assert!(proportional_radius(&a, &b, g, 1) > 1.0, "gain {g}");
    }
}

#[test]
fn two_measurements_give_the_state_exactly() {
    // The deadbeat observer on the linear map, with spin: z_j from y_{j−1},
    // y_j and u_{j−1}.
    for spin in [0.0, 120.0] {
        let model = eq19(spin);
        let d = LqrDesign::new(&model, &Weights::default(), 0).unwrap();
        let (ey, eu) = d.observer(model.precession_rad_per_s * model.period_s).unwrap();
        let z0 = DMatrix::<f64>::from_fn(N_STATE, 1, |i, _| 1e-3 * ((i * 7 % 5) as f64 - 2.0));
        let u0 = DMatrix::<f64>::from_column_slice(N_INPUT, 1, &[3e-4, -1e-4]);
        let z1 = &d.a * &z0 + &d.b * &u0;
        let y = DMatrix::<f64>::from_fn(2 * N_OUTPUT, 1, |i, _| {
            let z = if i < N_OUTPUT { &z0 } else { &z1 };
            z[(MEASURED[i % N_OUTPUT], 0)]
        });
        assert!(rel(&(&ey * &y + &eu * &u0), &z1) < 1e-10, "spin {spin}");
    }
    // A precession of a whole turn per pulse hides the tilt rate.
    let turn = std::f64::consts::TAU / eq19(1.0).precession_rad_per_s / eq19(1.0).period_s;
    let model = eq19(turn);
    let d = LqrDesign::new(&model, &Weights::default(), 0);
    match d.map(|d| d.observer(model.precession_rad_per_s * model.period_s)) {
        Ok(Err(ControlError::Unobservable { .. })) | Err(_) => {}
        other => panic!("{other:?}"),
    }
}

#[test]
fn bad_weights_and_drives_are_named() {
    let w = Weights { tilt_ref_rad: 0.0, ..Weights::default() };
    let e = LqrDesign::new(&eq19(0.0), &w, 0).unwrap_err();
    assert!(e.to_string().starts_with("tilt_ref_rad: expected a finite positive number"), "{e}");
    let slopes = PlaneSlopes::from_array([0.0; 4]);
    let d = PulseDrive {
        mass_kg: 0.07,
        inertia_transverse_kg_m2: 1e-4,
        inertia_axial_kg_m2: 1e-4,
        pulse_energy_j: 1.0,
        rep_rate_hz: f64::NAN,
        spin_rad_per_s: 0.0,
    };
    let e = PulseModel::new(&slopes, &d).unwrap_err();
    assert!(e.to_string().starts_with("rep_rate_Hz: expected"), "{e}");
}
