"""The momex command: tables, JSON, reproduce, and errors with exit status 2."""

import json
from pathlib import Path

import pytest

from momex_opt.cli import main

from conftest import mean_motion

ROOT = Path(__file__).resolve().parents[1]
EQ45 = str(ROOT / "problems" / "eq45_two_craft.toml")
EQ47 = str(ROOT / "problems" / "eq47_five_craft.toml")


def test_help_lists_commands(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    for cmd in ("equilibrium", "stability", "reproduce"):
        assert cmd in out


def test_equilibrium_json_reports_alpha(capsys):
    assert main(["equilibrium", EQ45, "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    # Eq. (10): alpha_12 = m1 n^2 z1 = 0.013 N (Sec. V)
    assert round(d["alpha_N"][0], 3) == 0.013
    assert d["positions_m"][1][2] == pytest.approx(-100.0, rel=1e-12)


def test_equilibrium_table(capsys):
    assert main(["equilibrium", EQ45]) == 0
    out = capsys.readouterr().out
    assert "alpha N" in out
    # The printed figures derived, not copied: Eq. (10) alpha_12 = m1 n^2 z1 with
    # m1 = 1000 kg, z1 = 10 m (Eq. 45) and n from Kepler's third law at r = 6800 km.
    lines = out.splitlines()
    head = next(k for k, line in enumerate(lines) if line.split()[:1] == ["link"])
    assert lines[head].split() == ["link", "i", "j", "d", "m", "alpha", "N", "alpha", "uN"]
    row = lines[head + 2].split()
    assert row[:3] == ["0", "0", "1"]
    d, a_N, a_uN = (float(v) for v in row[3:])
    alpha = 1000.0 * mean_motion(6800e3) ** 2 * 10.0
    assert d == pytest.approx(110.0, rel=1e-12)                 # z1 - z2
    assert a_N == pytest.approx(alpha, rel=5e-6)                # printed to 6 digits
    assert a_uN == pytest.approx(alpha * 1e6, rel=1e-8)         # printed to 4 decimals
    # satellite rows: mass and z of Eq. (45)
    sats = next(k for k, line in enumerate(lines) if line.split()[:1] == ["sat"])
    rows = [lines[sats + 2 + i].split() for i in range(2)]
    assert [(float(r[1]), float(r[4])) for r in rows] == [(1000.0, 10.0), (100.0, -100.0)]


def test_stability_json_five_craft(capsys):
    assert main(["stability", EQ47, "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    # Eq. (38) for N = 5: 13 n^2 (exact for equal masses and spacing)
    assert d["critical_gain_n2"] == pytest.approx(13.0, rel=1e-12)
    assert d["paper_bound_valid"] and d["paper_bound_sufficient"]
    verdict = {round(g["kp_n2"], 2): g["stable_exact"] for g in d["gains"]}
    assert verdict == {13.01: True, 12.99: False}   # Figs. 8 and 9
    # the kd = 0 window below the bound: (10 - 1/16, 10) n^2
    assert d["stable_gains_n2"][0] == pytest.approx([10 - 1 / 16, 10.0], rel=1e-12)


def test_stability_with_damping_is_one_interval(capsys):
    assert main(["stability", EQ47, "--kd", "1e-4", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert len(d["stable_gains_n2"]) == 1 and d["stable_gains_n2"][0][1] == "inf"


def test_bad_file_exits_2_with_message(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text('source = "x"\n[orbit]\nradius = 7e6\n[formation]\nkind = "chain"\n'
                 'masses = [1.0, 1.0]\nseparations = [1.0]\nwobble = 1\n')
    assert main(["equilibrium", str(f)]) == 2
    err = capsys.readouterr().err
    assert "formation.wobble" in err and "unknown key" in err


def test_reproduce_writes_a_new_folder_each_run(tmp_path, capsys):
    out = tmp_path / "res"
    # Sec. V simulations are exercised by tests/test_section5.py and the reconfiguration
    # cases by tests/test_ocp_core.py (quick set) and tests/test_ocp_problems.py (the
    # Fig. 2 case): skip both here (they made this test 250 s of the suite's 24 min)
    args = ["reproduce", "--out", str(out), "--problems", str(ROOT / "problems"),
            "--no-simulation", "--no-optimization"]
    assert main(args) == 0
    assert main(args) == 0
    runs = sorted(p for p in out.iterdir() if not p.name.startswith("."))
    assert len(runs) == 2, "a second run must not overwrite the first"
    assert not any(p.name.endswith(".partial") for p in out.iterdir())
    s = json.loads((runs[0] / "summary.json").read_text())
    for fig in s["figures"]:
        assert (runs[0] / fig).stat().st_size > 10_000
    assert {"fig2a_circle_pairs.png", "fig3_five_chains.png",
            "stable_gain_sets.png"} <= set(s["figures"])
    unexpected = [r for r in s["paper_checks"] if r["agrees"] != r["expected_to_agree"]]
    assert not unexpected


def test_reproduce_without_problems_is_a_clear_error(tmp_path, capsys):
    assert main(["reproduce", "--out", str(tmp_path), "--problems", str(tmp_path / "none")]) == 2
    assert "no *.toml problem files" in capsys.readouterr().err
