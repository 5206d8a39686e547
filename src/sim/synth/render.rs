//! Rendering: the noisy, rounded pixel tracks of the visible markers that
//! the cameras record of a flight, and the seeded random streams.

use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use super::scene::{Marker, Pinhole, SceneParams};
use crate::camera::lens::{CameraProfiles, LensProfile};
use crate::sim::state::BodyPose;
use crate::tracks::Observation2d;

// ---------------------------------------------------------------------------
// Rendering
// ---------------------------------------------------------------------------

/// Which markers camera `cam` sees at `pose` (noise-free geometry): facing
/// the camera and on the sensor.
pub fn visible_markers(
    cam: &Pinhole,
    markers: &[Marker],
    com_body: &Vector3<f64>,
    pose: &BodyPose,
    cos_min: f64,
) -> Vec<(usize, [f64; 2])> {
    markers
        .iter()
        .enumerate()
        .filter_map(|(i, m)| {
            let p = pose.to_lab(com_body, &m.body_m);
            let nrm = pose.orientation * m.normal_body;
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

/// `x` rounded to a multiple of `step`; for steps 10⁻ⁿ the result is the
/// double nearest the decimal, so it prints short (512.1234, not
/// 512.1234000000001).
pub(super) fn round_to(x: f64, step: f64) -> f64 {
    if step.is_nan() || step <= 0.0 {
        return x;
    }
    let inv = 1.0 / step;
    if inv >= 1.0 && (inv - inv.round()).abs() < 1e-9 * inv {
        (x * inv.round()).round() / inv.round()
    } else {
        (x / step).round() * step
    }
}

/// The lens profiles of the scene's cameras (`cameras.json` of a synthetic
/// experiment) when it renders with distortion: k1 = `lens_k1`, f =
/// `focal_px`, principal point at the image centre (as [`Pinhole`]'s).
pub fn lens_profiles(scene: &SceneParams) -> Option<CameraProfiles> {
    let k1 = scene.lens_k1?;
    let (cx, cy) = (0.5 * scene.image_px[0] as f64, 0.5 * scene.image_px[1] as f64);
    Some(CameraProfiles::new(
        (1..=scene.camera_azimuths_rad.len() as u32)
            .map(|c| LensProfile { k1, ..LensProfile::ideal(c, scene.focal_px, cx, cy) })
            .collect(),
    ))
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
    pose_at: impl Fn(f64) -> BodyPose,
    rng: &mut ChaCha8Rng,
) -> Vec<Observation2d> {
    let lens = lens_profiles(scene);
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
                let uv = lens.as_ref().map_or(uv, |l| {
                    let (u, v) = l.cameras[j].distort(uv[0], uv[1]);
                    [u, v]
                });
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
