"""The paper's Sec. V end to end: Figs. 4-10 and the J2 gain search.

This is a reproduction layer on top of the simulator (:mod:`momex_opt.sim`): it names
the paper's cases, runs them, measures them, and writes figures
(:func:`momex_opt.plots.plot_section5_case`) and JSON through
:mod:`momex_opt.results` (new files only, atomic).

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

from dataclasses import dataclass, field
import math
from pathlib import Path

import numpy as np

from ._validate import integer_value, real_scalar, shown
from .exceptions import InputError
from .formation import Equilibrium, chain_equilibrium
from .orbit import Orbit
from .reconfiguration import reconfiguration_response
from .progress import get_logger, progress
from .results import save_figure, write_json
from .sim import DEFAULT_INCLINATION, PDController, ReconfigurationController, simulate

log = get_logger("section5")

#: Reference orbit radius of Sec. V, m.
RADIUS = 6800e3
#: Most bisection steps of :func:`nonlinear_critical_gain`: each is a full simulation,
#: and 100 halvings shrink any bracket by 2^-100, far below the 2^-52 relative spacing
#: of doubles (the midpoint stops moving long before).
MAX_ITERATIONS = 100


def _inclinations(inclinations_deg):
    """The inclinations of a study, degrees, each finite and in [-180, 180] (the
    simulator's ``|inclination| <= pi``), checked before any run: a bad later one would
    otherwise fail after hours of the earlier ones."""
    try:
        items = list(inclinations_deg)
    except TypeError:
        raise InputError(f"inclinations_deg = {shown(inclinations_deg)!r}: must be a "
                         f"sequence of angles (degrees)", field="inclinations_deg") from None
    out = []
    for k, v in enumerate(items):
        inc = real_scalar(f"inclinations_deg[{k}]", v)
        if abs(inc) > 180.0:
            raise InputError(f"inclinations_deg[{k}] = {inc}: must be in [-180, 180] "
                             f"(degrees)", field=f"inclinations_deg[{k}]")
        out.append(inc)
    return out


def _iterations(iterations):
    """Bisection steps: an integer in 0..MAX_ITERATIONS."""
    steps = integer_value(iterations)
    if steps is None or not 0 <= steps <= MAX_ITERATIONS:
        raise InputError(f"iterations = {shown(iterations)!r}: must be an integer in "
                         f"0..{MAX_ITERATIONS} (bisection steps)", field="iterations")
    return steps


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


CASES = ("fig4", "fig5", "fig6", "fig7", "fig8", "fig9", "fig10")
#: A ``quick`` run of :func:`run_case`: orbits (Fig. 10 keeps its 5) and rtol.
QUICK_ORBITS, QUICK_RTOL = 8, 1e-9


@dataclass(frozen=True)
class Section5Case:
    """One Sec. V run as the paper describes it (see the module docstring).

    Attributes
    ----------
    name : str
        ``"fig4"`` ... ``"fig10"``.
    equilibrium : Equilibrium
    perturbation : ndarray, shape (N, 6)
        Eq. (46), Hill frame, m and m/s.
    kp_over_n2 : float
        In-plane PD gain K_p in units of n^2.
    j2 : bool
    orbits : float
        Duration, orbits (30, or 5 for Fig. 10).
    """

    name: str
    equilibrium: Equilibrium
    perturbation: np.ndarray
    kp_over_n2: float
    j2: bool
    orbits: float

    def controller(self):
        """The control laws of the case: PD (Eq. 28), plus Eq. (39) after one orbit in Fig. 10."""
        pd = PDController(self.kp_over_n2 * self.equilibrium.n**2)
        if self.name != "fig10":
            return pd
        return [pd, ReconfigurationController(z_final=20.0, damping=0.5,
                                              t_switch=self.equilibrium.orbit.period)]


def section5_case(name):
    """The :class:`Section5Case` called ``name`` (one of :data:`CASES`).

    Raises
    ------
    InputError
        An unknown name.
    """
    if name in ("fig4", "fig5", "fig6", "fig7"):
        eq, pert = eq45_case()
        kp = {"fig4": 4.01, "fig5": 3.99, "fig6": 4.01, "fig7": 8.0}[name]
        return Section5Case(name, eq, pert, kp, j2=name in ("fig6", "fig7"), orbits=30)
    if name in ("fig8", "fig9"):
        eq, pert = eq47_case()
        return Section5Case(name, eq, pert, 13.01 if name == "fig8" else 12.99, j2=True,
                            orbits=30)
    if name == "fig10":
        eq, pert = eq45_case()
        return Section5Case(name, eq, pert, 8.0, j2=True, orbits=5)
    raise InputError(f"case = {name!r}: must be one of {CASES}", field="case")


def run_case(name, quick=False, **overrides):
    """Simulate one Sec. V case by name ("fig4" ... "fig10").

    Parameters
    ----------
    name : str
        One of :data:`CASES`.
    quick : bool
        :data:`QUICK_ORBITS` (8) orbits at :data:`QUICK_RTOL` (1e-9) instead of 30 at
        1e-10 (smoke tests; Fig. 10 keeps 5).
    **overrides
        Keywords of :func:`~momex_opt.sim.simulate` replacing the case's own.

    Returns
    -------
    SimulationResult
    """
    case = section5_case(name)
    kw = dict(orbits=QUICK_ORBITS if quick and name != "fig10" else case.orbits,
              controller=case.controller(), j2=case.j2, perturbation=case.perturbation,
              rtol=QUICK_RTOL if quick else 1e-10, samples_per_orbit=100)
    kw.update(overrides)
    return simulate(case.equilibrium, **kw)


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
    inclinations_deg = _inclinations(inclinations_deg)
    rows = []
    combos = [(name, start, inc) for name in cases for start in starts
              for inc in inclinations_deg]
    for name, start, inc in progress(combos, desc="inclination study", unit="run"):
        res = run_case(name, quick=quick, inclination=math.radians(inc),
                       reference_start=start, samples_per_orbit=50)
        s = res.summary()
        rows.append({"case": name, "kp_over_n2": section5_case(name).kp_over_n2,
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
    from . import plots      # matplotlib only when figures are made
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    out = {"settings": {"radius_m": RADIUS, "inclination_deg": math.degrees(DEFAULT_INCLINATION),
                        "reference_start": "j2_mean", "quick": bool(quick)}}
    for name in progress(cases, desc="Sec. V", unit="case"):
        case = section5_case(name)
        log.debug("Sec. V %s: Kp = %g n^2, J2 %s", name, case.kp_over_n2, case.j2)
        res = run_case(name, quick=quick)
        fom = _figures_of_merit(res)
        fom["kp_over_n2"] = case.kp_over_n2
        fom["j2"] = case.j2
        za = None
        if name == "fig10":
            za, t_sw = fig10_analytic(res)
            after = res.t >= t_sw
            fom["max_sim_vs_analytic_m"] = [
                float(v) for v in np.abs(res.hill[after, :, 2] - za[after]).max(axis=0)]
            fom["final_z_target_m"] = [20.0, float(-20.0 * res.equilibrium.masses[0]
                                                   / res.equilibrium.masses[1])]
        save_figure(plots.plot_section5_case(case, res, za), outdir / f"{name}.png", dpi=110)
        fom["figure"] = f"{name}.png"   # relative to the results folder
        out[name] = fom
    if study_inclination:
        out["inclination_study"] = inclination_study(quick=quick)
    if gain_study:
        out["j2_gain_study"] = j2_gain_study(starts=("j2_mean",))
    write_json(outdir / "section5_summary.json", out)
    return out


# ------------------------------------------------------------ gain search
@dataclass(frozen=True)
class GainSearchResult:
    """Result of :func:`nonlinear_critical_gain`.

    Attributes
    ----------
    found : bool
        True when ``lo`` tested unstable and ``hi`` stable, so a bracket exists.
    bracket : tuple of float
        Final (unstable, stable) gains, units of n^2.
    kp_crit_over_n2 : float or None
        Midpoint of the final bracket (None when not found).
    trials : dict
        Gain tried (units of n^2) -> unstable by :func:`is_unstable`?
    """

    found: bool
    bracket: tuple
    kp_crit_over_n2: float = None
    trials: dict = field(default_factory=dict)

    def __str__(self):
        """The :meth:`summary` as indented JSON text."""
        from .results import summary_text
        return summary_text(self.summary())

    def __repr__(self):
        kp = "None" if self.kp_crit_over_n2 is None else f"{self.kp_crit_over_n2:.6g} n^2"
        return f"<GainSearchResult found={self.found} kp_crit={kp} trials={len(self.trials)}>"

    def summary(self):
        """JSON-ready dict of the search."""
        return {"found": self.found, "bracket": list(self.bracket),
                "kp_crit_over_n2": self.kp_crit_over_n2,
                "trials": {str(k): v for k, v in sorted(self.trials.items())}}


def nonlinear_critical_gain(equilibrium, perturbation, lo, hi, j2=True,
                            inclination=DEFAULT_INCLINATION, reference_start="j2_mean",
                            orbits=20, iterations=6, ratio=2.0, rtol=1e-9):
    """Critical K_p of the nonlinear simulation by bisection.

    Each trial runs the PD law Eq. (28) (kd = 0) for ``orbits`` orbits and applies
    :func:`is_unstable` (growth of the in-plane deviation by more than ``ratio`` from
    the second to the last quarter of the run, or break-up). ``lo`` must test
    unstable and ``hi`` stable (in units of n^2); otherwise the bracket is reported
    as not found.

    Parameters
    ----------
    equilibrium : Equilibrium
    perturbation : array_like, shape (N, 6)
        Initial Hill-frame offsets, m and m/s.
    lo, hi : float
        Bracket of K_p, units of n^2 (``lo < hi``).
    j2, inclination, reference_start, rtol
        As in :func:`~momex_opt.sim.simulate`.
    orbits : float
        Length of each trial run, orbits.
    iterations : int
        Bisection steps after the bracket is confirmed (0..:data:`MAX_ITERATIONS`).
    ratio : float
        Growth ratio of :func:`is_unstable` (finite, > 0).

    Returns
    -------
    GainSearchResult
    """
    lo, hi = real_scalar("lo", lo), real_scalar("hi", hi)
    if not 0 <= lo < hi:
        raise InputError(f"bracket (lo, hi) = ({lo!r}, {hi!r}): must be finite with "
                         f"0 <= lo < hi (units of n^2)", field="lo")
    iterations = _iterations(iterations)
    ratio = real_scalar("ratio", ratio, positive=True)
    n2 = equilibrium.n**2
    trials = {}

    def unstable(k):
        r = simulate(equilibrium, orbits=orbits, controller=PDController(k * n2), j2=j2,
                     perturbation=perturbation, inclination=inclination,
                     reference_start=reference_start, rtol=rtol, samples_per_orbit=50)
        u = is_unstable(r, ratio)
        trials[float(k)] = u
        return u

    with progress(total=iterations + 2, desc="gain bisection", unit="run") as bar:
        found = unstable(lo)
        bar.update()
        found = found and not unstable(hi)
        bar.update()
        if not found:
            log.debug("no bracket: trials %s", trials)
            return GainSearchResult(found=False, bracket=(lo, hi), trials=trials)
        for _ in range(iterations):
            mid = 0.5 * (lo + hi)
            if unstable(mid):
                lo = mid
            else:
                hi = mid
            bar.update()
            log.debug("gain bracket (%g, %g) n^2", lo, hi)
    return GainSearchResult(found=True, bracket=(lo, hi), kp_crit_over_n2=0.5 * (lo + hi),
                            trials=trials)


def j2_gain_study(inclinations_deg=(0.0, 45.0, 90.0), starts=("circular", "j2_circular",
                                                               "j2_mean"),
                  orbits=20, iterations=6, brackets=None, cases=("eq45", "eq47")):
    """Critical gains with J2 of the Eq. (45) and Eq. (47) cases.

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
    inclinations_deg = _inclinations(inclinations_deg)
    iterations = _iterations(iterations)       # before the first search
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
        for j2, start, inc in progress(combos, desc=f"J2 gain study {case}", unit="search"):
            res = nonlinear_critical_gain(eq, pert, lo, hi, j2=j2, inclination=math.radians(inc),
                                          reference_start=start, orbits=orbits,
                                          iterations=iterations)
            kc = res.kp_crit_over_n2
            row = {"case": case, "j2": j2, "reference_start": start, "inclination_deg": inc,
                   "orbits": orbits, "criterion": "growth ratio > 2 (last vs second quarter) "
                   "or any deviation > half the smallest link",
                   "found": res.found, "kp_crit_over_n2": kc, "bracket": list(res.bracket),
                   "paper_gain_over_n2": paper[case],
                   "paper_gain_stable_here": (None if kc is None else
                                              bool(paper[case] > res.bracket[1]) if
                                              paper[case] > res.bracket[1] or
                                              paper[case] < res.bracket[0] else None),
                   "trials": res.summary()["trials"]}
            rows.append(row)
    return rows
