//! Real polynomials of low degree in one variable, their real roots, and
//! the set where the beam-riding conditions hold along one variable.
//!
//! The design margins ([`super::design`]) write a, b, c, d of Eq. (4) as
//! polynomials in the one quantity that moves (a slope, 1/m, 1/J, a centre
//! of mass shift, or the step along a ray); δ = (a−d)² + 4bc (Eq. 8),
//! the trace a + d and the determinant ad − bc follow by polynomial
//! arithmetic, and the beam-riding set {δ > 0, ad − bc > 0, a + d < 0}
//! (equivalent to δ > 0, ε < 0 of Eq. 15, since (a+d)² − δ = 4(ad − bc))
//! is cut at their real roots.

use thiserror::Error;

/// Coefficients in ascending powers: p(x) = Σ cᵢ·xⁱ.
#[derive(Debug, Clone, PartialEq)]
pub struct Poly(pub Vec<f64>);

/// An interval of the real line; `None` is an open end (−∞ or +∞).
pub type Interval = [Option<f64>; 2];

/// A polynomial that cannot be cut at its roots.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum RootsError {
    #[error("a polynomial coefficient is not finite: {coefficients:?}")]
    NonFinite { coefficients: Vec<f64> },
}

impl Poly {
    pub fn constant(c: f64) -> Self {
        Poly(vec![c])
    }

    /// c0 + c1·x.
    pub fn linear(c0: f64, c1: f64) -> Self {
        Poly(vec![c0, c1])
    }

    pub fn eval(&self, x: f64) -> f64 {
        self.0.iter().rev().fold(0.0, |acc, c| acc * x + c)
    }

    pub fn add(&self, o: &Poly) -> Poly {
        let n = self.0.len().max(o.0.len());
        Poly((0..n).map(|i| self.0.get(i).unwrap_or(&0.0) + o.0.get(i).unwrap_or(&0.0)).collect())
    }

    pub fn scale(&self, s: f64) -> Poly {
        Poly(self.0.iter().map(|c| c * s).collect())
    }

    pub fn sub(&self, o: &Poly) -> Poly {
        self.add(&o.scale(-1.0))
    }

    pub fn mul(&self, o: &Poly) -> Poly {
        if self.0.is_empty() || o.0.is_empty() {
            return Poly(Vec::new());
        }
        let mut out = vec![0.0; self.0.len() + o.0.len() - 1];
        for (i, a) in self.0.iter().enumerate() {
            for (j, b) in o.0.iter().enumerate() {
                out[i + j] += a * b;
            }
        }
        Poly(out)
    }

    fn derivative(&self) -> Poly {
        Poly(self.0.iter().enumerate().skip(1).map(|(i, c)| i as f64 * c).collect())
    }

    /// Without trailing exact zeros.
    fn trimmed(&self) -> Poly {
        let mut c = self.0.clone();
        while c.last() == Some(&0.0) {
            c.pop();
        }
        Poly(c)
    }

    /// The real roots where p changes sign, ascending (a root of even
    /// multiplicity, where p touches 0, is not one). Degree ≤ 2 in closed
    /// form; higher degrees by bisection between the roots of p′.
    pub fn sign_changes(&self) -> Result<Vec<f64>, RootsError> {
        if self.0.iter().any(|c| !c.is_finite()) {
            return Err(RootsError::NonFinite { coefficients: self.0.clone() });
        }
        let p = self.trimmed();
        let mut r = match p.0.len() {
            0 | 1 => Vec::new(),
            2 => vec![-p.0[0] / p.0[1]],
            3 => quadratic_roots(p.0[2], p.0[1], p.0[0]),
            n => {
                let lead = p.0[n - 1];
                // Cauchy's bound: every root has |x| < 1 + max |cᵢ/c_n|.
                let bound = 1.0 + p.0[..n - 1].iter().map(|c| (c / lead).abs()).fold(0.0, f64::max);
                let mut knots = vec![-bound];
                knots.extend(p.derivative().sign_changes()?.into_iter().filter(|x| x.abs() < bound));
                knots.push(bound);
                // A zero exactly at a root of p′ is a multiple root: kept
                // only where p has opposite signs in the windows either side.
                let mid = |i: usize| p.eval(0.5 * (knots[i] + knots[i + 1]));
                (0..knots.len() - 1)
                    .filter_map(|i| bisect(&p, knots[i], knots[i + 1]).map(|r| (i, r)))
                    .filter(|&(i, r)| r != knots[i] || i == 0 || mid(i - 1).signum() != mid(i).signum())
                    .map(|(_, r)| r)
                    .collect()
            }
        };
        r.sort_by(f64::total_cmp);
        Ok(r)
    }
}

/// Real roots of a·x² + b·x + c with a ≠ 0 where the sign changes (none for
/// a double root), by the cancellation-free form q = −(b + sgn b·√disc)/2.
fn quadratic_roots(a: f64, b: f64, c: f64) -> Vec<f64> {
    let disc = b * b - 4.0 * a * c;
    if disc <= 0.0 {
        return Vec::new();
    }
    // disc > 0 makes q ≠ 0 (signum(±0) = ±1).
    let q = -0.5 * (b + b.signum() * disc.sqrt());
    vec![q / a, c / q]
}

/// The root of p in [lo, hi] if p changes sign there, to the last bit.
fn bisect(p: &Poly, mut lo: f64, mut hi: f64) -> Option<f64> {
    let (flo, fhi) = (p.eval(lo), p.eval(hi));
    if flo == 0.0 {
        return Some(lo);
    }
    if fhi == 0.0 || flo.signum() == fhi.signum() {
        // A root at hi is found as the lo of the next window (or is the bound).
        return None;
    }
    for _ in 0..2000 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        let fm = p.eval(mid);
        if fm == 0.0 {
            return Some(mid);
        }
        if fm.signum() == flo.signum() {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(0.5 * (lo + hi))
}

/// The flight matrix of Eq. (4) per unit power with each entry a
/// polynomial in one variable.
#[derive(Debug, Clone, PartialEq)]
pub struct PolyMatrix {
    pub a: Poly,
    pub b: Poly,
    pub c: Poly,
    pub d: Poly,
}

impl PolyMatrix {
    /// δ = (a−d)² + 4bc, Eq. (8).
    pub fn delta(&self) -> Poly {
        let amd = self.a.sub(&self.d);
        amd.mul(&amd).add(&self.b.mul(&self.c).scale(4.0))
    }

    /// a + d.
    pub fn trace(&self) -> Poly {
        self.a.add(&self.d)
    }

    /// ad − bc.
    pub fn det(&self) -> Poly {
        self.a.mul(&self.d).sub(&self.b.mul(&self.c))
    }

    /// The maximal intervals of x > `lower` (any x when `None`) where
    /// δ > 0, ad − bc > 0 and a + d < 0: beam-riding (δ > 0, ε < 0). The
    /// ends are roots of δ (δ = 0), of ad − bc (ε = 0) or `lower`; two
    /// neighbouring pieces that meet at a point where δ or ad − bc only
    /// touches 0 are one interval.
    pub fn beam_riding(&self, lower: Option<f64>) -> Result<Vec<Interval>, RootsError> {
        let (delta, det, tr) = (self.delta(), self.det(), self.trace());
        let riding = |x: f64| delta.eval(x) > 0.0 && det.eval(x) > 0.0 && tr.eval(x) < 0.0;
        let mut knots: Vec<f64> = Vec::new();
        for p in [&delta, &det, &tr] {
            knots.extend(p.sign_changes()?);
        }
        knots.extend(lower);
        knots.retain(|x| lower.is_none_or(|l| *x >= l));
        knots.sort_by(f64::total_cmp);
        knots.dedup();
        // Pieces between the knots, with a point inside each to test.
        let mut pieces: Vec<(Interval, f64)> = Vec::new();
        let beyond = |x: f64, dir: f64| x + dir * (1.0 + x.abs());
        match (knots.first(), knots.last()) {
            (None, _) | (_, None) => pieces.push(([None, None], 0.0)),
            (Some(&first), Some(&last)) => {
                if lower.is_none() {
                    pieces.push(([None, Some(first)], beyond(first, -1.0)));
                }
                for w in knots.windows(2) {
                    pieces.push(([Some(w[0]), Some(w[1])], 0.5 * (w[0] + w[1])));
                }
                pieces.push(([Some(last), None], beyond(last, 1.0)));
            }
        }
        let mut out: Vec<Interval> = Vec::new();
        for (iv, x) in pieces {
            if !riding(x) {
                continue;
            }
            match out.last_mut() {
                Some(prev) if prev[1].is_some() && prev[1] == iv[0] => prev[1] = iv[1],
                _ => out.push(iv),
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roots_of_known_polynomials() {
        // (x − 1)(x + 2)(x − 3)(x + 1e-3): four simple roots.
        let p = Poly::linear(-1.0, 1.0)
            .mul(&Poly::linear(2.0, 1.0))
            .mul(&Poly::linear(-3.0, 1.0))
            .mul(&Poly::linear(1e-3, 1.0));
        let r = p.sign_changes().unwrap();
        for (x, want) in r.iter().zip([-2.0, -1e-3, 1.0, 3.0]) {
            assert!((x - want).abs() <= 1e-14 * want.abs().max(1.0), "{r:?}");
        }
        // A double root does not change sign; a cubic keeps its simple one.
        let sq = Poly::linear(-2.0, 1.0).mul(&Poly::linear(-2.0, 1.0));
        assert!(sq.sign_changes().unwrap().is_empty());
        assert_eq!(sq.mul(&Poly::linear(5.0, 1.0)).sign_changes().unwrap(), vec![-5.0]);
        // Tiny scales: 1e-4·(x − 2e-5)(x + 3e-5), cancellation-free.
        let q = Poly::linear(-2e-5, 1.0).mul(&Poly::linear(3e-5, 1.0)).scale(1e-4);
        let r = q.sign_changes().unwrap();
        assert!((r[0] + 3e-5).abs() < 1e-20 && (r[1] - 2e-5).abs() < 1e-20, "{r:?}");
        assert!(Poly(vec![1.0, f64::NAN]).sign_changes().is_err());
        assert!(Poly(vec![3.0, 0.0, 0.0]).sign_changes().unwrap().is_empty());
    }

    #[test]
    fn beam_riding_set_of_a_linear_family() {
        // a = −4, d = −2, c = −0.75, b = x: δ = 4 − 3x > 0 ⇔ x < 4/3,
        // ad − bc = 8 + 0.75x > 0 ⇔ x > −32/3, a + d = −6 < 0.
        let m = PolyMatrix {
            a: Poly::constant(-4.0),
            b: Poly::linear(0.0, 1.0),
            c: Poly::constant(-0.75),
            d: Poly::constant(-2.0),
        };
        let iv = m.beam_riding(None).unwrap();
        assert_eq!(iv.len(), 1);
        let [lo, hi] = iv[0];
        assert!((lo.unwrap() + 32.0 / 3.0).abs() < 1e-14 && (hi.unwrap() - 4.0 / 3.0).abs() < 1e-15);
        // Restricted to x > 0 the lower end is 0.
        assert_eq!(m.beam_riding(Some(0.0)).unwrap()[0][0], Some(0.0));
        // b = x with c = +0.75: δ = 4 + 3x > 0 ⇔ x > −4/3, det = 8 − 0.75x > 0 ⇔ x < 32/3.
        let m2 = PolyMatrix { c: Poly::constant(0.75), ..m };
        let [lo, hi] = m2.beam_riding(None).unwrap()[0];
        assert!((lo.unwrap() + 4.0 / 3.0).abs() < 1e-15 && (hi.unwrap() - 32.0 / 3.0).abs() < 1e-14);
        // Everywhere beam-riding: an open interval both ways.
        let diag = PolyMatrix {
            a: Poly::constant(-4.0),
            b: Poly::constant(0.0),
            c: Poly::constant(0.0),
            d: Poly::linear(-1.0, 0.0),
        };
        assert_eq!(diag.beam_riding(None).unwrap(), vec![[None, None]]);
    }
}
