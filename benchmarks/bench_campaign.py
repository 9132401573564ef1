"""Benchmark of campaigns (issue 12): runs per second serially and on Dask with 1 and 2
worker processes, and the per-task overhead of Dask, in one run.

Case: ``problems/campaigns/eq45_pd_smoke.toml`` shortened to ``RUNS`` runs of 1 orbit
without the per-period actuator noise (the Eq. (45) pair, PD at 5 n^2 with J2, every
other dispersion of that file): a short run, where Dask's overhead weighs most.

Rows
----
* ``serial``: ``Campaign.run(workers=1)``, in this process.
* ``dask_1``, ``dask_2``: ``Campaign.run(scheduler=...)`` on a ``LocalCluster`` of 1 and
  2 processes (one thread each), started before the clock (its start-up,
  ``cluster_start_s``, is reported apart: it is paid once per campaign, not per run).
* ``dask_task_overhead``: the wall time per task of ``N_EMPTY`` empty tasks on one
  worker, submitted and gathered as the campaign does (``submit`` + ``as_completed``).

``runs_per_s`` counts the runs over the wall time of ``run`` (draws, simulations, the
Parquet writes, the manifest). The check: ``dask_2`` at least ``MIN_SPEEDUP`` = 1.7 x
``dask_1`` (the same machinery on one worker; ``speedup_vs_serial`` is shown too). The campaign folders are temporary. Run: ``python -m benchmarks.run
campaign``. On a machine shared with other jobs the rates, and the speedup, are lower
than on an idle one: the output states the load average.
"""

import logging
import os
import tempfile
import time
from pathlib import Path

from momex_opt.campaign import Campaign

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "problems" / "campaigns" / "eq45_pd_smoke.toml"
RUNS = 48
N_EMPTY = 400
MIN_SPEEDUP = 1.7
COLUMNS = ("name", "workers", "runs", "wall_s", "runs_per_s", "s_per_run",
           "speedup_vs_dask_1", "speedup_vs_serial", "cluster_start_s")


def campaign(runs=RUNS):
    """The benchmark's campaign (module docstring)."""
    c = Campaign.from_toml(SMOKE)
    d = c.dispersions.to_dict()
    d.update(alpha_noise_rel=0.0, thrust_noise_rel=0.0, noise_period=None)
    return Campaign(problem=c.problem, runs=runs, seed=c.seed, orbits=1.0, j2=True,
                    controller=c.controller, dispersions=d, tolerance=c.tolerance,
                    isp=c.isp, block_size=8, name="bench")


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
    """One row per mode (module docstring)."""
    from distributed import Client, LocalCluster

    out = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        c = campaign()
        c.run_one(0)                      # imports and caches warm in this process
        t0 = time.perf_counter()
        c.run(tmp / "serial", workers=1, progress=False)
        wall = time.perf_counter() - t0
        out.append({"name": "serial", "workers": 1, "runs": RUNS, "wall_s": wall})
        overhead = None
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
                t0 = time.perf_counter()
                c.run(tmp / f"dask{n}", scheduler=cluster.scheduler_address, progress=False)
                wall = time.perf_counter() - t0
            finally:
                cluster.close()
            out.append({"name": f"dask_{n}", "workers": n, "runs": RUNS, "wall_s": wall,
                        "cluster_start_s": start})
    base = out[1]["wall_s"]
    for r in out:
        r["runs_per_s"] = r["runs"] / r["wall_s"]
        r["s_per_run"] = r["wall_s"] / r["runs"]
        r["speedup_vs_dask_1"] = base / r["wall_s"]
        r["speedup_vs_serial"] = out[0]["wall_s"] / r["wall_s"]
    out.append({"name": "dask_task_overhead", "workers": 1, "runs": N_EMPTY,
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
    speed = r[2]["speedup_vs_dask_1"]
    per_run = r[0]["s_per_run"]
    print(f"\nload average before the run: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on "
          f"{os.cpu_count()} CPUs; Dask per-task overhead {r[3]['s_per_run'] * 1e3:.2f} ms "
          f"= {r[3]['s_per_run'] / per_run:.1%} of a serial 1-orbit run ({per_run:.3f} s)")
    ok = speed >= MIN_SPEEDUP
    print(f"speedup at 2 workers: {speed:.2f}x (required >= {MIN_SPEEDUP}x): "
          f"{'ok' if ok else 'BELOW'}")
    return ok


if __name__ == "__main__":
    import sys
    sys.exit(0 if main() else 1)
