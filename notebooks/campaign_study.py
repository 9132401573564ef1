# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # How often does the PD law hold the Eq. (45) pair within 1 m? (issue 12)
#
# A Monte Carlo campaign: the two-craft pair of Eq. (45) under J2, with dispersed
# initial errors, masses, link length, inclination and a constant exchange-force bias,
# flown under the paper's PD law (Eq. 28, kd = 0) at a sweep of gains. The study itself
# (`problems/campaigns/eq45_pd_study.toml`, 30 orbits, 60 runs per gain, and its MPC
# twin) was run with `momex campaign`; its results are in `docs/campaigns.md`. Here the
# same spec is flown shorter (`MOMEX_CAMPAIGN_NOTEBOOK_ORBITS`, default 2 orbits, and
# `MOMEX_CAMPAIGN_NOTEBOOK_RUNS`, default 6 runs per gain), serially, to show the API
# and the plots; set `MOMEX_CAMPAIGN_DIR` to a finished campaign folder to read that
# one instead.

# %%
import os
from pathlib import Path

import numpy as np

import momex_opt as mx
from momex_opt.campaign import TIMING_COLUMNS, Campaign, CampaignResult

ROOT = Path(mx.__file__).resolve().parents[1]
ORBITS = float(os.environ.get("MOMEX_CAMPAIGN_NOTEBOOK_ORBITS", 2))
RUNS = int(os.environ.get("MOMEX_CAMPAIGN_NOTEBOOK_RUNS", 6))
FOLDER = os.environ.get("MOMEX_CAMPAIGN_DIR")

study = Campaign.from_toml(ROOT / "problems" / "campaigns" / "eq45_pd_study.toml")
print(study)
print(study.dispersions)

# %% [markdown]
# The same spec as Python objects, shortened. Every run draws its inputs from its own
# stream, `SeedSequence(seed).spawn(runs)[sample]`, and every gain of the sweep flies
# the same draws, so the gains are compared on the same formations.

# %%
if FOLDER:
    result = CampaignResult(FOLDER)
    campaign = None
else:
    campaign = Campaign(problem=study.problem, runs=RUNS, seed=study.seed, orbits=ORBITS,
                        j2=True, controller=study.controller, dispersions=study.dispersions,
                        sweep=study.sweep, tolerance=study.tolerance, isp=study.isp,
                        block_size=RUNS, name="campaign_notebook")
    result = campaign.run("campaign-notebook", workers=1)
print(result)
df = result.to_pandas()
df[["run", "sweep_kp_n2", "status", "max_inplane_dev_m", "delta_v_total_m_s"]].head(8)

# %% [markdown]
# P(max in-plane deviation <= 1 m) per gain, with the Wilson 95 % interval (a handful
# of short runs gives wide intervals; the 30-orbit study's are in docs/campaigns.md).

# %%
tol = result.spec["spec"]["tolerance"]
for e in result.summary():
    p, lo, hi = e["p_within_tolerance"]
    dev = e["max_inplane_dev_m"]
    print(f"kp = {e['kp_n2']:5.2f} n^2: P = {p:.2f} [{lo:.2f}, {hi:.2f}] over {e['runs']} runs; "
          f"max in-plane deviation median {dev['median']:.3f} m, p95 {dev['p95']:.3f} m")

# %%
fig = result.plot_ecdf("max_inplane_dev_m", threshold=tol)
fig.axes[0].set_xscale("log")
fig

# %%
result.plot_scatter("max_inplane_dev_m", point=0)

# %% [markdown]
# Any run can be recomputed alone from the spec and its index, and gives its row
# again, bit for bit (all columns but the wall-clock timings).

# %%
if campaign is not None:
    k = len(df) // 2
    alone = campaign.run_one(k)
    same = all(alone[c] == df.loc[k, c] or (isinstance(alone[c], float) and np.isnan(alone[c])
                                            and np.isnan(df.loc[k, c]))
               for c in alone if c not in TIMING_COLUMNS)
    print(f"run {k} recomputed alone equals its row: {same}")
    assert same
