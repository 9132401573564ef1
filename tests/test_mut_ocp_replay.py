"""replay() on hand-made plans (mutation survivors of issue 13, momex_opt.ocp.replay).

No optimizer runs here: the plan is built in the test (the Eq. 45 pair kept at its
start equilibrium, a problem whose target is its start: the first node is the
deviated initial state, the others the equilibrium; random feedforward thrust, a
tenth of an orbit in four intervals), so each figure of the result is checked against
a reference computed here: the feedforward delta-v by hand (Euclidean norm times
interval length, plain loops), the terminal and tracking errors from the simulation's
own samples (the reference is the cubic Hermite interpolant of the nodes, written out
here), the default gains from the documented ``8 n^2`` and ``2 * 0.7 * sqrt(kp)``,
and each refusal by its field and message.
"""

import importlib
import json

import numpy as np
import pytest

import momex_opt as mx
from momex_opt import InputError
from momex_opt.ocp import ReconfigurationProblem, ReconfigurationSolution, ReplayResult, replay
from momex_opt.status import SolveStatus

replay_module = importlib.import_module("momex_opt.ocp.replay")

ORB = mx.Orbit(6800e3)
START = mx.chain_equilibrium_from_positions([1000.0, 100.0], [10.0, -100.0], ORB)
TARGET = mx.chain_equilibrium_from_positions([1000.0, 100.0], [20.0, -200.0], ORB)
K = 4
DURATION = 0.1 * ORB.period
DEV = np.array([[0.0, 0.0, 0.0, 0.0, 0.0, 0.0], [0.5, 0.0, -0.2, 0.0, 1e-4, 0.0]])


def _solution(t=None, thrust_scale=1e-6, deviation=DEV):
    p = ReconfigurationProblem(START, START, DURATION, intervals=K,
                               initial_deviation=deviation)
    hill = np.zeros((K + 1, 2, 6))
    hill[:, :, :3] = START.positions                     # kept at the start
    hill[0] += deviation                                 # from the initial state
    thrust = np.random.default_rng(1).normal(0.0, thrust_scale, (K, 2, 3))
    return ReconfigurationSolution(
        status=SolveStatus.SOLVED, success=True, message="hand-made",
        t=np.linspace(0.0, DURATION, K + 1) if t is None else np.asarray(t, float),
        hill=hill, alpha=np.tile(START.alpha, (K, 1)), thrust=thrust, delta_v=np.zeros(2),
        propellant=0.0, objective=0.0, violations={}, tolerances={}, iterations=0,
        solve_time=0.0, method="hand", history=[], kkt={}, extra={}, problem=p)


UNEVEN = [0.0, 100.0, 250.0, 400.0, DURATION]


def _hermite_reference(sol, tau):
    """Node-interpolating cubic Hermite positions at time tau (the controller's
    documented reference), written out here; the last node from t[-1] on."""
    t = np.asarray(sol.t, float)
    if tau >= t[-1]:
        return sol.hill[-1][:, :3]
    k = max(0, int(np.searchsorted(t, tau, side="right")) - 1)
    h = t[k + 1] - t[k]
    s = (tau - t[k]) / h
    p0, v0 = sol.hill[k][:, :3], sol.hill[k][:, 3:]
    p1, v1 = sol.hill[k + 1][:, :3], sol.hill[k + 1][:, 3:]
    return ((2 * s ** 3 - 3 * s ** 2 + 1) * p0 + h * (s ** 3 - 2 * s ** 2 + s) * v0
            + (-2 * s ** 3 + 3 * s ** 2) * p1 + h * (s ** 3 - s ** 2) * v1)


def _hand_feedforward(sol):
    dv = [0.0, 0.0]
    for k in range(K):
        for i in range(2):
            dv[i] += float(np.sqrt(sum(float(c) ** 2 for c in sol.thrust[k, i]))) * (
                float(sol.t[k + 1]) - float(sol.t[k]))
    return np.array(dv)


def test_feedforward_delta_v_is_the_euclidean_thrust_times_each_interval():
    for t in (None, UNEVEN):
        sol = _solution(t)
        np.testing.assert_allclose(replay_module.feedforward_delta_v(sol),
                                   _hand_feedforward(sol), rtol=1e-13)


@pytest.mark.parametrize("tracking", ["pd", "none"])
def test_replay_accounting_against_the_simulation_samples(tracking):
    sol = _solution()
    r = replay(sol, j2=False, tracking=tracking)
    sim = r.simulation
    assert isinstance(r, ReplayResult) and r.success and r.tracking == tracking
    assert r.solution is sol
    # the run: from the problem's start plus its deviation, for the plan's duration
    np.testing.assert_allclose(sim.hill[0][:, :3], START.positions + DEV[:, :3], atol=1e-12)
    np.testing.assert_allclose(sim.hill[0][:, 3:], DEV[:, 3:], atol=1e-15)
    assert r.duration == DURATION and sim.t[-1] == pytest.approx(DURATION, rel=1e-14)
    assert sim.settings["j2"] is False
    # default control period: the plan's interval, duration / K
    assert r.control_period == DURATION / K == sim.settings["control_period"]
    assert sim.settings["inclination"] == pytest.approx(np.pi / 4)
    final = sim.hill[-1]
    for i in range(2):
        d = final[i, :3] - START.positions[i]          # the problem's target
        assert r.terminal_position_error_m[i] == pytest.approx(np.sqrt(d @ d), rel=1e-13)
        v = final[i, 3:]
        assert r.terminal_velocity_error_m_s[i] == pytest.approx(np.sqrt(v @ v), rel=1e-13)
        err = max(float(np.linalg.norm(h[i, :3] - _hermite_reference(sol, tk)[i]))
                  for tk, h in zip(sim.t, sim.hill))
        assert r.max_tracking_error_m[i] == pytest.approx(err, rel=1e-9)
    assert r.max_tracking_error_m[1] > 0
    ff = _hand_feedforward(sol)
    np.testing.assert_allclose(r.feedforward_delta_v, ff, rtol=1e-13)
    np.testing.assert_allclose(r.tracking_delta_v, sim.delta_v - ff, rtol=1e-12, atol=1e-18)
    assert r.tracking_propellant_kg_m_s == pytest.approx(
        1000.0 * (sim.delta_v[0] - ff[0]) + 100.0 * (sim.delta_v[1] - ff[1]),
        rel=1e-9, abs=1e-15)
    if tracking == "none":
        np.testing.assert_array_equal(r.kp, [0.0, 0.0])
        np.testing.assert_array_equal(r.kd, [0.0, 0.0])
    else:
        kp = 8 * ORB.n ** 2
        np.testing.assert_allclose(r.kp, [kp, kp], rtol=1e-12)
        np.testing.assert_allclose(r.kd, [1.4 * np.sqrt(kp)] * 2, rtol=1e-12)
        assert r.tracking_propellant_kg_m_s > 0           # the feedback corrects the kick


def test_replay_passes_its_settings_to_the_simulator():
    sol = _solution()
    r = replay(sol, j2=True, kp=[2e-6, 3e-6], kd=1e-3, orbits_after=0.25, inclination=0.3,
               control_period=50.0, rtol=1e-9)
    s = r.simulation.settings
    assert s["j2"] is True and s["inclination"] == 0.3 and s["control_period"] == 50.0
    assert s["rtol"] == 1e-9
    assert r.control_period == 50.0
    assert r.duration == pytest.approx(DURATION + 0.25 * ORB.period, rel=1e-14)
    assert r.simulation.t[-1] == pytest.approx(DURATION + 0.25 * ORB.period, rel=1e-14)
    np.testing.assert_array_equal(r.kp, [2e-6, 3e-6])
    np.testing.assert_array_equal(r.kd, [1e-3, 1e-3])
    summ = r.summary()
    assert summ["j2"] is True and summ["duration_s"] == r.duration
    # open loop, default period on the even grid: the interval, a tenth of an orbit / K
    r = replay(sol, tracking="none")
    assert r.control_period == pytest.approx(DURATION / K, rel=1e-14)
    assert r.simulation.settings["j2"] is True                 # J2 by default


def test_summary_str_and_repr():
    sol = _solution()
    r = replay(sol, j2=False, orbits_after=0.1)
    s = r.summary()
    sim = r.simulation
    assert list(s) == ["success", "status", "tracking", "plan_status", "plan_success",
                       "j2", "duration_s",
                       "control_period_s", "kp_1_s2", "kd_1_s", "terminal_position_error_m",
                       "terminal_velocity_error_m_s", "max_tracking_error_m",
                       "feedforward_delta_v_m_s", "total_delta_v_m_s",
                       "tracking_delta_v_m_s", "tracking_propellant_kg_m_s"]
    assert s["success"] is True and s["status"] == "completed" and s["tracking"] == "pd"
    assert s["j2"] is False
    assert s["duration_s"] == pytest.approx(DURATION + 0.1 * ORB.period, rel=1e-14)
    assert s["control_period_s"] == pytest.approx(DURATION / K, rel=1e-14)
    pairs = {"kp_1_s2": r.kp, "kd_1_s": r.kd,
             "terminal_position_error_m": r.terminal_position_error_m,
             "terminal_velocity_error_m_s": r.terminal_velocity_error_m_s,
             "max_tracking_error_m": r.max_tracking_error_m,
             "feedforward_delta_v_m_s": r.feedforward_delta_v,
             "total_delta_v_m_s": sim.delta_v, "tracking_delta_v_m_s": r.tracking_delta_v}
    for key, arr in pairs.items():
        assert s[key] == [float(v) for v in arr], key
        assert all(type(v) is float for v in s[key]), key
    assert s["tracking_propellant_kg_m_s"] == r.tracking_propellant_kg_m_s
    assert type(s["tracking_propellant_kg_m_s"]) is float
    assert json.loads(str(r)) == json.loads(json.dumps(s))
    assert str(r).startswith("{\n  ")                         # indented JSON text
    assert repr(r) == (f"<ReplayResult N=2 duration={DURATION + 0.1 * ORB.period:.6g} s "
                       f"tracking=pd status=completed>")


def test_a_run_that_ends_early_is_not_a_success():
    # satellite 1 starts towards satellite 0 at 0.3 m/s: 110 m closed in ~370 s
    dev = np.zeros((2, 6))
    dev[1, 5] = 0.3
    r = replay(_solution(deviation=dev), j2=False, tracking="none", collision_distance=5.0)
    assert r.simulation.success is False
    assert r.success is False and r.summary()["success"] is False
    assert r.summary()["status"] == r.simulation.status.value != "completed"


@pytest.mark.parametrize("kw, field, message", [
    (dict(tracking="lqr"), "tracking", "tracking = 'lqr': must be one of ('pd', 'none')"),
    (dict(tracking=1), "tracking", "tracking = 1: must be one of ('pd', 'none')"),
    (dict(tracking="none", kp=1e-6), "kp",
     "kp = 1e-06 given with tracking='none': open-loop replay has no gains "
     "(use tracking='pd')"),
    (dict(tracking="none", kd=0.5), "kd",
     "kd = 0.5 given with tracking='none': open-loop replay has no gains "
     "(use tracking='pd')"),
    (dict(tracking="none", kp=None, kd=2.0), "kd", "kd = 2.0 given with tracking='none'"),
    (dict(orbits_after=-0.5), "orbits_after", ">= 0"),
    (dict(orbits_after="one"), "orbits_after", "orbits_after"),
] + [(dict([(name, 1.0)]), name, f"{name} is set by replay, not a free simulate() argument")
     for name in ("equilibrium", "orbits", "t_span", "controller", "perturbation")])
def test_refusals_name_the_field(kw, field, message):
    with pytest.raises(InputError) as info:
        replay(_solution(), **kw)
    assert info.value.field == field
    assert message in str(info.value)


def test_a_solution_of_another_type_is_refused_by_name():
    with pytest.raises(InputError) as info:
        replay({"t": [0.0]})
    assert info.value.field == "solution"
    assert str(info.value).startswith("solution is a dict: must be a "
                                      "ReconfigurationSolution (from solve_reconfiguration)")


def test_zero_orbits_after_and_zero_gains_are_accepted():
    sol = _solution()
    r = replay(sol, j2=False, kp=0.0, kd=0.0, orbits_after=0.0)
    assert r.success and r.duration == DURATION
    np.testing.assert_array_equal(r.kp, [0.0, 0.0])
    # no feedback: the same run as open loop
    o = replay(sol, j2=False, tracking="none")
    np.testing.assert_allclose(r.simulation.hill[-1], o.simulation.hill[-1], rtol=0,
                               atol=1e-9)
    # open loop on the even grid (every sample on a node): the feedforward alone
    np.testing.assert_allclose(o.simulation.delta_v, _hand_feedforward(sol), rtol=1e-9)
    np.testing.assert_allclose(o.tracking_delta_v, 0.0, atol=1e-15)
