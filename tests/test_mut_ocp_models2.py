"""The symbols of the optimizer's CasADi functions are named after their inputs (mutation
survivors of issue 13, momex_opt.ocp.models): ``x`` and ``u`` are what CasADi prints in
expressions, error messages and generated code (``x_0``, ``u_3``), the layout the module
docstring names.
"""

import casadi as ca
import pytest

from momex_opt.ocp import ReconfigurationProblem
from momex_opt.ocp import models
from momex_opt.ocp.models import Scaling

from test_mut_ocp_models import LONG, SHORT


@pytest.mark.parametrize("dyn", ["hill", "frozen"])
def test_casadi_symbols_are_x_and_u(dyn):
    p = ReconfigurationProblem(SHORT, LONG, 3000.0, intervals=2, dynamics=dyn)
    f = models.rhs_function(p, Scaling.of(p))
    F = models.interval_function(f, 0.1, 2)
    for fun in (f, F):
        x, u = fun.sx_in(0), fun.sx_in(1)
        assert (x.shape, u.shape) == ((12, 1), (7, 1))     # 6N states, L + 3N controls
        assert [x[k].name() for k in range(12)] == [f"x_{k}" for k in range(12)]
        assert [u[k].name() for k in range(7)] == [f"u_{k}" for k in range(7)]
    # what a user sees printing the expression: the velocity of satellite 1 is x_3
    assert str(f(fun.sx_in(0), fun.sx_in(1))[0]) == "x_3"
    assert isinstance(f.sx_out(0), ca.SX)
