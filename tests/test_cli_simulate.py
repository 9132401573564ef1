"""``momex simulate``: what it writes, checked against the trajectory it wrote and
against closed forms (Kepler's n, the PD law of Eq. 28), and its refusals (exit 2,
the dotted field named on stderr, nothing written)."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from momex_opt.cli import main

from conftest import mean_motion

ROOT = Path(__file__).resolve().parents[1]
EQ45 = ROOT / "problems" / "eq45_two_craft.toml"
#: Eq. (45): m1 at (0, 10, 10) m, m2 at (0, 10, -100) m in the Hill frame
EQ45_POSITIONS = np.array([[0.0, 10.0, 10.0], [0.0, 10.0, -100.0]])
N45 = mean_motion(6800e3)          # Kepler, r = 6800 km (Sec. V)
SHORT = ["--orbits", "0.2"]


def run(out, *args):
    before = set(Path(out).glob("simulate-*")) if Path(out).exists() else set()
    code = main(["simulate", str(EQ45), *SHORT, "--out", str(out), *args])
    new = sorted(set(Path(out).glob("simulate-*")) - before)
    return code, new


def load(folder):
    summary = json.loads((folder / "summary.json").read_text())
    with np.load(folder / "trajectory.npz") as z:
        traj = {k: z[k] for k in z.files}
    return summary, traj


@pytest.fixture(scope="module")
def pd_runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("sim")
    first = run(out)
    second = run(out, "--kd-n", "2", "--inclination-deg", "30")
    return out, first, second


def test_pd_summary_matches_the_trajectory(pd_runs):
    _, (code, new), _ = pd_runs
    assert code == 0 and len(new) == 1
    folder = new[0]
    assert {p.name for p in folder.iterdir()} == {"summary.json", "trajectory.npz",
                                                  "simulation.png", "result.nc",
                                                  "deviation.png", "alpha.png",
                                                  "thrust.png", "delta_v.png", "manifest.json"}
    s, tr = load(folder)
    assert set(s["files"]) == {p.name for p in folder.iterdir()}   # the summary lists them all
    assert set(tr) >= {"t", "hill", "alpha", "thrust", "delta_v_history"}
    # the file's [controller]: kp_n2 = 4.01 (Fig. 6), kd from [control] = 0
    assert s["controller"]["kind"] == "pd"
    assert s["controller"]["kp_per_s2"] == pytest.approx(4.01 * N45**2, rel=1e-9)
    assert s["controller"]["kd_per_s"] == 0.0
    dev = tr["hill"][:, :, :3] - EQ45_POSITIONS
    assert s["result"]["max_inplane_deviation_m"] == pytest.approx(
        np.abs(dev[:, :, :2]).max(axis=(0, 2)), rel=1e-12)
    assert s["result"]["delta_v_m_s"] == pytest.approx(tr["delta_v_history"][-1], rel=1e-12)
    # 0.2 orbits of 2 pi / n
    assert tr["t"][-1] == pytest.approx(0.2 * 2 * math.pi / N45, rel=1e-6)
    assert s["settings"]["j2"] is True
    assert s["settings"]["inclination"] == pytest.approx(math.radians(45.0), rel=1e-15)
    # Eq. (28) under continuous control: u_x = -kp dx (kd = 0), at every sample
    kp = 4.01 * N45**2
    assert tr["thrust"][:, :, 0] == pytest.approx(-kp * dev[:, :, 0], rel=1e-6, abs=1e-15)


def test_kd_n_and_inclination_flags(pd_runs):
    _, _, (code, new) = pd_runs
    assert code == 0 and len(new) == 1
    s, tr = load(new[0])
    kd = 2 * N45                                          # --kd-n 2 -> kd = 2 n
    assert s["controller"]["kd_per_s"] == pytest.approx(kd, rel=1e-9)
    assert s["controller"]["kd_n"] == pytest.approx(2.0, rel=1e-9)
    assert s["settings"]["inclination"] == pytest.approx(math.radians(30.0), rel=1e-15)
    # the law flown used that kd: u_y = -kp dy - kd y' (Eq. 28), at every sample
    kp = 4.01 * N45**2
    dy, vy = tr["hill"][:, :, 1] - EQ45_POSITIONS[:, 1], tr["hill"][:, :, 4]
    assert tr["thrust"][:, :, 1] == pytest.approx(-kp * dy - kd * vy, rel=1e-6, abs=1e-15)


def test_second_run_writes_a_second_folder(pd_runs):
    out, (_, first), (_, second) = pd_runs
    assert first[0] != second[0]
    assert sorted(out.glob("simulate-*")) == sorted(first + second)
    # the first run's files are untouched by the second
    s, _ = load(first[0])
    assert s["controller"]["kd_per_s"] == 0.0


def test_inclination_deg_45_is_radians(tmp_path):
    code, new = run(tmp_path, "--inclination-deg", "45", "--controller", "none", "--no-j2")
    assert code == 0
    s, tr = load(new[0])
    assert s["settings"]["inclination"] == pytest.approx(math.radians(45), rel=1e-15)
    assert s["settings"]["j2"] is False
    assert not np.any(tr["thrust"])                       # no controller: no thrust
    assert s["result"]["delta_v_m_s"] == [0.0, 0.0]


def test_mpc_log_and_thrust_bound(tmp_path):
    code, new = run(tmp_path, "--controller", "mpc")
    assert code == 0
    s, tr = load(new[0])
    c = s["controller"]
    # docs/mpc.md comparison settings are the defaults
    assert (c["kind"], c["dt"], c["horizon"], c["thrust_max"], c["thrust_norm"]) == (
        "mpc", 60.0, 20, 3e-5, "euclidean")
    log = s["controller_log"]
    # one QP per 60 s sample in [0, 0.2 T_orbit)
    assert log["steps"] == math.ceil(0.2 * 2 * math.pi / N45 / 60.0)
    assert 0 <= log["fallbacks"] <= log["steps"]
    assert 0 < log["solve_time_median_s"] <= log["solve_time_p99_s"]
    assert s["settings"]["control_period"] == 60.0
    # the applied thrust, from the trajectory file, never exceeds the bound
    assert np.linalg.norm(tr["thrust"], axis=2).max() <= 3e-5 * (1 + 1e-12)
    assert np.linalg.norm(tr["thrust"], axis=2).max() > 0


# ----------------------------------------------------------------- refusals
BAD_TABLES = [
    ('kind = "lqr"', "controller.kind"),
    ('kind = "mpc"\nhorizon = 0', "controller.horizon"),
    ('kind = "mpc"\ndt = -60.0', "controller.dt"),
    ('kind = "mpc"\ncost = "l2"', "controller.cost"),
    ('kind = "mpc"\nalpha_control = 1', "controller.alpha_control"),
    ('kind = "mpc"\nthrust_max = "3e-5"', "controller.thrust_max"),
    ('kind = "pd"\nkp_n2 = -1.0', "controller.kp_n2"),
    ('kind = "pd"\nkp_n2 = [1.0, 2.0, 3.0]', "controller.kp_n2"),
    ('kind = "pd"\nhorizon = 20', "controller.horizon"),
    ('horizon = 20', "controller.kind"),
]


@pytest.mark.parametrize("table, field", BAD_TABLES)
def test_bad_controller_table(tmp_path, capsys, table, field):
    text = EQ45.read_text().split("[controller]")[0] + "[controller]\n" + table + "\n"
    f = tmp_path / "bad.toml"
    f.write_text(text)
    out = tmp_path / "out"
    assert main(["simulate", str(f), *SHORT, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert field in err and len(err.strip().splitlines()) == 1
    assert not out.exists() or not any(out.iterdir())


@pytest.mark.parametrize("flags, field", [
    (["--orbits", "-1"], "orbits"),
    (["--orbits", "nan"], "orbits"),
    (["--kp-n2", "-4"], "kp-n2"),
    (["--kd-n", "inf"], "kd-n"),
    (["--inclination-deg", "200"], "inclination-deg"),
    (["--controller", "mpc", "--kp-n2", "8"], "kp-n2"),
])
def test_bad_flags(tmp_path, capsys, flags, field):
    assert main(["simulate", str(EQ45), "--out", str(tmp_path / "out"), *flags]) == 2
    err = capsys.readouterr().err
    assert field in err and err.startswith("momex: error:")
    assert not (tmp_path / "out").exists()


def test_unknown_controller_flag_is_an_argparse_error(capsys):
    with pytest.raises(SystemExit) as e:
        main(["simulate", str(EQ45), "--controller", "lqr"])
    assert e.value.code == 2
    assert "--controller" in capsys.readouterr().err


# ------------------------------------------------------------- --out refusals
@pytest.mark.parametrize("where, reason", [
    (lambda f: f, "exists and is not a folder"),
    (lambda f: f / "sub", "is a file, not a folder"),
])
def test_out_that_cannot_be_a_folder(tmp_path, capsys, where, reason):
    f = tmp_path / "a_file"
    f.write_text("x")
    out = where(f)
    assert main(["simulate", str(EQ45), *SHORT, "--controller", "none", "--out",
                 str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"momex: error: --out {out}: ") and reason in err
    assert len(err.strip().splitlines()) == 1
    assert f.read_text() == "x"


def test_out_os_error_is_one_line(tmp_path, capsys, monkeypatch):
    """An OSError while the results folder is made (unwritable, read-only file system;
    as root a chmod does not provoke it, so it is injected) is reported, not a traceback."""
    import momex_opt.results as results

    def denied(parent, prefix="run"):
        raise PermissionError(13, "Permission denied", str(parent))

    monkeypatch.setattr(results, "staged_run_dir", denied)
    out = tmp_path / "out"
    assert main(["simulate", str(EQ45), *SHORT, "--controller", "none", "--out",
                 str(out)]) == 2
    err = capsys.readouterr().err
    assert err.strip() == f"momex: error: --out {out}: Permission denied"


def test_reproduce_out_is_checked_the_same_way(tmp_path, capsys):
    f = tmp_path / "a_file"
    f.write_text("x")
    assert main(["reproduce", "--quick", "--out", str(f / "sub")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"momex: error: --out {f / 'sub'}: ") and "not a folder" in err


@pytest.mark.parametrize("table, field, rule", [
    ('kind = "mpc"\ndt = 1e-9', "controller.dt", "too short against the orbital time scale"),
    ('kind = "mpc"\ndt = 1e5', "controller.dt", "longer than half the orbital period"),
])
def test_controller_value_refused_by_the_mpc_names_file_and_field(tmp_path, capsys, table,
                                                                   field, rule):
    text = EQ45.read_text().split("[controller]")[0] + "[controller]\n" + table + "\n"
    f = tmp_path / "bad.toml"
    f.write_text(text)
    assert main(["simulate", str(f), *SHORT, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"momex: error: {f}: {field}: ") and rule in err
    assert len(err.strip().splitlines()) == 1
