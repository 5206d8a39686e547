//! Triangulation: DLT linear least squares from every camera that sees a
//! marker, and the optional estimate of constant sub-frame time offsets
//! between cameras.
//!
//! Each camera that sees the marker at (u, v) gives two linear equations in
//! the lab position (x, y, z) (rearranged from the projection in
//! [`crate::camera`]):
//!
//! (L1−L9u)x + (L2−L10u)y + (L3−L11u)z = u − L4,
//! (L5−L9v)x + (L6−L10v)y + (L7−L11v)z = v − L8.
//!
//! All 2n equations are stacked, two rows per camera, and solved by least
//! squares (Givens QR, accumulated row by row, no heap). A well-known
//! open-source implementation stacks the rows at wrong offsets and silently
//! drops an equation with two cameras; the tests check ours against the
//! normal equations of the full 2n-row system.
//!
//! The linear equations are the reprojection errors multiplied by the
//! camera's denominator w = L9x+L10y+L11z+1; [`triangulate`] therefore solves
//! once more with each camera's rows divided by w at the first solution,
//! which makes the estimate the (first-order) minimum of the pixel
//! reprojection error, and its covariance σ²·(JᵀJ)⁻¹, J = ∂(u,v)/∂(x,y,z).

use nalgebra::{Matrix3, Vector3};

use crate::camera::{Dlt, Rig};

/// One camera's view of a marker.
#[derive(Debug, Clone, Copy)]
pub struct Sight<'a> {
    pub camera: &'a Dlt,
    pub u_px: f64,
    pub v_px: f64,
}

/// A triangulated marker.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Triangulated {
    /// Lab position, m.
    pub position_m: Vector3<f64>,
    /// RMS reprojection distance over the cameras, px: √(Σ(δu²+δv²)/n_cameras).
    pub residual_px: f64,
    pub n_cameras: usize,
    /// (JᵀJ)⁻¹, m²/px²: the position covariance per unit pixel variance.
    pub cov_m2_per_px2: Matrix3<f64>,
}

/// Why a marker cannot be triangulated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TriangulateError {
    #[error("triangulation needs at least 2 cameras, found {found}")]
    TooFewCameras { found: usize },
    #[error("non-finite pixel coordinate ({u_px}, {v_px})")]
    NonFinite { u_px: f64, v_px: f64 },
    #[error("the cameras' rays are (nearly) parallel: the position is not determined")]
    Degenerate,
    #[error("time-offset estimate: {what}")]
    Offsets { what: String },
}

/// Least squares in three unknowns, accumulated one row at a time by Givens
/// rotations into an upper-triangular R and Qᵀb. No heap allocation.
#[derive(Debug, Clone, Copy, Default)]
pub struct Lsq3 {
    r: [[f64; 3]; 3],
    z: [f64; 3],
    rss: f64,
    rows: usize,
    scale: f64,
}

impl Lsq3 {
    pub fn new() -> Self {
        Self::default()
    }

    /// Add the equation a·x = b.
    #[inline]
    pub fn add_row(&mut self, mut a: [f64; 3], mut b: f64) {
        self.rows += 1;
        self.scale = self.scale.max(a[0].abs()).max(a[1].abs()).max(a[2].abs());
        for k in 0..3 {
            if a[k] == 0.0 {
                continue;
            }
            let rkk = self.r[k][k];
            // sqrt(x² + y²) rather than hypot: 3× faster, and pixel-scale
            // coefficients are far from overflow (garbage overflows to NaN → Degenerate).
            let h = (rkk * rkk + a[k] * a[k]).sqrt();
            let (c, s) = (rkk / h, a[k] / h);
            self.r[k][k] = h;
            #[allow(clippy::needless_range_loop)]
            for j in k + 1..3 {
                let rkj = self.r[k][j];
                self.r[k][j] = c * rkj + s * a[j];
                a[j] = -s * rkj + c * a[j];
            }
            let zk = self.z[k];
            self.z[k] = c * zk + s * b;
            b = -s * zk + c * b;
        }
        self.rss += b * b;
    }

    /// Number of equations added.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Residual sum of squares at the solution.
    pub fn rss(&self) -> f64 {
        self.rss
    }

    /// The least-squares solution, or `None` when the system is (nearly)
    /// rank-deficient (a diagonal of R below 1e-10 of the largest coefficient).
    pub fn solve(&self) -> Option<Vector3<f64>> {
        let tol = 1e-10 * self.scale;
        if self.rows < 3
            || (0..3).any(|k| {
                let d = self.r[k][k].abs();
                d.is_nan() || d <= tol
            })
        {
            return None;
        }
        let r = &self.r;
        let x2 = self.z[2] / r[2][2];
        let x1 = (self.z[1] - r[1][2] * x2) / r[1][1];
        let x0 = (self.z[0] - r[0][1] * x1 - r[0][2] * x2) / r[0][0];
        Some(Vector3::new(x0, x1, x2))
    }

    /// (AᵀA)⁻¹ = R⁻¹R⁻ᵀ (meaningful when [`Lsq3::solve`] succeeds).
    pub fn cov_unscaled(&self) -> Matrix3<f64> {
        let r = &self.r;
        let rm = Matrix3::new(r[0][0], r[0][1], r[0][2], 0.0, r[1][1], r[1][2], 0.0, 0.0, r[2][2]);
        match rm.try_inverse() {
            Some(ri) => ri * ri.transpose(),
            None => Matrix3::from_element(f64::INFINITY),
        }
    }
}

#[inline]
fn add_sight(lsq: &mut Lsq3, s: &Sight, weight: f64) {
    let l = &s.camera.0;
    let (u, v) = (s.u_px, s.v_px);
    lsq.add_row(
        [(l[0] - l[8] * u) * weight, (l[1] - l[9] * u) * weight, (l[2] - l[10] * u) * weight],
        (u - l[3]) * weight,
    );
    lsq.add_row(
        [(l[4] - l[8] * v) * weight, (l[5] - l[9] * v) * weight, (l[6] - l[10] * v) * weight],
        (v - l[7]) * weight,
    );
}

fn check(sights: &[Sight]) -> Result<(), TriangulateError> {
    if sights.len() < 2 {
        return Err(TriangulateError::TooFewCameras { found: sights.len() });
    }
    for s in sights {
        if !(s.u_px.is_finite() && s.v_px.is_finite()) {
            return Err(TriangulateError::NonFinite { u_px: s.u_px, v_px: s.v_px });
        }
    }
    Ok(())
}

/// The plain DLT solution: the 2n equations above, unweighted, by least squares.
pub fn triangulate_linear(sights: &[Sight]) -> Result<Vector3<f64>, TriangulateError> {
    check(sights)?;
    let mut lsq = Lsq3::new();
    for s in sights {
        add_sight(&mut lsq, s, 1.0);
    }
    lsq.solve().ok_or(TriangulateError::Degenerate)
}

/// DLTdv's reconstruction of one point (`dlt_reconstruct` in DLTdv 5–8 and
/// easyWand): the unweighted least-squares solution of the 2n equations
/// above, with DLTdv's residual (`rrmse`, as DLTdv 8 writes it to
/// `xyzres.csv`): √(Σ(δu² + δv²)/(2n − 3)), the pixel reprojection errors over
/// the n cameras used, per degree of freedom. (DLTdv 5–7's `dlt_reconstruct`
/// returned the algebraic residual of the linear system instead, which is the
/// reprojection error times each camera's w.)
pub fn dlt_reconstruct(sights: &[Sight]) -> Result<(Vector3<f64>, f64), TriangulateError> {
    let x = triangulate_linear(sights)?;
    Ok((x, dltdv_residual_px(sights, &x)))
}

/// DLTdv's residual of a reconstructed point: √(Σ(δu² + δv²)/(2n − 3)), px.
pub fn dltdv_residual_px(sights: &[Sight], x: &Vector3<f64>) -> f64 {
    let ss: f64 = sights
        .iter()
        .map(|s| {
            let (u, v) = s.camera.project(x);
            (u - s.u_px).powi(2) + (v - s.v_px).powi(2)
        })
        .sum();
    (ss / (2 * sights.len()).saturating_sub(3).max(1) as f64).sqrt()
}

/// Triangulate one marker from two or more cameras: the linear DLT solution,
/// refined once with each camera's equations divided by its denominator w, so
/// that the least squares is over pixel residuals. Also returns the RMS
/// reprojection residual and the covariance per unit pixel variance.
pub fn triangulate(sights: &[Sight]) -> Result<Triangulated, TriangulateError> {
    triangulate_weighted(sights, |_| 1.0).map(|(t, _)| t)
}

/// [`triangulate`] with relative pixel variances `kappa(i)` for sight i (the
/// refined solve weights its rows by 1/√κ); also returns the weighted sum of
/// squared pixel residuals Σ(δu²+δv²)/κ. `residual_px` stays unweighted and
/// the covariance is per unit variance of a κ = 1 pixel.
pub fn triangulate_weighted(
    sights: &[Sight],
    kappa: impl Fn(usize) -> f64,
) -> Result<(Triangulated, f64), TriangulateError> {
    triangulate_seeded(sights, kappa, None)
}

/// [`triangulate_weighted`], with the cameras' denominators w taken at
/// `seed` (e.g. the marker's position in the previous frame) when it is
/// given and finite, which skips the unweighted first pass. The weights only
/// need to be approximate: a seed off by δ changes w by ~|L9..11|·δ, a
/// second-order effect on the solution; exact data are still solved exactly.
pub fn triangulate_seeded(
    sights: &[Sight],
    kappa: impl Fn(usize) -> f64,
    seed: Option<&Vector3<f64>>,
) -> Result<(Triangulated, f64), TriangulateError> {
    let x0 = match seed {
        Some(s) if s.iter().all(|v| v.is_finite()) => {
            check(sights)?;
            *s
        }
        _ => triangulate_linear(sights)?,
    };
    let mut lsq = Lsq3::new();
    for (i, s) in sights.iter().enumerate() {
        let w = s.camera.w(&x0);
        let k = kappa(i);
        if !(w.is_finite() && w != 0.0 && k > 0.0) {
            return Err(TriangulateError::Degenerate);
        }
        add_sight(&mut lsq, s, 1.0 / (w.abs() * k.sqrt()));
    }
    let x = lsq.solve().ok_or(TriangulateError::Degenerate)?;
    let (mut ss, mut wss) = (0.0, 0.0);
    for (i, s) in sights.iter().enumerate() {
        let (u, v) = s.camera.project(&x);
        let r2 = (u - s.u_px).powi(2) + (v - s.v_px).powi(2);
        ss += r2;
        wss += r2 / kappa(i);
    }
    let t = Triangulated {
        position_m: x,
        residual_px: (ss / sights.len() as f64).sqrt(),
        n_cameras: sights.len(),
        cov_m2_per_px2: lsq.cov_unscaled(),
    };
    Ok((t, wss))
}

/// How each point of a pixel grid is solved ([`reconstruct_grid`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// DLTdv's unweighted linear least squares ([`dlt_reconstruct`]): the
    /// reference reconstruction of DLTdv, easyWand and Argus.
    Dltdv,
    /// Ours ([`triangulate`]): the linear solution refined once with each
    /// camera's equations divided by its denominator w, i.e. least squares in
    /// pixels. It differs from DLTdv's by a fraction of the noise when the
    /// cameras' w differ (cameras at different distances), and not at all on
    /// exact data.
    Weighted,
}

/// One reconstructed point of a grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridPoint {
    pub position_m: Vector3<f64>,
    /// DLTdv's residual, √(Σ(δu² + δv²)/(2n − 3)), px.
    pub residual_px: f64,
    pub n_cameras: usize,
}

/// Every point of a pixel grid reconstructed, with per-camera statistics.
#[derive(Debug, Clone, PartialEq)]
pub struct GridReconstruction {
    /// `points[row][point]`: `None` where fewer than 2 cameras saw the point
    /// (or their rays were parallel).
    pub points: Vec<Vec<Option<GridPoint>>>,
    /// Per camera (index = camera number − 1): RMS reprojection distance over
    /// the points it helped reconstruct, px (NaN if none).
    pub camera_rms_px: Vec<f64>,
    /// Per camera: the number of those points.
    pub camera_points: Vec<usize>,
    /// Points seen by ≥ 2 cameras whose rays were (nearly) parallel.
    pub degenerate: usize,
}

/// Reconstruct `uv_px[row][point][camera − 1]` (NaN: not seen) with `rig`.
/// Cameras beyond the rig are ignored (the caller checks the counts).
pub fn reconstruct_grid(rig: &Rig, uv_px: &[Vec<Vec<[f64; 2]>>], method: Method) -> GridReconstruction {
    let nc = rig.n_cameras();
    let (mut ss, mut n) = (vec![0.0; nc], vec![0usize; nc]);
    let mut degenerate = 0;
    let mut sights: Vec<Sight> = Vec::with_capacity(nc);
    let mut cams: Vec<usize> = Vec::with_capacity(nc);
    let points = uv_px
        .iter()
        .map(|row| {
            row.iter()
                .map(|per_cam| {
                    sights.clear();
                    cams.clear();
                    for (c, p) in per_cam.iter().enumerate().take(nc) {
                        if p[0].is_finite() && p[1].is_finite() {
                            sights.push(Sight { camera: &rig.cameras[c], u_px: p[0], v_px: p[1] });
                            cams.push(c);
                        }
                    }
                    if sights.len() < 2 {
                        return None;
                    }
                    let x = match method {
                        Method::Dltdv => triangulate_linear(&sights),
                        Method::Weighted => triangulate(&sights).map(|t| t.position_m),
                    };
                    let Ok(x) = x else {
                        degenerate += 1;
                        return None;
                    };
                    for (s, &c) in sights.iter().zip(&cams) {
                        let (u, v) = s.camera.project(&x);
                        ss[c] += (u - s.u_px).powi(2) + (v - s.v_px).powi(2);
                        n[c] += 1;
                    }
                    Some(GridPoint {
                        position_m: x,
                        residual_px: dltdv_residual_px(&sights, &x),
                        n_cameras: sights.len(),
                    })
                })
                .collect()
        })
        .collect();
    let camera_rms_px = ss.iter().zip(&n).map(|(s, &k)| if k > 0 { (s / k as f64).sqrt() } else { f64::NAN }).collect();
    GridReconstruction { points, camera_rms_px, camera_points: n, degenerate }
}

/// Dense 2D tracks of one flight: the observation of marker m by camera c
/// (0-based: camera number − 1) in frame i is `uv_px[(i·n_markers + m)·n_cameras + c]`,
/// NaN where it was not seen.
#[derive(Debug, Clone, PartialEq)]
pub struct ImageGrid {
    pub times_s: Vec<f64>,
    pub n_markers: usize,
    pub n_cameras: usize,
    pub uv_px: Vec<[f64; 2]>,
}

impl ImageGrid {
    /// An empty (all-NaN) grid.
    pub fn new(times_s: Vec<f64>, n_markers: usize, n_cameras: usize) -> Self {
        let n = times_s.len() * n_markers * n_cameras;
        ImageGrid { times_s, n_markers, n_cameras, uv_px: vec![[f64::NAN; 2]; n] }
    }

    pub fn n_frames(&self) -> usize {
        self.times_s.len()
    }

    #[inline]
    pub fn index(&self, frame: usize, marker: usize, camera: usize) -> usize {
        (frame * self.n_markers + marker) * self.n_cameras + camera
    }

    #[inline]
    pub fn get(&self, frame: usize, marker: usize, camera: usize) -> [f64; 2] {
        self.uv_px[self.index(frame, marker, camera)]
    }

    /// Camera `camera`'s tracks resampled at the nominal frame times, when its
    /// frames were really exposed `offset_s` later (t_true = t_frame + offset):
    /// linear interpolation between the neighbouring frames of the same marker
    /// (extrapolation from the other side where a neighbour is missing; NaN
    /// where both are). Other cameras are copied unchanged.
    pub fn shifted(&self, camera: usize, offset_s: f64) -> ImageGrid {
        let mut out = self.clone();
        if offset_s == 0.0 || camera >= self.n_cameras {
            return out;
        }
        let n = self.n_frames();
        for m in 0..self.n_markers {
            for i in 0..n {
                let t = self.times_s[i] - offset_s; // wanted sample, in this camera's own (nominal) time
                let (a, b) =
                    if offset_s > 0.0 { (i.checked_sub(1), Some(i)) } else { (Some(i), (i + 1 < n).then_some(i + 1)) };
                let pick = |k: Option<usize>| k.map(|k| (self.times_s[k], self.get(k, m, camera)));
                let va = pick(a).filter(|(_, p)| p[0].is_finite());
                let vb = pick(b).filter(|(_, p)| p[0].is_finite());
                let alt = if offset_s > 0.0 { pick((i + 1 < n).then_some(i + 1)) } else { pick(i.checked_sub(1)) }
                    .filter(|(_, p)| p[0].is_finite());
                let pair = match (va, vb) {
                    (Some(x), Some(y)) => Some((x, y)),
                    (None, Some(y)) if offset_s > 0.0 => alt.map(|z| (y, z)),
                    (Some(x), None) if offset_s < 0.0 => alt.map(|z| (z, x)),
                    _ => None,
                };
                let idx = self.index(i, m, camera);
                out.uv_px[idx] = match pair {
                    Some(((ta, pa), (tb, pb))) if tb != ta => {
                        let f = (t - ta) / (tb - ta);
                        [pa[0] + f * (pb[0] - pa[0]), pa[1] + f * (pb[1] - pa[1])]
                    }
                    _ => [f64::NAN; 2],
                };
            }
        }
        out
    }

    /// Sum of squared pixel reprojection residuals over every marker seen by
    /// two or more cameras, and the number of residual components.
    pub fn reprojection_cost(&self, rig: &Rig) -> (f64, usize) {
        self.reprojection_cost_weighted(rig, &vec![1.0; self.n_cameras])
    }

    /// [`ImageGrid::reprojection_cost`] with camera c's squared residuals
    /// divided by its relative pixel variance `kappa[c]`.
    pub fn reprojection_cost_weighted(&self, rig: &Rig, kappa: &[f64]) -> (f64, usize) {
        let mut sights: Vec<Sight> = Vec::with_capacity(self.n_cameras);
        let mut cams: Vec<usize> = Vec::with_capacity(self.n_cameras);
        let (mut cost, mut n) = (0.0, 0);
        for i in 0..self.n_frames() {
            for m in 0..self.n_markers {
                sights.clear();
                cams.clear();
                for (c, cam) in rig.cameras.iter().enumerate().take(self.n_cameras) {
                    let p = self.get(i, m, c);
                    if p[0].is_finite() && p[1].is_finite() {
                        sights.push(Sight { camera: cam, u_px: p[0], v_px: p[1] });
                        cams.push(c);
                    }
                }
                if sights.len() >= 2
                    && let Ok((_, wss)) = triangulate_weighted(&sights, |k| kappa.get(cams[k]).copied().unwrap_or(1.0))
                {
                    cost += wss;
                    n += 2 * sights.len() - 3;
                }
            }
        }
        (cost, n)
    }
}

/// Estimated constant time offsets of the cameras relative to camera 1.
#[derive(Debug, Clone, PartialEq)]
pub struct TimeOffsets {
    /// Per camera (index = camera number − 1), s; camera 1 is 0 by definition.
    /// Positive: the camera exposed its frames later than the nominal times.
    pub offsets_s: Vec<f64>,
    /// 1σ of each offset, s, from the curvature of the reprojection cost
    /// (residual-scaled); 0 for camera 1.
    pub errors_s: Vec<f64>,
    /// RMS reprojection residual per degree of freedom before and after, px
    /// (after: each interpolated camera's residuals divided by √κ, see
    /// [`estimate_time_offsets`]).
    pub rms_before_px: f64,
    pub rms_after_px: f64,
}

/// Estimate each camera's constant sub-frame time offset (relative to the
/// first camera) by minimising the total reprojection error, with the camera's tracks
/// interpolated in time ([`ImageGrid::shifted`]) and its residuals weighted by
/// the interpolation's noise factor κ = (1−f)² + f²; golden-section search over
/// ±`max_offset_frames` frame intervals, camera by camera, two sweeps.
pub fn estimate_time_offsets(
    grid: &ImageGrid,
    rig: &Rig,
    max_offset_frames: f64,
) -> Result<TimeOffsets, TriangulateError> {
    let n = grid.n_frames();
    if n < 3 {
        return Err(TriangulateError::Offsets { what: format!("needs at least 3 frames, found {n}") });
    }
    if grid.n_cameras < 2 || rig.n_cameras() < grid.n_cameras {
        return Err(TriangulateError::Offsets {
            what: format!("needs at least 2 calibrated cameras, found {}", grid.n_cameras.min(rig.n_cameras())),
        });
    }
    let mut dts: Vec<f64> = grid.times_s.windows(2).map(|w| w[1] - w[0]).collect();
    dts.sort_by(f64::total_cmp);
    let dt = dts[dts.len() / 2];
    if !(dt > 0.0 && dt.is_finite()) {
        return Err(TriangulateError::Offsets { what: "frame times are not increasing".into() });
    }
    let (c0, n0) = grid.reprojection_cost(rig);
    if n0 == 0 {
        return Err(TriangulateError::Offsets { what: "no marker is seen by two cameras".into() });
    }
    let mut offsets = vec![0.0; grid.n_cameras];
    // Interpolating a camera's noisy track at the fraction f between two
    // frames scales its pixel noise variance by κ = (1−f)² + f² (smallest at
    // half a frame): the cost divides each camera's residuals by its κ, or the
    // minimum would be pulled towards ±½ frame.
    let cost_of = |offs: &[f64]| {
        let mut g = grid.clone();
        let mut kappa = vec![1.0; grid.n_cameras];
        for (c, o) in offs.iter().enumerate().skip(1) {
            g = g.shifted(c, *o);
            let f = (o.abs() / dt).min(1.0);
            kappa[c] = (1.0 - f).powi(2) + f * f;
        }
        g.reprojection_cost_weighted(rig, &kappa)
    };
    let half = max_offset_frames.abs().min(1.0) * dt;
    let sweeps = if grid.n_cameras > 2 { 2 } else { 1 };
    for _ in 0..sweeps {
        for c in 1..grid.n_cameras {
            let cost = |o: f64| {
                let mut offs = offsets.clone();
                offs[c] = o;
                cost_of(&offs).0
            };
            offsets[c] = golden_min(cost, -half, half, 1e-6 * dt);
        }
    }
    let (c1, n1) = cost_of(&offsets);
    let s2 = c1 / n1.max(1) as f64;
    let mut errors = vec![0.0; grid.n_cameras];
    for c in 1..grid.n_cameras {
        let h = 0.02 * dt;
        let at = |o: f64| {
            let mut offs = offsets.clone();
            offs[c] = o;
            cost_of(&offs).0
        };
        let curv = (at(offsets[c] + h) - 2.0 * c1 + at(offsets[c] - h)) / (h * h);
        errors[c] = if curv > 0.0 { (2.0 * s2 / curv).sqrt() } else { f64::INFINITY };
    }
    Ok(TimeOffsets {
        offsets_s: offsets,
        errors_s: errors,
        rms_before_px: (c0 / n0 as f64).sqrt(),
        rms_after_px: (c1 / n1.max(1) as f64).sqrt(),
    })
}

fn golden_min(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64, tol: f64) -> f64 {
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let mut x1 = b - g * (b - a);
    let mut x2 = a + g * (b - a);
    let (mut f1, mut f2) = (f(x1), f(x2));
    while (b - a).abs() > tol {
        if f1 < f2 {
            b = x2;
            x2 = x1;
            f2 = f1;
            x1 = b - g * (b - a);
            f1 = f(x1);
        } else {
            a = x1;
            x1 = x2;
            f1 = f2;
            x2 = a + g * (b - a);
            f2 = f(x2);
        }
    }
    0.5 * (a + b)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rig() -> Rig {
        let t = Vector3::new(0.0, 0.0, 0.05);
        Rig::new(vec![
            Dlt::look_at(Vector3::new(1.0, 0.0, 0.05), t, Vector3::z(), 2000.0, [512.0, 512.0]).unwrap(),
            Dlt::look_at(Vector3::new(0.0, 1.0, 0.05), t, Vector3::z(), 2000.0, [512.0, 512.0]).unwrap(),
        ])
    }

    #[test]
    fn lsq3_matches_normal_equations() {
        let rows = [([1.0, 2.0, 0.5], 1.0), ([0.0, 1.0, -1.0], 2.0), ([3.0, 0.1, 1.0], -1.0), ([1.0, 1.0, 1.0], 0.3)];
        let mut l = Lsq3::new();
        let mut ata = Matrix3::zeros();
        let mut atb = Vector3::zeros();
        for (a, b) in rows {
            l.add_row(a, b);
            let av = Vector3::from(a);
            ata += av * av.transpose();
            atb += av * b;
        }
        let x = l.solve().unwrap();
        let xn = ata.try_inverse().unwrap() * atb;
        assert!((x - xn).norm() < 1e-12);
        let rss: f64 = rows.iter().map(|(a, b)| (Vector3::from(*a).dot(&x) - b).powi(2)).sum();
        assert!((l.rss() - rss).abs() < 1e-12);
        assert!((l.cov_unscaled() - ata.try_inverse().unwrap()).norm() < 1e-12);
    }

    #[test]
    fn too_few_cameras_and_parallel_rays_are_errors() {
        let r = rig();
        let s = Sight { camera: &r.cameras[0], u_px: 500.0, v_px: 500.0 };
        assert_eq!(triangulate(&[s]), Err(TriangulateError::TooFewCameras { found: 1 }));
        assert_eq!(triangulate(&[s, s]).map(|t| t.position_m), Err(TriangulateError::Degenerate));
        let bad = Sight { camera: &r.cameras[1], u_px: f64::NAN, v_px: 1.0 };
        assert!(matches!(triangulate(&[s, bad]), Err(TriangulateError::NonFinite { .. })));
    }

    #[test]
    fn seeded_triangulation_is_exact_and_close_to_unseeded() {
        let r = rig();
        let p = Vector3::new(0.01, -0.03, 0.09);
        let exact: Vec<Sight> = r
            .cameras
            .iter()
            .map(|c| {
                let (u, v) = c.project(&p);
                Sight { camera: c, u_px: u, v_px: v }
            })
            .collect();
        // A seed 5 cm off: exact data are still solved exactly.
        let seed = p + Vector3::new(0.05, 0.0, -0.02);
        let (t, _) = triangulate_seeded(&exact, |_| 1.0, Some(&seed)).unwrap();
        assert!((t.position_m - p).norm() < 1e-12);
        // Noisy data: a seed 1 cm off changes the answer by far less than the noise (~1e-4 m).
        let mut noisy = exact.clone();
        noisy[0].u_px += 0.7;
        noisy[1].v_px -= 0.4;
        let a = triangulate(&noisy).unwrap().position_m;
        let (b, _) = triangulate_seeded(&noisy, |_| 1.0, Some(&(a + Vector3::new(0.01, 0.0, 0.0)))).unwrap();
        assert!((a - b.position_m).norm() < 1e-6, "{}", (a - b.position_m).norm());
        // A non-finite seed falls back to the linear first pass.
        let (c, _) = triangulate_seeded(&noisy, |_| 1.0, Some(&Vector3::from_element(f64::NAN))).unwrap();
        assert_eq!(c.position_m, a);
    }

    #[test]
    fn shifted_grid_interpolates_linearly() {
        let mut g = ImageGrid::new(vec![0.0, 1.0, 2.0], 1, 2);
        for i in 0..3 {
            let k = g.index(i, 0, 1);
            g.uv_px[k] = [10.0 * i as f64, 1.0];
        }
        // Camera 2 exposed 0.25 s late: at nominal t = 1 its track reads the value of t − 0.25 → 7.5.
        let s = g.shifted(1, 0.25);
        assert!((s.get(1, 0, 1)[0] - 7.5).abs() < 1e-12);
        assert!((s.get(0, 0, 1)[0] + 2.5).abs() < 1e-12); // extrapolated from frames 0 and 1
        let s = g.shifted(1, -0.5);
        assert!((s.get(1, 0, 1)[0] - 15.0).abs() < 1e-12);
        assert!(s.get(0, 0, 0)[0].is_nan());
    }
}
