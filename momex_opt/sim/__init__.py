"""Nonlinear simulation of momentum-exchange formations, Eq. (44) and Sec. V.

Layers: :mod:`~momex_opt.sim.dynamics` (ndarray kernels, Encke-style relative
integration), :mod:`~momex_opt.sim.frames` (Hill <-> ECI), :mod:`~momex_opt.sim.controllers`
(plug-in control laws), :mod:`~momex_opt.sim.simulate` (the user-facing
:func:`simulate` and :class:`SimulationResult`). The paper's Sec. V cases built on it
live in :mod:`momex_opt.section5`.
"""

from .controllers import (Command, CombinedController, ConstantAlpha, Controller,
                          PDController, ReconfigurationController, SimContext,
                          StateFeedbackController, TrajectoryController)
from .frames import REFERENCE_STARTS, eci_to_hill, hill_to_eci, reference_initial_state
from .simulate import DEFAULT_INCLINATION, SimStatus, SimulationResult, simulate

__all__ = [
    "Command", "CombinedController", "ConstantAlpha", "Controller", "PDController",
    "StateFeedbackController", "TrajectoryController",
    "ReconfigurationController", "SimContext",
    "REFERENCE_STARTS", "eci_to_hill", "hill_to_eci", "reference_initial_state",
    "DEFAULT_INCLINATION", "SimStatus", "SimulationResult", "simulate",
]
