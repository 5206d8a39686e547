//! Foxglove replay of an ingested flight campaign: an MCAP file that
//! Foxglove opens with no configuration (JSON messages, Foxglove's schema
//! names, `jsonschema` schema encoding), with a layout in
//! `docs/foxglove-layout.json`.
//!
//! Topics (documented in `docs/formats.md`, "Foxglove replay"):
//!
//! | topic | schema | what |
//! |---|---|---|
//! | `/tf` | `foxglove.FrameTransform` | per frame: lab → craft (centre of mass, body → lab rotation); per flight: lab → beam |
//! | `/scene/craft` | `foxglove.SceneUpdate` | per flight: the craft in its own frame (markers as spheres, the symmetry axis as a cylinder), frame-locked |
//! | `/scene/beam` | `foxglove.SceneUpdate` | per flight: the beam axis, the z axis of frame `beam` |
//! | `/scene/pulses` | `foxglove.SceneUpdate` | per pulse: an arrow along the measured Δp at the centre of mass (paper Eq. 1), in frame `beam` |
//! | `/scene/pulses_predicted` | `foxglove.SceneUpdate` | per pulse, with a fit: an arrow along the predicted Δp, same place and scale |
//! | `/scene/markers` | `foxglove.PointCloud` | per frame: the markers the pose was fitted to, frame `lab`, with their residuals |
//! | `/pulses` | `fitcoupling.Pulse` | per pulse: the pulse-table row (coefficients, Eqs. 1–2, 17) as JSON, with a fit the predicted `*_pred` |
//! | `/pose_state` | `fitcoupling.PoseState` | per frame: θ, φ, θx, θy, r, r_x, r_y, r_s, r_k in the beam frame, x, y, z |
//! | `/markers` | `fitcoupling.Markers` | per frame: each marker's position, reprojection residual (px) and distance from the posed template (m) |
//!
//! Frames: `lab` is the calibration frame of the DLT (and of the poses);
//! `beam` has its origin on the beam axis and z along the beam, the frame in
//! which the pulse table's geometry and impulses are measured (its positions
//! `x_m, y_m, z_m` stay in the calibration frame).
//!
//! Times: flight 1 starts at log time t_s; each later flight starts 1 s after
//! the end of the one before (`flight_offset_s` in every `/pulses`,
//! `/pose_state` and `/markers` message), so that flights replay one after
//! another.
//!
//! What the writer needs comes as plain data ([`Replay`]): the poses, the
//! pulse table, the craft, the beam line, the markers
//! ([`crate::tracks::TriangulatedMarker`]) and, from a fit, the coefficient
//! file.

mod predict;
mod schema;
mod state;
#[cfg(test)]
mod tests;

use std::collections::BTreeMap;
use std::io::Cursor;
use std::path::Path;

use nalgebra::{UnitQuaternion, Vector3};
use serde_json::{Value, json};

pub use predict::{LateralModel, ModelInputs, Prediction, predict};
pub use schema::{MARKER_FIELDS, POSE_STATE_FIELDS, schema_json, schema_of};
pub use state::{CLOUD_FIELDS, base64};

use crate::coeffs::CoefficientFile;
use crate::craft::Craft;
use crate::geometry::rotation_to_z;
use crate::io::mcap::write_messages;
use crate::io::{IoError, write_atomic};
use crate::lab::{BeamAxis, LabSummary};
use crate::pose::Pose;
use crate::pulses::{IMPULSE_COLUMNS, Measured, MeasuredPulse, to_labelled_table};
use crate::table::ColumnData;
use crate::tracks::TriangulatedMarker;

/// Topic of the craft poses.
pub const TOPIC_TF: &str = "/tf";
/// Topic of the craft model.
pub const TOPIC_CRAFT: &str = "/scene/craft";
/// Topic of the beam axis.
pub const TOPIC_BEAM: &str = "/scene/beam";
/// Topic of the measured Δp arrows.
pub const TOPIC_ARROWS: &str = "/scene/pulses";
/// Topic of the predicted Δp arrows.
pub const TOPIC_PREDICTED: &str = "/scene/pulses_predicted";
/// Topic of the markers as a point cloud.
pub const TOPIC_MARKER_CLOUD: &str = "/scene/markers";
/// Topic of the per-pulse coefficients.
pub const TOPIC_PULSES: &str = "/pulses";
/// Topic of the per-frame state (θ, r, z, …).
pub const TOPIC_POSE_STATE: &str = "/pose_state";
/// Topic of the per-frame markers and residuals.
pub const TOPIC_MARKERS: &str = "/markers";
/// Every topic, in the order of its channel; a topic without messages has none.
pub const TOPICS: [&str; 9] = [
    TOPIC_TF,
    TOPIC_CRAFT,
    TOPIC_BEAM,
    TOPIC_ARROWS,
    TOPIC_PREDICTED,
    TOPIC_MARKER_CLOUD,
    TOPIC_PULSES,
    TOPIC_POSE_STATE,
    TOPIC_MARKERS,
];
/// Lab and craft frame ids.
pub const LAB_FRAME: &str = "lab";
pub const CRAFT_FRAME: &str = "craft";
pub const BEAM_FRAME: &str = "beam";
/// Gap between replayed flights, s.
pub const FLIGHT_GAP_S: f64 = 1.0;
/// Suffix of a predicted field in `/pulses` (e.g. `c_m_s_pred`, `dp_z_Ns_pred`).
pub const PRED_SUFFIX: &str = "_pred";

/// Why the replay could not be written.
#[derive(Debug, thiserror::Error)]
pub enum FoxgloveError {
    #[error("Foxglove replay: {message}")]
    Encode { message: String },
    #[error("Foxglove replay: flight {flight}, frame {frame}: {what} is not finite")]
    NotFinite { flight: u32, frame: i64, what: &'static str },
    #[error(
        "Foxglove replay: flight {flight}, frame {frame}: marker index {index} is not one of the craft's {markers}"
    )]
    UnknownMarker { flight: u32, frame: i64, index: u32, markers: usize },
    #[error(transparent)]
    Write(#[from] IoError),
}

/// The beam axis of the ingest ([`LabSummary::beam_axis`]), calibration
/// (`lab`) frame; the z axis through the origin without one. The pulse
/// table's geometry and Δp are in the beam frame it defines
/// ([`crate::lab::BeamFrame`]).
pub fn replay_beam(lab: Option<&LabSummary>) -> BeamAxis {
    lab.map_or(BeamAxis { point_m: Vector3::zeros(), direction: Vector3::z() }, LabSummary::beam_axis)
}

/// What the replay shows, as plain data.
#[derive(Clone, Copy)]
pub struct Replay<'a> {
    /// The accepted poses (`IngestOutput::poses`).
    pub poses: &'a [Pose],
    /// The pulse records (`IngestOutput::pulses`).
    pub pulses: &'a [MeasuredPulse],
    /// The flights' labels (`Experiment::flight_labels`), the `/pulses`
    /// messages' `flight_label`; empty: none.
    pub flight_labels: &'a BTreeMap<u32, String>,
    pub craft: &'a Craft,
    pub beam: BeamAxis,
    /// The markers the poses were fitted to (`IngestOutput::markers`, kept
    /// with `IngestConfig::keep_markers`); empty: no marker messages.
    pub markers: &'a [TriangulatedMarker],
    /// The fitted coefficients (the main job's coefficients.json); `None`
    /// (e.g. `fitcoupling ingest`, which fits nothing): no prediction.
    pub coefficients: Option<&'a CoefficientFile>,
}

fn time(t_s: f64) -> Value {
    let ns = ns(t_s);
    json!({"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000})
}

fn vec3(v: &Vector3<f64>) -> Value {
    json!({"x": v.x, "y": v.y, "z": v.z})
}

fn quat(q: &UnitQuaternion<f64>) -> Value {
    json!({"x": q.i, "y": q.j, "z": q.k, "w": q.w})
}

fn color(r: f64, g: f64, b: f64) -> Value {
    json!({"r": r, "g": g, "b": b, "a": 1.0})
}

/// One SceneEntity with the given primitives (others empty).
fn entity(t_s: f64, frame_id: &str, id: &str, frame_locked: bool, prims: &[(&str, Value)]) -> Value {
    let mut e = json!({
        "timestamp": time(t_s), "frame_id": frame_id, "id": id,
        "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": frame_locked, "metadata": [],
        "arrows": [], "cubes": [], "spheres": [], "cylinders": [], "lines": [], "triangles": [],
        "texts": [], "models": []
    });
    for (k, v) in prims {
        e[*k] = v.clone();
    }
    e
}

fn scene(entities: Vec<Value>) -> Value {
    json!({"deletions": [], "entities": entities})
}

/// The rotation that takes +x to `d` (for Foxglove's arrows, which point along +x).
fn x_to(d: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::rotation_between(&Vector3::x(), d)
        .unwrap_or_else(|| UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI))
}

/// The rotation that takes +z to `d` (for cylinders, along +z).
fn z_to(d: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::rotation_between(&Vector3::z(), d)
        .unwrap_or_else(|| UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI))
}

fn cell(c: &ColumnData, i: usize) -> Value {
    match c {
        ColumnData::F64(v) => {
            let x = v[i];
            if x.is_finite() { json!(x) } else { Value::Null }
        }
        ColumnData::I64(v) => json!(v[i]),
        ColumnData::Str(v) => json!(v[i]),
    }
}

/// A message: log time (ns), topic, JSON body.
pub type Msg = (u64, &'static str, Value);

fn ns(t_s: f64) -> u64 {
    (t_s.max(0.0) * 1e9).round() as u64
}

/// Per flight, its first time and the offset that replays it after the
/// previous one: flight k + 1 starts [`FLIGHT_GAP_S`] after the end of
/// flight k (its poses and markers); the first starts at its own time
/// (shifted to 0 if negative).
fn flight_offsets(r: &Replay) -> BTreeMap<u32, (f64, f64)> {
    let mut range: BTreeMap<u32, (f64, f64)> = BTreeMap::new();
    let times = r.poses.iter().map(|p| (p.flight, p.t_s)).chain(r.markers.iter().map(|m| (m.flight, m.t_s)));
    for (f, t) in times {
        let e = range.entry(f).or_insert((t, t));
        e.0 = e.0.min(t);
        e.1 = e.1.max(t);
    }
    let mut offset = BTreeMap::new();
    let mut end = f64::NEG_INFINITY;
    for (f, (t0, t1)) in &range {
        let o = if end.is_finite() { end + FLIGHT_GAP_S - t0 } else { -t0.min(0.0) };
        offset.insert(*f, (*t0, o));
        end = t1 + o;
    }
    offset
}

/// The messages of the replay, in log-time order.
pub fn replay_messages(r: &Replay) -> Result<Vec<Msg>, FoxgloveError> {
    let offset = flight_offsets(r);
    let off = |f: u32| offset.get(&f).map_or(0.0, |x| x.1);
    let mut out: Vec<Msg> = Vec::new();
    let craft = r.craft;
    let com = Vector3::from(craft.com_m);
    let height = craft.markers_m.values().map(|m| (m[2] - com.z).abs()).fold(0.02, f64::max);
    let radius = craft.markers_m.values().map(|m| m[0].hypot(m[1])).fold(0.005, f64::max);
    let d = r.beam.direction.normalize();
    // Calibration → beam frame (the ingest's `BeamFrame`).
    let to_beam = rotation_to_z(&d);
    for (t0, o) in offset.values() {
        let t = t0 + o;
        let spheres: Vec<Value> = craft
            .markers_m
            .values()
            .map(|m| {
                let p = Vector3::from(*m) - com;
                json!({"pose": {"position": vec3(&p), "orientation": quat(&UnitQuaternion::identity())},
                       "size": {"x": 0.006, "y": 0.006, "z": 0.006}, "color": color(1.0, 0.8, 0.1)})
            })
            .collect();
        let cyl = json!({"pose": {"position": vec3(&Vector3::zeros()), "orientation": quat(&z_to(&Vector3::z()))},
                         "size": {"x": 2.0 * radius, "y": 2.0 * radius, "z": 2.0 * height},
                         "bottom_scale": 1.0, "top_scale": 0.3, "color": {"r": 0.6, "g": 0.6, "b": 0.7, "a": 0.5}});
        let craft_e =
            entity(t, CRAFT_FRAME, "craft", true, &[("spheres", json!(spheres)), ("cylinders", json!([cyl]))]);
        out.push((ns(t), TOPIC_CRAFT, scene(vec![craft_e])));
        // lab → beam: the beam frame's origin and axes seen from the lab.
        let q = UnitQuaternion::from_rotation_matrix(&to_beam.inverse());
        let m = json!({"timestamp": time(t), "parent_frame_id": LAB_FRAME, "child_frame_id": BEAM_FRAME,
                       "translation": vec3(&r.beam.point_m), "rotation": quat(&q)});
        out.push((ns(t), TOPIC_TF, m));
        let (a, b) = (Vector3::new(0.0, 0.0, -0.1), Vector3::new(0.0, 0.0, 1.0));
        let line = json!({"type": 0, "pose": {"position": vec3(&Vector3::zeros()), "orientation": quat(&UnitQuaternion::identity())},
                          "thickness": 0.003, "scale_invariant": false, "points": [vec3(&a), vec3(&b)],
                          "color": color(0.2, 0.9, 0.2), "colors": [], "indices": []});
        out.push((ns(t), TOPIC_BEAM, scene(vec![entity(t, BEAM_FRAME, "beam", false, &[("lines", json!([line]))])])));
    }
    for p in r.poses {
        let bad = |what| FoxgloveError::NotFinite { flight: p.flight, frame: p.frame, what };
        if !p.com_m.iter().all(|v| v.is_finite()) {
            return Err(bad("the centre of mass"));
        }
        let q = UnitQuaternion::from_rotation_matrix(&p.rotation);
        if ![q.i, q.j, q.k, q.w].iter().all(|v| v.is_finite()) {
            return Err(bad("the rotation"));
        }
        let o = off(p.flight);
        let t = p.t_s + o;
        let m = json!({"timestamp": time(t), "parent_frame_id": LAB_FRAME, "child_frame_id": CRAFT_FRAME,
                       "translation": vec3(&p.com_m), "rotation": quat(&q)});
        out.push((ns(t), TOPIC_TF, m));
        out.push((ns(t), TOPIC_POSE_STATE, state::pose_state(p, &to_beam, &r.beam.point_m, o)));
    }
    for fm in state::frame_markers(r.markers, r.poses, craft, off)? {
        out.push((ns(fm.t_s), TOPIC_MARKERS, fm.json));
        out.push((ns(fm.t_s), TOPIC_MARKER_CLOUD, fm.cloud));
    }
    pulse_messages(r, &to_beam, &off, &mut out)?;
    out.sort_by_key(|m| m.0);
    Ok(out)
}

/// An arrow along `v` at `at` (beam frame), length |v|·scale.
fn arrow(at: &Vector3<f64>, v: &Vector3<f64>, scale: f64, rgb: (f64, f64, f64)) -> Value {
    let len = v.norm() * scale;
    json!({"pose": {"position": vec3(at), "orientation": quat(&x_to(v))},
           "shaft_length": 0.8 * len, "shaft_diameter": 0.003, "head_length": 0.2 * len,
           "head_diameter": 0.008, "color": color(rgb.0, rgb.1, rgb.2)})
}

/// `/pulses` (every column of the pulse table, with a coefficient file the
/// predicted `*_pred`) and the Δp arrows: measured on `/scene/pulses`,
/// predicted on `/scene/pulses_predicted`, both at the centre of mass in the
/// beam frame, length ∝ |Δp| (the median measured one 5 cm).
fn pulse_messages(
    r: &Replay,
    to_beam: &nalgebra::Rotation3<f64>,
    off: &dyn Fn(u32) -> f64,
    out: &mut Vec<Msg>,
) -> Result<(), FoxgloveError> {
    let pulses = r.pulses;
    // The `/pulses` rows: every column of the pulse table.
    let table = to_labelled_table(pulses, r.flight_labels);
    let value = |v: [Measured; 3]| Vector3::from(v.map(|m| m.value));
    let n = pulses.len();
    // The models' inputs, only with a coefficient file.
    let states: Option<Vec<ModelInputs>> = r.coefficients.map(|_| {
        pulses
            .iter()
            .map(|p| {
                let g = p.geometry.map(|m| m.value);
                ModelInputs {
                    theta_rad: g.theta_rad,
                    phi_rad: g.phi_rad,
                    r_s_m: g.r_s_m,
                    r_k_m: g.r_k_m,
                    theta_x_rad: g.theta_x_rad,
                    theta_y_rad: g.theta_y_rad,
                    r_x_m: g.r_x_m,
                    r_y_m: g.r_y_m,
                    z_m: p.position_m[2].value,
                    energy_j: p.energy_j,
                }
            })
            .collect()
    });
    let dp_at = |i: usize| value(pulses[i].dp_n_s);
    let mut mags: Vec<f64> = (0..n).map(|i| dp_at(i).norm()).filter(|m| m.is_finite() && *m > 0.0).collect();
    mags.sort_by(f64::total_cmp);
    let scale = mags.get(mags.len() / 2).map_or(1.0, |m| 0.05 / m);
    let shown = |v: &Vector3<f64>, c: &Vector3<f64>| v.iter().chain(c.iter()).all(|x| x.is_finite()) && v.norm() > 0.0;
    for i in 0..n {
        let flight = pulses[i].flight;
        let o = off(flight);
        let t = pulses[i].t_s.value + o;
        let mut row = serde_json::Map::new();
        for (name, c) in table.columns() {
            row.insert(name.to_string(), cell(c, i));
        }
        row.insert("flight_offset_s".into(), json!(o));
        let prediction = match (r.coefficients, &states) {
            (Some(c), Some(s)) => Some(predict(c, &s[i])),
            _ => None,
        };
        if let Some(p) = &prediction {
            for (f, v) in &p.coefficients {
                row.insert(format!("{}{PRED_SUFFIX}", f.column()), json!(v));
            }
            for (k, v) in p.dp_n_s.iter().enumerate() {
                row.insert(format!("{}{PRED_SUFFIX}", IMPULSE_COLUMNS[k]), json!(v));
            }
            for (k, v) in p.dl_n_m_s.iter().enumerate() {
                row.insert(format!("{}{PRED_SUFFIX}", IMPULSE_COLUMNS[3 + k]), json!(v));
            }
            if let Some(m) = p.lateral {
                row.insert("prediction_model".into(), json!(m.name()));
            }
        }
        out.push((ns(t), TOPIC_PULSES, Value::Object(row)));
        // The centre of mass in the beam frame, where Δp is measured.
        let c = to_beam * (value(pulses[i].position_m) - r.beam.point_m);
        let id = format!("pulse {flight}.{}", i + 1);
        let v = dp_at(i);
        if shown(&v, &c) {
            let mut e =
                entity(t, BEAM_FRAME, &id, false, &[("arrows", json!([arrow(&c, &v, scale, (1.0, 0.2, 0.2))]))]);
            e["lifetime"] = json!({"sec": 0, "nsec": 200_000_000});
            out.push((ns(t), TOPIC_ARROWS, scene(vec![e])));
        }
        if let Some(p) = &prediction {
            let v = Vector3::from(p.dp_n_s);
            if shown(&v, &c) {
                let a = arrow(&c, &v, scale, (0.2, 0.5, 1.0));
                let mut e = entity(t, BEAM_FRAME, &format!("{id} predicted"), false, &[("arrows", json!([a]))]);
                e["lifetime"] = json!({"sec": 0, "nsec": 200_000_000});
                out.push((ns(t), TOPIC_PREDICTED, scene(vec![e])));
            }
        }
    }
    Ok(())
}

/// The replay as MCAP bytes (zstd chunks, JSON messages); a channel for
/// each topic with messages.
pub fn replay_bytes(r: &Replay) -> Result<Vec<u8>, FoxgloveError> {
    let msgs = replay_messages(r)?;
    let werr = |e: ::mcap::McapError| FoxgloveError::Encode { message: e.to_string() };
    let mut w = ::mcap::WriteOptions::new()
        .compression(Some(::mcap::Compression::Zstd))
        .profile("")
        .library("fitcoupling")
        .create(Cursor::new(Vec::new()))
        .map_err(werr)?;
    let mut schemas = BTreeMap::new();
    let mut channels = BTreeMap::new();
    for topic in TOPICS.into_iter().filter(|t| msgs.iter().any(|m| m.1 == *t)) {
        let name = schema_of(topic);
        let s = match schemas.get(name) {
            Some(s) => *s,
            None => {
                let s = w.add_schema(name, "jsonschema", schema_json(name).as_bytes()).map_err(werr)?;
                schemas.insert(name, s);
                s
            }
        };
        channels.insert(topic, w.add_channel(s, topic, "json", &BTreeMap::new()).map_err(werr)?);
    }
    let bodies = msgs
        .iter()
        .map(|(t, topic, body)| serde_json::to_vec(body).map(|d| (*t, *topic, d)))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| FoxgloveError::Encode { message: e.to_string() })?;
    write_messages(&mut w, &channels, bodies.iter().map(|(t, topic, d)| (*t, *topic, d.as_slice()))).map_err(werr)?;
    w.finish().map_err(werr)?;
    Ok(w.into_inner().into_inner())
}

/// Write the replay atomically.
pub fn write_replay(path: &Path, r: &Replay) -> Result<(), FoxgloveError> {
    write_atomic(path, &replay_bytes(r)?)?;
    Ok(())
}

/// Is this path a Foxglove replay to write (by its `.mcap` extension)?
pub fn is_replay_path(path: &Path) -> bool {
    path.extension().is_some_and(|e| e.eq_ignore_ascii_case("mcap"))
}
