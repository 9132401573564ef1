"""The shared progress switch and the run manifest (momex_opt.progress, results)."""

import json
import subprocess
import time

import pytest

import momex_opt
from momex_opt import progress as pg
from momex_opt import results


@pytest.fixture(autouse=True)
def _reset():
    yield
    pg.set_progress(None)


def test_progress_order_of_switches(monkeypatch):
    monkeypatch.setenv("MOMEX_PROGRESS", "1")
    assert pg.progress_enabled() is True
    monkeypatch.setenv("MOMEX_PROGRESS", "0")
    assert pg.progress_enabled() is False
    pg.set_progress(True)                     # the CLI switch beats the environment
    assert pg.progress_enabled() is True
    assert pg.progress_enabled(False) is False   # the call site beats both
    monkeypatch.delenv("MOMEX_PROGRESS")
    pg.set_progress(None)
    # pytest captures stderr: not a terminal, so automatic means off
    assert pg.progress_enabled() is False
    with pytest.raises(TypeError, match="enabled must be True, False or None"):
        pg.set_progress("yes")


def test_disabled_bar_prints_nothing(capsys):
    assert list(pg.progress(range(3), desc="x")) == [0, 1, 2]
    with pg.progress(total=10, desc="manual") as bar:
        bar.update(10)
    assert capsys.readouterr().err == ""


def test_enabled_bar_writes_to_stderr(capsys):
    for _ in pg.progress(range(2), desc="shown", enabled=True):
        pass
    assert "shown" in capsys.readouterr().err


def test_manifest_fields(tmp_path):
    prob = tmp_path / "p.toml"
    prob.write_bytes(b"[orbit]\nradius = 6.8e6\n")
    t0 = time.time() - 1.5
    path = results.write_manifest(tmp_path, ["momex", "simulate", str(prob)],
                                  problem_files=[prob], seeds={"root": 7}, started=t0,
                                  extra={"quick": True})
    m = json.loads(path.read_text())
    assert m["format"] == results.MANIFEST_FORMAT
    assert m["momex_opt"] == momex_opt.__version__
    assert m["call"] == ["momex", "simulate", str(prob)]
    import hashlib
    assert m["problem_files"] == [{"path": str(prob.resolve()),
                                   "sha256": hashlib.sha256(prob.read_bytes()).hexdigest()}]
    assert m["seeds"] == {"root": 7} and m["quick"] is True
    assert 1.5 <= m["wall_time_s"] < 60
    import numpy, platform
    assert m["versions"]["numpy"] == numpy.__version__
    assert m["python"] == platform.python_version()
    # the git commit of this checkout, when the tests run from one
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=momex_opt.__path__[0],
                          capture_output=True, text=True)
    if head.returncode == 0 and m["git"] is not None:
        assert m["git"]["commit"] == head.stdout.strip()
    # a second manifest in the same folder is refused, the first kept
    with pytest.raises(FileExistsError):
        results.write_manifest(tmp_path, "again")
    assert json.loads(path.read_text())["seeds"] == {"root": 7}
    with pytest.raises(ValueError, match="extra key 'call'"):
        results.build_manifest("x", extra={"call": "y"})


def test_git_commit_outside_a_checkout(tmp_path):
    assert results.git_commit(tmp_path) is None
