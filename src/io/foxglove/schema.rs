//! The JSON Schemas stored with the replay's channels (`jsonschema`
//! encoding): Foxglove's field names and types for its own schemas (the
//! fields this writer uses), and ours for the plottable topics.

use super::{TOPIC_MARKER_CLOUD, TOPIC_MARKERS, TOPIC_POSE_STATE, TOPIC_PULSES, TOPIC_TF};

const TIME: &str = r#"{"type":"object","required":["sec","nsec"],"properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0}}}"#;
const VEC3: &str = r#"{"type":"object","required":["x","y","z"],"properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}}}"#;
const QUAT: &str = r#"{"type":"object","required":["x","y","z","w"],"properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}}}"#;
const COLOR: &str = r#"{"type":"object","required":["r","g","b","a"],"properties":{"r":{"type":"number"},"g":{"type":"number"},"b":{"type":"number"},"a":{"type":"number"}}}"#;
/// A float that is `null` where it is not finite (NaN, e.g. no residual).
const NUM: &str = r#"{"type":["number","null"]}"#;
const INT: &str = r#"{"type":"integer"}"#;

/// The fields of `/pose_state` (all numbers, SI suffixes): those of the
/// pose table and the pulse table's geometry names.
pub const POSE_STATE_FIELDS: [&str; 19] = [
    "flight",
    "frame",
    "t_s",
    "flight_offset_s",
    "x_m",
    "y_m",
    "z_m",
    "theta_rad",
    "phi_rad",
    "theta_x_rad",
    "theta_y_rad",
    "r_m",
    "r_x_m",
    "r_y_m",
    "r_s_m",
    "r_k_m",
    "z_beam_m",
    "rms_residual_m",
    "n_markers",
];

/// The fields of one marker in a `/markers` message.
pub const MARKER_FIELDS: [&str; 7] = ["marker", "x_m", "y_m", "z_m", "residual_px", "deviation_m", "n_cameras"];

/// An object schema titled `title` with every property required.
fn object(title: Option<&str>, props: &[(&str, String)]) -> String {
    let req: Vec<String> = props.iter().map(|(k, _)| format!("{k:?}")).collect();
    let body: Vec<String> = props.iter().map(|(k, v)| format!("{k:?}:{v}")).collect();
    let title = title.map_or_else(String::new, |t| format!(r#""title":{t:?},"#));
    format!(r#"{{{title}"type":"object","required":[{}],"properties":{{{}}}}}"#, req.join(","), body.join(","))
}

fn int_field(name: &str) -> bool {
    matches!(name, "flight" | "frame" | "n_markers" | "n_cameras")
}

/// The JSON Schema stored for each schema name.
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
        "foxglove.PointCloud" => {
            let field = object(None, &[("name", r#"{"type":"string"}"#.into()), ("offset", INT.into()), ("type", INT.into())]);
            object(
                Some(name),
                &[
                    ("timestamp", TIME.into()),
                    ("frame_id", r#"{"type":"string"}"#.into()),
                    ("pose", pose),
                    ("point_stride", INT.into()),
                    ("fields", format!(r#"{{"type":"array","items":{field}}}"#)),
                    ("data", r#"{"type":"string","contentEncoding":"base64"}"#.into()),
                ],
            )
        }
        "fitcoupling.PoseState" => {
            let props: Vec<(&str, String)> =
                POSE_STATE_FIELDS.iter().map(|f| (*f, if int_field(f) { INT } else { NUM }.to_string())).collect();
            object(Some(name), &props)
        }
        "fitcoupling.Markers" => {
            let marker: Vec<(&str, String)> = MARKER_FIELDS
                .iter()
                .map(|f| {
                    let s = match *f {
                        "marker" => r#"{"type":"string"}"#,
                        f if int_field(f) => INT,
                        _ => NUM,
                    };
                    (*f, s.to_string())
                })
                .collect();
            let marker = object(None, &marker);
            object(
                Some(name),
                &[
                    ("flight", INT.into()),
                    ("frame", INT.into()),
                    ("t_s", NUM.into()),
                    ("flight_offset_s", NUM.into()),
                    ("max_residual_px", NUM.into()),
                    ("max_deviation_m", NUM.into()),
                    ("markers", format!(r#"{{"type":"array","items":{marker}}}"#)),
                ],
            )
        }
        "fitcoupling.Pulse" => r#"{"title":"fitcoupling.Pulse","type":"object","required":["flight","pulse","t_s","energy_J","flight_offset_s"],"properties":{"flight":{"type":"integer"},"pulse":{"type":"integer"},"t_s":{"type":"number"},"energy_J":{"type":"number"},"flight_offset_s":{"type":"number"},"prediction_model":{"type":"string","enum":["plane","xy"]}},"additionalProperties":{"type":["number","integer","string","null"]}}"#.into(),
        _ => format!(r#"{{"title":{name:?},"type":"object"}}"#),
    }
}

/// The schema name of each topic.
pub fn schema_of(topic: &str) -> &'static str {
    match topic {
        TOPIC_TF => "foxglove.FrameTransform",
        TOPIC_PULSES => "fitcoupling.Pulse",
        TOPIC_POSE_STATE => "fitcoupling.PoseState",
        TOPIC_MARKERS => "fitcoupling.Markers",
        TOPIC_MARKER_CLOUD => "foxglove.PointCloud",
        _ => "foxglove.SceneUpdate",
    }
}
