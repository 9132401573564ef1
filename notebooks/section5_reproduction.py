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
# # Reproducing Sec. V: the two-craft formation of Eq. (45) in the nonlinear simulator
#
# Two satellites (1000 kg and 100 kg) on a 6800 km orbit sit on the orbit-normal axis
# at z* = 10 m and -100 m, y* = 10 m, pushed apart by a momentum-exchange force
# alpha = m1 n^2 z1* (Eq. 10). The in-plane motion is unstable and is held by the
# thruster law of Eq. (28); the linear analysis says K_p > 4 n^2 (Eq. 32).
# We check this with the nonlinear model of Eq. (44), then add J2 and run the
# reconfiguration of Fig. 10.

# %%
import matplotlib.pyplot as plt
import numpy as np

from momex_opt import Orbit, chain_equilibrium, critical_gain, reconfiguration_response
from momex_opt.sim import PDController, ReconfigurationController, simulate

orbit = Orbit(radius=6800e3)
n = orbit.n
eq = chain_equilibrium([1000.0, 100.0], [110.0], orbit, y=10.0)
print("positions (m):\n", eq.positions)
print("alpha (N):", eq.alpha, " critical gain / n^2:", critical_gain(eq) / n**2)

# Eq. (46): initial perturbation, Hill-frame offsets per satellite
pert = np.zeros((2, 6))
pert[0, 1] = pert[0, 2] = 0.01
pert[1, 0] = 0.01

# %% [markdown]
# ## Either side of the gain bound, no J2 (Figs. 4 and 5)

# %%
runs = {kp: simulate(eq, orbits=30, controller=PDController(kp * n**2), j2=False,
                     perturbation=pert) for kp in (4.01, 3.99)}
fig, ax = plt.subplots(1, 2, figsize=(10, 4))
for kp, r in runs.items():
    ax[0].plot(r.orbits, np.abs(r.deviation[:, :, :2]).max(axis=(1, 2)),
               label=f"$K_p$ = {kp} $n^2$")
    ax[1].plot(r.orbits, r.hill[:, 0, 2], label=f"$z_1$, $K_p$ = {kp} $n^2$")
ax[0].set_yscale("log")
ax[0].set_xlabel("time (orbits)")
ax[0].set_ylabel("max in-plane deviation (m)")
ax[1].set_xlabel("time (orbits)")
ax[1].set_ylabel("$z_1$, out-of-plane (m)")     # absolute: it flips from 10 m to -10 m
ax[0].legend()
ax[1].legend()
fig.tight_layout()
plt.show()
for kp, r in runs.items():
    print(kp, r.status.value, "max |dz1| =", np.abs(r.deviation[:, 0, 2]).max(),
          " final z =", r.hill[-1, :, 2])

# %% [markdown]
# At 4.01 n^2 the motion stays bounded and z1 oscillates with the 0.01 m amplitude of
# its initial offset; at 3.99 n^2 the pair tumbles to the mirrored equilibrium
# (z1 = -10 m, z2 = 100 m), as the paper reports.
#
# ## Reconfiguration with J2 (Fig. 10)
# After one orbit the Eq. (39) law moves z1 to 20 m with K_D = 0.5.

# %%
T = orbit.period
r = simulate(eq, orbits=5, j2=True, perturbation=pert,
             controller=[PDController(8 * n**2),
                         ReconfigurationController(z_final=20.0, damping=0.5, t_switch=T)])
after = r.t >= T
z1a, z2a = reconfiguration_response(r.t[after] - T, 10.0, 20.0, 1000.0, 100.0, n, 0.5)
fig, ax = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
for i, za in enumerate((z1a, z2a)):
    ax[i].plot(r.orbits, r.hill[:, i, 2], label="simulation")
    ax[i].plot(r.orbits[after], za, "--", label=f"Eq. ({41 + 2 * i})")
    ax[i].set_ylabel(f"$z_{i + 1}$, out-of-plane (m)")
    ax[i].legend()
ax[1].set_xlabel("time (orbits)")
fig.tight_layout()
plt.show()
diff = [np.abs(r.hill[after, 0, 2] - z1a).max(), np.abs(r.hill[after, 1, 2] - z2a).max()]
print("max simulation - analytic (m):", diff, " (paper: 0.06 and 0.15)")
print("delta-v per satellite (m/s):", r.delta_v)
