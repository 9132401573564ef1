"""Numerical kernels of the nonlinear simulator, Eq. (44) (internal layer).

Pure functions on ndarrays in SI units; nothing here imports the user-facing objects.

State layout (Encke-style, all ECI)
-----------------------------------
``y = [R0 (3), V0 (3), d (3N), w (3N), dv (N)]`` where ``R0, V0`` are the reference
orbit's position and velocity, ``d_i = R_i - R0`` and ``w_i = V_i - V0`` are each
satellite's position and velocity relative to the reference, and ``dv_i`` is the
accumulated thruster delta-v of satellite i. Integrating ``d`` and ``w`` directly
(rather than differencing two 6800 km vectors) keeps metre-level relative motion
accurate to well below a millimetre; the differential point-mass gravity is formed
without cancellation with Battin's f(q) function.

References
----------
R. H. Battin, *An Introduction to the Mathematics and Methods of Astrodynamics*,
AIAA 1999, Sec. 9.3 (Encke's method, f(q)).
"""

import numpy as np


def gravity(R, mu, j2, re):
    """Point-mass plus J2 gravity acceleration, m/s^2.

    Parameters
    ----------
    R : ndarray, shape (..., 3)
        ECI positions, m (z along Earth's spin axis).
    mu : float
        Gravitational parameter, m^3/s^2.
    j2 : float
        Second zonal harmonic (0 switches J2 off).
    re : float
        Equatorial radius, m.

    Returns
    -------
    ndarray, shape (..., 3)
    """
    return point_mass(R, mu) + j2_accel(R, mu, j2, re)


def point_mass(R, mu):
    """Keplerian acceleration ``-mu R / |R|^3``, m/s^2, shape like ``R``."""
    r2 = np.sum(R * R, axis=-1, keepdims=True)
    return -mu * R / (r2 * np.sqrt(r2))


def j2_accel(R, mu, j2, re):
    """J2 perturbing acceleration, m/s^2, shape like ``R`` (zeros when ``j2 == 0``).

    ``a = -(3/2) J2 mu Re^2 / r^5 [x (1 - 5 z^2/r^2), y (1 - 5 z^2/r^2), z (3 - 5 z^2/r^2)]``
    (Curtis, *Orbital Mechanics for Engineering Students*, Eq. 12.30).
    """
    if j2 == 0.0:
        return np.zeros_like(R)
    r2 = np.sum(R * R, axis=-1, keepdims=True)
    zz = R[..., 2:3] ** 2 / r2
    k = -1.5 * j2 * mu * re**2 / (r2 * r2 * np.sqrt(r2))
    out = R * (1.0 - 5.0 * zz)
    out[..., 2:3] = R[..., 2:3] * (3.0 - 5.0 * zz)
    return k * out


def differential_gravity(R0, d, mu, j2, re):
    """Gravity at ``R0 + d`` minus gravity at ``R0``, m/s^2, shape (N, 3).

    The point-mass part uses Battin's form

        a(R0 + d) - a(R0) = -mu / |R|^3 (d - f(q) R0),
        q = d.(2 R0 + d) / |R0|^2,  f(q) = q (3 + 3q + q^2) / (1 + (1 + q)^(3/2)),

    which has no cancellation for |d| << |R0|. The J2 part (four orders smaller) is
    a plain difference.

    Parameters
    ----------
    R0 : ndarray, shape (3,)
        Reference position, m.
    d : ndarray, shape (N, 3)
        Satellite positions relative to the reference, m.
    """
    r02 = R0 @ R0
    q = (d @ (2.0 * R0) + np.sum(d * d, axis=1)) / r02
    s = 1.0 + q
    s32 = s * np.sqrt(s)
    f = q * (3.0 + q * (3.0 + q)) / (1.0 + s32)
    r3 = r02 * np.sqrt(r02) * s32
    out = -(mu / r3)[:, None] * (d - f[:, None] * R0[None, :])
    if j2 != 0.0:
        out += j2_accel(R0[None, :] + d, mu, j2, re) - j2_accel(R0[None, :], mu, j2, re)
    return out


def link_forces(d, links, alpha):
    """Net exchange force on each satellite, N, shape (N, 3).

    ``u_ij = alpha_ij r_ij / |r_ij|`` on i and ``-u_ij`` on j, ``r_ij = r_i - r_j``
    along the actual instantaneous line (Eq. 2). ``alpha`` must already be >= 0.

    Parameters
    ----------
    d : ndarray, shape (N, 3)
        Positions (any common origin), m.
    links : ndarray of int, shape (L, 2)
    alpha : ndarray, shape (L,)
        Force magnitudes, N.
    """
    f = np.zeros_like(d)
    if links.shape[0] == 0:
        return f
    i, j = links[:, 0], links[:, 1]
    r = d[i] - d[j]
    u = r * (alpha / np.sqrt(np.sum(r * r, axis=1)))[:, None]
    # np.add.at is slow; bincount per axis is O(N + L) and vectorized
    N = d.shape[0]
    for k in range(3):
        f[:, k] = np.bincount(i, u[:, k], minlength=N) - np.bincount(j, u[:, k], minlength=N)
    return f


def hill_basis(R0, V0, A0):
    """Hill (LVLH) frame of the reference: rotation matrix and angular velocity.

    Parameters
    ----------
    R0, V0, A0 : ndarray, shape (3,)
        Reference position (m), velocity (m/s) and total acceleration (m/s^2), ECI.

    Returns
    -------
    C : ndarray, shape (3, 3)
        Rows are the unit vectors x (radial out), y (along-track), z (orbit normal)
        in ECI, so ``v_hill = C @ v_eci``.
    omega : ndarray, shape (3,)
        Angular velocity of the frame, ECI, rad/s:
        ``omega = (h / r^2) z + (r / h)(A0 . z) x``; the second term is the
        frame's roll when the reference feels an out-of-plane force (J2).
    """
    r = np.sqrt(R0 @ R0)
    H = np.cross(R0, V0)
    h = np.sqrt(H @ H)
    ex = R0 / r
    ez = H / h
    ey = np.cross(ez, ex)
    C = np.stack([ex, ey, ez])
    omega = (h / r**2) * ez + (r / h) * (A0 @ ez) * ex
    return C, omega


def relative_to_hill(d, w, C, omega):
    """ECI relative states to Hill-frame states, shape (N, 6)."""
    pos = d @ C.T
    vel = (w - np.cross(omega, d)) @ C.T
    return np.concatenate([pos, vel], axis=1)


def hill_to_relative(hill, C, omega):
    """Hill-frame states (N, 6) to ECI relative positions and velocities, each (N, 3)."""
    d = hill[:, :3] @ C
    w = hill[:, 3:] @ C + np.cross(omega, d)
    return d, w


def encke_rhs(t, y, masses, links, alpha, thrust_hill, mu, j2, re):
    """Right-hand side of the Encke-form Eq. (44) with given forces, ``f(t, y, ...)``.

    Parameters
    ----------
    t : float
        Time, s (unused: the forces are supplied).
    y : ndarray, shape (6 + 7N,)
        State in the layout of the module docstring.
    masses : ndarray, shape (N,)
    links : ndarray of int, shape (L, 2)
    alpha : ndarray, shape (L,)
        Exchange forces, N (>= 0).
    thrust_hill : ndarray, shape (N, 3)
        Thruster accelerations in the Hill frame of the reference, m/s^2.
    mu, j2, re : float
        Gravity model.

    Returns
    -------
    ndarray, shape (6 + 7N,)
    """
    N = masses.shape[0]
    R0, V0 = y[0:3], y[3:6]
    d = y[6:6 + 3 * N].reshape(N, 3)
    w = y[6 + 3 * N:6 + 6 * N].reshape(N, 3)
    A0 = gravity(R0, mu, j2, re)
    C, _ = hill_basis(R0, V0, A0)
    acc = differential_gravity(R0, d, mu, j2, re)
    acc += link_forces(d, links, alpha) / masses[:, None]
    acc += thrust_hill @ C
    out = np.empty_like(y)
    out[0:3] = V0
    out[3:6] = A0
    out[6:6 + 3 * N] = w.ravel()
    out[6 + 3 * N:6 + 6 * N] = acc.ravel()
    out[6 + 6 * N:] = np.sqrt(np.sum(thrust_hill * thrust_hill, axis=1))
    return out


def encke_rhs_loop(t, y, masses, links, alpha, thrust_hill, mu, j2, re):
    """Same as :func:`encke_rhs` with a Python loop per satellite and per link.

    Reference implementation for the benchmarks (and a cross-check in the tests).
    """
    N = masses.shape[0]
    R0, V0 = y[0:3], y[3:6]
    A0 = gravity(R0, mu, j2, re)
    C, _ = hill_basis(R0, V0, A0)
    out = np.empty_like(y)
    out[0:3] = V0
    out[3:6] = A0
    acc = []
    for i in range(N):
        di = y[6 + 3 * i:9 + 3 * i]
        a = differential_gravity(R0, di[None, :], mu, j2, re)[0]
        a = a + thrust_hill[i] @ C
        acc.append(a)
    for l in range(links.shape[0]):
        i, j = links[l]
        r = y[6 + 3 * i:9 + 3 * i] - y[6 + 3 * j:9 + 3 * j]
        u = alpha[l] * r / np.sqrt(r @ r)
        acc[i] = acc[i] + u / masses[i]
        acc[j] = acc[j] - u / masses[j]
    for i in range(N):
        out[6 + 3 * i:9 + 3 * i] = y[6 + 3 * N + 3 * i:9 + 3 * N + 3 * i]
        out[6 + 3 * N + 3 * i:9 + 3 * N + 3 * i] = acc[i]
        out[6 + 6 * N + i] = np.sqrt(thrust_hill[i] @ thrust_hill[i])
    return out
