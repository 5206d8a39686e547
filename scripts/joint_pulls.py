#!/usr/bin/env python3
"""Pulls of the ingest's joint per-pulse error model against a campaign's truth.

Usage: python3 scripts/joint_pulls.py PULSES.csv TRUTH.json

PULSES.csv is `fitcoupling ingest TRACKS --out PULSES.csv` (the pulse table
with its cov__/cov_prev__ columns); TRUTH.json is our synth's truth.json
(flights[].pulses[] with theta_x_rad, offset_m, c_m_x, ...) or a foreign
campaign's (pulses[] with theta_rad, phi_rad, r_s_m, r_k_m, c_m_s, ...;
../shared/foreign/README.md), matched by flight and t_s (1e-5 s).

Prints, for the Cartesian measurement vector m = (θx, θy, r_x, r_y, c_m_x,
c_m_y, c_L_x, c_L_y), the sd of the raw pulls (m − truth)/σ and of the
residuals whitened by each flight's block-tridiagonal covariance (block
Cholesky), and the largest same-pulse and lag-1 correlation of the whitened
residuals. Standard library only.
"""

import csv
import json
import math
import sys

NAMES = ["theta_x_rad", "theta_y_rad", "r_x_m", "r_y_m", "c_m_x", "c_m_y", "c_L_x", "c_L_y"]
N = len(NAMES)


def truth_table(path):
    t = json.load(open(path))
    out = {}
    if "pulses" in t:
        for p in t["pulses"]:
            # The foreign φ is the azimuth of the lean, ours of s (opposite to
            # it, docs/conventions.md): ours = theirs + π; r_s, r_k and the
            # coefficients are in our (s, k).
            th, ph = p["theta_rad"], p["phi_rad"] + math.pi
            c, s = math.cos(ph), math.sin(ph)
            rot = lambda a, b: (a * c - b * s, a * s + b * c)  # (s, k) components -> (x, y)
            n = (-math.sin(th) * c, -math.sin(th) * s, math.cos(th))
            v = [math.atan2(-n[0], n[2]), math.atan2(-n[1], n[2])]
            v += rot(p["r_s_m"], p["r_k_m"]) + rot(p["c_m_s"], p["c_m_k"]) + rot(p["c_L_s"], p["c_L_k"])
            out.setdefault(p["flight"], []).append((p["t_s"], v))
    else:
        for f in t["flights"]:
            for p in f["pulses"]:
                v = [p["theta_x_rad"], p["theta_y_rad"], p["offset_m"][0], p["offset_m"][1]]
                v += [p["c_m_x"], p["c_m_y"], p["c_L_x"], p["c_L_y"]]
                out.setdefault(f["flight"], []).append((p["t_s"], v))
    return out


def cholesky(a):
    n = len(a)
    l = [[0.0] * n for _ in range(n)]
    for i in range(n):
        for j in range(i + 1):
            s = a[i][j] - sum(l[i][k] * l[j][k] for k in range(j))
            if i == j:
                if s <= 0.0:
                    raise ValueError("not positive definite")
                l[i][i] = math.sqrt(s)
            else:
                l[i][j] = s / l[j][j]
    return l


def solve_lower(l, b):
    x = []
    for i in range(len(b)):
        x.append((b[i] - sum(l[i][k] * x[k] for k in range(i))) / l[i][i])
    return x


def whiten_flight(rows):
    """rows: list of (residual r, cov block C, lag block P = Cov(m_k, m_{k-1}))."""
    out, lprev = [], None
    for r, c, p in rows:
        if lprev is None:
            a = [row[:] for row in c]
            lk = cholesky(a)
            w = solve_lower(lk, r)
            bk = None
        else:
            # L_{k,k-1} = P L_{k-1}^{-T}: row i solves L_{k-1} x = P[i].
            bk = [solve_lower(lprev, p[i]) for i in range(N)]
            a = [[c[i][j] - sum(bk[i][m] * bk[j][m] for m in range(N)) for j in range(N)] for i in range(N)]
            lk = cholesky(a)
            rhs = [r[i] - sum(bk[i][m] * wprev[m] for m in range(N)) for i in range(N)]
            w = solve_lower(lk, rhs)
        out.append(w)
        lprev, wprev = lk, w
    return out


def main():
    pulses_csv, truth_json = sys.argv[1], sys.argv[2]
    truth = truth_table(truth_json)
    rows = list(csv.DictReader(open(pulses_csv)))
    cov = lambda row, a, b: float(row[f"cov__{NAMES[min(a, b)]}__{NAMES[max(a, b)]}"])
    flights = {}
    for row in rows:
        f, t = int(row["flight"]), float(row["t_s"])
        match = [v for (tt, v) in truth.get(f, []) if abs(tt - t) < 1e-5]
        if not match:
            continue
        r = [float(row[NAMES[a]]) - match[0][a] for a in range(N)]
        c = [[cov(row, a, b) for b in range(N)] for a in range(N)]
        p = [[float(row[f"cov_prev__{NAMES[a]}__{NAMES[b]}"]) for b in range(N)] for a in range(N)]
        flights.setdefault(f, []).append((int(row["pulse"]), r, c, p))
    raw, white, follows = [], [], []
    for f in sorted(flights):
        fl = sorted(flights[f])
        chain = []
        for i, (pulse, r, c, p) in enumerate(fl):
            ok = i > 0 and fl[i - 1][0] + 1 == pulse
            chain.append((r, c, p if ok else [[0.0] * N for _ in range(N)]))
            raw.append([r[a] / math.sqrt(c[a][a]) for a in range(N)])
            follows.append(ok)
        white += whiten_flight(chain)
    n = len(raw)
    sd = lambda xs, a: math.sqrt(sum(x[a] ** 2 for x in xs) / len(xs))
    print(f"{n} pulses matched in {len(flights)} flights")
    print(f"{'entry':>12} {'raw sd':>8} {'whitened sd':>12} {'raw mean':>9}")
    for a in range(N):
        mean = sum(x[a] for x in raw) / n
        print(f"{NAMES[a]:>12} {sd(raw, a):8.3f} {sd(white, a):12.3f} {mean:+9.3f}")

    def corr(pairs, a, b):
        sab = sum(white[i][a] * white[j][b] for i, j in pairs)
        saa = sum(white[i][a] ** 2 for i, j in pairs)
        sbb = sum(white[j][b] ** 2 for i, j in pairs)
        return sab / math.sqrt(saa * sbb)

    same = [(i, i) for i in range(n)]
    lag = [(i, i - 1) for i in range(1, n) if follows[i]]
    worst = max(
        ((corr(pairs, a, b), what, a, b) for what, pairs in (("same pulse", same), ("lag 1", lag))
         for a in range(N) for b in range(N) if not (what == "same pulse" and a == b)),
        key=lambda x: abs(x[0]))
    print(f"largest whitened correlation {worst[0]:+.3f} ({worst[1]}, {NAMES[worst[2]]}–{NAMES[worst[3]]})")


if __name__ == "__main__":
    main()
