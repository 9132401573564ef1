"""Exact stability analysis of PD-stabilized chains, and the paper's gain bounds.

Structure used throughout
-------------------------
With uniform gains the in-plane model of :mod:`momex_opt.linear` is

    q'' = J q' + (K0 + I (x) diag(3n^2, 0)) q + (G (x) I2) q - kp q - kd q'

where ``G`` (the exchange coupling) is diagonalizable with real eigenvalues
``0 = lambda_0 <= lambda_1 <= ...`` (it is similar to a symmetric matrix). The
Coriolis, gravity-gradient and PD terms act on each satellite alike, so they commute
with ``G (x) I2``. Changing coordinates with G's eigenvectors therefore splits the 4N
model exactly into N independent 4-state blocks, one per eigenvalue ``lambda``:

    x'' = 2n y' + (3n^2 + lambda - kp) x - kd x'
    y'' = -2n x' + (lambda - kp) y - kd y'

whose characteristic polynomial, with ``k = kp - lambda``, is

    p(s) = s^4 + 2kd s^3 + (kd^2 + 2k + n^2) s^2 + kd (2k - 3n^2) s + k (k - 3n^2).

The full characteristic polynomial is the product of the N block polynomials
(:func:`characteristic_polynomial`), and the model is (Lyapunov / asymptotically)
stable exactly when every block is: identical blocks of a diagonalizable G give
semisimple eigenvalues.

* ``kd > 0`` (asymptotic stability). Routh-Hurwitz on p: a1 > 0 needs k > 3n^2/2,
  a0 > 0 then needs k > 3n^2; for k > 3n^2 the remaining Hurwitz determinants are
  kd (2kd^2 + 2k + 5n^2) > 0 and kd^2 (kd^2 (4k - 6n^2) + 16 n^2 k - 15 n^4) > 0.
  So each block is stable iff ``kp > lambda + 3n^2``.
* ``kd = 0`` (Lyapunov stability). p is quadratic in S = s^2 with roots that must be
  real, negative and distinct (a double root gives a Jordan block): product
  k (k - 3n^2) > 0, sum n^2 + 2k > 0, discriminant n^4 + 16 n^2 k > 0. So each block is
  stable iff ``k in (-n^2/16, 0)`` or ``k > 3n^2``: a gyroscopic window just below
  every eigenvalue besides the usual half-line.
* ``kd < 0``: the s^3 coefficient is negative; no block is stable.

Hence the **critical gain** is ``lambda_max(G) + 3 n^2`` (:func:`critical_gain`), and
the Lyapunov-stable set with ``kd = 0`` is the intersection over the eigenvalues of
``(lambda - n^2/16, lambda) U (lambda + 3n^2, inf)`` (:func:`stable_gains`), which is
not an interval in general: the equal-mass, equal-spacing five-craft chain of Eq. (47)
is Lyapunov stable for ``kp in (159/16, 10) n^2`` as well as for ``kp > 13 n^2``.

The tilt mode z* always has ``lambda = n^2`` (G z* = n^2 z* by Eq. 3), so every linked
chain needs kp > 4 n^2 (Eq. 32 is exact for any pair).
"""

from dataclasses import dataclass
import math
from typing import Optional

import numpy as np

from ._validate import _short, integer_value, real_array, real_scalar, shown
from .exceptions import InputError
from .formation import Equilibrium
from .linear import check_along_track, coupling_eigenvalues

INF = math.inf


def _check_eq(eq):
    if not isinstance(eq, Equilibrium):
        raise InputError(f"equilibrium = {shown(eq)!r}: must be an Equilibrium", field="equilibrium")


def _mode_set(lam, n, kd, y_controlled=True):
    """Stable kp of one modal block, as a list of open intervals (1/s^2)."""
    n2 = n * n
    if kd < 0:
        return []
    if not y_controlled:
        # chain-centroid mode under relative along-track control: x is an
        # oscillator s^2 + kd s + kp + n^2 once the y drift (s^2) is set aside
        return [(-n2, INF)]
    if kd > 0:
        return [(lam + 3 * n2, INF)]
    return [(lam - n2 / 16, lam), (lam + 3 * n2, INF)]


def _intersect(a, b):
    out = []
    for lo1, hi1 in a:
        for lo2, hi2 in b:
            lo, hi = max(lo1, lo2), min(hi1, hi2)
            if lo < hi:
                out.append((lo, hi))
    out.sort()
    return out


def _modes(eq, along_track):
    """Eigenvalues of G and, per eigenvalue, whether its y motion is feedback-controlled."""
    lam = np.asarray(coupling_eigenvalues(eq), dtype=float)
    ctrl = np.ones(lam.size, bool)
    if along_track == "relative":
        nchains = len(eq.chains())
        ctrl[:nchains] = False  # the nchains zero eigenvalues (chain translations)
    return lam, ctrl


def critical_gain(equilibrium, along_track="absolute"):
    """Exact proportional gain above which the PD-controlled in-plane motion is stable.

    ``kp_crit = lambda_max(G) + 3 n^2`` (1/s^2), computed from the tridiagonal form of
    the coupling in O(N) (bisection for the top eigenvalue, no gain sweep). For
    ``kp > kp_crit`` the in-plane motion is asymptotically stable for every
    ``kd > 0`` and Lyapunov stable for ``kd = 0``; for ``kp < kp_crit`` it is unstable
    for every ``kd > 0`` (for ``kd = 0`` see :func:`stable_gains` for the narrow
    windows below it).

    Proof sketch: the model splits into one 4-state block per eigenvalue lambda of
    G (module docstring). Routh-Hurwitz on the block polynomial
    ``s^4 + 2kd s^3 + (kd^2+2k+n^2) s^2 + kd(2k-3n^2) s + k(k-3n^2)``, k = kp - lambda,
    gives stability iff k > 3n^2 when kd > 0; the binding block is lambda_max. At
    k slightly below 3n^2, k(k-3n^2) < 0 gives a real positive root.

    Parameters
    ----------
    equilibrium : Equilibrium
    along_track : {"absolute", "relative"}
        Law of :func:`~momex_opt.linear.inplane_matrices`. Under ``"relative"`` the
        chains' along-track drift is set aside.

    Returns
    -------
    float
        Critical gain, 1/s^2. Divide by ``equilibrium.n**2`` for the paper's units.

    References
    ----------
    Eq. (29)-(32), (34)-(38).
    """
    _check_eq(equilibrium)
    check_along_track(along_track)
    n2 = equilibrium.n**2
    lam_max = coupling_eigenvalues(equilibrium, select="max")
    if along_track == "relative":
        nchains = len(equilibrium.chains())
        if nchains == equilibrium.nsats:   # no linked pair: only centroid modes
            return -n2
    return lam_max + 3 * n2


def stable_gains(equilibrium, kd=0.0, along_track="absolute"):
    """Exact set of uniform proportional gains that stabilize the in-plane motion.

    With ``kd = 0`` the set is that of Lyapunov (marginal) stability; with ``kd > 0``
    that of asymptotic stability. Both are computed as the intersection over the
    eigenvalues lambda of G of each modal block's set (module docstring):

    * kd > 0: ``(lambda + 3n^2, inf)``, so the set is ``(critical_gain, inf)``;
    * kd = 0: ``(lambda - n^2/16, lambda) U (lambda + 3n^2, inf)``, so the set may
      have a narrow window below the critical gain.

    Parameters
    ----------
    equilibrium : Equilibrium
    kd : float, optional
        Uniform derivative gain, 1/s (default 0). Negative values give an empty set.
    along_track : {"absolute", "relative"}
        Under ``"relative"`` each chain's centroid mode only needs kp > -n^2 on x
        (its along-track drift is set aside).

    Returns
    -------
    list of tuple(float, float)
        Disjoint open intervals ``(low, high)`` of kp, 1/s^2, ascending; ``high`` may
        be ``inf``. Intervals narrower than the eigenvalue error bound
        (64 N eps (lambda_max + 3n^2)) are dropped as round-off.
    """
    _check_eq(equilibrium)
    check_along_track(along_track)
    kd = real_scalar("kd", kd)
    n = equilibrium.n
    lam, ctrl = _modes(equilibrium, along_track)
    cur = [(-INF, INF)]
    # visit distinct blocks from the top eigenvalue down: the set shrinks fastest
    for k in np.argsort(-lam, kind="stable"):
        cur = _intersect(cur, _mode_set(float(lam[k]), n, kd, bool(ctrl[k])))
        if not cur:
            break
    tol = 64 * lam.size * np.finfo(float).eps * (float(lam.max()) + 3 * n * n)
    return [(lo, hi) for lo, hi in cur if hi - lo > tol]


def block_polynomial(lam, n, kp, kd=0.0):
    """Characteristic polynomial of one modal block, coefficients highest first.

    ``s^4 + 2kd s^3 + (kd^2 + 2k + n^2) s^2 + kd (2k - 3n^2) s + k (k - 3n^2)`` with
    ``k = kp - lam``.

    Parameters
    ----------
    lam : float
        Eigenvalue of the coupling G, 1/s^2.
    n : float
        Mean motion, rad/s.
    kp : float
        Uniform proportional gain, 1/s^2.
    kd : float, optional
        Uniform derivative gain, 1/s.

    Returns
    -------
    ndarray, shape (5,)

    Raises
    ------
    InputError
        A value that is not a finite real number, or ``n <= 0``.
    """
    lam = real_scalar("lam", lam)
    n = real_scalar("n", n, positive=True)
    kp = real_scalar("kp", kp)
    kd = real_scalar("kd", kd)
    k = kp - lam
    n2 = n * n
    return np.array([1.0, 2 * kd, kd * kd + 2 * k + n2, kd * (2 * k - 3 * n2), k * (k - 3 * n2)])


def characteristic_polynomial(equilibrium, kp, kd=0.0):
    """Characteristic polynomial of the uniform-PD in-plane model, highest power first.

    The product of the N block polynomials (:func:`block_polynomial`); for two craft
    with kd = 0 it is Eq. (30)-(31), for three equal craft Eq. (35)-(36), for kp = 0
    Eq. (27). Coefficients are in SI (s in 1/s).

    Returns
    -------
    ndarray, shape (4N + 1,)
    """
    _check_eq(equilibrium)
    kp = real_scalar("kp", kp)
    kd = real_scalar("kd", kd)
    p = np.array([1.0])
    for lam in coupling_eigenvalues(equilibrium):
        p = np.polymul(p, block_polynomial(float(lam), equilibrium.n, kp, kd))
    return p


def spectral_abscissa(A):
    """Largest real part of the eigenvalues of a square matrix or ``StateSpace``.

    Parameters
    ----------
    A : array_like, shape (n, n), or control.StateSpace
        State matrix (its ``A`` is used for a ``StateSpace``), units 1/s.

    Returns
    -------
    float
        max Re(eig(A)), 1/s.
    """
    A = getattr(A, "A", A)
    A = real_array("A", A, ndim=2)
    if A.shape[0] != A.shape[1]:
        raise InputError(f"A has shape {A.shape}: must be square", field="A")
    return float(np.linalg.eigvals(A).real.max())


# ---------------------------------------------------------------- paper bounds
def two_craft_gain_bound(n):
    """Eq. (32): kp > 4 n^2 stabilizes a two-craft z-axis pair, 1/s^2.

    Valid for any two masses and any separation, with uniform kp on x and y of both
    satellites (absolute along-track control): the coupling of a pair has eigenvalues
    0 and psi_1 + psi_2 = n^2 (Eq. 26), so 4 n^2 equals :func:`critical_gain` exactly.
    """
    n = real_scalar("n", n, positive=True)
    return 4 * n * n


def three_craft_gain_bound(n):
    """Eq. (37): kp > 6 n^2 for a three-craft chain, 1/s^2.

    Exact (equal to :func:`critical_gain`) for three **equal masses with equal
    spacing**, the case whose coefficients Eq. (36) lists. With equal masses and
    unequal spacing the coupling's top eigenvalue exceeds 3 n^2 and 6 n^2 is *not*
    sufficient; with unequal masses it can be either side.
    """
    n = real_scalar("n", n, positive=True)
    return 6 * n * n


def paper_gain_bound(N, n):
    """Eq. (38): kp > (6 - N + sum_{i=3}^{N} i) n^2 = (3 + N(N-1)/2) n^2, in 1/s^2.

    Valid for **equal masses and equal spacing** with uniform kp on x and y. There the
    coupling's eigenvalues are k(k+1)/2 n^2, k = 0..N-1, so the bound equals
    :func:`critical_gain` exactly: sufficient for every kd >= 0 and necessary for
    kd > 0. With kd = 0 it is not necessary for N >= 5, where a Lyapunov-stable window
    ``((N(N-1)/2 - 1/16) n^2, N(N-1)/2 n^2)`` lies below it. For unequal masses or
    spacing it is neither: use :func:`critical_gain`. N = 2 gives Eq. (32), N = 3
    Eq. (37).

    Parameters
    ----------
    N : int
        Number of satellites (>= 2).
    n : float
        Mean motion, rad/s.
    """
    if integer_value(N) is None or integer_value(N) < 2:
        raise InputError(f"N = {shown(N)!r}: must be an integer >= 2", field="N")
    N = integer_value(N)
    n = real_scalar("n", n, positive=True)
    # 6 - N + sum_{k=3}^{N} k in closed form (the sum hung for N = 2**64)
    c = 6 - N + N * (N + 1) // 2 - 3
    try:
        return float(c) * n * n
    except OverflowError:
        raise InputError(f"N = {_short(N)}: too large (the bound overflows a float)",
                         field="N") from None


@dataclass(frozen=True)
class StabilityReport:
    """Result of :func:`stability_report`: the exact analysis beside the paper's bound.

    Attributes
    ----------
    nsats : int
    mean_motion : float
        n, rad/s.
    kd : float
        Uniform derivative gain analysed, 1/s.
    along_track : {"absolute", "relative"}
    coupling_eigenvalues : ndarray, shape (N,)
        Eigenvalues of the exchange coupling G, 1/s^2, ascending.
    critical_gain : float
        Exact critical kp, 1/s^2 (:func:`critical_gain`).
    stable_gains : tuple of (float, float)
        The exact stable set of kp, 1/s^2 (:func:`stable_gains`).
    paper_bound : float or None
        Eq. (38)'s bound, 1/s^2, for a single chain (None otherwise).
    paper_bound_valid : bool or None
        Whether Eq. (38) applies (equal masses and spacing, or N = 2).
    paper_bound_sufficient : bool or None
        Whether Eq. (38)'s bound lies at or above the exact critical gain.
    """

    nsats: int
    mean_motion: float
    kd: float
    along_track: str
    coupling_eigenvalues: np.ndarray
    critical_gain: float
    stable_gains: tuple
    paper_bound: Optional[float] = None
    paper_bound_valid: Optional[bool] = None
    paper_bound_sufficient: Optional[bool] = None

    def __str__(self):
        """The :meth:`summary` as indented JSON text."""
        from .results import summary_text
        return summary_text(self.summary())

    def __repr__(self):
        return (f"<StabilityReport N={self.nsats} critical_gain="
                f"{self.critical_gain / self.mean_motion ** 2:.6g} n^2 kd={self.kd:.3g} 1/s "
                f"along_track={self.along_track}>")

    def summary(self):
        """JSON-ready dict: SI values and the same in units of n^2 (the paper's).

        ``coupling_eigenvalues_n2`` is None beyond 50 satellites (the list would drown
        the rest); the Eq. (38) keys appear for a single chain only.
        """
        n2 = self.mean_motion**2
        lam = self.coupling_eigenvalues
        out = {
            "nsats": self.nsats,
            "mean_motion_rad_s": self.mean_motion,
            "kd_per_s": self.kd,
            "along_track": self.along_track,
            "coupling_eigenvalues_n2": (lam / n2).tolist() if lam.size <= 50 else None,
            "critical_gain_per_s2": self.critical_gain,
            "critical_gain_n2": self.critical_gain / n2,
            "stable_gains_per_s2": [[lo, hi] for lo, hi in self.stable_gains],
            "stable_gains_n2": [[lo / n2, hi / n2] for lo, hi in self.stable_gains],
        }
        if self.paper_bound is not None:
            out["paper_bound_n2"] = self.paper_bound / n2
            out["paper_bound_valid"] = self.paper_bound_valid
            out["paper_bound_sufficient"] = self.paper_bound_sufficient
        return out


def stability_report(equilibrium, kd=0.0, along_track="absolute"):
    """The exact analysis and the paper's bound of one formation.

    Parameters
    ----------
    equilibrium : Equilibrium
    kd : float, optional
        Uniform derivative gain, 1/s.
    along_track : {"absolute", "relative"}

    Returns
    -------
    StabilityReport
        Critical gain and stable sets (1/s^2; :meth:`StabilityReport.summary` adds units
        of n^2, the paper's); for a single chain also Eq. (38)'s bound, whether it is
        valid (equal masses and spacing, or N = 2) and whether it is sufficient.
    """
    _check_eq(equilibrium)
    eq = equilibrium
    kc = critical_gain(eq, along_track)
    sets = stable_gains(eq, kd=kd, along_track=along_track)
    paper = {}
    chains = eq.chains()
    if len(chains) == 1 and eq.nsats >= 2:
        d = -np.diff(eq.positions[chains[0], 2])
        uniform = bool(np.allclose(eq.masses, eq.masses[0], rtol=1e-12)
                       and np.allclose(d, d[0], rtol=1e-12))
        pb = paper_gain_bound(eq.nsats, eq.n)
        paper = dict(paper_bound=pb, paper_bound_valid=bool(uniform or eq.nsats == 2),
                     paper_bound_sufficient=bool(pb >= kc * (1 - 1e-12)))
    return StabilityReport(nsats=int(eq.nsats), mean_motion=eq.n, kd=float(kd),
                           along_track=along_track,
                           coupling_eigenvalues=np.asarray(coupling_eigenvalues(eq)),
                           critical_gain=kc, stable_gains=tuple(tuple(iv) for iv in sets),
                           **paper)
