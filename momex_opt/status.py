"""One status vocabulary for every optimizer momex_opt runs.

IPOPT, OSQP, HiGHS, Clarabel and cvxpy each name their outcomes differently
(``"Solve_Succeeded"``, ``"solved"``, ``kOptimal``, ``Solved``, ``"optimal"``). Results of
:mod:`momex_opt.ocp` and :mod:`momex_opt.mpc` carry a :class:`SolveStatus` instead, with
the solver's own word kept beside it in the message, so that a user (or a campaign)
tests one thing: ``status is SolveStatus.SOLVED``.

Only :attr:`SolveStatus.SOLVED` is a solution. ``SOLVED_INACCURATE`` (a solver that
stopped at reduced accuracy) is reported, never applied or returned as a solution.
"""

import enum


class SolveStatus(enum.Enum):
    """Outcome of an optimization, in one vocabulary across solvers."""

    #: Converged to the requested tolerances.
    SOLVED = "solved"
    #: Stopped at reduced accuracy (not a solution).
    SOLVED_INACCURATE = "solved_inaccurate"
    #: Iteration limit reached before convergence.
    MAX_ITER = "max_iter"
    #: Time limit reached before convergence.
    TIME_LIMIT = "time_limit"
    #: The problem (or a subproblem) has no feasible point.
    INFEASIBLE = "infeasible"
    #: The objective is unbounded below.
    UNBOUNDED = "unbounded"
    #: The solver failed numerically (NaN, singular system, restoration failure).
    NUMERICAL_ERROR = "numerical_error"
    #: An outer iteration (e.g. sequential convex programming) stopped without converging.
    NOT_CONVERGED = "not_converged"
    #: Interrupted by the user or a callback.
    INTERRUPTED = "interrupted"
    #: The solver returned something not recognized here.
    UNKNOWN = "unknown"

    @property
    def ok(self):
        """True only for :attr:`SOLVED`."""
        return self is SolveStatus.SOLVED


_IPOPT = {
    "Solve_Succeeded": SolveStatus.SOLVED,
    "Solved_To_Acceptable_Level": SolveStatus.SOLVED_INACCURATE,
    "Maximum_Iterations_Exceeded": SolveStatus.MAX_ITER,
    "Maximum_CpuTime_Exceeded": SolveStatus.TIME_LIMIT,
    "Maximum_WallTime_Exceeded": SolveStatus.TIME_LIMIT,
    "Infeasible_Problem_Detected": SolveStatus.INFEASIBLE,
    "Diverging_Iterates": SolveStatus.UNBOUNDED,
    "Restoration_Failed": SolveStatus.NUMERICAL_ERROR,
    "Error_In_Step_Computation": SolveStatus.NUMERICAL_ERROR,
    "Invalid_Number_Detected": SolveStatus.NUMERICAL_ERROR,
    "Not_Enough_Degrees_Of_Freedom": SolveStatus.INFEASIBLE,
    "User_Requested_Stop": SolveStatus.INTERRUPTED,
    "Search_Direction_Becomes_Too_Small": SolveStatus.NUMERICAL_ERROR,
    "Feasible_Point_Found": SolveStatus.SOLVED_INACCURATE,
}

_OSQP = {
    "solved": SolveStatus.SOLVED,
    "solved inaccurate": SolveStatus.SOLVED_INACCURATE,
    "solved_inaccurate": SolveStatus.SOLVED_INACCURATE,
    "maximum iterations reached": SolveStatus.MAX_ITER,
    "max_iter_reached": SolveStatus.MAX_ITER,
    "run time limit reached": SolveStatus.TIME_LIMIT,
    "time_limit_reached": SolveStatus.TIME_LIMIT,
    "primal infeasible": SolveStatus.INFEASIBLE,
    "primal_infeasible": SolveStatus.INFEASIBLE,
    "primal infeasible inaccurate": SolveStatus.INFEASIBLE,
    "primal_infeasible_inaccurate": SolveStatus.INFEASIBLE,
    "dual infeasible": SolveStatus.UNBOUNDED,
    "dual_infeasible": SolveStatus.UNBOUNDED,
    "dual infeasible inaccurate": SolveStatus.UNBOUNDED,
    "dual_infeasible_inaccurate": SolveStatus.UNBOUNDED,
    "interrupted": SolveStatus.INTERRUPTED,
    "non_convex": SolveStatus.NUMERICAL_ERROR,
    "problem non convex": SolveStatus.NUMERICAL_ERROR,
    "unsolved": SolveStatus.UNKNOWN,
}

_CVXPY = {
    "optimal": SolveStatus.SOLVED,
    "optimal_inaccurate": SolveStatus.SOLVED_INACCURATE,
    "infeasible": SolveStatus.INFEASIBLE,
    "infeasible_inaccurate": SolveStatus.INFEASIBLE,
    "unbounded": SolveStatus.UNBOUNDED,
    "unbounded_inaccurate": SolveStatus.UNBOUNDED,
    "infeasible_or_unbounded": SolveStatus.INFEASIBLE,
    "user_limit": SolveStatus.MAX_ITER,
    "solver_error": SolveStatus.NUMERICAL_ERROR,
}

# scipy.optimize.linprog(method="highs") result.status
_LINPROG = {0: SolveStatus.SOLVED, 1: SolveStatus.MAX_ITER, 2: SolveStatus.INFEASIBLE,
            3: SolveStatus.UNBOUNDED, 4: SolveStatus.NUMERICAL_ERROR}

_CLARABEL = {
    "Solved": SolveStatus.SOLVED,
    "AlmostSolved": SolveStatus.SOLVED_INACCURATE,
    "PrimalInfeasible": SolveStatus.INFEASIBLE,
    "AlmostPrimalInfeasible": SolveStatus.INFEASIBLE,
    "DualInfeasible": SolveStatus.UNBOUNDED,
    "AlmostDualInfeasible": SolveStatus.UNBOUNDED,
    "MaxIterations": SolveStatus.MAX_ITER,
    "MaxTime": SolveStatus.TIME_LIMIT,
    "NumericalError": SolveStatus.NUMERICAL_ERROR,
    "InsufficientProgress": SolveStatus.SOLVED_INACCURATE,
    "CallbackTerminated": SolveStatus.INTERRUPTED,
    "Unsolved": SolveStatus.UNKNOWN,
}

_HIGHS = {  # highspy.HighsModelStatus names
    "kOptimal": SolveStatus.SOLVED,
    "kInfeasible": SolveStatus.INFEASIBLE,
    "kUnboundedOrInfeasible": SolveStatus.INFEASIBLE,
    "kUnbounded": SolveStatus.UNBOUNDED,
    "kIterationLimit": SolveStatus.MAX_ITER,
    "kTimeLimit": SolveStatus.TIME_LIMIT,
    "kSolveError": SolveStatus.NUMERICAL_ERROR,
    "kInterrupt": SolveStatus.INTERRUPTED,
}

_TABLES = {"ipopt": _IPOPT, "osqp": _OSQP, "cvxpy": _CVXPY, "linprog": _LINPROG,
           "highs": _HIGHS, "clarabel": _CLARABEL}


def from_solver(solver, raw):
    """Map solver ``solver``'s own status ``raw`` to a :class:`SolveStatus`.

    Parameters
    ----------
    solver : {"ipopt", "osqp", "cvxpy", "linprog", "highs", "clarabel"}
    raw : str or int
        The solver's status (IPOPT's ``return_status``, OSQP's ``info.status``, cvxpy's
        ``problem.status``, ``linprog``'s ``status`` code, HiGHS's model status name,
        Clarabel's ``status`` as printed).

    Returns
    -------
    SolveStatus
        :attr:`SolveStatus.UNKNOWN` for a status not in the table (never SOLVED).
    """
    table = _TABLES[solver]
    key = raw
    if solver == "highs":
        key = str(raw).rsplit(".", 1)[-1]
    elif solver in ("osqp", "cvxpy"):
        key = str(raw).strip().lower()
    elif solver == "clarabel":
        key = str(raw).rsplit(".", 1)[-1]
    return table.get(key, SolveStatus.UNKNOWN)
