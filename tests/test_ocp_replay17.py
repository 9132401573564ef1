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
                                   dict(max_thrust=3e-9, control_period="1.5 dt"),
                                   dict(control_period="dt - 1e-10 dt"),
                                   dict(orbits_after=0.05)])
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
    elif kw.get("control_period") == "dt - 1e-10 dt":
        # each sample k.Tc lands k 1e-10 dt below node k: within the controller's snap
        # (1e-9 of the shortest interval) it is node k's, and so is its feedforward
        kw["control_period"] = dt * (1.0 - 1e-10)
    r = replay(sol, j2=False, tracking="none", rtol=1e-11, **kw)
    Tc = kw.get("control_period", dt)
    cap = kw.get("max_thrust", np.inf)
    want = np.zeros(2)                 # after t[-1] the hold flies no feedforward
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


def test_the_node_times_may_differ_by_exactly_1e_12_of_the_duration():
    sol = _held(40, np.zeros((40, 2, 3)))
    bound = 1e-12 * sol.problem.duration
    t = sol.t.copy()
    t[0] = bound                               # |t[0] - 0| is exactly the bound
    assert replay(dataclasses.replace(sol, t=t), j2=False, tracking="none").success
    t[0] = np.nextafter(bound, 1.0)
    with pytest.raises(InputError) as e:
        replay(dataclasses.replace(sol, t=t), j2=False, tracking="none")
    assert e.value.field == "solution.t" and str(e.value).startswith("solution.t[0] = ")


@pytest.mark.parametrize("node", [0, -1])
@pytest.mark.parametrize("which", ["position", "velocity"])
def test_the_end_states_may_differ_by_exactly_their_tolerance(monkeypatch, node, which):
    import importlib
    replay_module = importlib.import_module("momex_opt.ocp.replay")
    sol = _held(40, np.zeros((40, 2, 3)))
    hill = sol.hill.copy()
    c = 0 if which == "position" else 3
    hill[node, 1, c] += 1e-4 if which == "position" else 1e-7
    want = (sol.problem.initial_state() if node == 0 else sol.problem.final_state())
    d = abs(float(hill[node, 1, c]) - float(want[1, c]))         # the offset, as computed
    keys = (("initial_position_m", "initial_velocity_m_s") if node == 0 else
            ("terminal_position_m", "terminal_velocity_m_s"))
    key = keys[0] if which == "position" else keys[1]
    edited = dataclasses.replace(sol, hill=hill)
    for tol, ok in ((d, True), (np.nextafter(d, 0.0), False)):
        monkeypatch.setattr(replay_module.evidence, "tolerances",
                            lambda p, tol=tol: {**dict.fromkeys(
                                ("initial_position_m", "initial_velocity_m_s",
                                 "terminal_position_m", "terminal_velocity_m_s"), 1.0),
                                key: tol})
        if ok:
            assert replay(edited, j2=False, tracking="none").success
        else:
            with pytest.raises(InputError) as e:
                replay(edited, j2=False, tracking="none")
            assert e.value.field == "solution.hill"


@pytest.mark.parametrize("field, value, message", [
    ("t", np.array(5.0), "solution.t has shape ()"),
    ("t", ["x"] * 11, "must be numbers, not strings"),
    ("t", np.linspace(0, ORB.period, 11) + 0j, "must be real, not complex"),
    ("t", np.append(np.linspace(0, ORB.period, 11)[:-1], np.nan), "solution.t[10] = nan: "
     "must be finite"),
    ("hill", "nan", "solution.hill[3, 0, 0] = nan: must be finite"),
    ("alpha", "neg", "solution.alpha[2, 0] = -0.001: must be >= 0"),
    ("thrust", np.zeros((10, 2, 2)), "solution.thrust has shape (10, 2, 2)"),
    ("hill", np.zeros((11, 2, 5)), "solution.hill has shape (11, 2, 5)"),
    ("hill", np.zeros((11, 3, 6)), "solution.hill has shape (11, 3, 6)"),
    ("alpha", np.zeros((10, 2)), "solution.alpha has shape (10, 2)"),
    ("alpha", np.zeros((9, 1)), "solution.alpha has shape (9, 1)"),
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


# ------------------------------------------------------------ second sweep
def test_an_undamped_law_held_too_long_is_refused():
    # kd = 0 is only marginal when continuous, so the first rule skipped it, while the
    # held loop grew by 1.28 a sample (the run left the Hill limits after 710 s)
    n = ORB.n
    kp = 1e4 * n * n
    for kd in (0.0, 1e-9):
        with pytest.raises(InputError) as e:
            mx.simulate(PAIR, orbits=1, controller=mx.sim.PDController(kp, kd),
                        control_period=10.0, j2=False)
        assert e.value.field == "kp" and "the sampled PD law diverges" in str(e.value)
    # the same gain held 100 x shorter: kp T^2 / 2 = 6e-5 a sample, 10^0.5 a run
    mx.simulate(PAIR, orbits=0.05, controller=mx.sim.PDController(kp, 0.0),
                control_period=0.1, j2=False)


@pytest.mark.parametrize("T", [1e-10, 1e-12, 1e-14, 5e-324])
def test_tiny_periods_are_the_continuous_law(T):
    # the spectral radius came out 1 + rounding, raised to ~1e16 samples an orbit: a
    # well-damped law was refused at 1e-12 s, and 5e-324 s raised ZeroDivisionError
    n = ORB.n
    kp = np.array([8 * n * n] * 2)
    check_held_pd(kp, 1.4 * np.sqrt(kp), T, n, "tracking")
    check_held_pd(kp, 1.4 * np.sqrt(kp), T, n, "tracking", duration=ORB.period)


def test_the_relative_along_track_law_is_judged_as_coupled():
    # per-satellite gains with along_track="relative": judged satellite by satellite
    # as absolute laws it was refused (1.09 a sample), while the coupled held map's
    # spectral radius is 1 (the chain's free along-track drift); flown, the deviations
    # shrink. The reference map is built here from Eq. (1) with scipy's expm
    import scipy.linalg
    from momex_opt.linear import along_track_projector
    n = ORB.n
    eq = mx.chain_equilibrium_from_positions([1000.0, 100.0], [10.0, -100.0], ORB)
    T = 208.6
    kp = np.array([42.34931917, 5.05610437]) * n * n
    kd = np.array([1.28779064, 0.93887151]) * np.sqrt(kp)
    P = along_track_projector(eq.masses, eq.chains(), "relative")
    A = np.zeros((8, 8))
    A[:4, 4:] = np.eye(4)
    for i in range(2):
        A[4 + i, i], A[4 + i, 6 + i], A[6 + i, 4 + i] = 3 * n * n, 2 * n, -2 * n
    B = np.zeros((8, 4))
    B[4:] = np.eye(4)
    K = np.zeros((4, 8))
    K[:2, :2], K[:2, 4:6] = np.diag(kp), np.diag(kd)
    K[2:, 2:4], K[2:, 6:8] = np.diag(kp) @ P, np.diag(kd) @ P
    E = scipy.linalg.expm(np.block([[A, B], [np.zeros((4, 12))]]) * T)
    rho = np.abs(np.linalg.eigvals(E[:8, :8] - E[:8, 8:] @ K)).max()
    assert rho == pytest.approx(1.0, abs=1e-7)     # a Jordan pair at 1: ~sqrt(eps)
    pert = np.zeros((2, 6))
    pert[:, 0] = [0.01, -0.02]
    r = mx.simulate(eq, orbits=3, controller=mx.sim.PDController(kp, kd, along_track="relative"),
                    control_period=T, perturbation=pert, j2=False)
    dx = np.abs(r.hill[:, :, 0] - eq.positions[:, 0])
    third = len(r.t) // 3
    assert dx[-third:].max() < 0.5 * dx[:third].max()
    # the same gains with the absolute law: per satellite, as the coupled check sees it
    with pytest.raises(InputError, match="diverges"):
        check_held_pd(kp, kd, T, n, "PD", z=False, duration=3 * ORB.period)


def test_a_run_that_stops_early_reports_zero_tracking_delta_v_open_loop():
    # the feedforward was integrated over the planned run, the simulator's delta-v up
    # to where it stopped: -0.89 kg m/s "tracking" with no tracking at all
    K = 20
    d = PAIR.positions[0] - PAIR.positions[1]
    thrust = np.zeros((K, 2, 3))
    thrust[:, 1] = 2e-4 * d / np.linalg.norm(d)  # drives satellite 1 into satellite 0
    sol = _held(K, thrust, duration=0.2 * ORB.period)
    r = replay(sol, j2=False, tracking="none", collision_distance=100.0)
    assert r.success is False and r.simulation.t[-1] < sol.t[-1]
    stop = float(r.simulation.t[-1])
    # by hand: |thrust| of satellite 1 times the time flown
    want = np.array([0.0, 2e-4 * stop])          # |thrust| = 2e-4 m/s^2
    np.testing.assert_allclose(r.feedforward_delta_v, want, rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(r.simulation.delta_v, want, rtol=1e-8, atol=1e-18)
    assert abs(r.tracking_propellant_kg_m_s) <= 1e-8 * float(PAIR.masses @ want)


def test_the_campaign_default_period_is_the_plans_interval():
    # campaign/runner.py took min(diff(t)) like replay did (3666 of 5000 samples on the
    # previous interval); on a uniform grid the period is now (t[-1] - t[0]) / K
    import inspect
    from momex_opt.campaign import runner
    src = inspect.getsource(runner)
    assert "float(np.diff(plan[\"t\"]).min())" not in src
    t = np.linspace(0.0, ORB.period, 5001)
    step = float(t[-1] - t[0]) / 5000
    assert np.array_equal(np.arange(5000) * step, t[:-1])


# ------------------------------------------------------------ mutation pass
def test_the_held_loop_is_the_held_hill_dynamics():
    # _held_loop against the same loop propagated with solve_ivp (_held_map_by_scipy)
    # and Eq. (1) written out: the orbital terms matter here (n T = 0.25)
    from momex_opt.sim.controllers import _held_loop
    n = ORB.n
    T = 0.25 / n
    kp, kd = 8 * n * n, 1.4 * np.sqrt(8) * n
    blocks = _held_loop(np.array([kp]), np.array([kd]), T, n, np.eye(1), z=True)
    assert len(blocks) == 2 and blocks[0][1].shape == (4, 4) and blocks[1][1].shape == (2, 2)
    np.testing.assert_allclose(blocks[0][1], _held_map_by_scipy(kp, kd, T, n), rtol=0,
                               atol=1e-9)
    A = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [3 * n * n - kp, 0, -kd, 2 * n],
                  [0, -kp, -2 * n, -kd]])
    np.testing.assert_allclose(blocks[0][0], A, rtol=1e-14, atol=0)
    np.testing.assert_allclose(blocks[1][0], [[0, 1], [-n * n - kp, -kd]], rtol=1e-14, atol=0)
    # three satellites: one coupled in-plane block and three z blocks
    assert len(_held_loop(np.ones(3) * kp, np.ones(3) * kd, T, n, np.eye(3), z=True)) == 4
    assert len(_held_loop(np.ones(3) * kp, np.ones(3) * kd, T, n, np.eye(3), z=False)) == 1


@pytest.mark.parametrize("log_growth, refused", [(1.5, True), (0.5, False)])
def test_the_growth_limit_is_ten_over_the_run(log_growth, refused):
    # an undamped law on the double integrator (n ~ 0): |lambda|^2 = 1 + kp T^2 / 2 a
    # sample; the run is sized for a growth of 10^log_growth, against 10^0 continuous
    n, T, kp = 1e-12, 1.0, 1e-4
    rho = np.sqrt(1 + kp * T * T / 2)
    duration = log_growth / np.log10(rho) * T
    args = (np.array([kp]), np.array([0.0]), T, n, "PD")
    if refused:
        with pytest.raises(InputError, match="diverges"):
            check_held_pd(*args, z=False, duration=duration)
    else:
        check_held_pd(*args, z=False, duration=duration)


@pytest.mark.parametrize("T", [100.0, 0.01])
def test_the_message_names_the_satellite_whose_law_diverges(T):
    # satellite 0 is stable held (kd T = 1.9, kp = 0), satellite 1 is not (kp T > 2 kd)
    n = 1e-12
    kp = np.array([0.0, (5.0 / T) ** 2])
    kd = np.array([1.9 / T, 1.0 / T])
    with pytest.raises(InputError) as e:
        check_held_pd(kp, kd, T, n, "PD")
    assert e.value.field == "kp" and "(satellite 1; " in str(e.value)


def test_the_held_interval_count_rule_and_its_number(monkeypatch):
    import importlib
    replay_module = importlib.import_module("momex_opt.ocp.replay")
    # a plan of 0.1 s intervals: 1.01e7 of them over 11.2 days is over MAX_STEPS,
    # though duration x period (1e5 s^2) is not
    sol = _held(10, np.zeros((10, 2, 3)), duration=1.0)
    orbits = (1.01e7 * 0.1 - 1.0) / ORB.period
    with pytest.raises(InputError) as e:
        replay(sol, j2=False, orbits_after=orbits)
    assert e.value.field == "orbits_after"
    assert "the default control_period) 1.01e+07 times, more than MAX_STEPS = 1e+07" in \
        str(e.value)
    # exactly MAX_STEPS intervals is allowed (8 of T/8: the ratio is exactly 8)
    sol = _held(8, np.zeros((8, 2, 3)), duration=0.1 * ORB.period)
    monkeypatch.setattr(replay_module, "MAX_STEPS", 8.0)
    assert replay(sol, j2=False).success
    monkeypatch.setattr(replay_module, "MAX_STEPS", 7.999)
    with pytest.raises(InputError, match="more than MAX_STEPS = 7.999"):
        replay(sol, j2=False)


@pytest.mark.parametrize("period", [0.0, -5.0, "x", np.nan])
def test_a_bad_control_period_is_refused_under_its_name(period):
    sol = _held(10, np.zeros((10, 2, 3)))
    with pytest.raises(InputError) as e:
        replay(sol, j2=False, control_period=period)
    assert e.value.field == "control_period"
    assert str(e.value).startswith("control_period = ")


@pytest.mark.parametrize("t_eval", [np.zeros((2, 3)), [0.0, np.nan], "abc"])
def test_a_bad_t_eval_is_refused_under_its_name(t_eval):
    sol = _held(40, np.zeros((40, 2, 3)))
    with pytest.raises(InputError) as e:
        replay(sol, j2=False, t_eval=t_eval)
    assert e.value.field == "t_eval"
    assert str(e.value).startswith(("t_eval ", "t_eval["))


def test_the_refusal_message_states_the_gain_and_the_growth():
    # the growth per sample against the held map propagated with solve_ivp
    n, T = ORB.n, 100.0
    kp, kd = (1.0 / T) ** 2, 2.5 / T                      # kd T = 2.5 > 2: named kd
    rho = float(np.abs(np.linalg.eigvals(_held_map_by_scipy(kp, kd, T, n))).max())
    with pytest.raises(InputError) as e:
        check_held_pd(np.array([kp, kp]), np.array([kd, kd]), T, n, "PD", z=False,
                      duration=ORB.period)
    assert e.value.field == "kd"
    assert str(e.value).startswith(
        f"kd = {kd:.6g} 1/s (satellite 0; kp = {kp:.6g} 1/s^2, kd = {kd:.6g} 1/s) held for "
        f"control_period = {T:.6g} s: the sampled PD law diverges (its error grows by "
        f"{rho:.3g} a sample, 10^")
    assert f"over the {ORB.period:.6g} s run, against 10^0 for the continuous law: more " \
        f"than HELD_GROWTH_MAX = 10 times it); lower the gains or the control_period" in \
        str(e.value)
    # kd T exactly 2 is Jury's boundary for kd: a failure there is kp's (kp T = 5 > 2 kd)
    with pytest.raises(InputError) as e:
        check_held_pd(np.array([5.0]), np.array([2.0]), 1.0, 1e-12, "PD")
    assert e.value.field == "kp" and str(e.value).startswith("kp = 5 1/s^2 (satellite 0; ")


def test_the_t_eval_end_rule_at_its_edges():
    sol = _held(40, np.zeros((40, 2, 3)))
    T, dt = float(sol.t[-1]), sol.problem.dt
    with pytest.raises(InputError) as e:
        replay(sol, j2=False, t_eval=[])
    assert e.value.field == "t_eval" and str(e.value).startswith("t_eval ends at None s")
    # one sample, at the end: accepted
    assert replay(sol, j2=False, t_eval=[T]).simulation.t.tolist() == [T]
    # 1e-8 s early (below 1e-9 of the interval, 1.4e-7 s): accepted; 1e-6 dt early: not
    assert replay(sol, j2=False, t_eval=[0.0, T - 1e-8]).success
    with pytest.raises(InputError, match="it must end at the end of the run"):
        replay(sol, j2=False, t_eval=[0.0, T - 1e-6 * dt])


def test_an_unsolved_plan_with_a_plain_status_is_named_by_it():
    sol = dataclasses.replace(_held(10, np.zeros((10, 2, 3))), status="max_iter",
                              success=False)
    with pytest.raises(InputError) as e:
        replay(sol, j2=False)
    assert str(e.value).startswith("solution.status = 'max_iter' (success False)")


@pytest.mark.parametrize("kdT, refused", [(2.261, False), (2.2675, True)])
def test_the_limit_is_relative_to_the_continuous_growth(kdT, refused):
    # kp = 0: the continuous law grows radially (10^1.07 an orbit); held for 300 s
    # with kd T just past Jury's 2 it grows 10^2.04 and 10^2.08 an orbit: within and
    # past 10 times the continuous growth. The figures, from the held map propagated
    # with solve_ivp and the continuous eigenvalues, are checked here first
    n, T = ORB.n, 300.0
    kd = kdT / T
    orbit = 2 * np.pi / n
    A = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [3 * n * n, 0, -kd, 2 * n], [0, 0, -2 * n, -kd]])
    cont = np.linalg.eigvals(A).real.max() * orbit / np.log(10)
    held = np.log10(np.abs(np.linalg.eigvals(_held_map_by_scipy(0.0, kd, T, n))).max()) \
        * orbit / T
    assert (held > 1 + cont + 0.01) if refused else (held < 1 + cont - 0.01)
    args = (np.array([0.0]), np.array([kd]), T, n, "PD")
    if refused:
        with pytest.raises(InputError, match="diverges"):
            check_held_pd(*args, z=False)
    else:
        check_held_pd(*args, z=False)


def test_the_default_horizon_is_one_orbit_and_overflow_is_refused():
    # growth of 10^0.8 over one orbit: accepted (one and a half orbits would be 10^1.2)
    n, T, kp = 1e-12, 1.0, 1e-4
    rho = np.sqrt(1 + kp * T * T / 2)
    n = 2 * np.pi / (0.8 / np.log10(rho) * T)
    check_held_pd(np.array([kp]), np.array([0.0]), T, n, "PD", z=False)
    # gains whose held map overflows to inf: refused, not a LinAlgError
    with pytest.raises(InputError, match="diverges"):
        check_held_pd(np.array([1e306]), np.array([1.4e153]), 1000.0, ORB.n, "PD")
