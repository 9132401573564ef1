"""Sequential convex programming for the reconfiguration problem.

Why not one NLP
---------------
With the exchange force free, ``alpha * r_ij/|r_ij|`` makes the dynamics bilinear and
the problem nonconvex; IPOPT on the exact multiple-shooting NLP stalls (issue 9). The
method here solves a sequence of convex subproblems instead, each an LP (thrust norm
``"axis"``) or an SOCP (``"l2"``):

* the interval maps ``x_{k+1} = F(x_k, u_k)`` (RK4, :mod:`momex_opt.ocp.models`) are
  linearized about the last accepted iterate, with CasADi Jacobians;
* **virtual controls** ``v_k = v+ - v-`` on every defect make each subproblem feasible;
  they carry an exact L1 penalty ``lambda``, so a converged point with ``v = 0`` is a
  point of the true problem (lambda is raised tenfold if a converged point still has
  ``v != 0``, up to a limit past which the run ends ``NOT_CONVERGED``, "locally
  infeasible": a stationary point of the infeasibility is not a proof);
* **distance constraints** are convex *restrictions*: ``e . (r_i - r_j) >= d`` with
  ``e`` the unit vector between the pair at the iterate (which implies
  ``|r_i - r_j| >= d``), and a satellite kept ``c`` behind the plane through the
  closest point of a beam with normal ``e`` (both beam ends behind the plane, which
  implies the distance to the whole segment is >= c). Each is exact at the iterate.
  They are imposed at both nodes of every interval with margins that bound the path
  between them (see ``_margins``: the constraint is *bounded* between nodes, not
  sampled), with an exact L1 penalty slack; the rows ask for 1.5 times the iterate's
  margin and the merit for 1 times the new point's (``_path_rows`` says why);
* an infinity-norm **trust region** on the (nondimensional) states and controls;
* **accept/reject** on the true merit ``J + lambda (sum |defects| + sum violations)``
  evaluated by integrating the exact model, with the ratio of actual to predicted
  decrease setting the trust radius.

Converged means (see :func:`run_scp`): every defect and distance violation below
``feas_tol``, and no objective decrease above ``tol (1 + |J|)`` left in the linearized
problem within a fixed certificate radius (all nondimensional). The KKT residuals of
that last subproblem (stationarity, complementarity, primal; recomputed in numpy from
its primal and dual solutions) are returned as the evidence of local optimality.

Subproblem matrices
-------------------
The sparsity of the dynamics rows comes from the CasADi Jacobians and is fixed; the
matrix is assembled once in CSC form and only its values are replaced each iteration.
The distance rows have a fixed sparsity too (every interval and pair, near activity
or not), so every subproblem of a run has the same shape.

Subproblem solver
-----------------
By default the LPs go to HiGHS's dual simplex through highspy, warm-started from the
basis of the previous subproblem (the frozen-stiffness warm start hands its basis to
the exact stage: same variables, same rows). Consecutive subproblems differ little,
so most re-solves take tens of simplex iterations instead of thousands; on the
two-craft case at 200 intervals this was 2.4x faster than Clarabel per run, and on the
Fig. 2 case 8x per subproblem (issue 9, measured). ``"clarabel"`` (interior point) and
``"highs"`` (HiGHS's interior point through scipy) remain available, and the ``"l2"``
thrust norm always uses Clarabel (second-order cones). An interior-point solution is
clipped to its bounds before use: it sits up to ~1e-9 outside them, which on the
thousands of penalty variables (weight lambda) misstated the model decrease by 100x
the convergence tolerance.
"""

import os
import time
import warnings
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import scipy.sparse as sp
from scipy.optimize import OptimizeWarning, linprog

from .._validate import integer_value, shown
from ..status import SolveStatus, from_solver
from .models import interval_function, rhs_function, substeps_for

#: Subproblem solvers: HiGHS dual simplex through highspy (LPs, warm-started; the
#: default), HiGHS interior point through scipy (LPs), Clarabel (LPs and SOCPs).
SUBSOLVERS = ("highs-simplex", "highs", "clarabel")
_HIGHS_METHOD = "highs-ipm"
#: Largest number of RK4 substeps per interval chosen automatically (memory, time).
MAX_SUBSTEPS = 200
#: Largest relative merit decrease at which an infeasible iterate whose step was not
#: accepted counts as stationary (the penalty is raised, at its limit the run ends
#: "locally infeasible"): the user's ``tol`` only tightens it.
INFEASIBLE_TOL = 1e-6
#: Largest ``max_iter``: a million subproblems is days of solving at a few ms each.
MAX_ITER_LIMIT = 1_000_000
#: Trust radius of the final optimality check (nondimensional: 0.1 % of the length scale).
CERTIFICATE_RADIUS = 1e-3
#: The distance rows ask for this multiple of the iterate's curvature margin (the merit
#: for 1x that of the new point; see ``_Transcription._path_rows``).
MARGIN_FACTOR = 1.5
#: Largest alpha step per interval in the rate rows (nondimensional): a larger
#: alpha_rate_max (1e300 N/s overflowed the rows to inf) is held at it, which no
#: subproblem can reach (alpha moves by at most the trust radius, <= 1e3, in each).
RATE_STEP_MAX = 1e15
#: Price (times the penalty lambda) of the slack that gives up the extra margin.
EXTRA_MARGIN_WEIGHT = 0.01
#: A step whose ratio of actual to predicted decrease is below this gets a
#: second-order correction (it would otherwise be rejected or cut the trust radius).
SOC_RATIO = 0.25
#: After a rejection the radius may not grow past the cut value again, until this many
#: consecutive steps at that cap were very successful (ratio > 0.9, step on the box).
CAP_RELEASE = 2
#: Threads of the CasADi maps that evaluate every interval at once (at most 8).
MAP_THREADS = max(1, min(os.cpu_count() or 1, 8))
_HIGHS_OPTIONS = {"presolve": True, "small_matrix_value": 1e-12}   # default 1e-9 drops real entries


@dataclass
class ScpOptions:
    """Settings of the SCP iteration (nondimensional units, see
    :class:`~momex_opt.ocp.models.Scaling`).

    Attributes
    ----------
    max_iter : int
        Largest number of subproblems solved (the final certificate solve included),
        1 to :data:`MAX_ITER_LIMIT` (1,000,000).
    tol : float
        Convergence: predicted decrease of the merit below ``tol * (1 + |J|)``; in
        (0, 1). The test that raises the penalty at an infeasible iterate uses
        ``min(tol, INFEASIBLE_TOL)``.
    feas_tol : float
        Largest defect and distance violation of a converged point.
    penalty : float
        Initial exact-penalty weight lambda on virtual controls and violations.
    penalty_max : float
        Largest lambda, at least ``penalty``; a point still infeasible there ends
        ``NOT_CONVERGED`` ("locally infeasible": not a proof).
    trust_radius : float
        Initial trust radius (infinity norm).
    trust_min : float
        Smallest trust radius before giving up (``NOT_CONVERGED``); below
        ``trust_radius``.
    subsolver : {"highs-simplex", "highs", "clarabel"}
        Solver of the LP subproblems: HiGHS dual simplex, warm-started (default),
        HiGHS interior point (scipy), or Clarabel ("l2" thrust always uses Clarabel:
        SOC cones).
    substeps : int or None
        RK4 substeps per interval, 1 to ``MAX_SUBSTEPS`` (200) (None:
        :func:`~momex_opt.ocp.models.substeps_for`).
    second_order : bool
        Try a second-order correction when a step's ratio of actual to predicted
        decrease is below ``SOC_RATIO`` (0.25; see :func:`run_scp`).
    """

    max_iter: int = 100
    tol: float = 1e-6
    feas_tol: float = 1e-8
    penalty: float = 1e2
    penalty_max: float = 1e9
    trust_radius: float = 1.0
    trust_min: float = 1e-10
    subsolver: str = "highs-simplex"
    substeps: object = None
    second_order: bool = True

    @classmethod
    def from_dict(cls, opts):
        from ..exceptions import InputError
        from collections.abc import Mapping
        if opts is not None and not isinstance(opts, Mapping):
            raise InputError(f"solver_options = {shown(opts)!r}: must be a dict of ScpOptions fields "
                             f"or None", field="solver_options")
        opts = dict(opts or {})
        known = set(cls.__dataclass_fields__)
        bad = sorted(set(opts) - known)
        if bad:
            raise InputError(f"solver_options has unknown key(s) {bad}: known are "
                             f"{sorted(known)}", field="solver_options")
        out = cls(**opts)
        if not isinstance(out.subsolver, str) or out.subsolver not in SUBSOLVERS:
            raise InputError(f"solver_options['subsolver'] = {shown(out.subsolver)!r}: must be one of "
                             f"{SUBSOLVERS}", field="solver_options")
        if out.subsolver == "highs-simplex":
            try:
                import highspy  # noqa: F401
            except ImportError:
                from ..exceptions import SolverNotAvailable
                raise SolverNotAvailable("solver_options['subsolver'] = 'highs-simplex' needs "
                                         "the highspy package (pip install highspy)",
                                         field="solver_options") from None
        if not isinstance(out.second_order, (bool, np.bool_)):
            raise InputError(f"solver_options['second_order'] = {shown(out.second_order)!r}: must be "
                             f"True or False", field="solver_options")
        out.second_order = bool(out.second_order)
        # numpy integers (a value read from an array) count as integers, as for
        # ``intervals``; they are stored as Python ints
        iv = integer_value(out.max_iter)
        if iv is None or iv < 1:
            raise InputError(f"solver_options['max_iter'] = {shown(out.max_iter)!r}: must be "
                             f"an integer >= 1", field="solver_options")
        if iv > MAX_ITER_LIMIT:
            raise InputError(f"solver_options['max_iter'] = {shown(out.max_iter)!r}: must be "
                             f"at most {MAX_ITER_LIMIT}", field="solver_options")
        out.max_iter = iv
        for name in ("tol", "feas_tol", "penalty", "penalty_max", "trust_radius", "trust_min"):
            v = getattr(out, name)
            # numpy numbers too (as for max_iter); an int too large for a float is refused
            # here, not by an OverflowError inside the iteration
            f = None
            if (isinstance(v, (int, float, np.integer, np.floating))
                    and not isinstance(v, (bool, np.bool_))):
                try:
                    f = float(v)
                except OverflowError:
                    f = None
            if f is None or not (f > 0 and np.isfinite(f)):
                raise InputError(f"solver_options['{name}'] = {shown(v)!r}: must be a finite "
                                 f"number > 0", field="solver_options")
            setattr(out, name, f)
        if out.tol >= 1.0:
            # J - J_lin <= tol (1 + |J|) holds at every feasible point once tol >= 1
            # (J_lin >= 0): every feasible iterate would pass as optimal
            raise InputError(f"solver_options['tol'] = {out.tol!r}: must be below 1 (a relative "
                             f"objective decrease of 1 or more accepts every feasible point as "
                             f"optimal)", field="solver_options")
        if out.penalty_max < out.penalty:
            raise InputError(f"solver_options['penalty_max'] = {out.penalty_max!r} is below "
                             f"penalty = {out.penalty!r}: must be >= penalty",
                             field="solver_options")
        if out.trust_min >= out.trust_radius:
            raise InputError(f"solver_options['trust_min'] = {out.trust_min!r}: must be below "
                             f"trust_radius = {out.trust_radius!r}", field="solver_options")
        if out.substeps is not None:
            # at most MAX_SUBSTEPS, the transcription's own limit (a larger value passed
            # here was refused later, as if the intervals had asked for it)
            iv = integer_value(out.substeps)
            if iv is None or not 1 <= iv <= MAX_SUBSTEPS:
                raise InputError(f"solver_options['substeps'] = {shown(out.substeps)!r}: must be None "
                                 f"or an integer in [1, {MAX_SUBSTEPS}]", field="solver_options")
            out.substeps = iv
        return out


@dataclass
class ScpResult:
    """Raw outcome of :func:`run_scp` (nondimensional; the API converts it)."""

    X: np.ndarray            # (K+1, nx)
    U: np.ndarray            # (K, nu)
    status: SolveStatus
    message: str
    iterations: int
    history: list = field(default_factory=list)
    kkt: dict = field(default_factory=dict)
    penalty: float = 0.0
    active: list = field(default_factory=list)


def check_substeps(problem, scaling, substeps=None):
    """RK4 substeps per interval of ``problem`` (``substeps``, or
    :func:`~momex_opt.ocp.models.substeps_for`), or :class:`InputError` naming
    ``intervals`` if that is more than :data:`MAX_SUBSTEPS` (too few, too long intervals).
    Called before any solver runs (:func:`~momex_opt.ocp.solve_reconfiguration`, the
    problem files), and by the transcription."""
    M = substeps or substeps_for(problem, scaling)
    if M > MAX_SUBSTEPS:
        from ..exceptions import InputError
        from .models import fastest_rate, fewest_intervals, plain_substeps
        from .problem import MAX_INTERVALS
        if substeps is None:
            need = fewest_intervals(problem, scaling, MAX_SUBSTEPS)
        else:
            need = int(np.ceil(problem.intervals * M / MAX_SUBSTEPS))
        fix = f"use at least {need} intervals"
        if need is None or need > MAX_INTERVALS:
            # no count the problem allows fits: say so, not a count it would refuse
            fix = (f"no allowed count of intervals (at most {MAX_INTERVALS}) is enough; "
                   f"shorten the manoeuvre")
        why = ""
        if substeps is None and plain_substeps(problem, scaling) <= MAX_SUBSTEPS:
            # the plain step alone would fit: the fast mode is the reason
            why = (f" (the formation's fastest mode at the start or target has rate "
                   f"{fastest_rate(problem) / problem.n:.3g} n, so the steps are shortened)")
        raise InputError(f"intervals = {problem.intervals}: each interval of {problem.dt:.4g} s "
                         f"would need {M} Runge-Kutta substeps (more than "
                         f"{MAX_SUBSTEPS}){why}; {fix}", field="intervals")
    return M


class _Transcription:
    """Fixed structure of the subproblems of one problem."""

    def __init__(self, problem, scaling, options):
        self.p = problem
        self.opt = options
        eq = problem.start
        self.N, self.L, self.K = eq.nsats, eq.nlinks, problem.intervals
        self.nx, self.nu = 6 * self.N, self.L + 3 * self.N
        self.axis = problem.thrust_norm == "axis"
        self.ns = 3 * self.N if self.axis else self.N
        self.dtau = problem.dt * scaling.n
        self.M = check_substeps(problem, scaling, options.substeps)
        f = rhs_function(problem, scaling)
        F = interval_function(f, self.dtau, self.M)
        x, u = ca.SX.sym("x", self.nx), ca.SX.sym("u", self.nu)
        xn, _ = F(x, u)
        self.paths = problem.min_distance is not None or problem.beam_clearance is not None
        Ax, Bu = ca.jacobian(xn, x), ca.jacobian(xn, u)
        # the intervals are independent: evaluated on MAP_THREADS threads (the same
        # numbers as serially; the Jacobians took 1.3 s of the two-craft case's 8 s)
        self.Fj = ca.Function("Fj", [x, u], [xn, Ax, Bu]).map(self.K, "thread", MAP_THREADS)
        self.Fv = ca.Function("Fv", [x, u], [xn]).map(self.K, "thread", MAP_THREADS)
        self.fa = f.map(self.K + 1)     # accelerations at every node (see _margins)
        self.spA = [np.array(v) for v in Ax.sparsity().get_triplet()]
        self.spB = [np.array(v) for v in Bu.sparsity().get_triplet()]
        # variable blocks
        K, nx, nu, ns = self.K, self.nx, self.nu, self.ns
        self.iX = 0
        self.iU = (K + 1) * nx
        self.iS = self.iU + K * nu
        self.iVp = self.iS + K * ns
        self.iVm = self.iVp + K * nx
        self.iE = self.iVm + K * nx      # free defect slack, |e| <= eps (see merit)
        self.nvar = self.iE + K * nx
        self._build_fixed()
        self.x0 = scaling.state(problem.initial_state()).ravel()
        self.xf = scaling.state(problem.final_state()).ravel()
        self.alpha_target = np.asarray(problem.target.alpha, float) / scaling.force
        self.alpha_start = np.asarray(problem.start.alpha, float) / scaling.force
        self.amax = (None if problem.alpha_max is None else
                     np.asarray(problem.alpha_max, float) / scaling.force)
        self.tmax = None if problem.thrust_max is None else problem.thrust_max / scaling.accel
        with np.errstate(over="ignore"):
            # a step per interval above RATE_STEP_MAX (nondimensional) never binds (the
            # trust radius is at most 1e3 a subproblem) and would overflow the rows
            self.rate = (None if problem.alpha_rate_max is None else np.minimum(
                np.asarray(problem.alpha_rate_max, float) * problem.dt / scaling.force,
                RATE_STEP_MAX))
        self.dmin = (None if problem.min_distance is None else
                     problem.min_distance / scaling.ell)
        self.clear = (None if problem.beam_clearance is None else
                      problem.beam_clearance / scaling.ell)
        w = problem.propellant_weights()
        self.w_ref = float(w.max())
        self.w = w / self.w_ref
        # objective: dtau * w_i * slacks
        self.c = np.zeros(self.nvar)
        if self.axis:
            # thrust = p - q with p, q >= 0: p sits in the U block, q in the S block
            cu = np.zeros((K, nu))
            cu[:, self.L:] = np.repeat(self.w, 3) * self.dtau
            self.c[self.iU:self.iS] = cu.ravel()
            self.c[self.iS:self.iVp] = np.tile(np.repeat(self.w, 3) * self.dtau, K)
        else:
            self.c[self.iS:self.iVp] = np.tile(self.w * self.dtau, K)
        self.links = np.asarray(problem.start.links)
        if problem.min_distance is not None:
            self.pi, self.pj = np.triu_indices(self.N, 1)
        if problem.beam_clearance is not None and self.L:
            self.bk, self.bl = self._beam_pairs()
        self._pstruct = self._path_structure() if self.paths else None
        self._simplex = options.subsolver == "highs-simplex" and self.axis
        # the defect slacks are fixed at 0 for the simplex (see subproblem): left out
        self._fixed = slice(self.iE, self.nvar) if self._simplex else None

    def _beam_pairs(self):
        N, L = self.N, self.L
        kk, ll = np.meshgrid(np.arange(N), np.arange(L), indexing="ij")
        kk, ll = kk.ravel(), ll.ravel()
        keep = (self.links[ll, 0] != kk) & (self.links[ll, 1] != kk)
        return kk[keep], ll[keep]

    # ------------------------------------------------------------ structure
    def _build_fixed(self):
        """Dynamics equality rows and thrust-slack rows, structure fixed."""
        K, nx, nu, ns, L = self.K, self.nx, self.nu, self.ns, self.L
        rows, cols = [], []
        # dynamics: X_{k+1} - A_k X_k - B_k U_k - Vp_k + Vm_k = c_k; with "axis" thrust
        # the thrust columns of B_k act on p (U block) and, negated, on q (S block)
        ar, ac = self.spA
        br, bc = self.spB
        self.nnzA, self.nnzB = ar.size, br.size
        self.thr = np.flatnonzero(bc >= L) if self.axis else np.zeros(0, dtype=int)
        for k in range(K):
            base = k * nx
            rows += [base + np.arange(nx), base + ar, base + br,
                     base + np.arange(nx), base + np.arange(nx), base + br[self.thr],
                     base + np.arange(nx)]
            cols += [self.iX + (k + 1) * nx + np.arange(nx), self.iX + k * nx + ac,
                     self.iU + k * nu + bc, self.iVp + k * nx + np.arange(nx),
                     self.iVm + k * nx + np.arange(nx),
                     self.iS + k * ns + bc[self.thr] - L,
                     self.iE + k * nx + np.arange(nx)]
        r = np.concatenate(rows)
        c = np.concatenate(cols)
        tag = np.arange(r.size)
        M = sp.csc_matrix((tag + 1.0, (r, c)), shape=(K * nx, self.nvar))
        self.Aeq = M
        self.perm = M.data.astype(np.int64) - 1      # csc slot -> COO entry
        self._coo_len = r.size
        # alpha rate rows |alpha_{k+1} - alpha_k| <= rate dt (2 (K-1) L rows: the rises,
        # then the falls), then the first step from start.alpha, held before t = 0
        # (2 L rows: alpha_0 <= start + rate dt, -alpha_0 <= rate dt - start)
        if self.p.alpha_rate_max is not None and L:
            k = np.repeat(np.arange(K - 1), L)
            l = np.tile(np.arange(L), K - 1)
            m = (K - 1) * L
            a1 = self.iU + (k + 1) * nu + l
            a0 = self.iU + k * nu + l
            first = self.iU + np.arange(L)
            rr = np.concatenate([np.arange(m)] * 2 + [m + np.arange(m)] * 2
                                + [2 * m + np.arange(L), 2 * m + L + np.arange(L)])
            cc = np.concatenate([a1, a0, a1, a0, first, first])
            vv = np.concatenate([np.ones(m), -np.ones(m), -np.ones(m), np.ones(m),
                                 np.ones(L), -np.ones(L)])
            self.Arate = sp.csc_matrix((vv, (rr, cc)), shape=(2 * m + 2 * L, self.nvar))
        else:
            self.Arate = None

    # ------------------------------------------------------------ evaluation
    def evaluate(self, X, U):
        """Exact interval maps at (X, U): x_next, shape (K, nx)."""
        return np.array(self.Fv(X[:-1].T, U.T)).T

    def linear_map(self, lin, X, U, Xn, Un):
        """The linearization ``lin = (xn, A, B)`` about (X, U) evaluated at (Xn, Un):
        ``xn + A (Xn - X) + B (Un - U)`` per interval, shape (K, nx)."""
        xn, A, B = lin
        ar, ac = self.spA
        br, bc = self.spB
        dX, dU = Xn[:-1] - X[:-1], Un - U
        out = xn.copy()
        np.add.at(out, (slice(None), ar), A * dX[:, ac])
        np.add.at(out, (slice(None), br), B * dU[:, bc])
        return out

    def linearize(self, X, U):
        out = self.Fj(X[:-1].T, U.T)
        xn = np.array(out[0]).T
        A = np.asarray(out[1].nonzeros()).reshape(self.K, self.nnzA)
        B = np.asarray(out[2].nonzeros()).reshape(self.K, self.nnzB)
        return xn, A, B

    def objective(self, U):
        """Nondimensional propellant of controls U (K, nu)."""
        a = U[:, self.L:].reshape(self.K, self.N, 3)
        norms = np.abs(a).sum(axis=2) if self.axis else np.linalg.norm(a, axis=2)
        return float(self.dtau * (norms * self.w[None, :]).sum())

    # ------------------------------------------------------------ distances
    # Between nodes the distance constraints are *bounded*, not sampled: on each
    # interval a relative position p(t) stays within h^2/8 max|p''| of the chord
    # between its node values (linear-interpolation error of a C^2 function), so
    #   pairs: the chord [p_k, p_k+1] of r_i - r_j stays >= d + delta_k from 0;
    #   beams: one plane per interval separates the satellite from both beam ends
    #   at both nodes by c + delta_k (see _beam_planes),
    # with delta_k = 2 h^2/8 max|relative acceleration| at the two nodes of the
    # iterate (factor 2 for the change of the accelerations within a step). The
    # evidence then checks the true trajectory at 16 points per interval.
    def _margins(self, X, U):
        """delta_k per interval for pairs (K, P) and beams (K, Pb), nondimensional."""
        Xn = X.reshape(self.K + 1, self.N, 6)
        # node k < K with the controls of interval k; node K with those of interval K-1
        Uk = np.concatenate([U, U[-1:]], axis=0)
        acc = np.array(self.fa(X.T, Uk.T)).T.reshape(self.K + 1, self.N, 6)[:, :, 3:]
        fac = 2.0 * self.dtau ** 2 / 8.0
        dp = db = None
        if self.dmin is not None and self.N > 1:
            a = np.linalg.norm(acc[:, self.pi] - acc[:, self.pj], axis=2)
            dp = fac * np.maximum(a[:-1], a[1:])
        if self.clear is not None and self.L and self.bk.size:
            la, lb = self.links[self.bl, 0], self.links[self.bl, 1]
            a = np.maximum(np.linalg.norm(acc[:, self.bk] - acc[:, la], axis=2),
                           np.linalg.norm(acc[:, self.bk] - acc[:, lb], axis=2))
            db = fac * np.maximum(a[:-1], a[1:])
        return Xn[:, :, :3], dp, db

    def _pair_geometry(self, P):
        """Chords of r_i - r_j per interval: closest point to 0 and its distance (K, P)."""
        p = P[:, self.pi] - P[:, self.pj]                       # (K+1, P, 3)
        p0, p1 = p[:-1], p[1:]
        dp = p1 - p0
        den = np.maximum(np.sum(dp * dp, axis=2), 1e-300)
        s = np.clip(-np.sum(p0 * dp, axis=2) / den, 0.0, 1.0)
        q = p0 + s[..., None] * dp
        return q, np.linalg.norm(q, axis=2)

    def _beam_geometry(self, P):
        """Per node: vector from the closest beam point to the satellite and distance."""
        k, l = self.bk, self.bl
        a, b = P[:, self.links[l, 0]], P[:, self.links[l, 1]]
        ab = b - a
        s = np.clip(np.sum((P[:, k] - a) * ab, axis=2) / np.sum(ab * ab, axis=2), 0, 1)
        r = P[:, k] - (a + s[..., None] * ab)
        return r, np.linalg.norm(r, axis=2)

    def path_violations(self, X, U):
        """Sum and max of the distance shortfalls, nondimensional (see above)."""
        P, dp, db = self._margins(X, U)
        total, worst = 0.0, 0.0
        if dp is not None:
            _, dist = self._pair_geometry(P)
            v = np.maximum(0.0, self.dmin + dp - dist)
            total += v.sum()
            worst = max(worst, float(v.max(initial=0.0)))
        if db is not None:
            _, margin = self._beam_planes(P)
            v = np.maximum(0.0, self.clear + db - margin)
            total += v.sum()
            worst = max(worst, float(v.max(initial=0.0)))
        return total, worst

    def _beam_planes(self, P):
        """One separating plane per (interval, satellite, beam): normal and margin (K, Pb).

        The normal e is that of the node (k or k+1) where the satellite is nearer the
        beam (node k at a tie); the margin is the smallest of e . (s_n - a_n),
        e . (s_n - b_n) over both nodes. Each of these is a linear function of time up
        to h^2/8 of its second derivative, so margin >= c + delta keeps the satellite at
        least c from the beam over the whole interval (the beam's points lie between a
        and b, all behind the plane), not only at the nodes.
        """
        r, dist = self._beam_geometry(P)
        pick = dist[1:] < dist[:-1]                        # (K, Pb): node k+1 nearer
        rr = np.where(pick[..., None], r[1:], r[:-1])
        dd = np.where(pick, dist[1:], dist[:-1])
        e = rr / np.maximum(dd, 1e-300)[..., None]
        sat = P[:, self.bk]
        a, b = P[:, self.links[self.bl, 0]], P[:, self.links[self.bl, 1]]
        m = np.full(e.shape[:2], np.inf)
        for n in (0, 1):
            sl = slice(n, n + e.shape[0])
            for end in (a, b):
                m = np.minimum(m, np.sum(e * (sat[sl] - end[sl]), axis=2))
        return e, m

    def merit(self, X, U, lam):
        """Exact-penalty merit ``J + lam (sum |defect|_eps + sum violations)``.

        Defects below ``feas_tol / 2`` are not penalized, and the subproblems get a
        free slack ``|e_k| <= feas_tol / 10`` on every defect row: the subproblem
        solutions have equality residuals ~1e-10, and without this that noise,
        multiplied by lambda over thousands of rows, swamps the predicted decrease near
        convergence. Converged points still have every defect <= ``feas_tol``.
        """
        xn = self.evaluate(X, U)
        defect = xn - X[1:]
        eps = 0.5 * self.opt.feas_tol
        ptot, pmax = self.path_violations(X, U) if self.paths else (0.0, 0.0)
        J = self.objective(U)
        return (J + lam * (np.maximum(np.abs(defect) - eps, 0.0).sum() + ptot), J,
                float(np.abs(defect).max(initial=0.0)), pmax)

    def _path_structure(self):
        """Fixed sparsity of the distance rows (built once; only values change).

        Every (interval, pair) and every (interval, satellite, beam) gets its rows
        whether or not it is near activity, so the subproblems keep one shape (a warm
        simplex basis stays valid) and a row that cannot bind is simply slack.
        Returns (rows, cols, nrows, nslack) in the order :meth:`_path_rows` fills.
        """
        K, nx = self.K, self.nx
        rows, cols = [], []
        nrow = nslack = 0
        xcol = lambda node, sat: self.iX + node[..., None] * nx + 6 * sat[..., None] + np.arange(3)
        if self.dmin is not None and self.N > 1:
            P = self.pi.size
            k, m = np.meshgrid(np.arange(K), np.arange(P), indexing="ij")
            k, m = k.ravel(), m.ravel()
            sl = nslack + np.arange(k.size)
            for off in (0, 1):                       # rows at node k and at node k+1
                r = nrow + 2 * np.arange(k.size) + off
                cols.append(np.concatenate([xcol(k + off, self.pi[m]), xcol(k + off, self.pj[m]),
                                            self.nvar + sl[:, None]], axis=1))
                rows.append(np.repeat(r[:, None], 7, axis=1))
            nrow += 2 * k.size
            nslack += k.size
        if self.clear is not None and self.L and self.bk.size:
            Pb = self.bk.size
            k, m = np.meshgrid(np.arange(K), np.arange(Pb), indexing="ij")
            k, m = k.ravel(), m.ravel()
            sl = nslack + np.arange(k.size)
            sat = self.bk[m]
            ends = (self.links[self.bl[m], 0], self.links[self.bl[m], 1])
            q = 0
            for off in (0, 1):
                for end in ends:
                    r = nrow + 4 * np.arange(k.size) + q
                    cols.append(np.concatenate([xcol(k + off, sat), xcol(k + off, end),
                                                self.nvar + sl[:, None]], axis=1))
                    rows.append(np.repeat(r[:, None], 7, axis=1))
                    q += 1
            nrow += 4 * k.size
            nslack += k.size
        if not rows:
            return None
        return np.concatenate([r.ravel() for r in rows]), np.concatenate(
            [c.ravel() for c in cols]), nrow, nslack

    def _inflated(self, bound, delta, per):
        """Right-hand sides ``-(bound + MARGIN_FACTOR delta)`` of the distance rows,
        ``per`` rows per (interval, pair), the first half at node k, the second at
        node k+1. At the fixed end nodes (0 and K) the row is a constant: it keeps the
        plain margin, or a bound just below the target's own distance (problem files
        set them so, to make them active) would be unreachable there."""
        rhs = np.repeat(-(bound + MARGIN_FACTOR * delta), per, axis=-1)   # (K, P*per)
        plain = np.repeat(-(bound + delta), per, axis=-1)
        K, P = delta.shape
        rhs = rhs.reshape(K, P, per)
        plain = plain.reshape(K, P, per)
        half = per // 2
        rhs[0, :, :half] = plain[0, :, :half]
        rhs[-1, :, half:] = plain[-1, :, half:]
        return rhs.ravel()

    def _path_rows(self, X, U):
        """Linearized distance restrictions, ``G z <= h`` (fixed sparsity, new values).

        Each (interval, pair) has one penalty slack w >= 0 and the rows
        ``e . p_n + w >= lim + MARGIN_FACTOR delta`` at its two nodes n, with e the unit
        vector from 0 to the closest chord point (pairs), or from the closest beam point
        to the satellite at the node nearer the beam (beams, one row per beam end):
        separating planes, exact at the iterate, that imply the distance bound.

        The merit asks for ``lim + delta`` with ``delta`` the curvature margin of the
        *new* point, which the rows cannot see (it moves with the accelerations, hence
        with the controls). Rows that ask for exactly that are met on their boundary by
        a simplex vertex, and the margin's change then undoes the step: the iteration
        chased the margin for tens of subproblems (issue 9, measured). The rows
        therefore ask for ``MARGIN_FACTOR`` (1.5) times the iterate's margin, so a step
        that changes the accelerations by up to 50 % stays feasible, while the model
        decrease is measured against ``lim + delta`` like the merit (``model`` below).
        Each group has a second slack, at most ``(MARGIN_FACTOR - 1) delta`` and priced
        ``EXTRA_MARGIN_WEIGHT`` (0.01) lambda, that gives up the extra margin: with one
        slack priced lambda the subproblem bought the extra margin with defects (also
        priced lambda), which the 1x model counts as a predicted increase; the run read
        that as a stationary infeasibility, raised the penalty to its limit and ended
        "locally infeasible" on a solvable three-craft case
        (tests/test_redteam_evidence_batch.py).

        Returns
        -------
        G, h, ngroup, model, extra
            ``G`` has ``2 ngroup`` slack columns after the ``nvar`` variables (the
            penalty slacks, then the extra-margin slacks); ``extra`` (ngroup,): the
            upper bounds of the latter. ``model(z)``: the linearized violation of
            ``lim + delta`` summed over the slack groups (each group's largest row
            shortfall), for the predicted decrease.
        """
        if self._pstruct is None:
            return None, None, 0, None, None
        rows, cols, nrow, nslack = self._pstruct
        P_, dp, db = self._margins(X, U)
        vals, h, hm = [], [], []
        group = []
        if dp is not None:
            q, dist = self._pair_geometry(P_)                      # (K, P, 3), (K, P)
            e = (q / np.maximum(dist, 1e-300)[..., None]).reshape(-1, 3)
            one = -np.ones((e.shape[0], 1))
            blk = np.concatenate([-e, e, one], axis=1)
            vals += [blk, blk]
            h.append(self._inflated(self.dmin, dp, 2))
            hm.append(np.repeat(-(self.dmin + dp).ravel(), 2))
            group.append(np.repeat(np.arange(e.shape[0]), 2))
        if db is not None:
            planes, margin = self._beam_planes(P_)
            e = planes.reshape(-1, 3)
            one = -np.ones((e.shape[0], 1))
            blk = np.concatenate([-e, e, one], axis=1)
            vals += [blk] * 4
            h.append(self._inflated(self.clear, db, 4))
            hm.append(np.repeat(-(self.clear + db).ravel(), 4))
            off = sum(g.size for g in group) // 2 if group else 0
            group.append(off + np.repeat(np.arange(e.shape[0]), 4))
        G = sp.csc_matrix((np.concatenate([v.ravel() for v in vals]), (rows, cols)),
                          shape=(nrow, self.nvar + nslack))
        Gx = G[:, :self.nvar].tocsr()
        # a second slack per group, at most the extra (MARGIN_FACTOR - 1) delta, priced
        # EXTRA_MARGIN_WEIGHT lam: the extra margin is then never bought with defects
        # (priced lam), which the model (1x margins) would count as a predicted increase
        G = sp.hstack([G, G[:, self.nvar:]]).tocsc()
        extra = (MARGIN_FACTOR - 1.0) * np.concatenate(
            [d.ravel() for d in (dp, db) if d is not None])
        hm = np.concatenate(hm)
        group = np.concatenate(group)

        def model(z):
            with np.errstate(invalid="ignore"):   # a NaN point gives a NaN model: rejected
                short = np.maximum(Gx @ z[:self.nvar] - hm, 0.0)    # (lim + delta) - e.p
                worst = np.zeros(nslack)
                np.maximum.at(worst, group, short)
            return float(worst.sum())

        return G, np.concatenate(h), nslack, model, extra

    def subproblem(self, X, U, lam, radius, lin=None, shift=None):
        """Solve the convex subproblem about (X, U). Returns ``(result dict, npath)``.

        ``lin``: the linearization ``(xn, A, B)`` at (X, U) if already computed (it is
        returned in ``result["lin"]``); ``shift`` (K, nx): added to the right-hand side
        of the dynamics rows (the second-order correction of :func:`run_scp`).
        """
        K, nx, nu, L = self.K, self.nx, self.nu, self.L
        xn, A, B = self.linearize(X, U) if lin is None else lin
        # dynamics values in COO order, block by block
        vals = np.empty(self._coo_len)
        ones = np.ones(nx)
        blk = np.concatenate([ones[None, :].repeat(K, 0), -A, -B,
                              -ones[None, :].repeat(K, 0), ones[None, :].repeat(K, 0),
                              B[:, self.thr], -ones[None, :].repeat(K, 0)], axis=1)
        vals[:] = blk.ravel()
        self.Aeq.data = vals[self.perm]
        # c_k = F(Xb, Ub) - A Xb - B Ub (sparse products via the triplets)
        ar, ac = self.spA
        br, bc = self.spB
        Ax = np.zeros((K, nx))
        np.add.at(Ax, (slice(None), ar), A * X[:-1][:, ac])
        Bu = np.zeros((K, nx))
        np.add.at(Bu, (slice(None), br), B * U[:, bc])
        beq = (xn - Ax - Bu).ravel()
        if shift is not None:
            beq = beq + shift.ravel()
        # bounds
        lb = np.full(self.nvar, -np.inf)
        ub = np.full(self.nvar, np.inf)
        Xb, Ub = X.ravel(), U.ravel()
        lb[:self.iU] = Xb - radius
        ub[:self.iU] = Xb + radius
        lb[:nx], ub[:nx] = self.x0, self.x0
        lb[K * nx:(K + 1) * nx] = self.xf
        ub[K * nx:(K + 1) * nx] = self.xf
        lu = np.maximum(Ub - radius, -np.inf).reshape(K, nu)
        uu = (Ub + radius).reshape(K, nu)
        lu[:, :L] = np.maximum(lu[:, :L], 0.0)
        if self.amax is not None:
            uu[:, :L] = np.minimum(uu[:, :L], self.amax)
        if self.axis:
            # thrust = p - q: each of p, q within the trust radius of its value at the
            # iterate (max(+-u, 0)), and in [0, tmax]
            thr = U[:, L:]
            pb, qb = np.maximum(thr, 0.0), np.maximum(-thr, 0.0)
            lu[:, L:] = np.maximum(pb - radius, 0.0)
            uu[:, L:] = pb + radius
            lq = np.maximum(qb - radius, 0.0)
            uq = qb + radius
            if self.tmax is not None:
                uu[:, L:] = np.minimum(uu[:, L:], self.tmax)
                uq = np.minimum(uq, self.tmax)
        lu[-1, :L] = self.alpha_target
        uu[-1, :L] = self.alpha_target
        # keep the box nonempty if the iterate sits outside a bound (rounding)
        uu = np.maximum(uu, lu)
        lb[self.iU:self.iS] = lu.ravel()
        ub[self.iU:self.iS] = uu.ravel()
        lb[self.iS:] = 0.0
        # free defect slack for interior-point solvers (their equality residuals are
        # ~1e-10); a simplex vertex meets the rows exactly and would park every free
        # slack at a bound, a systematic defect (the centre of mass drifted 2.6e-6 m
        # over 40 intervals with no thrust), so there it is fixed at zero
        eps = 0.0 if self._simplex else 0.1 * self.opt.feas_tol
        lb[self.iE:self.nvar] = -eps
        ub[self.iE:self.nvar] = eps
        if self.axis:
            lb[self.iS:self.iVp] = lq.ravel()
            ub[self.iS:self.iVp] = np.maximum(uq, lq).ravel()
        c = self.c.copy()
        c[self.iVp:self.iE] = lam
        # inequalities
        blocks, rhs = [], []
        if self.Arate is not None:
            blocks.append(self.Arate)
            rhs.append(np.concatenate([np.tile(self.rate, K - 1)] * 2
                                      + [self.rate + self.alpha_start,
                                         self.rate - self.alpha_start]))
        npath, pmodel = 0, None
        if self.paths:
            G, h, ngroup, pmodel, extra = self._path_rows(X, U)
            npath = 2 * ngroup
        if npath:
            c = np.concatenate([c, np.full(ngroup, lam),
                                np.full(ngroup, EXTRA_MARGIN_WEIGHT * lam)])
            lb = np.concatenate([lb, np.zeros(npath)])
            ub = np.concatenate([ub, np.full(ngroup, np.inf), extra])
            blocks = [sp.hstack([b, sp.csc_matrix((b.shape[0], npath))]) for b in blocks]
            blocks.append(G)
            rhs.append(h)
        Aeq = self.Aeq if not npath else sp.hstack([self.Aeq, sp.csc_matrix((K * nx, npath))])
        Aub = sp.vstack(blocks).tocsc() if blocks else None
        bub = np.concatenate(rhs) if rhs else None
        socs = None
        if not self.axis:
            socs = self._soc_blocks()
        res = _solve_conic(c, Aeq, beq, Aub, bub, lb, ub, socs, self.opt.subsolver
                           if socs is None else "clarabel", self.tmax, self)
        res["c"] = c
        res["path_model"] = pmodel
        res["lin"] = (xn, A, B)
        if res.get("z") is not None and res["status"].ok:
            # interior-point solutions sit up to ~1e-9 outside their bounds; on the
            # thousands of penalty variables (weight lam) that is enough to misstate the
            # model decrease by far more than the convergence tolerance
            res["z"] = np.clip(res["z"], lb, ub)
        return res, npath // 2

    def _soc_blocks(self):
        """For "l2": ||a_ik|| <= s_ik per satellite and interval (and <= tmax)."""
        K, N, L, nu = self.K, self.N, self.L, self.nu
        out = []
        for k in range(K):
            for i in range(N):
                out.append((self.iS + k * self.ns + i, self.iU + k * nu + L + 3 * i))
        return out


def _solve_conic(c, Aeq, beq, Aub, bub, lb, ub, socs, solver, tmax, tr):
    """min c'z, Aeq z = beq, Aub z <= bub, lb <= z <= ub (+ SOC) -> dict.

    Data that no solver can take give ``numerical_error`` at once, naming the first such
    block (:func:`_lp_data`): a NaN anywhere; an infinite cost, matrix entry or
    right-hand side; a lower bound of +inf or an upper bound of -inf; a finite cost,
    right-hand side or bound of ``LP_HUGE`` (1e20) or more, which HiGHS reads as
    infinite; a matrix entry above ``LP_MATRIX_MAX`` (1e15), which HiGHS refuses;
    complex or non-numeric values; blocks whose sizes do not match. HiGHS answered
    "optimal" on a NaN cost (read as another cost), a NaN equality row (dropped as
    free) and a NaN matrix entry (a NaN column value), and "infeasible" or "unbounded"
    on values past its infinity. The solvers get the data as float arrays and CSC
    matrices with duplicates summed, whatever the caller passed.
    """
    t0 = time.perf_counter()
    data, bad = _lp_data(c, Aeq, beq, Aub, bub, lb, ub)
    if bad is not None:
        return {"status": SolveStatus.NUMERICAL_ERROR, "raw": bad,
                "z": np.full(np.asarray(c).size, np.nan), "time": time.perf_counter() - t0,
                "iterations": 0}
    c, Aeq, beq, Aub, bub, lb, ub = data
    if solver == "highs-simplex":
        out = _solve_highspy(c, Aeq, beq, Aub, bub, lb, ub, tr, t0)
        if out["status"].ok or out["status"] is SolveStatus.INFEASIBLE:
            return out
        # numerical trouble from the warm start (HiGHS "unknown"): again from scratch,
        # then by the interior-point solver; the first status is kept in "retried"
        first = out["raw"]
        tr._highs, tr._basis = None, None
        out = _solve_highspy(c, Aeq, beq, Aub, bub, lb, ub, tr, t0)
        if not out["status"].ok:
            out = _solve_clarabel(c, Aeq, beq, Aub, bub, lb, ub, socs, tmax, t0)
        out["retried"] = first
        return out
    if solver == "highs":
        bounds = np.column_stack([lb, ub])
        with warnings.catch_warnings():
            # scipy does not know small_matrix_value and says it passes it to HiGHS
            # verbatim: it does (an LP with a 1e-10 entry is solved right with it and
            # wrong without it, tests/test_ocp_subsolver.py), so that notice is noise
            warnings.filterwarnings("ignore", message="Unrecognized options detected",
                                    category=OptimizeWarning)
            r = linprog(c, A_ub=Aub, b_ub=bub, A_eq=Aeq, b_eq=beq, bounds=bounds,
                        method=_HIGHS_METHOD, options=_HIGHS_OPTIONS)
        st = from_solver("linprog", r.status)
        out = {"status": st, "raw": r.message, "z": r.x, "time": time.perf_counter() - t0,
               "iterations": int(getattr(r, "nit", 0) or 0)}
        if r.x is not None and st.ok:
            # KKT of the LP in scipy's sign convention (marginals = d objective / d rhs)
            g = c.copy()
            g -= Aeq.T @ r.eqlin.marginals
            if Aub is not None:
                g -= Aub.T @ r.ineqlin.marginals
            g -= r.lower.marginals + r.upper.marginals
            comp = 0.0
            if Aub is not None:
                comp = max(comp, float(np.abs(r.ineqlin.marginals * (Aub @ r.x - bub)).max(initial=0)))
            fin = np.isfinite(lb)
            comp = max(comp, float(np.abs(r.lower.marginals[fin] * (r.x[fin] - lb[fin])).max(initial=0)))
            fin = np.isfinite(ub)
            comp = max(comp, float(np.abs(r.upper.marginals[fin] * (r.x[fin] - ub[fin])).max(initial=0)))
            prim = float(np.abs(Aeq @ r.x - beq).max(initial=0))
            if Aub is not None:
                prim = max(prim, float(np.maximum(Aub @ r.x - bub, 0).max(initial=0)))
            out["kkt"] = {"stationarity": float(np.abs(g).max(initial=0)),
                          "complementarity": comp, "primal": prim,
                          "scale": float(np.abs(c).max(initial=1.0)),
                          "eq_dual_max": float(np.abs(r.eqlin.marginals).max(initial=0))}
            out["duals"] = {"eq": r.eqlin.marginals, "lower": r.lower.marginals,
                            "upper": r.upper.marginals}
        return out
    return _solve_clarabel(c, Aeq, beq, Aub, bub, lb, ub, socs, tmax, t0)


#: Largest finite cost, right-hand side or bound the subproblems may carry: HiGHS reads
#: 1e20 and beyond as infinite (its ``infinite_cost`` and ``infinite_bound``).
LP_HUGE = 1e20
#: Largest matrix entry: HiGHS refuses a model with a larger one (``large_matrix_value``).
LP_MATRIX_MAX = 1e15
#: Largest miss of the LP's rows or column bounds of a HiGHS point taken as a solution
#: (nondimensional data of order 1; refined vertices miss by ~1e-14).
HIGHS_PRIMAL_MAX = 1e-8


def _lp_data(c, Aeq, beq, Aub, bub, lb, ub):
    """The LP data as real float arrays and CSC matrices (a copy, duplicates summed), or
    ``(None, reason)`` naming the first block no solver can take (see
    :func:`_solve_conic`). Returns ``((c, Aeq, beq, Aub, bub, lb, ub), None)``."""
    def vector(name, v, size):
        a = np.asarray(v)
        if a.dtype.kind not in "biuf":
            return None, f"{name}: not real numbers (dtype {a.dtype})"
        a = np.array(a, dtype=float).reshape(-1)
        if size is not None and a.size != size:
            return None, f"{name}: {a.size} values, expected {size}"
        return a, None

    def matrix(name, M, ncol):
        if sp.issparse(M):
            if M.dtype.kind not in "biuf":
                return None, f"{name}: not real numbers (dtype {M.dtype})"
            M = sp.csc_matrix(M, dtype=float, copy=True)
        else:
            a = np.asarray(M)
            if a.dtype.kind not in "biuf":
                return None, f"{name}: not real numbers (dtype {a.dtype})"
            if a.ndim != 2:
                return None, f"{name}: not a matrix (shape {a.shape})"
            M = sp.csc_matrix(a.astype(float))
        M.sum_duplicates()
        if M.shape[1] != ncol:
            return None, f"{name}: {M.shape[1]} columns, expected {ncol}"
        return M, None

    c, why = vector("cost", c, None)
    if why:
        return None, why
    n = c.size

    def rows(kind, M, b):          # a block of rows and its right-hand side
        M, why = matrix(f"{kind} matrix", M, n)
        if why:
            return None, None, why
        b, why = vector(f"{kind} right-hand side", b, M.shape[0])
        return M, b, why

    if Aeq is None:
        Aeq, beq = sp.csc_matrix((0, n)), np.zeros(0)
    Aeq, beq, why = rows("equality", Aeq, beq)
    if why:
        return None, why
    if Aub is not None:
        Aub, bub, why = rows("inequality", Aub, bub)
        if why:
            return None, why
    else:
        bub = None
    lb, why = vector("lower bounds", lb, n)
    if why:
        return None, why
    ub, why = vector("upper bounds", ub, n)
    if why:
        return None, why

    def value(v):          # below HiGHS's infinity
        return bool(np.isfinite(v).all() and (np.abs(v) < LP_HUGE).all())

    def entry(v):          # a matrix entry HiGHS takes
        return bool(np.isfinite(v).all() and (np.abs(v) <= LP_MATRIX_MAX).all())

    checks = [("cost", value(c)), ("equality matrix", entry(Aeq.data)),
              ("equality right-hand side", value(beq))]
    if Aub is not None:
        checks += [("inequality matrix", entry(Aub.data)),
                   ("inequality right-hand side", value(bub))]
    # a bound may be infinite on its own side only (-inf below, +inf above: no bound)
    checks += [("lower bounds", not np.isnan(lb).any() and not (lb == np.inf).any()
                and value(lb[np.isfinite(lb)])),
               ("upper bounds", not np.isnan(ub).any() and not (ub == -np.inf).any()
                and value(ub[np.isfinite(ub)]))]
    for name, ok in checks:
        if not ok:
            return None, f"non-finite subproblem data: {name}"
    return (c, Aeq, beq, Aub, bub, lb, ub), None


_HIGHS_BANNER = [True]


def _new_highs():
    """A ``highspy.Highs`` without the banner its first construction in a process
    prints on the C-level stdout (``output_flag`` can only be set afterwards)."""
    import os
    import sys
    import highspy
    if not _HIGHS_BANNER[0]:
        return highspy.Highs()
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            h = highspy.Highs()
    finally:
        os.dup2(saved, 1)
        os.close(saved)
    _HIGHS_BANNER[0] = False
    return h


def _refine_basic(A, rl, ru, z, basis, basic=None):
    """The basic solution of ``basis`` recomputed with a sparse LU (scipy).

    HiGHS's reported column values can miss its own equality rows by ~1e-8 on these
    subproblems (matrix entries from 1e-13 to 1) while it reports no infeasibility;
    with the nonbasic columns and rows held at their bounds, the square system of the
    active rows gives the basic columns to ~1e-14. Returns None if the basis matrix is
    singular to working precision (the caller keeps HiGHS's values).

    ``basic``: HiGHS's ``getBasicVariables()`` for the same basis (columns as their
    index, rows as ``-1 - row``), if known. It gives the basic set without reading the
    status lists entry by entry (~9 ms a subproblem on the two-craft case); the row
    statuses are then read only if a nonbasic row has two different finite bounds.
    """
    import highspy
    from scipy.sparse.linalg import splu
    B_ = int(highspy.HighsBasisStatus.kBasic)
    lower, upper = int(highspy.HighsBasisStatus.kLower), int(highspy.HighsBasisStatus.kUpper)
    if basic is not None:
        basic = np.asarray(basic, dtype=np.int64).reshape(-1)
        cs = np.zeros(A.shape[1], dtype=bool)
        cs[basic[basic >= 0]] = True
        active = np.ones(A.shape[0], dtype=bool)
        active[-1 - basic[basic < 0]] = False
        ranged = np.isfinite(rl) & np.isfinite(ru) & (rl != ru)
        rs = (np.array(basis.row_status, dtype=np.int8).reshape(-1)
              if (ranged & active).any() else None)
    else:
        # the statuses as small integers (one conversion each, not a Python loop)
        cs = np.array(basis.col_status, dtype=np.int8).reshape(-1) == B_
        rs = np.array(basis.row_status, dtype=np.int8).reshape(-1)
        active = rs != B_
    if cs.sum() != active.sum():
        return None
    # a nonbasic row sits at the bound its status names; any other nonbasic status
    # (free, zero), or a row whose status was not read, at its lower bound if finite,
    # else at its upper bound
    target = np.where(np.isfinite(rl), rl, ru)
    if rs is not None:
        target = np.where(rs == lower, rl, np.where(rs == upper, ru, target))
    Ar = A[np.flatnonzero(active)]
    rhs = target[active] - Ar[:, ~cs] @ z[~cs]
    if not cs.any():
        return z
    try:
        xb = splu(Ar[:, cs].tocsc()).solve(rhs)
    except RuntimeError:
        return None
    if not np.all(np.isfinite(xb)):
        return None
    out = z.copy()
    out[cs] = xb
    return out


def _solve_highspy(c, Aeq, beq, Aub, bub, lb, ub, tr, t0):
    """Dual simplex (highspy), warm-started from the previous subproblem's basis.

    Columns that ``tr`` marks as fixed (``tr._fixed``: the defect slacks, held at 0 for
    the simplex) are left out of the model HiGHS sees (about a fifth of the columns;
    ~10 % of the simplex time on the two-craft case) and put back at their bound; their
    reduced costs are recomputed from the row duals.
    """
    import highspy
    Afull = (Aeq if Aub is None else sp.vstack([Aeq, Aub])).tocsc()
    rl = np.concatenate([beq, np.full(0 if Aub is None else Aub.shape[0], -np.inf)])
    ru = np.concatenate([beq, np.zeros(0) if Aub is None else bub])
    keep = np.ones(c.size, bool)
    fixed = getattr(tr, "_fixed", None)
    if fixed is not None:
        keep[fixed] = False
        keep |= lb != ub                     # only columns really fixed are left out
    if keep.all():
        A, rlk, ruk = Afull, rl, ru
    else:
        A = Afull[:, keep].tocsc()
        shift = Afull[:, ~keep] @ lb[~keep]
        rlk, ruk = rl - shift, ru - shift
    ck, lbk, ubk = c[keep], lb[keep], ub[keep]
    h = getattr(tr, "_highs", None)
    if h is None:
        h = _new_highs()
        h.setOptionValue("output_flag", False)
        h.setOptionValue("solver", "simplex")
        h.setOptionValue("primal_feasibility_tolerance", 1e-10)
        h.setOptionValue("dual_feasibility_tolerance", 1e-10)
        h.setOptionValue("small_matrix_value", 1e-12)   # default 1e-9 drops real entries
        tr._highs = h
    inf = highspy.kHighsInf
    basis = getattr(tr, "_basis", None)
    # the model as numpy arrays in one call (filling a HighsLp attribute by attribute
    # copied every array through Python lists: ~17 ms of each subproblem, issue 9)
    nnz = int(A.indptr[-1])
    passed = h.passModel(
        int(ck.size), int(A.shape[0]), nnz, int(highspy.MatrixFormat.kColwise),
        int(highspy.ObjSense.kMinimize), 0.0, np.ascontiguousarray(ck, dtype=float),
        np.where(np.isfinite(lbk), lbk, -inf), np.where(np.isfinite(ubk), ubk, inf),
        np.where(np.isfinite(rlk), rlk, -inf), np.where(np.isfinite(ruk), ruk, inf),
        np.ascontiguousarray(A.indptr, dtype=np.int32),
        np.ascontiguousarray(A.indices[:nnz], dtype=np.int32),
        np.ascontiguousarray(A.data[:nnz], dtype=float), np.zeros(ck.size, dtype=np.int32))
    if passed == highspy.HighsStatus.kError:
        # HiGHS kept its previous model: solving now would answer another problem
        return {"status": SolveStatus.NUMERICAL_ERROR, "raw": "passModel: kError",
                "z": np.full(c.size, np.nan), "time": time.perf_counter() - t0,
                "iterations": 0}
    if basis is not None and basis[0] == (ck.size, A.shape[0]):
        h.setBasis(basis[1])
    h.run()
    st = from_solver("highs", str(h.getModelStatus()))
    sol = h.getSolution()
    zk = np.array(sol.col_value)
    z = np.array(lb, dtype=float)
    if zk.size == ck.size:
        z[keep] = zk
    else:                                    # no solution (HiGHS returns empty values)
        z = np.full(c.size, np.nan)
    out = {"status": st, "raw": str(h.getModelStatus()), "z": z,
           "time": time.perf_counter() - t0,
           "iterations": int(h.getInfo().simplex_iteration_count)}
    if st.ok:
        basis = h.getBasis()
        tr._basis = ((ck.size, A.shape[0]), basis)
        got, basic = h.getBasicVariables()
        zr = _refine_basic(A, rlk, ruk, zk, basis,
                           basic if got == highspy.HighsStatus.kOk else None)
        def worst(zz):
            # rows and column bounds both: HiGHS drops matrix entries below
            # small_matrix_value, so a point refit with the true matrix can meet the
            # rows and leave a column's bounds (red team: z = (-1, 2e13) on [0, 1] x
            # [0, 2e13] "solved")
            r = A @ zz
            return max(float(np.abs(r - np.clip(r, rlk, ruk)).max(initial=0)),
                       float(np.abs(zz - np.clip(zz, lbk, ubk)).max(initial=0)))
        if zr is not None and worst(zr) <= worst(zk):
            z[keep] = zr
            out["z"] = z
        y = np.array(sol.row_dual)
        cd = np.zeros(c.size)
        cd[keep] = np.array(sol.col_dual)
        g = c - Afull.T @ y
        cd[~keep] = g[~keep]                 # a fixed column's reduced cost
        g = g - cd
        r = Afull @ z
        # the rows and the column bounds (a point can meet one and not the other)
        prim = float(max(np.maximum(rl - r, 0).max(initial=0), np.maximum(r - ru, 0).max(initial=0),
                         np.maximum(lb - z, 0).max(initial=0), np.maximum(z - ub, 0).max(initial=0)))
        # complementarity: each dual times the slack of the bound it belongs to (HiGHS
        # signs: a positive dual sits on the lower bound, a negative one on the upper)
        lo_c, up_c = np.where(np.isfinite(lb), lb, 0.0), np.where(np.isfinite(ub), ub, 0.0)
        lo_r, up_r = np.where(np.isfinite(rl), rl, 0.0), np.where(np.isfinite(ru), ru, 0.0)
        comp = max(float(np.abs(np.where(cd > 0, cd * (z - lo_c), cd * (z - up_c))).max(initial=0)),
                   float(np.abs(np.where(y > 0, y * (r - lo_r), y * (r - up_r))).max(initial=0)))
        out["kkt"] = {"stationarity": float(np.abs(g).max(initial=0)),
                      "complementarity": comp,
                      "primal": prim, "scale": float(np.abs(c).max(initial=1.0)),
                      "eq_dual_max": float(np.abs(y[:Aeq.shape[0]]).max(initial=0))}
        if not prim <= HIGHS_PRIMAL_MAX:
            # "optimal" for the model HiGHS kept (it drops entries below
            # small_matrix_value), not for this LP: not a solution of it
            out["status"] = SolveStatus.NUMERICAL_ERROR
            out["raw"] = (f"{out['raw']}, but its point misses the LP's rows or column "
                          f"bounds by {prim:.3g}")
    return out


def _solve_clarabel(c, Aeq, beq, Aub, bub, lb, ub, socs, tmax, t0):
    import clarabel
    nv = c.size
    blocks, rhs, cones = [Aeq], [beq], [clarabel.ZeroConeT(Aeq.shape[0])]
    nonneg = []
    if Aub is not None:
        nonneg.append((Aub, bub))
    fin = np.isfinite(ub)
    I = sp.identity(nv, format="csc")
    if fin.any():
        nonneg.append((I[fin], ub[fin]))
    fin = np.isfinite(lb)
    if fin.any():
        nonneg.append((-I[fin], -lb[fin]))
    if nonneg:
        blocks += [a for a, _ in nonneg]
        rhs += [b for _, b in nonneg]
        cones.append(clarabel.NonnegativeConeT(sum(a.shape[0] for a, _ in nonneg)))
    if socs:
        for s_idx, a_idx in socs:
            # (s, a) in SOC: -[s; a] + 0 in K
            rows = sp.csc_matrix((-np.ones(4), ([0, 1, 2, 3], [s_idx, a_idx, a_idx + 1, a_idx + 2])),
                                 shape=(4, nv))
            blocks.append(rows)
            rhs.append(np.zeros(4))
            cones.append(clarabel.SecondOrderConeT(4))
            if tmax is not None:
                rows = sp.csc_matrix((-np.ones(3), ([1, 2, 3], [a_idx, a_idx + 1, a_idx + 2])),
                                     shape=(4, nv))
                blocks.append(rows)
                rhs.append(np.array([tmax, 0, 0, 0.0]))
                cones.append(clarabel.SecondOrderConeT(4))
    A = sp.vstack(blocks).tocsc()
    b = np.concatenate(rhs)
    P = sp.csc_matrix((nv, nv))
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    solver = clarabel.DefaultSolver(P, c, A, b, cones, settings)
    sol = solver.solve()
    st = from_solver("clarabel", str(sol.status))
    z = np.array(sol.x)
    out = {"status": st, "raw": str(sol.status), "z": z, "time": time.perf_counter() - t0,
           "iterations": int(sol.iterations)}
    if st.ok:
        y = np.array(sol.z)
        s = np.array(sol.s)
        g = c + A.T @ y
        out["kkt"] = {"stationarity": float(np.abs(g).max(initial=0)),
                      "complementarity": float(abs(s @ y)),
                      "primal": float(np.abs(A @ z + s - b).max(initial=0)),
                      "scale": float(np.abs(c).max(initial=1.0)),
                      "eq_dual_max": float(np.abs(y[:Aeq.shape[0]]).max(initial=0))}
    return out


# ---------------------------------------------------------------- the loop
def project_rate(A, a0, aK, rate, amax=None):
    """The exchange forces ``A`` (K, L) moved into the rate rows, interval by interval.

    ``a0``: the forces held before t = 0 (``start.alpha``), ``aK``: the last
    interval's (``target.alpha``), ``rate``: the largest step per interval, all
    nondimensional, (L,). A start outside the rate rows left every subproblem's trust
    box infeasible, and each cut of the radius made it more so (the run ended
    "subproblem infeasible"). Forward from ``a0``, each value is clipped into the step
    from its predecessor, into what can still reach ``aK`` in the steps left (and be
    reached from ``a0``), and into ``[0, amax]``. Those intervals always meet when the
    problem is valid (``|aK - a0| <= K rate`` and ``a0 - rate <= amax``, checked by
    :class:`~momex_opt.ocp.problem.ReconfigurationProblem`): each pair of them does,
    so all do. The last row is ``aK``.
    """
    A = np.array(A, dtype=float)
    K = A.shape[0]
    hi_cap = np.inf if amax is None else amax
    prev = np.asarray(a0, float)
    for k in range(K):
        left = K - 1 - k                       # steps after this interval
        lo = np.maximum.reduce([prev - rate, aK - left * rate, np.zeros_like(prev)])
        hi = np.minimum.reduce([prev + rate, aK + left * rate,
                                np.broadcast_to(hi_cap, prev.shape)])
        A[k] = np.clip(A[k], lo, np.maximum(lo, hi))
        prev = A[k]
    A[-1] = aK
    return A


def run_scp(tr, X0, U0, options, progress=None):
    """Iterate from (X0, U0) (nondimensional). Returns ``(ScpResult, transcription)``.

    Termination
    -----------
    At a feasible iterate (defects and distance violations <= ``feas_tol``) whose
    subproblem finds no objective decrease (<= ``tol (1 + |J|)``), the subproblem is
    solved once more with the fixed radius ``CERTIFICATE_RADIUS`` (0.1 % of the length
    scale, whatever the current trust radius): the first-order conditions of the
    linearized problem at the iterate are those of the true problem, so if that linear
    program cannot decrease the objective by more than the tolerance either, the iterate
    is first-order stationary and the run is ``SOLVED`` (the KKT residuals of that
    subproblem and its objective decrease, ``certificate_gain``, are reported).
    Otherwise the trust region is widened and the iteration goes on. (Without any trust
    region the linearization extrapolated far from the iterate offers decreases of
    ~0.2 % that the true dynamics do not give: a first-order certificate is local.)
    """
    X, U = np.array(X0, float), np.array(U0, float)
    X[0] = tr.x0
    X[-1] = tr.xf
    U[:, :tr.L] = np.maximum(U[:, :tr.L], 0.0)
    if tr.amax is not None:
        U[:, :tr.L] = np.minimum(U[:, :tr.L], tr.amax)
    U[-1, :tr.L] = tr.alpha_target
    if tr.tmax is not None:
        # a start above thrust_max (a warm start from a less bounded problem) is
        # projected onto the bound: the trust box keeps an iterate's thrust within its
        # radius, so the subproblems could not bring it back, and the merit does not
        # see the bound (the run "converged" at 3.3 x thrust_max, tests/test_redteam_scp)
        thr = U[:, tr.L:].reshape(tr.K, tr.N, 3)
        if tr.axis:
            thr = np.clip(thr, -tr.tmax, tr.tmax)
        else:
            nrm = np.linalg.norm(thr, axis=2, keepdims=True)
            thr = thr * np.minimum(1.0, tr.tmax / np.maximum(nrm, 1e-300))
        U[:, tr.L:] = thr.reshape(tr.K, -1)
    if tr.rate is not None and tr.L:
        U[:, :tr.L] = project_rate(U[:, :tr.L], tr.alpha_start, tr.alpha_target, tr.rate,
                                   tr.amax)
    lam = options.penalty
    radius = options.trust_radius
    phi, J, dmax, pmax = tr.merit(X, U, lam)
    history = []
    status, kkt = SolveStatus.MAX_ITER, {}
    message = f"not converged in {options.max_iter} subproblems (max_iter)"
    it = 0
    cert_failed = False
    rejected_at = None
    capped = 0            # consecutive very successful steps held at the cap
    while it < options.max_iter:
        it += 1
        res, npath = tr.subproblem(X, U, lam, radius)
        if not res["status"].ok:
            history.append({"iteration": it, "subproblem": res["status"].value,
                            "trust_radius": radius, "accepted": False})
            if radius > options.trust_min:
                radius *= 0.1
                continue
            status = SolveStatus.NOT_CONVERGED
            message = (f"subproblem {it} returned {res['status'].value} ({res['raw']}) at "
                       f"trust radius {radius:.1e}")
            break
        z = res["z"]
        Xn = z[:tr.iU].reshape(tr.K + 1, tr.nx)
        Un = z[tr.iU:tr.iS].reshape(tr.K, tr.nu).copy()
        if tr.axis:
            Un[:, tr.L:] -= z[tr.iS:tr.iVp].reshape(tr.K, tr.ns)
        # model merit: objective + lam (sum |v| + linearized distance shortfalls)
        model = float(res["c"][:tr.nvar] @ z[:tr.nvar])
        if res.get("path_model") is not None:
            model += lam * res["path_model"](z)
        J_lin = float(tr.c @ z[:tr.nvar])      # the objective alone (no penalty terms)
        pred = phi - model
        scale = 1 + abs(J)
        feasible = dmax <= options.feas_tol and pmax <= options.feas_tol
        rec = {"iteration": it, "objective": J, "defect_max": dmax, "path_max": pmax,
               "predicted": pred, "trust_radius": radius, "penalty": lam,
               "path_rows": npath, "subproblem_time": res["time"],
               "subproblem_iterations": res["iterations"], "objective_model": J_lin}
        # the certificate is a subproblem too: only while max_iter allows one more
        if (feasible and J - J_lin <= options.tol * scale and not cert_failed
                and it < options.max_iter):
            cert, _ = tr.subproblem(X, U, lam, CERTIFICATE_RADIUS)
            it += 1
            rec["certificate"] = cert["status"].value
            if cert["status"].ok:
                # objective decrease the linearization offers (the penalty terms only
                # trade objective for defects at the solver's noise level, ~1e-10)
                gain = J - float(tr.c @ cert["z"][:tr.nvar])
                rec["certificate_gain"] = gain
                if gain <= options.tol * scale:
                    kkt = dict(cert["kkt"], certificate_gain=gain)
                    rec.update(merit=phi, actual=0.0, ratio=1.0, step=0.0, accepted=True)
                    history.append(rec)
                    if progress is not None:
                        progress(rec)
                    status, message = SolveStatus.SOLVED, (
                        f"converged in {it} subproblems: no objective decrease in the "
                        f"linearized problem within radius {CERTIFICATE_RADIUS:g} ({gain:.2e}), largest "
                        f"defect {dmax:.2e}, distance violation {pmax:.2e} (nondimensional)")
                    break
            radius = min(max(radius, 1e-3) * 4.0, 1e3)
            cert_failed = True     # re-check only after the next accepted step
        phin, Jn, dn, pn = tr.merit(Xn, Un, lam)
        actual = phi - phin
        rho = actual / pred if pred > 0 else (1.0 if actual >= 0 else -1.0)
        rem = None
        if options.second_order and rho < SOC_RATIO and pred > 0 and it < options.max_iter:
            rem = tr.evaluate(Xn, Un) - tr.linear_map(res["lin"], X, U, Xn, Un)
            if not np.abs(rem).max(initial=0.0) > 0.1 * options.feas_tol:
                rem = None      # (nearly) linear dynamics here: nothing to correct
        if rem is not None:
            # second-order correction: the same subproblem with the dynamics rows
            # shifted by the linearization's remainder at the trial point, so that its
            # solution meets the true interval maps to third order. A step along a
            # curved valley otherwise re-creates defects ~radius^2 that its model
            # promised to remove: without it a three-craft case crept at ratio ~0.3 and
            # a fixed radius for 80 subproblems and ended MAX_ITER; with it, it is
            # solved in 64 (tests/test_redteam_scp.py). Judged against the first step's
            # predicted decrease, and kept only if it beats the first step.
            res2, _ = tr.subproblem(X, U, lam, radius, lin=res["lin"], shift=rem)
            it += 1
            rec["subproblem_time"] += res2["time"]
            rec["subproblem_iterations"] += res2["iterations"]
            rec["second_order"] = False
            if res2["status"].ok:
                z2 = res2["z"]
                X2 = z2[:tr.iU].reshape(tr.K + 1, tr.nx)
                U2 = z2[tr.iU:tr.iS].reshape(tr.K, tr.nu).copy()
                if tr.axis:
                    U2[:, tr.L:] -= z2[tr.iS:tr.iVp].reshape(tr.K, tr.ns)
                m2 = tr.merit(X2, U2, lam)
                if phi - m2[0] > actual:
                    Xn, Un, (phin, Jn, dn, pn), res = X2, U2, m2, res2
                    actual = phi - phin
                    rho = actual / pred
                    rec["second_order"] = True
        step = float(max(np.abs(Xn - X).max(), np.abs(Un - U).max(initial=0)))
        accepted = rho >= 1e-4 and actual > 0
        rec.update(merit=phin, actual=actual, ratio=rho, step=step, accepted=accepted)
        history.append(rec)
        if progress is not None:
            progress(rec)
        if accepted:
            X, U, phi, J, dmax, pmax = Xn, Un, phin, Jn, dn, pn
            kkt = res["kkt"]
            cert_failed = False
        elif not feasible and pred <= min(options.tol, INFEASIBLE_TOL) * scale:
            # the model cannot reduce the infeasibility: raise the penalty, or give up.
            # A loose user tol (it is the objective's) must not loosen this test: it
            # would turn "shrink the radius and go on" into "locally infeasible" (tol =
            # 0.5 read a rejected step near a feasible point as stationary)
            if lam < options.penalty_max:
                lam *= 10.0
                phi, J, dmax, pmax = tr.merit(X, U, lam)
                continue
            # a stationary point of the infeasibility, not a proof that none exists
            # (a proof is made only for the centre of mass, ocp/feasibility.py): on the
            # Fig. 2 case the same problem was found feasible from another start
            status, message = SolveStatus.NOT_CONVERGED, (
                f"locally infeasible: at the largest penalty the defects ({dmax:.2e}) or "
                f"distance violations ({pmax:.2e}) stay and the linearization offers no "
                f"decrease (not a proof of infeasibility; try another warm_start or more "
                f"intervals)")
            break
        # a radius that was just cut after a rejection is not doubled again at once
        # (that re-tried the rejected step size every other subproblem: ~1/4 of the
        # exact stage's subproblems on the two-craft case, issue 9); the cap is
        # released after CAP_RELEASE consecutive very successful steps at it: held for
        # good, the two-craft case at 400 intervals crept at ratio ~1 and the capped
        # radius for 70 subproblems (100 in all; 58 with the release)
        at_cap = rejected_at is not None and radius <= rejected_at
        if accepted and at_cap and rho > 0.9 and step >= 0.9 * radius:
            capped += 1
            if capped >= CAP_RELEASE:
                rejected_at, capped = None, 0
        else:
            capped = 0
        if not accepted:
            radius *= 0.25
            rejected_at = radius
        elif rho < 0.25:
            radius *= 0.5
        elif (rho > 0.75 and step >= 0.9 * radius
              and not (rejected_at is not None and radius <= rejected_at)):
            radius = min(radius * 2.0, 1e3)
        if radius < options.trust_min:
            status, message = SolveStatus.NOT_CONVERGED, (
                f"trust radius fell below {options.trust_min:g} after {it} subproblems")
            break
    return ScpResult(X=X, U=U, status=status, message=message, iterations=it,
                     history=history, kkt=kkt, penalty=lam), tr
