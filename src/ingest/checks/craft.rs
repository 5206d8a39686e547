//! The checks of the craft file against itself and the triangulated
//! markers, and of the cameras: the radius of gyration against the marker
//! template, the template against the triangulated distances, stereo
//! coverage and the reprojection residual.

use nalgebra::Vector3;

use super::{GYRATION_RANGE, REPROJECTION_LIMIT_PX, TEMPLATE_SCALE_ERROR, TEMPLATE_SCALE_WARN, median_of};
use crate::craft::Craft;
use crate::ingest::config::IngestError;
use crate::ingest::triangulate::ImageGrid;

/// √(J_t/m) against the RMS distance of the markers from the centre of mass.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CraftGyration {
    pub radius_of_gyration_m: f64,
    pub marker_radius_m: f64,
    pub ratio: f64,
}

impl CraftGyration {
    pub fn fails(&self) -> bool {
        !(GYRATION_RANGE[0]..=GYRATION_RANGE[1]).contains(&self.ratio)
    }

    pub fn describe(&self) -> String {
        format!(
            "√(J_t/m) = {:.4e} m, markers at {:.4e} m RMS from the centre of mass: ratio {:.3} (error outside {}–{})",
            self.radius_of_gyration_m, self.marker_radius_m, self.ratio, GYRATION_RANGE[0], GYRATION_RANGE[1]
        )
    }
}

/// The craft's radius of gyration against its marker template; an error
/// when the ratio is outside [`GYRATION_RANGE`].
pub fn gyration(craft: &Craft) -> Result<CraftGyration, IngestError> {
    let com = Vector3::from(craft.com_m);
    let n = craft.markers_m.len().max(1) as f64;
    let r2 = craft.markers_m.values().map(|p| (Vector3::from(*p) - com).norm_squared()).sum::<f64>() / n;
    let k = (craft.inertia_transverse_kg_m2 / craft.mass_kg).sqrt();
    let g = CraftGyration { radius_of_gyration_m: k, marker_radius_m: r2.sqrt(), ratio: k / r2.sqrt() };
    if g.fails() {
        return Err(IngestError::Gyration {
            radius_of_gyration_m: g.radius_of_gyration_m,
            marker_radius_m: g.marker_radius_m,
            ratio: g.ratio,
        });
    }
    Ok(g)
}

/// One flight's triangulated inter-marker distances over the template's.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TemplateScale {
    pub flight: u32,
    /// Median ratio triangulated / template over every marker pair of the frames sampled.
    pub scale: f64,
    pub n_pairs: usize,
}

impl TemplateScale {
    fn off(&self) -> f64 {
        (self.scale - 1.0).abs()
    }

    pub fn fails(&self) -> bool {
        self.off() > TEMPLATE_SCALE_ERROR
    }

    pub fn warns(&self) -> bool {
        !self.fails() && self.off() > TEMPLATE_SCALE_WARN
    }
}

/// The scale of one flight's triangulated markers (`lab`: frames × the
/// template's markers, NaN where not triangulated) against the template;
/// at most 200 frames are sampled. `None` when no pair was seen. An error
/// when the scale is off by more than [`TEMPLATE_SCALE_ERROR`].
pub fn template_scale(
    flight: u32,
    lab: &[Vector3<f64>],
    template: &[Vector3<f64>],
) -> Result<Option<TemplateScale>, IngestError> {
    let nm = template.len();
    if nm < 2 || lab.len() < nm {
        return Ok(None);
    }
    let nf = lab.len() / nm;
    let step = nf.div_ceil(200).max(1);
    let mut ratios = Vec::new();
    for f in (0..nf).step_by(step) {
        let m = &lab[f * nm..(f + 1) * nm];
        for i in 0..nm {
            for j in i + 1..nm {
                let d0 = (template[i] - template[j]).norm();
                let d = (m[i] - m[j]).norm();
                if d0 > 0.0 && d.is_finite() {
                    ratios.push(d / d0);
                }
            }
        }
    }
    if ratios.is_empty() {
        return Ok(None);
    }
    let s = TemplateScale { flight, n_pairs: ratios.len(), scale: median_of(ratios) };
    if s.fails() {
        return Err(IngestError::TemplateScale { flight, scale: s.scale, n_pairs: s.n_pairs });
    }
    Ok(Some(s))
}

/// One flight's cameras: which saw markers, how many markers two of them
/// saw, and the reprojection residual of those.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CameraCheck {
    pub flight: u32,
    /// Cameras (1-based) with at least one observation.
    pub cameras_seen: Vec<u32>,
    /// Markers seen by ≥ 2 cameras and triangulated.
    pub triangulated: usize,
    /// Markers seen by one camera only.
    pub single_camera: usize,
    pub median_reprojection_px: f64,
}

/// The camera check of one flight: `grid` its observations, `n_rig` the
/// rig's cameras, `triangulated` the reprojection residuals of its
/// triangulated markers. An error when no marker was seen by two cameras, or
/// when the median residual exceeds [`REPROJECTION_LIMIT_PX`].
pub fn camera_check(
    flight: u32,
    grid: &ImageGrid,
    n_rig: usize,
    single_camera: usize,
    triangulated: &[f64],
) -> Result<CameraCheck, IngestError> {
    let mut seen = vec![false; grid.n_cameras];
    for i in 0..grid.n_frames() {
        for m in 0..grid.n_markers {
            for (c, s) in seen.iter_mut().enumerate() {
                let p = grid.get(i, m, c);
                *s |= p[0].is_finite() && p[1].is_finite();
            }
        }
    }
    let cameras_seen: Vec<u32> = (1..).zip(&seen).filter(|(_, s)| **s).map(|(c, _)| c).collect();
    let c = CameraCheck {
        flight,
        cameras_seen,
        triangulated: triangulated.len(),
        single_camera,
        median_reprojection_px: median_of(triangulated.to_vec()),
    };
    if c.triangulated == 0 && c.single_camera > 0 {
        return Err(IngestError::NoStereo { flight, cameras_seen: c.cameras_seen, n_cameras: n_rig });
    }
    if c.median_reprojection_px > REPROJECTION_LIMIT_PX {
        return Err(IngestError::NoTriangulation {
            flight,
            median_px: c.median_reprojection_px,
            n_markers: c.triangulated,
            limit_px: REPROJECTION_LIMIT_PX,
        });
    }
    Ok(c)
}
