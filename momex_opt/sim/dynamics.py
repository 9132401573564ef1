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

    The reference definition of the simulator's equations of motion: readable,
    vectorized numpy built from :func:`gravity`, :func:`hill_basis`,
    :func:`differential_gravity` and :func:`link_forces`. Faster evaluations
    (:class:`EnckeKernel`, which :func:`~momex_opt.sim.simulate` integrates) and
    other models of Eq. (44) (e.g. CasADi expressions of an optimizer) are tested
    equal to it at random states.

    Parameters
    ----------
    t : float
        Time, s (unused: the forces are supplied).
    y : ndarray, shape (6 + 7N,)
        State in the layout of the module docstring (m, m/s, delta-v in m/s).
    masses : ndarray, shape (N,)
        Satellite masses, kg.
    links : ndarray of int, shape (L, 2)
        Linked satellite pairs (indices into the satellites).
    alpha : ndarray, shape (L,)
        Exchange forces, N (>= 0).
    thrust_hill : ndarray, shape (N, 3)
        Thruster accelerations in the Hill frame of the reference, m/s^2.
    mu, j2, re : float
        Gravitational parameter (m^3/s^2), J2 (dimensionless, 0 switches it off) and
        equatorial radius (m).

    Returns
    -------
    ndarray, shape (6 + 7N,)
        ``[V0, A0, w, dw/dt, |thrust_i|]``: m/s, m/s^2, m/s, m/s^2 (per satellite,
        ECI) and the delta-v rates, m/s^2.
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


#: Formations up to this many satellites are evaluated in Python floats by
#: :class:`EnckeKernel`: numpy's per-call overhead makes the array path cost ~30 us
#: whatever N is small, the float path ~2 us per satellite for the right-hand side
#: and ~1.3 us per satellite for the Hill states (measured with numpy 2.4,
#: CPython 3.11; the sum of the two crosses over near 12 satellites).
SCALAR_MAX_SATS = 8


class EnckeKernel:
    """Fast right-hand side of Eq. (44) for one formation (the simulator's kernel).

    Evaluates the equations of :func:`encke_rhs` (same state layout, same Battin
    form of the differential gravity, same J2 model, same Hill frame) with the
    formation's constants bound once and little per-call overhead: the reference
    orbit's 3-vectors in Python floats, then the satellites either one by one in
    Python floats (few satellites) or in one vectorized numpy pass (many). Tests
    hold both paths equal to :func:`encke_rhs` at random states.

    Parameters
    ----------
    masses : ndarray, shape (N,)
        Satellite masses, kg.
    links : ndarray of int, shape (L, 2)
        Linked satellite pairs.
    mu, j2, re : float
        Gravity model (m^3/s^2, dimensionless, m), as in :func:`gravity`.
    scalar : bool, optional
        Evaluate in Python floats; default ``N <= SCALAR_MAX_SATS``.

    Notes
    -----
    A *frame* (from :meth:`frame`) is the tuple ``(A0, J0, C, omega)``: the
    reference's total acceleration and its J2 part (m/s^2, 3 floats each), the
    Hill rotation (3 row tuples x, y, z in ECI, so ``v_hill = C v_eci``) and the
    frame's angular velocity (rad/s, 3 floats), as :func:`gravity`,
    :func:`j2_accel` and :func:`hill_basis` give them. Pass it to :meth:`hill` and
    :meth:`rhs` to compute it once per state.
    """

    def __init__(self, masses, links, mu, j2, re, scalar=None):
        self.masses = np.asarray(masses, dtype=float)
        self.links = np.asarray(links, dtype=int).reshape(-1, 2)
        self.mu, self.j2, self.re = float(mu), float(j2), float(re)
        N = self.nsats = self.masses.shape[0]
        self.nstates = 6 + 7 * N
        self.scalar = N <= SCALAR_MAX_SATS if scalar is None else bool(scalar)
        self._kj2 = -1.5 * self.j2 * self.mu * self.re**2
        self._inv_m = 1.0 / self.masses[:, None]
        # array path: +u_l onto the 3 components of satellite i, -u_l onto those of j
        i, j = self.links[:, 0], self.links[:, 1]
        xyz = np.arange(3)
        self._scatter = np.concatenate([3 * i[:, None] + xyz, 3 * j[:, None] + xyz]).ravel()
        # float path: (i, j, 1/m_i, 1/m_j) per link
        self._link_list = [(int(a), int(b), 1.0 / self.masses[a], 1.0 / self.masses[b])
                           for a, b in self.links]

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
        A0 = (g * x + J0[0], g * yy + J0[1], g * z + J0[2])
        hx, hy, hz = yy * w - z * v, z * u - x * w, x * v - yy * u
        h = math.sqrt(hx * hx + hy * hy + hz * hz)
        ex = (x / r, yy / r, z / r)
        ez = (hx / h, hy / h, hz / h)
        ey = _cross(ez, ex)
        wz = h / r2
        wx = (r / h) * (A0[0] * ez[0] + A0[1] * ez[1] + A0[2] * ez[2])
        omega = (wz * ez[0] + wx * ex[0], wz * ez[1] + wx * ex[1], wz * ez[2] + wx * ex[2])
        return A0, J0, (ex, ey, ez), omega

    def hill(self, y, frame):
        """Hill-frame states of the satellites, m and m/s, shape (N, 6).

        Same as :func:`relative_to_hill` in the frame of :func:`hill_basis`:
        ``[C d_i, C (w_i - omega x d_i)]``.
        """
        N = self.nsats
        _, _, C, om = frame
        # row a of C (omega x d) is (C_a x omega) . d
        cw = [_cross(c, om) for c in C]
        if self.scalar:
            (a0, a1, a2), (b0, b1, b2), (c0, c1, c2) = C
            (p0, p1, p2), (q0, q1, q2), (r0, r1, r2) = cw
            v = y[6:6 + 6 * N].tolist()
            rows = []
            for (dx, dy, dz), (wx, wy, wz) in zip(zip(*[iter(v[:3 * N])] * 3),
                                                  zip(*[iter(v[3 * N:])] * 3)):
                rows.append([a0 * dx + a1 * dy + a2 * dz,
                             b0 * dx + b1 * dy + b2 * dz,
                             c0 * dx + c1 * dy + c2 * dz,
                             a0 * wx + a1 * wy + a2 * wz - (p0 * dx + p1 * dy + p2 * dz),
                             b0 * wx + b1 * wy + b2 * wz - (q0 * dx + q1 * dy + q2 * dz),
                             c0 * wx + c1 * wy + c2 * wz - (r0 * dx + r1 * dy + r2 * dz)])
            return np.array(rows)
        # [d, w] @ [[C^T, -(C W)^T], [0, C^T]], W = [omega]x
        M = np.zeros((6, 6))
        M[:3, :3] = M[3:, 3:] = np.array(C).T
        M[:3, 3:] = -np.array(cw).T
        dw = y[6:6 + 6 * N].reshape(2, N, 3).transpose(1, 0, 2).reshape(N, 6)
        return dw @ M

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
        if frame is None:
            frame = self.frame(y)
        if self.scalar:
            return self._rhs_floats(y, alpha, thrust_hill, frame)
        return self._rhs_arrays(y, alpha, thrust_hill, frame)

    def _rhs_floats(self, y, alpha, thrust_hill, frame):
        """:meth:`rhs` one satellite at a time in Python floats."""
        A0, (jx, jy, jz), C, _ = frame
        N = self.nsats
        v = y.tolist()
        x0, y0, z0 = v[0], v[1], v[2]
        r02 = x0 * x0 + y0 * y0 + z0 * z0
        r0 = math.sqrt(r02)
        k_pm = -self.mu / (r02 * r0)
        k_j2 = self._kj2 / (r02 * r02 * r0)
        (c00, c01, c02), (c10, c11, c12), (c20, c21, c22) = C
        acc, dv = [], []
        sats = zip(zip(*[iter(v[6:6 + 3 * N])] * 3), thrust_hill.tolist())
        for (dx, dy, dz), (tx, ty, tz) in sats:
            # Battin's f(q), as differential_gravity
            q = (dx * (2.0 * x0 + dx) + dy * (2.0 * y0 + dy) + dz * (2.0 * z0 + dz)) / r02
            s = 1.0 + q
            sq = math.sqrt(s)
            f = q * (3.0 + q * (3.0 + q)) / (1.0 + s * sq)
            g = k_pm / (s * sq)
            # thrust: row vector times C, as thrust_hill @ C
            ax = g * (dx - f * x0) + tx * c00 + ty * c10 + tz * c20
            ay = g * (dy - f * y0) + tx * c01 + ty * c11 + tz * c21
            az = g * (dz - f * z0) + tx * c02 + ty * c12 + tz * c22
            if k_j2 != 0.0:
                # J2 at R0 + d (|R|^2 = r0^2 s) minus J2 at R0
                X, Y, Z = x0 + dx, y0 + dy, z0 + dz
                k = k_j2 / (s * s * sq)
                c = k * (1.0 - 5.0 * Z * Z / (r02 * s))
                ax, ay, az = ax + c * X - jx, ay + c * Y - jy, az + (c + 2.0 * k) * Z - jz
            acc.append([ax, ay, az])
            dv.append(math.sqrt(tx * tx + ty * ty + tz * tz))
        for (i, j, mi, mj), a in zip(self._link_list, alpha.tolist()):
            rx = v[6 + 3 * i] - v[6 + 3 * j]
            ry = v[7 + 3 * i] - v[7 + 3 * j]
            rz = v[8 + 3 * i] - v[8 + 3 * j]
            e = a / math.sqrt(rx * rx + ry * ry + rz * rz)
            ai, aj = acc[i], acc[j]
            ai[0] += e * mi * rx
            ai[1] += e * mi * ry
            ai[2] += e * mi * rz
            aj[0] -= e * mj * rx
            aj[1] -= e * mj * ry
            aj[2] -= e * mj * rz
        out = v[3:6]
        out.extend(A0)
        out.extend(v[6 + 3 * N:6 + 6 * N])
        for a in acc:
            out.extend(a)
        out.extend(dv)
        return np.array(out)

    def _rhs_arrays(self, y, alpha, thrust_hill, frame):
        """:meth:`rhs` with all satellites in one vectorized pass."""
        A0, J0, C, _ = frame
        N = self.nsats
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
        acc += thrust_hill @ np.array(C)
        out = np.empty(self.nstates)
        out[0:3] = y[3:6]
        out[3:6] = A0
        out[6:6 + 3 * N] = y[6 + 3 * N:6 + 6 * N]
        out[6 + 3 * N:6 + 6 * N] = acc.ravel()
        out[6 + 6 * N:] = np.sqrt((thrust_hill * thrust_hill).sum(axis=1))
        return out


def _cross(a, b):
    """Cross product of two 3-sequences of floats, a tuple."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])

