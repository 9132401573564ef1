"""Critical gain of long chains: modal O(N) route against the dense 4N x 4N route.

``critical_gain(eq) = lambda_max(G) + 3 n^2`` uses the tridiagonal form of the
coupling and one bisection (``stebz``) for the top eigenvalue. The dense comparison
is ``numpy.linalg.eigvals`` of the open-loop in-plane matrix
``A = inplane_matrices(eq, kp=0)[0]`` (4N states). See ``benchmarks/README.md`` for
what each column means.

Run alone with ``python -m benchmarks.bench_stability`` or with every benchmark via
``python -m benchmarks.run``. Environment:

* ``MOMEX_BENCH_DENSE_LIMIT_S`` -- skip the dense route when its O(N^3) estimate
  (from the largest N measured so far, either chain kind) exceeds this many seconds
  (default 60). Sizes up to the goal size N = 1000 always run, so that the goal's
  speedup is measured, not estimated.
"""

import gc
import math
import os
import statistics
import time
import timeit
import tracemalloc

import numpy as np
import scipy

from momex_opt import Orbit, chain_equilibrium, critical_gain, paper_gain_bound
from momex_opt.linear import coupling_matrix, inplane_matrices
from momex_opt.progress import progress

ORBIT = Orbit(radius=6800e3)
SIZES = (10, 100, 1000, 10000)
SEED = 20240601
DENSE_LIMIT_S = float(os.environ.get("MOMEX_BENCH_DENSE_LIMIT_S", "60"))
COLUMNS = ("chain", "N", "kc [n^2]", "modal ms", "warm ms", "dense ms", "speedup",
           "modal KiB", "dense MiB", "modal B/sat", "dense rel.err", "checks")
RTOL = 1e-9            # agreement required between the two routes
BRACKET_MAX_N = 100    # closed-loop A check (two more dense eigvals) up to this N
BRACKET_REL = 1e-6     # kp = kc (1 -/+ BRACKET_REL) must be unstable / stable

# goal to report against
GOAL_N = 1000
GOAL_MS = 5.0
GOAL_SPEEDUP = 1000.0


# ------------------------------------------------------------------ chains
def chain_maker(kind, N):
    """A function building the chain's Equilibrium afresh (its chains() not cached).

    ``"equal"``: 100 kg satellites 10 m apart. ``"random"``: masses U(50, 150) kg,
    spacings U(5, 15) m, drawn from a generator seeded with (SEED, N).
    """
    if kind == "equal":
        m, d = np.full(N, 100.0), np.full(N - 1, 10.0)
    elif kind == "random":
        rng = np.random.default_rng([SEED, N])
        m, d = rng.uniform(50.0, 150.0, N), rng.uniform(5.0, 15.0, N - 1)
    else:
        raise ValueError(kind)
    return lambda: chain_equilibrium(m, d, ORBIT)


# ------------------------------------------------------------------ modal route
def time_modal_cold(make, repeats):
    """Median time of critical_gain on a fresh Equilibrium (construction not timed).

    An Equilibrium caches chains(), so the first call on it is the one a user pays;
    gc is off during the call, as in timeit.
    """
    critical_gain(make())               # warm imports / LAPACK, not the cache
    times = []
    for _ in range(repeats):
        eq = make()
        gc_was = gc.isenabled()
        gc.disable()
        try:
            t0 = time.perf_counter()
            critical_gain(eq)
            times.append(time.perf_counter() - t0)
        finally:
            if gc_was:
                gc.enable()
    return statistics.median(times)


def time_modal_warm(eq, repeat=5):
    """timeit median per call, repeated on the same Equilibrium (chains() cached)."""
    timer = timeit.Timer(lambda: critical_gain(eq))
    number, _ = timer.autorange()
    return statistics.median(timer.repeat(repeat=repeat, number=number)) / number


def traced_peak(fn):
    """Peak bytes traced by tracemalloc while fn() runs (above what was live before)."""
    gc.collect()
    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        tracemalloc.reset_peak()
        fn()
        return tracemalloc.get_traced_memory()[1] - base
    finally:
        tracemalloc.stop()


# ------------------------------------------------------------------ dense route
def dense_route(eq, min_total=1.0, max_repeats=7):
    """Time and traced peak of the dense route: build A, then numpy.linalg.eigvals(A).

    One traced run gives the peak (building A plus eigvals) and a first timing of
    eigvals alone (tracemalloc sees only a few allocations inside eigvals, so it does
    not slow the LAPACK call). Cheaper sizes are then re-timed untraced: timeit-style
    (autorange, median of 5) under 10 ms, else single calls while the total stays
    under ``min_total`` s. Returns (median seconds, peak bytes).
    """
    box = {}

    def run():
        A = inplane_matrices(eq, kp=0.0)[0]
        t0 = time.perf_counter()
        np.linalg.eigvals(A)
        box["t"] = time.perf_counter() - t0

    peak = traced_peak(run)
    first = box["t"]
    if first >= min_total:
        return first, peak
    A = inplane_matrices(eq, kp=0.0)[0]
    if first < 0.01:
        timer = timeit.Timer(lambda: np.linalg.eigvals(A))
        number, _ = timer.autorange()
        return statistics.median(timer.repeat(repeat=5, number=number)) / number, peak
    times = []
    while len(times) < max_repeats and (len(times) < 3 or sum(times) + first <= min_total):
        t0 = time.perf_counter()
        np.linalg.eigvals(A)
        times.append(time.perf_counter() - t0)
    return statistics.median(times), peak


def dense_critical_gain(eq):
    """lambda_max from dense eigvals of G = coupling_matrix(eq), plus 3 n^2."""
    lam = np.linalg.eigvals(coupling_matrix(eq))
    return float(lam.real.max()) + 3.0 * eq.n**2


def bracket_ok(eq, kc):
    """Closed-loop dense check: A(kp, kd=n) unstable just below kc, stable just above."""
    def abscissa(kp):
        return float(np.linalg.eigvals(inplane_matrices(eq, kp=kp, kd=eq.n)[0]).real.max())
    return abscissa(kc * (1 - BRACKET_REL)) > 0 > abscissa(kc * (1 + BRACKET_REL))


# ------------------------------------------------------------------ run
def _fmt_time(s):
    if s >= 3600:
        return f"{s:,.0f} s = {s / 3600:.1f} h"
    return f"{s:.0f} s" if s >= 100 else f"{s:.3g} s"


def _fmt_num(x):
    """3 significant digits below 100, whole numbers with thousands separators above."""
    return f"{x:.3g}" if x < 100 else f"{x:,.0f}"


def _fmt_bytes(b):
    for unit, k in (("GiB", 30), ("MiB", 20), ("KiB", 10)):
        if b >= 2**k:
            return f"{b / 2**k:.3g} {unit}"
    return f"{b:.0f} B"


def measure(kind, N, dense_ref):
    """One table row; ``dense_ref`` is (N, seconds, peak bytes) of the largest dense run."""
    make = chain_maker(kind, N)
    eq = make()
    n2 = eq.n**2
    kc = critical_gain(eq)
    cold = time_modal_cold(make, repeats=31 if N <= 1000 else 11)
    warm = time_modal_warm(eq)
    peak = traced_peak(lambda e=make(): critical_gain(e))
    checks, ok = [], True

    if kind == "equal":   # closed form N(N-1)/2 + 3 (Eq. 38, exact here)
        good = math.isclose(kc, paper_gain_bound(N, eq.n), rel_tol=RTOL)
        checks.append("formula ok" if good else "formula FAIL")
        ok &= good

    row = {"chain": kind, "N": N, "kc [n^2]": f"{kc / n2:.10g}",
           "modal ms": f"{cold * 1e3:.3f}", "warm ms": f"{warm * 1e3:.3f}"}
    est = None if dense_ref is None else dense_ref[1] * (N / dense_ref[0]) ** 3
    if N > GOAL_N and (est is None or est > DENSE_LIMIT_S):
        if est is None:   # nothing measured to extrapolate from: do not risk it
            row["dense ms"], dense_mib = "skipped (no estimate)", "skipped"
        else:
            est_mem = dense_ref[2] * (N / dense_ref[0]) ** 2
            row["dense ms"] = f"skipped (est. {_fmt_time(est)})"
            dense_mib = f"skipped (est. {_fmt_bytes(est_mem)})"
        row.update({"speedup": "-", "dense rel.err": "-"})
        new_ref, t_dense = dense_ref, None
    else:
        t_dense, dpeak = dense_route(eq)
        err = abs(dense_critical_gain(eq) - kc) / kc
        good = err <= RTOL
        ok &= good
        checks.append("dense ok" if good else "dense FAIL")
        if N <= BRACKET_MAX_N:
            good = bracket_ok(eq, kc)
            ok &= good
            checks.append("A-bracket ok" if good else "A-bracket FAIL")
        row.update({"dense ms": _fmt_num(t_dense * 1e3), "speedup": _fmt_num(t_dense / cold) + "x",
                    "dense rel.err": f"{err:.1e}"})
        dense_mib = f"{dpeak / 2**20:.4g}"
        new_ref = (N, t_dense, dpeak) if dense_ref is None or N >= dense_ref[0] else dense_ref
    row.update({"modal KiB": f"{peak / 1024:.4g}", "modal B/sat": f"{peak / N:.0f}",
                "dense MiB": dense_mib, "checks": ", ".join(checks) or "-"})
    raw = {"kind": kind, "N": N, "cold": cold, "warm": warm, "peak": peak,
           "dense": t_dense}
    return {c: row[c] for c in COLUMNS}, raw, new_ref, ok


def _run(sizes=SIZES, kinds=("equal", "random"), verbose=False):
    rows, raws, ok = [], [], True
    ref = None
    for kind, N in progress([(k, n) for k in kinds for n in sizes], desc="stability",
                            unit="size"):
        t0 = time.perf_counter()
        row, raw, ref, good = measure(kind, N, ref)
        rows.append(row)
        raws.append(raw)
        ok &= good
        if verbose:
            print(f"  [{kind} N={N} measured in {time.perf_counter() - t0:.1f} s]",
                  flush=True)
    return rows, raws, ok


def rows():
    """The benchmark table, one dict per (chain, N)."""
    return _run()[0]


def _goal_lines(raws):
    out = []
    for kind in sorted({r["kind"] for r in raws}, key=["equal", "random"].index):
        by_n = {r["N"]: r for r in raws if r["kind"] == kind}
        g = by_n.get(GOAL_N)
        if g is not None:
            t_ms = g["cold"] * 1e3
            out.append(f"{kind}: N={GOAL_N} modal {t_ms:.3f} ms (warm {g['warm'] * 1e3:.3f} ms)"
                       f" < {GOAL_MS:g} ms: {'MET' if t_ms < GOAL_MS else 'NOT MET'}")
            if g["dense"] is None:
                out.append(f"{kind}: N={GOAL_N} speedup: dense route skipped, NOT MEASURED")
            else:
                sp = g["dense"] / g["cold"]
                out.append(f"{kind}: N={GOAL_N} speedup {sp:.3g}x >= {GOAL_SPEEDUP:g}x: "
                           f"{'MET' if sp >= GOAL_SPEEDUP else 'NOT MET'}")
        ns = sorted(by_n)[-2:]     # two largest sizes: past the fixed overhead
        if len(ns) == 2:
            lo, hi = by_n[ns[0]], by_n[ns[1]]
            slope = math.log(hi["peak"] / lo["peak"]) / math.log(ns[1] / ns[0])
            out.append(f"{kind}: modal peak memory grows as N^{slope:.2f} from N={ns[0]} to "
                       f"{ns[1]} ({lo['peak'] / ns[0]:.0f} -> {hi['peak'] / ns[1]:.0f} B/sat; "
                       f"linear = 1): {'MET' if slope <= 1.1 else 'NOT MET'}")
    return out


def main():
    t0 = time.perf_counter()
    print(f"critical_gain (modal, O(N)) vs numpy.linalg.eigvals of the open-loop 4N x 4N A;"
          f" Orbit(radius={ORBIT.radius:g} m), n = {ORBIT.n:.6g} rad/s")
    print(f"numpy {np.__version__}, scipy {scipy.__version__}, {os.cpu_count()} CPUs, "
          f"load average {os.getloadavg()[0]:.2f} (other load skews the timings); "
          f"dense skipped when est. > {DENSE_LIMIT_S:g} s", flush=True)
    table, raws, ok = _run(verbose=True)
    from .run import format_table
    print()
    print(format_table(table))
    print()
    print("Goal (modal cold time; speedup = dense eigvals time / modal cold time):")
    for line in _goal_lines(raws):
        print("  " + line)
    print(f"Checks: {'all passed' if ok else 'SOME FAILED'} (dense rel.err <= {RTOL:g}).")
    print("Note: tracemalloc does not see LAPACK buffers malloc'd inside numpy.linalg.eigvals"
          " (a copy of A, 8 (4N)^2 bytes, plus workspace): the dense peak is a lower bound.")
    print(f"Total {time.perf_counter() - t0:.1f} s; load average now {os.getloadavg()[0]:.2f}")
    return ok


if __name__ == "__main__":
    raise SystemExit(0 if main() else 1)
