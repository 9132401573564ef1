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
# # Closed-loop MPC against the paper's PD law (issue 10)
#
# The two-craft case of Eq. (45)-(46) and the five-craft case of Eq. (47), flown for
# 10 orbits in the nonlinear simulation with J2 (Eq. 44). The paper's PD law (Eq. 28,
# continuous, no rate term) at 4.01 n^2 and 8 n^2 (13.01 n^2 for five craft) against
# `MPCController` (dt = 60 s, horizon 20) with a quadratic cost, an L1 (propellant)
# cost and a 1 m deadband, all at the same thrust bound (Euclidean, 3e-5 m/s^2). The
# MPC holds z with thrust too (its default weights); `alpha_control=True` (z by the
# exchange forces, free of propellant) is left out here: on the five-craft chain
# OSQP does not reach its tolerance at most steps with it (docs/mpc.md).

# %%
import os

import numpy as np

import momex_opt as mx
from momex_opt.section5 import eq45_case, eq47_case

DT, T = 60.0, 3e-5                  # s, m/s^2 (Euclidean bound, every law)
ORBITS = float(os.environ.get("MOMEX_MPC_NOTEBOOK_ORBITS", 10))   # the tests fly 1


def fly(eq, pert, controller, **kw):
    res = mx.simulate(eq, orbits=ORBITS, controller=controller, perturbation=pert, j2=True,
                      max_thrust=T, **kw)
    assert res.success, res.message
    return {"dv_per_orbit_m_s": float(res.delta_v.sum()) / ORBITS,
            "peak_inplane_m": float(np.abs(res.deviation[:, :, :2]).max()),
            "peak_z_m": float(np.abs(res.deviation[:, :, 2]).max()),
            "fallbacks": int(sum(res.controller_logs["mpc"].fallback))
            if "mpc" in res.controller_logs else 0}


def mpc(eq, **kw):
    return mx.MPCController(eq, DT, horizon=20, thrust_max=T, thrust_norm="euclidean", **kw)


table = {}
for case, pd_gains in (("eq45", (4.01, 8.0)), ("eq47", (13.01,))):
    eq, pert = eq45_case() if case == "eq45" else eq47_case()
    n2 = eq.n**2
    for g in pd_gains:
        table[case, f"PD {g} n^2"] = fly(eq, pert, mx.PDController(g * n2))
    for name, kw in (("MPC quadratic", {}), ("MPC L1", {"cost": "l1"}),
                     ("MPC deadband 1 m", {"deadband": 1.0})):
        table[case, name] = fly(eq, pert, mpc(eq, **kw), control_period=DT)

# %%
print(f"{'case':5s} {'law':18s} {'dv/orbit (mm/s)':>16s} {'peak x,y (m)':>13s} "
      f"{'peak z (m)':>11s} {'fallbacks':>9s}")
for (case, law), r in table.items():
    print(f"{case:5s} {law:18s} {1e3 * r['dv_per_orbit_m_s']:16.3f} "
          f"{r['peak_inplane_m']:13.4f} {r['peak_z_m']:11.4f} {r['fallbacks']:9d}")
