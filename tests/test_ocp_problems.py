"""Reconfiguration files: every shipped file loads to the stated manoeuvre; bad files fail
naming the dotted field before any solver runs; the schema document lists every key."""

import inspect
import math
from pathlib import Path
import re

import numpy as np
import pytest

from momex_opt import problems as pr
from momex_opt.exceptions import ProblemFileError
from momex_opt.ocp import ReconfigurationProblem
from momex_opt.problems import load_reconfiguration

from conftest import mean_motion

ROOT = Path(__file__).resolve().parents[1]
RECONF = ROOT / "problems" / "reconfiguration"
FILES = sorted(RECONF.glob("reconf_*.toml"))
DOC = ROOT / "docs" / "reconfiguration_files.md"
R = 6800e3                      # m, every shipped file (Sec. V)


def _period(radius=R):
    return 2 * math.pi / mean_motion(radius)   # Kepler's third law, independent of Orbit


def test_the_five_issue_cases_are_shipped():
    assert [f.stem for f in FILES] == ["reconf_eq45_fast", "reconf_eq45_pair",
                                       "reconf_eq45_pair_offset", "reconf_eq47_five",
                                       "reconf_fig2_pairs"]


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.stem)
def test_shipped_file_loads_with_a_source_and_a_distance_constraint(path):
    r = load_reconfiguration(path)
    assert isinstance(r.problem, ReconfigurationProblem)
    assert r.source.startswith("Sec."), "each file cites where in the paper it comes from"
    assert r.name == path.stem and r.title
    # issue 9: "a distance constraint is not optional in practice"
    assert r.problem.min_distance is not None and r.problem.min_distance > 0
    for eq in (r.problem.start, r.problem.target):
        assert np.abs(eq.residual()).max() <= 1e-12 * eq.force_scale   # Eq. (3)
        assert (eq.alpha > 0).all()
    np.testing.assert_array_equal(r.problem.start.masses, r.problem.target.masses)


def _pair_reference(z1, m1=1000.0):
    # Eq. (10): alpha = m1 n^2 z1 for the z-axis pair
    return m1 * mean_motion(R) ** 2 * z1


def test_eq45_pair_is_the_papers_reconfiguration():
    p = load_reconfiguration(RECONF / "reconf_eq45_pair.toml").problem
    # Sec. V / Fig. 10: masses 1000, 100 kg; z (10, -100) -> (20, -200) m; y = 10 m
    np.testing.assert_array_equal(p.start.masses, [1000.0, 100.0])
    np.testing.assert_allclose(p.start.positions, [[0, 10, 10], [0, 10, -100]], rtol=1e-12)
    np.testing.assert_allclose(p.target.positions, [[0, 10, 20], [0, 10, -200]], rtol=1e-12)
    # target alpha from Eq. (10) with n from Kepler's law: 0.02535 N
    assert p.target.alpha[0] == pytest.approx(_pair_reference(20.0), rel=1e-12)
    assert p.start.alpha[0] == pytest.approx(_pair_reference(10.0), rel=1e-12)
    assert p.duration == pytest.approx(_period(), rel=1e-12)       # one orbit
    assert p.intervals == 200 and p.min_distance == 5.0
    assert p.alpha_max is None and p.thrust_max is None and p.beam_clearance is None
    assert (p.thrust_norm, p.objective, p.dynamics) == ("axis", "propellant", "hill")
    np.testing.assert_array_equal(p.initial_deviation, np.zeros((2, 6)))   # unperturbed


def test_eq45_offset_starts_1_m_off_in_plane():
    p = load_reconfiguration(RECONF / "reconf_eq45_pair_offset.toml").problem
    expected = np.zeros((2, 6))
    expected[0, 0] = 1.0                                 # dx = 1 m on satellite 1
    np.testing.assert_array_equal(p.initial_deviation, expected)
    np.testing.assert_allclose(p.initial_state()[0, :3], [1.0, 10.0, 10.0], rtol=1e-12)
    assert p.duration == pytest.approx(_period(), rel=1e-12)


def test_eq45_fast_has_bounds_near_the_target_force():
    r = load_reconfiguration(RECONF / "reconf_eq45_fast.toml")
    p = r.problem
    assert r.duration_orbits == pytest.approx(0.25, rel=1e-12)
    assert p.duration == pytest.approx(0.25 * _period(), rel=1e-12)
    # alpha_max = 1.2 x the target's alpha (to 4 digits, as typed in the file)
    assert p.alpha_max[0] / _pair_reference(20.0) == pytest.approx(1.2, abs=1e-3)
    assert p.thrust_max == 3e-5


def test_eq47_five_is_re_spaced_from_10_to_20_m():
    p = load_reconfiguration(RECONF / "reconf_eq47_five.toml").problem
    np.testing.assert_array_equal(p.start.masses, [1000.0] * 5)
    np.testing.assert_allclose(-np.diff(p.start.positions[:, 2]), 10.0, rtol=1e-12)
    np.testing.assert_allclose(-np.diff(p.target.positions[:, 2]), 20.0, rtol=1e-12)
    assert p.intervals == 100 and p.beam_clearance is None and p.min_distance == 5.0
    # Eq. (15)-(17) for equal masses m, spacing d, 5 satellites: outer links m n^2 (2d),
    # inner links m n^2 (3d) (the force balance of the outer two satellites)
    n2 = mean_motion(R) ** 2
    np.testing.assert_allclose(p.target.alpha, 1000.0 * n2 * np.array([40, 60, 60, 40]),
                               rtol=1e-12)


def test_fig2_pairs_keep_masses_and_set_active_bounds():
    p = load_reconfiguration(RECONF / "reconf_fig2_pairs.toml").problem
    # three pairs, upper masses 100 kg, lower from Eq. (9): m_l = -m_u z_u / z_l
    zu, zl = np.array([30.0, 40.0, 30.0]), np.array([-30.0, -20.0, -60.0])
    np.testing.assert_allclose(p.start.masses[1::2], -100.0 * zu / zl, rtol=1e-12)
    np.testing.assert_array_equal(p.start.masses[0::2], 100.0)
    np.testing.assert_array_equal(p.start.links, [[0, 1], [2, 3], [4, 5]])
    np.testing.assert_array_equal(p.start.positions[0::2, 1], [-20.0, 0.0, 20.0])
    np.testing.assert_array_equal(p.target.positions[0::2, 1], [-10.0, 0.0, 10.0])
    # the bounds sit just below the target's own distances (hand-computed: closest pair
    # (0, 30) - (10, 20) m -> sqrt(200) m; neighbouring beams 10 m away along-track)
    assert math.sqrt(200.0) - 0.1 < p.min_distance < math.sqrt(200.0)
    assert 9.0 < p.beam_clearance < 10.0


# ------------------------------------------------------------------ bad files
EQ45 = (RECONF / "reconf_eq45_pair.toml").read_text()


def _write(tmp_path, text, name="case.toml"):
    f = tmp_path / name
    f.write_text(text)
    return f


def _maneuver(body):
    """The eq45 pair with its [maneuver] table replaced by ``body``."""
    head = EQ45.split("[maneuver]")[0]
    return head + "[maneuver]\n" + body


BAD = {
    "unknown_top_key": ("wobble = 1\n" + EQ45, "wobble", "unknown key"),
    "unknown_maneuver_key": (_maneuver("duration_orbits = 1.0\nspeed = 3\n"),
                             "maneuver.speed", "unknown key"),
    "unknown_start_key": (EQ45.replace("[start]", "[start]\ncolour = 'red'"),
                          "start.colour", "unknown key"),
    "missing_maneuver": (EQ45.split("[maneuver]")[0], "maneuver", "missing required field"),
    "missing_target": (EQ45.replace("[target]", "[other]"), "other", "unknown key"),
    "missing_start_kind": (EQ45.replace('kind = "chain"\n', "", 1),
                           "start.kind", "missing required field"),
    "both_durations": (_maneuver("duration_orbits = 1.0\nduration_s = 5000.0\n"),
                       "maneuver.duration_orbits", "exactly one of duration_orbits"),
    "no_duration": (_maneuver("intervals = 20\n"), "maneuver.duration_orbits",
                    "exactly one of duration_orbits"),
    "duration_zero": (_maneuver("duration_orbits = 0.0\n"), "maneuver.duration_orbits",
                      "must be > 0"),
    "duration_s_negative": (_maneuver("duration_s = -10.0\n"), "maneuver.duration_s",
                            "must be > 0"),
    "intervals_zero": (_maneuver("duration_orbits = 1.0\nintervals = 0\n"),
                       "maneuver.intervals", "must be between 1 and"),
    "intervals_float": (_maneuver("duration_orbits = 1.0\nintervals = 20.5\n"),
                        "maneuver.intervals", "expected an integer"),
    "intervals_string": (_maneuver("duration_orbits = 1.0\nintervals = '20'\n"),
                         "maneuver.intervals", "expected an integer"),
    "min_distance_above_spacing": (_maneuver("duration_orbits = 1.0\nmin_distance = 200.0\n"),
                                   "maneuver.min_distance",
                                   "larger than the 110 m between satellites 0 and 1 at the "
                                   "start"),
    "alpha_max_below_target": (_maneuver("duration_orbits = 1.0\nalpha_max = 0.02\n"),
                               "maneuver.alpha_max", "below the 0.0253537 N"),
    "target_other_masses": (EQ45.replace("masses = [1000.0, 100.0]\nz = [20.0",
                                         "masses = [2000.0, 200.0]\nz = [20.0"),
                            "target.masses", "differ from start.masses"),
    "target_no_equilibrium": (EQ45.replace("z = [20.0, -200.0]", "z = [20.0, -100.0]"),
                              "target", "target"),
    "thrust_norm_unknown": (_maneuver("duration_orbits = 1.0\nthrust_norm = 'l1'\n"),
                            "maneuver.thrust_norm", "must be one of"),
    "alpha_max_wrong_length": (_maneuver("duration_orbits = 1.0\nalpha_max = [1.0, 2.0]\n"),
                               "maneuver.alpha_max", "one per link"),
    "deviation_wrong_rows": (EQ45 + "\n[initial_deviation]\noffsets = [[1.0, 0, 0, 0, 0, 0]]\n",
                             "initial_deviation.offsets", "expected 2 rows of 6 values"),
    "orbit_both": (EQ45.replace("radius = 6800e3", "radius = 6800e3\naltitude = 400e3"),
                   "orbit.radius", "exactly one of radius or altitude"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_file_names_the_dotted_field(tmp_path, case):
    text, field, words = BAD[case]
    f = _write(tmp_path, text)
    with pytest.raises(ProblemFileError) as e:
        load_reconfiguration(f)
    assert e.value.field.startswith(field), (e.value.field, str(e.value))
    assert str(e.value).startswith(f"{f}: {e.value.field}: ")
    assert words in str(e.value)


def test_target_no_equilibrium_keeps_the_formation_solvers_field(tmp_path):
    # z2 = -100 m with z1 = 20 m: the centre of mass is off the reference (Eq. 9)
    f = _write(tmp_path, BAD["target_no_equilibrium"][0])
    with pytest.raises(ProblemFileError, match="target") as e:
        load_reconfiguration(f)
    assert e.value.field.split(".")[0] == "target"
    assert "formation" not in e.value.field


def test_min_distance_above_target_spacing_names_the_target(tmp_path):
    # the five-craft chain starts 10 m apart, ends 20 m apart: 12 m fails at the start
    text = (RECONF / "reconf_eq47_five.toml").read_text().replace(
        "min_distance = 5.0", "min_distance = 12.0")
    with pytest.raises(ProblemFileError, match=r"maneuver\.min_distance: .* at the start"):
        load_reconfiguration(_write(tmp_path, text))


def test_duration_s_is_taken_in_seconds(tmp_path):
    r = load_reconfiguration(_write(tmp_path, _maneuver("duration_s = 1234.5\n")))
    assert r.problem.duration == 1234.5
    assert r.duration_orbits == pytest.approx(1234.5 / _period(), rel=1e-12)
    assert r.problem.intervals == 200                     # the default


def test_missing_and_non_toml_files(tmp_path):
    with pytest.raises(ProblemFileError, match="no such problem file") as e:
        load_reconfiguration(tmp_path / "nope.toml")
    assert e.value.field == "path"
    with pytest.raises(ProblemFileError, match="not valid TOML"):
        load_reconfiguration(_write(tmp_path, "source = \n"))


def test_a_formation_file_is_not_a_reconfiguration_file():
    with pytest.raises(ProblemFileError, match="formation: unknown key") as e:
        load_reconfiguration(ROOT / "problems" / "eq45_two_craft.toml")
    assert e.value.field == "formation"


# ------------------------------------------------------------------ the schema document
def _doc_tables():
    """{section: {key: default cell}} from the tables of docs/reconfiguration_files.md."""
    sections, current = {}, None
    for line in DOC.read_text().splitlines():
        if line.startswith("#"):
            h = line.lstrip("#").strip()
            m = re.fullmatch(r'`kind = "(\w+)"`', h)
            if h == "Top level":
                current = "top"
            elif h == "`[orbit]`":
                current = "orbit"
            elif h == "`[start]` and `[target]`":
                current = "formation"
            elif m:
                current = f"formation:{m.group(1)}"
            elif h.startswith("`[[start.chains]]`"):
                current = "chain_table"
            elif h in ("`[maneuver]`", "`[initial_deviation]`"):
                current = h.strip("`[]")
            else:
                current = None
            continue
        m = re.match(r"\| `(\w+)` \|", line)
        if current and m:
            cells = [c.strip() for c in line.strip("|").split("|")]
            sections.setdefault(current, {})[m.group(1)] = cells[4]
    return sections


def test_every_key_the_loader_accepts_is_documented_and_vice_versa():
    expected = {"top": pr.RECONFIGURATION_TOP_FIELDS, "orbit": pr.ORBIT_FIELDS,
                "formation": {"kind": None}, "chain_table": pr.CHAIN_TABLE_FIELDS,
                "maneuver": pr.MANEUVER_FIELDS,
                "initial_deviation": pr.INITIAL_DEVIATION_FIELDS,
                **{f"formation:{k}": v for k, v in pr.FORMATION_FIELDS.items()}}
    doc = _doc_tables()
    assert set(doc) == set(expected)
    for section, spec in expected.items():
        assert set(doc[section]) == set(spec), section


def test_documented_maneuver_defaults_are_the_problems_defaults():
    sig = inspect.signature(ReconfigurationProblem)
    doc = _doc_tables()["maneuver"]
    for key, cell in doc.items():
        if key.startswith("duration"):
            continue
        default = sig.parameters[key].default
        if default is None:
            assert cell == "none", key
        elif isinstance(default, str):
            assert cell == f'`"{default}"`', key
        else:
            assert cell == str(default), key


# ------------------------------------------------------------------ the Fig. 2 solve
@pytest.mark.slow
def test_fig2_reshaping_solves_and_keeps_both_distance_bounds():
    """The Fig. 2 file solved at its own intervals (~15-60 s): converged, the recomputed
    evidence within tolerance, and both bounds held, checked here from the returned
    nodes against hand-written geometry (not the optimizer's or the evidence's).
    Measured: closest pair 14.123 m (bound 14.1 m, the target 14.142 m), beams at
    least 9.974 m between samples (bound 9.9 m: the target's own 10 m), 0.610 kg m/s."""
    from momex_opt.ocp import solve_reconfiguration
    p = load_reconfiguration(RECONF / "reconf_fig2_pairs.toml").problem
    sol = solve_reconfiguration(p)
    assert sol.success, sol.message
    assert all(v <= sol.tolerances[k] for k, v in sol.violations.items())
    pos = sol.hill[:, :, :3]
    # pairs: the closest approach at the nodes is at least the bound and near it (the
    # target itself sits 4.2 cm above it)
    d = min(np.linalg.norm(pos[:, i] - pos[:, j], axis=1).min()
            for i in range(6) for j in range(i + 1, 6))
    assert p.min_distance - 1e-6 <= d < math.sqrt(200.0) + 1e-9
    # beams: each satellite's distance from the segments of the other two links
    links = np.asarray(p.start.links)
    worst = np.inf
    for k in range(6):
        for a, b in links:
            if k in (a, b):
                continue
            ab = pos[:, b] - pos[:, a]
            t = np.clip(np.sum((pos[:, k] - pos[:, a]) * ab, axis=1)
                        / np.sum(ab * ab, axis=1), 0.0, 1.0)
            worst = min(worst, np.linalg.norm(pos[:, k] - pos[:, a] - t[:, None] * ab,
                                              axis=1).min())
    assert p.beam_clearance - 1e-6 <= worst <= 10.0 + 1e-9
    # some propellant is spent: the exchange forces alone cannot move the pairs apart
    # along-track (they act along z); the centre of each pair must travel 10 m in y
    assert sol.propellant > 0.01
