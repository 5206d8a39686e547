"""Bad input raises FitcouplingError naming the file (and the row or field);
the model evaluators equal independent numpy implementations of Eqs. 18
and 21 and of the axial model."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import polars as pl
import pytest

import fitcoupling
from fitcoupling import FitcouplingError
from conftest import ROOT


@pytest.fixture
def campaign_copy(tmp_path: Path) -> Path:
    """A one-flight campaign in a fresh folder (its sidecars beside it)."""
    d = tmp_path / "flight1"
    shutil.copytree(ROOT / "fixtures" / "hover_a_flight1", d)
    return d


def test_missing_tracks_names_the_file(tmp_path: Path):
    missing = tmp_path / "nowhere" / "tracks.csv"
    with pytest.raises(FitcouplingError, match=str(missing)):
        fitcoupling.run(missing)


def test_bad_row_names_the_file_and_the_row(campaign_copy: Path):
    tracks = campaign_copy / "tracks.csv"
    lines = tracks.read_text().splitlines()
    header = lines[0].split(",")
    row = lines[5].split(",")  # the 5th data row
    row[header.index("t_s")] = "not-a-number"
    lines[5] = ",".join(row)
    tracks.write_text("\n".join(lines) + "\n")
    with pytest.raises(FitcouplingError) as e:
        fitcoupling.run(tracks)
    msg = str(e.value)
    assert str(tracks) in msg and "row 5" in msg and "t_s" in msg and "not-a-number" in msg, msg


def test_missing_sidecar_names_it(campaign_copy: Path):
    (campaign_copy / "craft.json").unlink()
    with pytest.raises(FitcouplingError) as e:
        fitcoupling.run(campaign_copy / "tracks.csv")
    assert str(campaign_copy / "tracks.csv") in str(e.value) and "craft.json" in str(e.value), str(e.value)


def test_bad_sidecar_names_the_file_and_field(campaign_copy: Path):
    craft = campaign_copy / "craft.json"
    craft.write_text(craft.read_text().replace('"mass_kg"', '"mass_g"', 1))
    with pytest.raises(FitcouplingError) as e:
        fitcoupling.run(campaign_copy / "tracks.csv")
    assert str(craft) in str(e.value) and "mass" in str(e.value), str(e.value)


def test_bad_options_are_named(campaign_copy: Path):
    tracks = campaign_copy / "tracks.csv"
    with pytest.raises(FitcouplingError, match="format"):
        fitcoupling.run(tracks, format="excel")
    with pytest.raises(FitcouplingError, match="rep_rate"):
        fitcoupling.run(tracks, rep_rate=10.0)
    with pytest.raises(FitcouplingError, match="beam"):
        fitcoupling.run(tracks, beam_point_m=(0, 0, 0), beam_direction=(0, 0, 0))
    with pytest.raises(TypeError):
        fitcoupling.run(tracks, mc_sample=10)  # a misspelt keyword


def test_fit_names_the_missing_column():
    df = pl.DataFrame({"theta_rad": [0.0, 0.1, 0.2], "r_s_m": [0.0, 0.01, 0.02]})
    with pytest.raises(FitcouplingError, match="r_k_m|c_m_s"):
        fitcoupling.fit(df, "plane")


def test_stability_names_what_is_missing(tmp_path: Path):
    with pytest.raises(FitcouplingError, match="laser"):
        fitcoupling.stability({"format": "fitcoupling-coefficients/1",
                               "craft": {"mass_kg": 0.07, "inertia_transverse_kg_m2": 1e-4}})
    bad = tmp_path / "c.json"
    bad.write_text('{"format": "fitcoupling-coefficients/9"}')
    with pytest.raises(FitcouplingError, match=str(bad)):
        fitcoupling.stability(bad)


def test_bad_model_params_are_named():
    with pytest.raises(FitcouplingError, match="b_thetaa"):
        fitcoupling.plane_model({"b_thetaa": 1.0}, 0.0, 0.0, 0.0)
    with pytest.raises(FitcouplingError, match="sigma_s"):
        fitcoupling.plane_model({"b_theta": 1.0, "sigma_s": -1.0}, 0.0, 0.0, 0.0)


# Independent implementations of the paper's fields, in numpy.

def lorentz(x, sigma):
    return np.ones_like(x) if sigma is None else 1.0 + (x / sigma) ** 2


def eq18(p, theta, r_s, r_k):
    """Eq. 18: (b_θ θ + b_s r_s + b_k r_k) / Π(1 + (x/σ_x)²)."""
    num = p["b_theta"] * theta + p["b_s"] * r_s + p["b_k"] * r_k
    return num / (lorentz(theta, p["sigma_theta"]) * lorentz(r_s, p["sigma_s"]) * lorentz(r_k, p["sigma_k"]))


def eq21(p, tx, rx, ty, ry):
    num = p["b_theta_x"] * tx + p["b_x"] * rx + p["b_theta_y"] * ty + p["b_y"] * ry
    den = lorentz(tx, p["sigma_theta_x"]) * lorentz(rx, p["sigma_x"]) * lorentz(ty, p["sigma_theta_y"]) * lorentz(ry, p["sigma_y"])
    return num / den


def test_plane_model_equals_eq18():
    rng = np.random.default_rng(18)
    theta = rng.uniform(-0.3, 0.3, 500)
    r_s = rng.uniform(-0.05, 0.05, 500)
    r_k = rng.uniform(-0.05, 0.05, 500)
    for sigma_k in [0.02, None]:
        # The paper's c_m_s scale (Eq. 19): b_θ ≈ −2 N/(MW·deg), b_s ≈ −0.4 N/(MW·mm), in SI.
        p = {"b_theta": -1.146e-4, "b_s": -4.0e-4, "b_k": 3.0e-5,
             "sigma_theta": 0.2, "sigma_s": 0.015, "sigma_k": sigma_k}
        got = fitcoupling.plane_model(p, theta, r_s, r_k)
        want = eq18(p, theta, r_s, r_k)
        np.testing.assert_allclose(got, want, rtol=1e-14, atol=0)
        # A field of coefficients.json (with "params") works the same; so do scalars and broadcasting.
        assert fitcoupling.plane_model({"params": p}, theta, r_s, r_k).tolist() == got.tolist()
        grid = fitcoupling.plane_model(p, theta[:5, None], r_s[None, :7], 0.0)
        assert grid.shape == (5, 7)
        np.testing.assert_allclose(grid, eq18(p, theta[:5, None], r_s[None, :7], 0.0), rtol=1e-14)
    # Undamped (all σ None) it is the linear Eq. 17; on the axes it is odd.
    lin = {"b_theta": 2.0, "b_s": 3.0, "b_k": 5.0, "sigma_theta": None, "sigma_s": None, "sigma_k": None}
    assert fitcoupling.plane_model(lin, 0.1, 0.2, 0.3) == pytest.approx(2 * 0.1 + 3 * 0.2 + 5 * 0.3, rel=1e-15)
    p = {"b_theta": 0.0, "b_s": 1.0, "b_k": 0.0, "sigma_theta": None, "sigma_s": 0.01, "sigma_k": None}
    # At r_s = σ_s the Lorentz factor halves the linear value.
    assert fitcoupling.plane_model(p, 0.0, 0.01, 0.0) == pytest.approx(0.01 / 2, rel=1e-15)


def test_plane_model_of_the_fitted_field_explains_the_data(hover):
    f = hover.py.coefficients["plane"]["c_m_s"]
    df = hover.py.pulses
    model = fitcoupling.plane_model(f, df["theta_rad"].to_numpy(), df["r_s_m"].to_numpy(), df["r_k_m"].to_numpy())
    np.testing.assert_allclose(model, eq18(f["params"], df["theta_rad"].to_numpy(), df["r_s_m"].to_numpy(),
                                           df["r_k_m"].to_numpy()), rtol=1e-13)
    # The fitted field explains the data: the residual spread is below the data's.
    resid = df["c_m_s"].to_numpy() - model
    assert np.std(resid) < 0.8 * np.std(df["c_m_s"].to_numpy())


def test_xy_and_axial_models_equal_their_formulas():
    rng = np.random.default_rng(21)
    tx, ty = rng.uniform(-0.2, 0.2, (2, 300))
    rx, ry = rng.uniform(-0.04, 0.04, (2, 300))
    p = {"b_theta_x": 1e-4, "b_x": -3e-4, "b_theta_y": -2e-5, "b_y": 5e-4,
         "sigma_theta_x": 0.25, "sigma_x": None, "sigma_theta_y": 0.1, "sigma_y": 0.02}
    np.testing.assert_allclose(fitcoupling.xy_model(p, tx, rx, ty, ry), eq21(p, tx, rx, ty, ry), rtol=1e-14)
    a = {"c0": 2.496e-4, "sigma_theta": 0.35, "sigma_r": 0.03}
    theta, r = rng.uniform(0, 0.3, (2, 100))
    want = a["c0"] / ((1 + (theta / 0.35) ** 2) * (1 + (r / 0.03) ** 2))
    np.testing.assert_allclose(fitcoupling.axial_model(a, theta, r), want, rtol=1e-14)
    # The altitude factor: a Gaussian beam's on-axis fluence, 1/2 one Rayleigh range from the focus.
    az = {**a, "z_focus": 1.0, "sigma_z": 0.5}
    assert fitcoupling.axial_model(az, 0.0, 0.0, 1.5) == pytest.approx(a["c0"] / 2, rel=1e-15)
