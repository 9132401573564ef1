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
Relative states are integrated Encke-style (:mod:`momex_opt.sim.dynamics`).

Default inclination
-------------------
The paper gives none. ``DEFAULT_INCLINATION`` is 45 deg, a mid-inclination chosen so
that J2 has both its in-plane (radial) and its out-of-plane (nodal) differential
effects; equatorial orbits see no out-of-plane J2 forcing at all. The
``inclination`` argument changes it; :mod:`momex_opt.sim.section5` reports how the
J2 results depend on it.

Failure policy
--------------
Bad input raises :class:`~momex_opt.exceptions.InputError` before integration. An
integration failure returns the result with ``success=False``, ``status=FAILED`` and
the solver's message (or raises :class:`~momex_opt.exceptions.SolveFailed` with
``check=True``); a run stopped by a collision or beam-crossing event returns
``success=False`` with status ``COLLISION`` / ``BEAM_CROSSING`` and the event time.
"""

import enum
import math
import time
from dataclasses import dataclass, field
from typing import Optional

import numpy as np
from scipy.integrate import solve_ivp

from .._validate import real_array, real_scalar
from ..constants import J2_EARTH, MU_EARTH, R_EARTH
from ..exceptions import DimensionError, InputError, SolveFailed
from ..formation import Equilibrium
from . import dynamics
from .controllers import SimContext, as_controller
from .frames import REFERENCE_STARTS, hill_to_eci, reference_initial_state

#: Default inclination of the reference orbit, rad (45 deg; see module docstring).
DEFAULT_INCLINATION = math.radians(45.0)
#: Standard gravity for the rocket equation, m/s^2.
G0 = 9.80665


class SimStatus(enum.Enum):
    """How a simulation ended."""

    COMPLETED = "completed"
    COLLISION = "collision"
    BEAM_CROSSING = "beam_crossing"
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


# ------------------------------------------------------------------------ input
def _validate(equilibrium, orbits, t_span, perturbation, inclination, raan, reference_start,
              control_period, max_thrust, max_alpha, isp, samples_per_orbit, rtol, atol,
              collision_distance, beam_clearance):
    if not isinstance(equilibrium, Equilibrium):
        raise InputError(f"equilibrium = {equilibrium!r}: must be an Equilibrium "
                         f"(see chain_equilibrium, solve_equilibrium)", field="equilibrium")
    orbit = equilibrium.orbit
    if orbit.radius <= R_EARTH:
        raise InputError(f"orbit radius = {orbit.radius} m: below Earth's surface "
                         f"({R_EARTH} m)", field="orbit")
    if orbit.mu != MU_EARTH:
        raise InputError(f"orbit mu = {orbit.mu}: the simulator's gravity model is Earth's "
                         f"(mu = {MU_EARTH})", field="orbit")
    if (orbits is None) == (t_span is None):
        raise InputError("give exactly one of orbits= (number of orbits) or t_span= "
                         "(seconds)", field="orbits")
    if orbits is not None:
        T = real_scalar("orbits", orbits, positive=True) * orbit.period
    else:
        if np.ndim(t_span) == 0:
            T = real_scalar("t_span", t_span, positive=True)
        else:
            ts = real_array("t_span", t_span, shape=(2,))
            if ts[0] != 0.0 or not ts[1] > 0:
                raise InputError(f"t_span = {ts.tolist()}: expected (0, T) with T > 0 s",
                                 field="t_span")
            T = float(ts[1])
    N = equilibrium.nsats
    if perturbation is None:
        pert = np.zeros((N, 6))
    else:
        pert = real_array("perturbation", perturbation, shape=(N, 6))
    real_scalar("inclination", inclination)
    real_scalar("raan", raan)
    if reference_start not in REFERENCE_STARTS:
        raise InputError(f"reference_start = {reference_start!r}: must be one of "
                         f"{REFERENCE_STARTS}", field="reference_start")
    if control_period is not None:
        control_period = real_scalar("control_period", control_period, positive=True)
        if control_period > T:
            raise InputError(f"control_period = {control_period} s is longer than the run "
                             f"({T} s)", field="control_period")
    if max_thrust is not None:
        max_thrust = real_scalar("max_thrust", max_thrust, positive=True)
    if max_alpha is not None:
        max_alpha = real_array("max_alpha", max_alpha, nonnegative=True)
    if isp is not None:
        isp = real_scalar("isp", isp, positive=True)
    samples_per_orbit = int(real_scalar("samples_per_orbit", samples_per_orbit, positive=True))
    rtol = real_scalar("rtol", rtol, positive=True)
    atol = real_scalar("atol", atol, positive=True)
    if collision_distance is not None:
        collision_distance = real_scalar("collision_distance", collision_distance,
                                         nonnegative=True)
    if beam_clearance is not None:
        beam_clearance = real_scalar("beam_clearance", beam_clearance, nonnegative=True)
    return (T, pert, control_period, max_thrust, max_alpha, isp, samples_per_orbit, rtol,
            atol, collision_distance, beam_clearance)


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


# -------------------------------------------------------------------- simulate
def simulate(equilibrium, orbits=None, t_span=None, controller=None, j2=True,
             perturbation=None, inclination=DEFAULT_INCLINATION, raan=0.0,
             reference_start="j2_mean", control_period=None, max_thrust=None,
             max_alpha=None, isp=None, samples_per_orbit=100, t_eval=None,
             rtol=1e-10, atol=1e-8, method="DOP853", collision_distance=0.1,
             beam_clearance=0.1, max_step=None, check=False):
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
        Inclination of the reference orbit, rad (default 45 deg, module docstring).
    raan : float
        Right ascension of the ascending node, rad.
    reference_start : {"circular", "j2_local", "j2_mean"}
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
        :func:`scipy.integrate.solve_ivp` method (default ``"DOP853"``).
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

    Returns
    -------
    SimulationResult

    Raises
    ------
    InputError
        Bad input (see module docstring), raised before integration.
    SolveFailed
        With ``check=True``, when the integrator fails.

    References
    ----------
    Eq. (44)-(47), Sec. V.
    """
    (T, pert, control_period, max_thrust, max_alpha, isp, samples_per_orbit, rtol, atol,
     collision_distance, beam_clearance) = _validate(
        equilibrium, orbits, t_span, perturbation, inclination, raan, reference_start,
        control_period, max_thrust, max_alpha, isp, samples_per_orbit, rtol, atol,
        collision_distance, beam_clearance)
    eq = equilibrium
    N, L = eq.nsats, eq.nlinks
    n = eq.n
    masses = np.array(eq.masses)
    links = np.array(eq.links)
    if max_alpha is not None and max_alpha.ndim == 1 and max_alpha.shape != (L,):
        raise DimensionError(f"max_alpha has shape {max_alpha.shape}: expected a scalar or "
                             f"({L},)", field="max_alpha")
    mu, re = MU_EARTH, R_EARTH
    j2c = J2_EARTH if j2 else 0.0
    ctrl = as_controller(controller)
    ctrl.setup(SimContext(equilibrium=eq, n=n, t0=0.0))

    if t_eval is None:
        nout = max(2, int(math.ceil(samples_per_orbit * T / eq.orbit.period)) + 1)
        t_eval = np.linspace(0.0, T, nout)
    else:
        t_eval = real_array("t_eval", t_eval, ndim=1)
        if t_eval.size < 1 or (np.diff(t_eval) <= 0).any() or t_eval[0] < 0 \
                or t_eval[-1] > T:
            raise InputError(f"t_eval must be increasing within [0, {T}] s", field="t_eval")

    # initial state
    ref0 = reference_initial_state(eq.orbit.radius, inclination, raan, reference_start,
                                   j2=j2)
    hill0 = np.zeros((N, 6))
    hill0[:, :3] = eq.positions
    hill0 += pert
    R0, V0 = ref0[:3], ref0[3:]
    C0, om0 = dynamics.hill_basis(R0, V0, dynamics.gravity(R0, mu, j2c, re))
    d0, w0 = dynamics.hill_to_relative(hill0, C0, om0)
    y0 = np.concatenate([ref0, d0.ravel(), w0.ravel(), np.zeros(N)])

    pairs = _pair_index(N) if (collision_distance is not None and N > 1) else None
    kl = _beam_pairs(links, N) if (beam_clearance is not None and L > 0) else None
    if kl is not None and kl[0].size == 0:
        kl = None
    if pairs is not None and min_pair_distance(hill0[:, :3], pairs) <= collision_distance:
        raise InputError(f"two satellites start closer than collision_distance = "
                         f"{collision_distance} m", field="perturbation")
    if kl is not None and min_beam_distance(hill0[:, :3], links, kl) <= beam_clearance:
        raise InputError(f"a satellite starts within beam_clearance = {beam_clearance} m of "
                         f"another pair's beam", field="perturbation")

    ia, ib = 6, 6 + 3 * N

    def hill_of(y):
        R, V = y[0:3], y[3:6]
        A = dynamics.gravity(R, mu, j2c, re)
        C, om = dynamics.hill_basis(R, V, A)
        d = y[ia:ib].reshape(N, 3)
        w = y[ib:ib + 3 * N].reshape(N, 3)
        return dynamics.relative_to_hill(d, w, C, om), A, C, d, w

    def finalize(cmd):
        thrust = np.zeros((N, 3)) if cmd.thrust is None else np.asarray(cmd.thrust, float)
        alpha = np.array(eq.alpha) if cmd.alpha is None else np.asarray(cmd.alpha, float)
        if thrust.shape != (N, 3):
            raise DimensionError(f"controller thrust has shape {thrust.shape}: expected "
                                 f"({N}, 3)", field="controller")
        if alpha.shape != (L,):
            raise DimensionError(f"controller alpha has shape {alpha.shape}: expected "
                                 f"({L},)", field="controller")
        alpha = np.maximum(alpha, 0.0)
        if max_alpha is not None:
            alpha = np.minimum(alpha, max_alpha)
        if max_thrust is not None:
            mag = np.sqrt(np.sum(thrust * thrust, axis=1))
            over = mag > max_thrust
            if over.any():
                thrust = thrust.copy()
                thrust[over] *= (max_thrust / mag[over])[:, None]
        return thrust, alpha

    def forces_rhs(y, A, C, d, w, thrust, alpha):
        acc = dynamics.differential_gravity(y[0:3], d, mu, j2c, re)
        acc += dynamics.link_forces(d, links, alpha) / masses[:, None]
        acc += thrust @ C
        out = np.empty_like(y)
        out[0:3] = y[3:6]
        out[3:6] = A
        out[ia:ib] = w.ravel()
        out[ib:ib + 3 * N] = acc.ravel()
        out[ib + 3 * N:] = np.sqrt(np.sum(thrust * thrust, axis=1))
        return out

    def rhs_continuous(t, y):
        hill, A, C, d, w = hill_of(y)
        thrust, alpha = finalize(ctrl.command(t, hill))
        return forces_rhs(y, A, C, d, w, thrust, alpha)

    def rhs_held(t, y, thrust, alpha):
        R, V = y[0:3], y[3:6]
        A = dynamics.gravity(R, mu, j2c, re)
        C, _ = dynamics.hill_basis(R, V, A)
        d = y[ia:ib].reshape(N, 3)
        w = y[ib:ib + 3 * N].reshape(N, 3)
        return forces_rhs(y, A, C, d, w, thrust, alpha)

    events = []
    names = []
    if pairs is not None:
        def ev_collision(t, y, *args):
            return min_pair_distance(y[ia:ib].reshape(N, 3), pairs) - collision_distance
        ev_collision.terminal = True
        events.append(ev_collision)
        names.append("collision")
    if kl is not None:
        def ev_beam(t, y, *args):
            return min_beam_distance(y[ia:ib].reshape(N, 3), links, kl) - beam_clearance
        ev_beam.terminal = True
        events.append(ev_beam)
        names.append("beam_crossing")

    if max_step is None:
        max_step = eq.orbit.period / 50 if events else np.inf
    else:
        max_step = real_scalar("max_step", max_step, positive=True)
    ref_scale_r = eq.orbit.radius
    atol_vec = np.concatenate([np.full(3, rtol * ref_scale_r), np.full(3, rtol * ref_scale_r * n),
                               np.full(3 * N, atol), np.full(3 * N, atol * n),
                               np.full(N, atol * n)])
    opts = dict(method=method, rtol=rtol, atol=atol_vec, max_step=max_step)

    t_start = time.perf_counter()
    ts, ys, thr_out, alp_out = [], [], [], []
    nfev = 0
    status, message = SimStatus.COMPLETED, "The solver successfully reached the end of the integration interval."
    t_events = {k: np.zeros(0) for k in names}
    if control_period is None:
        sol = solve_ivp(rhs_continuous, (0.0, T), y0, t_eval=t_eval, events=events or None,
                        **opts)
        nfev = sol.nfev
        ts.append(sol.t)
        ys.append(sol.y.T)
        for tk, yk in zip(sol.t, sol.y.T):
            thrust, alpha = finalize(ctrl.command(tk, hill_of(yk)[0]))
            thr_out.append(thrust)
            alp_out.append(alpha)
        status, message = _status(sol, names, t_events)
        if status in (SimStatus.COLLISION, SimStatus.BEAM_CROSSING):
            _append_event(sol, ts, ys)
            thrust, alpha = finalize(ctrl.command(ts[-1][0], hill_of(ys[-1][0])[0]))
            thr_out.append(thrust)
            alp_out.append(alpha)
    else:
        ksamp = int(math.ceil(T / control_period - 1e-12))
        edges = np.minimum(np.arange(ksamp + 1) * control_period, T)
        y = y0
        for k in range(ksamp):
            ta, tb = edges[k], edges[k + 1]
            thrust, alpha = finalize(ctrl.command(ta, hill_of(y)[0]))
            last = k == ksamp - 1
            te = t_eval[(t_eval >= ta) & ((t_eval < tb) | (last & (t_eval <= tb)))]
            te_run = te if (te.size and te[-1] == tb) else np.append(te, tb)
            sol = solve_ivp(rhs_held, (ta, tb), y, t_eval=te_run, events=events or None,
                            args=(thrust, alpha), **opts)
            nfev += sol.nfev
            keep = np.isin(sol.t, te)
            ts.append(sol.t[keep])
            ys.append(sol.y.T[keep])
            thr_out.extend([thrust] * int(keep.sum()))
            alp_out.extend([alpha] * int(keep.sum()))
            status, message = _status(sol, names, t_events)
            if status is not SimStatus.COMPLETED:
                if status is not SimStatus.FAILED:
                    _append_event(sol, ts, ys)
                    thr_out.append(thrust)
                    alp_out.append(alpha)
                break
            y = sol.y[:, -1]
    solve_time = time.perf_counter() - t_start

    t_out = np.concatenate(ts) if ts else np.zeros(0)
    Y = np.concatenate(ys) if ys else np.zeros((0, y0.size))
    if t_out.size == 0:
        t_out, Y = np.array([0.0]), y0[None, :]
        thrust, alpha = finalize(ctrl.command(0.0, hill0))
        thr_out, alp_out = [thrust], [alpha]
    ntimes = t_out.size
    hill = np.empty((ntimes, N, 6))
    for k in range(ntimes):
        hill[k] = hill_of(Y[k])[0]
    dv_hist = Y[:, ib + 3 * N:]
    dv = dv_hist[-1] if ntimes else np.zeros(N)
    prop = None if isp is None else masses * (1.0 - np.exp(-dv / (G0 * isp)))
    result = SimulationResult(
        t=t_out, hill=hill,
        alpha=np.array(alp_out).reshape(ntimes, L), thrust=np.array(thr_out).reshape(ntimes, N, 3),
        delta_v_history=dv_hist, delta_v=dv, propellant=prop, reference=Y[:, :6],
        equilibrium=eq, success=status is SimStatus.COMPLETED, status=status,
        message=message, solver=method, nfev=int(nfev), solve_time=solve_time,
        t_events=t_events,
        settings=dict(j2=bool(j2), inclination=float(inclination), raan=float(raan),
                      reference_start=reference_start, control_period=control_period,
                      max_thrust=max_thrust, isp=isp, rtol=rtol, atol=atol, method=method,
                      duration=T))
    if check and status is SimStatus.FAILED:
        raise SolveFailed(f"integration failed: {message}", result=result)
    return result


def _append_event(sol, ts, ys):
    """Add the state at the first terminal event to the outputs."""
    for te, ye in zip(sol.t_events, sol.y_events):
        if len(te):
            ts.append(np.array([te[0]]))
            ys.append(np.array(ye[:1]))
            return


def _status(sol, names, t_events):
    if sol.status == -1:
        return SimStatus.FAILED, f"integration failed: {sol.message}"
    if sol.status == 1:
        for name, te in zip(names, sol.t_events):
            if len(te):
                t_events[name] = np.concatenate([t_events[name], te])
                kind = SimStatus.COLLISION if name == "collision" else SimStatus.BEAM_CROSSING
                what = ("two satellites closer than the collision distance"
                        if name == "collision" else
                        "a satellite crossed another pair's beam line")
                return kind, f"stopped at t = {te[0]:.6g} s: {what}"
    return SimStatus.COMPLETED, sol.message
