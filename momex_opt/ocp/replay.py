"""Fly an optimal reconfiguration in the nonlinear simulator: feedforward plus tracking.

:func:`replay` takes a :class:`~momex_opt.ocp.ReconfigurationSolution` and simulates it
with :func:`momex_opt.sim.simulate` (Eq. 44, J2 by default) from the problem's start
(``problem.start`` plus ``problem.initial_deviation``), commanding the solution's
controls interval by interval with a :class:`~momex_opt.sim.TrajectoryController`
(zero-order hold) and, with ``tracking="pd"``, a PD law on the deviation from the
planned states. The in-plane motion is unstable (the radial gravity gradient, 3 n^2),
so the open-loop replay (``tracking="none"``) drifts from the plan by whatever the
optimizer's model leaves out, grown over the manoeuvre. Measured for the paper's
reconfiguration (Eq. 45 pair, (10, -100) m to (20, -200) m in one orbit, 40 intervals,
tests/test_ocp_replay.py): the ``dynamics="hill"`` optimum ends 1.1 m off without J2
(the quadratic terms of two-body gravity that Eq. (1) drops: the held start equilibrium
drifts 0.8 m in an orbit too) and 75 m off with J2; the ``"nonlinear"`` optimum, the
simulator's own model without J2, 2 cm (its interval defects, 2e-6 m, grown by the
instability). The default PD law brings these to 2 mm without J2 and 0.26 m with J2
(the steady-state error of J2's unmodelled forcing, ~ 1/kp: 3 cm at 32 n^2).

What the tracking costs
-----------------------
The simulator integrates ``|thrust|`` (Euclidean norm, after saturation) into each
satellite's delta-v. :attr:`ReplayResult.feedforward_delta_v` is the same integral of
the plan's thrust alone *as the simulator holds it*: at each control sample the
plan's thrust of the interval the sample falls in (none after the manoeuvre),
saturated at ``max_thrust`` like the flown command, times the held segment. With the
default control period the samples are the nodes and this is
``sum_k |thrust[k, i]|_2 (t_{k+1} - t_k)`` (:func:`feedforward_delta_v`; note that the
solution's own ``delta_v`` uses ``problem.thrust_norm``, per axis by default, and may
be larger). The tracking's share is the difference, ``tracking_delta_v =
simulation.delta_v - feedforward_delta_v`` per satellite, and
``tracking_propellant_kg_m_s = sum_i m_i tracking_delta_v_i``: zero for
``tracking="none"`` (to the integration tolerance) whatever the control period and
saturation; with no feedforward thrust it is the feedback's delta-v exactly; where
the feedback partly cancels the feedforward thrust, or saturation clips their sum, it
can be negative (``|a + b| < |a|``).

What is read where
------------------
The terminal errors and the delta-v are those of the last output sample, which is
the end of the run: a ``t_eval`` that ends earlier is refused. If the run stops early
(``success`` False: a collision, the Hill-frame limit, an integrator failure) they are
those of the time it stopped.

Default gains
-------------
``kp = 8 n^2`` and ``kd = 2 * 0.7 * sqrt(kp)`` per satellite on every axis
(:data:`~momex_opt.sim.controllers.TRACKING_KP_FACTOR`,
:data:`~momex_opt.sim.controllers.TRACKING_DAMPING`): twice the paper's 4.01 n^2 of
Sec. V, so the position gain dominates the 3 n^2 of the radial instability with a
margin. The damping ratio is 0.7 for ``e'' + kd e' + kp e = 0`` (the along-track and
normal axes, up to the Coriolis coupling); on the radial axis the gravity gradient
takes 3 n^2 off the stiffness, ``e'' + kd e' + (kp - 3 n^2) e ~ 0``, and the ratio is
``kd / (2 sqrt(kp - 3 n^2))`` = 0.89; the time constant ``1 / (0.7 sqrt(8) n)`` is
about 0.08 orbit. Held for a control period T (zero-order hold) the law is stable iff
``kd T <= 2`` and ``kp T <= 2 kd`` (Jury's test of the held double integrator,
:func:`~momex_opt.sim.controllers.check_held_pd`, which refuses gains outside it): at
the default gains ``sqrt(kp) T < 1 / 0.7``; at the default period, the plan's interval
of one orbit over K = 40, ``sqrt(kp) T`` is 0.44.
"""

import inspect
from dataclasses import dataclass

import numpy as np

from .._validate import boolean, real_array, real_scalar
from ..exceptions import DimensionError, InputError
from ..sim import SimulationResult, TrajectoryController, simulate
from ..sim.simulate import MAX_STEPS, _segments
from . import evidence
from .api import ReconfigurationSolution
from .problem import ReconfigurationProblem

#: Tracking laws of :func:`replay`.
TRACKING = ("pd", "none")
#: simulate() arguments that replay sets itself.
_OWN = ("equilibrium", "orbits", "t_span", "controller", "perturbation", "j2",
        "inclination", "control_period")


@dataclass(frozen=True)
class ReplayResult:
    """Output of :func:`replay` (SI units).

    Attributes
    ----------
    simulation : SimulationResult
        The run (its ``deviation`` is relative to ``problem.start``).
    terminal_position_error_m : ndarray, shape (N,)
        ``|position - target position|`` of each satellite at the end of the run, m.
    terminal_velocity_error_m_s : ndarray, shape (N,)
        ``|velocity|`` of each satellite at the end of the run (the target is at rest), m/s.
    max_tracking_error_m : ndarray, shape (N,)
        Largest ``|position - reference position|`` over the output samples, m (the
        reference of :meth:`~momex_opt.sim.TrajectoryController.reference`).
    feedforward_delta_v : ndarray, shape (N,)
        Euclidean delta-v of the plan's thrust as held and saturated in the run, m/s
        (module docstring).
    tracking_delta_v : ndarray, shape (N,)
        ``simulation.delta_v - feedforward_delta_v``, m/s.
    tracking_propellant_kg_m_s : float
        ``sum_i m_i tracking_delta_v_i``, kg m/s.
    tracking : str
        ``"pd"`` or ``"none"``.
    kp, kd : ndarray, shape (N,)
        Gains flown, 1/s^2 and 1/s (zeros for ``"none"``).
    control_period : float
        Sample-and-hold period, s.
    duration : float
        Length of the run, s (the manoeuvre plus ``orbits_after``).
    solution : ReconfigurationSolution
        The plan flown; ``summary()`` carries its status (``plan_status``): an
        unsolved plan is flown only with ``allow_unsolved=True``.
    """

    simulation: SimulationResult
    terminal_position_error_m: np.ndarray
    terminal_velocity_error_m_s: np.ndarray
    max_tracking_error_m: np.ndarray
    feedforward_delta_v: np.ndarray
    tracking_delta_v: np.ndarray
    tracking_propellant_kg_m_s: float
    tracking: str
    kp: np.ndarray
    kd: np.ndarray
    control_period: float
    duration: float
    solution: ReconfigurationSolution

    @property
    def success(self):
        """True iff the simulation reached the end of the run."""
        return bool(self.simulation.success)

    def summary(self):
        """JSON-ready figures of merit (SI units)."""
        lst = lambda a: [float(v) for v in a]
        sim = self.simulation
        return {
            "success": self.success,
            "status": sim.status.value,
            "tracking": self.tracking,
            "plan_status": self.solution.status.value,
            "plan_success": bool(self.solution.success),
            "j2": bool(sim.settings.get("j2")),
            "duration_s": float(self.duration),
            "control_period_s": float(self.control_period),
            "kp_1_s2": lst(self.kp),
            "kd_1_s": lst(self.kd),
            "terminal_position_error_m": lst(self.terminal_position_error_m),
            "terminal_velocity_error_m_s": lst(self.terminal_velocity_error_m_s),
            "max_tracking_error_m": lst(self.max_tracking_error_m),
            "feedforward_delta_v_m_s": lst(self.feedforward_delta_v),
            "total_delta_v_m_s": lst(sim.delta_v),
            "tracking_delta_v_m_s": lst(self.tracking_delta_v),
            "tracking_propellant_kg_m_s": float(self.tracking_propellant_kg_m_s),
        }

    def __str__(self):
        """The :meth:`summary` as indented JSON text."""
        from ..results import summary_text
        return summary_text(self.summary())

    def __repr__(self):
        sim = self.simulation
        return (f"<ReplayResult N={sim.equilibrium.nsats} duration={float(self.duration):.6g} s "
                f"tracking={self.tracking} status={sim.status.value}>")


def feedforward_delta_v(solution):
    """Euclidean delta-v of the plan's thrust per satellite, m/s, shape (N,):
    ``sum_k |thrust[k, i]|_2 (t_{k+1} - t_k)``."""
    dt = np.diff(solution.t)
    return np.sum(np.linalg.norm(solution.thrust, axis=2) * dt[:, None], axis=0)


def _held_feedforward(t, thrust, run, period, max_thrust, snap, stop=None):
    """Delta-v of the plan's thrust alone as the simulator holds it (module docstring):
    per held segment of ``[0, run]``, the thrust of the interval its start falls in
    (within ``snap``, the controller's node snap; none from ``t[-1]`` on), its norm
    saturated at ``max_thrust``, times the segment, up to ``stop`` (the time a run that
    ended early stopped; default ``run``). Shape (N,)."""
    edges = _segments(run, period)
    if stop is not None:
        edges = np.minimum(edges, stop)
    starts, lengths = edges[:-1], np.diff(edges)
    k = np.clip(np.searchsorted(t, starts + snap, side="right") - 1, 0, t.size - 1)
    K = t.size - 1
    mag = np.zeros((starts.size, thrust.shape[1]))
    inside = k < K
    mag[inside] = np.linalg.norm(thrust[k[inside]], axis=2)
    if max_thrust is not None:
        mag = np.minimum(mag, max_thrust)
    return np.sum(mag * lengths[:, None], axis=0)


def _plan(solution, problem):
    """The solution's arrays, checked against its problem: (t, hill, alpha, thrust).

    Each is a finite real array of the problem's shape (named ``solution.<field>``);
    ``t`` is the problem's node grid (to 1e-12 of the duration) and ``hill`` starts at
    the problem's initial state and ends at its target (to the evidence's tolerances):
    otherwise the solution belongs to another problem or was edited, and the flight
    would measure it against the wrong start or target.
    """
    K, N, L = problem.intervals, problem.nsats, problem.nlinks
    t = real_array("solution.t", solution.t, ndim=1)
    if t.size != K + 1:
        raise DimensionError(f"solution.t has {t.size} nodes: solution.problem has {K} "
                             f"intervals ({K + 1} nodes); the solution belongs to another "
                             f"problem or was edited", field="solution.t")
    grid = np.linspace(0.0, problem.duration, K + 1)
    off = np.abs(t - grid)
    k = int(np.argmax(off))
    if not off[k] <= 1e-12 * problem.duration:
        raise InputError(f"solution.t[{k}] = {float(t[k])!r} s: not solution.problem's node "
                         f"grid ({K} intervals of {problem.dt:.6g} s, node {k} at "
                         f"{float(grid[k])!r} s, to 1e-12 of the duration); the solution "
                         f"belongs to another problem or was edited", field="solution.t")
    hill = real_array("solution.hill", solution.hill, shape=(K + 1, N, 6))
    alpha = real_array("solution.alpha", solution.alpha, shape=(K, L), nonnegative=True)
    thrust = real_array("solution.thrust", solution.thrust, shape=(K, N, 3))
    tol = evidence.tolerances(problem)
    for node, want, what, (kp, kv) in (
            (0, problem.initial_state(), "initial state (start plus initial_deviation)",
             ("initial_position_m", "initial_velocity_m_s")),
            (K, problem.final_state(), "target (at rest)",
             ("terminal_position_m", "terminal_velocity_m_s"))):
        dp = float(np.abs(hill[node, :, :3] - want[:, :3]).max())
        dv = float(np.abs(hill[node, :, 3:] - want[:, 3:]).max())
        if not (dp <= tol[kp] and dv <= tol[kv]):
            raise InputError(f"solution.hill[{node}] is {dp:.3g} m and {dv:.3g} m/s from "
                             f"solution.problem's {what} (tolerances {tol[kp]:.3g} m, "
                             f"{tol[kv]:.3g} m/s): the solution belongs to another problem or "
                             f"was edited", field="solution.hill")
    return t, hill, alpha, thrust


#: Without a bound of the problem's own, a replay's collision (beam) threshold is at
#: most this fraction of the closest pair (satellite and beam) at the initial state and
#: at the target: the fraction at which the optimizer's advice calls a pass close.
CLOSE_FRACTION = 0.1


def _distance_defaults(problem, params, given):
    """simulate's collision_distance and beam_clearance for a replay the caller left
    at their defaults: the default (0.1 m), capped by the problem's own geometry, so a
    formation a few mm across is not "a collision" at t = 0. The cap is half the
    problem's ``min_distance`` (``beam_clearance``) if it has one, else
    :data:`CLOSE_FRACTION` of the closest pair (satellite and beam) at the initial
    state and at the target. Never the plan's own distances: a plan that passes the
    satellites through each other must still be stopped (red team: capped at half the
    plan's closest pass, 8e-11 m, a pass 6 mm apart flew on as "completed")."""
    from ..sim.simulate import _beam_pairs, min_beam_distance, min_pair_distance
    out = {}
    N = problem.nsats
    ends = (problem.initial_state()[:, :3], problem.target.positions)
    links = np.asarray(problem.start.links).reshape(-1, 2)
    for name, bound, rows in (
            ("collision_distance", problem.min_distance,
             np.triu_indices(N, 1) if N > 1 else None),
            ("beam_clearance", problem.beam_clearance,
             _beam_pairs(links, N) if len(links) else None)):
        default = params[name].default
        if name in given or default is None or rows is None or rows[0].size == 0:
            continue
        if bound is not None:
            cap = 0.5 * float(bound)
        elif name == "collision_distance":
            cap = CLOSE_FRACTION * min(min_pair_distance(e, rows) for e in ends)
        else:
            cap = CLOSE_FRACTION * min(min_beam_distance(e, links, rows) for e in ends)
        if np.isfinite(cap) and cap < default:
            # a start or target on the threshold itself (a satellite on a beam line, a
            # clearance of 0) leaves no threshold to cap: that check is off, as the
            # problem itself has no bound (red team: "within beam_clearance = 0.0 m")
            out[name] = cap if cap > 0.0 else None
    return out


def replay(solution, j2=True, tracking="pd", kp=None, kd=None, orbits_after=0.0,
           inclination=None, control_period=None, allow_unsolved=False, **simulate_kwargs):
    """Fly ``solution`` in the nonlinear simulator as feedforward plus tracking.

    Parameters
    ----------
    solution : ReconfigurationSolution
        A solved plan (``success`` True) of its ``problem``.
    j2 : bool
        Include Earth's J2 in the simulation (the optimizer's models have none).
    tracking : {"pd", "none"}
        ``"pd"``: the plan's controls plus PD tracking of the planned states
        (:class:`~momex_opt.sim.TrajectoryController`); ``"none"``: open loop, the
        plan's controls alone.
    kp, kd : float or array_like, shape (N,), optional
        Tracking gains, 1/s^2 and 1/s (>= 0); default ``8 n^2`` and
        ``2 * 0.7 * sqrt(kp)`` (module docstring). Only with ``tracking="pd"``; gains
        that the sample-and-hold makes unstable are refused (module docstring).
    orbits_after : float
        Orbits to keep flying after the manoeuvre, holding the target (>= 0).
    inclination : float, optional
        Inclination of the reference orbit, rad (default: the simulator's, 45 deg).
    control_period : float, optional
        Sample-and-hold period, s. Default: the plan's interval length
        ``problem.duration / problem.intervals``, so every sample falls on a node and
        the feedforward is held exactly as the optimizer assumed.
    allow_unsolved : bool
        Fly a plan whose solve did not succeed (``max_iter``, ``solved_inaccurate``,
        ...) anyway, e.g. to see where its last iterate lands; its status is in
        ``summary()["plan_status"]``. Default False: such a plan is refused.
    **simulate_kwargs
        Further arguments of :func:`momex_opt.sim.simulate` (``rtol``, ``t_eval``,
        ``max_thrust``, ``reference_start``, ...), except those set here. A ``t_eval``
        must end at the end of the run (the terminal figures are read there). Without
        ``collision_distance`` (``beam_clearance``), simulate's default (0.1 m) is
        used, capped by the problem's geometry (:func:`_distance_defaults`): a
        formation a few mm across is not a collision at t = 0.

    Returns
    -------
    ReplayResult

    Raises
    ------
    InputError
        ``solution`` not a ReconfigurationSolution, an unsolved one without
        ``allow_unsolved``, its arrays not finite or not of its problem's shapes, its
        node times or end states not its problem's (another problem's plan, or an
        edited one); an unknown ``tracking``, gains given with ``tracking="none"``,
        negative gains or ``orbits_after``, gains the control period makes unstable; a
        ``simulate`` argument that replay sets itself or that ``simulate`` does not
        take, a ``t_eval`` that ends before the run; a solution without its problem;
        and every refusal of ``simulate``.
    """
    if not isinstance(solution, ReconfigurationSolution):
        raise InputError(f"solution is a {type(solution).__name__}: must be a "
                         f"ReconfigurationSolution (from solve_reconfiguration)",
                         field="solution")
    if not (isinstance(tracking, str) and tracking in TRACKING):
        raise InputError(f"tracking = {tracking!r}: must be one of {TRACKING}",
                         field="tracking")
    if tracking == "none":
        for name, val in (("kp", kp), ("kd", kd)):
            if val is not None:
                raise InputError(f"{name} = {val!r} given with tracking='none': open-loop "
                                 f"replay has no gains (use tracking='pd')", field=name)
        kp = kd = 0.0
    orbits_after = real_scalar("orbits_after", orbits_after, nonnegative=True)
    allow_unsolved = boolean("allow_unsolved", allow_unsolved)
    params = inspect.signature(simulate).parameters
    anything = any(p.kind is p.VAR_KEYWORD for p in params.values())
    for name in simulate_kwargs:
        if name in _OWN:
            raise InputError(f"{name} is set by replay, not a free simulate() argument",
                             field=name)
        if not (anything or name in params):
            raise InputError(f"{name} is not an argument of replay or simulate() (replay "
                             f"takes j2, tracking, kp, kd, orbits_after, inclination, "
                             f"control_period, allow_unsolved and simulate's own arguments)",
                             field=name)
    problem = solution.problem
    if not isinstance(problem, ReconfigurationProblem):
        raise InputError(f"solution.problem is a {type(problem).__name__}: replay needs the "
                         f"ReconfigurationProblem the solution solves (solve_reconfiguration "
                         f"and ReconfigurationSolution.load set it)", field="solution.problem")
    status = getattr(solution.status, "value", solution.status)
    if not solution.success and not allow_unsolved:
        raise InputError(f"solution.status = {status!r} (success False): not a solution of "
                         f"its problem, and replay flies solutions; pass allow_unsolved=True "
                         f"to fly its last iterate anyway", field="solution")
    t, hill, alpha, thrust = _plan(solution, problem)
    eq = problem.start
    ctrl = TrajectoryController(t, hill, alpha, thrust, kp=kp, kd=kd)
    duration = float(t[-1]) + orbits_after * eq.orbit.period
    if control_period is None:
        control_period = problem.dt
        if duration / control_period > MAX_STEPS:
            raise InputError(f"orbits_after = {orbits_after:g}: the run of {duration:.6g} s "
                             f"holds the plan's interval ({control_period:.6g} s, the default "
                             f"control_period) {duration / control_period:.3g} times, more "
                             f"than MAX_STEPS = {MAX_STEPS:g}; fly fewer orbits after, or give "
                             f"a longer control_period", field="orbits_after")
    else:
        control_period = real_scalar("control_period", control_period, positive=True)
    if simulate_kwargs.get("t_eval") is not None:
        te = real_array("t_eval", simulate_kwargs["t_eval"], ndim=1)
        if te.size == 0 or not abs(te[-1] - duration) <= max(1e-9 * problem.dt,
                                                              1e-12 * duration):
            raise InputError(f"t_eval ends at {float(te[-1]) if te.size else None!r} s: it must end at "
                             f"the end of the run, {duration!r} s (the manoeuvre plus "
                             f"orbits_after), where the terminal errors and the delta-v are "
                             f"read", field="t_eval")
    if inclination is not None:
        simulate_kwargs["inclination"] = inclination
    simulate_kwargs.update(_distance_defaults(problem, params, simulate_kwargs))
    sim = simulate(eq, t_span=duration, controller=ctrl, j2=j2,
                   perturbation=problem.initial_deviation, control_period=control_period,
                   **simulate_kwargs)
    final = sim.hill[-1]
    pos_err = np.linalg.norm(final[:, :3] - problem.target.positions, axis=1)
    vel_err = np.linalg.norm(final[:, 3:], axis=1)
    track = np.zeros(eq.nsats)
    for tk, hk in zip(sim.t, sim.hill):
        ref, _ = ctrl.reference(tk)
        track = np.maximum(track, np.linalg.norm(hk[:, :3] - ref, axis=1))
    # up to the last sample: the end of the run, or where it stopped (a collision, the
    # Hill-frame limit): the simulator's delta-v is integrated that far
    ff = _held_feedforward(t, thrust, duration, control_period,
                           sim.settings.get("max_thrust"), ctrl.snap, stop=float(sim.t[-1]))
    tdv = sim.delta_v - ff
    return ReplayResult(
        simulation=sim, terminal_position_error_m=pos_err, terminal_velocity_error_m_s=vel_err,
        max_tracking_error_m=track, feedforward_delta_v=ff, tracking_delta_v=tdv,
        tracking_propellant_kg_m_s=float(np.dot(eq.masses, tdv)), tracking=tracking,
        kp=np.array(ctrl.kp), kd=np.array(ctrl.kd), control_period=control_period,
        duration=duration, solution=solution)
