//! The replay read back with the `mcap` crate: the per-frame state against
//! values computed here from each pose's rotation and position, the markers
//! against the triangulated positions and residuals, the prediction against
//! Eqs. (18) and the axial model written out by hand for the fixtures' truth
//! coefficients, and the layout in `docs/` against the topics and fields.

use std::collections::{BTreeMap, BTreeSet};

use nalgebra::{Rotation3, Vector3};
use serde_json::Value;

use super::*;
use crate::geometry::Attitude;
use crate::pose::Repairs;
use crate::pulses::{Geometry, to_table};

const TRUTH: &str = include_str!("../../../fixtures/truth_hover.json");
const LAYOUT: &str = include_str!("../../../docs/foxglove-layout.json");

fn craft() -> Craft {
    let markers_m: BTreeMap<String, [f64; 3]> = [
        ("A1", [0.03, 0.0, 0.015]),
        ("A2", [0.0, 0.03, 0.04]),
        ("B1", [-0.03, 0.0, 0.015]),
        ("B2", [0.0, -0.03, 0.04]),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect();
    Craft {
        name: "test".into(),
        mass_kg: 0.07,
        inertia_transverse_kg_m2: 1e-4,
        inertia_axial_kg_m2: 1.2e-4,
        com_m: [0.0, 0.0, 0.025],
        markers_m,
        points: BTreeMap::new(),
    }
}

/// A tilted beam off the origin, so that the beam frame is not the lab's.
fn beam() -> BeamAxis {
    BeamAxis { point_m: Vector3::new(0.004, -0.003, 0.01), direction: Vector3::new(0.02, -0.01, 1.0).normalize() }
}

fn pose(flight: u32, frame: i64, t_s: f64) -> Pose {
    let k = frame as f64;
    let rotation = Rotation3::from_euler_angles(0.03 + 0.01 * k, -0.05 + 0.004 * k, 0.2 * k);
    let axis = rotation * Vector3::z();
    Pose {
        flight,
        frame,
        t_s,
        com_m: Vector3::new(0.002 - 0.001 * k, -0.001 + 0.0005 * k, 0.06 + 0.01 * k),
        rotation,
        axis,
        attitude: Attitude::from_axis(&axis),
        rms_residual_m: 1e-5,
        n_markers: 4,
        repairs: Repairs::default(),
    }
}

fn poses() -> Vec<Pose> {
    let mut v: Vec<Pose> = (0..5).map(|i| pose(1, i, 0.002 * i as f64)).collect();
    v.extend((0..4).map(|i| pose(2, i, 0.5 + 0.002 * i as f64)));
    v
}

/// The markers of every pose, placed by the pose plus a known error, and a
/// frame (flight 1, frame 7) without a pose.
fn markers(poses: &[Pose], craft: &Craft) -> Vec<TriangulatedMarker> {
    let com = Vector3::from(craft.com_m);
    let mut out = Vec::new();
    for p in poses {
        for (m, b) in craft.markers_m.values().enumerate() {
            let err = Vector3::new(1e-4 * m as f64, -2e-4, 3e-4 * p.frame as f64);
            let x = p.rotation * (Vector3::from(*b) - com) + p.com_m + err;
            out.push(TriangulatedMarker {
                flight: p.flight,
                frame: p.frame,
                t_s: p.t_s,
                marker: m as u32,
                position_m: x.into(),
                residual_px: 0.1 + 0.05 * m as f64 + 0.01 * p.frame as f64,
                n_cameras: 2 + (m as u32 % 2),
            });
        }
    }
    out.push(TriangulatedMarker {
        flight: 1,
        frame: 7,
        t_s: 0.014,
        marker: 2,
        position_m: [0.01, 0.02, 0.3],
        residual_px: 4.5,
        n_cameras: 2,
    });
    out
}

/// Three pulse records with the values the replay reads (errors 0, the
/// other coefficients 0).
fn pulses() -> Vec<MeasuredPulse> {
    let m = |v: f64| Measured::new(v, 0.0);
    let one =
        |flight: u32, pulse: u32, t_s: f64, energy_j: f64, pos: [f64; 3], g: [f64; 8], c_m_z: f64, dp: [f64; 3]| {
            let mut p =
                MeasuredPulse { flight, pulse, t_s: m(t_s), energy_j, position_m: pos.map(m), ..Default::default() };
            let [theta_rad, phi_rad, r_s_m, r_k_m, theta_x_rad, theta_y_rad, r_x_m, r_y_m] = g.map(m);
            p.geometry = Geometry { theta_rad, phi_rad, r_s_m, r_k_m, theta_x_rad, theta_y_rad, r_x_m, r_y_m };
            p.coefficients.c_m_z = m(c_m_z);
            p.dp_n_s = dp.map(m);
            p
        };
    vec![
        one(
            1,
            1,
            0.003,
            110.0,
            [0.001, -0.001, 0.07],
            [0.05, 0.3, 0.004, 0.001, 0.04, 0.02, 0.003, 0.002],
            2.4e-4,
            [1e-3, 2e-3, 0.026],
        ),
        one(
            1,
            2,
            0.007,
            105.0,
            [0.0, 0.0005, 0.09],
            [0.02, -2.0, -0.002, 0.003, -0.01, 0.015, 0.0025, -0.003],
            2.5e-4,
            [-2e-3, 1e-3, 0.027],
        ),
        one(
            2,
            1,
            0.503,
            98.0,
            [-0.002, 0.001, 0.08],
            [0.11, 1.2, 0.01, -0.006, 0.03, 0.1, -0.004, 0.009],
            f64::NAN,
            [0.0; 3],
        ),
    ]
}

/// No flight labels.
static NO_LABELS: BTreeMap<u32, String> = BTreeMap::new();

/// The replay of these inputs along the fixtures' beam, without flight labels.
fn replay<'a>(
    poses: &'a [Pose],
    pulses: &'a [MeasuredPulse],
    craft: &'a Craft,
    markers: &'a [TriangulatedMarker],
    coefficients: Option<&'a CoefficientFile>,
) -> Replay<'a> {
    Replay { poses, pulses, flight_labels: &NO_LABELS, craft, beam: beam(), markers, coefficients }
}

fn truth() -> CoefficientFile {
    serde_json::from_str(TRUTH).unwrap()
}

/// The messages of the MCAP written for these inputs: topic → (schema, bodies).
fn read_back(r: &Replay) -> BTreeMap<String, (String, Vec<(u64, Value)>)> {
    let bytes = replay_bytes(r).unwrap();
    let mut out: BTreeMap<String, (String, Vec<(u64, Value)>)> = BTreeMap::new();
    for m in ::mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().unwrap();
        assert_eq!((schema.encoding.as_str(), m.channel.message_encoding.as_str()), ("jsonschema", "json"));
        let sj: Value = serde_json::from_slice(&schema.data).unwrap();
        assert_eq!(sj["title"].as_str(), Some(schema.name.as_str()));
        let e = out.entry(m.channel.topic.clone()).or_insert_with(|| (schema.name.clone(), Vec::new()));
        e.1.push((m.log_time, serde_json::from_slice(&m.data).unwrap()));
    }
    out
}

fn num(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * b.abs().max(1.0) || (a.is_nan() && b.is_nan())
}

#[test]
fn every_topic_is_written_with_its_schema() {
    let (p, c, t) = (poses(), craft(), pulses());
    let m = markers(&p, &c);
    let coeffs = truth();
    let r = replay(&p, &t, &c, &m, Some(&coeffs));
    let got = read_back(&r);
    let counts: BTreeMap<&str, (&str, usize)> =
        got.iter().map(|(k, (s, v))| (k.as_str(), (s.as_str(), v.len()))).collect();
    let frames_with_markers = p.len() + 1;
    let want: BTreeMap<&str, (&str, usize)> = [
        (TOPIC_TF, ("foxglove.FrameTransform", p.len() + 2)),
        (TOPIC_CRAFT, ("foxglove.SceneUpdate", 2)),
        (TOPIC_BEAM, ("foxglove.SceneUpdate", 2)),
        (TOPIC_ARROWS, ("foxglove.SceneUpdate", 2)),
        (TOPIC_PREDICTED, ("foxglove.SceneUpdate", 3)),
        (TOPIC_MARKER_CLOUD, ("foxglove.PointCloud", frames_with_markers)),
        (TOPIC_PULSES, ("fitcoupling.Pulse", 3)),
        (TOPIC_POSE_STATE, ("fitcoupling.PoseState", p.len())),
        (TOPIC_MARKERS, ("fitcoupling.Markers", frames_with_markers)),
    ]
    .into_iter()
    .collect();
    assert_eq!(counts, want);
    assert_eq!(TOPICS.iter().copied().collect::<BTreeSet<_>>(), want.keys().copied().collect());
    // Without markers or a fit (`fitcoupling ingest`): those topics are absent.
    let r = Replay { markers: &[], coefficients: None, ..r };
    let got = read_back(&r);
    for t in [TOPIC_MARKERS, TOPIC_MARKER_CLOUD, TOPIC_PREDICTED] {
        assert!(!got.contains_key(t), "{t}");
    }
    for (_, v) in &got[TOPIC_PULSES].1 {
        assert!(v.as_object().unwrap().keys().all(|k| !k.ends_with(PRED_SUFFIX) && k != "prediction_model"), "{v}");
    }
}

/// θ, φ, θx, θy, r, r_x, r_y, r_s, r_k and z of each frame, computed here
/// from the pose's rotation and position and the beam line: the beam frame
/// is nalgebra's minimal rotation taking the beam direction to ẑ.
#[test]
fn pose_state_is_the_pose_in_the_beam_frame() {
    let (p, c, t) = (poses(), craft(), pulses());
    let b = beam();
    let r = replay(&p, &t, &c, &[], None);
    let got = read_back(&r);
    let (schema, msgs) = &got[TOPIC_POSE_STATE];
    assert_eq!(schema, "fitcoupling.PoseState");
    assert_eq!(msgs.len(), p.len());
    let to_beam = Rotation3::rotation_between(&b.direction, &Vector3::z()).unwrap();
    for (pose, (log_time, v)) in p.iter().zip(msgs) {
        let keys: BTreeSet<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
        assert_eq!(keys, POSE_STATE_FIELDS.into_iter().collect());
        assert_eq!((v["flight"].as_u64(), v["frame"].as_i64()), (Some(u64::from(pose.flight)), Some(pose.frame)));
        let o = num(&v["flight_offset_s"]);
        assert_eq!(*log_time, ((pose.t_s + o) * 1e9).round() as u64);
        let n = to_beam * (pose.rotation * Vector3::z());
        let x = to_beam * (pose.com_m - b.point_m);
        let lean = Vector3::new(n.x, n.y, 0.0);
        let s = -lean / lean.norm();
        let k = Vector3::z().cross(&s);
        let rr = Vector3::new(x.x, x.y, 0.0);
        let want = [
            ("x_m", pose.com_m.x),
            ("y_m", pose.com_m.y),
            ("z_m", pose.com_m.z),
            ("theta_rad", n.z.acos()),
            ("phi_rad", s.y.atan2(s.x)),
            ("theta_x_rad", (-n.x).atan2(n.z)),
            ("theta_y_rad", (-n.y).atan2(n.z)),
            ("r_m", x.x.hypot(x.y)),
            ("r_x_m", x.x),
            ("r_y_m", x.y),
            ("r_s_m", rr.dot(&s)),
            ("r_k_m", rr.dot(&k)),
            ("z_beam_m", x.z),
            ("t_s", pose.t_s),
        ];
        for (name, w) in want {
            assert!(close(num(&v[name]), w, 1e-12), "frame {}: {name} = {} vs {w}", pose.frame, v[name]);
        }
        assert!(num(&v["theta_rad"]) > 0.01, "the poses lean");
    }
    // Flight 2 replays 1 s after flight 1 ends.
    let end1 = p.iter().filter(|q| q.flight == 1).map(|q| q.t_s).fold(f64::MIN, f64::max);
    let o2 = msgs.iter().find(|(_, v)| v["flight"] == 2).map(|(_, v)| num(&v["flight_offset_s"])).unwrap();
    assert!(close(0.5 + o2, end1 + FLIGHT_GAP_S, 1e-12), "{o2}");
}

fn unbase64(s: &str) -> Vec<u8> {
    let abc = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut bits = 0u32;
    let mut n = 0;
    let mut out = Vec::new();
    for c in s.bytes().filter(|c| *c != b'=') {
        bits = (bits << 6) | abc.iter().position(|a| *a == c).unwrap() as u32;
        n += 6;
        if n >= 8 {
            n -= 8;
            out.push((bits >> n) as u8);
        }
    }
    out
}

#[test]
fn base64_matches_the_rfc_vectors() {
    for (a, b) in
        [("", ""), ("f", "Zg=="), ("fo", "Zm8="), ("foo", "Zm9v"), ("foob", "Zm9vYg=="), ("fooba", "Zm9vYmE=")]
    {
        assert_eq!(base64(a.as_bytes()), b);
        assert_eq!(unbase64(b), a.as_bytes());
    }
}

/// The point cloud and `/markers` hold the triangulated positions and their
/// residuals; the deviation is the distance from the template placed by the
/// frame's pose (null in the frame without one).
#[test]
fn markers_are_the_triangulated_points_with_their_residuals() {
    let (p, c, t) = (poses(), craft(), pulses());
    let m = markers(&p, &c);
    let r = replay(&p, &t, &c, &m, None);
    let got = read_back(&r);
    let names: Vec<&String> = c.markers_m.keys().collect();
    let com = Vector3::from(c.com_m);
    let (clouds, json) = (&got[TOPIC_MARKER_CLOUD].1, &got[TOPIC_MARKERS].1);
    let mut seen = 0;
    for ((tc, cloud), (tj, frame)) in clouds.iter().zip(json) {
        assert_eq!(tc, tj);
        assert_eq!(cloud["frame_id"], LAB_FRAME);
        let fields: Vec<(&str, u64, u64)> = cloud["fields"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| (f["name"].as_str().unwrap(), f["offset"].as_u64().unwrap(), f["type"].as_u64().unwrap()))
            .collect();
        assert_eq!(fields.iter().map(|f| f.0).collect::<Vec<_>>(), CLOUD_FIELDS);
        assert!(fields.iter().enumerate().all(|(k, f)| f.1 == 8 * k as u64 && f.2 == 8));
        let stride = cloud["point_stride"].as_u64().unwrap() as usize;
        let data = unbase64(cloud["data"].as_str().unwrap());
        let points: Vec<Vec<f64>> = data
            .chunks(stride)
            .map(|c| c.chunks(8).map(|b| f64::from_le_bytes(b.try_into().unwrap())).collect())
            .collect();
        let (flight, fr) = (frame["flight"].as_u64().unwrap() as u32, frame["frame"].as_i64().unwrap());
        let want: Vec<&TriangulatedMarker> = m.iter().filter(|x| x.flight == flight && x.frame == fr).collect();
        let items = frame["markers"].as_array().unwrap();
        assert_eq!((points.len(), items.len()), (want.len(), want.len()));
        let pose = p.iter().find(|q| q.flight == flight && q.frame == fr);
        let mut max_res = f64::NAN;
        for ((pt, item), w) in points.iter().zip(items).zip(&want) {
            let keys: BTreeSet<&str> = item.as_object().unwrap().keys().map(String::as_str).collect();
            assert_eq!(keys, MARKER_FIELDS.into_iter().collect());
            assert_eq!(&pt[..4], &[w.position_m[0], w.position_m[1], w.position_m[2], w.residual_px]);
            assert_eq!(pt[5], f64::from(w.marker));
            assert_eq!(item["marker"].as_str(), Some(names[w.marker as usize].as_str()));
            let xyz = [num(&item["x_m"]), num(&item["y_m"]), num(&item["z_m"])];
            assert_eq!((xyz, num(&item["residual_px"])), (w.position_m, w.residual_px));
            assert_eq!(item["n_cameras"].as_u64(), Some(u64::from(w.n_cameras)));
            let dev = pose.map(|q| {
                let b = Vector3::from(c.markers_m[names[w.marker as usize]]) - com;
                (q.rotation * b + q.com_m - Vector3::from(w.position_m)).norm()
            });
            match dev {
                Some(d) => {
                    assert!(close(pt[4], d, 1e-12) && close(num(&item["deviation_m"]), d, 1e-12));
                    assert!(d > 1e-4, "the known error is seen");
                }
                None => assert!(pt[4].is_nan() && item["deviation_m"].is_null()),
            }
            max_res = max_res.max(w.residual_px);
            seen += 1;
        }
        assert_eq!(num(&frame["max_residual_px"]), max_res);
    }
    assert_eq!(seen, m.len());
    // A marker index outside the template is refused, naming the frame.
    let mut bad = m.clone();
    bad[3].marker = 9;
    let r = Replay { markers: &bad, ..r };
    assert!(matches!(
        replay_messages(&r),
        Err(FoxgloveError::UnknownMarker { flight: 1, frame: 0, index: 9, markers: 4 })
    ));
}

/// Lorentz factor, written out here (not `crate::coupling::lorentz`).
fn lf(x: f64, s: f64) -> f64 {
    1.0 + (x / s) * (x / s)
}

/// The predicted fields and impulses against Eq. (18) and the axial model
/// with the truth's parameters, evaluated here; the measured and predicted
/// arrows sit at the pulse's centre of mass in the beam frame.
#[test]
fn predicted_impulse_is_the_truth_model_at_the_pulse_state() {
    let (p, c, t) = (poses(), craft(), pulses());
    let coeffs = truth();
    let b = beam();
    let r = replay(&p, &t, &c, &[], Some(&coeffs));
    let got = read_back(&r);
    let msgs = &got[TOPIC_PULSES].1;
    let param = |f: &Value, k: &str| f["params"][k].as_f64().unwrap();
    let tj: Value = serde_json::from_str(TRUTH).unwrap();
    let table = to_table(&t);
    let col = |n: &str| table.f64(n).unwrap();
    let (th, ph, rs, rk, e) = (col("theta_rad"), col("phi_rad"), col("r_s_m"), col("r_k_m"), col("energy_J"));
    let eq18 = |f: &Value, i: usize| {
        (param(f, "b_theta") * th[i] + param(f, "b_s") * rs[i] + param(f, "b_k") * rk[i])
            / (lf(th[i], param(f, "sigma_theta")) * lf(rs[i], param(f, "sigma_s")) * lf(rk[i], param(f, "sigma_k")))
    };
    let ax = &tj["axial"]["c_m_z"];
    assert!(ax["params"].get("sigma_z").is_none(), "the truth has no altitude factor");
    let to_beam = Rotation3::rotation_between(&b.direction, &Vector3::z()).unwrap();
    let arrows = &got[TOPIC_ARROWS].1;
    let predicted = &got[TOPIC_PREDICTED].1;
    for (i, (_, v)) in msgs.iter().enumerate() {
        let pl = &tj["plane"];
        let (cms, cmk, cls, clk) =
            (eq18(&pl["c_m_s"], i), eq18(&pl["c_m_k"], i), eq18(&pl["c_L_s"], i), eq18(&pl["c_L_k"], i));
        let r = rs[i].hypot(rk[i]);
        let cmz = param(ax, "c0") / (lf(th[i], param(ax, "sigma_theta")) * lf(r, param(ax, "sigma_r")));
        let (s, k) = (Vector3::new(ph[i].cos(), ph[i].sin(), 0.0), Vector3::new(-ph[i].sin(), ph[i].cos(), 0.0));
        let dp = (s * cms + k * cmk + Vector3::z() * cmz) * e[i];
        // ΔL/E = c_L_s·(s × ẑ) + c_L_k·(k × ẑ).
        let dl = (s.cross(&Vector3::z()) * cls + k.cross(&Vector3::z()) * clk) * e[i];
        let want = [
            ("c_m_s_pred", cms),
            ("c_m_k_pred", cmk),
            ("c_L_s_pred", cls),
            ("c_L_k_pred", clk),
            ("c_m_z_pred", cmz),
            ("dp_x_Ns_pred", dp.x),
            ("dp_y_Ns_pred", dp.y),
            ("dp_z_Ns_pred", dp.z),
            ("dL_x_Nms_pred", dl.x),
            ("dL_y_Nms_pred", dl.y),
        ];
        for (name, w) in want {
            assert!(close(num(&v[name]), w, 1e-12), "pulse {i}: {name} = {} vs {w}", v[name]);
        }
        assert_eq!(v["prediction_model"], "plane");
        // The truth has no x/y model: no c_m_x_pred.
        assert!(v.get("c_m_x_pred").is_none());
        // Measured values stay as they were, NaN as null.
        assert_eq!(v["dp_z_Ns"].as_f64(), Some(col("dp_z_Ns")[i]));
        assert_eq!(v["c_m_z"].as_f64(), Some(col("c_m_z")[i]).filter(|x| x.is_finite()));
        // The predicted arrow: at the centre of mass in the beam frame, along Δp_pred.
        let at = to_beam * (Vector3::new(col("x_m")[i], col("y_m")[i], col("z_m")[i]) - b.point_m);
        let a = &predicted[i].1["entities"][0]["arrows"][0];
        let pos = &a["pose"]["position"];
        assert!((Vector3::new(num(&pos["x"]), num(&pos["y"]), num(&pos["z"])) - at).norm() < 1e-12);
        let q = &a["pose"]["orientation"];
        let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            num(&q["w"]),
            num(&q["x"]),
            num(&q["y"]),
            num(&q["z"]),
        ));
        assert!((q * Vector3::x() - dp.normalize()).norm() < 1e-9);
        assert_eq!(predicted[i].1["entities"][0]["frame_id"], BEAM_FRAME);
    }
    // The measured arrows (pulse 3 has Δp = 0: none) sit at the same places.
    for (i, (_, a)) in arrows.iter().enumerate() {
        let at = to_beam * (Vector3::new(col("x_m")[i], col("y_m")[i], col("z_m")[i]) - b.point_m);
        let pos = &a["entities"][0]["arrows"][0]["pose"]["position"];
        assert!((Vector3::new(num(&pos["x"]), num(&pos["y"]), num(&pos["z"])) - at).norm() < 1e-12);
    }
    // The x/y model is used where the file has no plane model.
    let mut xy_only = truth();
    xy_only.plane = None;
    let s = ModelInputs {
        theta_rad: 0.1,
        phi_rad: 0.4,
        r_s_m: 0.01,
        r_k_m: 0.0,
        theta_x_rad: 0.05,
        theta_y_rad: 0.02,
        r_x_m: 0.003,
        r_y_m: 0.004,
        z_m: 0.5,
        energy_j: 100.0,
    };
    let pr = predict(&xy_only, &s);
    assert_eq!(pr.lateral, None, "neither plane nor x/y model: no lateral prediction");
    assert!(pr.dp_n_s[0].is_nan() && pr.dp_n_s[2].is_finite());
    xy_only.xy = Some(crate::coeffs::XySection {
        c_m_x: Some(crate::coeffs::FieldEntry::from_params([("b_x", Some(-4e-4)), ("b_theta_x", Some(1e-4))])),
        c_m_y: Some(crate::coeffs::FieldEntry::from_params([("b_y", Some(-4e-4))])),
        c_L_x: None,
        c_L_y: None,
    });
    let pr = predict(&xy_only, &s);
    assert_eq!(pr.lateral, Some(LateralModel::Xy));
    assert!(close(pr.dp_n_s[0], 100.0 * (-4e-4 * 0.003 + 1e-4 * 0.05), 1e-12));
    assert!(close(pr.dp_n_s[1], 100.0 * (-4e-4 * 0.004), 1e-12));
    assert!(pr.dl_n_m_s[0].is_nan());
}

/// The layout opens on frame `lab`, shows only topics the replay writes,
/// and every plotted path is a field of its topic's messages.
#[test]
fn the_layout_plots_fields_that_exist() {
    let (p, c, t) = (poses(), craft(), pulses());
    let m = markers(&p, &c);
    let coeffs = truth();
    let r = replay(&p, &t, &c, &m, Some(&coeffs));
    let got = read_back(&r);
    let layout: Value = serde_json::from_str(LAYOUT).unwrap();
    let panels = layout["configById"].as_object().unwrap();
    let mut plots = 0;
    let mut paths = BTreeSet::new();
    for (id, cfg) in panels {
        if id.starts_with("3D!") {
            assert_eq!(cfg["followTf"], LAB_FRAME);
            for topic in cfg["topics"].as_object().unwrap().keys() {
                assert!(TOPICS.contains(&topic.as_str()), "{id}: {topic}");
            }
        } else {
            assert!(id.starts_with("Plot!"), "{id}");
            plots += 1;
            for path in cfg["paths"].as_array().unwrap() {
                let value = path["value"].as_str().unwrap();
                let (topic, field) = value.split_once('.').unwrap();
                let msgs = &got.get(topic).unwrap_or_else(|| panic!("{id}: no topic {topic}")).1;
                assert!(msgs.iter().any(|(_, v)| v[field].is_number()), "{id}: {value} is never a number");
                paths.insert(value);
            }
        }
    }
    assert!(plots >= 4);
    for want in
        ["/pose_state.theta_rad", "/pose_state.r_m", "/pose_state.z_m", "/pulses.dp_z_Ns", "/pulses.dp_z_Ns_pred"]
    {
        assert!(paths.contains(want), "{want}");
    }
    // Every panel of the layout tree is configured, and every configured one is placed.
    fn leaves<'a>(v: &'a Value, out: &mut BTreeSet<&'a str>) {
        match v {
            Value::String(s) => {
                out.insert(s);
            }
            v => {
                leaves(&v["first"], out);
                leaves(&v["second"], out);
            }
        }
    }
    let mut placed = BTreeSet::new();
    leaves(&layout["layout"], &mut placed);
    assert_eq!(placed, panels.keys().map(String::as_str).collect());
}

#[test]
fn non_finite_poses_are_named() {
    let (p, c, t) = (poses(), craft(), pulses());
    let mut bad = p.clone();
    bad[2].com_m.x = f64::NAN;
    let r = replay(&bad, &t, &c, &[], None);
    assert!(matches!(replay_messages(&r), Err(FoxgloveError::NotFinite { flight: 1, frame: 2, .. })));
}
