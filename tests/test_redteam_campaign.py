"""Red-team attacks on the campaign code (issue 12): spec validation, determinism,
failure isolation, the never-overwritten folder, the statistics and the CLI.

Each test asserts the behaviour the docs (docs/campaigns.md, the module docstrings)
promise, so it fails where the code breaks the promise. Campaigns are tiny (0.05-0.2
orbit, 2-4 runs); the one Dask test starts a 2-process LocalCluster through
``Campaign.run`` (which shuts it down).
"""

import json
import math
import os
import shutil
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from momex_opt.campaign import (TIMING_COLUMNS, Campaign, CampaignResult, Dispersions,
                                draw_inputs, wilson_interval)
from momex_opt.campaign import runner as runner_mod
from momex_opt.campaign import store
from momex_opt.exceptions import InputError, ProblemFileError, SolveFailed
from momex_opt.sim import PDController

from test_campaign import DISP, EQ45, GOOD, compared, small, write

ROOT = Path(__file__).resolve().parents[1]


def tiny(runs=3, **kw):
    kw.setdefault("orbits", 0.1)
    return small(runs=runs, **kw)


def same_rows(a, b):
    """Two rows (dicts) equal on every column but the timings (NaN == NaN)."""
    for k, v in a.items():
        if k in TIMING_COLUMNS:
            continue
        w = b[k]
        if isinstance(v, float) and math.isnan(v):
            assert isinstance(w, float) and math.isnan(w), k
        else:
            assert v == w, k


# ----------------------------------------------------------------- 1. spec validation
@pytest.mark.parametrize("kw, field", [
    (dict(runs=True), "runs"), (dict(runs=2.0), "runs"), (dict(runs="2"), "runs"),
    (dict(runs=10**12), "runs"), (dict(runs=10**5000), "runs"),
    (dict(runs=10**7, controller={"kind": "pd"}, sweep={"kp_n2": [5.0, 6.0]}), "sweep"), (dict(seed=-1), "seed"), (dict(seed=True), "seed"),
    (dict(seed=1.0), "seed"), (dict(orbits=math.inf), "orbits"),
    (dict(orbits=math.nan), "orbits"), (dict(orbits=0), "orbits"), (dict(orbits=-1), "orbits"),
    (dict(orbits="1"), "orbits"), (dict(j2=1), "j2"), (dict(tolerance=0), "tolerance"),
    (dict(block_size=0), "block_size"), (dict(control_period=-1.0), "control_period"),
    (dict(dispersions={**DISP, "initial_sigma": [math.nan] * 6}), "initial_sigma[0]"),
    (dict(dispersions={**DISP, "initial_sigma": [0.0] * 7}), "initial_sigma"),
    (dict(dispersions={**DISP, "initial_sigma": [True] + [0.0] * 5}), "initial_sigma[0]"),
    (dict(dispersions={**DISP, "mass_rel_sigma": "0.1"}), "mass_rel_sigma"),
    (dict(dispersions={**DISP, "mass_rel_sigma": -0.1}), "mass_rel_sigma"),
    (dict(dispersions={**DISP, "inclination_deg": [60, 30]}), "inclination_deg"),
    (dict(dispersions={**DISP, "inclination_deg": [-200, 30]}), "inclination_deg"),
    (dict(dispersions={**DISP, "noise_period": 0}), "noise_period"),
    (dict(dispersions={**DISP, "bogus": 1}), "bogus"),
    (dict(controller={"kind": "mpc", "dt": 60.0, "horizon": 0}, control_period=None),
     "horizon"),
    (dict(controller={"kind": "mpc", "dt": -60.0}, control_period=None), "dt"),
    (dict(controller={"kind": "trajectory"}), "problem"),
    (dict(controller={"kind": "pd"}, sweep={"kp_n2": []}), "kp_n2"),
    (dict(controller={"kind": "pd"}, sweep={"kp_n2": [5, 5.0]}), "kp_n2"),
    (dict(controller={"kind": "pd"}, sweep={"kp_n2": ["5"]}), "kp_n2[0]"),
    (dict(controller={"kind": "pd"}, sweep={"bogus": [1.0]}), "bogus"),
    (dict(sweep={"kp_n2": [5.0, 6.0]}), "kp_n2"),
    (dict(problem=EQ45.parent), "problem"), (dict(problem=EQ45.parent / "nope.toml"), "problem"),
])
def test_python_spec_errors_hold(kw, field):
    with pytest.raises(InputError) as e:
        tiny(**kw)
    assert e.value.field == field


def test_state_feedback_gain_refuses_strings_and_booleans():
    K = [[0.0] * 8 for _ in range(4)]
    for bad in ("1e-6", True):
        K2 = [row[:] for row in K]
        K2[0][0] = bad
        with pytest.raises(InputError) as e:
            tiny(controller={"kind": "state_feedback", "K": K2})
        assert e.value.field == "K[0][0]" and repr(bad) in str(e.value)


def test_title_must_be_a_string(tmp_path):
    path = write(tmp_path, GOOD.replace("j2 = true", "j2 = true\ntitle = 5"))
    with pytest.raises(ProblemFileError) as e:
        Campaign.from_toml(path)
    assert e.value.field == "campaign.title"
    with pytest.raises(InputError):
        tiny(title=["x"])
    with pytest.raises(InputError):
        tiny(name=5)


def test_initial_sigma_must_be_ordered():
    with pytest.raises(InputError) as e:
        Dispersions(initial_sigma={0.01, 0.02, 0.03, 0.04, 0.05, 0.06})
    assert e.value.field == "initial_sigma"
    with pytest.raises(InputError) as e:
        Dispersions(inclination_deg={60.0, 30.0})
    assert e.value.field == "inclination_deg"
    assert Dispersions(initial_sigma=np.full(6, 0.01)).initial_sigma == (0.01,) * 6


def test_campaign_file_symlink_loop_is_a_problem_file_error(tmp_path):
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    a.symlink_to(b)
    b.symlink_to(a)
    with pytest.raises(ProblemFileError, match="a.toml"):
        Campaign.from_toml(a)
    # a problem path that loops is named too
    path = write(tmp_path, GOOD.replace("PROBLEM", str(a)))
    with pytest.raises(ProblemFileError, match="campaign.problem"):
        Campaign.from_toml(path)


@pytest.mark.parametrize("data", [b"\xff\xfe[campaign]\n", b"[campaign\nruns = 1\n", b""])
def test_unreadable_campaign_file_is_clear(tmp_path, data):
    p = tmp_path / "bad.toml"
    p.write_bytes(data)
    with pytest.raises(ProblemFileError, match=str(p)):
        Campaign.from_toml(p)


# ----------------------------------------------------------------- 2. reproducibility
def test_more_runs_keep_the_first_draws_and_rows():
    """docs: inputs of sample s come from SeedSequence(seed).spawn(runs)[s].spawn(2)[0]:
    independent of ``runs``, so runs=2 and runs=4 share samples 0 and 1."""
    a, b = tiny(runs=2), tiny(runs=4)
    for s in range(2):
        ref = np.random.default_rng(np.random.SeedSequence(7).spawn(4)[s].spawn(2)[0])
        want = ref.standard_normal((2, 6)) * np.asarray(a.dispersions.initial_sigma)
        assert np.array_equal(draw_inputs(a, s).initial, want)
        assert np.array_equal(draw_inputs(b, s).initial, want)
    same_rows(a.run_one(1), b.run_one(1))


def test_different_seeds_draw_differently():
    a, b = tiny(seed=1), tiny(seed=2)
    assert not np.array_equal(draw_inputs(a, 0).initial, draw_inputs(b, 0).initial)
    assert draw_inputs(a, 0).inclination != draw_inputs(b, 0).inclination


def test_sweep_key_order_is_part_of_the_spec_hash():
    """Two grids in another key order number their points differently (run i is another
    flight), so they are different specs: equal hashes would let a resume mix them."""
    ctrl = {"kind": "pd"}
    a = tiny(runs=2, controller=ctrl, sweep={"kp_n2": [5.0, 8.0], "kd_n": [0.0, 1.0]})
    b = tiny(runs=2, controller=ctrl, sweep={"kd_n": [0.0, 1.0], "kp_n2": [5.0, 8.0]})
    assert a.points[1] != b.points[1]
    assert a.spec_hash != b.spec_hash


def test_block_size_does_not_change_rows(tmp_path):
    a = tiny(runs=3, block_size=1).run(tmp_path / "a", workers=1, progress=False)
    b = tiny(runs=3, block_size=3).run(tmp_path / "b", workers=1, progress=False)
    assert compared(a.table).equals(compared(b.table))


def test_mpc_rows_do_not_depend_on_run_order():
    c = tiny(runs=2, controller={"kind": "mpc", "dt": 60.0, "horizon": 5},
             control_period=None, dispersions={"initial_sigma": [0.01] * 3 + [1e-5] * 3})
    first = c.run_one(1)
    c.run_one(0)
    same_rows(first, c.run_one(1))


def test_two_dask_workers_equal_serial_and_run_alone(tmp_path):
    c = tiny(runs=4, orbits=0.05)
    ser = c.run(tmp_path / "s", workers=1, progress=False)
    par = c.run(tmp_path / "p", workers=2, progress=False)
    assert par.manifest["workers"] == 2
    assert compared(par.table).equals(compared(ser.table))
    same_rows(c.run_one(2), par.table.slice(2, 1).to_pylist()[0])


# ----------------------------------------------------------------- 3. failure isolation
class _Boom(PDController):
    def command(self, t, hill):
        if t > 30.0:
            raise ZeroDivisionError("controller blew up")
        return super().command(t, hill)


class _SolverFails(PDController):
    def command(self, t, hill):
        raise SolveFailed("QP infeasible (red team)")


@pytest.mark.parametrize("cls, status, text", [
    (_Boom, "error", "ZeroDivisionError: controller blew up"),
    (_SolverFails, "solver_failed", "QP infeasible"),
])
def test_failing_controller_is_a_row_and_not_a_success(tmp_path, monkeypatch, cls, status,
                                                       text):
    monkeypatch.setattr(runner_mod, "PDController", cls)
    res = tiny(runs=2).run(tmp_path / "out", workers=1, progress=False)
    df = res.to_pandas()
    assert df["status"].tolist() == [status] * 2 and not df["success"].any()
    assert all(text in m for m in df["message"])
    assert not df["within_tolerance"].any()
    s = res.summary()[0]
    assert s["p_success"][0] == 0.0 and s["p_within_tolerance"][0] == 0.0
    assert s["status_counts"] == {status: 2}
    assert res.probability(below=1e9)[0]["k"] == 0


class _NaNThrust(PDController):
    def command(self, t, hill):
        c = super().command(t, hill)
        if t > 30.0:
            return type(c)(thrust=np.full((2, 3), np.nan), alpha=c.alpha)
        return c


def test_controller_gone_non_finite_mid_run_is_not_a_bad_dispersion(monkeypatch):
    """docs: bad_dispersion is 'a start the simulator refuses'; a law that returns NaN
    40 s into the run is the controller's failure (error, the message names it)."""
    monkeypatch.setattr(runner_mod, "PDController", _NaNThrust)
    row = tiny(runs=1).run_one(0)
    assert row["status"] == "error" and not row["success"]
    assert "non-finite thrust" in row["message"]


def test_runaway_is_a_hill_limit_row():
    c = tiny(runs=2, controller={"kind": "pd", "kp_n2": 0.0}, orbits=0.2, control_period=None,
             dispersions={"initial_sigma": [0, 0, 0, 3000.0, 3000.0, 0]})
    for i in range(2):
        row = c.run_one(i)
        assert not row["success"] and row["within_tolerance"] is False
        assert row["status"] in ("hill_limit", "bad_dispersion"), row["status"]


def test_summary_uses_every_run_as_documented(tmp_path, monkeypatch):
    real = runner_mod.simulate
    c = tiny(runs=4)
    bad = draw_inputs(c, 2).inclination

    def flaky(eq, **kw):
        if kw["inclination"] == bad:
            raise RuntimeError("boom")
        return real(eq, **kw)

    monkeypatch.setattr(runner_mod, "simulate", flaky)
    res = c.run(tmp_path / "o", workers=1, progress=False)
    s = res.summary()[0]
    assert s["runs"] == 4 and s["p_success"][0] == 0.75
    lo, hi = wilson_interval(3, 4)
    assert s["p_success"][1:] == (lo, hi)
    assert s["max_inplane_dev_m"] is not None
    p = res.probability(below=1.0)[0]
    assert p["n"] == 4 and p["k"] == int(res.to_pandas()["within_tolerance"].sum())


# ----------------------------------------------------------------- 4. never overwritten
@pytest.fixture
def finished(tmp_path):
    c = tiny(runs=4)
    c.run(tmp_path / "a", workers=1, progress=False)
    return c, tmp_path / "a"


def test_finished_folder_with_a_missing_block_is_not_read_as_results(finished):
    c, out = finished
    (out / "data" / store.block_name(1)).unlink()
    with pytest.raises(InputError, match="block"):
        CampaignResult(out)
    with pytest.raises(InputError, match="block"):
        c.run(out, workers=1, progress=False)


def test_hand_edited_campaign_json_is_detected(finished):
    c, out = finished
    spec = json.loads((out / "campaign.json").read_text())
    spec["spec"]["tolerance"] = 1e-9          # the hash left as it was
    (out / "campaign.json").write_text(json.dumps(spec))
    with pytest.raises(InputError, match="campaign.json"):
        CampaignResult(out)
    with pytest.raises(InputError, match="campaign.json"):
        c.run(out, workers=1, progress=False)


@pytest.mark.parametrize("name, text", [("campaign.json", "not json {"),
                                        ("campaign.json", "[1, 2]"),
                                        ("manifest.json", "not json {")])
def test_garbage_json_is_a_clear_error(finished, name, text):
    c, out = finished
    (out / name).write_text(text)
    with pytest.raises(InputError, match=name):
        c.run(out, workers=1, progress=False)


def test_hand_edited_manifest_is_detected(finished):
    c, out = finished
    m = json.loads((out / "manifest.json").read_text())
    m["spec_hash"] = "0" * 64
    (out / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(InputError, match="manifest.json"):
        CampaignResult(out)


def _unfinished(finished, tmp_path):
    c, out = finished
    cut = tmp_path / "cut"
    shutil.copytree(out, cut)
    (cut / "manifest.json").unlink()
    (cut / "data" / store.block_name(1)).unlink()
    return c, out, cut


def test_resume_refuses_a_block_from_another_campaign(finished, tmp_path):
    c, out, cut = _unfinished(finished, tmp_path)
    other = tiny(runs=4, seed=99).run(tmp_path / "b", workers=1, progress=False)
    shutil.copy(other.folder / "data" / store.block_name(0), cut / "data" / store.block_name(0))
    with pytest.raises(InputError, match=store.block_name(0)):
        c.run(cut, workers=1, progress=False)


def test_resume_refuses_a_bit_flipped_block(finished, tmp_path):
    c, out, cut = _unfinished(finished, tmp_path)
    p = cut / "data" / store.block_name(0)
    v = CampaignResult(out).to_pandas().loc[0, "max_inplane_dev_m"]
    data = bytearray(p.read_bytes())
    i = bytes(data).find(struct.pack("<d", v))
    assert i > 0
    data[i + 7] ^= 0x01
    p.write_bytes(bytes(data))
    with pytest.raises(InputError, match=store.block_name(0)):
        c.run(cut, workers=1, progress=False)


@pytest.mark.parametrize("damage", ["truncate", "garbage_file", "garbage_block"])
def test_resume_refuses_damaged_data(finished, tmp_path, damage):
    c, out, cut = _unfinished(finished, tmp_path)
    p = cut / "data" / store.block_name(0)
    if damage == "truncate":
        p.write_bytes(p.read_bytes()[:100])
    elif damage == "garbage_file":
        (cut / "data" / "notes.txt").write_text("x")
    else:
        p.write_bytes(b"garbage" * 50)
    with pytest.raises(InputError):
        c.run(cut, workers=1, progress=False)


def test_changed_spec_into_the_same_folder_is_refused(finished):
    c, out = finished
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    for other in (tiny(runs=5), tiny(runs=4, tolerance=2.0), tiny(runs=4, block_size=3)):
        with pytest.raises(InputError, match="another campaign"):
            other.run(out, workers=1, progress=False)
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before


def test_problem_file_edited_during_a_run_does_not_split_the_campaign(tmp_path, monkeypatch):
    """The spec hash is that of the problem that was loaded: an edit of the file on disk
    while the campaign runs must not give the blocks, campaign.json and the manifest
    different hashes (the finished folder would then not read back)."""
    prob = tmp_path / "p.toml"
    prob.write_text(EQ45.read_text())
    c = tiny(runs=4, problem=prob)
    h = c.spec_hash
    real, calls = store.write_block, []

    def edit_after_first(*a, **kw):
        out = real(*a, **kw)
        if not calls:
            prob.write_text(EQ45.read_text() + "\n# edited while running\n")
        calls.append(1)
        return out

    monkeypatch.setattr(store, "write_block", edit_after_first)
    res = c.run(tmp_path / "o", workers=1, progress=False)
    assert c.spec_hash == h and res.manifest["spec_hash"] == h and res.nrows == 4


# ----------------------------------------------------------------- 5. statistics
@pytest.mark.parametrize("k, n", [(0, 1), (1, 1), (0, 40), (40, 40), (0, 10**9),
                                  (10**9, 10**9), (1, 10**12), (3, 7)])
def test_wilson_against_scipy(k, n):
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    lo, hi = wilson_interval(k, n)
    assert lo == pytest.approx(ci.low, rel=1e-9, abs=1e-300)
    assert hi == pytest.approx(ci.high, rel=1e-9, abs=1e-300)
    # the bounds at the edges are exact: k = 0 has low 0, k = n has high 1
    if k == 0:
        assert lo == 0.0
    if k == n:
        assert hi == 1.0


@pytest.mark.parametrize("below", [math.nan, "1", True])
def test_probability_refuses_a_bad_threshold(finished, below):
    """below = NaN silently gave P = 0 (every comparison false); "1" a numpy TypeError."""
    c, out = finished
    with pytest.raises(InputError) as e:
        CampaignResult(out).probability(below=below)
    assert e.value.field == "below"


# ----------------------------------------------------------------- 6. CLI
def _momex(*args, timeout=60):
    t0 = time.time()
    p = subprocess.run([sys.executable, "-m", "momex_opt.cli", *args], capture_output=True,
                       text=True, timeout=timeout, cwd=ROOT)
    return p, time.time() - t0


SMOKE = str(ROOT / "problems" / "campaigns" / "eq45_pd_smoke.toml")


@pytest.mark.parametrize("flags", [["--workers", "0"], ["--workers", "-1"],
                                   ["--workers", "x"]])
def test_cli_bad_workers(tmp_path, flags):
    p, _ = _momex("campaign", SMOKE, *flags, "--out", str(tmp_path / "o"))
    assert p.returncode != 0 and "workers" in p.stderr and "Traceback" not in p.stderr
    assert not (tmp_path / "o").exists()


def test_cli_out_is_a_file(tmp_path):
    f = tmp_path / "f"
    f.write_text("keep")
    p, _ = _momex("campaign", SMOKE, "--workers", "1", "--out", str(f))
    assert p.returncode != 0 and "Traceback" not in p.stderr and "a file" in p.stderr
    assert f.read_text() == "keep"


def test_cli_out_that_cannot_be_created(tmp_path):
    blocker = tmp_path / "f"
    blocker.write_text("keep")
    for out in (blocker / "sub", Path("/proc/momex-redteam/out")):
        p, _ = _momex("campaign", SMOKE, "--workers", "1", "--quiet", "--out", str(out))
        assert p.returncode == 2 and "Traceback" not in p.stderr, p.stderr[-300:]
        assert "cannot create" in p.stderr and str(out) in p.stderr
    assert blocker.read_text() == "keep"


@pytest.mark.parametrize("address", ["garbage", "tcp://127.0.0.1:1"])
def test_cli_bad_scheduler_fails_fast_and_clearly(tmp_path, address):
    p, dt = _momex("campaign", SMOKE, "--scheduler", address, "--quiet", "--out",
                   str(tmp_path / "o"))
    assert p.returncode != 0
    assert "Traceback" not in p.stderr, p.stderr[-500:]
    lines = [l for l in p.stderr.splitlines() if l.strip()]
    assert len(lines) == 1 and address in lines[0] and "scheduler" in lines[0]
    assert dt < 25, dt
    assert not (tmp_path / "o").exists()      # nothing written for a run that never started


class _CrashingCampaign(Campaign):
    """Kills the worker process that flies run 1 (as an OOM kill or a preempted node
    would); harmless in the client process."""

    def split(self, index):
        if index == 1 and os.getpid() != self._client_pid:
            os._exit(17)
        return super().split(index)


def test_lost_worker_is_not_frozen_into_the_results(tmp_path):
    """A worker lost under a run is an accident of the cluster, not a result of the
    spec: the run must not be stored as a final 'error' row that no resume retries
    (rows depend only on the spec)."""
    import dask

    c = tiny(runs=2, orbits=0.05, block_size=2)
    ref = c.run(tmp_path / "ref", workers=1, progress=False)
    c.__class__ = _CrashingCampaign
    c._client_pid = os.getpid()
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        try:
            res = c.run(tmp_path / "o", workers=2, progress=False)
            rows = res.to_pandas()["status"].tolist()
        except Exception as e:        # refusing to finish (to be resumed) is fine too
            rows = [type(e).__name__]
    assert "error" not in rows, rows
    c.__class__ = Campaign
    done = c.run(tmp_path / "o", workers=1, progress=False)
    assert compared(done.table).equals(compared(ref.table))
