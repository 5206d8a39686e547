//! Rigid-body fit: the Kabsch/Umeyama fit of the craft's body-frame marker
//! template to the triangulated markers of one frame, with the reflection
//! fix, and the rejection of single-marker outliers and label swaps by their
//! deviation from the template.
//!
//! The fit finds the rotation R (body → lab) and translation t minimising
//! Σ|R·bᵢ + t − lᵢ|² over the visible markers (SVD of the cross-covariance
//! H = Σ(bᵢ−b̄)(lᵢ−l̄)ᵀ = UΣVᵀ, R = V·diag(1, 1, sign det(VUᵀ))·Uᵀ, t = l̄ − R·b̄).
//! The result is a [`RigidFit`]; [`crate::pose::Pose::from_fit`] turns it
//! into the frame's pose.

use nalgebra::{Matrix3, Rotation3, Vector3};

use crate::pose::{Repairs, RigidFit};

/// The largest marker count a template may have (markers are tracked in a
/// 64-bit mask).
pub const MAX_MARKERS: usize = 64;

/// Why a frame has no pose.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PoseError {
    #[error("a pose needs at least 3 visible markers, found {found}")]
    TooFewMarkers { found: usize },
    #[error("the visible markers are (nearly) collinear: the roll about their line is not determined")]
    Collinear,
    #[error("non-finite marker positions, or the fit did not converge")]
    NonFinite,
    #[error("template and observation lengths differ ({template} vs {observed})")]
    Length { template: usize, observed: usize },
    #[error("the template has {n} markers, more than the {max} supported")]
    TooManyMarkers { n: usize, max: usize },
    #[error(
        "the markers do not fit the template: largest deviation {max_deviation_m} m > tolerance {tolerance_m} m \
         even after trying label swaps and dropping outliers"
    )]
    Inconsistent { max_deviation_m: f64, tolerance_m: f64 },
}

/// Kabsch/Umeyama fit (no scale) of `body` onto `lab` using the markers whose
/// bit is set in `mask` (bit i ↔ index i). Needs ≥ 3 non-collinear markers.
pub fn kabsch_masked(body: &[Vector3<f64>], lab: &[Vector3<f64>], mask: u64) -> Result<RigidFit, PoseError> {
    if body.len() != lab.len() {
        return Err(PoseError::Length { template: body.len(), observed: lab.len() });
    }
    if body.len() > MAX_MARKERS {
        return Err(PoseError::TooManyMarkers { n: body.len(), max: MAX_MARKERS });
    }
    let used = |i: usize| mask >> i & 1 == 1;
    let n = (0..body.len()).filter(|&i| used(i)).count();
    if n < 3 {
        return Err(PoseError::TooFewMarkers { found: n });
    }
    let (mut bc, mut lc) = (Vector3::zeros(), Vector3::zeros());
    for i in (0..body.len()).filter(|&i| used(i)) {
        bc += body[i];
        lc += lab[i];
    }
    bc /= n as f64;
    lc /= n as f64;
    // Collinearity of the template subset: the largest |(bᵢ − b_a) × (b_f − b_a)| relative to |b_f − b_a|².
    let first = (0..body.len()).find(|&i| used(i)).unwrap_or(0);
    let (mut far, mut dmax) = (first, 0.0);
    for i in (0..body.len()).filter(|&i| used(i)) {
        let d = (body[i] - body[first]).norm_squared();
        if d > dmax {
            dmax = d;
            far = i;
        }
    }
    let axis = body[far] - body[first];
    let mut cmax: f64 = 0.0;
    for i in (0..body.len()).filter(|&i| used(i)) {
        cmax = cmax.max((body[i] - body[first]).cross(&axis).norm());
    }
    if !(dmax > 0.0 && cmax > 1e-6 * dmax) {
        return Err(PoseError::Collinear);
    }
    let mut h = Matrix3::zeros();
    for i in (0..body.len()).filter(|&i| used(i)) {
        h += (body[i] - bc) * (lab[i] - lc).transpose();
    }
    if !h.iter().all(|x| x.is_finite()) {
        return Err(PoseError::NonFinite);
    }
    let Some(svd) = h.try_svd(true, true, f64::EPSILON, 1000) else {
        return Err(PoseError::NonFinite);
    };
    let (Some(u), Some(vt)) = (svd.u, svd.v_t) else {
        return Err(PoseError::Collinear);
    };
    let v = vt.transpose();
    let d = (v * u.transpose()).determinant().signum();
    let r = v * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * u.transpose();
    if !r.iter().all(|x| x.is_finite()) {
        return Err(PoseError::Collinear);
    }
    let rotation = Rotation3::from_matrix_unchecked(r);
    let t = lc - r * bc;
    let (mut ss, mut mx) = (0.0, 0.0f64);
    for i in (0..body.len()).filter(|&i| used(i)) {
        let e = (r * body[i] + t - lab[i]).norm();
        ss += e * e;
        mx = mx.max(e);
    }
    Ok(RigidFit { rotation, translation_m: t, rms_m: (ss / n as f64).sqrt(), max_deviation_m: mx, n_markers: n })
}

/// Kabsch/Umeyama fit using every marker whose lab position is finite.
pub fn kabsch(body: &[Vector3<f64>], lab: &[Vector3<f64>]) -> Result<RigidFit, PoseError> {
    kabsch_masked(body, lab, visible_mask(lab))
}

/// Bit i set where `lab[i]` is finite (first [`MAX_MARKERS`] markers).
pub fn visible_mask(lab: &[Vector3<f64>]) -> u64 {
    let mut m = 0u64;
    for (i, p) in lab.iter().enumerate().take(MAX_MARKERS) {
        if p.iter().all(|x| x.is_finite()) {
            m |= 1 << i;
        }
    }
    m
}

/// A robust fit: the rigid fit, the markers finally used and the repairs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobustFit {
    pub fit: RigidFit,
    pub mask: u64,
    pub repairs: Repairs,
}

/// Fit the template, then, if some marker deviates by more than
/// `tolerance_m`: (1) try every exchange of two labels, (2) try leaving each
/// marker out, (3) drop the worst marker repeatedly (keeping ≥ 3), and accept
/// the first repair that brings every used marker within the tolerance
/// (among swaps and leave-one-out, the one with the smallest RMS).
pub fn fit_robust(body: &[Vector3<f64>], lab: &[Vector3<f64>], tolerance_m: f64) -> Result<RobustFit, PoseError> {
    let mask = visible_mask(lab);
    let fit = kabsch_masked(body, lab, mask)?;
    if fit.max_deviation_m <= tolerance_m {
        return Ok(RobustFit { fit, mask, repairs: Repairs::default() });
    }
    let idx: Vec<usize> = (0..lab.len().min(MAX_MARKERS)).filter(|&i| mask >> i & 1 == 1).collect();
    // (1) label swaps.
    let mut best: Option<RobustFit> = None;
    let mut swapped = lab.to_vec();
    for (a, &i) in idx.iter().enumerate() {
        for &j in &idx[a + 1..] {
            swapped.swap(i, j);
            if let Ok(f) = kabsch_masked(body, &swapped, mask)
                && f.max_deviation_m <= tolerance_m
                && best.is_none_or(|b| f.rms_m < b.fit.rms_m)
            {
                best = Some(RobustFit { fit: f, mask, repairs: Repairs { outliers: 0, swap: Some((i, j)) } });
            }
            swapped.swap(i, j);
        }
    }
    if let Some(b) = best {
        return Ok(b);
    }
    // (2) leave one out.
    if idx.len() >= 4 {
        for &i in &idx {
            let m = mask & !(1 << i);
            if let Ok(f) = kabsch_masked(body, lab, m)
                && f.max_deviation_m <= tolerance_m
                && best.is_none_or(|b| f.rms_m < b.fit.rms_m)
            {
                best = Some(RobustFit { fit: f, mask: m, repairs: Repairs { outliers: 1, swap: None } });
            }
        }
    }
    if let Some(b) = best {
        return Ok(b);
    }
    // (3) greedy: drop the worst marker while more than 3 remain.
    let mut m = mask;
    let mut f = fit;
    let mut dropped = 0;
    while m.count_ones() > 3 {
        let r = f.rotation.matrix();
        let worst = idx
            .iter()
            .copied()
            .filter(|&i| m >> i & 1 == 1)
            .max_by(|&a, &b| {
                let ea = (r * body[a] + f.translation_m - lab[a]).norm();
                let eb = (r * body[b] + f.translation_m - lab[b]).norm();
                ea.total_cmp(&eb)
            })
            .unwrap_or(0);
        m &= !(1 << worst);
        dropped += 1;
        match kabsch_masked(body, lab, m) {
            Ok(g) => f = g,
            Err(_) => break,
        }
        if f.max_deviation_m <= tolerance_m && f.n_markers == m.count_ones() as usize {
            return Ok(RobustFit { fit: f, mask: m, repairs: Repairs { outliers: dropped, swap: None } });
        }
    }
    Err(PoseError::Inconsistent { max_deviation_m: fit.max_deviation_m, tolerance_m })
}

/// The angle of the rotation a·bᵀ (the rotation error between two rotations), rad,
/// accurate to rounding also near zero (see [`log_rotation`]).
pub fn rotation_angle_between(a: &Rotation3<f64>, b: &Rotation3<f64>) -> f64 {
    log_rotation(&(a * b.inverse())).norm()
}

/// The rotation vector (axis × angle, angle in [0, π]) of `r`, accurate to
/// rounding for small angles: nalgebra's `scaled_axis` goes through
/// acos((tr R − 1)/2), which loses half the digits near the identity
/// (errors ~1e-8 rad). Here: the unit quaternion (w, v) with w ≥ 0 and
/// θ = 2·atan2(|v|, w).
pub fn log_rotation(r: &Rotation3<f64>) -> Vector3<f64> {
    let q = nalgebra::UnitQuaternion::from_rotation_matrix(r);
    let (mut w, mut v) = (q.w, q.imag());
    if w < 0.0 {
        w = -w;
        v = -v;
    }
    let s = v.norm();
    if s == 0.0 {
        return Vector3::zeros();
    }
    v * (2.0 * s.atan2(w) / s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::craft::Craft;

    fn template() -> Vec<Vector3<f64>> {
        Craft::paper_hover().markers_m.values().map(|p| Vector3::from(*p)).collect()
    }

    fn moved(body: &[Vector3<f64>]) -> (Rotation3<f64>, Vector3<f64>, Vec<Vector3<f64>>) {
        let r = Rotation3::from_scaled_axis(Vector3::new(0.3, -0.2, 1.1));
        let t = Vector3::new(0.01, -0.02, 0.3);
        (r, t, body.iter().map(|b| r * b + t).collect())
    }

    #[test]
    fn kabsch_recovers_a_rigid_motion_without_reflection() {
        let b = template();
        let (r, t, l) = moved(&b);
        let f = kabsch(&b, &l).unwrap();
        assert!(rotation_angle_between(&f.rotation, &r) < 1e-12);
        assert!((f.translation_m - t).norm() < 1e-12);
        assert!(f.rotation.matrix().determinant() > 0.0);
        // Mirror the observation: the best proper rotation is still proper (reflection fix).
        let mirrored: Vec<_> = l.iter().map(|p| Vector3::new(-p.x, p.y, p.z)).collect();
        let f = kabsch(&b, &mirrored).unwrap();
        assert!((f.rotation.matrix().determinant() - 1.0).abs() < 1e-12);
        assert!(f.rms_m > 1e-3);
    }

    #[test]
    fn too_few_and_collinear_markers_are_errors() {
        let b = template();
        let (_, _, mut l) = moved(&b);
        for p in l.iter_mut().skip(2) {
            *p = Vector3::from_element(f64::NAN);
        }
        assert_eq!(kabsch(&b, &l), Err(PoseError::TooFewMarkers { found: 2 }));
        let line: Vec<_> = (0..4).map(|i| Vector3::new(i as f64, 0.0, 0.0)).collect();
        assert_eq!(kabsch(&line, &line), Err(PoseError::Collinear));
    }

    #[test]
    fn outliers_and_swaps_are_repaired_and_reported() {
        let b = template();
        let (r, _, l) = moved(&b);
        let mut bad = l.clone();
        bad[3] += Vector3::new(0.004, 0.0, 0.0);
        let f = fit_robust(&b, &bad, 1e-4).unwrap();
        assert_eq!(f.repairs, Repairs { outliers: 1, swap: None });
        assert_eq!(f.mask.count_ones(), 7);
        assert!(f.mask >> 3 & 1 == 0);
        assert!(rotation_angle_between(&f.fit.rotation, &r) < 1e-12);
        let mut sw = l.clone();
        sw.swap(1, 6);
        let f = fit_robust(&b, &sw, 1e-4).unwrap();
        assert_eq!(f.repairs, Repairs { outliers: 0, swap: Some((1, 6)) });
        assert!(rotation_angle_between(&f.fit.rotation, &r) < 1e-12);
        // Two bad markers: greedy dropping.
        bad[5] += Vector3::new(0.0, -0.006, 0.002);
        let f = fit_robust(&b, &bad, 1e-4).unwrap();
        assert_eq!(f.repairs.outliers, 2);
        // Hopeless: everything scrambled.
        let junk: Vec<_> =
            (0..8).map(|i| Vector3::new((i * i) as f64 * 0.01, (i % 3) as f64 * 0.02, i as f64 * 0.003)).collect();
        assert!(matches!(fit_robust(&b, &junk, 1e-5), Err(PoseError::Inconsistent { .. })));
    }
}
