"""replay(): an optimum flown in the nonlinear simulator, open loop and tracked.

Cases: the paper's reconfiguration (Eq. 45 pair, (10, -100) m -> (20, -200) m in one
orbit), 40 intervals, min_distance 5 m; unperturbed (optimum: exchange force alone, no
propellant) and with 1 m of radial offset on satellite 0 (needs thrust). The numbers
asserted were measured (issue 9 item 4) and the bounds leave a margin of ~1.5-3x; each
comment says where the error comes from. The feedforward delta-v reference is computed
here by hand from ``solution.thrust`` (Euclidean norm times interval length).
"""

import json

import numpy as np
import pytest

import momex_opt as mx
from momex_opt import InputError
from momex_opt.ocp import (ReconfigurationProblem, ReplayResult, replay,
                           solve_reconfiguration)

ORBIT = mx.Orbit(6800e3)
N_ = ORBIT.n
START = mx.chain_equilibrium_from_positions([1000.0, 100.0], [10.0, -100.0], ORBIT)
TARGET = mx.chain_equilibrium_from_positions([1000.0, 100.0], [20.0, -200.0], ORBIT)


def solve(**kw):
    problem = ReconfigurationProblem(START, TARGET, ORBIT.period, intervals=40,
                                     min_distance=5.0, **kw)
    solution = solve_reconfiguration(problem)
    assert solution.success, solution.message
    return solution


@pytest.fixture(scope="module")
def unperturbed():
    return solve()                                   # ~3 s


@pytest.fixture(scope="module")
def perturbed():
    dev = np.zeros((2, 6))
    dev[0, 0] = 1.0
    return solve(initial_deviation=dev)              # ~13 s


def hand_feedforward_dv(solution):
    dv = np.zeros(solution.problem.nsats)
    for k in range(solution.t.size - 1):
        for i in range(dv.size):
            dv[i] += np.sqrt(np.sum(solution.thrust[k, i] ** 2)) * (solution.t[k + 1]
                                                                     - solution.t[k])
    return dv


def check_accounting(r, solution):
    """tracking_delta_v and tracking propellant are the differences as documented."""
    ff = hand_feedforward_dv(solution)
    np.testing.assert_allclose(r.feedforward_delta_v, ff, rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(r.tracking_delta_v, r.simulation.delta_v - ff, rtol=1e-12,
                               atol=1e-18)
    assert r.tracking_propellant_kg_m_s == pytest.approx(
        float(np.dot(START.masses, r.simulation.delta_v - ff)), rel=1e-12, abs=1e-18)
    final = r.simulation.hill[-1]
    np.testing.assert_allclose(r.terminal_position_error_m,
                               np.linalg.norm(final[:, :3] - TARGET.positions, axis=1))
    np.testing.assert_allclose(r.terminal_velocity_error_m_s,
                               np.linalg.norm(final[:, 3:], axis=1))


# ----------------------------------------------------------- unperturbed optimum
def test_unperturbed_open_loop_without_j2(unperturbed):
    # the optimum moves the pair with the exchange force alone: no feedforward thrust
    assert unperturbed.propellant < 1e-6
    r = replay(unperturbed, j2=False, tracking="none")
    assert isinstance(r, ReplayResult) and r.success
    check_accounting(r, unperturbed)
    np.testing.assert_array_equal(r.kp, 0.0)
    # open loop flies the plan's thrust (1e-12 m/s of solver noise) and nothing more
    assert np.abs(r.tracking_delta_v).max() < 1e-10
    # The "hill" optimum obeys Eq. (1)-(2), the simulator two-body gravity; the
    # quadratic terms Eq. (1) drops, amplified by the in-plane instability, move even
    # the held start equilibrium 0.81 m in an orbit (tests/test_trajectory_controller.py).
    # So the replay misses by model error, not transcription: the same controls flown
    # open loop on Eq. (1)-(2) themselves (scipy, the evidence) land on the target.
    # Measured: 7.7e-11 m on Eq. (1)-(2); [1.42, 14.2] m in the simulator (the zero-
    # propellant optimum is not unique: another one, found with Clarabel subproblems,
    # missed by [0.119, 1.13] m)
    err = r.terminal_position_error_m
    on_model = unperturbed.extra["open_loop_terminal_position_m"]
    assert on_model < 1e-6
    assert err.min() > 0.05 and err.max() > 1e5 * on_model
    assert err.max() < 30.0


def test_unperturbed_tracked_with_j2_and_open_loop_drift(unperturbed):
    tracked = replay(unperturbed, j2=True, tracking="pd")
    open_loop = replay(unperturbed, j2=True, tracking="none")
    check_accounting(tracked, unperturbed)
    check_accounting(open_loop, unperturbed)
    np.testing.assert_allclose(tracked.kp, 8 * N_**2, rtol=1e-14)
    np.testing.assert_allclose(tracked.kd, 1.4 * np.sqrt(8) * N_, rtol=1e-14)
    # measured open loop [7.47, 74.7] m at 45 deg: J2 is absent from the optimizer's
    # model and the in-plane instability grows its effect over the orbit
    assert open_loop.terminal_position_error_m.max() > 30.0
    # measured tracked [0.025, 0.255] m: PD steady-state error, J2's change of the
    # gravity gradient (~1e-3 of 3 n^2 z, not in the forces of the plan) divided by
    # kp = 8 n^2; the light (100 kg) satellite gets 10x the acceleration error
    err = tracked.terminal_position_error_m
    assert err.max() < 0.4 and err[0] < 0.04
    assert tracked.max_tracking_error_m.max() < 0.4
    # a stiffer law shrinks it as 1/kp: measured [0.003, 0.030] m at 32 n^2
    stiff = replay(unperturbed, j2=True, tracking="pd", kp=32 * N_**2)
    assert stiff.terminal_position_error_m.max() < 0.05
    # the optimum needs no thrust, so all the delta-v flown is tracking (>= 0):
    # measured 2.11 kg m/s (8 n^2) and 1.34 kg m/s (32 n^2)
    for r in (tracked, stiff):
        assert (r.tracking_delta_v >= 0).all()
        assert 0.1 < r.tracking_propellant_kg_m_s < 5.0


def test_unperturbed_tracked_without_j2(unperturbed):
    # PD removes the model error of the open-loop run: measured [7e-6, 1.9e-3] m
    r = replay(unperturbed, j2=False, tracking="pd")
    check_accounting(r, unperturbed)
    assert r.terminal_position_error_m.max() < 5e-3
    assert 0 < r.tracking_propellant_kg_m_s < 0.02         # measured 0.0065 kg m/s


def test_hold_after_and_summary(unperturbed):
    r = replay(unperturbed, j2=True, orbits_after=0.5, inclination=0.3, rtol=1e-9)
    assert r.success
    assert r.duration == pytest.approx(1.5 * ORBIT.period)
    assert r.simulation.t[-1] == pytest.approx(1.5 * ORBIT.period)
    assert r.simulation.settings["inclination"] == 0.3
    assert r.simulation.settings["control_period"] == pytest.approx(ORBIT.period / 40)
    # holding the target: the forces after the manoeuvre are the target's
    np.testing.assert_allclose(r.simulation.alpha[-1], TARGET.alpha, rtol=1e-9)
    assert r.terminal_position_error_m.max() < 0.4
    s = r.summary()
    json.dumps(s)
    assert s["tracking"] == "pd" and s["j2"] is True
    assert json.loads(str(r)) == json.loads(json.dumps(s))   # str is the summary


# ----------------------------------------------------------- perturbed optimum
@pytest.mark.slow
def test_perturbed_open_loop_drifts_tracking_holds(perturbed):
    # the 1 m offset makes the optimum thrust: measured 2.96 kg m/s
    assert perturbed.propellant > 1.0
    rows = {}
    for j2 in (False, True):
        for tracking in ("none", "pd"):
            rows[j2, tracking] = r = replay(perturbed, j2=j2, tracking=tracking)
            check_accounting(r, perturbed)
            assert r.success
    # open loop: model error (Hill vs two-body) grows through the instability along
    # a path that starts off the equilibrium; measured 65.7 m (no J2), 2530 m (J2)
    # (the drift depends on which local optimum the solver reached: seen 15.6 to 65.7 m)
    assert rows[False, "none"].terminal_position_error_m.max() > 5.0
    assert rows[True, "none"].terminal_position_error_m.max() > 100.0
    for j2 in (False, True):
        assert (rows[j2, "none"].terminal_position_error_m.max()
                > 50 * rows[j2, "pd"].terminal_position_error_m.max())
    # tracked: measured 0.010 m (no J2), 0.82 m (J2, the steady-state error above)
    assert rows[False, "pd"].terminal_position_error_m.max() < 0.02
    assert rows[True, "pd"].terminal_position_error_m.max() < 1.5
    # the tracking's share is small next to the optimum's own propellant:
    # measured 0.055 kg m/s (no J2) against 2.96 kg m/s
    assert abs(rows[False, "pd"].tracking_propellant_kg_m_s) < 0.05 * perturbed.propellant


@pytest.mark.slow
def test_nonlinear_model_optimum_open_loop_is_transcription_error():
    # dynamics="nonlinear" is the simulator's own model without J2 (two-body about the
    # circular reference), so the open-loop error left is the plan's: measured
    # [0.0015, 0.021] m, from interval defects of 1.9e-6 m (solution.violations,
    # scipy interval by interval) grown by the in-plane instability over one orbit. It
    # does not move with the simulator's tolerance (identical at rtol 1e-10 and 1e-12,
    # atol 1e-10 m): it is the transcription, not the integration.
    sol = solve(dynamics="nonlinear")                # ~15-20 s
    assert sol.violations["dynamics_position_m"] < 1e-5
    errs = [replay(sol, j2=False, tracking="none", rtol=rtol, atol=1e-10)
            .terminal_position_error_m for rtol in (1e-10, 1e-12)]
    assert errs[0].max() < 0.05
    np.testing.assert_allclose(errs[0], errs[1], rtol=1e-3)
    # (50x below the 1.13 m model error of the "hill" optimum, first test above)
    tracked = replay(sol, j2=False, tracking="pd", orbits_after=1.0)
    assert tracked.terminal_position_error_m.max() < 5e-3   # measured 2.2e-3 m


# ----------------------------------------------------------- refusals
def test_refusals(unperturbed):
    cases = [
        (dict(solution="not a solution"), "solution", "ReconfigurationSolution"),
        (dict(tracking="lqr"), "tracking", "must be one of"),
        (dict(tracking=None), "tracking", "must be one of"),
        (dict(kp=-1e-6), "kp", ">= 0"),
        (dict(kd=[1e-3, -1.0]), "kd", ">= 0"),
        (dict(tracking="none", kp=1e-6), "kp", "open-loop"),
        (dict(orbits_after=-1.0), "orbits_after", ">= 0"),
        (dict(perturbation=np.zeros((2, 6))), "perturbation", "set by replay"),
        (dict(t_span=100.0), "t_span", "set by replay"),
        (dict(j2="yes"), "j2", "True or False"),
        (dict(control_period=-5.0), "control_period", "> 0"),
    ]
    for kw, field, match in cases:
        sol = kw.pop("solution", unperturbed)
        with pytest.raises(InputError, match=match) as info:
            replay(sol, **kw)
        assert info.value.field == field, (kw, info.value.field)
