//! The scene of a synthetic experiment: the paraboloid shell and its
//! markers, the cameras as ideal pinholes (and their DLT coefficients), and
//! the scene parameters.

use nalgebra::{Matrix3, Matrix3x4, Rotation3, Vector3};
use serde::{Deserialize, Serialize};

use super::{SynthError, check, invalid};
use crate::camera::Dlt;
use crate::craft::Craft;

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
        if fwd.norm().is_nan() || fwd.norm() <= 0.0 {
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

    /// The same camera in a frame rotated by `r` (points map as x' = r·x):
    /// the projections of r·x equal those of x.
    pub fn rotated(&self, r: &Rotation3<f64>) -> Pinhole {
        let row = |i: usize| -> [f64; 3] { (r * Vector3::from(self.rotation[i])).into() };
        Pinhole { position_m: (r * self.centre()).into(), rotation: [row(0), row(1), row(2)], ..self.clone() }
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

    /// The DLT coefficients of this camera ([`Dlt::from_pinhole`]: P = K·[R | −R·C]
    /// scaled to P₃₄ = 1, L1..L11 the other entries row-major); `camera`
    /// (1-based) names it in the error.
    pub fn dlt(&self, camera: usize) -> Result<Dlt, SynthError> {
        let r = Rotation3::from_matrix_unchecked(self.rot());
        Dlt::from_pinhole(self.centre(), r, self.focal_px, self.principal_px)
            .map_err(|e| SynthError::Camera { camera, message: e.to_string() })
    }
}

// ---------------------------------------------------------------------------
// Scene parameters
// ---------------------------------------------------------------------------

/// Everything about the cameras and the recording, SI. The defaults are the
/// scene of `docs/synthetic.md`: two cameras 1 m from the hover point, 90°
/// apart (azimuths ∓45° about the lab x axis, which body +x, side A, faces
/// at launch), 15° above the horizontal, 5000 px focal length on a
/// 1024×1024 sensor (0.2 mm per pixel at 1 m, a 100 mm lens on 20 µm pixels), 500 fps.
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
    /// Radial lens distortion k1 of every camera (OpenCV/Argus model, about
    /// the principal point, f = `focal_px`), applied to the rendered pixels;
    /// `None`: ideal pinhole cameras. See [`super::lens_profiles`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lens_k1: Option<f64>,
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
            focal_px: 5000.0,
            image_px: [1024, 1024],
            pixel_noise_px: 0.3,
            drop_prob: 0.01,
            time_offsets_s: vec![0.0, 2.0e-4],
            visibility_cos_min: 0.0,
            pixel_round_px: 1.0e-4,
            lens_k1: None,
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
}
