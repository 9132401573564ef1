"""Mutation survivors of momex_opt.mpc (issue 13): what the MPC tests did not pin down.

Each test asserts against an independent reference: a figure derived here (a median or
a percentile by hand, an OSQP setting's documented range on both sides of its bound,
a model matrix from ``scipy.linalg.expm``), or the exact message and field of a
refusal.
"""

import json
import math

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.mpc import MPCLog

ORBIT = mx.Orbit(radius=6800e3)
#: Eq. (45): m = (1000, 100) kg, z* = (10, -100) m, y* = 10 m
PAIR = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)
DT = 60.0


# ---------------------------------------------------------------------- log.py
def _log():
    log = MPCLog()
    rows = [(0.0, 0.004, "solved", 12, False, 1.5, "mpc"),
            (60.0, 0.001, "max_iter", 4000, True, math.nan, "shift"),
            (120.0, 0.003, "solved", None, False, 0.5, "mpc"),
            (180.0, 0.010, "solved", 30, False, 0.25, "mpc")]
    for t, st, status, it, fb, obj, act in rows:
        log.append(t=t, solve_time=st, status=status, iterations=it, fallback=fb,
                   objective=obj, action=act)
    return log


def test_log_summary_figures_derived_by_hand():
    s = _log().summary()
    assert s["steps"] == 4 and s["fallbacks"] == 1
    assert s["status_counts"] == {"solved": 3, "max_iter": 1}
    # solve times sorted: 0.001 0.003 0.004 0.010; median = (0.003 + 0.004) / 2
    assert s["solve_time_median_s"] == pytest.approx(0.0035, rel=1e-12)
    # p99 by linear interpolation at rank 0.99 (n - 1) = 2.97 between 0.004 and 0.010
    assert s["solve_time_p99_s"] == pytest.approx(0.004 + 0.97 * 0.006, rel=1e-12)
    # iterations of the steps that report them: 12, 4000, 30 -> median 30
    assert s["iterations_median"] == 30.0


def test_empty_log_summary_has_no_figures():
    s = MPCLog().summary()
    assert s == {"steps": 0, "fallbacks": 0, "status_counts": {},
                 "solve_time_median_s": None, "solve_time_p99_s": None,
                 "iterations_median": None}
    assert len(MPCLog()) == 0 and repr(MPCLog()) == "<MPCLog steps=0 fallbacks=0>"


def test_log_repr_str_and_arrays():
    log = _log()
    assert len(log) == 4
    assert repr(log) == "<MPCLog steps=4 fallbacks=1>"
    assert json.loads(str(log)) == json.loads(json.dumps(log.summary()))
    assert str(log).startswith("{\n  ")                     # indented JSON text
    arr = log.as_arrays()
    np.testing.assert_array_equal(arr["t"], [0.0, 60.0, 120.0, 180.0])
    np.testing.assert_array_equal(arr["fallback"], [False, True, False, False])
    assert list(arr["action"]) == ["mpc", "shift", "mpc", "mpc"]
    assert all(a.shape == (4,) for a in arr.values())


def test_log_is_a_registered_result_log_type():
    from momex_opt.sim import io
    assert io.LOG_TYPES["MPCLog"] is MPCLog
    back = io.loads(io.dumps(_log()))
    assert type(back) is MPCLog and back.status == _log().status
    assert back.iterations == [12, 4000, None, 30]

