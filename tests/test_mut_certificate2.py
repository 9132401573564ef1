"""The numeric guards of ``momex_opt.certify.certificate`` (issue 13, eighth pass).

``verify()`` rests on a few helpers whose whole point is behaviour at the edges of
floating point: norms that neither overflow nor underflow (exact power-of-two
prescaling), a normalization of P by an exact power of two, an overflow guard at a
stated limit, a symmetry test at a stated relative tolerance, a floor on tiny entries.
The certify suite exercises them only with well-scaled matrices, where a wrong exponent
sign or a loosened comparison changes nothing. References: ``math.hypot`` (a correctly
rounded Euclidean norm that cannot overflow), plain numpy on rescaled copies, and the
documented thresholds, each probed on both sides.
"""

import math

import numpy as np
import pytest

from momex_opt.certify import CertificateError
from momex_opt.certify.certificate import (EPS, OVERFLOW_LIMIT, TINY, _finite_margins, _gamma,
                                           _no_tiny, _norm, _norms, _overflow_guard,
                                           _pow2_normalize, _sym_check)

RNG = np.random.default_rng(20261217)
X0 = RNG.normal(size=(4, 4))


# ------------------------------------------------------------------ norms
@pytest.mark.parametrize("e", [-1000, -600, 0, 600, 1000])
def test_norm_neither_overflows_nor_underflows(e):
    X = X0 * 2.0 ** e
    ref = math.hypot(*X.ravel())
    assert math.isfinite(ref) and ref > 0
    assert _norm(X) == pytest.approx(ref, rel=4 * EPS)
    # the spectral norm scales exactly with a power of two
    assert _norm(X, 2) == pytest.approx(np.linalg.norm(X0, 2) * 2.0 ** e, rel=8 * EPS)
    # the naive norm does fail there: the test is not vacuous
    if abs(e) >= 600:
        with np.errstate(over="ignore", under="ignore"):
            naive = np.sqrt(np.sum(X * X))
        assert naive == 0.0 or not math.isfinite(naive)


def test_norm_is_numpy_exactly_in_range_and_handles_edge_inputs():
    for X in (X0, X0[:1], 3.0 * X0 + 1.0):
        # prescaling by a power of two is exact: bit for bit numpy's norm
        assert _norm(X) == np.linalg.norm(X)
        assert _norm(X, 2) == np.linalg.norm(X, 2)
    assert _norm([[1, 2], [2, 1]]) == math.hypot(1, 2, 2, 1)    # lists of ints
    assert _norm(np.zeros((0, 3))) == 0.0
    assert _norm(np.zeros((2, 2))) == 0.0
    assert _norm(np.array([[1.0, np.inf]])) == math.inf
    assert math.isnan(_norm(np.array([[1.0, np.nan]])))
    # entries below 1: the prescale is up, not pinned at 1
    small = X0 * 2.0 ** -1000
    assert _norm(small) == pytest.approx(math.hypot(*small.ravel()), rel=4 * EPS)


def test_norms_of_a_stack_with_every_scale():
    scales = [2.0 ** 1000, 2.0 ** -1000, 0.0, 1.0, 0.5]
    S = np.stack([X0 * s for s in scales])
    got = _norms(S)
    assert got.shape == (len(scales),)
    for g, X in zip(got, S):
        assert g == pytest.approx(math.hypot(*X.ravel()), rel=4 * EPS, abs=0.0)
    # in range: bit for bit numpy's per-matrix norm (the prescale is an exact power of 2)
    R = RNG.normal(size=(50, 3, 3)) * RNG.uniform(0.1, 10.0, size=(50, 1, 1))
    np.testing.assert_array_equal(_norms(R), np.linalg.norm(R, axis=(1, 2)))


# ------------------------------------------------------------------ P normalization
@pytest.mark.parametrize("e", [-1000, -3, 0, 7, 1000])
def test_pow2_normalize_scales_by_an_exact_power_of_two(e):
    P = (X0 @ X0.T + np.eye(4)) * 2.0 ** e
    Q = _pow2_normalize(P)
    ratio = Q / P
    assert np.all(ratio == ratio.flat[0])
    m, k = np.frexp(ratio.flat[0])
    assert m == 0.5                                  # a power of two
    assert 2 ** -0.5 <= _norm(Q) <= 2 ** 0.5          # to norm ~1 (round of log2)


@pytest.mark.parametrize("P", [np.zeros((2, 2)), np.array([[np.inf, 0], [0, 1.0]]),
                               np.array([[np.nan, 0], [0, 1.0]]), np.array([[5e-324, 0], [0, 0]])])
def test_pow2_normalize_refuses_zero_nonfinite_and_subnormal(P):
    with pytest.raises(CertificateError, match=r"^P is zero, subnormal or not finite$"):
        _pow2_normalize(P)


# ------------------------------------------------------------------ overflow guard
def test_overflow_guard_at_its_limit():
    A = np.diag([1.0, 0.0])                # m = 2, max|A| = 1
    P = np.diag([OVERFLOW_LIMIT / 4, 0.0])
    _overflow_guard("x", A, P, 1.0)        # 2 (1 + 1) L/4 = L: accepted (<=)
    _overflow_guard("x", A, 2 * P)         # 2 (1 + 0) L/2 = L: sigma defaults to 0
    with pytest.raises(CertificateError) as e:
        _overflow_guard("closed loop 3", A, np.nextafter(2 * P, np.inf))
    assert str(e.value).startswith("closed loop 3: entries too large: m (max|A| + |sigma t0|) "
                                   "max|P| = 1.000e+300 > 1e+300 (nondimensional")
    with pytest.raises(CertificateError):
        _overflow_guard("x", A, P, -1.0 - 1e-15)       # |sigma|
    # max|A| below 1 counts as itself (no floor at 1)
    _overflow_guard("x", 0.5 * A, 4 * P)   # 2 (0.5) L = L
    with pytest.raises(CertificateError):
        _overflow_guard("x", A, np.diag([np.nan, 0.0]))  # not <= : refused


# ------------------------------------------------------------------ symmetry, tiny entries
def test_sym_check_relative_tolerance_on_both_sides():
    for scale in (1.0, 2.0 ** 500, 2.0 ** -500):
        ok = np.array([[1.0, 1e-12 * (1 - 1e-6)], [0.0, 1.0]]) * scale
        np.testing.assert_array_equal(_sym_check("P", ok), 0.5 * (ok + ok.T))
        bad = np.array([[1.0, 1e-12 * (1 + 1e-6)], [0.0, 1.0]]) * scale
        with pytest.raises(CertificateError, match=r"^P is not symmetric \(max \|X - X\^T\| = "):
            _sym_check("P", bad)
    # all-tiny matrix: the tolerance's floor is the smallest normal number
    t = np.finfo(float).tiny
    with pytest.raises(CertificateError, match="not symmetric"):
        _sym_check("P", np.array([[0.0, 1e-11 * t], [0.0, 0.0]]))


@pytest.mark.parametrize("X, msg", [
    (np.zeros((2, 3)), r"^Q has shape \(2, 3\): must be square$"),
    (np.zeros((2, 2, 2)), r"^Q has shape \(2, 2, 2\): must be square$"),
    (np.zeros(3), r"^Q has shape \(3,\): must be square$"),
    (np.array([[1.0, np.nan], [np.nan, 1.0]]), r"^Q has non-finite entries$"),
    (np.array([[np.inf, 0.0], [0.0, 1.0]]), r"^Q has non-finite entries$"),
])
def test_sym_check_refusals(X, msg):
    with pytest.raises(CertificateError, match=msg):
        _sym_check("Q", X)


def test_no_tiny_floor_on_both_sides():
    _no_tiny("P", [[TINY, 0.0], [0.0, -TINY]])          # at the floor, and zero: accepted
    for v in (TINY * (1 - EPS), -TINY / 2, 5e-324):
        with pytest.raises(CertificateError, match=r"^P has entries below 2\^-900 in magnitude"):
            _no_tiny("P", [[1.0, v]])


def test_gamma_is_highams_bound():
    for k in (1, 3, 100, 10 ** 6):
        assert _gamma(k) == k * EPS / (1 - k * EPS)
    assert _gamma(2) > 2 * EPS


def test_finite_margins_names_every_bad_key_sorted():
    m = {"b": math.inf, "a": math.nan, "c": 1.0, "s": "text"}
    with pytest.raises(CertificateError) as e:
        _finite_margins(m)
    assert str(e.value).startswith("non-finite margins ['a', 'b']: ")
    ok = {"c": 1.0, "s": "text", "k": 3}
    assert _finite_margins(ok) is ok


def test_norms_of_subnormal_matrices_do_not_overflow():
    # the prescale of a subnormal matrix is 2^1074: as a factor it overflowed
    # (OverflowError from _norm, inf * 0 = nan from _norms)
    X = np.array([[5e-324, 0.0], [0.0, 1e-310]])
    assert _norm(X) == math.hypot(5e-324, 1e-310)
    np.testing.assert_array_equal(_norms(X[None]), [math.hypot(5e-324, 1e-310)])
