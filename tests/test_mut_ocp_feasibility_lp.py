"""The centre-of-mass LP's own answer (mutation survivors of issue 13,
momex_opt.ocp.feasibility._min_inf_norm): a thrust bound far above the need must not
inflate t* (the bound t >= 0 of the program), and an LP that stops at its iteration limit
(linprog status 1) is not a solution, so it proves nothing. The reference t* is the same
program solved by a second solver (cvxpy/Clarabel), written out here.
"""

import types

import cvxpy as cp
import numpy as np
import pytest
import scipy.optimize

from momex_opt import Orbit, chain_equilibrium
from momex_opt.ocp import ReconfigurationProblem
from momex_opt.ocp import feasibility as feas
from momex_opt.status import SolveStatus

ORBIT = Orbit(radius=6800e3)


def problem(K=12, **kw):
    a = chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)
    b = chain_equilibrium([1000.0, 100.0], [220.0], ORBIT, y=10.0)
    dev = np.zeros((2, 6))
    dev[0, 0] = 1.0
    return ReconfigurationProblem(a, b, 0.4 * ORBIT.period, intervals=K,
                                  initial_deviation=dev, **kw)


def clarabel_need(p):
    A, B = feas.com_matrices(p.n, p.dt)
    x0, xf = feas.centre_of_mass_states(p)
    c = cp.Variable((p.intervals, 3))
    x = x0
    for k in range(p.intervals):
        x = A @ x + B @ c[k]
    scale = 1e6
    prob = cp.Problem(cp.Minimize(cp.max(cp.abs(c * scale))), [x == xf])
    prob.solve(solver=cp.CLARABEL)
    assert prob.status == "optimal"
    return prob.value / scale


@pytest.mark.parametrize("factor", [1e2, 1e4])
def test_a_loose_bound_does_not_inflate_the_need(factor):
    need = clarabel_need(problem())
    r = feas.com_thrust_needed(problem(thrust_max=factor * need))
    assert r["status"] is SolveStatus.SOLVED
    assert r["needed"] == pytest.approx(need, rel=1e-6)
    assert feas.infeasibility(problem(thrust_max=factor * need)) is None


def test_an_iteration_limit_proves_nothing(monkeypatch):
    def stopped(*args, **kw):
        nv = len(args[0]) - 1
        return types.SimpleNamespace(status=1, x=np.ones(nv + 1))
    monkeypatch.setattr(scipy.optimize, "linprog", stopped)
    p = problem(thrust_max=1e-12)
    r = feas.com_thrust_needed(p)
    assert r["status"] is SolveStatus.MAX_ITER
    assert r["needed"] is None and r["thrust"] is None
    assert feas.infeasibility(p) is None
