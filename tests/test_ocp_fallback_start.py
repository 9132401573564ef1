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
    assert not api._better(run(False, True, 1.0, worst=2.0), run(False, True, 5.0, worst=2.0))
    # the worst violation is measured against each tolerance
    r = {"ev": {"violations": {"a": 3.0, "b": 1.0}}, "tol": {"a": 2.0, "b": 0.25}}
    assert api._worst_ratio(r) == 4.0


def test_hill_speed_check_edges():
    import warnings
    from momex_opt.formation import check_hill_speed
    limit = 0.05 * (ORB.n * ORB.radius)
    check_hill_speed(np.array([[limit, 0.0, 0.0]]), ORB)             # at the limit: accepted
    check_hill_speed(np.zeros((0, 3)), ORB)                          # no satellite
    with pytest.raises(InputError, match=r"velocities\[0\]"):
        check_hill_speed(np.array([[np.nextafter(limit, np.inf), 0.0, 0.0]]), ORB)
    with pytest.raises(InputError, match=r"velocities\[1\] has a velocity of nan"):
        check_hill_speed(np.array([[0.0, 0.0, 0.0], [np.nan, 0.0, 0.0], [1e9, 0, 0]]), ORB)
    with pytest.raises(InputError, match=r"^velocities\[1\] has a velocity of inf m/s") as e:
        with warnings.catch_warnings():
            warnings.simplefilter("error")                           # no overflow warning
            check_hill_speed(np.array([[0.0, 0.0, 0.0], [1e308, 1e308, 0.0]]), ORB)
    assert e.value.field == "velocities"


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
    # the pair starts 10 m apart and ends 20 m apart: a pass below 1 m would name
    # min_distance; this point's does not come that close
    close = np.linalg.norm(sol.hill[:, 0, :3] - sol.hill[:, 1, :3], axis=1).min()
    assert ("set min_distance" in m) == (close < 0.1 * 10.0 * (1 + 1e-9)), (close, m)
    assert f"objective {sol.objective:.6g} kg m/s" in m
    assert "try warm_start='straight' or 'frozen'; more intervals or a longer duration " \
           "may help" in m


def test_advice_tips_follow_the_last_iterate():
    from types import SimpleNamespace
    from momex_opt.ocp.scp import ScpOptions
    a = chain_equilibrium([100.0, 100.0], [10.0], ORB)
    b = chain_equilibrium([100.0, 100.0], [20.0], ORB)
    p = ReconfigurationProblem(a, b, ORB.period, intervals=2)
    hill = np.zeros((3, 2, 6))
    hill[:, 0, 2] = [5.0, 0.4, 10.0]                # z of satellite 0: 0.4 m at the middle
    hill[:, 1, 2] = [-5.0, 0.0, -10.0]
    ev = {"objective": 1.5, "violations": {"x": 3.0, "y": 0.0}}
    tol = {"x": 0.0, "y": 1.0}                      # an underflowed tolerance
    res = SimpleNamespace(status=SolveStatus.NOT_CONVERGED)
    o = ScpOptions()
    m = api._advice(p, o, res, ev, tol, ["x"], 2e-3, hill)
    assert m.startswith("; last iterate: objective 1.5 kg m/s, largest interval defect "
                        "0.002 (feas_tol 1e-08, nondimensional); recomputed evidence "
                        "outside tolerance for x (worst x = 3, inf x its tolerance)")
    assert "continue from this point" not in m and "loosen the bounds" not in m
    assert "satellites 0 and 1 pass 0.4 m apart at the nodes: set min_distance" in m
    m = api._advice(p, o, SimpleNamespace(status=SolveStatus.MAX_ITER), ev, tol, [], 0.0,
                    hill, tried_both=True, binding=True)
    assert "continue from this point with warm_start" in m
    assert "; loosen the bounds named binding, or give the manoeuvre more time; " in m
    assert "try warm_start" not in m and "; more intervals or a longer duration" in m
    hill[1, 0, 2] = 1.1                              # 1.1 m: not below 0.1 x 10 m
    m = api._advice(p, o, res, ev, tol, [], 0.0, hill)
    assert "set min_distance" not in m
    assert api._ratio(0.0, 0.0) == 0.0 and api._ratio(1e-300, 0.0) == np.inf


def test_a_failed_frozen_stage_is_not_run_twice(monkeypatch):
    # with max_iter 3 the frozen stage itself ends unsolved, so the exact stage starts
    # from the straight guess: a second run from it would repeat the first
    import momex_opt.ocp.api as A_
    seen = []
    orig = A_.run_scp

    def spy(tr, X0, U0, options, progress=None):
        res, t = orig(tr, X0, U0, options, progress)
        seen.append((tr.p.dynamics, res.status))
        return res, t
    monkeypatch.setattr(A_, "run_scp", spy)
    sol = solve_reconfiguration(_squeeze(), solver_options={"max_iter": 3})
    assert [d for d, _ in seen] == ["frozen", "hill"] and not seen[0][1].ok
    assert not sol.success
    assert (f"(the frozen-stiffness warm start ended {seen[0][1].value}: the exact stage "
            f"started from the straight-line guess)") in sol.message
    assert "kept:" not in sol.message and "try warm_start" not in sol.message
    assert not any(h.get("start") == "straight" for h in sol.history)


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


def test_advice_names_the_pair_that_passes_close_and_the_worst_violation():
    from types import SimpleNamespace
    from momex_opt.ocp.scp import ScpOptions
    three = chain_equilibrium([100.0, 100.0, 100.0], [10.0, 10.0], ORB)
    p = ReconfigurationProblem(three, three, ORB.period, intervals=4)
    # 5 nodes, z only. Pair (1,2): 10 m apart at both ends, 0.9 m at node 1, below
    # 0.1 x 10 m: named. Pair (0,1): 20 m at the start, 10 m at the end, exactly 1 m at
    # node 3 = 0.1 x min(20, 10) m: not below, so not named (it would be against the
    # start's distance alone). Pair (0,2): never close.
    z = np.array([[20.0, 0.0, -10.0], [20.0, 5.0, 4.1], [20.0, 0.0, -10.0],
                  [1.0, 0.0, -10.0], [10.0, 0.0, -10.0]])
    hill = np.zeros((5, 3, 6))
    hill[:, :, 2] = z
    assert 0.1 * 10.0 == 1.0
    ev = {"objective": 0.25, "violations": {"a": 1.0, "b": 3.0, "c": 2.0}}
    tol = {"a": 0.1, "b": 1.0, "c": 1.0}      # ratios 10, 3, 2: the worst is a, not b
    res = SimpleNamespace(status=SolveStatus.NOT_CONVERGED)
    m = api._advice(p, ScpOptions(), res, ev, tol, ["b", "a", "c"], 0.0, hill)
    assert ("recomputed evidence outside tolerance for b, a, c (worst a = 1, 10 x its "
            "tolerance)") in m
    # four intervals an orbit: the chain's fastest mode (2.06 n) turns 3.24 a step
    assert m.endswith("; to act: the formation's fastest mode at the start or target has "
                      "rate 2.06 n, 3.24 per interval (it grows or turns that much in "
                      "each), where the subproblems' linearization of an interval is poor: "
                      "use at least 13 intervals; "
                      "try warm_start='straight' or 'frozen'; more intervals or "
                      "a longer duration may help; satellites 1 and 2 pass 0.9 m apart at "
                      "the nodes: set min_distance (without it the optimum can pass "
                      "satellites through each other, where the SCP stalls)")
    # with min_distance, or a lone satellite: no such tip
    q = ReconfigurationProblem(three, three, ORB.period, intervals=4, min_distance=0.5)
    assert "set min_distance" not in api._advice(q, ScpOptions(), res, ev, tol, [], 0.0, hill)
    lone = chain_equilibrium([100.0], [], ORB)
    r = ReconfigurationProblem(lone, lone, ORB.period, intervals=4)
    m1 = api._advice(r, ScpOptions(), res, ev, tol, [], 0.0, np.zeros((5, 1, 6)))
    assert "set min_distance" not in m1 and m1.count("; to act: ") == 1
    # each pair's own start and end distance sets its threshold: (0,1) passes 1.2 m
    # apart, against 0.1 x min(10 at the start, 40 at the end); (1,2) 1.2 m, against
    # 0.1 x min(30, 10): neither is below, so no tip (another node or another
    # satellite's end would raise the threshold above 1.2 m)
    z2 = np.array([[10.0, 0.0, -30.0], [30.0, 0.0, -30.0], [40.0, 0.0, -1.2],
                   [21.2, 20.0, -30.0], [40.0, 0.0, -10.0]])
    h2 = np.zeros((5, 3, 6))
    h2[:, :, 2] = z2
    assert "set min_distance" not in api._advice(p, ScpOptions(), res, ev, tol, [], 0.0, h2)
    # a diverged iterate (infinite, or so large its squares overflow): no warning
    import warnings
    for bad_node in (np.inf, 1e300):
        h = hill.copy()
        h[2, 1:, 2] = bad_node
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            api._advice(p, ScpOptions(), res, ev, tol, [], 0.0, h)
