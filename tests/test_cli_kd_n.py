"""``--kd-n`` (kd in units of n) beside ``--kp-n2`` on every verb that takes a gain."""

import json
from pathlib import Path

import pytest

from momex_opt.certify import Certificate
from momex_opt.cli import main

from conftest import mean_motion

EQ47 = str(Path(__file__).resolve().parents[1] / "problems" / "eq47_five_craft.toml")
N_LEO = mean_motion(6800e3)           # the file's orbit radius, rad/s (Kepler, conftest)


def test_stability_kd_n_is_kd_in_units_of_n(capsys):
    assert main(["stability", EQ47, "--kd-n", "0.5", "--json"]) == 0
    a = json.loads(capsys.readouterr().out)
    assert main(["stability", EQ47, "--kd", repr(0.5 * N_LEO), "--json"]) == 0
    b = json.loads(capsys.readouterr().out)
    assert a == b
    assert a["kd_per_s"] == pytest.approx(0.5 * N_LEO, rel=1e-12)


def test_certify_kd_n_gives_the_certificate_of_kd(tmp_path, capsys):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    assert main(["certify", EQ47, "--kp-n2", "13.5", "--kd-n", "1", "--out", str(a)]) == 0
    assert main(["certify", EQ47, "--kp-n2", "13.5", "--kd", repr(N_LEO), "--out", str(b)]) == 0
    ca, cb = Certificate.load(a), Certificate.load(b)
    for c in (ca, cb):
        assert c.gains["kd"] == pytest.approx([N_LEO] * 5, rel=1e-12)
        assert c.verify() is True
    assert ca.decay_rate == pytest.approx(cb.decay_rate, rel=1e-9)


@pytest.mark.parametrize("verb", [["stability", EQ47], ["certify", EQ47, "--kp-n2", "13.5"]])
def test_kd_and_kd_n_together_are_refused(verb, capsys, tmp_path):
    with pytest.raises(SystemExit) as e:
        main(verb + ["--kd", "0.001", "--kd-n", "1", *(["--out", str(tmp_path / "c.json")]
                                                       if verb[0] == "certify" else [])])
    assert e.value.code == 2
    assert "not allowed with argument" in capsys.readouterr().err


@pytest.mark.parametrize("verb", [["stability", EQ47], ["certify", EQ47, "--kp-n2", "13.5"]])
def test_negative_kd_n_is_refused_by_name(verb, capsys, tmp_path):
    extra = ["--out", str(tmp_path / "c.json")] if verb[0] == "certify" else []
    assert main(verb + ["--kd-n", "-1", *extra]) == 2
    err = capsys.readouterr().err
    assert "--kd-n -1" in err and ">= 0" in err
    assert not (tmp_path / "c.json").exists()
