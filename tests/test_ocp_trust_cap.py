"""The SCP's cap on the trust radius after a rejection, and its release (issue 9).

After a rejected step the radius is cut 4x and may not grow past that value again until
``CAP_RELEASE`` consecutive steps at the cap were very successful (ratio > 0.9, the step
on the trust box). Held for good, the two-craft case at 400 intervals crept at ratio ~1
for 70 subproblems. References, none of them the code under test: the rule as stated,
checked on the recorded history of a run; the same run with the release switched off;
the interval maps of the returned nodes integrated with scipy (independent right-hand
side, as in tests/test_ocp_second_order.py).
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import momex_opt as mx
from momex_opt.ocp import ReconfigurationProblem, solve_reconfiguration
from momex_opt.ocp import scp
from momex_opt.status import SolveStatus

R = 6800e3


def _three_craft(intervals=20):
    orb = mx.Orbit(R)
    s = mx.chain_equilibrium_from_positions([100.0] * 3, [30.0, 0.0, -30.0], orb)
    t = mx.chain_equilibrium_from_positions([100.0] * 3, [60.0, 0.0, -60.0], orb)
    dev = np.zeros((3, 6))
    dev[0, 1] = 3.0
    return ReconfigurationProblem(s, t, 0.5 * orb.period, intervals=intervals,
                                  initial_deviation=dev, beam_clearance=2.0, min_distance=5.0)


def _steps(sol):
    """The exact stage's records that took a step (ratio known), in order."""
    return [r for r in sol.history if r.get("stage") != "frozen" and "ratio" in r]


def _very_successful(r):
    return r["accepted"] and r["ratio"] > 0.9 and r["step"] >= 0.9 * r["trust_radius"]


@pytest.fixture(scope="module")
def released():
    return solve_reconfiguration(_three_craft())


def test_radius_grows_past_a_cap_only_after_the_stated_run_of_successes(released):
    assert released.status is SolveStatus.SOLVED
    h = _steps(released)
    cap, streak, releases = None, 0, 0
    for a, b in zip(h, h[1:]):
        if not a["accepted"]:
            cap, streak = 0.25 * a["trust_radius"], 0
            continue
        if cap is not None and a["trust_radius"] <= cap * (1 + 1e-12):
            streak = streak + 1 if _very_successful(a) else 0
            if b["trust_radius"] > cap * (1 + 1e-12):
                # the radius left the cap: only on the CAP_RELEASE-th success in a row
                assert streak >= 2, (a["iteration"], streak)
                releases += 1
                cap, streak = None, 0
    assert releases >= 1          # this case does release the cap (4 times, measured)


def test_release_cuts_the_subproblems_and_keeps_a_feasible_point(released, monkeypatch):
    monkeypatch.setattr(scp, "CAP_RELEASE", 10 ** 9)
    held = solve_reconfiguration(_three_craft())
    assert held.status is SolveStatus.SOLVED
    assert released.iterations < held.iterations          # 48 vs 61, measured
    # the released run's nodes: each interval integrated with scipy from its node
    p = _three_craft()
    eq = p.start
    n, m, links = eq.n, np.asarray(eq.masses, float), np.asarray(eq.links)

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

    worst = 0.0
    for k in range(p.intervals):
        y = solve_ivp(f, (0.0, p.dt), released.hill[k].ravel(), method="DOP853", rtol=1e-12,
                      atol=1e-12, args=(released.alpha[k], released.thrust[k])).y[:, -1]
        worst = max(worst, float(np.abs(y.reshape(-1, 6)[:, :3]
                                        - released.hill[k + 1][:, :3]).max()))
    assert worst < 1e-5                                   # m
    assert released.violations["min_distance_m"] <= 1e-6
    assert released.violations["beam_clearance_m"] <= 1e-6
