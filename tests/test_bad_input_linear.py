"""Bad input to the linear models.

Each case asserts the exception type, the field it names, and the rule in the message
(issue 8, "Bad input across the API and CLI").
"""

import numpy as np
import pytest

import momex_opt as mx

ORBIT = mx.Orbit(radius=6800e3)


def test_discretize_overflow_is_an_error():
    # the open-loop in-plane model grows as exp(1.12 n t) (Eq. 27 roots): at dt = 1e12 s
    # exp(rate dt) overflows; before, discretize returned NaN matrices
    sys_ = mx.inplane_model(mx.chain_equilibrium([1000.0, 100.0], [110.0], ORBIT))
    with pytest.raises(mx.InputError, match=r"dt = 1e\+12 s: the zero-order-hold model "
                       r"overflows") as e:
        mx.discretize(sys_, 1e12)
    assert e.value.field == "dt"
    assert np.all(np.isfinite(mx.discretize(sys_, 60.0).A))
