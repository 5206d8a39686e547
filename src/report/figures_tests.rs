//! Tests of the report's figures ([`super`]).

use super::*;
use crate::coeffs::FieldEntry;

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
    let field = FieldEntry::from_params(vals.iter().map(|(n, v)| (*n, *v)));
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
    let xf = FieldEntry::from_params(vx.iter().map(|(n, v)| (*n, *v))).xy_field();
    let x = [0.03, -0.004, 0.02, 0.006];
    let want = xf.eval(x[0], x[1], x[2], x[3]);
    assert!((model_at(ModelKind::Xy, &lookup(&vx), &x) - want).abs() <= 1e-15 * want.abs());
    let va = [("c0", Some(2e-4)), ("sigma_theta", Some(0.2)), ("sigma_r", Some(0.01))];
    let want = 2e-4 / ((1.0 + 0.25) * (1.0 + 0.25));
    assert!((model_at(ModelKind::Axial, &lookup(&va), &[0.1, 0.005]) - want).abs() < 1e-18);
}
