"""The SCP's default subproblem solver: HiGHS dual simplex, warm-started (issue 9).

References, none of them the solver under test:
* the vertex of a small LP solved by hand (numpy) from its active set, for the basic
  solution that ``_refine_basic`` recomputes from HiGHS's basis;
* scipy's ``linprog`` (HiGHS bundled with scipy, a separate build) and Clarabel on the
  same subproblems, for the warm-started re-solves;
* the exact node defects of the frozen-stiffness model (the RK4 transcription against
  the exact ZOH), which a simplex vertex must not exceed.
"""

import math
import subprocess
import sys

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.optimize import linprog

import momex_opt as mx
from momex_opt.ocp import ReconfigurationProblem, solve_reconfiguration
from momex_opt.ocp import scp
from momex_opt.status import SolveStatus

R = 6800e3


def _pair(intervals=20, **kw):
    orb = mx.Orbit(R)
    s = mx.chain_equilibrium_from_positions([1000.0, 100.0], [10.0, -100.0], orb)
    t = mx.chain_equilibrium_from_positions([1000.0, 100.0], [20.0, -200.0], orb)
    dev = np.zeros((2, 6))
    dev[0, 0] = 1.0
    kw.setdefault("min_distance", 5.0)
    return ReconfigurationProblem(s, t, orb.period, intervals=intervals,
                                  initial_deviation=dev, **kw)


class _Tr:
    """Stands in for a transcription: carries the HiGHS object and basis."""


def _small_lp():
    # min -x - 2y  s.t.  x + y <= 4 (row 0), x - y = 1 (row 1), 0 <= x, y <= 3
    c = np.array([-1.0, -2.0])
    Aeq = sp.csc_matrix(np.array([[1.0, -1.0]]))
    Aub = sp.csc_matrix(np.array([[1.0, 1.0]]))
    return c, Aeq, np.array([1.0]), Aub, np.array([4.0]), np.zeros(2), np.full(2, 3.0)


def test_small_lp_vertex_by_hand():
    c, Aeq, beq, Aub, bub, lb, ub = _small_lp()
    out = scp._solve_highspy(c, Aeq, beq, Aub, bub, lb, ub, _Tr(), 0.0)
    assert out["status"] is SolveStatus.SOLVED
    # by hand: both rows active, x + y = 4 and x - y = 1 -> (2.5, 1.5), inside the box
    vertex = np.linalg.solve(np.array([[1.0, 1.0], [1.0, -1.0]]), np.array([4.0, 1.0]))
    np.testing.assert_allclose(out["z"], vertex, rtol=0, atol=1e-14)
    assert out["kkt"]["stationarity"] < 1e-12 and out["kkt"]["primal"] < 1e-12


@pytest.mark.parametrize("solver", ["highs", "highs-simplex"])
def test_tiny_matrix_entries_are_kept_and_no_notice_escapes(solver, recwarn):
    # min x + y s.t. 1e-10 x + y >= 1e-10, y fixed at 0: the optimum is x = 1. HiGHS's
    # default small_matrix_value (1e-9) drops the 1e-10 entry and answers x = 0 (HiGHS
    # 1.16 through scipy 1.17, measured), so the subsolvers pass 1e-12; scipy's notice that
    # it hands that option to HiGHS verbatim is not shown to the user
    c = np.array([1.0, 1.0])
    Aeq = sp.csc_matrix((0, 2))
    Aub = sp.csc_matrix(np.array([[-1e-10, -1.0]]))
    lb, ub = np.zeros(2), np.array([np.inf, 0.0])
    out = scp._solve_conic(c, Aeq, np.zeros(0), Aub, np.array([-1e-10]), lb, ub, None,
                           solver, None, _Tr())
    assert out["status"] is SolveStatus.SOLVED
    np.testing.assert_allclose(out["z"], [1.0, 0.0], rtol=1e-9, atol=1e-12)
    assert not [w for w in recwarn if "Unrecognized options" in str(w.message)]
    with pytest.warns(Warning):      # (scipy's notice exists: the filter is not idle)
        r = linprog(c, A_ub=Aub.toarray(), b_ub=[-1e-10], bounds=[(0, None), (0, 0)],
                    method="highs-ipm", options={"small_matrix_value": 1e-12})
    assert r.x[0] == pytest.approx(1.0)


def test_refine_basic_recomputes_the_basic_solution():
    c, Aeq, beq, Aub, bub, lb, ub = _small_lp()
    tr = _Tr()
    scp._solve_highspy(c, Aeq, beq, Aub, bub, lb, ub, tr, 0.0)
    basis = tr._basis[1]
    A = sp.vstack([Aeq, Aub]).tocsc()
    rl, ru = np.array([1.0, -np.inf]), np.array([1.0, 4.0])
    # from a perturbed point, the refinement returns the vertex of the same basis
    z = np.array([2.5 + 3e-9, 1.5 - 2e-9])
    zr = scp._refine_basic(A, rl, ru, z, basis)
    np.testing.assert_allclose(zr, [2.5, 1.5], rtol=0, atol=1e-15)


def test_refine_basic_declines_an_inconsistent_basis():
    c, Aeq, beq, Aub, bub, lb, ub = _small_lp()
    tr = _Tr()
    scp._solve_highspy(c, Aeq, beq, Aub, bub, lb, ub, tr, 0.0)
    import highspy
    basis = tr._basis[1]
    basis.row_status = [highspy.HighsBasisStatus.kBasic] * 2   # 2 basic cols + 2 rows
    A = sp.vstack([Aeq, Aub]).tocsc()
    assert scp._refine_basic(A, np.array([1.0, -np.inf]), np.array([1.0, 4.0]),
                             np.array([2.5, 1.5]), basis) is None


def _basic_variables(tr):
    import highspy
    got, basic = tr._highs.getBasicVariables()
    assert got == highspy.HighsStatus.kOk
    return basic


def test_refine_basic_from_the_basic_variables_as_from_the_statuses():
    # the fast path (HiGHS's getBasicVariables) gives the same vertex as the statuses
    c, Aeq, beq, Aub, bub, lb, ub = _small_lp()
    tr = _Tr()
    scp._solve_highspy(c, Aeq, beq, Aub, bub, lb, ub, tr, 0.0)
    basis, basic = tr._basis[1], _basic_variables(tr)
    assert sorted(basic.tolist()) == [0, 1]          # x and y basic, both rows active
    A = sp.vstack([Aeq, Aub]).tocsc()
    rl, ru = np.array([1.0, -np.inf]), np.array([1.0, 4.0])
    z = np.array([2.5 + 3e-9, 1.5 - 2e-9])
    fast = scp._refine_basic(A, rl, ru, z, basis, basic)
    np.testing.assert_array_equal(fast, scp._refine_basic(A, rl, ru, z, basis))
    np.testing.assert_allclose(fast, [2.5, 1.5], rtol=0, atol=1e-15)


def test_refine_basic_reads_the_status_of_a_ranged_row():
    # min -x - 2y  s.t.  1 <= x + y <= 4 (ranged, active at its upper bound),
    # x - y = 1, 0 <= x, y <= 3: the vertex (2.5, 1.5) needs the row at 4, not at 1
    c = np.array([-1.0, -2.0])
    Aeq = sp.csc_matrix(np.array([[1.0, -1.0]]))
    Aub = sp.csc_matrix(np.array([[1.0, 1.0]]))
    tr = _Tr()
    scp._solve_highspy(c, Aeq, np.array([1.0]), Aub, np.array([4.0]), np.zeros(2),
                       np.full(2, 3.0), tr, 0.0)
    basis, basic = tr._basis[1], _basic_variables(tr)
    A = sp.vstack([Aeq, Aub]).tocsc()
    rl, ru = np.array([1.0, 1.0]), np.array([1.0, 4.0])
    z = np.array([2.5 + 3e-9, 1.5 - 2e-9])
    fast = scp._refine_basic(A, rl, ru, z, basis, basic)
    np.testing.assert_allclose(fast, [2.5, 1.5], rtol=0, atol=1e-15)
    # the row held at its lower bound instead would give (1, 0): the status was read
    import highspy
    basis.row_status = [basis.row_status[0], highspy.HighsBasisStatus.kLower]
    np.testing.assert_allclose(scp._refine_basic(A, rl, ru, z, basis, basic), [1.0, 0.0],
                               rtol=0, atol=1e-15)


def test_highspy_refuses_to_solve_a_model_it_did_not_take(monkeypatch):
    # passModel reports an error: HiGHS keeps its previous model, so no solve is run
    import highspy
    c, Aeq, beq, Aub, bub, lb, ub = _small_lp()
    tr = _Tr()
    first = scp._solve_highspy(c, Aeq, beq, Aub, bub, lb, ub, tr, 0.0)
    assert first["status"] is SolveStatus.SOLVED

    class Refusing:
        def __init__(self, h):
            self._h = h

        def passModel(self, *a):
            return highspy.HighsStatus.kError

        def __getattr__(self, name):
            return getattr(self._h, name)

    tr._highs = Refusing(tr._highs)
    import time
    t0 = time.perf_counter()
    out = scp._solve_highspy(c, Aeq, beq, Aub, bub, lb, ub, tr, t0)
    assert 0.0 <= out["time"] <= time.perf_counter() - t0
    assert out["status"] is SolveStatus.NUMERICAL_ERROR and out["iterations"] == 0
    assert out["raw"] == "passModel: kError"
    assert np.isnan(out["z"]).all() and "kkt" not in out


def test_refine_basic_from_the_basic_variables_with_a_basic_row():
    # min -x - 2y  s.t.  x - y = 1, x + y <= 10 (inactive: its row is basic),
    # 0 <= x, y <= 3: by hand x = 3 at its bound, y = x - 1 = 2, x + y = 5 < 10
    c = np.array([-1.0, -2.0])
    Aeq = sp.csc_matrix(np.array([[1.0, -1.0]]))
    Aub = sp.csc_matrix(np.array([[1.0, 1.0]]))
    tr = _Tr()
    out = scp._solve_highspy(c, Aeq, np.array([1.0]), Aub, np.array([10.0]), np.zeros(2),
                             np.full(2, 3.0), tr, 0.0)
    np.testing.assert_allclose(out["z"], [3.0, 2.0], rtol=0, atol=1e-14)
    basis, basic = tr._basis[1], _basic_variables(tr)
    assert sorted(basic.tolist()) == [-2, 1]          # y and the slack of row 1
    A = sp.vstack([Aeq, Aub]).tocsc()
    rl, ru = np.array([1.0, -np.inf]), np.array([1.0, 10.0])
    z = np.array([3.0, 2.0 + 4e-9])
    np.testing.assert_allclose(scp._refine_basic(A, rl, ru, z, basis, basic), [3.0, 2.0],
                               rtol=0, atol=1e-15)


def test_refine_basic_reads_the_status_of_a_lone_ranged_row():
    # min -x - 2y  s.t.  1 <= x + y <= 4 (no equality row), 0 <= x, y <= 3: by hand
    # y = 3 at its bound and the row at its upper bound, x = 1; held at its lower bound
    # the row would give x = -2
    c = np.array([-1.0, -2.0])
    Aub = sp.csc_matrix(np.array([[1.0, 1.0]]))
    A = Aub.tocsc()
    rl, ru = np.array([1.0]), np.array([4.0])
    import highspy
    h = scp._new_highs()
    h.setOptionValue("output_flag", False)
    h.passModel(2, 1, 2, int(highspy.MatrixFormat.kColwise), int(highspy.ObjSense.kMinimize),
                0.0, c, np.zeros(2), np.full(2, 3.0), rl, ru,
                A.indptr.astype(np.int32), A.indices.astype(np.int32), A.data,
                np.zeros(2, dtype=np.int32))
    h.run()
    got, basic = h.getBasicVariables()
    basis = h.getBasis()
    z = np.array(h.getSolution().col_value)
    np.testing.assert_allclose(z, [1.0, 3.0], rtol=0, atol=1e-12)
    assert basic.tolist() == [0]                      # x basic, the row nonbasic
    zp = np.array([1.0 + 5e-9, 3.0])
    np.testing.assert_allclose(scp._refine_basic(A, rl, ru, zp, basis, basic), [1.0, 3.0],
                               rtol=0, atol=1e-15)


_BAD_DATA = [("cost", 0, np.nan), ("cost", 1, np.inf), ("equality matrix", 0, np.nan),
             ("equality matrix", 0, -np.inf), ("equality right-hand side", 0, np.nan),
             ("equality right-hand side", 0, np.inf), ("inequality matrix", 1, np.nan),
             ("inequality right-hand side", 0, np.nan),
             ("inequality right-hand side", 0, -np.inf),
             ("inequality right-hand side", 0, np.inf), ("lower bounds", 1, np.nan),
             ("lower bounds", 0, np.inf), ("upper bounds", 0, np.nan),
             ("upper bounds", 1, -np.inf)]


@pytest.mark.parametrize("solver", ["highs-simplex", "highs", "clarabel"])
@pytest.mark.parametrize("block,index,value", _BAD_DATA,
                         ids=[f"{b}-{i}-{v}" for b, i, v in _BAD_DATA])
def test_data_no_solver_can_take_is_a_numerical_error_naming_the_block(solver, block, index,
                                                                       value):
    # HiGHS answered "optimal" on each of these (a NaN cost read as another cost, a NaN
    # equality row dropped as free, a NaN matrix entry returned as a NaN column)
    c, Aeq, beq, Aub, bub, lb, ub = _small_lp()
    Aeq, Aub = Aeq.copy(), Aub.copy()
    arrays = {"cost": c, "equality matrix": Aeq.data, "equality right-hand side": beq,
              "inequality matrix": Aub.data, "inequality right-hand side": bub,
              "lower bounds": lb, "upper bounds": ub}
    arrays[block][index] = value
    out = scp._solve_conic(c, Aeq, beq, Aub, bub, lb, ub, None, solver, None, _Tr())
    assert out["status"] is SolveStatus.NUMERICAL_ERROR and out["iterations"] == 0
    assert out["raw"] == f"non-finite subproblem data: {block}"
    assert np.isnan(out["z"]).all() and out["z"].shape == (2,)


@pytest.mark.parametrize("solver", ["highs-simplex", "highs", "clarabel"])
def test_infinite_bounds_that_mean_no_bound_are_data(solver):
    # a free lower bound and a free upper bound are no bound at all: the same vertex
    # (2.5, 1.5) as the by-hand one, the box being inactive there
    c, Aeq, beq, Aub, bub, lb, ub = _small_lp()
    lb2, ub2 = np.array([-np.inf, 0.0]), np.array([3.0, np.inf])
    out = scp._solve_conic(c, Aeq, beq, Aub, bub, lb2, ub2, None, solver, None, _Tr())
    assert out["status"] is SolveStatus.SOLVED
    np.testing.assert_allclose(out["z"], [2.5, 1.5], rtol=0, atol=1e-7)


@pytest.fixture(scope="module")
def recorded():
    """The subproblems of one exact solve, as handed to the conic layer."""
    calls = []
    orig = scp._solve_conic

    def spy(*a):
        out = orig(*a)
        calls.append((a, out))
        return out

    scp._solve_conic = spy
    try:
        sol = solve_reconfiguration(_pair(dynamics="hill"))
    finally:
        scp._solve_conic = orig
    return sol, calls


def test_warm_started_resolves_agree_with_two_other_solvers(recorded):
    sol, calls = recorded
    assert sol.success
    assert len(calls) >= 4
    # every subproblem has the same shape: one basis serves the whole run
    shapes = {(a[1].shape, None if a[3] is None else a[3].shape) for a, _ in calls}
    assert len(shapes) == 1
    warm = [out["iterations"] for _, out in calls[1:]]
    assert min(warm) < calls[0][1]["iterations"] / 5     # re-solves are cheap
    for a, out in calls[1::3]:
        c, Aeq, beq, Aub, bub, lb, ub = a[:7]
        ref = linprog(c, A_ub=Aub, b_ub=bub, A_eq=Aeq, b_eq=beq,
                      bounds=np.column_stack([lb, ub]), method="highs-ipm")
        assert ref.status == 0
        cl = scp._solve_clarabel(c, Aeq, beq, Aub, bub, lb, ub, None, None, 0.0)
        assert cl["status"].ok
        obj = float(c @ out["z"])
        scale = 1.0 + abs(ref.fun)
        assert abs(obj - ref.fun) <= 1e-7 * scale, (obj, ref.fun)
        # Clarabel (interior point) is looser: its point sits ~1e-10 outside the bounds
        # of ~1000 penalty variables of weight 100 (measured up to 1.9e-6 once clipped)
        assert abs(obj - float(c @ np.clip(cl["z"], lb, ub))) <= 1e-5 * scale
        # the simplex point meets its equality rows to rounding (refined basic solution)
        assert np.abs(Aeq @ out["z"] - beq).max() < 1e-11


def test_a_failed_warm_start_is_retried_cold_then_by_clarabel(monkeypatch):
    p = _pair(intervals=10)
    orig = scp._solve_highspy
    seen = []

    def flaky(*a):
        seen.append(a[7].__dict__.get("_basis") is not None)
        if len(seen) == 3:            # the third call: pretend numerical trouble
            return {"status": SolveStatus.UNKNOWN, "raw": "HighsModelStatus.kUnknown",
                    "z": None, "time": 0.0, "iterations": 0}
        return orig(*a)

    monkeypatch.setattr(scp, "_solve_highspy", flaky)
    sol = solve_reconfiguration(p)
    assert sol.success
    # after the failure the basis was dropped: the retry started cold
    assert seen[2] is True and seen[3] is False
    # and a retry that fails too goes to Clarabel
    calls = []

    def always(*a):
        calls.append(1)
        return {"status": SolveStatus.UNKNOWN, "raw": "HighsModelStatus.kUnknown",
                "z": None, "time": 0.0, "iterations": 0}

    monkeypatch.setattr(scp, "_solve_highspy", always)
    c, Aeq, beq, Aub, bub, lb, ub = _small_lp()
    out = scp._solve_conic(c, Aeq, beq, Aub, bub, lb, ub, None, "highs-simplex", None, _Tr())
    assert len(calls) == 2 and out["retried"] == "HighsModelStatus.kUnknown"
    assert out["status"].ok
    np.testing.assert_allclose(out["z"], [2.5, 1.5], atol=1e-7)


def test_frozen_model_defects_are_the_transcription_s_own():
    # on the frozen (linear) model a converged SCP point's node defects come only from
    # RK4 against the exact ZOH: the simplex meets its rows exactly, so tightening
    # feas_tol does not move them
    p = _pair(intervals=20, dynamics="frozen", min_distance=None)
    a = solve_reconfiguration(p)
    b = solve_reconfiguration(p, solver_options={"feas_tol": 1e-11})
    assert a.success and b.success
    da, db = (s.violations["dynamics_position_m"] for s in (a, b))
    assert da <= 1.5 * db + 1e-15
    assert abs(a.objective - b.objective) <= 1e-9 * b.objective


def test_no_solver_banner_on_stdout():
    # HiGHS prints a banner on the C-level stdout at its first construction in a
    # process; `momex reconfigure ... | jq` must not see it
    code = ("import numpy as np, momex_opt as mx\n"
            "from momex_opt.ocp import ReconfigurationProblem, solve_reconfiguration\n"
            "o = mx.Orbit(6800e3)\n"
            "s = mx.chain_equilibrium_from_positions([1000.0, 100.0], [10.0, -100.0], o)\n"
            "t = mx.chain_equilibrium_from_positions([1000.0, 100.0], [20.0, -200.0], o)\n"
            "d = np.zeros((2, 6)); d[0, 0] = 1.0\n"
            "p = ReconfigurationProblem(s, t, o.period, intervals=8, initial_deviation=d,"
            " min_distance=5.0)\n"
            "print('status', solve_reconfiguration(p).status.value)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines() == ["status solved"], r.stdout
