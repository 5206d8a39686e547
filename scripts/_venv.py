"""Shared bootstrap of the Python scripts: make numpy and scipy importable,
installing them with pip into a venv under /tmp (and re-executing the
script there) when the running interpreter lacks them."""

import os
import subprocess
import sys

VENV = "/tmp/fitcoupling-golden-venv"


def ensure_numpy_scipy():
    try:
        import numpy  # noqa: F401
        import scipy  # noqa: F401
        return
    except ImportError:
        pass
    if os.environ.get("FITCOUPLING_GOLDEN_VENV") == "1":
        sys.exit("numpy/scipy still missing inside the venv")
    py = os.path.join(VENV, "bin", "python")
    if not os.path.exists(py):
        subprocess.check_call([sys.executable, "-m", "venv", VENV])
    subprocess.check_call([py, "-m", "pip", "install", "-q", "numpy", "scipy"])
    os.execve(py, [py] + sys.argv, dict(os.environ, FITCOUPLING_GOLDEN_VENV="1"))
