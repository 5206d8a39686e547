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
//! see `docs/formats.md`) or from an Argus/DLTdv `profile.txt`; a camera
//! without a profile is taken as distortion-free.
//!
//! **Pixel origin.** f, cx, cy and the coefficients are OpenCV's: origin at
//! the top-left corner of the image, v down. Tracks digitised with the
//! origin at the lower-left corner (DLTdv 5–7; DLTdv 8 flips to top-left,
//! its "Flip vertical" converting by v ↦ H − v) name their camera's
//! [`PixelOrigin::LowerLeft`] and its image height H: the lens model is then
//! applied to (u, H − v), and the result given back in the tracks' own
//! convention, so the DLT (calibrated in that convention) applies unchanged.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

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

/// Why a profile is unusable or a point cannot be undistorted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DistortionError {
    #[error("{path}: cannot read: {message}")]
    Read { path: PathBuf, message: String },
    #[error("{path}: {json_path}: {message}")]
    Parse { path: PathBuf, json_path: String, message: String },
    #[error("{path}: line {line}, column {column}: expected {expected}, found {found:?}")]
    Profile { path: PathBuf, line: usize, column: usize, expected: &'static str, found: String },
    #[error("{path}: $.format: expected {FORMAT:?}, found {found:?}")]
    Format { path: PathBuf, found: String },
    #[error("{path}: $.cameras[{index}].{field}: expected {expected}, found {value}")]
    Field { path: PathBuf, index: usize, field: &'static str, expected: &'static str, value: f64 },
    #[error(
        "{path}: $.cameras[{index}].height_px: camera {camera} has pixel_origin lower-left; expected its image height \
         in px (v from the top = height_px − v)"
    )]
    NeedHeight { path: PathBuf, index: usize, camera: u32 },
    #[error("{path}: $.cameras[{index}]: camera {camera} has a profile already")]
    DuplicateCamera { path: PathBuf, index: usize, camera: u32 },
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
    pub fn undistort(&self, u_px: f64, v_px: f64, at: impl FnOnce() -> String) -> Result<(f64, f64), DistortionError> {
        if self.is_identity() || !(u_px.is_finite() && v_px.is_finite()) {
            return Ok((u_px, v_px));
        }
        let (u, v) = self.undistort_top_left(u_px, self.flip(v_px), at)?;
        Ok((u, self.flip(v)))
    }

    fn undistort_top_left(
        &self,
        u_px: f64,
        v_px: f64,
        at: impl FnOnce() -> String,
    ) -> Result<(f64, f64), DistortionError> {
        let f = self.f_px;
        let target = [(u_px - self.cx_px) / f, (v_px - self.cy_px) / f];
        let tol = UNDISTORT_TOL_PX / f;
        let mut p = target;
        let mut residual = f64::INFINITY;
        let fail = |why, residual: f64, iterations, at: String| DistortionError::NoConvergence {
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
    pub fn undistort_tracks(&self, tracks: &mut Tracks, source: &Path) -> Result<(), DistortionError> {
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

    /// Check the fields: f > 0, everything finite, one profile per camera.
    pub fn validate(&self, path: &Path) -> Result<(), DistortionError> {
        if self.format != FORMAT {
            return Err(DistortionError::Format { path: path.into(), found: self.format.clone() });
        }
        let mut seen = BTreeMap::new();
        for (index, c) in self.cameras.iter().enumerate() {
            let bad =
                |field, expected, value| DistortionError::Field { path: path.into(), index, field, expected, value };
            if c.camera == 0 {
                return Err(bad("camera", "a camera number ≥ 1", 0.0));
            }
            if !(c.f_px.is_finite() && c.f_px > 0.0) {
                return Err(bad("f_px", "a finite positive focal length in px", c.f_px));
            }
            for (field, v) in [
                ("cx_px", c.cx_px),
                ("cy_px", c.cy_px),
                ("k1", c.k1),
                ("k2", c.k2),
                ("p1", c.p1),
                ("p2", c.p2),
                ("k3", c.k3),
            ] {
                if !v.is_finite() {
                    return Err(bad(field, "a finite number", v));
                }
            }
            match (c.pixel_origin, c.height_px) {
                (_, Some(h)) if !(h.is_finite() && h > 0.0) => {
                    return Err(bad("height_px", "a finite positive image height in px", h));
                }
                (PixelOrigin::LowerLeft, None) => {
                    return Err(DistortionError::NeedHeight { path: path.into(), index, camera: c.camera });
                }
                _ => {}
            }
            if seen.insert(c.camera, index).is_some() {
                return Err(DistortionError::DuplicateCamera { path: path.into(), index, camera: c.camera });
            }
        }
        Ok(())
    }
}

/// Parse and validate `cameras.json` from text; `path` names it in errors.
pub fn parse_cameras(path: &Path, text: &str) -> Result<CameraProfiles, DistortionError> {
    let de = &mut serde_json::Deserializer::from_str(text);
    let c: CameraProfiles = serde_path_to_error::deserialize(de).map_err(|e| {
        let p = e.path().to_string();
        let json_path = if p == "." { "$".to_string() } else { format!("$.{p}") };
        DistortionError::Parse { path: path.into(), json_path, message: e.into_inner().to_string() }
    })?;
    c.validate(path)?;
    Ok(c)
}

/// Parse an Argus/DLTdv camera profile (`*profile.txt`): one line per
/// camera, 12 numbers separated by spaces or commas:
/// `camera f w h cx cy AR k1 k2 t1 t2 k3` (t1, t2 = OpenCV's p1, p2; w, h and
/// the aspect ratio AR are not used: square pixels, as DLTdv reads it).
pub fn parse_argus_profile(path: &Path, text: &str) -> Result<CameraProfiles, DistortionError> {
    let mut cams = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let cells: Vec<&str> = line.split(|c: char| c == ',' || c.is_whitespace()).filter(|c| !c.is_empty()).collect();
        if cells.is_empty() || cells[0].starts_with('#') {
            continue;
        }
        let bad = |column: usize, expected, found: &str| DistortionError::Profile {
            path: path.into(),
            line: i + 1,
            column,
            expected,
            found: found.to_string(),
        };
        if cells.len() != 12 {
            return Err(bad(cells.len().min(12) + 1, "12 numbers: camera f w h cx cy AR k1 k2 t1 t2 k3", line.trim()));
        }
        let mut v = [0.0; 12];
        for (k, c) in cells.iter().enumerate() {
            v[k] = c.parse::<f64>().ok().filter(|x| x.is_finite()).ok_or_else(|| bad(k + 1, "a finite number", c))?;
        }
        if !(v[0] >= 1.0 && v[0].fract() == 0.0) {
            return Err(bad(1, "a camera number ≥ 1", cells[0]));
        }
        cams.push(LensProfile {
            camera: v[0] as u32,
            f_px: v[1],
            cx_px: v[4],
            cy_px: v[5],
            k1: v[7],
            k2: v[8],
            p1: v[9],
            p2: v[10],
            k3: v[11],
            pixel_origin: PixelOrigin::TopLeft,
            height_px: None,
        });
    }
    let c = CameraProfiles::new(cams);
    c.validate(path)?;
    Ok(c)
}

/// Read and validate lens profiles: `cameras.json` (`fitcoupling-cameras/1`),
/// or an Argus/DLTdv `profile.txt` (any file not starting with `{`).
pub fn read_cameras(path: &Path) -> Result<CameraProfiles, DistortionError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| DistortionError::Read { path: path.into(), message: e.to_string() })?;
    if text.trim_start().starts_with('{') { parse_cameras(path, &text) } else { parse_argus_profile(path, &text) }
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
        // Read from cameras.json; lower-left needs the height.
        let j = r#"{"format":"fitcoupling-cameras/1","cameras":[{"camera":1,"f_px":1000,"cx_px":640,"cy_px":512,"k1":-0.2,"pixel_origin":"lower-left","height_px":1024}]}"#;
        let c = parse_cameras(Path::new("cameras.json"), j).unwrap();
        assert_eq!((c.cameras[0].pixel_origin, c.cameras[0].height_px), (PixelOrigin::LowerLeft, Some(1024.0)));
        let e =
            parse_cameras(Path::new("cameras.json"), &j.replace(r#","height_px":1024"#, "")).unwrap_err().to_string();
        assert!(e.contains("$.cameras[0].height_px") && e.contains("lower-left"), "{e}");
        let e = parse_cameras(Path::new("cameras.json"), &j.replace("lower-left", "bottom")).unwrap_err().to_string();
        assert!(e.contains("pixel_origin") && e.contains("top-left"), "{e}");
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

    #[test]
    fn argus_profiles_are_read() {
        let text = "1 1500 1280 1024 640 512 1 -0.3 0.1 0.001 -0.002 0.01\n2,1400,1280,1024,630,500,1,-0.2,0,0,0,0\n";
        let c = parse_argus_profile(Path::new("profile.txt"), text).unwrap();
        assert_eq!(
            c.get(1),
            Some(&LensProfile {
                camera: 1,
                f_px: 1500.0,
                cx_px: 640.0,
                cy_px: 512.0,
                k1: -0.3,
                k2: 0.1,
                p1: 0.001,
                p2: -0.002,
                k3: 0.01,
                pixel_origin: PixelOrigin::TopLeft,
                height_px: None,
            })
        );
        assert_eq!(c.get(2).unwrap().cy_px, 500.0);
        let e = parse_argus_profile(Path::new("profile.txt"), "1 1500 1280 1024 640 x 1 0 0 0 0 0\n").unwrap_err();
        assert_eq!(e.to_string(), "profile.txt: line 1, column 6: expected a finite number, found \"x\"");
        let e = parse_argus_profile(Path::new("p.txt"), "\n1 1500 1280\n").unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("12 numbers"), "{e}");
    }

    #[test]
    fn profiles_are_checked() {
        let ok =
            r#"{"format":"fitcoupling-cameras/1","cameras":[{"camera":1,"f_px":1000,"cx_px":1,"cy_px":2,"k1":-0.3}]}"#;
        let c = parse_cameras(Path::new("cameras.json"), ok).unwrap();
        assert_eq!(c.get(1).unwrap().k1, -0.3);
        assert_eq!(c.get(1).unwrap().k2, 0.0);
        let bad = ok.replace("1000", "-1");
        let e = parse_cameras(Path::new("cameras.json"), &bad).unwrap_err().to_string();
        assert!(e.contains("$.cameras[0].f_px"), "{e}");
        let bad = ok.replace("\"k1\"", "\"kk\"");
        let e = parse_cameras(Path::new("cameras.json"), &bad).unwrap_err().to_string();
        assert!(e.contains("cameras.json: $.cameras[0]") && e.contains("kk"), "{e}");
        let bad = ok.replace("cameras/1", "cameras/9");
        assert!(matches!(parse_cameras(Path::new("c"), &bad), Err(DistortionError::Format { .. })));
    }
}
