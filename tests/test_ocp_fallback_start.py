"""The default start's fallback, the messages of an unsolved run, the open-loop note and
the initial velocity's range (issue 9; found by a red-team sweep of 44 problems).

* With ``warm_start=None`` a run from the frozen-stiffness warm start that ends without
  a solution is followed by one from the straight-line guess, and the better answer is
  kept: here a pair squeezed from 110 m to 20 m past a 19.5 m distance bound on 12
  intervals, which the frozen start leaves ``not_converged`` and the straight guess
  solves. References: each start run alone (``warm_start="frozen"`` / ``"straight"``),
  whose results the default must reproduce exactly.
* An unsolved result's message says what the last iterate is and what to try.
* A solved plan whose open-loop flight ends far from the target says so.
* ``initial_deviation`` velocities beyond 0.05 x the orbital speed are refused, like
  positions beyond 0.05 x the orbit radius.
"""

import numpy as np
import pytest

from momex_opt import Orbit, chain_equilibrium
from momex_opt.exceptions import InputError
from momex_opt.ocp import ReconfigurationProblem, solve_reconfiguration
from momex_opt.ocp import api
from momex_opt.status import SolveStatus

ORB = Orbit(radius=6800e3)


def _squeeze():
    a = chain_equilibrium([1000.0, 100.0], [110.0], ORB, y=10.0)
    b = chain_equilibrium([1000.0, 100.0], [20.0], ORB, y=10.0)
    rng = np.random.default_rng(9)
    dev = np.zeros((2, 6))
    dev[:, :3] = rng.uniform(-1.0, 1.0, (2, 3))
    dev[:, 3:] = rng.uniform(-1e-3, 1e-3, (2, 3))
    return ReconfigurationProblem(a, b, 0.5 * ORB.period, intervals=12, min_distance=19.5,
                                  initial_deviation=dev)


@pytest.fixture(scope="module")
def runs():
    p = _squeeze()
    return {"auto": solve_reconfiguration(p),
            "frozen": solve_reconfiguration(p, warm_start="frozen"),
            "straight": solve_reconfiguration(p, warm_start="straight")}


def test_default_start_falls_back_to_the_straight_guess_and_keeps_the_better(runs):
    auto, frozen, straight = runs["auto"], runs["frozen"], runs["straight"]
    assert not frozen.success and straight.success, (frozen.message, straight.message)
    assert auto.success and auto.status is SolveStatus.SOLVED
    # the kept answer is the straight run's, bit for bit
    np.testing.assert_array_equal(auto.hill, straight.hill)
    np.testing.assert_array_equal(auto.alpha, straight.alpha)
    assert auto.objective == straight.objective
    # its message says which start won and how the other ended
    assert "[kept: the straight-line start; the frozen-stiffness warm start ended " \
           f"{frozen.status.value}: " in auto.message
    # both runs in the history and the count; the second run's records are marked
    assert auto.iterations == frozen.iterations + straight.iterations
    marked = [h for h in auto.history if h.get("start") == "straight"]
    assert len(marked) == len(straight.history)
    assert len(auto.history) == len(frozen.history) + len(straight.history)
    assert all("start" not in h for h in auto.history[:len(frozen.history)])


def test_a_named_start_runs_once_and_its_failure_says_what_to_do(runs):
    frozen = runs["frozen"]
    assert not any(h.get("start") == "straight" for h in frozen.history)
    m = frozen.message
    assert "last iterate: objective " in m and "largest interval defect" in m
    assert "feas_tol 1e-08" in m
    assert "to act:" in m and "try warm_start='straight' or 'frozen'" in m


def test_better_prefers_a_solution_then_the_evidence_then_the_objective():
    def run(ok, bad, obj, worst=1.0):
        return {"status": SolveStatus.SOLVED if ok else SolveStatus.MAX_ITER,
                "bad": ["terminal_position_m"] if bad else [],
                "ev": {"objective": obj, "violations": {"a": worst, "b": 0.0}},
                "tol": {"a": 1.0, "b": 1.0}}
    assert api._better(run(True, False, 9.0), run(False, False, 1.0))
    assert not api._better(run(False, False, 1.0), run(True, False, 9.0))
    assert api._better(run(False, False, 9.0), run(False, True, 1.0))
    assert not api._better(run(False, True, 1.0), run(False, False, 9.0))
    assert api._better(run(True, False, 1.0), run(True, False, 2.0))
    assert not api._better(run(True, False, 2.0), run(True, False, 1.0))
    assert not api._better(run(True, False, 1.0), run(True, False, 1.0))   # a tie: the first
    assert api._better(run(False, True, 5.0, worst=2.0), run(False, True, 1.0, worst=3.0))
    assert not api._better(run(False, True, 1.0, worst=3.0), run(False, True, 5.0, worst=2.0))


def test_advice_names_max_iter_and_a_missing_min_distance():
    a = chain_equilibrium([100.0, 100.0], [10.0], ORB)
    b = chain_equilibrium([100.0, 100.0], [20.0], ORB)
    dev = np.zeros((2, 6))
    dev[0, 0] = 1.0
    p = ReconfigurationProblem(a, b, ORB.period, intervals=8, initial_deviation=dev)
    sol = solve_reconfiguration(p, warm_start="straight", solver_options={"max_iter": 2})
    assert sol.status is SolveStatus.MAX_ITER
    m = sol.message
    assert m.startswith("not converged in 2 subproblems (max_iter)")
    assert "continue from this point with warm_start=<this solution> and a larger " \
           "solver_options['max_iter']" in m
    assert "set min_distance: without it the optimum can pass satellites through each " \
           "other" in m
    close = np.linalg.norm(sol.hill[:, 0, :3] - sol.hill[:, 1, :3], axis=1).min()
    assert f"closest pass of this point at the nodes {close:.3g} m" in m
    assert f"objective {sol.objective:.6g} kg m/s" in m


def test_open_loop_note_on_a_solved_plan(runs, monkeypatch):
    straight = runs["straight"]
    drift = straight.extra["open_loop_terminal_position_m"]
    assert np.isfinite(drift) and drift > 0
    p = _squeeze()
    monkeypatch.setattr(api, "OPEN_LOOP_NOTE", 0.0)
    s = solve_reconfiguration(p, warm_start="straight")
    assert s.success and s.message.startswith(straight.message)
    assert (f"note: flown open loop from the initial state (no feedback), these controls "
            f"end {drift:.3g} m from the target") in s.message
    monkeypatch.setattr(api, "OPEN_LOOP_NOTE", np.inf)
    s = solve_reconfiguration(p, warm_start="straight")
    assert "open loop" not in s.message
    # the default threshold: 1 % of the length scale
    from momex_opt.ocp.models import Scaling
    assert ("open loop" in straight.message) == (drift > 0.01 * Scaling.of(p).ell)


def test_initial_velocity_beyond_the_hill_range_is_refused():
    a = chain_equilibrium([100.0, 100.0], [10.0], ORB)
    b = chain_equilibrium([100.0, 100.0], [20.0], ORB)
    speed = ORB.n * ORB.radius                         # m/s
    dev = np.zeros((2, 6))
    dev[1, 3:] = [0.0, 0.051 * speed, 0.0]
    with pytest.raises(InputError, match=r"initial_deviation\[1\] has a velocity of .* m/s: "
                                         r"beyond 0.05 x the orbital speed") as e:
        ReconfigurationProblem(a, b, ORB.period, intervals=4, initial_deviation=dev)
    assert e.value.field == "initial_deviation"
    dev[1, 3:] = [0.03 * speed, 0.0, 0.03 * speed]      # |v| = 0.042 n r: accepted
    ReconfigurationProblem(a, b, ORB.period, intervals=4, initial_deviation=dev)
