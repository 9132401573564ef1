"""The reconfiguration problem: what is asked, checked before any solver runs.

A formation leaves the equilibrium ``start`` (at rest at its positions, plus an
optional initial deviation) and must arrive at rest at the equilibrium ``target`` after
``duration`` seconds, spending as little propellant as possible. Exchange forces cost
no propellant, but they only push (0 <= alpha <= alpha_max) and they act along the
instantaneous line between the linked satellites; thrusters cost propellant.

Controls are held constant on ``intervals`` equal intervals (zero-order hold): one
alpha per link and one thrust acceleration per satellite and Hill axis. The exchange
forces of the last interval equal ``target.alpha`` so that the formation stays at the
target after the manoeuvre.
"""

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from .._validate import _short, integer_value, real_array, real_scalar, shown
from ..exceptions import DimensionError, InputError
from ..formation import Equilibrium, check_hill_extent, check_hill_speed

#: Transcriptions of the dynamics (see :mod:`momex_opt.ocp.models`).
DYNAMICS = ("hill", "nonlinear", "frozen")
#: Norms of the thrust, for the bound and the propellant.
THRUST_NORMS = ("axis", "l2")
#: Objectives.
OBJECTIVES = ("propellant", "delta_v")
#: Largest number of intervals accepted (memory of the sparse subproblems).
MAX_INTERVALS = 20_000
#: Longest manoeuvre accepted, orbits of the reference.
MAX_DURATION_ORBITS = 50
#: Standard gravity for the specific impulse, m/s^2.
G0 = 9.80665


def choice(name, value, choices):
    """``value`` if it is one of the strings ``choices``, else :class:`InputError` (a
    numpy string array is not a string: it compared element-wise)."""
    if not isinstance(value, str) or value not in choices:
        raise InputError(f"{name} = {_short(value)}: must be one of {choices}", field=name)
    return value


def _limit(name, value, nlinks):
    """alpha_max / alpha_rate_max: None, a scalar (every link) or one value per link."""
    if value is None:
        return None
    arr = real_array(name, value, positive=True)
    if arr.ndim == 0:
        return np.full(nlinks, float(arr))
    if arr.shape != (nlinks,):
        raise DimensionError(f"{name} has shape {arr.shape}: expected a scalar or shape "
                             f"({nlinks},), one per link", field=name)
    return arr


def _check_rate(rate, a0, a1, amax, dt, K, links):
    """``InputError`` (field ``alpha_rate_max``) unless the exchange forces can go from
    ``a0`` (held before t = 0) to ``a1`` (the last of ``K`` intervals of ``dt`` s) in
    steps of at most ``rate * dt``, and the first step can bring ``a0`` within
    ``amax``. Both are necessary and, together, sufficient for the rate rows."""
    with np.errstate(over="ignore"):
        step = rate * dt
        gap = np.abs(np.asarray(a1, float) - np.asarray(a0, float))
        short = gap > K * step * (1 + 1e-12)
    def refuse(l, why):
        # both refusals name the link and its rate the same way
        raise InputError(f"alpha_rate_max[{l}] = {rate[l]:.6g} N/s is too small: link "
                         f"{tuple(np.asarray(links)[l].tolist())} {why}",
                         field="alpha_rate_max")
    if short.any():
        l = int(np.argmax(short))
        refuse(l, f"must go from start.alpha = {a0[l]:.6g} N (held before t = 0) to "
                  f"target.alpha = {a1[l]:.6g} N (the last interval), {gap[l]:.10g} N, but "
                  f"{K} interval(s) of {dt:.6g} s allow at most {K * step[l]:.10g} N")
    if amax is not None:
        over = np.asarray(a0, float) - step > amax * (1 + 1e-12)
        if over.any():
            l = int(np.argmax(over))
            refuse(l, f"starts at start.alpha = {a0[l]:.6g} N and may fall by at most "
                      f"{step[l]:.6g} N in the first interval ({dt:.6g} s), but "
                      f"alpha_max[{l}] = {amax[l]:.6g} N")


def _pair_distances(pos):
    i, j = np.triu_indices(pos.shape[0], 1)
    return np.linalg.norm(pos[i] - pos[j], axis=1), i, j


def beam_distances(pos, links):
    """Distance of each satellite from each beam of a link it is not part of.

    Parameters
    ----------
    pos : ndarray, shape (N, 3)
        Positions, m.
    links : ndarray of int, shape (L, 2)

    Returns
    -------
    dist : ndarray, shape (P,)
        Distances, m, for the pairs (k, l) listed in ``k`` and ``l``.
    k, l : ndarray of int, shape (P,)
        Satellite and link indices.
    """
    N, L = pos.shape[0], links.shape[0]
    kk, ll = np.meshgrid(np.arange(N), np.arange(L), indexing="ij")
    kk, ll = kk.ravel(), ll.ravel()
    keep = (links[ll, 0] != kk) & (links[ll, 1] != kk)
    kk, ll = kk[keep], ll[keep]
    a, b = pos[links[ll, 0]], pos[links[ll, 1]]
    ab = b - a
    s = np.clip(np.sum((pos[kk] - a) * ab, axis=1) / np.sum(ab * ab, axis=1), 0.0, 1.0)
    r = pos[kk] - (a + s[:, None] * ab)
    return np.linalg.norm(r, axis=1), kk, ll


@dataclass(frozen=True)
class ReconfigurationProblem:
    """Minimum-propellant reconfiguration between two equilibria.

    Parameters
    ----------
    start, target : Equilibrium
        Initial and final formations: same masses, same links, same orbit.
    duration : float
        Manoeuvre time, s (> 0).
    intervals : int
        Number K of zero-order-hold intervals (>= 1).
    initial_deviation : array_like, shape (N, 6), optional
        Hill-frame offsets at the start ``[dx, dy, dz, dx', dy', dz']``, m and m/s, as
        ``simulate``'s ``perturbation``. Default: at rest at ``start.positions``.
    alpha_max : float or array_like, shape (L,), optional
        Largest exchange force per link, N. Must be >= ``target.alpha`` (the last
        interval holds the target's forces). Default: none.
    thrust_max : float, optional
        Thrust bound, m/s^2: on each Hill axis (``thrust_norm="axis"``) or on the
        Euclidean norm (``"l2"``). Default: none.
    thrust_norm : {"axis", "l2"}
        ``"axis"``: thrusters along the Hill axes, propellant and bound per axis (the
        propellant of a satellite is ``m * integral(|a_x| + |a_y| + |a_z|) dt``);
        ``"l2"``: one gimballed thruster, m * integral ||a|| dt.
    objective : {"propellant", "delta_v"}
        ``"propellant"``: sum_i m_i * integral ||a_i|| dt, kg m/s (or kg with ``isp``:
        divided by g0 isp); ``"delta_v"``: sum_i integral ||a_i|| dt, m/s.
    isp : float, optional
        Specific impulse, s.
    min_distance : float, optional
        Smallest allowed distance between any two satellites, m, along the whole
        trajectory.
    beam_clearance : float, optional
        Smallest allowed distance of a satellite from the beam segment of a link it is
        not part of, m, along the whole trajectory.
    alpha_rate_max : float or array_like, shape (L,), optional
        Largest change of alpha between consecutive intervals, divided by the interval,
        N/s. The first interval counts too: before t = 0 the formation is held at the
        start by ``start.alpha``, so ``|alpha[0] - start.alpha| <= alpha_rate_max * dt``
        (the last interval's alpha is ``target.alpha``, so the forces are continuous at
        the end as well). A rate too small to go from ``start.alpha`` to
        ``target.alpha`` in ``intervals`` steps, or to come down from ``start.alpha``
        to ``alpha_max`` in the first, is refused.
    dynamics : {"hill", "nonlinear", "frozen"}
        ``"hill"``: Eq. (1)-(2), linear gravity gradient with the exact line of action of
        each beam; ``"nonlinear"``: relative two-body motion about the circular
        reference (no J2); ``"frozen"``: the Hill model with the beam directions and
        the in-plane stiffness ``alpha/|r|`` frozen at the start (a linear model, whose
        problem is a linear program: the convex cross-check and the warm start).

    Raises
    ------
    InputError
        Every rule above, naming the field and the value, before any solver runs.
    """

    start: Equilibrium
    target: Equilibrium
    duration: float
    intervals: int = 200
    initial_deviation: Optional[np.ndarray] = None
    alpha_max: Optional[object] = None
    thrust_max: Optional[float] = None
    thrust_norm: str = "axis"
    objective: str = "propellant"
    isp: Optional[float] = None
    min_distance: Optional[float] = None
    beam_clearance: Optional[float] = None
    alpha_rate_max: Optional[object] = None
    dynamics: str = "hill"
    _checked: bool = field(default=False, repr=False, compare=False)

    def __post_init__(self):
        s, t = self.start, self.target
        for name, eq in (("start", s), ("target", t)):
            if not isinstance(eq, Equilibrium):
                raise InputError(f"{name} is a {type(eq).__name__}: must be an Equilibrium "
                                 f"(momex_opt.chain_equilibrium, solve_equilibrium, ...)",
                                 field=name)
        if s.nsats != t.nsats or not np.array_equal(s.masses, t.masses):
            raise InputError(f"target.masses = {_short(t.masses.tolist())} differ from "
                             f"start.masses = {_short(s.masses.tolist())}: a reconfiguration "
                             f"keeps the satellites", field="target.masses")
        if s.links.shape != t.links.shape or not np.array_equal(s.links, t.links):
            raise InputError(f"target.links = {_short(t.links.tolist())} differ from "
                             f"start.links = {_short(s.links.tolist())}: a reconfiguration "
                             f"keeps the links", field="target.links")
        if s.orbit != t.orbit:
            raise InputError(f"target.orbit = {t.orbit} differs from start.orbit = {s.orbit}",
                             field="target.orbit")
        duration = real_scalar("duration", self.duration, positive=True)
        intervals = integer_value(self.intervals)
        if intervals is None:
            raise InputError(f"intervals = {_short(self.intervals)}: must be an integer",
                             field="intervals")
        if not 1 <= intervals <= MAX_INTERVALS:
            raise InputError(f"intervals = {shown(self.intervals)}: must be between 1 and "
                             f"{MAX_INTERVALS}", field="intervals")
        object.__setattr__(self, "intervals", intervals)
        N, L = s.nsats, s.nlinks
        if not duration * s.n >= 1e-9 * self.intervals:
            raise InputError(f"duration = {duration:g} s: too short for {self.intervals} "
                             f"intervals (each must be at least 1e-9 / n = {1e-9 / s.n:.3g} s)",
                             field="duration")
        if duration > MAX_DURATION_ORBITS * s.orbit.period:
            raise InputError(f"duration = {duration:g} s is more than {MAX_DURATION_ORBITS} "
                             f"orbits: the in-plane motion is unstable and a longer manoeuvre "
                             f"is not a reconfiguration", field="duration")
        dev = (np.zeros((N, 6)) if self.initial_deviation is None else
               real_array("initial_deviation", self.initial_deviation, shape=(N, 6)))
        for name, choices in (("thrust_norm", THRUST_NORMS), ("objective", OBJECTIVES),
                              ("dynamics", DYNAMICS)):
            choice(name, getattr(self, name), choices)
        amax = _limit("alpha_max", self.alpha_max, L)
        if amax is not None and (amax < t.alpha * (1 - 1e-12)).any():
            l = int(np.argmax(amax < t.alpha * (1 - 1e-12)))
            raise InputError(f"alpha_max[{l}] = {amax[l]:.6g} N is below the {t.alpha[l]:.6g} N "
                             f"that link {tuple(t.links[l].tolist())} needs to hold the target "
                             f"(target.alpha): the formation could not stay there",
                             field="alpha_max")
        rate = _limit("alpha_rate_max", self.alpha_rate_max, L)
        if rate is not None:
            _check_rate(rate, s.alpha, t.alpha, amax, duration / self.intervals,
                        self.intervals, s.links)
        tmax = (None if self.thrust_max is None else
                real_scalar("thrust_max", self.thrust_max, positive=True))
        isp = None if self.isp is None else real_scalar("isp", self.isp, positive=True)
        if isp is not None:
            with np.errstate(over="ignore", under="ignore"):
                w = np.asarray(s.masses, float) / (G0 * isp)
            if not (np.all(np.isfinite(w)) and np.all(w > 0)):
                raise InputError(f"isp = {isp:g} s: the propellant weights m_i / (g0 isp) "
                                 f"{'overflow' if not np.all(np.isfinite(w)) else 'underflow to 0'}"
                                 f" (masses {float(np.min(s.masses)):g} to "
                                 f"{float(np.max(s.masses)):g} kg); a specific impulse must be "
                                 f"a physical number of seconds", field="isp")
        dmin = (None if self.min_distance is None else
                real_scalar("min_distance", self.min_distance, positive=True))
        clear = (None if self.beam_clearance is None else
                 real_scalar("beam_clearance", self.beam_clearance, positive=True))
        p0 = s.positions + dev[:, :3]
        check_hill_extent(p0, s.orbit, field="initial_deviation")
        check_hill_speed(dev[:, 3:], s.orbit, field="initial_deviation")
        if N > 1:
            d, i, j = _pair_distances(p0)
            if d.min() <= 1e-6 * s.length_scale:
                k = int(d.argmin())
                raise InputError(f"initial_deviation puts satellites {i[k]} and {j[k]} "
                                 f"{d[k]:.3g} m apart: they start on top of each other",
                                 field="initial_deviation")
        if dmin is not None and N > 1:
            for name, pos in (("start", p0), ("target", t.positions)):
                d, i, j = _pair_distances(pos)
                if d.min() < dmin:
                    k = int(d.argmin())
                    raise InputError(
                        f"min_distance = {dmin:g} m is larger than the {d[k]:.6g} m between "
                        f"satellites {i[k]} and {j[k]} at the {name}: the constraint fails "
                        f"before the manoeuvre starts or after it ends", field="min_distance")
        if clear is not None and L:
            for name, pos in (("start", p0), ("target", t.positions)):
                d, k, l = beam_distances(pos, s.links)
                if d.size and d.min() < clear:
                    m = int(d.argmin())
                    raise InputError(
                        f"beam_clearance = {clear:g} m is larger than the {d[m]:.6g} m between "
                        f"satellite {k[m]} and the beam of link "
                        f"{tuple(s.links[l[m]].tolist())} at the {name}", field="beam_clearance")
        for name, val in (("duration", duration), ("initial_deviation", dev),
                          ("alpha_max", amax), ("alpha_rate_max", rate), ("thrust_max", tmax),
                          ("isp", isp), ("min_distance", dmin), ("beam_clearance", clear)):
            if isinstance(val, np.ndarray):
                val.setflags(write=False)
            object.__setattr__(self, name, val)

    # ------------------------------------------------------------ derived sizes
    @property
    def nsats(self):
        """Number of satellites N."""
        return self.start.nsats

    @property
    def nlinks(self):
        """Number of links L."""
        return self.start.nlinks

    @property
    def dt(self):
        """Length of one interval, s."""
        return self.duration / self.intervals

    @property
    def n(self):
        """Mean motion, rad/s."""
        return self.start.n

    def initial_state(self):
        """Hill state at t = 0, shape (N, 6): start positions at rest plus the deviation."""
        x = np.zeros((self.nsats, 6))
        x[:, :3] = self.start.positions
        return x + self.initial_deviation

    def final_state(self):
        """Required Hill state at t = duration, shape (N, 6): target positions at rest."""
        x = np.zeros((self.nsats, 6))
        x[:, :3] = self.target.positions
        return x

    def propellant_weights(self):
        """Weight of each satellite's integral of ||a|| in the objective, shape (N,).

        masses (kg) for ``"propellant"`` (divided by g0 isp with ``isp``), ones for
        ``"delta_v"``.
        """
        if self.objective == "delta_v":
            return np.ones(self.nsats)
        w = np.array(self.start.masses, dtype=float)
        return w / (G0 * self.isp) if self.isp is not None else w

    def objective_unit(self):
        """Unit of the objective: ``"m/s"``, ``"kg m/s"`` or ``"kg"``."""
        if self.objective == "delta_v":
            return "m/s"
        return "kg" if self.isp is not None else "kg m/s"

    def summary(self):
        """JSON-ready statement of the problem (SI units)."""
        lst = lambda a: None if a is None else np.asarray(a).tolist()
        return {"nsats": self.nsats, "nlinks": self.nlinks, "duration_s": self.duration,
                "intervals": self.intervals, "dynamics": self.dynamics,
                "objective": self.objective, "objective_unit": self.objective_unit(),
                "thrust_norm": self.thrust_norm, "thrust_max_m_s2": self.thrust_max,
                "alpha_max_N": lst(self.alpha_max), "alpha_rate_max_N_s": lst(self.alpha_rate_max),
                "isp_s": self.isp, "min_distance_m": self.min_distance,
                "beam_clearance_m": self.beam_clearance,
                "start_positions_m": self.start.positions.tolist(),
                "target_positions_m": self.target.positions.tolist(),
                "target_alpha_N": self.target.alpha.tolist(),
                "initial_deviation": self.initial_deviation.tolist()}
