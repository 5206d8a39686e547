//! Foxglove replay of an ingested flight campaign: an MCAP file that
//! Foxglove opens with no configuration (JSON messages, Foxglove's schema
//! names, `jsonschema` schema encoding).
//!
//! Topics (documented in `docs/formats.md`, "Foxglove replay"):
//!
//! | topic | schema | what |
//! |---|---|---|
//! | `/tf` | `foxglove.FrameTransform` | per frame: lab → craft (centre of mass, body → lab rotation); per flight: lab → beam |
//! | `/scene/craft` | `foxglove.SceneUpdate` | per flight: the craft in its own frame (markers as spheres, the symmetry axis as a cylinder), frame-locked |
//! | `/scene/beam` | `foxglove.SceneUpdate` | per flight: the beam axis, the z axis of frame `beam` |
//! | `/scene/pulses` | `foxglove.SceneUpdate` | per pulse: an arrow along Δp at the centre of mass (paper Eq. 1), in frame `beam` |
//! | `/pulses` | `fitcoupling.Pulse` | per pulse: the pulse-table row (coefficients, Eqs. 1–2, 17) as JSON |
//!
//! Frames: `lab` is the calibration frame of the DLT (and of the poses);
//! `beam` has its origin on the beam axis and z along the beam, the frame in
//! which the pulse table's positions and impulses are measured.
//!
//! Times: flight 1 starts at log time t_s; each later flight starts 1 s after
//! the end of the one before (`flight_offset_s` in every `/pulses` message),
//! so that flights replay one after another.

use std::collections::BTreeMap;
use std::io::Cursor;
use std::path::Path;

use nalgebra::{UnitQuaternion, Vector3};
use serde_json::{Value, json};

use crate::craft::Craft;
use crate::ingest::lab::{LabSummary, rotation_to_z};
use crate::ingest::pose::Pose;
use crate::io::mcap::write_messages;
use crate::io::{IoError, write_atomic};
use crate::table::{ColumnData, Table};

/// Topic of the craft poses.
pub const TOPIC_TF: &str = "/tf";
/// Topic of the craft model.
pub const TOPIC_CRAFT: &str = "/scene/craft";
/// Topic of the beam axis.
pub const TOPIC_BEAM: &str = "/scene/beam";
/// Topic of the Δp arrows.
pub const TOPIC_ARROWS: &str = "/scene/pulses";
/// Topic of the per-pulse coefficients.
pub const TOPIC_PULSES: &str = "/pulses";
/// Lab and craft frame ids.
pub const LAB_FRAME: &str = "lab";
pub const CRAFT_FRAME: &str = "craft";
pub const BEAM_FRAME: &str = "beam";
/// Gap between replayed flights, s.
pub const FLIGHT_GAP_S: f64 = 1.0;

/// Why the replay could not be written.
#[derive(Debug, thiserror::Error)]
pub enum FoxgloveError {
    #[error("Foxglove replay: {message}")]
    Encode { message: String },
    #[error("Foxglove replay: flight {flight}, frame {frame}: {what} is not finite")]
    NotFinite { flight: u32, frame: i64, what: &'static str },
    #[error(transparent)]
    Write(#[from] IoError),
}

/// The beam axis of the ingest (its `LabSummary`): a point on it and its
/// upward unit direction, calibration (`lab`) frame, m. The pulse table's
/// positions and Δp are in the beam frame it defines
/// ([`crate::ingest::lab::BeamFrame`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeamLine {
    pub point_m: Vector3<f64>,
    pub direction: Vector3<f64>,
}

impl BeamLine {
    /// The beam the ingest used (`IngestOutput::summary.lab`); the vertical
    /// through the origin without one.
    pub fn from_lab(lab: Option<&LabSummary>) -> Self {
        lab.map_or_else(BeamLine::default, |l| BeamLine {
            point_m: l.beam_point_m.into(),
            direction: l.beam_direction.into(),
        })
    }
}

impl Default for BeamLine {
    /// The vertical axis through the lab origin.
    fn default() -> Self {
        BeamLine { point_m: Vector3::zeros(), direction: Vector3::z() }
    }
}

fn time(t_s: f64) -> Value {
    let ns = (t_s.max(0.0) * 1e9).round() as u64;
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
type Msg = (u64, &'static str, Value);

/// The messages of the replay, in log-time order.
pub fn replay_messages(
    poses: &[Pose],
    pulses: &Table,
    craft: &Craft,
    beam: &BeamLine,
) -> Result<Vec<(u64, &'static str, Value)>, FoxgloveError> {
    // Per flight: the time range, and the offset that replays it after the previous one.
    let mut range: BTreeMap<u32, (f64, f64)> = BTreeMap::new();
    for p in poses {
        let e = range.entry(p.flight).or_insert((p.t_s, p.t_s));
        e.0 = e.0.min(p.t_s);
        e.1 = e.1.max(p.t_s);
    }
    let mut offset: BTreeMap<u32, f64> = BTreeMap::new();
    let mut end = f64::NEG_INFINITY;
    for (f, (t0, t1)) in &range {
        let o = if end.is_finite() { end + FLIGHT_GAP_S - t0 } else { -t0.min(0.0) };
        offset.insert(*f, o);
        end = t1 + o;
    }
    let ns = |t: f64| (t.max(0.0) * 1e9).round() as u64;
    let mut out: Vec<Msg> = Vec::new();
    let com = Vector3::from(craft.com_m);
    let height = craft.markers_m.values().map(|m| (m[2] - com.z).abs()).fold(0.02, f64::max);
    let radius = craft.markers_m.values().map(|m| m[0].hypot(m[1])).fold(0.005, f64::max);
    let d = beam.direction.normalize();
    for (f, (t0, _)) in &range {
        let t = t0 + offset[f];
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
        let q = UnitQuaternion::from_rotation_matrix(&rotation_to_z(&d).inverse());
        let m = json!({"timestamp": time(t), "parent_frame_id": LAB_FRAME, "child_frame_id": BEAM_FRAME,
                       "translation": vec3(&beam.point_m), "rotation": quat(&q)});
        out.push((ns(t), TOPIC_TF, m));
        let (a, b) = (Vector3::new(0.0, 0.0, -0.1), Vector3::new(0.0, 0.0, 1.0));
        let line = json!({"type": 0, "pose": {"position": vec3(&Vector3::zeros()), "orientation": quat(&UnitQuaternion::identity())},
                          "thickness": 0.003, "scale_invariant": false, "points": [vec3(&a), vec3(&b)],
                          "color": color(0.2, 0.9, 0.2), "colors": [], "indices": []});
        out.push((ns(t), TOPIC_BEAM, scene(vec![entity(t, BEAM_FRAME, "beam", false, &[("lines", json!([line]))])])));
    }
    for p in poses {
        let bad = |what| FoxgloveError::NotFinite { flight: p.flight, frame: p.frame, what };
        if !p.com_m.iter().all(|v| v.is_finite()) {
            return Err(bad("the centre of mass"));
        }
        let q = UnitQuaternion::from_rotation_matrix(&p.rotation);
        if ![q.i, q.j, q.k, q.w].iter().all(|v| v.is_finite()) {
            return Err(bad("the rotation"));
        }
        let t = p.t_s + offset[&p.flight];
        let m = json!({"timestamp": time(t), "parent_frame_id": LAB_FRAME, "child_frame_id": CRAFT_FRAME,
                       "translation": vec3(&p.com_m), "rotation": quat(&q)});
        out.push((ns(t), TOPIC_TF, m));
    }
    // Pulses: the table's rows; arrows along Δp, length ∝ |Δp| (median 5 cm).
    let get = |name: &str| pulses.f64(name);
    let (Some(fl), Some(ts), Some(x), Some(y), Some(z), Some(px), Some(py), Some(pz)) = (
        pulses.i64("flight"),
        get("t_s"),
        get("x_m"),
        get("y_m"),
        get("z_m"),
        get("dp_x_Ns"),
        get("dp_y_Ns"),
        get("dp_z_Ns"),
    ) else {
        return Err(FoxgloveError::Encode {
            message: "the pulse table lacks flight, t_s, x_m, y_m, z_m or dp_*_Ns".into(),
        });
    };
    let mut mags: Vec<f64> =
        (0..fl.len()).map(|i| Vector3::new(px[i], py[i], pz[i]).norm()).filter(|m| m.is_finite() && *m > 0.0).collect();
    mags.sort_by(f64::total_cmp);
    let scale = mags.get(mags.len() / 2).map_or(1.0, |m| 0.05 / m);
    for i in 0..fl.len() {
        let flight = fl[i] as u32;
        let o = offset.get(&flight).copied().unwrap_or(0.0);
        let t = ts[i] + o;
        let mut row = serde_json::Map::new();
        for (name, c) in pulses.columns() {
            row.insert(name.to_string(), cell(c, i));
        }
        row.insert("flight_offset_s".into(), json!(o));
        out.push((ns(t), TOPIC_PULSES, Value::Object(row)));
        let dp = Vector3::new(px[i], py[i], pz[i]);
        let c = Vector3::new(x[i], y[i], z[i]);
        if dp.iter().chain(c.iter()).all(|v| v.is_finite()) && dp.norm() > 0.0 {
            let len = dp.norm() * scale;
            let arrow = json!({"pose": {"position": vec3(&c), "orientation": quat(&x_to(&dp))},
                               "shaft_length": 0.8 * len, "shaft_diameter": 0.003, "head_length": 0.2 * len,
                               "head_diameter": 0.008, "color": color(1.0, 0.2, 0.2)});
            let mut e =
                entity(t, BEAM_FRAME, &format!("pulse {flight}.{}", i + 1), false, &[("arrows", json!([arrow]))]);
            e["lifetime"] = json!({"sec": 0, "nsec": 200_000_000});
            out.push((ns(t), TOPIC_ARROWS, scene(vec![e])));
        }
    }
    out.sort_by_key(|m| m.0);
    Ok(out)
}

const TIME: &str = r#"{"type":"object","required":["sec","nsec"],"properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0}}}"#;
const VEC3: &str = r#"{"type":"object","required":["x","y","z"],"properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}}}"#;
const QUAT: &str = r#"{"type":"object","required":["x","y","z","w"],"properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}}}"#;
const COLOR: &str = r#"{"type":"object","required":["r","g","b","a"],"properties":{"r":{"type":"number"},"g":{"type":"number"},"b":{"type":"number"},"a":{"type":"number"}}}"#;

/// The JSON Schema stored for each schema name (Foxglove's field names and
/// types, the fields this writer uses).
pub fn schema_json(name: &str) -> String {
    let pose = format!(
        r#"{{"type":"object","required":["position","orientation"],"properties":{{"position":{VEC3},"orientation":{QUAT}}}}}"#
    );
    let prim = |extra: &str, req: &str| {
        format!(
            r#"{{"type":"object","required":["pose",{req}],"properties":{{"pose":{pose},"color":{COLOR}{extra}}}}}"#
        )
    };
    match name {
        "foxglove.FrameTransform" => format!(
            r#"{{"title":"foxglove.FrameTransform","type":"object","required":["timestamp","parent_frame_id","child_frame_id","translation","rotation"],"properties":{{"timestamp":{TIME},"parent_frame_id":{{"type":"string"}},"child_frame_id":{{"type":"string"}},"translation":{VEC3},"rotation":{QUAT}}}}}"#
        ),
        "foxglove.SceneUpdate" => {
            let arrow = prim(
                r#","shaft_length":{"type":"number"},"shaft_diameter":{"type":"number"},"head_length":{"type":"number"},"head_diameter":{"type":"number"}"#,
                r#""shaft_length","shaft_diameter","head_length","head_diameter","color""#,
            );
            let sphere = prim(&format!(r#","size":{VEC3}"#), r#""size","color""#);
            let cylinder = prim(
                &format!(r#","size":{VEC3},"bottom_scale":{{"type":"number"}},"top_scale":{{"type":"number"}}"#),
                r#""size","bottom_scale","top_scale","color""#,
            );
            let line = prim(
                &format!(
                    r#","type":{{"type":"integer"}},"thickness":{{"type":"number"}},"scale_invariant":{{"type":"boolean"}},"points":{{"type":"array","items":{VEC3}}},"colors":{{"type":"array","items":{COLOR}}},"indices":{{"type":"array","items":{{"type":"integer"}}}}"#
                ),
                r#""type","thickness","scale_invariant","points","color","colors","indices""#,
            );
            let any = r#"{"type":"array"}"#;
            let entity = format!(
                r#"{{"type":"object","required":["timestamp","frame_id","id","lifetime","frame_locked","metadata","arrows","cubes","spheres","cylinders","lines","triangles","texts","models"],"properties":{{"timestamp":{TIME},"frame_id":{{"type":"string"}},"id":{{"type":"string"}},"lifetime":{TIME},"frame_locked":{{"type":"boolean"}},"metadata":{any},"arrows":{{"type":"array","items":{arrow}}},"cubes":{any},"spheres":{{"type":"array","items":{sphere}}},"cylinders":{{"type":"array","items":{cylinder}}},"lines":{{"type":"array","items":{line}}},"triangles":{any},"texts":{any},"models":{any}}}}}"#
            );
            format!(
                r#"{{"title":"foxglove.SceneUpdate","type":"object","required":["deletions","entities"],"properties":{{"deletions":{{"type":"array"}},"entities":{{"type":"array","items":{entity}}}}}}}"#
            )
        }
        _ => r#"{"title":"fitcoupling.Pulse","type":"object","required":["flight","pulse","t_s","energy_J","flight_offset_s"],"properties":{"flight":{"type":"integer"},"pulse":{"type":"integer"},"t_s":{"type":"number"},"energy_J":{"type":"number"},"flight_offset_s":{"type":"number"}},"additionalProperties":{"type":["number","integer","string","null"]}}"#.into(),
    }
}

/// The schema name of each topic.
pub fn schema_of(topic: &str) -> &'static str {
    match topic {
        TOPIC_TF => "foxglove.FrameTransform",
        TOPIC_PULSES => "fitcoupling.Pulse",
        _ => "foxglove.SceneUpdate",
    }
}

/// The replay as MCAP bytes (zstd chunks, JSON messages).
pub fn replay_bytes(poses: &[Pose], pulses: &Table, craft: &Craft, beam: &BeamLine) -> Result<Vec<u8>, FoxgloveError> {
    let msgs = replay_messages(poses, pulses, craft, beam)?;
    let werr = |e: ::mcap::McapError| FoxgloveError::Encode { message: e.to_string() };
    let mut w = ::mcap::WriteOptions::new()
        .compression(Some(::mcap::Compression::Zstd))
        .profile("")
        .library("fitcoupling")
        .create(Cursor::new(Vec::new()))
        .map_err(werr)?;
    let mut schemas = BTreeMap::new();
    let mut channels = BTreeMap::new();
    for topic in [TOPIC_TF, TOPIC_CRAFT, TOPIC_BEAM, TOPIC_ARROWS, TOPIC_PULSES] {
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
pub fn write_replay(
    path: &Path,
    poses: &[Pose],
    pulses: &Table,
    craft: &Craft,
    beam: &BeamLine,
) -> Result<(), FoxgloveError> {
    write_atomic(path, &replay_bytes(poses, pulses, craft, beam)?)?;
    Ok(())
}

/// Is this path a Foxglove replay to write (by its `.mcap` extension)?
pub fn is_replay_path(path: &Path) -> bool {
    path.extension().is_some_and(|e| e.eq_ignore_ascii_case("mcap"))
}
