"""The circular reference orbit whose Hill frame every model uses."""

from dataclasses import dataclass
import math

from ._validate import real_scalar
from .constants import MU_EARTH, R_EARTH
from .exceptions import InputError

#: Range of mean motion accepted, rad/s: from a near-surface orbit of a dense body
#: (about 1e-3 rad/s for Earth, never above 1) down to well beyond the outer planets'
#: heliocentric motion (Neptune: 4e-9 rad/s). Outside it the products n^2 and n^4 in
#: the models overflow or underflow in floating point.
MEAN_MOTION_RANGE = (1e-12, 1.0)


@dataclass(frozen=True)
class Orbit:
    """A circular reference orbit.

    Parameters
    ----------
    radius : float
        Orbit radius, m. Must exceed Earth's equatorial radius (6378137 m).
    mu : float, optional
        Gravitational parameter, m^3/s^2 (default Earth's, 3.986004418e14).

    Raises
    ------
    InputError
        A radius or mu that is not a positive finite number, an Earth orbit below the
        surface, or a mean motion outside :data:`MEAN_MOTION_RANGE`.

    Notes
    -----
    The Hill frame is x radial (out), y along-track, z orbit-normal. The mean motion
    is ``n = sqrt(mu / radius**3)`` (rad/s).

    Examples
    --------
    >>> Orbit(radius=6800e3).n  # doctest: +ELLIPSIS
    0.00112...
    """

    radius: float
    mu: float = MU_EARTH

    def __post_init__(self):
        r = real_scalar("radius", self.radius, positive=True)
        mu = real_scalar("mu", self.mu, positive=True)
        if mu == MU_EARTH and r <= R_EARTH:
            raise InputError(
                f"radius = {r} m: a circular orbit must lie above Earth's surface "
                f"(radius > {R_EARTH} m)", field="radius")
        lo, hi = MEAN_MOTION_RANGE
        n = math.sqrt(mu / r) / r           # sqrt(mu / r^3), r^3 not formed (no overflow)
        if not lo <= n <= hi:
            raise InputError(f"radius = {r:.6g} m, mu = {mu:.6g} m^3/s^2: mean motion "
                             f"sqrt(mu / r^3) = {n:.3g} rad/s is outside [{lo:g}, {hi:g}] rad/s "
                             f"(orbit.MEAN_MOTION_RANGE)", field="radius")
        object.__setattr__(self, "radius", r)
        object.__setattr__(self, "mu", mu)

    @classmethod
    def from_altitude(cls, altitude, mu=MU_EARTH):
        """Orbit at ``altitude`` (m) above Earth's equatorial radius."""
        h = real_scalar("altitude", altitude)
        if h <= 0:
            raise InputError(f"altitude = {h} m: must be > 0 (above Earth's surface)",
                             field="altitude")
        return cls(radius=R_EARTH + h, mu=mu)

    @property
    def n(self):
        """Mean motion, rad/s."""
        # as in __post_init__: r^3 not formed (Orbit(radius=1e103, mu=1e300) is in range
        # but radius**3 overflows a float)
        return math.sqrt(self.mu / self.radius) / self.radius

    @property
    def period(self):
        """Orbital period 2 pi / n, s."""
        return 2.0 * math.pi / self.n

    @property
    def altitude(self):
        """Altitude above Earth's equatorial radius, m."""
        return self.radius - R_EARTH

    @property
    def exchange_rate(self):
        """Exchange force per kg of satellite mass per m of separation, N/(kg m).

        For a two-craft z-axis pair alpha_12 = m_1 n^2 z_1 (Eq. 10), so the force per kg
        per metre of offset from the centre of mass is n^2: about 1 uN/kg/m in low
        Earth orbit and 0.005 uN/kg/m in GEO (Sec. II.B.3).
        """
        return self.n**2
