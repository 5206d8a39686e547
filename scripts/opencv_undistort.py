#!/usr/bin/env python3
"""Reference values of lens distortion from OpenCV (issue 15).

For a few camera profiles (pinhole f, cx, cy and k1, k2, p1, p2, k3 in
OpenCV's order) and a grid of ideal pixels over a 1280 x 1024 image, writes

  tests/data/distortion/opencv_points.csv
    camera,f_px,cx_px,cy_px,k1,k2,p1,p2,k3,
    u_ideal_px,v_ideal_px      the ideal (undistorted) pixel,
    u_dist_px,v_dist_px        cv2.projectPoints of it: the recorded pixel,
    u_undist_px,v_undist_px    cv2.undistortPoints of the recorded pixel with
                               criteria COUNT+EPS, 1000 steps, eps 1e-14, P = K,
    u_cv5_px,v_cv5_px          cv2.undistortPoints with OpenCV's default
                               5 fixed-point steps (not converged near the corners).

The Rust tests (src/camera/lens.rs's user in tests/it/triangulate.rs)
compare their distort/undistort with these to 1e-6 px. CI never runs this
script; its output is committed. It pip-installs numpy and
opencv-python-headless (the same cv2 without GUI libraries) into a venv under
/tmp and re-runs itself there:  python3 scripts/opencv_undistort.py
"""

import os

from _venv import ensure

ensure(["numpy", "cv2"], ["numpy", "opencv-python-headless"], "/tmp/fitcoupling-opencv-venv")

import cv2  # noqa: E402
import numpy as np  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "..", "tests", "data", "distortion", "opencv_points.csv")

# camera, f, cx, cy, k1, k2, p1, p2, k3
PROFILES = [
    (1, 1500.0, 640.0, 512.0, -0.30, 0.0, 0.0, 0.0, 0.0),
    (2, 1200.0, 652.5, 498.0, -0.31, 0.12, 1.0e-3, -6.0e-4, -0.02),
    (3, 2000.0, 630.0, 520.0, 0.15, -0.05, -2.0e-3, 1.5e-3, 0.01),
]


def main():
    us = np.linspace(0.0, 1280.0, 9)
    vs = np.linspace(0.0, 1024.0, 7)
    rows = []
    for cam, f, cx, cy, k1, k2, p1, p2, k3 in PROFILES:
        K = np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])
        D = np.array([k1, k2, p1, p2, k3])
        ideal = np.array([(u, v) for v in vs for u in us], dtype=np.float64)
        xn = np.column_stack([(ideal[:, 0] - cx) / f, (ideal[:, 1] - cy) / f, np.ones(len(ideal))])
        dist, _ = cv2.projectPoints(xn.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, D)
        dist = dist.reshape(-1, 2)
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 1000, 1e-14)
        und = cv2.undistortPoints(dist.reshape(-1, 1, 2), K, D, None, None, K, crit).reshape(-1, 2)
        cv5 = cv2.undistortPoints(dist.reshape(-1, 1, 2), K, D, None, K).reshape(-1, 2)
        for i in range(len(ideal)):
            # Keep points inside the lens map's monotone region (the fold makes
            # the inverse ambiguous): OpenCV's iterate must return to the start.
            if np.hypot(*(und[i] - ideal[i])) > 1e-6:
                continue
            rows.append((cam, f, cx, cy, k1, k2, p1, p2, k3, *ideal[i], *dist[i], *und[i], *cv5[i]))
    with open(OUT, "w") as fh:
        fh.write("# OpenCV " + cv2.__version__ + ", scripts/opencv_undistort.py\n")
        fh.write(
            "camera,f_px,cx_px,cy_px,k1,k2,p1,p2,k3,u_ideal_px,v_ideal_px,u_dist_px,v_dist_px,"
            "u_undist_px,v_undist_px,u_cv5_px,v_cv5_px\n"
        )
        for r in rows:
            fh.write(",".join([str(r[0])] + [repr(float(x)) for x in r[1:]]) + "\n")
    print(f"wrote {OUT} ({len(rows)} points)")


if __name__ == "__main__":
    main()
