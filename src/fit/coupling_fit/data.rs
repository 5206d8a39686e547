//! The GLS data of one field from a pulse table: the model's geometry
//! columns and the coefficient column with its `_err`, the geometry errors
//! for the effective variance, the neighbouring-pulse correlation links
//! (`_corr_prev`), and the rows left out.

use std::collections::BTreeMap;

use serde::Serialize;

use super::error::CouplingFitError;
use super::options::{CouplingFitOptions, SigmaChoice};
use crate::fit::models::{Design, ModelKind};
use crate::fit::whiten::{Whitening, WhiteningError};
use crate::pulses::{CORR_PREV_SUFFIX, ERR_SUFFIX, Field, PulseTable};

/// Rows left out of a field fit.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct Exclusions {
    /// Rows with a non-finite value (or a non-positive `_err`) in a used column.
    pub n_excluded: usize,
    /// Non-finite (or non-positive `_err`) values per used column.
    pub by_column: BTreeMap<String, usize>,
    /// Used geometry columns that are constant over the kept rows.
    pub constant_columns: Vec<String>,
}

/// A field's rows, filtered, ready to fit.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldData {
    pub field: Field,
    pub source_name: String,
    pub design: Design,
    pub exclusions: Exclusions,
}

/// The rows of field `field` (a coefficient column name) among `data`.
pub fn rows_of<'a>(data: &'a [FieldData], field: &str) -> Option<&'a FieldData> {
    data.iter().find(|d| d.field.column() == field)
}

fn all_fields() -> String {
    ModelKind::ALL.iter().flat_map(|m| m.fields().iter().map(|f| f.column())).collect::<Vec<_>>().join(", ")
}

/// The filtered rows of one coefficient column and its model's geometry.
///
/// The axial model's |r| is hypot(r_s_m, r_k_m), or hypot(r_x_m, r_y_m) when
/// the table has no r_s_m/r_k_m.
pub fn field_data(table: &PulseTable, field: &str, opts: &CouplingFitOptions) -> Result<FieldData, CouplingFitError> {
    let field = Field::from_column(field)
        .ok_or_else(|| CouplingFitError::UnknownField { field: field.to_string(), expected: all_fields() })?;
    field_data_of(table, field, opts)
}

/// [`field_data`] of a coefficient given as a [`Field`].
pub fn field_data_of(
    table: &PulseTable,
    field: Field,
    opts: &CouplingFitOptions,
) -> Result<FieldData, CouplingFitError> {
    let sigma = opts.sigma;
    let source_name = table.source().to_string();
    let kind = ModelKind::of(field);
    if table.n_rows() == 0 {
        return Err(CouplingFitError::Empty { source_name });
    }
    let needed = format!("the {} fit of {field}", kind.name());
    let mut geometry: Vec<(&str, &[f64])> = Vec::new();
    let axial_r: Option<[&str; 2]> = match kind {
        ModelKind::Axial => {
            geometry.push(("theta_rad", table.column("theta_rad", &needed)?));
            let pair = if table.has("r_s_m") || !(table.has("r_x_m") && table.has("r_y_m")) {
                ["r_s_m", "r_k_m"]
            } else {
                ["r_x_m", "r_y_m"]
            };
            for c in pair {
                geometry.push((c, table.column(c, &needed)?));
            }
            Some(pair)
        }
        _ => {
            for c in kind.geometry_columns() {
                geometry.push((c, table.column(c, &needed)?));
            }
            None
        }
    };
    let y = table.column(field.column(), &needed)?;
    let err_name = format!("{field}{ERR_SUFFIX}");
    let err = table.get(&err_name);
    if sigma == SigmaChoice::Absolute && err.is_none() {
        return Err(CouplingFitError::NeedsErrColumn { source_name, field: field.to_string(), column: err_name });
    }
    let n = table.n_rows();
    let mut ex = Exclusions::default();
    let mut keep = vec![true; n];
    let mut mark = |name: &str, bad: &dyn Fn(f64) -> bool, v: &[f64], keep: &mut [bool]| {
        let mut count = 0;
        for (i, x) in v.iter().enumerate() {
            if bad(*x) {
                count += 1;
                keep[i] = false;
            }
        }
        if count > 0 {
            ex.by_column.insert(name.to_string(), count);
        }
    };
    let nonfinite = |x: f64| !x.is_finite();
    for (name, v) in &geometry {
        mark(name, &nonfinite, v, &mut keep);
    }
    mark(field.column(), &nonfinite, y, &mut keep);
    if let Some(e) = err {
        mark(&err_name, &|x: f64| !(x.is_finite() && x > 0.0), e, &mut keep);
    }
    // Geometry uncertainties, used only when every geometry column has one.
    let geometry_err: Option<Vec<(String, &[f64])>> = (opts.errors_in_variables && err.is_some())
        .then(|| {
            geometry
                .iter()
                .map(|(name, _)| {
                    let e = format!("{name}{ERR_SUFFIX}");
                    table.get(&e).map(|v| (e, v))
                })
                .collect()
        })
        .flatten();
    if let Some(ge) = &geometry_err {
        for (name, v) in ge {
            mark(name, &|x: f64| !(x.is_finite() && x >= 0.0), v, &mut keep);
        }
    }
    let corr_name = format!("{field}{CORR_PREV_SUFFIX}");
    let corr = table.get(&corr_name).filter(|_| opts.pulse_correlations);
    if let Some(c) = corr {
        mark(&corr_name, &nonfinite, c, &mut keep);
    }
    ex.n_excluded = keep.iter().filter(|k| !**k).count();
    let pick = |v: &[f64]| -> Vec<f64> { v.iter().zip(&keep).filter(|(_, k)| **k).map(|(x, _)| *x).collect() };
    let cols: Vec<Vec<f64>> = geometry.iter().map(|(_, v)| pick(v)).collect();
    for ((name, _), c) in geometry.iter().zip(&cols) {
        if c.len() > 1 && c.iter().all(|x| *x == c[0]) {
            ex.constant_columns.push(name.to_string());
        }
    }
    let x_err = geometry_err.map(|ge| {
        let e: Vec<Vec<f64>> = ge.iter().map(|(_, v)| pick(v)).collect();
        match axial_r {
            // σ_|r| = √((r_s·σ_s)² + (r_k·σ_k)²)/|r| (and √(σ_s² + σ_k²)/√2 at r = 0).
            Some(_) => {
                let r: Vec<f64> = (0..e[1].len())
                    .map(|i| {
                        let (a, b) = (cols[1][i], cols[2][i]);
                        let h = a.hypot(b);
                        if h > 0.0 {
                            (a * e[1][i]).hypot(b * e[2][i]) / h
                        } else {
                            e[1][i].hypot(e[2][i]) / 2f64.sqrt()
                        }
                    })
                    .collect();
                vec![e[0].clone(), r]
            }
            None => e,
        }
    });
    let coords = match axial_r {
        Some(_) => vec![cols[0].clone(), cols[1].iter().zip(&cols[2]).map(|(a, b)| a.hypot(*b)).collect()],
        None => cols,
    };
    let mut design = Design::new(kind, coords, pick(y), err.map(pick));
    if let Some(xe) = x_err {
        design = design.with_x_err(xe);
    }
    if let Some(c) = corr {
        design = design.with_links(pulse_links(table, &corr_name, c, &keep)?);
    }
    Ok(FieldData { field, source_name, design, exclusions: ex })
}

/// The (kept row, kept row of the previous pulse, ρ) links of a
/// `<field>_corr_prev` column: the row of (flight, pulse − 1), when kept, is
/// the predecessor. Without a `flight` column every row is one flight.
/// Rows are reported 1-based, as in the file.
fn pulse_links(
    table: &PulseTable,
    corr_name: &str,
    corr: &[f64],
    keep: &[bool],
) -> Result<Vec<(usize, usize, f64)>, CouplingFitError> {
    let source_name = table.source().to_string();
    let pulse = table.column("pulse", &format!("the pulse correlations in {corr_name}"))?;
    let flight = table.get("flight");
    let kept_rows: Vec<usize> = (0..keep.len()).filter(|&i| keep[i]).collect();
    let integer = |row: usize, column: &str, v: f64| -> Result<i64, CouplingFitError> {
        if v.is_finite() && v.fract() == 0.0 && v.abs() < 9.0e15 {
            Ok(v as i64)
        } else {
            Err(CouplingFitError::BadValue {
                source_name: source_name.clone(),
                row: row + 1,
                column: column.to_string(),
                value: v,
                expected: "an integer (rows with correlations are matched by flight and pulse)",
            })
        }
    };
    let mut keys = Vec::with_capacity(kept_rows.len());
    let mut index = std::collections::HashMap::with_capacity(kept_rows.len());
    for (k, &row) in kept_rows.iter().enumerate() {
        let f = match flight {
            Some(f) => integer(row, "flight", f[row])?,
            None => 0,
        };
        let key = (f, integer(row, "pulse", pulse[row])?);
        if let Some(&other) = index.get(&key) {
            return Err(CouplingFitError::DuplicatePulse {
                source_name,
                first: kept_rows[other] + 1,
                second: row + 1,
                flight: key.0,
                pulse: key.1,
                column: corr_name.to_string(),
            });
        }
        index.insert(key, k);
        keys.push(key);
    }
    let mut links = Vec::new();
    for (k, &row) in kept_rows.iter().enumerate() {
        let rho = corr[row];
        if rho.abs() >= 1.0 {
            return Err(CouplingFitError::BadValue {
                source_name,
                row: row + 1,
                column: corr_name.to_string(),
                value: rho,
                expected: "a correlation between −1 and 1 (exclusive)",
            });
        }
        let (f, p) = keys[k];
        if rho != 0.0
            && let Some(&prev) = index.get(&(f, p - 1))
        {
            links.push((k, prev, rho));
        }
    }
    // Check here, where rows, flights and pulses can be named.
    if let Err(source) = Whitening::new(kept_rows.len(), &links) {
        let k = match &source {
            WhiteningError::NotPositiveDefinite { index, .. } => *index,
            _ => 0,
        };
        return Err(CouplingFitError::Correlation {
            source_name,
            column: corr_name.to_string(),
            row: kept_rows.get(k).map_or(0, |r| r + 1),
            flight: keys.get(k).map_or(0, |x| x.0),
            pulse: keys.get(k).map_or(0, |x| x.1),
            source,
        });
    }
    Ok(links)
}
