"""Bad input gets a clear momex_opt error that names the field (issue 8, "Bad input
across the API and CLI"): formation, linear, stability and the command line.

Each case asserts the exception type, the field it names, and the rule in the message.
"""

import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import momex_opt as mx
from momex_opt.cli import main
from momex_opt.formation import HILL_EXTENT_LIMIT

ROOT = Path(__file__).resolve().parents[1]
EQ45 = str(ROOT / "problems" / "eq45_two_craft.toml")
ORBIT = mx.Orbit(radius=6800e3)


# ------------------------------------------------------------------ coercions
@pytest.mark.parametrize("bad, rule", [
    ([True, True], "not booleans"),
    (np.array([True, False]), "not booleans"),
    (["1000", "100"], "not strings"),
    ([1000.0, "100"], "not strings"),
    ([1000 + 0j, 100], "not complex"),
    (np.array([1000.0, 100.0], dtype=complex), "not complex"),
])
def test_masses_are_never_coerced(bad, rule):
    with pytest.raises(mx.InputError, match=rule) as e:
        mx.chain_equilibrium(bad, [110.0], ORBIT)
    assert e.value.field == "masses"


@pytest.mark.parametrize("bad, rule", [("6.8e6", "not strings"), (True, "not a boolean"),
                                       (np.complex128(6.8e6), "not complex")])
def test_scalars_are_never_coerced(bad, rule):
    with pytest.raises(mx.InputError, match=rule) as e:
        mx.Orbit(radius=bad)
    assert e.value.field == "radius"


# ------------------------------------------------------------------ formation physics
def test_hill_extent_limit_both_sides():
    # a chain whose top satellite sits just inside / just outside the documented
    # validity bound of the Hill model (HILL_EXTENT_LIMIT x orbit radius)
    limit = HILL_EXTENT_LIMIT * ORBIT.radius
    # equal masses: z1 = d/2, so a separation of 2 x limit puts both ends at the limit
    inside = mx.chain_equilibrium([1.0, 1.0], [2 * limit * (1 - 1e-9)], ORBIT)
    assert np.abs(inside.positions).max() < limit
    with pytest.raises(mx.InputError, match=r"positions\[0\] is .* from the reference: "
                       r"beyond 0\.05 x the orbit radius") as e:
        mx.chain_equilibrium([1.0, 1.0], [2 * limit * (1 + 1e-9)], ORBIT)
    assert e.value.field == "positions"
    # the case: a 1e7 m chain in a 6.8e6 m orbit
    with pytest.raises(mx.InputError, match="linearized Hill model"):
        mx.chain_equilibrium([1000.0, 100.0], [1e7], ORBIT)


def test_coincident_linked_satellites_refused():
    # before: the Eq. (3) residual was NaN (0/0 beam direction) and NaN > tol is False
    with pytest.raises(mx.InputError, match=r"links\[0\] = \(0, 1\): the two satellites "
                       r"coincide") as e:
        mx.Equilibrium(masses=[1.0, 1.0], positions=[[0, 0, 0], [0, 0, 0]], links=[[0, 1]],
                       alpha=[0.0], orbit=ORBIT)
    assert e.value.field == "links"


# ------------------------------------------------------------------ linear
def test_discretize_overflow_is_an_error():
    # the open-loop in-plane model grows as exp(1.12 n t) (Eq. 27 roots): at dt = 1e12 s
    # exp(rate dt) overflows; before, discretize returned NaN matrices
    sys_ = mx.inplane_model(mx.chain_equilibrium([1000.0, 100.0], [110.0], ORBIT))
    with pytest.raises(mx.InputError, match=r"dt = 1e\+12 s: the zero-order-hold model "
                       r"overflows") as e:
        mx.discretize(sys_, 1e12)
    assert e.value.field == "dt"
    assert np.all(np.isfinite(mx.discretize(sys_, 60.0).A))


# ------------------------------------------------------------------ CLI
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


# ------------------------------------------------------------------ property
BAD_VALUES = st.sampled_from([math.nan, math.inf, -math.inf, "1", None, True, [1.0, 2.0],
                              1 + 2j, {}, -1.0, 0.0])


@settings(max_examples=60, deadline=None)
@given(which=st.sampled_from(["masses", "separations", "radius", "y", "dt", "kp"]),
       bad=BAD_VALUES)
def test_random_bad_arguments_raise_input_error(which, bad):
    # every argument, replaced by a non-finite, wrongly typed or out-of-range value,
    # either still gives a valid object (a value that happens to be allowed, e.g. y = 0)
    # or raises InputError naming that field -- never another exception, never a hang
    args = dict(masses=[1000.0, 100.0], separations=[110.0], radius=6800e3, y=10.0,
                dt=60.0, kp=5e-6)
    args[which] = bad
    try:
        orbit = mx.Orbit(radius=args["radius"])
        eq = mx.chain_equilibrium(args["masses"], args["separations"], orbit, y=args["y"])
        sysd = mx.discretize(mx.inplane_model(eq, kp=args["kp"]), args["dt"])
    except mx.InputError as e:
        assert e.field is not None and e.field.split("[")[0] in (which, "positions")
        return
    assert np.all(np.isfinite(sysd.A))


# ------------------------------------------------------------------ simulator
def test_simulate_j2_must_be_boolean():
    eq = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORBIT)
    with pytest.raises(mx.InputError, match=r"j2 = 'no': must be True or False") as e:
        mx.simulate(eq, orbits=0.1, j2="no")
    assert e.value.field == "j2"


def test_simulate_start_outside_hill_validity():
    # the case: a perturbation that starts a satellite 580 km below the
    # reference (underground from a 6800 km orbit), 8.5 % of the radius > the 5 % limit
    eq = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORBIT)
    pert = np.zeros((2, 6))
    pert[1, 0] = -580e3
    with pytest.raises(mx.InputError, match=r"perturbation\[1\] is .* beyond 0\.05 x the "
                       r"orbit radius") as e:
        mx.simulate(eq, orbits=0.1, perturbation=pert)
    assert e.value.field == "perturbation"


def test_simulate_stops_when_the_formation_leaves_hill_validity():
    # an unlinked satellite kicked radially at 8 % of orbital speed: by Clohessy-Wiltshire
    # its radial excursion reaches v / n = 0.08 R within a quarter orbit, past the 0.05 R
    # limit, so the run must stop there instead of reporting success
    eq = mx.Equilibrium(masses=[100.0], positions=[[0.0, 0.0, 0.0]],
                        links=np.zeros((0, 2), int), alpha=[], orbit=ORBIT)
    pert = np.zeros((1, 6))
    pert[0, 3] = 0.08 * ORBIT.n * ORBIT.radius
    r = mx.simulate(eq, orbits=0.5, perturbation=pert, j2=False)
    assert not r.success and r.status is mx.SimStatus.HILL_LIMIT
    # stopped at the limit, within the event location tolerance of the solver
    dist = np.linalg.norm(r.hill[-1, 0, :3])
    assert dist == pytest.approx(HILL_EXTENT_LIMIT * ORBIT.radius, rel=1e-6)
    assert "outside the Hill model's validity" in r.message
