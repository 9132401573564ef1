"""QP back ends of the MPC: osqp's own API (``update``/``warm_start``) or CasADi's conic
interface to the same OSQP. Both return a :class:`QPResult` whose ``status`` is one word
of :data:`STATUSES`.

Why osqp's API is the default
-----------------------------
Measured by ``python -m benchmarks.run mpc`` (docs/mpc.md): the per-step cost of a
re-solve is dominated by what happens outside OSQP's iterations; osqp's ``update``
changes only the vectors ``q``, ``l``, ``u`` and keeps the factorization, whereas the
CasADi conic call passes the whole problem data on every call and re-runs OSQP's setup
(scaling and factorization). ``solver="casadi"`` stays available as a cross-check.
"""

from dataclasses import dataclass
import time

import numpy as np

from .._validate import integer_value, options_dict, shown
from ..exceptions import InputError
from ..status import SolveStatus, from_solver

#: Solver status vocabulary of the MPC log: the words of
#: :class:`momex_opt.status.SolveStatus`, the one vocabulary of every momex_opt optimizer.
STATUSES = tuple(st.value for st in SolveStatus)

#: OSQP settings of the MPC unless ``solver_options`` overrides them.
DEFAULT_OSQP_OPTIONS = {"eps_abs": 1e-7, "eps_rel": 1e-4, "max_iter": 4000,
                        "verbose": False, "warm_starting": True, "check_termination": 5}
#: Unless ``solver_options`` sets ``eps_abs``, each solve uses ``eps_abs = ABS_TOL_FACTOR
#: * max(|x0|, |x_ref|, ABS_TOL_FLOOR)`` (scaled, infinity norm): the scaled variables
#: of a station-keeping QP are small (deviations of cm against a length scale of
#: 100 m: 1e-4), so a fixed absolute tolerance would be either loose at the start or
#: needlessly tight later; this keeps the termination relative to the problem's size.
ABS_TOL_FACTOR = 1e-3
ABS_TOL_FLOOR = 1e-6


#: The OSQP settings ``solver_options`` may set, as ``name: (type, rule, test)``: type
#: ``"int"`` (an integer, not a bool), ``"float"`` (a finite real, not a bool) or
#: ``"bool"``; ``test`` is the range. OSQP's own checks are stricter in places but raise
#: its own errors, or only print; these are checked in ``MPCController.__init__``.
#: Largest integer setting: OSQP (and CasADi's osqp interface) hold them in a C int.
C_INT_MAX = 2**31 - 1
#: Largest ``max_iter``: one QP per control step; 2**31 - 1 with eps = 1e-300 never
#: returned (red team). OSQP's own default is 4000.
MAX_QP_ITER = 1_000_000

OSQP_SETTINGS = {
    "max_iter": ("int", f"in 1..{MAX_QP_ITER} (one QP a control step)",
                 lambda v: 1 <= v <= MAX_QP_ITER),
    "eps_abs": ("float", ">= 0 (eps_abs and eps_rel not both 0)", lambda v: v >= 0),
    "eps_rel": ("float", ">= 0 (eps_abs and eps_rel not both 0)", lambda v: v >= 0),
    "eps_prim_inf": ("float", "> 0", lambda v: v > 0),
    "eps_dual_inf": ("float", "> 0", lambda v: v > 0),
    "rho": ("float", "> 0", lambda v: v > 0),
    "sigma": ("float", "> 0", lambda v: v > 0),
    "alpha": ("float", "in (0, 2)", lambda v: 0 < v < 2),
    "delta": ("float", "> 0", lambda v: v > 0),
    "scaling": ("int", ">= 0 (iterations; 0 = off)", lambda v: v >= 0),
    "adaptive_rho": ("bool", "true or false", None),
    "adaptive_rho_interval": ("int", ">= 0 (0 = automatic)", lambda v: v >= 0),
    "adaptive_rho_tolerance": ("float", ">= 1", lambda v: v >= 1),
    "adaptive_rho_fraction": ("float", "in (0, 1]", lambda v: 0 < v <= 1),
    "polishing": ("bool", "true or false", None),
    "polish_refine_iter": ("int", ">= 0", lambda v: v >= 0),
    "verbose": ("bool", "true or false", None),
    "scaled_termination": ("bool", "true or false", None),
    "check_termination": ("int", ">= 0 (0 = only at max_iter)", lambda v: v >= 0),
    "check_dualgap": ("bool", "true or false", None),
    "warm_starting": ("bool", "true or false", None),
    "time_limit": ("float", "> 0 (s)", lambda v: v > 0),
}
#: Settings CasADi's osqp interface does not recognise (``solver="casadi"``); it warm
#: starts through its own options, so ``warm_starting`` is accepted and ignored there.
CASADI_UNSUPPORTED = ("time_limit", "check_dualgap", "adaptive_rho_fraction")


def check_solver_options(options, solver="osqp"):
    """Validate ``solver_options`` against :data:`OSQP_SETTINGS` (and, for
    ``solver="casadi"``, :data:`CASADI_UNSUPPORTED`); returns a new dict.

    Raises
    ------
    InputError
        ``field="solver_options"``, naming the key, the value and the rule.
    """
    field = "solver_options"
    options = options_dict(options, "OSQP settings", field)
    out = {}
    for key, value in options.items():
        if key not in OSQP_SETTINGS:
            raise InputError(f"solver_options[{key!r}]: not a known OSQP setting; known: "
                             f"{', '.join(sorted(OSQP_SETTINGS))}", field=field)
        if solver == "casadi" and key in CASADI_UNSUPPORTED:
            raise InputError(f"solver_options[{key!r}]: not an option of CasADi's osqp "
                             f"interface (solver='casadi'); use solver='osqp'", field=field)
        kind, rule, test = OSQP_SETTINGS[key]
        is_bool = isinstance(value, (bool, np.bool_))
        if kind == "bool":
            ok = is_bool
        elif kind == "int":
            iv = integer_value(value)
            ok = iv is not None and test(iv)
            if ok and iv > C_INT_MAX:
                raise InputError(f"solver_options[{key!r}] = {shown(value)!r}: must be at most "
                                 f"{C_INT_MAX} (OSQP stores it in a C int)", field=field)
        else:
            ok = isinstance(value, (int, float, np.integer, np.floating)) and not is_bool
            if ok:
                try:              # an int too large for a float: refused, not a TypeError
                    fv = float(value)
                except OverflowError:
                    ok = False
            ok = ok and bool(np.isfinite(fv)) and test(value)
        if not ok:
            what = {"int": "an integer", "float": "a finite number", "bool": "a bool"}[kind]
            raise InputError(f"solver_options[{key!r}] = {shown(value)!r}: must be {what}, {rule}",
                             field=field)
        out[key] = bool(value) if kind == "bool" else (iv if kind == "int"
                                                       else float(value))
    merged = dict(DEFAULT_OSQP_OPTIONS, **out)
    if merged["eps_abs"] == 0 and merged["eps_rel"] == 0:
        raise InputError("solver_options: eps_abs = eps_rel = 0: OSQP cannot terminate; "
                         "at least one tolerance must be > 0", field=field)
    return out


def osqp_status(text):
    """OSQP's status string -> a word of :data:`STATUSES` (unknown text -> ``"unknown"``)."""
    return from_solver("osqp", text).value


@dataclass
class QPResult:
    """One QP solve.

    Attributes
    ----------
    status : str
        One of :data:`STATUSES`.
    w : ndarray, shape (nw,) or None
        Primal solution (scaled units).
    y : ndarray, shape (nc,) or None
        Constraint multipliers.
    iterations : int or None
        Solver iterations; None when the back end does not report them (CasADi's
        osqp interface).
    objective : float
        ``1/2 w' P w + q' w`` of the scaled QP (NaN if no solution).
    solve_time : float
        Wall time of the update and solve, s.
    message : str
    """

    status: str
    w: object
    y: object
    iterations: object
    objective: float
    solve_time: float
    message: str = ""

    @property
    def success(self):
        return self.status == "solved"


def check_data(q, l, u, w0=None, y0=None):
    """Why the QP data cannot be solved, or None: every vector finite (``l``, ``u`` may
    hold the +-``INF`` of :mod:`~momex_opt.mpc.qp`, which are finite numbers) and
    ``l <= u``.

    osqp 1.x's ``update`` prints an error and returns nothing on invalid data (it does
    not raise), keeping the previous data, so a solve after it would re-solve the last
    QP; the data is therefore checked here first.
    """
    for name, v in (("q", q), ("l", l), ("u", u), ("warm-start x", w0),
                    ("warm-start y", y0)):
        if v is not None and not np.isfinite(v).all():
            k = int(np.flatnonzero(~np.isfinite(v))[0])
            return f"QP data {name}[{k}] = {v[k]!r} is not finite"
    bad = np.flatnonzero(l > u)
    if bad.size:
        k = int(bad[0])
        return f"QP bounds l[{k}] = {l[k]!r} > u[{k}] = {u[k]!r}"
    return None


def _refused(message, t0):
    return QPResult("numerical_error", None, None, 0, float("nan"),
                    time.perf_counter() - t0, message)


class OSQPBackend:
    """osqp's own API: set up once, then ``update(q, l, u)``, ``warm_start``, ``solve``."""

    name = "osqp"

    def __init__(self, qp, options):
        import osqp

        self.qp = qp
        self.options = dict(DEFAULT_OSQP_OPTIONS, **(options or {}))
        self.solver = osqp.OSQP()
        self.solver.setup(qp.P_upper(), qp.q0, qp.C.tocsc(), qp.l0, qp.u0, **self.options)

    def solve(self, q, l, u, w0=None, y0=None, eps_abs=None):
        t0 = time.perf_counter()
        why = check_data(q, l, u, w0, y0)
        if why is None and eps_abs is not None and not (np.isfinite(eps_abs) and eps_abs >= 0):
            why = f"absolute tolerance eps_abs = {eps_abs!r} is not finite and >= 0"
        if why is not None:
            return _refused(why, t0)
        try:
            if eps_abs is not None:
                self.solver.update_settings(eps_abs=eps_abs)
            code = self.solver.update(q=q, l=l, u=u)
            if isinstance(code, (int, np.integer)) and code != 0:
                return _refused(f"osqp update() returned error code {int(code)}", t0)
            if w0 is not None:
                if y0 is None:
                    self.solver.warm_start(x=w0)
                else:
                    self.solver.warm_start(x=w0, y=y0)
            res = self.solver.solve(raise_error=False)
        except Exception as exc:  # osqp's own errors (e.g. a setting it refuses)
            return QPResult("numerical_error", None, None, 0, float("nan"), time.perf_counter() - t0,
                            f"{type(exc).__name__}: {exc}")
        elapsed = time.perf_counter() - t0
        status = osqp_status(res.info.status)
        ok = status in ("solved", "solved_inaccurate", "max_iter")
        return QPResult(status, np.array(res.x) if ok else None,
                        np.array(res.y) if ok else None, int(res.info.iter),
                        float(res.info.obj_val) if status == "solved" else float("nan"),
                        elapsed, str(res.info.status))


class CasadiBackend:
    """CasADi's conic interface (plugin ``osqp``): the same QP through ``casadi.conic``."""

    name = "casadi"

    def __init__(self, qp, options):
        import casadi as ca

        self.qp = qp
        self.ca = ca
        osqp_opts = dict(DEFAULT_OSQP_OPTIONS, **(options or {}))
        for key in ("warm_starting", "warm_start"):
            osqp_opts.pop(key, None)
        osqp_opts["verbose"] = False
        self.P = ca.DM(qp.P)
        self.C = ca.DM(qp.C)
        self.solver = ca.conic("mpc_qp", "osqp", {"h": self.P.sparsity(),
                                                  "a": self.C.sparsity()},
                               {"osqp": osqp_opts, "error_on_fail": False,
                                "warm_start_primal": True, "warm_start_dual": True,
                                "verbose": False, "print_time": False})

    def solve(self, q, l, u, w0=None, y0=None, eps_abs=None):
        t0 = time.perf_counter()
        why = check_data(q, l, u, w0, y0)
        if why is not None:
            return _refused(why, t0)
        args = dict(h=self.P, g=q, a=self.C, lba=np.maximum(l, -1e20),
                    uba=np.minimum(u, 1e20))
        if w0 is not None:
            args["x0"] = w0
        if y0 is not None:
            args["lam_a0"] = y0
        try:
            sol = self.solver(**args)
        except RuntimeError as exc:
            return QPResult("numerical_error", None, None, 0, float("nan"), time.perf_counter() - t0,
                            str(exc))
        elapsed = time.perf_counter() - t0
        stats = self.solver.stats()
        status = osqp_status(stats.get("return_status", ""))
        if stats.get("success") and status == "unknown":
            status = "solved"
        ok = status in ("solved", "solved_inaccurate", "max_iter")
        return QPResult(status, np.array(sol["x"]).ravel() if ok else None,
                        np.array(sol["lam_a"]).ravel() if ok else None,
                        _casadi_iterations(stats),
                        float(sol["cost"]) if status == "solved" else float("nan"), elapsed,
                        str(stats.get("return_status", "")))


def _casadi_iterations(stats):
    """CasADi's osqp interface reports ``iter_count = -1`` (no count): None then."""
    it = stats.get("iter_count")
    return int(it) if it is not None and it >= 0 else None


BACKENDS = {"osqp": OSQPBackend, "casadi": CasadiBackend}
