"""Bad input to the stability analysis: a momex_opt InputError naming the field.

Each case asserts the exception type, the field it names, and the rule in the message
(issue 8, "Bad input across the API and CLI").
"""

import math

import numpy as np
import pytest

import momex_opt as mx

ORBIT = mx.Orbit(radius=6800e3)
PAIR = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORBIT)


@pytest.mark.parametrize("call, field, rule", [
    (lambda: mx.critical_gain(PAIR, "rel"), "along_track", "must be one of"),
    (lambda: mx.critical_gain(None), "equilibrium", "must be an Equilibrium"),
    (lambda: mx.stable_gains(PAIR, kd=math.nan), "kd", "must be finite"),
    (lambda: mx.stable_gains(PAIR, kd="1"), "kd", "not strings"),
    (lambda: mx.stable_gains(PAIR, kd=[1.0, 2.0]), "kd", "must be a scalar"),
    (lambda: mx.stability_report(PAIR, kd=True), "kd", "not a boolean"),
    (lambda: mx.paper_gain_bound(2.5, ORBIT.n), "N", "must be an integer >= 2"),
    (lambda: mx.paper_gain_bound(3, -1.0), "n", "must be > 0"),
    (lambda: mx.spectral_abscissa("x"), "A", "not strings"),
    (lambda: mx.spectral_abscissa(np.full((2, 2), np.nan)), "A", "must be finite"),
    (lambda: mx.spectral_abscissa(np.ones((2, 3))), "A", "must be square"),
    (lambda: mx.characteristic_polynomial(PAIR, kp=math.nan), "kp", "must be finite"),
    (lambda: mx.block_polynomial(math.inf, ORBIT.n, 1.0), "lam", "must be finite"),
    (lambda: mx.block_polynomial(0.0, 0.0, 1.0), "n", "must be > 0"),
    (lambda: mx.coupling_eigenvalues(PAIR, select="bad"), "select", "must be 'all' or 'max'"),
    (lambda: mx.coupling_matrix(PAIR, sparse="yes"), "sparse", "must be True or False"),
])
def test_stability_bad_input(call, field, rule):
    with pytest.raises(mx.InputError, match=rule) as e:
        call()
    assert e.value.field == field


def test_block_polynomial_still_matches_its_formula():
    # the checks change nothing for valid input: the closed form of the docstring
    n, kp, kd, lam = 1.1e-3, 5e-6, 2e-4, 1.3e-6
    k = kp - lam
    want = [1.0, 2 * kd, kd * kd + 2 * k + n * n, kd * (2 * k - 3 * n * n), k * (k - 3 * n * n)]
    # same formula, operands grouped differently (3 n^2 vs (3 n) n): a few ulps, and the
    # constant term k (k - 3 n^2) loses ~2 digits to cancellation here
    np.testing.assert_allclose(mx.block_polynomial(lam, n, kp, kd), want, rtol=1e-13)
