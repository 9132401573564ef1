"""Analysis, robust and synthesis LMIs (cvxpy formulates, a conic solver solves).

Every LMI is built on the nondimensional model of :mod:`momex_opt.certify.scaling`
and every answer becomes a :class:`~momex_opt.certify.Certificate` only after
:meth:`~momex_opt.certify.Certificate.verify` passes; cvxpy is imported here, lazily,
and nowhere on the verify path.

Formulations (nondimensional A, B; s = sigma t0)
------------------------------------------------
Analysis, exponential
    ``A_i^T P + P A_i + 2 s P <= -I`` for every vertex, minimize ``trace P``. The
    ``-I`` normalizes the homogeneous LMI and gives the residual a margin; ``P > 0``
    is implied (Lyapunov's inertia theorem, each ``A_i + s I`` being Hurwitz, which is
    checked in numpy first), so only one PSD cone per vertex is needed.
Analysis, Lyapunov (marginal)
    ``P >= I``, ``A_i^T P + P A_i <= 0``: a non-strict LMI, labelled ``"lyapunov"``.
Largest certifiable rate
    Search over ``s = f (-alpha)`` for the fractions in ``RATE_FRACTIONS`` (alpha the
    largest spectral abscissa of the vertices), which bounds every certifiable s;
    the first that solves OPTIMAL and verifies is then refined by ``RATE_BISECTION_STEPS``
    bisection steps towards the last refused fraction (for one model the supremum is
    exactly ``-alpha`` and 0.99 succeeds at once; several vertices usually stop lower).
Analysis of one model without a conic solver
    For a single model the minimum-trace solution of the exponential analysis LMI is
    known in closed form: if ``A_s = A + s I`` is Hurwitz, every feasible P satisfies
    ``A_s^T P + P A_s = -I - R`` with ``R >= 0``, so ``P = P0 + int e^{A_s^T t} R
    e^{A_s t} dt >= P0`` where ``A_s^T P0 + P0 A_s = -I``: P0 is the least element of
    the feasible set in the Loewner order, hence the unique minimizer of ``trace P``.
    ``solver="BARTELS_STEWART"`` computes P0 with
    ``scipy.linalg.solve_continuous_lyapunov`` (O(m^3) once, no interior-point
    iterations on an m(m+1)/2-variable cone) and hands it to the same check; the
    conic solvers remain for several vertices (robust), the marginal (kd = 0) LMI and
    synthesis, and the tests compare the two routes on the same LMI.
Synthesis (Q > 0, Y = K Q)
    ``A Q + Q A^T + B Y + Y^T B^T + 2 s Q <= 0``, ``Q >= I`` and one objective:
    ``"gain"``: minimize t with ``[[t I, Y], [Y^T, I]] >= 0`` (so ||K|| <= ||Y|| <= sqrt t),
    plus ``GAIN_TRACE_WEIGHT * trace Q`` in the dense LMIs: without it the infimum of t
    is approached as Q grows without bound along some directions, and interior-point
    solvers end ``optimal_inaccurate`` (full structure, N = 2, 3);
    ``"h2"``: add ``Bw Bw^T`` to the decay LMI and minimize ``trace Q + rho^2 trace W``
    (here ``Q >= 1e-6 I`` instead of ``Q >= I``: the H2 LMI fixes the scale of Q itself)
    with ``[[W, Y], [Y^T, Q]] >= 0`` (H2 bound from w to z = [x; rho u]);
    ``"hinf"``: bounded-real lemma with gamma minimized, decay LMI kept.
    The certificate is then issued at ``CERT_RATE_FRACTION * sigma`` (which gives the
    residual a strict margin ``-2 (1 - f) s Q``) and re-verified.
Structures
    ``"full"``: dense Q, Y. ``"decentralized"``: Q and Y block diagonal per satellite
    (each satellite's own 2 x 4 gain on its own state; Q = Pi^T blkdiag(Q_i) Pi).
    ``"uniform"`` (formations only): one 4 x 4 Q and 2 x 4 Y for every satellite; the
    coupling enters affinely through its eigenvalues, so the LMI at the two extreme
    eigenvalues covers every modal block (4 x 4 LMIs whatever N).

Robust certificates and time variation
--------------------------------------
:func:`certify_robust` finds one P for all vertex models. A common quadratic
Lyapunov function certifies every model in the *convex hull* of the vertex matrices,
and even ``x' = A(t) x`` with ``A(t)`` moving arbitrarily fast inside that hull. It
does **not** certify (i) models outside the hull: when A depends non-affinely on the
parameters (masses, separations, orbit radius all enter through alpha/(m d) and n),
the vertices of a parameter box need not contain the family -- pass enough sampled
models; (ii) the error dynamics about a *moving* equilibrium (a reconfiguration),
which has forcing terms from the reference's motion that a frozen-time certificate
ignores. No rate-bounded (parameter-dependent Lyapunov) variant is offered.
"""

import dataclasses
import time
import warnings

import numpy as np
import scipy.linalg

from .._validate import _short, integer_value, options_dict, real_scalar, shown
from ..exceptions import (CertificateError, DimensionError, InputError, NotCertifiable,
                          NotStabilizable, SolverNotAvailable)
from .certificate import Certificate, model_hash
from .models import BLOCK_B, modal_block, satellite_major_permutation

RATE_FRACTIONS = (0.99, 0.9, 0.7, 0.5, 0.25, 0.1)
RATE_BISECTION_STEPS = 4   # refinement between the last refused and first certified fraction
CERT_RATE_FRACTION = 0.98
H2_Q_FLOOR = 1e-6     # Q >= 1e-6 I (nondimensional) keeps Q invertible in the H2 synthesis
#: weight of trace Q (Q >= I, nondimensional) in the dense "gain" synthesis objective
GAIN_TRACE_WEIGHT = 1e-4
#: default conic solver: Clarabel (interior point) converges on every LMI here; SCS
#: (first order) is faster on one fixed-rate analysis at 100 states but stalls
#: (optimal_inaccurate) on the synthesis LMIs and near the largest rate (benchmarks)
DEFAULT_SOLVER = "CLARABEL"


def _cvxpy():
    try:
        import cvxpy
    except ImportError:
        raise SolverNotAvailable("cvxpy is not installed: LMI certification needs it "
                                 "(Certificate.verify and `momex verify` do not)",
                                 field="solver") from None
    return cvxpy


#: not a conic solver: the closed-form optimum of the single-model analysis LMI (see above)
BARTELS_STEWART = "BARTELS_STEWART"


#: Largest integer in ``solver_options``: a C ``int``, the narrowest integer a conic
#: solver stores a setting in that every one accepts (Clarabel's ``max_iter`` is a u32,
#: SCS's ints are 32 or 64 bits by build); a larger one overflowed inside the solver.
C_INT_MAX = 2**31 - 1


def check_solver_options(options):
    """``solver_options`` for ``cvxpy.Problem.solve``, checked before any solve: a dict
    with str keys whose numbers are finite and whose integers lie in 0..C_INT_MAX
    (iteration and time limits, tolerances; booleans and strings pass). Each solver
    checks its own keys: an option it refuses is reported by :func:`_solve`.

    Raises
    ------
    InputError
        ``field="solver_options"``, naming the key, the value and the rule.
    """
    field = "solver_options"
    options = options_dict(options, "solver settings (str keys)", field)
    for key, value in options.items():
        if isinstance(value, (bool, np.bool_, str)):
            continue
        iv = integer_value(value)
        if iv is not None:
            if not 0 <= iv <= C_INT_MAX:
                raise InputError(f"solver_options[{key!r}] = {shown(value)!r}: must be an "
                                 f"integer in 0..{C_INT_MAX} (a C int, as the solvers store "
                                 f"it)", field=field)
        elif isinstance(value, (float, np.floating)):
            try:
                real_scalar(f"solver_options[{key!r}]", value)
            except InputError as e:
                raise InputError(str(e), field=field) from None
    return dict(options)


def _solve(prob, solver, **opts):
    """Solve, never raise for numerical trouble; return (status, info dict).

    A solver that refuses one of ``opts`` (an unknown key, a value out of its range:
    TypeError, ValueError or OverflowError from its settings) raises InputError naming
    ``solver_options``."""
    cp = _cvxpy()
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)   # the status says it
            prob.solve(solver=solver, **opts)
        status = prob.status
    except cp.error.SolverError as e:
        status = "solver_error"
        msg = str(e)
    except (TypeError, ValueError, OverflowError) as e:
        if not opts or isinstance(e, InputError):
            raise
        raise InputError(f"solver_options = {_short(opts, 200)}: refused by {solver} "
                         f"({type(e).__name__}: {e})", field="solver_options") from None
    except (KeyboardInterrupt, SystemExit, GeneratorExit):
        raise
    except BaseException as e:
        # a Rust solver (Clarabel) panicking on a numerical failure raises pyo3's
        # PanicException, a BaseException (tolerances of 1e-30: "Eigval error"): that
        # is the solver failing, reported as such
        if type(e).__name__ != "PanicException":
            raise
        status = "solver_error"
        msg = f"{solver} panicked: {e}"
    else:
        msg = ""
    st = getattr(prob, "solver_stats", None)
    info = {"solver": solver, "status": status, "message": msg,
            "wall_time": time.perf_counter() - t0,
            "solve_time": getattr(st, "solve_time", None) if st else None,
            "iterations": getattr(st, "num_iters", None) if st else None}
    return status, info


def _check_models(As, Bs, K):
    As = [np.asarray(A, float) for A in As]
    Bs = [np.asarray(B, float) for B in Bs]
    if not As:
        raise InputError("no model given", field="A")
    m = As[0].shape[0] if As[0].ndim == 2 else -1
    for k, (A, B) in enumerate(zip(As, Bs)):
        if A.ndim != 2 or A.shape[0] != A.shape[1]:
            raise DimensionError(f"A[{k}] has shape {A.shape}: must be square (nstates, nstates)",
                                 field="A")
        if A.shape[0] != m:
            raise DimensionError(f"A[{k}] has shape {A.shape}: all vertices need ({m}, {m})",
                                 field="A")
        if B.ndim != 2 or B.shape[0] != m:
            raise DimensionError(f"B[{k}] has shape {B.shape}: expected ({m}, ninputs)", field="B")
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
            raise InputError(f"A[{k}] or B[{k}] has non-finite entries", field="A")
    if len({B.shape[1] for B in Bs}) != 1:
        raise DimensionError("B vertices have different numbers of inputs", field="B")
    if K is not None:
        K = np.asarray(K, float)
        if K.shape != (Bs[0].shape[1], m):
            raise DimensionError(f"K has shape {K.shape}: expected ({Bs[0].shape[1]}, {m}) "
                                 f"(ninputs, nstates), u = K x", field="K")
        if not np.all(np.isfinite(K)):
            raise InputError("K has non-finite entries", field="K")
    return As, Bs, K


# ------------------------------------------------------------------ backends
#: analysis backends by (upper-case) name; see :class:`AnalysisBackend`
BACKENDS = {}


def register_backend(*names):
    """Class decorator: make an :class:`AnalysisBackend` subclass selectable by ``names``."""
    def add(cls):
        for name in names:
            BACKENDS[name] = cls
        return cls
    return add


class AnalysisBackend:
    """A way of solving the exponential analysis LMI at a fixed nondimensional rate.

    Built once per :func:`certify_dense` call on the nondimensional closed loops;
    :meth:`solve_at` is then called for each rate of the search. Adding a backend is
    adding a subclass with :func:`register_backend`.

    Attributes
    ----------
    conic : bool
        True for cvxpy conic solvers (they must be installed; they also serve the
        marginal and synthesis LMIs); False for closed forms, which solve the
        single-model exponential analysis LMI only.
    """

    conic = True

    def __init__(self, name, Ans, solver_options=None):
        self.name = name
        self.Ans = Ans
        self.solver_options = solver_options or {}

    def solve_at(self, sn):
        """Return ``(status, Pn or None, info)`` for ``A^T P + P A + 2 sn P <= -I``."""
        raise NotImplementedError


@register_backend(BARTELS_STEWART)
class ClosedFormLyapunov(AnalysisBackend):
    """The minimum-trace solution of one model's analysis LMI: ``A_s^T P0 + P0 A_s = -I``
    (``scipy.linalg.solve_continuous_lyapunov``; see the module docstring)."""

    conic = False

    def solve_at(self, sn):
        t0 = time.perf_counter()
        m = self.Ans[0].shape[0]
        As = self.Ans[0] + sn * np.eye(m)
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)
            try:
                try:
                    Pv = scipy.linalg.solve_continuous_lyapunov(As.T, -np.eye(m))
                except RuntimeWarning:
                    # LAPACK's trsyl perturbs an eigenvalue pair whose sum is below
                    # eps ||A|| (time scales 1e15 apart): solve column by column
                    # without perturbing
                    Pv = lyapunov_schur(As)
            except (np.linalg.LinAlgError, RuntimeWarning):
                # a pivot conj(t_ii) + t_jj that is 0 in floating point or overflows
                # (gains near 1e20 n^2): no closed-form P, reported as a solver failure
                Pv = np.full((m, m), np.nan)
        ok = bool(np.all(np.isfinite(Pv)))
        status = "optimal" if ok else "solver_error"
        elapsed = time.perf_counter() - t0
        return status, (0.5 * (Pv + Pv.T) if ok else None), {
            "solver": self.name, "status": status,
            "message": "closed-form minimizer of trace P (Lyapunov equation)",
            "wall_time": elapsed, "solve_time": elapsed, "iterations": 0}


def lyapunov_schur(As):
    """Solve ``As^T P + P As = -I`` by Bartels-Stewart on the complex Schur form.

    ``As = Z T Z^H``; with ``X = Z^H P Z``, ``T^H X + X T = -I`` is solved column by
    column, ``(T^H + t_jj I) x_j = -e_j - X[:, :j] T[:j, j]`` (lower-triangular solves,
    no perturbation of small ``conj(t_ii) + t_jj``, unlike LAPACK's ``trsyl``), so a
    stable but stiff model (eigenvalues -1e15 and -1) keeps its slow part. O(m^3).
    """
    m = As.shape[0]
    T, Z = scipy.linalg.schur(np.asarray(As, complex), output="complex")
    TH = T.conj().T
    X = np.zeros((m, m), complex)
    for j in range(m):
        rhs = -X[:, :j] @ T[:j, j]
        rhs[j] -= 1.0
        M = TH.copy()
        M[np.diag_indices(m)] += T[j, j]
        X[:, j] = scipy.linalg.solve_triangular(M, rhs, lower=True)
    P = (Z @ X @ Z.conj().T).real
    return 0.5 * (P + P.T)


@register_backend("CLARABEL", "SCS", "MOSEK", "CVXOPT", "COPT", "SDPA")
class ConicLMI(AnalysisBackend):
    """cvxpy with a conic solver: minimize trace P over every vertex's LMI (one Parameter
    for the rate, so the problem is built once)."""

    def __init__(self, name, Ans, solver_options=None):
        super().__init__(name, Ans, solver_options)
        cp = _cvxpy()
        m = Ans[0].shape[0]
        self._P = cp.Variable((m, m), symmetric=True)
        self._s = cp.Parameter(nonneg=True)
        P, s = self._P, self._s
        self._prob = cp.Problem(cp.Minimize(cp.trace(P)),
                                [A.T @ P + P @ A + 2 * s * P << -np.eye(m) for A in Ans])

    def solve_at(self, sn):
        self._s.value = sn
        status, info = _solve(self._prob, self.name, **self.solver_options)
        return status, self._P.value, info


def check_solver(solver, nstates, allow_closed_form=False):
    """Return the solver name to use (upper case) or raise :class:`SolverNotAvailable`.

    ``allow_closed_form``: accept a closed-form backend (``"BARTELS_STEWART"``, single-model
    exponential analysis).
    """
    if not isinstance(solver, (str, type(None))):
        raise InputError(f"solver = {shown(solver)!r}: must be a solver name", field="solver")
    key = None if solver is None else solver.upper().replace("-", "_")
    if key in BACKENDS and not BACKENDS[key].conic:
        if not allow_closed_form:
            raise InputError(f"solver = {solver!r} solves the single-model exponential "
                             f"analysis LMI only (one model, kd > 0); use CLARABEL or SCS "
                             f"here", field="solver")
        return key
    installed = _cvxpy().installed_solvers()
    name = DEFAULT_SOLVER if solver is None else solver.upper()
    if name not in installed:
        raise SolverNotAvailable(f"solver = {solver!r} is not installed; installed conic "
                                 f"solvers: {sorted(installed)}", field="solver")
    if name not in BACKENDS:
        raise SolverNotAvailable(f"solver = {solver!r} cannot solve semidefinite programs; "
                                 f"use CLARABEL or SCS", field="solver")
    return name


# ------------------------------------------------------------------ analysis
def certify_dense(As, Bs, K, scaling, decay_rate=None, lyapunov=False, solver=None,
                  gains=None, problem=None, check=True, solver_options=None):
    """Dense LMI certificate for x' = (A_i + B_i K) x, i over vertices (see module doc).

    Parameters
    ----------
    As, Bs : list of ndarray
        Open-loop vertices, SI.
    K : ndarray (ninputs, nstates)
        Gain, SI, u = K x.
    scaling : Scaling
        Map to solver units (``Scaling.identity`` for the raw problem).
    decay_rate : float, optional
        sigma, 1/s; None searches for the largest (``RATE_FRACTIONS``).
    lyapunov : bool
        Certify marginal stability with the non-strict LMI instead.
    solver : str, optional
        A name of :data:`BACKENDS`.
    gains, problem : dict, optional
        Stored in the certificate.
    check : bool
        Raise :class:`NotCertifiable` on failure (else return the failed Certificate).
    solver_options : dict, optional
        Passed to ``cvxpy.Problem.solve`` (e.g. ``{"max_iter": 200}``,
        ``{"time_limit_secs": 10}`` for SCS).

    Returns
    -------
    Certificate
    """
    As, Bs, K = _check_models(As, Bs, K)
    solver_options = check_solver_options(solver_options)
    solver = check_solver(solver, As[0].shape[0],
                          allow_closed_form=(len(As) == 1 and not lyapunov))
    job = _DenseJob(As, Bs, K, scaling, solver, gains, problem, check, lyapunov)
    if lyapunov:
        return job.marginal(solver_options)
    return job.exponential(decay_rate, solver_options)


class _DenseJob:
    """The pieces every step of :func:`certify_dense` shares (built once, not mutated)."""

    def __init__(self, As, Bs, K, scaling, solver, gains, problem, check, lyapunov):
        self.scaling, self.solver, self.check = scaling, solver, check
        self.kind = "lyapunov" if lyapunov else "exponential"
        self.m = As[0].shape[0]
        self.Ans = [scaling.A(A + B @ K) for A, B in zip(As, Bs)]
        self.alpha_nd = max(float(np.linalg.eigvals(A).real.max()) for A in self.Ans)
        self.scale = max(float(np.abs(np.linalg.eigvals(A)).max()) for A in self.Ans) or 1.0
        models = [{"A": A, "B": B} for A, B in zip(As, Bs)]
        self.base = dict(form="dense", K=K, models=models, scaling=scaling.to_dict(),
                         gains=gains or {"type": "matrix"}, problem=problem,
                         model_hash=model_hash(models, None, problem),
                         spectral_abscissa=scaling.rate_to_si(self.alpha_nd), solver=solver)

    def failed(self, msg, info=None):
        """The failed attempt: raised as NotCertifiable (check=True) or returned."""
        info = info or {}
        c = Certificate(kind=self.kind, decay_rate=0.0, P=np.zeros((self.m, self.m)),
                        status=info.get("status", "not_certifiable"), success=False,
                        message=msg, iterations=info.get("iterations"),
                        solve_time=info.get("solve_time"), **self.base)
        if self.check:
            raise NotCertifiable(msg, result=c)
        return c

    # ---------------------------------------------------------- marginal (kd = 0)
    def marginal(self, solver_options):
        """Non-strict LMI ``A^T P + P A <= 0``, ``P >= I`` (plus the numpy invariant)."""
        if self.alpha_nd > 1e-9 * self.scale:
            return self.failed(f"closed loop unstable: spectral abscissa "
                               f"{self.scaling.rate_to_si(self.alpha_nd):.3e} 1/s > 0")
        status, Pv, info, conservative = self._marginal_lmi(solver_options)
        candidates = []
        if status == "optimal" and Pv is not None:
            candidates.append((Pv, self.solver, "non-strict LMI A^T P + P A <= 0"))
        if conservative and len(self.Ans) == 1:
            candidates += self._invariant_candidate(status)
        errors = [] if candidates and candidates[0][1] == self.solver \
            else [f"{self.solver}: {status}"]
        for Pn, who, how in candidates:
            cert = Certificate(kind="lyapunov", decay_rate=0.0, P=self.scaling.P_to_si(Pn),
                               iterations=info["iterations"], solve_time=info["solve_time"],
                               message=f"marginal (Lyapunov) stability: {how}, no decay rate",
                               stats=info, **{**self.base, "solver": who})
            try:
                cert.verify()
                return cert
            except CertificateError as e:
                errors.append(f"{who}: check failed ({e})")
        return self.failed("no Lyapunov certificate: " + "; ".join(errors), info)

    def _marginal_lmi(self, solver_options):
        cp = _cvxpy()
        m = self.m
        P = cp.Variable((m, m), symmetric=True)
        conservative = max(float(np.abs(np.linalg.eigvals(A).real).max()) for A in self.Ans) \
            <= 1e-9 * self.scale
        # all eigenvalues imaginary: every feasible P has A^T P + P A = 0 exactly, and the
        # inequality form has no interior (interior-point solvers end inaccurate)
        cons = [P >> np.eye(m)]
        for A in self.Ans:
            R = A.T @ P + P @ A
            # upper triangle only: the lower one repeats it (duplicate rows upset Clarabel)
            cons += ([cp.upper_tri(R) == 0, cp.diag(R) == 0] if conservative else [R << 0])
        prob = cp.Problem(cp.Minimize(cp.trace(P)), cons)
        status, info = _solve(prob, self.solver, **(solver_options or {}))
        return status, P.value, info, conservative

    def _invariant_candidate(self, status):
        """The exact quadratic invariant Re(V^-H V^-1) of a diagonalizable conservative A
        (fallback for the degenerate equality-constrained SDP; same non-strict check)."""
        try:
            W = np.linalg.inv(np.linalg.eig(self.Ans[0])[1])
        except np.linalg.LinAlgError:
            return []
        Pi = np.real(W.conj().T @ W)
        return [(0.5 * (Pi + Pi.T) / np.abs(Pi).max(), "numpy (eigenvector invariant)",
                 f"non-strict LMI A^T P + P A <= 0; {self.solver}: {status}")]

    # ---------------------------------------------------------- exponential
    def exponential(self, decay_rate, solver_options):
        """Rate search (or one fixed rate) with the selected backend."""
        if not self.alpha_nd < 0:
            return self.failed(f"closed loop not asymptotically stable: spectral abscissa "
                               f"{self.scaling.rate_to_si(self.alpha_nd):.3e} 1/s >= 0, so no "
                               f"decay rate exists")
        if decay_rate is not None:
            sns = [self.scaling.rate(float(decay_rate))]
            if not sns[0] < -self.alpha_nd:
                return self.failed(f"decay_rate {decay_rate:.6g} 1/s >= -spectral abscissa "
                                   f"{-self.scaling.rate_to_si(self.alpha_nd):.6g} 1/s: no "
                                   f"certificate can exist")
        else:
            sns = [f * -self.alpha_nd for f in RATE_FRACTIONS]
        search = _RateSearch(self, BACKENDS[self.solver](self.solver, self.Ans, solver_options))
        cert = search.run(sns, refine=decay_rate is None)
        if cert is None:
            return self.failed("no certificate: " + "; ".join(search.tried),
                               {**search.info, "solve_time": search.total})
        sn = self.scaling.rate(cert.decay_rate)
        return dataclasses.replace(
            cert, solve_time=search.total, stats={**cert.stats, "tried": list(search.tried)},
            message=(f"decay rate {cert.decay_rate:.6g} 1/s = "
                     f"{sn / -self.alpha_nd:.4g} x (-spectral abscissa)"))


class _RateSearch:
    """Try rates in order; refine by bisection below the first refused one."""

    def __init__(self, job, backend):
        self.job, self.backend = job, backend
        self.tried, self.total, self.info = [], 0.0, {}

    def attempt(self, sn):
        """A verified certificate at rate sn, or None (the reason goes to ``tried``)."""
        status, Pval, info = self.backend.solve_at(sn)
        self.info = info
        self.total += info["solve_time"] or 0.0
        if status != "optimal" or Pval is None:
            self.tried.append(f"s={sn:.4g}: {status}")
            return None
        sc = self.job.scaling
        cert = Certificate(kind="exponential", decay_rate=sc.rate_to_si(sn),
                           P=sc.P_to_si(Pval), iterations=info["iterations"],
                           solve_time=self.total, stats=dict(info), **self.job.base)
        try:
            cert.verify()
        except CertificateError as e:
            self.tried.append(f"s={sn:.4g}: optimal but check failed ({e})")
            return None
        return cert

    def run(self, sns, refine):
        """The first rate of ``sns`` that verifies, refined towards the one before it."""
        for k, sn in enumerate(sns):
            cert = self.attempt(sn)
            if cert is None:
                continue
            if refine and k > 0:
                lo, hi = sn, sns[k - 1]
                for _ in range(RATE_BISECTION_STEPS):
                    mid = 0.5 * (lo + hi)
                    better = self.attempt(mid)
                    if better is None:
                        hi = mid
                    else:
                        lo, cert = mid, better
            return cert
        return None


# ------------------------------------------------------------------ synthesis
def _stabilizable(An, Bn, sn):
    """PBH test on the modes with Re >= -sn; raise NotStabilizable if one is uncontrollable."""
    m = An.shape[0]
    w = np.linalg.eigvals(An)
    scale = max(float(np.abs(w).max()), 1.0)
    for lam in w[w.real >= -sn - 1e-12 * scale]:
        M = np.hstack([An - lam * np.eye(m), Bn.astype(complex)])
        sv = np.linalg.svd(M, compute_uv=False)
        if sv[-1] <= 1e-9 * max(sv[0], 1.0):
            raise NotStabilizable(
                f"no gain can stabilize this model at decay rate s = {sn:.4g} "
                f"(nondimensional): the mode s = {lam:.4g} is uncontrollable from B "
                f"(PBH rank test)", field="B")


def _perm_matrix(perm):
    Pi = np.zeros((perm.size, perm.size))
    Pi[np.arange(perm.size), perm] = 1.0
    return Pi


def synthesize_dense(An, Bn, sn, objective="gain", structure="full", Bw=None, rho=1.0,
                     solver=None, nsats=None, solver_options=None):
    """Solve a synthesis LMI in nondimensional units; returns (Kn, Qn, info).

    Parameters
    ----------
    An, Bn : ndarray
        Nondimensional open-loop model.
    sn : float
        Nondimensional decay rate (> 0).
    objective : {"gain", "h2", "hinf"}
    structure : {"full", "decentralized"}
        ``"decentralized"`` needs ``nsats`` and the in-plane state order.
    Bw : ndarray, optional
        Disturbance input (nondimensional); default ``Bn``.
    rho : float
        Weight of u in z = [x; rho u].
    """
    solver_options = check_solver_options(solver_options)
    cp = _cvxpy()
    m, k = Bn.shape
    Bw = Bn if Bw is None else Bw
    if structure == "full":
        Q = cp.Variable((m, m), symmetric=True)
        Y = cp.Variable((k, m))
        Qe, Ye = Q, Y
    elif structure == "decentralized":
        if nsats is None or m != 4 * nsats or k != 2 * nsats:
            raise InputError("structure='decentralized' needs the in-plane model of a "
                             "formation (4N states, 2N inputs)", field="structure")
        Pi = _perm_matrix(satellite_major_permutation(nsats))
        Qs = [cp.Variable((4, 4), symmetric=True) for _ in range(nsats)]
        Ys = [cp.Variable((2, 4)) for _ in range(nsats)]
        Qe = Pi.T @ cp.bmat([[Qs[i] if i == j else np.zeros((4, 4)) for j in range(nsats)]
                             for i in range(nsats)]) @ Pi
        Ye = cp.bmat([[Ys[i] if i == j else np.zeros((2, 4)) for j in range(nsats)]
                      for i in range(nsats)]) @ Pi
        Q, Y = Qe, Ye
    else:
        raise InputError(f"structure = {shown(structure)!r}: must be 'full', 'decentralized' or "
                         f"'uniform'", field="structure")
    Lyap = An @ Qe + Qe @ An.T + Bn @ Ye + Ye.T @ Bn.T
    # Q >= I normalizes the homogeneous decay LMIs; the H2 LMI is not homogeneous
    # (Bw Bw^T fixes the scale of Q), and Q >= I would only inflate the bound
    cons = [Qe >> (H2_Q_FLOOR if objective == "h2" else 1.0) * np.eye(m)]
    if objective == "gain":
        t = cp.Variable()
        cons += [Lyap + 2 * sn * Qe << 0, cp.bmat([[t * np.eye(k), Ye], [Ye.T, np.eye(m)]]) >> 0]
        obj = t + GAIN_TRACE_WEIGHT * cp.trace(Qe)     # attained minimum (module docstring)
    elif objective == "h2":
        W = cp.Variable((k, k), symmetric=True)
        cons += [Lyap + 2 * sn * Qe + Bw @ Bw.T << 0, cp.bmat([[W, Ye], [Ye.T, Qe]]) >> 0]
        obj = cp.trace(Qe) + rho**2 * cp.trace(W)
    elif objective == "hinf":
        g = cp.Variable()
        kw = Bw.shape[1]
        Cz = np.vstack([np.eye(m), np.zeros((k, m))])
        Dz = np.vstack([np.zeros((m, k)), rho * np.eye(k)])
        Z = Cz @ Qe + Dz @ Ye
        nz = m + k
        cons += [Lyap + 2 * sn * Qe << 0,
                 cp.bmat([[Lyap, Bw, Z.T], [Bw.T, -g * np.eye(kw), np.zeros((kw, nz))],
                          [Z, np.zeros((nz, kw)), -g * np.eye(nz)]]) << 0]
        obj = g
    else:
        raise InputError(f"objective = {shown(objective)!r}: must be 'gain', 'h2' or 'hinf'",
                         field="objective")
    prob = cp.Problem(cp.Minimize(obj), cons)
    status, info = _solve(prob, solver, **(solver_options or {}))
    info["objective"] = float(prob.value) if prob.value is not None and status == "optimal" \
        else None
    if status != "optimal" or Qe.value is None:
        return None, None, info
    Qv = 0.5 * (Qe.value + Qe.value.T)
    Kn = np.linalg.solve(Qv, Ye.value.T).T       # K = Y Q^-1
    if structure == "decentralized":              # exact zeros off the satellite blocks
        perm = satellite_major_permutation(nsats)
        Ks = Kn[:, perm]
        mask = np.kron(np.eye(nsats), np.ones((2, 4)))
        Kn = np.zeros_like(Kn)
        Kn[:, perm] = Ks * mask
    return Kn, Qv, info


def synthesize_uniform(lam_nd, sn, solver=None, solver_options=None):
    """One per-satellite gain for every modal block: 4 x 4 LMIs at the extreme eigenvalues.

    Parameters
    ----------
    lam_nd : array_like
        Coupling eigenvalues / n^2 (only min and max matter: the LMI is affine in lambda).
    sn : float
        Nondimensional decay rate.

    Returns
    -------
    K1n : ndarray (2, 4) or None
        Nondimensional gain on ``[x, y, x'/n, y'/n]`` (accelerations in units of n^2).
    info : dict
    """
    solver_options = check_solver_options(solver_options)
    cp = _cvxpy()
    Q = cp.Variable((4, 4), symmetric=True)
    Y = cp.Variable((2, 4))
    t = cp.Variable()
    lam_nd = np.asarray(lam_nd, float)
    cons = [Q >> np.eye(4), cp.bmat([[t * np.eye(2), Y], [Y.T, np.eye(4)]]) >> 0]
    for lam in {float(lam_nd.min()), float(lam_nd.max())}:
        A = modal_block(lam, 1.0)
        cons.append(A @ Q + Q @ A.T + BLOCK_B @ Y + Y.T @ BLOCK_B.T + 2 * sn * Q << 0)
    prob = cp.Problem(cp.Minimize(t), cons)
    status, info = _solve(prob, solver, **(solver_options or {}))
    info["objective"] = float(prob.value) if status == "optimal" else None
    if status != "optimal" or Q.value is None:
        return None, info
    Qv = 0.5 * (Q.value + Q.value.T)
    return np.linalg.solve(Qv, Y.value.T).T, info


def lqr_comparison(An, Bn, rho=1.0):
    """python-control's LQR on the nondimensional model (Q = I, R = rho^2 I).

    Returns
    -------
    dict
        ``K`` (nondimensional, u = K x), ``abscissa_nd``, ``gain_norm_nd``.
    """
    import control
    m, k = Bn.shape
    Kl, _, _ = control.lqr(An, Bn, np.eye(m), rho**2 * np.eye(k))
    Kl = -np.asarray(Kl)
    return {"K": Kl, "abscissa_nd": float(np.linalg.eigvals(An + Bn @ Kl).real.max()),
            "gain_norm_nd": float(np.linalg.norm(Kl, 2))}
