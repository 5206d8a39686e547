//! Eq. (18), Eq. (21) and the axial coupling model as least-squares problems.
//!
//! All three models share one form: a linear combination of regressors a_k
//! divided by a product of Lorentz factors,
//!
//! c(x) = Σ_k b_k·a_k(x) / Π_j (1 + u_j·x_j²),  u_j = 1/σ_j² ≥ 0,
//!
//! * Eq. (18), plane of inclination: a = (θ, r_s, r_k), x = (θ, r_s, r_k);
//! * Eq. (21), x/y model: a = (θx, r_x, θy, r_y), x = (θx, r_x, θy, r_y);
//! * axial: a = (1) (c0), x = (θ, |r|).
//!
//! **Width parameterisation.** σ enters only as σ², and the model goes flat as
//! σ → ∞; the fit therefore works with u = 1/σ², where the undamped optimum is
//! the ordinary point u = 0 (see [`crate::fit::coupling_fit`] for the active
//! set that keeps u ≥ 0).
//!
//! **Scaling.** The engine sees a dimensionless problem: every regressor,
//! width coordinate and the data are divided by their root-mean-square
//! (s_k, s_j, s_y). The parameters are then β_k = b_k·s_k/s_y and
//! w_j = u_j·s_j² = (s_j/σ_j)², all of order one, so that the singular-value
//! rank test and the MINPACK step control are not confused by SI magnitudes
//! (b ~ 1e-4, u ~ 1e5 m⁻², c ~ 1e-7). Weights become s_y/σ_i, so χ² is the
//! same number as in SI.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::coeffs::{AXIAL_PARAMS, PLANE_PARAMS, XY_PARAMS};
use crate::fit::Problem;
use crate::fit::whiten::{Whitening, WhiteningError};
use crate::pulses::Field;

/// One of the paper's coupling models.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ModelKind {
    /// Eq. (18), fitted to c_m_s, c_L_s, c_m_k, c_L_k.
    Plane,
    /// Eq. (21), fitted to c_m_x, c_L_x, c_m_y, c_L_y.
    Xy,
    /// c_m_z = c0 / ((1+(θ/σθ)²)(1+(r/σr)²)).
    Axial,
}

impl ModelKind {
    pub const ALL: [ModelKind; 3] = [ModelKind::Plane, ModelKind::Xy, ModelKind::Axial];

    /// `plane`, `xy` or `axial` (the coefficient-file section name).
    pub fn name(self) -> &'static str {
        match self {
            ModelKind::Plane => "plane",
            ModelKind::Xy => "xy",
            ModelKind::Axial => "axial",
        }
    }

    /// The pulse-table coefficient columns this model is fitted to.
    pub fn fields(self) -> &'static [Field] {
        match self {
            ModelKind::Plane => &[Field::CmS, Field::ClS, Field::CmK, Field::ClK],
            ModelKind::Xy => &[Field::CmX, Field::ClX, Field::CmY, Field::ClY],
            ModelKind::Axial => &[Field::CmZ],
        }
    }

    /// The model of a coefficient column (`c_m_s` → plane, …).
    pub fn of(field: Field) -> ModelKind {
        match field {
            Field::CmS | Field::ClS | Field::CmK | Field::ClK => ModelKind::Plane,
            Field::CmX | Field::ClX | Field::CmY | Field::ClY => ModelKind::Xy,
            Field::CmZ => ModelKind::Axial,
        }
    }

    /// Physical parameter names: the linear ones, then the widths.
    pub fn param_names(self) -> &'static [&'static str] {
        match self {
            ModelKind::Plane => &PLANE_PARAMS,
            ModelKind::Xy => &XY_PARAMS,
            ModelKind::Axial => &AXIAL_PARAMS,
        }
    }

    /// Number of linear parameters (b's, or c0).
    pub fn n_linear(self) -> usize {
        match self {
            ModelKind::Plane => 3,
            ModelKind::Xy => 4,
            ModelKind::Axial => 1,
        }
    }

    /// Number of widths σ.
    pub fn n_widths(self) -> usize {
        self.param_names().len() - self.n_linear()
    }

    /// Names of the linear parameters.
    pub fn linear_names(self) -> &'static [&'static str] {
        &self.param_names()[..self.n_linear()]
    }

    /// Names of the widths.
    pub fn width_names(self) -> &'static [&'static str] {
        &self.param_names()[self.n_linear()..]
    }

    /// Pulse-table geometry columns of the regressors and width coordinates.
    /// The axial model's |r| is hypot(r_s_m, r_k_m) (see [`crate::fit::coupling_fit`]).
    pub fn geometry_columns(self) -> &'static [&'static str] {
        match self {
            ModelKind::Plane => &["theta_rad", "r_s_m", "r_k_m"],
            ModelKind::Xy => &["theta_x_rad", "r_x_m", "theta_y_rad", "r_y_m"],
            ModelKind::Axial => &["theta_rad", "r_s_m", "r_k_m"],
        }
    }
}

/// The physical inputs of one field fit, SI, rows already filtered.
#[derive(Debug, Clone, PartialEq)]
pub struct Design {
    pub kind: ModelKind,
    /// Regressors a_k(x_i), one vector per linear parameter.
    pub regressors: Vec<Vec<f64>>,
    /// Width coordinates x_j (θ, r_s, … or θ, |r|), one vector per width.
    pub width_coords: Vec<Vec<f64>>,
    /// The fitted coefficient c_i.
    pub y: Vec<f64>,
    /// Its 1σ uncertainty, when the table has a `_err` column.
    pub y_err: Option<Vec<f64>>,
    /// Error correlations between rows: (row, its predecessor row, ρ), as in
    /// [`Whitening::new`]; empty when the rows are independent.
    pub links: Vec<(usize, usize, f64)>,
    /// 1σ uncertainties of the width coordinates (one vector per width), for
    /// the errors-in-variables refit; `None` when the table has none.
    pub x_err: Option<Vec<Vec<f64>>>,
}

impl Design {
    /// The design of `kind` from plain columns. For Plane and Xy the
    /// regressors are the width coordinates; for Axial `coords` is (θ, |r|)
    /// and the only regressor is 1.
    pub fn new(kind: ModelKind, coords: Vec<Vec<f64>>, y: Vec<f64>, y_err: Option<Vec<f64>>) -> Self {
        let regressors = match kind {
            ModelKind::Axial => vec![vec![1.0; y.len()]],
            _ => coords.clone(),
        };
        Design { kind, regressors, width_coords: coords, y, y_err, links: Vec::new(), x_err: None }
    }

    /// The same design with uncertainties of the width coordinates.
    pub fn with_x_err(mut self, x_err: Vec<Vec<f64>>) -> Self {
        self.x_err = Some(x_err);
        self
    }

    /// ∂c/∂x_j of the model at row i with physical b's and u_j = 1/σ_j²:
    /// b_j/D·[x_j is also regressor j] − c·2u_j·x_j/(1 + u_j·x_j²).
    pub fn coord_gradient(&self, i: usize, b: &[f64], u: &[f64]) -> Vec<f64> {
        let x: Vec<f64> = self.width_coords.iter().map(|c| c[i]).collect();
        let den: f64 = x.iter().zip(u).map(|(x, u)| 1.0 + u * x * x).product();
        let num: f64 = self.regressors.iter().zip(b).map(|(a, b)| a[i] * b).sum();
        let c = num / den;
        let linear_in_coords = self.kind != ModelKind::Axial;
        (0..x.len())
            .map(|j| {
                let direct = if linear_in_coords { b[j] / den } else { 0.0 };
                direct - c * 2.0 * u[j] * x[j] / (1.0 + u[j] * x[j] * x[j])
            })
            .collect()
    }

    /// The same design with correlated row errors (generalised least squares).
    pub fn with_links(mut self, links: Vec<(usize, usize, f64)>) -> Self {
        self.links = links;
        self
    }

    pub fn n_points(&self) -> usize {
        self.y.len()
    }
}

/// Why a design cannot become a problem.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    #[error("{kind:?} model: expected {expected} {what} columns, found {found}")]
    Shape { kind: ModelKind, what: &'static str, expected: usize, found: usize },
    #[error("{kind:?} model: column {what} has {found} rows, expected {expected}")]
    Length { kind: ModelKind, what: String, expected: usize, found: usize },
    #[error("{kind:?} model: non-finite {what} at row {row}")]
    NonFinite { kind: ModelKind, what: String, row: usize },
    #[error("{kind:?} model: uncertainty at row {row} is {value}; expected a positive number")]
    BadUncertainty { kind: ModelKind, row: usize, value: f64 },
    #[error("{kind:?} model: row correlations: {source}")]
    Correlation { kind: ModelKind, source: WhiteningError },
}

fn rms(v: &[f64]) -> f64 {
    if v.is_empty() {
        return 1.0;
    }
    let s = (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
    if s.is_finite() && s > 0.0 { s } else { 1.0 }
}

/// The dimensionless Lorentz least-squares problem of one field.
///
/// Parameter vector: β_0 … β_{K−1}, then w_j for every free width j
/// (see the module docs for the scaling). A width can be fixed
/// ([`LorentzProblem::with_fixed`]); w = 0 is undamped.
#[derive(Debug, Clone)]
pub struct LorentzProblem {
    kind: ModelKind,
    n: usize,
    /// Number of regressors K and widths J.
    k: usize,
    jn: usize,
    /// Row-major rows [ã_i0 … ã_i(K−1), q_i0 … q_i(J−1)]: scaled regressors
    /// and scaled squared width coordinates q_ij = (x_ij/s_j)².
    rows: Vec<f64>,
    /// Scaled data ỹ_i = y_i/s_y.
    y: DVector<f64>,
    /// s_y/σ_i, or `None`.
    weights: Option<DVector<f64>>,
    /// Row correlations (GLS), or `None`.
    whitening: Option<Whitening>,
    /// RMS scales s_k of the regressors.
    pub lin_scale: Vec<f64>,
    /// RMS scales s_j of the width coordinates.
    pub width_scale: Vec<f64>,
    /// RMS scale s_y of the data.
    pub y_scale: f64,
    /// `None`: free; `Some(w)`: fixed at w.
    fixed: Vec<Option<f64>>,
}

impl LorentzProblem {
    /// Scale a design (see module docs). All widths start free.
    pub fn new(d: &Design) -> Result<Self, ModelError> {
        let kind = d.kind;
        let n = d.y.len();
        let (k, j) = (kind.n_linear(), kind.n_widths());
        if d.regressors.len() != k {
            return Err(ModelError::Shape { kind, what: "regressor", expected: k, found: d.regressors.len() });
        }
        if d.width_coords.len() != j {
            return Err(ModelError::Shape { kind, what: "width", expected: j, found: d.width_coords.len() });
        }
        let check = |what: String, v: &[f64]| -> Result<(), ModelError> {
            if v.len() != n {
                return Err(ModelError::Length { kind, what, expected: n, found: v.len() });
            }
            match v.iter().position(|x| !x.is_finite()) {
                Some(row) => Err(ModelError::NonFinite { kind, what, row }),
                None => Ok(()),
            }
        };
        check("y".into(), &d.y)?;
        for (c, col) in d.regressors.iter().enumerate() {
            check(format!("regressor {}", kind.linear_names()[c]), col)?;
        }
        for (c, col) in d.width_coords.iter().enumerate() {
            check(format!("width coordinate {}", kind.width_names()[c]), col)?;
        }
        let y_scale = rms(&d.y);
        let lin_scale: Vec<f64> = d.regressors.iter().map(|c| rms(c)).collect();
        let width_scale: Vec<f64> = d.width_coords.iter().map(|c| rms(c)).collect();
        let mut rows = Vec::with_capacity(n * (k + j));
        for i in 0..n {
            rows.extend((0..k).map(|c| d.regressors[c][i] / lin_scale[c]));
            rows.extend((0..j).map(|c| (d.width_coords[c][i] / width_scale[c]).powi(2)));
        }
        let y = DVector::from_fn(n, |i, _| d.y[i] / y_scale);
        let weights = match &d.y_err {
            None => None,
            Some(e) => {
                check("uncertainty".into(), e)?;
                if let Some(row) = e.iter().position(|s| *s <= 0.0) {
                    return Err(ModelError::BadUncertainty { kind, row, value: e[row] });
                }
                Some(DVector::from_fn(n, |i, _| y_scale / e[i]))
            }
        };
        let whitening = if d.links.is_empty() {
            None
        } else {
            Some(Whitening::new(n, &d.links).map_err(|source| ModelError::Correlation { kind, source })?)
        };
        Ok(LorentzProblem {
            kind,
            n,
            k,
            jn: j,
            rows,
            y,
            weights,
            whitening,
            lin_scale,
            width_scale,
            y_scale,
            fixed: vec![None; j],
        })
    }

    /// The same problem with width `j` fixed at `w` (`None` frees it).
    pub fn with_fixed(&self, j: usize, w: Option<f64>) -> Self {
        let mut p = self.clone();
        p.fixed[j] = w;
        p
    }

    /// The same problem with every width free.
    pub fn all_free(&self) -> Self {
        let mut p = self.clone();
        p.fixed.iter_mut().for_each(|f| *f = None);
        p
    }

    pub fn kind(&self) -> ModelKind {
        self.kind
    }

    pub fn n_linear(&self) -> usize {
        self.k
    }

    pub fn n_widths(&self) -> usize {
        self.jn
    }

    /// Fixed value of each width (`None`: free).
    pub fn fixed(&self) -> &[Option<f64>] {
        &self.fixed
    }

    /// Indices of the free widths, in parameter order.
    pub fn free_widths(&self) -> Vec<usize> {
        (0..self.n_widths()).filter(|&j| self.fixed[j].is_none()).collect()
    }

    /// Number of parameters the engine sees.
    pub fn n_params(&self) -> usize {
        self.n_linear() + self.free_widths().len()
    }

    /// Row i: scaled regressors ã_i (K) and squared width coordinates q_i (J).
    #[inline]
    pub fn row(&self, i: usize) -> (&[f64], &[f64]) {
        let st = self.k + self.jn;
        self.rows[i * st..(i + 1) * st].split_at(self.k)
    }

    /// All rows, as (ã_i, q_i).
    pub fn rows(&self) -> impl Iterator<Item = (&[f64], &[f64])> {
        self.rows.chunks_exact(self.k + self.jn).map(|r| r.split_at(self.k))
    }

    /// Scaled data.
    pub fn data(&self) -> &DVector<f64> {
        &self.y
    }

    /// All J widths w from a parameter vector (fixed ones filled in).
    pub fn widths_of(&self, p: &[f64]) -> Vec<f64> {
        let mut it = p[self.n_linear()..].iter();
        self.fixed.iter().map(|f| f.unwrap_or_else(|| it.next().copied().unwrap_or(0.0))).collect()
    }

    /// A parameter vector from β and all J widths (fixed ones dropped).
    pub fn pack(&self, beta: &[f64], w: &[f64]) -> Vec<f64> {
        let mut p = beta.to_vec();
        p.extend(self.free_widths().into_iter().map(|j| w[j]));
        p
    }

    /// The physical b_k of a scaled β_k.
    pub fn b_of(&self, k: usize, beta: f64) -> f64 {
        beta * self.y_scale / self.lin_scale[k]
    }

    /// The physical σ_j = s_j/√w_j of a scaled width (`None` for w ≤ 0: undamped).
    pub fn sigma_of(&self, j: usize, w: f64) -> Option<f64> {
        (w > 0.0).then(|| self.width_scale[j] / w.sqrt())
    }
}

/// Eq. (18)/(21) at one scaled row: (model value, Lorentz denominator).
#[inline]
fn eval_row(a: &[f64], q: &[f64], beta: &[f64], w: &[f64]) -> (f64, f64) {
    let den: f64 = q.iter().zip(w).map(|(q, w)| 1.0 + w * q).product();
    let num: f64 = a.iter().zip(beta).map(|(a, b)| a * b).sum();
    (num / den, den)
}

impl Problem for LorentzProblem {
    fn param_names(&self) -> Vec<String> {
        let names = self.kind.param_names();
        let k = self.n_linear();
        let mut v: Vec<String> = names[..k].iter().map(|n| format!("{n}~")).collect();
        v.extend(self.free_widths().into_iter().map(|j| format!("w_{}", &names[k + j]["sigma_".len()..])));
        v
    }

    fn n_points(&self) -> usize {
        self.n
    }

    /// r_i = c(x_i) − y_i, scaled.
    fn residuals(&self, p: &DVector<f64>, out: &mut DVector<f64>) {
        let k = self.n_linear();
        let beta = &p.as_slice()[..k];
        let w = self.widths_of(p.as_slice());
        for (((a, q), y), o) in self.rows().zip(self.y.iter()).zip(out.iter_mut()) {
            *o = eval_row(a, q, beta, &w).0 - y;
        }
    }

    /// ∂c/∂β_k = ã_k/D; ∂c/∂w_j = −c·q_j/(1 + w_j·q_j).
    fn jacobian(&self, p: &DVector<f64>, out: &mut DMatrix<f64>) {
        let k = self.n_linear();
        let beta = &p.as_slice()[..k];
        let w = self.widths_of(p.as_slice());
        let free = self.free_widths();
        let n = self.n;
        let o = out.as_mut_slice();
        for (i, (a, q)) in self.rows().enumerate() {
            let (m, den) = eval_row(a, q, beta, &w);
            let inv = 1.0 / den;
            for (c, ac) in a.iter().enumerate() {
                o[c * n + i] = ac * inv;
            }
            for (c, &j) in free.iter().enumerate() {
                let qj = q[j];
                o[(k + c) * n + i] = -m * qj / (1.0 + w[j] * qj);
            }
        }
    }

    fn weights(&self) -> Option<&DVector<f64>> {
        self.weights.as_ref()
    }

    fn whitening(&self) -> Option<&Whitening> {
        self.whitening.as_ref()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::coupling::{AxialField, PlaneField, XyField};

    fn grid(n: usize, dims: usize, scale: &[f64]) -> Vec<Vec<f64>> {
        (0..dims)
            .map(|d| (0..n).map(|i| scale[d] * (((i * (2 * d + 3) + d) % 17) as f64 / 8.0 - 1.0)).collect())
            .collect()
    }

    /// Central differences, step relative to the parameter.
    fn numeric_jacobian(p: &LorentzProblem, x: &[f64]) -> DMatrix<f64> {
        let (n, m) = (p.n_points(), x.len());
        let mut j = DMatrix::zeros(n, m);
        let (mut rp, mut rm) = (DVector::zeros(n), DVector::zeros(n));
        for c in 0..m {
            let h = 1e-6 * x[c].abs().max(1e-3);
            let mut xp = DVector::from_column_slice(x);
            let mut xm = xp.clone();
            xp[c] += h;
            xm[c] -= h;
            p.residuals(&xp, &mut rp);
            p.residuals(&xm, &mut rm);
            for i in 0..n {
                j[(i, c)] = (rp[i] - rm[i]) / (2.0 * h);
            }
        }
        j
    }

    fn assert_jacobian_matches(p: &LorentzProblem, x: &[f64]) {
        let mut ja = DMatrix::zeros(p.n_points(), x.len());
        p.jacobian(&DVector::from_column_slice(x), &mut ja);
        let jn = numeric_jacobian(p, x);
        let scale = ja.amax().max(1e-12);
        let err = (&ja - &jn).amax() / scale;
        assert!(err < 1e-7, "{:?}: analytic vs numeric Jacobian differ by {err:e}", p.kind());
        assert!(ja.amax() > 0.0);
        // And the engine's own checker.
        let e = crate::fit::lm::check_jacobian(p, x);
        assert!(e < 1e-6, "{:?}: check_jacobian {e:e}", p.kind());
    }

    #[test]
    fn plane_model_matches_eq18_and_its_jacobian() {
        let coords = grid(40, 3, &[0.05, 3e-3, 2e-3]);
        let f = PlaneField {
            b_theta: -1.1e-4,
            b_s: -4e-4,
            b_k: 1e-4,
            sigma_theta: Some(0.04),
            sigma_s: Some(2e-3),
            sigma_k: Some(5e-3),
        };
        let y: Vec<f64> = (0..40).map(|i| f.eval(coords[0][i], coords[1][i], coords[2][i])).collect();
        let d = Design::new(ModelKind::Plane, coords, y.clone(), None);
        let p = LorentzProblem::new(&d).unwrap();
        // The true parameters in scaled form reproduce Eq. (18) exactly.
        let beta: Vec<f64> =
            [f.b_theta, f.b_s, f.b_k].iter().enumerate().map(|(k, b)| b * p.lin_scale[k] / p.y_scale).collect();
        let w: Vec<f64> = [f.sigma_theta, f.sigma_s, f.sigma_k]
            .iter()
            .enumerate()
            .map(|(j, s)| (p.width_scale[j] / s.unwrap()).powi(2))
            .collect();
        let x = p.pack(&beta, &w);
        let mut r = DVector::zeros(40);
        p.residuals(&DVector::from_column_slice(&x), &mut r);
        assert!(r.amax() < 1e-12, "residual at truth {}", r.amax());
        assert_jacobian_matches(&p, &x);
        // With a width fixed at 0 (undamped) the Jacobian loses that column.
        let pf = p.with_fixed(1, Some(0.0));
        assert_eq!(pf.n_params(), 5);
        assert_eq!(pf.param_names(), ["b_theta~", "b_s~", "b_k~", "w_theta", "w_k"]);
        assert_jacobian_matches(&pf, &pf.pack(&beta, &w));
        assert!((p.b_of(1, beta[1]) - f.b_s).abs() < 1e-18);
        assert!((p.sigma_of(2, w[2]).unwrap() - 5e-3).abs() < 1e-15);
    }

    #[test]
    fn xy_model_matches_eq21_and_its_jacobian() {
        let coords = grid(50, 4, &[0.05, 3e-3, 0.04, 2e-3]);
        let f = XyField {
            b_theta_x: -1e-4,
            b_x: -4e-4,
            b_theta_y: 2e-5,
            b_y: -3e-4,
            sigma_theta_x: Some(0.05),
            sigma_x: Some(3e-3),
            sigma_theta_y: Some(0.08),
            sigma_y: Some(4e-3),
        };
        let y: Vec<f64> = (0..50).map(|i| f.eval(coords[0][i], coords[1][i], coords[2][i], coords[3][i])).collect();
        let d = Design::new(ModelKind::Xy, coords, y, None);
        let p = LorentzProblem::new(&d).unwrap();
        let b = [f.b_theta_x, f.b_x, f.b_theta_y, f.b_y];
        let s = [f.sigma_theta_x, f.sigma_x, f.sigma_theta_y, f.sigma_y];
        let beta: Vec<f64> = (0..4).map(|k| b[k] * p.lin_scale[k] / p.y_scale).collect();
        let w: Vec<f64> = (0..4).map(|j| (p.width_scale[j] / s[j].unwrap()).powi(2)).collect();
        let x = p.pack(&beta, &w);
        let mut r = DVector::zeros(50);
        p.residuals(&DVector::from_column_slice(&x), &mut r);
        assert!(r.amax() < 1e-12);
        assert_jacobian_matches(&p, &x);
        // Away from the truth too (a negative w inside the pole-free range).
        let x2: Vec<f64> = x.iter().enumerate().map(|(i, v)| v * (1.0 + 0.1 * i as f64) - 0.01).collect();
        assert_jacobian_matches(&p, &x2);
    }

    #[test]
    fn axial_model_and_its_jacobian() {
        let mut coords = grid(30, 2, &[0.05, 3e-3]);
        coords[1].iter_mut().for_each(|r| *r = r.abs());
        let f = AxialField { c0: 3e-4, sigma_theta: Some(0.1), sigma_r: Some(4e-3), altitude: None };
        let y: Vec<f64> = (0..30).map(|i| f.eval(coords[0][i], coords[1][i])).collect();
        let d = Design::new(ModelKind::Axial, coords, y, Some(vec![1e-6; 30]));
        let p = LorentzProblem::new(&d).unwrap();
        assert_eq!(p.param_names(), ["c0~", "w_theta", "w_r"]);
        let beta = [f.c0 * p.lin_scale[0] / p.y_scale];
        let w: Vec<f64> = [0.1, 4e-3].iter().enumerate().map(|(j, s)| (p.width_scale[j] / s).powi(2)).collect();
        let x = p.pack(&beta, &w);
        let mut r = DVector::zeros(30);
        p.residuals(&DVector::from_column_slice(&x), &mut r);
        assert!(r.amax() < 1e-12);
        assert_jacobian_matches(&p, &x);
        // Weights are s_y/σ_i, so the weighted residual is (c − y)/σ_i in SI.
        assert!((p.weights().unwrap()[0] - p.y_scale / 1e-6).abs() < 1e-6);
    }

    #[test]
    fn bad_designs_are_errors() {
        let d = Design::new(ModelKind::Plane, grid(5, 2, &[1.0, 1.0]), vec![0.0; 5], None);
        assert!(matches!(LorentzProblem::new(&d), Err(ModelError::Shape { .. })));
        let mut coords = grid(5, 3, &[1.0, 1.0, 1.0]);
        coords[2][3] = f64::NAN;
        let d = Design::new(ModelKind::Plane, coords, vec![0.0; 5], None);
        assert!(matches!(LorentzProblem::new(&d), Err(ModelError::NonFinite { row: 3, .. })));
        let d = Design::new(ModelKind::Plane, grid(5, 3, &[1.0, 1.0, 1.0]), vec![0.0; 5], Some(vec![0.0; 5]));
        assert!(matches!(LorentzProblem::new(&d), Err(ModelError::BadUncertainty { row: 0, .. })));
    }
}
