"""Linearized Hill-frame models about an equilibrium (Sec. III of the paper).

About any equilibrium of :mod:`momex_opt.formation` (satellites at x = 0, every
force-carrying link along z) the linearized motion splits into

* **out-of-plane** (z): uncoupled harmonic oscillators at frequency n (Eq. 21, 33);
* **in-plane** (x, y): Hill's equations plus the exchange coupling (Eq. 24, 34)

      ddx = 2 n dy' + 3 n^2 dx + G dx + u_x
      ddy = -2 n dx'           + G dy + u_y

  where ``G = M^-1 (D - W)`` is the mass-weighted Laplacian of the link graph with
  weights w_ij = alpha_ij / d_ij (N/m). The entries are psi = alpha/(m d) (Eq. 25).

``G`` is similar to the symmetric matrix ``S = M^-1/2 (D - W) M^-1/2``, so its
eigenvalues are real and >= 0; for a chain ``S`` is tridiagonal, which gives the
O(N) spectrum used by :mod:`momex_opt.stability`. The tilt of a chain is always an
eigenvector: G z* = n^2 z* by the z rows of Eq. (3).

State order
-----------
In-plane state, shape (4N,): ``[dx_0, dy_0, dx_1, dy_1, ..., dx'_0, dy'_0, ...]``
(positions in m, then rates in m/s, satellite by satellite as in Eq. 24).
In-plane input, shape (2N,): thruster accelerations ``[u_x0, u_y0, u_x1, ...]``, m/s^2
(added to the PD law, if any).
Out-of-plane state, shape (2N,): ``[dz_0, ..., dz_{N-1}, dz'_0, ...]``; inputs, shape
(N + L,): thruster accelerations u_z (m/s^2) then link-force changes d alpha (N).
"""

import numpy as np
import scipy.linalg
import scipy.sparse

import control

from ._validate import _short, boolean, gain, real_scalar, shown
from .exceptions import InputError
from .formation import Equilibrium

ALONG_TRACK_VARIANTS = ("absolute", "relative")


def _check_eq(eq):
    if not isinstance(eq, Equilibrium):
        raise InputError(f"equilibrium = {shown(eq)!r}: must be an Equilibrium "
                         f"(see chain_equilibrium, solve_equilibrium)", field="equilibrium")


def link_stiffness(equilibrium):
    """In-plane stiffness of each link, w = alpha / d, N/m, shape (L,)."""
    _check_eq(equilibrium)
    return equilibrium.alpha / equilibrium.separations


def coupling_matrix(equilibrium, sparse=False):
    """The in-plane exchange coupling G = M^-1 (D - W), 1/s^2, shape (N, N).

    Row i holds psi_ij = alpha_ij / (m_i d_ij) (Eq. 25): ``(G q)_i`` is the
    acceleration of satellite i from its beams tilting when the in-plane
    displacements are ``q``. Eq. (24) writes ``-G`` in its stiffness matrix.

    Parameters
    ----------
    equilibrium : Equilibrium
    sparse : bool, optional
        Return a ``scipy.sparse.csr_array``.
    """
    _check_eq(equilibrium)
    sparse = boolean("sparse", sparse)
    eq = equilibrium
    w = link_stiffness(eq)
    i, j = eq.links.T
    lap = scipy.sparse.coo_array(
        (np.concatenate([w, w, -w, -w]),
         (np.concatenate([i, j, i, j]), np.concatenate([i, j, j, i]))),
        shape=(eq.nsats, eq.nsats)).tocsr()
    g = scipy.sparse.diags_array(1.0 / eq.masses) @ lap
    return g.tocsr() if sparse else g.toarray()


def coupling_tridiagonal(equilibrium):
    """Symmetric tridiagonal form of the coupling, for O(N) spectra.

    Returns
    -------
    order : ndarray of int, shape (N,)
        Satellites chain by chain, top to bottom.
    diag, offdiag : ndarray, shapes (N,), (N-1,)
        Diagonal and off-diagonal of ``S = M^-1/2 (D - W) M^-1/2`` in that order,
        1/s^2; ``S`` is similar to G (same eigenvalues). Off-diagonals between
        different chains are 0.

    Raises
    ------
    InputError
        If the force-carrying links are not a set of chains (cannot happen for an
        equilibrium from :func:`~momex_opt.formation.solve_equilibrium`).
    """
    _check_eq(equilibrium)
    eq = equilibrium
    order = np.concatenate(eq.chains())
    rank = np.empty(eq.nsats, int)
    rank[order] = np.arange(eq.nsats)
    w = link_stiffness(eq)
    act = eq.alpha > 0
    ri, rj = rank[eq.links[act, 0]], rank[eq.links[act, 1]]
    lo = np.minimum(ri, rj)
    if not np.all(np.abs(ri - rj) == 1) or np.unique(lo).size != lo.size:
        raise InputError("links: the force-carrying links do not form chains; "
                         "use coupling_matrix for a general graph", field="links")
    m = eq.masses
    diag = np.zeros(eq.nsats)
    np.add.at(diag, eq.links[act, 0], w[act] / m[eq.links[act, 0]])
    np.add.at(diag, eq.links[act, 1], w[act] / m[eq.links[act, 1]])
    off = np.zeros(max(eq.nsats - 1, 0))
    off[lo] = -w[act] / np.sqrt(m[eq.links[act, 0]] * m[eq.links[act, 1]])
    return order, diag[order], off


def coupling_eigenvalues(equilibrium, select="all"):
    """Eigenvalues of G (real, >= 0, ascending), 1/s^2.

    Parameters
    ----------
    equilibrium : Equilibrium
    select : {"all", "max"}
        ``"max"`` returns the largest only (bisection on the tridiagonal form, O(N)).

    Returns
    -------
    ndarray, shape (N,) or ()
    """
    _check_eq(equilibrium)
    if not isinstance(select, str) or select not in ("all", "max"):
        raise InputError(f"select = {_short(select)}: must be 'all' or 'max'", field="select")
    _, d, e = coupling_tridiagonal(equilibrium)
    if d.size == 1:
        lam = d.copy()
        return lam if select == "all" else float(lam[0])
    if select == "max":
        k = d.size - 1
        return float(scipy.linalg.eigvalsh_tridiagonal(
            d, e, select="i", select_range=(k, k), lapack_driver="stebz")[0])
    return scipy.linalg.eigvalsh_tridiagonal(d, e)


def along_track_projector(masses, chains, along_track="absolute"):
    """The along-track law of the PD feedback: ``dy`` -> the ``dy`` the gain acts on.

    ``"absolute"``: every satellite's own ``dy_i`` (identity). ``"relative"``:
    ``dy_i - ybar_c``, ``ybar_c`` the mass-weighted along-track displacement of the
    satellite's chain ``c``, so the chain's net along-track thrust is zero and it may
    drift as a whole (the variant mentioned after Eq. 28). A chain of one satellite
    (an unlinked satellite) projects to zero: there is nothing to be relative to.

    This is the one definition of the law: :func:`inplane_matrices`, the simulator's
    :class:`~momex_opt.sim.PDController` and the certificates' gain matrices use it.

    Parameters
    ----------
    masses : array_like, shape (N,)
        Satellite masses, kg.
    chains : sequence of array_like of int
        Satellite indices of each chain (``Equilibrium.chains()``).
    along_track : {"absolute", "relative"}

    Returns
    -------
    ndarray, shape (N, N)
        ``P`` with ``(P dy)_i`` the along-track error of satellite i.

    Raises
    ------
    InputError
        An unknown ``along_track`` or a chain index outside ``0..N-1``.
    """
    check_along_track(along_track)
    m = np.asarray(masses, dtype=float)
    N = m.size
    P = np.eye(N)
    if along_track == "absolute":
        return P
    for c in chains:
        c = np.asarray(c, dtype=int)
        if c.size and (c.min() < 0 or c.max() >= N):
            raise InputError(f"chains: index {int(c.max()) if c.max() >= N else int(c.min())} "
                             f"is not a satellite index 0..{N - 1}", field="chains")
        mc = m[c]
        P[np.ix_(c, c)] -= np.outer(np.ones(c.size), mc / mc.sum())
    return P


def check_along_track(along_track):
    """Return ``along_track`` if it is one of :data:`ALONG_TRACK_VARIANTS`, else raise."""
    if not (isinstance(along_track, str) and along_track in ALONG_TRACK_VARIANTS):
        raise InputError(f"along_track = {shown(along_track)!r}: must be one of "
                         f"{ALONG_TRACK_VARIANTS}", field="along_track")
    return along_track


def inplane_matrices(equilibrium, kp=0.0, kd=0.0, along_track="absolute"):
    """State and input matrices of the linearized in-plane motion with PD feedback.

    The thruster law is Eq. (28) with the sign of Eq. (29)/(34) and a rate term:
    ``u_i = -kp_i dq_i - kd_i dq'_i + v_i`` on x and y, where ``v`` is the model input.
    With ``along_track="relative"`` the y part acts on ``dy_i - ybar`` (and its rate),
    ``ybar`` the mass-weighted along-track displacement of the satellite's chain: the
    variant mentioned after Eq. (28), which thrusts with zero net along-track force and
    lets the chain drift as a whole.

    Parameters
    ----------
    equilibrium : Equilibrium
    kp : float or array_like, shape (N,)
        Proportional gain, 1/s^2 (uniform or one per satellite).
    kd : float or array_like, shape (N,)
        Derivative gain, 1/s.
    along_track : {"absolute", "relative"}

    Returns
    -------
    A : ndarray, shape (4N, 4N)
        In 1/s and 1/s^2; state order in the module docstring.
    B : ndarray, shape (4N, 2N)
        Thruster acceleration input, dimensionless (m/s^2 into m/s^2).
    """
    _check_eq(equilibrium)
    eq = equilibrium
    N = eq.nsats
    kp = gain("kp", kp, N)
    kd = gain("kd", kd, N)
    n = eq.n
    G = coupling_matrix(eq)
    P = along_track_projector(eq.masses, eq.chains(), along_track)
    Kx = G + (3 * n**2) * np.eye(N) - np.diag(kp)
    Ky = G - np.diag(kp) @ P
    Dx = -np.diag(kd)
    Dy = -np.diag(kd) @ P
    stiff = np.zeros((2 * N, 2 * N))
    damp = np.zeros((2 * N, 2 * N))
    ix, iy = np.arange(0, 2 * N, 2), np.arange(1, 2 * N, 2)
    stiff[np.ix_(ix, ix)] = Kx
    stiff[np.ix_(iy, iy)] = Ky
    damp[np.ix_(ix, ix)] = Dx
    damp[np.ix_(iy, iy)] = Dy
    damp[ix, iy] += 2 * n       # Coriolis, Eq. (1)
    damp[iy, ix] -= 2 * n
    A = np.block([[np.zeros((2 * N, 2 * N)), np.eye(2 * N)], [stiff, damp]])
    B = np.vstack([np.zeros((2 * N, 2 * N)), np.eye(2 * N)])
    return A, B


def _names(prefix, N, axes):
    return [f"{prefix}{a}{i}" for i in range(N) for a in axes]


def inplane_model(equilibrium, kp=0.0, kd=0.0, along_track="absolute"):
    """Linearized in-plane model as a python-control ``StateSpace`` (Eq. 24, 29, 34).

    ``kp = kd = 0`` gives the open-loop model of Eq. (24); otherwise the closed loop
    under the PD law of Eq. (28). See :func:`inplane_matrices` for the law, units and
    the along-track variant.

    Returns
    -------
    control.StateSpace
        4N states (``dx0, dy0, ..., vx0, vy0, ...``), 2N inputs (thruster
        accelerations ``ux0, uy0, ...``, m/s^2), 4N outputs (the state).
    """
    A, B = inplane_matrices(equilibrium, kp, kd, along_track)
    N = equilibrium.nsats
    states = _names("d", N, "xy") + _names("v", N, "xy")
    return control.ss(A, B, np.eye(4 * N), np.zeros((4 * N, 2 * N)),
                      states=states, inputs=_names("u", N, "xy"), outputs=states,
                      name="inplane")


def outofplane_matrices(equilibrium, kp=0.0, kd=0.0):
    """State and input matrices of the linearized out-of-plane motion (Eq. 21, 33).

    ``dz_i'' = -n^2 dz_i - kp_i dz_i - kd_i dz_i' + u_zi + (sum_l B_il d alpha_l) / m_i``:
    with the nominal alpha of Eq. (18) the constant terms of Eq. (33) vanish, leaving
    harmonic oscillators; a change d alpha_ij on a z-aligned link pushes i and j apart.

    Parameters
    ----------
    equilibrium : Equilibrium
    kp : float or array_like, shape (N,)
        Thruster proportional gain on z, 1/s^2 (default 0, as in the paper).
    kd : float or array_like, shape (N,)
        Thruster derivative gain on z, 1/s.

    Returns
    -------
    A : ndarray, shape (2N, 2N)
    B : ndarray, shape (2N, N + L)
        Inputs: u_z (m/s^2, N of them) then d alpha (N, L of them).
    """
    _check_eq(equilibrium)
    eq = equilibrium
    N, L = eq.nsats, eq.nlinks
    kp = gain("kp", kp, N)
    kd = gain("kd", kd, N)
    n = eq.n
    A = np.block([[np.zeros((N, N)), np.eye(N)],
                  [-(n**2) * np.eye(N) - np.diag(kp), -np.diag(kd)]])
    Balpha = np.zeros((N, L))
    if L:
        i, j = eq.links.T
        ez = (eq.positions[i, 2] - eq.positions[j, 2]) / eq.separations
        Balpha[i, np.arange(L)] = ez / eq.masses[i]
        Balpha[j, np.arange(L)] = -ez / eq.masses[j]
    B = np.vstack([np.zeros((N, N + L)), np.hstack([np.eye(N), Balpha])])
    return A, B


def outofplane_model(equilibrium, kp=0.0, kd=0.0):
    """Linearized out-of-plane model as a python-control ``StateSpace`` (Eq. 33).

    Parameters
    ----------
    equilibrium : Equilibrium
    kp, kd : float or array_like, shape (N,)
        Optional thruster PD gains on z, 1/s^2 and 1/s (see :func:`outofplane_matrices`).

    Returns
    -------
    control.StateSpace
        2N states (``dz0, ..., vz0, ...``), N + L inputs (``uz0, ...`` in m/s^2, then
        ``dalpha0, ...`` in N), 2N outputs (the state).
    """
    A, B = outofplane_matrices(equilibrium, kp, kd)
    N, L = equilibrium.nsats, equilibrium.nlinks
    states = [f"dz{i}" for i in range(N)] + [f"vz{i}" for i in range(N)]
    inputs = [f"uz{i}" for i in range(N)] + [f"dalpha{l}" for l in range(L)]
    return control.ss(A, B, np.eye(2 * N), np.zeros((2 * N, N + L)),
                      states=states, inputs=inputs, outputs=states, name="outofplane")


def discretize(sys, dt):
    """Zero-order-hold discretization of a model (thrust held over each period).

    Parameters
    ----------
    sys : control.StateSpace
        Continuous-time model.
    dt : float
        Sample period, s (> 0).

    Returns
    -------
    control.StateSpace
        Discrete-time model with ``sys.dt == dt``.

    Raises
    ------
    InputError
        ``dt`` not finite and positive, ``sys`` not a continuous-time StateSpace, or a
        period so long that the matrix exponential overflows (an unstable model grows
        as ``exp(s dt)``; the message gives the largest growth rate).
    """
    dt = real_scalar("dt", dt, positive=True)
    if not isinstance(sys, control.StateSpace) or not control.isctime(sys, strict=True):
        raise InputError(f"sys is a {type(sys).__name__}"
                         + (f" with dt = {sys.dt}" if hasattr(sys, "dt") else "")
                         + ": must be a continuous-time control.StateSpace", field="sys")
    with np.errstate(over="ignore", invalid="ignore"):
        sysd = control.sample_system(sys, dt, method="zoh")
    if not (np.all(np.isfinite(sysd.A)) and np.all(np.isfinite(sysd.B))):
        rate = float(np.linalg.eigvals(np.asarray(sys.A)).real.max(initial=0.0))
        raise InputError(f"dt = {dt:g} s: the zero-order-hold model overflows (largest growth "
                         f"rate {rate:.3g} 1/s, so exp(rate dt) is not a float); use a shorter "
                         f"period", field="dt")
    return sysd
