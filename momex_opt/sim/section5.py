"""Reproduction of the paper's Sec. V (Figs. 4-10) and the J2 gain search (issue item 6).

Cases (all on the 6800 km orbit, Sec. V):

* Eq. (45): m = (1000, 100) kg, y* = 10 m, z* = (10, -100) m, perturbed by Eq. (46);
  in-plane PD law Eq. (28) with K_p = 4.01 n^2 (Fig. 4, no J2), 3.99 n^2 (Fig. 5,
  no J2), 4.01 n^2 (Fig. 6, J2) and 8 n^2 (Fig. 7, J2); 30 orbits.
* Eq. (47): five 1000 kg craft at z* = (20, 10, 0, -10, -20) m, y* = 10 m, satellites 1
  and 2 perturbed as in Eq. (46); K_p = 13.01 n^2 (Fig. 8) and 12.99 n^2 (Fig. 9), J2.
* Fig. 10: the Eq. (45) pair, the Eq. (39) law switched on after one orbit with
  z_1f = 20 m (z_2f = -200 m by Eq. 9), K_D = 0.5, J2 on, compared with Eq. (41)/(43).
  The paper does not state the in-plane gain of this run; we use K_p = 8 n^2 (the
  Fig. 7 gain), well above the bound so the in-plane motion stays small.

The paper gives neither the inclination nor how the reference orbit is started; the
defaults of :func:`~momex_opt.sim.simulate` are used (45 deg, ``"j2_mean"``) and the
gain search reports other choices.
"""

import json
import math
import os

import numpy as np

from ..formation import chain_equilibrium
from ..orbit import Orbit
from ..reconfiguration import reconfiguration_response
from .controllers import PDController, ReconfigurationController
from .simulate import DEFAULT_INCLINATION, simulate

#: Reference orbit radius of Sec. V, m.
RADIUS = 6800e3


def eq45_case(orbit=None):
    """Equilibrium of Eq. (45) and the perturbation of Eq. (46), shape (2, 6)."""
    orbit = orbit or Orbit(radius=RADIUS)
    eq = chain_equilibrium([1000.0, 100.0], [110.0], orbit, y=10.0)
    pert = np.zeros((2, 6))
    pert[0, 1] = 0.01   # dy1(0) = 0.01 m
    pert[0, 2] = 0.01   # dz1(0) = 0.01 m
    pert[1, 0] = 0.01   # dx2(0) = 0.01 m
    return eq, pert


def eq47_case(orbit=None):
    """Five-craft equilibrium of Eq. (47) and its perturbation, shape (5, 6)."""
    orbit = orbit or Orbit(radius=RADIUS)
    eq = chain_equilibrium([1000.0] * 5, [10.0] * 4, orbit, y=10.0)
    pert = np.zeros((5, 6))
    pert[0, 1] = 0.01
    pert[0, 2] = 0.01
    pert[1, 0] = 0.01
    return eq, pert


def growth_ratio(result):
    """Largest in-plane deviation over the last quarter of a run divided by that
    over the second quarter (> 1 when the motion grows)."""
    o = result.t / result.t[-1]
    dev = np.abs(result.deviation[:, :, :2]).max(axis=(1, 2))
    a = dev[(o >= 0.25) & (o < 0.5)].max(initial=0.0)
    b = dev[o >= 0.75].max(initial=0.0)
    if a == 0.0:
        return math.inf if b > 0.0 else 1.0
    return float(b / a)


def is_unstable(result, ratio=2.0):
    """Growth criterion of the gain search.

    Unstable if the run did not complete, if the in-plane deviation over the last
    quarter exceeds ``ratio`` times that of the second quarter, or if any satellite's
    in-plane deviation exceeded half the smallest link length (the formation broke up
    or flipped, Fig. 5). Out-of-plane growth alone (the J2 resonance of a badly
    started reference) does not count: the gain acts on the in-plane motion.
    """
    if not result.success:
        return True
    dmax = np.abs(result.deviation[:, :, :2]).max()
    sep = result.equilibrium.separations.min() if result.equilibrium.nlinks else np.inf
    return bool(growth_ratio(result) > ratio or dmax > 0.5 * sep)


def _figures_of_merit(res):
    s = res.summary()
    eq = res.equilibrium
    z = res.hill[:, :, 2]
    mirror = -eq.positions[:, 2]
    s["growth_ratio"] = growth_ratio(res)
    s["unstable_by_growth_criterion"] = is_unstable(res)
    # closest approach to the mirrored equilibrium z* -> -z* (Fig. 5)
    s["min_distance_to_mirrored_z_m"] = float(np.abs(z - mirror).max(axis=1).min())
    s["max_abs_z_deviation_over_nominal_separation"] = float(
        np.abs(res.deviation[:, :, 2]).max() / eq.separations.max()) if eq.nlinks else 0.0
    # chain tilt from the z axis (Fig. 8: "within 0.3 deg")
    top, bot = int(np.argmax(eq.positions[:, 2])), int(np.argmin(eq.positions[:, 2]))
    r = res.hill[:, top, :3] - res.hill[:, bot, :3]
    tilt = np.degrees(np.arctan2(np.linalg.norm(r[:, :2], axis=1), r[:, 2]))
    s["max_tilt_deg"] = float(np.max(tilt))
    return s


def run_case(name, quick=False, **overrides):
    """Simulate one Sec. V case by name ("fig4" ... "fig10"); returns the result."""
    orbits = 30
    if quick:
        orbits = 8
    kw = dict(rtol=1e-9 if quick else 1e-10, samples_per_orbit=100)
    if name in ("fig4", "fig5", "fig6", "fig7"):
        eq, pert = eq45_case()
        kp = {"fig4": 4.01, "fig5": 3.99, "fig6": 4.01, "fig7": 8.0}[name]
        j2 = name in ("fig6", "fig7")
        ctrl = PDController(kp * eq.n**2)
    elif name in ("fig8", "fig9"):
        eq, pert = eq47_case()
        kp = 13.01 if name == "fig8" else 12.99
        j2 = True
        ctrl = PDController(kp * eq.n**2)
    elif name == "fig10":
        eq, pert = eq45_case()
        kp, j2 = 8.0, True
        orbits = 5
        ctrl = [PDController(kp * eq.n**2),
                ReconfigurationController(z_final=20.0, damping=0.5, t_switch=eq.orbit.period)]
    else:
        raise ValueError(f"unknown case {name!r}")
    kw.update(dict(orbits=orbits, controller=ctrl, j2=j2, perturbation=pert))
    kw.update(overrides)
    res = simulate(eq, **kw)
    res.settings["kp_over_n2"] = kp
    res.settings["case"] = name
    return res


def fig10_analytic(res, z1_final=20.0, damping=0.5):
    """Eq. (41)/(43) curves on the result's times, shape (ntimes, 2), and the switch time."""
    eq = res.equilibrium
    t_sw = eq.orbit.period
    z = np.tile(eq.positions[:, 2], (res.t.size, 1))
    after = res.t >= t_sw
    z1, z2 = reconfiguration_response(res.t[after] - t_sw, eq.positions[0, 2], z1_final,
                                      eq.masses[0], eq.masses[1], eq.n, damping)
    z[after, 0], z[after, 1] = z1, z2
    return z, t_sw


# ---------------------------------------------------------------------- plots
def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _inplane(ax, res):
    for i in range(res.equilibrium.nsats):
        ax.plot(res.hill[:, i, 1], res.hill[:, i, 0], lw=0.8, label=f"m{i + 1}")
    ax.set_xlabel("y, along-track (m)")
    ax.set_ylabel("x, radial (m)")
    ax.legend(fontsize=7)


def _zplot(ax, res, idx, style="-", deviation=False):
    for i in idx:
        z = res.hill[:, i, 2] - (res.equilibrium.positions[i, 2] if deviation else 0.0)
        ax.plot(res.orbits, z, style, lw=1.2, label=f"z{i + 1}" + (" - z*" if deviation else ""))
    ax.set_xlabel("time (orbits)")
    ax.set_ylabel("z - z*, out-of-plane deviation (m)" if deviation
                  else "z, out-of-plane (m)")
    ax.legend(fontsize=7)


def plot_case(res, path):
    """Write the figure of one case (same panels as the paper) to ``path`` (PNG)."""
    plt = _plt()
    name = res.settings["case"]
    kp = res.settings["kp_over_n2"]
    j2 = "with J2" if res.settings["j2"] else "no J2"
    if name == "fig4":
        fig, ax = plt.subplots(2, 2, figsize=(10, 7))
        _inplane(ax[0, 0], res)
        ax[0, 0].set_title("a) in-plane motion")
        ax[0, 1].plot(res.orbits, res.thrust[:, 0, 0], label="u_x")
        ax[0, 1].plot(res.orbits, res.thrust[:, 0, 1], label="u_y")
        ax[0, 1].set_xlabel("time (orbits)")
        ax[0, 1].set_ylabel("control acceleration on m1 (m/s^2)")
        ax[0, 1].set_title("b) control effort on m1")
        ax[0, 1].legend(fontsize=7)
        _zplot(ax[1, 0], res, [0])
        ax[1, 0].set_title("c) out-of-plane motion of m1")
        _zplot(ax[1, 1], res, [1])
        ax[1, 1].set_title("d) out-of-plane motion of m2")
    elif name == "fig10":
        fig, ax = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
        za, _ = fig10_analytic(res)
        for i in range(2):
            ax[i].plot(res.orbits, res.hill[:, i, 2], "-", label=f"z{i + 1} simulation")
            ax[i].plot(res.orbits, za[:, i], "--", label=f"z{i + 1} Eq. ({41 + 2 * i})")
            ax[i].set_ylabel("z (m)")
            ax[i].legend(fontsize=7)
        ax[1].set_xlabel("time (orbits)")
        ax[0].set_title("Fig. 10 reconfiguration, K_D = 0.5, J2")
    else:
        fig, ax = plt.subplots(1, 2, figsize=(11, 4.5))
        _inplane(ax[0], res)
        ax[0].set_title("a) in-plane motion")
        style = "-." if name in ("fig8", "fig9") else "-"
        _zplot(ax[1], res, range(res.equilibrium.nsats), style,
               deviation=name in ("fig6", "fig7", "fig8"))
        ax[1].set_title("b) out-of-plane motion")
    fig.suptitle(f"{name}: Kp = {kp} n^2, {j2}, {res.t[-1] / res.equilibrium.orbit.period:.0f} "
                 f"orbits, i = {math.degrees(res.settings['inclination']):.0f} deg")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


CASES = ("fig4", "fig5", "fig6", "fig7", "fig8", "fig9", "fig10")


def inclination_study(inclinations_deg=(0.0, 45.0, 90.0), starts=("circular", "j2_mean"),
                      cases=("fig6", "fig7"), quick=False):
    """How the J2 runs depend on the unstated inclination and reference start.

    Parameters
    ----------
    inclinations_deg : sequence of float
        Inclinations of the reference orbit, degrees.
    starts : sequence of str
        Reference starts (see :func:`~momex_opt.sim.frames.reference_initial_state`).
    cases : sequence of str
        Cases of :data:`CASES` to rerun.
    quick : bool
        Shorter runs.

    Returns
    -------
    list of dict
        One row per (case, start, inclination): max in-plane and out-of-plane deviation
        per satellite, growth ratio, and the growth criterion's verdict.
    """
    rows = []
    for name in cases:
        for start in starts:
            for inc in inclinations_deg:
                res = run_case(name, quick=quick, inclination=math.radians(inc),
                               reference_start=start, samples_per_orbit=50)
                s = res.summary()
                rows.append({"case": name, "kp_over_n2": res.settings["kp_over_n2"],
                             "reference_start": start, "inclination_deg": inc,
                             "status": s["status"],
                             "max_inplane_deviation_m": s["max_inplane_deviation_m"],
                             "max_outofplane_deviation_m": s["max_outofplane_deviation_m"],
                             "growth_ratio": growth_ratio(res),
                             "unstable_by_growth_criterion": is_unstable(res)})
    return rows


def reproduce_section5(outdir, quick=False, cases=CASES, study_inclination=False,
                       gain_study=False):
    """Regenerate Figs. 4-10 as PNG and return a JSON-ready summary.

    Parameters
    ----------
    outdir : str or path
        Directory for ``fig4.png`` ... ``fig10.png`` and ``section5_summary.json``.
    quick : bool
        Shorter runs (8 orbits, rtol 1e-9) for smoke tests.
    cases : sequence of str
        Subset of :data:`CASES`.
    study_inclination : bool
        Also run :func:`inclination_study` (Figs. 6-7 at 0, 45, 90 deg for two
        reference starts, 12 more runs) and add it as ``"inclination_study"``.
    gain_study : bool
        Also run :func:`j2_gain_study` for the default ``"j2_mean"`` start (about 5 min
        on one core) and add it as ``"j2_gain_study"``.

    Returns
    -------
    dict
        ``{case: figures of merit}`` (see :meth:`SimulationResult.summary`) plus, for
        fig10, the maximum simulation-vs-analytic z difference per satellite after the
        switch (the paper quotes 0.06 m and 0.15 m).
    """
    os.makedirs(outdir, exist_ok=True)
    out = {"settings": {"radius_m": RADIUS, "inclination_deg": math.degrees(DEFAULT_INCLINATION),
                        "reference_start": "j2_mean", "quick": bool(quick)}}
    for name in cases:
        res = run_case(name, quick=quick)
        fom = _figures_of_merit(res)
        fom["kp_over_n2"] = res.settings["kp_over_n2"]
        fom["j2"] = res.settings["j2"]
        if name == "fig10":
            za, t_sw = fig10_analytic(res)
            after = res.t >= t_sw
            fom["max_sim_vs_analytic_m"] = [
                float(v) for v in np.abs(res.hill[after, :, 2] - za[after]).max(axis=0)]
            fom["final_z_target_m"] = [20.0, float(-20.0 * res.equilibrium.masses[0]
                                                   / res.equilibrium.masses[1])]
        path = os.path.join(outdir, f"{name}.png")
        plot_case(res, path)
        fom["figure"] = os.path.basename(path)  # relative to the results folder
        out[name] = fom
    if study_inclination:
        out["inclination_study"] = inclination_study(quick=quick)
    if gain_study:
        out["j2_gain_study"] = j2_gain_study(starts=("j2_mean",))
    with open(os.path.join(outdir, "section5_summary.json"), "w") as fh:
        json.dump(out, fh, indent=2)
    return out


# ------------------------------------------------------------ gain search
def nonlinear_critical_gain(equilibrium, perturbation, lo, hi, j2=True,
                            inclination=DEFAULT_INCLINATION, reference_start="j2_mean",
                            orbits=20, iterations=6, ratio=2.0, rtol=1e-9):
    """Critical K_p of the nonlinear simulation by bisection (issue item 6).

    Each trial runs the PD law Eq. (28) (kd = 0) for ``orbits`` orbits and applies
    :func:`is_unstable` (growth of the in-plane deviation by more than ``ratio`` from
    the second to the last quarter of the run, or break-up). ``lo`` must test
    unstable and ``hi`` stable (in units of n^2); otherwise the bracket is reported
    as not found.

    Returns
    -------
    dict
        ``kp_crit_over_n2`` (midpoint of the final bracket), ``bracket``, ``trials``
        (kp/n^2 -> unstable?), ``found``.
    """
    n2 = equilibrium.n**2
    trials = {}

    def unstable(k):
        r = simulate(equilibrium, orbits=orbits, controller=PDController(k * n2), j2=j2,
                     perturbation=perturbation, inclination=inclination,
                     reference_start=reference_start, rtol=rtol, samples_per_orbit=50)
        u = is_unstable(r, ratio)
        trials[float(k)] = u
        return u

    if not unstable(lo) or unstable(hi):
        return {"found": False, "bracket": [lo, hi], "trials": trials,
                "kp_crit_over_n2": None}
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        if unstable(mid):
            lo = mid
        else:
            hi = mid
    return {"found": True, "bracket": [lo, hi], "kp_crit_over_n2": 0.5 * (lo + hi),
            "trials": trials}


def j2_gain_study(inclinations_deg=(0.0, 45.0, 90.0), starts=("circular", "j2_circular",
                                                               "j2_mean"),
                  orbits=20, iterations=6, brackets=None, cases=("eq45", "eq47")):
    """Critical gains with J2 of the Eq. (45) and Eq. (47) cases (issue item 6).

    For every case, reference start and inclination, :func:`nonlinear_critical_gain`
    bisects K_p / n^2 in ``brackets[case]`` (default (3.9, 4.3) and (12.8, 13.6)); a
    J2-free run of each case checks the criterion against the linear bound (4 and 13,
    Eq. 32 and 38). Also reports whether the paper's 4.01 n^2 and 13.01 n^2 J2 runs
    (Figs. 6 and 8) pass the criterion.

    Returns
    -------
    list of dict
        One row per (case, j2, start, inclination).
    """
    brackets = brackets or {"eq45": (3.9, 4.3), "eq47": (12.8, 13.6)}
    paper = {"eq45": 4.01, "eq47": 13.01}
    rows = []
    for case, make in (("eq45", eq45_case), ("eq47", eq47_case)):
        if case not in cases:
            continue
        eq, pert = make()
        lo, hi = brackets[case]
        combos = [(False, "j2_mean", 45.0)] + [(True, s, i) for s in starts
                                                for i in inclinations_deg]
        for j2, start, inc in combos:
            res = nonlinear_critical_gain(eq, pert, lo, hi, j2=j2, inclination=math.radians(inc),
                                          reference_start=start, orbits=orbits,
                                          iterations=iterations)
            kc = res["kp_crit_over_n2"]
            row = {"case": case, "j2": j2, "reference_start": start, "inclination_deg": inc,
                   "orbits": orbits, "criterion": "growth ratio > 2 (last vs second quarter) "
                   "or any deviation > half the smallest link",
                   "found": res["found"], "kp_crit_over_n2": kc, "bracket": res["bracket"],
                   "paper_gain_over_n2": paper[case],
                   "paper_gain_stable_here": (None if kc is None else
                                              bool(paper[case] > res["bracket"][1]) if
                                              paper[case] > res["bracket"][1] or
                                              paper[case] < res["bracket"][0] else None),
                   "trials": {str(k): v for k, v in sorted(res["trials"].items())}}
            rows.append(row)
    return rows
