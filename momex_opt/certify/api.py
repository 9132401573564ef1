"""User-facing entry points: certify, certify_model, certify_robust, synthesize_gains.

Failure policy (as in :mod:`momex_opt.exceptions`): bad input (shapes, signs, an
unknown or missing solver, a model no gain can stabilize) raises an
:class:`~momex_opt.exceptions.InputError` subclass before any solver runs; when no
certificate exists or the solver's answer fails :meth:`Certificate.verify`,
:class:`~momex_opt.certify.NotCertifiable` (a :class:`SolveFailed`) is raised with the
failed attempt in ``.result`` (``check=False`` returns it instead, ``success=False``).
"""

import dataclasses
import time

import numpy as np

from .._validate import boolean, gain, real_array, real_scalar, shown
from ..exceptions import CertificateError, DimensionError, InputError, NotCertifiable
from ..formation import Equilibrium
from ..linear import check_along_track, coupling_eigenvalues, inplane_matrices
from . import lmi
from .certificate import Certificate, model_hash
from .modal import modal_certificate, pd_modal_certificate
from .models import pd_gain_matrix, satellite_major_permutation
from .scaling import Scaling

METHODS = ("auto", "modal", "lmi")


def _check_eq(eq, name="equilibrium"):
    if not isinstance(eq, Equilibrium):
        raise InputError(f"{name} = {shown(eq)!r}: must be an Equilibrium", field=name)


#: largest nondimensional PD gain accepted, ``kp / n^2`` and ``kd / n``: far above any
#: physical gain (stiff chains use ~1e8), low enough that the closed loop, its
#: balancing and the LMI products stay finite in double precision
MAX_GAIN_ND = 1e100


def _check_name(name):
    if name is not None and not isinstance(name, str):
        raise InputError(f"name = {shown(name)!r}: must be a str or None (the problem name stored "
                         f"in the certificate)", field="name")


def _check_gain_size(eq, kp, kd):
    n = eq.n
    for field, g, scale, unit in (("kp", kp, n**2, "n^2"), ("kd", kd, n, "n")):
        top = float(np.max(np.abs(g)))
        if not top / scale <= MAX_GAIN_ND:
            raise InputError(f"{field} = {top!r}: above {MAX_GAIN_ND:g} {unit} (n = {n:.6g} "
                             f"rad/s): the closed loop would overflow the certificate's "
                             f"numerics", field=field)


def _numerics_failed(err, m, k, lyap, problem, check):
    """NotCertifiable for a model whose numbers defeat numpy's linear algebra."""
    msg = (f"the numbers of the model defeat the numerical linear algebra "
           f"({type(err).__name__}: {err}): entries near the overflow or subnormal range; "
           f"rescale the model (e.g. SI units with entries of moderate size)")
    c = Certificate(kind="lyapunov" if lyap else "exponential", form="dense", decay_rate=0.0,
                    P=np.zeros((m, m)), K=np.zeros((k, m)), status="not_certifiable",
                    success=False, message=msg, problem=problem)
    if check:
        raise NotCertifiable(msg, result=c)
    return c


def _problem(eq, name=None):
    d = eq.to_dict()
    d.pop("max_residual_N", None)
    if name:
        d["name"] = name
    return d


def _rate(decay_rate):
    if decay_rate is None:
        return None
    return real_scalar("decay_rate", decay_rate, positive=True)


def certify(equilibrium, kp, kd=0.0, decay_rate=None, along_track="absolute", method="auto",
            solver=None, check=True, name=None, solver_options=None):
    """Certify the PD-stabilized in-plane motion of a formation.

    Parameters
    ----------
    equilibrium : Equilibrium
    kp : float or array_like, shape (N,)
        Proportional gain, 1/s^2 (uniform or per satellite).
    kd : float or array_like, shape (N,)
        Derivative gain, 1/s (>= 0). ``kd = 0`` gives at best marginal stability: the
        certificate is then of kind ``"lyapunov"`` (a non-strict LMI, no decay rate).
    decay_rate : float, optional
        sigma to certify, 1/s (> 0). Default: the largest certifiable rate found by the
        search of :mod:`~momex_opt.certify.lmi` (compare with ``spectral_abscissa``).
    along_track : {"absolute", "relative"}
        ``"relative"`` leaves each chain's along-track drift uncontrolled, so the full
        state has no certificate: refused with :class:`NotCertifiable`.
    method : {"auto", "modal", "lmi"}
        ``"modal"``: uniform gains only, N 4 x 4 blocks solved in numpy (any N).
        ``"lmi"``: dense LMI on the 4N-state model. ``"auto"``: modal when the gains
        are uniform, else lmi.
    solver : str, optional
        For the LMI route: a cvxpy conic solver ("CLARABEL", "SCS"), or
        "BARTELS_STEWART", the closed-form minimizer of the same analysis LMI for one
        model with kd > 0 (see :mod:`momex_opt.certify.lmi`). Default: BARTELS_STEWART
        when kd > 0, else CLARABEL up to 60 states and SCS above.
    check : bool
        Raise on failure (default) or return the failed attempt.
    name : str, optional
        Problem name stored in the certificate.
    solver_options : dict, optional
        Passed to ``cvxpy.Problem.solve`` for the conic solver (e.g.
        ``{"time_limit_secs": 10}`` for SCS, ``{"max_iter": 100}``); numbers finite,
        integers in 0..2**31 - 1 (:func:`~momex_opt.certify.lmi.check_solver_options`).

    Returns
    -------
    Certificate
        Verified (``verify()`` has passed; margins filled).

    Raises
    ------
    InputError, DimensionError
        Bad equilibrium, gain shapes, negative kd, ``kp / n^2`` or ``kd / n`` above
        :data:`MAX_GAIN_ND`, ``name`` not a str or None, unknown method or solver.
    NotCertifiable
        No certificate exists (e.g. kp below :func:`~momex_opt.critical_gain`) or none
        verified.

    References
    ----------
    Eq. (28)-(38) for the PD law and the paper's gain bounds.
    """
    _check_eq(equilibrium)
    _check_name(name)
    eq = equilibrium
    N = eq.nsats
    kp = gain("kp", kp, N)
    kd = gain("kd", kd, N, nonnegative=True)
    _check_gain_size(eq, kp, kd)
    check_along_track(along_track)
    if method not in METHODS:
        raise InputError(f"method = {shown(method)!r}: must be one of {METHODS}", field="method")
    decay_rate = _rate(decay_rate)
    solver_options = lmi.check_solver_options(solver_options)
    lyap = bool(np.all(kd == 0))
    if lyap and decay_rate is not None:
        raise InputError("decay_rate given with kd = 0: an undamped loop has no decay rate "
                         "(at best Lyapunov stability); give kd > 0", field="decay_rate")
    if not lyap and np.any(kd == 0):
        raise InputError("kd is zero on some satellites and not others: give kd > 0 on every "
                         "satellite for an exponential certificate, or kd = 0 on all for a "
                         "Lyapunov one", field="kd")
    uniform = np.ptp(kp) == 0 and np.ptp(kd) == 0 and along_track == "absolute"
    if method == "modal" and not uniform:
        raise InputError("method='modal' needs uniform kp and kd with along_track='absolute'",
                         field="method")
    problem = _problem(eq, name)
    if along_track == "relative":
        msg = ("along_track='relative' leaves each chain's along-track position uncontrolled "
               "(a neutral drift mode), so no certificate of the full in-plane state exists; "
               "use along_track='absolute'")
        c = Certificate(kind="lyapunov" if lyap else "exponential", form="dense", decay_rate=0.0,
                        P=np.zeros((4 * N, 4 * N)), K=np.zeros((2 * N, 4 * N)),
                        status="not_certifiable", success=False, message=msg, problem=problem)
        if check:
            raise NotCertifiable(msg, result=c)
        return c
    if uniform and method in ("auto", "modal"):
        if solver is not None:   # the modal route needs none; still refuse a bad name
            lmi.check_solver(solver, 4 * N, allow_closed_form=True)
        try:
            return pd_modal_certificate(eq, float(kp[0]), float(kd[0]), decay_rate, problem)
        except NotCertifiable as e:
            if check:
                raise
            return e.result
    if solver is None and not lyap:
        solver = lmi.BARTELS_STEWART
    A, B = inplane_matrices(eq, 0.0, 0.0)
    K = pd_gain_matrix(kp, kd)
    gains = {"type": "pd", "kp": kp.tolist(), "kd": kd.tolist(), "along_track": along_track}
    return lmi.certify_dense([A], [B], K, Scaling.for_equilibrium(eq), decay_rate, lyap, solver,
                         gains=gains, problem=problem, check=check,
                         solver_options=solver_options)


def certify_model(A, B, K, decay_rate=None, lyapunov=False, solver=None, scaling="auto",
                  check=True, solver_options=None):
    """Certify users' own matrices: x' = (A + B K) x (or a polytope of (A_i, B_i)).

    Parameters
    ----------
    A : array_like (m, m), or list of them (robust: one P for all vertices)
        Open-loop state matrix, SI (1/s, 1/s^2 ...).
    B : array_like (m, k), or list matching A
    K : array_like (k, m)
        Gain, u = K x.
    decay_rate : float, optional
        sigma, 1/s; default the largest certifiable found.
    lyapunov : bool
        Certify marginal stability with the non-strict LMI ``A^T P + P A <= 0`` (then
        ``decay_rate`` must not be given).
    solver : str, optional
        cvxpy conic solver, or BARTELS_STEWART (one model, exponential). Default:
        BARTELS_STEWART for one model and an exponential certificate (the exact
        minimizer of the same LMI, see :mod:`~momex_opt.certify.lmi`), else CLARABEL.
    solver_options : dict, optional
        Passed to ``cvxpy.Problem.solve`` for the conic solver (e.g.
        ``{"time_limit_secs": 10}`` for SCS, ``{"max_iter": 100}``); numbers finite,
        integers in 0..2**31 - 1 (:func:`~momex_opt.certify.lmi.check_solver_options`).
    scaling : "auto", "none" or Scaling
        "auto" balances A + B K (``Scaling.for_matrices``); "none" solves the raw
        problem (for comparison only).
    check : bool

    Returns
    -------
    Certificate

    Raises
    ------
    DimensionError
        Non-square A, mismatched A/B/K.
    InputError
        Complex, boolean, non-finite or non-numeric A, B or K; an empty model (0
        states); ``lyapunov`` not a bool; ``decay_rate`` with ``lyapunov=True``.
    NotCertifiable
        No certificate found, or the model's numbers defeat numpy's linear algebra
        (entries near the overflow or subnormal range).
    """
    As = list(A) if isinstance(A, (list, tuple)) else [A]
    Bs = list(B) if isinstance(B, (list, tuple)) else [B] * len(As)
    if len(Bs) != len(As):
        raise InputError(f"{len(As)} A vertices but {len(Bs)} B vertices", field="B")
    if K is None:
        raise InputError("K is required (use zeros for an open-loop certificate)", field="K")
    # real, finite numbers only: a complex model is not certified by its real part
    As = [_real_matrix("A", a) for a in As]
    Bs = [_real_matrix("B", b) for b in Bs]
    As, Bs, K = lmi._check_models(As, Bs, _real_matrix("K", K))
    if As[0].size == 0:
        raise InputError(f"A has shape {As[0].shape}: an empty model (a model needs at least "
                         f"one state)", field="A")
    lyapunov = boolean("lyapunov", lyapunov)
    decay_rate = _rate(decay_rate)
    solver_options = lmi.check_solver_options(solver_options)
    if lyapunov and decay_rate is not None:
        raise InputError(f"decay_rate = {decay_rate!r} with lyapunov=True: a Lyapunov "
                         f"(marginal) certificate states no decay rate; drop decay_rate or "
                         f"set lyapunov=False", field="decay_rate")
    if solver is None and len(As) == 1 and not lyapunov:
        solver = lmi.BARTELS_STEWART   # the exact minimizer of the one-model LMI, as certify()
    if isinstance(scaling, Scaling):
        sc = scaling
    elif scaling == "auto":
        with np.errstate(over="ignore", invalid="ignore", under="ignore"):
            Am = sum(A + B @ K for A, B in zip(As, Bs)) / len(As)
        if not np.all(np.isfinite(Am)):
            return _numerics_failed(FloatingPointError("A + B K overflows"), K.shape[1],
                                    K.shape[0], lyapunov, None, check)
        try:
            with np.errstate(over="ignore", invalid="ignore", under="ignore",
                             divide="ignore"):
                sc = Scaling.for_matrices(Am)
            if not (np.isfinite(sc.t0) and sc.t0 > 0 and np.all(np.isfinite(sc.d))
                    and np.all(sc.d > 0)):
                raise FloatingPointError(f"the balancing scaling is not finite "
                                         f"(t0 = {sc.t0!r})")
        except (np.linalg.LinAlgError, FloatingPointError, OverflowError, ValueError) as e:
            return _numerics_failed(e, K.shape[1], K.shape[0], lyapunov, None, check)
    elif scaling == "none":
        sc = Scaling.identity(As[0].shape[0])
    else:
        raise InputError(f"scaling = {shown(scaling)!r}: must be 'auto', 'none' or a Scaling",
                         field="scaling")
    try:
        return lmi.certify_dense(As, Bs, K, sc, decay_rate, bool(lyapunov), solver,
                                 check=check, solver_options=solver_options)
    except (np.linalg.LinAlgError, FloatingPointError, OverflowError) as e:
        return _numerics_failed(e, K.shape[1], K.shape[0], lyapunov, None, check)


def _real_matrix(name, x):
    """``x`` as a real float array (complex, boolean and string entries refused)."""
    try:
        return real_array(name, x)
    except InputError as e:
        if "must be finite" not in str(e):
            raise
        raise InputError(f"{name} has non-finite entries ({e})", field=name) from None


def certify_robust(equilibria, kp, kd, decay_rate=None, solver=None, check=True,
                   solver_options=None):
    """One Lyapunov matrix for several frozen models (a polytope from its vertices).

    Build the vertices with e.g. masses at their bounds, separations along a
    reconfiguration, or orbit radii; all need the same N. See the caveats on the
    convex hull and on time variation in :mod:`momex_opt.certify.lmi`: the
    certificate covers ``x' = A(t) x`` for ``A(t)`` anywhere in the hull of the
    vertex matrices, even varying fast, but not models outside the hull nor the forcing
    terms of a moving equilibrium; no rate-bounded variant is offered.

    Parameters
    ----------
    equilibria : sequence of Equilibrium
    kp, kd : float or array_like (N,)
        PD gains (1/s^2, 1/s); kd > 0.
    decay_rate : float, optional
        1/s; default the largest certifiable.
    solver : str, optional
        cvxpy conic solver (default CLARABEL).
    check : bool
        Raise on failure (default) or return the failed attempt.
    solver_options : dict, optional
        Passed to ``cvxpy.Problem.solve`` (rules:
        :func:`~momex_opt.certify.lmi.check_solver_options`).

    Returns
    -------
    Certificate
        Dense, with one model per vertex; the scaling uses the first vertex's n and the
        largest formation length.
    """
    eqs = list(equilibria)
    if not eqs:
        raise InputError("equilibria is empty", field="equilibria")
    for k, e in enumerate(eqs):
        _check_eq(e, f"equilibria[{k}]")
    N = eqs[0].nsats
    if any(e.nsats != N for e in eqs):
        raise InputError("all vertex equilibria need the same number of satellites",
                         field="equilibria")
    kp = gain("kp", kp, N)
    kd = gain("kd", kd, N, nonnegative=True)
    if np.any(kd == 0):
        raise InputError("robust certificates are exponential: kd must be > 0", field="kd")
    for e in eqs:
        _check_gain_size(e, kp, kd)
    solver_options = lmi.check_solver_options(solver_options)
    mats = [inplane_matrices(e, 0.0, 0.0) for e in eqs]
    sc = Scaling.for_equilibrium(eqs[0], max(e.length_scale for e in eqs))
    gains = {"type": "pd", "kp": kp.tolist(), "kd": kd.tolist(), "along_track": "absolute"}
    problem = {"vertices": [_problem(e) for e in eqs]}
    return lmi.certify_dense([a for a, _ in mats], [b for _, b in mats], pd_gain_matrix(kp, kd), sc,
                         _rate(decay_rate), False, solver, gains=gains, problem=problem,
                         check=check, solver_options=solver_options)


def synthesize_gains(model, decay_rate, structure="uniform", objective="gain",
                     disturbance=None, control_weight=1.0, solver=None, check=True,
                     solver_options=None):
    """State-feedback gains from LMIs (Q > 0, Y = K Q), returned with their certificate.

    Parameters
    ----------
    model : Equilibrium or tuple (A, B)
        A formation (its in-plane model, SI) or users' own matrices (SI).
    decay_rate : float
        Required closed-loop decay rate sigma, 1/s (> 0). The certificate is issued at
        ``0.98 sigma`` (strict margin) and verified.
    structure : {"uniform", "decentralized", "full"}
        ``"uniform"`` (formations): one 2 x 4 gain that every satellite applies to its
        own ``[dx, dy, dx', dy']``; 4 x 4 LMIs at the extreme coupling eigenvalues
        (fast for any N; certificate by modal blocks). ``"decentralized"``: each
        satellite its own 2 x 4 gain on its own state (block-diagonal Q, Y).
        ``"full"``: unstructured K.
    objective : {"gain", "h2", "hinf"}
        Minimize a bound on ||K|| (nondimensional), or the H2 / H-infinity norm from a
        disturbance acceleration input (J2-like) to z = [x; rho u] (nondimensional).
        ``"uniform"`` supports ``"gain"`` only.
    disturbance : array_like (m, kw), optional
        Disturbance input matrix, SI (default: B, accelerations on every satellite axis).
    control_weight : float
        rho in z = [x; rho u] (nondimensional).
    solver : str, optional
        cvxpy conic solver (default CLARABEL).
    solver_options : dict, optional
        Passed to ``cvxpy.Problem.solve`` for the conic solver (e.g.
        ``{"time_limit_secs": 10}`` for SCS, ``{"max_iter": 100}``); numbers finite,
        integers in 0..2**31 - 1 (:func:`~momex_opt.certify.lmi.check_solver_options`).
    check : bool

    Returns
    -------
    Certificate
        ``K`` holds the gain (SI, u = K x; for ``"uniform"`` the 2 x 4 per-satellite
        gain); ``stats`` holds the synthesis solve, the objective value and a
        comparison with python-control's LQR on the same nondimensional model.

    Raises
    ------
    DimensionError, InputError
        Bad shapes or options, missing solver.
    NotStabilizable
        An unstable mode (Re s >= -sigma) is uncontrollable: no gain exists.
    NotCertifiable
        The LMI is infeasible / inaccurate or the result fails verify().
    """
    sigma = real_scalar("decay_rate", decay_rate, positive=True)
    rho = real_scalar("control_weight", control_weight, positive=True)
    _check_synthesis_options(structure, objective)
    solver_options = lmi.check_solver_options(solver_options)
    A, B, eq, sc = _synthesis_model(model, structure)
    spec = _SynthesisSpec(sigma=sigma, rho=rho, structure=structure, objective=objective,
                          A=A, B=B, eq=eq, sc=sc, problem=_problem(eq) if eq else None,
                          Bw=_disturbance(disturbance, sc, A.shape[0]))
    if structure != "uniform":
        lmi._stabilizable(spec.An, spec.Bn, spec.sn)
    solver_name = lmi.check_solver(solver, 4 if structure == "uniform" else A.shape[0])
    t_start = time.perf_counter()
    solve = _synthesize_uniform if structure == "uniform" else _synthesize_dense
    try:
        cert, Kfull_n, info = solve(spec, solver_name, solver_options)
    except _Refused as e:
        return _synthesis_failed(spec, str(e), e.info, solver_name, check)
    stats = {"synthesis": info, "structure": structure, "objective": objective,
             "requested_decay_rate": sigma, "wall_time": time.perf_counter() - t_start,
             **_lqr_stats(spec, Kfull_n)}
    return dataclasses.replace(cert, stats=stats, message=(
        f"synthesized ({structure}, {objective}); certified decay rate "
        f"{cert.decay_rate:.6g} 1/s"))


class _Refused(Exception):
    """A synthesis step found no verified gain (message and solver info)."""

    def __init__(self, message, info):
        super().__init__(message)
        self.info = info


@dataclasses.dataclass(frozen=True)
class _SynthesisSpec:
    """What :func:`synthesize_gains` was asked, with the model in SI and solver units."""

    sigma: float
    rho: float
    structure: str
    objective: str
    A: np.ndarray
    B: np.ndarray
    eq: object
    sc: Scaling
    problem: dict
    Bw: np.ndarray

    @property
    def sn(self):
        return self.sc.rate(self.sigma)

    @property
    def An(self):
        return self.sc.A(self.A)

    @property
    def Bn(self):
        return self.sc.B(self.B)


def _check_synthesis_options(structure, objective):
    if structure not in ("uniform", "decentralized", "full"):
        raise InputError(f"structure = {shown(structure)!r}: must be 'uniform', 'decentralized' or "
                         f"'full'", field="structure")
    if objective not in ("gain", "h2", "hinf"):
        raise InputError(f"objective = {shown(objective)!r}: must be 'gain', 'h2' or 'hinf'",
                         field="objective")
    if structure == "uniform" and objective != "gain":
        raise InputError("structure='uniform' supports objective='gain' only; use "
                         "'decentralized' or 'full' for h2 / hinf", field="objective")


def _synthesis_model(model, structure):
    """(A, B, equilibrium or None, Scaling) of an Equilibrium or users' (A, B)."""
    if isinstance(model, Equilibrium):
        A, B = inplane_matrices(model, 0.0, 0.0)
        return A, B, model, Scaling.for_equilibrium(model)
    try:
        A, B = model
    except (TypeError, ValueError):
        raise InputError("model must be an Equilibrium or a tuple (A, B)",
                         field="model") from None
    # real, finite numbers first: np.asarray(float) overflows on a huge integer
    (A,), (B,), _ = lmi._check_models([_real_matrix("A", A)], [_real_matrix("B", B)], None)
    if structure != "full":
        raise InputError(f"structure = {structure!r} needs an Equilibrium; users' own "
                         f"matrices take structure='full'", field="structure")
    return A, B, None, Scaling.for_matrices(A, B)


def _disturbance(disturbance, sc, m):
    """Nondimensional disturbance input (default: Bn, accelerations on every axis)."""
    if disturbance is None:
        return None
    Bw = _real_matrix("disturbance", disturbance)
    if Bw.ndim != 2 or Bw.shape[0] != m:   # checked before scaling (no broadcast)
        raise DimensionError(f"disturbance has shape {np.shape(disturbance)}: expected "
                             f"({m}, kw)", field="disturbance")
    return sc.t0 * Bw * sc.su / sc.d[:, None]


def _synthesize_uniform(spec, solver_name, solver_options):
    """One 2 x 4 gain for every satellite, certified by modal blocks.

    Returns ``(cert, Kfull_n, info)``; raises :class:`_Refused` on failure.
    """
    eq, n = spec.eq, spec.eq.n
    lam = np.asarray(coupling_eigenvalues(eq)) / n**2
    K1n, info = lmi.synthesize_uniform(lam, spec.sn, solver_name, solver_options)
    if K1n is None:
        raise _Refused(f"uniform synthesis LMI: status {info['status']}", info)
    K1 = K1n * n**2 / np.array([1.0, 1.0, n, n])[None, :]
    try:
        cert = modal_certificate(eq, K1, lmi.CERT_RATE_FRACTION * spec.sigma,
                                 problem=spec.problem)
    except NotCertifiable as e:
        raise _Refused(f"synthesized gain did not verify: {e}", info) from None
    return cert, spec.sc.K(_block_to_full(K1, eq.nsats)), info


def _synthesize_dense(spec, solver_name, solver_options):
    """Full or decentralized gain from the dense LMI, certified with P = Q^-1.

    Returns ``(cert, Kn, info)``; raises :class:`_Refused` on failure.
    """
    Bw = spec.Bn if spec.Bw is None else spec.Bw
    Kn, Qn, info = lmi.synthesize_dense(spec.An, spec.Bn, spec.sn, spec.objective,
                                        spec.structure, Bw, spec.rho, solver_name,
                                        spec.eq.nsats if spec.eq else None, solver_options)
    if Kn is None:
        raise _Refused(f"synthesis LMI ({spec.structure}, {spec.objective}): status "
                       f"{info['status']}", info)
    sc, A, B = spec.sc, spec.A, spec.B
    K = sc.K_to_si(Kn)
    Pn = np.linalg.inv(Qn)
    models = [{"A": A, "B": B}]
    cert = Certificate(kind="exponential", form="dense",
                       decay_rate=lmi.CERT_RATE_FRACTION * spec.sigma,
                       P=sc.P_to_si(0.5 * (Pn + Pn.T)), K=K, models=models,
                       scaling=sc.to_dict(),
                       gains={"type": "matrix", "structure": spec.structure},
                       problem=spec.problem, model_hash=model_hash(models, None, spec.problem),
                       solver=solver_name, iterations=info["iterations"],
                       solve_time=info["solve_time"],
                       spectral_abscissa=float(np.linalg.eigvals(A + B @ K).real.max()))
    try:
        cert.verify()
    except CertificateError as e:
        raise _Refused(f"synthesized gain: optimal but the certificate check failed: {e}",
                       info) from None
    return cert, Kn, info


def _synthesis_failed(spec, msg, info, solver_name, check):
    c = Certificate(kind="exponential", form="dense", decay_rate=0.0, P=np.zeros((0, 0)),
                    K=np.zeros((0, 0)), status=info.get("status", "not_certifiable"),
                    success=False, message=msg, solver=solver_name, stats=info,
                    problem=spec.problem)
    if check:
        raise NotCertifiable(msg, result=c)
    return c


def _lqr_stats(spec, Kfull_n):
    """python-control's LQR on the same nondimensional model (up to 200 states)."""
    if spec.A.shape[0] > 200:
        return {}
    sc, An, Bn = spec.sc, spec.An, spec.Bn
    try:
        lq = lmi.lqr_comparison(An, Bn, spec.rho)
    except (np.linalg.LinAlgError, ValueError, ArithmeticError) as e:
        # a comparison only: the Riccati solver fails for extreme weights (control_weight
        # 1.8e19: R = 3.4e38 I), the certified gain stands
        return {"lqr_failed": f"{type(e).__name__}: {e}"}
    return {"lqr": {"abscissa": sc.rate_to_si(lq["abscissa_nd"]),
                    "gain_norm_nd": lq["gain_norm_nd"], "K": sc.K_to_si(lq["K"]).tolist()},
            "lmi_gain_norm_nd": float(np.linalg.norm(Kfull_n, 2)),
            "lmi_abscissa": float(np.linalg.eigvals(An + Bn @ Kfull_n).real.max()) / sc.t0}


def _block_to_full(K1, N):
    """Full (2N, 4N) gain in the state order of :mod:`momex_opt.linear` from a 2 x 4 block."""
    perm = satellite_major_permutation(N)
    Ks = np.kron(np.eye(N), np.asarray(K1, float))     # acts on x_sat = x[perm]
    K = np.zeros((2 * N, 4 * N))
    K[:, perm] = Ks
    return K


def full_gain(cert):
    """The (2N, 4N) gain matrix (SI, u = K x) of a certificate (expands a modal 2 x 4)."""
    if cert.form == "modal":
        return _block_to_full(cert.K, len(cert.modal["masses"]))
    return np.asarray(cert.K, float)


def min_certified_gain(equilibrium, kd, lo, hi, rtol=1e-3, method="lmi", solver=None):
    """Smallest uniform kp (1/s^2) in [lo, hi] that gets a verified certificate (bisection).

    Compare with :func:`~momex_opt.critical_gain`: the two must agree (the LMI route
    is exact for a single model). ``lo`` must be refused and ``hi`` certified.

    Parameters
    ----------
    equilibrium : Equilibrium
    kd : float
        Derivative gain, 1/s (> 0).
    lo, hi : float
        Bracket of kp, 1/s^2: finite, ``0 <= lo < hi <= MAX_GAIN_ND n^2``.
    rtol : float
        Relative width of the final bracket, in (0, 1).
    method, solver
        As in :func:`certify`.

    Returns
    -------
    float
        The smallest certified kp found, within ``rtol`` relative of the threshold.

    Raises
    ------
    InputError
        A rule above broken, ``lo`` certified or ``hi`` not.
    """
    kd = real_scalar("kd", kd, positive=True)
    _check_eq(equilibrium)
    lo = real_scalar("lo", lo, nonnegative=True)
    hi = real_scalar("hi", hi, positive=True)
    if not lo < hi:
        raise InputError(f"lo = {lo}, hi = {hi}: need lo < hi", field="hi")
    top = MAX_GAIN_ND * equilibrium.n**2
    if hi > top:
        raise InputError(f"hi = {hi}: above {MAX_GAIN_ND:g} n^2 = {top:.6g} 1/s^2, the largest "
                         f"gain certify() takes", field="hi")
    rtol = real_scalar("rtol", rtol, positive=True)
    if not rtol < 1:
        raise InputError(f"rtol = {rtol}: must be < 1 (relative width of the final bracket)",
                         field="rtol")

    def ok(kp):
        try:
            certify(equilibrium, kp, kd, method=method, solver=solver)
            return True
        except NotCertifiable:
            return False
    if ok(lo):
        raise InputError(f"lo = {lo}: already certified; lower it", field="lo")
    if not ok(hi):
        raise InputError(f"hi = {hi}: not certified; raise it", field="hi")
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        if ok(mid):
            hi = mid
        else:
            lo = mid
    return hi
