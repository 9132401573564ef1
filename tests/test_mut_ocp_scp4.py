"""The SCP transcription's pieces, each against a reference written from its docstring
(issue 13, tenth mutation pass of ``ocp/scp``).

``_Transcription`` builds the convex subproblems: the variable blocks and objective
vector, the dynamics rows, the alpha-rate rows, and the distance rows that bound the
pair and beam distances between the nodes (curvature margins ``delta_k = 2 h^2/8
max|relative acceleration|``, chords for pairs, one separating plane per interval for
beams, ``MARGIN_FACTOR`` times the margin on the rows except at the fixed end nodes,
penalty and extra-margin slacks). The fast tier of the mutation run (the run_scp
replays) only sees these through whole solves, so a changed index, factor or row order
mostly survived there. The tests here rebuild each piece with loops over intervals,
pairs and beams, with their own numpy right-hand side of Eq. (1)-(2) (Hill terms plus
the exchange force along the exact line of action), their own RK4, least-squares feet for
the closest points, and dense matrices for the rows; every
comparison is to round-off. A four-craft chain (three links, six satellite-beam
pairs) with random iterates keeps every index distinct.
"""

import math

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.exceptions import InputError
from momex_opt.ocp import ReconfigurationProblem
from momex_opt.ocp import scp
from momex_opt.ocp.models import Scaling
from momex_opt.ocp.scp import MARGIN_FACTOR, ScpOptions, _Transcription
from momex_opt.status import SolveStatus

ORB = mx.Orbit(6800e3)
MASSES = [100.0, 200.0, 150.0, 120.0]
START = mx.chain_equilibrium(MASSES, [30.0, 40.0, 50.0], ORB)
TARGET = mx.chain_equilibrium(MASSES, [40.0, 50.0, 60.0], ORB)
SUB = 2                                      # RK4 substeps: cheap, and the reference's own


def _problem(K=3, **kw):
    kw.setdefault("min_distance", 5.0)
    kw.setdefault("beam_clearance", 4.0)
    return ReconfigurationProblem(START, TARGET, 0.2 * ORB.period, intervals=K, **kw)


def _tr(K=3, opts=None, **kw):
    p = _problem(K, **kw)
    sc = Scaling.of(p)
    o = ScpOptions.from_dict({"substeps": SUB, **(opts or {})})
    return _Transcription(p, sc, o), p, sc


def _iterate(tr, seed=0, spread=1.0):
    """Random nondimensional nodes (K+1, 6N) and controls (K, L+3N), alpha >= 0."""
    rng = np.random.default_rng(seed)
    X = rng.normal(scale=spread, size=(tr.K + 1, tr.nx))
    X.reshape(tr.K + 1, tr.N, 6)[:, :, 3:] *= 0.3
    U = rng.normal(scale=0.2, size=(tr.K, tr.nu))
    U[:, :tr.L] = np.abs(U[:, :tr.L])
    return X, U


# ------------------------------------------------------------ references
def _acc(p, sc, x, u):
    """Nondimensional accelerations (N, 3): Hill terms of Eq. (1), the exchange force
    alpha_l (r_i - r_j)/|r_i - r_j| on i and its opposite on j, and the thrust."""
    N, L = p.nsats, p.nlinks
    s = x.reshape(N, 6)
    r, v = s[:, :3], s[:, 3:]
    a = np.column_stack([3 * r[:, 0] + 2 * v[:, 1], -2 * v[:, 0], -r[:, 2]])
    for l, (i, j) in enumerate(np.asarray(p.start.links)):
        d = r[i] - r[j]
        e = d / math.sqrt(d @ d)
        a[i] += u[l] * e * sc.m_ref / p.start.masses[i]
        a[j] -= u[l] * e * sc.m_ref / p.start.masses[j]
    return a + u[L:].reshape(N, 3)


def _xdot(p, sc, x, u):
    N = p.nsats
    s = x.reshape(N, 6)
    return np.column_stack([s[:, 3:], _acc(p, sc, x, u)]).ravel()


def _step(p, sc, x, u):
    """One interval: SUB classical RK4 steps of length dt n / SUB."""
    h = p.dt * p.n / SUB
    for _ in range(SUB):
        k1 = _xdot(p, sc, x, u)
        k2 = _xdot(p, sc, x + h / 2 * k1, u)
        k3 = _xdot(p, sc, x + h / 2 * k2, u)
        k4 = _xdot(p, sc, x + h * k3, u)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def _pairs(N):
    return [(i, j) for i in range(N) for j in range(i + 1, N)]


def _beam_list(p):
    links = np.asarray(p.start.links)
    return [(k, l) for k in range(p.nsats) for l in range(p.nlinks) if k not in links[l]]


def _closest_on_segment(x, a, b):
    """Point of the segment [a, b] nearest x: the least-squares foot of x on the line
    (numpy lstsq), or an end if that is nearer (the foot outside the segment)."""
    d = b - a
    cands = [a, b]
    if d @ d > 0:
        s = np.linalg.lstsq(d[:, None], x - a, rcond=None)[0][0]
        if 0.0 <= s <= 1.0:
            cands.append(a + s * d)
    return min(cands, key=lambda c: float(np.sum((c - x) ** 2)))


def _margins(tr, p, sc, X, U):
    """delta (K, P) for pairs and (K, Pb) for beams, from the reference accelerations:
    node k < K with the controls of interval k, node K with those of interval K-1."""
    K, N = tr.K, tr.N
    acc = [_acc(p, sc, X[k], U[min(k, K - 1)]) for k in range(K + 1)]
    fac = 2.0 * (p.dt * p.n) ** 2 / 8.0
    dp = np.array([[fac * max(np.linalg.norm(acc[n][i] - acc[n][j]) for n in (k, k + 1))
                    for (i, j) in _pairs(N)] for k in range(K)])
    links = np.asarray(p.start.links)
    db = np.array([[fac * max(max(np.linalg.norm(acc[n][s] - acc[n][links[l, 0]]),
                                  np.linalg.norm(acc[n][s] - acc[n][links[l, 1]]))
                              for n in (k, k + 1))
                    for (s, l) in _beam_list(p)] for k in range(K)])
    return dp, db


def _positions(tr, X):
    return X.reshape(tr.K + 1, tr.N, 6)[:, :, :3]


def _planes(tr, p, X):
    """e (K, Pb, 3) and margin (K, Pb) from the docstring of _beam_planes."""
    P = _positions(tr, X)
    links = np.asarray(p.start.links)
    E = np.zeros((tr.K, len(_beam_list(p)), 3))
    M = np.zeros((tr.K, len(_beam_list(p))))
    for k in range(tr.K):
        for m, (s, l) in enumerate(_beam_list(p)):
            a, b = links[l]
            r = []
            for n in (k, k + 1):
                r.append(P[n, s] - _closest_on_segment(P[n, s], P[n, a], P[n, b]))
            d = [np.linalg.norm(v) for v in r]
            e = r[1] / d[1] if d[1] < d[0] else r[0] / d[0]
            E[k, m] = e
            M[k, m] = min(e @ (P[n, s] - P[n, end]) for n in (k, k + 1) for end in (a, b))
    return E, M


def _chords(tr, X):
    """Closest point to 0 of the chord [p_k, p_k+1] of r_i - r_j, and its distance."""
    P = _positions(tr, X)
    Q = np.zeros((tr.K, len(_pairs(tr.N)), 3))
    for k in range(tr.K):
        for m, (i, j) in enumerate(_pairs(tr.N)):
            p0, p1 = P[k, i] - P[k, j], P[k + 1, i] - P[k + 1, j]
            Q[k, m] = _closest_on_segment(np.zeros(3), p0, p1)
    return Q, np.linalg.norm(Q, axis=2)


# ------------------------------------------------------------ blocks and scales
@pytest.mark.parametrize("norm", ["axis", "l2"])
def test_variable_blocks_and_scaled_bounds(norm):
    tr, p, sc = _tr(K=3, thrust_norm=norm, alpha_max=[0.02, 0.03, 0.04], thrust_max=1e-3,
                    alpha_rate_max=[1e-4, 2e-4, 3e-4])
    N, L, K = 4, 3, 3
    nx, nu = 6 * N, L + 3 * N
    ns = 3 * N if norm == "axis" else N
    assert (tr.N, tr.L, tr.K, tr.nx, tr.nu, tr.ns) == (N, L, K, nx, nu, ns)
    assert tr.axis is (norm == "axis")
    assert tr.iX == 0
    assert tr.iU == (K + 1) * nx
    assert tr.iS == (K + 1) * nx + K * nu
    assert tr.iVp == tr.iS + K * ns
    assert tr.iVm == tr.iVp + K * nx
    assert tr.iE == tr.iVm + K * nx
    assert tr.nvar == tr.iE + K * nx
    assert tr.M == SUB
    n = math.sqrt(3.986004418e14 / 6800e3 ** 3)
    assert tr.dtau == pytest.approx(0.2 * 2 * math.pi / n / K * n, rel=1e-14)
    ell, speed = sc.ell, sc.ell * n
    force = sc.m_ref * ell * n ** 2
    x0 = np.zeros((N, 6))
    x0[:, :3] = START.positions
    xf = np.zeros((N, 6))
    xf[:, :3] = TARGET.positions
    for got, want in ((tr.x0, x0), (tr.xf, xf)):
        want = want.copy()
        want[:, :3] /= ell
        want[:, 3:] /= speed
        np.testing.assert_allclose(got, want.ravel(), rtol=1e-15, atol=0)
    np.testing.assert_allclose(tr.alpha_target, np.asarray(TARGET.alpha) / force, rtol=1e-15)
    np.testing.assert_allclose(tr.amax, np.array([0.02, 0.03, 0.04]) / force, rtol=1e-15)
    assert tr.tmax == pytest.approx(1e-3 / (ell * n ** 2), rel=1e-15)
    np.testing.assert_allclose(tr.rate, np.array([1e-4, 2e-4, 3e-4]) * p.dt / force, rtol=1e-15)
    assert tr.dmin == pytest.approx(5.0 / ell, rel=1e-15)
    assert tr.clear == pytest.approx(4.0 / ell, rel=1e-15)
    assert sc.m_ref == 200.0
    np.testing.assert_allclose(tr.w, np.array(MASSES) / 200.0, rtol=1e-15)
    assert tr.w_ref == 200.0
    assert tr.paths is True
    # the simplex (default subsolver, "axis" only) leaves the fixed defect slacks out
    if norm == "axis":
        assert tr._simplex is True and tr._fixed == slice(tr.iE, tr.nvar)
    else:
        assert tr._simplex is False and tr._fixed is None


def test_unset_bounds_stay_none_and_paths_follow_either_distance():
    tr, _, _ = _tr(min_distance=None, beam_clearance=None)
    assert (tr.amax, tr.tmax, tr.rate, tr.dmin, tr.clear) == (None,) * 5
    assert tr.paths is False and tr._pstruct is None and tr.Arate is None
    assert tr._path_rows(*_iterate(tr)) == (None, None, 0, None, None)
    for kw in ({"min_distance": 5.0, "beam_clearance": None},
               {"min_distance": None, "beam_clearance": 4.0}):
        tr, _, _ = _tr(**kw)
        assert tr.paths is True and tr._pstruct is not None


def test_delta_v_weights_are_ones():
    tr, _, _ = _tr(objective="delta_v")
    np.testing.assert_array_equal(tr.w, np.ones(4))
    assert tr.w_ref == 1.0


@pytest.mark.parametrize("norm", ["axis", "l2"])
def test_cost_vector_prices_the_thrust_norm(norm):
    """c z at the split point (p = max(u, 0), q = max(-u, 0); s = ||a|| for l2) is the
    propellant sum_k dtau sum_i (m_i / m_max) ||a_ik||, and objective(U) agrees."""
    tr, p, sc = _tr(K=3, thrust_norm=norm)
    X, U = _iterate(tr, seed=3)
    a = U[:, tr.L:].reshape(tr.K, tr.N, 3)
    norms = np.abs(a).sum(axis=2) if norm == "axis" else np.linalg.norm(a, axis=2)
    want = sum(tr.dtau * MASSES[i] / 200.0 * norms[k, i] for k in range(tr.K) for i in range(tr.N))
    assert tr.objective(U) == pytest.approx(want, rel=1e-14)
    z = np.zeros(tr.nvar)
    z[:tr.iU] = X.ravel()
    Uz = U.copy()
    if norm == "axis":
        Uz[:, tr.L:] = np.maximum(U[:, tr.L:], 0.0)
        z[tr.iS:tr.iVp] = np.maximum(-U[:, tr.L:], 0.0).ravel()
    else:
        z[tr.iS:tr.iVp] = norms.ravel()
    z[tr.iU:tr.iS] = Uz.ravel()
    assert tr.c @ z == pytest.approx(want, rel=1e-14)
    # nothing else is priced: states, alpha, virtual controls, defect slacks
    cu = tr.c[tr.iU:tr.iS].reshape(tr.K, tr.nu)
    assert not tr.c[:tr.iU].any() and not cu[:, :tr.L].any() and not tr.c[tr.iVp:].any()


class _Built(Exception):
    """Raised in place of building the CasADi functions: the substep check passed."""


def test_too_many_substeps_names_the_intervals(monkeypatch):
    p = _problem(K=2)
    sc = Scaling.of(p)
    M = scp.MAX_SUBSTEPS + 1
    # solver_options refuse it by name; options built directly meet the transcription's
    # own check
    with pytest.raises(InputError) as ei:
        ScpOptions.from_dict({"substeps": M})
    assert str(ei.value).startswith(f"solver_options['substeps'] = {M}: must be None")
    with pytest.raises(InputError) as ei:
        _Transcription(p, sc, ScpOptions(substeps=M))
    need = math.ceil(2 * M / scp.MAX_SUBSTEPS)
    msg = str(ei.value)
    assert ei.value.field == "intervals"
    assert msg.startswith("intervals = 2: each interval of ")
    assert f"would need {M} Runge-Kutta substeps (more than {scp.MAX_SUBSTEPS})" in msg
    assert msg.endswith(f"use at least {need} intervals")
    assert f"{p.dt:.4g} s" in msg
    # at the limit the check passes (the build itself is stopped here: seconds at 200)
    def stop(*a, **k):
        raise _Built
    monkeypatch.setattr(scp, "rhs_function", stop)
    with pytest.raises(_Built):
        _Transcription(p, sc, ScpOptions.from_dict({"substeps": scp.MAX_SUBSTEPS}))


def test_default_substeps_follow_the_step_target():
    p = _problem(K=12)
    sc = Scaling.of(p)
    tr = _Transcription(p, sc, ScpOptions())
    assert tr.M == math.ceil(p.dt * p.n / 5e-3)


# ------------------------------------------------------------ dynamics
def test_interval_maps_and_linearization_match_the_reference_rk4():
    tr, p, sc = _tr(K=3)
    X, U = _iterate(tr, seed=1)
    want = np.array([_step(p, sc, X[k], U[k]) for k in range(tr.K)])
    np.testing.assert_allclose(tr.evaluate(X, U), want, rtol=0, atol=1e-12)
    xn, A, B = tr.linearize(X, U)
    np.testing.assert_allclose(xn, want, rtol=0, atol=1e-12)
    # the Jacobians, by central differences of the reference, through linear_map
    rng = np.random.default_rng(7)
    dX = rng.normal(scale=1e-4, size=X.shape)
    dU = rng.normal(scale=1e-4, size=U.shape)
    lin = tr.linear_map((xn, A, B), X, U, X + dX, U + dU)
    fd = np.array([0.5 * (_step(p, sc, X[k] + dX[k], U[k] + dU[k])
                          - _step(p, sc, X[k] - dX[k], U[k] - dU[k])) for k in range(tr.K)])
    np.testing.assert_allclose(lin - xn, fd, rtol=0, atol=1e-10)


def _split_z(tr, X, U, rng):
    """A full variable vector at (X, U) with random virtual controls and slacks."""
    z = np.zeros(tr.nvar)
    z[:tr.iU] = X.ravel()
    Uz = U.copy()
    if tr.axis:
        Uz[:, tr.L:] = np.maximum(U[:, tr.L:], 0.0)
        z[tr.iS:tr.iVp] = np.maximum(-U[:, tr.L:], 0.0).ravel()
    else:
        z[tr.iS:tr.iVp] = rng.uniform(1.0, 2.0, size=tr.K * tr.ns)   # norms: not in the rows
    z[tr.iU:tr.iS] = Uz.ravel()
    vp = rng.uniform(size=(tr.K, tr.nx))
    vm = rng.uniform(size=(tr.K, tr.nx))
    e = rng.uniform(-1, 1, size=(tr.K, tr.nx))
    z[tr.iVp:tr.iVm], z[tr.iVm:tr.iE], z[tr.iE:] = vp.ravel(), vm.ravel(), e.ravel()
    return z, vp, vm, e


class _Capture:
    def __init__(self, status=SolveStatus.SOLVED, z=None):
        self.status, self.z, self.args = status, z, None

    def __call__(self, c, Aeq, beq, Aub, bub, lb, ub, socs, solver, tmax, tr):
        self.args = dict(c=c, Aeq=Aeq, beq=beq, Aub=Aub, bub=bub, lb=lb, ub=ub, socs=socs,
                         solver=solver, tmax=tmax, tr=tr)
        z = self.z if self.z is not None else np.zeros(c.size)
        return {"status": self.status, "z": z.copy(), "raw": "captured"}


@pytest.mark.parametrize("norm", ["axis", "l2"])
def test_dynamics_rows_are_the_linearization_with_virtual_controls(monkeypatch, norm):
    """Aeq z - beq = X_{k+1} - (x_n + A dX + B dU) - Vp + Vm - e, per interval, with
    thrust = p - q for "axis" (for "l2" the S block holds norms, outside the
    dynamics); ``shift`` adds to the right-hand side."""
    tr, p, sc = _tr(K=3, min_distance=None, beam_clearance=None, thrust_norm=norm)
    X, U = _iterate(tr, seed=2)
    cap = _Capture()
    monkeypatch.setattr(scp, "_solve_conic", cap)
    rng = np.random.default_rng(5)
    Xn, Un = X + rng.normal(scale=1e-3, size=X.shape), U + rng.normal(scale=1e-3, size=U.shape)
    z, vp, vm, e = _split_z(tr, Xn, Un, rng)
    shift = rng.normal(size=(tr.K, tr.nx))
    for sh in (None, shift):
        tr.subproblem(X, U, lam=3.0, radius=0.5, shift=sh)
        a = cap.args
        xn, A, B = tr.linearize(X, U)
        want = (Xn[1:] - tr.linear_map((xn, A, B), X, U, Xn, Un) - vp + vm - e).ravel()
        if sh is not None:
            want = want - sh.ravel()
        np.testing.assert_allclose(a["Aeq"] @ z - a["beq"], want, rtol=0, atol=1e-12)
        assert a["Aub"] is None and a["bub"] is None and a["tmax"] is None and a["tr"] is tr
        if norm == "axis":
            assert a["socs"] is None and a["solver"] == "highs-simplex"
        else:
            assert len(a["socs"]) == tr.K * tr.N and a["solver"] == "clarabel"


def test_subproblem_bounds_costs_and_rows(monkeypatch):
    tr, p, sc = _tr(K=4, alpha_max=[0.02, 0.03, 0.04], thrust_max=2e-4,
                    alpha_rate_max=[1e-4, 2e-4, 3e-4])
    X, U = _iterate(tr, seed=4)
    K, L, N, nx, nu = tr.K, tr.L, tr.N, tr.nx, tr.nu
    U[1, 0] = 10.0                       # above alpha_max: the box keeps ub >= lb
    U[2, L] = -10.0                      # a large negative thrust: q above tmax
    r = 0.05
    cap = _Capture()
    monkeypatch.setattr(scp, "_solve_conic", cap)
    res, ngroup = tr.subproblem(X, U, lam=7.0, radius=r)
    a = cap.args
    lb, ub, c = a["lb"], a["ub"], a["c"]
    nP, nB = 6 * K, 6 * K                # 6 pairs and 6 satellite-beam pairs per interval
    assert ngroup == nP + nB
    assert lb.size == tr.nvar + 2 * ngroup
    # states: the trust box, end nodes fixed
    xl, xu = (X - r).copy(), (X + r).copy()
    xl[0] = xu[0] = tr.x0
    xl[K] = xu[K] = tr.xf
    np.testing.assert_array_equal(lb[:tr.iU], xl.ravel())
    np.testing.assert_array_equal(ub[:tr.iU], xu.ravel())
    # alpha: [max(U - r, 0), min(U + r, amax)], the last interval at the target's
    ul = lb[tr.iU:tr.iS].reshape(K, nu)
    uu = ub[tr.iU:tr.iS].reshape(K, nu)
    for k in range(K):
        for l in range(L):
            lo, hi = max(U[k, l] - r, 0.0), min(U[k, l] + r, tr.amax[l])
            if k == K - 1:
                lo = hi = tr.alpha_target[l]
            assert ul[k, l] == lo and uu[k, l] == max(hi, lo)
    assert uu[1, 0] == ul[1, 0] == U[1, 0] - r           # the emptied box kept nonempty
    # thrust p = max(u, 0) and q = max(-u, 0), each in its trust box and [0, tmax]
    ql = lb[tr.iS:tr.iVp].reshape(K, 3 * N)
    qu = ub[tr.iS:tr.iVp].reshape(K, 3 * N)
    for k in range(K):
        for m in range(3 * N):
            u = U[k, L + m]
            pb, qb = max(u, 0.0), max(-u, 0.0)
            assert ul[k, L + m] == max(pb - r, 0.0)
            assert uu[k, L + m] == max(min(pb + r, tr.tmax), max(pb - r, 0.0))
            assert ql[k, m] == max(qb - r, 0.0)
            assert qu[k, m] == max(min(qb + r, tr.tmax), max(qb - r, 0.0))
    assert qu[2, 0] == ql[2, 0] == 10.0 - r
    # virtual controls >= 0 unbounded above; defect slacks fixed at 0 for the simplex
    assert (lb[tr.iVp:tr.iE] == 0).all() and np.isinf(ub[tr.iVp:tr.iE]).all()
    assert (lb[tr.iE:tr.nvar] == 0).all() and (ub[tr.iE:tr.nvar] == 0).all()
    # path slacks: >= 0, the penalty ones unbounded, the extra ones at most 0.5 delta
    dp, db = _margins(tr, p, sc, X, U)
    assert (lb[tr.nvar:] == 0).all()
    assert np.isinf(ub[tr.nvar:tr.nvar + ngroup]).all()
    np.testing.assert_allclose(ub[tr.nvar + ngroup:],
                               (MARGIN_FACTOR - 1) * np.concatenate([dp.ravel(), db.ravel()]),
                               rtol=1e-12, atol=0)
    # costs: the objective, lam on virtual controls and penalty slacks, 0.01 lam on extras
    np.testing.assert_array_equal(c[:tr.iVp], tr.c[:tr.iVp])
    assert (c[tr.iVp:tr.iE] == 7.0).all() and (c[tr.iE:tr.nvar] == 0).all()
    assert (c[tr.nvar:tr.nvar + ngroup] == 7.0).all()
    np.testing.assert_allclose(c[tr.nvar + ngroup:], 0.07, rtol=1e-15)
    assert res["c"] is c
    # inequality rows: the rate rows first (no path columns), then the path rows
    m = (K - 1) * L
    Aub, bub = a["Aub"].toarray(), a["bub"]
    z = np.random.default_rng(9).normal(size=lb.size)
    al = z[tr.iU:tr.iS].reshape(K, nu)[:, :L]
    diff = (al[1:] - al[:-1]).ravel()
    np.testing.assert_allclose(Aub[:2 * m] @ z, np.concatenate([diff, -diff]), rtol=0, atol=1e-14)
    np.testing.assert_allclose(bub[:2 * m], np.tile(tr.rate, 2 * (K - 1)), rtol=0, atol=0)
    # then the first step from start.alpha: alpha_0 <= a0 + r and -alpha_0 <= r - a0
    a0 = np.asarray(tr.p.start.alpha, float) / Scaling.of(tr.p).force
    np.testing.assert_allclose(Aub[2 * m:2 * m + 2 * L] @ z, np.concatenate([al[0], -al[0]]),
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose(bub[2 * m:2 * m + 2 * L],
                               np.concatenate([tr.rate + a0, tr.rate - a0]), rtol=1e-15)
    G, h, ng, _, extra = tr._path_rows(X, U)
    np.testing.assert_array_equal(Aub[2 * m + 2 * L:], G.toarray())
    np.testing.assert_array_equal(bub[2 * m + 2 * L:], h)
    assert ng == ngroup and a["Aeq"].shape == (K * nx, lb.size)
    np.testing.assert_array_equal(a["Aeq"].toarray()[:, tr.nvar:], 0.0)
    assert res["lin"][0].shape == (K, nx) and res["path_model"] is not None


@pytest.mark.parametrize("subsolver,eps", [("highs", 1e-9), ("clarabel", 1e-9)])
def test_interior_point_subsolvers_get_a_free_defect_slack(monkeypatch, subsolver, eps):
    tr, _, _ = _tr(K=2, opts={"subsolver": subsolver, "feas_tol": 1e-8})
    cap = _Capture()
    monkeypatch.setattr(scp, "_solve_conic", cap)
    tr.subproblem(*_iterate(tr), lam=1.0, radius=1.0)
    lb, ub = cap.args["lb"], cap.args["ub"]
    assert lb[tr.iE:tr.nvar] == pytest.approx(np.full(tr.K * tr.nx, -eps), rel=1e-15)
    assert ub[tr.iE:tr.nvar] == pytest.approx(np.full(tr.K * tr.nx, eps), rel=1e-15)
    assert cap.args["solver"] == subsolver and tr._fixed is None


def test_l2_thrust_goes_to_clarabel_with_one_cone_per_satellite_and_interval(monkeypatch):
    tr, _, _ = _tr(K=2, thrust_norm="l2", thrust_max=1e-3)
    cap = _Capture()
    monkeypatch.setattr(scp, "_solve_conic", cap)
    X, U = _iterate(tr)
    tr.subproblem(X, U, lam=1.0, radius=0.3)
    a = cap.args
    assert a["solver"] == "clarabel" and a["tmax"] == tr.tmax
    want = [(tr.iS + k * tr.N + i, tr.iU + k * tr.nu + tr.L + 3 * i)
            for k in range(tr.K) for i in range(tr.N)]
    assert a["socs"] == want
    # l2 thrust: plain trust box (no split), norms s >= 0 without an upper bound
    ul = a["lb"][tr.iU:tr.iS].reshape(tr.K, tr.nu)[:, tr.L:]
    uu = a["ub"][tr.iU:tr.iS].reshape(tr.K, tr.nu)[:, tr.L:]
    np.testing.assert_array_equal(ul, U[:, tr.L:] - 0.3)
    np.testing.assert_array_equal(uu, U[:, tr.L:] + 0.3)
    s = slice(tr.iS, tr.iVp)
    assert (a["lb"][s] == 0).all() and np.isinf(a["ub"][s]).all()


def test_returned_point_is_clipped_only_when_solved(monkeypatch):
    tr, _, _ = _tr(K=2)
    X, U = _iterate(tr)
    for status in (SolveStatus.SOLVED, SolveStatus.INFEASIBLE, SolveStatus.SOLVED_INACCURATE):
        cap = _Capture(status, z=None)
        monkeypatch.setattr(scp, "_solve_conic", cap)
        tr.subproblem(X, U, lam=1.0, radius=0.2)          # learn the size
        n = cap.args["c"].size
        cap.z = np.linspace(-50.0, 50.0, n)
        res, _ = tr.subproblem(X, U, lam=1.0, radius=0.2)
        lb, ub = cap.args["lb"], cap.args["ub"]
        want = np.clip(cap.z, lb, ub) if status.ok else cap.z
        np.testing.assert_array_equal(res["z"], want)
        assert res["status"] is status


# ------------------------------------------------------------ distances
def test_beam_pairs_are_every_satellite_against_every_link_it_is_not_on():
    tr, p, _ = _tr()
    got = list(zip(tr.bk.tolist(), tr.bl.tolist()))
    assert got == _beam_list(p) and len(got) == 6
    np.testing.assert_array_equal(tr.pi, [i for i, _ in _pairs(4)])
    np.testing.assert_array_equal(tr.pj, [j for _, j in _pairs(4)])


def test_margins_are_the_curvature_bound_of_the_relative_accelerations():
    tr, p, sc = _tr(K=3)
    X, U = _iterate(tr, seed=6)
    P, dp, db = tr._margins(X, U)
    np.testing.assert_array_equal(P, _positions(tr, X))
    wp, wb = _margins(tr, p, sc, X, U)
    np.testing.assert_allclose(dp, wp, rtol=1e-12, atol=0)
    np.testing.assert_allclose(db, wb, rtol=1e-12, atol=0)


def test_margins_without_one_constraint_are_none():
    tr, p, sc = _tr(min_distance=None)
    X, U = _iterate(tr)
    _, dp, db = tr._margins(X, U)
    assert dp is None
    np.testing.assert_allclose(db, _margins(tr, p, sc, X, U)[1], rtol=1e-12)
    tr, p, sc = _tr(beam_clearance=None)
    _, dp, db = tr._margins(X, U)
    assert db is None
    np.testing.assert_allclose(dp, _margins(tr, p, sc, X, U)[0], rtol=1e-12)


def test_pair_chords_closest_points():
    tr, _, _ = _tr(K=4)
    X, U = _iterate(tr, seed=8)
    Xr = X.reshape(tr.K + 1, tr.N, 6)
    Xr[2, :, :3] = Xr[1, :, :3]              # a zero-length chord: its node is the point
    Xr[3, 1, :3] = Xr[3, 0, :3] + 0.3 * (Xr[4, 0, :3] - Xr[4, 1, :3])   # 0 inside chord (0,1)
    q, d = tr._pair_geometry(_positions(tr, X))
    wq, wd = _chords(tr, X)
    np.testing.assert_allclose(q, wq, rtol=0, atol=1e-9)
    np.testing.assert_allclose(d, wd, rtol=0, atol=1e-9)
    assert d[3, 0] < 1e-9                     # the chord through 0
    P = _positions(tr, X)
    np.testing.assert_array_equal(q[1], (P[1, tr.pi] - P[1, tr.pj]))


def test_beam_geometry_is_the_closest_beam_point_per_node():
    tr, p, _ = _tr(K=3)
    X, _ = _iterate(tr, seed=10)
    P = _positions(tr, X)
    r, d = tr._beam_geometry(P)
    links = np.asarray(p.start.links)
    for n in range(tr.K + 1):
        for m, (s, l) in enumerate(_beam_list(p)):
            a, b = links[l]
            want = P[n, s] - _closest_on_segment(P[n, s], P[n, a], P[n, b])
            np.testing.assert_allclose(r[n, m], want, rtol=0, atol=1e-9)
            assert d[n, m] == pytest.approx(np.linalg.norm(want), abs=1e-9)


@pytest.mark.parametrize("seed", [10, 11])
def test_beam_planes_separate_the_satellite_from_the_whole_beam(seed):
    tr, p, _ = _tr(K=3)
    X, _ = _iterate(tr, seed=seed)
    e, m = tr._beam_planes(_positions(tr, X))
    we, wm = _planes(tr, p, X)
    np.testing.assert_allclose(e, we, rtol=0, atol=1e-9)
    np.testing.assert_allclose(m, wm, rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(e, axis=2), 1.0, rtol=0, atol=1e-14)
    # every point of the beam, at both nodes, lies at least m behind the plane
    P = _positions(tr, X)
    links = np.asarray(p.start.links)
    t = np.linspace(0, 1, 41)[:, None]
    for k in range(tr.K):
        for j, (s, l) in enumerate(_beam_list(p)):
            for n in (k, k + 1):
                pts = P[n, links[l, 0]] + t * (P[n, links[l, 1]] - P[n, links[l, 0]])
                assert ((P[n, s] - pts) @ e[k, j]).min() >= m[k, j] - 1e-12


def _beam_scene(K):
    """Beam (0, 1) fixed from (0, 0, 1) to (0, 0, -1) and satellite 2 far away at every
    node; satellite 3 (the one under test) left at the origin for the caller to place."""
    tr, p, _ = _tr(K=K)
    X = np.zeros((K + 1, tr.nx))
    pos = X.reshape(K + 1, 4, 6)[:, :, :3]
    pos[:, 0] = [0, 0, 1.0]
    pos[:, 1] = [0, 0, -1.0]
    pos[:, 2] = [5.0, 5.0, 5.0]
    return tr, p, pos


def test_beam_plane_is_taken_at_the_nearer_node():
    """Satellite 3 far from beam (0, 1) at node 0 and near it at node 1 (and the other
    way on the next interval): each plane's normal is the nearer node's."""
    tr, p, pos = _beam_scene(2)
    pos[0, 3] = [3.0, 0, 0]                   # far, normal +x
    pos[1, 3] = [0, 0.5, 0]                   # near, normal +y
    pos[2, 3] = [0, 0, 4.0]                   # far again, beyond the top end: normal +z
    e, m = tr._beam_planes(pos)
    j = _beam_list(p).index((3, 0))
    np.testing.assert_allclose(e[0, j], [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(e[1, j], [0, 1, 0], atol=1e-15)
    # margin: the smallest of e . (s - end) over both nodes and both ends
    assert m[0, j] == pytest.approx(0.0, abs=1e-15)      # node 0: s_y = 0
    assert m[1, j] == pytest.approx(0.0, abs=1e-15)


def test_beam_plane_at_a_tie_is_the_earlier_node_s():
    """Satellite 3 at the same distance from beam (0, 1) at both nodes, on other sides
    (+x at node 0, +y at node 1): the plane is node 0's (node 1 only when strictly
    nearer), with node 1's distance to it as the margin."""
    tr, p, pos = _beam_scene(1)
    pos[0, 3] = [2.0, 0, 0]
    pos[1, 3] = [0, 2.0, 0]
    e, m = tr._beam_planes(pos)
    j = _beam_list(p).index((3, 0))
    np.testing.assert_array_equal(e[0, j], [1.0, 0, 0])
    assert m[0, j] == 0.0                      # node 1 lies on the plane x = 0


def test_path_violations_are_the_shortfalls_of_both_constraints():
    tr, p, sc = _tr(K=3, min_distance=5.0, beam_clearance=4.0)
    X, U = _iterate(tr, seed=12, spread=0.15)   # crowded: most rows violated
    dp, db = _margins(tr, p, sc, X, U)
    _, dist = _chords(tr, X)
    _, marg = _planes(tr, p, X)
    vp = np.maximum(0.0, tr.dmin + dp - dist)
    vb = np.maximum(0.0, tr.clear + db - marg)
    tot, worst = tr.path_violations(X, U)
    assert tot == pytest.approx(vp.sum() + vb.sum(), rel=1e-10)
    assert worst == pytest.approx(max(vp.max(), vb.max()), rel=1e-10)
    assert (vp > 0).any() and (vb > 0).any()
    # each constraint alone
    for kw, want in (({"beam_clearance": None}, vp), ({"min_distance": None}, vb)):
        t2, _, _ = _tr(K=3, **kw)
        tot, worst = t2.path_violations(X, U)
        assert tot == pytest.approx(want.sum(), rel=1e-10)
        assert worst == pytest.approx(want.max(), rel=1e-10)
    # a spread-out iterate with no motion violates nothing
    Xs = np.zeros((tr.K + 1, tr.nx))
    Xs.reshape(tr.K + 1, 4, 6)[:, :, 0] = [0.0, 40.0, 80.0, 120.0]
    Xs.reshape(tr.K + 1, 4, 6)[:, :, 1] = [0.0, 10.0, -10.0, 0.0]
    Us = np.zeros((tr.K, tr.nu))
    assert tr.path_violations(Xs, Us) == (0.0, 0.0)


def _rows_reference(tr, p, sc, X, U):
    """Dense G (rows x nvar + 2 ngroup), h, the model's 1x right-hand sides, groups."""
    K, nx = tr.K, tr.nx
    dp, db = _margins(tr, p, sc, X, U)
    Q, dist = _chords(tr, X)
    E, _ = _planes(tr, p, X)
    pairs = _pairs(tr.N) if tr.dmin is not None else []
    beams = _beam_list(p) if tr.clear is not None else []
    links = np.asarray(p.start.links)
    ng = K * (len(pairs) + len(beams))
    rows, h, hm, grp = [], [], [], []
    col = lambda node, sat: tr.iX + node * nx + 6 * sat + np.arange(3)

    def row(node, a, b, e, g):
        v = np.zeros(tr.nvar + 2 * ng)
        v[col(node, a)] -= e
        v[col(node, b)] += e
        v[tr.nvar + g] = -1.0
        v[tr.nvar + ng + g] = -1.0
        return v

    g = 0
    for k in range(K):
        for m, (i, j) in enumerate(pairs):
            e = Q[k, m] / dist[k, m]
            for off in (0, 1):
                rows.append(row(k + off, i, j, e, g))
                end = (k == 0 and off == 0) or (k == K - 1 and off == 1)
                h.append(-(tr.dmin + (1.0 if end else MARGIN_FACTOR) * dp[k, m]))
                hm.append(-(tr.dmin + dp[k, m]))
                grp.append(g)
            g += 1
    for k in range(K):
        for m, (s, l) in enumerate(beams):
            for off in (0, 1):
                for end_sat in links[l]:
                    rows.append(row(k + off, s, end_sat, E[k, m], g))
                    end = (k == 0 and off == 0) or (k == K - 1 and off == 1)
                    h.append(-(tr.clear + (1.0 if end else MARGIN_FACTOR) * db[k, m]))
                    hm.append(-(tr.clear + db[k, m]))
                    grp.append(g)
            g += 1
    return np.array(rows), np.array(h), np.array(hm), np.array(grp), ng, dp, db


PAIR_START = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORB)
PAIR_TARGET = mx.chain_equilibrium([1000.0, 100.0], [220.0], ORB)


def _case(name):
    if name == "pair":                       # two craft: one pair, no satellite-beam pair
        p = ReconfigurationProblem(PAIR_START, PAIR_TARGET, 0.2 * ORB.period, intervals=3,
                                   min_distance=5.0, beam_clearance=4.0)
        sc = Scaling.of(p)
        return _Transcription(p, sc, ScpOptions.from_dict({"substeps": SUB})), p, sc
    kw = {"pairs only": {"beam_clearance": None}, "beams only": {"min_distance": None}}
    return _tr(K=3, **kw.get(name, {}))


@pytest.mark.parametrize("name,seed,groups", [
    ("both", 13, 36), ("both", 14, 36), ("pairs only", 13, 18), ("beams only", 13, 18),
    ("pair", 13, 3)])
def test_path_rows_are_the_documented_separating_planes(name, seed, groups):
    tr, p, sc = _case(name)
    # (the pair's length unit is its 220 m target: crowd it more to make rows bind)
    X, U = _iterate(tr, seed=seed, spread=0.02 if name == "pair" else 0.3)
    G, h, ng, model, extra = tr._path_rows(X, U)
    R, wh, hm, grp, wng, dp, db = _rows_reference(tr, p, sc, X, U)
    assert ng == wng == groups
    assert G.shape == R.shape
    np.testing.assert_allclose(G.toarray(), R, rtol=0, atol=1e-9)
    np.testing.assert_allclose(h, wh, rtol=1e-12, atol=0)
    deltas = ([dp.ravel()] if tr.dmin is not None else []) + (
        [db.ravel()] if tr.clear is not None and db.size else [])
    np.testing.assert_allclose(extra, (MARGIN_FACTOR - 1) * np.concatenate(deltas),
                               rtol=1e-12, atol=0)
    # the model: each group's largest shortfall of lim + delta (1x), summed
    rng = np.random.default_rng(seed)
    for scale in (0.0, 0.05, 0.5):
        z = np.zeros(tr.nvar + 2 * ng)
        z[:tr.iU] = (X + rng.normal(scale=scale, size=X.shape)).ravel()
        z[tr.nvar:] = rng.uniform(size=2 * ng)     # slacks do not enter the model
        short = np.maximum(R[:, :tr.nvar] @ z[:tr.nvar] - hm, 0.0)
        want = sum(short[grp == gg].max() for gg in range(ng))
        assert model(z) == pytest.approx(want, rel=1e-10, abs=1e-14)
    assert want > 0
    z[:tr.nvar] = np.nan
    assert math.isnan(model(z))


def test_path_rows_hold_at_the_iterate_when_its_distances_are_large():
    """At a spread-out iterate each row is a plane through the iterate's own geometry:
    e . p_n >= the chord distance (pairs) or the plane margin (beams), so with the
    slacks at 0 the rows hold iff the distances clear lim + 1.5 delta."""
    tr, p, sc = _tr(K=3)
    X = np.zeros((tr.K + 1, tr.nx))
    Xr = X.reshape(tr.K + 1, 4, 6)
    Xr[:, :, 2] = [3.0, 1.0, -1.0, -3.0]
    Xr[:, :, 0] = [0.0, 0.5, 0.0, -0.5]
    U = np.zeros((tr.K, tr.nu))
    G, h, ng, model, _ = tr._path_rows(X, U)
    z = np.zeros(tr.nvar + 2 * ng)
    z[:tr.iU] = X.ravel()
    assert (G @ z <= h + 1e-12).all()
    assert model(z) == 0.0
    # move satellite 1 onto satellite 2: their rows must fail
    Xr2 = Xr.copy()
    Xr2[1:3, 1, :3] = Xr2[1:3, 2, :3] + 1e-3
    z[:tr.iU] = Xr2.reshape(tr.K + 1, -1).ravel()
    assert (G @ z > h + 1e-6).any() and model(z) > 0


@pytest.mark.parametrize("per", [2, 4])
def test_inflated_right_hand_sides(per):
    tr, _, _ = _tr(K=4)
    rng = np.random.default_rng(per)
    delta = rng.uniform(size=(4, 3))
    got = tr._inflated(0.7, delta, per).reshape(4, 3, per)
    for k in range(4):
        for m in range(3):
            for q in range(per):
                at_node = k + (q >= per // 2)
                f = 1.0 if at_node in (0, 4) else MARGIN_FACTOR
                assert got[k, m, q] == -(0.7 + f * delta[k, m])


def test_merit_is_the_exact_penalty_with_a_dead_zone():
    tr, p, sc = _tr(K=3, opts={"feas_tol": 1e-3})
    X, U = _iterate(tr, seed=15, spread=0.3)
    # interval 0 lands 4e-4 short on one coordinate (inside the 5e-4 dead zone) and
    # 6e-4 on another (1e-4 penalized); the other intervals miss by O(1)
    X[1] = _step(p, sc, X[0], U[0])
    X[1, 0] -= 4e-4
    X[1, 1] += 6e-4
    d = np.array([_step(p, sc, X[k], U[k]) for k in range(tr.K)]) - X[1:]
    J = tr.objective(U)
    ptot, pmax = tr.path_violations(X, U)
    lam = 3.5
    m, J2, dmax, pm = tr.merit(X, U, lam)
    pen = np.maximum(np.abs(d) - 5e-4, 0.0).sum()
    assert np.maximum(np.abs(d[0]) - 5e-4, 0.0).sum() == pytest.approx(1e-4, rel=1e-6)
    assert m == pytest.approx(J + lam * (pen + ptot), rel=1e-12)
    assert J2 == J and pm == pmax and pmax > 0
    assert dmax == pytest.approx(np.abs(d).max(), rel=1e-12)
    # without distance constraints the merit has no path term
    t2, _, _ = _tr(K=3, opts={"feas_tol": 1e-3}, min_distance=None, beam_clearance=None)
    m2, _, _, pm2 = t2.merit(X, U, lam)
    assert m2 == pytest.approx(J + lam * pen, rel=1e-12) and pm2 == 0.0


def test_rate_rows_count_the_first_step_from_the_start_alpha():
    # one interval: only the first step (from start.alpha) is limited
    tr, _, _ = _tr(K=1, alpha_rate_max=[1e-4, 1e-4, 1e-4])
    assert tr.Arate.shape == (2 * 3, tr.nvar)
    for K in (2, 3):
        tr, _, _ = _tr(K=K, alpha_rate_max=[1e-4, 1e-4, 1e-4])
        assert tr.Arate.shape == (2 * (K - 1) * 3 + 2 * 3, tr.nvar)
