"""The reconfiguration optimizer: refusals, evidence recomputed independently, optimality.

References used here, none of them the optimizer's own code:
* Eq. (1)-(2) written out below (``_hill_rhs``) and integrated with scipy interval by
  interval from each returned node: the nodes must follow from the controls;
* the equilibrium forces alpha = m1 n^2 z1 with n from Kepler's law (conftest);
* the centre of mass, which internal exchange forces cannot move (an optimum with no
  thrust must keep sum m_i r_i = 0);
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import momex_opt as mx
from momex_opt.exceptions import InputError, SolveFailed
from momex_opt.ocp import ReconfigurationProblem, ReconfigurationSolution, solve_reconfiguration
from momex_opt.ocp.scp import ScpOptions
from momex_opt.status import SolveStatus, from_solver

MU = 3.986004418e14
R = 6800e3
N_KEPLER = math.sqrt(MU / R ** 3)


@pytest.fixture(scope="module")
def pair():
    orb = mx.Orbit(R)
    s = mx.chain_equilibrium_from_positions([1000.0, 100.0], [10.0, -100.0], orb)
    t = mx.chain_equilibrium_from_positions([1000.0, 100.0], [20.0, -200.0], orb)
    return orb, s, t


def _problem(pair, **kw):
    orb, s, t = pair
    kw.setdefault("intervals", 40)
    kw.setdefault("min_distance", 5.0)
    return ReconfigurationProblem(s, t, orb.period, **kw)


def _offset():
    dev = np.zeros((2, 6))
    dev[0, 0] = 1.0
    return dev


@pytest.fixture(scope="module")
def unperturbed(pair):
    return solve_reconfiguration(_problem(pair))


@pytest.fixture(scope="module")
def offset(pair):
    return solve_reconfiguration(_problem(pair, initial_deviation=_offset()))


# ------------------------------------------------------------------ refusals
def test_target_with_other_masses_is_refused(pair):
    orb, s, _ = pair
    other = mx.chain_equilibrium_from_positions([500.0, 50.0], [20.0, -200.0], orb)
    with pytest.raises(InputError, match="differ from start.masses") as e:
        ReconfigurationProblem(s, other, orb.period)
    assert e.value.field == "target.masses"


def test_target_with_other_links_is_refused(pair):
    orb, s, _ = pair
    three = mx.chain_equilibrium_from_positions([1000.0, 100.0, 10.0], [10.0, -50.0, -500.0],
                                                orb)
    with pytest.raises(InputError) as e:
        ReconfigurationProblem(s, three, orb.period)
    assert e.value.field == "target.masses"      # other satellites, so other masses first
    unlinked = mx.Equilibrium(masses=s.masses, positions=[[0, 0, 0], [0, 50.0, 0]],
                              links=np.zeros((0, 2), int), alpha=[], orbit=orb)
    with pytest.raises(InputError, match="differ from start.links") as e:
        ReconfigurationProblem(s, unlinked, orb.period)
    assert e.value.field == "target.links"


@pytest.mark.parametrize("bad", [None, "equilibrium", {"masses": [1, 2]}])
def test_target_that_is_not_an_equilibrium(pair, bad):
    orb, s, _ = pair
    with pytest.raises(InputError, match="must be an Equilibrium") as e:
        ReconfigurationProblem(s, bad, orb.period)
    assert e.value.field == "target"


def test_alpha_max_below_the_target_force(pair):
    orb, s, t = pair
    need = 1000.0 * N_KEPLER ** 2 * 20.0          # Eq. (10): m1 n^2 z1 at the target
    assert t.alpha[0] == pytest.approx(need, rel=1e-9)
    ReconfigurationProblem(s, t, orb.period, alpha_max=need * (1 + 1e-9))   # just enough
    with pytest.raises(InputError, match="is below the") as e:
        ReconfigurationProblem(s, t, orb.period, alpha_max=need * 0.99)
    assert e.value.field == "alpha_max"
    assert f"{need:.6g}" in str(e.value)


@pytest.mark.parametrize("duration", [0.0, -1.0, float("nan"), float("inf"), True, "3600"])
def test_duration_must_be_positive_and_finite(pair, duration):
    orb, s, t = pair
    with pytest.raises(InputError) as e:
        ReconfigurationProblem(s, t, duration)
    assert e.value.field == "duration"


@pytest.mark.parametrize("intervals", [0, -3, 2.5, True, "200", 10 ** 9])
def test_intervals_must_be_a_positive_integer(pair, intervals):
    orb, s, t = pair
    with pytest.raises(InputError) as e:
        ReconfigurationProblem(s, t, orb.period, intervals=intervals)
    assert e.value.field == "intervals"


def test_min_distance_larger_than_the_spacing(pair):
    orb, s, t = pair
    ReconfigurationProblem(s, t, orb.period, min_distance=109.9)       # start spacing 110 m
    with pytest.raises(InputError, match="at the start") as e:
        ReconfigurationProblem(s, t, orb.period, min_distance=110.1)
    assert e.value.field == "min_distance"
    far = mx.chain_equilibrium_from_positions([1000.0, 100.0], [5.0, -50.0], orb)
    with pytest.raises(InputError, match="at the target") as e:
        ReconfigurationProblem(s, far, orb.period, min_distance=60.0)
    assert e.value.field == "min_distance"


@pytest.mark.parametrize("field,value", [("thrust_norm", "l1"), ("objective", "fuel"),
                                         ("dynamics", "j2"), ("thrust_max", 0.0),
                                         ("isp", -1.0), ("beam_clearance", 0.0),
                                         ("alpha_rate_max", [1.0, 2.0])])
def test_other_fields_are_checked(pair, field, value):
    orb, s, t = pair
    with pytest.raises(InputError) as e:
        ReconfigurationProblem(s, t, orb.period, **{field: value})
    assert e.value.field == field


def test_initial_deviation_shape(pair):
    orb, s, t = pair
    with pytest.raises(InputError) as e:
        ReconfigurationProblem(s, t, orb.period, initial_deviation=np.zeros((2, 3)))
    assert e.value.field == "initial_deviation"


def test_solver_arguments_are_checked(pair):
    p = _problem(pair)
    with pytest.raises(InputError, match="unknown key") as e:
        solve_reconfiguration(p, solver_options={"maxiter": 3})
    assert e.value.field == "solver_options"
    with pytest.raises(InputError) as e:
        solve_reconfiguration(p, method="ipopt")
    assert e.value.field == "method"
    with pytest.raises(InputError) as e:
        solve_reconfiguration(p, warm_start="eq39")
    assert e.value.field == "warm_start"
    with pytest.raises(InputError) as e:
        solve_reconfiguration("problem")
    assert e.value.field == "problem"


# ------------------------------------------------------------------ evidence
def _hill_rhs(n, masses, links):
    """Eq. (1)-(2) written out: gravity gradient, Coriolis, beams along the actual line."""
    def f(t, y, alpha, thrust):
        h = y.reshape(-1, 6)
        a = thrust.copy()
        for l, (i, j) in enumerate(links):
            r = h[i, :3] - h[j, :3]
            u = alpha[l] * r / np.sqrt(r @ r)
            a[i] += u / masses[i]
            a[j] -= u / masses[j]
        out = np.zeros_like(h)
        out[:, :3] = h[:, 3:]
        out[:, 3] = 3 * n * n * h[:, 0] + 2 * n * h[:, 4] + a[:, 0]
        out[:, 4] = -2 * n * h[:, 3] + a[:, 1]
        out[:, 5] = -n * n * h[:, 2] + a[:, 2]
        return out.ravel()
    return f


def _replay_nodes(sol):
    p = sol.problem
    f = _hill_rhs(N_KEPLER, p.start.masses, p.start.links)
    worst = 0.0
    for k in range(p.intervals):
        r = solve_ivp(f, (0, p.dt), sol.hill[k].ravel(), method="DOP853", rtol=1e-12,
                      atol=1e-12, args=(sol.alpha[k], sol.thrust[k]))
        worst = max(worst, float(np.abs(r.y[:, -1].reshape(-1, 6)[:, :3]
                                        - sol.hill[k + 1, :, :3]).max()))
    return worst


@pytest.mark.parametrize("case", ["unperturbed", "offset"])
def test_nodes_follow_from_the_controls(case, request):
    sol = request.getfixturevalue(case)
    assert sol.success, sol.message
    assert sol.status is SolveStatus.SOLVED
    # independent integration of Eq. (1)-(2) from each node with the returned controls
    assert _replay_nodes(sol) < 1e-6 * 200.0
    # boundary conditions: start at rest (+ deviation), end at rest at the target
    p = sol.problem
    assert np.allclose(sol.hill[0, :, :3], p.start.positions + p.initial_deviation[:, :3],
                       atol=1e-6)
    assert np.allclose(sol.hill[-1, :, :3], p.target.positions, atol=1e-6)
    assert np.abs(sol.hill[-1, :, 3:]).max() < 1e-9
    # exchange forces only push; the last interval holds the target's forces
    assert sol.alpha.min() >= 0.0
    assert sol.alpha[-1, 0] == pytest.approx(1000.0 * N_KEPLER ** 2 * 20.0, rel=1e-9)
    # every recomputed violation within its stated tolerance
    assert all(v <= sol.tolerances[k] for k, v in sol.violations.items())
    # the distance constraint holds between nodes too (evidence samples 16 per interval)
    assert sol.extra["min_pair_distance_m"] >= 5.0 - sol.tolerances["min_distance_m"]


def test_unperturbed_optimum_spends_no_propellant(unperturbed):
    """The separation is moved by the exchange force alone; the centre of mass is fixed."""
    sol = unperturbed
    assert sol.objective < 1e-6             # kg m/s: nothing (of ~3 kg m/s with an offset)
    assert np.abs(sol.thrust).max() < 1e-9
    com = (sol.problem.start.masses[None, :, None] * sol.hill[:, :, :3]).sum(axis=1)
    assert np.abs(com).max() < 1e-6 * 1100.0
    # and the exchange force did vary (it is not the start or target value throughout)
    assert sol.alpha[:-1].max() > 1.5 * sol.problem.target.alpha[0]


def test_offset_optimum_objective_recomputed(offset):
    sol = offset
    p = sol.problem
    dv = np.abs(sol.thrust).sum(axis=2).sum(axis=0) * p.dt
    assert sol.delta_v == pytest.approx(dv, rel=1e-12)
    assert sol.objective == pytest.approx(float((p.start.masses * dv).sum()), rel=1e-12)
    assert sol.propellant == pytest.approx(sol.objective, rel=1e-12)


def test_offset_optimum_is_locally_optimal(offset):
    """KKT residuals of the last subproblem, and no decrease left within its radius."""
    k = offset.kkt
    assert k["stationarity"] <= 1e-6 * k["scale"]
    assert k["primal"] <= 1e-8
    # the documented criterion (ScpOptions.tol, nondimensional objective J of the
    # history): the linearized problem within the certificate radius offers no
    # decrease above tol (1 + |J|)
    J = offset.history[-1]["objective"]
    assert 0.0 < J < 1.0                     # nondimensional, not the SI objective
    assert k["certificate_gain"] <= ScpOptions().tol * (1 + J)
    assert offset.history and offset.history[-1]["accepted"]


def test_a_thrust_bound_too_small_is_not_reported_solved(pair):
    p = _problem(pair, initial_deviation=_offset(), thrust_max=1e-9, intervals=20)
    sol = solve_reconfiguration(p, solver_options={"max_iter": 40})
    assert not sol.success
    assert sol.status is not SolveStatus.SOLVED
    assert "thrust_max" in sol.message
    with pytest.raises(SolveFailed) as e:
        solve_reconfiguration(p, solver_options={"max_iter": 40}, check=True)
    assert isinstance(e.value.result, ReconfigurationSolution)
    assert not e.value.result.success


def test_solution_prints_short(unperturbed):
    text = str(unperturbed)
    assert "solved" in text and "kg m/s" in text
    assert len(repr(unperturbed)) < 200
    s = unperturbed.summary()
    assert s["status"] == "solved" and s["objective_unit"] == "kg m/s"


# ------------------------------------------------------------------ status vocabulary
@pytest.mark.parametrize("solver,raw,expected", [
    ("ipopt", "Solve_Succeeded", SolveStatus.SOLVED),
    ("ipopt", "Solved_To_Acceptable_Level", SolveStatus.SOLVED_INACCURATE),
    ("ipopt", "Maximum_Iterations_Exceeded", SolveStatus.MAX_ITER),
    ("ipopt", "Infeasible_Problem_Detected", SolveStatus.INFEASIBLE),
    ("osqp", "solved", SolveStatus.SOLVED),
    ("osqp", "solved inaccurate", SolveStatus.SOLVED_INACCURATE),
    ("osqp", "maximum iterations reached", SolveStatus.MAX_ITER),
    ("osqp", "primal infeasible", SolveStatus.INFEASIBLE),
    ("cvxpy", "optimal", SolveStatus.SOLVED),
    ("cvxpy", "optimal_inaccurate", SolveStatus.SOLVED_INACCURATE),
    ("cvxpy", "infeasible", SolveStatus.INFEASIBLE),
    ("cvxpy", "unbounded", SolveStatus.UNBOUNDED),
    ("linprog", 0, SolveStatus.SOLVED), ("linprog", 1, SolveStatus.MAX_ITER),
    ("linprog", 2, SolveStatus.INFEASIBLE), ("linprog", 4, SolveStatus.NUMERICAL_ERROR),
    ("highs", "HighsModelStatus.kOptimal", SolveStatus.SOLVED),
    ("highs", "kInfeasible", SolveStatus.INFEASIBLE),
    ("clarabel", "Solved", SolveStatus.SOLVED),
    ("clarabel", "AlmostSolved", SolveStatus.SOLVED_INACCURATE),
    ("clarabel", "MaxIterations", SolveStatus.MAX_ITER),
])
def test_status_vocabulary(solver, raw, expected):
    st = from_solver(solver, raw)
    assert st is expected
    assert st.ok == (expected is SolveStatus.SOLVED)


@pytest.mark.parametrize("solver", ["ipopt", "osqp", "cvxpy", "linprog", "highs", "clarabel"])
def test_unknown_status_is_never_a_solution(solver):
    st = from_solver(solver, "Something_New")
    assert st is SolveStatus.UNKNOWN and not st.ok


@pytest.mark.parametrize("opts", [{"max_iter": 0}, {"max_iter": 2.5}, {"max_iter": True},
                                  {"tol": -1.0}, {"feas_tol": float("nan")},
                                  {"penalty": "100"}, {"trust_radius": 0.0},
                                  {"substeps": 0}, {"subsolver": "gurobi"}])
def test_solver_options_values_are_checked(pair, opts):
    with pytest.raises(InputError) as e:
        solve_reconfiguration(_problem(pair), solver_options=opts)
    assert e.value.field == "solver_options"
    assert repr(list(opts.values())[0]) in str(e.value)


def test_reproduce_reconfiguration_cases(tmp_path):
    """The cases ``momex reproduce`` solves: all solved, figures written, the paper's
    Eq. (39) + PD spends more than the optimum (recomputed from its own runs)."""
    from pathlib import Path

    from momex_opt.reproduce import RECONFIGURATION_CASES, reconfiguration_cases
    rdir = Path(__file__).resolve().parents[1] / "problems" / "reconfiguration"
    out = reconfiguration_cases(tmp_path, rdir, quick=True)
    # a quick run solves every case but those marked False for it (the ~1 min Fig. 2
    # reshaping), and says so in "skipped"
    quick_cases = {n for n, (_, q) in RECONFIGURATION_CASES.items() if q is not False}
    assert quick_cases and quick_cases != set(RECONFIGURATION_CASES)
    assert out["quick"] and set(out["cases"]) == quick_cases
    assert any("reconf_fig2_pairs" in text for text in out["skipped"])
    for name, case in out["cases"].items():
        assert case["success"], (name, case["message"])
        assert (tmp_path / f"{name}.png").stat().st_size > 0
    assert out["cases"]["reconf_eq45_pair"]["objective"] < 1e-6          # alpha alone
    cmp = out["eq39_pd_comparison"]
    assert cmp["optimum_kg_m_s"] == out["cases"]["reconf_eq45_pair_offset"]["objective"]
    for row in cmp["pd"].values():
        assert row["ratio_to_optimum"] == pytest.approx(
            row["propellant_kg_m_s"] / cmp["optimum_kg_m_s"], rel=1e-12)
        assert row["ratio_to_optimum"] > 1.0


# ------------------------------------------------------------------ red-team findings
def test_evidence_of_non_finite_controls_is_infinite_not_a_hang(unperturbed):
    from momex_opt.ocp import evidence
    sol = unperturbed
    alpha = sol.alpha.copy()
    alpha[3, 0] = np.nan
    ev = evidence.evaluate(sol.problem, sol.hill, alpha, sol.thrust)
    assert ev["nonfinite"] == "alpha"
    assert evidence.within(sol.problem, ev["violations"])     # every check fails
    viol = dict(sol.violations, terminal_position_m=float("nan"))
    assert evidence.within(sol.problem, viol) == ["terminal_position_m"]   # NaN fails


def test_collapsed_link_is_a_violation_not_a_hang(pair):
    """Linked satellites on top of each other at a node: the beam has no direction."""
    from momex_opt.ocp import evidence
    p = _problem(pair, min_distance=None, intervals=4)
    hill = np.zeros((5, 2, 6))
    hill[:, :, :3] = p.start.positions
    hill[2, 1, :3] = hill[2, 0, :3]                              # node 2: zero-length beam
    alpha = np.tile(p.target.alpha, (4, 1))
    ev = evidence.evaluate(p, hill, alpha, np.zeros((4, 2, 3)))
    assert ev["violations"]["link_length_m"] > 0
    assert evidence.within(p, ev["violations"])


def test_distance_between_samples_is_bounded_not_sampled(pair):
    """A straight pass at 2 m/s whose closest approach falls between two samples."""
    from momex_opt.ocp.evidence import _pair_lower
    h = 1.0
    t = np.arange(0.0, 4.0 + h, h)                 # samples at 0..4 s, pass at t = 2.5 s
    pos = np.zeros((t.size, 2, 3))
    pos[:, 1, 1] = 2.0 * (t - 2.5)                 # y through the other satellite's x = 0.9
    pos[:, 1, 0] = 0.9
    true_min = 0.9
    sampled = np.linalg.norm(pos[:, 1] - pos[:, 0], axis=1).min()
    assert sampled > 1.3 * true_min                # sampling alone misses the pass
    lower = _pair_lower(pos, (np.array([0]), np.array([1])), 0.0, h)
    assert lower == pytest.approx(true_min, abs=1e-12)    # the chord finds it exactly
    assert _pair_lower(pos, (np.array([0]), np.array([1])), 1e-3, h) < true_min


def test_satellites_on_top_of_each_other_at_the_start(pair):
    orb, s, t = pair
    dev = np.zeros((2, 6))
    dev[0, 2] = -110.0
    with pytest.raises(InputError, match="on top of each other") as e:
        ReconfigurationProblem(s, t, orb.period, initial_deviation=dev)
    assert e.value.field == "initial_deviation"


@pytest.mark.parametrize("duration,intervals,field", [(5e-324, 200, "duration"),
                                                      (60 * 5553.0, 200, "duration"),
                                                      (2 * 5553.0, 1, "intervals")])
def test_durations_the_transcription_cannot_hold(pair, duration, intervals, field):
    orb, s, t = pair
    with pytest.raises(InputError) as e:
        p = ReconfigurationProblem(s, t, duration, intervals=intervals)
        solve_reconfiguration(p)
    assert e.value.field == field


def test_tolerance_of_a_tiny_bound_is_relative_to_it(pair):
    from momex_opt.ocp.evidence import tolerances
    p = _problem(pair, thrust_max=1e-12)
    assert tolerances(p)["thrust_max_m_s2"] <= 1e-6 * 1e-12


@pytest.mark.parametrize("bad", ["abc", 5, [("max_iter", 3)]])
def test_solver_options_must_be_a_mapping(pair, bad):
    with pytest.raises(InputError) as e:
        solve_reconfiguration(_problem(pair), solver_options=bad)
    assert e.value.field == "solver_options"


def test_progress_must_be_callable(pair):
    with pytest.raises(InputError) as e:
        solve_reconfiguration(_problem(pair), progress=5)
    assert e.value.field == "progress"


def test_an_iteration_limit_is_a_status_never_a_solution(pair):
    """max_iter = 1: the SCP stops before it can converge; nothing is reported solved."""
    sol = solve_reconfiguration(_problem(pair, initial_deviation=_offset(), intervals=20),
                                solver_options={"max_iter": 1})
    assert not sol.success
    assert sol.status is SolveStatus.MAX_ITER
    assert "max_iter" in sol.message
    with pytest.raises(SolveFailed):
        solve_reconfiguration(_problem(pair, initial_deviation=_offset(), intervals=20),
                              solver_options={"max_iter": 1}, check=True)
