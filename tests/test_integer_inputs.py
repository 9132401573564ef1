"""Counts given by users: Python and numpy integers are counts, and the number checked is
the number stored; bools, ``np.bool_`` and ``np.timedelta64`` (a numpy integer subclass)
are refused with the field's own message (red team 2026-12-17: a timedelta slipped past
``isinstance(v, np.integer)`` and escaped as a bare TypeError or UFuncTypeError)."""

import enum
import math

import numpy as np
import pytest

import momex_opt as mx
from momex_opt._validate import integer_value
from momex_opt.campaign.result import wilson_interval
from momex_opt.mpc import MPCController
from momex_opt.ocp import ReconfigurationProblem

ORB = mx.Orbit(6800e3)
PAIR = mx.chain_equilibrium_from_positions([1000.0, 100.0], [10.0, -100.0], ORB)
PAIR2 = mx.chain_equilibrium_from_positions([1000.0, 100.0], [20.0, -200.0], ORB)
PERIOD = ORB.period


class _Color(enum.IntEnum):
    RED = 4


class _Liar(int):
    """An int whose int() lies: the count is read through __index__ (the value itself)."""

    def __int__(self):
        return 0


class _NeverLess(int):
    def __lt__(self, other):
        return False


@pytest.mark.parametrize("v, want", [(3, 3), (np.int64(3), 3), (np.uint8(255), 255),
                                     (np.uint64(2**64 - 1), 2**64 - 1), (_Color.RED, 4),
                                     (_Liar(5), 5), (_NeverLess(0), 0), (10**400, 10**400)])
def test_integers_are_read_once_as_int(v, want):
    got = integer_value(v)
    assert got == want and type(got) is int


@pytest.mark.parametrize("v", [True, False, np.bool_(True), np.timedelta64(5, "s"),
                               np.timedelta64("NaT"), 3.0, np.float64(3.0), "3", None,
                               np.array(3), np.array([3]), 3 + 0j, np.datetime64(1, "s")])
def test_non_integers_are_none(v):
    assert integer_value(v) is None


def test_intervals():
    p = ReconfigurationProblem(PAIR, PAIR2, PERIOD, intervals=_Liar(6))
    assert p.intervals == 6 and type(p.intervals) is int
    for bad in (np.timedelta64(4, "s"), np.bool_(True)):
        with pytest.raises(mx.InputError) as e:
            ReconfigurationProblem(PAIR, PAIR2, PERIOD, intervals=bad)
        assert e.value.field == "intervals" and "must be an integer" in str(e.value)


def test_mpc_horizon():
    ctrl = MPCController(PAIR, 60.0, horizon=np.int64(3))
    assert ctrl.horizon == 3 and type(ctrl.horizon) is int
    with pytest.raises(mx.InputError) as e:
        MPCController(PAIR, 60.0, horizon=np.timedelta64(2, "s"))
    assert e.value.field == "horizon"
    assert str(e.value) == f"horizon = {np.timedelta64(2, 's')!r}: must be an integer >= 1"


def test_paper_gain_bound_n():
    n = ORB.n
    assert mx.paper_gain_bound(np.int64(5), n) == mx.paper_gain_bound(5, n) == pytest.approx(
        13.0 * n * n, rel=1e-15)                                        # Eq. (38)
    with pytest.raises(mx.InputError) as e:
        mx.paper_gain_bound(np.timedelta64(5, "s"), n)
    assert e.value.field == "N"


def test_wilson_counts():
    assert wilson_interval(np.int64(3), np.int64(10)) == wilson_interval(3, 10)
    with pytest.raises(mx.InputError) as e:
        wilson_interval(np.timedelta64(3, "s"), 10)
    assert e.value.field == "k"


def test_wilson_numpy_counts_are_not_overflowed():
    # 4 n^2 in int64 overflowed for n = 2**33 and gave (0, 1); counts are Python ints
    assert wilson_interval(np.int64(0), np.int64(2**33)) == wilson_interval(0, 2**33)
    lo, hi = wilson_interval(np.uint64(1), np.uint64(2**40))
    assert (lo, hi) == wilson_interval(1, 2**40) and 0 < lo < hi < 1e-11
    with pytest.raises(mx.InputError) as e:
        wilson_interval(1, 10**400)
    assert e.value.field == "n" and "too large" in str(e.value)


def test_paper_gain_bound_closed_form_for_any_n():
    # 6 - N + sum_{k=3}^{N} k = N (N - 1) / 2 + 3 - ... checked against the sum itself,
    # and a huge N is answered (not summed term by term) or refused when it overflows
    n = ORB.n
    for N in (2, 3, 4, 5, 17, 1000):
        assert mx.paper_gain_bound(N, n) == pytest.approx(
            (6 - N + sum(range(3, N + 1))) * n * n, rel=1e-15)
    assert mx.paper_gain_bound(2**64, n) == pytest.approx((2**64 * (2**64 - 1) / 2 + 3) * n * n,
                                                          rel=1e-12)
    with pytest.raises(mx.InputError) as e:
        mx.paper_gain_bound(10**400, n)
    assert e.value.field == "N" and "too large" in str(e.value)
    assert str(e.value) == ("N = <an integer of 1329 bits>: too large (the bound overflows a "
                            "float)")


def test_mpc_solver_integer_options_are_c_ints():
    from momex_opt.mpc.solvers import C_INT_MAX, check_solver_options
    assert type(check_solver_options({"max_iter": _Liar(5)})["max_iter"]) is int
    assert check_solver_options({"max_iter": _Liar(5)}) == {"max_iter": 5}
    assert check_solver_options({"polish_refine_iter": np.int64(C_INT_MAX)}) == {
        "polish_refine_iter": C_INT_MAX}
    for v in (C_INT_MAX + 1, 2**63, np.uint64(2**64 - 1), 10**400):
        for solver in ("osqp", "casadi"):
            with pytest.raises(mx.InputError) as e:
                check_solver_options({"polish_refine_iter": v}, solver)
            assert f"must be at most {C_INT_MAX} (OSQP stores it in a C int)" in str(e.value)
            assert e.value.field == "solver_options"


def test_draw_inputs_reads_the_sample_once():
    from momex_opt.campaign.draws import draw_inputs
    from test_campaign import small
    c = small(runs=8)
    assert draw_inputs(c, _Liar(5)).sample == 5 == draw_inputs(c, np.int64(5)).sample
    np.testing.assert_array_equal(draw_inputs(c, _Liar(5)).initial, draw_inputs(c, 5).initial)
