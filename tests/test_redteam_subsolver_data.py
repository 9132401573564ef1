"""Red-team tests of the LP subsolver data path (momex_opt/ocp/scp.py).

Each test below pins a defect that a red-team pass found (2026-12-17) and that was then
fixed; the comment above each test says what the defect was ("DEFECT (fixed)"). The
fixes: ``_solve_conic`` hands every solver float arrays and CSC matrices
(``scp._lp_data``), refuses complex or non-numeric data, values past HiGHS's infinity
(1e20) and matrix entries above 1e15 as ``numerical_error``, reads only the stored
entries of a sparse matrix, and a HiGHS point that misses the LP's rows or column
bounds by more than ``HIGHS_PRIMAL_MAX`` is not a solution. (The hostile cases that
held, such as NaN/inf in every block, CSR/COO with inequalities, zero rows, warm starts
across shapes, ``_refine_basic`` with and without ``basic`` and ``rhs_numpy`` against a
per-link loop, are not pinned here.)
"""

import time
import warnings

import numpy as np
import pytest
import scipy.sparse as sp

from momex_opt.ocp.scp import _solve_conic, _solve_highspy
from momex_opt.status import SolveStatus

SOLVERS = ("highs-simplex", "highs", "clarabel")


class _Tr:
    """Bare holder for the warm-start state (``_highs``, ``_basis``)."""


def _conic(c, Aeq, beq, Aub, bub, lb, ub, solver):
    return _solve_conic(c, Aeq, beq, Aub, bub, lb, ub, None, solver, None, _Tr())


def _dense(M):
    return M.toarray() if sp.issparse(M) else np.asarray(M)


def _violation(z, c, Aeq, beq, Aub, bub, lb, ub):
    """Largest violation of the LP by z, recomputed in numpy (float64)."""
    z = np.asarray(z, dtype=float)
    v = np.abs(_dense(Aeq).astype(float) @ z - np.asarray(beq, float)).max(initial=0)
    if Aub is not None:
        v = max(v, np.maximum(_dense(Aub).astype(float) @ z - np.asarray(bub, float), 0).max(initial=0))
    v = max(v, np.maximum(np.asarray(lb, float) - z, 0).max(initial=0),
            np.maximum(z - np.asarray(ub, float), 0).max(initial=0))
    return float(v)


def _assert_solved_means_feasible(res, lp, tol=1e-9):
    if res["status"].ok:
        assert _violation(res["z"], *lp) <= tol, (res["status"], res["z"], res.get("kkt"))


# DEFECT (fixed): _solve_highspy passes Aeq's indptr/indices to HiGHS as column-wise without
# converting it when Aub is None and no column is fixed (Afull = Aeq, A = Afull). A CSR
# Aeq is therefore read as its transpose (for a square matrix; a non-square one gives
# passModel kError and the Clarabel fallback). Here the LP is infeasible (x0 = -1 is
# forced, lb = 0) and "highs-simplex" answers SOLVED with z = [-1, 2] (the refinement
# recomputes the basic columns with the true matrix, so the rows hold but the bound
# does not); kkt['stationarity'] is 1.0. The CSC copy is correctly INFEASIBLE.
def test_csr_equality_matrix_alone_is_read_transposed_solved_on_infeasible_lp():
    A = np.array([[1.0, 1.0], [0.0, 1.0]])
    lp = (np.array([1.0, 1.0]), sp.csr_matrix(A), np.array([1.0, 2.0]), None, None,
          np.zeros(2), np.full(2, 5.0))
    ref = _conic(*lp[:1], sp.csc_matrix(A), *lp[2:], "highs-simplex")
    assert ref["status"] is SolveStatus.INFEASIBLE
    res = _conic(*lp, "highs-simplex")
    _assert_solved_means_feasible(res, lp)
    assert res["status"] is ref["status"]


# DEFECT (fixed): same root cause as above, the other way round: a feasible LP (x = [0.5, 0.5])
# with a square CSR Aeq and no inequalities is reported INFEASIBLE by "highs-simplex"
# (and INFEASIBLE is returned without the Clarabel fallback).
def test_csr_equality_matrix_alone_is_read_transposed_infeasible_on_feasible_lp():
    A = np.array([[1.0, 1.0], [0.0, 1.0]])
    lp = (np.array([1.0, 1.0]), sp.csr_matrix(A), np.array([1.0, 0.5]), None, None,
          np.zeros(2), np.full(2, 5.0))
    res = _conic(*lp, "highs-simplex")
    assert res["status"].ok
    np.testing.assert_allclose(res["z"], [0.5, 0.5], atol=1e-12)


# DEFECT (fixed): _solve_highspy builds the solution as ``z = lb.copy()`` and writes HiGHS's
# column values into it, so integer bounds give an integer z: the optimum [0.5, 0] (or
# any point of 2 x0 + 2 x1 = 1) is truncated to [0, 0] and returned as SOLVED
# (kkt['primal'] = 1.0). "highs" and "clarabel" solve the same data correctly.
def test_integer_bounds_truncate_the_simplex_solution():
    lp = (np.array([1.0, 1.0]), sp.csc_matrix(np.array([[2.0, 2.0]])), np.array([1.0]),
          None, None, np.array([0, 0]), np.array([1, 1]))
    res = _conic(*lp, "highs-simplex")
    assert res["status"].ok
    _assert_solved_means_feasible(res, lp)
    assert res["z"].dtype == np.float64


# DEFECT (fixed): same ``z = lb.copy()``: float32 bounds make z float32, so a SOLVED simplex
# answer misses its equality row by ~4.5e-8 (HiGHS's own vertex meets it to 1e-16).
def test_float32_bounds_round_the_simplex_solution():
    lp = (np.array([1.0, 2.0, 3.0]), sp.csc_matrix(np.array([[1.0, 3.0, 7.0]])),
          np.array([1.0]), sp.csc_matrix(np.array([[1.0, -1.0, 0.0]])), np.array([0.1]),
          np.zeros(3, np.float32), np.ones(3, np.float32))
    res = _conic(*lp, "highs-simplex")
    assert res["status"].ok
    _assert_solved_means_feasible(res, lp, tol=1e-12)


# DEFECT (fixed): _bad_data casts every block with np.asarray(..., float), which silently drops
# imaginary parts (numpy ComplexWarning; under this project's pytest filter
# "error::RuntimeWarning:momex_opt.*" the warning is even raised as an exception from
# _bad_data). With warnings off, complex data -- not an LP -- is reported SOLVED: a
# complex cost by all three solvers, a complex matrix entry by "highs-simplex" and
# "clarabel" ("highs" raises numpy's UFuncTypeError instead).
@pytest.mark.parametrize("where", ["cost", "equality matrix"])
@pytest.mark.parametrize("solver", SOLVERS)
def test_complex_data_is_not_reported_solved(where, solver):
    c = np.array([1.0, 2.0, 3.0])
    Aeq = sp.csc_matrix(np.array([[1.0, 1.0, 1.0]]))
    if where == "cost":
        c = c.astype(complex)
        c[0] = 1 + 5j
    else:
        Aeq = sp.csc_matrix(Aeq.toarray().astype(complex))
        Aeq.data[0] = 1 + 1j
    lp = (c, Aeq, np.array([1.0]), sp.csc_matrix(np.array([[1.0, -1.0, 0.0]])),
          np.array([0.2]), np.zeros(3), np.ones(3))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            res = _conic(*lp, solver)
        except Exception as exc:   # a non-package exception is a defect too
            pytest.fail(f"{type(exc).__name__}: {exc}")
    assert res["status"] is SolveStatus.NUMERICAL_ERROR, res["status"]


# DEFECT (fixed): _bad_data scans the whole ``M.data`` buffer of a sparse matrix, including
# storage beyond indptr[-1] that is not part of the matrix (and that _solve_highspy
# itself slices away with [:nnz]). A valid, finite LP is refused as "non-finite
# subproblem data: equality matrix" by every solver.
@pytest.mark.parametrize("solver", SOLVERS)
def test_unused_sparse_storage_is_not_subproblem_data(solver):
    Aeq = sp.csc_matrix(np.array([[1.0, 1.0, 1.0]]))
    Aeq.data = np.concatenate([Aeq.data, [np.nan]])
    Aeq.indices = np.concatenate([Aeq.indices, [0]])
    assert Aeq.nnz == 3 and np.isfinite(Aeq.toarray()).all()
    lp = (np.array([1.0, 2.0, 3.0]), Aeq, np.array([1.0]), None, None, np.zeros(3),
          np.ones(3))
    res = _conic(*lp, solver)
    assert res["status"].ok, res["raw"]
    _assert_solved_means_feasible(res, lp)


# DEFECT (fixed): when HiGHS's passModel returns kWarning because it dropped a matrix entry
# (|a| <= small_matrix_value = 1e-12), it solves a different LP; _solve_highspy then
# recomputes the basic columns with the true matrix and accepts the result because its
# row residual is smaller, without checking the column bounds. Here x0 = -1 is returned
# with lb = 0, as SOLVED, and every kkt residual is 0 (the "primal" residual covers
# rows only). The true optimum is x = [0, 1e13].
def test_refined_vertex_is_not_checked_against_column_bounds():
    lp = (np.array([0.0, -1.0]), sp.csc_matrix(np.array([[1.0, 1e-13]])), np.array([1.0]),
          None, None, np.zeros(2), np.array([1.0, 2e13]))
    res = _solve_highspy(*lp, _Tr(), time.perf_counter())
    # HiGHS's own point and the refit both miss the LP: not a solution of it
    assert res["status"] is SolveStatus.NUMERICAL_ERROR
    assert "misses the LP's rows or column bounds by 1" in res["raw"]
    assert res["kkt"]["primal"] == pytest.approx(1.0, rel=1e-12)
    # (Through _solve_conic the fallback is Clarabel, whose relative tolerances accept a
    # point 1 outside a bound on this LP scaled to 2e13; the SCP's nondimensional
    # subproblems are of order 1, and its iterates are clipped to their bounds.)


# DEFECT (fixed): the "highs" path maps linprog's status 2 to INFEASIBLE, but scipy also uses
# status 2 for HiGHS's kModelError (data HiGHS refuses: an entry above
# large_matrix_value 1e15, a bound or right-hand side of magnitude >= 1e20, ...). A
# feasible LP (x = 0 meets 1e16 x0 + x1 + x2 = 0) is reported INFEASIBLE.
def test_highs_model_error_is_not_reported_infeasible():
    lp = (np.array([1.0, 2.0, 3.0]), sp.csc_matrix(np.array([[1e16, 1.0, 1.0]])),
          np.array([0.0]), None, None, np.zeros(3), np.ones(3))
    assert _violation(np.zeros(3), *lp) == 0.0
    res = _conic(*lp, "highs")
    assert res["status"] is SolveStatus.NUMERICAL_ERROR, res["raw"]
    assert res["raw"] == "non-finite subproblem data: equality matrix"


# DEFECT (fixed): finite data that HiGHS treats as infinite (|cost| >= infinite_cost 1e20,
# |bound or rhs| >= infinite_bound 1e20) passes _bad_data, HiGHS refuses or misreads it,
# and the verdicts returned are wrong certainties rather than numerical_error:
#  * beq = 1e25 with x >= 0 unbounded above is feasible (x2 = 1e25) but every solver
#    reports INFEASIBLE;
#  * a cost of -1e25 on a box-bounded LP (optimum x0 = 0.6) is reported UNBOUNDED by
#    "highs-simplex" (via the Clarabel fallback) and "clarabel".
@pytest.mark.parametrize("solver", SOLVERS)
def test_huge_finite_rhs_is_not_reported_infeasible(solver):
    lp = (np.array([1.0, 2.0, 3.0]), sp.csc_matrix(np.array([[1.0, 1.0, 1.0]])),
          np.array([1e25]), sp.csc_matrix(np.array([[1.0, -1.0, 0.0]])), np.array([0.2]),
          np.zeros(3), np.full(3, np.inf))
    assert _violation(np.array([0.0, 0.0, 1e25]), *lp) == 0.0
    res = _conic(*lp, solver)
    assert res["status"] is SolveStatus.NUMERICAL_ERROR, res["raw"]
    assert res["raw"] == "non-finite subproblem data: equality right-hand side"


@pytest.mark.parametrize("solver", ["highs-simplex", "clarabel"])
def test_huge_finite_cost_on_bounded_lp_is_not_reported_unbounded(solver):
    lp = (np.array([-1e25, 2.0, 3.0]), sp.csc_matrix(np.array([[1.0, 1.0, 1.0]])),
          np.array([1.0]), sp.csc_matrix(np.array([[1.0, -1.0, 0.0]])), np.array([0.2]),
          np.zeros(3), np.ones(3))
    res = _conic(*lp, solver)
    assert res["status"] is SolveStatus.NUMERICAL_ERROR, res["raw"]
    assert res["raw"] == "non-finite subproblem data: cost"


def _matrix(a):
    with warnings.catch_warnings():      # numpy's notice that np.matrix is discouraged
        warnings.simplefilter("ignore", PendingDeprecationWarning)
        return np.matrix(a)


def _fmt_cases():
    c = np.array([1.0, 2.0, 3.0])
    Aeq = np.array([[1.0, 1.0, 1.0]])
    Aub = np.array([[1.0, -1.0, 0.0]])
    beq, bub, lb, ub = np.array([1.0]), np.array([0.2]), np.zeros(3), np.ones(3)
    return {
        # AttributeError: 'numpy.ndarray' object has no attribute 'indptr'
        "dense Aeq, no Aub (highs-simplex)": ((c, Aeq, beq, None, None, lb, ub), "highs-simplex"),
        # ValueError: blocks must be 2-D (sp.vstack of dense arrays)
        "dense Aeq and Aub (highs-simplex)": ((c, Aeq, beq, Aub, bub, lb, ub), "highs-simplex"),
        # AttributeError: 'coo_matrix' object has no attribute 'indptr'
        "COO Aeq, no Aub (highs-simplex)": ((c, sp.coo_matrix(Aeq), beq, None, None, lb, ub), "highs-simplex"),
        # ValueError: non-broadcastable output operand (np.matrix products)
        "np.matrix Aeq and Aub (highs)": ((c, _matrix(Aeq), beq, _matrix(Aub), bub, lb, ub), "highs"),
        # UFuncTypeError: g = c.copy(); g -= ... on an int64 cost
        "integer cost (highs)": ((c.astype(int), sp.csc_matrix(Aeq), beq, sp.csc_matrix(Aub), bub, lb, ub), "highs"),
        # TypeError: ufunc 'isfinite' not supported (object-dtype bounds pass _bad_data)
        "object-dtype bounds (clarabel)": ((c, sp.csc_matrix(Aeq), beq, sp.csc_matrix(Aub), bub,
                                            lb.astype(object), ub.astype(object)), "clarabel"),
        # ValueError from linprog: b_ub given with A_ub None (ignored by the other paths)
        "bub without Aub (highs)": ((c, sp.csc_matrix(Aeq), beq, None, bub, lb, ub), "highs"),
        # AttributeError: 'list' object has no attribute 'size' (low severity)
        "lists for vectors (highs-simplex)": ((list(c), sp.csc_matrix(Aeq), list(beq), sp.csc_matrix(Aub),
                                               list(bub), list(lb), list(ub)), "highs-simplex"),
    }


# DEFECT (fixed): inputs that _bad_data accepts (they hold only finite numbers) make
# _solve_conic raise a non-package exception from inside a solver path instead of
# either solving (the other paths solve the same data) or returning a status.
@pytest.mark.parametrize("name", list(_fmt_cases()))
def test_accepted_data_never_raises(name):
    lp, solver = _fmt_cases()[name]
    try:
        res = _conic(*lp, solver)
    except Exception as exc:
        pytest.fail(f"{name}: {type(exc).__name__}: {exc}")
    if name.startswith("object-dtype"):
        # not numbers numpy can check: refused by name, before any solver
        assert res["status"] is SolveStatus.NUMERICAL_ERROR
        assert res["raw"] == "lower bounds: not real numbers (dtype object)"
        return
    # the optimum of the same LP as float arrays, by scipy's linprog (dense data): with
    # x0 - x1 <= 0.2 it is (0.6, 0.4, 0), without it (1, 0, 0)
    from scipy.optimize import linprog
    c, Aeq, beq, Aub, bub, lb, ub = lp
    f = lambda v: np.asarray(_dense(v), dtype=float)
    ref = linprog(f(c), A_eq=f(Aeq), b_eq=f(beq),
                  A_ub=None if Aub is None else f(Aub), b_ub=None if Aub is None else f(bub),
                  bounds=np.column_stack([f(lb), f(ub)]), method="highs-ds")
    assert ref.status == 0
    assert res["status"] is SolveStatus.SOLVED, res["raw"]
    np.testing.assert_allclose(res["z"], ref.x, rtol=0, atol=1e-7)
    _assert_solved_means_feasible(res, lp)
