"""Controllers for the nonlinear simulator: a small plug-in interface.

A controller maps the time and the Hill-frame states of all satellites to a
:class:`Command`: thruster accelerations (Hill frame, m/s^2) and/or exchange forces
(N per link). :func:`~momex_opt.sim.simulate` calls ``setup`` once with a
:class:`SimContext`, then ``command(t, hill)`` either inside the right-hand side
(continuous control) or at every sample of a control period (sample-and-hold).

Rules
-----
* ``command`` must be a pure function of ``(t, hill)`` under continuous control (it
  is called at trial states of the integrator, and again at the output times to
  record the history). A stateful controller (MPC, estimators) must be run with a
  ``control_period``: then it is called exactly once per sample, in time order.
* ``thrust = None`` means "no thrust from this controller"; ``alpha = None`` means
  "no opinion on the exchange forces". Several controllers can be given as a list:
  thrusts add, and the last controller with an ``alpha`` sets the forces; if none
  does, the equilibrium's nominal forces are used.
* Exchange forces are clipped to ``alpha >= 0`` by the simulator (a momentum exchange
  link can only push, Eq. 2); thruster saturation is a simulator setting
  (``max_thrust``) because it belongs to the hardware, not the law.

To write a new controller, subclass :class:`Controller` and implement ``command``.
"""

from dataclasses import dataclass
from typing import Optional

import numpy as np

from .._validate import boolean, gain, integer_value, real_array, real_scalar, shown
from ..exceptions import DimensionError, InputError
from ..formation import Equilibrium
from ..linear import along_track_projector, check_along_track


@dataclass(frozen=True)
class SimContext:
    """What a controller may know about the simulated system.

    Attributes
    ----------
    equilibrium : Equilibrium
        Nominal formation (masses, positions, links, nominal alpha, orbit).
    n : float
        Mean motion of the nominal orbit, rad/s.
    t0 : float
        Start time, s.
    control_period : float or None
        Sample-and-hold period of the run, s (None: continuous control). A controller
        built for one period (a discrete-time MPC) checks it in ``setup``.
    max_thrust : float or None
        Thruster saturation of the run, m/s^2 (None: none).
    max_alpha : float, ndarray of shape (L,), or None
        Upper limit of the exchange forces, N (None: none; alpha >= 0 always).
    duration : float or None
        Length of the run, s (None: not known to the controller).
    """

    equilibrium: Equilibrium
    n: float
    t0: float = 0.0
    control_period: Optional[float] = None
    max_thrust: Optional[float] = None
    max_alpha: Optional[object] = None
    duration: Optional[float] = None


@dataclass(frozen=True)
class Command:
    """Output of a controller at one instant.

    Attributes
    ----------
    thrust : ndarray, shape (N, 3), or None
        Thruster accelerations in the Hill frame, m/s^2.
    alpha : ndarray, shape (L,), or None
        Exchange-force magnitudes, N.
    """

    thrust: Optional[np.ndarray] = None
    alpha: Optional[np.ndarray] = None


def _target(target_in, eq):
    """Positions to hold, shape (N, 3): ``target_in`` or the equilibrium's positions."""
    if target_in is None:
        return np.array(eq.positions)
    if target_in.shape != (eq.nsats, 3):
        raise DimensionError(f"target has shape {target_in.shape}: expected "
                             f"({eq.nsats}, 3)", field="target")
    return target_in


def _pd_rate(kp, kd):
    """``(|lambda|, field)`` of the stiffest of ``s^2 + kd_i s + kp_i`` (per satellite):
    ``sqrt(kp)`` when oscillatory (``kd < 2 sqrt(kp)``), else the larger real root
    ``kd (1 + sqrt(1 - (2 sqrt(kp) / kd)^2)) / 2``, written without ``kd^2`` so that
    gains near 1e308 give a finite rate, not NaN (inf only if the rate is)."""
    kp, kd = np.asarray(kp, float), np.asarray(kd, float)
    s = np.sqrt(kp)
    over = (kd > 0) & (kd >= 2.0 * s)
    # kp, kd are finite and >= 0 (gain()): 2 s / kd <= 1 where it is used, and kd is
    # replaced by 1 where it is 0, so nothing below overflows or divides by zero
    ratio = np.where(over, 2.0 * s / np.where(kd > 0, kd, 1.0), 0.0)
    lam = np.where(over, 0.5 * kd * (1.0 + np.sqrt(np.maximum(1.0 - ratio**2, 0.0))), s)
    k = int(np.argmax(lam))
    return float(lam[k]), ("kd" if over[k] else "kp")


#: Largest factor by which the sampling may multiply the error growth of a PD law over
#: the run (:func:`check_held_pd`): beyond it the sampling, not the physics, ruins it.
HELD_GROWTH_MAX = 10.0
#: Below this ``rate x period`` a held law is its continuous self to ``(rate T)^2``:
#: nothing to check (and ``rho - 1`` would be rounding, multiplied by ~1e16 samples).
HELD_CHECK_MIN = 1e-6


def _held_loop(kp, kd, T, n, P, z):
    """Continuous closed loop and its zero-order-hold map over T: a list of (Acl, M),
    the coupled in-plane block (4N states, the along-track law through P) and, if
    ``z``, one out-of-plane block (2 states) per satellite. Eq. (1), no forces."""
    import scipy.linalg
    N = kp.size
    I, Z = np.eye(N), np.zeros((N, N))
    A = np.block([[Z, Z, I, Z], [Z, Z, Z, I],
                  [3.0 * n * n * I, Z, Z, 2.0 * n * I], [Z, Z, -2.0 * n * I, Z]])
    B = np.block([[Z, Z], [Z, Z], [I, Z], [Z, I]])
    Kx = np.block([[np.diag(kp), Z, np.diag(kd), Z],
                   [Z, np.diag(kp) @ P, Z, np.diag(kd) @ P]])
    blocks = [(A, B, Kx)]
    if z:
        Az, Bz = np.array([[0.0, 1.0], [-n * n, 0.0]]), np.array([[0.0], [1.0]])
        blocks += [(Az, Bz, np.array([[kp[i], kd[i]]])) for i in range(N)]
    out = []
    for A_, B_, K_ in blocks:
        m, r = B_.shape
        E = scipy.linalg.expm(np.block([[A_, B_], [np.zeros((r, m + r))]]) * T)
        with np.errstate(all="ignore"):
            out.append((A_ - B_ @ K_, E[:m, :m] - E[:m, m:] @ K_))
    return out


def check_held_pd(kp, kd, period, n, law, z=True, P=None, duration=None):
    """Refuse PD gains that the sample-and-hold makes diverge faster than the law would.

    The continuous closed loop of Eq. (1) with the law (``u = -kp e - kd e'`` per axis,
    the along-track error through the projector ``P`` of ``along_track``, coupled over
    the satellites) and its zero-order-hold map over one control period T are
    computed exactly (matrix exponentials; the exchange forces are feedforward and
    left out). If the held map's spectral radius, raised to the samples of the run,
    exceeds the continuous loop's growth over the run by more than
    :data:`HELD_GROWTH_MAX`, the sampling itself ruins the law, and
    :class:`InputError` names the gain: an undamped law held too long (``kd = 0``:
    marginal when continuous, growing by ``kp T^2 / 2`` a sample), a derivative gain
    over ``2 / T`` or a ``kp T`` over ``2 kd`` (Jury's test of the held double
    integrator, the boundary without the orbital terms; at damping 0.7 ``sqrt(kp) T =
    1 / 0.7``). A slower drift, and the growth of a law that is itself unstable
    (``kp`` below ``3 n^2``), are left to the user; a period with ``rate T`` below
    :data:`HELD_CHECK_MIN` is not checked (the held law is the continuous one).

    Parameters
    ----------
    kp, kd : ndarray, shape (N,)
        Gains per satellite, 1/s^2 and 1/s (finite, >= 0).
    period : float or None
        Control period, s (None: continuous control, nothing to check).
    n : float
        Mean motion, rad/s.
    law : str
        Name of the law for the message.
    z : bool
        The law acts on the orbit-normal axis too.
    P : ndarray, shape (N, N), optional
        Along-track projector (default: the identity, ``along_track="absolute"``).
    duration : float, optional
        Length of the run, s (default: one orbit).
    """
    if period is None:
        return
    kp, kd = np.asarray(kp, float), np.asarray(kd, float)
    T = float(period)
    N = kp.size
    rate = max(float(np.sqrt(kp).max(initial=0.0)), float(kd.max(initial=0.0)), n)
    if not rate * T >= HELD_CHECK_MIN or not n * T > 0.0:
        return
    P = np.eye(N) if P is None else np.asarray(P, float)
    orbit = 2.0 * np.pi / n if duration is None else max(float(duration), T)
    for Acl, M in _held_loop(kp, kd, T, n, P, z):
        with np.errstate(all="ignore"):
            cont = float(np.linalg.eigvals(Acl).real.max()) * orbit / np.log(10.0)
            rho = (float(np.abs(np.linalg.eigvals(M)).max())
                   if np.isfinite(M).all() else np.inf)
        held = np.log10(rho) * orbit / T if rho > 0 else -np.inf
        if held > np.log10(HELD_GROWTH_MAX) + max(cont, 0.0):
            i = int(np.argmax(kd * T + np.sqrt(kp) * T))
            name = "kd" if kd[i] * T > 2.0 else "kp"
            raise InputError(
                f"{name} = {(kd if name == 'kd' else kp)[i]:.6g} "
                f"{'1/s' if name == 'kd' else '1/s^2'} (satellite {i}; kp = {kp[i]:.6g} "
                f"1/s^2, kd = {kd[i]:.6g} 1/s) held for control_period = {T:.6g} s: the "
                f"sampled {law} law diverges (its error grows by {rho:.3g} a sample, "
                f"10^{min(held, 1e300):.3g} over the {orbit:.6g} s run, against "
                f"10^{max(cont, 0.0):.3g} for the continuous law: more than HELD_GROWTH_MAX "
                f"= {HELD_GROWTH_MAX:g} times it); lower the gains or the control_period",
                field=name)


class Controller:
    """Base class of simulator controllers (see the module docstring for the rules)."""

    def setup(self, context):
        """Bind to a simulated system; called once before integration. Returns ``self``.

        Parameters
        ----------
        context : SimContext
        """
        self.context = context
        return self

    def command(self, t, hill):
        """Command at time ``t`` (s) for Hill states ``hill``, shape (N, 6).

        Returns
        -------
        Command
        """
        raise NotImplementedError

    def fastest_rate(self):
        """Largest ``|lambda|`` (1/s) this law adds to the dynamics under continuous
        control, with the name of the input that sets it, as ``(rate, field)``; or None
        when unknown. After ``setup``. :func:`~momex_opt.sim.simulate` refuses a run
        that an explicit integrator could not finish in ``MAX_STIFF_STEPS`` steps."""
        return None


class PDController(Controller):
    """In-plane PD thruster law, Eq. (28) with the sign of Eq. (29).

    ``u_x = -kp dx - kd dx'``, ``u_y = -kp dy - kd dy'``, ``u_z = 0``, with ``d`` the
    displacement from the equilibrium position in the Hill frame of the reference.

    Parameters
    ----------
    kp : float or array_like, shape (N,)
        Proportional gain, 1/s^2 (>= 0; the paper's K_p, e.g. ``4.01 * n**2``).
    kd : float or array_like, shape (N,)
        Derivative gain, 1/s (>= 0).
    along_track : {"absolute", "relative"}
        ``"absolute"`` controls each satellite's own ``dy``; ``"relative"`` controls
        ``dy_i - ybar`` (and its rate), ``ybar`` the mass-weighted along-track
        displacement of the satellite's chain: zero net along-track thrust, the chain
        drifts as a whole (the variant mentioned after Eq. 28; same law as
        :func:`momex_opt.linear.inplane_matrices`).
    target : array_like, shape (N, 3), optional
        Positions to hold, m (default: the equilibrium positions).

    Under a ``control_period`` the gains are checked in ``setup`` by
    :func:`check_held_pd` (in-plane only: the law leaves z alone).

    References
    ----------
    Eq. (28)-(29), (34).
    """

    def __init__(self, kp, kd=0.0, along_track="absolute", target=None):
        self.along_track = check_along_track(along_track)
        self.kp_in = real_array("kp", kp, nonnegative=True)
        self.kd_in = real_array("kd", kd, nonnegative=True)
        self.target_in = None if target is None else real_array("target", target, ndim=2)

    def setup(self, context):
        eq = context.equilibrium
        N = eq.nsats
        self.kp = gain("kp", self.kp_in, N, nonnegative=True)
        self.kd = gain("kd", self.kd_in, N, nonnegative=True)
        self.target = _target(self.target_in, eq)
        self.P = along_track_projector(eq.masses, eq.chains(), self.along_track)
        check_held_pd(self.kp, self.kd, context.control_period, context.n, "PD", z=False,
                      P=self.P, duration=context.duration)
        return super().setup(context)

    def fastest_rate(self):
        """``|lambda|`` of ``s^2 + kd s + kp``, the largest over the satellites (the
        Hill terms, of order n, are left out)."""
        return _pd_rate(self.kp, self.kd)

    def command(self, t, hill):
        dx = hill[:, 0] - self.target[:, 0]
        dy = hill[:, 1] - self.target[:, 1]
        vx, vy = hill[:, 3], hill[:, 4]
        if self.along_track == "relative":
            dy, vy = self.P @ dy, self.P @ vy
        u = np.zeros((hill.shape[0], 3))
        u[:, 0] = -self.kp * dx - self.kd * vx
        u[:, 1] = -self.kp * dy - self.kd * vy
        return Command(thrust=u)


class StateFeedbackController(Controller):
    """In-plane linear state feedback ``u = K x`` on the Hill-frame deviations.

    ``x`` is the in-plane state of :mod:`momex_opt.linear`, shape (4N,):
    ``[dx_0, dy_0, dx_1, dy_1, ..., dx'_0, dy'_0, ...]`` (m, m/s), ``u`` the in-plane
    thruster accelerations ``[u_x0, u_y0, u_x1, ...]`` (m/s^2); ``u_z = 0``. Use it to
    fly gains from :func:`momex_opt.synthesize_gains` (``momex_opt.certify.full_gain``
    expands a per-satellite 2 x 4 gain).

    Parameters
    ----------
    K : array_like, shape (2N, 4N)
        Gain, SI (1/s^2 on positions, 1/s on rates).
    target : array_like, shape (N, 3), optional
        Positions to hold, m (default: the equilibrium positions).
    """

    def __init__(self, K, target=None):
        self.K_in = real_array("K", K, ndim=2)
        self.target_in = None if target is None else real_array("target", target, ndim=2)

    def setup(self, context):
        eq = context.equilibrium
        N = eq.nsats
        if self.K_in.shape != (2 * N, 4 * N):
            raise DimensionError(f"K has shape {self.K_in.shape}: expected ({2 * N}, {4 * N}) "
                                 f"for {N} satellites (u = K x, in-plane)", field="K")
        self.K = self.K_in
        self.target = _target(self.target_in, eq)
        return super().setup(context)

    def fastest_rate(self):
        """Largest ``|lambda|`` of the closed in-plane loop ``A + B K`` (Hill model)."""
        from ..linear import inplane_matrices
        A, B = inplane_matrices(self.context.equilibrium)
        # K is finite (real_array) and B = [0; I]: A + B K is finite too
        return float(np.abs(np.linalg.eigvals(A + B @ self.K)).max()), "K"

    def command(self, t, hill):
        N = hill.shape[0]
        x = np.concatenate([(hill[:, :2] - self.target[:, :2]).ravel(), hill[:, 3:5].ravel()])
        u = np.zeros((N, 3))
        u[:, :2] = (self.K @ x).reshape(N, 2)
        return Command(thrust=u)


class ConstantAlpha(Controller):
    """Constant exchange forces (the nominal open-loop law of Sec. III).

    Parameters
    ----------
    alpha : array_like, shape (L,), optional
        Forces, N (>= 0, Eq. 2). Default: the equilibrium's own forces.

    Raises
    ------
    InputError
        A negative or non-finite force.
    """

    def __init__(self, alpha=None):
        self.alpha_in = None if alpha is None else real_array("alpha", alpha, ndim=1,
                                                              nonnegative=True)

    def setup(self, context):
        L = context.equilibrium.nlinks
        if self.alpha_in is None:
            self.alpha = np.array(context.equilibrium.alpha)
        elif self.alpha_in.shape != (L,):
            raise DimensionError(f"alpha has shape {self.alpha_in.shape}: expected ({L},), "
                                 f"one per link", field="alpha")
        else:
            self.alpha = self.alpha_in
        return super().setup(context)

    def command(self, t, hill):
        return Command(alpha=self.alpha)


class ReconfigurationController(Controller):
    """Exchange-force law of Eq. (39) on one link, switched on at ``t_switch``.

    ``alpha_l(t) = -2 m_i n K_D z_i' + m_i n^2 z_if`` for ``t >= t_switch``, with i the
    upper satellite of link ``l`` (larger nominal z) and ``z_if`` its new nominal
    position; before ``t_switch`` and on the other links the nominal forces are used.
    Negative values (fast upward motion) are clipped to 0 by the simulator.

    Parameters
    ----------
    z_final : float
        New nominal z of the upper satellite, m (> 0).
    damping : float
        K_D, dimensionless (> 0), Eq. (40).
    t_switch : float, optional
        Time the law switches on, s (>= 0).
    link : int, optional
        Index of the link (default 0).

    References
    ----------
    Eq. (39)-(43).
    """

    def __init__(self, z_final, damping, t_switch=0.0, link=0):
        self.z_final = real_scalar("z_final", z_final, positive=True)
        self.damping = real_scalar("damping", damping, positive=True)
        self.t_switch = real_scalar("t_switch", t_switch, nonnegative=True)
        k = integer_value(link)
        if k is None or k < 0:
            raise InputError(f"link = {shown(link)!r}: must be a link index >= 0", field="link")
        self.link = k

    def setup(self, context):
        eq = context.equilibrium
        if self.link >= eq.nlinks:
            raise InputError(f"link = {shown(self.link)}: the formation has {eq.nlinks} link(s)",
                             field="link")
        i, j = eq.links[self.link]
        self.top = int(i if eq.positions[i, 2] >= eq.positions[j, 2] else j)
        self.m = float(eq.masses[self.top])
        self.alpha0 = np.array(eq.alpha)
        return super().setup(context)

    def fastest_rate(self):
        """The z damping the law adds to the link: ``2 n K_D`` on the upper satellite's
        rate, felt by the pair's relative motion with ``1 + m_top / m_other``."""
        eq = self.context.equilibrium
        i, j = eq.links[self.link]
        other = int(j if self.top == i else i)
        return (2.0 * self.context.n * self.damping
                * (1.0 + self.m / float(eq.masses[other])), "damping")

    def command(self, t, hill):
        a = self.alpha0.copy()
        if t >= self.context.t0 + self.t_switch:
            n = self.context.n
            a[self.link] = (-2.0 * self.m * n * self.damping * hill[self.top, 5]
                            + self.m * n**2 * self.z_final)
        return Command(alpha=a)


#: Default proportional gain of :class:`TrajectoryController`, in units of n^2.
TRACKING_KP_FACTOR = 8.0
#: Default damping ratio of :class:`TrajectoryController`: ``kd = 2 zeta sqrt(kp)``.
TRACKING_DAMPING = 0.7
#: Times within this fraction of the shortest interval from a node count as that node
#: (sample-and-hold at ``k * dt`` picks interval k despite rounding of ``k * dt``).
_NODE_SNAP = 1e-9


class TrajectoryController(Controller):
    """Fly a planned trajectory: zero-order-hold feedforward plus PD tracking.

    The plan is the node times ``t``, node states ``hill`` and the per-interval controls
    ``alpha`` and ``thrust`` of an optimal-control solution (arrays only: this layer
    knows nothing of the optimizer). At time ``tau`` in the interval
    ``[t_k, t_{k+1})`` the command is

    * exchange forces ``alpha[k]`` (zero-order hold, as the optimizer assumed);
    * thrust ``thrust[k] + u_pd`` with, per satellite i,
      ``u_x = -kp_i (x - x_r) - kd_i (x' - x_r')``, the same on y (with
      ``along_track="relative"``, on the chain-relative along-track error and its rate,
      as :class:`PDController`), and the same law on z: the z axis is tracked too (its
      free motion is a stable oscillation, but J2 and the nonlinear terms push it off
      the plan like the in-plane axes).

    The reference ``(p_r, v_r)`` between nodes is the cubic Hermite interpolant of the
    node positions and velocities: with ``h = t_{k+1} - t_k`` and ``s = (tau - t_k)/h``,
    ``p_r = h00(s) p_k + h h10(s) v_k + h01(s) p_{k+1} + h h11(s) v_{k+1}`` (``h00 = 2s^3
    - 3s^2 + 1``, ``h10 = s^3 - 2s^2 + s``, ``h01 = -2s^3 + 3s^2``, ``h11 = s^3 - s^2``) and
    ``v_r = dp_r/dtau``. It equals the nodes at the node times and is exact for any
    cubic in time; a smooth trajectory deviates from it by at most
    ``h^4 / 384 max|p''''|`` in position, and under constant controls ``p''''`` is of
    order ``n^2 |p''|``: ``7e-5 |p''| h^2`` for 40 intervals per orbit (``n h = 0.16``).

    From ``t[-1]`` on (``hold_after=True``) the controller holds the final node
    position at zero velocity with the last interval's forces (the target's) and the
    PD law, and no feedforward thrust; with ``hold_after=False`` it gives no command
    there (the simulator's defaults: no thrust, the simulated equilibrium's forces).

    The controller is stateless, a pure function of ``(tau, hill)``: it can be run
    under continuous control or with a ``control_period`` (sample-and-hold; with the
    plan's interval length the samples fall on the nodes).

    Parameters
    ----------
    t : array_like, shape (K+1,)
        Node times, s, strictly increasing (K >= 1).
    hill : array_like, shape (K+1, N, 6)
        Node states in the Hill frame, m and m/s (x, y, z, x', y', z').
    alpha : array_like, shape (K, L)
        Exchange forces of each interval, N (>= 0).
    thrust : array_like, shape (K, N, 3)
        Thrust accelerations of each interval, Hill axes, m/s^2.
    kp : float or array_like, shape (N,), optional
        Proportional gain, 1/s^2 (>= 0). Default ``TRACKING_KP_FACTOR * n^2`` = 8 n^2,
        twice the paper's 4.01 n^2 (Sec. V): well above the 3 n^2 of the radial
        gravity-gradient instability, so the in-plane tracking error decays. 0 turns the
        position feedback off.
    kd : float or array_like, shape (N,), optional
        Derivative gain, 1/s (>= 0). Default ``2 * TRACKING_DAMPING * sqrt(kp)``
        (damping ratio 0.7 of the axis ``e'' + kd e' + kp e = 0``).
    along_track : {"absolute", "relative"}
        Along-track law of the PD part, as :class:`PDController`.
    hold_after : bool
        Hold the final node after ``t[-1]`` (see above).

    Raises
    ------
    InputError, DimensionError
        Non-finite or mis-shaped arrays, times not strictly increasing, negative forces
        or gains (here); a plan for another number of satellites or links, one
        starting after the run, or gains that the run's control period makes diverge
        (:func:`check_held_pd`) (in ``setup``).
    """

    def __init__(self, t, hill, alpha, thrust, kp=None, kd=None, along_track="absolute",
                 hold_after=True):
        t = real_array("t", t, ndim=1)
        if t.size < 2:
            raise DimensionError(f"t has shape {t.shape}: expected (K+1,) node times with "
                                 f"K >= 1 intervals", field="t")
        dt = np.diff(t)
        if not (dt > 0).all():
            k = int(np.argmax(~(dt > 0)))
            raise InputError(f"t[{k + 1}] = {t[k + 1]!r} s is not after t[{k}] = {t[k]!r} s: "
                             f"node times must be strictly increasing", field="t")
        K = t.size - 1
        hill = real_array("hill", hill, shape=(K + 1, None, 6))
        N = hill.shape[1]
        alpha = real_array("alpha", alpha, ndim=2, nonnegative=True)
        if alpha.shape[0] != K:
            raise DimensionError(f"alpha has shape {alpha.shape}: expected ({K}, L), one row "
                                 f"per interval of t", field="alpha")
        thrust = real_array("thrust", thrust, shape=(K, N, 3))
        self.t, self.nodes, self.alpha, self.thrust = t, hill, alpha, thrust
        self.snap = _NODE_SNAP * float(dt.min())
        self.kp_in = None if kp is None else real_array("kp", kp, nonnegative=True)
        self.kd_in = None if kd is None else real_array("kd", kd, nonnegative=True)
        self.along_track = check_along_track(along_track)
        self.hold_after = boolean("hold_after", hold_after)

    def setup(self, context):
        eq = context.equilibrium
        N, L = eq.nsats, eq.nlinks
        if self.nodes.shape[1] != N:
            raise DimensionError(f"hill has shape {self.nodes.shape}: the simulated "
                                 f"formation has {N} satellites, expected "
                                 f"({self.t.size}, {N}, 6)", field="hill")
        if self.alpha.shape[1] != L:
            raise DimensionError(f"alpha has shape {self.alpha.shape}: the simulated "
                                 f"formation has {L} link(s), expected "
                                 f"({self.t.size - 1}, {L})", field="alpha")
        if self.t[0] > context.t0 + self.snap:
            raise InputError(f"t[0] = {self.t[0]!r} s is after the start of the run "
                             f"({context.t0} s): the plan must cover the whole run",
                             field="t")
        kp = TRACKING_KP_FACTOR * context.n**2 if self.kp_in is None else self.kp_in
        self.kp = gain("kp", kp, N, nonnegative=True)
        kd = 2.0 * TRACKING_DAMPING * np.sqrt(self.kp) if self.kd_in is None else self.kd_in
        self.kd = gain("kd", kd, N, nonnegative=True)
        self.P = along_track_projector(eq.masses, eq.chains(), self.along_track)
        check_held_pd(self.kp, self.kd, context.control_period, context.n, "tracking",
                      P=self.P, duration=context.duration)
        return super().setup(context)

    def interval(self, t):
        """Index k of the interval ``[t_k, t_{k+1})`` containing ``t``; K from ``t[-1]`` on.

        Times before ``t[0]`` give 0; a time within ``1e-9`` of the shortest interval
        below a node counts as that node.
        """
        k = int(np.searchsorted(self.t, t + self.snap, side="right")) - 1
        return min(max(k, 0), self.t.size - 1)

    def reference(self, t):
        """Reference positions and velocities at time ``t``, s: two arrays (N, 3), m and m/s.

        Cubic Hermite interpolation between nodes (class docstring); from ``t[-1]`` on,
        the final node position at zero velocity.
        """
        k = self.interval(t)
        if k == self.t.size - 1:
            return self.nodes[-1, :, :3].copy(), np.zeros_like(self.nodes[-1, :, 3:])
        h = self.t[k + 1] - self.t[k]
        s = (t - self.t[k]) / h
        p0, v0 = self.nodes[k, :, :3], self.nodes[k, :, 3:]
        p1, v1 = self.nodes[k + 1, :, :3], self.nodes[k + 1, :, 3:]
        s2, s3 = s * s, s * s * s
        pos = ((2 * s3 - 3 * s2 + 1) * p0 + h * (s3 - 2 * s2 + s) * v0
               + (-2 * s3 + 3 * s2) * p1 + h * (s3 - s2) * v1)
        vel = ((6 * s2 - 6 * s) * (p0 - p1) / h + (3 * s2 - 4 * s + 1) * v0
               + (3 * s2 - 2 * s) * v1)
        return pos, vel

    def feedforward(self, t):
        """Planned ``(thrust (N, 3), alpha (L,))`` at time ``t``: the interval's controls,
        or no thrust and the last interval's forces from ``t[-1]`` on."""
        k = self.interval(t)
        if k == self.t.size - 1:
            return np.zeros_like(self.thrust[-1]), self.alpha[-1].copy()
        return self.thrust[k].copy(), self.alpha[k].copy()

    def feedback(self, t, hill):
        """PD thrust on the deviation from :meth:`reference`, shape (N, 3), m/s^2."""
        pos, vel = self.reference(t)
        e, de = hill[:, :3] - pos, hill[:, 3:] - vel
        if self.along_track == "relative":
            e[:, 1], de[:, 1] = self.P @ e[:, 1], self.P @ de[:, 1]
        return -self.kp[:, None] * e - self.kd[:, None] * de

    def fastest_rate(self):
        """The tracking PD's (as :meth:`PDController.fastest_rate`)."""
        return _pd_rate(self.kp, self.kd)

    def command(self, t, hill):
        if not self.hold_after and self.interval(t) == self.t.size - 1:
            return Command()
        thrust, alpha = self.feedforward(t)
        return Command(thrust=thrust + self.feedback(t, hill), alpha=alpha)


class CombinedController(Controller):
    """Several controllers acting together: thrusts add, the last ``alpha`` wins.

    Parameters
    ----------
    controllers : sequence of Controller
    """

    def __init__(self, controllers):
        self.controllers = list(controllers)
        for k, c in enumerate(self.controllers):
            if not isinstance(c, Controller):
                raise InputError(f"controller[{k}] = {shown(c)!r}: must be a Controller",
                                 field=f"controller[{k}]")

    def setup(self, context):
        for c in self.controllers:
            c.setup(context)
        return super().setup(context)

    def fastest_rate(self):
        rates = [r for r in (c.fastest_rate() for c in self.controllers) if r is not None]
        return max(rates, key=lambda r: r[0]) if rates else None

    def command(self, t, hill):
        thrust, alpha = None, None
        for c in self.controllers:
            cmd = c.command(t, hill)
            if cmd.thrust is not None:
                thrust = cmd.thrust if thrust is None else thrust + cmd.thrust
            if cmd.alpha is not None:
                alpha = cmd.alpha
        return Command(thrust=thrust, alpha=alpha)


def as_controller(controller):
    """``None``, a Controller or a sequence of them -> one Controller (internal)."""
    if controller is None:
        return CombinedController([])
    if isinstance(controller, Controller):
        return controller
    if isinstance(controller, (list, tuple)):
        return CombinedController(controller)
    raise InputError(f"controller = {controller!r}: must be a Controller, a list of them, "
                     f"or None", field="controller")
