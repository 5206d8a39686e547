//! Lens distortion per camera: the Argus/OpenCV pinhole model with radial
//! (k1, k2, k3) and tangential (p1, p2) terms, and its iterative inverse.
//!
//! DLT coefficients (DLTcal, easyWand, Argus) describe an ideal pinhole
//! camera; a real lens bends the rays first. With the normalised ideal
//! coordinates x = (u − cx)/f, y = (v − cy)/f and r² = x² + y², the lens moves
//! them to (Brown–Conrady, as OpenCV and Argus write it)
//!
//! x_d = x·(1 + k1 r² + k2 r⁴ + k3 r⁶) + 2 p1 x y + p2 (r² + 2x²),
//! y_d = y·(1 + k1 r² + k2 r⁴ + k3 r⁶) + p1 (r² + 2y²) + 2 p2 x y,
//!
//! and the recorded pixel is (f·x_d + cx, f·y_d + cy). [`LensProfile::undistort`]
//! inverts this by Newton's method from x = x_d, with the analytic Jacobian;
//! it stops when the reprojected point is within [`UNDISTORT_TOL_PX`] of the
//! recorded one and fails (never silently) when it is not within
//! [`MAX_ITERATIONS`] steps, or when the Jacobian is singular or reversed (the
//! point lies beyond the fold of a strongly barrel-distorted lens, where no
//! unique ideal point exists). The undistorted pixels are then triangulated
//! with the DLT as usual (paper §3.A).
//!
//! OpenCV's `undistortPoints` uses a fixed-point iteration with 5 steps by
//! default, which is not converged for k1 ≈ −0.3 near the image corners; the
//! reference values in `tests/data/distortion/` come from
//! `undistortPoints` with a tight convergence criterion (`scripts/opencv_undistort.py`).
//!
//! The profiles are read from `cameras.json` (`fitcoupling-cameras/1`,
//! see `docs/formats.md`) or from an Argus/DLTdv `profile.txt` by
//! [`crate::io::lens_profiles`]; a camera without a profile is taken as
//! distortion-free.
//!
//! **Pixel origin.** f, cx, cy and the coefficients are OpenCV's: origin at
//! the top-left corner of the image, v down. Tracks digitised with the
//! origin at the lower-left corner (DLTdv 5–7; DLTdv 8 flips to top-left,
//! its "Flip vertical" converting by v ↦ H − v) name their camera's
//! [`PixelOrigin::LowerLeft`] and its image height H: the lens model is then
//! applied to (u, H − v), and the result given back in the tracks' own
//! convention, so the DLT (calibrated in that convention) applies unchanged.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::tracks::Tracks;

/// The format tag of `cameras.json`.
pub const FORMAT: &str = "fitcoupling-cameras/1";
/// Convergence tolerance of the undistortion: the distance between the
/// recorded pixel and the re-distorted solution, px.
pub const UNDISTORT_TOL_PX: f64 = 1e-9;
/// Newton steps before the undistortion gives up.
pub const MAX_ITERATIONS: usize = 50;

/// Where the tracks' pixel coordinates of a camera have their origin.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PixelOrigin {
    /// OpenCV, DLTdv 8: the top-left corner, v down (the profile's own convention).
    #[default]
    TopLeft,
    /// DLTdv 5–7: the lower-left corner, v up; v_top = H − v with H = `height_px`.
    LowerLeft,
}

impl PixelOrigin {
    fn is_top_left(&self) -> bool {
        *self == PixelOrigin::TopLeft
    }
}

/// One camera's pinhole intrinsics and distortion (OpenCV order k1, k2, p1, p2, k3).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LensProfile {
    /// Camera number, 1-based (the DLT file's column).
    pub camera: u32,
    /// Focal length, px (square pixels).
    pub f_px: f64,
    /// Principal point, px.
    pub cx_px: f64,
    pub cy_px: f64,
    #[serde(default)]
    pub k1: f64,
    #[serde(default)]
    pub k2: f64,
    #[serde(default)]
    pub p1: f64,
    #[serde(default)]
    pub p2: f64,
    #[serde(default)]
    pub k3: f64,
    /// The origin of this camera's pixel coordinates in the tracks (and the DLT).
    #[serde(default, skip_serializing_if = "PixelOrigin::is_top_left")]
    pub pixel_origin: PixelOrigin,
    /// Image height, px: needed with [`PixelOrigin::LowerLeft`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub height_px: Option<f64>,
}

/// The camera profiles of a rig (`cameras.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraProfiles {
    pub format: String,
    pub cameras: Vec<LensProfile>,
}

/// Why a point cannot be undistorted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LensError {
    #[error(
        "{at}: camera {camera}: undistortion of ({u_px}, {v_px}) px did not converge (residual {residual_px:.3e} px \
         after {iterations} steps, expected < {UNDISTORT_TOL_PX:e} px): {why}; check k1..k3, p1, p2 and f of this camera"
    )]
    NoConvergence {
        at: String,
        camera: u32,
        u_px: f64,
        v_px: f64,
        residual_px: f64,
        iterations: usize,
        why: &'static str,
    },
}

impl LensProfile {
    /// No distortion: the identity map.
    pub fn ideal(camera: u32, f_px: f64, cx_px: f64, cy_px: f64) -> Self {
        LensProfile {
            camera,
            f_px,
            cx_px,
            cy_px,
            k1: 0.0,
            k2: 0.0,
            p1: 0.0,
            p2: 0.0,
            k3: 0.0,
            pixel_origin: PixelOrigin::TopLeft,
            height_px: None,
        }
    }

    /// A tracks pixel's v in the profile's top-left convention, and back (the map is its own inverse).
    fn flip(&self, v_px: f64) -> f64 {
        match (self.pixel_origin, self.height_px) {
            (PixelOrigin::LowerLeft, Some(h)) => h - v_px,
            _ => v_px,
        }
    }

    fn is_identity(&self) -> bool {
        [self.k1, self.k2, self.p1, self.p2, self.k3].iter().all(|k| *k == 0.0)
    }

    /// The lens map in normalised coordinates and its Jacobian ∂(x_d, y_d)/∂(x, y).
    fn distort_normalised(&self, x: f64, y: f64) -> ([f64; 2], [[f64; 2]; 2]) {
        let (k1, k2, k3, p1, p2) = (self.k1, self.k2, self.k3, self.p1, self.p2);
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        // d(radial)/d(r²)
        let dr = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2);
        let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
        let j = [
            [radial + 2.0 * x * x * dr + 2.0 * p1 * y + 6.0 * p2 * x, 2.0 * x * y * dr + 2.0 * p1 * x + 2.0 * p2 * y],
            [2.0 * x * y * dr + 2.0 * p1 * x + 2.0 * p2 * y, radial + 2.0 * y * y * dr + 6.0 * p1 * y + 2.0 * p2 * x],
        ];
        ([xd, yd], j)
    }

    /// Where the lens puts an ideal pixel (u, v): the recorded pixel.
    /// Both in the tracks' pixel convention ([`PixelOrigin`]).
    pub fn distort(&self, u_px: f64, v_px: f64) -> (f64, f64) {
        let v_px = self.flip(v_px);
        let ([xd, yd], _) = self.distort_normalised((u_px - self.cx_px) / self.f_px, (v_px - self.cy_px) / self.f_px);
        (self.f_px * xd + self.cx_px, self.flip(self.f_px * yd + self.cy_px))
    }

    /// The ideal pixel that the lens recorded at (u, v), by Newton's method.
    /// `at` names the input (file, row, column) in the error. Both in the
    /// tracks' pixel convention ([`PixelOrigin`]).
    pub fn undistort(&self, u_px: f64, v_px: f64, at: impl FnOnce() -> String) -> Result<(f64, f64), LensError> {
        if self.is_identity() || !(u_px.is_finite() && v_px.is_finite()) {
            return Ok((u_px, v_px));
        }
        let (u, v) = self.undistort_top_left(u_px, self.flip(v_px), at)?;
        Ok((u, self.flip(v)))
    }

    fn undistort_top_left(&self, u_px: f64, v_px: f64, at: impl FnOnce() -> String) -> Result<(f64, f64), LensError> {
        let f = self.f_px;
        let target = [(u_px - self.cx_px) / f, (v_px - self.cy_px) / f];
        let tol = UNDISTORT_TOL_PX / f;
        let mut p = target;
        let mut residual = f64::INFINITY;
        let fail = |why, residual: f64, iterations, at: String| LensError::NoConvergence {
            at,
            camera: self.camera,
            u_px,
            v_px,
            residual_px: residual * f,
            iterations,
            why,
        };
        for it in 0..=MAX_ITERATIONS {
            let (d, j) = self.distort_normalised(p[0], p[1]);
            let e = [d[0] - target[0], d[1] - target[1]];
            residual = e[0].hypot(e[1]);
            let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
            if !(residual.is_finite() && det.is_finite()) {
                return Err(fail("the iteration diverged", residual, it, at()));
            }
            if det <= 1e-9 {
                return Err(fail(
                    "the lens map folds over here (Jacobian not positive): the point lies beyond the profile's valid radius",
                    residual,
                    it,
                    at(),
                ));
            }
            if residual <= tol {
                return Ok((f * p[0] + self.cx_px, f * p[1] + self.cy_px));
            }
            if it == MAX_ITERATIONS {
                break;
            }
            p[0] -= (j[1][1] * e[0] - j[0][1] * e[1]) / det;
            p[1] -= (-j[1][0] * e[0] + j[0][0] * e[1]) / det;
        }
        Err(fail("too many steps", residual, MAX_ITERATIONS, at()))
    }
}

impl CameraProfiles {
    pub fn new(cameras: Vec<LensProfile>) -> Self {
        CameraProfiles { format: FORMAT.into(), cameras }
    }

    /// The profile of camera `camera` (1-based), if any.
    pub fn get(&self, camera: u32) -> Option<&LensProfile> {
        self.cameras.iter().find(|c| c.camera == camera)
    }

    /// Undistort every 2D observation in place (3D tracks are left alone).
    /// `source` names the tracks file in errors.
    pub fn undistort_tracks(&self, tracks: &mut Tracks, source: &Path) -> Result<(), LensError> {
        let Tracks::Image(obs) = tracks else { return Ok(()) };
        for o in obs.iter_mut() {
            if let Some(p) = self.get(o.camera) {
                let (u, v) = p.undistort(o.u_px, o.v_px, || {
                    format!(
                        "{}: flight {}, frame {}, camera {}, marker {:?}, fields u_px/v_px",
                        source.display(),
                        o.flight,
                        o.frame,
                        o.camera,
                        o.marker
                    )
                })?;
                o.u_px = u;
                o.v_px = v;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lens() -> LensProfile {
        LensProfile {
            camera: 2,
            f_px: 1200.0,
            cx_px: 640.0,
            cy_px: 512.0,
            k1: -0.3,
            k2: 0.1,
            p1: 1e-3,
            p2: -5e-4,
            k3: -0.01,
            pixel_origin: PixelOrigin::TopLeft,
            height_px: None,
        }
    }

    #[test]
    fn a_lower_left_camera_is_undistorted_in_its_own_convention() {
        // The same lens, with the tracks digitised from the lower-left corner of a 1024 px high image.
        let h = 1024.0;
        let top = lens();
        let low = LensProfile { pixel_origin: PixelOrigin::LowerLeft, height_px: Some(h), ..top };
        for (u, v) in [(100.0, 80.0), (640.0, 512.0), (1100.0, 950.0)] {
            let (ud, vd) = top.distort(u, v);
            let (lu, lv) = low.distort(u, h - v);
            assert!((lu - ud).abs() < 1e-12 && (lv - (h - vd)).abs() < 1e-9, "({lu}, {lv}) vs ({ud}, {})", h - vd);
            let (bu, bv) = low.undistort(lu, lv, String::new).unwrap();
            assert!((bu - u).abs() < 1e-8 && (bv - (h - v)).abs() < 1e-8, "({bu}, {bv})");
        }
    }

    #[test]
    fn undistort_inverts_distort() {
        let l = lens();
        for (u, v) in [(640.0, 512.0), (100.0, 50.0), (1200.0, 1000.0), (700.3, 20.0)] {
            let (ud, vd) = l.distort(u, v);
            let (ui, vi) = l.undistort(ud, vd, String::new).unwrap();
            assert!((ui - u).abs() < 1e-8 && (vi - v).abs() < 1e-8, "{u} {v} → {ui} {vi}");
        }
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let l = lens();
        let (x, y) = (0.31, -0.22);
        let (_, j) = l.distort_normalised(x, y);
        let h = 1e-7;
        for (k, (dx, dy)) in [(h, 0.0), (0.0, h)].into_iter().enumerate() {
            let (a, _) = l.distort_normalised(x + dx, y + dy);
            let (b, _) = l.distort_normalised(x - dx, y - dy);
            for (i, ji) in j.iter().enumerate() {
                assert!(((a[i] - b[i]) / (2.0 * h) - ji[k]).abs() < 1e-7, "{i}{k}");
            }
        }
    }

    #[test]
    fn a_point_beyond_the_fold_is_an_error_not_a_guess() {
        // k1 = −0.3 alone: r_d = r(1 − 0.3 r²) peaks at r = 1/√0.9 with r_d ≈ 0.703;
        // a recorded radius of 0.8 has no ideal point.
        let l = LensProfile { k2: 0.0, k3: 0.0, p1: 0.0, p2: 0.0, ..lens() };
        let e = l.undistort(640.0 + 0.8 * 1200.0, 512.0, || "xypts.csv: row 3, column pt1_cam2_X".into()).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("xypts.csv: row 3, column pt1_cam2_X") && msg.contains("camera 2"), "{msg}");
        // Just inside the peak it converges.
        assert!(l.undistort(640.0 + 0.69 * 1200.0, 512.0, String::new).is_ok());
    }
}
