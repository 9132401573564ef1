"""The SCP's subproblem solvers, one output field at a time (issue 13, mutation tests of
``momex_opt.ocp.scp``: ``_solve_conic``, ``_solve_highspy``, ``_solve_clarabel``,
``_refine_basic``, ``_new_highs``).

mutmut's one-token changes in these functions survived the end-to-end SCP tests (a
solve that still converges hides a wrong KKT residual, a dropped warm basis or a
column that should have been optimized). Here each function is called directly on
small hand-built LPs and SOCPs, and every field it returns (``z``, ``status``, ``raw``,
``iterations``, ``time``, each ``kkt`` entry, ``duals``, ``retried``, the warm-start
state left on ``tr``) is checked against a reference that is not the code under test:

* vertices, duals and objectives derived by hand from the active set (written out in
  the comments next to each LP);
* scipy's ``linprog(method="highs-ds")`` (HiGHS dual simplex bundled with scipy, a
  separate build and call path) for optima and marginals;
* closed forms for the second-order cones (min s over ||a|| <= s is ||a||, with
  gradient a/||a||; max a_0 over ||a|| <= tmax is tmax);
* ``np.linalg.solve`` on hand-picked active rows for the refined basic solution;
* residuals recomputed here from the returned primal point and the solver's duals.
"""

import os
import time
import types

import highspy
import numpy as np
import pytest
import scipy.sparse as sp
from scipy.optimize import linprog

from momex_opt.ocp import scp
from momex_opt.status import SolveStatus

# scp passes HiGHS's small_matrix_value through linprog, which warns that it does not
# know the option (it is handed to HiGHS verbatim)
pytestmark = pytest.mark.filterwarnings("ignore:Unrecognized options detected")

BS = highspy.HighsBasisStatus


# ------------------------------------------------------------------ the test LPs
def _lp_a():
    """5 columns, 2 equality rows, 1 inequality row; unique, nondegenerate optimum.

    min -x0 - 3 x1 + 2 x2 + 2 x3 - 0.8 x4
    s.t. x0 + x1 + x2 + x3 = 3          (e0)
         -x1 + x4 = -1                  (e1)
         x0 - x3 <= 0.5                 (u0, active)
         lb = (-1, -1, 0.25, -1, -1), ub = 2

    By hand, basis {x0, x3, x4}, x1 at its upper bound, x2 at its lower bound:
    x4 = x1 - 1 = 1; x0 + x3 = 3 - 2 - 0.25 = 0.75, x0 - x3 = 0.5 -> x0 = 0.625,
    x3 = 0.125. Duals (c = A'y + d, HiGHS signs): x4 basic -> y_e1 = -0.8; x0, x3
    basic -> -1 = y_e0 + y_u0, 2 = y_e0 - y_u0 -> y_e0 = 0.5, y_u0 = -1.5 (< 0: the
    <= row is rightly active); reduced costs d1 = -3 - 0.5 - 0.8 = -4.3 (< 0, at the
    upper bound), d2 = 2 - 0.5 = 1.5 (> 0, at the lower bound). Nondegenerate, so primal
    and dual are unique. Objective -0.625 - 6 + 0.5 + 0.25 - 0.8 = -6.675.
    """
    c = np.array([-1.0, -3.0, 2.0, 2.0, -0.8])
    Aeq = sp.csc_matrix(np.array([[1.0, 1, 1, 1, 0], [0, -1, 0, 0, 1]]))
    beq = np.array([3.0, -1.0])
    Aub = sp.csc_matrix(np.array([[1.0, 0, 0, -1, 0]]))
    bub = np.array([0.5])
    lb = np.array([-1.0, -1.0, 0.25, -1.0, -1.0])
    ub = np.full(5, 2.0)
    return c, Aeq, beq, Aub, bub, lb, ub


Z_A = np.array([0.625, 2.0, 0.25, 0.125, 1.0])
OBJ_A = -6.675
ROW_DUAL_A = np.array([0.5, -0.8, -1.5])          # HiGHS sign convention
COL_DUAL_A = np.array([0.0, -4.3, 1.5, 0.0, 0.0])


def _lp_b(free_row=False):
    """Infinite bounds; all costs below 1 in magnitude (so kkt scale is 1.0).

    min 0.25 x0 - 0.75 x1 + 0.1 x2,  x0 free, 0 <= x1, x2 <= 1
    s.t. x0 - x1 + x2 = 0.5          (e0)
         x0 + x1 <= 3                (u0, active)
         -x0 + x2 <= 5               (u1, inactive)
         [x0 - x2 <= +inf            (u2, a free row; HiGHS only)]

    By hand: x2 at its upper bound 1, x0 - x1 = -0.5, x0 + x1 = 3 -> x0 = 1.25,
    x1 = 1.75. Duals: 0.25 = y_e + y_u0, -0.75 = -y_e + y_u0 -> y_u0 = -0.25,
    y_e = 0.5; d2 = 0.1 - 0.5 = -0.4 (< 0, at the upper bound). Objective -0.9.
    """
    c = np.array([0.25, -0.75, 0.1])
    Aeq = sp.csc_matrix(np.array([[1.0, -1.0, 1.0]]))
    beq = np.array([0.5])
    rows = [[1.0, 1.0, 0.0], [-1.0, 0.0, 1.0]]
    bub = [3.0, 5.0]
    if free_row:
        rows.append([1.0, 0.0, -1.0])
        bub.append(np.inf)
    Aub = sp.csc_matrix(np.array(rows))
    lb = np.array([-np.inf, 0.0, -np.inf])
    ub = np.array([np.inf, np.inf, 1.0])
    return c, Aeq, beq, Aub, np.array(bub), lb, ub


Z_B = np.array([1.25, 1.75, 1.0])
OBJ_B = -0.9


def _lp_c():
    """No inequality rows.

    min x0 + 2 x1 + 3 x2,  x0 + x1 + x2 = 1, x0 - x1 = 0.2, 0 <= x0, x1 <= 1,
    0.1 <= x2 <= 1. By hand: y = (1.5, -0.5) from the basic x0, x1; d2 = 3 - 1.5 = 1.5
    > 0 -> x2 = 0.1; x0 + x1 = 0.9, x0 - x1 = 0.2 -> (0.55, 0.35). Objective 1.55.
    """
    c = np.array([1.0, 2.0, 3.0])
    Aeq = sp.csc_matrix(np.array([[1.0, 1.0, 1.0], [1.0, -1.0, 0.0]]))
    beq = np.array([1.0, 0.2])
    lb = np.array([0.0, 0.0, 0.1])
    ub = np.ones(3)
    return c, Aeq, beq, None, None, lb, ub


Z_C = np.array([0.55, 0.35, 0.1])


def _lp_fixed():
    """LP A with three more columns x5, x6, x7 that ``tr._fixed = slice(5, 8)`` marks.

    x5 = 0.3 and x6 = -0.2 are fixed by their bounds (lb == ub); x7 in [0, 1] is not and
    must still be optimized. Rows: e0 gets + x5, u0 gets - x6 + 0.5 x7; costs
    c5 = 0.7, c6 = -0.3, c7 = -1.

    By hand the basis of LP A stays optimal (same duals y = (0.5, -0.8, -1.5)):
    d7 = -1 - 0.5 (-1.5) = -0.25 < 0 -> x7 = 1 (upper); x0 + x3 = 3 - 2 - 0.25 - 0.3 =
    0.45, x0 - x3 = 0.5 + x6 - 0.5 x7 = -0.2 -> x0 = 0.125, x3 = 0.325. The fixed
    columns' reduced costs: d5 = 0.7 - 0.5 = 0.2, d6 = -0.3 - 1.5 = -1.8.
    """
    c = np.array([-1.0, -3.0, 2.0, 2.0, -0.8, 0.7, -0.3, -1.0])
    Aeq = sp.csc_matrix(np.array([[1.0, 1, 1, 1, 0, 1, 0, 0], [0, -1, 0, 0, 1, 0, 0, 0]]))
    beq = np.array([3.0, -1.0])
    Aub = sp.csc_matrix(np.array([[1.0, 0, 0, -1, 0, 0, -1, 0.5]]))
    bub = np.array([0.5])
    lb = np.array([-1.0, -1.0, 0.25, -1.0, -1.0, 0.3, -0.2, 0.0])
    ub = np.array([2.0, 2.0, 2.0, 2.0, 2.0, 0.3, -0.2, 1.0])
    return c, Aeq, beq, Aub, bub, lb, ub


Z_FIXED = np.array([0.125, 2.0, 0.25, 0.325, 1.0, 0.3, -0.2, 1.0])


def _lp_random(seed=0, n=8):
    """A dense LP with nonround data: its KKT residuals are rounding-level, not 0."""
    rng = np.random.default_rng(seed)
    c = rng.normal(size=n)
    Aeq = sp.csc_matrix(rng.normal(size=(3, n)))
    beq = 0.3 * rng.normal(size=3)
    Aub = sp.csc_matrix(rng.normal(size=(3, n)))
    bub = rng.uniform(0.1, 0.5, size=3)
    return c, Aeq, beq, Aub, bub, np.full(n, -1.0), np.full(n, 1.0)


def _ds(c, Aeq, beq, Aub, bub, lb, ub):
    """The reference: scipy's own HiGHS dual simplex."""
    r = linprog(c, A_ub=Aub, b_ub=bub, A_eq=Aeq, b_eq=beq,
                bounds=np.column_stack([lb, ub]), method="highs-ds")
    assert r.status == 0
    return r


def _rows(Aeq, beq, Aub, bub):
    A = Aeq if Aub is None else sp.vstack([Aeq, Aub]).tocsc()
    m = 0 if Aub is None else Aub.shape[0]
    rl = np.concatenate([beq, np.full(m, -np.inf)])
    ru = np.concatenate([beq, np.zeros(0) if Aub is None else bub])
    return A, rl, ru


def _primal(A, rl, ru, z):
    """Largest row violation of z, recomputed here."""
    r = A @ z
    return float(max(np.maximum(rl - r, 0).max(initial=0), np.maximum(r - ru, 0).max(initial=0)))


def _timed(f, *a):
    t0 = time.perf_counter()
    out = f(*a, t0)
    return out, time.perf_counter() - t0


def _highspy(lp, tr=None):
    tr = types.SimpleNamespace() if tr is None else tr
    out, wall = _timed(scp._solve_highspy, *lp, tr)
    assert 0.0 <= out["time"] <= wall
    return out, tr


def _clarabel(lp, socs=None, tmax=None):
    out, wall = _timed(scp._solve_clarabel, *lp, socs, tmax)
    assert isinstance(out["time"], float) and 0.0 <= out["time"] <= wall
    return out


class _Basis:
    """A hand-built basis: what ``_refine_basic`` reads of a ``highspy.HighsBasis``."""

    def __init__(self, cols, rows):
        self.col_status, self.row_status = list(cols), list(rows)


# ------------------------------------------------------------------ _solve_highspy
def test_highspy_lp_vertex_duals_and_kkt_match_the_hand_solution():
    lp = _lp_a()
    c = lp[0]
    out, tr = _highspy(lp)
    assert out["status"] is SolveStatus.SOLVED and out["status"].ok
    assert out["raw"] == "HighsModelStatus.kOptimal"
    np.testing.assert_allclose(out["z"], Z_A, rtol=0, atol=1e-14)
    assert float(c @ out["z"]) == pytest.approx(OBJ_A, abs=1e-13)
    assert type(out["iterations"]) is int and out["iterations"] > 0
    # the duals behind the KKT dict are the hand ones (and scipy's dual simplex agrees)
    sol = tr._highs.getSolution()
    np.testing.assert_allclose(sol.row_dual, ROW_DUAL_A, rtol=0, atol=1e-13)
    np.testing.assert_allclose(sol.col_dual, COL_DUAL_A, rtol=0, atol=1e-13)
    ref = _ds(*lp)
    np.testing.assert_allclose(out["z"], ref.x, rtol=0, atol=1e-13)
    k = out["kkt"]
    assert set(k) == {"stationarity", "complementarity", "primal", "scale", "eq_dual_max"}
    # every dual is nonzero and every bound and rhs is nonzero: a flipped sign anywhere
    # in the residuals would leave them O(1)
    assert 0.0 <= k["stationarity"] < 1e-13
    assert 0.0 <= k["complementarity"] < 1e-13
    A, rl, ru = _rows(*lp[1:5])
    assert k["primal"] == _primal(A, rl, ru, out["z"]) == 0.0
    assert k["scale"] == 3.0                          # max |c|
    assert k["eq_dual_max"] == pytest.approx(0.8, abs=1e-14)
    assert k["eq_dual_max"] == pytest.approx(np.abs(ref.eqlin.marginals).max(), abs=1e-13)


def test_highspy_creates_the_highs_object_and_basis_on_a_bare_namespace():
    tr = types.SimpleNamespace()
    assert not hasattr(tr, "_highs") and not hasattr(tr, "_basis")
    _highspy(_lp_a(), tr)
    assert isinstance(tr._highs, highspy.Highs)
    # the options the docstring and comments state
    opt = {k: tr._highs.getOptionValue(k)[1] for k in
           ("output_flag", "solver", "primal_feasibility_tolerance",
            "dual_feasibility_tolerance", "small_matrix_value")}
    assert opt == {"output_flag": False, "solver": "simplex",
                   "primal_feasibility_tolerance": 1e-10,
                   "dual_feasibility_tolerance": 1e-10, "small_matrix_value": 1e-12}
    shape, basis = tr._basis
    assert shape == (5, 3)
    # the hand basis: x0, x3, x4 basic, x1 at upper, x2 at lower; the <= row at upper
    assert list(basis.col_status) == [BS.kBasic, BS.kUpper, BS.kLower, BS.kBasic, BS.kBasic]
    assert basis.row_status[2] == BS.kUpper
    assert all(s in (BS.kLower, BS.kUpper) for s in basis.row_status[:2])


def test_highspy_prints_nothing(capfd):
    capfd.readouterr()
    out, _ = _highspy(_lp_a())
    assert out["status"].ok
    assert capfd.readouterr().out == ""


def test_highspy_warm_resolve_of_the_same_lp_takes_no_simplex_iteration():
    lp = _lp_a()
    first, tr = _highspy(lp)
    h = tr._highs
    assert first["iterations"] == 2            # measured: cold, 2 dual simplex steps
    again, _ = _highspy(lp, tr)
    assert tr._highs is h                      # the HiGHS object is reused
    assert again["iterations"] == 0            # the stored basis is optimal already
    np.testing.assert_allclose(again["z"], Z_A, rtol=0, atol=1e-14)
    # without the basis the same (reused) object iterates again: the 0 was the basis
    del tr._basis
    cold, _ = _highspy(lp, tr)
    assert cold["iterations"] == 2 and tr._highs is h


def test_highspy_warm_resolve_with_a_changed_cost_finds_the_new_optimum():
    lp = _lp_a()
    _, tr = _highspy(lp)
    c2 = lp[0].copy()
    c2[3] = -2.0                               # x3 now wants to grow: a new vertex
    lp2 = (c2,) + lp[1:]
    out, _ = _highspy(lp2, tr)
    ref = _ds(*lp2)
    assert out["status"] is SolveStatus.SOLVED
    # by hand: x0 drops to its bound -1, x3 = 3 - 2 - 0.25 + 1 = 1.75 (x0 - x3 <= 0.5 slack)
    np.testing.assert_allclose(out["z"], [-1.0, 2.0, 0.25, 1.75, 1.0], rtol=0, atol=1e-13)
    np.testing.assert_allclose(out["z"], ref.x, rtol=0, atol=1e-13)
    assert out["kkt"]["stationarity"] < 1e-13 and out["kkt"]["complementarity"] < 1e-13
    assert out["kkt"]["eq_dual_max"] == pytest.approx(np.abs(ref.eqlin.marginals).max(),
                                                      abs=1e-13)


def test_highspy_basis_of_another_shape_is_not_used():
    _, tr = _highspy(_lp_a())                  # basis for 5 columns x 3 rows
    out, _ = _highspy(_lp_c(), tr)             # 3 columns x 2 rows
    assert out["status"] is SolveStatus.SOLVED
    np.testing.assert_allclose(out["z"], Z_C, rtol=0, atol=1e-14)
    assert tr._basis[0] == (3, 2)
    # and back: LP A's solve does not take LP C's basis, it starts cold (2 iterations)
    back, _ = _highspy(_lp_a(), tr)
    np.testing.assert_allclose(back["z"], Z_A, rtol=0, atol=1e-14)
    assert back["iterations"] == 2 and tr._basis[0] == (5, 3)


def test_highspy_fixed_columns_are_left_out_and_put_back_at_their_bound():
    lp = _lp_fixed()
    c, lb = lp[0], lp[5]
    tr = types.SimpleNamespace(_fixed=slice(5, 8))
    out, _ = _highspy(lp, tr)
    assert out["status"] is SolveStatus.SOLVED
    # the two columns fixed by their bounds come back exactly there; x7 (lb != ub, in
    # the slice) was optimized to its upper bound 1, not held at its lower bound 0
    assert out["z"][5] == lb[5] and out["z"][6] == lb[6]
    assert out["z"][7] == 1.0
    np.testing.assert_allclose(out["z"], Z_FIXED, rtol=0, atol=1e-14)
    ref = _ds(*lp)
    np.testing.assert_allclose(out["z"], ref.x, rtol=0, atol=1e-13)
    assert float(c @ out["z"]) == pytest.approx(ref.fun, abs=1e-13)
    # HiGHS saw 6 columns (x0..x4, x7), not 8
    assert tr._basis[0] == (6, 3) and len(tr._basis[1].col_status) == 6
    k = out["kkt"]
    # stationarity ~0 needs the fixed columns' reduced costs (0.2, -1.8) recomputed
    assert k["stationarity"] < 1e-13 and k["complementarity"] < 1e-13
    A, rl, ru = _rows(*lp[1:5])
    assert k["primal"] == _primal(A, rl, ru, out["z"])
    assert k["primal"] < 1e-15
    assert k["scale"] == 3.0
    assert k["eq_dual_max"] == pytest.approx(0.8, abs=1e-14)
    # the warm re-solve finds the stored (6 x 3) basis optimal
    again, _ = _highspy(lp, tr)
    assert again["iterations"] == 0
    np.testing.assert_allclose(again["z"], Z_FIXED, rtol=0, atol=1e-14)


def test_highspy_without_fixed_keeps_columns_fixed_by_their_bounds_in_the_model():
    lp = _lp_fixed()
    out, tr = _highspy(lp)                     # no _fixed attribute
    assert tr._basis[0] == (8, 3)              # nothing left out
    np.testing.assert_allclose(out["z"], Z_FIXED, rtol=0, atol=1e-14)
    assert out["kkt"]["stationarity"] < 1e-13


def test_highspy_infinite_column_and_row_bounds():
    lp = _lp_b(free_row=True)
    out, tr = _highspy(lp)
    assert out["status"] is SolveStatus.SOLVED
    np.testing.assert_allclose(out["z"], Z_B, rtol=0, atol=1e-14)
    assert float(lp[0] @ out["z"]) == pytest.approx(OBJ_B, abs=1e-14)
    np.testing.assert_allclose(tr._highs.getSolution().row_dual, [0.5, -0.25, 0.0, 0.0],
                               rtol=0, atol=1e-14)
    k = out["kkt"]
    assert k["stationarity"] < 1e-14 and k["complementarity"] < 1e-14
    A, rl, ru = _rows(*lp[1:5])
    assert k["primal"] == _primal(A, rl, ru, out["z"]) == 0.0
    assert k["scale"] == 1.0                   # max(1, max|c| = 0.75)
    assert k["eq_dual_max"] == pytest.approx(0.5, abs=1e-14)
    ref = _ds(*_lp_b())
    np.testing.assert_allclose(out["z"], ref.x, rtol=0, atol=1e-13)


def test_highspy_without_inequality_rows():
    lp = _lp_c()
    out, tr = _highspy(lp)
    assert out["status"] is SolveStatus.SOLVED
    np.testing.assert_allclose(out["z"], Z_C, rtol=0, atol=1e-14)
    assert tr._basis[0] == (3, 2)
    k = out["kkt"]
    assert k["stationarity"] < 1e-14 and k["complementarity"] < 1e-14
    assert k["primal"] < 1e-15 and k["scale"] == 3.0
    assert k["eq_dual_max"] == pytest.approx(1.5, abs=1e-14)   # y = (1.5, -0.5)


def test_highspy_infeasible_lp():
    c, Aeq, beq, Aub, bub, lb, ub = _lp_a()
    beq = np.array([9.0, -1.0])                # x0 + .. + x3 <= 8 by the bounds
    out, tr = _highspy((c, Aeq, beq, Aub, bub, lb, ub))
    assert out["status"] is SolveStatus.INFEASIBLE and not out["status"].ok
    assert out["raw"] == "HighsModelStatus.kInfeasible"
    assert "kkt" not in out
    assert not hasattr(tr, "_basis")           # no basis kept from a failed solve
    assert isinstance(tr._highs, highspy.Highs)
    # z is HiGHS's column values as it left them (full size here)
    np.testing.assert_array_equal(out["z"], np.array(tr._highs.getSolution().col_value))
    assert type(out["iterations"]) is int and out["iterations"] >= 0


def test_highspy_unbounded_lp():
    # min -x0, x0 - x1 = 0, x >= 0: the ray x0 = x1 -> inf
    c = np.array([-1.0, 0.0])
    out, tr = _highspy((c, sp.csc_matrix(np.array([[1.0, -1.0]])), np.zeros(1), None, None,
                        np.zeros(2), np.full(2, np.inf)))
    assert out["status"] is SolveStatus.UNBOUNDED
    assert out["raw"] == "HighsModelStatus.kUnbounded"
    assert "kkt" not in out and not hasattr(tr, "_basis")


class _NoValues:
    """A Highs whose solve ends in kSolveError with no column values."""

    def __init__(self):
        self._h = scp._new_highs()
        self._h.setOptionValue("output_flag", False)

    def __getattr__(self, name):
        return getattr(self._h, name)

    def getModelStatus(self):
        return highspy.HighsModelStatus.kSolveError

    def getSolution(self):
        s = self._h.getSolution()
        s.col_value = []
        return s


def test_highspy_without_column_values_returns_nan_of_full_size():
    lp = _lp_fixed()
    tr = types.SimpleNamespace(_highs=_NoValues(), _fixed=slice(5, 8))
    out, _ = _highspy(lp, tr)
    assert out["status"] is SolveStatus.NUMERICAL_ERROR
    assert out["raw"] == "HighsModelStatus.kSolveError"
    assert out["z"].shape == (8,) and np.isnan(out["z"]).all()
    assert "kkt" not in out and not hasattr(tr, "_basis")


def test_highspy_takes_the_refined_point_only_if_it_meets_the_rows_as_well(monkeypatch):
    lp = _lp_a()
    A, rl, ru = _rows(*lp[1:5])
    assert _primal(A, rl, ru, Z_A) == 0.0        # HiGHS's vertex is exact (dyadic data)
    good = np.array([0.25, 2.0, 0.25, 0.5, 1.0])  # feasible (rows met exactly), not optimal
    bad = np.array([0.625, 2.0, 0.25, 0.125, 1.5])  # misses e1 by 0.5
    assert _primal(A, rl, ru, good) == 0.0 and _primal(A, rl, ru, bad) == 0.5
    seen = []

    def fake(returned):
        def f(A_, rl_, ru_, z_, basis, basic=None):
            seen.append((A_, rl_, ru_, z_.copy(), basis))
            return None if returned is None else returned.copy()
        return f

    # as good as HiGHS's point (equal violation, 0 <= 0): taken
    monkeypatch.setattr(scp, "_refine_basic", fake(good))
    out, tr = _highspy(lp)
    np.testing.assert_array_equal(out["z"], good)
    A_, rl_, ru_, z_, basis = seen[-1]
    assert (A_ != A).nnz == 0 and np.array_equal(rl_, rl) and np.array_equal(ru_, ru)
    np.testing.assert_allclose(z_, Z_A, rtol=0, atol=1e-14)
    assert basis is tr._basis[1]
    assert out["kkt"]["primal"] == 0.0
    # the residuals are of the returned point: good is off the optimal face
    assert out["kkt"]["complementarity"] > 0.1
    # worse than HiGHS's point: HiGHS's kept
    monkeypatch.setattr(scp, "_refine_basic", fake(bad))
    out, _ = _highspy(lp)
    np.testing.assert_allclose(out["z"], Z_A, rtol=0, atol=1e-14)
    assert out["kkt"]["primal"] == 0.0
    # worse below a row's lower bound (e1 missed by -0.5): HiGHS's kept too
    low = np.array([0.625, 2.0, 0.25, 0.125, 0.5])
    assert _primal(A, rl, ru, low) == 0.5
    monkeypatch.setattr(scp, "_refine_basic", fake(low))
    out, _ = _highspy(lp)
    np.testing.assert_allclose(out["z"], Z_A, rtol=0, atol=1e-14)
    # no refinement (singular basis): HiGHS's kept
    monkeypatch.setattr(scp, "_refine_basic", fake(None))
    out, _ = _highspy(lp)
    np.testing.assert_allclose(out["z"], Z_A, rtol=0, atol=1e-14)


def _highs_comp(tr, lp, z):
    """max |dual x slack of its bound|, from HiGHS's duals and the returned point."""
    c, Aeq, beq, Aub, bub, lb, ub = lp
    A, rl, ru = _rows(Aeq, beq, Aub, bub)
    sol = tr._highs.getSolution()
    y, d = np.array(sol.row_dual), np.array(sol.col_dual)
    r = A @ z
    col = [d[j] * (z[j] - (lb[j] if d[j] > 0 else ub[j])) for j in range(c.size)]
    row = [y[i] * (r[i] - (rl[i] if y[i] > 0 else ru[i])) for i in range(r.size)]
    return float(np.abs(col + row).max())


@pytest.mark.parametrize("seed", [0, 1])
def test_highspy_rounding_level_residuals_are_the_returned_points_own(seed):
    lp = _lp_random(seed)
    out, tr = _highspy(lp)
    ref = _ds(*lp)
    assert out["status"] is SolveStatus.SOLVED
    np.testing.assert_allclose(out["z"], ref.x, rtol=0, atol=1e-12)
    assert float(lp[0] @ out["z"]) == pytest.approx(ref.fun, abs=1e-12)
    k = out["kkt"]
    A, rl, ru = _rows(*lp[1:5])
    assert k["primal"] == _primal(A, rl, ru, out["z"]) and k["primal"] < 1e-14
    assert k["complementarity"] == _highs_comp(tr, lp, out["z"])
    assert k["complementarity"] < 1e-14
    assert k["stationarity"] < 1e-14
    assert k["scale"] == float(np.abs(lp[0]).max()) and k["scale"] > 1.0
    y = np.array(tr._highs.getSolution().row_dual)
    assert k["eq_dual_max"] == float(np.abs(y[:3]).max())
    assert k["eq_dual_max"] == pytest.approx(np.abs(ref.eqlin.marginals).max(), abs=1e-12)


# ------------------------------------------------------------------ _refine_basic
def test_refine_basic_recomputes_the_vertex_of_the_highs_basis():
    lp = _lp_a()
    _, tr = _highspy(lp)
    A, rl, ru = _rows(*lp[1:5])
    basis = tr._basis[1]
    # by hand: all three rows active at (3, -1, 0.5); x1 = 2, x2 = 0.25 held; solve for
    # the basic x0, x3, x4 on the active rows
    Ad = A.toarray()
    rhs = np.array([3.0, -1.0, 0.5]) - Ad[:, [1, 2]] @ np.array([2.0, 0.25])
    xb = np.linalg.solve(Ad[:, [0, 3, 4]], rhs)
    z = Z_A + np.array([3e-9, 0.0, 0.0, -2e-9, 5e-9])   # basic entries perturbed
    z_in = z.copy()
    zr = scp._refine_basic(A, rl, ru, z, basis)
    np.testing.assert_allclose(zr[[0, 3, 4]], xb, rtol=0, atol=1e-14)
    np.testing.assert_allclose(zr, Z_A, rtol=0, atol=1e-14)
    assert zr[1] == 2.0 and zr[2] == 0.25          # nonbasic values kept as given
    np.testing.assert_array_equal(z, z_in)        # the input is not modified


def _hand_system():
    # A = [[1, 2, 0], [0, 1, 3]], rows 1 <= r0 <= 5 and -inf < r1 <= 7
    A = sp.csc_matrix(np.array([[1.0, 2.0, 0.0], [0.0, 1.0, 3.0]]))
    return A, np.array([1.0, -np.inf]), np.array([5.0, 7.0])


@pytest.mark.parametrize("rows, target", [
    ((BS.kLower, BS.kUpper), (1.0, 7.0)),      # at the bound the status names
    ((BS.kUpper, BS.kUpper), (5.0, 7.0)),
    ((BS.kZero, BS.kZero), (1.0, 7.0)),        # other nonbasic: the finite one, rl first
    ((BS.kNonbasic, BS.kUpper), (1.0, 7.0)),
])
def test_refine_basic_row_targets_follow_the_row_status(rows, target):
    A, rl, ru = _hand_system()
    z = np.array([0.0, 0.0, 0.5])              # x2 nonbasic at 0.5
    basis = _Basis([BS.kBasic, BS.kBasic, BS.kLower], rows)
    zr = scp._refine_basic(A, rl, ru, z, basis)
    # by hand: [[1, 2], [0, 1]] [x0, x1] = target - [0, 3 * 0.5]
    t0, t1 = target
    x1 = t1 - 1.5
    x0 = t0 - 2 * x1
    np.testing.assert_allclose(zr, [x0, x1, 0.5], rtol=0, atol=1e-14)
    assert z[0] == 0.0 and z[1] == 0.0


def test_refine_basic_with_one_active_row():
    A, rl, ru = _hand_system()
    z = np.array([4.0, 0.0, 0.5])
    # row 0 basic (not active), row 1 at its upper bound 7: x1 = 7 - 3 * 0.5 = 5.5
    zr = scp._refine_basic(A, rl, ru, z, _Basis([BS.kLower, BS.kBasic, BS.kUpper],
                                                [BS.kBasic, BS.kUpper]))
    np.testing.assert_allclose(zr, [4.0, 5.5, 0.5], rtol=0, atol=1e-15)


def test_refine_basic_without_basic_columns_returns_z_itself():
    A, rl, ru = _hand_system()
    z = np.array([1.0, 2.0, 3.0])
    out = scp._refine_basic(A, rl, ru, z, _Basis([BS.kLower, BS.kUpper, BS.kLower],
                                                 [BS.kBasic, BS.kBasic]))
    assert out is z
    np.testing.assert_array_equal(z, [1.0, 2.0, 3.0])


@pytest.mark.parametrize("cols, rows", [
    # x0 basic on row 1 only, where x0 has coefficient 0: exactly singular
    ((BS.kBasic, BS.kLower, BS.kUpper), (BS.kBasic, BS.kUpper)),
    # two basic columns, one active row
    ((BS.kBasic, BS.kBasic, BS.kUpper), (BS.kBasic, BS.kUpper)),
    # one basic column, two active rows
    ((BS.kBasic, BS.kLower, BS.kUpper), (BS.kLower, BS.kUpper)),
    # row 1 "at its lower bound" -inf: no finite basic solution
    ((BS.kBasic, BS.kBasic, BS.kUpper), (BS.kLower, BS.kLower)),
])
def test_refine_basic_declines_a_basis_it_cannot_use(cols, rows):
    A, rl, ru = _hand_system()
    assert scp._refine_basic(A, rl, ru, np.array([1.0, 2.0, 0.5]), _Basis(cols, rows)) is None


# ------------------------------------------------------------------ _solve_clarabel
def _spy_clarabel_solution(monkeypatch):
    """Record the solution objects Clarabel itself returns."""
    import clarabel
    seen, make = [], clarabel.DefaultSolver

    class Spy:
        def __init__(self, *a):
            self._s = make(*a)

        def solve(self):
            sol = self._s.solve()
            seen.append(sol)
            return sol

    monkeypatch.setattr(clarabel, "DefaultSolver", Spy)
    return seen


def test_clarabel_lp_matches_the_hand_solution(monkeypatch):
    seen = _spy_clarabel_solution(monkeypatch)
    lp = _lp_a()
    out = _clarabel(lp)
    assert out["status"] is SolveStatus.SOLVED
    assert out["raw"] == "Solved"
    # Clarabel's own count and word, as it reported them
    assert len(seen) == 1
    assert out["iterations"] == seen[0].iterations and out["raw"] == str(seen[0].status)
    np.testing.assert_allclose(out["z"], Z_A, rtol=0, atol=1e-8)
    assert float(lp[0] @ out["z"]) == pytest.approx(OBJ_A, abs=1e-8)
    assert type(out["iterations"]) is int and out["iterations"] > 0
    k = out["kkt"]
    assert set(k) == {"stationarity", "complementarity", "primal", "scale", "eq_dual_max"}
    assert 0.0 <= k["stationarity"] < 1e-8
    assert 0.0 <= k["complementarity"] < 1e-7
    assert 0.0 <= k["primal"] < 1e-8
    assert k["scale"] == 3.0
    assert k["eq_dual_max"] == pytest.approx(0.8, abs=1e-8)


def test_clarabel_lp_with_infinite_bounds():
    lp = _lp_b()
    out = _clarabel(lp)
    assert out["status"] is SolveStatus.SOLVED
    np.testing.assert_allclose(out["z"], Z_B, rtol=0, atol=1e-7)
    assert float(lp[0] @ out["z"]) == pytest.approx(OBJ_B, abs=1e-8)
    k = out["kkt"]
    assert k["stationarity"] < 1e-8 and k["complementarity"] < 1e-7 and k["primal"] < 1e-8
    assert k["scale"] == 1.0
    assert k["eq_dual_max"] == pytest.approx(0.5, abs=1e-8)


def test_clarabel_lp_without_inequality_rows():
    out = _clarabel(_lp_c())
    np.testing.assert_allclose(out["z"], Z_C, rtol=0, atol=1e-8)
    assert out["kkt"]["eq_dual_max"] == pytest.approx(1.5, abs=1e-8)


def test_clarabel_infeasible_and_unbounded_lps():
    c, Aeq, beq, Aub, bub, lb, ub = _lp_a()
    out = _clarabel((c, Aeq, np.array([9.0, -1.0]), Aub, bub, lb, ub))
    assert out["status"] is SolveStatus.INFEASIBLE and out["raw"] == "PrimalInfeasible"
    assert "kkt" not in out and out["iterations"] > 0
    out = _clarabel((np.array([-1.0, 0.0]), sp.csc_matrix(np.array([[1.0, -1.0]])),
                     np.zeros(1), None, None, np.zeros(2), np.full(2, np.inf)))
    assert out["status"] is SolveStatus.UNBOUNDED and out["raw"] == "DualInfeasible"
    assert "kkt" not in out


def _soc_min_norm():
    """z = (q, s, a0, a1, a2, r): q = 5, a = (3, 4, 12), r = 7 by equality rows;
    min s with ||a|| <= s (socs = [(1, 2)]). Optimum s = ||a|| = 13; the equality duals
    are the gradient of ||a||: a / 13 (max 12/13), 0 for q and r."""
    nv = 6
    Aeq = sp.csc_matrix((np.ones(5), ([0, 1, 2, 3, 4], [0, 2, 3, 4, 5])), shape=(5, nv))
    beq = np.array([5.0, 3.0, 4.0, 12.0, 7.0])
    c = np.zeros(nv)
    c[1] = 1.0
    return c, Aeq, beq, None, None, np.full(nv, -np.inf), np.full(nv, np.inf)


def test_clarabel_soc_minimum_is_the_norm():
    out = _clarabel(_soc_min_norm(), socs=[(1, 2)])
    assert out["status"] is SolveStatus.SOLVED and out["raw"] == "Solved"
    np.testing.assert_allclose(out["z"], [5.0, 13.0, 3.0, 4.0, 12.0, 7.0], rtol=0, atol=1e-7)
    k = out["kkt"]
    assert k["stationarity"] < 1e-8 and k["complementarity"] < 1e-7 and k["primal"] < 1e-7
    assert k["scale"] == 1.0
    assert k["eq_dual_max"] == pytest.approx(12.0 / 13.0, abs=1e-7)


def test_clarabel_soc_with_a_thrust_cap():
    lp = _soc_min_norm()
    out = _clarabel(lp, socs=[(1, 2)], tmax=12.0)          # ||a|| = 13 > 12
    assert out["status"] is SolveStatus.INFEASIBLE and out["raw"] == "PrimalInfeasible"
    assert "kkt" not in out
    out = _clarabel(lp, socs=[(1, 2)], tmax=20.0)
    assert out["status"] is SolveStatus.SOLVED
    np.testing.assert_allclose(out["z"][1], 13.0, rtol=0, atol=1e-7)
    assert out["kkt"]["eq_dual_max"] == pytest.approx(12.0 / 13.0, abs=1e-7)


def test_clarabel_soc_cap_is_the_reach_of_a_free_vector():
    # z = (s, a0, a1, a2), no equality rows; min 0.1 s - a0, ||a|| <= s, ||a|| <= 2.
    # With s = ||a|| the cost is 0.1 ||a|| - a0 >= -0.9 a0: a = (2, 0, 0), s = 2, -1.8
    nv = 4
    lp = (np.array([0.1, -1.0, 0.0, 0.0]), sp.csc_matrix((0, nv)), np.zeros(0), None, None,
          np.full(nv, -np.inf), np.full(nv, np.inf))
    out = _clarabel(lp, socs=[(0, 1)], tmax=2.0)
    assert out["status"] is SolveStatus.SOLVED
    np.testing.assert_allclose(out["z"], [2.0, 2.0, 0.0, 0.0], rtol=0, atol=1e-6)
    assert float(lp[0] @ out["z"]) == pytest.approx(-1.8, abs=1e-7)
    k = out["kkt"]
    assert k["stationarity"] < 1e-8 and k["complementarity"] < 1e-7 and k["primal"] < 1e-8
    assert k["scale"] == 1.0 and k["eq_dual_max"] == 0.0
    # without the cap the ray a0 = s -> inf is unbounded
    out = _clarabel(lp, socs=[(0, 1)], tmax=None)
    assert out["status"] is SolveStatus.UNBOUNDED


def test_clarabel_prints_nothing(capfd):
    capfd.readouterr()
    out = _clarabel(_soc_min_norm(), socs=[(1, 2)])
    assert out["status"].ok
    assert capfd.readouterr().out == ""


# ------------------------------------------------------------------ _solve_conic
def _conic(lp, solver, socs=None, tmax=None, tr=None):
    tr = types.SimpleNamespace() if tr is None else tr
    t = time.perf_counter()
    out = scp._solve_conic(*lp, socs, solver, tmax, tr)
    wall = time.perf_counter() - t
    assert 0.0 <= out["time"] <= wall
    return out


@pytest.mark.parametrize("solver, raw, atol", [
    ("highs-simplex", "HighsModelStatus.kOptimal", 1e-14),
    ("highs", None, 1e-12),
    ("clarabel", "Solved", 1e-8),
    ("any other name", "Solved", 1e-8),
])
def test_conic_dispatch_gives_the_same_optimum(solver, raw, atol):
    ref = _ds(*_lp_a())
    out = _conic(_lp_a(), solver)
    assert out["status"] is SolveStatus.SOLVED
    np.testing.assert_allclose(out["z"], Z_A, rtol=0, atol=atol)
    np.testing.assert_allclose(out["z"], ref.x, rtol=0, atol=atol)
    if raw is None:                             # scipy's message
        assert "Optimal" in out["raw"]
    else:
        assert out["raw"] == raw
    assert ("duals" in out) == (solver == "highs")
    assert "retried" not in out
    assert out["kkt"]["scale"] == 3.0
    assert out["kkt"]["eq_dual_max"] == pytest.approx(0.8, abs=atol)


def test_conic_scipy_branch_every_field():
    lp = _lp_a()
    c, Aeq, beq, Aub, bub, lb, ub = lp
    out = _conic(lp, "highs")
    ref = _ds(*lp)
    ipm = linprog(c, A_ub=Aub, b_ub=bub, A_eq=Aeq, b_eq=beq,
                  bounds=np.column_stack([lb, ub]), method="highs-ipm")
    assert out["status"] is SolveStatus.SOLVED
    assert out["raw"] == ipm.message
    assert type(out["iterations"]) is int and out["iterations"] == ipm.nit > 0
    np.testing.assert_allclose(out["z"], Z_A, rtol=0, atol=1e-12)
    # scipy's marginals (d objective / d rhs) are HiGHS's signs: the hand duals
    d = out["duals"]
    assert set(d) == {"eq", "lower", "upper"}
    np.testing.assert_allclose(d["eq"], ref.eqlin.marginals, rtol=0, atol=1e-12)
    np.testing.assert_allclose(d["lower"], ref.lower.marginals, rtol=0, atol=1e-12)
    np.testing.assert_allclose(d["upper"], ref.upper.marginals, rtol=0, atol=1e-12)
    np.testing.assert_allclose(d["eq"], ROW_DUAL_A[:2], rtol=0, atol=1e-12)
    np.testing.assert_allclose(d["lower"], [0, 0, 1.5, 0, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(d["upper"], [0, -4.3, 0, 0, 0], rtol=0, atol=1e-12)
    k = out["kkt"]
    assert set(k) == {"stationarity", "complementarity", "primal", "scale", "eq_dual_max"}
    assert 0.0 <= k["stationarity"] < 1e-12 and 0.0 <= k["complementarity"] < 1e-12
    assert 0.0 <= k["primal"] < 1e-12
    assert k["scale"] == 3.0
    assert k["eq_dual_max"] == pytest.approx(0.8, abs=1e-12)
    assert k["eq_dual_max"] == float(np.abs(d["eq"]).max())


def _linprog_comp_primal(out, lp):
    """Complementarity and primal residual recomputed from scipy's returned duals."""
    c, Aeq, beq, Aub, bub, lb, ub = lp
    x, d = out["z"], out["duals"]
    ineq = linprog(c, A_ub=Aub, b_ub=bub, A_eq=Aeq, b_eq=beq,
                   bounds=np.column_stack([lb, ub]), method="highs-ipm",
                   options=scp._HIGHS_OPTIONS).ineqlin.marginals
    prods = [ineq * (Aub @ x - bub), d["lower"] * (x - lb), d["upper"] * (x - ub)]
    comp = float(np.abs(np.concatenate(prods)).max())
    prim = float(max(np.abs(Aeq @ x - beq).max(), np.maximum(Aub @ x - bub, 0).max()))
    return comp, prim


@pytest.mark.parametrize("seed", [0, 2])
def test_conic_scipy_branch_rounding_level_residuals(seed):
    lp = _lp_random(seed)
    out = _conic(lp, "highs")
    ref = _ds(*lp)
    np.testing.assert_allclose(out["z"], ref.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out["duals"]["eq"], ref.eqlin.marginals, rtol=0, atol=1e-12)
    comp, prim = _linprog_comp_primal(out, lp)
    k = out["kkt"]
    assert k["complementarity"] == comp and comp < 1e-14
    assert k["primal"] == prim and prim < 1e-14
    assert k["stationarity"] < 1e-14
    assert k["scale"] == float(np.abs(lp[0]).max())
    assert k["eq_dual_max"] == pytest.approx(np.abs(ref.eqlin.marginals).max(), abs=1e-12)


def test_conic_scipy_branch_infinite_bounds_and_no_inequalities():
    out = _conic(_lp_b(), "highs")
    np.testing.assert_allclose(out["z"], Z_B, rtol=0, atol=1e-13)
    np.testing.assert_allclose(out["duals"]["eq"], [0.5], rtol=0, atol=1e-13)
    np.testing.assert_allclose(out["duals"]["upper"], [0, 0, -0.4], rtol=0, atol=1e-13)
    assert out["kkt"]["scale"] == 1.0 and out["kkt"]["stationarity"] < 1e-13
    assert out["kkt"]["complementarity"] < 1e-13 and out["kkt"]["primal"] < 1e-13
    out = _conic(_lp_c(), "highs")
    np.testing.assert_allclose(out["z"], Z_C, rtol=0, atol=1e-13)
    np.testing.assert_allclose(out["duals"]["eq"], [1.5, -0.5], rtol=0, atol=1e-13)
    np.testing.assert_allclose(out["duals"]["lower"], [0, 0, 1.5], rtol=0, atol=1e-13)
    k = out["kkt"]
    assert k["stationarity"] < 1e-13 and k["complementarity"] < 1e-13
    assert k["primal"] < 1e-13 and k["scale"] == 3.0
    assert k["eq_dual_max"] == pytest.approx(1.5, abs=1e-13)


def test_conic_scipy_branch_infeasible_and_unbounded():
    c, Aeq, beq, Aub, bub, lb, ub = _lp_a()
    out = _conic((c, Aeq, np.array([9.0, -1.0]), Aub, bub, lb, ub), "highs")
    assert out["status"] is SolveStatus.INFEASIBLE and "infeasible" in out["raw"]
    assert out["z"] is None and "kkt" not in out and "duals" not in out
    out = _conic((np.array([-1.0, 0.0]), sp.csc_matrix(np.array([[1.0, -1.0]])), np.zeros(1),
                  None, None, np.zeros(2), np.full(2, np.inf)), "highs")
    assert out["status"] is SolveStatus.UNBOUNDED and "unbounded" in out["raw"]
    assert "kkt" not in out


def test_conic_clarabel_branch_passes_the_cones_and_the_cap():
    lp = _soc_min_norm()
    out = _conic(lp, "clarabel", socs=[(1, 2)])
    np.testing.assert_allclose(out["z"][1], 13.0, rtol=0, atol=1e-7)
    out = _conic(lp, "clarabel", socs=[(1, 2)], tmax=12.0)
    assert out["status"] is SolveStatus.INFEASIBLE


@pytest.mark.parametrize("solver", ["highs-simplex", "highs", "clarabel"])
def test_conic_small_matrix_entries_are_kept_by_every_subsolver(solver):
    # min -x0 s.t. 1e-10 x0 <= 1e-10 (that is x0 <= 1), x1 = 0, 0 <= x <= 10: x0 = 1.
    # HiGHS's default small_matrix_value (1e-9) drops the entry and returns x0 = 10
    # (measured with plain linprog); the subsolvers set 1e-12
    lp = (np.array([-1.0, 0.0]), sp.csc_matrix(np.array([[0.0, 1.0]])), np.zeros(1),
          sp.csc_matrix(np.array([[1e-10, 0.0]])), np.array([1e-10]), np.zeros(2),
          np.full(2, 10.0))
    out = _conic(lp, solver)
    assert out["status"] is SolveStatus.SOLVED
    np.testing.assert_allclose(out["z"], [1.0, 0.0], rtol=0, atol=1e-6)


def test_conic_scipy_branch_iteration_limit_is_reported_without_kkt(monkeypatch):
    # the options are the module's: one interior-point iteration is not enough
    monkeypatch.setattr(scp, "_HIGHS_OPTIONS", dict(scp._HIGHS_OPTIONS, maxiter=1))
    out = _conic(_lp_a(), "highs")
    assert out["status"] is SolveStatus.MAX_ITER
    assert "Iteration limit" in out["raw"] and out["iterations"] == 1
    assert out["z"] is None and "kkt" not in out and "duals" not in out


# the retry chain of "highs-simplex", with _solve_highspy scripted
def _failed(status, raw):
    return {"status": status, "raw": raw, "z": None, "time": 0.0, "iterations": 0}


def _script(monkeypatch, results):
    calls = []

    def fake(c, Aeq, beq, Aub, bub, lb, ub, tr, t0):
        calls.append({"args": (c, Aeq, beq, Aub, bub, lb, ub, tr, t0),
                      "state": (tr._highs, tr._basis)})
        return results[len(calls) - 1]

    monkeypatch.setattr(scp, "_solve_highspy", fake)
    return calls


def _spy_clarabel(monkeypatch):
    calls = []
    orig = scp._solve_clarabel

    def spy(*a):
        calls.append(a)
        return orig(*a)

    monkeypatch.setattr(scp, "_solve_clarabel", spy)
    return calls


def _warm_tr():
    return types.SimpleNamespace(_highs="warm highs", _basis="warm basis")


def _same_lp(got, lp):
    """The LP data handed down equal the caller's (as float copies: ``_solve_conic``
    normalizes them, ``scp._lp_data``)."""
    import scipy.sparse as sp_
    for x, y in zip(got, lp):
        if y is None or x is None:
            if not (x is None and y is None):
                return False
        elif sp_.issparse(y):
            if not (sp_.issparse(x) and x.shape == y.shape and (x != y).nnz == 0
                    and x.format == "csc"):
                return False
        elif not (isinstance(x, np.ndarray) and x.dtype == float and np.array_equal(x, y)):
            return False
    return len(got) == len(lp)


def test_conic_retry_from_scratch_after_a_warm_start_failure(monkeypatch):
    second = {"status": SolveStatus.SOLVED, "raw": "second", "z": Z_A.copy(),
              "time": 0.0, "iterations": 3}
    calls = _script(monkeypatch, [_failed(SolveStatus.UNKNOWN, "HighsModelStatus.kUnknown"),
                                  second])
    cl = _spy_clarabel(monkeypatch)
    lp, tr = _lp_a(), _warm_tr()
    t = time.perf_counter()
    out = scp._solve_conic(*lp, None, "highs-simplex", None, tr)
    assert out is second                                # the cold solve's result
    assert out["retried"] == "HighsModelStatus.kUnknown"
    assert len(calls) == 2 and cl == []
    assert calls[0]["state"] == ("warm highs", "warm basis")
    assert calls[1]["state"] == (None, None)            # dropped before the retry
    a0, a1 = calls[0]["args"], calls[1]["args"]
    assert _same_lp(a0[:7], lp) and a0[7] is tr
    assert _same_lp(a1[:7], lp) and a1[7] is tr
    assert a0[8] == a1[8] and t <= a0[8] <= time.perf_counter()


@pytest.mark.parametrize("second", [SolveStatus.UNKNOWN, SolveStatus.INFEASIBLE])
def test_conic_retry_goes_to_clarabel_when_the_cold_solve_fails_too(monkeypatch, second):
    calls = _script(monkeypatch, [_failed(SolveStatus.UNBOUNDED, "first raw"),
                                  _failed(second, "second raw")])
    cl = _spy_clarabel(monkeypatch)
    lp, tr = _lp_a(), _warm_tr()
    socs = []
    out = scp._solve_conic(*lp, socs, "highs-simplex", 7.0, tr)
    assert len(calls) == 2 and len(cl) == 1
    assert calls[1]["state"] == (None, None)
    args = cl[0]
    assert _same_lp(args[:7], lp) and args[7] is socs
    assert args[8] == 7.0 and args[9] == calls[0]["args"][8]     # tmax, t0
    assert out["status"] is SolveStatus.SOLVED and out["raw"] == "Solved"
    np.testing.assert_allclose(out["z"], Z_A, rtol=0, atol=1e-8)
    assert out["retried"] == "first raw"
    assert out["kkt"]["eq_dual_max"] == pytest.approx(0.8, abs=1e-8)


@pytest.mark.parametrize("status", [SolveStatus.INFEASIBLE, SolveStatus.SOLVED])
def test_conic_first_simplex_result_kept_when_solved_or_infeasible(monkeypatch, status):
    first = _failed(status, "first raw")
    calls = _script(monkeypatch, [first])
    cl = _spy_clarabel(monkeypatch)
    tr = _warm_tr()
    out = scp._solve_conic(*_lp_a(), None, "highs-simplex", None, tr)
    assert out is first and "retried" not in out
    assert len(calls) == 1 and cl == []
    assert (tr._highs, tr._basis) == ("warm highs", "warm basis")


# ------------------------------------------------------------------ _new_highs
class _BannerHighs:
    """Stands in for highspy.Highs: prints a banner on the C-level stdout (fd 1) as
    HiGHS does at its first construction in a process."""

    def __init__(self):
        os.write(1, b"Running HiGHS (banner)\n")


def test_new_highs_swallows_the_first_construction_banner(monkeypatch, capfd):
    monkeypatch.setattr(scp, "_HIGHS_BANNER", [True])
    monkeypatch.setattr(highspy, "Highs", _BannerHighs)
    capfd.readouterr()
    fds = sorted(os.listdir("/proc/self/fd"))
    h = scp._new_highs()
    assert isinstance(h, _BannerHighs)
    assert scp._HIGHS_BANNER[0] is False
    assert sorted(os.listdir("/proc/self/fd")) == fds       # the saved fd was closed
    # fd 1 is the captured stdout again, at both the C and the Python level
    os.write(1, b"fd 1 works\n")
    print("print works", flush=True)
    assert capfd.readouterr().out == "fd 1 works\nprint works\n"
    # later constructions (no banner from real HiGHS then) are not redirected
    h2 = scp._new_highs()
    assert isinstance(h2, _BannerHighs) and h2 is not h
    assert capfd.readouterr().out == "Running HiGHS (banner)\n"
    assert scp._HIGHS_BANNER[0] is False


def test_new_highs_returns_a_highs(monkeypatch, capfd):
    monkeypatch.setattr(scp, "_HIGHS_BANNER", [True])
    capfd.readouterr()
    h = scp._new_highs()
    assert type(h) is highspy.Highs
    assert scp._HIGHS_BANNER[0] is False
    assert capfd.readouterr().out == ""
    h2 = scp._new_highs()
    assert type(h2) is highspy.Highs and h2 is not h


def test_highspy_fixed_slice_leaves_bound_fixed_columns_outside_it_in_the_model():
    """Only columns in ``tr._fixed`` *and* fixed by their bounds are left out: x5 is
    fixed by its bounds but outside ``slice(6, 8)``, so HiGHS sees x0..x5 and x7."""
    lp = _lp_fixed()
    tr = types.SimpleNamespace(_fixed=slice(6, 8))
    out, _ = _highspy(lp, tr)
    assert tr._basis[0] == (7, 3)
    np.testing.assert_allclose(out["z"], Z_FIXED, rtol=0, atol=1e-14)
    assert out["kkt"]["stationarity"] < 1e-13


@pytest.mark.parametrize("shape", ["no finite bound", "no rows"])
def test_highs_branch_on_lps_without_finite_bounds_or_without_rows(shape):
    """The "highs" branch's KKT fields on edge shapes: free columns (the bound
    marginals' finite parts are empty), and no equality or inequality rows.

    "no finite bound": min x, -x <= -1, x free: x = 1, the row's dual 1 (scipy sign
    -1), solved in presolve (0 iterations). "no rows": min x0 + x1 on [0, 1] x [1, 2]:
    x = (0, 1), both lower bounds active with multipliers 1.
    """
    if shape == "no finite bound":
        lp = (np.array([1.0]), sp.csc_matrix((0, 1)), np.zeros(0),
              sp.csc_matrix(np.array([[-1.0]])), np.array([-1.0]),
              np.array([-np.inf]), np.array([np.inf]))
        want = [1.0]
    else:
        lp = (np.array([1.0, 1.0]), sp.csc_matrix((0, 2)), np.zeros(0),
              sp.csc_matrix((0, 2)), np.zeros(0), np.array([0.0, 1.0]), np.array([1.0, 2.0]))
        want = [0.0, 1.0]
    out = _conic(lp, "highs")
    assert out["status"] is SolveStatus.SOLVED
    np.testing.assert_allclose(out["z"], want, rtol=0, atol=1e-12)
    assert out["iterations"] == 0                     # presolve solves both
    k = out["kkt"]
    assert k["stationarity"] < 1e-12 and k["complementarity"] < 1e-12
    assert k["primal"] < 1e-12 and k["scale"] == 1.0 and k["eq_dual_max"] == 0.0


@pytest.mark.parametrize("d", [(0.0, 1.0, 1.0), (0.0, 0.8, -0.6), (0.36, 0.48, 0.8)])
def test_clarabel_soc_cap_holds_in_every_direction(d):
    """min 0.1 s - d . a, ||a|| <= s, ||a|| <= 2: with s = ||a|| the cost is
    0.1 ||a|| - d . a, least at a = 2 d / |d| (on the cap): cost 0.2 - 2 |d|. Each
    component of a must enter the cap's cone once, in its own row."""
    d = np.array(d)
    nv = 4
    lp = (np.concatenate([[0.1], -d]), sp.csc_matrix((0, nv)), np.zeros(0), None, None,
          np.full(nv, -np.inf), np.full(nv, np.inf))
    out = _clarabel(lp, socs=[(0, 1)], tmax=2.0)
    assert out["status"] is SolveStatus.SOLVED
    a = 2.0 * d / np.linalg.norm(d)
    np.testing.assert_allclose(out["z"], np.concatenate([[2.0], a]), rtol=0, atol=1e-6)
    assert float(lp[0] @ out["z"]) == pytest.approx(0.2 - 2.0 * np.linalg.norm(d), abs=1e-7)


def test_highspy_on_an_lp_without_rows():
    """min x0 + x1 on [0, 1] x [1, 2], no rows at all: x = (0, 1), every KKT field 0
    (both columns at their lower bounds with reduced cost 1) and no equality dual."""
    lp = (np.array([1.0, 1.0]), sp.csc_matrix((0, 2)), np.zeros(0), None, None,
          np.array([0.0, 1.0]), np.array([1.0, 2.0]))
    out, tr = _highspy(lp)
    assert out["status"] is SolveStatus.SOLVED
    np.testing.assert_array_equal(out["z"], [0.0, 1.0])
    k = out["kkt"]
    assert (k["stationarity"], k["complementarity"], k["primal"]) == (0.0, 0.0, 0.0)
    assert k["scale"] == 1.0 and k["eq_dual_max"] == 0.0
    assert tr._basis[0] == (2, 0)
