"""Red-team tests of the SCP's subproblem solver and its start (issue 9).

References, none of them the optimizer's code:
* Hill's equations with the exchange forces (``_hill_rhs``, written out here from
  Eq. (1)-(2)) integrated by scipy's DOP853 interval by interval from each returned
  node: the nodes must follow from the returned controls;
* the bounds of the problem themselves (thrust_max per Hill axis, alpha_rate_max times
  the interval), checked on the returned arrays;
* the same problem solved from the package's own straight-line start, which shows the
  problem is feasible (so a failure from a warm start is the method's, not the problem's).
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import momex_opt as mx
from momex_opt.exceptions import InputError
from momex_opt.ocp import ReconfigurationProblem, solve_reconfiguration
from momex_opt.ocp.scp import ScpOptions
from momex_opt.status import SolveStatus

R = 6800e3


def _pair(intervals=20, **kw):
    orb = mx.Orbit(R)
    s = mx.chain_equilibrium_from_positions([1000.0, 100.0], [10.0, -100.0], orb)
    t = mx.chain_equilibrium_from_positions([1000.0, 100.0], [20.0, -200.0], orb)
    dev = np.zeros((2, 6))
    dev[0, 0] = 1.0
    kw.setdefault("min_distance", 5.0)
    return ReconfigurationProblem(s, t, orb.period, intervals=intervals,
                                  initial_deviation=dev, **kw)


def _hill_rhs(n, masses, links):
    def f(t, x, alpha, thrust):
        x = x.reshape(-1, 6)
        r, v = x[:, :3], x[:, 3:]
        a = thrust.copy()
        for l, (i, j) in enumerate(links):
            d = r[i] - r[j]
            push = alpha[l] * d / np.linalg.norm(d)
            a[i] += push / masses[i]
            a[j] -= push / masses[j]
        a[:, 0] += 3 * n * n * r[:, 0] + 2 * n * v[:, 1]
        a[:, 1] += -2 * n * v[:, 0]
        a[:, 2] += -n * n * r[:, 2]
        return np.concatenate([v, a], axis=1).ravel()
    return f


def _worst_defect(sol):
    """Largest position miss of the nodes integrated from the previous node, m."""
    p = sol.problem
    f = _hill_rhs(p.n, np.asarray(p.start.masses, float), np.asarray(p.start.links))
    worst = 0.0
    for k in range(sol.t.size - 1):
        x0 = sol.hill[k].ravel()
        r = solve_ivp(f, (sol.t[k], sol.t[k + 1]), x0, method="DOP853", rtol=1e-12,
                      atol=1e-12, args=(sol.alpha[k], sol.thrust[k]))
        worst = max(worst, float(np.abs(r.y[:, -1].reshape(-1, 6)[:, :3]
                                        - sol.hill[k + 1][:, :3]).max()))
    return worst


@pytest.fixture(scope="module")
def free_solution():
    """The pair without thrust or rate bounds, solved from the straight start."""
    sol = solve_reconfiguration(_pair(), warm_start="straight")
    assert sol.success
    return sol


def test_warm_start_above_thrust_max_is_brought_within_it(free_solution):
    # a warm start from the unbounded problem, whose thrust is 1/0.3 x the new bound:
    # the SCP used to stop at once on that point ("converged", thrust 3.3 x thrust_max)
    tmax = 0.3 * float(np.abs(free_solution.thrust).max())
    p = _pair(thrust_max=tmax)
    sol = solve_reconfiguration(p, warm_start=free_solution)
    assert sol.success, sol.message
    assert np.abs(sol.thrust).max() <= tmax * (1 + 1e-6)
    assert _worst_defect(sol) <= sol.tolerances["dynamics_position_m"]
    # the problem is feasible: the straight start solves it too
    assert solve_reconfiguration(p, warm_start="straight").success


def test_warm_start_above_alpha_rate_max_is_brought_within_it(free_solution):
    # a warm start whose exchange force changes 5x faster than the new alpha_rate_max:
    # the trust region then excluded every point of the rate rows, the radius was cut
    # to 1e-11 and the run ended "subproblem returned infeasible"
    dt = free_solution.problem.dt
    rate = 0.2 * float(np.abs(np.diff(free_solution.alpha, axis=0)).max()) / dt
    p = _pair(alpha_rate_max=rate)
    sol = solve_reconfiguration(p, warm_start=free_solution)
    assert sol.success, sol.message
    assert np.abs(np.diff(sol.alpha, axis=0)).max() <= rate * dt * (1 + 1e-6)
    assert _worst_defect(sol) <= sol.tolerances["dynamics_position_m"]


def test_inconsistent_limits_are_refused_naming_them():
    # penalty_max below penalty: lambda could never be raised (the option was ignored);
    # trust_min at or above trust_radius: the run stopped after one subproblem
    with pytest.raises(InputError, match="penalty_max"):
        ScpOptions.from_dict({"penalty": 1e3, "penalty_max": 1e2})
    with pytest.raises(InputError, match="trust_min"):
        ScpOptions.from_dict({"trust_radius": 1e-3, "trust_min": 1e-2})
    with pytest.raises(InputError, match="trust_min"):
        solve_reconfiguration(_pair(), solver_options={"trust_min": 1.0})


def test_max_iter_bounds_the_subproblems_solved():
    # the certificate solve counted as a subproblem could make the exact stage solve
    # max_iter + 1 subproblems; with the straight start the count is the stage's own
    full = solve_reconfiguration(_pair(12), warm_start="straight")
    assert full.success
    n = full.iterations
    cut = solve_reconfiguration(_pair(12), warm_start="straight",
                                solver_options={"max_iter": n - 1})
    assert cut.iterations <= n - 1
    assert cut.status is SolveStatus.MAX_ITER and not cut.success


class _Highs:
    """A highspy.Highs that misreports: a warm-started solve says kUnknown ("warm"), or
    every solve returns NaN column values with kOptimal ("nan")."""

    def __init__(self, make, mode):
        self._h, self._mode, self._warm = make(), mode, False

    def __getattr__(self, name):
        return getattr(self._h, name)

    def passModel(self, *model):
        self._warm = False
        return self._h.passModel(*model)

    def setBasis(self, basis):
        self._warm = True
        return self._h.setBasis(basis)

    def getModelStatus(self):
        import highspy
        if self._mode == "warm" and self._warm:
            return highspy.HighsModelStatus.kUnknown
        return self._h.getModelStatus()

    def getSolution(self):
        s = self._h.getSolution()
        if self._mode == "nan":
            s.col_value = [float("nan")] * len(s.col_value)
        return s


@pytest.fixture(scope="module")
def reference12():
    sol = solve_reconfiguration(_pair(12), warm_start="straight")
    assert sol.success
    return sol


def test_retry_chain_keeps_the_solution_when_every_warm_solve_fails(monkeypatch, reference12):
    # each warm-started solve "fails": the cold re-solve must give the same iterates,
    # so the same optimum as the unpatched run (a vertex: equal to rounding)
    from momex_opt.ocp import scp
    make = scp._new_highs
    monkeypatch.setattr(scp, "_new_highs", lambda: _Highs(make, "warm"))
    sol = solve_reconfiguration(_pair(12), warm_start="straight")
    assert sol.success
    assert abs(sol.objective - reference12.objective) <= 1e-9 * reference12.objective
    assert _worst_defect(sol) <= sol.tolerances["dynamics_position_m"]


def test_nan_solutions_reported_optimal_are_never_solved(monkeypatch):
    from momex_opt.ocp import scp
    make = scp._new_highs
    monkeypatch.setattr(scp, "_new_highs", lambda: _Highs(make, "nan"))
    sol = solve_reconfiguration(_pair(12), warm_start="straight",
                                solver_options={"max_iter": 20})
    assert not sol.success and sol.status is not SolveStatus.SOLVED
    assert np.all(np.isfinite(sol.hill)) and np.all(np.isfinite(sol.thrust))


def test_three_craft_beam_clearance_converges_with_the_simplex():
    orb = mx.Orbit(R)
    s = mx.chain_equilibrium_from_positions([100.0] * 3, [30.0, 0.0, -30.0], orb)
    t = mx.chain_equilibrium_from_positions([100.0] * 3, [60.0, 0.0, -60.0], orb)
    dev = np.zeros((3, 6))
    dev[0, 1] = 3.0
    p = ReconfigurationProblem(s, t, 0.5 * orb.period, intervals=16, initial_deviation=dev,
                               beam_clearance=2.0, min_distance=5.0)
    ref = solve_reconfiguration(p, solver_options={"subsolver": "clarabel"})
    assert ref.success and _worst_defect(ref) <= ref.tolerances["dynamics_position_m"]
    sol = solve_reconfiguration(p)
    assert sol.success, sol.message
    assert abs(sol.objective - ref.objective) <= 1e-3 * ref.objective
