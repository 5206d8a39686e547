//! Tests of the lab frame's plain types: the beam frame, the campaign alignment.

use super::*;
use crate::pulses::MeasuredPulse;

#[test]
fn beam_frame_measures_from_the_beam_line() {
    let beam = BeamAxis::new("beam", [0.002, -0.001, 0.0], [0.005, 0.0, (1.0f64 - 0.005 * 0.005).sqrt()]).unwrap();
    let f = BeamFrame::new(&beam);
    let d = (f.vector(&beam.direction) - Vector3::z()).norm();
    assert!(d < 1e-14, "{d:e}");
    // A point on the axis has no lateral offset; 1 mm across it has 1 mm.
    let on = beam.point_m + 0.07 * beam.direction;
    let p = f.point(&on);
    assert!(p.x.abs() < 1e-14 && p.y.abs() < 1e-14 && (p.z - 0.07).abs() < 1e-14, "{p}");
    let across = on + Vector3::y() * 1e-3;
    assert!((f.point(&across).y - 1e-3).abs() < 1e-14);
}

#[test]
fn campaign_alignment_is_the_mean_over_flights() {
    let mut recs = Vec::new();
    for (flight, x) in [(1u32, 0.0019), (2, 0.0021), (3, 0.0020), (4, 0.0022)] {
        for _ in 0..3 {
            let mut r = MeasuredPulse { flight, ..Default::default() };
            r.geometry.r_x_m.value = x;
            recs.push(r);
        }
    }
    let a = CampaignAlignment::from_pulses(&recs).unwrap();
    assert_eq!(a.n_flights, 4);
    assert!((a.offset_m.mean[0] - 0.00205).abs() < 1e-12);
    // sd of (1.9, 2.1, 2.0, 2.2) mm is 0.129 mm; / √4.
    assert!((a.offset_m.err[0] - 0.000129099 / 2.0).abs() < 1e-8, "{}", a.offset_m.err[0]);
    assert!(a.offset_m.chi2() > MISALIGNMENT_CHI2 && a.significant());
}
