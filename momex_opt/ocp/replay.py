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
the plan's thrust alone, ``sum_k |thrust[k, i]|_2 (t_{k+1} - t_k)`` (exact for the
piecewise-constant plan; note that the solution's own ``delta_v`` uses
``problem.thrust_norm``, per axis by default, and may be larger). The tracking's
share is the difference, ``tracking_delta_v = simulation.delta_v - feedforward_delta_v``
per satellite, and ``tracking_propellant_kg_m_s = sum_i m_i tracking_delta_v_i``. With
no feedforward thrust it is the feedback's delta-v exactly; where the feedback partly
cancels the feedforward thrust it can be negative (``|a + b| < |a|``).

Default gains
-------------
``kp = 8 n^2`` and ``kd = 2 * 0.7 * sqrt(kp)`` per satellite on every axis
(:data:`~momex_opt.sim.controllers.TRACKING_KP_FACTOR`,
:data:`~momex_opt.sim.controllers.TRACKING_DAMPING`): twice the paper's 4.01 n^2 of
Sec. V, so the position gain dominates the 3 n^2 of the radial instability with a
margin and the error dynamics ``e'' + kd e' + (kp - 3 n^2) e ~ 0`` are damped (ratio
about 0.7), with a time constant ``1 / (0.7 sqrt(8) n)`` of about 0.08 orbit. At the
default control period (the plan's interval, T/K) the sampled law stays stable as long
as ``sqrt(kp) T/K`` is well below 1 (0.45 for K = 40 intervals of one orbit).
"""

import inspect
from dataclasses import dataclass

import numpy as np

from .._validate import real_scalar
from ..exceptions import InputError
from ..sim import SimulationResult, TrajectoryController, simulate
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
        Euclidean delta-v of the plan's thrust, m/s (module docstring).
    tracking_delta_v : ndarray, shape (N,)
        ``simulation.delta_v - feedforward_delta_v``, m/s.
    tracking_propellant_kg_m_s : float
        ``sum_i m_i tracking_delta_v_i``, kg m/s.
    tracking : str
        ``"pd"`` or ``"none"``.
    kp, kd : ndarray, shape (N,)
        Gains flown, 1/s^2 and 1/s (zeros for ``"none"``).
    control_period : float or None
        Sample-and-hold period, s.
    duration : float
        Length of the run, s (the manoeuvre plus ``orbits_after``).
    solution : ReconfigurationSolution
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
    control_period: object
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
            "j2": bool(sim.settings.get("j2")),
            "duration_s": float(self.duration),
            "control_period_s": self.control_period,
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
    """Euclidean delta-v of the plan's thrust per satellite, m/s, shape (N,)."""
    dt = np.diff(solution.t)
    return np.sum(np.linalg.norm(solution.thrust, axis=2) * dt[:, None], axis=0)


def replay(solution, j2=True, tracking="pd", kp=None, kd=None, orbits_after=0.0,
           inclination=None, control_period=None, **simulate_kwargs):
    """Fly ``solution`` in the nonlinear simulator as feedforward plus tracking.

    Parameters
    ----------
    solution : ReconfigurationSolution
    j2 : bool
        Include Earth's J2 in the simulation (the optimizer's models have none).
    tracking : {"pd", "none"}
        ``"pd"``: the plan's controls plus PD tracking of the planned states
        (:class:`~momex_opt.sim.TrajectoryController`); ``"none"``: open loop, the
        plan's controls alone.
    kp, kd : float or array_like, shape (N,), optional
        Tracking gains, 1/s^2 and 1/s (>= 0); default ``8 n^2`` and
        ``2 * 0.7 * sqrt(kp)`` (module docstring). Only with ``tracking="pd"``.
    orbits_after : float
        Orbits to keep flying after the manoeuvre, holding the target (>= 0).
    inclination : float, optional
        Inclination of the reference orbit, rad (default: the simulator's, 45 deg).
    control_period : float, optional
        Sample-and-hold period, s. Default: the plan's interval length, so every
        sample falls on a node and the feedforward is held exactly as the optimizer
        assumed.
    **simulate_kwargs
        Further arguments of :func:`momex_opt.sim.simulate` (``rtol``, ``t_eval``,
        ``max_thrust``, ``reference_start``, ...), except those set here.

    Returns
    -------
    ReplayResult

    Raises
    ------
    InputError
        ``solution`` not a ReconfigurationSolution, an unknown ``tracking``, gains given
        with ``tracking="none"``, negative gains or ``orbits_after``, a ``simulate``
        argument that replay sets itself or that ``simulate`` does not take, a solution
        without its problem; and every refusal of ``simulate``.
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
    params = inspect.signature(simulate).parameters
    anything = any(p.kind is p.VAR_KEYWORD for p in params.values())
    for name in simulate_kwargs:
        if name in _OWN:
            raise InputError(f"{name} is set by replay, not a free simulate() argument",
                             field=name)
        if not (anything or name in params):
            raise InputError(f"{name} is not an argument of replay or simulate() (replay "
                             f"takes j2, tracking, kp, kd, orbits_after, inclination, "
                             f"control_period and simulate's own arguments)", field=name)
    problem = solution.problem
    if not isinstance(problem, ReconfigurationProblem):
        raise InputError(f"solution.problem is a {type(problem).__name__}: replay needs the "
                         f"ReconfigurationProblem the solution solves (solve_reconfiguration "
                         f"and ReconfigurationSolution.load set it)", field="solution.problem")
    t = np.asarray(solution.t, float)
    if (t.shape != (problem.intervals + 1,) or t[0] != 0.0
            or not np.isclose(t[-1], problem.duration, rtol=1e-12, atol=0)):
        raise InputError(f"solution.t (shape {t.shape}, ending at {t[-1] if t.size else None} s) "
                         f"does not span solution.problem ({problem.intervals} intervals, "
                         f"{problem.duration:g} s): the solution belongs to another problem",
                         field="solution.problem")
    eq = problem.start
    ctrl = TrajectoryController(solution.t, solution.hill, solution.alpha, solution.thrust,
                                kp=kp, kd=kd)
    duration = float(solution.t[-1]) + orbits_after * eq.orbit.period
    if control_period is None:
        control_period = float(np.diff(solution.t).min())
    if inclination is not None:
        simulate_kwargs["inclination"] = inclination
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
    ff = feedforward_delta_v(solution)
    tdv = sim.delta_v - ff
    return ReplayResult(
        simulation=sim, terminal_position_error_m=pos_err, terminal_velocity_error_m_s=vel_err,
        max_tracking_error_m=track, feedforward_delta_v=ff, tracking_delta_v=tdv,
        tracking_propellant_kg_m_s=float(np.dot(eq.masses, tdv)), tracking=tracking,
        kp=np.array(ctrl.kp), kd=np.array(ctrl.kd), control_period=control_period,
        duration=duration, solution=solution)
