"""Benchmarks of the reconfiguration optimizer (issue 9): SCP on the exact model, the
frozen-stiffness LP in cvxpy, and the same exact problem in rockit, in one run.

Cases (all on the 6800 km orbit, one orbit, thrust norm "axis", objective propellant)
------------------------------------------------------------------------------------
* ``pair``: the Eq. (45) pair, (10, -100) m -> (20, -200) m, satellite 1 offset 1 m
  radially at the start, ``min_distance`` 5 m; at 100, 200 and 400 intervals;
* ``chain5``: the five-craft chain of Eq. (47), 10 m -> 20 m spacing, the top satellite
  offset 1 m radially, ``min_distance`` 5 m; 50 intervals;
* ``pairs3``: a Fig. 2-style formation, three z-axis pairs (100 kg each) at
  y = -20, 0, 20 m (``formation.dispersed_pairs``), z = +-10 m -> +-15, +-20, +-15 m,
  ``min_distance`` 5 m and ``beam_clearance`` 3 m; 50 intervals.

Methods (one row each)
----------------------
* ``scp``: :func:`momex_opt.ocp.solve_reconfiguration` with its defaults (warm start
  from the frozen-stiffness SCP, HiGHS dual simplex subproblems warm-started from the
  last basis);
* ``scp_clarabel``: the same with ``subsolver="clarabel"`` (interior point, no warm
  start: the subproblem solver before the simplex became the default), for the ratio
  ``clarabel/scp time``;
* ``frozen_lp``: :func:`momex_opt.ocp.lp.frozen_lp` (HiGHS), which optimizes the
  *frozen* model without the distance constraints (nonconvex): a different problem,
  listed for its time and its objective, never as a solution of the exact one;
* ``rockit``: the exact problem in rockit (rockit-meco): multiple shooting with the
  same intervals and the same RK4 substeps per interval (``intg="rk"``, ``M``), the same
  nondimensional CasADi right-hand side (:func:`momex_opt.ocp.models.rhs_function`),
  thrust split ``a = p - q``, ``p, q >= 0`` (exact L1), the same bounds, last-interval
  alpha = target alpha, distances imposed at every RK4 substep (``grid="integrator"``,
  the points SCP uses), started from the same straight-line guess, IPOPT with
  ``max_iter`` 500 and a wall-time cap (``MOMEX_BENCH_ROCKIT_LIMIT_S``, default 120 s).
  Rows are skipped with a message if rockit is not installed
  (``pip install -e ".[bench]"``).

Every row's objective and violations are recomputed by
:func:`momex_opt.ocp.evidence.evaluate` for the problem the row solves (scipy,
interval by interval); ``viol/tol`` is the worst ratio of violation to tolerance (<= 1
is feasible). ``status`` is the one vocabulary of :mod:`momex_opt.status`.

``MOMEX_BENCH_OCP=quick`` runs only the pair at 100 and 200 intervals (~3 minutes with
``MOMEX_BENCH_ROCKIT_LIMIT_S=60``). rockit is run only up to
``MOMEX_BENCH_ROCKIT_MAX_K`` intervals (default 200) and not for the cases in
``MOMEX_BENCH_ROCKIT_SKIP`` (default ``pairs3``: six craft with distance rows at every
RK4 substep; its transcription with the exact Hessian was OOM-killed at 24 GB); the
rows say so. Run: ``python -m benchmarks.run ocp``. Rows are printed as they come, so
a run killed midway keeps what it measured (the full run of 2026-12-16 was killed at
the pairs3 rockit row, the last one, before its table).
"""

import dataclasses
import os
import time

import numpy as np

from momex_opt import Orbit, chain_equilibrium
from momex_opt.formation import dispersed_pairs
from momex_opt.ocp import ReconfigurationProblem, evidence, solve_reconfiguration
from momex_opt.ocp.api import straight_guess
from momex_opt.ocp.lp import frozen_lp
from momex_opt.ocp.models import Scaling, rhs_function, substeps_for
from momex_opt.progress import progress
from momex_opt.status import SolveStatus, from_solver

ORBIT = Orbit(radius=6800e3)
COLUMNS = ("case", "K", "method", "status", "success", "iters", "objective", "solve_s",
           "viol/tol", "rockit/scp time", "clarabel/scp time", "note")
ROCKIT_MAX_ITER = 500


def pair_case(K):
    a = chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)
    b = chain_equilibrium([1000.0, 100.0], [220.0], ORBIT, y=10.0)
    dev = np.zeros((2, 6))
    dev[0, 0] = 1.0
    return ReconfigurationProblem(a, b, ORBIT.period, intervals=K, initial_deviation=dev,
                                  min_distance=5.0)


def chain5_case(K):
    a = chain_equilibrium([1000.0] * 5, [10.0] * 4, ORBIT, y=10.0)
    b = chain_equilibrium([1000.0] * 5, [20.0] * 4, ORBIT, y=10.0)
    dev = np.zeros((5, 6))
    dev[0, 0] = 1.0
    return ReconfigurationProblem(a, b, ORBIT.period, intervals=K, initial_deviation=dev,
                                  min_distance=5.0)


def pairs3_case(K):
    y = [-20.0, 0.0, 20.0]
    a = dispersed_pairs(y, [10.0] * 3, [-10.0] * 3, 100.0, ORBIT)
    b = dispersed_pairs(y, [15.0, 20.0, 15.0], [-15.0, -20.0, -15.0], 100.0, ORBIT)
    return ReconfigurationProblem(a, b, ORBIT.period, intervals=K, min_distance=5.0,
                                  beam_clearance=3.0)


def cases():
    quick = os.environ.get("MOMEX_BENCH_OCP", "").lower() == "quick"
    out = [("pair", pair_case(K)) for K in ((100, 200) if quick else (100, 200, 400))]
    if not quick:
        out += [("chain5", chain5_case(50)), ("pairs3", pairs3_case(50))]
    return out


def _viol_ratio(problem, hill, alpha, thrust):
    ev = evidence.evaluate(problem, hill, alpha, thrust)
    tol = evidence.tolerances(problem)
    worst = max(ev["violations"][k] / tol[k] for k in tol)
    return ev, worst


def _fmt(x, spec=".6g"):
    return "-" if x is None or (isinstance(x, float) and not np.isfinite(x)) else format(x, spec)


# ------------------------------------------------------------------ rockit
def rockit_solve(problem, max_iter=ROCKIT_MAX_ITER, wall_limit=None):
    """The exact problem in rockit; returns a dict like the other rows (SI arrays)."""
    import casadi as ca
    import rockit

    t0 = time.perf_counter()
    sc = Scaling.of(problem)
    K, N, L = problem.intervals, problem.nsats, problem.nlinks
    M = substeps_for(problem, sc)
    f = rhs_function(problem, sc)
    ocp = rockit.Ocp(T=problem.duration * sc.n)
    x = ocp.state(6 * N)
    alpha = ocp.control(L) if L else None
    p = ocp.control(3 * N)
    q = ocp.control(3 * N)
    u = ca.vertcat(alpha, p - q) if L else p - q
    ocp.set_der(x, f(x, u))
    x0 = sc.state(problem.initial_state()).ravel()
    xf = sc.state(problem.final_state()).ravel()
    ocp.subject_to(ocp.at_t0(x) == x0)
    ocp.subject_to(ocp.at_tf(x) == xf)
    ocp.subject_to(p >= 0)
    ocp.subject_to(q >= 0)
    tmax = None if problem.thrust_max is None else problem.thrust_max / sc.accel
    if tmax is not None:
        ocp.subject_to(p <= tmax)
        ocp.subject_to(q <= tmax)
    if L:
        ocp.subject_to(alpha >= 0)
        if problem.alpha_max is not None:
            ocp.subject_to(alpha <= np.asarray(problem.alpha_max) / sc.force)
        # the last interval holds the target's forces (at_tf of a control: its last value)
        ocp.subject_to(ocp.at_tf(alpha) == np.asarray(problem.target.alpha) / sc.force)
    pos = [x[6 * i:6 * i + 3] for i in range(N)]
    if problem.min_distance is not None:
        d2 = (problem.min_distance / sc.ell) ** 2
        for i in range(N):
            for j in range(i + 1, N):
                r = pos[i] - pos[j]
                ocp.subject_to(ca.dot(r, r) >= d2, grid="integrator")
    if problem.beam_clearance is not None and L:
        c2 = (problem.beam_clearance / sc.ell) ** 2
        for l, (i, j) in enumerate(np.asarray(problem.start.links)):
            for k in range(N):
                if k in (i, j):
                    continue
                ab = pos[j] - pos[i]
                s = ca.fmin(ca.fmax(ca.dot(pos[k] - pos[i], ab) / ca.dot(ab, ab), 0), 1)
                r = pos[k] - (pos[i] + s * ab)
                ocp.subject_to(ca.dot(r, r) >= c2, grid="integrator")
    w = problem.propellant_weights()
    wv = np.repeat(w / w.max(), 3)
    ocp.add_objective(ocp.integral(ca.dot(wv, p + q)))
    ocp.method(rockit.MultipleShooting(N=K, M=M, intg="rk", expand=True))
    X0, U0 = straight_guess(problem, sc)
    ocp.set_initial(x, ca.DM(X0.T))
    if L:
        ocp.set_initial(alpha, ca.DM(U0[:, :L].T))
    opts = {"ipopt.max_iter": max_iter, "ipopt.print_level": 0, "print_time": False,
            "ipopt.sb": "yes"}
    if wall_limit:
        opts["ipopt.max_wall_time"] = float(wall_limit)
    ocp.solver("ipopt", opts)
    sol = ocp.solve_limited()
    stats = sol.stats() if callable(sol.stats) else sol.stats
    raw = stats.get("return_status", "unknown")
    status = from_solver("ipopt", raw)
    _, X = sol.sample(x, grid="control")
    X = np.asarray(X).reshape(K + 1, 6 * N)
    P = np.asarray(sol.sample(p, grid="control")[1]).reshape(K + 1, 3 * N)[:K]
    Q = np.asarray(sol.sample(q, grid="control")[1]).reshape(K + 1, 3 * N)[:K]
    A = (np.asarray(sol.sample(alpha, grid="control")[1]).reshape(K + 1, L)[:K]
         if L else np.zeros((K, 0)))
    hill = sc.state_si(X.reshape(K + 1, N, 6))
    return {"status": status, "raw": raw, "iterations": int(stats.get("iter_count", 0)),
            "hill": hill, "alpha": np.maximum(A * sc.force, 0.0),
            "thrust": ((P - Q) * sc.accel).reshape(K, N, 3),
            "solve_time": time.perf_counter() - t0,
            "ipopt_time": float(stats.get("t_wall_total", np.nan))}


def _have_rockit():
    try:
        import rockit  # noqa: F401
        return True
    except ImportError:
        return False


# ------------------------------------------------------------------ rows
class _Rows(list):
    """A list that reports each row as it comes (a long run killed midway keeps them)."""

    def __init__(self, progress):
        super().__init__()
        self.progress = progress

    def append(self, row):
        super().append(row)
        if self.progress is not None:
            self.progress(row)


def rows(report=None):
    limit = float(os.environ.get("MOMEX_BENCH_ROCKIT_LIMIT_S", "120"))
    max_k = int(os.environ.get("MOMEX_BENCH_ROCKIT_MAX_K", "200"))
    skip_rockit = set(os.environ.get("MOMEX_BENCH_ROCKIT_SKIP", "pairs3").split(","))
    have_rockit = _have_rockit()
    # untimed warm-up: imports, CasADi code paths, cvxpy
    solve_reconfiguration(pair_case(10))
    frozen_lp(pair_case(10), ignore_distance=True)
    out = _Rows(report)
    for name, problem in progress(cases(), desc="ocp cases", unit="case"):
        K = problem.intervals
        sol = solve_reconfiguration(problem)
        worst = max(sol.violations[k] / sol.tolerances[k] for k in sol.tolerances)
        out.append(dict(case=name, K=K, method="scp", status=sol.status.value,
                        success=sol.success, iters=sol.iterations,
                        objective=_fmt(sol.objective), solve_s=round(sol.solve_time, 2),
                        **{"viol/tol": _fmt(worst, ".2g"), "rockit/scp time": "",
                           "note": f"{problem.objective_unit()}; subproblems incl. warm start"}))
        scp_time = sol.solve_time
        cl = solve_reconfiguration(problem, solver_options={"subsolver": "clarabel"})
        worst = max(cl.violations[k] / cl.tolerances[k] for k in cl.tolerances)
        out.append(dict(case=name, K=K, method="scp_clarabel", status=cl.status.value,
                        success=cl.success, iters=cl.iterations,
                        objective=_fmt(cl.objective), solve_s=round(cl.solve_time, 2),
                        **{"viol/tol": _fmt(worst, ".2g"), "rockit/scp time": "",
                           "clarabel/scp time": f"{cl.solve_time / scp_time:.2f}",
                           "note": "interior-point subproblems, no warm start"}))
        lp = frozen_lp(problem, solver="HIGHS", ignore_distance=True)
        fz = dataclasses.replace(problem, dynamics="frozen", min_distance=None,
                                 beam_clearance=None)
        lw = _viol_ratio(fz, lp.hill, lp.alpha, lp.thrust)[1] if lp.success else None
        out.append(dict(case=name, K=K, method="frozen_lp", status=lp.status.value,
                        success=lp.success, iters=lp.stats.get("iterations"),
                        objective=_fmt(lp.objective), solve_s=round(lp.solve_time, 2),
                        **{"viol/tol": _fmt(lw, ".2g"), "rockit/scp time": "",
                           "note": "frozen model, no distance constraints (another problem)"}))
        if not have_rockit:
            out.append(dict(case=name, K=K, method="rockit", status="skipped",
                            note="rockit not installed: pip install -e '.[bench]'"))
            continue
        if K > max_k:
            out.append(dict(case=name, K=K, method="rockit", status="skipped",
                            note=f"K > MOMEX_BENCH_ROCKIT_MAX_K = {max_k} (memory)"))
            continue
        if name in skip_rockit:
            out.append(dict(case=name, K=K, method="rockit", status="skipped",
                            note="in MOMEX_BENCH_ROCKIT_SKIP (pairs3: its transcription was "
                                 "OOM-killed at 24 GB, 2026-12-16)"))
            continue
        try:
            rk = rockit_solve(problem, wall_limit=limit)
        except Exception as exc:  # report, keep going
            out.append(dict(case=name, K=K, method="rockit", status="error",
                            note=f"{type(exc).__name__}: {str(exc)[:80]}"))
            continue
        ev, rw = _viol_ratio(problem, rk["hill"], rk["alpha"], rk["thrust"])
        out.append(dict(case=name, K=K, method="rockit", status=rk["status"].value,
                        success=rk["status"] is SolveStatus.SOLVED and rw <= 1,
                        iters=rk["iterations"], objective=_fmt(ev["objective"]),
                        solve_s=round(rk["solve_time"], 2),
                        **{"viol/tol": _fmt(rw, ".2g"),
                           "rockit/scp time": f"{rk['solve_time'] / scp_time:.2f}",
                           "note": f"IPOPT {rk['raw']}"
                                   + (" (time-capped: ratio is a lower bound)"
                                      if rk["status"] is SolveStatus.TIME_LIMIT else "")}))
    return list(out)


def goals(table):
    """Goal lines of issue 9, each MET / NOT MET."""
    lines = []
    scp = {(r["case"], r["K"]): r for r in table if r["method"] == "scp"}
    r = scp.get(("pair", 200))
    if r:
        ok = r["success"] and r["solve_s"] < 1.0
        lines.append(f"{'MET' if ok else 'NOT MET'}: two-craft, 200 intervals, converged "
                     f"under 1 s (success={r['success']}, {r['solve_s']} s)")
    for rk in (x for x in table if x["method"] == "rockit" and x.get("rockit/scp time")):
        s = scp[(rk["case"], rk["K"])]
        faster = s["solve_s"] <= rk["solve_s"]
        better = s["success"] and not rk["success"]
        lines.append(f"{'MET' if faster else 'NOT MET'}: {rk['case']} K={rk['K']}: scp "
                     f"{s['solve_s']} s ({s['status']}) vs rockit {rk['solve_s']} s "
                     f"({rk['status']}), ratio rockit/scp {rk['rockit/scp time']}"
                     + ("; only scp converged" if better else ""))
    return lines


def main():
    from benchmarks.run import format_table
    table = rows(report=lambda r: print("row:", {k: r.get(k) for k in COLUMNS}, flush=True))
    print(format_table(table, COLUMNS))
    print()
    for line in goals(table):
        print(line)
    # a correctness check fails the run: a "success" whose recomputed evidence fails
    bad = [r for r in table if r.get("success") and r.get("viol/tol") not in (None, "-", "")
           and float(r["viol/tol"]) > 1.0]
    for r in bad:
        print(f"CHECK FAILED: {r['case']} K={r['K']} {r['method']}: success with "
              f"viol/tol = {r['viol/tol']}")
    return not bad


if __name__ == "__main__":
    main()
