"""replay() and the held PD laws against a red-team sweep (seventeenth session).

References, none of them the code under test: the plan's own arrays (the thrust it
holds per sample, written out here with plain loops), the simulation's last sample,
Jury's closed-form stability boundary of the held double integrator
(``kd T <= 2``, ``kp T <= 2 kd``), and the held Hill dynamics propagated with scipy's
``solve_ivp`` over one period (not the matrix exponential of the check).
"""

import dataclasses
import json
from decimal import Decimal
from fractions import Fraction

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import momex_opt as mx
from momex_opt import InputError
from momex_opt.ocp import (ReconfigurationProblem, ReconfigurationSolution, replay,
                           solve_reconfiguration)
from momex_opt.sim.controllers import HELD_GROWTH_MAX, check_held_pd
from momex_opt.status import SolveStatus

ORB = mx.Orbit(6800e3)
PAIR = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORB, y=10.0)
WIDE = mx.chain_equilibrium([1000.0, 100.0], [220.0], ORB, y=10.0)


def _held(K, thrust, duration=None, deviation=None):
    """A hand-made plan of the station-keeping problem PAIR -> PAIR: every node at the
    equilibrium (the first at the initial state), the given thrust (K, 2, 3)."""
    duration = ORB.period if duration is None else duration
    p = ReconfigurationProblem(PAIR, PAIR, duration, intervals=K, initial_deviation=deviation)
    hill = np.zeros((K + 1, 2, 6))
    hill[:, :, :3] = PAIR.positions
    hill[0] = p.initial_state()
    return ReconfigurationSolution(
        status=SolveStatus.SOLVED, success=True, message="hand-made",
        t=np.linspace(0.0, duration, K + 1), hill=hill, alpha=np.tile(PAIR.alpha, (K, 1)),
        thrust=np.asarray(thrust, float), delta_v=np.zeros(2), propellant=0.0, objective=0.0,
        violations={}, tolerances={}, iterations=0, solve_time=0.0, method="hand",
        history=[], kkt={}, extra={}, problem=p)


def _alternating(K, size=1e-9):
    thrust = np.zeros((K, 2, 3))
    thrust[:, 0, 2] = size * (np.arange(K) % 2)
    return thrust


# ------------------------------------------------------------ the held plan
def test_many_intervals_are_each_flown_with_their_own_controls():
    # the default control period was min(diff(t)), a rounding step short of the
    # interval at K = 5000, so the samples drifted below the nodes and 3666 of the
    # 5000 intervals flew the previous interval's thrust
    K = 5000
    sol = _held(K, _alternating(K))
    t = sol.t
    mid = 0.5 * (t[1:] + t[:-1])
    r = replay(sol, j2=False, tracking="none", t_eval=np.append(mid, t[-1]), rtol=1e-6,
               atol=1e-4)
    assert r.control_period == ORB.period / K
    flown = r.simulation.thrust[:-1, 0, 2]
    np.testing.assert_array_equal(flown, sol.thrust[:, 0, 2])


@pytest.mark.parametrize("extra", [dict(max_thrust=3e-9), dict(control_period="1.5 dt"),
                                   dict(max_thrust=3e-9, control_period="1.5 dt")])
def test_open_loop_spends_exactly_the_held_feedforward(extra):
    # tracking = "none" has no feedback: its "tracking" delta-v must be zero whatever
    # the saturation and the sampling (it read -1.59 and +1.21 kg m/s before)
    K = 8
    rng = np.random.default_rng(3)
    thrust = rng.normal(0.0, 4e-9, (K, 2, 3))
    sol = _held(K, thrust, duration=0.1 * ORB.period)
    dt = sol.problem.dt
    kw = dict(extra)
    if kw.get("control_period") == "1.5 dt":
        kw["control_period"] = 1.5 * dt
    r = replay(sol, j2=False, tracking="none", rtol=1e-11, **kw)
    Tc = kw.get("control_period", dt)
    cap = kw.get("max_thrust", np.inf)
    want = np.zeros(2)
    s = 0.0
    while s < sol.t[-1] - 1e-9 * dt:                      # the held segments, by hand
        end = min(s + Tc, sol.t[-1])
        k = min(int((s + 1e-9 * dt) // dt), K - 1)
        for i in range(2):
            want[i] += min(float(np.linalg.norm(thrust[k, i])), cap) * (end - s)
        s = end
    np.testing.assert_allclose(r.feedforward_delta_v, want, rtol=1e-12)
    np.testing.assert_allclose(r.simulation.delta_v, want, rtol=1e-8)
    assert abs(r.tracking_propellant_kg_m_s) <= 1e-8 * float(PAIR.masses @ want)


def test_a_t_eval_that_ends_before_the_run_is_refused():
    sol = _held(40, np.zeros((40, 2, 3)))
    T = sol.t[-1]
    with pytest.raises(InputError) as e:
        replay(sol, j2=False, t_eval=np.arange(0.0, T, 600.0))
    assert e.value.field == "t_eval"
    assert str(e.value) == (f"t_eval ends at 5400.0 s: it must end at the end of the run, "
                            f"{float(T)!r} s (the manoeuvre plus orbits_after), where the "
                            f"terminal errors and the delta-v are read")
    r = replay(sol, j2=False, t_eval=np.linspace(0.0, T, 7))
    assert r.simulation.t[-1] == T
    d = r.simulation.hill[-1][:, :3] - PAIR.positions
    np.testing.assert_allclose(r.terminal_position_error_m, np.linalg.norm(d, axis=1),
                               rtol=1e-14)


# ------------------------------------------------------------ another problem's plan
def test_a_plan_is_refused_against_a_problem_it_does_not_solve():
    sol = _held(10, np.zeros((10, 2, 3)))
    p = sol.problem
    # another target (A -> C with the same grid)
    other = ReconfigurationProblem(PAIR, WIDE, p.duration, intervals=10)
    with pytest.raises(InputError) as e:
        replay(dataclasses.replace(sol, problem=other), j2=False)
    assert e.value.field == "solution.hill"
    assert str(e.value).startswith("solution.hill[10] is 100 m and 0 m/s from "
                                   "solution.problem's target (at rest)")
    # another initial deviation
    dev = np.zeros((2, 6))
    dev[1, 0] = 30.0
    other = ReconfigurationProblem(PAIR, PAIR, p.duration, intervals=10, initial_deviation=dev)
    with pytest.raises(InputError) as e:
        replay(dataclasses.replace(sol, problem=other), j2=False)
    assert e.value.field == "solution.hill"
    assert str(e.value).startswith("solution.hill[0] is 30 m and 0 m/s from solution."
                                   "problem's initial state (start plus initial_deviation)")
    # nodes moved with the span kept
    t = sol.t.copy()
    t[1:-1] *= 0.6
    with pytest.raises(InputError) as e:
        replay(dataclasses.replace(sol, t=t), j2=False)
    assert e.value.field == "solution.t" and "not solution.problem's node grid" in str(e.value)
    # the last node edited 50 m off
    hill = sol.hill.copy()
    hill[-1, 1, 0] += 50.0
    with pytest.raises(InputError, match=r"solution.hill\[10\] is 50 m"):
        replay(dataclasses.replace(sol, hill=hill), j2=False, orbits_after=1)


@pytest.mark.parametrize("field, value, message", [
    ("t", np.array(5.0), "solution.t has shape ()"),
    ("t", ["x"] * 11, "must be numbers, not strings"),
    ("t", np.linspace(0, ORB.period, 11) + 0j, "must be real, not complex"),
    ("t", np.append(np.linspace(0, ORB.period, 11)[:-1], np.nan), "solution.t[10] = nan: "
     "must be finite"),
    ("hill", "nan", "solution.hill[3, 0, 0] = nan: must be finite"),
    ("alpha", "neg", "solution.alpha[2, 0] = -0.001: must be >= 0"),
    ("thrust", np.zeros((10, 2, 2)), "solution.thrust has shape (10, 2, 2)"),
])
def test_edited_arrays_are_refused_under_their_own_names(field, value, message):
    sol = _held(10, np.zeros((10, 2, 3)))
    if isinstance(value, str) and value == "nan":
        value = sol.hill.copy()
        value[3, 0, 0] = np.nan
    elif isinstance(value, str) and value == "neg":
        value = sol.alpha.copy()
        value[2, 0] = -1e-3
    with pytest.raises(InputError) as e:
        replay(dataclasses.replace(sol, **{field: value}), j2=False)
    assert e.value.field == f"solution.{field}"
    assert message in str(e.value)


# ------------------------------------------------------------ unsolved plans
def test_an_unsolved_plan_is_flown_only_when_asked():
    dev = np.zeros((2, 6))
    dev[0, 0] = 1.0
    p = ReconfigurationProblem(PAIR, WIDE, ORB.period, intervals=40, min_distance=5.0,
                               initial_deviation=dev)
    u = solve_reconfiguration(p, solver_options={"max_iter": 2})
    assert u.success is False and u.status is SolveStatus.MAX_ITER
    with pytest.raises(InputError) as e:
        replay(u, j2=False)
    assert e.value.field == "solution"
    assert str(e.value) == ("solution.status = 'max_iter' (success False): not a solution of "
                            "its problem, and replay flies solutions; pass allow_unsolved=True "
                            "to fly its last iterate anyway")
    r = replay(u, j2=False, allow_unsolved=True)
    s = r.summary()
    assert s["plan_status"] == "max_iter" and s["plan_success"] is False
    with pytest.raises(InputError, match="allow_unsolved = 1: must be True or False"):
        replay(u, j2=False, allow_unsolved=1)


# ------------------------------------------------------------ recorded settings
@pytest.mark.parametrize("period", [np.array(100.0), Decimal("100"), Fraction(100)])
def test_the_control_period_is_recorded_as_a_float(period):
    r = replay(_held(10, np.zeros((10, 2, 3))), j2=False, control_period=period)
    assert type(r.control_period) is float and r.control_period == 100.0
    assert json.loads(json.dumps(r.summary()))["control_period_s"] == 100.0
    assert json.loads(str(r))["control_period_s"] == 100.0


def test_too_many_held_intervals_name_orbits_after():
    sol = _held(20, np.zeros((20, 2, 3)))
    with pytest.raises(InputError) as e:
        replay(sol, j2=False, orbits_after=6e5)
    assert e.value.field == "orbits_after"
    assert str(e.value).startswith("orbits_after = 600000: the run of ")
    assert "the default control_period" in str(e.value)


# ------------------------------------------------------------ held PD laws
def _held_map_by_scipy(kp, kd, T, n):
    """The held in-plane Hill loop over one period, column by column with solve_ivp."""
    def f(t, y, u):
        x, yy, vx, vy = y
        return [vx, vy, 3 * n * n * x + 2 * n * vy + u[0], -2 * n * vx + u[1]]
    M = np.empty((4, 4))
    for j in range(4):
        y0 = np.eye(4)[j]
        u = -kp * y0[:2] - kd * y0[2:]
        M[:, j] = solve_ivp(f, (0, T), y0, args=(u,), rtol=1e-12, atol=1e-14).y[:, -1]
    return M


@pytest.mark.parametrize("gains", ["kp=1e300", "kp=1e-2"])
def test_gains_the_sampling_makes_diverge_are_refused_before_the_run(gains):
    # kp = 1e300 ended "failed" after one sample (max_tracking_error 1e-15, "perfect");
    # kp = 1e-2 (sqrt(kp) T = 28) left the Hill limits at 1202 s, 340 km away
    kp = float(gains.split("=")[1])
    sol = _held(20, np.zeros((20, 2, 3)))
    with pytest.raises(InputError) as e:
        replay(sol, j2=False, kp=kp)
    assert e.value.field == "kd"          # kd = 1.4 sqrt(kp): kd T > 2
    assert "the sampled tracking law diverges" in str(e.value)
    assert f"held for control_period = {sol.problem.dt:.6g} s" in str(e.value)


@pytest.mark.parametrize("side", [-1, 1])
def test_the_refusal_follows_jurys_boundary_without_orbital_terms(side):
    # n = 1e-12: an orbit is 6e12 samples long, so any growth above 1 is refused and
    # the boundary is the double integrator's, kd T = 2 or kp T = 2 kd
    n, T = 1e-12, 1.0
    eps = 1e-6 * side
    for kp, kd, name in ((1.0, 2.0 * (1 + eps), "kd"), (2.0 * (1 + eps), 1.0, "kp")):
        args = (np.array([kp]), np.array([kd]), T, n, "PD")
        if side > 0:
            with pytest.raises(InputError) as e:
                check_held_pd(*args)
            assert e.value.field == name
        else:
            check_held_pd(*args)


def test_a_slow_held_drift_is_left_to_the_user_and_its_rate_is_the_held_hill_loop():
    # kp = 8 n^2, kd = 0.5 n held for T = period / 50 (a simulator test's setting): the
    # held loop grows by ~1.0006 a sample, ~1.03 an orbit, below HELD_GROWTH_MAX
    n = ORB.n
    T = ORB.period / 50
    kp, kd = 8 * n * n, 0.5 * n
    rho = float(np.abs(np.linalg.eigvals(_held_map_by_scipy(kp, kd, T, n))).max())
    assert 1.0 < rho and rho ** 50 < HELD_GROWTH_MAX
    check_held_pd(np.array([kp]), np.array([kd]), T, n, "PD")
    # the same damping held 5x longer grows by far more than 10 an orbit: refused
    T5 = 10 * T
    rho5 = float(np.abs(np.linalg.eigvals(_held_map_by_scipy(kp, 1.4 * np.sqrt(kp), T5,
                                                              n))).max())
    assert rho5 ** 5 > HELD_GROWTH_MAX
    with pytest.raises(InputError, match="diverges"):
        check_held_pd(np.array([kp]), np.array([1.4 * np.sqrt(kp)]), T5, n, "PD")
    # a continuous law that is itself unstable (kp below 3 n^2, no damping) is the
    # user's: not refused however it is sampled
    check_held_pd(np.array([n * n]), np.array([0.0]), T5, n, "PD")
