//! Foxglove replay (`--poses FILE.mcap`, issues 15 and 23): read back with
//! the `mcap` crate, every schema name is Foxglove's (or ours for
//! `/pulses`, `/pose_state`, `/markers`), every message is JSON valid
//! against its stored JSON Schema, the poses equal `poses.parquet`, the
//! markers are those the ingest triangulated (its count and median
//! reprojection residual in report.json), and the prediction at each pulse
//! is coefficients.json's model; `fitcoupling ingest` has no prediction.
//! (The per-topic values are checked in `src/io/foxglove/tests.rs`.)

use std::collections::BTreeMap;
use std::path::Path;

use assert_cmd::Command;
use fitcoupling::geometry::Attitude;
use fitcoupling::io::table_file::read_table;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use serde_json::Value;

/// A small JSON Schema check: type, required, properties, items,
/// additionalProperties (the keywords the stored schemas use).
fn validate(v: &Value, s: &Value, at: &str) -> Result<(), String> {
    if let Some(t) = s.get("type") {
        let types: Vec<&str> = match t {
            Value::String(x) => vec![x.as_str()],
            Value::Array(a) => a.iter().filter_map(Value::as_str).collect(),
            _ => vec![],
        };
        let ok = types.iter().any(|t| match *t {
            "object" => v.is_object(),
            "array" => v.is_array(),
            "string" => v.is_string(),
            "number" => v.is_number(),
            "integer" => v.is_i64() || v.is_u64(),
            "boolean" => v.is_boolean(),
            "null" => v.is_null(),
            _ => false,
        });
        if !ok {
            return Err(format!("{at}: expected {types:?}, found {v}"));
        }
    }
    if let (Some(req), Some(o)) = (s.get("required").and_then(Value::as_array), v.as_object()) {
        for r in req {
            let r = r.as_str().unwrap();
            if !o.contains_key(r) {
                return Err(format!("{at}: missing required field {r:?}"));
            }
        }
    }
    if let Some(o) = v.as_object() {
        let props = s.get("properties").and_then(Value::as_object);
        for (k, x) in o {
            match props.and_then(|p| p.get(k)) {
                Some(ps) => validate(x, ps, &format!("{at}.{k}"))?,
                None => {
                    if let Some(ap) = s.get("additionalProperties") {
                        validate(x, ap, &format!("{at}.{k}"))?;
                    }
                }
            }
        }
    }
    if let (Some(items), Some(a)) = (s.get("items"), v.as_array()) {
        for (i, x) in a.iter().enumerate() {
            validate(x, items, &format!("{at}[{i}]"))?;
        }
    }
    Ok(())
}

#[test]
fn replay_opens_as_foxglove_json_and_matches_the_pose_table() {
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/hover_a_flight1/tracks.csv");
    let dir = tempfile::tempdir().unwrap();
    let mcap_path = dir.path().join("flight.mcap");
    let out = Command::cargo_bin("fitcoupling")
        .unwrap()
        .arg(&fixture)
        .args(["--out-dir", dir.path().to_str().unwrap(), "--poses", mcap_path.to_str().unwrap()])
        .args(["--mc-samples", "200", "--quiet"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let bytes = std::fs::read(&mcap_path).unwrap();
    let poses = read_table(&dir.path().join("poses.parquet")).unwrap();
    let pulses = read_table(&dir.path().join("pulses.parquet")).unwrap();

    let mut counts: BTreeMap<(String, String), usize> = BTreeMap::new();
    let mut tf = Vec::new();
    let mut pulse_msgs = Vec::new();
    let mut beams = Vec::new();
    let mut states = Vec::new();
    let mut marker_frames = Vec::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().expect("every channel has a schema");
        assert_eq!((schema.encoding.as_str(), m.channel.message_encoding.as_str()), ("jsonschema", "json"));
        let sj: Value = serde_json::from_slice(&schema.data).unwrap();
        assert_eq!(sj["title"].as_str(), Some(schema.name.as_str()));
        let v: Value = serde_json::from_slice(&m.data).unwrap();
        validate(&v, &sj, &format!("{} #{}", m.channel.topic, m.sequence)).unwrap();
        *counts.entry((m.channel.topic.clone(), schema.name.clone())).or_default() += 1;
        match m.channel.topic.as_str() {
            "/tf" if v["child_frame_id"] == "beam" => beams.push(v),
            "/tf" => {
                let ts = &v["timestamp"];
                let t = ts["sec"].as_f64().unwrap() + ts["nsec"].as_f64().unwrap() * 1e-9;
                assert_eq!(m.log_time, (t * 1e9).round() as u64);
                tf.push((t, v));
            }
            "/pulses" => pulse_msgs.push(v),
            "/pose_state" => states.push(v),
            "/markers" => marker_frames.push(v),
            _ => {}
        }
    }
    let n_poses = poses.n_rows();
    let n_pulses = pulses.n_rows();
    let n_marker_frames = marker_frames.len();
    assert!(n_marker_frames >= n_poses, "{n_marker_frames} frames with markers, {n_poses} poses");
    let want: BTreeMap<(String, String), usize> = [
        ("/tf", "foxglove.FrameTransform", n_poses + 1),
        ("/scene/craft", "foxglove.SceneUpdate", 1),
        ("/scene/beam", "foxglove.SceneUpdate", 1),
        ("/scene/pulses", "foxglove.SceneUpdate", n_pulses),
        ("/scene/pulses_predicted", "foxglove.SceneUpdate", n_pulses),
        ("/scene/markers", "foxglove.PointCloud", n_marker_frames),
        ("/pulses", "fitcoupling.Pulse", n_pulses),
        ("/pose_state", "fitcoupling.PoseState", n_poses),
        ("/markers", "fitcoupling.Markers", n_marker_frames),
    ]
    .into_iter()
    .map(|(a, b, n)| ((a.to_string(), b.to_string()), n))
    .collect();
    assert_eq!(counts, want);
    // The check itself rejects a transform without its rotation.
    let fx = serde_json::from_str::<Value>(&fitcoupling::io::foxglove::schema_json("foxglove.FrameTransform")).unwrap();
    let mut broken = tf[0].1.clone();
    broken.as_object_mut().unwrap().remove("rotation");
    assert!(validate(&broken, &fx, "broken").is_err());
    assert!(n_poses > 100 && n_pulses > 5, "{n_poses} {n_pulses}");

    // One lab → beam transform (one flight): the beam frame's z is the
    // report's beam direction (here the estimated up, within mrad of z).
    assert_eq!(beams.len(), 1);
    let r = &beams[0]["rotation"];
    let qb = UnitQuaternion::from_quaternion(Quaternion::new(
        r["w"].as_f64().unwrap(),
        r["x"].as_f64().unwrap(),
        r["y"].as_f64().unwrap(),
        r["z"].as_f64().unwrap(),
    ));
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("report.json")).unwrap()).unwrap();
    let bd = &report["ingest"]["lab"]["beam_direction"];
    if let Some(bd) = bd.as_array() {
        let want = Vector3::new(bd[0].as_f64().unwrap(), bd[1].as_f64().unwrap(), bd[2].as_f64().unwrap());
        assert!((qb * Vector3::z() - want).norm() < 1e-12, "{} vs {want}", qb * Vector3::z());
    } else {
        eprintln!("report.json has no ingest.lab.beam_direction; beam transform checked against the vertical only");
    }
    assert!((qb * Vector3::z() - Vector3::z()).norm() < 0.01);
    // Poses: translation = (x_m, y_m, z_m); the body axis R·ẑ of the
    // quaternion has the table's θx and θy; times are the table's (one flight,
    // starting at t = 0, so no replay offset).
    let (t, x, y, z) =
        (poses.f64("t_s").unwrap(), poses.f64("x_m").unwrap(), poses.f64("y_m").unwrap(), poses.f64("z_m").unwrap());
    let (tx, ty) = (poses.f64("theta_x_rad").unwrap(), poses.f64("theta_y_rad").unwrap());
    for (i, (tt, v)) in tf.iter().enumerate() {
        assert!((tt - t[i]).abs() < 1e-9, "{tt} {}", t[i]);
        assert_eq!(v["parent_frame_id"], "lab");
        assert_eq!(v["child_frame_id"], "craft");
        let tr = &v["translation"];
        assert_eq!(
            (tr["x"].as_f64().unwrap(), tr["y"].as_f64().unwrap(), tr["z"].as_f64().unwrap()),
            (x[i], y[i], z[i])
        );
        let r = &v["rotation"];
        let q = UnitQuaternion::from_quaternion(Quaternion::new(
            r["w"].as_f64().unwrap(),
            r["x"].as_f64().unwrap(),
            r["y"].as_f64().unwrap(),
            r["z"].as_f64().unwrap(),
        ));
        let a = Attitude::from_axis(&(q * Vector3::z()));
        assert!((a.theta_x_rad - tx[i]).abs() < 1e-12 && (a.theta_y_rad - ty[i]).abs() < 1e-12, "pose {i}");
    }
    // Pulses: every column of the pulse table, same values; the prediction
    // is coefficients.json's plane and axial model at the row's state.
    let coeffs = fitcoupling::io::json::read_coefficients(&dir.path().join("coefficients.json")).unwrap();
    let model = coeffs.coupling_model();
    let (plane, axial) = (model.plane.unwrap(), model.axial.unwrap());
    let cs = pulses.f64("c_m_s").unwrap();
    let col = |n: &str| pulses.f64(n).unwrap();
    let (th, rs, rk, pz, e) = (col("theta_rad"), col("r_s_m"), col("r_k_m"), col("z_m"), col("energy_J"));
    for (i, p) in pulse_msgs.iter().enumerate() {
        assert_eq!(p["pulse"].as_i64().unwrap(), pulses.i64("pulse").unwrap()[i]);
        assert_eq!(p["c_m_s"].as_f64(), Some(cs[i]).filter(|v| v.is_finite()));
        for name in pulses.names() {
            assert!(p.get(name).is_some(), "/pulses lacks {name}");
        }
        assert_eq!(p["prediction_model"], "plane");
        let want_s = plane.c_m_s.eval(th[i], rs[i], rk[i]);
        assert_eq!(p["c_m_s_pred"].as_f64(), Some(want_s));
        let want_z = e[i] * axial.eval_at(th[i], rs[i].hypot(rk[i]), pz[i]);
        assert!((p["dp_z_Ns_pred"].as_f64().unwrap() - want_z).abs() <= 1e-12 * want_z.abs(), "pulse {i}");
        // The fit describes the data: predicted and measured Δp_z agree to 10 %.
        let dpz = col("dp_z_Ns")[i];
        assert!((want_z - dpz).abs() < 0.1 * dpz.abs(), "pulse {i}: {want_z} vs {dpz}");
    }
    // Per-frame state: one per pose, the centre of mass of poses.parquet.
    for (i, v) in states.iter().enumerate() {
        let xyz = [&v["x_m"], &v["y_m"], &v["z_m"]].map(|c| c.as_f64().unwrap());
        assert_eq!(xyz, [x[i], y[i], z[i]], "frame {i}");
        assert!(v["theta_rad"].as_f64().unwrap() >= 0.0 && v["r_m"].as_f64().unwrap() >= 0.0);
    }
    // Markers: those the ingest triangulated (report.json's count and median
    // reprojection residual), each with a residual and a pose deviation.
    let cams = &report["ingest"]["checks"]["cameras"][0];
    let mut res: Vec<f64> = marker_frames
        .iter()
        .flat_map(|f| f["markers"].as_array().unwrap().iter().map(|m| m["residual_px"].as_f64().unwrap()))
        .collect();
    assert_eq!(res.len() as u64, cams["triangulated"].as_u64().unwrap());
    res.sort_by(f64::total_cmp);
    let n = res.len();
    let median = if n % 2 == 1 { res[n / 2] } else { 0.5 * (res[n / 2 - 1] + res[n / 2]) };
    assert_eq!(median, cams["median_reprojection_px"].as_f64().unwrap());
    let with_pose = marker_frames.iter().filter(|f| f["max_deviation_m"].is_number()).count();
    assert_eq!(with_pose, n_poses);
}

#[test]
fn ingest_writes_the_replay_for_a_mcap_poses_path() {
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/hover_a_flight1/tracks.csv");
    let dir = tempfile::tempdir().unwrap();
    let replay = dir.path().join("poses.mcap");
    let out = Command::cargo_bin("fitcoupling")
        .unwrap()
        .args(["ingest", fixture.to_str().unwrap(), "--out", dir.path().join("p.csv").to_str().unwrap()])
        .args(["--poses", replay.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let bytes = std::fs::read(&replay).unwrap();
    let mut counts: BTreeMap<String, usize> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        *counts.entry(m.channel.topic.clone()).or_default() += 1;
        if m.channel.topic == "/pulses" {
            // No fit, no prediction (docs/formats.md).
            let v: Value = serde_json::from_slice(&m.data).unwrap();
            assert!(v.as_object().unwrap().keys().all(|k| !k.ends_with("_pred")), "{v}");
        }
    }
    assert!(counts["/tf"] > 100, "{counts:?}");
    assert_eq!(counts["/pose_state"], counts["/tf"] - 1);
    assert!(counts["/markers"] >= counts["/pose_state"] && counts["/scene/markers"] == counts["/markers"]);
    assert!(!counts.contains_key("/scene/pulses_predicted"), "{counts:?}");
}
