//! Fitting the paper's coupling fields, Eqs. (18), (21) and the axial model,
//! to a pulse table: start values by variable projection, Levenberg–Marquardt
//! refinement, an active set that keeps every u = 1/σ² ≥ 0, and the
//! conversion of the scaled fit back to SI `b`'s and σ's with their errors.
//!
//! * [`fit_field`]: one coefficient column (`c_m_s`, `c_L_x`, …) → a
//!   [`crate::coeffs::FieldEntry`] and a [`FieldReport`];
//! * [`fit_table`]: a model (or all three) → coefficient-file sections and
//!   reports ([`TableFit::coefficient_file`]).
//!
//! **Widths.** The fit works with w_j = (s_j/σ_j)² (see
//! [`crate::fit::models`]). When LM drives a w below zero, that width is
//! fixed at w = 0 (undamped) and the fit is repeated without it; a fixed
//! width is released again if the χ² gradient at w = 0 points into w > 0.
//! A fitted width is reported as σ = s/√w with the standard error by linear
//! propagation, σ_err = σ·w_err/(2w), and an interval mapped from the w
//! interval (exact under the monotone map; an upper end of `null` is ∞).
//! An undamped width is reported as σ = `null`, stderr `null`, the warning
//! "unbounded (undamped)", and, when the w column of the Jacobian at w = 0
//! determines it, the one-sided lower bound σ ≥ s/√(t_cl·w_err).
//!
//! **Weights.** With a `<field>_err` column the weights are 1/err and, in
//! [`SigmaChoice::Auto`], the errors are taken as absolute 1σ (scipy
//! `absolute_sigma=True`); without one the fit is unweighted and the
//! covariance is scaled by the reduced χ².
//!
//! **Intrinsic scatter** ([`crate::fit::scatter`], on by default with
//! absolute errors): a pulse-to-pulse variance τ² is added to every point's
//! measurement variance, estimated (Paule–Mandel) so that χ² = n − p, and the
//! fit is repeated at those weights until τ settles. Where the measurement
//! covariance alone explains the residuals, τ̂ = 0 and the fit is exactly the
//! measurement-only one. `scatter: false` is that older estimator.
//!
//! The files: [`options`] and [`error`]; [`data`] builds a field's GLS data
//! from the pulse table; `active_set` is one fit with the active set on the
//! widths; [`solve`] chains the measurement-only fit, the effective-variance
//! refit and the scatter loop; `convert` maps the result to the
//! coefficient file and the [`report`] types.

mod active_set;
mod convert;
pub mod data;
pub mod error;
pub mod options;
pub mod report;
pub mod solve;

use rayon::prelude::*;

pub(crate) use convert::{paper_unit, si_unit};
pub use data::{Exclusions, FieldData, field_data, field_data_of, rows_of};
pub use error::CouplingFitError;
pub use options::{CouplingFitOptions, Estimator, Selection, SigmaChoice};
pub use report::{
    Correlation, FieldFit, FieldReport, FitStats, PaperValue, ParamReport, ParamStatus, Skipped, TableFit,
};
pub use solve::fit_data;

use crate::fit::models::ModelKind;
use crate::pulses::{Field, PulseTable};

/// Fit one coefficient column of a pulse table.
pub fn fit_field(table: &PulseTable, field: &str, opts: &CouplingFitOptions) -> Result<FieldFit, CouplingFitError> {
    fit_data(&field_data(table, field, opts)?, opts)
}

/// Fit a model (or all) to a pulse table.
pub fn fit_table(
    table: &PulseTable,
    selection: Selection,
    opts: &CouplingFitOptions,
) -> Result<TableFit, CouplingFitError> {
    if table.n_rows() == 0 {
        return Err(CouplingFitError::Empty { source_name: table.source().to_string() });
    }
    let mut out = TableFit::default();
    let models: Vec<ModelKind> = match selection {
        Selection::Model(m) => vec![m],
        Selection::All => ModelKind::ALL.to_vec(),
    };
    // Decide what to fit (in order), fit the fields in parallel (they are
    // independent; the results do not depend on the thread count), then
    // assemble in order. The first error in field order is returned.
    let mut todo: Vec<Field> = Vec::new();
    for m in models {
        for &field in m.fields() {
            if selection == Selection::All {
                let geometry_missing = match m {
                    ModelKind::Axial => {
                        !table.has("theta_rad")
                            || !((table.has("r_s_m") && table.has("r_k_m"))
                                || (table.has("r_x_m") && table.has("r_y_m")))
                    }
                    _ => m.geometry_columns().iter().any(|c| !table.has(c)),
                };
                let reason = if geometry_missing {
                    Some(format!("geometry columns of the {} model absent", m.name()))
                } else if !table.has(field.column()) {
                    Some(format!("column {field} absent"))
                } else {
                    None
                };
                if let Some(reason) = reason {
                    out.skipped.push(Skipped { field: field.column().to_string(), reason });
                    continue;
                }
            }
            todo.push(field);
        }
    }
    let fits: Vec<Result<(FieldData, FieldFit), CouplingFitError>> = todo
        .par_iter()
        .map(|&field| {
            let data = field_data_of(table, field, opts)?;
            let fit = fit_data(&data, opts)?;
            Ok((data, fit))
        })
        .collect();
    let fits: Vec<(FieldData, FieldFit)> = fits.into_iter().collect::<Result<_, _>>()?;
    for (field, (data, f)) in todo.into_iter().zip(fits) {
        let slot = Some(f.field);
        match field {
            Field::CmS => out.plane.get_or_insert_with(Default::default).c_m_s = slot,
            Field::ClS => out.plane.get_or_insert_with(Default::default).c_L_s = slot,
            Field::CmK => out.plane.get_or_insert_with(Default::default).c_m_k = slot,
            Field::ClK => out.plane.get_or_insert_with(Default::default).c_L_k = slot,
            Field::CmX => out.xy.get_or_insert_with(Default::default).c_m_x = slot,
            Field::ClX => out.xy.get_or_insert_with(Default::default).c_L_x = slot,
            Field::CmY => out.xy.get_or_insert_with(Default::default).c_m_y = slot,
            Field::ClY => out.xy.get_or_insert_with(Default::default).c_L_y = slot,
            Field::CmZ => out.axial.get_or_insert_with(Default::default).c_m_z = slot,
        }
        out.reports.push(f.report);
        out.data.push(data);
    }
    if out.reports.is_empty() {
        let reasons = out.skipped.iter().map(|s| format!("{}: {}", s.field, s.reason)).collect::<Vec<_>>().join("; ");
        return Err(CouplingFitError::NothingToFit { source_name: table.source().to_string(), reasons });
    }
    Ok(out)
}
