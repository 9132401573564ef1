"""Modal-block certificates for uniform per-satellite feedback (any N, no solver).

With the same gain on every satellite (uniform PD, or one 2 x 4 gain ``K1`` on each
satellite's ``[dx, dy, dx', dy']``) the in-plane model splits exactly into N 4-state
blocks, one per eigenvalue lambda of the coupling (see :mod:`momex_opt.stability`).
In mass-weighted coordinates ``p_i = sqrt(m_i) q_i`` the coupling is the symmetric
``S``; with ``S = U diag(lambda) U^T`` the modal coordinates ``xi = (U^T (x) I4) p``
evolve with blocks ``A_k = A_cl(0) + lambda_k E``. Each block is certified by
solving a 4 x 4 Lyapunov equation (batched in numpy):

* exponential (kd > 0): ``(A_k + s I)^T P_k + P_k (A_k + s I) = -I``;
* Lyapunov (kd = 0, conservative blocks): ``P_k = Re(W^H W)``, ``W = V^-1`` from the
  block's eigenvectors, an exact quadratic invariant when the block's eigenvalues
  are imaginary and semisimple (``A_k^T P_k + P_k A_k = 0``).

The assembled certificate ``V = sum_k xi_k^T P_k xi_k`` is re-checked by
:meth:`~momex_opt.certify.Certificate.verify`, which recomputes the eigen-decomposition
and bounds its error. Everything is nondimensional (time in 1/n).
"""

import dataclasses
import time

import numpy as np
import scipy.linalg

from ..exceptions import CertificateError, NotCertifiable
from ..linear import coupling_tridiagonal
from .certificate import Certificate, balanced_blocks, model_hash
from .models import closed_loop_blocks, modal_description, pd_block_gain

#: fractions of the largest possible rate tried, in order, when decay_rate is None
RATE_FRACTIONS = (0.99, 0.9, 0.5)


def block_matrices(equilibrium, K1):
    """Nondimensional closed-loop blocks (N, 4, 4), ascending eigenvalues of G / n^2.

    Parameters
    ----------
    equilibrium : Equilibrium
    K1 : ndarray (2, 4)
        Per-satellite gain, SI (u = K1 [dx, dy, dx', dy']).
    """
    n = equilibrium.n
    _, d, e = coupling_tridiagonal(equilibrium)
    lam = d.copy() if d.size == 1 else scipy.linalg.eigvalsh_tridiagonal(d, e)
    lam = lam / n**2
    return lam, closed_loop_blocks(K1, n, lam)[0]


def stiffness_balance(Ak):
    """Powers of two ``a_k ~ 1 / sqrt(stiffness)``: ``D_k^-1 A_k D_k`` balanced for
    ``D_k = diag(a_k, a_k, 1, 1)`` (position-to-acceleration entries ~ 1 / a_k^2)."""
    k = np.maximum(np.maximum(np.abs(Ak[:, 2, 0]), np.abs(Ak[:, 3, 1])), 1.0)
    return 2.0 ** -np.round(0.5 * np.log2(k))


def lyapunov_blocks(Ak, s):
    """Solve (A_k + s I)^T P_k + P_k (A_k + s I) = -D_k^-2 for a stack of 4 x 4 blocks.

    Solved on the balanced blocks ``D_k^-1 A_k D_k`` (:func:`stiffness_balance`) with
    right-hand side ``-I`` and mapped back, ``P_k = D_k^-1 P~_k D_k^-1``: a stiff block
    (kp ~ 1e8 n^2 at N = 10,000) then has a residual margin of order one in the
    balanced coordinates that :meth:`Certificate.verify` checks in.
    """
    a = stiffness_balance(Ak)
    Pt = _lyapunov_identity(balanced_blocks(np.zeros_like(Ak), Ak, a)[1], s)
    return balanced_blocks(Pt, np.zeros_like(Ak), 1.0 / a)[0]


def _lyapunov_identity(Ak, s):
    """Solve (A_k + s I)^T P_k + P_k (A_k + s I) = -I for a stack of 4 x 4 blocks."""
    N = Ak.shape[0]
    I4 = np.eye(4)
    Ah = Ak + s * I4[None]
    # row-major vec: vec(A^T P + P A) = (A^T (x) I + I (x) A^T) vec(P)
    At = np.transpose(Ah, (0, 2, 1))
    M = np.einsum("kij,ab->kiajb", At, I4).reshape(N, 16, 16) \
        + np.einsum("ij,kab->kiajb", I4, At).reshape(N, 16, 16)
    rhs = np.broadcast_to(-I4.reshape(16), (N, 16))
    P = np.linalg.solve(M, rhs[..., None])[..., 0].reshape(N, 4, 4)
    return 0.5 * (P + np.transpose(P, (0, 2, 1)))


def invariant_blocks(Ak):
    """P_k = Re(V^-H V^-1) for each block: A^T P + P A = 0 when eig(A) are imaginary."""
    w, V = np.linalg.eig(Ak)
    W = np.linalg.inv(V)
    P = np.real(np.conj(np.transpose(W, (0, 2, 1))) @ W)
    P = 0.5 * (P + np.transpose(P, (0, 2, 1)))
    return P / np.abs(P).max(axis=(1, 2), keepdims=True)


def modal_certificate(equilibrium, K1, decay_rate=None, gains=None, problem=None,
                      lyapunov=False):
    """Certificate for uniform per-satellite feedback by modal blocks (see module doc).

    Parameters
    ----------
    equilibrium : Equilibrium
    K1 : ndarray (2, 4)
        The gain every satellite applies to its own ``[dx, dy, dx', dy']``, SI.
    decay_rate : float, optional
        sigma to certify, 1/s. None: the largest of ``RATE_FRACTIONS`` times
        ``-spectral abscissa`` that verifies.
    gains : dict, optional
        Stored as the certificate's ``gains`` (e.g. PD kp, kd).
    problem : dict, optional
    lyapunov : bool
        Certify marginal (Lyapunov) stability only (conservative blocks, kd = 0).

    Returns
    -------
    Certificate
        Verified.

    Raises
    ------
    NotCertifiable
        If a block is unstable (spectral abscissa >= 0, or > 0 for ``lyapunov``), the
        requested rate exceeds what the spectrum allows, or no candidate verifies.
    """
    t_start = time.perf_counter()
    n = equilibrium.n
    lam, Ak = block_matrices(equilibrium, K1)
    eig = np.linalg.eigvals(Ak)
    alpha_nd = float(eig.real.max())
    # the eigenvalues the blocks are built for: verify() brackets them by Sturm counts
    modal = {**modal_description(equilibrium), "eigenvalues": lam.tolist()}
    base = dict(form="modal", K=np.asarray(K1, float), modal=modal, scaling={"t0": 1.0 / n},
                gains=gains or {"type": "matrix"}, problem=problem,
                model_hash=model_hash(None, modal, problem), solver="numpy (modal blocks)",
                spectral_abscissa=alpha_nd * n)
    scale = float(np.abs(eig).max()) or 1.0

    def fail(msg):
        c = Certificate(kind="lyapunov" if lyapunov else "exponential", decay_rate=0.0,
                        P=np.zeros((lam.size, 4, 4)), status="not_certifiable", success=False,
                        message=msg, solve_time=time.perf_counter() - t_start, **base)
        return NotCertifiable(msg, result=c)

    if lyapunov:
        if alpha_nd > 1e-9 * scale:
            raise fail(f"closed loop unstable: spectral abscissa {alpha_nd * n:.3e} 1/s > 0 "
                       f"(a modal block has an eigenvalue in the right half-plane)")
        P = invariant_blocks(Ak)
        cert = Certificate(kind="lyapunov", decay_rate=0.0, P=P, **base)
        try:
            cert.verify()
        except CertificateError as e:
            raise fail(f"no Lyapunov certificate: {e} (repeated or defective modes?)") from None
        return dataclasses.replace(cert, solve_time=time.perf_counter() - t_start,
                                   message="marginal (Lyapunov) stability: V' <= 0, no decay rate")
    if not alpha_nd < 0:
        raise fail(f"closed loop not asymptotically stable: spectral abscissa "
                   f"{alpha_nd * n:.3e} 1/s >= 0, so no decay rate sigma > 0 exists")
    if decay_rate is not None:
        sn_list = [float(decay_rate) / n]
        if not sn_list[0] < -alpha_nd:
            raise fail(f"decay_rate {decay_rate:.6g} 1/s >= -spectral abscissa "
                       f"{-alpha_nd * n:.6g} 1/s: no certificate can exist for that rate")
    else:
        sn_list = [f * -alpha_nd for f in RATE_FRACTIONS]
    last = None
    for sn in sn_list:
        P = lyapunov_blocks(Ak, sn)
        cert = Certificate(kind="exponential", decay_rate=sn * n, P=P, **base)
        try:
            cert.verify()
        except (CertificateError, np.linalg.LinAlgError) as e:
            last = e
            continue
        return dataclasses.replace(
            cert, solve_time=time.perf_counter() - t_start,
            message=f"decay rate {sn * n:.6g} 1/s = {sn / -alpha_nd:.4g} x (-spectral abscissa)")
    raise fail(f"no modal certificate verified: {last}")


def pd_modal_certificate(equilibrium, kp, kd, decay_rate=None, problem=None):
    """:func:`modal_certificate` for the uniform PD law (kp 1/s^2, kd 1/s)."""
    gains = {"type": "pd", "kp": [float(kp)] * equilibrium.nsats,
             "kd": [float(kd)] * equilibrium.nsats, "along_track": "absolute"}
    return modal_certificate(equilibrium, pd_block_gain(float(kp), float(kd)), decay_rate,
                             gains=gains, problem=problem, lyapunov=(kd == 0))
