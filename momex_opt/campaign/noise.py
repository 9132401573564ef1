"""Actuator noise as an ordinary simulator controller that wraps another.

:class:`NoisyController` passes the wrapped controller's command through multiplicative
errors: every exchange force ``alpha_l (1 + b_l + s_a e_{k,l})`` and every thrust
component ``u_{i,a} (1 + s_t f_{k,i,a})``, where ``b_l`` is a constant bias of the run,
``e`` and ``f`` standard normals drawn anew in every noise period
``k = floor((t - t0) / period)``. The noise of period k is a function of the run's seed
and k only (blocks of :data:`BLOCK` periods, each from its own child of the seed), so
the wrapper is a pure function of ``(t, hill)``: it may be flown under continuous
control (the integrator sees a piecewise-constant error) or with a control period
(then ``period`` should equal it: one draw per sample). The simulator clips the noisy
forces to ``alpha >= 0`` and saturates the noisy thrust, as it does any command.
"""

import numpy as np

from .._validate import real_array, real_scalar
from ..exceptions import InputError
from ..sim.controllers import Command, Controller

#: Noise periods drawn together from one child stream of the seed.
BLOCK = 1024


class NoisyController(Controller):
    """Multiplicative actuator noise and bias around another controller.

    Parameters
    ----------
    inner : Controller
        The law whose commands are perturbed.
    seed : numpy.random.SeedSequence or int
        Root of the noise streams (:func:`momex_opt.campaign.draws.noise_stream`).
    period : float
        Noise period, s (> 0).
    alpha_noise_rel : float
        Relative standard deviation of each force per period (>= 0).
    alpha_bias : float or array_like, shape (L,)
        Relative force bias per link, constant over the run.
    thrust_noise_rel : float
        Relative standard deviation of each thrust component per period (>= 0).

    Notes
    -----
    When the inner law gives no forces (``alpha = None``) the noise acts on the
    equilibrium's nominal forces, which the exchange links then apply. ``log`` and
    ``name`` are the inner controller's, so its per-step log (an MPC's) reaches
    ``SimulationResult.controller_logs``.
    """

    def __init__(self, inner, seed, period, alpha_noise_rel=0.0, alpha_bias=0.0,
                 thrust_noise_rel=0.0):
        if not isinstance(inner, Controller):
            raise InputError(f"inner = {inner!r}: must be a Controller", field="inner")
        self.inner = inner
        self.seed = seed if isinstance(seed, np.random.SeedSequence) else \
            np.random.SeedSequence(int(seed))
        self.period = real_scalar("period", period, positive=True)
        self.alpha_noise_rel = real_scalar("alpha_noise_rel", alpha_noise_rel,
                                           nonnegative=True)
        self.alpha_bias_in = real_array("alpha_bias", alpha_bias)
        self.thrust_noise_rel = real_scalar("thrust_noise_rel", thrust_noise_rel,
                                            nonnegative=True)
        self.name = getattr(inner, "name", None)

    @property
    def log(self):
        """The inner controller's per-step log (None if it keeps none)."""
        return getattr(self.inner, "log", None)

    def fastest_rate(self):
        """The inner law's: the noise is held piecewise constant, it adds no stiffness."""
        return self.inner.fastest_rate()

    def setup(self, context):
        self.inner.setup(context)
        eq = context.equilibrium
        self.N, self.L = eq.nsats, eq.nlinks
        bias = self.alpha_bias_in
        if bias.ndim == 0:
            bias = np.full(self.L, float(bias))
        if bias.shape != (self.L,):
            raise InputError(f"alpha_bias has shape {bias.shape}: expected a scalar or "
                             f"({self.L},), one per link", field="alpha_bias")
        self.alpha_bias = bias
        self.nominal_alpha = np.array(eq.alpha, dtype=float)
        self._blocks = {}
        return super().setup(context)

    def factors(self, k):
        """``(alpha factors (L,), thrust factors (N, 3))`` of noise period ``k``."""
        j, r = divmod(int(k), BLOCK)
        block = self._blocks.get(j)
        if block is None:
            ss = np.random.SeedSequence(self.seed.entropy,
                                        spawn_key=tuple(self.seed.spawn_key) + (j,))
            rng = np.random.default_rng(ss)
            ea = rng.standard_normal((BLOCK, self.L))
            et = rng.standard_normal((BLOCK, self.N, 3))
            block = (1.0 + self.alpha_bias + self.alpha_noise_rel * ea,
                     1.0 + self.thrust_noise_rel * et)
            if len(self._blocks) > 4:
                self._blocks.clear()
            self._blocks[j] = block
        return block[0][r], block[1][r]

    def period_index(self, t):
        """Noise period of time ``t``, s (a time within 1e-9 period of a boundary counts
        as the next period, as a sample at ``k * period`` should)."""
        x = (t - self.context.t0) / self.period
        return max(int(np.floor(x + 1e-9)), 0)

    def command(self, t, hill):
        cmd = self.inner.command(t, hill)
        fa, ft = self.factors(self.period_index(t))
        alpha = self.nominal_alpha if cmd.alpha is None else np.asarray(cmd.alpha, float)
        thrust = None if cmd.thrust is None else np.asarray(cmd.thrust, float) * ft
        return Command(thrust=thrust, alpha=alpha * fa)
