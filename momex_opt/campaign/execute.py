"""Running a campaign: serially, on a local Dask cluster, or on any Dask scheduler.

Every run is one task (:func:`momex_opt.campaign.runner.run_one` on the campaign,
scattered once to every worker). Rows come back as runs finish; a block of
``block_size`` runs is written to the Parquet dataset as soon as all its runs are in
(:mod:`momex_opt.campaign.store`). Resuming reads which blocks exist and flies only
the runs of the others, so a killed campaign loses at most the runs of its unfinished
blocks. The rows depend only on the spec (:mod:`momex_opt.campaign.draws`), never on
the worker count, the order in which runs finish, or a restart.
"""

import logging
import os
import time
from pathlib import Path

from .._validate import integer_value, shown
from ..exceptions import InputError, MomexError
from ..progress import get_logger, progress as progress_bar
from ..results import write_manifest
from . import store
from .runner import run_one

_log = get_logger("campaign")


def _task(campaign, index):
    """The Dask task: one run (module-level, so workers import it by name)."""
    return run_one(campaign, index)


class _Writer:
    """Collects rows per block and writes each block once it is complete."""

    def __init__(self, folder, campaign, bar):
        self.folder, self.campaign, self.bar = folder, campaign, bar
        self.pending = {}
        self.failures = 0
        self.done = 0
        self.run_time = 0.0

    def add(self, row):
        c = self.campaign
        b = row["run"] // c.block_size
        rows = self.pending.setdefault(b, [])
        rows.append(row)
        self.done += 1
        self.failures += not row["success"]
        if row["wall_time_s"] == row["wall_time_s"]:      # NaN for a failed task
            self.run_time += row["wall_time_s"]
        if len(rows) == len(store.block_runs(c, b)):
            store.write_block(self.folder, c, b, rows)
            del self.pending[b]
        self.bar.set_postfix(failed=self.failures, refresh=False)
        self.bar.update(1)


#: Most local worker processes: each is a Python process holding the campaign (scattered
#: to every worker) and several sockets to the scheduler, so far beyond the machine's
#: CPUs (today's largest nodes have a few hundred) a LocalCluster of that many exhausts
#: memory or the default 1024 open files; more workers than CPUs make nothing faster.
MAX_WORKERS = 1024


def _validate_workers(workers, scheduler):
    if scheduler is not None and not (isinstance(scheduler, str) and scheduler):
        raise InputError(f"scheduler = {scheduler!r}: must be a Dask scheduler address "
                         f"('tcp://host:8786') or None (local)", field="scheduler")
    if workers is None:
        return None if scheduler else max(1, os.cpu_count() or 1)
    w = integer_value(workers)        # numpy integers too; bools are not counts
    if w is None or w < 1:
        raise InputError(f"workers = {shown(workers)!r}: must be an integer >= 1",
                         field="workers")
    workers = w
    if workers > MAX_WORKERS:
        raise InputError(f"workers = {shown(workers)}: must be <= MAX_WORKERS = {MAX_WORKERS} "
                         f"(local processes; this machine has {os.cpu_count() or '?'} CPUs)",
                         field="workers")
    if scheduler is not None:
        raise InputError(f"workers = {shown(workers)}: the workers of an external scheduler are "
                         f"its own; give workers only for the local cluster",
                         field="workers")
    return workers


def run_campaign(campaign, out, scheduler=None, workers=None, resume=True, progress=None,
                 call=None):
    """Fly ``campaign`` into the folder ``out`` (:mod:`~momex_opt.campaign.store` layout).

    Parameters
    ----------
    campaign : Campaign
    out : str or pathlib.Path
        The campaign folder: new (or empty), or one holding this campaign (same
        :attr:`~Campaign.spec_hash`) to resume or to read back if it is finished.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``); its workers must
        have momex_opt installed. None: local.
    workers : int, optional
        Local worker processes (a ``LocalCluster(processes=True, threads_per_worker=1)``);
        1 runs serially in this process, without Dask; at most :data:`MAX_WORKERS`.
        Default: the CPU count.
    resume : bool
        Continue an unfinished campaign found in ``out`` (False: refuse it).
    progress : bool, optional
        Show the progress bar (runs done, failures, ETA); default automatic
        (:func:`momex_opt.progress.progress`).
    call : str or list of str, optional
        The command recorded in the manifest (default: a description of this call).

    Returns
    -------
    CampaignResult
        Read back from ``out`` (``already_finished`` is True when nothing was run
        because the folder held the finished campaign).

    Raises
    ------
    InputError
        A bad ``workers``/``scheduler``, or a folder that holds another campaign, an
        unfinished one with ``resume=False``, or foreign files, or a scheduler that does
        not answer within :data:`SCHEDULER_TIMEOUT` s; before any run or file is written.
    """
    workers = _validate_workers(workers, scheduler)
    folder = Path(out)
    started = time.time()
    client = None
    if scheduler is not None and not (folder / store.MANIFEST_NAME).is_file():
        client = connect(scheduler)         # before anything is written: fail fast
    try:
        return _run(campaign, folder, scheduler, workers, resume, progress, call, started,
                    client)
    finally:
        if client is not None:
            client.close()


def _run(campaign, folder, scheduler, workers, resume, progress, call, started, client):
    from .result import CampaignResult

    state = store.prepare(folder, campaign, resume)
    if state == "finished":
        _log.info("campaign %s in %s is finished: nothing to do", campaign.name, folder)
        return CampaignResult(folder, already_finished=True)
    store.remove_temporaries(folder)
    done = store.completed_blocks(folder, campaign)
    todo = [i for b in range(store.nblocks(campaign)) if b not in done
            for i in store.block_runs(campaign, b)]
    resumed = campaign.total_runs - len(todo)
    if resumed:
        _log.info("resuming %s: %d of %d runs already done", campaign.name, resumed,
                  campaign.total_runs)
    if campaign.kind == "trajectory" and todo:
        campaign.plan()                    # solved once here, shipped to every worker
    bar = progress_bar(total=len(todo), desc=f"campaign {campaign.name}", unit="run",
                       enabled=progress)
    writer = _Writer(folder, campaign, bar)
    with bar:
        if not todo:
            pass
        elif scheduler is None and workers == 1:
            for i in todo:
                writer.add(run_one(campaign, i))
        else:
            workers = _run_dask(campaign, todo, writer, scheduler, workers, client)
    if writer.pending:                      # every block is complete once all runs are in
        raise RuntimeError(f"blocks {sorted(writer.pending)} were left incomplete")
    mode = "serial" if scheduler is None and workers == 1 else (
        scheduler or "LocalCluster(processes=True, threads_per_worker=1)")
    files = [p for p in (campaign.path, campaign.problem.path) if p is not None]
    write_manifest(folder, call or [f"Campaign({campaign.name!r}).run(out={str(folder)!r}, "
                                    f"scheduler={scheduler!r}, workers={workers!r})"],
                   problem_files=files, seeds={"root": campaign.seed}, started=started,
                   extra={"spec_hash": campaign.spec_hash, "scheduler": mode,
                          "workers": workers, "runs_total": campaign.total_runs,
                          "runs_this_session": len(todo), "runs_resumed": resumed,
                          "failures_this_session": writer.failures,
                          "run_wall_time_sum_s": writer.run_time,
                          "block_size": campaign.block_size})
    return CampaignResult(folder)


#: Seconds to wait for an external Dask scheduler before giving up.
SCHEDULER_TIMEOUT = 10.0


def connect(scheduler, timeout=SCHEDULER_TIMEOUT):
    """A client of the Dask scheduler at ``scheduler``.

    Raises
    ------
    InputError
        A malformed address, or no scheduler answering within ``timeout`` seconds.
    """
    from distributed import Client

    try:
        return Client(scheduler, timeout=timeout)
    except Exception as e:
        raise InputError(f"scheduler = {scheduler!r}: cannot connect ({type(e).__name__}: "
                         f"{e})", field="scheduler") from None


def dask_client(scheduler=None, workers=None):
    """``(client, cluster)``: a client of ``scheduler``, or of a new quiet local cluster
    of ``workers`` processes (one thread each); ``cluster`` is None for a scheduler."""
    from distributed import Client, LocalCluster

    if scheduler is not None:
        return connect(scheduler), None
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           silence_logs=logging.ERROR, dashboard_address=":0")
    return Client(cluster), cluster


def _run_dask(campaign, todo, writer, scheduler, workers, client=None):
    """Fly ``todo`` on Dask (on ``client`` if given: the caller closes it); returns the
    number of workers used."""
    from distributed import as_completed

    own = client is None
    if own:
        client, cluster = dask_client(scheduler, workers)
    else:
        cluster = None
    try:
        nworkers = len(client.scheduler_info().get("workers", {})) or workers
        shared = client.scatter(campaign, broadcast=True, hash=False)
        tag = campaign.spec_hash[:10]
        futures = {client.submit(_task, shared, i, key=f"momex-run-{tag}-{i}", pure=False): i
                   for i in todo}
        lost = []
        for fut in as_completed(futures):
            i = futures[fut]
            try:
                row = fut.result()
            except Exception as e:
                # a lost worker, a pickling error: an accident of the cluster, not a
                # result of the spec; its block is not written, so a resume retries it
                _log.warning("run %d: task failed: %s", i, e)
                lost.append((i, e))
                continue
            finally:
                fut.release()
            writer.add(row)
        if lost:
            i, e = min(lost, key=lambda x: x[0])
            raise MomexError(f"{len(lost)} run(s) of campaign {campaign.name} failed as Dask "
                             f"tasks, not as simulations (first: run {i}: "
                             f"{type(e).__name__}: {e}); their blocks were not written, the "
                             f"others are kept: resume to retry them")
        return nworkers
    finally:
        if own:
            client.close()
        if cluster is not None:
            cluster.close()
