//! Lens profiles (camera intrinsics and distortion,
//! [`crate::camera::lens`]): `cameras.json` (`fitcoupling-cameras/1`, see
//! `docs/formats.md`) read, checked and written, and the Argus/DLTdv
//! `profile.txt` read.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::camera::lens::{CameraProfiles, FORMAT, LensProfile, PixelOrigin};
use crate::io::json::{JsonError, write_json};

/// Why a lens-profile file cannot be read or is not valid.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LensProfilesError {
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
}

/// Check the profiles: the format tag, f > 0, everything finite, one profile
/// per camera; `path` names the file in errors.
pub fn validate(profiles: &CameraProfiles, path: &Path) -> Result<(), LensProfilesError> {
    if profiles.format != FORMAT {
        return Err(LensProfilesError::Format { path: path.into(), found: profiles.format.clone() });
    }
    let mut seen = BTreeMap::new();
    for (index, c) in profiles.cameras.iter().enumerate() {
        let bad =
            |field, expected, value| LensProfilesError::Field { path: path.into(), index, field, expected, value };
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
                return Err(LensProfilesError::NeedHeight { path: path.into(), index, camera: c.camera });
            }
            _ => {}
        }
        if seen.insert(c.camera, index).is_some() {
            return Err(LensProfilesError::DuplicateCamera { path: path.into(), index, camera: c.camera });
        }
    }
    Ok(())
}

/// Parse and validate `cameras.json` from text; `path` names it in errors.
pub fn parse_cameras(path: &Path, text: &str) -> Result<CameraProfiles, LensProfilesError> {
    let de = &mut serde_json::Deserializer::from_str(text);
    let c: CameraProfiles = serde_path_to_error::deserialize(de).map_err(|e| {
        let p = e.path().to_string();
        let json_path = if p == "." { "$".to_string() } else { format!("$.{p}") };
        LensProfilesError::Parse { path: path.into(), json_path, message: e.into_inner().to_string() }
    })?;
    validate(&c, path)?;
    Ok(c)
}

/// Parse an Argus/DLTdv camera profile (`*profile.txt`): one line per
/// camera, 12 numbers separated by spaces or commas:
/// `camera f w h cx cy AR k1 k2 t1 t2 k3` (t1, t2 = OpenCV's p1, p2; w, h and
/// the aspect ratio AR are not used: square pixels, as DLTdv reads it).
pub fn parse_argus_profile(path: &Path, text: &str) -> Result<CameraProfiles, LensProfilesError> {
    let mut cams = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let cells: Vec<&str> = line.split(|c: char| c == ',' || c.is_whitespace()).filter(|c| !c.is_empty()).collect();
        if cells.is_empty() || cells[0].starts_with('#') {
            continue;
        }
        let bad = |column: usize, expected, found: &str| LensProfilesError::Profile {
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
    validate(&c, path)?;
    Ok(c)
}

/// Read and validate lens profiles: `cameras.json` (`fitcoupling-cameras/1`),
/// or an Argus/DLTdv `profile.txt` (any file not starting with `{`).
pub fn read_cameras(path: &Path) -> Result<CameraProfiles, LensProfilesError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| LensProfilesError::Read { path: path.into(), message: e.to_string() })?;
    if text.trim_start().starts_with('{') { parse_cameras(path, &text) } else { parse_argus_profile(path, &text) }
}

/// Write `cameras.json` (pretty-printed JSON, atomically).
pub fn write_cameras(path: &Path, profiles: &CameraProfiles) -> Result<(), JsonError> {
    write_json(path, profiles)
}

#[cfg(test)]
mod tests {
    use super::*;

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
        assert!(matches!(parse_cameras(Path::new("c"), &bad), Err(LensProfilesError::Format { .. })));
    }

    #[test]
    fn a_lower_left_camera_needs_its_height() {
        let j = r#"{"format":"fitcoupling-cameras/1","cameras":[{"camera":1,"f_px":1000,"cx_px":640,"cy_px":512,"k1":-0.2,"pixel_origin":"lower-left","height_px":1024}]}"#;
        let c = parse_cameras(Path::new("cameras.json"), j).unwrap();
        assert_eq!((c.cameras[0].pixel_origin, c.cameras[0].height_px), (PixelOrigin::LowerLeft, Some(1024.0)));
        let e =
            parse_cameras(Path::new("cameras.json"), &j.replace(r#","height_px":1024"#, "")).unwrap_err().to_string();
        assert!(e.contains("$.cameras[0].height_px") && e.contains("lower-left"), "{e}");
        let e = parse_cameras(Path::new("cameras.json"), &j.replace("lower-left", "bottom")).unwrap_err().to_string();
        assert!(e.contains("pixel_origin") && e.contains("top-left"), "{e}");
    }
}
