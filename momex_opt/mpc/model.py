"""The prediction model of the MPC: ZOH-discretized, nondimensionalized Hill model.

State and input of the controller (SI, deviations from the equilibrium):

* state ``x``, shape (6N,): the in-plane state of :mod:`momex_opt.linear`
  ``[dx_0, dy_0, ..., dx'_0, dy'_0, ...]`` (4N) followed by the out-of-plane state
  ``[dz_0, ..., dz'_0, ...]`` (2N); m and m/s;
* input ``u``: the in-plane thruster accelerations ``[u_x0, u_y0, ...]`` (2N, m/s^2)
  followed by either the out-of-plane thruster accelerations ``u_z`` (N, m/s^2) or,
  with ``alpha_control=True``, the changes ``d alpha`` of the link forces from their
  nominal values (L, N): the z motion of a chain is linear in alpha (Eq. 33).

Scaling
-------
The QP works in nondimensional variables ``x_s = Sx^-1 x``, ``u_s = Su^-1 u``: time in
units of 1/n, lengths in units of the formation's length scale ``l``
(:attr:`~momex_opt.formation.Equilibrium.length_scale`), so positions are divided by
``l``, rates by ``l n``, accelerations by ``l n^2`` and forces by
``F = m_max n^2 l`` (:attr:`~momex_opt.formation.Equilibrium.force_scale`). The map is
diagonal and invertible; the scaled model is ``A_s = Sx^-1 A_d Sx``,
``B_s = Sx^-1 B_d Su`` with ``(A_d, B_d)`` the zero-order hold of period ``dt``
(:func:`momex_opt.linear.discretize`).
"""

from dataclasses import dataclass

import numpy as np
import scipy.linalg

import control

from ..linear import discretize, inplane_matrices, outofplane_matrices


@dataclass(frozen=True, eq=False)
class ScaledModel:
    """Discrete prediction model in scaled units (see the module docstring).

    Attributes
    ----------
    A : ndarray, shape (nx, nx)
        Scaled ZOH state matrix (dimensionless).
    B : ndarray, shape (nx, nu)
        Scaled ZOH input matrix (dimensionless).
    Sx : ndarray, shape (nx,)
        State scales, SI per scaled unit (m, m/s).
    Su : ndarray, shape (nu,)
        Input scales, SI per scaled unit (m/s^2, N).
    dt : float
        Sample period, s.
    nsats, nlinks : int
    alpha_control : bool
        True if the last ``nlinks`` inputs are link-force changes, else the last
        ``nsats`` inputs are z thrust.
    """

    A: np.ndarray
    B: np.ndarray
    Sx: np.ndarray
    Su: np.ndarray
    dt: float
    nsats: int
    nlinks: int
    alpha_control: bool

    @property
    def nstates(self):
        return self.A.shape[0]

    @property
    def ninputs(self):
        return self.B.shape[1]

    @property
    def thrust_inputs(self):
        """Indices of the inputs that are thruster accelerations, shape (2N,) or (3N,)."""
        N = self.nsats
        return np.arange(2 * N if self.alpha_control else 3 * N)

    @property
    def position_states(self):
        """Indices of the position states (dx, dy of all satellites, then dz), shape (3N,)."""
        N = self.nsats
        return np.concatenate([np.arange(2 * N), 4 * N + np.arange(N)])

    def thrust_position_states(self):
        """Positions moved by thrust: x, y always, z too unless ``alpha_control``."""
        N = self.nsats
        return np.arange(2 * N) if self.alpha_control else self.position_states


def continuous_matrices(equilibrium, alpha_control):
    """Continuous-time ``(A, B)`` of the full model in SI, shapes (6N, 6N), (6N, nu)."""
    N = equilibrium.nsats
    Ai, Bi = inplane_matrices(equilibrium)
    Ao, Bo = outofplane_matrices(equilibrium)
    Bo = Bo[:, N:] if alpha_control else Bo[:, :N]
    A = scipy.linalg.block_diag(np.asarray(Ai), Ao)
    B = scipy.linalg.block_diag(np.asarray(Bi), Bo)
    return A, B


def build_model(equilibrium, dt, alpha_control=False):
    """The scaled ZOH prediction model of ``equilibrium`` at period ``dt`` (s).

    Returns
    -------
    ScaledModel
    """
    eq = equilibrium
    N, L = eq.nsats, eq.nlinks
    A, B = continuous_matrices(eq, alpha_control)
    sysd = discretize(control.ss(A, B, np.eye(A.shape[0]), np.zeros((A.shape[0], B.shape[1]))),
                      dt)
    ell, n = eq.length_scale, eq.n
    Sx = np.concatenate([np.full(2 * N, ell), np.full(2 * N, ell * n),
                         np.full(N, ell), np.full(N, ell * n)])
    acc = ell * n**2
    Su = np.concatenate([np.full(2 * N, acc),
                         np.full(L, eq.force_scale) if alpha_control else np.full(N, acc)])
    As = np.asarray(sysd.A) * (Sx[None, :] / Sx[:, None])
    Bs = np.asarray(sysd.B) * (Su[None, :] / Sx[:, None])
    return ScaledModel(A=As, B=Bs, Sx=Sx, Su=Su, dt=float(dt), nsats=N, nlinks=L,
                       alpha_control=bool(alpha_control))


def state_vector(equilibrium, hill):
    """Controller state ``x`` (SI, shape (6N,)) from Hill states ``hill`` (N, 6) or a
    history (K, N, 6) -> (K, 6N): deviations from the equilibrium positions."""
    hill = np.asarray(hill, dtype=float)
    d = hill[..., :3] - equilibrium.positions
    v = hill[..., 3:]
    lead = hill.shape[:-2]
    return np.concatenate([d[..., :2].reshape(*lead, -1), v[..., :2].reshape(*lead, -1),
                           d[..., 2], v[..., 2]], axis=-1)
