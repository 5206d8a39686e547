# %% [markdown]
# # A campaign from Python: run, plot c_m_s against r_s, compare with lmfit
#
# The cells of a notebook (`# %%`, as Jupyter, VS Code and jupytext read
# them), also a plain script:
#
# ```sh
# pip install ./python matplotlib lmfit
# python examples/notebook.py [TRACKS] [--out FIGURE.png]
# ```
#
# It runs the main job on the shipped hover fixture, plots the per-pulse
# c_m_s against r_s with the fitted Eq. 18 model, and fits the same table
# with lmfit (plain weighted least squares on the `_err` columns, pulses
# independent, at the measured θ and r) to compare the slopes with
# fitcoupling's (the joint estimator: the four plane fields together, latent
# regressors, the frame, scatter τ: see docs/fitting.md). lmfit's fit takes
# θ and r as exact (on average that attenuates the slopes) and the pulses as
# independent, so its values and error bars are not fitcoupling's. All
# values are SI (c_m in N·s/J, r in m, θ in rad).

# %%
import argparse
import sys
from pathlib import Path

import numpy as np

import fitcoupling

ROOT = Path(__file__).resolve().parents[1]
parser = argparse.ArgumentParser(description=__doc__)
parser.add_argument("tracks", nargs="?", default=ROOT / "fixtures" / "hover_a" / "tracks.csv")
parser.add_argument("--out", default="c_m_s_vs_r_s.png", help="the figure (PNG)")
args = parser.parse_args([a for a in sys.argv[1:] if not a.startswith("-f=")])  # Jupyter passes -f=…

# %% The main job: ingest, fits, stability, headline (nothing is written).
campaign = fitcoupling.run(args.tracks)
print(campaign)
print("headline:", campaign.headline["verdict"], "P =", campaign.headline["probability"])
pulses = campaign.pulses
units = campaign.pulse_units
print(f"{pulses.height} pulses; c_m_s in {units['c_m_s']}, r_s in {units['r_s_m']}")

# %% The fitted Eq. 18 field of c_m_s, with its 1σ errors.
field = campaign.coefficients["plane"]["c_m_s"]
for name, value in field["params"].items():
    err = (field.get("stderr") or {}).get(name)
    print(f"  {name:12s} = {value!s:>24}" + ("" if err is None else f" ± {err:.3g}"))

# %% lmfit on the same table: Eq. 18 with its three Lorentz widths, weights 1/c_m_s_err.
import lmfit  # noqa: E402


def eq18(theta, r_s, r_k, b_theta, b_s, b_k, sigma_theta, sigma_s, sigma_k):
    return (b_theta * theta + b_s * r_s + b_k * r_k) / (
        (1 + (theta / sigma_theta) ** 2) * (1 + (r_s / sigma_s) ** 2) * (1 + (r_k / sigma_k) ** 2)
    )


theta, r_s, r_k = (pulses[c].to_numpy() for c in ("theta_rad", "r_s_m", "r_k_m"))
c_m_s, err = pulses["c_m_s"].to_numpy(), pulses["c_m_s_err"].to_numpy()
model = lmfit.Model(eq18, independent_vars=["theta", "r_s", "r_k"])
start = {k: (v if v is not None else 1.0) for k, v in field["params"].items()}
params = model.make_params(**start)
for w in ("sigma_theta", "sigma_s", "sigma_k"):
    params[w].set(min=1e-6)
result = model.fit(c_m_s, params, theta=theta, r_s=r_s, r_k=r_k, weights=1 / err)
print(result.fit_report(show_correl=False))
print("b_s:   fitcoupling {:.4e} ± {:.2e}   lmfit {:.4e} ± {:.2e}".format(
    field["params"]["b_s"], field["stderr"]["b_s"], result.params["b_s"].value, result.params["b_s"].stderr or np.nan))
print("b_θ:   fitcoupling {:.4e} ± {:.2e}   lmfit {:.4e} ± {:.2e}".format(
    field["params"]["b_theta"], field["stderr"]["b_theta"], result.params["b_theta"].value,
    result.params["b_theta"].stderr or np.nan))

# %% c_m_s against r_s, with the fitted model through the median θ and r_k = 0.
import matplotlib  # noqa: E402

if "ipykernel" not in sys.modules:
    matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

grid = np.linspace(r_s.min(), r_s.max(), 300)
theta0 = float(np.median(theta))
fig, ax = plt.subplots(figsize=(7, 4.5))
ax.errorbar(r_s * 1e3, c_m_s, yerr=err, fmt=".", ms=3, alpha=0.4, label="pulses (±1σ)")
ax.plot(grid * 1e3, fitcoupling.plane_model(field, theta0, grid, 0.0), "C3",
        label=f"fitcoupling Eq. 18 at θ = {theta0:.3g} rad, r_k = 0")
ax.plot(grid * 1e3, result.eval(theta=theta0, r_s=grid, r_k=0.0), "k--", lw=1, label="lmfit, same table")
ax.set_xlabel("r_s (mm)")
ax.set_ylabel(f"c_m_s ({units['c_m_s']})")
ax.set_title(f"{Path(args.tracks).parent.name}: {campaign.headline['verdict']}")
ax.legend(fontsize=8)
fig.tight_layout()
fig.savefig(args.out, dpi=120)
print("wrote", args.out)
