"""The evidence integrates many intervals in one scipy system (issue 9, speed).

Reference: each interval integrated on its own with scipy from its node, with the
single-copy right-hand side (the code path the evidence used before batching), for
the three models; and a collapsed link inside a batch, which must still be found while
the other intervals of that batch are measured.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import momex_opt as mx
from momex_opt.ocp import ReconfigurationProblem
from momex_opt.ocp import evidence
from momex_opt.ocp.models import rhs_numpy

R = 6800e3


def _problem(dynamics, intervals=7):
    orb = mx.Orbit(R)
    s = mx.chain_equilibrium_from_positions([100.0, 50.0, 80.0], [24.0, 0.0, -30.0], orb)
    t = mx.chain_equilibrium_from_positions([100.0, 50.0, 80.0], [48.0, 0.0, -60.0], orb)
    return ReconfigurationProblem(s, t, 0.3 * orb.period, intervals=intervals,
                                  dynamics=dynamics)


def _random_case(p, seed):
    rng = np.random.default_rng(seed)
    K, N, L = p.intervals, p.nsats, p.nlinks
    nodes = np.repeat(p.initial_state()[None], K, axis=0)
    nodes[:, :, :3] += rng.normal(0, 2.0, (K, N, 3))
    nodes[:, :, 3:] += rng.normal(0, 1e-3, (K, N, 3))
    alpha = np.abs(np.asarray(p.start.alpha)[None, :] * (1 + 0.5 * rng.standard_normal((K, L))))
    thrust = rng.normal(0, 1e-5, (K, N, 3))
    return nodes, alpha, thrust


@pytest.mark.parametrize("dynamics", ["hill", "nonlinear", "frozen"])
def test_batched_intervals_match_each_interval_integrated_alone(dynamics):
    p = _problem(dynamics)
    nodes, alpha, thrust = _random_case(p, 11)
    samples = 4
    ends, pts, acc = evidence.integrate_batch(p, nodes, p.dt, alpha, thrust, samples)
    g = rhs_numpy(p)
    ts = np.linspace(0.0, p.dt, samples + 1)
    for k in range(p.intervals):
        r = solve_ivp(g, (0.0, p.dt), nodes[k].ravel(), method="DOP853", rtol=1e-13,
                      atol=1e-12, dense_output=True, args=(alpha[k], thrust[k]))
        scale = np.abs(r.y).max()
        np.testing.assert_allclose(ends[k].ravel(), r.y[:, -1], rtol=0, atol=1e-11 * scale)
        np.testing.assert_allclose(pts[k].reshape(samples + 1, -1), r.sol(ts).T, rtol=0,
                                   atol=1e-10 * scale)
        a = np.array([g(0.0, y, alpha[k], thrust[k]).reshape(-1, 6)[:, 3:]
                      for y in r.sol(ts).T])
        np.testing.assert_allclose(acc[k], a, rtol=1e-8, atol=1e-15)


def test_a_collapsed_link_inside_a_batch_is_found_and_the_rest_measured():
    p = _problem("hill", intervals=6)
    nodes = np.repeat(p.start.positions[None], p.intervals + 1, axis=0)
    hill = np.zeros((p.intervals + 1, p.nsats, 6))
    hill[:, :, :3] = nodes
    hill[3, 1, :3] = hill[3, 0, :3]              # node 3: a beam of zero length
    alpha = np.tile(p.start.alpha, (p.intervals, 1))
    ev = evidence.evaluate(p, hill, alpha, np.zeros((p.intervals, p.nsats, 3)))
    assert ev["violations"]["link_length_m"] > 0
    assert ev["violations"]["dynamics_position_m"] == float("inf")
    with pytest.raises(evidence._NonFinite):
        evidence.integrate_batch(p, hill[:-1], p.dt, alpha, np.zeros((p.intervals, 3, 3)), 2)
