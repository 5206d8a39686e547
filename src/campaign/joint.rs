//! The joint plane fit in the main job ([`crate::fit::joint`]): its frame
//! prior from the ingest's lab frame, and the craft mass and |g| for the
//! frame sensitivity of the impulses.
//!
//! The frame prior: held fixed when the beam axis is given (lab.json or the
//! flags) or when gravity is given (the tilt is then known; the beam offset
//! keeps its prior); otherwise the tilt has the vertical estimate's
//! covariance and the beam offset an sd of [`BEAM_OFFSET_PRIOR_M`] per axis
//! (the beam assumed through the calibration origin).

use crate::fit::Termination;
use crate::fit::coupling_fit::TableFit;
use crate::fit::joint::{FrameInputs, FramePrior, JointError, JointOptions, fit_table_joint};
use crate::ingest::IngestOutput;
use crate::lab::{BeamSource, LabSummary};
use crate::pulses::PulseTable;

/// The prior sd of the beam offset when the beam is assumed through the
/// calibration origin, m per axis.
pub const BEAM_OFFSET_PRIOR_M: f64 = 2e-3;

/// The frame prior the ingest's lab frame supports.
pub fn frame_prior(lab: Option<&LabSummary>) -> FramePrior {
    match lab {
        Some(l) if l.beam_source == BeamSource::Assumed => FramePrior::Gaussian {
            tilt_cov_rad2: if l.gravity_given { [[0.0; 2]; 2] } else { l.tilt.tilt_xy_cov },
            offset_sd_m: BEAM_OFFSET_PRIOR_M,
        },
        _ => FramePrior::Fixed,
    }
}

/// Replace the per-field plane fits by the joint fit. A problem the data do
/// not determine marks the plane reports as failed with the reason (the
/// headline is then `undetermined`); any other error is returned.
pub(super) fn joint_plane(
    fits: &mut TableFit,
    table: &PulseTable,
    ing: &IngestOutput,
    mass_kg: f64,
    scatter: bool,
    linear: bool,
) -> Result<(), JointError> {
    let lab = ing.summary.lab.as_ref();
    let g = lab.map_or(crate::units::G0_M_S2, |l| {
        let v = l.gravity_m_s2;
        (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
    });
    let opts = JointOptions { scatter, linear, frame: frame_prior(lab), ..Default::default() };
    let inputs = FrameInputs { mass_kg: Some(mass_kg), g_m_s2: g };
    match fit_table_joint(table, fits, None, inputs, &opts) {
        Err(JointError::Undetermined { reason, .. }) => {
            for r in fits.reports.iter_mut().filter(|r| r.stats.model == crate::fit::models::ModelKind::Plane) {
                r.stats.termination = Termination::Failed { reason: format!("joint fit undetermined: {reason}") };
            }
            Ok(())
        }
        other => other,
    }
}
