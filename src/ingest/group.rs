//! Step 1 of the chain: the checks of the observations and their grouping
//! by flight and frame into dense per-flight arrays (paper §3.A).
//!
//! Errors ([`IngestError`]): an unknown marker, a camera missing from the
//! rig, a non-finite time, disagreeing times within a frame, time going
//! backwards, two frames at the same time, a repeated observation. Counted
//! exclusions: a NaN observation (missing).

use nalgebra::Vector3;

use super::config::IngestError;
use super::summary::Summary;
use super::triangulate::ImageGrid;
use crate::camera::Rig;
use crate::tracks::Tracks;

/// Per-flight grouped input: frame numbers, times and the dense lab
/// positions (n_frames × n_markers, NaN missing) or image grid.
pub(super) struct FlightInput {
    pub flight: u32,
    pub frames: Vec<i64>,
    pub grid2d: Option<ImageGrid>,
    pub lab: Vec<Vector3<f64>>,
    pub times: Vec<f64>,
}

/// (flight, frame, t_s) of observation i.
type KeyFn<'a> = Box<dyn Fn(usize) -> (u32, i64, f64) + 'a>;

/// Group the observations by flight and frame, with the checks of step 1.
pub(super) fn group(
    tracks: &Tracks,
    rig: Option<&Rig>,
    names: &[&str],
    summary: &mut Summary,
) -> Result<Vec<FlightInput>, IngestError> {
    let known = || names.join(", ");
    let nm = names.len();
    // (flight, frame, t_s) of observation i, and a sorted order.
    let (n, key): (usize, KeyFn) = match tracks {
        Tracks::Image(o) => (o.len(), Box::new(|i| (o[i].flight, o[i].frame, o[i].t_s))),
        Tracks::Lab(o) => (o.len(), Box::new(|i| (o[i].flight, o[i].frame, o[i].t_s))),
    };
    if n == 0 {
        return Err(IngestError::NoTracks);
    }
    let rig = match tracks {
        Tracks::Image(_) => Some(rig.ok_or(IngestError::NoCalibration)?),
        Tracks::Lab(_) => None,
    };
    let nc = rig.map_or(0, Rig::n_cameras);
    summary.observations += n;
    let mut order: Vec<u32> = (0..n as u32).collect();
    order.sort_unstable_by_key(|&i| {
        let (f, fr, _) = key(i as usize);
        (f, fr)
    });
    let mut flights: Vec<FlightInput> = Vec::new();
    let mut start = 0;
    while start < n {
        let (flight, frame, t0) = key(order[start] as usize);
        let mut end = start + 1;
        while end < n {
            let (f, fr, _) = key(order[end] as usize);
            if f != flight || fr != frame {
                break;
            }
            end += 1;
        }
        if !t0.is_finite() {
            return Err(IngestError::NonFiniteTime { flight, frame, t_s: t0 });
        }
        if flights.last().is_none_or(|f| f.flight != flight) {
            flights.push(FlightInput { flight, frames: Vec::new(), grid2d: None, lab: Vec::new(), times: Vec::new() });
        }
        let fl = flights.last_mut().ok_or(IngestError::NoTracks)?;
        if let (Some(&pf), Some(&pt)) = (fl.frames.last(), fl.times.last()) {
            if t0 == pt {
                return Err(IngestError::DuplicateFrame { flight, frame, previous_frame: pf, t_s: t0 });
            }
            if t0 < pt {
                return Err(IngestError::TimeBackwards {
                    flight,
                    frame,
                    t_s: t0,
                    previous_frame: pf,
                    previous_t_s: pt,
                });
            }
        }
        let fi = fl.frames.len();
        fl.frames.push(frame);
        fl.times.push(t0);
        // An observation's time must be the frame's, and its marker the craft's.
        let marker_at = |t_s: f64, marker: &str| -> Result<usize, IngestError> {
            check_time(flight, frame, t0, t_s)?;
            names.iter().position(|n| *n == marker).ok_or_else(|| IngestError::UnknownMarker {
                flight,
                frame,
                marker: marker.to_string(),
                known: known(),
            })
        };
        match tracks {
            Tracks::Image(obs) => {
                let Some(rig) = rig else { return Err(IngestError::NoCalibration) };
                let grid = fl.grid2d.get_or_insert_with(|| ImageGrid::new(Vec::new(), nm, nc));
                grid.times_s.push(t0);
                grid.uv_px.resize(grid.uv_px.len() + nm * nc, [f64::NAN; 2]);
                for &oi in &order[start..end] {
                    let o = &obs[oi as usize];
                    let m = marker_at(o.t_s, &o.marker)?;
                    if rig.camera(o.camera).is_none() {
                        return Err(IngestError::CameraMissing {
                            flight,
                            frame,
                            marker: o.marker.clone(),
                            camera: o.camera,
                            n_cameras: rig.n_cameras(),
                        });
                    }
                    if !(o.u_px.is_finite() && o.v_px.is_finite()) {
                        summary.missing_observations += 1;
                        continue;
                    }
                    let k = grid.index(fi, m, o.camera as usize - 1);
                    if grid.uv_px[k][0].is_finite() {
                        return Err(IngestError::DuplicateObservation {
                            flight,
                            frame,
                            marker: o.marker.clone(),
                            camera: Some(o.camera),
                        });
                    }
                    grid.uv_px[k] = [o.u_px, o.v_px];
                }
            }
            Tracks::Lab(obs) => {
                fl.lab.resize(fl.lab.len() + nm, Vector3::from_element(f64::NAN));
                for &oi in &order[start..end] {
                    let o = &obs[oi as usize];
                    let m = marker_at(o.t_s, &o.marker)?;
                    let p = Vector3::new(o.x_m, o.y_m, o.z_m);
                    if !p.iter().all(|v| v.is_finite()) {
                        summary.missing_observations += 1;
                        continue;
                    }
                    let k = fi * nm + m;
                    if fl.lab[k].x.is_finite() {
                        return Err(IngestError::DuplicateObservation {
                            flight,
                            frame,
                            marker: o.marker.clone(),
                            camera: None,
                        });
                    }
                    fl.lab[k] = p;
                }
            }
        }
        start = end;
    }
    Ok(flights)
}

fn check_time(flight: u32, frame: i64, t0: f64, t: f64) -> Result<(), IngestError> {
    if !t.is_finite() {
        return Err(IngestError::NonFiniteTime { flight, frame, t_s: t });
    }
    if (t - t0).abs() > 1e-6 {
        return Err(IngestError::InconsistentFrameTime { flight, frame, t1_s: t0, t2_s: t });
    }
    Ok(())
}
