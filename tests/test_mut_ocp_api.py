"""``momex_opt.ocp.api`` rule by rule (issue 13, eighth mutation pass).

Each test pins one rule of ``solve_reconfiguration`` and its helpers against an
independent reference: the documented smooth-step start (its closed form, and a finite
difference of it for the velocities), the SI/nondimensional units of ``Scaling``, the
exact thresholds of ``_binding`` on both sides, the recomputed evidence and
tolerances for the downgrade to ``SOLVED_INACCURATE``, and the feasibility proof of
:mod:`momex_opt.ocp.feasibility` for an infeasible ``thrust_max``. The problems are
small (10 intervals, half an orbit) so that a mutant costs about a second.
"""

import dataclasses
import json

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.exceptions import InputError, SolveFailed
from momex_opt.ocp import ReconfigurationProblem, ReconfigurationSolution, solve_reconfiguration
from momex_opt.ocp import api, evidence, feasibility
from momex_opt.ocp.models import Scaling
from momex_opt.ocp.scp import ScpOptions, ScpResult, _Transcription
from momex_opt.status import SolveStatus

ORB = mx.Orbit(6800e3)
K = 10


def _pair(**kw):
    a = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORB)
    b = mx.chain_equilibrium([1000.0, 100.0], [220.0], ORB)
    dev = np.zeros((2, 6))
    dev[0, 0] = 1.0
    dev[1, 4] = 2e-4          # a velocity deviation: X[0] must keep it
    kw.setdefault("initial_deviation", dev)
    kw.setdefault("min_distance", 5.0)
    return ReconfigurationProblem(a, b, 0.5 * ORB.period, intervals=kw.pop("intervals", K), **kw)


@pytest.fixture(scope="module")
def problem():
    return _pair()


@pytest.fixture(scope="module")
def solved(problem):
    return solve_reconfiguration(problem)


# ------------------------------------------------------------------ straight_guess
def _smoothstep(tau):
    return 3 * tau ** 2 - 2 * tau ** 3


def test_straight_guess_is_the_documented_smooth_step(problem):
    sc = Scaling.of(problem)
    X, U = api.straight_guess(problem, sc)
    N, L = problem.nsats, problem.nlinks
    assert X.shape == (K + 1, 6 * N) and U.shape == (K, L + 3 * N)
    hill = sc.state_si(X.reshape(K + 1, N, 6))
    x0, xf = problem.initial_state(), problem.final_state()
    # the end nodes are the required states exactly (the deviation's velocity included)
    np.testing.assert_array_equal(X.reshape(K + 1, N, 6)[0], sc.state(x0))
    np.testing.assert_array_equal(X.reshape(K + 1, N, 6)[-1], sc.state(xf))
    tau = np.arange(K + 1) / K
    T = problem.duration
    for k in range(1, K):
        pos = x0[:, :3] + _smoothstep(tau[k]) * (xf[:, :3] - x0[:, :3])
        np.testing.assert_allclose(hill[k, :, :3], pos, rtol=1e-12, atol=1e-12)
        # velocity: the time derivative of that curve, by a central difference (m/s)
        h = 1e-6
        dpos = (_smoothstep(tau[k] + h) - _smoothstep(tau[k] - h)) / (2 * h * T)
        np.testing.assert_allclose(hill[k, :, 3:], dpos * (xf[:, :3] - x0[:, :3]),
                                   rtol=1e-6, atol=1e-15)
    # alpha ramps linearly from the start's to the target's, thrust is zero
    alpha = U[:, :L] * sc.force
    np.testing.assert_allclose(alpha[0], problem.start.alpha, rtol=1e-13)
    np.testing.assert_allclose(alpha[-1], problem.target.alpha, rtol=1e-13)
    np.testing.assert_allclose(np.diff(alpha, axis=0),
                               np.full((K - 1, L), (problem.target.alpha - problem.start.alpha)
                                       / (K - 1)), rtol=1e-9)
    np.testing.assert_array_equal(U[:, L:], 0.0)


def test_straight_guess_clips_alpha_at_alpha_max():
    # from the 220 m pair (alpha 0.0254 N) to the 110 m one (0.0127 N), with alpha_max
    # between the two: the ramp starts above alpha_max and is clipped there
    a = mx.chain_equilibrium([1000.0, 100.0], [220.0], ORB)
    b = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORB)
    amax = 0.75 * float(a.alpha[0])
    p = ReconfigurationProblem(a, b, 0.5 * ORB.period, intervals=K, alpha_max=amax)
    sc = Scaling.of(p)
    _, U = api.straight_guess(p, sc)
    alpha = U[:, 0] * sc.force
    ramp = a.alpha[0] + np.linspace(0, 1, K) * (b.alpha[0] - a.alpha[0])
    np.testing.assert_allclose(alpha, np.minimum(ramp, amax), rtol=1e-12)
    assert (ramp > amax).sum() >= 2 and (ramp < amax).sum() >= 2
    # without alpha_max the same ramp is returned unclipped
    p0 = ReconfigurationProblem(a, b, 0.5 * ORB.period, intervals=K)
    _, U0 = api.straight_guess(p0, Scaling.of(p0))
    np.testing.assert_allclose(U0[:, 0] * Scaling.of(p0).force, ramp, rtol=1e-12)


# ------------------------------------------------------------------ units
def test_to_si_units_and_clipping(problem):
    sc = Scaling.of(problem)
    N, L = problem.nsats, problem.nlinks
    rng = np.random.default_rng(3)
    X = rng.normal(size=(K + 1, 6 * N))
    U = rng.normal(size=(K, L + 3 * N))
    hill, alpha, thrust = api._to_si(problem, sc, X, U)
    np.testing.assert_allclose(hill[..., :3], X.reshape(K + 1, N, 6)[..., :3] * sc.ell)
    np.testing.assert_allclose(hill[..., 3:], X.reshape(K + 1, N, 6)[..., 3:] * sc.ell * sc.n)
    np.testing.assert_allclose(alpha, np.maximum(U[:, :L], 0) * sc.m_ref * sc.ell * sc.n ** 2)
    assert (alpha >= 0).all() and (U[:, :L] < 0).any()
    np.testing.assert_allclose(thrust, U[:, L:].reshape(K, N, 3) * sc.ell * sc.n ** 2)


def test_from_solution_inverts_to_si(problem, solved):
    sc = Scaling.of(problem)
    X, U = api._from_solution(solved, problem, sc)
    assert X.shape == (K + 1, 6 * problem.nsats)         # the SCP's layout (K+1, nx), (K, nu)
    assert U.shape == (K, problem.nlinks + 3 * problem.nsats)
    hill, alpha, thrust = api._to_si(problem, sc, X, U)
    np.testing.assert_allclose(hill, solved.hill, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(alpha, solved.alpha, rtol=1e-14, atol=0)
    np.testing.assert_allclose(thrust, solved.thrust, rtol=1e-14, atol=1e-20)


def test_warm_start_of_another_shape_is_refused(solved):
    for other in (_pair(intervals=K + 2),):
        with pytest.raises(InputError) as e:
            solve_reconfiguration(other, warm_start=solved)
        assert e.value.field == "warm_start"
        assert (f"warm_start.hill has shape {(K + 1, 2, 6)}: expected {(K + 3, 2, 6)} "
                f"({K + 2} intervals, 2 satellites, 1 links, as the problem)") == str(e.value)
    # the same intervals and satellites, but another number of links (redteam 2026-12-17:
    # this reached CasADi as a shape error), or an alpha of another rank
    bad = dataclasses.replace(solved, alpha=np.zeros((K, 2)))
    with pytest.raises(InputError) as e:
        solve_reconfiguration(solved.problem, warm_start=bad)
    assert e.value.field == "warm_start"
    assert str(e.value).startswith(f"warm_start.alpha has shape {(K, 2)}: expected {(K, 1)} ")
    bad = dataclasses.replace(solved, alpha=solved.alpha.ravel())
    with pytest.raises(InputError, match=r"warm_start.alpha has shape \(%d,\)" % K):
        solve_reconfiguration(solved.problem, warm_start=bad)
    bad = dataclasses.replace(solved, thrust=solved.thrust[:, :, :2])
    with pytest.raises(InputError, match=r"warm_start.thrust has shape \(%d, 2, 2\): "
                       r"expected \(%d, 2, 3\)" % (K, K)):
        solve_reconfiguration(solved.problem, warm_start=bad)
    bad = dataclasses.replace(solved, hill=np.where(np.arange(6) == 0, np.nan, solved.hill))
    with pytest.raises(InputError) as e:
        solve_reconfiguration(solved.problem, warm_start=bad)
    assert e.value.field == "warm_start"
    assert str(e.value) == "warm_start has non-finite states or controls"
    bad = dataclasses.replace(solved, thrust=np.where(np.arange(3) == 2, np.inf, solved.thrust))
    with pytest.raises(InputError, match="non-finite"):
        solve_reconfiguration(solved.problem, warm_start=bad)


@pytest.mark.parametrize("kw, field, text", [
    ({"problem": "pair"}, "problem", "problem is a str: must be a ReconfigurationProblem"),
    ({"method": "ipopt"}, "method", "method = 'ipopt': must be one of ('auto', 'scp')"),
    ({"warm_start": "lp"}, "warm_start", "warm_start = 'lp': must be None, a "
                                          "ReconfigurationSolution or one of"),
    ({"warm_start": 3}, "warm_start", "warm_start = 3"),
    ({"check": 1}, "check", "check = 1: must be True or False"),
    ({"progress": 5}, "progress", "progress = 5: must be callable or None"),
    ({"solver_options": {"max_iter": 0}}, "solver_options", "max_iter"),
])
def test_bad_arguments_name_their_field(problem, kw, field, text):
    kw = dict(kw)
    p = kw.pop("problem", problem)
    with pytest.raises(InputError) as e:
        solve_reconfiguration(p, **kw)
    assert e.value.field == field
    assert text in str(e.value)


# ------------------------------------------------------------------ _binding
def _tr(p):
    return _Transcription(p, Scaling.of(p), ScpOptions())


def _res(tr, U, X=None):
    if X is None:
        X = api.straight_guess(tr.p, Scaling.of(tr.p))[0]
    return ScpResult(X=X, U=U, status=SolveStatus.NOT_CONVERGED, message="m", iterations=1)


def test_binding_alpha_max_threshold_on_both_sides():
    p = _pair(alpha_max=0.05, min_distance=None)
    tr = _tr(p)
    U = np.zeros((K, tr.nu))
    edge = tr.amax[0] * (1 - 1e-3)
    U[3, 0] = edge * (1 + 1e-9)
    assert api._binding(p, tr, _res(tr, U), "m") == "m; binding at the last iterate: alpha_max"
    U[3, 0] = edge * (1 - 1e-9)
    assert api._binding(p, tr, _res(tr, U), "m") == "m"
    U[3, 0] = edge                          # at the threshold: binding (>=)
    assert api._binding(p, tr, _res(tr, U), "m").endswith("alpha_max")
    # no alpha_max, no name, however large alpha is
    p0 = _pair(min_distance=None)
    tr0 = _tr(p0)
    U[3, 0] = 1e6
    assert api._binding(p0, tr0, _res(tr0, U), "m") == "m"


@pytest.mark.parametrize("norm", ["axis", "l2"])
def test_binding_thrust_max_threshold_on_both_sides(norm):
    p = _pair(thrust_max=1e-3, thrust_norm=norm, min_distance=None)
    tr = _tr(p)
    L = p.nlinks
    edge = tr.tmax * (1 - 1e-3)
    for sign in (1.0, -1.0):                 # a negative thrust binds by its magnitude
        U = np.zeros((K, tr.nu))
        if norm == "axis":
            U[K - 1, L + 4] = sign * edge * (1 + 1e-9)
        else:                                # two equal components: only the norm binds
            U[K - 1, L + 3:L + 5] = sign * edge * (1 + 1e-9) / np.sqrt(2)
        assert api._binding(p, tr, _res(tr, U), "m").endswith("binding at the last iterate: "
                                                               "thrust_max")
        U *= (1 - 1e-9) / (1 + 1e-9)
        assert api._binding(p, tr, _res(tr, U), "m") == "m"
    # exactly at the threshold: binding (>=)
    U = np.zeros((K, tr.nu))
    U[2, L + 1] = edge
    assert api._binding(p, tr, _res(tr, U), "m").endswith("thrust_max")
    # below the bound on every axis and every interval, but not in norm together:
    # "axis" looks at each component, "l2" at each satellite's vector on each interval
    U = np.zeros((K, tr.nu))
    U[1, L:L + 3] = 0.7 * edge          # one satellite, one interval: norm 1.21 edge
    U[5, L + 3] = 0.8 * edge            # two intervals of the other satellite: 0.8 each
    U[6, L + 4] = 0.8 * edge
    got = api._binding(p, tr, _res(tr, U), "m")
    assert got == ("m" if norm == "axis" else "m; binding at the last iterate: thrust_max")
    U[1, L:L + 3] = 0.5 * edge          # norm 0.87 edge: nothing binds in either norm,
    assert api._binding(p, tr, _res(tr, U), "m") == "m"   # though the sum over all does


def test_binding_alpha_rate_threshold_on_both_sides():
    p = _pair(alpha_rate_max=1e-4, min_distance=None)
    tr = _tr(p)
    edge = tr.rate * (1 - 1e-3)
    U = np.zeros((K, tr.nu))
    U[6:, 0] = edge * (1 + 1e-9)                # one step up between intervals 5 and 6
    assert api._binding(p, tr, _res(tr, U), "m") == \
        "m; binding at the last iterate: alpha_rate_max"
    U[6:, 0] = -edge * (1 + 1e-9)               # a step down binds as well
    assert "alpha_rate_max" in api._binding(p, tr, _res(tr, U), "m")
    U[6:, 0] = edge * (1 - 1e-9)
    assert api._binding(p, tr, _res(tr, U), "m") == "m"
    U[6:, 0] = edge                              # at the threshold: binding (>=)
    assert "alpha_rate_max" in api._binding(p, tr, _res(tr, U), "m")
    # two intervals: one rate between them, checked as well
    a = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORB)
    b = mx.chain_equilibrium([1000.0, 100.0], [220.0], ORB)
    p2 = ReconfigurationProblem(a, b, 1200.0, intervals=2, alpha_rate_max=1e-4)
    tr2 = _tr(p2)
    U2 = np.zeros((2, tr2.nu))
    U2[1, 0] = tr2.rate[0]
    assert api._binding(p2, tr2, _res(tr2, U2), "m") == \
        "m; binding at the last iterate: alpha_rate_max"


def test_binding_names_every_active_bound_in_order():
    p = _pair(alpha_max=0.05, thrust_max=1e-3, alpha_rate_max=1e-4, min_distance=5.0)
    tr = _tr(p)
    L = p.nlinks
    U = np.zeros((K, tr.nu))
    U[5:, 0] = tr.amax[0]
    U[0, L] = tr.tmax
    X = api.straight_guess(p, Scaling.of(p))[0].reshape(K + 1, 2, 6).copy()
    X[4, 1, :3] = X[4, 0, :3] + 0.1 / Scaling.of(p).ell   # 0.17 m apart at node 4
    res = _res(tr, U, X.reshape(K + 1, -1))
    assert tr.path_violations(res.X, U)[0] > 0
    assert api._binding(p, tr, res, "m") == ("m; binding at the last iterate: alpha_max, "
                                             "thrust_max, alpha_rate_max, "
                                             "min_distance/beam_clearance")


def test_binding_beam_clearance_alone():
    a = mx.chain_equilibrium([1000.0] * 3, [10.0] * 2, ORB)
    b = mx.chain_equilibrium([1000.0] * 3, [20.0] * 2, ORB)
    p = ReconfigurationProblem(a, b, 0.5 * ORB.period, intervals=K, beam_clearance=1.0)
    tr = _tr(p)
    X = api.straight_guess(p, Scaling.of(p))[0].reshape(K + 1, 3, 6).copy()
    # satellite 0 on the beam of link (1, 2), halfway between them, at node 4
    X[4, 0, :3] = 0.5 * (X[4, 1, :3] + X[4, 2, :3])
    res = _res(tr, np.zeros((K, tr.nu)), X.reshape(K + 1, -1))
    assert tr.path_violations(res.X, res.U)[0] > 0
    assert api._binding(p, tr, res, "m") == \
        "m; binding at the last iterate: min_distance/beam_clearance"


def test_binding_without_distance_constraints_ignores_the_path():
    p = _pair(min_distance=None)
    tr = _tr(p)
    X = api.straight_guess(p, Scaling.of(p))[0].reshape(K + 1, 2, 6).copy()
    X[4, 1, :3] = X[4, 0, :3] + 0.1 / Scaling.of(p).ell
    assert api._binding(p, tr, _res(tr, np.zeros((K, tr.nu)), X.reshape(K + 1, -1)), "m") == "m"
    pd = _pair(min_distance=5.0)
    trd = _tr(pd)
    assert api._binding(pd, trd, _res(trd, np.zeros((K, trd.nu)), X.reshape(K + 1, -1)),
                        "m") == "m; binding at the last iterate: min_distance/beam_clearance"


# ------------------------------------------------------------------ solve: starts, stages
def test_solution_fields(problem, solved):
    assert solved.success and solved.status is SolveStatus.SOLVED
    assert solved.method == "scp"
    np.testing.assert_array_equal(solved.t, np.linspace(0.0, problem.duration, K + 1))
    ev = evidence.evaluate(problem, solved.hill, solved.alpha, solved.thrust)
    assert solved.objective == ev["objective"] and solved.propellant == ev["propellant"]
    np.testing.assert_array_equal(solved.delta_v, ev["delta_v"])
    assert solved.violations == ev["violations"]
    assert solved.tolerances == evidence.tolerances(problem)
    for k in ("open_loop_terminal_position_m", "min_pair_distance_m", "min_beam_distance_m"):
        assert solved.extra[k] == ev[k], k
    assert solved.extra["substeps"] == _tr(problem).M
    assert solved.extra["penalty"] >= ScpOptions().penalty
    assert solved.problem is problem
    assert 0 < solved.solve_time < 60
    assert solved.iterations >= len(solved.history) > 0
    # every subproblem counts, the frozen stage's included (a certificate and a
    # second-order correction are subproblems of their record)
    assert solved.iterations == sum(1 + ("certificate" in h) + ("second_order" in h)
                                    for h in solved.history)
    assert solved.kkt["stationarity"] < 1e-6 * max(1.0, solved.kkt["scale"])


def test_default_start_is_the_frozen_lp_for_exact_models(problem, solved):
    stages = [h["stage"] for h in solved.history]
    # the frozen-stiffness stage first, then the exact model, nothing interleaved
    assert stages[0] == "frozen" and stages[-1] == "hill"
    assert stages == sorted(stages)
    first = stages.index("hill")
    # the warm start's own options: trust radius 10; the exact stage: the user's (1)
    assert solved.history[0]["trust_radius"] == 10.0
    assert solved.history[first]["trust_radius"] == ScpOptions().trust_radius
    same = solve_reconfiguration(problem, warm_start="frozen")
    assert same.objective == solved.objective
    assert [h["stage"] for h in same.history] == stages
    straight = solve_reconfiguration(problem, warm_start="straight")
    assert straight.success
    assert {h["stage"] for h in straight.history} == {"hill"}
    assert straight.history[0]["trust_radius"] == ScpOptions().trust_radius


def test_exact_stage_starts_from_the_frozen_lp_optimum(problem, solved):
    # the warm start is the frozen-stiffness problem solved from the straight line with
    # the warm start's options (trust radius 10, tolerances WARM_TOL)
    fz = solve_reconfiguration(dataclasses.replace(problem, dynamics="frozen"),
                               warm_start="straight",
                               solver_options=dict(trust_radius=10.0, feas_tol=api.WARM_TOL,
                                                   tol=api.WARM_TOL))
    assert fz.success
    mine = [h for h in solved.history if h["stage"] == "frozen"]
    assert [h["objective"] for h in mine] == pytest.approx([h["objective"] for h in fz.history],
                                                           rel=1e-12)
    # the exact stage's first subproblem is the one at that optimum: the same as a cold
    # start from it, but warm-started from the frozen stage's simplex basis
    cold = solve_reconfiguration(problem, warm_start=fz)
    first = next(h for h in solved.history if h["stage"] == "hill")
    for k in ("objective", "defect_max", "path_max", "predicted"):
        assert first[k] == pytest.approx(cold.history[0][k], rel=1e-9, abs=1e-15), k
    assert first["subproblem_iterations"] < cold.history[0]["subproblem_iterations"]


def test_interior_point_subsolvers_run_both_stages(problem, solved):
    # no simplex basis to hand over from the frozen stage to the exact one
    for sub in ("clarabel", "highs"):
        sol = solve_reconfiguration(problem, solver_options={"subsolver": sub})
        assert sol.success, (sub, sol.message)
        assert [h["stage"] for h in sol.history][0] == "frozen"
        assert sol.objective == pytest.approx(solved.objective, rel=1e-4)


def test_a_failed_frozen_stage_leaves_the_straight_start(problem):
    # two subproblems: the frozen stage stops at MAX_ITER before its certificate
    sol = solve_reconfiguration(problem, solver_options={"max_iter": 2})
    straight = solve_reconfiguration(problem, solver_options={"max_iter": 2},
                                     warm_start="straight")
    frozen = [h for h in sol.history if h["stage"] == "frozen"]
    assert len(frozen) == 2 and "certificate" not in frozen[-1]
    first = next(h for h in sol.history if h["stage"] == "hill")
    assert first["objective"] == straight.history[0]["objective"] == 0.0
    assert first["defect_max"] == straight.history[0]["defect_max"]


def test_frozen_model_starts_straight():
    p = dataclasses.replace(_pair(), dynamics="frozen")
    a = solve_reconfiguration(p)
    b = solve_reconfiguration(p, warm_start="straight")
    assert a.success and a.objective == b.objective and len(a.history) == len(b.history)
    assert {h["stage"] for h in a.history} == {"frozen"}
    # "frozen" on the frozen model is no separate stage: it starts straight as well
    c = solve_reconfiguration(p, warm_start="frozen")
    assert c.objective == a.objective and len(c.history) == len(a.history)


def test_warm_start_from_a_solution_skips_the_frozen_stage(problem, solved):
    again = solve_reconfiguration(problem, warm_start=solved)
    assert again.success
    assert {h["stage"] for h in again.history} == {"hill"}
    assert again.objective == pytest.approx(solved.objective, rel=1e-6)
    assert again.iterations < solved.iterations


def test_progress_sees_every_record_in_order(problem):
    seen = []
    sol = solve_reconfiguration(problem, progress=seen.append)
    assert len(seen) == len(sol.history)
    assert [r["iteration"] for r in seen] == [r["iteration"] for r in sol.history]
    assert all(a is b for a, b in zip(seen, sol.history))


def test_loose_scp_tolerance_is_downgraded_by_the_evidence(problem):
    # (the frozen start named: the default would try the straight guess as well)
    sol = solve_reconfiguration(problem, solver_options={"feas_tol": 1e-2, "tol": 1e-2},
                                warm_start="frozen")
    assert sol.status is SolveStatus.SOLVED_INACCURATE and not sol.success
    bad = evidence.within(problem, sol.violations)
    assert bad
    head, tail = sol.message.split("; but the recomputed evidence exceeds its tolerance for ")
    assert head.startswith("converged")
    tail, advice = tail.split("; last iterate: ")
    assert tail == ", ".join(f"{k} = {sol.violations[k]:.3g} > {sol.tolerances[k]:.3g}"
                             for k in bad)
    assert f"recomputed evidence outside tolerance for {', '.join(bad)}" in advice
    with pytest.raises(SolveFailed) as e:
        solve_reconfiguration(problem, solver_options={"feas_tol": 1e-2, "tol": 1e-2},
                              warm_start="frozen", check=True)
    assert e.value.result.status is SolveStatus.SOLVED_INACCURATE
    assert "reconfiguration not solved: solved_inaccurate: converged" in str(e.value)


def test_failed_run_message_goes_through_binding():
    need = float(_pair().target.alpha[0])
    p = _pair(alpha_max=need * (1 + 5e-4))       # the final interval holds the target's
    sol = solve_reconfiguration(p, solver_options={"max_iter": 1}, warm_start="straight")
    assert sol.status is SolveStatus.MAX_ITER and not sol.success
    # alpha, 0.9995 alpha_max: above the 1 - 1e-3 threshold
    assert "; binding at the last iterate: alpha_max; last iterate: " in sol.message


def test_a_solved_message_names_no_binding_bound():
    need = float(_pair().target.alpha[0])
    sol = solve_reconfiguration(_pair(alpha_max=need * (1 + 5e-4)))
    assert sol.success
    # the last interval holds alpha at 0.9995 alpha_max, but a solution is not a failure
    assert sol.alpha[-1, 0] >= (1 - 1e-3) * need * (1 + 5e-4)
    assert "binding" not in sol.message and sol.message.startswith("converged in ")


def test_proven_infeasible_thrust_returns_the_straight_guess_unsolved():
    p = _pair(thrust_max=1e-9)
    proof = feasibility.infeasibility(p)
    assert proof is not None
    sol = solve_reconfiguration(p)
    assert sol.status is SolveStatus.INFEASIBLE and not sol.success
    assert sol.message == proof                     # no "binding" suffix: it is a proof
    assert sol.iterations == 0 and sol.history == [] and sol.kkt == {}
    assert sol.extra["penalty"] == ScpOptions().penalty
    sc = Scaling.of(p)
    hill, alpha, thrust = api._to_si(p, sc, *api.straight_guess(p, sc))
    np.testing.assert_array_equal(sol.hill, hill)
    np.testing.assert_array_equal(sol.alpha, alpha)
    with pytest.raises(SolveFailed) as e:
        solve_reconfiguration(p, check=True)
    assert e.value.result.status is SolveStatus.INFEASIBLE
    # the proof already opens with its status: not said twice
    assert proof.startswith("infeasible: ")
    assert str(e.value) == f"reconfiguration not solved: {proof}"


def test_check_true_returns_a_solved_solution(problem, solved):
    again = solve_reconfiguration(problem, check=True)
    assert again.success and again.objective == solved.objective


# ------------------------------------------------------------------ the result's text
def test_summary_headline_repr(problem, solved):
    s = solved.summary()
    assert s["success"] is True and s["status"] == "solved" and s["method"] == "scp"
    assert s["message"] == solved.message and s["propellant"] == solved.propellant
    assert s["objective"] == solved.objective and s["objective_unit"] == "kg m/s"
    assert s["delta_v_m_s"] == [float(v) for v in solved.delta_v]
    assert s["iterations"] == solved.iterations and s["solve_time_s"] == solved.solve_time
    assert s["violations"] == solved.violations and s["tolerances"] == solved.tolerances
    assert s["kkt"] == {k: float(v) for k, v in solved.kkt.items()}
    assert s["min_pair_distance_m"] == solved.extra["min_pair_distance_m"]
    json.dumps(s)
    assert json.loads(str(solved)) == json.loads(json.dumps(s))
    ratio, key = max((v / solved.tolerances[k], k) for k, v in solved.violations.items()
                     if solved.tolerances[k])
    assert solved.headline() == (
        f"ReconfigurationSolution(solved, objective {solved.objective:.6g} kg m/s, "
        f"{solved.iterations} subproblems in {solved.solve_time:.2f} s, worst violation "
        f"{ratio:.2g} x tolerance ({key}))")
    assert repr(solved) == (f"<ReconfigurationSolution N=2 duration={problem.duration:.6g} s "
                            f"K={K} status=solved objective={solved.objective:.6g}>")
    # without a problem: no unit; without tolerances: no worst violation
    bare = dataclasses.replace(solved, problem=None, tolerances={})
    assert bare.summary()["objective_unit"] is None
    assert bare.headline().endswith("worst violation 0 x tolerance (-))")
    assert f"objective {solved.objective:.6g} ," in bare.headline()
    arr = dataclasses.replace(solved, extra={"a": np.zeros(2), "b": 1.5})
    assert "a" not in arr.summary() and arr.summary()["b"] == 1.5


def test_plot_defaults_are_the_trajectory_and_orbits(solved):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from momex_opt.sim import plotting as simplot
    fig = solved.plot()                       # kind "trajectory", plane "xy"
    ax = fig.axes[0]
    # the "xy" plane: along-track horizontal, radial up (as the paper draws it)
    assert ax.get_xlabel().startswith("y, along") and ax.get_ylabel().startswith("x, radial")
    assert len(ax.get_lines()) == 2           # one path per satellite
    fig2 = solved.plot("alpha")               # time "orbits"
    want = simplot.time_axis(solved.t, solved.problem.start.orbit.period, "orbits")[1]
    assert fig2.axes[-1].get_xlabel() == want != simplot.time_axis(solved.t, None, "s")[1]
    plt.close(fig)
    plt.close(fig2)


def test_figures_and_files_of_a_solution(solved, tmp_path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from momex_opt.exceptions import InputError as IE
    fig, ax = plt.subplots()
    out = solved.plot(kind="trajectory", ax=ax, title="my title", plane="xz")
    assert out is fig and ax.get_title() == "my title"
    assert ax.get_xlabel().startswith("z, orbit-normal") and ax.get_ylabel().startswith("x, ")
    f2 = solved.plot("thrust", time="s")
    from momex_opt.sim import plotting as simplot
    period = solved.problem.start.orbit.period
    assert f2.axes[-1].get_xlabel() == simplot.time_axis(solved.t, period, "s")[1] \
        != simplot.time_axis(solved.t, period, "orbits")[1]
    assert len(f2.axes) == 3
    plt.close(fig)
    plt.close(f2)
    ds = solved.to_xarray()
    np.testing.assert_array_equal(np.asarray(ds["alpha"]).reshape(solved.alpha.shape),
                                  solved.alpha)
    df = solved.to_dataframe()
    assert set(df["quantity"]) >= {"alpha"} and len(df) > 0
    p = tmp_path / "sol.nc"
    assert solved.save(p) == p
    with pytest.raises(IE):
        solved.save(p)                         # a new file only, unless overwrite=True
    solved.save(p, overwrite=True)
    back = ReconfigurationSolution.load(p)
    assert back.objective == solved.objective
    np.testing.assert_array_equal(back.hill, solved.hill)
