//! What the ingest found and used of the lab frame ([`LabSummary`]): the
//! gravity vector, the lab tilt ([`LabTilt`]), the beam axis, the campaign
//! alignment, the warnings, and its report rows.

use super::alignment::CampaignAlignment;
use super::beam::{BeamAxis, BeamFrame};
use crate::pulses::FrameCovariance;

/// A lab tilt is reported as significant (a warning) above this many σ.
pub const TILT_WARN_SIGMA: f64 = 3.0;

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

    /// The sd of (tilt_x, tilt_y), rad: √ of the covariance's diagonal.
    pub fn tilt_xy_sd_rad(&self) -> [f64; 2] {
        [self.tilt_xy_cov[0][0].max(0.0).sqrt(), self.tilt_xy_cov[1][1].max(0.0).sqrt()]
    }
}

/// The report warns when the beam and gravity differ by more than this, rad.
/// A beam tilted by α from the vertical adds the lateral force m·g·α that the
/// paper's dynamics (beam vertical) do not have; for the hover craft
/// (b_s^(m,s) = −4e-4 N/(W·m) at 2.75 kW) it shifts the lateral equilibrium
/// by m·g·α/|b_s·P| ≈ 0.6 mm per mrad, the size of a typical launch offset.
pub const BEAM_GRAVITY_WARN_RAD: f64 = 1.0e-3;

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
    /// The prior of the joint estimators' frame unknowns (the tilt a and
    /// offset d of the beam axis relative to the beam frame,
    /// [`crate::pulses::joint`]).
    pub frame_prior: FrameCovariance,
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
            ("frame tilt prior (beam frame)".into(), self.frame_prior_text()),
        ];
        for w in self.warnings() {
            r.push(("warning".into(), w));
        }
        r
    }
}

impl LabSummary {
    /// The frame tilt prior as text: σ of a_x, a_y and their correlation.
    pub fn frame_prior_text(&self) -> String {
        match self.frame_prior.tilt_cov_rad2 {
            None => "none (beam axis given)".into(),
            Some(c) if c[0][0] == 0.0 && c[1][1] == 0.0 => "exact (gravity given, beam vertical)".into(),
            Some(c) => {
                let (sx, sy) = (c[0][0].max(0.0).sqrt(), c[1][1].max(0.0).sqrt());
                format!("σ(a_x) {:.3} mrad, σ(a_y) {:.3} mrad, ρ {:+.2}", 1e3 * sx, 1e3 * sy, c[0][1] / (sx * sy))
            }
        }
    }

    /// The beam axis used.
    pub fn beam_axis(&self) -> BeamAxis {
        BeamAxis { point_m: self.beam_point_m.into(), direction: self.beam_direction.into() }
    }

    /// The beam frame the pulse quantities were measured in.
    pub fn beam_frame(&self) -> BeamFrame {
        BeamFrame::new(&self.beam_axis())
    }
}
