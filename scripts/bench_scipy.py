#!/usr/bin/env python3
"""Time scipy's least_squares on the four Eq. 18 plane fields of the
2,000-pulse benchmark table (tests/data/golden/bench_plane_2000.csv), the
same data and task as `cargo bench --bench fit_plane`.

Two scipy set-ups are timed, both in RMS-scaled variables with the widths
sigma as parameters, from the same automatic start (undamped linear
least squares for the b's, every width at the RMS of its coordinate):

  lm-analytic : least_squares(method='lm', jac=<analytic>)   (MINPACK lmder)
  trf-2point  : least_squares() defaults (method='trf', jac='2-point')

Each timing is one fit of all four fields followed by the covariance
(SVD of the final Jacobian, as curve_fit does). The median of REPEATS runs
is printed. Installs numpy+scipy into /tmp like scripts/golden_lorentz.py:
    python3 scripts/bench_scipy.py
"""

import os
import time

from _venv import ensure_numpy_scipy

ensure_numpy_scipy()
# Single-threaded BLAS, like the Rust fit (and so that timings are not a
# contest between BLAS threads on a loaded machine).
for _v in ["OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"]:
    os.environ.setdefault(_v, "1")

import numpy as np  # noqa: E402
import scipy  # noqa: E402
from scipy.optimize import least_squares  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TABLE = os.path.join(ROOT, "tests", "data", "golden", "bench_plane_2000.csv")
FIELDS = ["c_m_s", "c_L_s", "c_m_k", "c_L_k"]
REPEATS = 30


def fit_one(x, y, variant):
    k = x.shape[0]
    sx = np.sqrt(np.mean(x ** 2, axis=1))
    sy = np.sqrt(np.mean(y ** 2))
    xt = x / sx[:, None]
    yt = y / sy

    def res(p):
        den = np.prod(1.0 + (xt / p[k:, None]) ** 2, axis=0)
        return np.dot(p[:k], xt) / den - yt

    def jac(p):
        beta, sig = p[:k], p[k:]
        lor = 1.0 + (xt / sig[:, None]) ** 2
        den = np.prod(lor, axis=0)
        m = np.dot(beta, xt) / den
        cols = [xt[c] / den for c in range(k)]
        cols += [m * 2.0 * xt[j] ** 2 / sig[j] ** 3 / lor[j] for j in range(k)]
        return np.array(cols).T

    beta0 = np.linalg.lstsq(xt.T, yt, rcond=None)[0]
    p0 = np.concatenate([beta0, np.ones(k)])
    if variant == "lm-analytic":
        r = least_squares(res, p0, jac=jac, method="lm")
    else:
        r = least_squares(res, p0)
    J = r.jac
    _, s, vt = np.linalg.svd(J, full_matrices=False)
    keep = s > np.finfo(float).eps * max(J.shape) * s[0]
    cov = (vt[keep].T / s[keep] ** 2) @ vt[keep] * (2.0 * r.cost / (len(y) - 2 * k))
    conv = np.concatenate([sy / sx, sx])
    return r.x * conv, np.sqrt(np.diag(cov)) * conv, r.nfev


def main():
    data = np.genfromtxt(TABLE, delimiter=",", names=True)
    x = np.vstack([data["theta_rad"], data["r_s_m"], data["r_k_m"]])
    print(f"table {os.path.relpath(TABLE, ROOT)}: {len(data)} pulses; numpy {np.__version__}, scipy {scipy.__version__}")
    for variant in ["lm-analytic", "trf-2point"]:
        times = []
        for _ in range(REPEATS):
            t0 = time.perf_counter()
            out = [fit_one(x, data[f], variant) for f in FIELDS]
            times.append(time.perf_counter() - t0)
        med = float(np.median(times))
        nfev = [o[2] for o in out]
        print(f"{variant}: median {med * 1e3:.2f} ms for four fields (min {min(times) * 1e3:.2f} ms, "
              f"{REPEATS} runs; nfev {nfev})")
        for f, o in zip(FIELDS, out):
            print(f"    {f}: b = {np.array2string(o[0][:3], precision=4)}, sigma = {np.array2string(o[0][3:], precision=4)}")


if __name__ == "__main__":
    main()
