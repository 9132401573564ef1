"""The SCP's second-order correction (issue 9).

References, none of them the code under test:
* the Taylor expansion of the exact interval maps: the remainder of a first-order
  model falls 4x when the step halves (a model with a wrong Jacobian entry falls 2x);
* a three-craft case that crept at a fixed trust radius without the correction and
  ended MAX_ITER: with it the run converges, its nodes integrated with scipy from the
  previous node meet the next (independent right-hand side), and Clarabel subproblems
  reach the same objective.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import momex_opt as mx
from momex_opt.exceptions import InputError
from momex_opt.ocp import ReconfigurationProblem, solve_reconfiguration
from momex_opt.ocp import scp
from momex_opt.ocp.api import straight_guess
from momex_opt.ocp.models import Scaling
from momex_opt.status import SolveStatus

R = 6800e3


def _three_craft(intervals=16):
    orb = mx.Orbit(R)
    s = mx.chain_equilibrium_from_positions([100.0] * 3, [30.0, 0.0, -30.0], orb)
    t = mx.chain_equilibrium_from_positions([100.0] * 3, [60.0, 0.0, -60.0], orb)
    dev = np.zeros((3, 6))
    dev[0, 1] = 3.0
    return ReconfigurationProblem(s, t, 0.5 * orb.period, intervals=intervals,
                                  initial_deviation=dev, beam_clearance=2.0, min_distance=5.0)


def _hill_rhs(n, m, links):
    """Hill's equations with the exact beam directions, written out here (SI)."""
    def f(t, y, alpha, thrust):
        h = y.reshape(-1, 6)
        r, v = h[:, :3], h[:, 3:]
        a = np.array(thrust, float)
        for (i, j), al in zip(links, alpha):
            d = r[i] - r[j]
            u = al * d / np.linalg.norm(d)
            a[i] += u / m[i]
            a[j] -= u / m[j]
        a[:, 0] += 3 * n * n * r[:, 0] + 2 * n * v[:, 1]
        a[:, 1] += -2 * n * v[:, 0]
        a[:, 2] += -n * n * r[:, 2]
        return np.concatenate([v, a], axis=1).ravel()
    return f


def test_linear_map_is_the_first_order_taylor_model_of_the_interval_maps():
    p = _three_craft(8)
    sc = Scaling.of(p)
    tr = scp._Transcription(p, sc, scp.ScpOptions())
    X, U = straight_guess(p, sc)
    rng = np.random.default_rng(3)
    dX, dU = rng.standard_normal(X.shape), rng.standard_normal(U.shape)
    lin = tr.linearize(X, U)
    rems = []
    for h in (1e-2, 5e-3, 2.5e-3):
        Xn, Un = X + h * dX, U + h * dU
        rems.append(np.abs(tr.evaluate(Xn, Un) - tr.linear_map(lin, X, U, Xn, Un)).max())
    # second order: each halving divides the remainder by 4 (to within 10 %)
    for big, small in zip(rems, rems[1:]):
        assert 3.6 < big / small < 4.4
    # at zero step the model is the map itself
    np.testing.assert_allclose(tr.linear_map(lin, X, U, X, U), tr.evaluate(X, U),
                               rtol=0, atol=1e-15)


def test_second_order_option_must_be_a_bool():
    with pytest.raises(InputError, match=r"second_order.*True or False"):
        scp.ScpOptions.from_dict({"second_order": 1})


def test_three_craft_creeps_without_the_correction_and_converges_with_it():
    p = _three_craft()
    # (the frozen start named: by default a failed run is followed by one from the
    # straight guess, which here converges without the correction)
    off = solve_reconfiguration(p, solver_options={"second_order": False},
                                warm_start="frozen")
    assert off.status is SolveStatus.MAX_ITER and not off.success
    on = solve_reconfiguration(p)
    assert on.success, on.message
    assert any(r.get("second_order") for r in on.history)
    # every node integrated from the previous one with an independent right-hand side
    f = _hill_rhs(p.n, np.asarray(p.start.masses, float), np.asarray(p.start.links))
    worst = 0.0
    for k in range(p.intervals):
        r = solve_ivp(f, (on.t[k], on.t[k + 1]), on.hill[k].ravel(), method="DOP853",
                      rtol=1e-12, atol=1e-12, args=(on.alpha[k], on.thrust[k]))
        worst = max(worst, float(np.abs(r.y[:, -1].reshape(-1, 6) - on.hill[k + 1])[:, :3].max()))
    assert worst <= on.tolerances["dynamics_position_m"]
    # no worse than where the run without the correction stopped, and the same optimum
    # as interior-point subproblems
    assert on.objective <= off.objective
    ref = solve_reconfiguration(p, solver_options={"subsolver": "clarabel"})
    assert ref.success
    assert abs(on.objective - ref.objective) <= 1e-3 * ref.objective
