"""Closed-loop model-predictive control (issue 10): :class:`MPCController`.

Layer 6, above :mod:`momex_opt.sim`: the controller is a ``sim`` plug-in. Modules:
:mod:`~momex_opt.mpc.model` (scaled ZOH prediction model), :mod:`~momex_opt.mpc.qp`
(the QP formulated in CasADi, compiled once to sparse data),
:mod:`~momex_opt.mpc.solvers` (OSQP back ends, the status vocabulary),
:mod:`~momex_opt.mpc.log` (the per-step log), :mod:`~momex_opt.mpc.controller`.
"""

from .controller import MPCController
from .log import LOG_FIELDS, MPCLog
from .model import ScaledModel, build_model, state_vector
from .qp import CompiledQP, QPSpec, compile_qp
from .solvers import STATUSES, QPResult

__all__ = ["MPCController", "MPCLog", "LOG_FIELDS", "STATUSES", "QPResult", "QPSpec",
           "CompiledQP", "compile_qp", "ScaledModel", "build_model", "state_vector"]
