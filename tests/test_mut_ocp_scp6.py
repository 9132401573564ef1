"""``run_scp``'s state machine driven by a scripted transcription (issue 13, tenth
mutation pass of ``ocp/scp``).

``tests/test_mut_ocp_scp2.py`` checks the rules of ``run_scp`` on the records of real
runs; a rule a real run does not reach, or reaches only away from its thresholds, was
left unpinned there (a quarter of run_scp's mutants survived it). Here the
transcription is a stand-in whose merit values and subproblem answers are scripted, so
each branch of the docstring and comments of ``run_scp`` is reached on purpose and at
its thresholds, and every record, call and result field is compared with what those
rules say, worked out by hand in each test:

* the start is projected: end nodes, alpha in [0, alpha_max] with the target's alpha on
  the last interval, thrust onto thrust_max (per axis, or by norm for "l2"), alpha onto
  the rate rows backwards from the target;
* a step is accepted when ratio >= 1e-4 and the merit fell; the radius is cut by 4 on a
  rejection, halved below ratio 0.25, doubled (at most 1e3) above 0.75 for a step of at
  least 90 % of the radius, not past a radius just cut after a rejection until
  CAP_RELEASE consecutive very successful steps there; below trust_min the run stops;
* a failed subproblem cuts the radius tenfold, and ends the run at trust_min;
* an infeasible iterate whose model offers no decrease raises lambda tenfold up to
  penalty_max, then ends "locally infeasible";
* a feasible iterate with no objective decrease gets a certificate subproblem at
  CERTIFICATE_RADIUS; a certificate without gain ends SOLVED, else the radius is
  widened 4x (from at least 1e-3, at most 1e3) and no certificate is tried again
  before the next accepted step;
* below ratio SOC_RATIO a second-order correction is solved with the dynamics rows
  shifted by the linearization's remainder, and kept only if it beats the first step.
Threshold values are exact binary fractions, so "at" a threshold is exact.
"""

import dataclasses

import numpy as np
import pytest

from momex_opt.ocp import scp
from momex_opt.ocp.scp import CAP_RELEASE, CERTIFICATE_RADIUS, SOC_RATIO, ScpOptions, run_scp
from momex_opt.status import SolveStatus


class Scripted:
    """A transcription whose merits and subproblem answers come from lists.

    The subproblem's variable vector has the real layout (nodes, controls, thrust
    slacks q) and two bookkeeping entries: ``iM`` holds the model value (the answer's
    ``c`` picks it alone) and ``iJ`` the linearized objective (``self.c`` picks it).
    """

    def __init__(self, K=3, N=1, L=1, axis=True, amax=None, tmax=None, rate=None):
        self.K, self.N, self.L, self.axis = K, N, L, axis
        self.nx, self.nu = 6 * N, L + 3 * N
        self.ns = 3 * N if axis else N
        self.iX = 0
        self.iU = (K + 1) * self.nx
        self.iS = self.iU + K * self.nu
        self.iVp = self.iS + K * self.ns
        self.iM, self.iJ = self.iVp, self.iVp + 1
        self.nvar = self.iVp + 2
        self.c = np.zeros(self.nvar)
        self.c[self.iJ] = 1.0
        self.x0 = np.linspace(1.25, 2.5, self.nx)
        self.xf = np.linspace(-2.5, -1.25, self.nx)
        self.alpha_target = np.full(L, 0.375)
        self.alpha_start = np.full(L, 0.25)     # held before t = 0 (the rate's first step)
        self.amax, self.tmax, self.rate = amax, tmax, rate
        self.merits, self.answers = [], []
        self.merit_calls, self.sub_calls = [], []
        self.remainder = None

    def merit(self, X, U, lam):
        self.merit_calls.append((X.copy(), U.copy(), lam))
        return self.merits.pop(0)

    def subproblem(self, X, U, lam, radius, lin=None, shift=None):
        self.sub_calls.append({"X": X.copy(), "U": U.copy(), "lam": lam, "radius": radius,
                               "lin": lin, "shift": None if shift is None else shift.copy()})
        res = self.answers.pop(0)(self, X, U, radius)
        return res, res.pop("npath")

    # the second-order correction's remainder: evaluate - linear_map
    def evaluate(self, X, U):
        return np.zeros((self.K, self.nx)) + (0 if self.remainder is None else self.remainder)

    def linear_map(self, lin, X, U, Xn, Un):
        assert lin == "LIN"
        return np.zeros((self.K, self.nx))


def answer(model, J_lin=0.0, step=1.0, status=SolveStatus.SOLVED, kkt=None, time=0.5,
           iterations=3, npath=7, du=0.0):
    """A subproblem answer: model value, linearized objective, and a step of ``step``
    times the radius on one free node coordinate (``du`` times the radius on one
    thrust component, through p - q). Each call moves a coordinate of its own, still
    0 at the iterate, so the step is exactly ``step * radius``."""
    def make(tr, X, U, radius):
        z = np.zeros(tr.nvar)
        Xn = X.copy()
        j = len(tr.sub_calls) - 1
        Xn[1 + (j // tr.nx) % (tr.K - 1), j % tr.nx] += step * radius
        z[:tr.iU] = Xn.ravel()
        Uz = U.copy()
        z[tr.iU:tr.iS] = Uz.ravel()
        if du:
            q = np.zeros((tr.K, tr.ns))
            q[0, 0] = du * radius            # thrust = p - q: the first thrust axis moves
            z[tr.iS:tr.iVp] = q.ravel()
        z[tr.iM] = model
        z[tr.iJ] = J_lin
        c = np.zeros(tr.nvar)
        c[tr.iM] = 1.0
        return {"status": status, "z": z, "c": c, "time": time, "iterations": iterations,
                "kkt": {"tag": model} if kkt is None else kkt, "raw": f"raw {status.value}",
                "lin": "LIN", "path_model": None, "npath": npath}
    return make


def _opts(**kw):
    base = dict(max_iter=20, tol=2.0 ** -20, feas_tol=2.0 ** -27, penalty=2.0,
                penalty_max=2.0e3, trust_radius=1.0, trust_min=2.0 ** -30, second_order=False)
    base.update(kw)
    return dataclasses.replace(ScpOptions(), **base)


def _start(tr):
    return np.zeros((tr.K + 1, tr.nx)), np.zeros((tr.K, tr.nu))


def _run(tr, opts, X0=None, U0=None):
    if X0 is None:
        X0, U0 = _start(tr)
    seen = []
    res, tr2 = run_scp(tr, X0, U0, opts, progress=seen.append)
    assert tr2 is tr
    assert not tr.merits and not tr.answers, "script not used up"
    return res, seen


# ------------------------------------------------------------ the start
def _projected(tr, X0, U0):
    """The documented projection of a start, with loops."""
    X, U = np.array(X0, dtype=float), np.array(U0, dtype=float)
    X[0], X[-1] = tr.x0, tr.xf
    for k in range(tr.K):
        for l in range(tr.L):
            a = max(U[k, l], 0.0)
            U[k, l] = a if tr.amax is None else min(a, tr.amax)
    U[-1, :tr.L] = tr.alpha_target
    if tr.tmax is not None:
        for k in range(tr.K):
            for i in range(tr.N):
                t = U[k, tr.L + 3 * i:tr.L + 3 * i + 3]
                if tr.axis:
                    t[:] = [min(max(v, -tr.tmax), tr.tmax) for v in t]
                else:
                    n = np.sqrt(t @ t)
                    if n > tr.tmax:
                        t *= tr.tmax / n
    if tr.rate is not None:
        # forward from start.alpha: a step of the previous value, the target still in
        # reach in the steps left, [0, alpha_max]; the last interval the target's
        for k in range(tr.K):
            left = tr.K - 1 - k
            for l in range(tr.L):
                prev = tr.alpha_start[l] if k == 0 else U[k - 1, l]
                lo = max(prev - tr.rate, tr.alpha_target[l] - left * tr.rate, 0.0)
                hi = min(prev + tr.rate, tr.alpha_target[l] + left * tr.rate,
                         np.inf if tr.amax is None else tr.amax)
                U[k, l] = min(max(U[k, l], lo), hi)
        U[-1, :tr.L] = tr.alpha_target
    return X, U


@pytest.mark.parametrize("axis", [True, False])
@pytest.mark.parametrize("K", [2, 4])
def test_start_is_projected_before_the_first_merit(axis, K):
    tr = Scripted(K=K, N=2, L=2, axis=axis, amax=0.875, tmax=0.5, rate=0.125)
    rng = np.random.default_rng(K)
    X0 = rng.integers(-5, 6, size=(K + 1, tr.nx))          # integers: converted to float
    U0 = rng.integers(-3, 4, size=(K, tr.nu)).astype(float) * 0.375
    U0[0, tr.L:tr.L + 3] = [0.0625, 0.0625, 0.0]           # a thrust well below the bound
    U0[:, 0] = np.resize([0.75, 0.0, 1.5], K)               # alpha jumps above the rate
    U0[:, 1] = 0.0 if K == 4 else np.resize([-0.5, 0.625, 0.125], K)   # 3 rates below
    X0c, U0c = X0.copy(), U0.copy()
    tr.merits = [(1.0, 0.5, 0.0, 0.0)]
    res, seen = _run(tr, _opts(max_iter=0), X0, U0)
    wX, wU = _projected(tr, X0, U0)
    X, U, lam = tr.merit_calls[0]
    np.testing.assert_array_equal(X, wX)
    np.testing.assert_allclose(U, wU, rtol=1e-15, atol=0)
    assert lam == 2.0
    np.testing.assert_array_equal(res.X, wX)
    np.testing.assert_allclose(res.U, wU, rtol=1e-15, atol=0)
    np.testing.assert_array_equal(X0, X0c)                  # the caller's arrays untouched
    np.testing.assert_array_equal(U0, U0c)
    assert res.status is SolveStatus.MAX_ITER and res.iterations == 0
    assert res.message == "not converged in 0 subproblems (max_iter)"
    assert res.history == [] and res.kkt == {} and res.penalty == 2.0 and seen == []
    # the rate projection did something here: a rate row would be violated without it
    assert np.abs(np.diff(wU[:, :tr.L], axis=0)).max() <= 0.125 + 1e-15
    assert np.abs(wU[0, :tr.L] - tr.alpha_start).max() <= 0.125 + 1e-15
    assert np.abs(np.diff(np.clip(np.array(U0[:, :tr.L], float), 0, 0.875), axis=0)).max() > 0.125


@pytest.mark.parametrize("amax", [None, 0.875])
def test_integer_start_and_rate_without_alpha_max(amax):
    tr = Scripted(K=3, N=1, L=1, rate=0.125, amax=amax)
    X0 = np.zeros((4, 6), dtype=int)
    U0 = np.zeros((3, 4), dtype=int)
    U0[:, 0] = [2, 0, 1]
    U0[:, 1:] = -1
    tr.merits = [(1.0, 0.5, 0.0, 0.0)]
    res, _ = _run(tr, _opts(max_iter=0), X0, U0)
    assert res.U.dtype == float and res.X.dtype == float
    # forward from start.alpha 0.25: clip(2 or 0.875, 0.125, 0.375) = 0.375, then
    # clip(0, 0.25, 0.5) = 0.25, then the target 0.375
    np.testing.assert_array_equal(res.U[:, 0], [0.375, 0.25, 0.375])
    np.testing.assert_array_equal(res.U[:, 1:], -1.0)
    np.testing.assert_array_equal(res.X[0], tr.x0)


def test_unbounded_start_keeps_its_controls_and_alpha_only_loses_negatives():
    tr = Scripted(K=3, N=1, L=1)
    X0, U0 = _start(tr)
    U0[:, 0] = [-1.0, 5.0, 7.0]
    U0[:, 1:] = 9.0
    tr.merits = [(1.0, 0.5, 0.0, 0.0)]
    res, _ = _run(tr, _opts(max_iter=0), X0, U0)
    np.testing.assert_array_equal(res.U[:, 0], [0.0, 5.0, 0.375])
    np.testing.assert_array_equal(res.U[:, 1:], 9.0)


def test_one_interval_is_projected_onto_the_target():
    tr = Scripted(K=1, N=1, L=1, rate=0.125)
    X0, U0 = _start(tr)
    tr.merits = [(1.0, 0.5, 0.0, 0.0)]
    res, _ = _run(tr, _opts(max_iter=0), X0, U0)
    np.testing.assert_array_equal(res.U[:, 0], [0.375])


# ------------------------------------------------------------ radius and acceptance
def test_radius_rules_and_the_cap_release():
    tr = Scripted()
    tr.merits = [(10.0, 5.0, 1.0, 0.0)]          # infeasible: no certificate
    script = [  # (model, trial merit, what the rules say then)
        (6.0, 7.0),     # pred 4, actual 3, ratio 0.75: accepted, radius kept (not > 0.75)
        (3.0, 3.5),     # pred 4, actual 3.5, ratio 0.875, full step: radius 1 -> 2
        (1.5, 3.2),     # pred 2, actual 0.3, ratio 0.15: accepted, radius 2 -> 1
        (2.2, 3.3),     # pred 1, actual -0.1: rejected, radius 1 -> 0.25 (the cap)
        (2.2, 2.25),    # pred 1, ratio 0.95, full step at the cap: held, 1 of CAP_RELEASE
        (1.25, 1.3),    # again: CAP_RELEASE reached, the cap released, radius 0.25 -> 0.5
        (0.3, 1.3),     # pred 1, actual 0: rejected (the merit did not fall), 0.5 -> 0.125
    ]
    assert CAP_RELEASE == 2
    for i, (model, trial) in enumerate(script):
        tr.answers.append(answer(model, J_lin=-1.0, kkt={"n": i}, time=0.25 * (i + 1),
                                 iterations=i + 2))
        tr.merits.append((trial, 4.0 - 0.5 * i, 0.5 ** i, 0.0))
    tr.answers.append(answer(1.0))
    tr.merits.append((2.0, 1.0, 1.0, 0.0))
    res, seen = _run(tr, _opts(max_iter=8))
    radii = [c["radius"] for c in tr.sub_calls]
    assert radii == [1.0, 1.0, 2.0, 1.0, 0.25, 0.25, 0.5, 0.125]
    assert [c["lam"] for c in tr.sub_calls] == [2.0] * 8
    h = res.history
    assert [r["accepted"] for r in h] == [True, True, True, False, True, True, False, False]
    want_pred = [4.0, 4.0, 2.0, 1.0, 1.0, 1.0, 1.0, 0.3]
    want_act = [3.0, 3.5, 0.3, -0.1, 0.95, 0.95, 0.0, -0.7]
    assert [r["predicted"] for r in h] == pytest.approx(want_pred, abs=1e-14)
    assert [r["actual"] for r in h] == pytest.approx(want_act, abs=1e-14)
    assert [r["ratio"] for r in h] == pytest.approx([a / p for a, p in zip(want_act, want_pred)],
                                                    abs=1e-14)
    assert h[7]["accepted"] is False             # the last: actual < 0
    # the record of each subproblem: the iterate's values before the step
    objective = [5.0, 4.0, 3.5, 3.0, 3.0, 2.0, 1.5, 1.5]
    defect = [1.0, 1.0, 0.5, 0.25, 0.25, 0.0625, 0.03125, 0.03125]
    for i, r in enumerate(h):
        assert r["iteration"] == i + 1
        assert r["objective"] == objective[i] and r["defect_max"] == defect[i]
        assert r["path_max"] == 0.0 and r["penalty"] == 2.0 and r["path_rows"] == 7
        assert r["trust_radius"] == radii[i]
        assert r["step"] == radii[i]
        assert r["objective_model"] == (-1.0 if i < 7 else 0.0)
        if i < 7:
            assert r["subproblem_time"] == 0.25 * (i + 1)
            assert r["subproblem_iterations"] == i + 2
        assert r["merit"] == (script[i][1] if i < 7 else 2.0)
        assert "certificate" not in r and "second_order" not in r
    assert seen == h
    assert res.status is SolveStatus.MAX_ITER and res.iterations == 8
    assert res.message == "not converged in 8 subproblems (max_iter)"
    assert res.kkt == {"n": 5}                   # the last accepted step's
    # the iterate: the last accepted point, the accepted steps of their radii
    assert res.X[1:-1].sum() == 1.0 + 1.0 + 2.0 + 0.25 + 0.25


@pytest.mark.parametrize("ratios,want", [
    # ratio 0.95 at the cap, then 0.8 (not very successful): the count starts again
    ((0.95, 0.8, 0.95), [0.25, 0.25, 0.25, 0.25]),
    # a very successful step shorter than 90 % of the radius does not count either
    ((0.95, "short", 0.95), [0.25, 0.25, 0.25, 0.25]),
    ((0.95, 0.95, 0.95), [0.25, 0.25, 0.5, 1.0]),
])
def test_cap_release_needs_consecutive_very_successful_full_steps(ratios, want):
    tr = Scripted()
    tr.merits = [(10.0, 5.0, 1.0, 0.0)]
    tr.answers.append(answer(9.0))               # pred 1, rejected: the cap at 0.25
    tr.merits.append((11.0, 5.0, 1.0, 0.0))
    phi = 10.0
    for r in ratios:
        step = 0.5 if r == "short" else 1.0
        rho = 0.95 if r == "short" else r
        tr.answers.append(answer(phi - 1.0, step=step))
        phi -= rho
        tr.merits.append((phi, 5.0, 1.0, 0.0))
    tr.answers.append(answer(phi - 1.0))
    tr.merits.append((phi + 1.0, 5.0, 1.0, 0.0))
    res, _ = _run(tr, _opts(max_iter=len(ratios) + 2))
    assert [c["radius"] for c in tr.sub_calls][1:] == want


def test_short_very_successful_step_keeps_the_radius():
    tr = Scripted()
    tr.merits = [(10.0, 5.0, 1.0, 0.0)]
    tr.answers += [answer(6.0, step=0.875), answer(2.0, step=0.9375)]
    tr.merits += [(6.5, 5.0, 1.0, 0.0), (2.5, 5.0, 1.0, 0.0)]   # ratios 0.875, 1.0
    tr.answers.append(answer(1.0))
    tr.merits.append((3.0, 5.0, 1.0, 0.0))
    _run(tr, _opts(max_iter=3))
    assert [c["radius"] for c in tr.sub_calls] == [1.0, 1.0, 2.0]


def test_tiny_ratio_is_rejected_and_the_radius_is_capped_at_1e3():
    tr = Scripted()
    tr.merits = [(10.0, 5.0, 1.0, 0.0)]
    tr.answers.append(answer(6.0))
    tr.merits.append((10.0 - 4.0 * 2.0 ** -14, 5.0, 1.0, 0.0))  # ratio 2^-14 < 1e-4
    tr.answers.append(answer(6.0))
    tr.merits.append((10.0 - 4.0 * 2.0 ** -13, 5.0, 1.0, 0.0))  # ratio 2^-13 > 1e-4: accepted
    tr.answers.append(answer(1.0))
    tr.merits.append((1.0, 5.0, 1.0, 0.0))
    res, _ = _run(tr, _opts(max_iter=3, trust_radius=900.0))
    assert [r["accepted"] for r in res.history] == [False, True, True]
    assert [c["radius"] for c in tr.sub_calls] == [900.0, 225.0, 225.0 * 0.5]
    tr = Scripted()
    tr.merits = [(10.0, 5.0, 1.0, 0.0), (6.0, 5.0, 1.0, 0.0)]
    tr.answers += [answer(6.0), answer(1.0)]
    tr.merits.append((9.0, 5.0, 1.0, 0.0))
    _run(tr, _opts(max_iter=2, trust_radius=600.0))
    assert [c["radius"] for c in tr.sub_calls] == [600.0, 1e3]


def test_radius_below_trust_min_ends_the_run():
    tr = Scripted()
    tr.merits = [(10.0, 5.0, 1.0, 0.0)]
    for _ in range(4):
        tr.answers.append(answer(6.0))
        tr.merits.append((11.0, 5.0, 1.0, 0.0))
    res, _ = _run(tr, _opts(trust_min=2.0 ** -7))
    # 1 -> 1/4 -> 1/16 -> 1/64 -> 1/256 < 1/128
    assert [c["radius"] for c in tr.sub_calls] == [1.0, 0.25, 0.0625, 0.015625]
    assert res.status is SolveStatus.NOT_CONVERGED and res.iterations == 4
    assert res.message == "trust radius fell below 0.0078125 after 4 subproblems"
    # at the bound itself the run goes on; just above it, it stops
    for tmin, status in ((0.0625, SolveStatus.MAX_ITER),
                         (np.nextafter(0.0625, 1.0), SolveStatus.NOT_CONVERGED)):
        tr = Scripted()
        tr.merits = [(10.0, 5.0, 1.0, 0.0)]
        for _ in range(2):
            tr.answers.append(answer(6.0))
            tr.merits.append((11.0, 5.0, 1.0, 0.0))
        res, _ = _run(tr, _opts(trust_min=tmin, max_iter=2))
        assert res.status is status
        if status is SolveStatus.NOT_CONVERGED:
            assert res.message == "trust radius fell below 0.0625 after 2 subproblems"


def test_failed_subproblems_cut_the_radius_tenfold_then_end_the_run():
    tr = Scripted()
    tr.merits = [(10.0, 5.0, 1.0, 0.0)]
    for _ in range(3):
        tr.answers.append(answer(0.0, status=SolveStatus.INFEASIBLE))
    res, seen = _run(tr, _opts(trust_min=0.05))
    r = [1.0, 0.1, 0.1 * 0.1]
    assert [c["radius"] for c in tr.sub_calls] == r
    assert res.history == [{"iteration": i + 1, "subproblem": "infeasible", "trust_radius": r[i],
                            "accepted": False} for i in range(3)]
    assert seen == []                            # failed subproblems are not reported
    assert res.status is SolveStatus.NOT_CONVERGED and res.iterations == 3
    assert res.message == ("subproblem 3 returned infeasible (raw infeasible) at trust "
                           "radius 1.0e-02")
    np.testing.assert_array_equal(res.X, tr.merit_calls[0][0])
    # a failure above trust_min, then a good step: the run goes on at the cut radius
    tr = Scripted()
    tr.merits = [(10.0, 5.0, 1.0, 0.0)]
    tr.answers += [answer(0.0, status=SolveStatus.NUMERICAL_ERROR), answer(6.0)]
    tr.merits.append((7.0, 5.0, 1.0, 0.0))
    res, _ = _run(tr, _opts(max_iter=2, trust_min=0.1))
    assert [c["radius"] for c in tr.sub_calls] == [1.0, 0.1]
    assert res.status is SolveStatus.MAX_ITER and res.history[1]["accepted"]
    # a failure at a radius equal to trust_min ends the run (no cut below it)
    tr = Scripted()
    tr.merits = [(10.0, 5.0, 1.0, 0.0), (11.0, 5.0, 1.0, 0.0)]
    tr.answers += [answer(6.0), answer(0.0, status=SolveStatus.INFEASIBLE)]
    res, _ = _run(tr, _opts(trust_min=0.25))
    assert [c["radius"] for c in tr.sub_calls] == [1.0, 0.25]
    assert res.status is SolveStatus.NOT_CONVERGED and res.iterations == 2
    assert res.message.startswith("subproblem 2 returned infeasible")


# ------------------------------------------------------------ penalty
def test_penalty_is_raised_tenfold_when_the_model_offers_nothing_then_gives_up():
    tr = Scripted()
    tol_scale = 2.0 ** -20 * (1 + 3.0)
    tr.merits = [(10.0, 3.0, 0.375, 0.03125)]
    tr.answers.append(answer(10.0 - tol_scale))          # pred = tol (1 + |J|): at it
    tr.merits += [(10.5, 3.0, 0.375, 0.03125), (20.0, 3.0, 0.375, 0.03125)]
    tr.answers.append(answer(20.0))                      # pred 0
    tr.merits += [(21.0, 3.0, 0.375, 0.03125), (200.0, 3.0, 0.375, 0.03125)]
    tr.answers.append(answer(200.0))
    tr.merits.append((201.0, 3.0, 0.375, 0.03125))
    res, seen = _run(tr, _opts(penalty=2.0, penalty_max=200.0))
    assert [c["lam"] for c in tr.sub_calls] == [2.0, 20.0, 200.0]
    assert [c["radius"] for c in tr.sub_calls] == [1.0, 1.0, 1.0]     # no cut
    assert [m[2] for m in tr.merit_calls] == [2.0, 2.0, 20.0, 20.0, 200.0, 200.0]
    assert [r["penalty"] for r in res.history] == [2.0, 20.0, 200.0]
    assert [r["ratio"] for r in res.history][1:] == [-1.0, -1.0]      # pred 0, merit up
    assert res.status is SolveStatus.NOT_CONVERGED and res.penalty == 200.0
    assert res.iterations == 3 and len(seen) == 3
    assert res.message == (
        "locally infeasible: at the largest penalty the defects (3.75e-01) or distance "
        "violations (3.12e-02) stay and the linearization offers no decrease (not a proof "
        "of infeasibility; try another warm_start or more intervals)")


def test_penalty_stays_when_the_model_offers_a_decrease_or_the_iterate_is_feasible():
    # pred just above tol (1 + |J|) (4.5 tol for 1 + |J| = 4): an ordinary rejection,
    # radius cut, lambda kept
    tr = Scripted()
    tol_scale = 2.0 ** -20 * (1 + 3.0)
    tr.merits = [(10.0, 3.0, 0.375, 0.0)]
    tr.answers += [answer(10.0 - 2.0 ** -20 * 4.5), answer(5.0)]
    tr.merits += [(10.5, 3.0, 0.375, 0.0), (10.5, 3.0, 0.375, 0.0)]
    res, _ = _run(tr, _opts(max_iter=2))
    assert [c["lam"] for c in tr.sub_calls] == [2.0, 2.0]
    assert [c["radius"] for c in tr.sub_calls] == [1.0, 0.25]
    # distance violation alone makes an iterate infeasible (pmax > feas_tol)
    tr = Scripted()
    tr.merits = [(10.0, 3.0, 0.0, 2.0 ** -26)]
    tr.answers += [answer(10.0), answer(5.0)]
    tr.merits += [(10.5, 3.0, 0.0, 0.0), (10.0, 3.0, 0.0, 0.0), (11.0, 3.0, 0.0, 0.0)]
    res, _ = _run(tr, _opts(max_iter=2))
    assert [c["lam"] for c in tr.sub_calls] == [2.0, 20.0]
    # pred 0 with the merit unchanged: ratio 1 but not accepted (the merit must fall)
    tr = Scripted()
    tr.merits = [(10.0, 3.0, 0.0, 0.0)]
    tr.answers += [answer(10.0, J_lin=-5.0)]
    tr.merits += [(10.0, 3.0, 0.0, 0.0)]
    res, _ = _run(tr, _opts(max_iter=1))
    assert res.history[0]["ratio"] == 1.0 and res.history[0]["accepted"] is False
    # pred 0 and the merit fell: ratio 1, accepted
    tr = Scripted()
    tr.merits = [(10.0, 3.0, 1.0, 0.0)]
    tr.answers += [answer(10.0)]
    tr.merits += [(9.0, 3.0, 0.0, 0.0)]
    res, _ = _run(tr, _opts(max_iter=1))
    assert res.history[0]["ratio"] == 1.0 and res.history[0]["accepted"] is True


# ------------------------------------------------------------ certificate
def _feasible(tr, J=5.0):
    tr.merits = [(J + 0.5, J, 2.0 ** -27, 2.0 ** -27)]     # at feas_tol: feasible


def test_certificate_without_gain_ends_solved():
    tr = Scripted()
    _feasible(tr)
    scale = 2.0 ** -20 * 6.0
    tr.answers.append(answer(5.5, J_lin=5.0 - scale))       # J - J_lin = tol (1 + |J|): at it
    tr.answers.append(answer(0.0, J_lin=5.0 - scale, kkt={"stationarity": 0.125}, npath=3))
    res, seen = _run(tr, _opts())
    assert [c["radius"] for c in tr.sub_calls] == [1.0, CERTIFICATE_RADIUS]
    assert CERTIFICATE_RADIUS == 1e-3
    assert res.status is SolveStatus.SOLVED and res.iterations == 2
    assert res.kkt == {"stationarity": 0.125, "certificate_gain": scale}
    (r,) = res.history
    assert seen == [r]
    assert r["certificate"] == "solved" and r["certificate_gain"] == scale
    assert (r["merit"], r["actual"], r["ratio"], r["step"], r["accepted"]) == (5.5, 0.0, 1.0, 0.0, True)
    assert r["iteration"] == 1 and r["path_rows"] == 7
    assert res.message == ("converged in 2 subproblems: no objective decrease in the "
                           f"linearized problem within radius 0.001 ({scale:.2e}), largest "
                           "defect 7.45e-09, distance violation 7.45e-09 (nondimensional)")
    np.testing.assert_array_equal(res.X, tr.merit_calls[0][0])   # the start: no step taken
    assert len(tr.merit_calls) == 1


@pytest.mark.parametrize("radius,widened", [(1.0, 4.0), (2.0 ** -20, 4e-3), (400.0, 1e3)])
def test_certificate_with_gain_widens_the_radius_and_waits_for_an_accepted_step(radius, widened):
    tr = Scripted()
    _feasible(tr)
    scale = 2.0 ** -20 * 6.0
    tr.answers.append(answer(5.5, J_lin=5.0))              # no decrease in the trust region
    tr.answers.append(answer(0.0, J_lin=5.0 - 2 * scale))  # certificate: gain 2 tol (1+|J|)
    tr.merits.append((5.75, 5.0, 0.0, 0.0))                # the step: merit up, rejected
    tr.answers.append(answer(5.5, J_lin=5.0))              # again no decrease, but no
    tr.merits.append((5.25, 5.0, 0.0, 0.0))                # certificate: accepted step
    tr.answers.append(answer(5.25, J_lin=5.0))             # now a certificate again
    tr.answers.append(answer(0.0, J_lin=5.0))              # gain 0: solved
    res, _ = _run(tr, _opts(trust_radius=radius))
    radii = [c["radius"] for c in tr.sub_calls]
    assert radii[:3] == [radius, CERTIFICATE_RADIUS, widened * 0.25]
    assert radii[4] == CERTIFICATE_RADIUS
    h = res.history
    assert h[0]["certificate"] == "solved" and h[0]["certificate_gain"] == 2 * scale
    assert h[0]["accepted"] is False and "certificate" not in h[1]
    assert h[2]["certificate"] == "solved" and h[2]["certificate_gain"] == 0.0
    assert res.status is SolveStatus.SOLVED and res.iterations == 5
    assert [r["iteration"] for r in h] == [1, 3, 4]


def test_failed_certificate_widens_too():
    tr = Scripted()
    _feasible(tr)
    tr.answers.append(answer(5.5, J_lin=5.0))
    tr.answers.append(answer(0.0, status=SolveStatus.NUMERICAL_ERROR))
    tr.merits.append((6.0, 5.0, 0.0, 0.0))
    tr.answers.append(answer(5.5, J_lin=5.0))
    tr.merits.append((6.0, 5.0, 0.0, 0.0))
    res, _ = _run(tr, _opts(max_iter=3))
    assert [c["radius"] for c in tr.sub_calls] == [1.0, CERTIFICATE_RADIUS, 1.0]
    assert res.history[0]["certificate"] == "numerical_error"
    assert "certificate_gain" not in res.history[0]
    assert res.status is SolveStatus.MAX_ITER and res.iterations == 3


def test_no_certificate_on_the_last_allowed_subproblem_or_with_a_decrease():
    tr = Scripted()
    _feasible(tr)
    tr.answers.append(answer(5.5, J_lin=5.0))
    tr.merits.append((6.0, 5.0, 0.0, 0.0))
    res, _ = _run(tr, _opts(max_iter=1))
    assert len(tr.sub_calls) == 1 and "certificate" not in res.history[0]
    assert res.status is SolveStatus.MAX_ITER
    # an objective decrease just above tol (1 + |J|), or a defect or a distance
    # violation just above feas_tol: no certificate (two subproblems allowed)
    cases = [((5.5, 5.0, 0.0, 0.0), 5.0 - 2.0 ** -20 * 6.5),
             ((5.5, 5.0, 2.0 ** -26, 0.0), 5.0), ((5.5, 5.0, 0.0, 2.0 ** -26), 5.0)]
    for start, J_lin in cases:
        tr = Scripted()
        tr.merits = [start]
        tr.answers += [answer(5.0, J_lin=J_lin), answer(5.0, J_lin=J_lin)]
        tr.merits += [(6.0, 5.0, 0.0, 0.0), (6.0, 5.0, 0.0, 0.0)]
        res, _ = _run(tr, _opts(max_iter=2))
        assert [c["radius"] for c in tr.sub_calls] == [1.0, 0.25]
        assert all("certificate" not in r for r in res.history)


# ------------------------------------------------------------ second-order correction
def _soc_case(rem_max, second, trial=9.6, opts=None):
    tr = Scripted()
    tr.merits = [(10.0, 5.0, 1.0, 0.0)]
    rem = np.zeros((tr.K, tr.nx))
    rem[1, 2] = -rem_max
    tr.remainder = rem
    tr.answers.append(answer(6.0, time=0.5, iterations=3))     # pred 4
    tr.merits.append((trial, 5.0, 0.5, 0.0))
    if second is not None:
        tr.answers.append(second)
    o = _opts(**{"second_order": True, "max_iter": 2, **(opts or {})})
    return tr, o, rem


def test_second_order_correction_is_kept_when_it_beats_the_step():
    tr, o, rem = _soc_case(0.25, answer(6.0, step=0.5, time=0.25, iterations=4,
                                        kkt={"soc": 1}))
    tr.merits.append((8.0, 4.5, 0.25, 0.0))                      # the corrected point
    res, seen = _run(tr, o)
    first, second = tr.sub_calls
    assert second["lin"] == "LIN" and first["lin"] is None and first["shift"] is None
    np.testing.assert_array_equal(second["shift"], rem)
    assert second["radius"] == first["radius"] == 1.0 and second["lam"] == 2.0
    (r,) = res.history
    assert r["second_order"] is True
    assert r["subproblem_time"] == 0.75 and r["subproblem_iterations"] == 7
    assert r["actual"] == 2.0 and r["ratio"] == 0.5 and r["merit"] == 8.0
    assert r["step"] == 0.5 and r["accepted"] is True
    assert res.kkt == {"soc": 1} and res.iterations == 2
    assert res.X[1:-1].sum() == 0.5
    assert res.status is SolveStatus.MAX_ITER


@pytest.mark.parametrize("kind", ["worse", "failed"])
def test_second_order_correction_that_does_not_help_is_dropped(kind):
    status = SolveStatus.SOLVED if kind == "worse" else SolveStatus.INFEASIBLE
    tr, o, _ = _soc_case(0.25, answer(6.0, step=0.5, time=0.25, iterations=4, status=status))
    if kind == "worse":
        tr.merits.append((9.6, 4.5, 0.25, 0.0))                  # no better than the step
    res, _ = _run(tr, o)
    (r,) = res.history
    assert r["second_order"] is False and r["step"] == 1.0
    assert r["actual"] == pytest.approx(0.4, abs=1e-15) and r["merit"] == 9.6
    assert r["subproblem_time"] == 0.75 and r["subproblem_iterations"] == 7
    assert res.iterations == 2


def test_no_correction_for_linear_dynamics_a_good_ratio_or_the_last_subproblem():
    # remainder at 0.1 feas_tol: nothing to correct
    tr, o, _ = _soc_case(0.1 * 2.0 ** -27, None)
    tr.answers.append(answer(1.0))
    tr.merits.append((9.0, 5.0, 0.0, 0.0))
    res, _ = _run(tr, o)
    assert "second_order" not in res.history[0] and len(tr.sub_calls) == 2
    assert tr.sub_calls[1]["shift"] is None
    # just above it: corrected
    tr, o, _ = _soc_case(np.nextafter(0.1 * 2.0 ** -27, 1.0), answer(6.0))
    tr.merits.append((9.9, 5.0, 0.0, 0.0))
    res, _ = _run(tr, o)
    assert res.history[0]["second_order"] is False and tr.sub_calls[1]["shift"] is not None
    # ratio at SOC_RATIO: no correction
    assert SOC_RATIO == 0.25
    tr, o, _ = _soc_case(0.25, None, trial=9.0)
    tr.answers.append(answer(1.0))
    tr.merits.append((9.0, 5.0, 0.0, 0.0))
    res, _ = _run(tr, o)
    assert "second_order" not in res.history[0]
    # the last allowed subproblem: none
    tr, o, _ = _soc_case(0.25, None, opts={"max_iter": 1})
    res, _ = _run(tr, o)
    assert "second_order" not in res.history[0] and res.iterations == 1
    # switched off
    tr, o, _ = _soc_case(0.25, None)
    o = dataclasses.replace(o, second_order=False, max_iter=1)
    res, _ = _run(tr, o)
    assert "second_order" not in res.history[0]


def test_no_correction_without_a_predicted_decrease():
    tr = Scripted()
    tr.merits = [(10.0, 5.0, 0.0, 0.0)]                          # feasible: no penalty raise
    tr.remainder = np.ones((tr.K, tr.nx))
    tr.answers.append(answer(10.0, J_lin=4.0))                   # pred 0, ratio -1 < SOC_RATIO
    tr.merits.append((10.5, 5.0, 1.0, 0.0))
    tr.answers.append(answer(6.0))
    tr.merits.append((10.5, 5.0, 1.0, 0.0))
    res, _ = _run(tr, _opts(second_order=True, max_iter=2))
    assert "second_order" not in res.history[0]
    assert [c["shift"] for c in tr.sub_calls] == [None, None]
    assert res.history[0]["ratio"] == -1.0


def test_path_model_adds_lambda_times_the_linearized_shortfall():
    tr = Scripted()
    tr.merits = [(10.0, 5.0, 1.0, 0.0)]
    base = answer(6.0)

    def with_path(tr_, X, U, radius):
        res = base(tr_, X, U, radius)
        res["path_model"] = lambda z: 0.25 + 0.0 * z[0]
        return res
    tr.answers.append(with_path)
    tr.merits.append((7.0, 5.0, 1.0, 0.0))
    res, _ = _run(tr, _opts(max_iter=1, penalty=4.0))
    # model = c z + lam * 0.25 = 6 + 1: pred 3, actual 3, ratio 1
    assert res.history[0]["predicted"] == 3.0 and res.history[0]["ratio"] == 1.0


def test_step_counts_the_controls_too():
    tr = Scripted()
    tr.merits = [(10.0, 5.0, 1.0, 0.0)]
    tr.answers.append(answer(6.0, step=0.25, du=0.75))           # thrust moves 0.75 r
    tr.merits.append((7.0, 5.0, 1.0, 0.0))
    res, _ = _run(tr, _opts(max_iter=1))
    assert res.history[0]["step"] == 0.75
    assert res.U[0, tr.L] == -0.75                               # thrust = p - q
    tr = Scripted(axis=False)
    tr.merits = [(10.0, 5.0, 1.0, 0.0)]
    tr.answers.append(answer(6.0, step=0.25, du=0.75))           # l2: q is no thrust
    tr.merits.append((7.0, 5.0, 1.0, 0.0))
    res, _ = _run(tr, _opts(max_iter=1))
    assert res.history[0]["step"] == 0.25 and res.U[0, tr.L] == 0.0


def test_without_progress_callback_the_run_is_the_same():
    runs = []
    for cb in (None, "list"):
        tr = Scripted()
        tr.merits = [(10.0, 5.0, 1.0, 0.0)]
        tr.answers.append(answer(6.0))
        tr.merits.append((7.0, 5.0, 1.0, 0.0))
        seen = []
        res, _ = run_scp(tr, *_start(tr), _opts(max_iter=1),
                         progress=None if cb is None else seen.append)
        runs.append((res.history, seen))
    assert runs[0][0] == runs[1][0] == runs[1][1] and runs[0][1] == []


# ------------------------------------------------------------ thresholds, exactly
def test_ratio_exactly_1e4_is_accepted():
    tr = Scripted()
    tr.merits = [(10.0, 5.0, 1.0, 0.0)]
    tr.answers.append(answer(10.0 - 10000.0))     # pred 10000
    tr.merits.append((9.0, 5.0, 1.0, 0.0))        # actual 1: ratio 1/10000 == 1e-4
    res, _ = _run(tr, _opts(max_iter=1))
    assert res.history[0]["ratio"] == 1e-4 and res.history[0]["accepted"] is True


def test_ratio_exactly_a_quarter_keeps_the_radius():
    tr = Scripted()
    tr.merits = [(10.0, 5.0, 1.0, 0.0)]
    tr.answers += [answer(6.0), answer(0.0)]
    tr.merits += [(9.0, 5.0, 1.0, 0.0), (10.0, 5.0, 1.0, 0.0)]   # ratio 1/4
    _run(tr, _opts(max_iter=2))
    assert [c["radius"] for c in tr.sub_calls] == [1.0, 1.0]


def test_step_exactly_nine_tenths_of_the_radius_doubles_it():
    tr = Scripted()
    tr.merits = [(10.0, 5.0, 1.0, 0.0)]
    tr.answers += [answer(0.0, step=0.9), answer(0.0)]
    tr.merits += [(2.0, 5.0, 1.0, 0.0), (3.0, 5.0, 1.0, 0.0)]    # ratio 0.8
    res, _ = _run(tr, _opts(max_iter=2))
    assert res.history[0]["step"] == 0.9
    assert [c["radius"] for c in tr.sub_calls] == [1.0, 2.0]


@pytest.mark.parametrize("rho,step,want", [
    (0.9, 1.0, [0.25, 0.25, 0.25]),      # ratio 0.9 is not "above 0.9": no count
    (0.95, 0.9, [0.25, 0.25, 0.5]),      # a step of exactly 0.9 radius counts
])
def test_cap_release_thresholds(rho, step, want):
    tr = Scripted()
    tr.merits = [(100.0, 5.0, 1.0, 0.0)]
    tr.answers.append(answer(90.0))                       # rejected: cap at 0.25
    tr.merits.append((101.0, 5.0, 1.0, 0.0))
    phi = 100.0
    for _ in range(2):
        tr.answers.append(answer(phi - 10.0, step=step))  # pred 10
        phi -= 10.0 * rho                                  # actual 10 rho: exact ratio
        tr.merits.append((phi, 5.0, 1.0, 0.0))
    tr.answers.append(answer(phi - 10.0))
    tr.merits.append((phi + 1.0, 5.0, 1.0, 0.0))
    res, _ = _run(tr, _opts(max_iter=4))
    assert [r["ratio"] for r in res.history[1:3]] == [rho, rho]
    assert [c["radius"] for c in tr.sub_calls][1:] == want
