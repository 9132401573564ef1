"""Hill (LVLH) <-> ECI conversions and the start of the reference orbit.

The Hill frame is that of the simulated reference orbit (which feels the same gravity
as the satellites): x along the reference position (radial out), z along its angular
momentum (orbit normal), y = z x x (along-track). Its angular velocity is
``omega = (h / r^2) z + (r / h)(a . z) x``: the second term, the frame's roll under
an out-of-plane acceleration ``a`` of the reference (J2), matters for rates at the
1e-4 m/s level and is included.
"""

import math

import numpy as np

from .._validate import real_array, real_scalar, shown
from ..constants import J2_EARTH, MU_EARTH, R_EARTH
from ..exceptions import DimensionError, InputError
from . import dynamics

#: Ways to start the reference orbit, see :func:`reference_initial_state`.
REFERENCE_STARTS = ("circular", "j2_circular", "j2_mean")


def reference_initial_state(radius, inclination, raan=0.0, start="j2_mean", j2=True,
                            mu=MU_EARTH):
    """ECI position and velocity of the reference orbit at its ascending node.

    Parameters
    ----------
    radius : float
        Orbit radius, m (> Earth's equatorial radius).
    inclination : float
        Inclination, rad.
    raan : float, optional
        Right ascension of the ascending node, rad.
    start : {"circular", "j2_circular", "j2_mean"}
        How the reference starts under J2 (without J2, ``j2=False``, all three are
        the Keplerian circular orbit):

        * ``"circular"``: osculating Keplerian circular speed ``sqrt(mu / r)`` at radius
          r. Under J2 this orbit is eccentric (e ~ 1e-3 at 6800 km) and its radial
          oscillation at frequency n forces the undamped out-of-plane oscillators of
          the formation at resonance.
        * ``"j2_circular"``: circular speed for the actual radial gravity at the
          node, ``v^2 = mu / r (1 + 3/2 J2 (Re / r)^2)``; still eccentric for i > 0,
          since the radial J2 pull varies along the orbit.
        * ``"j2_mean"`` (default): a near-circular orbit of mean radius r to first order
          in J2. Writing the J2 forces on a circular orbit as a constant radial part
          ``-g k (1 - 3/2 sin^2 i)`` plus terms at twice the argument of latitude u,
          ``-g k (3/2) sin^2 i cos 2u`` (radial) and ``-g k sin^2 i sin 2u``
          (along-track), with ``g = mu / r^2`` and ``k = 3/2 J2 (Re / r)^2``, the
          constant part sets the angular rate ``w^2 = g (1 + k (1 - 3/2 sin^2 i)) / r``
          and the Clohessy-Wiltshire particular solution of the 2u part,
          ``x = X cos 2u``, ``y = Y sin 2u`` with ``X = r k sin^2 i / 6`` and
          ``Y = r k sin^2 i / 12``, gives the start ``r + X`` and speed
          ``w (r + X) + 2 w Y``. No free epicycle at frequency n is excited, so the
          out-of-plane resonance is not driven.

    j2 : bool
        Whether J2 is on in the simulation.
    mu : float
        Gravitational parameter, m^3/s^2 (finite, > 0).

    Returns
    -------
    ndarray, shape (6,)
        ``[R0, V0]``, m and m/s.
    """
    r = real_scalar("radius", radius, positive=True)
    if r <= R_EARTH:
        raise InputError(f"radius = {r} m: the orbit must lie above Earth's surface "
                         f"(radius > {R_EARTH} m)", field="radius")
    inc = real_scalar("inclination", inclination)
    raan = real_scalar("raan", raan)
    mu = real_scalar("mu", mu, positive=True)
    if start not in REFERENCE_STARTS:
        raise InputError(f"reference_start = {shown(start)!r}: must be one of {REFERENCE_STARTS}",
                         field="reference_start")
    k = 1.5 * J2_EARTH * (R_EARTH / r) ** 2 if j2 else 0.0
    s2 = math.sin(inc) ** 2
    r_start = r
    if start == "circular":
        v = math.sqrt(mu / r)
    elif start == "j2_circular":
        v = math.sqrt(mu / r * (1.0 + k))
    else:
        w = math.sqrt(mu / r * (1.0 + k * (1.0 - 1.5 * s2))) / r     # r^3 not formed
        X = r * k * s2 / 6.0
        Y = r * k * s2 / 12.0
        r_start = r + X
        v = w * (r + X) + 2.0 * w * Y
    node = np.array([math.cos(raan), math.sin(raan), 0.0])
    # along-track direction at the node: rotate (-sin raan, cos raan, 0) by inc about node
    along = np.array([-math.sin(raan) * math.cos(inc), math.cos(raan) * math.cos(inc),
                      math.sin(inc)])
    return np.concatenate([r_start * node, v * along])


def _frames(reference, j2, mu):
    mu = real_scalar("mu", mu, positive=True)
    ref = np.asarray(reference, dtype=float)
    R0, V0 = ref[..., :3], ref[..., 3:]
    A0 = dynamics.gravity(R0, mu, J2_EARTH if j2 else 0.0, R_EARTH)
    r = np.linalg.norm(R0, axis=-1, keepdims=True)
    H = np.cross(R0, V0)
    h = np.linalg.norm(H, axis=-1, keepdims=True)
    ex, ez = R0 / r, H / h
    ey = np.cross(ez, ex)
    C = np.stack([ex, ey, ez], axis=-2)                      # (..., 3, 3)
    omega = (h / r**2) * ez + (r / h) * np.sum(A0 * ez, axis=-1, keepdims=True) * ex
    return R0, V0, C, omega


def _check(name, states, reference):
    s = real_array(name, states)
    ref = real_array("reference", reference)
    if ref.shape[-1] != 6 or ref.ndim not in (1, 2):
        raise DimensionError(f"reference has shape {ref.shape}: expected (6,) or (ntimes, 6)",
                             field="reference")
    want = (s.ndim == 2 and ref.ndim == 1) or (s.ndim == 3 and ref.ndim == 2
                                               and s.shape[0] == ref.shape[0])
    if not want or s.shape[-1] != 6:
        raise DimensionError(
            f"{name} has shape {s.shape} with reference {ref.shape}: expected (N, 6) with "
            f"reference (6,), or (ntimes, N, 6) with reference (ntimes, 6)", field=name)
    return s, ref


def hill_to_eci(hill, reference, j2=True, mu=MU_EARTH):
    """Hill-frame states of satellites to absolute ECI states.

    Parameters
    ----------
    hill : array_like, shape (N, 6) or (ntimes, N, 6)
        Positions x, y, z (m) and rates (m/s) in the Hill frame of the reference.
    reference : array_like, shape (6,) or (ntimes, 6)
        ECI state of the reference orbit ``[R0, V0]``, m and m/s.
    j2 : bool
        Gravity model of the reference (sets the frame's roll rate, see module notes).
    mu : float
        Gravitational parameter, m^3/s^2.

    Returns
    -------
    ndarray, shape like ``hill``
        ECI positions (m) and velocities (m/s).
    """
    hill, ref = _check("hill", hill, reference)
    R0, V0, C, omega = _frames(ref, j2, mu)
    d = np.einsum("...nk,...kj->...nj", hill[..., :3], C)
    w = np.einsum("...nk,...kj->...nj", hill[..., 3:], C) + np.cross(omega[..., None, :], d)
    return np.concatenate([R0[..., None, :] + d, V0[..., None, :] + w], axis=-1)


def eci_to_hill(eci, reference, j2=True, mu=MU_EARTH):
    """Absolute ECI states of satellites to Hill-frame states of the reference.

    Parameters
    ----------
    eci : array_like, shape (N, 6) or (ntimes, N, 6)
        ECI positions (m) and velocities (m/s).
    reference : array_like, shape (6,) or (ntimes, 6)
        ECI state of the reference orbit.
    j2, mu
        As in :func:`hill_to_eci`.

    Returns
    -------
    ndarray, shape like ``eci``
        Hill positions x, y, z (m) and rates (m/s).

    Notes
    -----
    Differencing two ~7000 km vectors loses about 1e-9 m to round-off; the simulator
    avoids this by integrating relative states (see :mod:`momex_opt.sim.dynamics`).
    """
    eci, ref = _check("eci", eci, reference)
    R0, V0, C, omega = _frames(ref, j2, mu)
    d = eci[..., :3] - R0[..., None, :]
    w = eci[..., 3:] - V0[..., None, :] - np.cross(omega[..., None, :], d)
    pos = np.einsum("...kj,...nj->...nk", C, d)
    vel = np.einsum("...kj,...nj->...nk", C, w)
    return np.concatenate([pos, vel], axis=-1)
