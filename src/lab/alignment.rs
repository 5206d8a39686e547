//! The campaign alignment: the mean offset and tilt of the pulses from the
//! beam axis over flights, and whether they suggest a misalignment.

use crate::pulses::MeasuredPulse;

/// A campaign mean offset or tilt from the beam axis is a likely
/// misalignment when it exceeds this many σ (χ² of the two components above
/// the 2-dof quantile with the 1-dof 3σ tail, p = 0.27%).
pub const MISALIGNMENT_CHI2: f64 = 11.83;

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
