"""The optimizer's models (momex_opt.ocp.models): units, incidence, substeps, the names of
the CasADi functions and the batched numpy right-hand side (mutation survivors of issue 13).

No optimizer runs here. References: the rules of the docstrings typed here (the length
unit is the largest of the two equilibria's length scales and the position deviation,
at least 1 mm; the mass unit the largest start mass; a substep at most 5e-3 / n), the
incidence matrix written out by hand, and rhs_numpy(copies=C) against C separate calls
of rhs_numpy(copies=1), whose own values tests/test_ocp_models.py checks against Eq.
(1)-(2), the frozen formula and the simulator.
"""

import math

import numpy as np
import pytest

from momex_opt import Orbit, chain_equilibrium, combine_equilibria
from momex_opt.ocp import ReconfigurationProblem
from momex_opt.ocp import models
from momex_opt.ocp.models import Scaling

ORBIT = Orbit(radius=6800e3)
SHORT = chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)
LONG = chain_equilibrium([1000.0, 100.0], [220.0], ORBIT, y=10.0)


def _branched():
    chain = chain_equilibrium([1000.0, 500.0, 800.0], [10.0, 15.0], ORBIT, y=10.0)
    pair = chain_equilibrium([300.0, 200.0], [20.0], ORBIT, y=-10.0)
    return combine_equilibria([chain, pair])


# ------------------------------------------------------------------ Scaling
def test_scaling_of_takes_the_largest_length():
    # the start longer than the target
    p = ReconfigurationProblem(LONG, SHORT, 3000.0, intervals=2)
    assert LONG.length_scale > SHORT.length_scale
    assert Scaling.of(p) == Scaling(n=p.n, ell=LONG.length_scale, m_ref=1000.0)
    # the target longer than the start
    q = ReconfigurationProblem(SHORT, LONG, 3000.0, intervals=2)
    assert Scaling.of(q).ell == LONG.length_scale
    # a position deviation larger than both
    dev = np.zeros((2, 6))
    dev[1, 2] = -5000.0
    r = ReconfigurationProblem(SHORT, LONG, 3000.0, intervals=2, initial_deviation=dev)
    assert Scaling.of(r).ell == 5000.0
    assert Scaling.of(r).n == p.n == SHORT.n == pytest.approx(np.sqrt(ORBIT.mu / ORBIT.radius**3), rel=1e-12)


def test_scaling_of_a_tiny_pair_is_one_millimetre_whatever_its_speed():
    tiny = chain_equilibrium([1e3, 2e3], [2e-4], ORBIT)
    dev = np.zeros((2, 6))
    dev[:, 3:] = [[0.5, 0.4, 0.3], [0.2, 0.1, 0.6]]      # m/s: not lengths
    p = ReconfigurationProblem(tiny, tiny, 100.0, intervals=1, initial_deviation=dev)
    assert tiny.length_scale < 1e-3
    sc = Scaling.of(p)
    assert sc.ell == 1e-3 and sc.m_ref == 2e3 and isinstance(sc.m_ref, float)
    # 2 mm of position deviation: above the floor
    dev[0, 0] = 2e-3
    q = ReconfigurationProblem(tiny, tiny, 100.0, intervals=1, initial_deviation=dev)
    assert Scaling.of(q).ell == 2e-3


def test_state_and_state_si_divide_positions_and_speeds():
    sc = Scaling(n=2.0, ell=4.0, m_ref=1.0)                 # speed unit 8
    hill = [[4, 8, 12, 8, 16, 24], [-4, 0, 2, -8, 4, 1]]    # integers: float out
    xs = sc.state(hill)
    assert xs.dtype == np.float64
    np.testing.assert_array_equal(xs, [[1, 2, 3, 1, 2, 3], [-1, 0, 0.5, -1, 0.5, 0.125]])
    assert hill[0][0] == 4                                   # the input is not touched
    back = sc.state_si([[1, 2, 3, 1, 2, 3]])
    assert back.dtype == np.float64
    np.testing.assert_array_equal(back, [[4, 8, 12, 8, 16, 24]])
    # (..., N, 6): a leading node axis; a float array is copied, not changed in place
    arr = np.arange(24, dtype=float).reshape(2, 2, 6)
    orig = arr.copy()
    np.testing.assert_array_equal(sc.state_si(sc.state(arr)), orig)
    np.testing.assert_array_equal(arr, orig)
    np.testing.assert_array_equal(sc.state(arr)[..., :3], orig[..., :3] / 4.0)
    np.testing.assert_array_equal(sc.state(arr)[..., 3:], orig[..., 3:] / 8.0)
    np.testing.assert_array_equal(sc.state_si(arr)[..., :3], orig[..., :3] * 4.0)
    np.testing.assert_array_equal(sc.state_si(arr)[..., 3:], orig[..., 3:] * 8.0)


# ------------------------------------------------------------------ incidence
def test_link_signs_by_hand():
    links = np.array([[0, 1], [1, 2], [3, 4], [2, 0]])
    S = models._link_signs(5, links)
    ref = np.zeros((5, 4))
    for l, (i, j) in enumerate(links.tolist()):
        ref[i, l], ref[j, l] = 1.0, -1.0
    assert S.shape == (5, 4)
    np.testing.assert_array_equal(S, ref)
    assert models._link_signs(3, np.zeros((0, 2), int)).shape == (3, 0)


# ------------------------------------------------------------------ substeps
def test_substeps_for_both_sides_of_the_step_bound():
    p = ReconfigurationProblem(SHORT, LONG, 3000.0, intervals=2)
    sc = Scaling.of(p)
    h = p.dt * sc.n                                          # interval in units of 1/n
    assert models.substeps_for(p, sc) == math.ceil(h / 5e-3)
    assert models.plain_substeps(p, sc, target=h) == 1
    assert models.plain_substeps(p, sc, target=h / 3) == 3
    assert models.plain_substeps(p, sc, target=h / 3 * (1 + 1e-9)) == 3
    assert models.plain_substeps(p, sc, target=h / 3 * (1 - 1e-9)) == 4
    # an interval shorter than one step: one substep, never zero
    assert models.plain_substeps(p, sc, target=2.5 * h) == 1
    # with so long a step the error estimate h f^5 step^4 / 120 <= INTERVAL_ERROR sets it
    f = models.fastest_rate(p) / sc.n
    step = (120 * models.INTERVAL_ERROR / (h * f ** 5)) ** 0.25
    assert step < h / 3
    assert models.substeps_for(p, sc, target=h) == math.ceil(h / step)
    assert models.substeps_for(p, sc, target=2.5 * h) == math.ceil(h / step)
    # a manoeuvre shorter than 1/n is timed in its own duration (Scaling.of): its one
    # interval of 1 s is one time unit, 200 steps of 5e-3
    q = ReconfigurationProblem(SHORT, SHORT, 1.0, intervals=1)
    assert q.dt * q.n < 5e-3 and Scaling.of(q).n == 1.0
    assert models.substeps_for(q, Scaling.of(q)) == 200
    # exactly at the default bound, and just past it (manoeuvres of at least 1/n:
    # timed in 1/n)
    n = p.n
    for k, dur in ((2, 200 * 2 * 5e-3 / n), (3, 200 * 2 * 5e-3 * (1 + 1e-6) / n)):
        r = ReconfigurationProblem(SHORT, SHORT, dur, intervals=200)
        assert Scaling.of(r).n == n
        assert models.substeps_for(r, Scaling.of(r)) == math.ceil(r.dt * n / 5e-3) == k


# ------------------------------------------------------------------ CasADi names
@pytest.mark.parametrize("dyn", ["hill", "frozen", "nonlinear"])
def test_casadi_functions_are_named(dyn):
    p = ReconfigurationProblem(SHORT, LONG, 3000.0, intervals=2, dynamics=dyn)
    f = models.rhs_function(p, Scaling.of(p))
    assert f.name() == "rhs"
    assert f.name_in() == ["x", "u"] and f.name_out() == ["xdot"]
    F = models.interval_function(f, 0.1, 2)
    assert F.name() == "interval"
    assert F.name_in() == ["x", "u"] and F.name_out() == ["x_next", "points"]
    # called by name, as the SCP does
    x = np.arange(12.0) / 100
    u = np.r_[0.5, np.zeros(6)]
    out = F(x=x, u=u)
    np.testing.assert_array_equal(np.array(out["points"])[:, 0], x)
    np.testing.assert_array_equal(np.array(f(x=x, u=u)["xdot"]).ravel(),
                                  np.array(f(x, u)).ravel())


# ------------------------------------------------------------------ batched numpy rhs
def _batch_inputs(problem, C, rng):
    N, L = problem.nsats, problem.nlinks
    hills = [problem.initial_state() + np.concatenate(
        [rng.normal(scale=3.0, size=(N, 3)), rng.normal(scale=0.05, size=(N, 3))], axis=1)
        for _ in range(C)]
    alphas = [np.asarray(problem.start.alpha) * rng.uniform(0.0, 3.0, size=L) for _ in range(C)]
    thrusts = [rng.normal(scale=1e-4, size=(N, 3)) for _ in range(C)]
    return hills, alphas, thrusts


@pytest.mark.parametrize("dyn", ["hill", "frozen", "nonlinear"])
def test_rhs_numpy_copies_are_independent_formations(dyn):
    start = _branched()
    dev = np.zeros((5, 6))
    dev[:, :3] = np.random.default_rng(7).normal(size=(5, 3))
    p = ReconfigurationProblem(start, start, ORBIT.period, intervals=10,
                               initial_deviation=dev, dynamics=dyn)
    C = 3
    hills, alphas, thrusts = _batch_inputs(p, C, np.random.default_rng(1))
    one = models.rhs_numpy(p)
    ref = np.concatenate([one(0.0, h.ravel(), a, t) for h, a, t in zip(hills, alphas, thrusts)])
    got = models.rhs_numpy(p, copies=C)(0.0, np.concatenate([h.ravel() for h in hills]),
                                        np.concatenate(alphas), np.concatenate(thrusts))
    assert got.shape == (C * 30,)
    scale = np.abs(ref).max()
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-14 * scale)
    # copy 2's forces act on copy 2 only: changing them leaves copies 0 and 1 alone
    a2 = [a.copy() for a in alphas]
    a2[2] *= 2.0
    got2 = models.rhs_numpy(p, copies=C)(0.0, np.concatenate([h.ravel() for h in hills]),
                                         np.concatenate(a2), np.concatenate(thrusts))
    np.testing.assert_array_equal(got2[:60], got[:60])
    assert np.abs(got2[60:] - got[60:]).max() > 0


@pytest.mark.parametrize("C", [1, 15, 16, 100])
def test_rhs_numpy_copies_through_a_dense_or_a_sparse_incidence(C):
    # the branched formation and a lone satellite: 6 satellites and 3 links, an
    # incidence dense up to 6 C x 3 C <= 4096 entries (C <= 15), sparse from 16 copies
    # on; every copy must equal its own single-copy call either way
    # (a sixth satellite without links, last: the incidence keeps its row whether
    # dense or sparse, so its acceleration is its thrust and gravity alone)
    start = combine_equilibria([_branched(), chain_equilibrium([50.0], [], ORBIT, y=40.0)])
    dev = np.zeros((6, 6))
    dev[:, :3] = np.random.default_rng(3).normal(size=(6, 3))
    p = ReconfigurationProblem(start, start, ORBIT.period, intervals=10,
                               initial_deviation=dev)
    hills, alphas, thrusts = _batch_inputs(p, C, np.random.default_rng(C))
    one = models.rhs_numpy(p)
    ref = np.concatenate([one(0.0, h.ravel(), a, t) for h, a, t in zip(hills, alphas, thrusts)])
    got = models.rhs_numpy(p, copies=C)(0.0, np.concatenate([h.ravel() for h in hills]),
                                        np.concatenate(alphas), np.concatenate(thrusts))
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-14 * np.abs(ref).max())


@pytest.mark.parametrize("dyn", ["hill", "frozen", "nonlinear"])
def test_rhs_numpy_of_a_lone_satellite(dyn):
    lone = chain_equilibrium([5.0], [], ORBIT)
    dev = np.zeros((1, 6))
    dev[0] = [1.0, 2.0, 3.0, 1e-3, 2e-3, 3e-3]
    p = ReconfigurationProblem(lone, lone, 1000.0, intervals=2, initial_deviation=dev,
                               dynamics=dyn)
    n = p.n
    thrust = np.array([[1e-6, -2e-6, 3e-6]])
    for C in (1, 2):
        y = np.tile(dev.ravel(), C)
        out = models.rhs_numpy(p, copies=C)(0.0, y, np.zeros(0), np.tile(thrust, (C, 1)))
        x, yy, z, vx, vy, vz = dev[0]
        if dyn == "nonlinear":
            R0, mu = ORBIT.radius, ORBIT.mu
            r = np.array([R0 + x, yy, z])
            grav = -mu * r / np.linalg.norm(r) ** 3 + mu * np.array([1.0, 0, 0]) / R0 ** 2
            acc = grav + [n * n * x + 2 * n * vy, n * n * yy - 2 * n * vx, 0.0] + thrust[0]
        else:
            acc = np.array([3 * n * n * x + 2 * n * vy, -2 * n * vx, -n * n * z]) + thrust[0]
        ref = np.tile(np.r_[dev[0, 3:], acc], C)
        np.testing.assert_allclose(out, ref, rtol=1e-9, atol=1e-9 * np.abs(acc).max())


def _two_body_hill(hill, n, R0, mu):
    """Relative two-body acceleration in the rotating Hill frame, the direct difference
    -mu (R0 e + r)/|R0 e + r|^3 + mu e / R0^2 plus the frame terms (N, 3)."""
    r, v = hill[:, :3], hill[:, 3:]
    R = r + np.array([R0, 0.0, 0.0])
    g = -mu * R / np.linalg.norm(R, axis=1)[:, None] ** 3 + np.array([mu / R0 ** 2, 0.0, 0.0])
    frame = np.column_stack([n * n * r[:, 0] + 2 * n * v[:, 1],
                             n * n * r[:, 1] - 2 * n * v[:, 0], np.zeros(len(r))])
    return g + frame


def test_nonlinear_models_far_from_the_reference():
    # tens of km from the reference, where the third-order terms of Battin's f(q)
    # (q ~ 1e-2) move the acceleration by ~1e-5 of its size: the CasADi function and the
    # numpy one against the direct two-body difference (its cancellation costs ~1e-13)
    lone = chain_equilibrium([5.0], [], ORBIT)
    dev = np.array([[20e3, -30e3, 15e3, 3.0, -2.0, 1.0]])
    p = ReconfigurationProblem(lone, lone, 1000.0, intervals=2, initial_deviation=dev,
                               dynamics="nonlinear")
    ref = _two_body_hill(dev, p.n, ORBIT.radius, ORBIT.mu)[0]
    size = np.abs(ref).max()
    sc = Scaling.of(p)
    assert sc.ell == 30e3
    f = models.rhs_function(p, sc)
    xd = np.array(f(sc.state(dev).ravel(), np.zeros(3))).ravel()
    np.testing.assert_allclose(xd[:3] * sc.speed, dev[0, 3:], rtol=1e-14)
    np.testing.assert_allclose(xd[3:] * sc.accel, ref, rtol=0, atol=1e-11 * size)
    g = models.rhs_numpy(p)(0.0, dev.ravel(), np.zeros(0), np.zeros((1, 3)))
    np.testing.assert_allclose(g[3:], ref, rtol=0, atol=1e-11 * size)
