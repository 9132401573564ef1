"""The pure model pieces the certificates are about (numpy only, no certificate objects).

PD gain matrices (:func:`pd_gain_matrix`, :func:`pd_block_gain`), the 4 x 4 modal
block of one coupling eigenvalue (:func:`modal_block`, :data:`BLOCK_B`), the
symmetric coupling ``S = M^-1/2 (D - W) M^-1/2`` (:func:`symmetric_coupling`), the
satellite-major state order and what a modal certificate stores about a formation
(:func:`modal_description`). :mod:`.certificate`, :mod:`.modal`, :mod:`.lmi` and
:mod:`.api` import these; this module imports none of them.
"""

import numpy as np

from ..exceptions import DimensionError, InputError
from ..linear import along_track_projector, check_along_track, link_stiffness


def pd_gain_matrix(kp, kd, chains=None, masses=None, along_track="absolute"):
    """Gain matrix K (u = K x) of the PD law of ``inplane_matrices``, shape (2N, 4N).

    ``u_i = -kp_i dq_i - kd_i dq'_i`` on x and y; with ``along_track="relative"`` the y
    part acts on ``dy_i - ybar`` of the satellite's chain (mass-weighted mean,
    :func:`momex_opt.linear.along_track_projector`), which needs ``chains`` and
    ``masses``. State order as in :mod:`momex_opt.linear`.

    Parameters
    ----------
    kp, kd : array_like, shape (N,)
        One gain per satellite (1/s^2, 1/s); a scalar kd is used on every satellite.
    chains : sequence of array_like of int, optional
        Satellite indices of each chain (relative law only).
    masses : array_like, shape (N,), optional
        kg (relative law only).
    along_track : {"absolute", "relative"}

    Raises
    ------
    InputError
        Wrong shapes, an unknown ``along_track``, or the relative law without chains
        and masses.
    """
    kp = np.asarray(kp, dtype=float)
    if kp.ndim != 1:
        raise DimensionError(f"kp has shape {kp.shape}: pd_gain_matrix needs one gain per "
                             f"satellite, shape (N,) (e.g. numpy.full(N, kp))", field="kp")
    N = kp.size
    kd = np.broadcast_to(np.asarray(kd, dtype=float), (N,)) if np.ndim(kd) == 0 \
        else np.asarray(kd, dtype=float)
    if kd.shape != (N,):
        raise DimensionError(f"kd has shape {kd.shape}: expected ({N},) like kp", field="kd")
    check_along_track(along_track)
    if along_track == "relative" and (chains is None or masses is None):
        raise InputError("along_track = 'relative': the PD gain matrix needs the chains and "
                         "masses of the formation", field="chains")
    if masses is not None and np.shape(masses) != (N,):
        raise DimensionError(f"masses has shape {np.shape(masses)}: expected ({N},) like kp",
                             field="masses")
    Pr = along_track_projector(np.ones(N) if masses is None else masses, [] if chains is None else chains,
                               along_track)
    K = np.zeros((2 * N, 4 * N))
    ix, iy = np.arange(0, 2 * N, 2), np.arange(1, 2 * N, 2)
    K[np.ix_(ix, ix)] = -np.diag(kp)
    K[np.ix_(iy, iy)] = -np.diag(kp) @ Pr
    K[np.ix_(ix, 2 * N + ix)] = -np.diag(kd)
    K[np.ix_(iy, 2 * N + iy)] = -np.diag(kd) @ Pr
    return K


def pd_block_gain(kp, kd):
    """The 2 x 4 per-satellite PD gain on ``[dx, dy, dx', dy']`` (uniform gains)."""
    return np.array([[-kp, 0.0, -kd, 0.0], [0.0, -kp, 0.0, -kd]])


def modal_block(lam, n):
    """Open-loop 4 x 4 block ``[x, y, x', y']`` of one coupling eigenvalue lam (SI)."""
    return np.array([[0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0],
                     [3 * n * n + lam, 0.0, 0.0, 2 * n], [0.0, lam, -2 * n, 0.0]])


BLOCK_B = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])


#: the 4 x 4 map of position into acceleration: A_k = Acl0 + lambda_k E4
E4 = np.zeros((4, 4))
E4[2, 0] = E4[3, 1] = 1.0


def closed_loop_blocks(K1, n, lam_nd):
    """Nondimensional closed-loop modal blocks ``A_k = Acl0 + lam_k E4`` (time in 1/n).

    Parameters
    ----------
    K1 : ndarray (2, 4)
        Per-satellite gain, SI (u = K1 [dx, dy, dx', dy']).
    n : float
        Mean motion, rad/s.
    lam_nd : ndarray (N,)
        Coupling eigenvalues / n^2.

    Returns
    -------
    Ak : ndarray (N, 4, 4)
    K1n : ndarray (2, 4)
        The gain on ``[x, y, x'/n, y'/n]`` with accelerations in units of n^2.
    """
    K1n = np.asarray(K1, float) * np.array([1.0, 1.0, n, n])[None, :] / n**2
    Acl0 = modal_block(0.0, 1.0) + BLOCK_B @ K1n
    return Acl0[None] + np.asarray(lam_nd, float)[:, None, None] * E4[None], K1n


def symmetric_coupling(masses, links, stiffness):
    """Dense ``S = M^-1/2 (D - W) M^-1/2`` (1/s^2) from masses, links and w = alpha/d."""
    m = np.asarray(masses, float)
    N = m.size
    L = np.zeros((N, N))
    links = np.asarray(links, int).reshape(-1, 2)
    w = np.asarray(stiffness, float).reshape(-1)
    for (i, j), wij in zip(links, w):
        L[i, i] += wij
        L[j, j] += wij
        L[i, j] -= wij
        L[j, i] -= wij
    s = 1.0 / np.sqrt(m)
    return L * s[:, None] * s[None, :]


def satellite_major_permutation(N):
    """Index array ``perm`` with ``x_sat = x[perm]``: per satellite [dx, dy, dx', dy']."""
    perm = np.empty(4 * N, int)
    i = np.arange(N)
    perm[0::4] = 2 * i
    perm[1::4] = 2 * i + 1
    perm[2::4] = 2 * N + 2 * i
    perm[3::4] = 2 * N + 2 * i + 1
    return perm


def modal_description(equilibrium):
    """What a modal certificate stores about the model (SI)."""
    eq = equilibrium
    return {"masses": eq.masses.tolist(), "links": eq.links.tolist(),
            "stiffness": link_stiffness(eq).tolist(), "n": float(eq.n)}


__all__ = ["BLOCK_B", "E4", "closed_loop_blocks", "modal_block", "modal_description", "pd_block_gain", "pd_gain_matrix",
           "satellite_major_permutation", "symmetric_coupling"]
