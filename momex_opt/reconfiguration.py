"""Reconfiguring a two-craft pair by modulating the exchange force (Sec. IV).

The law of Eq. (39) feeds back the top satellite's out-of-plane rate into the
exchange force,

    alpha_12(t) = -2 m_1 n K_D z_1' + m_1 n^2 z_1f,

which turns z_1 into a damped oscillator (Eq. 40) settling on the new nominal z_1f;
the partner follows with z_2 = -(m_1/m_2) z_1 (the centre of mass stays on the
reference), Eq. (42)-(43). K_D here is the dimensionless damping ratio.
"""

import numpy as np

from ._validate import real_array, real_scalar
from .exceptions import InputError


def reconfiguration_alpha(z1_rate, m1, n, damping, z1_final):
    """Exchange force of the reconfiguration law, Eq. (39), N.

    Parameters
    ----------
    z1_rate : float or array_like
        Out-of-plane rate of satellite 1, m/s.
    m1 : float
        Mass of satellite 1, kg.
    n : float
        Mean motion, rad/s.
    damping : float
        Damping ratio K_D (dimensionless, > 0).
    z1_final : float
        New nominal position of satellite 1, m (> 0).

    Returns
    -------
    float or ndarray
        alpha_12, N. It may come out negative for fast motion; a momentum-exchange
        system then holds alpha = 0 (the caller clips).
    """
    m1 = real_scalar("m1", m1, positive=True)
    n = real_scalar("n", n, positive=True)
    damping = real_scalar("damping", damping, positive=True)
    z1_final = real_scalar("z1_final", z1_final, positive=True)
    zr = real_array("z1_rate", z1_rate)
    out = -2.0 * m1 * n * damping * zr + m1 * n**2 * z1_final
    return float(out) if out.ndim == 0 else out


def reconfiguration_response(t, z1_initial, z1_final, m1, m2, n, damping):
    """Analytic out-of-plane response under Eq. (39), Eq. (41) and (43).

    Satellite 1 starts at rest at ``z1_initial`` with the pair in equilibrium there;
    at t = 0 the law switches to the target ``z1_final``.

    Parameters
    ----------
    t : array_like, shape (ntimes,)
        Time since the law switched on, s (>= 0).
    z1_initial, z1_final : float
        Initial and final nominal z of satellite 1, m (> 0).
    m1, m2 : float
        Masses, kg.
    n : float
        Mean motion, rad/s.
    damping : float
        K_D (> 0). Eq. (41) is written for K_D < 1 (omega_d = n sqrt(1 - K_D^2));
        K_D = 1 and K_D > 1 use the critically and over-damped forms of the same ODE.

    Returns
    -------
    z1, z2 : ndarray, shape (ntimes,)
        Positions, m. ``z2 = -(m1/m2) z1`` (Eq. 43 reduces to this identity).
    """
    t = real_array("t", t)
    if (t < 0).any():
        raise InputError(f"t[{int(np.argmax(t < 0))}] = {t[t < 0][0]} s: times must be >= 0", field="t")
    z1o = real_scalar("z1_initial", z1_initial, positive=True)
    z1f = real_scalar("z1_final", z1_final, positive=True)
    m1 = real_scalar("m1", m1, positive=True)
    m2 = real_scalar("m2", m2, positive=True)
    n = real_scalar("n", n, positive=True)
    kd = real_scalar("damping", damping, positive=True)
    dz = z1f - z1o
    decay = np.exp(-kd * n * t)
    if kd < 1.0:
        wd = n * np.sqrt(1.0 - kd * kd)
        c, s_over = np.cos(wd * t), np.sin(wd * t) / wd
    elif kd == 1.0:
        c, s_over = np.ones_like(t), t
    else:
        wd = n * np.sqrt(kd * kd - 1.0)
        c, s_over = np.cosh(wd * t), np.sinh(wd * t) / wd
    z1 = decay * (-dz * c - dz * kd * n * s_over) + z1f                        # Eq. (41)
    z2 = (m1 / m2) * n * kd * decay * (dz / (kd * n) * c + dz * s_over) - (m1 / m2) * z1f  # Eq. (43)
    return z1, z2
