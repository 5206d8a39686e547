//! The replay's per-frame topics: each pose's state in the beam frame
//! (`/pose_state`, the pulse table's geometry at every frame) and the
//! markers the poses were fitted to (`/markers` as JSON, `/scene/markers` as
//! a `foxglove.PointCloud`), each with its reprojection residual and its
//! distance from the template placed by the frame's pose.

use std::collections::HashMap;

use nalgebra::{Rotation3, Vector3};
use serde_json::{Value, json};

use super::{FoxgloveError, LAB_FRAME, time, vec3};
use crate::craft::Craft;
use crate::geometry::{Attitude, plane_basis};
use crate::pose::Pose;
use crate::tracks::TriangulatedMarker;

/// The `/pose_state` message of a pose (fields [`super::schema::POSE_STATE_FIELDS`]):
/// its centre of mass in the calibration frame (`x_m, y_m, z_m`, as the pose
/// table), and in the beam frame (`to_beam`: calibration → beam rotation,
/// `beam_point_m` its origin) the angles θ, φ, θx, θy of the symmetry axis
/// ([`Attitude`]), the offset r from the beam axis (`r_x_m, r_y_m`, its
/// length `r_m` and its plane components `r_s_m = r·s`, `r_k_m = r·k`) and
/// the height along the beam `z_beam_m`: the quantities of the pulse table,
/// measured as there, at every frame.
pub(super) fn pose_state(p: &Pose, to_beam: &Rotation3<f64>, beam_point_m: &Vector3<f64>, offset_s: f64) -> Value {
    let a = Attitude::from_axis(&(to_beam * p.axis));
    let pos = to_beam * (p.com_m - beam_point_m);
    let r = Vector3::new(pos.x, pos.y, 0.0);
    let (s, k) = plane_basis(a.phi_rad);
    json!({
        "flight": p.flight, "frame": p.frame, "t_s": p.t_s, "flight_offset_s": offset_s,
        "x_m": p.com_m.x, "y_m": p.com_m.y, "z_m": p.com_m.z,
        "theta_rad": a.theta_rad, "phi_rad": a.phi_rad, "theta_x_rad": a.theta_x_rad, "theta_y_rad": a.theta_y_rad,
        "r_m": r.norm(), "r_x_m": r.x, "r_y_m": r.y, "r_s_m": r.dot(&s), "r_k_m": r.dot(&k),
        "z_beam_m": pos.z,
        "rms_residual_m": p.rms_residual_m, "n_markers": p.n_markers,
    })
}

/// The point cloud's fields: name and byte offset, all FLOAT64
/// (Foxglove's `NumericType` 8), little-endian, 48 bytes a point.
pub const CLOUD_FIELDS: [&str; 6] = ["x", "y", "z", "residual_px", "deviation_m", "marker"];
const FLOAT64: u32 = 8;

/// One frame's markers: the `/markers` JSON and the `/scene/markers` point
/// cloud (frame `lab`), at replay time `t_s` (the frame's time plus its
/// flight's offset).
pub(super) struct FrameMarkers {
    pub t_s: f64,
    pub json: Value,
    pub cloud: Value,
}

/// The markers grouped by (flight, frame), in that order, each with its
/// distance from the template placed by its frame's pose (`null` where the
/// frame has no pose). `offset(flight)` is the flight's replay offset.
pub(super) fn frame_markers(
    markers: &[TriangulatedMarker],
    poses: &[Pose],
    craft: &Craft,
    offset: impl Fn(u32) -> f64,
) -> Result<Vec<FrameMarkers>, FoxgloveError> {
    let names: Vec<&str> = craft.markers_m.keys().map(String::as_str).collect();
    let com = Vector3::from(craft.com_m);
    let body: Vec<Vector3<f64>> = craft.markers_m.values().map(|m| Vector3::from(*m) - com).collect();
    let pose_of: HashMap<(u32, i64), &Pose> = poses.iter().map(|p| ((p.flight, p.frame), p)).collect();
    let mut order: Vec<usize> = (0..markers.len()).collect();
    order.sort_by_key(|&i| (markers[i].flight, markers[i].frame, markers[i].marker));
    let mut out = Vec::new();
    for run in order.chunk_by(|&a, &b| (markers[a].flight, markers[a].frame) == (markers[b].flight, markers[b].frame)) {
        let first = &markers[run[0]];
        let (flight, frame) = (first.flight, first.frame);
        let o = offset(flight);
        let pose = pose_of.get(&(flight, frame));
        let mut items = Vec::with_capacity(run.len());
        let mut data = Vec::with_capacity(run.len() * 8 * CLOUD_FIELDS.len());
        let (mut max_res, mut max_dev) = (f64::NAN, f64::NAN);
        for &i in run {
            let m = &markers[i];
            let idx = m.marker as usize;
            let Some(name) = names.get(idx) else {
                return Err(FoxgloveError::UnknownMarker { flight, frame, index: m.marker, markers: names.len() });
            };
            let x = Vector3::from(m.position_m);
            if !x.iter().all(|v| v.is_finite()) {
                return Err(FoxgloveError::NotFinite { flight, frame, what: "a marker position" });
            }
            let dev = pose.map_or(f64::NAN, |p| (p.rotation * body[idx] + p.com_m - x).norm());
            max_res = max_res.max(m.residual_px);
            max_dev = max_dev.max(dev);
            items.push(json!({"marker": name, "x_m": x.x, "y_m": x.y, "z_m": x.z,
                              "residual_px": m.residual_px, "deviation_m": dev, "n_cameras": m.n_cameras}));
            for v in [x.x, x.y, x.z, m.residual_px, dev, f64::from(m.marker)] {
                data.extend_from_slice(&v.to_le_bytes());
            }
        }
        let t = first.t_s + o;
        let json = json!({"flight": flight, "frame": frame, "t_s": first.t_s, "flight_offset_s": o,
                          "max_residual_px": max_res, "max_deviation_m": max_dev, "markers": items});
        let fields: Vec<Value> = CLOUD_FIELDS
            .iter()
            .enumerate()
            .map(|(k, n)| json!({"name": n, "offset": 8 * k, "type": FLOAT64}))
            .collect();
        let cloud = json!({
            "timestamp": time(t), "frame_id": LAB_FRAME,
            "pose": {"position": vec3(&Vector3::zeros()), "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
            "point_stride": 8 * CLOUD_FIELDS.len(), "fields": fields, "data": base64(&data),
        });
        out.push(FrameMarkers { t_s: t, json, cloud });
    }
    Ok(out)
}

/// Standard base64 with padding (RFC 4648 §4), as Foxglove's JSON encoding
/// of `bytes` fields.
pub fn base64(data: &[u8]) -> String {
    const ABC: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(data.len().div_ceil(3) * 4);
    for c in data.chunks(3) {
        let n =
            (u32::from(c[0]) << 16) | (u32::from(*c.get(1).unwrap_or(&0)) << 8) | u32::from(*c.get(2).unwrap_or(&0));
        for k in 0..4 {
            if k <= c.len() {
                s.push(ABC[((n >> (18 - 6 * k)) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}
