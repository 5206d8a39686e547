"""fitcoupling: beam-riding diagnostics for laser-propelled vehicles, from Python.

After Scharring, Eckel and Röser, *Beam-Riding Simulation and Diagnostics for
Beamed-Energy Vehicles*. The computations are the Rust library's (the
``fitcoupling`` command's main job, fits and stability analysis); this
package hands their results over as dicts, polars DataFrames and numpy
arrays, in SI units.

>>> import fitcoupling
>>> c = fitcoupling.run("fixtures/hover_a/tracks.csv")   # craft.json, dlt.csv, laser.csv beside it
>>> c.headline["verdict"], c.coefficients["plane"]["c_m_s"]["params"]["b_s"]
>>> c.pulses.select("r_s_m", "c_m_s"), c.pulse_units["c_m_s"]          # 'N s/J'
>>> fitcoupling.plane_model(c.coefficients["plane"]["c_m_s"], 0.0, 0.01, 0.0)
>>> c.write("out/hover_a")                                              # the CLI's files

Errors of the library (a missing sidecar, a bad row, an impossible fit)
raise :class:`FitcouplingError` with the library's message, which names the
file, the row or field and what was expected.
"""

from __future__ import annotations

import html
import io
import json
import os
from functools import cached_property
from pathlib import Path
from typing import Any, Callable, Mapping, Union

import numpy as np
import polars as pl

from . import _native
from ._native import FitcouplingError

__all__ = [
    "Campaign",
    "FitcouplingError",
    "Progress",
    "axial_model",
    "fit",
    "plane_model",
    "run",
    "stability",
    "tqdm_progress",
    "units",
    "xy_model",
]

__version__: str = _native.version()

PathLike = Union[str, "os.PathLike[str]"]
#: A progress callback: ``progress(stage, done, total)``. ``stage`` is
#: "ingest", "ingest: triangulation and poses", "ingest: segments and
#: pulses", "fit" or "stability"; ``done`` of ``total`` counts the flights
#: of an ingest pass (both 0 for the other stages).
Progress = Callable[[str, int, int], object]


def _options(**kw: Any) -> str:
    """The keywords that were given (not None, not False) as a JSON object."""
    out = {}
    for k, v in kw.items():
        if v is None or v is False:
            continue
        if isinstance(v, os.PathLike):
            v = os.fspath(v)
        elif isinstance(v, (tuple, list, np.ndarray)):
            v = [float(x) for x in v]
        out[k] = v
    return json.dumps(out, allow_nan=False)


def run(
    tracks: PathLike,
    *,
    craft: PathLike | None = None,
    dlt: PathLike | None = None,
    laser: PathLike | None = None,
    lab: PathLike | None = None,
    cameras: PathLike | None = None,
    format: str | None = None,
    fps: float | None = None,
    rep_rate: float | None = None,
    energy: float | None = None,
    marker_map: str | Mapping[str, str] | None = None,
    t0_s: float | None = None,
    gravity: tuple[float, float, float] | None = None,
    gravity_magnitude: float | None = None,
    fit_gravity_magnitude: bool = False,
    beam_point_m: tuple[float, float, float] | None = None,
    beam_direction: tuple[float, float, float] | None = None,
    mc_samples: int | None = None,
    seed: int | None = None,
    measurement_only: bool = False,
    linear: bool = False,
    estimator: str | None = None,
    keep_markers: bool = False,
    progress: Progress | None = None,
) -> Campaign:
    """Run the main job on a flight campaign: ``fitcoupling TRACKS`` as a call.

    Tracks (tidy CSV/Parquet, DLTdv/Argus ``xypts.csv`` or MCAP) → ingest
    (triangulation, poses, per-pulse Δp, ΔL and coupling coefficients,
    Eqs. 1–2, 17) → the Eq. 18 plane, Eq. 21 x/y and axial fits → the
    stability criteria (δ, Eq. 8; ε, Eq. 15; κ, ω, T) with their Monte Carlo
    P(verdict) → the headline. Nothing is written (see :meth:`Campaign.write`).

    The sidecars ``craft.json``, ``dlt.csv``, ``laser.csv``, ``lab.json`` and
    ``cameras.json`` are looked for beside the tracks unless given. The other
    keywords are the command's flags with ``-`` written ``_`` (``--mc-samples``
    is ``mc_samples``); see ``fitcoupling --help``: ``format`` ("tidy", "dltdv",
    "mcap"), ``fps`` (Hz), ``rep_rate`` (Hz) with ``energy`` (J) instead of a
    laser log, ``marker_map`` ({"pt1": "A1"} or "pt1=A1,pt2=A2"), ``t0_s``
    (time of the first xypts.csv row, s), ``gravity`` (m/s², calibration
    frame), ``gravity_magnitude`` (m/s²), ``fit_gravity_magnitude``,
    ``beam_point_m`` with ``beam_direction``, ``mc_samples`` (20000) and
    ``seed`` (20111) of the Monte Carlo, ``measurement_only`` (no scatter τ),
    ``linear`` (undamped Eq. 17) and ``estimator`` ("joint", the default,
    or "per-field": docs/fitting.md). ``keep_markers`` keeps the triangulated
    markers, so that :meth:`Campaign.write` with ``replay=`` has their topics.

    ``progress(stage, done, total)`` is called as the campaign goes (see
    :data:`Progress` and :func:`tqdm_progress`); an exception it raises, or
    Ctrl-C, stops the campaign and is raised here. The GIL is released
    while the campaign runs.

    Raises :class:`FitcouplingError` naming the file (and row or field) at fault.
    """
    # The keywords of this call, by name, but the tracks and the callback.
    options = dict(locals())
    del options["tracks"], options["progress"]
    if isinstance(marker_map, Mapping):
        options["marker_map"] = dict(marker_map)
    return Campaign(_native.run(os.fspath(tracks), _options(**options), progress))


def tqdm_progress(bar: Any) -> Progress:
    """A :data:`Progress` callback that drives a ``tqdm`` bar.

    >>> from tqdm.auto import tqdm
    >>> with tqdm() as bar:
    ...     c = fitcoupling.run("tracks.csv", progress=fitcoupling.tqdm_progress(bar))
    """

    def progress(stage: str, done: int, total: int) -> None:
        bar.set_description(stage, refresh=False)
        bar.total = total if total > 0 else None
        bar.n = done
        bar.refresh()

    return progress


def _frame(parquet: bytes) -> pl.DataFrame:
    return pl.read_parquet(io.BytesIO(parquet))


def units(source: PathLike | bytes) -> dict[str, str]:
    """The unit of each column of a Parquet table written by fitcoupling
    (``pulses.parquet``, ``poses.parquet``), read from its Arrow field
    metadata (key ``unit``): e.g. ``{"c_m_s": "N s/J", "r_s_m": "m", ...}``.
    Counts, indices and correlations have the unit ``"1"``."""
    if isinstance(source, (bytes, bytearray, memoryview)):
        return _native.parquet_units(bytes(source), "(bytes)")
    path = os.fspath(source)
    with open(path, "rb") as f:
        return _native.parquet_units(f.read(), path)


class Campaign:
    """The results of :func:`run`: what the CLI writes, in memory.

    ``coefficients`` is coefficients.json (fitcoupling-coefficients/1) as a
    dict; ``pulses`` the pulse table (pulses.parquet) as a polars DataFrame,
    with ``pulse_units`` its columns' units from the table's Arrow field
    metadata; ``poses`` and ``pose_units`` the per-frame poses
    (poses.parquet); ``headline`` and ``report`` report.json's ``headline``
    and the whole of report.json. ``write(out_dir)`` writes the CLI's files;
    in Jupyter the campaign shows its report.html.
    """

    def __init__(self, native: _native.NativeCampaign) -> None:
        self._native = native
        self._out_dir: Path | None = None

    @property
    def tracks(self) -> Path:
        """The tracks file of the campaign."""
        return Path(self._native.tracks())

    @cached_property
    def coefficients(self) -> dict[str, Any]:
        """coefficients.json: the fitted fitcoupling-coefficients/1 file."""
        return json.loads(self._native.coefficients_json())

    @cached_property
    def _pulses_parquet(self) -> bytes:
        return self._native.pulses_parquet()

    @cached_property
    def pulses(self) -> pl.DataFrame:
        """The pulse table, one row per kept pulse (the rows of pulses.parquet)."""
        return _frame(self._pulses_parquet)

    @cached_property
    def pulse_units(self) -> dict[str, str]:
        """Column → SI unit of :attr:`pulses`, from the table's Arrow field metadata."""
        return units(self._pulses_parquet)

    @cached_property
    def _poses_parquet(self) -> bytes:
        return self._native.poses_parquet()

    @cached_property
    def poses(self) -> pl.DataFrame:
        """The per-frame poses (poses.parquet): flight, frame, t_s, x_m, y_m, z_m,
        theta_x_rad, theta_y_rad, rms_residual_m, n_markers."""
        return _frame(self._poses_parquet)

    @cached_property
    def pose_units(self) -> dict[str, str]:
        """Column → SI unit of :attr:`poses`, from the table's Arrow field metadata."""
        return units(self._poses_parquet)

    @cached_property
    def headline(self) -> dict[str, Any]:
        """The verdict the data support, P(verdict) and its conditions (report.json's ``headline``)."""
        return json.loads(self._native.headline_json())

    @property
    def report(self) -> dict[str, Any]:
        """report.json (fitcoupling-report/1), its ``outputs`` in the folder of the
        last :meth:`write` (before one: ``TRACKS_STEM.fitcoupling/`` beside the tracks)."""
        out = None if self._out_dir is None else os.fspath(self._out_dir)
        return json.loads(self._native.report_json(out))

    def write(
        self,
        out_dir: PathLike | None = None,
        *,
        poses: bool = False,
        replay: PathLike | None = None,
        figures: bool = True,
    ) -> Path:
        """Write the CLI's files into ``out_dir`` (default ``TRACKS_STEM.fitcoupling/``
        beside the tracks): coefficients.json, pulses.parquet, report.md,
        report.json, report.html and figures/ (``figures=False``: none);
        ``poses=True`` adds poses.parquet, ``replay="x.mcap"`` a Foxglove
        replay. Each file is written atomically; an input is never overwritten.
        Returns the folder."""
        out = Path(self._native.default_out_dir() if out_dir is None else out_dir)
        self._native.write(
            os.fspath(out), poses, None if replay is None else os.fspath(replay), figures
        )
        self._out_dir = out
        return out

    def html(self, *, figures: bool = True) -> str:
        """report.html as text (inline SVG figures, no scripts)."""
        return self._native.html(figures)

    def _repr_html_(self) -> str:
        # In an iframe, so that the report's style sheet stays out of the notebook's.
        page = html.escape(self.html(), quote=True)
        return f'<iframe srcdoc="{page}" style="width:100%;height:720px;border:1px solid #ccc"></iframe>'

    def __repr__(self) -> str:
        return f"<fitcoupling.Campaign {self.tracks}: {self._native.headline_line()}>"


def _table_bytes(pulses: pl.DataFrame | PathLike) -> tuple[bytes, str]:
    if isinstance(pulses, pl.DataFrame):
        buf = io.BytesIO()
        pulses.write_parquet(buf)
        return buf.getvalue(), "pulses (DataFrame)"
    path = os.fspath(pulses)
    if not path.lower().endswith((".parquet", ".pq")):
        return _table_bytes(pl.read_csv(path, null_values=["NaN", ""]))[0], path
    with open(path, "rb") as f:
        return f.read(), path


def fit(
    pulses: pl.DataFrame | PathLike,
    model: str = "plane",
    *,
    sigma_mode: str = "auto",
    profile: bool = False,
    independent_pulses: bool = False,
    exact_geometry: bool = False,
    measurement_only: bool = False,
    linear: bool = False,
    estimator: str | None = None,
    frame_tilt_sd_rad: float | None = None,
    beam_offset_sd_m: float | None = None,
    full: bool = False,
) -> dict[str, Any]:
    """Fit a coupling model to a pulse table: ``fitcoupling fit --model MODEL``.

    ``pulses`` is a pulse table (a DataFrame such as :attr:`Campaign.pulses`,
    or a .parquet/.csv file) with the geometry (theta_rad, r_s_m, r_k_m, …),
    the coefficients (c_m_*, c_L_*) and optionally their ``_err`` and
    ``_corr_prev`` columns. ``model`` is "plane" (Eq. 18: c_m_s, c_L_s,
    c_m_k, c_L_k), "xy" (Eq. 21), "axial" or "all". The options are
    ``fitcoupling fit``'s flags: ``estimator`` is "joint" (the default where
    the table has the lab-frame columns theta_x_rad, …, c_L_y; then the frame
    prior is ``frame_tilt_sd_rad``, default 1e-3, and ``beam_offset_sd_m``,
    default 2e-3) or "per-field". Returns the model's section of
    coefficients.json (for "all", the whole file without craft and laser);
    with ``full=True``, ``{"coefficients": file, "fields": [per-field
    reports], "skipped": [...]}``. The GIL is released during the fit.
    """
    options = dict(locals())
    del options["pulses"], options["full"]
    data, name = _table_bytes(pulses)
    out = json.loads(_native.fit(data, name, _options(**options)))
    if full:
        return out
    file = out["coefficients"]
    return file if model == "all" else file.get(model, {})


def stability(
    coefficients: Mapping[str, Any] | PathLike,
    *,
    mc_samples: int | None = None,
    seed: int | None = None,
    r0_m: float | None = None,
    theta0_rad: float | None = None,
) -> dict[str, Any]:
    """The flight-dynamics analysis of a coefficient file: ``fitcoupling stability --json``.

    ``coefficients`` is a fitcoupling-coefficients/1 file (a dict such as
    :attr:`Campaign.coefficients`, or its path) with craft, laser and
    plane.c_m_s/plane.c_L_s. Returns a, b, c, d, μ, λ (Eqs. 3–7), δ (Eq. 8),
    ε (Eq. 15), κ, ω, T, the verdict, the slopes, and with covariances the
    delta-method errors and the Monte Carlo P(verdict) (``mc_samples``,
    ``seed``); ``r0_m`` with ``theta0_rad`` adds the phase of Eq. 11.
    """
    if isinstance(coefficients, Mapping):
        text, name = json.dumps(coefficients, allow_nan=False), "coefficients"
    else:
        name = os.fspath(coefficients)
        with open(name, encoding="utf-8") as f:
            text = f.read()
    opts = _options(mc_samples=mc_samples, seed=seed, r0_m=r0_m, theta0_rad=theta0_rad)
    return json.loads(_native.stability(text, name, opts))


def _params(field: Mapping[str, Any]) -> str:
    params = field.get("params", field)
    return json.dumps({k: (None if v is None else float(v)) for k, v in params.items()})


def _evaluate(kind: str, field: Mapping[str, Any], *coords: Any) -> np.ndarray:
    arrays = np.broadcast_arrays(*[np.asarray(c, dtype=np.float64) for c in coords])
    shape = arrays[0].shape
    raw = [np.ascontiguousarray(a, dtype="<f8").tobytes() for a in arrays]
    out = np.frombuffer(_native.evaluate(kind, _params(field), raw), dtype="<f8").reshape(shape)
    return out.copy()


def plane_model(params: Mapping[str, Any], theta: Any, r_s: Any, r_k: Any) -> np.ndarray:
    """Eq. 18, the plane-of-inclination field:

    c = (b_θ·θ + b_s·r_s + b_k·r_k) / ((1+(θ/σ_θ)²)(1+(r_s/σ_s)²)(1+(r_k/σ_k)²))

    ``params`` is a field of coefficients.json (``c.coefficients["plane"]["c_m_s"]``)
    or its ``params`` (b_theta per rad, b_s and b_k per m, σ in rad or m;
    a σ of None, or missing, is undamped). θ in rad, r_s and r_k in m, as
    numpy arrays (broadcast together). c_m in N·s/J, c_L in N·m·s/J.
    """
    return _evaluate("plane", params, theta, r_s, r_k)


def xy_model(params: Mapping[str, Any], theta_x: Any, r_x: Any, theta_y: Any, r_y: Any) -> np.ndarray:
    """Eq. 21, the x/y field:

    c = (b_θx·θx + b_x·r_x + b_θy·θy + b_y·r_y) / ((1+(θx/σ_θx)²)(1+(r_x/σ_x)²)(1+(θy/σ_θy)²)(1+(r_y/σ_y)²))

    ``params`` as for :func:`plane_model` (an ``xy`` field of coefficients.json).
    """
    return _evaluate("xy", params, theta_x, r_x, theta_y, r_y)


def axial_model(params: Mapping[str, Any], theta: Any, r: Any, z: Any = None) -> np.ndarray:
    """The axial field c_m_z = c0·f(z) / ((1+(θ/σ_θ)²)(1+(r/σ_r)²)), N·s/J.

    θ in rad, r = |r| in m. With ``z`` (altitude, m) and the params
    ``z_focus``/``sigma_z``, f(z) = 1/(1+((z−z_focus)/sigma_z)²); otherwise f ≡ 1.
    """
    coords = (theta, r) if z is None else (theta, r, z)
    return _evaluate("axial", params, *coords)
