#!/usr/bin/env python3
"""Vectorised numpy implementation of the launch map (paper Fig. 6), for the
speed comparison in docs/performance.md.

It is the same model as `fitcoupling map --model pulsed` (the pulsed 3D
rigid-body simulator of src/sim/pulsed/, plane model Eq. 18, fixed beam on
the z axis, no energy jitter): at each pulse the coupling fields are evaluated
from the attitude and offset, the impulses are applied, and the craft flies a
ballistic, torque-free segment (the axis precesses about L at |L|/J_t) to the
next pulse. Drop-off: offset beyond the beam radius before a pulse, ground,
low thrust, or the duration limit. The loop runs over pulses; every operation
is vectorised over all launch cells at once.

Usage:
  python3 scripts/map_numpy.py fixtures/paper_eq19.json --n-r0 200 --n-theta0 200 \
      [--compare map.csv]   # a CSV written by `fitcoupling map --model pulsed`

It installs numpy with pip when it is missing.
"""

import argparse
import json
import math
import subprocess
import sys
import time

try:
    import numpy as np
except ImportError:  # pragma: no cover
    subprocess.check_call([sys.executable, "-m", "pip", "install", "--quiet", "numpy"])
    import numpy as np

G0 = 9.80665


def field(fields, name):
    p = fields.get(name, {}).get("params", {}) if fields else {}
    b = [p.get("b_theta") or 0.0, p.get("b_s") or 0.0, p.get("b_k") or 0.0]
    w = [0.0 if p.get(s) is None else 1.0 / p[s] ** 2 for s in ("sigma_theta", "sigma_s", "sigma_k")]
    return b, w


def ev(f, th, rs, rk):
    (b, w) = f
    num = b[0] * th + b[1] * rs + b[2] * rk
    den = (1.0 + th * th * w[0]) * (1.0 + rs * rs * w[1]) * (1.0 + rk * rk * w[2])
    return num / den


def run(coeffs, r0, th0, power, energy, duration, beam_radius, z0, low_thrust_time):
    craft = coeffs["craft"]
    m, jt = craft["mass_kg"], craft["inertia_transverse_kg_m2"]
    laser = coeffs["laser"]
    plane = coeffs.get("plane", {})
    ms, ls, mk, lk = (field(plane, n) for n in ("c_m_s", "c_L_s", "c_m_k", "c_L_k"))
    ax = coeffs.get("axial", {}).get("c_m_z", {}).get("params")
    if ax is None:  # the documented hover default at the file's power
        c0, wth, wr = m * G0 / (laser["pulse_energy_J"] * laser["rep_rate_Hz"]), 0.0, 0.0
    else:
        c0 = ax["c0"]
        wth = 0.0 if ax.get("sigma_theta") is None else 1.0 / ax["sigma_theta"] ** 2
        wr = 0.0 if ax.get("sigma_r") is None else 1.0 / ax["sigma_r"] ** 2
    rep = power / energy
    period = 1.0 / rep
    n_max = math.ceil(duration * rep * (1.0 - 1e-12))
    weight = m * G0 * (1.0 - 1e-12)

    R, T = np.meshgrid(r0, th0)  # cell k = i_theta*n_r + i_r
    R, T = R.ravel(), T.ravel()
    n = R.size
    x, y, z = R.copy(), np.zeros(n), np.full(n, z0)
    vx, vy, vz = np.zeros(n), np.zeros(n), np.zeros(n)
    # Axis from projected angles (θx = θ0, θy = 0): n = (tan θ0, 0, 1)/|.|
    nx, ny, nz = np.tan(T), np.zeros(n), np.ones(n)
    norm = np.sqrt(nx * nx + ny * ny + nz * nz)
    nx, ny, nz = nx / norm, ny / norm, nz / norm
    lx, ly, lz = np.zeros(n), np.zeros(n), np.zeros(n)
    t = np.zeros(n)
    zmax = z.copy()
    low_since = np.full(n, np.nan)
    alive = np.ones(n, dtype=bool)
    reason = np.full(n, "duration", dtype=object)
    pulses = np.zeros(n, dtype=np.int64)

    for k in range(n_max):
        idx = np.nonzero(alive)[0]
        if idx.size == 0:
            break
        ox, oy = x[idx], y[idx]
        off = ox * ox + oy * oy > beam_radius * beam_radius
        if off.any():
            dead = idx[off]
            reason[dead] = "off-beam"
            alive[dead] = False
            idx, ox, oy = idx[~off], ox[~off], oy[~off]
        ax_, ay_, az_ = nx[idx], ny[idx], nz[idx]
        rho = np.sqrt(ax_ * ax_ + ay_ * ay_)
        th = np.arctan2(rho, az_)
        safe = rho > 0.0
        sx = np.where(safe, ax_ / np.where(safe, rho, 1.0), 1.0)
        sy = np.where(safe, ay_ / np.where(safe, rho, 1.0), 0.0)
        rs = ox * sx + oy * sy
        rk = -ox * sy + oy * sx
        cms, cls_, cmk, clk = ev(ms, th, rs, rk), ev(ls, th, rs, rk), ev(mk, th, rs, rk), ev(lk, th, rs, rk)
        cmz = c0 / ((1.0 + th * th * wth) * (1.0 + (ox * ox + oy * oy) * wr))
        tk = t[idx]
        low = cmz * power < weight
        ls_ = low_since[idx]
        ls_ = np.where(low & np.isnan(ls_), tk, ls_)
        ls_ = np.where(low, ls_, np.nan)
        low_since[idx] = ls_
        lowdrop = low & (tk - ls_ >= low_thrust_time)
        if lowdrop.any():
            dead = idx[lowdrop]
            reason[dead] = "low-thrust"
            alive[dead] = False
            keep = ~lowdrop
            idx, tk, th = idx[keep], tk[keep], th[keep]
            sx, sy, cms, cls_, cmk, clk, cmz = (a[keep] for a in (sx, sy, cms, cls_, cmk, clk, cmz))
        dv = energy / m
        vx[idx] += (cms * sx - cmk * sy) * dv
        vy[idx] += (cms * sy + cmk * sx) * dv
        vz[idx] += cmz * dv
        lx[idx] += (-cls_ * sy - clk * sx) * energy
        ly[idx] += (cls_ * sx - clk * sy) * energy
        pulses[idx] += 1
        t_stop = duration if k + 1 >= n_max else (k + 1) * period
        dt = t_stop - tk
        zz, vzz = z[idx], vz[idx]
        z_end = zz + vzz * dt - 0.5 * G0 * dt * dt
        apex = (vzz > 0.0) & (vzz < G0 * dt)
        zmax[idx] = np.where(apex, np.maximum(zmax[idx], zz + 0.5 * vzz * vzz / G0), zmax[idx])
        ground = z_end < 0.0
        disc = np.sqrt(np.maximum(vzz * vzz + 2.0 * G0 * zz, 0.0))
        tau = np.where(vzz >= 0.0, (vzz + disc) / G0, 2.0 * zz / np.where(disc - vzz > 0, disc - vzz, 1.0))
        step = np.where(ground, np.clip(tau, 0.0, dt), dt)
        # Ballistic, torque-free drift.
        x[idx] += vx[idx] * step
        y[idx] += vy[idx] * step
        z[idx] += vzz * step - 0.5 * G0 * step * step
        vz[idx] -= G0 * step
        Lx, Ly, Lz = lx[idx], ly[idx], lz[idx]
        l2 = Lx * Lx + Ly * Ly + Lz * Lz
        ln = np.sqrt(l2)
        ang = ln * step / jt
        s_, c_ = np.sin(ang), np.cos(ang)
        inv = np.where(ln > 0.0, 1.0 / np.where(ln > 0.0, ln, 1.0), 0.0)
        ux, uy, uz = Lx * inv, Ly * inv, Lz * inv
        n0x, n0y, n0z = nx[idx], ny[idx], nz[idx]
        cx, cy, cz = uy * n0z - uz * n0y, uz * n0x - ux * n0z, ux * n0y - uy * n0x
        dot = ux * n0x + uy * n0y + uz * n0z
        rot = ln > 0.0
        nx[idx] = np.where(rot, n0x * c_ + cx * s_ + ux * dot * (1.0 - c_), n0x)
        ny[idx] = np.where(rot, n0y * c_ + cy * s_ + uy * dot * (1.0 - c_), n0y)
        nz[idx] = np.where(rot, n0z * c_ + cz * s_ + uz * dot * (1.0 - c_), n0z)
        t[idx] = np.where(ground, tk + step, t_stop)
        z[idx] = np.where(ground, 0.0, z[idx])
        zmax[idx] = np.where(ground, zmax[idx], np.maximum(zmax[idx], z[idx]))
        if ground.any():
            dead = idx[ground]
            reason[dead] = "ground"
            alive[dead] = False
    return t, zmax, reason, pulses


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("coeffs")
    ap.add_argument("--r0", default="-0.002:0.002", help="A:B, m")
    ap.add_argument("--theta0", default="-0.02:0.02", help="A:B, rad")
    ap.add_argument("--n-r0", type=int, default=100)
    ap.add_argument("--n-theta0", type=int, default=100)
    ap.add_argument("--power-W", type=float, default=5000.0)
    ap.add_argument("--energy-J", type=float, default=100.0)
    ap.add_argument("--duration-s", type=float, default=5.0)
    ap.add_argument("--beam-radius-m", type=float, default=0.02)
    ap.add_argument("--z0-m", type=float, default=0.0)
    ap.add_argument("--low-thrust-time-s", type=float, default=0.1)
    ap.add_argument("--compare", help="a map CSV from `fitcoupling map` of the same grid")
    a = ap.parse_args()
    with open(a.coeffs) as f:
        coeffs = json.load(f)
    ra, rb = (float(v) for v in a.r0.split(":"))
    ta, tb = (float(v) for v in a.theta0.split(":"))
    r0 = np.linspace(ra, rb, a.n_r0)
    th0 = np.linspace(ta, tb, a.n_theta0)
    t0 = time.perf_counter()
    dur, zmax, reason, pulses = run(
        coeffs, r0, th0, a.power_W, a.energy_J, a.duration_s, a.beam_radius_m, a.z0_m, a.low_thrust_time_s
    )
    wall = time.perf_counter() - t0
    total = int(pulses.sum())
    cells = r0.size * th0.size
    out = {
        "cells": cells,
        "wall_s": wall,
        "pulse_evaluations": total,
        "pulses_per_s": total / wall,
        "numpy": np.__version__,
    }
    if a.compare:
        import csv

        with open(a.compare) as f:
            rows = list(csv.DictReader(f))
        rd = np.array([float(r["duration_s"]) for r in rows])
        rz = np.array([float(r["max_altitude_m"]) for r in rows])
        rr = np.array([r["reason"] for r in rows], dtype=object)
        out["max_abs_duration_diff_s"] = float(np.max(np.abs(rd - dur)))
        out["max_abs_altitude_diff_m"] = float(np.max(np.abs(rz - zmax)))
        out["reason_mismatches"] = int(np.sum(rr != reason))
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
