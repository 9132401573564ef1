"""Every exception momex_opt raises, in one place.

Failure policy
--------------
* Bad input raises a subclass of :class:`InputError` (a ``ValueError``) before any
  solver runs.  The message names the field, the offending value and the rule.
* A numerical failure raises :class:`SolveFailed` carrying the result when the caller
  asked for ``check=True``; batch loops get the result back with ``success=False``.
* A certificate that does not hold (a failed re-check, a malformed file) raises
  :class:`CertificateError`; a certificate that could not be produced raises
  :class:`NotCertifiable` (a :class:`SolveFailed`) carrying the failed attempt.
* A solver that is requested by name but not installed (a conic solver for cvxpy, a
  casadi or osqp plug-in) raises :class:`SolverNotAvailable`.
"""


class MomexError(Exception):
    """Base class of all momex_opt errors."""


class InputError(MomexError, ValueError):
    """A user-supplied value breaks a rule (shape, sign, finiteness, physics).

    Parameters
    ----------
    message : str
        Human-readable statement of the field, the value and the rule.
    field : str, optional
        Name of the offending field (e.g. ``"masses[2]"``).
    """

    def __init__(self, message, field=None):
        super().__init__(message)
        self.field = field


class DimensionError(InputError):
    """An array has the wrong shape or length."""


class InfeasibleEquilibriumError(InputError):
    """No set of repulsive exchange forces (alpha_ij >= 0) balances the formation.

    Attributes
    ----------
    reason : str
        Short machine-readable reason: ``"radial_offset"``, ``"center_of_mass"``,
        ``"along_track_offset"``, ``"beam_blocked"``, ``"needs_attraction"``,
        ``"unbalanced"``.
    """

    def __init__(self, message, reason, field=None):
        super().__init__(message, field=field)
        self.reason = reason


class ProblemFileError(InputError):
    """A problem file is malformed: unknown key, missing field, wrong type or value."""


class SolveFailed(MomexError, RuntimeError):
    """A numerical solver did not return an acceptable answer.

    Attributes
    ----------
    result : object
        The result object with the solver's status and message.
    """

    def __init__(self, message, result=None):
        super().__init__(message)
        self.result = result


class SolverNotAvailable(InputError):
    """A solver requested by name (a cvxpy conic solver, a casadi or osqp plug-in) or
    the package that provides it is not installed."""


class NotStabilizable(InputError):
    """No state feedback can stabilize the model (an uncontrollable unstable mode)."""


class CertificateError(MomexError, ValueError):
    """A certificate does not hold: verify() found a failed check, or it is malformed."""


class NotCertifiable(SolveFailed):
    """No certificate could be produced; ``result`` holds the failed attempt.

    Raised when the closed loop is provably not (exponentially / Lyapunov) stable,
    when the LMI is infeasible, or when the solver's answer does not survive
    :meth:`~momex_opt.certify.Certificate.verify` (e.g. ``OPTIMAL_INACCURATE``).
    """
