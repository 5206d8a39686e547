//! Cameras as 11-parameter DLT calibrations (paper §3.A: the stereoscopic
//! 500 fps view of the tracking markers).
//!
//! A camera maps a lab point (x, y, z) in metres to pixels:
//!
//! u = (L1x+L2y+L3z+L4)/(L9x+L10y+L11z+1),
//! v = (L5x+L6y+L7z+L8)/(L9x+L10y+L11z+1).
//!
//! These are the 3×4 projection matrix P = K·[R | −R·C] of a pinhole camera,
//! scaled so that P₃₄ = 1; L1..L11 are the other eleven entries, row-major.
//! [`Dlt::from_pinhole`] and [`Dlt::look_at`] build them from a camera's
//! centre, orientation, focal length and principal point, for synthetic data
//! and tests. [`lens`] holds the per-camera lens profiles (intrinsics and
//! distortion) and their undistortion. The files are read and written by
//! [`crate::io::dltdv`] (DLT coefficients) and [`crate::io::lens_profiles`] (lens
//! profiles).

pub mod lens;

use nalgebra::{Matrix2x3, Matrix3, Matrix3x4, Rotation3, Vector3};

/// One camera's 11 DLT coefficients L1..L11 (index 0..10).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dlt(pub [f64; 11]);

/// Why a camera or a rig cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CameraError {
    #[error("{field}: expected a finite number, found {value}")]
    NotFinite { field: String, value: f64 },
    #[error("focal length: expected a finite positive number of pixels, found {focal_px}")]
    BadFocal { focal_px: f64 },
    #[error(
        "the lab origin lies in the camera's focal plane (depth {depth_m} m): P34 = 0 cannot be normalised to 1; \
         move the origin or the camera"
    )]
    OriginInFocalPlane { depth_m: f64 },
    #[error("look-at: the camera looks along its up vector, or at itself")]
    DegenerateLookAt,
    #[error("DLT coefficients: expected 11 rows (L1..L11), found {rows}")]
    WrongRows { rows: usize },
    #[error("DLT coefficients: row {row} has {found} columns, expected {expected} (one per camera, like row 1)")]
    RaggedRow { row: usize, found: usize, expected: usize },
    #[error("DLT coefficients: no cameras (zero columns)")]
    NoCameras,
    #[error("DLT coefficients: L{row} of camera {camera} is not finite ({value})")]
    NonFiniteCoefficient { row: usize, camera: usize, value: f64 },
}

impl Dlt {
    /// The DLT of a pinhole camera with centre `centre_m` (lab frame, m),
    /// orientation `world_to_camera` (rows: the camera's x (image right),
    /// y (image down) and z (optical axis, forward) in lab coordinates),
    /// focal length `focal_px` (pixels) and principal point `principal_px`
    /// (u₀, v₀), square pixels and no skew.
    ///
    /// P = K·[R | −R·C] with K = [[f, 0, u₀], [0, f, v₀], [0, 0, 1]], divided
    /// by P₃₄ = −r₃·C (the depth of the lab origin along the optical axis),
    /// so P₃₄ = 1; L1..L11 are P₁₁, P₁₂, P₁₃, P₁₄, P₂₁, …, P₃₃.
    pub fn from_pinhole(
        centre_m: Vector3<f64>,
        world_to_camera: Rotation3<f64>,
        focal_px: f64,
        principal_px: [f64; 2],
    ) -> Result<Dlt, CameraError> {
        if !(focal_px.is_finite() && focal_px > 0.0) {
            return Err(CameraError::BadFocal { focal_px });
        }
        for (i, v) in centre_m.iter().enumerate() {
            finite(&format!("centre_m[{i}]"), *v)?;
        }
        finite("principal_px[0]", principal_px[0])?;
        finite("principal_px[1]", principal_px[1])?;
        let r: Matrix3<f64> = *world_to_camera.matrix();
        for v in r.iter() {
            finite("world_to_camera", *v)?;
        }
        let k = Matrix3::new(focal_px, 0.0, principal_px[0], 0.0, focal_px, principal_px[1], 0.0, 0.0, 1.0);
        let t = -(r * centre_m);
        let mut rt = Matrix3x4::zeros();
        rt.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
        rt.set_column(3, &t);
        let p = k * rt;
        let depth = p[(2, 3)];
        // Relative to the camera's distance from the origin, so that the check is scale-free.
        if depth == 0.0 || depth.abs() <= 1e-12 * centre_m.norm() {
            return Err(CameraError::OriginInFocalPlane { depth_m: depth });
        }
        let p = p / depth;
        let mut l = [0.0; 11];
        for (i, li) in l.iter_mut().enumerate() {
            *li = p[(i / 4, i % 4)];
        }
        Ok(Dlt(l))
    }

    /// A pinhole camera at `centre_m` looking at `target_m`, with the image's
    /// "up" (−v) as close to `up` as possible; see [`Dlt::from_pinhole`].
    pub fn look_at(
        centre_m: Vector3<f64>,
        target_m: Vector3<f64>,
        up: Vector3<f64>,
        focal_px: f64,
        principal_px: [f64; 2],
    ) -> Result<Dlt, CameraError> {
        let forward = target_m - centre_m;
        let right = forward.cross(&up);
        if !(forward.norm() > 0.0 && right.norm() > 1e-12 * forward.norm() * up.norm()) {
            return Err(CameraError::DegenerateLookAt);
        }
        let z = forward.normalize();
        let x = right.normalize();
        let y = z.cross(&x);
        let r = Matrix3::from_rows(&[x.transpose(), y.transpose(), z.transpose()]);
        Dlt::from_pinhole(centre_m, Rotation3::from_matrix_unchecked(r), focal_px, principal_px)
    }

    /// The denominator w = L9x + L10y + L11z + 1 (the point's depth relative
    /// to the lab origin's depth).
    #[inline]
    pub fn w(&self, p: &Vector3<f64>) -> f64 {
        let l = &self.0;
        l[8] * p.x + l[9] * p.y + l[10] * p.z + 1.0
    }

    /// Project a lab point (m) to pixel coordinates (u, v).
    #[inline]
    pub fn project(&self, p: &Vector3<f64>) -> (f64, f64) {
        let l = &self.0;
        let w = self.w(p);
        ((l[0] * p.x + l[1] * p.y + l[2] * p.z + l[3]) / w, (l[4] * p.x + l[5] * p.y + l[6] * p.z + l[7]) / w)
    }

    /// ∂(u, v)/∂(x, y, z) at `p`, px/m.
    #[inline]
    pub fn project_jacobian(&self, p: &Vector3<f64>) -> Matrix2x3<f64> {
        let l = &self.0;
        let w = self.w(p);
        let (u, v) = self.project(p);
        Matrix2x3::new(
            (l[0] - l[8] * u) / w,
            (l[1] - l[9] * u) / w,
            (l[2] - l[10] * u) / w,
            (l[4] - l[8] * v) / w,
            (l[5] - l[9] * v) / w,
            (l[6] - l[10] * v) / w,
        )
    }
}

fn finite(field: &str, value: f64) -> Result<(), CameraError> {
    if value.is_finite() { Ok(()) } else { Err(CameraError::NotFinite { field: field.into(), value }) }
}

/// A calibrated rig: camera j (1-based) is `cameras[j - 1]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Rig {
    pub cameras: Vec<Dlt>,
}

impl Rig {
    pub fn new(cameras: Vec<Dlt>) -> Self {
        Rig { cameras }
    }

    /// The camera with 1-based number `j`.
    pub fn camera(&self, j: u32) -> Option<&Dlt> {
        (j as usize).checked_sub(1).and_then(|i| self.cameras.get(i))
    }

    pub fn n_cameras(&self) -> usize {
        self.cameras.len()
    }

    /// A rig from the DLT coefficient file's layout: 11 rows (L1..L11), one
    /// column per camera (column j is camera j + 1). Checks the shape and
    /// that every coefficient is finite.
    pub fn from_rows(rows: &[Vec<f64>]) -> Result<Rig, CameraError> {
        if rows.len() != 11 {
            return Err(CameraError::WrongRows { rows: rows.len() });
        }
        let n = rows[0].len();
        if n == 0 {
            return Err(CameraError::NoCameras);
        }
        for (i, r) in rows.iter().enumerate() {
            if r.len() != n {
                return Err(CameraError::RaggedRow { row: i + 1, found: r.len(), expected: n });
            }
        }
        let mut cameras = Vec::with_capacity(n);
        #[allow(clippy::needless_range_loop)]
        for j in 0..n {
            let mut l = [0.0; 11];
            for (i, li) in l.iter_mut().enumerate() {
                let value = rows[i][j];
                if !value.is_finite() {
                    return Err(CameraError::NonFiniteCoefficient { row: i + 1, camera: j + 1, value });
                }
                *li = value;
            }
            cameras.push(Dlt(l));
        }
        Ok(Rig { cameras })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pinhole_dlt_reproduces_the_pinhole_projection() {
        let c = Vector3::new(1.0, -0.2, 0.3);
        let dlt = Dlt::look_at(c, Vector3::new(0.0, 0.0, 0.1), Vector3::z(), 2000.0, [512.0, 384.0]).unwrap();
        // The target projects to the principal point.
        let (u, v) = dlt.project(&Vector3::new(0.0, 0.0, 0.1));
        assert!((u - 512.0).abs() < 1e-9 && (v - 384.0).abs() < 1e-9, "{u} {v}");
        // A point by hand: camera frame coordinates, then K.
        let z = (Vector3::new(0.0, 0.0, 0.1) - c).normalize();
        let x = z.cross(&Vector3::z()).normalize();
        let y = z.cross(&x);
        let p = Vector3::new(0.05, 0.02, 0.2);
        let d = p - c;
        let (xc, yc, zc) = (x.dot(&d), y.dot(&d), z.dot(&d));
        let (u, v) = dlt.project(&p);
        assert!((u - (2000.0 * xc / zc + 512.0)).abs() < 1e-9);
        assert!((v - (2000.0 * yc / zc + 384.0)).abs() < 1e-9);
        // Image up (−v) is lab up: a higher point has a smaller v.
        assert!(dlt.project(&Vector3::new(0.0, 0.0, 0.2)).1 < 384.0);
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let dlt =
            Dlt::look_at(Vector3::new(0.0, -1.0, 0.1), Vector3::zeros(), Vector3::z(), 1500.0, [0.0, 0.0]).unwrap();
        let p = Vector3::new(0.03, 0.01, -0.02);
        let j = dlt.project_jacobian(&p);
        let h = 1e-6;
        for k in 0..3 {
            let mut a = p;
            let mut b = p;
            a[k] += h;
            b[k] -= h;
            let (ua, va) = dlt.project(&a);
            let (ub, vb) = dlt.project(&b);
            assert!(((ua - ub) / (2.0 * h) - j[(0, k)]).abs() < 1e-5);
            assert!(((va - vb) / (2.0 * h) - j[(1, k)]).abs() < 1e-5);
        }
    }

    #[test]
    fn bad_cameras_and_rigs_are_rejected() {
        assert!(matches!(
            Dlt::look_at(Vector3::zeros(), Vector3::x(), Vector3::z(), 100.0, [0.0; 2]),
            Err(CameraError::OriginInFocalPlane { .. })
        ));
        assert!(matches!(
            Dlt::look_at(Vector3::x(), Vector3::zeros(), Vector3::x(), 100.0, [0.0; 2]),
            Err(CameraError::DegenerateLookAt)
        ));
        assert!(matches!(
            Dlt::look_at(Vector3::x(), Vector3::zeros(), Vector3::z(), -1.0, [0.0; 2]),
            Err(CameraError::BadFocal { .. })
        ));
        assert_eq!(Rig::from_rows(&vec![vec![1.0; 2]; 10]), Err(CameraError::WrongRows { rows: 10 }));
        let mut rows = vec![vec![1.0; 2]; 11];
        rows[4] = vec![1.0];
        assert_eq!(Rig::from_rows(&rows), Err(CameraError::RaggedRow { row: 5, found: 1, expected: 2 }));
        rows[4] = vec![1.0, f64::NAN];
        assert!(matches!(Rig::from_rows(&rows), Err(CameraError::NonFiniteCoefficient { row: 5, camera: 2, .. })));
        rows[4] = vec![5.0, 6.0];
        let rig = Rig::from_rows(&rows).unwrap();
        assert_eq!(rig.n_cameras(), 2);
        assert_eq!(rig.camera(2).unwrap().0[4], 6.0);
        assert!(rig.camera(0).is_none() && rig.camera(3).is_none());
    }
}
