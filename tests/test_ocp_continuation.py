"""A feasible point at max_iter is continued once (the default max_iter only).

A first-order method creeps near a curved optimum: the sweep's four-craft chain (1 m /
1 mm/s deviations, 60 intervals) was feasible at 100 subproblems from both starts and
solved at 141 from the straight guess. ``solve_reconfiguration`` continues such a run
from its last iterate once, for max_iter more subproblems; a caller's own max_iter is a
bound and is kept. Here the default is made small (22) so that a small pair shows it.
"""

import dataclasses

import numpy as np
import pytest

from momex_opt import Orbit, chain_equilibrium
from momex_opt.ocp import ReconfigurationProblem, solve_reconfiguration
from momex_opt.ocp import api, evidence
from momex_opt.status import SolveStatus

ORBIT = Orbit(radius=6800e3)


def _pair(K=20):
    a = chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)
    b = chain_equilibrium([1000.0, 100.0], [220.0], ORBIT, y=10.0)
    dev = np.zeros((2, 6))
    dev[0, 0] = 1.0
    return ReconfigurationProblem(a, b, ORBIT.period, intervals=K, initial_deviation=dev,
                                  min_distance=5.0)


@pytest.fixture
def small_default(monkeypatch):
    real = api.ScpOptions.from_dict.__func__

    def from_dict(cls, opts):
        out = real(cls, opts)
        return out if opts and "max_iter" in opts else dataclasses.replace(out, max_iter=22)

    monkeypatch.setattr(api.ScpOptions, "from_dict", classmethod(from_dict))


def test_a_feasible_max_iter_point_is_continued_to_a_solution(small_default):
    p = _pair()
    s = solve_reconfiguration(p)
    cont = [h for h in s.history if h.get("start") == "continued"]
    assert s.success and s.status is SolveStatus.SOLVED, s.message
    assert cont and "subproblems continued a feasible max_iter point, reached after 22" in s.message
    # it starts where the kept run (the straight-line start's) stopped: the trust radius
    # and the penalty of its last subproblem
    kept = [h for h in s.history if h.get("start") == "straight"]
    assert kept and cont[0]["trust_radius"] == kept[-1]["trust_radius"] != 1.0
    assert cont[0]["penalty"] == kept[-1]["penalty"]
    # the continuation is bounded by max_iter too, and counted
    assert sum(1 + ("certificate" in h) + ("second_order" in h) for h in cont) <= 22
    assert s.iterations > 44
    # every subproblem counted once, the continuation's included (the frozen stage, both
    # exact runs and the continuation, each record one subproblem plus its certificate
    # and second-order correction)
    assert s.iterations == sum(1 + ("certificate" in h) + ("second_order" in h)
                               for h in s.history)
    # evidence of the returned point, recomputed
    ev = evidence.evaluate(p, s.hill, s.alpha, s.thrust)
    assert not evidence.within(p, ev["violations"])
    assert ev["objective"] == pytest.approx(s.objective, rel=1e-12, abs=0)
    # the run it continued (the straight-line start's) reaches the same point uncut
    assert "kept: the straight-line start" in s.message
    ref = solve_reconfiguration(p, warm_start="straight", solver_options={"max_iter": 300})
    assert ref.success
    assert s.objective == pytest.approx(ref.objective, rel=1e-6, abs=0)


def test_an_explicit_max_iter_is_a_bound(small_default):
    s = solve_reconfiguration(_pair(), solver_options={"max_iter": 22})
    assert s.status is SolveStatus.MAX_ITER and not s.success
    assert not any(h.get("start") == "continued" for h in s.history)
    assert "continued" not in s.message


def test_an_infeasible_max_iter_point_is_not_continued(monkeypatch):
    real = api.ScpOptions.from_dict.__func__
    monkeypatch.setattr(api.ScpOptions, "from_dict", classmethod(
        lambda cls, o: dataclasses.replace(real(cls, o), max_iter=1)))
    s = solve_reconfiguration(_pair())
    assert s.status is SolveStatus.MAX_ITER and not s.success
    assert not any(h.get("start") == "continued" for h in s.history)


def test_a_run_already_solved_is_not_continued(monkeypatch):
    # staying put at max_iter 1: the evidence finds zero propellant and feasibility, a
    # global optimum (SOLVED); it was continued anyway (red team)
    real = api.ScpOptions.from_dict.__func__
    monkeypatch.setattr(api.ScpOptions, "from_dict", classmethod(
        lambda cls, o: dataclasses.replace(real(cls, o), max_iter=1)))
    a = chain_equilibrium([100.0, 100.0, 100.0], [10.0, 10.0], ORBIT)
    s = solve_reconfiguration(ReconfigurationProblem(a, a, ORBIT.period, intervals=10))
    assert s.status is SolveStatus.SOLVED and s.objective == 0.0
    assert not any(h.get("start") == "continued" for h in s.history)
    assert "continued" not in s.message


def test_a_continuation_without_a_better_point_keeps_the_first_and_says_so(small_default,
                                                                            monkeypatch):
    # the continuation judged no better: the run continued is kept, its message tells of
    # the continuation (the choice between the two starts is left as it is)
    real = api._better
    monkeypatch.setattr(api, "_better", lambda a, b: False if any(
        h.get("start") == "continued" for h in a["res"].history) else real(a, b))
    s = solve_reconfiguration(_pair())
    cont = [h for h in s.history if h.get("start") == "continued"]
    n = sum(1 + ("certificate" in h) + ("second_order" in h) for h in cont)
    assert cont and s.status is SolveStatus.MAX_ITER and not s.success
    assert s.message.startswith("not converged in 22 subproblems (max_iter)")
    assert f" [continued {n} more subproblems from it without a better point: converged in " in s.message
