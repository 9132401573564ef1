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
# # Minimum-propellant reconfiguration (issue 9)
#
# The paper's Sec. V reconfiguration moves the Eq. (45) pair from (10, -100) m to
# (20, -200) m along the orbit normal with the Eq. (39) law. Here the same manoeuvre is
# optimized: the exchange force is free (0 <= alpha, it costs no propellant), thrusters
# cost propellant, and the formation must arrive at rest at the target after one orbit
# with the target's forces, so that it stays. `solve_reconfiguration` solves it by
# sequential convex programming on the exact model (beams along the actual line of
# sight), and every number it reports is recomputed by integrating the returned
# controls with scipy.

# %%
import os

import matplotlib.pyplot as plt
import numpy as np

import momex_opt as mx
from momex_opt.ocp import ReconfigurationProblem, solve_reconfiguration

K = int(os.environ.get("MOMEX_OCP_NOTEBOOK_INTERVALS", 200))     # the tests use 40
orbit = mx.Orbit(6800e3)
n = orbit.n
start = mx.chain_equilibrium_from_positions([1000.0, 100.0], [10.0, -100.0], orbit)
target = mx.chain_equilibrium_from_positions([1000.0, 100.0], [20.0, -200.0], orbit)
print(start.alpha, target.alpha)          # N: m1 n^2 z1, Eq. (10)

# %% [markdown]
# ## Unperturbed: the exchange force does it all
#
# The centre of mass cannot move under internal forces, and nothing disturbs the
# in-plane motion, so the separation can be changed by modulating alpha alone: the
# optimum spends no propellant.

# %%
quiet = ReconfigurationProblem(start, target, orbit.period, intervals=K, min_distance=5.0)
sol0 = solve_reconfiguration(quiet)
print(sol0)

# %% [markdown]
# ## A 1 m radial offset at the start
#
# Now the unstable in-plane motion must be removed by thrust. The optimum is compared
# with the paper's way: the Eq. (39) law (K_D = 0.5) on the exchange force plus the PD
# thruster law at 4.01 n^2 and 8 n^2, flown for the same orbit in the simulator without
# J2 (the optimizer's model has none either).

# %%
dev = np.zeros((2, 6))
dev[0, 0] = 1.0
offset = ReconfigurationProblem(start, target, orbit.period, intervals=K, min_distance=5.0,
                                initial_deviation=dev)
sol1 = solve_reconfiguration(offset)
print(sol1)

paper = {}
for k in (4.01, 8.0):
    res = mx.simulate(start, t_span=orbit.period, j2=False, reference_start="circular",
                      perturbation=dev,
                      controller=[mx.PDController(k * n ** 2, target=target.positions),
                                  mx.ReconfigurationController(z_final=20.0, damping=0.5)])
    err = float(np.abs(res.hill[-1, :, :3] - target.positions).max())
    prop = float((start.masses * res.delta_v).sum())            # kg m/s
    paper[k] = {"propellant_kg_m_s": prop, "terminal_error_m": err}
    print(f"Eq. (39) + PD {k} n^2: {prop:.4g} kg m/s, terminal error {err:.3g} m; "
          f"ratio to the optimum {prop / sol1.objective:.3g}")

# %% [markdown]
# The PD runs end off the target (the Eq. (39) response has not settled after one
# orbit) while the optimum ends exactly there, at rest; and the PD spends more. The
# optimum's propellant uses per-axis thrusters (``thrust_norm="axis"``), the
# simulator's delta-v integrates the Euclidean norm: the comparison favours PD slightly.

# %%
fig, ax = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
tk = sol1.t / orbit.period
for i in range(2):
    ax[0].plot(tk, sol1.hill[:, i, 2], label=f"satellite {i + 1}")
ax[0].set_ylabel("$z$, out-of-plane (m)")
ax[0].legend()
ax[1].step(tk[:-1], sol1.alpha[:, 0] * 1e3, where="post")
ax[1].set_ylabel(r"$\alpha_{12}$ (mN)")
for i in range(2):
    ax[2].step(tk[:-1], np.abs(sol1.thrust[:, i, :]).sum(axis=1) * 1e6, where="post",
               label=f"satellite {i + 1}")
ax[2].set_ylabel(r"$|a|_1$ ($\mu$m/s$^2$)")
ax[2].set_xlabel("time (orbits)")
ax[2].legend()
fig.tight_layout()
plt.show()

# %% [markdown]
# ## Five craft: re-spacing the Eq. (47) chain from 10 m to 20 m

# %%
five0 = mx.chain_equilibrium_from_positions([1000.0] * 5, [20.0, 10.0, 0.0, -10.0, -20.0],
                                            orbit)
five1 = mx.chain_equilibrium_from_positions([1000.0] * 5, [40.0, 20.0, 0.0, -20.0, -40.0],
                                            orbit)
sol5 = solve_reconfiguration(ReconfigurationProblem(five0, five1, orbit.period,
                                                    intervals=max(K // 4, 20),
                                                    min_distance=5.0))
print(sol5)

# %% [markdown]
# ## Reshaping a Fig. 2 multi-pair formation, collision and beam bounds active
#
# Three independent z-axis pairs spread along-track (`problems/reconfiguration/
# reconf_fig2_pairs.toml`) are moved to other heights and half the along-track spacing.
# The file's `min_distance` and `beam_clearance` sit just below the target's own
# distances, so both bind. Between nodes they are bounded, not sampled: the margin grows
# as the interval squared, which is why the file uses 120 intervals (~1 min here).
# Set `MOMEX_OCP_NOTEBOOK_FIG2=0` to skip this cell (the tests do; the same solve is in
# `tests/test_ocp_problems.py`).

# %%
from momex_opt.problems import default_problems_dir, load_reconfiguration

fig2_file = load_reconfiguration(default_problems_dir() / "reconfiguration" /
                                 "reconf_fig2_pairs.toml")
sol_fig2 = None
if os.environ.get("MOMEX_OCP_NOTEBOOK_FIG2", "1") != "0":
    sol_fig2 = solve_reconfiguration(fig2_file.problem)
    print(sol_fig2.headline())
    print("closest pair", sol_fig2.extra["min_pair_distance_m"], "m, bound",
          fig2_file.problem.min_distance, "m; closest beam",
          sol_fig2.extra["min_beam_distance_m"], "m, bound", fig2_file.problem.beam_clearance)
    sol_fig2.plot("trajectory", plane="yz")
    plt.show()

# %% [markdown]
# ## Flying the optimum in the nonlinear simulation with J2
#
# The in-plane motion is unstable, so an optimum flown open loop drifts (and J2, which
# the optimizer's model leaves out, pushes it further); `replay` flies it as
# feedforward plus a PD tracking law (default kp = 8 n^2) and reports the terminal
# error and the propellant the tracking added.

# %%
open_loop = mx.replay(sol1, j2=True, tracking="none")
tracked = mx.replay(sol1, j2=True)
print(open_loop)
print(tracked)
