//! Tests of the report's figures ([`super`]).

use super::*;
use crate::camera::Dlt;
use crate::coeffs::Field;
use crate::ingest::Observation2d;

fn lookup<'a>(v: &'a [(&'a str, Option<f64>)]) -> impl Fn(&str) -> Option<f64> + 'a {
    move |n: &str| v.iter().find(|(k, _)| *k == n).and_then(|(_, x)| *x)
}

#[test]
fn model_curves_are_eq18_and_eq21_of_the_coefficient_file() {
    let vals = [
        ("b_theta", Some(-2.1e-4)),
        ("b_s", Some(-3.0e-4)),
        ("b_k", Some(1.0e-5)),
        ("sigma_theta", Some(0.07)),
        ("sigma_s", None),
        ("sigma_k", Some(0.004)),
    ];
    let field = Field::from_params(vals.iter().map(|(n, v)| (*n, *v)));
    let pf = field.plane_field();
    for x in [[0.01, 0.002, -0.001], [-0.05, -0.004, 0.003], [0.1, 0.0, 0.0]] {
        let want = pf.eval(x[0], x[1], x[2]);
        assert!((model_at(ModelKind::Plane, &lookup(&vals), &x) - want).abs() <= 1e-15 * want.abs().max(1e-300));
    }
    let vx = [
        ("b_theta_x", Some(1.0)),
        ("b_x", Some(-2.0)),
        ("b_theta_y", Some(0.5)),
        ("b_y", Some(3.0)),
        ("sigma_theta_x", Some(0.1)),
        ("sigma_x", Some(0.01)),
        ("sigma_theta_y", None),
        ("sigma_y", Some(0.02)),
    ];
    let xf = Field::from_params(vx.iter().map(|(n, v)| (*n, *v))).xy_field();
    let x = [0.03, -0.004, 0.02, 0.006];
    let want = xf.eval(x[0], x[1], x[2], x[3]);
    assert!((model_at(ModelKind::Xy, &lookup(&vx), &x) - want).abs() <= 1e-15 * want.abs());
    let va = [("c0", Some(2e-4)), ("sigma_theta", Some(0.2)), ("sigma_r", Some(0.01))];
    let want = 2e-4 / ((1.0 + 0.25) * (1.0 + 0.25));
    assert!((model_at(ModelKind::Axial, &lookup(&va), &[0.1, 0.005]) - want).abs() < 1e-18);
}

#[test]
fn marker_residuals_are_the_reprojection_error_of_the_pose() {
    let rig = Rig::new(vec![
        Dlt::look_at(Vector3::new(1.0, 0.0, 0.1), Vector3::zeros(), Vector3::z(), 2000.0, [512.0, 512.0]).unwrap(),
    ]);
    let craft = Craft {
        name: String::new(),
        mass_kg: 0.07,
        inertia_transverse_kg_m2: 1e-4,
        inertia_axial_kg_m2: 1e-4,
        com_m: [0.0, 0.0, 0.01],
        markers_m: [("A".to_string(), [0.02, 0.0, 0.0]), ("B".to_string(), [0.0, 0.02, 0.03])].into_iter().collect(),
        points: Default::default(),
    };
    let rot = Rotation3::from_euler_angles(0.05, -0.02, 0.3);
    let com_body = Vector3::new(0.0, 0.0, 0.01);
    let com = Vector3::new(0.003, -0.002, 0.05);
    let axis = rot * Vector3::z();
    let pose = Pose {
        flight: 1,
        frame: 0,
        t_s: 0.0,
        com_m: com,
        rotation: rot,
        axis,
        attitude: Attitude::from_axis(&axis),
        rms_residual_m: 0.0,
        n_markers: 2,
        repairs: Default::default(),
    };
    let cam = rig.camera(1).unwrap();
    let mut obs = Vec::new();
    for (name, m, shift) in [("A", [0.02, 0.0, 0.0], (3.0, 4.0)), ("B", [0.0, 0.02, 0.03], (0.0, 0.0))] {
        let lab = rot * (Vector3::from(m) - com_body) + com;
        let (u, v) = cam.project(&lab);
        obs.push(Observation2d {
            flight: 1,
            frame: 0,
            t_s: 0.0,
            camera: 1,
            marker: name.into(),
            u_px: u + shift.0,
            v_px: v + shift.1,
        });
    }
    let r = marker_residuals(&Tracks::Image(obs), &[pose], Some(&rig), &craft);
    assert_eq!(r.unit, "px");
    let v = &r.by_camera[&1];
    assert!((v[0] - 5.0).abs() < 1e-9 && v[1] < 1e-9, "{v:?}");
    assert!((r.by_marker[&("A".to_string(), 1)].0 - 25.0).abs() < 1e-7);
}
