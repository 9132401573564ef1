"""The evidence checker: what it measures is positions only, and an open-loop flight that
cannot be integrated is reported as such (mutation survivors of issue 13,
momex_opt.ocp.evidence, seventh pass).

References: the pair's separation at the start of a short interval (110 m, Eq. 45) and
an own scipy integration of the interval on 4001 points; a thrust of 1e300 m/s^2 that no
integration survives.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import momex_opt as mx
from momex_opt.ocp import ReconfigurationProblem, evidence
from momex_opt.ocp.models import rhs_numpy

ORB = mx.Orbit(6800e3)
S = mx.chain_equilibrium_from_positions([1000.0, 100.0], [10.0, -100.0], ORB)
T = mx.chain_equilibrium_from_positions([1000.0, 100.0], [20.0, -200.0], ORB)


def test_distances_are_measured_on_positions_not_velocities():
    # one 20 s interval from the start with satellite 0 moving radially at 1 m/s: the
    # separation grows from 110 m; a distance that counted the 1 m/s radial velocity
    # difference as a fourth coordinate would read sqrt(110^2 + 1) = 110.0045 m
    p = ReconfigurationProblem(S, T, 20.0, intervals=1, min_distance=5.0)
    hill = np.zeros((2, 2, 6))
    hill[:, :, :3] = S.positions
    hill[0, 0, 3] = 1.0
    alpha = np.array([S.alpha])
    thrust = np.zeros((1, 2, 3))
    ev = evidence.evaluate(p, hill, alpha, thrust)
    r = solve_ivp(rhs_numpy(p), (0.0, 20.0), hill[0].ravel(), method="DOP853", rtol=1e-12,
                  atol=1e-12, dense_output=True, args=(alpha[0], thrust[0]))
    Y = r.sol(np.linspace(0.0, 20.0, 4001)).T.reshape(-1, 2, 6)
    true = np.linalg.norm(Y[:, 0, :3] - Y[:, 1, :3], axis=1).min()
    assert true == pytest.approx(110.0, abs=1e-9)
    assert true - 2e-3 < ev["min_pair_distance_m"] <= true


def test_an_open_loop_flight_that_cannot_be_integrated_is_infinite():
    # three held intervals at the start, the middle one with a thrust no integration
    # survives: its defect is infinite, the others are measured, and the open-loop flight
    # from the start fails in it, so its terminal error is inf (not that of the flight
    # up to the failure)
    p = ReconfigurationProblem(S, T, 0.3 * ORB.period, intervals=3)
    hill = np.zeros((4, 2, 6))
    hill[:, :, :3] = S.positions
    alpha = np.tile(S.alpha, (3, 1))
    thrust = np.zeros((3, 2, 3))
    thrust[1, 0, 2] = 1e300
    ev = evidence.evaluate(p, hill, alpha, thrust)
    assert isinstance(ev, dict)
    assert ev["open_loop_terminal_position_m"] == np.inf
    assert ev["violations"]["dynamics_position_m"] == np.inf
    assert ev["violations"]["initial_position_m"] == 0.0
    # the same plan without the bad thrust flies open loop and ends 110 m short of T
    thrust[1, 0, 2] = 0.0
    ev = evidence.evaluate(p, hill, alpha, thrust)
    assert ev["open_loop_terminal_position_m"] == pytest.approx(100.0, rel=1e-6)


def test_initial_velocity_error_is_measured_from_the_deviated_start():
    # a start offset by 0.01 m/s along-track on satellite 1: a plan that starts there
    # has no initial error; one that starts at rest is 0.01 m/s off
    dev = np.zeros((2, 6))
    dev[1, 4] = 0.01
    p = ReconfigurationProblem(S, T, 0.3 * ORB.period, intervals=2, initial_deviation=dev)
    hill = np.zeros((3, 2, 6))
    hill[:, :, :3] = S.positions
    hill[0, 1, 4] = 0.01
    alpha = np.tile(S.alpha, (2, 1))
    ev = evidence.evaluate(p, hill, alpha, np.zeros((2, 2, 3)))
    assert ev["violations"]["initial_velocity_m_s"] == 0.0
    hill[0, 1, 4] = 0.0
    ev = evidence.evaluate(p, hill, alpha, np.zeros((2, 2, 3)))
    assert ev["violations"]["initial_velocity_m_s"] == pytest.approx(0.01, rel=1e-12)


def test_pair_bound_is_the_distance_of_each_chord_between_consecutive_samples():
    # relative position (0, 10) -> (0, 9) -> (10, 9) m: both chords are 9 m from the other
    # satellite at their nearest; a chord from (0, 9) towards (10, 9) - (0, 10) would
    # pass at 8.955 m
    pos = np.zeros((3, 2, 3))
    pos[:, 0, :2] = [[0.0, 10.0], [0.0, 9.0], [10.0, 9.0]]
    got = evidence._pair_lower(pos, (np.array([0]), np.array([1])), 0.0, 1.0)
    assert got == 9.0
    # and the allowance for curvature is subtracted: 2.2 amax h^2 / 8
    got = evidence._pair_lower(pos, (np.array([0]), np.array([1])), 0.5, 2.0)
    assert got == pytest.approx(9.0 - 2.2 * 0.5 * 4.0 / 8.0, rel=1e-15)
