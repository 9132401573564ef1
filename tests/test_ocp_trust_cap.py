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

from momex_opt.ocp import solve_reconfiguration
from momex_opt.ocp import scp
from momex_opt.status import SolveStatus

from test_ocp_second_order import _hill_rhs, _three_craft


def _steps(sol):
    """The exact stage's records that took a step (ratio known), in order."""
    return [r for r in sol.history if r.get("stage") != "frozen" and "ratio" in r]


def _very_successful(r):
    return r["accepted"] and r["ratio"] > 0.9 and r["step"] >= 0.9 * r["trust_radius"]


@pytest.fixture(scope="module")
def released():
    return solve_reconfiguration(_three_craft(intervals=20))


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
    held = solve_reconfiguration(_three_craft(intervals=20))
    assert held.status is SolveStatus.SOLVED
    assert released.iterations < held.iterations          # 48 vs 61, measured
    # the released run's nodes: each interval integrated with scipy from its node
    p = _three_craft(intervals=20)
    eq = p.start
    f = _hill_rhs(eq.n, np.asarray(eq.masses, float), np.asarray(eq.links))
    worst = 0.0
    for k in range(p.intervals):
        y = solve_ivp(f, (0.0, p.dt), released.hill[k].ravel(), method="DOP853", rtol=1e-12,
                      atol=1e-12, args=(released.alpha[k], released.thrust[k])).y[:, -1]
        worst = max(worst, float(np.abs(y.reshape(-1, 6)[:, :3]
                                        - released.hill[k + 1][:, :3]).max()))
    assert worst < 1e-5                                   # m
    assert released.violations["min_distance_m"] <= 1e-6
    assert released.violations["beam_clearance_m"] <= 1e-6
