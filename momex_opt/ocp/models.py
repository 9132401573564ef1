"""Equations of motion of the optimizer, written once as CasADi functions.

State and control layout
------------------------
* state ``x``, shape (6N,): ``hill.ravel()`` of a (N, 6) Hill state, satellite by
  satellite ``[x, y, z, x', y', z']``;
* control ``u``, shape (L + 3N,): the exchange forces ``alpha`` (L), then the thrust
  accelerations ``thrust.ravel()`` of a (N, 3) array.

Everything inside the optimizer is nondimensional (:class:`Scaling`): time in units of
1/n (of the duration for a manoeuvre shorter than that), lengths in units of the
formation's length scale ``ell``, accelerations in
``ell n^2`` and forces in ``m_ref ell n^2`` (``m_ref`` the largest mass), so the
subproblems are well scaled whatever the orbit and the formation size.

Models (``dynamics`` of :class:`~momex_opt.ocp.ReconfigurationProblem`)
-------------------------------------------------------------------------
``"hill"``
    Eq. (1)-(2): ``x'' = 3 n^2 x + 2 n y' + a_x``, ``y'' = -2 n x' + a_y``,
    ``z'' = -n^2 z + a_z``, where ``a_i`` is the thrust plus the exchange forces along
    the *instantaneous* line of each beam, ``sum_l +-alpha_l r_ij/|r_ij| / m_i``.
``"nonlinear"``
    Relative two-body motion about the circular reference (no J2), in the rotating
    Hill frame: Coriolis and centrifugal terms plus the differential gravity in
    Battin's cancellation-free form. Tested against the simulator's right-hand side
    (:func:`momex_opt.sim.dynamics.encke_rhs`) at random states.
``"frozen"``
    The Hill model with each beam's direction ``e_l`` and in-plane stiffness frozen at
    the start: ``alpha_l e_l + alpha0_l / |r0_l| (I - e_l e_l^T)(r_ij - r0_ij)``. It
    is linear in the state and the controls, so the minimum-propellant problem on it
    is a linear program (the cvxpy cross-check and the warm start of the exact one).

Each interval is integrated by ``substeps`` classical Runge-Kutta steps
(:func:`interval_function`); the positions after each substep are the points where
the path constraints (distances) are imposed.
"""

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class Scaling:
    """Units of the nondimensional problem.

    Attributes
    ----------
    n : float
        Inverse time unit, 1/s (time unit 1/n): the mean motion, or ``1 / duration``
        for a manoeuvre shorter than ``1 / n`` (see :meth:`of`).
    ell : float
        Length unit, m.
    m_ref : float
        Mass unit, kg.
    w : float
        Mean motion in these units, ``n_orbit / n``: 1, or ``n_orbit duration`` for a
        short manoeuvre (the Hill terms of the dynamics carry it).
    """

    n: float
    ell: float
    m_ref: float
    w: float = 1.0

    @property
    def time(self):
        """Time unit, s."""
        return 1.0 / self.n

    @property
    def speed(self):
        """Speed unit, m/s."""
        return self.ell * self.n

    @property
    def accel(self):
        """Acceleration unit, m/s^2."""
        return self.ell * self.n ** 2

    @property
    def force(self):
        """Force unit, N."""
        return self.m_ref * self.ell * self.n ** 2

    @classmethod
    def of(cls, problem):
        """The scaling of a :class:`~momex_opt.ocp.ReconfigurationProblem`.

        Time is in units of ``1 / n`` for a manoeuvre of at least that long, else of its
        duration T: a rest-to-rest move of the formation's size in T << 1/n has speeds
        of ``~1 / (n T)`` and accelerations of ``~4 / (n T)^2`` orbital units, which the
        trust region (a radius of at most 1e3) could not reach (a pair moved 110 m in
        1 s ended ``max_iter``), and whose linearizations lose their constants to
        rounding (with the radius cap raised instead, a 1 ms manoeuvre was certified
        48 % above its optimum; red team). In units of T every quantity is ~1.
        """
        ell = max(problem.start.length_scale, problem.target.length_scale,
                  float(np.abs(problem.initial_deviation[:, :3]).max(initial=0.0)), 1e-3)
        n = max(problem.n, 1.0 / problem.duration)
        return cls(n=n, ell=ell, m_ref=float(problem.start.masses.max()), w=problem.n / n)

    def state(self, hill):
        """SI Hill states (..., N, 6) -> nondimensional (..., N, 6)."""
        s = np.array(hill, dtype=float)
        s[..., :3] /= self.ell
        s[..., 3:] /= self.speed
        return s

    def state_si(self, xs):
        """Nondimensional states (..., N, 6) -> SI."""
        s = np.array(xs, dtype=float)
        s[..., :3] *= self.ell
        s[..., 3:] *= self.speed
        return s


def _link_signs(nsats, links):
    """Incidence matrix S, shape (N, L): +1 on the first satellite of a link, -1 on the second."""
    S = np.zeros((nsats, links.shape[0]))
    for l, (i, j) in enumerate(links):
        S[i, l] += 1.0
        S[j, l] -= 1.0
    return S


def _hill_gravity(r, v, w=1.0):
    """Gravity-gradient and Coriolis accelerations of Eq. (1), nondimensional, with the
    mean motion ``w`` in time units (1 unless the manoeuvre is shorter than 1/n)."""
    if w == 1.0:
        return ca.vertcat(3 * r[0] + 2 * v[1], -2 * v[0], -r[2])
    return ca.vertcat(3 * w * w * r[0] + 2 * w * v[1], -2 * w * v[0], -w * w * r[2])


def _kepler_relative(r, v, R, w=1.0):
    """Relative two-body acceleration in the rotating frame, nondimensional.

    ``R`` is the reference radius in length units; mu = w^2 R^3 in these units (the
    frame turns at ``w``, 1 unless the manoeuvre is shorter than 1/n).
    Differential gravity in Battin's form: ``-R^3/|R e + r|^3 (r - f(q) R e)`` with
    ``q = r.(2 R e + r)/R^2`` and ``f(q) = q (3 + 3q + q^2) / (1 + (1+q)^(3/2))``.
    """
    q = (2 * R * r[0] + ca.dot(r, r)) / R ** 2
    s = 1 + q
    s32 = s * ca.sqrt(s)
    f = q * (3 + q * (3 + q)) / (1 + s32)
    g = -(1 / s32) * ca.vertcat(r[0] - f * R, r[1], r[2])
    if w == 1.0:
        return ca.vertcat(g[0] + r[0] + 2 * v[1], g[1] + r[1] - 2 * v[0], g[2])
    w2 = w * w
    return ca.vertcat(w2 * (g[0] + r[0]) + 2 * w * v[1], w2 * (g[1] + r[1]) - 2 * w * v[0],
                      w2 * g[2])


def rhs_function(problem, scaling):
    """CasADi function ``f(x, u) -> x'`` of the problem's dynamics, nondimensional.

    Parameters
    ----------
    problem : ReconfigurationProblem
    scaling : Scaling

    Returns
    -------
    casadi.Function
        ``f(x (6N,), u (L + 3N,)) -> (6N,)``.
    """
    eq = problem.start
    N, L = eq.nsats, eq.nlinks
    links = np.asarray(eq.links)
    S = _link_signs(N, links)
    inv_m = scaling.m_ref / np.asarray(eq.masses, dtype=float)
    x = ca.SX.sym("x", 6 * N)
    u = ca.SX.sym("u", L + 3 * N)
    alpha = u[:L]
    pos = [x[6 * i:6 * i + 3] for i in range(N)]
    vel = [x[6 * i + 3:6 * i + 6] for i in range(N)]
    # force direction of each link, per model
    if problem.dynamics == "frozen":
        p0 = scaling.state(problem.initial_state())[:, :3]
        a0 = np.asarray(eq.alpha, dtype=float) / scaling.force
        dirs = []
        for l, (i, j) in enumerate(links):
            r0 = p0[i] - p0[j]
            d0 = float(np.linalg.norm(r0))
            e = r0 / d0
            P = np.eye(3) - np.outer(e, e)
            rij = pos[i] - pos[j]
            dirs.append(alpha[l] * ca.DM(e) + a0[l] / d0 * ca.mtimes(ca.DM(P), rij - ca.DM(r0)))
    else:
        dirs = []
        for l, (i, j) in enumerate(links):
            rij = pos[i] - pos[j]
            dirs.append(alpha[l] * rij / ca.sqrt(ca.dot(rij, rij)))
    R = eq.orbit.radius / scaling.ell
    out = []
    for i in range(N):
        acc = u[L + 3 * i:L + 3 * i + 3]
        for l in range(L):
            if S[i, l] != 0.0:
                acc = acc + (S[i, l] * inv_m[i]) * dirs[l]
        if problem.dynamics == "nonlinear":
            acc = acc + _kepler_relative(pos[i], vel[i], R, scaling.w)
        else:
            acc = acc + _hill_gravity(pos[i], vel[i], scaling.w)
        out += [vel[i], acc]
    return ca.Function("rhs", [x, u], [ca.vertcat(*out)], ["x", "u"], ["xdot"])


#: Estimated RK4 error of one interval (relative to the state) that
#: :func:`substeps_for` allows at the formation's fastest rate, before shortening the
#: plain step. The calibrated cases (the two-craft pair, 1.41 n, and the five-craft
#: chain, 3.38 n, at 25 to 400 intervals an orbit) stay at the plain step under it.
INTERVAL_ERROR = 1e-9
#: Formations up to this many satellites get a dense eigenvalue solve in
#: :func:`fastest_rate`; larger ones ARPACK's largest-magnitude eigenvalue.
DENSE_RATE_MAX = 40


def _inplane_rate(eq):
    """Largest |eigenvalue| of Eq. (24) at ``eq`` (open loop), 1/s."""
    from ..linear import inplane_matrices
    N = eq.nsats
    if N <= DENSE_RATE_MAX:
        return float(np.abs(np.linalg.eigvals(inplane_matrices(eq)[0])).max())
    import scipy.sparse as sps
    from scipy.sparse.linalg import ArpackError, ArpackNoConvergence, eigs
    from ..linear import coupling_matrix
    n = eq.n
    G = coupling_matrix(eq, sparse=True)
    eye = sps.identity(N, format="csr")
    # state [x, y, x', y'] blocks (the order does not change the eigenvalues)
    Z = sps.csr_matrix((N, N))
    A = sps.block_array([[Z, Z, eye, Z], [Z, Z, Z, eye],
                         [G + 3 * n ** 2 * eye, Z, Z, 2 * n * eye],
                         [Z, G, -2 * n * eye, Z]], format="csr")
    try:
        lam = eigs(A, k=1, which="LM", return_eigenvectors=False, tol=1e-6,
                   maxiter=20 * A.shape[0])
        return float(np.abs(lam).max())
    except (ArpackNoConvergence, ArpackError):
        # the dense solve, slow but exact (a row-sum bound mixes the units of the
        # position and velocity rows: >= 1 rad/s, 31x a 41-craft chain's rate)
        return float(np.abs(np.linalg.eigvals(inplane_matrices(eq)[0])).max())


def _rate_key(eq):
    return (eq.n, eq.nsats, np.asarray(eq.masses, float).tobytes(),
            np.asarray(eq.positions, float).tobytes(), np.asarray(eq.alpha, float).tobytes(),
            np.asarray(eq.links).tobytes())


_RATES = {}


def fastest_rate(problem):
    """Largest ``|eigenvalue|`` of the dynamics linearized at the start and the target
    equilibria (Eq. 24 in-plane with the exchange-force coupling; out of plane, Eq. 21,
    the rate is n), 1/s: the rate of the formation's fastest mode, oscillating or
    unstable. For ``dynamics="frozen"`` the start's alone (the model is linearized
    there, whatever the target).

    A light satellite between heavy ones is pushed by the forces that hold the heavy
    ones, so its in-plane mode is fast: 21.3 n for masses 1000/10/10/1000 kg in a chain,
    against 1.41 n for the two-craft pair. The trajectory's own forces can exceed the
    equilibria's (three times the forces raise the rate by sqrt(3)), so this is an
    estimate, not a bound (the evidence recomputes every interval with scipy whatever it
    is). Dense up to :data:`DENSE_RATE_MAX` satellites, ARPACK above; cached per
    equilibrium.
    """
    eqs = (problem.start,) if problem.dynamics == "frozen" else (problem.start, problem.target)
    rate = problem.n
    for eq in eqs:
        key = _rate_key(eq)
        if key not in _RATES:
            if len(_RATES) > 256:
                _RATES.clear()
            _RATES[key] = _inplane_rate(eq) if eq.nsats else 0.0
        rate = max(rate, _RATES[key])
    return rate


def _count(h, f, target):
    """RK4 substeps of an interval ``h`` at rate ``f`` (both in the optimizer's units)."""
    f = max(f, 1e-300)
    step = min(target, (120.0 * INTERVAL_ERROR / (h * f ** 5)) ** 0.25)
    return max(1, int(math.ceil(h / step)))


def substeps_for(problem, scaling, target=5e-3):
    """Runge-Kutta substeps per interval: the step (in units of 1/n) at most ``target``,
    shortened for fast dynamics.

    A classical RK4 step of length h has a local error ~ (f h)^5/120 on dynamics of
    rate f, so an interval of length dt (dt / h steps) ~ dt f^5 h^4 / 120 of the state.
    At rates ~1, h = 5e-3 keeps that near 1e-13 (measured 7.4e-11 at random states with
    the beams turning, tests/test_ocp_models.py; the interval defects recomputed with
    scipy in the evidence show it for each solution). When that estimate at
    :func:`fastest_rate` exceeds :data:`INTERVAL_ERROR` (1e-9), the step is shortened
    to meet it: with the plain step, a chain of masses 1000/10/10/1000 kg (21.3 n) at 60
    intervals had an interval error of 1.3e-6 of the state (tests/test_ocp_fast_modes.py).
    """
    return _count(_interval(problem, scaling, problem.intervals),
                  fastest_rate(problem) / scaling.n, target)


def _interval(problem, scaling, K):
    """Interval length of ``problem`` at ``K`` intervals, optimizer units: one formula
    for the substeps and for :func:`fewest_intervals` (``dt n`` and ``T n / K`` differ by
    an ulp, and at exactly 200 substeps that refused the count it advised)."""
    return (problem.duration * scaling.n) / K


def plain_substeps(problem, scaling, target=5e-3):
    """The substeps of :func:`substeps_for` without the shortening for fast dynamics."""
    return max(1, int(math.ceil(_interval(problem, scaling, problem.intervals) / target)))


def fewest_intervals(problem, scaling, most, target=5e-3):
    """Fewest intervals whose automatic substeps (:func:`substeps_for`) are at most
    ``most``: the count is monotone in the intervals, found by bisection; None beyond
    1e12."""
    f = fastest_rate(problem) / scaling.n
    ok = lambda K: _count(_interval(problem, scaling, K), f, target) <= most
    hi = 1
    while not ok(hi):
        hi *= 2
        if hi > 1e12:
            return None
    lo = hi // 2                       # not ok(lo) unless lo == 0
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if ok(mid):
            hi = mid
        else:
            lo = mid
    return hi


def interval_function(f, dt, substeps):
    """One zero-order-hold interval of ``f`` by ``substeps`` RK4 steps.

    Parameters
    ----------
    f : casadi.Function
        ``f(x, u) -> x'``.
    dt : float
        Interval length, nondimensional.
    substeps : int

    Returns
    -------
    casadi.Function
        ``F(x, u) -> (x_next (nx,), points (nx, substeps))``: the state after the
        interval, and the states at the start of each substep (the first column is
        ``x`` itself), where path constraints are imposed.
    """
    nx, nu = f.size1_in(0), f.size1_in(1)
    x = ca.SX.sym("x", nx)
    u = ca.SX.sym("u", nu)
    h = dt / substeps
    xk = x
    pts = []
    for _ in range(substeps):
        pts.append(xk)
        k1 = f(xk, u)
        k2 = f(xk + 0.5 * h * k1, u)
        k3 = f(xk + 0.5 * h * k2, u)
        k4 = f(xk + h * k3, u)
        xk = xk + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("interval", [x, u], [xk, ca.horzcat(*pts)], ["x", "u"],
                       ["x_next", "points"])


# ------------------------------------------------------------ numpy references
def rhs_numpy(problem, copies=1):
    """SI right-hand side ``g(t, hill_flat, alpha, thrust)`` of the problem's model, numpy.

    Written independently of the CasADi expressions above (used to recompute the
    evidence of a solution with scipy). ``hill_flat`` has shape (6N,), ``alpha`` (L,)
    in N, ``thrust`` (N, 3) in m/s^2; returns d(hill_flat)/dt.

    With ``copies = C`` the function integrates C independent copies of the formation
    at once (one per interval, each with its own controls): ``hill_flat`` (6NC,),
    ``alpha`` (CL,), ``thrust`` (CN, 3), copy after copy. The model is autonomous, so
    every interval can start at t = 0.
    """
    eq = problem.start
    n = eq.n
    N = eq.nsats
    m = np.tile(np.asarray(eq.masses, dtype=float), copies)
    links1 = np.asarray(eq.links).reshape(-1, 2)
    links = (links1[None, :, :] + N * np.arange(copies)[:, None, None]).reshape(-1, 2)
    R0 = eq.orbit.radius
    mu = eq.orbit.mu
    dyn = problem.dynamics
    if dyn == "frozen":
        p0 = problem.initial_state()[:, :3]
        a0 = np.tile(np.asarray(eq.alpha, dtype=float), copies)
        r0 = p0[links1[:, 0]] - p0[links1[:, 1]] if len(links1) else np.zeros((0, 3))
        d0 = np.tile(np.linalg.norm(r0, axis=1), copies)
        r0 = np.tile(r0, (copies, 1))
        e0 = r0 / d0[:, None] if len(links) else r0

    # the exchange forces reach the satellites through the incidence matrix, +1/m_i on
    # the first satellite of each link and -1/m_j on the second (numpy's add.at twice
    # per call was a quarter of the evidence's time, issue 9); dense while small,
    # sparse for many copies (a dense product would grow as the square of the copies)
    nl = len(links)
    if nl:
        rows_ = np.concatenate([links[:, 0], links[:, 1]])
        cols_ = np.concatenate([np.arange(nl), np.arange(nl)])
        vals_ = np.concatenate([1.0 / m[links[:, 0]], -1.0 / m[links[:, 1]]])
        if m.size * nl <= 4096:
            inc = np.zeros((m.size, nl))
            np.add.at(inc, (rows_, cols_), vals_)
        else:
            import scipy.sparse as sp
            inc = sp.csr_matrix((vals_, (rows_, cols_)), shape=(m.size, nl))
        l0, l1 = links[:, 0], links[:, 1]

    def g(t, y, alpha, thrust):
        h = y.reshape(-1, 6)
        r, v = h[:, :3], h[:, 3:]
        acc = np.array(thrust, dtype=float, copy=True)
        if nl:
            rij = r[l0] - r[l1]
            if dyn == "frozen":
                dr = rij - r0
                perp = dr - np.sum(dr * e0, axis=1)[:, None] * e0
                force = alpha[:, None] * e0 + (a0 / d0)[:, None] * perp
            else:
                # |rij| as numpy's norm computes it, without its per-call checks
                force = alpha[:, None] * rij / np.sqrt(np.sum(rij * rij, axis=1))[:, None]
            acc += inc @ force
        if dyn == "nonlinear":
            Rv = r + np.array([R0, 0.0, 0.0])
            rho = np.linalg.norm(Rv, axis=1)
            # differential gravity: -mu (R/|R|^3 - R0 e/R0^3), Battin's form
            q = (2 * R0 * r[:, 0] + np.sum(r * r, axis=1)) / R0 ** 2
            fq = q * (3 + 3 * q + q * q) / (1 + (1 + q) ** 1.5)
            dg = -(mu / rho ** 3)[:, None] * (r - fq[:, None] * np.array([R0, 0.0, 0.0]))
            acc += dg
            acc[:, 0] += n * n * r[:, 0] + 2 * n * v[:, 1]
            acc[:, 1] += n * n * r[:, 1] - 2 * n * v[:, 0]
        else:
            acc[:, 0] += 3 * n * n * r[:, 0] + 2 * n * v[:, 1]
            acc[:, 1] += -2 * n * v[:, 0]
            acc[:, 2] += -n * n * r[:, 2]
        out = np.empty_like(h)
        out[:, :3] = v
        out[:, 3:] = acc
        return out.ravel()

    return g
