//! The paper's sign convention, end to end (docs/conventions.md).
//!
//! One flight built by hand in the paper's quadrant I (Fig. 1: "the craft is
//! on the right hand side of the beam and points to the beam center"): the
//! centre of mass at r_x = +3 mm, the apex leaning towards the beam axis
//! (n_x < 0), and every pulse pushing it back towards the axis (Δp_x < 0)
//! with an angular impulse that leans it further (as b_θ^(m,s) < 0, θ > 0
//! and the paper's b_θ^(L,s) < 0 … here simply a chosen sign). The ingest must
//! then write θ > 0, θx > 0, r_s > 0, r_x > 0, c_m_s < 0 (towards the axis),
//! and c_L_s > 0 (the angular impulse raises θ, Eq. (3): J·θ̈ = c_L·P).

use crate::support::ingest_flight as flight;

use fitcoupling::craft::Craft;
use fitcoupling::ingest::{IngestConfig, LaserPulse, LaserSource, Observation2d, Tracks, ingest};
use fitcoupling::pulses::to_table as pulse_table;
use nalgebra::{Rotation3, Vector3};

#[test]
fn quadrant_one_pulse_has_the_papers_signs() {
    let craft = Craft::paper_hover();
    let rig = flight::rig();
    let (m, jt) = (craft.mass_kg, craft.inertia_transverse_kg_m2);
    let g = flight::G;
    let (fps, period, e) = (500.0, 0.04, 110.0);
    let body: Vec<(String, Vector3<f64>)> =
        craft.markers_m.iter().map(|(k, v)| (k.clone(), Vector3::from(*v) - Vector3::from(craft.com_m))).collect();
    // Lean towards −x by 30 mrad: a rotation about −ŷ.
    let tilt = 0.03;
    let r0 = Rotation3::from_scaled_axis(Vector3::new(0.0, -tilt, 0.0));
    assert!((r0 * Vector3::z()).x < 0.0);
    // Each pulse: lateral impulse 2e-5 N·s towards −x, the vertical hover
    // impulse, and an angular impulse about −ŷ (leaning further towards −x).
    let dp = Vector3::new(-2e-5, 0.0, m * g * period);
    let dl = Vector3::new(0.0, -2e-7, 0.0);
    // Segments (t0, x0, v0, rotation at t0, ω).
    let mut segs =
        vec![(0.0, Vector3::new(0.003, 0.0, 0.06), Vector3::new(0.0, 0.0, 0.5 * g * period), r0, Vector3::zeros())];
    let pulses: Vec<f64> = (0..4).map(|k| 0.0213 + k as f64 * period).collect();
    let at = |s: &(f64, Vector3<f64>, Vector3<f64>, Rotation3<f64>, Vector3<f64>), t: f64| {
        let tau = t - s.0;
        (
            s.1 + s.2 * tau - Vector3::z() * 0.5 * g * tau * tau,
            Rotation3::from_scaled_axis(s.4 * tau) * s.3,
            s.2 - Vector3::z() * g * tau,
        )
    };
    for &tp in &pulses {
        let s = *segs.last().unwrap();
        let (x, r, v) = at(&s, tp);
        segs.push((tp, x, v + dp / m, r, s.4 + dl / jt));
    }
    let t_end = pulses[3] + period;
    let mut tracks = Vec::new();
    for frame in 0..(t_end * fps) as i64 {
        let t = frame as f64 / fps;
        let s = segs.iter().rev().find(|s| s.0 <= t).unwrap();
        let (x, r, _) = at(s, t);
        for (cam, dlt) in rig.cameras.iter().enumerate() {
            for (name, b) in &body {
                let (u, v) = dlt.project(&(r * b + x));
                tracks.push(Observation2d {
                    flight: 1,
                    frame,
                    t_s: t,
                    camera: cam as u32 + 1,
                    marker: name.clone(),
                    u_px: u,
                    v_px: v,
                });
            }
        }
    }
    let log: Vec<LaserPulse> = pulses.iter().map(|&t_s| LaserPulse { flight: 1, t_s, energy_j: e }).collect();
    let out =
        ingest(&Tracks::Image(tracks), Some(&rig), &craft, &LaserSource::Log(log), &IngestConfig::default()).unwrap();
    assert!(!out.pulses.is_empty());
    let table = pulse_table(&out.pulses);
    let col = |c: &str| table.f64(c).unwrap();
    let n = out.pulses.len();
    for i in 0..n {
        let (theta, theta_x, r_s, r_x) = (col("theta_rad")[i], col("theta_x_rad")[i], col("r_s_m")[i], col("r_x_m")[i]);
        assert!(theta > 0.02 && theta_x > 0.02, "θ {theta}, θx {theta_x}: leaning towards the axis is positive");
        assert!((theta - theta_x).abs() < 1e-6, "the plane of inclination is the x–z plane");
        assert!(r_s > 0.002 && r_x > 0.002, "r_s {r_s}, r_x {r_x}");
        let (cms, cmx) = (col("c_m_s")[i], col("c_m_x")[i]);
        assert!((cms + 2e-5 / e).abs() < 1e-3 * 2e-5 / e, "c_m_s {cms}: towards the axis is negative");
        assert!((cmx - cms).abs() < 1e-12);
        let (cls, clx) = (col("c_L_s")[i], col("c_L_x")[i]);
        assert!((cls - 2e-7 / e).abs() < 1e-3 * 2e-7 / e, "c_L_s {cls}: raising θ is positive");
        assert!((clx - cls).abs() < 1e-12);
        // The k plane sees none of it.
        assert!(col("r_k_m")[i].abs() < 1e-6 && col("c_m_k")[i].abs() < 1e-9 && col("c_L_k")[i].abs() < 1e-10);
    }
}
