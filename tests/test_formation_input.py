"""Input checks of the formation builders that mutation testing found unpinned (issue 13):
each refusal names its field, and the boundary cases on both sides are accepted or
refused as documented. References: Eq. (9), Eq. (10) and Eq. (15) typed here."""

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.exceptions import DimensionError, InputError

from conftest import mean_motion

LEO = mx.Orbit(radius=6800e3)


def _refused(call, exc, field, msg):
    with pytest.raises(exc, match=msg) as err:
        call()
    assert err.value.field == field, msg


def test_center_of_mass_position_values_and_bounds():
    # Eq. (15): z_k = -(sum_{j != k} m_j z_j) / m_k, for the first, a middle and the last
    m = [300.0, 80.0, 150.0]
    z = [4.0, -1.0, 7.0]
    for k, want in ((0, -(80 * -1.0 + 150 * 7.0) / 300), (1, -(300 * 4.0 + 150 * 7.0) / 80),
                    (2, -(300 * 4.0 + 80 * -1.0) / 150)):
        got = mx.center_of_mass_position(m, z, k)
        assert got.dtype == np.float64
        assert got[k] == pytest.approx(want, rel=1e-15)
        np.testing.assert_array_equal(np.delete(got, k), np.delete(z, k))
    # integer input is computed in floating point (Eq. 9 for a pair: z2 = -m1 z1 / m2)
    assert mx.center_of_mass_position([3, 2], [1, 0], 1)[1] == -1.5
    # the entry at index is ignored, even when it is not a number
    assert mx.center_of_mass_position([1.0, 1.0], [2.0, np.nan], 1)[1] == -2.0


def test_center_of_mass_position_refusals():
    m = [1.0, 2.0, 3.0]
    _refused(lambda: mx.center_of_mass_position(m, [1.0, 2.0, 3.0], 3), InputError, "index",
             r"^index = 3: must be in 0\.\.2$")
    _refused(lambda: mx.center_of_mass_position(m, [1.0, 2.0, 3.0], -1), InputError, "index",
             r"^index = -1: must be in 0\.\.2$")
    _refused(lambda: mx.center_of_mass_position(m, [1.0, 2.0], 0), DimensionError, "z",
             r"^z has shape \(2,\): expected \(3,\), one per mass$")
    _refused(lambda: mx.center_of_mass_position([[1.0, 2.0]], [[1.0, 2.0]], 0), DimensionError,
             "masses", r"^masses has shape \(1, 2\)")
    _refused(lambda: mx.center_of_mass_position([1.0, -2.0, 3.0], [1.0, 2.0, 3.0], 0), InputError,
             "masses", r"^masses")
    _refused(lambda: mx.center_of_mass_position([1.0, 0.0, 3.0], [1.0, 2.0, 3.0], 0), InputError,
             "masses", r"^masses")
    _refused(lambda: mx.center_of_mass_position(m, [1.0, np.inf, 3.0], 0), InputError, "z",
             r"^z")
    # index 0 and index N - 1 are inside the range
    assert mx.center_of_mass_position(m, [0.0, 1.0, 1.0], 0)[0] == pytest.approx(-5.0)
    assert mx.center_of_mass_position(m, [1.0, 1.0, 0.0], 2)[2] == pytest.approx(-1.0)


def test_dispersed_pairs_values():
    # Eq. (9) lower mass and Eq. (10) alpha = m_u n^2 z_u, pair by pair; a scalar
    # masses_upper is broadcast
    n2 = mean_motion(6800e3) ** 2
    y, zu, zl = [0.0, 50.0], [10.0, 5.0], [-100.0, -20.0]
    eq = mx.dispersed_pairs(y, zu, zl, 1000.0, LEO)
    np.testing.assert_allclose(eq.masses, [1000.0, 100.0, 1000.0, 250.0], rtol=1e-15)
    np.testing.assert_allclose(eq.alpha, [1000 * n2 * 10.0, 1000 * n2 * 5.0], rtol=1e-9)
    np.testing.assert_array_equal(eq.positions[:, 1], [0.0, 0.0, 50.0, 50.0])
    eq2 = mx.dispersed_pairs(y, zu, zl, [1000.0, 1000.0], LEO, masses_lower=[100.0, 250.0])
    np.testing.assert_array_equal(eq2.masses, eq.masses)


def test_dispersed_pairs_refusals():
    y, zu, zl = [0.0, 50.0], [10.0, 5.0], [-100.0, -20.0]
    cases = [
        (lambda: mx.dispersed_pairs([[0.0, 50.0]], zu, zl, 1.0, LEO), DimensionError, "y",
         r"^y has shape \(1, 2\)"),
        (lambda: mx.dispersed_pairs(y, [10.0], zl, 1.0, LEO), DimensionError, "z_upper",
         r"^z_upper has shape \(1,\)"),
        (lambda: mx.dispersed_pairs(y, zu, [-1.0, -2.0, -3.0], 1.0, LEO), DimensionError, "z_lower",
         r"^z_lower has shape \(3,\)"),
        (lambda: mx.dispersed_pairs(y, zu, zl, [1.0, 2.0, 3.0], LEO), DimensionError,
         "masses_upper", r"^masses_upper has shape \(3,\)"),
        (lambda: mx.dispersed_pairs(y, zu, zl, -1.0, LEO), InputError, "masses_upper",
         r"^masses_upper"),
        (lambda: mx.dispersed_pairs(y, zu, zl, 0.0, LEO), InputError, "masses_upper",
         r"^masses_upper"),
        (lambda: mx.dispersed_pairs(y, zu, zl, 1.0, LEO, masses_lower=[1.0, 2.0, 3.0]),
         DimensionError, "masses_lower", r"^masses_lower has shape \(3,\)"),
        (lambda: mx.dispersed_pairs(y, zu, zl, 1.0, LEO, masses_lower=0.0), InputError,
         "masses_lower", r"^masses_lower"),
        (lambda: mx.dispersed_pairs(y, [10.0, 0.0], zl, 1.0, LEO), InputError, "z_upper[1]",
         r"^z_upper\[1\] = 0\.0 m: upper satellites must have z > 0$"),
        (lambda: mx.dispersed_pairs(y, zu, [-1.0, 0.0], 1.0, LEO), InputError, "z_lower[1]",
         r"^z_lower\[1\] = 0\.0 m: lower satellites must have z < 0$"),
    ]
    for call, exc, field, msg in cases:
        _refused(call, exc, field, msg)
