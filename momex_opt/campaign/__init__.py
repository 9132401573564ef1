"""Monte Carlo campaigns and parameter sweeps, run serially or on Dask (issue 12).

How often does a gain, an MPC or a reconfiguration keep the formation within a
tolerance under J2, dispersed masses, separations, initial errors, inclinations and
actuator noise? A :class:`Campaign` (a TOML file, :meth:`Campaign.from_toml`, or Python
objects) flies a problem file's formation ``runs`` times per sweep point, each run from
its own seeded stream (:mod:`~momex_opt.campaign.draws`), and streams one row per run
into a partitioned Parquet dataset (:mod:`~momex_opt.campaign.store`) that a killed
campaign resumes from (:mod:`~momex_opt.campaign.execute`).
:class:`CampaignResult` reads it back, with Wilson intervals and plots.

Layer 8 (beside :mod:`momex_opt.problems`, whose loaders it needs; see
:mod:`~momex_opt.campaign.spec`).
"""

from .draws import RunInputs, disperse, draw_inputs, input_stream, noise_stream, run_stream
from .execute import run_campaign
from .noise import NoisyController
from .result import CampaignResult, wilson_interval
from .runner import TIMING_COLUMNS, columns, run_one
from .spec import Campaign, Dispersions

__all__ = ["Campaign", "CampaignResult", "Dispersions", "NoisyController", "RunInputs",
           "TIMING_COLUMNS", "columns", "disperse", "draw_inputs", "input_stream",
           "noise_stream", "run_campaign", "run_one", "run_stream", "wilson_interval"]
