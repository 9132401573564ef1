"""Defects left open by the sixteenth session's red-team sweeps, fixed and pinned
(seventeenth session, issue 9).

References, none of them the code under test: Kepler's third law written out here;
the penalty weights a run records in its own history; the same problem solved with
the default tolerance.
"""

import numpy as np
import pytest

import momex_opt as mx
from momex_opt import chain_equilibrium
from momex_opt.exceptions import InputError
from momex_opt.ocp import ReconfigurationProblem, solve_reconfiguration
from momex_opt.ocp.scp import ScpOptions
from momex_opt.status import SolveStatus

ORB = mx.Orbit(radius=6800e3)


def _pair(K):
    a = chain_equilibrium([1000.0, 100.0], [110.0], ORB, y=10.0)
    b = chain_equilibrium([1000.0, 100.0], [220.0], ORB, y=10.0)
    dev = np.zeros((2, 6))
    dev[0, 0] = 1.0
    return ReconfigurationProblem(a, b, ORB.period, intervals=K, initial_deviation=dev,
                                  min_distance=5.0)


# ------------------------------------------------------------ tol
@pytest.mark.parametrize("tol", [1.0, 1.5, 1e3, 1e300])
def test_a_relative_tolerance_of_one_or_more_is_refused(tol):
    # at tol >= 1 every feasible point passes the objective test (J - J_lin <= J <
    # tol (1 + J)); tol = 1e3 also read an infeasible iterate as stationary and ended
    # "locally infeasible" on a solvable pair
    with pytest.raises(InputError, match=r"solver_options\['tol'\] = .*must be below 1") as e:
        ScpOptions.from_dict({"tol": tol})
    assert e.value.field == "solver_options"
    with pytest.raises(InputError, match="must be below 1"):
        solve_reconfiguration(_pair(8), solver_options={"tol": tol})


def test_a_loose_tolerance_does_not_raise_the_penalty_on_a_solvable_pair():
    # tol = 0.9 made every rejected step near feasibility look stationary: the penalty
    # went 100 -> 1e8 (one step from penalty_max) on this pair before it converged
    loose = solve_reconfiguration(_pair(20), solver_options={"tol": 0.9})
    tight = solve_reconfiguration(_pair(20))
    assert tight.status is SolveStatus.SOLVED and loose.status is SolveStatus.SOLVED
    pen = {h["penalty"] for h in loose.history if "penalty" in h}
    assert pen == {h["penalty"] for h in tight.history if "penalty" in h} == {100.0}
    assert loose.objective == pytest.approx(tight.objective, rel=1e-9, abs=0)


# ------------------------------------------------------------ orbit
def test_mean_motion_does_not_form_the_cube_of_the_radius():
    o = mx.Orbit(radius=1e103, mu=1e300)
    assert o.n == pytest.approx(np.sqrt(1e300 / 1e103) / 1e103, rel=1e-15, abs=0)
    r = 7.1e6
    assert mx.Orbit(radius=r).n == pytest.approx(np.sqrt(mx.constants.MU_EARTH / r ** 3),
                                                 rel=1e-15, abs=0)


# ------------------------------------------------------------ short manoeuvres
@pytest.mark.parametrize("T", [1e-3, 1.0])
def test_a_manoeuvre_far_shorter_than_an_orbit_is_solved_to_its_closed_form(T):
    # in orbital units (time 1/n) a rest-to-rest move of 110 m in 1 s needs ~4 / (n T)^2
    # ~ 3e6 units of acceleration: with the trust radius capped at 1e3 the pair ended
    # max_iter with defects 0.45 (1 s) and 3e5 (1 ms). Closed form (n T <= 1e-3: Hill's
    # terms change it by ~(n T)^2): alpha pushes the pair apart for free in the first
    # interval, the thrusters brake in the last; each satellite coasts at
    # v_i = d_i / (T - h), and the braking costs sum_i m_i v_i
    K = 10
    p = ReconfigurationProblem(_pair(K).start, _pair(K).target, T, intervals=K,
                               min_distance=5.0)
    sol = solve_reconfiguration(p)
    assert sol.status is SolveStatus.SOLVED, sol.message
    d = np.linalg.norm(p.target.positions - p.start.positions, axis=1)
    want = float(np.sum(p.start.masses * d / (T - T / K)))
    assert sol.objective == pytest.approx(want, rel=1e-5, abs=0)
    # the braking is the last interval's thrust; nothing else is spent
    assert np.abs(sol.thrust[:-1]).max() <= 1e-6 * np.abs(sol.thrust[-1]).max()


def test_a_short_approach_is_certified_at_its_optimum_not_above_it():
    # the pair brought together, 220 m -> 110 m in 1 ms over 40 intervals (along the
    # orbit normal, where the problem is a linear program): with the time unit 1/n
    # and a trust box scaled instead, the run was certified "solved" 48 % above the
    # optimum (the linearizations' constants lost to rounding at ~1e12 units). The
    # optimum: thrust towards each other in the first interval, the free beam brakes
    # in the second-last, the last holds target.alpha: sum_i m_i d_i / (T - 2 T / K)
    T, K = 1e-3, 40
    wide = chain_equilibrium([1000.0, 100.0], [220.0], ORB, y=10.0)
    near = chain_equilibrium([1000.0, 100.0], [110.0], ORB, y=10.0)
    p = ReconfigurationProblem(wide, near, T, intervals=K)
    sol = solve_reconfiguration(p)
    assert sol.status is SolveStatus.SOLVED, sol.message
    d = np.linalg.norm(p.target.positions - p.start.positions, axis=1)
    want = float(np.sum(p.start.masses * d) / (T - 2 * T / K))
    assert sol.objective == pytest.approx(want, rel=1e-6, abs=0)


@pytest.mark.parametrize("T_over", [0.1, 1.0, 2 * np.pi])
def test_the_time_unit_is_the_duration_below_one_over_n(T_over):
    from momex_opt.ocp.models import Scaling
    n = ORB.n
    p = ReconfigurationProblem(_pair(4).start, _pair(4).target, T_over / n, intervals=4)
    sc = Scaling.of(p)
    if T_over >= 1.0:
        assert sc.n == n and sc.w == 1.0
    else:
        assert sc.n == pytest.approx(n / T_over, rel=1e-15, abs=0)
        assert sc.w == pytest.approx(T_over, rel=1e-15, abs=0)
    assert sc.speed == pytest.approx(sc.ell * sc.n, rel=1e-15, abs=0)
    assert sc.accel == pytest.approx(sc.ell * sc.n ** 2, rel=1e-15, abs=0)
