"""A certificate of infeasibility: the thrust the centre of mass needs.

The exchange forces are internal: ``u_ij`` acts on satellite i and ``-u_ij`` on j, so
they cancel in the mass-weighted sum, and the centre of mass of the formation moves as a
single free body under Hill's equations (Eq. (1) of the paper, Clohessy-Wiltshire),
driven only by the mass-weighted mean thrust ``c = sum_i m_i a_i / M``. Whatever the
exchange forces do, the centre of mass must go from its start state (the start
positions at rest plus ``initial_deviation``) to the target's centre of mass at rest in
``duration`` seconds, with ``c`` held on the same intervals as the controls.

With thrusters bounded per axis (``|a_i| <= thrust_max`` on each Hill axis) the mean
thrust is bounded the same way, and every mean thrust within the bound is reachable
(all satellites thrust alike), so the smallest bound that moves the centre of mass,

    t* = min max_k ||c_k||   subject to   x_K = A^K x_0 + sum_k A^(K-1-k) B c_k = x_f,

(``||.||`` the infinity norm for ``thrust_norm="axis"``, the Euclidean norm for
``"l2"``) is a necessary condition: ``thrust_max < t*`` proves the reconfiguration
infeasible, for every exchange-force history. It is exact for the ``"hill"`` and
``"frozen"`` models (both linear in the centre of mass); the ``"nonlinear"`` model's
centre of mass feels the nonlinear gravity gradient, so no claim is made there.

``A, B`` are the exact zero-order-hold discretization of the centre-of-mass model
(:func:`scipy.linalg.expm` of the augmented matrix, Van Loan). The linear program is
solved nondimensionally (time 1/n, acceleration ``thrust_max``, or 1e-6 of the
move's own scale ``max(n^2 |dr|, n |dv|)`` if that is larger: the right-hand side stays
within 1e6) by HiGHS through
:func:`scipy.optimize.linprog` (``"axis"``) or by Clarabel through cvxpy (``"l2"``).
"""

import numpy as np

from ..status import SolveStatus

#: Relative margin above which ``t* > thrust_max`` counts as proof (solver tolerances
#: of the LP are ~1e-9 of the nondimensional bound).
MARGIN = 1e-6
#: Dynamics models for which the centre of mass moves as a free Hill body.
EXACT_FOR = ("hill", "frozen")


def com_matrices(n, dt):
    """Exact ZOH discretization of a free body under Hill's equations, Eq. (1).

    Parameters
    ----------
    n : float
        Mean motion, rad/s.
    dt : float
        Hold interval, s.

    Returns
    -------
    A : ndarray, shape (6, 6)
    B : ndarray, shape (6, 3)
        ``x_{k+1} = A x_k + B c_k`` for the state (x, y, z, x', y', z') (m, m/s) and the
        held acceleration ``c_k`` (m/s^2).
    """
    from scipy.linalg import expm

    Ac = np.zeros((6, 6))
    Ac[:3, 3:] = np.eye(3)
    Ac[3, 0] = 3 * n * n
    Ac[3, 4] = 2 * n
    Ac[4, 3] = -2 * n
    Ac[5, 2] = -n * n
    Bc = np.zeros((6, 3))
    Bc[3:, :] = np.eye(3)
    M = np.zeros((9, 9))
    M[:6, :6] = Ac
    M[:6, 6:] = Bc
    E = expm(M * dt)
    return E[:6, :6], E[:6, 6:]


def centre_of_mass_states(problem):
    """Start and required final centre-of-mass Hill states, shape (6,) each (m, m/s)."""
    m = np.asarray(problem.start.masses, float)
    w = m / m.sum()
    return w @ problem.initial_state(), w @ problem.final_state()


def com_thrust_needed(problem):
    """Smallest thrust bound that moves the centre of mass as ``problem`` requires.

    Parameters
    ----------
    problem : ReconfigurationProblem

    Returns
    -------
    dict
        ``needed`` (m/s^2: t* of the module docstring, in the problem's thrust norm),
        ``status`` (:class:`~momex_opt.status.SolveStatus` of the LP/SOCP), ``thrust``
        (K, 3) an optimal mean-thrust history (m/s^2), ``norm``.
    """
    n, K, dt = problem.n, problem.intervals, problem.dt
    x0, xf = centre_of_mass_states(problem)
    A, B = com_matrices(n, dt)
    # x_K - A^K x0 = sum_k A^(K-1-k) B c_k; columns in nondimensional units
    AK = np.linalg.matrix_power(A, K)
    d = xf - AK @ x0
    acc = problem.thrust_max if problem.thrust_max is not None else 1e-6
    # the unit keeps the right-hand side within 1e6: a thrust_max many orders below what
    # the move needs (1e-300 m/s^2) made it overflow, and the proof gave up (or scipy
    # refused an infinite b_eq) instead of proving infeasibility
    move = max(float(np.abs(d[:3]).max()) * n**2, float(np.abs(d[3:]).max()) * n)
    if move > 0:     # and within 1e-6 from above: a thrust_max of 1e300 gave needed = 0
        acc = min(max(acc, 1e-6 * move), 1e6 * move)
    pos_unit = acc / n**2
    vel_unit = acc / n
    unit = np.r_[np.full(3, pos_unit), np.full(3, vel_unit)]
    G = np.empty((6, 3 * K))
    P = B.copy()
    for k in range(K - 1, -1, -1):
        G[:, 3 * k:3 * k + 3] = P
        P = A @ P
    rhs = d / unit
    G = G * acc / unit[:, None]
    if problem.thrust_norm == "axis":
        c, status = _min_inf_norm(G, rhs)
    else:
        c, status = _min_l2_norm(G, rhs, K)
    if c is None:
        return {"needed": None, "status": status, "thrust": None, "norm": problem.thrust_norm}
    c = c.reshape(K, 3)
    mag = np.abs(c).max() if problem.thrust_norm == "axis" else np.linalg.norm(c, axis=1).max()
    return {"needed": float(mag * acc), "status": status, "thrust": c * acc,
            "norm": problem.thrust_norm}


def _min_inf_norm(G, rhs):
    from scipy.optimize import linprog

    from ..status import from_solver

    nv = G.shape[1]
    # variables (c, t): min t, -t <= c_j <= t, G c = rhs
    cost = np.zeros(nv + 1)
    cost[-1] = 1.0
    eye = np.eye(nv)
    Aub = np.block([[eye, -np.ones((nv, 1))], [-eye, -np.ones((nv, 1))]])
    res = linprog(cost, A_ub=Aub, b_ub=np.zeros(2 * nv),
                  A_eq=np.hstack([G, np.zeros((6, 1))]), b_eq=rhs,
                  bounds=[(None, None)] * nv + [(0, None)], method="highs")
    status = SolveStatus.SOLVED if res.status == 0 else from_solver("linprog", res.status)
    return (res.x[:nv] if res.status == 0 else None), status


def _min_l2_norm(G, rhs, K):
    import cvxpy as cp

    from ..status import from_solver

    c = cp.Variable((K, 3))
    t = cp.Variable()
    prob = cp.Problem(cp.Minimize(t), [G @ cp.vec(c, order="C") == rhs,
                                       cp.norm(c, 2, axis=1) <= t])
    prob.solve(solver=cp.CLARABEL)
    status = from_solver("cvxpy", prob.status)
    return (c.value.ravel() if status is SolveStatus.SOLVED else None), status


def infeasibility(problem):
    """A message proving ``problem`` infeasible, or None when this check proves nothing.

    Only ``thrust_max`` can make the centre of mass unreachable; see the module
    docstring for why ``thrust_max < t*`` is a proof (``"hill"`` and ``"frozen"``).
    """
    if problem.thrust_max is None or problem.dynamics not in EXACT_FOR:
        return None
    # a centre-of-mass move within the evidence's terminal tolerances is rounding (the
    # target's construction, ~1e-15 m), not a move: no proof (it claimed one for a
    # problem the exchange forces alone solve, with thrust_max = 1e-300)
    from .evidence import tolerances
    x0, xf = centre_of_mass_states(problem)
    A, _ = com_matrices(problem.n, problem.dt)
    d = xf - np.linalg.matrix_power(A, problem.intervals) @ x0
    tol = tolerances(problem)
    if (np.abs(d[:3]).max() <= tol["terminal_position_m"]
            and np.abs(d[3:]).max() <= tol["terminal_velocity_m_s"]):
        return None
    r = com_thrust_needed(problem)
    if r["needed"] is None or not r["status"].ok:
        return None
    if r["needed"] <= problem.thrust_max * (1 + MARGIN):
        return None
    norm = "on every Hill axis" if problem.thrust_norm == "axis" else "in Euclidean norm"
    return (f"infeasible: thrust_max = {problem.thrust_max:.6g} m/s^2 ({norm}) is below the "
            f"{r['needed']:.6g} m/s^2 that the formation's centre of mass needs to reach the "
            f"target at rest in {problem.duration:.6g} s with {problem.intervals} held "
            f"intervals; the exchange forces are internal and cannot move it (binding: "
            f"thrust_max)")
