"""Each LP subsolver of the SCP reaches the same optimum and reports its own KKT
evidence (mutation survivors of issue 13, momex_opt.ocp.scp, seventh pass sample: the
scipy interior-point branch of ``_solve_conic`` ran in no test, and Clarabel's primal
residual was reported with the wrong sign unnoticed).

Reference: the default HiGHS dual simplex on the same problem; the recomputed evidence
of each solution (scipy, interval by interval).
"""

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.ocp import ReconfigurationProblem, solve_reconfiguration

ORB = mx.Orbit(6800e3)


@pytest.fixture(scope="module")
def problem():
    a = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORB)
    b = mx.chain_equilibrium([1000.0, 100.0], [220.0], ORB)
    dev = np.zeros((2, 6))
    dev[0, 0] = 1.0
    return ReconfigurationProblem(a, b, 0.5 * ORB.period, intervals=8, initial_deviation=dev,
                                  min_distance=5.0, dynamics="frozen")


@pytest.fixture(scope="module")
def reference(problem):
    return solve_reconfiguration(problem, check=True)


@pytest.mark.parametrize("subsolver", ["highs", "clarabel"])
def test_each_subsolver_reaches_the_simplex_optimum(problem, reference, subsolver):
    sol = solve_reconfiguration(problem, solver_options={"subsolver": subsolver}, check=True)
    assert sol.status.value == "solved"
    # to the convergence tolerance (1e-6 (1 + |J|) nondimensional, ScpOptions.tol)
    assert sol.objective == pytest.approx(reference.objective, rel=1e-5)
    # the KKT residuals of the last subproblem, recomputed from its primal and dual
    # solutions, are those of a solved LP
    assert 0.0 <= sol.kkt["primal"] < 1e-6
    assert 0.0 <= sol.kkt["stationarity"] < 1e-6 * max(1.0, sol.kkt["scale"])
