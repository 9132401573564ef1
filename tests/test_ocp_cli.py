"""``momex reconfigure``: a new results folder per run, files that agree with each other,
clear failures (solver: exit 1; bad input: exit 2 naming the field)."""

import json
from pathlib import Path

import numpy as np
import pytest

import momex_opt.ocp
from momex_opt.cli import main

ROOT = Path(__file__).resolve().parents[1]
RECONF = ROOT / "problems" / "reconfiguration"
FILES = {"reconf_eq45_pair.toml", "reconf_eq45_fast.toml"}


def _small(tmp_path, name, intervals=20):
    """A copy of a shipped file with fewer intervals (seconds instead of tens)."""
    text = (RECONF / name).read_text()
    assert "intervals = 200" in text
    f = tmp_path / name
    f.write_text(text.replace("intervals = 200", f"intervals = {intervals}"))
    return f


def _runs(out):
    return sorted(p for p in out.iterdir() if not p.name.startswith("."))


def _recomputed_objective(npz):
    # issue 9: propellant = sum_i m_i * integral ||a_i||_1 dt with a zero-order hold
    t, thrust, m = npz["t"], npz["thrust"], npz["masses"]
    dt = np.diff(t)
    return float(np.sum(m[None, :] * dt[:, None] * np.abs(thrust).sum(axis=2)))


def test_reconfigure_writes_a_new_folder_each_run(tmp_path, capsys):
    f = _small(tmp_path, "reconf_eq45_pair.toml")
    out = tmp_path / "res"
    assert main(["reconfigure", str(f), "--out", str(out), "--quiet"]) == 0
    stdout = capsys.readouterr().out.splitlines()
    assert stdout[0].startswith("ReconfigurationSolution(solved")
    assert len(stdout) == 2 and stdout[1].startswith("wrote ")
    assert main(["reconfigure", str(f), "--out", str(out), "--quiet"]) == 0
    runs = _runs(out)
    assert len(runs) == 2, "a second run must not overwrite the first"
    assert not [p for p in out.iterdir() if p.name.startswith(".")], "no partial folder left"
    assert all(r.name.startswith("reconf_eq45_pair-") for r in runs)
    for run in runs:
        assert sorted(p.name for p in run.iterdir()) == ["manifest.json", "solution.json",
                                                          "trajectory.npz", "trajectory.png"]
        assert (run / "trajectory.png").stat().st_size > 10_000
    s = json.loads((runs[0] / "solution.json").read_text())
    assert s["solution"]["success"] is True and s["solution"]["status"] == "solved"
    assert s["problem"]["intervals"] == 20 and s["problem"]["min_distance_m"] == 5.0
    assert s["duration_orbits"] == pytest.approx(1.0, rel=1e-12)
    assert s["history"] and all("iteration" in h for h in s["history"])
    with np.load(runs[0] / "trajectory.npz") as z:
        assert z["t"].shape == (21,) and z["hill"].shape == (21, 2, 6)
        assert z["alpha"].shape == (20, 1) and z["thrust"].shape == (20, 2, 3)
        # the file's end points: start at rest at (10, -100) m, end at rest at (20, -200) m
        np.testing.assert_allclose(z["hill"][0, :, 2], [10.0, -100.0], atol=1e-9)
        np.testing.assert_allclose(z["hill"][-1, :, 2], [20.0, -200.0], atol=1e-6)
        np.testing.assert_allclose(z["hill"][-1, :, 3:], 0.0, atol=1e-8)
        # unperturbed, one orbit: the exchange force does it all (propellant ~ 0)
        assert _recomputed_objective(z) < 1e-6
        assert s["solution"]["objective"] == pytest.approx(_recomputed_objective(z),
                                                           rel=1e-9, abs=1e-12)


def test_reconfigure_objective_is_the_propellant_of_the_written_thrust(tmp_path, capsys):
    # the fast case needs thrust: a nontrivial objective to recompute from trajectory.npz
    f = _small(tmp_path, "reconf_eq45_fast.toml")
    out = tmp_path / "res"
    assert main(["reconfigure", str(f), "--out", str(out)]) == 0
    stdout = capsys.readouterr().out
    assert "subproblem" in stdout and "ReconfigurationSolution(solved" in stdout
    (run,) = _runs(out)
    s = json.loads((run / "solution.json").read_text())
    with np.load(run / "trajectory.npz") as z:
        J = _recomputed_objective(z)
        assert J > 0.1                     # kg m/s: the quarter orbit costs propellant
        assert s["solution"]["objective"] == pytest.approx(J, rel=1e-9)
        # and the bounds of the file hold in what was written
        assert z["alpha"].max() <= 0.0304 * (1 + 1e-9)
        assert np.abs(z["thrust"]).max() <= 3e-5 * (1 + 1e-9)
    assert s["solution"]["objective_unit"] == "kg m/s"


def test_intervals_option_overrides_the_file(tmp_path, capsys):
    out = tmp_path / "res"
    f = RECONF / "reconf_eq45_pair.toml"
    assert main(["reconfigure", str(f), "--intervals", "10", "--out", str(out),
                 "--quiet"]) == 0
    (run,) = _runs(out)
    assert json.loads((run / "solution.json").read_text())["problem"]["intervals"] == 10


def test_solver_failure_exits_1_with_status_and_message(tmp_path, capsys, monkeypatch):
    real = momex_opt.ocp.solve_reconfiguration

    def one_iteration(problem, **kw):
        # one SCP subproblem cannot converge from the frozen-LP start
        return real(problem, solver_options={"max_iter": 1}, **kw)

    monkeypatch.setattr(momex_opt.ocp, "solve_reconfiguration", one_iteration)
    f = _small(tmp_path, "reconf_eq45_fast.toml", intervals=10)
    out = tmp_path / "res"
    assert main(["reconfigure", str(f), "--out", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert err.startswith("momex: failed: reconf_eq45_fast: ")
    (run,) = _runs(out)                     # the evidence of the failure is kept
    s = json.loads((run / "solution.json").read_text())
    assert s["solution"]["success"] is False
    assert f": {s['solution']['status']}: " in err


@pytest.mark.parametrize("edit, field", [
    (("intervals = 200", "intervals = 0"), "maneuver.intervals"),
    (("min_distance = 5.0", "min_distance = 500.0"), "maneuver.min_distance"),
    (("duration_orbits = 1.0", "duration_orbits = -1.0"), "maneuver.duration_orbits"),
    (("[maneuver]", "[maneuver]\nspeed = 1"), "maneuver.speed"),
])
def test_bad_file_exits_2_naming_the_field(tmp_path, capsys, edit, field):
    f = tmp_path / "bad.toml"
    f.write_text((RECONF / "reconf_eq45_pair.toml").read_text().replace(*edit))
    out = tmp_path / "res"
    assert main(["reconfigure", str(f), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"momex: error: {f}: {field}: ")
    assert len(err.strip().splitlines()) == 1
    assert not out.exists(), "bad input is refused before any folder is made"


def test_bad_intervals_option_exits_2(tmp_path, capsys):
    out = tmp_path / "res"
    assert main(["reconfigure", str(RECONF / "reconf_eq45_pair.toml"), "--intervals", "0",
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--intervals 0" in err and "must be between 1 and" in err
    assert not out.exists()


def test_missing_file_exits_2(tmp_path, capsys):
    assert main(["reconfigure", str(tmp_path / "none.toml"), "--out", str(tmp_path)]) == 2
    assert "no such problem file" in capsys.readouterr().err


def test_intervals_option_replaces_a_file_count_too_few_for_its_substeps(tmp_path, capsys):
    # the file's own count is refused (one interval of an orbit needs 1257 RK4 substeps);
    # --intervals replaces it before that check (red team: "maneuver.intervals: intervals
    # = 40 ... use at least 51" for a run given --intervals 160), and is checked itself
    f = _small(tmp_path, "reconf_eq45_pair.toml", intervals=1)
    out = tmp_path / "res"
    assert main(["reconfigure", str(f), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "maneuver.intervals" in err and "use at least 7 intervals" in err
    assert main(["reconfigure", str(f), "--intervals", "2", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--intervals 2" in err and "maneuver.intervals" not in err
    assert main(["reconfigure", str(f), "--intervals", "10", "--out", str(out),
                 "--quiet"]) == 0
    (run,) = _runs(out)
    assert json.loads((run / "solution.json").read_text())["problem"]["intervals"] == 10


@pytest.mark.parametrize("bad", [float("nan"), 1, "yes", None])
def test_check_intervals_must_be_a_bool(bad):
    from momex_opt.exceptions import InputError
    from momex_opt.problems import load_reconfiguration
    with pytest.raises(InputError, match="check_intervals") as e:
        load_reconfiguration(RECONF / "reconf_eq45_pair.toml", check_intervals=bad)
    assert e.value.field == "check_intervals"
    f = load_reconfiguration(RECONF / "reconf_eq45_pair.toml", check_intervals=False)
    assert f.problem.intervals == 200
