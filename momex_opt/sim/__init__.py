"""Nonlinear simulation of momentum-exchange formations, Eq. (44) and Sec. V.

Layers: :mod:`~momex_opt.sim.dynamics` (ndarray kernels, Encke-style relative
integration), :mod:`~momex_opt.sim.frames` (Hill <-> ECI), :mod:`~momex_opt.sim.controllers`
(plug-in control laws), :mod:`~momex_opt.sim.simulate` (the user-facing
:func:`simulate` and :class:`SimulationResult`), :mod:`~momex_opt.sim.section5`
(reproduction of the paper's Figs. 4-10 and the J2 gain search).
"""

from .controllers import (Command, CombinedController, ConstantAlpha, Controller,
                          PDController, ReconfigurationController, SimContext,
                          StateFeedbackController)
from .frames import REFERENCE_STARTS, eci_to_hill, hill_to_eci, reference_initial_state
from .simulate import DEFAULT_INCLINATION, SimStatus, SimulationResult, simulate
from .section5 import (inclination_study, j2_gain_study, nonlinear_critical_gain,
                       reproduce_section5)

__all__ = [
    "Command", "CombinedController", "ConstantAlpha", "Controller", "PDController",
    "StateFeedbackController",
    "ReconfigurationController", "SimContext",
    "REFERENCE_STARTS", "eci_to_hill", "hill_to_eci", "reference_initial_state",
    "DEFAULT_INCLINATION", "SimStatus", "SimulationResult", "simulate",
    "inclination_study", "j2_gain_study", "nonlinear_critical_gain", "reproduce_section5",
]
