"""The MPC model's default input set, its state scales and a state of exact fractions
(mutation survivors of issue 13, momex_opt.mpc.model; the ZOH itself is checked in
tests/test_mut_mpc_model.py).

References: the scales of the module docstring computed here from the pair's length
scale (its largest |coordinate|, 100 m) and n from Kepler's law (conftest): positions in
l, rates in l n, thrust in l n^2; the input count 2N + N of thrust-only control.
"""

from fractions import Fraction

import numpy as np

import momex_opt as mx
from momex_opt.mpc import build_model, state_vector

from conftest import mean_motion

PAIR = mx.chain_equilibrium([1000.0, 100.0], [110.0], mx.Orbit(6800e3), y=10.0)
N_K = mean_motion(6800e3)


def test_default_is_thrust_control_with_the_documented_scales():
    ell = np.abs(PAIR.positions).max()
    assert ell == 100.0 and PAIR.length_scale == ell
    m = build_model(PAIR, 30.0)
    assert m.alpha_control is False and m.ninputs == 3 * 2
    np.testing.assert_allclose(m.Sx, [ell] * 4 + [ell * N_K] * 4 + [ell] * 2 + [ell * N_K] * 2,
                               rtol=1e-12)
    np.testing.assert_allclose(m.Su, [ell * N_K**2] * 6, rtol=1e-12)


def test_a_state_of_exact_fractions_is_read_as_floats():
    third = [[Fraction(k, 3) for k in range(6)], [Fraction(-k, 7) for k in range(6)]]
    x = state_vector(PAIR, third)
    assert x.dtype == np.float64
    np.testing.assert_array_equal(x, state_vector(PAIR, np.array(third, dtype=float)))
