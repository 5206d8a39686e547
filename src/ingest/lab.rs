//! The lab frame from the data: the gravity vector estimated jointly over
//! all free-flight segments of a campaign, the beam axis as a line, and the
//! beam frame in which the paper's quantities are measured (issue 11).
//!
//! **Frames.** The *calibration frame* is the one the DLT coefficients (or the
//! 3D tracks) are given in; its z axis is level only as well as the wand or
//! board was. Every segment fit is done there, with the free-fall
//! acceleration **g** as a vector ([`super::segment`]). The *beam frame* has
//! its origin at the beam axis' point, its z along the beam direction d and
//! its x, y from the minimal rotation that takes d to ẑ (so that x, y stay
//! close to the calibration frame's). r_s, r_k, r_x, r_y, θ, φ, θx, θy, Δp
//! and ΔL, and so every coupling coefficient of Eqs. (17)–(21), are measured
//! in the beam frame: the offset perpendicular to the beam and the tilt
//! relative to its direction, which is what the paper's equations mean.
//! Without a given beam, the beam is the line through the calibration origin
//! along the estimated up, −ĝ (the paper's vertical beam).
//!
//! **Why carry g through the fits** rather than rotate the poses into a
//! gravity-aligned frame: the paper's frame is the beam's, not gravity's, so
//! one rotation (calibration → beam) is needed anyway; rotating the poses
//! first would add a second one and move the per-axis residual variances out
//! of the frame in which the triangulation noise was pooled. With **g** in
//! the parabola, x_j − g_j·τ²/2 stays linear in (x₀, v) per axis, the fits
//! cost the same, and for a level frame (**g** = (0, 0, −g₀)) the numbers are
//! bit-identical to the scalar-gravity fits.
//!
//! **Gravity estimate** ([`estimate_gravity`]): every segment s between
//! pulses obeys x(τ) = x₀ₛ + vₛ·τ + **g**·τ²/2 with one **g** for all segments
//! of all flights. Eliminating each segment's (x₀ₛ, vₛ) by regressing on
//! [1, τ] within the segment (τ centred) leaves q̃ = τ²/2 − â − b̂τ and
//! ỹ = x − (line fit), and **g** = Σ q̃·ỹ / Σ q̃² — a linear least-squares fit
//! of three numbers (|g| fitted) with Cov(**g**) = S / Σ q̃², S the pooled
//! 3×3 residual covariance (dof N − 2·n_seg − 3). With |g| known (the
//! default, g₀: an error δg of a fitted |g| shifts every Δv_z by δg/f, and
//! the free fit's σ(|g|)/|g| ≈ 6e-4 on hover_a is 30× c_m_z's own error),
//! the direction is kept and scaled to it (its covariance projected
//! perpendicular to **g**); the free |g| is still reported, as a check of
//! the calibration's scale. Segments whose RMS exceeds
//! `max_rms_ratio` × the pooled RMS are dropped and the fit repeated once.
//! The tilt of the calibration frame is the angle between the up, −ĝ, and
//! its z: (tilt_x, tilt_y) = (atan2(u_x, u_z), atan2(u_y, u_z)), the lab's
//! true up leaning towards +x by tilt_x.

use nalgebra::{Matrix2, Matrix3, Rotation3, Vector3};

use super::pose::Pose;
use crate::pulses::MeasuredPulse;

/// Standard gravity, m/s².
pub const G0: f64 = 9.80665;

/// A lab tilt is reported as significant (a warning) above this many σ.
pub const TILT_WARN_SIGMA: f64 = 3.0;

/// The report warns when the beam and gravity differ by more than this, rad.
/// A beam tilted by α from the vertical adds the lateral force m·g·α that the
/// paper's dynamics (beam vertical) do not have; for the hover craft
/// (b_s^(m,s) = −4e-4 N/(W·m) at 2.75 kW) it shifts the lateral equilibrium
/// by m·g·α/|b_s·P| ≈ 0.6 mm per mrad, the size of a typical launch offset.
pub const BEAM_GRAVITY_WARN_RAD: f64 = 1.0e-3;

/// A campaign mean offset or tilt from the beam axis is a likely
/// misalignment when it exceeds this many σ (χ² of the two components above
/// the 2-dof quantile with the 1-dof 3σ tail, p = 0.27%).
pub const MISALIGNMENT_CHI2: f64 = 11.83;

/// Tolerance on the length of a unit direction.
pub const UNIT_TOLERANCE: f64 = 1.0e-6;

/// A bad lab-frame setting, naming the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LabError {
    #[error("{field}: expected {expected}, found {found}")]
    Invalid { field: String, expected: String, found: String },
}

fn invalid(field: &str, expected: &str, found: impl std::fmt::Display) -> LabError {
    LabError::Invalid { field: field.into(), expected: expected.into(), found: found.to_string() }
}

fn fmt_vec(v: &[f64; 3]) -> String {
    format!("[{}, {}, {}]", v[0], v[1], v[2])
}

/// Check a unit direction: finite, non-zero, of length 1 within [`UNIT_TOLERANCE`].
pub fn unit_direction(field: &str, v: [f64; 3]) -> Result<Vector3<f64>, LabError> {
    let d = Vector3::from(v);
    if !v.iter().all(|x| x.is_finite()) {
        return Err(invalid(field, "three finite numbers", fmt_vec(&v)));
    }
    let n = d.norm();
    if n == 0.0 {
        return Err(invalid(field, "a non-zero unit vector", format!("{} (zero length)", fmt_vec(&v))));
    }
    if (n - 1.0).abs() > UNIT_TOLERANCE {
        return Err(invalid(
            field,
            &format!("a unit vector (length 1 ± {UNIT_TOLERANCE:e})"),
            format!("{} of length {n}", fmt_vec(&v)),
        ));
    }
    Ok(d / n)
}

/// Check a point: three finite coordinates.
pub fn finite_point(field: &str, v: [f64; 3]) -> Result<Vector3<f64>, LabError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(Vector3::from(v))
    } else {
        Err(invalid(field, "three finite numbers", fmt_vec(&v)))
    }
}

/// Check a gravity vector (free-fall acceleration, m/s²): finite and non-zero.
pub fn gravity_vector(field: &str, v: [f64; 3]) -> Result<Vector3<f64>, LabError> {
    let g = Vector3::from(v);
    if !(v.iter().all(|x| x.is_finite()) && g.norm() > 0.0) {
        return Err(invalid(field, "a finite, non-zero acceleration vector in m/s²", fmt_vec(&v)));
    }
    if g.z >= 0.0 {
        return Err(invalid(field, "a vector pointing down (negative z)", fmt_vec(&v)));
    }
    Ok(g)
}

/// The laser beam as a line in the calibration frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeamAxis {
    /// A point of the beam axis, m.
    pub point_m: Vector3<f64>,
    /// Unit propagation direction (up: positive z).
    pub direction: Vector3<f64>,
}

impl BeamAxis {
    /// A checked beam axis; `field` prefixes the names in errors (e.g. "beam").
    pub fn new(field: &str, point_m: [f64; 3], direction: [f64; 3]) -> Result<Self, LabError> {
        let point_m = finite_point(&format!("{field}.point_m"), point_m)?;
        let direction = unit_direction(&format!("{field}.direction"), direction)?;
        if direction.z <= 0.0 {
            return Err(invalid(
                &format!("{field}.direction"),
                "a beam propagating upwards (positive z)",
                fmt_vec(&direction.into()),
            ));
        }
        Ok(BeamAxis { point_m, direction })
    }
}

/// The beam frame: origin on the beam axis, z along the beam (module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeamFrame {
    /// Calibration → beam frame.
    pub rotation: Rotation3<f64>,
    pub origin_m: Vector3<f64>,
}

impl BeamFrame {
    /// The frame of `beam`: the minimal rotation taking its direction to ẑ.
    pub fn new(beam: &BeamAxis) -> Self {
        BeamFrame { rotation: rotation_to_z(&beam.direction), origin_m: beam.point_m }
    }

    /// A calibration-frame point in the beam frame.
    pub fn point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * (p - self.origin_m)
    }

    /// A calibration-frame vector (or a covariance, [`Self::covariance`]) in the beam frame.
    pub fn vector(&self, v: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * v
    }

    pub fn covariance(&self, c: &Matrix3<f64>) -> Matrix3<f64> {
        let r = self.rotation.matrix();
        r * c * r.transpose()
    }
}

/// The minimal rotation taking the unit vector `d` (with d_z > −1) to ẑ.
pub fn rotation_to_z(d: &Vector3<f64>) -> Rotation3<f64> {
    // About d × ẑ by atan2(|d × ẑ|, d·ẑ): accurate at small angles.
    let axis = d.cross(&Vector3::z());
    let s = axis.norm();
    if s.is_nan() || s <= 0.0 {
        return Rotation3::identity();
    }
    Rotation3::from_axis_angle(&nalgebra::Unit::new_unchecked(axis / s), s.atan2(d.z))
}

/// The gravity vector of a campaign, estimated or given.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GravityEstimate {
    /// Free-fall acceleration in the calibration frame, m/s².
    pub g_m_s2: Vector3<f64>,
    /// Its covariance, (m/s²)² (zero when given).
    pub cov: Matrix3<f64>,
    /// Segments and frames that entered the estimate (0 when given).
    pub n_segments: usize,
    pub n_frames: usize,
    /// |g| was fixed (known), only the direction estimated.
    pub magnitude_known: bool,
    /// |g| of the free fit (a check of the calibration's scale) and its 1σ, m/s².
    pub fitted_magnitude_m_s2: f64,
    pub fitted_magnitude_err_m_s2: f64,
    /// Given (`--gravity`, `lab.json`), not estimated.
    pub given: bool,
}

/// The tilt of the calibration frame: the angle of the true up from its z.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct LabTilt {
    /// (tilt_x, tilt_y) = (atan2(u_x, u_z), atan2(u_y, u_z)), u = −ĝ, rad.
    pub tilt_xy_rad: [f64; 2],
    /// Their covariance, rad².
    pub tilt_xy_cov: [[f64; 2]; 2],
    /// The angle between u and z, rad, and its 1σ.
    pub tilt_rad: f64,
    pub tilt_err_rad: f64,
    /// |g| of the free fit and its 1σ, m/s² (with |g| known, a check of
    /// the calibration's scale; the known value is what the fits use).
    pub g_m_s2: f64,
    pub g_err_m_s2: f64,
}

impl LabTilt {
    /// The tilt is significant: |tilt| > [`TILT_WARN_SIGMA`]·σ.
    pub fn significant(&self) -> bool {
        self.tilt_err_rad > 0.0 && self.tilt_rad > TILT_WARN_SIGMA * self.tilt_err_rad
    }
}

impl GravityEstimate {
    /// A given gravity vector.
    pub fn given(g_m_s2: Vector3<f64>) -> Self {
        GravityEstimate {
            g_m_s2,
            cov: Matrix3::zeros(),
            n_segments: 0,
            n_frames: 0,
            magnitude_known: true,
            given: true,
            fitted_magnitude_m_s2: g_m_s2.norm(),
            fitted_magnitude_err_m_s2: 0.0,
        }
    }

    /// The unit up vector, −ĝ.
    pub fn up(&self) -> Vector3<f64> {
        -self.g_m_s2.normalize()
    }

    /// The tilt angles and their errors (numerical Jacobian of the angles in **g**).
    pub fn tilt(&self) -> LabTilt {
        let angles = |g: &Vector3<f64>| {
            let u = -g.normalize();
            [u.x.atan2(u.z), u.y.atan2(u.z), u.z.clamp(-1.0, 1.0).acos()]
        };
        let a0 = angles(&self.g_m_s2);
        let h = 1e-6 * self.g_m_s2.norm();
        let mut jac = [[0.0; 3]; 3];
        for j in 0..3 {
            let mut d = Vector3::zeros();
            d[j] = h;
            let (ap, am) = (angles(&(self.g_m_s2 + d)), angles(&(self.g_m_s2 - d)));
            for q in 0..3 {
                jac[q][j] = (ap[q] - am[q]) / (2.0 * h);
            }
        }
        let cov_of = |a: usize, b: usize| {
            let mut s = 0.0;
            for i in 0..3 {
                for k in 0..3 {
                    s += jac[a][i] * self.cov[(i, k)] * jac[b][k];
                }
            }
            s
        };
        let txy = Matrix2::new(cov_of(0, 0), cov_of(0, 1), cov_of(1, 0), cov_of(1, 1));
        // The total tilt's σ: along the tilt direction (its Jacobian is
        // singular at zero tilt; there the mean of the two variances).
        let tilt_var = if a0[2] > 1e-9 {
            let e = nalgebra::Vector2::new(a0[0], a0[1]).normalize();
            (e.transpose() * txy * e)[(0, 0)]
        } else {
            0.5 * txy.trace()
        };
        LabTilt {
            tilt_xy_rad: [a0[0], a0[1]],
            tilt_xy_cov: [[txy[(0, 0)], txy[(0, 1)]], [txy[(1, 0)], txy[(1, 1)]]],
            tilt_rad: a0[2],
            tilt_err_rad: tilt_var.max(0.0).sqrt(),
            g_m_s2: self.fitted_magnitude_m_s2,
            g_err_m_s2: self.fitted_magnitude_err_m_s2,
        }
    }
}

/// Per-segment sums of the gravity regression: Σq̃², Σq̃·ỹ and the line-fit
/// residuals of y (for the residuals about the joint fit).
struct SegmentSums {
    qq: f64,
    qy: Vector3<f64>,
    q: Vec<f64>,
    y: Vec<Vector3<f64>>,
}

fn segment_sums(poses: &[Pose]) -> Option<SegmentSums> {
    let n = poses.len();
    if n < 4 {
        return None;
    }
    let t_ref = poses.iter().map(|p| p.t_s).sum::<f64>() / n as f64;
    let tau: Vec<f64> = poses.iter().map(|p| p.t_s - t_ref).collect();
    let s2: f64 = tau.iter().map(|t| t * t).sum();
    if !(s2 > 0.0 && s2.is_finite()) {
        return None;
    }
    // Residualise f against [1, τ] (τ centred: the two columns are orthogonal).
    let resid = |f: &dyn Fn(usize) -> f64| -> Vec<f64> {
        let mean = (0..n).map(f).sum::<f64>() / n as f64;
        let slope = (0..n).map(|i| tau[i] * f(i)).sum::<f64>() / s2;
        (0..n).map(|i| f(i) - mean - slope * tau[i]).collect()
    };
    let q = resid(&|i| 0.5 * tau[i] * tau[i]);
    let yj: Vec<Vec<f64>> = (0..3).map(|j| resid(&|i| poses[i].com_m[j])).collect();
    let y: Vec<Vector3<f64>> = (0..n).map(|i| Vector3::new(yj[0][i], yj[1][i], yj[2][i])).collect();
    let qq = q.iter().map(|v| v * v).sum();
    let qy = q.iter().zip(&y).map(|(a, b)| b * *a).sum();
    Some(SegmentSums { qq, qy, q, y })
}

/// Estimate the gravity vector jointly over `segments` (each the poses of one
/// free-flight segment, ≥ 4 frames; see the module doc). `known_magnitude`
/// fixes |g|. `None` when fewer than 2 usable segments.
pub fn estimate_gravity(
    segments: &[&[Pose]],
    known_magnitude: Option<f64>,
    max_rms_ratio: f64,
) -> Option<GravityEstimate> {
    let sums: Vec<SegmentSums> = segments.iter().filter_map(|s| segment_sums(s)).collect();
    let mut use_seg = vec![true; sums.len()];
    let mut result = None;
    for pass in 0..2 {
        let (mut qq, mut qy, mut nf, mut ns) = (0.0, Vector3::zeros(), 0usize, 0usize);
        for (s, _) in sums.iter().zip(&use_seg).filter(|(_, u)| **u) {
            qq += s.qq;
            qy += s.qy;
            nf += s.q.len();
            ns += 1;
        }
        let dof = nf as f64 - 2.0 * ns as f64 - 3.0;
        if ns < 2 || qq.is_nan() || qq <= 0.0 || dof < 1.0 {
            return result;
        }
        let g = qy / qq;
        let mut scatter = Matrix3::zeros();
        let mut seg_ms = Vec::with_capacity(sums.len());
        for s in &sums {
            let mut ss = 0.0;
            for (q, y) in s.q.iter().zip(&s.y) {
                let e = y - g * *q;
                ss += e.norm_squared();
                if use_seg[seg_ms.len()] {
                    scatter += e * e.transpose();
                }
            }
            seg_ms.push(ss / s.q.len() as f64);
        }
        let s_cov = scatter / dof;
        let mut cov = s_cov / qq;
        let mut g_out = g;
        let gh0 = g.normalize();
        let free = (g.norm(), (gh0.transpose() * cov * gh0)[(0, 0)].max(0.0).sqrt());
        if let Some(m) = known_magnitude {
            let gh = g.normalize();
            let p = Matrix3::identity() - gh * gh.transpose();
            let k = m / g.norm();
            cov = p * cov * p.transpose() * (k * k);
            g_out = gh * m;
        }
        result = Some(GravityEstimate {
            g_m_s2: g_out,
            cov,
            n_segments: ns,
            n_frames: nf,
            magnitude_known: known_magnitude.is_some(),
            given: false,
            fitted_magnitude_m_s2: free.0,
            fitted_magnitude_err_m_s2: free.1,
        });
        if pass == 0 {
            let limit = max_rms_ratio * s_cov.trace().sqrt();
            let before = use_seg.iter().filter(|u| **u).count();
            for (u, ms) in use_seg.iter_mut().zip(&seg_ms) {
                *u = ms.sqrt() <= limit;
            }
            if use_seg.iter().filter(|u| **u).count() == before {
                break;
            }
        }
    }
    result
}

/// The angle between the beam direction and the up −ĝ, rad.
pub fn beam_gravity_angle(beam: &BeamAxis, gravity: &GravityEstimate) -> f64 {
    beam.direction.dot(&gravity.up()).clamp(-1.0, 1.0).acos()
}

/// A campaign mean over flights with its standard error.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct CampaignMean {
    pub mean: [f64; 2],
    pub err: [f64; 2],
}

impl CampaignMean {
    /// χ² of the mean against zero (independent components).
    pub fn chi2(&self) -> f64 {
        (0..2)
            .map(|i| match (self.mean[i], self.err[i]) {
                (m, e) if e > 0.0 => (m / e).powi(2),
                (0.0, _) => 0.0,
                _ => f64::INFINITY,
            })
            .sum()
    }
}

/// The campaign's mean offset (r_x, r_y) and mean tilt (θx, θy) from the beam
/// axis: the mean of each flight's mean over its pulses, with the standard
/// error from the spread of the flight means (the flights are independent;
/// pulses of one flight are not). A non-zero mean, when the launches are
/// centred on the beam, is the sign of a beam axis that is not the assumed
/// one. `None` with fewer than 3 flights.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct CampaignAlignment {
    pub n_flights: usize,
    pub offset_m: CampaignMean,
    pub tilt_rad: CampaignMean,
}

impl CampaignAlignment {
    pub fn from_pulses(records: &[MeasuredPulse]) -> Option<Self> {
        let mut per_flight: Vec<(u32, [f64; 4], usize)> = Vec::new();
        for r in records {
            let g = &r.geometry;
            let v = [g.r_x_m.value, g.r_y_m.value, g.theta_x_rad.value, g.theta_y_rad.value];
            match per_flight.last_mut() {
                Some((f, s, n)) if *f == r.flight => {
                    for i in 0..4 {
                        s[i] += v[i];
                    }
                    *n += 1;
                }
                _ => per_flight.push((r.flight, v, 1)),
            }
        }
        let nf = per_flight.len();
        if nf < 3 {
            return None;
        }
        let means: Vec<[f64; 4]> = per_flight.iter().map(|(_, s, n)| s.map(|x| x / *n as f64)).collect();
        let stat = |i: usize| {
            let m = means.iter().map(|v| v[i]).sum::<f64>() / nf as f64;
            let var = means.iter().map(|v| (v[i] - m).powi(2)).sum::<f64>() / (nf - 1) as f64;
            (m, (var / nf as f64).sqrt())
        };
        let (a, b, c, d) = (stat(0), stat(1), stat(2), stat(3));
        Some(CampaignAlignment {
            n_flights: nf,
            offset_m: CampaignMean { mean: [a.0, b.0], err: [a.1, b.1] },
            tilt_rad: CampaignMean { mean: [c.0, d.0], err: [c.1, d.1] },
        })
    }

    /// The mean offset or the mean tilt is significant ([`MISALIGNMENT_CHI2`]).
    pub fn significant(&self) -> bool {
        self.offset_m.chi2() > MISALIGNMENT_CHI2 || self.tilt_rad.chi2() > MISALIGNMENT_CHI2
    }
}

/// Where the beam axis came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum BeamSource {
    /// Not given: the vertical (−ĝ) through the calibration origin.
    #[default]
    Assumed,
    /// From `lab.json` or the flags.
    Given,
}

/// What the ingest found and used of the lab frame.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct LabSummary {
    /// The gravity vector used (calibration frame), m/s², and how it came.
    pub gravity_m_s2: [f64; 3],
    pub gravity_given: bool,
    pub gravity_segments: usize,
    pub tilt: LabTilt,
    pub beam_point_m: [f64; 3],
    pub beam_direction: [f64; 3],
    pub beam_source: BeamSource,
    /// Angle between the beam and the up, rad.
    pub beam_gravity_angle_rad: f64,
    pub alignment: Option<CampaignAlignment>,
}

impl LabSummary {
    /// The warnings a physicist must read: a significant lab tilt, a beam
    /// that is not vertical, a likely misalignment of an assumed beam axis.
    pub fn warnings(&self) -> Vec<String> {
        let mut w = Vec::new();
        let t = &self.tilt;
        if !self.gravity_given && t.significant() {
            w.push(format!(
                "the calibration frame is tilted by {:.3} ± {:.3} mrad from level (tilt_x {:+.3} mrad, tilt_y {:+.3} mrad, from {} free-flight segments); the estimated gravity vector is used",
                1e3 * t.tilt_rad,
                1e3 * t.tilt_err_rad,
                1e3 * t.tilt_xy_rad[0],
                1e3 * t.tilt_xy_rad[1],
                self.gravity_segments
            ));
        }
        if self.beam_gravity_angle_rad > BEAM_GRAVITY_WARN_RAD {
            w.push(format!(
                "the beam is {:.3} mrad off the vertical (threshold {:.1} mrad): the stability analysis and the simulators take the beam as vertical (the paper's dynamics) and neglect the lateral weight m·g·sin(angle)",
                1e3 * self.beam_gravity_angle_rad,
                1e3 * BEAM_GRAVITY_WARN_RAD
            ));
        }
        if self.beam_source == BeamSource::Assumed
            && let Some(a) = &self.alignment
            && a.significant()
        {
            let (o, th) = (&a.offset_m, &a.tilt_rad);
            w.push(format!(
                "likely beam misalignment: over {} flights the craft sits at a mean offset (x, y) = ({:+.3} ± {:.3}, {:+.3} ± {:.3}) mm and mean tilt (θx, θy) = ({:+.2} ± {:.2}, {:+.2} ± {:.2}) mrad from the assumed beam (vertical through the calibration origin); give the beam axis in lab.json or with --beam-point-m/--beam-direction",
                a.n_flights,
                1e3 * o.mean[0],
                1e3 * o.err[0],
                1e3 * o.mean[1],
                1e3 * o.err[1],
                1e3 * th.mean[0],
                1e3 * th.err[0],
                1e3 * th.mean[1],
                1e3 * th.err[1]
            ));
        }
        w
    }
}

impl std::fmt::Display for LabSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let t = &self.tilt;
        let g = self.gravity_m_s2;
        if self.gravity_given {
            writeln!(f, "lab frame: gravity given, g = ({:.6}, {:.6}, {:.6}) m/s²", g[0], g[1], g[2])?;
        } else {
            writeln!(
                f,
                "lab frame: gravity from {} free-flight segments (free-fit |g| = {:.5} ± {:.1e} m/s²), tilt {:.3} ± {:.3} mrad (tilt_x {:+.3}, tilt_y {:+.3} mrad)",
                self.gravity_segments,
                t.g_m_s2,
                t.g_err_m_s2,
                1e3 * t.tilt_rad,
                1e3 * t.tilt_err_rad,
                1e3 * t.tilt_xy_rad[0],
                1e3 * t.tilt_xy_rad[1]
            )?;
        }
        let (p, d) = (self.beam_point_m, self.beam_direction);
        writeln!(
            f,
            "beam axis ({}): point ({:.4}, {:.4}, {:.4}) m, direction ({:.6}, {:.6}, {:.6}); beam–gravity angle {:.3} mrad",
            match self.beam_source {
                BeamSource::Assumed => "assumed vertical",
                BeamSource::Given => "given",
            },
            p[0],
            p[1],
            p[2],
            d[0],
            d[1],
            d[2],
            1e3 * self.beam_gravity_angle_rad
        )?;
        if let Some(a) = &self.alignment {
            writeln!(
                f,
                "campaign mean from the beam axis ({} flights): offset ({:+.3} ± {:.3}, {:+.3} ± {:.3}) mm, tilt ({:+.2} ± {:.2}, {:+.2} ± {:.2}) mrad",
                a.n_flights,
                1e3 * a.offset_m.mean[0],
                1e3 * a.offset_m.err[0],
                1e3 * a.offset_m.mean[1],
                1e3 * a.offset_m.err[1],
                1e3 * a.tilt_rad.mean[0],
                1e3 * a.tilt_rad.err[0],
                1e3 * a.tilt_rad.mean[1],
                1e3 * a.tilt_rad.err[1]
            )?;
        }
        for w in self.warnings() {
            writeln!(f, "warning: {w}")?;
        }
        Ok(())
    }
}

/// How the ingest gets the gravity vector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GravitySetting {
    /// Estimated from the campaign's free-flight segments (the default);
    /// `magnitude_m_s2` fixes |g| (default g₀; `None`: fitted).
    Estimate { magnitude_m_s2: Option<f64> },
    /// Given: the free-fall acceleration in the calibration frame, m/s².
    Given(Vector3<f64>),
}

impl Default for GravitySetting {
    /// The direction estimated, |g| = g₀.
    fn default() -> Self {
        GravitySetting::Estimate { magnitude_m_s2: Some(G0) }
    }
}

impl GravitySetting {
    /// The vector to start from (the phase search before the estimate): the
    /// given one, or straight down at the known magnitude or g₀.
    pub fn nominal(&self) -> Vector3<f64> {
        match self {
            GravitySetting::Given(g) => *g,
            GravitySetting::Estimate { magnitude_m_s2 } => Vector3::new(0.0, 0.0, -magnitude_m_s2.unwrap_or(G0)),
        }
    }
}

impl LabSummary {
    /// (name, value with unit) rows for a report table.
    pub fn rows(&self) -> Vec<(String, String)> {
        let t = &self.tilt;
        let g = self.gravity_m_s2;
        let mut r = vec![
            (
                "gravity".to_string(),
                if self.gravity_given {
                    "given".to_string()
                } else {
                    format!("estimated from {} free-flight segments", self.gravity_segments)
                },
            ),
            ("g (calibration frame)".into(), format!("({:.6}, {:.6}, {:.6}) m/s²", g[0], g[1], g[2])),
            ("|g| (free fit, a scale check)".into(), format!("{:.5} ± {:.1e} m/s²", t.g_m_s2, t.g_err_m_s2)),
            ("lab tilt".into(), format!("{:.3} ± {:.3} mrad", 1e3 * t.tilt_rad, 1e3 * t.tilt_err_rad)),
            (
                "tilt_x, tilt_y".into(),
                format!(
                    "{:+.3} ± {:.3}, {:+.3} ± {:.3} mrad",
                    1e3 * t.tilt_xy_rad[0],
                    1e3 * t.tilt_xy_cov[0][0].max(0.0).sqrt(),
                    1e3 * t.tilt_xy_rad[1],
                    1e3 * t.tilt_xy_cov[1][1].max(0.0).sqrt()
                ),
            ),
            ("beam–gravity angle".into(), format!("{:.3} mrad", 1e3 * self.beam_gravity_angle_rad)),
        ];
        for w in self.warnings() {
            r.push(("warning".into(), w));
        }
        r
    }
}

impl LabSummary {
    /// The beam frame the pulse quantities were measured in.
    pub fn beam_frame(&self) -> BeamFrame {
        BeamFrame::new(&BeamAxis { point_m: self.beam_point_m.into(), direction: self.beam_direction.into() })
    }
}

/// The tag of `lab.json`.
pub const LAB_FORMAT: &str = "fitcoupling-lab/1";

/// What `lab.json` (or the flags) say about the lab, checked.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LabFile {
    pub beam: Option<BeamAxis>,
    /// The free-fall acceleration, calibration frame, m/s².
    pub gravity_m_s2: Option<Vector3<f64>>,
}

/// Read the three numbers of `field` from a JSON value (numbers, or the
/// strings "NaN"/"Infinity"/"-Infinity" that non-standard writers produce).
fn vec3(v: &serde_json::Value, field: &str) -> Result<[f64; 3], LabError> {
    let num = |x: &serde_json::Value| match x {
        serde_json::Value::Number(n) => n.as_f64(),
        serde_json::Value::String(s) => match s.as_str() {
            "NaN" => Some(f64::NAN),
            "Infinity" => Some(f64::INFINITY),
            "-Infinity" => Some(f64::NEG_INFINITY),
            _ => None,
        },
        _ => None,
    };
    let arr = v.as_array().filter(|a| a.len() == 3).ok_or_else(|| invalid(field, "an array of three numbers", v))?;
    let mut out = [0.0; 3];
    for (i, x) in arr.iter().enumerate() {
        out[i] = num(x).ok_or_else(|| invalid(&format!("{field}[{i}]"), "a number", x))?;
    }
    Ok(out)
}

fn object<'a>(
    v: &'a serde_json::Value,
    field: &str,
    known: &[&str],
) -> Result<&'a serde_json::Map<String, serde_json::Value>, LabError> {
    let o = v.as_object().ok_or_else(|| invalid(field, "an object", v))?;
    if let Some(k) = o.keys().find(|k| !known.contains(&k.as_str())) {
        let name = if field.is_empty() { k.clone() } else { format!("{field}.{k}") };
        return Err(invalid(&name, &format!("one of the fields {}", known.join(", ")), "an unknown field"));
    }
    Ok(o)
}

impl LabFile {
    /// Parse and check a `fitcoupling-lab/1` document (see `docs/formats.md`).
    pub fn from_json(v: &serde_json::Value) -> Result<Self, LabError> {
        let o = object(v, "", &["format", "beam", "gravity"])?;
        match o.get("format").and_then(|f| f.as_str()) {
            Some(LAB_FORMAT) => {}
            Some(other) => return Err(invalid("format", &format!("\"{LAB_FORMAT}\""), format!("\"{other}\""))),
            None => return Err(invalid("format", &format!("\"{LAB_FORMAT}\""), "nothing")),
        }
        let beam = match o.get("beam") {
            None => None,
            Some(b) => {
                let b = object(b, "beam", &["point_m", "direction"])?;
                let get = |k: &str| b.get(k).ok_or_else(|| invalid(&format!("beam.{k}"), "three numbers", "nothing"));
                let point = vec3(get("point_m")?, "beam.point_m")?;
                let dir = vec3(get("direction")?, "beam.direction")?;
                Some(BeamAxis::new("beam", point, dir)?)
            }
        };
        let gravity_m_s2 = match o.get("gravity") {
            None => None,
            Some(g) => {
                let g = object(g, "gravity", &["direction", "magnitude_m_s2"])?;
                let d = g.get("direction").ok_or_else(|| invalid("gravity.direction", "three numbers", "nothing"))?;
                let d = unit_direction("gravity.direction", vec3(d, "gravity.direction")?)?;
                let m = match g.get("magnitude_m_s2") {
                    None => G0,
                    Some(m) => match m.as_f64() {
                        Some(m) if m.is_finite() && m > 0.0 => m,
                        _ => return Err(invalid("gravity.magnitude_m_s2", "a positive number", m)),
                    },
                };
                Some(gravity_vector("gravity.direction", (d * m).into())?)
            }
        };
        Ok(LabFile { beam, gravity_m_s2 })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Attitude;
    use crate::ingest::pose::Repairs;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    fn pose(t: f64, p: Vector3<f64>) -> Pose {
        Pose {
            flight: 1,
            frame: 0,
            t_s: t,
            com_m: p,
            rotation: Rotation3::identity(),
            axis: Vector3::z(),
            attitude: Attitude::from_axis(&Vector3::z()),
            rms_residual_m: 0.0,
            n_markers: 8,
            repairs: Repairs::default(),
        }
    }

    /// 200 segments of 18 frames at 500 fps (hover_a's), each with its own
    /// start and velocity, under `g`, with per-axis noise `sigma`.
    fn segments(g: &Vector3<f64>, sigma: f64, seed: u64) -> Vec<Vec<Pose>> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let n = Normal::new(0.0, 1.0).unwrap();
        (0..200)
            .map(|s| {
                let x0 = Vector3::new(0.001 * s as f64, -0.002, 0.06);
                let v0 = Vector3::new(0.01, -0.02, 0.2 - 0.001 * s as f64);
                (0..18)
                    .map(|i| {
                        let tau = i as f64 / 500.0;
                        let e = Vector3::new(n.sample(&mut rng), n.sample(&mut rng), n.sample(&mut rng)) * sigma;
                        pose(0.04 * s as f64 + tau, x0 + v0 * tau + 0.5 * g * tau * tau + e)
                    })
                    .collect()
            })
            .collect()
    }

    fn tilted_g(tx: f64, ty: f64) -> Vector3<f64> {
        -Vector3::new(tx.tan(), ty.tan(), 1.0).normalize() * G0
    }

    #[test]
    fn noise_free_segments_give_the_gravity_vector_exactly() {
        let g = tilted_g(0.003, -0.001);
        let segs = segments(&g, 0.0, 1);
        let refs: Vec<&[Pose]> = segs.iter().map(Vec::as_slice).collect();
        let est = estimate_gravity(&refs, None, 3.0).unwrap();
        assert!((est.g_m_s2 - g).norm() < 1e-9 * G0, "{} vs {g}", est.g_m_s2);
        let t = est.tilt();
        assert!((t.tilt_xy_rad[0] - 0.003).abs() < 1e-9 && (t.tilt_xy_rad[1] + 0.001).abs() < 1e-9, "{t:?}");
        // |g| known: the same direction at that magnitude.
        let known = estimate_gravity(&refs, Some(9.8), 3.0).unwrap();
        assert!((known.g_m_s2 - g.normalize() * 9.8).norm() < 1e-9, "{}", known.g_m_s2);
    }

    /// Over 300 noisy campaigns the tilt's z-scores against the truth have
    /// mean 0 and sd 1 (the reported covariance is the estimate's spread).
    #[test]
    fn gravity_estimate_errors_are_calibrated() {
        let g = tilted_g(0.002, 0.0);
        let (mut zx, mut zg) = (Vec::new(), Vec::new());
        for seed in 0..300 {
            let segs = segments(&g, 3e-5, seed);
            let refs: Vec<&[Pose]> = segs.iter().map(Vec::as_slice).collect();
            let est = estimate_gravity(&refs, None, 3.0).unwrap();
            let t = est.tilt();
            zx.push((t.tilt_xy_rad[0] - 0.002) / t.tilt_xy_cov[0][0].sqrt());
            zg.push((t.g_m_s2 - G0) / t.g_err_m_s2);
        }
        for (name, z) in [("tilt_x", &zx), ("|g|", &zg)] {
            let m = z.iter().sum::<f64>() / z.len() as f64;
            let sd = (z.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (z.len() - 1) as f64).sqrt();
            assert!(m.abs() < 0.2 && (sd - 1.0).abs() < 0.12, "{name}: mean z {m}, sd z {sd}");
        }
    }

    #[test]
    fn beam_frame_measures_from_the_beam_line() {
        let beam = BeamAxis::new("beam", [0.002, -0.001, 0.0], [0.005, 0.0, (1.0f64 - 0.005 * 0.005).sqrt()]).unwrap();
        let f = BeamFrame::new(&beam);
        let d = (f.vector(&beam.direction) - Vector3::z()).norm();
        assert!(d < 1e-14, "{d:e}");
        // A point on the axis has no lateral offset; 1 mm across it has 1 mm.
        let on = beam.point_m + 0.07 * beam.direction;
        let p = f.point(&on);
        assert!(p.x.abs() < 1e-14 && p.y.abs() < 1e-14 && (p.z - 0.07).abs() < 1e-14, "{p}");
        let across = on + Vector3::y() * 1e-3;
        assert!((f.point(&across).y - 1e-3).abs() < 1e-14);
    }

    #[test]
    fn lab_file_is_checked_field_by_field() {
        let parse = |s: &str| LabFile::from_json(&serde_json::from_str(s).unwrap());
        let ok = parse(r#"{"format": "fitcoupling-lab/1", "beam": {"point_m": [0.002, 0, 0], "direction": [0, 0, 1]}, "gravity": {"direction": [0, 0, -1]}}"#).unwrap();
        assert_eq!(ok.beam.unwrap().point_m, Vector3::new(0.002, 0.0, 0.0));
        assert_eq!(ok.gravity_m_s2, Some(Vector3::new(0.0, 0.0, -G0)));
        for (s, field) in [
            (
                r#"{"format": "fitcoupling-lab/1", "beam": {"point_m": [0, 0, 0], "direction": [0, 0, 0]}}"#,
                "beam.direction",
            ),
            (
                r#"{"format": "fitcoupling-lab/1", "beam": {"point_m": [0, 0, 0], "direction": [0, 0, 1.01]}}"#,
                "beam.direction",
            ),
            (
                r#"{"format": "fitcoupling-lab/1", "beam": {"point_m": [0, "NaN", 0], "direction": [0, 0, 1]}}"#,
                "beam.point_m",
            ),
            (r#"{"format": "fitcoupling-lab/3"}"#, "format"),
            (r#"{"beam": {"point_m": [0, 0, 0], "direction": [0, 0, 1]}}"#, "format"),
            (r#"{"format": "fitcoupling-lab/1", "gravity": {"direction": [0, 0, 1]}}"#, "gravity.direction"),
        ] {
            let e = parse(s).unwrap_err().to_string();
            assert!(e.starts_with(field), "{s}: {e}");
        }
    }

    #[test]
    fn campaign_alignment_is_the_mean_over_flights() {
        let mut recs = Vec::new();
        for (flight, x) in [(1u32, 0.0019), (2, 0.0021), (3, 0.0020), (4, 0.0022)] {
            for _ in 0..3 {
                let mut r = MeasuredPulse { flight, ..Default::default() };
                r.geometry.r_x_m.value = x;
                recs.push(r);
            }
        }
        let a = CampaignAlignment::from_pulses(&recs).unwrap();
        assert_eq!(a.n_flights, 4);
        assert!((a.offset_m.mean[0] - 0.00205).abs() < 1e-12);
        // sd of (1.9, 2.1, 2.0, 2.2) mm is 0.129 mm; / √4.
        assert!((a.offset_m.err[0] - 0.000129099 / 2.0).abs() < 1e-8, "{}", a.offset_m.err[0]);
        assert!(a.offset_m.chi2() > MISALIGNMENT_CHI2 && a.significant());
    }
}
