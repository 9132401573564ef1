"""The frozen-stiffness LP's model, discretizations, units and refusals, on small cases
that solve in milliseconds (mutation survivors of issue 13, momex_opt.ocp.lp).

References: the frozen force law of the module docstring written out here per link
(alpha e + alpha0 / |r0| (I - e e^T)(r_i - r_j - r0)), whose Jacobians are taken column
by column; the ZOH of a diagonal system in closed form ((e^{a dt} - 1) / a); explicit
Euler iterated by hand; the objective recomputed from the returned thrust; the rules of
frozen_lp's docstring typed here.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from momex_opt import Orbit, chain_equilibrium, chain_equilibrium_from_positions
from momex_opt.exceptions import InputError, SolveFailed
from momex_opt.ocp import ReconfigurationProblem
from momex_opt.ocp import lp
from momex_opt.status import SolveStatus

from conftest import mean_motion

ORBIT = Orbit(radius=6800e3)
N_K = mean_motion(6800e3)
THREE = chain_equilibrium_from_positions([1000.0, 100.0, 10.0], [10.0, -50.0, -500.0], ORBIT)
HALF = chain_equilibrium_from_positions([1000.0, 100.0, 10.0], [5.0, -25.0, -250.0], ORBIT)


def pair(K=4, offset=1.0, **kw):
    a = chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)
    b = chain_equilibrium([1000.0, 100.0], [220.0], ORBIT, y=10.0)
    dev = np.zeros((2, 6))
    dev[0, 0] = offset
    kw.setdefault("dynamics", "frozen")
    return ReconfigurationProblem(a, b, kw.pop("duration", ORBIT.period), intervals=K,
                                  initial_deviation=dev, **kw)


def frozen_rhs(problem, x, u):
    """x' of the frozen model, written out (x = hill.ravel(), u = [alpha, thrust])."""
    eq = problem.start
    N, L, n = eq.nsats, eq.nlinks, N_K
    h = x.reshape(N, 6)
    acc = u[L:].reshape(N, 3).copy()
    p0 = problem.initial_state()[:, :3]
    for l, (i, j) in enumerate(eq.links.tolist()):
        r0 = p0[i] - p0[j]
        e = r0 / np.sqrt(r0 @ r0)
        k = eq.alpha[l] / np.sqrt(r0 @ r0)
        dr = h[i, :3] - h[j, :3] - r0
        f = u[l] * e + k * (dr - e * (e @ dr))
        acc[i] += f / eq.masses[i]
        acc[j] -= f / eq.masses[j]
    out = np.zeros((N, 6))
    out[:, :3] = h[:, 3:]
    out[:, 3] = 3 * n * n * h[:, 0] + 2 * n * h[:, 4] + acc[:, 0]
    out[:, 4] = -2 * n * h[:, 3] + acc[:, 1]
    out[:, 5] = -n * n * h[:, 2] + acc[:, 2]
    return out.ravel()


@pytest.mark.parametrize("dev_scale", [0.0, 1.0])
def test_frozen_model_is_the_force_law_written_out(dev_scale):
    rng = np.random.default_rng(3)
    dev = dev_scale * rng.normal(size=(3, 6)) * [1, 1, 1, 1e-3, 1e-3, 1e-3]
    dev[:, :2] += dev_scale * 2.0                     # beams off the z axis
    p = ReconfigurationProblem(THREE, HALF, 3000.0, intervals=3, initial_deviation=dev)
    A, B, c = lp.frozen_model(p)
    assert A.shape == (18, 18) and B.shape == (18, 2 + 9) and c.shape == (18,)
    x0, u0 = np.zeros(18), np.zeros(11)
    c_ref = frozen_rhs(p, x0, u0)
    A_ref = np.column_stack([frozen_rhs(p, e, u0) - c_ref for e in np.eye(18)])
    B_ref = np.column_stack([frozen_rhs(p, x0, e) - c_ref for e in np.eye(11)])
    scale = np.abs(A_ref).max()
    np.testing.assert_allclose(A, A_ref, rtol=1e-9, atol=1e-12 * scale)
    np.testing.assert_allclose(B, B_ref, rtol=1e-9, atol=1e-15)
    # c = -KP r0 / m vanishes but for rounding: (I - e e^T) r0 = 0
    np.testing.assert_allclose(c, c_ref, rtol=0, atol=1e-12 * THREE.alpha.max() / 10.0)
    # at the start state with the start forces, the frozen force is the true beam force
    x = p.initial_state().ravel()
    u = np.r_[THREE.alpha, np.zeros(9)]
    np.testing.assert_allclose(A @ x + B @ u + c, frozen_rhs(p, x, u), rtol=1e-9,
                               atol=1e-15)


def test_discretize_is_the_closed_form_zoh():
    a = np.array([-0.3, 0.2])
    A = np.diag(a)
    B = np.array([[1.0, 2.0], [0.5, -1.0]])
    c = np.array([0.7, -0.4])
    dt = 1.7
    Ad, Bd, cd = lp.discretize(A, B, c, dt)
    phi = (np.exp(a * dt) - 1) / a
    np.testing.assert_allclose(Ad, np.diag(np.exp(a * dt)), rtol=1e-13)
    np.testing.assert_allclose(Bd, phi[:, None] * B, rtol=1e-13)
    np.testing.assert_allclose(cd, phi * c, rtol=1e-13)
    # and on the frozen pair model, against scipy's integration of x' = A x + B u + c
    p = pair(K=4)
    A, B, c = lp.frozen_model(p)
    Ad, Bd, cd = lp.discretize(A, B, c, p.dt)
    u = np.r_[0.02, 1e-6 * np.arange(1.0, 7.0)]
    x = p.initial_state().ravel()
    y = solve_ivp(lambda t, y: A @ y + B @ u + c, (0, p.dt), x, method="DOP853",
                  rtol=1e-12, atol=1e-12).y[:, -1]
    np.testing.assert_allclose(Ad @ x + Bd @ u + cd, y, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("steps", [1, 2, 3])
def test_euler_zoh_is_euler_iterated(steps):
    rng = np.random.default_rng(steps)
    A, B, c = rng.normal(size=(3, 3)), rng.normal(size=(3, 2)), rng.normal(size=3)
    dt = 0.3
    Ad, Bd, cd = lp._euler_zoh(A, B, c, dt, steps=steps)
    x, u = rng.normal(size=3), rng.normal(size=2)
    y = x.copy()
    for _ in range(steps):
        y = y + dt / steps * (A @ y + B @ u + c)
    np.testing.assert_allclose(Ad @ x + Bd @ u + cd, y, rtol=1e-13)
    if steps == 1:
        np.testing.assert_allclose(Ad, np.eye(3) + dt * A, rtol=1e-15)
        np.testing.assert_allclose(Bd, dt * B, rtol=1e-15)
        np.testing.assert_allclose(cd, dt * c, rtol=1e-15)
    assert lp._euler_zoh(A, B, c, dt)[0].tolist() == (np.eye(3) + dt * A).tolist()


def test_units_and_thrust_unit():
    p = pair(K=2, offset=0.0)
    ell = p.target.length_scale                    # the longer pair's largest |z|
    assert ell == np.abs(p.target.positions).max() > p.start.length_scale
    assert lp._units(p) == (ell, p.n, 1000.0)
    dev = np.zeros((2, 6))
    dev[1, 1] = 5000.0                                  # a deviation larger than both
    q = pair(K=2, offset=0.0, duration=p.duration)
    q = ReconfigurationProblem(q.start, q.target, q.duration, intervals=2,
                               initial_deviation=dev)
    assert lp._units(q)[0] == 5000.0
    # a pair 0.2 mm long (length scale 0.1 mm): the 1 mm floor
    tiny = chain_equilibrium([1e3, 2e3], [2e-4], ORBIT)
    r = ReconfigurationProblem(tiny, tiny, 100.0, intervals=1)
    assert tiny.length_scale < 1e-3 and lp._units(r) == (1e-3, r.n, 2e3)
    # thrust unit ell / duration^2, at most ell n^2 (for n duration < 1)
    tau = N_K * p.duration
    assert lp._thrust_unit(p, 2.0, N_K) == pytest.approx(2.0 * N_K**2 / tau**2, rel=1e-14)
    short = pair(K=2, duration=0.5 / N_K)
    assert lp._thrust_unit(short, 2.0, N_K) == 2.0 * N_K**2
    edge = pair(K=2, duration=1.0 / N_K)
    assert lp._thrust_unit(edge, 2.0, N_K) == pytest.approx(2.0 * N_K**2, rel=1e-14)


def test_refusals_by_their_whole_message():
    p = pair(K=2)
    cases = [
        (dict(problem={}), "problem", "problem is a dict: must be a ReconfigurationProblem"),
        (dict(problem=p, solver="highs"), "solver",
         "solver = 'highs': must be one of ('HIGHS', 'CLARABEL')"),
        (dict(problem=pair(K=2, thrust_norm="l2")), "solver",
         "solver = 'HIGHS' cannot solve thrust_norm = 'l2' (second-order cones): use "
         "solver='CLARABEL'"),
        (dict(problem=pair(K=2, min_distance=2.5)), "min_distance",
         "min_distance = 2.5 m: distance constraints are nonconvex and not part of the "
         "frozen-stiffness LP; pass ignore_distance=True to solve without them"),
        (dict(problem=pair(K=2, beam_clearance=1.5), solver="CLARABEL"), "beam_clearance",
         "beam_clearance = 1.5 m: distance constraints are nonconvex and not part of the "
         "frozen-stiffness LP; pass ignore_distance=True to solve without them")]
    for kw, field, message in cases:
        with pytest.raises(InputError) as e:
            lp.frozen_lp(**kw)
        assert e.value.field == field and str(e.value) == message


@pytest.mark.parametrize("solver", ["HIGHS", "CLARABEL"])
def test_small_solution_recomputed(solver):
    p = pair(K=4, alpha_max=0.05, alpha_rate_max=1e-4, thrust_max=1e-3, isp=250.0)
    r = lp.frozen_lp(p, solver=solver)
    assert r.success and r.status is SolveStatus.SOLVED and r.solver == solver
    assert r.message == f"cvxpy {solver}: optimal"
    np.testing.assert_array_equal(r.t, np.linspace(0.0, p.duration, 5))
    assert r.hill.shape == (5, 2, 6) and r.alpha.shape == (4, 1) and r.thrust.shape == (4, 2, 3)
    np.testing.assert_allclose(r.hill[0], p.initial_state(), atol=1e-9)
    np.testing.assert_allclose(r.hill[-1], p.final_state(), atol=1e-7)
    # the nodes follow from the controls through the frozen model (scipy)
    A, B, c = lp.frozen_model(p)
    for k in range(4):
        u = np.r_[r.alpha[k], r.thrust[k].ravel()]
        y = solve_ivp(lambda t, y: A @ y + B @ u + c, (0, p.dt), r.hill[k].ravel(),
                      method="DOP853", rtol=1e-12, atol=1e-12).y[:, -1]
        np.testing.assert_allclose(y[:6 * 2].reshape(2, 6)[:, :3], r.hill[k + 1][:, :3],
                                   atol=1e-6)
    w = np.array([1000.0, 100.0]) / (9.80665 * 250.0)
    objective = (w * np.abs(r.thrust).sum(axis=2)).sum() * p.dt
    assert r.objective == pytest.approx(objective, rel=1e-12)
    assert r.solver_objective == pytest.approx(objective, rel=1e-6)
    assert r.alpha[-1, 0] == pytest.approx(p.target.alpha[0], rel=1e-7)
    assert (r.alpha >= 0).all() and r.alpha.max() <= 0.05 * (1 + 1e-7)
    assert np.abs(np.diff(r.alpha[:, 0])).max() <= 1e-4 * p.dt * (1 + 1e-6)
    assert np.abs(r.thrust).max() <= 1e-3 * (1 + 1e-7)
    assert r.solve_time > 0 and r.solver_time is not None and r.solver_time >= 0
    assert isinstance(r.stats["iterations"], int) and r.stats["solver_name"] == solver


def test_l2_small_solution_recomputed():
    p = pair(K=4, thrust_norm="l2", objective="delta_v", thrust_max=1e-3)
    r = lp.frozen_lp(p, solver="CLARABEL")
    assert r.success
    objective = np.linalg.norm(r.thrust, axis=2).sum() * p.dt
    assert r.objective == pytest.approx(objective, rel=1e-12)
    assert r.solver_objective == pytest.approx(objective, rel=1e-6)
    assert np.linalg.norm(r.thrust, axis=2).max() <= 1e-3 * (1 + 1e-7)


def test_one_interval_holds_the_target_force_without_a_rate_limit():
    # K = 1: the only alpha is the target's, the rate limit has no pair to bound
    a = chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)
    p = ReconfigurationProblem(a, a, 100.0, intervals=1, alpha_rate_max=1e-12)
    r = lp.frozen_lp(p)
    assert r.success
    assert r.alpha[0, 0] == pytest.approx(p.target.alpha[0], rel=1e-7)


def test_lone_satellite_has_no_alpha():
    lone = chain_equilibrium([5.0], [], ORBIT)
    dev = np.zeros((1, 6))
    dev[0, 0] = 1.0
    p = ReconfigurationProblem(lone, lone, 1000.0, intervals=3, initial_deviation=dev)
    r = lp.frozen_lp(p)
    assert r.success and r.alpha.shape == (3, 0)
    assert r.objective == pytest.approx(5.0 * np.abs(r.thrust).sum() * p.dt / 1, rel=1e-12)


def test_a_failed_solve_is_reported_and_raised():
    p = pair(K=3, thrust_max=1e-12)
    r = lp.frozen_lp(p, solver="CLARABEL")
    assert not r.success and r.status is SolveStatus.INFEASIBLE
    assert r.message == "cvxpy CLARABEL: infeasible"
    assert np.isnan(r.objective) and np.isnan(r.solver_objective)
    assert (r.hill, r.alpha, r.thrust) == (None, None, None)
    np.testing.assert_array_equal(r.t, np.linspace(0.0, p.duration, 4))
    with pytest.raises(SolveFailed) as e:
        lp.frozen_lp(p, solver="CLARABEL", check=True)
    assert str(e.value).startswith("frozen-stiffness LP not solved: cvxpy CLARABEL: infeasible")
    assert e.value.result.status is SolveStatus.INFEASIBLE


def test_solver_options_override_the_defaults():
    # one iteration of Clarabel cannot converge: not a solution
    r = lp.frozen_lp(pair(K=4), solver="CLARABEL", solver_options={"max_iter": 1})
    assert not r.success and r.status is not SolveStatus.SOLVED
    assert r.hill is None
