"""momex_opt: satellite formations held by momentum exchange.

Layers, from the bottom up; each module imports only from its own layer's lower
modules and from the layers below it (``tests/test_layers.py`` reads every import
and fails on one that points up):

0. :mod:`~momex_opt.constants`, :mod:`~momex_opt.exceptions`, ``_validate``,
   :mod:`~momex_opt.results`, :mod:`~momex_opt.status`, :mod:`~momex_opt.progress`
   -- used by every layer;
1. :mod:`~momex_opt.orbit`, :mod:`~momex_opt.formation` -- reference orbit,
   formations and their equilibria (Sec. II of the paper);
2. :mod:`~momex_opt.linear` -- linearized Hill-frame models, python-control
   ``StateSpace`` (Sec. III), and the one along-track law of the PD feedback;
3. :mod:`~momex_opt.stability` -- exact stability analysis and the paper's bounds;
   :mod:`~momex_opt.certify` -- Lyapunov certificates (LMIs in cvxpy, modal blocks),
   re-checked in numpy;
4. :mod:`~momex_opt.reconfiguration` -- the Eq. (39) law and its responses (Sec. IV);
5. :mod:`~momex_opt.sim` -- nonlinear simulation, two-body + J2, Eq. (44): one
   right-hand-side kernel (``sim.dynamics``), frames, controller plug-ins, ``simulate``;
6. :mod:`~momex_opt.ocp` -- minimum-propellant reconfiguration (sequential convex
   programming on the exact model, evidence recomputed with scipy);
   :mod:`~momex_opt.mpc` -- model-predictive control flown in the simulator;
7. (empty: campaigns sit in layer 8, beside the problem-file loaders they need);
8. :mod:`~momex_opt.problems`, :mod:`~momex_opt.campaign`, :mod:`~momex_opt.plots`,
   :mod:`~momex_opt.section5`, :mod:`~momex_opt.reproduce`, :mod:`~momex_opt.cli` --
   problem files, Monte Carlo campaigns on Dask, figures, the paper's Sec. V cases and
   the whole paper end to end, and ``momex``.

All quantities are SI: m, s, kg, N; gains kp in 1/s^2 and kd in 1/s.
"""

from .constants import J2_EARTH, MU_EARTH, R_EARTH
from .exceptions import (CertificateError, DimensionError, InfeasibleEquilibriumError,
                         InputError, MomexError, NotCertifiable, NotStabilizable,
                         ProblemFileError, SolveFailed, SolverNotAvailable)
from .orbit import Orbit
from .status import SolveStatus
from .formation import (Equilibrium, center_of_mass_position, chain_equilibrium,
                        chain_equilibrium_from_positions, combine_equilibria, dispersed_pairs,
                        solve_equilibrium)
from .linear import (coupling_eigenvalues, coupling_matrix, discretize, inplane_matrices,
                     inplane_model, outofplane_matrices, outofplane_model)
from .stability import (block_polynomial, characteristic_polynomial, critical_gain,
                        paper_gain_bound, spectral_abscissa, stability_report, stable_gains,
                        StabilityReport, three_craft_gain_bound, two_craft_gain_bound)
from .certify import (Certificate, certify, certify_model, certify_robust,
                      synthesize_gains)
from .reconfiguration import reconfiguration_alpha, reconfiguration_response
from .ocp import (ReconfigurationProblem, ReconfigurationSolution, replay,
                  solve_reconfiguration)
from .mpc import MPCController
from .sim import (DEFAULT_INCLINATION, REFERENCE_STARTS, Command, CombinedController,
                  ConstantAlpha, Controller, PDController, ReconfigurationController,
                  StateFeedbackController, TrajectoryController,
                  SimContext, SimStatus, SimulationResult, eci_to_hill, hill_to_eci,
                  reference_initial_state, simulate)
from .section5 import (GainSearchResult, inclination_study, j2_gain_study,
                       nonlinear_critical_gain, reproduce_section5)

__version__ = "0.1.0"

__all__ = [
    "J2_EARTH", "MU_EARTH", "R_EARTH",
    "DimensionError", "InfeasibleEquilibriumError", "InputError", "MomexError",
    "ProblemFileError", "SolveFailed",
    "Orbit", "Equilibrium", "center_of_mass_position", "chain_equilibrium",
    "chain_equilibrium_from_positions", "combine_equilibria", "dispersed_pairs",
    "solve_equilibrium",
    "coupling_eigenvalues", "coupling_matrix", "discretize", "inplane_matrices",
    "inplane_model", "outofplane_matrices", "outofplane_model",
    "block_polynomial", "characteristic_polynomial", "critical_gain", "paper_gain_bound",
    "spectral_abscissa", "stability_report", "stable_gains", "StabilityReport", "three_craft_gain_bound",
    "two_craft_gain_bound",
    "Certificate", "CertificateError", "NotCertifiable", "NotStabilizable",
    "SolverNotAvailable", "certify", "certify_model", "certify_robust", "synthesize_gains",
    "reconfiguration_alpha", "reconfiguration_response",
    "DEFAULT_INCLINATION", "REFERENCE_STARTS", "Command", "CombinedController", "ConstantAlpha",
    "Controller", "PDController", "ReconfigurationController", "SimContext", "SimStatus",
    "StateFeedbackController",
    "SimulationResult", "eci_to_hill", "hill_to_eci", "inclination_study", "j2_gain_study",
    "GainSearchResult", "nonlinear_critical_gain", "reference_initial_state",
    "reproduce_section5", "simulate",
    "MPCController", "ReconfigurationProblem", "ReconfigurationSolution", "replay",
    "solve_reconfiguration", "TrajectoryController", "SolveStatus",
]
