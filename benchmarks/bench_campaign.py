"""Benchmark of campaigns (issue 12): runs per second serially and on Dask with 1 and 2
worker processes, and the per-task overhead of Dask, in one run.

Cases (both 1-orbit runs of the Eq. (45) pair, PD at 5 n^2 with J2,
``problems/campaigns/eq45_pd_smoke.toml``):

* ``smoke``: the file as it is, ``RUNS_SMOKE`` runs, with its per-period actuator noise
  (every 60 s noise step is a discontinuity for the continuous PD law: ~1.4 s of CPU a
  run);
* ``cheap``: the same without the per-period noise (bias and the other dispersions
  kept), ``RUNS_CHEAP`` runs of ~0.04 s of CPU, where Dask's overhead weighs most.

Rows, per case
--------------
* ``serial``: ``Campaign.run(workers=1)``, in this process.
* ``dask_1``, ``dask_2``: ``Campaign.run(scheduler=...)`` on a ``LocalCluster`` of 1 and
  2 processes (one thread each), started before the clock (its start-up,
  ``cluster_start_s``, is reported apart: it is paid once per campaign, not per run).
* ``dask_task_overhead``: the wall time per task of ``N_EMPTY`` empty tasks on one
  worker, submitted and gathered as the campaign does (``submit`` + ``as_completed``).

``runs_per_s`` counts the runs over the wall time of ``run`` (draws, simulations, the
Parquet writes, the manifest). The check: on the ``smoke`` case, ``dask_2`` at least
``MIN_SPEEDUP`` = 1.7 x ``dask_1`` (the same machinery on one worker;
``speedup_vs_serial`` is shown too). The campaign folders are temporary. Run: ``python
-m benchmarks.run campaign``. On a machine shared with other jobs the rates, and the
speedup, are lower than on an idle one: the output states the load average.
"""

import logging
import os
import tempfile
import time
from pathlib import Path

from momex_opt.campaign import Campaign

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "problems" / "campaigns" / "eq45_pd_smoke.toml"
RUNS_SMOKE = 16
RUNS_CHEAP = 48
N_EMPTY = 400
MIN_SPEEDUP = 1.7
COLUMNS = ("case", "name", "workers", "runs", "wall_s", "runs_per_s", "s_per_run",
           "speedup_vs_dask_1", "speedup_vs_serial", "cluster_start_s")


def campaign(case):
    """The benchmark's campaign of ``case`` ("smoke" or "cheap"; module docstring)."""
    c = Campaign.from_toml(SMOKE)
    d = c.dispersions.to_dict()
    if case == "cheap":
        d.update(alpha_noise_rel=0.0, thrust_noise_rel=0.0, noise_period=None)
    return Campaign(problem=c.problem, runs=RUNS_SMOKE if case == "smoke" else RUNS_CHEAP,
                    seed=c.seed, orbits=1.0, j2=True, controller=c.controller,
                    dispersions=d, tolerance=c.tolerance, isp=c.isp, block_size=4,
                    name=f"bench-{case}")


def _empty(i):
    return i


def _overhead(client):
    from distributed import as_completed

    futs = [client.submit(_empty, i, pure=False) for i in range(N_EMPTY)]   # warm-up
    for f in as_completed(futs):
        f.result()
    t0 = time.perf_counter()
    futs = [client.submit(_empty, i, pure=False) for i in range(N_EMPTY)]
    for f in as_completed(futs):
        f.result()
    return (time.perf_counter() - t0) / N_EMPTY


def rows():
    """One row per case and mode, then the task overhead (module docstring)."""
    from distributed import Client, LocalCluster

    cases = {name: campaign(name) for name in ("smoke", "cheap")}
    out = []
    overhead = None
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for name, c in cases.items():
            c.run_one(0)                  # imports and caches warm in this process
            t0 = time.perf_counter()
            c.run(tmp / f"{name}-serial", workers=1, progress=False)
            out.append({"case": name, "name": "serial", "workers": 1, "runs": c.total_runs,
                        "wall_s": time.perf_counter() - t0})
        for n in (1, 2):
            t0 = time.perf_counter()
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   silence_logs=logging.ERROR, dashboard_address=":0")
            try:
                with Client(cluster) as client:
                    client.run(lambda: __import__("momex_opt.campaign"))
                    start = time.perf_counter() - t0
                    if n == 1:
                        overhead = _overhead(client)
                for name, c in cases.items():
                    t0 = time.perf_counter()
                    c.run(tmp / f"{name}-dask{n}", scheduler=cluster.scheduler_address,
                          progress=False)
                    out.append({"case": name, "name": f"dask_{n}", "workers": n,
                                "runs": c.total_runs, "wall_s": time.perf_counter() - t0,
                                "cluster_start_s": start})
            finally:
                cluster.close()
    for r in out:
        same = {x["name"]: x["wall_s"] for x in out if x["case"] == r["case"]}
        r["runs_per_s"] = r["runs"] / r["wall_s"]
        r["s_per_run"] = r["wall_s"] / r["runs"]
        r["speedup_vs_dask_1"] = same["dask_1"] / r["wall_s"]
        r["speedup_vs_serial"] = same["serial"] / r["wall_s"]
    out.sort(key=lambda r: (r["case"] != "smoke", r["workers"], r["name"] != "serial"))
    out.append({"case": "-", "name": "dask_task_overhead", "workers": 1, "runs": N_EMPTY,
                "wall_s": overhead * N_EMPTY, "s_per_run": overhead,
                "runs_per_s": 1 / overhead})
    return out


def _fmt(v):
    if isinstance(v, float):
        return f"{v:.4g}"
    return "" if v is None else str(v)


def main():
    from benchmarks.run import format_table

    load = os.getloadavg()
    r = rows()
    print(format_table([{k: _fmt(row.get(k)) for k in COLUMNS} for row in r], COLUMNS))
    get = {(x["case"], x["name"]): x for x in r}
    over = get["-", "dask_task_overhead"]["s_per_run"]
    print(f"\nload average before the run: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on "
          f"{os.cpu_count()} CPUs; Dask per-task overhead {over * 1e3:.2f} ms = "
          f"{over / get['cheap', 'serial']['s_per_run']:.1%} of a serial cheap run, "
          f"{over / get['smoke', 'serial']['s_per_run']:.2%} of a smoke run")
    speed = get["smoke", "dask_2"]["speedup_vs_dask_1"]
    ok = speed >= MIN_SPEEDUP
    print(f"speedup at 2 workers (smoke, 1-orbit runs): {speed:.2f}x (required >= "
          f"{MIN_SPEEDUP}x): {'ok' if ok else 'BELOW'}; cheap runs: "
          f"{get['cheap', 'dask_2']['speedup_vs_dask_1']:.2f}x")
    return ok


if __name__ == "__main__":
    import sys
    sys.exit(0 if main() else 1)
