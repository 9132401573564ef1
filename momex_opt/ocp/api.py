"""``solve_reconfiguration``: the public entry point, and its result.

Method ``"scp"`` (``"auto"`` is the same): sequential convex programming on the exact
model (:mod:`momex_opt.ocp.scp`), warm-started from the optimum of the frozen-stiffness
linear program (one LP on the model whose beam directions and in-plane stiffness stay
at their start values) unless a ``warm_start`` is given; when that default run ends
without a solution, the straight-line guess is tried too and the better kept. A solution is returned as
``success=True`` only if every violation recomputed by
:func:`momex_opt.ocp.evidence.evaluate` (scipy, interval by interval, independent
right-hand side) is within :func:`~momex_opt.ocp.evidence.tolerances` **and** the point
is certified optimal: the SCP converged (first-order certificate), or the point spends
no propellant (the objective's lower bound, 0). Anything else is returned with
``success=False`` and the reason, or raised with ``check=True``.
"""

import dataclasses
import time
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from ..exceptions import InputError, SolveFailed
from ..status import SolveStatus
from . import evidence, feasibility
from .models import Scaling
from .problem import ReconfigurationProblem
from .scp import ScpOptions, ScpResult, _Transcription, check_substeps, run_scp

#: Methods of :func:`solve_reconfiguration`.
METHODS = ("auto", "scp")
#: Warm starts by name.
WARM_STARTS = ("frozen", "straight")
#: Feasibility and objective tolerance of the frozen-stiffness warm start (nondimensional).
WARM_TOL = 1e-3
#: An unsolved result without min_distance whose satellites pass closer than this
#: fraction of their start and end distance is told to set min_distance.
CLOSE_PASS = 0.1
#: An unsolved result whose fastest mode (``models.fastest_rate``) grows or turns by
#: more than this (rad, or e-folds) per interval is told to use more intervals: the
#: linearization of one interval that the subproblems use holds only for a few tenths
#: (a 1000/10/10/1000 kg chain, 3.3 per interval at 40 intervals: every subproblem's
#: step was cut to 1e-3 of the length scale and the run ended max_iter; at 160
#: intervals, 0.84, it was solved).
FAST_MODE_STEP = 1.0
#: A solved plan whose open-loop flight from the initial state ends farther than this
#: fraction of the formation's length scale from the target says so in its message.
OPEN_LOOP_NOTE = 0.01


@dataclass(frozen=True)
class ReconfigurationSolution:
    """Result of :func:`solve_reconfiguration` (SI units).

    Attributes
    ----------
    success : bool
        Converged and every recomputed violation within tolerance.
    status : SolveStatus
    message : str
    t : ndarray, shape (K+1,)
        Node times, s.
    hill : ndarray, shape (K+1, N, 6)
        Node states in the Hill frame, m and m/s (like ``SimulationResult.hill``).
    alpha : ndarray, shape (K, L)
        Exchange force of each link on each interval, N.
    thrust : ndarray, shape (K, N, 3)
        Thrust acceleration of each satellite on each interval, Hill axes, m/s^2.
    delta_v : ndarray, shape (N,)
        Integral of the thrust norm (``problem.thrust_norm``) per satellite, m/s.
    propellant : float
        sum_i m_i delta_v_i, kg m/s (kg with ``isp``: divided by g0 isp).
    objective : float
        The objective recomputed from ``thrust``, in ``problem.objective_unit()``.
    violations : dict
        Worst violation of each constraint, SI, recomputed by
        :func:`~momex_opt.ocp.evidence.evaluate`.
    tolerances : dict
        The accepted violation of each constraint, SI.
    iterations : int
        Convex subproblems solved (warm start included).
    solve_time : float
        Wall time, s.
    method : str
    history : list of dict
        One record per subproblem: merit, objective, largest defect, predicted and actual
        decrease, trust radius, accepted, subproblem solve time.
    kkt : dict
        KKT residuals of the last accepted convex subproblem (stationarity,
        complementarity, primal), nondimensional.
    problem : ReconfigurationProblem
    """

    success: bool
    status: SolveStatus
    message: str
    t: np.ndarray
    hill: np.ndarray
    alpha: np.ndarray
    thrust: np.ndarray
    delta_v: np.ndarray
    propellant: float
    objective: float
    violations: dict
    tolerances: dict
    iterations: int
    solve_time: float
    method: str
    history: list = field(default_factory=list, repr=False)
    kkt: dict = field(default_factory=dict, repr=False)
    problem: Optional[ReconfigurationProblem] = field(default=None, repr=False)
    extra: dict = field(default_factory=dict, repr=False)

    def summary(self):
        """JSON-ready figures of the solution (SI units)."""
        return {"success": bool(self.success), "status": self.status.value,
                "message": self.message, "method": self.method,
                "objective": self.objective,
                "objective_unit": self.problem.objective_unit() if self.problem else None,
                "propellant": self.propellant,
                "delta_v_m_s": [float(v) for v in self.delta_v],
                "iterations": int(self.iterations), "solve_time_s": float(self.solve_time),
                "violations": {k: float(v) for k, v in self.violations.items()},
                "tolerances": {k: float(v) for k, v in self.tolerances.items()},
                "kkt": {k: float(v) for k, v in self.kkt.items()},
                **{k: v for k, v in self.extra.items() if not isinstance(v, np.ndarray)}}

    def headline(self):
        """One line of text: status, objective, subproblems, worst violation."""
        unit = self.problem.objective_unit() if self.problem else ""
        worst = max(((v / self.tolerances[k], k) for k, v in self.violations.items()
                     if self.tolerances.get(k)), default=(0.0, "-"))
        return (f"ReconfigurationSolution({self.status.value}, objective {self.objective:.6g} "
                f"{unit}, {self.iterations} subproblems in {self.solve_time:.2f} s, worst "
                f"violation {worst[0]:.2g} x tolerance ({worst[1]}))")

    def __str__(self):
        """The :meth:`summary` as indented JSON text (:meth:`headline`: one line)."""
        from ..results import summary_text
        return summary_text(self.summary())

    def __repr__(self):
        return (f"<ReconfigurationSolution N={self.hill.shape[1]} duration="
                f"{float(self.t[-1]):.6g} s K={self.alpha.shape[0]} "
                f"status={self.status.value} objective={self.objective:.6g}>")

    # -------------------------------------------------------------- figures, files
    def plot(self, kind="trajectory", ax=None, time="orbits", title=None, plane="xy"):
        """Draw the solution: ``"trajectory"`` (Hill x-y plane, or ``plane``), ``"alpha"``
        or ``"thrust"``; see :func:`momex_opt.ocp.io.plot_solution`.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from .io import plot_solution
        return plot_solution(self, kind=kind, ax=ax, time=time, title=title, plane=plane)

    def to_xarray(self):
        """The solution as an :class:`xarray.Dataset` (:mod:`momex_opt.ocp.io`)."""
        from .io import solution_to_xarray
        return solution_to_xarray(self)

    def to_dataframe(self):
        """Long-form :class:`pandas.DataFrame` (time, satellite, quantity, axis, value,
        unit); see :func:`momex_opt.ocp.io.solution_to_dataframe`."""
        from .io import solution_to_dataframe
        return solution_to_dataframe(self)

    def save(self, path, overwrite=False):
        """Write the solution to a new NetCDF-4 file, atomically (an existing ``path``
        is refused unless ``overwrite=True``: :class:`InputError`).

        Returns
        -------
        pathlib.Path
        """
        from ..sim.io import write_netcdf
        from .io import solution_to_xarray
        return write_netcdf(solution_to_xarray(self), path, overwrite)

    @classmethod
    def load(cls, path):
        """Read a file written by :meth:`save`; every field comes back bit for bit (the
        problem rebuilt from its stored equilibria and fields).

        Raises
        ------
        InputError
            Not a momex_opt reconfiguration solution, a newer format version, a corrupt
            or truncated file, a missing or mistyped variable (names the file).
        """
        from .io import solution_fields
        return cls(**solution_fields(path))


# ------------------------------------------------------------------ start
def straight_guess(problem, sc):
    """Smooth-step interpolation of the positions, alpha ramped, no thrust (nondimensional)."""
    K, N, L = problem.intervals, problem.nsats, problem.nlinks
    tau = np.linspace(0.0, 1.0, K + 1)
    b = 3 * tau ** 2 - 2 * tau ** 3
    db = (6 * tau - 6 * tau ** 2) / (problem.duration * sc.n)
    x0 = sc.state(problem.initial_state())
    xf = sc.state(problem.final_state())
    X = np.zeros((K + 1, N, 6))
    X[:, :, :3] = x0[None, :, :3] + b[:, None, None] * (xf - x0)[None, :, :3]
    X[:, :, 3:] = db[:, None, None] * (xf - x0)[None, :, :3]
    X[0], X[-1] = x0, xf
    U = np.zeros((K, L + 3 * N))
    a0 = np.asarray(problem.start.alpha, float) / sc.force
    a1 = np.asarray(problem.target.alpha, float) / sc.force
    U[:, :L] = a0[None, :] + np.linspace(0, 1, K)[:, None] * (a1 - a0)[None, :]
    if problem.alpha_max is not None:
        U[:, :L] = np.minimum(U[:, :L], np.asarray(problem.alpha_max) / sc.force)
    return X.reshape(K + 1, -1), U


def _from_solution(sol, problem, sc):
    K, N, L = problem.intervals, problem.nsats, problem.nlinks
    want = {"hill": (K + 1, N, 6), "alpha": (K, L), "thrust": (K, N, 3)}
    for name, shape in want.items():
        value = getattr(sol, name)
        if not (isinstance(value, np.ndarray) and value.dtype.kind in "fiu"):
            raise InputError(f"warm_start.{name} is a {type(value).__name__}"
                             f"{' of ' + str(value.dtype) if isinstance(value, np.ndarray) else ''}"
                             f": must be a real numpy array (a ReconfigurationSolution's)",
                             field="warm_start")
        got = np.shape(value)
        if got != shape:
            raise InputError(f"warm_start.{name} has shape {got}: expected {shape} "
                             f"({K} intervals, {N} satellites, {L} links, as the problem)",
                             field="warm_start")
    X = sc.state(sol.hill).reshape(K + 1, -1)
    U = np.concatenate([sol.alpha / sc.force, sol.thrust.reshape(K, -1) / sc.accel], axis=1)
    return X, U


def _to_si(problem, sc, X, U):
    K, N, L = problem.intervals, problem.nsats, problem.nlinks
    hill = sc.state_si(X.reshape(K + 1, N, 6))
    alpha = np.maximum(U[:, :L] * sc.force, 0.0)
    thrust = U[:, L:].reshape(K, N, 3) * sc.accel
    return hill, alpha, thrust


# ------------------------------------------------------------------ solve
def solve_reconfiguration(problem, method="auto", warm_start=None, solver_options=None,
                          check=False, progress=None):
    """Minimum-propellant reconfiguration by sequential convex programming.

    Parameters
    ----------
    problem : ReconfigurationProblem
    method : {"auto", "scp"}
        ``"auto"`` = ``"scp"``.
    warm_start : ReconfigurationSolution, {"frozen", "straight"}, or None
        Initial iterate: a previous solution with the same intervals and satellites,
        the frozen-stiffness LP optimum (``"frozen"``) or the smooth straight-line guess
        (``"straight"``). None (the default): ``"frozen"`` for the exact models, and if
        that run ends without a solution, a second run from ``"straight"``; the better
        of the two is returned (a solution first, then a point the recomputed evidence
        accepts, then the lower objective or the smaller violation), its message says
        which and how the other ended, and ``history`` holds both (the second run's
        records with ``"start": "straight"``). ``"straight"`` for the ``"frozen"``
        model. A start given by name or solution is run once.
    solver_options : dict, optional
        Fields of :class:`~momex_opt.ocp.scp.ScpOptions` (``max_iter``, ``tol``,
        ``feas_tol``, ``penalty``, ``trust_radius``, ``subsolver``, ``substeps``, ...).
    check : bool
        Raise :class:`~momex_opt.exceptions.SolveFailed` (carrying the solution) unless
        ``success``.
    progress : callable, optional
        Called with each subproblem's history record.

    Returns
    -------
    ReconfigurationSolution
        ``status`` is ``INFEASIBLE`` without any SCP iteration when ``thrust_max`` is
        proven too small to move the centre of mass (:mod:`momex_opt.ocp.feasibility`;
        the exchange forces are internal and cannot move it); the message gives the
        bound the centre of mass needs. An SCP run that ends without converging at a
        point the recomputed evidence finds feasible (and whose interval defects in the
        SCP's own model are within ``feas_tol``: per-interval tolerances add up) is
        ``SOLVED`` if that point spends
        no propellant (the objective's lower bound, 0: a global optimum whatever the
        SCP's conservative distance margins said; the message says so), and otherwise
        stays unsolved with that fact added to its message.
    """
    if not isinstance(problem, ReconfigurationProblem):
        raise InputError(f"problem is a {type(problem).__name__}: must be a "
                         f"ReconfigurationProblem", field="problem")
    if not isinstance(method, str) or method not in METHODS:
        raise InputError(f"method = {method!r}: must be one of {METHODS}", field="method")
    if not (warm_start is None or isinstance(warm_start, ReconfigurationSolution)
            or (isinstance(warm_start, str) and warm_start in WARM_STARTS)):
        raise InputError(f"warm_start = {warm_start!r}: must be None, a "
                         f"ReconfigurationSolution or one of {WARM_STARTS}",
                         field="warm_start")
    if not isinstance(check, bool):
        raise InputError(f"check = {check!r}: must be True or False", field="check")
    options = ScpOptions.from_dict(solver_options)
    if progress is not None and not callable(progress):
        raise InputError(f"progress = {progress!r}: must be callable or None", field="progress")
    t0 = time.perf_counter()
    sc = Scaling.of(problem)
    check_substeps(problem, sc, options.substeps)  # intervals too long: before any solver
    proof = feasibility.infeasibility(problem)     # None unless thrust_max is proven short
    history, iters = [], 0
    trf = None
    frozen_note = ""
    default_start = warm_start is None
    if warm_start is None:
        warm_start = "straight" if problem.dynamics == "frozen" else "frozen"
    if isinstance(warm_start, ReconfigurationSolution):
        X0, U0 = _from_solution(warm_start, problem, sc)
        if not (np.all(np.isfinite(X0)) and np.all(np.isfinite(U0))):
            raise InputError("warm_start has non-finite states or controls",
                             field="warm_start")
    elif warm_start == "frozen" and problem.dynamics != "frozen" and proof is None:
        frozen = dataclasses.replace(problem, dynamics="frozen")
        trf = _Transcription(frozen, sc, options)
        Xs, Us = straight_guess(frozen, sc)
        # a warm start needs no 1e-8 feasibility: the exact stage starts from defects
        # ~1e-1 anyway, and the frozen stage's last digits of the distance margins
        # took ~15 of its ~20 subproblems (issue 9, measured)
        o0 = dataclasses.replace(options, trust_radius=10.0,
                                 feas_tol=max(options.feas_tol, WARM_TOL),
                                 tol=max(options.tol, WARM_TOL))
        res0, trf = run_scp(trf, Xs, Us, o0, progress)
        for h in res0.history:
            h["stage"] = "frozen"
        history += res0.history
        iters += res0.iterations
        X0, U0 = (res0.X, res0.U) if res0.status.ok else (Xs, Us)
        if not res0.status.ok:
            # the exact stage starts from the straight guess after all: a second run
            # from it would repeat this one
            warm_start = "straight"
            frozen_note = (f" (the frozen-stiffness warm start ended {res0.status.value}: "
                           f"the exact stage started from the straight-line guess)")
    else:
        X0, U0 = straight_guess(problem, sc)
    run = _exact_stage(problem, sc, options, X0, U0, trf, proof, progress)
    for h in run["res"].history:
        h.setdefault("stage", problem.dynamics)
    history += run["res"].history
    iters += run["res"].iterations
    again = None
    if (default_start and warm_start == "frozen" and proof is None
            and not run["status"].ok):
        # the default start did not give a solution: the same problem once more from
        # the straight-line guess, and the better of the two kept (a red-team sweep of
        # 44 problems: of 5 feasible ones the frozen start left unsolved, 4 solved from
        # the straight guess and the fifth reached a feasible point there)
        again = _exact_stage(problem, sc, options, *straight_guess(problem, sc), None,
                             None, progress)
        for h in again["res"].history:
            h.setdefault("stage", problem.dynamics)
            h["start"] = "straight"
        history += again["res"].history
        iters += again["res"].iterations
        first = run
        run = again if _better(again, first) else first
        tag = "straight-line start" if run is again else "frozen-stiffness warm start"
        other = first if run is again else again
        other_tag = "frozen-stiffness warm start" if run is again else "straight-line start"
        run["message"] = (f"{run['message']} [kept: the {tag}; the {other_tag} ended "
                          f"{other['status'].value}: {other['message']}]")
    if (proof is None and run["status"] is SolveStatus.MAX_ITER and not run["bad"]
            and run["own_defect"] is not None and run["own_defect"] <= options.feas_tol
            and "max_iter" not in (solver_options or {})):
        # a feasible point at max_iter is creeping to a stationary one (a first-order
        # method near a curved optimum): continued once from there, with its trust
        # radius and penalty, for max_iter more subproblems (the four-craft chain of
        # the sweep, 1 m / 1 mm/s deviations: feasible at 100 from both starts, solved
        # at 141 from the straight guess). An explicit max_iter is the caller's bound.
        last = run["res"].history[-1] if run["res"].history else {}
        radius = float(last.get("trust_radius", options.trust_radius))
        oc = dataclasses.replace(
            options, penalty=float(run["res"].penalty),
            penalty_max=max(options.penalty_max, float(run["res"].penalty)),
            trust_radius=radius if options.trust_min < radius <= 1e3 else options.trust_radius)
        more = _exact_stage(problem, sc, oc, run["res"].X, run["res"].U, None, None,
                            progress)
        for h in more["res"].history:
            h.setdefault("stage", problem.dynamics)
            h["start"] = "continued"
        history += more["res"].history
        iters += more["res"].iterations
        if _better(more, run):
            more["message"] = (f"{more['message']} [these {more['res'].iterations} "
                               f"subproblems continued a feasible max_iter point, reached "
                               f"after {run['res'].iterations}: {run['message']}]")
            run = more
        else:
            run["message"] += (f" [continued {more['res'].iterations} more subproblems from "
                               f"it without a better point: {more['message']}]")
    res, tr, ev, tol = run["res"], run["tr"], run["ev"], run["tol"]
    status, message = run["status"], run["message"] + frozen_note
    if not status.ok and run["own_defect"] is not None:
        message += _advice(problem, options, res, ev, tol, run["bad"], run["own_defect"],
                           run["si"][0], tried_both=(again is not None
                                                     or problem.dynamics == "frozen"
                                                     or bool(frozen_note)),
                           binding=run["binding"],
                           extra=_end_margin_tips(problem, tr, res, sc))
    drift = ev["open_loop_terminal_position_m"]
    if status.ok and not drift <= OPEN_LOOP_NOTE * sc.ell:
        # the plan is feasible interval by interval (multiple shooting), but the in-plane
        # motion is unstable: flown without feedback from the initial state it can end
        # far from the target (a red-team plan: 82 m on a 15 m formation)
        message += (f"; note: flown open loop from the initial state (no feedback), these "
                    f"controls end {drift:.3g} m from the target (the in-plane motion is "
                    f"unstable): fly the plan with replay(solution, tracking=...)")
    if status.ok:
        message += _nonlinear_target_note(problem, tol)
    hill, alpha, thrust = run["si"]
    sol = ReconfigurationSolution(
        success=status.ok, status=status, message=message,
        t=np.linspace(0.0, problem.duration, problem.intervals + 1), hill=hill, alpha=alpha,
        thrust=thrust, delta_v=ev["delta_v"], propellant=ev["propellant"],
        objective=ev["objective"], violations=ev["violations"], tolerances=tol,
        iterations=iters, solve_time=time.perf_counter() - t0, method="scp",
        history=history, kkt=res.kkt, problem=problem,
        extra={"open_loop_terminal_position_m": ev["open_loop_terminal_position_m"],
               "min_pair_distance_m": ev["min_pair_distance_m"],
               "min_beam_distance_m": ev["min_beam_distance_m"],
               "penalty": res.penalty, "substeps": tr.M})
    if check and not sol.success:
        said = sol.message
        head = f"{sol.status.value}: "
        raise SolveFailed(f"reconfiguration not solved: "
                          f"{said if said.startswith(head) else head + said}",
                          result=sol)
    return sol


def _exact_stage(problem, sc, options, X0, U0, trf, proof, progress):
    """The SCP on ``problem`` from (X0, U0), its evidence and its verdict.

    Returns a dict: ``res`` (ScpResult), ``tr`` (its transcription), ``si`` (hill, alpha,
    thrust in SI), ``ev`` (:func:`evidence.evaluate`), ``tol``, ``bad`` (the evidence's
    keys outside tolerance), ``status``, ``message``, ``own_defect`` (the SCP's largest
    interval defect, nondimensional, for an unsolved run; else None) and ``binding``
    (bounds active at the last iterate were named in the message).
    """
    tr = _Transcription(problem, sc, options)
    if trf is not None:       # same variables and rows: the simplex basis carries over
        tr._highs, tr._basis = getattr(trf, "_highs", None), getattr(trf, "_basis", None)
    if proof is not None:       # proven infeasible: no SCP run, the guess is returned as is
        res = ScpResult(X=np.array(X0, float), U=np.array(U0, float),
                        status=SolveStatus.INFEASIBLE, message=proof, iterations=0,
                        history=[], kkt={}, penalty=options.penalty)
    else:
        res, tr = run_scp(tr, X0, U0, options, progress)
    hill, alpha, thrust = _to_si(problem, sc, res.X, res.U)
    ev = evidence.evaluate(problem, hill, alpha, thrust)
    tol = evidence.tolerances(problem)
    bad = evidence.within(problem, ev["violations"])
    status, message = res.status, res.message
    if status.ok and bad:
        status = SolveStatus.SOLVED_INACCURATE
        message = (f"{message}; but the recomputed evidence exceeds its tolerance for "
                   + ", ".join(f"{k} = {ev['violations'][k]:.3g} > {tol[k]:.3g}" for k in bad))
    binding = False
    if not status.ok and proof is None:
        before = message
        message = _binding(problem, tr, res, message)
        binding = message != before
        # the SCP's own defects too: the evidence allows each interval its tolerance,
        # and those add up over the intervals (a red-team warm start drifted 24x the
        # terminal tolerance with every interval inside its own)
        own_defect = (float(np.abs(tr.evaluate(res.X, res.U) - res.X[1:]).max(initial=0.0))
                      if res.X.shape[0] > 1 else 0.0)
        if (not bad and own_defect <= options.feas_tol
                and res.status is not SolveStatus.INFEASIBLE):
            if ev["objective"] == 0.0:
                # the objective is >= 0 for every trajectory: a point that the recomputed
                # evidence finds feasible and that spends nothing is a global optimum,
                # whatever the SCP's own (conservative) distance margins said
                status = SolveStatus.SOLVED
                message = (f"solved: the returned point meets every constraint "
                           f"(recomputed evidence) and spends no propellant, the lower "
                           f"bound of the objective, so it is optimal; the SCP itself "
                           f"ended: {message}")
            else:
                message = (f"{message}; the returned point itself meets every constraint "
                           f"within tolerance (recomputed evidence), but it is not "
                           f"certified optimal")
    else:
        own_defect = None
    return {"res": res, "tr": tr, "si": (hill, alpha, thrust), "ev": ev, "tol": tol,
            "bad": bad, "status": status, "message": message, "own_defect": own_defect,
            "binding": binding}


def _better(a, b):
    """True if run ``a`` (an :func:`_exact_stage` dict) is a better answer than ``b``:
    a solution beats none; then a point the evidence accepts beats one it refuses; then
    the lower objective (both accepted) or the smaller worst violation (both refused)."""
    if a["status"].ok != b["status"].ok:
        return a["status"].ok
    if bool(a["bad"]) != bool(b["bad"]):
        return not a["bad"]
    if not a["bad"]:
        return a["ev"]["objective"] < b["ev"]["objective"]
    return _worst_ratio(a) < _worst_ratio(b)


def _ratio(v, t):
    """A violation over its tolerance; a tolerance of 0 (underflowed) counts any
    violation as infinitely large and none as 0."""
    v, t = float(v), float(t)
    if t > 0:
        return v / t
    return 0.0 if v <= 0 else np.inf


def _worst_ratio(run):
    v, t = run["ev"]["violations"], run["tol"]
    return max(_ratio(v[k], t[k]) for k in t)


def _advice(problem, options, res, ev, tol, bad, own_defect, hill, tried_both=False,
            binding=False, extra=()):
    """What the last iterate is and what to try, for an unsolved result's message
    (``hill``: its nodes, SI; ``tried_both``: the frozen and the straight-line starts
    were both run, or are the same start; ``binding``: bounds were named active;
    ``extra``: more tips, after those on max_iter and binding bounds)."""
    parts = [f"last iterate: objective {ev['objective']:.6g} {problem.objective_unit()}, "
             f"largest interval defect {own_defect:.3g} (feas_tol {options.feas_tol:g}, "
             f"nondimensional)"]
    if bad:
        worst = max(bad, key=lambda k: _ratio(ev["violations"][k], tol[k]))
        parts.append(f"recomputed evidence outside tolerance for {', '.join(bad)} (worst "
                     f"{worst} = {ev['violations'][worst]:.3g}, "
                     f"{_ratio(ev['violations'][worst], tol[worst]):.3g} x its tolerance)")
    tips = []
    if options.substeps is not None and ({"dynamics_position_m", "dynamics_velocity_m_s"}
                                         & set(bad)):
        # the transcription's own accuracy: the user's substeps, not the manoeuvre
        tips.append(f"the interval defects exceed their tolerance with "
                    f"solver_options['substeps'] = {options.substeps}: raise it, or leave "
                    f"it None (enough substeps for the evidence's tolerance)")
    if res.status is SolveStatus.MAX_ITER:
        tips.append("continue from this point with warm_start=<this solution> and a "
                    "larger solver_options['max_iter']")
    if binding:
        tips.append("loosen the bounds named binding, or give the manoeuvre more time")
    tips += list(extra)
    from .models import fastest_rate
    f = fastest_rate(problem)
    if problem.dynamics != "frozen" and f * problem.dt > FAST_MODE_STEP:
        # (the frozen model is linear: its subproblems' linearization is exact)
        need = int(np.ceil(f * problem.duration / FAST_MODE_STEP))
        tips.append(f"the formation's fastest mode at the start or target has rate "
                    f"{f / problem.n:.3g} n, {f * problem.dt:.3g} per interval (it grows or "
                    f"turns that much in each), where the subproblems' linearization of an "
                    f"interval is poor: use at least {need} intervals")
    tips.append(("" if tried_both else "try warm_start='straight' or 'frozen'; ")
                + "more intervals or a longer duration may help")
    if problem.min_distance is None and problem.nsats > 1:
        i, j = np.triu_indices(problem.nsats, 1)
        with np.errstate(invalid="ignore", over="ignore"):
            close = np.linalg.norm(hill[:, i, :3] - hill[:, j, :3], axis=2)
            ends = np.minimum(np.linalg.norm(hill[0, i, :3] - hill[0, j, :3], axis=1),
                              np.linalg.norm(hill[-1, i, :3] - hill[-1, j, :3], axis=1))
        # a pass far closer than the satellites are at the start or the end
        near = close.min(axis=0) < CLOSE_PASS * ends
        if near.any():
            k = int(np.argmax(near))
            tips.append(f"satellites {i[k]} and {j[k]} pass {close[:, k].min():.3g} m "
                        f"apart at the nodes: set min_distance (without it the optimum "
                        f"can pass satellites through each other, where the SCP stalls)")
    return "; " + "; ".join(parts) + "; to act: " + "; ".join(tips)


def _nonlinear_target_note(problem, tol):
    """A note for ``dynamics="nonlinear"``: the target is an equilibrium of the Hill
    model (Eq. 3), not of two-body motion, so held there with ``target.alpha`` the
    formation accelerates away (a red-team 100 km pair drifted 1.4e5 m in an orbit).
    Empty when that residual, over n^2, is within the terminal position tolerance."""
    if problem.dynamics != "nonlinear":
        return ""
    from .models import rhs_numpy
    N = problem.nsats
    y = problem.final_state().ravel()
    with np.errstate(all="ignore"):
        acc = rhs_numpy(problem)(0.0, y, np.asarray(problem.target.alpha, float),
                                 np.zeros((N, 3))).reshape(N, 6)[:, 3:]
        worst = float(np.linalg.norm(acc, axis=1).max(initial=0.0))
    n2 = problem.n ** 2
    if worst / n2 <= tol["terminal_position_m"]:
        return ""
    return (f"; note: under dynamics='nonlinear' the target is not an equilibrium (it is "
            f"one of the Hill model, Eq. (3)): held there with target.alpha the formation "
            f"accelerates by up to {worst:.3g} m/s^2 (over n^2: {worst / n2:.3g} m), so it "
            f"does not stay at the target after the manoeuvre without thrust or a tracking "
            f"law")


def _end_margin_tips(problem, tr, res, sc):
    """Tips for a distance bound that the fixed first or last node leaves no room for.

    Between nodes the distance bounds carry a curvature margin (``scp._margins``, from
    the iterate's accelerations); at the fixed start and target nodes the distance is
    given, so a start or target spacing within that margin of ``min_distance`` (or a
    clearance within it of ``beam_clearance``) cannot be certified on the first or
    last interval with those accelerations (a pair starting at exactly its bound ended
    "locally infeasible", red team, issue 9). The margin falls with the square of the
    interval; the tip names the pair (or satellite and beam) deepest inside it.
    """
    if not tr.paths or res.X.shape[0] < 2:
        return []
    P, dp, db = tr._margins(res.X, res.U)
    tips = []
    ends = ((0, 0, "start"), (-1, -1, "target"))
    ask = ("at the last iterate's accelerations on that interval the bound cannot be "
           "certified there (a plan that moves less there needs less margin); lower {what} "
           "below the {name} {kind} by more than the margin, or use more intervals (the "
           "margin falls with the square of the interval)")
    if dp is not None:
        gap = np.linalg.norm(P[:, tr.pi] - P[:, tr.pj], axis=2)       # (K+1, pairs)
        for node, k, name in ends:
            over = tr.dmin + dp[k] - gap[node]                         # > 0: inside
            if (over > 0).any():
                m = int(np.argmax(over))                               # the deepest
                tips.append(
                    f"satellites {tr.pi[m]} and {tr.pj[m]} are {gap[node, m] * sc.ell:.6g} m "
                    f"apart at the {name}, within the between-node margin "
                    f"({dp[k, m] * sc.ell:.3g} m) of min_distance = "
                    f"{problem.min_distance:g} m: "
                    + ask.format(what="min_distance", name=name, kind="spacing"))
    if db is not None:
        _, dist = tr._beam_geometry(P)                                 # (K+1, Pb)
        for node, k, name in ends:
            over = tr.clear + db[k] - dist[node]
            if (over > 0).any():
                m = int(np.argmax(over))
                tips.append(
                    f"satellite {tr.bk[m]} is {dist[node, m] * sc.ell:.6g} m from the beam "
                    f"of link {tr.bl[m]} at the {name}, within the between-node margin "
                    f"({db[k, m] * sc.ell:.3g} m) of beam_clearance = "
                    f"{problem.beam_clearance:g} m: "
                    + ask.format(what="beam_clearance", name=name, kind="clearance"))
    return tips


def _binding(problem, tr, res, message):
    """Add the bounds that are active at the last iterate to a failure message."""
    U = res.U
    L = tr.L
    names = []
    if tr.amax is not None and L and (U[:, :L] >= tr.amax * (1 - 1e-3)).any():
        names.append("alpha_max")
    if tr.tmax is not None:
        thr = U[:, L:].reshape(tr.K, tr.N, 3)
        mag = np.abs(thr) if tr.axis else np.linalg.norm(thr, axis=2)
        if (mag >= tr.tmax * (1 - 1e-3)).any():
            names.append("thrust_max")
    if tr.rate is not None and L:
        steps = np.diff(np.concatenate([tr.alpha_start[None, :], U[:, :L]]), axis=0)
        if (np.abs(steps) >= tr.rate * (1 - 1e-3)).any():
            names.append("alpha_rate_max")
    if problem.min_distance is not None or problem.beam_clearance is not None:
        tot, _ = tr.path_violations(res.X, U)
        if tot > 0:
            names.append("min_distance/beam_clearance")
    if names:
        return f"{message}; binding at the last iterate: {', '.join(names)}"
    return message
