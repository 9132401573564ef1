"""MPC against the paper's PD law, flown in the nonlinear J2 simulation (issue 10 item 4).

:func:`compare_mpc_pd` flies each given case (an equilibrium, its perturbation and
the paper's PD gains in units of n^2) under the paper's PD law (Eq. 28, continuous, no
rate term) at each gain and under :class:`~momex_opt.mpc.MPCController` with a
quadratic cost, an L1 (propellant) cost and a deadband, all at the same thrust
bound (the Euclidean norm of each satellite's thrust). The settings are those of
``notebooks/mpc_closed_loop.py`` and the table in ``docs/mpc.md``: dt = 60 s,
H = 20, 3e-5 m/s^2, 1 m deadband, 10 orbits with J2, z held by thrust.

The figures of merit are recomputed from each run's arrays: delta-v per orbit summed
over the satellites (``SimulationResult.delta_v.sum() / orbits``), the peak in-plane
and out-of-plane deviations from the nominal positions (m), and for the MPC the
log's fallbacks and solve times.
"""

from dataclasses import dataclass, field

import numpy as np

from .._validate import real_scalar, shown
from ..exceptions import InputError
from ..formation import Equilibrium
from ..sim import DEFAULT_INCLINATION, PDController, simulate
from .controller import MPCController

#: The MPC variants compared: label -> keyword arguments of :class:`MPCController`
#: (``deadband`` filled in by :func:`compare_mpc_pd`).
MPC_VARIANTS = (("MPC quadratic", {}), ("MPC L1", {"cost": "l1"}),
                ("MPC deadband", {"deadband": None}))


@dataclass(frozen=True, eq=False)
class MPCComparison:
    """Result of :func:`compare_mpc_pd`.

    Attributes
    ----------
    rows : list of dict
        One per (case, law): ``case``, ``law``, ``kind`` (``"pd"``/``"mpc"``),
        ``kp_n2`` (PD) or ``cost``/``deadband_m`` (MPC), ``delta_v_per_orbit_m_s``,
        ``peak_inplane_m``, ``peak_z_m``, ``max_thrust_m_s2``, ``success``,
        ``status``, and for the MPC ``steps``, ``fallbacks``,
        ``solve_time_median_s``, ``solve_time_p99_s``.
    results : dict
        ``{(case, law): SimulationResult}``, the runs themselves.
    settings : dict
        Orbits, dt (s), horizon, thrust bound (m/s^2), deadband (m), J2, inclination
        (rad), and whether this is a quick (shortened) run and what that skips.
    """

    rows: list
    results: dict = field(repr=False)
    settings: dict

    def to_dict(self):
        """JSON-ready: settings (``quick``, ``skipped``) and the rows."""
        return {**self.settings, "rows": [dict(r) for r in self.rows]}

    def plot(self):
        """Bars of delta-v per orbit and peak in-plane deviation, one column per case.

        Returns
        -------
        matplotlib.figure.Figure
        """
        import matplotlib.pyplot as plt

        cases = list(dict.fromkeys(r["case"] for r in self.rows))
        fig, ax = plt.subplots(2, len(cases), figsize=(5.5 * len(cases), 7), squeeze=False)
        metrics = (("delta_v_per_orbit_m_s", 1e3, "$\\Delta v$ per orbit, all satellites (mm/s)"),
                   ("peak_inplane_m", 1.0, "peak in-plane deviation (m)"))
        for j, case in enumerate(cases):
            rows = [r for r in self.rows if r["case"] == case]
            labels = [r["law"].replace(" n^2", " $n^2$") for r in rows]
            colors = ["tab:gray" if r["kind"] == "pd" else "tab:blue" for r in rows]
            for i, (key, scale, label) in enumerate(metrics):
                a = ax[i, j]
                vals = np.array([r[key] * scale for r in rows])
                bars = a.bar(range(len(rows)), vals, color=colors)
                a.bar_label(bars, labels=[f"{v:.3g}" for v in vals], fontsize=7)
                a.set_ylim(0, 1.15 * vals.max())
                a.set_ylabel(label)
                a.set_xticks(range(len(rows)))
                a.set_xticklabels(labels, rotation=25, ha="right", fontsize=8)
                a.grid(True, axis="y", alpha=0.3)
            ax[0, j].set_title(f"{case}: {self.settings['orbits']:g} orbit(s), "
                               f"{'J2' if self.settings['j2'] else 'no J2'}, |u| <= "
                               f"{self.settings['thrust_max_m_s2']:g} m/s$^2$")
        if self.settings.get("quick"):
            fig.suptitle("quick run: " + self.settings["skipped"], fontsize=8)
        fig.tight_layout()
        return fig


def _peaks(res):
    dev = res.deviation
    return float(np.abs(dev[:, :, :2]).max()), float(np.abs(dev[:, :, 2]).max())


def _orbits(orbits):
    """``orbits`` as a finite float > 0 (an int too large for a float: this InputError)."""
    try:
        ok = isinstance(orbits, (int, float)) and not isinstance(orbits, bool)
        ok = ok and bool(real_scalar("orbits", orbits, positive=True))
    except InputError:
        ok = False
    if not ok:
        raise InputError(f"orbits = {shown(orbits)!r}: must be a finite number > 0",
                         field="orbits")
    return float(orbits)


def _case(name, case):
    """``(equilibrium, perturbation, gains_n2)`` with the gains as finite floats."""
    if not (isinstance(case, (tuple, list)) and len(case) == 3
            and isinstance(case[0], Equilibrium)):
        raise InputError(f"cases[{name!r}]: must be (Equilibrium, perturbation, gains_n2)",
                         field=f"cases[{name!r}]")
    eq, pert, gains = case
    where = f"cases[{name!r}][2]"          # the PD gains, units of n^2
    if not (isinstance(gains, (tuple, list)) or (isinstance(gains, np.ndarray)
                                                  and gains.ndim == 1)):
        raise InputError(f"{where} = {shown(gains)!r}: must be a sequence of PD gains "
                         f"(units of n^2)", field=where)
    gains = tuple(real_scalar(f"{where}[{k}]", g, nonnegative=True)
                  for k, g in enumerate(gains))
    return eq, pert, gains


def compare_mpc_pd(cases, orbits=10.0, dt=60.0, horizon=20, thrust_max=3e-5, deadband=1.0,
                   j2=True, inclination=DEFAULT_INCLINATION, quick=False, progress=None):
    """Fly the paper's PD law and three MPC variants on each case, same thrust bound.

    Parameters
    ----------
    cases : dict
        ``{name: (equilibrium, perturbation, pd_gains_n2)}``: the formation, its
        initial Hill offsets (shape (N, 6), m and m/s, Eq. 46) and the PD gains to
        fly, in units of n^2 (e.g. ``(4.01, 8.0)`` for Eq. (45)).
    orbits : float
        Duration of every run, orbital periods (> 0).
    dt : float
        MPC sample period, s (the run's control period; the PD is continuous).
    horizon : int
        MPC horizon, steps.
    thrust_max : float
        Bound on the Euclidean norm of each satellite's thrust, m/s^2, for every law
        (the MPC's constraint and the simulator's saturation).
    deadband : float
        Half-width of the deadband variant's box, m.
    j2 : bool
    inclination : float
        Inclination of the reference orbit, rad.
    quick : bool
        Marks a shortened run in :attr:`MPCComparison.settings` (``quick``,
        ``skipped``); the caller chooses the shorter ``orbits``.
    progress : callable, optional
        Called with one line of text per run.

    Returns
    -------
    MPCComparison

    Raises
    ------
    InputError
        A case that is not ``(Equilibrium, perturbation, gains)``, or bad settings
        (from :class:`MPCController` and :func:`~momex_opt.sim.simulate`, before they
        run).
    """
    orbits = _orbits(orbits)
    if not isinstance(cases, dict) or not cases:
        raise InputError("cases: give a dict {name: (equilibrium, perturbation, gains_n2)}",
                         field="cases")
    deadband = real_scalar("deadband", deadband, positive=True)   # the MPCController rule
    # every case checked before the first run (a bad last case must not cost the others)
    cases = {name: _case(name, case) for name, case in cases.items()}
    say = progress or (lambda *_: None)
    rows, results = [], {}
    for name, (eq, pert, gains) in cases.items():
        n2 = eq.n**2
        laws = [(f"PD {g:g} n^2", "pd", PDController(g * n2), {}, {"kp_n2": float(g)})
                for g in gains]
        for label, kw in MPC_VARIANTS:
            kw = {k: (deadband if k == "deadband" else v) for k, v in kw.items()}
            if "deadband" in kw:
                label = f"{label} {deadband:g} m"
            ctrl = MPCController(eq, dt, horizon=horizon, thrust_max=thrust_max,
                                 thrust_norm="euclidean", **kw)
            laws.append((label, "mpc", ctrl, {"control_period": dt},
                         {"cost": kw.get("cost", "quadratic"),
                          "deadband_m": kw.get("deadband")}))
        for label, kind, ctrl, run_kw, extra in laws:
            res = simulate(eq, orbits=orbits, controller=ctrl, perturbation=pert, j2=j2,
                           inclination=inclination, max_thrust=thrust_max, **run_kw)
            inplane, z = _peaks(res)
            flown = res.t[-1] / eq.orbit.period       # == orbits unless the run stopped
            row = {"case": name, "law": label, "kind": kind, **extra,
                   "delta_v_per_orbit_m_s": float(res.delta_v.sum()) / orbits,
                   "peak_inplane_m": inplane, "peak_z_m": z,
                   "max_thrust_m_s2": float(np.linalg.norm(res.thrust, axis=2).max()),
                   "success": bool(res.success), "status": res.status.value,
                   "orbits_flown": float(flown)}
            if kind == "mpc":
                log = res.controller_logs["mpc"].summary()
                row.update(steps=log["steps"], fallbacks=log["fallbacks"],
                           solve_time_median_s=log["solve_time_median_s"],
                           solve_time_p99_s=log["solve_time_p99_s"])
            rows.append(row)
            results[name, label] = res
            say(f"  {name} {label}: {1e3 * row['delta_v_per_orbit_m_s']:.3g} mm/s per orbit, "
                f"peak in-plane {inplane:.3g} m" + ("" if res.success else f" ({res.status.value})"))
    settings = {"orbits": float(orbits), "dt_s": float(dt), "horizon": int(horizon),
                "thrust_max_m_s2": float(thrust_max), "thrust_norm": "euclidean",
                "deadband_m": float(deadband), "j2": bool(j2),
                "inclination_rad": float(inclination), "pd": "continuous (Eq. 28, no rate term)",
                "z_control": "thrust (alpha_control=False)", "quick": bool(quick),
                "skipped": (f"the 10-orbit runs of docs/mpc.md: every law flown {orbits:g} "
                            f"orbit(s) only, so the start-up transient weighs more and the "
                            f"numbers are not that table's") if quick else None}
    return MPCComparison(rows=rows, results=results, settings=settings)
