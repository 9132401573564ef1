"""The centre-of-mass infeasibility proof (mutation survivors of issue 13,
momex_opt.ocp.feasibility).

References: with two held intervals the six centre-of-mass conditions fix the six mean
thrusts, so t* is the largest entry (or row norm) of the solution of a 6 x 6 system
built here from the Clohessy-Wiltshire transition (Curtis Eq. 7.53 ff., typed below) and
the held-input response integrated by scipy; the proof's message and its MARGIN = 1e-6
are checked on both sides.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from momex_opt import Orbit, chain_equilibrium
from momex_opt.ocp import ReconfigurationProblem
from momex_opt.ocp import feasibility as feas
from momex_opt.status import SolveStatus

ORBIT = Orbit(radius=6800e3)
A_EQ = chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)
B_EQ = chain_equilibrium([1000.0, 100.0], [220.0], ORBIT, y=10.0)


def problem(K, offset=(1.0, 0.0, 0.0, 0.0, 0.0, 0.0), duration=0.3, **kw):
    dev = np.zeros((2, 6))
    dev[0] = offset
    return ReconfigurationProblem(A_EQ, B_EQ, duration * ORBIT.period, intervals=K,
                                  initial_deviation=dev, **kw)


def cw_phi(n, t):
    s, c = np.sin(n * t), np.cos(n * t)
    return np.array([
        [4 - 3 * c, 0, 0, s / n, 2 * (1 - c) / n, 0],
        [6 * (s - n * t), 1, 0, -2 * (1 - c) / n, (4 * s - 3 * n * t) / n, 0],
        [0, 0, c, 0, 0, s / n],
        [3 * n * s, 0, 0, c, 2 * s, 0],
        [-6 * n * (1 - c), 0, 0, -2 * s, 4 * c - 3, 0],
        [0, 0, -n * s, 0, 0, c]])


def held_response(n, dt):
    """(6, 3): the state after dt from rest under a unit held acceleration on each axis."""
    def f(t, x, c):
        return np.r_[x[3:], 3 * n * n * x[0] + 2 * n * x[4] + c[0],
                     -2 * n * x[3] + c[1], -n * n * x[2] + c[2]]
    return np.column_stack([solve_ivp(f, (0, dt), np.zeros(6), args=(e,), rtol=1e-12,
                                      atol=1e-14 * dt * dt).y[:, -1] for e in np.eye(3)])


def two_interval_thrust(p):
    """The unique (2, 3) mean thrust of a two-interval problem, by hand."""
    n, dt = p.n, p.dt
    m = np.asarray(p.start.masses)
    x0 = m @ p.initial_state() / m.sum()
    xf = m @ p.final_state() / m.sum()
    Phi, G = cw_phi(n, dt), held_response(n, dt)
    M = np.hstack([Phi @ G, G])                  # c_0 acts over both intervals
    c = np.linalg.solve(M, xf - Phi @ Phi @ x0)
    return c.reshape(2, 3)


@pytest.mark.parametrize("offset", [(1.0, 0, 0, 0, 0, 0), (0, -2.0, 0.5, 1e-3, 0, -2e-3)])
def test_two_intervals_thrust_is_the_unique_solution(offset):
    p = problem(2, offset)
    c = two_interval_thrust(p)
    r = feas.com_thrust_needed(p)
    assert r["status"] is SolveStatus.SOLVED and r["norm"] == "axis"
    assert r["thrust"].shape == (2, 3)
    np.testing.assert_allclose(r["thrust"], c, rtol=1e-6, atol=1e-9 * np.abs(c).max())
    assert r["needed"] == pytest.approx(np.abs(c).max(), rel=1e-7)
    q = problem(2, offset, thrust_norm="l2")
    r2 = feas.com_thrust_needed(q)
    assert r2["status"] is SolveStatus.SOLVED and r2["norm"] == "l2"
    np.testing.assert_allclose(r2["thrust"], c, rtol=1e-5, atol=1e-8 * np.abs(c).max())
    assert r2["needed"] == pytest.approx(np.linalg.norm(c, axis=1).max(), rel=1e-6)


@pytest.mark.parametrize("tmax", [None, 1e-3])
def test_the_thrust_bound_only_scales_the_program(tmax):
    # the nondimensional unit is thrust_max (1e-6 m/s^2 without one): t* is the same
    p = problem(2, thrust_max=tmax)
    c = two_interval_thrust(p)
    assert feas.com_thrust_needed(p)["needed"] == pytest.approx(np.abs(c).max(), rel=1e-7)


@pytest.mark.parametrize("norm", ["axis", "l2"])
@pytest.mark.parametrize("tmax", [None, 1e-3])
def test_no_centre_of_mass_move_needs_no_thrust(norm, tmax):
    # no offset: the centre of mass is already where it must end (exactly: two equal
    # masses at +-5 m and at +-10 m, both at the origin in floating point), so t* = 0
    # with a zero thrust history (the unit clamp applies only to a nonzero move: clamped
    # at 0 it divided by zero)
    from momex_opt import chain_equilibrium_from_positions as cefp
    a = cefp([100.0, 100.0], [5.0, -5.0], ORBIT)
    b = cefp([100.0, 100.0], [10.0, -10.0], ORBIT)
    p = ReconfigurationProblem(a, b, 0.3 * ORBIT.period, intervals=4, thrust_max=tmax,
                               thrust_norm=norm)
    x0, xf = feas.centre_of_mass_states(p)
    assert not x0.any() and not xf.any()
    r = feas.com_thrust_needed(p)
    assert r["status"] is SolveStatus.SOLVED
    assert r["needed"] == 0.0 and np.all(r["thrust"] == 0.0) and r["thrust"].shape == (4, 3)
    assert feas.infeasibility(p) is None


@pytest.mark.parametrize("axis", [0, 1, 2, 3, 4, 5])
def test_a_move_on_one_state_component_alone_is_seen(axis):
    # a start crafted so that the free centre of mass ends off the target on one state
    # component only (x0 = A^-K e_axis v): whichever component it is, the move is seen
    # and, with a thrust bound far below what it needs, proven infeasible
    from momex_opt import chain_equilibrium_from_positions as cefp
    a = cefp([100.0, 100.0], [5.0, -5.0], ORBIT)
    b = cefp([100.0, 100.0], [10.0, -10.0], ORBIT)
    K, T = 4, 0.3 * ORBIT.period
    A, _ = feas.com_matrices(ORBIT.n, T / K)
    miss = np.zeros(6)
    miss[axis] = 1e-2 if axis < 3 else 1e-2 * ORBIT.n          # 1 cm, or 1 cm x n
    x0 = -np.linalg.solve(np.linalg.matrix_power(A, K), miss)
    p = ReconfigurationProblem(a, b, T, intervals=K, thrust_max=1e-12,
                               initial_deviation=np.tile(x0, (2, 1)))
    c0, cf = feas.centre_of_mass_states(p)
    d = cf - np.linalg.matrix_power(A, K) @ c0
    np.testing.assert_allclose(d, miss, rtol=0, atol=1e-9 * np.abs(miss).max())
    msg = feas.infeasibility(p)
    assert msg is not None and msg.startswith("infeasible: thrust_max = 1e-12 m/s^2")


@pytest.mark.parametrize("norm", ["axis", "l2"])
def test_one_interval_cannot_reach_the_target(norm):
    # six conditions, three thrusts: the offset start is out of reach, the program is
    # infeasible, and that proves nothing about thrust_max
    p = problem(1, thrust_norm=norm, thrust_max=1e-9)
    r = feas.com_thrust_needed(p)
    assert r == {"needed": None, "status": r["status"], "thrust": None, "norm": norm}
    assert not r["status"].ok
    assert feas.infeasibility(p) is None


@pytest.mark.parametrize("norm, words", [("axis", "on every Hill axis"),
                                         ("l2", "in Euclidean norm")])
@pytest.mark.parametrize("dynamics", ["hill", "frozen"])
def test_margin_both_sides_and_the_message(norm, words, dynamics):
    need = feas.com_thrust_needed(problem(2, thrust_norm=norm))["needed"]
    c = two_interval_thrust(problem(2))
    ref = np.abs(c).max() if norm == "axis" else np.linalg.norm(c, axis=1).max()
    assert need == pytest.approx(ref, rel=1e-6)
    # within MARGIN = 1e-6 of the need: no claim
    assert feas.infeasibility(problem(2, thrust_norm=norm, dynamics=dynamics,
                                      thrust_max=need / (1 + 0.5e-6))) is None
    tmax = need / (1 + 3e-6)
    p = problem(2, thrust_norm=norm, dynamics=dynamics, thrust_max=tmax)
    got = feas.com_thrust_needed(p)["needed"]
    assert feas.infeasibility(p) == (
        f"infeasible: thrust_max = {tmax:.6g} m/s^2 ({words}) is below the {got:.6g} m/s^2 "
        f"that the formation's centre of mass needs to reach the target at rest in "
        f"{p.duration:.6g} s with 2 held intervals; the exchange forces are internal and "
        f"cannot move it (binding: thrust_max)")
    assert feas.infeasibility(problem(2, thrust_norm=norm, dynamics="nonlinear",
                                      thrust_max=0.5 * need)) is None


def test_centre_of_mass_states_are_mass_weighted():
    p = problem(2, offset=(1.0, 2.0, 3.0, 4e-3, 5e-3, 6e-3))
    x0, xf = feas.centre_of_mass_states(p)
    w = np.array([1000.0, 100.0]) / 1100.0
    np.testing.assert_allclose(x0, w[0] * np.r_[1.0, 2.0 + 10.0, 3.0 + A_EQ.positions[0, 2],
                                                  4e-3, 5e-3, 6e-3]
                               + w[1] * np.r_[0.0, 10.0, A_EQ.positions[1, 2], 0, 0, 0],
                               rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(xf, [0.0, 10.0, 0.0, 0.0, 0.0, 0.0], atol=1e-12)
