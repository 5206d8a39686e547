//! The coupling fields of the inner loop: Eq. (18) (plane model) and
//! Eq. (21) (x/y model) with the axial field, precomputed (widths as 1/σ²,
//! no Options, no heap).

use nalgebra::Vector3;

use crate::coupling::{AxialField, CouplingModel, PlaneField, XyField};
use crate::sim::SimError;

/// An Eq. (18)/(21) field with the widths as 1/σ² (0 when undamped).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Fast4 {
    b: [f64; 4],
    w: [f64; 4],
}

fn inv2(s: Option<f64>) -> f64 {
    s.map_or(0.0, |s| 1.0 / (s * s))
}

impl Fast4 {
    fn plane(f: &PlaneField) -> Self {
        Fast4 { b: [f.b_theta, f.b_s, f.b_k, 0.0], w: [inv2(f.sigma_theta), inv2(f.sigma_s), inv2(f.sigma_k), 0.0] }
    }

    fn xy(f: &XyField) -> Self {
        Fast4 {
            b: [f.b_theta_x, f.b_x, f.b_theta_y, f.b_y],
            w: [inv2(f.sigma_theta_x), inv2(f.sigma_x), inv2(f.sigma_theta_y), inv2(f.sigma_y)],
        }
    }

    #[inline(always)]
    fn eval3(&self, x: [f64; 3]) -> f64 {
        (self.b[0] * x[0] + self.b[1] * x[1] + self.b[2] * x[2])
            / ((1.0 + x[0] * x[0] * self.w[0]) * (1.0 + x[1] * x[1] * self.w[1]) * (1.0 + x[2] * x[2] * self.w[2]))
    }

    #[inline(always)]
    fn eval4(&self, x: [f64; 4]) -> f64 {
        (self.b[0] * x[0] + self.b[1] * x[1] + self.b[2] * x[2] + self.b[3] * x[3])
            / ((1.0 + x[0] * x[0] * self.w[0])
                * (1.0 + x[1] * x[1] * self.w[1])
                * (1.0 + x[2] * x[2] * self.w[2])
                * (1.0 + x[3] * x[3] * self.w[3]))
    }
}

/// The axial field with the widths as 1/σ² (0 when undamped), and its
/// altitude factor as z_f and 1/z_R² (`w_z` = 0: none).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct FastAxial {
    c0: f64,
    w_theta: f64,
    w_r: f64,
    z_f: f64,
    w_z: f64,
}

impl FastAxial {
    /// c_m_z without its altitude factor (the beam acceptance).
    #[inline(always)]
    fn eval(&self, theta2: f64, r2: f64) -> f64 {
        self.c0 / ((1.0 + theta2 * self.w_theta) * (1.0 + r2 * self.w_r))
    }

    /// Multiply a c_m_z by f(z) = 1/(1+(z−z_f)²/z_R²); untouched without an
    /// altitude factor (bit for bit).
    #[inline(always)]
    pub(super) fn at_altitude(&self, cmz: f64, z: f64) -> f64 {
        if self.w_z > 0.0 {
            let u = z - self.z_f;
            cmz / (1.0 + u * u * self.w_z)
        } else {
            cmz
        }
    }
}

/// Coupling of one pulse per unit energy, lab frame.
#[derive(Debug, Clone, Copy)]
pub(super) struct Coupled {
    /// Δp/E, N·s/J.
    pub(super) cm: [f64; 3],
    /// ΔL/E (horizontal), N·m·s/J.
    pub(super) cl: [f64; 2],
    pub(super) theta: f64,
    /// s = (cos φ, sin φ).
    pub(super) s: [f64; 2],
}

pub(super) trait Kernel {
    /// The coupling at attitude n and offset (ox, oy), c_m_z without its
    /// altitude factor.
    fn eval(&self, n: &Vector3<f64>, ox: f64, oy: f64) -> Coupled;
    fn axial(&self) -> &FastAxial;
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct PlaneKernel {
    ms: Fast4,
    ls: Fast4,
    mk: Fast4,
    lk: Fast4,
    ax: FastAxial,
}

/// θ = atan2(|n_xy|, n_z) and s = −n_xy/|n_xy| (s = x̂ at θ = 0): the craft
/// leans towards −s ([`crate::geometry`]).
#[inline(always)]
fn theta_and_s(n: &Vector3<f64>) -> (f64, [f64; 2]) {
    let rho = (n.x * n.x + n.y * n.y).sqrt();
    let theta = rho.atan2(n.z);
    let s = if rho > 0.0 {
        let inv = -1.0 / rho;
        [n.x * inv, n.y * inv]
    } else {
        [1.0, 0.0]
    };
    (theta, s)
}

impl Kernel for PlaneKernel {
    #[inline(always)]
    fn eval(&self, n: &Vector3<f64>, ox: f64, oy: f64) -> Coupled {
        let (theta, s) = theta_and_s(n);
        let rs = ox * s[0] + oy * s[1];
        let rk = -ox * s[1] + oy * s[0];
        let x = [theta, rs, rk];
        let cms = self.ms.eval3(x);
        let cls = self.ls.eval3(x);
        let cmk = self.mk.eval3(x);
        let clk = self.lk.eval3(x);
        let cmz = self.ax.eval(theta * theta, ox * ox + oy * oy);
        Coupled {
            cm: [cms * s[0] - cmk * s[1], cms * s[1] + cmk * s[0], cmz],
            // ΔL/E = c_L_s·(s × ẑ) + c_L_k·(k × ẑ) = c_L_s·(s_y, −s_x) + c_L_k·(s_x, s_y).
            cl: [cls * s[1] + clk * s[0], -cls * s[0] + clk * s[1]],
            theta,
            s,
        }
    }

    #[inline(always)]
    fn axial(&self) -> &FastAxial {
        &self.ax
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct XyKernel {
    mx: Fast4,
    lx: Fast4,
    my: Fast4,
    ly: Fast4,
    ax: FastAxial,
}

impl Kernel for XyKernel {
    #[inline(always)]
    fn eval(&self, n: &Vector3<f64>, ox: f64, oy: f64) -> Coupled {
        let (theta, s) = theta_and_s(n);
        let tx = (-n.x).atan2(n.z);
        let ty = (-n.y).atan2(n.z);
        let x = [tx, ox, ty, oy];
        let cmz = self.ax.eval(theta * theta, ox * ox + oy * oy);
        Coupled { cm: [self.mx.eval4(x), self.my.eval4(x), cmz], cl: [self.ly.eval4(x), -self.lx.eval4(x)], theta, s }
    }

    #[inline(always)]
    fn axial(&self) -> &FastAxial {
        &self.ax
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum AnyKernel {
    Plane(PlaneKernel),
    Xy(XyKernel),
}

impl AnyKernel {
    /// The kernel of a coupling model: the plane model when present, else the
    /// x/y model; with neither, the lateral and angular couplings are zero.
    /// Without an axial field c_m_z is the constant `c_m_z_fallback`.
    pub(super) fn new(model: &CouplingModel, c_m_z_fallback: f64) -> Result<Self, SimError> {
        let ax = match model.axial {
            Some(AxialField { c0, sigma_theta, sigma_r, altitude }) => {
                let (z_f, w_z) = match altitude {
                    Some(a) => {
                        if !(a.z_focus_m.is_finite() && a.z_rayleigh_m.is_finite() && a.z_rayleigh_m > 0.0) {
                            return Err(SimError::invalid(
                                "axial.altitude",
                                "a finite focus altitude and a finite positive Rayleigh range",
                                format!("{a:?}"),
                            ));
                        }
                        (a.z_focus_m, inv2(Some(a.z_rayleigh_m)))
                    }
                    None => (0.0, 0.0),
                };
                FastAxial { c0, w_theta: inv2(sigma_theta), w_r: inv2(sigma_r), z_f, w_z }
            }
            None => FastAxial { c0: c_m_z_fallback, w_theta: 0.0, w_r: 0.0, z_f: 0.0, w_z: 0.0 },
        };
        Ok(match (&model.plane, &model.xy) {
            (Some(p), _) => AnyKernel::Plane(PlaneKernel {
                ms: Fast4::plane(&p.c_m_s),
                ls: Fast4::plane(&p.c_L_s),
                mk: Fast4::plane(&p.c_m_k),
                lk: Fast4::plane(&p.c_L_k),
                ax,
            }),
            (None, Some(x)) => AnyKernel::Xy(XyKernel {
                mx: Fast4::xy(&x.c_m_x),
                lx: Fast4::xy(&x.c_L_x),
                my: Fast4::xy(&x.c_m_y),
                ly: Fast4::xy(&x.c_L_y),
                ax,
            }),
            (None, None) => {
                let z = Fast4::plane(&PlaneField::default());
                AnyKernel::Plane(PlaneKernel { ms: z, ls: z, mk: z, lk: z, ax })
            }
        })
    }
}
