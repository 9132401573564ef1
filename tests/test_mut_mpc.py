"""Mutation survivors of momex_opt.mpc (issue 13): what the MPC tests did not pin down.

Each test asserts against an independent reference: a figure derived here (a median or
a percentile by hand, an OSQP setting's documented range on both sides of its bound,
a model matrix from ``scipy.linalg.expm``), or the exact message and field of a
refusal.
"""

import json
import math

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.mpc import MPCLog

ORBIT = mx.Orbit(radius=6800e3)
#: Eq. (45): m = (1000, 100) kg, z* = (10, -100) m, y* = 10 m
PAIR = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)
DT = 60.0


# ---------------------------------------------------------------------- log.py
def _log():
    log = MPCLog()
    rows = [(0.0, 0.004, "solved", 12, False, 1.5, "mpc"),
            (60.0, 0.001, "max_iter", 4000, True, math.nan, "shift"),
            (120.0, 0.003, "solved", None, False, 0.5, "mpc"),
            (180.0, 0.010, "solved", 30, False, 0.25, "mpc")]
    for t, st, status, it, fb, obj, act in rows:
        log.append(t=t, solve_time=st, status=status, iterations=it, fallback=fb,
                   objective=obj, action=act)
    return log


def test_log_summary_figures_derived_by_hand():
    s = _log().summary()
    assert s["steps"] == 4 and s["fallbacks"] == 1
    assert s["status_counts"] == {"solved": 3, "max_iter": 1}
    # solve times sorted: 0.001 0.003 0.004 0.010; median = (0.003 + 0.004) / 2
    assert s["solve_time_median_s"] == pytest.approx(0.0035, rel=1e-12)
    # p99 by linear interpolation at rank 0.99 (n - 1) = 2.97 between 0.004 and 0.010
    assert s["solve_time_p99_s"] == pytest.approx(0.004 + 0.97 * 0.006, rel=1e-12)
    # iterations of the steps that report them: 12, 4000, 30 -> median 30
    assert s["iterations_median"] == 30.0


def test_empty_log_summary_has_no_figures():
    s = MPCLog().summary()
    assert s == {"steps": 0, "fallbacks": 0, "status_counts": {},
                 "solve_time_median_s": None, "solve_time_p99_s": None,
                 "iterations_median": None}
    assert len(MPCLog()) == 0 and repr(MPCLog()) == "<MPCLog steps=0 fallbacks=0>"


def test_log_repr_str_and_arrays():
    log = _log()
    assert len(log) == 4
    assert repr(log) == "<MPCLog steps=4 fallbacks=1>"
    assert json.loads(str(log)) == json.loads(json.dumps(log.summary()))
    assert str(log).startswith("{\n  ")                     # indented JSON text
    arr = log.as_arrays()
    np.testing.assert_array_equal(arr["t"], [0.0, 60.0, 120.0, 180.0])
    np.testing.assert_array_equal(arr["fallback"], [False, True, False, False])
    assert list(arr["action"]) == ["mpc", "shift", "mpc", "mpc"]
    assert all(a.shape == (4,) for a in arr.values())


def test_log_is_a_registered_result_log_type():
    from momex_opt.sim import io
    assert io.LOG_TYPES["MPCLog"] is MPCLog
    back = io.loads(io.dumps(_log()))
    assert type(back) is MPCLog and back.status == _log().status
    assert back.iterations == [12, 4000, None, 30]


# ----------------------------------------------------------------------- qp.py
INF = 1e30


def _numpy_qp(spec, w, p):
    """Objective and constraint rows of the module docstring of momex_opt.mpc.qp, written
    here in numpy: f(w, p), g(w, p), lbg(p), ubg(p) in the documented row order."""
    H, nx, nu = spec.horizon, spec.A.shape[0], spec.B.shape[1]
    thr, pos = list(spec.thrust), list(spec.deadband_states)
    l1, db = spec.l1_weight is not None, spec.deadband is not None
    ns, ne = (len(thr) if l1 else 0), (len(pos) if db else 0)
    o = 0
    X = w[o:o + nx * (H + 1)].reshape(H + 1, nx); o += nx * (H + 1)
    U = w[o:o + nu * H].reshape(H, nu); o += nu * H
    S = w[o:o + ns * H].reshape(H, ns); o += ns * H
    E = w[o:o + ne * H].reshape(H, ne)
    o = 0
    x0 = p[o:o + nx]; o += nx
    Xr = p[o:o + nx * (H + 1)].reshape(H + 1, nx); o += nx * (H + 1)
    Ur = p[o:o + nu * H].reshape(H, nu); o += nu * H
    ulo, uhi, radius = p[o:o + nu], p[o + nu:o + 2 * nu], p[o + 2 * nu]
    Q = np.array(spec.Q, float)
    if db:
        Q[spec.free_states, :] = 0.0
        Q[:, spec.free_states] = 0.0
    R = np.array(spec.R, float)
    if l1:
        R[np.ix_(thr, thr)] *= spec.l1_regularization
    f = sum((X[k] - Xr[k]) @ Q @ (X[k] - Xr[k]) + (U[k] - Ur[k]) @ R @ (U[k] - Ur[k])
            for k in range(H))
    if spec.P is not None:
        f += (X[H] - Xr[H]) @ spec.P @ (X[H] - Xr[H])
    g, lo, hi = [X[0]], [x0], [x0]
    for k in range(H):
        g.append(X[k + 1] - spec.A @ X[k] - spec.B @ U[k])
        lo.append(np.zeros(nx)), hi.append(np.zeros(nx))
    for k in range(H):
        g.append(U[k]), lo.append(ulo), hi.append(uhi)
    if spec.thrust_norm == "euclidean":
        ang = np.pi * np.arange(8) / 8                 # 16-gon: 8 double-sided rows
        side = math.cos(math.pi / 16) * radius         # inscribed: vertices on the circle
        for k in range(H):
            for i in range(spec.nsats):
                g.append(np.cos(ang) * U[k, 2 * i] + np.sin(ang) * U[k, 2 * i + 1])
                lo.append(np.full(8, -side)), hi.append(np.full(8, side))
    one_s, one_e = np.ones(ns), np.ones(ne)
    if l1:
        for k in range(H):
            eu = U[k, thr] - Ur[k, thr]
            f += np.asarray(spec.l1_weight) @ S[k]
            g += [eu - S[k], eu + S[k]]
            lo += [-INF * one_s, 0 * one_s]
            hi += [0 * one_s, INF * one_s]
    if db:
        for k in range(1, H + 1):
            ep, e = X[k, pos] - Xr[k, pos], E[k - 1]
            f += spec.deadband_weight * e.sum()
            g += [ep - e, ep + e, e]
            lo += [-INF * one_e, -spec.deadband * one_e, 0 * one_e]
            hi += [spec.deadband * one_e, INF * one_e, INF * one_e]
    return f, np.concatenate(g), np.concatenate(lo), np.concatenate(hi)


def _spec(**kw):
    from momex_opt.mpc import QPSpec
    rng = np.random.default_rng(7)
    nx, nu = 4, 3                       # one satellite: u = (u_x, u_y, u_z)
    M = rng.normal(size=(nx, nx))
    args = dict(A=np.eye(nx) + 0.1 * rng.normal(size=(nx, nx)), B=rng.normal(size=(nx, nu)),
                horizon=3, Q=M @ M.T, R=np.diag([2.0, 3.0, 5.0]), P=np.diag([7.0, 1, 1, 3]),
                thrust=np.array([0, 1, 2]), nsats=1)
    args.update(kw)
    return QPSpec(**args)


SPECS = {
    "quadratic": {},
    "no terminal": dict(P=None),
    "euclidean": dict(thrust_norm="euclidean"),
    "l1": dict(l1_weight=np.array([0.5, 2.0, 4.0]), l1_regularization=0.03),
    "deadband": dict(deadband=0.25, deadband_states=np.array([0, 2]),
                     free_states=np.array([0, 1, 2]), deadband_weight=1.7),
    "all": dict(thrust_norm="euclidean", l1_weight=np.array([0.5, 2.0, 4.0]),
                deadband=0.25, deadband_states=np.array([0, 2]), free_states=np.array([0, 2])),
}


@pytest.mark.parametrize("name", list(SPECS))
def test_compiled_qp_is_the_documented_program(name):
    """For random w and p: 1/2 w'Pw + q(p)'w = f(w, p) - f(0, p) and, row by row,
    lbg(p) - g(w, p) = l(p) - C w (likewise u), with f, g from the numpy reference:
    the compiled data is the program, including the reference's terms in the L1 and
    deadband rows (a state or input reference moves those constraints)."""
    from momex_opt.mpc import compile_qp
    spec = _spec(**SPECS[name])
    qp = compile_qp(spec)
    rng = np.random.default_rng(3)
    for _ in range(3):
        w, p = rng.normal(size=qp.nw), rng.normal(size=qp.nparam)
        f, g, lbg, ubg = _numpy_qp(spec, w, p)
        f0 = _numpy_qp(spec, np.zeros(qp.nw), p)[0]
        assert 0.5 * w @ (qp.P @ w) + qp.q(p) @ w == pytest.approx(f - f0, rel=1e-10)
        l, u = qp.bounds(p)
        assert qp.C.shape == (g.size, qp.nw)
        Cw = qp.C @ w
        for got, want in ((l, lbg), (u, ubg)):
            inf = np.abs(want) >= INF
            np.testing.assert_array_equal(np.abs(got[inf]) >= 0.99 * INF, True)
            np.testing.assert_allclose(got[~inf] - Cw[~inf], want[~inf] - g[~inf],
                                       rtol=0, atol=1e-12)
    np.testing.assert_array_equal(qp.P_upper().toarray(), np.triu(qp.P.toarray()))
    assert (qp.nx, qp.nu, qp.horizon) == (4, 3, 3)


def test_deadband_box_is_centred_on_the_reference():
    """The formation held exactly on a reference 0.5 m along-track (an equilibrium of the
    pair, Eq. 1) inside a 0.1 m deadband: nothing to correct, so the first move is 0.
    (A box centred on the nominal position instead would push it back by 0.5 m.)"""
    from momex_opt.mpc import MPCController, state_vector
    xr = np.zeros((5, 12))
    xr[:, 1] = xr[:, 3] = 0.5
    ctrl = MPCController(PAIR, DT, horizon=10, deadband=0.1, reference=xr,
                         solver_options={"eps_abs": 1e-10, "eps_rel": 1e-8, "max_iter": 100000})
    hill = np.zeros((2, 6))
    hill[:, :3] = PAIR.positions
    hill[:, 1] += 0.5
    res = ctrl.solve(state_vector(PAIR, hill))
    assert res.status == "solved"
    u = ctrl.first_input(res)
    # a 0.4 m error over H = 10 steps of 60 s would ask ~1e-7 m/s^2; held: ~0
    assert np.abs(u).max() < 1e-11, u


def test_compiled_qp_slices_follow_the_documented_layout():
    """w = (x_0..x_H, u_0..u_{H-1}, slacks): states, inputs and their slices."""
    from momex_opt.mpc import compile_qp
    qp = compile_qp(_spec(l1_weight=np.array([0.5, 2.0, 4.0])))
    w = np.arange(qp.nw, dtype=float)
    nx, nu, H = 4, 3, 3
    assert qp.nw == nx * (H + 1) + nu * H + 3 * H
    X, U = qp.states(w), qp.inputs(w)
    np.testing.assert_array_equal(X, np.arange(nx * (H + 1)).reshape(H + 1, nx))
    np.testing.assert_array_equal(U, nx * (H + 1) + np.arange(nu * H).reshape(H, nu))
    for k in range(H + 1):
        np.testing.assert_array_equal(w[qp.x_slice(k)], X[k])
    for k in range(H):
        np.testing.assert_array_equal(w[qp.u_slice(k)], U[k])
    assert qp.x_slice(2) == slice(8, 12) and qp.u_slice(1) == slice(19, 22)


def test_euclidean_plan_stays_inside_the_circle():
    """The thrust polygon is inscribed in the circle of the bound (QPSpec, POLYGON_SIDES):
    every planned in-plane thrust has norm <= T/sqrt(2) (its vertices are on the circle,
    its sides at the apothem cos(pi/16) T/sqrt(2)), so none exceeds the bound before the
    projection in first_input. (A polygon whose sides touch the circle from outside would
    plan up to 1/cos(pi/16) = 1.02 times it.)"""
    from momex_opt.mpc import MPCController, state_vector
    T = 1e-6
    ctrl = MPCController(PAIR, DT, horizon=5, thrust_max=T, thrust_norm="euclidean",
                         solver_options={"eps_abs": 1e-12, "eps_rel": 1e-10,
                                         "max_iter": 100000})
    hill = np.zeros((2, 6))
    hill[:, :3] = PAIR.positions
    hill[:, :2] += [[30.0, -20.0], [-10.0, 25.0]]           # far: the bound is active
    res = ctrl.solve(state_vector(PAIR, hill))
    assert res.status == "solved"
    U = ctrl.qp.inputs(res.w) * ctrl.model.Su                # SI plan, (H, 6)
    mag = np.linalg.norm(U[:, :4].reshape(-1, 2, 2), axis=2)
    r = T / math.sqrt(2)
    assert mag.max() <= r * (1 + 1e-9)
    assert mag.max() >= 0.99 * math.cos(math.pi / 16) * r    # the bound is reached
