"""Campaigns on Dask (issue 12): the same Parquet table, bit for bit (every column but
the wall-clock timings, ``TIMING_COLUMNS``), serially, on a local cluster of 2 worker
processes made by ``Campaign.run(workers=2)``, on an external scheduler, and when a
Dask campaign is interrupted and resumed. Runs are short (0.2 orbit) and few; the
clusters are shut down by their fixture or by ``run`` itself.
"""

import logging

import pytest

distributed = pytest.importorskip("distributed")

from momex_opt.campaign import TIMING_COLUMNS, store  # noqa: E402

from test_campaign import compared, small  # noqa: E402


@pytest.fixture(scope="module")
def cluster():
    c = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                 silence_logs=logging.ERROR, dashboard_address=":0")
    try:
        yield c
    finally:
        c.close()


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    return small(runs=7).run(tmp_path_factory.mktemp("serial") / "out", workers=1,
                             progress=False)


def test_timing_columns_are_the_only_ones_left_out(serial):
    assert set(TIMING_COLUMNS) <= set(serial.table.column_names)
    assert all(c.endswith("_s") and ("wall" in c or "solve_time" in c) for c in TIMING_COLUMNS)


def test_two_local_workers_give_the_serial_table(serial, tmp_path):
    res = small(runs=7).run(tmp_path / "w2", workers=2, progress=False)
    assert res.manifest["workers"] == 2
    assert res.manifest["scheduler"].startswith("LocalCluster")
    assert compared(res.table).equals(compared(serial.table))
    # the files themselves: the same block names, each the same rows
    assert sorted(p.name for p in (tmp_path / "w2" / "data").iterdir()) == \
        sorted(p.name for p in (serial.folder / "data").iterdir())


def test_external_scheduler_interrupted_then_resumed(serial, cluster, tmp_path, monkeypatch):
    address = cluster.scheduler_address
    real, calls = store.write_block, []

    def stop_after_one(*a, **kw):
        if calls:
            raise KeyboardInterrupt
        calls.append(a[2])
        return real(*a, **kw)

    monkeypatch.setattr(store, "write_block", stop_after_one)
    with pytest.raises(KeyboardInterrupt):
        small(runs=7).run(tmp_path / "ext", scheduler=address, progress=False)
    monkeypatch.setattr(store, "write_block", real)
    assert len(list((tmp_path / "ext" / "data").glob("block-*"))) == 1
    res = small(runs=7).run(tmp_path / "ext", scheduler=address, progress=False)
    assert res.manifest["runs_resumed"] == 2 and res.manifest["workers"] == 2
    assert res.manifest["scheduler"] == address
    assert compared(res.table).equals(compared(serial.table))
    # the scheduler is still usable: the client was closed, not the cluster
    with distributed.Client(address) as client:
        assert client.submit(sum, [1, 2]).result() == 3
