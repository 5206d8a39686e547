//! The residuals of the fitted rigid-body poses ([`MarkerResiduals`]): each
//! observed marker against the craft template placed by its frame's pose,
//! reprojected into its camera (px) for 2D tracks, or in the lab (m) for 3D
//! tracks; gathered flight by flight for the report's camera section.

use std::collections::{BTreeMap, HashMap};

use nalgebra::Vector3;

use crate::camera::Rig;
use crate::craft::Craft;
use crate::pose::Pose;
use crate::tracks::Tracks;

/// Residuals of the fitted rigid-body poses: each observed marker against the
/// template placed by its frame's pose, reprojected into its camera (px) for
/// 2D tracks, or in the lab (m) for 3D tracks.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MarkerResiduals {
    /// px for 2D tracks, m for 3D tracks.
    pub unit: &'static str,
    /// Residual lengths by camera (camera 0 for 3D tracks).
    pub by_camera: BTreeMap<u32, Vec<f64>>,
    /// (Σ residual², count) by (marker, camera).
    pub by_marker: BTreeMap<(String, u32), (f64, usize)>,
}

/// The residuals of [`MarkerResiduals`]. Frames without a pose and markers
/// not in the template are skipped. For cameras with an estimated time
/// offset the observations are compared at the frame's pose time, so the
/// residual includes the motion over the offset.
pub fn marker_residuals(tracks: &Tracks, poses: &[Pose], rig: Option<&Rig>, craft: &Craft) -> MarkerResiduals {
    let mut out = MarkerResiduals::default();
    out.add(tracks, poses, rig, craft);
    out
}

impl MarkerResiduals {
    /// Add the residuals of `tracks` (e.g. one flight's, with its `poses`):
    /// adding the flights one by one in order gives [`marker_residuals`] of
    /// them all.
    pub fn add(&mut self, tracks: &Tracks, poses: &[Pose], rig: Option<&Rig>, craft: &Craft) {
        let out = self;
        let index: HashMap<(u32, i64), &Pose> = poses.iter().map(|p| ((p.flight, p.frame), p)).collect();
        let com = Vector3::from(craft.com_m);
        // (template position, slot of the marker) by marker name.
        let body: HashMap<&str, (Vector3<f64>, usize)> =
            craft.markers_m.iter().enumerate().map(|(i, (k, v))| (k.as_str(), (Vector3::from(*v) - com, i))).collect();
        // The (Σ r², count) of each (marker, camera) met in this call, carried
        // on from `by_marker` and summed in the same order, written back at the
        // end (no key allocated per observation).
        let mut sums: Vec<(usize, &str, u32, f64, usize)> = Vec::new();
        let by_marker = &out.by_marker;
        let names: Vec<&str> = craft.markers_m.keys().map(String::as_str).collect();
        let mut add = |slot: usize, cam: u32, r: f64, by_camera: &mut BTreeMap<u32, Vec<f64>>| {
            by_camera.entry(cam).or_default().push(r);
            let k = match sums.iter().position(|s| s.0 == slot && s.2 == cam) {
                Some(k) => k,
                None => {
                    let (ss, n) = by_marker.get(&(names[slot].to_string(), cam)).copied().unwrap_or((0.0, 0));
                    sums.push((slot, names[slot], cam, ss, n));
                    sums.len() - 1
                }
            };
            let e = &mut sums[k];
            e.3 += r * r;
            e.4 += 1;
        };
        let by_camera = &mut out.by_camera;
        let unit = match tracks {
            Tracks::Image(obs) => {
                if let Some(rig) = rig {
                    for o in obs {
                        let (Some(p), Some((m, slot)), Some(cam)) =
                            (index.get(&(o.flight, o.frame)), body.get(o.marker.as_str()), rig.camera(o.camera))
                        else {
                            continue;
                        };
                        let lab = p.rotation * m + p.com_m;
                        let (u, v) = cam.project(&lab);
                        let r = (u - o.u_px).hypot(v - o.v_px);
                        if r.is_finite() {
                            add(*slot, o.camera, r, by_camera);
                        }
                    }
                }
                "px"
            }
            Tracks::Lab(obs) => {
                for o in obs {
                    let (Some(p), Some((m, slot))) = (index.get(&(o.flight, o.frame)), body.get(o.marker.as_str()))
                    else {
                        continue;
                    };
                    let lab = p.rotation * m + p.com_m;
                    let r = (lab - Vector3::new(o.x_m, o.y_m, o.z_m)).norm();
                    if r.is_finite() {
                        add(*slot, 0, r, by_camera);
                    }
                }
                "m"
            }
        };
        for (_, marker, cam, ss, n) in sums {
            out.by_marker.insert((marker.to_string(), cam), (ss, n));
        }
        out.unit = unit;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Dlt;
    use crate::geometry::Attitude;
    use crate::tracks::Observation2d;
    use nalgebra::Rotation3;

    #[test]
    fn marker_residuals_are_the_reprojection_error_of_the_pose() {
        let rig = Rig::new(vec![
            Dlt::look_at(Vector3::new(1.0, 0.0, 0.1), Vector3::zeros(), Vector3::z(), 2000.0, [512.0, 512.0]).unwrap(),
        ]);
        let craft = Craft {
            name: String::new(),
            mass_kg: 0.07,
            inertia_transverse_kg_m2: 1e-4,
            inertia_axial_kg_m2: 1e-4,
            com_m: [0.0, 0.0, 0.01],
            markers_m: [("A".to_string(), [0.02, 0.0, 0.0]), ("B".to_string(), [0.0, 0.02, 0.03])]
                .into_iter()
                .collect(),
            points: Default::default(),
        };
        let rot = Rotation3::from_euler_angles(0.05, -0.02, 0.3);
        let com_body = Vector3::new(0.0, 0.0, 0.01);
        let com = Vector3::new(0.003, -0.002, 0.05);
        let axis = rot * Vector3::z();
        let pose = Pose {
            flight: 1,
            frame: 0,
            t_s: 0.0,
            com_m: com,
            rotation: rot,
            axis,
            attitude: Attitude::from_axis(&axis),
            rms_residual_m: 0.0,
            n_markers: 2,
            repairs: Default::default(),
        };
        let cam = rig.camera(1).unwrap();
        let mut obs = Vec::new();
        for (name, m, shift) in [("A", [0.02, 0.0, 0.0], (3.0, 4.0)), ("B", [0.0, 0.02, 0.03], (0.0, 0.0))] {
            let lab = rot * (Vector3::from(m) - com_body) + com;
            let (u, v) = cam.project(&lab);
            obs.push(Observation2d {
                flight: 1,
                frame: 0,
                t_s: 0.0,
                camera: 1,
                marker: name.into(),
                u_px: u + shift.0,
                v_px: v + shift.1,
            });
        }
        let r = marker_residuals(&Tracks::Image(obs), &[pose], Some(&rig), &craft);
        assert_eq!(r.unit, "px");
        let v = &r.by_camera[&1];
        assert!((v[0] - 5.0).abs() < 1e-9 && v[1] < 1e-9, "{v:?}");
        assert!((r.by_marker[&("A".to_string(), 1)].0 - 25.0).abs() < 1e-7);
    }
}
