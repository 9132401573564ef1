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

Two implementations, one set of equations
-----------------------------------------
:func:`encke_rhs` is the reference definition of the right-hand side: plain,
vectorized numpy built from the helpers below, readable line by line against
Eq. (44). :class:`EnckeKernel` evaluates the same equations for one formation with
far less Python overhead (the reference orbit's 3-vectors in Python floats, one pass
over the satellites, one scatter for the links); it is what
:func:`~momex_opt.sim.simulate` integrates, and the tests hold it equal to
:func:`encke_rhs` at random states. Other models of Eq. (44) (e.g. CasADi
expressions for an optimizer) are to be tested against :func:`encke_rhs` too.
:func:`encke_rhs_loop` is a per-satellite loop kept for the benchmarks.

References
----------
R. H. Battin, *An Introduction to the Mathematics and Methods of Astrodynamics*,
AIAA 1999, Sec. 9.3 (Encke's method, f(q)).
"""

import math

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
    u = r * (alpha / np.sqrt((r * r).sum(axis=1)))[:, None]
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
    out[6 + 6 * N:] = np.sqrt((thrust_hill * thrust_hill).sum(axis=1))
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


class EnckeKernel:
    """Fast right-hand side of Eq. (44) for one formation (the simulator's kernel).

    Evaluates exactly the equations of :func:`encke_rhs` (same state layout, same
    Battin form of the differential gravity, same J2 model, same Hill frame), with
    the formation's constants bound once. Per call the reference orbit's 3-vectors
    are handled in Python floats and the satellites in a single vectorized pass, so
    that for a few satellites the cost is not dominated by numpy's per-call
    overhead. Tests hold it equal to :func:`encke_rhs` at random states.

    Parameters
    ----------
    masses : ndarray, shape (N,)
        Satellite masses, kg.
    links : ndarray of int, shape (L, 2)
        Linked satellite pairs.
    mu, j2, re : float
        Gravity model (m^3/s^2, dimensionless, m), as in :func:`gravity`.

    Notes
    -----
    A *frame* (from :meth:`frame`) is the tuple ``(A0, J0, C, omega)`` of the
    reference's total acceleration and its J2 part (m/s^2, 3 floats each), the
    Hill rotation (ndarray (3, 3), rows x, y, z in ECI) and the frame's angular
    velocity (rad/s, 3 floats), as in :func:`hill_basis`. Pass it to :meth:`hill` and :meth:`rhs` to
    compute it once per state.
    """

    def __init__(self, masses, links, mu, j2, re):
        self.masses = np.asarray(masses, dtype=float)
        self.links = np.asarray(links, dtype=int).reshape(-1, 2)
        self.mu, self.j2, self.re = float(mu), float(j2), float(re)
        N = self.nsats = self.masses.shape[0]
        self.nstates = 6 + 7 * N
        self._inv_m = 1.0 / self.masses[:, None]
        self._kj2 = -1.5 * self.j2 * self.mu * self.re**2
        # link scatter: +u_l to the 3 components of satellite i, -u_l to those of j
        i, j = self.links[:, 0], self.links[:, 1]
        xyz = np.arange(3)
        self._scatter = np.concatenate([3 * i[:, None] + xyz, 3 * j[:, None] + xyz]).ravel()

    def frame(self, y):
        """Reference acceleration, Hill rotation and frame rate at state ``y``.

        Parameters
        ----------
        y : ndarray, shape (6 + 7N,)

        Returns
        -------
        tuple ``(A0, J0, C, omega)``, see the class notes.
        """
        x, yy, z, u, v, w = y[:6].tolist()
        r2 = x * x + yy * yy + z * z
        r = math.sqrt(r2)
        g = -self.mu / (r2 * r)
        J0 = (0.0, 0.0, 0.0)
        if self.j2 != 0.0:
            # Curtis Eq. 12.30, as j2_accel
            k = self._kj2 / (r2 * r2 * r)
            c = k * (1.0 - 5.0 * z * z / r2)
            J0 = (c * x, c * yy, (c + 2.0 * k) * z)
        ax, ay, az = g * x + J0[0], g * yy + J0[1], g * z + J0[2]
        hx, hy, hz = yy * w - z * v, z * u - x * w, x * v - yy * u
        h = math.sqrt(hx * hx + hy * hy + hz * hz)
        ex = (x / r, yy / r, z / r)
        ez = (hx / h, hy / h, hz / h)
        ey = (ez[1] * ex[2] - ez[2] * ex[1], ez[2] * ex[0] - ez[0] * ex[2],
              ez[0] * ex[1] - ez[1] * ex[0])
        wz = h / r2
        wx = (r / h) * (ax * ez[0] + ay * ez[1] + az * ez[2])
        omega = tuple(wz * ez[k] + wx * ex[k] for k in range(3))
        return (ax, ay, az), J0, np.array([ex, ey, ez]), omega

    def hill(self, y, frame):
        """Hill-frame states of the satellites, m and m/s, shape (N, 6).

        Same as :func:`relative_to_hill` with the frame of :func:`hill_basis`:
        ``[C d_i, C (w_i - omega x d_i)]``.
        """
        N = self.nsats
        _, _, C, om = frame
        rows = C.tolist()
        # row a of C (omega x d) is (C_a x omega) . d
        cw = [(c[1] * om[2] - c[2] * om[1], c[2] * om[0] - c[0] * om[2],
               c[0] * om[1] - c[1] * om[0]) for c in rows]
        # hill = [d, w] @ [[C^T, -(C W)^T], [0, C^T]], W = [omega]x
        PQ = np.array([[rows[0][b], rows[1][b], rows[2][b], -cw[0][b], -cw[1][b], -cw[2][b]]
                       for b in range(3)]
                      + [[0.0, 0.0, 0.0, rows[0][b], rows[1][b], rows[2][b]] for b in range(3)])
        dw = y[6:6 + 6 * N].reshape(2, N, 3).transpose(1, 0, 2).reshape(N, 6)
        return dw @ PQ

    def rhs(self, t, y, alpha, thrust_hill, frame=None):
        """Right-hand side, as :func:`encke_rhs` with this formation's constants.

        Parameters
        ----------
        t : float
            Time, s (unused).
        y : ndarray, shape (6 + 7N,)
        alpha : ndarray, shape (L,)
            Exchange forces, N (>= 0).
        thrust_hill : ndarray, shape (N, 3)
            Thruster accelerations in the Hill frame, m/s^2.
        frame : tuple, optional
            :meth:`frame` of ``y`` if already computed.

        Returns
        -------
        ndarray, shape (6 + 7N,)
        """
        N = self.nsats
        A0, J0, C, _ = self.frame(y) if frame is None else frame
        R0 = y[0:3]
        d = y[6:6 + 3 * N].reshape(N, 3)
        R = d + R0
        # Battin: q = d.(2 R0 + d) / r0^2 = d.(R0 + R) / r0^2, |R|^2 = r0^2 (1 + q)
        r02 = float(R0 @ R0)
        q = (d * (R + R0)).sum(axis=1) / r02
        s = 1.0 + q
        s32 = s * np.sqrt(s)
        f = q * (3.0 + q * (3.0 + q)) / (1.0 + s32)
        acc = d - f[:, None] * R0
        acc *= (-self.mu / (r02 * math.sqrt(r02)) / s32)[:, None]
        if self.j2 != 0.0:
            # J2 at R_i minus J2 at R0 (a plain difference, as differential_gravity)
            r2 = r02 * s
            k = self._kj2 / (r2 * r2 * np.sqrt(r2))
            c = k * (1.0 - 5.0 * R[:, 2] ** 2 / r2)
            acc += R * c[:, None]
            acc[:, 2] += 2.0 * k * R[:, 2]
            acc -= J0
        if self.links.shape[0]:
            i, j = self.links[:, 0], self.links[:, 1]
            r = d[i] - d[j]
            u = r * (alpha / np.sqrt((r * r).sum(axis=1)))[:, None]
            push = np.bincount(self._scatter, np.concatenate([u.ravel(), -u.ravel()]),
                               minlength=3 * N)
            acc += push.reshape(N, 3) * self._inv_m
        acc += thrust_hill @ C
        out = np.empty(self.nstates)
        out[0:3] = y[3:6]
        out[3:6] = A0
        out[6:6 + 3 * N] = y[6 + 3 * N:6 + 6 * N]
        out[6 + 3 * N:6 + 6 * N] = acc.ravel()
        out[6 + 6 * N:] = np.sqrt((thrust_hill * thrust_hill).sum(axis=1))
        return out
