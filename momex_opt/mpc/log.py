"""Per-step record of an MPC run (``MPCController.log``, ``SimulationResult.controller_logs``)."""

from dataclasses import dataclass, field

import numpy as np

#: Fields of :class:`MPCLog`, one entry per control step.
LOG_FIELDS = ("t", "solve_time", "status", "iterations", "fallback", "objective", "action")


@dataclass
class MPCLog:
    """What every control step of an :class:`~momex_opt.mpc.MPCController` did.

    Each attribute is a list with one entry per call of ``command`` (per control
    sample), in time order.

    Attributes
    ----------
    t : list of float
        Sample time, s.
    solve_time : list of float
        Wall time of the QP update and solve, s.
    status : list of str
        QP status, one of :data:`momex_opt.mpc.STATUSES` (``"solved"`` is the only
        status whose input is applied).
    iterations : list of int or None
        Solver iterations (None where the back end reports none: ``solver="casadi"``).
    fallback : list of bool
        True when the QP was not solved and the fallback acted instead.
    objective : list of float
        Objective ``1/2 w' P w + q' w`` of the scaled QP (dimensionless, constant terms
        of the tracking cost omitted); NaN when not solved.
    action : list of str
        What was applied: ``"mpc"`` (this step's solution), ``"shift"`` (the next input
        of the last solved plan) or ``"lqr"`` (the terminal LQR law, clipped to the
        bounds); ``"raise"`` for the last step of a run with ``fallback="raise"``,
        whose QP was not solved: nothing was applied, ``SolveFailed`` was raised.
    """

    t: list = field(default_factory=list)
    solve_time: list = field(default_factory=list)
    status: list = field(default_factory=list)
    iterations: list = field(default_factory=list)
    fallback: list = field(default_factory=list)
    objective: list = field(default_factory=list)
    action: list = field(default_factory=list)

    def append(self, **entry):
        for name in LOG_FIELDS:
            getattr(self, name).append(entry[name])

    def __len__(self):
        return len(self.t)

    def __str__(self):
        """The :meth:`summary` as indented JSON text."""
        from ..results import summary_text
        return summary_text(self.summary())

    def __repr__(self):
        return f"<MPCLog steps={len(self)} fallbacks={int(sum(bool(f) for f in self.fallback))}>"

    def as_arrays(self):
        """The log as a dict of ndarrays, shape (nsteps,) each."""
        return {name: np.array(getattr(self, name)) for name in LOG_FIELDS}

    def summary(self):
        """JSON-ready figures: steps, fallbacks, status counts, solve time median/p99 (s),
        median iterations (over the steps that report them; None if none do)."""
        st = np.array(self.solve_time, dtype=float)
        its = [i for i in self.iterations if i is not None]
        counts = {}
        for s in self.status:
            counts[s] = counts.get(s, 0) + 1
        return {"steps": len(self), "fallbacks": int(np.sum(self.fallback)),
                "status_counts": counts,
                "solve_time_median_s": float(np.median(st)) if st.size else None,
                "solve_time_p99_s": float(np.percentile(st, 99)) if st.size else None,
                "iterations_median": float(np.median(its)) if its else None}


def _register():
    # results files store MPC logs (momex_opt.sim.io): registered once, on import
    from ..sim.io import register_log_type
    register_log_type(MPCLog)


_register()
