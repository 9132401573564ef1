"""Formations and their static equilibria in the Hill frame (Sec. II of the paper).

A formation is N satellites with masses, Hill-frame nominal positions and a set of
exchange links (pairs that push each other apart with force alpha_ij >= 0 along the
line between them). An :class:`Equilibrium` is a formation together with link forces
that make every satellite stationary in the rotating frame, Eq. (3)::

    3 m_i n^2 x_i + sum_j alpha_ij (x_i - x_j)/|r_ij| = 0
          sum_j alpha_ij (y_i - y_j)/|r_ij| = 0
      m_i n^2 z_i - sum_j alpha_ij (z_i - z_j)/|r_ij| = 0

Constructors
------------
chain_equilibrium
    A collinear z-axis chain from its N-1 separations (Eq. 17-18).
chain_equilibrium_from_positions
    The same chain from absolute z positions (Eq. 15), centre of mass checked.
dispersed_pairs
    Independent two-craft pairs spread along-track (Sec. II.B.5, Fig. 2).
combine_equilibria
    Independent sub-formations side by side along-track (Fig. 3).
solve_equilibrium
    General solver: any masses, positions and links; finds alpha >= 0 or raises
    :class:`~momex_opt.exceptions.InfeasibleEquilibriumError` saying why none exists.
"""

from dataclasses import dataclass, field

import numpy as np

from ._validate import _float_array, integer_value, real_array, real_scalar, shown
from .exceptions import DimensionError, InfeasibleEquilibriumError, InputError
from .orbit import Orbit

#: Relative tolerance used to decide that a coordinate is zero or two are equal
#: (relative to the formation's size) and that Eq. (3) holds (relative to m n^2 size).
RTOL = 1e-9
#: Largest distance of a satellite from the reference accepted, as a fraction of the
#: orbit radius. Eq. (1) keeps the gravity gradient to first order in ``|r| / R``; the
#: neglected second-order terms are (3/2) ``|r| / R`` of it, 7.5 % at this limit. Farther
#: out the Hill model (and every equilibrium, stability and certificate built on it)
#: says nothing about the real motion.
HILL_EXTENT_LIMIT = 0.05
#: Smallest gravity-gradient force scale ``m_i n^2 |r|_max`` of a satellite accepted, N.
#: Below it the link forces of Eq. (3) and the coupling alpha / (m d) underflow towards
#: subnormal numbers (a 1e-320 kg pair gets alpha = 0 and loses its n^2 tilt mode), so
#: every result built on them would be silently wrong.
FORCE_SCALE_MIN = 1e-250


def _readonly(a):
    a = np.array(a)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Equilibrium:
    """A static formation: satellites, exchange links and the link forces that hold it.

    Parameters
    ----------
    masses : array_like, shape (N,)
        Satellite masses, kg (> 0).
    positions : array_like, shape (N, 3)
        Nominal Hill-frame positions (x radial, y along-track, z orbit-normal), m.
    links : array_like of int, shape (L, 2)
        Index pairs (0-based) of satellites that exchange momentum.
    alpha : array_like, shape (L,)
        Magnitude of the repulsive force on each link, N (>= 0, Eq. 2).
    orbit : Orbit
        The circular reference orbit.

    Raises
    ------
    InputError
        If shapes disagree, a value is not finite, a mass is not positive, an alpha is
        negative, or the forces do not satisfy Eq. (3) to within round-off.

    Notes
    -----
    Build equilibria with :func:`chain_equilibrium`, :func:`solve_equilibrium` and the
    other constructors; the constructor re-checks Eq. (3) so no object of this type can
    hold a non-equilibrium.
    """

    masses: np.ndarray
    positions: np.ndarray
    links: np.ndarray
    alpha: np.ndarray
    orbit: Orbit
    _chains: tuple = field(default=None, repr=False, compare=False)

    def __post_init__(self):
        _check_orbit(self.orbit)
        m = _check_masses(self.masses)
        nsats = m.shape[0]
        pos = real_array("positions", self.positions, shape=(nsats, 3))
        links = _check_links(self.links, nsats)
        alpha = real_array("alpha", self.alpha, shape=(links.shape[0],), nonnegative=True)
        check_hill_extent(pos, self.orbit)
        _check_link_lengths(pos, links)
        _check_force_scale(m, pos, self.orbit)
        for name, val in (("masses", m), ("positions", pos), ("links", links), ("alpha", alpha)):
            object.__setattr__(self, name, _readonly(val))
        res = np.abs(self.residual()).max(initial=0.0)
        scale = self.force_scale
        if res > 1e3 * RTOL * scale:
            i = int(np.abs(self.residual()).max(axis=1).argmax())
            raise InputError(
                f"alpha does not balance satellite {i}: Eq. (3) residual {res:.3e} N "
                f"exceeds {1e3 * RTOL * scale:.1e} N", field="alpha")

    # ------------------------------------------------------------------ sizes
    @property
    def nsats(self):
        """Number of satellites N."""
        return self.masses.shape[0]

    @property
    def nlinks(self):
        """Number of exchange links L."""
        return self.links.shape[0]

    @property
    def n(self):
        """Mean motion of the reference orbit, rad/s."""
        return self.orbit.n

    @property
    def length_scale(self):
        """Largest distance of a satellite from the reference, m (1 for a point)."""
        s = float(np.abs(self.positions).max(initial=0.0))
        return s if s > 0 else 1.0

    @property
    def force_scale(self):
        """Typical gravity-gradient force m n^2 r of the formation, N."""
        return float(self.masses.max()) * self.n**2 * self.length_scale

    @property
    def separations(self):
        """Length of each link ``|r_i - r_j|``, m, shape (L,)."""
        i, j = self.links.T
        return np.linalg.norm(self.positions[i] - self.positions[j], axis=1)

    # --------------------------------------------------------------- physics
    def residual(self):
        """Net static force on each satellite, Eq. (3), N, shape (N, 3).

        Zero (to round-off) for a true equilibrium: link forces plus the
        gravity-gradient terms (3 m n^2 x, 0, -m n^2 z) of Eq. (1).
        """
        n2 = self.n**2
        f = np.zeros((self.nsats, 3))
        f[:, 0] = 3.0 * self.masses * n2 * self.positions[:, 0]
        f[:, 2] = -self.masses * n2 * self.positions[:, 2]
        if self.nlinks:
            i, j = self.links.T
            r = self.positions[i] - self.positions[j]
            d = np.linalg.norm(r, axis=1)
            u = self.alpha[:, None] * r / d[:, None]
            np.add.at(f, i, u)
            np.add.at(f, j, -u)
        return f

    def chains(self):
        """Collinear chains of the formation, each ordered from top (largest z) down.

        Returns
        -------
        list of ndarray of int
            The satellites of each connected group of links that carry force
            (alpha > 0), ordered by decreasing z; an unlinked satellite is a chain
            of one.
        """
        if self._chains is None:
            object.__setattr__(self, "_chains", tuple(_chains(self)))
        return list(self._chains)

    def to_dict(self):
        """JSON-ready summary (SI units)."""
        return {
            "nsats": int(self.nsats),
            "orbit_radius_m": self.orbit.radius,
            "mean_motion_rad_s": self.n,
            "exchange_rate_uN_per_kg_per_m": self.orbit.exchange_rate * 1e6,
            "masses_kg": self.masses.tolist(),
            "positions_m": self.positions.tolist(),
            "links": self.links.tolist(),
            "alpha_N": self.alpha.tolist(),
            "max_residual_N": float(np.abs(self.residual()).max(initial=0.0)),
        }


def _check_links(links, nsats):
    arr = np.asarray(links)
    if arr.size == 0:
        return np.zeros((0, 2), dtype=int)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise DimensionError(f"links has shape {arr.shape}: expected (L, 2) index pairs",
                             field="links")
    if not np.issubdtype(arr.dtype, np.integer):
        if not np.issubdtype(arr.dtype, np.floating) or not np.all(np.isfinite(arr)) \
                or not np.all(arr == np.round(arr)):
            raise InputError("links must hold integer satellite indices", field="links")
        arr = arr.astype(int)
    arr = arr.astype(int)
    bad = (arr < 0) | (arr >= nsats)
    if bad.any():
        k = int(np.argwhere(bad)[0][0])
        raise InputError(f"links[{k}] = {arr[k].tolist()}: indices must be in 0..{nsats - 1}",
                         field=f"links[{k}]")
    same = arr[:, 0] == arr[:, 1]
    if same.any():
        k = int(np.argmax(same))
        raise InputError(f"links[{k}] = {arr[k].tolist()}: a satellite cannot link to itself",
                         field=f"links[{k}]")
    key = np.sort(arr, axis=1)
    _, first, counts = np.unique(key, axis=0, return_index=True, return_counts=True)
    if (counts > 1).any():
        dup = key[first[counts > 1][0]].tolist()
        raise InputError(f"links: pair {dup} is listed more than once", field="links")
    return arr


def _chains(eq):
    """Connected components of the force-carrying link graph, sorted by -z."""
    active = eq.links[eq.alpha > 0]
    parent = np.arange(eq.nsats)

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for a, b in active:
        ra, rb = find(a), find(b)
        if ra != rb:
            parent[ra] = rb
    roots = np.array([find(a) for a in range(eq.nsats)])
    out = []
    for r in np.unique(roots):
        members = np.flatnonzero(roots == r)
        out.append(members[np.argsort(-eq.positions[members, 2], kind="stable")])
    out.sort(key=lambda c: (eq.positions[c[0], 1], -eq.positions[c[0], 2]))
    return out


# ---------------------------------------------------------------------- chains
def _check_orbit(orbit):
    if not isinstance(orbit, Orbit):
        raise InputError(f"orbit = {shown(orbit)!r}: must be an Orbit (e.g. Orbit(radius=6800e3))",
                         field="orbit")


def check_hill_extent(pos, orbit, field="positions"):
    """Refuse positions (N, 3), m, outside the validity of the Hill model
    (:data:`HILL_EXTENT_LIMIT` x the orbit radius); ``field`` is named in the error."""
    with np.errstate(over="ignore"):       # 1e308 m: inf, refused below
        r = np.linalg.norm(pos, axis=1)
    k = int(np.argmax(r)) if r.size else 0
    if r.size and r[k] > HILL_EXTENT_LIMIT * orbit.radius:
        raise InputError(f"{field}[{k}] is {r[k]:.6g} m from the reference: beyond "
                         f"{HILL_EXTENT_LIMIT:g} x the orbit radius ({orbit.radius:.6g} m), where "
                         f"the linearized Hill model of Eq. (1) does not hold", field=field)


def check_hill_speed(vel, orbit, field="velocities"):
    """Refuse velocities (N, 3), m/s, beyond :data:`HILL_EXTENT_LIMIT` x the orbital
    speed ``n r`` (the same fraction as :func:`check_hill_extent`'s): relative motion
    that fast leaves the Hill model's validity within a fraction of an orbit."""
    with np.errstate(over="ignore"):
        v = np.linalg.norm(vel, axis=1)
    speed = orbit.n * orbit.radius
    out = ~(v <= HILL_EXTENT_LIMIT * speed)          # NaN counts as outside
    if out.any():
        k = int(np.argmax(out))
        raise InputError(f"{field}[{k}] has a velocity of {v[k]:.6g} m/s: beyond "
                         f"{HILL_EXTENT_LIMIT:g} x the orbital speed n r = {speed:.6g} m/s, "
                         f"where the linearized Hill model of Eq. (1) does not hold",
                         field=field)


def _check_force_scale(m, pos, orbit):
    """Refuse masses whose forces would underflow (:data:`FORCE_SCALE_MIN`)."""
    size = float(np.abs(pos).max(initial=0.0)) or 1.0
    f = m * (orbit.n**2 * size)
    k = int(np.argmin(f))
    if not f[k] >= FORCE_SCALE_MIN:
        raise InputError(f"masses[{k}] = {m[k]:.3g} kg: its force scale m n^2 |r| = {f[k]:.3g} N "
                         f"is below {FORCE_SCALE_MIN:g} N, where the exchange forces underflow",
                         field="masses")


def _check_link_lengths(pos, links):
    """Linked satellites must not coincide: the beam direction r_ij / |r_ij| needs r_ij != 0."""
    if not links.shape[0]:
        return
    d = np.linalg.norm(pos[links[:, 0]] - pos[links[:, 1]], axis=1)
    bad = np.nonzero(~(d > 0))[0]
    if bad.size:
        i, j = links[bad[0]]
        raise InputError(f"links[{int(bad[0])}] = ({i}, {j}): the two satellites coincide "
                         f"(separation 0 m), so the beam of Eq. (2) has no direction",
                         field="links")


def _check_masses(masses, what="a formation"):
    """Masses as a positive finite 1-D array of at least one satellite, kg."""
    m = real_array("masses", masses, ndim=1, positive=True)
    if m.shape[0] < 1:
        raise DimensionError(f"masses is empty: {what} needs at least one satellite",
                             field="masses")
    return m


def chain_equilibrium(masses, separations, orbit, y=0.0):
    """Collinear z-axis chain from its separations, Eq. (17)-(18).

    Satellite 0 is on top; neighbours exchange momentum. The centre of mass is put on
    the reference orbit, which fixes the absolute positions.

    Parameters
    ----------
    masses : array_like, shape (N,)
        Masses from top to bottom, kg (> 0).
    separations : array_like, shape (N-1,)
        Gaps z_i - z_{i+1} between neighbours, m (> 0), top first (Eq. 17).
    orbit : Orbit
        Reference orbit.
    y : float, optional
        Along-track location of the chain, m (arbitrary, Eq. 12).

    Returns
    -------
    Equilibrium
        With links ``(i, i+1)`` and alpha_{i,i+1} = n^2 sum_{j<=i} m_j z_j, N (Eq. 18),
        which is positive for every link.

    Raises
    ------
    InputError
        Non-positive or non-finite masses or separations, wrong lengths.

    References
    ----------
    Eq. (17)-(18). (The extracted Eq. (18) reads z_i = z_{i-1} + dz_{i-1}; with
    dz_i = z_i - z_{i+1} the consistent recursion is z_i = z_{i-1} - dz_{i-1}.)
    """
    _check_orbit(orbit)
    m = _check_masses(masses, "a chain")
    nsats = m.shape[0]
    dz = real_array("separations", separations, shape=(nsats - 1,), positive=True)
    y = real_scalar("y", y)
    # depth of each satellite below the top one, then shift so that sum m z = 0
    depth = np.concatenate(([0.0], np.cumsum(dz)))
    z1 = np.dot(m, depth) / m.sum()          # Eq. (18), first line
    z = z1 - depth
    alpha = orbit.n**2 * np.cumsum(m * z)[:-1]  # Eq. (18), recursion
    pos = np.column_stack([np.zeros(nsats), np.full(nsats, y), z])
    links = np.column_stack([np.arange(nsats - 1), np.arange(1, nsats)])
    return Equilibrium(m, pos, links, alpha, orbit)


def center_of_mass_position(masses, z, index):
    """Position of satellite ``index`` that puts the centre of mass on the reference.

    Eq. (9) for a pair, Eq. (15) for three craft: z_k = -(sum_{j != k} m_j z_j) / m_k.

    Parameters
    ----------
    masses : array_like, shape (N,)
        Masses, kg.
    z : array_like, shape (N,)
        Positions, m; the entry at ``index`` is ignored.
    index : int
        The satellite to place.

    Returns
    -------
    ndarray, shape (N,)
        ``z`` with entry ``index`` replaced.
    """
    m = real_array("masses", masses, ndim=1, positive=True)
    z = _float_array("z", z, "real numbers within the float range")   # z[index] may be NaN
    if z.shape != m.shape:
        raise DimensionError(f"z has shape {z.shape}: expected {m.shape}, one per mass", field="z")
    k = integer_value(index)
    if k is None:
        raise InputError(f"index = {shown(index)!r}: must be an integer", field="index")
    if not 0 <= k < m.shape[0]:
        raise InputError(f"index = {shown(index)}: must be in 0..{m.shape[0] - 1}", field="index")
    others = np.delete(np.arange(m.shape[0]), k)
    real_array("z", z[others])
    z[k] = -np.dot(m[others], z[others]) / m[k]
    return z


def chain_equilibrium_from_positions(masses, z, orbit, y=0.0):
    """Collinear z-axis chain from absolute positions, Eq. (15)-(16).

    Parameters
    ----------
    masses : array_like, shape (N,)
        Masses, kg (> 0).
    z : array_like, shape (N,)
        Positions from top to bottom, m, strictly decreasing, with the centre of mass
        on the reference (sum m_i z_i = 0, Eq. 9 / 15). Use
        :func:`center_of_mass_position` to complete a partial specification.
    orbit : Orbit
    y : float, optional
        Along-track location, m.

    Returns
    -------
    Equilibrium

    Raises
    ------
    InputError
        If ``z`` is not strictly decreasing (unsorted or coincident satellites).
    InfeasibleEquilibriumError
        If the centre of mass is off the reference orbit (reason ``"center_of_mass"``).
    """
    _check_orbit(orbit)
    m = _check_masses(masses, "a chain")    # before 0 / 0 in the centre of mass below
    z = real_array("z", z, shape=m.shape)
    dz = z[:-1] - z[1:]
    if (dz <= 0).any():
        k = int(np.argmax(dz <= 0))
        raise InputError(
            f"z[{k}] = {z[k]} m and z[{k + 1}] = {z[k + 1]} m: chain positions must be "
            f"strictly decreasing from top to bottom (distinct, sorted)", field="z")
    scale = float(np.abs(z).max(initial=1.0))
    zc = np.dot(m, z) / m.sum()
    if abs(zc) > RTOL * scale:
        raise InfeasibleEquilibriumError(
            f"z: centre of mass at z = {zc:.6g} m, off the reference orbit; a chain in "
            f"equilibrium has sum m_i z_i = 0 (Eq. 9, 15)", reason="center_of_mass", field="z")
    eq = chain_equilibrium(m, dz, orbit, y=y)
    return eq


# ----------------------------------------------------------- dispersed groups
def combine_equilibria(equilibria):
    """Independent sub-formations side by side, Sec. II.B.5 and Fig. 3.

    Parameters
    ----------
    equilibria : sequence of Equilibrium
        Sub-formations on the same orbit, each at its own along-track location.

    Returns
    -------
    Equilibrium
        All satellites (in the order given), all links, all forces.

    Raises
    ------
    InputError
        Different orbits, or two sub-formations sharing an along-track location (their
        beams would pass through each other's satellites, Sec. II.B.5).
    """
    eqs = list(equilibria)
    if not eqs:
        raise InputError("equilibria is empty: give at least one sub-formation",
                         field="equilibria")
    for k, e in enumerate(eqs):
        if not isinstance(e, Equilibrium):
            raise InputError(f"equilibria[{k}] = {e!r}: must be an Equilibrium",
                             field=f"equilibria[{k}]")
        if e.orbit != eqs[0].orbit:
            raise InputError(f"equilibria[{k}] has orbit radius {e.orbit.radius} m, "
                             f"equilibria[0] has {eqs[0].orbit.radius} m: they must share one orbit",
                             field=f"equilibria[{k}]")
    ys = [np.unique(e.positions[:, 1]) for e in eqs]
    scale = max(e.length_scale for e in eqs)
    for a in range(len(eqs)):
        for b in range(a + 1, len(eqs)):
            d = np.abs(ys[a][:, None] - ys[b][None, :])
            if (d <= RTOL * scale).any():
                raise InputError(
                    f"equilibria[{a}] and equilibria[{b}] share the along-track location "
                    f"y = {ys[a][np.argwhere(d <= RTOL * scale)[0][0]]} m: only one group can "
                    f"stand at an along-track location, or beams hit satellites (Sec. II.B.5)",
                    field=f"equilibria[{b}]")
    offs = np.cumsum([0] + [e.nsats for e in eqs])[:-1]
    masses = np.concatenate([e.masses for e in eqs])
    pos = np.concatenate([e.positions for e in eqs])
    links = np.concatenate([e.links + o for e, o in zip(eqs, offs)] or [np.zeros((0, 2), int)])
    alpha = np.concatenate([e.alpha for e in eqs])
    return Equilibrium(masses, pos, links, alpha, eqs[0].orbit)


def dispersed_pairs(y, z_upper, z_lower, masses_upper, orbit, masses_lower=None):
    """Independent two-craft z-axis pairs spread along-track, Sec. II.B.5 and Fig. 2.

    Parameters
    ----------
    y : array_like, shape (P,)
        Along-track location of each pair, m; distinct (one pair per location).
    z_upper, z_lower : array_like, shape (P,)
        Upper (> 0) and lower (< 0) positions, m.
    masses_upper : float or array_like, shape (P,)
        Masses of the upper satellites, kg.
    orbit : Orbit
    masses_lower : float or array_like, shape (P,), optional
        Masses of the lower satellites, kg. Default: from Eq. (9),
        m_lower = -m_upper z_upper / z_lower. If given, Eq. (9) is checked.

    Returns
    -------
    Equilibrium
        Satellites ordered pair by pair (upper, lower); alpha = m_u n^2 z_u (Eq. 10).
    """
    _check_orbit(orbit)
    y = real_array("y", y, ndim=1)
    npairs = y.shape[0]
    zu = real_array("z_upper", z_upper, shape=(npairs,))
    zl = real_array("z_lower", z_lower, shape=(npairs,))
    mu = real_array("masses_upper", np.broadcast_to(masses_upper, (npairs,))
                    if np.ndim(masses_upper) == 0 else masses_upper, shape=(npairs,), positive=True)
    if (zu <= 0).any():
        k = int(np.argmax(zu <= 0))
        raise InputError(f"z_upper[{k}] = {zu[k]} m: upper satellites must have z > 0",
                         field=f"z_upper[{k}]")
    if (zl >= 0).any():
        k = int(np.argmax(zl >= 0))
        raise InputError(f"z_lower[{k}] = {zl[k]} m: lower satellites must have z < 0",
                         field=f"z_lower[{k}]")
    if masses_lower is None:
        ml = -mu * zu / zl  # Eq. (9)
    else:
        ml = real_array("masses_lower", np.broadcast_to(masses_lower, (npairs,))
                        if np.ndim(masses_lower) == 0 else masses_lower, shape=(npairs,),
                        positive=True)
    pairs = [chain_equilibrium_from_positions([mu[k], ml[k]], [zu[k], zl[k]], orbit, y=y[k])
             for k in range(npairs)]
    return combine_equilibria(pairs)


# ------------------------------------------------------------ general solver
def solve_equilibrium(masses, positions, links, orbit, clearance=0.0):
    """Find repulsive link forces alpha >= 0 that hold a formation static, Eq. (3).

    Parameters
    ----------
    masses : array_like, shape (N,)
        Masses, kg (> 0).
    positions : array_like, shape (N, 3)
        Hill-frame positions (x, y, z), m.
    links : array_like of int, shape (L, 2)
        0-based index pairs that exchange momentum.
    orbit : Orbit
    clearance : float, optional
        Minimum distance, m, between a beam and any satellite not on that link
        (default 0: a beam may not pass exactly through a satellite).

    Returns
    -------
    Equilibrium
        With alpha in N, shape (L,). Links whose ends differ in y carry alpha = 0
        (Eq. 8: the leader-follower case).

    Raises
    ------
    InputError
        Bad shapes, non-finite values, non-positive masses, bad link indices,
        coincident satellites.
    InfeasibleEquilibriumError
        When no alpha >= 0 exists. ``reason`` says why:

        * ``"radial_offset"``: a satellite off x = 0. Summing x_i times the x-rows of
          Eq. (3) gives sum_links (alpha/d)(x_i - x_j)^2 = -3 n^2 sum m_i x_i^2, so
          repulsion forces every x_i = 0; a radial pair needs attraction (Eq. 6).
        * ``"center_of_mass"``: sum m_i z_i != 0 (Eq. 9); the internal forces cancel.
        * ``"beam_blocked"``: a link's beam passes through (within ``clearance`` of)
          another satellite.
        * ``"along_track_offset"``: a satellite that must be held needs a link whose
          ends differ in y; such a link must carry alpha = 0 (Eq. 11-12).
        * ``"needs_attraction"``: the balance needs alpha < 0 on some link.
        * ``"unbalanced"``: a satellite with no usable link sits off z = 0.
    """
    _check_orbit(orbit)
    m = _check_masses(masses)
    nsats = m.shape[0]
    pos = real_array("positions", positions, shape=(nsats, 3))
    links = _check_links(links, nsats)
    clearance = real_scalar("clearance", clearance, nonnegative=True)
    check_hill_extent(pos, orbit)   # before the pair search (at ~1e308 m it overflowed)
    n2 = orbit.n**2
    scale = float(np.abs(pos).max(initial=0.0)) or 1.0
    tol = RTOL * scale

    # coincident satellites
    from scipy.spatial import cKDTree
    pairs = cKDTree(pos).query_pairs(r=tol, output_type="ndarray")
    if len(pairs):
        a, b = (int(v) for v in pairs[0])
        raise InputError(f"positions[{a}] and positions[{b}] coincide at {pos[a].tolist()} m: "
                         f"satellites must be distinct", field=f"positions[{b}]")

    # radial offsets: impossible with repulsion (Eq. 6)
    xk = int(np.argmax(np.abs(pos[:, 0])))
    if abs(pos[xk, 0]) > tol:
        raise InfeasibleEquilibriumError(
            f"positions[{xk}] has x = {pos[xk, 0]:.6g} m: every satellite must sit at x = 0. "
            f"Holding a radial offset needs an attractive force (for a radial pair Eq. 6 gives "
            f"alpha_12 = -3 m_1 n^2 x_1 < 0), which momentum exchange cannot give",
            reason="radial_offset", field=f"positions[{xk}]")

    # centre of mass on the reference orbit (z); y is free
    zc = np.dot(m, pos[:, 2]) / m.sum()
    if abs(zc) > tol:
        raise InfeasibleEquilibriumError(
            f"positions: centre of mass at z = {zc:.6g} m, off the reference orbit; exchange "
            f"forces are internal, so equilibrium needs sum m_i z_i = 0 (Eq. 9)",
            reason="center_of_mass", field="positions")

    nlinks = links.shape[0]
    if nlinks:
        _check_beams(pos, links, max(clearance, tol))
    i, j = (links.T if nlinks else (np.zeros(0, int), np.zeros(0, int)))
    dy = np.abs(pos[i, 1] - pos[j, 1])
    usable = dy <= tol
    d = np.linalg.norm(pos[i] - pos[j], axis=1)
    ez = (pos[i, 2] - pos[j, 2]) / np.where(d > 0, d, 1.0)

    alpha = np.zeros(nlinks)
    b = m * n2 * pos[:, 2]            # required net link force in z on each satellite
    idx = np.flatnonzero(usable)
    alpha[idx] = _solve_forest(nsats, links[idx], ez[idx], b)

    # residual of the z rows (x and y rows vanish for x = 0 and equal-y links)
    fz = np.zeros(nsats)
    np.add.at(fz, i, alpha * ez)
    np.add.at(fz, j, -alpha * ez)
    res = fz - b
    ftol = 1e3 * RTOL * float(m.max()) * n2 * scale
    k = int(np.argmax(np.abs(res)))
    if abs(res[k]) > ftol:
        blocked = [int(l) for l in np.flatnonzero(~usable) if k in links[l]]
        if blocked:
            l = blocked[0]
            raise InfeasibleEquilibriumError(
                f"links[{l}] = {links[l].tolist()} joins satellites at y = {pos[links[l][0], 1]:.6g} m "
                f"and y = {pos[links[l][1], 1]:.6g} m: a beam with an along-track component "
                f"cannot be balanced (Eq. 11-12 need y_i = y_j), so it must carry alpha = 0, and "
                f"then satellite {k} at z = {pos[k, 2]:.6g} m is unbalanced",
                reason="along_track_offset", field=f"links[{l}]")
        if not any(k in links[l] for l in idx):
            raise InfeasibleEquilibriumError(
                f"positions[{k}] has z = {pos[k, 2]:.6g} m but no usable link: an unlinked "
                f"satellite is static only at z = 0", reason="unbalanced", field=f"positions[{k}]")
        raise InfeasibleEquilibriumError(
            f"satellite {k}: no link forces balance Eq. (3) (residual {res[k]:.3e} N); "
            f"check that each linked group has its centre of mass at z = 0",
            reason="center_of_mass", field="positions")
    neg = alpha < -ftol
    if neg.any():
        l = int(np.argmin(alpha))
        raise InfeasibleEquilibriumError(
            f"links[{l}] = {links[l].tolist()} would need alpha = {alpha[l]:.6g} N < 0: an "
            f"attractive force, which momentum exchange cannot give (Eq. 2)",
            reason="needs_attraction", field=f"links[{l}]")
    alpha = np.maximum(alpha, 0.0)
    return Equilibrium(m, pos, links, alpha, orbit)


def _check_beams(pos, links, clearance):
    """Raise if any satellite other than a link's ends lies within ``clearance`` of its beam."""
    nsats = pos.shape[0]
    chunk = max(1, 2_000_000 // max(nsats, 1))
    for s in range(0, links.shape[0], chunk):
        lk = links[s:s + chunk]
        a = pos[lk[:, 0]]
        seg = pos[lk[:, 1]] - a
        seg2 = np.einsum("ij,ij->i", seg, seg)
        rel = pos[None, :, :] - a[:, None, :]                       # (c, N, 3)
        t = np.einsum("cnk,ck->cn", rel, seg) / seg2[:, None]
        dist = np.linalg.norm(rel - t[..., None] * seg[:, None, :], axis=2)
        inside = (t > 0) & (t < 1)
        rows = np.arange(lk.shape[0])
        inside[rows, lk[:, 0]] = False
        inside[rows, lk[:, 1]] = False
        hit = inside & (dist <= clearance)
        if hit.any():
            c, k = (int(v) for v in np.argwhere(hit)[0])
            l = s + c
            raise InfeasibleEquilibriumError(
                f"links[{l}] = {links[l].tolist()}: the beam passes within {dist[c, k]:.3g} m of "
                f"satellite {k} (clearance {clearance:.3g} m); link neighbours only",
                reason="beam_blocked", field=f"links[{l}]")


def _solve_forest(nsats, links, ez, b):
    """Solve sum_l A[i, l] alpha_l = b_i for a forest of links by peeling leaves.

    A[i, l] = ez_l at the link's first end and -ez_l at its second. Each leaf fixes
    its only link's force; the generalization of the Eq. (18) recursion. Any cycle
    left over is solved by least squares.
    """
    nl = links.shape[0]
    alpha = np.zeros(nl)
    if nl == 0:
        return alpha
    rhs = b.astype(float).copy()
    inc = [[] for _ in range(nsats)]
    for l, (a, c) in enumerate(links):
        inc[a].append(l)
        inc[c].append(l)
    deg = np.array([len(v) for v in inc])
    done = np.zeros(nl, bool)
    stack = [k for k in range(nsats) if deg[k] == 1]
    while stack:
        k = stack.pop()
        if deg[k] != 1:
            continue
        l = next(l for l in inc[k] if not done[l])
        a, c = links[l]
        coef = ez[l] if k == a else -ez[l]
        alpha[l] = rhs[k] / coef
        done[l] = True
        other = c if k == a else a
        rhs[other] -= alpha[l] * (ez[l] if other == a else -ez[l])
        deg[k] -= 1
        deg[other] -= 1
        if deg[other] == 1:
            stack.append(other)
    if not done.all():
        rest = np.flatnonzero(~done)
        A = np.zeros((nsats, rest.size))
        for c, l in enumerate(rest):
            A[links[l, 0], c] += ez[l]
            A[links[l, 1], c] -= ez[l]
        alpha[rest] = np.linalg.lstsq(A, rhs, rcond=None)[0]
    return alpha
