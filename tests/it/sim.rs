//! The pulsed simulator and the quasi-continuous modes against closed forms:
//! exact ballistic and torque-free segments, gyroscopic precession, the
//! quasi-continuous limit (Eq. 4), drop-off reasons, beam control and the
//! x/y-model sign conventions.

#![allow(clippy::needless_range_loop)]

use fitcoupling::coupling::{AltitudeFactor, AxialField, CouplingModel, PlaneField, PlaneModel, XyField, XyModel};
use fitcoupling::sim::quasi::{QuasiOptions, QuasiParams, solve_linear, solve_nonlinear};
use fitcoupling::sim::{
    BeamFeedback, BeamFn, BeamSchedule, DropReason, FixedBeam, Launch, PulsedConfig, PulsedSim, SimError,
    flight_summary, frames_table, pulses_table,
};
use fitcoupling::stability::{FlightMatrix, LinearSolution};
use fitcoupling::units::*;
use nalgebra::Vector3;

fn eq19_plane() -> PlaneModel {
    let f = |b_theta: f64, b_s: f64, b_k: f64| PlaneField { b_theta, b_s, b_k, ..Default::default() };
    PlaneModel {
        c_m_s: f(n_per_mw_deg_to_si(-2.0), n_per_mw_mm_to_si(-0.4), 0.0),
        c_L_s: f(mnm_per_mw_deg_to_si(-70.0), mnm_per_mw_mm_to_si(20.0), 0.0),
        c_m_k: f(0.0, 0.0, n_per_mw_mm_to_si(-0.4)),
        c_L_k: f(0.0, 0.0, mnm_per_mw_mm_to_si(40.0)),
    }
}

fn hover_config(energy: f64, rate: f64) -> PulsedConfig {
    let mut c = PulsedConfig::new(0.070, 1.0e-4, energy, rate);
    c.inertia_axial_kg_m2 = Some(1.2e-4);
    c
}

/// A free body: no coupling at all, c_m_z = 0, no low-thrust drop-off.
fn free_sim(g: f64, duration: f64) -> PulsedSim {
    let mut c = hover_config(110.0, 25.0);
    c.g_m_s2 = g;
    c.c_m_z_fallback = Some(0.0);
    c.low_thrust_time_s = f64::INFINITY;
    c.beam_radius_m = f64::INFINITY;
    c.duration_s = duration;
    PulsedSim::new(&CouplingModel::default(), &c).unwrap()
}

#[test]
fn zero_coupling_is_a_pure_parabola_and_conserves_energy_and_momentum() {
    let g = G0_M_S2;
    let sim = free_sim(g, 10.0);
    let launch = Launch {
        position_m: [0.01, -0.02, 1.0],
        velocity_m_per_s: [0.3, -0.2, 5.0],
        theta_rad: 0.2,
        phi_rad: 0.7,
        angular_velocity_rad_per_s: [1.5, -0.5, 0.8],
        ..Default::default()
    };
    let flight = sim.simulate(&launch, &mut FixedBeam([0.0, 0.0]), Some(500.0)).unwrap();
    let (z0, vz0) = (1.0, 5.0);
    // Ground contact: the positive root of z0 + vz0·t − g t²/2 = 0.
    let t_ground = (vz0 + (vz0 * vz0 + 2.0 * g * z0).sqrt()) / g;
    assert_eq!(flight.summary.reason, DropReason::Ground);
    assert!((flight.summary.duration_s - t_ground).abs() < 1e-12, "{}", flight.summary.duration_s);
    let apex = z0 + vz0 * vz0 / (2.0 * g);
    assert!((flight.summary.max_altitude_m - apex).abs() < 1e-12 * apex);
    assert_eq!(flight.summary.n_pulses, (t_ground * 25.0).ceil() as u64);
    let e0 = 0.5 * (0.3f64 * 0.3 + 0.2 * 0.2 + 25.0) + g * z0;
    let l0 = Vector3::from(flight.frames[0].angular_momentum);
    let mass = sim.mass_properties();
    let n0 = Vector3::from(flight.frames[0].axis);
    let erot0 = mass.rotational_energy(&l0, &n0);
    assert!(flight.frames.len() > 500);
    for f in &flight.frames {
        let t = f.t_s;
        let want = [0.01 + 0.3 * t, -0.02 - 0.2 * t, z0 + vz0 * t - 0.5 * g * t * t];
        for i in 0..3 {
            assert!((f.position_m[i] - want[i]).abs() < 1e-12, "t = {t}: {:?} vs {want:?}", f.position_m);
        }
        let v = Vector3::from(f.velocity_m_per_s);
        let e = 0.5 * v.norm_squared() + g * f.position_m[2];
        assert!((e - e0).abs() < 1e-13 * e0, "energy drift {}", e - e0);
        // L is constant, |n| = 1, n·L constant, rotational energy constant.
        let l = Vector3::from(f.angular_momentum);
        assert_eq!(l, l0);
        let n = Vector3::from(f.axis);
        assert!((n.norm() - 1.0).abs() < 1e-14);
        assert!((n.dot(&l) - n0.dot(&l0)).abs() < 1e-14 * l0.norm());
        assert!((mass.rotational_energy(&l, &n) - erot0).abs() < 1e-13 * erot0);
        // The full orientation carries the same axis.
        let nq = f.orientation * Vector3::z();
        assert!((nq - n).norm() < 1e-12);
    }
    // The last frame lies on the ground time grid or before it.
    assert!(flight.frames.last().unwrap().t_s <= t_ground);
}

#[test]
fn axis_cones_about_l_at_l_over_jt_with_the_spin_cone_angle() {
    // A craft spinning at ω_s about a vertical axis, just after a transverse
    // torque impulse ΔL (modelled as the launch angular velocity ΔL/J_t).
    // Exact torque-free motion: n cones about the new, fixed L at |L|/J_t,
    // with half-angle atan(|ΔL|/(J_a·ω_s)) ≈ |ΔL|/(J_a·ω_s) for small ΔL.
    let sim = free_sim(0.0, 2.0);
    let mass = sim.mass_properties();
    let (ja, jt) = (mass.inertia_axial_kg_m2, mass.inertia_transverse_kg_m2);
    let ws = 2.0 * std::f64::consts::PI * 30.0;
    let dl = 0.01 * ja * ws;
    let launch = Launch {
        position_m: [0.0, 0.0, 1.0],
        angular_velocity_rad_per_s: [dl / jt, 0.0, 0.0],
        spin_rad_per_s: ws,
        ..Default::default()
    };
    let flight = sim.simulate(&launch, &mut FixedBeam([0.0; 2]), Some(20_000.0)).unwrap();
    let l = Vector3::from(flight.frames[0].angular_momentum);
    assert!((l - Vector3::new(dl, 0.0, ja * ws)).norm() < 1e-15);
    let lhat = l.normalize();
    let cone_small = dl / (ja * ws);
    let cone_exact = (dl / (ja * ws)).atan();
    // Azimuth of n about L̂, unwrapped, against time: the cone rate.
    let e1 = (Vector3::z() - lhat * lhat.z).normalize();
    let e2 = lhat.cross(&e1);
    let mut unwrapped = Vec::new();
    let mut prev: Option<f64> = None;
    let mut acc = 0.0;
    for f in &flight.frames {
        let n = Vector3::from(f.axis);
        let half = n.cross(&lhat).norm().atan2(n.dot(&lhat));
        assert!((half - cone_exact).abs() < 1e-10 * cone_exact, "cone angle {half} vs {cone_exact}");
        assert!((half - cone_small).abs() < 0.01 * cone_small);
        let a = n.dot(&e2).atan2(n.dot(&e1));
        if let Some(p) = prev {
            let mut d = a - p;
            while d > std::f64::consts::PI {
                d -= 2.0 * std::f64::consts::PI;
            }
            while d < -std::f64::consts::PI {
                d += 2.0 * std::f64::consts::PI;
            }
            acc += d;
        }
        prev = Some(a);
        unwrapped.push((f.t_s, acc));
    }
    let (t_end, a_end) = *unwrapped.last().unwrap();
    let rate = a_end / t_end;
    let want = l.norm() / jt;
    // With a strong spin |L|/J_t ≈ (J_a/J_t)·ω_s: the nutation of a fast top.
    assert!((rate - want).abs() < 1e-9 * want, "cone rate {rate} vs |L|/J_t = {want}");
    assert!((rate - ja / jt * ws).abs() < 0.01 * want);
}

#[test]
fn spinning_craft_under_repeated_torque_impulses_precesses_at_torque_over_ja_ws() {
    // c_L_s = b_θ·θ: a toppling torque τ = P·b_θ·θ along k, like gravity on a
    // top. A fast spin turns it into precession of the axis about ẑ at
    // Ω = τ/(|L|·sin θ) ≈ P·b_θ/(J_a·ω_s) (θ/sin θ = 1.0004 here).
    let b_theta = 1e-6;
    let model = CouplingModel {
        plane: Some(PlaneModel { c_L_s: PlaneField { b_theta, ..Default::default() }, ..Default::default() }),
        xy: None,
        axial: None,
    };
    let mut c = hover_config(1.0, 1000.0);
    c.g_m_s2 = 0.0;
    c.c_m_z_fallback = Some(0.0);
    c.low_thrust_time_s = f64::INFINITY;
    c.beam_radius_m = f64::INFINITY;
    c.duration_s = 60.0;
    let sim = PulsedSim::new(&model, &c).unwrap();
    let ja = 1.2e-4;
    let ws = 2.0 * std::f64::consts::PI * 50.0;
    let theta0 = 0.05;
    let launch = Launch { position_m: [0.0, 0.0, 1.0], theta_rad: theta0, spin_rad_per_s: ws, ..Default::default() };
    let flight = sim.simulate(&launch, &mut FixedBeam([0.0; 2]), None).unwrap();
    let p = &flight.pulses;
    // Unwrapped φ against t, fitted by least squares.
    let mut phi = Vec::with_capacity(p.len());
    let mut acc = p[0].geometry.phi_rad;
    for w in p.windows(2) {
        let mut d = w[1].geometry.phi_rad - w[0].geometry.phi_rad;
        if d > std::f64::consts::PI {
            d -= 2.0 * std::f64::consts::PI;
        }
        if d < -std::f64::consts::PI {
            d += 2.0 * std::f64::consts::PI;
        }
        acc += d;
        phi.push((w[1].t_s, acc));
    }
    let n = phi.len() as f64;
    let (mt, mp) = (phi.iter().map(|x| x.0).sum::<f64>() / n, phi.iter().map(|x| x.1).sum::<f64>() / n);
    let slope =
        phi.iter().map(|x| (x.0 - mt) * (x.1 - mp)).sum::<f64>() / phi.iter().map(|x| (x.0 - mt).powi(2)).sum::<f64>();
    let power = 1000.0;
    let want = power * b_theta / (ja * ws);
    assert!((slope - want).abs() < 0.01 * want, "precession {slope} rad/s vs τ/(J_a ω_s) = {want}");
    // The axis went around by a fair angle, and the inclination stayed put
    // (gyroscopic stiffness: no toppling).
    assert!(acc - p[0].geometry.phi_rad > 1.0);
    for r in p {
        assert!((r.geometry.theta_rad - theta0).abs() < 0.02 * theta0, "θ = {}", r.geometry.theta_rad);
    }
    // Without spin the same torque topples the craft: θ grows.
    let still = sim.simulate(&Launch { spin_rad_per_s: 0.0, ..launch }, &mut FixedBeam([0.0; 2]), None).unwrap();
    assert!(still.pulses.iter().any(|r| r.geometry.theta_rad > 10.0 * theta0));
}

fn planar_sim(rate: f64, power: f64, duration: f64) -> PulsedSim {
    let mut c = hover_config(power / rate, rate);
    c.beam_radius_m = f64::INFINITY;
    c.duration_s = duration;
    PulsedSim::new(&CouplingModel { plane: Some(eq19_plane()), xy: None, axial: None }, &c).unwrap()
}

#[test]
fn pulsed_motion_converges_to_the_quasi_continuous_solution() {
    // Fixed P = 2.75 kW, rising pulse rate: the in-plane pulsed motion tends
    // to the Eq. (4) closed form; the error falls like 1/f.
    let power = 2750.0;
    let (r0, th0, t_cmp) = (1e-3, 2e-3, 2.0);
    let m = FlightMatrix::new(
        &fitcoupling::stability::PlaneSlopes {
            b_theta_m: n_per_mw_deg_to_si(-2.0),
            b_s_m: n_per_mw_mm_to_si(-0.4),
            b_theta_l: mnm_per_mw_deg_to_si(-70.0),
            b_s_l: mnm_per_mw_mm_to_si(20.0),
        },
        0.070,
        1e-4,
    );
    let exact = LinearSolution::new(&m, power).state(r0, th0, t_cmp);
    let scale = exact.r_m.abs().max(1e-3);
    let mut errors = Vec::new();
    for rate in [25.0, 100.0, 400.0, 1600.0] {
        let sim = planar_sim(rate, power, t_cmp + 0.5);
        let launch = Launch::at_rest([r0, 0.0, 0.1], th0, 0.0);
        let flight = sim.simulate(&launch, &mut FixedBeam([0.0; 2]), None).unwrap();
        let k = (t_cmp * rate).round() as usize;
        let rec = &flight.pulses[k];
        assert!((rec.t_s - t_cmp).abs() < 1e-12);
        // Planar: the axis stays in the x–z plane and y stays 0.
        assert_eq!(rec.position_m[1], 0.0);
        assert_eq!(rec.detail.axis[1], 0.0);
        let er = (rec.position_m[0] - exact.r_m).abs() / scale;
        let et = (rec.geometry.theta_x_rad - exact.theta_rad).abs() / (exact.theta_rad.abs().max(1e-3));
        errors.push(er.max(et));
    }
    for w in errors.windows(2) {
        let ratio = w[0] / w[1];
        assert!((3.0..6.0).contains(&ratio), "errors {errors:?}: ratio {ratio}");
    }
    assert!(errors[3] < 0.01, "errors {errors:?}");
}

#[test]
fn pulsed_motion_converges_to_the_nonlinear_quasi_solution() {
    // With Lorentz damping the limit is the nonlinear Eq. (3) (RK45).
    let mut plane = eq19_plane();
    plane.c_m_s.sigma_theta = Some(0.02);
    plane.c_L_s.sigma_s = Some(2e-3);
    plane.c_L_s.sigma_theta = Some(0.03);
    let power = 2750.0;
    let (r0, th0, t_cmp) = (3e-3, 0.02, 1.5);
    let params =
        QuasiParams { mass_kg: 0.070, inertia_kg_m2: 1e-4, power_w: power, c_m_s: plane.c_m_s, c_L_s: plane.c_L_s };
    let opts = QuasiOptions { duration_s: t_cmp, sample_dt_s: t_cmp, ..Default::default() };
    let q = solve_nonlinear(&params, r0, th0, &opts).unwrap();
    let end = q.samples.last().unwrap();
    assert_eq!(end.t_s, t_cmp);
    let mut prev = f64::INFINITY;
    for rate in [100.0, 400.0, 1600.0] {
        let mut c = hover_config(power / rate, rate);
        c.beam_radius_m = f64::INFINITY;
        c.duration_s = t_cmp + 0.1;
        let sim = PulsedSim::new(&CouplingModel { plane: Some(plane), xy: None, axial: None }, &c).unwrap();
        let flight = sim.simulate(&Launch::at_rest([r0, 0.0, 0.1], th0, 0.0), &mut FixedBeam([0.0; 2]), None).unwrap();
        let rec = &flight.pulses[(t_cmp * rate).round() as usize];
        let err =
            ((rec.position_m[0] - end.r_m) / 1e-3).abs().max(((rec.geometry.theta_x_rad - end.theta_rad) / 1e-2).abs());
        assert!(err < prev / 3.0, "rate {rate}: error {err} after {prev}");
        prev = err;
    }
    assert!(prev < 0.01, "error {prev}");
}

#[test]
fn nonlinear_quasi_without_damping_equals_the_linear_closed_form() {
    let pl = eq19_plane();
    let params = QuasiParams { mass_kg: 0.070, inertia_kg_m2: 1e-4, power_w: 2750.0, c_m_s: pl.c_m_s, c_L_s: pl.c_L_s };
    let opts = QuasiOptions { duration_s: 4.0, sample_dt_s: 0.01, rtol: 1e-12, atol: 1e-16, ..Default::default() };
    for (r0, th0) in [(1e-3, 0.0), (0.0, 0.01), (-2e-3, 5e-3)] {
        let nl = solve_nonlinear(&params, r0, th0, &opts).unwrap();
        let li = solve_linear(&params, r0, th0, &opts).unwrap();
        assert_eq!(nl.samples.len(), li.samples.len());
        let rs = li.samples.iter().map(|s| s.r_m.abs()).fold(0.0, f64::max);
        let ts = li.samples.iter().map(|s| s.theta_rad.abs()).fold(0.0, f64::max);
        for (a, b) in nl.samples.iter().zip(&li.samples) {
            assert_eq!(a.t_s, b.t_s);
            assert!((a.r_m - b.r_m).abs() < 1e-8 * rs, "t {}: r {} vs {}", a.t_s, a.r_m, b.r_m);
            assert!((a.theta_rad - b.theta_rad).abs() < 1e-8 * ts, "t {}: θ {} vs {}", a.t_s, a.theta_rad, b.theta_rad);
        }
    }
}

#[test]
fn quasi_drop_off_time_is_located_on_the_limit() {
    let pl = eq19_plane();
    let params = QuasiParams { mass_kg: 0.070, inertia_kg_m2: 1e-4, power_w: 2750.0, c_m_s: pl.c_m_s, c_L_s: pl.c_L_s };
    let opts = QuasiOptions { duration_s: 30.0, sample_dt_s: 0.01, r_limit_m: 0.02, ..Default::default() };
    let nl = solve_nonlinear(&params, 1e-4, 0.0, &opts).unwrap();
    let li = solve_linear(&params, 1e-4, 0.0, &opts).unwrap();
    assert_eq!(nl.end, fitcoupling::sim::QuasiEnd::OffBeam);
    assert_eq!(li.end, fitcoupling::sim::QuasiEnd::OffBeam);
    assert!((nl.end_t_s - li.end_t_s).abs() < 1e-6, "{} vs {}", nl.end_t_s, li.end_t_s);
    let last = li.samples.last().unwrap();
    assert!((last.r_m.abs() - 0.02).abs() < 1e-9);
    // Before the drop-off every sample is inside.
    assert!(li.samples[..li.samples.len() - 1].iter().all(|s| s.r_m.abs() <= 0.02));
}

#[test]
fn drop_off_reasons() {
    // Off the beam: the unstable Eq. 19 craft from 1 mm, 10 mm radius.
    let mut sim_cfg = hover_config(110.0, 25.0);
    sim_cfg.beam_radius_m = 0.01;
    sim_cfg.duration_s = 30.0;
    let model = CouplingModel { plane: Some(eq19_plane()), xy: None, axial: None };
    let sim = PulsedSim::new(&model, &sim_cfg).unwrap();
    let launch = Launch::at_rest([1e-3, 0.0, 0.06], 0.0, 0.0);
    let f = sim.simulate(&launch, &mut FixedBeam([0.0; 2]), None).unwrap();
    assert_eq!(f.summary.reason, DropReason::OffBeam);
    let last = f.pulses.last().unwrap();
    assert!(last.geometry.r_x_m.hypot(last.geometry.r_y_m) <= 0.01);
    assert_eq!(f.summary.n_pulses as usize, f.pulses.len());
    assert!((f.summary.duration_s - f.pulses.len() as f64 / 25.0).abs() < 1e-12);
    // The fast path gives the identical summary.
    assert_eq!(flight_summary(&sim, &launch).unwrap(), f.summary);

    // Low thrust: c_m_z at half the hover value, 0.1 s allowed.
    let mut c = hover_config(110.0, 50.0);
    c.c_m_z_fallback = Some(0.5 * c.hover_c_m_z());
    let s = PulsedSim::new(&CouplingModel::default(), &c).unwrap();
    let r = s.flight_summary(&Launch::at_rest([0.0, 0.0, 1.0], 0.0, 0.0)).unwrap();
    assert_eq!(r.reason, DropReason::LowThrust);
    assert!((r.duration_s - 0.1).abs() < 1e-12, "{}", r.duration_s);
    assert_eq!(r.n_pulses, 5);

    // Low thrust from the axial field: c_m_z falls off with the offset.
    let mut c = hover_config(110.0, 50.0);
    c.beam_radius_m = 1.0;
    let hover = c.hover_c_m_z();
    let axial = AxialField { c0: 1.2 * hover, sigma_theta: None, sigma_r: Some(0.01), altitude: None };
    let s = PulsedSim::new(&CouplingModel { plane: None, xy: None, axial: Some(axial) }, &c).unwrap();
    let inside = s.flight_summary(&Launch::at_rest([0.002, 0.0, 0.0], 0.0, 0.0)).unwrap();
    assert_eq!(inside.reason, DropReason::Duration);
    assert_eq!(inside.n_pulses, 250);
    assert!((inside.duration_s - 5.0).abs() < 1e-12);
    let outside = s.flight_summary(&Launch::at_rest([0.006, 0.0, 0.0], 0.0, 0.0)).unwrap();
    // 1.2/(1 + 0.36) < 1: below the weight from the first pulse.
    assert!(matches!(outside.reason, DropReason::LowThrust | DropReason::Ground), "{:?}", outside);

    // Ground: a launch at z = 0 with too little thrust falls back.
    let mut c = hover_config(110.0, 50.0);
    c.c_m_z_fallback = Some(0.3 * c.hover_c_m_z());
    c.low_thrust_time_s = f64::INFINITY;
    let s = PulsedSim::new(&CouplingModel::default(), &c).unwrap();
    let r = s.flight_summary(&Launch::default()).unwrap();
    assert_eq!(r.reason, DropReason::Ground);
    // Δv = 0.3·g·T; ground again at τ = 2Δv/g = 0.6·T.
    assert!((r.duration_s - 0.6 / 50.0).abs() < 1e-12, "{}", r.duration_s);
    assert_eq!(r.n_pulses, 1);
}

#[test]
fn hover_default_lifts_by_half_g_t_squared_per_pulse() {
    // c_m_z = m·g/P: each pulse gives Δv = g·T, so from rest the craft rises
    // g·T²/2 per period and the vertical speed before every pulse is 0.
    let c = hover_config(110.0, 25.0);
    let s = PulsedSim::new(&CouplingModel::default(), &c).unwrap();
    let f = s.simulate(&Launch::at_rest([0.0, 0.0, 0.06], 0.0, 0.0), &mut FixedBeam([0.0; 2]), None).unwrap();
    let t = 1.0 / 25.0;
    for (k, r) in f.pulses.iter().enumerate() {
        assert!(r.detail.velocity_m_per_s[2].abs() < 1e-12);
        let want = 0.06 + k as f64 * 0.5 * G0_M_S2 * t * t;
        assert!((r.position_m[2] - want).abs() < 1e-12);
        assert!((r.dp_n_s[2] - 0.070 * G0_M_S2 * t).abs() < 1e-15);
    }
    // Launched at v_z = −g·T/2 the sawtooth is symmetric: a true hover, the
    // same height before every pulse, and the apex g·T²/8 above it.
    let launch =
        Launch { velocity_m_per_s: [0.0, 0.0, -0.5 * G0_M_S2 * t], ..Launch::at_rest([0.0, 0.0, 0.06], 0.0, 0.0) };
    let f = s.simulate(&launch, &mut FixedBeam([0.0; 2]), None).unwrap();
    assert_eq!(f.summary.reason, DropReason::Duration);
    for r in &f.pulses {
        assert!((r.position_m[2] - 0.06).abs() < 1e-12);
    }
    assert!((f.summary.max_altitude_m - (0.06 + G0_M_S2 * t * t / 8.0)).abs() < 1e-12);
}

#[test]
fn xy_model_matches_the_plane_model_in_both_planes() {
    // A planar launch in the x–z (y–z) plane with the Eq. 19 slopes written as
    // an x/y model gives the plane model's trajectory: this pins the signs
    // ΔL_y = −E·c_L_x and ΔL_x = E·c_L_y.
    let pl = eq19_plane();
    let xf = |p: &PlaneField| XyField { b_theta_x: p.b_theta, b_x: p.b_s, ..Default::default() };
    let yf = |p: &PlaneField| XyField { b_theta_y: p.b_theta, b_y: p.b_s, ..Default::default() };
    let xy = XyModel { c_m_x: xf(&pl.c_m_s), c_L_x: xf(&pl.c_L_s), c_m_y: yf(&pl.c_m_s), c_L_y: yf(&pl.c_L_s) };
    let mut c = hover_config(110.0, 25.0);
    c.beam_radius_m = f64::INFINITY;
    c.duration_s = 3.0;
    let a = PulsedSim::new(&CouplingModel { plane: Some(pl), xy: None, axial: None }, &c).unwrap();
    let b = PulsedSim::new(&CouplingModel { plane: None, xy: Some(xy), axial: None }, &c).unwrap();
    for launch in [
        Launch::at_rest([1e-3, 0.0, 0.1], 0.01, 0.0),
        Launch::at_rest([0.0, -1e-3, 0.1], 0.01, 0.5 * std::f64::consts::PI),
    ] {
        let fa = a.simulate(&launch, &mut FixedBeam([0.0; 2]), None).unwrap();
        let fb = b.simulate(&launch, &mut FixedBeam([0.0; 2]), None).unwrap();
        assert_eq!(fa.pulses.len(), fb.pulses.len());
        let scale = fa.pulses.iter().map(|p| p.position_m[0].abs() + p.position_m[1].abs()).fold(0.0, f64::max);
        assert!(scale > 5e-3, "the motion must grow for a meaningful check");
        for (p, q) in fa.pulses.iter().zip(&fb.pulses) {
            for i in 0..3 {
                assert!((p.position_m[i] - q.position_m[i]).abs() < 1e-9 * scale.max(1.0));
                assert!((p.detail.axis[i] - q.detail.axis[i]).abs() < 1e-9);
            }
        }
    }
}

#[test]
fn beam_feedback_and_schedules() {
    let mut c = hover_config(110.0, 25.0);
    c.beam_radius_m = 0.01;
    c.duration_s = 5.0;
    let sim = PulsedSim::new(&CouplingModel { plane: Some(eq19_plane()), xy: None, axial: None }, &c).unwrap();
    let launch = Launch::at_rest([2e-3, 1e-3, 0.06], 0.0, 0.0);
    let fixed = sim.flight_summary(&launch).unwrap();
    assert_eq!(fixed.reason, DropReason::OffBeam);
    // Ideal feedback (gain 1, no latency, no noise): the beam sits on the
    // centre of mass at every pulse; the lateral coupling from offsets
    // vanishes and the flight lasts.
    let mut fb = BeamFeedback::new(1.0, 0, 0.0, 1, [0.0; 2]).unwrap();
    let f = sim.simulate(&launch, &mut fb, None).unwrap();
    assert_eq!(f.summary.reason, DropReason::Duration);
    assert!(f.pulses.iter().all(|p| [p.geometry.r_x_m, p.geometry.r_y_m] == [0.0, 0.0]));
    // Latency 3: the beam at pulse k is the position measured at pulse k−3.
    let mut fb = BeamFeedback::new(1.0, 3, 0.0, 1, [0.0; 2]).unwrap();
    let f = sim.simulate(&launch, &mut fb, None).unwrap();
    for k in 3..f.pulses.len() {
        assert_eq!(f.pulses[k].detail.beam_m, [f.pulses[k - 3].position_m[0], f.pulses[k - 3].position_m[1]]);
    }
    assert_eq!(f.pulses[2].detail.beam_m, [0.0, 0.0]);
    // Noise is seeded: same seed, same flight; another seed, another flight.
    let run =
        |seed| sim.simulate(&launch, &mut BeamFeedback::new(0.5, 1, 1e-4, seed, [0.0; 2]).unwrap(), None).unwrap();
    assert_eq!(run(7).pulses, run(7).pulses);
    assert_ne!(run(7).pulses, run(8).pulses);
    // A schedule is interpolated linearly and held at its ends.
    let mut s = BeamSchedule::new(vec![[0.0, 0.0, 0.0], [1.0, 1e-3, -2e-3]]).unwrap();
    assert_eq!(s.at(0.25), [0.25e-3, -0.5e-3]);
    assert_eq!(s.at(3.0), [1e-3, -2e-3]);
    let f = sim.simulate(&launch, &mut s, None).unwrap();
    assert!((f.pulses[5].detail.beam_m[0] - 0.2e-3).abs() < 1e-15);
    assert!(matches!(
        BeamSchedule::new(vec![[0.0, 0.0, 0.0], [0.0, 1.0, 1.0]]),
        Err(SimError::Schedule { row: 1, .. })
    ));
    // A closure: the beam follows a circle.
    let mut circle = BeamFn(|_k: u64, t: f64, _s: &fitcoupling::sim::RigidState| [1e-3 * t.cos(), 1e-3 * t.sin()]);
    let f = sim.simulate(&launch, &mut circle, None).unwrap();
    assert!((f.pulses[10].detail.beam_m[1] - 1e-3 * (0.4f64).sin()).abs() < 1e-15);
}

#[test]
fn energy_jitter_is_seeded_with_the_given_spread() {
    let mut c = hover_config(110.0, 25.0);
    c.energy_jitter_rel = 0.05;
    c.duration_s = 40.0;
    c.beam_radius_m = f64::INFINITY;
    let s = PulsedSim::new(&CouplingModel::default(), &c).unwrap();
    let launch = Launch { position_m: [0.0, 0.0, 10.0], seed: 3, ..Default::default() };
    let f = s.simulate(&launch, &mut FixedBeam([0.0; 2]), None).unwrap();
    let e: Vec<f64> = f.pulses.iter().map(|p| p.energy_j).collect();
    let n = e.len() as f64;
    assert_eq!(n, 1000.0);
    let mean = e.iter().sum::<f64>() / n;
    let sd = (e.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    // Standard errors: 5.5/√1000 = 0.17 J on the mean, ~2.2% on the spread.
    assert!((mean - 110.0).abs() < 4.0 * 5.5 / n.sqrt(), "mean {mean}");
    assert!((sd / 5.5 - 1.0).abs() < 0.1, "sd {sd}");
    let again = s.simulate(&launch, &mut FixedBeam([0.0; 2]), None).unwrap();
    assert_eq!(again.pulses, f.pulses);
}

#[test]
fn tables_and_markers() {
    let mut c = hover_config(110.0, 25.0);
    c.duration_s = 1.0;
    c.beam_radius_m = f64::INFINITY;
    let sim = PulsedSim::new(&CouplingModel { plane: Some(eq19_plane()), xy: None, axial: None }, &c).unwrap();
    let launch = Launch { spin_rad_per_s: 20.0, ..Launch::at_rest([1e-3, 0.0, 0.06], 0.02, 0.3) };
    let f = sim.simulate(&launch, &mut FixedBeam([0.0; 2]), Some(500.0)).unwrap();
    assert_eq!(f.summary.reason, DropReason::Duration);
    assert_eq!(f.pulses.len(), 25);
    assert_eq!(f.frames.len(), 501);
    assert!((f.frames[500].t_s - 1.0).abs() < 1e-12);
    let pt = pulses_table(&f.pulses);
    assert_eq!(pt.n_rows(), 25);
    for col in
        ["pulse", "t_s", "r_x_m", "theta_rad", "offset_x_m", "energy_J", "dp_z_Ns", "dL_y_Nms", "c_L_s_N_m_s_per_J"]
    {
        assert!(pt.has(col), "{col}");
    }
    let ft = frames_table(&f.frames);
    assert_eq!(ft.n_rows(), 501);
    for col in ["t_s", "r_z_m", "q_w", "q_z", "n_x", "theta_x_rad", "beam_y_m"] {
        assert!(ft.has(col), "{col}");
    }
    // A marker on the axis, 20 mm above the centre of mass, sits at r + 0.02·n;
    // the quaternion's axis is n to rounding, throughout a spinning flight.
    for fr in &f.frames {
        let m = fr.body_to_lab([0.0, 0.0, 0.045], [0.0, 0.0, 0.025]);
        for i in 0..3 {
            assert!((m[i] - (fr.position_m[i] + 0.02 * fr.axis[i])).abs() < 1e-12);
        }
    }
    // Per-pulse records reproduce the coupling conventions:
    // Δp = E·(c_m_s·s + c_m_k·k + c_m_z·ẑ), ΔL = E·(c_L_k·s − c_L_s·k), and
    // the craft leans towards −s (docs/conventions.md).
    for p in &f.pulses {
        let (s, k) = fitcoupling::geometry::plane_basis(p.geometry.phi_rad);
        assert!(Vector3::from(p.detail.axis).dot(&s) <= 0.0);
        let dp =
            (s * p.coefficients.c_m_s + k * p.coefficients.c_m_k + Vector3::z() * p.coefficients.c_m_z) * p.energy_j;
        let dl = (s * p.coefficients.c_L_k - k * p.coefficients.c_L_s) * p.energy_j;
        assert!((dp - Vector3::from(p.dp_n_s)).norm() < 1e-15);
        assert!((dl - Vector3::from(p.dl_n_m_s)).norm() < 1e-18);
        let cs = eq19_plane().c_m_s.eval(p.geometry.theta_rad, p.geometry.r_s_m, p.geometry.r_k_m);
        assert!((cs - p.coefficients.c_m_s).abs() < 1e-15);
    }
}

#[test]
fn bad_settings_name_the_field() {
    let mut c = hover_config(110.0, 25.0);
    c.rep_rate_hz = -1.0;
    let e = PulsedSim::new(&CouplingModel::default(), &c).unwrap_err().to_string();
    assert!(e.contains("rep_rate_Hz"), "{e}");
    let mut c = hover_config(110.0, 25.0);
    c.inertia_axial_kg_m2 = None;
    let s = PulsedSim::new(&CouplingModel::default(), &c).unwrap();
    let e = s.flight_summary(&Launch { spin_rad_per_s: 10.0, ..Default::default() }).unwrap_err().to_string();
    assert!(e.contains("inertia_axial_kg_m2"), "{e}");
    let e = s.flight_summary(&Launch::at_rest([0.0, 0.0, -1.0], 0.0, 0.0)).unwrap_err().to_string();
    assert!(e.contains("position_m[2]"), "{e}");
    // A coefficient file without a laser section.
    let mut file = fitcoupling::coeffs::CoefficientFile::new();
    file.craft = Some(fitcoupling::coeffs::CraftSection {
        mass_kg: 0.07,
        inertia_transverse_kg_m2: 1e-4,
        inertia_axial_kg_m2: None,
    });
    let e = PulsedSim::from_coefficients(&file).unwrap_err().to_string();
    assert!(e.contains("$.laser"), "{e}");
}

#[test]
fn runs_on_the_shipped_eq19_file_without_axial_inertia() {
    // fixtures/paper_eq19.json has no J_a and no axial field: J_a is not
    // needed without spin, c_m_z is the hover value, and from near-perfect
    // alignment the unstable craft leaves the beam (paper §3.B.1).
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/paper_eq19.json");
    let file = fitcoupling::io::json::read_coefficients(&path).unwrap();
    let mut sim_cfg = PulsedConfig::from_coefficients(&file).unwrap();
    assert_eq!(sim_cfg.inertia_axial_kg_m2, None);
    assert!((sim_cfg.power_w() - 2750.0).abs() < 1e-9);
    sim_cfg.duration_s = 30.0;
    let sim = PulsedSim::new(&file.coupling_model(), &sim_cfg).unwrap();
    let r = sim.flight_summary(&Launch::at_rest([1e-4, 0.0, 0.06], 0.0, 0.0)).unwrap();
    assert_eq!(r.reason, DropReason::OffBeam);
    assert!(r.duration_s > 1.0 && r.duration_s < 30.0, "{r:?}");
    // Spin needs J_a.
    let e = sim.flight_summary(&Launch { spin_rad_per_s: 5.0, ..Default::default() }).unwrap_err();
    assert!(matches!(e, SimError::Missing { .. }));
}

/// The interleaved fast path of the launch maps gives every flight's
/// summary bit for bit, for both kernels, with energy jitter, with a number
/// of launches that is not a multiple of the lane count, and with a bad
/// launch in the middle (its error, in its place).
#[test]
fn interleaved_flights_equal_single_flights_bit_for_bit() {
    let mut c = hover_config(100.0, 50.0);
    c.duration_s = 2.0;
    c.energy_jitter_rel = 0.02;
    c.beam_radius_m = 0.01;
    let xy = XyModel {
        c_m_x: XyField { b_theta_x: -1e-4, b_x: -4e-4, sigma_x: Some(5e-3), ..Default::default() },
        c_L_x: XyField { b_theta_x: -4e-6, b_x: 2e-5, ..Default::default() },
        c_m_y: XyField { b_theta_y: -1e-4, b_y: -4e-4, ..Default::default() },
        c_L_y: XyField { b_theta_y: -4e-6, b_y: 2e-5, sigma_theta_y: Some(0.1), ..Default::default() },
    };
    let axial = Some(AxialField {
        c0: 0.070 * 9.80665 / 5000.0 * 1.02,
        sigma_theta: Some(0.2),
        sigma_r: Some(0.01),
        altitude: None,
    });
    for model in [
        CouplingModel { plane: Some(eq19_plane()), xy: None, axial },
        CouplingModel { plane: None, xy: Some(xy), axial },
    ] {
        let sim = PulsedSim::new(&model, &c).unwrap();
        let mut launches: Vec<Launch> = (0..23)
            .map(|i| {
                let mut l = Launch::at_rest([1e-4 * i as f64, -5e-5 * i as f64, 0.05], 2e-3 * (i % 7) as f64, 0.3);
                l.seed = 1000 + i;
                l
            })
            .collect();
        launches[9].position_m[2] = -1.0;
        let batch = sim.flight_summaries(&launches);
        assert_eq!(batch.len(), launches.len());
        let mut reasons = std::collections::BTreeSet::new();
        for (l, b) in launches.iter().zip(&batch) {
            match (sim.flight_summary(l), b) {
                (Ok(one), Ok(b)) => {
                    assert_eq!(one.duration_s.to_bits(), b.duration_s.to_bits());
                    assert_eq!(one.max_altitude_m.to_bits(), b.max_altitude_m.to_bits());
                    assert_eq!((one.reason, one.n_pulses), (b.reason, b.n_pulses));
                    reasons.insert(format!("{:?}", b.reason));
                }
                (Err(e1), Err(e2)) => assert_eq!(e1.to_string(), e2.to_string()),
                (one, b) => panic!("{one:?} vs {b:?}"),
            }
        }
        assert!(reasons.len() >= 2, "the launches should end in different ways: {reasons:?}");
    }
}

// ---------------------------------------------------------------------------
// Altitude dependence of c_m_z, f(z) = 1/(1+((z−z_f)/z_R)²) (issue 10, Fig. 6).

/// A vertical hover craft on the beam axis with c0 = 2·m·g/P and the focus at
/// z_f = 0.8 m, z_R = 0.5 m: c0·f(z)·P = m·g at z = z_f ± z_R (f = 1/2).
fn altitude_sim(duration: f64) -> (PulsedSim, AltitudeFactor, f64) {
    let mut c = hover_config(110.0, 25.0);
    c.duration_s = duration;
    c.beam_radius_m = f64::INFINITY;
    let law = AltitudeFactor { z_focus_m: 0.8, z_rayleigh_m: 0.5 };
    let c0 = 2.0 * c.hover_c_m_z();
    let axial = AxialField { c0, sigma_theta: None, sigma_r: None, altitude: Some(law) };
    let sim = PulsedSim::new(&CouplingModel { plane: None, xy: None, axial: Some(axial) }, &c).unwrap();
    (sim, law, c0)
}

/// The pulse-instant altitudes z_k of a vertical launch at z with v_z.
fn pulse_altitudes(sim: &PulsedSim, z: f64, vz: f64) -> (Vec<f64>, Vec<f64>) {
    let mut l = Launch::at_rest([0.0, 0.0, z], 0.0, 0.0);
    l.velocity_m_per_s[2] = vz;
    let f = sim.simulate(&l, &mut FixedBeam([0.0, 0.0]), None).unwrap();
    assert_eq!(f.summary.reason, DropReason::Duration, "{:?}", f.summary);
    (f.pulses.iter().map(|p| p.t_s).collect(), f.pulses.iter().map(|p| p.position_m[2]).collect())
}

#[test]
fn coupling_falling_with_altitude_holds_the_hover_at_c0_f_p_equal_m_g() {
    let (sim, law, c0) = altitude_sim(5.0);
    let cfg = sim.config().clone();
    let (m, g, dt, e) = (cfg.mass_kg, cfg.g_m_s2, 1.0 / cfg.rep_rate_hz, cfg.pulse_energy_j);
    let [z_lo, z_star] = law.equilibria(m * g / (c0 * cfg.power_w())).unwrap();
    assert!((z_star - 1.3).abs() < 1e-12 && (z_lo - 0.3).abs() < 1e-12);
    assert!((c0 * law.eval(z_star) * cfg.power_w() - m * g).abs() < 1e-12);

    // The periodic pulsed orbit: each pulse turns v = −g·T/2 into +g·T/2.
    let (_, z) = pulse_altitudes(&sim, z_star, -0.5 * g * dt);
    assert_eq!(z.len(), 125);
    let worst = z.iter().map(|v| (v - z_star).abs()).fold(0.0, f64::max);
    assert!(worst < 1e-9, "equilibrium drifts by {worst:e} m");
    // The recorded c_m_z carries f(z): c_m_z·E = m·g·T at z*.
    let f = sim.simulate(&Launch::at_rest([0.0, 0.0, z_star], 0.0, 0.0), &mut FixedBeam([0.0, 0.0]), None).unwrap();
    assert!((f.pulses[0].coefficients.c_m_z * e - m * g * dt).abs() < 1e-12 * m * g * dt);

    // Above the focus the equilibrium is stable: 2 mm stays 2 mm.
    let a = 2e-3;
    let (_, z) = pulse_altitudes(&sim, z_star + a, -0.5 * g * dt);
    let worst = z.iter().map(|v| (v - z_star).abs()).fold(0.0, f64::max);
    assert!(worst < 1.1 * a, "stable branch: deviation grew to {worst:e} m");
    // Below the focus it is unstable: thrust grows as the craft rises. The
    // linearised growth rate is √(c0·P·f'(z_lo)/m) ≈ 4.4/s, i.e. ×80 in 1 s.
    let (_, z) = pulse_altitudes(&sim, z_lo + a, -0.5 * g * dt);
    assert!(z[25] - z_lo > 20.0 * a, "unstable branch: z(1 s) − z_lo = {:e} m", z[25] - z_lo);
    assert!(z.iter().copied().fold(0.0, f64::max) > z_star, "the craft climbs past the stable altitude");
}

#[test]
fn pulsed_hover_oscillates_about_the_equilibrium_altitude_at_the_linearised_period() {
    let (sim, law, c0) = altitude_sim(10.0);
    let cfg = sim.config().clone();
    let (m, g, dt, e, p) = (cfg.mass_kg, cfg.g_m_s2, 1.0 / cfg.rep_rate_hz, cfg.pulse_energy_j, cfg.power_w());
    let z_star = law.equilibria(m * g / (c0 * p)).unwrap()[1];
    let a = 2e-3;
    let (t, z) = pulse_altitudes(&sim, z_star + a, -0.5 * g * dt);
    // Upward zero crossings of z_k − z*, linearly interpolated.
    let d: Vec<f64> = z.iter().map(|v| v - z_star).collect();
    let ups: Vec<f64> = (1..d.len())
        .filter(|&i| d[i - 1] < 0.0 && d[i] >= 0.0)
        .map(|i| t[i - 1] + dt * d[i - 1] / (d[i - 1] - d[i]))
        .collect();
    assert!(ups.len() >= 6, "{} crossings", ups.len());
    let period = (ups[ups.len() - 1] - ups[0]) / (ups.len() - 1) as f64;
    // Linearised law: m·δz̈ = c0·P·f'(z*)·δz, ω² = −c0·P·f'(z*)/m.
    let w2 = -c0 * p * law.derivative(z_star) / m;
    assert!((w2 - 2.0 * g).abs() < 1e-9 * g, "ω² = 2g for u* = 1: {w2}");
    let t_quasi = std::f64::consts::TAU / w2.sqrt();
    // The pulse-to-pulse map (kick κ·δz with κ = c0·E·f'(z*)/m, then drift T)
    // has trace 2 + κT and determinant 1: cos φ = 1 − ω²T²/2 per pulse.
    let kappa = c0 * e * law.derivative(z_star) / m;
    let t_pulsed = std::f64::consts::TAU * dt / (1.0 + 0.5 * kappa * dt).acos();
    assert!(1.0 - t_pulsed / t_quasi > 1e-3, "the pulse map is faster by (ωT)²/24");
    assert!((period / t_pulsed - 1.0).abs() < 2e-5, "period {period} s vs pulse map {t_pulsed} s");
    assert!((period / t_quasi - 1.0).abs() < 5e-3, "period {period} s vs 2π/ω = {t_quasi} s");
    // It oscillates about z*: the pulse altitudes average to it.
    let n = ups.len() - 1;
    let (i0, i1) = (t.iter().position(|&v| v >= ups[0]).unwrap(), t.iter().position(|&v| v >= ups[n]).unwrap());
    let mean = d[i0..i1].iter().sum::<f64>() / (i1 - i0) as f64;
    assert!(mean.abs() < 0.05 * a, "mean offset {mean:e} m");
}

#[test]
fn without_an_altitude_factor_nothing_changes() {
    // A file's z_focus without sigma_z is f ≡ 1: the same model, bit for bit.
    let dir = tempfile::tempdir().unwrap();
    let base = r#"{"format": "fitcoupling-coefficients/1",
        "craft": {"mass_kg": 0.07, "inertia_transverse_kg_m2": 1e-4},
        "laser": {"pulse_energy_J": 100.0, "rep_rate_Hz": 50.0},
        "plane": {"c_m_s": {"params": {"b_theta": -1.1459e-4, "b_s": -0.4, "sigma_s": 0.01}},
                  "c_L_s": {"params": {"b_theta": -4.0107e-6, "b_s": 0.02}}},
        "axial": {"c_m_z": {"params": {"c0": 2.0e-4, "sigma_r": 0.008AXTAIL}}}}"#;
    let read = |tail: &str| {
        let path = dir.path().join("c.json");
        let text = base.replace("AXTAIL", tail);
        std::fs::write(&path, &text).unwrap();
        fitcoupling::io::json::read_coefficients(&path)
    };
    let plain = read("").unwrap();
    let focus_only = read(r#", "z_focus": 0.3, "sigma_z": null"#).unwrap();
    assert_eq!(plain.coupling_model().axial.unwrap().altitude, None);
    assert_eq!(focus_only.coupling_model(), plain.coupling_model());
    // Written back, an axial field without altitude factor has no new keys.
    let back = fitcoupling::coeffs::FieldEntry::from_axial(&plain.coupling_model().axial.unwrap());
    assert_eq!(back.params.keys().collect::<Vec<_>>(), ["c0", "sigma_r", "sigma_theta"]);
    let a = PulsedSim::from_coefficients(&plain).unwrap();
    let b = PulsedSim::from_coefficients(&focus_only).unwrap();
    let l = Launch::at_rest_xy([0.0015, 0.0, 0.0], 0.01, 0.0);
    let fa = a.simulate(&l, &mut FixedBeam([0.0, 0.0]), None).unwrap();
    let fb = b.simulate(&l, &mut FixedBeam([0.0, 0.0]), None).unwrap();
    assert_eq!(fa, fb);

    // With the factor: read, round trip, and a different flight.
    let with = read(r#", "z_focus": 0.3, "sigma_z": 0.5"#).unwrap();
    let ax = with.coupling_model().axial.unwrap();
    assert_eq!(ax.altitude, Some(AltitudeFactor { z_focus_m: 0.3, z_rayleigh_m: 0.5 }));
    assert_eq!(fitcoupling::coeffs::FieldEntry::from_axial(&ax).axial_field(), ax);
    let fc = PulsedSim::from_coefficients(&with).unwrap().simulate(&l, &mut FixedBeam([0.0, 0.0]), None).unwrap();
    let z0 = fc.pulses[0].position_m[2];
    assert!(
        (fc.pulses[0].coefficients.c_m_z
            - 2.0e-4 * ax.altitude.unwrap().eval(z0) / (1.0 + (0.0015f64 / 0.008).powi(2)))
        .abs()
            < 1e-18
    );
    assert_ne!(fc.summary, fa.summary);

    // Bad widths name the parameter.
    let e = read(r#", "sigma_z": 0.0"#).unwrap_err().to_string();
    assert!(e.contains("$.axial.c_m_z.params.sigma_z"), "{e}");
    let e = read(r#", "z_f": 0.3"#).unwrap_err().to_string();
    assert!(e.contains("z_focus") && e.contains("sigma_z"), "{e}");
}

/// The design margin of b_θ^(m,s) for Eq. 19 (`stability::design`), flown:
/// 5% inside its δ = 0 end the pulsed craft stays on the beam for the whole
/// run, 5% outside it oscillates off the beam.
#[test]
fn a_craft_inside_the_design_margin_flies_longer_than_one_just_outside() {
    use fitcoupling::stability::{UncertaintyOptions, design};
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/paper_eq19.json");
    let file = fitcoupling::io::json::read_coefficients(&path).unwrap();
    let d = design::from_file(&file, &UncertaintyOptions::default()).unwrap();
    let edge = d.slopes.b_theta_m.beam_riding[0][0].unwrap();
    let fly = |b_theta_m: f64| {
        let mut f = file.clone();
        let field = f.plane.as_mut().unwrap().c_m_s.as_mut().unwrap();
        field.params.insert("b_theta".into(), Some(b_theta_m));
        let mut cfg = PulsedConfig::from_coefficients(&f).unwrap();
        cfg.duration_s = 30.0;
        let sim = PulsedSim::new(&f.coupling_model(), &cfg).unwrap();
        sim.flight_summary(&Launch::at_rest([1e-3, 0.0, 0.1], 0.0, 0.0)).unwrap()
    };
    let inside = fly(edge + 0.05 * edge.abs());
    let outside = fly(edge - 0.05 * edge.abs());
    eprintln!("edge {edge:e}: inside {inside:?}, outside {outside:?}");
    assert_eq!(inside.reason, DropReason::Duration, "{inside:?}");
    assert_eq!(outside.reason, DropReason::OffBeam, "{outside:?}");
    assert!(inside.duration_s > 2.0 * outside.duration_s, "{inside:?} vs {outside:?}");
}
