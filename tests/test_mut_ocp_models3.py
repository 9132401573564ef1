"""``rhs_numpy`` takes the thrust as numbers, whatever their dtype (mutation survivors of
issue 13, momex_opt.ocp.models ``rhs_numpy_93`` / ``_96``): an integer thrust array is a
valid (N, 3) array in m/s^2, and the right-hand side must equal that of the same thrust
as floats, for every dynamics. The reference is the float call; the integer call differs
only by dtype.
"""

import numpy as np
import pytest

from momex_opt.ocp import ReconfigurationProblem
from momex_opt.ocp.models import rhs_numpy

from test_mut_ocp_models import LONG, SHORT


@pytest.mark.parametrize("dyn", ["hill", "frozen", "nonlinear"])
def test_integer_thrust_gives_the_float_thrust_right_hand_side(dyn):
    p = ReconfigurationProblem(SHORT, LONG, 3000.0, intervals=2, dynamics=dyn)
    g = rhs_numpy(p)
    y = p.initial_state().ravel() + np.linspace(0.1, 1.2, 12)
    alpha = np.asarray(SHORT.alpha, float)
    th_int = np.array([[1, 0, -2], [0, 3, 1]])        # integer m/s^2 (large, exact)
    ref = g(0.0, y, alpha, th_int.astype(float))
    out = g(0.0, y, alpha, th_int)
    assert out.dtype == np.float64
    np.testing.assert_array_equal(out, ref)
    # the thrust enters the velocity rates one to one (a = F/m + thrust)
    zero = g(0.0, y, alpha, np.zeros((2, 3)))
    np.testing.assert_allclose((ref - zero).reshape(2, 6)[:, 3:], th_int, rtol=1e-12, atol=1e-12)
    # and the caller's array is never written to
    assert th_int.dtype.kind == "i" and th_int[0, 2] == -2
