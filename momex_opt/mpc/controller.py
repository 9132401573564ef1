"""Model-predictive control of a momentum-exchange formation (issue 10).

:class:`MPCController` is an ordinary plug-in of :func:`momex_opt.sim.simulate` (run it
with ``control_period=dt``). At every sample it measures the Hill-frame state, solves
a QP on the linearized, ZOH-discretized model of Sec. III (:mod:`momex_opt.mpc.model`,
formulated in CasADi once, :mod:`momex_opt.mpc.qp`), and applies the first input.

Failure policy
--------------
Only a QP whose status is ``"solved"`` is applied. Any other status
(``"solved_inaccurate"``, ``"max_iter"``, ``"infeasible"``, ...,
:data:`~momex_opt.mpc.STATUSES`) is recorded in :attr:`MPCController.log` with
``fallback=True`` and the fallback acts instead:

* ``"shift"``: the next input of the last solved plan, while the plan lasts (H
  steps), then the LQR law;
* ``"lqr"``: the terminal LQR law ``u = -K x`` (python-control ``dlqr`` on the same
  scaled model and weights), clipped to the input bounds;
* ``"raise"``: :class:`~momex_opt.exceptions.SolveFailed` carrying the
  :class:`~momex_opt.mpc.solvers.QPResult`.

Bad input raises :class:`~momex_opt.exceptions.InputError` (or
:class:`~momex_opt.exceptions.DimensionError`) naming the field, in ``__init__``
before any solver is built; a simulation whose control period is not ``dt`` (or
whose thrust or force limits disagree with the controller's) is refused in
``setup``.
"""

import math

import numpy as np

import control

from .._validate import boolean, integer_value, real_array, real_scalar, shown
from ..exceptions import DimensionError, InputError, SolveFailed
from ..formation import Equilibrium
from ..sim.controllers import Command, Controller
from .log import MPCLog
from .model import build_model, state_vector
from .qp import INF, QPSpec, compile_qp, parameter_layout
from .solvers import (ABS_TOL_FACTOR, ABS_TOL_FLOOR, BACKENDS, QPResult,
                      check_solver_options)

COSTS = ("quadratic", "l1")
THRUST_NORMS = ("axis", "euclidean")
TERMINALS = ("lqr", "none")
FALLBACKS = ("shift", "lqr", "raise")
#: Largest horizon accepted (a larger QP is bad input, not a long wait).
MAX_HORIZON = 10_000
#: Largest thrust bound accepted, m/s^2 (0.1 g: formation-keeping thrusters give
#: 1e-6..1e-3 m/s^2; a larger bound is a unit error, and 1e305 overflows the scaling).
MAX_THRUST = 1.0
#: When the Riccati step fails, ``n dt`` below this (or above pi) is named as the cause.
DT_MIN_N = 1e-4
#: A failed LQR design with |sin(n dt)| at most this (n dt within ~1e-6 of a multiple
#: of pi) is refused as dt's doing: the held inputs' effect on the out-of-plane rates
#: goes as sin(n dt) (on the positions as 1 - cos(n dt), zero at even multiples); the
#: designs measured failing near pi were within ~1e-7 relative of it.
NEAR_PI_SIN = 1e-6
#: When the Riccati step fails, a scaled R with an eigenvalue spread, or a size against
#: Q, beyond this is named as the cause.
WEIGHT_RANGE = 1e12


def _choice(name, value, allowed):
    if not (isinstance(value, str) and value in allowed):
        raise InputError(f"{name} = {shown(value)!r}: must be one of {allowed}", field=name)
    return value


def _weight(name, value, size, definite):
    """A weight given as (size, size) or a diagonal (size,), symmetric, PSD or PD."""
    arr = real_array(name, value)
    if arr.ndim == 1:
        if arr.shape != (size,):
            raise DimensionError(f"{name} has shape {arr.shape}: expected ({size},) (a "
                                 f"diagonal) or ({size}, {size})", field=name)
        arr = np.diag(arr)
    elif arr.shape != (size, size):
        raise DimensionError(f"{name} has shape {arr.shape}: expected ({size}, {size}) or "
                             f"({size},) (a diagonal)", field=name)
    scale = float(np.abs(arr).max(initial=0.0))
    if not np.allclose(arr, arr.T, rtol=0.0, atol=1e-12 * scale):
        raise InputError(f"{name} is not symmetric (largest |{name} - {name}'| = "
                         f"{np.abs(arr - arr.T).max():.3g}): a weight must be symmetric",
                         field=name)
    arr = 0.5 * (arr + arr.T)
    lam = np.linalg.eigvalsh(arr)
    if definite and not lam[0] > 1e-12 * max(scale, np.finfo(float).tiny):
        raise InputError(f"{name} is not positive definite (smallest eigenvalue "
                         f"{lam[0]:.3g}): the input weight must be > 0", field=name)
    if not definite and lam[0] < -1e-12 * scale:
        raise InputError(f"{name} is not positive semidefinite (smallest eigenvalue "
                         f"{lam[0]:.3g}): the state weight must be >= 0", field=name)
    return arr


def _close(a, b, rtol=1e-12):
    """Equal within round-off: ``|a - b| <= rtol max(|a|, |b|)`` element by element."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and bool(np.all(np.abs(a - b) <= rtol * np.maximum(
        np.abs(a), np.abs(b))))


def _equilibrium_differences(eq, mine):
    """What differs between the simulated equilibrium ``eq`` and the controller's
    ``mine``: a list of short statements, empty if they agree (within round-off)."""
    if eq is mine:
        return []
    if (eq.nsats, eq.nlinks) != (mine.nsats, mine.nlinks):
        return [f"{eq.nsats} satellites and {eq.nlinks} links, the MPC's {mine.nsats} and "
                f"{mine.nlinks}"]
    out = []
    for name, a, b in (("positions", eq.positions, mine.positions),
                       ("masses", eq.masses, mine.masses),
                       ("orbit radius", eq.orbit.radius, mine.orbit.radius),
                       ("orbit mu", eq.orbit.mu, mine.orbit.mu)):
        if not _close(a, b):
            out.append(f"{name} {np.asarray(a).tolist()} vs the MPC's {np.asarray(b).tolist()}")
    if not np.array_equal(np.asarray(eq.links), np.asarray(mine.links)):
        out.append(f"links {np.asarray(eq.links).tolist()} vs the MPC's "
                   f"{np.asarray(mine.links).tolist()}")
    elif not np.allclose(eq.alpha, mine.alpha, rtol=1e-12,
                         atol=1e-12 * max(np.abs(mine.alpha).max(initial=0.0), 1e-300)):
        out.append(f"alpha {np.asarray(eq.alpha).tolist()} N vs the MPC's "
                   f"{np.asarray(mine.alpha).tolist()} N")
    return out


class MPCController(Controller):
    """Linear MPC on the Hill model, solved by OSQP at every control sample.

    At each sample ``t`` it solves, in the scaled units of :mod:`momex_opt.mpc.model`::

        min  sum_{k<H} |x_k - r_k|_Q^2 + phi(u_k - v_k) + |x_H - r_H|_P^2 (+ penalties)
        s.t. x_0 = x(t),  x_{k+1} = A x_k + B u_k,  input bounds

    (``r``, ``v``: the state and feedforward reference, zero by default) and applies
    ``u_0`` for one period.

    Parameters
    ----------
    equilibrium : Equilibrium
        Formation to hold; the state is the deviation from it (module
        :mod:`momex_opt.mpc.model`: in-plane 4N states then out-of-plane 2N).
    dt : float
        Sample period, s (> 0): the ZOH period of the model; the simulation must run
        with ``control_period=dt``.
    horizon : int
        Prediction horizon H, steps (>= 1; default 50).
    Q : array_like, shape (6N, 6N) or (6N,), optional
        State weight in SI (per m^2, per (m/s)^2), symmetric PSD. Default: identity in
        scaled units, ``diag(1 / Sx^2)``.
    R : array_like, shape (nu, nu) or (nu,), optional
        Input weight in SI (per (m/s^2)^2, per N^2), symmetric PD; nu = 3N (thrust) or
        2N + L (with ``alpha_control``). Default: identity in scaled units.
    cost : {"quadratic", "l1"}
        ``"l1"``: the thrust is charged ``sum_j w_j |u_j - v_j|`` (propellant),
        reformulated exactly with slacks ``s >= |u - v|``, plus the quadratic
        ``l1_regularization * R`` on the thrust inputs (so the QP has a unique solution
        and OSQP a well-conditioned KKT system; with the default 1e-2 it changes the
        marginal cost of a thrust at the bound by 1 %).
    thrust_max : float, optional
        Thrust bound, m/s^2 (> 0, <= ``MAX_THRUST`` = 1 m/s^2). With
        ``thrust_norm="axis"`` each component; with ``"euclidean"`` the norm of each
        satellite's thrust vector (an inscribed ``POLYGON_SIDES``-gon on (u_x, u_y);
        with z thrust the bound is split,
        ``T/sqrt 2`` in-plane and on ``|u_z|``). None: the run's ``max_thrust`` if it
        has one (see ``setup``), else unbounded.
    thrust_norm : {"axis", "euclidean"}
    deadband : float, optional
        Half-width of a soft box on the thrust-controlled positions, m (> 0). Inside it
        the stage cost of the thrust-controlled states is zero; leaving it is charged
        ``deadband_weight`` per scaled unit of violation (an exact L1 penalty), so the
        thrusters rest while the formation stays inside.
    terminal : {"lqr", "none"}
        Terminal cost: the discrete Riccati solution of (A, B, Q, R) (python-control
        ``dlqr``), or none (the string ``"none"``; Python's None is refused).
    alpha_control : bool
        Move z by the link forces (``alpha = alpha* + d alpha``, 0 <= alpha <= alpha_max)
        instead of z thrust. Refused when no link can move z (no links, or links with
        no out-of-plane component, e.g. along-track with alpha* = 0).
    alpha_max : float or array_like, shape (L,), optional
        Upper force limit, N (>= the equilibrium's forces); only with ``alpha_control``.
        None: the run's ``max_alpha`` if any, else unbounded above.
    reference : array_like, optional
        Trajectory to track, sampled at ``t0 + k dt`` (held at its last sample): the
        states ``(K, 6N)`` (SI deviations, this module's order) or Hill states
        ``(K, N, 6)`` (like ``SimulationResult.hill``), or a pair ``(states, inputs)``
        with the feedforward inputs ``(K, nu)`` (SI) or None.
    solver : {"osqp", "casadi"}
        osqp's own API with ``update`` (default; measured faster, docs/mpc.md) or the
        CasADi conic interface to OSQP.
    solver_options : dict, optional
        OSQP settings, over :data:`~momex_opt.mpc.solvers.DEFAULT_OSQP_OPTIONS`
        (``{"max_iter": 1}`` forces a failure, for tests). Each key must be one of
        :data:`~momex_opt.mpc.solvers.OSQP_SETTINGS`, with its type and range (with
        ``solver="casadi"``, not one of ``CASADI_UNSUPPORTED``).
    fallback : {"shift", "lqr", "raise"}
        What acts when a QP is not solved (module docstring).
    l1_weight : float or array_like, optional
        With ``cost="l1"``: weight of ``|u_j|`` per scaled unit of thrust (scaled
        units, >= 0). Default ``2 R_s,jj u_ref`` with ``u_ref`` the scaled thrust bound
        (or ``1e-3`` unbounded): the marginal cost of the quadratic cost at the bound.
    l1_regularization : float
        Factor of ``R`` kept on the thrust with ``cost="l1"`` (> 0, default 1e-2).
    deadband_weight : float
        Exact-penalty weight of the deadband (> 0, scaled units, default 1; measured on
        the Eq. (45) case: 1e3 and 0.1 leave OSQP with inaccurate or unsolved steps).
    name : str
        Key of this controller's log in ``SimulationResult.controller_logs``.

    Attributes
    ----------
    log : MPCLog
        Per-step record of the current (last) run.
    K : ndarray, shape (nu, 6N)
        The LQR gain in SI (``u = -K x``), used by the fallback.
    model, qp : ScaledModel, CompiledQP

    Raises
    ------
    InputError, DimensionError
        Bad input (each names its field), before any solver is built.
    """

    def __init__(self, equilibrium, dt, horizon=50, Q=None, R=None, cost="quadratic",
                 thrust_max=None, thrust_norm="axis", deadband=None, terminal="lqr",
                 alpha_control=False, alpha_max=None, reference=None, solver="osqp",
                 solver_options=None, fallback="shift", l1_weight=None,
                 l1_regularization=1e-2, deadband_weight=1.0, name="mpc"):
        if not isinstance(equilibrium, Equilibrium):
            raise InputError(f"equilibrium = {shown(equilibrium)!r}: must be an Equilibrium",
                             field="equilibrium")
        eq = self.equilibrium = equilibrium
        self.dt = real_scalar("dt", dt, positive=True)
        if eq.n * self.dt > math.pi:
            # slower than two samples per orbit (Nyquist for the orbital rate n): the
            # sampled model aliases the orbital modes. Such designs were built, every QP
            # reported solved, and the simulated formation diverged (1.3 periods a step)
            raise InputError(f"dt = {self.dt!r} s is longer than half the orbital period, "
                             f"pi / n = {math.pi / eq.n!r} s (the period is "
                             f"{eq.orbit.period:.6g} s; n dt = {eq.n * self.dt!r} > pi): "
                             f"the sampled model aliases the orbital modes", field="dt")
        h = integer_value(horizon)
        if h is None:
            raise InputError(f"horizon = {shown(horizon)!r}: must be an integer >= 1",
                             field="horizon")
        if not 1 <= h <= MAX_HORIZON:
            raise InputError(f"horizon = {shown(horizon)}: must be in 1..{MAX_HORIZON}",
                             field="horizon")
        self.horizon = h
        self.cost = _choice("cost", cost, COSTS)
        self.thrust_norm = _choice("thrust_norm", thrust_norm, THRUST_NORMS)
        self.terminal = _choice("terminal", terminal, TERMINALS)
        self.fallback = _choice("fallback", fallback, FALLBACKS)
        self.solver = _choice("solver", solver, tuple(BACKENDS))
        self.alpha_control = boolean("alpha_control", alpha_control)
        if not isinstance(name, str) or not name:
            raise InputError(f"name = {shown(name)!r}: must be a non-empty string", field="name")
        self.name = name
        N, L = eq.nsats, eq.nlinks
        self.nx = 6 * N
        self.nu = 2 * N + (L if self.alpha_control else N)
        self.thrust_max = None if thrust_max is None else real_scalar(
            "thrust_max", thrust_max, positive=True)
        if self.thrust_max is not None and self.thrust_max > MAX_THRUST:
            raise InputError(f"thrust_max = {self.thrust_max:g} m/s^2: must be <= "
                             f"{MAX_THRUST:g} m/s^2 (0.1 g, far above any formation-keeping "
                             f"thruster; None for no bound)", field="thrust_max")
        self.deadband = None if deadband is None else real_scalar("deadband", deadband,
                                                                   positive=True)
        self.alpha_max = self._check_alpha_max(alpha_max)
        self.solver_options = check_solver_options(solver_options, self.solver)
        self.l1_regularization = real_scalar("l1_regularization", l1_regularization,
                                             positive=True)
        self.deadband_weight = real_scalar("deadband_weight", deadband_weight, positive=True)
        self.model = build_model(eq, self.dt, self.alpha_control)
        if self.alpha_control:
            self._check_z_inputs()
        Sx, Su = self.model.Sx, self.model.Su
        self.Q = (np.diag(1.0 / Sx**2) if Q is None else _weight("Q", Q, self.nx, False))
        self.R = (np.diag(1.0 / Su**2) if R is None else _weight("R", R, self.nu, True))
        self._reference = self._check_reference(reference)
        self._l1_weight_in = None if l1_weight is None else real_array(
            "l1_weight", l1_weight, nonnegative=True)
        self._build()
        self.log = MPCLog()
        self._reset()

    # ------------------------------------------------------------------ checks
    def _check_alpha_max(self, alpha_max):
        if alpha_max is None:
            return None
        eq = self.equilibrium
        if not self.alpha_control:
            raise InputError("alpha_max is given but alpha_control is False: the limit "
                             "applies to forces the MPC commands", field="alpha_max")
        arr = real_array("alpha_max", alpha_max, nonnegative=True)
        if arr.ndim == 0:
            arr = np.full(eq.nlinks, float(arr))
        if arr.shape != (eq.nlinks,):
            raise DimensionError(f"alpha_max has shape {arr.shape}: expected a scalar or "
                                 f"({eq.nlinks},), one per link", field="alpha_max")
        low = arr < eq.alpha * (1 - 1e-12)
        if low.any():
            l = int(np.argmax(low))
            raise InputError(f"alpha_max[{l}] = {arr[l]:.6g} N is below the equilibrium's "
                             f"force {eq.alpha[l]:.6g} N on that link: the formation could "
                             f"not be held", field="alpha_max")
        return arr

    def _check_z_inputs(self):
        """With ``alpha_control``, some link force must move z (a nonzero column of the
        out-of-plane rows of B): with no links, or only links normal to z at the
        equilibrium (an along-track link, alpha* = 0), z would be uncontrollable.

        Read from the continuous-time B (the accelerations the forces give): the sampled
        B also vanishes at n dt = 2 k pi for any links (the held force's effect cancels
        over the step), which is dt's doing and is refused as such (``_lqr_failure``)."""
        from .model import continuous_matrices
        m, N = self.model, self.equilibrium.nsats
        _, B = continuous_matrices(self.equilibrium, True)
        B = B * (m.Su[None, :] / m.Sx[:, None])        # in the model's scaled units
        Bz = B[4 * N:, 2 * N:]
        if Bz.size == 0 or np.abs(Bz).max() <= 1e-12 * np.abs(B).max():
            raise InputError(f"alpha_control = True: no link can move z (the formation has "
                             f"{self.equilibrium.nlinks} links and none has an out-of-plane "
                             f"component at the equilibrium); use z thrust "
                             f"(alpha_control=False)", field="alpha_control")

    def _check_reference(self, reference):
        if reference is None:
            return None, None
        states, inputs = (reference if isinstance(reference, (tuple, list))
                          and len(reference) == 2 else (reference, None))
        xs = real_array("reference", states)
        N = self.equilibrium.nsats
        if xs.ndim == 3 and xs.shape[1:] == (N, 6):
            xs = state_vector(self.equilibrium, xs)
        elif not (xs.ndim == 2 and xs.shape[1] == self.nx and xs.shape[0] >= 1):
            raise DimensionError(f"reference states have shape {xs.shape}: expected (K, "
                                 f"{self.nx}) deviation states or (K, {N}, 6) Hill states",
                                 field="reference")
        us = None
        if inputs is not None:
            us = real_array("reference", inputs)
            if not (us.ndim == 2 and us.shape[1] == self.nu and us.shape[0] >= 1):
                raise DimensionError(f"reference inputs have shape {us.shape}: expected (K, "
                                     f"{self.nu})", field="reference")
        return xs, us

    # ------------------------------------------------------------------- build
    def _build(self):
        m = self.model
        Sx, Su = m.Sx, m.Su
        Qs = self.Q * np.outer(Sx, Sx)
        Rs = self.R * np.outer(Su, Su)
        try:
            Ks, Ps, _ = control.dlqr(m.A, m.B, Qs, Rs)
        except Exception as exc:
            raise self._lqr_failure(Qs, Rs, exc) from None
        # dlqr can return without raising on a nearly unstabilizable model (n dt near a
        # multiple of pi) with an indefinite P or a closed loop that grows: the terminal
        # cost would then be nonconvex (OSQP refused it with a bare exception). A loop
        # with modes *on* the unit circle is kept: with alpha_control the link forces
        # are internal and cannot move the centre of mass out of plane, a marginally
        # stable mode (|lambda| = 1 to a few ulps) that every such design has
        Ps = np.asarray(Ps, float)
        Ks = np.asarray(Ks, float)
        lo = float(np.linalg.eigvalsh(0.5 * (Ps + Ps.T)).min())
        rho = float(np.abs(np.linalg.eigvals(m.A - m.B @ Ks)).max())
        if not (np.all(np.isfinite(Ps)) and lo >= -1e-9 * max(np.abs(Ps).max(), 1e-300)
                and rho <= 1.0 + 1e-9):
            raise self._lqr_failure(Qs, Rs, RuntimeError(
                f"dlqr returned a Riccati solution with smallest eigenvalue {lo:.3g} and a "
                f"closed loop of spectral radius {rho:.6g}: not a stabilizing solution"))
        self._Ks = np.asarray(Ks)
        self.K = self._Ks * (Su[:, None] / Sx[None, :])
        thr = m.thrust_inputs
        self._bounds_scaled()
        l1w = None
        if self.cost == "l1":
            if self._l1_weight_in is None:
                uref = self._thr_scaled if self._thr_scaled is not None else 1e-3
                l1w = 2.0 * np.diag(Rs)[thr] * uref
            else:
                l1w = np.broadcast_to(self._l1_weight_in, thr.shape).astype(float) \
                    if self._l1_weight_in.ndim <= 1 and self._l1_weight_in.size in (1, thr.size) \
                    else None
                if l1w is None:
                    raise DimensionError(f"l1_weight has shape {self._l1_weight_in.shape}: "
                                         f"expected a scalar or ({thr.size},)",
                                         field="l1_weight")
        N = m.nsats
        free = np.arange(4 * N) if self.alpha_control else np.arange(6 * N)
        self.spec = QPSpec(A=m.A, B=m.B, horizon=self.horizon, Q=Qs, R=Rs,
                           P=np.asarray(Ps) if self.terminal == "lqr" else None, thrust=thr,
                           nsats=N, thrust_norm=self.thrust_norm, l1_weight=l1w,
                           l1_regularization=self.l1_regularization,
                           deadband=None if self.deadband is None
                           else self.deadband / self.equilibrium.length_scale,
                           deadband_states=m.thrust_position_states(), free_states=free,
                           deadband_weight=self.deadband_weight)
        self.qp = compile_qp(self.spec)
        self.layout = parameter_layout(self.nx, self.nu, self.horizon)
        self._new_backend()

    def _new_backend(self):
        """A fresh solver (OSQP keeps its last iterate, rho and settings between solves)."""
        self.backend = BACKENDS[self.solver](self.qp, self.solver_options)
        self._backend_used = False

    def _lqr_failure(self, Qs, Rs, exc):
        """The InputError for a failed ``dlqr``, naming the likely cause: ``dt`` far from
        the orbital time scale 1/n or at half the orbital period, then a badly conditioned
        or badly scaled ``R`` (scaled units), else ``Q``."""
        eq, dt = self.equilibrium, self.dt
        ndt = eq.n * dt
        detail = f"the LQR problem of (A, B, Q, R) has no stabilizing solution ({exc})"
        if ndt < DT_MIN_N:
            return InputError(f"dt = {dt:g} s is too short against the orbital time scale "
                              f"1/n = {1 / eq.n:.4g} s (n dt = {ndt:.3g} < {DT_MIN_N:g}): the "
                              f"discrete model is nearly the identity; {detail}",
                              field="dt")
        k = round(ndt / math.pi)
        if k >= 1 and abs(math.sin(ndt)) <= NEAR_PI_SIN:
            what = ("half the orbital period" if k == 1 else
                    f"{k} half orbital periods")
            return InputError(f"dt = {dt!r} s is {what} (the period is {eq.orbit.period:.6g} s) "
                              f"to within "
                              f"{abs(ndt / (k * math.pi) - 1):.1e} relative (n dt = {ndt!r}, "
                              f"sin(n dt) = {math.sin(ndt):.1e}): over such a step the held "
                              f"inputs (nearly) cancel on the out-of-plane motion, a mode no "
                              f"input moves and no weights can stabilize; use another dt; "
                              f"{detail}", field="dt")
        if ndt > math.pi:
            return InputError(f"dt = {dt:g} s is longer than half the orbital period "
                              f"{eq.orbit.period:.6g} s (n dt = {ndt:.3g} > pi): the sampled "
                              f"model aliases the orbital modes; {detail}", field="dt")
        r = np.linalg.eigvalsh(Rs)
        q = float(np.abs(np.linalg.eigvalsh(Qs)).max())
        if r[-1] / r[0] > WEIGHT_RANGE:
            return InputError(f"R is ill-conditioned (eigenvalues {r[0]:.3g}..{r[-1]:.3g} in "
                              f"scaled units, ratio above {WEIGHT_RANGE:g}); {detail}",
                              field="R")
        if q > 0 and not 1 / WEIGHT_RANGE <= r[-1] / q <= WEIGHT_RANGE:
            return InputError(f"R is {r[-1] / q:.3g} times Q in scaled units (outside "
                              f"1/{WEIGHT_RANGE:g}..{WEIGHT_RANGE:g}): the weights are badly "
                              f"scaled against each other; {detail}", field="R")
        return InputError(f"Q: {detail}; the unstable in-plane modes must be seen by Q",
                          field="Q")

    def _bounds_scaled(self, thrust_max=None, alpha_max=None):
        """Scaled input bounds ``(ulo, uhi, radius)`` from the thrust and force limits."""
        m, eq = self.model, self.equilibrium
        N = m.nsats
        T = self.thrust_max if thrust_max is None else thrust_max
        amax = self.alpha_max if alpha_max is None else alpha_max
        ulo, uhi = np.full(self.nu, -INF), np.full(self.nu, INF)
        radius = INF
        acc = m.Su[0]
        self._thr_scaled = None if T is None else T / acc
        if T is not None:
            if self.thrust_norm == "axis":
                ulo[m.thrust_inputs], uhi[m.thrust_inputs] = -T / acc, T / acc
            else:
                split = 1.0 if self.alpha_control else 1.0 / math.sqrt(2.0)
                radius = split * T / acc
                if not self.alpha_control:
                    ulo[2 * N:3 * N], uhi[2 * N:3 * N] = -radius, radius
        if self.alpha_control:
            F = eq.force_scale
            ulo[2 * N:] = -eq.alpha / F
            if amax is not None:
                uhi[2 * N:] = (amax - eq.alpha) / F
        self._ulo, self._uhi, self._radius = ulo, uhi, radius
        return ulo, uhi, radius

    # ------------------------------------------------------------------- setup
    def setup(self, context):
        """Check the run against the controller and start a new log, with a fresh
        solver (no iterate, rho or warm start of a previous run is carried over, so
        identical runs give identical results).

        Raises
        ------
        InputError
            ``control_period`` is None or not ``dt`` (field ``control_period``); another
            formation (``equilibrium``: positions, masses, orbit radius and mu, links and
            alpha are compared, within round-off, and the message names what differs); a
            thrust bound the run's ``max_thrust`` would
            cut (``thrust_max``); a force limit above the run's ``max_alpha``
            (``alpha_max``); a run's ``max_alpha`` below the equilibrium's forces, with
            or without ``alpha_control`` (``max_alpha``).
        """
        cp = context.control_period
        if cp is None or abs(cp - self.dt) > 1e-9 * self.dt:
            raise InputError(f"control_period = {cp!r} s: the MPC is a discrete-time law "
                             f"with dt = {self.dt:g} s; run simulate(..., control_period="
                             f"{self.dt:g})", field="control_period")
        differs = _equilibrium_differences(context.equilibrium, self.equilibrium)
        if differs:
            raise InputError(f"equilibrium: the simulated formation is not the one the MPC "
                             f"was built for ({'; '.join(differs)})", field="equilibrium")
        T = self._check_thrust(context.max_thrust)
        A = self._check_alpha(context.max_alpha)
        self._bounds_scaled(T, A)
        if self._backend_used:    # a second run starts cold, like the first
            self._new_backend()
        self.log = MPCLog()
        self._reset()
        self.t0 = float(context.t0)
        return super().setup(context)

    def _check_thrust(self, max_thrust):
        if max_thrust is None:
            return None
        k = 2 if self.alpha_control else 3
        if self.thrust_max is None:       # adopt the run's bound, as a norm
            return max_thrust if self.thrust_norm == "euclidean" else max_thrust / math.sqrt(k)
        norm = self.thrust_max * (1.0 if self.thrust_norm == "euclidean" else math.sqrt(k))
        if norm > max_thrust * (1 + 1e-9):
            raise InputError(f"thrust_max = {self.thrust_max:g} m/s^2 ({self.thrust_norm}) "
                             f"allows thrust vectors of norm {norm:g} m/s^2, above the run's "
                             f"max_thrust = {max_thrust:g} m/s^2, which would cut them: use "
                             f"thrust_norm='euclidean' or a smaller thrust_max",
                             field="thrust_max")
        return None

    def _check_alpha(self, max_alpha):
        if max_alpha is None:
            return None
        eq = self.equilibrium
        run = np.broadcast_to(np.asarray(max_alpha, dtype=float), (eq.nlinks,))
        if (run < eq.alpha * (1 - 1e-12)).any():
            why = ("" if self.alpha_control else ": the simulator would clip the nominal "
                   "forces the MPC's model holds constant (alpha_control=False), so the "
                   "model would be wrong")
            raise InputError(f"max_alpha = {max_alpha!r} N is below the equilibrium's "
                             f"forces {eq.alpha.tolist()} N{why}", field="max_alpha")
        if not self.alpha_control:
            return None
        if self.alpha_max is None:
            return np.array(run)
        if (self.alpha_max > run * (1 + 1e-12)).any():
            raise InputError(f"alpha_max = {self.alpha_max.tolist()} N exceeds the run's "
                             f"max_alpha = {max_alpha!r} N, which would clip the planned "
                             f"forces", field="alpha_max")
        return None

    def _reset(self):
        self._plan = None          # SI inputs of the last solved plan, shape (H, nu)
        self._plan_age = 0
        self._warm = None          # (w, y) for the next warm start
        self.t0 = 0.0
        self.last_result = None

    # ----------------------------------------------------------------- control
    def parameters(self, x, k):
        """Scaled parameter vector of the QP at step index ``k`` for SI state ``x``."""
        lay, m, H = self.layout, self.model, self.horizon
        p = np.empty(lay["size"])
        p[lay["x0"]] = x / m.Sx
        xr, ur = self._reference
        if xr is None:
            p[lay["xref"]] = 0.0
        else:
            idx = np.minimum(np.arange(k, k + H + 1), xr.shape[0] - 1)
            p[lay["xref"]] = (xr[idx] / m.Sx).ravel()
        if ur is None:
            p[lay["uref"]] = 0.0
        else:
            idx = np.minimum(np.arange(k, k + H), ur.shape[0] - 1)
            p[lay["uref"]] = (ur[idx] / m.Su).ravel()
        p[lay["ulo"]], p[lay["uhi"]] = self._ulo, self._uhi
        p[lay["radius"]] = self._radius
        return p

    def solve(self, x, k=0):
        """Solve the QP for SI state ``x`` (6N,) at step ``k``; no fallback, no log.

        A non-finite state, or QP data that is not finite or has ``l > u``, is not
        handed to the solver: the result has status ``"numerical_error"`` (so the
        fallback acts in ``command``) and a message naming the entry.

        Returns
        -------
        QPResult
        """
        x = np.asarray(x, dtype=float)
        if not np.isfinite(x).all():
            i = int(np.flatnonzero(~np.isfinite(x))[0])
            return QPResult("numerical_error", None, None, 0, float("nan"), 0.0,
                            f"the measured state x[{i}] = {float(x[i])!r} is not finite")
        p = self.parameters(x, k)
        l, u = self.qp.bounds(p)
        w0, y0 = self._warm if self._warm is not None else (None, None)
        eps_abs = None
        if "eps_abs" not in self.solver_options and self.solver == "osqp":
            lay = self.layout
            size = max(np.abs(p[lay["x0"]]).max(), np.abs(p[lay["xref"]]).max(), ABS_TOL_FLOOR)
            eps_abs = ABS_TOL_FACTOR * size
        self._backend_used = True
        return self.backend.solve(self.qp.q(p), l, u, w0, y0, eps_abs)

    def first_input(self, result):
        """The first input ``u_0`` (SI, shape (nu,)) of a solved QP, projected onto the
        input bounds (OSQP meets its constraints only to its tolerance, relative 1e-4;
        the projection moves the input by no more than that)."""
        return self._clip(self.qp.inputs(result.w)[0].copy()) * self.model.Su

    def lqr_input(self, x):
        """The fallback law ``-K x`` (SI), clipped to the input bounds."""
        us = -(self._Ks @ (x / self.model.Sx))
        return self._clip(us) * self.model.Su

    def _clip(self, us):
        us = np.clip(us, np.maximum(self._ulo, -INF), np.minimum(self._uhi, INF))
        if self.thrust_norm == "euclidean" and self._radius < INF:
            N = self.model.nsats
            xy = us[:2 * N].reshape(N, 2)
            mag = np.linalg.norm(xy, axis=1)
            lim = self._radius
            over = mag > lim
            xy[over] *= (lim / mag[over])[:, None]
            us[:2 * N] = xy.ravel()
        return us

    def _shift(self, w):
        """The solution shifted by one step (last state, input and slack repeated)."""
        qp, H = self.qp, self.horizon
        nx = qp.nx
        out = w.copy()
        X = w[:(H + 1) * nx].reshape(H + 1, nx)
        out[:H * nx] = X[1:].ravel()
        for start, width in self._blocks((H + 1) * nx):
            blk = w[start:start + width * H].reshape(H, width)
            shifted = np.vstack([blk[1:], blk[-1:]])
            out[start:start + width * H] = shifted.ravel()
        return out

    def _blocks(self, off):
        """(start, width) of the per-step blocks after the states: inputs, slacks."""
        spec, H = self.spec, self.horizon
        blocks = [(off, spec.nu)]
        off += spec.nu * H
        if spec.l1_weight is not None:
            blocks.append((off, len(spec.thrust)))
            off += len(spec.thrust) * H
        if spec.deadband is not None:
            blocks.append((off, len(spec.deadband_states)))
        return blocks

    def command(self, t, hill):
        """Solve at time ``t`` (s) from Hill states ``hill`` (N, 6); apply ``u_0``.

        Returns
        -------
        Command
            Thrust (N, 3), m/s^2, and, with ``alpha_control``, the forces (L,), N.
        """
        x = state_vector(self.equilibrium, hill)
        k = max(0, int(round((float(t) - self.t0) / self.dt)))
        res = self.solve(x, k)
        self.last_result = res
        if res.success:
            u = self.first_input(res)
            self._plan = np.array([self._clip(us) for us in self.qp.inputs(res.w)]) \
                * self.model.Su
            self._plan_age = 0
            self._warm = (self._shift(res.w), res.y)
            action = "mpc"
        else:
            if self.fallback == "raise":
                self.log.append(t=float(t), solve_time=res.solve_time, status=res.status,
                                iterations=res.iterations, fallback=True,
                                objective=float("nan"), action="raise")
                raise SolveFailed(f"MPC QP at t = {float(t):.6g} s not solved: status "
                                  f"{res.status!r} ({res.message})", result=res)
            self._plan_age += 1
            if self.fallback == "shift" and self._plan is not None \
                    and self._plan_age < self.horizon:
                u, action = self._plan[self._plan_age].copy(), "shift"
            else:
                u, action = self.lqr_input(x), "lqr"
            if self._warm is not None:
                self._warm = (self._shift(self._warm[0]), self._warm[1])
        self.log.append(t=float(t), solve_time=res.solve_time, status=res.status,
                        iterations=res.iterations, fallback=not res.success,
                        objective=res.objective, action=action)
        return self._command(u)

    def _command(self, u):
        N = self.model.nsats
        thrust = np.zeros((N, 3))
        thrust[:, :2] = u[:2 * N].reshape(N, 2)
        alpha = None
        if self.alpha_control:
            alpha = np.asarray(self.equilibrium.alpha) + u[2 * N:]
        else:
            thrust[:, 2] = u[2 * N:3 * N]
        return Command(thrust=thrust, alpha=alpha)
