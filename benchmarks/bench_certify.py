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

COLUMNS = {
    "analysis": ("N", "route", "solver", "rate [n]", "wall s", "solver s", "iters",
                 "status", "success", "verify", "verify ms", "note"),
    "modal": ("N", "rate", "rate [n]", "rate/-abscissa", "wall s", "calls", "verify ms",
              "status", "success", "verify"),
    "synthesis": ("N", "structure", "solver", "wall s", "solver s", "iters", "status",
                  "success", "verify", "rate [n]", "abscissa [n]", "note"),
    "conditioning": ("model", "scaling", "solver", "wall s", "iters", "status", "success",
                     "verify", "rate [n]", "note"),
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
    for N in LMI_SIZES:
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
    for N in MODAL_SIZES:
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
    for N in LMI_SIZES:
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
    warm_up()
    for name, fn in (("analysis", analysis_table), ("modal", modal_table),
                     ("synthesis", synthesis_table), ("conditioning", conditioning_table)):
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
    a = raws["analysis"]
    modal = a.get((GOAL_N, "modal", None))
    out = []
    for solver in LMI_SOLVERS:
        full = a.get((GOAL_N, "lmi", solver))
        if modal and full:
            r = modal["wall"] / full["wall"]
            out.append(f"N={GOAL_N}: modal {modal['wall']:.3g} s / full LMI ({solver}) "
                       f"{full['wall']:.3g} s = {r:.3g} (full/modal = {1 / r:,.0f}x)")
    return out


def goal_lines(raws):
    out = []
    a, s, m = raws["analysis"], raws["synthesis"], raws["modal"]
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
              "conditioning": "Conditioning: certify_model(A, B, K) raw vs scaled"}
    for name, rs in tables.items():
        print(f"\n{titles[name]}:")
        print(format_table(rs))
    print("\nModal route vs full (dense) LMI route, same fixed rate:")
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
