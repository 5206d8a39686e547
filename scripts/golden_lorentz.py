#!/usr/bin/env python3
"""Golden values for the Lorentz coupling models (paper Eqs. 18 and 21) from scipy.

Generates seeded synthetic pulse tables, fits them with scipy's MINPACK
Levenberg-Marquardt (``least_squares(method='lm')`` with the analytic
Jacobian, cross-checked against ``curve_fit(method='lm')``), and writes

  tests/data/golden/plane_pulses.csv      Eq. 18 table (c_m_s, c_L_s, c_m_k + c_m_k_err)
  tests/data/golden/xy_pulses.csv         Eq. 21 table (c_m_x, c_L_y)
  tests/data/golden/lorentz_golden.json   fitted b's, sigma's, standard errors, chi2
  tests/data/golden/bench_plane_2000.csv  the 2,000-pulse table of benches/fit_plane.rs

CI never runs this script; its outputs are committed. It installs numpy and
scipy into a virtual environment under /tmp on first use and re-runs itself
there:  python3 scripts/golden_lorentz.py

Parameterisation. scipy fits the widths sigma directly (not u = 1/sigma^2 as
the Rust fitter does), in variables scaled by their RMS; the optimum and the
Gauss-Newton covariance in physical units do not depend on either choice, so
agreement is a check of the Rust fitter, not of a shared implementation.
Covariance as in scipy's curve_fit: pinv(J^T J) from the SVD of the weighted
Jacobian at the solution (singular values below eps*max(M,N)*s_max dropped),
times chi2/dof unless the uncertainties are absolute.
"""

import json
import os

from _venv import ensure_numpy_scipy

ensure_numpy_scipy()

import numpy as np  # noqa: E402
import scipy  # noqa: E402
from scipy.optimize import curve_fit, least_squares  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OUT = os.path.join(ROOT, "tests", "data", "golden")
RAD_PER_DEG = np.pi / 180.0

# Paper Eq. 19/20 in SI (N/(MW deg) -> N s/(J rad) etc.), plus small cross terms.
def n_mw_deg(x):
    return x * 1e-6 / RAD_PER_DEG


def n_mw_mm(x):
    return x * 1e-6 / 1e-3


def mnm_mw_deg(x):
    return x * 1e-9 / RAD_PER_DEG


def mnm_mw_mm(x):
    return x * 1e-9 / 1e-3


PLANE_TRUTH = {
    "c_m_s": dict(b=[n_mw_deg(-2.0), n_mw_mm(-0.4), n_mw_mm(0.03)], sigma=[0.05, 3e-3, 5e-3]),
    "c_L_s": dict(b=[mnm_mw_deg(-70.0), mnm_mw_mm(20.0), mnm_mw_mm(2.0)], sigma=[0.06, 4e-3, 6e-3]),
    "c_m_k": dict(b=[n_mw_deg(0.1), n_mw_mm(0.05), n_mw_mm(-0.4)], sigma=[0.08, 5e-3, 3.5e-3]),
    "c_L_k": dict(b=[mnm_mw_deg(3.0), mnm_mw_mm(1.0), mnm_mw_mm(40.0)], sigma=[0.07, 6e-3, 4e-3]),
}
XY_TRUTH = {
    "c_m_x": dict(b=[n_mw_deg(-2.0), n_mw_mm(-0.4), n_mw_deg(0.2), n_mw_mm(0.04)],
                  sigma=[0.05, 3e-3, 0.08, 5e-3]),
    "c_L_y": dict(b=[mnm_mw_deg(5.0), mnm_mw_mm(2.0), mnm_mw_deg(-70.0), mnm_mw_mm(20.0)],
                  sigma=[0.07, 5e-3, 0.05, 4e-3]),
}
PLANE_NAMES = ["b_theta", "b_s", "b_k", "sigma_theta", "sigma_s", "sigma_k"]
XY_NAMES = ["b_theta_x", "b_x", "b_theta_y", "b_y", "sigma_theta_x", "sigma_x", "sigma_theta_y", "sigma_y"]


def model(x, b, sigma):
    """Eq. 18 / Eq. 21: sum_k b_k x_k / prod_j (1 + (x_j/sigma_j)^2); x is (K, n)."""
    num = np.dot(b, x)
    den = np.prod(1.0 + (x / np.asarray(sigma)[:, None]) ** 2, axis=0)
    return num / den


def fit(x, y, err, names):
    """Fit in RMS-scaled variables, sigma parameterisation; return SI values."""
    k = x.shape[0]
    sx = np.sqrt(np.mean(x ** 2, axis=1))
    sy = np.sqrt(np.mean(y ** 2))
    xt = x / sx[:, None]
    yt = y / sy
    wt = np.ones_like(y) if err is None else sy / err

    def f(p):
        return model(xt, p[:k], p[k:])

    def res(p):
        return wt * (f(p) - yt)

    def jac(p):
        beta, sig = p[:k], p[k:]
        lor = 1.0 + (xt / sig[:, None]) ** 2
        den = np.prod(lor, axis=0)
        m = np.dot(beta, xt) / den
        cols = [xt[c] / den for c in range(k)]
        cols += [m * 2.0 * xt[j] ** 2 / sig[j] ** 3 / lor[j] for j in range(k)]
        return wt[:, None] * np.array(cols).T

    # Start: linear fit with undamped model, widths at the data RMS (scaled 1).
    beta0 = np.linalg.lstsq((wt * xt).T, wt * yt, rcond=None)[0]
    p0 = np.concatenate([beta0, np.ones(k)])
    r = least_squares(res, p0, jac=jac, method="lm", ftol=1e-15, xtol=1e-15, gtol=1e-15, max_nfev=100000)
    p = r.x
    J = jac(p)
    chi2 = float(np.sum(res(p) ** 2))
    n = len(y)
    dof = n - 2 * k
    _, s, vt = np.linalg.svd(J, full_matrices=False)
    keep = s > np.finfo(float).eps * max(J.shape) * s[0]
    cov = (vt[keep].T / s[keep] ** 2) @ vt[keep]
    if err is None:
        cov *= chi2 / dof
    se = np.sqrt(np.diag(cov))
    # Cross-check: scipy's curve_fit (MINPACK lmder through leastsq).
    absolute = err is not None
    pc, pcov = curve_fit(lambda _x, *q: f(np.array(q)), None, yt, p0=p0,
                         sigma=None if err is None else 1.0 / wt, absolute_sigma=absolute,
                         method="lm", jac=lambda _x, *q: jac(np.array(q)) / wt[:, None],
                         ftol=1e-15, xtol=1e-15, gtol=1e-15, maxfev=100000)
    rel_p = float(np.max(np.abs(pc - p) / np.abs(p)))
    rel_se = float(np.max(np.abs(np.sqrt(np.diag(pcov)) - se) / se))
    conv = np.concatenate([sy / sx, sx])  # beta -> b, sigma~ -> sigma
    vals = p * conv
    ses = se * np.abs(conv)
    if err is None:
        chi2 *= sy ** 2  # unweighted: the SI sum of squares, (N s/J)^2 or (N m s/J)^2
    return dict(
        params={nm: float(v) for nm, v in zip(names, vals)},
        stderr={nm: float(v) for nm, v in zip(names, ses)},
        chi2=chi2,
        dof=dof,
        n_points=n,
        absolute_sigma=absolute,
        least_squares_status=int(r.status),
        least_squares_nfev=int(r.nfev),
        curve_fit_max_rel_diff_params=rel_p,
        curve_fit_max_rel_diff_stderr=rel_se,
    )


def write_csv(path, cols):
    names = list(cols)
    arr = np.column_stack([np.asarray(cols[c], dtype=float) for c in names])
    fmt = ["%d" if c == "pulse" else "%.17g" for c in names]
    np.savetxt(path, arr, delimiter=",", header=",".join(names), comments="", fmt=fmt)


def plane_table(rng, n, noise, truth):
    theta = rng.uniform(-0.08, 0.08, n)
    phi = rng.uniform(-np.pi, np.pi, n)
    rs = rng.uniform(-6e-3, 6e-3, n)
    rk = rng.uniform(-6e-3, 6e-3, n)
    x = np.vstack([theta, rs, rk])
    cols = dict(pulse=np.arange(n), theta_rad=theta, phi_rad=phi, r_s_m=rs, r_k_m=rk)
    for field, t in truth.items():
        clean = model(x, np.array(t["b"]), t["sigma"])
        cols[field] = clean + noise[field] * rng.standard_normal(n)
    return x, cols


def main():
    os.makedirs(OUT, exist_ok=True)
    cases = []
    # Eq. 18 table: c_m_s, c_L_s unweighted; c_m_k with per-pulse errors.
    rng = np.random.default_rng(18_2026)
    n = 300
    noise = {"c_m_s": 3e-7, "c_L_s": 1.5e-8, "c_m_k": 3e-7}
    truth = {f: PLANE_TRUTH[f] for f in noise}
    x, cols = plane_table(rng, n, noise, truth)
    err = 3e-7 * rng.uniform(0.5, 1.5, n)
    cols["c_m_k"] = model(x, np.array(truth["c_m_k"]["b"]), truth["c_m_k"]["sigma"]) + err * rng.standard_normal(n)
    cols["c_m_k_err"] = err
    write_csv(os.path.join(OUT, "plane_pulses.csv"), cols)
    for field in ["c_m_s", "c_L_s", "c_m_k"]:
        e = cols["c_m_k_err"] if field == "c_m_k" else None
        g = fit(x, cols[field], e, PLANE_NAMES)
        cases.append(dict(name=f"plane_{field}", table="plane_pulses.csv", model="plane", field=field,
                          truth=dict(zip(PLANE_NAMES, truth[field]["b"] + truth[field]["sigma"])), **g))
    # Eq. 21 table.
    rng = np.random.default_rng(21_2026)
    n = 400
    tx = rng.uniform(-0.08, 0.08, n)
    ty = rng.uniform(-0.08, 0.08, n)
    rx = rng.uniform(-6e-3, 6e-3, n)
    ry = rng.uniform(-6e-3, 6e-3, n)
    x = np.vstack([tx, rx, ty, ry])
    cols = dict(pulse=np.arange(n), theta_x_rad=tx, r_x_m=rx, theta_y_rad=ty, r_y_m=ry)
    xy_noise = {"c_m_x": 3e-7, "c_L_y": 1.5e-8}
    for field, s in xy_noise.items():
        t = XY_TRUTH[field]
        cols[field] = model(x, np.array(t["b"]), t["sigma"]) + s * rng.standard_normal(n)
    write_csv(os.path.join(OUT, "xy_pulses.csv"), cols)
    for field in xy_noise:
        g = fit(x, cols[field], None, XY_NAMES)
        t = XY_TRUTH[field]
        cases.append(dict(name=f"xy_{field}", table="xy_pulses.csv", model="xy", field=field,
                          truth=dict(zip(XY_NAMES, t["b"] + t["sigma"])), **g))
    # Benchmark table: all four plane fields, 2,000 pulses.
    rng = np.random.default_rng(2000)
    bench_noise = {"c_m_s": 3e-7, "c_L_s": 1.5e-8, "c_m_k": 3e-7, "c_L_k": 1.5e-8}
    _, bcols = plane_table(rng, 2000, bench_noise, PLANE_TRUTH)
    bcols["energy_J"] = 110.0 + rng.normal(0.0, 3.0, 2000)
    write_csv(os.path.join(OUT, "bench_plane_2000.csv"), bcols)

    for c in cases:
        assert c["curve_fit_max_rel_diff_params"] < 1e-8, c
        assert c["curve_fit_max_rel_diff_stderr"] < 1e-6, c
    golden = dict(
        generator="scripts/golden_lorentz.py",
        numpy_version=np.__version__,
        scipy_version=scipy.__version__,
        method="scipy.optimize.least_squares(method='lm', analytic jac, ftol=xtol=gtol=1e-15); "
               "covariance pinv(J^T J) by SVD as curve_fit, times chi2/dof unless absolute_sigma",
        cases=cases,
    )
    with open(os.path.join(OUT, "lorentz_golden.json"), "w") as fh:
        json.dump(golden, fh, indent=2)
        fh.write("\n")
    for c in cases:
        print(f"{c['name']}: status {c['least_squares_status']}, nfev {c['least_squares_nfev']}, "
              f"curve_fit rel diff {c['curve_fit_max_rel_diff_params']:.1e}/{c['curve_fit_max_rel_diff_stderr']:.1e}")


if __name__ == "__main__":
    main()
