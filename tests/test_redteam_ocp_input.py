"""Hostile input of the reconfiguration optimizer (red-team review of 2026-12-17, issue 9).

Each case was found by a reviewer who tried to get past the validation; each is
checked against the rule it broke, not against today's message only:

* a tiny positive ``isp`` overflowed the propellant weights, and the solve hung on NaN
  costs (now an ``InputError`` naming ``isp``, before any solver);
* a tiny positive ``thrust_max`` overflowed the centre-of-mass LP's right-hand side
  (scipy's ``ValueError``, cvxpy's ``SolverError``, or a proof that gave up): it is a
  proven ``INFEASIBLE`` with the bound the centre of mass needs, the same bound as with
  an ordinary ``thrust_max``;
* numpy string arrays for the string options (accepted, or numpy's "truth value"
  error);
* too few intervals for the RK4 substeps was found only by the transcription, after the
  feasibility LP, and a problem file with them loaded without complaint;
* ``replay`` let an unknown keyword and a solution without its problem through as bare
  ``TypeError`` / ``AttributeError``;
* a point the recomputed evidence finds feasible and that spends no propellant was
  returned as "locally infeasible" (the SCP's own conservative distance margins): it is
  optimal by the objective's lower bound, 0.
"""

import dataclasses

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.cli import main
from momex_opt.exceptions import InputError
from momex_opt.ocp import (ReconfigurationProblem, evidence, feasibility, replay,
                           solve_reconfiguration)
from momex_opt.problems import ProblemFileError, load_reconfiguration
from momex_opt.status import SolveStatus

ORB = mx.Orbit(radius=6800e3)
START = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORB, y=10.0)
TARGET = mx.chain_equilibrium([1000.0, 100.0], [220.0], ORB, y=10.0)
P = ORB.period
#: both satellites 100 m out radially: the centre of mass must move 100 m
DEV = [[100.0, 0, 0, 0, 0, 0], [100.0, 0, 0, 0, 0, 0]]

PAIR_FILE = """
source = "red-team test"
[orbit]
radius = 6800e3
[start]
kind = "chain"
masses = [1000.0, 100.0]
z = [10.0, -100.0]
y = 10.0
[target]
kind = "chain"
masses = [1000.0, 100.0]
z = [20.0, -200.0]
y = 10.0
[maneuver]
duration_orbits = 1.0
"""


def _no_solver(monkeypatch):
    """Fail the test if any solver is reached (the feasibility LP or the SCP)."""
    def boom(*a, **k):
        raise AssertionError("a solver ran before the input was refused")
    monkeypatch.setattr(feasibility, "com_thrust_needed", boom)
    monkeypatch.setattr("momex_opt.ocp.api.run_scp", boom)


@pytest.mark.parametrize("isp", [1e-320, 5e-324, 1e-307])
def test_an_isp_that_overflows_the_propellant_weights_is_refused(isp):
    assert not np.isfinite(1000.0 / (9.80665 * isp))           # the weight overflows
    with pytest.raises(InputError) as e:
        ReconfigurationProblem(START, TARGET, 0.25 * P, intervals=20, isp=isp, thrust_max=1e-3)
    assert e.value.field == "isp"
    assert str(e.value) == (f"isp = {isp:g} s: the propellant weights m_i / (g0 isp) overflow "
                            f"(masses 100 to 1000 kg); a specific impulse must be a physical "
                            f"number of seconds")


def test_an_isp_that_underflows_the_propellant_weights_is_refused():
    import momex_opt as mx
    orb = START.orbit
    a = mx.chain_equilibrium_from_positions([1e-20, 1e-20], [5.0, -5.0], orb)
    b = mx.chain_equilibrium_from_positions([1e-20, 1e-20], [10.0, -10.0], orb)
    assert 1e-20 / (9.80665 * 1e308) == 0.0                     # the weight underflows
    with pytest.raises(InputError) as e:
        ReconfigurationProblem(a, b, 0.25 * P, intervals=20, isp=1e308, thrust_max=1e-3)
    assert e.value.field == "isp"
    assert str(e.value) == ("isp = 1e+308 s: the propellant weights m_i / (g0 isp) underflow "
                            "to 0 (masses 1e-20 to 1e-20 kg); a specific impulse must be a "
                            "physical number of seconds")


def test_a_tiny_but_finite_weight_isp_is_accepted_and_solves():
    # 1e-300 s gives finite weights (1e302 kg per m/s): accepted, and the unperturbed pair
    # spends nothing either way
    p = ReconfigurationProblem(START, TARGET, 0.25 * P, intervals=20, isp=1e-300,
                               thrust_max=1e-3)
    assert p.isp == 1e-300
    sol = solve_reconfiguration(p)
    assert sol.success and sol.objective == 0.0 and sol.problem.objective_unit() == "kg"


def test_a_tiny_isp_in_a_problem_file_names_the_field(tmp_path):
    f = tmp_path / "isp.toml"
    f.write_text(PAIR_FILE + "intervals = 20\nisp = 1e-320\nthrust_max = 1e-3\n")
    with pytest.raises(ProblemFileError, match=r"maneuver\.isp: isp = .*overflow"):
        load_reconfiguration(f)


@pytest.mark.parametrize("norm", ["axis", "l2"])
def test_a_tiny_thrust_max_is_a_proven_infeasibility_with_the_same_needed_bound(norm):
    ref = ReconfigurationProblem(START, TARGET, 0.25 * P, intervals=20, thrust_max=1e-5,
                                 initial_deviation=DEV, thrust_norm=norm)
    needed = feasibility.com_thrust_needed(ref)["needed"]
    # moving the centre of mass 100 m and stopping it in a quarter orbit takes ~1e-4 m/s^2
    assert 1e-5 < needed < 1e-3
    for tmax in (1e-320, 1e-300, 1e-12):
        p = dataclasses.replace(ref, thrust_max=tmax)
        r = feasibility.com_thrust_needed(p)
        assert r["status"].ok and r["needed"] == pytest.approx(needed, rel=1e-6)
        sol = solve_reconfiguration(p)
        assert sol.status is SolveStatus.INFEASIBLE and not sol.success
        assert sol.iterations == 0
        assert "binding: thrust_max" in sol.message
        assert f"{needed:.4g}"[:5] in sol.message


@pytest.mark.parametrize("field, value", [
    ("thrust_norm", np.array(["l2"])), ("thrust_norm", np.array("axis")),
    ("thrust_norm", np.array(["axis", "l2"])), ("objective", np.array(["delta_v"])),
    ("dynamics", np.array(["hill", "frozen"])), ("dynamics", b"hill"),
])
def test_string_options_must_be_strings(field, value):
    with pytest.raises(InputError) as e:
        ReconfigurationProblem(START, TARGET, 0.25 * P, intervals=10, thrust_max=1e-3,
                               **{field: value})
    assert e.value.field == field
    assert str(e.value).startswith(f"{field} = ") and "must be one of" in str(e.value)


@pytest.mark.parametrize("kwargs, field", [
    ({"method": np.array(["scp"])}, "method"),
    ({"method": np.array(["scp", "auto"])}, "method"),
    ({"solver_options": {"subsolver": np.array(["clarabel"])}}, "solver_options"),
    ({"solver_options": {"subsolver": np.array(["clarabel", "highs"])}}, "solver_options"),
])
def test_solver_string_arguments_must_be_strings(kwargs, field, monkeypatch):
    p = ReconfigurationProblem(START, TARGET, 0.25 * P, intervals=10)
    _no_solver(monkeypatch)
    with pytest.raises(InputError) as e:
        solve_reconfiguration(p, **kwargs)
    assert e.value.field == field and "must be one of" in str(e.value)


def test_too_few_intervals_is_refused_before_any_solver(monkeypatch):
    # one interval of a whole orbit needs ceil(2 pi / 5e-3) = 1257 RK4 substeps
    p = ReconfigurationProblem(START, TARGET, P, intervals=1, thrust_max=1e-3)
    _no_solver(monkeypatch)
    with pytest.raises(InputError) as e:
        solve_reconfiguration(p)
    assert e.value.field == "intervals"
    assert str(e.value) == (f"intervals = 1: each interval of {P:.4g} s would need 1257 "
                            f"Runge-Kutta substeps (more than 200); use at least 7 intervals")
    monkeypatch.undo()
    # explicit substeps within the limit are the user's choice: no refusal there
    sol = solve_reconfiguration(p, solver_options={"substeps": 200, "max_iter": 1})
    assert sol.extra["substeps"] == 200
    # and 7 intervals need ceil((2 pi / 7) / 5e-3) = 180 automatic substeps: accepted
    sol = solve_reconfiguration(dataclasses.replace(p, intervals=7),
                                solver_options={"max_iter": 1})
    assert sol.extra["substeps"] == 180


def test_a_problem_file_with_too_few_intervals_names_the_field(tmp_path):
    f = tmp_path / "few.toml"
    f.write_text(PAIR_FILE + "intervals = 5\n")
    with pytest.raises(ProblemFileError) as e:
        load_reconfiguration(f)
    assert "maneuver.intervals: intervals = 5: each interval" in str(e.value)
    assert "use at least 7 intervals" in str(e.value)
    f.write_text(PAIR_FILE + "intervals = 7\n")
    assert load_reconfiguration(f).problem.intervals == 7


def test_cli_intervals_too_few_exits_2_before_printing_or_solving(tmp_path, capsys,
                                                                  monkeypatch):
    f = tmp_path / "pair.toml"
    f.write_text(PAIR_FILE + "intervals = 20\n")
    _no_solver(monkeypatch)
    out = tmp_path / "res"
    assert main(["reconfigure", str(f), "--intervals", "1", "--out", str(out)]) == 2
    cap = capsys.readouterr()
    assert cap.out == ""
    assert cap.err.startswith("momex: error: --intervals 1: intervals = 1: each interval")
    assert not out.exists()


@pytest.fixture(scope="module")
def small_solution():
    dev = np.zeros((2, 6))
    dev[0, 0] = 1.0
    p = ReconfigurationProblem(START, TARGET, P, intervals=20, initial_deviation=dev,
                               min_distance=5.0)
    sol = solve_reconfiguration(p)
    assert sol.success
    return sol


def test_replay_refuses_an_unknown_keyword(small_solution):
    with pytest.raises(InputError) as e:
        replay(small_solution, foo=1)
    assert e.value.field == "foo" and "not an argument of replay or simulate()" in str(e.value)


def test_replay_refuses_a_solution_without_its_problem(small_solution):
    for bad, name in ((None, "NoneType"), ("pair.toml", "str")):
        with pytest.raises(InputError) as e:
            replay(dataclasses.replace(small_solution, problem=bad))
        assert e.value.field == "solution.problem"
        assert str(e.value).startswith(f"solution.problem is a {name}: replay needs the "
                                       f"ReconfigurationProblem the solution solves")


@pytest.mark.parametrize("end", ["rel 1e-8", "abs 1e-8", "abs 0.5", "short", "empty", "mid"])
def test_replay_refuses_times_that_do_not_span_the_problem(small_solution, end):
    # every node must be the problem's grid value to 1e-12 of the duration (no other
    # slack): 1e-8 relative, 10 ns (above 1e-12 of a duration below 1e4 s) or half a
    # second off are another problem or an edit; so is one node less, or a moved node
    p = small_solution.problem
    t = small_solution.t.copy()
    if end == "short":
        t = t[:-1]
    elif end == "empty":
        t = t[:0]
    elif end == "mid":
        t[7] += 1e-3
    else:
        kind, size = end.split()
        t[-1] = p.duration * (1 + float(size)) if kind == "rel" else p.duration + float(size)
    with pytest.raises(InputError) as e:
        replay(dataclasses.replace(small_solution, t=t))
    assert e.value.field == "solution.t"
    if end in ("short", "empty"):
        assert str(e.value) == (f"solution.t has {t.size} nodes: solution.problem has "
                                f"{p.intervals} intervals ({p.intervals + 1} nodes); the "
                                f"solution belongs to another problem or was edited")
    else:
        k = 7 if end == "mid" else p.intervals
        grid = np.linspace(0.0, p.duration, p.intervals + 1)
        assert str(e.value) == (
            f"solution.t[{k}] = {float(t[k])!r} s: not solution.problem's node grid "
            f"({p.intervals} intervals of {p.dt:.6g} s, node {k} at {float(grid[k])!r} s, to "
            f"1e-12 of the duration); the solution belongs to another problem or was edited")


def _own_check(p, sol):
    """The returned point against the rules, with a right-hand side written here:
    Clohessy-Wiltshire plus the exchange force along the current line of the pair."""
    from scipy.integrate import solve_ivp
    n, m = p.n, np.asarray(p.start.masses, float)

    def f(t, y, a):
        r, v = y.reshape(2, 6)[:, :3], y.reshape(2, 6)[:, 3:]
        d = r[0] - r[1]
        e = d / np.linalg.norm(d)
        acc = np.stack([a * e / m[0], -a * e / m[1]])
        acc[:, 0] += 3 * n * n * r[:, 0] + 2 * n * v[:, 1]
        acc[:, 1] += -2 * n * v[:, 0]
        acc[:, 2] += -n * n * r[:, 2]
        return np.concatenate([v, acc], axis=1).ravel()

    worst, dmin = 0.0, np.inf
    for k in range(p.intervals):
        r = solve_ivp(f, (0, p.dt), sol.hill[k].ravel(), args=(sol.alpha[k, 0],),
                      method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True)
        worst = max(worst, float(np.abs(r.y[:, -1] - sol.hill[k + 1].ravel())[:6].max()))
        pts = r.sol(np.linspace(0, p.dt, 200)).T.reshape(-1, 2, 6)
        dmin = min(dmin, float(np.linalg.norm(pts[:, 0, :3] - pts[:, 1, :3], axis=1).min()))
    return worst, dmin


def test_a_feasible_zero_propellant_point_is_optimal_by_the_lower_bound():
    # min_distance 0.1 m below the start spacing: the SCP's 1.5x curvature margin between
    # nodes cannot be met at 20 intervals, and it ended "locally infeasible"
    p = ReconfigurationProblem(START, TARGET, 0.5 * P, intervals=20, min_distance=109.9,
                               thrust_max=1e-3)
    sol = solve_reconfiguration(p)
    assert sol.success and sol.status is SolveStatus.SOLVED
    assert sol.message.startswith("solved: the returned point meets every constraint")
    assert "lower bound of the objective" in sol.message and "locally infeasible" in sol.message
    assert sol.objective == 0.0 and not np.any(sol.thrust)
    assert evidence.within(p, sol.violations) == []
    worst, dmin = _own_check(p, sol)
    assert worst < 1e-6 and dmin >= 109.9
    np.testing.assert_allclose(sol.hill[-1, :, :3], TARGET.positions, atol=1e-6)
    assert np.all(sol.alpha >= 0) and sol.alpha[-1, 0] == pytest.approx(TARGET.alpha[0])


def test_an_unconverged_run_at_a_feasible_costly_point_stays_unsolved(small_solution):
    p = small_solution.problem
    # one subproblem from the straight guess: not converged; the point is infeasible there
    sol = solve_reconfiguration(p, warm_start="straight", solver_options={"max_iter": 1})
    assert not sol.success and sol.status is not SolveStatus.SOLVED
    # from the optimum itself, with no room for the certificate: feasible, costly, and
    # not certified, which the message now says
    again = solve_reconfiguration(p, warm_start=small_solution, solver_options={"max_iter": 1})
    assert not again.success and again.objective > 0
    assert evidence.within(p, again.violations) == []
    assert ("; the returned point itself meets every constraint within tolerance "
            "(recomputed evidence), but it is not certified optimal; last iterate: "
            in again.message)


# ---------------------------------------------------------------- second pass (same day)
@pytest.mark.parametrize("isp", [1e308, 1.5e308])
def test_an_isp_whose_weights_underflow_is_refused(isp):
    # g0 isp overflows, so m_i / (g0 isp) is 0: weights 0 made the SCP's costs NaN
    with pytest.raises(InputError) as e:
        ReconfigurationProblem(START, TARGET, 0.25 * P, intervals=20, isp=isp)
    assert e.value.field == "isp" and "underflow to 0" in str(e.value)
    # also with objective="delta_v": the isp still converts the reported propellant
    with pytest.raises(InputError, match="overflow"):
        ReconfigurationProblem(START, TARGET, 0.25 * P, intervals=20, isp=1e-320,
                               objective="delta_v")


def test_no_infeasibility_proof_for_a_rounding_sized_centre_of_mass_move():
    # the two chains' centres of mass differ by ~1e-15 m (their construction): the
    # exchange forces alone solve this, so no thrust_max, however small, is short
    for tmax in (1e-300, 1e-25):
        p = ReconfigurationProblem(START, TARGET, 0.5 * P, intervals=10, thrust_max=tmax)
        assert feasibility.infeasibility(p) is None
        sol = solve_reconfiguration(p)
        assert sol.status is not SolveStatus.INFEASIBLE
        assert sol.success and sol.objective == 0.0


def test_the_needed_bound_is_right_for_a_huge_thrust_max():
    ref = ReconfigurationProblem(START, TARGET, 0.25 * P, intervals=20, thrust_max=1e-5,
                                 initial_deviation=DEV)
    needed = feasibility.com_thrust_needed(ref)["needed"]
    big = feasibility.com_thrust_needed(dataclasses.replace(ref, thrust_max=1e300))
    assert big["status"].ok and big["needed"] == pytest.approx(needed, rel=1e-6)


def test_zero_thrust_is_not_optimal_if_the_defects_add_up_to_a_miss():
    """A warm start whose per-interval defects are each inside the evidence's tolerance
    (0.8 of it) but add up over 30 intervals to a terminal miss of 24 tolerances: with
    the SCP stopped at once, zero thrust must not be called optimal (the centre of mass
    has to move 4.8 mm, which only thrust can do)."""
    from momex_opt.ocp.models import Scaling
    K = 30
    base = ReconfigurationProblem(START, TARGET, P, intervals=K)
    sol0 = solve_reconfiguration(base)
    assert sol0.success and sol0.objective < 1e-12       # no thrust to speak of
    D = 0.8 * K * 1e-6 * Scaling.of(base).ell
    dev = np.zeros((2, 6))
    dev[:, 1] = D
    p = ReconfigurationProblem(START, TARGET, P, intervals=K, initial_deviation=dev)
    hill = sol0.hill.copy()
    hill[:, :, 1] += (1 - np.arange(K + 1) / K)[:, None] * D
    ws = dataclasses.replace(sol0, hill=hill, thrust=np.zeros_like(sol0.thrust), problem=p)
    assert evidence.within(p, evidence.evaluate(p, ws.hill, ws.alpha, ws.thrust)
                           ["violations"]) == []
    sol = solve_reconfiguration(p, warm_start=ws, solver_options={
        "max_iter": 1, "penalty": 1e-3, "penalty_max": 1e-3, "trust_radius": 1e-9,
        "trust_min": 1e-12})
    assert not sol.success and sol.status is not SolveStatus.SOLVED
    assert sol.objective == 0.0 and "spends no propellant" not in sol.message
    assert "meets every constraint" not in sol.message


@pytest.mark.parametrize("field, value", [
    ("alpha", "list"), ("thrust", "list"), ("alpha", "object"), ("alpha", "complex"),
    ("hill", "str"),
])
def test_warm_start_arrays_must_be_real_numpy_arrays(small_solution, field, value):
    good = getattr(small_solution, field)
    bad = {"list": good.tolist(), "object": good.astype(object),
           "complex": good.astype(complex), "str": good.astype(str)}[value]
    ws = dataclasses.replace(small_solution, **{field: bad})
    with pytest.raises(InputError) as e:
        solve_reconfiguration(small_solution.problem, warm_start=ws)
    assert e.value.field == "warm_start"
    what = "list" if value == "list" else f"ndarray of {bad.dtype}"
    assert str(e.value) == (f"warm_start.{field} is a {what}: must be a real numpy array "
                            f"(a ReconfigurationSolution's)")


def test_replay_refuses_a_solution_carrying_another_problem(small_solution):
    other = dataclasses.replace(small_solution.problem, duration=0.5 * P)
    with pytest.raises(InputError) as e:
        replay(dataclasses.replace(small_solution, problem=other))
    assert e.value.field == "solution.t" and "another problem" in str(e.value)
    other = dataclasses.replace(small_solution.problem, intervals=21)
    with pytest.raises(InputError, match="another problem"):
        replay(dataclasses.replace(small_solution, problem=other))
