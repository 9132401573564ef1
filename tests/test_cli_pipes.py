"""``momex ... | head``: a reader that goes away ends the run quietly with status 141.

A real pipe (subprocess, one line read, then closed) for the largest output, and every
verb in process with a standard output that raises BrokenPipeError on write.
"""

import signal
import subprocess
import sys

import pytest

from momex_opt import cli

#: 128 + SIGPIPE, the documented status (cli module docstring)
STATUS = 128 + signal.SIGPIPE

PIPE_BUFFER = 1 << 16     # Linux pipe capacity: the output must exceed it to block


def big_problem(tmp_path, counts=1200):
    f = tmp_path / "big.toml"
    f.write_text('source = "test: many pairs, for an output larger than a pipe"\n'
                 '[orbit]\nradius = 6800e3\n[formation]\nkind = "pairs_circle"\n'
                 f'radii = [100.0]\ncounts = [{counts}]\nmasses_upper = 100.0\n',
                 encoding="utf-8")
    return f


@pytest.mark.parametrize("extra", [["--json"], []], ids=["json", "tables"])
def test_closed_pipe_exits_141_without_traceback(tmp_path, extra, capsys):
    f = big_problem(tmp_path)
    # the full output (in process), for its size and its first line
    assert cli.main(["equilibrium", str(f), *extra]) == 0
    full = capsys.readouterr()
    assert len(full.out.encode()) > 2 * PIPE_BUFFER   # momex blocks on the full pipe
    p = subprocess.Popen([sys.executable, "-m", "momex_opt.cli", "equilibrium", str(f),
                          *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    first = p.stdout.readline().decode()
    p.stdout.close()                                   # like head -1 exiting
    err = p.stderr.read().decode()
    rc = p.wait(timeout=300)
    assert first == full.out.splitlines(keepends=True)[0]
    assert rc == STATUS, err
    assert "Traceback" not in err and "BrokenPipeError" not in err and err == ""


class _ClosedPipe:
    """A standard output whose reader has gone: every write raises BrokenPipeError."""

    def write(self, s):
        raise BrokenPipeError(32, "Broken pipe")

    def flush(self):
        pass


@pytest.fixture
def problem_file():
    from pathlib import Path
    return str(Path(__file__).resolve().parents[1] / "problems" / "eq45_two_craft.toml")


@pytest.fixture
def certificate(tmp_path, problem_file):
    out = tmp_path / "c.json"
    assert cli.main(["-q", "certify", problem_file, "--kp-n2", "4.5", "--kd", "0.001",
                     "--out", str(out)]) == 0
    return str(out)


@pytest.mark.parametrize("verb", ["equilibrium", "equilibrium-json", "stability",
                                  "stability-json", "certify", "verify", "verify-json"])
def test_every_verb_returns_141_when_stdout_is_gone(verb, tmp_path, problem_file,
                                                    certificate, monkeypatch, capsys):
    argv = {"equilibrium": ["equilibrium", problem_file],
            "equilibrium-json": ["equilibrium", problem_file, "--json"],
            "stability": ["stability", problem_file],
            "stability-json": ["stability", problem_file, "--json"],
            "certify": ["certify", problem_file, "--kp-n2", "4.5", "--kd", "0.001",
                        "--out", str(tmp_path / "new.json")],
            "verify": ["verify", certificate],
            "verify-json": ["verify", certificate, "--json"]}[verb]
    capsys.readouterr()
    monkeypatch.setattr(sys, "stdout", _ClosedPipe())
    assert cli.main(argv) == STATUS
    assert "Traceback" not in capsys.readouterr().err
