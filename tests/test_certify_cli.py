"""`momex certify` and `momex verify`: files written, exit codes 0 / 1 / 2, verify without cvxpy.

References: the mean motion from Kepler's third law with the WGS-84 mu typed in
conftest, the paper's Eq. (38) critical gain 13 n^2 for the five-craft chain of
Eq. (47), and numpy eigenvalues of the closed loop written out by hand.
"""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.certify import Certificate
from momex_opt.cli import main

from conftest import abscissa_nd, mean_motion

EQ47 = str(Path(__file__).resolve().parents[1] / "problems" / "eq47_five_craft.toml")
N_LEO = mean_motion(6800e3)           # the file's orbit radius, rad/s


def _certify(out, *extra, kp_n2="13.5", kd=N_LEO):
    args = ["certify", EQ47, "--kp-n2", kp_n2, "--out", str(out)]
    if kd is not None:
        args += ["--kd", repr(kd)]
    return main(args + list(extra))


@pytest.fixture
def cert_file(tmp_path):
    out = tmp_path / "eq47.json"
    assert _certify(out) == 0
    return out


@pytest.mark.parametrize("method, form", [("auto", "modal"), ("lmi", "dense")])
def test_certify_writes_a_verified_file(tmp_path, capsys, method, form):
    out = tmp_path / f"{method}.json"
    assert _certify(out, "--method", method) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    cert = Certificate.load(out)
    assert cert.verify() and cert.form == form and cert.kind == "exponential"
    n = N_LEO
    assert cert.gains["kp"] == pytest.approx([13.5 * n**2] * 5, rel=1e-9)
    assert cert.gains["kd"] == pytest.approx([n] * 5, rel=1e-15)
    assert cert.problem["name"] == "eq47_five_craft"
    # the certified rate is within the spectrum of the closed loop (numpy)
    eq = mx.chain_equilibrium_from_positions([1000.0] * 5, [20.0, 10.0, 0.0, -10.0, -20.0],
                                             mx.Orbit(radius=6800e3), y=10.0)
    A, B = mx.inplane_matrices(eq)
    K = np.hstack([-13.5 * n**2 * np.eye(10), -n * np.eye(10)])
    alpha = abscissa_nd(A + B @ K, n) * n
    assert 0.5 * -alpha <= cert.decay_rate < -alpha


def test_certify_kd_from_file_is_lyapunov(tmp_path):
    out = tmp_path / "lyap.json"
    assert _certify(out, kd=None) == 0         # the file's kd = 0: marginal stability only
    cert = Certificate.load(out)
    assert cert.verify() and cert.kind == "lyapunov" and cert.decay_rate == 0.0


def test_certify_never_overwrites(cert_file, capsys):
    before = cert_file.read_bytes()
    capsys.readouterr()
    assert _certify(cert_file, kp_n2="20") == 2
    assert "exists" in capsys.readouterr().err
    assert cert_file.read_bytes() == before
    assert sorted(p.name for p in cert_file.parent.iterdir()) == [cert_file.name]


def test_certify_below_critical_gain_exit_1(tmp_path, capsys):
    out = tmp_path / "below.json"
    assert _certify(out, kp_n2="12.9") == 1     # Eq. (38): 13 n^2
    err = capsys.readouterr().err
    assert "spectral abscissa" in err
    assert not out.exists()
    # a rate beyond the spectrum is refused too
    assert _certify(out, "--decay-rate", "1.0") == 1
    assert not out.exists()


@pytest.mark.parametrize("argv, match", [
    (["certify", EQ47, "--kd", "0.001"], "lists 2 gains"),     # [control] kp_n2 has two
    (["certify", EQ47, "--kp-n2", "13.5", "14", "--kd", "0.001"], "kp has shape"),
    (["certify", EQ47, "--kp-n2", "13.5", "--kd", "0.001", "--method", "lmi",
      "--solver", "NOPE"], "NOPE"),
    (["certify", EQ47, "--kp-n2", "13.5", "--kd", "-1"], "kd"),
    (["certify", "no_such_problem.toml", "--kp-n2", "13.5"], "no such problem file"),
])
def test_certify_bad_input_exit_2(tmp_path, capsys, argv, match):
    out = tmp_path / "x.json"
    assert main(argv + ["--out", str(out)]) == 2
    assert match in capsys.readouterr().err
    assert not out.exists()


def test_verify_exit_0_and_json(cert_file, capsys):
    cert = Certificate.load(cert_file)
    capsys.readouterr()
    assert main(["verify", str(cert_file)]) == 0
    assert "VALID" in capsys.readouterr().out
    assert main(["verify", str(cert_file), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["valid"] is True and report["kind"] == "exponential"
    assert report["decay_rate_per_s"] == cert.decay_rate
    assert report["model_hash"] == cert.model_hash
    assert report["margins"]["residual_margin"] > 0 and report["margins"]["min_eig_P"] > 0


def _tampered(src, dst, edit):
    data = json.loads(Path(src).read_text())
    edit(data)
    Path(dst).write_text(json.dumps(data))
    return dst


def _rate_up(d):
    d["decay_rate"] *= 1.5


def _kp_down(d):
    d["gains"]["kp"] = [v * 0.5 for v in d["gains"]["kp"]]


def _mass_up(d):
    d["modal"]["masses"][0] *= 2


@pytest.mark.parametrize("edit", [_rate_up, _kp_down, _mass_up])
def test_verify_tampered_exit_1(cert_file, tmp_path, capsys, edit):
    bad = _tampered(cert_file, tmp_path / "bad.json", edit)
    assert main(["verify", str(bad)]) == 1
    assert "REFUSED" in capsys.readouterr().err
    assert main(["verify", str(bad), "--json"]) == 1
    report = json.loads(capsys.readouterr().out)
    assert report["valid"] is False and report["reason"]


def test_verify_missing_file_exit_2_unreadable_exit_1(tmp_path, capsys):
    assert main(["verify", str(tmp_path / "missing.json")]) == 2     # bad input
    assert "missing.json" in capsys.readouterr().err
    junk = tmp_path / "junk.json"
    junk.write_text("{not json")
    assert main(["verify", str(junk)]) == 1


def _verify_without_cvxpy(path, *extra):
    code = ("import sys; sys.modules['cvxpy'] = None; from momex_opt.cli import main; "
            f"sys.exit(main(['verify', {str(path)!r}{''.join(', ' + repr(e) for e in extra)}]))")
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)


def test_verify_needs_no_cvxpy(cert_file, tmp_path):
    dense = tmp_path / "dense.json"
    assert _certify(dense, "--method", "lmi") == 0
    for path in (cert_file, dense):
        run = _verify_without_cvxpy(path)
        assert run.returncode == 0, run.stderr
        assert "VALID" in run.stdout
    run = _verify_without_cvxpy(_tampered(cert_file, tmp_path / "bad.json", _rate_up), "--json")
    assert run.returncode == 1, run.stderr
    assert json.loads(run.stdout)["valid"] is False
    # the block is real: importing cvxpy fails in such a process
    probe = subprocess.run([sys.executable, "-c", "import sys; sys.modules['cvxpy'] = None; "
                            "import cvxpy"], capture_output=True, text=True, timeout=60)
    assert probe.returncode != 0 and "import of cvxpy halted" in probe.stderr
