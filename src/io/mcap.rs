//! MCAP logs with JSON-encoded messages: marker tracks and laser pulses.
//!
//! - topic `/tracks/markers`: `{"flight": 1, "frame": 12, "camera": 1,
//!   "marker": "A1", "u_px": 512.3, "v_px": 300.1}` for 2D tracks, or
//!   `{"flight": 1, "frame": 12, "marker": "A1", "x_m": …, "y_m": …, "z_m": …}`
//!   for 3D tracks;
//! - topic `/laser/pulses`: `{"flight": 1, "energy_J": 110.0}`.
//!
//! The message's log time is the timestamp: t_s = log_time / 10⁹. `flight` is
//! optional (1); `frame` is optional when a frame rate is given
//! (frame = round(t_s·fps)). A `null` coordinate, or an absent message, is a
//! missing observation. Other topics are ignored. Messages are sorted by log
//! time (ties by sequence number, then content), so the result does not
//! depend on the order of chunks in the file. The checks of
//! [`crate::io::tidy_tracks`] (unknown markers and cameras, duplicates, time
//! order) apply, with `message N` (1-based, in log-time order) as the row.

use std::collections::{BTreeMap, HashMap};
use std::io::Cursor;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::io::cells::{Location, guarded};
use crate::io::checks::{RawObs, ReadTracks, TrackKind, TrackOptions, TracksError, assemble};
use crate::io::{IoError, write_atomic};
use crate::tracks::{LaserPulse, Tracks};

/// Topic of marker observations.
pub const TOPIC_MARKERS: &str = "/tracks/markers";
/// Topic of laser pulses.
pub const TOPIC_PULSES: &str = "/laser/pulses";
/// The MCAP magic bytes that open (and close) every file.
pub const MAGIC: &[u8] = b"\x89MCAP0\r\n";

/// Why an MCAP log could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum McapLogError {
    #[error("{path}: cannot read: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error("{path}: not a complete MCAP file ({message}); is it truncated?")]
    Format { path: PathBuf, message: String },
    #[error("{path}: topic {topic}: message encoding {found:?}, expected \"json\"")]
    Encoding { path: PathBuf, topic: String, found: String },
    #[error("{path}: topic {topic}, {at}: expected a JSON object with {expected}: {message}")]
    Message { path: PathBuf, topic: &'static str, at: Location, expected: &'static str, message: String },
    #[error("{path}: topic {TOPIC_MARKERS}, {at}: field {field:?}: {message}")]
    Field { path: PathBuf, at: Location, field: &'static str, message: String },
    #[error("{path}: no messages on {TOPIC_MARKERS}")]
    NoMarkers { path: PathBuf },
    #[error(transparent)]
    Tracks(Box<TracksError>),
    #[error("cannot write MCAP: {message}")]
    Write { message: String },
    #[error(transparent)]
    Io(#[from] IoError),
}

impl From<TracksError> for McapLogError {
    fn from(e: TracksError) -> Self {
        McapLogError::Tracks(Box::new(e))
    }
}

/// What an MCAP log held.
#[derive(Debug, Clone, PartialEq)]
pub struct McapLog {
    pub tracks: ReadTracks,
    /// Laser pulses, sorted by flight and time; empty if the topic is absent.
    pub pulses: Vec<LaserPulse>,
}

const MARKER_FIELDS: &str = "marker, camera, u_px, v_px (2D) or marker, x_m, y_m, z_m (3D); flight, frame optional";
const PULSE_FIELDS: &str = "energy_J; flight optional";

fn one() -> u32 {
    1
}

#[derive(Debug, Serialize, Deserialize)]
struct MarkerMsg {
    #[serde(default = "one")]
    flight: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    frame: Option<i64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    camera: Option<u32>,
    marker: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    u_px: Option<Option<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    v_px: Option<Option<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    x_m: Option<Option<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    y_m: Option<Option<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    z_m: Option<Option<f64>>,
}

#[derive(Debug, Serialize, Deserialize)]
struct PulseMsg {
    #[serde(default = "one")]
    flight: u32,
    #[serde(rename = "energy_J")]
    energy_j: f64,
}

/// Read an MCAP log.
pub fn read_mcap(path: &Path, opts: &TrackOptions) -> Result<McapLog, McapLogError> {
    let bytes = std::fs::read(path).map_err(|source| McapLogError::Read { path: path.into(), source })?;
    parse_mcap(path, &bytes, opts)
}

/// One message on a known topic.
pub(crate) struct Msg {
    pub topic: &'static str,
    pub log_time: u64,
    pub sequence: u32,
    pub data: Vec<u8>,
}

/// MCAP opcodes of the two records the reader uses.
const OP_CHANNEL: u8 = 0x04;
const OP_MESSAGE: u8 = 0x05;

/// Whether a Channel record's length-prefixed fields (topic, message
/// encoding, and the metadata map with its keys and values) fit inside its
/// `data`: id u16, schema id u16, two u32-prefixed strings, then a
/// u32-prefixed map of u32-prefixed key/value strings.
fn channel_lengths_fit(data: &[u8]) -> bool {
    // The end of a u32-length-prefixed field at `at`, if it fits before `end`.
    let field = |at: usize, end: usize| -> Option<usize> {
        let b = data.get(at..at.checked_add(4)?)?;
        let len = u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize;
        (at + 4).checked_add(len).filter(|e| *e <= end)
    };
    let n = data.len();
    let Some(at) = field(4, n).and_then(|a| field(a, n)) else { return false };
    let Some(map_end) = field(at, n) else { return false };
    let mut p = at + 4;
    while p < map_end {
        match field(p, map_end).and_then(|q| field(q, map_end)) {
            Some(q) => p = q,
            None => return false,
        }
    }
    true
}

/// The messages of the two topics, in file order, read record by record
/// from `source` through the end magic, with a record-length limit (the mcap
/// crate's message stream has none inside chunks, so a corrupt length could
/// ask for an absurd allocation) and chunk CRCs checked. Only one chunk is
/// in memory at a time, so a file can be read message by message
/// ([`crate::io::mcap_flights`]).
pub(crate) struct Scanner<R: std::io::Read> {
    source: R,
    reader: ::mcap::sans_io::LinearReader,
    channels: HashMap<u16, (String, String)>,
    /// The first message whose channel is not JSON-encoded.
    pub encoding_error: Option<McapLogError>,
}

impl<R: std::io::Read> Scanner<R> {
    /// A scanner of `source`, a file of `len` bytes.
    pub fn new(source: R, len: usize) -> Self {
        use ::mcap::sans_io::{LinearReader, LinearReaderOptions};
        let limit = len.saturating_mul(16).max(1 << 20);
        let reader = LinearReader::new_with_options(
            LinearReaderOptions::default().with_record_length_limit(limit).with_validate_chunk_crcs(true),
        );
        Scanner { source, reader, channels: HashMap::new(), encoding_error: None }
    }

    /// The next message on a known topic; `Err` for a malformed file.
    pub fn next_msg(&mut self, path: &Path) -> Result<Option<Msg>, String> {
        use ::mcap::records::Record;
        use ::mcap::sans_io::LinearReadEvent;
        while let Some(event) = self.reader.next_event() {
            match event.map_err(|e| e.to_string())? {
                LinearReadEvent::ReadRequest(need) => {
                    let buf = self.reader.insert(need);
                    let n = loop {
                        match self.source.read(buf) {
                            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                            r => break r.map_err(|e| e.to_string())?,
                        }
                    };
                    self.reader.notify_read(n);
                }
                // Only channels and messages matter here; other records are
                // skipped unparsed, and a channel's length prefixes are checked
                // first (the crate's parser allocates a string's claimed length
                // before reading it: a fuzzed 25-byte file asked for 2.3 GB).
                LinearReadEvent::Record { opcode, .. } if opcode != OP_CHANNEL && opcode != OP_MESSAGE => {}
                LinearReadEvent::Record { data, opcode } if opcode == OP_CHANNEL && !channel_lengths_fit(data) => {
                    return Err("a channel record's field lengths exceed the record".into());
                }
                LinearReadEvent::Record { data, opcode } => match ::mcap::read::parse_record(opcode, data) {
                    Err(e) => return Err(e.to_string()),
                    Ok(Record::Channel(c)) => {
                        self.channels.insert(c.id, (c.topic, c.message_encoding));
                    }
                    Ok(Record::Message { header, data }) => {
                        let Some((topic, encoding)) = self.channels.get(&header.channel_id) else {
                            return Err(format!(
                                "message {} refers to channel {}, which was not declared before it",
                                header.sequence, header.channel_id
                            ));
                        };
                        let topic = match topic.as_str() {
                            TOPIC_MARKERS => TOPIC_MARKERS,
                            TOPIC_PULSES => TOPIC_PULSES,
                            _ => continue,
                        };
                        if !encoding.eq_ignore_ascii_case("json") {
                            self.encoding_error.get_or_insert(McapLogError::Encoding {
                                path: path.into(),
                                topic: topic.into(),
                                found: encoding.clone(),
                            });
                            continue;
                        }
                        return Ok(Some(Msg {
                            topic,
                            log_time: header.log_time,
                            sequence: header.sequence,
                            data: data.into_owned(),
                        }));
                    }
                    Ok(_) => {}
                },
            }
        }
        Ok(None)
    }
}

/// Every message of the file ([`Scanner`]). The outer error is a malformed
/// file; the inner one a bad channel.
fn scan(path: &Path, bytes: &[u8]) -> Result<Result<Vec<Msg>, Box<McapLogError>>, String> {
    let mut scanner = Scanner::new(bytes, bytes.len());
    let mut msgs = Vec::new();
    while let Some(m) = scanner.next_msg(path)? {
        msgs.push(m);
    }
    Ok(match scanner.encoding_error {
        Some(e) => Err(Box::new(e)),
        None => Ok(msgs),
    })
}

/// Messages in log-time order (ties by sequence number, then content).
pub(crate) fn sort_msgs(msgs: &mut [Msg]) {
    msgs.sort_by(|a, b| (a.log_time, a.sequence, &a.data).cmp(&(b.log_time, b.sequence, &b.data)));
}

/// Parse an MCAP log from bytes; `path` only names the source in errors.
pub fn parse_mcap(path: &Path, bytes: &[u8], opts: &TrackOptions) -> Result<McapLog, McapLogError> {
    let format = |message: String| McapLogError::Format { path: path.into(), message };
    let mut msgs: Vec<Msg> = guarded(|| scan(path, bytes)).map_err(format)?.map_err(|e| *e)?;
    sort_msgs(&mut msgs);

    let mut raw = Vec::new();
    let mut kind: Option<TrackKind> = None;
    let mut pulses = Vec::new();
    let (mut n_marker, mut n_pulse) = (0usize, 0usize);
    for m in &msgs {
        match m.topic {
            TOPIC_MARKERS => {
                n_marker += 1;
                raw.push(marker_obs(path, n_marker, m, &mut kind)?);
            }
            _ => {
                n_pulse += 1;
                pulses.push(pulse(path, n_pulse, m)?);
            }
        }
    }
    let Some(kind) = kind else {
        return Err(McapLogError::NoMarkers { path: path.into() });
    };
    let tracks = assemble(path, kind, raw, opts)?;
    sort_pulses(&mut pulses);
    Ok(McapLog { tracks, pulses })
}

/// Pulses sorted by flight and time (a stable sort of the log-time order).
pub(crate) fn sort_pulses(pulses: &mut [LaserPulse]) {
    pulses.sort_by(|a, b| (a.flight, a.t_s).partial_cmp(&(b.flight, b.t_s)).unwrap_or(std::cmp::Ordering::Equal));
}

/// The `index`-th marker message (1-based, in log-time order) as an
/// observation; `kind` is that of the first, which every other must share.
pub(crate) fn marker_obs(
    path: &Path,
    index: usize,
    m: &Msg,
    kind: &mut Option<TrackKind>,
) -> Result<RawObs, McapLogError> {
    let t_s = m.log_time as f64 / 1e9;
    let at = Location::Message { index, log_time_ns: m.log_time };
    let msg: MarkerMsg = serde_json::from_slice(&m.data).map_err(|e| McapLogError::Message {
        path: path.into(),
        topic: TOPIC_MARKERS,
        at,
        expected: MARKER_FIELDS,
        message: e.to_string(),
    })?;
    let field = |field: &'static str, message: &str| McapLogError::Field {
        path: path.into(),
        at,
        field,
        message: message.into(),
    };
    let this = if msg.u_px.is_some() || msg.v_px.is_some() || msg.camera.is_some() {
        TrackKind::Image
    } else {
        TrackKind::Lab
    };
    if *kind.get_or_insert(this) != this {
        return Err(field(
            if this == TrackKind::Image { "u_px" } else { "x_m" },
            "mixes 2D (camera, u_px, v_px) and 3D (x_m, y_m, z_m) messages; expected one kind per log",
        ));
    }
    let get = |v: Option<Option<f64>>, name: &'static str| {
        v.map(|x| x.unwrap_or(f64::NAN)).ok_or_else(|| field(name, "missing; expected a number or null"))
    };
    let xyz = match this {
        TrackKind::Image => {
            if msg.camera.is_none() {
                return Err(field("camera", "missing; expected a camera number 1..n"));
            }
            [get(msg.u_px, "u_px")?, get(msg.v_px, "v_px")?, f64::NAN]
        }
        TrackKind::Lab => [get(msg.x_m, "x_m")?, get(msg.y_m, "y_m")?, get(msg.z_m, "z_m")?],
    };
    if msg.marker.is_empty() {
        return Err(field("marker", "empty; expected a marker name"));
    }
    Ok(RawObs { at, flight: msg.flight, frame: msg.frame, t_s: Some(t_s), camera: msg.camera, marker: msg.marker, xyz })
}

/// The `index`-th pulse message (1-based, in log-time order).
pub(crate) fn pulse(path: &Path, index: usize, m: &Msg) -> Result<LaserPulse, McapLogError> {
    let t_s = m.log_time as f64 / 1e9;
    let at = Location::Message { index, log_time_ns: m.log_time };
    let bad = |message: String| McapLogError::Message {
        path: path.into(),
        topic: TOPIC_PULSES,
        at,
        expected: PULSE_FIELDS,
        message,
    };
    let p: PulseMsg = serde_json::from_slice(&m.data).map_err(|e| bad(e.to_string()))?;
    if !(p.energy_j.is_finite() && p.energy_j > 0.0) {
        return Err(bad(format!("energy_J = {}, expected a positive energy in J", p.energy_j)));
    }
    Ok(LaserPulse { flight: p.flight, t_s, energy_j: p.energy_j })
}

/// How [`mcap_bytes`] lays out the file.
#[derive(Debug, Clone, Copy)]
pub struct McapWriteOptions {
    /// Target chunk size in bytes (`None`: one chunk).
    pub chunk_size: Option<u64>,
    /// Compress chunks with zstd.
    pub compress: bool,
}

impl Default for McapWriteOptions {
    fn default() -> Self {
        McapWriteOptions { chunk_size: Some(64 * 1024), compress: true }
    }
}

fn log_time(t_s: f64) -> Result<u64, McapLogError> {
    let ns = (t_s * 1e9).round();
    if !(ns.is_finite() && (0.0..1.8e19).contains(&ns)) {
        return Err(McapLogError::Write { message: format!("t_s = {t_s}: expected a time ≥ 0 s for a log time") });
    }
    Ok(ns as u64)
}

/// A message to write: topic and JSON body at a log time.
type Outgoing = (u64, &'static str, Vec<u8>);

/// The messages of `tracks` and `pulses`, in the given order.
fn outgoing(tracks: &Tracks, pulses: &[LaserPulse]) -> Result<Vec<Outgoing>, McapLogError> {
    let mut out = Vec::new();
    match tracks {
        Tracks::Image(v) => {
            for o in v {
                let m = MarkerMsg {
                    flight: o.flight,
                    frame: Some(o.frame),
                    camera: Some(o.camera),
                    marker: o.marker.clone(),
                    u_px: Some(Some(o.u_px).filter(|x| x.is_finite())),
                    v_px: Some(Some(o.v_px).filter(|x| x.is_finite())),
                    x_m: None,
                    y_m: None,
                    z_m: None,
                };
                out.push((log_time(o.t_s)?, TOPIC_MARKERS, json(&m)));
            }
        }
        Tracks::Lab(v) => {
            for o in v {
                let m = MarkerMsg {
                    flight: o.flight,
                    frame: Some(o.frame),
                    camera: None,
                    marker: o.marker.clone(),
                    u_px: None,
                    v_px: None,
                    x_m: Some(Some(o.x_m).filter(|x| x.is_finite())),
                    y_m: Some(Some(o.y_m).filter(|x| x.is_finite())),
                    z_m: Some(Some(o.z_m).filter(|x| x.is_finite())),
                };
                out.push((log_time(o.t_s)?, TOPIC_MARKERS, json(&m)));
            }
        }
    }
    for p in pulses {
        out.push((log_time(p.t_s)?, TOPIC_PULSES, json(&PulseMsg { flight: p.flight, energy_j: p.energy_j })));
    }
    Ok(out)
}

/// Serialise a message (plain data: serde_json cannot fail on these types).
fn json<T: Serialize>(v: &T) -> Vec<u8> {
    serde_json::to_vec(v).unwrap_or_default()
}

/// JSON Schemas of the two topics, stored in the file.
fn schema(topic: &str) -> &'static str {
    if topic == TOPIC_MARKERS {
        r#"{"type":"object","required":["marker"],"properties":{"flight":{"type":"integer"},"frame":{"type":"integer"},"camera":{"type":"integer"},"marker":{"type":"string"},"u_px":{"type":["number","null"]},"v_px":{"type":["number","null"]},"x_m":{"type":["number","null"]},"y_m":{"type":["number","null"]},"z_m":{"type":["number","null"]}}}"#
    } else {
        r#"{"type":"object","required":["energy_J"],"properties":{"flight":{"type":"integer"},"energy_J":{"type":"number"}}}"#
    }
}

/// Encode messages, in the order given, as an MCAP file.
fn encode(msgs: &[Outgoing], opts: McapWriteOptions) -> Result<Vec<u8>, McapLogError> {
    let werr = |e: ::mcap::McapError| McapLogError::Write { message: e.to_string() };
    let compression = if opts.compress { Some(::mcap::Compression::Zstd) } else { None };
    let mut w = ::mcap::WriteOptions::new()
        .compression(compression)
        .chunk_size(opts.chunk_size)
        .profile("")
        .library("fitcoupling")
        .create(Cursor::new(Vec::new()))
        .map_err(werr)?;
    let mut channels = BTreeMap::new();
    for topic in [TOPIC_MARKERS, TOPIC_PULSES] {
        let s = w.add_schema(topic, "jsonschema", schema(topic).as_bytes()).map_err(werr)?;
        channels.insert(topic, w.add_channel(s, topic, "json", &BTreeMap::new()).map_err(werr)?);
    }
    write_messages(&mut w, &channels, msgs.iter().map(|(t, topic, data)| (*t, *topic, data.as_slice())))
        .map_err(werr)?;
    w.finish().map_err(werr)?;
    Ok(w.into_inner().into_inner())
}

/// Write `(log time ns, topic, body)` messages to their channels, numbering
/// each topic's messages 1, 2, … (publish time = log time). Shared with the
/// Foxglove replay writer.
pub(crate) fn write_messages<'a>(
    w: &mut ::mcap::Writer<Cursor<Vec<u8>>>,
    channels: &BTreeMap<&str, u16>,
    msgs: impl IntoIterator<Item = (u64, &'a str, &'a [u8])>,
) -> Result<(), ::mcap::McapError> {
    let mut seq: BTreeMap<&str, u32> = BTreeMap::new();
    for (t, topic, data) in msgs {
        let s = seq.entry(topic).or_insert(0);
        *s += 1;
        let header =
            ::mcap::records::MessageHeader { channel_id: channels[topic], sequence: *s, log_time: t, publish_time: t };
        w.write_to_known_channel(&header, data)?;
    }
    Ok(())
}

/// An MCAP file holding `tracks` on `/tracks/markers` and `pulses` on
/// `/laser/pulses`, messages written in the order given (markers, then
/// pulses).
pub fn mcap_bytes(tracks: &Tracks, pulses: &[LaserPulse], opts: McapWriteOptions) -> Result<Vec<u8>, McapLogError> {
    encode(&outgoing(tracks, pulses)?, opts)
}

/// Like [`mcap_bytes`], with the messages written in a permuted order
/// (`order[i]` is the index of the i-th message written; markers come first,
/// then pulses). For tests that the reader does not depend on file order.
pub fn mcap_bytes_in_order(
    tracks: &Tracks,
    pulses: &[LaserPulse],
    order: &[usize],
    opts: McapWriteOptions,
) -> Result<Vec<u8>, McapLogError> {
    let all = outgoing(tracks, pulses)?;
    let picked: Option<Vec<Outgoing>> = order.iter().map(|&i| all.get(i).cloned()).collect();
    match picked {
        Some(p) if p.len() == all.len() => encode(&p, opts),
        _ => Err(McapLogError::Write { message: format!("order must permute 0..{}", all.len()) }),
    }
}

/// Write tracks and pulses as an MCAP log, atomically.
pub fn write_mcap(path: &Path, tracks: &Tracks, pulses: &[LaserPulse]) -> Result<(), McapLogError> {
    let bytes = mcap_bytes(tracks, pulses, McapWriteOptions::default())?;
    write_atomic(path, &bytes)?;
    Ok(())
}

/// Does this look like an MCAP file (by its magic bytes)?
pub fn is_mcap(bytes: &[u8]) -> bool {
    bytes.starts_with(MAGIC)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn channel_with_an_absurd_string_length_is_an_error_not_an_allocation() {
        // Found by `cargo fuzz run mcap_reader` (out-of-memory, malloc of 2.3 GB).
        let input = [4u8, 8, 0, 0, 0, 0, 0, 0, 0, 16, 216, 3, 0, 0, 0, 0, 137, 77, 67, 65, 80, 48, 13, 10, 0];
        let opts = TrackOptions::default();
        assert!(parse_mcap(Path::new("f.mcap"), &input, &opts).is_err());
        let mut framed = MAGIC.to_vec();
        framed.extend_from_slice(&input);
        assert!(parse_mcap(Path::new("f.mcap"), &framed, &opts).is_err());
        assert!(!channel_lengths_fit(&[0, 16, 216, 3, 0, 0, 0, 0]));
        assert!(channel_lengths_fit(&[1, 0, 0, 0, 1, 0, 0, 0, b'a', 0, 0, 0, 0, 0, 0, 0, 0]));
        // A metadata entry whose key claims 4 GB inside a 6-byte map.
        assert!(!channel_lengths_fit(&[1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 6, 0, 0, 0, 255, 255, 255, 255, 0, 0]));
        // One metadata entry "k" = "v".
        assert!(channel_lengths_fit(&[
            1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 10, 0, 0, 0, 1, 0, 0, 0, b'k', 1, 0, 0, 0, b'v'
        ]));
    }
    use crate::tracks::Observation2d;

    fn tracks() -> Tracks {
        let mut v = Vec::new();
        for frame in 0..20i64 {
            for camera in 1..=2u32 {
                for marker in ["A1", "A2", "B1"] {
                    v.push(Observation2d {
                        flight: 1 + (frame as u32 / 10),
                        frame,
                        t_s: frame as f64 / 500.0,
                        camera,
                        marker: marker.into(),
                        u_px: 100.0 + frame as f64 * 1.25 + camera as f64,
                        v_px: 200.0 - frame as f64 * 0.5,
                    });
                }
            }
        }
        Tracks::Image(v)
    }

    fn pulses() -> Vec<LaserPulse> {
        vec![LaserPulse { flight: 1, t_s: 0.01, energy_j: 110.0 }, LaserPulse { flight: 2, t_s: 0.03, energy_j: 105.0 }]
    }

    #[test]
    fn round_trip_is_exact() {
        let bytes = mcap_bytes(&tracks(), &pulses(), McapWriteOptions::default()).unwrap();
        assert!(is_mcap(&bytes));
        let log = parse_mcap(Path::new("log.mcap"), &bytes, &TrackOptions::default()).unwrap();
        assert_eq!(log.tracks.tracks, tracks());
        assert_eq!(log.pulses, pulses());
    }

    #[test]
    fn order_of_messages_and_chunks_does_not_matter() {
        let n = 120 + 2;
        // Reverse, then interleave: many small chunks, none in time order.
        let order: Vec<usize> = (0..n).rev().step_by(2).chain((0..n).step_by(2)).collect();
        for compress in [false, true] {
            let opts = McapWriteOptions { chunk_size: Some(200), compress };
            let bytes = mcap_bytes_in_order(&tracks(), &pulses(), &order, opts).unwrap();
            let log = parse_mcap(Path::new("log.mcap"), &bytes, &TrackOptions::default()).unwrap();
            assert_eq!(log.tracks.tracks, tracks());
            assert_eq!(log.pulses, pulses());
        }
    }

    #[test]
    fn truncated_file_is_a_clear_error() {
        let bytes =
            mcap_bytes(&tracks(), &pulses(), McapWriteOptions { chunk_size: Some(300), compress: false }).unwrap();
        for cut in [bytes.len() / 2, bytes.len() - 5, 10, 3] {
            let e = parse_mcap(Path::new("log.mcap"), &bytes[..cut], &TrackOptions::default()).unwrap_err();
            assert!(matches!(e, McapLogError::Format { .. }), "cut at {cut}: {e}");
            let e = e.to_string();
            assert!(e.contains("log.mcap") && e.contains("truncated"), "{e}");
        }
    }
}
