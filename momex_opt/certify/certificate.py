"""The certificate object and its solver-free re-check (numpy only, no cvxpy).

A :class:`Certificate` states: "for the linear model(s) ``x' = (A + B K) x`` the
quadratic function ``V(x) = x^T P x`` is positive definite and decreases as
``V' <= -2 sigma V``" (``kind="exponential"``, so ``|x(t)| <= c e^{-sigma t} |x(0)|``),
or, with ``kind="lyapunov"``, only ``V' <= 0`` within a stated tolerance: a numerical
non-strict certificate cannot exclude an eigenvalue a rounding error to the right of
the imaginary axis, so what it states is ``V(t) <= V(0) exp(g t)`` with the reported
``growth_bound`` g (1/s, typically 1e-14 1/s: bounded over any mission, no decay rate).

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
    recomputes the eigen-decomposition and bounds its error (see :func:`_verify_modal`).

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

from dataclasses import dataclass, field, asdict
import hashlib
import json
import math
from pathlib import Path

import numpy as np
import scipy.sparse

from ..exceptions import CertificateError, InputError, MomexError
from ..formation import Equilibrium
from ..linear import inplane_matrices
from ..orbit import Orbit
from ..results import write_atomic
from .models import (BLOCK_B, E4, closed_loop_blocks, modal_block, modal_description,
                     pd_block_gain, pd_gain_matrix, satellite_major_permutation,
                     symmetric_coupling)

FORMAT = "momex_opt.certificate/1"
EPS = np.finfo(float).eps
LYAPUNOV_RTOL = 1e-7
KINDS = ("exponential", "lyapunov")
FORMS = ("dense", "modal")
#: cvxpy's status vocabulary (cvxpy.settings), plus the statuses of momex_opt's own checks.
STATUSES = ("optimal", "optimal_inaccurate", "infeasible", "infeasible_inaccurate",
            "unbounded", "unbounded_inaccurate", "solver_error", "user_limit",
            "not_certifiable", "verify_failed")


def _arr(x):
    return None if x is None else np.asarray(x, dtype=float)


def _hash_obj(obj):
    """SHA-256 of a canonical JSON text of obj (arrays as nested lists, floats by repr)."""
    def conv(o):
        if isinstance(o, np.ndarray):
            return conv(o.tolist())
        if isinstance(o, dict):
            return {str(k): conv(v) for k, v in sorted(o.items())}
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
    nx = float(np.linalg.norm(X))
    if not (math.isfinite(nx) and nx > 0):
        raise CertificateError("P is zero, subnormal or not finite")
    return X * 2.0 ** -round(math.log2(nx))


def _no_tiny(name, X):
    X = np.abs(np.asarray(X, float))
    if np.any((X > 0) & (X < TINY)):
        raise CertificateError(f"{name} has entries below 2^-900 in magnitude (after "
                               f"normalization): rounding there is not relative, refused")


def check_lmi(Pn, Ans, sn, kind, Abounds=None):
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
    m = Pn.shape[0]
    Pn = _pow2_normalize(Pn)       # the LMI is homogeneous in P
    _no_tiny("P", Pn)
    evp = np.linalg.eigvalsh(Pn)
    nP = float(np.linalg.norm(Pn))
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
        tr = 16 * m * EPS * (2 * float(np.linalg.norm(An)) + 2 * abs(sn)) * nP
        if Abounds is not None:
            tr += 2 * float(evp[-1]) * float(Abounds[k])
        tl = LYAPUNOV_RTOL * float(np.linalg.norm(An, 2)) * float(evp[-1])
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
    return {"min_eig_P": float(evp[0]), "max_eig_P": float(evp[-1]),
            "cond_P": float(evp[-1] / evp[0]), "max_eig_residual": worst,
            "tol_P": tol_p, "tol_residual": tol_r if kind == "exponential" else tol_l,
            "residual_margin": (-worst - tol_r) if kind == "exponential" else (tol_l - worst),
            # V(t) <= V(0) exp(g t): the residual plus its rounding bound over min eig P
            "growth_bound_nd": (max(worst + tol_r, 0.0) / (float(evp[0]) - tol_p)
                                if kind == "lyapunov" else 0.0)}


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
    gains: dict = field(default_factory=dict)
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
        T = np.kron(U, np.eye(4))      # xi (mode-major) -> p (satellite-major)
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
    def verify(self):
        """Re-check the certificate with numpy; return True or raise.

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
        if self.kind not in KINDS:
            raise CertificateError(f"kind = {self.kind!r}: must be one of {KINDS}")
        if self.form not in FORMS:
            raise CertificateError(f"form = {self.form!r}: must be one of {FORMS}")
        if not self.success or self.status != "optimal":
            raise CertificateError(f"status = {self.status!r} (success={self.success}): only an "
                                   f"'optimal' solve can be a certificate; {self.message}")
        sigma = float(self.decay_rate)
        if not math.isfinite(sigma) or sigma < 0:
            raise CertificateError(f"decay_rate = {sigma}: must be finite and >= 0")
        if self.kind == "exponential" and not sigma > 0:
            raise CertificateError("kind 'exponential' needs decay_rate > 0; "
                                   "a zero rate is a 'lyapunov' certificate")
        if self.kind == "lyapunov" and sigma != 0:
            raise CertificateError("kind 'lyapunov' certifies no decay rate: decay_rate must be 0")
        h = model_hash(self.models if self.form == "dense" else None,
                       self.modal if self.form == "modal" else None, self.problem)
        if h != self.model_hash:
            raise CertificateError("model hash mismatch: the stored model or problem is not the "
                                   "one this certificate was issued for")
        self._check_problem()
        t0 = float(self.scaling.get("t0", 0.0))
        if not (math.isfinite(t0) and t0 > 0):
            raise CertificateError(f"scaling.t0 = {t0}: must be finite and > 0")
        if self.form == "dense":
            margins = self._verify_dense(sigma, t0)
        else:
            margins = _verify_modal(self, sigma, t0)
        margins["growth_bound"] = margins.pop("growth_bound_nd") / t0
        self.margins = margins
        return True

    def _check_problem(self):
        """The stored formation (``problem``) must be the model that is checked.

        A certificate from :func:`~momex_opt.certify` holds both the formation (masses,
        positions, links, alpha, orbit) and the matrices or modal data the LMI is
        checked on; the hash only detects accidental edits, so the model is rebuilt
        from the formation and compared. Certificates for users' own matrices
        (``certify_model``) have no formation and are about the stored matrices alone.
        """
        pr = self.problem or {}
        items = pr.get("vertices") if "vertices" in pr else ([pr] if "masses_kg" in pr else [])
        if not items:
            return
        eqs = []
        try:
            for q in items:
                r, n = float(q["orbit_radius_m"]), float(q["mean_motion_rad_s"])
                eqs.append(Equilibrium(
                    masses=np.asarray(q["masses_kg"], float),
                    positions=np.asarray(q["positions_m"], float).reshape(-1, 3),
                    links=np.asarray(q["links"], float).reshape(-1, 2),
                    alpha=np.asarray(q["alpha_N"], float), orbit=Orbit(radius=r, mu=n * n * r**3)))
        except (KeyError, TypeError, ValueError, MomexError) as e:
            raise CertificateError(f"the stored formation (problem) is malformed: {e}") from None

        def close(a, b, rtol=1e-12):
            a, b = np.asarray(a, float), np.asarray(b, float)
            return a.shape == b.shape and bool(
                np.all(np.abs(a - b) <= rtol * max(float(np.abs(b).max(initial=0.0)), 1e-300)))
        if self.form == "modal":
            if len(eqs) != 1:
                raise CertificateError("a modal certificate is for one formation")
            want, got = modal_description(eqs[0]), self.modal or {}
            if not (close(got.get("masses", []), want["masses"], 0)
                    and close(got.get("links", []), want["links"], 0)
                    and close(got.get("stiffness", []), want["stiffness"])
                    and close(got.get("n", 0.0), want["n"])):
                raise CertificateError("the modal data (masses, links, stiffness alpha/d, n) "
                                       "are not those of the stored formation (problem)")
            return
        if len(eqs) != len(self.models or []):
            raise CertificateError(f"{len(eqs)} formations stored for {len(self.models or [])} "
                                   f"models")
        for k, (e, v) in enumerate(zip(eqs, self.models)):
            A, B = inplane_matrices(e, 0.0, 0.0)
            if not (close(v["A"], A) and close(v["B"], B)):
                raise CertificateError(f"vertex {k}: the stored A, B are not the in-plane model "
                                       f"of the stored formation (problem)")

    def _check_gains(self, K):
        g = self.gains or {}
        if g.get("type") != "pd":
            return
        models0 = self.models[0] if self.models else None
        if self.form == "dense":
            try:
                Kpd = pd_gain_matrix(g["kp"], g["kd"], g.get("chains"), g.get("masses"),
                                     g.get("along_track", "absolute"))
            except (InputError, KeyError, TypeError, ValueError) as e:
                raise CertificateError(f"gains: the PD gains cannot be rebuilt: {e}") from None
        else:
            kp, kd = np.asarray(g["kp"], float), np.asarray(g["kd"], float)
            if np.ptp(kp) != 0 or np.ptp(kd) != 0:
                raise CertificateError("modal certificate with non-uniform PD gains")
            Kpd = pd_block_gain(kp.flat[0], kd.flat[0])
        del models0
        if Kpd.shape != K.shape or not np.array_equal(Kpd, K):
            raise CertificateError("the PD gains (kp, kd) do not match the gain matrix K")

    def _verify_dense(self, sigma, t0):
        if not self.models:
            raise CertificateError("dense certificate without models")
        P = _sym_check("P", self.P)
        K = _arr(self.K)
        m = P.shape[0]
        d = _arr(self.scaling.get("d"))
        if d is None or d.shape != (m,) or not np.all(np.isfinite(d)) or not np.all(d > 0):
            raise CertificateError(f"scaling.d must be {m} positive finite numbers")
        for k, v in enumerate(self.models):
            A, B = _arr(v["A"]), _arr(v["B"])
            if A.shape != (m, m) or B.ndim != 2 or B.shape[0] != m or K.shape != (B.shape[1], m):
                raise CertificateError(f"vertex {k}: shapes A {A.shape}, B {B.shape}, K {K.shape}, "
                                       f"P {P.shape} do not fit")
        self._check_gains(K)
        for k, v in enumerate(self.models):
            if not (np.all(np.isfinite(_arr(v["A"]))) and np.all(np.isfinite(_arr(v["B"])))
                    and np.all(np.isfinite(K))):
                raise CertificateError(f"vertex {k}: A, B or K has non-finite entries")
        Pn = P * d[:, None] * d[None, :]
        D = d[None, :] / d[:, None]
        Ans = [(Acl * D) * t0 for Acl in self.closed_loops()]
        kin = K.shape[0]
        Abounds = [_gamma(kin + 1) * float(np.linalg.norm(
            (np.abs(_arr(v["A"])) + np.abs(_arr(v["B"])) @ np.abs(K)) * D * t0))
            for v in self.models]
        return check_lmi(Pn, Ans, sigma * t0, self.kind, Abounds)

    # -------------------------------------------------------------- io
    def to_dict(self):
        """JSON-ready dict (arrays as nested lists)."""
        out = asdict(self)
        out["format"] = FORMAT
        return _jsonable(out)

    @classmethod
    def from_dict(cls, data):
        """Rebuild from :meth:`to_dict` output (no checking: call :meth:`verify`)."""
        data = dict(data)
        fmt = data.pop("format", None)
        if fmt != FORMAT:
            raise CertificateError(f"format = {fmt!r}: expected {FORMAT!r}")
        names = {f for f in cls.__dataclass_fields__}
        unknown = set(data) - names
        if unknown:
            raise CertificateError(f"unknown certificate fields: {sorted(unknown)}")
        try:
            data["P"] = np.asarray(data["P"], float)
            data["K"] = np.asarray(data["K"], float)
            data["models"] = [{"A": np.asarray(v["A"], float), "B": np.asarray(v["B"], float)}
                              for v in data.get("models") or []]
            return cls(**data)
        except (KeyError, TypeError, ValueError) as e:
            raise CertificateError(f"malformed certificate: {e}") from None

    def save(self, path):
        """Write the certificate as JSON to a new file ``path`` (never overwrites).

        Raises
        ------
        FileExistsError
            If ``path`` exists.
        """
        return write_atomic(Path(path), json.dumps(self.to_dict(), indent=1) + "\n")

    @classmethod
    def load(cls, path):
        """Read a certificate written by :meth:`save` (call :meth:`verify` to check it)."""
        try:
            data = json.loads(Path(path).read_text(encoding="utf-8"))
        except json.JSONDecodeError as e:
            raise CertificateError(f"{path}: not valid JSON: {e}") from None
        if not isinstance(data, dict):
            raise CertificateError(f"{path}: not a certificate (a JSON object expected)")
        return cls.from_dict(data)

    def summary(self):
        """Short text: kind, rate, abscissa, solver, status, margins."""
        n = (self.problem or {}).get("mean_motion_rad_s")
        rate = f"decay rate {self.decay_rate:.6g} 1/s" + (f" = {self.decay_rate / n:.6g} n"
                                                          if n else "")
        if self.kind == "lyapunov":
            g = (self.margins or {}).get("growth_bound")
            rate = ("no decay rate; V(t) <= V(0) exp(g t), g below" if g is None or g > 0
                    else "Lyapunov (marginal) stability: V' <= 0, no decay rate")
        out = [f"{self.kind} certificate ({self.form}, {self.nstates} states): {rate}",
               f"spectral abscissa {self.spectral_abscissa:.6g} 1/s" if self.spectral_abscissa
               is not None else "spectral abscissa: not recorded",
               f"solver {self.solver}, status {self.status}"
               + (f", {self.solve_time:.3g} s" if self.solve_time is not None else "")]
        if self.margins:
            mg = self.margins
            out.append(f"min eig P {mg['min_eig_P']:.3e}, max eig residual "
                       f"{mg['max_eig_residual']:.3e} (tol {mg['tol_residual']:.1e}), "
                       f"cond P {mg['cond_P']:.3g}")
            if self.kind == "lyapunov":
                out.append(f"growth bound g = {mg['growth_bound']:.3e} 1/s (V(t) <= V(0) e^(g t), "
                           f"residual plus its rounding bound): bounded motion only over "
                           f"times t << 1/g")
        return "\n".join(out)


def _verify_modal(cert, sigma, t0):
    """Check a modal certificate, including the error of the eigen-decomposition.

    The full closed loop in mass-weighted coordinates is ``I (x) Acl0 + S (x) E4``
    (``S`` the nondimensional symmetric coupling, ``E4`` the 4 x 4 matrix putting
    position into acceleration). With ``S U ~ U diag(lam)`` from ``eigh`` and
    ``T = U (x) I4`` (any invertible U), exactly

    ``T^-1 A T = blkdiag(A_k) + (W (x) E4)``, ``A_k = Acl0 + lam_k E4``,
    ``W = U^-1 (S U - U diag(lam))``.

    The computed residual ``S U - U diag(lam)`` is enlarged by its rounding bound
    ``gamma_{r+2} (|S| |U| + |U| |diag(lam)|)`` (r the largest row count of S), and
    ``||U^-1||_2 <= 1 / sqrt(1 - ||U^T U - I||)`` (that norm also enlarged by its
    rounding bound ``gamma_N ||U||_F^2``), which bounds ``||W||_2 <= w``. In modal
    coordinates the LMI residual is ``blkdiag(R_k) + (W (x) E4)^T P + P (W (x) E4)`` and
    ``||P (W (x) E4)||_2 <= w max_k ||P_k E4||_2``, so by Weyl's inequality the full
    residual is negative definite when, for every block,
    ``lambda_max(R_k) + tol_k < -2 w max_k ||P_k E4||`` with ``tol_k`` the rounding
    bound of forming ``R_k`` and its eigenvalues. ``P = T^-T blkdiag(P_k) T^-1 > 0``
    whenever every ``P_k > 0`` and U is invertible.
    """
    m, n, links, w = _modal_data(cert.modal, t0)
    P, K1 = _modal_P_K(cert, m.size)
    cert._check_gains(K1)
    S = symmetric_coupling(m, links, w) / n**2
    lam, U = np.linalg.eigh(S)
    Ak, K1n = closed_loop_blocks(K1, n, lam)
    blocks = _block_residuals(P, Ak, sigma * t0, K1n, lam)
    w_bound = _eig_error_bound(S, U, lam)
    slack = 2 * w_bound * float(np.linalg.norm(P[:, :, 2:4], axis=(1, 2)).max(initial=0.0))
    return {**_modal_margins(cert.kind, blocks, slack), "eig_error_bound": w_bound}


def _modal_data(md, t0):
    """Masses, n, links (int pairs), stiffness of a modal certificate, checked."""
    try:
        m = np.asarray(md["masses"], float)
        n = float(md["n"])
        links, w = md["links"], md["stiffness"]
    except KeyError as e:
        raise CertificateError(f"modal certificate lacks {e}") from None
    N = m.size
    if m.ndim != 1 or not (math.isfinite(n) and n > 0) or np.any(~np.isfinite(m)) \
            or np.any(m <= 0):
        raise CertificateError("modal: masses and n must be positive and finite")
    lk = np.asarray(links, float).reshape(-1, 2) if np.size(links) else np.zeros((0, 2))
    w = np.asarray(w, float).reshape(-1)
    if not np.all(np.isfinite(lk)) or np.any(lk != np.round(lk)) or np.any(lk < 0) \
            or np.any(lk >= N) or np.any(lk[:, 0] == lk[:, 1]):
        raise CertificateError(f"modal: links must be pairs of distinct satellite indices "
                               f"0..{N - 1}")
    if w.shape != (lk.shape[0],) or not np.all(np.isfinite(w)) or np.any(w < 0):
        raise CertificateError("modal: one finite stiffness alpha/d >= 0 per link is needed")
    if abs(t0 * n - 1.0) > 1e-12:
        raise CertificateError("modal certificates use t0 = 1/n")
    return m, n, lk.astype(int), w


def _modal_P_K(cert, N):
    """The N blocks P_k (power-of-two normalized, symmetric) and the 2 x 4 gain."""
    P = np.asarray(cert.P, float)
    K1 = np.asarray(cert.K, float)
    if P.shape != (N, 4, 4) or K1.shape != (2, 4):
        raise CertificateError(f"modal: P has shape {P.shape}, K {K1.shape}: expected "
                               f"({N}, 4, 4) and (2, 4)")
    if not np.all(np.isfinite(P)):
        raise CertificateError("modal: P has non-finite entries")
    if not np.all(np.isfinite(K1)):
        raise CertificateError("modal: K has non-finite entries")
    P = _pow2_normalize(P)     # one exact power of two for every block: same claim
    _no_tiny("modal P", P)
    asym = np.abs(P - np.transpose(P, (0, 2, 1))).max(axis=(1, 2))
    bad = np.nonzero(asym > 1e-12 * np.maximum(np.abs(P).max(axis=(1, 2)),
                                               np.finfo(float).tiny))[0]
    if bad.size:
        raise CertificateError(f"modal block {bad[0]}: P_k is not symmetric")
    return P, K1


def _block_residuals(P, Ak, sn, K1n, lam):
    """P_k > 0 and the largest eigenvalue of each residual R_k with its rounding bound."""
    evp = np.linalg.eigvalsh(P)                                      # (N, 4)
    nP = np.linalg.norm(P, axis=(1, 2))
    badp = np.nonzero(~(evp[:, 0] > 16 * 4 * EPS * nP))[0]
    if badp.size:
        k = int(badp[0])
        raise CertificateError(f"modal block {k}: P_k not positive definite "
                               f"(min eig {evp[k, 0]:.3e})")
    R = np.transpose(Ak, (0, 2, 1)) @ P + P @ Ak + 2 * sn * P
    evr = np.linalg.eigvalsh(0.5 * (R + np.transpose(R, (0, 2, 1))))[:, -1]
    nA = np.linalg.norm(Ak, axis=(1, 2))
    tol_k = 16 * 4 * EPS * (2 * nA + 2 * abs(sn)) * nP
    # rounding of forming A_k itself (cancellation in 3 + lam_k - kp can hide a sign)
    Aabs = np.abs(modal_block(0.0, 1.0)) + np.abs(BLOCK_B) @ np.abs(K1n)
    nAabs = np.linalg.norm(Aabs[None] + np.abs(lam)[:, None, None] * E4[None], axis=(1, 2))
    tol_k = tol_k + 2 * evp[:, -1] * _gamma(8) * nAabs
    return {"evp": evp, "evr": evr, "tol_k": tol_k, "nP": nP, "nA": nA}


def _eig_error_bound(S, U, lam):
    """Bound w >= ||W||_2, W = U^-1 (S_exact U - U diag(lam)) (see :func:`_verify_modal`)."""
    N = lam.size
    Ssp = scipy.sparse.csr_matrix(S)
    absU = np.abs(U)
    r = int(np.diff(Ssp.indptr).max(initial=0))
    Rr = Ssp @ U - U * lam[None, :]
    rr_bound = _gamma(r + 2) * (abs(Ssp) @ absU + absU * np.abs(lam)[None, :])
    rn = (float(np.linalg.norm(Rr)) + float(np.linalg.norm(rr_bound))) * (1 + 1e-12)
    # S itself is rounded (square roots of masses, products, division by n^2): the exact
    # coupling differs by at most gamma_{r+7} |S| entrywise; it enters as (S_true - S) U
    rn += _gamma(r + 7) * float(np.linalg.norm(S)) * math.sqrt(1.5)   # ||U||_2^2 <= 1 + f
    f = float(np.linalg.norm(U.T @ U - np.eye(N))) + _gamma(N) * float(np.linalg.norm(U)) ** 2 \
        + 2 * EPS
    if not f < 0.5:
        raise CertificateError(f"modal: eigenvectors far from orthogonal (||U^T U - I|| = {f:.2e})")
    return rn / math.sqrt(1 - f)


def _modal_margins(kind, b, slack):
    """Apply the exponential or Lyapunov test to the block residuals; return the margins.

    ``slack = 2 w max_k ||P_k E4||`` is the eigen-decomposition term of Weyl's bound.
    """
    evp, evr, tol_k = b["evp"], b["evr"], b["tol_k"]
    worst = float(evr.max(initial=-math.inf))
    minP, maxP = float(evp[:, 0].min()), float(evp[:, -1].max())
    top = float((evr + tol_k).max(initial=-math.inf))
    tol = top - worst + slack   # effective margin used
    tol_l = LYAPUNOV_RTOL * float(b["nA"].max(initial=0.0)) * maxP
    if kind == "exponential" and not top + slack < 0:
        k = int(np.argmax(evr + tol_k))
        raise CertificateError(f"modal: LMI residual not negative definite: block {k} max eig "
                               f"{evr[k]:.3e} + rounding {tol_k[k]:.1e} + eigen-decomposition "
                               f"bound {slack:.1e} >= 0")
    if kind == "lyapunov" and not worst + slack <= tol_l:
        raise CertificateError(f"modal: Lyapunov residual max eig {worst:.3e} (+ {slack:.1e} "
                               f"eigen-decomposition bound) > {tol_l:.3e}")
    expo = kind == "exponential"
    return {"min_eig_P": minP, "max_eig_P": maxP, "cond_P": maxP / minP,
            "max_eig_residual": worst, "tol_P": float(16 * 4 * EPS * b["nP"].max(initial=0.0)),
            "tol_residual": tol if expo else tol_l,
            "residual_margin": (-worst - tol) if expo else (tol_l - worst - slack),
            "growth_bound_nd": 0.0 if expo else max(top + slack, 0.0) / minP}


def _jsonable(o):
    if isinstance(o, np.ndarray):
        return _jsonable(o.tolist())
    if isinstance(o, dict):
        return {str(k): _jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_jsonable(v) for v in o]
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.bool_):
        return bool(o)
    if isinstance(o, float) and not math.isfinite(o):
        raise CertificateError(f"non-finite number {o} in a certificate")
    return o


def verify_file(path):
    """Load a certificate file and verify it; returns the :class:`Certificate`."""
    cert = Certificate.load(path)
    cert.verify()
    return cert


__all__ = ["Certificate", "model_hash", "pd_gain_matrix", "verify_file"]
