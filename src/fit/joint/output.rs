//! A joint fit as the coefficient file's plane section and as the per-field
//! reports the headline and the reports read.
//!
//! Each field gets its b's and σ = 1/√u (`null` for u = 0, undamped), with
//! the covariance of its own parameters mapped by dσ/du = −½·u^(−3/2); the
//! slopes' covariance across fields is [`JointFit::slope_covariance`]. The
//! fit statistics are the joint fit's, repeated in each field's report, with
//! the scatter of the field's group (c_m or c_L); the joint fit gives the
//! 68% profile interval of τ only (the 95% one is left NaN).

use std::collections::BTreeMap;

use super::JointFit;
use super::model::{FIELDS, N_B};
use crate::coeffs::{self, Covariance, PlaneSection};
use crate::fit::coupling_fit::{
    Correlation, FieldReport, FitStats, PaperValue, ParamReport, ParamStatus, paper_unit, si_unit,
};
use crate::fit::models::ModelKind;
use crate::fit::scatter::ScatterReport;
use crate::fit::{SigmaMode, Termination};

const B_NAMES: [&str; 3] = ["b_theta", "b_s", "b_k"];
const S_NAMES: [&str; 3] = ["sigma_theta", "sigma_s", "sigma_k"];

/// One physical parameter of a field: name, value, the global it comes
/// from and d(value)/d(global) (None: no error, fixed or undamped).
struct Phys {
    name: &'static str,
    value: Option<f64>,
    global: usize,
    deriv: Option<f64>,
    undamped: bool,
}

impl JointFit {
    fn phys(&self, f: usize) -> Vec<Phys> {
        let mut out = Vec::new();
        for (j, name) in B_NAMES.iter().enumerate() {
            let i = 3 * f + j;
            out.push(Phys {
                name,
                value: Some(self.values[i]),
                global: i,
                deriv: self.free[i].then_some(1.0),
                undamped: false,
            });
        }
        for (j, name) in S_NAMES.iter().enumerate() {
            let i = N_B + 3 * f + j;
            let u = self.values[i];
            let (value, deriv) =
                if u > 0.0 { (Some(1.0 / u.sqrt()), self.free[i].then(|| -0.5 * u.powf(-1.5))) } else { (None, None) };
            out.push(Phys { name, value, global: i, deriv, undamped: u <= 0.0 });
        }
        out
    }

    /// The 4 × 4 covariance of (c_m_s.b_θ, c_m_s.b_s, c_L_s.b_θ, c_L_s.b_s),
    /// across fields (paper Eq. 5's a, b, c, d up to the mass and inertia).
    pub fn slope_covariance(&self) -> [[f64; 4]; 4] {
        let idx = [0, 1, 3, 4];
        std::array::from_fn(|a| std::array::from_fn(|b| self.covariance[idx[a]][idx[b]]))
    }

    /// The covariance of every plane parameter with an error, across the
    /// four fields: names `FIELD.PARAM` (e.g. `c_m_s.b_theta`,
    /// `c_L_k.sigma_s`), σ's mapped from the u's.
    pub fn physical_covariance(&self) -> (Vec<String>, Vec<Vec<f64>>) {
        let all: Vec<(String, Phys)> = (0..4)
            .flat_map(|f| self.phys(f).into_iter().map(move |p| (format!("{}.{}", FIELDS[f], p.name), p)))
            .filter(|(_, p)| p.deriv.is_some())
            .collect();
        let d = |p: &Phys| p.deriv.unwrap_or(0.0);
        let matrix = all
            .iter()
            .map(|(_, a)| all.iter().map(|(_, b)| d(a) * self.covariance[a.global][b.global] * d(b)).collect())
            .collect();
        (all.into_iter().map(|(n, _)| n).collect(), matrix)
    }

    /// Correlations of the b's between different fields, |ρ| ≥ `min`, largest first.
    pub fn cross_field_correlations(&self, min: f64) -> Vec<Correlation> {
        let mut out = Vec::new();
        for a in 0..N_B {
            for b in a + 1..N_B {
                if a / 3 == b / 3 || !self.free[a] || !self.free[b] {
                    continue;
                }
                let d = (self.covariance[a][a] * self.covariance[b][b]).sqrt();
                let rho = if d > 0.0 { self.covariance[a][b] / d } else { 0.0 };
                if rho.abs() >= min {
                    out.push(Correlation { a: self.names[a].clone(), b: self.names[b].clone(), value: rho });
                }
            }
        }
        out.sort_by(|x, y| y.value.abs().total_cmp(&x.value.abs()));
        out
    }

    fn scatter(&self, f: usize) -> Option<ScatterReport> {
        let t = self.tau.as_ref()?;
        let g = &t[f % 2];
        Some(ScatterReport {
            tau: g.tau,
            tau_interval_68: [g.interval_68[0].unwrap_or(0.0), g.interval_68[1].unwrap_or(f64::INFINITY)],
            tau_interval_95: [g.interval_95[0].unwrap_or(0.0), g.interval_95[1].unwrap_or(f64::INFINITY)],
            share: g.share,
            reduced_chi2_measurement_only: f64::NAN,
            iterations: self.tau_evaluations,
        })
    }

    fn stats(&self, f: usize) -> FitStats {
        let k = self.free.iter().filter(|x| **x).count() as f64;
        let n = (4 * self.n_pulses) as f64;
        FitStats {
            model: ModelKind::Plane,
            n_points: self.n_pulses,
            n_excluded: self.n_excluded,
            excluded_by_column: BTreeMap::new(),
            dof: self.dof,
            chi2: self.chi2,
            reduced_chi2: self.chi2 / (self.dof.max(1) as f64),
            aic: self.chi2 + 2.0 * k,
            bic: self.chi2 + k * n.ln(),
            termination: Termination::Converged { reason: "joint fit converged".into(), restarts: 0 },
            evaluations: self.iterations,
            lm_runs: 1 + self.tau_evaluations,
            grid_points: 0,
            rank: k as usize,
            condition_number: f64::NAN,
            sigma_mode: SigmaMode::Absolute,
            confidence_level: 0.68,
            correlated_pairs: self.n_pulses - self.n_chains,
            errors_in_variables: true,
            scatter: self.scatter(f),
        }
    }

    /// The four fields of the plane section, with their errors and covariance.
    pub fn plane_section(&self) -> PlaneSection {
        let field = |f: usize| {
            let ph = self.phys(f);
            let params: BTreeMap<String, Option<f64>> = ph.iter().map(|p| (p.name.to_string(), p.value)).collect();
            let sd = |p: &Phys| p.deriv.map(|d| d.abs() * self.covariance[p.global][p.global].max(0.0).sqrt());
            let stderr: BTreeMap<String, Option<f64>> = ph.iter().map(|p| (p.name.to_string(), sd(p))).collect();
            let det: Vec<&Phys> = ph.iter().filter(|p| p.deriv.is_some()).collect();
            let matrix = det
                .iter()
                .map(|a| {
                    det.iter()
                        .map(|b| a.deriv.unwrap_or(0.0) * self.covariance[a.global][b.global] * b.deriv.unwrap_or(0.0))
                        .collect()
                })
                .collect();
            let covariance = Covariance { params: det.iter().map(|p| p.name.to_string()).collect(), matrix };
            let mut fit = serde_json::to_value(self.stats(f)).unwrap_or(serde_json::Value::Null);
            if let serde_json::Value::Object(m) = &mut fit {
                m.insert("estimator".into(), serde_json::json!("joint"));
            }
            Some(coeffs::FieldEntry { params, stderr: Some(stderr), covariance: Some(covariance), fit: Some(fit) })
        };
        PlaneSection { c_m_s: field(0), c_L_s: field(1), c_m_k: field(2), c_L_k: field(3) }
    }

    /// One report per field, in the order c_m_s, c_L_s, c_m_k, c_L_k.
    pub fn field_reports(&self) -> Vec<FieldReport> {
        (0..4)
            .map(|f| {
                let ph = self.phys(f);
                let field = crate::pulses::Field::from_column(FIELDS[f]).expect("a plane field");
                let params = ph
                    .iter()
                    .map(|p| {
                        let stderr = p.deriv.map(|d| d.abs() * self.covariance[p.global][p.global].max(0.0).sqrt());
                        ParamReport {
                            name: p.name.to_string(),
                            value: p.value,
                            stderr,
                            unit: si_unit(field, p.name),
                            status: if p.undamped { ParamStatus::Undamped } else { ParamStatus::Fitted },
                            interval: p.value.zip(stderr).map(|(v, s)| [Some(v - s), Some(v + s)]),
                            profile_interval: None,
                            lower_bound: None,
                            paper: {
                                let (unit, k) = paper_unit(field, p.name);
                                PaperValue { value: p.value.map(|v| v * k), stderr: stderr.map(|s| s * k), unit }
                            },
                        }
                    })
                    .collect();
                let mut warnings = Vec::new();
                if self.frame.held_by_prior {
                    warnings.push("the frame tilt is held by its prior: the data hardly identify it".to_string());
                }
                let mut correlations = self.cross_field_correlations(0.1);
                correlations.retain(|c| c.a.starts_with(FIELDS[f]) || c.b.starts_with(FIELDS[f]));
                FieldReport { field: FIELDS[f].to_string(), params, correlations, warnings, stats: self.stats(f) }
            })
            .collect()
    }
}
