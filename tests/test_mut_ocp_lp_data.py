"""The subproblem layer's data check, ``scp._lp_data`` (through ``scp._solve_conic``),
piece by piece: each block's refusal by name, the sizes, the bounds of the values HiGHS
takes, and what the solvers are handed (mutation pass 14).

References: the small LP of ``tests/test_ocp_subsolver.py`` solved by hand
(min -x - 2y, x + y <= 4, x - y = 1, 0 <= x, y <= 3: the vertex (2.5, 1.5)), and the
limits HiGHS documents (``infinite_bound`` / ``infinite_cost`` 1e20,
``large_matrix_value`` 1e15).
"""

import numpy as np
import pytest
import scipy.sparse as sp

from momex_opt.ocp import scp
from momex_opt.status import SolveStatus

VERTEX = [2.5, 1.5]


class _Tr:
    """Stands in for a transcription (keeps the HiGHS object and basis)."""


def _lp():
    c = np.array([-1.0, -2.0])
    Aeq = sp.csc_matrix(np.array([[1.0, -1.0]]))
    Aub = sp.csc_matrix(np.array([[1.0, 1.0]]))
    return [c, Aeq, np.array([1.0]), Aub, np.array([4.0]), np.zeros(2), np.full(2, 3.0)]


def _conic(lp, solver="highs-simplex"):
    return scp._solve_conic(*lp, None, solver, None, _Tr())


NAMES = ["cost", "equality matrix", "equality right-hand side", "inequality matrix",
         "inequality right-hand side", "lower bounds", "upper bounds"]


@pytest.mark.parametrize("k", range(7), ids=NAMES)
def test_each_block_of_objects_is_refused_by_name(k):
    lp = _lp()
    x = lp[k]
    lp[k] = (x.toarray() if sp.issparse(x) else x).astype(object)
    out = _conic(lp)
    assert out["status"] is SolveStatus.NUMERICAL_ERROR and out["iterations"] == 0
    assert out["raw"] == f"{NAMES[k]}: not real numbers (dtype object)"
    assert np.isnan(out["z"]).all() and out["z"].shape == (2,)


@pytest.mark.parametrize("k", [1, 3], ids=["equality matrix", "inequality matrix"])
def test_a_complex_sparse_matrix_is_refused_by_name(k):
    lp = _lp()
    lp[k] = sp.csc_matrix(lp[k].toarray().astype(complex))
    out = _conic(lp)
    assert out["raw"] == f"{NAMES[k]}: not real numbers (dtype complex128)"


@pytest.mark.parametrize("k,expected", [(2, 1), (4, 1), (5, 2), (6, 2)],
                         ids=["equality right-hand side", "inequality right-hand side",
                              "lower bounds", "upper bounds"])
def test_a_vector_of_the_wrong_size_is_refused_by_name(k, expected):
    lp = _lp()
    lp[k] = np.concatenate([lp[k], [0.0]])
    out = _conic(lp)
    assert out["status"] is SolveStatus.NUMERICAL_ERROR
    assert out["raw"] == f"{NAMES[k]}: {expected + 1} values, expected {expected}"


@pytest.mark.parametrize("k", [1, 3], ids=["equality matrix", "inequality matrix"])
def test_a_matrix_of_the_wrong_width_is_refused_by_name(k):
    lp = _lp()
    lp[k] = sp.csc_matrix(np.array([[1.0, 1.0, 1.0]]))
    out = _conic(lp)
    assert out["raw"] == f"{NAMES[k]}: 3 columns, expected 2"


def test_a_dense_array_that_is_not_a_matrix_is_refused():
    lp = _lp()
    lp[1] = np.array([1.0, -1.0])
    assert _conic(lp)["raw"] == "equality matrix: not a matrix (shape (2,))"


def test_no_equality_rows_at_all():
    # Aeq None (and beq with it): only x + y <= 4 and the box; by hand y = 3, x = 1
    lp = _lp()
    lp[1], lp[2] = None, None
    for solver in ("highs-simplex", "highs", "clarabel"):
        out = _conic(lp, solver)
        assert out["status"] is SolveStatus.SOLVED
        np.testing.assert_allclose(out["z"], [1.0, 3.0], rtol=0, atol=1e-7)


def test_a_row_shaped_cost_and_integer_data_are_read_as_floats():
    # a (1, 2) cost, integer matrices, vectors as lists: the same LP, the same vertex
    lp = _lp()
    lp[0] = np.array([[-1, -2]])
    lp[1] = sp.csc_matrix(np.array([[1, -1]]))
    lp[3] = np.array([[1, 1]])
    lp[2], lp[4] = [1], [4]
    for solver in ("highs-simplex", "highs", "clarabel"):
        out = _conic(lp, solver)
        assert out["status"] is SolveStatus.SOLVED
        assert out["z"].dtype == np.float64
        np.testing.assert_allclose(out["z"], VERTEX, rtol=0, atol=1e-7)


def test_the_callers_matrix_is_not_changed():
    # duplicates and unsorted indices are summed in a copy; the caller's arrays stay
    A = sp.csc_matrix((np.array([0.25, 0.75, -1.0]), np.array([0, 0, 0]),
                       np.array([0, 2, 3])), shape=(1, 2))
    data, indices = A.data.copy(), A.indices.copy()
    lp = _lp()
    lp[1] = A                                          # x - y = 1, 0.25 + 0.75 summed
    out = _conic(lp)
    np.testing.assert_allclose(out["z"], VERTEX, rtol=0, atol=1e-14)
    assert np.array_equal(A.data, data) and np.array_equal(A.indices, indices)
    assert A.nnz == 3 and not A.has_canonical_format


@pytest.mark.parametrize("k", [0, 2, 4, 5, 6], ids=["cost", "equality right-hand side",
                                                   "inequality right-hand side",
                                                   "lower bounds", "upper bounds"])
def test_values_from_highs_infinity_on_are_refused(k):
    # 1e20 itself is HiGHS's infinity; the float just below it is a value
    lp = _lp()
    sign = -1.0 if k in (0, 5) else 1.0
    lp[k] = lp[k].copy()
    lp[k][0] = sign * 1e20
    assert _conic(lp)["raw"] == f"non-finite subproblem data: {NAMES[k]}"
    lp[k][0] = sign * np.nextafter(1e20, 0.0)
    assert not _conic(lp)["raw"].startswith("non-finite")


@pytest.mark.parametrize("k", [1, 3], ids=["equality matrix", "inequality matrix"])
def test_matrix_entries_up_to_highs_large_value(k):
    # 1e15 is the largest entry HiGHS takes, the next float is refused
    lp = _lp()
    lp[k] = lp[k].copy()
    lp[k].data[0] = 1e15
    assert not _conic(lp)["raw"].startswith("non-finite")
    lp[k].data[0] = np.nextafter(1e15, np.inf)
    assert _conic(lp)["raw"] == f"non-finite subproblem data: {NAMES[k]}"


def test_highspy_point_is_float_whatever_the_bounds():
    # called directly (not through _solve_conic): integer bounds, a float point
    lp = _lp()
    lp[5], lp[6] = np.array([0, 0]), np.array([3, 3])
    out = scp._solve_highspy(*lp, _Tr(), 0.0)
    assert out["z"].dtype == np.float64
    np.testing.assert_allclose(out["z"], VERTEX, rtol=0, atol=1e-14)


@pytest.mark.parametrize("side", ["lower", "upper"])
def test_a_refit_outside_one_bound_is_not_taken(monkeypatch, side):
    # the refit moves along the equality row's null direction (1, 1), so it meets the
    # rows, and leaves a column's lower bound (y = -0.5) or upper bound (x = 4, with
    # the inequality moved out of the way: vertex (3, 2)); HiGHS's point, inside, is kept
    lp = _lp()
    if side == "lower":
        off = np.array([-2.0, -2.0])
    else:
        off = np.array([1.0, 1.0])
        lp[4] = np.array([10.0])
    seen = {}

    def refit(A, rl, ru, z, basis, basic=None):
        seen["z"] = z.copy()
        return z + off

    monkeypatch.setattr(scp, "_refine_basic", refit)
    out = scp._solve_highspy(*lp, _Tr(), 0.0)
    np.testing.assert_array_equal(out["z"], seen["z"])
    assert out["status"] is SolveStatus.SOLVED


def test_a_refit_above_an_upper_bound_is_not_a_solution():
    # HiGHS drops the -1e-13 entry (below small_matrix_value) and answers x = 1,
    # y = 2e13; the refit with the true row x - 1e-13 y = 1 gives x = 3, above x <= 1,
    # and HiGHS's own point misses the row by as much: neither is a solution
    c = np.array([0.0, -1.0])
    out = scp._solve_highspy(c, sp.csc_matrix(np.array([[1.0, -1e-13]])), np.array([1.0]),
                             None, None, np.zeros(2), np.array([1.0, 2e13]), _Tr(), 0.0)
    assert out["status"] is SolveStatus.NUMERICAL_ERROR
    assert out["kkt"]["primal"] == pytest.approx(2.0, rel=1e-9)
    assert out["raw"].endswith("misses the LP's rows or column bounds by 2")
