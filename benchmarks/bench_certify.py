"""Certificates (``momex_opt.certify``): LMI analysis and synthesis, modal route, scaling.

Equal chains ``chain_equilibrium([1000.0] * N, [10.0] * (N - 1), Orbit(radius=6800e3))``
under uniform PD, ``kp = 1.2 critical_gain(eq)``, ``kd = n``. Four tables:

* ``analysis``: ``certify(eq, kp, kd, decay_rate=sigma, method="lmi", solver=S)`` for
  S = CLARABEL, SCS and BARTELS_STEWART (the closed-form minimizer of the same LMI),
  and ``method="modal"``, N = 2, 5, 10, 25, at the fixed rate
  ``sigma = 0.5 (-spectral abscissa)`` so that each conic row times one solve;
* ``modal``: ``certify(..., method="modal")`` for N = 10, 100, 1000, at the same fixed
  rate and with the default largest-rate search; then the ratio of the modal route to
  the dense (full) LMI route at N = 25;
* ``synthesis``: ``synthesize_gains(eq, decay_rate=0.3 n, structure=..., solver=S)``
  for the uniform, decentralized and full structures;
* ``conditioning``: ``certify_model(A, B, K, scaling="none" | "auto", check=False)`` on
  the five-craft model with CLARABEL and SCS.

* ``scale``: ``Certificate.verify()`` of a modal certificate and ``certify(...,
  method="modal")`` of a stable chain at N = 2000 and 10,000 (``kp = 1.1
  critical_gain``, 10 m spacing: the 10,000-craft chain is 100 km long, 50 km from
  its centre, inside the Hill validity bound 0.05 x 6800 km = 340 km), wall time and
  peak memory (``tracemalloc`` peak of a separate call: numpy arrays and Python
  objects), and at N = 2000 the old dense route of verify (dense N x N coupling,
  ``eigh``, ``U^T U`` and the residual ``S U - U diag(lam)``) in the same run for the
  ratio; plus ``certify_model(diag(-1e15, -1), 0, 0)``.

Statuses are read from the returned certificate (``status``, ``success``) and from a
fresh ``verify()`` call; every timing is measured in this run. See
``benchmarks/README.md`` for the columns. Run alone with
``python -m benchmarks.bench_certify`` or via ``python -m benchmarks.run certify``.

Environment:

* ``MOMEX_BENCH_SCS_LIMIT_S`` -- SCS time limit per solve, s (default 15). The
  limit is passed as ``solver_options={"time_limit_secs": ...}``; a row that reached the
  limit says so (``SCS time cap``). Without it the SCS synthesis LMIs run to SCS's
  default 100000 iterations (about 20-100 s each from N = 5 on) and still end
  ``optimal_inaccurate``.
* ``MOMEX_BENCH_CERTIFY_TABLES`` -- comma-separated tables to run (default all:
  ``analysis,modal,synthesis,conditioning,scale``); e.g. ``scale`` alone takes about
  30 s.
* ``MOMEX_BENCH_CERTIFY_SKIP_S`` -- skip a Clarabel decentralized/full synthesis row
  when the power-law extrapolation from the largest size measured for the same
  structure (exponent fitted to the two largest sizes, at least N^6 for "full", see
  ``COST_EXPONENT_FLOOR``) exceeds this many seconds (default 180). SCS rows are
  never skipped (the time limit bounds them); uniform rows are 4 x 4 LMIs.
"""

import math
import os
import statistics
import time

import numpy as np
import scipy

import momex_opt as mx
from momex_opt.certify import CertificateError, full_gain
from momex_opt.certify.models import pd_gain_matrix
from momex_opt.progress import progress

ORBIT = mx.Orbit(radius=6800e3)
LMI_SIZES = (2, 5, 10, 25)
MODAL_SIZES = (10, 100, 1000)
LMI_SOLVERS = ("CLARABEL", "SCS", "BARTELS_STEWART")
SYNTH_SOLVERS = ("CLARABEL", "SCS")
STRUCTURES = ("uniform", "decentralized", "full")
RATE_FRACTION = 0.5        # analysis at sigma = RATE_FRACTION * (-spectral abscissa)
SYNTH_RATE_N = 0.3         # synthesis decay rate, units of n
GAIN_FACTOR = 1.2          # kp = GAIN_FACTOR * critical_gain
SCS_LIMIT_S = float(os.environ.get("MOMEX_BENCH_SCS_LIMIT_S", "15"))
SKIP_S = float(os.environ.get("MOMEX_BENCH_CERTIFY_SKIP_S", "180"))
TABLES = tuple(t.strip() for t in os.environ.get(
    "MOMEX_BENCH_CERTIFY_TABLES", "analysis,modal,synthesis,conditioning,scale").split(",")
    if t.strip())
SCALE_SIZES = (2000, 10_000)
SCALE_GAIN_FACTOR = 1.1
DENSE_REFERENCE_N = 2000   # the old dense verify route, measured for the ratio
ABSCISSA_RTOL = 1e-8       # modal-block abscissa vs dense eigvals (N <= 25)
# Least growth exponent for the skip estimate: an interior-point step on the
# m(m+1)/2 variables of a dense m x m Q (m = 4N) factors a dense KKT block, O(N^6);
# the two-point fit at N = 5, 10 (about N^3.6) underestimates (N = 15 took 31 s, the
# fit says 16 s).
COST_EXPONENT_FLOOR = {("full", "CLARABEL"): 6.0}

# goals
GOAL_N = 25
GOAL_ANALYSIS_S = 5.0
GOAL_SYNTHESIS_S = 20.0
GOAL_MODAL_N = 1000
GOAL_MODAL_S = 2.0
GOAL_SCALE_N = 10_000
GOAL_VERIFY_S = 2.0
GOAL_VERIFY_MB = 200.0
GOAL_CERTIFY_S = 10.0

COLUMNS = {
    "analysis": ("N", "route", "solver", "rate [n]", "wall s", "solver s", "iters",
                 "status", "success", "verify", "verify ms", "note"),
    "modal": ("N", "rate", "rate [n]", "rate/-abscissa", "wall s", "calls", "verify ms",
              "status", "success", "verify"),
    "synthesis": ("N", "structure", "solver", "wall s", "solver s", "iters", "status",
                  "success", "verify", "rate [n]", "abscissa [n]", "note"),
    "conditioning": ("model", "scaling", "solver", "wall s", "iters", "status", "success",
                     "verify", "rate [n]", "note"),
    "scale": ("N", "call", "route", "wall s", "calls", "peak MB", "status", "verify",
              "rate [n]", "note"),
}


# ------------------------------------------------------------------ helpers
def chain(N):
    """The benchmark's equal chain of N satellites (1000 kg, 10 m apart)."""
    return mx.chain_equilibrium([1000.0] * N, [10.0] * (N - 1), ORBIT)


def gains(eq):
    """kp = 1.2 critical gain (1/s^2), kd = n (1/s)."""
    return GAIN_FACTOR * mx.critical_gain(eq), eq.n


def block_abscissa(eq, kp, kd):
    """Spectral abscissa (1/s) of the uniform-PD closed loop from its N 4 x 4 blocks."""
    return max(float(np.roots(mx.block_polynomial(lam, eq.n, kp, kd)).real.max())
               for lam in mx.coupling_eigenvalues(eq))


def opts(solver):
    """Solver options: a time limit for SCS (``MOMEX_BENCH_SCS_LIMIT_S``), none otherwise."""
    return {"time_limit_secs": SCS_LIMIT_S} if solver == "SCS" else None


def timed(fn, min_total=1.0, max_calls=5, min_calls=1):
    """Median wall time of fn(): at least ``min_calls``, more while under ``min_total`` s.

    Returns (median seconds, number of calls, the last result).
    """
    times, out = [], None
    while len(times) < max_calls and (len(times) < min_calls or sum(times) < min_total):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), len(times), out


def check(cert):
    """A fresh verify() of the returned certificate: ("pass" | "FAIL", ms, reason)."""
    t0 = time.perf_counter()
    try:
        cert.verify()
        verdict, why = "pass", ""
    except CertificateError as e:
        verdict, why = "FAIL", str(e)
    return verdict, (time.perf_counter() - t0) * 1e3, why


def _s(x):
    if x is None:
        return "-"
    return f"{x:.3g}" if x < 100 else f"{x:,.0f}"


def _short(msg, width=60):
    msg = " ".join(str(msg).split())
    return msg if len(msg) <= width else msg[:width - 3] + "..."


def _capped(solver, solve_time, status):
    return (solver == "SCS" and status != "optimal" and solve_time is not None
            and solve_time >= 0.95 * SCS_LIMIT_S)


def _estimate(measured, N, floor=None):
    """Extrapolation t = c N^p from the largest (N, t) in ``measured``.

    p is fitted to the two largest sizes, raised to ``floor`` when given. Returns
    (estimate s, p, fitted p) or Nones.
    """
    pts = sorted(measured)[-2:]
    if len(pts) < 2:
        return None, None, None
    (n1, t1), (n2, t2) = pts
    fit = math.log(t2 / t1) / math.log(n2 / n1)
    p = fit if floor is None else max(fit, floor)
    return t2 * (N / n2) ** p, p, fit


# ------------------------------------------------------------------ tables
def analysis_table(failures):
    rows, raw = [], {}
    for N in progress(LMI_SIZES, desc="certify analysis: N", unit="size"):
        eq = chain(N)
        kp, kd = gains(eq)
        alpha = block_abscissa(eq, kp, kd)
        dense_alpha = mx.spectral_abscissa(mx.inplane_matrices(eq, kp, kd)[0])
        if abs(dense_alpha - alpha) > ABSCISSA_RTOL * abs(alpha):
            failures.append(f"N={N}: block abscissa {alpha:.6e} != dense {dense_alpha:.6e}")
        sigma = RATE_FRACTION * -alpha
        for route, solver in [("lmi", s) for s in LMI_SOLVERS] + [("modal", None)]:
            kwargs = {"method": route, "decay_rate": sigma, "check": False}
            if solver:
                kwargs["solver"] = solver
                kwargs["solver_options"] = opts(solver)
            wall, calls, cert = timed(lambda: mx.certify(eq, kp, kd, **kwargs))
            verdict, vms, why = check(cert)
            _consistency(failures, f"analysis N={N} {route} {solver}", cert, verdict, why,
                         sigma, alpha)
            note = "" if calls == 1 else f"median of {calls}"
            if _capped(solver, cert.solve_time, cert.status):
                note = f"SCS time cap {SCS_LIMIT_S:g} s"
            elif verdict == "FAIL":
                note = _short(why)
            rows.append({"N": N, "route": route, "solver": solver or cert.solver,
                         "rate [n]": f"{cert.decay_rate / eq.n:.4f}", "wall s": _s(wall),
                         "solver s": _s(cert.solve_time),
                         "iters": "-" if cert.iterations is None else cert.iterations,
                         "status": cert.status, "success": cert.success, "verify": verdict,
                         "verify ms": f"{vms:.3g}", "note": note})
            raw[(N, route, solver)] = {"wall": wall, "status": cert.status,
                                       "success": cert.success, "verify": verdict}
    return rows, raw


def modal_table(failures):
    rows, raw = [], {}
    for N in progress(MODAL_SIZES, desc="certify modal: N", unit="size"):
        eq = chain(N)
        kp, kd = gains(eq)
        alpha = block_abscissa(eq, kp, kd)
        for label, rate in (("fixed 0.5", RATE_FRACTION * -alpha), ("search", None)):
            wall, calls, cert = timed(lambda: mx.certify(eq, kp, kd, decay_rate=rate,
                                                         method="modal", check=False),
                                      min_total=2.0, max_calls=5, min_calls=3)
            verdict, vms, why = check(cert)
            _consistency(failures, f"modal N={N} {label}", cert, verdict, why, rate, alpha)
            rows.append({"N": N, "rate": label, "rate [n]": f"{cert.decay_rate / eq.n:.4f}",
                         "rate/-abscissa": f"{cert.decay_rate / -alpha:.3f}",
                         "wall s": _s(wall), "calls": calls, "verify ms": f"{vms:.3g}",
                         "status": cert.status, "success": cert.success, "verify": verdict})
            raw[(N, label)] = {"wall": wall, "status": cert.status, "success": cert.success,
                               "verify": verdict}
    return rows, raw


def synthesis_table(failures):
    rows, raw = [], {}
    measured = {}
    for N in progress(LMI_SIZES, desc="certify synthesis: N", unit="size"):
        eq = chain(N)
        n = eq.n
        for structure in STRUCTURES:
            for solver in SYNTH_SOLVERS:
                key = (structure, solver)
                row = {"N": N, "structure": structure, "solver": solver}
                # uniform: 4 x 4 LMIs whatever N; SCS: bounded by its time limit
                est, p, fit = (None, None, None) if structure == "uniform" or solver == "SCS" \
                    else _estimate(measured.get(key, []), N, COST_EXPONENT_FLOOR.get(key))
                if est is not None and est > SKIP_S:
                    pts = sorted(measured[key])
                    row.update({"wall s": f"skipped (est. {_s(est)} s)", "status": "-",
                                "note": f"N^{p:.1f} from N={pts[-1][0]} (fit N={pts[-2][0]},"
                                        f"{pts[-1][0]}: N^{fit:.1f})"})
                    rows.append(row)
                    raw[(N, structure, solver)] = {"wall": None, "est": est}
                    continue
                wall, calls, cert = timed(
                    lambda: mx.synthesize_gains(eq, decay_rate=SYNTH_RATE_N * n,
                                                structure=structure, solver=solver,
                                                check=False, solver_options=opts(solver)),
                    min_total=3.0, max_calls=3)
                measured.setdefault(key, []).append((N, wall))
                info = (cert.stats or {}).get("synthesis", cert.stats or {})
                verdict, vms, why = check(cert)
                _consistency(failures, f"synthesis N={N} {structure} {solver}", cert,
                             verdict, why, None, None)
                abscissa = None
                if cert.success:
                    K = full_gain(cert)
                    A, B = mx.inplane_matrices(eq, 0.0, 0.0)
                    abscissa = mx.spectral_abscissa(A + B @ K)
                    if cert.decay_rate >= -abscissa:
                        failures.append(f"synthesis N={N} {structure} {solver}: certified "
                                            f"rate {cert.decay_rate:.4e} >= -abscissa")
                note = "" if calls == 1 else f"median of {calls}"
                if _capped(solver, info.get("solve_time"), cert.status):
                    note = f"SCS time cap {SCS_LIMIT_S:g} s, {info.get('iterations')} iters"
                elif not cert.success:
                    note = _short(cert.message)
                row.update({"wall s": _s(wall), "solver s": _s(info.get("solve_time")),
                            "iters": info.get("iterations", "-"), "status": cert.status,
                            "success": cert.success, "verify": verdict,
                            "rate [n]": f"{cert.decay_rate / n:.4f}" if cert.success else "-",
                            "abscissa [n]": "-" if abscissa is None else f"{abscissa / n:.4f}",
                            "note": note})
                rows.append(row)
                raw[(N, structure, solver)] = {"wall": wall, "status": cert.status,
                                               "success": cert.success, "verify": verdict}
    return rows, raw


def conditioning_table(failures):
    eq = chain(5)
    kp, kd = gains(eq)
    A, B = mx.inplane_matrices(eq, 0.0, 0.0)
    # pd_gain_matrix takes one gain per satellite
    K = pd_gain_matrix(np.full(eq.nsats, kp), np.full(eq.nsats, kd))
    alpha = mx.spectral_abscissa(A + B @ K)
    rows, raw = [], {}
    for solver in SYNTH_SOLVERS:
        for scaling in ("none", "auto"):
            wall, calls, cert = timed(lambda: mx.certify_model(A, B, K, scaling=scaling,
                                                               solver=solver, check=False,
                                                               solver_options=opts(solver)),
                                      min_total=0.3)
            verdict, vms, why = check(cert)
            _consistency(failures, f"conditioning {scaling} {solver}", cert, verdict, why,
                         None, alpha)
            rows.append({"model": "five-craft (20 states)", "scaling": scaling, "solver": solver,
                         "wall s": _s(wall), "iters": cert.iterations, "status": cert.status,
                         "success": cert.success, "verify": verdict,
                         "rate [n]": f"{cert.decay_rate / eq.n:.4f}" if cert.success else "-",
                         "note": "" if cert.success else _short(cert.message)})
            raw[(scaling, solver)] = {"status": cert.status, "verify": verdict}
    return rows, raw


def peak_mb(fn):
    """tracemalloc peak of one call of fn(), MB (numpy arrays and Python objects)."""
    import tracemalloc
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1] / 1e6
    finally:
        tracemalloc.stop()


def dense_modal_verify(cert):
    """The old verify route's linear algebra on the modal data (for the ratio only):
    dense N x N coupling, ``eigh``, ``U^T U - I`` and the residual ``S U - U lam``."""
    from momex_opt.certify.models import symmetric_coupling
    md = cert.modal
    S = symmetric_coupling(md["masses"], md["links"], md["stiffness"]) / md["n"] ** 2
    lam, U = np.linalg.eigh(S)
    R = S @ U - U * lam[None, :]
    f = np.linalg.norm(U.T @ U - np.eye(lam.size))
    return float(np.linalg.norm(R)), float(f)


def scale_table(failures):
    rows, raw = [], {}
    for N in progress(SCALE_SIZES, desc="certify scale: N", unit="size"):
        eq = chain(N)
        kp, kd = SCALE_GAIN_FACTOR * mx.critical_gain(eq), eq.n
        wall, calls, cert = timed(lambda: mx.certify(eq, kp, kd, method="modal", check=False),
                                  min_total=0.0, max_calls=1)
        verdict, vms, why = check(cert)
        _consistency(failures, f"scale N={N} certify", cert, verdict, why, None,
                     block_abscissa(eq, kp, kd) if N <= 2000 else None)
        mem = peak_mb(lambda: mx.certify(eq, kp, kd, method="modal", check=False))
        rows.append({"N": N, "call": "certify", "route": "modal", "wall s": _s(wall),
                     "calls": calls, "peak MB": f"{mem:.3g}", "status": cert.status,
                     "verify": verdict, "rate [n]": f"{cert.decay_rate / eq.n:.4f}",
                     "note": f"kp = {SCALE_GAIN_FACTOR:g} critical" if verdict == "pass"
                     else _short(why)})
        raw[(N, "certify")] = {"wall": wall, "mem": mem, "status": cert.status,
                               "success": cert.success, "verify": verdict}
        if not cert.success:
            continue
        wall, calls, _ = timed(cert.verify, min_total=1.0, max_calls=3)
        mem = peak_mb(cert.verify)
        rows.append({"N": N, "call": "verify", "route": "O(N) (Sturm)", "wall s": _s(wall),
                     "calls": calls, "peak MB": f"{mem:.3g}", "status": cert.status,
                     "verify": "pass", "rate [n]": f"{cert.decay_rate / eq.n:.4f}",
                     "note": f"eig bound {cert.margins['eig_error_bound']:.2e}"})
        raw[(N, "verify")] = {"wall": wall, "mem": mem}
        old = dataclass_copy_without_eigenvalues(cert)
        wall, calls, _ = timed(old.verify, min_total=1.0, max_calls=3)
        mem = peak_mb(old.verify)
        rows.append({"N": N, "call": "verify", "route": "O(N) (LAPACK eigs)",
                     "wall s": _s(wall), "calls": calls, "peak MB": f"{mem:.3g}",
                     "status": cert.status, "verify": "pass",
                     "rate [n]": f"{cert.decay_rate / eq.n:.4f}",
                     "note": "file without modal.eigenvalues"})
        raw[(N, "verify_lapack")] = {"wall": wall, "mem": mem}
        if N == DENSE_REFERENCE_N:
            wall, calls, _ = timed(lambda: dense_modal_verify(cert), min_total=0.0,
                                   max_calls=1)
            mem = peak_mb(lambda: dense_modal_verify(cert))
            rows.append({"N": N, "call": "verify", "route": "old dense (eigh)",
                         "wall s": _s(wall), "calls": calls, "peak MB": f"{mem:.3g}",
                         "status": "-", "verify": "-", "rate [n]": "-",
                         "note": "linear algebra of the old route only"})
            raw[(N, "dense")] = {"wall": wall, "mem": mem}
    A = np.diag([-1e15, -1.0])
    wall, calls, cert = timed(lambda: mx.certify_model(A, np.zeros((2, 1)), np.zeros((1, 2)),
                                                       check=False), min_total=0.3)
    verdict, vms, why = check(cert)
    _consistency(failures, "scale diag(-1e15, -1)", cert, verdict, why, None, -1.0)
    rows.append({"N": "-", "call": "certify_model diag(-1e15, -1)", "route": cert.solver,
                 "wall s": _s(wall), "calls": calls, "peak MB": "-", "status": cert.status,
                 "verify": verdict, "rate [n]": "-",
                 "note": f"rate {cert.decay_rate:.4g} 1/s (exact sup 1)" if cert.success
                 else _short(cert.message)})
    raw["diag"] = {"status": cert.status, "verify": verdict}
    return rows, raw


def dataclass_copy_without_eigenvalues(cert):
    """The same certificate as an older file would hold it (no modal.eigenvalues)."""
    import dataclasses
    from momex_opt.certify.certificate import model_hash
    modal = {k: v for k, v in cert.modal.items() if k != "eigenvalues"}
    return dataclasses.replace(cert, modal=modal,
                               model_hash=model_hash(None, modal, cert.problem))


def _consistency(failures, label, cert, verdict, why, sigma, alpha):
    """Correctness: success <=> verify passes; a certified rate below -abscissa."""
    if bool(cert.success) != (verdict == "pass"):
        failures.append(f"{label}: success={cert.success} but verify {verdict} {why}")
    if cert.success and alpha is not None and not cert.decay_rate < -alpha:
        failures.append(f"{label}: certified rate {cert.decay_rate:.6e} >= -abscissa")
    if cert.success and sigma is not None and not math.isclose(cert.decay_rate, sigma,
                                                              rel_tol=1e-12):
        failures.append(f"{label}: certified rate {cert.decay_rate:.6e} != requested "
                            f"{sigma:.6e}")


# ------------------------------------------------------------------ run
def warm_up():
    """Import cvxpy and run each solver once on N = 2 (not timed)."""
    eq = chain(2)
    kp, kd = gains(eq)
    for solver in SYNTH_SOLVERS:
        mx.certify(eq, kp, kd, method="lmi", solver=solver, check=False)
        mx.synthesize_gains(eq, decay_rate=SYNTH_RATE_N * eq.n, structure="uniform",
                            solver=solver, check=False)


def _run(verbose=False):
    failures = []
    tables, raws = {}, {}
    if set(TABLES) & {"analysis", "synthesis", "conditioning"}:
        warm_up()
    for name, fn in progress((("analysis", analysis_table), ("modal", modal_table),
                              ("synthesis", synthesis_table),
                              ("conditioning", conditioning_table), ("scale", scale_table)),
                             desc="certify tables", unit="table"):
        if name not in TABLES:
            continue
        t0 = time.perf_counter()
        rows, raw = fn(failures)
        tables[name] = [{c: r.get(c, "") for c in COLUMNS[name]} for r in rows]
        raws[name] = raw
        if verbose:
            print(f"  [{name} measured in {time.perf_counter() - t0:.1f} s]", flush=True)
    return tables, raws, failures


def rows():
    """Every row of the four tables, one list (the ``table`` key names the table)."""
    tables, _, _ = _run()
    return [{"table": name, **r} for name, rs in tables.items() for r in rs]


def _good(r):
    return r.get("status") == "optimal" and r.get("success") and r.get("verify") == "pass"


def ratio_lines(raws):
    out = []
    sc = raws.get("scale", {})
    new, dense = sc.get((DENSE_REFERENCE_N, "verify")), sc.get((DENSE_REFERENCE_N, "dense"))
    if new and dense:
        out.append(f"N={DENSE_REFERENCE_N} modal verify: O(N) route {new['wall']:.3g} s, "
                   f"{new['mem']:.3g} MB / old dense linear algebra {dense['wall']:.3g} s, "
                   f"{dense['mem']:.3g} MB (time x{dense['wall'] / new['wall']:.3g} faster, "
                   f"memory x{dense['mem'] / new['mem']:.3g} less)")
    if "analysis" not in raws:
        return out
    a = raws["analysis"]
    modal = a.get((GOAL_N, "modal", None))
    for solver in LMI_SOLVERS:
        full = a.get((GOAL_N, "lmi", solver))
        if modal and full:
            r = modal["wall"] / full["wall"]
            out.append(f"N={GOAL_N}: modal {modal['wall']:.3g} s / full LMI ({solver}) "
                       f"{full['wall']:.3g} s = {r:.3g} (full/modal = {1 / r:,.0f}x)")
    return out


def goal_lines(raws):
    out = []
    sc = raws.get("scale", {})
    v, c = sc.get((GOAL_SCALE_N, "verify")), sc.get((GOAL_SCALE_N, "certify"))
    if v:
        met = v["wall"] < GOAL_VERIFY_S and v["mem"] < GOAL_VERIFY_MB
        out.append(f"N={GOAL_SCALE_N} modal verify(): {v['wall']:.3g} s, peak "
                   f"{v['mem']:.3g} MB (< {GOAL_VERIFY_S:g} s, < {GOAL_VERIFY_MB:g} MB): "
                   f"{'MET' if met else 'NOT MET'}")
    if c:
        met = _good(c) and c["wall"] < GOAL_CERTIFY_S
        out.append(f"N={GOAL_SCALE_N} modal certify(): {c['wall']:.3g} s, {c['status']}, "
                   f"verify {c['verify']} (< {GOAL_CERTIFY_S:g} s): "
                   f"{'MET' if met else 'NOT MET'}")
    a, s, m = (raws.get(k, {}) for k in ("analysis", "synthesis", "modal"))
    for route, solver in [("lmi", x) for x in LMI_SOLVERS] + [("modal", None)]:
        r = a.get((GOAL_N, route, solver))
        if r is None:
            continue
        met = _good(r) and r["wall"] < GOAL_ANALYSIS_S
        label = f"{route} {solver}" if solver else route
        out.append(f"N={GOAL_N} analysis {label}: {r['wall']:.3g} s, {r['status']}, verify "
                   f"{r['verify']} (< {GOAL_ANALYSIS_S:g} s, optimal, verified): "
                   f"{'MET' if met else 'NOT MET'}")
    for structure in STRUCTURES:
        for solver in SYNTH_SOLVERS:
            r = s.get((GOAL_N, structure, solver))
            if r is None:
                continue
            if r["wall"] is None:
                out.append(f"N={GOAL_N} synthesis {structure} {solver}: skipped (est. "
                           f"{_s(r['est'])} s): NOT MET")
                continue
            met = _good(r) and r["wall"] < GOAL_SYNTHESIS_S
            out.append(f"N={GOAL_N} synthesis {structure} {solver}: {r['wall']:.3g} s, "
                       f"{r['status']}, verify {r['verify']} (< {GOAL_SYNTHESIS_S:g} s, "
                       f"optimal, verified): {'MET' if met else 'NOT MET'}")
    for label in ("search", "fixed 0.5"):
        r = m.get((GOAL_MODAL_N, label))
        if r is None:
            continue
        met = _good(r) and r["wall"] < GOAL_MODAL_S
        out.append(f"N={GOAL_MODAL_N} modal ({label} rate): {r['wall']:.3g} s, {r['status']}, "
                   f"verify {r['verify']} (< {GOAL_MODAL_S:g} s): {'MET' if met else 'NOT MET'}")
    return out


def main():
    import clarabel
    import cvxpy
    import scs
    from .run import format_table
    print(f"Tables: {', '.join(TABLES)} (MOMEX_BENCH_CERTIFY_TABLES)")
    t0 = time.perf_counter()
    print(f"Certificates for equal chains (1000 kg, 10 m) on Orbit(radius={ORBIT.radius:g} m), "
          f"n = {ORBIT.n:.6g} rad/s; kp = {GAIN_FACTOR:g} critical_gain, kd = n; analysis at "
          f"sigma = {RATE_FRACTION:g} (-spectral abscissa), synthesis at {SYNTH_RATE_N:g} n")
    print(f"cvxpy {cvxpy.__version__}, clarabel {clarabel.__version__}, scs {scs.__version__}, "
          f"numpy {np.__version__}, scipy {scipy.__version__}, {os.cpu_count()} CPUs, "
          f"load average {os.getloadavg()[0]:.2f} (other load skews the timings); "
          f"SCS time limit {SCS_LIMIT_S:g} s per solve; synthesis skipped when est. > "
          f"{SKIP_S:g} s", flush=True)
    tables, raws, failures = _run(verbose=True)
    titles = {"analysis": "Analysis LMI (one solve at a fixed rate) and the modal route",
              "modal": "Modal route, large N",
              "synthesis": f"Synthesis, synthesize_gains(eq, decay_rate={SYNTH_RATE_N:g} n)",
              "conditioning": "Conditioning: certify_model(A, B, K) raw vs scaled",
              "scale": f"Scale: modal certify/verify, kp = {SCALE_GAIN_FACTOR:g} critical "
                       f"gain, kd = n; a stiff dense model"}
    for name, rs in tables.items():
        print(f"\n{titles[name]}:")
        print(format_table(rs))
    print("\nRatios (same run): modal vs full (dense) LMI route at the same fixed rate; O(N) vs "
          "old dense modal verify:")
    for line in ratio_lines(raws):
        print("  " + line)
    print("\nGoals:")
    for line in goal_lines(raws):
        print("  " + line)
    print(f"Checks: {'all passed' if not failures else 'SOME FAILED'} (success <=> verify() "
          f"passes; certified rate = requested and < -spectral abscissa; block abscissa = "
          f"dense eigvals to {ABSCISSA_RTOL:g} for N <= {max(LMI_SIZES)}).")
    for f in failures:
        print("  FAILED: " + f)
    print(f"Total {time.perf_counter() - t0:.1f} s; load average now {os.getloadavg()[0]:.2f}")
    return not failures


if __name__ == "__main__":
    raise SystemExit(0 if main() else 1)
