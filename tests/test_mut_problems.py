"""Problem files, pinned check by check (mutation survivors of issue 13).

Every refusal of ``momex_opt.problems`` is written out here: the field the
ProblemFileError names and its whole message, typed from the rule it states. Every
accepted file is checked against values computed by hand here (Eq. 9, 10, 17, 18, the
circle layout of Fig. 2a, numpy's documented ``default_rng``), never by loading a second
file through the same code.
"""

import math
from pathlib import Path

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.problems import circle_pairs, load_problem, random_pairs

from conftest import mean_motion

#: WGS-84 equatorial radius, m, typed here (the orbit module imports its own copy).
R_EQ = 6378137.0

HEAD = 'source = "Sec. V, Eq. (45)"\n[orbit]\nradius = 6800e3\n'
PAIR = HEAD + '[formation]\nkind = "chain"\nmasses = [1000.0, 100.0]\nz = [10.0, -100.0]\n'
TRIPLE = HEAD + '[formation]\nkind = "chain"\nmasses = [500.0, 500.0, 500.0]\nseparations = [10.0, 10.0]\n'
KINDS = "chain, positions, pairs, pairs_circle, pairs_random, chains"
OFFSETS_RULE = ("expected 2 rows of 6 values (dx, dy, dz in m, dvx, dvy, dvz in m/s), "
                "one per satellite")


def _write(tmp_path, text, name="case.toml"):
    f = tmp_path / name
    f.write_text(text, encoding="utf-8")
    return f


def _refusal(tmp_path, text):
    f = _write(tmp_path, text)
    with pytest.raises(mx.ProblemFileError) as err:
        load_problem(f)
    return f, err.value


def _formation(body):
    return HEAD + "[formation]\n" + body


# ------------------------------------------------------------------ refusals
# (file text, field, the message after "<path>: <field>: ")
REFUSALS = [
    # unknown keys, listing the allowed ones in sorted order
    ("colour = 3\n" + PAIR, "colour",
     "unknown key; allowed here: control, controller, formation, orbit, perturbation, reconfiguration, "
     "source, title"),
    (PAIR.replace("radius = 6800e3", "radius = 6800e3\nheight = 1.0"), "orbit.height",
     "unknown key; allowed here: altitude, radius"),
    (PAIR + "[control]\nki = 1.0\n", "control.ki",
     "unknown key; allowed here: along_track, kd, kp, kp_n2"),
    (PAIR + "[perturbation]\nrows = 2\n", "perturbation.rows", "unknown key; allowed here: offsets"),
    (PAIR + "[reconfiguration]\nz1_final = 20.0\ndamping = 0.5\nk = 1\n", "reconfiguration.k",
     "unknown key; allowed here: damping, start_orbits, z1_final"),
    (PAIR + "speed = 1.0\n", "formation.speed", "unknown key; allowed here: masses, separations, y, z"),
    # missing required fields
    (PAIR.replace('source = "Sec. V, Eq. (45)"\n', ""), "source", "missing required field"),
    ('source = "x"\n[formation]\nkind = "chain"\nmasses = [1.0]\nz = [0.0]\n', "orbit",
     "missing required field"),
    (HEAD, "formation", "missing required field"),
    (PAIR.replace("masses = [1000.0, 100.0]\n", ""), "formation.masses", "missing required field"),
    (PAIR + "[reconfiguration]\ndamping = 0.5\n", "reconfiguration.z1_final",
     "missing required field"),
    (PAIR + "[reconfiguration]\nz1_final = 20.0\n", "reconfiguration.damping",
     "missing required field"),
    (PAIR + "[perturbation]\n", "perturbation.offsets", "missing required field"),
    # wrong kinds of value
    (PAIR.replace('source = "Sec. V, Eq. (45)"', "source = 3"), "source", "expected a string, got 3"),
    (PAIR.replace('source = "Sec. V, Eq. (45)"', 'source = "s"\ntitle = 1.5'), "title",
     "expected a string, got 1.5"),
    ('source = "s"\norbit = 3\n[formation]\nkind = "chain"\nmasses = [1.0]\nz = [0.0]\n', "orbit",
     "must be a table, got 3"),
    ('perturbation = "pd"\n' + PAIR, "perturbation",
     "must be a table, got 'pd'"),
    (PAIR.replace("masses = [1000.0, 100.0]", 'masses = [1000.0, "a"]'), "formation.masses",
     "expected a number, got 'a'"),
    (PAIR.replace("masses = [1000.0, 100.0]", "masses = [1000.0, true]"), "formation.masses",
     "expected a number, got True"),
    (PAIR.replace("masses = [1000.0, 100.0]", "masses = [1000.0, inf]"), "formation.masses",
     "inf is not finite"),
    (PAIR.replace("masses = [1000.0, 100.0]", "masses = [nan, 100.0]"), "formation.masses",
     "nan is not finite"),
    (PAIR.replace("masses = [1000.0, 100.0]", "masses = 1000.0"), "formation.masses",
     "expected an array, got 1000.0"),
    (PAIR.replace("radius = 6800e3", 'radius = "6800 km"'), "orbit.radius",
     "expected a number, got '6800 km'"),
    (PAIR.replace("radius = 6800e3", "radius = false"), "orbit.radius",
     "expected a number, got False"),
    (PAIR + "[control]\nkd = -inf\n", "control.kd", "-inf is not finite"),
    (_formation('kind = "positions"\nmasses = [1.0, 1.0]\npositions = [[0, 0, 1], [0, 0, -1]]\n'
                'links = [[0, 1.0]]\n'), "formation.links", "expected an integer, got 1.0"),
    (_formation('kind = "positions"\nmasses = [1.0, 1.0]\npositions = [[0, 0, 1], [0, 0, -1]]\n'
                'links = [[0, true]]\n'), "formation.links", "expected an integer, got True"),
    (_formation('kind = "positions"\nmasses = [1.0, 1.0]\npositions = [[0, 0, 1], 5.0]\n'
                'links = [[0, 1]]\n'), "formation.positions", "expected an array, got 5.0"),
    (_formation('kind = "positions"\nmasses = [1.0, 1.0]\npositions = 2.0\nlinks = [[0, 1]]\n'),
     "formation.positions", "expected an array, got 2.0"),
    (_formation('kind = "positions"\nmasses = [1.0, 1.0]\npositions = [[0, 0, 1], [0, 0, "x"]]\n'
                'links = [[0, 1]]\n'), "formation.positions", "expected a number, got 'x'"),
    (_formation('kind = "pairs_circle"\nradii = [10.0]\ncounts = [2.5]\nmasses_upper = 1.0\n'),
     "formation.counts", "expected an integer, got 2.5"),
    (_formation('kind = "pairs_circle"\nradii = [10.0]\ncounts = 2\nmasses_upper = 1.0\n'),
     "formation.counts", "expected an array, got 2"),
    (_formation('kind = "pairs_random"\ncount = 2.0\nseed = 1\ny_range = [0.0, 1.0]\n'
                'z_upper_range = [1.0, 2.0]\nz_lower_range = [-2.0, -1.0]\nmasses_upper = 1.0\n'),
     "formation.count", "expected an integer, got 2.0"),
    (_formation('kind = "pairs"\ny = [0.0]\nz_upper = [10.0]\nz_lower = [-100.0]\n'
                'masses_upper = "heavy"\n'), "formation.masses_upper",
     "expected a number, got 'heavy'"),
    (_formation('kind = "pairs"\ny = [0.0]\nz_upper = [10.0]\nz_lower = [-100.0]\n'
                'masses_upper = [1000.0, "x"]\n'), "formation.masses_upper",
     "expected a number, got 'x'"),
    (_formation('kind = "chains"\nchains = 3\n'), "formation.chains",
     "expected an array of tables ([[...]])"),
    (_formation('kind = "chains"\nchains = [1, 2]\n'), "formation.chains",
     "expected an array of tables ([[...]])"),
    (_formation('kind = "chains"\n[[formation.chains]]\nmasses = [1.0, 1.0]\nseparations = [2.0]\n'),
     "formation.chains[0].y", "missing required field"),
    (_formation('kind = "chains"\n[[formation.chains]]\nmasses = [1.0, 1.0]\nseparations = [2.0]\n'
                'y = 0.0\n[[formation.chains]]\nmasses = [1.0, 1.0]\nseparations = [2.0]\ny = 9.0\n'
                'z = 1\n'),
     "formation.chains[1].z", "unknown key; allowed here: masses, separations, y"),
    # the formation kind
    (_formation('masses = [1.0]\n'), "formation.kind", f"missing required field; one of {KINDS}"),
    (_formation('kind = "ring"\n'), "formation.kind", f"'ring' is not one of {KINDS}"),
    (_formation('kind = "chain"\nmasses = [1.0, 1.0]\n'), "formation.separations",
     "give exactly one of separations (Eq. 17) or z (Eq. 15)"),
    (_formation('kind = "chain"\nmasses = [1.0, 1.0]\nz = [1.0, -1.0]\nseparations = [2.0]\n'),
     "formation.separations", "give exactly one of separations (Eq. 17) or z (Eq. 15)"),
    # the orbit
    (PAIR.replace("radius = 6800e3", "radius = 6800e3\naltitude = 421863.0"), "orbit.radius",
     "give exactly one of radius or altitude (m)"),
    (PAIR.replace("radius = 6800e3\n", ""), "orbit.radius",
     "give exactly one of radius or altitude (m)"),
    (PAIR.replace("radius = 6800e3", "altitude = -5.0"), "orbit.altitude",
     "altitude = -5.0 m: must be > 0 (above Earth's surface)"),
    (PAIR.replace("radius = 6800e3", "radius = 6000e3"), "orbit.radius",
     "radius = 6000000.0 m: a circular orbit must lie above Earth's surface "
     "(radius > 6378137.0 m)"),
    # the perturbation: one row of six per satellite
    (PAIR + "[perturbation]\noffsets = [[0, 0, 0, 0, 0, 0]]\n", "perturbation.offsets", OFFSETS_RULE),
    (PAIR + "[perturbation]\noffsets = [[0, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0]]\n",
     "perturbation.offsets", OFFSETS_RULE),
    (PAIR + "[perturbation]\noffsets = [[0, 0, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0]]\n",
     "perturbation.offsets", OFFSETS_RULE),
    # control
    (PAIR + "[control]\nkp_n2 = [4.0]\nkp = [1e-6]\n", "control.kp",
     "give kp (1/s^2) or kp_n2 (units of n^2), not both"),
    (PAIR + "[control]\nkd = -1e-4\n", "control.kd", "-0.0001: must be >= 0 (1/s)"),
    (PAIR + "[control]\nalong_track = 'sideways'\n", "control.along_track",
     "'sideways' is not one of absolute, relative"),
    (PAIR + "[control]\nalong_track = 'Absolute'\n", "control.along_track",
     "'Absolute' is not one of absolute, relative"),
    # reconfiguration (Eq. 39, a two-craft law)
    (TRIPLE + "[reconfiguration]\nz1_final = 20.0\ndamping = 0.5\n", "reconfiguration",
     "the Eq. (39) law is for a two-craft pair; this formation has 3 satellites"),
    (PAIR + "[reconfiguration]\nz1_final = 0.0\ndamping = 0.5\n", "reconfiguration.z1_final",
     "0.0: must be > 0 (m)"),
    (PAIR + "[reconfiguration]\nz1_final = -20.0\ndamping = 0.5\n", "reconfiguration.z1_final",
     "-20.0: must be > 0 (m)"),
    (PAIR + "[reconfiguration]\nz1_final = 20.0\ndamping = 0.0\n", "reconfiguration.damping",
     "0.0: must be > 0"),
    (PAIR + "[reconfiguration]\nz1_final = 20.0\ndamping = -0.5\n", "reconfiguration.damping",
     "-0.5: must be > 0"),
    (PAIR + "[reconfiguration]\nz1_final = 20.0\ndamping = 0.5\nstart_orbits = -0.25\n",
     "reconfiguration.start_orbits", "-0.25: must be >= 0"),
]


@pytest.mark.parametrize("text, field, msg", REFUSALS,
                         ids=[f"{k}-{r[1]}" for k, r in enumerate(REFUSALS)])
def test_refusal_names_field_value_and_rule(tmp_path, text, field, msg):
    f, err = _refusal(tmp_path, text)
    assert err.field == field
    assert str(err) == f"{f}: {field}: {msg}"


# errors of the formation builders are passed on under "formation.<their field>",
# with their own message after the prefix
BUILDER_REFUSALS = [
    (_formation('kind = "chain"\nmasses = [1000.0, -1.0]\nz = [10.0, -100.0]\n'),
     "formation.masses", "masses[1] = -1.0: must be > 0"),
    (_formation('kind = "chain"\nmasses = [1000.0, 100.0]\nz = [-100.0, 10.0]\n'),
     "formation.z", "z[0] = -100.0 m and z[1] = 10.0 m: chain positions must be strictly "
     "decreasing from top to bottom (distinct, sorted)"),
    (_formation('kind = "chain"\nmasses = [1000.0, 100.0]\nseparations = [0.0]\n'),
     "formation.separations", "must be > 0"),
    (_formation('kind = "pairs"\ny = [0.0, 20.0]\nz_upper = [10.0, -5.0]\nz_lower = [-100.0, -50.0]\n'
                'masses_upper = 1000.0\n'), "formation.z_upper[1]",
     "z_upper[1] = -5.0 m: upper satellites must have z > 0"),
    (_formation('kind = "pairs_circle"\nradii = [10.0, 0.0]\ncounts = [2, 2]\nmasses_upper = 1.0\n'),
     "formation.radii[1]", "radii[1] = 0.0: must be > 0"),
    (_formation('kind = "pairs_circle"\nradii = [10.0]\ncounts = [2, 2]\nmasses_upper = 1.0\n'),
     "formation.counts", "radii has 1 entries, counts 2: give one count per circle"),
    (_formation('kind = "pairs_random"\ncount = 3\nseed = -1\ny_range = [0.0, 1.0]\n'
                'z_upper_range = [1.0, 2.0]\nz_lower_range = [-2.0, -1.0]\nmasses_upper = 1.0\n'),
     "formation.seed", "seed = -1: must be >= 0 (numpy.random.default_rng)"),
    (_formation('kind = "positions"\nmasses = [1000.0, 100.0]\n'
                'positions = [[10.0, 0.0, 0.0], [-100.0, 0.0, 0.0]]\nlinks = [[0, 1]]\n'),
     "formation.positions[1]", "attractive"),
]


@pytest.mark.parametrize("text, field, part", BUILDER_REFUSALS,
                         ids=[r[1] for r in BUILDER_REFUSALS])
def test_builder_refusal_is_passed_on_under_formation(tmp_path, text, field, part):
    f, err = _refusal(tmp_path, text)
    assert err.field == field
    prefix = f"{f}: {field}: "
    assert str(err).startswith(prefix)
    assert part in str(err)[len(prefix):]
    assert isinstance(err.__cause__, mx.InputError)      # raised from the builder's error
    assert str(err) == prefix + str(err.__cause__)


# ------------------------------------------------------------------ file errors
def test_file_errors_name_path(tmp_path):
    missing = tmp_path / "nope.toml"
    with pytest.raises(mx.ProblemFileError) as err:
        load_problem(missing)
    assert err.value.field == "path" and str(err.value) == f"{missing}: no such problem file"

    with pytest.raises(mx.ProblemFileError) as err:
        load_problem(tmp_path)
    assert err.value.field == "path"
    assert str(err.value) == f"{tmp_path}: a folder, not a problem file (.toml)"

    latin = tmp_path / "latin.toml"
    latin.write_bytes(b'source = "caf\xe9"\n')             # byte 13 is Latin-1 e-acute
    with pytest.raises(mx.ProblemFileError) as err:
        load_problem(latin)
    assert err.value.field == "path"
    assert str(err.value) == (f"{latin}: not UTF-8 text (byte 13): problem files are UTF-8 TOML")

    long = tmp_path / ("a" * 300 + ".toml")                 # longer than NAME_MAX = 255
    with pytest.raises(mx.ProblemFileError) as err:
        load_problem(long)
    assert err.value.field == "path"
    assert str(err.value) == f"{long}: cannot be read (File name too long)"

    bad = _write(tmp_path, "source = [unclosed")
    with pytest.raises(mx.ProblemFileError) as err:
        load_problem(str(bad))                               # a str path is accepted too
    assert err.value.field == "path"
    assert str(err.value).startswith(f"{bad}: not valid TOML: ")
    assert "line 1" in str(err.value)


# ------------------------------------------------------------------ accepted files
def test_defaults_of_a_bare_file(tmp_path):
    f = _write(tmp_path, PAIR, name="bare_pair.toml")
    p = load_problem(f)
    assert p.name == "bare_pair" and p.path == f and isinstance(p.path, Path)
    assert p.source == "Sec. V, Eq. (45)"
    assert p.title == "bare_pair"                         # default title: the file stem
    assert p.orbit.radius == 6800e3
    assert p.kp == () and p.kd == 0.0 and type(p.kd) is float
    assert p.along_track == "absolute"
    assert p.perturbation is None and p.reconfiguration is None
    # Eq. (45) pair from its z: y defaults to 0 m; alpha = m1 n^2 z1 (Eq. 10)
    eq = p.equilibrium
    np.testing.assert_array_equal(eq.positions, [[0, 0, 10.0], [0, 0, -100.0]])
    np.testing.assert_array_equal(eq.masses, [1000.0, 100.0])
    assert eq.alpha[0] == pytest.approx(1000.0 * mean_motion(6800e3) ** 2 * 10.0, rel=1e-12)


def test_title_altitude_and_integer_values(tmp_path):
    text = ('source = "Sec. V"\ntitle = "A pair"\n[orbit]\naltitude = 421863\n'
            '[formation]\nkind = "chain"\nmasses = [1000, 100]\nseparations = [110]\ny = 5\n')
    p = load_problem(_write(tmp_path, text))
    assert p.title == "A pair"
    assert p.orbit.radius == R_EQ + 421863.0              # = 6800 km
    # z from Eq. (17) with the centre of mass on the orbit: z1 = m2 d / (m1 + m2)
    np.testing.assert_allclose(p.equilibrium.positions[:, 2], [100 * 110 / 1100, -1000 * 110 / 1100],
                               rtol=1e-14)
    np.testing.assert_array_equal(p.equilibrium.positions[:, 1], [5.0, 5.0])


def test_control_section(tmp_path):
    n2 = mean_motion(6800e3) ** 2
    p = load_problem(_write(tmp_path, PAIR + "[control]\nkp_n2 = [4.0, 2]\nkd = 0.0\n"))
    assert p.kp == pytest.approx((4.0 * n2, 2.0 * n2), rel=1e-13)
    assert isinstance(p.kp, tuple)
    assert p.kd == 0.0 and p.along_track == "absolute"     # kd = 0 is allowed (>= 0)
    p = load_problem(_write(tmp_path, PAIR + "[control]\nkp = [3e-6]\nkd = 0.5\n"
                            "along_track = 'relative'\n"))
    assert p.kp == (3e-6,) and isinstance(p.kp, tuple)
    assert p.kd == 0.5 and p.along_track == "relative"
    p = load_problem(_write(tmp_path, PAIR + "[control]\nkd = 2e-3\n"))
    assert p.kp == () and p.kd == 2e-3 and p.along_track == "absolute"
    p = load_problem(_write(tmp_path, PAIR + "[control]\nalong_track = 'relative'\n"))
    assert p.kd == 0.0 and p.along_track == "relative"


def test_perturbation_rows_kept_read_only(tmp_path):
    rows = [[0, 0.01, 0.01, 0, 0, 0], [0.01, 0, 0, 1e-4, 0, -2e-4]]
    p = load_problem(_write(tmp_path, PAIR + f"[perturbation]\noffsets = {rows!r}\n"))
    assert p.perturbation.dtype == np.float64 and p.perturbation.shape == (2, 6)
    np.testing.assert_array_equal(p.perturbation, rows)
    assert not p.perturbation.flags.writeable
    with pytest.raises(ValueError):
        p.perturbation[0, 0] = 1.0


@pytest.mark.parametrize("extra, expected", [
    ("", {"z1_final": 20.0, "damping": 0.5, "start_orbits": 0.0}),
    ("start_orbits = 0.0\n", {"z1_final": 20.0, "damping": 0.5, "start_orbits": 0.0}),
    ("start_orbits = 0.5\n", {"z1_final": 20.0, "damping": 0.5, "start_orbits": 0.5}),
])
def test_reconfiguration_section(tmp_path, extra, expected):
    p = load_problem(_write(tmp_path, PAIR + "[reconfiguration]\nz1_final = 20.0\n"
                            "damping = 0.5\n" + extra))
    assert p.reconfiguration == expected


def test_reconfiguration_small_positive_values_accepted(tmp_path):
    # the rules are > 0 and >= 0, not >= 1: values below one are fine
    p = load_problem(_write(tmp_path, PAIR + "[reconfiguration]\nz1_final = 0.5\ndamping = 0.25\n"))
    assert p.reconfiguration == {"z1_final": 0.5, "damping": 0.25, "start_orbits": 0.0}
    p = load_problem(_write(tmp_path, PAIR + "[control]\nkd = 0.5\n"))
    assert p.kd == 0.5


def _pair_alpha(m_upper, z_upper):
    return m_upper * mean_motion(6800e3) ** 2 * z_upper    # Eq. (10)


def test_positions_kind_and_default_clearance(tmp_path):
    # two pairs (Eq. 45 and the same halved) whose beams run along z 0.5 m apart in y:
    # the shorter pair's upper satellite is 0.5 m from the long beam. With the default
    # clearance 0 m this is fine, with clearance 1 m the long beam is blocked.
    body = ('kind = "positions"\nmasses = [1000.0, 100.0, 1000.0, 100.0]\n'
            'positions = [[0, 0, 10.0], [0, 0, -100.0], [0, 0.5, 5.0], [0, 0.5, -50.0]]\n'
            'links = [[0, 1], [2, 3]]\n')
    p = load_problem(_write(tmp_path, _formation(body)))
    eq = p.equilibrium
    np.testing.assert_array_equal(eq.positions[:, 1], [0, 0, 0.5, 0.5])
    np.testing.assert_array_equal(eq.links, [[0, 1], [2, 3]])
    np.testing.assert_allclose(eq.alpha, [_pair_alpha(1000.0, 10.0), _pair_alpha(1000.0, 5.0)],
                               rtol=1e-9)
    f, err = _refusal(tmp_path, _formation(body + "clearance = 1.0\n"))
    assert err.field == "formation.links[0]"
    assert str(err) == (f"{f}: formation.links[0]: links[0] = [0, 1]: the beam passes within "
                        f"0.5 m of satellite 2 (clearance 1 m); link neighbours only")
    p = load_problem(_write(tmp_path, _formation(body + "clearance = 0.25\n")))
    assert p.equilibrium.nsats == 4


def test_pairs_kind(tmp_path):
    body = ('kind = "pairs"\ny = [0.0, 20.0]\nz_upper = [10.0, 5.0]\nz_lower = [-100.0, -50.0]\n'
            'masses_upper = 1000.0\n')
    eq = load_problem(_write(tmp_path, _formation(body))).equilibrium
    # upper then lower, pair by pair; m_lower = -m_upper z_upper / z_lower (Eq. 9) = 100 kg
    np.testing.assert_allclose(eq.masses, [1000.0, 100.0, 1000.0, 100.0], rtol=1e-14)
    np.testing.assert_array_equal(eq.positions, [[0, 0, 10.0], [0, 0, -100.0],
                                                 [0, 20.0, 5.0], [0, 20.0, -50.0]])
    np.testing.assert_allclose(eq.alpha, [_pair_alpha(1000, 10), _pair_alpha(1000, 5)], rtol=1e-12)
    # per-pair masses and an explicit, consistent masses_lower
    body2 = body.replace("masses_upper = 1000.0", "masses_upper = [1000.0, 500.0]\n"
                         "masses_lower = [100.0, 50.0]")
    eq = load_problem(_write(tmp_path, _formation(body2))).equilibrium
    np.testing.assert_allclose(eq.masses, [1000.0, 100.0, 500.0, 50.0], rtol=1e-14)
    # an inconsistent masses_lower is checked against Eq. (9), not replaced by it
    f, err = _refusal(tmp_path, _formation(body + "masses_lower = 200.0\n"))
    assert err.field == "formation.z"
    assert "centre of mass" in str(err) and "sum m_i z_i = 0" in str(err)


def test_pairs_circle_kind(tmp_path):
    body = 'kind = "pairs_circle"\nradii = [10.0, 20.0]\ncounts = [2, 3]\nmasses_upper = 300.0\n'
    eq = load_problem(_write(tmp_path, _formation(body))).equilibrium
    # Fig. 2a: theta_j = pi (j + 1/2) / count; upper at R (cos, sin), lower mirrored
    ref = [(10 * math.cos(math.pi * (j + 0.5) / 2), 10 * math.sin(math.pi * (j + 0.5) / 2))
           for j in range(2)]
    ref += [(20 * math.cos(math.pi * (j + 0.5) / 3), 20 * math.sin(math.pi * (j + 0.5) / 3))
            for j in range(3)]
    ref.sort()
    assert eq.nsats == 10
    np.testing.assert_allclose(eq.positions[0::2, 1], [r[0] for r in ref], atol=1e-12)
    np.testing.assert_allclose(eq.positions[0::2, 2], [r[1] for r in ref], rtol=1e-12)
    np.testing.assert_allclose(eq.positions[1::2, 2], [-r[1] for r in ref], rtol=1e-12)
    np.testing.assert_allclose(eq.masses, [300.0] * 10, rtol=1e-14)   # mirrored: Eq. (9)
    np.testing.assert_allclose(eq.alpha, [_pair_alpha(300.0, r[1]) for r in ref], rtol=1e-12)


def test_pairs_random_kind(tmp_path):
    body = ('kind = "pairs_random"\ncount = 4\nseed = 11\ny_range = [-30.0, 30.0]\n'
            'z_upper_range = [5.0, 15.0]\nz_lower_range = [-60.0, -40.0]\nmasses_upper = 250.0\n')
    eq = load_problem(_write(tmp_path, _formation(body))).equilibrium
    # documented draw: upper z, then lower z, each U(range) from default_rng(seed)
    rng = np.random.default_rng(11)
    zu = rng.uniform(5.0, 15.0, size=4)
    zl = rng.uniform(-60.0, -40.0, size=4)
    np.testing.assert_allclose(eq.positions[0::2, 1], [-30.0, -10.0, 10.0, 30.0], rtol=1e-14)
    np.testing.assert_allclose(eq.positions[0::2, 2], zu, rtol=1e-14)
    np.testing.assert_allclose(eq.positions[1::2, 2], zl, rtol=1e-14)
    np.testing.assert_allclose(eq.masses[1::2], -250.0 * zu / zl, rtol=1e-14)   # Eq. (9)


def test_chains_kind(tmp_path):
    body = ('kind = "chains"\n[[formation.chains]]\nmasses = [1000.0, 100.0]\nseparations = [110.0]\n'
            'y = -7.0\n[[formation.chains]]\nmasses = [200.0, 200.0, 200.0]\nseparations = [5.0, 5.0]\n'
            'y = 7.0\n')
    eq = load_problem(_write(tmp_path, _formation(body))).equilibrium
    n2 = mean_motion(6800e3) ** 2
    np.testing.assert_allclose(eq.positions[:, 2], [10.0, -100.0, 5.0, 0.0, -5.0], atol=1e-12)
    np.testing.assert_array_equal(eq.positions[:, 1], [-7.0, -7.0, 7.0, 7.0, 7.0])
    np.testing.assert_array_equal(eq.masses, [1000.0, 100.0, 200.0, 200.0, 200.0])
    # Eq. (18): alpha_{i,i+1} = n^2 sum_{j<=i} m_j z_j
    np.testing.assert_allclose(eq.alpha, [n2 * 1000 * 10, n2 * 200 * 5, n2 * 200 * 5], rtol=1e-12)


def test_chain_from_separations_default_y(tmp_path):
    eq = load_problem(_write(tmp_path, TRIPLE)).equilibrium
    np.testing.assert_allclose(eq.positions[:, 2], [10.0, 0.0, -10.0], atol=1e-12)
    np.testing.assert_array_equal(eq.positions[:, 1], [0.0, 0.0, 0.0])
    eq = load_problem(_write(tmp_path, PAIR + "y = 3.0\n")).equilibrium
    np.testing.assert_array_equal(eq.positions[:, 1], [3.0, 3.0])


# ------------------------------------------------------------------ circle_pairs, random_pairs
def test_circle_pairs_bounds():
    y, z = circle_pairs([0.5], [1])                           # r < 1 and one pair are fine
    np.testing.assert_allclose(z, [0.5], rtol=1e-15)
    assert abs(y[0]) < 1e-15
    with pytest.raises(mx.InputError) as err:
        circle_pairs([0.0], [1])
    assert err.value.field == "radii[0]" and str(err.value) == "radii[0] = 0.0: must be > 0"
    with pytest.raises(mx.InputError) as err:
        circle_pairs([1.0, 2.0], [1, 0])
    assert err.value.field == "counts[1]" and str(err.value) == "counts[1] = 0: must be >= 1"
    with pytest.raises(mx.InputError) as err:
        circle_pairs([1.0, 2.0], [1])
    assert err.value.field == "counts"
    assert str(err.value) == "radii has 2 entries, counts 1: give one count per circle"
    y, z = circle_pairs([1.0], [100_000])                     # exactly MAX_PAIRS is allowed
    assert y.shape == (100_000,)
    with pytest.raises(mx.InputError) as err:
        circle_pairs([1.0, 2.0], [50_000, 50_001])
    assert err.value.field == "counts"
    assert str(err.value) == "counts add up to 100001 pairs: more than MAX_PAIRS = 100000"


def test_circle_pairs_layout_sorted_by_y():
    y, z = circle_pairs([2.0], [2])
    # theta = pi/4, 3 pi/4: y = -sqrt(2), +sqrt(2) after sorting, z = sqrt(2) both
    np.testing.assert_allclose(y, [-math.sqrt(2), math.sqrt(2)], rtol=1e-14)
    np.testing.assert_allclose(z, [math.sqrt(2), math.sqrt(2)], rtol=1e-14)


def test_random_pairs_bounds():
    y, zu, zl = random_pairs(1, 0, [2.0, 3.0], [1.0, 2.0], [-2.0, -1.0])   # count 1, seed 0
    np.testing.assert_array_equal(y, [2.0])
    rng = np.random.default_rng(0)
    np.testing.assert_array_equal(zu, rng.uniform(1.0, 2.0, size=1))
    np.testing.assert_array_equal(zl, rng.uniform(-2.0, -1.0, size=1))
    for name, args, msg in [
        ("y_range", ([1.0, 1.0], [1.0, 2.0], [-2.0, -1.0]), "y_range = [1.0, 1.0]"),
        ("y_range", ([0.0, 1.0, 2.0], [1.0, 2.0], [-2.0, -1.0]), "y_range = [0.0, 1.0, 2.0]"),
        ("z_upper_range", ([0.0, 1.0], [2.0, 1.0], [-2.0, -1.0]), "z_upper_range = [2.0, 1.0]"),
        ("z_lower_range", ([0.0, 1.0], [1.0, 2.0], [-1.0]), "z_lower_range = [-1.0]"),
    ]:
        with pytest.raises(mx.InputError) as err:
            random_pairs(2, 0, *args)
        assert err.value.field == name
        assert str(err.value) == f"{msg}: must be [low, high] with low < high"
    with pytest.raises(mx.InputError) as err:
        random_pairs(0, 0, [0.0, 1.0], [1.0, 2.0], [-2.0, -1.0])
    assert err.value.field == "count" and str(err.value) == "count = 0: must be >= 1"
    with pytest.raises(mx.InputError) as err:
        random_pairs(100_001, 0, [0.0, 1.0], [1.0, 2.0], [-2.0, -1.0])
    assert err.value.field == "count"
    assert str(err.value) == "count = 100001: more than MAX_PAIRS = 100000"
    y, _, _ = random_pairs(100_000, 0, [0.0, 1.0], [1.0, 2.0], [-2.0, -1.0])
    assert y.shape == (100_000,)
    with pytest.raises(mx.InputError) as err:
        random_pairs(2, -1, [0.0, 1.0], [1.0, 2.0], [-2.0, -1.0])
    assert err.value.field == "seed"
    assert str(err.value) == "seed = -1: must be >= 0 (numpy.random.default_rng)"


def test_problem_file_read_as_utf8_under_an_ascii_locale(tmp_path):
    # The module promises UTF-8 TOML. Under a plain C locale (no UTF-8 mode, no locale
    # coercion) Python's default text encoding is ASCII, so a file with a non-ASCII
    # title is only read correctly if the encoding is given explicitly.
    import os
    import subprocess
    import sys

    f = tmp_path / "accents.toml"
    f.write_bytes(PAIR.replace('source = "Sec. V, Eq. (45)"',
                               'source = "Sec. V"\ntitle = "Paire \u00e0 \u0394v nul"')
                  .encode("utf-8"))
    # in this process first (which also ties the test to load_problem for mutmut)
    assert load_problem(f).title == "Paire \u00e0 \u0394v nul"
    env = dict(os.environ, LC_ALL="C", LANG="C", PYTHONUTF8="0", PYTHONCOERCECLOCALE="0",
               PYTHONPATH=str(Path(mx.__file__).resolve().parents[1]))
    code = ("import locale, sys; from momex_opt.problems import load_problem; "
            "print(locale.getpreferredencoding(False)); "
            "print(ascii(load_problem(sys.argv[1]).title))")
    out = subprocess.run([sys.executable, "-c", code, str(f)], env=env, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    encoding, title = out.stdout.split()[:1] + [out.stdout.split("\n")[1]]
    assert encoding.lower() in ("ansi_x3.4-1968", "ascii", "us-ascii")   # the locale is ASCII
    assert title == ascii("Paire \u00e0 \u0394v nul")
