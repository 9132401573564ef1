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
# # A stability certificate for the five-craft chain of Eq. (47)
#
# The exact analysis says the five-craft chain (1000 kg each, 10 m apart, r = 6800 km)
# is stable under the PD law of Eq. (28) for every kd > 0 once kp > 13 n^2 (Eq. 38).
# A *certificate* is evidence that someone else can check without re-running our
# analysis: a Lyapunov matrix P with `V(x) = x^T P x > 0` and
# `V' <= -2 sigma V` along `x' = (A + B K) x`, stored as JSON and re-checked by
# `Certificate.verify()` with numpy alone (no solver is trusted).
#
# Here: issue one just above the critical gain, see it refused just below, save it,
# reload and verify it, watch a forged copy fail, and compare the certified decay rate
# with the spectral abscissa. It writes two new files (the certificate and the figure)
# in the current directory. Open `certificate_five_craft.ipynb` in Jupyter or VS Code;
# this `.py` is its jupytext pair and the source of truth (README, "Notebooks").

# %%
import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import scipy.linalg

import momex_opt as mx

orbit = mx.Orbit(radius=6800e3)
n = orbit.n
n2 = n * n
# the formation of problems/eq47_five_craft.toml: z = 20, 10, 0, -10, -20 m, y = 10 m
five = mx.chain_equilibrium([1000.0] * 5, [10.0] * 4, orbit, y=10.0)
kc = mx.critical_gain(five)
print(f"critical gain {kc / n2:.6f} n^2; Eq. (38): {mx.paper_gain_bound(5, n) / n2:.6f} n^2")

# %% [markdown]
# ## Just above and just below the critical gain
#
# Uniform gains split the 20-state model into five 4 x 4 blocks, one per eigenvalue
# of the exchange coupling, so `certify` solves five small Lyapunov equations
# (the modal route) and then verifies the assembled certificate. It certifies the
# largest decay rate it can, close to `-spectral abscissa`.

# %%
kp_good, kp_bad, kd = 13.5 * n2, 12.9 * n2, n
cert = mx.certify(five, kp_good, kd, name="eq47_five_craft")
print(cert.summary())

# %%
try:
    mx.certify(five, kp_bad, kd)
except mx.NotCertifiable as e:
    refused = e
    print("12.9 n^2 refused:", e)
    print("the failed attempt:", e.result.status, "success =", e.result.success)

# %% [markdown]
# The dense LMI route (cvxpy + Clarabel on the full 20-state model) must agree: it
# finds the same rate at 13.5 n^2 and nothing at 12.9 n^2.

# %%
cert_lmi = mx.certify(five, kp_good, kd, method="lmi", solver="CLARABEL")
print(f"LMI (Clarabel): {cert_lmi.decay_rate / n:.6f} n, modal: {cert.decay_rate / n:.6f} n")
lmi_bad = mx.certify(five, kp_bad, kd, method="lmi", solver="CLARABEL", check=False)
print("LMI at 12.9 n^2:", lmi_bad.status, "-", lmi_bad.message)

# %% [markdown]
# ## Save, reload, verify
#
# `save` writes JSON to a *new* file (it never overwrites), so pick an unused name.

# %%
path = Path("five_craft_13.5n2.cert.json")
k = 1
while path.exists():
    path = Path(f"five_craft_13.5n2-{k}.cert.json")
    k += 1
cert.save(path)
loaded = mx.Certificate.load(path)
print(f"{path}: {path.stat().st_size / 1024:.1f} KiB; verify() ->", loaded.verify())
print("margins:", {key: f"{loaded.margins[key]:.3g}" for key in
                   ("min_eig_P", "cond_P", "max_eig_residual", "tol_residual", "eig_error_bound")})

# %% [markdown]
# ## A forged copy
#
# Edit the file to claim the same P also certifies the weaker gain 12.9 n^2 (gains and
# gain matrix changed consistently, so only the Lyapunov inequality can catch it); and
# a second copy that quietly changes one satellite's mass (caught by the model hash).

# %%
data = json.loads(path.read_text())
data["gains"]["kp"] = [kp_bad] * 5
data["K"][0][0] = data["K"][1][1] = -kp_bad
forged = mx.Certificate.from_dict(data)
try:
    forged.verify()
except mx.CertificateError as e:
    forged_error = e
    print("forged gain:", e)

data = json.loads(path.read_text())
data["modal"]["masses"][2] = 900.0
try:
    mx.Certificate.from_dict(data).verify()
except mx.CertificateError as e:
    print("forged mass:", e)

# %% [markdown]
# ## Certified decay rate against the spectral abscissa
#
# The certificate guarantees `|x(t)|_P <= e^{-sigma t} |x(0)|_P`; no quadratic
# certificate can promise more than the slowest mode allows, `sigma < -max Re(eig)`.
# The abscissa below comes from dense eigenvalues of the 20 x 20 closed loop, a route
# independent of the certificate.

# %%
A_cl = mx.inplane_matrices(five, kp_good, kd)[0]
abscissa = mx.spectral_abscissa(A_cl)
print(f"certified sigma = {cert.decay_rate / n:.6f} n, -spectral abscissa = "
      f"{-abscissa / n:.6f} n, ratio {cert.decay_rate / -abscissa:.3f}")

kps = 13.0 + np.geomspace(1e-3, 7.0, 60)      # dense near the critical gain
rates = np.array([mx.certify(five, k * n2, kd).decay_rate for k in kps])
abscissas = np.array([mx.spectral_abscissa(mx.inplane_matrices(five, k * n2, kd)[0])
                      for k in kps])
kps_lmi = np.array([13.25, 14.0, 16.0, 18.0, 20.0])
rates_lmi = np.array([mx.certify(five, k * n2, kd, method="lmi", solver="CLARABEL").decay_rate
                      for k in kps_lmi])

# %% [markdown]
# What the guarantee means for a trajectory: the Eq. (46) start (satellite 1 moved 1 cm
# along-track, satellite 2 1 cm radially) under the linear closed loop, measured in the
# certificate's own norm `sqrt(V)`, stays under the certified envelope at 13.5 n^2;
# at 12.9 n^2 (no certificate) it grows.

# %%
x0 = np.zeros(20)
x0[1] = 0.01    # dy of satellite 1, m
x0[2] = 0.01    # dx of satellite 2, m
P = cert.dense_P()
orbits = np.linspace(0.0, 5.0, 201)
t = orbits * orbit.period
A_bad = mx.inplane_matrices(five, kp_bad, kd)[0]
E_good, E_bad = scipy.linalg.expm(A_cl * t[1]), scipy.linalg.expm(A_bad * t[1])
xs_good, xs_bad = [x0], [x0]
for _ in t[1:]:
    xs_good.append(E_good @ xs_good[-1])
    xs_bad.append(E_bad @ xs_bad[-1])
xs_good, xs_bad = np.array(xs_good), np.array(xs_bad)
v_ratio = np.sqrt(np.einsum("ti,ij,tj->t", xs_good, P, xs_good) / (x0 @ P @ x0))
envelope = np.exp(-cert.decay_rate * t)
print("max sqrt(V(t)/V(0)) / e^(-sigma t):", (v_ratio / envelope).max())

fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
ax[0].axvspan(12.5, 13.0, color="0.9", label="$K_p < 13\\,n^2$: refused")
ax[0].plot(kps, -abscissas / n, "k-", lw=2.5, alpha=0.35, label="-spectral abscissa (eigvals)")
ax[0].plot(kps, rates / n, "C0-", label="certified rate, modal route")
ax[0].plot(kps_lmi, rates_lmi / n, "C3o", ms=6, mfc="none", label="certified rate, LMI (Clarabel)")
ax[0].axvline(13.5, color="C2", ls=":", lw=1)
ax[0].plot([12.9], [0.0], "C3x", ms=8, label="12.9 $n^2$: no certificate")
ax[0].set_xlim(12.5, 20.0)
ax[0].set_ylim(bottom=-0.01)
ax[0].set_xlabel("$K_p$ ($n^2$), with $K_d$ = $n$")
ax[0].set_ylabel(r"decay rate $\sigma$ ($n$)")
ax[0].set_title("Certified decay rate vs gain")
ax[0].legend(loc="lower right", fontsize=8)
ax[1].semilogy(orbits, v_ratio, "C0-", label=r"$\sqrt{V(t)/V(0)}$, 13.5 $n^2$")
ax[1].semilogy(orbits, envelope, "C0--", label=r"certified bound $e^{-\sigma t}$")
ax[1].semilogy(orbits, np.linalg.norm(xs_bad, axis=1) / np.linalg.norm(x0), "C3-",
               label="$|x(t)|/|x(0)|$, 12.9 $n^2$ (refused)")
ax[1].set_xlabel("time (orbits)")
ax[1].set_ylabel("norm relative to the start")
ax[1].set_title("Eq. (46) start, linear closed loop")
ax[1].legend(fontsize=8)
fig.tight_layout()
figure_path = Path("certificate_five_craft.png")
k = 1
while figure_path.exists():              # a new file, never over an earlier one
    figure_path = Path(f"certificate_five_craft-{k}.png")
    k += 1
fig.savefig(figure_path, dpi=110)
print("figure:", figure_path.resolve())
plt.show()
