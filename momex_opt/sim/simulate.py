"""The nonlinear simulation of Eq. (44): N satellites in ECI around a reference orbit.

Model
-----
Each satellite obeys ``R_i'' = -mu R_i / R_i^3 + J2(R_i) + u_i`` (Eq. 44) where u_i is
the exchange force along the instantaneous line to each linked partner
(``alpha_ij r_ij / |r_ij|``, alpha >= 0) divided by the mass, plus thruster
accelerations. The reference orbit feels the same gravity, so J2 acts only
differentially on the relative motion; it is started at the ascending node of a
circular orbit of radius ``equilibrium.orbit.radius`` with the given inclination and
RAAN (see :func:`~momex_opt.sim.frames.reference_initial_state` for the speed options).
Relative states are integrated Encke-style: the right-hand side is
:class:`~momex_opt.sim.dynamics.EnckeKernel`, held equal in the tests to the reference
definition :func:`~momex_opt.sim.dynamics.encke_rhs`.

Steps
-----
:func:`simulate` validates (:func:`_validate`), builds the initial state
(:func:`_initial_state`) and the terminal events (:func:`_events`), integrates
(:func:`_integrate`: one loop stepping a scipy ``OdeSolver`` over the held segments,
or over one segment under continuous control) and assembles the result
(:func:`_assemble`). The loop does what :func:`scipy.integrate.solve_ivp` does with
``t_eval`` and terminal events (dense output for the samples, ``brentq`` on it for an
event; the tests check it reproduces ``solve_ivp`` exactly), without solve_ivp's
set-up per held segment: each segment gets a new solver (the command jumps there)
started with the last step size.

Default inclination
-------------------
The paper gives none. ``DEFAULT_INCLINATION`` is 45 deg, a mid-inclination chosen so
that J2 has both its in-plane (radial) and its out-of-plane (nodal) differential
effects; equatorial orbits see no out-of-plane J2 forcing at all. The
``inclination`` argument changes it; :mod:`momex_opt.section5` reports how the
J2 results depend on it.

Failure policy
--------------
Bad input raises :class:`~momex_opt.exceptions.InputError` before integration; so does
a controller command with a NaN or infinite thrust or alpha, before it is integrated
(the message names the controller, the time and the field). An integration failure returns the result with ``success=False``, ``status=FAILED`` and
the solver's message (or raises :class:`~momex_opt.exceptions.SolveFailed` with
``check=True``); a run stopped by a collision or beam-crossing event returns
``success=False`` with status ``COLLISION`` / ``BEAM_CROSSING`` and the event time, and
a run in which a satellite strays beyond ``HILL_EXTENT_LIMIT`` x the orbit radius from
the reference (where nothing built on the Hill model applies any more) stops with
status ``HILL_LIMIT``. Starting there, or with ``j2`` not a boolean, is bad input.
Angles are in radians: ``|inclination| > pi`` or ``|raan| > 2 pi`` is bad input whose
message suggests ``np.radians`` (``inclination=45`` would otherwise be 45 rad).

Results
-------
:class:`SimulationResult` plots itself (``plot(kind)``, :mod:`momex_opt.sim.plotting`),
becomes an xarray dataset or a long-form data frame, and is saved to / loaded from a
NetCDF-4 file bit for bit (:mod:`momex_opt.sim.io`).
"""

import enum
import math
import time
from dataclasses import dataclass, field
from typing import Optional

import numpy as np
from scipy.integrate import BDF, DOP853, LSODA, RK23, RK45, Radau
from scipy.optimize import brentq

from .._validate import boolean, real_array, real_scalar, shown
from ..constants import J2_EARTH, MU_EARTH, R_EARTH
from ..exceptions import DimensionError, InputError, SolveFailed
from ..formation import HILL_EXTENT_LIMIT, Equilibrium, check_hill_extent
from . import dynamics
from ..progress import progress as progress_bar
from .controllers import CombinedController, PDController, SimContext, as_controller
from .frames import REFERENCE_STARTS, hill_to_eci, reference_initial_state

#: Default inclination of the reference orbit, rad (45 deg; see module docstring).
DEFAULT_INCLINATION = math.radians(45.0)
#: Standard gravity for the rocket equation, m/s^2.
G0 = 9.80665
_EPS = np.finfo(float).eps


class SimStatus(enum.Enum):
    """How a simulation ended."""

    COMPLETED = "completed"
    COLLISION = "collision"
    BEAM_CROSSING = "beam_crossing"
    HILL_LIMIT = "hill_limit"
    FAILED = "failed"


@dataclass(eq=False)
class SimulationResult:
    """Output of :func:`simulate`.

    Attributes
    ----------
    t : ndarray, shape (ntimes,)
        Times, s, from 0.
    hill : ndarray, shape (ntimes, N, 6)
        Hill-frame states of every satellite in the frame of the reference: x, y, z
        (m), then x', y', z' (m/s).
    alpha : ndarray, shape (ntimes, L)
        Exchange force on each link, N (after clipping to >= 0).
    thrust : ndarray, shape (ntimes, N, 3)
        Thruster accelerations in the Hill frame, m/s^2 (after saturation).
    delta_v_history : ndarray, shape (ntimes, N)
        Accumulated thruster delta-v of each satellite, m/s.
    delta_v : ndarray, shape (N,)
        Total delta-v of each satellite, m/s.
    propellant : ndarray, shape (N,) or None
        Propellant mass used, kg (rocket equation with ``isp``; None without isp).
    reference : ndarray, shape (ntimes, 6)
        ECI state of the reference orbit, m and m/s.
    equilibrium : Equilibrium
        Nominal formation simulated.
    success : bool
        True iff the run reached the end of ``t_span``.
    status : SimStatus
    message : str
        Solver message, or what stopped the run.
    solver : str
        Integration method.
    nfev : int
        Right-hand-side evaluations.
    solve_time : float
        Wall time, s.
    t_events : dict
        ``{"collision": ndarray, "beam_crossing": ndarray}`` times of terminal events, s.
    settings : dict
        The model settings (j2, inclination, raan, reference_start, tolerances, ...).
    controller_logs : dict
        ``{name: log}`` of every controller of the run that keeps a per-step log
        (see :func:`controller_logs`), e.g. an MPC's solve times and statuses.
    """

    t: np.ndarray
    hill: np.ndarray
    alpha: np.ndarray
    thrust: np.ndarray
    delta_v_history: np.ndarray
    delta_v: np.ndarray
    propellant: Optional[np.ndarray]
    reference: np.ndarray
    equilibrium: Equilibrium
    success: bool
    status: SimStatus
    message: str
    solver: str
    nfev: int
    solve_time: float
    t_events: dict = field(default_factory=dict)
    settings: dict = field(default_factory=dict)
    controller_logs: dict = field(default_factory=dict)

    @property
    def deviation(self):
        """Hill-frame displacement from the nominal positions, m, shape (ntimes, N, 3)."""
        return self.hill[:, :, :3] - self.equilibrium.positions[None, :, :]

    @property
    def eci(self):
        """Absolute ECI states of every satellite, shape (ntimes, N, 6), m and m/s."""
        return hill_to_eci(self.hill, self.reference, j2=self.settings.get("j2", True))

    @property
    def orbits(self):
        """Times in orbits of the nominal orbit, shape (ntimes,)."""
        return self.t / self.equilibrium.orbit.period

    def summary(self):
        """JSON-ready figures of merit of the run (SI units)."""
        dev = self.deviation
        return {
            "status": self.status.value,
            "success": bool(self.success),
            "message": self.message,
            "duration_s": float(self.t[-1]),
            "max_inplane_deviation_m": [float(v) for v in
                                        np.abs(dev[:, :, :2]).max(axis=(0, 2))],
            "max_outofplane_deviation_m": [float(v) for v in np.abs(dev[:, :, 2]).max(axis=0)],
            "final_z_m": [float(v) for v in self.hill[-1, :, 2]],
            "max_thrust_m_s2": [float(v) for v in
                                np.linalg.norm(self.thrust, axis=2).max(axis=0)],
            "delta_v_m_s": [float(v) for v in self.delta_v],
            "propellant_kg": None if self.propellant is None
            else [float(v) for v in self.propellant],
            "alpha_range_N": [[float(a), float(b)] for a, b in
                              zip(self.alpha.min(axis=0), self.alpha.max(axis=0))],
            "nfev": int(self.nfev),
            "solve_time_s": float(self.solve_time),
        }

    def __str__(self):
        """The :meth:`summary` as indented JSON text."""
        from ..results import summary_text
        return summary_text(self.summary())

    def __repr__(self):
        return (f"<SimulationResult N={self.equilibrium.nsats} duration="
                f"{float(self.t[-1]):.6g} s status={self.status.value}>")

    # -------------------------------------------------------------- figures, files
    def plot(self, kind="deviation", ax=None, time="orbits", title=None):
        """Draw the run: ``"deviation"``, ``"alpha"``, ``"thrust"`` or ``"delta_v"``.

        See :func:`momex_opt.sim.plotting.plot_simulation` (panels, units, ``ax``).

        Returns
        -------
        matplotlib.figure.Figure
        """
        from .plotting import plot_simulation
        return plot_simulation(self, kind=kind, ax=ax, time=time, title=title)

    def to_xarray(self):
        """The run as an :class:`xarray.Dataset` (dims ``time x satellite x state``, ...;
        units in attributes; see :mod:`momex_opt.sim.io`)."""
        from .io import simulation_to_xarray
        return simulation_to_xarray(self)

    def to_dataframe(self):
        """Long-form :class:`pandas.DataFrame` (time, satellite, quantity, axis, value,
        unit); see :func:`momex_opt.sim.io.simulation_to_dataframe`."""
        from .io import simulation_to_dataframe
        return simulation_to_dataframe(self)

    def save(self, path, overwrite=False):
        """Write the run to a new NetCDF-4 file (h5netcdf), atomically.

        Parameters
        ----------
        path : str or os.PathLike
        overwrite : bool
            Replace an existing file; otherwise an existing ``path`` is refused.

        Returns
        -------
        pathlib.Path

        Raises
        ------
        InputError
            ``path`` exists, or a controller log has no file form (it is never dropped).
        """
        from .io import simulation_to_xarray, write_netcdf
        return write_netcdf(simulation_to_xarray(self, strict=True), path, overwrite)

    @classmethod
    def load(cls, path):
        """Read a file written by :meth:`save`; every field comes back bit for bit.

        Raises
        ------
        InputError
            Not a momex_opt simulation result, a newer format version, a corrupt or
            truncated file, a missing or mistyped variable (the message names the file).
        """
        from .io import simulation_fields
        fields = simulation_fields(path)
        try:
            fields["status"] = SimStatus(fields["status"])
        except ValueError:
            raise InputError(f"{path}: status {fields['status']!r} is not one of "
                             f"{[s.value for s in SimStatus]}", field="path") from None
        if fields["success"] != (fields["status"] is SimStatus.COMPLETED):
            raise InputError(f"{path}: attribute 'success' = {int(fields['success'])} "
                             f"contradicts status {fields['status'].value!r} (a run "
                             f"succeeds exactly when it completes)", field="path")
        return cls(**fields)


# ------------------------------------------------------------------------ input
#: Integrators :func:`simulate` accepts by name (those of ``scipy.integrate.solve_ivp``).
METHODS = {"RK23": RK23, "RK45": RK45, "DOP853": DOP853, "Radau": Radau, "BDF": BDF,
           "LSODA": LSODA}


@dataclass(frozen=True)
class _Settings:
    """Validated run settings (SI): what :func:`_validate` returns."""

    T: float
    perturbation: np.ndarray
    t_eval: np.ndarray
    control_period: Optional[float]
    max_thrust: Optional[float]
    max_alpha: Optional[np.ndarray]
    isp: Optional[float]
    rtol: float
    atol: float
    collision_distance: Optional[float]
    beam_clearance: Optional[float]
    max_step: Optional[float]
    solver: type


#: Bounds that keep a run finite in time and memory (bad input beyond them).
MAX_ORBITS = 1e6              # 180 years in low Earth orbit
MAX_STEPS = 1e7               # duration / max_step, and held segments per run
MAX_SAMPLES = 1e7             # output times
RTOL_RANGE = (1e-14, 1e-2)    # DOP853 needs rtol >= ~100 eps; above 1e-2 nothing is resolved
ATOL_MIN = 1e-14              # m; the rates get atol * n


def _validate(equilibrium, orbits, t_span, perturbation, inclination, raan, reference_start,
              control_period, max_thrust, max_alpha, isp, samples_per_orbit, t_eval, rtol,
              atol, method, collision_distance, beam_clearance, max_step):
    """Check every input of :func:`simulate`; raise :class:`InputError` naming the field."""
    if not isinstance(equilibrium, Equilibrium):
        raise InputError(f"equilibrium = {shown(equilibrium)!r}: must be an Equilibrium "
                         f"(see chain_equilibrium, solve_equilibrium)", field="equilibrium")
    orbit = equilibrium.orbit
    if orbit.radius <= R_EARTH:
        raise InputError(f"orbit radius = {orbit.radius} m: below Earth's surface "
                         f"({R_EARTH} m)", field="orbit")
    if orbit.mu != MU_EARTH:
        raise InputError(f"orbit mu = {orbit.mu}: the simulator's gravity model is Earth's "
                         f"(mu = {MU_EARTH})", field="orbit")
    T = _duration(orbit, orbits, t_span)
    if not T <= MAX_ORBITS * orbit.period:
        raise InputError(f"duration {T:.6g} s = {T / orbit.period:.3g} orbits: longer than "
                         f"MAX_ORBITS = {MAX_ORBITS:g} orbits", field="orbits")
    N, L = equilibrium.nsats, equilibrium.nlinks
    if perturbation is None:
        pert = np.zeros((N, 6))
    else:
        pert = real_array("perturbation", perturbation, shape=(N, 6))
    if abs(real_scalar("inclination", inclination)) > math.pi:
        raise InputError(f"inclination = {inclination!r} rad: |inclination| must be <= pi; "
                         f"the unit is radians (for degrees use "
                         f"np.radians({inclination!r}))", field="inclination")
    if abs(real_scalar("raan", raan)) > 2 * math.pi:
        raise InputError(f"raan = {raan!r} rad: |raan| must be <= 2 pi; the unit is radians "
                         f"(for degrees use np.radians({raan!r}))", field="raan")
    if reference_start not in REFERENCE_STARTS:
        raise InputError(f"reference_start = {shown(reference_start)!r}: must be one of "
                         f"{REFERENCE_STARTS}", field="reference_start")
    if control_period is not None:
        control_period = real_scalar("control_period", control_period, positive=True)
        if control_period > T:
            raise InputError(f"control_period = {control_period} s is longer than the run "
                             f"({T} s)", field="control_period")
        if T / control_period > MAX_STEPS:
            raise InputError(f"control_period = {control_period:.3g} s: {T / control_period:.3g} "
                             f"held segments, more than MAX_STEPS = {MAX_STEPS:g}",
                             field="control_period")
    if max_thrust is not None:
        max_thrust = real_scalar("max_thrust", max_thrust, positive=True)
    if max_alpha is not None:
        max_alpha = real_array("max_alpha", max_alpha, nonnegative=True)
        if max_alpha.ndim > 1:
            raise DimensionError(f"max_alpha has shape {max_alpha.shape}: expected a scalar "
                                 f"or ({L},)", field="max_alpha")
        if max_alpha.ndim == 1 and max_alpha.shape != (L,):
            raise DimensionError(f"max_alpha has shape {max_alpha.shape}: expected a scalar "
                                 f"or ({L},)", field="max_alpha")
    if isp is not None:
        isp = real_scalar("isp", isp, positive=True)
    samples_per_orbit = real_scalar("samples_per_orbit", samples_per_orbit, positive=True)
    if t_eval is None:
        if samples_per_orbit * T / orbit.period > MAX_SAMPLES:
            raise InputError(f"samples_per_orbit = {samples_per_orbit:.3g}: "
                             f"{samples_per_orbit * T / orbit.period:.3g} output samples, more "
                             f"than MAX_SAMPLES = {MAX_SAMPLES:g}", field="samples_per_orbit")
        nout = max(2, int(math.ceil(int(samples_per_orbit) * T / orbit.period)) + 1)
        t_eval = np.linspace(0.0, T, nout)
    else:
        t_eval = real_array("t_eval", t_eval, ndim=1)
        if t_eval.size > MAX_SAMPLES:
            raise InputError(f"t_eval has {t_eval.size} times, more than MAX_SAMPLES = "
                             f"{MAX_SAMPLES:g}", field="t_eval")
        if t_eval.size < 1 or (np.diff(t_eval) <= 0).any() or t_eval[0] < 0 \
                or t_eval[-1] > T:
            raise InputError(f"t_eval must be increasing within [0, {T}] s", field="t_eval")
    rtol = real_scalar("rtol", rtol, positive=True)
    if not RTOL_RANGE[0] <= rtol <= RTOL_RANGE[1]:
        raise InputError(f"rtol = {rtol:g}: must be in [{RTOL_RANGE[0]:g}, {RTOL_RANGE[1]:g}]",
                         field="rtol")
    atol = real_scalar("atol", atol, positive=True)
    if not atol >= ATOL_MIN:
        raise InputError(f"atol = {atol:g} m: must be >= {ATOL_MIN:g} m (a smaller one stalls "
                         f"the step size)", field="atol")
    if method not in METHODS:
        raise InputError(f"method = {shown(method)!r}: must be one of {tuple(METHODS)}",
                         field="method")
    if collision_distance is not None:
        collision_distance = real_scalar("collision_distance", collision_distance,
                                         nonnegative=True)
    if beam_clearance is not None:
        beam_clearance = real_scalar("beam_clearance", beam_clearance, nonnegative=True)
    if max_step is not None:
        max_step = real_scalar("max_step", max_step, positive=True)
        if T / max_step > MAX_STEPS:
            raise InputError(f"max_step = {max_step:.3g} s: at least {T / max_step:.3g} steps, "
                             f"more than MAX_STEPS = {MAX_STEPS:g}", field="max_step")
    return _Settings(T=T, perturbation=pert, t_eval=t_eval, control_period=control_period,
                     max_thrust=max_thrust, max_alpha=max_alpha, isp=isp, rtol=rtol,
                     atol=atol, collision_distance=collision_distance,
                     beam_clearance=beam_clearance, max_step=max_step,
                     solver=METHODS[method])


def _duration(orbit, orbits, t_span):
    """Length of the run, s, from exactly one of ``orbits`` and ``t_span``."""
    if (orbits is None) == (t_span is None):
        raise InputError("give exactly one of orbits= (number of orbits) or t_span= "
                         "(seconds)", field="orbits")
    if orbits is not None:
        return real_scalar("orbits", orbits, positive=True) * orbit.period
    if np.ndim(t_span) == 0:
        return real_scalar("t_span", t_span, positive=True)
    ts = real_array("t_span", t_span, shape=(2,))
    if ts[0] != 0.0 or not ts[1] > 0:
        raise InputError(f"t_span = {ts.tolist()}: expected (0, T) with T > 0 s",
                         field="t_span")
    return float(ts[1])


# --------------------------------------------------------------- initial state
def _initial_state(eq, kernel, hill0, inclination, raan, reference_start, j2):
    """State vector ``y0`` (layout of :mod:`~momex_opt.sim.dynamics`) for Hill states ``hill0``."""
    ref0 = reference_initial_state(eq.orbit.radius, inclination, raan, reference_start, j2=j2)
    R0, V0 = ref0[:3], ref0[3:]
    C0, om0 = dynamics.hill_basis(R0, V0, dynamics.gravity(R0, kernel.mu, kernel.j2,
                                                           kernel.re))
    d0, w0 = dynamics.hill_to_relative(hill0, C0, om0)
    return np.concatenate([ref0, d0.ravel(), w0.ravel(), np.zeros(eq.nsats)])


# ----------------------------------------------------------------------- events
def _pair_index(N):
    return np.triu_indices(N, k=1)


def _beam_pairs(links, N):
    """(satellite k, link l) pairs with k not an end of l."""
    L = links.shape[0]
    k, l = np.meshgrid(np.arange(N), np.arange(L), indexing="ij")
    k, l = k.ravel(), l.ravel()
    keep = (k != links[l, 0]) & (k != links[l, 1])
    return k[keep], l[keep]


def min_pair_distance(pos, pairs):
    """Smallest distance between the listed satellite pairs, m."""
    i, j = pairs
    r = pos[i] - pos[j]
    return float(np.sqrt(np.min(np.sum(r * r, axis=1))))


def min_beam_distance(pos, links, kl):
    """Smallest distance of a satellite from another pair's beam segment, m."""
    k, l = kl
    a, b = pos[links[l, 0]], pos[links[l, 1]]
    ab = b - a
    s = np.clip(np.sum((pos[k] - a) * ab, axis=1) / np.sum(ab * ab, axis=1), 0.0, 1.0)
    r = pos[k] - (a + s[:, None] * ab)
    return float(np.sqrt(np.min(np.sum(r * r, axis=1))))


def _events(eq, hill0, collision_distance, beam_clearance):
    """Terminal event functions ``g(t, y)`` (zero at the threshold, > 0 while clear).

    Returns
    -------
    dict
        ``{"hill_limit": g, "collision": g, "beam_crossing": g}``, the last two only
        where they apply.

    Raises
    ------
    InputError
        The formation starts inside a threshold.
    """
    N, L = eq.nsats, eq.nlinks
    links = np.array(eq.links)
    pos = slice(6, 6 + 3 * N)
    check_hill_extent(hill0[:, :3], eq.orbit, field="perturbation")
    r2_limit = (HILL_EXTENT_LIMIT * eq.orbit.radius) ** 2
    events = {"hill_limit": lambda t, y: r2_limit - float(np.max(
        np.sum(y[pos].reshape(N, 3) ** 2, axis=1)))}
    if collision_distance is not None and N > 1:
        pairs = _pair_index(N)
        if min_pair_distance(hill0[:, :3], pairs) <= collision_distance:
            raise InputError(f"two satellites start closer than collision_distance = "
                             f"{collision_distance} m", field="perturbation")
        events["collision"] = lambda t, y: (
            min_pair_distance(y[pos].reshape(N, 3), pairs) - collision_distance)
    kl = _beam_pairs(links, N) if (beam_clearance is not None and L > 0) else None
    if kl is not None and kl[0].size:
        if min_beam_distance(hill0[:, :3], links, kl) <= beam_clearance:
            raise InputError(f"a satellite starts within beam_clearance = {beam_clearance} m "
                             f"of another pair's beam", field="perturbation")
        events["beam_crossing"] = lambda t, y: (
            min_beam_distance(y[pos].reshape(N, 3), links, kl) - beam_clearance)
    return events


_EVENT_STATUS = {
    "collision": (SimStatus.COLLISION, "two satellites closer than the collision distance"),
    "beam_crossing": (SimStatus.BEAM_CROSSING, "a satellite crossed another pair's beam line"),
    "hill_limit": (SimStatus.HILL_LIMIT, f"a satellite strayed beyond {HILL_EXTENT_LIMIT:g} x "
                   f"the orbit radius from the reference, outside the Hill model's validity"),
}


# --------------------------------------------------------------------- commands
def _controller_name(ctrl):
    """Class name of a controller; a combination lists its members."""
    name = type(ctrl).__name__
    if isinstance(ctrl, CombinedController) and ctrl.controllers:
        name += "[" + ", ".join(_controller_name(c) for c in ctrl.controllers) + "]"
    return name


class _Actuators:
    """Turns a controller's :class:`Command` into the applied ``(thrust, alpha)``.

    Checks shape and finiteness (the error names the controller, the time and the
    field), fills in the defaults (no thrust, the nominal forces), clips
    ``alpha >= 0`` and to ``max_alpha``, and saturates each thrust vector at
    ``max_thrust``.
    """

    def __init__(self, eq, ctrl, max_thrust, max_alpha):
        self.N, self.L = eq.nsats, eq.nlinks
        self.no_thrust = np.zeros((self.N, 3))
        self.nominal_alpha = np.array(eq.alpha, dtype=float)
        self.name = _controller_name(ctrl)
        self.max_thrust, self.max_alpha = max_thrust, max_alpha

    def __call__(self, cmd, t):
        thrust = self.no_thrust if cmd.thrust is None else np.asarray(cmd.thrust, float)
        alpha = self.nominal_alpha if cmd.alpha is None else np.asarray(cmd.alpha, float)
        if thrust.shape != (self.N, 3):
            raise DimensionError(f"controller thrust has shape {thrust.shape}: expected "
                                 f"({self.N}, 3)", field="controller")
        if alpha.shape != (self.L,):
            raise DimensionError(f"controller alpha has shape {alpha.shape}: expected "
                                 f"({self.L},)", field="controller")
        for field_name, value in (("thrust", thrust), ("alpha", alpha)):
            if not np.isfinite(value).all():
                raise InputError(f"controller {self.name} returned a non-finite "
                                 f"{field_name} at t = {float(t):.9g} s: commands must be finite",
                                 field=field_name)
        alpha = np.maximum(alpha, 0.0)
        if self.max_alpha is not None:
            alpha = np.minimum(alpha, self.max_alpha)
        if self.max_thrust is not None:
            mag = np.sqrt(np.sum(thrust * thrust, axis=1))
            over = mag > self.max_thrust
            if over.any():
                thrust = thrust.copy()
                thrust[over] *= (self.max_thrust / mag[over])[:, None]
        return thrust, alpha


# -------------------------------------------------------------------- integrate
@dataclass
class _Trajectory:
    """What the integration step produced: output samples and how the run ended."""

    t: list = field(default_factory=list)
    y: list = field(default_factory=list)
    thrust: list = field(default_factory=list)
    alpha: list = field(default_factory=list)
    nfev: int = 0
    solve_time: float = 0.0
    status: SimStatus = SimStatus.COMPLETED
    message: str = "The solver successfully reached the end of the integration interval."
    t_events: dict = field(default_factory=dict)


def _segments(T, control_period):
    """Edges of the held segments ``0, T_c, 2 T_c, ..., T`` (just ``0, T`` without hold)."""
    if control_period is None:
        return np.array([0.0, T])
    ksamp = int(math.ceil(T / control_period - 1e-12))
    # the last edge is T itself (k T_c can round below T)
    return np.append(np.arange(ksamp) * control_period, T)


#: The explicit integrators: their steps are bounded by the fastest mode.
EXPLICIT = (RK23, RK45, DOP853)
#: Largest lower bound ``T |lambda| / pi`` on the steps of a stiff continuous law. The
#: integrator takes ~25x more at the default tolerances: ~17 ms of wall time per unit
#: of the bound was measured (kp = 1e3 and 1e4 1/s^2 over 56 s, 2-core machine), so
#: 1e5 is about half an hour.
MAX_STIFF_STEPS = 1e5


def _check_stiffness(ctrl, settings):
    """Refuse a continuous law too stiff for an explicit integrator: with ``|lambda|``
    its fastest rate (1/s), a step cannot exceed about ``pi / |lambda|`` (two steps per
    period of an oscillatory mode; the real-axis stability limit of DOP853 is ~3.3),
    so the run needs at least ``T |lambda| / pi`` steps. Above ``MAX_STIFF_STEPS`` it
    would run for more than half an hour (``kp = 1e12`` 1/s^2 over 56 s: days). Implicit methods are not checked (they
    were no way out here either: Radau at ``kp = 1e6`` over 56 s ran past 100 s)."""
    fast = ctrl.fastest_rate()
    if fast is None:
        return
    rate, name = fast
    steps = settings.T * rate / math.pi
    if not steps <= MAX_STIFF_STEPS:          # NaN too
        raise InputError(f"{name}: continuous control this stiff (fastest closed-loop rate "
                         f"{rate:.3g} 1/s) needs at least {steps:.3g} steps of an explicit "
                         f"integrator over the {settings.T:.6g} s run, more than "
                         f"MAX_STIFF_STEPS = {MAX_STIFF_STEPS:g} (~17 ms of wall time "
                         f"each); lower the gains or sample the law (control_period)",
                         field=name)


def _integrate(kernel, eq, y0, ctrl, act, settings, events, show_progress=None):
    """Fly the run: one solver loop over the held segments (one segment if continuous).

    Continuous control calls the controller inside the right-hand side; under
    sample-and-hold it is called once at the start of each segment and its command
    held. Each segment gets a fresh solver (the command jumps there), started with
    the last step size of the previous one. Output at ``settings.t_eval`` uses the
    solver's dense output, and a terminal event is located on it with ``brentq``, as
    :func:`scipy.integrate.solve_ivp` does. A progress bar (:func:`momex_opt.progress.progress`,
    ``show_progress``) counts simulated seconds, updated per accepted step.
    """
    ctrl.setup(SimContext(equilibrium=eq, n=eq.n, t0=0.0, duration=settings.T,
                          control_period=settings.control_period,
                          max_thrust=settings.max_thrust, max_alpha=settings.max_alpha))
    t_start = time.perf_counter()
    held = settings.control_period is not None
    if not held and settings.solver in EXPLICIT:
        _check_stiffness(ctrl, settings)
    max_step = settings.max_step
    if max_step is None:
        # passes are caught between accepted steps; the Hill limit varies slowly
        close = {"collision", "beam_crossing"} & set(events)
        max_step = eq.orbit.period / 50 if close else np.inf
    atol = _atol_vector(eq, settings)
    edges = _segments(settings.T, settings.control_period)
    out = _Trajectory(t_events={name: np.zeros(0) for name in events})
    y, h = y0, None
    bar = progress_bar(total=settings.T, desc="simulate", unit="s", unit_scale=True,
                       enabled=show_progress)
    for k in range(edges.size - 1):
        ta, tb, last = edges[k], edges[k + 1], k == edges.size - 2
        if held:
            thrust, alpha = act(ctrl.command(ta, kernel.hill(y, kernel.frame(y))), ta)
            fun = _held_rhs(kernel, thrust, alpha)
        else:
            fun = _continuous_rhs(kernel, ctrl, act)
        solver = settings.solver(fun, ta, y, tb, rtol=settings.rtol, atol=atol,
                                 max_step=max_step,
                                 first_step=None if h is None else min(h, tb - ta))
        h = _run_segment(solver, events, settings.t_eval, last, out, bar)
        if held:
            out.thrust.extend([thrust] * (len(out.t) - len(out.thrust)))
            out.alpha.extend([alpha] * (len(out.t) - len(out.alpha)))
        if out.status is not SimStatus.COMPLETED:
            break
        y = solver.y
    bar.close()
    if not held:
        for t, yk in zip(out.t, out.y):
            thrust, alpha = act(ctrl.command(t, kernel.hill(yk, kernel.frame(yk))), t)
            out.thrust.append(thrust)
            out.alpha.append(alpha)
    out.solve_time = time.perf_counter() - t_start
    return out


def _atol_vector(eq, settings):
    """Absolute tolerances per state entry: ``rtol`` scaled by the orbit for the
    reference, ``atol`` (m) and ``atol n`` (m/s, m/s of delta-v) for the satellites."""
    N, n, r, rtol, atol = eq.nsats, eq.n, eq.orbit.radius, settings.rtol, settings.atol
    return np.concatenate([np.full(3, rtol * r), np.full(3, rtol * r * n),
                           np.full(3 * N, atol), np.full(3 * N, atol * n),
                           np.full(N, atol * n)])


def _continuous_rhs(kernel, ctrl, act):
    """``f(t, y)`` with the controller evaluated at every call."""
    frame, hill, rhs = kernel.frame, kernel.hill, kernel.rhs

    def fun(t, y):
        fr = frame(y)
        thrust, alpha = act(ctrl.command(t, hill(y, fr)), t)
        return rhs(t, y, alpha, thrust, fr)

    return fun


def _held_rhs(kernel, thrust, alpha):
    """``f(t, y)`` with a held command."""
    rhs = kernel.rhs
    return lambda t, y: rhs(t, y, alpha, thrust)


def _run_segment(solver, events, t_eval, last, out, bar):
    """Step ``solver`` to its end, appending output samples and any terminal event.

    Output times are those of ``t_eval`` in ``[t0, t_bound)`` (``[t0, t_bound]`` for the
    last segment); they, and event roots, are evaluated on the step's dense output.
    Sets ``out.status`` / ``out.message`` when the run stops. Returns the last
    accepted step size not cut short by the segment end (s), to start the next one.
    """
    t_end = solver.t_bound
    g = [ev(solver.t, solver.y) for ev in events.values()]
    i_eval = np.searchsorted(t_eval, solver.t, side="left")
    h = None
    while solver.status == "running":
        message = solver.step()
        if solver.status == "failed":
            out.status, out.message = SimStatus.FAILED, f"integration failed: {message}"
            break
        t_old, t, y = solver.t_old, solver.t, solver.y
        bar.update(t - t_old)
        if t < t_end or h is None:
            h = solver.step_size
        sol = None
        hit = None
        if events:
            g_new = [ev(t, y) for ev in events.values()]
            crossed = [i for i, (a, b) in enumerate(zip(g, g_new))
                       if (a <= 0 <= b) or (a >= 0 >= b)]
            if crossed:
                sol = solver.dense_output()
                hit = _first_root(events, crossed, sol, t_old, t)
                t = hit[1]
            g = g_new
        side = "right" if (last or t < t_end or hit) else "left"
        i_new = np.searchsorted(t_eval, t, side=side)
        if i_new > i_eval:
            sol = sol or solver.dense_output()
            te = t_eval[i_eval:i_new]
            out.t.extend(te.tolist())
            out.y.extend(np.atleast_2d(sol(te).T))
            i_eval = i_new
        if hit:
            name, t_hit = hit
            kind, what = _EVENT_STATUS[name]
            out.t_events[name] = np.array([t_hit])
            out.t.append(t_hit)
            out.y.append(sol(t_hit))
            out.status, out.message = kind, f"stopped at t = {t_hit:.6g} s: {what}"
            break
    out.nfev += solver.nfev
    return h


def _first_root(events, crossed, sol, t_old, t):
    """``(name, time)`` of the earliest root among the events that changed sign."""
    names = list(events)
    roots = [(brentq(lambda s, g=events[names[i]]: g(s, sol(s)), t_old, t,
                     xtol=4 * _EPS, rtol=4 * _EPS), names[i]) for i in crossed]
    t_hit, name = min(roots, key=lambda r: r[0])
    return name, t_hit


def _check_distinct(ctrl, seen=None):
    """Refuse a controller object listed twice (it would act twice per step, and a
    stateful one would be set up twice), also inside nested combinations."""
    seen = set() if seen is None else seen
    for c in ctrl.controllers if isinstance(ctrl, CombinedController) else [ctrl]:
        if id(c) in seen:
            raise InputError(f"controller: the same controller object appears twice "
                             f"({_controller_name(c)}); build one object per law",
                             field="controller")
        seen.add(id(c))
        if isinstance(c, CombinedController):
            _check_distinct(c, seen)


# ------------------------------------------------------------- controller logs
def controller_logs(ctrl):
    """The per-step logs of a run's controllers, ``{name: log}``.

    The hook: a controller that keeps a record of its steps exposes it as an attribute
    ``log`` (anything but None), replaced by a new object in each ``setup``; its key is
    the controller's ``name`` attribute if it has one, else its class name (``#2``,
    ``#3``, ... appended when two keys collide). The members of a
    :class:`~momex_opt.sim.CombinedController` are visited in order. Called once after
    the run, so the result holds the logs of that run.
    """
    members = ctrl.controllers if isinstance(ctrl, CombinedController) else [ctrl]
    out = {}
    for c in members:
        if isinstance(c, CombinedController):
            items = controller_logs(c).items()
        elif getattr(c, "log", None) is not None:
            name = getattr(c, "name", None)
            items = [(name if isinstance(name, str) and name else type(c).__name__, c.log)]
        else:
            items = []
        for key, log in items:
            base, k = key, 2
            while key in out:
                key, k = f"{base}#{k}", k + 1
            out[key] = log
    return out


# --------------------------------------------------------------------- assemble
def _controller_settings(ctrl):
    """``{"controller": name}`` of the run's control law, with the gains ``kp`` (1/s^2)
    and ``kd`` (1/s) per satellite when exactly one PD law acts."""
    flat, todo = [], [ctrl]
    while todo:
        c = todo.pop(0)
        if isinstance(c, CombinedController):
            todo = list(c.controllers) + todo
        else:
            flat.append(c)
    out = {"controller": _controller_name(ctrl)}
    pd = [c for c in flat if isinstance(c, PDController)]
    if len(pd) == 1:
        out["kp"], out["kd"] = pd[0].kp.tolist(), pd[0].kd.tolist()
    return out


def _assemble(eq, kernel, out, y0, hill0, act, ctrl, settings, method, j2, inclination, raan,
              reference_start):
    """Build the :class:`SimulationResult` from the integration output."""
    N, L = eq.nsats, eq.nlinks
    if out.t:
        t_out, Y = np.array(out.t, dtype=float), np.array(out.y)
        thr, alp = out.thrust, out.alpha
    else:
        t_out, Y = np.array([0.0]), y0[None, :]
        thr, alp = zip(*[act(ctrl.command(0.0, hill0), 0.0)])
    ntimes = t_out.size
    hill = np.empty((ntimes, N, 6))
    for k in range(ntimes):
        hill[k] = kernel.hill(Y[k], kernel.frame(Y[k]))
    dv_hist = Y[:, 6 + 6 * N:]
    dv = dv_hist[-1]
    prop = None if settings.isp is None else kernel.masses * (
        1.0 - np.exp(-dv / (G0 * settings.isp)))
    return SimulationResult(
        t=t_out, hill=hill, alpha=np.array(alp).reshape(ntimes, L),
        thrust=np.array(thr).reshape(ntimes, N, 3), delta_v_history=dv_hist, delta_v=dv,
        propellant=prop, reference=Y[:, :6], equilibrium=eq,
        success=out.status is SimStatus.COMPLETED, status=out.status, message=out.message,
        solver=method, nfev=int(out.nfev), solve_time=out.solve_time, t_events=out.t_events,
        controller_logs=controller_logs(ctrl),
        settings=dict(**_controller_settings(ctrl), j2=bool(j2),
                      inclination=float(inclination), raan=float(raan),
                      reference_start=reference_start, control_period=settings.control_period,
                      max_thrust=settings.max_thrust, isp=settings.isp, rtol=settings.rtol,
                      atol=settings.atol, method=method, duration=settings.T,
                      collision_distance=settings.collision_distance,
                      beam_clearance=settings.beam_clearance))


# -------------------------------------------------------------------- simulate
def simulate(equilibrium, orbits=None, t_span=None, controller=None, j2=True,
             perturbation=None, inclination=DEFAULT_INCLINATION, raan=0.0,
             reference_start="j2_mean", control_period=None, max_thrust=None,
             max_alpha=None, isp=None, samples_per_orbit=100, t_eval=None,
             rtol=1e-10, atol=1e-8, method="DOP853", collision_distance=0.1,
             beam_clearance=0.1, max_step=None, check=False, progress=None):
    """Simulate a formation with the nonlinear model of Eq. (44).

    Parameters
    ----------
    equilibrium : Equilibrium
        Nominal formation; the satellites start at its positions at rest in the Hill
        frame, plus ``perturbation``.
    orbits : float, optional
        Duration in orbital periods of the nominal orbit. Give this or ``t_span``.
    t_span : float or (0, T), optional
        Duration, s.
    controller : Controller, list of Controller, or None
        Control laws (:mod:`momex_opt.sim.controllers`). None: nominal constant alpha,
        no thrust.
    j2 : bool
        Include Earth's J2 (for satellites and reference alike).
    perturbation : array_like, shape (N, 6), optional
        Initial Hill-frame offsets per satellite ``[dx, dy, dz, dx', dy', dz']``, m and
        m/s, as in Eq. (46).
    inclination : float
        Inclination of the reference orbit, **rad**, ``|inclination| <= pi`` (default
        45 deg, module docstring); convert degrees with ``np.radians``. (The CLI's
        ``--inclination-deg`` takes degrees.)
    raan : float
        Right ascension of the ascending node, **rad**, ``|raan| <= 2 pi``.
    reference_start : {"circular", "j2_circular", "j2_mean"}
        Speed of the reference at the start, see
        :func:`~momex_opt.sim.frames.reference_initial_state`. Default ``"j2_mean"``.
    control_period : float, optional
        Sample-and-hold period, s: the controller is called at ``0, T_c, 2 T_c, ...`` and
        its command held. None: continuous control.
    max_thrust : float, optional
        Thruster saturation, m/s^2: the commanded acceleration vector of each satellite
        is scaled down to this norm.
    max_alpha : float or array_like, shape (L,), optional
        Upper limit of the exchange forces, N. (The lower limit 0 always applies.)
    isp : float, optional
        Specific impulse, s, for the propellant estimate.
    samples_per_orbit : int
        Output samples per orbit (ignored with ``t_eval``).
    t_eval : array_like, optional
        Output times, s, increasing within the run.
    rtol, atol : float
        Integrator tolerances: relative, and absolute on relative positions (m; the
        rates use ``atol * n``).
    method : str
        Integrator, one of :data:`METHODS` (the methods of
        :func:`scipy.integrate.solve_ivp`; default ``"DOP853"``).
    collision_distance : float or None
        Stop if two satellites come closer than this, m (None: no check).
    beam_clearance : float or None
        Stop if a satellite comes closer than this to the beam segment of a link it is
        not part of, m (None: no check).
    max_step : float, optional
        Largest integrator step, s. Events are sign changes between accepted steps, so
        a pass shorter than a step can be missed. Default: a fiftieth of the orbital
        period when an event is active (a pass at relative speed v is caught when
        v * max_step is below the threshold), unbounded otherwise.
    check : bool
        Raise :class:`SolveFailed` on integration failure.
    progress : bool, optional
        Show a progress bar over the simulated seconds (None: when standard error is a
        terminal, see :mod:`momex_opt.progress`).

    Returns
    -------
    SimulationResult

    Raises
    ------
    InputError
        Bad input (see module docstring), raised before integration (also the same
        controller object listed twice, field ``controller``); a continuous law too
        stiff for an explicit ``method`` (at least ``T |lambda| / pi`` steps for its
        fastest rate ``|lambda|``, more than ``MAX_STIFF_STEPS``; field ``kp``, ``kd``, ``K`` or ``damping``); a
        non-finite controller command, raised before it is integrated.
    SolveFailed
        With ``check=True``, when the integrator fails.

    References
    ----------
    Eq. (44)-(47), Sec. V.
    """
    j2 = boolean("j2", j2)
    check = boolean("check", check)
    if progress is not None:
        progress = boolean("progress", progress)
    settings = _validate(equilibrium, orbits, t_span, perturbation, inclination, raan,
                         reference_start, control_period, max_thrust, max_alpha, isp,
                         samples_per_orbit, t_eval, rtol, atol, method, collision_distance,
                         beam_clearance, max_step)
    eq = equilibrium
    kernel = dynamics.EnckeKernel(eq.masses, eq.links, MU_EARTH, J2_EARTH if j2 else 0.0,
                                  R_EARTH)
    hill0 = np.zeros((eq.nsats, 6))
    hill0[:, :3] = eq.positions
    hill0 += settings.perturbation
    y0 = _initial_state(eq, kernel, hill0, inclination, raan, reference_start, j2)
    events = _events(eq, hill0, settings.collision_distance, settings.beam_clearance)
    ctrl = as_controller(controller)
    _check_distinct(ctrl)
    act = _Actuators(eq, ctrl, settings.max_thrust, settings.max_alpha)
    out = _integrate(kernel, eq, y0, ctrl, act, settings, events, progress)
    result = _assemble(eq, kernel, out, y0, hill0, act, ctrl, settings, method, j2,
                       inclination, raan, reference_start)
    if check and result.status is SimStatus.FAILED:
        raise SolveFailed(f"integration failed: {result.message}", result=result)
    return result
