"""`fitcoupling.run` against the CLI on the same campaigns: the coefficients,
the headline and report.json agree to 1e-12, the pulse table has the CLI's
rows with the units of its Arrow field metadata, `Campaign.write` writes the
CLI's files, and `fit`/`stability` agree with `fitcoupling fit`/`stability`."""

from __future__ import annotations

import json
import math
from pathlib import Path

import polars as pl
import pyarrow.parquet as pq
import pytest

import fitcoupling
from conftest import Both, run_cli

TOL = 1e-12


def assert_close(a, b, path="$"):
    """Equal structures; numbers equal to a relative 1e-12 (NaN = NaN)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), f"{path}: keys {sorted(a)} vs {sorted(b)}"
        for k in a:
            assert_close(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), f"{path}: lengths differ"
        for i, (x, y) in enumerate(zip(a, b)):
            assert_close(x, y, f"{path}[{i}]")
    elif isinstance(a, float) or isinstance(b, float):
        assert isinstance(a, (int, float)) and isinstance(b, (int, float)), f"{path}: {a!r} vs {b!r}"
        if math.isnan(a) or math.isnan(b):
            assert math.isnan(a) and math.isnan(b), f"{path}: {a} vs {b}"
        else:
            assert abs(a - b) <= TOL * max(abs(a), abs(b)), f"{path}: {a!r} vs {b!r}"
    else:
        assert a == b, f"{path}: {a!r} vs {b!r}"


CAMPAIGNS = ["hover", "beam_riding", "unseen"]


@pytest.fixture(params=CAMPAIGNS)
def both(request) -> Both:
    return request.getfixturevalue(request.param)


def test_coefficients_and_headline_equal_the_cli(both: Both):
    assert_close(both.py.coefficients, both.cli_json("coefficients.json"))
    assert_close(both.py.headline, both.cli_json("report.json")["headline"])


def test_report_equals_the_cli_after_write(both: Both, tmp_path: Path):
    out = both.py.write(tmp_path / "out")
    cli = both.cli_json("report.json")
    mine = both.py.report
    # The outputs name their own folder; everything else is the same.
    assert mine.pop("outputs") == {k: str(out / k) for k in cli.pop("outputs")}
    assert_close(mine, cli)
    # The written files: coefficients.json byte for byte, the pulse table row for row.
    assert (out / "coefficients.json").read_bytes() == (both.cli_out / "coefficients.json").read_bytes()
    assert json.loads((out / "report.json").read_text())["headline"] == cli["headline"]
    for name in ["report.md", "report.html"]:
        assert (out / name).stat().st_size > 0
    assert pl.read_parquet(out / "pulses.parquet").equals(pl.read_parquet(both.cli_out / "pulses.parquet"))


def test_pulses_have_the_cli_rows_and_units_from_the_metadata(both: Both):
    cli = pl.read_parquet(both.cli_out / "pulses.parquet")
    df = both.py.pulses
    assert df.height == cli.height == both.cli_json("report.json")["ingest"]["pulses_kept"]
    assert df.columns == cli.columns
    assert df.equals(cli)
    # The units are read from the Arrow field metadata of the table: check them
    # against pyarrow's reading of the CLI's file, column by column.
    schema = pq.read_schema(both.cli_out / "pulses.parquet")
    file_units = {f.name: f.metadata[b"unit"].decode() for f in schema if f.metadata and b"unit" in f.metadata}
    assert both.py.pulse_units == file_units
    assert set(file_units) == set(df.columns), "every column has a unit"
    assert fitcoupling.units(both.cli_out / "pulses.parquet") == file_units
    # SI units as the paper defines the quantities: c_m = Δp/E_L (Eq. 1),
    # c_L = ΔL/E_L (Eq. 2); the geometry of Eq. 18 in rad and m.
    assert file_units["c_m_s"] == "N s/J" and file_units["c_L_s"] == "N m s/J"
    assert file_units["c_m_s_err"] == "N s/J" and file_units["c_m_s_corr_prev"] == "1"
    assert file_units["theta_rad"] == "rad" and file_units["r_s_m"] == "m" and file_units["energy_J"] == "J"
    for name, unit in file_units.items():
        base = name.removesuffix("_err")
        for suffix, expect in [("_rad", "rad"), ("_m", "m"), ("_s", "s"), ("_J", "J"), ("_Ns", "N s"), ("_Nms", "N m s")]:
            # (c_m_s, c_L_s: coefficients along s, not seconds; cov__: products;
            # dframe__: derivatives, the unit of m[a] per unit of a frame unknown)
            if base.endswith(suffix) and not name.startswith(("cov", "dframe", "c_m_", "c_L_")):
                assert unit == expect, f"{name}: {unit}"


def test_poses_have_units_from_the_metadata(hover: Both):
    path = hover.cli_out / "poses.parquet"
    cli = pl.read_parquet(path)
    assert hover.py.poses.equals(cli)
    schema = pq.read_schema(path)
    file_units = {f.name: f.metadata[b"unit"].decode() for f in schema}
    assert hover.py.pose_units == file_units
    assert file_units["z_m"] == "m" and file_units["t_s"] == "s" and file_units["theta_x_rad"] == "rad"
    assert hover.py.poses.height == hover.cli_json("report.json")["ingest"]["poses"]


def test_fit_of_the_dataframe_equals_the_campaign_fit(hover: Both):
    # Per field, the campaign's fits are those of its pulse table.
    per_field = fitcoupling.run(hover.tracks, estimator="per-field", mc_samples=200)
    coeffs = per_field.coefficients
    fitted = fitcoupling.fit(per_field.pulses, "all", estimator="per-field")
    assert_close(fitted, {k: v for k, v in coeffs.items() if k not in ("craft", "laser")})
    plane = fitcoupling.fit(per_field.pulses, "plane", estimator="per-field")
    assert_close(plane, coeffs["plane"])
    # The same table read from the CLI's file.
    assert_close(fitcoupling.fit(hover.cli_out / "pulses.parquet", "plane", estimator="per-field"), coeffs["plane"])


def test_fit_is_joint_by_default_as_the_cli(tmp_path, hover: Both):
    """`fit` of a pulse table with the lab-frame columns is the joint fit, as
    `fitcoupling fit` (same frame prior defaults); without them, per field."""
    table = hover.cli_out / "pulses.parquet"
    out = tmp_path / "coefficients.json"
    run_cli("fit", str(table), "--out", str(out))
    cli = json.loads(out.read_text())
    plane = fitcoupling.fit(table, "plane")
    assert_close(plane, cli["plane"])
    assert plane != fitcoupling.fit(table, "plane", estimator="per-field")
    assert "joint_covariance" in fitcoupling.fit(table, "all")
    with pytest.raises(fitcoupling.FitcouplingError, match="estimator"):
        fitcoupling.fit(table, "plane", estimator="both")


def test_stability_equals_the_cli(hover: Both):
    out = json.loads(run_cli("stability", str(hover.cli_out / "coefficients.json"), "--json").stdout)
    assert_close(fitcoupling.stability(hover.py.coefficients), out)
    assert_close(fitcoupling.stability(hover.cli_out / "coefficients.json"), out)
    assert out["verdict"] == hover.py.report["stability"]["verdict"]


def test_progress_is_reported_and_an_exception_stops_the_run(hover: Both):
    seen = []
    fitcoupling.run(hover.tracks, mc_samples=200, progress=lambda s, d, n: seen.append((s, d, n)))
    stages = [s for s, _, _ in seen]
    assert stages[0] == "ingest" and stages[-1] == "stability" and "fit" in stages
    flights = [(d, n) for s, d, n in seen if s == "ingest: triangulation and poses"]
    assert flights[-1] == (30, 30) and [d for d, _ in flights] == list(range(1, 31))

    class Stop(Exception):
        pass

    def stop(stage, done, total):
        if stage == "fit":
            raise Stop

    with pytest.raises(Stop):
        fitcoupling.run(hover.tracks, mc_samples=200, progress=stop)


def test_html_for_jupyter(hover: Both):
    page = hover.py._repr_html_()
    assert page.startswith("<iframe srcdoc=") and "fitcoupling report" in page
    assert "<svg" in hover.py.html()


def test_joint_estimator_and_replay_markers_equal_the_cli(tmp_path: Path):
    """``estimator="joint"`` is the CLI's ``--estimator joint`` (the same
    coefficients and the report's joint section), and ``keep_markers=True``
    puts the marker topics in the replay, as ``--poses FILE.mcap`` does."""
    from conftest import ROOT

    tracks = ROOT / "fixtures" / "hover_a_flight1" / "tracks.csv"
    c = fitcoupling.run(tracks, estimator="joint", keep_markers=True)
    out = tmp_path / "cli"
    run_cli(str(tracks), "--out-dir", str(out), "--quiet", "--no-figures", "--estimator", "joint",
            "--poses", str(tmp_path / "cli.mcap"))
    assert_close(c.coefficients, json.loads((out / "coefficients.json").read_text()))
    c.write(tmp_path / "py", replay=tmp_path / "py.mcap", figures=False)
    report = json.loads((tmp_path / "py" / "report.json").read_text())
    assert report["joint"]["estimator"] == "joint"
    for mcap in [tmp_path / "py.mcap", tmp_path / "cli.mcap"]:
        data = mcap.read_bytes()
        assert b"/markers" in data and b"/scene/markers" in data and b"/pose_state" in data, mcap
    plain = fitcoupling.run(tracks)
    plain.write(tmp_path / "plain", replay=tmp_path / "plain.mcap", figures=False)
    assert b"/scene/markers" not in (tmp_path / "plain.mcap").read_bytes()
    with pytest.raises(fitcoupling.FitcouplingError, match="estimator"):
        fitcoupling.run(tracks, estimator="odr")
