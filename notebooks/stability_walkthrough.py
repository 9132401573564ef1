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
# # Equilibria and exact stability of momentum-exchange chains
#
# A walk through Secs. II-III of the paper with the public API: build the Eq. (45)
# pair and the Eq. (47) five-craft chain, find their exact stable gains, and see where
# the paper's bound Eq. (38) holds and where it does not. Open
# `stability_walkthrough.ipynb` in Jupyter or VS Code; this `.py` is its jupytext pair
# and the source of truth (README, "Notebooks").

# %%
import numpy as np

import momex_opt as mx

orbit = mx.Orbit(radius=6800e3)
n2 = orbit.n**2
pair = mx.chain_equilibrium_from_positions([1000.0, 100.0], [10.0, -100.0], orbit, y=10.0)
print(f"alpha_12 = {pair.alpha[0]:.4f} N  (paper: 0.013 N)")

# %% [markdown]
# The critical gain comes from the largest eigenvalue of the exchange coupling G;
# for any pair that eigenvalue is n^2, so Eq. (32), Kp > 4 n^2, is exact.

# %%
print("pair:", mx.critical_gain(pair) / n2, "n^2")
five = mx.chain_equilibrium([1000.0] * 5, [10.0] * 4, orbit, y=10.0)
print("five-craft:", mx.critical_gain(five) / n2, "n^2; Eq. (38):",
      mx.paper_gain_bound(5, orbit.n) / n2, "n^2")

# %% [markdown]
# With no derivative gain the Lyapunov-stable set is not an interval: a window of
# width n^2/16 lies just below the top eigenvalue. Check it against the eigenvalues of
# the full 20-state model.

# %%
for lo, hi in mx.stable_gains(five):
    print(f"stable for Kp in ({lo / n2:.4f}, {hi / n2:.4f}) n^2")
for kp in (9.95, 10.05, 12.99, 13.01):
    A, _ = mx.inplane_matrices(five, kp * n2)
    print(f"Kp = {kp:5.2f} n^2: max Re(eig) = {np.linalg.eigvals(A / orbit.n).real.max():+.2e} n")

# %% [markdown]
# Unequal spacing: three equal masses 10 m and 30 m apart need more than Eq. (37)'s
# 6 n^2.

# %%
three = mx.chain_equilibrium([1000.0] * 3, [10.0, 30.0], orbit)
kc = mx.critical_gain(three)
print(f"critical gain {kc / n2:.4f} n^2 > 6 n^2")
A, _ = mx.inplane_matrices(three, 6.01 * n2, kd=0.1 * orbit.n)
print("at 6.01 n^2 with damping: max Re(eig) =", np.linalg.eigvals(A).real.max() / orbit.n, "n")

# %% [markdown]
# The exact stable-gain sets of unequal spacings against the paper's bound, and the
# Eq. (47) chain drawn as the paper's Fig. 3 (dot area: mass; arrows: the exchange
# force on each satellite, with a key in newtons).

# %%
import matplotlib.pyplot as plt

from momex_opt import plots

fig = plots.plot_stable_gain_sets(orbit, ratios=np.geomspace(0.3, 3.0, 31))
fig2 = plots.plot_formation(five, title="Eq. (47) chain")
plt.show()
