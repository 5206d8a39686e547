"""docs/schemas/: the JSON Schemas of coefficients.json and report.json are
valid 2020-12 schemas, every real output of the main job validates, and
documents that break the format do not."""

from __future__ import annotations

import copy
import json
import shutil

import jsonschema
import pytest

from conftest import ROOT, Both, run_cli

SCHEMAS = ROOT / "docs" / "schemas"


def validator(name: str) -> jsonschema.Draft202012Validator:
    schema = json.loads((SCHEMAS / f"{name}.schema.json").read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def errors(name: str, doc) -> list[str]:
    return [e.message for e in validator(name).iter_errors(doc)]


@pytest.mark.parametrize("campaign", ["hover", "beam_riding", "unseen"])
def test_real_outputs_validate(campaign, request):
    both: Both = request.getfixturevalue(campaign)
    assert errors("coefficients", both.cli_json("coefficients.json")) == []
    assert errors("report", both.cli_json("report.json")) == []
    assert errors("coefficients", both.py.coefficients) == []
    assert errors("report", both.py.report) == []


def test_shipped_coefficient_files_validate():
    for path in [ROOT / "fixtures" / "paper_eq19.json"]:
        assert errors("coefficients", json.loads(path.read_text())) == [], path


def test_broken_documents_do_not_validate(hover: Both):
    good = hover.cli_json("coefficients.json")
    for breaks in [
        lambda d: d.update(format="fitcoupling-coefficients/2"),
        lambda d: d["plane"]["c_m_s"]["params"].update(b_z=1.0),      # unknown parameter
        lambda d: d["plane"]["c_m_s"]["params"].update(sigma_s=-0.01),  # a width must be positive
        lambda d: d["craft"].pop("mass_kg"),
        lambda d: d.update(extra={}),
        lambda d: d["plane"]["c_m_s"].pop("params"),
    ]:
        bad = copy.deepcopy(good)
        breaks(bad)
        assert errors("coefficients", bad), bad
    report = hover.cli_json("report.json")
    for breaks in [
        lambda d: d.pop("headline"),
        lambda d: d["headline"].update(verdict="stable"),
        lambda d: d["ingest"].update(pulses_kept=-1),
        lambda d: d["stability"].pop("delta"),
        lambda d: d["uncertainty"].update(p_beam_riding=1.5),
        lambda d: d["fits"][0]["stats"].update(model="quadratic"),
    ]:
        bad = copy.deepcopy(report)
        breaks(bad)
        assert errors("report", bad)


def test_joint_section_validates(tmp_path, hover: Both):
    """The joint estimator (the default) adds report.json's `joint` (one
    flight of hover_a); `--estimator per-field` leaves it out."""
    assert hover.cli_json("report.json")["joint"]["estimator"] == "joint"
    flat = tmp_path / "per-field"
    run_cli(str(hover.tracks), "--out-dir", str(flat), "--quiet", "--no-figures", "--estimator", "per-field")
    assert "joint" not in json.loads((flat / "report.json").read_text())
    shutil.copytree(ROOT / "fixtures" / "hover_a_flight1", tmp_path / "c")
    out = tmp_path / "out"
    run_cli(str(tmp_path / "c" / "tracks.csv"), "--out-dir", str(out), "--quiet", "--estimator", "joint")
    report = json.loads((out / "report.json").read_text())
    assert report["joint"]["estimator"] == "joint"
    assert errors("report", report) == []
    for breaks in [
        lambda d: d["joint"].update(cov_source="guessed"),
        lambda d: d["joint"].update(tilt_rad=[0.0]),
        lambda d: d["joint"]["prior"].update(kind="uniform"),
        lambda d: d["joint"].pop("correlations"),
    ]:
        bad = copy.deepcopy(report)
        breaks(bad)
        assert errors("report", bad), bad
