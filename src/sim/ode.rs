//! Adaptive Runge–Kutta 4(5) of Dormand and Prince (DOPRI5), with error
//! control and 4th-order dense output, for small fixed-size systems (no heap).
//!
//! Used by the nonlinear quasi-continuous mode ([`super::quasi`]). The local
//! error estimate is the difference of the embedded 5th- and 4th-order
//! solutions, measured in the norm
//! ‖e‖ = √(mean_i (e_i / (atol + rtol·max(|y_i|, |y_i′|)))²); a step is accepted
//! when ‖e‖ ≤ 1, and the next step is h·clamp(0.9·‖e‖^(−1/5), 0.2, 5)
//! (Hairer, Nørsett and Wanner, *Solving ODEs I*, §II.4–II.6). The solution is
//! propagated with the 5th-order values (local extrapolation).

/// Why an integration failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OdeError {
    #[error("{field}: expected {expected}, found {found}")]
    Invalid { field: &'static str, expected: &'static str, found: f64 },
    #[error("step size underflow at t = {t}: h = {h} (the problem is too stiff or singular)")]
    StepUnderflow { t: f64, h: f64 },
    #[error("more than {max_steps} steps before t = {t_end} (stopped at t = {t})")]
    TooManySteps { max_steps: usize, t: f64, t_end: f64 },
    #[error("the right-hand side is not finite at t = {t}")]
    NonFinite { t: f64 },
}

/// Tolerances and limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rk45Options {
    pub rtol: f64,
    pub atol: f64,
    /// First step; `None` picks one from the tolerances (Hairer's starting step).
    pub h0: Option<f64>,
    /// Largest step (∞ for none).
    pub h_max: f64,
    pub max_steps: usize,
}

impl Default for Rk45Options {
    fn default() -> Self {
        Rk45Options { rtol: 1e-9, atol: 1e-12, h0: None, h_max: f64::INFINITY, max_steps: 1_000_000 }
    }
}

/// Counters of one integration.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Rk45Stats {
    pub accepted: usize,
    pub rejected: usize,
    pub evaluations: usize,
}

/// One accepted step from `t0` to `t1`, with dense output in between.
#[derive(Debug, Clone, Copy)]
pub struct Step<const N: usize> {
    pub t0: f64,
    pub t1: f64,
    pub y0: [f64; N],
    pub y1: [f64; N],
    r: [[f64; N]; 4],
}

impl<const N: usize> Step<N> {
    /// The 4th-order continuous extension at `t` in [t0, t1] (Hairer's CONTD5).
    pub fn interpolate(&self, t: f64) -> [f64; N] {
        let h = self.t1 - self.t0;
        let th = if h == 0.0 { 1.0 } else { (t - self.t0) / h };
        let th1 = 1.0 - th;
        let mut y = [0.0; N];
        for i in 0..N {
            y[i] = self.y0[i] + th * (self.r[0][i] + th1 * (self.r[1][i] + th * (self.r[2][i] + th1 * self.r[3][i])));
        }
        y
    }
}

/// What the observer wants after a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Control {
    Continue,
    Stop,
}

const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

fn axpy<const N: usize>(y: &[f64; N], h: f64, terms: &[(f64, &[f64; N])]) -> [f64; N] {
    let mut out = *y;
    for (c, k) in terms {
        for i in 0..N {
            out[i] += h * c * k[i];
        }
    }
    out
}

/// Integrate y′ = f(t, y) from (t0, y0) to t_end; `observe` sees every
/// accepted step and may stop early. Returns the last state and the counters.
pub fn integrate<const N: usize, F, O>(
    mut f: F,
    t0: f64,
    y0: [f64; N],
    t_end: f64,
    opts: &Rk45Options,
    mut observe: O,
) -> Result<(f64, [f64; N], Rk45Stats), OdeError>
where
    F: FnMut(f64, &[f64; N]) -> [f64; N],
    O: FnMut(&Step<N>) -> Control,
{
    if !(opts.rtol.is_finite() && opts.rtol >= 0.0) {
        return Err(OdeError::Invalid { field: "rtol", expected: "a finite non-negative number", found: opts.rtol });
    }
    if !(opts.atol.is_finite() && opts.atol >= 0.0) || opts.rtol + opts.atol <= 0.0 {
        return Err(OdeError::Invalid {
            field: "atol",
            expected: "a finite non-negative number, with rtol + atol > 0",
            found: opts.atol,
        });
    }
    if !(t_end.is_finite() && t_end >= t0) {
        return Err(OdeError::Invalid { field: "t_end", expected: "a finite time ≥ t0", found: t_end });
    }
    let mut stats = Rk45Stats::default();
    let (mut t, mut y) = (t0, y0);
    if t_end == t0 {
        return Ok((t, y, stats));
    }
    let scale = |a: &[f64; N], b: &[f64; N], i: usize| opts.atol + opts.rtol * a[i].abs().max(b[i].abs());
    let norm = |e: &[f64; N], a: &[f64; N], b: &[f64; N]| {
        let mut s = 0.0;
        for i in 0..N {
            let q = e[i] / scale(a, b, i);
            s += q * q;
        }
        (s / N as f64).sqrt()
    };
    let mut k1 = f(t, &y);
    stats.evaluations += 1;
    let finite = |v: &[f64; N]| v.iter().all(|x| x.is_finite());
    if !finite(&k1) {
        return Err(OdeError::NonFinite { t });
    }
    let span = t_end - t0;
    let mut h = match opts.h0 {
        Some(h) if h > 0.0 => h,
        _ => {
            // Hairer's initial step: h = 0.01·‖y‖/‖f‖, refined by one Euler step.
            let d0 = norm(&y, &y, &y);
            let d1 = norm(&k1, &y, &y);
            let h0 = if d0 < 1e-5 || d1 < 1e-5 { 1e-6 } else { 0.01 * d0 / d1 };
            let h0 = h0.min(span);
            let y1 = axpy(&y, h0, &[(1.0, &k1)]);
            let f1 = f(t + h0, &y1);
            stats.evaluations += 1;
            let mut df = [0.0; N];
            for i in 0..N {
                df[i] = f1[i] - k1[i];
            }
            let d2 = norm(&df, &y, &y) / h0;
            let h1 = if d1.max(d2) <= 1e-15 { (h0 * 1e-3).max(1e-6) } else { (0.01 / d1.max(d2)).powf(0.2) };
            (100.0 * h0).min(h1)
        }
    };
    h = h.min(opts.h_max).min(span);
    loop {
        if stats.accepted + stats.rejected >= opts.max_steps {
            return Err(OdeError::TooManySteps { max_steps: opts.max_steps, t, t_end });
        }
        let last = t + h >= t_end;
        if last {
            h = t_end - t;
        }
        if h <= 1e-14 * t.abs().max(span) {
            return Err(OdeError::StepUnderflow { t, h });
        }
        let k2 = f(t + C2 * h, &axpy(&y, h, &[(A21, &k1)]));
        let k3 = f(t + C3 * h, &axpy(&y, h, &[(A31, &k1), (A32, &k2)]));
        let k4 = f(t + C4 * h, &axpy(&y, h, &[(A41, &k1), (A42, &k2), (A43, &k3)]));
        let k5 = f(t + C5 * h, &axpy(&y, h, &[(A51, &k1), (A52, &k2), (A53, &k3), (A54, &k4)]));
        let k6 = f(t + h, &axpy(&y, h, &[(A61, &k1), (A62, &k2), (A63, &k3), (A64, &k4), (A65, &k5)]));
        let y1 = axpy(&y, h, &[(A71, &k1), (A73, &k3), (A74, &k4), (A75, &k5), (A76, &k6)]);
        let t1 = if last { t_end } else { t + h };
        let k7 = f(t1, &y1);
        stats.evaluations += 6;
        let mut e = [0.0; N];
        for i in 0..N {
            e[i] = h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
        }
        let err = norm(&e, &y, &y1);
        if !err.is_finite() || !finite(&y1) {
            // Treat as a failed step and shrink hard; give up if it persists.
            stats.rejected += 1;
            h *= 0.2;
            if !finite(&k7) && h <= 1e-14 * t.abs().max(span) {
                return Err(OdeError::NonFinite { t: t1 });
            }
            continue;
        }
        if err <= 1.0 {
            let mut r = [[0.0; N]; 4];
            for i in 0..N {
                let ydiff = y1[i] - y[i];
                let bspl = h * k1[i] - ydiff;
                r[0][i] = ydiff;
                r[1][i] = bspl;
                r[2][i] = ydiff - h * k7[i] - bspl;
                r[3][i] = h * (D1 * k1[i] + D3 * k3[i] + D4 * k4[i] + D5 * k5[i] + D6 * k6[i] + D7 * k7[i]);
            }
            let step = Step { t0: t, t1, y0: y, y1, r };
            stats.accepted += 1;
            t = t1;
            y = y1;
            k1 = k7;
            if observe(&step) == Control::Stop || last {
                return Ok((t, y, stats));
            }
            let fac = if err == 0.0 { 5.0 } else { (0.9 * err.powf(-0.2)).clamp(0.2, 5.0) };
            h = (h * fac).min(opts.h_max);
        } else {
            stats.rejected += 1;
            h *= (0.9 * err.powf(-0.2)).clamp(0.2, 1.0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn oscillator(tol: f64) -> (f64, Rk45Stats) {
        // y'' = −ω² y, y(0) = 1, y'(0) = 0 → y = cos ωt.
        let w = 2.0;
        let opts = Rk45Options { rtol: tol, atol: tol, ..Default::default() };
        let (t, y, st) =
            integrate(|_, y: &[f64; 2]| [y[1], -w * w * y[0]], 0.0, [1.0, 0.0], 10.0, &opts, |_| Control::Continue)
                .unwrap();
        assert_eq!(t, 10.0);
        let err = ((y[0] - (w * t).cos()).powi(2) + (y[1] + w * (w * t).sin()).powi(2)).sqrt();
        (err, st)
    }

    #[test]
    fn global_error_follows_the_tolerance() {
        // Local error control per unit step: the global error over ~3 periods
        // stays within a modest multiple of the tolerance and falls with it.
        let mut prev = f64::INFINITY;
        for tol in [1e-4, 1e-6, 1e-8, 1e-10] {
            let (err, st) = oscillator(tol);
            assert!(err < 50.0 * tol, "tol {tol}: error {err}");
            assert!(err < prev / 10.0, "tol {tol}: error {err} did not fall from {prev}");
            assert!(st.accepted > 0);
            prev = err;
        }
        // 5th order: 100× tighter tolerance costs about 100^(1/5) ≈ 2.5× the steps.
        let (_, a) = oscillator(1e-6);
        let (_, b) = oscillator(1e-8);
        let ratio = b.accepted as f64 / a.accepted as f64;
        assert!((1.8..3.5).contains(&ratio), "step ratio {ratio}");
    }

    #[test]
    fn dense_output_is_fourth_order_accurate() {
        let opts = Rk45Options { rtol: 1e-10, atol: 1e-12, ..Default::default() };
        let mut worst: f64 = 0.0;
        integrate(
            |t, _y: &[f64; 1]| [t.cos()],
            0.0,
            [0.0],
            6.0,
            &opts,
            |s| {
                for j in 1..10 {
                    let t = s.t0 + (s.t1 - s.t0) * j as f64 / 10.0;
                    worst = worst.max((s.interpolate(t)[0] - t.sin()).abs());
                }
                Control::Continue
            },
        )
        .unwrap();
        assert!(worst < 1e-8, "dense output error {worst}");
    }

    #[test]
    fn bad_tolerances_are_rejected() {
        let opts = Rk45Options { rtol: -1.0, ..Default::default() };
        let r = integrate(|_, y: &[f64; 1]| [y[0]], 0.0, [1.0], 1.0, &opts, |_| Control::Continue);
        assert!(matches!(r, Err(OdeError::Invalid { field: "rtol", .. })));
    }
}
