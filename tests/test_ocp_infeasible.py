"""A proof of infeasibility: the thrust the centre of mass needs (momex_opt.ocp.feasibility).

The references are independent of the module: the Clohessy-Wiltshire closed-form state
transition (Curtis, Orbital Mechanics, Eq. 7.53 ff.), scipy integration of Hill's
equations written out here, the problem's own numpy right-hand side, and a second
solver (cvxpy/Clarabel for the linprog/HiGHS LP).
"""

import dataclasses

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from momex_opt import Orbit, chain_equilibrium
from momex_opt.exceptions import SolveFailed
from momex_opt.ocp import ReconfigurationProblem, solve_reconfiguration
from momex_opt.ocp import feasibility as feas
from momex_opt.ocp.models import rhs_numpy
from momex_opt.status import SolveStatus

ORBIT = Orbit(radius=6800e3)


def pair_problem(K=40, offset=1.0, **kw):
    a = chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)
    b = chain_equilibrium([1000.0, 100.0], [220.0], ORBIT, y=10.0)
    dev = np.zeros((2, 6))
    dev[0, 0] = offset
    return ReconfigurationProblem(a, b, ORBIT.period, intervals=K, initial_deviation=dev,
                                  min_distance=5.0, **kw)


def cw_phi(n, t):
    """Clohessy-Wiltshire state transition, x radial, y along-track, z normal."""
    s, c = np.sin(n * t), np.cos(n * t)
    return np.array([
        [4 - 3 * c, 0, 0, s / n, 2 * (1 - c) / n, 0],
        [6 * (s - n * t), 1, 0, -2 * (1 - c) / n, (4 * s - 3 * n * t) / n, 0],
        [0, 0, c, 0, 0, s / n],
        [3 * n * s, 0, 0, c, 2 * s, 0],
        [-6 * n * (1 - c), 0, 0, -2 * s, 4 * c - 3, 0],
        [0, 0, -n * s, 0, 0, c]])


def hill_rhs(n):
    def f(t, x, c):
        return np.r_[x[3:], 3 * n * n * x[0] + 2 * n * x[4] + c[0],
                     -2 * n * x[3] + c[1], -n * n * x[2] + c[2]]
    return f


def test_com_matrices_are_the_cw_transition_and_its_held_input():
    n, dt = ORBIT.n, 0.137 * ORBIT.period
    A, B = feas.com_matrices(n, dt)
    np.testing.assert_allclose(A, cw_phi(n, dt), rtol=0, atol=1e-12 * dt)
    c = np.array([1e-5, -2e-5, 3e-5])
    x = solve_ivp(hill_rhs(n), (0, dt), np.zeros(6), args=(c,), rtol=1e-12, atol=1e-15).y[:, -1]
    np.testing.assert_allclose(B @ c, x, rtol=1e-9, atol=1e-15)


@pytest.mark.parametrize("dynamics", ["hill", "frozen"])
def test_exchange_forces_do_not_move_the_centre_of_mass(dynamics):
    # the premise of the proof, on the optimizer's own model: at random states and
    # exchange forces, the mass-weighted acceleration is Hill's free-body law plus the
    # mass-weighted thrust
    p = pair_problem(dynamics=dynamics)
    g = rhs_numpy(p)
    m = np.asarray(p.start.masses)
    n = p.n
    rng = np.random.default_rng(5)
    for _ in range(5):
        h = p.initial_state() + rng.normal(scale=[3, 3, 3, 1e-2, 1e-2, 1e-2], size=(2, 6))
        alpha = rng.uniform(0, 0.05, size=p.nlinks)
        thrust = rng.normal(scale=1e-5, size=(2, 3))
        d = g(0.0, h.ravel(), alpha, thrust).reshape(2, 6)
        com = m @ h / m.sum()
        expect = hill_rhs(n)(0.0, com, m @ thrust / m.sum())
        np.testing.assert_allclose(m @ d / m.sum(), expect, rtol=1e-12, atol=1e-18)


def test_needed_thrust_moves_the_centre_of_mass_and_is_minimal():
    p = pair_problem()
    r = feas.com_thrust_needed(p)
    assert r["status"] is SolveStatus.SOLVED
    # flown through Hill's equations with scipy, the mean thrust reaches the target
    x0, xf = feas.centre_of_mass_states(p)
    m = np.asarray(p.start.masses)
    np.testing.assert_allclose(x0[:3], m @ p.initial_state()[:, :3] / m.sum(), atol=1e-12)
    x = x0.copy()
    for k in range(p.intervals):
        x = solve_ivp(hill_rhs(p.n), (0, p.dt), x, args=(r["thrust"][k],), rtol=1e-12,
                      atol=1e-15).y[:, -1]
    np.testing.assert_allclose(x[:3], xf[:3], atol=1e-8)
    np.testing.assert_allclose(x[3:], xf[3:], atol=1e-11)
    assert np.abs(r["thrust"]).max() <= r["needed"] * (1 + 1e-9)
    # minimal: a second solver (cvxpy, Clarabel) on the same program written out
    import cvxpy as cp
    A, B = feas.com_matrices(p.n, p.dt)
    c = cp.Variable((p.intervals, 3))
    expr = x0
    for k in range(p.intervals):
        expr = A @ expr + B @ c[k]
    scale = 1e6
    prob = cp.Problem(cp.Minimize(cp.max(cp.abs(c * scale))), [expr == xf])
    prob.solve(solver=cp.CLARABEL)
    assert prob.status == "optimal"
    assert abs(prob.value / scale - r["needed"]) <= 1e-6 * r["needed"]


def test_needed_thrust_is_linear_in_the_offset_and_ordered_by_norm():
    base = feas.com_thrust_needed(pair_problem(offset=1.0))["needed"]
    assert feas.com_thrust_needed(pair_problem(offset=2.0))["needed"] == pytest.approx(
        2 * base, rel=1e-6)
    l2 = feas.com_thrust_needed(pair_problem(thrust_norm="l2"))["needed"]
    # the Euclidean ball sits inside the box and contains the box shrunk by sqrt(3)
    assert base * (1 - 1e-6) <= l2 <= np.sqrt(3) * base * (1 + 1e-6)


def test_no_offset_needs_no_thrust():
    # start and target share their centre of mass (1000 * 10 = 100 * 100 about y)
    r = feas.com_thrust_needed(pair_problem(offset=0.0))
    assert r["needed"] < 1e-15


@pytest.mark.parametrize("norm", ["axis", "l2"])
def test_thrust_below_the_centre_of_mass_need_is_infeasible(norm):
    need = feas.com_thrust_needed(pair_problem(thrust_norm=norm))["needed"]
    p = pair_problem(thrust_norm=norm, thrust_max=0.9 * need)
    sol = solve_reconfiguration(p)
    assert sol.status is SolveStatus.INFEASIBLE and not sol.success
    assert "thrust_max" in sol.message and "centre of mass" in sol.message
    assert f"{0.9 * need:.6g}" in sol.message and f"{need:.6g}" in sol.message
    assert sol.iterations == 0           # proven before any SCP subproblem
    with pytest.raises(SolveFailed, match="infeasible"):
        solve_reconfiguration(p, check=True)


def test_no_claim_at_or_above_the_need_or_for_the_nonlinear_model():
    need = feas.com_thrust_needed(pair_problem())["needed"]
    assert feas.infeasibility(pair_problem(thrust_max=need * (1 + 1e-3))) is None
    assert feas.infeasibility(pair_problem(thrust_max=need * (1 - 1e-3))) is not None
    assert feas.infeasibility(pair_problem(thrust_max=0.5 * need,
                                           dynamics="nonlinear")) is None
    assert feas.infeasibility(pair_problem()) is None        # no thrust bound: no claim
