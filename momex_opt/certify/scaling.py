"""Nondimensionalization: an explicit, invertible map between SI and solver units.

Raw in-plane models mix n^2 ~ 1e-6 1/s^2 with O(1) entries, and metre-scale states;
conic solvers then stall or return inaccurate answers (see
``benchmarks/bench_certify.py`` and ``tests/test_certify_api.py``). Before any LMI
is built, states, time and inputs are rescaled:

``x = D xn`` (D = diag(d) > 0), ``t = t0 tau``, ``u = su un``, so that

* ``An = t0 D^-1 A D``, ``Bn = t0 su D^-1 B``, ``Kn = K D / su``;
* a certificate ``(Pn, sigma_n)`` maps back as ``P = D^-1 Pn D^-1``,
  ``sigma = sigma_n / t0`` (``V = x^T P x = xn^T Pn xn``).

For a formation the physical choice is time in 1/n (t0 = 1/n) and lengths in a
formation scale L: positions by L, rates by L n, accelerations by L n^2
(:meth:`Scaling.for_equilibrium`). For users' own matrices a diagonal balancing of
``A`` (LAPACK ``gebal`` via ``scipy.linalg.matrix_balance``) and its spectral radius
give ``d`` and ``t0`` (:meth:`Scaling.for_matrices`).
"""

from dataclasses import dataclass

import numpy as np
import scipy.linalg


@dataclass(frozen=True)
class Scaling:
    """Diagonal state scaling ``d`` (SI per unit), time unit ``t0`` (s), input unit ``su``."""

    d: np.ndarray
    t0: float
    su: float = 1.0

    @classmethod
    def identity(cls, nstates):
        """No scaling (the raw SI problem), for comparisons."""
        return cls(np.ones(nstates), 1.0, 1.0)

    @classmethod
    def for_equilibrium(cls, equilibrium, length=None):
        """Time in 1/n, positions in ``length`` (default the formation's length scale),
        rates in ``length * n``, accelerations in ``length * n^2``; state order of
        :mod:`momex_opt.linear` (4N in-plane states)."""
        n = equilibrium.n
        L = float(length if length is not None else equilibrium.length_scale)
        N = equilibrium.nsats
        d = np.concatenate([np.full(2 * N, L), np.full(2 * N, L * n)])
        return cls(d, 1.0 / n, L * n * n)

    @classmethod
    def for_matrices(cls, A, B=None):
        """Balancing of A (powers of two, exact) and t0 = 1 / spectral radius."""
        A = np.asarray(A, float)
        _, (s, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
        s = np.asarray(s, float)
        Ab = A * (s[None, :] / s[:, None])
        rho = float(np.abs(np.linalg.eigvals(Ab)).max()) if A.size else 0.0
        if not rho > 0:
            rho = float(np.abs(Ab).max()) or 1.0
        t0 = 2.0 ** np.round(-np.log2(rho))       # exact power of two
        su = 1.0
        if B is not None and np.asarray(B).size:
            Bn = t0 * np.asarray(B, float) / s[:, None]
            bmax = float(np.abs(Bn).max())
            if bmax > 0:
                su = 2.0 ** np.round(-np.log2(bmax))
        return cls(s, float(t0), float(su))

    # ------------------------------------------------------------------ maps
    def A(self, A):
        """SI state matrix -> nondimensional."""
        d = self.d
        return self.t0 * np.asarray(A, float) * (d[None, :] / d[:, None])

    def B(self, B):
        """SI input matrix -> nondimensional."""
        return self.t0 * self.su * np.asarray(B, float) / self.d[:, None]

    def K_to_si(self, Kn):
        """Nondimensional gain -> SI (u = K x)."""
        return self.su * np.asarray(Kn, float) / self.d[None, :]

    def K(self, K):
        """SI gain -> nondimensional."""
        return np.asarray(K, float) * self.d[None, :] / self.su

    def P_to_si(self, Pn):
        """Nondimensional Lyapunov matrix -> SI."""
        d = self.d
        return np.asarray(Pn, float) / d[:, None] / d[None, :]

    def rate_to_si(self, sn):
        """Nondimensional decay rate -> 1/s."""
        return sn / self.t0

    def rate(self, sigma):
        """Decay rate, 1/s -> nondimensional."""
        return sigma * self.t0

    def to_dict(self):
        """What a certificate stores (``t0``, ``d``, ``su``)."""
        return {"t0": float(self.t0), "d": self.d.tolist(), "su": float(self.su)}
