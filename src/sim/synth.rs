//! Synthetic experiments: what two high-speed cameras and a laser log would
//! record of simulated pulsed hover flights (issue 5, part 2).
//!
//! The pure core of `fitcoupling synth`: the scene (cameras as pinholes and
//! their DLT coefficients, the marker layout on the shell and its occlusion),
//! the free flight between pulses with the full rigid-body rotation (the
//! markers need the roll about the axis, which the axis n alone does not
//! give), and the rendering of marker tracks with pixel noise, dropped frames
//! and an inter-camera time offset. File writing is in `src/cli/synth.rs`.
//!
//! Conventions are those of `docs/conventions.md`: lab z up, gravity −z, the
//! beam along +z through the origin, body +z along the symmetry axis from the
//! aperture to the apex, the centre of mass on that axis. The DLT convention
//! is that of [`crate::ingest::camera::Dlt`]:
//! u = (L1x+L2y+L3z+L4)/(L9x+L10y+L11z+1), v = (L5x+L6y+L7z+L8)/(…).
//!
//! Between pulses the motion is exact (paper §3.B.3, "pulsed motion"): the
//! centre of mass flies a parabola and the axisymmetric body rotates torque
//! free, R(t) = Rot(L̂, |L|/J_t·t)·R₀·Rot(ẑ, Ω_b·t) with
//! Ω_b = (L·n)(1/J_a − 1/J_t), so that the axis precesses about the fixed L
//! at |L|/J_t (the simulator's axis motion) and the body spins about its axis
//! relative to the precessing frame at Ω_b.

use nalgebra::{Matrix3, Matrix3x4, Rotation3, Unit, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use crate::craft::Craft;
use crate::ingest::camera::Dlt;
use crate::ingest::tracks::Observation2d;

/// Why a synthetic scene cannot be built or rendered.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SynthError {
    #[error("{field}: expected {expected}, found {found}")]
    Invalid { field: String, expected: String, found: String },
    #[error("camera {camera}: the world origin is at depth {depth_m} m; a DLT needs it in front of the camera")]
    OriginNotInFront { camera: usize, depth_m: f64 },
    #[error("flight {flight}: {message}")]
    Flight { flight: u32, message: String },
}

fn invalid(field: &str, expected: &str, found: impl std::fmt::Display) -> SynthError {
    SynthError::Invalid { field: field.into(), expected: expected.into(), found: found.to_string() }
}

fn check(field: &str, v: f64, ok: bool, expected: &str) -> Result<(), SynthError> {
    if v.is_finite() && ok { Ok(()) } else { Err(invalid(field, expected, v)) }
}

// ---------------------------------------------------------------------------
// Shell and markers
// ---------------------------------------------------------------------------

/// The paraboloid shell z = h·(1 − (ρ/R)²) in the body frame: aperture of
/// radius R at z = 0, apex at z = h (the paper's Fig. 4: apex at 62.5 mm).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Shell {
    pub apex_height_m: f64,
    pub aperture_radius_m: f64,
}

impl Default for Shell {
    fn default() -> Self {
        Shell { apex_height_m: 0.0625, aperture_radius_m: 0.050 }
    }
}

impl Shell {
    /// The point of the shell at height z and azimuth `az` (body frame).
    pub fn point(&self, z_m: f64, az_rad: f64) -> Vector3<f64> {
        let rho = self.aperture_radius_m * (1.0 - z_m / self.apex_height_m).max(0.0).sqrt();
        Vector3::new(rho * az_rad.cos(), rho * az_rad.sin(), z_m)
    }

    /// The outward unit normal at a shell point (body frame): the gradient of
    /// z − h(1 − ρ²/R²), pointing away from the axis and up.
    pub fn normal(&self, p: &Vector3<f64>) -> Vector3<f64> {
        let k = 2.0 * self.apex_height_m / (self.aperture_radius_m * self.aperture_radius_m);
        Vector3::new(k * p.x, k * p.y, 1.0).normalize()
    }
}

/// One tracking marker: its body-frame position and outward normal.
#[derive(Debug, Clone, PartialEq)]
pub struct Marker {
    pub name: String,
    pub body_m: Vector3<f64>,
    pub normal_body: Vector3<f64>,
}

/// The marker layout of the hover craft: four markers on each side of the
/// shell, side A facing body +x (azimuths −40°, −15°, +15°, +40°), side B
/// facing body −x (the same azimuths + 180°), alternately 15 mm and 40 mm
/// above the aperture.
pub fn hover_markers(shell: &Shell) -> Vec<Marker> {
    let deg = std::f64::consts::PI / 180.0;
    let mut out = Vec::with_capacity(8);
    for (side, az0) in [("A", 0.0), ("B", 180.0)] {
        for (i, (az, z)) in [(-40.0, 0.015), (-15.0, 0.040), (15.0, 0.015), (40.0, 0.040)].iter().enumerate() {
            let p = shell.point(*z, (az0 + az) * deg);
            out.push(Marker { name: format!("{side}{}", i + 1), body_m: p, normal_body: shell.normal(&p) });
        }
    }
    out
}

/// The paper's hover craft (m = 70 g, J_t = 0.1 g·m², §3.A.1) with the
/// markers of [`hover_markers`]; J_a = 0.12 g·m² and the centre of mass 25 mm
/// above the aperture are estimates (as in [`Craft::paper_hover`]).
pub fn hover_craft(shell: &Shell) -> Craft {
    let mut c = Craft::paper_hover();
    c.name = "parabolic-lightcraft-hover-synthetic".into();
    c.markers_m = hover_markers(shell).into_iter().map(|m| (m.name, [m.body_m.x, m.body_m.y, m.body_m.z])).collect();
    c
}

// ---------------------------------------------------------------------------
// Cameras
// ---------------------------------------------------------------------------

/// An ideal pinhole camera (no distortion): pixel u to the right, v down.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Pinhole {
    /// Projection centre in the lab, m.
    pub position_m: [f64; 3],
    /// Rows: the camera's right, down and forward axes in the lab (world →
    /// camera rotation).
    pub rotation: [[f64; 3]; 3],
    pub focal_px: f64,
    pub principal_px: [f64; 2],
    pub image_px: [u32; 2],
}

impl Pinhole {
    /// A camera at `position` looking at `target`, with the image's up as
    /// close to lab +z as the view allows.
    pub fn look_at(
        position: Vector3<f64>,
        target: Vector3<f64>,
        focal_px: f64,
        image_px: [u32; 2],
    ) -> Result<Self, SynthError> {
        let fwd = target - position;
        if !(fwd.norm() > 0.0) {
            return Err(invalid("camera", "a camera apart from its target", "the same point"));
        }
        let fwd = fwd.normalize();
        let right = fwd.cross(&Vector3::z());
        if right.norm() < 1e-9 {
            return Err(invalid("camera elevation", "a view that is not vertical", "a vertical view"));
        }
        let right = right.normalize();
        let down = fwd.cross(&right);
        Ok(Pinhole {
            position_m: position.into(),
            rotation: [right.into(), down.into(), fwd.into()],
            focal_px,
            principal_px: [0.5 * image_px[0] as f64, 0.5 * image_px[1] as f64],
            image_px,
        })
    }

    pub fn centre(&self) -> Vector3<f64> {
        Vector3::from(self.position_m)
    }

    fn rot(&self) -> Matrix3<f64> {
        let r = &self.rotation;
        Matrix3::new(r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2], r[2][0], r[2][1], r[2][2])
    }

    /// The 3×4 projection matrix P = K·[R | −R·C].
    pub fn projection(&self) -> Matrix3x4<f64> {
        let k = Matrix3::new(
            self.focal_px,
            0.0,
            self.principal_px[0],
            0.0,
            self.focal_px,
            self.principal_px[1],
            0.0,
            0.0,
            1.0,
        );
        let r = self.rot();
        let t = -(r * self.centre());
        let mut rt = Matrix3x4::zeros();
        rt.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
        rt.set_column(3, &t);
        k * rt
    }

    /// Depth of a lab point along the optical axis, m (positive in front).
    pub fn depth(&self, p: &Vector3<f64>) -> f64 {
        (self.rot() * (p - self.centre())).z
    }

    /// Pinhole projection (u, v) in pixels; `None` behind the camera.
    pub fn project(&self, p: &Vector3<f64>) -> Option<[f64; 2]> {
        let q = self.rot() * (p - self.centre());
        (q.z > 0.0).then(|| {
            [self.principal_px[0] + self.focal_px * q.x / q.z, self.principal_px[1] + self.focal_px * q.y / q.z]
        })
    }

    /// Whether a pixel lies on the sensor.
    pub fn in_image(&self, uv: &[f64; 2]) -> bool {
        (0.0..self.image_px[0] as f64).contains(&uv[0]) && (0.0..self.image_px[1] as f64).contains(&uv[1])
    }

    /// A marker at `p` with outward normal `normal` (lab frame) faces the
    /// camera when cos(normal, p → camera) > `cos_min`; otherwise the shell
    /// hides it.
    pub fn faces(&self, p: &Vector3<f64>, normal: &Vector3<f64>, cos_min: f64) -> bool {
        let to_cam = self.centre() - p;
        normal.dot(&to_cam) > cos_min * to_cam.norm() * normal.norm()
    }

    /// The DLT coefficients of this camera, via [`dlt_from_projection`].
    pub fn dlt(&self, camera: usize) -> Result<Dlt, SynthError> {
        dlt_from_projection(&self.projection(), camera)
    }
}

/// The 11 DLT coefficients of a projection matrix: P normalised so that
/// P₃₄ = 1, L1..L11 are the other entries row-major. `camera` (1-based) is
/// only for the error, raised when the world origin is not in front of the
/// camera (P₃₄ ≤ 0 means the normalisation would flip or divide by zero).
pub fn dlt_from_projection(p: &Matrix3x4<f64>, camera: usize) -> Result<Dlt, SynthError> {
    let s = p[(2, 3)];
    let row3_norm = (p[(2, 0)].powi(2) + p[(2, 1)].powi(2) + p[(2, 2)].powi(2)).sqrt();
    if !(s > 1e-9 * row3_norm) {
        return Err(SynthError::OriginNotInFront { camera, depth_m: s / row3_norm });
    }
    let q = p / s;
    Ok(Dlt([
        q[(0, 0)],
        q[(0, 1)],
        q[(0, 2)],
        q[(0, 3)],
        q[(1, 0)],
        q[(1, 1)],
        q[(1, 2)],
        q[(1, 3)],
        q[(2, 0)],
        q[(2, 1)],
        q[(2, 2)],
    ]))
}

// ---------------------------------------------------------------------------
// Scene parameters
// ---------------------------------------------------------------------------

/// Everything about the cameras and the recording, SI. The defaults are the
/// scene of `docs/synthetic.md`: two cameras 1 m from the hover point, 90°
/// apart (azimuths ∓45° about the lab x axis, which body +x, side A, faces
/// at launch), 15° above the horizontal, 2500 px focal length on a
/// 1024×1024 sensor (about 0.4 mm per pixel at 1 m), 500 fps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneParams {
    pub fps_hz: f64,
    pub camera_distance_m: f64,
    /// Azimuth of each camera about the look-at point, rad (one per camera).
    pub camera_azimuths_rad: Vec<f64>,
    pub camera_elevation_rad: f64,
    pub look_at_m: [f64; 3],
    pub focal_px: f64,
    pub image_px: [u32; 2],
    /// Standard deviation of the Gaussian noise on u and v, px.
    pub pixel_noise_px: f64,
    /// Probability that a camera drops a frame (no marker of that frame).
    pub drop_prob: f64,
    /// Exposure time of each camera relative to the frame clock, s. The
    /// written t_s is the frame clock; camera j sees the craft at
    /// t_s + time_offsets_s[j−1].
    pub time_offsets_s: Vec<f64>,
    /// A marker is seen only when cos(outward normal, marker → camera)
    /// exceeds this (0: hidden when the normal points away from the camera).
    pub visibility_cos_min: f64,
    /// Pixel coordinates are rounded to this step, px (0: not rounded).
    pub pixel_round_px: f64,
}

impl Default for SceneParams {
    fn default() -> Self {
        let deg = std::f64::consts::PI / 180.0;
        SceneParams {
            fps_hz: 500.0,
            camera_distance_m: 1.0,
            camera_azimuths_rad: vec![-45.0 * deg, 45.0 * deg],
            camera_elevation_rad: 15.0 * deg,
            look_at_m: [0.0, 0.0, 0.065],
            focal_px: 2500.0,
            image_px: [1024, 1024],
            pixel_noise_px: 0.3,
            drop_prob: 0.01,
            time_offsets_s: vec![0.0, 2.0e-4],
            visibility_cos_min: 0.0,
            pixel_round_px: 1.0e-4,
        }
    }
}

impl SceneParams {
    /// Check the ranges of every parameter.
    pub fn validate(&self) -> Result<(), SynthError> {
        check("fps_hz", self.fps_hz, self.fps_hz > 0.0, "a positive frame rate")?;
        check("camera_distance_m", self.camera_distance_m, self.camera_distance_m > 0.0, "a positive distance")?;
        check(
            "camera_elevation_rad",
            self.camera_elevation_rad,
            self.camera_elevation_rad.abs() < 1.5,
            "an elevation below ±1.5 rad",
        )?;
        check("focal_px", self.focal_px, self.focal_px > 0.0, "a positive focal length")?;
        check("pixel_noise_px", self.pixel_noise_px, self.pixel_noise_px >= 0.0, "a non-negative noise")?;
        check("drop_prob", self.drop_prob, (0.0..1.0).contains(&self.drop_prob), "a probability in [0, 1)")?;
        check(
            "visibility_cos_min",
            self.visibility_cos_min,
            (-1.0..1.0).contains(&self.visibility_cos_min),
            "a cosine in [-1, 1)",
        )?;
        check("pixel_round_px", self.pixel_round_px, self.pixel_round_px >= 0.0, "a non-negative step")?;
        if self.camera_azimuths_rad.len() < 2 {
            return Err(invalid("camera_azimuths_rad", "at least two cameras", self.camera_azimuths_rad.len()));
        }
        if self.time_offsets_s.len() != self.camera_azimuths_rad.len() {
            return Err(invalid(
                "time_offsets_s",
                &format!("one offset per camera ({})", self.camera_azimuths_rad.len()),
                self.time_offsets_s.len(),
            ));
        }
        for (i, a) in self.camera_azimuths_rad.iter().enumerate() {
            check(&format!("camera_azimuths_rad[{i}]"), *a, true, "a finite angle")?;
        }
        let frame = 1.0 / self.fps_hz;
        for (i, o) in self.time_offsets_s.iter().enumerate() {
            check(&format!("time_offsets_s[{i}]"), *o, o.abs() < frame, "a sub-frame offset")?;
        }
        for (i, v) in self.look_at_m.iter().enumerate() {
            check(&format!("look_at_m[{i}]"), *v, true, "a finite coordinate")?;
        }
        if self.image_px[0] == 0 || self.image_px[1] == 0 {
            return Err(invalid("image_px", "a non-empty sensor", format!("{:?}", self.image_px)));
        }
        Ok(())
    }

    /// The cameras of this scene, camera j (1-based) at index j − 1.
    pub fn cameras(&self) -> Result<Vec<Pinhole>, SynthError> {
        self.validate()?;
        let target = Vector3::from(self.look_at_m);
        let (se, ce) = self.camera_elevation_rad.sin_cos();
        self.camera_azimuths_rad
            .iter()
            .map(|az| {
                let dir = Vector3::new(ce * az.cos(), ce * az.sin(), se);
                Pinhole::look_at(target + self.camera_distance_m * dir, target, self.focal_px, self.image_px)
            })
            .collect()
    }
}

// ---------------------------------------------------------------------------
// Rigid-body pose and free flight
// ---------------------------------------------------------------------------

/// The pose of the craft: centre of mass in the lab and body → lab rotation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    pub com_m: Vector3<f64>,
    pub rotation: Rotation3<f64>,
}

impl Pose {
    /// The lab position of a body-frame point, for a centre of mass at
    /// `com_body` (body frame).
    pub fn to_lab(&self, com_body: &Vector3<f64>, p_body: &Vector3<f64>) -> Vector3<f64> {
        self.com_m + self.rotation * (p_body - com_body)
    }

    /// The symmetry axis n (body +z) in the lab.
    pub fn axis(&self) -> Vector3<f64> {
        self.rotation * Vector3::z()
    }
}

/// The body → lab rotation whose axis is `n` and whose body +x stays as close
/// to lab +x as possible: the tilt about a horizontal axis from ẑ to n (the
/// minimal rotation), preceded by a roll `roll_rad` about the body axis.
pub fn rotation_from_axis(n: &Vector3<f64>, roll_rad: f64) -> Rotation3<f64> {
    let n = n.normalize();
    let tilt = Rotation3::rotation_between(&Vector3::z(), &n).unwrap_or_else(|| {
        // n = −ẑ: turn over about x.
        Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
    });
    tilt * Rotation3::from_axis_angle(&Vector3::z_axis(), roll_rad)
}

/// The full rigid-body state at one instant, lab frame, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyState {
    pub t_s: f64,
    pub com_m: Vector3<f64>,
    pub velocity_m_per_s: Vector3<f64>,
    pub rotation: Rotation3<f64>,
    /// Angular momentum about the centre of mass, N·m·s.
    pub angular_momentum: Vector3<f64>,
}

/// Mass properties and gravity for [`BodyState::advance`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertia {
    pub mass_kg: f64,
    pub transverse_kg_m2: f64,
    pub axial_kg_m2: f64,
    pub g_m_per_s2: f64,
}

impl BodyState {
    /// The exact free flight after `dt` seconds: a parabola under gravity and
    /// torque-free rotation of the axisymmetric body (see the module doc).
    pub fn advance(&self, inertia: &Inertia, dt: f64) -> BodyState {
        let g = Vector3::new(0.0, 0.0, -inertia.g_m_per_s2);
        let l = self.angular_momentum;
        let n = self.rotation * Vector3::z();
        let omega_b = l.dot(&n) * (1.0 / inertia.axial_kg_m2 - 1.0 / inertia.transverse_kg_m2);
        let precess = match Unit::try_new(l, 1e-300) {
            Some(axis) => Rotation3::from_axis_angle(&axis, l.norm() / inertia.transverse_kg_m2 * dt),
            None => Rotation3::identity(),
        };
        let spin = Rotation3::from_axis_angle(&Vector3::z_axis(), omega_b * dt);
        BodyState {
            t_s: self.t_s + dt,
            com_m: self.com_m + self.velocity_m_per_s * dt + 0.5 * g * dt * dt,
            velocity_m_per_s: self.velocity_m_per_s + g * dt,
            rotation: precess * self.rotation * spin,
            angular_momentum: l,
        }
    }

    pub fn pose(&self) -> Pose {
        Pose { com_m: self.com_m, rotation: self.rotation }
    }
}

/// One impulse at time `t_s`: Δp and ΔL (about the centre of mass), lab frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kick {
    pub t_s: f64,
    pub dp_n_s: Vector3<f64>,
    pub dl_n_m_s: Vector3<f64>,
}

/// A flight as a sequence of exact ballistic segments: the state at the
/// start and the states just after each kick, so that the pose at any time of
/// the flight is exact.
#[derive(Debug, Clone, PartialEq)]
pub struct PiecewiseFlight {
    pub inertia: Inertia,
    /// `segments[0]` is the initial state; `segments[k]` the state just after
    /// kick k (1-based), sorted by time.
    pub segments: Vec<BodyState>,
    pub t_end_s: f64,
}

impl PiecewiseFlight {
    /// Fly from `start` through `kicks` (in time order, after `start.t_s`)
    /// until `t_end_s`.
    pub fn new(inertia: Inertia, start: BodyState, kicks: &[Kick], t_end_s: f64) -> Result<Self, SynthError> {
        let mut segments = Vec::with_capacity(kicks.len() + 1);
        segments.push(start);
        for k in kicks {
            let last = segments[segments.len() - 1];
            if !(k.t_s >= last.t_s) {
                return Err(invalid("kick time", &format!("a time after {} s", last.t_s), k.t_s));
            }
            let mut s = last.advance(&inertia, k.t_s - last.t_s);
            s.t_s = k.t_s;
            s.velocity_m_per_s += k.dp_n_s / inertia.mass_kg;
            s.angular_momentum += k.dl_n_m_s;
            segments.push(s);
        }
        Ok(PiecewiseFlight { inertia, segments, t_end_s })
    }

    /// The state at time `t` (clamped to the flight's start; a time at a kick
    /// gives the state just after it).
    pub fn state_at(&self, t: f64) -> BodyState {
        let i = self.segments.partition_point(|s| s.t_s <= t).saturating_sub(1);
        let s = &self.segments[i];
        s.advance(&self.inertia, (t - s.t_s).max(0.0))
    }

    /// The state just before kick `k` (1-based), i.e. the end of segment k − 1.
    pub fn state_before_kick(&self, k: usize) -> Option<BodyState> {
        let after = self.segments.get(k)?;
        let before = self.segments.get(k - 1)?;
        Some(before.advance(&self.inertia, after.t_s - before.t_s))
    }
}

// ---------------------------------------------------------------------------
// Rendering
// ---------------------------------------------------------------------------

/// Which markers camera `cam` sees at `pose` (noise-free geometry): facing
/// the camera and on the sensor.
pub fn visible_markers(
    cam: &Pinhole,
    markers: &[Marker],
    com_body: &Vector3<f64>,
    pose: &Pose,
    cos_min: f64,
) -> Vec<(usize, [f64; 2])> {
    markers
        .iter()
        .enumerate()
        .filter_map(|(i, m)| {
            let p = pose.to_lab(com_body, &m.body_m);
            let nrm = pose.rotation * m.normal_body;
            if !cam.faces(&p, &nrm, cos_min) {
                return None;
            }
            let uv = cam.project(&p)?;
            cam.in_image(&uv).then_some((i, uv))
        })
        .collect()
}

/// Frame clock: the frames of a flight are 0..n, frame i at t = t0 + i/fps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameClock {
    pub t0_s: f64,
    pub n_frames: usize,
}

fn round_to(x: f64, step: f64) -> f64 {
    if step > 0.0 { (x / step).round() * step } else { x }
}

/// Render one flight: for every frame and camera, unless the camera dropped
/// the frame, the noisy pixels of each visible marker. Camera j sees the pose
/// at the frame time plus its offset; the row's `t_s` is the frame clock.
/// The draws come from `rng` in a fixed order (frames, then cameras, then
/// markers), so a seed gives identical output.
#[allow(clippy::too_many_arguments)]
pub fn render_flight(
    scene: &SceneParams,
    cams: &[Pinhole],
    markers: &[Marker],
    com_body: &Vector3<f64>,
    flight: u32,
    clock: FrameClock,
    pose_at: impl Fn(f64) -> Pose,
    rng: &mut ChaCha8Rng,
) -> Vec<Observation2d> {
    let mut out = Vec::new();
    for i in 0..clock.n_frames {
        let t = clock.t0_s + i as f64 / scene.fps_hz;
        let t = round_to(t, 1e-9);
        for (j, cam) in cams.iter().enumerate() {
            let dropped = rng.random::<f64>() < scene.drop_prob;
            if dropped {
                continue;
            }
            let pose = pose_at(t + scene.time_offsets_s[j]);
            for (mi, uv) in visible_markers(cam, markers, com_body, &pose, scene.visibility_cos_min) {
                let du: f64 = rng.sample(StandardNormal);
                let dv: f64 = rng.sample(StandardNormal);
                out.push(Observation2d {
                    flight,
                    frame: i as i64,
                    t_s: t,
                    camera: (j + 1) as u32,
                    marker: markers[mi].name.clone(),
                    u_px: round_to(uv[0] + scene.pixel_noise_px * du, scene.pixel_round_px),
                    v_px: round_to(uv[1] + scene.pixel_noise_px * dv, scene.pixel_round_px),
                });
            }
        }
    }
    out
}

/// A seeded generator for one purpose of one experiment: independent streams
/// for the launch draws, the laser and the rendering of each flight, so that
/// changing one (e.g. the noise) leaves the others alone.
pub fn stream(seed: u64, purpose: u64, flight: u32) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(purpose.wrapping_mul(1 << 32) + flight as u64);
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dlt_reproduces_the_pinhole() {
        let scene = SceneParams::default();
        let cams = scene.cameras().unwrap();
        for (j, cam) in cams.iter().enumerate() {
            let dlt = cam.dlt(j + 1).unwrap();
            for p in [Vector3::new(0.0, 0.0, 0.06), Vector3::new(0.03, -0.02, 0.1), Vector3::new(-0.05, 0.04, 0.0)] {
                let a = cam.project(&p).unwrap();
                let b = dlt.project(&p);
                assert!((a[0] - b.0).abs() < 1e-9 && (a[1] - b.1).abs() < 1e-9, "{a:?} {b:?}");
            }
            // The look-at point is at the principal point, 1 m away.
            let c = cam.project(&Vector3::from(scene.look_at_m)).unwrap();
            assert!((c[0] - 512.0).abs() < 1e-9 && (c[1] - 512.0).abs() < 1e-9);
            assert!((cam.depth(&Vector3::from(scene.look_at_m)) - 1.0).abs() < 1e-12);
        }
        // 90° apart: the optical axes are perpendicular in the horizontal plane.
        let f0 = Vector3::from(cams[0].rotation[2]);
        let f1 = Vector3::from(cams[1].rotation[2]);
        let h = |v: Vector3<f64>| Vector3::new(v.x, v.y, 0.0).normalize();
        assert!(h(f0).dot(&h(f1)).abs() < 1e-12);
    }

    #[test]
    fn image_up_is_lab_up() {
        let cams = SceneParams::default().cameras().unwrap();
        for cam in &cams {
            let lo = cam.project(&Vector3::new(0.0, 0.0, 0.05)).unwrap();
            let hi = cam.project(&Vector3::new(0.0, 0.0, 0.08)).unwrap();
            assert!(hi[1] < lo[1], "v grows downwards");
        }
    }

    #[test]
    fn torque_free_axis_precesses_about_l() {
        let inertia = Inertia { mass_kg: 0.07, transverse_kg_m2: 1e-4, axial_kg_m2: 1.2e-4, g_m_per_s2: 9.80665 };
        let s0 = BodyState {
            t_s: 0.0,
            com_m: Vector3::zeros(),
            velocity_m_per_s: Vector3::zeros(),
            rotation: rotation_from_axis(&Vector3::new(0.1, 0.0, 1.0), 0.3),
            angular_momentum: Vector3::new(1e-5, 2e-5, 3e-5),
        };
        let l = s0.angular_momentum;
        let n0 = s0.pose().axis();
        // Numerical derivative of R: ω = L/J_t + (L·n)(1/J_a − 1/J_t) n.
        let h = 1e-4;
        let rp = s0.advance(&inertia, h).rotation;
        let rm = s0.advance(&inertia, -h).rotation;
        let w = nalgebra::UnitQuaternion::from_rotation_matrix(&(rp * rm.inverse())).scaled_axis() / (2.0 * h);
        let want = l / 1e-4 + l.dot(&n0) * (1.0 / 1.2e-4 - 1.0 / 1e-4) * n0;
        assert!((w - want).norm() < 1e-8 * want.norm(), "{w} {want}");
        // n·L is conserved and the angular momentum J·ω equals L.
        let s = s0.advance(&inertia, 0.37);
        assert!((s.pose().axis().dot(&l) - n0.dot(&l)).abs() < 1e-18);
        // After one precession period the axis is back.
        let tp = 2.0 * std::f64::consts::PI * 1e-4 / l.norm();
        assert!((s0.advance(&inertia, tp).pose().axis() - n0).norm() < 1e-12);
    }
}
