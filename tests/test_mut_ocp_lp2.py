"""The frozen-stiffness LP (momex_opt.ocp.lp), second pass of mutation survivors (issue 13):
the rate limit on two intervals, the "l2" cone of every satellite of a three-craft
formation, and a solver that raises.

References: the rules of frozen_lp's docstring typed here (|alpha_{k+1} - alpha_k| <=
alpha_rate_max dt, the first step from start.alpha included; the slack of each satellite is its own thrust norm, so the optimal
value cvxpy reports equals the objective recomputed from the returned thrust), the same
problem solved without the limit (where the limit must bind), and cvxpy's own error
text for a solver that fails.
"""

import numpy as np
import pytest

from momex_opt.exceptions import InputError
from momex_opt.ocp import ReconfigurationProblem
from momex_opt.ocp import lp
from momex_opt.status import SolveStatus

from test_mut_ocp_lp import HALF, THREE, pair


def test_rate_limit_binds_on_two_intervals():
    # K = 2: the step from start.alpha (held before t = 0) to alpha_0, and from alpha_0
    # to alpha_1 = the target's. Going from start to target in two steps needs 2.27e-6
    # N/s; without the limit the optimum's second step is 3.41e-6 N/s. With 3e-6 that
    # step is exactly rate dt and the first stays within it.
    rate = 3e-6
    free = lp.frozen_lp(pair(K=2))
    p = pair(K=2, alpha_rate_max=rate)
    s0, a1 = p.start.alpha[0], p.target.alpha[0]
    assert abs(a1 - s0) <= 2 * rate * p.dt
    assert free.success and abs(np.diff(free.alpha[:, 0])[0]) > 1.1 * rate * p.dt
    r = lp.frozen_lp(p)
    assert r.success
    first, step = abs(r.alpha[0, 0] - s0), abs(r.alpha[1, 0] - r.alpha[0, 0])
    assert first <= rate * p.dt * (1 + 1e-6) and step <= rate * p.dt * (1 + 1e-6)
    assert step == pytest.approx(rate * p.dt, rel=1e-4)      # binding
    assert r.alpha[1, 0] == pytest.approx(p.target.alpha[0], rel=1e-7)
    assert r.objective > free.objective * (1 + 1e-6)


def test_rate_limit_counts_the_first_step_from_the_start_alpha():
    # K = 2 again, at the smallest rate that goes from start to target in two steps
    # (2.27e-6 N/s): the only way is to split the change evenly, both steps rate dt,
    # where the free optimum puts alpha_0 a quarter of the way
    free = lp.frozen_lp(pair(K=2))
    p0 = pair(K=2)
    s0, a1 = p0.start.alpha[0], p0.target.alpha[0]
    rate = abs(a1 - s0) / (2 * p0.dt) * (1 + 1e-9)
    assert abs(free.alpha[0, 0] - s0) < 0.6 * rate * p0.dt
    r = lp.frozen_lp(pair(K=2, alpha_rate_max=rate))
    assert r.success
    assert r.alpha[0, 0] == pytest.approx(0.5 * (s0 + a1), rel=1e-6)
    # a rate that cannot make it is refused before any solver, naming the field
    with pytest.raises(InputError, match=r"alpha_rate_max\[0\].*too small.*start.alpha"):
        pair(K=2, alpha_rate_max=0.99 * abs(a1 - s0) / (2 * p0.dt))


def test_l2_slack_is_each_satellites_own_norm_three_craft():
    # three satellites, all thrusting: the slack of satellite i bounds ||thrust_i|| and
    # nothing else, so cvxpy's optimum equals the objective recomputed from the thrust
    dev = np.zeros((3, 6))
    dev[0, 0] = 1.0
    dev[2, 1] = 2.0
    p = ReconfigurationProblem(THREE, HALF, 3000.0, intervals=3, initial_deviation=dev,
                               thrust_norm="l2", dynamics="frozen")
    r = lp.frozen_lp(p, solver="CLARABEL")
    assert r.success
    assert np.abs(r.thrust[:, 2, 0]).max() > 1e-8          # the x thrust of satellite 3
    w = np.asarray(THREE.masses, float)
    objective = (w * np.linalg.norm(r.thrust, axis=2)).sum() * p.dt
    assert r.objective == pytest.approx(objective, rel=1e-12)
    assert r.solver_objective == pytest.approx(objective, rel=1e-7)


def test_l2_thrust_bound_applies_to_each_satellite_three_craft():
    dev = np.zeros((3, 6))
    dev[0, 0] = 1.0
    dev[2, 1] = 2.0
    free = ReconfigurationProblem(THREE, HALF, 3000.0, intervals=3, initial_deviation=dev,
                                  thrust_norm="l2", dynamics="frozen")
    peak = np.linalg.norm(lp.frozen_lp(free, solver="CLARABEL").thrust, axis=2).max(axis=0)
    tmax = 0.8 * peak.max()
    p = ReconfigurationProblem(THREE, HALF, 3000.0, intervals=3, initial_deviation=dev,
                               thrust_norm="l2", dynamics="frozen", thrust_max=tmax)
    r = lp.frozen_lp(p, solver="CLARABEL")
    assert r.success
    norms = np.linalg.norm(r.thrust, axis=2)
    assert norms.max() <= tmax * (1 + 1e-6)
    w = np.asarray(THREE.masses, float)
    assert r.solver_objective == pytest.approx((w * norms).sum() * p.dt, rel=1e-7)


def test_a_solver_that_raises_is_a_numerical_error():
    # Clarabel refuses a step fraction above 1: cvxpy raises SolverError, which the
    # result reports as "solver_error" with cvxpy's text, not as an exception
    r = lp.frozen_lp(pair(K=2), solver="CLARABEL", solver_options={"max_step_fraction": 2.0})
    assert not r.success and r.status is SolveStatus.NUMERICAL_ERROR
    assert r.message == "cvxpy CLARABEL: solver_error"
    assert r.stats["error"].startswith("Solver 'CLARABEL' failed")
    assert (r.hill, r.alpha, r.thrust) == (None, None, None)
    assert np.isnan(r.objective)


def test_a_failed_solve_keeps_its_solver_record():
    # infeasible (thrust bound 1e-12 m/s^2): success is the bool False, and the result
    # still carries the solver's name, own time, iteration count and the call's wall time
    p = pair(K=3, thrust_max=1e-12)
    t0 = __import__("time").perf_counter()
    r = lp.frozen_lp(p, solver="CLARABEL")
    wall = __import__("time").perf_counter() - t0
    assert r.success is False and r.status is SolveStatus.INFEASIBLE
    assert r.solver == "CLARABEL"
    assert 0.0 < r.solve_time <= wall
    assert r.solver_time is not None and 0.0 <= r.solver_time <= r.solve_time
    assert isinstance(r.stats["iterations"], int) and r.stats["iterations"] > 0
    assert r.stats["solver_name"] == "CLARABEL"


def test_solve_time_is_the_calls_wall_time():
    import time
    t0 = time.perf_counter()
    r = lp.frozen_lp(pair(K=2))
    wall = time.perf_counter() - t0
    assert r.success and 0.0 < r.solve_time <= wall


def test_length_unit_of_a_start_longer_than_the_target():
    # the start is the longer pair: its length scale is the unit (not the target's)
    q = pair(K=2, offset=0.0)
    p = ReconfigurationProblem(q.target, q.start, q.duration, intervals=2)
    ell = p.start.length_scale
    assert ell == np.abs(p.start.positions).max() > p.target.length_scale
    assert lp._units(p)[0] == ell


def test_length_unit_ignores_the_velocity_deviation():
    # a 0.2 mm pair (1 mm floor) with a 0.5 m/s radial velocity deviation: velocities
    # are not lengths, the unit stays 1 mm
    from momex_opt import chain_equilibrium

    from test_mut_ocp_lp import ORBIT
    tiny = chain_equilibrium([1e3, 2e3], [2e-4], ORBIT)
    dev = np.zeros((2, 6))
    dev[0, 3] = 0.5
    dev[1, 3:] = [0.4, 0.3, 0.2]
    r = ReconfigurationProblem(tiny, tiny, 100.0, intervals=1, initial_deviation=dev)
    assert lp._units(r)[0] == 1e-3


@pytest.mark.parametrize("seed", [3, 4, 5])
def test_frozen_constant_term_is_zero_to_rounding(seed):
    # c = -sum_l +-KP_l r0_l / m_k with (I - e e^T) r0 = 0 for e = r0 / |r0|: zero in
    # exact arithmetic. Its float value must stay at the rounding of the beam forces on
    # satellite k, a few eps x sum_l alpha_l / m_k (masses 1000, 100, 10 kg)
    rng = np.random.default_rng(seed)
    dev = rng.normal(size=(3, 6)) * [1, 1, 1, 1e-3, 1e-3, 1e-3]
    dev[:, :2] += 2.0
    p = ReconfigurationProblem(THREE, HALF, 3000.0, intervals=3, initial_deviation=dev)
    c = lp.frozen_model(p)[2].reshape(3, 6)
    eps = np.finfo(float).eps
    for k in range(3):
        near = [l for l, ln in enumerate(THREE.links.tolist()) if k in ln]
        bound = 16 * eps * THREE.alpha[near].sum() / THREE.masses[k]
        assert np.abs(c[k, :3]).max() == 0.0
        assert np.abs(c[k, 3:]).max() <= bound, (k, np.abs(c[k, 3:]).max(), bound)
