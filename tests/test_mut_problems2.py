"""problems: what the ninth mutation pass found unpinned (issue 13): the folder of the
shipped problem files and the seeds a file uses (for run manifests), against the
checkout's ``problems/`` and files written here."""

import pytest

from momex_opt.exceptions import InputError


def test_default_problems_dir_is_the_checkouts_problems_folder():
    from pathlib import Path
    from momex_opt.problems import default_problems_dir
    here = Path(__file__).resolve().parent.parent / "problems"
    got = default_problems_dir()
    assert isinstance(got, Path) and got.is_dir()
    assert sorted(p.name for p in got.glob("*.toml")) == sorted(
        p.name for p in here.glob("*.toml"))
    assert (got / "reconfiguration").is_dir()


@pytest.mark.parametrize("kind", ["missing", "not a folder", "not a path"])
def test_default_problems_dir_without_the_data(monkeypatch, tmp_path, kind):
    import importlib.resources
    from momex_opt.problems import default_problems_dir
    root = tmp_path / "pkg"
    root.mkdir()
    if kind == "not a folder":
        (root / "problem_files").write_text("x")
    fake = root if kind != "not a path" else importlib.resources.files("json")
    monkeypatch.setattr(importlib.resources, "files", lambda name: (
        fake if name == "momex_opt" else None))
    if kind == "not a path":     # a Traversable that is not a pathlib.Path (zip import)
        class Zipped:
            def __truediv__(self, other):
                return self

            def is_dir(self):
                return True

            def __str__(self):
                return "zip:/momex_opt/problem_files"
        monkeypatch.setattr(importlib.resources, "files", lambda name: Zipped())
    with pytest.raises(InputError) as e:
        default_problems_dir()
    assert e.value.field == "problems_dir"
    where = ("zip:/momex_opt/problem_files" if kind == "not a path"
             else str(root / "problem_files"))
    assert str(e.value) == (f"problems_dir: the installed momex_opt has no problem_files "
                            f"folder ({where}); pass --problems DIR")


def test_problem_seeds_by_table(tmp_path):
    from momex_opt.problems import default_problems_dir, problem_seeds
    d = default_problems_dir()
    assert problem_seeds(d / "fig2b_random_pairs.toml") == {"formation.seed": 2}
    assert problem_seeds(d / "eq45_two_craft.toml") is None
    assert problem_seeds(str(d / "reconfiguration" / "reconf_eq45_pair.toml")) is None
    f = tmp_path / "r.toml"
    f.write_text('[start]\nkind = "pairs_random"\nseed = 5\n[target]\nseed = 9\n'
                 '[maneuver]\nseed = 3\n[formation]\nx = 1\n')
    assert problem_seeds(f) == {"start.seed": 5, "target.seed": 9}
    g = tmp_path / "s.toml"
    g.write_text('formation = 3\n[start]\nseed = 0\n')
    assert problem_seeds(g) == {"start.seed": 0}


# ------------------------------------------------------------- [controller] tables
def _ctrl(table):
    import momex_opt as mx
    from momex_opt.problems import load_controller
    eq = mx.chain_equilibrium([1000.0, 100.0, 500.0], [10.0, 20.0], mx.Orbit(radius=6800e3))
    return load_controller("f.toml", table, eq), eq


def _ctrl_refused(table):
    from momex_opt.exceptions import ProblemFileError
    with pytest.raises(ProblemFileError) as e:
        _ctrl(table)
    return e.value.field, str(e.value)


@pytest.mark.parametrize("table, field, msg", [
    ([1, 2], "controller", "must be a table, got list"),
    ("pd", "controller", "must be a table, got str"),
    ({}, "controller.kind", "missing required field; one of none, pd, mpc"),
    ({"kind": "lqr"}, "controller.kind", "'lqr' is not one of none, pd, mpc"),
    ({"kind": "pd", "horizon": 3}, "controller.horizon",
     "unknown key for kind = 'pd'; allowed here: kind, kd, kd_n, kp, kp_n2, max_thrust"),
    ({"kind": "none", "kp": 1.0}, "controller.kp", "unknown key for kind = 'none'; allowed "
     "here: kind"),
    ({"kind": "mpc", "alpha_control": 1}, "controller.alpha_control",
     "expected true or false, got 1"),
    ({"kind": "pd", "kp": 1e-5, "kp_n2": 4.0}, "controller.kp",
     "give kp (1/s^2) or kp_n2 (units of n^2), not both"),
    ({"kind": "pd", "kd": 1e-3, "kd_n": 1.0}, "controller.kd",
     "give kd (1/s) or kd_n (units of n), not both"),
    ({"kind": "pd", "kp": [1.0, 2.0]}, "controller.kp",
     "2 values: give one (uniform) or one per satellite (3)"),
    ({"kind": "pd", "kp_n2": -1.0}, "controller.kp_n2", "-1.0: must be >= 0"),
    ({"kind": "pd", "kd_n": -0.5}, "controller.kd_n", "-0.5: must be >= 0"),
    ({"kind": "pd", "max_thrust": 0.0}, "controller.max_thrust", "0.0: must be > 0 (m/s^2)"),
    ({"kind": "mpc", "dt": 0.0}, "controller.dt", "0.0: must be > 0 (s)"),
    ({"kind": "mpc", "horizon": 0}, "controller.horizon", "0: must be in 1..10000 (steps)"),
    ({"kind": "mpc", "horizon": 10001}, "controller.horizon",
     "10001: must be in 1..10000 (steps)"),
    ({"kind": "mpc", "cost": "l3"}, "controller.cost", "'l3' is not one of "),
])
def test_controller_table_refusals(table, field, msg):
    got_field, got = _ctrl_refused(table)
    assert got_field == field
    assert got.startswith(f"f.toml: {field}: {msg}")


def test_controller_tables_in_si():
    import momex_opt as mx
    n = mx.Orbit(radius=6800e3).n
    out, eq = _ctrl({"kind": "pd", "kp_n2": [4.0, 5.0, 6.0], "kd_n": 2.0, "max_thrust": 1e-4})
    assert out["kind"] == "pd" and out["max_thrust"] == 1e-4
    assert out["kp"] == pytest.approx([4 * n * n, 5 * n * n, 6 * n * n], rel=1e-15)
    assert out["kd"] == pytest.approx(2 * n, rel=1e-15)
    out, _ = _ctrl({"kind": "pd", "kp": 3e-6})
    assert out == {"kind": "pd", "kp": 3e-6}
    out, _ = _ctrl({"kind": "mpc", "alpha_control": True, "horizon": 7})
    assert out["alpha_control"] is True and out["horizon"] == 7 and out["dt"] == 60.0
    assert _ctrl({"kind": "none"})[0] == {"kind": "none"}


def _pair_file_refused(tmp_path, old, new):
    """The shipped pair reconfiguration file with ``old`` replaced by ``new``, loaded:
    returns (path, ProblemFileError)."""
    from momex_opt.exceptions import ProblemFileError
    from momex_opt.problems import default_problems_dir, load_reconfiguration
    text = (default_problems_dir() / "reconfiguration" / "reconf_eq45_pair.toml").read_text()
    assert old in text
    f = tmp_path / "edited.toml"
    f.write_text(text.replace(old, new))
    with pytest.raises(ProblemFileError) as e:
        load_reconfiguration(f)
    return f, e.value


# ----------------------------------------------- reconfiguration files: error fields
@pytest.mark.parametrize("name, given, want", [
    (None, {}, "maneuver"),
    ("target.masses", {}, "target.masses"), ("start.links", {}, "start.links"),
    ("duration", {"duration_s": 10.0}, "maneuver.duration_s"),
    ("duration", {"duration_orbits": 1.0}, "maneuver.duration_orbits"),
    ("initial_deviation", {}, "initial_deviation.offsets"),
    ("min_distance", {}, "maneuver.min_distance"),
    ("targets", {}, "maneuver.targets"),            # a prefix match needs the dot
])
def test_reconfiguration_error_fields_are_file_fields(name, given, want):
    from momex_opt.problems import _maneuver_field
    assert _maneuver_field(name, given) == want


def test_a_problem_refusal_names_the_file_field(tmp_path):
    f, err = _pair_file_refused(tmp_path, "min_distance = 5.0", "min_distance = 500.0")
    assert err.field == "maneuver.min_distance"
    assert str(err).startswith(f"{f}: maneuver.min_distance: ")


# ------------------------------------------------------------ reading a problem file
def _read_refused(path):
    from momex_opt.exceptions import ProblemFileError
    from momex_opt.problems import load_problem
    with pytest.raises(ProblemFileError) as e:
        load_problem(path)
    assert e.value.field == "path"
    return str(e.value)


def test_a_pipe_is_refused_without_waiting(tmp_path):
    import os
    fifo = tmp_path / "p.toml"
    os.mkfifo(fifo)
    assert _read_refused(fifo) == (f"{fifo}: not a regular file (a device or pipe); problem "
                                   f"files are UTF-8 TOML files")


def test_size_limit_on_both_sides(tmp_path, monkeypatch):
    from momex_opt import problems
    monkeypatch.setattr(problems, "MAX_PROBLEM_FILE_BYTES", 64)
    ok = tmp_path / "ok.toml"
    ok.write_bytes(b"#" * 63 + b"\n")                       # 64 bytes: read, then parsed
    assert "larger than" not in _problem_error(ok)
    big = tmp_path / "big.toml"
    big.write_bytes(b"#" * 64 + b"\n")                      # 65 bytes
    assert _read_refused(big) == (f"{big}: larger than MAX_PROBLEM_FILE_BYTES = 64 bytes; "
                                  f"not a problem file")


def _problem_error(path):
    from momex_opt.exceptions import ProblemFileError
    from momex_opt.problems import load_problem
    with pytest.raises(ProblemFileError) as e:
        load_problem(path)
    return str(e.value)


def test_old_mac_and_windows_line_ends_inside_a_multiline_string(tmp_path):
    from momex_opt.problems import _read_toml
    for nl in ("\r\n", "\r"):
        f = tmp_path / "t.toml"
        f.write_bytes(f'title = """a{nl}b"""{nl}x = 1{nl}'.encode())
        assert _read_toml(f) == {"title": "a\nb", "x": 1}, repr(nl)


@pytest.mark.parametrize("orbit, field, msg", [
    ("radius = 6800e3\naltitude = 400e3", "orbit.radius",
     "give exactly one of radius or altitude (m)"),
    ("", "orbit.radius", "give exactly one of radius or altitude (m)"),
    ("radius = -1.0", "orbit.radius", "radius = -1.0"),
    ("altitude = -7e6", "orbit.altitude", ""),
    ("radius = 6800e3\nheight = 3", "orbit.height", "unknown key"),
])
def test_orbit_table_refusals_by_dotted_field(tmp_path, orbit, field, msg):
    f, err = _pair_file_refused(tmp_path, "radius = 6800e3              # m", orbit)
    assert err.field == field
    assert str(err).startswith(f"{f}: {field}: {msg}")


def test_orbit_by_altitude_and_duration_rules(tmp_path):
    import momex_opt as mx
    from momex_opt.exceptions import ProblemFileError
    from momex_opt.problems import default_problems_dir, load_reconfiguration
    text = (default_problems_dir() / "reconfiguration" / "reconf_eq45_pair.toml").read_text()
    f = tmp_path / "a.toml"
    f.write_text(text.replace("radius = 6800e3", "altitude = 421863.0"))
    got = load_reconfiguration(f)
    assert got.orbit.radius == mx.Orbit.from_altitude(421863.0).radius
    for dur in ("0.0", "-1.0"):
        f.write_text(text.replace("duration_orbits = 1.0", f"duration_orbits = {dur}"))
        with pytest.raises(ProblemFileError) as e:
            load_reconfiguration(f)
        assert str(e.value) == f"{f}: maneuver.duration_orbits: {dur}: must be > 0"
    f.write_text(text + "\n[initial_deviation]\nrows = [[0.0, 0.0, 0.0, 0.0, 0.0, 0.0]]\n")
    with pytest.raises(ProblemFileError) as e:
        load_reconfiguration(f)
    assert e.value.field.startswith("initial_deviation")
    assert str(e.value).startswith(f"{f}: initial_deviation")


# --------------------------------------------------- [controller]: edges of each rule
@pytest.mark.parametrize("table, want", [
    ({"kind": "pd", "kp": 0.0, "kd": 0.0}, {"kind": "pd", "kp": 0.0, "kd": 0.0}),
    ({"kind": "pd", "kp": [0.0, 1e-6, 2e-6]}, {"kind": "pd", "kp": [0.0, 1e-6, 2e-6]}),
    ({"kind": "pd", "kd": 0.5}, {"kind": "pd", "kd": 0.5}),
])
def test_controller_pd_zero_gains_are_allowed(table, want):
    assert _ctrl(table)[0] == want


@pytest.mark.parametrize("key, unit", [("thrust_max", "m/s^2"), ("deadband", "m"), ("dt", "s")])
def test_controller_mpc_positive_settings(key, unit):
    field, msg = _ctrl_refused({"kind": "mpc", key: 0.0})
    assert field == f"controller.{key}"
    assert msg == f"f.toml: controller.{key}: 0.0: must be > 0 ({unit})"
    assert _ctrl({"kind": "mpc", key: 0.5})[0][key] == 0.5


@pytest.mark.parametrize("h", [1, 10000])
def test_controller_mpc_horizon_edges_accepted(h):
    assert _ctrl({"kind": "mpc", "horizon": h})[0]["horizon"] == h


def test_controller_choice_and_type_messages():
    from momex_opt.mpc.controller import COSTS
    field, msg = _ctrl_refused({"kind": "mpc", "cost": "l3"})
    assert msg == f"f.toml: controller.cost: 'l3' is not one of {', '.join(COSTS)}"
    field, msg = _ctrl_refused({"kind": "mpc", "dt": "60"})
    assert field == "controller.dt" and msg.startswith("f.toml: controller.dt: ")


def test_a_problem_files_controller_error_names_the_file(tmp_path):
    from momex_opt.exceptions import ProblemFileError
    from momex_opt.problems import default_problems_dir, load_problem
    text = (default_problems_dir() / "eq45_two_craft.toml").read_text()
    f = tmp_path / "c.toml"
    assert text.count('kind = "pd"') == 1
    f.write_text(text.replace('kind = "pd"', 'kind = "lqr"'))
    with pytest.raises(ProblemFileError) as e:
        load_problem(f)
    assert str(e.value) == f"{f}: controller.kind: 'lqr' is not one of none, pd, mpc"
    f.write_text("unknown = 1\n" + text)
    with pytest.raises(ProblemFileError) as e:
        load_problem(f)
    assert e.value.field == "unknown" and str(e.value).startswith(f"{f}: unknown: ")


def test_reconfiguration_file_fields(tmp_path):
    from momex_opt.exceptions import ProblemFileError
    from momex_opt.problems import default_problems_dir, load_reconfiguration
    src = default_problems_dir() / "reconfiguration" / "reconf_eq45_pair.toml"
    text = src.read_text()
    f = tmp_path / "my_move.toml"
    f.write_text("\n".join(ln for ln in text.splitlines() if not ln.startswith("title")))
    got = load_reconfiguration(f)
    assert got.title == "my_move" and got.name == "my_move" and got.path == f
    assert load_reconfiguration(src).title == ("Minimum-propellant reconfiguration of the "
                                               "two-craft pair")
    f.write_text(text.replace("duration_orbits = 1.0", "duration_orbits = 1.0\nduration_s = 60.0"))
    with pytest.raises(ProblemFileError) as e:
        load_reconfiguration(f)
    assert str(e.value) == (f"{f}: maneuver.duration_orbits: give exactly one of "
                            f"duration_orbits (orbital periods) or duration_s (s)")
    f.write_text("extra = 2\n" + text)
    with pytest.raises(ProblemFileError) as e:
        load_reconfiguration(f)
    assert e.value.field == "extra" and str(e.value).startswith(f"{f}: extra: ")


@pytest.mark.parametrize("dur, field", [("duration_orbits = 100.0", "maneuver.duration_orbits"),
                                        ("duration_s = 1e9", "maneuver.duration_s")])
def test_a_duration_the_problem_refuses_is_named_as_written(tmp_path, dur, field):
    """ReconfigurationProblem refuses more than 50 orbits (field "duration"): the file's
    error names the key the file used."""
    f, err = _pair_file_refused(tmp_path, "duration_orbits = 1.0", dur)
    assert err.field == field
    assert str(err).startswith(f"{f}: {field}: duration = ")
    assert "more than 50 orbits" in str(err)
