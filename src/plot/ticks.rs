//! Tick positions and labels of an axis, shared by the SVG and PNG outputs:
//! 1–2–5 steps (decades on a log axis), and one label format per axis —
//! plain decimals with the same number of places when the largest tick is
//! between 0.001 and 10⁵, otherwise every label with the same exponent
//! (`-1.0e-5 -0.5e-5 0 0.5e-5 1.0e-5`), so that no two labels on an axis are
//! written differently.

use super::Scale;

/// Tick positions on 1–2–5 steps, about `n` of them, inside [lo, hi].
pub fn ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    let span = hi - lo;
    if !(span.is_finite() && span > 0.0) {
        return vec![lo];
    }
    let raw = span / n.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0].iter().map(|m| m * mag).find(|s| *s >= raw).unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last).map(|k| k as f64 * step).map(|v| if v.abs() < 1e-12 * step { 0.0 } else { v }).collect()
}

/// The labels of `ticks` (equally spaced), in one format: see the module doc.
pub fn labels(ticks: &[f64]) -> Vec<String> {
    let max = ticks.iter().map(|v| v.abs()).fold(0.0, f64::max);
    if !(max.is_finite() && max > 0.0) {
        return ticks.iter().map(|_| "0".to_string()).collect();
    }
    let step = if ticks.len() > 1 { (ticks[1] - ticks[0]).abs() } else { max };
    let step_exp = (step.log10() + 1e-9).floor() as i32;
    let plain_dec = (-step_exp).max(0) as usize;
    let (exp, dec) = if (1e-3..1e5).contains(&max) && plain_dec <= 4 {
        (None, plain_dec)
    } else {
        let e = (max.log10() + 1e-9).floor() as i32;
        (Some(e), (e - step_exp).max(0) as usize)
    };
    ticks
        .iter()
        .map(|&v| {
            if v == 0.0 || v.abs() < 1e-9 * step {
                return "0".to_string();
            }
            match exp {
                None => format!("{v:.dec$}"),
                Some(e) => format!("{:.dec$}e{e}", v / 10f64.powi(e)),
            }
        })
        .collect()
}

/// The ticks of one axis: positions in plotted coordinates (log10 of the
/// value on a log axis) and their labels.
#[derive(Debug, Clone, PartialEq)]
pub struct AxisTicks {
    pub pos: Vec<f64>,
    pub labels: Vec<String>,
}

impl AxisTicks {
    /// About `n` ticks over the plotted range [lo, hi].
    pub fn new(scale: Scale, lo: f64, hi: f64, n: usize) -> Self {
        match scale {
            Scale::Linear => {
                let pos = ticks(lo, hi, n);
                let labels = labels(&pos);
                AxisTicks { pos, labels }
            }
            Scale::Log => {
                let (a, b) = (lo.ceil() as i64, hi.floor() as i64);
                if b > a {
                    let every = ((b - a + 1) as usize).div_ceil(n.max(1) + 2).max(1);
                    let ks: Vec<i64> = (a..=b).filter(|k| ((k - a) as usize).is_multiple_of(every)).collect();
                    AxisTicks {
                        pos: ks.iter().map(|k| *k as f64).collect(),
                        labels: ks.iter().map(|k| format!("1e{k}")).collect(),
                    }
                } else {
                    let vals: Vec<f64> =
                        ticks(10f64.powf(lo), 10f64.powf(hi), n).into_iter().filter(|v| *v > 0.0).collect();
                    AxisTicks { pos: vals.iter().map(|v| v.log10()).collect(), labels: labels(&vals) }
                }
            }
        }
    }

    /// The label of the tick nearest `pos`.
    pub fn label_at(&self, pos: f64) -> String {
        let near = self.pos.iter().enumerate().min_by(|a, b| (a.1 - pos).abs().total_cmp(&(b.1 - pos).abs()));
        near.map(|(i, _)| self.labels[i].clone()).unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_inside() {
        assert_eq!(ticks(-0.013, 0.027, 5), vec![-0.01, 0.0, 0.01, 0.02]);
        assert!(ticks(3.0, 3.0, 5).len() == 1);
    }

    #[test]
    fn an_axis_has_one_format() {
        let t = ticks(-1.2e-5, 1.2e-5, 5);
        assert_eq!(labels(&t), ["-1.0e-5", "-0.5e-5", "0", "0.5e-5", "1.0e-5"]);
        assert_eq!(labels(&[0.0, 0.5, 1.0, 1.5]), ["0", "0.5", "1.0", "1.5"]);
        assert_eq!(labels(&[10.0, 12.0, 14.0]), ["10", "12", "14"]);
        assert_eq!(labels(&[2e4, 4e4, 6e4, 8e4, 1e5, 1.2e5]), ["0.2e5", "0.4e5", "0.6e5", "0.8e5", "1.0e5", "1.2e5"]);
        assert_eq!(labels(&[-0.004, -0.002, 0.0, 0.002]), ["-0.004", "-0.002", "0", "0.002"]);
        assert_eq!(labels(&[-4e-4, -2e-4, 0.0, 2e-4]), ["-4e-4", "-2e-4", "0", "2e-4"]);
        let log = AxisTicks::new(Scale::Log, -3.2, 0.5, 6);
        assert_eq!(log.labels, ["1e-3", "1e-2", "1e-1", "1e0"]);
        assert_eq!(log.label_at(-1.01), "1e-1");
    }
}
