"""Bad input to the momex command: one line naming the path or option, exit 2.

Each case asserts the exception type, the field it names, and the rule in the message
(issue 8, "Bad input across the API and CLI").
"""

from pathlib import Path
import os
import signal
import subprocess
import sys
import time

import pytest

import momex_opt as mx
from momex_opt.cli import main

ROOT = Path(__file__).resolve().parents[1]
EQ45 = str(ROOT / "problems" / "eq45_two_craft.toml")
ORBIT = mx.Orbit(radius=6800e3)


# ---------- CLI
def test_cli_negative_kd_refused(capsys):
    assert main(["stability", EQ45, "--kd", "-1"]) == 2
    err = capsys.readouterr().err
    assert "--kd -1.0: must be finite and >= 0" in err and "Traceback" not in err


def test_cli_problem_path_is_a_folder(tmp_path, capsys):
    assert main(["equilibrium", str(tmp_path)]) == 2
    assert "a folder, not a problem file" in capsys.readouterr().err


def test_cli_problem_not_utf8(tmp_path, capsys):
    f = tmp_path / "latin1.toml"
    f.write_bytes("title = 'caf\xe9'\n".encode("latin-1"))
    assert main(["equilibrium", str(f)]) == 2
    assert "not UTF-8 text" in capsys.readouterr().err


@pytest.mark.parametrize("make_out, rule", [
    (lambda d: d / "missing" / "c.json", "does not exist"),
    (lambda d: d / ("x" * 300 + ".json"), "longer than"),
    (lambda d: d, "exists; results are written to new files only"),
])
def test_cli_certify_checks_out_before_solving(tmp_path, capsys, monkeypatch, make_out, rule):
    # the solver must not run: make certify() fail loudly if it is reached
    cert_pkg = sys.modules["momex_opt.certify"]   # the attribute momex_opt.certify is the function

    def boom(*a, **k):
        raise AssertionError("certify() ran before --out was checked")
    monkeypatch.setattr(cert_pkg, "certify", boom)
    out = make_out(tmp_path)
    assert main(["certify", EQ45, "--kp-n2", "5", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert rule in err and "--out" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT])
def test_cli_signal_leaves_no_partial_folder(tmp_path, sig):
    # reproduce builds its results in a hidden .reproduce-*.partial folder; a signal
    # while it runs must remove it (before, SIGTERM and SIGHUP left it behind)
    out = tmp_path / "results"
    proc = subprocess.Popen([sys.executable, "-m", "momex_opt.cli", "reproduce", "--out",
                             str(out), "--problems", str(ROOT / "problems")],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, cwd=tmp_path)
    deadline = time.monotonic() + 60
    while not list(out.glob(".reproduce-*.partial")):
        assert proc.poll() is None, proc.stderr.read().decode()
        assert time.monotonic() < deadline, "reproduce never started its folder"
        time.sleep(0.02)
    proc.send_signal(sig)
    code = proc.wait(timeout=60)
    err = proc.stderr.read().decode()
    assert code == 128 + sig, err
    assert "Traceback" not in err and "interrupted by" in err
    assert list(out.iterdir()) == []


def test_cli_verify_a_pipe_is_unreadable_not_refused(tmp_path, capsys):
    # reading a FIFO blocks for ever; a device never ends: exit 2 before any read
    fifo = tmp_path / "cert.json"
    os.mkfifo(fifo)
    assert main(["verify", str(fifo)]) == 2
    assert "not a regular file" in capsys.readouterr().err


def test_cli_problem_negative_seed(tmp_path, capsys):
    f = tmp_path / "random.toml"
    f.write_text('title = "t"\nsource = "test"\n[orbit]\nradius = 6800e3\n[formation]\n'
                 'kind = "pairs_random"\ncount = 3\nseed = -5\ny_range = [0.0, 10.0]\n'
                 'z_upper_range = [5.0, 10.0]\nz_lower_range = [-10.0, -5.0]\n'
                 'masses_upper = 100.0\n', encoding="utf-8")
    assert main(["equilibrium", str(f)]) == 2
    err = capsys.readouterr().err
    assert "seed = -5: must be >= 0" in err and "Traceback" not in err
