//! What a recorded flight keeps: every applied pulse ([`PulseRecord`]) and
//! frames at a given rate with the full orientation ([`Frame`]), the
//! observer of the pulse loop that records them, and their tables.

use nalgebra::{UnitQuaternion, Vector3};

use super::FlightOutcome;
use super::kernel::Coupled;
use crate::geometry::Attitude;
use crate::pulses::{Coefficients, Geometry, Pulse};
use crate::sim::state::{BodyState, Gravity, MassProperties, RigidState, propagate_orientation};
use crate::table::{ColumnData, Table};

/// What the simulator knows of a pulse beyond the pulse-table fields of
/// [`crate::pulses::Pulse`]: the state just before it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PulseState {
    /// Velocity of the centre of mass just before the pulse, m/s.
    pub velocity_m_per_s: [f64; 3],
    /// Symmetry axis n just before the pulse (lab frame).
    pub axis: [f64; 3],
    /// Beam axis (x, y) at the pulse, m (a synthetic experiment flies with
    /// the beam on the beam frame's axis: 0 in a record read from `truth.json`).
    pub beam_m: [f64; 2],
    /// Angular momentum just before the pulse, N·m·s; `None` in a record read
    /// from `truth.json`, which does not carry it.
    pub angular_momentum: Option<[f64; 3]>,
}

/// One applied pulse: the pulse-table record of [`crate::pulses`] with exact
/// values (the pose just before the pulse, the impulses it gave and its nine
/// coefficients) and the simulator's [`PulseState`]. `pulse` is 1-based;
/// `flight` is 0 from [`super::PulsedSim::simulate`] (one flight), the
/// flight's number in a synthetic experiment ([`crate::sim::synth`]).
pub type PulseRecord = Pulse<f64, PulseState>;

/// The state at one camera frame, with the full orientation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    pub t_s: f64,
    /// Centre of mass, m.
    pub position_m: [f64; 3],
    pub velocity_m_per_s: [f64; 3],
    /// Body → lab rotation (body +z is the symmetry axis).
    pub orientation: UnitQuaternion<f64>,
    /// Symmetry axis n in the lab frame.
    pub axis: [f64; 3],
    pub angular_momentum: [f64; 3],
    /// Beam axis at the last pulse, m.
    pub beam_m: [f64; 2],
}

impl Frame {
    /// Lab position of a body-frame point `p_body` (e.g. a marker of
    /// `craft.json`), with the centre of mass at `com_body` in the body frame.
    pub fn body_to_lab(&self, p_body: [f64; 3], com_body: [f64; 3]) -> [f64; 3] {
        let d = Vector3::from(p_body) - Vector3::from(com_body);
        let p = Vector3::from(self.position_m) + self.orientation * d;
        [p.x, p.y, p.z]
    }
}

/// A recorded flight.
#[derive(Debug, Clone, PartialEq)]
pub struct Flight {
    pub summary: FlightOutcome,
    pub pulses: Vec<PulseRecord>,
    pub frames: Vec<Frame>,
}

/// What the recording path sees of each pulse and segment.
pub(super) trait Observer {
    const ACTIVE: bool;
    fn pulse(&mut self, _k: u64, _pre: &RigidState, _beam: [f64; 2], _c: &Coupled, _energy: f64) {}
    /// A ballistic segment of length `dt` starting at `start` (just after a pulse).
    fn segment(&mut self, _start: &RigidState, _dt: f64) {}
    /// The flight ended at `end.t_s` in state `end`.
    fn end(&mut self, _end: &RigidState) {}
}

pub(super) struct NoObserver;
impl Observer for NoObserver {
    const ACTIVE: bool = false;
}

pub(super) struct Recorder {
    mass: MassProperties,
    gravity: Gravity,
    pulses: Vec<PulseRecord>,
    frames: Vec<Frame>,
    fps: Option<f64>,
    next_frame: u64,
    q: UnitQuaternion<f64>,
    beam: [f64; 2],
}

impl Recorder {
    /// A recorder for a flight from orientation `q` with the beam at
    /// `beam` (room for up to `n_max` pulses, at most 2²⁰ reserved).
    pub(super) fn new(
        mass: MassProperties,
        gravity: Gravity,
        fps: Option<f64>,
        q: UnitQuaternion<f64>,
        beam: [f64; 2],
        n_max: u64,
    ) -> Self {
        Recorder {
            mass,
            gravity,
            pulses: Vec::with_capacity(n_max.min(1 << 20) as usize),
            frames: Vec::new(),
            fps,
            next_frame: 0,
            q,
            beam,
        }
    }

    /// The recorded flight with its `summary`.
    pub(super) fn into_flight(self, summary: FlightOutcome) -> Flight {
        Flight { summary, pulses: self.pulses, frames: self.frames }
    }

    fn frame(&self, st: &RigidState, q: UnitQuaternion<f64>) -> Frame {
        Frame {
            t_s: st.t_s,
            position_m: st.position_m.into(),
            velocity_m_per_s: st.velocity_m_per_s.into(),
            orientation: q,
            axis: st.axis.into(),
            angular_momentum: st.angular_momentum.into(),
            beam_m: self.beam,
        }
    }

    /// Frames with t_j in [start.t_s, start.t_s + dt) (or ≤ when `inclusive`).
    fn emit(&mut self, start: &RigidState, dt: f64, inclusive: bool) {
        let Some(fps) = self.fps else { return };
        let t0 = start.t_s;
        let t1 = t0 + dt;
        loop {
            let tj = self.next_frame as f64 / fps;
            let inside = if inclusive { tj <= t1 + 1e-12 * t1.abs().max(1.0) } else { tj < t1 };
            if !inside {
                break;
            }
            let tau = (tj - t0).max(0.0);
            let body = BodyState { state: *start, orientation: self.q }.advanced(&self.mass, &self.gravity, tau);
            let mut s = body.state;
            s.t_s = tj;
            let f = self.frame(&s, body.orientation);
            self.frames.push(f);
            self.next_frame += 1;
        }
    }
}

impl Observer for Recorder {
    const ACTIVE: bool = true;

    fn pulse(&mut self, k: u64, pre: &RigidState, beam: [f64; 2], c: &Coupled, energy: f64) {
        self.beam = beam;
        let n = pre.axis;
        let att = Attitude::from_axis(&n);
        let (s, kv) = ([c.s[0], c.s[1]], [-c.s[1], c.s[0]]);
        let ox = pre.position_m.x - beam[0];
        let oy = pre.position_m.y - beam[1];
        let dp = [c.cm[0] * energy, c.cm[1] * energy, c.cm[2] * energy];
        let dl = [c.cl[0] * energy, c.cl[1] * energy, 0.0];
        let per = |x: f64| if energy > 0.0 { x / energy } else { 0.0 };
        self.pulses.push(PulseRecord {
            flight: 0,
            pulse: u32::try_from(k + 1).unwrap_or(u32::MAX),
            t_s: pre.t_s,
            energy_j: energy,
            position_m: pre.position_m.into(),
            geometry: Geometry {
                theta_rad: c.theta,
                phi_rad: c.s[1].atan2(c.s[0]),
                r_s_m: ox * s[0] + oy * s[1],
                r_k_m: ox * kv[0] + oy * kv[1],
                theta_x_rad: att.theta_x_rad,
                theta_y_rad: att.theta_y_rad,
                r_x_m: ox,
                r_y_m: oy,
            },
            dp_n_s: dp,
            dl_n_m_s: dl,
            coefficients: Coefficients {
                // The x/y coefficients as measured, Δp/E and ΔL/E, with
                // c_L_e = ΔL·(e × ẑ)/E (crate::geometry::tilt_axis).
                c_m_x: per(dp[0]),
                c_m_y: per(dp[1]),
                c_m_z: c.cm[2],
                c_m_s: c.cm[0] * s[0] + c.cm[1] * s[1],
                c_m_k: c.cm[0] * kv[0] + c.cm[1] * kv[1],
                c_L_x: per(-dl[1]),
                c_L_y: per(dl[0]),
                // c_L_e = (ΔL/E)·(e × ẑ), e × ẑ = (e_y, −e_x).
                c_L_s: c.cl[0] * s[1] - c.cl[1] * s[0],
                c_L_k: c.cl[0] * kv[1] - c.cl[1] * kv[0],
            },
            detail: PulseState {
                velocity_m_per_s: pre.velocity_m_per_s.into(),
                axis: n.into(),
                beam_m: beam,
                angular_momentum: Some(pre.angular_momentum.into()),
            },
        });
    }

    fn segment(&mut self, start: &RigidState, dt: f64) {
        self.emit(start, dt, false);
        self.q = propagate_orientation(&self.q, &start.angular_momentum, &self.mass, dt);
        self.q.renormalize();
    }

    fn end(&mut self, end: &RigidState) {
        self.emit(end, 0.0, true);
    }
}

fn push_cols(t: &mut Table, cols: Vec<(&str, ColumnData)>) {
    for (name, data) in cols {
        // Distinct names and equal lengths by construction.
        let _ = t.push(name, data);
    }
}

/// The per-pulse table: `pulse`, `t_s`, position, pre-pulse velocity and
/// angular momentum, axis and angles, beam and offsets, energy, impulses and
/// the plane-of-inclination coefficients of each pulse.
pub fn pulses_table(pulses: &[PulseRecord]) -> Table {
    let f = |g: &dyn Fn(&PulseRecord) -> f64| ColumnData::F64(pulses.iter().map(g).collect());
    let mut t = Table::new();
    push_cols(
        &mut t,
        vec![
            // (`pulse` here is the 0-based index of the pulse in its flight)
            ("pulse", ColumnData::I64(pulses.iter().map(|p| i64::from(p.pulse) - 1).collect())),
            ("t_s", f(&|p| p.t_s)),
            ("r_x_m", f(&|p| p.position_m[0])),
            ("r_y_m", f(&|p| p.position_m[1])),
            ("r_z_m", f(&|p| p.position_m[2])),
            ("v_x_m_per_s", f(&|p| p.detail.velocity_m_per_s[0])),
            ("v_y_m_per_s", f(&|p| p.detail.velocity_m_per_s[1])),
            ("v_z_m_per_s", f(&|p| p.detail.velocity_m_per_s[2])),
            ("n_x", f(&|p| p.detail.axis[0])),
            ("n_y", f(&|p| p.detail.axis[1])),
            ("n_z", f(&|p| p.detail.axis[2])),
            ("theta_rad", f(&|p| p.geometry.theta_rad)),
            ("phi_rad", f(&|p| p.geometry.phi_rad)),
            ("theta_x_rad", f(&|p| p.geometry.theta_x_rad)),
            ("theta_y_rad", f(&|p| p.geometry.theta_y_rad)),
            ("beam_x_m", f(&|p| p.detail.beam_m[0])),
            ("beam_y_m", f(&|p| p.detail.beam_m[1])),
            ("offset_x_m", f(&|p| p.geometry.r_x_m)),
            ("offset_y_m", f(&|p| p.geometry.r_y_m)),
            ("r_s_m", f(&|p| p.geometry.r_s_m)),
            ("r_k_m", f(&|p| p.geometry.r_k_m)),
            ("energy_J", f(&|p| p.energy_j)),
            ("dp_x_Ns", f(&|p| p.dp_n_s[0])),
            ("dp_y_Ns", f(&|p| p.dp_n_s[1])),
            ("dp_z_Ns", f(&|p| p.dp_n_s[2])),
            ("dL_x_Nms", f(&|p| p.dl_n_m_s[0])),
            ("dL_y_Nms", f(&|p| p.dl_n_m_s[1])),
            ("dL_z_Nms", f(&|p| p.dl_n_m_s[2])),
            ("L_x_Nms", f(&|p| p.detail.angular_momentum.map_or(f64::NAN, |l| l[0]))),
            ("L_y_Nms", f(&|p| p.detail.angular_momentum.map_or(f64::NAN, |l| l[1]))),
            ("L_z_Nms", f(&|p| p.detail.angular_momentum.map_or(f64::NAN, |l| l[2]))),
            ("c_m_s_N_s_per_J", f(&|p| p.coefficients.c_m_s)),
            ("c_m_k_N_s_per_J", f(&|p| p.coefficients.c_m_k)),
            ("c_m_z_N_s_per_J", f(&|p| p.coefficients.c_m_z)),
            ("c_L_s_N_m_s_per_J", f(&|p| p.coefficients.c_L_s)),
            ("c_L_k_N_m_s_per_J", f(&|p| p.coefficients.c_L_k)),
        ],
    );
    t
}

/// The per-frame table: `t_s`, position, velocity, orientation quaternion
/// (body → lab, `q_w`, `q_x`, `q_y`, `q_z`), axis and angles, angular
/// momentum and beam position.
pub fn frames_table(frames: &[Frame]) -> Table {
    let f = |g: &dyn Fn(&Frame) -> f64| ColumnData::F64(frames.iter().map(g).collect());
    let att: Vec<Attitude> = frames.iter().map(|fr| Attitude::from_axis(&Vector3::from(fr.axis))).collect();
    let a = |g: fn(&Attitude) -> f64| ColumnData::F64(att.iter().map(g).collect());
    let mut t = Table::new();
    push_cols(
        &mut t,
        vec![
            ("t_s", f(&|p| p.t_s)),
            ("r_x_m", f(&|p| p.position_m[0])),
            ("r_y_m", f(&|p| p.position_m[1])),
            ("r_z_m", f(&|p| p.position_m[2])),
            ("v_x_m_per_s", f(&|p| p.velocity_m_per_s[0])),
            ("v_y_m_per_s", f(&|p| p.velocity_m_per_s[1])),
            ("v_z_m_per_s", f(&|p| p.velocity_m_per_s[2])),
            ("q_w", f(&|p| p.orientation.w)),
            ("q_x", f(&|p| p.orientation.i)),
            ("q_y", f(&|p| p.orientation.j)),
            ("q_z", f(&|p| p.orientation.k)),
            ("n_x", f(&|p| p.axis[0])),
            ("n_y", f(&|p| p.axis[1])),
            ("n_z", f(&|p| p.axis[2])),
            ("theta_rad", a(|a| a.theta_rad)),
            ("phi_rad", a(|a| a.phi_rad)),
            ("theta_x_rad", a(|a| a.theta_x_rad)),
            ("theta_y_rad", a(|a| a.theta_y_rad)),
            ("L_x_Nms", f(&|p| p.angular_momentum[0])),
            ("L_y_Nms", f(&|p| p.angular_momentum[1])),
            ("L_z_Nms", f(&|p| p.angular_momentum[2])),
            ("beam_x_m", f(&|p| p.beam_m[0])),
            ("beam_y_m", f(&|p| p.beam_m[1])),
        ],
    );
    t
}
