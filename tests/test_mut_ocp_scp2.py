"""The rules of ``run_scp`` replayed from its history (issue 13, eighth mutation pass).

``run_scp``'s docstring and comments state a small state machine: a step is accepted
when its ratio of actual to predicted merit decrease is at least 1e-4 and the merit
fell; the trust radius is cut by 4 on a rejection, halved below ratio 0.25, doubled
above 0.75 for a step that reached 90 % of the radius (not at a radius just cut after
a rejection, until CAP_RELEASE consecutive very successful steps there), cut by 10
after a failed subproblem and widened 4x (at least from 1e-3, at most 1e3) after a
failed certificate; lambda is raised tenfold when an infeasible iterate's model offers
no decrease; every subproblem (certificate and second-order correction included)
counts one iteration. Each test here re-implements one of those rules from that text
and checks every record of real runs against it, so a change to any threshold or
factor in the code disagrees with a record. The runs are small (10 intervals) and
chosen to reach the branches: a tiny initial penalty (rejections, second-order
corrections, penalty raises), a straight-line start, the default frozen-LP start.
"""

import dataclasses

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.ocp import ReconfigurationProblem, solve_reconfiguration
from momex_opt.ocp import scp
from momex_opt.ocp.api import WARM_TOL, straight_guess
from momex_opt.ocp.models import Scaling
from momex_opt.ocp.scp import ScpOptions, _Transcription, run_scp
from momex_opt.status import SolveStatus

ORB = mx.Orbit(6800e3)
K = 10


def _pair(**kw):
    a = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORB)
    b = mx.chain_equilibrium([1000.0, 100.0], [220.0], ORB)
    dev = np.zeros((2, 6))
    dev[0, 0] = 1.0
    return ReconfigurationProblem(a, b, 0.5 * ORB.period, intervals=K, initial_deviation=dev,
                                  min_distance=5.0, **kw)


RUNS = {
    "small_penalty": ({"penalty": 1e-3}, None),
    "straight": (None, "straight"),
    "frozen_start": (None, None),
}


@pytest.fixture(scope="module", params=list(RUNS))
def run(request):
    opts, ws = RUNS[request.param]
    p = _pair()
    sol = solve_reconfiguration(p, solver_options=opts, warm_start=ws)
    assert sol.success, sol.message
    user = ScpOptions.from_dict(opts)
    stages = []
    for stage in ("frozen", "hill"):
        recs = [h for h in sol.history if h["stage"] == stage]
        if not recs:
            continue
        o = user
        if stage == "frozen":        # the warm start's own options (api.solve_reconfiguration)
            o = dataclasses.replace(user, trust_radius=10.0, feas_tol=max(user.feas_tol, WARM_TOL),
                                    tol=max(user.tol, WARM_TOL))
        stages.append((stage, recs, o))
    return request.param, sol, stages


def _counts(rec):
    return 1 + ("certificate" in rec) + ("second_order" in rec)


def test_every_subproblem_is_one_iteration(run):
    _, sol, stages = run
    total = 0
    for _, recs, _ in stages:
        it = 0
        for r in recs:
            assert r["iteration"] == it + 1          # numbered before its extra solves
            it += _counts(r)
        total += it
    assert sol.iterations == total


def test_acceptance_and_ratio(run):
    for _, recs, _ in run[2]:
        for r in recs:
            if "subproblem" in r or r.get("ratio") == 1.0 and r.get("step") == 0.0:
                continue
            pred, act = r["predicted"], r["actual"]
            rho = act / pred if pred > 0 else (1.0 if act >= 0 else -1.0)
            assert r["ratio"] == pytest.approx(rho, rel=1e-12, abs=1e-300)
            assert r["accepted"] == (rho >= 1e-4 and act > 0)


def test_trust_radius_and_penalty_follow_the_documented_rules(run):
    name, _, stages = run
    raised = 0
    for stage, recs, o in stages:
        radius, lam = o.trust_radius, o.penalty
        rejected_at, capped = None, 0
        for r in recs:
            assert r["trust_radius"] == radius, (name, stage, r["iteration"])
            if "subproblem" in r:
                radius *= 0.1
                continue
            assert r["penalty"] == lam, (name, stage, r["iteration"])
            J = r["objective"]
            scale = 1 + abs(J)
            feasible = r["defect_max"] <= o.feas_tol and r["path_max"] <= o.feas_tol
            if "certificate" in r:
                if r.get("certificate_gain", np.inf) <= o.tol * scale:
                    assert r is recs[-1] and r["accepted"] and r["ratio"] == 1.0
                    break
                radius = min(max(radius, 1e-3) * 4.0, 1e3)
            if not r["accepted"] and not feasible and \
                    r["predicted"] <= min(o.tol, scp.INFEASIBLE_TOL) * scale \
                    and lam < o.penalty_max:
                lam *= 10.0
                raised += 1
                continue
            at_cap = rejected_at is not None and radius <= rejected_at
            if r["accepted"] and at_cap and r["ratio"] > 0.9 and r["step"] >= 0.9 * radius:
                capped += 1
                if capped >= scp.CAP_RELEASE:
                    rejected_at, capped = None, 0
            else:
                capped = 0
            if not r["accepted"]:
                radius *= 0.25
                rejected_at = radius
            elif r["ratio"] < 0.25:
                radius *= 0.5
            elif (r["ratio"] > 0.75 and r["step"] >= 0.9 * radius
                  and not (rejected_at is not None and radius <= rejected_at)):
                radius = min(radius * 2.0, 1e3)
    if name == "small_penalty":
        # lambda went from 1e-3 up by factors of ten
        assert raised >= 3


def test_solved_run_ends_with_its_certificate(run):
    _, sol, stages = run
    stage, recs, o = stages[-1]
    last = recs[-1]
    gain = last["certificate_gain"]
    assert last["certificate"] == "solved"
    assert gain <= o.tol * (1 + abs(last["objective"]))
    assert last["defect_max"] <= o.feas_tol and last["path_max"] <= o.feas_tol
    assert sol.kkt["certificate_gain"] == gain
    assert sol.message.startswith(
        f"converged in {sol.iterations - sum(_counts(r) for s in stages[:-1] for r in s[1])} "
        f"subproblems: no objective decrease in the linearized problem within radius "
        f"{scp.CERTIFICATE_RADIUS:g} ({gain:.2e}), largest defect {last['defect_max']:.2e}, "
        f"distance violation {last['path_max']:.2e} (nondimensional)")


def test_second_order_corrections_are_counted_and_reported(run):
    name, _, stages = run
    soc = [r for _, recs, _ in stages for r in recs if "second_order" in r]
    if name == "small_penalty":
        assert soc and any(r["second_order"] for r in soc)
    for r in soc:
        # only after a step whose ratio was below SOC_RATIO with a positive prediction;
        # a kept correction beat the first step, so its record's ratio is its own
        assert r["predicted"] > 0
        assert isinstance(r["second_order"], bool)


# ------------------------------------------------------------------ the start's projection
def _project(tr, X0, U0):
    """run_scp's documented projection of a start, re-implemented."""
    X, U = X0.copy(), U0.copy()
    X[0], X[-1] = tr.x0, tr.xf
    L = tr.L
    top = tr.amax if tr.amax is not None else np.inf
    a = np.clip(U[:, :L], 0.0, top)
    a[-1] = tr.alpha_target
    if tr.rate is not None:
        # forward from start.alpha: within a step of the previous value, able to reach
        # the target in the steps left, and in [0, alpha_max]
        prev = tr.alpha_start
        for k in range(tr.K):
            left = tr.K - 1 - k
            lo = np.max([prev - tr.rate, tr.alpha_target - left * tr.rate,
                         np.zeros(L)], axis=0)
            hi = np.min([prev + tr.rate, tr.alpha_target + left * tr.rate,
                         np.full(L, top)], axis=0)
            a[k] = np.minimum(np.maximum(a[k], lo), hi)
            prev = a[k]
        a[-1] = tr.alpha_target
    U[:, :L] = a
    if tr.tmax is not None:
        thr = U[:, L:].reshape(tr.K, tr.N, 3)
        if tr.axis:
            thr = np.clip(thr, -tr.tmax, tr.tmax)
        else:
            n = np.linalg.norm(thr, axis=2, keepdims=True)
            thr = np.where(n > tr.tmax, thr * tr.tmax / np.where(n > 0, n, 1), thr)
        U[:, L:] = thr.reshape(tr.K, -1)
    return X, U


@pytest.mark.parametrize("norm", ["axis", "l2"])
def test_start_is_projected_onto_the_bounds(norm):
    need = float(_pair().target.alpha[0])
    p = _pair(alpha_max=2 * need, thrust_max=1e-5, thrust_norm=norm,
              alpha_rate_max=0.2 * need / (0.5 * ORB.period / K))
    sc = Scaling.of(p)
    o = ScpOptions(max_iter=1, subsolver="highs-simplex" if norm == "axis" else "clarabel")
    tr = _Transcription(p, sc, o)
    X0, U0 = straight_guess(p, sc)
    rng = np.random.default_rng(11)
    X0 = X0 + 0.01 * rng.normal(size=X0.shape)
    U0 = U0.copy()
    U0[:, 0] = rng.uniform(-1.0, 3.0, K) * tr.amax[0]       # below 0, above alpha_max
    U0[:, 1:] = rng.uniform(-3.0, 3.0, (K, U0.shape[1] - 1)) * tr.tmax
    Xp, Up = _project(tr, X0, U0)
    # the projection changed something on every rule
    assert (U0[:, 0] < 0).any() and (U0[:, 0] > tr.amax[0]).any()
    assert (np.abs(np.diff(Up[:, 0])) <= tr.rate[0] * (1 + 1e-12)).all()
    assert abs(Up[0, 0] - tr.alpha_start[0]) <= tr.rate[0] * (1 + 1e-12)
    assert np.abs(np.diff(np.clip(U0[:, 0], 0, tr.amax[0]))).max() > tr.rate[0]
    _, J, dmax, pmax = tr.merit(Xp, Up, o.penalty)
    res, _ = run_scp(tr, X0, U0, o)
    first = res.history[0]
    assert first["objective"] == J
    assert first["defect_max"] == dmax
    assert first["path_max"] == pmax
    assert res.status is SolveStatus.MAX_ITER
    assert res.message == "not converged in 1 subproblems (max_iter)"
