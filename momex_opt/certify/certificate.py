"""The certificate object and its solver-free re-check (numpy only, no cvxpy).

A :class:`Certificate` states: "for the linear model(s) ``x' = (A + B K) x`` the
quadratic function ``V(x) = x^T P x`` is positive definite and decreases as
``V' <= -2 sigma V``" (``kind="exponential"``, so ``|x(t)| <= c e^{-sigma t} |x(0)|``),
or, with ``kind="lyapunov"``, only ``V' <= 0`` within a stated tolerance: a numerical
non-strict certificate cannot exclude an eigenvalue a rounding error to the right of
the imaginary axis, so what it states is ``V(t) <= V(0) exp(g t)`` with the reported
``growth_bound`` g (1/s, typically 1e-14 1/s: bounded over any mission, no decay rate).
That bound is all a Lyapunov certificate claims; it holds whatever the
eigenstructure, and covers any slow drift. verify also refuses a closed loop whose
repeated on-axis eigenvalue has numerically parallel eigenvectors
(:func:`_semisimple_on_axis`), i.e. the Jordan blocks floating point can detect
(coupling above about 1e-5 of the spectral radius); smaller ones are left to ``g``
(docs/certificate_format.md).

:meth:`Certificate.verify` recomputes everything from the stored numbers with plain
numpy linear algebra and raises :class:`CertificateError` when a check fails; the
solver that produced ``P`` is not trusted.

Two storage forms
-----------------
``form="dense"``
    ``models`` is a list of vertices ``{"A", "B"}`` (SI: 1/s, 1/s^2; B dimensionless
    for thruster accelerations), ``K`` the gain (u = K x, shape (ninputs, nstates)),
    ``P`` the Lyapunov matrix in SI (shape (nstates, nstates)), ``scaling`` the
    positive diagonal state scaling ``d`` and time unit ``t0`` used for the checks.
``form="modal"``
    Uniform per-satellite feedback on a formation: ``modal`` holds the coupling
    (masses, links, link stiffness alpha/d, mean motion n), ``K`` the 2 x 4 gain
    every satellite applies to its own ``[dx, dy, dx', dy']``, and ``P`` the N
    4 x 4 modal blocks (nondimensional: time in 1/n, mass-weighted modal
    coordinates), one per eigenvalue of the coupling in ascending order. verify()
    recomputes the eigenvalues with a rigorous enclosure (Sturm counts per chain,
    O(N) memory; see :func:`_verify_modal` and :mod:`.spectrum`).

Tolerances (both forms, in the nondimensional coordinates ``xn = x / d``,
``tau = t / t0``, where a congruence leaves definiteness unchanged)
-----------------------------------------------------------------------------------
``tol_round = 16 m eps (2 ||An||_F + 2 |sigma t0|) ||Pn||_F`` bounds the rounding of
forming the residual and of its eigenvalues. Exponential: ``lambda_min(Pn) >
16 m eps ||Pn||_F`` and ``lambda_max(Rn) < -tol_round``. Lyapunov: the same on Pn and
``lambda_max(Rn) <= LYAPUNOV_RTOL ||An||_2 ||Pn||_2``; the certificate then reports
``growth_bound = max(lambda_max(Rn), 0) / lambda_min(Pn) / t0`` (1/s), a rate such
that ``V(t) <= V(0) exp(growth_bound t)``, which is what a non-strict numerical
certificate can honestly say.
"""

from dataclasses import dataclass, field, fields, asdict
import errno
import hashlib
import json
import math
import os
from pathlib import Path
import stat

import numpy as np

from ..exceptions import CertificateError, InputError
from ..linear import inplane_matrices
from ..results import write_atomic
from .schema import (FORMAT, MAX_DENSE_STATES, MAX_MODAL_SATS, MAX_VERTICES,
                     MAX_VERTEX_ENTRIES, check_depth, is_number, loads, parse_claim)
from .models import (BLOCK_B, E4, closed_loop_blocks, modal_block, modal_description,
                     pd_block_gain, pd_gain_matrix, satellite_major_permutation,
                     symmetric_coupling)
from .spectrum import enclosed_eigenvalues

EPS = np.finfo(float).eps
LYAPUNOV_RTOL = 1e-7
#: stored model vs the one rebuilt from the stored formation: relative, per entry
MODEL_RTOL = 1e-12
#: recorded spectral abscissa (and -decay_rate) vs recomputed: times the spectral radius
SPECTRUM_RTOL = 1e-9
#: a Lyapunov certificate's growth bound g must be <= GROWTH_RTOL x spectral radius
GROWTH_RTOL = 1e-3
#: Lyapunov: eigenvalues with Re >= -AXIS_RTOL x spectral radius are "on the axis", and
#: two of them closer than AXIS_RTOL x spectral radius are one repeated eigenvalue ...
AXIS_RTOL = 1e-6
#: ... which must be semisimple: its computed unit eigenvectors v_i, v_j must have
#: 1 - |v_i^H v_j| >= DEFECT_TOL (sigma_min [v_i v_j] >= ~1e-6); a Jordan block gives
#: (numerically) parallel eigenvectors and secular, polynomial drift
DEFECT_TOL = 1e-12
#: largest certificate file read by default, bytes
MAX_FILE_BYTES = 256 * 2**20
#: largest ``m max|A| max|P|`` (after P's power-of-two normalization, nondimensional)
#: accepted: above it a product in the residual, a norm or a tolerance can overflow
#: to inf, and every comparison against an infinite tolerance would pass
OVERFLOW_LIMIT = 1e300


def _arr(x):
    return None if x is None else np.asarray(x, dtype=float)


def _hash_obj(obj):
    """SHA-256 of a canonical JSON text of obj (arrays as nested lists, floats by repr)."""
    def conv(o):
        if isinstance(o, np.ndarray):
            return o.tolist() if o.dtype.kind in "fiub" else conv(o.tolist())
        if isinstance(o, dict):
            return {str(k): conv(v) for k, v in sorted(o.items())}
        if type(o) is list and all(type(v) is float or type(v) is int for v in o):
            return o            # fast path (same text): a flat list of plain numbers
        if isinstance(o, (list, tuple)):
            return [conv(v) for v in o]
        if isinstance(o, (np.floating,)):
            return float(o)
        if isinstance(o, (np.integer,)):
            return int(o)
        return o
    text = json.dumps(conv(obj), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def model_hash(models=None, modal=None, problem=None):
    """Hash identifying the model a certificate is for.

    Parameters
    ----------
    models : list of dict with "A", "B", optional
        Dense vertices (SI).
    modal : dict, optional
        Modal description (masses, links, stiffness, n).
    problem : dict, optional
        The problem description (e.g. ``Equilibrium.to_dict()``).

    Returns
    -------
    str
        Hex SHA-256.
    """
    return _hash_obj({"models": models or [], "modal": modal or {}, "problem": problem or {}})


# ------------------------------------------------------------------ checks
def _sym_check(name, X):
    X = np.asarray(X, float)
    if X.ndim != 2 or X.shape[0] != X.shape[1]:
        raise CertificateError(f"{name} has shape {X.shape}: must be square")
    if not np.all(np.isfinite(X)):
        raise CertificateError(f"{name} has non-finite entries")
    asym = np.abs(X - X.T).max(initial=0.0)
    if asym > 1e-12 * max(np.abs(X).max(initial=0.0), np.finfo(float).tiny):
        raise CertificateError(f"{name} is not symmetric (max |X - X^T| = {asym:.3e})")
    return 0.5 * (X + X.T)


#: smallest magnitude accepted in the checked matrices after normalization: far above
#: the subnormal range, where rounding is absolute and relative tolerances underflow
TINY = 2.0 ** -900


def _gamma(k):
    """Higham's gamma_k = k eps / (1 - k eps): relative rounding bound of a k-term sum."""
    return k * EPS / (1 - k * EPS)


def _pow2_normalize(X):
    """X scaled by an exact power of two to norm ~1 (definiteness is unchanged)."""
    nx = _norm(X)
    # a norm below the smallest normal number: 2 ** -log2(nx) would overflow
    if not (math.isfinite(nx) and nx >= np.finfo(float).tiny):
        raise CertificateError("P is zero, subnormal or not finite")
    return np.ldexp(X, -round(math.log2(nx)))


def _norm(X, ord=None):
    """``np.linalg.norm`` without intermediate overflow (exact power-of-two prescaling)."""
    X = np.asarray(X, float)
    s = float(np.abs(X).max(initial=0.0))
    if not (s > 0 and math.isfinite(s)):
        return s
    e = round(math.log2(s))       # ldexp: no overflow of 2 ** -e for a subnormal s
    return float(np.ldexp(np.linalg.norm(np.ldexp(X, -e), ord), e))


def _norms(X):
    """Frobenius norms of a stack of matrices (N, a, b), without intermediate overflow."""
    s = np.abs(X).max(axis=(1, 2))
    e = np.round(np.log2(np.where((s > 0) & np.isfinite(s), s, 1.0))).astype(int)
    return np.ldexp(np.linalg.norm(np.ldexp(X, -e[:, None, None]), axis=(1, 2)), e)


def _overflow_guard(name, An, Pn, sn=0.0):
    """Refuse when ``m max|A| max|P|`` (or ``m |s| max|P|``) exceeds :data:`OVERFLOW_LIMIT`."""
    m = An.shape[-1]
    top = m * (float(np.abs(An).max(initial=0.0)) + abs(sn)) * float(np.abs(Pn).max(initial=0.0))
    if not top <= OVERFLOW_LIMIT:
        raise CertificateError(f"{name}: entries too large: m (max|A| + |sigma t0|) max|P| = "
                               f"{top:.3e} > {OVERFLOW_LIMIT:g} (nondimensional, P normalized):"
                               f" the residual and its tolerances would overflow, refused")


def _finite_margins(margins):
    """Every margin, tolerance and norm must be finite (an inf tolerance passes anything)."""
    bad = sorted(k for k, v in margins.items() if is_number(v) and not math.isfinite(v))
    if bad:
        raise CertificateError(f"non-finite margins {bad}: the numbers of the certificate "
                               f"overflow the check, refused")
    return margins


def _no_tiny(name, X):
    X = np.abs(np.asarray(X, float))
    if np.any((X > 0) & (X < TINY)):
        raise CertificateError(f"{name} has entries below 2^-900 in magnitude (after "
                               f"normalization): rounding there is not relative, refused")


def check_lmi(Pn, Ans, sn, kind, Abounds=None, Aerr=None):
    """Definiteness checks on the nondimensional P and residuals; returns the margins.

    Parameters
    ----------
    Pn : ndarray (m, m)
        Symmetric Lyapunov matrix in nondimensional coordinates.
    Ans : list of ndarray (m, m)
        Nondimensional closed-loop matrices (one per vertex).
    sn : float
        Nondimensional decay rate (sigma t0).
    kind : {"exponential", "lyapunov"}
    Abounds : list of float, optional
        Per vertex, a bound on the rounding error of forming the closed loop
        ``A + B K`` (Frobenius norm, nondimensional): ``gamma_{k+1} ||D^-1 (|A| + |B| |K|)
        D t0||_F``. It enters the residual tolerance as ``2 ||P||_2`` times the bound
        (cancellation in ``A + B K`` can hide a sign).
    Aerr : list of ndarray (m, m), optional
        Per vertex, an entrywise bound on the rounding error of the nondimensional
        closed loop, ``gamma_{k+4} D^-1 (|A| + |B| |K|) D t0``: when given, an
        exponential certificate that fails the normwise test above gets the
        componentwise, diagonally scaled test of :func:`_check_lmi_scaled` (for models
        whose time scales are far apart, e.g. eigenvalues -1e15 and -1 1/s, where
        ``||A|| ||P||`` exceeds the margin by orders of magnitude). Either test passing
        proves the claim.

    Returns
    -------
    dict
        ``min_eig_P``, ``max_eig_residual``, ``tol_P``, ``tol_residual``,
        ``residual_margin`` (= -max_eig_residual - tol, > 0 for a strict certificate),
        ``cond_P``.

    Raises
    ------
    CertificateError
        If a check fails.
    """
    try:
        return _check_lmi_normwise(Pn, Ans, sn, kind, Abounds)
    except CertificateError as e:
        if kind != "exponential" or Aerr is None:
            raise
        first = e
    try:
        return _check_lmi_scaled(Pn, Ans, sn, Aerr)
    except CertificateError as e:
        raise CertificateError(f"{first}; componentwise scaled test: {e}") from None


def _check_lmi_normwise(Pn, Ans, sn, kind, Abounds):
    """The normwise test of :func:`check_lmi` (both kinds)."""
    m = Pn.shape[0]
    Pn = _pow2_normalize(Pn)       # the LMI is homogeneous in P
    _no_tiny("P", Pn)
    for k, An in enumerate(Ans):
        _overflow_guard(f"closed loop {k}", An, Pn, sn)
    evp = np.linalg.eigvalsh(Pn)
    nP = _norm(Pn)
    tol_p = 16 * m * EPS * nP
    if not evp[0] > tol_p:
        raise CertificateError(f"P is not positive definite: min eig {evp[0]:.3e} <= "
                               f"{tol_p:.3e} (16 m eps ||P||_F, nondimensional)")
    worst, tol_r, tol_l = -math.inf, 0.0, 0.0
    for k, An in enumerate(Ans):
        _no_tiny(f"closed loop {k}", An)
        R = An.T @ Pn + Pn @ An + 2 * sn * Pn
        R = 0.5 * (R + R.T)
        lam = float(np.linalg.eigvalsh(R)[-1])
        tr = 16 * m * EPS * (2 * _norm(An) + 2 * abs(sn)) * nP
        if Abounds is not None:
            tr += 2 * float(evp[-1]) * float(Abounds[k])
        tl = LYAPUNOV_RTOL * _norm(An, 2) * float(evp[-1])
        if not (math.isfinite(lam) and math.isfinite(tr) and math.isfinite(tl)):
            raise CertificateError(f"vertex {k}: the residual or its tolerance is not finite "
                                   f"(overflow), refused")
        if kind == "exponential" and not lam < -tr:
            raise CertificateError(
                f"vertex {k}: LMI residual A^T P + P A + 2 sigma P is not negative definite: "
                f"max eig {lam:.3e} >= -{tr:.3e} (rounding bound, nondimensional)")
        if kind == "lyapunov" and not lam <= tl:
            raise CertificateError(
                f"vertex {k}: Lyapunov residual A^T P + P A has max eig {lam:.3e} > "
                f"{tl:.3e} (= {LYAPUNOV_RTOL:g} ||A||_2 ||P||_2, nondimensional)")
        if lam + tr > worst + tol_r or k == 0:
            worst, tol_r, tol_l = lam, tr, tl
    return _finite_margins({"min_eig_P": float(evp[0]), "max_eig_P": float(evp[-1]),
            "cond_P": float(evp[-1] / evp[0]), "max_eig_residual": worst,
            "tol_P": tol_p, "tol_residual": tol_r if kind == "exponential" else tol_l,
            "residual_margin": (-worst - tol_r) if kind == "exponential" else (tol_l - worst),
            # V(t) <= V(0) exp(g t): the residual plus its rounding bound over min eig P
            "growth_bound_nd": (max(worst + tol_r, 0.0) / (float(evp[0]) - tol_p)
                                if kind == "lyapunov" else 0.0)})


def _check_lmi_scaled(Pn, Ans, sn, Aerr):
    """Exponential test with componentwise rounding bounds and diagonal scalings.

    ``P > 0``: with ``g = 2^round(-log2 sqrt(diag P))`` (exact), ``Ps = G P G`` has a
    unit-order diagonal and ``lambda_min(Ps) > 16 m eps ||Ps||_F`` proves ``P > 0``.
    Residual: the computed ``R`` differs from the exact one of the stored numbers by at
    most ``E = gamma_{m+3} (|A|^T |P| + |P| |A| + 2 |s| |P|) + (1 + gamma_{m+3})
    (Aerr^T |P| + |P| Aerr)`` entrywise (products and sums of the residual; the error
    ``Aerr`` of forming ``t0 D^-1 (A + B K) D``); with ``h = 2^round(-log2 sqrt(-diag
    R))``, ``lambda_max(H R H) + ||H E H||_F + 16 m eps ||H R H||_F < 0`` proves
    ``R < 0`` (a congruence keeps definiteness; Weyl's inequality for E and for the
    rounding of the eigenvalues). Returns the margins in the scaled coordinates.
    """
    m = Pn.shape[0]
    Pn = _pow2_normalize(Pn)
    dp = np.diag(Pn).copy()
    if not np.all(dp > 0):
        raise CertificateError("P has a diagonal entry <= 0: not positive definite")
    g = 2.0 ** -np.round(0.5 * np.log2(dp))
    Ps = Pn * g[:, None] * g[None, :]
    _no_tiny("P (diagonally scaled)", Ps)
    for k, An in enumerate(Ans):
        _overflow_guard(f"closed loop {k}", An, Pn, sn)
    evp = np.linalg.eigvalsh(Ps)
    nP = _norm(Ps)
    tol_p = 16 * m * EPS * nP
    if not evp[0] > tol_p:
        raise CertificateError(f"P (diagonally scaled) is not positive definite: min eig "
                               f"{evp[0]:.3e} <= {tol_p:.3e}")
    absP = np.abs(Pn)
    worst, tol_w, margin = -math.inf, 0.0, math.inf
    for k, (An, Ae) in enumerate(zip(Ans, Aerr)):
        R = An.T @ Pn + Pn @ An + 2 * sn * Pn
        R = 0.5 * (R + R.T)
        absA = np.abs(An)
        E = _gamma(m + 3) * (absA.T @ absP + absP @ absA + 2 * abs(sn) * absP)
        E = E + (1 + _gamma(m + 3)) * (Ae.T @ absP + absP @ Ae)
        dr = -np.diag(R)
        if not np.all(dr - np.diag(E) > 0):
            raise CertificateError(f"vertex {k}: the residual has a diagonal entry >= 0 "
                                   f"(within its rounding bound)")
        h = 2.0 ** -np.round(0.5 * np.log2(dr))
        hh = h[:, None] * h[None, :]
        Rs, Es = R * hh, E * hh
        lam = float(np.linalg.eigvalsh(Rs)[-1])
        tr = _norm(Es) + 16 * m * EPS * _norm(Rs)
        if not (math.isfinite(lam) and math.isfinite(tr)):
            raise CertificateError(f"vertex {k}: the scaled residual or its bound is not "
                                   f"finite (overflow), refused")
        if not lam < -tr:
            raise CertificateError(f"vertex {k}: diagonally scaled residual max eig "
                                   f"{lam:.3e} >= -{tr:.3e} (componentwise rounding bound)")
        if -lam - tr < margin:
            worst, tol_w, margin = lam, tr, -lam - tr
    return _finite_margins({"min_eig_P": float(evp[0]), "max_eig_P": float(evp[-1]),
            "cond_P": float(evp[-1] / evp[0]), "max_eig_residual": worst,
            "tol_P": tol_p, "tol_residual": tol_w, "residual_margin": margin,
            "growth_bound_nd": 0.0, "test": "componentwise, diagonally scaled"})


# ------------------------------------------------------------------ the object
@dataclass
class Certificate:
    """A re-checkable stability certificate (see the module docstring).

    Attributes
    ----------
    kind : {"exponential", "lyapunov"}
        What is certified: exponential stability at ``decay_rate``, or only marginal
        (Lyapunov) stability with a non-strict LMI (no decay rate).
    form : {"dense", "modal"}
    decay_rate : float
        sigma, 1/s (0 for ``kind="lyapunov"``).
    P : ndarray
        Dense: (m, m) in SI. Modal: (N, 4, 4) nondimensional blocks.
    K : ndarray
        Gain, u = K x (dense: (ninputs, nstates) in SI; modal: the (2, 4) per-satellite
        gain in SI, acting on ``[dx, dy, dx', dy']``).
    models : list of dict
        Dense form: vertices ``{"A": ndarray, "B": ndarray}`` (open loop, SI).
    modal : dict
        Modal form: ``masses`` (kg), ``links``, ``stiffness`` (alpha/d, N/m), ``n`` (rad/s).
    scaling : dict
        ``t0`` (s) and, dense form, ``d`` (state scaling, > 0): the checks run on
        ``xn = x / d``, ``tau = t / t0``.
    gains : dict
        Human-readable gains: ``{"type": "pd", "kp": [...] (1/s^2), "kd": [...] (1/s),
        "along_track": ...}`` or ``{"type": "matrix"}``. PD gains are checked against K.
    model_hash : str
        :func:`model_hash` of the models and problem.
    problem : dict or None
        The problem it is for (e.g. ``Equilibrium.to_dict()`` plus a name).
    solver, status, message, iterations, solve_time, success
        As in scipy's ``OptimizeResult``; status uses cvxpy's vocabulary.
    spectral_abscissa : float
        max Re eig of the closed loop(s), 1/s, for comparison with ``-decay_rate``.
    margins : dict
        Filled by :meth:`verify`.
    """

    kind: str
    form: str
    decay_rate: float
    P: np.ndarray
    K: np.ndarray
    models: list = field(default_factory=list)
    modal: dict = field(default_factory=dict)
    scaling: dict = field(default_factory=dict)
    gains: dict = field(default_factory=lambda: {"type": "matrix"})
    model_hash: str = ""
    problem: dict = None
    solver: str = None
    status: str = "optimal"
    message: str = ""
    iterations: int = None
    solve_time: float = None
    success: bool = True
    spectral_abscissa: float = None
    margins: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)

    # -------------------------------------------------------------- derived
    @property
    def nstates(self):
        """Number of states of the certified model."""
        if self.form == "modal":
            return 4 * len(self.modal["masses"])
        return self.P.shape[0]

    def closed_loops(self):
        """Dense closed-loop matrices ``A + B K`` (SI), one per vertex."""
        if self.form != "dense":
            raise CertificateError("closed_loops() is for the dense form; see dense_P()")
        K = _arr(self.K)
        return [_arr(v["A"]) + _arr(v["B"]) @ K for v in self.models]

    def dense_P(self):
        """The full Lyapunov matrix in SI, shape (4N, 4N) (assembled for the modal form).

        Modal form: ``V = sum_k xi_k^T P_k xi_k`` with ``xi`` the modal coordinates of
        the mass-weighted, nondimensional state; this returns the same V in the SI
        state of :mod:`momex_opt.linear`. Dense O(N^2) memory: for moderate N.
        """
        if self.form == "dense":
            return _arr(self.P)
        md = self.modal
        m = np.asarray(md["masses"], float)
        N, n = m.size, float(md["n"])
        S = symmetric_coupling(m, md["links"], md["stiffness"]) / n**2
        _, U = np.linalg.eigh(S)
        Pb = np.zeros((4 * N, 4 * N))
        for k in range(N):
            Pb[4 * k:4 * k + 4, 4 * k:4 * k + 4] = self.P[k]
        Tinv = np.kron(U.T, np.eye(4))
        Psat = Tinv.T @ Pb @ Tinv      # in nondimensional, mass-weighted satellite-major
        # x_sat_nd,i = [x, y, x'/n, y'/n]_i ; p = sqrt(m_i) x_sat_nd,i
        w = np.repeat(np.sqrt(m), 4) * np.tile([1.0, 1.0, 1.0 / n, 1.0 / n], N)
        Psi = Psat * w[:, None] * w[None, :]
        perm = satellite_major_permutation(N)   # x_sat = x[perm]
        out = np.empty_like(Psi)
        out[np.ix_(perm, perm)] = Psi
        return out

    # -------------------------------------------------------------- verify
    def verify(self, max_dense_states=MAX_DENSE_STATES, max_modal_sats=MAX_MODAL_SATS,
               max_vertices=MAX_VERTICES, max_vertex_entries=MAX_VERTEX_ENTRIES):
        """Re-check the certificate with numpy; return True or raise.

        Every field is checked against :mod:`.schema` first (see
        ``docs/certificate_format.md``); then the hash, the stored formation, the gains,
        the Lyapunov inequality and the recorded spectral abscissa. On success the
        margins of the checks are stored in :attr:`margins` (the only field verify writes).

        Parameters
        ----------
        max_dense_states, max_modal_sats, max_vertices, max_vertex_entries : int
            Size limits (dense states, modal satellites, dense vertices, entries of
            all dense vertices' A and B) above which the file is refused before
            anything large is built. The modal check is O(N) in memory
            (time O(L^2) per chain of L satellites); a connected component of its link
            graph that is not a chain is checked densely, up to ``max_dense_states``
            satellites.

        Returns
        -------
        True

        Raises
        ------
        CertificateError
            If the status is not ``"optimal"``, the model hash does not match the stored
            model, PD gains disagree with K, P is not positive definite, or the LMI
            residual fails its (problem-scaled) tolerance; see the module docstring.
        """
        # nesting first: copying a field nested ~1000 deep would exhaust the recursion
        for f in fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, np.ndarray):
                check_depth(v, f.name)
        # a shallow view of the fields (asdict would deep-copy every array and list)
        data = _jsonable({f.name: getattr(self, f.name) for f in fields(self)}, strict=False)
        data["format"] = FORMAT
        c = parse_claim(data, max_dense_states, max_modal_sats, max_vertices,
                        max_vertex_entries)
        _check_header(c)
        h = model_hash(data["models"] if c.form == "dense" else None,
                       data["modal"] if c.form == "modal" else None, data["problem"])
        if h != c.model_hash:
            raise CertificateError("model hash mismatch: the stored model or problem is not the "
                                   "one this certificate was issued for")
        models, modal = _model_of_record(c)
        _check_gains(c)
        try:
            # overflow gives inf/nan, which the checks refuse by name (_finite_margins,
            # _overflow_guard); no warning is needed on the way
            with np.errstate(over="ignore", invalid="ignore"):
                if c.form == "dense":
                    margins, alpha, rho = _verify_dense(c, models)
                else:
                    margins, alpha, rho = _verify_modal(c, modal, max_dense_states)
        except CertificateError:
            raise
        except (ArithmeticError, ValueError, np.linalg.LinAlgError) as e:
            raise CertificateError(f"the numbers of the certificate defeat the check "
                                   f"({type(e).__name__}: {e})") from None
        margins["growth_bound"] = margins.pop("growth_bound_nd") / c.t0
        _check_spectrum(c, margins, alpha, rho)
        self.margins = margins
        return True

    # -------------------------------------------------------------- io
    def to_dict(self):
        """JSON-ready dict (arrays as nested lists).

        Raises
        ------
        CertificateError
            A field nested deeper than :data:`.schema.MAX_NESTING`.
        """
        for f in fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, np.ndarray):
                check_depth(v, f.name)
        out = asdict(self)
        out["format"] = FORMAT
        return _jsonable(out)

    @classmethod
    def from_dict(cls, data, max_dense_states=MAX_DENSE_STATES, max_modal_sats=MAX_MODAL_SATS,
                  max_vertices=MAX_VERTICES, max_vertex_entries=MAX_VERTEX_ENTRIES):
        """Rebuild from :meth:`to_dict` output; the schema is checked, the claim is not
        (call :meth:`verify`). ``margins`` are not read: verify() recomputes them.

        Raises
        ------
        CertificateError
            A field that breaks the schema (:mod:`.schema`), named.
        """
        if not isinstance(data, dict):
            raise CertificateError("not a certificate (a JSON object expected)")
        parse_claim(data, max_dense_states, max_modal_sats, max_vertices, max_vertex_entries)
        data = {k: v for k, v in data.items() if k != "format"}
        data["P"] = np.asarray(data["P"], float)
        data["K"] = np.asarray(data["K"], float)
        data["models"] = [{"A": np.asarray(v["A"], float), "B": np.asarray(v["B"], float)}
                          for v in data["models"] or []]
        data["margins"] = {}
        return cls(**data)

    def save(self, path, overwrite=False):
        """Write the certificate as JSON to a new file ``path`` (``overwrite=True``:
        replace an existing file atomically, :func:`momex_opt.results.write_atomic`).

        Raises
        ------
        FileExistsError
            If ``path`` exists and ``overwrite`` is False.
        """
        return write_atomic(Path(path), json.dumps(self.to_dict(), indent=1) + "\n",
                            overwrite=overwrite)

    @classmethod
    def load(cls, path, max_bytes=MAX_FILE_BYTES, **limits):
        """Read a certificate written by :meth:`save` (call :meth:`verify` to check it).

        Raises
        ------
        OSError
            The path cannot be read (missing, no permission, a directory:
            ``IsADirectoryError``, or a read error such as ``/proc/self/mem``'s EIO).
        CertificateError
            The path is not a regular file (a device such as ``/dev/zero``, a FIFO, a
            socket: refused before any byte is read, and a FIFO's open does not block),
            the file is larger than ``max_bytes``, not UTF-8 JSON, or breaks the schema.
        """
        path = Path(path)
        # O_NONBLOCK: opening a FIFO without a writer would otherwise block for ever
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        try:
            st = os.fstat(fd)
            if stat.S_ISDIR(st.st_mode):
                raise IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR), str(path))
            if not stat.S_ISREG(st.st_mode):
                raise CertificateError(f"{path}: not a regular file (a device, pipe or "
                                       f"socket): refused before reading")
            if st.st_size > max_bytes:
                raise CertificateError(f"{path}: {st.st_size} bytes, above the limit of "
                                       f"{max_bytes} (raise max_bytes to read it)")
        except BaseException:
            os.close(fd)
            raise
        with open(fd, "rb", closefd=True) as fh:
            raw = fh.read(max_bytes + 1)   # files that misreport their size (/proc)
        if len(raw) > max_bytes:
            raise CertificateError(f"{path}: more than {max_bytes} bytes, above the limit "
                                   f"(raise max_bytes to read it)")
        return cls.from_dict(loads(raw, str(path)), **limits)

    def __str__(self):
        """The :meth:`summary` text."""
        return self.summary()

    def __repr__(self):
        return (f"<Certificate {self.kind} {self.form} nstates={self.nstates} "
                f"decay_rate={self.decay_rate:.6g} 1/s status={self.status}>")

    def summary(self):
        """Short text: kind, rate, abscissa, status, margins; solver and time are
        informational (not part of the checked claim)."""
        n = (self.problem or {}).get("mean_motion_rad_s") if isinstance(self.problem, dict) \
            else None
        rate = f"decay rate {self.decay_rate:.6g} 1/s" + (
            f" = {self.decay_rate / n:.6g} n" if is_number(n) and n > 0 else "")
        mg = self.margins or {}
        if self.kind == "lyapunov":
            g = mg.get("growth_bound")
            rate = ("no decay rate; V(t) <= V(0) exp(g t), g below" if g is None or g > 0
                    else "Lyapunov (marginal) stability: V' <= 0, no decay rate")
        sa = self.spectral_abscissa
        out = [f"{self.kind} certificate ({self.form}, {self.nstates} states): {rate}",
               f"spectral abscissa {sa:.6g} 1/s" if is_number(sa)
               else "spectral abscissa: not recorded",
               f"status {self.status}; solver {self.solver}"
               + (f", {self.solve_time:.3g} s" if is_number(self.solve_time) else "")
               + " (informational)"]
        if {"min_eig_P", "max_eig_residual", "tol_residual", "cond_P"} <= set(mg):
            out.append(f"min eig P {mg['min_eig_P']:.3e}, max eig residual "
                       f"{mg['max_eig_residual']:.3e} (tol {mg['tol_residual']:.1e}), "
                       f"cond P {mg['cond_P']:.3g}")
            if self.kind == "lyapunov" and "growth_bound" in mg:
                out.append(f"growth bound g = {mg['growth_bound']:.3e} 1/s (V(t) <= V(0) "
                           f"e^(g t), residual plus its rounding bound): bounded motion only "
                           f"over times t << 1/g")
        return "\n".join(out)


def _check_header(c):
    """Status, kind and rate: what kind of claim this is."""
    if not c.success or c.status != "optimal":
        raise CertificateError(f"status = {c.status!r} (success={c.success}): only an "
                               f"'optimal' solve can be a certificate")
    sigma = c.decay_rate
    if c.kind == "exponential" and not sigma > 0:
        raise CertificateError("kind 'exponential' needs decay_rate > 0; "
                               "a zero rate is a 'lyapunov' certificate")
    if c.kind == "lyapunov" and sigma != 0:
        raise CertificateError("kind 'lyapunov' certifies no decay rate: decay_rate must be 0")


def _close_per_entry(a, b, rtol):
    """|a - b| <= rtol |b| entrywise (zeros of b exactly); the index of the worst entry."""
    bad = np.abs(a - b) > rtol * np.abs(b)
    return (True, None) if not bad.any() else (False, np.unravel_index(np.argmax(
        np.where(bad, np.abs(a - b) / np.maximum(np.abs(b), np.finfo(float).tiny), 0)),
        a.shape))


def _model_of_record(c):
    """The model the checks run on: rebuilt from the stored formation when there is one.

    The stored matrices (dense) or modal data must agree with the formation's entry by
    entry (relative to each entry, :data:`MODEL_RTOL`; zeros exactly, masses and links
    exactly); the checks then run on the rebuilt model, so the claim is about the
    formation itself. Certificates for users' own matrices (``problem`` null) are about
    the stored matrices alone.
    """
    if not c.formations:
        return c.models, c.modal
    if c.form == "modal":
        eq = c.formations[0]
        want = {k: np.asarray(v, float) for k, v in modal_description(eq).items()}
        want["links"] = want["links"].reshape(-1, 2)     # (0, 2) for a lone satellite
        got = c.modal
        same = (got["masses"].shape == want["masses"].shape
                and np.array_equal(got["masses"], want["masses"])
                and got["links"].shape == want["links"].shape
                and np.array_equal(got["links"], want["links"])
                and _close_per_entry(got["stiffness"], want["stiffness"], MODEL_RTOL)[0]
                and abs(got["n"] - float(want["n"])) <= MODEL_RTOL * float(want["n"]))
        if not same:
            raise CertificateError("the modal data (masses, links, stiffness alpha/d per link, "
                                   "n) are not those of the stored formation (problem)")
        return c.models, {"masses": want["masses"], "links": want["links"].astype(int),
                          "stiffness": want["stiffness"], "n": float(want["n"]),
                          "eigenvalues": got["eigenvalues"]}
    out = []
    for k, ((A, B), eq) in enumerate(zip(c.models, c.formations)):
        Ar, Br = inplane_matrices(eq, 0.0, 0.0)
        for name, X, Xr in (("A", A, Ar), ("B", B, Br)):
            ok, where = _close_per_entry(X, Xr, MODEL_RTOL)
            if not ok:
                raise CertificateError(
                    f"vertex {k}: the stored {name} is not the in-plane model of the stored "
                    f"formation (problem): entry {tuple(int(i) for i in where)} is "
                    f"{X[where]!r}, the formation gives {Xr[where]!r} (rule: relative "
                    f"difference <= {MODEL_RTOL:g} per entry)")
        out.append((Ar, Br))
    return tuple(out), c.modal


def _check_gains(c):
    """PD gains must rebuild K exactly; a decentralized K is zero off the satellite blocks."""
    g, K = c.gains, c.K
    if g["type"] == "matrix":
        if g.get("structure") == "decentralized":
            N = K.shape[0] // 2
            perm = satellite_major_permutation(N)
            off = K[:, perm] * (1 - np.kron(np.eye(N), np.ones((2, 4))))
            if np.any(off != 0):
                raise CertificateError("gains.structure = 'decentralized': K couples "
                                       "satellites (non-zero entries off the 2 x 4 blocks)")
        return
    if c.form == "dense":
        try:
            Kpd = pd_gain_matrix(g["kp"], g["kd"], g["chains"], g["masses"], g["along_track"])
        except InputError as e:
            raise CertificateError(f"gains: the PD gains cannot be rebuilt: {e}") from None
    else:
        kp, kd = g["kp"], g["kd"]
        if kp.size != c.P.shape[0]:
            raise CertificateError(f"gains.kp has {kp.size} values: one per satellite "
                                   f"({c.P.shape[0]})")
        if np.ptp(kp) != 0 or np.ptp(kd) != 0:
            raise CertificateError("modal certificate with non-uniform PD gains")
        Kpd = pd_block_gain(kp[0], kd[0])
    if Kpd.shape != K.shape or not np.array_equal(Kpd, K):
        raise CertificateError("the PD gains (kp, kd) do not match the gain matrix K")


def _verify_dense(c, models):
    """Dense LMI check on the nondimensional closed loops; (margins, alpha, rho) in 1/s."""
    P = _sym_check("P", c.P)
    K, d, t0 = c.K, c.d, c.t0
    Pn = P * d[:, None] * d[None, :]
    D = d[None, :] / d[:, None]
    Ans = []
    for k, (A, B) in enumerate(models):
        An = ((A + B @ K) * D) * t0
        if not np.all(np.isfinite(An)):
            raise CertificateError(f"vertex {k}: the scaled closed loop t0 D^-1 (A + B K) D "
                                   f"overflows")
        Ans.append(An)
    Aabs = [(np.abs(A) + np.abs(B) @ np.abs(K)) * D * t0 for A, B in models]
    if not all(np.all(np.isfinite(Ab)) for Ab in Aabs):
        raise CertificateError("the scaled closed loop's rounding bound t0 D^-1 (|A| + |B| "
                               "|K|) D overflows, refused")
    Abounds = [_gamma(K.shape[0] + 1) * _norm(Ab) for Ab in Aabs]
    # entrywise: A + B K (k + 1 terms), then the products by d_j / d_i and by t0
    Aerr = [_gamma(K.shape[0] + 4) * Ab for Ab in Aabs]
    margins = check_lmi(Pn, Ans, c.decay_rate * t0, c.kind, Abounds, Aerr)
    if c.kind == "lyapunov":
        eig = []
        for k, An in enumerate(Ans):
            w, V = np.linalg.eig(An)
            _semisimple_on_axis(w[None], V[None], f"vertex {k}")
            eig.append(w)
        eig = np.concatenate(eig)
    else:
        eig = np.concatenate([np.linalg.eigvals(An) for An in Ans])
    return margins, float(eig.real.max()) / t0, float(np.abs(eig).max()) / t0


def _semisimple_on_axis(w, V, name):
    """Lyapunov: refuse a repeated eigenvalue on the imaginary axis that is defective.

    ``w`` (N, m) eigenvalues and ``V`` (N, m, m) unit eigenvectors (columns) of N
    matrices. Eigenvalues with ``Re >= -AXIS_RTOL rho`` that lie within ``AXIS_RTOL
    rho`` of each other (rho: the spectral radius of that matrix) must have eigenvectors
    that are not parallel (``1 - |v_i^H v_j| >= DEFECT_TOL``): a Jordan block there
    (e.g. a double integrator, or the relative along-track law's drift) makes
    trajectories grow like t^k, which no Lyapunov (marginal stability) claim allows.
    """
    if not (np.all(np.isfinite(w)) and np.all(np.isfinite(V))):
        raise CertificateError(f"{name}: the closed loop's eigenvectors are not finite, "
                               f"refused")
    rho = np.abs(w).max(axis=1)
    tol = AXIS_RTOL * np.where(rho > 0, rho, 1.0)
    if w.shape[1] <= 16:    # many small blocks (modal): only those with a close pair
        on = w.real >= -tol[:, None]
        close = np.abs(w[:, :, None] - w[:, None, :]) <= tol[:, None, None]
        close &= on[:, :, None] & on[:, None, :] & ~np.eye(w.shape[1], dtype=bool)[None]
        todo = np.nonzero(close.any(axis=(1, 2)))[0]
    else:
        todo = range(w.shape[0])
    for b in todo:
        on = np.nonzero(w[b].real >= -tol[b])[0]
        if on.size < 2:
            continue
        ws = w[b, on]
        close = np.abs(ws[:, None] - ws[None, :]) <= tol[b]
        np.fill_diagonal(close, False)
        if not close.any():
            continue
        Vn = V[b][:, on]
        Vn = Vn / np.linalg.norm(Vn, axis=0)
        G = np.abs(Vn.conj().T @ Vn)
        bad = close & (1 - G < DEFECT_TOL)
        if bad.any():
            i, j = np.argwhere(bad)[0]
            where = f"{name} {b}" if w.shape[0] > 1 else name
            raise CertificateError(
                f"{where}: Lyapunov certificate, but the closed loop has a defective "
                f"(Jordan) eigenvalue {complex(ws[i]):.3e} on the imaginary axis (repeated, "
                f"parallel eigenvectors): trajectories drift secularly, not bounded "
                f"(refused)")


def _check_spectrum(c, margins, alpha, rho):
    """The recorded spectral abscissa, the rate and the growth bound against eigenvalues.

    ``alpha`` and ``rho`` are the recomputed spectral abscissa and spectral radius of
    the checked closed loop(s), 1/s; both, and every margin, must be finite.
    """
    if not (math.isfinite(alpha) and math.isfinite(rho)):
        raise CertificateError(f"the closed loop's eigenvalues overflow (spectral abscissa "
                               f"{alpha!r}, spectral radius {rho!r} 1/s), refused")
    _finite_margins(margins)
    tol = SPECTRUM_RTOL * rho
    if c.spectral_abscissa is not None and abs(c.spectral_abscissa - alpha) > tol:
        raise CertificateError(f"spectral_abscissa = {c.spectral_abscissa!r} 1/s: the closed "
                               f"loop's is {alpha!r} 1/s (rule: within {SPECTRUM_RTOL:g} x "
                               f"spectral radius {rho:.3e} 1/s)")
    if c.kind == "exponential" and alpha > -c.decay_rate + tol:
        raise CertificateError(f"decay_rate = {c.decay_rate!r} 1/s exceeds -spectral abscissa "
                               f"{-alpha!r} 1/s: no certificate can hold")
    if c.kind == "lyapunov" and alpha > tol:
        raise CertificateError(f"Lyapunov certificate, but the closed loop has an eigenvalue "
                               f"with real part {alpha!r} 1/s > {SPECTRUM_RTOL:g} x spectral "
                               f"radius {rho:.3e} 1/s: it is not marginally stable")
    g = margins["growth_bound"]
    if c.kind == "lyapunov" and g > GROWTH_RTOL * rho:
        raise CertificateError(f"Lyapunov certificate with growth bound g = {g:.3e} 1/s: "
                               f"above {GROWTH_RTOL:g} x spectral radius {rho:.3e} 1/s, so "
                               f"it does not show marginal stability (refused)")


def _verify_modal(c, modal, max_dense_component=MAX_DENSE_STATES):
    """Check a modal certificate, including the error of the coupling eigenvalues.

    The full closed loop in mass-weighted, nondimensional coordinates is
    ``I (x) Acl0 + S (x) E4`` (``S`` the nondimensional symmetric coupling, ``E4`` the
    4 x 4 matrix putting position into acceleration). S is real symmetric, so an
    exactly orthogonal ``Q`` with ``S Q = Q diag(mu)``, ``mu`` ascending, exists, and
    ``T = Q (x) I4`` makes the closed loop exactly ``blkdiag(Acl0 + mu_k E4)``. The
    certificate's Lyapunov function is ``V = sum_k xi_k^T P_k xi_k``,
    ``xi = T^T p`` (for a repeated eigenvalue, any orthonormal basis of its
    eigenspace will do: the blocks of equal mu are then the same matrix), so V is
    positive definite iff every ``P_k`` is, and ``V' <= -2 sigma V`` iff every block
    residual ``R_k(mu_k) = A^T P_k + P_k A + 2 s P_k``, ``A = Acl0 + mu_k E4``, is
    negative semidefinite (negative definite is checked).

    The exact ``mu_k`` are not computed; :func:`.spectrum.enclosed_eigenvalues` gives
    ``lam_k`` and a rigorous ``delta`` with ``|mu_k - lam_k| <= delta`` (Sturm counts
    per chain, O(N) memory; dense only for a connected component that is not a chain,
    at most ``max_dense_component`` satellites). ``lam_k`` are the file's
    ``modal.eigenvalues`` when it has them (the eigenvalues its blocks were built for:
    then only Sturm counts are needed, no LAPACK eigenvalues), else LAPACK's; a file
    whose eigenvalues the counts do not bear out is refused. ``R_k`` is affine in the eigenvalue:
    ``R_k(mu) = R_k(lam_k) + (mu - lam_k) (E4^T P_k + P_k E4)``, so by Weyl's inequality
    ``lambda_max R_k(mu_k) <= lambda_max R_k(lam_k) + 2 delta ||P_k E4||_2``.

    Each block is checked after an exact congruence by ``D_k = diag(a_k, a_k, 1, 1)``
    (``a_k`` a power of two balancing the position and rate parts of ``P_k``, so that
    a stiff block, ``kp ~ 1e8 n^2`` at N = 10,000, keeps its margin above rounding) and
    its own power-of-two normalization (each block's inequality is homogeneous in
    ``P_k``): ``P~ = D P D``, ``A~ = D^-1 A D``, ``R~ = D R D``, ``D^-1 E4 D = a E4``.
    Exponential: ``lambda_min(P~_k) > 64 eps ||P~_k||_F`` and
    ``lambda_max(R~_k) + tol_k + 2 delta a_k ||P~_k E4||_F < 0`` with ``tol_k`` the
    rounding bound of forming ``R~_k``, its eigenvalues and ``A_k`` itself (see
    :func:`_block_check`). Lyapunov: ``lambda_max(R~_k) + 2 delta a_k ||P~_k E4||_F <=
    LYAPUNOV_RTOL max_k ||A~_k|| max_k ||P~_k||``, and the growth bound is
    ``max_k max(lambda_max(R~_k) + tol_k + slack_k, 0) / lambda_min(P~_k)``.
    Memory O(N); time O(N) plus O(L^2) per chain of L satellites (the Sturm counts
    and LAPACK's eigenvalues).
    """
    m, n, links, w = modal["masses"], modal["n"], modal["links"], modal["stiffness"]
    if not np.isfinite(float(np.max(w, initial=0.0)) / float(m.min()) / n**2):
        raise CertificateError("modal: the coupling S / n^2 overflows (masses, stiffness, n)")
    lam, delta = enclosed_eigenvalues(m, links, w, n, max_dense_component,
                                      candidates=modal.get("eigenvalues"))
    if not (np.all(np.isfinite(lam)) and math.isfinite(delta)):
        raise CertificateError("modal: the coupling S / n^2 overflows (masses, stiffness, n)")
    Ak, K1n = closed_loop_blocks(c.K, n, lam)
    blocks = _block_check(_modal_P(c.P), Ak, c.decay_rate * c.t0, K1n, lam, delta)
    margins = {**_modal_margins(c.kind, blocks), "eig_error_bound": float(delta)}
    if c.kind == "lyapunov":
        eig, V = np.linalg.eig(Ak)
        _semisimple_on_axis(eig, V, "modal block")
    else:
        eig = np.linalg.eigvals(Ak)
    return margins, float(eig.real.max()) * n, float(np.abs(eig).max()) * n


def _modal_P(P):
    """The N blocks P_k, each symmetric (refused otherwise)."""
    asym = np.abs(P - np.transpose(P, (0, 2, 1))).max(axis=(1, 2))
    bad = np.nonzero(asym > 1e-12 * np.maximum(np.abs(P).max(axis=(1, 2)),
                                               np.finfo(float).tiny))[0]
    if bad.size:
        raise CertificateError(f"modal block {bad[0]}: P_k is not symmetric")
    return 0.5 * (P + np.transpose(P, (0, 2, 1)))


def block_balance(P):
    """Powers of two ``a_k`` with ``D_k = diag(a_k, a_k, 1, 1)`` balancing ``D P_k D``.

    ``a_k^2 (P_xx + P_yy) ~ P_x'x' + P_y'y'`` (1 where a diagonal is not positive:
    such a block is refused by the definiteness check anyway).
    """
    px = P[:, 0, 0] + P[:, 1, 1]
    pv = P[:, 2, 2] + P[:, 3, 3]
    ok = (px > 0) & (pv > 0) & np.isfinite(px) & np.isfinite(pv)
    ratio = np.where(ok, pv, 1.0) / np.where(ok, px, 1.0)
    return 2.0 ** np.clip(np.round(0.5 * np.log2(ratio)), -400, 400)


def balanced_blocks(P, Ak, a):
    """``(D P D, D^-1 A D)`` for ``D_k = diag(a_k, a_k, 1, 1)`` (exact for powers of 2)."""
    Pt, At = P.copy(), Ak.copy()
    a2 = a[:, None, None]
    Pt[:, :2, :2] *= a2 * a2
    Pt[:, :2, 2:] *= a2
    Pt[:, 2:, :2] *= a2
    At[:, :2, 2:] /= a2
    At[:, 2:, :2] *= a2
    return Pt, At


def _block_check(P, Ak, sn, K1n, lam, delta):
    """P_k > 0 and each block residual's largest eigenvalue with its bounds.

    Returns per block (arrays of length N): ``evp`` (eigenvalues of the balanced,
    normalized P~_k), ``evr`` (largest eigenvalue of R~_k), ``tol_k`` (rounding),
    ``slack`` (coupling-eigenvalue error, ``2 delta a_k ||P~_k E4||_F``), ``nA``, ``nP``.
    """
    a = block_balance(P)
    Pt, At = balanced_blocks(P, Ak, a)
    nP0 = _norms(Pt)
    if not np.all(np.isfinite(nP0) & (nP0 > 0)) or not np.all(np.isfinite(At)):
        raise CertificateError("modal: a block P_k is zero, or P_k or A_k overflows after "
                               "balancing")
    Pt = Pt * (2.0 ** -np.round(np.log2(nP0)))[:, None, None]   # exact, per block
    _no_tiny("modal P (balanced, per block)", Pt)
    _no_tiny("modal closed-loop blocks (balanced)", At)
    top = 4 * (np.abs(At).max(axis=(1, 2)) + abs(sn)) * np.abs(Pt).max(axis=(1, 2))
    big = np.nonzero(~(top <= OVERFLOW_LIMIT))[0]
    if big.size:
        k = int(big[0])
        raise CertificateError(f"modal block {k}: entries too large: m (max|A| + |sigma t0|) "
                               f"max|P| = {top[k]:.3e} > {OVERFLOW_LIMIT:g} (balanced, "
                               f"normalized): the residual and its tolerances would "
                               f"overflow, refused")
    evp = np.linalg.eigvalsh(Pt)                                     # (N, 4)
    nP = _norms(Pt)
    badp = np.nonzero(~(evp[:, 0] > 16 * 4 * EPS * nP))[0]
    if badp.size:
        k = int(badp[0])
        raise CertificateError(f"modal block {k}: P_k not positive definite "
                               f"(min eig {evp[k, 0]:.3e}, balanced and normalized)")
    R = np.transpose(At, (0, 2, 1)) @ Pt + Pt @ At + 2 * sn * Pt
    evr = np.linalg.eigvalsh(0.5 * (R + np.transpose(R, (0, 2, 1))))[:, -1]
    nA = _norms(At)
    tol_k = 16 * 4 * EPS * (2 * nA + 2 * abs(sn)) * nP
    # rounding of forming A_k itself (cancellation in 3 + lam_k - kp can hide a sign),
    # entrywise |dA| <= gamma_8 (|Acl0| + |lam_k| E4), balanced like A_k
    Aabs = np.abs(modal_block(0.0, 1.0)) + np.abs(BLOCK_B) @ np.abs(K1n)
    Aabs = Aabs[None] + np.abs(lam)[:, None, None] * E4[None]
    nAabs = _norms(balanced_blocks(np.zeros_like(Aabs), Aabs, a)[1])
    tol_k = tol_k + 2 * evp[:, -1] * _gamma(8) * nAabs
    slack = 2 * delta * a * _norms(Pt[:, :, 2:4]) * (1 + 1e-12)
    if not (np.all(np.isfinite(evr)) and np.all(np.isfinite(tol_k))
            and np.all(np.isfinite(slack))):
        raise CertificateError("modal: a block residual, its rounding bound or the coupling-"
                               "eigenvalue bound is not finite (overflow), refused")
    return {"evp": evp, "evr": evr, "tol_k": tol_k, "slack": slack, "nP": nP, "nA": nA}


def _modal_margins(kind, b):
    """Apply the exponential or Lyapunov test to the block residuals; return the margins.

    ``slack`` per block is the coupling-eigenvalue term of Weyl's bound.
    """
    evp, evr, tol_k, slack = b["evp"], b["evr"], b["tol_k"], b["slack"]
    worst = float(evr.max(initial=-math.inf))
    minP, maxP = float(evp[:, 0].min()), float(evp[:, -1].max())
    top_k = evr + tol_k + slack
    k = int(np.argmax(top_k))
    tol_l = LYAPUNOV_RTOL * float(b["nA"].max(initial=0.0)) * maxP
    if kind == "exponential" and not top_k[k] < 0:
        raise CertificateError(f"modal: LMI residual not negative definite: block {k} max eig "
                               f"{evr[k]:.3e} + rounding {tol_k[k]:.1e} + coupling-eigenvalue "
                               f"bound {slack[k]:.1e} >= 0 (balanced, normalized)")
    j = int(np.argmax(evr + slack))
    if kind == "lyapunov" and not evr[j] + slack[j] <= tol_l:
        raise CertificateError(f"modal: Lyapunov residual of block {j}: max eig {evr[j]:.3e} "
                               f"(+ {slack[j]:.1e} coupling-eigenvalue bound) > {tol_l:.3e}")
    expo = kind == "exponential"
    return _finite_margins({"min_eig_P": minP, "max_eig_P": maxP,
            "cond_P": float((evp[:, -1] / evp[:, 0]).max()),
            "max_eig_residual": worst, "tol_P": float(16 * 4 * EPS * b["nP"].max(initial=0.0)),
            "tol_residual": float(tol_k[k] + slack[k]) if expo else tol_l,
            "residual_margin": float(-top_k[k]) if expo else float(tol_l - evr[j] - slack[j]),
            "growth_bound_nd": 0.0 if expo else float(
                (np.maximum(top_k, 0.0) / evp[:, 0]).max())})


def _jsonable(o, strict=True):
    """Arrays and numpy scalars as JSON values; ``strict`` refuses non-finite floats (on
    save) where verify() lets the schema name the field instead."""
    if isinstance(o, np.ndarray):
        if o.dtype.kind in "iub" or (o.dtype.kind == "f" and not (
                strict and not np.all(np.isfinite(o)))):
            return o.tolist()        # fast path: plain Python numbers, nothing to check
        return _jsonable(o.tolist(), strict)
    if isinstance(o, dict):
        return {str(k): _jsonable(v, strict) for k, v in o.items()}
    if type(o) is list and all(type(v) is int or (type(v) is float and (
            not strict or math.isfinite(v))) for v in o):
        return list(o)               # fast path: a flat list of plain numbers
    if isinstance(o, (list, tuple)):
        return [_jsonable(v, strict) for v in o]
    if isinstance(o, np.floating):
        o = float(o)
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.bool_):
        return bool(o)
    if strict and isinstance(o, float) and not math.isfinite(o):
        raise CertificateError(f"non-finite number {o} in a certificate")
    if o is not None and not isinstance(o, (str, int, float, bool)):
        raise CertificateError(f"a {type(o).__name__} in a certificate field: JSON holds "
                               f"numbers, strings, booleans, null, lists and objects only")
    return o


def verify_file(path, max_bytes=MAX_FILE_BYTES, max_dense_states=MAX_DENSE_STATES,
                max_modal_sats=MAX_MODAL_SATS, max_vertices=MAX_VERTICES,
                max_vertex_entries=MAX_VERTEX_ENTRIES):
    """Load a certificate file and verify it; returns the :class:`Certificate`.

    The library entry point of ``momex verify``.

    Raises
    ------
    OSError
        The path cannot be read (missing, a directory, no permission).
    CertificateError
        Anything else: a file that is not a certificate, breaks the schema, or fails a
        check. No other exception escapes.
    """
    limits = {"max_dense_states": max_dense_states, "max_modal_sats": max_modal_sats,
              "max_vertices": max_vertices, "max_vertex_entries": max_vertex_entries}
    cert = Certificate.load(path, max_bytes, **limits)
    cert.verify(**limits)
    return cert


__all__ = ["Certificate", "model_hash", "pd_gain_matrix", "verify_file"]
