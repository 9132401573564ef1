"""The convex cross-check (issue 9, item 3): the frozen-stiffness LP in cvxpy
(momex_opt.ocp.lp, its own numpy model and exact zero-order hold) against the SCP
solver run on the same linear model (``dynamics="frozen"``, RK4 transcription), and
the exact-dynamics optimum against it.

Measured on this machine (docs/reconfiguration.md):

* HiGHS vs Clarabel (cvxpy, lp.SOLVER_DEFAULTS): 2.7e-9 relative (pair, 50 intervals),
  7.0e-9 (five-craft chain, 25 intervals);
* SCP ``feas_tol=1e-10`` vs the LP (HiGHS): 2.6e-9 (pair), 2.3e-9 (chain); "l2" norm
  (Clarabel cone program, 30 intervals): SCP 2.5e-7 above;
* at the default ``feas_tol=1e-8`` the SCP point is *below* the LP optimum by 7.1e-6
  (pair), 3.4e-6 (chain), 5.7e-6 ("l2"): its defects (2.5e-7 m, within the 1e-8
  nondimensional feasibility tolerance) buy that much;
* the exact ("hill") optimum with min_distance 5 m is 2.2 % above the frozen LP's.
"""

import dataclasses

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from momex_opt import Orbit, chain_equilibrium
from momex_opt.exceptions import InputError, SolveFailed
from momex_opt.ocp import ReconfigurationProblem, evidence, solve_reconfiguration
from momex_opt.ocp.lp import FrozenLPResult, frozen_lp
from momex_opt.ocp.models import rhs_numpy
from momex_opt.status import SolveStatus

ORBIT = Orbit(radius=6800e3)


def pair_problem(intervals=50, **kw):
    """Eq. (45) pair, (10, -100) m -> (20, -200) m in one orbit, satellite 1 offset 1 m
    radially at the start (Sec. V; issue 9, first case)."""
    a = chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)
    b = chain_equilibrium([1000.0, 100.0], [220.0], ORBIT, y=10.0)
    dev = np.zeros((2, 6))
    dev[0, 0] = 1.0
    kw.setdefault("dynamics", "frozen")
    return ReconfigurationProblem(a, b, ORBIT.period, intervals=intervals,
                                  initial_deviation=dev, **kw)


def chain_problem(intervals=25, **kw):
    """Five-craft chain of Eq. (47), 10 m -> 20 m spacing in one orbit, the top satellite
    offset 1 m radially (without the offset the optimum spends no propellant at all:
    the pushing beams re-space the chain along z by themselves)."""
    a = chain_equilibrium([1000.0] * 5, [10.0] * 4, ORBIT, y=10.0)
    b = chain_equilibrium([1000.0] * 5, [20.0] * 4, ORBIT, y=10.0)
    dev = np.zeros((5, 6))
    dev[0, 0] = 1.0
    kw.setdefault("dynamics", "frozen")
    return ReconfigurationProblem(a, b, ORBIT.period, intervals=intervals,
                                  initial_deviation=dev, **kw)


def rel(a, b):
    return abs(a - b) / abs(b)


@pytest.fixture(scope="module")
def pair():
    p = pair_problem()
    return {"problem": p, "highs": frozen_lp(p, solver="HIGHS"),
            "clarabel": frozen_lp(p, solver="CLARABEL"),
            "scp_tight": solve_reconfiguration(p, solver_options={"feas_tol": 1e-10}),
            "scp": solve_reconfiguration(p)}


@pytest.fixture(scope="module")
def pair_exact(pair):
    """The exact ("hill") problem with min_distance 5 m (without it SCP wanders)."""
    p = dataclasses.replace(pair["problem"], dynamics="hill", min_distance=5.0)
    return solve_reconfiguration(p)


# ---------------------------------------------------------------- the LP itself
def test_lp_solved_by_both_solvers_and_they_agree(pair):
    h, c = pair["highs"], pair["clarabel"]
    for r in (h, c):
        assert isinstance(r, FrozenLPResult)
        assert r.success and r.status is SolveStatus.SOLVED
        assert r.hill.shape == (51, 2, 6) and r.alpha.shape == (50, 1)
        assert r.thrust.shape == (50, 2, 3)
        # cvxpy's optimal value and the objective recomputed from the thrust
        assert rel(r.solver_objective, r.objective) < 1e-7
    # measured 2.7e-9
    assert rel(h.objective, c.objective) < 5e-8
    assert 2.8 < c.objective < 2.9          # kg m/s (measured 2.8312)


def test_lp_trajectory_is_feasible_for_the_frozen_model_by_scipy(pair):
    # independent of both: scipy DOP853 interval by interval with models.rhs_numpy
    p, r = pair["problem"], pair["clarabel"]
    ev = evidence.evaluate(p, r.hill, r.alpha, r.thrust)
    assert evidence.within(p, ev["violations"]) == []
    # measured 1.5e-13 m: the exact ZOH is exact (1e-6 m is the evidence tolerance x 5e-3)
    assert ev["violations"]["dynamics_position_m"] < 1e-9
    assert np.all(r.alpha >= 0) and np.allclose(r.alpha[-1], p.target.alpha, rtol=1e-9)
    assert rel(ev["objective"], r.objective) < 1e-12


def test_scp_on_the_frozen_model_reaches_the_lp_optimum(pair):
    lp = pair["clarabel"].objective
    tight, default = pair["scp_tight"], pair["scp"]
    assert tight.success and default.success
    # feas_tol 1e-10: measured 1.2e-10 (Clarabel), 2.6e-9 (HiGHS); the RK4 nodes of
    # the LP optimum have defects ~1e-11 (nondimensional) against the exact ZOH
    assert rel(tight.objective, lp) < 5e-8
    assert rel(tight.objective, pair["highs"].objective) < 5e-8
    # default feas_tol 1e-8, default subsolver (warm-started simplex, defect rows met
    # exactly): measured 2.7e-9 below the LP optimum, its node defects (6.4e-9 m) those
    # of the RK4 transcription itself, as with feas_tol 1e-10
    assert rel(default.objective, lp) < 5e-8
    assert default.violations["dynamics_position_m"] <= 2 * tight.violations["dynamics_position_m"]


def test_interior_point_subsolver_reaches_the_lp_optimum_too(pair):
    # Clarabel's equality rows get a free slack |e| <= feas_tol / 10 (its residuals are
    # ~1e-10): measured 7.1e-6 below the LP optimum at feas_tol 1e-8, bought by those
    # defects (so it is below, never far above), and 1.2e-10 at feas_tol 1e-10
    lp = pair["clarabel"].objective
    p = pair["problem"]
    loose = solve_reconfiguration(p, solver_options={"subsolver": "clarabel"})
    tight = solve_reconfiguration(p, solver_options={"subsolver": "clarabel", "feas_tol": 1e-10})
    assert loose.success and tight.success
    assert rel(loose.objective, lp) < 3e-5
    assert loose.objective < lp * (1 + 1e-7)
    assert rel(tight.objective, lp) < 5e-8
    assert loose.violations["dynamics_position_m"] > 10 * tight.violations["dynamics_position_m"]


def test_crude_transcription_is_seen(pair):
    # the cross-check is sensitive: one Euler step per interval moves the optimum by %
    p = pair["problem"]
    euler = frozen_lp(p, solver="CLARABEL", exact_zoh=False)
    assert euler.success
    assert rel(euler.objective, pair["clarabel"].objective) > 1e-3


def test_five_craft_chain_cross_check():
    p = chain_problem()
    h, c = frozen_lp(p, solver="HIGHS"), frozen_lp(p, solver="CLARABEL")
    s = solve_reconfiguration(p, solver_options={"feas_tol": 1e-10})
    assert h.success and c.success and s.success
    # measured 7.0e-9 and 2.3e-9 (SCP vs HiGHS)
    assert rel(h.objective, c.objective) < 5e-8
    assert rel(s.objective, h.objective) < 5e-8
    assert 3.9 < h.objective < 4.0          # kg m/s (measured 3.92908)
    ev = evidence.evaluate(p, c.hill, c.alpha, c.thrust)
    assert evidence.within(p, ev["violations"]) == []


def test_l2_norm_is_a_cone_program():
    p = pair_problem(intervals=30, thrust_norm="l2")
    c = frozen_lp(p, solver="CLARABEL")
    s = solve_reconfiguration(p, solver_options={"feas_tol": 1e-10})
    assert c.success and s.success
    # measured 2.5e-7 (SCP's Clarabel subproblems run at its default tolerances)
    assert rel(s.objective, c.objective) < 2e-6
    # the Euclidean norm is never above the sum of the axes (same problem otherwise)
    ax = frozen_lp(pair_problem(intervals=30), solver="CLARABEL")
    assert c.objective <= ax.objective * (1 + 1e-9)


def test_bounds_are_respected():
    p = pair_problem(intervals=30, thrust_max=2e-6, alpha_max=0.03, alpha_rate_max=2e-5)
    r = frozen_lp(p, solver="HIGHS")
    assert r.success
    ev = evidence.evaluate(p, r.hill, r.alpha, r.thrust)
    assert evidence.within(p, ev["violations"]) == []
    assert np.abs(r.thrust).max() <= 2e-6 * (1 + 1e-6)
    assert r.alpha.max() <= 0.03 * (1 + 1e-6)
    # a bound that binds costs propellant
    free = frozen_lp(pair_problem(intervals=30), solver="HIGHS")
    assert r.objective > free.objective * (1 + 1e-4)


# ---------------------------------------------------------------- failures
def test_infeasible_is_not_a_solution():
    p = pair_problem(intervals=10, thrust_max=1e-9)
    r = frozen_lp(p, solver="CLARABEL")
    assert not r.success and r.status is SolveStatus.INFEASIBLE
    assert r.hill is None and r.alpha is None and r.thrust is None
    assert np.isnan(r.objective)
    with pytest.raises(SolveFailed, match="infeasible") as exc:
        frozen_lp(p, solver="HIGHS", check=True)
    assert exc.value.result.status is SolveStatus.INFEASIBLE


@pytest.mark.parametrize("name", ["min_distance", "beam_clearance"])
def test_distance_constraints_are_refused_unless_ignored(name):
    p = pair_problem(intervals=10, **{name: 2.0})
    with pytest.raises(InputError, match=f"{name} = 2 m: distance constraints are "
                                         f"nonconvex") as exc:
        frozen_lp(p)
    assert exc.value.field == name
    r = frozen_lp(p, ignore_distance=True)
    assert r.success
    assert rel(r.objective, frozen_lp(pair_problem(intervals=10)).objective) < 1e-9


def test_bad_arguments():
    p = pair_problem(intervals=10)
    with pytest.raises(InputError, match="solver = 'OSQP': must be one of") as exc:
        frozen_lp(p, solver="OSQP")
    assert exc.value.field == "solver"
    with pytest.raises(InputError, match="cannot solve thrust_norm = 'l2'"):
        frozen_lp(pair_problem(intervals=10, thrust_norm="l2"), solver="HIGHS")
    with pytest.raises(InputError, match="problem is a dict"):
        frozen_lp({})


# ---------------------------------------------------------------- exact vs frozen
def test_exact_optimum_is_above_the_frozen_one(pair, pair_exact):
    # docs/reconfiguration.md: measured 2.8974 vs 2.8312 kg m/s, +2.3 % (50 intervals;
    # 2.8975, another local optimum, with Clarabel subproblems).
    # The LP ignores min_distance, but its own nodes keep 6.96 m > 5 m anyway, so it is
    # also the frozen optimum with the constraint (the exact one keeps 15.3 m here)
    lp = pair["clarabel"]
    assert pair_exact.success
    d = np.linalg.norm(lp.hill[:, 0, :3] - lp.hill[:, 1, :3], axis=1).min()
    assert d > 5.0
    gap = (pair_exact.objective - lp.objective) / lp.objective
    assert 0.005 < gap < 0.1, gap


def _fly(problem, alpha, thrust):
    """Fly piecewise-constant controls from the initial state, scipy DOP853, open loop."""
    g = rhs_numpy(problem)
    y = problem.initial_state().ravel()
    for k in range(problem.intervals):
        y = solve_ivp(lambda t, s: g(t, s, alpha[k], thrust[k]), (0.0, problem.dt), y,
                      method="DOP853", rtol=1e-12, atol=1e-12).y[:, -1]
    return y.reshape(-1, 6)


def test_frozen_controls_miss_the_target_on_the_exact_model(pair, pair_exact):
    ph = pair_exact.problem
    lp = pair["clarabel"]
    miss_lp = np.abs(_fly(ph, lp.alpha, lp.thrust)[:, :3] - ph.final_state()[:, :3]).max()
    miss_scp = np.abs(_fly(ph, pair_exact.alpha, pair_exact.thrust)[:, :3]
                      - ph.final_state()[:, :3]).max()
    # interval by interval, the LP's nodes are far from the exact flow too
    ev = evidence.evaluate(ph, lp.hill, lp.alpha, lp.thrust)
    defect_lp = ev["violations"]["dynamics_position_m"]
    defect_scp = pair_exact.violations["dynamics_position_m"]
    # measured: miss 289 m (LP) vs 1.6e-3 m (SCP: the open-loop drift of the unstable
    # in-plane motion over one orbit); interval defects 48.8 m vs 4.0e-8 m
    assert miss_lp > 1e3 * miss_scp, (miss_lp, miss_scp)
    assert miss_lp > 10.0
    assert defect_lp > 1e6 * defect_scp, (defect_lp, defect_scp)
