"""The evidence checker, second part (mutation survivors of issue 13,
momex_opt.ocp.evidence; a new file so that the verdicts reached by
``test_mut_ocp_evidence.py`` are kept).

References, none of them the code under test:

* a lone satellite (no links) in Hill's equations: the Clohessy-Wiltshire solution in
  closed form;
* a beam off the origin, its margins worked out by hand;
* a moving plan: each interval integrated here with scipy from its node, sampled at
  the documented points, the chord distances measured on 20001 points of each chord,
  and the interpolation bound ``1.1 * 2 amax h^2 / 8`` from the largest sampled
  acceleration.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import momex_opt as mx
from momex_opt.ocp import ReconfigurationProblem, evidence
from momex_opt.ocp.models import rhs_numpy

ORB = mx.Orbit(6800e3)
M3 = [100.0, 50.0, 80.0]
START = mx.chain_equilibrium_from_positions(M3, [24.0, 0.0, -30.0], ORB)
CLOSE = mx.chain_equilibrium_from_positions(M3, [12.0, 0.0, -15.0], ORB)
TARGET = mx.chain_equilibrium_from_positions(M3, [48.0, 0.0, -60.0], ORB)


def _cw(x0, t, n):
    """Clohessy-Wiltshire position of a satellite released at rest at (x0, 0, 0)."""
    return np.array([(4.0 - 3.0 * np.cos(n * t)) * x0, 6.0 * (np.sin(n * t) - n * t) * x0,
                     0.0])


def test_a_lone_satellite_drifts_as_clohessy_wiltshire():
    lone = mx.chain_equilibrium_from_positions([100.0], [0.0], ORB)
    x0, K, T = 2.0, 3, 900.0
    dev = np.zeros((1, 6))
    dev[0, 0] = x0
    p = ReconfigurationProblem(lone, lone, T, intervals=K, initial_deviation=dev,
                               min_distance=1.0, beam_clearance=1.0)
    n = ORB.n
    ts = np.linspace(0.0, T, K + 1)
    hill = np.zeros((K + 1, 1, 6))
    for k, t in enumerate(ts):                         # nodes on the free drift
        hill[k, 0, :3] = _cw(x0, t, n)
        hill[k, 0, 3:] = [3 * n * np.sin(n * t) * x0, 6 * (n * np.cos(n * t) - n) * x0, 0.0]
    hill[2, 0, 1] += 0.25                              # node 2 misses by 0.25 m along y
    ev = evidence.evaluate(p, hill, np.zeros((K, 0)), np.zeros((K, 1, 3)))
    v = ev["violations"]
    assert v["dynamics_position_m"] == pytest.approx(0.25, rel=1e-8)
    assert v["dynamics_velocity_m_s"] < 1e-12
    assert v["initial_position_m"] == 0.0 and v["initial_velocity_m_s"] == 0.0
    end = _cw(x0, T, n)
    assert v["terminal_position_m"] == pytest.approx(np.abs(end).max(), rel=1e-12)
    # the controls flown open loop from the initial state: the drift itself
    assert ev["open_loop_terminal_position_m"] == pytest.approx(np.abs(end).max(), rel=1e-9)
    # one satellite: no pair, no beam, no link, no force
    assert ev["min_pair_distance_m"] is None and ev["min_beam_distance_m"] is None
    for k in ("min_distance_m", "beam_clearance_m", "link_length_m", "alpha_negative_N",
              "alpha_final_N", "alpha_rate_N_s", "alpha_max_N"):
        assert v[k] == 0.0, k


def test_force_bounds_on_a_formation_without_links_leave_the_scale_tolerances():
    # a lone satellite: alpha_max and alpha_rate_max are accepted (one value per link,
    # none here) and bound nothing, so their tolerances are those of the force scale
    # (the code before the fix took np.min of an empty array: ValueError)
    lone = mx.chain_equilibrium_from_positions([100.0], [0.0], ORB)
    dev = np.zeros((1, 6))
    dev[0, 0] = 2.0
    p = ReconfigurationProblem(lone, lone, 900.0, intervals=2, initial_deviation=dev,
                               alpha_max=1.0, alpha_rate_max=1e-3)
    tol = evidence.tolerances(p)
    n, ell = ORB.n, 2.0                                # ell: the deviation, 2 m
    assert tol["alpha_max_N"] == pytest.approx(1e-6 * 100.0 * ell * n * n, rel=1e-12)
    assert tol["alpha_rate_N_s"] == pytest.approx(1e-6 * 100.0 * ell * n ** 3, rel=1e-12)
    hill = np.zeros((3, 1, 6))
    hill[:, 0, 0] = 2.0
    v = evidence.evaluate(p, hill, np.zeros((2, 0)), np.zeros((2, 1, 3)))["violations"]
    assert v["alpha_max_N"] == 0.0 and v["alpha_rate_N_s"] == 0.0


def test_a_pair_measures_its_distance_and_has_no_beam_to_clear():
    s = mx.chain_equilibrium_from_positions([1000.0, 100.0], [10.0, -100.0], ORB)
    t = mx.chain_equilibrium_from_positions([1000.0, 100.0], [20.0, -200.0], ORB)
    p = ReconfigurationProblem(s, t, 0.3 * ORB.period, intervals=2, min_distance=5.0,
                               beam_clearance=5.0)
    hill = np.zeros((3, 2, 6))
    hill[:, :, :3] = s.positions
    ev = evidence.evaluate(p, hill, np.tile(s.alpha, (2, 1)), np.zeros((2, 2, 3)))
    assert ev["min_pair_distance_m"] == pytest.approx(110.0, rel=1e-9)
    assert ev["min_beam_distance_m"] is None
    assert ev["violations"]["min_distance_m"] == 0.0
    assert ev["violations"]["beam_clearance_m"] == 0.0


def test_beam_lower_bound_of_a_beam_away_from_the_origin():
    # beam from a = (10, 20, 30) to b = (12, 20, 30); satellite 2 m beside its middle,
    # then beyond b by (0.3, 0.4, 0)
    links = np.array([[0, 1]])
    for rel, want in (((1.0, 2.0, 0.0), 2.0), ((2.3, 0.4, 0.0), 0.5),
                      ((-0.6, 0.0, -0.8), 1.0)):
        pos = np.zeros((2, 3, 3))
        pos[:, 0] = [10.0, 20.0, 30.0]
        pos[:, 1] = [12.0, 20.0, 30.0]
        pos[:, 2] = np.add([10.0, 20.0, 30.0], rel)
        assert evidence._beam_lower(pos, links, 0.0, 1.0) == pytest.approx(want, rel=1e-12)


def _moving_plan(p):
    """CLOSE held, satellite 1 pushed 0.5 m up with 1 mm/s along y at node 1."""
    K = p.intervals
    hill = np.zeros((K + 1, 3, 6))
    hill[:, :, :3] = CLOSE.positions
    hill[1, 1, 2] += 0.5
    hill[1, 1, 4] = 1e-3
    return hill, np.tile(CLOSE.alpha, (K, 1)), np.zeros((K, 3, 3))


def _chord_min(p0, p1, n=20001):
    s = np.linspace(0.0, 1.0, n)[:, None]
    return float(np.linalg.norm(p0 + s * (p1 - p0), axis=1).min())


def test_the_distance_bound_is_the_sampled_chords_minus_each_pairs_acceleration_bound():
    p = ReconfigurationProblem(START, TARGET, 0.3 * ORB.period, intervals=3,
                               min_distance=11.9)
    hill, alpha, thrust = _moving_plan(p)
    S = 16
    g = rhs_numpy(p)
    h = p.dt / S
    want = np.inf
    for k in range(p.intervals):
        r = solve_ivp(g, (0.0, p.dt), hill[k].ravel(), method="DOP853", rtol=1e-13,
                      atol=1e-13, dense_output=True, args=(alpha[k], thrust[k]))
        Y = r.sol(np.linspace(0.0, p.dt, S + 1)).T
        acc = np.array([g(0.0, y, alpha[k], thrust[k]).reshape(3, 6)[:, 3:] for y in Y])
        pos = Y.reshape(S + 1, 3, 6)[:, :, :3]
        for i, j in ((0, 1), (0, 2), (1, 2)):
            # this pair's own relative acceleration, largest over the samples
            rel = max(float(np.sqrt((a[i] - a[j]) @ (a[i] - a[j]))) for a in acc)
            d = min(_chord_min(pos[s, i] - pos[s, j], pos[s + 1, i] - pos[s + 1, j])
                    for s in range(S))
            want = min(want, d - 1.1 * rel * h * h / 8)
    ev = evidence.evaluate(p, hill, alpha, thrust)
    assert ev["min_pair_distance_m"] == pytest.approx(want, rel=1e-8)
    assert ev["violations"]["min_distance_m"] == pytest.approx(11.9 - want, rel=1e-6)
    assert want < 11.9 - 0.3
    # 16 points per interval by default; fewer points: a looser bound
    same = evidence.evaluate(p, hill, alpha, thrust, samples_per_interval=16)
    assert same["min_pair_distance_m"] == ev["min_pair_distance_m"]
    assert same["violations"] == ev["violations"]
    fewer = evidence.evaluate(p, hill, alpha, thrust, samples_per_interval=4)
    assert fewer["min_pair_distance_m"] < ev["min_pair_distance_m"] - 1e-4


def _beam_path(path):
    """Beam 0-1 from (0,0,0) to (2,0,0), satellite 2 on ``path`` (S, 3)."""
    pos = np.zeros((len(path), 3, 3))
    pos[:, 1] = [2.0, 0.0, 0.0]
    pos[:, 2] = path
    return pos


def test_beam_lower_bound_uses_both_samples_of_each_pair():
    links = np.array([[0, 1]])
    # nearer first (normal (0, 1, 0)): margins 1 at sample 0 and 3 at sample 1
    assert evidence._beam_lower(_beam_path([(1.0, 1.0, 0.0), (1.0, 3.0, 0.0)]), links,
                                0.0, 1.0) == pytest.approx(1.0, rel=1e-12)


def test_beam_lower_bound_compares_each_sample_with_the_one_before():
    # distances 3, 1, 2: the second pair takes the normal of sample 1, (0, 1, 0), whose
    # margins are 1 and 1.2 (sample 2's own normal (0, 0.6, 0.8) would give 0.6)
    links = np.array([[0, 1]])
    pos = _beam_path([(1.0, 3.0, 0.0), (1.0, 1.0, 0.0), (1.0, 1.2, 1.6)])
    assert evidence._beam_lower(pos, links, 0.0, 1.0) == pytest.approx(1.0, rel=1e-12)
