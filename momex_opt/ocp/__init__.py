"""Minimum-propellant reconfiguration: trajectory optimization with the exchange force free.

:class:`ReconfigurationProblem` states the manoeuvre (checked before any solver runs),
:func:`solve_reconfiguration` solves it by sequential convex programming on the exact
model (:mod:`~momex_opt.ocp.scp`, CasADi Jacobians, HiGHS/Clarabel subproblems), and
returns a :class:`ReconfigurationSolution` whose violations, objective and delta-v are
recomputed by integrating the controls with scipy (:mod:`~momex_opt.ocp.evidence`).
:func:`~momex_opt.ocp.lp.frozen_lp` solves the frozen-stiffness linear program in cvxpy
(the convex cross-check).
"""

from .api import ReconfigurationSolution, solve_reconfiguration
from .problem import ReconfigurationProblem
from .replay import ReplayResult, replay

__all__ = ["ReconfigurationProblem", "ReconfigurationSolution", "solve_reconfiguration",
           "ReplayResult", "replay"]
