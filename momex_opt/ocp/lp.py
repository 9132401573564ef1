"""The frozen-stiffness linear program in cvxpy: the convex cross-check of the optimizer.

With each beam's direction ``e_l`` and in-plane stiffness ``alpha0_l / |r0_l|`` frozen
at the start (``dynamics="frozen"`` of
:class:`~momex_opt.ocp.ReconfigurationProblem`), the force of link l = (i, j) is

    alpha_l e_l + alpha0_l / |r0_l| (I - e_l e_l^T) (r_i - r_j - r0_l),

linear in the state and the controls, so the Hill equations Eq. (1)-(2) become
``x' = A x + B u + c`` and the minimum-propellant problem is a linear program (thrust
norm ``"axis"``) or a second-order cone program (``"l2"``). This module builds that
model **on its own** (numpy, SI, from the formation; it does not read
:mod:`momex_opt.ocp.models`), discretizes it exactly under zero-order hold (``expm``
of the augmented matrix ``[[A, B, c], [0, 0, 0]] dt``), and solves the problem in
cvxpy with HiGHS or Clarabel. The sequential convex programming solver, run on the
same problem with ``dynamics="frozen"`` (RK4 transcription), must reach the same
optimum (``tests/test_ocp_lp.py``); ``docs/reconfiguration.md`` reports both and how
far the exact-dynamics optimum moves from it.

The norms are reformulated exactly with slacks: ``|a| <= s`` per axis (``"axis"``),
``||a_i|| <= s_i`` per satellite (``"l2"``), objective ``dt sum_k sum_i w_i s_ik``.
Distance constraints (``min_distance``, ``beam_clearance``) are nonconvex and are not
part of this program.

Solver scaling
--------------
The variables are scaled by an explicit, invertible map before cvxpy sees them:
lengths by ``ell`` (the formation's length scale), time by ``1/n``, forces by
``m_ref ell n^2``, thrust accelerations by ``ell / duration^2`` (at most ``ell n^2``);
SI values in, SI values out.
"""

import time
from dataclasses import dataclass, field
from typing import Optional

import numpy as np
from scipy.linalg import expm

from ..exceptions import InputError, SolveFailed
from ..status import SolveStatus, from_solver

#: Solvers accepted by :func:`frozen_lp` (cvxpy names).
SOLVERS = ("HIGHS", "CLARABEL")
#: Default solver settings. HiGHS drops matrix entries below ``small_matrix_value``
#: (default 1e-9) as zeros: entries of the discretized map that small exist (slow
#: couplings over short intervals), and with them dropped HiGHS solved another program,
#: 1.4e-7 (relative) above Clarabel's optimum on the five-craft chain; at 1e-12 the two
#: agree to 1.2e-10. Its interior-point method is 7x faster here than the simplex that
#: cvxpy would pick. Clarabel at 1e-9 (at 1e-10 the "l2" cone program ends optimal_inaccurate).
SOLVER_DEFAULTS = {
    "HIGHS": {"highs_options": {"solver": "ipm"}, "small_matrix_value": 1e-12,
              "primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10,
              "ipm_optimality_tolerance": 1e-12},
    "CLARABEL": {"tol_gap_abs": 1e-9, "tol_gap_rel": 1e-9, "tol_feas": 1e-9},
}


@dataclass(frozen=True)
class FrozenLPResult:
    """Result of :func:`frozen_lp` (SI units).

    Attributes
    ----------
    success : bool
        ``status is SolveStatus.SOLVED``. Otherwise ``hill``, ``alpha``, ``thrust``
        are None and ``objective`` is nan: a non-optimal solve is not a solution.
    status : SolveStatus
        ``from_solver("cvxpy", problem.status)``.
    message : str
        The solver's own status word.
    solver : str
    objective : float
        Recomputed from ``thrust``, in ``problem.objective_unit()``.
    solver_objective : float
        The optimal value cvxpy reports, converted to the same unit.
    t : ndarray, shape (K+1,)
    hill : ndarray, shape (K+1, N, 6)
        Node states, m and m/s, of the frozen linear model.
    alpha : ndarray, shape (K, L)
        Exchange forces, N.
    thrust : ndarray, shape (K, N, 3)
        Thrust accelerations, m/s^2, Hill axes.
    solve_time : float
        Wall time of the whole call (model, discretization, cvxpy compile, solve), s.
    solver_time : float or None
        The solver's own time, s, when cvxpy reports it.
    """

    success: bool
    status: SolveStatus
    message: str
    solver: str
    objective: float
    solver_objective: float
    t: np.ndarray
    hill: Optional[np.ndarray]
    alpha: Optional[np.ndarray]
    thrust: Optional[np.ndarray]
    solve_time: float
    solver_time: Optional[float] = None
    stats: dict = field(default_factory=dict, repr=False)


def _units(problem):
    """(ell, n, m_ref): length, inverse time and mass units of the solver scaling."""
    ell = max(problem.start.length_scale, problem.target.length_scale,
              float(np.abs(problem.initial_deviation[:, :3]).max(initial=0.0)), 1e-3)
    return ell, problem.n, float(np.max(problem.start.masses))


def _thrust_unit(problem, ell, n):
    """Thrust unit: ``ell / duration^2`` (what moves the formation by ``ell`` in the
    manoeuvre time), at most ``ell n^2``. Thrust is small next to ``ell n^2`` in slow
    manoeuvres: in ``ell n^2`` the scaled objective of a one-orbit case is ~1e-2, and
    absolute solver tolerances of 1e-8 leave 1e-6 of it undetermined."""
    tau = n * problem.duration
    return ell * n * n / max(1.0, tau * tau)


def frozen_model(problem):
    """Continuous frozen-stiffness model ``x' = A x + B u + c`` in SI.

    State ``x = hill.ravel()`` (6N,), control ``u = [alpha (L), thrust.ravel() (3N)]``.
    Directions and stiffness are frozen at ``problem.initial_state()`` with the forces
    ``problem.start.alpha``.

    Parameters
    ----------
    problem : ReconfigurationProblem

    Returns
    -------
    A : ndarray, shape (6N, 6N)
    B : ndarray, shape (6N, L + 3N)
    c : ndarray, shape (6N,)

    References
    ----------
    Eq. (1)-(2): ``x'' = 3 n^2 x + 2 n y' + a_x``, ``y'' = -2 n x' + a_y``,
    ``z'' = -n^2 z + a_z``.
    """
    eq = problem.start
    N, L, n = eq.nsats, eq.nlinks, eq.n
    m = np.asarray(eq.masses, dtype=float)
    nx, nu = 6 * N, L + 3 * N
    A = np.zeros((nx, nx))
    B = np.zeros((nx, nu))
    c = np.zeros(nx)
    grav = np.diag([3 * n * n, 0.0, -n * n])
    cor = np.array([[0.0, 2 * n, 0.0], [-2 * n, 0.0, 0.0], [0.0, 0.0, 0.0]])
    pos = lambda i: slice(6 * i, 6 * i + 3)
    vel = lambda i: slice(6 * i + 3, 6 * i + 6)
    for i in range(N):
        A[pos(i), vel(i)] = np.eye(3)
        A[vel(i), pos(i)] = grav
        A[vel(i), vel(i)] = cor
        B[vel(i), L + 3 * i:L + 3 * i + 3] = np.eye(3)
    p0 = problem.initial_state()[:, :3]
    for l, (i, j) in enumerate(np.asarray(eq.links)):
        r0 = p0[i] - p0[j]
        d0 = float(np.linalg.norm(r0))
        e = r0 / d0
        KP = float(eq.alpha[l]) / d0 * (np.eye(3) - np.outer(e, e))
        # force on i: alpha_l e + KP (r_i - r_j - r0); on j the opposite
        for s, k in ((1.0, i), (-1.0, j)):
            A[vel(k), pos(i)] += s * KP / m[k]
            A[vel(k), pos(j)] -= s * KP / m[k]
            B[vel(k), l] += s * e / m[k]
            c[vel(k)] -= s * KP @ r0 / m[k]
    return A, B, c


def discretize(A, B, c, dt):
    """Exact zero-order-hold map ``x+ = Ad x + Bd u + cd`` over ``dt``.

    ``expm`` of the augmented matrix ``[[A, B, c], [0, 0, 0]] dt`` (Van Loan); its first
    block row is ``[Ad, Bd, cd]``.
    """
    nx, nu = B.shape
    M = np.zeros((nx + nu + 1, nx + nu + 1))
    M[:nx, :nx] = A
    M[:nx, nx:nx + nu] = B
    M[:nx, -1] = c
    E = expm(M * dt)
    return E[:nx, :nx], E[:nx, nx:nx + nu], E[:nx, -1]


def _euler_zoh(A, B, c, dt, steps=1):
    """Explicit Euler steps per interval (only for ``exact_zoh=False``, a test contrast)."""
    nx = A.shape[0]
    h = dt / steps
    Ad, Bd, cd = np.eye(nx), np.zeros_like(B), np.zeros(nx)
    F = np.eye(nx) + h * A
    for _ in range(steps):
        Ad, Bd, cd = F @ Ad, F @ Bd + h * B, F @ cd + h * c
    return Ad, Bd, cd


def frozen_lp(problem, solver="HIGHS", exact_zoh=True, ignore_distance=False, check=False,
              solver_options=None):
    """Minimum-propellant reconfiguration on the frozen-stiffness linear model, in cvxpy.

    Parameters
    ----------
    problem : ReconfigurationProblem
        Its ``dynamics`` is ignored: the program is always the frozen-stiffness model
        (the ``"frozen"`` semantics), built here independently.
    solver : {"HIGHS", "CLARABEL"}
        cvxpy solver. ``thrust_norm="l2"`` needs a cone solver: ``"CLARABEL"``.
    exact_zoh : bool
        True: exact zero-order-hold discretization (``expm``). False: one explicit Euler
        step per interval (a deliberately crude transcription, for contrast only).
    ignore_distance : bool
        Solve without ``min_distance`` / ``beam_clearance`` (nonconvex, not in the LP)
        instead of refusing the problem.
    check : bool
        Raise :class:`~momex_opt.exceptions.SolveFailed` (carrying the result) unless
        the solve is optimal.
    solver_options : dict, optional
        Passed to ``cvxpy.Problem.solve``, over :data:`SOLVER_DEFAULTS`.

    Returns
    -------
    FrozenLPResult

    Raises
    ------
    InputError
        ``problem`` is not a ReconfigurationProblem; an unknown solver; HiGHS with the
        ``"l2"`` norm; distance constraints set without ``ignore_distance``.
    """
    import cvxpy as cp

    from .problem import ReconfigurationProblem

    t0 = time.perf_counter()
    if not isinstance(problem, ReconfigurationProblem):
        raise InputError(f"problem is a {type(problem).__name__}: must be a "
                         f"ReconfigurationProblem", field="problem")
    if solver not in SOLVERS:
        raise InputError(f"solver = {solver!r}: must be one of {SOLVERS}", field="solver")
    if problem.thrust_norm == "l2" and solver == "HIGHS":
        raise InputError("solver = 'HIGHS' cannot solve thrust_norm = 'l2' (second-order "
                         "cones): use solver='CLARABEL'", field="solver")
    for name in ("min_distance", "beam_clearance"):
        if getattr(problem, name) is not None and not ignore_distance:
            raise InputError(f"{name} = {getattr(problem, name):g} m: distance constraints "
                             f"are nonconvex and not part of the frozen-stiffness LP; pass "
                             f"ignore_distance=True to solve without them", field=name)
    K, N, L = problem.intervals, problem.nsats, problem.nlinks
    dt = problem.dt
    ell, n, m_ref = _units(problem)
    speed, force = ell * n, m_ref * ell * n * n
    accel = _thrust_unit(problem, ell, n)
    A, B, c = frozen_model(problem)
    Ad, Bd, cd = discretize(A, B, c, dt) if exact_zoh else _euler_zoh(A, B, c, dt)
    # explicit scaling: x = Dx xs, u = Du us
    Dx = np.tile([ell] * 3 + [speed] * 3, N)
    Du = np.concatenate([np.full(L, force), np.full(3 * N, accel)])
    Ads = Ad * (Dx[None, :] / Dx[:, None])
    Bds = Bd * (Du[None, :] / Dx[:, None])
    cds = cd / Dx
    x0 = problem.initial_state().ravel() / Dx
    xf = problem.final_state().ravel() / Dx
    nx = 6 * N
    X = cp.Variable((K + 1, nx), name="x")
    T = cp.Variable((K, 3 * N), name="thrust")
    axis = problem.thrust_norm == "axis"
    S = cp.Variable((K, 3 * N if axis else N), name="slack", nonneg=True)
    w = np.asarray(problem.propellant_weights(), dtype=float)
    w_ref = float(w.max())
    wv = (np.repeat(w, 3) if axis else w) / w_ref * (dt * n)
    drive = T @ Bds[:, L:].T
    cons = [X[0] == x0, X[K] == xf]
    if L:
        Al = cp.Variable((K, L), name="alpha", nonneg=True)
        drive = drive + Al @ Bds[:, :L].T
        cons.append(Al[K - 1] == np.asarray(problem.target.alpha, float) / force)
        if problem.alpha_max is not None:
            cons.append(Al <= np.asarray(problem.alpha_max, float)[None, :] / force)
        if problem.alpha_rate_max is not None:
            r = np.asarray(problem.alpha_rate_max, float) * dt / force
            if K > 1:
                cons += [Al[1:] - Al[:-1] <= r[None, :], Al[:-1] - Al[1:] <= r[None, :]]
            # the first step, from start.alpha (held before t = 0)
            a0 = np.asarray(problem.start.alpha, float) / force
            cons += [Al[0] - a0 <= r, a0 - Al[0] <= r]
    cons.append(X[1:] == X[:-1] @ Ads.T + drive + np.tile(cds, (K, 1)))
    tmax = None if problem.thrust_max is None else problem.thrust_max / accel
    if axis:
        cons += [T <= S, -T <= S]
        if tmax is not None:
            cons += [T <= tmax, -T <= tmax]
    else:
        for i in range(N):
            nrm = cp.norm(T[:, 3 * i:3 * i + 3], 2, axis=1)
            cons.append(nrm <= S[:, i])
            if tmax is not None:
                cons.append(nrm <= tmax)
    prob = cp.Problem(cp.Minimize(cp.sum(S @ wv)), cons)
    raw, solver_time, stats = None, None, {}
    try:
        prob.solve(solver=solver, **{**SOLVER_DEFAULTS[solver], **dict(solver_options or {})})
        raw = prob.status
    except cp.error.SolverError as exc:
        raw = "solver_error"
        stats["error"] = str(exc)
    status = from_solver("cvxpy", raw)
    if prob.solver_stats is not None:
        solver_time = prob.solver_stats.solve_time
        stats.update(iterations=prob.solver_stats.num_iters,
                     solver_name=prob.solver_stats.solver_name)
    tgrid = np.linspace(0.0, problem.duration, K + 1)
    unit = w_ref * accel / n          # objective unit of the scaled program
    if not status.ok or X.value is None:
        res = FrozenLPResult(success=False, status=status if not status.ok else
                             SolveStatus.UNKNOWN, message=f"cvxpy {solver}: {raw}",
                             solver=solver, objective=float("nan"),
                             solver_objective=float("nan"), t=tgrid, hill=None, alpha=None,
                             thrust=None, solve_time=time.perf_counter() - t0,
                             solver_time=solver_time, stats=stats)
        if check:
            raise SolveFailed(f"frozen-stiffness LP not solved: {res.message}", result=res)
        return res
    hill = (X.value * Dx[None, :]).reshape(K + 1, N, 6)
    alpha = (np.maximum(Al.value, 0.0) * force if L else np.zeros((K, 0)))
    thrust = (T.value * accel).reshape(K, N, 3)
    norms = np.abs(thrust).sum(axis=2) if axis else np.linalg.norm(thrust, axis=2)
    objective = float((w[None, :] * norms).sum() * dt)
    return FrozenLPResult(success=True, status=status, message=f"cvxpy {solver}: {raw}",
                          solver=solver, objective=objective,
                          solver_objective=float(prob.value) * unit, t=tgrid, hill=hill,
                          alpha=alpha, thrust=thrust, solve_time=time.perf_counter() - t0,
                          solver_time=solver_time, stats=stats)
